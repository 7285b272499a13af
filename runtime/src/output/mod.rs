//! Writers of a run's results: the tidy CSV tables (`nodes.csv`,
//! `elements.csv`, `energy.csv`), `summary.json`, and the plots of the
//! paper's figures (node coordinates against time, tether shapes at chosen
//! times, total energy against time), as PNG and SVG.
//!
//! A run whose samples carry a rigid body's state ([`crate::Sample::body`])
//! also gets `body.csv` (position, velocity, attitude as a quaternion and as
//! the paper's angles, inertial and relative to the orbital axes, angular
//! velocity), and, when the body is on an orbit (`R × V ≠ 0` at the first
//! sample), `orbital.csv` (every point relative to the body's reference point
//! in its orbital axes), `libration.csv` (each tether's in-plane and
//! out-of-plane angle from the local vertical) and the plots `orbital-shape`
//! and `libration`; `energy.csv` gains momentum columns and `summary.json` a
//! `momentum_audit` and a `libration` range. Conventions: the `body` module
//! (`runtime/src/output/body.rs`) and the README's outputs table. Runs
//! without a body write exactly the files above.
//!
//! Everything is written atomically: into a fresh sibling directory
//! `<dir>.tmp-<pid>` first, which replaces `dir` only once every file has been
//! written. A failed write removes its temporary directory and leaves any
//! previous `dir` as it was, so an output folder is never half written.

mod body;
pub mod estimate;
mod plots;
mod summary;
mod tables;

use std::ffi::OsString;
use std::fmt;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::record::{RunRecord, Sample};

pub use body::{momentum_audit, MomentumAudit, MomentumDrift};
pub use plots::register_fonts;
pub use summary::summary_json;
pub use tables::format_f64;

/// What to write besides the tables and the summary.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OutputOptions {
    /// Draw `coordinates`, `shapes` and `energy` plots (PNG and SVG).
    pub plots: bool,
    /// Times whose tether shapes are drawn: the sample nearest to each. Empty
    /// means five samples spread evenly over the run (`orbital-shape`: eight,
    /// also when the times pick fewer than two samples).
    pub shape_times: Vec<f64>,
    /// The points `nodes.csv` writes (indices into the record's points, in
    /// point order), from the spec's `[output] nodes` and `interior_stride`
    /// ([`tros_spec::NodeSelection::points`]); `None` writes every point.
    /// Only `nodes.csv` is thinned: the other tables, the summary and the
    /// plots have every point.
    pub nodes: Option<Vec<usize>>,
}

/// Where a run was written.
#[derive(Debug, Clone, PartialEq)]
pub struct Written {
    /// The output folder (the `dir` given to [`write_run`]).
    pub dir: PathBuf,
    /// Every file written, inside `dir`, in the order of `summary.json`'s
    /// `files` list.
    pub files: Vec<PathBuf>,
}

/// Why a run could not be written. Nothing was changed on disk when this is
/// returned.
#[derive(Debug)]
pub enum OutputError {
    /// The record contradicts itself (a sample's sizes do not match the
    /// point or element lists, …).
    InvalidRecord(String),
    /// The output path cannot hold an output folder.
    Destination {
        path: PathBuf,
        reason: String,
    },
    Io {
        path: PathBuf,
        source: io::Error,
    },
    Csv {
        path: PathBuf,
        source: csv::Error,
    },
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    Plot {
        path: PathBuf,
        message: String,
    },
}

impl fmt::Display for OutputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OutputError::InvalidRecord(why) => write!(f, "inconsistent run record: {why}"),
            OutputError::Destination { path, reason } => {
                write!(f, "cannot write into {}: {reason}", path.display())
            }
            OutputError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            OutputError::Csv { path, source } => write!(f, "{}: {source}", path.display()),
            OutputError::Json { path, source } => write!(f, "{}: {source}", path.display()),
            OutputError::Plot { path, message } => {
                write!(f, "drawing {}: {message}", path.display())
            }
        }
    }
}

impl std::error::Error for OutputError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            OutputError::Io { source, .. } => Some(source),
            OutputError::Csv { source, .. } => Some(source),
            OutputError::Json { source, .. } => Some(source),
            _ => None,
        }
    }
}

fn io_err(path: &Path) -> impl FnOnce(io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Write `record` into the folder `dir` (created, or replaced as a whole).
///
/// Files: `nodes.csv`, `elements.csv`, `energy.csv`, for a body run
/// `body.csv`, `orbital.csv` and `libration.csv`, the plots when
/// `opts.plots`, and `summary.json` last. A diverged run is written like a
/// completed one, with the samples it has; its summary says how it ended.
/// The same writer as a streamed run ([`RunWriter`]), fed the samples.
pub fn write_run(
    record: &RunRecord,
    dir: &Path,
    opts: &OutputOptions,
) -> Result<Written, OutputError> {
    check_record(record)?;
    let mut w = RunWriter::create(dir, record, opts)?;
    for s in &record.samples {
        w.sample(s)?;
    }
    w.finish(record)
}

/// Where the folder of a run in progress is: `<dir>.tmp-<pid>` beside `dir`.
pub fn in_progress_dir(dir: &Path) -> Result<PathBuf, OutputError> {
    let name = dir.file_name().ok_or_else(|| OutputError::Destination {
        path: dir.to_path_buf(),
        reason: "the path has no final folder name".into(),
    })?;
    Ok(parent_of(dir).join(suffixed(name, &format!(".tmp-{}", std::process::id()))))
}

fn parent_of(dir: &Path) -> PathBuf {
    match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Held while bytes go to a table file, and by [`AbortHandle::abort`] while
/// it puts the folder in place: a hard stop never cuts a row in two.
static WRITE_LOCK: Mutex<()> = Mutex::new(());

pub(crate) fn write_lock() -> std::sync::MutexGuard<'static, ()> {
    WRITE_LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// Rows go to the files at least this often (and whenever this much is
/// formatted), so a killed run loses at most a few seconds.
const FLUSH_INTERVAL: Duration = Duration::from_secs(2);
const FLUSH_BYTES: usize = 1 << 20;

/// What the writer of a run knows of it beyond the samples: names, sizes and
/// which tables it has (set by the first sample).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Layout {
    pub dimensions: usize,
    pub point_names: Vec<String>,
    pub element_names: Vec<String>,
    pub has_body: bool,
    pub has_orbit: bool,
    pub has_momentum: bool,
    pub tethers: Vec<body::Tether>,
    /// A deploying tether: which nodes and elements exist is per sample.
    pub deploy: Option<crate::deploy::DeployLayout>,
    /// The points of `nodes.csv`'s rows ([`OutputOptions::nodes`]); `None`
    /// (and in checkpoints written before it existed) every point.
    #[serde(default)]
    pub node_points: Option<Vec<usize>>,
}

impl Layout {
    /// Of a record's header and its first sample.
    pub(crate) fn of(r: &RunRecord) -> Self {
        Layout::from_first(r, r.samples.first())
    }
    fn from_first(r: &RunRecord, first: Option<&Sample>) -> Self {
        let has_body = first.is_some_and(|s| s.body.is_some());
        Layout {
            dimensions: r.dimensions,
            point_names: r.point_names.clone(),
            element_names: r.element_names.clone(),
            has_body,
            has_orbit: has_body && first.is_some_and(|s| body::frame(s).axes.is_some()),
            has_momentum: first.is_some_and(|s| s.momentum.is_some()),
            tethers: body::tethers(r),
            deploy: r.deploy_layout,
            node_points: None,
        }
    }
    /// The points of `nodes.csv`'s rows, in order.
    pub(crate) fn node_rows(&self) -> Vec<usize> {
        match &self.node_points {
            Some(p) => p.clone(),
            None => (0..self.point_names.len()).collect(),
        }
    }
    /// The libration track of a body on an orbit.
    pub(crate) fn libration_track(&self) -> Option<body::LibrationTrack> {
        (self.has_body && self.has_orbit).then(|| body::LibrationTrack::new(self.tethers.clone()))
    }
    fn check(&self, s: &Sample) -> Result<(), OutputError> {
        let n_coords = self.dimensions * self.point_names.len();
        if s.positions.len() != n_coords || s.velocities.len() != n_coords {
            return Err(OutputError::InvalidRecord(format!(
                "the sample at t = {} has {} position and {} velocity components, expected {n_coords}",
                s.t,
                s.positions.len(),
                s.velocities.len()
            )));
        }
        if s.elements.len() != self.element_names.len()
            || s.body.is_some() != self.has_body
            || s.momentum.is_some() != self.has_momentum
        {
            return Err(OutputError::InvalidRecord(format!(
                "the sample at t = {} does not match the first one",
                s.t
            )));
        }
        Ok(())
    }
}

/// A bounded copy of the samples for the plots: every `stride`-th sample
/// (the stride doubles whenever the copy is full), the samples at the shape
/// times, and the last one. Deterministic, so a resumed run draws the same.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct PlotSamples {
    cap: usize,
    stride: u64,
    seen: u64,
    kept: Vec<(u64, bool, Sample)>,
    last: Option<Sample>,
}

/// Values of all samples the plot copy holds at most (about 32 MB).
const PLOT_VALUES: usize = 4_000_000;
const PLOT_SAMPLES: usize = 4096;

impl PlotSamples {
    fn new(values_per_sample: usize) -> Self {
        PlotSamples {
            cap: (PLOT_VALUES / values_per_sample.max(1)).clamp(64, PLOT_SAMPLES),
            stride: 1,
            ..Default::default()
        }
    }
    fn feed(&mut self, s: &Sample, shape: bool) {
        let i = self.seen;
        self.seen += 1;
        if i.is_multiple_of(self.stride) || shape {
            self.kept.push((i, shape, s.clone()));
            self.last = None;
            if self.kept.len() > self.cap {
                self.stride *= 2;
                let stride = self.stride;
                self.kept
                    .retain(|(i, shape, _)| *shape || i.is_multiple_of(stride));
            }
        } else {
            match &mut self.last {
                Some(l) => l.clone_from(s),
                None => self.last = Some(s.clone()),
            }
        }
    }
    fn samples(&self) -> Vec<Sample> {
        let mut v: Vec<Sample> = self.kept.iter().map(|(_, _, s)| s.clone()).collect();
        v.extend(self.last.clone());
        v
    }
}

/// The state of a [`RunWriter`] that a checkpoint keeps: what was written
/// (bytes per table) and what the summary and plots have accumulated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WriterState {
    layout: Option<Layout>,
    written: Vec<(tables::Kind, u64)>,
    summary: summary::SampleSummary,
    attitude: body::AttitudeTrack,
    libration: Option<body::LibrationTrack>,
    plot: PlotSamples,
    shape_times: Vec<f64>,
}

/// Writes a run as it goes: the tables row by row into the in-progress
/// folder `<dir>.tmp-<pid>` (buffered, flushed at least every 2 s), the
/// summary and plot data accumulated in bounded memory; [`RunWriter::finish`]
/// draws the plots, writes `summary.json` and puts the folder in place.
pub struct RunWriter {
    dir: PathBuf,
    tmp: PathBuf,
    opts: OutputOptions,
    header: RunRecord,
    layout: Option<Layout>,
    tables: Vec<tables::Table>,
    summary: summary::SampleSummary,
    attitude: body::AttitudeTrack,
    libration: Option<body::LibrationTrack>,
    libration_rows: Vec<[f64; 3]>,
    /// The current sample's time as the tables write it.
    time_cell: Vec<u8>,
    plot: PlotSamples,
    /// Shape times not yet met (ascending): the samples there are kept for
    /// the plots.
    shape_times: Vec<f64>,
    last_flush: Instant,
}

impl RunWriter {
    /// Starts the in-progress folder for a run whose names and sizes are
    /// `header`'s (its samples are not read).
    pub fn create(
        dir: &Path,
        header: &RunRecord,
        opts: &OutputOptions,
    ) -> Result<Self, OutputError> {
        check_destination(dir)?;
        check_node_points(header, opts)?;
        let parent = parent_of(dir);
        fs::create_dir_all(&parent).map_err(io_err(&parent))?;
        let tmp = in_progress_dir(dir)?;
        remove_any(&tmp).map_err(io_err(&tmp))?; // left over by a crashed run of the same pid
        fs::create_dir(&tmp).map_err(io_err(&tmp))?;
        let mut shape_times: Vec<f64> = opts.shape_times.clone();
        shape_times.sort_by(f64::total_cmp);
        Ok(RunWriter {
            dir: dir.to_path_buf(),
            tmp,
            opts: opts.clone(),
            header: header_of(header),
            layout: None,
            tables: Vec::new(),
            summary: Default::default(),
            attitude: Default::default(),
            libration: None,
            libration_rows: Vec::new(),
            time_cell: Vec::new(),
            plot: PlotSamples::default(),
            shape_times,
            last_flush: Instant::now(),
        })
    }

    /// Continues the run in the in-progress folder `tmp` from a checkpoint's
    /// writer state: every table is cut back to what the checkpoint had
    /// written, and appended to.
    pub fn resume(
        dir: &Path,
        tmp: &Path,
        header: &RunRecord,
        opts: &OutputOptions,
        state: WriterState,
    ) -> Result<Self, OutputError> {
        let mut tables = Vec::new();
        let Some(layout) = &state.layout else {
            return Err(OutputError::InvalidRecord(
                "the checkpoint has no table layout".into(),
            ));
        };
        if let Some(points) = &layout.node_points {
            let n = layout.point_names.len();
            if points.iter().any(|&p| p >= n) {
                return Err(OutputError::InvalidRecord(format!(
                    "the checkpoint's nodes.csv rows name points beyond its {n}"
                )));
            }
        }
        for &(kind, written) in &state.written {
            tables.push(tables::Table::reopen(tmp, kind, layout, written)?);
        }
        Ok(RunWriter {
            dir: dir.to_path_buf(),
            tmp: tmp.to_path_buf(),
            opts: opts.clone(),
            header: header_of(header),
            layout: state.layout,
            tables,
            summary: state.summary,
            attitude: state.attitude,
            libration: state.libration,
            libration_rows: Vec::new(),
            time_cell: Vec::new(),
            plot: state.plot,
            shape_times: state.shape_times,
            last_flush: Instant::now(),
        })
    }

    /// The in-progress folder.
    pub fn in_progress(&self) -> &Path {
        &self.tmp
    }
    /// The folder the run goes to when finished.
    pub fn destination(&self) -> &Path {
        &self.dir
    }
    /// The momentum audit over the samples so far.
    pub fn momentum_audit(&self) -> Option<MomentumAudit> {
        self.summary.momentum.audit()
    }

    /// Abandons the run: the in-progress folder is removed.
    pub fn discard(self) {
        let _ = fs::remove_dir_all(&self.tmp);
    }

    /// Samples written so far.
    pub fn n_samples(&self) -> u64 {
        self.summary.n_samples()
    }

    /// Writes one output sample (the first one fixes the tables).
    pub fn sample(&mut self, s: &Sample) -> Result<(), OutputError> {
        if self.layout.is_none() {
            let mut layout = Layout::from_first(&self.header, Some(s));
            layout.node_points = self.opts.nodes.clone();
            for kind in tables::Kind::all(&layout) {
                self.tables
                    .push(tables::Table::create(&self.tmp, kind, &layout)?);
            }
            self.libration = layout.libration_track();
            let per = layout.point_names.len() * 2 * layout.dimensions
                + layout.element_names.len() * 3
                + s.q.len()
                + s.v.len();
            self.plot = PlotSamples::new(per);
            self.layout = Some(layout);
        }
        let Some(layout) = &self.layout else {
            unreachable!("set above")
        };
        layout.check(s)?;
        let attitude = if layout.has_body {
            self.attitude.next(s)
        } else {
            None
        };
        self.libration_rows.clear();
        if let Some(track) = &mut self.libration {
            self.libration_rows.extend_from_slice(track.next(s));
        }
        self.time_cell.clear();
        tables::push_f64(&mut self.time_cell, s.t);
        for t in &mut self.tables {
            t.write_sample(
                layout,
                s,
                &self.time_cell,
                attitude.as_ref(),
                &self.libration_rows,
            )?;
        }
        self.summary.feed(s, &self.libration_rows);
        let mut shape = false;
        while let Some(&st) = self.shape_times.first() {
            if st > s.t {
                break;
            }
            shape = true;
            self.shape_times.remove(0);
        }
        self.plot.feed(s, shape);
        let pending: usize = self.tables.iter().map(|t| t.pending()).sum();
        if pending >= FLUSH_BYTES || self.last_flush.elapsed() >= FLUSH_INTERVAL {
            self.flush()?;
        }
        Ok(())
    }

    /// Writes every formatted row to its file.
    pub fn flush(&mut self) -> Result<(), OutputError> {
        for t in &mut self.tables {
            t.flush()?;
        }
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Flushes (and syncs) the tables and returns the state a checkpoint
    /// keeps.
    pub fn checkpoint_state(&mut self) -> Result<WriterState, OutputError> {
        for t in &mut self.tables {
            t.sync()?;
        }
        self.last_flush = Instant::now();
        Ok(WriterState {
            layout: self.layout.clone(),
            written: self.tables.iter().map(|t| (t.kind, t.written)).collect(),
            summary: self.summary.clone(),
            attitude: self.attitude.clone(),
            libration: self.libration.clone(),
            plot: self.plot.clone(),
            shape_times: self.shape_times.clone(),
        })
    }

    /// Writes `bytes` as `name` in the in-progress folder atomically (a
    /// temporary file renamed over it).
    pub fn write_file_atomically(&self, name: &str, bytes: &[u8]) -> Result<(), OutputError> {
        let path = self.tmp.join(name);
        let part = self.tmp.join(format!("{name}.part"));
        let write = || -> io::Result<()> {
            let mut f = fs::File::create(&part)?;
            io::Write::write_all(&mut f, bytes)?;
            f.sync_all()?;
            fs::rename(&part, &path)
        };
        write().map_err(io_err(&path))
    }

    /// Removes a file from the in-progress folder, if there.
    pub fn remove_file(&self, name: &str) -> Result<(), OutputError> {
        let path = self.tmp.join(name);
        match fs::remove_file(&path) {
            Err(e) if e.kind() != io::ErrorKind::NotFound => Err(io_err(&path)(e)),
            _ => Ok(()),
        }
    }

    /// Finishes the run described by `report` (its samples are not read):
    /// the remaining rows, the plots from the bounded copy, `summary.json`
    /// last; then the folder replaces `dir`. On failure the in-progress
    /// folder is removed and any previous `dir` is left as it was.
    pub fn finish(self, report: &RunRecord) -> Result<Written, OutputError> {
        let tmp = self.tmp.clone();
        match self.finish_files(report) {
            Ok(w) => Ok(w),
            Err(e) => {
                let _ = fs::remove_dir_all(&tmp);
                Err(e)
            }
        }
    }

    fn finish_files(mut self, report: &RunRecord) -> Result<Written, OutputError> {
        self.flush()?;
        let mut names: Vec<String> = match &self.layout {
            Some(layout) => tables::Kind::all(layout)
                .into_iter()
                .map(|k| k.file_name().to_string())
                .collect(),
            None => {
                // No sample: empty tables with their headers.
                let mut layout = Layout::from_first(&self.header, None);
                layout.node_points = self.opts.nodes.clone();
                let kinds = tables::Kind::all(&layout);
                for kind in &kinds {
                    tables::Table::create(&self.tmp, *kind, &layout)?.flush()?;
                }
                kinds.iter().map(|k| k.file_name().to_string()).collect()
            }
        };
        for t in &mut self.tables {
            t.sync()?;
        }
        let mut header = header_of(report);
        header.samples = Vec::new();
        if self.opts.plots {
            let mut plot = header.clone();
            plot.samples = self.plot.samples();
            names.extend(plots::write_plots(
                &plot,
                &self.tmp,
                &self.opts.shape_times,
            )?);
        }
        names.push("summary.json".into());
        let mut summary = summary::summary_value(&header, &self.summary, self.libration.as_ref());
        if let serde_json::Value::Object(map) = &mut summary {
            map.insert("files".into(), serde_json::json!(names));
        }
        let path = self.tmp.join("summary.json");
        let text = serde_json::to_string_pretty(&summary).map_err(|source| OutputError::Json {
            path: path.clone(),
            source,
        })?;
        fs::write(&path, text + "\n").map_err(io_err(&path))?;
        {
            let _guard = write_lock();
            put_in_place(&self.dir, &self.tmp)?;
        }
        Ok(Written {
            dir: self.dir.clone(),
            files: names.iter().map(|n| self.dir.join(n)).collect(),
        })
    }

    /// A handle that can put the in-progress folder in place from another
    /// thread (a second signal), without the rows still in memory.
    pub fn abort_handle(&self) -> AbortHandle {
        AbortHandle {
            dir: self.dir.clone(),
            tmp: self.tmp.clone(),
            model: self.header.model.clone(),
        }
    }
}

/// Puts a run's in-progress folder in place at once (see
/// [`RunWriter::abort_handle`]).
#[derive(Debug, Clone)]
pub struct AbortHandle {
    dir: PathBuf,
    tmp: PathBuf,
    model: String,
}

impl AbortHandle {
    /// Writes a `summary.json` saying the run was aborted at `t_reached`
    /// (unless the folder has one) and renames the folder into place. Holds
    /// the table lock until the process exits: call it just before exiting.
    pub fn abort(&self, t_reached: f64) -> Result<PathBuf, OutputError> {
        let guard = write_lock();
        std::mem::forget(guard); // no row is written after this
        if !self.tmp.exists() {
            return Ok(self.dir.clone());
        }
        let path = self.tmp.join("summary.json");
        if !path.exists() {
            let summary = serde_json::json!({
                "model": self.model,
                "outcome": { "status": "aborted", "t": t_reached },
                "t_reached": t_reached,
                "note": "aborted by a second signal: the tables hold the rows written up to then, whole rows only; no plots",
            });
            let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
            fs::write(&path, text + "\n").map_err(io_err(&path))?;
        }
        put_in_place(&self.dir, &self.tmp)?;
        Ok(self.dir.clone())
    }
}

/// A copy of `r` without its samples.
fn header_of(r: &RunRecord) -> RunRecord {
    RunRecord {
        model: r.model.clone(),
        dimensions: r.dimensions,
        point_names: r.point_names.clone(),
        element_names: r.element_names.clone(),
        element_ends: r.element_ends.clone(),
        samples: Vec::new(),
        stats: r.stats.clone(),
        audit: r.audit.clone(),
        outcome: r.outcome.clone(),
        statics: r.statics.clone(),
        peaks: r.peaks.clone(),
        deploy_layout: r.deploy_layout,
        deployment: r.deployment.clone(),
    }
}

/// Refuses a `nodes.csv` subset naming points the run does not have, or
/// not in point order.
fn check_node_points(header: &RunRecord, opts: &OutputOptions) -> Result<(), OutputError> {
    let Some(points) = &opts.nodes else {
        return Ok(());
    };
    let n = header.point_names.len();
    if let Some(&p) = points.iter().find(|&&p| p >= n) {
        return Err(OutputError::InvalidRecord(format!(
            "nodes.csv is to write point {p}, but there are {n} points"
        )));
    }
    if points.windows(2).any(|w| w[0] >= w[1]) {
        return Err(OutputError::InvalidRecord(
            "the points of nodes.csv are not in increasing order".into(),
        ));
    }
    Ok(())
}

/// Refuses a destination that exists and is not a folder.
fn check_destination(dir: &Path) -> Result<(), OutputError> {
    if dir.file_name().is_none() {
        return Err(OutputError::Destination {
            path: dir.to_path_buf(),
            reason: "the path has no final folder name".into(),
        });
    }
    if let Ok(meta) = fs::metadata(dir) {
        if !meta.is_dir() {
            return Err(OutputError::Destination {
                path: dir.to_path_buf(),
                reason: "it exists and is not a directory".into(),
            });
        }
    }
    Ok(())
}

/// Renames the finished `tmp` to `dir`, replacing a previous `dir`.
fn put_in_place(dir: &Path, tmp: &Path) -> Result<(), OutputError> {
    let name = dir.file_name().unwrap_or_default();
    let aside = parent_of(dir).join(suffixed(name, &format!(".old-{}", std::process::id())));
    replace_dir(dir, tmp, &aside)
}

fn suffixed(name: &std::ffi::OsStr, suffix: &str) -> OsString {
    let mut s = name.to_os_string();
    s.push(suffix);
    s
}

/// Remove a file or directory if there is one.
fn remove_any(path: &Path) -> io::Result<()> {
    match fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => fs::remove_dir_all(path),
        Ok(_) => fs::remove_file(path),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e),
    }
}

/// Put the finished `tmp` in the place of `dir`. An old `dir` is first moved
/// aside (not deleted) so that it can be put back if the final rename fails.
fn replace_dir(dir: &Path, tmp: &Path, aside: &Path) -> Result<(), OutputError> {
    match fs::symlink_metadata(dir) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => fs::rename(tmp, dir).map_err(io_err(dir)),
        Err(e) => Err(OutputError::Io {
            path: dir.to_path_buf(),
            source: e,
        }),
        Ok(_) => {
            remove_any(aside).map_err(io_err(aside))?;
            fs::rename(dir, aside).map_err(io_err(dir))?;
            if let Err(e) = fs::rename(tmp, dir) {
                let _ = fs::rename(aside, dir);
                return Err(OutputError::Io {
                    path: dir.to_path_buf(),
                    source: e,
                });
            }
            // The new output is in place; failing to delete the old one is
            // not a failure of this write.
            let _ = remove_any(aside);
            Ok(())
        }
    }
}

/// The sizes the writers index by, checked once so they cannot panic.
fn check_record(r: &RunRecord) -> Result<(), OutputError> {
    let bad = |why: String| Err(OutputError::InvalidRecord(why));
    if !(1..=3).contains(&r.dimensions) {
        return bad(format!("{} dimensions (expected 1, 2 or 3)", r.dimensions));
    }
    let n_points = r.point_names.len();
    let n_elements = r.element_names.len();
    if !r.element_ends.is_empty() && r.element_ends.len() != n_elements {
        return bad(format!(
            "{} element end pairs for {n_elements} elements",
            r.element_ends.len()
        ));
    }
    if let Some((k, &(a, b))) = r
        .element_ends
        .iter()
        .enumerate()
        .find(|(_, &(a, b))| a >= n_points || b >= n_points)
    {
        return bad(format!(
            "element `{}` joins points {a} and {b}, but there are {n_points} points",
            r.element_names[k]
        ));
    }
    let n_coords = r.dimensions * n_points;
    let with_body = r.samples.first().is_some_and(|s| s.body.is_some());
    let with_momentum = r.samples.first().is_some_and(|s| s.momentum.is_some());
    if with_body && r.dimensions != 3 {
        return bad(format!(
            "a rigid body in {} dimensions (expected 3)",
            r.dimensions
        ));
    }
    for s in &r.samples {
        if s.body.is_some() != with_body {
            return bad(format!(
                "the sample at t = {} {} a body state, the first one {}",
                s.t,
                if s.body.is_some() { "has" } else { "lacks" },
                if with_body { "has" } else { "does not" }
            ));
        }
        if s.momentum.is_some() != with_momentum {
            return bad(format!(
                "the sample at t = {} {} momentum, the first one {}",
                s.t,
                if s.momentum.is_some() { "has" } else { "lacks" },
                if with_momentum { "has" } else { "does not" }
            ));
        }
        if s.positions.len() != n_coords || s.velocities.len() != n_coords {
            return bad(format!(
                "the sample at t = {} has {} position and {} velocity components, expected {n_coords} ({n_points} points in {} dimensions)",
                s.t,
                s.positions.len(),
                s.velocities.len(),
                r.dimensions
            ));
        }
        if s.elements.len() != n_elements {
            return bad(format!(
                "the sample at t = {} has {} element states for {n_elements} elements",
                s.t,
                s.elements.len()
            ));
        }
    }
    Ok(())
}
