//! The rotating reel (docs/deployment.md, "The rotating reel"): the tether
//! wound on it turns with it at the payout rate, so the mechanism's inertia
//! is `I_r/r_r²` plus the store, nothing jumps at the exit and no energy is
//! lost. A load falling from rest on an unbraked reel in uniform gravity
//! then has a closed form: everything moves at `u`, and energy conservation,
//! `½ (I_r/r_r² + μ L + M) u² = M g (s − s₀) + ½ μ g (s² − s₀²)`, gives
//! `s̈ = g (M + μ s)/m_t`, so `s + M/μ = (s₀ + M/μ) cosh(k t)`,
//! `k = √(g μ/m_t)`, `m_t = I_r/r_r² + μ L + M`.

use std::path::Path;

use tros_runtime::simulate::{run, RunOptions};
use tros_runtime::{Outcome, RunRecord};

mod common;

const SPEC: &str = "specs/reel-fall.toml";

fn run_with(element_length: f64) -> RunRecord {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(SPEC))
        .unwrap()
        .replace(
            "element_length = 0.25",
            &format!("element_length = {element_length:?}"),
        );
    let system = tros_spec::parse(&text, SPEC).unwrap_or_else(|e| panic!("{e}"));
    let model = common::interpreted(&system);
    let opts = RunOptions {
        no_peaks: true,
        ..RunOptions::default()
    };
    let rec = run(&system, model.as_ref(), &opts).unwrap();
    assert_eq!(rec.outcome, Outcome::Completed, "{:?}", rec.outcome);
    rec
}

/// The largest `|s − s_closed|/s_closed` over the samples.
fn worst_error(rec: &RunRecord) -> f64 {
    let (m, mu, total, g, s0): (f64, f64, f64, f64, f64) = (5.0, 0.5, 20.0, 9.81, 1.0);
    let mt = 2.0 / (0.5 * 0.5) + mu * total + m;
    let k = (g * mu / mt).sqrt();
    rec.samples
        .iter()
        .map(|x| {
            let s = x.deployment.unwrap().deployed_length;
            let exact = (s0 + m / mu) * (k * x.t).cosh() - m / mu;
            (s - exact).abs() / exact
        })
        .fold(0.0, f64::max)
}

#[test]
fn an_unbraked_reel_pays_out_as_the_energy_closed_form_and_converges() {
    let (coarse, fine) = (run_with(0.5), run_with(0.25));
    let (e_coarse, e_fine) = (worst_error(&coarse), worst_error(&fine));
    let births = fine.deployment.as_ref().unwrap().births;
    eprintln!(
        "s(t) against the closed form: {e_coarse:.2e} (l = 0.5 m), {e_fine:.2e} (l = 0.25 m), \
         {births} births; ledger {:.2e}",
        fine.audit.relative_to_peak_kinetic
    );
    // The load falls 8.5 m in 2.5 s: ~30 births at l = 0.25 m.
    assert!(births >= 25, "{births} births");
    // Lumping is O(l) at the exit (the half element left in the store):
    // halving l must at least nearly halve the error (first order; the
    // observed ratio is 2.6), and at l = 0.25 m it is a few 1e-3 (the
    // axial ringing of the release from rest is ~1e-4 m on top).
    assert!(e_fine <= 3e-3, "s(t) off the closed form by {e_fine:e}");
    assert!(
        e_coarse / e_fine >= 1.8,
        "no first-order convergence: {e_coarse:e} → {e_fine:e}"
    );
    // No dashpot, no brake, no jump at the exit: the energy, the reel's
    // and its tether's ½ m₃ u² included, is conserved through every
    // birth (each moves ½ m u² from the reel to the node) to the
    // integrator's error.
    for rec in [&coarse, &fine] {
        assert!(
            rec.audit.relative_to_peak_kinetic <= 1e-10,
            "ledger {:e}",
            rec.audit.relative_to_peak_kinetic
        );
        let d = rec.deployment.as_ref().unwrap();
        let peak = rec.audit.peak_kinetic;
        assert!(
            d.event_energy.abs() <= 1e-5 * peak,
            "the births move energy: {} J of {peak} J",
            d.event_energy
        );
    }
}

#[test]
fn a_reels_nominal_tension_feeds_forward_the_tether_wound_on_it() {
    // F_n = N_p − m₃(n) s̈_p with m₃(n) = I_r/r_r² + μ (L − (n + ½) l): on
    // an accelerating programme (s_p = e^{0.3 t}) the feed-forward changes
    // as nodes leave the reel. deployment.csv's mechanism force is the law's
    // at every sample.
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(SPEC))
        .unwrap()
        .replace(
            "programme = [{ rate = 0.0, until = 2.5 }]   # no feedback (gains 0, F_n 0)",
            "programme = [{ exponential = 0.3, until = 2.5 }]\nnominal_tension = { gravity = 9.81 }\nposition_gain = 50.0\nrate_gain = 20.0",
        );
    let system = tros_spec::parse(&text, SPEC).unwrap_or_else(|e| panic!("{e}"));
    let model = common::interpreted(&system);
    let opts = RunOptions {
        no_peaks: true,
        ..RunOptions::default()
    };
    let rec = run(&system, model.as_ref(), &opts).unwrap();
    assert_eq!(rec.outcome, Outcome::Completed, "{:?}", rec.outcome);
    let (m, mu, total, l, g, c) = (5.0, 0.5, 20.0, 0.25, 9.81, 0.3f64);
    let mut worst = 0.0f64;
    for x in &rec.samples {
        let d = x.deployment.unwrap();
        let (sp, up) = ((c * x.t).exp(), c * (c * x.t).exp());
        let ap = c * up;
        let m3 = 2.0 / 0.25 + mu * (total - (d.nodes as f64 + 0.5) * l);
        let np = (m + mu * sp) * (g - ap);
        let fc = np - m3 * ap + 50.0 * (d.deployed_length - sp) + 20.0 * (d.rate - up);
        worst = worst.max((d.mechanism_force - fc).abs());
    }
    eprintln!(
        "{} births; the mechanism force is the law's to {worst:.1e} N",
        rec.deployment.as_ref().unwrap().births
    );
    assert!(rec.deployment.as_ref().unwrap().births >= 3);
    // Rounding of the ~50 N terms (measured 1.4e-14 N); the reel's own
    // I_r/r_r² alone would be ~0.9 N off.
    assert!(worst <= 1e-12, "{worst:e} N");
}
