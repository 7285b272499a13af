//! The subcommands of `tros`, each a function returning a `miette` result so
//! spec errors print with their source lines.

use std::path::{Path, PathBuf};

use miette::{miette, IntoDiagnostic, Result};
use tros_runtime::checkpoint::{Checkpoint, CheckpointMeta, StreamSink, CHECKPOINT_FILE};
use tros_runtime::output::{OutputOptions, RunWriter};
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
    pub max_steps: Option<usize>,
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
        if let Some(n) = self.max_steps {
            if n == 0 {
                return Err(miette!(
                    "--max-steps: expected a number of steps >= 1, found 0"
                ));
            }
            s.max_steps = n;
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
    /// Refuse a run whose tables would take more than this many bytes
    /// (default [`DEFAULT_MAX_OUTPUT`]).
    pub max_output: Option<u64>,
    /// Write a checkpoint every this many simulated seconds.
    pub checkpoint_every: Option<f64>,
    /// Do not locate peaks (faster; `max_tension` from the samples).
    pub no_peaks: bool,
    /// Overrides `[output] interior_stride`.
    pub interior_stride: Option<usize>,
}

/// The output a run may write without `--max-output`: 2 GB.
pub const DEFAULT_MAX_OUTPUT: u64 = 2_000_000_000;

/// `2GB`, `500 MB`, `1.5e9`, `64k`: a byte count (decimal units; `KiB`,
/// `MiB`, `GiB` binary).
pub fn parse_bytes(text: &str) -> std::result::Result<u64, String> {
    let t = text.trim();
    let split = t
        .find(|c: char| c.is_ascii_alphabetic() && c != 'e' && c != 'E')
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let x: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("expected a size such as 2GB or 500MB, found `{text}`"))?;
    let scale = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "k" | "kb" => 1e3,
        "m" | "mb" => 1e6,
        "g" | "gb" => 1e9,
        "t" | "tb" => 1e12,
        "kib" => 1024.0,
        "mib" => 1024.0 * 1024.0,
        "gib" => 1024.0 * 1024.0 * 1024.0,
        u => {
            return Err(format!(
                "unknown size unit `{u}` in `{text}` (use B, kB, MB, GB, TB)"
            ))
        }
    };
    let bytes = x * scale;
    if !(bytes.is_finite() && bytes >= 0.0) {
        return Err(format!("expected a non-negative size, found `{text}`"));
    }
    Ok(bytes.min(u64::MAX as f64) as u64)
}

/// What a checkpoint keeps of the command line, to resume with the same
/// settings.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
struct StoredArgs {
    method: Option<String>,
    atol: Option<f64>,
    rtol: Option<f64>,
    t_end: Option<f64>,
    error_norm: Option<String>,
    kinks: Option<String>,
    #[serde(default)]
    max_steps: Option<usize>,
    plots: bool,
    interpret: bool,
    checkpoint_every: Option<f64>,
    #[serde(default)]
    no_peaks: bool,
    #[serde(default)]
    interior_stride: Option<usize>,
}

impl StoredArgs {
    fn of(a: &RunArgs) -> Self {
        let s = &a.solver;
        StoredArgs {
            method: s.method.map(|m| {
                match m {
                    tros_spec::Method::Rkf45 => "rkf45",
                    tros_spec::Method::Dopri5 => "dopri5",
                    tros_spec::Method::Dop853 => "dop853",
                }
                .to_string()
            }),
            atol: s.atol,
            rtol: s.rtol,
            t_end: s.t_end,
            error_norm: s.error_norm.map(|n| {
                match n {
                    tros_spec::ErrorNorm::Max => "max",
                    tros_spec::ErrorNorm::Rms => "rms",
                }
                .to_string()
            }),
            kinks: s.kinks.map(|k| {
                match k {
                    tros_spec::Kinks::Locate => "locate",
                    tros_spec::Kinks::StepAcross => "step-across",
                }
                .to_string()
            }),
            max_steps: s.max_steps,
            plots: a.plots,
            interpret: a.interpret,
            checkpoint_every: a.checkpoint_every,
            no_peaks: a.no_peaks,
            interior_stride: a.interior_stride,
        }
    }
    fn to_args(&self, quiet: bool) -> RunArgs {
        RunArgs {
            out: None,
            plots: self.plots,
            interpret: self.interpret,
            quiet,
            solver: SolverOverrides {
                method: self.method.as_deref().map(|m| match m {
                    "dopri5" => tros_spec::Method::Dopri5,
                    "dop853" => tros_spec::Method::Dop853,
                    _ => tros_spec::Method::Rkf45,
                }),
                atol: self.atol,
                rtol: self.rtol,
                t_end: self.t_end,
                error_norm: self.error_norm.as_deref().map(|n| match n {
                    "rms" => tros_spec::ErrorNorm::Rms,
                    _ => tros_spec::ErrorNorm::Max,
                }),
                kinks: self.kinks.as_deref().map(|k| match k {
                    "step-across" => tros_spec::Kinks::StepAcross,
                    _ => tros_spec::Kinks::Locate,
                }),
                max_steps: self.max_steps,
            },
            max_output: None,
            checkpoint_every: self.checkpoint_every,
            no_peaks: self.no_peaks,
            interior_stride: self.interior_stride,
        }
    }
}

/// Signals: the first SIGINT/SIGTERM asks the run to stop after its
/// current step (it then checkpoints, writes its last sample and summary
/// and puts its folder in place); a second one aborts at once, leaving the
/// tables as far as they were written (whole rows) without plots.
mod signals {
    use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
    use std::sync::{Arc, Mutex, OnceLock};

    use tros_runtime::output::AbortHandle;

    pub struct Run {
        pub stop: Arc<AtomicBool>,
        pub t_reached: Arc<AtomicU64>,
    }

    static COUNT: AtomicUsize = AtomicUsize::new(0);
    static STOP: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    static T_REACHED: OnceLock<Arc<AtomicU64>> = OnceLock::new();
    static ABORT: Mutex<Option<AbortHandle>> = Mutex::new(None);

    /// Installs the handler (once per process) and arms it for a run
    /// writing through `abort`.
    pub fn arm(abort: AbortHandle) -> Run {
        let stop = STOP
            .get_or_init(|| Arc::new(AtomicBool::new(false)))
            .clone();
        let t_reached = T_REACHED
            .get_or_init(|| Arc::new(AtomicU64::new(0)))
            .clone();
        stop.store(false, Ordering::SeqCst);
        COUNT.store(0, Ordering::SeqCst);
        *ABORT.lock().unwrap_or_else(|e| e.into_inner()) = Some(abort);
        static INSTALLED: OnceLock<bool> = OnceLock::new();
        INSTALLED.get_or_init(|| ctrlc::set_handler(handle).is_ok());
        Run { stop, t_reached }
    }

    /// The run's folder is in place (or gone): nothing to abort any more.
    pub fn disarm() {
        *ABORT.lock().unwrap_or_else(|e| e.into_inner()) = None;
    }

    fn handle() {
        let n = COUNT.fetch_add(1, Ordering::SeqCst) + 1;
        if n == 1 {
            if let Some(s) = STOP.get() {
                s.store(true, Ordering::SeqCst);
            }
            eprintln!("\ntros: stopping after the current step (a second signal aborts at once)");
            return;
        }
        let t = T_REACHED
            .get()
            .map(|t| f64::from_bits(t.load(Ordering::SeqCst)))
            .unwrap_or(0.0);
        let handle = ABORT.lock().ok().and_then(|mut a| a.take());
        if let Some(h) = handle {
            match h.abort(t) {
                Ok(dir) => eprintln!(
                    "tros: aborted at t = {t} s; the tables written so far are in {}",
                    dir.display()
                ),
                Err(e) => eprintln!("tros: aborted at t = {t} s; {e}"),
            }
        }
        std::process::exit(130);
    }
}

/// Refuses a run whose outputs would not fit: above `limit` or above the
/// free space of the folder's disk. Nothing is created.
fn check_output_size(system: &System, dir: &Path, limit: u64) -> Result<()> {
    use tros_runtime::output::estimate::{available_space, estimate, human_bytes};
    let grid = simulate::OutputGrid::new(system);
    let e = estimate(system, grid.len_total());
    let of_points = if e.node_points == system.points.len() as u64 {
        format!("{} points", e.node_points)
    } else {
        format!("{} of {} points", e.node_points, system.points.len())
    };
    let how = format!(
        "{} samples at [output] interval = {} s, about {} each, {} of it nodes.csv ({of_points})",
        e.samples,
        system.output.interval,
        human_bytes(e.bytes_per_sample),
        human_bytes(e.node_bytes),
    );
    let coarsen = |target: u64| coarsen_hint(system, &e, target);
    if e.bytes > limit {
        let coarsen = coarsen(limit);
        return Err(miette!(
            "the outputs would take about {} ({how}), above the limit of {}: {coarsen}, or raise the limit with --max-output {}",
            human_bytes(e.bytes),
            human_bytes(limit),
            human_bytes(e.bytes.saturating_mul(2)).replace(' ', "")
        ));
    }
    if let Some(free) = available_space(dir) {
        if e.bytes > free {
            let coarsen = coarsen(free);
            return Err(miette!(
                "the outputs would take about {} ({how}), but the disk of {} has only {} free: {coarsen}, or write elsewhere with --out",
                human_bytes(e.bytes),
                dir.display(),
                human_bytes(free)
            ));
        }
    }
    Ok(())
}

/// How to bring a run's outputs (estimated `e`) under `target` bytes: a
/// larger `[output] interval` (with the value that would do), and fewer
/// points in nodes.csv (`interior_stride`, with the stride that would do
/// when one does, and `nodes`).
fn coarsen_hint(
    system: &System,
    e: &tros_runtime::output::estimate::SizeEstimate,
    target: u64,
) -> String {
    use tros_runtime::output::estimate::{human_bytes, stride_to_fit};
    // The samples that fit; the grid has floor(t_end / dt) + 1 of them
    // on multiples of dt, at most one at t_end and one per shape time more:
    // the interval that fits, rounded up to two significant digits.
    let fit = target / e.bytes_per_sample.max(1);
    let off_grid = 1 + system.output.shape_times.len() as u64;
    let interval = if fit > 1 + off_grid {
        let dt = system.solver.t_end / (fit - 1 - off_grid) as f64;
        let magnitude = dt.log10().floor();
        let scale = 10f64.powf(magnitude - 1.0);
        let digits = (1.0 - magnitude).clamp(0.0, 20.0) as usize;
        format!(
            "`[output] interval = {:.*}` in the spec (now {} s; or a shorter --t-end)",
            digits,
            (dt / scale).ceil() * scale,
            system.output.interval
        )
    } else {
        "a shorter --t-end (no `[output] interval` fits: the samples at 0, t_end and the shape times alone would not)"
            .to_string()
    };
    let has_interior = system
        .tethers
        .iter()
        .any(|t| t.interior.len() > system.output.nodes.interior_stride.max(1) - 1);
    let stride = if has_interior {
        match stride_to_fit(system, e.samples, target) {
            Some(k) => format!(
                "`[output] interior_stride = {k}` (or --interior-stride {k}) would fit: of each tether's interior nodes `<tether>[k]` only those with k a multiple of {k} are written, its ends always"
            ),
            None => "`[output] interior_stride` alone cannot: a stride of a tether's element count leaves only its ends".to_string(),
        }
    } else {
        "`[output] interior_stride = k` writes every k-th interior node of each tether".to_string()
    };
    // an example subset: the declared nodes (the payloads), a few
    let example: Vec<String> = system
        .points
        .iter()
        .filter(|p| p.origin == tros_spec::PointOrigin::Node)
        .take(3)
        .map(|p| format!("\"{}\"", p.name))
        .collect();
    let example = if example.is_empty() {
        "\"<point>\", \"<tether>\"".to_string()
    } else {
        example.join(", ")
    };
    format!(
        "coarsen the output: {interval}; or fewer points in nodes.csv ({} of the {} per sample): {stride}; `[output] nodes = [{example}]` writes only the points and tethers named",
        human_bytes(e.node_bytes / e.samples.max(1)),
        human_bytes(e.bytes_per_sample)
    )
}

/// `tros run`: simulate, streaming the results into the output folder (put
/// in place when the run ends).
pub fn run(spec: &Path, args: &RunArgs) -> Result<()> {
    let mut system = load(spec)?;
    args.solver.apply(&mut system)?;
    apply_interior_stride(&mut system, args.interior_stride)?;
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&system.name));
    check_output_size(&system, &dir, args.max_output.unwrap_or(DEFAULT_MAX_OUTPUT))?;
    if let Some(every) = args.checkpoint_every {
        if !(every.is_finite() && every > 0.0) {
            return Err(miette!(
                "--checkpoint-every: expected a number of seconds > 0, found {every}"
            ));
        }
    }
    let (model, backend) = kernels_for(&system, args.interpret);
    if !args.quiet {
        say_backend(&backend);
    }
    let meta = CheckpointMeta {
        tros_version: env!("CARGO_PKG_VERSION").to_string(),
        spec_path: spec.display().to_string(),
        spec_hash: system.spec_hash.clone(),
        model: system.name.clone(),
        backend: backend_name(&backend).into(),
        n_coords: system.n_coords,
        n_dof: system.n_dof,
        args: serde_json::to_string(&StoredArgs::of(args)).into_diagnostic()?,
    };
    let writer = RunWriter::create(
        &dir,
        &simulate::record_header(&system),
        &output_options(&system, args.plots),
    )
    .map_err(|e| miette!("writing {}: {e}", dir.display()))?;
    let mut sink = StreamSink {
        writer,
        meta,
        checkpoints: 0,
    };
    let armed = signals::arm(sink.writer.abort_handle());
    let opts = RunOptions {
        progress: !args.quiet,
        stop: Some(armed.stop.clone()),
        t_reached: Some(armed.t_reached.clone()),
        checkpoint_every: args.checkpoint_every,
        no_peaks: args.no_peaks,
    };
    let result = simulate::run_to(
        &system,
        model.as_ref(),
        &opts,
        &simulate::integrator_options(&system),
        &mut sink,
    );
    finish_run(spec, &system, sink, result, args.quiet)
}

fn backend_name(b: &Backend) -> &'static str {
    match b {
        Backend::Compiled => "compiled",
        Backend::Interpreted { .. } => "interpreted",
    }
}

fn output_options(system: &System, plots: bool) -> OutputOptions {
    OutputOptions {
        plots: plots && system.output.plots,
        shape_times: system.output.shape_times.clone(),
        nodes: (!system.output.nodes.is_all()).then(|| system.output.nodes.points(system)),
    }
}

/// `--interior-stride`: overrides `[output] interior_stride`.
fn apply_interior_stride(system: &mut System, stride: Option<usize>) -> Result<()> {
    match stride {
        None => Ok(()),
        Some(0) => Err(miette!(
            "--interior-stride: expected an integer >= 1 (every k-th interior node), found 0"
        )),
        Some(k) => {
            system.output.nodes.interior_stride = k;
            Ok(())
        }
    }
}

/// Puts a finished, interrupted or diverged run's folder in place (a run
/// that could not start leaves none) and reports it.
fn finish_run(
    spec: &Path,
    system: &System,
    sink: StreamSink,
    result: std::result::Result<tros_runtime::RunRecord, simulate::RunError>,
    quiet: bool,
) -> Result<()> {
    let record = match result {
        Ok(r) => r,
        Err(e) => {
            signals::disarm();
            sink.writer.discard();
            return Err(miette!("{}: {e}", spec.display()));
        }
    };
    if matches!(record.outcome, Outcome::Completed) {
        // A finished run has nothing to resume.
        sink.writer
            .remove_file(CHECKPOINT_FILE)
            .map_err(|e| miette!("{e}"))?;
    }
    let dir = sink.writer.destination().to_path_buf();
    let momentum = sink.writer.momentum_audit();
    let written = sink
        .writer
        .finish(&record)
        .map_err(|e| miette!("writing {}: {e}", dir.display()));
    signals::disarm();
    let written = written?;
    if !quiet {
        report(system, &record, momentum.as_ref());
    }
    println!("{}", written.dir.display());
    match &record.outcome {
        Outcome::Completed => Ok(()),
        Outcome::Interrupted { t } => Err(miette!(
            "the run was interrupted at t = {t} s; its output up to then is in {dir}; continue it with `tros resume {dir}`",
            dir = written.dir.display()
        )),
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

/// What `tros run` prints about a run.
fn report(
    system: &System,
    record: &tros_runtime::RunRecord,
    momentum: Option<&tros_runtime::output::MomentumAudit>,
) {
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
    if let Some(p) = &record.peaks {
        for line in p.summary_lines() {
            println!("{line}");
        }
    }
    if let Some(m) = momentum {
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
        // Relative to the initial size, or absolute where that is 0 (a
        // motion along a line through the origin has no H).
        let change = |d: &tros_runtime::output::MomentumDrift, name: &str, unit: &str| {
            if norm(d.initial) > 0.0 {
                format!("max |Δ{name}|/|{name}| {:.3e}", d.relative)
            } else {
                format!("max |Δ{name}| {:.3e} {unit}", d.max_abs_change)
            }
        };
        println!(
            "momentum (output samples): angular |H| {:.9e} kg m²/s, {} at t = {:.4} s{h_note}; linear |p| {:.9e} kg m/s, {} at t = {:.4} s{p_note}",
            norm(h.initial),
            change(h, "H", "kg m²/s"),
            h.max_change_time,
            norm(p.initial),
            change(p, "p", "kg m/s"),
            p.max_change_time
        );
    }
}

/// `tros resume DIR`: continue an interrupted or checkpointed run in its
/// folder, appending to its tables.
pub fn resume(dir: &Path, quiet: bool) -> Result<()> {
    let checkpoint =
        Checkpoint::read(dir).map_err(|e| miette!("cannot resume {}: {e}", dir.display()))?;
    let meta = &checkpoint.meta;
    let refuse = |why: String| Err(miette!("cannot resume {}: {why}", dir.display()));
    if meta.tros_version != env!("CARGO_PKG_VERSION") {
        return refuse(format!(
            "it was written by tros {}, this is tros {}",
            meta.tros_version,
            env!("CARGO_PKG_VERSION")
        ));
    }
    let spec = PathBuf::from(&meta.spec_path);
    let stored: StoredArgs = serde_json::from_str(&meta.args).into_diagnostic()?;
    let args = stored.to_args(quiet);
    let mut system = load(&spec)?;
    if system.spec_hash != meta.spec_hash {
        return refuse(format!(
            "its spec {} changed since the run started (fingerprint {} then, {} now)",
            spec.display(),
            meta.spec_hash,
            system.spec_hash
        ));
    }
    args.solver.apply(&mut system)?;
    apply_interior_stride(&mut system, args.interior_stride)?;
    let (model, backend) = kernels_for(&system, args.interpret);
    if backend_name(&backend) != meta.backend {
        return refuse(format!(
            "it ran on {} kernels, this build has {} ones for it",
            meta.backend,
            backend_name(&backend)
        ));
    }
    if (system.n_coords, system.n_dof) != (meta.n_coords, meta.n_dof) {
        return refuse("its state does not match the model".into());
    }
    // The folder the run finishes into: the interrupted run's, or the one an
    // unfinished (killed) run was writing to.
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let final_name = match name.rsplit_once(".tmp-") {
        Some((base, pid)) if pid.bytes().all(|b| b.is_ascii_digit()) => base.to_string(),
        _ => name.clone(),
    };
    let dest = dir.with_file_name(&final_name);
    let tmp = tros_runtime::output::in_progress_dir(&dest).map_err(|e| miette!("{e}"))?;
    if tmp != dir {
        std::fs::rename(dir, &tmp).map_err(|e| {
            miette!(
                "cannot resume {}: moving it to {}: {e}",
                dir.display(),
                tmp.display()
            )
        })?;
    }
    let writer = RunWriter::resume(
        &dest,
        &tmp,
        &simulate::record_header(&system),
        &output_options(&system, args.plots),
        checkpoint.writer.clone(),
    )
    .map_err(|e| miette!("cannot resume {}: {e}", dir.display()))?;
    let mut sink = StreamSink {
        writer,
        meta: checkpoint.meta.clone(),
        checkpoints: 0,
    };
    let armed = signals::arm(sink.writer.abort_handle());
    let opts = RunOptions {
        progress: !quiet,
        stop: Some(armed.stop.clone()),
        t_reached: Some(armed.t_reached.clone()),
        checkpoint_every: args.checkpoint_every,
        no_peaks: args.no_peaks,
    };
    let result = simulate::resume_to(
        &system,
        model.as_ref(),
        &opts,
        &simulate::integrator_options(&system),
        checkpoint.driver,
        &mut sink,
    );
    finish_run(&spec, &system, sink, result, quiet)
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
            Ok(s) => {
                // A deploying tether's points are all it can ever have.
                let deploying = s
                    .deployers
                    .iter()
                    .map(|d| {
                        format!(
                            "; tether `{}` deploys from {} m ({} of its {} nodes at t = 0, one every {} m)",
                            s.tethers[d.tether].name,
                            d.initial_length,
                            d.initial_nodes,
                            d.capacity,
                            d.element_length
                        )
                    })
                    .collect::<String>();
                let coarse = if s.output.nodes.is_all() {
                    String::new()
                } else {
                    format!(
                        "; nodes.csv writes {} of the points",
                        s.output.nodes.points(&s).len()
                    )
                };
                println!(
                    "{}: ok — model `{}`, {}-D, {} points, {} elements, {} degrees of freedom{deploying}{coarse}",
                    spec.display(),
                    s.name,
                    s.dimensions,
                    s.points.len(),
                    s.elements.len(),
                    s.n_dof
                )
            }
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
