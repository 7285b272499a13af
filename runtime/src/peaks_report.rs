//! Placeholder replaced when peaks land.
/// Peaks of a run.
pub type PeaksReport = serde_json::Value;
