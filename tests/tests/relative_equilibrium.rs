//! A radially hanging tether released from its relative equilibrium in the
//! orbital frame (`[initial] state = "relative-equilibrium"`: gravity with
//! its gradient, elastic and centrifugal forces balanced, Coriolis zero at
//! rest) stays there: over one orbit its libration is at least 100 times
//! smaller than when it is released from the straight, unstretched radial
//! line, in both formulations.

mod common;
use common::*;
use tros_runtime::simulate::{run, RunOptions};
use tros_runtime::{Outcome, RunRecord};
use tros_spec::attitude::{apply, orbital_axes};

fn spec(formulation: &str, initial: &str) -> String {
    format!(
        r#"
[model]
name = "hanging"
dimensions = 3
formulation = "{formulation}"
[gravity]
central = {{}}
[[body]]
name = "sat"
mass = 500.0
principal_moments = [300.0, 350.0, 400.0]
attachments = {{ boom = [-2.0, 0.0, 0.0] }}
attitude = "euler-angles"
attitude_relative_to = "orbital"
orbit = {{ altitude = 400e3, inclination_deg = 51.6 }}
angular_velocity = "orbital"
[[node]]
name = "payload"
mass = 20.0
relative_to = "sat"
axes = "orbital"
position = [-1002.0, 0.0, 0.0]
[[tether]]
name = "tether"
from = "sat.boom"
to = "payload"
elements = 3
rest_length = 1000.0
axial_stiffness = 5000.0
mass_per_length = 0.001
[initial]
state = "{initial}"
[solver]
t_end = 5544.8473945612
# Looser than the paper's: the ratio measured is ~1e5 or more either way.
atol = 1e-10
rtol = 1e-10
[output]
interval = 20.0
"#
    )
}

/// Max |in-plane| and |out-of-plane| angle (rad) of the chord from the boom
/// to the payload against the local vertical, in the body's orbital axes.
fn libration(rec: &RunRecord) -> (f64, f64) {
    let boom = rec
        .point_names
        .iter()
        .position(|n| n == "sat.boom")
        .unwrap();
    let payload = rec.point_names.iter().position(|n| n == "payload").unwrap();
    let (mut pitch, mut roll) = (0.0f64, 0.0f64);
    for s in &rec.samples {
        let b = s.body.unwrap();
        let c = orbital_axes(b.position, b.velocity).unwrap();
        let d = [0, 1, 2].map(|i| s.positions[3 * payload + i] - s.positions[3 * boom + i]);
        let o = apply(&c, d);
        pitch = pitch.max(o[1].atan2(-o[0]).abs());
        roll = roll.max(o[2].atan2(o[0].hypot(o[1])).abs());
    }
    (pitch, roll)
}

#[test]
fn released_from_relative_equilibrium_it_stays_there() {
    for formulation in ["body-frame", "inertial"] {
        let runs: Vec<RunRecord> = std::thread::scope(|s| {
            let handles: Vec<_> = ["relative-equilibrium", "as-given"]
                .iter()
                .map(|initial| {
                    s.spawn(move || {
                        let system = parse(&spec(formulation, initial));
                        let model = interpreted(&system);
                        run(&system, model.as_ref(), &RunOptions::default()).unwrap()
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        for r in &runs {
            assert_eq!(r.outcome, Outcome::Completed);
        }
        let st = runs[0].statics.as_ref().unwrap();
        let (eq_pitch, eq_roll) = libration(&runs[0]);
        let (line_pitch, line_roll) = libration(&runs[1]);
        println!(
            "{formulation}: Ω = {:.12e} rad/s ({} Newton iterations, node residual {:.1e} N, body radial {:.1e} m/s², angular {:.1e} rad/s²); \
             libration over one orbit from the equilibrium: pitch {eq_pitch:.2e} rad, roll {eq_roll:.2e} rad; \
             from the straight unstretched line: pitch {line_pitch:.2e} rad, roll {line_roll:.2e} rad; ratio {:.0}",
            st.orbit_rate.unwrap(),
            st.iterations,
            st.residual,
            st.body_radial_residual.unwrap(),
            st.body_angular_residual.unwrap(),
            line_pitch / eq_pitch
        );
        assert!(
            eq_pitch * 100.0 <= line_pitch,
            "{formulation}: pitch {eq_pitch:e} vs {line_pitch:e}"
        );
        // The tension pulls the body toward the Earth, so the body needs
        // more centripetal acceleration than gravity alone gives:
        // Ω² = μ/R³ + T/(m_B R), a little above its Kepler rate.
        let mu = tros_spec::GAMMA * tros_spec::EARTH_MASS;
        let r = tros_spec::EARTH_RADIUS + 400e3;
        let kepler = (mu / r.powi(3)).sqrt();
        let rate = st.orbit_rate.unwrap();
        assert!(
            rate > kepler && rate < kepler * (1.0 + 1e-3),
            "{rate} vs {kepler}"
        );
    }
}

/// The bundled satellite starts 5° off the vertical with a stiff Kevlar
/// tether: the solver turns it onto the local vertical first, then finds
/// the same relative equilibrium in both formulations. Both hold the nodes
/// relative to the body (~1e3 m, not ~7e6 m inertial coordinates), so both
/// solves reach ~1e-10 N on a 0.077 N tension (measured 2026-12-18: 7.0e-11 N
/// each; the body sits on the inertial x axis and its tether along it, so the
/// two even agree bitwise). The bounds stay those of the old inertial
/// coordinates, whose ~1.5e-9 m rounding (×880 N/m per element) left ~1e-6 N:
/// the tension's share of Ω² is T/(m_B R Ω²) ≈ 1.8e-5, so Ω agrees to
/// ~1e-5 · 1.8e-5 ≈ 2e-10: asserted to 1e-9, positions to 1e-6 m.
#[test]
fn the_bundled_satellite_has_one_relative_equilibrium_in_both_formulations() {
    let solve = |name: &str| {
        let system = load(name);
        let model = compiled(&system);
        let eq = tros_runtime::orbital::relative_equilibrium(&system, model.as_ref()).unwrap();
        let mut x = vec![0.0; 3 * system.points.len()];
        model.positions(&eq.q, &mut x);
        (system, eq, x)
    };
    let (system, a, xa) = solve("tethered-satellite-body-frame");
    let (_, b, xb) = solve("tethered-satellite-inertial");
    println!(
        "Ω = {:.15e} / {:.15e} rad/s, {} / {} Newton iterations, residual {:.1e} / {:.1e} N",
        a.rate, b.rate, a.iterations, b.iterations, a.residual, b.residual
    );
    let worst = (0..system.points.len())
        .map(|p| {
            (0..3)
                .map(|i| (xa[3 * p + i] - xb[3 * p + i]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0f64, f64::max);
    println!(
        "Ω differs by {:.1e} relative, positions by {worst:.1e} m",
        (a.rate - b.rate).abs() / a.rate
    );
    assert!((a.rate - b.rate).abs() < 1e-9 * a.rate);
    assert!(worst < 1e-6, "{worst:e}");
    // Radial: every point on the line through the boom along R₀.
    let body = &system.bodies[0];
    let er = body
        .position
        .map(|x| x / tros_spec::attitude::norm(body.position));
    let boom = system.point_index("sat.boom").unwrap();
    for p in 0..system.points.len() {
        let d: [f64; 3] = [0, 1, 2].map(|i| xa[3 * p + i] - xa[3 * boom + i]);
        let along = tros_spec::attitude::dot(d, er);
        let off = tros_spec::attitude::norm([0, 1, 2].map(|i| d[i] - along * er[i]));
        assert!(
            off < 1e-6,
            "{}: {off:e} m off the vertical",
            system.points[p].name
        );
    }
}
