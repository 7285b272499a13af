//! The integrator as an object: [`Stepper`] owns the state, the step-size
//! controller's memory and the event signs, and advances one accepted step
//! per [`Stepper::step`]. Between steps the caller may read the last step's
//! dense output ([`Stepper::interpolate`]), take a real step of the method to
//! a time inside it ([`Stepper::solve_at`]), move the stop time
//! ([`Stepper::set_stop_time`]), replace the state — with another dimension
//! if need be ([`Stepper::set_state`]) — or take a checkpoint
//! ([`Stepper::checkpoint`], [`Stepper::restore`]).
//!
//! The arithmetic is the one `integrate` always did (same operations in the
//! same order), so results are bit-identical to it.

use serde::{Deserialize, Serialize};
use tros_spec::Method;

use super::dense::Interpolant;
use super::events::{locate_event, EventWork};
use super::tableau::{
    ensure_k1, initial_step, measure_roundoff, rk_step, run_stages, StepError, Work, DOP853_A,
    DOP853_C, DOP853_D, DP5_D, ROUNDOFF_INTERVAL,
};
use super::{Divergence, IntegrateError, IntegratorStats, OdeSystem, Options};

/// One accepted step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// Start and end of the step.
    pub t_start: f64,
    pub t: f64,
    /// The step's length (`t − t_start` up to rounding when it landed).
    pub h: f64,
    /// The event located and stepped onto at `t`, if any.
    pub event: Option<usize>,
    /// Whether the step ended on the stop time ([`Stepper::set_stop_time`]).
    pub landed: bool,
}

/// What [`Stepper::step`] did.
#[derive(Debug, Clone, PartialEq)]
pub enum StepResult {
    /// A step was accepted.
    Accepted(StepInfo),
    /// `t_end` was reached before this call; nothing was done.
    Completed,
    /// The integration cannot go on from the current (last good) state.
    /// `component` is the index in `y` of the offending component, where
    /// one can be named.
    Diverged {
        t: f64,
        component: Option<usize>,
        divergence: Divergence,
    },
}

/// Everything a [`Stepper`] needs to continue exactly where it was:
/// serialisable, restored by [`Stepper::restore`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepperState {
    pub t: f64,
    pub y: Vec<f64>,
    pub t_end: f64,
    pub stop_time: f64,
    /// The controller's proposal for the next step.
    pub h: f64,
    pub last_rejected: bool,
    pub attempts: usize,
    /// `f(t, y)` when the method carries it into the next step (FSAL).
    pub k1: Option<Vec<f64>>,
    /// Event values and signs at `t`.
    pub g: Vec<f64>,
    pub signs: Vec<f64>,
    pub stats: IntegratorStats,
    pub clipped_min: f64,
    pub clipped_max: f64,
    /// A divergence found after the last accepted step, reported next.
    pub pending: Option<(Option<usize>, Divergence)>,
    pub roundoff_floor: Vec<f64>,
    pub roundoff_prev_sq: Vec<f64>,
    pub roundoff_probes: u64,
    pub roundoff_since: usize,
}

/// An explicit Runge–Kutta integration advanced one accepted step at a time
/// (see the module docs of [`super`] for the methods, the controller and
/// event location).
pub struct Stepper<S: OdeSystem> {
    sys: S,
    opts: Options,
    t: f64,
    y: Vec<f64>,
    t_end: f64,
    stop_time: f64,
    h: f64,
    last_rejected: bool,
    attempts: usize,
    w: Work,
    ev: EventWork,
    n_events: usize,
    g_old: Vec<f64>,
    g_new: Vec<f64>,
    signs: Vec<f64>,
    stats: IntegratorStats,
    clipped_min: f64,
    clipped_max: f64,
    pending: Option<(Option<usize>, Divergence)>,
    /// The last accepted step: its start, length, start state and the first
    /// stage there (`f(t_prev, y_prev)`); valid while `has_last`.
    t_prev: f64,
    h_last: f64,
    y_prev: Vec<f64>,
    k1_prev: Vec<f64>,
    has_last: bool,
    interp: Interpolant,
    interp_ready: bool,
    /// Right-hand-side evaluations spent by [`Stepper::solve_at`].
    probe_evaluations: usize,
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

fn interp_rows(method: Method) -> usize {
    match method {
        Method::Rkf45 => 3,
        Method::Dopri5 => 4,
        Method::Dop853 => 7,
    }
}

impl<S: OdeSystem> Stepper<S> {
    /// Starts an integration of `sys` from `(t0, y0)` to `t_end`: checks the
    /// settings and the initial state, picks the first step (Hairer's
    /// heuristic unless [`Options::initial_step`]) and, for DOP853, measures
    /// the round-off floor.
    pub fn new(
        mut sys: S,
        t0: f64,
        y0: &[f64],
        t_end: f64,
        opts: &Options,
    ) -> Result<Self, IntegrateError> {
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
        let ne = if opts.locate_events {
            sys.n_events()
        } else {
            0
        };
        let mut g_old = vec![0.0; ne];
        let mut signs = vec![0.0; ne];
        if ne > 0 {
            sys.events(t0, y0, &mut g_old);
            for (s, g) in signs.iter_mut().zip(&g_old) {
                *s = sign(*g);
            }
        }
        let mut stats = IntegratorStats {
            smallest_step: f64::INFINITY,
            ..IntegratorStats::default()
        };
        let mut w = Work::new(n, opts.method);
        let mut h = 0.0;
        if t_end > t0 {
            h = match opts.initial_step {
                Some(h) => h,
                None => initial_step(&mut sys, t0, y0, opts, &mut w, &mut stats),
            };
            h = h.min(opts.max_step).min(t_end - t0);
            if opts.method == Method::Dop853 {
                ensure_k1(&mut sys, t0, y0, &mut w, &mut stats);
                measure_roundoff(&mut sys, t0, y0, &mut w, &mut stats);
            }
        }
        Ok(Stepper {
            sys,
            opts: opts.clone(),
            t: t0,
            y: y0.to_vec(),
            t_end,
            stop_time: t_end,
            h,
            last_rejected: false,
            attempts: 0,
            w,
            ev: EventWork::new(if ne > 0 { n } else { 0 }, ne),
            n_events: ne,
            g_old,
            g_new: vec![0.0; ne],
            signs,
            stats,
            clipped_min: f64::INFINITY,
            clipped_max: 0.0,
            pending: None,
            t_prev: t0,
            h_last: 0.0,
            y_prev: vec![0.0; n],
            k1_prev: vec![0.0; n],
            has_last: false,
            interp: Interpolant::new(n, interp_rows(opts.method)),
            interp_ready: false,
            probe_evaluations: 0,
        })
    }

    /// Current time.
    pub fn t(&self) -> f64 {
        self.t
    }
    /// Current state.
    pub fn y(&self) -> &[f64] {
        &self.y
    }
    /// End of the integration.
    pub fn t_end(&self) -> f64 {
        self.t_end
    }
    /// The settings.
    pub fn options(&self) -> &Options {
        &self.opts
    }
    /// The system being integrated.
    pub fn system(&self) -> &S {
        &self.sys
    }
    /// The system, to change between steps (then call
    /// [`Stepper::set_state`]).
    pub fn system_mut(&mut self) -> &mut S {
        &mut self.sys
    }
    /// Right-hand-side evaluations spent by [`Stepper::solve_at`] (not in
    /// [`Stepper::stats`]: those count the integration's own work).
    pub fn probe_evaluations(&self) -> usize {
        self.probe_evaluations
    }

    /// Step statistics so far. Steps shortened to land on a stop time or an
    /// event count in the smallest/largest step only when no other step was
    /// accepted; 0 when none was.
    pub fn stats(&self) -> IntegratorStats {
        let mut s = self.stats.clone();
        if s.smallest_step == f64::INFINITY && self.clipped_min < f64::INFINITY {
            s.smallest_step = self.clipped_min;
            s.largest_step = self.clipped_max;
        }
        if s.smallest_step == f64::INFINITY {
            s.smallest_step = 0.0;
        }
        s
    }

    /// Makes the step that would pass `t` land on it exactly (`t` is set as
    /// the new time, not `t_prev + h`). Clamped to `t_end`; a time not after
    /// the current one means `t_end`. After landing the stop time is
    /// `t_end` again.
    pub fn set_stop_time(&mut self, t: f64) {
        self.stop_time = if t > self.t && t < self.t_end {
            t
        } else {
            self.t_end
        };
    }

    /// Advances one accepted step (trying as many as the controller needs).
    pub fn step(&mut self) -> StepResult {
        if let Some((component, divergence)) = self.pending.clone() {
            return StepResult::Diverged {
                t: self.t,
                component,
                divergence,
            };
        }
        if self.t >= self.t_end {
            return StepResult::Completed;
        }
        let opts = &self.opts;
        let ne = self.n_events;
        let crossed = |g: &[f64], s: &[f64]| g.iter().zip(s).any(|(g, s)| g * s < 0.0);
        loop {
            let (t, t_target) = (self.t, self.stop_time);
            if self.attempts >= opts.max_steps {
                return self.diverge(
                    None,
                    Divergence::StepBudget {
                        max_steps: opts.max_steps,
                    },
                );
            }
            self.attempts += 1;
            let h = self.h;

            // Land on the target when the step would reach it (or stop within
            // 0.1 % of it, which would leave a needlessly tiny step).
            let landing = t + h * (1.0 + 1e-3) >= t_target;
            let h_try = if landing { t_target - t } else { h };
            let y = &self.y;
            let w = &mut self.w;
            let sys = &mut self.sys;
            let stats = &mut self.stats;
            let res = rk_step(sys, t, y, h_try, opts, w, stats);
            let err = match res {
                StepError::Finite(e) => e,
                // A trial step too long for a stiff system can overflow:
                // reject it like any other; only a NaN that persists down to
                // the smallest step is a divergence.
                StepError::NonFinite(i) => {
                    stats.rejected_steps += 1;
                    self.h = h_try * opts.fac_min;
                    self.last_rejected = true;
                    if self.h < opts.min_step {
                        return self.diverge(Some(i), Divergence::NonFinite);
                    }
                    continue;
                }
            };

            // A trial that crossed a kink is usually rejected because of it:
            // the part before the kink is smooth. Locate the kink on it and
            // keep the step onto the kink if that one's error passes.
            let mut located: Option<(f64, usize)> = None;
            if ne > 0 && err > 1.0 {
                sys.events(t + h_try, &w.ynew, &mut self.g_new);
                if crossed(&self.g_new, &self.signs) {
                    if let Ok((tau, k, e)) = locate_event(
                        sys,
                        t,
                        y,
                        h_try,
                        err,
                        &self.g_old,
                        &self.g_new,
                        &self.signs,
                        opts,
                        w,
                        stats,
                        &mut self.ev,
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
                self.h = h_try * fac.min(1.0);
                self.last_rejected = true;
                if self.h < opts.min_step {
                    let component = worst_component(&w.err, y, &w.ynew, opts);
                    let h = self.h;
                    return self.diverge(
                        component,
                        Divergence::StepTooSmall {
                            h,
                            min_step: opts.min_step,
                        },
                    );
                }
                continue;
            }

            // Accepted. Proposal for the next step.
            let grow = if self.last_rejected && located.is_none() {
                fac.min(1.0)
            } else {
                fac
            };
            let mut h_next = (h_try * grow).min(opts.max_step);
            if landing && h_try < h {
                // A shortened step must not shrink the controller's proposal.
                h_next = h_next.max(h.min(opts.max_step));
            }
            self.last_rejected = false;
            let mut t_new = if landing { t_target } else { t + h_try };
            let mut h_taken = h_try;
            let mut shortened = landing && h_try < h;
            let mut event_hit: Option<usize> = None;

            // Events.
            if ne > 0 {
                let hit = if let Some(hit) = located {
                    Some(Ok(hit))
                } else {
                    sys.events(t_new, &w.ynew, &mut self.g_new);
                    crossed(&self.g_new, &self.signs).then(|| {
                        locate_event(
                            sys,
                            t,
                            y,
                            h_try,
                            err,
                            &self.g_old,
                            &self.g_new,
                            &self.signs,
                            opts,
                            w,
                            stats,
                            &mut self.ev,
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
                        sys.events(t_new, &w.ynew, &mut self.g_new);
                    }
                    Some(Err(i)) => return self.diverge(Some(i), Divergence::NonFinite),
                }
                for k in 0..ne {
                    let s = sign(self.g_new[k]);
                    if s != 0.0 {
                        self.signs[k] = s;
                    }
                }
                if let Some(k) = event_hit {
                    // Past the root by construction; make sure the new side
                    // is recorded even if g lands on exactly 0.
                    if self.g_new[k] == 0.0 {
                        self.signs[k] = -self.signs[k];
                    }
                }
                self.g_old.copy_from_slice(&self.g_new);
            }

            // Commit the step. FSAL: f at the new point becomes the next
            // step's first stage (Dormand–Prince has it already, DOP853
            // evaluates it here as Hairer's code does; RKF45 evaluates it at
            // the next step start, or when the dense output asks for it).
            // The first stage of the step just taken is kept in `k1_prev`.
            match opts.method {
                Method::Rkf45 => {
                    std::mem::swap(&mut w.k[0], &mut self.k1_prev);
                    w.k1_valid = false;
                }
                Method::Dopri5 => {
                    std::mem::swap(&mut w.k[0], &mut w.ks[5]);
                    std::mem::swap(&mut w.ks[5], &mut self.k1_prev);
                    w.k1_valid = true;
                }
                Method::Dop853 => {
                    sys.rhs(t_new, &w.ynew, &mut w.ks[11]);
                    stats.rhs_evaluations += 1;
                    std::mem::swap(&mut w.k[0], &mut w.ks[11]);
                    std::mem::swap(&mut w.ks[11], &mut self.k1_prev);
                    w.k1_valid = true;
                }
            }
            // The old state becomes `y_prev`, the candidate the state; the
            // buffer of the `y_prev` before is the next candidate's (every
            // trial overwrites all of `w.ynew`).
            std::mem::swap(&mut self.y_prev, &mut self.y);
            std::mem::swap(&mut self.y, &mut w.ynew);
            self.t_prev = t;
            self.h_last = h_taken;
            self.has_last = true;
            self.interp_ready = false;
            self.t = t_new;
            stats.accepted_steps += 1;
            if opts.method == Method::Dop853 {
                w.roundoff.since += 1;
                if w.roundoff.since >= ROUNDOFF_INTERVAL {
                    // k[0] = f(t, y) by FSAL.
                    w.roundoff.since = 0;
                    measure_roundoff(sys, self.t, &self.y, w, stats);
                }
            }
            if shortened {
                self.clipped_min = self.clipped_min.min(h_taken);
                self.clipped_max = self.clipped_max.max(h_taken);
            } else {
                stats.smallest_step = stats.smallest_step.min(h_taken);
                stats.largest_step = stats.largest_step.max(h_taken);
            }
            self.h = h_next;
            if event_hit.is_some() {
                stats.events_located += 1;
            }
            let reached = landing && self.t == t_target;
            if reached {
                self.stop_time = self.t_end;
            }
            if self.h < opts.min_step {
                // The controller's proposal after an accepted step (at most
                // a 10 % shrink) fell below min_step: reported on the next
                // call, once the caller has seen this step.
                let component = worst_component(&w.err, &self.y, &self.y, opts);
                self.pending = Some((
                    component,
                    Divergence::StepTooSmall {
                        h: self.h,
                        min_step: opts.min_step,
                    },
                ));
            }
            return StepResult::Accepted(StepInfo {
                t_start: t,
                t: self.t,
                h: h_taken,
                event: event_hit,
                landed: reached,
            });
        }
    }

    fn diverge(&mut self, component: Option<usize>, divergence: Divergence) -> StepResult {
        self.pending = Some((component, divergence.clone()));
        StepResult::Diverged {
            t: self.t,
            component,
            divergence,
        }
    }

    /// `f(t, y)` at the current state (evaluated once and carried into the
    /// next step, so asking for it costs nothing extra but at `t_end`).
    pub fn derivative(&mut self) -> &[f64] {
        self.ensure_first_stage();
        &self.w.k[0]
    }

    /// `f(t, y)` into the first stage: integration work when the next step
    /// uses it, a probe at `t_end` (no step follows).
    fn ensure_first_stage(&mut self) {
        if self.t < self.t_end {
            ensure_k1(&mut self.sys, self.t, &self.y, &mut self.w, &mut self.stats);
        } else {
            let mut probe = IntegratorStats::default();
            ensure_k1(&mut self.sys, self.t, &self.y, &mut self.w, &mut probe);
            self.probe_evaluations += probe.rhs_evaluations;
        }
    }

    /// The continuous extension of the last accepted step (built on first
    /// use: RKF45's cubic Hermite needs `f` at the new point, which the next
    /// step reuses; DOP853's 7th-order extension costs 3 evaluations,
    /// counted as probes unless [`Options::dense_output`] is set).
    /// `None` before the first step and after [`Stepper::set_state`].
    pub fn interpolant(&mut self) -> Option<&Interpolant> {
        if !self.has_last {
            return None;
        }
        if !self.interp_ready {
            self.build_interpolant();
        }
        Some(&self.interp)
    }

    /// Whether the last accepted step is still the stepper's (its dense
    /// output and [`Stepper::solve_at`] are available): false before the
    /// first step and after [`Stepper::set_state`].
    pub fn has_last_step(&self) -> bool {
        self.has_last
    }

    /// The last step's dense output at `t` (meant for `t` within the step).
    /// Returns false (and leaves `out`) when there is no last step.
    pub fn interpolate(&mut self, t: f64, out: &mut [f64]) -> bool {
        match self.interpolant() {
            Some(i) => {
                i.eval(t, out);
                true
            }
            None => false,
        }
    }

    fn build_interpolant(&mut self) {
        let (t0, h) = (self.t_prev, self.h_last);
        match self.opts.method {
            Method::Rkf45 => {
                self.ensure_first_stage();
                let w = &self.w;
                self.interp
                    .set_hermite(t0, h, &self.y_prev, &self.y, &self.k1_prev, &w.k[0]);
            }
            Method::Dopri5 => {
                let w = &mut self.w;
                self.interp
                    .set_hermite(t0, h, &self.y_prev, &self.y, &self.k1_prev, &w.k[0]);
                // Stage 7 is f at the new point, now in k[0].
                std::mem::swap(&mut w.k[0], &mut w.ks[5]);
                self.interp.set_row(3, &self.k1_prev, &w.ks, &DP5_D);
                std::mem::swap(&mut w.k[0], &mut w.ks[5]);
            }
            Method::Dop853 => {
                let w = &mut self.w;
                // The step's stages as they were: k[0] its first, ks[11] f at
                // the new point.
                std::mem::swap(&mut w.k[0], &mut self.k1_prev);
                std::mem::swap(&mut w.ks[11], &mut self.k1_prev);
                // The integration's work when dense output is its setting,
                // else a probe.
                let mut probe = IntegratorStats::default();
                let stats = if self.opts.dense_output {
                    &mut self.stats
                } else {
                    &mut probe
                };
                run_stages(
                    &mut self.sys,
                    t0,
                    &self.y_prev,
                    h,
                    &DOP853_C,
                    &DOP853_A,
                    12,
                    w,
                    stats,
                );
                self.probe_evaluations += probe.rhs_evaluations;
                self.interp
                    .set_hermite(t0, h, &self.y_prev, &self.y, &w.k[0], &w.ks[11]);
                for (j, d) in DOP853_D.iter().enumerate() {
                    self.interp.set_row(3 + j, &w.k[0], &w.ks, d);
                }
                std::mem::swap(&mut w.k[0], &mut w.ks[11]);
                std::mem::swap(&mut w.ks[11], &mut self.k1_prev);
            }
        }
        self.interp_ready = true;
    }

    /// The state at `t` within the last accepted step from a real step of
    /// the method from its start (the integrator's own solution there, not
    /// an interpolant). Its evaluations are counted in
    /// [`Stepper::probe_evaluations`]. Returns false when there is no last
    /// step.
    pub fn solve_at(&mut self, t: f64, out: &mut [f64]) -> bool {
        if !self.has_last {
            return false;
        }
        if t == self.t {
            out.copy_from_slice(&self.y);
            return true;
        }
        // The stages are overwritten: keep the dense output usable.
        if !self.interp_ready {
            self.build_interpolant();
        }
        let w = &mut self.w;
        let k1_valid = w.k1_valid;
        std::mem::swap(&mut w.k[0], &mut self.k1_prev);
        w.k1_valid = true;
        let mut probe = IntegratorStats::default();
        let _ = rk_step(
            &mut self.sys,
            self.t_prev,
            &self.y_prev,
            t - self.t_prev,
            &self.opts,
            w,
            &mut probe,
        );
        out.copy_from_slice(&w.ynew[..out.len()]);
        std::mem::swap(&mut w.k[0], &mut self.k1_prev);
        w.k1_valid = k1_valid;
        self.probe_evaluations += probe.rhs_evaluations;
        true
    }

    /// `f(t, y)` of the system at any state (a state from
    /// [`Stepper::solve_at`], say), counted in
    /// [`Stepper::probe_evaluations`]; the stepper's own state and stages
    /// are untouched.
    pub fn probe_derivative(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        self.sys.rhs(t, y, dy);
        self.probe_evaluations += 1;
    }

    /// Replaces the state (an impulse, a node born or absorbed: the
    /// dimension may change; change the system first through
    /// [`Stepper::system_mut`]). The method's history is reset: the first
    /// stage is evaluated afresh, the event signs are taken at the new state,
    /// the last step's dense output is gone, DOP853 re-measures its round-off
    /// floor. The controller keeps its step size.
    pub fn set_state(&mut self, t: f64, y: &[f64]) -> Result<(), IntegrateError> {
        let n = self.sys.len();
        if y.len() != n {
            return Err(IntegrateError::DimensionMismatch {
                expected: n,
                got: y.len(),
            });
        }
        if let Some(i) = y.iter().position(|v| !v.is_finite()) {
            return Err(IntegrateError::NonFiniteInitialState { component: i });
        }
        if !(t.is_finite() && t <= self.t_end) {
            return Err(IntegrateError::InvalidSpan {
                t0: t,
                t_end: self.t_end,
            });
        }
        let method = self.opts.method;
        if self.y.len() != n {
            self.w = Work::new(n, method);
            self.y_prev = vec![0.0; n];
            self.k1_prev = vec![0.0; n];
            self.interp = Interpolant::new(n, interp_rows(method));
        }
        let ne = if self.opts.locate_events {
            self.sys.n_events()
        } else {
            0
        };
        if ne != self.n_events || self.ev.f1.len() != if ne > 0 { n } else { 0 } {
            self.ev = EventWork::new(if ne > 0 { n } else { 0 }, ne);
            self.n_events = ne;
        }
        self.g_old = vec![0.0; ne];
        self.g_new = vec![0.0; ne];
        self.signs = vec![0.0; ne];
        self.t = t;
        self.y = y.to_vec();
        if ne > 0 {
            self.sys.events(t, &self.y, &mut self.g_old);
            for (s, g) in self.signs.iter_mut().zip(&self.g_old) {
                *s = sign(*g);
            }
        }
        self.w.k1_valid = false;
        self.last_rejected = false;
        self.has_last = false;
        self.interp_ready = false;
        self.stop_time = self.t_end;
        if method == Method::Dop853 && t < self.t_end {
            self.w.roundoff.since = 0;
            ensure_k1(&mut self.sys, t, &self.y, &mut self.w, &mut self.stats);
            measure_roundoff(&mut self.sys, t, &self.y, &mut self.w, &mut self.stats);
        }
        Ok(())
    }

    /// The whole solver state, to continue later with [`Stepper::restore`].
    pub fn checkpoint(&self) -> StepperState {
        let w = &self.w;
        StepperState {
            t: self.t,
            y: self.y.clone(),
            t_end: self.t_end,
            stop_time: self.stop_time,
            h: self.h,
            last_rejected: self.last_rejected,
            attempts: self.attempts,
            k1: w.k1_valid.then(|| w.k[0].clone()),
            g: self.g_old.clone(),
            signs: self.signs.clone(),
            stats: self.stats.clone(),
            clipped_min: self.clipped_min,
            clipped_max: self.clipped_max,
            pending: self.pending.clone(),
            roundoff_floor: w.roundoff.floor.clone(),
            roundoff_prev_sq: w.roundoff.prev_sq.clone(),
            roundoff_probes: w.roundoff.probes,
            roundoff_since: w.roundoff.since,
        }
    }

    /// Continues from a [`StepperState`] of the same system and settings:
    /// the steps that follow are those the checkpointed stepper would have
    /// taken, bit for bit.
    pub fn restore(sys: S, state: StepperState, opts: &Options) -> Result<Self, IntegrateError> {
        opts.validate()?;
        let n = sys.len();
        let ne = if opts.locate_events {
            sys.n_events()
        } else {
            0
        };
        let bad = |what: &str| {
            Err(IntegrateError::InvalidOptions(format!(
                "checkpoint: {what}"
            )))
        };
        if state.y.len() != n {
            return Err(IntegrateError::DimensionMismatch {
                expected: n,
                got: state.y.len(),
            });
        }
        if state.g.len() != ne || state.signs.len() != ne {
            return bad("its event count differs from the system's");
        }
        if state.k1.as_ref().is_some_and(|k| k.len() != n) {
            return bad("its first stage has the wrong length");
        }
        let ro_len = if opts.method == Method::Dop853 { n } else { 0 };
        if state.roundoff_floor.len() != ro_len || state.roundoff_prev_sq.len() != ro_len {
            return bad("its round-off floor does not match the method");
        }
        let mut w = Work::new(n, opts.method);
        if let Some(k1) = &state.k1 {
            w.k[0].copy_from_slice(k1);
            w.k1_valid = true;
        }
        w.roundoff.floor = state.roundoff_floor;
        w.roundoff.prev_sq = state.roundoff_prev_sq;
        w.roundoff.probes = state.roundoff_probes;
        w.roundoff.since = state.roundoff_since;
        Ok(Stepper {
            sys,
            opts: opts.clone(),
            t: state.t,
            y: state.y,
            t_end: state.t_end,
            stop_time: state.stop_time,
            h: state.h,
            last_rejected: state.last_rejected,
            attempts: state.attempts,
            w,
            ev: EventWork::new(if ne > 0 { n } else { 0 }, ne),
            n_events: ne,
            g_old: state.g,
            g_new: vec![0.0; ne],
            signs: state.signs,
            stats: state.stats,
            clipped_min: state.clipped_min,
            clipped_max: state.clipped_max,
            pending: state.pending,
            t_prev: state.t,
            h_last: 0.0,
            y_prev: vec![0.0; n],
            k1_prev: vec![0.0; n],
            has_last: false,
            interp: Interpolant::new(n, interp_rows(opts.method)),
            interp_ready: false,
            probe_evaluations: 0,
        })
    }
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
