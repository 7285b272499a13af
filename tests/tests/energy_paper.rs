//! The paper's full runs at its tolerances (atol 1e-12, rtol 1e-11): total
//! energy (with the work of the towing force) is conserved. The paper reports
//! a drift below 3e-8; we audit every accepted step, not only the outputs.

mod common;
use common::*;
use tros_runtime::simulate::{run, RunOptions};
use tros_runtime::Outcome;

fn audit(name: &str) -> tros_runtime::RunRecord {
    let system = load(name);
    assert_eq!(system.solver.atol, 1e-12);
    assert_eq!(system.solver.rtol, 1e-11);
    let model = compiled(&system);
    let record = run(&system, model.as_ref(), &RunOptions::default()).unwrap();
    assert_eq!(record.outcome, Outcome::Completed, "{name}");
    let last = record.samples.last().unwrap();
    assert!(
        (last.t - system.solver.t_end).abs() < 1e-12,
        "{name} ends at {}",
        last.t
    );
    let a = &record.audit;
    let s = &record.stats;
    eprintln!(
        "{name}: drift max {:.3e} J at t = {:.3} s (E0 = {:.6} J, peak kinetic {:.3} J, relative {:.3e}); \
         {} accepted, {} rejected, {} RHS, {:.2} s",
        a.max_abs_drift,
        a.max_drift_time,
        a.initial_total,
        a.peak_kinetic,
        a.relative_to_peak_kinetic,
        s.accepted_steps,
        s.rejected_steps,
        s.rhs_evaluations,
        s.wall_time_s
    );
    // Independent check of the audit on the output samples.
    let e0 = record.samples[0].total();
    for smp in &record.samples {
        assert!(
            (smp.total() - e0).abs() <= a.max_abs_drift * (1.0 + 1e-9) + 1e-15,
            "{name}: sample at t={} drifts more than the audit says",
            smp.t
        );
    }
    record
}

#[test]
fn falling_5kg_conserves_energy() {
    let r = audit("falling-5kg");
    assert!(
        r.audit.max_abs_drift < 3e-8,
        "drift {:.3e} J",
        r.audit.max_abs_drift
    );
    // The payload really fell and swung: not a trivially conserved run.
    assert!(r.audit.peak_kinetic > 1000.0);
}

#[test]
fn falling_120kg_conserves_energy() {
    let r = audit("falling-120kg");
    assert!(
        r.audit.max_abs_drift < 3e-8,
        "drift {:.3e} J",
        r.audit.max_abs_drift
    );
}

#[test]
fn towing_conserves_energy_with_the_work_of_the_force() {
    let r = audit("towing");
    assert!(
        r.audit.max_abs_drift < 3e-8,
        "drift {:.3e} J",
        r.audit.max_abs_drift
    );
    // The force did real work: the tug moved.
    let last = r.samples.last().unwrap();
    assert!(last.work > 100.0, "work {}", last.work);
}
