//! Fuzzed input: structure-aware random specs through `tros check` and a short
//! interpreted `tros run`.
//!
//! Specs are generated from the schema's types (point systems and rigid-body
//! systems) or taken from the bundled ones, then mutated: numbers at and past
//! their limits (NaN, ±inf, zero, negative, 1e308, 1e-308, subnormal, huge
//! integers), wrong types, empty and huge arrays, missing and unknown keys and
//! sections, duplicate names and tables, references to undefined points,
//! vectors of the other dimension, element counts 0 / 1 / 5000 (200 with a
//! body) / past the limit, solver and output settings at their extremes,
//! numbers at the far ends of what the spec accepts (valid specs with extreme
//! physics); and byte-level mutations of valid specs (truncation, bit flips,
//! inserted punctuation, deleted and repeated lines) for the parser.
//!
//! Each spec goes through `tros check`, and when that passes through
//! `tros run --interpret --t-end 1e-3 --max-steps 3000 --no-plots --quiet
//! --out <tmp>/work/out` (the end time sometimes 1e-4 or 1e-6, plots in 5 %
//! of the runs; a tether of thousands of elements is run for 1e-6 s with 200
//! steps, as its stiff elements need thousands of steps per millisecond).
//!
//! A case fails when the binary panics (exit code 101 or "panicked" on
//! stderr), dies by a signal, exceeds its time limit, exits with a code other
//! than 0 or 1 (or with 1 and no message), or leaves a half-written output:
//! after a run the `--out` folder is absent or holds a `summary.json` that
//! parses, and nothing else (no `*.tmp-*` / `*.old-*` folder) is beside it.
//! An error with a message is a fine outcome for a bad spec.
//!
//! Every case comes from its own 64-bit seed (case `i` of base seed `S` has
//! seed `S + i`), and a failure prints the seed, the spec and the stderr. One
//! case is reproduced, and a longer campaign run, by the ignored test:
//!
//! ```text
//! TROS_FUZZ_SEED=<seed> TROS_FUZZ_CASES=1 cargo test -p tros --test fuzz -- --ignored --nocapture
//! TROS_FUZZ_CASES=5000 cargo test --release -p tros --test fuzz -- --ignored --nocapture
//! ```
//!
//! (`TROS_FUZZ_JOBS` sets the number of parallel cases, `TROS_FUZZ_TIMEOUT`
//! the limit per command in seconds, `TROS_FUZZ_KEEP` a folder where the
//! failing specs are written.)

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The in-suite run: a fixed base seed and a bounded number of cases.
const SUITE_SEED: u64 = 0x7405_f022_0000_0000;
const SUITE_CASES: u64 = 1000;
/// Per command (check or run), in the suite and by default in a campaign.
const TIMEOUT_S: u64 = 20;

// ---------------------------------------------------------------------------
// Random numbers: SplitMix64.

#[derive(Clone)]
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(seed)
    }
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n` (`n > 0`).
    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    /// Log-uniform in `[lo, hi]` (both > 0).
    fn log_range(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + (hi.ln() - lo.ln()) * self.unit()).exp()
    }
    fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }
}

/// A number with few digits, so that specs stay readable.
fn round(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    format!("{x:.3e}").parse().unwrap_or(x)
}

// ---------------------------------------------------------------------------
// A TOML document: sections of key/value entries, rendered by hand so that
// any value (NaN, raw garbage, duplicate keys) can be written.

#[derive(Clone, Debug)]
enum V {
    Int(i64),
    Float(f64),
    Str(String),
    Bool(bool),
    Arr(Vec<V>),
    /// An inline table.
    Table(Vec<(String, V)>),
    /// Written as is (date-times, odd literals, garbage).
    Raw(String),
}

/// `[name]` (or `[[name]]` when `array`); the root keys when `name` is empty.
#[derive(Clone, Debug)]
struct Section {
    name: String,
    array: bool,
    entries: Vec<(String, V)>,
}

#[derive(Clone, Debug, Default)]
struct Doc {
    sections: Vec<Section>,
}

fn f(x: f64) -> V {
    V::Float(x)
}
fn s(x: impl AsRef<str>) -> V {
    V::Str(x.as_ref().to_string())
}
fn vf(xs: &[f64]) -> V {
    V::Arr(xs.iter().map(|&x| V::Float(round(x))).collect())
}
fn kv(k: &str, v: V) -> (String, V) {
    (k.to_string(), v)
}

impl Doc {
    fn table(&mut self, name: &str, entries: Vec<(String, V)>) {
        self.sections.push(Section {
            name: name.into(),
            array: false,
            entries,
        });
    }
    fn entry(&mut self, name: &str, entries: Vec<(String, V)>) {
        self.sections.push(Section {
            name: name.into(),
            array: true,
            entries,
        });
    }
    fn section_mut(&mut self, name: &str) -> Option<&mut Section> {
        self.sections
            .iter_mut()
            .find(|s| s.name == name && !s.array)
    }

    fn render(&self) -> String {
        let mut out = String::new();
        // Root keys must come before the first header.
        for sec in self.sections.iter().filter(|s| s.name.is_empty()) {
            for (k, v) in &sec.entries {
                let _ = writeln!(out, "{} = {}", key(k), value(v));
            }
        }
        for sec in self.sections.iter().filter(|s| !s.name.is_empty()) {
            let name = key(&sec.name);
            if sec.array {
                let _ = writeln!(out, "\n[[{name}]]");
            } else {
                let _ = writeln!(out, "\n[{name}]");
            }
            for (k, v) in &sec.entries {
                let _ = writeln!(out, "{} = {}", key(k), value(v));
            }
        }
        out
    }
}

fn key(k: &str) -> String {
    let bare = !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if bare {
        k.to_string()
    } else {
        quote(k)
    }
}

fn quote(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c if (c as u32) < 0x20 || c == '\u{7f}' => {
                let _ = write!(out, "\\u{:04X}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn value(v: &V) -> String {
    match v {
        V::Int(i) => i.to_string(),
        V::Float(x) if x.is_nan() => "nan".into(),
        V::Float(x) if x.is_infinite() => if *x > 0.0 { "inf" } else { "-inf" }.into(),
        // Debug keeps a '.' or an exponent, as TOML floats need.
        V::Float(x) => format!("{x:?}"),
        V::Str(s) => quote(s),
        V::Bool(b) => b.to_string(),
        V::Arr(items) => {
            let parts: Vec<String> = items.iter().map(value).collect();
            format!("[{}]", parts.join(", "))
        }
        V::Table(entries) => {
            if entries.is_empty() {
                return "{}".into();
            }
            let parts: Vec<String> = entries
                .iter()
                .map(|(k, v)| format!("{} = {}", key(k), value(v)))
                .collect();
            format!("{{ {} }}", parts.join(", "))
        }
        V::Raw(r) => r.clone(),
    }
}

/// A bundled spec as a document (its comments dropped).
fn from_toml(text: &str) -> Doc {
    fn conv(v: &toml::Value) -> V {
        match v {
            toml::Value::String(s) => V::Str(s.clone()),
            toml::Value::Integer(i) => V::Int(*i),
            toml::Value::Float(x) => V::Float(*x),
            toml::Value::Boolean(b) => V::Bool(*b),
            toml::Value::Datetime(d) => V::Raw(d.to_string()),
            toml::Value::Array(a) => V::Arr(a.iter().map(conv).collect()),
            toml::Value::Table(t) => {
                V::Table(t.iter().map(|(k, v)| (k.clone(), conv(v))).collect())
            }
        }
    }
    let root: toml::Table = toml::from_str(text).expect("a bundled spec parses");
    let order = [
        "model", "gravity", "body", "anchor", "node", "tether", "force", "initial", "solver",
        "output",
    ];
    let mut doc = Doc::default();
    let mut keys: Vec<&String> = root.keys().collect();
    keys.sort_by_key(|k| order.iter().position(|o| o == k).unwrap_or(order.len()));
    for k in keys {
        match &root[k] {
            toml::Value::Table(t) => {
                doc.table(k, t.iter().map(|(k, v)| (k.clone(), conv(v))).collect());
            }
            toml::Value::Array(a) if a.iter().all(|x| x.is_table()) && !a.is_empty() => {
                for x in a {
                    let t = x.as_table().expect("checked");
                    doc.entry(k, t.iter().map(|(k, v)| (k.clone(), conv(v))).collect());
                }
            }
            v => doc.table("", vec![(k.clone(), conv(v))]),
        }
    }
    doc
}

// ---------------------------------------------------------------------------
// Specs from the schema's types.

fn random_vec(rng: &mut Rng, dim: usize, scale: f64) -> Vec<f64> {
    (0..dim).map(|_| round(rng.range(-scale, scale))).collect()
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// Stiffness and mass of a tether, one of the two ways each.
fn tether_material(rng: &mut Rng, entries: &mut Vec<(String, V)>, soft: bool) {
    let area = round(rng.log_range(1e-6, 1e-3));
    let mut needs_area = false;
    if rng.chance(0.5) && !soft {
        entries.push(kv("young_modulus", f(round(rng.log_range(1e6, 2e11)))));
        needs_area = true;
    } else {
        let hi = if soft { 1e2 } else { 1e6 };
        entries.push(kv("axial_stiffness", f(round(rng.log_range(1.0, hi)))));
    }
    if rng.chance(0.5) {
        entries.push(kv("density", f(round(rng.log_range(100.0, 8000.0)))));
        needs_area = true;
    } else {
        entries.push(kv("mass_per_length", f(round(rng.log_range(1e-3, 10.0)))));
    }
    if needs_area {
        entries.push(kv("area", f(area)));
    }
    match rng.below(3) {
        0 => {}
        1 => entries.push(kv("law", s("bilateral"))),
        _ => entries.push(kv("law", s("tension-only"))),
    }
}

/// A "huge" element count that still runs quickly in a short run (the
/// interpreted body kernels are slower per element than the point ones).
fn huge_elements(body: bool) -> i64 {
    if body {
        200
    } else {
        5000
    }
}

fn element_count(rng: &mut Rng, body: bool) -> (i64, bool) {
    if rng.chance(0.03) {
        (huge_elements(body), true)
    } else {
        (*rng.pick(&[1, 1, 2, 3, 4, 6, 10, 22]), false)
    }
}

fn solver_section(rng: &mut Rng, doc: &mut Doc) {
    let mut e = Vec::new();
    if rng.chance(0.6) {
        e.push(kv("method", s(rng.pick(&["rkf45", "dopri5", "dop853"]))));
    }
    if rng.chance(0.3) {
        e.push(kv("error_norm", s(rng.pick(&["max", "rms"]))));
    }
    if rng.chance(0.3) {
        e.push(kv("kinks", s(rng.pick(&["locate", "step-across"]))));
    }
    e.push(kv("t_end", f(*rng.pick(&[0.01, 0.1, 1.0, 12.0]))));
    if rng.chance(0.6) {
        e.push(kv("atol", f(round(rng.log_range(1e-12, 1e-4)))));
    }
    if rng.chance(0.6) {
        e.push(kv("rtol", f(round(rng.log_range(1e-11, 1e-3)))));
    }
    if rng.chance(0.15) {
        e.push(kv("initial_step", f(round(rng.log_range(1e-9, 1e-3)))));
    }
    if rng.chance(0.1) {
        e.push(kv("min_step", f(round(rng.log_range(1e-16, 1e-10)))));
    }
    if rng.chance(0.1) {
        e.push(kv("max_step", f(round(rng.log_range(1e-4, 1.0)))));
    }
    // A bound on the work of a run (mutations may take it away).
    e.push(kv("max_steps", V::Int(*rng.pick(&[200, 1000, 3000]))));
    doc.table("solver", e);
}

fn output_section(rng: &mut Rng, doc: &mut Doc, t_end: f64) {
    if rng.chance(0.5) {
        return;
    }
    let mut e = Vec::new();
    if rng.chance(0.6) {
        e.push(kv(
            "interval",
            f(round(t_end / *rng.pick(&[10.0, 100.0, 1000.0]))),
        ));
    }
    if rng.chance(0.4) {
        let n = rng.below(6);
        let times: Vec<f64> = (0..n).map(|_| round(rng.range(0.0, t_end))).collect();
        e.push(kv("shape_times", vf(&times)));
    }
    if rng.chance(0.4) {
        e.push(kv("plots", V::Bool(rng.chance(0.5))));
    }
    doc.table("output", e);
}

fn t_end_of(doc: &Doc) -> f64 {
    doc.sections
        .iter()
        .find(|s| s.name == "solver")
        .and_then(|s| s.entries.iter().find(|(k, _)| k == "t_end"))
        .and_then(|(_, v)| match v {
            V::Float(x) => Some(*x),
            _ => None,
        })
        .unwrap_or(1.0)
}

/// Anchors, nodes, tethers and forces in 2D or 3D.
fn gen_points(rng: &mut Rng) -> Doc {
    let dim = if rng.chance(0.5) { 2 } else { 3 };
    let mut doc = Doc::default();
    doc.table(
        "model",
        vec![
            kv("name", V::Str(format!("fuzz-{}", rng.below(100)))),
            kv("dimensions", V::Int(dim as i64)),
        ],
    );
    match rng.below(5) {
        0 => {}
        1..=3 => {
            let mut g = vec![0.0; dim];
            g[dim - 1] = -9.8;
            doc.table("gravity", vec![kv("uniform", vf(&g))]);
        }
        _ => {
            let central = if rng.chance(0.5) {
                V::Table(vec![])
            } else {
                V::Table(vec![kv("mu", f(round(rng.log_range(1.0, 4e14))))])
            };
            doc.table("gravity", vec![kv("central", central)]);
        }
    }
    // Points: (name, position, is_node).
    let mut points: Vec<(String, Vec<f64>, bool)> = Vec::new();
    let n_anchors = rng.below(3);
    for i in 0..n_anchors {
        let p = random_vec(rng, dim, 10.0);
        doc.entry(
            "anchor",
            vec![kv("name", V::Str(format!("a{i}"))), kv("position", vf(&p))],
        );
        points.push((format!("a{i}"), p, false));
    }
    let n_nodes = 1 + rng.below(4);
    let mut node_names = Vec::new();
    for i in 0..n_nodes {
        let p = random_vec(rng, dim, 10.0);
        let name = format!("n{i}");
        let mut e = vec![kv("name", s(&name))];
        if rng.chance(0.85) {
            e.push(kv("mass", f(round(rng.log_range(0.1, 1000.0)))));
        }
        e.push(kv("position", vf(&p)));
        if rng.chance(0.4) {
            e.push(kv("velocity", vf(&random_vec(rng, dim, 2.0))));
        }
        if rng.chance(0.2) {
            let c = match rng.below(3) {
                0 => s("fixed"),
                1 => V::Table(vec![kv("line", vf(&random_vec(rng, dim, 1.0)))]),
                _ => V::Table(vec![kv("plane", vf(&random_vec(rng, 3, 1.0)))]),
            };
            e.push(kv("constraint", c));
        }
        doc.entry("node", e);
        points.push((name.clone(), p, true));
        node_names.push(name);
    }
    let n_tethers = if points.len() >= 2 { rng.below(4) } else { 0 };
    for i in 0..n_tethers {
        let a = rng.below(points.len());
        let b = (a + 1 + rng.below(points.len() - 1)) % points.len();
        let d = distance(&points[a].1, &points[b].1);
        let (elements, huge) = element_count(rng, false);
        let mut e = vec![
            kv("name", V::Str(format!("t{i}"))),
            kv("from", s(&points[a].0)),
            kv("to", s(&points[b].0)),
            kv("elements", V::Int(elements)),
            kv(
                "rest_length",
                f(round(if d > 0.0 {
                    d * rng.range(0.8, 1.3)
                } else {
                    1.0
                })),
            ),
        ];
        tether_material(rng, &mut e, huge);
        doc.entry("tether", e);
    }
    for _ in 0..rng.below(3) {
        let node = rng.pick(&node_names).clone();
        doc.entry(
            "force",
            vec![
                kv("node", s(&node)),
                kv("value", vf(&random_vec(rng, dim, 100.0))),
            ],
        );
    }
    match rng.below(6) {
        0 => doc.table("initial", vec![kv("state", s("as-given"))]),
        1 => {
            let held: Vec<V> = node_names
                .iter()
                .filter(|_| rng.chance(0.5))
                .map(s)
                .collect();
            let mut e = vec![kv("state", s("static"))];
            if !held.is_empty() || rng.chance(0.5) {
                e.push(kv("held", V::Arr(held)));
            }
            doc.table("initial", e);
        }
        _ => {}
    }
    solver_section(rng, &mut doc);
    let t_end = t_end_of(&doc);
    output_section(rng, &mut doc, t_end);
    doc
}

/// A rigid body with attachments, nodes relative to it and tethers.
fn gen_body(rng: &mut Rng) -> Doc {
    let mut doc = Doc::default();
    let mut model = vec![
        kv("name", V::Str(format!("fuzz-body-{}", rng.below(100)))),
        kv("dimensions", V::Int(3)),
    ];
    if rng.chance(0.6) {
        model.push(kv("formulation", s(rng.pick(&["body-frame", "inertial"]))));
    }
    doc.table("model", model);
    let central = rng.chance(0.8);
    if central {
        let mut c = Vec::new();
        if rng.chance(0.3) {
            c.push(kv("mu", f(round(rng.log_range(1e10, 1e15)))));
        }
        if rng.chance(0.3) {
            c.push(kv("field", s(rng.pick(&["exact", "linearised"]))));
        }
        doc.table("gravity", vec![kv("central", V::Table(c))]);
    } else if rng.chance(0.5) {
        doc.table("gravity", vec![kv("uniform", vf(&[0.0, 0.0, -9.8]))]);
    }
    let mut b = vec![
        kv("name", s("sat")),
        kv("mass", f(round(rng.log_range(10.0, 1e4)))),
    ];
    if rng.chance(0.7) {
        let a = rng.range(100.0, 500.0);
        let bb = rng.range(100.0, 500.0);
        let c = rng.range((a - bb).abs() + 1.0, a + bb - 1.0);
        b.push(kv("principal_moments", vf(&[a, bb, c])));
    } else {
        let d = [
            rng.range(300.0, 600.0),
            rng.range(300.0, 600.0),
            rng.range(300.0, 600.0),
        ];
        let o = round(rng.range(-20.0, 20.0));
        b.push(kv(
            "inertia",
            V::Arr(vec![
                vf(&[d[0], o, 0.0]),
                vf(&[o, d[1], 0.0]),
                vf(&[0.0, 0.0, d[2]]),
            ]),
        ));
    }
    if rng.chance(0.3) {
        b.push(kv("centre_of_mass", vf(&random_vec(rng, 3, 0.5))));
    }
    let mut attachments = vec![kv("boom", vf(&[-2.0, 0.0, 0.0]))];
    if rng.chance(0.3) {
        attachments.push(kv("tip", vf(&random_vec(rng, 3, 3.0))));
    }
    b.push(kv("attachments", V::Table(attachments.clone())));
    if rng.chance(0.5) {
        b.push(kv("attitude", s(rng.pick(&["euler-angles", "quaternion"]))));
    }
    match rng.below(3) {
        0 => b.push(kv("euler_angles_deg", vf(&random_vec(rng, 3, 60.0)))),
        1 => {
            let q: Vec<f64> = (0..4).map(|_| rng.range(-1.0, 1.0)).collect();
            let n = q.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-3);
            b.push(kv(
                "quaternion",
                V::Arr(q.iter().map(|x| V::Float(x / n)).collect()),
            ));
        }
        _ => {}
    }
    if rng.chance(0.5) && central {
        b.push(kv("attitude_relative_to", s("orbital")));
    }
    if central && rng.chance(0.8) {
        let mut o = vec![kv("altitude", f(round(rng.log_range(2e5, 2e6))))];
        if rng.chance(0.5) {
            o.push(kv("inclination_deg", f(round(rng.range(-90.0, 90.0)))));
        }
        if rng.chance(0.3) {
            o.push(kv("eccentricity", f(round(rng.range(0.0, 0.3)))));
        }
        b.push(kv("orbit", V::Table(o)));
    } else {
        b.push(kv("position", vf(&[7e6, 0.0, 0.0])));
        b.push(kv("velocity", vf(&[0.0, 7.5e3, 0.0])));
    }
    match rng.below(3) {
        0 if central => b.push(kv("angular_velocity", s("orbital"))),
        1 => b.push(kv("angular_velocity", vf(&random_vec(rng, 3, 1e-3)))),
        _ => {}
    }
    doc.entry("body", b);
    let n_nodes = 1 + rng.below(2);
    for i in 0..n_nodes {
        let len = round(rng.log_range(5.0, 1000.0));
        let position = [-len - 2.0, round(rng.range(-0.1, 0.1) * len), 0.0];
        let mut e = vec![
            kv("name", V::Str(format!("p{i}"))),
            kv("mass", f(round(rng.log_range(1.0, 100.0)))),
        ];
        if rng.chance(0.85) {
            e.push(kv("relative_to", s("sat")));
            let axes = if central {
                rng.pick(&["orbital", "body", "inertial"])
            } else {
                rng.pick(&["body", "inertial"])
            };
            e.push(kv("axes", s(axes)));
        }
        e.push(kv("position", vf(&position)));
        if rng.chance(0.5) {
            e.push(kv("velocity", vf(&[0.0, 0.0, 0.0])));
        }
        doc.entry("node", e);
        let (elements, huge) = element_count(rng, true);
        let from = if i == 0 || rng.chance(0.5) {
            "sat.boom".to_string()
        } else {
            format!("p{}", i - 1)
        };
        let mut t = vec![
            kv("name", V::Str(format!("tether{i}"))),
            kv("from", V::Str(from)),
            kv("to", V::Str(format!("p{i}"))),
            kv("elements", V::Int(elements)),
            kv("rest_length", f(len)),
        ];
        tether_material(rng, &mut t, huge);
        doc.entry("tether", t);
    }
    if central && rng.chance(0.3) {
        doc.table("initial", vec![kv("state", s("relative-equilibrium"))]);
    }
    solver_section(rng, &mut doc);
    let t_end = t_end_of(&doc);
    output_section(rng, &mut doc, t_end);
    doc
}

// ---------------------------------------------------------------------------
// Structure-aware mutations.

/// Where a value is: the section, its entry, then indices into arrays and
/// inline tables.
#[derive(Clone, Debug)]
struct Loc {
    section: usize,
    steps: Vec<usize>,
}

fn locations(doc: &Doc) -> Vec<Loc> {
    fn walk(v: &V, loc: &Loc, out: &mut Vec<Loc>) {
        out.push(loc.clone());
        match v {
            V::Arr(items) => {
                for (i, x) in items.iter().enumerate().take(64) {
                    let mut l = loc.clone();
                    l.steps.push(i);
                    walk(x, &l, out);
                }
            }
            V::Table(entries) => {
                for (i, (_, x)) in entries.iter().enumerate() {
                    let mut l = loc.clone();
                    l.steps.push(i);
                    walk(x, &l, out);
                }
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    for (si, sec) in doc.sections.iter().enumerate() {
        for (ei, (_, v)) in sec.entries.iter().enumerate() {
            walk(
                v,
                &Loc {
                    section: si,
                    steps: vec![ei],
                },
                &mut out,
            );
        }
    }
    out
}

fn at<'a>(doc: &'a Doc, loc: &Loc) -> &'a V {
    let mut v = &doc.sections[loc.section].entries[loc.steps[0]].1;
    for &i in &loc.steps[1..] {
        v = match v {
            V::Arr(items) => &items[i],
            V::Table(entries) => &entries[i].1,
            _ => unreachable!("a location inside a scalar"),
        };
    }
    v
}

fn at_mut<'a>(doc: &'a mut Doc, loc: &Loc) -> &'a mut V {
    let mut v = &mut doc.sections[loc.section].entries[loc.steps[0]].1;
    for &i in &loc.steps[1..] {
        v = match v {
            V::Arr(items) => &mut items[i],
            V::Table(entries) => &mut entries[i].1,
            _ => unreachable!("a location inside a scalar"),
        };
    }
    v
}

/// The key a location's value is under (the innermost table key).
fn key_at(doc: &Doc, loc: &Loc) -> String {
    let mut k = doc.sections[loc.section].entries[loc.steps[0]].0.clone();
    let mut v = &doc.sections[loc.section].entries[loc.steps[0]].1;
    for &i in &loc.steps[1..] {
        v = match v {
            V::Arr(items) => &items[i],
            V::Table(entries) => {
                k = entries[i].0.clone();
                &entries[i].1
            }
            _ => unreachable!("a location inside a scalar"),
        };
    }
    k
}

fn remove_at(doc: &mut Doc, loc: &Loc) {
    if loc.steps.len() == 1 {
        doc.sections[loc.section].entries.remove(loc.steps[0]);
        return;
    }
    let parent = Loc {
        section: loc.section,
        steps: loc.steps[..loc.steps.len() - 1].to_vec(),
    };
    let last = loc.steps[loc.steps.len() - 1];
    match at_mut(doc, &parent) {
        V::Arr(items) => {
            items.remove(last);
        }
        V::Table(entries) => {
            entries.remove(last);
        }
        _ => {}
    }
}

const EXTREMES: &[f64] = &[
    0.0,
    -0.0,
    -1.0,
    1.0,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e308,
    -1e308,
    f64::MAX,
    1e-308,
    -1e-308,
    f64::MIN_POSITIVE,
    5e-324,
    1e-300,
    1e300,
    1e-200,
    1e200,
    1e-15,
    1e15,
    1e-100,
    1e100,
    // At and past the spec's limits on magnitudes.
    1e50,
    -1e50,
    1.000_000_1e50,
    1e-50,
    9.999_999e-51,
    1e49,
    1e-49,
];

const INTEGERS: &[i64] = &[
    0,
    1,
    -1,
    2,
    3,
    4,
    1_000_001,
    i64::MAX,
    i64::MIN,
    9_007_199_254_740_993,
];

fn extreme_number(rng: &mut Rng, orig: &V) -> V {
    let base = match orig {
        V::Float(x) => Some(*x),
        V::Int(i) => Some(*i as f64),
        _ => None,
    };
    match rng.below(10) {
        0..=4 => f(*rng.pick(EXTREMES)),
        5 | 6 => V::Int(*rng.pick(INTEGERS)),
        7 => {
            // The original scaled by a power of ten.
            let k = rng.below(617) as i32 - 308;
            f(base.unwrap_or(1.0) * 10f64.powi(k))
        }
        8 => f(-base.unwrap_or(1.0)),
        _ => V::Raw(
            rng.pick(&[
                "+inf",
                "-nan",
                "+nan",
                "1e400",
                "-1e400",
                "1e-400",
                "9223372036854775808",
                "-9223372036854775809",
                "0x7fffffffffffffff",
                "0o777",
                "0b1010",
                "1_000",
                "1.",
                ".5",
                "00",
                "0e0",
                "6.02e23",
            ])
            .to_string(),
        ),
    }
}

fn wrong_type(rng: &mut Rng, orig: &V) -> V {
    match rng.below(14) {
        0 => s("oops"),
        1 => s(""),
        2 => V::Bool(rng.chance(0.5)),
        3 => V::Arr(vec![]),
        4 => V::Table(vec![]),
        5 => V::Raw("1979-05-27T07:32:00Z".into()),
        6 => V::Raw(
            rng.pick(&["07:32:00", "1979-05-27", "1979-05-27T07:32:00"])
                .to_string(),
        ),
        7 => V::Arr(vec![s("a"), s("b")]),
        8 => V::Arr(vec![V::Arr(vec![f(1.0)]), V::Arr(vec![])]),
        9 => V::Table(vec![kv("x", f(1.0)), kv("line", vf(&[1.0, 0.0]))]),
        10 => match orig {
            // The number as the other numeric type.
            V::Int(i) => f(*i as f64 + if rng.chance(0.5) { 0.0 } else { 0.5 }),
            V::Float(x) if x.is_finite() && x.abs() < 1e15 => V::Int(*x as i64),
            _ => V::Int(1),
        },
        11 => V::Arr(vec![orig.clone()]),
        12 => match orig {
            V::Arr(items) if !items.is_empty() => items[0].clone(),
            V::Str(x) => V::Str(x.to_uppercase()),
            _ => s("fixed"),
        },
        _ => s("x".repeat(1 + rng.below(5000))),
    }
}

fn unknown_name(rng: &mut Rng) -> String {
    rng.pick(&[
        "ghost",
        "Pin",
        "",
        " pin",
        "pin ",
        "a.b",
        "sat",
        "sat.boom",
        "sat.nope",
        "nope.boom",
        "sat.",
        ".boom",
        "sat.boom.x",
        "x y",
        "é",
        "1abc",
        "-",
        "a",
        "cable",
        "cable[1]",
        "cable#1",
        "payload",
        "pin",
        "n0",
        "a0",
        "t0",
        "p0",
        "\u{0}",
        "tether",
    ])
    .to_string()
}

fn any_value(rng: &mut Rng, orig: &V) -> V {
    match rng.below(3) {
        0 => extreme_number(rng, orig),
        1 => wrong_type(rng, orig),
        _ => s(unknown_name(rng)),
    }
}

fn is_number(v: &V) -> bool {
    matches!(v, V::Int(_) | V::Float(_))
}

/// Every name declared, and a few references built from them.
fn names(doc: &Doc) -> Vec<String> {
    let mut out = Vec::new();
    for sec in &doc.sections {
        for (k, v) in &sec.entries {
            if let (true, V::Str(n)) = (k == "name", v) {
                out.push(n.clone());
                if sec.name == "body" {
                    out.push(format!("{n}.boom"));
                }
            }
        }
    }
    out
}

const REF_KEYS: &[&str] = &["from", "to", "node", "relative_to", "held"];
const SOLVER_KEYS: &[&str] = &[
    "method",
    "error_norm",
    "kinks",
    "t_end",
    "atol",
    "rtol",
    "initial_step",
    "min_step",
    "max_step",
    "max_steps",
];

/// Top-level entries whose key is in `keys`: (section, entry).
fn entries_with(doc: &Doc, keys: &[&str]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for (si, sec) in doc.sections.iter().enumerate() {
        for (ei, (k, _)) in sec.entries.iter().enumerate() {
            if keys.contains(&k.as_str()) {
                out.push((si, ei));
            }
        }
    }
    out
}

fn set(doc: &mut Doc, section: &str, key: &str, v: V) {
    if doc.section_mut(section).is_none() {
        doc.table(section, vec![]);
    }
    let sec = doc.section_mut(section).expect("just added");
    match sec.entries.iter_mut().find(|(k, _)| k == key) {
        Some(e) => e.1 = v,
        None => sec.entries.push(kv(key, v)),
    }
}

/// A random `[[kind]]` entry with random keys of that kind (and others).
fn random_entry(rng: &mut Rng, doc: &Doc) -> (String, Vec<(String, V)>) {
    let kinds = ["anchor", "node", "tether", "force", "body"];
    let kind = rng.pick(&kinds).to_string();
    let names = names(doc);
    let name_ref = |rng: &mut Rng| {
        if !names.is_empty() && rng.chance(0.7) {
            rng.pick(&names).clone()
        } else {
            unknown_name(rng)
        }
    };
    let dim = if rng.chance(0.5) { 2 } else { 3 };
    let mut e = vec![kv("name", V::Str(format!("extra{}", rng.below(3))))];
    match kind.as_str() {
        "anchor" => e.push(kv("position", vf(&random_vec(rng, dim, 5.0)))),
        "node" => {
            e.push(kv("mass", f(1.0)));
            e.push(kv("position", vf(&random_vec(rng, dim, 5.0))));
        }
        "tether" => {
            e.push(kv("from", V::Str(name_ref(rng))));
            e.push(kv("to", V::Str(name_ref(rng))));
            let huge = huge_elements(doc.sections.iter().any(|s| s.name == "body"));
            e.push(kv("elements", V::Int(*rng.pick(&[0, 1, 2, huge]))));
            e.push(kv("rest_length", f(round(rng.log_range(0.1, 100.0)))));
            tether_material(rng, &mut e, true);
        }
        "force" => {
            e = vec![
                kv("node", V::Str(name_ref(rng))),
                kv("value", vf(&random_vec(rng, dim, 10.0))),
            ];
        }
        _ => {
            e.push(kv("mass", f(100.0)));
            e.push(kv("principal_moments", vf(&[1.0, 1.0, 1.0])));
            e.push(kv("position", vf(&[7e6, 0.0, 0.0])));
        }
    }
    // Some keys removed, some changed.
    for _ in 0..rng.below(3) {
        if !e.is_empty() {
            let i = rng.below(e.len());
            if rng.chance(0.5) {
                e.remove(i);
            } else {
                e[i].1 = any_value(rng, &e[i].1);
            }
        }
    }
    (kind, e)
}

/// A number set to the far ends of what the spec accepts (magnitudes from
/// 1e-50 to 1e50, its sign kept), or scaled by a power of ten: mostly
/// valid specs with extreme physics, for the run.
fn within_limits(rng: &mut Rng, doc: &mut Doc, log: &mut Vec<String>) {
    let locs = locations(doc);
    let numbers: Vec<&Loc> = locs.iter().filter(|l| is_number(at(doc, l))).collect();
    if numbers.is_empty() {
        return;
    }
    let l = (*rng.pick(&numbers)).clone();
    let orig = match at(doc, &l) {
        V::Float(x) => *x,
        V::Int(i) => *i as f64,
        _ => 1.0,
    };
    let sign = if orig < 0.0 { -1.0 } else { 1.0 };
    let x = match rng.below(4) {
        0 => sign * *rng.pick(&[1e50, 1e-50, 1e49, 1e-49, 0.0]),
        1 => sign * 10f64.powf(round(rng.range(-50.0, 50.0))),
        _ => round(orig * 10f64.powi(rng.below(41) as i32 - 20)),
    };
    let v = f(x);
    log.push(format!("{} = {}", key_at(doc, &l), value(&v)));
    *at_mut(doc, &l) = v;
}

fn mutate(rng: &mut Rng, doc: &mut Doc, log: &mut Vec<String>) {
    let locs = locations(doc);
    let numbers: Vec<&Loc> = locs.iter().filter(|l| is_number(at(doc, l))).collect();
    match rng.below(25) {
        // A number at the far ends of what the spec accepts.
        22..=24 if !numbers.is_empty() => within_limits(rng, doc, log),
        // A number at or past its limits.
        0..=3 if !numbers.is_empty() => {
            let l = (*rng.pick(&numbers)).clone();
            let orig = at_mut(doc, &l).clone();
            let v = extreme_number(rng, &orig);
            log.push(format!("{} = {}", key_at(doc, &l), value(&v)));
            *at_mut(doc, &l) = v;
        }
        // Any value replaced.
        4 | 5 if !locs.is_empty() => {
            let l = rng.pick(&locs).clone();
            let orig = at_mut(doc, &l).clone();
            let v = any_value(rng, &orig);
            log.push(format!("{} = {}", key_at(doc, &l), value(&v)));
            *at_mut(doc, &l) = v;
        }
        // A key or an array item removed.
        6 if !locs.is_empty() => {
            let l = rng.pick(&locs).clone();
            log.push(format!("removed {}", key_at(doc, &l)));
            remove_at(doc, &l);
        }
        // An unknown key.
        7 if !doc.sections.is_empty() => {
            let si = rng.below(doc.sections.len());
            let k = rng
                .pick(&["colour", "Name", "name ", "mass2", "elements", "", "x.y"])
                .to_string();
            log.push(format!("[{}] {k:?} added", doc.sections[si].name));
            doc.sections[si].entries.push(kv(&k, f(1.0)));
        }
        // A section removed, duplicated, renamed or turned into the other kind.
        8 if !doc.sections.is_empty() => {
            let si = rng.below(doc.sections.len());
            match rng.below(4) {
                0 => {
                    log.push(format!("section {} removed", doc.sections[si].name));
                    doc.sections.remove(si);
                }
                1 => {
                    log.push(format!("section {} duplicated", doc.sections[si].name));
                    let copy = doc.sections[si].clone();
                    doc.sections.insert(si + 1, copy);
                }
                2 => {
                    let to = rng
                        .pick(&[
                            "modle", "bodies", "nodes", "anchor", "node", "tether", "force",
                            "initial", "solver", "output", "gravity", "model", "body",
                        ])
                        .to_string();
                    log.push(format!("section {} renamed {to}", doc.sections[si].name));
                    doc.sections[si].name = to;
                }
                _ => {
                    log.push(format!("section {} array toggled", doc.sections[si].name));
                    doc.sections[si].array = !doc.sections[si].array;
                }
            }
        }
        // An entry duplicated (duplicate names), maybe with its name changed.
        9 if doc.sections.iter().any(|s| s.array) => {
            let arrays: Vec<usize> = (0..doc.sections.len())
                .filter(|&i| doc.sections[i].array)
                .collect();
            let si = *rng.pick(&arrays);
            let mut copy = doc.sections[si].clone();
            if rng.chance(0.3) {
                for (k, v) in &mut copy.entries {
                    if k == "name" {
                        *v = V::Str(unknown_name(rng));
                    }
                }
            }
            log.push(format!("[[{}]] duplicated", copy.name));
            doc.sections.push(copy);
        }
        // A reference to another, an undefined or an odd point.
        10 | 11 => {
            let refs = entries_with(doc, REF_KEYS);
            if refs.is_empty() {
                return;
            }
            let (si, ei) = *rng.pick(&refs);
            let names = names(doc);
            let target = if !names.is_empty() && rng.chance(0.5) {
                rng.pick(&names).clone()
            } else {
                unknown_name(rng)
            };
            let v = if doc.sections[si].entries[ei].0 == "held" {
                V::Arr(vec![V::Str(target.clone()), V::Str(target)])
            } else {
                V::Str(target)
            };
            log.push(format!(
                "{} = {}",
                doc.sections[si].entries[ei].0,
                value(&v)
            ));
            doc.sections[si].entries[ei].1 = v;
        }
        // A vector shortened, lengthened, emptied or made huge.
        12 => {
            let arrays: Vec<&Loc> = locs
                .iter()
                .filter(|l| matches!(at(doc, l), V::Arr(_)))
                .collect();
            if arrays.is_empty() {
                return;
            }
            let l = (*rng.pick(&arrays)).clone();
            let k = key_at(doc, &l);
            let V::Arr(items) = at_mut(doc, &l) else {
                return;
            };
            match rng.below(5) {
                0 => {
                    items.pop();
                    log.push(format!("{k} shortened"));
                }
                1 => {
                    items.push(f(1.0));
                    log.push(format!("{k} lengthened"));
                }
                2 => {
                    items.clear();
                    log.push(format!("{k} emptied"));
                }
                3 => {
                    let n = *rng.pick(&[100, 10_000, 100_000]);
                    *items = (0..n).map(|i| f(i as f64 * 1e-6)).collect();
                    log.push(format!("{k} with {n} items"));
                }
                _ => {
                    items.insert(0, V::Arr(vec![f(0.0)]));
                    log.push(format!("{k} nested"));
                }
            }
        }
        // The other dimension (or none).
        13 => {
            let v = match rng.below(4) {
                0 => V::Int(2),
                1 => V::Int(3),
                2 => V::Int(*rng.pick(&[0, 1, 4, -3])),
                _ => f(3.0),
            };
            log.push(format!("dimensions = {}", value(&v)));
            set(doc, "model", "dimensions", v);
        }
        // Element counts.
        14 => {
            let tethers: Vec<usize> = (0..doc.sections.len())
                .filter(|&i| doc.sections[i].name == "tether")
                .collect();
            if tethers.is_empty() {
                return;
            }
            let si = *rng.pick(&tethers);
            let huge = huge_elements(doc.sections.iter().any(|s| s.name == "body"));
            let v = match rng.below(8) {
                0 => V::Int(0),
                1 | 2 => V::Int(1),
                3 | 4 => V::Int(huge),
                5 => V::Int(*rng.pick(&[-1, 1_000_001, i64::MAX, i64::MIN])),
                6 => f(*rng.pick(&[2.0, 2.5, 1e6, f64::NAN])),
                _ => V::Int(2),
            };
            log.push(format!("elements = {}", value(&v)));
            let sec = &mut doc.sections[si];
            match sec.entries.iter_mut().find(|(k, _)| k == "elements") {
                Some(e) => e.1 = v,
                None => sec.entries.push(kv("elements", v)),
            }
        }
        // Solver settings at their extremes.
        15 | 16 => {
            let k = *rng.pick(SOLVER_KEYS);
            let v = match k {
                "method" | "error_norm" | "kinks" => any_value(rng, &s("x")),
                "max_steps" => V::Int(*rng.pick(&[0, 1, 2, 10, -1, 100_000_000, i64::MAX])),
                _ => {
                    if rng.chance(0.8) {
                        f(*rng.pick(EXTREMES))
                    } else {
                        any_value(rng, &f(1.0))
                    }
                }
            };
            log.push(format!("solver.{k} = {}", value(&v)));
            set(doc, "solver", k, v);
        }
        // Output settings at their extremes.
        17 => {
            let (k, v) = match rng.below(3) {
                0 => ("interval", f(*rng.pick(EXTREMES))),
                1 => (
                    "shape_times",
                    V::Arr((0..rng.below(4)).map(|_| f(*rng.pick(EXTREMES))).collect()),
                ),
                _ => ("plots", any_value(rng, &V::Bool(true))),
            };
            log.push(format!("output.{k} = {}", value(&v)));
            set(doc, "output", k, v);
        }
        // Node constraints and initial states, valid and not.
        18 => {
            let nodes: Vec<usize> = (0..doc.sections.len())
                .filter(|&i| doc.sections[i].name == "node")
                .collect();
            if nodes.is_empty() {
                return;
            }
            let si = *rng.pick(&nodes);
            let v = match rng.below(8) {
                0 => s("fixed"),
                1 => s("free"),
                2 => V::Table(vec![kv("line", vf(&[0.0, 0.0]))]),
                3 => V::Table(vec![kv("line", vf(&[1.0, 0.0, 0.0]))]),
                4 => V::Table(vec![kv("plane", vf(&[0.0, 0.0, 1.0]))]),
                5 => V::Table(vec![
                    kv("line", vf(&[1.0, 0.0])),
                    kv("plane", vf(&[0.0, 0.0, 1.0])),
                ]),
                6 => V::Table(vec![]),
                _ => V::Table(vec![kv("line", vf(&[1e-320, 0.0, 0.0]))]),
            };
            log.push(format!("constraint = {}", value(&v)));
            let sec = &mut doc.sections[si];
            sec.entries.retain(|(k, _)| k != "constraint");
            sec.entries.push(kv("constraint", v));
        }
        19 => {
            let state = rng
                .pick(&["as-given", "static", "relative-equilibrium", "moving"])
                .to_string();
            log.push(format!("initial.state = {state}"));
            set(doc, "initial", "state", V::Str(state));
            if rng.chance(0.4) {
                let names = names(doc);
                let held: Vec<V> = names
                    .iter()
                    .filter(|_| rng.chance(0.5))
                    .map(|n| V::Str(n.clone()))
                    .collect();
                set(doc, "initial", "held", V::Arr(held));
            }
        }
        // A random extra entry.
        20 => {
            let (kind, e) = random_entry(rng, doc);
            log.push(format!("[[{kind}]] added"));
            doc.entry(&kind, e);
        }
        // A key moved to another section (or to the root).
        _ => {
            if doc.sections.len() < 2 {
                return;
            }
            let a = rng.below(doc.sections.len());
            if doc.sections[a].entries.is_empty() {
                return;
            }
            let ei = rng.below(doc.sections[a].entries.len());
            let e = doc.sections[a].entries.remove(ei);
            let b = rng.below(doc.sections.len());
            log.push(format!("{} moved to [{}]", e.0, doc.sections[b].name));
            if rng.chance(0.2) {
                doc.table("", vec![e]);
            } else {
                doc.sections[b].entries.push(e);
            }
        }
    }
}

// ---------------------------------------------------------------------------
// Byte-level mutations.

fn mutate_bytes(rng: &mut Rng, bytes: &mut Vec<u8>, log: &mut Vec<String>) {
    if bytes.is_empty() {
        bytes.push(b'[');
        return;
    }
    let n = bytes.len();
    match rng.below(7) {
        0 => {
            let at = rng.below(n);
            bytes.truncate(at);
            log.push(format!("truncated at byte {at}"));
        }
        1 => {
            for _ in 0..1 + rng.below(8) {
                let at = rng.below(n);
                bytes[at] ^= 1 << rng.below(8);
            }
            log.push("bit flips".into());
        }
        2 => {
            const BITS: &[&[u8]] = &[
                b"[",
                b"]",
                b"[[",
                b"]]",
                b"\"",
                b"'",
                b"'''",
                b"\"\"\"",
                b"=",
                b"\n",
                b"{",
                b"}",
                b",",
                b"#",
                b"\\",
                b"\0",
                b"\xff",
                b"\xc3",
                b".",
                b"-",
                b"e",
                b"nan",
                b"inf",
                b"\r",
                b"\t",
                b" = [",
                b"\xe2\x80\x8b",
            ];
            for _ in 0..1 + rng.below(4) {
                let at = rng.below(bytes.len() + 1);
                let bit = *rng.pick(BITS);
                bytes.splice(at..at, bit.iter().copied());
            }
            log.push("punctuation inserted".into());
        }
        3 => {
            let a = rng.below(n);
            let len = 1 + rng.below(64.min(n - a));
            bytes.drain(a..a + len);
            log.push(format!("{len} bytes deleted at {a}"));
        }
        4 | 5 => {
            let mut lines: Vec<Vec<u8>> =
                bytes.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect();
            let i = rng.below(lines.len());
            match rng.below(3) {
                0 => {
                    let l = lines[i].clone();
                    lines.insert(i, l);
                    log.push(format!("line {} repeated", i + 1));
                }
                1 => {
                    lines.remove(i);
                    log.push(format!("line {} deleted", i + 1));
                }
                _ => {
                    let j = rng.below(lines.len());
                    lines.swap(i, j);
                    log.push(format!("lines {} and {} swapped", i + 1, j + 1));
                }
            }
            *bytes = lines.join(&b'\n');
        }
        _ => {
            let at = rng.below(n);
            bytes[at] = rng.next_u64() as u8;
            log.push(format!("byte {at} replaced"));
        }
    }
}

// ---------------------------------------------------------------------------
// Cases.

struct Case {
    seed: u64,
    spec: Vec<u8>,
    /// What was done to the spec, for the report.
    how: String,
    t_end: &'static str,
    plots: bool,
    max_steps: &'static str,
}

fn bundled_specs() -> Vec<(String, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../model-spec/models");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("a directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let name = p.file_stem().unwrap_or_default().to_string_lossy().into();
            (name, std::fs::read_to_string(&p).expect("a bundled spec"))
        })
        .collect()
}

/// The step budget of a run (`--max-steps`; a spec's own may be 1e8).
const MAX_STEPS: &str = "3000";
/// The step budget and end time of a run with a long tether: stiff
/// elements by the thousand need thousands of steps per millisecond, each
/// locating kinks in every element.
const LONG_TETHER_MAX_STEPS: &str = "200";
const LONG_TETHER_T_END: &str = "1e-6";

/// Whether a spec has a long tether (thousands of elements, or hundreds on
/// a body system, whose interpreted kernels are slower per element).
fn long_tether(doc: &Doc) -> bool {
    let most = doc
        .sections
        .iter()
        .flat_map(|s| &s.entries)
        .filter_map(|(k, v)| match (k.as_str(), v) {
            ("elements", V::Int(n)) => Some(*n),
            _ => None,
        })
        .max()
        .unwrap_or(0);
    let body = doc.sections.iter().any(|s| s.name == "body");
    most >= 1000 || (body && most >= huge_elements(true))
}

fn make_case(seed: u64, bundled: &[(String, String)]) -> Case {
    let mut rng = Rng::new(seed);
    let mut log = Vec::new();
    let mut doc = match rng.below(10) {
        0..=3 => {
            let (name, text) = rng.pick(bundled);
            log.push(format!("bundled {name}"));
            from_toml(text)
        }
        4..=7 => {
            log.push("generated points".into());
            gen_points(&mut rng)
        }
        _ => {
            log.push("generated body".into());
            gen_body(&mut rng)
        }
    };
    let spec = match rng.below(10) {
        0 => doc.render().into_bytes(),
        1..=5 => {
            for _ in 0..*rng.pick(&[1, 1, 1, 2, 2, 3, 5]) {
                mutate(&mut rng, &mut doc, &mut log);
            }
            doc.render().into_bytes()
        }
        6 | 7 => {
            for _ in 0..*rng.pick(&[1, 1, 2, 3]) {
                within_limits(&mut rng, &mut doc, &mut log);
            }
            doc.render().into_bytes()
        }
        _ => {
            if rng.chance(0.3) {
                mutate(&mut rng, &mut doc, &mut log);
            }
            let mut bytes = doc.render().into_bytes();
            for _ in 0..*rng.pick(&[1, 1, 2, 4]) {
                mutate_bytes(&mut rng, &mut bytes, &mut log);
            }
            bytes
        }
    };
    let t_end = *rng.pick(&["1e-3", "1e-3", "1e-3", "1e-4", "1e-6"]);
    let long = long_tether(&doc);
    Case {
        seed,
        spec,
        how: log.join("; "),
        t_end: if long { LONG_TETHER_T_END } else { t_end },
        max_steps: if long {
            LONG_TETHER_MAX_STEPS
        } else {
            MAX_STEPS
        },
        plots: rng.chance(0.05),
    }
}

// ---------------------------------------------------------------------------
// Running a case.

struct Exec {
    code: Option<i32>,
    timed_out: bool,
    stderr: String,
    elapsed: Duration,
}

fn exec(args: &[&str], dir: &Path, log: &str, timeout: Duration) -> Exec {
    let out = std::fs::File::create(dir.join(format!("{log}.stdout"))).expect("a log file");
    let err_path = dir.join(format!("{log}.stderr"));
    let err = std::fs::File::create(&err_path).expect("a log file");
    let start = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_tros"))
        .args(args)
        .current_dir(dir)
        .env("RUST_BACKTRACE", "1")
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(err)
        .spawn()
        .expect("tros starts");
    let mut timed_out = false;
    let mut pause = Duration::from_millis(1);
    let status = loop {
        if let Some(status) = child.try_wait().expect("waiting for tros") {
            break status;
        }
        if start.elapsed() > timeout {
            timed_out = true;
            let _ = child.kill();
            break child.wait().expect("waiting for tros");
        }
        std::thread::sleep(pause);
        pause = (pause * 2).min(Duration::from_millis(20));
    };
    let stderr = std::fs::read(&err_path).unwrap_or_default();
    Exec {
        code: status.code(),
        timed_out,
        stderr: String::from_utf8_lossy(&stderr).into_owned(),
        elapsed: start.elapsed(),
    }
}

#[derive(Clone)]
struct Failure {
    seed: u64,
    /// What kind of failure and where, the same for one bug.
    signature: String,
    detail: String,
    spec: Vec<u8>,
    how: String,
    command: String,
}

/// Digits replaced, so that one bug has one signature.
fn normalise(s: &str) -> String {
    let mut out = String::new();
    let mut digits = false;
    for c in s.chars() {
        if c.is_ascii_digit() {
            if !digits {
                out.push('N');
            }
            digits = true;
        } else {
            out.push(c);
            digits = false;
        }
    }
    out
}

/// The failure of one command, if it failed.
fn judge(stage: &str, e: &Exec) -> Option<(String, String)> {
    if e.timed_out {
        return Some((
            format!("{stage}: no result within the time limit"),
            format!(
                "killed after {:.1} s; stderr so far:\n{}",
                e.elapsed.as_secs_f64(),
                e.stderr
            ),
        ));
    }
    if let Some(i) = e.stderr.find("panicked at ") {
        let rest = &e.stderr[i + "panicked at ".len()..];
        let mut lines = rest.lines();
        let place = lines.next().unwrap_or("").trim_end_matches(':');
        let message: String = lines.next().unwrap_or("").chars().take(100).collect();
        return Some((
            format!("{stage}: panic at {place}: {}", normalise(&message)),
            e.stderr.clone(),
        ));
    }
    match e.code {
        Some(0) => None,
        Some(1) if !e.stderr.trim().is_empty() => None,
        Some(1) => Some((
            format!("{stage}: exit code 1 without a message"),
            String::new(),
        )),
        Some(101) => Some((format!("{stage}: exit code 101"), e.stderr.clone())),
        Some(c) => Some((format!("{stage}: exit code {c}"), e.stderr.clone())),
        None => Some((format!("{stage}: killed by a signal"), e.stderr.clone())),
    }
}

#[derive(Default)]
struct Tally {
    cases: u64,
    check_ok: u64,
    run_ok: u64,
    run_err: u64,
    /// The slowest cases: (seconds of check and run, seed).
    slowest: Vec<(f64, u64)>,
}

/// Runs one case; returns its failures (none when it passed).
fn run_case(case: &Case, timeout: Duration, tally: &Mutex<Tally>) -> Vec<Failure> {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let spec = dir.path().join("spec.toml");
    std::fs::write(&spec, &case.spec).expect("the spec is written");
    let work = dir.path().join("work");
    std::fs::create_dir(&work).expect("a work folder");
    let out = work.join("out");
    let spec_s = spec.to_string_lossy().into_owned();
    let out_s = out.to_string_lossy().into_owned();
    let mut failures = Vec::new();
    let mut fail = |command: String, (signature, detail): (String, String)| {
        failures.push(Failure {
            seed: case.seed,
            signature,
            detail,
            spec: case.spec.clone(),
            how: case.how.clone(),
            command,
        });
    };

    let check = exec(&["check", &spec_s], dir.path(), "check", timeout);
    let mut elapsed = check.elapsed;
    if let Some(f) = judge("check", &check) {
        fail("tros check spec.toml".into(), f);
    }
    let checked = check.code == Some(0);
    let mut ran = None;
    if checked {
        let mut args = vec![
            "run",
            &spec_s,
            "--interpret",
            "--t-end",
            case.t_end,
            "--max-steps",
            case.max_steps,
            "--out",
            &out_s,
            "--quiet",
        ];
        if !case.plots {
            args.push("--no-plots");
        }
        let command = format!(
            "tros run spec.toml --interpret --t-end {} --max-steps {} --out work/out --quiet{}",
            case.t_end,
            case.max_steps,
            if case.plots { "" } else { " --no-plots" }
        );
        let run = exec(&args, dir.path(), "run", timeout);
        elapsed += run.elapsed;
        if let Some(f) = judge("run", &run) {
            fail(command.clone(), f);
        }
        // The output folder: absent, or complete with a summary that parses.
        if out.exists() {
            let summary = out.join("summary.json");
            match std::fs::read_to_string(&summary) {
                Ok(text) => {
                    if let Err(e) = serde_json::from_str::<serde_json::Value>(&text) {
                        fail(
                            command.clone(),
                            (
                                "run: summary.json does not parse".into(),
                                format!("{e}\n{text}"),
                            ),
                        );
                    }
                }
                Err(e) => fail(
                    command.clone(),
                    (
                        "run: output folder without summary.json".into(),
                        format!("{e}; stderr: {}", run.stderr),
                    ),
                ),
            }
        } else if run.code == Some(0) {
            fail(
                command.clone(),
                (
                    "run: succeeded without an output folder".into(),
                    run.stderr.clone(),
                ),
            );
        }
        let mut others: Vec<String> = std::fs::read_dir(&work)
            .expect("the work folder")
            .map(|e| {
                e.expect("an entry")
                    .file_name()
                    .to_string_lossy()
                    .into_owned()
            })
            .filter(|n| n != "out")
            .collect();
        if !others.is_empty() && !run.timed_out {
            others.sort();
            fail(
                command,
                (
                    "run: left a temporary folder beside the output".into(),
                    format!("{}; stderr: {}", others.join(", "), run.stderr),
                ),
            );
        }
        ran = Some(run.code == Some(0));
    }
    let mut t = tally.lock().expect("the tally");
    t.slowest.push((elapsed.as_secs_f64(), case.seed));
    t.slowest.sort_by(|a, b| b.0.total_cmp(&a.0));
    t.slowest.truncate(3);
    t.cases += 1;
    t.check_ok += u64::from(checked);
    match ran {
        Some(true) => t.run_ok += 1,
        Some(false) => t.run_err += 1,
        None => {}
    }
    failures
}

fn show_spec(spec: &[u8]) -> String {
    let text = String::from_utf8_lossy(spec);
    if text.len() > 6000 {
        let cut: String = text.chars().take(6000).collect();
        format!("{cut}\n… ({} bytes in all)", spec.len())
    } else {
        text.into_owned()
    }
}

/// Runs `cases` cases from `seed` on `jobs` threads and reports; panics
/// when a case failed.
fn campaign(seed: u64, cases: u64, jobs: usize, timeout: Duration) {
    let bundled = bundled_specs();
    let next = AtomicU64::new(0);
    let tally = Mutex::new(Tally::default());
    let failures: Mutex<Vec<Failure>> = Mutex::new(Vec::new());
    let start = Instant::now();
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= cases {
                    break;
                }
                let case = make_case(seed.wrapping_add(i), &bundled);
                let found = run_case(&case, timeout, &tally);
                if !found.is_empty() {
                    failures.lock().expect("the failures").extend(found);
                }
            });
        }
    });
    let t = tally.into_inner().expect("the tally");
    let failures = failures.into_inner().expect("the failures");
    let mut by_signature: BTreeMap<String, Vec<Failure>> = BTreeMap::new();
    for f in &failures {
        by_signature
            .entry(f.signature.clone())
            .or_default()
            .push(f.clone());
    }
    println!(
        "fuzz: {} cases from seed {seed:#x} in {:.1} s: {} passed `tros check`, of those {} ran \
         to completion and {} stopped with an error; {} failing cases ({} distinct)",
        t.cases,
        start.elapsed().as_secs_f64(),
        t.check_ok,
        t.run_ok,
        t.run_err,
        failures
            .iter()
            .map(|f| f.seed)
            .collect::<std::collections::BTreeSet<_>>()
            .len(),
        by_signature.len(),
    );
    let slowest: Vec<String> = t
        .slowest
        .iter()
        .map(|(s, seed)| format!("{seed:#x} ({s:.1} s)"))
        .collect();
    println!("fuzz: slowest cases {}", slowest.join(", "));
    let keep = std::env::var_os("TROS_FUZZ_KEEP").map(PathBuf::from);
    let mut report = String::new();
    for (sig, fs) in &by_signature {
        let mut seeds: Vec<u64> = fs.iter().map(|f| f.seed).collect();
        seeds.sort_unstable();
        seeds.dedup();
        let first = &fs[0];
        let shown: Vec<String> = seeds.iter().take(10).map(|s| format!("{s:#x}")).collect();
        let _ = writeln!(
            report,
            "\n=== {sig}\n{} case(s), seeds {}{}\nreproduce: TROS_FUZZ_SEED={:#x} TROS_FUZZ_CASES=1 \
             cargo test -p tros --test fuzz -- --ignored --nocapture\ncommand: {}\nmutations: {}\n\
             --- spec.toml\n{}\n--- stderr\n{}",
            seeds.len(),
            shown.join(", "),
            if seeds.len() > 10 { ", …" } else { "" },
            first.seed,
            first.command,
            first.how,
            show_spec(&first.spec),
            first.detail.chars().take(4000).collect::<String>(),
        );
        if let Some(dir) = &keep {
            let _ = std::fs::create_dir_all(dir);
            for f in fs {
                let _ = std::fs::write(dir.join(format!("{:#x}.toml", f.seed)), &f.spec);
            }
        }
    }
    print!("{report}");
    assert!(
        by_signature.is_empty(),
        "{} distinct failures in {} cases (seeds and specs above)",
        by_signature.len(),
        t.cases
    );
}

fn env_u64(name: &str) -> Option<u64> {
    let v = std::env::var(name).ok()?;
    let v = v.trim();
    let parsed = match v.strip_prefix("0x") {
        Some(hex) => u64::from_str_radix(hex, 16),
        None => v.parse(),
    };
    Some(parsed.unwrap_or_else(|e| panic!("{name}={v}: {e}")))
}

#[test]
fn fuzzed_specs_never_panic_or_leave_half_written_output() {
    campaign(SUITE_SEED, SUITE_CASES, 2, Duration::from_secs(TIMEOUT_S));
}

/// The long campaign (by hand): `TROS_FUZZ_CASES`, `TROS_FUZZ_SEED`,
/// `TROS_FUZZ_JOBS`, `TROS_FUZZ_TIMEOUT` (s), `TROS_FUZZ_KEEP` (a folder).
#[test]
#[ignore]
fn fuzz_campaign() {
    let seed = env_u64("TROS_FUZZ_SEED").unwrap_or_else(|| {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(1, |d| d.as_nanos() as u64)
    });
    let cases = env_u64("TROS_FUZZ_CASES").unwrap_or(2000);
    let jobs = env_u64("TROS_FUZZ_JOBS").map_or_else(
        || std::thread::available_parallelism().map_or(2, |n| n.get()),
        |j| j as usize,
    );
    let timeout = Duration::from_secs(env_u64("TROS_FUZZ_TIMEOUT").unwrap_or(TIMEOUT_S));
    campaign(seed, cases, jobs, timeout);
}

#[test]
fn the_generator_is_deterministic_and_renders_valid_toml() {
    let bundled = bundled_specs();
    for seed in 0..200u64 {
        let a = make_case(seed, &bundled);
        let b = make_case(seed, &bundled);
        assert_eq!(a.spec, b.spec, "seed {seed}");
    }
    // Unmutated generated specs are TOML (and mostly valid specs: the suite
    // counts how many pass `tros check`).
    for seed in 0..200u64 {
        let mut rng = Rng::new(seed);
        let doc = if seed % 2 == 0 {
            gen_points(&mut rng)
        } else {
            gen_body(&mut rng)
        };
        let text = doc.render();
        toml::from_str::<toml::Table>(&text).unwrap_or_else(|e| panic!("seed {seed}: {e}\n{text}"));
    }
    assert_eq!(value(&f(f64::NAN)), "nan");
    assert_eq!(value(&f(f64::NEG_INFINITY)), "-inf");
    assert_eq!(value(&f(1e308)), "1e308");
    assert_eq!(value(&f(1e-308)), "1e-308");
}
