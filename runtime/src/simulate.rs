//! The run driver: initial state (as given, or static equilibrium), time
//! integration of `y = [q, v]`, `y' = [q̇(q, v), a(q, v)]` with the spec's
//! method (`q̇ = v` but for a body's kinematics),
//! output samples, the energy audit on every accepted step, divergence
//! reporting in the model's own words (point names), and the progress bar.
//!
//! Setup failures (a model that does not match its system, statics that do
//! not converge, bad solver settings) are [`RunError`]s. A run that starts
//! and then goes bad is still a [`RunRecord`], with
//! [`Outcome::Diverged`] and the samples up to that point.

use std::fmt;
use std::io::IsTerminal;
use std::time::{Duration, Instant};

use tros_spec::{Initial, Kinks, System};

use crate::integrate::{self, Divergence, Observer, OdeSystem, Options, Termination};
use crate::model::{ElementState, Model};
use crate::record::{EnergyAudit, Outcome, RunRecord, Sample, StaticReport, Stats};
use crate::statics::{self, StaticError, StaticOptions};

/// Options of a run that are not part of the model.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunOptions {
    /// Show a progress bar on stderr, if stderr is a terminal and the run
    /// takes more than a second.
    pub progress: bool,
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
            let sol = statics::solve(model, &q, &free, &opts).map_err(|e| {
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
            Ok((sol.q, vec![0.0; system.n_dof], Some(report)))
        }
    }
}

/// Output times: `0, interval, 2·interval, …, t_end` (t_end always
/// included) and the shape times within `[0, t_end]`, sorted, with times
/// closer than `1e-9·interval` merged (the shape time's value wins, except
/// at 0 and t_end).
pub fn output_times(system: &System) -> Vec<f64> {
    let t_end = system.solver.t_end;
    let dt = system.output.interval;
    let eps = if dt > 0.0 {
        1e-9 * dt
    } else {
        1e-12 * t_end.abs()
    };
    let mut times = vec![0.0];
    if dt > 0.0 && dt.is_finite() {
        let n = (t_end / dt + 1e-9).floor() as usize;
        // A multiple of the interval within eps of t_end is t_end itself.
        times.extend((1..=n).map(|k| k as f64 * dt).filter(|&t| t_end - t > eps));
    }
    if t_end > 0.0 {
        times.push(t_end);
    }
    for &t in &system.output.shape_times {
        if !(t.is_finite() && (0.0..=t_end).contains(&t)) {
            continue;
        }
        // A shape time on the grid (up to rounding of k·interval) replaces
        // that grid time, so the sample carries the time the user wrote;
        // 0 and t_end stay exact.
        match times.iter().position(|&u| (u - t).abs() <= eps) {
            Some(i) if times[i] != 0.0 && times[i] != t_end => times[i] = t,
            Some(_) => {}
            None => times.push(t),
        }
    }
    times.sort_by(f64::total_cmp);
    times.dedup();
    times
}

/// `y = [q, v]` (`nq` + `nv`), `y' = [q̇(q, v), a(q, v)]`; events from the
/// model.
struct Dynamics<'a> {
    model: &'a dyn Model,
    nq: usize,
    nv: usize,
}

impl OdeSystem for Dynamics<'_> {
    fn len(&self) -> usize {
        self.nq + self.nv
    }
    fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) {
        let (q, v) = y.split_at(self.nq);
        let (dq, dv) = dy.split_at_mut(self.nq);
        self.model.coordinate_rates(q, v, dq);
        self.model.accelerations(q, v, dv);
    }
    fn n_events(&self) -> usize {
        self.model.n_events()
    }
    fn events(&mut self, _t: f64, y: &[f64], g: &mut [f64]) {
        self.model.events(&y[..self.nq], g);
    }
}

/// Samples, energy audit and progress.
struct Recorder<'a> {
    model: &'a dyn Model,
    /// Length of `q`.
    n: usize,
    external0: f64,
    samples: Vec<Sample>,
    audit: EnergyAudit,
    last_total: f64,
    n_points: usize,
    n_elements: usize,
    dims: usize,
    t_end: f64,
    start: Instant,
    progress_wanted: bool,
    bar: Option<indicatif::ProgressBar>,
    steps: usize,
}

impl Recorder<'_> {
    fn sample(&self, t: f64, y: &[f64]) -> Sample {
        let (q, v) = y.split_at(self.n);
        let mut positions = vec![0.0; self.n_points * self.dims];
        let mut velocities = vec![0.0; self.n_points * self.dims];
        self.model.positions(q, &mut positions);
        self.model.velocities(q, v, &mut velocities);
        let mut elements = vec![ElementState::default(); self.n_elements];
        self.model.element_states(q, &mut elements);
        let energy = self.model.energy(q, v);
        Sample {
            momentum: self.model.momentum(q, v),
            body: self.model.body_state(q, v),
            t,
            q: q.to_vec(),
            v: v.to_vec(),
            positions,
            velocities,
            elements,
            energy,
            work: -(energy.external - self.external0),
        }
    }

    fn audit_step(&mut self, t: f64, y: &[f64]) -> Result<(), String> {
        let (q, v) = y.split_at(self.n);
        let e = self.model.energy(q, v);
        let total = e.total();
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

    fn progress_permille(&self, t: f64) -> u64 {
        let frac = if self.t_end > 0.0 {
            (t / self.t_end).clamp(0.0, 1.0)
        } else {
            1.0
        };
        (frac * 1000.0) as u64
    }

    fn progress(&mut self, t: f64) {
        self.steps += 1;
        if !self.progress_wanted {
            return;
        }
        if self.bar.is_none() {
            // Only look at the clock now and then; create the bar once the
            // run has taken a second.
            if !self.steps.is_multiple_of(64) || self.start.elapsed() < Duration::from_secs(1) {
                return;
            }
            let bar = indicatif::ProgressBar::new(1000).with_elapsed(self.start.elapsed());
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{wide_bar}] {msg} eta {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            // Start from where the run is, so the rate (and eta) only counts
            // progress made while the bar is shown.
            bar.set_position(self.progress_permille(t));
            bar.reset_eta();
            self.bar = Some(bar);
        }
        if let Some(bar) = &self.bar {
            if self.steps.is_multiple_of(16) {
                bar.set_position(self.progress_permille(t));
                bar.set_message(format!("t = {t:.4}/{} s", self.t_end));
            }
        }
    }
}

impl Observer for Recorder<'_> {
    fn step(&mut self, t: f64, y: &[f64]) -> Result<(), String> {
        if let Some(why) = self.model.singularity(&y[..self.n]) {
            return Err(why);
        }
        self.audit_step(t, y)?;
        self.progress(t);
        Ok(())
    }
    fn output(&mut self, t: f64, y: &[f64]) {
        let s = self.sample(t, y);
        self.samples.push(s);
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
        locate_events: s.kinks == Kinks::Locate,
        ..Options::default()
    }
}

/// Integrates the system from its initial state to `solver.t_end` with
/// [`integrator_options`].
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
    let mut rec = Recorder {
        model,
        n,
        external0: e0.external,
        samples: Vec::new(),
        audit: EnergyAudit {
            initial_total: e0.total(),
            peak_kinetic: e0.kinetic,
            ..EnergyAudit::default()
        },
        last_total: e0.total(),
        n_points: system.points.len(),
        n_elements: system.elements.len(),
        dims: system.dimensions,
        t_end: s.t_end,
        start: wall,
        progress_wanted: opts.progress && std::io::stderr().is_terminal(),
        bar: None,
        steps: 0,
    };
    if !e0.total().is_finite() {
        return Err(RunError::Setup(
            "the initial energy is NaN or infinite".into(),
        ));
    }

    let times = output_times(system);
    if let Some(why) = model.singularity(&y0[..n]) {
        return Err(RunError::Setup(why));
    }
    let mut dynamics = Dynamics {
        model,
        nq: n,
        nv: system.n_dof,
    };
    let sol = integrate::integrate(&mut dynamics, 0.0, &y0, s.t_end, &times, iopts, &mut rec)
        .map_err(|e| RunError::Setup(e.to_string()))?;
    if let Some(bar) = rec.bar.take() {
        bar.finish_and_clear();
    }

    let outcome = match sol.termination {
        Termination::Completed => Outcome::Completed,
        Termination::Stopped { t, reason } => Outcome::Diverged {
            t,
            point: None,
            reason,
        },
        Termination::Diverged {
            t,
            component,
            divergence,
        } => {
            let point = component
                .and_then(|i| owner_of_component(system, i))
                .map(str::to_string);
            let reason = match (&divergence, &point) {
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
    };

    let mut audit = rec.audit;
    audit.final_drift = rec.last_total - audit.initial_total;
    audit.relative_to_peak_kinetic = if audit.peak_kinetic > 0.0 {
        audit.max_abs_drift / audit.peak_kinetic
    } else {
        0.0
    };

    let st = sol.stats;
    let stats = Stats {
        accepted_steps: st.accepted_steps,
        rejected_steps: st.rejected_steps,
        rhs_evaluations: st.rhs_evaluations,
        events_located: st.events_located,
        smallest_step: st.smallest_step,
        largest_step: st.largest_step,
        wall_time_s: wall.elapsed().as_secs_f64(),
    };
    Ok(RunRecord {
        model: system.name.clone(),
        dimensions: system.dimensions,
        point_names: system.points.iter().map(|p| p.name.clone()).collect(),
        element_names: system.elements.iter().map(|e| e.name.clone()).collect(),
        element_ends: system.elements.iter().map(|e| (e.a, e.b)).collect(),
        samples: rec.samples,
        stats,
        audit,
        outcome,
        statics,
    })
}
