//! The tension-only law on the paper's falling tether. Until the first
//! element goes slack it is the bilateral model exactly, so both runs must
//! agree up to then within the integrator's own global error; after it the
//! motion is chaotic (a 1e-12 m change of the start moves the payload by
//! centimetres at 12 s), so only conservation is tested there: slack/taut
//! switches are located as events, and the energy audit over every step
//! shows no kink error.

mod common;
use common::*;
use tros_runtime::simulate::{run, RunOptions};
use tros_runtime::{Outcome, RunRecord};

fn max_diff_before(a: &RunRecord, b: &RunRecord, t_stop: f64) -> (f64, usize) {
    let mut worst = 0.0f64;
    let mut n = 0;
    for (x, y) in a.samples.iter().zip(&b.samples) {
        assert_eq!(x.t, y.t);
        if x.t >= t_stop {
            break;
        }
        n += 1;
        for (p, q) in x.positions.iter().zip(&y.positions) {
            worst = worst.max((p - q).abs());
        }
    }
    (worst, n)
}

#[test]
fn tension_only_agrees_with_bilateral_until_first_slack_and_conserves_energy() {
    let bil = load("falling-5kg");
    let ten = load("falling-5kg-tension-only");
    assert!(ten
        .elements
        .iter()
        .all(|e| e.law == tros_spec::Law::TensionOnly));
    let kb = compiled(&bil);
    let rb = run(&bil, kb.as_ref(), &RunOptions::default()).unwrap();
    let rt = run(&ten, compiled(&ten).as_ref(), &RunOptions::default()).unwrap();
    assert_eq!(rt.outcome, Outcome::Completed);

    // The straight start has strains of ±1e-16 from rounding the node
    // positions; the first real slack is a compression far beyond that.
    let first_slack = rb
        .samples
        .iter()
        .find(|s| s.elements.iter().any(|e| e.strain < -1e-12))
        .map(|s| s.t)
        .expect("the falling tether goes slack somewhere");
    assert!(
        (4.0..5.5).contains(&first_slack),
        "first slack at {first_slack} s"
    );

    // The bilateral run's own global error, against a 100× tighter run of the
    // same kernels: two runs of the same equations with different step
    // sequences may differ by about that much.
    let mut tight = bil.clone();
    tight.solver.atol = 1e-14;
    tight.solver.rtol = 1e-13;
    tight.solver.t_end = first_slack;
    tight.output.shape_times.retain(|&t| t <= first_slack);
    let rref = run(&tight, kb.as_ref(), &RunOptions::default()).unwrap();
    let (global_error, _) = max_diff_before(&rb, &rref, first_slack);
    let (worst, compared) = max_diff_before(&rb, &rt, first_slack);
    eprintln!(
        "first slack before t = {first_slack} s; bilateral global error {global_error:.3e} m; \
         tension-only vs bilateral {worst:.3e} m over {compared} samples; \
         tension-only: {} events, drift {:.3e} J over 12 s, {} accepted / {} rejected steps",
        rt.stats.events_located,
        rt.audit.max_abs_drift,
        rt.stats.accepted_steps,
        rt.stats.rejected_steps
    );
    assert!(compared > 400, "too few samples before the first slack");
    assert!(
        worst <= 10.0 * global_error.max(1e-12),
        "bilateral and tension-only differ by {worst:e} m before any slack (global error {global_error:e} m)"
    );
    assert!(
        rt.stats.events_located > 0,
        "no slack/taut switch was located"
    );

    // The same run integrating straight across the kinks (`kinks =
    // "step-across"`): no events, and the same conservation bound below.
    let mut across = ten.clone();
    across.solver.kinks = tros_spec::Kinks::StepAcross;
    let ra = run(&across, compiled(&ten).as_ref(), &RunOptions::default()).unwrap();
    eprintln!(
        "without event location: drift {:.3e} J, {} accepted / {} rejected steps",
        ra.audit.max_abs_drift, ra.stats.accepted_steps, ra.stats.rejected_steps
    );
    assert_eq!(ra.outcome, Outcome::Completed);
    assert_eq!(ra.stats.events_located, 0);
    // After the first slack the motion is chaotic, so the drift of one run
    // is itself a random variable: bound it relative to the motion's energy.
    // rtol = 1e-11 per step; 1e-10 of the peak kinetic energy over 12 s.
    for (what, r) in [("located", &rt), ("stepped across", &ra)] {
        let rel = r.audit.max_abs_drift / r.audit.peak_kinetic;
        assert!(
            rel < 1e-10,
            "tension-only drift, kinks {what}: {:.3e} J ({rel:.2e} of peak kinetic)",
            r.audit.max_abs_drift
        );
    }
}
