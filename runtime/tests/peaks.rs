//! True peaks (`tros_runtime::peaks`): extrema located inside every
//! accepted step, against closed forms, against a fine exact output grid,
//! slack intervals from events, a hand-written tension-only model, and
//! checkpoints.

#[path = "simulate_support/mod.rs"]
mod support;

use std::f64::consts::PI;

use support::SpringNet;
use tros_runtime::integrate::{
    FnSystem, Method, OdeSystem, Options, StepInfo, StepResult, Stepper,
};
use tros_runtime::peaks::{nodes, ModelQuantities, PeakTracker, Quantities, TrackerState};
use tros_runtime::Model;

const METHODS: [Method; 3] = [Method::Rkf45, Method::Dopri5, Method::Dop853];

fn options(method: Method, tol: f64) -> Options {
    Options {
        method,
        // as `tros run` integrates RKF45 (simulate::integrator_options)
        local_extrapolation: true,
        ..Options::with_tolerances(tol, tol)
    }
}

/// Quantities given by a closure `s(y, out)`.
struct Fun<F: FnMut(&[f64], &mut [f64])> {
    m: usize,
    f: F,
}

impl<F: FnMut(&[f64], &mut [f64])> Quantities for Fun<F> {
    fn len(&self) -> usize {
        self.m
    }
    fn eval(&mut self, y: &[f64], out: &mut [f64]) {
        (self.f)(y, out)
    }
}

/// Integrates to the end, feeding every accepted step to the tracker and to
/// `each` (after the tracker, which must see the step first).
fn drive<S: OdeSystem, Q: Quantities>(
    stepper: &mut Stepper<S>,
    tracker: &mut PeakTracker,
    q: &mut Q,
    mut each: impl FnMut(&mut Stepper<S>, &StepInfo),
) {
    loop {
        match stepper.step() {
            StepResult::Accepted(info) => {
                tracker.on_step(stepper, &info, q);
                each(stepper, &info);
            }
            StepResult::Completed => return,
            StepResult::Diverged { t, .. } => panic!("diverged at t = {t}"),
        }
    }
}

/// `x'' = −ω² x` with `x = A cos(ωt + φ)`: quantity 0 is `x` (max `A` at
/// `ωt + φ = 2πk`, min `−A`), quantity 1 is `x² + c·x·v/ω =
/// (A²/2)(1 + cos 2θ − c sin 2θ)` with `θ = ωt + φ` (max
/// `(A²/2)(1 + √(1+c²))` at `2θ = −atan c (mod 2π)`).
#[test]
fn harmonic_oscillator_peaks_match_the_closed_form() {
    let (w, a, phi, c) = (2.3f64, 1.7f64, 0.4f64, 0.6f64);
    let exact = |t: f64| {
        let th = w * t + phi;
        (a * th.cos(), -a * w * th.sin())
    };
    for method in METHODS {
        let sys = FnSystem::new(2, move |_t, y: &[f64], dy: &mut [f64]| {
            dy[0] = y[1];
            dy[1] = -w * w * y[0];
        });
        let (x0, v0) = exact(0.0);
        let t_end = 10.0; // 3.7 periods
        let mut st = Stepper::new(sys, 0.0, &[x0, v0], t_end, &options(method, 1e-10)).unwrap();
        let f = move |y: &[f64], out: &mut [f64]| {
            out[0] = y[0];
            out[1] = y[0] * y[0] + c * y[0] * y[1] / w;
        };
        let mut q = Fun { m: 2, f };
        let mut tr = PeakTracker::new(2, &[0, 1]);
        tr.start(0.0, &[x0, v0], &mut q);
        // the integrator's own global error, and the extrema over step ends
        let mut err = 0.0f64;
        let mut ends = [
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
        ];
        let mut h_max = 0.0f64;
        let mut s = [0.0; 2];
        drive(&mut st, &mut tr, &mut q, |st, info| {
            let (x, v) = exact(info.t);
            let y = st.y();
            err = err.max((y[0] - x).abs()).max((y[1] - v).abs() / w);
            h_max = h_max.max(info.h);
            f(y, &mut s);
            ends = [
                ends[0].max(s[0]),
                ends[1].min(s[0]),
                ends[2].max(s[1]),
                ends[3].min(s[1]),
            ];
        });
        let r = (1.0 + c * c).sqrt();
        let expected = [
            (tr.max(0).unwrap(), a, 0.0, ends[0]),
            (tr.min(0).unwrap(), -a, PI, ends[1]),
            (
                tr.max(1).unwrap(),
                0.5 * a * a * (1.0 + r),
                -0.5 * c.atan(),
                ends[2],
            ),
            (
                tr.min(1).unwrap(),
                0.5 * a * a * (1.0 - r),
                0.5 * (PI - c.atan()),
                ends[3],
            ),
        ];
        eprintln!(
            "{method:?}: global error {err:.2e}, {} steps (h ≤ {h_max:.3}), {:?}",
            tr.stats().steps,
            tr.stats()
        );
        for (k, (found, value, theta, end)) in expected.into_iter().enumerate() {
            // The value: x is off by at most `err`, x² + c·x·v/ω by
            // (2|x| + c|v|/ω + c|x|)·err ≤ (2 + 2c)·A·err; the location
            // inside the step adds ½|s̈|δt², far below (δt ≲ 1e-6·h).
            let bound = if k < 2 {
                err
            } else {
                (2.0 + 2.0 * c) * a * err
            } + 1e-14;
            let miss = (found.value - value).abs();
            // The time: the nearest closed-form time θ(t) = theta (mod π for
            // the angle-doubled quantity, 2π for x). The phase of the
            // numerical solution is off by ~err/A, the root search stops
            // within 1e-6·h, and the root is the dense output's: RKF45's
            // cubic Hermite has a derivative error ≤ 0.008·h³·|y⁗| (the max
            // of |s(s−1)(2s−1)|/12 on [0, 1]), which moves the root by that
            // over |s̈|: ≤ 0.008·ω²·h³ for x, about twice that for the
            // second quantity (Dormand–Prince's and DOP853's are higher
            // order). The value does not suffer: ½|s̈|δt² ≈ 1e-14.
            let period = if k < 2 { 2.0 * PI } else { PI };
            let th = w * found.t + phi - theta;
            let dth = th - period * (th / period).round();
            let dt = dth.abs() / w;
            let hermite = if method == Method::Rkf45 {
                0.02 * w * w * h_max.powi(3)
            } else {
                0.0
            };
            let t_bound = 10.0 * err / (a * w) + 2e-6 * h_max + hermite;
            eprintln!(
                "  {k}: {:.15} at t = {:.10} (exact {value:.15}, miss {miss:.1e} ≤ {bound:.1e}; \
                 time off {dt:.1e} ≤ {t_bound:.1e}); step ends miss {:.1e}",
                found.value,
                found.t,
                (end - value).abs()
            );
            assert!(
                miss <= bound,
                "{method:?} quantity {k}: {found:?} vs {value}"
            );
            assert!(
                dt <= t_bound,
                "{method:?} quantity {k}: t = {} off by {dt:e}",
                found.t
            );
            // strictly better than the best step end: the ends miss by
            // ½|s̈|δ², δ the distance of the nearest step end to a peak
            // (up to h/2, 1e-4 for x; by chance much closer for one of the
            // 7 maxima of the second quantity), the located one by `err`
            assert!(miss < (end - value).abs(), "{method:?} quantity {k}");
        }
    }
}

/// A damped oscillator (`x'' + 2γx' + ω₀²x = 0`, `x(0) = 1`, `v(0) = 0`):
/// the maximum of `x` is its start, every later peak is lower, so no bracket
/// can beat it and none is refined; the lowest minimum is the first trough,
/// `−exp(−γπ/ω_d)` at `t = π/ω_d` (`ẋ = −(ω₀²/ω_d) e^{−γt} sin ω_d t`), and
/// only it is refined (each later trough is shallower by `e^{−γπ/ω_d}`,
/// more than the tangent bound's slack of ~`s̈h²`).
#[test]
fn only_extrema_that_could_beat_the_running_one_are_refined() {
    let (g, w0) = (0.1f64, 2.0f64);
    let wd = (w0 * w0 - g * g).sqrt();
    let sys = FnSystem::new(2, move |_t, y: &[f64], dy: &mut [f64]| {
        dy[0] = y[1];
        dy[1] = -2.0 * g * y[1] - w0 * w0 * y[0];
    });
    let mut st = Stepper::new(sys, 0.0, &[1.0, 0.0], 30.0, &options(Method::Rkf45, 1e-10)).unwrap();
    let mut q = Fun {
        m: 1,
        f: |y: &[f64], out: &mut [f64]| out[0] = y[0],
    };
    let mut tr = PeakTracker::new(1, &[0]);
    tr.start(0.0, &[1.0, 0.0], &mut q);
    drive(&mut st, &mut tr, &mut q, |_, _| {});
    let stats = tr.stats();
    eprintln!("{stats:?}");
    assert_eq!(tr.max(0).unwrap().value, 1.0);
    assert_eq!(tr.max(0).unwrap().t, 0.0);
    let min = tr.min(0).unwrap();
    let t1 = PI / wd;
    // 30 s is 9.5 periods: the global error stays below ~1e-9
    assert!((min.value + (-g * t1).exp()).abs() < 1e-9, "{min:?}");
    assert!((min.t - t1).abs() < 1e-7, "{min:?} vs {t1}");
    assert_eq!(stats.refinements, 1);
    // the one refined step's interior nodes, each a real step
    assert_eq!(stats.solves, nodes(Method::Rkf45).len() as u64);
    // a closure has no closed-form rates: 3 evaluations (value and a
    // central difference) per step end, at the start (1 for the value, 3
    // for its rates) and at each node of the refined step
    assert_eq!(
        stats.evaluations,
        3 * stats.steps + 1 + 3 + 3 * nodes(Method::Rkf45).len() as u64,
        "{stats:?}"
    );
}

/// The located peak of a quantity of a nonlinear pendulum agrees with the
/// largest value over a very fine grid of exact output times laid over the
/// step that holds it. The grid run takes the same steps up to that step
/// (bit for bit: same settings, no stop time before it), then lands on
/// `t₀ + jΔ`, `Δ ≤ 2·10⁻⁶ s` (up to 10⁵ points per step): each grid value
/// is the integrator's own solution, like the located one (a real step
/// from `t₀` by `Stepper::solve_at`).
#[test]
fn located_peaks_agree_with_a_fine_exact_output_grid() {
    let rhs = |_t: f64, y: &[f64], dy: &mut [f64]| {
        dy[0] = y[1];
        dy[1] = -y[0].sin();
    };
    // the bob's horizontal velocity and d(θ²/2)/dt: no closed form, both 0
    // at the start
    let f = |y: &[f64], out: &mut [f64]| {
        out[0] = y[1] * y[0].cos();
        out[1] = y[0] * y[1];
    };
    let quantities = || Fun { m: 2, f };
    let y0 = [2.5, 0.0];
    let t_end = 12.0;
    for method in METHODS {
        let opts = options(method, 1e-10);
        let mut st = Stepper::new(FnSystem::new(2, rhs), 0.0, &y0, t_end, &opts).unwrap();
        let mut q = quantities();
        let mut tr = PeakTracker::new(2, &[]);
        tr.start(0.0, &y0, &mut q);
        let mut steps = vec![0.0];
        let mut ends = [f64::NEG_INFINITY; 2];
        let mut s = [0.0; 2];
        drive(&mut st, &mut tr, &mut q, |st, info| {
            steps.push(info.t);
            f(st.y(), &mut s);
            ends = [ends[0].max(s[0]), ends[1].max(s[1])];
        });
        for (k, &end) in ends.iter().enumerate() {
            let peak = tr.max(k).unwrap();
            let j = steps.partition_point(|&t| t < peak.t);
            let (t0, t1) = (steps[j - 1], steps[j]);
            let mut grid = Stepper::new(FnSystem::new(2, rhs), 0.0, &y0, t_end, &opts).unwrap();
            while grid.t() < t0 {
                assert!(matches!(grid.step(), StepResult::Accepted(_)));
            }
            assert_eq!(grid.t(), t0, "the grid run took other steps");
            let n = ((t1 - t0) / 2e-6).ceil() as usize;
            let dt = (t1 - t0) / n as f64;
            let mut best = (f64::NEG_INFINITY, 0.0);
            let mut qg = quantities();
            let mut sg = [0.0; 2];
            for i in 1..=n {
                grid.set_stop_time(t0 + i as f64 * dt);
                assert!(matches!(grid.step(), StepResult::Accepted(_)));
                qg.eval(grid.y(), &mut sg);
                if sg[k] > best.0 {
                    best = (sg[k], grid.t());
                }
            }
            // The grid misses the peak by ≤ ½|s̈|(Δ/2)² ≤ 5e-12 (|s̈| ≲ 10
            // for these quantities, Δ ≤ 2e-6); the two solutions differ by
            // the local errors of their last steps, ≲ tol = 1e-10 each (the
            // grid's 10⁵ chained steps add ≲ 10⁵·u·|y| = 5e-11 of rounding).
            let diff = peak.value - best.0;
            eprintln!(
                "{method:?} q{k}: located {:.15} at {:.10}, grid {:.15} at {:.10} (step \
                 [{t0:.6}, {t1:.6}]): diff {diff:.1e}; step ends miss by {:.1e}",
                peak.value,
                peak.t,
                best.0,
                best.1,
                best.0 - end
            );
            assert!(diff.abs() <= 3e-10, "{method:?} q{k}");
            // the grid resolves the peak far better than the step ends: the
            // comparison is not vacuous
            assert!(best.0 - end > 100.0 * diff.abs(), "{method:?} q{k}");
            // the time: within a grid spacing or two of the grid's best (the
            // grid locates it by values, to √(2·1e-10/|s̈|) at best)
            assert!(
                (peak.t - best.1).abs() <= 2e-5 + 2.0 * dt,
                "{method:?} q{k}"
            );
        }
    }
}

/// Negative intervals marked by events: `x = cos t` is negative on
/// `(π/2 + 2πk, 3π/2 + 2πk)`. With events located, the tracker takes their
/// times (no search of its own); with them stepped across, it locates each
/// switch on the cubic Hermite of its step's ends (no step here has a
/// bracket that needs the interior nodes: the maxima repeat the first).
#[test]
fn negative_intervals_from_events_and_from_the_dense_output() {
    let t_end = 16.0; // inside the third interval (14.14 … 17.28)
    for locate in [true, false] {
        for method in METHODS {
            let sys = FnSystem::with_events(
                2,
                |_t, y: &[f64], dy: &mut [f64]| {
                    dy[0] = y[1];
                    dy[1] = -y[0];
                },
                1,
                |_t, y: &[f64], g: &mut [f64]| g[0] = y[0],
            );
            let opts = Options {
                locate_events: locate,
                ..options(method, 1e-10)
            };
            let mut st = Stepper::new(sys, 0.0, &[1.0, 0.0], t_end, &opts).unwrap();
            // quantity 1 is not tracked for intervals: a check that only
            // the asked-for index is
            let mut q = Fun {
                m: 2,
                f: |y: &[f64], out: &mut [f64]| {
                    out[0] = y[0];
                    out[1] = y[1];
                },
            };
            let mut tr = PeakTracker::new(2, &[]);
            tr.track_negative_intervals(&[0], vec![Some(0)]);
            tr.start(0.0, &[1.0, 0.0], &mut q);
            let mut events = 0;
            // The longest step holding a root (π/2 + kπ) of x.
            let mut h_root = 0.0f64;
            drive(&mut st, &mut tr, &mut q, |_, info| {
                events += info.event.is_some() as usize;
                let k = |t: f64| ((t - 0.5 * PI) / PI).floor();
                if k(info.t) != k(info.t_start) {
                    h_root = h_root.max(info.t - info.t_start);
                }
            });
            let iv = tr.intervals(0).unwrap();
            assert!(tr.intervals(1).is_none());
            // Events are located to ~1e-10·h past the root of the
            // integrator's solution, whose phase error is ≲ 1e-9 here; on
            // the step's ends the root is the cubic Hermite's, off by at
            // most h⁴ max|x⁗|/384 over |ẋ| = 1, and |x⁗| = |cos t| ≤ h in
            // a step holding a root: h⁵/384 (2e-10 at RKF45's h ≈ 0.04,
            // 3e-5 at DOP853's 0.4; measured 1.0e-6 there).
            let tol = if locate {
                1e-8
            } else {
                1e-8 + h_root.powi(5) / 384.0
            };
            eprintln!(
                "locate {locate} {method:?}: {events} events, {:?}; {iv:?}",
                tr.stats()
            );
            assert_eq!(tr.stats().switches_located, if locate { 0 } else { 5 });
            assert_eq!(events, if locate { 5 } else { 0 });
            assert_eq!(iv.count, 3);
            assert!(iv.open);
            assert!((iv.since - 4.5 * PI).abs() < tol, "{iv:?}");
            let total = 2.0 * PI + (t_end - 4.5 * PI);
            assert!((iv.total - total).abs() < 4.0 * tol, "{iv:?}");
            // the longest is one of the two closed ones (equal, π): whichever
            // the rounding makes longer
            assert!((iv.longest - PI).abs() < 2.0 * tol, "{iv:?}");
            let from = iv.longest_from;
            assert!(
                (from - 0.5 * PI).abs() < tol || (from - 2.5 * PI).abs() < tol,
                "{iv:?}"
            );
            assert!((iv.longest_to - from - iv.longest).abs() < 1e-15 * t_end);
        }
    }
}

/// A maximum on a kink: `s = −|x|` with `x = t − 1` peaks at 0 at `t = 1`,
/// with derivatives +1 before and −1 after. Located as an event, the step
/// ends on it (an end-value candidate: the backward difference gives the
/// step its own left derivative, so no bracket is seen in it); stepped
/// across, the derivative's sign change brackets it and the search on the
/// dense output converges onto the kink.
#[test]
fn a_maximum_on_a_kink_is_found_with_and_without_the_event() {
    for locate in [true, false] {
        let sys = FnSystem::with_events(
            1,
            |_t, _y: &[f64], dy: &mut [f64]| dy[0] = 1.0,
            1,
            |_t, y: &[f64], g: &mut [f64]| g[0] = y[0],
        );
        let opts = Options {
            locate_events: locate,
            max_step: 0.3,
            ..options(Method::Rkf45, 1e-10)
        };
        let mut st = Stepper::new(sys, 0.0, &[-1.0], 3.0, &opts).unwrap();
        let mut q = Fun {
            m: 1,
            f: |y: &[f64], out: &mut [f64]| out[0] = -y[0].abs(),
        };
        let mut tr = PeakTracker::new(1, &[]);
        tr.start(0.0, &[-1.0], &mut q);
        drive(&mut st, &mut tr, &mut q, |_, _| {});
        let m = tr.max(0).unwrap();
        eprintln!("locate {locate}: {m:?}, {:?}", tr.stats());
        // x is exact up to rounding (a linear solution); the event lands
        // 1e-10·h past the root. Stepped across, the kink is the meeting
        // point of the tangents at the ends of its node interval, whose
        // rates are central differences with ε = 1e-4·h: rounding of
        // u/ε ≈ 4e-12 in the slopes, ≤ 1e-13 in the meeting point's height
        // over an interval of h/4 ≤ 0.075.
        assert!(m.value <= 1e-13 && m.value > -1e-6 * 0.3, "{m:?}");
        assert!((m.t - 1.0).abs() < 1e-6 * 0.3, "{m:?}");
        assert_eq!(tr.stats().refinements, if locate { 0 } else { 1 });
    }
}

/// State replaced mid-run (an impulse on `x'' = −x`): the extrema so far
/// are kept, the new state is a candidate, and the derivative history
/// restarts (the next step's start derivative comes from its own dense
/// output, not from before the jump).
#[test]
fn an_impulse_restarts_the_derivative_history() {
    let sys = FnSystem::new(2, |_t, y: &[f64], dy: &mut [f64]| {
        dy[0] = y[1];
        dy[1] = -y[0];
    });
    let opts = options(Method::Dopri5, 1e-11);
    let mut st = Stepper::new(sys, 0.0, &[1.0, 0.0], 8.0, &opts).unwrap();
    let mut q = Fun {
        m: 1,
        f: |y: &[f64], out: &mut [f64]| out[0] = y[0],
    };
    let mut tr = PeakTracker::new(1, &[0]);
    tr.start(0.0, &[1.0, 0.0], &mut q);
    st.set_stop_time(1.0);
    let mut kicked = false;
    while let StepResult::Accepted(info) = st.step() {
        tr.on_step(&mut st, &info, &mut q);
        if info.landed && !kicked {
            // at t = 1, x = cos 1 moving with v = −sin 1: kick v by +2.5
            let (x, v) = (st.y()[0], st.y()[1] + 2.5);
            st.set_state(info.t, &[x, v]).unwrap();
            tr.on_set_state(info.t, &[x, v], &mut q);
            kicked = true;
        }
    }
    assert!(kicked);
    // after the kick x = A cos(t − 1 − ψ) with A = √(x₁² + v₁²), ψ =
    // atan2(v₁, x₁): max A at t = 1 + ψ, min −A at t = 1 + ψ + π
    let (x1, v1) = (1f64.cos(), 2.5 - 1f64.sin());
    let a = x1.hypot(v1);
    let psi = v1.atan2(x1);
    let (mx, mn) = (tr.max(0).unwrap(), tr.min(0).unwrap());
    eprintln!("max {mx:?} min {mn:?} (A = {a}, ψ = {psi})");
    // tol 1e-11 over ~2 periods: global error ≲ 1e-10
    assert!(
        (mx.value - a).abs() < 1e-9 && (mx.t - 1.0 - psi).abs() < 1e-6,
        "{mx:?}"
    );
    assert!(
        (mn.value + a).abs() < 1e-9 && (mn.t - 1.0 - psi - PI).abs() < 1e-6,
        "{mn:?}"
    );
}

/// A checkpoint of the tracker (with the stepper's) taken mid-run and
/// restored continues to the same peaks bit for bit, through postcard (the
/// checkpoint format of `tros run`) and through JSON values; tracking does
/// not change the integration itself.
#[test]
fn checkpoint_and_restore_continue_bit_for_bit() {
    let rhs = |_t: f64, y: &[f64], dy: &mut [f64]| {
        dy[0] = y[1];
        dy[1] = -y[0].sin() - 0.05 * y[1];
    };
    let f = |y: &[f64], out: &mut [f64]| {
        out[0] = y[0];
        out[1] = y[1] * y[1];
        out[2] = y[0].sin() * y[1];
    };
    let y0 = [2.0, 0.5];
    for method in METHODS {
        let opts = options(method, 1e-9);
        let run = |checkpoint_at: Option<usize>| {
            let mut st = Stepper::new(FnSystem::new(2, rhs), 0.0, &y0, 20.0, &opts).unwrap();
            let mut q = Fun { m: 3, f };
            let mut tr = PeakTracker::new(3, &[0, 2]);
            tr.track_negative_intervals(&[0], vec![]);
            tr.start(0.0, &y0, &mut q);
            let mut k = 0;
            loop {
                match st.step() {
                    StepResult::Accepted(info) => {
                        tr.on_step(&mut st, &info, &mut q);
                        k += 1;
                        if Some(k) == checkpoint_at {
                            let bytes = postcard::to_allocvec(&(st.checkpoint(), &tr)).unwrap();
                            let (state, back): (_, PeakTracker) =
                                postcard::from_bytes(&bytes).unwrap();
                            let json: PeakTracker =
                                serde_json::from_value(serde_json::to_value(&tr).unwrap()).unwrap();
                            assert_eq!(json, tr);
                            assert_eq!(back, tr);
                            st = Stepper::restore(FnSystem::new(2, rhs), state, &opts).unwrap();
                            tr = back;
                        }
                    }
                    StepResult::Completed => break,
                    StepResult::Diverged { .. } => panic!(),
                }
            }
            (st.y().to_vec(), tr)
        };
        let (y_whole, whole) = run(None);
        let (y_resumed, resumed) = run(Some(37));
        assert_eq!(y_whole, y_resumed);
        let bits = |t: &PeakTracker| {
            let st = TrackerState::from(t.clone());
            postcard::to_allocvec(&st).unwrap()
        };
        assert_eq!(bits(&whole), bits(&resumed), "{method:?}");
        assert!(
            whole.stats().refinements > 0,
            "{method:?}: {:?}",
            whole.stats()
        );
        // the tracked run's trajectory is the untracked one's
        let mut plain = Stepper::new(FnSystem::new(2, rhs), 0.0, &y0, 20.0, &opts).unwrap();
        while let StepResult::Accepted(_) = plain.step() {}
        assert_eq!(plain.y(), &y_whole[..], "{method:?}");
        // a damaged state is refused
        let mut st = TrackerState::from(whole.clone());
        st.max.pop();
        assert!(PeakTracker::try_from(st).is_err());
    }
}

/// `y = [q, v]` of a model, as the run driver integrates it.
struct Dynamics<'a>(&'a dyn Model);

impl OdeSystem for Dynamics<'_> {
    fn len(&self) -> usize {
        2 * self.0.n_dof()
    }
    fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) {
        let n = self.0.n_dof();
        let (q, v) = y.split_at(n);
        dy[..n].copy_from_slice(v);
        self.0.accelerations(q, v, &mut dy[n..]);
    }
    fn n_events(&self) -> usize {
        self.0.n_events()
    }
    fn events(&mut self, _t: f64, y: &[f64], g: &mut [f64]) {
        self.0.events(&y[..self.0.n_dof()], g);
    }
}

/// A ball of mass `M` on a tension-only spring (`EA`, rest length `l`) to a
/// pin at the origin, no gravity, starting unstretched at `x = l` moving
/// outward at `v₀`. Taut for half a period, `x = l + (v₀/ω) sin ωt`
/// (`ω² = EA/(l M)`): tension `EA·v₀/(ωl)·sin ωt`, largest at `π/(2ω)`;
/// then slack from `π/ω` for the `2l/v₀` it takes to fly through the pin
/// to `x = −l`; taut again after. Speed `v₀` at the start and all along the
/// slack flight.
#[test]
fn model_quantities_of_a_bouncing_ball() {
    let (m, l, ea, v0) = (2.0f64, 1.0f64, 2000.0f64, 1.0f64);
    let w = (ea / (l * m)).sqrt();
    let mut net = SpringNet::new([0.0, 0.0]);
    let pin = net.add_point("pin", 0.0, Some([0.0, 0.0]));
    let ball = net.add_point("ball", m, None);
    net.add_spring(pin, ball, l, ea);
    net.springs[0].tension_only = true;
    let system = net.system(&[l, 0.0], &[v0, 0.0], &[]);
    let slack_from = PI / w;
    let slack_to = slack_from + 2.0 * l / v0;
    // up to the first quarter of the second taut phase: its tension max
    // (equal to the first) is not reached
    let t_end = slack_to + 0.25 * PI / w;
    for method in METHODS {
        let y0 = [l, 0.0, v0, 0.0];
        let opts = options(method, 1e-11);
        let mut st = Stepper::new(Dynamics(&net), 0.0, &y0, t_end, &opts).unwrap();
        let mut q = ModelQuantities::new(&net, &system, &y0);
        let layout = q.layout().clone();
        // the tension-only element's strain is tracked (slack intervals),
        // the pin's speed is not (a fixed point)
        assert_eq!(layout.len(), 3);
        assert_eq!(layout.strain(0), Some(1));
        assert_eq!(layout.speed(0), None);
        assert_eq!(layout.speed(1), Some(2));
        let mut tr = q.tracker();
        tr.start(0.0, &y0, &mut q);
        let mut events = 0;
        drive(&mut st, &mut tr, &mut q, |_, info| {
            events += info.event.is_some() as usize
        });
        let p = tr.report(&q);
        eprintln!("{method:?}: {events} events, {:?}\n{p:#?}", tr.stats());
        for line in p.summary_lines() {
            eprintln!("  {line}");
        }
        let n_max = ea * v0 / (w * l);
        let mt = p.max_tension.as_ref().unwrap();
        // tol 1e-11: the ball's state is good to ~1e-11 relative; tension
        // is EA/l = 2000 N/m times the stretch (error ~1e-11 m)
        assert!((mt.value - n_max).abs() < 1e-7, "{mt:?} vs {n_max}");
        assert!((mt.t - 0.5 * PI / w).abs() < 1e-6, "{mt:?}");
        assert_eq!((mt.element.as_str(), mt.element_index), ("spring#1", 0));
        let e = &p.elements[0];
        assert!((e.max_strain - v0 / (w * l)).abs() < 1e-10, "{e:?}");
        assert!((e.t_max_strain - e.t_max).abs() < 1e-6, "{e:?}");
        // unstretched at the start: tension exactly 0 there first (and
        // again all along the slack flight)
        assert_eq!((e.min_tension, e.t_min), (0.0, 0.0));
        assert_eq!(p.slack.len(), 1);
        let s = &p.slack[0];
        assert_eq!((s.intervals, s.slack_at_end), (1, false), "{s:?}");
        // the switches are the events' times (located to 1e-10·h past the
        // roots of a solution good to ~1e-11 m at v₀ = 1 m/s)
        assert!((s.longest_from - slack_from).abs() < 1e-8, "{s:?}");
        assert!((s.longest_to - slack_to).abs() < 1e-8, "{s:?}");
        assert!((s.total_s - 2.0 * l / v0).abs() < 2e-8, "{s:?}");
        assert_eq!(tr.stats().switches_located, 0);
        let sp = p.max_speed.as_ref().unwrap();
        assert_eq!(sp.point, "ball");
        assert!((sp.speed - v0).abs() < 1e-9, "{sp:?}");
        assert!(p.libration.is_empty());
        // the report survives JSON
        let back: tros_runtime::peaks::Peaks =
            serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert_eq!(back.slack, p.slack);
        let lines = p.summary_lines();
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert!(
            lines[0].starts_with(
                "peak tension 63.2456 N at t = 0.0496729 s in spring#1; max speed 1.00000 m/s"
            ),
            "{lines:?}"
        );
        assert!(
            lines[1].starts_with("slack: 1 element, 2.000 s in all"),
            "{lines:?}"
        );
    }
}

/// A made-up body on a circular orbit with a rigid 100 m "tether" from its
/// boom: `q = [α, θ, φ]` (orbit anomaly, in-plane and out-of-plane angle of
/// the tether from the nadir), `α̈ = 0`, `θ̈ = −k sin θ` (a pendulum),
/// `φ̈ = −k₂ φ`. The tip is at `R + L(−cos θ cos φ e_r + sin θ cos φ e_t +
/// sin φ e_n)`, so the libration angles of `output/body.rs` are exactly θ
/// and φ: their extrema have closed forms.
struct Orbiting {
    k: f64,
    k2: f64,
}

const ORBIT_R: f64 = 7.0e6;
const TETHER: f64 = 100.0;

impl Orbiting {
    fn axes(q: &[f64]) -> [[f64; 3]; 3] {
        let (s, c) = q[0].sin_cos();
        [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]
    }
}

impl Model for Orbiting {
    fn name(&self) -> &str {
        "orbiting"
    }
    fn spec_hash(&self) -> &str {
        "0000000000000000"
    }
    fn dimensions(&self) -> usize {
        3
    }
    fn n_dof(&self) -> usize {
        3
    }
    fn n_points(&self) -> usize {
        2
    }
    fn n_elements(&self) -> usize {
        1
    }
    fn n_events(&self) -> usize {
        0
    }
    fn forces(&self, q: &[f64], f: &mut [f64]) {
        f.copy_from_slice(&[0.0, -self.k * q[1].sin(), -self.k2 * q[2]]);
    }
    fn accelerations(&self, q: &[f64], _v: &[f64], a: &mut [f64]) {
        self.forces(q, a);
    }
    fn jacobian(&self, _q: &[f64], _jac: &mut tros_runtime::Triplets) {}
    fn mass_matrix(&self, _q: &[f64], m: &mut tros_runtime::Triplets) {
        (0..3).for_each(|i| m.push(i, i, 1.0));
    }
    fn energy(&self, _q: &[f64], _v: &[f64]) -> tros_runtime::Energy {
        Default::default()
    }
    fn element_states(&self, _q: &[f64], out: &mut [tros_runtime::ElementState]) {
        out[0] = tros_runtime::ElementState {
            tension: 0.0,
            length: TETHER,
            strain: 0.0,
        };
    }
    fn events(&self, _q: &[f64], _g: &mut [f64]) {}
    fn event_element(&self, _k: usize) -> usize {
        0
    }
    fn positions(&self, q: &[f64], out: &mut [f64]) {
        let [e_r, e_t, e_n] = Orbiting::axes(q);
        let (th, ph) = (q[1], q[2]);
        let d = [-th.cos() * ph.cos(), th.sin() * ph.cos(), ph.sin()];
        for i in 0..3 {
            out[i] = ORBIT_R * e_r[i];
            out[3 + i] = out[i] + TETHER * (d[0] * e_r[i] + d[1] * e_t[i] + d[2] * e_n[i]);
        }
    }
    fn velocities(&self, q: &[f64], v: &[f64], out: &mut [f64]) {
        // the orbital velocity of both (the tether's own motion left out:
        // speeds are not checked here)
        let e_t = Orbiting::axes(q)[1];
        for i in 0..3 {
            out[i] = ORBIT_R * v[0] * e_t[i];
            out[3 + i] = out[i];
        }
    }
    fn body_state(&self, q: &[f64], v: &[f64]) -> Option<tros_runtime::BodyState> {
        let [e_r, e_t, _] = Orbiting::axes(q);
        Some(tros_runtime::BodyState {
            position: e_r.map(|x| ORBIT_R * x),
            velocity: e_t.map(|x| ORBIT_R * v[0] * x),
            rotation: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            angular_velocity: [0.0; 3],
        })
    }
}

/// The matching system: points `sat.boom` and `tip`, one tether of one
/// (bilateral) element between them.
fn orbiting_system() -> tros_spec::System {
    let mut net = SpringNet::new([0.0, 0.0]);
    let a = net.add_point("sat.boom", 1.0, None);
    let b = net.add_point("tip", 1.0, None);
    net.add_spring(a, b, TETHER, 1e3);
    let tether = tros_spec::Tether {
        name: "tether".into(),
        from: 0,
        to: 1,
        elements: 0..1,
        interior: 2..2,
        rest_length: TETHER,
        ea: 1e3,
        mass_per_length: 0.0,
        law: tros_spec::Law::Bilateral,
    };
    let mut system = net.system(&[0.0; 4], &[0.0; 4], &[tether]);
    system.dimensions = 3;
    system.elements[0].name = "tether#1".into();
    system.n_dof = 3;
    system.n_coords = 3;
    system
}

/// Libration peaks: librating (`|θ|` largest at the release, 0.3 rad;
/// `|φ|` = `φ̇₀/√k₂` = 0.1 rad every half period from `π/(2√k₂)`), then
/// tumbling (`θ` grows through ±180° many times: the unwrapped angle's
/// largest magnitude is its final value).
#[test]
fn model_quantities_libration_of_a_tether_on_an_orbit() {
    let (k, k2) = (1e-2, 4e-2);
    let model = Orbiting { k, k2 };
    let system = orbiting_system();
    for (theta_dot, t_end) in [(0.0, 40.0), (0.5, 100.0)] {
        let y0 = [0.0, 0.3, 0.0, 1e-3, theta_dot, 0.02];
        let mut st = Stepper::new(
            Dynamics(&model),
            0.0,
            &y0,
            t_end,
            &options(Method::Dopri5, 1e-11),
        )
        .unwrap();
        let mut q = ModelQuantities::new(&model, &system, &y0);
        let l = q.layout().clone();
        assert_eq!((l.n_tethers, l.in_plane(0), l.out_of_plane(0)), (1, 3, 4));
        let mut tr = q.tracker();
        tr.start(0.0, &y0, &mut q);
        drive(&mut st, &mut tr, &mut q, |_, _| {});
        let p = tr.report(&q);
        let lib = &p.libration[0];
        eprintln!("θ̇₀ = {theta_dot}: {lib:?}, {:?}", tr.stats());
        for line in p.summary_lines() {
            eprintln!("  {line}");
        }
        assert_eq!(
            (lib.tether.as_str(), lib.reference.as_str()),
            ("tether", "nadir")
        );
        // the angles are θ and φ up to the rounding of 7e6 m coordinates
        // over a 100 m chord (~1e-12 rad) and the integration (tol 1e-11)
        let w2 = k2.sqrt();
        let phi_max = 0.02 / w2;
        assert!(
            (lib.max_abs_out_of_plane_deg - phi_max.to_degrees()).abs() < 1e-7,
            "{lib:?}"
        );
        let half = PI / w2;
        let off = (lib.t_out_of_plane - 0.5 * half) / half;
        assert!((off - off.round()).abs() * half < 1e-5, "{lib:?}");
        if theta_dot == 0.0 {
            assert!(
                (lib.max_abs_in_plane_deg - 0.3f64.to_degrees()).abs() < 1e-7,
                "{lib:?}"
            );
        } else {
            let theta_end = st.y()[1].to_degrees();
            assert!(theta_end > 5.0 * 360.0, "θ(t_end) = {theta_end}°");
            assert!(
                (lib.max_abs_in_plane_deg - theta_end).abs() < 1e-8,
                "{lib:?}"
            );
            assert_eq!(lib.t_in_plane, t_end);
        }
    }
}

/// `m` phases of one harmonic motion, `s_i = x cos φ_i − (v/ω) sin φ_i =
/// A cos(ωt + φ_i)` for `x = A cos ωt`, with closed-form rates (the same
/// combination of `f = (ẋ, v̇)`), counting its evaluations.
struct Phases {
    w: f64,
    phases: Vec<f64>,
    evaluations: u64,
}

impl Quantities for Phases {
    fn len(&self) -> usize {
        self.phases.len()
    }
    fn eval(&mut self, y: &[f64], out: &mut [f64]) {
        self.evaluations += 1;
        for (o, p) in out.iter_mut().zip(&self.phases) {
            *o = y[0] * p.cos() - y[1] / self.w * p.sin();
        }
    }
    fn eval_with_rates(
        &mut self,
        y: &[f64],
        f: &[f64],
        _eps: f64,
        out: &mut [f64],
        rates: &mut [f64],
    ) -> bool {
        self.eval(y, out);
        for (r, p) in rates.iter_mut().zip(&self.phases) {
            *r = f[0] * p.cos() - f[1] / self.w * p.sin();
        }
        true
    }
}

/// A step costs a bounded number of evaluations of the quantities however
/// many of them hold an extremum inside it (the search is shared): with
/// 2000 phases spread over a period, every step brackets a maximum or a
/// minimum of dozens of them, and still costs one evaluation at its end
/// and one at each interior node (plus one at the start of the run and one
/// for the first step's start rates). Every maximum and minimum is `±A`.
#[test]
fn evaluations_per_step_do_not_grow_with_the_number_of_brackets() {
    let (w, a) = (1.3f64, 2.0f64);
    let t_end = 12.0; // 2.5 periods: every phase peaks at least twice
    for m in [3usize, 2000] {
        let sys = FnSystem::new(2, move |_t, y: &[f64], dy: &mut [f64]| {
            dy[0] = y[1];
            dy[1] = -w * w * y[0];
        });
        let y0 = [a, 0.0];
        let mut st = Stepper::new(sys, 0.0, &y0, t_end, &options(Method::Rkf45, 1e-10)).unwrap();
        let phases: Vec<f64> = (0..m).map(|i| 2.0 * PI * i as f64 / m as f64).collect();
        let mut q = Phases {
            w,
            phases,
            evaluations: 0,
        };
        let all: Vec<usize> = (0..m).collect();
        let mut tr = PeakTracker::new(m, &all);
        tr.start(0.0, &y0, &mut q);
        let mut err = 0.0f64;
        drive(&mut st, &mut tr, &mut q, |st, info| {
            let x = a * (w * info.t).cos();
            err = err.max((st.y()[0] - x).abs());
        });
        let stats = tr.stats();
        eprintln!("m = {m}: {stats:?}, global error {err:.1e}");
        let nodes = nodes(Method::Rkf45).len() as u64;
        assert_eq!(q.evaluations, stats.evaluations);
        assert!(
            stats.evaluations <= 2 + stats.steps * (1 + nodes),
            "{stats:?}"
        );
        assert!(stats.solves <= stats.steps * nodes, "{stats:?}");
        if m > 3 {
            // the bound is not vacuous: many brackets per step
            assert!(stats.refinements > 10 * stats.steps, "{stats:?}");
        }
        for i in 0..m {
            // |s_i| ≤ A(1 + err/A·√2): the state's error moves s_i by at
            // most √2·err; the node interpolant adds ~1e-15 here
            let (hi, lo) = (tr.max(i).unwrap(), tr.min(i).unwrap());
            assert!((hi.value - a).abs() <= 2.0 * err + 1e-13, "{i}: {hi:?}");
            assert!((lo.value + a).abs() <= 2.0 * err + 1e-13, "{i}: {lo:?}");
        }
    }
}

/// The closed-form rates of [`ModelQuantities`] (tension and strain from
/// `dL/dt = Δr·Δv/L`, speeds from the accelerations) agree with a central
/// difference of its values along the flow, on a net with a taut bilateral
/// spring, a taut and a slack tension-only one, a constrained-free mix of
/// points and gravity.
#[test]
fn model_quantities_rates_agree_with_a_central_difference() {
    let mut net = SpringNet::new([0.0, -9.8]);
    let pin = net.add_point("pin", 0.0, Some([0.0, 0.0]));
    let p1 = net.add_point("p1", 1.5, None);
    let p2 = net.add_point("p2", 0.7, None);
    let p3 = net.add_point("p3", 2.0, None);
    net.add_spring(pin, p1, 1.0, 3000.0);
    net.add_spring(p1, p2, 0.8, 1500.0);
    net.add_spring(p2, p3, 2.0, 800.0);
    net.springs[1].tension_only = true;
    net.springs[2].tension_only = true;
    // p1 stretched, p2 past p1's spring's rest length (taut), p3 closer
    // than 2 m to p2 (slack); all moving
    let q0 = [1.1, 0.2, 1.9, 0.5, 2.5, -0.9];
    let v0 = [0.3, -1.2, 2.0, 0.4, -0.7, 1.1];
    let system = net.system(&q0, &v0, &[]);
    let y: Vec<f64> = q0.iter().chain(&v0).copied().collect();
    let mut sys = Dynamics(&net);
    let mut f = vec![0.0; y.len()];
    sys.rhs(0.0, &y, &mut f);
    let mut q = ModelQuantities::new(&net, &system, &y);
    let m = q.len();
    let (mut s, mut r) = (vec![0.0; m], vec![0.0; m]);
    assert!(q.eval_with_rates(&y, &f, 1e-6, &mut s, &mut r));
    let eps = 1e-6;
    let (mut sp, mut sm) = (vec![0.0; m], vec![0.0; m]);
    let shifted = |l: f64| y.iter().zip(&f).map(|(y, f)| y + l * f).collect::<Vec<_>>();
    q.eval(&shifted(eps), &mut sp);
    q.eval(&shifted(-eps), &mut sm);
    let l = q.layout().clone();
    assert_eq!(
        l.strain(2).map(|i| s[i] < 0.0),
        Some(true),
        "p3's spring is slack"
    );
    assert!(s[l.tension(1)] > 0.0, "p2's spring is taut");
    for i in 0..m {
        let central = (sp[i] - sm[i]) / (2.0 * eps);
        // the difference errs by ε²|s⃛|/6 (|s⃛| ≲ 1e6 here: ~1e-7) plus
        // u·|s|/ε (tensions ~1e3: ~1e-7)
        let tol = 1e-6 * (1.0 + central.abs());
        eprintln!("{i}: closed {:.12e}, central {central:.12e}", r[i]);
        assert!((r[i] - central).abs() <= tol, "{i}: {} vs {central}", r[i]);
    }
    // the slack spring's tension does not change; the others do
    assert_eq!(r[l.tension(2)], 0.0);
    assert!(r[l.tension(0)].abs() > 1.0 && r[l.tension(1)].abs() > 1.0);
}
