//! Deployment from a spacecraft (docs/deployment.md): the deployer is a free
//! node, a point mass whose mass includes the stored tether, and every
//! birth is an impulse exchange between it and the newborn node. Checked
//! against what must hold exactly (total mass, linear and angular momentum
//! through every event, the energy ledger) and against the closed forms of
//! `../shared/physics/deployment.md`: two bodies in free space, and
//! exponential deployment in a circular orbit (the steady in-plane angle
//! `sin 2φ₀ = −4c/(3Ω)` upward and downward, and a perturbation decaying as
//! `l₀/l`).

use std::path::Path;

use tros_runtime::simulate::{run, RunOptions};
use tros_runtime::{Model, Outcome, RunRecord, Sample, Triplets};
use tros_spec::System;

mod common;

mod two_body {
    tros_macro::model!("specs/two-body-payout.toml");
}
mod two_body_momentum {
    tros_macro::model!("specs/two-body-momentum.toml");
}
mod orbit {
    tros_macro::model!("specs/orbit-exponential.toml");
}

fn spec_text(path: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(path)).unwrap()
}

fn run_it(system: &System, model: &dyn Model) -> RunRecord {
    // Peaks are not what these tests check (tests/tests/deployment.rs
    // does); locating them doubles the orbital runs' cost.
    let opts = RunOptions {
        no_peaks: true,
        ..RunOptions::default()
    };
    let rec = run(system, model, &opts).unwrap();
    assert_eq!(rec.outcome, Outcome::Completed, "{:?}", rec.outcome);
    rec
}

/// The mass matrix's diagonal at `q` (every block of these models is a
/// point mass's `m I`, the deployer's including its store).
fn masses(model: &dyn Model, q: &[f64], nv: usize) -> Vec<f64> {
    let mut m = Triplets::new(nv);
    model.mass_matrix(q, &mut m);
    let mut d = vec![0.0; nv];
    for &(r, c, x) in &m.entries {
        assert_eq!(r, c, "a point-mass model's mass matrix is diagonal");
        d[r] += x;
    }
    d
}

/// Linear momentum, angular momentum about the origin (z) and the scale
/// `Σ m |x| |v|` they are judged against, in 2-D.
fn momenta(model: &dyn Model, s: &Sample) -> ([f64; 2], f64, f64) {
    let m = masses(model, &s.q, s.v.len());
    let (mut p, mut h, mut scale) = ([0.0; 2], 0.0, 0.0);
    for i in (0..s.v.len()).step_by(2) {
        let (x, v) = (&s.q[i..i + 2], &s.v[i..i + 2]);
        p[0] += m[i] * v[0];
        p[1] += m[i] * v[1];
        h += m[i] * (x[0] * v[1] - x[1] * v[0]);
        scale += m[i] * x[0].hypot(x[1]) * v[0].hypot(v[1]);
    }
    (p, h, scale)
}

fn point(system: &System, name: &str) -> usize {
    system.points.iter().position(|p| p.name == name).unwrap()
}

/// Relative position and velocity of `b` from `a` in a sample (2-D).
fn relative(s: &Sample, a: usize, b: usize) -> ([f64; 2], [f64; 2]) {
    let x = |p: usize, k: usize| s.positions[2 * p + k];
    let v = |p: usize, k: usize| s.velocities[2 * p + k];
    (
        [x(b, 0) - x(a, 0), x(b, 1) - x(a, 1)],
        [v(b, 0) - v(a, 0), v(b, 1) - v(a, 1)],
    )
}

/// The two-body spec, its programme's end (and `t_end`) moved to `t_end`:
/// the kernels do not depend on the programme.
fn two_body_system(t_end: f64) -> System {
    let text = spec_text("specs/two-body-payout.toml")
        .replace("until = 20.0 }]", &format!("until = {t_end:?} }}]"))
        .replace("t_end = 20.0", &format!("t_end = {t_end:?}"));
    let mut system = tros_spec::parse(&text, "specs/two-body-payout.toml").unwrap();
    system.spec_hash = two_body::Kernels.spec_hash().to_string();
    system
}

/// The two-body run `rec` against a light tether's closed form: `h =
/// m_red l² φ̇` about the pair's centre of mass, so `φ̇ = φ̇₀ l₀²/l²` and the
/// tension `m_red l φ̇²`. Asserts `φ̇` within the tether's share of `h`,
/// `2μs/m_red`, at every sample; returns the worst `φ̇` error in units of
/// `μs/m_red`, the worst relative tension error of the tip's element, and
/// the largest `φ̇/φ̇₀`.
fn light_tether_errors(system: &System, rec: &RunRecord) -> (f64, f64, f64) {
    let d = &system.deployers[0];
    let (mother, tip) = (point(system, "mother"), point(system, "tip"));
    let mu = d.node_mass / d.element_length;
    let m_red = {
        let (a, b) = (system.points[mother].mass, system.points[tip].mass);
        a * b / (a + b)
    };
    let tip_element = system
        .elements
        .iter()
        .position(|e| e.name == "line#1")
        .unwrap();
    let (r0, w0) = {
        let (x, v) = relative(&rec.samples[0], mother, tip);
        let r2 = x[0] * x[0] + x[1] * x[1];
        (r2.sqrt(), (x[0] * v[1] - x[1] * v[0]) / r2)
    };
    let (mut worst_cf, mut worst_t, mut spin_up) = (0.0f64, 0.0f64, 0.0f64);
    for s in &rec.samples {
        let x = s.deployment.unwrap();
        let (rel, vel) = relative(s, mother, tip);
        let r2 = rel[0] * rel[0] + rel[1] * rel[1];
        let phi_dot = (rel[0] * vel[1] - rel[1] * vel[0]) / r2;
        let closed = w0 * r0 * r0 / r2;
        let share = 2.0 * mu * x.deployed_length / m_red;
        let err = (phi_dot / closed - 1.0).abs();
        assert!(
            err <= share,
            "t = {}: φ̇ off by {err:.2e}, bound {share:.2e}",
            s.t
        );
        worst_cf = worst_cf.max(err / (share / 2.0));
        spin_up = spin_up.max(phi_dot / w0);
        // m_red l₀⁴ φ̇₀²/l³.
        let tension = m_red * closed * closed * r2.sqrt();
        worst_t = worst_t.max((s.elements[tip_element].tension / tension - 1.0).abs());
    }
    (worst_cf, worst_t, spin_up)
}

#[test]
fn two_bodies_in_free_space_follow_the_closed_form_of_a_light_tether() {
    let system = two_body_system(20.0);
    let rec = run_it(&system, &two_body::Kernels);
    assert_eq!(rec.deployment.as_ref().unwrap().births, 20);
    let (worst_cf, worst_t, _) = light_tether_errors(&system, &rec);
    println!(
        "two bodies, 20 births: φ̇ vs closed form up to {worst_cf:.2}·μs/m_red, tension within {worst_t:.2e}; {} steps",
        rec.stats.accepted_steps
    );
    // The tension is the closed form's up to the tether's share (μ s/m_red
    // and its Coriolis load 2μu/(m_red φ̇), ≤ 4e-4 here) and the pair's
    // radial breathing, which the quiet start and the births leave at
    // (3u/l)²/ω² ≈ 1e-3 and the slowing of its frequency grows as l^{9/4}
    // (×4.4 to 30 m): bound 1 %.
    assert!(worst_t < 1e-2, "tension off by {worst_t:e}");
}

#[test]
fn two_bodies_in_free_space_conserve_mass_and_momentum_through_100_births() {
    let text = spec_text("specs/two-body-momentum.toml");
    let system = tros_spec::parse(&text, "specs/two-body-momentum.toml").unwrap();
    let model = &two_body_momentum::Kernels;
    let rec = run_it(&system, model);
    let d = &system.deployers[0];
    let report = rec.deployment.as_ref().unwrap();
    // s from 10.5 to 110.5 m: a birth at every whole metre.
    assert_eq!((report.births, report.captures), (100, 0));
    let (mother, tip) = (point(&system, "mother"), point(&system, "tip"));
    let mu = d.node_mass / d.element_length;
    // The tip's point mass already holds its half element, μ l/2.
    let total = system.points[mother].mass
        + system.points[tip].mass
        + mu * (d.total_length - d.element_length / 2.0);
    let (p0, h0, scale) = momenta(model, &rec.samples[0]);
    let (mut worst_m, mut worst_p, mut worst_h) = (0.0f64, 0.0f64, 0.0f64);
    for s in &rec.samples {
        // Σ of the mass matrix's point masses: the mother's own and its
        // store's, the nodes', the tip's. Constant by construction, to
        // rounding, whatever the node count.
        let m: f64 = masses(model, &s.q, s.v.len()).iter().sum::<f64>() / 2.0;
        worst_m = worst_m.max((m - total).abs() / total);
        let (p, h, _) = momenta(model, s);
        worst_p = worst_p.max((p[0] - p0[0]).hypot(p[1] - p0[1]) / scale);
        worst_h = worst_h.max((h - h0).abs() / h0.abs());
    }
    println!(
        "two bodies, 100 births: |Δm|/m {worst_m:.1e}, |ΔP| {worst_p:.2e}, |ΔH|/H {worst_h:.2e}; \
         ledger {:.2e} J of peak kinetic {:.3e} J; {} steps",
        rec.audit.max_abs_drift, rec.audit.peak_kinetic, rec.stats.accepted_steps
    );
    // A sum of ~110 masses from 1e-4 to 100 kg: rounding, ~n·ε.
    assert!(worst_m < 1e-13, "{worst_m:e}");
    // Every event is an impulse pair at E: momentum is exact there, so
    // only the integrator (DOP853, rtol 1e-10) moves it.
    assert!(worst_p < 1e-12, "{worst_p:e}");
    assert!(worst_h < 1e-12, "{worst_h:e}");
    assert!(
        rec.audit.max_abs_drift < 1e-9 * rec.audit.peak_kinetic,
        "ledger drift {:e} J",
        rec.audit.max_abs_drift
    );
}

/// The orbital rate `Ω` of the test spec's orbit and its programme's `c`.
fn orbit_rates() -> (f64, f64) {
    let (_, omega, c) = orbit_system(0.0, 0.0);
    (omega, c)
}

/// The orbit test spec with the end mass put at in-plane angle `phi` from
/// the local vertical (positive along the orbital motion; `φ + π` is
/// below), at `l₀ = 100 m`, moving at `l̇ = c l₀` and `φ̇ = dphi`, and the
/// pair's centre of mass on the circular orbit the spec's mother starts on.
fn orbit_system(phi: f64, dphi: f64) -> (System, f64, f64) {
    let text = spec_text("specs/orbit-exponential.toml");
    let mut system = tros_spec::parse(&text, "specs/orbit-exponential.toml").unwrap();
    let (mother, tip) = (point(&system, "mother"), point(&system, "tip"));
    let mu_e = match system.gravity {
        tros_spec::Gravity::Central { mu, .. } => mu,
        _ => unreachable!("a central field"),
    };
    let (big, m) = (system.points[mother].mass, system.points[tip].mass);
    let r = 6378137.0 + 300e3;
    let omega = (mu_e / (r * r * r)).sqrt();
    let c = match &system.deployers[0].law {
        tros_spec::DeployerLaw::Kinematic(p) => p.rate(0.0) / p.length(0.0),
        _ => unreachable!("the spec's programme is exponential"),
    };
    let l0 = 100.0;
    let e = [phi.cos(), phi.sin()];
    let rel = [l0 * e[0], l0 * e[1]];
    // In the orbiting frame: l̇ = c l along e, the frame turning at Ω + φ̇.
    let w = omega + dphi;
    let vrel = [c * l0 * e[0] - w * rel[1], c * l0 * e[1] + w * rel[0]];
    let (fm, fb) = (m / (big + m), big / (big + m));
    let (cm, vcm) = ([r, 0.0], [0.0, omega * r]);
    for (p, f) in [(mother, -fm), (tip, fb)] {
        system.points[p].position = vec![cm[0] + f * rel[0], cm[1] + f * rel[1]];
        system.points[p].velocity = vec![vcm[0] + f * vrel[0], vcm[1] + f * vrel[1]];
    }
    // The spec's material nodes start on the line between the ends, turning
    // with it and all sliding out at l̇ (as the spec's expansion puts them).
    let d = system.deployers[0].clone();
    for k in 1..=d.initial_nodes {
        let s = k as f64 * d.element_length / d.initial_length;
        let (a, b) = (&system.points[tip], &system.points[mother]);
        let lerp = |x: &[f64], y: &[f64]| vec![x[0] + s * (y[0] - x[0]), x[1] + s * (y[1] - x[1])];
        let (x, mut v) = (
            lerp(&a.position, &b.position),
            lerp(&a.velocity, &b.velocity),
        );
        for i in 0..2 {
            v[i] += s * c * l0 * e[i];
        }
        let pt = &mut system.points[d.first_point + k - 1];
        pt.position = x;
        pt.velocity = v;
    }
    (system, omega, c)
}

/// In-plane angle of the end mass from the local vertical of the pair's
/// centre of mass (positive along the orbital motion), and the distance.
fn libration(system: &System, s: &Sample) -> (f64, f64) {
    let (mother, tip) = (point(system, "mother"), point(system, "tip"));
    let (big, m) = (system.points[mother].mass, system.points[tip].mass);
    let x = |p: usize, k: usize| s.positions[2 * p + k];
    let cm = [
        (big * x(mother, 0) + m * x(tip, 0)) / (big + m),
        (big * x(mother, 1) + m * x(tip, 1)) / (big + m),
    ];
    let rc = cm[0].hypot(cm[1]);
    let (er, et) = ([cm[0] / rc, cm[1] / rc], [-cm[1] / rc, cm[0] / rc]);
    let (rel, _) = relative(s, mother, tip);
    let (a, b) = (
        rel[0] * er[0] + rel[1] * er[1],
        rel[0] * et[0] + rel[1] * et[1],
    );
    (b.atan2(a), a.hypot(b))
}

/// `φ − φ₀` wrapped to (−π, π].
fn wrap(x: f64) -> f64 {
    let y = x.rem_euclid(std::f64::consts::TAU);
    if y > std::f64::consts::PI {
        y - std::f64::consts::TAU
    } else {
        y
    }
}

/// The steady angle, `sin 2φ₀ = −4c/(3Ω)`.
fn steady_angle(omega: f64, c: f64) -> f64 {
    -0.5 * (4.0 * c / (3.0 * omega)).asin()
}

#[test]
fn exponential_deployment_in_orbit_holds_the_steady_angle_upward_and_downward() {
    for (below, name) in [(false, "upward"), (true, "downward")] {
        let (omega, c) = orbit_rates();
        let phi0 = steady_angle(omega, c) + if below { std::f64::consts::PI } else { 0.0 };
        let (system, ..) = orbit_system(phi0, 0.0);
        let rec = run_it(&system, &orbit::Kernels);
        let report = rec.deployment.as_ref().unwrap();
        assert_eq!(report.births, 60, "{name}");
        // Angular momentum about Earth's centre: the events are impulse
        // pairs at E, the field central.
        let h = |s: &Sample| momenta(&orbit::Kernels, s).1;
        let h0 = h(&rec.samples[0]);
        let (mut worst_phi, mut worst_h, mut at) = (0.0f64, 0.0f64, 0.0);
        for s in &rec.samples {
            let (phi, l) = libration(&system, s);
            let dev = wrap(phi - phi0).abs();
            if dev > worst_phi {
                (worst_phi, at) = (dev, l);
            }
            worst_h = worst_h.max((h(s) - h0).abs() / h0.abs());
        }
        println!(
            "{name}: φ₀ = {:.4}°, worst |φ − φ₀| {:.4}° (at l = {at:.0} m) to l = {:.0} m; |ΔH|/H {worst_h:.1e}; {} steps",
            phi0.to_degrees(),
            worst_phi.to_degrees(),
            libration(&system, rec.samples.last().unwrap()).1,
            rec.stats.accepted_steps
        );
        // The closed form is for a massless tether with l ≪ R: the notes
        // measure O(l/R) terms moving the angle by ≈0.04° at 12.9 km, so
        // ≈0.005° at the 1.6 km reached here, and the tether's mass share
        // μ s/m_red ≤ 1.6e-3 rad (0.09°) bounds its own effect; measured
        // 0.014°. Bound 0.05°.
        assert!(
            worst_phi.to_degrees() < 0.05,
            "{name}: {:e}°",
            worst_phi.to_degrees()
        );
        assert!(worst_h < 1e-12, "{name}: |ΔH|/H {worst_h:e}");
        // A downward tether leads, an upward one trails.
        let (phi_end, _) = libration(&system, rec.samples.last().unwrap());
        assert_eq!(phi_end.sin() > 0.0, below, "{name}: φ = {phi_end}");
    }
}

#[test]
fn a_libration_about_the_steady_angle_decays_as_the_initial_over_the_current_length() {
    let (omega, c) = orbit_rates();
    let phi0 = steady_angle(omega, c);
    // Started on the steady angle with φ̇ = 0.1 Ω: a small oscillation at
    // ω² = 3Ω² cos 2φ₀ − c², amplitude ∝ l₀/l (exactly, for a massless
    // tether).
    let (system, ..) = orbit_system(phi0, 0.1 * omega);
    let rec = run_it(&system, &orbit::Kernels);
    // The extremes of φ − φ₀ over each swing, scaled by l.
    let dev: Vec<(f64, f64)> = rec
        .samples
        .iter()
        .map(|s| {
            let (phi, l) = libration(&system, s);
            (wrap(phi - phi0), l)
        })
        .collect();
    // The extremes of φ − φ₀ (maxima and minima in turn).
    let mut extremes = Vec::new();
    for w in dev.windows(3) {
        let (a, b, c) = (w[0].0, w[1].0, w[2].0);
        if (b > a && b >= c) || (b < a && b <= c) {
            extremes.push(w[1]);
        }
    }
    // Half of each swing from one extreme to the next, which the centre's
    // offset (the true steady angle of a tether with mass, ~0.015° off the
    // closed form's) does not bias: (A₁ + A₂)/2 for A = C/l, so
    // C = 2h/(1/l₁ + 1/l₂) must be constant.
    let c_of: Vec<(f64, f64)> = extremes
        .windows(2)
        .map(|w| {
            let h = (w[1].0 - w[0].0).abs() / 2.0;
            (2.0 * h / (1.0 / w[0].1 + 1.0 / w[1].1), w[1].1)
        })
        .collect();
    assert!(c_of.len() >= 4, "{extremes:?}");
    let first = c_of[0].0;
    let worst = c_of
        .iter()
        .map(|&(c, _)| (c / first - 1.0).abs())
        .fold(0.0f64, f64::max);
    println!(
        "{} swings: amplitude·l within {:.2e} of the first; half swing {:.3}° to {:.4}° at {:.0} m",
        c_of.len(),
        worst,
        (extremes[1].0 - extremes[0].0).abs().to_degrees() / 2.0,
        (extremes[extremes.len() - 1].0 - extremes[extremes.len() - 2].0)
            .abs()
            .to_degrees()
            / 2.0,
        c_of.last().unwrap().1
    );
    // The extremes are read off 10 s samples of a ~3300 s swing (a relative
    // error ≤ (π·10/3300)²/2 = 4.5e-5); the closed form is for a massless
    // tether (mass share μ s/m_red ≤ 1.6e-3) and small swings (the first is
    // 2.7°: O(amplitude²) = 2e-3): 1 %.
    assert!(worst < 1e-2, "{worst:e}: {c_of:?}");
}

#[test]
fn a_brake_only_mechanism_at_a_spacecraft_conserves_momentum_through_its_births_and_holds() {
    // The two-body payout with the mechanism law at the mother (a point
    // mass): its feedback F_c and its m₃ are internal to the mother, the
    // exit element pulls both ends, the births are the kinematic law's
    // impulse pairs, so the points' momentum is exact but for the
    // integrator. A brake-only loop around 1 m/s (the tip's centrifugal
    // pull drives it; free space: N_p = −(m + μs)s̈_p = 0 on a rate piece)
    // that stops at 60 s and holds for the rest.
    let text = spec_text("specs/two-body-momentum.toml")
        .replace(
            "law = \"kinematic\"",
            "law = \"mechanism\"\ninertia = 1.0\nnominal_tension = {}\nposition_gain = 0.05\nrate_gain = 0.5\nbrake_only = true",
        )
        .replace(
            "programme = [{ rate = 1.0, until = 100.0 }]",
            "programme = [{ rate = 1.0, until = 60.0 }]",
        );
    let system = tros_spec::parse(&text, "specs/two-body-momentum.toml").unwrap();
    let model = tros::interpreted::InterpretedModel::new(&system);
    let rec = run_it(&system, &model);
    let report = rec.deployment.as_ref().unwrap();
    let (p0, h0, scale) = momenta(&model, &rec.samples[0]);
    let (mut worst_p, mut worst_h) = (0.0f64, 0.0f64);
    for s in &rec.samples {
        let (p, h, _) = momenta(&model, s);
        worst_p = worst_p.max((p[0] - p0[0]).hypot(p[1] - p0[1]) / scale);
        worst_h = worst_h.max((h - h0).abs() / h0.abs());
    }
    let last = rec.samples.last().unwrap().deployment.unwrap();
    println!(
        "mechanism at the mother: {} births, s_end = {:.4} m, u_end = {}, |ΔP| {worst_p:.2e}, \
         |ΔH|/H {worst_h:.2e}; ledger {:.2e} of peak kinetic",
        report.births,
        last.deployed_length,
        last.rate,
        rec.audit.max_abs_drift / rec.audit.peak_kinetic
    );
    // The loop pays out at least the programme's 60 m (its error, K_L e
    // against the tip's pull on this soft tether, comes on top), then the
    // brake holds.
    assert!(report.births >= 55, "{}", report.births);
    assert_eq!(last.rate, 0.0, "held at the end");
    assert!(worst_p < 1e-12, "{worst_p:e}");
    assert!(worst_h < 1e-12, "{worst_h:e}");
    assert!(
        rec.audit.max_abs_drift < 1e-9 * rec.audit.peak_kinetic,
        "ledger drift {:e} J",
        rec.audit.max_abs_drift
    );
}

/// The two-body spec reeling in: from 30.5 m at 0.3 rad/s, the tip sliding
/// in at 1 m/s with every deployed node (the spec's expansion gives them the
/// far end's radial speed), stretched to the tension `m_red d φ̇²`.
fn two_body_retrieval(t_end: f64) -> System {
    let (big, m) = (100.0, 10.0);
    let m_red: f64 = big * m / (big + m);
    let (s0, w0, u, ea) = (30.5, 0.3, 1.0, 1.0e4);
    // d = s0 (1 + T/EA) with T = m_red d w0² (the radial rate's change of
    // the stretch is of order u/d against w0: left to the start).
    let d = s0 / (1.0 - s0 * m_red * w0 * w0 / ea);
    let (fm, fb) = (m / (big + m), big / (big + m));
    let (rel, vel) = ([d, 0.0], [-u, w0 * d]);
    let text = spec_text("specs/two-body-payout.toml")
        .replace(
            "position = [-0.9553662009635551, 0.0]",
            &format!("position = [{:?}, 0.0]", -fm * rel[0]),
        )
        .replace(
            "velocity = [-0.09075336107222451, -0.2866098602890665]",
            &format!("velocity = [{:?}, {:?}]", -fm * vel[0], -fm * vel[1]),
        )
        .replace(
            "position = [9.55366200963555, 0.0]",
            &format!("position = [{:?}, 0.0]", fb * rel[0]),
        )
        .replace(
            "velocity = [0.907533610722245, 2.866098602890665]",
            &format!("velocity = [{:?}, {:?}]", fb * vel[0], fb * vel[1]),
        )
        .replace("initial_length = 10.5", "initial_length = 30.5")
        .replace(
            "programme = [{ rate = 1.0, until = 20.0 }]",
            &format!("programme = [{{ rate = -1.0, until = {t_end:?} }}]"),
        )
        .replace("t_end = 20.0", &format!("t_end = {t_end:?}"));
    // Interpreted: the compiled kernels' dof count is the spec's 10 nodes.
    tros_spec::parse(&text, "two-body-retrieval.toml").unwrap()
}

#[test]
fn two_bodies_reeling_in_spin_up_as_the_closed_form_of_a_light_tether() {
    // Captures at a point-mass deployer: φ̇ = φ̇₀ l₀²/l² (h = m_red l² φ̇
    // about the pair's centre of mass) and T = m_red l φ̇² as the tether
    // shortens from 30.5 m to 20 m and the pair spins up 2.2-fold; linear
    // and angular momentum hold through the captures (a capture loses the
    // node's spin about E, m_red d × (v_n − v_E), with d ≈ N l_s/EA).
    let system = two_body_retrieval(10.0);
    let model = common::interpreted(&system);
    let rec = run_it(&system, model.as_ref());
    assert_eq!(rec.deployment.as_ref().unwrap().captures, 10);
    let (worst_cf, worst_t, spin_up) = light_tether_errors(&system, &rec);
    let (_, h0, scale) = momenta(model.as_ref(), &rec.samples[0]);
    let worst_h = rec
        .samples
        .iter()
        .map(|s| (momenta(model.as_ref(), s).1 - h0).abs() / scale)
        .fold(0.0f64, f64::max);
    println!(
        "two bodies reeled in, 10 captures: spin-up ×{spin_up:.3}, φ̇ vs closed form up to {worst_cf:.2}·μs/m_red, tension within {worst_t:.2e}, |ΔH| {worst_h:.1e} of Σ m|x||v|; {} steps",
        rec.stats.accepted_steps
    );
    // (30.8 m/20.9 m)², the stretched lengths.
    assert!(spin_up > 2.1, "the pair spun up only ×{spin_up}");
    // Each capture loses the node's spin about E, m (d × Δv) with d ≈ N
    // l_s/EA ≲ 2e-3 m: ~1e-4 m kg m²/s per capture, against Σ m|x||v| ≈
    // 1e3. Bound 1e-9.
    assert!(worst_h <= 1e-9, "angular momentum moves {worst_h:e}");
    // The tension: the closed form's up to the tether's share (1e-4) and
    // the pair's radial breathing. The start's radial rate lacks the
    // stretch's own rate (δ = T l/EA grows as T ∝ l⁻³: ~4e-3 m/s), which
    // rings the breathing (ω ≈ 6 rad/s) at ΔT ≈ (EA/l) Δv/ω ≈ 1 % of T
    // (measured 1.06 %): bound 2 %.
    assert!(worst_t < 2e-2, "tension off by {worst_t:e}");
}
