//! The tros symbolic compiler. From a [`tros_spec::System`] it builds
//! expression DAGs of each kind of element and point ([`lower`]), derives
//! forces, Jacobians and mass blocks symbolically ([`diff`]), and either
//! evaluates them ([`interp::Interpreter`], the reference semantics) or emits
//! Rust kernels implementing `tros_runtime::Model` ([`emit`]).

pub mod diff;
pub mod ir;
pub mod tape;

pub use ir::{ExprId, Graph, Node, Op};
pub use tape::Tape;
