//! The tidy (long) CSV tables: one row per sample and point / element,
//! written sample by sample.

use std::fmt::Write as _;
use std::fs::{File, OpenOptions};
use std::io::{Seek, SeekFrom, Write as _};
use std::path::{Path, PathBuf};

use super::body::{self, Attitude};
use super::{Layout, OutputError};
use crate::record::Sample;

/// `f64` as the shortest text that reads back to the same bits: plain
/// decimals for ordinary magnitudes, exponent form for tiny or huge ones
/// (Rust's `{}` never uses an exponent, so 1e-300 would be 300 digits).
pub(crate) fn push_f64(buf: &mut String, x: f64) {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() || (1e-5..1e16).contains(&a) {
        let _ = write!(buf, "{x}");
    } else {
        let _ = write!(buf, "{x:e}");
    }
}

/// Format one f64 as the CSV tables do: shortest round-trip digits, plain
/// decimals for ordinary magnitudes, exponent form for tiny or huge ones.
pub fn format_f64(x: f64) -> String {
    let mut s = String::new();
    push_f64(&mut s, x);
    s
}

/// The tables a run writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub(crate) enum Kind {
    Nodes,
    Elements,
    Energy,
    Body,
    Orbital,
    Libration,
}

impl Kind {
    pub(crate) fn file_name(self) -> &'static str {
        match self {
            Kind::Nodes => "nodes.csv",
            Kind::Elements => "elements.csv",
            Kind::Energy => "energy.csv",
            Kind::Body => "body.csv",
            Kind::Orbital => "orbital.csv",
            Kind::Libration => "libration.csv",
        }
    }

    /// The tables of a run with this layout, in writing order.
    pub(crate) fn all(layout: &Layout) -> Vec<Kind> {
        let mut v = vec![Kind::Nodes, Kind::Elements, Kind::Energy];
        if layout.has_body {
            v.push(Kind::Body);
            if layout.has_orbit {
                v.push(Kind::Orbital);
                if !layout.tethers.is_empty() {
                    v.push(Kind::Libration);
                }
            }
        }
        v
    }

    fn header(self, layout: &Layout) -> Vec<&'static str> {
        match self {
            Kind::Nodes => vec!["t", "node", "x", "y", "z", "vx", "vy", "vz"],
            Kind::Elements => vec!["t", "element", "tension", "length", "strain"],
            Kind::Energy => {
                let mut h = vec!["t", "kinetic", "elastic", "gravity", "work", "total"];
                if layout.has_momentum {
                    h.extend(["px", "py", "pz", "hx", "hy", "hz"]);
                }
                h
            }
            Kind::Orbital => vec!["t", "node", "radial", "along_track", "cross_track"],
            Kind::Body => vec![
                "t",
                "x",
                "y",
                "z",
                "vx",
                "vy",
                "vz",
                "q0",
                "q1",
                "q2",
                "q3",
                "theta1_deg",
                "theta2_deg",
                "theta3_deg",
                "omega1",
                "omega2",
                "omega3",
                "orbital_theta1_deg",
                "orbital_theta2_deg",
                "orbital_theta3_deg",
            ],
            Kind::Libration => vec![
                "t",
                "tether",
                "in_plane_deg",
                "out_of_plane_deg",
                "length_m",
            ],
        }
    }
}

/// The bytes a [`Table`]'s CSV writer formats, shared with the table.
#[derive(Clone, Default)]
struct Rows(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);

impl Rows {
    fn buf(&self) -> std::sync::MutexGuard<'_, Vec<u8>> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl std::io::Write for Rows {
    fn write(&mut self, data: &[u8]) -> std::io::Result<usize> {
        self.buf().extend_from_slice(data);
        Ok(data.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// A CSV file written row by row: rows are formatted into memory and go to
/// the file only whole (at [`Table::flush`]), so the file on disk always
/// ends at the end of a row, whenever the process stops.
pub(crate) struct Table {
    pub kind: Kind,
    path: PathBuf,
    file: File,
    rows: csv::Writer<Rows>,
    /// What `rows` formatted (its own buffer flushed into this).
    formatted: Rows,
    record: csv::StringRecord,
    cell: String,
    /// Bytes in the file.
    pub written: u64,
}

impl Table {
    /// A new file with its header row.
    pub(crate) fn create(dir: &Path, kind: Kind, layout: &Layout) -> Result<Self, OutputError> {
        let path = dir.join(kind.file_name());
        let file = File::create(&path).map_err(super::io_err(&path))?;
        let mut t = Table::over(kind, path, file, 0);
        t.record.extend(kind.header(layout).iter().copied());
        t.end_row()?;
        Ok(t)
    }

    /// An existing file cut back to its first `written` bytes (what a
    /// checkpoint recorded), to append to.
    pub(crate) fn reopen(dir: &Path, kind: Kind, written: u64) -> Result<Self, OutputError> {
        let path = dir.join(kind.file_name());
        let io = super::io_err(&path);
        let mut file = OpenOptions::new().write(true).open(&path).map_err(io)?;
        let len = file.metadata().map_err(super::io_err(&path))?.len();
        if len < written {
            return Err(OutputError::Destination {
                path,
                reason: format!(
                    "it has {len} bytes, fewer than the {written} the checkpoint recorded"
                ),
            });
        }
        file.set_len(written).map_err(super::io_err(&path))?;
        file.seek(SeekFrom::End(0)).map_err(super::io_err(&path))?;
        Ok(Table::over(kind, path, file, written))
    }

    fn over(kind: Kind, path: PathBuf, file: File, written: u64) -> Self {
        let formatted = Rows::default();
        Table {
            kind,
            path,
            file,
            rows: csv::Writer::from_writer(formatted.clone()),
            formatted,
            record: csv::StringRecord::new(),
            cell: String::new(),
            written,
        }
    }

    fn num(&mut self, x: f64) {
        self.cell.clear();
        push_f64(&mut self.cell, x);
        self.record.push_field(&self.cell);
    }
    fn text(&mut self, s: &str) {
        self.record.push_field(s);
    }
    fn end_row(&mut self) -> Result<(), OutputError> {
        let r = self.rows.write_record(&self.record);
        self.record.clear();
        r.map_err(|source| OutputError::Csv {
            path: self.path.clone(),
            source,
        })
    }

    /// Bytes formatted but not yet in the file.
    pub(crate) fn pending(&mut self) -> usize {
        let _ = self.rows.flush();
        self.formatted.buf().len()
    }

    /// Writes the formatted rows to the file.
    pub(crate) fn flush(&mut self) -> Result<(), OutputError> {
        let io = |source| OutputError::Io {
            path: self.path.clone(),
            source,
        };
        self.rows.flush().map_err(io)?;
        let mut buf = self.formatted.buf();
        if !buf.is_empty() {
            let _guard = super::write_lock();
            self.file
                .write_all(&buf)
                .map_err(|source| OutputError::Io {
                    path: self.path.clone(),
                    source,
                })?;
            self.written += buf.len() as u64;
            buf.clear();
        }
        Ok(())
    }

    /// Flushes and syncs the file to the disk.
    pub(crate) fn sync(&mut self) -> Result<(), OutputError> {
        self.flush()?;
        self.file.sync_data().map_err(super::io_err(&self.path))
    }

    /// The rows of one sample.
    pub(crate) fn write_sample(
        &mut self,
        layout: &Layout,
        s: &Sample,
        attitude: Option<&Attitude>,
        libration: &[[f64; 3]],
    ) -> Result<(), OutputError> {
        match self.kind {
            Kind::Nodes => {
                let d = layout.dimensions;
                let comp = |xs: &[f64], p: usize, c: usize| if c < d { xs[p * d + c] } else { 0.0 };
                for (p, name) in layout.point_names.iter().enumerate() {
                    self.num(s.t);
                    self.text(name);
                    for c in 0..3 {
                        self.num(comp(&s.positions, p, c));
                    }
                    for c in 0..3 {
                        self.num(comp(&s.velocities, p, c));
                    }
                    self.end_row()?;
                }
            }
            Kind::Elements => {
                for (e, name) in s.elements.iter().zip(&layout.element_names) {
                    self.num(s.t);
                    self.text(name);
                    self.num(e.tension);
                    self.num(e.length);
                    self.num(e.strain);
                    self.end_row()?;
                }
            }
            Kind::Energy => {
                self.num(s.t);
                self.num(s.energy.kinetic);
                self.num(s.energy.elastic);
                self.num(s.energy.gravity);
                self.num(s.work);
                self.num(s.total());
                if layout.has_momentum {
                    let m = s.momentum.unwrap_or_default();
                    for x in m.linear.into_iter().chain(m.angular) {
                        self.num(x);
                    }
                }
                self.end_row()?;
            }
            Kind::Orbital => {
                let f = body::frame(s);
                for (p, name) in layout.point_names.iter().enumerate() {
                    self.num(s.t);
                    self.text(name);
                    for x in f.coords(body::point(s, p)) {
                        self.num(x);
                    }
                    self.end_row()?;
                }
            }
            Kind::Body => {
                let b = s.body.unwrap_or_default();
                let a = attitude.copied().unwrap_or(Attitude {
                    quaternion: [f64::NAN; 4],
                    euler_deg: [f64::NAN; 3],
                    orbital_euler_deg: [f64::NAN; 3],
                });
                self.num(s.t);
                for x in b.position.into_iter().chain(b.velocity) {
                    self.num(x);
                }
                for x in a.quaternion {
                    self.num(x);
                }
                for x in a.euler_deg.into_iter().chain(b.angular_velocity) {
                    self.num(x);
                }
                for x in a.orbital_euler_deg {
                    self.num(x);
                }
                self.end_row()?;
            }
            Kind::Libration => {
                for (row, tether) in libration.iter().zip(&layout.tethers) {
                    self.num(s.t);
                    self.text(&tether.name);
                    for &x in row {
                        self.num(x);
                    }
                    self.end_row()?;
                }
            }
        }
        Ok(())
    }
}
