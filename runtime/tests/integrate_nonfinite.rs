//! A trial step that overflows is rejected and retried shorter; only a NaN
//! that persists down to the smallest step is a divergence (that case is
//! `integrate_rkf45::nan_reports_divergence_with_component`).

use tros_runtime::integrate::{integrate, FnSystem, NoObserver, Options, Termination};

/// `x'' = −x` whose right-hand side is NaN outside |x| ≤ 1.5 (the true
/// amplitude is 1): a much too long first step makes stages leave that
/// range, which must not end the run.
#[test]
fn overflowing_trial_steps_are_rejected_not_fatal() {
    let mut sys = FnSystem::new(2, |_t, y: &[f64], dy: &mut [f64]| {
        if y[0].abs() > 1.5 {
            dy[0] = f64::NAN;
            dy[1] = f64::NAN;
        } else {
            dy[0] = y[1];
            dy[1] = -y[0];
        }
    });
    let opts = Options {
        initial_step: Some(4.0),
        ..Options::with_tolerances(1e-10, 1e-10)
    };
    let sol = integrate(
        &mut sys,
        0.0,
        &[1.0, 0.0],
        10.0,
        &[10.0],
        &opts,
        &mut NoObserver,
    )
    .unwrap();
    assert_eq!(sol.termination, Termination::Completed);
    assert!(sol.stats.rejected_steps >= 1);
    // Global error at tol 1e-10 over 1.6 periods is ~1e-8 (see the
    // harmonic-oscillator test); a run derailed by the NaN would be far off.
    assert!(
        (sol.y[0] - 10f64.cos()).abs() < 1e-7,
        "x(10) = {}",
        sol.y[0]
    );
}
