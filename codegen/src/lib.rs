//! The tros symbolic compiler. From a [`tros_spec::System`] it builds
//! expression DAGs of each kind of element and point ([`lower`]), derives
//! forces, Jacobians and mass blocks symbolically ([`diff`]), and either
//! evaluates them ([`interp::Interpreter`], the reference semantics) or emits
//! Rust kernels implementing `tros_runtime::Model` ([`emit`]); with the
//! `report` feature, a Markdown/LaTeX report of the derived equations.

pub mod body;
pub mod diff;
pub mod emit;
mod emit_body;
mod emit_deploy;
pub mod factor;
pub mod interp;
pub mod interp_body;
pub mod ir;
pub mod lower;
#[cfg(feature = "report")]
pub mod report;
pub mod tape;

pub use interp::Interpreter;
pub use interp_body::BodyInterpreter;
pub use ir::{ExprId, Graph, Node, Op};
pub use lower::{compile, ElementKernel, ElementRun, ModelIr, PointKernel, PointRun};
#[cfg(feature = "report")]
pub use report::equations_markdown;
pub use tape::Tape;

pub use emit::emit_tokens;

/// Generated Rust source of a system's kernels: the `@generated` header line,
/// then `pub struct Kernels;` and its `tros_runtime::Model` implementation,
/// formatted by prettyplease. Deterministic byte for byte.
pub fn emit_file(system: &tros_spec::System) -> String {
    emit::emit_ir_file(&compile(system))
}
