//! The subcommands of `tros`, each a function returning a `miette` result so
//! spec errors print with their source lines.

use std::path::{Path, PathBuf};

use miette::{miette, IntoDiagnostic, Result};
use tros_runtime::output::{momentum_audit, write_run, OutputOptions};
use tros_runtime::simulate::{self, RunOptions};
use tros_runtime::Outcome;
use tros_spec::attitude::norm;
use tros_spec::System;

use crate::{kernels_for, Backend};

/// Load and validate a spec; every error of the file at once.
pub fn load(spec: &Path) -> Result<System> {
    tros_spec::load(spec).map_err(miette::Report::new)
}

/// Write to stdout; a closed pipe (`tros emit … | head`) is not an error.
fn print_out(text: &str) -> Result<()> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r.into_diagnostic(),
    }
}

fn say_backend(backend: &Backend) {
    if let Backend::Interpreted { why } = backend {
        eprintln!("note: interpreting the symbolic kernels: {why}");
    }
}

/// Command-line overrides of a spec's `[solver]` settings. The kernels do not
/// depend on them, so a bundled spec run with other settings still uses its
/// compiled kernels.
#[derive(Debug, Clone, Default)]
pub struct SolverOverrides {
    pub method: Option<tros_spec::Method>,
    pub atol: Option<f64>,
    pub rtol: Option<f64>,
    pub t_end: Option<f64>,
    pub error_norm: Option<tros_spec::ErrorNorm>,
    pub kinks: Option<tros_spec::Kinks>,
}

impl SolverOverrides {
    /// Apply to a loaded system, with the spec's own rules for each value.
    pub fn apply(&self, system: &mut System) -> Result<()> {
        let s = &mut system.solver;
        if let Some(m) = self.method {
            s.method = m;
        }
        if let Some(n) = self.error_norm {
            s.error_norm = n;
        }
        if let Some(k) = self.kinks {
            s.kinks = k;
        }
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(miette!("--{name}: expected a number > 0, found {v}"))
            }
        };
        if let Some(a) = self.atol {
            s.atol = positive("atol", a)?;
        }
        if let Some(r) = self.rtol {
            if !(r.is_finite() && r >= 0.0) {
                return Err(miette!("--rtol: expected a number >= 0, found {r}"));
            }
            s.rtol = r;
        }
        if let Some(t) = self.t_end {
            let t = positive("t-end", t)?;
            s.t_end = t;
            s.max_step = s.max_step.min(t);
            s.min_step = s.min_step.min(s.max_step);
            system.output.shape_times.retain(|&x| x <= t);
            system.output.interval = system.output.interval.min(t);
        }
        Ok(())
    }
}

/// What `tros run` was asked to do besides the spec.
#[derive(Debug, Clone, Default)]
pub struct RunArgs {
    /// Output folder (default `out/<model name>`).
    pub out: Option<PathBuf>,
    pub plots: bool,
    pub interpret: bool,
    pub quiet: bool,
    pub solver: SolverOverrides,
}

/// `tros run`: simulate and write results atomically into the output folder.
pub fn run(spec: &Path, args: &RunArgs) -> Result<()> {
    let (plots, interpret, quiet) = (args.plots, args.interpret, args.quiet);
    let mut system = load(spec)?;
    args.solver.apply(&mut system)?;
    let (model, backend) = kernels_for(&system, interpret);
    if !quiet {
        say_backend(&backend);
    }
    let record = simulate::run(&system, model.as_ref(), &RunOptions { progress: !quiet })
        .map_err(|e| miette!("{}: {e}", spec.display()))?;
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&system.name));
    let written = write_run(
        &record,
        &dir,
        &OutputOptions {
            plots: plots && system.output.plots,
            shape_times: system.output.shape_times.clone(),
        },
    )
    .map_err(|e| miette!("writing {}: {e}", dir.display()))?;
    if !quiet {
        let s = &record.stats;
        let a = &record.audit;
        println!(
            "{}: {} accepted / {} rejected steps, {} RHS evaluations, {:.3} s wall",
            system.name, s.accepted_steps, s.rejected_steps, s.rhs_evaluations, s.wall_time_s
        );
        println!(
            "energy: total {:.9e} J, max drift {:.3e} J at t = {:.4} s ({:.3e} of peak kinetic energy)",
            a.initial_total, a.max_abs_drift, a.max_drift_time, a.relative_to_peak_kinetic
        );
        if let Some(m) = momentum_audit(&record) {
            let (h, p) = (&m.angular, &m.linear);
            // what gravity alone does to each (external forces aside)
            let (h_note, p_note) = match system.gravity {
                tros_spec::Gravity::None => ("", ""),
                tros_spec::Gravity::Uniform(_) => (
                    " (not conserved: uniform gravity)",
                    " (not conserved: gravity)",
                ),
                tros_spec::Gravity::Central { .. } => ("", " (not conserved: gravity)"),
            };
            println!(
                "momentum (output samples): angular |H| {:.9e} kg m²/s, max |ΔH|/|H| {:.3e} at t = {:.4} s{h_note}; linear |p| {:.9e} kg m/s, max |Δp|/|p| {:.3e} at t = {:.4} s{p_note}",
                norm(h.initial), h.relative, h.max_change_time,
                norm(p.initial), p.relative, p.max_change_time
            );
        }
    }
    println!("{}", written.dir.display());
    match &record.outcome {
        Outcome::Completed => Ok(()),
        Outcome::Diverged { t, point, reason } => Err(miette!(
            "the run stopped at t = {t} s{}: {reason} (output up to then is in {})",
            point
                .as_ref()
                .map(|p| format!(" at node `{p}`"))
                .unwrap_or_default(),
            written.dir.display()
        )),
    }
}

/// `tros static`: the static equilibrium with the spec's held nodes held.
pub fn statics(spec: &Path, interpret: bool) -> Result<()> {
    let mut system = load(spec)?;
    if !system.bodies.is_empty() {
        // A body system rests only relative to its orbital axes.
        if !matches!(system.gravity, tros_spec::Gravity::Central { .. }) {
            return Err(miette!(
                "{}: a system with a rigid body has no static equilibrium; it has a relative \
                 equilibrium in its orbital axes in [gravity] central",
                spec.display()
            ));
        }
        system.initial = tros_spec::Initial::RelativeEquilibrium;
    } else if matches!(system.initial, tros_spec::Initial::AsGiven) {
        system.initial = tros_spec::Initial::Static { held: vec![] };
    }
    let (model, backend) = kernels_for(&system, interpret);
    say_backend(&backend);
    let (q, _v, report) = simulate::initial_state(&system, model.as_ref())
        .map_err(|e| miette!("{}: {e}", spec.display()))?;
    let dim = system.dimensions;
    let mut x = vec![0.0; dim * system.points.len()];
    model.positions(&q, &mut x);
    let mut elements = vec![tros_runtime::ElementState::default(); system.elements.len()];
    model.element_states(&q, &mut elements);
    use std::fmt::Write as _;
    let mut text = String::new();
    match report {
        Some(r) if r.orbit_rate.is_some() => {
            let _ = writeln!(
                text,
                "{}: relative equilibrium in the orbital axes, orbit rate {:.12e} rad/s, {} Newton \
                 iterations, node residual {:.3e} N, body radial residual {:.3e} m/s², angular {:.3e} rad/s²",
                system.name,
                r.orbit_rate.unwrap_or_default(),
                r.iterations,
                r.residual,
                r.body_radial_residual.unwrap_or_default(),
                r.body_angular_residual.unwrap_or_default()
            );
        }
        Some(r) => {
            let _ = writeln!(
                text,
                "{}: static equilibrium in {} Newton iterations, residual {:.3e} N, held: [{}]",
                system.name,
                r.iterations,
                r.residual,
                r.held.join(", ")
            );
        }
        None => {}
    }
    let _ = writeln!(text, "\npoint,{}", ["x", "y", "z"][..dim].join(","));
    for (i, p) in system.points.iter().enumerate() {
        let c: Vec<String> = x[i * dim..(i + 1) * dim]
            .iter()
            .map(|v| format!("{v:.9}"))
            .collect();
        let _ = writeln!(text, "{},{}", p.name, c.join(","));
    }
    let _ = writeln!(text, "\nelement,tension,length,strain");
    for (e, s) in system.elements.iter().zip(&elements) {
        let _ = writeln!(
            text,
            "{},{:.6},{:.9},{:.6e}",
            e.name, s.tension, s.length, s.strain
        );
    }
    print_out(&text)
}

/// `tros check`: validate every spec given; all errors of all files.
pub fn check(specs: &[PathBuf]) -> Result<()> {
    let mut failed = 0;
    for spec in specs {
        match tros_spec::load(spec) {
            Ok(s) => println!(
                "{}: ok — model `{}`, {}-D, {} points, {} elements, {} degrees of freedom",
                spec.display(),
                s.name,
                s.dimensions,
                s.points.len(),
                s.elements.len(),
                s.n_dof
            ),
            Err(e) => {
                failed += 1;
                eprintln!("{:?}", miette::Report::new(e));
            }
        }
    }
    if failed > 0 {
        return Err(miette!("{failed} of {} specs have errors", specs.len()));
    }
    Ok(())
}

/// `tros list`: the compiled models.
pub fn list() -> Result<()> {
    for m in tros_generated::models() {
        let state = match std::fs::read_to_string(m.source) {
            Ok(text) if tros_spec::fingerprint(&text) == m.spec_hash => "up to date",
            Ok(_) => "spec changed since the build",
            Err(_) => "spec file not found",
        };
        println!("{:<24} {}  ({state})", m.name, m.source);
    }
    Ok(())
}

/// `tros equations`: the derived equations as Markdown with LaTeX.
pub fn equations(spec: &Path) -> Result<()> {
    let system = load(spec)?;
    print_out(&tros_codegen::equations_markdown(&system))
}

/// `tros emit`: the generated Rust kernels of a spec.
pub fn emit(spec: &Path) -> Result<()> {
    let system = load(spec)?;
    print_out(&tros_codegen::emit_file(&system))
}
