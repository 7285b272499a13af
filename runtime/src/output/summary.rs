//! `summary.json`: what a run was and how it went, in one small file.

use serde_json::{json, Value};

use crate::record::RunRecord;

fn value<T: serde::Serialize>(x: &T) -> Value {
    // Non-finite numbers become `null`; the record types have no map keys
    // that could fail to serialize.
    serde_json::to_value(x).unwrap_or(Value::Null)
}

/// The largest tension over all samples and elements: `(tension, t, element)`.
/// Earliest first on ties; non-finite tensions are skipped.
pub(crate) fn max_tension(r: &RunRecord) -> Option<(f64, f64, usize)> {
    let mut best: Option<(f64, f64, usize)> = None;
    for s in &r.samples {
        for (k, e) in s.elements.iter().enumerate() {
            if e.tension.is_finite() && best.is_none_or(|(n, _, _)| e.tension > n) {
                best = Some((e.tension, s.t, k));
            }
        }
    }
    best
}

/// The summary of a run: model, outcome, integrator statistics, energy
/// audit, maximum tension, statics report. [`super::write_run`] adds the
/// list of files it wrote as `files`.
pub fn summary_json(r: &RunRecord) -> Value {
    let max_tension = match max_tension(r) {
        Some((tension, t, k)) => json!({
            "tension": tension,
            "t": t,
            "element": r.element_names.get(k),
            "element_index": k,
        }),
        None => Value::Null,
    };
    json!({
        "model": r.model,
        "dimensions": r.dimensions,
        "n_points": r.point_names.len(),
        "n_elements": r.element_names.len(),
        "n_samples": r.samples.len(),
        "t_first": r.samples.first().map(|s| s.t),
        "t_last": r.samples.last().map(|s| s.t),
        "outcome": value(&r.outcome),
        "integrator": value(&r.stats),
        "energy_audit": value(&r.audit),
        "max_tension": max_tension,
        "statics": value(&r.statics),
    })
}
