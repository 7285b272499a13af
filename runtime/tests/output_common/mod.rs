//! A synthetic run shared by the output tests: a pinned 3-point chain that
//! swings and stretches by closed-form laws, so every value is known.
#![allow(dead_code)]

use tros_runtime::{
    ElementState, Energy, EnergyAudit, Outcome, RunRecord, Sample, StaticReport, Stats,
};

pub const DT: f64 = 0.01;
pub const N_SAMPLES: usize = 401; // t = 0 .. 4 s
pub const EA: [f64; 2] = [1000.0, 2000.0];
pub const MASS: f64 = 0.5;
pub const G: f64 = 9.8;

/// Strain of element k: e0 = 0.01 (1 + cos t) peaks at t = 0,
/// e1 = 0.01 (1 − cos t) peaks at t = π (with EA 2000: 40 N, the largest).
pub fn strain(k: usize, t: f64) -> (f64, f64) {
    match k {
        0 => (0.01 * (1.0 + t.cos()), -0.01 * t.sin()),
        _ => (0.01 * (1.0 - t.cos()), 0.01 * t.sin()),
    }
}

/// Chain angle θ = 0.5 sin t and its rate.
pub fn angle(t: f64) -> (f64, f64) {
    (0.5 * t.sin(), 0.5 * t.cos())
}

/// The sample at `t` in `dims` (2 or 3) dimensions; in 3-D the chain also
/// rises along z as z = 0.1 t · (distance from the pin).
pub fn sample(t: f64, dims: usize) -> Sample {
    let (th, dth) = angle(t);
    let (e0, de0) = strain(0, t);
    let (e1, de1) = strain(1, t);
    // distance from the pin of points 0, 1, 2 and its rate (rest lengths 1)
    let r = [0.0, 1.0 + e0, 2.0 + e0 + e1];
    let dr = [0.0, de0, de0 + de1];
    let mut positions = Vec::new();
    let mut velocities = Vec::new();
    for p in 0..3 {
        let (x, y) = (r[p] * th.cos(), r[p] * th.sin());
        let vx = dr[p] * th.cos() - r[p] * th.sin() * dth;
        let vy = dr[p] * th.sin() + r[p] * th.cos() * dth;
        positions.extend([x, y]);
        velocities.extend([vx, vy]);
        if dims == 3 {
            positions.push(0.1 * t * r[p]);
            velocities.push(0.1 * r[p] + 0.1 * t * dr[p]);
        }
    }
    let elements: Vec<ElementState> = (0..2)
        .map(|k| {
            let e = strain(k, t).0;
            ElementState {
                tension: EA[k] * e,
                length: 1.0 + e,
                strain: e,
            }
        })
        .collect();
    let kinetic: f64 = (1..3)
        .map(|p| {
            let v = &velocities[p * dims..(p + 1) * dims];
            0.5 * MASS * v.iter().map(|c| c * c).sum::<f64>()
        })
        .sum();
    let elastic: f64 = elements
        .iter()
        .zip(EA)
        .map(|(e, ea)| 0.5 * ea * e.strain * e.strain)
        .sum();
    let gravity: f64 = (1..3).map(|p| MASS * G * positions[p * dims + 1]).sum();
    Sample {
        t,
        q: positions[dims..].to_vec(),
        v: velocities[dims..].to_vec(),
        positions,
        velocities,
        elements,
        energy: Energy {
            kinetic,
            elastic,
            gravity,
            external: 0.0,
        },
        work: 0.25 * t,
        momentum: None,
        body: None,
        deployment: None,
    }
}

pub fn times() -> Vec<f64> {
    (0..N_SAMPLES).map(|i| i as f64 * DT).collect()
}

pub fn record(dims: usize) -> RunRecord {
    let samples: Vec<Sample> = times().into_iter().map(|t| sample(t, dims)).collect();
    RunRecord {
        model: "swinging-chain".into(),
        dimensions: dims,
        point_names: vec!["pin".into(), "n1".into(), "tip".into()],
        element_names: vec!["e0".into(), "e1".into()],
        element_ends: vec![(0, 1), (1, 2)],
        stats: Stats {
            accepted_steps: 1234,
            rejected_steps: 56,
            rhs_evaluations: 7890,
            events_located: 3,
            smallest_step: 1e-7,
            largest_step: 2.5e-3,
            wall_time_s: 0.125,
        },
        audit: EnergyAudit {
            initial_total: samples[0].total(),
            max_abs_drift: 3e-9,
            max_drift_time: 1.5,
            relative_to_peak_kinetic: 1e-9,
            peak_kinetic: 3.0,
            final_drift: -1e-9,
        },
        samples,
        outcome: Outcome::Completed,
        statics: Some(StaticReport {
            iterations: 4,
            residual: 1e-10,
            held: vec!["pin".into()],
            ..Default::default()
        }),
        peaks: None,
        deploy_layout: None,
        deployment: None,
    }
}

/// A run that blew up at t = 2.005 s: samples up to 2 s, the last one bad.
pub fn diverged(dims: usize) -> RunRecord {
    let mut r = record(dims);
    r.samples.truncate(201);
    let last = r.samples.last_mut().unwrap();
    last.positions[2 * dims] = f64::NAN;
    last.velocities[2 * dims] = f64::INFINITY;
    r.outcome = Outcome::Diverged {
        t: 2.005,
        point: Some("tip".into()),
        reason: "state is not finite".into(),
    };
    r
}
