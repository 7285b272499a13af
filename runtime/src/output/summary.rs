//! `summary.json`: what a run was and how it went, in one small file. The
//! sample-dependent parts (counts, the momentum audit, libration ranges, the
//! largest sampled tension) are accumulated sample by sample
//! ([`SampleSummary`]), so a streamed run and a record give the same file.

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use super::body::{LibrationTrack, MomentumTrack};
use crate::record::{RunRecord, Sample};

fn value<T: serde::Serialize>(x: &T) -> Value {
    // Non-finite numbers become `null`; the record types have no map keys
    // that could fail to serialize.
    serde_json::to_value(x).unwrap_or(Value::Null)
}

/// Initial value and finite range of one angle over the samples.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct Range {
    initial: Option<f64>,
    seen: bool,
    min: Option<f64>,
    max: Option<f64>,
}

impl Range {
    fn feed(&mut self, x: f64) {
        if !self.seen {
            self.seen = true;
            self.initial = Some(x);
        }
        if x.is_finite() {
            self.min = Some(self.min.map_or(x, |m| m.min(x)));
            self.max = Some(self.max.map_or(x, |m| m.max(x)));
        }
    }
    fn json(&self) -> Value {
        json!({ "initial": self.initial, "min": self.min, "max": self.max })
    }
}

/// What the summary needs of the samples, accumulated one at a time.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct SampleSummary {
    n_samples: u64,
    t_first: Option<f64>,
    t_last: Option<f64>,
    /// The largest tension at the samples: `(tension, t, element)`, earliest
    /// on ties, non-finite ones skipped.
    sampled_max_tension: Option<(f64, f64, usize)>,
    pub momentum: MomentumTrack,
    /// Per tether: in-plane and out-of-plane angle ranges.
    libration: Vec<[Range; 2]>,
}

impl SampleSummary {
    /// Adds a sample, with the libration rows written for it (empty without
    /// an orbit).
    pub(crate) fn feed(&mut self, s: &Sample, libration: &[[f64; 3]]) {
        self.n_samples += 1;
        self.t_first.get_or_insert(s.t);
        self.t_last = Some(s.t);
        for (k, e) in s.elements.iter().enumerate() {
            if e.tension.is_finite()
                && self
                    .sampled_max_tension
                    .is_none_or(|(n, _, _)| e.tension > n)
            {
                self.sampled_max_tension = Some((e.tension, s.t, k));
            }
        }
        self.momentum.next(s);
        if self.libration.len() < libration.len() {
            self.libration.resize(libration.len(), Default::default());
        }
        for (r, row) in self.libration.iter_mut().zip(libration) {
            r[0].feed(row[0]);
            r[1].feed(row[1]);
        }
    }

    pub(crate) fn n_samples(&self) -> u64 {
        self.n_samples
    }
}

/// The summary of a run from its header (`r`'s samples are not read) and
/// the accumulated samples: model, outcome, integrator statistics, energy
/// audit, maximum tension (the located peak when the run tracked peaks —
/// `"located": true` — else the largest at the samples), the peaks
/// (`peaks`: per element, slack intervals, speed, libration), statics
/// report; for a run with a rigid
/// body the momentum audit over the output samples and, on an orbit, each
/// tether's libration range.
pub(crate) fn summary_value(
    r: &RunRecord,
    acc: &SampleSummary,
    libration: Option<&LibrationTrack>,
) -> Value {
    let located = r.peaks.as_ref().and_then(|p| p.max_tension.as_ref());
    let max_tension = match (located, acc.sampled_max_tension) {
        (Some(p), _) => json!({
            "tension": p.value,
            "t": p.t,
            "element": p.element,
            "element_index": p.element_index,
            "located": true,
        }),
        (None, Some((tension, t, k))) => json!({
            "tension": tension,
            "t": t,
            "element": r.element_names.get(k),
            "element_index": k,
            "located": false,
        }),
        (None, None) => Value::Null,
    };
    let t_reached = match &r.outcome {
        crate::Outcome::Completed => acc.t_last,
        crate::Outcome::Interrupted { t } | crate::Outcome::Diverged { t, .. } => Some(*t),
    };
    let mut summary = json!({
        "model": r.model,
        "dimensions": r.dimensions,
        "n_points": r.point_names.len(),
        "n_elements": r.element_names.len(),
        "n_samples": acc.n_samples,
        "t_first": acc.t_first,
        "t_last": acc.t_last,
        "t_reached": t_reached,
        "outcome": value(&r.outcome),
        "integrator": value(&r.stats),
        "energy_audit": value(&r.audit),
        "max_tension": max_tension,
        "statics": value(&r.statics),
    });
    if let Value::Object(map) = &mut summary {
        if let Some(p) = &r.peaks {
            map.insert("peaks".into(), value(p));
        }
        if let Some(audit) = acc.momentum.audit() {
            map.insert("momentum_audit".into(), value(&audit));
        }
        if let (Some(d), Some(l)) = (&r.deployment, &r.deploy_layout) {
            let events: Vec<Value> = d
                .events
                .iter()
                .map(|e| {
                    json!({
                        "t": e.t,
                        "node": r.point_names.get(l.first_point + e.node - 1),
                        "event": if e.birth { "birth" } else { "capture" },
                        "energy": e.energy,
                    })
                })
                .collect();
            map.insert(
                "deployment".into(),
                json!({
                    "births": d.births,
                    "captures": d.captures,
                    "nodes": d.nodes,
                    "capacity": l.capacity,
                    "deployed_length": d.deployed_length,
                    "deployer_work": d.work,
                    "event_energy": d.event_energy,
                    "events": events,
                }),
            );
        }
        if let Some(track) = libration {
            let list: Vec<Value> = track
                .tethers
                .iter()
                .enumerate()
                .map(|(i, t)| {
                    let ranges = acc.libration.get(i).cloned().unwrap_or_default();
                    json!({
                        "tether": t.name,
                        "from": r.point_names.get(t.from),
                        "to": r.point_names.get(t.to),
                        "reference": if track.toward_earth[i].unwrap_or(true) { "nadir" } else { "zenith" },
                        "in_plane_deg": ranges[0].json(),
                        "out_of_plane_deg": ranges[1].json(),
                    })
                })
                .collect();
            map.insert("libration".into(), Value::Array(list));
        }
    }
    summary
}

/// The summary of a record, from its samples as a streamed run accumulates them.
/// [`super::write_run`] adds the list of files it wrote as `files`.
pub fn summary_json(r: &RunRecord) -> Value {
    let layout = super::Layout::of(r);
    let mut acc = SampleSummary::default();
    let mut track = layout.libration_track();
    for s in &r.samples {
        let rows = track
            .as_mut()
            .map(|t| t.next(s).to_vec())
            .unwrap_or_default();
        acc.feed(s, &rows);
    }
    summary_value(r, &acc, track.as_ref())
}
