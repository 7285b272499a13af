//! Plots (in progress).

use std::path::Path;

use super::OutputError;
use crate::record::RunRecord;

/// Register the embedded font (placeholder).
pub fn register_fonts() -> Result<(), OutputError> {
    Ok(())
}

pub(super) fn write_plots(
    _r: &RunRecord,
    _dir: &Path,
    _shape_times: &[f64],
) -> Result<Vec<String>, OutputError> {
    Ok(vec![])
}
