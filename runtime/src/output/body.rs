//! What a run with a rigid body adds to the outputs, computed from the
//! samples: the orbital frame of the body at each sample, the points in it,
//! the body's attitude in several forms, the libration angles of every tether
//! and the momentum audit.
//!
//! Conventions (also in the crate README's outputs table):
//! - The **orbital frame** at a sample has its origin at the body's reference
//!   point `O` and the axes of [`tros_spec::attitude::orbital_axes`] of `O`'s
//!   position `R` and velocity `V` at that sample: `C` has the rows
//!   `e_r = R/|R|` (radial, outward), `e_t = e_n × e_r` (along-track),
//!   `e_n = R×V/|R×V|` (cross-track, orbit normal). A point `X` has orbital
//!   coordinates `x = C (X − R)`, so `X = R + Cᵀ x`. Where `R × V = 0` there
//!   is no orbital frame; its values are NaN.
//! - **Attitude**: the quaternion (scalar first) of the body → inertial
//!   rotation, `Λᵀ = R(q)` ([`tros_spec::attitude::quaternion_matrix`]); its
//!   sign is chosen with `q₀ ≥ 0` at the first sample and then continuous
//!   (`q(t)·q(t−) ≥ 0`). Euler angles are the paper's (`Λ = Rx(θ₁)·Rz(θ₃)·Ry(θ₂)`),
//!   of `Λ` (inertial → body) and of `Λ Cᵀ` (orbital → body components), in
//!   degrees; `θ₁` and `θ₂` are unwrapped (continuous in time, starting in
//!   `(−180°, 180°]`), `θ₃ ∈ [−90°, 90°]`.
//! - **Libration** of a tether: its chord `d = C (X_to − X_from)` from its
//!   `from` end to its `to` end. The reference vertical is the nadir `−e_r`
//!   when the chord points toward the Earth at the first sample
//!   (`d_r ≤ 0`), else the zenith `+e_r`; the in-plane (pitch) angle is
//!   `atan2(d_t, ∓d_r)` — 0 along the reference vertical, positive ahead
//!   (along-track), unwrapped; the out-of-plane (roll) angle is
//!   `atan2(d_n, hypot(d_r, d_t))` ∈ [−90°, 90°].

use serde::{Deserialize, Serialize};
use tros_spec::attitude::{self, Mat3};

use crate::record::{RunRecord, Sample};

/// Whether the record is of a model with a rigid body.
pub(crate) fn has_body(r: &RunRecord) -> bool {
    r.samples.first().is_some_and(|s| s.body.is_some())
}

/// Whether the orbital frame is defined at the first sample (a body on an
/// orbit, not at rest or falling straight).
pub(crate) fn has_orbit(r: &RunRecord) -> bool {
    r.samples.first().is_some_and(|s| frame(s).axes.is_some())
}

/// The orbital frame at one sample.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Frame {
    /// `R`, the body's reference point `O` (inertial).
    pub origin: [f64; 3],
    /// `C` (rows `e_r`, `e_t`, `e_n`), where defined.
    pub axes: Option<Mat3>,
}

impl Frame {
    /// `C (X − R)`: orbital coordinates of the inertial point `x`, NaN where
    /// the frame is undefined.
    pub fn coords(&self, x: [f64; 3]) -> [f64; 3] {
        self.vector(sub(x, self.origin))
    }
    /// `C d`: orbital components of the inertial vector `d`.
    pub fn vector(&self, d: [f64; 3]) -> [f64; 3] {
        match &self.axes {
            Some(c) => attitude::apply(c, d),
            None => [f64::NAN; 3],
        }
    }
}

/// The orbital frame of the body at sample `s` (NaN origin without a body).
pub(crate) fn frame(s: &Sample) -> Frame {
    match &s.body {
        Some(b) => Frame {
            origin: b.position,
            axes: attitude::orbital_axes(b.position, b.velocity),
        },
        None => Frame {
            origin: [f64::NAN; 3],
            axes: None,
        },
    }
}

/// Inertial position of point `p` (the record is 3-D when it has a body).
pub(crate) fn point(s: &Sample, p: usize) -> [f64; 3] {
    [
        s.positions[3 * p],
        s.positions[3 * p + 1],
        s.positions[3 * p + 2],
    ]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `Λ` of a [`crate::BodyState`] (row-major nine) as a matrix.
fn matrix(m: &[f64; 9]) -> Mat3 {
    [[m[0], m[1], m[2]], [m[3], m[4], m[5]], [m[6], m[7], m[8]]]
}

/// `a` (degrees) shifted by a multiple of 360° to lie within 180° of `prev`.
fn unwrap_deg(prev: Option<f64>, a: f64) -> f64 {
    match prev {
        Some(p) if p.is_finite() && a.is_finite() => a + 360.0 * ((p - a) / 360.0).round(),
        _ => a,
    }
}

/// The body's attitude at one sample, in the forms `body.csv` writes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct Attitude {
    /// Unit quaternion, scalar first, body → inertial.
    pub quaternion: [f64; 4],
    /// The paper's angles of `Λ`, degrees.
    pub euler_deg: [f64; 3],
    /// The paper's angles of `Λ Cᵀ` (relative to the orbital axes), degrees.
    pub orbital_euler_deg: [f64; 3],
}

/// The attitude at every sample (empty without a body), continuous in time
/// as the module docs say.
#[cfg(test)]
pub(crate) fn attitudes(r: &RunRecord) -> Vec<Attitude> {
    let mut track = AttitudeTrack::default();
    let mut out = Vec::with_capacity(r.samples.len());
    for s in &r.samples {
        match track.next(s) {
            Some(a) => out.push(a),
            None => return Vec::new(),
        }
    }
    out
}

/// The attitude sample by sample: continuity needs only the previous one.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct AttitudeTrack {
    prev: Option<Attitude>,
}

impl AttitudeTrack {
    /// The attitude at `s` (None without a body).
    pub(crate) fn next(&mut self, s: &Sample) -> Option<Attitude> {
        let b = s.body.as_ref()?;
        let lambda = matrix(&b.rotation);
        let mut q = if lambda.iter().flatten().all(|x| x.is_finite()) {
            attitude::matrix_to_quaternion(&lambda)
        } else {
            [f64::NAN; 4]
        };
        let deg = |a: [f64; 3]| a.map(f64::to_degrees);
        let mut euler = deg(attitude::matrix_to_euler(&lambda));
        let mut orbital = match frame(s).axes {
            Some(c) => deg(attitude::matrix_to_euler(&attitude::mat_mul(
                &lambda,
                &attitude::transpose(&c),
            ))),
            None => [f64::NAN; 3],
        };
        if let Some(prev) = &self.prev {
            let dot: f64 = q.iter().zip(prev.quaternion).map(|(a, b)| a * b).sum();
            if dot < 0.0 {
                q = q.map(|x| -x);
            }
            for k in 0..2 {
                euler[k] = unwrap_deg(Some(prev.euler_deg[k]), euler[k]);
                orbital[k] = unwrap_deg(Some(prev.orbital_euler_deg[k]), orbital[k]);
            }
        }
        let a = Attitude {
            quaternion: q,
            euler_deg: euler,
            orbital_euler_deg: orbital,
        };
        self.prev = Some(a);
        Some(a)
    }
}

/// A tether of the record: its elements (consecutive, named `<tether>#k`)
/// and its end points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Tether {
    pub name: String,
    /// Point index of its `from` end (the start of its first element).
    pub from: usize,
    /// Point index of its `to` end (the end of its last element).
    pub to: usize,
}

/// The tethers, from the element names `<tether>#k` (consecutive elements
/// with the same `<tether>`) and their ends; an element whose name has no
/// `#k` is a tether of its own. Empty without element ends.
pub(crate) fn tethers(r: &RunRecord) -> Vec<Tether> {
    let mut out: Vec<Tether> = Vec::new();
    let mut last_name: Option<&str> = None;
    for (name, &(a, b)) in r.element_names.iter().zip(&r.element_ends) {
        let tether = match name.rsplit_once('#') {
            Some((t, k)) if !k.is_empty() && k.bytes().all(|c| c.is_ascii_digit()) => t,
            _ => name.as_str(),
        };
        match out.last_mut() {
            Some(t) if last_name == Some(tether) && t.to == a => t.to = b,
            _ => out.push(Tether {
                name: tether.to_string(),
                from: a,
                to: b,
            }),
        }
        last_name = Some(tether);
    }
    out
}

/// Libration of one tether: per sample `(in_plane_deg, out_of_plane_deg,
/// chord length m)`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Libration {
    pub tether: Tether,
    /// The reference vertical is the nadir (`−e_r`); else the zenith.
    pub toward_earth: bool,
    pub rows: Vec<[f64; 3]>,
}

/// The libration angles of every tether at every sample (conventions in the
/// module docs); empty without a body.
pub(crate) fn librations(r: &RunRecord) -> Vec<Libration> {
    if !has_body(r) {
        return Vec::new();
    }
    let mut track = LibrationTrack::new(tethers(r));
    let mut rows: Vec<Vec<[f64; 3]>> = vec![Vec::with_capacity(r.samples.len()); track.len()];
    for s in &r.samples {
        for (out, row) in rows.iter_mut().zip(track.next(s)) {
            out.push(*row);
        }
    }
    track
        .tethers
        .iter()
        .zip(rows)
        .zip(&track.toward_earth)
        .map(|((tether, rows), toward)| Libration {
            tether: tether.clone(),
            toward_earth: toward.unwrap_or(true),
            rows,
        })
        .collect()
}

/// Libration angles sample by sample: the reference vertical of a tether is
/// fixed at the first sample where its chord has a finite radial component,
/// the in-plane angle unwrapped from the previous sample's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct LibrationTrack {
    pub tethers: Vec<Tether>,
    pub toward_earth: Vec<Option<bool>>,
    prev_in_plane: Vec<Option<f64>>,
    rows: Vec<[f64; 3]>,
}

impl LibrationTrack {
    pub(crate) fn new(tethers: Vec<Tether>) -> Self {
        let n = tethers.len();
        LibrationTrack {
            tethers,
            toward_earth: vec![None; n],
            prev_in_plane: vec![None; n],
            rows: vec![[0.0; 3]; n],
        }
    }
    pub(crate) fn len(&self) -> usize {
        self.tethers.len()
    }
    /// `(in_plane_deg, out_of_plane_deg, chord length m)` of every tether at `s`.
    pub(crate) fn next(&mut self, s: &Sample) -> &[[f64; 3]] {
        let f = frame(s);
        for (i, tether) in self.tethers.iter().enumerate() {
            let d = sub(point(s, tether.to), point(s, tether.from));
            let [d_r, d_t, d_n] = f.vector(d);
            if self.toward_earth[i].is_none() && d_r.is_finite() {
                self.toward_earth[i] = Some(d_r <= 0.0);
            }
            let sign = if self.toward_earth[i].unwrap_or(true) {
                -1.0
            } else {
                1.0
            };
            let in_plane = d_t.atan2(sign * d_r).to_degrees();
            let in_plane = unwrap_deg(self.prev_in_plane[i], in_plane);
            self.prev_in_plane[i] = Some(in_plane);
            let out_of_plane = d_n.atan2(d_r.hypot(d_t)).to_degrees();
            self.rows[i] = [in_plane, out_of_plane, attitude::norm(d)];
        }
        &self.rows
    }
}

/// Change of one momentum vector over the output samples.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct MomentumDrift {
    /// At the first sample.
    pub initial: [f64; 3],
    /// max over the samples of `|m(t) − m(0)|` (Euclidean norm).
    pub max_abs_change: f64,
    /// Time where it occurred.
    pub max_change_time: f64,
    /// `max_abs_change / |m(0)|` (null in JSON when `m(0) = 0`).
    pub relative: f64,
    /// `|m(t_last) − m(0)|`.
    pub final_change: f64,
}

/// Momentum audit of a run over its output samples. Angular momentum is about
/// the inertial origin: conserved in a central field centred there or without
/// gravity; linear momentum only without gravity.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct MomentumAudit {
    /// `p` (kg m/s).
    pub linear: MomentumDrift,
    /// `H` about the origin (kg m²/s).
    pub angular: MomentumDrift,
}

/// The momentum audit of `r`, if its samples carry momentum.
pub fn momentum_audit(r: &RunRecord) -> Option<MomentumAudit> {
    let mut track = MomentumTrack::default();
    for s in &r.samples {
        track.next(s);
    }
    track.audit()
}

/// The momentum audit sample by sample (its reference is the first sample).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct MomentumTrack {
    audit: Option<MomentumAudit>,
}

impl MomentumTrack {
    pub(crate) fn next(&mut self, s: &Sample) {
        let Some(m) = &s.momentum else { return };
        let audit = self.audit.get_or_insert_with(|| MomentumAudit {
            linear: MomentumDrift {
                initial: m.linear,
                ..Default::default()
            },
            angular: MomentumDrift {
                initial: m.angular,
                ..Default::default()
            },
        });
        for (d, x) in [
            (&mut audit.linear, m.linear),
            (&mut audit.angular, m.angular),
        ] {
            let change = attitude::norm(sub(x, d.initial));
            if change > d.max_abs_change || (change.is_nan() && !d.max_abs_change.is_nan()) {
                d.max_abs_change = change;
                d.max_change_time = s.t;
            }
            d.final_change = change;
        }
    }
    /// The audit so far (None before a sample with momentum).
    pub(crate) fn audit(&self) -> Option<MomentumAudit> {
        self.audit.map(|mut a| {
            for d in [&mut a.linear, &mut a.angular] {
                d.relative = d.max_abs_change / attitude::norm(d.initial);
            }
            a
        })
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::model::{BodyState, ElementState, Momentum};
    use crate::record::{EnergyAudit, Outcome, Stats};
    use attitude::{apply_transpose, euler_matrix, mat_mul, orbital_axes, quaternion_matrix};

    const RADIUS: f64 = 7.0e6;
    const RATE: f64 = 1.0e-3;
    const INCLINATION: f64 = 0.9;
    const LENGTH: f64 = 500.0;

    /// Position and velocity on a circular inclined orbit at time `t`.
    fn orbit(t: f64) -> ([f64; 3], [f64; 3]) {
        let (s, c) = (RATE * t).sin_cos();
        let (si, ci) = INCLINATION.sin_cos();
        (
            [RADIUS * c, RADIUS * s * ci, RADIUS * s * si],
            [
                -RADIUS * RATE * s,
                RADIUS * RATE * c * ci,
                RADIUS * RATE * c * si,
            ],
        )
    }

    /// The attitude relative to the orbital axes at `t` (radians).
    pub(crate) fn relative_angles(t: f64) -> [f64; 3] {
        [
            0.2 * (1e-3 * t).sin(),
            0.1 * (2e-3 * t).cos(),
            -0.3 * (1.5e-3 * t).sin(),
        ]
    }

    /// In-plane angle of the `up` tether: tumbling, several turns.
    fn up_angle(t: f64) -> f64 {
        0.1 + 0.05 * t
    }
    const UP_ROLL: f64 = 0.2;

    /// In-plane angle of the `down` tether: librating.
    fn down_angle(t: f64) -> f64 {
        -0.3 * (0.01 * t).cos()
    }

    /// A body on an orbit with an attachment 2 m above `O`, a two-element
    /// tether `up` from it toward the zenith, tumbling in the orbit plane
    /// tilted 0.2 rad out of it, and a one-element tether `down` toward the
    /// nadir librating in the plane. Points: boom, up[1], payload, low.
    pub(crate) fn orbiting(n: usize, dt: f64) -> RunRecord {
        let samples = (0..n)
            .map(|i| {
                let t = i as f64 * dt;
                let (r, v) = orbit(t);
                let c = orbital_axes(r, v).unwrap();
                let lambda = mat_mul(&euler_matrix(relative_angles(t)), &c);
                let at = |x: [f64; 3]| {
                    let d = apply_transpose(&c, x);
                    [r[0] + d[0], r[1] + d[1], r[2] + d[2]]
                };
                let (a, b) = (up_angle(t), UP_ROLL);
                let up = [
                    LENGTH * a.cos() * b.cos(),
                    LENGTH * a.sin() * b.cos(),
                    LENGTH * b.sin(),
                ];
                let d = down_angle(t);
                let boom = [2.0, 0.0, 0.0];
                let points = [
                    boom,
                    [2.0 + up[0] / 2.0, up[1] / 2.0, up[2] / 2.0],
                    [2.0 + up[0], up[1], up[2]],
                    [2.0 - LENGTH * d.cos(), LENGTH * d.sin(), 0.0],
                ];
                let positions: Vec<f64> = points.iter().flat_map(|&x| at(x)).collect();
                Sample {
                    t,
                    q: vec![],
                    v: vec![],
                    velocities: vec![0.0; positions.len()],
                    positions,
                    elements: vec![ElementState::default(); 3],
                    energy: Default::default(),
                    work: 0.0,
                    momentum: Some(Momentum {
                        linear: [3.0 * t, 4.0, 0.0],
                        angular: [0.0, 0.0, 10.0 + 1e-3 * (t - 1.0).abs()],
                    }),
                    body: Some(BodyState {
                        position: r,
                        velocity: v,
                        rotation: lambda.concat().try_into().unwrap(),
                        angular_velocity: [0.0, 0.0, RATE],
                    }),
                    deployment: None,
                }
            })
            .collect();
        RunRecord {
            model: "orbiting".into(),
            dimensions: 3,
            point_names: ["sat.boom", "up[1]", "payload", "low"]
                .map(String::from)
                .to_vec(),
            element_names: ["up#1", "up#2", "down#1"].map(String::from).to_vec(),
            element_ends: vec![(0, 1), (1, 2), (0, 3)],
            samples,
            stats: Stats::default(),
            audit: EnergyAudit::default(),
            outcome: Outcome::Completed,
            statics: None,
            peaks: None,
            deploy_layout: None,
            deployment: None,
        }
    }

    #[test]
    fn tethers_group_their_elements() {
        let r = orbiting(2, 1.0);
        let t = tethers(&r);
        assert_eq!(
            t,
            vec![
                Tether {
                    name: "up".into(),
                    from: 0,
                    to: 2
                },
                Tether {
                    name: "down".into(),
                    from: 0,
                    to: 3
                }
            ]
        );
    }

    #[test]
    fn orbital_coordinates_invert_the_inertial_positions() {
        let r = orbiting(3, 100.0);
        let s = &r.samples[2];
        let f = frame(s);
        let x = f.coords(point(s, 0));
        for (a, b) in x.iter().zip([2.0, 0.0, 0.0]) {
            assert!((a - b).abs() < 1e-8, "{x:?}");
        }
    }

    #[test]
    fn attitude_forms_agree_and_stay_continuous_over_an_orbit() {
        // an orbit (2π/RATE ≈ 6283 s) in 80 s steps
        let r = orbiting(80, 80.0);
        let att = attitudes(&r);
        assert_eq!(att.len(), 80);
        assert!(att[0].quaternion[0] >= 0.0);
        for (i, (s, a)) in r.samples.iter().zip(&att).enumerate() {
            let lambda = matrix(&s.body.unwrap().rotation);
            let from_q = quaternion_matrix(a.quaternion);
            let from_euler = euler_matrix(a.euler_deg.map(f64::to_radians));
            for k in 0..3 {
                for l in 0..3 {
                    assert!((from_q[k][l] - lambda[k][l]).abs() < 1e-12);
                    assert!((from_euler[k][l] - lambda[k][l]).abs() < 1e-12);
                }
            }
            let rel = relative_angles(s.t).map(f64::to_degrees);
            for k in 0..3 {
                assert!(
                    (a.orbital_euler_deg[k] - rel[k]).abs() < 1e-9,
                    "{a:?} vs {rel:?}"
                );
            }
            if i > 0 {
                let p = &att[i - 1];
                let dot: f64 = a
                    .quaternion
                    .iter()
                    .zip(p.quaternion)
                    .map(|(x, y)| x * y)
                    .sum();
                assert!(dot > 0.9, "quaternion jumps at t = {}", s.t);
                for k in 0..2 {
                    assert!(
                        (a.euler_deg[k] - p.euler_deg[k]).abs() < 30.0,
                        "θ{} jumps: {:?} {:?}",
                        k + 1,
                        p,
                        a
                    );
                }
            }
        }
        // the body turned once with the orbit, so some angle went past ±180°
        // and q0 changed sign
        assert!(att.iter().any(|a| a.quaternion[0] < -0.5));
        assert!(att
            .iter()
            .any(|a| a.euler_deg[..2].iter().any(|x| x.abs() > 180.0)));
    }

    #[test]
    fn libration_measures_from_the_nearer_vertical_and_unwraps() {
        let r = orbiting(200, 1.0); // `up` turns 10 rad
        let l = librations(&r);
        assert_eq!(l.len(), 2);
        let (up, down) = (&l[0], &l[1]);
        assert!(!up.toward_earth && down.toward_earth);
        for (s, (u, d)) in r.samples.iter().zip(up.rows.iter().zip(&down.rows)) {
            assert!(
                (u[0] - up_angle(s.t).to_degrees()).abs() < 1e-6,
                "{} {u:?}",
                s.t
            );
            assert!((u[1] - UP_ROLL.to_degrees()).abs() < 1e-6);
            assert!((u[2] - LENGTH).abs() < 1e-6);
            assert!((d[0] - down_angle(s.t).to_degrees()).abs() < 1e-6);
            assert!(d[1].abs() < 1e-6);
        }
        assert!(up.rows.last().unwrap()[0] > 360.0);
    }

    #[test]
    fn a_body_run_writes_its_tables_and_plots() {
        use crate::output::{write_run, OutputError, OutputOptions};
        let r = orbiting(200, 1.0);
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("o");
        let opts = OutputOptions {
            plots: true,
            shape_times: vec![],
            nodes: None,
        };
        let written = write_run(&r, &out, &opts).unwrap();
        let names: Vec<String> = written
            .files
            .iter()
            .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        for f in [
            "body.csv",
            "orbital.csv",
            "libration.csv",
            "orbital-shape.png",
            "orbital-shape.svg",
            "libration.png",
            "libration.svg",
        ] {
            assert!(names.iter().any(|n| n == f), "{f} not in {names:?}");
        }
        let lines = |f: &str| {
            std::fs::read_to_string(out.join(f))
                .unwrap()
                .lines()
                .count()
        };
        assert_eq!(lines("body.csv"), 201);
        assert_eq!(lines("orbital.csv"), 1 + 200 * 4);
        assert_eq!(lines("libration.csv"), 1 + 200 * 2);
        let energy = std::fs::read_to_string(out.join("energy.csv")).unwrap();
        assert!(energy.starts_with("t,kinetic,elastic,gravity,work,total,px,py,pz,hx,hy,hz\n"));
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["libration"][0]["reference"], "zenith");
        assert_eq!(summary["libration"][1]["reference"], "nadir");
        assert_eq!(summary["momentum_audit"]["linear"]["max_abs_change"], 597.0);

        // a body needs three dimensions, and every sample its state
        let mut flat = r.clone();
        flat.dimensions = 2;
        flat.samples
            .iter_mut()
            .for_each(|s| s.positions.truncate(8));
        flat.samples
            .iter_mut()
            .for_each(|s| s.velocities.truncate(8));
        let e = write_run(&flat, &out, &opts).unwrap_err();
        assert!(matches!(e, OutputError::InvalidRecord(_)), "{e}");
        let mut mixed = r.clone();
        mixed.samples[5].body = None;
        let e = write_run(&mixed, &out, &opts).unwrap_err();
        assert!(e.to_string().contains("t = 5 lacks a body state"), "{e}");
        let mut mixed = r;
        mixed.samples[7].momentum = None;
        let e = write_run(&mixed, &out, &opts).unwrap_err();
        assert!(e.to_string().contains("t = 7 lacks momentum"), "{e}");
    }

    #[test]
    fn momentum_audit_over_the_samples() {
        let r = orbiting(3, 1.0); // t = 0, 1, 2
        let m = momentum_audit(&r).unwrap();
        assert_eq!(m.linear.initial, [0.0, 4.0, 0.0]);
        assert_eq!(m.linear.max_abs_change, 6.0);
        assert_eq!(m.linear.max_change_time, 2.0);
        assert_eq!(m.linear.relative, 1.5);
        assert_eq!(m.linear.final_change, 6.0);
        // |ΔH| = 1e-3 |t − 1| − 1e-3: 0 at t = 0 and 2, largest at t = 1
        assert!((m.angular.max_abs_change - 1e-3).abs() < 1e-15);
        assert_eq!(m.angular.max_change_time, 1.0);
        assert!((m.angular.relative - 1e-3 / 10.001).abs() < 1e-12);
        assert!(m.angular.final_change.abs() < 1e-15);
        let mut point = r.clone();
        for s in &mut point.samples {
            s.momentum = None;
        }
        assert_eq!(momentum_audit(&point), None);
    }

    #[test]
    fn unwrapping_keeps_angles_continuous() {
        assert_eq!(unwrap_deg(None, 179.0), 179.0);
        assert_eq!(unwrap_deg(Some(179.0), -179.0), 181.0);
        assert_eq!(unwrap_deg(Some(-350.0), 5.0), -355.0);
        assert!(unwrap_deg(Some(1.0), f64::NAN).is_nan());
    }
}
