//! Kernels compiled from every spec in `model-spec/models` by the build
//! script (tros-codegen), one module per model, and a registry to find them
//! by name.

/// A bundled model.
pub struct ModelEntry {
    /// `[model] name`.
    pub name: &'static str,
    /// Fingerprint of the spec text the kernels were built from.
    pub spec_hash: &'static str,
    /// Spec file, relative to the workspace root.
    pub source: &'static str,
    /// A fresh instance of the kernels.
    pub make: fn() -> Box<dyn tros_runtime::Model>,
}

include!(concat!(env!("OUT_DIR"), "/registry.rs"));

/// The bundled model of this name.
pub fn find(name: &str) -> Option<&'static ModelEntry> {
    models().iter().find(|m| m.name == name)
}
