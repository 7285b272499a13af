//! The tension-only law on the paper's falling tether. Until the first
//! element goes slack it is the bilateral model exactly, so both runs must
//! agree up to then; after it the motion is chaotic (a 1e-12 m change of the
//! start moves the payload by centimetres at 12 s), so only conservation is
//! tested there: slack/taut switches are located as events, and the energy
//! audit over every step shows no kink error.

mod common;
use common::*;
use tros_runtime::simulate::{run, RunOptions};
use tros_runtime::Outcome;

#[test]
fn tension_only_agrees_with_bilateral_until_first_slack_and_conserves_energy() {
    let bil = load("falling-5kg");
    let ten = load("falling-5kg-tension-only");
    assert!(ten.elements.iter().all(|e| e.law == tros_spec::Law::TensionOnly));
    let rb = run(&bil, compiled(&bil).as_ref(), &RunOptions { progress: false }).unwrap();
    let rt = run(&ten, compiled(&ten).as_ref(), &RunOptions { progress: false }).unwrap();
    assert_eq!(rt.outcome, Outcome::Completed);

    // First output time at which some element of the bilateral run is compressed.
    let first_slack = rb
        .samples
        .iter()
        .find(|s| s.elements.iter().any(|e| e.strain < 0.0))
        .map(|s| s.t)
        .expect("the falling tether goes slack somewhere");
    let mut worst = 0.0f64;
    let mut compared = 0;
    for (a, b) in rb.samples.iter().zip(&rt.samples) {
        assert_eq!(a.t, b.t);
        // Samples strictly before the output interval that holds the first slack.
        if a.t + bil.output.interval >= first_slack {
            break;
        }
        compared += 1;
        for (x, y) in a.positions.iter().zip(&b.positions) {
            worst = worst.max((x - y).abs());
        }
    }
    eprintln!(
        "first slack before t = {first_slack} s; {compared} samples agree to {worst:.3e} m; \
         tension-only: {} events, drift {:.3e} J over 12 s, {} steps",
        rt.stats.events_located, rt.audit.max_abs_drift, rt.stats.accepted_steps
    );
    assert!(compared > 10, "too few samples before the first slack");
    // Same equations, same tolerances: differences are integrator round-off.
    assert!(worst < 1e-9, "bilateral and tension-only differ by {worst:e} m before any slack");
    assert!(rt.stats.events_located > 0, "no slack/taut switch was located");
    assert!(rt.audit.max_abs_drift < 3e-8, "tension-only drift {:.3e} J", rt.audit.max_abs_drift);
}
