//! The tros spec language: a declarative TOML description of bodies, nodes,
//! tethers, gravity, constraints and forces. This crate owns parsing (with
//! source spans), validation (every error of a file at once, each with file,
//! line and column), the JSON Schema of the format, and the expansion of a
//! spec into a [`System`]: the flat list of points, elements and generalized
//! coordinates that the compiler and the runtime share.

pub mod system;

pub use system::*;
