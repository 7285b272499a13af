//! The run driver on a hand-written elastic pendulum: one free bob on a
//! spring to a fixed pin, uniform gravity.

#[path = "simulate_support/mod.rs"]
mod support;

use support::SpringNet;
use tros_runtime::simulate::{
    initial_state, integrator_options, output_times, run, run_with, RunError, RunOptions,
};
use tros_runtime::{Model, Outcome};
use tros_spec::{Initial, System};

const G: f64 = 9.81;
const M: f64 = 2.0;
const L: f64 = 1.0;
const EA: f64 = 2000.0; // k = 2000 N/m, axial ω = 31.6 rad/s

/// Pendulum released at 60° from the vertical, spring stretched 5 %.
fn pendulum(tension_only: bool) -> (SpringNet, System) {
    let mut net = SpringNet::new([0.0, -G]);
    let pin = net.add_point("pin", 0.0, Some([0.0, 0.0]));
    let bob = net.add_point("bob", M, None);
    net.add_spring(pin, bob, L, EA);
    net.springs[0].tension_only = tension_only;
    let th = 60f64.to_radians();
    let q0 = [-1.05 * L * th.sin(), -1.05 * L * th.cos()];
    let system = net.system(&q0, &[0.0, 0.0], &[]);
    (net, system)
}

fn quiet() -> RunOptions {
    RunOptions::default()
}

/// Energy is conserved over every accepted step to a level set by the
/// tolerances: each step's local error is ≤ tol relative to the state, so
/// the energy moves by about tol·E_scale per step at most.
#[test]
fn energy_is_conserved_to_the_tolerance() {
    let mut drifts = Vec::new();
    for &tol in &[1e-6, 1e-8, 1e-10] {
        let (net, mut system) = pendulum(false);
        system.solver.atol = tol;
        system.solver.rtol = tol;
        system.solver.t_end = 5.0;
        let rec = run(&system, &net, &quiet()).unwrap();
        assert_eq!(rec.outcome, Outcome::Completed);
        // Energy scale: the potential drop through the swing.
        let e_scale = M * G * L;
        let bound = 2.0 * rec.stats.accepted_steps as f64 * tol * e_scale;
        eprintln!(
            "pendulum tol {tol:e}: max drift {:.3e} J at t = {:.3} s, relative to peak kinetic \
             {:.3e}, final {:.3e}; {} steps ({} rejected), bound {bound:.3e}",
            rec.audit.max_abs_drift,
            rec.audit.max_drift_time,
            rec.audit.relative_to_peak_kinetic,
            rec.audit.final_drift,
            rec.stats.accepted_steps,
            rec.stats.rejected_steps
        );
        assert!(rec.audit.max_abs_drift <= bound, "tol {tol:e}");
        assert!(rec.audit.final_drift.abs() <= rec.audit.max_abs_drift);
        assert!(
            rec.audit.peak_kinetic > 0.5 * e_scale,
            "the bob swings through"
        );
        // The audit is on every step, so it sees at least the drift of the
        // samples.
        let e0 = rec.samples[0].total();
        for s in &rec.samples {
            assert!((s.total() - e0).abs() <= rec.audit.max_abs_drift * (1.0 + 1e-9) + 1e-15);
        }
        drifts.push(rec.audit.max_abs_drift);
        assert!(rec.stats.wall_time_s > 0.0);
    }
    assert!(
        drifts[1] < drifts[0] && drifts[2] < drifts[1],
        "drift must fall with tol: {drifts:?}"
    );
}

/// Samples at 0, 0.1, …, 2.0 (each exactly k·0.1) plus the shape time
/// 0.25; the shape time 0.3 coincides with 3·0.1 = 0.30000000000000004 up
/// to rounding and replaces it; 5.0 is outside the run.
#[test]
fn samples_at_the_right_times() {
    let (net, mut system) = pendulum(false);
    system.solver.t_end = 2.0;
    system.output.interval = 0.1;
    system.output.shape_times = vec![0.25, 0.3, 5.0];
    let mut expected: Vec<f64> = (0..=20).map(|k| k as f64 * 0.1).collect();
    assert_ne!(expected[3], 0.3);
    expected[3] = 0.3;
    expected[20] = 2.0;
    expected.push(0.25);
    expected.sort_by(f64::total_cmp);
    assert_eq!(output_times(&system), expected);
    let rec = run(&system, &net, &quiet()).unwrap();
    let times: Vec<f64> = rec.samples.iter().map(|s| s.t).collect();
    assert_eq!(times, expected);
    // Sample contents are those of the state.
    for s in &rec.samples {
        assert_eq!(s.positions.len(), 4);
        assert_eq!(&s.positions[..2], &[0.0, 0.0], "the pin stays");
        assert_eq!(&s.positions[2..], &s.q[..]);
        assert_eq!(&s.velocities[2..], &s.v[..]);
        let len = (s.q[0] * s.q[0] + s.q[1] * s.q[1]).sqrt();
        assert!((s.elements[0].length - len).abs() < 1e-15);
        assert!((s.elements[0].tension - EA * (len - L) / L).abs() < 1e-9);
        assert_eq!(s.work, 0.0);
    }
    assert_eq!(rec.point_names, vec!["pin", "bob"]);
    assert_eq!(rec.element_names, vec!["spring#1"]);
    // An interval that does not divide t_end still ends at t_end.
    system.solver.t_end = 0.35;
    assert_eq!(output_times(&system).last(), Some(&0.35));
    assert_eq!(output_times(&system).len(), 6); // 0, .1, .2, .25 (shape), .3, .35
}

/// A constant horizontal force on the bob: its work `P·(x − x0)` is
/// reported, and kinetic + elastic + gravity − work is conserved.
#[test]
fn work_of_external_force() {
    let (mut net, _) = pendulum(false);
    net.external.push((1, [5.0, 0.0]));
    let th = 60f64.to_radians();
    let q0 = [-1.05 * L * th.sin(), -1.05 * L * th.cos()];
    let mut system = net.system(&q0, &[0.0, 0.0], &[]);
    system.solver.t_end = 3.0;
    let rec = run(&system, &net, &quiet()).unwrap();
    let e0 = rec.samples[0].total();
    for s in &rec.samples {
        let w = 5.0 * (s.q[0] - q0[0]);
        assert!((s.work - w).abs() < 1e-12, "work {} vs {w}", s.work);
        assert!(
            (s.total() - e0).abs() < 1e-6,
            "t {}: {}",
            s.t,
            s.total() - e0
        );
    }
    assert!(
        rec.samples.iter().any(|s| s.work.abs() > 1.0),
        "the force does real work"
    );
}

/// Forces turn NaN once the bob passes x = 0 (it starts at x < 0 and
/// swings right): the run ends as diverged there, names the bob, and keeps
/// the samples before.
#[test]
fn divergence_names_the_point_and_keeps_samples() {
    let (clean, mut system) = pendulum(false);
    system.solver.t_end = 3.0;
    system.output.interval = 0.001;
    let reference = run(&system, &clean, &quiet()).unwrap();
    let cross = reference
        .samples
        .iter()
        .position(|s| s.q[0] > 0.0)
        .expect("crosses x = 0");
    let (t_before, t_after) = (reference.samples[cross - 1].t, reference.samples[cross].t);

    let mut poisoned = clean.clone();
    poisoned.nan_beyond_x = Some((1, 0.0));
    let rec = run(&system, &poisoned, &quiet()).unwrap();
    match &rec.outcome {
        Outcome::Diverged { t, point, reason } => {
            eprintln!("diverged at t = {t} (crossing in [{t_before}, {t_after}]): {reason}");
            assert_eq!(point.as_deref(), Some("bob"));
            assert!(reason.contains("bob") && reason.contains("NaN"), "{reason}");
            assert!(*t <= t_after, "t {t}");
            assert!(*t >= t_before - reference.stats.largest_step, "t {t}");
            let last = rec.samples.last().unwrap();
            assert!(last.t <= *t);
            assert!(rec.samples.len() >= cross - 1);
            assert!(rec
                .samples
                .iter()
                .all(|s| s.q.iter().all(|x| x.is_finite())));
        }
        other => panic!("expected a divergence, got {other:?}"),
    }
}

/// `Initial::Static`: the bob hangs at `y = −(l + m g l/EF)`; released at
/// rest there it stays (velocities at round-off/tolerance level).
#[test]
fn static_initial_state_stays_at_rest() {
    let (net, mut system) = pendulum(false);
    system.initial = Initial::Static { held: vec![] };
    let (q, v, report) = initial_state(&system, &net).unwrap();
    let report = report.expect("a static report");
    let y_eq = -(L + M * G * L / EA);
    assert!(
        q[0].abs() < 1e-12 && (q[1] - y_eq).abs() < 1e-12,
        "q = {q:?}"
    );
    assert_eq!(v, vec![0.0, 0.0]);
    assert!(report.residual <= 1e-9 && report.iterations >= 1);
    assert!(report.held.is_empty());
    system.solver.t_end = 1.0;
    let rec = run(&system, &net, &quiet()).unwrap();
    assert_eq!(rec.statics.as_ref(), Some(&report));
    for s in &rec.samples {
        assert!(s.v.iter().all(|x| x.abs() < 1e-8), "t {}: v {:?}", s.t, s.v);
    }
    // Holding the bob keeps it where it was given.
    system.initial = Initial::Static { held: vec![1] };
    let (q, _, report) = initial_state(&system, &net).unwrap();
    assert_eq!(q, system.initial_state().0);
    assert_eq!(report.unwrap().held, vec!["bob".to_string()]);
}

/// A tension-only spring thrown slack: the slack/taut kinks are located
/// and counted, energy stays conserved through them.
#[test]
fn tension_only_kinks_are_located() {
    let (net, mut system) = pendulum(true);
    // Hanging straight down, thrown upward at 3 m/s: slack after 5 mm.
    system.points[1].position = vec![0.0, -(L + 0.005)];
    system.points[1].velocity = vec![0.0, 3.0];
    system.solver.t_end = 2.0;
    system.solver.atol = 1e-9;
    system.solver.rtol = 1e-9;
    assert_eq!(net.n_events(), 1);
    let rec = run(&system, &net, &quiet()).unwrap();
    assert_eq!(rec.outcome, Outcome::Completed);
    eprintln!(
        "tension-only: {} events, drift {:.3e} J, {} steps",
        rec.stats.events_located, rec.audit.max_abs_drift, rec.stats.accepted_steps
    );
    assert!(rec.stats.events_located >= 2);
    assert!(
        rec.samples.iter().any(|s| s.elements[0].tension == 0.0),
        "goes slack"
    );
    assert!(rec.audit.max_abs_drift < 1e-5);
}

/// A model built from another spec is refused with an actionable message.
#[test]
fn mismatched_model_is_a_setup_error() {
    let (net, mut system) = pendulum(false);
    system.spec_hash = "ffffffffffffffff".into();
    let err = run(&system, &net, &quiet()).unwrap_err();
    assert!(matches!(err, RunError::ModelMismatch { .. }));
    assert!(err.to_string().contains("rebuild"), "{err}");
    let (net, mut system) = pendulum(false);
    system.solver.atol = -1.0;
    let err = run(&system, &net, &quiet()).unwrap_err();
    assert!(err.to_string().contains("atol"), "{err}");
}

/// `run_with` and local extrapolation: propagating the 5th-order solution
/// (as the classic RKF45 codes do) is more accurate at the same tolerance
/// than the 4th-order one; both against a run at tolerance 1e-13.
#[test]
fn local_extrapolation_through_run_with() {
    let (net, mut system) = pendulum(false);
    system.solver.t_end = 2.0;
    system.solver.atol = 1e-13;
    system.solver.rtol = 1e-13;
    let reference = run(&system, &net, &quiet()).unwrap();
    let exact = reference.samples.last().unwrap().q.clone();
    system.solver.atol = 1e-8;
    system.solver.rtol = 1e-8;
    let mut errors = Vec::new();
    for extrapolate in [false, true] {
        let iopts = tros_runtime::integrate::Options {
            local_extrapolation: extrapolate,
            ..integrator_options(&system)
        };
        let rec = run_with(&system, &net, &quiet(), &iopts).unwrap();
        assert_eq!(rec.outcome, Outcome::Completed);
        let q = &rec.samples.last().unwrap().q;
        let err = (q[0] - exact[0]).abs().max((q[1] - exact[1]).abs());
        eprintln!(
            "extrapolation {extrapolate}: error {err:.3e}, drift {:.3e} J",
            rec.audit.max_abs_drift
        );
        errors.push(err);
    }
    assert!(errors[1] < errors[0], "{errors:?}");
}

/// A step floor the stiff spring cannot respect, and a step budget, end
/// the run as diverged with a reason (and, for the floor, the point).
#[test]
fn step_floor_and_budget_are_divergences() {
    let (net, mut system) = pendulum(false);
    system.solver.min_step = 0.05; // the axial period is 0.2 s: steps must be smaller
    system.solver.max_step = 1.0;
    match run(&system, &net, &quiet()).unwrap().outcome {
        Outcome::Diverged { point, reason, .. } => {
            assert_eq!(point.as_deref(), Some("bob"));
            assert!(reason.contains("min_step"), "{reason}");
        }
        other => panic!("expected a divergence, got {other:?}"),
    }
    let (net, mut system) = pendulum(false);
    system.solver.max_steps = 50;
    let rec = run(&system, &net, &quiet()).unwrap();
    match &rec.outcome {
        Outcome::Diverged { t, reason, .. } => {
            assert!(reason.contains("max_steps = 50"), "{reason}");
            assert!(*t > 0.0 && *t < system.solver.t_end);
            assert_eq!(rec.stats.accepted_steps + rec.stats.rejected_steps, 50);
            assert!(!rec.samples.is_empty());
        }
        other => panic!("expected a divergence, got {other:?}"),
    }
}
