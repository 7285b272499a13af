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
mod plots;
mod summary;
mod tables;

use std::ffi::OsString;
use std::fmt;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use crate::record::RunRecord;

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
pub fn write_run(
    record: &RunRecord,
    dir: &Path,
    opts: &OutputOptions,
) -> Result<Written, OutputError> {
    check_record(record)?;
    let name = dir.file_name().ok_or_else(|| OutputError::Destination {
        path: dir.to_path_buf(),
        reason: "the path has no final folder name".into(),
    })?;
    if let Ok(meta) = fs::metadata(dir) {
        if !meta.is_dir() {
            return Err(OutputError::Destination {
                path: dir.to_path_buf(),
                reason: "it exists and is not a directory".into(),
            });
        }
    }
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    fs::create_dir_all(&parent).map_err(io_err(&parent))?;

    let pid = std::process::id();
    let tmp = parent.join(suffixed(name, &format!(".tmp-{pid}")));
    remove_any(&tmp).map_err(io_err(&tmp))?; // left over by a crashed run of the same pid
    fs::create_dir(&tmp).map_err(io_err(&tmp))?;

    let names = match write_files(record, &tmp, opts) {
        Ok(names) => names,
        Err(e) => {
            let _ = fs::remove_dir_all(&tmp);
            return Err(e);
        }
    };
    if let Err(e) = replace_dir(
        dir,
        &tmp,
        &parent.join(suffixed(name, &format!(".old-{pid}"))),
    ) {
        let _ = fs::remove_dir_all(&tmp);
        return Err(e);
    }
    Ok(Written {
        dir: dir.to_path_buf(),
        files: names.iter().map(|n| dir.join(n)).collect(),
    })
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

/// Write every file into `dir`; returns their names in writing order.
fn write_files(
    record: &RunRecord,
    dir: &Path,
    opts: &OutputOptions,
) -> Result<Vec<String>, OutputError> {
    let mut names = Vec::new();
    let mut tables = vec![
        ("nodes.csv", tables::write_nodes as tables::Writer),
        ("elements.csv", tables::write_elements),
        ("energy.csv", tables::write_energy),
    ];
    if body::has_body(record) {
        tables.push(("body.csv", tables::write_body));
        if body::has_orbit(record) {
            tables.push(("orbital.csv", tables::write_orbital));
            if !body::tethers(record).is_empty() {
                tables.push(("libration.csv", tables::write_libration));
            }
        }
    }
    for (name, write) in tables {
        write(record, &dir.join(name))?;
        names.push(name.to_string());
    }
    if opts.plots {
        names.extend(plots::write_plots(record, dir, &opts.shape_times)?);
    }
    names.push("summary.json".into());
    let mut summary = summary_json(record);
    if let serde_json::Value::Object(map) = &mut summary {
        map.insert("files".into(), serde_json::json!(names));
    }
    let path = dir.join("summary.json");
    let text = serde_json::to_string_pretty(&summary).map_err(|source| OutputError::Json {
        path: path.clone(),
        source,
    })?;
    fs::write(&path, text + "\n").map_err(io_err(&path))?;
    Ok(names)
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
