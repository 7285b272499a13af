//! Shared pieces of the peer benchmarks: timing, peak RSS, the CSV rows of
//! the work-precision diagram, tros runs through `tros_runtime::simulate`,
//! the hand-written nalgebra tether ([`chain`]) and the long-tether kernels
//! of the scaling benchmark ([`scaling`]).

pub mod chain;
pub mod opcount;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use tros_runtime::integrate::Options;
use tros_runtime::simulate::{self, RunOptions};
use tros_runtime::{Model, RunRecord};
use tros_spec::System;

/// The long tethers compiled by `build.rs`.
pub mod scaling {
    /// One compiled long tether.
    pub struct ScalingModel {
        pub elements: usize,
        /// The spec's text.
        pub spec: &'static str,
        /// Its file name (as parsed, so the fingerprint matches the kernels).
        pub file: &'static str,
        pub make: fn() -> Box<dyn tros_runtime::Model>,
    }
    include!(concat!(env!("OUT_DIR"), "/scaling_models.rs"));
}

/// The repository root (two levels above this crate).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `bench/results/<name>`, creating the folder.
pub fn results_path(name: &str) -> PathBuf {
    std::fs::create_dir_all(repo_root().join("bench/results")).expect("create bench/results");
    let dir = repo_root().join("bench/results");
    let dir = dir.canonicalize().unwrap_or(dir);
    dir.join(name)
}

/// A bundled spec and its compiled kernels from `tros_generated`.
pub fn bundled(name: &str) -> (System, Box<dyn Model>) {
    let entry = tros_generated::models()
        .iter()
        .find(|e| e.name == name)
        .unwrap_or_else(|| panic!("model {name} is not compiled into tros-generated"));
    let system = tros_spec::load(&repo_root().join(entry.source))
        .unwrap_or_else(|e| panic!("{}: {e}", entry.source));
    (system, (entry.make)())
}

pub fn median(xs: &mut [f64]) -> f64 {
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        xs[n / 2]
    } else {
        0.5 * (xs[n / 2 - 1] + xs[n / 2])
    }
}

/// Wall time of `f`, in seconds, and its result.
pub fn timed<R>(f: impl FnOnce() -> R) -> (f64, R) {
    let t = Instant::now();
    let r = f();
    (t.elapsed().as_secs_f64(), r)
}

/// Resets the process's peak resident set (`VmHWM`) to the current one
/// (Linux: `5` into `/proc/self/clear_refs`); false where that is refused.
pub fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// Peak resident set of the process since the last [`reset_peak_rss`], kB.
pub fn peak_rss_kb() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// One row of the work-precision CSVs (`bench/results/rust-*.csv`).
#[derive(Debug, Clone, Default)]
pub struct Row {
    pub problem: String,
    pub tool: String,
    pub method: String,
    pub rtol: Option<f64>,
    pub atol: Option<f64>,
    pub step: Option<f64>,
    pub wall_s: Option<f64>,
    pub rhs_evals: Option<usize>,
    pub steps: Option<usize>,
    pub payload_error_m: Option<f64>,
    pub energy_drift_j: Option<f64>,
    pub peak_rss_kb: Option<u64>,
}

pub const HEADER: &str =
    "problem,tool,method,rtol,atol,step,wall_s,rhs_evals,steps,payload_error_m,energy_drift_J,peak_rss_kb";

fn opt<T: std::fmt::Display>(v: &Option<T>) -> String {
    v.as_ref().map(|x| x.to_string()).unwrap_or_default()
}
fn opt_e(v: &Option<f64>) -> String {
    v.map(|x| format!("{x:.6e}")).unwrap_or_default()
}

impl Row {
    pub fn csv(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            self.problem,
            self.tool,
            self.method,
            opt_e(&self.rtol),
            opt_e(&self.atol),
            opt_e(&self.step),
            self.wall_s.map(|x| format!("{x:.6}")).unwrap_or_default(),
            opt(&self.rhs_evals),
            opt(&self.steps),
            opt_e(&self.payload_error_m),
            opt_e(&self.energy_drift_j),
            opt(&self.peak_rss_kb),
        )
    }
}

/// Writes rows (with the header) to `bench/results/<name>`.
pub fn write_rows(name: &str, rows: &[Row]) -> PathBuf {
    let mut s = String::new();
    writeln!(s, "{HEADER}").unwrap();
    for r in rows {
        writeln!(s, "{}", r.csv()).unwrap();
    }
    let p = results_path(name);
    std::fs::write(&p, s).expect("write CSV");
    p
}

/// Writes free-form CSV text to `bench/results/<name>`.
pub fn write_text(name: &str, text: &str) -> PathBuf {
    let p = results_path(name);
    std::fs::write(&p, text).expect("write CSV");
    p
}

/// A tros run of `system` with integrator `opts`, samples at the system's
/// output times (set them with [`checkpoints_every`]); returns the wall time
/// of the whole `simulate::run_with` (statics, integration, energy audit on
/// every step, samples).
pub fn tros_run(system: &System, model: &dyn Model, opts: &Options) -> (f64, RunRecord) {
    let (wall, rec) = timed(|| {
        simulate::run_with(system, model, &RunOptions::default(), opts).expect("tros run")
    });
    assert!(
        matches!(rec.outcome, tros_runtime::Outcome::Completed),
        "tros run did not complete: {:?}",
        rec.outcome
    );
    (wall, rec)
}

/// Output at `0, dt, 2 dt, …, t_end` only (no shape times).
pub fn checkpoints_every(system: &mut System, dt: f64) {
    system.output.interval = dt;
    system.output.shape_times.clear();
}

/// Integrator options of the spec with another method and tolerances.
pub fn options(system: &System, method: tros_spec::Method, rtol: f64, atol: f64) -> Options {
    Options {
        method,
        rtol,
        atol,
        ..simulate::integrator_options(system)
    }
}

/// Position of point `p` in every sample of a run: `(t, x, y)`.
pub fn point_track(rec: &RunRecord, p: usize) -> Vec<(f64, [f64; 2])> {
    let d = rec.dimensions;
    rec.samples
        .iter()
        .map(|s| (s.t, [s.positions[d * p], s.positions[d * p + 1]]))
        .collect()
}

/// Largest distance between two tracks sampled at the same times.
pub fn max_distance(a: &[(f64, [f64; 2])], b: &[(f64, [f64; 2])]) -> f64 {
    assert_eq!(a.len(), b.len(), "tracks of different lengths");
    a.iter()
        .zip(b)
        .map(|((ta, pa), (tb, pb))| {
            assert!((ta - tb).abs() < 1e-9, "sample times differ: {ta} vs {tb}");
            ((pa[0] - pb[0]).powi(2) + (pa[1] - pb[1]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

/// `date -u` and the CPU model, for the results' headers.
pub fn machine_line() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_default();
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(0);
    format!("{cpu}, {cores} cores")
}

/// Seconds per call of `f`: calibrated to ~0.05 s a batch, best of 5 batches
/// of 4× that (as `cli/benches/rhs.rs`).
pub fn time_per_call(f: &mut dyn FnMut()) -> f64 {
    let mut n = 1usize;
    loop {
        let t = Instant::now();
        for _ in 0..n {
            f();
        }
        if t.elapsed().as_secs_f64() > 0.05 {
            break;
        }
        n *= 2;
    }
    let n = n * 4;
    (0..5)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..n {
                f();
            }
            t.elapsed().as_secs_f64() / n as f64
        })
        .fold(f64::INFINITY, f64::min)
}
