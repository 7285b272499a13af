//! RKF45 against closed forms: accuracy, tolerance proportionality, exact
//! output times, event location, divergence reporting.

use tros_runtime::integrate::{
    integrate, Divergence, FnSystem, NoObserver, Observer, Options, Termination,
};

/// Records outputs and accepted steps.
#[derive(Default)]
struct Recorder {
    outputs: Vec<(f64, Vec<f64>)>,
    steps: Vec<f64>,
    events: Vec<(f64, usize)>,
}

impl Observer for Recorder {
    fn step(&mut self, t: f64, _y: &[f64]) -> Result<(), String> {
        self.steps.push(t);
        Ok(())
    }
    fn output(&mut self, t: f64, y: &[f64]) {
        self.outputs.push((t, y.to_vec()));
    }
    fn event(&mut self, t: f64, _y: &[f64], k: usize) {
        self.events.push((t, k));
    }
}

fn oscillator() -> FnSystem<impl FnMut(f64, &[f64], &mut [f64])> {
    FnSystem::new(2, |_t, y: &[f64], dy: &mut [f64]| {
        dy[0] = y[1];
        dy[1] = -y[0];
    })
}

/// Harmonic oscillator `x'' = −x`, `x(0) = 1`, `x'(0) = 0`: `x = cos t`,
/// `x' = −sin t`. Over 10 s (1.6 periods) the global error of a
/// tolerance-controlled RKF45 stays within a small multiple of the
/// tolerance times the number of periods.
#[test]
fn harmonic_oscillator_matches_cos_sin() {
    for &tol in &[1e-6, 1e-9, 1e-12] {
        let opts = Options::with_tolerances(tol, tol);
        let times: Vec<f64> = (0..=20).map(|i| 0.5 * i as f64).collect();
        let mut rec = Recorder::default();
        let sol = integrate(
            &mut oscillator(),
            0.0,
            &[1.0, 0.0],
            10.0,
            &times,
            &opts,
            &mut rec,
        )
        .unwrap();
        assert_eq!(sol.termination, Termination::Completed);
        assert_eq!(rec.outputs.len(), times.len());
        let mut max_err = 0.0f64;
        for (t, y) in &rec.outputs {
            max_err = max_err
                .max((y[0] - t.cos()).abs())
                .max((y[1] + t.sin()).abs());
        }
        eprintln!(
            "oscillator tol {tol:e}: max error {max_err:.3e}, {} accepted, {} rejected",
            sol.stats.accepted_steps, sol.stats.rejected_steps
        );
        // The local error per step is held below tol (error per step, not
        // per unit step), so the global error is at most about the sum of
        // the local errors: steps × tol (and round-off).
        let bound = 2.0 * sol.stats.accepted_steps as f64 * tol + 1e-13;
        assert!(
            max_err < bound,
            "tol {tol:e}: error {max_err:e} > {bound:e}"
        );
        // And it is not trivially exact: the error is a real function of tol.
        assert!(
            max_err > 1e-3 * tol,
            "tol {tol:e}: error {max_err:e} suspiciously small"
        );
    }
}

/// `y' = y²`, `y(0) = 1`: `y = 1/(1 − t)`; on [0, 0.9] the solution grows
/// tenfold, so the step depends on the state. The global error must fall
/// with the tolerance, roughly in proportion (slope near 1 in log-log for a
/// tolerance-proportional method; RKF45 propagating the 4th-order solution
/// with a 4th-order error estimate is close to that).
#[test]
fn global_error_falls_with_tolerance_state_dependent_problem() {
    let tols = [1e-4, 1e-6, 1e-8, 1e-10];
    let mut errs = Vec::new();
    for &tol in &tols {
        let mut sys = FnSystem::new(1, |_t, y: &[f64], dy: &mut [f64]| dy[0] = y[0] * y[0]);
        let opts = Options::with_tolerances(tol, tol);
        let sol = integrate(&mut sys, 0.0, &[1.0], 0.9, &[], &opts, &mut NoObserver).unwrap();
        assert_eq!(sol.termination, Termination::Completed);
        assert_eq!(sol.t, 0.9);
        let exact = 1.0 / (1.0 - 0.9);
        let err = (sol.y[0] - exact).abs() / exact;
        eprintln!(
            "y'=y^2 tol {tol:e}: rel error {err:.3e}, {} steps",
            sol.stats.accepted_steps
        );
        errs.push(err);
    }
    for w in errs.windows(2) {
        assert!(
            w[1] < w[0] / 10.0,
            "error did not fall by 10x per 100x tolerance: {errs:?}"
        );
    }
    let slope = (errs[3].ln() - errs[0].ln()) / (tols[3].ln() - tols[0].ln());
    eprintln!("log-log slope of error vs tolerance: {slope:.3}");
    assert!((0.6..1.3).contains(&slope), "slope {slope}");
}

/// Logistic equation `y' = y (1 − y)`, `y(0) = 0.1`: closed form
/// `y = 1/(1 + 9 e^{−t})`. Local extrapolation (propagating the 5th-order
/// solution) must be at least as accurate at the same tolerance.
#[test]
fn logistic_with_and_without_local_extrapolation() {
    let exact = |t: f64| 1.0 / (1.0 + 9.0 * (-t).exp());
    let mut errs = [0.0; 2];
    for (j, &extrap) in [false, true].iter().enumerate() {
        let mut sys = FnSystem::new(1, |_t, y: &[f64], dy: &mut [f64]| {
            dy[0] = y[0] * (1.0 - y[0])
        });
        let opts = Options {
            local_extrapolation: extrap,
            ..Options::with_tolerances(1e-9, 1e-9)
        };
        let mut rec = Recorder::default();
        let times: Vec<f64> = (1..=10).map(|i| i as f64).collect();
        integrate(&mut sys, 0.0, &[0.1], 10.0, &times, &opts, &mut rec).unwrap();
        errs[j] = rec
            .outputs
            .iter()
            .map(|(t, y)| (y[0] - exact(*t)).abs())
            .fold(0.0, f64::max);
    }
    eprintln!(
        "logistic tol 1e-9: error 4th-order {:.3e}, extrapolated {:.3e}",
        errs[0], errs[1]
    );
    assert!(errs[0] < 1e-7);
    assert!(errs[1] <= errs[0]);
}

/// Output times are hit exactly (bitwise), and dense output does not slow
/// the integration down: with 1000 output times the accepted steps are at
/// most the free-running count plus one per output time.
#[test]
fn output_times_hit_exactly_without_shrinking_the_step() {
    let opts = Options::with_tolerances(1e-10, 1e-10);
    let free = integrate(
        &mut oscillator(),
        0.0,
        &[1.0, 0.0],
        10.0,
        &[],
        &opts,
        &mut NoObserver,
    )
    .unwrap();
    let times: Vec<f64> = (0..=1000).map(|i| i as f64 * 0.01).collect();
    let mut rec = Recorder::default();
    let dense = integrate(
        &mut oscillator(),
        0.0,
        &[1.0, 0.0],
        10.0,
        &times,
        &opts,
        &mut rec,
    )
    .unwrap();
    let got: Vec<f64> = rec.outputs.iter().map(|o| o.0).collect();
    assert_eq!(
        got, times,
        "output times must be exactly the requested ones"
    );
    assert_eq!(*rec.steps.last().unwrap(), 10.0);
    eprintln!(
        "free: {} accepted; with 1001 outputs: {} accepted",
        free.stats.accepted_steps, dense.stats.accepted_steps
    );
    assert!(dense.stats.accepted_steps <= free.stats.accepted_steps + 1000);
    // Sparse outputs: the step count stays close to the free-running one.
    let sparse_times = [0.0, 2.5, 5.0, 7.5, 10.0];
    let sparse = integrate(
        &mut oscillator(),
        0.0,
        &[1.0, 0.0],
        10.0,
        &sparse_times,
        &opts,
        &mut NoObserver,
    )
    .unwrap();
    assert!(sparse.stats.accepted_steps <= free.stats.accepted_steps + 4);
    // Step statistics are those of the controller.
    assert!(dense.stats.smallest_step > 0.0);
    assert!(dense.stats.largest_step <= free.stats.largest_step * 1.0001);
}

/// The step statistics for a fixed problem and tolerance (Kepler orbit,
/// eccentricity 0.6, one period, atol = rtol = 1e-8). A change here means
/// the controller or the coefficients changed.
#[test]
fn kepler_step_statistics_snapshot() {
    let e: f64 = 0.6;
    let mut sys = FnSystem::new(4, |_t, y: &[f64], dy: &mut [f64]| {
        let r3 = (y[0] * y[0] + y[1] * y[1]).powf(1.5);
        dy[0] = y[2];
        dy[1] = y[3];
        dy[2] = -y[0] / r3;
        dy[3] = -y[1] / r3;
    });
    // Periapsis at (1 − e, 0), speed sqrt((1 + e)/(1 − e)), period 2π (a = 1).
    let y0 = [1.0 - e, 0.0, 0.0, ((1.0 + e) / (1.0 - e)).sqrt()];
    let opts = Options::with_tolerances(1e-8, 1e-8);
    let period = 2.0 * std::f64::consts::PI;
    let sol = integrate(&mut sys, 0.0, &y0, period, &[], &opts, &mut NoObserver).unwrap();
    // Closed form: back at periapsis after one period.
    let dist = ((sol.y[0] - y0[0]).powi(2) + (sol.y[1] - y0[1]).powi(2)).sqrt();
    eprintln!("kepler e=0.6 tol 1e-8: position error after one period {dist:.3e}");
    assert!(dist < 1e-5);
    let rounded = |x: f64| format!("{x:.6e}");
    insta::assert_snapshot!(format!(
        "accepted {}\nrejected {}\nrhs {}\nsmallest {}\nlargest {}",
        sol.stats.accepted_steps,
        sol.stats.rejected_steps,
        sol.stats.rhs_evaluations,
        rounded(sol.stats.smallest_step),
        rounded(sol.stats.largest_step)
    ));
    // RHS count: the starting heuristic evaluates f(t0, y0) (reused as the
    // first stage of step 1) and one trial; each attempt evaluates five
    // stages, each accepted step after the first one more first stage
    // (reused after a rejection).
    let attempts = sol.stats.accepted_steps + sol.stats.rejected_steps;
    assert_eq!(
        sol.stats.rhs_evaluations,
        2 + 5 * attempts + (sol.stats.accepted_steps - 1),
        "rhs evaluations"
    );
}

/// NaN in the right-hand side after t = 1: the run stops there with a
/// divergence naming the component.
#[test]
fn nan_reports_divergence_with_component() {
    let mut sys = FnSystem::new(3, |t, y: &[f64], dy: &mut [f64]| {
        dy[0] = 1.0;
        dy[1] = -y[1];
        dy[2] = if t > 1.0 { f64::NAN } else { 0.0 };
    });
    let opts = Options::with_tolerances(1e-8, 1e-8);
    let sol = integrate(
        &mut sys,
        0.0,
        &[0.0, 1.0, 0.0],
        5.0,
        &[],
        &opts,
        &mut NoObserver,
    )
    .unwrap();
    match sol.termination {
        Termination::Diverged {
            t,
            component,
            divergence,
        } => {
            assert_eq!(component, Some(2));
            assert_eq!(divergence, Divergence::NonFinite);
            assert!(t <= 1.0 && t > 0.5, "t = {t}");
            assert_eq!(sol.t, t);
            assert!(sol.y.iter().all(|v| v.is_finite()));
        }
        other => panic!("expected divergence, got {other:?}"),
    }
}

/// `y' = y²` from 1 blows up at t = 1: integrating to 2 must end in a
/// divergence near t = 1, not in a hang or a panic.
#[test]
fn blow_up_is_a_divergence() {
    let mut sys = FnSystem::new(1, |_t, y: &[f64], dy: &mut [f64]| dy[0] = y[0] * y[0]);
    let opts = Options {
        min_step: 1e-12,
        ..Options::with_tolerances(1e-8, 1e-8)
    };
    let sol = integrate(&mut sys, 0.0, &[1.0], 2.0, &[], &opts, &mut NoObserver).unwrap();
    match sol.termination {
        Termination::Diverged {
            t,
            component,
            divergence,
        } => {
            eprintln!("blow-up: diverged at t = {t} ({divergence}), component {component:?}");
            assert!((t - 1.0).abs() < 1e-3, "t = {t}");
            assert_eq!(component, Some(0));
        }
        other => panic!("expected divergence, got {other:?}"),
    }
}

/// The step budget ends the run as a divergence; the observer can stop it.
#[test]
fn step_budget_and_observer_stop() {
    let opts = Options {
        max_steps: 10,
        ..Options::with_tolerances(1e-12, 1e-12)
    };
    let sol = integrate(
        &mut oscillator(),
        0.0,
        &[1.0, 0.0],
        10.0,
        &[],
        &opts,
        &mut NoObserver,
    )
    .unwrap();
    assert!(matches!(
        sol.termination,
        Termination::Diverged {
            divergence: Divergence::StepBudget { max_steps: 10 },
            ..
        }
    ));
    struct StopAt(f64);
    impl Observer for StopAt {
        fn step(&mut self, t: f64, _y: &[f64]) -> Result<(), String> {
            if t > self.0 {
                Err("enough".into())
            } else {
                Ok(())
            }
        }
    }
    let opts = Options::with_tolerances(1e-8, 1e-8);
    let sol = integrate(
        &mut oscillator(),
        0.0,
        &[1.0, 0.0],
        10.0,
        &[],
        &opts,
        &mut StopAt(3.0),
    )
    .unwrap();
    match sol.termination {
        Termination::Stopped { t, reason } => {
            assert!(t > 3.0 && t < 4.0);
            assert_eq!(reason, "enough");
        }
        other => panic!("expected stop, got {other:?}"),
    }
}

/// Bad settings are setup errors, not panics.
#[test]
fn invalid_settings_are_errors() {
    let bad = Options {
        atol: -1.0,
        ..Options::default()
    };
    assert!(integrate(
        &mut oscillator(),
        0.0,
        &[1.0, 0.0],
        1.0,
        &[],
        &bad,
        &mut NoObserver
    )
    .is_err());
    let opts = Options::default();
    assert!(integrate(
        &mut oscillator(),
        0.0,
        &[1.0],
        1.0,
        &[],
        &opts,
        &mut NoObserver
    )
    .is_err());
    assert!(integrate(
        &mut oscillator(),
        1.0,
        &[1.0, 0.0],
        0.0,
        &[],
        &opts,
        &mut NoObserver
    )
    .is_err());
    assert!(integrate(
        &mut oscillator(),
        0.0,
        &[f64::NAN, 0.0],
        1.0,
        &[],
        &opts,
        &mut NoObserver
    )
    .is_err());
}

/// The RMS error norm on an oscillator padded with 30 components that stay
/// zero: the norm is `sqrt((e₀² + e₁²)/32)`, between `max/√32` and `max/4`,
/// so at the controller's equilibrium (`err ∝ h⁵`) its steps are longer than
/// the max-norm's by `(max/rms)^(1/5)`, between `4^0.2 = 1.32` and
/// `32^0.1 = 1.41`; the count of steps falls by that ratio (asserted within
/// 1.28–1.45: the start-up steps and the landing on `t_end` are off the
/// equilibrium).
#[test]
fn rms_norm_takes_the_predicted_longer_steps() {
    use tros_runtime::integrate::ErrorNorm;
    let padded = || {
        FnSystem::new(32, |_t, y: &[f64], dy: &mut [f64]| {
            dy.fill(0.0);
            dy[0] = y[1];
            dy[1] = -y[0];
        })
    };
    let mut y0 = vec![0.0; 32];
    y0[0] = 1.0;
    let steps = |norm: ErrorNorm| {
        let opts = Options {
            norm,
            ..Options::with_tolerances(1e-10, 1e-10)
        };
        let sol = integrate(&mut padded(), 0.0, &y0, 200.0, &[], &opts, &mut NoObserver).unwrap();
        assert_eq!(sol.termination, Termination::Completed);
        let err = (sol.y[0] - 200f64.cos()).abs();
        (sol.stats.accepted_steps as f64, err)
    };
    let (n_max, e_max) = steps(ErrorNorm::Max);
    let (n_rms, e_rms) = steps(ErrorNorm::Rms);
    let ratio = n_max / n_rms;
    eprintln!("max norm {n_max} steps (error {e_max:.2e}), rms {n_rms} steps (error {e_rms:.2e}), ratio {ratio:.3}");
    assert!((1.28..=1.45).contains(&ratio), "step ratio {ratio}");
    // Longer steps, larger error: at 5th order, about ratio⁵ ≈ 4–5.7 times.
    assert!(e_rms > e_max, "rms error {e_rms:e} vs max {e_max:e}");
}
