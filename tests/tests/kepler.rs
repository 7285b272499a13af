//! A lone point mass in the exact central field keeps its Kepler orbit:
//! after every period `2π √(a³/μ)` it is back at its start, and energy and
//! angular momentum are conserved over ten orbits. (Issue 3 repeats this for
//! a rigid spacecraft; here the body is a point mass.)

mod common;
use common::*;
use tros_runtime::simulate::{run, RunOptions};
use tros_runtime::Outcome;

fn cross(a: &[f64], b: &[f64]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn orbit(e: f64, method: &str) {
    let mu = tros_spec::GAMMA * tros_spec::EARTH_MASS;
    let a = tros_spec::EARTH_RADIUS + 400e3;
    let rp = a * (1.0 - e);
    let vp = (mu * (1.0 + e) / rp).sqrt();
    let period = 2.0 * std::f64::consts::PI * (a * a * a / mu).sqrt();
    // Inclined 51.6°: the orbit plane is not a coordinate plane.
    let (si, ci) = 51.6f64.to_radians().sin_cos();
    let spec = format!(
        r#"
[model]
name = "kepler"
dimensions = 3
[gravity]
central = {{}}
[[node]]
name = "sat"
mass = 500.0
position = [{rp:?}, 0.0, 0.0]
velocity = [0.0, {vy:?}, {vz:?}]
[solver]
method = "{method}"
t_end = {t_end:?}
atol = 1e-7
rtol = 1e-13
[output]
interval = {period:?}
shape_times = [0.0]
plots = false
"#,
        vy = vp * ci,
        vz = vp * si,
        t_end = 10.0 * period
    );
    let system = parse(&spec);
    let model = interpreted(&system);
    let record = run(&system, model.as_ref(), &RunOptions::default()).unwrap();
    assert_eq!(record.outcome, Outcome::Completed);
    assert_eq!(record.samples.len(), 11, "one sample per period");
    let s0 = &record.samples[0];
    let h0 = cross(&s0.positions, &s0.velocities);
    let h0n = h0.iter().map(|x| x * x).sum::<f64>().sqrt();
    let e0 = s0.total();
    let mut worst_return = 0.0f64;
    let mut worst_h = 0.0f64;
    for s in &record.samples {
        let d: f64 = s
            .positions
            .iter()
            .zip(&s0.positions)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
            .sqrt();
        worst_return = worst_return.max(d / rp);
        let h = cross(&s.positions, &s.velocities);
        let dh: f64 = h
            .iter()
            .zip(&h0)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
            .sqrt();
        worst_h = worst_h.max(dh / h0n);
    }
    let rel_energy = record.audit.max_abs_drift / e0.abs();
    eprintln!(
        "e = {e}, {method}: period {period:.3} s; return error {worst_return:.2e} of the radius, \
         energy {rel_energy:.2e}, angular momentum {worst_h:.2e} (relative, 10 orbits); {} steps",
        record.stats.accepted_steps
    );
    // Gravity is exactly −μ m/|x|: with the energy computed by the same
    // kernels, E = −μ m/(2a) at the start.
    assert!(
        (e0 + mu * 500.0 / (2.0 * a)).abs() < 1e-12 * e0.abs(),
        "E0 = {e0}"
    );
    assert!(worst_return < 1e-9, "return error {worst_return:e}");
    assert!(rel_energy < 1e-10, "energy drift {rel_energy:e}");
    assert!(worst_h < 1e-10, "angular momentum drift {worst_h:e}");
}

#[test]
fn circular_orbit_at_400_km_returns_every_period() {
    orbit(0.0, "dop853");
}

#[test]
fn eccentric_orbit_returns_every_period() {
    orbit(0.05, "dop853");
}

#[test]
fn circular_orbit_with_the_papers_rkf45() {
    orbit(0.0, "rkf45");
}
