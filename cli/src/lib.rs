//! The `tros` command line as a library: picking the kernels for a spec
//! (compiled ones when the build has them, the interpreter otherwise) and the
//! subcommands' work, so tests drive exactly what the binary does.

pub mod commands;
pub mod interpreted;

use tros_runtime::Model;
use tros_spec::System;

/// Which kernels a run uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Backend {
    /// Compiled by `generated/build.rs` from the same spec text.
    Compiled,
    /// The spec is not among the compiled ones (or changed since the build):
    /// the symbolic kernels are interpreted.
    Interpreted { why: String },
}

/// Kernels for `system`: compiled if the build holds a model of that name and
/// spec text, interpreted otherwise.
pub fn kernels_for(system: &System, force_interpreter: bool) -> (Box<dyn Model>, Backend) {
    if force_interpreter {
        return (
            Box::new(interpreted::InterpretedModel::new(system)),
            Backend::Interpreted {
                why: "--interpret was given".into(),
            },
        );
    }
    let entry = tros_generated::models()
        .iter()
        .find(|m| m.name == system.name);
    match entry {
        Some(m) if m.spec_hash == system.spec_hash => ((m.make)(), Backend::Compiled),
        Some(m) => (
            Box::new(interpreted::InterpretedModel::new(system)),
            Backend::Interpreted {
                why: format!(
                    "the compiled `{}` was built from a different text of {} (rebuild with `cargo build` to compile this one)",
                    m.name, m.source
                ),
            },
        ),
        None => (
            Box::new(interpreted::InterpretedModel::new(system)),
            Backend::Interpreted {
                why: format!(
                    "no compiled model is named `{}` (put the spec in model-spec/models/ and rebuild to compile it)",
                    system.name
                ),
            },
        ),
    }
}
