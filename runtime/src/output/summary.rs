//! `summary.json`: what a run was and how it went, in one small file.

use serde_json::{json, Value};

use super::body;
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
/// audit, maximum tension, statics report; for a run with a rigid body also
/// the momentum audit over the output samples (`momentum_audit`, see
/// [`super::MomentumAudit`]) and, on an orbit, each tether's libration range
/// (`libration`). [`super::write_run`] adds the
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
    let mut summary = json!({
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
    });
    if let Value::Object(map) = &mut summary {
        if let Some(audit) = body::momentum_audit(r) {
            map.insert("momentum_audit".into(), value(&audit));
        }
        if body::has_body(r) && body::has_orbit(r) {
            map.insert("libration".into(), libration(r));
        }
    }
    summary
}

/// Per tether: its reference vertical and the range of its libration angles
/// over the samples (degrees).
fn libration(r: &RunRecord) -> Value {
    let range = |xs: &mut dyn Iterator<Item = f64>| {
        let xs: Vec<f64> = xs.collect();
        let finite = xs.iter().copied().filter(|x| x.is_finite());
        json!({
            "initial": xs.first(),
            "min": finite.clone().reduce(f64::min),
            "max": finite.reduce(f64::max),
        })
    };
    body::librations(r)
        .iter()
        .map(|l| {
            json!({
                "tether": l.tether.name,
                "from": r.point_names.get(l.tether.from),
                "to": r.point_names.get(l.tether.to),
                "reference": if l.toward_earth { "nadir" } else { "zenith" },
                "in_plane_deg": range(&mut l.rows.iter().map(|row| row[0])),
                "out_of_plane_deg": range(&mut l.rows.iter().map(|row| row[1])),
            })
        })
        .collect()
}
