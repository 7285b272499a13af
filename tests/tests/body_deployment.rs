//! Deployment from a rigid body (docs/deployment.md, "A deployer at a
//! body"): the store is a point mass at the exit attachment, part of the
//! body's mass, centre of mass and inertia, and every birth and capture is
//! an impulse pair between the node and the body with the composite's
//! collision matrix. Checked against what must hold exactly (total mass,
//! linear and angular momentum through every event, the energy ledger,
//! `Σ rest lengths = s(t)`) and against the other formulation: body frame
//! and inertial integrate different unknowns with the same physics, so
//! they agree to their global errors.

use tros_runtime::simulate::{run, RunOptions};
use tros_runtime::{Model, Outcome, RunRecord, Sample, Triplets};
use tros_spec::System;

mod common;

mod free_body_frame {
    tros_macro::model!("specs/body-deployment.toml");
}
mod free_inertial {
    tros_macro::model!("specs/body-deployment-inertial.toml");
}
mod orbit_body_frame {
    tros_macro::model!("specs/body-orbit-deployment.toml");
}
mod orbit_inertial {
    tros_macro::model!("specs/body-orbit-deployment-inertial.toml");
}

fn spec(path: &str) -> System {
    let full = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(path);
    tros_spec::load(&full).unwrap_or_else(|e| panic!("{e}"))
}

fn run_it(system: &System, model: &dyn Model) -> RunRecord {
    // Peaks are tested elsewhere (tests/tests/deployment.rs).
    let opts = RunOptions {
        no_peaks: true,
        ..RunOptions::default()
    };
    let rec = run(system, model, &opts).unwrap();
    assert_eq!(rec.outcome, Outcome::Completed, "{:?}", rec.outcome);
    rec
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn diff(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// The largest change of linear and angular momentum over the samples,
/// relative to their sizes at `t = 0`.
fn momentum_drift(rec: &RunRecord) -> (f64, f64) {
    let m0 = rec.samples[0].momentum.expect("a body model's momentum");
    let (mut dp, mut dh) = (0.0f64, 0.0f64);
    for s in &rec.samples {
        let m = s.momentum.unwrap();
        dp = dp.max(norm(diff(m.linear, m0.linear)) / norm(m0.linear));
        dh = dh.max(norm(diff(m.angular, m0.angular)) / norm(m0.angular));
    }
    (dp, dh)
}

/// Momentum holds to rounding (1e-12 relative, a few hundred roundings of
/// the totals: every event is an impulse pair at one point, and between
/// events the forces are internal) and the ledger `E − W_dep − Σ events`
/// closes to `ledger` of the peak kinetic energy.
fn assert_conserved(what: &str, rec: &RunRecord, ledger: f64) {
    let (dp, dh) = momentum_drift(rec);
    assert!(dp <= 1e-12, "{what}: linear momentum drifts {dp:e}");
    assert!(dh <= 1e-12, "{what}: angular momentum drifts {dh:e}");
    let closed = rec.audit.relative_to_peak_kinetic;
    assert!(closed <= ledger, "{what}: ledger {closed:e}");
}

/// The system's total mass from the mass matrix: the body block's
/// translational diagonal is `Σ m` over every mass that moves with the
/// body's translation (body, store, every node), in both formulations.
fn total_mass(system: &System, model: &dyn Model, s: &Sample) -> f64 {
    let nv = s.v.len();
    let mut m = Triplets::new(nv);
    model.mass_matrix(&s.q, &mut m);
    let db = nv - 6;
    let _ = system;
    m.entries
        .iter()
        .filter(|&&(r, c, _)| r == db && c == db)
        .map(|&(_, _, x)| x)
        .sum()
}

/// Positions of the points that exist in both samples, by name.
fn worst_position_difference(a: &RunRecord, b: &RunRecord) -> f64 {
    let mut worst = 0.0f64;
    for (x, y) in a.samples.iter().zip(&b.samples) {
        assert_eq!(x.t, y.t);
        assert_eq!(x.positions.len(), y.positions.len());
        let (dx, dy) = (x.deployment.unwrap(), y.deployment.unwrap());
        let n = dx.nodes;
        if n != dy.nodes {
            // A sample on an event (l₁ = l or 0 at the sample time): which
            // side of it a run samples is rounding. Anywhere else the
            // counts must agree.
            let frac = dx.deployed_length - dx.deployed_length.round();
            assert!(frac.abs() < 1e-9, "node counts differ at t = {}", x.t);
            continue;
        }
        let layout = a.deploy_layout.unwrap();
        for p in 0..x.positions.len() / 3 {
            if !layout.point_exists(p, n) {
                continue;
            }
            for i in 0..3 {
                worst = worst.max((x.positions[3 * p + i] - y.positions[3 * p + i]).abs());
            }
        }
    }
    worst
}

#[test]
fn a_spinning_body_keeps_mass_and_momentum_through_100_births_in_both_formulations() {
    let cases: [(&str, &dyn Model); 2] = [
        ("specs/body-deployment.toml", &free_body_frame::Kernels),
        (
            "specs/body-deployment-inertial.toml",
            &free_inertial::Kernels,
        ),
    ];
    let mut records = Vec::new();
    for (path, model) in cases {
        let system = spec(path);
        let rec = run_it(&system, model);
        let d = rec.deployment.as_ref().unwrap();
        assert_eq!(d.births, 100, "{path}");
        let dep = &system.deployers[0];
        // Everything the spec holds: body, end mass, the whole tether.
        let expected = system.bodies[0].mass + 5.0 + 1e-3 * dep.total_length;
        for s in &rec.samples {
            let m = total_mass(&system, model, s);
            assert!(
                (m - expected).abs() <= 1e-14 * expected,
                "{path}: total mass {m} against {expected} at t = {}",
                s.t
            );
            // Σ rest lengths = s(t) = 10 + t (exactly the programme's).
            let ds = s.deployment.unwrap();
            let s_t = 10.0 + s.t;
            assert!(
                (ds.deployed_length - s_t).abs() <= 1e-12 * s_t,
                "{path}: deployed {} against s(t) = {s_t}",
                ds.deployed_length
            );
        }
        // Every event is an impulse pair at one point: momentum is exact
        // there, and between events the forces are internal. 1e-12
        // relative is a few hundred roundings of the totals.
        let (dp, dh) = momentum_drift(&rec);
        eprintln!(
            "{path}: |Δp|/|p| {dp:.2e}, |ΔH|/|H| {dh:.2e}, ledger {:.2e}",
            rec.audit.relative_to_peak_kinetic
        );
        // The ledger E − W_dep − Σ events closes to the integrator's error
        // (DOP853 at rtol 1e-10 over 100 s: ~1e-10 of the energy).
        assert_conserved(path, &rec, 1e-9);
        records.push(rec);
    }
    // The two formulations: positions of every node within 1e-6 m over
    // ~110 m (their global errors at rtol 1e-10 are ~1e-8 m).
    let worst = worst_position_difference(&records[0], &records[1]);
    eprintln!("formulations differ by {worst:.2e} m");
    assert!(
        worst <= 1e-6,
        "body frame and inertial differ by {worst:e} m"
    );
}

#[test]
fn deploying_in_orbit_the_formulations_agree_on_tensions_and_hold_angular_momentum() {
    let bf_system = spec("specs/body-orbit-deployment.toml");
    let in_system = spec("specs/body-orbit-deployment-inertial.toml");
    let bf = run_it(&bf_system, &orbit_body_frame::Kernels);
    let inr = run_it(&in_system, &orbit_inertial::Kernels);
    for rec in [&bf, &inr] {
        // Angular momentum about Earth's centre: 5e13 kg m²/s, held by
        // every impulse pair and by the central forces between events.
        let (_, dh) = momentum_drift(rec);
        assert!(dh <= 1e-13, "{}: angular momentum drifts {dh:e}", rec.model);
        assert_eq!(rec.deployment.as_ref().unwrap().births, 9);
        assert!(
            rec.audit.relative_to_peak_kinetic <= 1e-12,
            "{}: ledger {:e}",
            rec.model,
            rec.audit.relative_to_peak_kinetic
        );
    }
    // Tensions: ~9e-3 N from elements stretched by ~1e-2 m; the issue asks
    // 1e-4 of them. Both formulations integrate nodes relative to the
    // body, so their tensions agree far better.
    let (mut worst, mut peak) = (0.0f64, 0.0f64);
    for (x, y) in bf.samples.iter().zip(&inr.samples) {
        let n = x.deployment.unwrap().nodes;
        for (e, (a, b)) in x.elements.iter().zip(&y.elements).enumerate() {
            if !bf.deploy_layout.unwrap().element_exists(e, n) {
                continue;
            }
            worst = worst.max((a.tension - b.tension).abs());
            peak = peak.max(a.tension.abs());
        }
        let (ta, tb) = (
            x.deployment.unwrap().exit_tension,
            y.deployment.unwrap().exit_tension,
        );
        worst = worst.max((ta - tb).abs());
    }
    eprintln!("tensions differ by {worst:.2e} N of {peak:.2e} N");
    assert!(peak > 5e-3, "the tether is taut: {peak}");
    assert!(
        worst <= 1e-6 * peak,
        "tensions differ by {worst:e} N of {peak:e}"
    );
    let dx = worst_position_difference(&bf, &inr);
    eprintln!("positions differ by {dx:.2e} m");
    assert!(dx <= 1e-5, "positions differ by {dx:e} m");
}

#[test]
fn compiled_and_interpreted_kernels_agree_on_a_deploying_body() {
    // At the start and at the end of the compiled run (110 nodes), on
    // accelerations, energy, the exit state and momentum.
    for (path, model) in [
        (
            "specs/body-deployment.toml",
            &free_body_frame::Kernels as &dyn Model,
        ),
        (
            "specs/body-deployment-inertial.toml",
            &free_inertial::Kernels,
        ),
    ] {
        let mut system = spec(path);
        system.solver.t_end = 20.0;
        let rec = run_it(&system, model);
        let interp = common::interpreted(&system);
        for s in [&rec.samples[0], rec.samples.last().unwrap()] {
            let (q, v) = (&s.q, &s.v);
            let (mut a, mut b) = (vec![0.0; v.len()], vec![0.0; v.len()]);
            model.accelerations(q, v, &mut a);
            interp.accelerations(q, v, &mut b);
            let scale = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() <= 1e-12 * scale, "{path}: {x} against {y}");
            }
            let (ea, eb) = (model.energy(q, v), interp.energy(q, v));
            assert!((ea.total() - eb.total()).abs() <= 1e-13 * ea.kinetic.abs().max(1.0));
            let (xa, xb) = (model.exit_state(q).unwrap(), interp.exit_state(q).unwrap());
            assert_eq!(xa.node, xb.node);
            assert!((xa.tension - xb.tension).abs() <= 1e-12 * xa.tension.abs().max(1e-3));
            let (ma, mb) = (
                model.momentum(q, v).unwrap(),
                interp.momentum(q, v).unwrap(),
            );
            assert!(norm(diff(ma.angular, mb.angular)) <= 1e-13 * norm(ma.angular));
        }
    }
}

#[test]
fn a_body_deploys_and_retrieves_back_to_its_initial_length() {
    // 10 m out and 9.5 m back at 1 m/s (to 10.5 m, off a threshold): as
    // many captures as births, the node count returns, momentum is exact and
    // the ledger (captures' losses included) closes.
    let mut system = spec("specs/body-deployment.toml");
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/body-deployment.toml"),
    )
    .unwrap()
    .replace(
        "programme = [{ rate = 1.0, until = 100.0 }]",
        "programme = [{ rate = 1.0, until = 10.0 }, { rate = -1.0, until = 19.5 }]",
    )
    .replace("t_end = 100.0", "t_end = 19.5");
    system = {
        let s = tros_spec::parse(&text, "retrieval.toml").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.deployers.len(), system.deployers.len());
        s
    };
    let model = common::interpreted(&system);
    let rec = run_it(&system, model.as_ref());
    let d = rec.deployment.as_ref().unwrap();
    let first = rec.samples[0].deployment.unwrap().nodes;
    let last = rec.samples.last().unwrap().deployment.unwrap();
    eprintln!(
        "births {}, captures {}, nodes {first} → {}, ledger {:.2e}",
        d.births, d.captures, last.nodes, rec.audit.relative_to_peak_kinetic
    );
    // s(t) touches 20 m at the piece end, where the rate turns: whether
    // that is a birth then a capture is a threshold convention; the counts
    // match either way.
    assert_eq!(d.births, d.captures);
    assert!(d.births >= 9, "{} births", d.births);
    assert_eq!(last.nodes, first, "the node count returns");
    assert!((last.deployed_length - 10.5).abs() <= 1e-12 * 10.5);
    assert_conserved("deploy and retrieve", &rec, 1e-9);
}

#[test]
fn a_mechanism_at_a_body_keeps_momentum_and_closes_its_ledger() {
    // The mechanism's payout u is a state; its exit element pulls on the
    // body at E and its births are the same impulse pairs: momentum is
    // exact, and the ledger (½ m₃ u² and the brake's work included)
    // closes. A brake-only feedback around 1 m/s.
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/body-deployment.toml"),
    )
    .unwrap()
    .replace(
        "law = \"kinematic\"",
        "law = \"mechanism\"\ninertia = 0.5\nnominal_force = 0.01\nposition_gain = 0.02\nrate_gain = 0.05\nbrake_only = true",
    )
    .replace("t_end = 100.0", "t_end = 30.0")
    .replace("until = 100.0", "until = 30.0");
    let system = tros_spec::parse(&text, "body-mechanism.toml").unwrap_or_else(|e| panic!("{e}"));
    let model = common::interpreted(&system);
    let rec = run_it(&system, model.as_ref());
    let d = rec.deployment.as_ref().unwrap();
    let (dp, dh) = momentum_drift(&rec);
    eprintln!(
        "{} births, |Δp|/|p| {dp:.2e}, |ΔH|/|H| {dh:.2e}, ledger {:.2e}",
        d.births, rec.audit.relative_to_peak_kinetic
    );
    assert!(d.births >= 25, "{} births", d.births);
    // deployment.csv's mechanism force is the law's, max(F_n + K_L (s −
    // s_p) + K_V (u − ṡ_p), 0) around s_p = 10 + t (it never holds here).
    for x in &rec.samples {
        let ds = x.deployment.unwrap();
        let fc = 0.01 + 0.02 * (ds.deployed_length - (10.0 + x.t)) + 0.05 * (ds.rate - 1.0);
        assert!(ds.rate > 0.0, "held at t = {}", x.t);
        assert!(
            (ds.mechanism_force - fc.max(0.0)).abs() <= 1e-12,
            "mechanism force {} against {fc} at t = {}",
            ds.mechanism_force,
            x.t
        );
    }
    assert_conserved("a mechanism at a body", &rec, 1e-10);
}

#[test]
fn the_true_peak_tension_of_a_deploying_body_is_located_inside_the_steps() {
    // With the body's unknowns after the deployed nodes, the tracker must
    // count the nodes as the driver does. The located peak is at least
    // every sample of a run sampled every 2 ms and within that grid's own
    // miss of its best sample.
    let mut system = spec("specs/body-deployment.toml");
    system.solver.t_end = 3.0;
    located_peaks_against_a_grid(&system, &free_body_frame::Kernels);
}

#[test]
fn a_brake_at_a_body_has_its_true_peaks_located_inside_the_steps() {
    // The located peaks of a brake at a body against a 2 ms grid. The
    // brake's own tension varies by ~1e-6 here, so this does not tell its
    // rate 2 k u u̇ (zeroing it passes too): the rate test below does.
    let mut system = brake_body("specs/body-deployment.toml");
    system.solver.t_end = 3.0;
    let model = common::interpreted(&system);
    located_peaks_against_a_grid(&system, model.as_ref());
}

/// The located peaks of a run of `system` against a run sampled every 2 ms.
fn located_peaks_against_a_grid(system: &System, model: &dyn Model) {
    let rec = run(system, model, &RunOptions::default()).unwrap();
    let peak = rec
        .peaks
        .as_ref()
        .expect("peaks")
        .max_tension
        .clone()
        .expect("a peak");
    let mut fine_system = system.clone();
    fine_system.output.interval = 0.002;
    let fine = run_it(&fine_system, model);
    let (mut best, mut at) = (0.0f64, 0.0);
    for s in &fine.samples {
        let n = s.deployment.unwrap().nodes;
        for (e, el) in s.elements.iter().enumerate() {
            if fine.deploy_layout.unwrap().element_exists(e, n) && el.tension > best {
                (best, at) = (el.tension, s.t);
            }
        }
    }
    eprintln!(
        "located {} N at {} s; 2 ms grid {best} N at {at} s",
        peak.value, peak.t
    );
    assert!(
        peak.value >= best,
        "located {} below the grid's {best}",
        peak.value
    );
    // The grid misses a smooth peak by ½|T̈|(Δ/2)²; |T̈| ≲ T ω² with the
    // node's ringing ω ~ √(EA/(l m)) ≈ 450 rad/s would allow 2e-2 of T:
    // far looser than what the located peak shows (1e-6), so bound it by
    // 1e-3 of T.
    assert!(
        peak.value - best <= 1e-3 * best,
        "located {} far above the grid's {best}",
        peak.value
    );
    assert!(
        (peak.t - at).abs() <= 0.002,
        "at {} s against {at} s",
        peak.t
    );
    // Every element's own peak, the exit element's (on the newest node
    // the tracker must find) and the newest's included.
    let layout = fine.deploy_layout.unwrap();
    for (e, p) in rec.peaks.as_ref().unwrap().elements.iter().enumerate() {
        let grid = fine
            .samples
            .iter()
            .filter(|s| layout.element_exists(e, s.deployment.unwrap().nodes))
            .map(|s| s.elements[e].tension)
            .fold(f64::NEG_INFINITY, f64::max);
        if !grid.is_finite() {
            continue;
        }
        // A peak at a birth: the old exit element, now this one, carries
        // across it the tension it had (births without a transient), which
        // the grid has in the exit element's slot; to O(m/M) ≈ 5e-6, the
        // body's move back that keeps the pair's centre of mass.
        let events = &rec.deployment.as_ref().unwrap().events;
        if let Some(ev) = events.iter().find(|ev| (ev.t - p.t_max).abs() < 1e-9) {
            assert!(
                (p.max_tension - ev.tension).abs() <= 1e-5 * ev.tension,
                "{}: {} at the birth at {} s against the exit's {}",
                p.element,
                p.max_tension,
                ev.t,
                ev.tension
            );
            continue;
        }
        assert!(
            p.max_tension >= grid - 1e-12 && p.max_tension - grid <= 1e-3 * grid.abs().max(1e-3),
            "{}: located {} at {} s against the grid's {grid}",
            p.element,
            p.max_tension,
            p.t_max
        );
    }
}

/// The spinning body in free space, in both formulations.
const FREE_BODY: [&str; 2] = [
    "specs/body-deployment.toml",
    "specs/body-deployment-inertial.toml",
];

/// `body-deployment.toml` paying out through a brake instead of its
/// programme (`T₀ = 0.01 N`, `k = μ`): the boundary's tension pulls the
/// newest node back and the body at `E` forward.
fn brake_body(path: &str) -> System {
    let text = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(path))
        .unwrap()
        .replace("law = \"kinematic\"", "law = \"brake\"\nbrake_force = 0.01")
        .replace(
            "programme = [{ rate = 1.0, until = 100.0 }]   # 100 births",
            "",
        )
        // The tip 10 m out carries the brake's 0.011 N: stretched so.
        .replace(
            "position = [11.0, 0.2, -0.1]",
            "position = [11.00055, 0.2, -0.1]",
        );
    tros_spec::parse(&text, path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn a_brake_at_a_spinning_body_keeps_momentum_and_the_formulations_agree() {
    let mut records = Vec::new();
    for path in FREE_BODY {
        let system = brake_body(path);
        let model = common::interpreted(&system);
        let rec = run_it(&system, model.as_ref());
        let d = rec.deployment.as_ref().unwrap();
        let (dp, dh) = momentum_drift(&rec);
        let last = rec.samples.last().unwrap().deployment.unwrap();
        eprintln!(
            "{path}: {} births, s = {:.4} m, u = {:.4} m/s, |Δp|/|p| {dp:.2e}, |ΔH|/|H| {dh:.2e}, ledger {:.2e}",
            d.births,
            last.deployed_length,
            last.rate,
            rec.audit.relative_to_peak_kinetic
        );
        assert!(d.births >= 80, "{path}: {} births", d.births);
        // The boundary's pair acts at the node and at E; every birth is an
        // impulse pair: momentum holds to rounding.
        assert_conserved(path, &rec, 1e-9);
        records.push(rec);
    }
    // Both formulations integrate the same physics: within their global
    // errors at rtol 1e-10 over ~117 m (measured: 9e-10 m).
    let worst = worst_position_difference(&records[0], &records[1]);
    eprintln!("formulations differ by {worst:.2e} m");
    assert!(
        worst <= 1e-8,
        "body frame and inertial differ by {worst:e} m"
    );
}

#[test]
fn the_peaks_rate_of_a_brake_at_a_spinning_body_is_the_derivative() {
    // The tracker's 2 k u u̇ (u̇ a central difference of u, relative to
    // the turning body) against central differences of the brake's
    // tension itself, along the run's own derivative ẏ.
    use tros_runtime::deploy::DeployDriver;
    use tros_runtime::peaks::{ModelQuantities, Quantities};
    let mut system = brake_body("specs/body-deployment.toml");
    system.solver.t_end = 5.0;
    let model = common::interpreted(&system);
    let rec = run_it(&system, model.as_ref());
    let driver = DeployDriver::of(&system).unwrap();
    let exit = system.deployers[0].exit_element;
    let y0: Vec<f64> = rec.samples[0]
        .q
        .iter()
        .chain(&rec.samples[0].v)
        .copied()
        .collect();
    let mut mq = ModelQuantities::new(model.as_ref(), &system, &y0);
    let m = mq.len();
    for s in [&rec.samples[3], rec.samples.last().unwrap()] {
        let (q, v) = (&s.q[..], &s.v[..]);
        let y: Vec<f64> = q.iter().chain(v).copied().collect();
        let mut f = vec![0.0; y.len()];
        model.coordinate_rates(q, v, &mut f[..q.len()]);
        model.accelerations(q, v, &mut f[q.len()..]);
        driver
            .brake_accelerations(model.as_ref(), q, v, &mut f[q.len()..])
            .unwrap();
        let (mut values, mut rates) = (vec![0.0; m], vec![0.0; m]);
        assert!(mq.eval_with_rates(&y, &f, 1e-6, &mut values, &mut rates));
        let h = 1e-4;
        let at = |k: f64| -> Vec<f64> { y.iter().zip(&f).map(|(y, f)| y + k * f).collect() };
        let (mut plus, mut minus) = (vec![0.0; m], vec![0.0; m]);
        mq.eval(&at(h), &mut plus);
        mq.eval(&at(-h), &mut minus);
        let diff = (plus[exit] - minus[exit]) / (2.0 * h);
        eprintln!(
            "t = {}: N = {:.9} N, rate {:.6e} against {diff:.6e} N/s",
            s.t, values[exit], rates[exit]
        );
        // The difference's O(h²) (the waves' u⃛ h²/6 ≲ 1e-7 of the rate;
        // measured: 7 digits agree): 1e-5 of the rate.
        assert!(
            (rates[exit] - diff).abs() <= 1e-5 * diff.abs(),
            "at {}: {} against {diff}",
            s.t,
            rates[exit]
        );
    }
}

/// `body-deployment.toml` paying out from a rotating reel (a brake-only
/// feedback around its programme): `m₃ = I_r/r_r² + m_store ≈ 2.1 kg`, its
/// spin `m₃ r_r u â` about a body-fixed axis off the body's principal ones.
fn reel_body(path: &str) -> System {
    let text = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(path))
        .unwrap()
        .replace(
            "law = \"kinematic\"",
            "law = \"mechanism\"\nexit = \"reel\"\nreel_inertia = 0.02\nreel_radius = 0.1\nreel_axis = [0.0, 0.6, 0.8]\nnominal_force = 0.01\nposition_gain = 0.02\nrate_gain = 0.05\nbrake_only = true",
        )
        .replace("t_end = 100.0", "t_end = 30.0")
        .replace("until = 100.0", "until = 30.0");
    tros_spec::parse(&text, path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn a_reel_at_a_body_turns_it_and_the_angular_momentum_with_its_spin_holds() {
    let mut records = Vec::new();
    for path in FREE_BODY {
        let system = reel_body(path);
        let model = common::interpreted(&system);
        let rec = run_it(&system, model.as_ref());
        let d = rec.deployment.as_ref().unwrap();
        let (dp, dh) = momentum_drift(&rec);
        // The kernels' angular momentum alone (body, store, nodes): the
        // spin's couples move it by what the spin gains or loses.
        let driver = tros_runtime::deploy::DeployDriver::of(&system).unwrap();
        let kernels_alone = |s: &Sample| {
            let u = s.deployment.unwrap().rate;
            let y: Vec<f64> = s.q.iter().chain(&s.v).chain([&u]).copied().collect();
            diff(
                s.momentum.unwrap().angular,
                driver.spin(model.as_ref(), &y).unwrap(),
            )
        };
        let h0 = kernels_alone(&rec.samples[0]);
        let moved = rec
            .samples
            .iter()
            .map(|s| norm(diff(kernels_alone(s), h0)) / norm(h0))
            .fold(0.0f64, f64::max);
        eprintln!(
            "{path}: {} births, |Δp|/|p| {dp:.2e}, |ΔH|/|H| {dh:.2e} (the kernels' alone move {moved:.2e}), ledger {:.2e}",
            d.births, rec.audit.relative_to_peak_kinetic
        );
        assert!(d.births >= 25, "{path}: {} births", d.births);
        assert!(dp <= 1e-12, "{path}: linear momentum drifts {dp:e}");
        // With the spin, the impulse pairs and the reel's couples keep the
        // angular momentum to rounding; without it, it would move by the
        // spin's own change (at least 1e-3 here: the test can tell).
        assert!(dh <= 1e-12, "{path}: angular momentum drifts {dh:e}");
        assert!(
            moved >= 1e-3,
            "{path}: the spin moved the body's by only {moved:e}"
        );
        // The ledger, ½ m₃ u² + m₃ r_r u (â·ω) in the kinetic energy.
        assert!(
            rec.audit.relative_to_peak_kinetic <= 1e-9,
            "{path}: ledger {:e}",
            rec.audit.relative_to_peak_kinetic
        );
        records.push(rec);
    }
    let worst = worst_position_difference(&records[0], &records[1]);
    eprintln!("formulations differ by {worst:.2e} m");
    assert!(
        worst <= 1e-8,
        "body frame and inertial differ by {worst:e} m"
    );
}

#[test]
fn a_body_deploying_from_its_centre_of_mass_is_the_point_mass_with_converged_tensions() {
    // body-orbit-deployment-inertial.toml with an isotropic body and its
    // port at its centre of mass: no torque reaches it (the tether, the
    // births' impulses and the gravity gradient of an isotropic body), so
    // it moves as a point mass. The same spacecraft as a [[node]] is
    // integrated in absolute coordinates (~7e6 m), whose rounding floors
    // its tensions near 1e-4 of the peak; the body integrates the nodes
    // relative to it. Both must agree to that floor, and the body's own
    // tensions converge far below it.
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("specs/body-orbit-deployment-inertial.toml"),
    )
    .unwrap()
    .replace(
        "principal_moments = [300.0, 350.0, 400.0]",
        "principal_moments = [300.0, 300.0, 300.0]",
    )
    .replace(
        "attachments = { port = [-1.0, 0.0, 0.0] }",
        "attachments = { port = [0.0, 0.0, 0.0] }",
    );
    let body_system = tros_spec::parse(&text, "body-at-com.toml").unwrap_or_else(|e| panic!("{e}"));
    let body_model = common::interpreted(&body_system);
    let body = run_it(&body_system, body_model.as_ref());
    let point_text = r#"
[model]
name = "point-at-com"
dimensions = 3
[gravity]
central = {}
[[node]]
name = "sat"
mass = 1000.0
position = [7e6, 0.0, 0.0]
velocity = [0.0, 7.5e3, 0.0]
[[node]]
name = "tip"
mass = 10.0
position = [7.0001e6, 0.0, 0.0]
velocity = [0.0, 7.5e3, 0.0]
[[tether]]
name = "line"
from = "sat"
to = "tip"
rest_length = 400.0
axial_stiffness = 1.0
mass_per_length = 1e-4
law = "bilateral"
[tether.deployer]
at = "from"
law = "kinematic"
element_length = 10.0
initial_length = 100.0
programme = [{ exponential = 3.399e-4, until = 2000.0 }]
[solver]
method = "dop853"
t_end = 2000.0
rtol = 1e-10
atol = 1e-10
[output]
interval = 20.0
plots = false
"#;
    let mut point_system = tros_spec::parse(point_text, "point-at-com.toml").unwrap();
    // The body run's initial state, point by point (its port is `sat`).
    let s0 = &body.samples[0];
    let name_of = |p: &str| {
        if p == "sat.port" {
            "sat".to_string()
        } else {
            p.to_string()
        }
    };
    for (k, p) in body_system.points.iter().enumerate() {
        let Some(j) = point_system
            .points
            .iter()
            .position(|x| x.name == name_of(&p.name))
        else {
            continue;
        };
        point_system.points[j].position = s0.positions[3 * k..3 * k + 3].to_vec();
        point_system.points[j].velocity = s0.velocities[3 * k..3 * k + 3].to_vec();
    }
    // The point mass at its most accurate: at rtol 1e-10 its tensions are
    // 3.7e-3 of the peak off, at 1e-12 1.6e-3 (rounding, over more steps).
    point_system.solver.rtol = 1e-11;
    point_system.solver.atol = 1e-11;
    let point_model = common::interpreted(&point_system);
    let point = run_it(&point_system, point_model.as_ref());
    assert_eq!(
        point.deployment.as_ref().unwrap().births,
        body.deployment.as_ref().unwrap().births
    );
    let (mut worst, mut peak) = (0.0f64, 0.0f64);
    let layout = body.deploy_layout.unwrap();
    for (x, y) in body.samples.iter().zip(&point.samples) {
        let n = x.deployment.unwrap().nodes;
        assert_eq!(n, y.deployment.unwrap().nodes, "at {}", x.t);
        for e in 0..x.elements.len() {
            let name = &body_system.elements[e].name;
            let Some(f) = point_system.elements.iter().position(|el| &el.name == name) else {
                continue;
            };
            if layout.element_exists(e, n) {
                worst = worst.max((x.elements[e].tension - y.elements[f].tension).abs());
                peak = peak.max(x.elements[e].tension.abs());
            }
        }
    }
    eprintln!(
        "body at its centre of mass against the point mass: tensions within {worst:.2e} N of {peak:.3e} N ({:.1e}); {} against {} steps",
        worst / peak,
        body.stats.accepted_steps,
        point.stats.accepted_steps
    );
    // Measured 5.4e-4: the point mass's floor.
    assert!(worst <= 1e-3 * peak, "{worst:e} N of {peak:e} N");
    // The body's own tensions: rtol 1e-10 against 1e-12.
    let mut tight_system = body_system.clone();
    tight_system.solver.rtol = 1e-12;
    tight_system.solver.atol = 1e-12;
    let tight = run_it(&tight_system, body_model.as_ref());
    let mut converged = 0.0f64;
    for (x, y) in body.samples.iter().zip(&tight.samples) {
        let n = x.deployment.unwrap().nodes;
        for e in (0..x.elements.len()).filter(|&e| layout.element_exists(e, n)) {
            converged = converged.max((x.elements[e].tension - y.elements[e].tension).abs());
        }
    }
    eprintln!(
        "the body's tensions converge to {:.1e} of the peak",
        converged / peak
    );
    assert!(converged <= 1e-6 * peak, "{converged:e} N of {peak:e} N");
}

#[test]
fn a_reel_at_a_body_retrieves_with_the_spin_handed_back() {
    // Out at 1 m/s for 8 s, back at 1 m/s for 7.5 s: every capture takes
    // its node's spin m r_r u â back from the body.
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/body-deployment.toml"),
    )
    .unwrap()
    .replace(
        "law = \"kinematic\"",
        "law = \"mechanism\"\nexit = \"reel\"\nreel_inertia = 0.02\nreel_radius = 0.1\nreel_axis = [0.0, 0.6, 0.8]\nposition_gain = 2.0\nrate_gain = 4.0",
    )
    .replace(
        "programme = [{ rate = 1.0, until = 100.0 }]",
        "programme = [{ rate = 1.0, until = 8.0 }, { rate = -1.0, until = 15.5 }]",
    )
    .replace("t_end = 100.0", "t_end = 15.5");
    let system = tros_spec::parse(&text, "reel-retrieval.toml").unwrap_or_else(|e| panic!("{e}"));
    let model = common::interpreted(&system);
    let rec = run_it(&system, model.as_ref());
    let d = rec.deployment.as_ref().unwrap();
    let (dp, dh) = momentum_drift(&rec);
    let (first, last) = (
        rec.samples[0].deployment.unwrap(),
        rec.samples.last().unwrap().deployment.unwrap(),
    );
    eprintln!(
        "births {}, captures {}, nodes {} → {}, s {:.4} m, |Δp|/|p| {dp:.2e}, |ΔH|/|H| {dh:.2e}, ledger {:.2e}",
        d.births,
        d.captures,
        first.nodes,
        last.nodes,
        last.deployed_length,
        rec.audit.relative_to_peak_kinetic
    );
    assert!(d.captures >= 6, "{} captures", d.captures);
    assert_conserved("a reel retrieving", &rec, 1e-9);
}

#[test]
fn a_brake_at_a_body_in_orbit_pays_out_alike_in_both_formulations() {
    // body-orbit-deployment{,-inertial}.toml through a brake of 2 mN: the
    // gravity gradient (3Ω² l m ≈ 4 mN at 100 m) pulls the tether out
    // against it. Angular momentum about Earth's centre holds (the
    // boundary's pair and the births' are internal, the field central),
    // and the two formulations' tensions agree to their global errors.
    let brake = |path: &str| {
        let text =
            std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(path))
                .unwrap()
                .replace("law = \"kinematic\"", "law = \"brake\"\nbrake_force = 2e-3")
                .replace(
                    "programme = [{ exponential = 3.399e-4, until = 2000.0 }]",
                    "",
                )
                // Stretched to the brake's 2 mN (EA = 1 N): unstretched, the brake
                // would pull the 1 g newest node straight back in, and any other
                // stretch rings the light nodes (10 rad/s) faster than u = 0.034.
                .replace(
                    "position = [-101.0, 0.0, 0.0]",
                    "position = [-101.2, 0.0, 0.0]",
                );
        let mut system = tros_spec::parse(&text, path).unwrap_or_else(|e| panic!("{e}"));
        // The store (400 m) runs out at 1494 s.
        system.solver.t_end = 1200.0;
        let model = common::interpreted(&system);
        let rec = run_it(&system, model.as_ref());
        (system, rec)
    };
    let (_, bf) = brake("specs/body-orbit-deployment.toml");
    let (_, inr) = brake("specs/body-orbit-deployment-inertial.toml");
    for rec in [&bf, &inr] {
        let (_, dh) = momentum_drift(rec);
        let last = rec.samples.last().unwrap().deployment.unwrap();
        eprintln!(
            "{}: {} births, s = {:.3} m, u = {:.4} m/s, |ΔH|/|H| {dh:.2e}, ledger {:.2e}",
            rec.model,
            rec.deployment.as_ref().unwrap().births,
            last.deployed_length,
            last.rate,
            rec.audit.relative_to_peak_kinetic
        );
        assert!(rec.deployment.as_ref().unwrap().births >= 5);
        assert!(dh <= 1e-13, "{}: angular momentum drifts {dh:e}", rec.model);
        assert!(
            rec.audit.relative_to_peak_kinetic <= 1e-11,
            "{}: ledger {:e}",
            rec.model,
            rec.audit.relative_to_peak_kinetic
        );
    }
    let (mut worst, mut peak) = (0.0f64, 0.0f64);
    for (x, y) in bf.samples.iter().zip(&inr.samples) {
        let n = x.deployment.unwrap().nodes;
        if n != y.deployment.unwrap().nodes {
            continue;
        }
        let layout = bf.deploy_layout.unwrap();
        for (e, (a, b)) in x.elements.iter().zip(&y.elements).enumerate() {
            if layout.element_exists(e, n) {
                worst = worst.max((a.tension - b.tension).abs());
                peak = peak.max(a.tension.abs());
            }
        }
    }
    eprintln!("tensions differ by {worst:.2e} N of {peak:.2e} N");
    assert!(
        worst <= 1e-6 * peak,
        "tensions differ by {worst:e} N of {peak:e}"
    );
}
