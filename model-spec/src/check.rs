//! Validation of a spec's TOML tree and its expansion into a [`System`].
//!
//! Every section is read by hand from the spanned tree (see [`crate::tree`])
//! rather than by serde derive, so that every mistake of a file is collected
//! with its own position instead of stopping at the first one. Reading keeps
//! `Option`s for values that were missing or wrong; the expansion runs only
//! when the whole file is valid.

use crate::error::{Lines, SpecError};
use crate::system::*;
use crate::tree::{Item, Key, Value};
use std::collections::HashMap;
use std::ops::Range;

mod body;
mod deployer;
use body::BodySpec;
use deployer::{deployer_checks, DeployerSpec};

const TOP_KEYS: &[&str] = &[
    "model", "gravity", "body", "anchor", "node", "tether", "force", "initial", "solver", "output",
];
const MODEL_KEYS: &[&str] = &["name", "dimensions", "formulation"];
const GRAVITY_KEYS: &[&str] = &["uniform", "central"];
const CENTRAL_KEYS: &[&str] = &["mu", "field"];
const ANCHOR_KEYS: &[&str] = &["name", "position"];
const NODE_KEYS: &[&str] = &[
    "name",
    "mass",
    "position",
    "velocity",
    "constraint",
    "relative_to",
    "axes",
];
const CONSTRAINT_KEYS: &[&str] = &["line", "plane"];
const TETHER_KEYS: &[&str] = &[
    "name",
    "from",
    "to",
    "elements",
    "rest_length",
    "young_modulus",
    "area",
    "axial_stiffness",
    "density",
    "mass_per_length",
    "law",
    "deployer",
];
const FORCE_KEYS: &[&str] = &["node", "value"];
const INITIAL_KEYS: &[&str] = &["state", "held"];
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
/// Most elements one tether may have.
const MAX_ELEMENTS: i64 = 1_000_000;
/// Largest magnitude of any number in a spec.
const MAX_MAGNITUDE: f64 = 1e50;
/// Smallest nonzero value of a quantity that must be positive (or
/// non-negative): masses and lengths become divisors.
const MIN_MAGNITUDE: f64 = 1e-50;
/// Largest m|c|² of a body relative to its smallest principal moment about
/// its centre of mass (the digits its mass matrix about O loses).
const MAX_BODY_OFFSET_RATIO: f64 = 1e12;
/// Most output samples a run may have (`t_end / interval`).
const MAX_OUTPUT_SAMPLES: f64 = 1e7;
const OUTPUT_KEYS: &[&str] = &[
    "interval",
    "shape_times",
    "plots",
    "nodes",
    "interior_stride",
];

/// Most errors listed for one file; the rest are counted.
const MAX_ERRORS: usize = 1000;

/// Collects errors while reading one file.
pub(crate) struct Ctx<'t> {
    file: &'t str,
    text: &'t str,
    lines: Lines,
    pub errors: Vec<SpecError>,
    /// Errors found after the first `MAX_ERRORS`.
    unlisted: usize,
}

/// A table being read: its entries, span and dotted path.
struct Tbl<'a> {
    entries: &'a [(Key, Item)],
    span: Range<usize>,
    path: String,
}

impl<'a> Tbl<'a> {
    fn get(&self, key: &str) -> Option<&'a Item> {
        self.entries
            .iter()
            .find(|(k, _)| k.name == key)
            .map(|(_, v)| v)
    }
    fn key_span(&self, key: &str) -> Option<Range<usize>> {
        self.entries
            .iter()
            .find(|(k, _)| k.name == key)
            .map(|(k, _)| k.span.clone())
    }
    fn field(&self, key: &str) -> String {
        join(&self.path, key)
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// A name as written, with its span.
#[derive(Debug, Clone)]
struct Named {
    name: String,
    span: Range<usize>,
}

#[derive(Debug, Clone, Copy)]
enum Bound {
    Any,
    Positive,
    NonNegative,
}

impl Bound {
    fn describe(self) -> &'static str {
        match self {
            Bound::Any => "a number",
            Bound::Positive => "a number > 0",
            Bound::NonNegative => "a number >= 0",
        }
    }
    fn holds(self, x: f64) -> bool {
        match self {
            Bound::Any => true,
            Bound::Positive => x > 0.0,
            Bound::NonNegative => x >= 0.0,
        }
    }
}

impl<'t> Ctx<'t> {
    pub(crate) fn new(file: &'t str, text: &'t str) -> Self {
        Ctx {
            file,
            text,
            lines: Lines::new(text),
            errors: Vec::new(),
            unlisted: 0,
        }
    }

    pub(crate) fn error(&mut self, span: Range<usize>, field: &str, message: impl Into<String>) {
        if self.errors.len() >= MAX_ERRORS {
            self.unlisted += 1;
            return;
        }
        self.push(span, field, message.into());
    }

    /// The errors, the last one saying how many more were found and not listed.
    pub(crate) fn into_errors(mut self) -> Vec<SpecError> {
        if self.unlisted > 0 {
            let end = self.text.len();
            let message = format!(
                "{} more errors, not listed (only the first {MAX_ERRORS} are)",
                self.unlisted
            );
            self.push(end..end, "file", message);
        }
        self.errors
    }

    fn push(&mut self, span: Range<usize>, field: &str, message: String) {
        let offset = span.start.min(self.text.len());
        let len = span
            .end
            .saturating_sub(span.start)
            .min(self.text.len() - offset);
        let (line, column) = self.lines.line_column(self.text, offset);
        self.errors.push(SpecError {
            file: self.file.to_string(),
            line,
            column,
            offset,
            len,
            field: field.to_string(),
            message,
        });
    }

    /// The first line of a span: a table's header rather than its whole body.
    fn head(&self, span: &Range<usize>) -> Range<usize> {
        let start = span.start.min(self.text.len());
        let end = span.end.clamp(start, self.text.len());
        let Some(body) = self.text.get(start..end) else {
            return start..start;
        };
        let line = body.split('\n').next().unwrap_or("");
        start..start + line.trim_end().len()
    }

    /// The source text of a span, shortened for messages.
    fn src(&self, span: &Range<usize>) -> String {
        let s = self.text.get(span.clone()).unwrap_or("").trim();
        if s.chars().count() > 40 {
            let short: String = s.chars().take(40).collect();
            format!("{short}…")
        } else {
            s.to_string()
        }
    }

    /// How a value was written, for "found …".
    fn found(&self, item: &Item) -> String {
        match &item.value {
            Value::Datetime => "a date-time".to_string(),
            Value::Table(_) | Value::Array(_) => {
                // Short one-line arrays and inline tables are quoted as written.
                let s = self.text.get(item.span.clone()).unwrap_or("").trim();
                let quotable = s.len() <= 40 && !s.contains('\n') && s.starts_with(['[', '{']);
                match (&item.value, quotable) {
                    (_, true) => s.to_string(),
                    (Value::Table(_), false) => "a table".to_string(),
                    _ => "an array".to_string(),
                }
            }
            _ => {
                let s = self.src(&item.span);
                if s.is_empty() {
                    "something else".to_string()
                } else {
                    s
                }
            }
        }
    }

    /// Reads `item` as a table whose keys must be among `allowed`.
    fn table<'a>(&mut self, item: &'a Item, path: String, allowed: &[&str]) -> Option<Tbl<'a>> {
        match &item.value {
            Value::Table(entries) => {
                for (k, _) in entries {
                    if !allowed.contains(&k.name.as_str()) {
                        self.error(
                            k.span.clone(),
                            &join(&path, &k.name),
                            format!("unknown key; expected one of: {}", allowed.join(", ")),
                        );
                    }
                }
                Some(Tbl {
                    entries,
                    span: item.span.clone(),
                    path,
                })
            }
            _ => {
                let found = self.found(item);
                self.error(
                    item.span.clone(),
                    &path,
                    format!("expected a table, found {found}"),
                );
                None
            }
        }
    }

    fn missing(&mut self, t: &Tbl, key: &str, expected: &str) {
        let head = self.head(&t.span);
        self.error(head, &t.field(key), format!("missing; expected {expected}"));
    }

    /// A finite number (integers are accepted) within `bound`.
    fn number_of(&mut self, item: &Item, field: &str, bound: Bound) -> Option<f64> {
        let x = match item.value {
            Value::Integer(i) => i as f64,
            Value::Float(f) => f,
            _ => {
                let found = self.found(item);
                self.error(
                    item.span.clone(),
                    field,
                    format!("expected {}, found {found}", bound.describe()),
                );
                return None;
            }
        };
        if !x.is_finite() {
            let found = self.found(item);
            self.error(
                item.span.clone(),
                field,
                format!("expected a finite number, found {found}"),
            );
            return None;
        }
        if !bound.holds(x) {
            let found = self.found(item);
            self.error(
                item.span.clone(),
                field,
                format!("expected {}, found {found}", bound.describe()),
            );
            return None;
        }
        // Products and quotients of a few spec numbers are folded into
        // constants of the kernels (masses inverted, EF / element length,
        // μ m, ...), which must stay finite and nonzero.
        if x.abs() > MAX_MAGNITUDE {
            let found = self.found(item);
            self.error(
                item.span.clone(),
                field,
                format!("expected a number of magnitude at most {MAX_MAGNITUDE:e}, found {found}"),
            );
            return None;
        }
        if !matches!(bound, Bound::Any) && x != 0.0 && x < MIN_MAGNITUDE {
            let found = self.found(item);
            let zero = if matches!(bound, Bound::NonNegative) {
                "0 or "
            } else {
                ""
            };
            self.error(
                item.span.clone(),
                field,
                format!("expected {zero}a number of at least {MIN_MAGNITUDE:e}, found {found}"),
            );
            return None;
        }
        Some(x)
    }

    fn number(&mut self, t: &Tbl, key: &str, required: bool, bound: Bound) -> Option<f64> {
        match t.get(key) {
            Some(item) => self.number_of(item, &t.field(key), bound),
            None => {
                if required {
                    self.missing(t, key, bound.describe());
                }
                None
            }
        }
    }

    /// An integer `>= min`.
    fn integer(&mut self, t: &Tbl, key: &str, required: bool, min: i64) -> Option<i64> {
        let expected = format!("an integer >= {min}");
        let Some(item) = t.get(key) else {
            if required {
                self.missing(t, key, &expected);
            }
            return None;
        };
        match item.value {
            Value::Integer(i) if i >= min => Some(i),
            _ => {
                let found = self.found(item);
                self.error(
                    item.span.clone(),
                    &t.field(key),
                    format!("expected {expected}, found {found}"),
                );
                None
            }
        }
    }

    fn string_of(&mut self, item: &Item, field: &str) -> Option<Named> {
        match &item.value {
            Value::String(s) => Some(Named {
                name: s.clone(),
                span: item.span.clone(),
            }),
            _ => {
                let found = self.found(item);
                self.error(
                    item.span.clone(),
                    field,
                    format!("expected a string, found {found}"),
                );
                None
            }
        }
    }

    fn string(&mut self, t: &Tbl, key: &str, required: bool) -> Option<Named> {
        match t.get(key) {
            Some(item) => self.string_of(item, &t.field(key)),
            None => {
                if required {
                    self.missing(t, key, "a string");
                }
                None
            }
        }
    }

    /// One of `allowed` string values.
    fn choice<'c>(&mut self, t: &Tbl, key: &str, allowed: &[&'c str]) -> Option<Option<&'c str>> {
        let Some(item) = t.get(key) else {
            return Some(None);
        };
        let list: Vec<String> = allowed.iter().map(|a| format!("\"{a}\"")).collect();
        let Value::String(name) = &item.value else {
            let found = self.found(item);
            self.error(
                item.span.clone(),
                &t.field(key),
                format!("expected one of: {}, found {found}", list.join(", ")),
            );
            return None;
        };
        let s = Named {
            name: name.clone(),
            span: item.span.clone(),
        };
        match allowed.iter().find(|a| **a == s.name) {
            Some(a) => Some(Some(*a)),
            None => {
                self.error(
                    s.span,
                    &t.field(key),
                    format!(
                        "unknown {key} \"{}\"; expected one of: {}",
                        s.name,
                        list.join(", ")
                    ),
                );
                None
            }
        }
    }

    fn boolean(&mut self, t: &Tbl, key: &str) -> Option<Option<bool>> {
        let Some(item) = t.get(key) else {
            return Some(None);
        };
        match item.value {
            Value::Boolean(b) => Some(Some(b)),
            _ => {
                let found = self.found(item);
                self.error(
                    item.span.clone(),
                    &t.field(key),
                    format!("expected true or false, found {found}"),
                );
                None
            }
        }
    }

    /// A name: `[a-z][a-z0-9_-]*`.
    fn name(&mut self, t: &Tbl, key: &str) -> Option<Named> {
        let n = self.string(t, key, true)?;
        if valid_name(&n.name) {
            Some(n)
        } else {
            self.error(
                n.span.clone(),
                &t.field(key),
                format!(
                    "expected a name of lowercase letters, digits, '-' and '_' starting with a letter, found \"{}\"",
                    n.name
                ),
            );
            None
        }
    }

    /// A vector of `dim` finite numbers (`dim` unknown when `dimensions` is wrong).
    fn vector_of(&mut self, item: &Item, field: &str, dim: Option<usize>) -> Option<Vec<f64>> {
        let expected = match dim {
            Some(d) => format!("an array of {d} numbers"),
            None => "an array of numbers".to_string(),
        };
        let Value::Array(items) = &item.value else {
            let found = self.found(item);
            self.error(
                item.span.clone(),
                field,
                format!("expected {expected}, found {found}"),
            );
            return None;
        };
        let mut out = Vec::with_capacity(items.len());
        let mut ok = true;
        for (i, x) in items.iter().enumerate() {
            match self.number_of(x, &format!("{field}[{i}]"), Bound::Any) {
                Some(v) => out.push(v),
                None => ok = false,
            }
        }
        if let Some(d) = dim {
            if items.len() != d {
                let count = match items.len() {
                    1 => "1 number".to_string(),
                    n => format!("{n} numbers"),
                };
                self.error(
                    item.span.clone(),
                    field,
                    format!("expected {expected} (dimensions = {d}), found {count}"),
                );
                ok = false;
            }
        }
        ok.then_some(out)
    }

    fn vector(
        &mut self,
        t: &Tbl,
        key: &str,
        required: bool,
        dim: Option<usize>,
    ) -> Option<Vec<f64>> {
        match t.get(key) {
            Some(item) => self.vector_of(item, &t.field(key), dim),
            None => {
                if required {
                    let expected = match dim {
                        Some(d) => format!("an array of {d} numbers"),
                        None => "an array of numbers".to_string(),
                    };
                    self.missing(t, key, &expected);
                }
                None
            }
        }
    }

    /// The tables of an array of tables `[[key]]` (absent = none).
    fn entries<'a>(&mut self, root: &Tbl<'a>, key: &str) -> Vec<&'a Item> {
        let Some(item) = root.get(key) else {
            return Vec::new();
        };
        match &item.value {
            Value::Array(items) => {
                let mut out = Vec::new();
                for (i, it) in items.iter().enumerate() {
                    if matches!(it.value, Value::Table(_)) {
                        out.push(it);
                    } else {
                        let found = self.found(it);
                        self.error(
                            it.span.clone(),
                            &format!("{key}[{i}]"),
                            format!("expected a table, found {found}"),
                        );
                    }
                }
                out
            }
            _ => {
                let found = self.found(item);
                self.error(
                    self.head(&item.span),
                    key,
                    format!("expected an array of tables [[{key}]], found {found}"),
                );
                Vec::new()
            }
        }
    }
}

pub(crate) fn valid_name(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_lowercase())
        && chars.all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '_')
}

/// Reads the name of the `i`-th entry of `[[kind]]` and returns it with the
/// entry's path: `kind.name` when the name is valid, `kind[i]` otherwise.
fn entry_name(
    ctx: &mut Ctx,
    item: &Item,
    kind: &str,
    i: usize,
    allowed: &[&str],
) -> Option<(Option<Named>, String)> {
    let indexed = format!("{kind}[{i}]");
    // Read the name first without reporting unknown keys, to pick the path.
    let Value::Table(entries) = &item.value else {
        return None;
    };
    let probe = Tbl {
        entries,
        span: item.span.clone(),
        path: indexed.clone(),
    };
    let name = ctx.name(&probe, "name");
    let path = match &name {
        Some(n) => format!("{kind}.{}", n.name),
        None => indexed,
    };
    // Unknown keys, under the chosen path.
    ctx.table(item, path.clone(), allowed)?;
    Some((name, path))
}

#[derive(Debug, Clone)]
enum Constraint {
    Free,
    Fixed,
    /// Unit direction.
    Line(Vec<f64>),
    /// Unit normal.
    Plane(Vec<f64>),
}

struct AnchorSpec {
    name: Option<Named>,
    position: Option<Vec<f64>>,
}

struct NodeSpec {
    name: Option<Named>,
    path: String,
    head: Range<usize>,
    mass: Option<f64>,
    mass_span: Option<Range<usize>>,
    position: Option<Vec<f64>>,
    velocity: Option<Vec<f64>>,
    constraint: Option<Constraint>,
}

struct TetherSpec {
    name: Option<Named>,
    from: Option<usize>,
    to: Option<usize>,
    /// `None` for a deploying tether (its count is state).
    elements: Option<usize>,
    deployer: Option<DeployerSpec>,
    head: Range<usize>,
    rest_length: Option<f64>,
    ea: Option<f64>,
    mass_per_length: Option<f64>,
    law: Option<Law>,
}

struct ForceSpec {
    node: Option<usize>,
    value: Option<Vec<f64>>,
}

/// Validates the tree and expands it. Errors are left in `ctx`.
pub(crate) fn build(ctx: &mut Ctx, root: &Item, name_of_file: &str, text: &str) -> Option<System> {
    let root = ctx.table(root, String::new(), TOP_KEYS)?;

    // [model]
    let mut model_head = 0..0;
    let mut model_name = None;
    let mut dim = None;
    let mut formulation = Some(Formulation::default());
    // Whether the spec declares a body: several checks depend on it.
    let has_body = match root.get("body") {
        Some(Item {
            value: Value::Array(items),
            ..
        }) => !items.is_empty(),
        Some(_) => true,
        None => false,
    };
    match root.get("model") {
        None => ctx.error(
            0..0,
            "model",
            "missing table [model]; expected name and dimensions",
        ),
        Some(item) => {
            model_head = ctx.head(&item.span);
            if let Some(t) = ctx.table(item, "model".into(), MODEL_KEYS) {
                model_name = ctx.name(&t, "name");
                formulation = match ctx.choice(&t, "formulation", &["body-frame", "inertial"]) {
                    Some(None | Some("body-frame")) => Some(Formulation::BodyFrame),
                    Some(Some(_)) => Some(Formulation::Inertial),
                    None => None,
                };
                if let Some(item) = t.get("dimensions") {
                    match item.value {
                        Value::Integer(2) if has_body => {
                            // Vectors are not checked against a wrong dimension.
                            ctx.error(
                                item.span.clone(),
                                "model.dimensions",
                                "expected 3: a rigid body needs dimensions = 3",
                            );
                        }
                        Value::Integer(d @ (2 | 3)) => dim = Some(d as usize),
                        _ => {
                            let found = ctx.found(item);
                            ctx.error(
                                item.span.clone(),
                                "model.dimensions",
                                format!("expected 2 or 3, found {found}"),
                            );
                        }
                    }
                } else {
                    ctx.missing(&t, "dimensions", "2 or 3");
                }
            }
        }
    }

    // [gravity]
    let mut gravity = Some(Gravity::None);
    if let Some(item) = root.get("gravity") {
        gravity = None;
        if let Some(t) = ctx.table(item, "gravity".into(), GRAVITY_KEYS) {
            if let Some(item) = t.get("central") {
                if let Some(span) = t.key_span("uniform") {
                    ctx.error(
                        span,
                        "gravity.uniform",
                        "expected either uniform or central gravity, not both",
                    );
                } else if let Some(c) = ctx.table(item, "gravity.central".into(), CENTRAL_KEYS) {
                    let mu = ctx.number(&c, "mu", false, Bound::Positive);
                    let field = ctx.choice(&c, "field", &["exact", "linearised"]);
                    let linearised = field == Some(Some("linearised"));
                    if linearised && !has_body {
                        let span = c.get("field").map_or(c.span.clone(), |i| i.span.clone());
                        ctx.error(
                            span,
                            "gravity.central.field",
                            "the linearised field (eq. 21) is taken about a rigid body, and the model has none: expected a [[body]], or field = \"exact\"",
                        );
                    } else if field.is_some() && (c.get("mu").is_none() || mu.is_some()) {
                        gravity = Some(Gravity::Central {
                            mu: mu.unwrap_or(GAMMA * EARTH_MASS),
                            linearised,
                        });
                    }
                }
            } else if t.get("uniform").is_some() {
                gravity = ctx.vector(&t, "uniform", true, dim).map(Gravity::Uniform);
            } else {
                ctx.missing(
                    &t,
                    "uniform",
                    "an array of numbers (m/s²), e.g. uniform = [0.0, -9.8]",
                );
            }
        }
    }

    // [[body]] (at most one)
    let mut bodies: Vec<BodySpec> = Vec::new();
    for (i, item) in ctx.entries(&root, "body").into_iter().enumerate() {
        if i >= 1 {
            let head = ctx.head(&item.span);
            ctx.error(
                head,
                &format!("body[{i}]"),
                "only one rigid body is supported",
            );
        }
        if let Some(b) = body::read_body(ctx, item, i, &gravity) {
            bodies.push(b);
        }
    }
    let with_body = "not supported with a rigid body yet";

    // [[anchor]]
    let mut anchors = Vec::new();
    for (i, item) in ctx.entries(&root, "anchor").into_iter().enumerate() {
        let Some((name, path)) = entry_name(ctx, item, "anchor", i, ANCHOR_KEYS) else {
            continue;
        };
        if has_body {
            let head = ctx.head(&item.span);
            ctx.error(head, &path, format!("anchors are {with_body}"));
        }
        let t = tbl(item, path);
        let position = ctx.vector(&t, "position", true, dim);
        anchors.push(AnchorSpec { name, position });
    }

    // [[node]]
    let mut nodes = Vec::new();
    for (i, item) in ctx.entries(&root, "node").into_iter().enumerate() {
        let Some((name, path)) = entry_name(ctx, item, "node", i, NODE_KEYS) else {
            continue;
        };
        let t = tbl(item, path.clone());
        let mass = match t.get("mass") {
            None => Some(0.0),
            Some(_) => ctx.number(&t, "mass", false, Bound::NonNegative),
        };
        let mut position = ctx.vector(&t, "position", true, dim);
        let mut velocity = match t.get("velocity") {
            None => dim.map(|d| vec![0.0; d]),
            Some(_) => ctx.vector(&t, "velocity", false, dim),
        };
        let head = ctx.head(&item.span);
        // Given relative to a body: converted to inertial here.
        match body::node_frame(ctx, &t, &head, &bodies) {
            None => position = None,
            Some(None) => {}
            Some(Some((motion, axes))) => {
                let as3 = |v: &Option<Vec<f64>>| {
                    v.as_ref()
                        .filter(|v| v.len() == 3)
                        .map(|v| [v[0], v[1], v[2]])
                };
                let converted = match (motion, as3(&position), as3(&velocity)) {
                    (Some(m), Some(p), Some(u)) => m.to_inertial(axes, p, u),
                    _ => None,
                };
                position = converted.map(|(x, _)| x.to_vec());
                velocity = converted.map(|(_, v)| v.to_vec());
            }
        }
        let constraint = match t.get("constraint") {
            None => Some(Constraint::Free),
            Some(c) if has_body => {
                ctx.error(
                    c.span.clone(),
                    &t.field("constraint"),
                    format!("node constraints are {with_body}"),
                );
                None
            }
            Some(c) => constraint(ctx, c, &t.field("constraint"), dim),
        };
        if let (Some(Constraint::Fixed), Some(v), Some(item)) =
            (&constraint, &velocity, t.get("velocity"))
        {
            if v.iter().any(|x| *x != 0.0) {
                ctx.error(
                    item.span.clone(),
                    &t.field("velocity"),
                    "expected zero velocity: a fixed node cannot move",
                );
            }
        }
        nodes.push(NodeSpec {
            name,
            path,
            head,
            mass,
            mass_span: t.get("mass").map(|m| m.span.clone()),
            position,
            velocity,
            constraint,
        });
    }

    // Names are unique across anchors, nodes and tethers.
    let n_anchors = anchors.len();
    let mut points_by_name: HashMap<String, usize> = HashMap::new();
    let mut seen: HashMap<String, (&'static str, usize)> = HashMap::new();
    let mut check_unique = |ctx: &mut Ctx, n: &Option<Named>, kind: &'static str| -> bool {
        let Some(n) = n else { return false };
        if let Some((k, line)) = seen.get(&n.name) {
            let msg = format!(
                "duplicate name: \"{}\" is already the name of the {k} on line {line}",
                n.name
            );
            ctx.error(n.span.clone(), &format!("{kind}.{}.name", n.name), msg);
            false
        } else {
            let (line, _) = ctx.lines.line_column(ctx.text, n.span.start);
            seen.insert(n.name.clone(), (kind, line));
            true
        }
    };
    // The body's name shares the namespace (checked first: bodies come first
    // in a file); its attachments are points `<body>.<attachment>`, numbered
    // after the anchors and nodes.
    let mut attachment_names: Vec<String> = Vec::new();
    for (bi, b) in bodies.iter().enumerate() {
        if check_unique(ctx, &b.name, "body") && bi == 0 {
            let body_name = b.name.as_ref().map(|n| n.name.clone()).unwrap_or_default();
            for (k, a) in b.attachments.iter().enumerate() {
                let full = format!("{body_name}.{}", a.name);
                points_by_name.insert(full.clone(), n_anchors + nodes.len() + k);
                attachment_names.push(full);
            }
        }
    }
    for (i, a) in anchors.iter().enumerate() {
        if check_unique(ctx, &a.name, "anchor") {
            points_by_name.insert(
                a.name.as_ref().map(|n| n.name.clone()).unwrap_or_default(),
                i,
            );
        }
    }
    for (i, n) in nodes.iter().enumerate() {
        if check_unique(ctx, &n.name, "node") {
            points_by_name.insert(
                n.name.as_ref().map(|n| n.name.clone()).unwrap_or_default(),
                n_anchors + i,
            );
        }
    }
    let body_name: Option<String> = bodies
        .first()
        .and_then(|b| b.name.as_ref())
        .map(|n| n.name.clone());
    let point_names: Vec<String> = anchors
        .iter()
        .map(|a| &a.name)
        .chain(nodes.iter().map(|n| &n.name))
        .flatten()
        .map(|n| n.name.clone())
        .chain(attachment_names.iter().cloned())
        .collect();
    let node_names: Vec<String> = nodes
        .iter()
        .filter_map(|n| n.name.as_ref())
        .map(|n| n.name.clone())
        .collect();

    // [[tether]]
    let mut tethers = Vec::new();
    let tether_items = ctx.entries(&root, "tether");
    for (i, item) in tether_items.into_iter().enumerate() {
        let Some((name, path)) = entry_name(ctx, item, "tether", i, TETHER_KEYS) else {
            continue;
        };
        check_unique(ctx, &name, "tether");
        let t = tbl(item, path);
        let end = |ctx: &mut Ctx, key: &str| -> Option<(usize, Named)> {
            let n = ctx.string(&t, key, true)?;
            match points_by_name.get(&n.name) {
                Some(&i) => Some((i, n)),
                None if body_name.as_deref() == Some(n.name.as_str()) => {
                    ctx.error(
                        n.span.clone(),
                        &t.field(key),
                        format!(
                            "\"{}\" is a body: expected one of its attachments, \"{}.<attachment>\"; known attachments: {}",
                            n.name,
                            n.name,
                            known(&attachment_names)
                        ),
                    );
                    None
                }
                None if n
                    .name
                    .split_once('.')
                    .is_some_and(|(b, _)| Some(b) == body_name.as_deref()) =>
                {
                    let b = body_name.as_deref().unwrap_or("");
                    ctx.error(
                        n.span.clone(),
                        &t.field(key),
                        format!(
                            "body {b} has no attachment \"{}\"; known attachments: {}",
                            &n.name[b.len() + 1..],
                            known(&attachment_names)
                        ),
                    );
                    None
                }
                None if !bodies.is_empty() => {
                    ctx.error(
                        n.span.clone(),
                        &t.field(key),
                        format!(
                            "no anchor, node or body attachment is named \"{}\"; known: {}",
                            n.name,
                            known(&point_names)
                        ),
                    );
                    None
                }
                None => {
                    ctx.error(
                        n.span.clone(),
                        &t.field(key),
                        format!(
                            "no anchor or node is named \"{}\"; known: {}",
                            n.name,
                            known(&point_names)
                        ),
                    );
                    None
                }
            }
        };
        let head = ctx.head(&item.span);
        let from = end(ctx, "from");
        let mut to = end(ctx, "to");
        if let (Some((a, _)), Some((b, nb))) = (&from, &to) {
            if a == b {
                ctx.error(
                    nb.span.clone(),
                    &t.field("to"),
                    format!("expected a point other than `from`: the tether would join \"{}\" to itself", nb.name),
                );
                to = None;
            }
        }
        let deployer = deployer::read(ctx, &t).flatten();
        if deployer.is_some() {
            if let Some(span) = t.key_span("elements") {
                ctx.error(
                    span,
                    &t.field("elements"),
                    "unused: a deploying tether's elements follow from deployer.element_length and the deployed length",
                );
            }
        }
        let elements = ctx
            .integer(&t, "elements", deployer.is_none(), 1)
            .and_then(|e| {
                // A bound on the expansion, so that a typo cannot exhaust memory.
                if e > MAX_ELEMENTS {
                    let span = t.get("elements").map_or(head.clone(), |i| i.span.clone());
                    ctx.error(
                        span,
                        &t.field("elements"),
                        format!("expected at most {MAX_ELEMENTS} elements, found {e}"),
                    );
                    None
                } else {
                    Some(e as usize)
                }
            });
        let rest_length = ctx.number(&t, "rest_length", true, Bound::Positive);
        let young = ctx.number(&t, "young_modulus", false, Bound::Positive);
        let stiffness = ctx.number(&t, "axial_stiffness", false, Bound::Positive);
        let density = ctx.number(&t, "density", false, Bound::Positive);
        let mpl = ctx.number(&t, "mass_per_length", false, Bound::NonNegative);
        let has = |k: &str| t.get(k).is_some();
        let mut ea = one_way(
            ctx,
            &t,
            &head,
            "young_modulus",
            "axial_stiffness",
            stiffness,
            "EF, N",
        );
        let mut mass_per_length =
            one_way(ctx, &t, &head, "density", "mass_per_length", mpl, "kg/m");
        let needs_area = (has("young_modulus") && !has("axial_stiffness"))
            || (has("density") && !has("mass_per_length"));
        let area = if needs_area || has("area") {
            ctx.number(&t, "area", false, Bound::Positive)
        } else {
            None
        };
        if needs_area && !has("area") {
            let by = if has("young_modulus") {
                "young_modulus"
            } else {
                "density"
            };
            ctx.missing(&t, "area", &format!("a number > 0 (m²): {by} needs it"));
        }
        if !needs_area && has("area") && !(has("young_modulus") || has("density")) {
            let span = t.key_span("area").unwrap_or(head.clone());
            ctx.error(
                span,
                &t.field("area"),
                "unused: area goes with young_modulus or density",
            );
        }
        if has("young_modulus") && !has("axial_stiffness") {
            ea = young.zip(area).map(|(e, f)| e * f);
        }
        if has("density") && !has("mass_per_length") {
            mass_per_length = density.zip(area).map(|(r, f)| r * f);
        }
        let law = match ctx.choice(&t, "law", &["bilateral", "tension-only"]) {
            Some(None | Some("bilateral")) => Some(Law::Bilateral),
            Some(Some(_)) => Some(Law::TensionOnly),
            None => None,
        };
        // A massless tether's interior nodes would have no mass.
        if let (Some(0.0), Some(n)) = (mass_per_length, elements) {
            if n > 1 {
                let span = t
                    .get("mass_per_length")
                    .map_or(head.clone(), |m| m.span.clone());
                let tname = name.as_ref().map_or("?".to_string(), |n| n.name.clone());
                ctx.error(
                    span,
                    &t.field("mass_per_length"),
                    format!(
                        "tether {tname} has no mass, so its {} interior nodes would have none: expected mass_per_length > 0, or elements = 1 for a massless tether",
                        n - 1
                    ),
                );
            }
        }
        tethers.push(TetherSpec {
            name,
            from: from.map(|f| f.0),
            to: to.map(|t| t.0),
            elements: if deployer.is_some() { None } else { elements },
            deployer,
            head: head.clone(),
            rest_length,
            ea,
            mass_per_length,
            law,
        });
    }

    // A node lookup for forces and held nodes.
    let node_ref = |ctx: &mut Ctx, n: &Named, field: &str, what: &str| -> Option<usize> {
        match points_by_name.get(&n.name) {
            Some(&i) if i >= n_anchors => Some(i),
            Some(_) => {
                ctx.error(
                    n.span.clone(),
                    field,
                    format!("expected a node: \"{}\" is an anchor; {what}", n.name),
                );
                None
            }
            None => {
                ctx.error(
                    n.span.clone(),
                    field,
                    format!(
                        "no node is named \"{}\"; known nodes: {}",
                        n.name,
                        known(&node_names)
                    ),
                );
                None
            }
        }
    };

    // [[force]]
    let mut forces = Vec::new();
    for (i, item) in ctx.entries(&root, "force").into_iter().enumerate() {
        let Some(t) = ctx.table(item, format!("force[{i}]"), FORCE_KEYS) else {
            continue;
        };
        let node = ctx
            .string(&t, "node", true)
            .and_then(|n| node_ref(ctx, &n, &t.field("node"), "forces act on nodes"));
        let value = ctx.vector(&t, "value", true, dim);
        forces.push(ForceSpec { node, value });
    }

    // [initial]
    let mut initial = Some(Initial::AsGiven);
    if let Some(item) = root.get("initial") {
        initial = None;
        if let Some(t) = ctx.table(item, "initial".into(), INITIAL_KEYS) {
            match ctx.choice(&t, "state", &["as-given", "static", "relative-equilibrium"]) {
                Some(Some("relative-equilibrium")) => {
                    let span = t.get("state").map_or(0..0, |i| i.span.clone());
                    if let Some(h) = t.key_span("held") {
                        ctx.error(
                            h,
                            "initial.held",
                            "unused: held goes with state = \"static\"",
                        );
                    } else if !has_body {
                        ctx.error(
                            span,
                            "initial.state",
                            "state = \"relative-equilibrium\" is the rest state in a body's orbital axes; it needs a [[body]]",
                        );
                    } else if matches!(gravity, Some(Gravity::None | Gravity::Uniform(_))) {
                        ctx.error(
                            span,
                            "initial.state",
                            "state = \"relative-equilibrium\" needs [gravity] central (an orbit to rest in)",
                        );
                    } else {
                        initial = Some(Initial::RelativeEquilibrium);
                    }
                }
                Some(None | Some("as-given")) => {
                    if let Some(span) = t.key_span("held") {
                        ctx.error(
                            span,
                            "initial.held",
                            "unused: held goes with state = \"static\"",
                        );
                    } else {
                        initial = Some(Initial::AsGiven);
                    }
                }
                Some(Some(_)) if has_body => {
                    let span = t.get("state").map_or(0..0, |i| i.span.clone());
                    ctx.error(
                        span,
                        "initial.state",
                        format!("state = \"static\" is {with_body}; expected \"as-given\" or \"relative-equilibrium\""),
                    );
                }
                Some(Some(_)) => {
                    let mut held = Some(Vec::new());
                    if let Some(h) = t.get("held") {
                        match &h.value {
                            Value::Array(items) => {
                                for (i, it) in items.iter().enumerate() {
                                    let field = format!("initial.held[{i}]");
                                    let idx = ctx.string_of(it, &field).and_then(|n| {
                                        node_ref(ctx, &n, &field, "only nodes can be held")
                                    });
                                    match (idx, held.as_mut()) {
                                        (Some(i), Some(v)) => v.push(i),
                                        _ => held = None,
                                    }
                                }
                            }
                            _ => {
                                let found = ctx.found(h);
                                ctx.error(
                                    h.span.clone(),
                                    "initial.held",
                                    format!("expected an array of node names, found {found}"),
                                );
                                held = None;
                            }
                        }
                    }
                    initial = held.map(|held| Initial::Static { held });
                }
                None => {}
            }
        }
    }

    // [solver]
    let mut solver = None;
    let mut t_end = None;
    match root.get("solver") {
        None => ctx.error(
            0..0,
            "solver.t_end",
            "missing table [solver]; expected at least t_end = <seconds>",
        ),
        Some(item) => {
            if let Some(t) = ctx.table(item, "solver".into(), SOLVER_KEYS) {
                let method = ctx
                    .choice(&t, "method", &["rkf45", "dopri5", "dop853"])
                    .map(|m| match m {
                        Some("dopri5") => Method::Dopri5,
                        Some("dop853") => Method::Dop853,
                        _ => Method::Rkf45,
                    });
                let error_norm = ctx
                    .choice(&t, "error_norm", &["max", "rms"])
                    .map(|m| match m {
                        Some("rms") => ErrorNorm::Rms,
                        _ => ErrorNorm::Max,
                    });
                let kinks = ctx
                    .choice(&t, "kinks", &["locate", "step-across"])
                    .map(|m| match m {
                        Some("step-across") => Kinks::StepAcross,
                        _ => Kinks::Locate,
                    });
                t_end = ctx.number(&t, "t_end", true, Bound::Positive);
                let atol = default(
                    &t,
                    "atol",
                    ctx.number(&t, "atol", false, Bound::Positive),
                    1e-12,
                );
                let rtol = default(
                    &t,
                    "rtol",
                    ctx.number(&t, "rtol", false, Bound::NonNegative),
                    1e-11,
                );
                let initial_step = ctx.number(&t, "initial_step", false, Bound::Positive);
                let initial_step_ok = t.get("initial_step").is_none() || initial_step.is_some();
                let min_step = ctx.number(&t, "min_step", false, Bound::Positive);
                let max_step = ctx.number(&t, "max_step", false, Bound::Positive);
                let max_steps = ctx.integer(&t, "max_steps", false, 1);
                let min_step = if t.get("min_step").is_some() {
                    min_step
                } else {
                    t_end.map(|te| 1e-14 * te.max(1.0))
                };
                let max_step = if t.get("max_step").is_some() {
                    max_step
                } else {
                    t_end
                };
                let max_steps = if t.get("max_steps").is_some() {
                    max_steps
                } else {
                    Some(100_000_000)
                };
                if let (Some(lo), Some(hi)) = (min_step, max_step) {
                    if lo > hi {
                        let key = if t.get("min_step").is_some() {
                            "min_step"
                        } else {
                            "max_step"
                        };
                        let span = t.get(key).map_or(0..0, |i| i.span.clone());
                        ctx.error(span, &t.field(key), format!("expected min_step <= max_step, found min_step = {lo} and max_step = {hi}"));
                    }
                }
                if let (
                    Some(method),
                    Some(error_norm),
                    Some(kinks),
                    Some(t_end),
                    Some(atol),
                    Some(rtol),
                    true,
                    Some(min_step),
                    Some(max_step),
                    Some(max_steps),
                ) = (
                    method,
                    error_norm,
                    kinks,
                    t_end,
                    atol,
                    rtol,
                    initial_step_ok,
                    min_step,
                    max_step,
                    max_steps,
                ) {
                    solver = Some(Solver {
                        method,
                        error_norm,
                        kinks,
                        t_end,
                        atol,
                        rtol,
                        initial_step,
                        min_step,
                        max_step,
                        max_steps: usize::try_from(max_steps).unwrap_or(usize::MAX),
                    });
                }
            }
        }
    }

    // [output]
    let mut output = None;
    let default_times = |te: f64| (0..5).map(|i| te * i as f64 / 4.0).collect::<Vec<_>>();
    let output_item = root.get("output");
    let out_tbl = match output_item {
        Some(item) => ctx.table(item, "output".into(), OUTPUT_KEYS),
        None => None,
    };
    if output_item.is_none() || out_tbl.is_some() {
        let (interval, shape_times, plots) = match &out_tbl {
            None => (
                t_end.map(|te| te / 100.0),
                t_end.map(default_times),
                Some(true),
            ),
            Some(t) => {
                let interval = ctx.number(t, "interval", false, Bound::Positive);
                let interval = if let Some(item) = t.get("interval") {
                    match (interval, t_end) {
                        (Some(dt), Some(te)) if te / dt > MAX_OUTPUT_SAMPLES => {
                            let found = ctx.found(item);
                            ctx.error(
                                item.span.clone(),
                                "output.interval",
                                format!(
                                    "expected at most {MAX_OUTPUT_SAMPLES:e} output samples, an interval of at least t_end / {MAX_OUTPUT_SAMPLES:e} = {:e} s, found {found}",
                                    te / MAX_OUTPUT_SAMPLES
                                ),
                            );
                            None
                        }
                        _ => interval,
                    }
                } else {
                    t_end.map(|te| te / 100.0)
                };
                let shape_times = match t.get("shape_times") {
                    None => t_end.map(default_times),
                    Some(item) => shape_times(ctx, item, t_end),
                };
                let plots = ctx.boolean(t, "plots").map(|b| b.unwrap_or(true));
                (interval, shape_times, plots)
            }
        };
        let nodes = match &out_tbl {
            None => Some(NodeSelection::default()),
            Some(t) => {
                let names = match t.get("nodes") {
                    None => Some(None),
                    Some(item) => output_nodes(ctx, item, &points_by_name, &tethers).map(Some),
                };
                let stride = match t.get("interior_stride") {
                    None => Some(1),
                    Some(_) => ctx
                        .integer(t, "interior_stride", false, 1)
                        .map(|k| usize::try_from(k).unwrap_or(usize::MAX)),
                };
                names
                    .zip(stride)
                    .map(|(names, interior_stride)| NodeSelection {
                        names,
                        interior_stride,
                    })
            }
        };
        if let (Some(interval), Some(shape_times), Some(plots), Some(nodes)) =
            (interval, shape_times, plots, nodes)
        {
            output = Some(Output {
                interval,
                shape_times,
                plots,
                nodes,
            });
        }
    }

    // Masses after lumping, as far as they are known.
    let n_points = anchors.len() + nodes.len();
    let n_attachments = bodies.first().map_or(0, |b| b.attachments.len());
    let mut lumped: Vec<Option<f64>> = anchors
        .iter()
        .map(|_| Some(0.0))
        .chain(nodes.iter().map(|n| n.mass))
        .chain((0..n_attachments).map(|_| Some(0.0)))
        .collect();
    for t in &tethers {
        if let Some(d) = &t.deployer {
            // Half a nominal element at the far end; the deployer's end
            // holds the store.
            let far = match d.at {
                deployer::End::From => t.to,
                deployer::End::To => t.from,
            };
            let half = t
                .mass_per_length
                .zip(d.element_length)
                .map(|(m, l)| m * l / 2.0);
            if let Some(end) = far {
                lumped[end] = lumped[end].zip(half).map(|(a, b)| a + b);
            }
            continue;
        }
        let element_mass = match (t.mass_per_length, t.rest_length, t.elements) {
            (Some(m), Some(l), Some(n)) => Some(m * l / n as f64),
            _ => None,
        };
        for end in [t.from, t.to].into_iter().flatten() {
            lumped[end] = lumped[end].zip(element_mass).map(|(a, b)| a + b / 2.0);
        }
    }
    let free_node = |p: usize| {
        p >= n_anchors
            && p < n_points
            && matches!(nodes[p - n_anchors].constraint, Some(Constraint::Free))
    };
    deployer_checks(
        ctx, &tethers, n_anchors, n_points, has_body, t_end, &free_node,
    );
    let static_start = matches!(initial, Some(Initial::Static { .. }));
    let orbit_start = matches!(initial, Some(Initial::RelativeEquilibrium));
    for d in tethers.iter().filter_map(|t| t.deployer.as_ref()) {
        d.check_start(ctx, static_start, orbit_start);
    }
    for (i, n) in nodes.iter().enumerate() {
        let free = matches!(
            n.constraint,
            Some(Constraint::Free | Constraint::Line(_) | Constraint::Plane(_))
        );
        if free && lumped[n_anchors + i] == Some(0.0) {
            let span = n.mass_span.clone().unwrap_or(n.head.clone());
            let nm = n.name.as_ref().map_or("?".to_string(), |x| x.name.clone());
            ctx.error(
                span,
                &join(&n.path, "mass"),
                format!("node {nm} has no mass: give it a mass or a tether with mass"),
            );
        }
    }
    // Something must move.
    let fixed_nodes_known = nodes.iter().all(|n| n.constraint.is_some());
    let elements_known = tethers
        .iter()
        .all(|t| t.elements.is_some() || t.deployer.is_some());
    if fixed_nodes_known && elements_known && model_name.is_some() && !has_body {
        let moving = nodes
            .iter()
            .filter(|n| !matches!(n.constraint, Some(Constraint::Fixed)))
            .count()
            + tethers
                .iter()
                // A deploying tether's nodes move (and are born).
                .map(|t| {
                    if t.deployer.is_some() {
                        1
                    } else {
                        t.elements.unwrap_or(1) - 1
                    }
                })
                .sum::<usize>();
        if moving == 0 {
            ctx.error(model_head.clone(), "model", "the model has no degrees of freedom: expected at least one node or tether interior that is not fixed");
        }
    }
    // The body's mass matrix about its reference point O holds J_c + m|c|²
    // terms, and inverting it takes the m|c|² back out: when that dwarfs
    // the inertia about the centre of mass (tether mass lumped at the
    // attachments included), the inverse is lost to rounding.
    if let Some(b) = bodies.first() {
        let lumps: Option<Vec<(f64, [f64; 3])>> = b
            .attachments
            .iter()
            .enumerate()
            .map(|(k, a)| Some((lumped[n_points + k]?, a.offset?)))
            .collect();
        if let (Some(m_b), Some(c_b), Some(j_b), Some(lumps)) =
            (b.mass, b.centre_of_mass, b.inertia, lumps)
        {
            let (mass, c, jc) = body::with_lumps(m_b, c_b, j_b, &lumps);
            let far = mass * (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
            let smallest = body::eigenvalues(jc)[0];
            if far.is_nan() || far > MAX_BODY_OFFSET_RATIO * smallest {
                let head = b.head.clone();
                let path = b.path.clone();
                ctx.error(
                    head,
                    &path,
                    format!(
                        "the mass matrix about the reference point is singular to working precision: with the tether mass lumped at the attachments, m|c|² = {far:.3e} kg m² (mass {mass:.3e} kg, centre of mass {:.3e} m from the reference point) against a smallest principal moment of {smallest:.3e} kg m² about the centre of mass; expected at most {MAX_BODY_OFFSET_RATIO:e} times it (a reference point nearer the centre of mass, or lighter tethers)",
                        (far / mass).sqrt()
                    ),
                );
            }
        }
    }

    if !ctx.errors.is_empty() {
        return None;
    }
    let expanded = expand(Parts {
        name: model_name?.name,
        source: name_of_file.to_string(),
        spec_hash: fingerprint(text),
        dimensions: dim?,
        gravity: gravity?,
        anchors,
        nodes,
        tethers,
        forces,
        initial: initial?,
        solver: solver?,
        output: output?,
        formulation: formulation?,
        body: bodies.into_iter().next(),
    });
    if expanded.is_none() {
        ctx.error(
            0..0,
            "model",
            "internal error: the spec passed validation but could not be expanded",
        );
    }
    expanded
}

/// A tether quantity given exactly one way: `with_area` (a material value
/// times `area`) or `direct`. Reports both or neither; returns `direct_value`
/// when `direct` is the one given (the caller multiplies the other by area).
fn one_way(
    ctx: &mut Ctx,
    t: &Tbl,
    head: &Range<usize>,
    with_area: &str,
    direct: &str,
    direct_value: Option<f64>,
    unit: &str,
) -> Option<f64> {
    match (t.get(with_area).is_some(), t.get(direct).is_some()) {
        (true, true) => {
            let span = t.key_span(direct).unwrap_or(head.clone());
            ctx.error(
                span,
                &t.field(direct),
                format!("expected either {with_area} (with area) or {direct}, not both"),
            );
            None
        }
        (false, false) => {
            ctx.error(
                head.clone(),
                &t.field(direct),
                format!("missing; expected {with_area} (with area) or {direct} ({unit})"),
            );
            None
        }
        (false, true) => direct_value,
        (true, false) => None,
    }
}

fn tbl(item: &Item, path: String) -> Tbl<'_> {
    match &item.value {
        Value::Table(entries) => Tbl {
            entries,
            span: item.span.clone(),
            path,
        },
        _ => Tbl {
            entries: &[],
            span: item.span.clone(),
            path,
        },
    }
}

fn default(t: &Tbl, key: &str, read: Option<f64>, value: f64) -> Option<f64> {
    if t.get(key).is_some() {
        read
    } else {
        Some(value)
    }
}

fn known(names: &[String]) -> String {
    if names.is_empty() {
        "(none declared)".to_string()
    } else {
        names.join(", ")
    }
}

fn shape_times(ctx: &mut Ctx, item: &Item, t_end: Option<f64>) -> Option<Vec<f64>> {
    let Value::Array(items) = &item.value else {
        let found = ctx.found(item);
        ctx.error(
            item.span.clone(),
            "output.shape_times",
            format!("expected an array of times (s), found {found}"),
        );
        return None;
    };
    let mut out = Some(Vec::new());
    for (i, it) in items.iter().enumerate() {
        let field = format!("output.shape_times[{i}]");
        let x = ctx.number_of(it, &field, Bound::Any);
        let x = match (x, t_end) {
            (Some(x), Some(te)) if !(0.0..=te).contains(&x) => {
                let found = ctx.found(it);
                ctx.error(
                    it.span.clone(),
                    &field,
                    format!("expected a time in [0, t_end] = [0, {te}], found {found}"),
                );
                None
            }
            (x, _) => x,
        };
        match (x, out.as_mut()) {
            (Some(x), Some(v)) => v.push(x),
            _ => out = None,
        }
    }
    out
}

/// The largest `k` of a tether's interior nodes `<tether>[k]` (0: none),
/// if its numbers are known: `elements − 1`, or for a deploying tether the
/// material nodes it can ever have, ⌊rest_length / element_length⌋ as its
/// expansion counts them.
fn last_interior(t: &TetherSpec) -> Option<usize> {
    match &t.deployer {
        None => t.elements.map(|e| e.saturating_sub(1)),
        Some(d) => Some((t.rest_length? / d.element_length?).floor() as usize),
    }
}

/// `[output] nodes`: names of points (anchors, nodes, body attachments,
/// interior nodes `<tether>[k]`) and tethers, as `nodes.csv` and `tros check`
/// name them. Every bad entry is reported; names that cannot be checked
/// because their tether is itself wrong are skipped without a second error.
fn output_nodes(
    ctx: &mut Ctx,
    item: &Item,
    points_by_name: &HashMap<String, usize>,
    tethers: &[TetherSpec],
) -> Option<Vec<NodeRef>> {
    let Value::Array(items) = &item.value else {
        let found = ctx.found(item);
        ctx.error(
            item.span.clone(),
            "output.nodes",
            format!("expected an array of point or tether names, found {found}"),
        );
        return None;
    };
    let tether_index = |name: &str| {
        tethers
            .iter()
            .position(|t| t.name.as_ref().is_some_and(|n| n.name == name))
    };
    let point_name = |i: usize| {
        points_by_name
            .iter()
            .find(|(_, &j)| j == i)
            .map_or("?".to_string(), |(n, _)| n.clone())
    };
    let interior_range = |name: &str, last: usize, deploying: bool| match (last, deploying) {
        (0, false) => format!("tether {name} has no interior nodes (elements = 1)"),
        (0, true) => format!("tether {name} can deploy no material node"),
        (1, false) => format!("tether {name} has one interior node, {name}[1]"),
        (_, false) => format!("tether {name} has the interior nodes {name}[1] … {name}[{last}]"),
        (_, true) => {
            format!("tether {name} deploys at most the material nodes {name}[1] … {name}[{last}]")
        }
    };
    let mut out = Some(Vec::new());
    for (i, it) in items.iter().enumerate() {
        let field = format!("output.nodes[{i}]");
        let Some(n) = ctx.string_of(it, &field) else {
            out = None;
            continue;
        };
        let resolved = if let Some(&p) = points_by_name.get(&n.name) {
            Some(NodeRef::Point(p))
        } else if let Some(t) = tether_index(&n.name) {
            Some(NodeRef::Tether(t))
        } else if let Some((t, k)) = n
            .name
            .strip_suffix(']')
            .and_then(|s| s.split_once('['))
            .and_then(|(tn, k)| Some((tether_index(tn)?, k)))
        {
            let spec = &tethers[t];
            let tname = spec.name.as_ref().map_or("?", |x| x.name.as_str());
            // The name as nodes.csv writes it: decimal digits, no leading 0.
            let k = k.parse::<usize>().ok().filter(|v| v.to_string() == k);
            let Some(last) = last_interior(spec) else {
                // its `elements` (or deployer) is wrong, and said so
                out = None;
                continue;
            };
            match k {
                Some(k) if (1..=last).contains(&k) => Some(NodeRef::Interior { tether: t, k }),
                k => {
                    // k = 0 (and k = n of a fixed tether) are its end points
                    let far = spec.deployer.as_ref().map(|d| match d.at {
                        deployer::End::From => spec.to,
                        deployer::End::To => spec.from,
                    });
                    let end = match (k, far) {
                        (Some(0), Some(far)) => far.map(|p| ("far", point_name(p))),
                        (Some(0), None) => spec.from.map(|p| ("from", point_name(p))),
                        (Some(k), None) if k == last + 1 => spec.to.map(|p| ("to", point_name(p))),
                        _ => None,
                    };
                    let hint = match end {
                        Some((which, p)) => {
                            format!(" (\"{}\" is its `{which}` end: name it \"{p}\")", n.name)
                        }
                        None => String::new(),
                    };
                    ctx.error(
                        n.span.clone(),
                        &field,
                        format!(
                            "{}; found \"{}\"{hint}",
                            interior_range(tname, last, spec.deployer.is_some()),
                            n.name
                        ),
                    );
                    None
                }
            }
        } else {
            let mut known: Vec<String> = {
                let mut v: Vec<(&String, &usize)> = points_by_name.iter().collect();
                v.sort_by_key(|(_, &i)| i);
                v.into_iter().map(|(n, _)| n.clone()).collect()
            };
            for t in tethers {
                if let Some(name) = &t.name {
                    known.push(name.name.clone());
                    match last_interior(t) {
                        Some(1) => known.push(format!("{}[1]", name.name)),
                        Some(last) if last > 1 => {
                            known.push(format!("{0}[1] … {0}[{last}]", name.name))
                        }
                        _ => {}
                    }
                }
            }
            ctx.error(
                n.span.clone(),
                &field,
                format!(
                    "no point or tether is named \"{}\"; expected an anchor, node, body attachment <body>.<attachment>, tether (all its points) or interior node <tether>[k]; known: {}",
                    n.name,
                    known.join(", ")
                ),
            );
            None
        };
        match (resolved, out.as_mut()) {
            (Some(r), Some(v)) => v.push(r),
            _ => out = None,
        }
    }
    out
}

/// `constraint = "fixed" | { line = [...] } | { plane = [...] }`.
fn constraint(ctx: &mut Ctx, item: &Item, field: &str, dim: Option<usize>) -> Option<Constraint> {
    const EXPECTED: &str = "expected \"fixed\", { line = [direction] } or { plane = [normal] }";
    match &item.value {
        Value::String(s) if s == "fixed" => Some(Constraint::Fixed),
        Value::Table(_) => {
            let t = ctx.table(item, field.to_string(), CONSTRAINT_KEYS)?;
            let known: Vec<&(Key, Item)> = t
                .entries
                .iter()
                .filter(|(k, _)| CONSTRAINT_KEYS.contains(&k.name.as_str()))
                .collect();
            match known.as_slice() {
                [] => {
                    if t.entries.is_empty() {
                        ctx.error(item.span.clone(), field, EXPECTED);
                    }
                    None
                }
                [(k, v)] => {
                    let f = t.field(&k.name);
                    if k.name == "plane" && dim == Some(2) {
                        ctx.error(k.span.clone(), &f, "a plane constraint needs dimensions = 3; expected { line = [dx, dy] } in 2D");
                        return None;
                    }
                    let d = ctx.vector_of(v, &f, dim)?;
                    let norm = d.iter().map(|x| x * x).sum::<f64>().sqrt();
                    if norm == 0.0 || !norm.is_finite() {
                        let what = if k.name == "line" {
                            "direction"
                        } else {
                            "normal"
                        };
                        let found = ctx.found(v);
                        ctx.error(
                            v.span.clone(),
                            &f,
                            format!("expected a nonzero {what}, found {found}"),
                        );
                        return None;
                    }
                    let unit: Vec<f64> = d.iter().map(|x| x / norm).collect();
                    Some(if k.name == "line" {
                        Constraint::Line(unit)
                    } else {
                        Constraint::Plane(unit)
                    })
                }
                [_, (k, _), ..] => {
                    ctx.error(
                        k.span.clone(),
                        &t.field(&k.name),
                        "expected one of line or plane, not both",
                    );
                    None
                }
            }
        }
        _ => {
            let found = ctx.found(item);
            ctx.error(
                item.span.clone(),
                field,
                format!("{EXPECTED}, found {found}"),
            );
            None
        }
    }
}

/// Two unit vectors spanning the plane with unit normal `n` (3D): `e1` from
/// the coordinate axis least aligned with `n` (first on ties), `e2 = n × e1`.
pub(crate) fn plane_basis(n: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut axis = 0;
    for i in 1..3 {
        if n[i].abs() < n[axis].abs() {
            axis = i;
        }
    }
    let mut a = [0.0; 3];
    a[axis] = 1.0;
    let an = n[axis];
    let mut e1: Vec<f64> = (0..3).map(|i| a[i] - an * n[i]).collect();
    let len = e1.iter().map(|x| x * x).sum::<f64>().sqrt();
    e1.iter_mut().for_each(|x| *x /= len);
    let e2 = vec![
        n[1] * e1[2] - n[2] * e1[1],
        n[2] * e1[0] - n[0] * e1[2],
        n[0] * e1[1] - n[1] * e1[0],
    ];
    (e1, e2)
}

struct Parts {
    name: String,
    source: String,
    spec_hash: String,
    dimensions: usize,
    gravity: Gravity,
    anchors: Vec<AnchorSpec>,
    nodes: Vec<NodeSpec>,
    tethers: Vec<TetherSpec>,
    forces: Vec<ForceSpec>,
    initial: Initial,
    solver: Solver,
    output: Output,
    formulation: Formulation,
    body: Option<BodySpec>,
}

/// Expands a valid spec: points, lumped masses, elements, dof layout.
fn expand(p: Parts) -> Option<System> {
    let dim = p.dimensions;
    let mut points = Vec::new();
    for a in &p.anchors {
        points.push(Point {
            name: a.name.as_ref()?.name.clone(),
            mass: 0.0,
            position: a.position.clone()?,
            velocity: vec![0.0; dim],
            kind: PointKind::Fixed,
            dof_offset: 0,
            origin: PointOrigin::Anchor,
        });
    }
    for n in &p.nodes {
        let position = n.position.clone()?;
        let kind = match n.constraint.as_ref()? {
            Constraint::Free => PointKind::Free,
            Constraint::Fixed => PointKind::Fixed,
            Constraint::Line(d) => PointKind::Line {
                origin: position.clone(),
                direction: d.clone(),
            },
            Constraint::Plane(normal) => {
                let (e1, e2) = plane_basis(normal);
                PointKind::Plane {
                    origin: position.clone(),
                    e1,
                    e2,
                }
            }
        };
        points.push(Point {
            name: n.name.as_ref()?.name.clone(),
            mass: n.mass?,
            position,
            velocity: n.velocity.clone()?,
            kind,
            dof_offset: 0,
            origin: PointOrigin::Node,
        });
    }
    // The body's attachment points, at their initial inertial place and
    // velocity X = R₀ + Λᵀ p, Ẋ = Ṙ₀ + Λᵀ (ω × p).
    let attachments_start = points.len();
    if let Some(b) = &p.body {
        let motion = b.motion.as_ref()?;
        let body_name = &b.name.as_ref()?.name;
        for (k, a) in b.attachments.iter().enumerate() {
            let offset = a.offset?;
            let (x, v) = motion.to_inertial(body::Axes::Body, offset, [0.0; 3])?;
            points.push(Point {
                name: format!("{body_name}.{}", a.name),
                mass: 0.0,
                position: x.to_vec(),
                velocity: v.to_vec(),
                kind: PointKind::Attached { body: 0, offset },
                dof_offset: 0,
                origin: PointOrigin::Attachment {
                    body: 0,
                    attachment: k,
                },
            });
        }
    }
    let attachments_end = points.len();
    let mut elements = Vec::new();
    let mut tethers = Vec::new();
    let mut deployers = Vec::new();
    for (ti, t) in p.tethers.iter().enumerate() {
        if let Some(d) = &t.deployer {
            let (deployer, tether) = deployer::expand(ti, t, d, &mut points, &mut elements)?;
            deployers.push(deployer);
            tethers.push(tether);
            continue;
        }
        let name = t.name.as_ref()?.name.clone();
        let (from, to, n) = (t.from?, t.to?, t.elements?);
        let (rest_length, ea, mass_per_length, law) =
            (t.rest_length?, t.ea?, t.mass_per_length?, t.law?);
        let element_mass = mass_per_length * rest_length / n as f64;
        let (xa, xb) = (points[from].position.clone(), points[to].position.clone());
        let (va, vb) = (points[from].velocity.clone(), points[to].velocity.clone());
        let lerp = |a: &[f64], b: &[f64], s: f64| {
            a.iter()
                .zip(b)
                .map(|(u, v)| u + s * (v - u))
                .collect::<Vec<_>>()
        };
        let interior_start = points.len();
        for k in 1..n {
            let s = k as f64 / n as f64;
            points.push(Point {
                name: format!("{name}[{k}]"),
                // Half of each of its two elements.
                mass: element_mass,
                position: lerp(&xa, &xb, s),
                velocity: lerp(&va, &vb, s),
                kind: PointKind::Free,
                dof_offset: 0,
                origin: PointOrigin::TetherInterior { tether: ti, k },
            });
        }
        points[from].mass += element_mass / 2.0;
        points[to].mass += element_mass / 2.0;
        let point_k = |k: usize| match k {
            0 => from,
            k if k == n => to,
            k => interior_start + k - 1,
        };
        let elements_start = elements.len();
        for k in 1..=n {
            elements.push(Element {
                name: format!("{name}#{k}"),
                tether: ti,
                a: point_k(k - 1),
                b: point_k(k),
                rest_length: rest_length / n as f64,
                ea,
                law,
            });
        }
        tethers.push(Tether {
            name,
            from,
            to,
            elements: elements_start..elements.len(),
            interior: interior_start..points.len(),
            rest_length,
            ea,
            mass_per_length,
            law,
        });
    }
    // A deploying tether's nodes come after every other point's, in
    // material order, so births and absorptions move no other unknown.
    let deployed = |i: usize| {
        deployers.iter().any(|d: &crate::deploy::Deployer| {
            (d.first_point..d.first_point + d.capacity).contains(&i)
        })
    };
    let mut n_dof = 0;
    for (i, pt) in points.iter_mut().enumerate() {
        let k = pt.kind.n_dof(dim);
        if k > 0 && !deployed(i) {
            pt.dof_offset = n_dof;
            n_dof += k;
        }
    }
    for d in &mut deployers {
        // A deployer at a node (a spacecraft as a point mass): E moves.
        let e = &points[d.exit];
        d.exit_dof = (e.kind.n_dof(dim) > 0).then_some(e.dof_offset);
        d.first_dof = n_dof;
        for k in 0..d.capacity {
            points[d.first_point + k].dof_offset = n_dof + k * dim;
        }
        n_dof += d.initial_nodes * dim;
    }
    // The body: its unknowns after every point's; the tether mass lumped at
    // its attachments folded into its mass properties.
    let mut bodies = Vec::new();
    let mut n_coords = n_dof;
    if let Some(b) = &p.body {
        let motion = b.motion.as_ref()?;
        let attitude = b.attitude?;
        let (m_b, c_b, j_b) = (b.mass?, b.centre_of_mass?, b.inertia?);
        let lumps: Vec<(f64, [f64; 3])> = points[attachments_start..attachments_end]
            .iter()
            .filter_map(|pt| match pt.kind {
                PointKind::Attached { offset, .. } => Some((pt.mass, offset)),
                _ => None,
            })
            .collect();
        let (mass, c, inertia) = body::with_lumps(m_b, c_b, j_b, &lumps);
        bodies.push(Body {
            name: b.name.as_ref()?.name.clone(),
            mass,
            centre_of_mass: c,
            inertia: [
                inertia[0][0],
                inertia[0][1],
                inertia[0][2],
                inertia[1][0],
                inertia[1][1],
                inertia[1][2],
                inertia[2][0],
                inertia[2][1],
                inertia[2][2],
            ],
            attachments: b
                .attachments
                .iter()
                .map(|a| Some((a.name.clone(), a.offset?)))
                .collect::<Option<Vec<_>>>()?,
            attitude,
            position: motion.position,
            velocity: motion.velocity,
            attitude_coords: b.attitude_coords.clone()?,
            angular_velocity: motion.omega,
            coord_offset: n_dof,
            dof_offset: n_dof,
        });
        n_coords = n_dof + 6 + attitude.n_coords() - 3;
        n_dof += 6;
        // A deploying body: the deployed nodes come before it.
        for d in &mut deployers {
            d.body_after = (3 + attitude.n_coords(), 6);
        }
    }
    // The exit element's rest length l₁ and the deployer's work W_dep
    // follow every other coordinate (docs/deployment.md, state layout).
    n_coords += 2 * deployers.len();
    let forces = p
        .forces
        .iter()
        .map(|f| {
            Some(ExternalForce {
                point: f.node?,
                force: f.value.clone()?,
            })
        })
        .collect::<Option<Vec<_>>>()?;
    Some(System {
        name: p.name,
        source: p.source,
        spec_hash: p.spec_hash,
        dimensions: dim,
        gravity: p.gravity,
        points,
        elements,
        tethers,
        forces,
        initial: p.initial,
        solver: p.solver,
        output: p.output,
        bodies,
        formulation: p.formulation,
        deployers,
        n_dof,
        n_coords,
    })
}

#[cfg(test)]
mod tests {
    /// A pinned tether with a payload; `extra` is appended to `[solver]`.
    fn spec(payload_mass: &str, extra: &str) -> String {
        format!(
            r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "ball"
mass = {payload_mass}
position = [1.0, 0.0]
[[tether]]
name = "rope"
from = "pin"
to = "ball"
elements = 2
rest_length = 1.0
axial_stiffness = 100.0
mass_per_length = 0.5
[solver]
t_end = 1.0
{extra}
"#
        )
    }

    fn messages(text: &str) -> Vec<String> {
        match crate::parse(text, "t.toml") {
            Ok(_) => Vec::new(),
            Err(e) => e.lines(),
        }
    }

    #[test]
    fn numbers_past_the_magnitude_limits_are_errors() {
        assert!(messages(&spec("1e50", "")).is_empty());
        assert!(messages(&spec("1e-50", "")).is_empty());
        assert!(messages(&spec("0.0", "")).is_empty(), "0 is a mass");
        assert_eq!(
            messages(&spec("1e308", "")),
            ["t.toml:9:8: node.ball.mass: expected a number of magnitude at most 1e50, found 1e308"]
        );
        assert_eq!(
            messages(&spec("1e-300", "")),
            ["t.toml:9:8: node.ball.mass: expected 0 or a number of at least 1e-50, found 1e-300"]
        );
        assert_eq!(
            messages(&spec("1.0", "atol = 1e-51")),
            ["t.toml:21:8: solver.atol: expected a number of at least 1e-50, found 1e-51"]
        );
        // Vectors have no lower limit (a tiny coordinate is not a divisor).
        let tiny = spec("1.0", "").replace("[1.0, 0.0]", "[1.0, 1e-300]");
        assert!(messages(&tiny).is_empty());
        let huge = spec("1.0", "").replace("[1.0, 0.0]", "[1.0, -1e51]");
        assert_eq!(
            messages(&huge),
            ["t.toml:10:18: node.ball.position[1]: expected a number of magnitude at most 1e50, found -1e51"]
        );
    }

    #[test]
    fn output_samples_are_bounded() {
        let ok = spec("1.0", "[output]\ninterval = 1e-7");
        assert!(messages(&ok).is_empty());
        let bad = spec("1.0", "[output]\ninterval = 1e-8");
        assert_eq!(
            messages(&bad),
            ["t.toml:22:12: output.interval: expected at most 1e7 output samples, an interval of at least t_end / 1e7 = 1e-7 s, found 1e-8"]
        );
    }

    #[test]
    fn a_flood_of_errors_is_listed_up_to_a_limit_and_renders() {
        // 20000 errors on one line: the line index keeps this fast, the
        // list stops at MAX_ERRORS, and labels far into the line (past
        // miette's u16 padding widths) are not drawn.
        let held: Vec<&str> = vec!["1"; 20_000];
        let text = spec("1.0", "").replace(
            "[solver]",
            &format!(
                "[initial]\nstate = \"static\"\nheld = [{}]\n[solver]",
                held.join(", ")
            ),
        );
        let e = crate::parse(&text, "t.toml").unwrap_err();
        assert_eq!(e.errors.len(), super::MAX_ERRORS + 1);
        let last = e.errors.last().unwrap();
        assert_eq!(
            last.message,
            "19000 more errors, not listed (only the first 1000 are)"
        );
        assert_eq!(e.errors[999].column, 9 + 999 * 3);
        let rendered = format!("{:?}", miette::Report::new(e));
        assert!(rendered.contains("initial.held[0]: expected a string, found 1"));
    }

    #[test]
    fn a_body_whose_mass_matrix_about_its_reference_point_is_singular_is_an_error() {
        let text = include_str!("../models/tethered-satellite-body-frame.toml");
        assert!(messages(text).is_empty());
        // The tether mass lumped at the boom tip outweighs the body by far:
        // m|c|² (~4 m² × the lump) against 300 kg m².
        let heavy = text.replace("density = 1440.0", "density = 1e30");
        let m = messages(&heavy);
        assert_eq!(m.len(), 1, "{m:?}");
        assert!(
            m[0].contains("body.sat: the mass matrix about the reference point is singular to working precision"),
            "{m:?}"
        );
        let fine = text.replace("density = 1440.0", "density = 1e6");
        assert!(messages(&fine).is_empty());
    }
}
