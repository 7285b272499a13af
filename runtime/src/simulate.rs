//! The run driver: initial state (as given, or static equilibrium), then a
//! loop over the accepted steps of a [`Stepper`] integrating `y = [q, v]`,
//! `y' = [q̇(q, v), a(q, v)]` with the spec's method (`q̇ = v` but for a
//! body's kinematics), feeding its observers: the output sampler on a lazy
//! grid ([`OutputGrid`]) into a [`RunSink`], the gimbal-lock check, the
//! energy audit on every step, peaks, progress, checkpoints and the stop
//! flag. Divergence is reported in the model's own words (point names).
//!
//! Setup failures (a model that does not match its system, statics that do
//! not converge, bad solver settings) are [`RunError`]s. A run that starts
//! and then goes bad is still a [`RunRecord`], with
//! [`Outcome::Diverged`] and the samples up to that point. A run stopped by
//! [`RunOptions::stop`] ends [`Outcome::Interrupted`] after a checkpoint,
//! from which [`resume_to`] continues bit for bit.

use std::fmt;
use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use tros_spec::{Initial, Kinks, System};

use crate::deploy::{DeployDriver, DeployLayout, DeployReport, DeployState, MechanismInput};
use crate::integrate::{Divergence, OdeSystem, Options, StepResult, Stepper, StepperState};
use crate::model::{ElementState, Model};
use crate::peaks::{ModelQuantities, PeakTracker, TrackerState};
use crate::record::{EnergyAudit, Outcome, RunRecord, Sample, StaticReport, Stats};
use crate::statics::{self, StaticError, StaticOptions};

/// Options of a run that are not part of the model.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Show progress on stderr (simulated time, its rate, ETA, steps), if
    /// stderr is a terminal and the run takes more than a second.
    pub progress: bool,
    /// Checked after every accepted step: when set, the run takes a
    /// checkpoint, writes the state reached as a last sample and ends
    /// [`Outcome::Interrupted`].
    pub stop: Option<Arc<AtomicBool>>,
    /// Where the run is: the time of the last accepted step, as `f64` bits
    /// (for a signal handler that must report it without the run's help).
    pub t_reached: Option<Arc<AtomicU64>>,
    /// Take a checkpoint every this many simulated seconds.
    pub checkpoint_every: Option<f64>,
    /// Do not locate the peaks ([`crate::peaks`]): 15–40 % less work, and
    /// the summary's `max_tension` is the largest at the output samples.
    pub no_peaks: bool,
}

/// Receives what a run produces as it goes.
pub trait RunSink {
    /// Every output sample, in time order.
    fn sample(&mut self, s: &Sample) -> Result<(), String>;
    /// A checkpoint of the driver at the current step; the sink keeps it
    /// with its own state (a sink that cannot resume ignores it).
    fn checkpoint(&mut self, _driver: &DriverState) -> Result<(), String> {
        Ok(())
    }
}

/// Collects the samples in memory (a [`RunRecord`]'s).
impl RunSink for Vec<Sample> {
    fn sample(&mut self, s: &Sample) -> Result<(), String> {
        self.push(s.clone());
        Ok(())
    }
}

/// Why a run could not start.
#[derive(Debug, Clone, PartialEq)]
pub enum RunError {
    /// The compiled kernels do not match the system (wrong model or a stale
    /// build).
    ModelMismatch {
        what: &'static str,
        model: String,
        system: String,
    },
    /// The static equilibrium for `Initial::Static` was not found.
    Statics(StaticError, Option<String>),
    /// The solver settings or initial state cannot be integrated.
    Setup(String),
    /// The outputs could not be written (the run stopped there).
    Output(String),
}

impl fmt::Display for RunError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RunError::ModelMismatch {
                what,
                model,
                system,
            } => write!(
                f,
                "the compiled model does not match the spec: {what} is {model} in the kernels \
                 but {system} in the spec; rebuild the kernels (cargo build) after editing the spec"
            ),
            RunError::Statics(e, point) => {
                write!(f, "{e}")?;
                if let Some(p) = point {
                    write!(f, " (point `{p}`)")?;
                }
                Ok(())
            }
            RunError::Setup(s) => write!(f, "cannot start the run: {s}"),
            RunError::Output(s) => write!(f, "writing the outputs: {s}"),
        }
    }
}

impl std::error::Error for RunError {}

/// Name of the point (or body) that owns generalized velocity `dof`.
pub fn point_of_dof(system: &System, dof: usize) -> Option<&str> {
    system
        .points
        .iter()
        .find(|p| {
            let n = p.kind.n_dof(system.dimensions);
            n > 0 && dof >= p.dof_offset && dof < p.dof_offset + n
        })
        .map(|p| p.name.as_str())
        .or_else(|| {
            system
                .bodies
                .iter()
                .find(|b| dof >= b.dof_offset && dof < b.dof_offset + 6)
                .map(|b| b.name.as_str())
        })
}

/// Owner of component `i` of `y = [q, v]`.
fn owner_of_component(system: &System, i: usize) -> Option<&str> {
    if i < system.n_coords {
        // A body's coordinates start at the same offset as its velocities.
        system
            .bodies
            .iter()
            .find(|b| i >= b.coord_offset && i < b.coord_offset + 3 + b.attitude.n_coords())
            .map(|b| b.name.as_str())
            .or_else(|| point_of_dof(system, i))
    } else {
        point_of_dof(system, i - system.n_coords)
    }
}

fn check_model(system: &System, model: &dyn Model) -> Result<(), RunError> {
    let checks: [(&'static str, usize, usize); 5] = [
        (
            "the number of generalized velocities",
            model.n_dof(),
            system.n_dof,
        ),
        (
            "the number of generalized coordinates",
            model.n_coords(),
            system.n_coords,
        ),
        (
            "the number of points",
            model.n_points(),
            system.points.len(),
        ),
        (
            "the number of elements",
            model.n_elements(),
            system.elements.len(),
        ),
        (
            "the number of dimensions",
            model.dimensions(),
            system.dimensions,
        ),
    ];
    for (what, m, s) in checks {
        if m != s {
            return Err(RunError::ModelMismatch {
                what,
                model: m.to_string(),
                system: s.to_string(),
            });
        }
    }
    if model.spec_hash() != system.spec_hash {
        return Err(RunError::ModelMismatch {
            what: "the spec fingerprint",
            model: model.spec_hash().to_string(),
            system: system.spec_hash.clone(),
        });
    }
    Ok(())
}

/// `(q, v, statics report)` of [`initial_state`].
pub type InitialState = (Vec<f64>, Vec<f64>, Option<StaticReport>);

/// Initial `(q, v)` and, for `Initial::Static`, the report of the Newton
/// solve (held points at their given positions, the rest at equilibrium
/// from [`statics::sag_guess`], then at rest).
pub fn initial_state(system: &System, model: &dyn Model) -> Result<InitialState, RunError> {
    check_model(system, model)?;
    let (mut q, v) = system.initial_state();
    match &system.initial {
        Initial::AsGiven => Ok((q, v, None)),
        Initial::RelativeEquilibrium => {
            let eq = crate::orbital::relative_equilibrium(system, model)
                .map_err(|e| RunError::Statics(e, None))?;
            let report = StaticReport {
                iterations: eq.iterations,
                residual: eq.residual,
                held: Vec::new(),
                orbit_rate: Some(eq.rate),
                body_radial_residual: Some(eq.body_radial),
                body_angular_residual: Some(eq.body_angular),
            };
            Ok((eq.q, eq.v, Some(report)))
        }
        Initial::Static { held } => {
            if let Some(&bad) = held.iter().find(|&&i| i >= system.points.len()) {
                return Err(RunError::Setup(format!(
                    "held point index {bad} does not exist"
                )));
            }
            statics::sag_guess(system, &mut q);
            let free = statics::free_dofs(system, held);
            let opts = StaticOptions::for_system(system);
            // A deployer's l₁ and W_dep are not unknowns of the statics.
            let nd = system.n_dof;
            let with_exit;
            let (statics_model, q_dofs): (&dyn Model, &[f64]) = if system.deployers.is_empty() {
                (model, &q)
            } else {
                with_exit = crate::deploy::WithExit {
                    model,
                    tail: [q[nd], q[nd + 1]],
                };
                (&with_exit, &q[..nd])
            };
            let sol = statics::solve(statics_model, q_dofs, &free, &opts).map_err(|e| {
                let point = match &e {
                    StaticError::SingularJacobian { dof, .. } => point_of_dof(system, *dof),
                    StaticError::NonFinite { dof: Some(d), .. } => point_of_dof(system, *d),
                    _ => None,
                };
                RunError::Statics(e, point.map(str::to_string))
            })?;
            let report = StaticReport {
                iterations: sol.iterations,
                residual: sol.residual,
                held: held
                    .iter()
                    .map(|&i| system.points[i].name.clone())
                    .collect(),
                ..StaticReport::default()
            };
            let mut q_eq = sol.q;
            q_eq.extend_from_slice(&q[nd..]);
            Ok((q_eq, vec![0.0; system.n_dof], Some(report)))
        }
    }
}

/// The output times, generated one at a time: `0, interval, 2·interval, …,
/// t_end` (t_end always included) and the shape times within `[0, t_end]`,
/// sorted, with times closer than `1e-9·interval` merged (the shape time's
/// value wins, except at 0 and t_end). Memory is the shape times', whatever
/// the run's length.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutputGrid {
    dt: f64,
    t_end: f64,
    /// Grid multiples `k·dt`, `k = 1..=n` (those within eps of t_end are t_end).
    n: u64,
    /// The next multiple to give.
    k: u64,
    /// Grid multiples a shape time replaces: `(k, time)`, ascending.
    replaced: Vec<(u64, f64)>,
    /// Shape times between grid times, ascending.
    extra: Vec<f64>,
    extra_next: usize,
    replaced_next: usize,
    /// 0: t = 0 next; 1: grid and extras; 2: t_end next; 3: done.
    phase: u8,
    last: Option<f64>,
    /// The next time, already generated (so that peeking costs nothing).
    head: Option<f64>,
}

impl OutputGrid {
    pub fn new(system: &System) -> Self {
        let t_end = system.solver.t_end;
        let dt = system.output.interval;
        let eps = if dt > 0.0 {
            1e-9 * dt
        } else {
            1e-12 * t_end.abs()
        };
        let gridded = dt > 0.0 && dt.is_finite();
        let mut n = 0u64;
        if gridded {
            // Beyond 2⁵³ multiples the times are no longer distinct doubles;
            // such a grid is refused by the size estimate long before.
            n = (t_end / dt + 1e-9).floor().clamp(0.0, 2f64.powi(53)) as u64;
            // A multiple of the interval within eps of t_end is t_end itself
            // (at most the last two: eps is far below the interval).
            for _ in 0..2 {
                if n > 0 && t_end - n as f64 * dt <= eps {
                    n -= 1;
                }
            }
        }
        let mut replaced: Vec<(u64, f64)> = Vec::new();
        let mut extra: Vec<f64> = Vec::new();
        for &t in &system.output.shape_times {
            if !(t.is_finite() && (0.0..=t_end).contains(&t)) {
                continue;
            }
            // A shape time on the grid (up to rounding of k·interval)
            // replaces that grid time, so the sample carries the time the
            // user wrote; 0 and t_end stay exact.
            if t.abs() <= eps || (t_end - t).abs() <= eps {
                continue;
            }
            if gridded {
                let k = (t / dt).round().max(0.0) as u64;
                let hit = (k.saturating_sub(1)..=k + 1)
                    .find(|&k| k >= 1 && k <= n && (k as f64 * dt - t).abs() <= eps);
                if let Some(k) = hit {
                    match replaced.iter_mut().find(|(j, _)| *j == k) {
                        Some(r) => r.1 = t,
                        None => replaced.push((k, t)),
                    }
                    continue;
                }
            }
            if let Some(e) = extra.iter_mut().find(|u| (**u - t).abs() <= eps) {
                *e = t;
            } else {
                extra.push(t);
            }
        }
        replaced.sort_by_key(|r| r.0);
        extra.sort_by(f64::total_cmp);
        let mut grid = OutputGrid {
            dt,
            t_end,
            n,
            k: 1,
            replaced,
            extra,
            extra_next: 0,
            replaced_next: 0,
            phase: 0,
            last: None,
            head: None,
        };
        grid.head = grid.generate();
        grid
    }

    fn grid_time(&self, k: u64) -> f64 {
        match self.replaced[self.replaced_next..].first() {
            Some(&(j, t)) if j == k => t,
            _ => k as f64 * self.dt,
        }
    }

    /// How many times the grid gives in all (from where it started).
    pub fn len_total(&self) -> u64 {
        (1 + self.n).saturating_add(self.extra.len() as u64 + u64::from(self.t_end > 0.0))
    }

    /// The next time without consuming it.
    pub fn peek(&self) -> Option<f64> {
        self.head
    }
}

impl Iterator for OutputGrid {
    type Item = f64;
    fn next(&mut self) -> Option<f64> {
        let t = self.head?;
        self.head = self.generate();
        Some(t)
    }
}

impl OutputGrid {
    /// The time after the last one generated.
    fn generate(&mut self) -> Option<f64> {
        loop {
            let t = match self.phase {
                0 => {
                    self.phase = 1;
                    0.0
                }
                1 => {
                    let g = (self.k <= self.n).then(|| self.grid_time(self.k));
                    let e = self.extra.get(self.extra_next).copied();
                    match (g, e) {
                        (Some(g), Some(e)) if e < g => {
                            self.extra_next += 1;
                            e
                        }
                        (Some(g), _) => {
                            if self
                                .replaced
                                .get(self.replaced_next)
                                .is_some_and(|r| r.0 == self.k)
                            {
                                self.replaced_next += 1;
                            }
                            self.k += 1;
                            g
                        }
                        (None, Some(e)) => {
                            self.extra_next += 1;
                            e
                        }
                        (None, None) => {
                            self.phase = 2;
                            continue;
                        }
                    }
                }
                2 => {
                    self.phase = 3;
                    if self.t_end > 0.0 {
                        self.t_end
                    } else {
                        continue;
                    }
                }
                _ => return None,
            };
            if self.last.is_some_and(|l| t <= l) {
                continue; // merged duplicates
            }
            self.last = Some(t);
            return Some(t);
        }
    }
}

/// All output times at once ([`OutputGrid`] collected; for short runs and
/// tests).
pub fn output_times(system: &System) -> Vec<f64> {
    OutputGrid::new(system).collect()
}

/// `y = [q, v]` (`nq` + `nv`), `y' = [q̇(q, v), a(q, v)]`; events from the
/// model.
struct Dynamics<'a> {
    model: &'a dyn Model,
    nq: usize,
    nv: usize,
    /// A deploying tether: its law moves `l₁` and `W_dep` (the last two
    /// coordinates), and its births and captures are two more events.
    deploy: Option<DeployDynamics<'a>>,
}

struct DeployDynamics<'a> {
    driver: DeployDriver<'a>,
    /// The programme piece in force (the driver moves it at piece ends).
    piece: Option<usize>,
    /// A brake-only mechanism holding the tether (the driver switches it).
    held: bool,
    /// Accelerations the events' dashpot evaluation writes and discards.
    scratch: Vec<f64>,
    /// Whether the kinks' events are located (the deployer's always are).
    kinks: bool,
}

impl Dynamics<'_> {
    /// The model's own events (kinks), located unless `kinks = "step-across"`
    /// with a deployer (whose events are then the only ones).
    fn n_kink_events(&self) -> usize {
        match &self.deploy {
            Some(d) if !d.kinks => 0,
            _ => self.model.n_events(),
        }
    }
}

impl Dynamics<'_> {
    /// A brake-only mechanism's event functions in the state `y` at `t`
    /// ([`DeployDriver::brake_events`]).
    fn brake_events(&mut self, t: f64, y: &[f64]) -> Option<[f64; 2]> {
        let d = self.deploy.as_mut()?;
        if d.driver.n_law_events() == 0 {
            return None;
        }
        let (q, rest) = y.split_at(self.nq);
        let v = &rest[..self.nv];
        let u = d.driver.payout(d.piece, t, y);
        let exit = self.model.exit_state(q).unwrap_or_default();
        // The dashpot's tension pulls on the exit too; its accelerations
        // are not wanted here.
        d.scratch.resize(self.nv, 0.0);
        let (_, damping) = d
            .driver
            .exit_damper(self.model, q, v, u, &exit, &mut d.scratch);
        d.driver.brake_events(&MechanismInput {
            piece: d.piece,
            held: d.held,
            t,
            l1: q[self.nq - 2],
            u,
            exit: &exit,
            damping_tension: damping,
        })
    }
}

impl OdeSystem for Dynamics<'_> {
    fn len(&self) -> usize {
        self.nq + self.nv + self.deploy.as_ref().map_or(0, |d| d.driver.tail())
    }
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        let (q, rest) = y.split_at(self.nq);
        let v = &rest[..self.nv];
        let (dq, rest) = dy.split_at_mut(self.nq);
        let (dv, dtail) = rest.split_at_mut(self.nv);
        self.model.coordinate_rates(q, v, dq);
        self.model.accelerations(q, v, dv);
        if let Some(d) = &self.deploy {
            if let Some(b) = d.driver.brake_accelerations(self.model, q, v, dv) {
                // A brake: its tension on the newest node and its reaction
                // on the deployer; W_dep is their work −N u (u relative to
                // E). l₁ follows from the state.
                dq[self.nq - 2] = 0.0;
                dq[self.nq - 1] = -b.tension * b.rate;
                return;
            }
            let u = d.driver.payout(d.piece, t, y);
            let exit = self.model.exit_state(q).unwrap_or_default();
            let (damper, damping_tension) = d.driver.exit_damper(self.model, q, v, u, &exit, dv);
            dq[self.nq - 2] = u;
            let l1 = q[self.nq - 2];
            match d.driver.mechanism_rates(&MechanismInput {
                piece: d.piece,
                held: d.held,
                t,
                l1,
                u,
                exit: &exit,
                damping_tension,
            }) {
                // A mechanism: m₃ u̇ = N_exit − F_c. Its ½ m₃ u² is the
                // system's, so W_dep is what leaves it: the control force's
                // work and the dashpot's loss −c (Ḋ − u)² (its power on the
                // node plus its pull on l₁).
                Some((du, fc_power)) => {
                    // A reel at a body: its spin couples u̇ and the body's
                    // turning.
                    dtail[0] = if d.held {
                        du
                    } else {
                        d.driver.reel_coupling(self.model, q, v, u, du, dv)
                    };
                    dq[self.nq - 1] = damper + damping_tension * u - fc_power;
                }
                None => dq[self.nq - 1] = exit.energy_rate * u + damper,
            }
        }
    }
    fn n_events(&self) -> usize {
        self.n_kink_events()
            + self
                .deploy
                .as_ref()
                .map_or(0, |d| DeployDriver::N_EVENTS + d.driver.n_law_events())
    }
    fn events(&mut self, t: f64, y: &[f64], g: &mut [f64]) {
        let (q, rest) = y.split_at(self.nq);
        let v = &rest[..self.nv];
        let nk = self.n_kink_events();
        if nk > 0 {
            self.model.events(q, &mut g[..nk]);
        }
        if let Some(d) = &self.deploy {
            d.driver.events(self.model, q, v, &mut g[nk..]);
        }
        if let Some(b) = self.brake_events(t, y) {
            let n = nk + DeployDriver::N_EVENTS;
            g[n..n + 2].copy_from_slice(&b);
        }
    }
}

/// Integrator settings from the spec's `[solver]`: method, tolerances and
/// step limits; for RKF45 the 5th-order solution propagated (local
/// extrapolation; Dormand–Prince and DOP853 always propagate their higher
/// order); the rest
/// (controller constants, max-norm, event location) are [`Options::default`].
pub fn integrator_options(system: &System) -> Options {
    let s = &system.solver;
    Options {
        atol: s.atol,
        rtol: s.rtol,
        initial_step: s.initial_step,
        min_step: s.min_step,
        max_step: s.max_step,
        max_steps: s.max_steps,
        // Propagate the 5th-order solution, as the Watts–Shampine RKF45 and
        // SLATEC's DEFEHL do: at the paper's tolerances it halves the energy
        // drift of falling-120kg (5.3e-8 → 2.0e-8 J) for the same steps.
        local_extrapolation: true,
        method: s.method,
        norm: s.error_norm,
        // A deployer's births and captures are events whatever the kinks.
        locate_events: s.kinks == Kinks::Locate || !system.deployers.is_empty(),
        ..Options::default()
    }
}

/// Everything the driver carries from step to step: with the sink's own
/// state, a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DriverState {
    pub stepper: StepperState,
    pub grid: OutputGrid,
    pub audit: EnergyAudit,
    pub last_total: f64,
    pub external0: f64,
    /// Statics report of the initial state (for the summary).
    pub statics: Option<StaticReport>,
    /// The deployer's piece, ledger and events.
    pub deploy: Option<DeployState>,
    /// The next checkpoint time.
    pub next_checkpoint: Option<f64>,
    /// The initial state (it fixes the libration angles' reference
    /// verticals) and the peak trackers, when the run locates peaks.
    pub y0: Vec<f64>,
    pub peaks: Option<TrackerState>,
}

/// Integrates the system from its initial state to `solver.t_end` with
/// [`integrator_options`], keeping the samples in memory.
pub fn run(system: &System, model: &dyn Model, opts: &RunOptions) -> Result<RunRecord, RunError> {
    run_with(system, model, opts, &integrator_options(system))
}

/// [`run`] with explicit integrator settings (e.g. local extrapolation);
/// `t_end` still comes from the system.
pub fn run_with(
    system: &System,
    model: &dyn Model,
    opts: &RunOptions,
    iopts: &Options,
) -> Result<RunRecord, RunError> {
    let mut samples: Vec<Sample> = Vec::new();
    let mut record = run_to(system, model, opts, iopts, &mut samples)?;
    record.samples = samples;
    Ok(record)
}

/// The header of a run's record: names and sizes, no samples.
pub fn record_header(system: &System) -> RunRecord {
    RunRecord {
        model: system.name.clone(),
        dimensions: system.dimensions,
        point_names: system.points.iter().map(|p| p.name.clone()).collect(),
        element_names: system.elements.iter().map(|e| e.name.clone()).collect(),
        element_ends: system.elements.iter().map(|e| (e.a, e.b)).collect(),
        samples: Vec::new(),
        stats: Stats::default(),
        audit: EnergyAudit::default(),
        outcome: Outcome::Completed,
        statics: None,
        peaks: None,
        deploy_layout: system.deployers.first().map(DeployLayout::of),
        deployment: None,
    }
}

/// Runs the system, handing every output sample to `sink` as it is made;
/// returns the record without samples (statistics, audits, outcome).
pub fn run_to(
    system: &System,
    model: &dyn Model,
    opts: &RunOptions,
    iopts: &Options,
    sink: &mut dyn RunSink,
) -> Result<RunRecord, RunError> {
    let wall = Instant::now();
    let (q0, v0, statics) = initial_state(system, model)?;
    let n = system.n_coords;
    let s = &system.solver;
    iopts
        .validate()
        .map_err(|e| RunError::Setup(e.to_string()))?;
    if !(s.t_end.is_finite() && s.t_end >= 0.0) {
        return Err(RunError::Setup(format!(
            "t_end = {} must be finite and >= 0",
            s.t_end
        )));
    }
    let mut y0 = q0;
    y0.extend_from_slice(&v0);
    if let Some(i) = y0.iter().position(|x| !x.is_finite()) {
        let point = owner_of_component(system, i).unwrap_or("?");
        return Err(RunError::Setup(format!(
            "the initial state of point `{point}` is NaN or infinite"
        )));
    }
    let e0 = model.energy(&y0[..n], &y0[n..]);
    if !e0.total().is_finite() {
        return Err(RunError::Setup(
            "the initial energy is NaN or infinite".into(),
        ));
    }
    if let Some(why) = model.singularity(&y0[..n]) {
        return Err(RunError::Setup(why));
    }
    let deployer = DeployDriver::of(system);
    let deploy_state = deployer.map(|d| d.initial_state()).unwrap_or_default();
    // A mechanism's u, after [q, v]: at rest with the tether for a static
    // or relative-equilibrium start (nothing leaves the exit yet), the
    // nominal ṡ_p(0) for a state as given.
    let mut y0_full = y0.clone();
    if let Some(d) = deployer.filter(|d| d.mechanism().is_some()) {
        y0_full.push(match system.initial {
            Initial::AsGiven => d.rate(deploy_state.piece, 0.0),
            _ => 0.0,
        });
    }
    let e0_total = e0.total() + deployer.map_or(0.0, |d| d.kinetic(model, &y0_full));
    let mut deploy_state = deploy_state;
    let mut dynamics = Dynamics {
        model,
        nq: n,
        nv: system.n_dof,
        deploy: deployer.map(|driver| DeployDynamics {
            driver,
            piece: deploy_state.piece,
            held: false,
            scratch: Vec::new(),
            kinks: s.kinks == Kinks::Locate,
        }),
    };
    // A brake-only mechanism starting at rest holds the tether unless the
    // exit already pulls harder than its brake.
    if y0_full.last() == Some(&0.0) {
        // Held, the second event function is the slip N_exit − max(F_c, 0).
        if let Some(d) = dynamics.deploy.as_mut() {
            d.held = true;
        }
        let slip = dynamics.brake_events(0.0, &y0_full).map(|[_, slip]| slip);
        deploy_state.held = slip.is_some_and(|slip| slip <= 0.0);
        if let Some(d) = dynamics.deploy.as_mut() {
            d.held = deploy_state.held;
        }
    }
    let stepper = Stepper::new(dynamics, 0.0, &y0_full, s.t_end, iopts)
        .map_err(|e| RunError::Setup(e.to_string()))?;
    let mut quantities = ModelQuantities::new(model, system, &y0);
    let located = stepper.system().n_kink_events();
    // (A mechanism's u after [q, v] is in the state the tracker sees.)
    let peaks = (!opts.no_peaks).then(|| {
        let mut tracker = quantities.tracker_with_events(located);
        tracker.start(0.0, &y0_full, &mut quantities);
        tracker
    });
    let mut driver = Driver {
        system,
        model,
        opts,
        n,
        stepper,
        grid: OutputGrid::new(system),
        audit: EnergyAudit {
            initial_total: e0_total,
            peak_kinetic: e0.kinetic,
            ..EnergyAudit::default()
        },
        last_total: e0_total,
        external0: e0.external,
        statics,
        next_checkpoint: opts.checkpoint_every.filter(|d| *d > 0.0),
        sample: Sample::default(),
        wall,
        last_sample_t: None,
        quantities,
        peaks,
        y0: y0.clone(),
        deployer,
        deploy_state,
    };
    if driver.grid.peek() == Some(0.0) {
        driver.grid.next();
        driver.write_sample(0.0, &y0_full, sink)?;
    }
    driver.run(sink)
}

/// Continues a checkpointed run ([`RunSink::checkpoint`]) of the same
/// system, model and integrator settings, handing the samples after the
/// checkpoint to `sink`.
pub fn resume_to(
    system: &System,
    model: &dyn Model,
    opts: &RunOptions,
    iopts: &Options,
    state: DriverState,
    sink: &mut dyn RunSink,
) -> Result<RunRecord, RunError> {
    check_model(system, model)?;
    let deployer = DeployDriver::of(system);
    let deploy_state = state.deploy.clone().unwrap_or_default();
    if deployer.is_some() != state.deploy.is_some() {
        return Err(RunError::Setup(
            "the checkpoint's deployment does not match the model".into(),
        ));
    }
    let (nq, nv) = match &deployer {
        Some(d) => d.split(state.stepper.y.len()),
        None => (system.n_coords, system.n_dof),
    };
    let dynamics = Dynamics {
        model,
        nq,
        nv,
        deploy: deployer.map(|driver| DeployDynamics {
            driver,
            piece: deploy_state.piece,
            held: deploy_state.held,
            scratch: Vec::new(),
            kinks: system.solver.kinks == Kinks::Locate,
        }),
    };
    let stepper = Stepper::restore(dynamics, state.stepper, iopts)
        .map_err(|e| RunError::Setup(e.to_string()))?;
    if state.y0.len() != system.n_coords + system.n_dof {
        return Err(RunError::Setup(
            "the checkpoint's initial state does not match the model".into(),
        ));
    }
    let quantities = ModelQuantities::new(model, system, &state.y0);
    let peaks = match state.peaks {
        Some(p) => Some(
            PeakTracker::try_from(p)
                .map_err(|e| RunError::Setup(format!("the checkpoint's peaks: {e}")))?,
        ),
        None => None,
    };
    let mut driver = Driver {
        system,
        model,
        opts,
        n: nq,
        stepper,
        grid: state.grid,
        audit: state.audit,
        last_total: state.last_total,
        external0: state.external0,
        statics: state.statics,
        next_checkpoint: state.next_checkpoint,
        sample: Sample::default(),
        wall: Instant::now(),
        last_sample_t: None,
        quantities,
        peaks,
        y0: state.y0,
        deployer,
        deploy_state,
    };
    driver.run(sink)
}

/// The loop over the steps and its observers.
struct Driver<'a> {
    system: &'a System,
    model: &'a dyn Model,
    opts: &'a RunOptions,
    /// Length of `q`.
    n: usize,
    stepper: Stepper<Dynamics<'a>>,
    grid: OutputGrid,
    audit: EnergyAudit,
    last_total: f64,
    external0: f64,
    statics: Option<StaticReport>,
    next_checkpoint: Option<f64>,
    /// Reused for every output sample.
    sample: Sample,
    wall: Instant,
    last_sample_t: Option<f64>,
    quantities: ModelQuantities<'a>,
    peaks: Option<PeakTracker>,
    y0: Vec<f64>,
    deployer: Option<DeployDriver<'a>>,
    deploy_state: DeployState,
}

impl Driver<'_> {
    fn write_sample(&mut self, t: f64, y: &[f64], sink: &mut dyn RunSink) -> Result<(), RunError> {
        let (q, v) = self.qv(y);
        let energy = self.energy(y);
        let s = &mut self.sample;
        let (np, dims, ne) = (
            self.system.points.len(),
            self.system.dimensions,
            self.system.elements.len(),
        );
        s.t = t;
        s.q.clear();
        s.q.extend_from_slice(q);
        s.v.clear();
        s.v.extend_from_slice(v);
        s.positions.resize(np * dims, 0.0);
        s.velocities.resize(np * dims, 0.0);
        s.elements.resize(ne, ElementState::default());
        self.model.positions(q, &mut s.positions);
        self.model.velocities(q, v, &mut s.velocities);
        self.model.element_states(q, &mut s.elements);
        s.energy = energy;
        s.work = -(s.energy.external - self.external0);
        s.momentum = self.model.momentum(q, v);
        // A reel's spin at a body is angular momentum beside the kernels'.
        if let (Some(m), Some(h)) = (
            s.momentum.as_mut(),
            self.deployer.and_then(|d| d.spin(self.model, y)),
        ) {
            for (l, x) in m.angular.iter_mut().zip(h) {
                *l += x;
            }
        }
        s.body = self.model.body_state(q, v);
        s.deployment = self
            .deployer
            .map(|d| d.sample(self.model, &self.deploy_state, t, y));
        if let (Some(d), Some(x)) = (self.deployer, s.deployment) {
            // Material not yet born is in the store, at the exit.
            let dep = d.deployer;
            let (ep, ev) = (dep.exit * dims, (dep.exit + 1) * dims);
            let (e, ve) = (s.positions[ep..ev].to_vec(), s.velocities[ep..ev].to_vec());
            for p in dep.first_point + x.nodes..dep.first_point + dep.capacity {
                s.positions[p * dims..(p + 1) * dims].copy_from_slice(&e);
                s.velocities[p * dims..(p + 1) * dims].copy_from_slice(&ve);
            }
            for e in dep.first_element + x.nodes..dep.first_element + dep.capacity {
                s.elements[e] = ElementState::default();
            }
            if let Some(b) = d.brake_element_state(self.model, q, v) {
                s.elements[dep.exit_element] = b;
            }
        }
        self.last_sample_t = Some(t);
        sink.sample(&self.sample).map_err(RunError::Output)
    }

    fn state(&self) -> DriverState {
        DriverState {
            stepper: self.stepper.checkpoint(),
            grid: self.grid.clone(),
            audit: self.audit.clone(),
            last_total: self.last_total,
            external0: self.external0,
            statics: self.statics.clone(),
            next_checkpoint: self.next_checkpoint,
            y0: self.y0.clone(),
            peaks: self.peaks.clone().map(TrackerState::from),
            deploy: self.deployer.map(|_| self.deploy_state.clone()),
        }
    }

    /// `(q, v)` of the state `y` (a mechanism's `u` after them left out).
    fn qv<'y>(&self, y: &'y [f64]) -> (&'y [f64], &'y [f64]) {
        match self.deployer {
            Some(d) => {
                let (q, v, _) = d.parts(y);
                (q, v)
            }
            None => y.split_at(self.n),
        }
    }

    /// The system's energy in the state `y`: the kernels', and a
    /// mechanism's `½ m₃ u²` in the kinetic.
    fn energy(&self, y: &[f64]) -> crate::model::Energy {
        let (q, v) = self.qv(y);
        let mut e = self.model.energy(q, v);
        if let Some(d) = self.deployer {
            e.kinetic += d.kinetic(self.model, y);
        }
        e
    }

    /// The deployer's share of the energy audit: `W_dep` (the last
    /// coordinate) and the events' changes.
    fn deploy_energy(&self, q: &[f64]) -> f64 {
        match self.deployer {
            Some(_) => q[q.len() - 1] + self.deploy_state.event_energy,
            None => 0.0,
        }
    }

    /// Where the stepper must stop next: the next output time or the end of
    /// the deployer's programme piece, whichever comes first.
    fn next_stop(&self) -> Option<f64> {
        let piece_end = self
            .deployer
            .and_then(|d| d.piece_end(self.deploy_state.piece))
            .filter(|&t| t > self.stepper.t());
        match (self.grid.peek(), piece_end) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// After an accepted step of a deploying run: a birth or a capture if
    /// the step ended on one, the next programme piece at a piece's end.
    /// `Err((reason, point))` ends the run.
    /// `Err` ends the run.
    fn deploy_step(
        &mut self,
        info: &crate::integrate::StepInfo,
    ) -> Result<(), (String, Option<String>)> {
        let Some(d) = self.deployer else {
            return Ok(());
        };
        let t = info.t;
        let nk = self.stepper.system().n_kink_events();
        let mut new_state = None;
        if d.is_brake() {
            let y = self.stepper.y();
            let (nq, _) = d.split(y.len());
            let rate = d
                .boundary(self.model, &y[..nq], &y[nq..])
                .map_or(0.0, |b| b.rate);
            match info.event.filter(|&k| k >= nk).map(|k| k - nk) {
                // l₁ grows only while u > 0.
                Some(0) if rate > 0.0 => {
                    let r = d.brake_birth(self.model, &mut self.deploy_state, t, y);
                    new_state = Some(r.map_err(|e| (e.to_string(), None))?);
                }
                // u fell through 0: located, the step ends just past the
                // root (a rising crossing, after a start from rest, is not
                // a stop) ...
                Some(1) if rate <= 0.0 => {
                    return Err(d.brake_stop(self.model, y).expect("a brake").reason())
                }
                // ... or a step ended with u < 0 beyond the integrator's
                // absolute tolerance (a start from rest the brake holds
                // back, whose u has no sign to change from; at rest u is
                // rounding, ~1e-22 m/s).
                _ if rate < -self.system.solver.atol => {
                    return Err(d.brake_stop(self.model, y).expect("a brake").reason())
                }
                _ => {}
            }
        } else {
            let y = self.stepper.y().to_vec();
            let u = d.payout(self.deploy_state.piece, t, &y);
            let (nq, _) = d.split(y.len());
            let l1 = y[nq - 2];
            let l = d.deployer.element_length;
            // The birth threshold crossed upwards, or l₁ crossed 0 downwards
            // (a crossing the other way is the other side of an event just
            // done). A crossing from exactly a threshold shows no sign
            // change (a retrieval starting at s₀ = n₀ l, with l₁ = 0): a
            // step that ends past one does the event there.
            let r = match info.event.filter(|&k| k >= nk).map(|k| k - nk) {
                Some(0) if u > 0.0 => Some(d.birth(self.model, &mut self.deploy_state, t, &y)),
                Some(1) if u < 0.0 => Some(d.capture(self.model, &mut self.deploy_state, t, &y)),
                _ if u > 0.0 && l1 > l => Some(d.birth(self.model, &mut self.deploy_state, t, &y)),
                _ if u < 0.0 && l1 < 0.0 => {
                    Some(d.capture(self.model, &mut self.deploy_state, t, &y))
                }
                _ => None,
            };
            if let Some(r) = r {
                new_state = Some(r.map_err(|e| (e.to_string(), None))?);
            }
            if d.n_law_events() > 0 && new_state.is_none() {
                new_state = self.brake_switch(info, nk, &y);
            }
        }
        if info.landed && d.piece_end(self.deploy_state.piece) == Some(t) {
            self.deploy_state.piece = d.next_piece(self.deploy_state.piece);
            self.stepper
                .system_mut()
                .deploy
                .as_mut()
                .expect("deployer")
                .piece = self.deploy_state.piece;
            // The rate jumps: the method's history is from the old piece.
            new_state.get_or_insert_with(|| self.stepper.y().to_vec());
        }
        if let Some(y) = new_state {
            let (nq, nv) = d.split(y.len());
            let sys = self.stepper.system_mut();
            sys.nq = nq;
            sys.nv = nv;
            self.n = nq;
            self.stepper
                .set_state(t, &y)
                .map_err(|e| (e.to_string(), None))?;
            if let Some(next) = self.next_stop() {
                self.stepper.set_stop_time(next);
            }
        }
        Ok(())
    }

    /// A brake-only mechanism after a step ending at `y`: it holds the
    /// tether where `u` fell through 0 (the state's `u` set to 0), and lets
    /// go where the exit's pull rose past its brake. Returns the state to
    /// restart from on a switch (the rates change law there).
    fn brake_switch(
        &mut self,
        info: &crate::integrate::StepInfo,
        nk: usize,
        y: &[f64],
    ) -> Option<Vec<f64>> {
        let held = self.deploy_state.held;
        let [_, g] = self.stepper.system_mut().brake_events(info.t, y)?;
        let located = info.event.filter(|&k| k >= nk).map(|k| k - nk) == Some(3);
        // Located, the step ends just past the root; a step that ends with u
        // below 0 beyond the absolute tolerance without it (u had no sign
        // to change from) holds too.
        let switch = if held {
            located && g >= 0.0
        } else {
            (located && g <= 0.0) || g < -self.system.solver.atol
        };
        if !switch {
            return None;
        }
        self.deploy_state.held = !held;
        self.stepper
            .system_mut()
            .deploy
            .as_mut()
            .expect("deployer")
            .held = !held;
        let mut y = y.to_vec();
        if !held {
            // At rest: ½ m₃ u² was rounding, |u| below the tolerance.
            *y.last_mut().expect("u") = 0.0;
        }
        Some(y)
    }

    /// After [`Driver::deploy_step`]: a state it replaced (a birth, a
    /// capture, a new programme piece) is new to the peaks' tracker, with
    /// the elements and points that exist now, and its derivative history
    /// starts there.
    fn peaks_after_deploy(&mut self, t: f64) {
        if self.stepper.has_last_step() {
            return;
        }
        if let Some(tracker) = &mut self.peaks {
            let y = self.stepper.y().to_vec();
            tracker.on_set_state(t, &y, &mut self.quantities);
        }
    }

    fn audit_step(&mut self, t: f64) -> Result<(), String> {
        let y = self.stepper.y();
        let e = self.energy(y);
        let total = e.total() - self.deploy_energy(&y[..self.n]);
        if !total.is_finite() {
            return Err("the energy became NaN or infinite".into());
        }
        let drift = total - self.audit.initial_total;
        if drift.abs() > self.audit.max_abs_drift {
            self.audit.max_abs_drift = drift.abs();
            self.audit.max_drift_time = t;
        }
        self.audit.peak_kinetic = self.audit.peak_kinetic.max(e.kinetic);
        self.last_total = total;
        Ok(())
    }

    fn run(&mut self, sink: &mut dyn RunSink) -> Result<RunRecord, RunError> {
        if let Some(t) = self.next_stop() {
            self.stepper.set_stop_time(t);
        }
        let mut progress = Progress::new(self.opts.progress, self.system.solver.t_end);
        let stop = self.opts.stop.clone();
        let outcome = loop {
            if stop.as_ref().is_some_and(|s| s.load(Ordering::Relaxed)) {
                // Resumable from here; the state reached is the last sample.
                let t = self.stepper.t();
                sink.checkpoint(&self.state()).map_err(RunError::Output)?;
                if self.last_sample_t != Some(t) {
                    let y = self.stepper.y().to_vec();
                    self.write_sample(t, &y, sink)?;
                }
                break Outcome::Interrupted { t };
            }
            match self.stepper.step() {
                StepResult::Accepted(info) => {
                    let t = info.t;
                    if let Some(tr) = &self.opts.t_reached {
                        tr.store(t.to_bits(), Ordering::Relaxed);
                    }
                    if info.landed && self.grid.peek() == Some(t) {
                        self.grid.next();
                        let y = self.stepper.y().to_vec();
                        self.write_sample(t, &y, sink)?;
                    }
                    if info.landed {
                        if let Some(next) = self.next_stop() {
                            self.stepper.set_stop_time(next);
                        }
                    }
                    // The peaks first: a birth or a capture replaces the
                    // state, and the step's dense output with it.
                    if let Some(tracker) = &mut self.peaks {
                        tracker.on_step(&mut self.stepper, &info, &mut self.quantities);
                    }
                    if let Err((reason, point)) = self.deploy_step(&info) {
                        break Outcome::Diverged { t, point, reason };
                    }
                    self.peaks_after_deploy(t);
                    let reason = match self.model.singularity(&self.stepper.y()[..self.n]) {
                        Some(why) => Some(why),
                        None => self.audit_step(t).err(),
                    };
                    if let Some(reason) = reason {
                        break Outcome::Diverged {
                            t,
                            point: None,
                            reason,
                        };
                    }
                    progress.update(t, &self.stepper);
                    if let Some(tc) = self.next_checkpoint {
                        if t >= tc && t < self.stepper.t_end() {
                            let every = self.opts.checkpoint_every.unwrap_or(f64::INFINITY);
                            self.next_checkpoint =
                                Some(tc + every * ((t - tc) / every + 1.0).floor());
                            sink.checkpoint(&self.state()).map_err(RunError::Output)?;
                        }
                    }
                }
                StepResult::Completed => break Outcome::Completed,
                StepResult::Diverged {
                    t,
                    component,
                    divergence,
                } => break self.diverged(t, component, &divergence),
            }
        };
        progress.finish();

        let mut audit = self.audit.clone();
        audit.final_drift = self.last_total - audit.initial_total;
        audit.relative_to_peak_kinetic = if audit.peak_kinetic > 0.0 {
            audit.max_abs_drift / audit.peak_kinetic
        } else {
            0.0
        };
        let st = self.stepper.stats();
        let mut record = record_header(self.system);
        record.stats = Stats {
            accepted_steps: st.accepted_steps,
            rejected_steps: st.rejected_steps,
            rhs_evaluations: st.rhs_evaluations,
            events_located: st.events_located,
            smallest_step: st.smallest_step,
            largest_step: st.largest_step,
            wall_time_s: self.wall.elapsed().as_secs_f64(),
        };
        record.audit = audit;
        record.outcome = outcome;
        record.statics = self.statics.clone();
        record.peaks = self.peaks.as_ref().map(|t| t.report(&self.quantities));
        if let Some(d) = self.deployer {
            let y = self.stepper.y();
            let last = d.sample(self.model, &self.deploy_state, self.stepper.t(), y);
            let st = &self.deploy_state;
            record.deployment = Some(DeployReport {
                births: st.births,
                captures: st.captures,
                events: st.events.clone(),
                nodes: last.nodes,
                deployed_length: last.deployed_length,
                work: last.work,
                event_energy: st.event_energy,
            });
        }
        Ok(record)
    }

    fn diverged(&self, t: f64, component: Option<usize>, divergence: &Divergence) -> Outcome {
        let point = component
            .and_then(|i| owner_of_component(self.system, i))
            .map(str::to_string);
        let reason = match (divergence, &point) {
            (Divergence::NonFinite, Some(p)) => format!(
                "the state of point `{p}` became NaN or infinite (a force on it, or its \
                 acceleration, evaluated to NaN or infinity)"
            ),
            (Divergence::StepTooSmall { .. }, Some(p)) => {
                format!("{divergence}; the largest error was at point `{p}`")
            }
            _ => divergence.to_string(),
        };
        Outcome::Diverged { t, point, reason }
    }
}

/// Progress on a terminal: simulated time, simulated seconds per wall
/// second, ETA, accepted/rejected steps. Shown once a run has taken a
/// second; the clock is read every 64 steps.
struct Progress {
    wanted: bool,
    t_end: f64,
    start: Instant,
    bar: Option<indicatif::ProgressBar>,
    steps: u64,
    /// Simulated time and wall time when the bar appeared.
    t0: f64,
    w0: Duration,
}

impl Progress {
    fn new(wanted: bool, t_end: f64) -> Self {
        Progress {
            wanted: wanted && std::io::stderr().is_terminal(),
            t_end,
            start: Instant::now(),
            bar: None,
            steps: 0,
            t0: 0.0,
            w0: Duration::ZERO,
        }
    }

    fn permille(&self, t: f64) -> u64 {
        let frac = if self.t_end > 0.0 {
            (t / self.t_end).clamp(0.0, 1.0)
        } else {
            1.0
        };
        (frac * 1000.0) as u64
    }

    fn update<S: OdeSystem>(&mut self, t: f64, stepper: &Stepper<S>) {
        self.steps += 1;
        if !self.wanted || !self.steps.is_multiple_of(64) {
            return;
        }
        let elapsed = self.start.elapsed();
        if self.bar.is_none() {
            if elapsed < Duration::from_secs(1) {
                return;
            }
            let bar = indicatif::ProgressBar::new(1000).with_elapsed(elapsed);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{wide_bar}] {msg}, eta {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            // Start from where the run is, so the rate (and eta) only counts
            // progress made while the bar is shown.
            bar.set_position(self.permille(t));
            bar.reset_eta();
            self.t0 = t;
            self.w0 = elapsed;
            self.bar = Some(bar);
        }
        if let Some(bar) = &self.bar {
            let st = stepper.stats();
            let wall = (elapsed - self.w0).as_secs_f64();
            let rate = if wall > 0.0 {
                (t - self.t0) / wall
            } else {
                0.0
            };
            bar.set_position(self.permille(t));
            bar.set_message(format!(
                "t = {t:.4}/{} s, {rate:.3e} sim s/s, {} accepted / {} rejected steps",
                self.t_end, st.accepted_steps, st.rejected_steps
            ));
        }
    }

    fn finish(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
    }
}
