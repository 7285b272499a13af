//! `[[body]]`: a rigid body's mass properties, attachments, attitude and
//! initial motion, read from the spanned tree with every mistake collected
//! (the same style as the rest of `check.rs`), and the frames that node
//! initial states may be given in (`[[node]] relative_to`).

use super::{entry_name, known, tbl, Bound, Ctx, Named, Tbl};
use crate::attitude::{self, Mat3};
use crate::system::{Attitude, Gravity, EARTH_RADIUS};
use crate::tree::{Item, Value};
use std::ops::Range;

pub(super) const BODY_KEYS: &[&str] = &[
    "name",
    "mass",
    "inertia",
    "principal_moments",
    "centre_of_mass",
    "attachments",
    "attitude",
    "euler_angles_deg",
    "quaternion",
    "attitude_relative_to",
    "position",
    "velocity",
    "orbit",
    "angular_velocity",
];
pub(super) const ORBIT_KEYS: &[&str] = &["altitude", "radius", "inclination_deg", "eccentricity"];
/// How far a given quaternion's norm may be from 1.
const QUATERNION_NORM_TOLERANCE: f64 = 1e-6;
/// Below this `|cos θ₃|` the Euler angles are at gimbal lock.
const GIMBAL_LOCK: f64 = 1e-6;

/// A named point fixed in the body.
pub(super) struct AttachmentSpec {
    pub name: String,
    /// Body axes, relative to `O`; `None` when the vector was wrong.
    pub offset: Option<[f64; 3]>,
}

/// The initial motion of a body, all known.
#[derive(Clone)]
pub(super) struct Motion {
    /// `R₀`, `Ṙ₀` (inertial).
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    /// `Λ` of the initial attitude coordinates (inertial → body).
    pub lambda: Mat3,
    /// `ω`, body axes.
    pub omega: [f64; 3],
    /// The orbital axes `C` of `R₀`, `Ṙ₀` and the orbit rate `Ω`, when
    /// `R₀ × Ṙ₀ ≠ 0`.
    pub orbital: Option<(Mat3, f64)>,
}

impl Motion {
    /// Inertial position and velocity of a point at `p` relative to `O`
    /// with velocity `u` relative to the axes `axes` (rotating with them).
    pub fn to_inertial(
        &self,
        axes: Axes,
        p: [f64; 3],
        u: [f64; 3],
    ) -> Option<([f64; 3], [f64; 3])> {
        let (offset, rel_velocity) = match axes {
            Axes::Inertial => (p, u),
            Axes::Body => {
                let w = attitude::cross(self.omega, p);
                (
                    attitude::apply_transpose(&self.lambda, p),
                    attitude::apply_transpose(&self.lambda, add(u, w)),
                )
            }
            Axes::Orbital => {
                let (c, rate) = self.orbital?;
                let w = attitude::cross([0.0, 0.0, rate], p);
                (
                    attitude::apply_transpose(&c, p),
                    attitude::apply_transpose(&c, add(u, w)),
                )
            }
        };
        Some((add(self.position, offset), add(self.velocity, rel_velocity)))
    }
}

/// Axes a node's initial state is given in, relative to a body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Axes {
    Inertial,
    Body,
    Orbital,
}

pub(super) struct BodySpec {
    pub name: Option<Named>,
    /// The entry's dotted path and header, for errors about the whole body.
    pub path: String,
    pub head: Range<usize>,
    /// Total mass of the body alone (kg).
    pub mass: Option<f64>,
    pub centre_of_mass: Option<[f64; 3]>,
    /// About the centre of mass, body axes.
    pub inertia: Option<Mat3>,
    pub attachments: Vec<AttachmentSpec>,
    pub attitude: Option<Attitude>,
    pub attitude_coords: Option<Vec<f64>>,
    pub motion: Option<Motion>,
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// A number for messages: 10 significant digits, shortest form.
fn num(x: f64) -> String {
    let rounded: f64 = format!("{x:.9e}").parse().unwrap_or(x);
    if rounded != 0.0 && !(1e-4..1e12).contains(&rounded.abs()) {
        format!("{rounded:e}")
    } else {
        format!("{rounded}")
    }
}

/// An array of exactly `n` finite numbers; `what` names it in messages
/// (e.g. "an array of 3 numbers (m)").
fn array_of(ctx: &mut Ctx, item: &Item, field: &str, n: usize, what: &str) -> Option<Vec<f64>> {
    let Value::Array(items) = &item.value else {
        let found = ctx.found(item);
        ctx.error(
            item.span.clone(),
            field,
            format!("expected {what}, found {found}"),
        );
        return None;
    };
    let mut out = Vec::with_capacity(n);
    let mut ok = true;
    for (i, x) in items.iter().enumerate() {
        match ctx.number_of(x, &format!("{field}[{i}]"), Bound::Any) {
            Some(v) => out.push(v),
            None => ok = false,
        }
    }
    if items.len() != n {
        let count = match items.len() {
            1 => "1 number".to_string(),
            k => format!("{k} numbers"),
        };
        ctx.error(
            item.span.clone(),
            field,
            format!("expected {what}, found {count}"),
        );
        ok = false;
    }
    ok.then_some(out)
}

fn vec3_of(ctx: &mut Ctx, item: &Item, field: &str, unit: &str) -> Option<[f64; 3]> {
    let v = array_of(
        ctx,
        item,
        field,
        3,
        &format!("an array of 3 numbers ({unit})"),
    )?;
    Some([v[0], v[1], v[2]])
}

pub(super) fn vec3(ctx: &mut Ctx, t: &Tbl, key: &str, unit: &str) -> Option<Option<[f64; 3]>> {
    match t.get(key) {
        None => Some(None),
        Some(item) => vec3_of(ctx, item, &t.field(key), unit).map(Some),
    }
}

/// A 3×3 matrix `[[..], [..], [..]]`.
fn matrix(ctx: &mut Ctx, item: &Item, field: &str) -> Option<Mat3> {
    const WHAT: &str = "a 3×3 matrix [[a, b, c], [d, e, f], [g, h, i]] (kg m²)";
    let Value::Array(rows) = &item.value else {
        let found = ctx.found(item);
        ctx.error(
            item.span.clone(),
            field,
            format!("expected {WHAT}, found {found}"),
        );
        return None;
    };
    if rows.len() != 3 {
        let found = ctx.found(item);
        ctx.error(
            item.span.clone(),
            field,
            format!("expected {WHAT}, found {found}"),
        );
        return None;
    }
    let mut m = Some([[0.0; 3]; 3]);
    for (i, row) in rows.iter().enumerate() {
        let r = vec3_of(ctx, row, &format!("{field}[{i}]"), "a row, kg m²");
        match (r, m.as_mut()) {
            (Some(r), Some(m)) => m[i] = r,
            _ => m = None,
        }
    }
    m
}

/// Eigenvalues of a symmetric 3×3 matrix, ascending (cyclic Jacobi).
pub(crate) fn eigenvalues(mut a: Mat3) -> [f64; 3] {
    for _ in 0..64 {
        let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        let diag = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
        if off <= 1e-32 * diag || off == 0.0 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            let mut j = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
            j[p][p] = c;
            j[q][q] = c;
            j[p][q] = s;
            j[q][p] = -s;
            a = attitude::mat_mul(&attitude::transpose(&j), &attitude::mat_mul(&a, &j));
        }
    }
    let mut e = [a[0][0], a[1][1], a[2][2]];
    e.sort_by(f64::total_cmp);
    e
}

/// `m(|c|² E − c cᵀ)`: the inertia of a point mass `m` at `c` about the origin.
pub(crate) fn point_inertia(m: f64, c: [f64; 3]) -> Mat3 {
    let c2 = attitude::dot(c, c);
    let mut j = [[0.0; 3]; 3];
    for (i, row) in j.iter_mut().enumerate() {
        for (k, x) in row.iter_mut().enumerate() {
            let delta = if i == k { c2 } else { 0.0 };
            *x = m * (delta - c[i] * c[k]);
        }
    }
    j
}

/// The mass properties of a body (mass `m_b`, centre of mass `c_b`,
/// inertia `j_b` about it) with point masses `lumps` added at their
/// offsets: the total mass, its centre of mass and the inertia about it.
pub(crate) fn with_lumps(
    m_b: f64,
    c_b: [f64; 3],
    j_b: Mat3,
    lumps: &[(f64, [f64; 3])],
) -> (f64, [f64; 3], Mat3) {
    let mass = m_b + lumps.iter().map(|(m, _)| m).sum::<f64>();
    let mut c = [0.0; 3];
    for (m, x) in std::iter::once((m_b, c_b)).chain(lumps.iter().copied()) {
        for i in 0..3 {
            c[i] += m * x[i] / mass;
        }
    }
    // Parallel axes: J_c' = J_c + m_B d(c_B − c) + Σ m_a d(p_a − c).
    let mut inertia = j_b;
    for (m, x) in std::iter::once((m_b, c_b)).chain(lumps.iter().copied()) {
        let d = point_inertia(m, [x[0] - c[0], x[1] - c[1], x[2] - c[2]]);
        for i in 0..3 {
            for k in 0..3 {
                inertia[i][k] += d[i][k];
            }
        }
    }
    (mass, c, inertia)
}

/// Reads the `i`-th `[[body]]` entry. `gravity` is the model's (`None` when
/// it was wrong).
pub(super) fn read_body(
    ctx: &mut Ctx,
    item: &Item,
    i: usize,
    gravity: &Option<Gravity>,
) -> Option<BodySpec> {
    let (name, path) = entry_name(ctx, item, "body", i, BODY_KEYS)?;
    let t = tbl(item, path.clone());
    let head = ctx.head(&item.span);
    let mass = ctx.number(&t, "mass", true, Bound::Positive);

    // Mass properties.
    let centre_of_mass =
        vec3(ctx, &t, "centre_of_mass", "m, body axes").map(|c| c.unwrap_or([0.0; 3]));
    let inertia = match (t.get("inertia"), t.get("principal_moments")) {
        (Some(_), Some(_)) => {
            let span = t.key_span("principal_moments").unwrap_or(head.clone());
            ctx.error(
                span,
                &t.field("principal_moments"),
                "expected either inertia (about the reference point) or principal_moments (about the centre of mass), not both",
            );
            None
        }
        (None, None) => {
            ctx.missing(&t, "inertia", "inertia = [[..], [..], [..]] (kg m², about the reference point, body axes) or principal_moments = [A, B, C] (kg m², about the centre of mass)");
            None
        }
        (Some(m), None) => {
            let field = t.field("inertia");
            matrix(ctx, m, &field).and_then(|j| {
                let scale = j.iter().flatten().fold(0.0f64, |a, x| a.max(x.abs()));
                for (a, b) in [(0, 1), (0, 2), (1, 2)] {
                    if (j[a][b] - j[b][a]).abs() > 1e-12 * scale {
                        ctx.error(
                            m.span.clone(),
                            &field,
                            format!(
                                "expected a symmetric matrix, found inertia[{a}][{b}] = {} and inertia[{b}][{a}] = {}",
                                num(j[a][b]),
                                num(j[b][a])
                            ),
                        );
                        return None;
                    }
                }
                let (mass, c) = (mass?, centre_of_mass?);
                let shift = point_inertia(mass, c);
                let mut jc = [[0.0; 3]; 3];
                for r in 0..3 {
                    for k in 0..3 {
                        // Symmetrised.
                        jc[r][k] = 0.5 * (j[r][k] + j[k][r]) - shift[r][k];
                    }
                }
                realisable(ctx, &jc, m, &field, c != [0.0; 3])
            })
        }
        (None, Some(m)) => {
            let field = t.field("principal_moments");
            vec3_of(ctx, m, &field, "kg m²").and_then(|p| {
                let jc = [[p[0], 0.0, 0.0], [0.0, p[1], 0.0], [0.0, 0.0, p[2]]];
                realisable(ctx, &jc, m, &field, false)
            })
        }
    };

    // Attachments.
    let mut attachments = Vec::new();
    if let Some(a) = t.get("attachments") {
        let field = t.field("attachments");
        match &a.value {
            Value::Table(entries) => {
                for (k, v) in entries {
                    let f = format!("{field}.{}", k.name);
                    if !super::valid_name(&k.name) {
                        ctx.error(
                            k.span.clone(),
                            &f,
                            format!("expected an attachment name of lowercase letters, digits, '-' and '_' starting with a letter, found \"{}\"", k.name),
                        );
                        continue;
                    }
                    let offset =
                        vec3_of(ctx, v, &f, "m, body axes, relative to the reference point");
                    attachments.push(AttachmentSpec {
                        name: k.name.clone(),
                        offset,
                    });
                }
            }
            _ => {
                let found = ctx.found(a);
                ctx.error(
                    a.span.clone(),
                    &field,
                    format!("expected a table of named points, e.g. {{ boom = [0.0, 0.0, -1.0] }}, found {found}"),
                );
            }
        }
    }

    // Attitude parametrisation and initial attitude.
    let attitude = match ctx.choice(&t, "attitude", &["euler-angles", "quaternion"]) {
        Some(None | Some("euler-angles")) => Some(Attitude::EulerAngles),
        Some(Some(_)) => Some(Attitude::Quaternion),
        None => None,
    };
    let relative = match ctx.choice(&t, "attitude_relative_to", &["inertial", "orbital"]) {
        Some(None | Some("inertial")) => Some(Axes::Inertial),
        Some(Some(_)) => Some(Axes::Orbital),
        None => None,
    };
    enum Given {
        Identity,
        Euler([f64; 3]),
        Quaternion([f64; 4]),
    }
    let given = match (t.get("euler_angles_deg"), t.get("quaternion")) {
        (Some(_), Some(_)) => {
            let span = t.key_span("quaternion").unwrap_or(head.clone());
            ctx.error(
                span,
                &t.field("quaternion"),
                "expected either euler_angles_deg or quaternion, not both",
            );
            None
        }
        (None, None) => Some(Given::Identity),
        (Some(e), None) => vec3_of(ctx, e, &t.field("euler_angles_deg"), "degrees")
            .map(|d| Given::Euler(d.map(f64::to_radians))),
        (None, Some(q)) => {
            let field = t.field("quaternion");
            array_of(ctx, q, &field, 4, "an array of 4 numbers [q0, q1, q2, q3] (scalar first)").and_then(|q4| {
                let n = q4.iter().map(|x| x * x).sum::<f64>().sqrt();
                if (n - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
                    ctx.error(
                        q.span.clone(),
                        &field,
                        format!("expected a unit quaternion (norm within {QUATERNION_NORM_TOLERANCE:e} of 1), found norm {}", num(n)),
                    );
                    None
                } else {
                    Some(Given::Quaternion([q4[0] / n, q4[1] / n, q4[2] / n, q4[3] / n]))
                }
            })
        }
    };

    // Initial motion of O.
    let orbit_given = t.get("orbit").is_some();
    let mut translation: Option<([f64; 3], [f64; 3])> = None;
    let mut translation_ok = true;
    if orbit_given {
        for key in ["position", "velocity"] {
            if let Some(span) = t.key_span(key) {
                ctx.error(
                    span,
                    &t.field(key),
                    "expected either orbit or position and velocity, not both",
                );
                translation_ok = false;
            }
        }
    }
    if let Some(o) = t.get("orbit") {
        let orbit = orbit(ctx, o, &t.field("orbit"), gravity);
        if translation_ok {
            translation = orbit;
        }
    } else if t.get("position").is_some() {
        let position = vec3(ctx, &t, "position", "m, inertial");
        let velocity = vec3(ctx, &t, "velocity", "m/s, inertial");
        if let (Some(Some(p)), Some(v)) = (position, velocity) {
            translation = Some((p, v.unwrap_or([0.0; 3])));
        }
    } else {
        ctx.missing(
            &t,
            "position",
            "position = [x, y, z] (m) with velocity (m/s), or orbit = { altitude = ... }",
        );
    }
    let orbital = translation
        .and_then(|(r, v)| attitude::orbital_axes(r, v).map(|c| (c, attitude::orbit_rate(r, v))));
    let no_orbit_plane = |ctx: &mut Ctx, key: &str| {
        let span = t.get(key).map_or(head.clone(), |i| i.span.clone());
        ctx.error(
            span,
            &t.field(key),
            "the orbital axes are undefined: the body's position and velocity are parallel (R × V = 0)",
        );
    };

    // The attitude coordinates, from Λ = Λ_rel (inertial) or Λ_rel·C (orbital).
    let mut attitude_coords = None;
    if let (Some(att), Some(relative), Some(given)) = (attitude, relative, &given) {
        let frame = match relative {
            Axes::Orbital => match (translation, orbital) {
                (Some(_), Some((c, _))) => Some(Some(c)),
                (Some(_), None) => {
                    no_orbit_plane(ctx, "attitude_relative_to");
                    None
                }
                (None, _) => None,
            },
            _ => Some(None),
        };
        if let Some(frame) = frame {
            let rel = match given {
                Given::Identity => [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                Given::Euler(th) => attitude::euler_matrix(*th),
                Given::Quaternion(q) => attitude::quaternion_matrix(*q),
            };
            let lambda = match frame {
                Some(c) => attitude::mat_mul(&rel, &c),
                None => rel,
            };
            attitude_coords = Some(match (att, given, frame) {
                (Attitude::EulerAngles, Given::Euler(th), None) => th.to_vec(),
                (Attitude::EulerAngles, _, _) => attitude::matrix_to_euler(&lambda).to_vec(),
                (Attitude::Quaternion, Given::Quaternion(q), None) => q.to_vec(),
                (Attitude::Quaternion, Given::Euler(th), None) => {
                    attitude::euler_to_quaternion(*th).to_vec()
                }
                (Attitude::Quaternion, _, _) => attitude::matrix_to_quaternion(&lambda).to_vec(),
            });
            if let (Attitude::EulerAngles, Some(coords)) = (att, &attitude_coords) {
                let c3 = coords[2].cos().abs();
                if c3 < GIMBAL_LOCK {
                    let key = ["euler_angles_deg", "quaternion", "attitude_relative_to"]
                        .into_iter()
                        .find(|k| t.get(k).is_some())
                        .unwrap_or("attitude");
                    let span = t.get(key).map_or(head.clone(), |i| i.span.clone());
                    ctx.error(
                        span,
                        &t.field(key),
                        format!("the initial attitude is at gimbal lock of the Euler angles (|cos θ3| = {} < {GIMBAL_LOCK:e}), where ω = A(θ) θ̇ cannot be solved for the angle rates: expected attitude = \"quaternion\"", num(c3)),
                    );
                    attitude_coords = None;
                }
            }
        }
    }
    let lambda = match (attitude, &attitude_coords) {
        (Some(Attitude::EulerAngles), Some(c)) => Some(attitude::euler_matrix([c[0], c[1], c[2]])),
        (Some(Attitude::Quaternion), Some(c)) => {
            Some(attitude::quaternion_matrix([c[0], c[1], c[2], c[3]]))
        }
        _ => None,
    };

    // Angular velocity, body axes.
    let omega = match t.get("angular_velocity") {
        None => Some([0.0; 3]),
        Some(w) => match &w.value {
            Value::String(s) if s == "orbital" => match (translation, orbital, lambda) {
                (Some(_), Some((c, rate)), Some(l)) => {
                    Some(attitude::apply(&l, c[2].map(|x| rate * x)))
                }
                (Some(_), None, _) => {
                    no_orbit_plane(ctx, "angular_velocity");
                    None
                }
                _ => None,
            },
            Value::Array(_) => vec3_of(ctx, w, &t.field("angular_velocity"), "rad/s, body axes"),
            _ => {
                let found = ctx.found(w);
                ctx.error(
                    w.span.clone(),
                    &t.field("angular_velocity"),
                    format!("expected an array of 3 numbers (rad/s, body axes) or \"orbital\", found {found}"),
                );
                None
            }
        },
    };

    let motion = match (translation, lambda, omega) {
        (Some((position, velocity)), Some(lambda), Some(omega)) => Some(Motion {
            position,
            velocity,
            lambda,
            omega,
            orbital,
        }),
        _ => None,
    };
    Some(BodySpec {
        name,
        path,
        head,
        mass,
        centre_of_mass,
        inertia,
        attachments,
        attitude,
        attitude_coords,
        motion,
    })
}

/// The inertia about the centre of mass must be positive definite and its
/// principal moments must satisfy the triangle inequalities.
fn realisable(ctx: &mut Ctx, jc: &Mat3, item: &Item, field: &str, shifted: bool) -> Option<Mat3> {
    let e = eigenvalues(*jc);
    let list = format!("{}, {}, {} kg m²", num(e[0]), num(e[1]), num(e[2]));
    let about = if shifted {
        " (the given inertia minus m(|c|² E − c cᵀ))"
    } else {
        ""
    };
    if !(e[0] > 0.0 && e[2].is_finite()) {
        ctx.error(
            item.span.clone(),
            field,
            format!("the inertia about the centre of mass{about} is not positive definite: its principal moments are {list}"),
        );
        return None;
    }
    let trace = e[0] + e[1] + e[2];
    if e[2] > e[0] + e[1] + 1e-12 * trace {
        ctx.error(
            item.span.clone(),
            field,
            format!("the principal moments about the centre of mass{about}, {list}, are not physically realisable: expected each to be at most the sum of the other two"),
        );
        return None;
    }
    Some(*jc)
}

/// `orbit = { altitude | radius, inclination_deg, eccentricity }`: `R₀` at
/// perigee on the inertial x axis, `Ṙ₀ = v (0, cos i, sin i)`.
fn orbit(
    ctx: &mut Ctx,
    item: &Item,
    field: &str,
    gravity: &Option<Gravity>,
) -> Option<([f64; 3], [f64; 3])> {
    let t = ctx.table(item, field.to_string(), ORBIT_KEYS)?;
    let altitude = ctx.number(&t, "altitude", false, Bound::NonNegative);
    let radius = ctx.number(&t, "radius", false, Bound::Positive);
    let r = match (t.get("altitude"), t.get("radius")) {
        (Some(_), Some(_)) => {
            let span = t.key_span("radius").unwrap_or(item.span.clone());
            ctx.error(
                span,
                &t.field("radius"),
                "expected either altitude or radius, not both",
            );
            None
        }
        (None, None) => {
            ctx.error(
                item.span.clone(),
                &t.field("altitude"),
                format!(
                    "missing; expected altitude (m above the Earth radius {} m) or radius (m)",
                    EARTH_RADIUS
                ),
            );
            None
        }
        (Some(_), None) => altitude.map(|a| EARTH_RADIUS + a),
        (None, Some(_)) => radius,
    };
    let inclination = if t.get("inclination_deg").is_some() {
        ctx.number(&t, "inclination_deg", false, Bound::Any)
    } else {
        Some(0.0)
    };
    let e = match t.get("eccentricity") {
        None => Some(0.0),
        Some(it) => ctx
            .number(&t, "eccentricity", false, Bound::NonNegative)
            .and_then(|e| {
                if e < 1.0 {
                    Some(e)
                } else {
                    let found = ctx.found(it);
                    ctx.error(
                        it.span.clone(),
                        &t.field("eccentricity"),
                        format!(
                            "expected an eccentricity in [0, 1) (a closed orbit), found {found}"
                        ),
                    );
                    None
                }
            }),
    };
    let mu = match gravity {
        Some(Gravity::Central { mu, .. }) => Some(*mu),
        Some(_) => {
            ctx.error(
                ctx.head(&item.span),
                field,
                "an orbit needs central gravity: expected [gravity] central = { ... }, or position and velocity instead of orbit",
            );
            None
        }
        None => None,
    };
    let (r, i, e, mu) = (r?, inclination?.to_radians(), e?, mu?);
    let speed = (mu * (1.0 + e) / r).sqrt();
    Some(([r, 0.0, 0.0], [0.0, speed * i.cos(), speed * i.sin()]))
}

/// `relative_to = "<body>"` and `axes` of a `[[node]]`: the body's motion
/// and the axes, or `None` (errors reported) when unusable.
pub(super) fn node_frame<'b>(
    ctx: &mut Ctx,
    t: &Tbl,
    head: &Range<usize>,
    bodies: &'b [BodySpec],
) -> Option<Option<(Option<&'b Motion>, Axes)>> {
    let relative = t.get("relative_to");
    let axes_item = t.get("axes");
    let Some(rel) = relative else {
        if let Some(span) = t.key_span("axes") {
            ctx.error(
                span,
                &t.field("axes"),
                "unused: axes goes with relative_to = \"<body>\"",
            );
            return None;
        }
        return Some(None);
    };
    let body = ctx.string_of(rel, &t.field("relative_to")).and_then(|n| {
        let names: Vec<String> = bodies
            .iter()
            .filter_map(|b| b.name.as_ref().map(|n| n.name.clone()))
            .collect();
        match bodies
            .iter()
            .position(|b| b.name.as_ref().is_some_and(|x| x.name == n.name))
        {
            Some(i) => Some(Some(&bodies[i])),
            // A body whose own name is wrong may be the one meant.
            None if bodies.iter().any(|b| b.name.is_none()) => Some(None),
            None => {
                ctx.error(
                    n.span.clone(),
                    &t.field("relative_to"),
                    format!(
                        "no body is named \"{}\"; known bodies: {}",
                        n.name,
                        known(&names)
                    ),
                );
                None
            }
        }
    });
    let axes = match ctx.choice(t, "axes", &["orbital", "body", "inertial"]) {
        Some(Some("orbital")) => Some(Axes::Orbital),
        Some(Some("body")) => Some(Axes::Body),
        Some(Some(_)) => Some(Axes::Inertial),
        Some(None) => {
            ctx.missing(t, "axes", "one of: \"orbital\", \"body\", \"inertial\" (the axes position and velocity are given in)");
            None
        }
        None => None,
    };
    let (body, axes) = (body?, axes?);
    if let (Some(b), Axes::Orbital) = (body, axes) {
        if let Some(m) = &b.motion {
            if m.orbital.is_none() {
                let span = axes_item.map_or(head.clone(), |i| i.span.clone());
                ctx.error(
                    span,
                    &t.field("axes"),
                    "the orbital axes are undefined: the body's position and velocity are parallel (R × V = 0)",
                );
                return None;
            }
        }
    }
    Some(Some((body.and_then(|b| b.motion.as_ref()), axes)))
}
