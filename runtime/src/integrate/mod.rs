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

mod dense;
mod events;
mod stepper;
mod tableau;

pub use dense::Interpolant;
pub use stepper::{StepInfo, StepResult, Stepper, StepperState};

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

impl<S: OdeSystem + ?Sized> OdeSystem for &mut S {
    fn len(&self) -> usize {
        (**self).len()
    }
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        (**self).rhs(t, y, dy)
    }
    fn n_events(&self) -> usize {
        (**self).n_events()
    }
    fn events(&mut self, t: f64, y: &[f64], g: &mut [f64]) {
        (**self).events(t, y, g)
    }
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
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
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
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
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

/// Integrates `sys` from `(t0, y0)` to `t_end` with a [`Stepper`],
/// reporting `output_times` (sorted ascending; those outside `[t0, t_end]`
/// are ignored) exactly to `obs.output`, and every accepted step to
/// `obs.step`.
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
    let mut stepper = Stepper::new(sys, t0, y0, t_end, opts)?;
    let mut outs: Vec<f64> = output_times
        .iter()
        .copied()
        .filter(|t| t.is_finite() && *t >= t0 && *t <= t_end)
        .collect();
    outs.sort_by(f64::total_cmp);
    outs.dedup();
    // Landed on: every output time after t0, or with dense output only
    // t_end; the others are interpolated.
    let (landed, dense): (Vec<f64>, Vec<f64>) = outs
        .iter()
        .copied()
        .filter(|&t| t > t0)
        .partition(|&t| !opts.dense_output || t == t_end);
    if outs.first() == Some(&t0) {
        obs.output(t0, y0);
    }
    let (mut li, mut di) = (0usize, 0usize);
    let mut y_dense = vec![0.0; y0.len()];
    if let Some(&t) = landed.first() {
        stepper.set_stop_time(t);
    }
    let solution = |stepper: &Stepper<&mut S>, termination| Solution {
        t: stepper.t(),
        y: stepper.y().to_vec(),
        stats: stepper.stats(),
        termination,
    };
    loop {
        match stepper.step() {
            StepResult::Accepted(info) => {
                let t = info.t;
                if let Some(k) = info.event {
                    obs.event(t, stepper.y(), k);
                }
                if opts.dense_output {
                    if let Some(interp) = stepper.interpolant() {
                        obs.dense(interp);
                    }
                    while di < dense.len() && dense[di] <= t {
                        if dense[di] == t {
                            obs.output(t, stepper.y());
                        } else {
                            stepper.interpolate(dense[di], &mut y_dense);
                            obs.output(dense[di], &y_dense);
                        }
                        di += 1;
                    }
                }
                if info.landed && landed.get(li) == Some(&t) {
                    obs.output(t, stepper.y());
                    li += 1;
                    if let Some(&next) = landed.get(li) {
                        stepper.set_stop_time(next);
                    }
                }
                if let Err(reason) = obs.step(t, stepper.y()) {
                    return Ok(solution(&stepper, Termination::Stopped { t, reason }));
                }
            }
            StepResult::Completed => return Ok(solution(&stepper, Termination::Completed)),
            StepResult::Diverged {
                t,
                component,
                divergence,
            } => {
                return Ok(solution(
                    &stepper,
                    Termination::Diverged {
                        t,
                        component,
                        divergence,
                    },
                ))
            }
        }
    }
}
