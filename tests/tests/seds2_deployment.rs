//! The bundled SEDS-2-like deployment (`model-spec/models/seds2-deployment.toml`,
//! docs/deployment.md): 19.8 km paid out downward from a point-mass stage
//! in a 350 km orbit by a brake-only mechanism whose feedback tracks a
//! nominal programme designed from the libration equation, with the
//! programme's nominal tension fed forward. Checked: the libration stays
//! as small as the spec claims, the deployment ends where the programme
//! does within the loop's error, the tether stays taut, and the ledger
//! closes.

mod common;

use tros_runtime::simulate::{run, RunOptions};
use tros_runtime::{Outcome, RunRecord, Sample};
use tros_spec::System;

/// The ejection and the first swing (about 48° at 1.1 km, after the coast
/// at 1.5 m/s from 50 m): the payout starts at `c = ṡ/s` = 0.03 s⁻¹, 26 Ω,
/// and braking it at once would leave all of `ln 396` to pay out slowly.
const S_INITIAL: f64 = 2000.0;
/// What the spec claims (its design by the libration equation: 14.8° after
/// `s` = 2 km, 0.1° after the stop), in degrees.
const PEAK_AFTER: f64 = 15.0;
const RESIDUAL: f64 = 0.5;
/// From here on (the first swing back, `s` ≈ 1.8 km) the brake acts on the
/// loop's law, `F_c > 0`.
const T_LOOP: f64 = 2400.0;

fn point(system: &System, name: &str) -> usize {
    system.points.iter().position(|p| p.name == name).unwrap()
}

/// In-plane angle (deg, positive along the orbital motion) and
/// out-of-plane angle of the end mass seen from the stage, from the
/// stage's local vertical (down) in its orbital plane.
fn libration(system: &System, s: &Sample) -> (f64, f64) {
    let (a, b) = (point(system, "delta"), point(system, "endmass"));
    let x = |p: usize| [0, 1, 2].map(|k| s.positions[3 * p + k]);
    let v = |p: usize| [0, 1, 2].map(|k| s.velocities[3 * p + k]);
    let (r, w) = (x(a), v(a));
    let dot = |p: [f64; 3], q: [f64; 3]| p[0] * q[0] + p[1] * q[1] + p[2] * q[2];
    let cross = |p: [f64; 3], q: [f64; 3]| {
        [
            p[1] * q[2] - p[2] * q[1],
            p[2] * q[0] - p[0] * q[2],
            p[0] * q[1] - p[1] * q[0],
        ]
    };
    let unit = |p: [f64; 3]| {
        let n = dot(p, p).sqrt();
        p.map(|c| c / n)
    };
    let er = unit(r);
    let en = unit(cross(r, w));
    let et = cross(en, er);
    let d = {
        let e = x(b);
        [e[0] - r[0], e[1] - r[1], e[2] - r[2]]
    };
    let len = dot(d, d).sqrt();
    (
        dot(d, et).atan2(-dot(d, er)).to_degrees(),
        (dot(d, en) / len).asin().to_degrees(),
    )
}

fn run_bundled() -> (System, RunRecord, f64) {
    let system = common::load("seds2-deployment");
    let model = (tros_generated::find("seds2-deployment")
        .expect("the bundled spec is compiled")
        .make)();
    // Peaks are not what this test checks; a mechanism's runs have none.
    let opts = RunOptions {
        no_peaks: true,
        ..RunOptions::default()
    };
    let wall = std::time::Instant::now();
    let rec = run(&system, model.as_ref(), &opts).unwrap();
    assert_eq!(rec.outcome, Outcome::Completed, "{:?}", rec.outcome);
    (system, rec, wall.elapsed().as_secs_f64())
}

#[test]
fn the_seds2_like_deployment_keeps_its_libration_small_and_stops_on_its_programme() {
    let (system, rec, wall) = run_bundled();
    let d = &system.deployers[0];
    let m = d.law.mechanism().unwrap();
    let p = &m.programme;
    // The table ends with a flat interval: the stop (ṡ_p = 0, continuous)
    // is at its last point but one.
    let breaks = p.breakpoints();
    let t_stop = breaks[breaks.len() - 2];
    let s_f = p.length(t_stop);
    let mut peak_after = (0.0f64, 0.0);
    let mut peak_first = 0.0f64;
    let mut residual = 0.0f64;
    let mut out_of_plane = 0.0f64;
    let mut min_tension = f64::INFINITY;
    // The loop's error e = s − s_p obeys m₃ ë + K_V ė + K_L e = N_exit −
    // N_p while the brake acts (F_c > 0, not held): F_n feeds forward the
    // nominal tension N_p and m₃ s̈_p. Its gains make it overdamped, so its
    // impulse response is positive with integral 1/K_L: |e| is at most
    // sup |N_exit − N_p|/K_L, plus what the start leaves.
    let mut mismatch = 0.0f64;
    for s in &rec.samples {
        let x = s.deployment.unwrap();
        let (phi, theta) = libration(&system, s);
        out_of_plane = out_of_plane.max(theta.abs());
        if s.t > 0.0 {
            // Every element born (the others are zeros in the samples),
            // the exit element included.
            for e in s.elements.iter().filter(|e| e.length > 0.0) {
                min_tension = min_tension.min(e.tension);
            }
        }
        if x.deployed_length < S_INITIAL {
            peak_first = peak_first.max(phi.abs());
        } else if s.t <= t_stop {
            if phi.abs() > peak_after.0 {
                peak_after = (phi.abs(), s.t);
            }
        } else {
            residual = residual.max(phi.abs());
        }
        if s.t > T_LOOP && s.t <= t_stop {
            let piece = p.piece_at(s.t);
            let np =
                m.nominal_force(piece, s.t, m.inertia) + m.inertia * p.acceleration_in(piece, s.t);
            mismatch = mismatch.max((x.exit_tension - np).abs());
        }
    }
    let last = rec.samples.last().unwrap().deployment.unwrap();
    let e_end = last.deployed_length - s_f;
    let bound = mismatch / m.position_gain;
    let work = last.work.abs();
    println!(
        "SEDS-2-like: in-plane peak {peak_first:.2}° before s = {S_INITIAL} m, {:.2}° after (t = \
         {:.0} s), residual {residual:.2}° after the stop at {t_stop} s; out of plane {out_of_plane:.1e}°; \
         s_end = {:.2} m (programme {s_f} m, e = {e_end:.2} m, loop bound {bound:.2} m from \
         max |N − N_p| = {mismatch:.3} N); least tension {min_tension:.4} N; ledger {:.2e} J \
         ({:.2e} of |W_dep| = {work:.3e} J); {} steps, {} births, {wall:.1} s",
        peak_after.0,
        peak_after.1,
        last.deployed_length,
        rec.audit.max_abs_drift,
        rec.audit.max_abs_drift / work,
        rec.stats.accepted_steps,
        rec.deployment.as_ref().unwrap().births,
    );
    assert!(peak_after.0 <= PEAK_AFTER, "{peak_after:?}");
    assert!(residual <= RESIDUAL, "{residual}");
    // After the unstretched start every sample is taut everywhere.
    assert!(min_tension > 0.0, "the tether went slack: {min_tension}");
    assert!(e_end.abs() <= bound, "{e_end} vs {bound}");
    // An in-plane start in a central field stays in its plane.
    assert!(out_of_plane < 1e-6);
    // The ledger against the deployer's work (the orbital kinetic energy,
    // 9e10 J, would hide it): the integrator's error at positions of 7e6 m
    // (rtol 1e-10: 7e-4 m on coordinates).
    assert!(
        rec.audit.max_abs_drift < 1e-6 * work,
        "{}",
        rec.audit.max_abs_drift
    );
}
