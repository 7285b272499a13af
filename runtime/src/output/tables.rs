//! The tidy (long) CSV tables: one row per sample and point / element.

use std::fmt::Write as _;
use std::path::Path;

use super::{body, OutputError};
use crate::record::RunRecord;

pub(super) type Writer = fn(&RunRecord, &Path) -> Result<(), OutputError>;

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

/// A CSV file written row by row from reused buffers.
struct Table {
    path: std::path::PathBuf,
    writer: csv::Writer<std::fs::File>,
    record: csv::StringRecord,
    cell: String,
}

impl Table {
    fn create(path: &Path, header: &[&str]) -> Result<Self, OutputError> {
        let writer = csv::Writer::from_path(path).map_err(|source| OutputError::Csv {
            path: path.to_path_buf(),
            source,
        })?;
        let mut t = Table {
            path: path.to_path_buf(),
            writer,
            record: csv::StringRecord::new(),
            cell: String::new(),
        };
        t.record.extend(header.iter().copied());
        t.end_row()?;
        Ok(t)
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
        let r = self.writer.write_record(&self.record);
        self.record.clear();
        r.map_err(|source| self.err(source))
    }
    fn finish(mut self) -> Result<(), OutputError> {
        self.writer.flush().map_err(|e| self.err(e.into()))
    }
    fn err(&self, source: csv::Error) -> OutputError {
        OutputError::Csv {
            path: self.path.clone(),
            source,
        }
    }
}

/// `nodes.csv`: `t,node,x,y,z,vx,vy,vz`; components a model lacks are 0.
pub(super) fn write_nodes(r: &RunRecord, path: &Path) -> Result<(), OutputError> {
    let mut t = Table::create(path, &["t", "node", "x", "y", "z", "vx", "vy", "vz"])?;
    let d = r.dimensions;
    let comp = |xs: &[f64], p: usize, c: usize| if c < d { xs[p * d + c] } else { 0.0 };
    for s in &r.samples {
        for (p, name) in r.point_names.iter().enumerate() {
            t.num(s.t);
            t.text(name);
            for c in 0..3 {
                t.num(comp(&s.positions, p, c));
            }
            for c in 0..3 {
                t.num(comp(&s.velocities, p, c));
            }
            t.end_row()?;
        }
    }
    t.finish()
}

/// `elements.csv`: `t,element,tension,length,strain`.
pub(super) fn write_elements(r: &RunRecord, path: &Path) -> Result<(), OutputError> {
    let mut t = Table::create(path, &["t", "element", "tension", "length", "strain"])?;
    for s in &r.samples {
        for (e, name) in s.elements.iter().zip(&r.element_names) {
            t.num(s.t);
            t.text(name);
            t.num(e.tension);
            t.num(e.length);
            t.num(e.strain);
            t.end_row()?;
        }
    }
    t.finish()
}

/// `energy.csv`: `t,kinetic,elastic,gravity,work,total`, with
/// `total = kinetic + elastic + gravity − work` ([`crate::Sample::total`]);
/// when the samples carry momentum, also `px,py,pz` (linear, kg m/s) and
/// `hx,hy,hz` (angular about the inertial origin, kg m²/s).
pub(super) fn write_energy(r: &RunRecord, path: &Path) -> Result<(), OutputError> {
    let momentum = body::has_momentum(r);
    let mut header = vec!["t", "kinetic", "elastic", "gravity", "work", "total"];
    if momentum {
        header.extend(["px", "py", "pz", "hx", "hy", "hz"]);
    }
    let mut t = Table::create(path, &header)?;
    for s in &r.samples {
        t.num(s.t);
        t.num(s.energy.kinetic);
        t.num(s.energy.elastic);
        t.num(s.energy.gravity);
        t.num(s.work);
        t.num(s.total());
        if momentum {
            let m = s.momentum.unwrap_or_default();
            for x in m.linear.into_iter().chain(m.angular) {
                t.num(x);
            }
        }
        t.end_row()?;
    }
    t.finish()
}

/// `orbital.csv`: `t,node,radial,along_track,cross_track`, every point's
/// position relative to the body's reference point `O` in the orbital axes of
/// `O` at that sample ([`body`] module docs): `C (X − R)`.
pub(super) fn write_orbital(r: &RunRecord, path: &Path) -> Result<(), OutputError> {
    let mut t = Table::create(path, &["t", "node", "radial", "along_track", "cross_track"])?;
    for s in &r.samples {
        let f = body::frame(s);
        for (p, name) in r.point_names.iter().enumerate() {
            t.num(s.t);
            t.text(name);
            for x in f.coords(body::point(s, p)) {
                t.num(x);
            }
            t.end_row()?;
        }
    }
    t.finish()
}

/// `body.csv`: the body's reference point, attitude and angular velocity
/// ([`body`] module docs for the conventions).
pub(super) fn write_body(r: &RunRecord, path: &Path) -> Result<(), OutputError> {
    let mut t = Table::create(
        path,
        &[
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
    )?;
    for (s, a) in r.samples.iter().zip(body::attitudes(r)) {
        let b = s.body.unwrap_or_default();
        t.num(s.t);
        for x in b.position.into_iter().chain(b.velocity) {
            t.num(x);
        }
        for x in a.quaternion {
            t.num(x);
        }
        for x in a.euler_deg.into_iter().chain(b.angular_velocity) {
            t.num(x);
        }
        for x in a.orbital_euler_deg {
            t.num(x);
        }
        t.end_row()?;
    }
    t.finish()
}

/// `libration.csv`: `t,tether,in_plane_deg,out_of_plane_deg,length_m`, the
/// angles of each tether's chord from the local vertical in the orbital frame
/// and the chord's length ([`body`] module docs).
pub(super) fn write_libration(r: &RunRecord, path: &Path) -> Result<(), OutputError> {
    let mut t = Table::create(
        path,
        &[
            "t",
            "tether",
            "in_plane_deg",
            "out_of_plane_deg",
            "length_m",
        ],
    )?;
    let librations = body::librations(r);
    for (i, s) in r.samples.iter().enumerate() {
        for l in &librations {
            t.num(s.t);
            t.text(&l.tether.name);
            for x in l.rows[i] {
                t.num(x);
            }
            t.end_row()?;
        }
    }
    t.finish()
}
