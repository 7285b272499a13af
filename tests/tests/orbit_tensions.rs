//! Tensions in orbit (the inertial formulation's accuracy): the bundled
//! tethered satellite's element tensions over 200 s in the inertial
//! formulation against (a) the same run at much tighter tolerances with
//! another method and (b) the body-frame formulation's run.
//!
//! The elements are 100 m long and stretched by ~1e-4 m while the body is
//! 6.8e6 m from the Earth's centre: a tension computed from inertial
//! coordinates carries ε·7e6 m ≈ 1.5e-9 m of rounding per length, ~1e-5 of
//! the stretch per evaluation, and the integration accumulates it. The
//! inertial formulation integrates the nodes relative to the body's reference
//! point, so lengths are differences of ~1e3 m numbers.

mod common;
use common::*;
use tros_runtime::simulate::{run, RunOptions};
use tros_runtime::{Outcome, RunRecord};
use tros_spec::Method;

/// 200 s: ~three periods of the tether's slowest axial mode and long enough
/// for rounding to accumulate, short enough for a test.
const T_END: f64 = 200.0;

fn run_for(name: &str, tight: bool) -> RunRecord {
    let mut system = load(name);
    system.solver.t_end = T_END;
    if tight {
        // DOP853 at 1e-14: an independent method whose global error is far
        // below the spec's RKF45 at atol 1e-12, rtol 1e-11.
        system.solver.method = Method::Dop853;
        system.solver.rtol = 1e-14;
        system.solver.atol = 1e-14;
    }
    let model = compiled(&system);
    let rec = run(&system, model.as_ref(), &RunOptions::default()).unwrap();
    assert_eq!(rec.outcome, Outcome::Completed, "{name}");
    rec
}

/// The largest |tension| of a run (N).
fn peak_tension(rec: &RunRecord) -> f64 {
    rec.samples
        .iter()
        .flat_map(|s| s.elements.iter().map(|e| e.tension.abs()))
        .fold(0.0, f64::max)
}

/// Worst tension difference over all samples and elements (N).
fn worst_difference(a: &RunRecord, b: &RunRecord) -> f64 {
    assert_eq!(a.samples.len(), b.samples.len());
    let mut worst = 0.0f64;
    for (x, y) in a.samples.iter().zip(&b.samples) {
        assert_eq!(x.t, y.t);
        for (ex, ey) in x.elements.iter().zip(&y.elements) {
            worst = worst.max((ex.tension - ey.tension).abs());
        }
    }
    worst
}

#[test]
fn inertial_tensions_in_orbit_match_a_tight_run_and_the_body_frame() {
    let (inertial, tight, body_frame) = std::thread::scope(|s| {
        let i = s.spawn(|| run_for("tethered-satellite-inertial", false));
        let t = s.spawn(|| run_for("tethered-satellite-inertial", true));
        let b = run_for("tethered-satellite-body-frame", false);
        (i.join().unwrap(), t.join().unwrap(), b)
    });
    // Normalised by the run's largest tension: the tether is released
    // unstretched, so every element's tension starts at zero and oscillates
    // through small values, where a difference relative to the local tension
    // would mean nothing; the peak is the scale the tension is known on.
    let peak = peak_tension(&tight);
    assert!(peak > 0.0);
    let to_tight = worst_difference(&inertial, &tight) / peak;
    let to_body = worst_difference(&inertial, &body_frame) / peak;
    let body_to_tight = worst_difference(&body_frame, &tight) / peak;
    println!(
        "tensions over {T_END} s (peak {peak:.4e} N), worst difference / peak: \
         inertial vs tight inertial {to_tight:.2e}, inertial vs body frame {to_body:.2e}, \
         body frame vs tight inertial {body_to_tight:.2e}"
    );
    // The requirement (issue): ≤ 1e-4 of the peak tension. The spec's
    // tolerances (rtol 1e-11 on positions of ~1e3 m, i.e. ~1e-8 m against
    // a ~1e-4 m stretch) allow ~1e-4 of global error in the stretch; the
    // body frame measured 2e-5 against an independent reference.
    assert!(to_tight <= 1e-4, "inertial vs tight: {to_tight:e}");
    assert!(to_body <= 1e-4, "inertial vs body frame: {to_body:e}");
}
