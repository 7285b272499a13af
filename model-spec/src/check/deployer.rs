//! `[tether.deployer]`: the exit of a deploying tether and its programme,
//! read with every mistake collected (the style of `check.rs`). What needs
//! the rest of the spec (the end kinds, the stored length, `t_end`) is
//! checked by [`DeployerSpec::check_against`].

use super::{Bound, Ctx, Tbl};
use crate::deploy::{monotone_slopes, piece_length, NominalField, Piece, Programme};
use crate::tree::{Item, Value};
use std::ops::Range;

pub(super) const DEPLOYER_KEYS: &[&str] = &[
    "at",
    "law",
    "exit",
    "element_length",
    "initial_length",
    "exit_softening",
    "exit_damping",
    "programme",
    "brake_force",
    "brake_coefficient",
    "inertia",
    "nominal_force",
    "position_gain",
    "rate_gain",
    "nominal_tension",
    "brake_only",
    "reel_inertia",
    "reel_radius",
    "reel_axis",
];
const MECHANISM_KEYS: &[&str] = &[
    "inertia",
    "nominal_force",
    "nominal_tension",
    "position_gain",
    "rate_gain",
    "brake_only",
];
const TENSION_KEYS: &[&str] = &["end_mass", "gravity", "orbit_rate"];
const PIECE_KEYS: &[&str] = &["rate", "exponential", "until", "table"];

/// Which end of the tether holds the deployer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum End {
    From,
    To,
}

pub(super) struct DeployerSpec {
    pub at: End,
    pub element_length: Option<f64>,
    pub initial_length: Option<f64>,
    pub exit_softening: Option<f64>,
    /// `None`: the default `√(EA μ)`, known once the tether is.
    pub exit_damping: Option<f64>,
    pub programme: Option<Vec<Piece>>,
    /// `law = "brake"`: `T₀` (N) and `k` (kg/m, default μ, which needs the
    /// tether: checked by [`deployer_checks`]).
    pub brake: Option<(Option<f64>, Option<f64>)>,
    /// `law = "mechanism"`.
    pub mechanism: Option<MechanismSpec>,
    /// `exit = "reel"`: `I_r` (kg m²) and `r_r` (m).
    pub reel: Option<(Option<f64>, Option<f64>)>,
    /// `reel_axis` (body axes; a reel at a body): `None` if absent,
    /// `Some(None)` if malformed.
    pub reel_axis: Option<Option<[f64; 3]>>,
    pub reel_axis_span: Range<usize>,
    /// Spans for errors found later.
    pub head: Range<usize>,
    pub at_span: Range<usize>,
    pub initial_span: Range<usize>,
    pub programme_span: Range<usize>,
    pub coefficient_span: Range<usize>,
    pub path: String,
}

/// Reads `[tether.deployer]` at `item` (path `path`).
pub(super) fn deployer(ctx: &mut Ctx, item: &Item, path: String) -> Option<DeployerSpec> {
    let t = ctx.table(item, path.clone(), DEPLOYER_KEYS)?;
    let head = ctx.head(&t.span);
    let at = match ctx.choice(&t, "at", &["from", "to"]) {
        Some(Some("to")) => End::To,
        _ => End::From,
    };
    let at_span = t.get("at").map_or(head.clone(), |i| i.span.clone());
    let span_of = |k: &str| t.get(k).map_or(head.clone(), |i| i.span.clone());
    let mut mechanism = false;
    let brake = match ctx.choice(&t, "law", &["kinematic", "brake", "mechanism"]) {
        Some(Some("mechanism")) => {
            mechanism = true;
            false
        }
        Some(Some("brake")) => true,
        Some(None) => {
            ctx.missing(
                &t,
                "law",
                "\"kinematic\" (s(t) prescribed by `programme`), \"brake\" (exit tension brake_force + brake_coefficient·u²) or \"mechanism\" (inertia·u̇ = N_exit − F_c, F_c a feedback around `programme`)",
            );
            false
        }
        _ => false,
    };
    let brake = brake.then(|| brake_law(ctx, &t));
    if brake.is_none() {
        for key in ["brake_force", "brake_coefficient"] {
            if let Some(span) = t.key_span(key) {
                ctx.error(
                    span,
                    &t.field(key),
                    "unused: only law = \"brake\" has a brake (a kinematic deployer pays out its programme, a mechanism has its own control force)",
                );
            }
        }
    }
    let is_reel = matches!(
        ctx.choice(&t, "exit", &["spool", "reel"]),
        Some(Some("reel"))
    );
    let mechanism = mechanism.then(|| mechanism_law(ctx, &t, is_reel));
    if mechanism.is_none() {
        for key in MECHANISM_KEYS {
            if let Some(span) = t.key_span(key) {
                ctx.error(
                    span,
                    &t.field(key),
                    "unused: only law = \"mechanism\" has an inertia and a feedback force",
                );
            }
        }
    }
    // A rotating reel: its inertia and radius, for a mechanism law (the
    // reel's spin follows from the tether's pull).
    let reel = if is_reel {
        if mechanism.is_none() {
            let span = t.get("exit").map_or(head.clone(), |i| i.span.clone());
            ctx.error(
                span,
                &t.field("exit"),
                "a rotating reel turns with the tether: expected law = \"mechanism\" with exit = \"reel\" (its inertia reel_inertia/reel_radius² and the tether on it follow the pull)",
            );
        }
        Some((
            ctx.number(&t, "reel_inertia", true, Bound::NonNegative),
            ctx.number(&t, "reel_radius", true, Bound::Positive),
        ))
    } else {
        for key in ["reel_inertia", "reel_radius", "reel_axis"] {
            if let Some(span) = t.key_span(key) {
                ctx.error(
                    span,
                    &t.field(key),
                    "unused: only exit = \"reel\" has a reel",
                );
            }
        }
        None
    };
    // The reel's axis (body axes): where it is needed is known with `at`.
    let reel_axis_span = t.get("reel_axis").map_or(head.clone(), |i| i.span.clone());
    let reel_axis = match super::body::vec3(ctx, &t, "reel_axis", "body axes") {
        Some(None) => None,
        Some(Some(a)) if a.iter().all(|c| *c == 0.0) => {
            ctx.error(
                reel_axis_span.clone(),
                &t.field("reel_axis"),
                "a reel's axis is a direction: expected a nonzero vector (body axes)",
            );
            Some(None)
        }
        Some(Some(a)) => {
            let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            Some(Some(a.map(|c| c / n)))
        }
        None => Some(None),
    };
    let element_length = ctx.number(&t, "element_length", true, Bound::Positive);
    let initial_length = ctx.number(&t, "initial_length", true, Bound::NonNegative);
    let initial_span = t
        .get("initial_length")
        .map_or(head.clone(), |i| i.span.clone());
    let mut exit_softening = ctx.number(&t, "exit_softening", false, Bound::Positive);
    if brake.is_some() {
        if let Some(span) = t.key_span("exit_softening") {
            ctx.error(
                span,
                &t.field("exit_softening"),
                "unused: a brake is a force boundary on the newest node and has no exit element to soften",
            );
            exit_softening = None;
        }
    }
    if let (Some(ls), Some(l)) = (exit_softening, element_length) {
        // The softening cubic p(l₁) is monotone for l_s ≤ 2l/3.
        if ls > 2.0 * l / 3.0 {
            let span = t
                .get("exit_softening")
                .map_or(head.clone(), |i| i.span.clone());
            ctx.error(
                span,
                &t.field("exit_softening"),
                format!("expected at most 2/3 of element_length = {l} m (the softened stiffness EA/p(l₁) must grow monotonically to EA/l), found {ls}"),
            );
            exit_softening = None;
        }
    }
    let exit_damping = ctx.number(&t, "exit_damping", false, Bound::NonNegative);
    if brake.is_some() {
        if let Some(span) = t.key_span("exit_damping") {
            ctx.error(
                span,
                &t.field("exit_damping"),
                "unused: a brake is a force boundary on the newest node and has no exit element to damp",
            );
        }
    }
    let programme_span = t.get("programme").map_or(head.clone(), |i| i.span.clone());
    let programme = match t.get("programme") {
        Some(_) if brake.is_some() => {
            ctx.error(
                programme_span.clone(),
                &t.field("programme"),
                "unused: a brake's payout follows from the motion (the exit tension is brake_force + brake_coefficient·u²); a programme is for law = \"kinematic\"",
            );
            None
        }
        None if brake.is_some() => None,
        Some(p) => pieces(ctx, p, &t.field("programme"), initial_length),
        None => {
            ctx.missing(
                &t,
                "programme",
                "an array of pieces, e.g. [{ rate = 1.5, until = 600.0 }]",
            );
            None
        }
    };
    let coefficient_span = span_of("brake_coefficient");
    Some(DeployerSpec {
        at,
        element_length,
        initial_length,
        exit_softening: exit_softening.or(element_length.map(|l| l / 4.0)),
        exit_damping,
        programme,
        brake,
        mechanism,
        reel,
        reel_axis,
        reel_axis_span,
        head,
        at_span,
        initial_span,
        programme_span,
        coefficient_span,
        path,
    })
}

/// `brake_force` (`T₀`, required) and `brake_coefficient` (`k`, optional)
/// of a brake law. `T₀ < 0` would push the tether out at rest.
fn brake_law(ctx: &mut Ctx, t: &Tbl) -> (Option<f64>, Option<f64>) {
    let mut force = ctx.number(t, "brake_force", true, Bound::Any);
    if let Some(f) = force.filter(|f| *f < 0.0) {
        let span = t.get("brake_force").map_or(0..0, |i| i.span.clone());
        ctx.error(
            span,
            &t.field("brake_force"),
            format!("a brake cannot push: expected T₀ >= 0 N (the exit tension is T₀ + k·u²), found {f}"),
        );
        force = None;
    }
    let coefficient = ctx.number(t, "brake_coefficient", false, Bound::Any);
    (force, coefficient)
}

/// A mechanism law's figures as read (`None` where wrong).
pub(super) struct MechanismSpec {
    /// `m₃` (kg).
    pub inertia: Option<f64>,
    /// `F_n`: a constant (default 0), or the programme's nominal tension.
    pub nominal: Option<NominalSpec>,
    /// `K_L`, `K_V`.
    pub position_gain: Option<f64>,
    pub rate_gain: Option<f64>,
    pub brake_only: Option<bool>,
}

pub(super) enum NominalSpec {
    Constant(f64),
    /// `end_mass` (`None`: the far end's, reduced with a node deployer's
    /// own mass) and the field.
    Tension(Option<f64>, NominalField),
}

/// `inertia` (`m₃ > 0`, required), `nominal_force` (`F_n`, N, default 0)
/// or `nominal_tension` (a table: `F_n` from the programme's nominal
/// tension), the gains `position_gain` (`K_L ≥ 0`, N/m) and `rate_gain`
/// (`K_V ≥ 0`, N·s/m), both default 0, and `brake_only` (default false)
/// of a mechanism law.
fn mechanism_law(ctx: &mut Ctx, t: &Tbl, reel: bool) -> MechanismSpec {
    // A reel's inertia is its own, I_r/r_r² (set in `expand`).
    let inertia = if reel {
        if let Some(span) = t.key_span("inertia") {
            ctx.error(
                span,
                &t.field("inertia"),
                "unused with exit = \"reel\": the mechanism's inertia is reel_inertia/reel_radius² and the tether wound on it",
            );
        }
        Some(0.0)
    } else {
        ctx.number(t, "inertia", true, Bound::Positive)
    };
    let constant = ctx.number(t, "nominal_force", false, Bound::Any);
    let nominal = match t.get("nominal_tension") {
        Some(item) => {
            if let Some(span) = t.key_span("nominal_force") {
                ctx.error(
                    span,
                    &t.field("nominal_force"),
                    "unused beside nominal_tension: F_n is either a constant (nominal_force) or the programme's nominal tension (nominal_tension), not both",
                );
            }
            nominal_tension(ctx, item, t.field("nominal_tension"))
        }
        None => constant
            .or(t.get("nominal_force").is_none().then_some(0.0))
            .map(NominalSpec::Constant),
    };
    MechanismSpec {
        inertia,
        nominal,
        position_gain: ctx
            .number(t, "position_gain", false, Bound::NonNegative)
            .or(Some(0.0)),
        rate_gain: ctx
            .number(t, "rate_gain", false, Bound::NonNegative)
            .or(Some(0.0)),
        brake_only: ctx.boolean(t, "brake_only").map(|b| b.unwrap_or(false)),
    }
}

/// `nominal_tension = { end_mass, gravity | orbit_rate }`: the tension the
/// nominal programme needs at the exit, in uniform gravity `g` along the
/// tether, in a circular orbit at rate `Ω`, or (neither) in free space.
fn nominal_tension(ctx: &mut Ctx, item: &Item, path: String) -> Option<NominalSpec> {
    let t = ctx.table(item, path, TENSION_KEYS)?;
    let end_mass = ctx.number(&t, "end_mass", false, Bound::Positive);
    let bad_mass = t.get("end_mass").is_some() && end_mass.is_none();
    let g = ctx.number(&t, "gravity", false, Bound::NonNegative);
    let w = ctx.number(&t, "orbit_rate", false, Bound::Positive);
    let field = match (t.get("gravity"), t.get("orbit_rate")) {
        (Some(_), Some(_)) => {
            let span = t.key_span("orbit_rate").unwrap_or(t.span.clone());
            ctx.error(
                span,
                &t.field("orbit_rate"),
                "unused beside gravity: expected one field, `gravity` (m/s², uniform along the tether) or `orbit_rate` (rad/s, a circular orbit's gravity gradient), or neither (free space)",
            );
            None
        }
        (Some(_), None) => g.map(NominalField::Gravity),
        (None, Some(_)) => w.map(NominalField::Orbit),
        (None, None) => Some(NominalField::Free),
    };
    if bad_mass {
        return None;
    }
    Some(NominalSpec::Tension(end_mass, field?))
}

/// The pieces of a programme, each starting where the one before ends.
fn pieces(ctx: &mut Ctx, item: &Item, field: &str, s0: Option<f64>) -> Option<Vec<Piece>> {
    let Value::Array(items) = &item.value else {
        let found = ctx.found(item);
        ctx.error(
            item.span.clone(),
            field,
            format!("expected an array of pieces such as {{ rate = 1.5, until = 600.0 }}, found {found}"),
        );
        return None;
    };
    if items.is_empty() {
        ctx.error(
            item.span.clone(),
            field,
            "expected at least one piece, e.g. { rate = 1.5, until = 600.0 }",
        );
        return None;
    }
    let mut out = Vec::new();
    let mut ok = true;
    // Where the programme is when the next piece starts (unknown after a
    // wrong piece).
    let mut start: Option<(f64, f64)> = s0.map(|s| (0.0, s));
    for (i, it) in items.iter().enumerate() {
        let path = format!("{field}[{i}]");
        let Some(t) = ctx.table(it, path.clone(), PIECE_KEYS) else {
            ok = false;
            start = None;
            continue;
        };
        match piece(ctx, &t, start) {
            Some(p) => {
                start = start.map(|a| (p.until(), piece_length(&p, a, p.until())));
                out.push(p);
            }
            None => {
                ok = false;
                start = None;
            }
        }
    }
    ok.then_some(out)
}

fn piece(ctx: &mut Ctx, t: &Tbl, start: Option<(f64, f64)>) -> Option<Piece> {
    let head = ctx.head(&t.span);
    let kinds: Vec<&str> = ["rate", "exponential", "table"]
        .into_iter()
        .filter(|k| t.get(k).is_some())
        .collect();
    if kinds.len() != 1 {
        let found = if kinds.is_empty() {
            "none".to_string()
        } else {
            kinds.join(" and ")
        };
        ctx.error(
            head,
            &t.path,
            format!("expected exactly one of `rate` (m/s), `exponential` (1/s: ṡ = c·s) or `table` ([[t, s], …]), found {found}"),
        );
        return None;
    }
    let t_start = start.map(|s| s.0);
    if kinds[0] == "table" {
        if let Some(span) = t.key_span("until") {
            ctx.error(
                span,
                &t.field("until"),
                "unused: a table ends at its last time",
            );
        }
        return table(ctx, t, start);
    }
    let until = ctx.number(t, "until", true, Bound::Positive);
    if let (Some(u), Some(ts)) = (until, t_start) {
        if u <= ts {
            let span = t.get("until").map_or(head.clone(), |i| i.span.clone());
            ctx.error(
                span,
                &t.field("until"),
                format!("expected a time after the piece's start, t = {ts} s, found {u}"),
            );
            return None;
        }
    }
    if kinds[0] == "rate" {
        let rate = ctx.number(t, "rate", true, Bound::Any)?;
        Some(Piece::Rate {
            until: until?,
            rate,
        })
    } else {
        let coefficient = ctx.number(t, "exponential", true, Bound::Any)?;
        if let Some((_, s)) = start {
            if s <= 0.0 && coefficient != 0.0 {
                let span = t
                    .get("exponential")
                    .map_or(head.clone(), |i| i.span.clone());
                ctx.error(
                    span,
                    &t.field("exponential"),
                    "an exponential piece cannot start from a deployed length of 0: expected a `rate` piece first",
                );
                return None;
            }
        }
        Some(Piece::Exponential {
            until: until?,
            coefficient,
        })
    }
}

fn table(ctx: &mut Ctx, t: &Tbl, start: Option<(f64, f64)>) -> Option<Piece> {
    let item = t.get("table")?;
    let field = t.field("table");
    let Value::Array(rows) = &item.value else {
        let found = ctx.found(item);
        ctx.error(
            item.span.clone(),
            &field,
            format!("expected an array of [t, s] pairs, found {found}"),
        );
        return None;
    };
    if rows.len() < 2 {
        ctx.error(
            item.span.clone(),
            &field,
            "expected at least two [t, s] pairs",
        );
        return None;
    }
    let (mut times, mut lengths) = (Vec::new(), Vec::new());
    let mut ok = true;
    for (i, r) in rows.iter().enumerate() {
        let f = format!("{field}[{i}]");
        match ctx.vector_of(r, &f, Some(2)) {
            Some(v) => {
                if let Some(&last) = times.last() {
                    if v[0] <= last {
                        ctx.error(
                            r.span.clone(),
                            &f,
                            format!("expected times in increasing order: t = {} s is not after {last} s", v[0]),
                        );
                        ok = false;
                    }
                }
                if v[1] < 0.0 {
                    ctx.error(
                        r.span.clone(),
                        &f,
                        format!("expected a deployed length >= 0, found {}", v[1]),
                    );
                    ok = false;
                }
                times.push(v[0]);
                lengths.push(v[1]);
            }
            None => ok = false,
        }
    }
    if !ok {
        return None;
    }
    if let Some((ts, ss)) = start {
        let first = &rows[0];
        if times[0] != ts {
            ctx.error(
                first.span.clone(),
                &format!("{field}[0]"),
                format!(
                    "expected the table to start where its piece does, at t = {ts} s, found t = {}",
                    times[0]
                ),
            );
            return None;
        }
        // The programme is continuous: a table must pick up the length reached.
        if (lengths[0] - ss).abs() > 1e-9 * ss.abs().max(1.0) {
            ctx.error(
                first.span.clone(),
                &format!("{field}[0]"),
                format!("expected the deployed length reached at t = {ts} s, s = {ss} m (the programme is continuous), found {}", lengths[0]),
            );
            return None;
        }
    }
    let slopes = monotone_slopes(&times, &lengths);
    Some(Piece::Table {
        times,
        lengths,
        slopes,
    })
}

impl DeployerSpec {
    /// A brake cannot start from statics: holding the tether at rest is
    /// not in its law.
    pub(super) fn check_start(&self, ctx: &mut Ctx, static_start: bool, orbit_start: bool) {
        if orbit_start {
            ctx.error(
                self.head.clone(),
                &self.path,
                "a deploying tether starts from a given state: it has no relative equilibrium while it pays out (expected initial.state = \"as-given\")",
            );
        }
        if self.brake.is_some() && static_start {
            ctx.error(
                self.head.clone(),
                &format!("{}.law", self.path),
                "a brake starts from a given state: initial.state = \"static\" would need it to hold the tether at rest, which its law T₀ + k·u² does not describe (expected initial.state = \"as-given\")",
            );
        }
    }

    /// The checks that need the rest of the tether and the run: the stored
    /// length against the programme over `[0, t_end]`, and the element
    /// length against the whole tether.
    pub(super) fn check_against(
        &self,
        ctx: &mut Ctx,
        total_length: Option<f64>,
        t_end: Option<f64>,
    ) -> bool {
        let mut ok = true;
        let Some(total) = total_length else {
            return false;
        };
        if let Some(l) = self.element_length {
            // A bound on the expansion (every node the tether can have is a
            // point), as `elements` has.
            let most = super::MAX_ELEMENTS as f64;
            if total / l > most {
                ctx.error(
                    self.head.clone(),
                    &format!("{}.element_length", self.path),
                    format!("expected at most {most:e} nodes on the whole tether: an element_length of at least rest_length / {most:e} = {:e} m, found {l:e}", total / most),
                );
                return false;
            }
            if l > total {
                ctx.error(
                    self.head.clone(),
                    &format!("{}.element_length", self.path),
                    format!("expected at most the tether's rest_length = {total} m, found {l}"),
                );
                ok = false;
            }
        }
        if let Some(s0) = self.initial_length {
            if s0 > total {
                ctx.error(
                    self.initial_span.clone(),
                    &format!("{}.initial_length", self.path),
                    format!("expected at most the tether's rest_length = {total} m (deployed and stored), found {s0}"),
                );
                return false;
            }
        }
        if let (Some(s0), Some(pieces), Some(t_end)) = (self.initial_length, &self.programme, t_end)
        {
            let p = Programme::new(s0, pieces.clone());
            let ((t_lo, lo), (t_hi, hi)) = p.extremes(t_end);
            // A node born at s = k·l carries [k l − l/2, k l + l/2] of the
            // tether, so the last half element never leaves the store.
            let most = total - self.element_length.unwrap_or(0.0) / 2.0;
            if hi > most * (1.0 + 1e-12) {
                ctx.error(
                    self.programme_span.clone(),
                    &format!("{}.programme", self.path),
                    format!("the programme asks for s = {hi} m at t = {t_hi} s, more tether than is stored: the tether's rest_length (deployed and stored) is {total} m, of which at most {most} m can be deployed (each node carries an element_length of tether centred on it, so the last half element stays in the store)"),
                );
                ok = false;
            }
            if lo <= 0.0 {
                ctx.error(
                    self.programme_span.clone(),
                    &format!("{}.programme", self.path),
                    format!("the programme retrieves the whole tether (s = {lo} m at t = {t_lo} s): expected a deployed length > 0 until solver.t_end = {t_end} s"),
                );
                ok = false;
            }
        }
        ok
    }
}

/// A sub-table reader for `[[tether]]` entries (kept here so `check.rs`
/// only calls in).
pub(super) fn read(ctx: &mut Ctx, t: &Tbl) -> Option<Option<DeployerSpec>> {
    match t.get("deployer") {
        None => Some(None),
        Some(item) => deployer(ctx, item, t.field("deployer")).map(Some),
    }
}

/// The checks of every deployer against the rest of the spec: where it
/// sits, what the tether is made of, how the run starts and what the
/// programme asks for.
pub(super) fn deployer_checks(
    ctx: &mut Ctx,
    tethers: &[super::TetherSpec],
    n_anchors: usize,
    n_points: usize,
    has_body: bool,
    t_end: Option<f64>,
    free_node: &dyn Fn(usize) -> bool,
) {
    let mut seen = false;
    for t in tethers {
        let Some(d) = &t.deployer else { continue };
        let field = |k: &str| format!("{}.{k}", d.path);
        if seen {
            ctx.error(
                d.head.clone(),
                &d.path,
                "a second deploying tether: one per model for now (docs/deployment.md)",
            );
        }
        seen = true;
        let exit = match d.at {
            End::From => t.from,
            End::To => t.to,
        };
        // With a body, the deployer is the body (its attachment is `E`,
        // the store part of its mass properties); attachments are the
        // points after the anchors and nodes.
        let at_body = exit.is_some_and(|p| p >= n_points);
        if has_body && exit.is_some() && !at_body {
            ctx.error(
                d.at_span.clone(),
                &field("at"),
                "in a model with a body the deployer is the body: expected `at` to name the end of the tether at one of the body's attachments",
            );
        }
        // A reel at a body spins about an axis fixed in it: its spin is
        // part of the body's angular momentum. Elsewhere there is no
        // attitude to take it.
        if d.reel.is_some() {
            match (at_body, &d.reel_axis) {
                (true, None) => ctx.error(
                    d.head.clone(),
                    &field("reel_axis"),
                    "a rotating reel at a body spins about an axis fixed in the body, and its spin torques the body: expected reel_axis = [x, y, z] (body axes; payout turns the reel positively about it)",
                ),
                (false, Some(_)) => ctx.error(
                    d.reel_axis_span.clone(),
                    &field("reel_axis"),
                    "unused: only a reel at a body has an axis (at an anchor or a point mass there is no attitude for its spin to turn)",
                ),
                _ => {}
            }
        }
        // At an anchor, or at a free node: a spacecraft as a point mass
        // carrying the store (a node on a line or plane would need the
        // store's mass in a constrained block: not built).
        if let Some(p) = exit {
            if (n_anchors..n_points).contains(&p) && !free_node(p) {
                ctx.error(
                    d.at_span.clone(),
                    &field("at"),
                    "a deployer must be at an anchor or at a free node (a spacecraft as a point mass), and this end of the tether is a constrained node: expected `at` to name an anchor's or a free node's end (\"from\" or \"to\")",
                );
            }
        }
        let far = match d.at {
            End::From => t.to,
            End::To => t.from,
        };
        // The exit element's far end is a node's coordinates while no node
        // is deployed.
        if let Some(p) = far {
            if !free_node(p) {
                ctx.error(
                    t.head.clone(),
                    &d.path,
                    "the far end of a deploying tether (the end without the deployer) must be a free node, such as a load or an end mass: it is an anchor or a constrained node",
                );
            }
        }
        if t.mass_per_length == Some(0.0) {
            ctx.error(
                t.head.clone(),
                &d.path,
                "a deploying tether needs mass: its nodes are born with μ·element_length each (expected mass_per_length > 0 or a density)",
            );
        }
        if let (Some((_, k)), Some(mu)) = (d.brake, t.mass_per_length) {
            // The mechanism's force is the tension less the momentum given
            // to the material it releases from rest: T₀ + (k − μ)u².
            if let Some(k) = k.filter(|&k| k < mu) {
                ctx.error(
                    d.coefficient_span.clone(),
                    &field("brake_coefficient"),
                    format!("a brake cannot push: expected at least the tether's mass_per_length μ = {mu} kg/m (the brake's own force is T₀ + (k − μ)·u², negative at speed for k < μ), found {k}"),
                );
            }
        }
        d.check_against(ctx, t.rest_length, t_end);
    }
}

/// Expands a deploying tether: its material nodes (all it can ever have,
/// named `<tether>[k]` from the far end; those not yet born wait at the
/// exit), its nominal elements `<tether>#k` and its exit element
/// `<tether>#exit`. Dof offsets are set by the caller.
pub(super) fn expand(
    ti: usize,
    t: &super::TetherSpec,
    d: &DeployerSpec,
    points: &mut Vec<crate::system::Point>,
    elements: &mut Vec<crate::system::Element>,
) -> Option<(crate::deploy::Deployer, crate::system::Tether)> {
    use crate::deploy::{Deployer, DeployerLaw, ExitKind, NominalForce, NominalTension};
    use crate::system::{Element, Point, PointKind, PointOrigin, Tether};
    let name = t.name.as_ref()?.name.clone();
    let (from, to) = (t.from?, t.to?);
    let (exit, far) = match d.at {
        End::From => (from, to),
        End::To => (to, from),
    };
    let (total, ea, mu, law) = (t.rest_length?, t.ea?, t.mass_per_length?, t.law?);
    let (l, s0) = (d.element_length?, d.initial_length?);
    // Node n exists once s ≥ n·l; the store can hold ⌊L_tot/l⌋ of them.
    let capacity = (total / l).floor() as usize;
    let n0 = ((s0 / l).floor() as usize).min(capacity);
    let node_mass = mu * l;
    let (xf, xe) = (points[far].position.clone(), points[exit].position.clone());
    let (vf, ve) = (points[far].velocity.clone(), points[exit].velocity.clone());
    let lerp = |a: &[f64], b: &[f64], s: f64| {
        a.iter()
            .zip(b)
            .map(|(u, v)| u + s * (v - u))
            .collect::<Vec<_>>()
    };
    // The far end's speed away from E along the line, `(Δv·τ) τ`: the
    // deployed material slides out of E as a whole, so every born node has
    // it (a node's share `f` of it would be the rescaled mesh of
    // docs/deployment.md, "Compared with MoorDyn", and start a wave).
    let chord: Vec<f64> = xf.iter().zip(&xe).map(|(a, b)| a - b).collect();
    let len = chord.iter().map(|c| c * c).sum::<f64>().sqrt();
    let radial: Vec<f64> = if len > 0.0 {
        let along: f64 = chord
            .iter()
            .zip(vf.iter().zip(&ve))
            .map(|(c, (a, b))| c * (a - b))
            .sum::<f64>()
            / len;
        chord.iter().map(|c| along * c / len).collect()
    } else {
        vec![0.0; chord.len()]
    };
    let first_point = points.len();
    for k in 1..=capacity {
        // Born nodes on the straight line F → E at their arc length, with
        // the rotation of the line and its radial speed; the others at the
        // exit.
        let born = k <= n0 && s0 > 0.0;
        let f = if born { k as f64 * l / s0 } else { 1.0 };
        let mut velocity = lerp(&vf, &ve, f);
        if born {
            for (x, r) in velocity.iter_mut().zip(&radial) {
                *x += f * r;
            }
        }
        points.push(Point {
            name: format!("{name}[{k}]"),
            mass: node_mass,
            position: lerp(&xf, &xe, f),
            velocity,
            kind: PointKind::Free,
            dof_offset: 0,
            origin: PointOrigin::TetherInterior { tether: ti, k },
        });
    }
    // The far end's own mass, before its lumped half element.
    let far_mass = points[far].mass;
    points[far].mass += node_mass / 2.0;
    let point_k = |k: usize| if k == 0 { far } else { first_point + k - 1 };
    let first_element = elements.len();
    for k in 1..=capacity {
        elements.push(Element {
            name: format!("{name}#{k}"),
            tether: ti,
            a: point_k(k - 1),
            b: point_k(k),
            rest_length: l,
            ea,
            law,
        });
    }
    let exit_element = elements.len();
    elements.push(Element {
        name: format!("{name}#exit"),
        tether: ti,
        a: point_k(n0),
        b: exit,
        rest_length: s0 - n0 as f64 * l,
        ea,
        law,
    });
    let deployer_law = match d.brake {
        Some((force, coefficient)) => DeployerLaw::Brake {
            force: force?,
            coefficient: coefficient.unwrap_or(mu),
        },
        None => {
            let programme = Programme::new(s0, d.programme.clone()?);
            match &d.mechanism {
                Some(m) => {
                    let nominal = match m.nominal.as_ref()? {
                        NominalSpec::Constant(f) => NominalForce::Constant(*f),
                        NominalSpec::Tension(end_mass, field) => {
                            // The far end's own mass, and against a deployer
                            // that moves the reduced mass of the pair.
                            let m = end_mass.unwrap_or(match points[exit].kind {
                                PointKind::Free => {
                                    let big = points[exit].mass;
                                    far_mass * big / (far_mass + big)
                                }
                                _ => far_mass,
                            });
                            NominalForce::Tension(NominalTension {
                                end_mass: m,
                                mass_per_length: mu,
                                field: *field,
                            })
                        }
                    };
                    DeployerLaw::Mechanism(crate::deploy::Mechanism {
                        programme,
                        inertia: match d.reel {
                            Some((ir, r)) => ir? / (r? * r?),
                            None => m.inertia?,
                        },
                        nominal,
                        position_gain: m.position_gain?,
                        rate_gain: m.rate_gain?,
                        brake_only: m.brake_only?,
                    })
                }
                None => DeployerLaw::Kinematic(programme),
            }
        }
    };
    let deployer = Deployer {
        tether: ti,
        exit,
        exit_dof: None,
        far,
        element_length: l,
        exit_softening: d.exit_softening?,
        // The tether's impedance √(EA μ): a dashpot that absorbs the waves
        // reaching the exit (docs/deployment.md, "Birth transient").
        exit_damping: d.exit_damping.unwrap_or((ea * mu).sqrt()),
        initial_length: s0,
        total_length: total,
        exit_kind: match d.reel {
            Some((inertia, radius)) => ExitKind::Reel {
                inertia: inertia?,
                radius: radius?,
                axis: match d.reel_axis {
                    Some(a) => Some(a?),
                    None => None,
                },
            },
            None => ExitKind::Spool,
        },
        law: deployer_law,
        capacity,
        initial_nodes: n0,
        first_point,
        first_dof: 0,
        first_element,
        exit_element,
        node_mass,
        body_after: (0, 0),
    };
    let tether = Tether {
        name,
        from,
        to,
        elements: first_element..elements.len(),
        interior: first_point..first_point + capacity,
        rest_length: total,
        ea,
        mass_per_length: mu,
        law,
    };
    Some((deployer, tether))
}
