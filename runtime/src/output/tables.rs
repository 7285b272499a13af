//! The tidy (long) CSV tables: one row per sample and point / element,
//! written sample by sample.

use std::fs::{File, OpenOptions};
use std::io::{Seek, SeekFrom, Write as _};
use std::path::{Path, PathBuf};

use super::body::{self, Attitude};
use super::{Layout, OutputError};
use crate::record::Sample;

/// `f64` as the shortest text that reads back to the same bits: plain
/// decimals for ordinary magnitudes (`1e-5 ≤ |x| < 1e16`), exponent form for
/// tiny or huge ones (Rust's `{}` never uses an exponent, so 1e-300 would be
/// 300 digits).
pub(crate) fn push_f64(buf: &mut Vec<u8>, x: f64) {
    use std::io::Write as _;
    if x == 0.0 {
        // the missing components of a planar run, anchors: no formatter
        buf.extend_from_slice(if x.is_sign_negative() { b"-0" } else { b"0" });
        return;
    }
    let a = x.abs();
    let _ = if x == 0.0 || !x.is_finite() || (1e-5..1e16).contains(&a) {
        write!(buf, "{x}")
    } else {
        write!(buf, "{x:e}")
    };
}

/// Format one f64 as the CSV tables do: shortest round-trip digits, plain
/// decimals for ordinary magnitudes, exponent form for tiny or huge ones.
pub fn format_f64(x: f64) -> String {
    let mut s = Vec::new();
    push_f64(&mut s, x);
    String::from_utf8(s).unwrap_or_default()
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
    Deployment,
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
            Kind::Deployment => "deployment.csv",
        }
    }

    /// The tables of a run with this layout, in writing order.
    pub(crate) fn all(layout: &Layout) -> Vec<Kind> {
        let mut v = vec![Kind::Nodes, Kind::Elements, Kind::Energy];
        if layout.deploy.is_some() {
            v.push(Kind::Deployment);
        }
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
            Kind::Deployment => vec![
                "t",
                "deployed_length",
                "payout_rate",
                "exit_tension",
                "mechanism_force",
                "exit_rest_length",
                "nodes",
                "deployer_work",
                "event_energy",
            ],
        }
    }
}

/// A CSV file written row by row: rows are formatted into memory and go to
/// the file only whole (at [`Table::flush`]), so the file on disk always
/// ends at the end of a row, whenever the process stops. The cells are the
/// `csv` crate's (names quoted where they need it, once per run); numbers are
/// written straight into the buffer.
pub(crate) struct Table {
    pub kind: Kind,
    path: PathBuf,
    file: File,
    buf: Vec<u8>,
    /// The name cell of each row of a sample (points, elements, tethers).
    names: Vec<Vec<u8>>,
    /// `nodes.csv`: the point of each row (the run's subset of points).
    points: Vec<usize>,
    /// Bytes in the file.
    pub written: u64,
}

/// One CSV cell as the `csv` crate writes it (quoted if it must be).
fn cell(text: &str) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let _ = w.write_field(text);
    w.into_inner().unwrap_or_default()
}

impl Table {
    /// A new file with its header row.
    pub(crate) fn create(dir: &Path, kind: Kind, layout: &Layout) -> Result<Self, OutputError> {
        let path = dir.join(kind.file_name());
        let file = File::create(&path).map_err(super::io_err(&path))?;
        let mut t = Table::over(kind, layout, path, file, 0);
        let mut w = csv::Writer::from_writer(Vec::new());
        let header = kind.header(layout);
        w.write_record(&header).map_err(|source| OutputError::Csv {
            path: t.path.clone(),
            source,
        })?;
        t.buf = w.into_inner().unwrap_or_default();
        Ok(t)
    }

    /// An existing file cut back to its first `written` bytes (what a
    /// checkpoint recorded), to append to.
    pub(crate) fn reopen(
        dir: &Path,
        kind: Kind,
        layout: &Layout,
        written: u64,
    ) -> Result<Self, OutputError> {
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
        Ok(Table::over(kind, layout, path, file, written))
    }

    fn over(kind: Kind, layout: &Layout, path: PathBuf, file: File, written: u64) -> Self {
        let points = match kind {
            Kind::Nodes => layout.node_rows(),
            _ => Vec::new(),
        };
        let names: Vec<Vec<u8>> = match kind {
            Kind::Nodes => points
                .iter()
                .map(|&p| cell(&layout.point_names[p]))
                .collect(),
            Kind::Orbital => layout.point_names.iter().map(|n| cell(n)).collect(),
            Kind::Elements => layout.element_names.iter().map(|n| cell(n)).collect(),
            Kind::Libration => layout.tethers.iter().map(|t| cell(&t.name)).collect(),
            Kind::Energy | Kind::Body | Kind::Deployment => Vec::new(),
        };
        Table {
            kind,
            path,
            file,
            buf: Vec::with_capacity(1 << 16),
            names,
            points,
            written,
        }
    }

    /// Bytes formatted but not yet in the file.
    pub(crate) fn pending(&self) -> usize {
        self.buf.len()
    }

    /// Writes the formatted rows to the file.
    pub(crate) fn flush(&mut self) -> Result<(), OutputError> {
        if !self.buf.is_empty() {
            let _guard = super::write_lock();
            self.file
                .write_all(&self.buf)
                .map_err(super::io_err(&self.path))?;
            self.written += self.buf.len() as u64;
            self.buf.clear();
        }
        Ok(())
    }

    /// Flushes and syncs the file to the disk.
    pub(crate) fn sync(&mut self) -> Result<(), OutputError> {
        self.flush()?;
        self.file.sync_data().map_err(super::io_err(&self.path))
    }

    /// The rows of one sample.
    /// `t` is the sample's time as the tables write it (formatted once for
    /// every table and row).
    pub(crate) fn write_sample(
        &mut self,
        layout: &Layout,
        s: &Sample,
        t: &[u8],
        attitude: Option<&Attitude>,
        libration: &[[f64; 3]],
    ) -> Result<(), OutputError> {
        let buf = &mut self.buf;
        let num = |buf: &mut Vec<u8>, x: f64| {
            buf.push(b',');
            push_f64(buf, x);
        };
        match self.kind {
            Kind::Nodes => {
                let d = layout.dimensions;
                let n = s.deployment.map_or(0, |x| x.nodes);
                for (&p, name) in self.points.iter().zip(&self.names) {
                    // Only the nodes that exist (a deploying tether's).
                    if layout.deploy.is_some_and(|l| !l.point_exists(p, n)) {
                        continue;
                    }
                    buf.extend_from_slice(t);
                    buf.push(b',');
                    buf.extend_from_slice(name);
                    for xs in [&s.positions, &s.velocities] {
                        for c in 0..3 {
                            num(buf, if c < d { xs[p * d + c] } else { 0.0 });
                        }
                    }
                    buf.push(b'\n');
                }
            }
            Kind::Elements => {
                let n = s.deployment.map_or(0, |x| x.nodes);
                for (k, (e, name)) in s.elements.iter().zip(&self.names).enumerate() {
                    if layout.deploy.is_some_and(|l| !l.element_exists(k, n)) {
                        continue;
                    }
                    buf.extend_from_slice(t);
                    buf.push(b',');
                    buf.extend_from_slice(name);
                    num(buf, e.tension);
                    num(buf, e.length);
                    num(buf, e.strain);
                    buf.push(b'\n');
                }
            }
            Kind::Energy => {
                buf.extend_from_slice(t);
                for x in [
                    s.energy.kinetic,
                    s.energy.elastic,
                    s.energy.gravity,
                    s.work,
                    s.total(),
                ] {
                    num(buf, x);
                }
                if layout.has_momentum {
                    let m = s.momentum.unwrap_or_default();
                    for x in m.linear.into_iter().chain(m.angular) {
                        num(buf, x);
                    }
                }
                buf.push(b'\n');
            }
            Kind::Orbital => {
                let f = body::frame(s);
                for (p, name) in self.names.iter().enumerate() {
                    buf.extend_from_slice(t);
                    buf.push(b',');
                    buf.extend_from_slice(name);
                    for x in f.coords(body::point(s, p)) {
                        num(buf, x);
                    }
                    buf.push(b'\n');
                }
            }
            Kind::Body => {
                let b = s.body.unwrap_or_default();
                let a = attitude.copied().unwrap_or(Attitude {
                    quaternion: [f64::NAN; 4],
                    euler_deg: [f64::NAN; 3],
                    orbital_euler_deg: [f64::NAN; 3],
                });
                buf.extend_from_slice(t);
                for x in b.position.into_iter().chain(b.velocity) {
                    num(buf, x);
                }
                for x in a.quaternion {
                    num(buf, x);
                }
                for x in a.euler_deg.into_iter().chain(b.angular_velocity) {
                    num(buf, x);
                }
                for x in a.orbital_euler_deg {
                    num(buf, x);
                }
                buf.push(b'\n');
            }
            Kind::Deployment => {
                let x = s.deployment.unwrap_or_default();
                buf.extend_from_slice(t);
                for v in [
                    x.deployed_length,
                    x.rate,
                    x.exit_tension,
                    x.mechanism_force,
                    x.exit_rest_length,
                ] {
                    num(buf, v);
                }
                buf.push(b',');
                buf.extend_from_slice(x.nodes.to_string().as_bytes());
                num(buf, x.work);
                num(buf, x.event_energy);
                buf.push(b'\n');
            }
            Kind::Libration => {
                for (row, name) in libration.iter().zip(&self.names) {
                    buf.extend_from_slice(t);
                    buf.push(b',');
                    buf.extend_from_slice(name);
                    for &x in row {
                        num(buf, x);
                    }
                    buf.push(b'\n');
                }
            }
        }
        Ok(())
    }
}
