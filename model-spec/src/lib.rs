//! The tros spec language: a declarative TOML description of bodies, nodes,
//! tethers, gravity, constraints and forces. This crate owns parsing (with
//! source spans), validation (every error of a file at once, each with file,
//! line and column), the JSON Schema of the format, and the expansion of a
//! spec into a [`System`]: the flat list of points, elements and generalized
//! coordinates that the compiler and the runtime share.
//!
//! The language is described in `model-spec/README.md`.

pub mod attitude;
mod check;
pub mod deploy;
mod error;
mod schema;
pub mod system;
mod tree;

pub use deploy::{
    Deployer, DeployerLaw, ExitKind, Mechanism, NominalField, NominalForce, NominalTension, Piece,
    Programme,
};
pub use error::{SpecError, SpecErrors};
pub use system::*;

use std::path::Path;

/// Reads and parses the spec at `path`; errors name the file as `path` was given.
pub fn load(path: &Path) -> Result<System, SpecErrors> {
    let file = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(text) => parse(&text, &file),
        Err(e) => {
            let mut ctx = check::Ctx::new(&file, "");
            ctx.error(0..0, "file", format!("cannot read the spec: {e}"));
            Err(errors(&file, "", ctx.into_errors()))
        }
    }
}

/// Parses and validates a spec's text. `file_name` is used in errors and as
/// [`System::source`].
pub fn parse(text: &str, file_name: &str) -> Result<System, SpecErrors> {
    let mut ctx = check::Ctx::new(file_name, text);
    let root = match tree::parse_tree(text) {
        Ok(root) => root,
        Err((message, span)) => {
            let message = message.trim().replace('\n', "; ");
            ctx.error(
                span.unwrap_or(0..0),
                "toml",
                format!("invalid TOML: {message}"),
            );
            return Err(errors(file_name, text, ctx.into_errors()));
        }
    };
    let system = check::build(&mut ctx, &root, file_name, text);
    match system {
        Some(system) if ctx.errors.is_empty() => Ok(system),
        _ => Err(errors(file_name, text, ctx.into_errors())),
    }
}

/// The JSON Schema of the spec file format, pretty-printed.
pub fn json_schema() -> String {
    schema::json_schema()
}

fn errors(file: &str, text: &str, mut errors: Vec<SpecError>) -> SpecErrors {
    // File order; errors at the same place keep the order they were found in.
    errors.sort_by_key(|e| e.offset);
    SpecErrors {
        file: file.to_string(),
        errors,
        source: miette::NamedSource::new(file, text.to_string()),
    }
}
