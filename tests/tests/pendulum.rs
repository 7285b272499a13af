//! A one-element elastic pendulum (a point mass on a massless spring-tether
//! from a pin, under gravity) against an independent integration of the same
//! physics written in polar coordinates with a fixed-step classical RK4.

mod common;
use common::*;
use tros_runtime::simulate::{run, RunOptions};

const M: f64 = 2.0;
const K: f64 = 800.0; // EF/l, N/m
const L: f64 = 1.5;
const G: f64 = 9.81;

/// State (r, θ, ṙ, θ̇), θ from the downward vertical: x = r sin θ, y = −r cos θ.
fn polar_rhs(s: [f64; 4]) -> [f64; 4] {
    let [r, th, rd, thd] = s;
    [
        rd,
        thd,
        r * thd * thd + G * th.cos() - K / M * (r - L),
        (-G * th.sin() - 2.0 * rd * thd) / r,
    ]
}

fn rk4(mut s: [f64; 4], t_end: f64, h: f64) -> [f64; 4] {
    let n = (t_end / h).round() as usize;
    let add = |a: [f64; 4], b: [f64; 4], c: f64| {
        [
            a[0] + c * b[0],
            a[1] + c * b[1],
            a[2] + c * b[2],
            a[3] + c * b[3],
        ]
    };
    for _ in 0..n {
        let k1 = polar_rhs(s);
        let k2 = polar_rhs(add(s, k1, h / 2.0));
        let k3 = polar_rhs(add(s, k2, h / 2.0));
        let k4 = polar_rhs(add(s, k3, h));
        for i in 0..4 {
            s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    s
}

#[test]
fn elastic_pendulum_matches_an_independent_polar_integration() {
    // Start stretched, off vertical, moving sideways: swing and stretch couple.
    let (x0, y0, vx0, vy0): (f64, f64, f64, f64) = (1.0, -1.3, 0.4, 0.0);
    let spec = format!(
        r#"
[model]
name = "elastic-pendulum"
dimensions = 2
[gravity]
uniform = [0.0, -{G}]
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "bob"
mass = {M}
position = [{x0}, {y0}]
velocity = [{vx0}, {vy0}]
[[tether]]
name = "spring"
from = "pin"
to = "bob"
elements = 1
rest_length = {L}
axial_stiffness = {ea}
mass_per_length = 0.0
[solver]
t_end = 3.0
atol = 1e-12
rtol = 1e-11
[output]
interval = 0.25
plots = false
"#,
        ea = K * L
    );
    let system = parse(&spec);
    let model = interpreted(&system);
    let record = run(&system, model.as_ref(), &RunOptions::default()).unwrap();
    let bob = system.point_index("bob").unwrap();

    let r0 = (x0 * x0 + y0 * y0).sqrt();
    let th0 = x0.atan2(-y0);
    // Radial and angular rates from the Cartesian velocity.
    let rd0 = (x0 * vx0 + y0 * vy0) / r0;
    let thd0 = (-y0 * vx0 + x0 * vy0) / (r0 * r0);
    let mut worst = 0.0f64;
    for s in &record.samples {
        // RK4 with h = 2e-5 s: ω·h ≈ 4e-4, global error ~ (ωh)⁴ far below 1e-9 m.
        let [r, th, _, _] = rk4([r0, th0, rd0, thd0], s.t, 2e-5);
        let (x, y) = (r * th.sin(), -r * th.cos());
        let got = &s.positions[bob * 2..bob * 2 + 2];
        let err = ((got[0] - x).powi(2) + (got[1] - y).powi(2)).sqrt();
        worst = worst.max(err);
    }
    eprintln!(
        "elastic pendulum: worst position difference {worst:.3e} m over {} samples",
        record.samples.len()
    );
    // Both integrations at ~1e-11 relative accuracy; 1e-7 m leaves room for
    // the accumulation of RKF45's local errors over ~2,000 steps.
    assert!(worst < 1e-7, "worst {worst:e}");
    assert!(record.samples.len() == 13);
}
