//! True peaks of a run: extrema of scalar quantities of the state located
//! inside every accepted step, not only at its ends or at the output times.
//!
//! [`PeakTracker`] follows `m` scalars `s_i(y)` given by a [`Quantities`]
//! and keeps, per index, the running maximum (value and time), where asked
//! the running minimum, and where asked the intervals on which `s_i < 0`
//! (the slack intervals of tension-only elements, from their strains).
//! [`ModelQuantities`] are the quantities of a [`Model`] run — tensions,
//! strains, point speeds and, for a body on an orbit, libration angles — and
//! [`Peaks`] the report built from them.
//!
//! # Per accepted step
//! With the step `t₀ → t₁` (length `h`) and the state `y₁` at its end:
//!
//! 1. `s(y₁)` and the rates along the flow `ṡ(t₁) = (∂s/∂y)·f` with
//!    `f = f(t₁, y₁)` from [`Stepper::derivative`] (the next step's first
//!    stage, so it costs nothing). [`ModelQuantities`] has them in closed
//!    form ([`Quantities::eval_with_rates`]): an element's
//!    `dL/dt = (Δr·Δv)/L` from its end points' positions and velocities,
//!    its tension's `(EA/l)·dL/dt` (0 while a tension-only element is
//!    slack), its strain's `(dL/dt)/l`, a point's `d|v|²/dt = 2 v·a` with
//!    `a` the velocity map applied to the accelerations in `f` (linear, and
//!    independent of `q`, for a point system): **one evaluation of the
//!    quantities per step**, nothing else, no allocation. Quantities without
//!    closed forms (a test's closure; with a body, the speeds and the
//!    libration angles, whose rates would need the body's angular
//!    acceleration and the orbit's turning) take a central difference
//!    `(s(y₁ + εf) − s(y₁ − εf))/2ε` (two more evaluations, of those
//!    quantities only in [`ModelQuantities`]). The rates at `t₀` are the
//!    step before's, carried. A step that ended on an event (a kink of the
//!    force law) may see a rate jump there: its own rate at `t₁` is the one
//!    from inside the step ([`Quantities::rates_inside`]: a tension-only
//!    element that switched keeps the rate of its state at `t₀`; forces,
//!    hence accelerations, lengths and strains, are continuous there), and
//!    the one after the kink is carried into the next step; differenced
//!    quantities take one-sided second-order differences on each side
//!    instead (the located state is only `10⁻¹⁰ h` past the kink, so
//!    `y₁ − εf` is on the old side). After [`start`] and [`on_set_state`]
//!    nothing is carried: the next step takes its start rates at its start
//!    state with `f` evaluated there ([`Stepper::probe_derivative`]).
//! 2. The end values are candidates (a peak on a kink, at the start or at
//!    `t_end`).
//! 3. A maximum of `s_i` lies inside the step when `ṡ_i(t₀) > 0 > ṡ_i(t₁⁻)`
//!    (a minimum when `ṡ_i(t₀) < 0 < ṡ_i(t₁⁻)`, for the indices that track
//!    one). It is refined only if it could beat the running extremum of
//!    that index: the bound is the intersection of the tangent lines at the
//!    two ends, `U = s₀ + ṡ₀ τ` with `τ = (s₁ − s₀ − ṡ₁ h)/(ṡ₀ − ṡ₁)`. A
//!    concave function lies below both its tangents, so `U` bounds the
//!    maximum exactly when `s_i` is concave on the step; between a `+ → −`
//!    sign change on a step that resolves the motion `s_i` is a parabola up
//!    to `O(h³)`, and for a parabola `U` is twice as far above the larger
//!    end value as the true maximum (the tangents meet at mid-step at the
//!    height `s₀ + ṡ₀h/2`), so the cubic term would have to be as large as
//!    the quadratic one to make the bound fail — the step would not resolve
//!    `s_i` at all. When `τ ∉ [0, h]` the ends are inconsistent with a
//!    concave arc (noise, or a kink inside) and the loose bound
//!    `max(s₀, s₁) + max(|ṡ₀|, |ṡ₁|) h` is used. "Beat" means by more than
//!    `resolution_i + 0.01·rtol·|running|` ([`Quantities::resolution`], the
//!    integrator's `rtol`): a gain below 1 % of the integrator's own
//!    relative accuracy is none, and a quantity that is rounding noise (an
//!    out-of-plane angle of a planar motion) would otherwise bracket on
//!    every other step. A skipped bracket leaves the running extremum at
//!    most that margin short.
//! 4. Refinement, one search shared by all brackets of the step: at the
//!    interior [`nodes`] (`t₀ + {⅓, ⅔} h` for RKF45 and Dormand–Prince
//!    5(4), `t₀ + {¼, ½, ¾} h` for DOP853, whose steps are longer on the
//!    solution's time scale) the state is a real step of the method from
//!    `t₀` ([`Stepper::solve_at`], the integrator's own solution and
//!    accuracy; the dense output stands in if that step is not finite),
//!    with `f` there, and the quantities' values and rates are evaluated
//!    once for all indices (each value a candidate): **two (three) solves,
//!    `f` and evaluations per step that has a bracket, however many it
//!    has**. Each bracketed index then gets the Hermite interpolant of its
//!    values and rates at the four (five) nodes (degree 7 (9), in Newton
//!    form; `O(1)` work per index, no evaluation of the quantities), and
//!    each node interval where its rate changes sign the right way and
//!    whose tangent bound could still beat the running extremum is searched
//!    for the interpolant's extremum by Illinois to `10⁻¹² h`; its value is
//!    the candidate. Its error is the interpolation error of the real
//!    states' quantity, `|s⁽⁸⁾|h⁸·1.5·10⁻⁴/8! = 3.8·10⁻⁹ |s⁽⁸⁾|h⁸` (the
//!    largest `Π(x − x_j)²` over the doubled nodes of the unit step), with
//!    three nodes `|s⁽¹⁰⁾|h¹⁰·1.3·10⁻⁵/10! = 3.5·10⁻¹² |s⁽¹⁰⁾|h¹⁰`: for an
//!    oscillation `3.8·10⁻¹⁷` of its amplitude at `ωh = 0.1` (RKF45's
//!    steps resolve `ω` more finely than that), `3·10⁻¹⁵` at DOP853's
//!    `ωh ≈ 0.5`, far below the integration's error (measured: the located
//!    peaks of a pendulum agree with an exact output grid of `2·10⁻⁶ s` to
//!    5·10⁻¹³ (RKF45), 2·10⁻¹³ (Dormand–Prince), 9·10⁻¹² (DOP853), against
//!    3·10⁻¹⁰ allowed by the test; DOP853 with two nodes missed by
//!    3.8·10⁻¹⁰). A kink stepped across
//!    (the rate changes over one node interval by more than 4× its change
//!    over each neighbouring one; on a resolved smooth arc they agree to
//!    first order), and an interpolant outside `[larger end, U]` of its
//!    interval, take the tangents' meeting point instead, exact for two
//!    straight pieces. A step therefore costs `O(n)` whatever the number of
//!    brackets: one evaluation of the quantities (`O(n)`), and on a step
//!    with brackets two (three) solves, `f` and evaluations plus `O(1)` per
//!    bracket. (Before, every bracket had its own search on the dense output
//!    and its own solve, `O(n)` each: `O(n²)` a step when `O(n)` elements
//!    peak in it.)
//! 5. A sign change of an interval quantity without an event (a slack
//!    switch stepped across) is located as the root of the same
//!    interpolant when the step has a bracket to refine (its nodes are
//!    taken anyway); in a step without one, as the root of the cubic
//!    Hermite of the step's end values and rates, which costs no
//!    evaluation. Its error is `h⁴ max|s⁗|/384` over `|ṡ|`, and a step
//!    across a kink has `s̈` jump inside, so it is cruder than the nodes'
//!    (measured on the YES2-like run: about 10⁻³ of the step typically,
//!    slack totals within 2.5·10⁻³ of the nodes' location, the same
//!    counts), but a run that steps across its kinks resolves them no
//!    better: with them located as events, that run's slack totals differ
//!    from its step-across ones by 8 % (median over the elements). Taking
//!    the nodes for every switch cost three solves on 26 % of that run's
//!    steps: 3.2 M evaluations beside the integration's 5.9 M. The nodes'
//!    values were candidates too; without them a step's peaks change only
//!    where a node would have beaten the running extremum with no bracket
//!    able to (by less than its margin, 3, or in a step that does not
//!    resolve the quantity, "Limits"). A step with a bracket takes its
//!    nodes first, so its brackets and switches are located as before
//!    (the nodes only raise a running maximum, so no index that could not
//!    beat its own before them can after). Measured: the YES2-like run's
//!    peaks, every element's, are the same bits.
//!
//! # Choice of `ε`
//! `ε = 10⁻⁴ h_ref`, with `h_ref` the last step that was not shortened onto
//! an event or a stop time (the controller's own step, which tracks the
//! time scale `T` the solution is resolved on; an event step of 10⁻⁹ s
//! would make `ε` meaninglessly small). It serves only the quantities
//! without closed-form rates. A central difference errs by `ε²|s⃛|/6`
//! (truncation) plus `u·S/ε` (rounding, `u = 1.1·10⁻¹⁶`, `S` the size of
//! what `s` is computed from: `≈ |s|` for a speed or an angle): with steps
//! of `T/50 … T/200`, `ε ≈ 10⁻⁶ T`, both are `≲ 10⁻¹⁰ Δs/T`, and an error
//! `δṡ` of the rates moves the interpolant by `≲ 0.1·δṡ·h`, `~10⁻¹³ Δs`.
//! (The forward difference used before erred by `ε|s̈|/2`, `~10⁻⁶` of the
//! rate: good for signs, not for interpolation.)
//!
//! Limits: a step holding both a maximum and a minimum of the same index
//! with rates of one sign at its ends shows neither and is seen only
//! through its ends (and its nodes, if another index brackets) — it does
//! not resolve that quantity; two slack/taut switches of one element inside
//! one step likewise. A quantity that is NaN is never a candidate.
//!
//! # Deploying runs
//! With a deploying tether (`docs/deployment.md`) the state grows and
//! shrinks at births and captures. The quantities keep one slot per element
//! and point of the tether's whole capacity; [`ModelQuantities`] reads the
//! node count `n` from the state's length at every evaluation (as the
//! kernels do), and what does not exist with `n` nodes (element `k` of the
//! tether before its b-end node is born or after it is absorbed, the
//! nodes not deployed) is NaN, never a candidate, so each element's
//! running extremum is over its lifetime and kept across the events; an
//! element absorbed while slack closes its slack interval at the event.
//! Those slots are not looked at: [`Quantities::active`] gives the runs of
//! indices that exist (recomputed when the state's length changes), the
//! evaluation fills only them (the rest is one NaN fill) and the tracker's
//! candidates, brackets and switches visit only them, so a step costs
//! `O(n)` for the nodes deployed, not for the capacity. A mechanism's
//! state `[q, v, u]` has `u` after the velocities; `l̇₁ = u` is `f[nq − 2]`
//! as for the other laws.
//! The runtime shows the tracker the step that ends on an event before the
//! deployer replaces the state, then the new state ([`PeakTracker::on_set_state`]:
//! its values are candidates, the rates start afresh), and likewise at the
//! end of a programme piece (the rate `l̇₁` jumps there). The exit element
//! runs from node `n` (or `F`) to `E` whatever `n` was at the start. Its
//! tension and the newest element's depend on `l₁` (`q[nq − 2]`, rate
//! `l̇₁ = f[nq − 2]`) as well as on their lengths, and their closed-form
//! rates include it: the exit element's strain `ε = (D − l₁)/p(l₁)` has
//! `ε̇ = (Ḋ − l̇₁)/p − (D − l₁) p'(l₁) l̇₁/p²`, the newest element's
//! `ε = (L − l)/c`, `c = l + l₁ − p(l₁)`, has `ε̇ = L̇/c − (L − l)(1 − p') l̇₁/c²`,
//! tensions `EA ε̇` while taut. A brake's exit element is its boundary's
//! stretch, `N = T₀ + k u²` with `u = τ·v_n`, as in the samples:
//! `Ṅ = 2 k u u̇`, `u̇ = τ·a_n + (|v_n|² − u²)/D`, `a_n` from `f`. No central
//! differences. (The elastic tension is tracked, as `elements.csv` has it:
//! the exit dashpot's force is not part of it.)
//!
//! # Checkpoints
//! [`PeakTracker`] is `Serialize + Deserialize` as a [`TrackerState`]
//! (plain numbers and vectors, `None` where nothing was seen or a value was
//! not finite; no scratch): saved beside a
//! [`crate::integrate::StepperState`] and restored with it, the steps that
//! follow give the same peaks bit for bit (postcard keeps every bit; a JSON
//! text checkpoint needs `serde_json`'s `float_roundtrip`).
//!
//! [`start`]: PeakTracker::start
//! [`on_set_state`]: PeakTracker::on_set_state

use serde::{Deserialize, Serialize};
use tros_spec::attitude;
use tros_spec::{DeployerLaw, Law, PointKind, System};

use crate::deploy::DeployLayout;
use crate::integrate::{Method, OdeSystem, StepInfo, Stepper};
use crate::model::{ElementState, Model};

/// `ε / h_ref` of the differences along the flow, for the rates that have
/// no closed form (module docs).
pub const FLOW_STEP: f64 = 1e-4;
/// The interior nodes of a step's shared search, as fractions of the step
/// (module docs): two for RKF45 and Dormand–Prince 5(4), three for DOP853,
/// whose steps are longer on the solution's time scale.
pub fn nodes(method: Method) -> &'static [f64] {
    match method {
        Method::Dop853 => &[0.25, 0.5, 0.75],
        Method::Rkf45 | Method::Dopri5 => &[1.0 / 3.0, 2.0 / 3.0],
    }
}
/// Most interior nodes of any method.
const MAX_NODES: usize = 3;
/// A rate that changes over one node interval by more than this many times
/// its change over either neighbouring interval has a kink inside.
const KINK_RATIO: f64 = 4.0;
/// Root tolerance on a node interpolant, relative to the step (its
/// iterations cost no evaluation of the quantities).
const ROOT_TOL: f64 = 1e-12;
/// Iterations of one root search at most.
const MAX_ITERATIONS: usize = 60;
/// An extremum inside a step is refined only if its bound beats the running
/// one by more than this fraction of `rtol·|running|` (plus the quantity's
/// resolution): a gain below 1 % of the integrator's own relative accuracy
/// is not a gain.
const GAIN_REL: f64 = 1e-2;

/// Scalars of the state that a [`PeakTracker`] follows.
pub trait Quantities {
    /// Number of scalars `m`.
    fn len(&self) -> usize;
    /// Whether there are none.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Writes `s(y)` (length [`Quantities::len`]) into `out`.
    fn eval(&mut self, y: &[f64], out: &mut [f64]);
    /// The indices that exist in a state of `y_len` entries, as runs `a..b`
    /// into `runs`; all by default. The others are NaN in every evaluation
    /// of such a state (a deploying tether's elements not born), and the
    /// tracker does not look at them.
    fn active(&mut self, y_len: usize, runs: &mut Vec<(usize, usize)>) {
        let _ = y_len;
        runs.clear();
        runs.push((0, self.len()));
    }
    /// The values at a nearby point of the solution (the start of the step
    /// about to be examined), or `None` at the start of a run: quantities
    /// that are continuous only up to a branch (unwrapped angles) take the
    /// branch nearest to these. The tracker calls it before each step's
    /// evaluations, so such quantities need no state of their own.
    fn set_reference(&mut self, _values: Option<&[f64]>) {}
    /// Per quantity, the absolute change below which locating an extremum
    /// is not worth it (written into `out`, zero by default): a quantity
    /// that is rounding noise about a constant (an out-of-plane angle of a
    /// planar motion) has derivatives of random sign, and without a floor
    /// every other step would look like it holds an extremum.
    fn resolution(&self, out: &mut [f64]) {
        out.iter_mut().for_each(|r| *r = 0.0);
    }
    /// Writes `s(y)` into `out` and the rates along the flow `ṡ = (∂s/∂y)·f`
    /// into `rates` (`f = ẏ` at `y`) and returns true; or returns false
    /// (the default) having written nothing, and the tracker takes the
    /// rates from a central difference `(s(y + εf) − s(y − εf))/2ε`, two
    /// more evaluations. `eps` is that `ε`, for quantities that have closed
    /// forms for only some of their rates.
    fn eval_with_rates(
        &mut self,
        y: &[f64],
        f: &[f64],
        eps: f64,
        out: &mut [f64],
        rates: &mut [f64],
    ) -> bool {
        let _ = (y, f, eps, out, rates);
        false
    }
    /// After [`Quantities::eval_with_rates`] returned true at the end of a
    /// step that ended on an event: changes `rates` to the one-sided rates
    /// from inside the step, whose start had the values `start` (a quantity
    /// whose law kinks there, a tension-only element's tension, has another
    /// rate on each side). Nothing by default.
    fn rates_inside(&mut self, start: &[f64], rates: &mut [f64]) {
        let _ = (start, rates);
    }
}

/// A value and when it occurred.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Extremum {
    pub value: f64,
    pub t: f64,
}

/// The intervals on which a quantity was negative.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Intervals {
    /// Number of intervals (one open at the start or the end included).
    pub count: usize,
    /// Their total length (s).
    pub total: f64,
    /// The longest, and where it started and ended.
    pub longest: f64,
    pub longest_from: f64,
    pub longest_to: f64,
    /// Whether the quantity is negative now (an interval is open).
    pub open: bool,
    /// Start of the open interval.
    pub since: f64,
}

impl Intervals {
    fn open_at(&mut self, t: f64) {
        if !self.open {
            self.open = true;
            self.since = t;
            self.count += 1;
        }
    }
    fn close_at(&mut self, t: f64) {
        if self.open {
            let d = t - self.since;
            self.total += d;
            if d > self.longest || self.count == 1 {
                self.longest = d;
                self.longest_from = self.since;
                self.longest_to = t;
            }
            self.open = false;
        }
    }
    /// These intervals with an open one counted up to `t` (`open` stays
    /// set to say it had not ended).
    pub fn up_to(&self, t: f64) -> Intervals {
        let mut c = *self;
        if c.open {
            c.close_at(t);
            c.open = true;
        }
        c
    }
}

/// The work a tracker did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TrackerStats {
    /// Accepted steps examined.
    pub steps: u64,
    /// Evaluations of the quantities (all of them).
    pub evaluations: u64,
    /// Brackets refined (root searches run).
    pub refinements: u64,
    /// Real steps of the method taken to value a located extremum.
    pub solves: u64,
    /// Sign changes of interval quantities located on the dense output
    /// (those not marked by an event).
    pub switches_located: u64,
}

/// Buffers reused from step to step (no allocation per step).
#[derive(Debug, Clone, Default)]
struct Scratch {
    y: Vec<f64>,
    y2: Vec<f64>,
    f: Vec<f64>,
    s1: Vec<f64>,
    sp: Vec<f64>,
    sm: Vec<f64>,
    dl: Vec<f64>,
    dr: Vec<f64>,
    /// Values and rates at the interior nodes of the step, node `j` at
    /// `j·m .. (j + 1)·m`.
    node_s: Vec<f64>,
    node_r: Vec<f64>,
    nodes: NodeState,
    /// The interior nodes of the current step's method.
    node_times: &'static [f64],
    /// The Hermite interpolant of one quantity: doubled nodes, Newton
    /// coefficients.
    z: Vec<f64>,
    c: Vec<f64>,
    /// The state length the active sets below are for.
    active_len: Option<usize>,
    /// [`Quantities::active`]; its intersection with the minima's runs; the
    /// interval slots whose quantity is active.
    active: Vec<(usize, usize)>,
    active_min: Vec<(usize, usize)>,
    active_intervals: Vec<usize>,
    /// The step's brackets that could beat their running extrema before
    /// any interior node was seen: `(index, max)`.
    brackets: Vec<(usize, bool)>,
}

/// One index's values, slopes and nodes over a step (the first `len`).
struct NodeData {
    x: [f64; MAX_NODES + 2],
    v: [f64; MAX_NODES + 2],
    d: [f64; MAX_NODES + 2],
    len: usize,
}

/// Whether the interior nodes of the current step were taken.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
enum NodeState {
    #[default]
    NotYet,
    Taken,
    /// No dense output and no real step: none can be.
    Unavailable,
}

/// Scratch carries no state: every tracker's is equal to every other's.
impl PartialEq for Scratch {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Scratch {
    fn ensure(&mut self, n: usize, m: usize) {
        for v in [&mut self.y, &mut self.y2, &mut self.f] {
            if v.len() != n {
                v.resize(n, 0.0);
            }
        }
        for v in [
            &mut self.s1,
            &mut self.sp,
            &mut self.sm,
            &mut self.dl,
            &mut self.dr,
        ] {
            if v.len() != m {
                v.resize(m, 0.0);
            }
        }
        for v in [&mut self.node_s, &mut self.node_r] {
            if v.len() != MAX_NODES * m {
                v.resize(MAX_NODES * m, 0.0);
            }
        }
    }
}

/// Running extrema of `m` quantities over a run, located inside every
/// accepted step (module docs). Serialised as a [`TrackerState`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(into = "TrackerState", try_from = "TrackerState")]
pub struct PeakTracker {
    m: usize,
    track_min: Vec<bool>,
    /// The indices with `track_min`, and as runs `a..b` of consecutive ones.
    min_index: Vec<usize>,
    min_runs: Vec<(usize, usize)>,
    /// Running maxima and their times (`−∞` before any value), running
    /// minima (`+∞`; only those of `min_index` are kept up to date).
    hi: Vec<f64>,
    hi_t: Vec<f64>,
    lo: Vec<f64>,
    lo_t: Vec<f64>,
    /// [`Quantities::resolution`], taken at [`PeakTracker::start`].
    resolution: Vec<f64>,
    /// Quantity index of each interval slot, and its intervals.
    interval_index: Vec<usize>,
    intervals: Vec<Intervals>,
    /// Slot of each quantity (`m` long).
    interval_slot: Vec<Option<usize>>,
    /// Quantity index whose sign event `k` marks.
    event_index: Vec<Option<usize>>,
    started: bool,
    /// Time, values and (if `d_valid`) time derivatives at the last step end.
    t: f64,
    s: Vec<f64>,
    d: Vec<f64>,
    d_valid: bool,
    /// The last step not shortened onto an event or a stop time.
    h_ref: f64,
    stats: TrackerStats,
    w: Scratch,
}

/// The serialised form of a [`PeakTracker`]: finite numbers only where the
/// quantities were finite (no sentinels), no scratch buffers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackerState {
    pub len: usize,
    /// Indices whose minimum is tracked.
    pub track_min: Vec<usize>,
    pub max: Vec<Option<Extremum>>,
    /// Minima of the `track_min` indices, in that order.
    pub min: Vec<Option<Extremum>>,
    /// Quantity index of each interval record, and the records.
    pub interval_index: Vec<usize>,
    pub intervals: Vec<Intervals>,
    pub event_index: Vec<Option<usize>>,
    pub resolution: Vec<f64>,
    pub started: bool,
    pub t: f64,
    /// Values and time derivatives at `t` (`None` where not finite).
    pub s: Vec<Option<f64>>,
    pub d: Vec<Option<f64>>,
    pub d_valid: bool,
    pub h_ref: f64,
    pub stats: TrackerStats,
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

impl From<PeakTracker> for TrackerState {
    fn from(p: PeakTracker) -> Self {
        let ext = |v: f64, t: f64| v.is_finite().then_some(Extremum { value: v, t });
        TrackerState {
            len: p.m,
            max: (0..p.m).map(|i| ext(p.hi[i], p.hi_t[i])).collect(),
            min: p
                .min_index
                .iter()
                .map(|&i| ext(p.lo[i], p.lo_t[i]))
                .collect(),
            track_min: p.min_index,
            interval_index: p.interval_index,
            intervals: p.intervals,
            event_index: p.event_index,
            resolution: p.resolution,
            started: p.started,
            t: p.t,
            s: p.s.into_iter().map(finite).collect(),
            d: p.d.into_iter().map(finite).collect(),
            d_valid: p.d_valid,
            h_ref: p.h_ref,
            stats: p.stats,
        }
    }
}

impl TryFrom<TrackerState> for PeakTracker {
    type Error = String;
    fn try_from(st: TrackerState) -> Result<Self, String> {
        let m = st.len;
        let bad = |what: &str| Err(format!("peak tracker state: {what}"));
        if st.max.len() != m || st.s.len() != m || st.d.len() != m || st.resolution.len() != m {
            return bad("its vectors differ in length");
        }
        if st.track_min.len() != st.min.len() || st.track_min.iter().any(|&i| i >= m) {
            return bad("its minima do not match their indices");
        }
        if st.interval_index.len() != st.intervals.len()
            || st.interval_index.iter().any(|&i| i >= m)
            || st.event_index.iter().flatten().any(|&i| i >= m)
        {
            return bad("its intervals do not match their indices");
        }
        let mut p = PeakTracker::new(m, &st.track_min);
        for (i, e) in st.max.iter().enumerate() {
            if let Some(e) = e {
                (p.hi[i], p.hi_t[i]) = (e.value, e.t);
            }
        }
        for (&i, e) in st.track_min.iter().zip(&st.min) {
            if let Some(e) = e {
                (p.lo[i], p.lo_t[i]) = (e.value, e.t);
            }
        }
        p.track_negative_intervals(&st.interval_index, st.event_index);
        p.intervals = st.intervals;
        p.resolution = st.resolution;
        p.started = st.started;
        p.t = st.t;
        p.s = st.s.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect();
        p.d = st.d.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect();
        p.d_valid = st.d_valid;
        p.h_ref = st.h_ref;
        p.stats = st.stats;
        Ok(p)
    }
}

/// Illinois' next point in `(a, b)`: the secant root, or the midpoint when
/// that falls outside.
fn secant(a: f64, fa: f64, b: f64, fb: f64) -> f64 {
    let c = b - fb * (b - a) / (fb - fa);
    if c > a && c < b {
        c
    } else {
        0.5 * (a + b)
    }
}

/// The intersection `(τ, U)` of the tangent lines at the two ends of an arc
/// of length `h` (values `s0`, `s1`, rates `d0`, `d1`), when it lies over
/// the arc: a concave arc (convex for a minimum) lies between its larger
/// end value and `U` (module docs).
fn tangent_meet(s0: f64, d0: f64, s1: f64, d1: f64, h: f64) -> Option<(f64, f64)> {
    let tau = (s1 - s0 - d1 * h) / (d0 - d1);
    (0.0..=h).contains(&tau).then_some((tau, s0 + d0 * tau))
}

/// Whether an extremum inside a step could beat the running one, `current`,
/// by more than `margin` (tangent bound, module docs). `max` for a maximum
/// (`d0 > 0 > d1`), else a minimum.
#[allow(clippy::too_many_arguments)]
fn could_beat(
    current: f64,
    margin: f64,
    max: bool,
    s0: f64,
    d0: f64,
    s1: f64,
    d1: f64,
    h: f64,
) -> bool {
    if !current.is_finite() {
        return true;
    }
    let bound = match tangent_meet(s0, d0, s1, d1, h) {
        Some((_, u)) => u,
        // Ends inconsistent with a concave arc: the loose bound of the
        // steeper tangent over the whole step.
        None if max => s0.max(s1) + d0.abs().max(d1.abs()) * h,
        None => s0.min(s1) - d0.abs().max(d1.abs()) * h,
    };
    if max {
        bound > current + margin
    } else {
        bound < current - margin
    }
}

/// The Hermite interpolant of values `v` and slopes `d` at the nodes `x`, in
/// Newton form on the doubled nodes: `z` (the nodes, each twice) and the
/// divided differences `c`, both `2·x.len()` long.
fn hermite(x: &[f64], v: &[f64], d: &[f64], z: &mut [f64], c: &mut [f64]) {
    let n = 2 * x.len();
    for k in 0..x.len() {
        (z[2 * k], z[2 * k + 1]) = (x[k], x[k]);
        (c[2 * k], c[2 * k + 1]) = (v[k], v[k]);
    }
    // First order (top down, so c[i − 1] is still a value): the slope at a
    // doubled node, else the difference quotient.
    for i in (1..n).rev() {
        c[i] = if i % 2 == 1 {
            d[i / 2]
        } else {
            (c[i] - c[i - 1]) / (z[i] - z[i - 1])
        };
    }
    for j in 2..n {
        for i in (j..n).rev() {
            c[i] = (c[i] - c[i - 1]) / (z[i] - z[i - j]);
        }
    }
}

/// `(p(x), p'(x))` of the Newton form `z`, `c` (nested multiplication).
fn newton_eval(z: &[f64], c: &[f64], x: f64) -> (f64, f64) {
    let n = c.len();
    let (mut p, mut dp) = (c[n - 1], 0.0);
    for k in (0..n - 1).rev() {
        dp = dp * (x - z[k]) + p;
        p = p * (x - z[k]) + c[k];
    }
    (p, dp)
}

/// A root of `g` between `a` and `b` (`g(a)`, `g(b)` of opposite signs) by
/// Illinois, to `tol`.
fn illinois(
    mut g: impl FnMut(f64) -> f64,
    mut a: f64,
    mut fa: f64,
    mut b: f64,
    mut fb: f64,
    tol: f64,
) -> f64 {
    let mut side = 0i8;
    for _ in 0..MAX_ITERATIONS {
        if b - a <= tol {
            break;
        }
        let c = secant(a, fa, b, fb);
        let fc = g(c);
        if fc == 0.0 || fc.is_nan() {
            return c;
        }
        if (fc < 0.0) == (fa < 0.0) {
            (a, fa) = (c, fc);
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        } else {
            (b, fb) = (c, fc);
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        }
    }
    secant(a, fa, b, fb)
}

/// `s(y + λ f)` into `out`.
fn eval_along<Q: Quantities + ?Sized>(
    quantities: &mut Q,
    y: &[f64],
    f: &[f64],
    lambda: f64,
    y2: &mut [f64],
    out: &mut [f64],
) {
    for ((y2, y), f) in y2.iter_mut().zip(y).zip(f) {
        *y2 = y + lambda * f;
    }
    quantities.eval(y2, out);
}

/// Values into `s` and rates along `f` into `r` at `y`: the quantities'
/// closed forms, else a central difference `(s(y + εf) − s(y − εf))/2ε`
/// (module docs). Returns the number of evaluations and whether the rates
/// are closed forms.
#[allow(clippy::too_many_arguments)]
fn values_and_rates<Q: Quantities + ?Sized>(
    quantities: &mut Q,
    y: &[f64],
    f: &[f64],
    eps: f64,
    s: &mut [f64],
    r: &mut [f64],
    y2: &mut [f64],
    sm: &mut [f64],
) -> (u64, bool) {
    if quantities.eval_with_rates(y, f, eps, s, r) {
        return (1, true);
    }
    quantities.eval(y, s);
    eval_along(quantities, y, f, eps, y2, r);
    eval_along(quantities, y, f, -eps, y2, sm);
    let inv = 0.5 / eps;
    for (r, sm) in r.iter_mut().zip(sm.iter()) {
        *r = (*r - sm) * inv;
    }
    (3, false)
}

impl PeakTracker {
    /// A tracker of `len` quantities, with minima for the indices in
    /// `track_min` (maxima for all).
    pub fn new(len: usize, track_min: &[usize]) -> Self {
        let mut tm = vec![false; len];
        for &i in track_min {
            tm[i] = true;
        }
        let min_index: Vec<usize> = (0..len).filter(|&i| tm[i]).collect();
        let min_runs = runs_of(min_index.iter().copied());
        PeakTracker {
            m: len,
            min_index,
            min_runs,
            track_min: tm,
            hi: vec![f64::NEG_INFINITY; len],
            hi_t: vec![0.0; len],
            lo: vec![f64::INFINITY; len],
            lo_t: vec![0.0; len],
            resolution: vec![0.0; len],
            interval_index: Vec::new(),
            intervals: Vec::new(),
            interval_slot: vec![None; len],
            event_index: Vec::new(),
            started: false,
            t: 0.0,
            s: vec![0.0; len],
            d: vec![0.0; len],
            d_valid: false,
            h_ref: 0.0,
            stats: TrackerStats::default(),
            w: Scratch::default(),
        }
    }

    /// Also records the intervals on which each quantity in `indices` is
    /// negative. `event_index[k]` is the quantity whose sign change event
    /// `k` of the integrated system marks (`StepInfo::event`): such a switch
    /// takes the event's time; a sign change without an event (events not
    /// located, or two in one step) is located on the dense output.
    pub fn track_negative_intervals(&mut self, indices: &[usize], event_index: Vec<Option<usize>>) {
        for &i in indices {
            if self.interval_slot[i].is_none() {
                self.interval_slot[i] = Some(self.interval_index.len());
                self.interval_index.push(i);
                self.intervals.push(Intervals::default());
            }
        }
        self.event_index = event_index;
    }

    /// Number of quantities.
    pub fn len(&self) -> usize {
        self.m
    }
    /// Whether it tracks no quantity.
    pub fn is_empty(&self) -> bool {
        self.m == 0
    }
    /// Time of the last state seen.
    pub fn t(&self) -> f64 {
        self.t
    }
    /// The work done so far.
    pub fn stats(&self) -> TrackerStats {
        self.stats
    }
    /// Running maximum of quantity `i`.
    pub fn max(&self, i: usize) -> Option<Extremum> {
        (self.hi[i] > f64::NEG_INFINITY).then(|| Extremum {
            value: self.hi[i],
            t: self.hi_t[i],
        })
    }
    /// Running minimum of quantity `i` (`None` unless asked for in
    /// [`PeakTracker::new`]).
    pub fn min(&self, i: usize) -> Option<Extremum> {
        (self.track_min[i] && self.lo[i] < f64::INFINITY).then(|| Extremum {
            value: self.lo[i],
            t: self.lo_t[i],
        })
    }
    /// The negative intervals of quantity `i` so far, an open one counted
    /// up to the last state ([`PeakTracker::t`]); `None` if not tracked.
    pub fn intervals(&self, i: usize) -> Option<Intervals> {
        self.interval_slot[i].map(|k| self.intervals[k].up_to(self.t))
    }

    /// Starts (or restarts) tracking at `(t0, y0)`: the extrema and
    /// intervals are reset, the values at `t0` are the first candidates.
    pub fn start<Q: Quantities + ?Sized>(&mut self, t0: f64, y0: &[f64], quantities: &mut Q) {
        assert_eq!(
            quantities.len(),
            self.m,
            "quantities and tracker differ in length"
        );
        self.hi.iter_mut().for_each(|e| *e = f64::NEG_INFINITY);
        self.lo.iter_mut().for_each(|e| *e = f64::INFINITY);
        self.intervals
            .iter_mut()
            .for_each(|i| *i = Intervals::default());
        self.stats = TrackerStats::default();
        self.h_ref = 0.0;
        self.started = false;
        quantities.resolution(&mut self.resolution);
        quantities.set_reference(None);
        self.restart(t0, y0, quantities);
    }

    /// The state was replaced at `t` (an impulse, a changed system): the
    /// extrema are kept, the new state's values are candidates, the
    /// derivative history starts afresh.
    pub fn on_set_state<Q: Quantities + ?Sized>(&mut self, t: f64, y: &[f64], quantities: &mut Q) {
        if self.started {
            quantities.set_reference(Some(&self.s));
        }
        self.restart(t, y, quantities);
    }

    fn restart<Q: Quantities + ?Sized>(&mut self, t: f64, y: &[f64], quantities: &mut Q) {
        self.w.ensure(y.len(), self.m);
        self.update_active(y.len(), quantities);
        let mut s = std::mem::take(&mut self.s);
        s.resize(self.m, 0.0);
        quantities.eval(y, &mut s);
        self.stats.evaluations += 1;
        self.candidates(t, &s);
        // Every slot, active or not: one no longer there closes here.
        for (k, &i) in self.interval_index.iter().enumerate() {
            let iv = &mut self.intervals[k];
            let below = s[i] < 0.0;
            if !self.started {
                if below {
                    iv.open_at(t);
                }
            } else if below && !iv.open {
                iv.open_at(t);
            } else if (s[i] > 0.0 || s[i].is_nan()) && iv.open {
                // Non-negative again, or no longer there (NaN: a deployed
                // element absorbed at an event).
                iv.close_at(t);
            }
        }
        self.s = s;
        self.t = t;
        self.d_valid = false;
        self.started = true;
    }

    /// The active sets for states of `y_len` entries
    /// ([`Quantities::active`]), when they are not those already.
    fn update_active<Q: Quantities + ?Sized>(&mut self, y_len: usize, quantities: &mut Q) {
        let w = &mut self.w;
        if w.active_len == Some(y_len) {
            return;
        }
        quantities.active(y_len, &mut w.active);
        w.active_min.clear();
        for &(a, b) in &w.active {
            for &(c, d) in &self.min_runs {
                let (lo, hi) = (a.max(c), b.min(d));
                if lo < hi {
                    w.active_min.push((lo, hi));
                }
            }
        }
        w.active_min.sort_unstable();
        let active = &w.active;
        let is_active = |i: usize| active.iter().any(|&(a, b)| (a..b).contains(&i));
        w.active_intervals.clear();
        w.active_intervals
            .extend((0..self.interval_index.len()).filter(|&k| is_active(self.interval_index[k])));
        w.active_len = Some(y_len);
    }

    /// Offers `s` at `t` to every running extremum of the active indices.
    fn candidates(&mut self, t: f64, s: &[f64]) {
        // NaN never compares greater or less: it is never a candidate.
        for &(a, b) in &self.w.active {
            let hi = self.hi[a..b].iter_mut().zip(&mut self.hi_t[a..b]);
            for ((e, et), &v) in hi.zip(&s[a..b]) {
                if v > *e {
                    (*e, *et) = (v, t);
                }
            }
        }
        for &(a, b) in &self.w.active_min {
            let lo = self.lo[a..b].iter_mut().zip(&mut self.lo_t[a..b]);
            for ((e, et), &v) in lo.zip(&s[a..b]) {
                if v < *e {
                    (*e, *et) = (v, t);
                }
            }
        }
    }

    /// Examines the step `info` just accepted by `stepper` (module docs).
    /// Call it after every accepted step, before anything else moves the
    /// stepper (its dense output and [`Stepper::solve_at`] must still be
    /// those of this step).
    pub fn on_step<S: OdeSystem, Q: Quantities + ?Sized>(
        &mut self,
        stepper: &mut Stepper<S>,
        info: &StepInfo,
        quantities: &mut Q,
    ) {
        assert_eq!(
            quantities.len(),
            self.m,
            "quantities and tracker differ in length"
        );
        if !self.started {
            let y = stepper.y().to_vec();
            self.start(info.t, &y, quantities);
            return;
        }
        let (t0, t1) = (info.t_start, info.t);
        let span = t1 - t0;
        let n = stepper.y().len();
        self.w.ensure(n, self.m);
        self.update_active(n, quantities);
        self.w.nodes = NodeState::NotYet;
        self.stats.steps += 1;
        if span <= 0.0 || span.is_nan() {
            // Nothing between the ends: the end is a candidate.
            let mut s1 = std::mem::take(&mut self.w.s1);
            quantities.set_reference(Some(&self.s));
            quantities.eval(stepper.y(), &mut s1);
            self.stats.evaluations += 1;
            self.candidates(t1, &s1);
            self.w.s1 = s1;
            return;
        }
        if t0 != self.t {
            // Not the step after the last one seen (a step was not shown to
            // the tracker): restart from this step's start on its dense
            // output.
            if stepper.interpolate(t0, &mut self.w.y) {
                let y = std::mem::take(&mut self.w.y);
                self.on_set_state(t0, &y, quantities);
                self.w.y = y;
            }
        }
        if self.h_ref == 0.0 || (info.event.is_none() && !info.landed) {
            self.h_ref = span;
        }
        let eps = FLOW_STEP * self.h_ref;
        quantities.set_reference(Some(&self.s));
        let w = &mut self.w;

        // The start rates, when none were carried: at the step's start
        // (the dense output there is the start state) with `f` there.
        if !self.d_valid {
            if stepper.interpolate(t0, &mut w.y) {
                stepper.probe_derivative(t0, &w.y, &mut w.f);
                let mut s0 = std::mem::take(&mut w.s1);
                let (evaluations, _) = values_and_rates(
                    quantities,
                    &w.y,
                    &w.f,
                    eps,
                    &mut s0,
                    &mut self.d,
                    &mut w.y2,
                    &mut w.sm,
                );
                w.s1 = s0;
                self.stats.evaluations += evaluations;
            } else {
                self.d.iter_mut().for_each(|d| *d = 0.0);
            }
            self.d_valid = true;
        }

        // The end: values, and rates along the flow.
        w.f.copy_from_slice(stepper.derivative());
        let y1 = stepper.y();
        let event = info.event.is_some();
        if quantities.eval_with_rates(y1, &w.f, eps, &mut w.s1, &mut w.dr) {
            self.stats.evaluations += 1;
            if event {
                // The rates from inside the step, which differ at a kink.
                w.dl.copy_from_slice(&w.dr);
                quantities.rates_inside(&self.s, &mut w.dl);
            }
        } else if event {
            // A kink may sit at t₁: one-sided second-order differences,
            // `dr` from after it, `dl` from before (the located state is only
            // `10⁻¹⁰ h` past it, so `y₁ − εf` is on the old side).
            quantities.eval(y1, &mut w.s1);
            eval_along(quantities, y1, &w.f, eps, &mut w.y2, &mut w.sp);
            eval_along(quantities, y1, &w.f, 2.0 * eps, &mut w.y2, &mut w.dr);
            eval_along(quantities, y1, &w.f, -eps, &mut w.y2, &mut w.sm);
            eval_along(quantities, y1, &w.f, -2.0 * eps, &mut w.y2, &mut w.dl);
            self.stats.evaluations += 5;
            let inv = 0.5 / eps;
            for (((dr, dl), (sp, sm)), s) in
                w.dr.iter_mut()
                    .zip(w.dl.iter_mut())
                    .zip(w.sp.iter().zip(&w.sm))
                    .zip(&w.s1)
            {
                *dr = (4.0 * sp - 3.0 * s - *dr) * inv;
                *dl = (3.0 * s - 4.0 * sm + *dl) * inv;
            }
        } else {
            let (evaluations, _) = values_and_rates(
                quantities, y1, &w.f, eps, &mut w.s1, &mut w.dr, &mut w.y2, &mut w.sm,
            );
            self.stats.evaluations += evaluations;
        }
        if !event {
            // One rate at t₁: `dl` is it (swapped back below).
            std::mem::swap(&mut w.dl, &mut w.dr);
        }

        let s1 = std::mem::take(&mut self.w.s1);
        self.candidates(t1, &s1);
        self.w.s1 = s1;
        let gain = GAIN_REL * stepper.options().rtol;
        self.find_brackets(span, gain);
        self.switches(stepper, info, quantities, eps);
        self.refine(stepper, t0, span, gain, eps, quantities);

        // Carry the end into the next step.
        std::mem::swap(&mut self.s, &mut self.w.s1);
        if info.event.is_some() {
            std::mem::swap(&mut self.d, &mut self.w.dr);
        } else {
            std::mem::swap(&mut self.d, &mut self.w.dl);
        }
        self.t = t1;
    }

    /// The real states of the method at the interior [`nodes`] of the step
    /// `t0 → t0 + h` ([`Stepper::solve_at`], the dense output where that is
    /// not finite), their values and rates into `w.node_s`, `w.node_r`, each
    /// a candidate: taken once per step, on first need, for all indices.
    /// False if there are none.
    fn ensure_nodes<S: OdeSystem, Q: Quantities + ?Sized>(
        &mut self,
        stepper: &mut Stepper<S>,
        quantities: &mut Q,
        (t0, h, eps): (f64, f64, f64),
    ) -> bool {
        match self.w.nodes {
            NodeState::Taken => return true,
            NodeState::Unavailable => return false,
            NodeState::NotYet => {}
        }
        let m = self.m;
        self.w.node_times = nodes(stepper.options().method);
        let mut node_s = std::mem::take(&mut self.w.node_s);
        let mut node_r = std::mem::take(&mut self.w.node_r);
        let mut ok = true;
        for (j, c) in nodes(stepper.options().method).iter().enumerate() {
            let t = t0 + c * h;
            let w = &mut self.w;
            let solved = stepper.solve_at(t, &mut w.y) && w.y.iter().all(|v| v.is_finite());
            if !solved && !stepper.interpolate(t, &mut w.y) {
                ok = false;
                break;
            }
            self.stats.solves += u64::from(solved);
            stepper.probe_derivative(t, &w.y, &mut w.f);
            let (s, r) = (
                &mut node_s[j * m..(j + 1) * m],
                &mut node_r[j * m..(j + 1) * m],
            );
            let (evaluations, _) =
                values_and_rates(quantities, &w.y, &w.f, eps, s, r, &mut w.y2, &mut w.sm);
            self.stats.evaluations += evaluations;
            self.candidates(t, s);
        }
        self.w.node_s = node_s;
        self.w.node_r = node_r;
        self.w.nodes = if ok {
            NodeState::Taken
        } else {
            NodeState::Unavailable
        };
        ok
    }

    /// Index `i`'s values and rates at the step's nodes `0, nodes…, 1`
    /// (fractions of the step `h`; at its ends alone unless `interior`),
    /// rates as slopes in that variable, in the first `k` entries.
    fn node_data(&self, i: usize, h: f64, interior: bool) -> NodeData {
        let m = self.m;
        let inner = if interior { self.w.node_times } else { &[] };
        let k = inner.len() + 1;
        let mut nd = NodeData {
            x: [0.0; MAX_NODES + 2],
            v: [0.0; MAX_NODES + 2],
            d: [0.0; MAX_NODES + 2],
            len: k + 1,
        };
        nd.x[1..k].copy_from_slice(inner);
        nd.x[k] = 1.0;
        (nd.v[0], nd.d[0]) = (self.s[i], self.d[i] * h);
        for j in 0..inner.len() {
            (nd.v[j + 1], nd.d[j + 1]) = (self.w.node_s[j * m + i], self.w.node_r[j * m + i] * h);
        }
        (nd.v[k], nd.d[k]) = (self.w.s1[i], self.w.dl[i] * h);
        nd
    }

    /// Sign changes of the interval quantities over the step `t → t1`
    /// (values `self.s` → `w.s1`), located on the nodes when the step has
    /// them or a bracket of it will need them, else on the step's ends
    /// (module docs, 5).
    fn switches<S: OdeSystem, Q: Quantities + ?Sized>(
        &mut self,
        stepper: &mut Stepper<S>,
        info: &StepInfo,
        quantities: &mut Q,
        eps: f64,
    ) {
        let evented = info
            .event
            .and_then(|k| self.event_index.get(k).copied().flatten());
        let (t0, h) = (info.t_start, info.t - info.t_start);
        for j in 0..self.w.active_intervals.len() {
            let k = self.w.active_intervals[j];
            let i = self.interval_index[k];
            let s1 = self.w.s1[i];
            let was = self.intervals[k].open;
            let marked = evented == Some(i);
            let now = if s1 < 0.0 {
                true
            } else if s1 > 0.0 {
                false
            } else if marked {
                !was
            } else {
                was
            };
            if now == was {
                continue;
            }
            let ts = if marked {
                info.t
            } else {
                self.stats.switches_located += 1;
                let interior = match self.w.nodes {
                    NodeState::NotYet => !self.w.brackets.is_empty(),
                    NodeState::Taken => true,
                    NodeState::Unavailable => false,
                };
                if !interior {
                    t0 + h * self.zero_on_nodes(i, h, now, false)
                } else if self.ensure_nodes(stepper, quantities, (t0, h, eps)) {
                    t0 + h * self.zero_on_nodes(i, h, now, true)
                } else {
                    info.t
                }
            };
            let iv = &mut self.intervals[k];
            if now {
                iv.open_at(ts);
            } else {
                iv.close_at(ts);
            }
        }
    }

    /// Where (as a fraction of the step) index `i` turns negative
    /// (`negative`) or non-negative on the Hermite interpolant of its node
    /// values and rates (with the `interior` nodes, or the ends alone): the
    /// first node interval with that sign change, the step's end if none has
    /// it.
    fn zero_on_nodes(&mut self, i: usize, h: f64, negative: bool, interior: bool) -> f64 {
        let nd = self.node_data(i, h, interior);
        let (x, v, d) = (&nd.x[..nd.len], &nd.v[..nd.len], &nd.d[..nd.len]);
        let Some(k) =
            (0..x.len() - 1).find(|&k| (v[k] < 0.0) != negative && (v[k + 1] < 0.0) == negative)
        else {
            return 1.0;
        };
        if v[k + 1] == 0.0 || !v.iter().chain(d).all(|u| u.is_finite()) {
            return x[k + 1];
        }
        let w = &mut self.w;
        w.z.resize(2 * x.len(), 0.0);
        w.c.resize(2 * x.len(), 0.0);
        hermite(x, v, d, &mut w.z, &mut w.c);
        let (z, c) = (&w.z, &w.c);
        illinois(
            |u| newton_eval(z, c, u).0,
            x[k],
            v[k],
            x[k + 1],
            v[k + 1],
            ROOT_TOL,
        )
    }

    /// Whether index `i` has an extremum inside the step (of length `h`)
    /// that could beat its running one (module docs, 3): `Some(max)`.
    fn bracket(&self, i: usize, h: f64, gain: f64) -> Option<bool> {
        let (d0, d1) = (self.d[i], self.w.dl[i]);
        if d0 * d1 >= 0.0 {
            return None;
        }
        let max = if d0 > 0.0 && d1 < 0.0 {
            true
        } else if self.track_min[i] && d0 < 0.0 && d1 > 0.0 {
            false
        } else {
            return None;
        };
        let (s0, s1) = (self.s[i], self.w.s1[i]);
        let current = if max { self.hi[i] } else { self.lo[i] };
        let margin = self.resolution[i] + gain * current.abs();
        could_beat(current, margin, max, s0, d0, s1, d1, h).then_some(max)
    }

    /// The step's brackets that could beat their running extrema now, into
    /// `w.brackets`. The interior nodes' values, once taken, only raise a
    /// running maximum (lower a minimum), so no other index can qualify
    /// later in the step.
    fn find_brackets(&mut self, h: f64, gain: f64) {
        let mut brackets = std::mem::take(&mut self.w.brackets);
        brackets.clear();
        for &(a, b) in &self.w.active {
            for i in a..b {
                // Most steps hold no sign change of any rate: the cheap test
                // first.
                if self.d[i] * self.w.dl[i] < 0.0 {
                    if let Some(max) = self.bracket(i, h, gain) {
                        brackets.push((i, max));
                    }
                }
            }
        }
        self.w.brackets = brackets;
    }

    /// Extrema inside the step `t0 → t0 + h` (module docs, 3 and 4).
    fn refine<S: OdeSystem, Q: Quantities + ?Sized>(
        &mut self,
        stepper: &mut Stepper<S>,
        t0: f64,
        h: f64,
        gain: f64,
        eps: f64,
        quantities: &mut Q,
    ) {
        // The brackets worth refining, asked again: the nodes (taken once
        // for all) may have raised the running extremum.
        let mut taken = false;
        for k in 0..self.w.brackets.len() {
            let i = self.w.brackets[k].0;
            let Some(max) = self.bracket(i, h, gain) else {
                continue;
            };
            if !taken {
                if !self.ensure_nodes(stepper, quantities, (t0, h, eps)) {
                    return;
                }
                taken = true;
            }
            self.stats.refinements += 1;
            self.refine_index(i, max, t0, h, gain);
        }
    }

    /// The extrema of index `i` (maxima if `max`, else minima) between the
    /// step's nodes: each node interval whose rates change sign the right
    /// way and whose tangent bound could beat the running extremum is
    /// searched on the Hermite interpolant of the node values and rates
    /// (module docs, 4). No evaluation of the quantities.
    fn refine_index(&mut self, i: usize, max: bool, t0: f64, h: f64, gain: f64) {
        let nd = self.node_data(i, h, true);
        let (x, v, d) = (&nd.x[..nd.len], &nd.v[..nd.len], &nd.d[..nd.len]);
        if !v.iter().chain(d).all(|u| u.is_finite()) {
            return;
        }
        let mut built = false;
        for k in 0..x.len() - 1 {
            let (da, db) = (d[k], d[k + 1]);
            let turns = if max {
                da > 0.0 && db < 0.0
            } else {
                da < 0.0 && db > 0.0
            };
            if !turns {
                continue;
            }
            let current = if max { self.hi[i] } else { self.lo[i] };
            let margin = self.resolution[i] + gain * current.abs();
            let dx = x[k + 1] - x[k];
            // Slopes per unit of x: the bound in the same variable.
            if !could_beat(current, margin, max, v[k], da, v[k + 1], db, dx) {
                continue;
            }
            let w = &mut self.w;
            if !built {
                w.z.resize(2 * x.len(), 0.0);
                w.c.resize(2 * x.len(), 0.0);
                hermite(x, v, d, &mut w.z, &mut w.c);
                built = true;
            }
            let (z, c) = (&w.z, &w.c);
            let xs = illinois(|u| newton_eval(z, c, u).1, x[k], da, x[k + 1], db, ROOT_TOL);
            let mut value = newton_eval(z, c, xs).0;
            let mut at = xs;
            // A kink stepped across: the rate jumps inside one node
            // interval, by far more than it changes over the next ones (on a
            // resolved smooth arc the changes over equal intervals agree to
            // first order). The interpolant rounds the kink off; the
            // tangents' meeting point is exact for two straight pieces.
            // Likewise when the interpolant leaves the interval between the
            // larger end value and that point, where every concave arc's
            // maximum lies.
            let jump = (db - da).abs();
            let before = if k > 0 { (da - d[k - 1]).abs() } else { 0.0 };
            let after = if k + 2 < x.len() {
                (d[k + 2] - db).abs()
            } else {
                0.0
            };
            let kink = jump > KINK_RATIO * before.max(after);
            if let Some((tau, u)) = tangent_meet(v[k], da, v[k + 1], db, dx) {
                if kink || (max && value > u) || (!max && value < u) {
                    (value, at) = (u, x[k] + tau);
                }
            }
            let t = t0 + at * h;
            if max && value > self.hi[i] {
                (self.hi[i], self.hi_t[i]) = (value, t);
            } else if !max && value < self.lo[i] {
                (self.lo[i], self.lo_t[i]) = (value, t);
            }
        }
    }

    /// The report of a model run from its [`ModelQuantities`].
    pub fn report(&self, quantities: &ModelQuantities<'_>) -> Peaks {
        quantities.peaks(self)
    }
}

/// Where each quantity of [`ModelQuantities`] is: the tension of every
/// element; the strain of every element whose law is not the linear
/// bilateral one (a bilateral element's strain is exactly `N/EA`, so its
/// peak is its tension's, at the same time, and is not tracked twice); the
/// squared speed `|v|²` of every point that can move (anchors and fixed
/// nodes are always 0; the square has the same peak times and saves a
/// square root per point and evaluation); for a body on an orbit, each
/// tether's in-plane and out-of-plane libration angles (degrees).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Layout {
    pub n_elements: usize,
    /// Index of each element's strain, where tracked.
    pub strain: Vec<Option<usize>>,
    /// Index of each point's squared speed, where tracked.
    pub speed: Vec<Option<usize>>,
    /// First libration index; tether `k` has `libration + 2k` (in-plane)
    /// and `libration + 2k + 1` (out-of-plane).
    pub libration: usize,
    /// Tethers with libration angles (0 without a body on an orbit).
    pub n_tethers: usize,
}

impl Layout {
    /// Tension of element `e`.
    pub fn tension(&self, e: usize) -> usize {
        e
    }
    /// Strain of element `e`, if tracked.
    pub fn strain(&self, e: usize) -> Option<usize> {
        self.strain[e]
    }
    /// Squared speed of point `p`, if tracked.
    pub fn speed(&self, p: usize) -> Option<usize> {
        self.speed[p]
    }
    /// In-plane libration angle (degrees) of tether `k`.
    pub fn in_plane(&self, k: usize) -> usize {
        self.libration + 2 * k
    }
    /// Out-of-plane libration angle (degrees) of tether `k`.
    pub fn out_of_plane(&self, k: usize) -> usize {
        self.libration + 2 * k + 1
    }
    /// Number of quantities.
    pub fn len(&self) -> usize {
        self.libration + 2 * self.n_tethers
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The quantities of a [`Model`] run on the state `y = [q, v]` (which ones:
/// [`Layout`]). Libration angles follow `output/body.rs`: the chord from a
/// tether's `from` end to its `to` end in the orbital frame of the body's
/// reference point, `[d_r, d_t, d_n]`; in-plane `atan2(d_t, ∓d_r)` from the
/// reference vertical (nadir if the chord points toward the Earth in the
/// initial state, else zenith), unwrapped; out-of-plane
/// `atan2(d_n, hypot(d_r, d_t))`.
pub struct ModelQuantities<'a> {
    model: &'a dyn Model,
    /// Lengths of `q` and `v` in `y = [q, v, …]`.
    nq: usize,
    nv: usize,
    dims: usize,
    layout: Layout,
    element_names: Vec<String>,
    tension_only: Vec<bool>,
    /// `EA` of each element (N), for the strain of a bilateral one.
    ea: Vec<f64>,
    point_names: Vec<String>,
    /// `(element, index)` of the tracked strains, `(point, index)` of the
    /// tracked speeds.
    strains: Vec<(usize, usize)>,
    speeds: Vec<(usize, usize)>,
    /// Per libration tether: name, from, to, the sign of `d_r` in
    /// `atan2(d_t, ∓d_r)` (−1 toward the Earth).
    tethers: Vec<(String, usize, usize, f64)>,
    reference: Vec<f64>,
    has_reference: bool,
    elements: Vec<ElementState>,
    velocities: Vec<f64>,
    positions: Vec<f64>,
    /// Closed-form rates (module docs): each element's end points and
    /// `EA/l` and `1/l`, when the system describes every element (else the
    /// rates are differenced).
    ends: Option<Vec<(usize, usize)>>,
    ea_per_length: Vec<f64>,
    inv_rest: Vec<f64>,
    /// Whether the points' velocities depend on `q` (a body): their rates,
    /// and the libration angles', are then differenced.
    moving_frame: bool,
    /// The largest coordinate of any point at the start (m).
    coordinate_scale: f64,
    /// `dL/dt` of each element at the last [`Quantities::eval_with_rates`].
    length_rates: Vec<f64>,
    /// Point accelerations, or velocities and positions at `y + εf`, and
    /// that state.
    accelerations: Vec<f64>,
    positions2: Vec<f64>,
    y2: Vec<f64>,
    speeds2: Vec<f64>,
    libration2: Vec<f64>,
    /// A deploying tether: which elements and points exist, and the exit
    /// and newest elements' laws (module docs, "Deploying runs").
    deploy: Option<DeployQuantities>,
    /// What exists with the deployed nodes `live_n` (all of it without a
    /// deployer): element runs `a..b`, strains, speeds and these as runs
    /// `(first point, first index, count)`, the quantity index runs
    /// ([`Quantities::active`]). Each evaluation works on these alone.
    live_n: usize,
    live_elements: Vec<(usize, usize)>,
    live_strains: Vec<(usize, usize)>,
    live_speeds: Vec<(usize, usize)>,
    live_speed_runs: Vec<(usize, usize, usize)>,
    active: Vec<(usize, usize)>,
}

/// The runs `a..b` of consecutive indices in the increasing `indices`.
fn runs_of(indices: impl IntoIterator<Item = usize>) -> Vec<(usize, usize)> {
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for i in indices {
        match runs.last_mut() {
            Some(r) if r.1 == i => r.1 = i + 1,
            _ => runs.push((i, i + 1)),
        }
    }
    runs
}

/// Runs `(first point, first index, count)` of the `(point, index)` pairs
/// whose points and indices both follow each other.
fn speed_runs_of(speeds: &[(usize, usize)]) -> Vec<(usize, usize, usize)> {
    let mut runs: Vec<(usize, usize, usize)> = Vec::new();
    for &(p, i) in speeds {
        match runs.last_mut() {
            Some(r) if r.0 + r.2 == p && r.1 + r.2 == i => r.2 += 1,
            _ => runs.push((p, i, 1)),
        }
    }
    runs
}

/// [`Quantities::resolution`] of the libration angles (degrees).
const ANGLE_RESOLUTION_DEG: f64 = 1e-6;

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn point3(x: &[f64], p: usize) -> [f64; 3] {
    [x[3 * p], x[3 * p + 1], x[3 * p + 2]]
}

impl<'a> ModelQuantities<'a> {
    /// The quantities of `model` (built from `system`) for a run starting at
    /// `y0 = [q, v]`, which fixes each tether's reference vertical.
    pub fn new(model: &'a dyn Model, system: &System, y0: &[f64]) -> Self {
        let nq = model.n_coords();
        let (ne, np, dims) = (model.n_elements(), model.n_points(), model.dimensions());
        let element = |e: usize| system.elements.get(e);
        let element_names = (0..ne)
            .map(|e| element(e).map_or_else(|| format!("element {e}"), |x| x.name.clone()))
            .collect();
        let tension_only: Vec<bool> = (0..ne)
            .map(|e| element(e).is_some_and(|x| x.law == Law::TensionOnly))
            .collect();
        let ea: Vec<f64> = (0..ne)
            .map(|e| element(e).map_or(f64::NAN, |x| x.ea))
            .collect();
        let point_names = (0..np)
            .map(|p| {
                system
                    .points
                    .get(p)
                    .map_or_else(|| format!("point {p}"), |x| x.name.clone())
            })
            .collect();
        let mut next = ne;
        let mut strain = vec![None; ne];
        let mut strains = Vec::new();
        for (e, slot) in strain.iter_mut().enumerate() {
            if !element(e).is_some_and(|x| x.law == Law::Bilateral) {
                *slot = Some(next);
                strains.push((e, next));
                next += 1;
            }
        }
        let mut speed = vec![None; np];
        let mut speeds = Vec::new();
        for (p, slot) in speed.iter_mut().enumerate() {
            let fixed = system
                .points
                .get(p)
                .is_some_and(|x| x.kind == PointKind::Fixed);
            if !fixed {
                *slot = Some(next);
                speeds.push((p, next));
                next += 1;
            }
        }
        let mut positions = vec![0.0; np * dims];
        let mut tethers = Vec::new();
        if dims == 3 && y0.len() >= nq + model.n_dof() {
            let (q, v) = y0.split_at(nq);
            let v = &v[..model.n_dof()];
            let axes = model
                .body_state(q, v)
                .and_then(|b| attitude::orbital_axes(b.position, b.velocity));
            if let Some(c) = axes {
                model.positions(q, &mut positions);
                for t in &system.tethers {
                    if t.from >= np || t.to >= np {
                        continue;
                    }
                    let d = sub(point3(&positions, t.to), point3(&positions, t.from));
                    let d_r = attitude::apply(&c, d)[0];
                    let sign = if d_r.is_finite() && d_r > 0.0 {
                        1.0
                    } else {
                        -1.0
                    };
                    tethers.push((t.name.clone(), t.from, t.to, sign));
                }
            }
        }
        let ends = (system.elements.len() == ne && system.points.len() == np)
            .then(|| {
                system
                    .elements
                    .iter()
                    .map(|x| (x.a, x.b))
                    .collect::<Vec<_>>()
            })
            .filter(|ends| ends.iter().all(|&(a, b)| a < np && b < np));
        let layout = Layout {
            n_elements: ne,
            strain,
            speed,
            libration: next,
            n_tethers: tethers.len(),
        };
        let mut q = ModelQuantities {
            model,
            nq,
            nv: model.n_dof(),
            dims,
            layout,
            element_names,
            tension_only,
            ea,
            point_names,
            strains,
            speeds,
            reference: vec![0.0; tethers.len()],
            has_reference: false,
            tethers,
            elements: vec![ElementState::default(); ne],
            velocities: vec![0.0; np * dims],
            positions,
            ends,
            ea_per_length: (0..ne)
                .map(|e| element(e).map_or(f64::NAN, |x| x.ea / x.rest_length))
                .collect(),
            inv_rest: (0..ne)
                .map(|e| element(e).map_or(f64::NAN, |x| 1.0 / x.rest_length))
                .collect(),
            moving_frame: !system.bodies.is_empty(),
            length_rates: vec![0.0; ne],
            coordinate_scale: {
                let mut x = vec![0.0; np * dims];
                if y0.len() >= nq {
                    model.positions(&y0[..nq], &mut x);
                }
                x.iter()
                    .filter(|c| c.is_finite())
                    .fold(0.0, |m: f64, c| m.max(c.abs()))
            },
            accelerations: vec![0.0; np * dims],
            positions2: vec![0.0; np * dims],
            y2: Vec::new(),
            speeds2: Vec::new(),
            libration2: Vec::new(),
            deploy: DeployQuantities::of(system, model.n_coords(), dims),
            live_n: usize::MAX,
            live_elements: Vec::new(),
            live_strains: Vec::new(),
            live_speeds: Vec::new(),
            live_speed_runs: Vec::new(),
            active: Vec::new(),
        };
        q.update_live();
        q
    }

    /// Where each quantity is.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// A tracker of these quantities: maxima of all, minima of tensions and
    /// libration angles, slack intervals (negative strain) of the
    /// tension-only elements with the model's events marking their switches.
    pub fn tracker(&self) -> PeakTracker {
        self.tracker_with_events(self.model.n_events())
    }

    /// [`ModelQuantities::tracker`] for a run that locates only the first
    /// `located` of the model's events (the integrated system's events
    /// `0 .. located`; a deploying run with `kinks = "step-across"`
    /// locates none of them, its events are the deployer's).
    pub fn tracker_with_events(&self, located: usize) -> PeakTracker {
        let l = &self.layout;
        let mut mins: Vec<usize> = (0..l.n_elements).map(|e| l.tension(e)).collect();
        for k in 0..l.n_tethers {
            mins.push(l.in_plane(k));
            mins.push(l.out_of_plane(k));
        }
        let mut t = PeakTracker::new(l.len(), &mins);
        let slack: Vec<usize> = (0..l.n_elements)
            .filter(|&e| self.tension_only[e])
            .filter_map(|e| l.strain(e))
            .collect();
        let events = (0..self.model.n_events().min(located))
            .map(|k| {
                let e = self.model.event_element(k);
                if e < l.n_elements {
                    l.strain(e)
                } else {
                    None
                }
            })
            .collect();
        t.track_negative_intervals(&slack, events);
        t
    }

    /// The report of `tracker` (which must track these quantities).
    pub fn peaks(&self, tracker: &PeakTracker) -> Peaks {
        let l = &self.layout;
        assert_eq!(tracker.len(), l.len(), "tracker of other quantities");
        let nan = Extremum {
            value: f64::NAN,
            t: f64::NAN,
        };
        // A deploying tether's elements that were never deployed have no
        // peaks and are left out (each entry is named).
        let never = |e: usize| {
            self.deploy.as_ref().is_some_and(|d| {
                let lay = d.layout;
                (lay.first_element..lay.first_element + lay.capacity).contains(&e)
                    && tracker.max(l.tension(e)).is_none()
            })
        };
        let kept: Vec<usize> = (0..l.n_elements).filter(|&e| !never(e)).collect();
        let elements: Vec<ElementPeaks> = kept
            .iter()
            .map(|&e| {
                let tmax = tracker.max(l.tension(e)).unwrap_or(nan);
                let smax = match l.strain(e) {
                    Some(i) => tracker.max(i).unwrap_or(nan),
                    None => Extremum {
                        value: tmax.value / self.ea[e],
                        t: tmax.t,
                    },
                };
                let tmin = tracker.min(l.tension(e)).unwrap_or(nan);
                ElementPeaks {
                    element: self.element_names[e].clone(),
                    max_tension: tmax.value,
                    t_max: tmax.t,
                    max_strain: smax.value,
                    t_max_strain: smax.t,
                    min_tension: tmin.value,
                    t_min: tmin.t,
                }
            })
            .collect();
        let pick = |value: &dyn Fn(&ElementPeaks) -> (f64, f64), larger: bool| {
            let mut best: Option<(usize, f64, f64)> = None;
            for (&e, p) in kept.iter().zip(&elements) {
                let (v, t) = value(p);
                if v.is_nan() {
                    continue;
                }
                if best.is_none_or(|(_, b, _)| if larger { v > b } else { v < b }) {
                    best = Some((e, v, t));
                }
            }
            best.map(|(e, v, t)| ElementPeak {
                value: v,
                t,
                element: self.element_names[e].clone(),
                element_index: e,
            })
        };
        let max_tension = pick(&|p| (p.max_tension, p.t_max), true);
        let max_strain = pick(&|p| (p.max_strain, p.t_max_strain), true);
        let min_tension = pick(&|p| (p.min_tension, p.t_min), false);
        let slack = (0..l.n_elements)
            .filter_map(|e| {
                let iv = tracker.intervals(l.strain(e)?)?;
                (iv.count > 0).then(|| SlackReport {
                    element: self.element_names[e].clone(),
                    element_index: e,
                    intervals: iv.count,
                    total_s: iv.total,
                    longest_s: iv.longest,
                    longest_from: iv.longest_from,
                    longest_to: iv.longest_to,
                    slack_at_end: iv.open,
                })
            })
            .collect();
        let mut max_speed: Option<SpeedPeak> = None;
        for &(p, i) in &self.speeds {
            if let Some(e) = tracker.max(i) {
                let v = e.value.sqrt();
                if max_speed.as_ref().is_none_or(|b| v > b.speed) {
                    max_speed = Some(SpeedPeak {
                        speed: v,
                        t: e.t,
                        point: self.point_names[p].clone(),
                        point_index: p,
                    });
                }
            }
        }
        let abs_max = |i: usize| {
            let hi = tracker.max(i).unwrap_or(nan);
            let lo = tracker.min(i).unwrap_or(nan);
            if hi.value.abs() >= lo.value.abs() || lo.value.is_nan() {
                (hi.value.abs(), hi.t)
            } else {
                (lo.value.abs(), lo.t)
            }
        };
        let libration = self
            .tethers
            .iter()
            .enumerate()
            .map(|(k, (name, _, _, sign))| {
                let (a, ta) = abs_max(l.in_plane(k));
                let (b, tb) = abs_max(l.out_of_plane(k));
                LibrationPeak {
                    tether: name.clone(),
                    reference: if *sign < 0.0 { "nadir" } else { "zenith" }.into(),
                    max_abs_in_plane_deg: a,
                    t_in_plane: ta,
                    max_abs_out_of_plane_deg: b,
                    t_out_of_plane: tb,
                }
            })
            .collect();
        Peaks {
            t: tracker.t(),
            max_tension,
            max_strain,
            min_tension,
            elements,
            slack,
            max_speed,
            libration,
        }
    }
}

/// Squared speeds `|v|²` of the runs `(first point, first index, count)`
/// of points with velocities `vel` (`d` components each) into `out`.
fn squared_speeds(runs: &[(usize, usize, usize)], d: usize, vel: &[f64], out: &mut [f64]) {
    for &(p, i, c) in runs {
        let (out, vel) = (&mut out[i..i + c], &vel[d * p..d * (p + c)]);
        match d {
            2 => {
                for (o, v) in out.iter_mut().zip(vel.chunks_exact(2)) {
                    *o = v[0] * v[0] + v[1] * v[1];
                }
            }
            3 => {
                for (o, v) in out.iter_mut().zip(vel.chunks_exact(3)) {
                    *o = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
                }
            }
            _ => {
                for (o, v) in out.iter_mut().zip(vel.chunks_exact(d)) {
                    *o = v.iter().map(|x| x * x).sum();
                }
            }
        }
    }
}

/// Rates of the elements' tensions into `rates[e]` and of their lengths into
/// `length_rates` (module docs), `D` components per point.
fn element_rates<const D: usize>(
    ends: &[(usize, usize)],
    positions: &[f64],
    velocities: &[f64],
    (states, ea_per_length, tension_only): (&[ElementState], &[f64], &[bool]),
    length_rates: &mut [f64],
    rates: &mut [f64],
) {
    // Equal lengths up front: no bounds checks on them inside the loop.
    let n = ends.len();
    let (states, ea_per_length, tension_only) =
        (&states[..n], &ea_per_length[..n], &tension_only[..n]);
    let (length_rates, rates) = (&mut length_rates[..n], &mut rates[..n]);
    for e in 0..n {
        let (a, b) = (D * ends[e].0, D * ends[e].1);
        let (ra, rb) = (&positions[a..a + D], &positions[b..b + D]);
        let (va, vb) = (&velocities[a..a + D], &velocities[b..b + D]);
        let mut dot = 0.0;
        for j in 0..D {
            dot += (rb[j] - ra[j]) * (vb[j] - va[j]);
        }
        let st = &states[e];
        let l_rate = dot / st.length;
        length_rates[e] = l_rate;
        rates[e] = if st.strain > 0.0 || !tension_only[e] {
            ea_per_length[e] * l_rate
        } else {
            0.0
        };
    }
}

/// `d|v|²/dt = 2 v·a` of the points of the speed runs into their slots of
/// `rates`, `D` components per point.
fn speed_rates<const D: usize>(
    runs: &[(usize, usize, usize)],
    velocities: &[f64],
    accelerations: &[f64],
    rates: &mut [f64],
) {
    for &(p, i, c) in runs {
        let (v, a) = (
            &velocities[D * p..D * (p + c)],
            &accelerations[D * p..D * (p + c)],
        );
        let each = rates[i..i + c]
            .iter_mut()
            .zip(v.chunks_exact(D).zip(a.chunks_exact(D)));
        for (r, (v, a)) in each {
            let mut dot = 0.0;
            for j in 0..D {
                dot += v[j] * a[j];
            }
            *r = 2.0 * dot;
        }
    }
}

impl ModelQuantities<'_> {
    /// The libration angles at `(q, v)` with the points at `positions`,
    /// `(in-plane, out-of-plane)` per tether into `out`, each in-plane angle
    /// on the branch nearest to `reference` where given.
    fn libration_angles(
        &self,
        q: &[f64],
        v: &[f64],
        positions: &[f64],
        reference: Option<&[f64]>,
        out: &mut [f64],
    ) {
        let axes = self
            .model
            .body_state(q, v)
            .and_then(|b| attitude::orbital_axes(b.position, b.velocity));
        for (k, &(_, from, to, sign)) in self.tethers.iter().enumerate() {
            let (a, b) = match &axes {
                Some(c) => {
                    let d = sub(point3(positions, to), point3(positions, from));
                    let [d_r, d_t, d_n] = attitude::apply(c, d);
                    let mut a = d_t.atan2(sign * d_r).to_degrees();
                    if let Some(r) = reference.map(|r| r[k]) {
                        if r.is_finite() && a.is_finite() {
                            a += 360.0 * ((r - a) / 360.0).round();
                        }
                    }
                    (a, d_n.atan2(d_r.hypot(d_t)).to_degrees())
                }
                None => (f64::NAN, f64::NAN),
            };
            (out[2 * k], out[2 * k + 1]) = (a, b);
        }
    }

    /// The squared speeds (into their slots of `speeds`, with a body) and
    /// the libration angles (into `angles`, in-plane ones on the branches of
    /// `here`) at the state `y + λ f`.
    fn shifted(
        &mut self,
        y: &[f64],
        f: &[f64],
        lambda: f64,
        here: &[f64],
        speeds: &mut [f64],
        angles: &mut [f64],
    ) {
        let mut y2 = std::mem::take(&mut self.y2);
        y2.clear();
        y2.extend(y.iter().zip(f).map(|(y, f)| y + lambda * f));
        let (q2, v2) = y2.split_at(self.nq);
        let v2 = &v2[..self.nv];
        if self.moving_frame {
            self.model.velocities(q2, v2, &mut self.accelerations);
            squared_speeds(
                &self.live_speed_runs,
                self.dims,
                &self.accelerations,
                speeds,
            );
        }
        if !self.tethers.is_empty() {
            let mut positions2 = std::mem::take(&mut self.positions2);
            self.model.positions(q2, &mut positions2);
            self.libration_angles(q2, v2, &positions2, Some(here), angles);
            self.positions2 = positions2;
        }
        self.y2 = y2;
    }

    /// The angles' slots of `out`, which follow each other from
    /// [`Layout::libration`].
    fn libration_slots<'o>(&self, out: &'o mut [f64]) -> &'o mut [f64] {
        let first = self.layout.libration;
        &mut out[first..first + 2 * self.tethers.len()]
    }
}

impl Quantities for ModelQuantities<'_> {
    fn len(&self) -> usize {
        self.layout.len()
    }
    fn active(&mut self, y_len: usize, runs: &mut Vec<(usize, usize)>) {
        self.follow_length(y_len);
        runs.clone_from(&self.active);
    }
    fn eval(&mut self, y: &[f64], out: &mut [f64]) {
        self.follow_length(y.len());
        let (q, v) = y.split_at(self.nq);
        let v = &v[..self.nv];
        self.model.element_states(q, &mut self.elements);
        for &(a, b) in &self.live_elements {
            for (o, s) in out[a..b].iter_mut().zip(&self.elements[a..b]) {
                *o = s.tension;
            }
        }
        for &(e, i) in &self.live_strains {
            out[i] = self.elements[e].strain;
        }
        self.model.velocities(q, v, &mut self.velocities);
        squared_speeds(&self.live_speed_runs, self.dims, &self.velocities, out);
        self.deployed_values(q, out);
        if self.tethers.is_empty() {
            return;
        }
        self.model.positions(q, &mut self.positions);
        let reference = self.has_reference.then_some(&self.reference[..]);
        let mut angles = std::mem::take(&mut self.libration2);
        angles.resize(2 * self.tethers.len(), 0.0);
        self.libration_angles(q, v, &self.positions, reference, &mut angles);
        self.libration_slots(out).copy_from_slice(&angles);
        self.libration2 = angles;
    }
    /// Closed forms (module docs): an element's `dL/dt = (Δr·Δv)/L` from
    /// its end points' positions and velocities, its tension's
    /// `(EA/l)·dL/dt` (0 while a tension-only element is slack), its
    /// strain's `(dL/dt)/l`; a point's `d|v|²/dt = 2 v·a`, with `a` the
    /// velocity map applied to the accelerations `v̇` of `f` (the map of a
    /// point system is linear in `v` and does not depend on `q`). With a
    /// body the velocity map turns with the body, and the libration angles
    /// are taken in the orbital axes, whose rates would need the body's
    /// angular acceleration and the orbit's turning: those rates are a
    /// central difference of the velocities and angles alone (not of the
    /// element states).
    fn eval_with_rates(
        &mut self,
        y: &[f64],
        f: &[f64],
        eps: f64,
        out: &mut [f64],
        rates: &mut [f64],
    ) -> bool {
        if self.ends.is_none() {
            return false;
        }
        self.eval(y, out);
        let q = &y[..self.nq];
        let vdot = &f[self.nq..self.nq + self.nv];
        if self.tethers.is_empty() {
            // (eval computed them only for the angles)
            self.model.positions(q, &mut self.positions);
        }
        let ends = self.ends.as_deref().unwrap_or_default();
        let (pos, vel) = (&self.positions[..], &self.velocities[..]);
        for &(a, b) in &self.live_elements {
            let el = (
                &self.elements[a..b],
                &self.ea_per_length[a..b],
                &self.tension_only[a..b],
            );
            let (ends, lr, r) = (&ends[a..b], &mut self.length_rates[a..b], &mut rates[a..b]);
            match self.dims {
                2 => element_rates::<2>(ends, pos, vel, el, lr, r),
                3 => element_rates::<3>(ends, pos, vel, el, lr, r),
                _ => return false,
            }
        }
        for &(e, i) in &self.live_strains {
            rates[i] = self.length_rates[e] * self.inv_rest[e];
        }
        if !self.moving_frame {
            self.model.velocities(q, vdot, &mut self.accelerations);
            let (vel, acc) = (&self.velocities[..], &self.accelerations[..]);
            match self.dims {
                2 => speed_rates::<2>(&self.live_speed_runs, vel, acc, rates),
                _ => speed_rates::<3>(&self.live_speed_runs, vel, acc, rates),
            }
        }
        if self.deploy.is_some() {
            self.deployed_rates(y, f, eps, rates);
        }
        if self.moving_frame || !self.tethers.is_empty() {
            // Central differences along f of what has no closed form here.
            let inv = 0.5 / eps;
            let here: Vec<f64> = (0..self.tethers.len())
                .map(|k| out[self.layout.in_plane(k)])
                .collect();
            let mut speeds = std::mem::take(&mut self.speeds2);
            let mut angles = std::mem::take(&mut self.libration2);
            angles.resize(2 * self.tethers.len(), 0.0);
            speeds.resize(out.len(), 0.0);
            for side in [1.0, -1.0] {
                self.shifted(y, f, side * eps, &here, &mut speeds, &mut angles);
                if self.moving_frame {
                    for &(_, i) in &self.live_speeds {
                        rates[i] = if side > 0.0 {
                            speeds[i]
                        } else {
                            (rates[i] - speeds[i]) * inv
                        };
                    }
                }
                let first = self.layout.libration;
                for (j, a) in angles.iter().enumerate() {
                    rates[first + j] = if side > 0.0 {
                        *a
                    } else {
                        (rates[first + j] - a) * inv
                    };
                }
            }
            self.speeds2 = speeds;
            self.libration2 = angles;
        }
        true
    }
    /// A tension-only element that switched at the event: its tension's
    /// rate inside the step is that of the state it had at the step's start
    /// (slack: 0; taut: `(EA/l)·dL/dt`, `dL/dt` being continuous).
    fn rates_inside(&mut self, start: &[f64], rates: &mut [f64]) {
        for &(e, i) in &self.live_strains {
            if !self.tension_only[e] {
                continue;
            }
            let (before, now) = (start[i] > 0.0, self.elements[e].strain > 0.0);
            if before != now {
                rates[e] = if before { self.taut_rate(e) } else { 0.0 };
            }
        }
    }
    /// Angles to 10⁻⁶ degrees (1.7·10⁻⁸ rad, 0.2 mm across a 10 km tether).
    /// The out-of-plane angle of a planar motion is rounding noise of
    /// 10⁻¹³–10⁻¹²°; its differenced rate is that over `ε`,
    /// so a noise "bracket" promises a gain of about `10⁴×` the noise over a
    /// step (10⁻⁹–10⁻⁸°, measured on tethered-satellite-body-frame): the
    /// floor sits two decades above that. A skipped extremum leaves the
    /// angle's maximum at most 10⁻⁶° low. Tensions and strains: the
    /// rounding of `L − l` (below); speeds: none (the tracker's
    /// `rtol`-relative floor suffices).
    fn resolution(&self, out: &mut [f64]) {
        out.iter_mut().for_each(|r| *r = 0.0);
        // `L − l` from coordinates of size X rounds to ~u·X: an element at
        // its rest length (a tether at rest) has a tension of rounding
        // noise whose rates change sign from step to step; 16 u·X·EA/l (and
        // 16 u·X/l for the strain) keeps them from bracketing.
        let floor = 16.0 * f64::EPSILON * self.coordinate_scale;
        for (r, k) in out.iter_mut().zip(&self.ea_per_length) {
            *r = floor * k;
        }
        for &(e, i) in &self.strains {
            out[i] = floor * self.inv_rest[e];
        }
        if let Some(d) = &self.deploy {
            // The exit and newest elements are stiffer than their rest
            // lengths say: EA/p(l₁) ≤ EA/l_s and EA/(l + l₁ − p(l₁)) ≤
            // EA/(l − l_s); any deployed element can be the newest.
            let lay = d.layout;
            let deployed = lay.first_element..lay.first_element + lay.capacity;
            let newest = match d.brake {
                Some(_) => d.l,
                None => d.l - d.ls,
            };
            for e in deployed.chain([lay.exit_element]) {
                let c = if e == lay.exit_element { d.ls } else { newest };
                out[e] = floor * d.ea / c;
                if let Some(i) = self.layout.strain[e] {
                    out[i] = floor / c;
                }
            }
        }
        for k in 0..self.tethers.len() {
            out[self.layout.in_plane(k)] = ANGLE_RESOLUTION_DEG;
            out[self.layout.out_of_plane(k)] = ANGLE_RESOLUTION_DEG;
        }
    }
    fn set_reference(&mut self, values: Option<&[f64]>) {
        match values {
            Some(s) => {
                for k in 0..self.tethers.len() {
                    self.reference[k] = s[self.layout.in_plane(k)];
                }
                self.has_reference = true;
            }
            None => self.has_reference = false,
        }
    }
}

/// An element's extreme value over a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ElementPeak {
    /// Tension (N) or strain.
    pub value: f64,
    pub t: f64,
    pub element: String,
    pub element_index: usize,
}

/// One element's extremes over a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ElementPeaks {
    pub element: String,
    /// N, at `t_max` (s).
    pub max_tension: f64,
    pub t_max: f64,
    pub max_strain: f64,
    pub t_max_strain: f64,
    /// N (0 for a tension-only element that went slack, at the first time
    /// it did), at `t_min`.
    pub min_tension: f64,
    pub t_min: f64,
}

/// The slack intervals of a tension-only element (length below the rest
/// length).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SlackReport {
    pub element: String,
    pub element_index: usize,
    /// Number of slack intervals (one open at the start or the end counts).
    pub intervals: usize,
    /// Total slack time (s).
    pub total_s: f64,
    /// The longest interval (s), from `longest_from` to `longest_to`.
    pub longest_s: f64,
    pub longest_from: f64,
    pub longest_to: f64,
    /// Slack at the end of the run (the last interval is open).
    pub slack_at_end: bool,
}

/// The largest speed of any point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeedPeak {
    /// m/s.
    pub speed: f64,
    pub t: f64,
    pub point: String,
    pub point_index: usize,
}

/// A tether's largest libration angles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LibrationPeak {
    pub tether: String,
    /// The reference vertical, `"nadir"` or `"zenith"`.
    pub reference: String,
    /// max |in-plane angle| (degrees, unwrapped), at `t_in_plane`.
    pub max_abs_in_plane_deg: f64,
    pub t_in_plane: f64,
    /// max |out-of-plane angle| (degrees), at `t_out_of_plane`.
    pub max_abs_out_of_plane_deg: f64,
    pub t_out_of_plane: f64,
}

/// The true peaks of a run (see the module docs for how they are found).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Peaks {
    /// Up to this time.
    pub t: f64,
    /// Over all elements.
    pub max_tension: Option<ElementPeak>,
    pub max_strain: Option<ElementPeak>,
    pub min_tension: Option<ElementPeak>,
    pub elements: Vec<ElementPeaks>,
    /// Tension-only elements that went slack.
    pub slack: Vec<SlackReport>,
    pub max_speed: Option<SpeedPeak>,
    /// Per tether, for a body on an orbit.
    pub libration: Vec<LibrationPeak>,
}

/// `x` with `sig` significant digits, fixed or exponent form as `%g`.
fn g(x: f64, sig: usize) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let e = x.abs().log10().floor() as i32;
    if e < -4 || e >= sig as i32 {
        format!("{:.*e}", sig - 1, x)
    } else {
        format!("{:.*}", (sig as i32 - 1 - e).max(0) as usize, x)
    }
}

impl Peaks {
    /// The one or two lines `tros run` prints: the peak tension and the
    /// largest speed; then, where there are any, the slack and libration.
    pub fn summary_lines(&self) -> Vec<String> {
        let mut first = Vec::new();
        if let Some(p) = &self.max_tension {
            first.push(format!(
                "peak tension {} N at t = {} s in {}",
                g(p.value, 6),
                g(p.t, 6),
                p.element
            ));
        }
        if let Some(p) = &self.max_speed {
            first.push(format!(
                "max speed {} m/s at t = {} s ({})",
                g(p.speed, 6),
                g(p.t, 6),
                p.point
            ));
        }
        let mut second = Vec::new();
        if !self.slack.is_empty() {
            let total: f64 = self.slack.iter().map(|s| s.total_s).sum();
            let longest = self
                .slack
                .iter()
                .max_by(|a, b| a.longest_s.total_cmp(&b.longest_s))
                .expect("not empty");
            second.push(format!(
                "slack: {} element{}, {} s in all, longest {} s in {} (t = {} to {} s)",
                self.slack.len(),
                if self.slack.len() == 1 { "" } else { "s" },
                g(total, 4),
                g(longest.longest_s, 4),
                longest.element,
                g(longest.longest_from, 6),
                g(longest.longest_to, 6)
            ));
        }
        for l in &self.libration {
            second.push(format!(
                "libration of {}: in-plane {}° at t = {} s, out-of-plane {}° at t = {} s",
                l.tether,
                g(l.max_abs_in_plane_deg, 4),
                g(l.t_in_plane, 6),
                g(l.max_abs_out_of_plane_deg, 4),
                g(l.t_out_of_plane, 6)
            ));
        }
        [first, second]
            .into_iter()
            .filter(|v| !v.is_empty())
            .map(|v| v.join("; "))
            .collect()
    }
}

/// What [`ModelQuantities`] needs of a deploying tether (module docs,
/// "Deploying runs").
#[derive(Debug, Clone, Copy)]
struct DeployQuantities {
    layout: DeployLayout,
    /// Point indices of the far end `F` and of the exit `E`.
    far: usize,
    exit: usize,
    /// `q.len() − v.len()` of every state (`l₁` and `W_dep`), and the
    /// entries after `v` (a mechanism's `u`).
    extra: usize,
    tail: usize,
    /// `first_dof + 2 +` a deploying body's coordinates: the entries of
    /// `q` that are not deployed nodes.
    fixed: usize,
    dims: usize,
    /// `l`, `l_s`, `EA`, and the softening cubic's `p(x) = l_s + a x² + b x³`.
    l: f64,
    ls: f64,
    ea: f64,
    a: f64,
    b: f64,
    bilateral: bool,
    /// A brake's `(T₀, k)`.
    brake: Option<(f64, f64)>,
    /// Deployed material nodes in the state last evaluated.
    n: usize,
    /// The exit and newest elements' tension rates while taut, at the last
    /// [`Quantities::eval_with_rates`] (for [`Quantities::rates_inside`]).
    exit_taut: f64,
    newest_taut: f64,
}

/// A brake's boundary at the points' positions and velocities, as
/// `DeployDriver::boundary` has it: node (point index), `D`, `τ`, `u`, `N`.
struct BrakeBoundary {
    point: usize,
    length: f64,
    tau: [f64; 3],
    rate: f64,
    tension: f64,
}

impl DeployQuantities {
    fn of(system: &System, nq: usize, dims: usize) -> Option<Self> {
        let d = system.deployers.first()?;
        let t = system.tethers.get(d.tether)?;
        let (l, ls) = (d.element_length, d.exit_softening);
        Some(DeployQuantities {
            layout: DeployLayout::of(d),
            far: d.far,
            exit: d.exit,
            extra: system.n_coords.saturating_sub(system.n_dof),
            tail: usize::from(d.law.mechanism().is_some()),
            fixed: d.first_dof + 2 + d.body_after.0,
            dims: dims.max(1),
            l,
            ls,
            ea: t.ea,
            a: (2.0 * l - 3.0 * ls) / (l * l),
            b: (2.0 * ls - l) / (l * l * l),
            bilateral: t.law == Law::Bilateral,
            brake: match d.law {
                DeployerLaw::Brake { force, coefficient } => Some((force, coefficient)),
                DeployerLaw::Kinematic(_) | DeployerLaw::Mechanism(_) => None,
            },
            n: nq.saturating_sub(d.first_dof + 2 + d.body_after.0) / dims.max(1),
            exit_taut: 0.0,
            newest_taut: 0.0,
        })
    }

    /// Point index of material node `k` (the far end for 0).
    fn point(&self, k: usize) -> usize {
        if k == 0 {
            self.far
        } else {
            self.layout.first_point + k - 1
        }
    }

    /// `p(l₁)` and `p'(l₁)` of the exit element's softening.
    fn softening(&self, x: f64) -> (f64, f64) {
        (
            self.ls + self.a * x * x + self.b * x * x * x,
            2.0 * self.a * x + 3.0 * self.b * x * x,
        )
    }

    fn brake_boundary(&self, positions: &[f64], velocities: &[f64]) -> Option<BrakeBoundary> {
        let (t0, k) = self.brake?;
        let (dims, p, e) = (self.dims, self.point(self.n), self.exit);
        // u relative to E: a deployer at a node or a body moves.
        let mut w = [0.0; 3];
        for (i, wi) in w[..dims].iter_mut().enumerate() {
            *wi = velocities[p * dims + i] - velocities[e * dims + i];
        }
        let (tau, length, rate) = crate::deploy::away_from_exit(
            &positions[p * dims..(p + 1) * dims],
            &positions[e * dims..(e + 1) * dims],
            &w[..dims],
            self.l,
        );
        Some(BrakeBoundary {
            point: p,
            length,
            tau,
            rate,
            tension: t0 + k * rate * rate,
        })
    }
}

/// A deploying tether (module docs, "Deploying runs").
impl ModelQuantities<'_> {
    /// A brake's `u` at the state `y + λ f` (its rate's central difference
    /// with a body).
    fn brake_rate_at(&mut self, y: &[f64], f: &[f64], lambda: f64) -> f64 {
        let Some(d) = self.deploy else {
            return 0.0;
        };
        let mut y2 = std::mem::take(&mut self.y2);
        y2.clear();
        y2.extend(y.iter().zip(f).map(|(y, f)| y + lambda * f));
        let (q2, v2) = y2.split_at(self.nq);
        let v2 = &v2[..self.nv];
        let (mut pos, mut vel) = (
            std::mem::take(&mut self.positions2),
            std::mem::take(&mut self.accelerations),
        );
        self.model.positions(q2, &mut pos);
        self.model.velocities(q2, v2, &mut vel);
        let rate = d.brake_boundary(&pos, &vel).map_or(0.0, |b| b.rate);
        (self.positions2, self.accelerations, self.y2) = (pos, vel, y2);
        rate
    }

    /// Follows the state's length: `q` and `v` of a state `[q, v, tail]`
    /// of `len` entries, the nodes deployed, the exit element's node, what
    /// exists. Nothing without a deployer.
    fn follow_length(&mut self, len: usize) {
        let Some(d) = &mut self.deploy else {
            return;
        };
        let len = len.saturating_sub(d.tail);
        let nq = (len + d.extra) / 2;
        self.nq = nq;
        self.nv = len - nq;
        d.n = nq.saturating_sub(d.fixed) / d.dims;
        let a = d.point(d.n);
        if let Some(ends) = &mut self.ends {
            ends[d.layout.exit_element].0 = a;
        }
        self.update_live();
    }

    /// The elements, strains and speeds that exist with the nodes deployed
    /// now, and the active quantities, when they are not those already.
    fn update_live(&mut self) {
        let n = self.deploy.map_or(0, |d| d.n);
        if self.live_n == n {
            return;
        }
        self.live_n = n;
        let deploy = self.deploy;
        let element = |e: usize| deploy.is_none_or(|d| d.layout.element_exists(e, d.n));
        let point = |p: usize| deploy.is_none_or(|d| d.layout.point_exists(p, d.n));
        let l = &self.layout;
        self.live_elements = runs_of((0..l.n_elements).filter(|&e| element(e)));
        self.live_strains = self
            .strains
            .iter()
            .copied()
            .filter(|&(e, _)| element(e))
            .collect();
        self.live_speeds = self
            .speeds
            .iter()
            .copied()
            .filter(|&(p, _)| point(p))
            .collect();
        self.live_speed_runs = speed_runs_of(&self.live_speeds);
        let mut active = vec![false; l.len()];
        for &(a, b) in &self.live_elements {
            active[a..b].iter_mut().for_each(|x| *x = true);
        }
        for &(_, i) in self.live_strains.iter().chain(&self.live_speeds) {
            active[i] = true;
        }
        active[l.libration..].iter_mut().for_each(|x| *x = true);
        self.active = runs_of((0..l.len()).filter(|&i| active[i]));
    }

    /// NaN (never a candidate) for the elements and points not deployed;
    /// a brake's exit element is its boundary's stretch, as in the samples
    /// (`DeployDriver::brake_element_state`).
    fn deployed_values(&mut self, q: &[f64], out: &mut [f64]) {
        let Some(d) = self.deploy else {
            return;
        };
        if d.brake.is_some() {
            self.model.positions(q, &mut self.positions);
            if let Some(b) = d.brake_boundary(&self.positions, &self.velocities) {
                let e = d.layout.exit_element;
                let strain = b.tension / d.ea;
                self.elements[e] = ElementState {
                    tension: b.tension,
                    length: b.length,
                    strain,
                };
                out[self.layout.tension(e)] = b.tension;
                if let Some(i) = self.layout.strain(e) {
                    out[i] = strain;
                }
            }
        }
        self.not_deployed(out);
    }

    /// NaN into the slots of what is not deployed (the runs between the
    /// active ones).
    fn not_deployed(&self, out: &mut [f64]) {
        let mut from = 0;
        for &(a, b) in &self.active {
            out[from..a].fill(f64::NAN);
            from = b;
        }
        out[from..].fill(f64::NAN);
    }

    /// The closed-form rates of the exit and newest elements, which depend
    /// on `l₁` too (module docs, "Deploying runs"), over the ordinary
    /// element rates; NaN for what is not deployed.
    fn deployed_rates(&mut self, y: &[f64], f: &[f64], eps: f64, rates: &mut [f64]) {
        let Some(mut d) = self.deploy else {
            return;
        };
        let q = &y[..self.nq];
        let exit = d.layout.exit_element;
        if let Some((_, k)) = d.brake {
            // N = T₀ + k u², u = τ·w (w = v_n − v_E): Ṅ = 2 k u u̇ with
            // u̇ = τ·α + (|w|² − u²)/D (τ̇ = (w − u τ)/D, α = a_n − a_E).
            // A body's velocity map turns with it: u̇ is then a central
            // difference along f, as the speeds' rates are.
            if let Some(b) = d.brake_boundary(&self.positions, &self.velocities) {
                let u_rate = if self.moving_frame {
                    (self.brake_rate_at(y, f, eps) - self.brake_rate_at(y, f, -eps)) * (0.5 / eps)
                } else {
                    let dims = d.dims;
                    let (p, e) = (b.point * dims, d.exit * dims);
                    let (vel, acc) = (&self.velocities, &self.accelerations);
                    let mut u_rate: f64 = (0..dims)
                        .map(|i| b.tau[i] * (acc[p + i] - acc[e + i]))
                        .sum();
                    if b.length > 0.0 {
                        let w2: f64 = (0..dims).map(|i| (vel[p + i] - vel[e + i]).powi(2)).sum();
                        u_rate += (w2 - b.rate * b.rate) / b.length;
                    }
                    u_rate
                };
                let n_rate = 2.0 * k * b.rate * u_rate;
                rates[self.layout.tension(exit)] = n_rate;
                if let Some(i) = self.layout.strain(exit) {
                    rates[i] = n_rate / d.ea;
                }
                self.length_rates[exit] = b.rate;
                d.exit_taut = n_rate;
            }
        } else {
            let nq = self.nq;
            let (l1, l1_rate) = (q[nq - 2], f[nq - 2]);
            let (p, dp) = d.softening(l1);
            // The exit element: ε = (D − l₁)/p(l₁),
            // ε̇ = (Ḋ − l̇₁)/p − (D − l₁) p' l̇₁/p².
            let st = self.elements[exit];
            let strain_rate =
                (self.length_rates[exit] - l1_rate) / p - (st.length - l1) * dp * l1_rate / (p * p);
            d.exit_taut = d.ea * strain_rate;
            rates[self.layout.tension(exit)] = if st.strain > 0.0 || d.bilateral {
                d.exit_taut
            } else {
                0.0
            };
            if let Some(i) = self.layout.strain(exit) {
                rates[i] = strain_rate;
            }
            // The newest element: ε = (L − l)/c, c = l + l₁ − p(l₁),
            // ε̇ = L̇/c − (L − l)(1 − p') l̇₁/c².
            if d.n >= 1 {
                let e = d.layout.first_element + d.n - 1;
                let st = self.elements[e];
                let c = d.l + l1 - p;
                let strain_rate =
                    self.length_rates[e] / c - (st.length - d.l) * (1.0 - dp) * l1_rate / (c * c);
                d.newest_taut = d.ea * strain_rate;
                rates[self.layout.tension(e)] = if st.strain > 0.0 || d.bilateral {
                    d.newest_taut
                } else {
                    0.0
                };
                if let Some(i) = self.layout.strain(e) {
                    rates[i] = strain_rate;
                }
            }
        }
        self.not_deployed(rates);
        self.deploy = Some(d);
    }

    /// A taut element's tension rate at the last
    /// [`Quantities::eval_with_rates`]: `(EA/l)·dL/dt`, the exit and
    /// newest elements' closed forms with `l₁`.
    fn taut_rate(&self, e: usize) -> f64 {
        if let Some(d) = &self.deploy {
            if e == d.layout.exit_element {
                return d.exit_taut;
            }
            if d.brake.is_none() && d.n >= 1 && e == d.layout.first_element + d.n - 1 {
                return d.newest_taut;
            }
        }
        self.ea_per_length[e] * self.length_rates[e]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn g_formats_like_percent_g() {
        assert_eq!(g(887.1234, 6), "887.123");
        assert_eq!(g(1.23456789, 6), "1.23457");
        assert_eq!(g(0.0, 6), "0");
        assert_eq!(g(1.5e-7, 3), "1.50e-7");
        assert_eq!(g(123456789.0, 4), "1.235e8");
    }

    #[test]
    fn tangent_bound_of_a_parabola() {
        // s = 1 − (t − 0.4)², on [0, 1]: max 1 at 0.4.
        let (s0, d0, s1, d1) = (1.0 - 0.16, 0.8, 1.0 - 0.36, -1.2);
        let beat = |v| could_beat(v, 0.0, true, s0, d0, s1, d1, 1.0);
        // tangents meet at τ = 0.5, height 0.84 + 0.4 = 1.24 ≥ 1
        assert!(beat(1.2) && !beat(1.25));
        assert!(beat(f64::NEG_INFINITY));
        assert!(!could_beat(1.2, 0.05, true, s0, d0, s1, d1, 1.0));
    }

    #[test]
    fn intervals_count_an_open_one_up_to_now() {
        let mut iv = Intervals::default();
        iv.open_at(1.0);
        iv.close_at(1.5);
        iv.open_at(2.0);
        let now = iv.up_to(4.0);
        assert_eq!(now.count, 2);
        assert_eq!(now.total, 2.5);
        assert_eq!(
            (now.longest, now.longest_from, now.longest_to),
            (2.0, 2.0, 4.0)
        );
        assert!(now.open);
        assert_eq!(iv.total, 0.5);
    }
}
