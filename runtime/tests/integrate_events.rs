//! Event location on a force law with a kink: a mass bouncing on a spring
//! floor, `y'' = −g − k·min(y, 0)`. The force is continuous at `y = 0` but
//! its derivative jumps there, like a tension-only element going taut.

use tros_runtime::integrate::{integrate, FnSystem, Observer, Options, Termination};

const G: f64 = 9.81;
const K: f64 = 400.0; // ω = 20 rad/s
const H0: f64 = 1.0; // drop height

/// Closed-form period: free flight up and down from the floor at speed
/// `v0 = sqrt(2 g H0)` takes `2 v0/g`; in the spring the motion is an
/// oscillation about `y_e = −g/k` entered at `u = g/k` above it with speed
/// `v0`, leaving when `u = g/k` again: `(2π − 2φ)/ω`, `sin φ = v0/(A ω)`,
/// `A = sqrt((g/k)² + (v0/ω)²)`.
fn period() -> f64 {
    let v0 = (2.0 * G * H0).sqrt();
    let w = K.sqrt();
    let a = ((G / K).powi(2) + (v0 / w).powi(2)).sqrt();
    let phi = (v0 / (a * w)).asin();
    2.0 * v0 / G + (2.0 * std::f64::consts::PI - 2.0 * phi) / w
}

#[derive(Default)]
struct Events(Vec<(f64, f64)>);
impl Observer for Events {
    fn event(&mut self, t: f64, y: &[f64], _k: usize) {
        self.0.push((t, y[0]));
    }
}

struct Run {
    error: f64,
    events: Vec<(f64, f64)>,
    accepted: usize,
    rejected: usize,
    located: usize,
}

fn run(locate: bool, tol: f64, periods: usize) -> Run {
    let mut sys = FnSystem::with_events(
        2,
        |_t, y: &[f64], dy: &mut [f64]| {
            dy[0] = y[1];
            dy[1] = -G - K * y[0].min(0.0);
        },
        1,
        |_t, y: &[f64], g: &mut [f64]| g[0] = y[0],
    );
    let opts = Options {
        locate_events: locate,
        ..Options::with_tolerances(tol, tol)
    };
    let t_end = periods as f64 * period();
    let mut ev = Events::default();
    let sol = integrate(&mut sys, 0.0, &[H0, 0.0], t_end, &[], &opts, &mut ev).unwrap();
    assert_eq!(sol.termination, Termination::Completed);
    // After whole periods the mass is back at the apex, at rest.
    let error = (sol.y[0] - H0).abs().max(sol.y[1].abs() / K.sqrt());
    Run {
        error,
        events: ev.0,
        accepted: sol.stats.accepted_steps,
        rejected: sol.stats.rejected_steps,
        located: sol.stats.events_located,
    }
}

#[test]
fn kinks_are_located_at_the_closed_form_times() {
    let r = run(true, 1e-10, 5);
    // Two crossings per period: into the spring and out of it.
    assert_eq!(r.located, 10, "events {:?}", r.events);
    assert_eq!(r.events.len(), 10);
    let v0 = (2.0 * G * H0).sqrt();
    let t_fall = v0 / G;
    let t_spring = period() - 2.0 * t_fall;
    for (j, &(t, y)) in r.events.iter().enumerate() {
        let p = (j / 2) as f64 * period();
        let expected = if j % 2 == 0 {
            p + t_fall
        } else {
            p + t_fall + t_spring
        };
        assert!(
            (t - expected).abs() < 1e-8,
            "event {j}: t = {t}, expected {expected}"
        );
        // The located state is just past the root.
        assert!(y.abs() < 1e-9, "event {j}: y = {y:e}");
        if j % 2 == 0 {
            assert!(y <= 0.0, "entering the spring: y = {y:e} should be <= 0");
        } else {
            assert!(y >= 0.0, "leaving the spring: y = {y:e} should be >= 0");
        }
    }
}

#[test]
fn location_is_more_accurate_than_stepping_over_kinks() {
    for &tol in &[1e-6, 1e-8, 1e-10] {
        let with = run(true, tol, 5);
        let without = run(false, tol, 5);
        eprintln!(
            "tol {tol:e}: error with location {:.3e} ({} acc, {} rej, {} events), \
             without {:.3e} ({} acc, {} rej)",
            with.error,
            with.accepted,
            with.rejected,
            with.located,
            without.error,
            without.accepted,
            without.rejected
        );
        assert_eq!(without.located, 0);
        assert_eq!(with.located, 10);
        // Stepping over a kink costs the step one order (the error
        // estimator assumes smoothness); with the kink on a step boundary
        // that step is as accurate as the others. On this problem the gain
        // is 1.5-6x (the rest of the error is the ordinary global error).
        assert!(with.error < without.error, "tol {tol:e}");
    }
}

/// Starting exactly on a root (g = 0) must not produce a spurious event or
/// a loop; the first real crossing is found.
#[test]
fn starting_on_a_root() {
    let mut sys = FnSystem::with_events(
        2,
        |_t, y: &[f64], dy: &mut [f64]| {
            dy[0] = y[1];
            dy[1] = -y[0];
        },
        1,
        |_t, y: &[f64], g: &mut [f64]| g[0] = y[0],
    );
    let opts = Options::with_tolerances(1e-10, 1e-10);
    let mut ev = Events::default();
    // x = sin t: roots at 0 (start), π, 2π.
    let sol = integrate(&mut sys, 0.0, &[0.0, 1.0], 7.0, &[], &opts, &mut ev).unwrap();
    assert_eq!(sol.termination, Termination::Completed);
    let times: Vec<f64> = ev.0.iter().map(|e| e.0).collect();
    assert_eq!(times.len(), 2, "{times:?}");
    // The root of the numerical solution differs from kπ by its global
    // error, about 100·tol here (see the oscillator test).
    assert!((times[0] - std::f64::consts::PI).abs() < 300.0 * 1e-10);
    assert!((times[1] - 2.0 * std::f64::consts::PI).abs() < 300.0 * 1e-10);
}
