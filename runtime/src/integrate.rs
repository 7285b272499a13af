//! Explicit Runge–Kutta pairs with automatic step-size control — RKF45
//! (the default), Dormand–Prince 5(4) and DOP853 — exact output times or
//! dense output, and location of kinks (event functions changing sign).
//!
//! This module owns the time integration of a first-order system
//! `y' = f(t, y)`; it knows nothing of tethers. [`crate::simulate`] wraps a
//! [`crate::Model`] as an [`OdeSystem`] and feeds the accepted steps to the
//! energy audit through an [`Observer`].
//!
//! # Methods
//! Selected by [`Options::method`]; all share the controller, error norm,
//! output-time and event machinery below.
//!
//! * [`Method::Rkf45`]: Fehlberg's six-stage pair. The 4th-order solution is
//!   propagated (classic RKF45, as the paper uses it); the 5th-order one only
//!   serves to estimate the local error `e = y5 − y4`. With
//!   [`Options::local_extrapolation`] the 5th-order solution is propagated
//!   instead (same cost, same estimate). 6 evaluations per step, no
//!   continuous extension of its own (dense output uses cubic Hermite
//!   interpolation between the step ends, 3rd order).
//! * [`Method::Dopri5`]: Dormand–Prince 5(4), seven stages with FSAL (the
//!   last stage is `f` at the new point and becomes the next step's first),
//!   so 6 evaluations per step. The 5th-order solution is propagated, the
//!   embedded 4th-order one gives `e`; 4th-order continuous extension
//!   (Hairer's `CONTD5`).
//! * [`Method::Dop853`]: Hairer's DOP853, order 8 in 12 stages plus `f` at the
//!   new point (FSAL). The error norm combines the 5th- and 3rd-order
//!   estimates as `err = ‖e5‖² / sqrt(‖e5‖² + 0.01·‖e3‖²)`; 7th-order
//!   continuous extension with 3 more evaluations per step (only when dense
//!   output is on).
//!
//! `local_extrapolation` only affects RKF45.
//!
//! # Error control
//! Per component, `sc_i = atol + rtol·max(|y_i(n)|, |y_i(n+1)|)`. The error
//! norm is `max_i |e_i| / sc_i` ([`ErrorNorm::Max`], the default: every
//! component meets its tolerance) or `sqrt(mean_i (e_i/sc_i)²)`
//! ([`ErrorNorm::Rms`]). A step is accepted when the norm is ≤ 1. The next
//! step is `h·min(fac_max, max(fac_min, safety·err^(−1/q)))` with `q = 5` for
//! RKF45 and Dormand–Prince and `q = 8` for DOP853; right after a rejection
//! the factor is capped at 1 (no growth).
//!
//! DOP853 adds a round-off floor `h·ν_i` to each `sc_i`: `ν_i` is the noise
//! that rounding the stage inputs puts into its error estimate, measured
//! every 64 steps by 4 evaluations of `f` at ulp-perturbed states
//! (`Roundoff`). Its error weights are ~37× RKF45's, so without the floor
//! it shrank the step to chase round-off wherever a tolerance was below
//! that noise (stiff elements far from the origin, velocity components near
//! zero).
//!
//! # Output times and events
//! By default a step that would pass the next output time is shortened to
//! land on it exactly (the time is set to the output time, not to `t + h`);
//! the step the controller had proposed is kept for the step after, so
//! output density does not slow the integration down. With
//! [`Options::dense_output`] only `t_end` is landed on: the other output
//! times are interpolated with the method's continuous extension
//! ([`Interpolant`], also handed to [`Observer::dense`] after every step).
//!
//! After each accepted step the event functions `g_k(t, y)` are compared with
//! their signs at the start of the step. If some changed sign, the earliest
//! crossing `t*` is found on the step's cubic Hermite interpolant, then
//! confirmed on *real* steps of the method from `t_n` (so the located state
//! is the integrator's own solution, not an interpolant): one at the
//! interpolated root and a Newton correction, usually, or Illinois regula
//! falsi when those do not land within `1e-10·h` past the root. The accepted
//! step is replaced by the step from `t_n` onto that point just past the root.
//! A trial step that the controller would reject and that crossed a root is
//! located the same way first: the error usually came from the kink, the part
//! before it is smooth, and the step onto the kink is kept if its own error
//! passes (without this, each kink cost one or two rejected steps). Why
//! `1e-10·h` is ample, and when stepping across is as good: `docs/kinks.md`. The kink then
//! lies on a step boundary and the next step starts on the new side; the
//! signs are recorded there, so the integration can never loop at a root.

use std::fmt;

/// The Runge–Kutta pair (the spec's `solver.method`).
pub use tros_spec::Method;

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
    /// With [`Options::dense_output`], after every accepted step (before
    /// `output` and `step`): the step's continuous extension.
    fn dense(&mut self, _interp: &Interpolant) {}
}

/// The continuous extension of one accepted step `t_start → t_end`:
/// `y(t_start + s·h) = y0 + s·(F0 + (1−s)·(F1 + s·(F2 + (1−s)·(F3 + …))))`,
/// with 3 rows `F` (cubic Hermite, RKF45), 4 (Dormand–Prince, 4th order) or
/// 7 (DOP853, 7th order).
#[derive(Debug, Clone, PartialEq)]
pub struct Interpolant {
    t0: f64,
    h: f64,
    y0: Vec<f64>,
    /// Row-major, `rows × n`.
    f: Vec<f64>,
    rows: usize,
}

impl Interpolant {
    fn new(n: usize, rows: usize) -> Self {
        Interpolant {
            t0: 0.0,
            h: 0.0,
            y0: vec![0.0; n],
            f: vec![0.0; rows * n],
            rows,
        }
    }
    /// Start of the step.
    pub fn t_start(&self) -> f64 {
        self.t0
    }
    /// End of the step.
    pub fn t_end(&self) -> f64 {
        self.t0 + self.h
    }
    /// Writes the interpolated state at `t` into `out` (meant for `t` within
    /// the step; outside it is an extrapolation).
    pub fn eval(&self, t: f64, out: &mut [f64]) {
        let n = self.y0.len();
        let s = if self.h != 0.0 {
            (t - self.t0) / self.h
        } else {
            0.0
        };
        let s1 = 1.0 - s;
        let row = |j: usize| &self.f[j * n..(j + 1) * n];
        out[..n].copy_from_slice(row(self.rows - 1));
        for j in (0..self.rows - 1).rev() {
            let fac = if j % 2 == 0 { s1 } else { s };
            for (o, fj) in out.iter_mut().zip(row(j)) {
                *o = fj + fac * *o;
            }
        }
        for (o, y) in out.iter_mut().zip(&self.y0) {
            *o = y + s * *o;
        }
    }
    /// The first three rows: cubic Hermite from the step ends' states and
    /// derivatives `f0`, `f1`.
    fn set_hermite(&mut self, t0: f64, h: f64, y0: &[f64], y1: &[f64], f0: &[f64], f1: &[f64]) {
        let n = y0.len();
        self.t0 = t0;
        self.h = h;
        self.y0.copy_from_slice(y0);
        let (r0, rest) = self.f.split_at_mut(n);
        let (r1, rest) = rest.split_at_mut(n);
        let r2 = &mut rest[..n];
        for i in 0..n {
            let d = y1[i] - y0[i];
            r0[i] = d;
            r1[i] = h * f0[i] - d;
            r2[i] = 2.0 * d - h * (f0[i] + f1[i]);
        }
    }
    /// Row `j` as `h·Σ d·k` over the stages.
    fn set_row(&mut self, j: usize, k1: &[f64], ks: &[Vec<f64>], d: &[f64]) {
        let n = self.y0.len();
        let h = self.h;
        combine_h(&mut self.f[j * n..(j + 1) * n], h, k1, ks, d);
    }
}

/// An observer that does nothing.
pub struct NoObserver;
impl Observer for NoObserver {}

/// How the per-component scaled errors are combined (the spec's
/// `solver.error_norm`).
pub use tros_spec::ErrorNorm;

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
    /// The Runge–Kutta pair ([`Method::Rkf45`] by default).
    pub method: Method,
    /// Interpolate the requested output times with the method's continuous
    /// extension instead of shortening steps to land on them (`t_end` is
    /// still landed on). RKF45 has none of its own: it uses cubic Hermite
    /// interpolation (3rd order) between the step ends. Default false.
    pub dense_output: bool,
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
            method: Method::Rkf45,
            dense_output: false,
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
    /// RKF45's stages; `k[0]` is the first stage `f(t, y)` of every method.
    k: [Vec<f64>; 6],
    /// Stages 2, 3, … of Dormand–Prince and DOP853 (empty for RKF45).
    ks: Vec<Vec<f64>>,
    ytmp: Vec<f64>,
    /// Candidate state at the end of the trial step.
    ynew: Vec<f64>,
    /// Local error estimate (`y5 − y4`; DOP853: its 5th-order estimate).
    err: Vec<f64>,
    /// DOP853's 3rd-order error estimate.
    err3: Vec<f64>,
    /// Whether `k[0]` holds `f(t, y)` of the current step start.
    k1_valid: bool,
    /// DOP853's round-off floor ([`measure_roundoff`]).
    roundoff: Roundoff,
}

/// DOP853's estimate of the round-off in its own error estimate.
///
/// Rounding the stage inputs `y + h·Σ a·k` to doubles (relative error up to
/// 2⁻⁵³ of each component) perturbs every stage derivative by some `δk_i`,
/// and the error estimate `h·Σ E5_j k_j` carries `h·‖E5‖₂·δk_i` of noise
/// that no step size removes (it shrinks only like `h`, not `h⁸`). DOP853's
/// weights are large (‖E5‖₂ = 2.18, ‖b‖₂ = 7.56; RKF45's `b5 − b4`: 0.059),
/// so where a tolerance is below that level — a stiff element between nodes
/// far from the origin, a velocity component near zero with a tiny atol —
/// the controller chased noise: 5× smaller steps than RKF45 on the tethered
/// satellite, 4.3× the steps for a tenfold tolerance on falling-5kg. The
/// floor `h·ν_i` is added to the component's scale (`sc_i = atol +
/// rtol·max(|y|,|ynew|) + h·ν_i`), so errors at round-off level no longer
/// shrink the step; accuracy below that level was not attainable anyway (the
/// step's own output carries `h·‖b‖₂·δk_i`).
struct Roundoff {
    /// `ν_i = ‖E5‖₂·δk_i`, per component (empty unless DOP853).
    floor: Vec<f64>,
    /// Mean square probe response of the previous measurement.
    prev_sq: Vec<f64>,
    probe_y: Vec<f64>,
    probe_f: Vec<f64>,
    /// Probes so far (seeds the sign pattern; runs are reproducible).
    probes: u64,
    /// Accepted steps since the last measurement.
    since: usize,
}

/// Random-sign probes per round-off measurement, and accepted steps between
/// measurements (4 evaluations per 64 steps of 13: 0.5 % more).
const ROUNDOFF_PROBES: usize = 4;
const ROUNDOFF_INTERVAL: usize = 64;

impl Work {
    fn new(n: usize, method: Method) -> Self {
        let extra = match method {
            Method::Rkf45 => 0,
            Method::Dopri5 => 6,
            Method::Dop853 => 15,
        };
        Work {
            k: std::array::from_fn(|_| vec![0.0; n]),
            ks: (0..extra).map(|_| vec![0.0; n]).collect(),
            ytmp: vec![0.0; n],
            ynew: vec![0.0; n],
            err: vec![0.0; n],
            err3: vec![0.0; if method == Method::Dop853 { n } else { 0 }],
            k1_valid: false,
            roundoff: {
                let m = if method == Method::Dop853 { n } else { 0 };
                Roundoff {
                    floor: vec![0.0; m],
                    prev_sq: vec![0.0; m],
                    probe_y: vec![0.0; m],
                    probe_f: vec![0.0; m],
                    probes: 0,
                    since: 0,
                }
            },
        }
    }
}

/// Order used by the step-size controller and the starting step: the
/// exponent is `1/q`.
fn controller_order(method: Method) -> f64 {
    match method {
        Method::Rkf45 | Method::Dopri5 => 5.0,
        Method::Dop853 => 8.0,
    }
}

// Dormand–Prince 5(4) (HNW I, Table II.5.2). Row i holds a_{i+2, 1..=i+1}.
const DP5_C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const DP5_A: [&[f64]; 6] = [
    &[1.0 / 5.0],
    &[3.0 / 40.0, 9.0 / 40.0],
    &[44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0],
    &[
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
    ],
    &[
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
    ],
    // 5th-order weights b (stage 7 is f at the new point: FSAL).
    &[
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// `b5 − b4` over the seven stages.
const DP5_E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];
/// Coefficients of the 4th-order continuous extension (Hairer's `CONTD5`).
const DP5_D: [f64; 7] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

// DOP853 (Hairer, Nørsett & Wanner; the coefficients of `dop853.f`).
// Stages 1–12 make the step, stage 13 is f at the new point (FSAL), stages
// 14–16 only serve the dense output. Row i holds a_{i+2, 1..=i+1}.
#[allow(clippy::excessive_precision)] // the published digits
const DOP853_C: [f64; 16] = [
    0.0,
    0.526001519587677318785587544488e-01,
    0.789002279381515978178381316732e-01,
    0.118350341907227396726757197510,
    0.281649658092772603273242802490,
    0.333333333333333333333333333333,
    0.25,
    0.307692307692307692307692307692,
    0.651282051282051282051282051282,
    0.6,
    0.857142857142857142857142857142,
    1.0,
    1.0,
    0.1,
    0.2,
    0.777777777777777777777777777778,
];
#[allow(clippy::excessive_precision)] // the published digits
const DOP853_A: [&[f64]; 15] = [
    &[5.26001519587677318785587544488e-2],
    &[
        1.97250569845378994544595329183e-2,
        5.91751709536136983633785987549e-2,
    ],
    &[
        2.95875854768068491816892993775e-2,
        0.0,
        8.87627564304205475450678981324e-2,
    ],
    &[
        2.41365134159266685502369798665e-1,
        0.0,
        -8.84549479328286085344864962717e-1,
        9.24834003261792003115737966543e-1,
    ],
    &[
        3.7037037037037037037037037037e-2,
        0.0,
        0.0,
        1.70828608729473871279604482173e-1,
        1.25467687566822425016691814123e-1,
    ],
    &[
        3.7109375e-2,
        0.0,
        0.0,
        1.70252211019544039314978060272e-1,
        6.02165389804559606850219397283e-2,
        -1.7578125e-2,
    ],
    &[
        3.70920001185047927108779319836e-2,
        0.0,
        0.0,
        1.70383925712239993810214054705e-1,
        1.07262030446373284651809199168e-1,
        -1.53194377486244017527936158236e-2,
        8.27378916381402288758473766002e-3,
    ],
    &[
        6.24110958716075717114429577812e-1,
        0.0,
        0.0,
        -3.36089262944694129406857109825,
        -8.68219346841726006818189891453e-1,
        2.75920996994467083049415600797e1,
        2.01540675504778934086186788979e1,
        -4.34898841810699588477366255144e1,
    ],
    &[
        4.77662536438264365890433908527e-1,
        0.0,
        0.0,
        -2.48811461997166764192642586468,
        -5.90290826836842996371446475743e-1,
        2.12300514481811942347288949897e1,
        1.52792336328824235832596922938e1,
        -3.32882109689848629194453265587e1,
        -2.03312017085086261358222928593e-2,
    ],
    &[
        -9.3714243008598732571704021658e-1,
        0.0,
        0.0,
        5.18637242884406370830023853209,
        1.09143734899672957818500254654,
        -8.14978701074692612513997267357,
        -1.85200656599969598641566180701e1,
        2.27394870993505042818970056734e1,
        2.49360555267965238987089396762,
        -3.0467644718982195003823669022,
    ],
    &[
        2.27331014751653820792359768449,
        0.0,
        0.0,
        -1.05344954667372501984066689879e1,
        -2.00087205822486249909675718444,
        -1.79589318631187989172765950534e1,
        2.79488845294199600508499808837e1,
        -2.85899827713502369474065508674,
        -8.87285693353062954433549289258,
        1.23605671757943030647266201528e1,
        6.43392746015763530355970484046e-1,
    ],
    // 8th-order weights b (stage 13 is f at the new point).
    &[
        5.42937341165687622380535766363e-2,
        0.0,
        0.0,
        0.0,
        0.0,
        4.45031289275240888144113950566,
        1.89151789931450038304281599044,
        -5.8012039600105847814672114227,
        3.1116436695781989440891606237e-1,
        -1.52160949662516078556178806805e-1,
        2.01365400804030348374776537501e-1,
        4.47106157277725905176885569043e-2,
    ],
    &[
        5.61675022830479523392909219681e-2,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        2.53500210216624811088794765333e-1,
        -2.46239037470802489917441475441e-1,
        -1.24191423263816360469010140626e-1,
        1.5329179827876569731206322685e-1,
        8.20105229563468988491666602057e-3,
        7.56789766054569976138603589584e-3,
        -8.298e-3,
    ],
    &[
        3.18346481635021405060768473261e-2,
        0.0,
        0.0,
        0.0,
        0.0,
        2.83009096723667755288322961402e-2,
        5.35419883074385676223797384372e-2,
        -5.49237485713909884646569340306e-2,
        0.0,
        0.0,
        -1.08347328697249322858509316994e-4,
        3.82571090835658412954920192323e-4,
        -3.40465008687404560802977114492e-4,
        1.41312443674632500278074618366e-1,
    ],
    &[
        -4.28896301583791923408573538692e-1,
        0.0,
        0.0,
        0.0,
        0.0,
        -4.69762141536116384314449447206,
        7.68342119606259904184240953878,
        4.06898981839711007970213554331,
        3.56727187455281109270669543021e-1,
        0.0,
        0.0,
        0.0,
        -1.39902416515901462129418009734e-3,
        2.9475147891527723389556272149,
        -9.15095847217987001081870187138,
    ],
];
/// 5th-order error weights over stages 1–12.
#[allow(clippy::excessive_precision)] // the published digits
const DOP853_E5: [f64; 12] = [
    0.1312004499419488073250102996e-1,
    0.0,
    0.0,
    0.0,
    0.0,
    -0.1225156446376204440720569753e1,
    -0.4957589496572501915214079952,
    0.1664377182454986536961530415e1,
    -0.3503288487499736816886487290,
    0.3341791187130174790297318841,
    0.8192320648511571246570742613e-1,
    -0.2235530786388629525884427845e-1,
];
/// 3rd-order error weights are `b − bhh` with these `bhh` (stages 1, 9, 12).
#[allow(clippy::excessive_precision)] // the published digits
const DOP853_BHH: [f64; 3] = [
    0.244094488188976377952755905512,
    0.733846688281611857341361741547,
    0.220588235294117647058823529412e-1,
];
/// Rows 4–7 of the 7th-order continuous extension over stages 1–16.
#[allow(clippy::excessive_precision)] // the published digits
const DOP853_D: [[f64; 16]; 4] = [
    [
        -0.84289382761090128651353491142e1,
        0.0,
        0.0,
        0.0,
        0.0,
        0.56671495351937776962531783590,
        -0.30689499459498916912797304727e1,
        0.23846676565120698287728149680e1,
        0.21170345824450282767155149946e1,
        -0.87139158377797299206789907490,
        0.22404374302607882758541771650e1,
        0.63157877876946881815570249290,
        -0.88990336451333310820698117400e-1,
        0.18148505520854727256656404962e2,
        -0.91946323924783554000451984436e1,
        -0.44360363875948939664310572000e1,
    ],
    [
        0.10427508642579134603413151009e2,
        0.0,
        0.0,
        0.0,
        0.0,
        0.24228349177525818288430175319e3,
        0.16520045171727028198505394887e3,
        -0.37454675472269020279518312152e3,
        -0.22113666853125306036270938578e2,
        0.77334326684722638389603898808e1,
        -0.30674084731089398182061213626e2,
        -0.93321305264302278729567221706e1,
        0.15697238121770843886131091075e2,
        -0.31139403219565177677282850411e2,
        -0.93529243588444783865713862664e1,
        0.35816841486394083752465898540e2,
    ],
    [
        0.19985053242002433820987653617e2,
        0.0,
        0.0,
        0.0,
        0.0,
        -0.38703730874935176555105901742e3,
        -0.18917813819516756882830838328e3,
        0.52780815920542364900561016686e3,
        -0.11573902539959630126141871134e2,
        0.68812326946963000169666922661e1,
        -0.10006050966910838403183860980e1,
        0.77771377980534432092869265740,
        -0.27782057523535084065932004339e1,
        -0.60196695231264120758267380846e2,
        0.84320405506677161018159903784e2,
        0.11992291136182789328035130030e2,
    ],
    [
        -0.25693933462703749003312586129e2,
        0.0,
        0.0,
        0.0,
        0.0,
        -0.15418974869023643374053993627e3,
        -0.23152937917604549567536039109e3,
        0.35763911791061412378285349910e3,
        0.93405324183624310003907691704e2,
        -0.37458323136451633156875139351e2,
        0.10409964950896230045147246184e3,
        0.29840293426660503123344363579e2,
        -0.43533456590011143754432175058e2,
        0.96324553959188282948394950600e2,
        -0.39177261675615439165231486172e2,
        -0.14972683625798562581422125276e3,
    ],
];

/// How a stage sum `s_i = a₀ k₁ᵢ + Σ_j a_j k_jᵢ` is finished.
#[derive(Clone, Copy)]
enum Sum {
    /// `y_i + h·s_i`: a stage input or the new state.
    Advance(f64),
    /// `s_i·h`: an error estimate or a dense-output row.
    Scaled(f64),
}

/// `out = fin(Σ_j a_j·k_j)` over the first stage `k1` and the stages `ks`
/// (`a[0]` weights `k1`, `a[j]` weights `ks[j − 1]`, zero weights skipped):
/// one vectorised pass per weight, the finishing `y + h·s` or `s·h` fused
/// into the last one (the same operations in the same order as a separate
/// pass, so bit-identical, with one pass over `out` fewer).
fn stage_sum(out: &mut [f64], y: &[f64], k1: &[f64], ks: &[Vec<f64>], a: &[f64], fin: Sum) {
    let n = out.len();
    let (k1, y) = (&k1[..n], &y[..n]);
    let last = a[1..].iter().zip(ks).rposition(|(aj, _)| *aj != 0.0);
    let finish = |o: &mut f64, s: f64, yi: f64| {
        *o = match fin {
            Sum::Advance(h) => yi + h * s,
            Sum::Scaled(h) => s * h,
        }
    };
    let a0 = a[0];
    match last {
        None => {
            for ((o, k), yi) in out.iter_mut().zip(k1).zip(y) {
                finish(o, a0 * k, *yi);
            }
        }
        Some(last) => {
            for (o, k) in out.iter_mut().zip(k1) {
                *o = a0 * k;
            }
            for (aj, kj) in a[1..last + 1].iter().zip(ks) {
                if *aj != 0.0 {
                    for (o, k) in out.iter_mut().zip(&kj[..n]) {
                        *o += aj * k;
                    }
                }
            }
            let (aj, kj) = (a[last + 1], &ks[last][..n]);
            for ((o, k), yi) in out.iter_mut().zip(kj).zip(y) {
                let s = *o + aj * k;
                finish(o, s, *yi);
            }
        }
    }
}

/// `out = h·Σ_j a_j·k_j`.
fn combine_h(out: &mut [f64], h: f64, k1: &[f64], ks: &[Vec<f64>], a: &[f64]) {
    // `y` is not read for Sum::Scaled (k1 stands in for it).
    stage_sum(out, k1, k1, ks, a, Sum::Scaled(h));
}

/// `out = y + h·(a₀ k₁ + Σ a_j k_j)`: a stage input or the new state.
fn advance(out: &mut [f64], y: &[f64], h: f64, k1: &[f64], ks: &[Vec<f64>], a: &[f64]) {
    stage_sum(out, y, k1, ks, a, Sum::Advance(h));
}

/// Evaluates the explicit stages `2..=a.len() + 1` of a tableau into `ks`:
/// stage `s` at `t + c[s−1]·h`, from `y + h·Σ a·k`.
#[allow(clippy::too_many_arguments)]
fn run_stages<S: OdeSystem>(
    sys: &mut S,
    t: f64,
    y: &[f64],
    h: f64,
    c: &[f64],
    a: &[&[f64]],
    first: usize,
    w: &mut Work,
    stats: &mut IntegratorStats,
) {
    let n = y.len();
    for (i, row) in a.iter().enumerate().skip(first) {
        let (done, rest) = w.ks.split_at_mut(i);
        let yt = &mut w.ytmp[..n];
        advance(yt, y, h, &w.k[0], done, row);
        sys.rhs(t + c[i + 1] * h, yt, &mut rest[0]);
        stats.rhs_evaluations += 1;
    }
}

/// One trial step of the selected method: fills `w.ynew` and `w.err` and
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
    match opts.method {
        Method::Rkf45 => rkf45_step(sys, t, y, h, opts, w, stats),
        Method::Dopri5 => dopri5_step(sys, t, y, h, opts, w, stats),
        Method::Dop853 => dop853_step(sys, t, y, h, opts, w, stats),
    }
}

fn ensure_k1<S: OdeSystem>(
    sys: &mut S,
    t: f64,
    y: &[f64],
    w: &mut Work,
    stats: &mut IntegratorStats,
) {
    if !w.k1_valid {
        sys.rhs(t, y, &mut w.k[0]);
        stats.rhs_evaluations += 1;
        w.k1_valid = true;
    }
}

/// One Dormand–Prince step; stage 7 (`w.ks[5]`) is `f(t + h, ynew)`.
fn dopri5_step<S: OdeSystem>(
    sys: &mut S,
    t: f64,
    y: &[f64],
    h: f64,
    opts: &Options,
    w: &mut Work,
    stats: &mut IntegratorStats,
) -> StepError {
    let n = y.len();
    ensure_k1(sys, t, y, w, stats);
    // Stages 2–7; the last one is taken at ynew = y + h·Σ b·k.
    run_stages(sys, t, y, h, &DP5_C, &DP5_A[..5], 0, w, stats);
    {
        let ynew = &mut w.ynew[..n];
        advance(ynew, y, h, &w.k[0], &w.ks, DP5_A[5]);
        sys.rhs(t + h, ynew, &mut w.ks[5]);
        stats.rhs_evaluations += 1;
    }
    combine_h(&mut w.err[..n], h, &w.k[0], &w.ks, &DP5_E);
    scaled_error(y, &w.ynew[..n], &w.err[..n], opts)
}

/// One DOP853 step (stages 1–12; `f(t + h, ynew)` is left to the caller).
fn dop853_step<S: OdeSystem>(
    sys: &mut S,
    t: f64,
    y: &[f64],
    h: f64,
    opts: &Options,
    w: &mut Work,
    stats: &mut IntegratorStats,
) -> StepError {
    let n = y.len();
    ensure_k1(sys, t, y, w, stats);
    run_stages(sys, t, y, h, &DOP853_C, &DOP853_A[..11], 0, w, stats);
    let b = DOP853_A[11];
    let ynew = &mut w.ynew[..n];
    advance(ynew, y, h, &w.k[0], &w.ks, b);
    combine_h(&mut w.err[..n], h, &w.k[0], &w.ks, &DOP853_E5);
    // b − bhh: the 3rd-order estimate.
    let mut e3 = [0.0; 12];
    e3.copy_from_slice(b);
    e3[0] -= DOP853_BHH[0];
    e3[8] -= DOP853_BHH[1];
    e3[11] -= DOP853_BHH[2];
    combine_h(&mut w.err3[..n], h, &w.k[0], &w.ks, &e3);
    // Hairer's combination: err = e5² / sqrt(e5² + 0.01·e3²) in the norm,
    // with the round-off floor h·ν_i in each component's scale.
    let ynew = &w.ynew[..n];
    let (e5, e3) = (&w.err[..n], &w.err3[..n]);
    let floor = &w.roundoff.floor[..n];
    // Lane-wise maxima and sums (4 lanes: the divisions vectorise).
    let (mut max5, mut max3, mut sum5, mut sum3) =
        ([0.0f64; 4], [0.0f64; 4], [0.0f64; 4], [0.0f64; 4]);
    let mut i = 0;
    while i < n {
        let m = 4.min(n - i);
        for l in 0..m {
            let j = i + l;
            let sc = opts.atol + opts.rtol * y[j].abs().max(ynew[j].abs()) + h * floor[j];
            let (r5, r3) = (e5[j].abs() / sc, e3[j].abs() / sc);
            max5[l] = max5[l].max(r5);
            max3[l] = max3[l].max(r3);
            sum5[l] += r5 * r5;
            sum3[l] += r3 * r3;
        }
        i += m;
    }
    let fold_max = |v: [f64; 4]| v[0].max(v[1]).max(v[2].max(v[3]));
    let (max5, max3) = (fold_max(max5), fold_max(max3));
    let (sum5, sum3) = (
        (sum5[0] + sum5[1]) + (sum5[2] + sum5[3]),
        (sum3[0] + sum3[1]) + (sum3[2] + sum3[3]),
    );
    if !(sum5 + sum3).is_finite() {
        let i = (0..n)
            .find(|&i| !(e5[i].is_finite() && e3[i].is_finite() && ynew[i].is_finite()))
            .unwrap_or(0);
        return StepError::NonFinite(i);
    }
    let (n5, n3) = match opts.norm {
        ErrorNorm::Max => (max5, max3),
        ErrorNorm::Rms if n > 0 => ((sum5 / n as f64).sqrt(), (sum3 / n as f64).sqrt()),
        ErrorNorm::Rms => (0.0, 0.0),
    };
    let den = n5 * n5 + 0.01 * n3 * n3;
    StepError::Finite(if den > 0.0 { n5 * n5 / den.sqrt() } else { 0.0 })
}

/// Measures DOP853's round-off floor `ν` ([`Roundoff`]) at `(t, y)`, where
/// `w.k[0] = f(t, y)` must be valid: `f` at `y` with every component moved
/// by one relative machine epsilon (`±ε·|y_j|`, pseudo-random signs) differs
/// from `f(t, y)` by about 5× what the rounding of a stage input (uniform
/// within half an ulp) does. The mean square over the probes of this and the
/// previous measurement (so a component whose couplings cancel for some sign
/// pattern is not left at 0) gives `δk_i`; `ν_i = ‖E5‖₂·δk_i`.
fn measure_roundoff<S: OdeSystem>(
    sys: &mut S,
    t: f64,
    y: &[f64],
    w: &mut Work,
    stats: &mut IntegratorStats,
) {
    let n = y.len();
    let ro = &mut w.roundoff;
    if ro.floor.len() != n {
        return;
    }
    let first = ro.probes == 0;
    let mut sq = vec![0.0; n];
    for _ in 0..ROUNDOFF_PROBES {
        ro.probes += 1;
        for (j, (p, v)) in ro.probe_y.iter_mut().zip(y).enumerate() {
            // Fibonacci hashing of (component, probe): the top bit is the sign.
            let key = (j as u64) ^ ro.probes.wrapping_mul(0xD1B5_4A32_D192_ED03);
            let up = key.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 63 == 0;
            let d = f64::EPSILON * v.abs();
            *p = if up { v + d } else { v - d };
        }
        sys.rhs(t, &ro.probe_y, &mut ro.probe_f);
        stats.rhs_evaluations += 1;
        for ((s, f), k) in sq.iter_mut().zip(&ro.probe_f).zip(&w.k[0]) {
            let d = f - k;
            if d.is_finite() {
                *s += d * d;
            }
        }
    }
    let e5_norm = DOP853_E5.iter().map(|e| e * e).sum::<f64>().sqrt();
    for ((fl, prev), s) in ro.floor.iter_mut().zip(ro.prev_sq.iter_mut()).zip(&sq) {
        let cur = s / ROUNDOFF_PROBES as f64;
        let mean = if first { cur } else { 0.5 * (cur + *prev) };
        *prev = cur;
        *fl = e5_norm * mean.sqrt();
    }
}

/// Scaled norm of the error estimate `err` of a step `y → ynew`
/// (`sc_i = atol + rtol·max(|y_i|, |ynew_i|)`).
fn scaled_error(y: &[f64], ynew: &[f64], err: &[f64], opts: &Options) -> StepError {
    let n = y.len();
    let (y, ynew, err) = (&y[..n], &ynew[..n], &err[..n]);
    let (atol, rtol) = (opts.atol, opts.rtol);
    // Four independent lanes, so the divisions and maxima vectorise (the
    // serial `max`/`sum` chains did not: one scalar division per component
    // was 16 % of a falling-5kg run). The maximum is the same value in any
    // order; the sum (only the RMS norm uses it) differs at rounding level.
    const L: usize = 4;
    let (mut mx, mut sm) = ([0.0f64; L], [0.0f64; L]);
    let mut chunks = y
        .chunks_exact(L)
        .zip(ynew.chunks_exact(L))
        .zip(err.chunks_exact(L));
    for ((yc, nc), ec) in &mut chunks {
        for l in 0..L {
            let sc = atol + rtol * yc[l].abs().max(nc[l].abs());
            let r = ec[l].abs() / sc;
            mx[l] = mx[l].max(r);
            sm[l] += r * r;
        }
    }
    let tail = n - n % L;
    for (l, i) in (tail..n).enumerate() {
        let sc = atol + rtol * y[i].abs().max(ynew[i].abs());
        let r = err[i].abs() / sc;
        mx[l] = mx[l].max(r);
        sm[l] += r * r;
    }
    let max = mx[0].max(mx[1]).max(mx[2].max(mx[3]));
    let sum = (sm[0] + sm[1]) + (sm[2] + sm[3]);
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

/// Outcome of one trial step's error estimate.
enum StepError {
    Finite(f64),
    /// First non-finite component index.
    NonFinite(usize),
}

/// One RKF45 step of size `h` from `(t, y)`: fills `w.ynew` and `w.err` and
/// returns the error norm.
fn rkf45_step<S: OdeSystem>(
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
    scaled_error(y, ynew, err, opts)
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

/// Hairer's starting step (HNW I, II.4), for the method's controller order.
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
        (0.01 / dm).powf(1.0 / controller_order(opts.method))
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
        // With dense output only t_end is landed on; the other output times
        // are interpolated.
        if t > t0 && (!opts.dense_output || t == t_end) {
            targets.push((t, true));
        }
    }
    // Dense output: requested times strictly inside (t0, t_end).
    let dense_outs: Vec<f64> = if opts.dense_output {
        outs.iter()
            .copied()
            .filter(|&t| t > t0 && t < t_end)
            .collect()
    } else {
        Vec::new()
    };
    let mut dense_idx = 0usize;
    let mut interp = Interpolant::new(
        n,
        match opts.method {
            Method::Rkf45 => 3,
            Method::Dopri5 => 4,
            Method::Dop853 => 7,
        },
    );
    let mut y_dense = vec![0.0; n];
    if targets.last().is_none_or(|&(t, _)| t < t_end) && t_end > t0 {
        targets.push((t_end, false));
    }

    let mut stats = IntegratorStats::default();
    let mut w = Work::new(n, opts.method);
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
    let mut ev = EventWork::new(if ne > 0 { n } else { 0 }, ne);
    let crossed = |g: &[f64], s: &[f64]| g.iter().zip(s).any(|(g, s)| g * s < 0.0);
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
    let non_finite = |t: f64, i: usize| Termination::Diverged {
        t,
        component: Some(i),
        divergence: Divergence::NonFinite,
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
    if opts.method == Method::Dop853 {
        ensure_k1(sys, t, &y, &mut w, &mut stats);
        measure_roundoff(sys, t, &y, &mut w, &mut stats);
    }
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
                    return finish(t, y, st, non_finite(t, i));
                }
                continue;
            }
        };

        // A trial that crossed a kink is usually rejected because of it: the
        // part before the kink is smooth. Locate the kink on it and keep the
        // step onto the kink if that one's error passes.
        let mut located: Option<(f64, usize)> = None;
        if ne > 0 && err > 1.0 {
            sys.events(t + h_try, &w.ynew, &mut g_new);
            if crossed(&g_new, &signs) {
                if let Ok((tau, k, e)) = locate_event(
                    sys, t, &y, h_try, err, &g_old, &g_new, &signs, opts, &mut w, &mut stats,
                    &mut ev,
                ) {
                    if e <= 1.0 {
                        located = Some((tau, k));
                    }
                }
            }
        }

        let fac = if located.is_some() {
            // The error was the kink's: keep the step size.
            1.0
        } else if err == 0.0 {
            opts.fac_max
        } else {
            let expo = match opts.method {
                Method::Rkf45 | Method::Dopri5 => -0.2,
                Method::Dop853 => -0.125,
            };
            (opts.safety * err.powf(expo)).clamp(opts.fac_min, opts.fac_max)
        };

        if err > 1.0 && located.is_none() {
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
        let grow = if last_rejected && located.is_none() {
            fac.min(1.0)
        } else {
            fac
        };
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
            let hit = if let Some(hit) = located {
                Some(Ok(hit))
            } else {
                sys.events(t_new, &w.ynew, &mut g_new);
                crossed(&g_new, &signs).then(|| {
                    locate_event(
                        sys, t, &y, h_try, err, &g_old, &g_new, &signs, opts, &mut w, &mut stats,
                        &mut ev,
                    )
                    .map(|(tau, k, _)| (tau, k))
                })
            };
            match hit {
                None => {}
                Some(Ok((tau, k))) => {
                    h_taken = tau;
                    // A located step onto the end of a full step is not a
                    // shortened step.
                    if tau < h_try {
                        t_new = t + tau;
                        shortened = true;
                    }
                    event_hit = Some(k);
                    sys.events(t_new, &w.ynew, &mut g_new);
                }
                Some(Err(i)) => {
                    let st = fix_minmax(stats, clipped_min, clipped_max);
                    return finish(t, y, st, non_finite(t, i));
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

        // Commit the step. FSAL: f at the new point becomes the next step's
        // first stage (Dormand–Prince has it already, DOP853 evaluates it
        // here as Hairer's code does; RKF45 evaluates it at the next step
        // start, or here for its Hermite dense output).
        match opts.method {
            Method::Rkf45 => {
                if opts.dense_output {
                    sys.rhs(t_new, &w.ynew, &mut w.k[1]);
                    stats.rhs_evaluations += 1;
                    interp.set_hermite(t, h_taken, &y, &w.ynew, &w.k[0], &w.k[1]);
                    w.k.swap(0, 1);
                    w.k1_valid = true;
                } else {
                    w.k1_valid = false;
                }
            }
            Method::Dopri5 => {
                if opts.dense_output {
                    interp.set_hermite(t, h_taken, &y, &w.ynew, &w.k[0], &w.ks[5]);
                    interp.set_row(3, &w.k[0], &w.ks, &DP5_D);
                }
                std::mem::swap(&mut w.k[0], &mut w.ks[5]);
                w.k1_valid = true;
            }
            Method::Dop853 => {
                sys.rhs(t_new, &w.ynew, &mut w.ks[11]);
                stats.rhs_evaluations += 1;
                if opts.dense_output {
                    run_stages(
                        sys, t, &y, h_taken, &DOP853_C, &DOP853_A, 12, &mut w, &mut stats,
                    );
                    interp.set_hermite(t, h_taken, &y, &w.ynew, &w.k[0], &w.ks[11]);
                    for (j, d) in DOP853_D.iter().enumerate() {
                        interp.set_row(3 + j, &w.k[0], &w.ks, d);
                    }
                }
                std::mem::swap(&mut w.k[0], &mut w.ks[11]);
                w.k1_valid = true;
            }
        }
        // The candidate becomes the state; the old state's buffer is the next
        // candidate's (every step overwrites all of `w.ynew`).
        std::mem::swap(&mut y, &mut w.ynew);
        t = t_new;
        stats.accepted_steps += 1;
        if opts.method == Method::Dop853 {
            w.roundoff.since += 1;
            if w.roundoff.since >= ROUNDOFF_INTERVAL {
                // k[0] = f(t, y) by FSAL.
                w.roundoff.since = 0;
                measure_roundoff(sys, t, &y, &mut w, &mut stats);
            }
        }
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
        if opts.dense_output {
            obs.dense(&interp);
            while dense_idx < dense_outs.len() && dense_outs[dense_idx] <= t {
                let to = dense_outs[dense_idx];
                if to == t {
                    obs.output(t, &y);
                } else {
                    interp.eval(to, &mut y_dense);
                    obs.output(to, &y_dense);
                }
                dense_idx += 1;
            }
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

/// Scratch space of the event locator (allocated only when there are events).
struct EventWork {
    /// Cubic Hermite interpolant of the step being searched.
    interp: Interpolant,
    /// `f` at the end of the accepted step.
    f1: Vec<f64>,
    /// Interpolated state.
    yi: Vec<f64>,
    /// Event values at the latest trial point.
    g: Vec<f64>,
    /// Event values at the old-side end of the bracket.
    g_at_a: Vec<f64>,
}

impl EventWork {
    fn new(n: usize, n_events: usize) -> Self {
        EventWork {
            interp: Interpolant::new(n, 3),
            f1: vec![0.0; n],
            yi: vec![0.0; n],
            g: vec![0.0; n_events],
            g_at_a: vec![0.0; n_events],
        }
    }
}

/// The earliest crossing among the events whose sign at `hi` differs from
/// `signs`, by linear interpolation of `ga` (at `lo`) and `gb` (at `hi`).
fn earliest_crossing(ga: &[f64], gb: &[f64], lo: f64, hi: f64, signs: &[f64]) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for k in 0..gb.len() {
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
    best.map(|(k, _)| k)
}

/// A bracket of the earliest root in step length from the step start: `a`
/// on the old side of every event, `b` past the root of event `k`. `ga`,
/// `gb` are event `k`'s values there, Illinois-weighted.
struct Bracket {
    a: f64,
    b: f64,
    ga: f64,
    gb: f64,
    k: usize,
    /// Which end the last update kept (−1: `a`, 1: `b`, 0: neither).
    side: i32,
}

impl Bracket {
    /// The whole step `[0, h]`; `g_at_a` is set to `g_start`.
    fn new(h: f64, g_start: &[f64], g_end: &[f64], signs: &[f64], g_at_a: &mut [f64]) -> Self {
        let k =
            earliest_crossing(g_start, g_end, 0.0, h, signs).expect("caller checked a crossing");
        g_at_a.copy_from_slice(g_start);
        Bracket {
            a: 0.0,
            b: h,
            ga: g_start[k],
            gb: g_end[k],
            k,
            side: 0,
        }
    }
    /// The regula falsi point, strictly inside (bisection when it stalls at
    /// an end).
    fn trial(&self) -> f64 {
        let (a, b, ga, gb) = (self.a, self.b, self.ga, self.gb);
        let c = if ga != gb {
            b - gb * (b - a) / (gb - ga)
        } else {
            0.5 * (a + b)
        };
        if c > a && c < b {
            c
        } else {
            0.5 * (a + b)
        }
    }
    /// Records the event values `g` at `c` (inside the bracket); true when
    /// `c` is past the earliest root (it becomes `b`).
    fn update(&mut self, c: f64, g: &[f64], g_at_a: &mut [f64], signs: &[f64]) -> bool {
        if let Some(k2) = earliest_crossing(g_at_a, g, self.a, c, signs) {
            // Some event crossed before c: the earliest root lies in (a, c).
            self.b = c;
            if k2 != self.k {
                self.k = k2;
                self.ga = g_at_a[k2];
                self.gb = g[k2];
                self.side = 0;
            } else {
                self.gb = g[k2];
                // Illinois: the same end retained twice, halve its value.
                if self.side == -1 {
                    self.ga *= 0.5;
                }
                self.side = -1;
            }
            true
        } else {
            // c is on the old side of every event.
            self.a = c;
            self.ga = g[self.k];
            g_at_a.copy_from_slice(g);
            if self.side == 1 {
                self.gb *= 0.5;
            }
            self.side = 1;
            false
        }
    }
}

/// Locates the earliest sign change of the event functions within the
/// accepted step `(t, y) → t + h` and steps onto it: returns the step length
/// `tau` just past the root (within `tol` of it) and the event index; `w.ynew`
/// then holds the state at `t + tau`, from a real step of the method.
/// `Err(component)` if a trial step became non-finite.
///
/// The root is first found on the step's cubic Hermite interpolant (no
/// evaluations of `f` but one, at the step end), then confirmed on real
/// steps: one at the interpolated root, a Newton correction from its event
/// value with the interpolant's slope, accepted when the real step lands past
/// the root by at most `tol` (by that slope). Usually two real steps; when
/// the interpolant misleads, Illinois regula falsi on real steps from the
/// bracket the trials left.
#[allow(clippy::too_many_arguments)]
fn locate_event<S: OdeSystem>(
    sys: &mut S,
    t: f64,
    y: &[f64],
    h: f64,
    err_h: f64,
    g_start: &[f64],
    g_end: &[f64],
    signs: &[f64],
    opts: &Options,
    w: &mut Work,
    stats: &mut IntegratorStats,
    ev: &mut EventWork,
) -> Result<(f64, usize, f64), usize> {
    // The k1 stage of the step start is still valid (same t, y), so every
    // trial costs the method's stages but the first (RKF45: 5 evaluations,
    // Dormand–Prince: 6, DOP853: 11).
    let tol = (1e-10 * h).max(8.0 * f64::EPSILON * t.abs().max(h));

    // 1. The root along the interpolant.
    if opts.method == Method::Dopri5 {
        ev.f1.copy_from_slice(&w.ks[5]);
    } else {
        sys.rhs(t + h, &w.ynew, &mut ev.f1);
        stats.rhs_evaluations += 1;
    }
    ev.interp.set_hermite(t, h, y, &w.ynew, &w.k[0], &ev.f1);
    let mut guess: Option<(usize, f64, f64)> = None; // (event, root, slope)
    if ev.f1.iter().all(|f| f.is_finite()) {
        let mut bi = Bracket::new(h, g_start, g_end, signs, &mut ev.g_at_a);
        let mut iterations = 0;
        // The real steps' root differs from the interpolant's by about the
        // local error, far more than the final tolerance.
        let tol_i = 1e-8 * h;
        while bi.b - bi.a > tol_i && iterations < 100 {
            iterations += 1;
            let c = bi.trial();
            ev.interp.eval(t + c, &mut ev.yi);
            sys.events(t + c, &ev.yi, &mut ev.g);
            if !ev.g.iter().all(|g| g.is_finite()) {
                break;
            }
            bi.update(c, &ev.g, &mut ev.g_at_a, signs);
        }
        if bi.b - bi.a <= tol_i {
            // Event k's slope along the interpolant, by a central difference
            // over a thousandth of the step.
            let (k, root) = (bi.k, 0.5 * (bi.a + bi.b));
            let d = 1e-3 * h;
            ev.interp.eval(t + root + d, &mut ev.yi);
            sys.events(t + root + d, &ev.yi, &mut ev.g);
            let g_plus = ev.g[k];
            ev.interp.eval(t + root - d, &mut ev.yi);
            sys.events(t + root - d, &ev.yi, &mut ev.g);
            let slope = (g_plus - ev.g[k]) / (2.0 * d);
            if slope.is_finite() && slope != 0.0 {
                guess = Some((k, root, slope));
            }
        }
    }

    // 2. Real steps, keeping a bracket of the earliest root.
    let mut br = Bracket::new(h, g_start, g_end, signs, &mut ev.g_at_a);
    // `w.ynew` holds the state at `b` (on entry: the accepted full step).
    let mut ynew_at_b = true;
    // The error norm of the real step onto b.
    let mut err_b = err_h;
    // One real trial step: its error norm, or the non-finite component.
    let real = |sys: &mut S, c: f64, w: &mut Work, stats: &mut IntegratorStats| match rk_step(
        sys, t, y, c, opts, w, stats,
    ) {
        StepError::Finite(e) => Ok(e),
        StepError::NonFinite(i) => Err(i),
    };
    if let Some((k, root, mut slope)) = guess {
        let mut aim = root + 0.5 * tol;
        // The previous real trial (point, event k's value), for the secant.
        let mut prev: Option<(f64, f64)> = None;
        for _ in 0..3 {
            if !(aim > br.a && aim < br.b) {
                break;
            }
            let e = real(sys, aim, w, stats)?;
            sys.events(t + aim, &w.ynew, &mut ev.g);
            ynew_at_b = br.update(aim, &ev.g, &mut ev.g_at_a, signs);
            if ynew_at_b {
                err_b = e;
            }
            if br.k != k {
                break;
            }
            let gk = ev.g[k];
            if let Some((c0, g0)) = prev {
                let s = (gk - g0) / (aim - c0);
                if s.is_finite() && s != 0.0 && s * slope > 0.0 {
                    slope = s;
                }
            }
            // Past the root by this much, by the slope.
            let over = gk / slope;
            if ynew_at_b && (0.0..=tol).contains(&over) {
                return Ok((aim, k, err_b));
            }
            prev = Some((aim, gk));
            // Newton from the real value.
            aim = aim - over + 0.5 * tol;
        }
    }

    // 3. Illinois regula falsi on real steps.
    let mut iterations = 0;
    while br.b - br.a > tol && iterations < 100 {
        iterations += 1;
        let c = br.trial();
        let e = real(sys, c, w, stats)?;
        sys.events(t + c, &w.ynew, &mut ev.g);
        ynew_at_b = br.update(c, &ev.g, &mut ev.g_at_a, signs);
        if ynew_at_b {
            err_b = e;
        }
    }
    // The step onto b (past the root), so the kink lies on its end.
    if !ynew_at_b {
        err_b = real(sys, br.b, w, stats)?;
    }
    Ok((br.b, br.k, err_b))
}
