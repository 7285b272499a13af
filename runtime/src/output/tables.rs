//! The tidy (long) CSV tables: one row per sample and point / element.

use std::fmt::Write as _;
use std::path::Path;

use super::OutputError;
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
/// `total = kinetic + elastic + gravity − work` ([`crate::Sample::total`]).
pub(super) fn write_energy(r: &RunRecord, path: &Path) -> Result<(), OutputError> {
    let mut t = Table::create(
        path,
        &["t", "kinetic", "elastic", "gravity", "work", "total"],
    )?;
    for s in &r.samples {
        t.num(s.t);
        t.num(s.energy.kinetic);
        t.num(s.energy.elastic);
        t.num(s.energy.gravity);
        t.num(s.work);
        t.num(s.total());
        t.end_row()?;
    }
    t.finish()
}
