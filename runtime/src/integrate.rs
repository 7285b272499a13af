//! Runge–Kutta–Fehlberg 4(5) with automatic step-size control, exact output
//! times and location of kinks (event functions changing sign).
//!
//! This module owns the time integration of a first-order system
//! `y' = f(t, y)`; it knows nothing of tethers. [`crate::simulate`] wraps a
//! [`crate::Model`] as an [`OdeSystem`] and feeds the accepted steps to the
//! energy audit through an [`Observer`].
//!
//! # Method
//! Fehlberg's six-stage pair. The 4th-order solution is propagated (classic
//! RKF45, as the paper uses it); the 5th-order one only serves to estimate the
//! local error `e = y5 − y4`. With [`Options::local_extrapolation`] the
//! 5th-order solution is propagated instead (same cost, same estimate).
//!
//! # Error control
//! Per component, `sc_i = atol + rtol·max(|y_i(n)|, |y_i(n+1)|)`. The error
//! norm is `max_i |e_i| / sc_i` ([`ErrorNorm::Max`], the default: every
//! component meets its tolerance) or `sqrt(mean_i (e_i/sc_i)²)`
//! ([`ErrorNorm::Rms`]). A step is accepted when the norm is ≤ 1. The next
//! step is `h·min(fac_max, max(fac_min, safety·err^(−1/5)))`; right after a
//! rejection the factor is capped at 1 (no growth).
//!
//! # Output times and events
//! A step that would pass the next output time is shortened to land on it
//! exactly (the time is set to the output time, not to `t + h`); the step the
//! controller had proposed is kept for the step after, so output density does
//! not slow the integration down.
//!
//! After each accepted step the event functions `g_k(t, y)` are compared with
//! their signs at the start of the step. If some changed sign, the earliest
//! crossing `t*` is located by the Illinois variant of regula falsi on *real*
//! RKF45 steps from `t_n` (so the located state is the integrator's own
//! solution, not an interpolant), and the accepted step is replaced by the
//! step from `t_n` onto the bracket end just past the root. The kink then lies
//! on a step boundary and the next step starts on the new side; the signs are
//! recorded there, so the integration can never loop at a root.

use std::fmt;

/// A first-order system `y' = f(t, y)` with optional event functions.
pub trait OdeSystem {
    /// Length of `y`.
    fn len(&self) -> usize;
    /// Whether the system has no unknowns.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Writes `f(t, y)` into `dy` (same length as `y`).
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]);
    /// Number of event functions.
    fn n_events(&self) -> usize {
        0
    }
    /// Writes `g_k(t, y)` into `g` (length [`OdeSystem::n_events`]).
    fn events(&mut self, _t: f64, _y: &[f64], _g: &mut [f64]) {}
}

/// An [`OdeSystem`] made of closures: `rhs(t, y, dy)` and, optionally,
/// `events(t, y, g)`.
pub struct FnSystem<F, G = fn(f64, &[f64], &mut [f64])> {
    n: usize,
    rhs: F,
    n_events: usize,
    events: Option<G>,
}

impl<F: FnMut(f64, &[f64], &mut [f64])> FnSystem<F> {
    /// A system of `n` unknowns without events.
    pub fn new(n: usize, rhs: F) -> Self {
        FnSystem {
            n,
            rhs,
            n_events: 0,
            events: None,
        }
    }
}

impl<F: FnMut(f64, &[f64], &mut [f64]), G: FnMut(f64, &[f64], &mut [f64])> FnSystem<F, G> {
    /// A system of `n` unknowns with `n_events` event functions.
    pub fn with_events(n: usize, rhs: F, n_events: usize, events: G) -> Self {
        FnSystem {
            n,
            rhs,
            n_events,
            events: Some(events),
        }
    }
}

impl<F: FnMut(f64, &[f64], &mut [f64]), G: FnMut(f64, &[f64], &mut [f64])> OdeSystem
    for FnSystem<F, G>
{
    fn len(&self) -> usize {
        self.n
    }
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        (self.rhs)(t, y, dy)
    }
    fn n_events(&self) -> usize {
        self.n_events
    }
    fn events(&mut self, t: f64, y: &[f64], g: &mut [f64]) {
        if let Some(e) = self.events.as_mut() {
            e(t, y, g)
        }
    }
}

/// Receives what the integrator produces. All methods have empty defaults.
pub trait Observer {
    /// After every accepted step (event steps and steps landing on output
    /// times included), with the new time and state. Returning `Err(reason)`
    /// stops the integration ([`Termination::Stopped`]).
    fn step(&mut self, _t: f64, _y: &[f64]) -> Result<(), String> {
        Ok(())
    }
    /// At each requested output time, exactly (`t` equals the requested value).
    fn output(&mut self, _t: f64, _y: &[f64]) {}
    /// When event `k` was located and stepped onto (called before `step`).
    fn event(&mut self, _t: f64, _y: &[f64], _k: usize) {}
}

/// An observer that does nothing.
pub struct NoObserver;
impl Observer for NoObserver {}

/// How the per-component scaled errors are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum ErrorNorm {
    /// `max_i |e_i|/sc_i`.
    Max,
    /// `sqrt(mean_i (e_i/sc_i)²)`.
    Rms,
}

/// Integrator settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    pub atol: f64,
    pub rtol: f64,
    /// First trial step; `None` uses Hairer's starting-step heuristic.
    pub initial_step: Option<f64>,
    /// A step the controller wants below this is a divergence.
    pub min_step: f64,
    pub max_step: f64,
    /// Budget of attempted (accepted + rejected) steps.
    pub max_steps: usize,
    pub safety: f64,
    pub fac_max: f64,
    pub fac_min: f64,
    pub norm: ErrorNorm,
    /// Propagate the 5th-order solution instead of the 4th-order one.
    pub local_extrapolation: bool,
    /// Locate sign changes of the event functions and step onto them. When
    /// false, events are ignored (the error controller alone copes with the
    /// kinks).
    pub locate_events: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            atol: 1e-12,
            rtol: 1e-11,
            initial_step: None,
            min_step: 1e-14,
            max_step: f64::INFINITY,
            max_steps: 50_000_000,
            safety: 0.9,
            fac_max: 5.0,
            fac_min: 0.2,
            norm: ErrorNorm::Max,
            local_extrapolation: false,
            locate_events: true,
        }
    }
}

impl Options {
    /// Defaults with the given tolerances.
    pub fn with_tolerances(atol: f64, rtol: f64) -> Self {
        Options {
            atol,
            rtol,
            ..Options::default()
        }
    }

    /// Checks the settings make sense.
    pub fn validate(&self) -> Result<(), IntegrateError> {
        let bad = |what: &str| Err(IntegrateError::InvalidOptions(what.to_string()));
        if !(self.atol >= 0.0 && self.rtol >= 0.0 && self.atol.is_finite() && self.rtol.is_finite())
        {
            return bad("atol and rtol must be finite and non-negative");
        }
        if self.atol == 0.0 && self.rtol == 0.0 {
            return bad("atol and rtol cannot both be zero");
        }
        if !(self.min_step >= 0.0 && self.max_step > 0.0 && self.min_step < self.max_step) {
            return bad("need 0 <= min_step < max_step");
        }
        if let Some(h) = self.initial_step {
            if !(h > 0.0 && h.is_finite()) {
                return bad("initial_step must be positive and finite");
            }
        }
        if !(self.safety > 0.0 && self.safety <= 1.0) {
            return bad("safety must be in (0, 1]");
        }
        if !(self.fac_min > 0.0 && self.fac_min < 1.0 && self.fac_max > 1.0) {
            return bad("need 0 < fac_min < 1 < fac_max");
        }
        if self.max_steps == 0 {
            return bad("max_steps must be at least 1");
        }
        Ok(())
    }
}

/// Step statistics of one integration.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct IntegratorStats {
    pub accepted_steps: usize,
    pub rejected_steps: usize,
    /// Every call of [`OdeSystem::rhs`], event location and the starting-step
    /// heuristic included.
    pub rhs_evaluations: usize,
    pub events_located: usize,
    /// Smallest and largest accepted step chosen by the controller (steps
    /// shortened to land on an output time or an event are not counted,
    /// unless no other step was taken). 0 when no step was accepted.
    pub smallest_step: f64,
    pub largest_step: f64,
}

/// Why an integration diverged.
#[derive(Debug, Clone, PartialEq)]
pub enum Divergence {
    /// A NaN or infinity in the state, its derivative or the error estimate.
    NonFinite,
    /// The controller asked for a step below `min_step`.
    StepTooSmall { h: f64, min_step: f64 },
    /// `max_steps` attempted steps were used up.
    StepBudget { max_steps: usize },
}

impl fmt::Display for Divergence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Divergence::NonFinite => write!(f, "the state became NaN or infinite"),
            Divergence::StepTooSmall { h, min_step } => write!(
                f,
                "the step size fell to {h:.3e} s, below min_step = {min_step:.3e} s \
                 (the solution is too stiff or singular here for the tolerances)"
            ),
            Divergence::StepBudget { max_steps } => {
                write!(f, "the step budget max_steps = {max_steps} was used up")
            }
        }
    }
}

/// How an integration ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Termination {
    /// Reached `t_end`.
    Completed,
    /// The observer asked to stop.
    Stopped { t: f64, reason: String },
    /// The integration could not go on. `component` is the index in `y` of
    /// the offending component, where one can be named.
    Diverged {
        t: f64,
        component: Option<usize>,
        divergence: Divergence,
    },
}

/// Result of [`integrate`]: the last accepted time and state.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    pub t: f64,
    pub y: Vec<f64>,
    pub stats: IntegratorStats,
    pub termination: Termination,
}

/// Setup errors (nothing was integrated).
#[derive(Debug, Clone, PartialEq)]
pub enum IntegrateError {
    InvalidOptions(String),
    /// `y0` does not match [`OdeSystem::len`].
    DimensionMismatch {
        expected: usize,
        got: usize,
    },
    /// `t_end < t0` or a non-finite time.
    InvalidSpan {
        t0: f64,
        t_end: f64,
    },
    /// The initial state contains NaN or infinity at this index.
    NonFiniteInitialState {
        component: usize,
    },
}

impl fmt::Display for IntegrateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IntegrateError::InvalidOptions(s) => write!(f, "invalid solver settings: {s}"),
            IntegrateError::DimensionMismatch { expected, got } => {
                write!(
                    f,
                    "initial state has {got} components, the system has {expected}"
                )
            }
            IntegrateError::InvalidSpan { t0, t_end } => {
                write!(f, "cannot integrate from t = {t0} to t_end = {t_end}")
            }
            IntegrateError::NonFiniteInitialState { component } => {
                write!(f, "initial state component {component} is NaN or infinite")
            }
        }
    }
}

impl std::error::Error for IntegrateError {}

// Fehlberg's coefficients (Hairer, Nørsett & Wanner, Table II.5.1).
const C2: f64 = 1.0 / 4.0;
const C3: f64 = 3.0 / 8.0;
const C4: f64 = 12.0 / 13.0;
const C5: f64 = 1.0;
const C6: f64 = 1.0 / 2.0;
const A21: f64 = 1.0 / 4.0;
const A31: f64 = 3.0 / 32.0;
const A32: f64 = 9.0 / 32.0;
const A41: f64 = 1932.0 / 2197.0;
const A42: f64 = -7200.0 / 2197.0;
const A43: f64 = 7296.0 / 2197.0;
const A51: f64 = 439.0 / 216.0;
const A52: f64 = -8.0;
const A53: f64 = 3680.0 / 513.0;
const A54: f64 = -845.0 / 4104.0;
const A61: f64 = -8.0 / 27.0;
const A62: f64 = 2.0;
const A63: f64 = -3544.0 / 2565.0;
const A64: f64 = 1859.0 / 4104.0;
const A65: f64 = -11.0 / 40.0;
/// 4th-order weights.
const B4: [f64; 6] = [
    25.0 / 216.0,
    0.0,
    1408.0 / 2565.0,
    2197.0 / 4104.0,
    -1.0 / 5.0,
    0.0,
];
/// 5th-order weights.
const B5: [f64; 6] = [
    16.0 / 135.0,
    0.0,
    6656.0 / 12825.0,
    28561.0 / 56430.0,
    -9.0 / 50.0,
    2.0 / 55.0,
];

/// Work arrays of one integration (allocated once).
struct Work {
    k: [Vec<f64>; 6],
    ytmp: Vec<f64>,
    /// Candidate state at the end of the trial step.
    ynew: Vec<f64>,
    /// Local error estimate `y5 − y4`.
    err: Vec<f64>,
    /// Whether `k[0]` holds `f(t, y)` of the current step start.
    k1_valid: bool,
}

impl Work {
    fn new(n: usize) -> Self {
        Work {
            k: std::array::from_fn(|_| vec![0.0; n]),
            ytmp: vec![0.0; n],
            ynew: vec![0.0; n],
            err: vec![0.0; n],
            k1_valid: false,
        }
    }
}

/// Outcome of one trial step's error estimate.
enum StepError {
    Finite(f64),
    /// First non-finite component index.
    NonFinite(usize),
}

/// One RKF45 step of size `h` from `(t, y)`: fills `w.ynew` and `w.err` and
/// returns the error norm.
fn rk_step<S: OdeSystem>(
    sys: &mut S,
    t: f64,
    y: &[f64],
    h: f64,
    opts: &Options,
    w: &mut Work,
    stats: &mut IntegratorStats,
) -> StepError {
    let n = y.len();
    if !w.k1_valid {
        sys.rhs(t, y, &mut w.k[0]);
        stats.rhs_evaluations += 1;
        w.k1_valid = true;
    }
    let [k1, k2, k3, k4, k5, k6] = &mut w.k;
    // Stage sums as zipped iterators over equal-length slices: no bounds
    // checks, so the loops vectorise (this is most of a step's own work).
    let yt = &mut w.ytmp[..n];
    for (o, (yi, a)) in yt.iter_mut().zip(y.iter().zip(k1.iter())) {
        *o = yi + h * A21 * a;
    }
    sys.rhs(t + C2 * h, yt, k2);
    for (o, (yi, (a, b))) in yt.iter_mut().zip(y.iter().zip(k1.iter().zip(k2.iter()))) {
        *o = yi + h * (A31 * a + A32 * b);
    }
    sys.rhs(t + C3 * h, yt, k3);
    for (o, (yi, (a, (b, c)))) in yt
        .iter_mut()
        .zip(y.iter().zip(k1.iter().zip(k2.iter().zip(k3.iter()))))
    {
        *o = yi + h * (A41 * a + A42 * b + A43 * c);
    }
    sys.rhs(t + C4 * h, yt, k4);
    for (o, (yi, (a, (b, (c, d))))) in yt.iter_mut().zip(
        y.iter()
            .zip(k1.iter().zip(k2.iter().zip(k3.iter().zip(k4.iter())))),
    ) {
        *o = yi + h * (A51 * a + A52 * b + A53 * c + A54 * d);
    }
    sys.rhs(t + C5 * h, yt, k5);
    for (o, (yi, (a, (b, (c, (d, e)))))) in yt.iter_mut().zip(
        y.iter().zip(
            k1.iter()
                .zip(k2.iter().zip(k3.iter().zip(k4.iter().zip(k5.iter())))),
        ),
    ) {
        *o = yi + h * (A61 * a + A62 * b + A63 * c + A64 * d + A65 * e);
    }
    sys.rhs(t + C6 * h, yt, k6);
    stats.rhs_evaluations += 5;

    // New state and error estimate first (vectorised), then the scaled norm.
    let (ynew, err) = (&mut w.ynew[..n], &mut w.err[..n]);
    let (k1, k3, k4, k5, k6) = (&k1[..n], &k3[..n], &k4[..n], &k5[..n], &k6[..n]);
    for i in 0..n {
        let d4 = B4[0] * k1[i] + B4[2] * k3[i] + B4[3] * k4[i] + B4[4] * k5[i];
        let d5 = B5[0] * k1[i] + B5[2] * k3[i] + B5[3] * k4[i] + B5[4] * k5[i] + B5[5] * k6[i];
        let y4 = y[i] + h * d4;
        let y5 = y[i] + h * d5;
        err[i] = y5 - y4;
        ynew[i] = if opts.local_extrapolation { y5 } else { y4 };
    }
    let mut max = 0.0f64;
    let mut sum = 0.0f64;
    for i in 0..n {
        let sc = opts.atol + opts.rtol * y[i].abs().max(ynew[i].abs());
        let r = err[i].abs() / sc;
        max = max.max(r);
        sum += r * r;
    }
    // A NaN anywhere makes `sum` NaN (`max` would skip it).
    if !sum.is_finite() {
        let i = (0..n)
            .find(|&i| {
                !(err[i].abs() / (opts.atol + opts.rtol * y[i].abs())).is_finite()
                    || !ynew[i].is_finite()
            })
            .unwrap_or(0);
        return StepError::NonFinite(i);
    }
    match opts.norm {
        ErrorNorm::Max => StepError::Finite(max),
        ErrorNorm::Rms => StepError::Finite(if n == 0 { 0.0 } else { (sum / n as f64).sqrt() }),
    }
}

/// Scaled norm used by the starting-step heuristic.
fn scaled_norm(v: &[f64], y: &[f64], opts: &Options) -> f64 {
    let mut max = 0.0f64;
    let mut sum = 0.0f64;
    for (vi, yi) in v.iter().zip(y) {
        let r = vi.abs() / (opts.atol + opts.rtol * yi.abs());
        max = max.max(r);
        sum += r * r;
    }
    match opts.norm {
        ErrorNorm::Max => max,
        ErrorNorm::Rms => {
            if v.is_empty() {
                0.0
            } else {
                (sum / v.len() as f64).sqrt()
            }
        }
    }
}

/// Hairer's starting step (HNW I, II.4), for a method of order 4.
/// Leaves `w.k[0] = f(t0, y0)` valid.
fn initial_step<S: OdeSystem>(
    sys: &mut S,
    t0: f64,
    y0: &[f64],
    opts: &Options,
    w: &mut Work,
    stats: &mut IntegratorStats,
) -> f64 {
    sys.rhs(t0, y0, &mut w.k[0]);
    stats.rhs_evaluations += 1;
    w.k1_valid = true;
    let d0 = scaled_norm(y0, y0, opts);
    let d1 = scaled_norm(&w.k[0], y0, opts);
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    let h0 = h0.min(opts.max_step);
    for ((yt, y), f) in w.ytmp.iter_mut().zip(y0).zip(&w.k[0]) {
        *yt = y + h0 * f;
    }
    sys.rhs(t0 + h0, &w.ytmp, &mut w.k[1]);
    stats.rhs_evaluations += 1;
    for ((e, f1), f0) in w.err.iter_mut().zip(&w.k[1]).zip(&w.k[0]) {
        *e = (f1 - f0) / h0;
    }
    let d2 = scaled_norm(&w.err, y0, opts);
    let dm = d1.max(d2);
    let h1 = if dm <= 1e-15 || dm.is_nan() {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / dm).powf(1.0 / 5.0)
    };
    let h = (100.0 * h0).min(h1);
    if h.is_finite() && h > 0.0 {
        h
    } else {
        1e-6
    }
}

#[inline]
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Integrates `sys` from `(t0, y0)` to `t_end`, reporting `output_times`
/// (sorted ascending; those outside `[t0, t_end]` are ignored) exactly to
/// `obs.output`, and every accepted step to `obs.step`.
///
/// Divergence and stops are not errors: they end in a [`Solution`] whose
/// [`Termination`] says why, holding the last good state.
pub fn integrate<S: OdeSystem, O: Observer>(
    sys: &mut S,
    t0: f64,
    y0: &[f64],
    t_end: f64,
    output_times: &[f64],
    opts: &Options,
    obs: &mut O,
) -> Result<Solution, IntegrateError> {
    opts.validate()?;
    let n = sys.len();
    if y0.len() != n {
        return Err(IntegrateError::DimensionMismatch {
            expected: n,
            got: y0.len(),
        });
    }
    if !(t0.is_finite() && t_end.is_finite() && t_end >= t0) {
        return Err(IntegrateError::InvalidSpan { t0, t_end });
    }
    if let Some(i) = y0.iter().position(|v| !v.is_finite()) {
        return Err(IntegrateError::NonFiniteInitialState { component: i });
    }

    // Output targets, ascending, deduplicated, within (t0, t_end]; t_end is
    // always a landing target.
    let mut targets: Vec<(f64, bool)> = Vec::new(); // (time, is requested output)
    let mut outs: Vec<f64> = output_times
        .iter()
        .copied()
        .filter(|t| t.is_finite() && *t >= t0 && *t <= t_end)
        .collect();
    outs.sort_by(f64::total_cmp);
    outs.dedup();
    for &t in &outs {
        if t > t0 {
            targets.push((t, true));
        }
    }
    if targets.last().is_none_or(|&(t, _)| t < t_end) && t_end > t0 {
        targets.push((t_end, false));
    }

    let mut stats = IntegratorStats::default();
    let mut w = Work::new(n);
    let mut t = t0;
    let mut y = y0.to_vec();

    if outs.first() == Some(&t0) {
        obs.output(t0, &y);
    }

    // Events: signs at the current step start (0 = unknown, i.e. at a root).
    let ne = if opts.locate_events {
        sys.n_events()
    } else {
        0
    };
    let mut g_old = vec![0.0; ne];
    let mut g_new = vec![0.0; ne];
    let mut g_trial = vec![0.0; ne];
    let mut signs = vec![0.0; ne];
    if ne > 0 {
        sys.events(t, &y, &mut g_old);
        for (s, g) in signs.iter_mut().zip(&g_old) {
            *s = sign(*g);
        }
    }

    let finish = |t: f64, y: Vec<f64>, stats: IntegratorStats, termination| {
        let mut stats = stats;
        if stats.smallest_step == f64::INFINITY {
            stats.smallest_step = 0.0;
        }
        Ok(Solution {
            t,
            y,
            stats,
            termination,
        })
    };
    stats.smallest_step = f64::INFINITY;
    let mut clipped_min = f64::INFINITY;
    let mut clipped_max = 0.0f64;

    if t_end == t0 {
        return finish(t, y, stats, Termination::Completed);
    }

    let mut h = match opts.initial_step {
        Some(h) => h,
        None => initial_step(sys, t, &y, opts, &mut w, &mut stats),
    };
    h = h.min(opts.max_step).min(t_end - t0);
    let mut attempts = 0usize;
    let mut target_idx = 0usize;
    let mut last_rejected = false;

    while target_idx < targets.len() {
        let (t_target, is_output) = targets[target_idx];
        if attempts >= opts.max_steps {
            let st = fix_minmax(stats, clipped_min, clipped_max);
            return finish(
                t,
                y,
                st,
                Termination::Diverged {
                    t,
                    component: None,
                    divergence: Divergence::StepBudget {
                        max_steps: opts.max_steps,
                    },
                },
            );
        }
        attempts += 1;

        // Land on the target when the step would reach it (or stop within
        // 0.1 % of it, which would leave a needlessly tiny step).
        let landing = t + h * (1.0 + 1e-3) >= t_target;
        let h_try = if landing { t_target - t } else { h };
        let res = rk_step(sys, t, &y, h_try, opts, &mut w, &mut stats);
        let err = match res {
            StepError::Finite(e) => e,
            // A trial step too long for a stiff system can overflow: reject
            // it like any other; only a NaN that persists down to the
            // smallest step is a divergence.
            StepError::NonFinite(i) => {
                stats.rejected_steps += 1;
                h = h_try * opts.fac_min;
                last_rejected = true;
                if h < opts.min_step {
                    let st = fix_minmax(stats, clipped_min, clipped_max);
                    return finish(
                        t,
                        y,
                        st,
                        Termination::Diverged {
                            t,
                            component: Some(i),
                            divergence: Divergence::NonFinite,
                        },
                    );
                }
                continue;
            }
        };

        let fac = if err == 0.0 {
            opts.fac_max
        } else {
            (opts.safety * err.powf(-0.2)).clamp(opts.fac_min, opts.fac_max)
        };

        if err > 1.0 {
            stats.rejected_steps += 1;
            h = h_try * fac.min(1.0);
            last_rejected = true;
            if h < opts.min_step {
                let st = fix_minmax(stats, clipped_min, clipped_max);
                let component = worst_component(&w.err, &y, &w.ynew, opts);
                return finish(
                    t,
                    y,
                    st,
                    Termination::Diverged {
                        t,
                        component,
                        divergence: Divergence::StepTooSmall {
                            h,
                            min_step: opts.min_step,
                        },
                    },
                );
            }
            continue;
        }

        // Accepted. Proposal for the next step.
        let grow = if last_rejected { fac.min(1.0) } else { fac };
        let mut h_next = (h_try * grow).min(opts.max_step);
        if landing && h_try < h {
            // A shortened step must not shrink the controller's proposal.
            h_next = h_next.max(h.min(opts.max_step));
        }
        last_rejected = false;
        let mut t_new = if landing { t_target } else { t + h_try };
        let mut h_taken = h_try;
        let mut shortened = landing && h_try < h;
        let mut event_hit: Option<usize> = None;

        // Events.
        if ne > 0 {
            sys.events(t_new, &w.ynew, &mut g_new);
            let crossed = |g: &[f64], s: &[f64]| g.iter().zip(s).any(|(g, s)| g * s < 0.0);
            if crossed(&g_new, &signs) {
                match locate_event(
                    sys,
                    t,
                    &y,
                    h_try,
                    &g_old,
                    &g_new,
                    &signs,
                    opts,
                    &mut w,
                    &mut stats,
                    &mut g_trial,
                ) {
                    Ok((tau, k)) => {
                        h_taken = tau;
                        // A located step onto the end of a full step is not
                        // a shortened step.
                        if tau < h_try {
                            t_new = t + tau;
                            shortened = true;
                        }
                        event_hit = Some(k);
                        sys.events(t_new, &w.ynew, &mut g_new);
                    }
                    Err(i) => {
                        let st = fix_minmax(stats, clipped_min, clipped_max);
                        return finish(
                            t,
                            y,
                            st,
                            Termination::Diverged {
                                t,
                                component: Some(i),
                                divergence: Divergence::NonFinite,
                            },
                        );
                    }
                }
            }
            for k in 0..ne {
                let s = sign(g_new[k]);
                if s != 0.0 {
                    signs[k] = s;
                }
            }
            if let Some(k) = event_hit {
                // Past the root by construction; make sure the new side is
                // recorded even if g lands on exactly 0.
                if g_new[k] == 0.0 {
                    signs[k] = -signs[k];
                }
            }
            g_old.copy_from_slice(&g_new);
        }

        // Commit the step.
        y.copy_from_slice(&w.ynew);
        w.k1_valid = false;
        t = t_new;
        stats.accepted_steps += 1;
        if shortened {
            clipped_min = clipped_min.min(h_taken);
            clipped_max = clipped_max.max(h_taken);
        } else {
            stats.smallest_step = stats.smallest_step.min(h_taken);
            stats.largest_step = stats.largest_step.max(h_taken);
        }
        h = h_next;

        if let Some(k) = event_hit {
            stats.events_located += 1;
            obs.event(t, &y, k);
        }
        let reached = landing && t == t_target;
        if reached && is_output {
            obs.output(t, &y);
        }
        if let Err(reason) = obs.step(t, &y) {
            let st = fix_minmax(stats, clipped_min, clipped_max);
            return finish(t, y, st, Termination::Stopped { t, reason });
        }
        if reached {
            target_idx += 1;
        }
        if h < opts.min_step {
            // The controller's proposal after an accepted step (at most a
            // 10 % shrink) fell below min_step.
            let st = fix_minmax(stats, clipped_min, clipped_max);
            let component = worst_component(&w.err, &y, &y, opts);
            return finish(
                t,
                y,
                st,
                Termination::Diverged {
                    t,
                    component,
                    divergence: Divergence::StepTooSmall {
                        h,
                        min_step: opts.min_step,
                    },
                },
            );
        }
    }
    let st = fix_minmax(stats, clipped_min, clipped_max);
    finish(t, y, st, Termination::Completed)
}

/// Falls back to the shortened steps' extremes when no controller-sized step
/// was accepted.
fn fix_minmax(mut stats: IntegratorStats, cmin: f64, cmax: f64) -> IntegratorStats {
    if stats.smallest_step == f64::INFINITY && cmin < f64::INFINITY {
        stats.smallest_step = cmin;
        stats.largest_step = cmax;
    }
    stats
}

/// Component with the largest scaled error of the last trial step.
fn worst_component(err: &[f64], y: &[f64], ynew: &[f64], opts: &Options) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for i in 0..err.len() {
        let sc = opts.atol + opts.rtol * y[i].abs().max(ynew[i].abs());
        let r = err[i].abs() / sc;
        if best.is_none_or(|(_, b)| r > b) {
            best = Some((i, r));
        }
    }
    best.map(|(i, _)| i)
}

/// Locates the earliest sign change of the event functions within the
/// accepted step `(t, y) → t + h` by Illinois regula falsi on real RKF45 steps
/// from `t`. Returns the step length `tau` onto the end of the final bracket
/// past the root and the event index; `w.ynew` then holds the state at
/// `t + tau`. `Err(component)` if a trial step became non-finite.
#[allow(clippy::too_many_arguments)]
fn locate_event<S: OdeSystem>(
    sys: &mut S,
    t: f64,
    y: &[f64],
    h: f64,
    g_start: &[f64],
    g_end: &[f64],
    signs: &[f64],
    opts: &Options,
    w: &mut Work,
    stats: &mut IntegratorStats,
    g_trial: &mut [f64],
) -> Result<(f64, usize), usize> {
    // The k1 stage of the step start is still valid (same t, y), so every
    // trial costs five evaluations.
    let n_ev = g_start.len();
    // Earliest crossing by linear interpolation picks the event to chase.
    let pick = |ga: &[f64], gb: &[f64], lo: f64, hi: f64| -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for k in 0..n_ev {
            if gb[k] * signs[k] < 0.0 {
                let denom = ga[k] - gb[k];
                let frac = if denom != 0.0 {
                    (ga[k] / denom).clamp(0.0, 1.0)
                } else {
                    0.5
                };
                let tc = lo + frac * (hi - lo);
                if best.is_none_or(|(_, b)| tc < b) {
                    best = Some((k, tc));
                }
            }
        }
        best
    };
    let (mut k, _) = pick(g_start, g_end, 0.0, h).expect("caller checked a crossing");
    // Bracket in step length: a on the old side (g_a), b past the root (g_b).
    let mut a = 0.0;
    let mut b = h;
    let mut ga = g_start[k];
    let mut gb = g_end[k];
    let mut g_at_a = g_start.to_vec();
    let mut side = 0i32;
    let tol = (1e-10 * h).max(8.0 * f64::EPSILON * t.abs().max(h));
    let mut iterations = 0;
    // `w.ynew` holds the state at `b` (on entry: the accepted full step).
    let mut ynew_at_b = true;
    loop {
        if b - a <= tol || iterations >= 100 {
            break;
        }
        iterations += 1;
        let mut c = if ga != gb {
            b - gb * (b - a) / (gb - ga)
        } else {
            0.5 * (a + b)
        };
        // Keep strictly inside; bisect when regula falsi stalls at an end.
        if !(c > a && c < b) {
            c = 0.5 * (a + b);
        }
        if let StepError::NonFinite(i) = rk_step(sys, t, y, c, opts, w, stats) {
            return Err(i);
        }
        sys.events(t + c, &w.ynew, g_trial);
        if let Some((k2, _)) = pick(&g_at_a, g_trial, a, c) {
            // Some event crossed before c: the earliest root lies in (a, c).
            b = c;
            ynew_at_b = true;
            if k2 != k {
                k = k2;
                ga = g_at_a[k];
                gb = g_trial[k];
                side = 0;
            } else {
                gb = g_trial[k];
                // Illinois: the same end retained twice, halve its value.
                if side == -1 {
                    ga *= 0.5;
                }
                side = -1;
            }
        } else {
            // c is on the old side of every event.
            a = c;
            ynew_at_b = false;
            ga = g_trial[k];
            g_at_a.copy_from_slice(g_trial);
            if side == 1 {
                gb *= 0.5;
            }
            side = 1;
        }
    }
    // The step onto b (past the root), so the kink lies on its end.
    if !ynew_at_b {
        if let StepError::NonFinite(i) = rk_step(sys, t, y, b, opts, w, stats) {
            return Err(i);
        }
    }
    Ok((b, k))
}
