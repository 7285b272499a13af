//! RKF45, Dormand–Prince 5(4) and DOP853 side by side against closed forms:
//! tolerance proportionality, observed convergence order with fixed steps,
//! dense output at off-grid times, cost at tight tolerances, events.

use tros_runtime::integrate::{
    integrate, FnSystem, Interpolant, Method, NoObserver, Observer, Options, Solution, Termination,
};

const METHODS: [Method; 3] = [Method::Rkf45, Method::Dopri5, Method::Dop853];

fn oscillator() -> FnSystem<impl FnMut(f64, &[f64], &mut [f64])> {
    FnSystem::new(2, |_t, y: &[f64], dy: &mut [f64]| {
        dy[0] = y[1];
        dy[1] = -y[0];
    })
}

/// `y' = y²`, `y(0) = 1/2`: `y = 1/(2 − t)` (blows up at t = 2).
fn riccati() -> FnSystem<impl FnMut(f64, &[f64], &mut [f64])> {
    FnSystem::new(1, |_t, y: &[f64], dy: &mut [f64]| {
        dy[0] = y[0] * y[0];
    })
}

fn riccati_exact(t: f64) -> f64 {
    1.0 / (2.0 - t)
}

/// Planar Kepler problem, μ = 1: `(x, y, vx, vy)`.
fn kepler() -> FnSystem<impl FnMut(f64, &[f64], &mut [f64])> {
    FnSystem::new(4, |_t, u: &[f64], du: &mut [f64]| {
        let r3 = (u[0] * u[0] + u[1] * u[1]).powf(1.5);
        du[0] = u[2];
        du[1] = u[3];
        du[2] = -u[0] / r3;
        du[3] = -u[1] / r3;
    })
}

fn opts(method: Method, tol: f64) -> Options {
    Options {
        method,
        ..Options::with_tolerances(tol, tol)
    }
}

/// Fixed steps of size `h`: tolerances no step can fail, and the step
/// capped at `h` (the controller's growth is clipped by `max_step`).
fn fixed(method: Method, h: f64) -> Options {
    Options {
        method,
        initial_step: Some(h),
        max_step: h,
        min_step: 1e-3 * h,
        ..Options::with_tolerances(1e10, 1e10)
    }
}

fn run<S: tros_runtime::integrate::OdeSystem>(
    sys: &mut S,
    y0: &[f64],
    t_end: f64,
    o: &Options,
) -> Solution {
    let sol = integrate(sys, 0.0, y0, t_end, &[], o, &mut NoObserver).unwrap();
    assert_eq!(sol.termination, Termination::Completed, "{:?}", o.method);
    sol
}

fn osc_error(sol: &Solution) -> f64 {
    let t = sol.t;
    (sol.y[0] - t.cos()).abs().max((sol.y[1] + t.sin()).abs())
}

/// Least-squares slope of `log err` against `log h`, leaving out errors
/// already at round-off (below 1e-14).
fn slope(hs: &[f64], errs: &[f64]) -> f64 {
    let (xs, ys): (Vec<f64>, Vec<f64>) = hs
        .iter()
        .zip(errs)
        .filter(|(_, e)| **e > 1e-14)
        .map(|(h, e)| (h.ln(), e.ln()))
        .unzip();
    assert!(xs.len() >= 3, "too few points above round-off: {errs:?}");
    let n = xs.len() as f64;
    let mx = xs.iter().sum::<f64>() / n;
    let my = ys.iter().sum::<f64>() / n;
    let num: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let den: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
    num / den
}

#[test]
fn oscillator_error_falls_with_tolerance() {
    for method in METHODS {
        let mut prev = f64::INFINITY;
        for tol in [1e-6, 1e-8, 1e-10] {
            let sol = run(&mut oscillator(), &[1.0, 0.0], 10.0, &opts(method, tol));
            let err = osc_error(&sol);
            eprintln!(
                "{method:?} tol {tol:.0e}: error {err:.2e}, {} rhs",
                sol.stats.rhs_evaluations
            );
            // RKF45 propagates its 4th-order solution: looser.
            let factor = if method == Method::Rkf45 { 1e3 } else { 200.0 };
            assert!(err < factor * tol, "{method:?} tol {tol}: error {err}");
            assert!(err < prev, "{method:?}: error did not fall at tol {tol}");
            prev = err;
        }
    }
}

#[test]
fn riccati_error_falls_with_tolerance() {
    for method in METHODS {
        let mut prev = f64::INFINITY;
        for tol in [1e-6, 1e-8, 1e-10] {
            let sol = run(&mut riccati(), &[0.5], 1.5, &opts(method, tol));
            let err = (sol.y[0] - riccati_exact(1.5)).abs();
            eprintln!("{method:?} y'=y² tol {tol:.0e}: error {err:.2e}");
            let factor = if method == Method::Rkf45 { 1e3 } else { 200.0 };
            assert!(
                err < factor * tol * 2.0,
                "{method:?} tol {tol}: error {err}"
            );
            assert!(err < prev, "{method:?}: error did not fall at tol {tol}");
            prev = err;
        }
    }
}

/// Kepler e = 0.6 over two periods: energy and angular momentum conserved
/// to a small multiple of the tolerance, and the orbit closes.
#[test]
fn kepler_invariants() {
    let e: f64 = 0.6;
    // Start at perihelion, a = 1: r = 1 − e, v = sqrt((1 + e)/(1 − e)).
    let y0 = [1.0 - e, 0.0, 0.0, ((1.0 + e) / (1.0 - e)).sqrt()];
    let energy =
        |u: &[f64]| 0.5 * (u[2] * u[2] + u[3] * u[3]) - 1.0 / (u[0] * u[0] + u[1] * u[1]).sqrt();
    let ang = |u: &[f64]| u[0] * u[3] - u[1] * u[2];
    let t_end = 4.0 * std::f64::consts::PI;
    for method in METHODS {
        let tol = 1e-10;
        let sol = run(&mut kepler(), &y0, t_end, &opts(method, tol));
        let de = (energy(&sol.y) - energy(&y0)).abs();
        let dl = (ang(&sol.y) - ang(&y0)).abs();
        let dx = (sol.y[0] - y0[0]).abs().max(sol.y[1].abs());
        eprintln!(
            "{method:?} Kepler: dE {de:.2e}, dL {dl:.2e}, closure {dx:.2e}, {} rhs",
            sol.stats.rhs_evaluations
        );
        assert!(
            de < 1e3 * tol && dl < 1e3 * tol,
            "{method:?}: dE {de}, dL {dl}"
        );
        assert!(dx < 1e4 * tol, "{method:?}: orbit closure {dx}");
    }
}

fn observed_order(method: Method, hs: &[f64]) -> (f64, f64) {
    let osc: Vec<f64> = hs
        .iter()
        .map(|&h| osc_error(&run(&mut oscillator(), &[1.0, 0.0], 4.0, &fixed(method, h))))
        .collect();
    let ric: Vec<f64> = hs
        .iter()
        .map(|&h| {
            let sol = run(&mut riccati(), &[0.5], 1.0, &fixed(method, h));
            (sol.y[0] - riccati_exact(1.0)).abs()
        })
        .collect();
    let fmt = |v: &[f64]| {
        v.iter()
            .map(|e| format!("{e:.2e}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    eprintln!(
        "{method:?} fixed steps {hs:?}: oscillator [{}], y'=y² [{}]",
        fmt(&osc),
        fmt(&ric)
    );
    (slope(hs, &osc), slope(hs, &ric))
}

#[test]
fn observed_convergence_orders() {
    let hs = [0.2, 0.1, 0.05, 0.025];
    let (o1, o2) = observed_order(Method::Dopri5, &hs);
    eprintln!("dopri5 observed order: oscillator {o1:.2}, y'=y² {o2:.2}");
    assert!((o1 - 5.0).abs() < 0.5 && (o2 - 5.0).abs() < 0.5);

    let hs = [0.5, 0.25, 0.125, 0.0625];
    let (o1, o2) = observed_order(Method::Dop853, &hs);
    eprintln!("dop853 observed order: oscillator {o1:.2}, y'=y² {o2:.2}");
    assert!((o1 - 8.0).abs() < 0.5 && (o2 - 8.0).abs() < 0.5);

    // RKF45 propagates its 4th-order solution by default.
    let hs = [0.2, 0.1, 0.05, 0.025];
    let (o1, o2) = observed_order(Method::Rkf45, &hs);
    eprintln!("rkf45 observed order: oscillator {o1:.2}, y'=y² {o2:.2}");
    assert!((o1 - 4.0).abs() < 0.5 && (o2 - 4.0).abs() < 0.5);
}

#[derive(Default)]
struct Samples {
    outputs: Vec<(f64, Vec<f64>)>,
    steps: Vec<f64>,
    dense: Vec<(f64, f64)>,
}

impl Observer for Samples {
    fn step(&mut self, t: f64, _y: &[f64]) -> Result<(), String> {
        self.steps.push(t);
        Ok(())
    }
    fn output(&mut self, t: f64, y: &[f64]) {
        self.outputs.push((t, y.to_vec()));
    }
    fn dense(&mut self, p: &Interpolant) {
        self.dense.push((p.t_start(), p.t_end()));
    }
}

/// Off-grid output times (0.0137 + 0.1·k) interpolated with each method's
/// continuous extension: within a few times the tolerance of the closed
/// form, and the steps are not shortened onto them.
#[test]
fn dense_output_matches_closed_form() {
    let times: Vec<f64> = (0..100).map(|k| 0.0137 + 0.1 * k as f64).collect();
    for (method, tol, factor) in [
        (Method::Dopri5, 1e-8, 20.0),
        (Method::Dop853, 1e-10, 20.0),
        (Method::Dopri5, 1e-11, 20.0),
        (Method::Dop853, 1e-13, 50.0),
        // Cubic Hermite is 3rd order: coarse, but usable at tight tolerances.
        (Method::Rkf45, 1e-12, 1e4),
    ] {
        let o = Options {
            dense_output: true,
            ..opts(method, tol)
        };
        let mut rec = Samples::default();
        let sol = integrate(
            &mut oscillator(),
            0.0,
            &[1.0, 0.0],
            10.0,
            &times,
            &o,
            &mut rec,
        )
        .unwrap();
        assert_eq!(sol.termination, Termination::Completed);
        assert_eq!(rec.outputs.len(), times.len());
        let mut worst = 0.0f64;
        for ((t, y), want) in rec.outputs.iter().zip(&times) {
            assert_eq!(t, want);
            worst = worst.max((y[0] - t.cos()).abs().max((y[1] + t.sin()).abs()));
        }
        eprintln!(
            "{method:?} dense tol {tol:.0e}: worst {worst:.2e} over {} outputs, {} steps",
            times.len(),
            sol.stats.accepted_steps
        );
        assert!(
            worst < factor * tol,
            "{method:?} tol {tol}: dense error {worst}"
        );
        // Nothing was stepped onto.
        for t in &times {
            assert!(!rec.steps.contains(t), "{method:?}: a step landed on {t}");
        }
        assert_eq!(rec.dense.len(), sol.stats.accepted_steps);
        assert_eq!(*rec.steps.last().unwrap(), 10.0);
    }
}

/// Dense output on the nonlinear problem against its closed form, and the
/// default (stepping onto output times) still hits them exactly.
#[test]
fn dense_output_riccati_and_default_stepping() {
    let times: Vec<f64> = (1..30).map(|k| 0.05 * k as f64 - 0.0011).collect();
    for method in [Method::Dopri5, Method::Dop853] {
        let tol = 1e-10;
        let mut rec = Samples::default();
        let o = Options {
            dense_output: true,
            ..opts(method, tol)
        };
        integrate(&mut riccati(), 0.0, &[0.5], 1.5, &times, &o, &mut rec).unwrap();
        let worst = rec
            .outputs
            .iter()
            .map(|(t, y)| (y[0] - riccati_exact(*t)).abs())
            .fold(0.0, f64::max);
        eprintln!("{method:?} dense y'=y²: worst {worst:.2e}");
        assert!(worst < 50.0 * tol, "{method:?}: {worst}");

        let mut rec = Samples::default();
        integrate(
            &mut riccati(),
            0.0,
            &[0.5],
            1.5,
            &times,
            &opts(method, tol),
            &mut rec,
        )
        .unwrap();
        for t in &times {
            assert!(rec.steps.contains(t), "{method:?}: no step onto {t}");
        }
        assert!(rec.dense.is_empty());
    }
}

/// DOP853 needs fewer RHS evaluations than RKF45 at 1e-12.
#[test]
fn dop853_is_cheaper_at_tight_tolerance() {
    let mut counts = Vec::new();
    for method in METHODS {
        let sol = run(&mut oscillator(), &[1.0, 0.0], 10.0, &opts(method, 1e-12));
        eprintln!(
            "{method:?} tol 1e-12: {} rhs, {} accepted, {} rejected, error {:.2e}",
            sol.stats.rhs_evaluations,
            sol.stats.accepted_steps,
            sol.stats.rejected_steps,
            osc_error(&sol)
        );
        counts.push(sol.stats.rhs_evaluations);
    }
    assert!(
        counts[2] < counts[0],
        "DOP853 {} vs RKF45 {}",
        counts[2],
        counts[0]
    );
    assert!(
        counts[2] < counts[1],
        "DOP853 {} vs DOPRI5 {}",
        counts[2],
        counts[1]
    );
}

/// The event machinery works for every method: `x = cos t` crosses zero at
/// π/2 + kπ, located to near round-off on the method's own steps.
#[test]
fn events_for_every_method() {
    #[derive(Default)]
    struct Ev(Vec<f64>);
    impl Observer for Ev {
        fn event(&mut self, t: f64, _y: &[f64], _k: usize) {
            self.0.push(t);
        }
    }
    for method in METHODS {
        let mut sys = FnSystem::with_events(
            2,
            |_t, y: &[f64], dy: &mut [f64]| {
                dy[0] = y[1];
                dy[1] = -y[0];
            },
            1,
            |_t, y: &[f64], g: &mut [f64]| g[0] = y[0],
        );
        let mut ev = Ev::default();
        let sol = integrate(
            &mut sys,
            0.0,
            &[1.0, 0.0],
            10.0,
            &[],
            &opts(method, 1e-10),
            &mut ev,
        )
        .unwrap();
        assert_eq!(sol.termination, Termination::Completed);
        assert_eq!(ev.0.len(), 3, "{method:?}: {:?}", ev.0);
        for (k, t) in ev.0.iter().enumerate() {
            let want = std::f64::consts::FRAC_PI_2 + k as f64 * std::f64::consts::PI;
            // Within the solution's own error (RKF45 propagates 4th order).
            assert!(
                (t - want).abs() < 1e-7,
                "{method:?}: event at {t}, want {want}"
            );
        }
    }
}
