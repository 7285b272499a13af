//! Libration of a tethered dumbbell in a circular 400 km orbit (issue 3): a
//! heavy spacecraft (1e5 kg, isotropic inertia, the tether attached at its
//! centre of mass, so the tether exerts no torque and gravity none either)
//! and a 1 kg payload on a massless one-element tether, released at rest in
//! the orbital axes.
//!
//! In the orbital frame (Hill's equations, x radial, y along track, z
//! normal, orbit rate Ω) a payload of mass m on a spring of stiffness k and
//! rest length l hangs at the stretched radial equilibrium L,
//! k (L − l) = 3 Ω² m L. Linearised about it, with K = k/m:
//!
//! - out of plane (roll): z̈ = −Ω² z − (T/(m L)) z = −4 Ω² z, at 2 Ω
//!   whatever K;
//! - in plane: ξ̈ − 2Ω η̇ + (K − 3Ω²) ξ = 0, η̈ + 2Ω ξ̇ + 3Ω² η = 0, whose
//!   frequencies are the roots of ω⁴ − (K + 4Ω²) ω² + 3Ω² (K − 3Ω²) = 0;
//!   for a nearly rigid tether (K ≫ Ω²) the pitch root is √3 Ω (1 −
//!   7Ω²/(2K) + …), the other the axial mode √K.
//!
//! Hill's equations drop O(L/R) ≈ 1.5e-4 and the payload's share of the
//! orbit, O(m/M) = 1e-5, both far below the tolerances.

mod common;
use common::body::*;
use tros_runtime::{Outcome, RunRecord};

const BODY_MASS: f64 = 1e5;
const PAYLOAD_MASS: f64 = 1.0;
/// Stretched equilibrium length (m).
const L: f64 = 1000.0;

/// The orbit rate of a circular orbit at 400 km with the spec's constants.
fn orbit_rate() -> f64 {
    let mu = tros_spec::GAMMA * tros_spec::EARTH_MASS;
    let r = tros_spec::EARTH_RADIUS + 400e3;
    (mu / (r * r * r)).sqrt()
}

struct Dumbbell<'a> {
    formulation: &'a str,
    attitude: &'a str,
    /// K / Ω².
    stiffness: f64,
    /// Initial payload position relative to the spacecraft, orbital axes.
    position: [f64; 3],
    t_end: f64,
    interval: f64,
}

impl Dumbbell<'_> {
    fn spec(&self) -> String {
        let w = orbit_rate();
        let k_over_m = self.stiffness * w * w;
        // k (L − l) = 3 Ω² m L with k = EA/l: l = L (K − 3Ω²)/K, EA = K m l.
        let rest = L * (k_over_m - 3.0 * w * w) / k_over_m;
        let ea = k_over_m * PAYLOAD_MASS * rest;
        format!(
            r#"
[model]
name = "dumbbell"
dimensions = 3
formulation = "{formulation}"
[gravity]
central = {{}}
[[body]]
name = "sat"
mass = {BODY_MASS:?}
principal_moments = [1e5, 1e5, 1e5]
attachments = {{ hook = [0.0, 0.0, 0.0] }}
attitude = "{attitude}"
attitude_relative_to = "orbital"
orbit = {{ altitude = 400e3, inclination_deg = 51.6 }}
angular_velocity = "orbital"
[[node]]
name = "payload"
mass = {PAYLOAD_MASS:?}
relative_to = "sat"
axes = "orbital"
position = {position:?}
[[tether]]
name = "tether"
from = "sat.hook"
to = "payload"
elements = 1
rest_length = {rest:?}
axial_stiffness = {ea:?}
mass_per_length = 0.0
[solver]
method = "dop853"
t_end = {t_end:?}
atol = 1e-9
rtol = 1e-11
[output]
interval = {interval:?}
shape_times = [0.0]
plots = false
"#,
            formulation = self.formulation,
            attitude = self.attitude,
            position = self.position,
            t_end = self.t_end,
            interval = self.interval,
        )
    }

    /// The run and the payload's place relative to the spacecraft in the
    /// orbital axes of the spacecraft's state, at every sample.
    fn run(&self) -> (RunRecord, Vec<(f64, [f64; 3])>, f64) {
        let (system, record, wall) = run_spec_with(&self.spec(), true);
        assert_eq!(record.outcome, Outcome::Completed, "{:?}", record.outcome);
        let p = system
            .points
            .iter()
            .position(|p| p.name == "payload")
            .unwrap();
        let rel = record
            .samples
            .iter()
            .map(|s| {
                let b = s.body.expect("body state");
                let x = [
                    s.positions[3 * p],
                    s.positions[3 * p + 1],
                    s.positions[3 * p + 2],
                ];
                (s.t, components(&orbital_axes(&b), sub(x, b.position)))
            })
            .collect();
        (record, rel, wall)
    }
}

/// Times where `y` crosses zero, by linear interpolation between samples
/// (a sinusoid is straight at its zeros: the interpolation error is
/// O(h³ ω³), h = sample interval).
fn zero_crossings(t: &[f64], y: &[f64]) -> Vec<f64> {
    let mut out = Vec::new();
    for i in 1..y.len() {
        if y[i - 1] == 0.0 {
            out.push(t[i - 1]);
        } else if y[i - 1] * y[i] < 0.0 {
            out.push(t[i - 1] + (t[i] - t[i - 1]) * y[i - 1] / (y[i - 1] - y[i]));
        }
    }
    out
}

/// Period from the first and last zero crossings (two per period).
fn period(t: &[f64], y: &[f64]) -> (f64, usize) {
    let z = zero_crossings(t, y);
    assert!(z.len() >= 5, "only {} zero crossings", z.len());
    (
        2.0 * (z[z.len() - 1] - z[0]) / (z.len() - 1) as f64,
        z.len(),
    )
}

fn rigid_case(formulation: &str, attitude: &str) {
    let w = orbit_rate();
    let orbit = std::f64::consts::TAU / w;
    // K = 1e5 Ω²: the pitch root is √3 Ω (1 − 3.5e-5); the axial mode is at
    // 316 Ω (a 17.5 s period).
    let stiffness = 1e5;
    let a0 = 2f64.to_radians();
    let pitch_expected = std::f64::consts::TAU / (3f64.sqrt() * w);
    let roll_expected = std::f64::consts::TAU / (2.0 * w);
    // Below the spacecraft at 2° from the local vertical, in the orbit plane
    // (pitch) or out of it (roll), at rest in the orbital axes, at the
    // stretched equilibrium length: the axial mode is excited only by the
    // cos² a0 change of the tension, 3e-5 L · (1 − cos² a0) ≈ 4e-5 m.
    let pitch = Dumbbell {
        formulation,
        attitude,
        stiffness,
        position: [-L * a0.cos(), L * a0.sin(), 0.0],
        t_end: 4.0 * pitch_expected,
        interval: 10.0,
    };
    let roll = Dumbbell {
        position: [-L * a0.cos(), 0.0, L * a0.sin()],
        t_end: 4.0 * roll_expected,
        ..pitch
    };
    let (rec_p, rel_p, wall_p) = pitch.run();
    let (rec_r, rel_r, wall_r) = roll.run();
    let t_p: Vec<f64> = rel_p.iter().map(|s| s.0).collect();
    let t_r: Vec<f64> = rel_r.iter().map(|s| s.0).collect();
    // Pitch angle atan2(along-track, −radial); roll angle atan2(normal, −radial).
    let pitch_angle: Vec<f64> = rel_p.iter().map(|(_, x)| x[1].atan2(-x[0])).collect();
    let roll_angle: Vec<f64> = rel_r.iter().map(|(_, x)| x[2].atan2(-x[0])).collect();
    let (tp, np) = period(&t_p, &pitch_angle);
    let (tr, nr) = period(&t_r, &roll_angle);
    let cross_p = rel_p.iter().map(|(_, x)| x[2].abs()).fold(0.0, f64::max);
    let cross_r = rel_r.iter().map(|(_, x)| x[1].abs()).fold(0.0, f64::max);
    let amp_p = pitch_angle.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let amp_r = roll_angle.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    // The tether's length over the pitch run: how much the axial mode moved.
    let lengths: Vec<f64> = rec_p.samples.iter().map(|s| s.elements[0].length).collect();
    let axial = lengths.iter().fold(f64::NEG_INFINITY, |a, &x| a.max(x))
        - lengths.iter().fold(f64::INFINITY, |a, &x| a.min(x));
    // Along the tether, T/m = L (Ω + θ̇)² + Ω² L (3 cos² θ − 1)
    // = L (3 Ω² cos² θ + 2 Ω θ̇ + θ̇²): the Coriolis term 2 Ω θ̇, with
    // θ̇ = √3 Ω a0 at most, swings the tension by ±(2/√3) a0 of its mean
    // and the stretch 3 Ω² m L/k = 3 L/(K/Ω²) with it, quasi-statically.
    let axial_expected = 2.0 * (2.0 / 3f64.sqrt()) * a0 * 3.0 * L / stiffness;
    println!(
        "rigid tether, {formulation}, {attitude}: orbit {orbit:.3} s (Ω = {w:.6e} rad/s)\n  \
         pitch: period {tp:.2} s from {np} zero crossings vs 2π/(√3 Ω) = {pitch_expected:.2} s \
         ({:+.3}%), amplitude {:.3}°, out of plane ≤ {cross_p:.1e} m, \
         tether length range {axial:.4e} m \
         (Coriolis swing of the stretch {axial_expected:.4e} m); {} steps, {wall_p:.2} s\n  \
         roll:  period {tr:.2} s from {nr} zero crossings vs 2π/(2Ω) = {roll_expected:.2} s \
         ({:+.3}%), amplitude {:.3}°, along track ≤ {cross_r:.1e} m; {} steps, {wall_r:.2} s",
        100.0 * (tp / pitch_expected - 1.0),
        amp_p.to_degrees(),
        rec_p.stats.accepted_steps,
        100.0 * (tr / roll_expected - 1.0),
        amp_r.to_degrees(),
        rec_r.stats.accepted_steps,
    );
    // Departures from the linear periods: the finite amplitude,
    // (1 + a0²/4) for the pitch's θ̈ = −(3/2) Ω² sin 2θ (3e-4) and
    // similarly for the roll; finite K (3.5e-5); Hill's O(L/R) (1.5e-4);
    // zero-crossing interpolation (1e-9). 0.5 % is ten times their sum.
    assert!(
        (tp / pitch_expected - 1.0).abs() < 5e-3,
        "pitch period {tp} vs {pitch_expected}"
    );
    assert!(
        (tr / roll_expected - 1.0).abs() < 5e-3,
        "roll period {tr} vs {roll_expected}"
    );
    // The amplitude stays the released one (conservative, no transfer):
    // within 5 % of 2°.
    assert!((amp_p / a0 - 1.0).abs() < 0.05, "pitch amplitude {amp_p}");
    assert!((amp_r / a0 - 1.0).abs() < 0.05, "roll amplitude {amp_r}");
    // The tether's length follows the tension, and the axial mode stays
    // quiet: released at rest at the θ = 0 stretch, 3e-5 L · (1 − cos² a0)
    // = 4e-5 m off the static one at a0, it rings at ±4e-5 m (plus the
    // quasi-static swing's rate, ω_pitch/ω_axial = 1/180 of it, 7e-6 m);
    // O(a0²) terms add 3e-6 m. So the range is the swing ± 1e-4 m.
    assert!(
        (axial - axial_expected).abs() < 1.5e-4,
        "the tether length varied by {axial} m, expected {axial_expected} m"
    );
    // The in-plane motion stays in the plane (symmetry, to rounding).
    assert!(cross_p < 1e-6, "pitch left the orbit plane by {cross_p} m");
}

#[test]
fn rigid_dumbbell_librates_at_root_3_and_2_orbit_rates() {
    rigid_case("body-frame", "quaternion");
}

#[test]
fn rigid_dumbbell_librates_alike_in_the_inertial_formulation_with_euler_angles() {
    rigid_case("inertial", "euler-angles");
}

/// The two frequencies (rad/s, ascending) of a sum of two undamped
/// sinusoids and a constant sampled every `dt`, by Prony's method at lag
/// `m` samples (h = m dt): the differences d_n = x_{n+m} − x_n (free of the
/// constant) obey the recurrence of the palindromic characteristic
/// polynomial (z² − u₁ z + 1)(z² − u₂ z + 1), u_j = 2 cos ω_j h, i.e.
/// d_{n+2m} + d_{n−2m} = c₁ (d_{n+m} + d_{n−m}) − c₂ d_n with c₁ = u₁ + u₂,
/// c₂ = 2 + u₁ u₂, fitted by least squares over every n and channel. Also
/// returns the rms residual of the recurrence relative to the rms of d.
/// Nothing about the expected frequencies goes in; `h` must keep ω h in
/// (0, π) and not too small (the u_j separate from 2 by (ω h)²).
fn two_frequencies(channels: &[Vec<f64>], dt: f64, m: usize) -> ([f64; 2], f64) {
    let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut rows = Vec::new();
    for x in channels {
        let d: Vec<f64> = (0..x.len() - m).map(|n| x[n + m] - x[n]).collect();
        for n in 2 * m..d.len() - 2 * m {
            let y = d[n + 2 * m] + d[n - 2 * m];
            let p = d[n + m] + d[n - m];
            let q = -d[n];
            a11 += p * p;
            a12 += p * q;
            a22 += q * q;
            b1 += p * y;
            b2 += q * y;
            rows.push((y, p, q, d[n]));
        }
    }
    let det = a11 * a22 - a12 * a12;
    let c1 = (b1 * a22 - b2 * a12) / det;
    let c2 = (a11 * b2 - a12 * b1) / det;
    let (mut res, mut sig) = (0.0, 0.0);
    for (y, p, q, d) in rows {
        res += (y - c1 * p - c2 * q).powi(2);
        sig += d * d;
    }
    // u² − c₁ u + (c₂ − 2) = 0.
    let disc = (c1 * c1 - 4.0 * (c2 - 2.0)).sqrt();
    let h = m as f64 * dt;
    let w = [(c1 + disc) / 2.0, (c1 - disc) / 2.0].map(|u: f64| (u / 2.0).acos() / h);
    ([w[0].min(w[1]), w[0].max(w[1])], (res / sig).sqrt())
}

#[test]
fn elastic_dumbbell_has_the_two_in_plane_frequencies_of_hills_equations() {
    let w = orbit_rate();
    for (formulation, stiffness) in [
        ("body-frame", 6.0),
        ("body-frame", 10.0),
        ("body-frame", 20.0),
        ("inertial", 10.0),
    ] {
        let k = stiffness * w * w;
        // ω⁴ − (K + 4Ω²) ω² + 3Ω² (K − 3Ω²) = 0.
        let b = k + 4.0 * w * w;
        let c = 3.0 * w * w * (k - 3.0 * w * w);
        let root = (b * b - 4.0 * c).sqrt();
        let expected = [((b - root) / 2.0).sqrt(), ((b + root) / 2.0).sqrt()];
        let slow = std::f64::consts::TAU / expected[0];
        // From the stretched equilibrium, 2 m off radially (down), along
        // track and out of plane, at rest in the orbital axes: both
        // in-plane modes and the roll.
        let dumbbell = Dumbbell {
            formulation,
            attitude: "quaternion",
            stiffness,
            position: [-L - 2.0, 2.0, 2.0],
            t_end: 6.0 * slow,
            interval: 20.0,
        };
        let (rec, rel, wall) = dumbbell.run();
        let radial: Vec<f64> = rel.iter().map(|(_, x)| x[0]).collect();
        let along: Vec<f64> = rel.iter().map(|(_, x)| x[1]).collect();
        let normal: Vec<f64> = rel.iter().map(|(_, x)| x[2]).collect();
        let times: Vec<f64> = rel.iter().map(|(t, _)| *t).collect();
        let (roll, n_roll) = period(&times, &normal);
        let roll_expected = std::f64::consts::TAU / (2.0 * w);
        // Lag h = 460 s = T_orbit/12: ω h from 0.5 to 2.5 rad for the
        // frequencies here (Ω to 4.7 Ω), well inside (0, π).
        let lag = 23;
        let (measured, residual) = two_frequencies(&[radial, along], dumbbell.interval, lag);
        let err = [
            measured[0] / expected[0] - 1.0,
            measured[1] / expected[1] - 1.0,
        ];
        println!(
            "elastic tether, {formulation}, K = {stiffness} Ω²: ω = {:.5} Ω, {:.5} Ω measured (Prony over 6 slow \
             periods, residual {residual:.1e}) vs {:.5} Ω, {:.5} Ω from the quartic \
             ({:+.3}%, {:+.3}%); roll period {roll:.2} s ({n_roll} zero crossings) vs π/Ω = \
             {roll_expected:.2} s ({:+.3}%); {} steps, {wall:.2} s",
            measured[0] / w,
            measured[1] / w,
            expected[0] / w,
            expected[1] / w,
            100.0 * err[0],
            100.0 * err[1],
            100.0 * (roll / roll_expected - 1.0),
            rec.stats.accepted_steps,
        );
        // Hill's linearisation drops O(L/R) = 1.5e-4 and the amplitude's
        // O((2 m/L)²); the fit is exact for two sinusoids and a constant.
        // 1 % as asked, with a wide margin.
        assert!(err[0].abs() < 0.01 && err[1].abs() < 0.01, "{err:?}");
        // The residual is the motion's departure from two sinusoids: the
        // harmonics of the quadratic terms, in proportion to the amplitude
        // (for K = 6 Ω²: 1.3e-3 at 2 m, 6.7e-3 at 10 m).
        assert!(residual < 0.02, "not two sinusoids: residual {residual}");
        // Out of plane, 2 Ω whatever the stiffness (as for the rigid tether).
        assert!(
            (roll / roll_expected - 1.0).abs() < 5e-3,
            "roll period {roll} vs {roll_expected}"
        );
    }
}

#[test]
fn prony_recovers_two_known_frequencies() {
    // The fit on synthetic data of the same make (two sinusoids of unequal
    // amplitudes and phases, a constant, 20 s samples, lag 460 s).
    let (w1, w2) = (1.3e-3, 4.1e-3);
    let t: Vec<f64> = (0..2000).map(|i| 20.0 * i as f64).collect();
    let x: Vec<f64> = t
        .iter()
        .map(|t| 7.0 + 3.0 * (w1 * t + 0.3).sin() + 0.5 * (w2 * t - 1.0).cos())
        .collect();
    let y: Vec<f64> = t
        .iter()
        .map(|t| -2.0 + 1.0 * (w1 * t).cos() + 2.0 * (w2 * t + 0.7).sin())
        .collect();
    let (w, residual) = two_frequencies(&[x, y], 20.0, 23);
    println!("prony: {w:?} for [{w1}, {w2}], residual {residual:.1e}");
    assert!((w[0] / w1 - 1.0).abs() < 1e-9 && (w[1] / w2 - 1.0).abs() < 1e-9);
    assert!(residual < 1e-9);
}
