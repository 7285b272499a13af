//! Lowering of a system with a rigid body (issue 3, `docs/spatial-model.md`):
//! the body's kernel and one kernel per *kind* of node, derived from the
//! kinematics by Kane's method (the virtual-power form of the
//! Boltzmann–Hamel equations), whatever the formulation.
//!
//! Each mass (a node, the body's centre of mass) is described by its velocity
//! `V(q, u)` in the components of the formulation's frame, which turns at
//! `Ω` (the body's `ω` in the body-frame formulation, zero in the inertial
//! one); the rigid body adds its rotational inertia `J_c` with `ω`. From
//! these alone the compiler derives
//!
//! - the partial velocities `P = ∂V/∂u` and the mass blocks `m Pᵀ P` (the
//!   arrowhead: a node couples to the body's six velocities, never to another
//!   node),
//! - the velocity terms of the accelerations `c = (∂V/∂q) q̇ + Ω × V`
//!   (Coriolis, centripetal, transport) and the body's gyroscopic `ω × J_c ω`,
//! - generalized forces from potentials: `−∂U/∂r` for a node's own
//!   coordinates, `−Kᵀ ∂U/∂q_b` for the body (`q̇_b = K u`),
//! - the coordinate rates `q̇_b = K(q_b) u`: `Ṙ₀ = Λᵀ v₀` (body frame) or
//!   `Ṙ₀ = V_c − Λᵀ(ω × c)` (inertial), and for the attitude the rates of
//!   the rotation sequence (Euler angles) or `q̇ = ½ q ⊗ (0, ω)`.
//!
//! The O(n) solve: a node's own partial velocity `∂V_i/∂ṙ_i` is the identity,
//! so its Schur complement contribution `m P_bᵀ (E − P_i (P_iᵀ P_i)⁻¹ P_iᵀ) P_b`
//! vanishes and so does its part of the body's right-hand side; what is left
//! is the body's own constant 6×6 matrix, inverted here, with the forces of
//! the tether elements at its attachment points. Each evaluation is then:
//! element forces → body accelerations `u̇` → each node's `r̈_i` from its own
//! equation. The compiler checks the identity before relying on it.

use tros_spec::{Attitude, Body, Formulation, Gravity, Point, PointKind, System};

use crate::ir::{ExprId, Graph};
use crate::lower::{invert, symbols, PointRun};

/// The body's kernels and its nodes' kernels.
#[derive(Debug, Clone)]
pub struct BodyIr {
    pub name: String,
    pub attitude: Attitude,
    pub formulation: Formulation,
    /// Index of the body's first coordinate in `q` / velocity in `v`.
    pub coord_offset: usize,
    pub dof_offset: usize,
    /// Symbols `bq*` of the body's coordinates (`R₀`, then the attitude).
    pub coords: Vec<ExprId>,
    /// Symbols `w*` of its velocities (translational, then `ω`).
    pub rates: Vec<ExprId>,
    /// `R₀` (3) then `Λ` row-major (9), in `bq*`: what node kernels read as
    /// their context symbols `o*`, `l*`.
    pub context: Vec<ExprId>,
    /// `q̇_b`, in `bq*`, `w*`.
    pub coordinate_rates: Vec<ExprId>,
    /// The body's own (constant) 6×6 mass matrix and its inverse, row-major.
    pub mass_matrix: Vec<f64>,
    pub mass_inverse: Vec<f64>,
    /// Symbols `fa*`: the element forces on each attachment (3 each, frame
    /// components).
    pub attachment_forces: Vec<ExprId>,
    /// Generalized forces on the body's velocities (gravity and the
    /// attachment forces), in `bq*`, `fa*`.
    pub force: Vec<ExprId>,
    /// `u̇ − u̇₀ = M_B⁻¹ (force' − h)`, in `bq*`, `w*`, `fa*`: the body's
    /// accelerations less those of the reference field (what node kernels
    /// read as `ab*`); `force'` is `force` with the reference field's share
    /// taken out exactly (Encke's form for the central field).
    pub acceleration: Vec<ExprId>,
    /// `u̇₀`, in `bq*`: the accelerations a uniform field equal to gravity at
    /// `R₀` gives the body, `(g(R₀), 0)` in the inertial formulation in the
    /// exact central field, zero otherwise. `u̇ = acceleration + u̇₀`.
    pub reference_acceleration: Vec<ExprId>,
    pub kinetic: ExprId,
    pub gravity: ExprId,
    /// Inertial position and velocity of `O` and of the centre of mass.
    pub origin_velocity: Vec<ExprId>,
    pub com_position: Vec<ExprId>,
    pub com_velocity: Vec<ExprId>,
    /// Linear (3) then angular (3, about the inertial origin) momentum of the
    /// body alone.
    pub momentum: Vec<ExprId>,
    /// `cos θ₃` for Euler angles: the attitude rates are singular at zero.
    pub gimbal: Option<ExprId>,
    pub attachments: Vec<AttachmentIr>,
    pub nodes: Vec<NodeKernel>,
    /// A deploying body: the store's share `m_s P_Eᵀ P_E` of the body block
    /// (row-major 6×6, in `bq*` and the symbol `store_m`), `None` otherwise.
    pub store_block: Option<Vec<ExprId>>,
}

/// A body's attachment point.
#[derive(Debug, Clone)]
pub struct AttachmentIr {
    /// Its index in the system's points.
    pub point: usize,
    /// Position in the formulation's frame (what elements read), in context
    /// symbols.
    pub frame_position: Vec<ExprId>,
    /// Inertial position and velocity, in `bq*`, `w*`.
    pub position: Vec<ExprId>,
    pub velocity: Vec<ExprId>,
}

/// Kernel of one node kind (mass, external force) of a body system. Symbols:
/// context `o*`, `l*`, body velocities `w*`, own coordinates `q*`, rates
/// `v*`, element forces `f*`, body accelerations `ab*`.
#[derive(Debug, Clone)]
pub struct NodeKernel {
    pub mass: f64,
    pub external_force: Option<Vec<f64>>,
    pub coords: Vec<ExprId>,
    pub rates: Vec<ExprId>,
    pub force_inputs: Vec<ExprId>,
    /// Inertial position and velocity.
    pub position: Vec<ExprId>,
    pub velocity: Vec<ExprId>,
    pub kinetic: ExprId,
    pub gravity: ExprId,
    pub external: ExprId,
    /// `−∂(gravity + external)/∂r`, frame components.
    pub force: Vec<ExprId>,
    /// `∂force/∂r`, row-major 3×3 (at a fixed body state).
    pub jacobian: Vec<ExprId>,
    /// `r̈ = M_ii⁻¹ (force' + f − m c − M_ib (u̇ − u̇₀))`, `force'` the
    /// node's force less `m g(R₀)` (the reference field's, see
    /// [`BodyIr::reference_acceleration`]).
    pub acceleration: Vec<ExprId>,
    /// Mass blocks: own (3×3), coupling to the body `M_ib` (3×6) and its
    /// share of the body block `M_bb` (6×6), row-major.
    pub mass_block: Vec<ExprId>,
    pub coupling: Vec<ExprId>,
    pub body_block: Vec<ExprId>,
    /// Linear then angular momentum (inertial, about the origin).
    pub momentum: Vec<ExprId>,
    pub runs: Vec<PointRun>,
}

type V3 = [ExprId; 3];
type M3 = [ExprId; 9];

fn v3(v: &[ExprId]) -> V3 {
    [v[0], v[1], v[2]]
}

fn consts(g: &mut Graph, v: &[f64]) -> Vec<ExprId> {
    v.iter().map(|&x| g.constant(x)).collect()
}

fn add3(g: &mut Graph, a: &V3, b: &V3) -> V3 {
    [g.add(a[0], b[0]), g.add(a[1], b[1]), g.add(a[2], b[2])]
}

fn sub3(g: &mut Graph, a: &V3, b: &V3) -> V3 {
    [g.sub(a[0], b[0]), g.sub(a[1], b[1]), g.sub(a[2], b[2])]
}

fn scale3(g: &mut Graph, k: ExprId, a: &V3) -> V3 {
    [g.mul(k, a[0]), g.mul(k, a[1]), g.mul(k, a[2])]
}

fn cross(g: &mut Graph, a: &V3, b: &V3) -> V3 {
    let c = |g: &mut Graph, i: usize, j: usize| {
        let x = g.mul(a[i], b[j]);
        let y = g.mul(a[j], b[i]);
        g.sub(x, y)
    };
    [c(g, 1, 2), c(g, 2, 0), c(g, 0, 1)]
}

/// `M x`.
fn mat_vec(g: &mut Graph, m: &M3, x: &V3) -> V3 {
    let r = |g: &mut Graph, i: usize| g.dot(&m[3 * i..3 * i + 3], x);
    [r(g, 0), r(g, 1), r(g, 2)]
}

/// `Mᵀ x`.
fn mat_t_vec(g: &mut Graph, m: &M3, x: &V3) -> V3 {
    let r = |g: &mut Graph, i: usize| {
        let col = [m[i], m[3 + i], m[6 + i]];
        g.dot(&col, x)
    };
    [r(g, 0), r(g, 1), r(g, 2)]
}

fn mat_mul(g: &mut Graph, a: &M3, b: &M3) -> M3 {
    let mut m = [Graph::ZERO; 9];
    for i in 0..3 {
        for j in 0..3 {
            let terms: Vec<ExprId> = (0..3).map(|k| g.mul(a[3 * i + k], b[3 * k + j])).collect();
            m[3 * i + j] = g.sum(terms);
        }
    }
    m
}

/// `∂f_i/∂x_j`, row-major `f.len() × x.len()`.
fn partials(g: &mut Graph, f: &[ExprId], x: &[ExprId]) -> Vec<ExprId> {
    let mut out = Vec::with_capacity(f.len() * x.len());
    for &fi in f {
        for &xj in x {
            out.push(g.diff(fi, xj));
        }
    }
    out
}

/// `Pᵀ y` for `P` row-major `rows × cols`.
fn transpose_mul(g: &mut Graph, p: &[ExprId], cols: usize, y: &[ExprId]) -> Vec<ExprId> {
    (0..cols)
        .map(|c| {
            let terms: Vec<ExprId> = y
                .iter()
                .enumerate()
                .map(|(r, &yr)| g.mul(p[r * cols + c], yr))
                .collect();
            g.sum(terms)
        })
        .collect()
}

/// `k Aᵀ B` for `A` (`rows × ca`), `B` (`rows × cb`), row-major `ca × cb`.
fn gram(g: &mut Graph, k: f64, a: &[ExprId], ca: usize, b: &[ExprId], cb: usize) -> Vec<ExprId> {
    let rows = a.len() / ca;
    let kk = g.constant(k);
    let mut out = Vec::with_capacity(ca * cb);
    for i in 0..ca {
        for j in 0..cb {
            let terms: Vec<ExprId> = (0..rows)
                .map(|r| g.mul(a[r * ca + i], b[r * cb + j]))
                .collect();
            let s = g.sum(terms);
            out.push(g.mul(kk, s));
        }
    }
    out
}

/// Directional derivative `Σ_j ∂e/∂x_j ẋ_j`.
fn rate(g: &mut Graph, e: ExprId, x: &[ExprId], xdot: &[ExprId]) -> ExprId {
    let terms: Vec<ExprId> = x
        .iter()
        .zip(xdot)
        .map(|(&xj, &dj)| {
            let d = g.diff(e, xj);
            g.mul(d, dj)
        })
        .collect();
    g.sum(terms)
}

/// Passive elementary rotation about axis `k` (0 = x, 1 = y, 2 = z) by `a`:
/// components in the rotated axes of a vector given in the original ones.
fn elementary(g: &mut Graph, k: usize, a: ExprId) -> M3 {
    let (c, s) = (g.cos(a), g.sin(a));
    let ms = g.neg(s);
    let (o, z) = (Graph::ONE, Graph::ZERO);
    match k {
        0 => [o, z, z, z, c, s, z, ms, c],
        1 => [c, z, ms, z, o, z, s, z, c],
        _ => [c, s, z, ms, c, z, z, z, o],
    }
}

/// The paper's sequence `Λ = Rx(θ₁)·Rz(θ₃)·Ry(θ₂)` as (axis, angle index).
const EULER_SEQUENCE: [(usize, usize); 3] = [(0, 0), (2, 2), (1, 1)];

/// `Λ(q_b)` (inertial → body components) and `K_att` (attitude rates in
/// `ω`, as expressions), plus the gimbal indicator.
fn attitude_kinematics(
    g: &mut Graph,
    attitude: Attitude,
    a: &[ExprId],
    omega: &V3,
) -> (M3, Vec<ExprId>, Option<ExprId>) {
    match attitude {
        Attitude::EulerAngles => {
            // Λ is the product of the sequence; ω is the sum of the angle
            // rates about their own axes, each carried through the rotations
            // applied after it: ω = Σ_k (R₁⋯R_{k−1}) e_{axis_k} θ̇_k = A θ̇.
            let mut lambda = [Graph::ZERO; 9];
            for i in 0..3 {
                lambda[4 * i] = Graph::ONE;
            }
            let mut columns = [[Graph::ZERO; 3]; 3];
            for &(axis, angle) in &EULER_SEQUENCE {
                let mut e = [Graph::ZERO; 3];
                e[axis] = Graph::ONE;
                columns[angle] = mat_vec(g, &lambda, &e);
                let r = elementary(g, axis, a[angle]);
                lambda = mat_mul(g, &lambda, &r);
            }
            let am: M3 = std::array::from_fn(|k| columns[k % 3][k / 3]);
            // θ̇ = A⁻¹ ω by the adjugate.
            let det = det3(g, &am);
            let adj = adjugate3(g, &am);
            let num = mat_vec(g, &adj, omega);
            let rates: Vec<ExprId> = num.iter().map(|&n| g.div(n, det)).collect();
            let gimbal = g.cos(a[2]);
            (lambda, rates, Some(gimbal))
        }
        Attitude::Quaternion => {
            // Λᵀ = R(q)/|q|²: a rotation for any q ≠ 0.
            let (q0, q1, q2, q3) = (a[0], a[1], a[2], a[3]);
            let n2 = g.dot(a, a);
            let p = |g: &mut Graph, x: ExprId, y: ExprId| g.mul(x, y);
            let two = g.constant(2.0);
            let sq: Vec<ExprId> = a.iter().map(|&x| g.powi(x, 2)).collect();
            let d0 = {
                let s = g.add(sq[0], sq[1]);
                let t = g.add(sq[2], sq[3]);
                g.sub(s, t)
            };
            let d1 = {
                let s = g.add(sq[0], sq[2]);
                let t = g.add(sq[1], sq[3]);
                g.sub(s, t)
            };
            let d2 = {
                let s = g.add(sq[0], sq[3]);
                let t = g.add(sq[1], sq[2]);
                g.sub(s, t)
            };
            let off =
                |g: &mut Graph, a1: ExprId, b1: ExprId, a2: ExprId, b2: ExprId, plus: bool| {
                    let x = p(g, a1, b1);
                    let y = p(g, a2, b2);
                    let s = if plus { g.add(x, y) } else { g.sub(x, y) };
                    g.mul(two, s)
                };
            // R row-major (body → inertial, active).
            let r01 = off(g, q1, q2, q0, q3, false);
            let r02 = off(g, q1, q3, q0, q2, true);
            let r10 = off(g, q1, q2, q0, q3, true);
            let r12 = off(g, q2, q3, q0, q1, false);
            let r20 = off(g, q1, q3, q0, q2, false);
            let r21 = off(g, q2, q3, q0, q1, true);
            let r = [d0, r01, r02, r10, d1, r12, r20, r21, d2];
            // Λ = Rᵀ/|q|².
            let lambda: M3 = std::array::from_fn(|k| {
                let (i, j) = (k / 3, k % 3);
                g.div(r[3 * j + i], n2)
            });
            // q̇ = ½ q ⊗ (0, ω).
            let half = g.constant(0.5);
            let qv = [q1, q2, q3];
            let dot = g.dot(&qv, omega);
            let r0 = g.neg(dot);
            let qxw = cross(g, &qv, omega);
            let q0w = scale3(g, q0, omega);
            let vec = add3(g, &q0w, &qxw);
            let rates = [r0, vec[0], vec[1], vec[2]]
                .iter()
                .map(|&x| g.mul(half, x))
                .collect();
            (lambda, rates, None)
        }
    }
}

fn det3(g: &mut Graph, m: &M3) -> ExprId {
    let c = cofactors(g, m);
    let terms: Vec<ExprId> = (0..3).map(|j| g.mul(m[j], c[j])).collect();
    g.sum(terms)
}

/// Cofactor matrix, row-major.
fn cofactors(g: &mut Graph, m: &M3) -> M3 {
    std::array::from_fn(|k| {
        let (i, j) = (k / 3, k % 3);
        let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
        let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
        let x = g.mul(m[3 * i1 + j1], m[3 * i2 + j2]);
        let y = g.mul(m[3 * i1 + j2], m[3 * i2 + j1]);
        g.sub(x, y)
    })
}

fn adjugate3(g: &mut Graph, m: &M3) -> M3 {
    let c = cofactors(g, m);
    std::array::from_fn(|k| c[3 * (k % 3) + k / 3])
}

/// The gravity potential of a mass `m` at inertial `x` (for the linearised
/// field, about `r0`; `d = x − r0` given separately to keep its digits).
fn point_gravity(g: &mut Graph, gravity: &Gravity, m: f64, x: &V3, r0: &V3, d: &V3) -> ExprId {
    match gravity {
        Gravity::None => Graph::ZERO,
        Gravity::Uniform(gv) => {
            let k: Vec<ExprId> = gv.iter().map(|&gi| g.constant(-m * gi)).collect();
            g.dot(&k, x)
        }
        Gravity::Central {
            mu,
            linearised: false,
        } => {
            let r2 = g.dot(x, x);
            let r = g.sqrt(r2);
            let k = g.constant(-mu * m);
            g.div(k, r)
        }
        Gravity::Central {
            mu,
            linearised: true,
        } => {
            // −(μ m/R)[1 − ν·d/R + (3(ν·d)² − d·d)/(2R²)], ν = R₀/R.
            let r2 = g.dot(r0, r0);
            let r = g.sqrt(r2);
            let nd = g.dot(r0, d);
            let nd = g.div(nd, r); // ν·d
            let first = g.div(nd, r);
            let nd2 = g.powi(nd, 2);
            let three = g.constant(3.0);
            let a = g.mul(three, nd2);
            let dd = g.dot(d, d);
            let b = g.sub(a, dd);
            let two_r2 = {
                let two = g.constant(2.0);
                g.mul(two, r2)
            };
            let second = g.div(b, two_r2);
            let s = g.sub(Graph::ONE, first);
            let bracket = g.add(s, second);
            let k = g.constant(-mu * m);
            let kr = g.div(k, r);
            g.mul(kr, bracket)
        }
    }
}

/// The body's gravity potential in `bq*`: its mass at the centre of mass
/// with the second-order (MacCullagh) term of its inertia in the exact
/// field; eq. 21 integrated over the body in the linearised one.
fn body_gravity(
    g: &mut Graph,
    gravity: &Gravity,
    body: &Body,
    r0: &V3,
    lambda: &M3,
    xc: &V3,
) -> ExprId {
    let m = body.mass;
    let jc = &body.inertia;
    let trace = jc[0] + jc[4] + jc[8];
    match gravity {
        Gravity::None | Gravity::Uniform(_) => point_gravity(g, gravity, m, xc, r0, xc),
        Gravity::Central {
            mu,
            linearised: false,
        } => {
            // U = −μ m/R − μ/(2R³) (tr J − 3 nᵀ J n), n = Λ X_c/R.
            let (r, quad) = maccullagh(g, *mu, body, lambda, xc);
            let km = g.constant(-mu * m);
            let mono = g.div(km, r);
            g.add(mono, quad)
        }
        Gravity::Central {
            mu,
            linearised: true,
        } => {
            // −(μ/R)[m − ν_b·S_O/R + (3 ν_bᵀ Q_O ν_b − tr Q_O)/(2R²)],
            // S_O = m c, Q_O = ∫ r rᵀ dm = ½ tr(J_c) E − J_c + m c cᵀ.
            let c = body.centre_of_mass;
            let mut qo = [0.0; 9];
            for i in 0..3 {
                for j in 0..3 {
                    let e = if i == j { 0.5 * trace } else { 0.0 };
                    qo[3 * i + j] = e - jc[3 * i + j] + m * c[i] * c[j];
                }
            }
            let tr_q = qo[0] + qo[4] + qo[8];
            let r2 = g.dot(r0, r0);
            let r = g.sqrt(r2);
            let rb = mat_vec(g, lambda, r0); // R ν_b
            let so: Vec<ExprId> = consts(g, &[m * c[0], m * c[1], m * c[2]]);
            let rs = g.dot(&rb, &so); // R ν_b·S_O
            let first = g.div(rs, r2);
            let qoc = consts(g, &qo);
            let qr = mat_vec(g, &v9(&qoc), &rb);
            let rqr = g.dot(&rb, &qr); // R² ν_bᵀ Q ν_b
            let three = g.constant(3.0);
            let a = g.mul(three, rqr);
            let trq = g.constant(tr_q);
            let t = g.mul(trq, r2);
            let num = g.sub(a, t);
            let two = g.constant(2.0);
            let r4 = g.powi(r2, 2);
            let den = g.mul(two, r4);
            let second = g.div(num, den);
            let mm = g.constant(m);
            let s = g.sub(mm, first);
            let bracket = g.add(s, second);
            let k = g.constant(-mu);
            let kr = g.div(k, r);
            g.mul(kr, bracket)
        }
    }
}

/// MacCullagh's term `−μ/(2R³) (tr J_c − 3 nᵀ J_c n)` of the body's
/// potential at its centre of mass `xc` (`n = Λ X_c/R`), and `R = |X_c|`.
fn maccullagh(g: &mut Graph, mu: f64, body: &Body, lambda: &M3, xc: &V3) -> (ExprId, ExprId) {
    let jc = &body.inertia;
    let trace = jc[0] + jc[4] + jc[8];
    let r2 = g.dot(xc, xc);
    let r = g.sqrt(r2);
    let xb = mat_vec(g, lambda, xc);
    let jcc = consts(g, jc);
    let jx = mat_vec(g, &v9(&jcc), &xb);
    let xjx = g.dot(&xb, &jx); // R² nᵀ J n
    let tr = g.constant(trace);
    let t1 = g.mul(tr, r2);
    let three = g.constant(3.0);
    let t2 = g.mul(three, xjx);
    let num = g.sub(t1, t2); // R² (tr J − 3 nᵀ J n)
    let r5 = g.powi(r, 5);
    let k = g.constant(-0.5 * mu);
    let quad = g.div(num, r5);
    (r, g.mul(k, quad))
}

/// `g(R₀ + d) − g(R₀)` of the central field `g(X) = −μ X/|X|³`, without the
/// cancellation of two ~μ/R² vectors (Encke's method, Battin's `f(q)`):
/// with `q = d·(2R₀ + d)/R₀²`, `|X|³ = R₀³ s³` (`s³ = (1 + q)^{3/2}`) and
/// `1 − s³ = −f`, `f = q (3 + 3q + q²)/(1 + s³)` (an exact rearrangement),
/// `g(R₀ + d) − g(R₀) = −μ/(R₀³ s³) (d − f R₀)`.
/// Every term is of the size of the result: its rounding is ε relative to
/// the tidal acceleration, not to `g`.
pub(crate) fn encke_difference(g: &mut Graph, mu: f64, r0: &V3, d: &V3) -> V3 {
    let two = g.constant(2.0);
    let three = g.constant(3.0);
    let r0_2 = g.dot(r0, r0);
    let r0_2d = scale3(g, two, r0);
    let s = add3(g, &r0_2d, d);
    let num = g.dot(d, &s);
    let q = g.div(num, r0_2); // |X|²/R₀² − 1
    let one_q = g.add(Graph::ONE, q);
    let root = g.sqrt(one_q);
    let s3 = g.mul(one_q, root); // (1 + q)^{3/2}
    let poly = {
        let q2 = g.powi(q, 2);
        let tq = g.mul(three, q);
        let a = g.add(three, tq);
        g.add(a, q2)
    };
    let den = g.add(Graph::ONE, s3);
    let qp = g.mul(q, poly);
    let f = g.div(qp, den);
    let fr0 = scale3(g, f, r0);
    let bracket = sub3(g, d, &fr0);
    let r0_3 = {
        let r = g.sqrt(r0_2);
        g.mul(r0_2, r)
    };
    let x3 = g.mul(r0_3, s3);
    let kmu = g.constant(-mu);
    let k = g.div(kmu, x3);
    scale3(g, k, &bracket)
}

/// `g(R₀) = −μ R₀/|R₀|³`, the reference field of the inertial formulation in
/// the exact central field (`None` otherwise: no reference).
fn reference_gravity(g: &mut Graph, gravity: &Gravity, frame: Formulation, r0: &V3) -> Option<V3> {
    match (gravity, frame) {
        (
            Gravity::Central {
                mu,
                linearised: false,
            },
            Formulation::Inertial,
        ) => {
            let r2 = g.dot(r0, r0);
            let r = g.sqrt(r2);
            let r3 = g.mul(r2, r);
            let kmu = g.constant(-mu);
            let k = g.div(kmu, r3);
            Some(scale3(g, k, r0))
        }
        _ => None,
    }
}

fn v9(v: &[ExprId]) -> M3 {
    std::array::from_fn(|k| v[k])
}

/// Lower a system with one rigid body: the body's kernels and node kinds.
/// Element kernels are built by the caller with frame coordinates at both
/// ends (attachments read from [`AttachmentIr::frame_position`]).
pub(crate) fn lower_body(g: &mut Graph, system: &System) -> BodyIr {
    assert_eq!(system.bodies.len(), 1, "one rigid body per system");
    let body = &system.bodies[0];
    let frame = system.formulation;
    let n_att = body.attitude.n_coords();
    let bq = symbols(g, "bq", 3 + n_att);
    let w = symbols(g, "w", 6);
    let r0 = v3(&bq[..3]);
    let vt = v3(&w[..3]);
    let omega = v3(&w[3..]);
    let (lambda, att_rates, gimbal) = attitude_kinematics(g, body.attitude, &bq[3..], &omega);
    let c = body.centre_of_mass;
    let cc: V3 = v3(&consts(g, &c));
    let oxc = cross(g, &omega, &cc);

    // Translational kinematics and the centre of mass's frame velocity.
    let (r0_rate, vc, frame_omega) = match frame {
        Formulation::BodyFrame => {
            let rd = mat_t_vec(g, &lambda, &vt);
            (rd, add3(g, &vt, &oxc), omega)
        }
        Formulation::Inertial => {
            let rot = mat_t_vec(g, &lambda, &oxc);
            (sub3(g, &vt, &rot), vt, [Graph::ZERO; 3])
        }
    };
    let coordinate_rates: Vec<ExprId> = r0_rate.iter().copied().chain(att_rates).collect();
    let k_b = partials(g, &coordinate_rates, &w);

    // Kane for the body: centre of mass (m_B, V_c) and rotation (J_c, ω).
    let p_c = partials(g, &vc, &w);
    let p_w = partials(g, &omega, &w);
    let vc_dot = {
        let t: Vec<ExprId> = vc
            .iter()
            .map(|&e| rate(g, e, &bq, &coordinate_rates))
            .collect();
        let oxv = cross(g, &frame_omega, &vc);
        add3(g, &v3(&t), &oxv)
    };
    let jc: M3 = v9(&consts(g, &body.inertia));
    let jw = mat_vec(g, &jc, &omega);
    let gyro = cross(g, &omega, &jw);
    let mut m_b = gram(g, body.mass, &p_c, 6, &p_c, 6);
    let jp = {
        // Jc P_ω, then P_ωᵀ (Jc P_ω).
        let mut out = vec![Graph::ZERO; 18];
        for i in 0..3 {
            for k in 0..6 {
                let terms: Vec<ExprId> = (0..3)
                    .map(|j| g.mul(jc[3 * i + j], p_w[6 * j + k]))
                    .collect();
                out[6 * i + k] = g.sum(terms);
            }
        }
        gram(g, 1.0, &p_w, 6, &out, 6)
    };
    for (a, b) in m_b.iter_mut().zip(&jp) {
        *a = g.add(*a, *b);
    }
    let mass_matrix: Vec<f64> = m_b
        .iter()
        .map(|&e| {
            g.as_const(e)
                .expect("the body's own mass matrix is constant in both formulations")
        })
        .collect();
    let mass_inverse = invert(&mass_matrix, 6).expect("singular body mass matrix");
    let h_trans = {
        let mv: Vec<ExprId> = vc_dot.to_vec();
        let h = transpose_mul(g, &p_c, 6, &mv);
        let m = g.constant(body.mass);
        h.iter().map(|&x| g.mul(m, x)).collect::<Vec<_>>()
    };
    let h_rot = transpose_mul(g, &p_w, 6, &gyro);

    // Inertial positions and velocities.
    let lt_c = mat_t_vec(g, &lambda, &cc);
    let xc = add3(g, &r0, &lt_c);
    let (xc_dot, origin_velocity) = match frame {
        Formulation::BodyFrame => (mat_t_vec(g, &lambda, &vc), r0_rate),
        Formulation::Inertial => (vc, r0_rate),
    };

    // Gravity on the body and its generalized force −Kᵀ ∂U/∂q_b.
    let u_b = body_gravity(g, &system.gravity, body, &r0, &lambda, &xc);
    let grad: Vec<ExprId> = bq.iter().map(|&s| g.diff(u_b, s)).collect();
    let q_b: Vec<ExprId> = transpose_mul(g, &k_b, 6, &grad)
        .into_iter()
        .map(|x| g.neg(x))
        .collect();
    // The same less the reference field's `(m_B g(R₀), 0)`, term by term:
    // MacCullagh's term by its potential, the monopole as the force
    // `m_B (g(X_c) − g(R₀))` at the centre of mass (partial velocity `P_c`).
    let reference = reference_gravity(g, &system.gravity, frame, &r0);
    let q_b_rel = match (&reference, &system.gravity) {
        (Some(_), Gravity::Central { mu, .. }) => {
            let top_left_is_mass = (0..36).all(|e| {
                let (i, j) = (e / 6, e % 6);
                let want = match (i < 3, j < 3) {
                    (true, true) if i == j => body.mass,
                    (true, true) | (true, false) | (false, true) => 0.0,
                    (false, false) => mass_matrix[e],
                };
                mass_matrix[e] == want
            });
            assert!(
                top_left_is_mass,
                "the reference field's u̇₀ = (g(R₀), 0) needs M_B = diag(m_B E, J_c)"
            );
            let (_, quad) = maccullagh(g, *mu, body, &lambda, &xc);
            let grad: Vec<ExprId> = bq.iter().map(|&s| g.diff(quad, s)).collect();
            let q_quad = transpose_mul(g, &k_b, 6, &grad);
            let tidal = encke_difference(g, *mu, &r0, &lt_c);
            let mb = g.constant(body.mass);
            let f_c = scale3(g, mb, &tidal);
            let q_mono = transpose_mul(g, &p_c, 6, &f_c);
            q_quad
                .iter()
                .zip(&q_mono)
                .map(|(&a, &b)| g.sub(b, a))
                .collect()
        }
        _ => q_b.clone(),
    };
    let reference_acceleration: Vec<ExprId> = match reference {
        Some(g0) => g0.iter().copied().chain([Graph::ZERO; 3]).collect(),
        None => vec![Graph::ZERO; 6],
    };

    // Attachments: frame position, partial velocities, their force share.
    let ctx_o = v3(&symbols(g, "o", 3));
    let ctx_l = v9(&symbols(g, "l", 9));
    let mut attachments = Vec::new();
    let mut fa_all = Vec::new();
    let mut force = q_b.clone();
    let mut force_rel = q_b_rel;
    // A deploying body: the store sits at the exit attachment `E`.
    let store_at = system
        .deployers
        .first()
        .map(|d| d.exit)
        .filter(|&e| matches!(system.points[e].kind, PointKind::Attached { .. }));
    let mut store_e: Option<(V3, Vec<ExprId>, V3)> = None;
    for (pi, p) in system.points.iter().enumerate() {
        let PointKind::Attached { offset, .. } = p.kind else {
            continue;
        };
        let k = attachments.len();
        let pc: V3 = v3(&consts(g, &offset));
        let fa = v3(&symbols(g, &format!("fa{k}_"), 3));
        let lt_p_ctx = mat_t_vec(g, &ctx_l, &pc);
        // Inertial formulation: relative to `O`, inertial axes.
        let frame_position = match frame {
            Formulation::BodyFrame => pc.to_vec(),
            Formulation::Inertial => lt_p_ctx.to_vec(),
        };
        let oxp = cross(g, &omega, &pc);
        let (vp, velocity) = match frame {
            Formulation::BodyFrame => {
                let vp = add3(g, &vt, &oxp);
                let vel = mat_t_vec(g, &lambda, &vp);
                (vp, vel)
            }
            Formulation::Inertial => {
                let rel = sub3(g, &oxp, &oxc);
                let rot = mat_t_vec(g, &lambda, &rel);
                let vp = add3(g, &vt, &rot);
                (vp, vp)
            }
        };
        let p_p = partials(g, &vp, &w);
        if store_at == Some(pi) {
            store_e = Some((vp, p_p.clone(), pc));
        }
        let share = transpose_mul(g, &p_p, 6, &fa);
        for (a, b) in force.iter_mut().zip(&share) {
            *a = g.add(*a, *b);
        }
        for (a, b) in force_rel.iter_mut().zip(&share) {
            *a = g.add(*a, *b);
        }
        let lt_p = mat_t_vec(g, &lambda, &pc);
        attachments.push(AttachmentIr {
            point: pi,
            frame_position,
            position: add3(g, &r0, &lt_p).to_vec(),
            velocity: velocity.to_vec(),
        });
        fa_all.extend(fa);
    }
    let mut rhs: Vec<ExprId> = (0..6)
        .map(|i| {
            let h = g.add(h_trans[i], h_rot[i]);
            g.sub(force_rel[i], h)
        })
        .collect();
    let a_inv = |g: &mut Graph, x: &[ExprId]| -> Vec<ExprId> {
        (0..6)
            .map(|r| {
                let terms: Vec<ExprId> = (0..6)
                    .map(|c| {
                        let k = g.constant(mass_inverse[6 * r + c]);
                        g.mul(k, x[c])
                    })
                    .collect();
                g.sum(terms)
            })
            .collect()
    };
    let mut kinetic = {
        let vv = g.dot(&vc, &vc);
        let hm = g.constant(0.5 * body.mass);
        let t = g.mul(hm, vv);
        let wjw = g.dot(&omega, &jw);
        let half = g.constant(0.5);
        let r = g.mul(half, wjw);
        g.add(t, r)
    };
    let mut u_b = u_b;
    let mb = g.constant(body.mass);
    let mut lin = scale3(g, mb, &xc_dot);
    let mut ang = {
        let orb = cross(g, &xc, &lin);
        let spin = mat_t_vec(g, &lambda, &jw);
        add3(g, &orb, &spin)
    };
    let mut store_block = None;
    let acceleration: Vec<ExprId> = match store_e {
        None => a_inv(g, &rhs),
        Some((vp, p_e, pe)) => {
            // The store, a point mass `m_s` rigidly at `E` (docs/deployment.md,
            // "A deployer at a body"): its velocity terms, gravity and mass
            // join the body's equations, `(A + m_s PᵀP) u̇ = b`, solved by
            // Woodbury's identity around the constant `A⁻¹`:
            // `u̇ = y − A⁻¹Pᵀ f`, `y = A⁻¹b`, `f = m_s (E + m_s C)⁻¹ P y`,
            // `C = P A⁻¹ Pᵀ` (E's collision matrix on the bare body).
            let ms = g.symbol("store_m");
            let c_e = {
                let t: Vec<ExprId> = vp
                    .iter()
                    .map(|&e| rate(g, e, &bq, &coordinate_rates))
                    .collect();
                let oxv = cross(g, &frame_omega, &vp);
                add3(g, &v3(&t), &oxv)
            };
            let lt_e = mat_t_vec(g, &lambda, &pe);
            let xe = add3(g, &r0, &lt_e);
            let u_s1 = point_gravity(g, &system.gravity, 1.0, &xe, &r0, &lt_e);
            let u_s = g.mul(ms, u_s1);
            let grad: Vec<ExprId> = bq.iter().map(|&s| g.diff(u_s, s)).collect();
            let q_s: Vec<ExprId> = transpose_mul(g, &k_b, 6, &grad)
                .into_iter()
                .map(|x| g.neg(x))
                .collect();
            // Less the reference field's share, as for the body.
            let q_s_rel = match (&reference, &system.gravity) {
                (Some(_), Gravity::Central { mu, .. }) => {
                    let tidal = encke_difference(g, *mu, &r0, &lt_e);
                    let f = scale3(g, ms, &tidal);
                    transpose_mul(g, &p_e, 6, &f)
                }
                _ => q_s.clone(),
            };
            let inertia = {
                let mc = scale3(g, ms, &c_e);
                transpose_mul(g, &p_e, 6, &mc)
            };
            for i in 0..6 {
                force[i] = g.add(force[i], q_s[i]);
                let b = g.add(rhs[i], q_s_rel[i]);
                rhs[i] = g.sub(b, inertia[i]);
            }
            let y = a_inv(g, &rhs);
            let z: Vec<ExprId> = (0..3).map(|i| g.dot(&p_e[6 * i..6 * i + 6], &y)).collect();
            // C = P A⁻¹ Pᵀ, then E + m_s C and its adjugate.
            let mut big: M3 = [Graph::ZERO; 9];
            for i in 0..3 {
                let col: Vec<ExprId> = (0..6).map(|k| p_e[6 * i + k]).collect();
                let ac = a_inv(g, &col);
                for j in 0..3 {
                    let cij = g.dot(&p_e[6 * j..6 * j + 6], &ac);
                    let m = g.mul(ms, cij);
                    big[3 * j + i] = if i == j { g.add(Graph::ONE, m) } else { m };
                }
            }
            let det = det3(g, &big);
            let adj = adjugate3(g, &big);
            let az = mat_vec(g, &adj, &v3(&z));
            let k = g.div(ms, det);
            let f = scale3(g, k, &az);
            let pf = transpose_mul(g, &p_e, 6, &f);
            let apf = a_inv(g, &pf);
            // Energy, momentum and mass block of the store.
            let vv = g.dot(&vp, &vp);
            let half = g.constant(0.5);
            let hm = g.mul(half, ms);
            let t = g.mul(hm, vv);
            kinetic = g.add(kinetic, t);
            u_b = g.add(u_b, u_s);
            let ve = match frame {
                Formulation::BodyFrame => mat_t_vec(g, &lambda, &vp),
                Formulation::Inertial => vp,
            };
            let ls = scale3(g, ms, &ve);
            let hs = cross(g, &xe, &ls);
            lin = add3(g, &lin, &ls);
            ang = add3(g, &ang, &hs);
            let block = gram(g, 1.0, &p_e, 6, &p_e, 6);
            store_block = Some(block.iter().map(|&x| g.mul(ms, x)).collect());
            (0..6).map(|i| g.sub(y[i], apf[i])).collect()
        }
    };
    let momentum = lin.iter().chain(&ang).copied().collect();
    let context = r0.iter().chain(&lambda).copied().collect();

    let nodes = node_kernels(g, system, frame, &ctx_o, &ctx_l);
    BodyIr {
        name: body.name.clone(),
        attitude: body.attitude,
        formulation: frame,
        coord_offset: body.coord_offset,
        dof_offset: body.dof_offset,
        coords: bq,
        rates: w,
        context,
        coordinate_rates,
        mass_matrix,
        mass_inverse,
        attachment_forces: fa_all,
        force,
        acceleration,
        reference_acceleration,
        kinetic,
        gravity: u_b,
        origin_velocity: origin_velocity.to_vec(),
        com_position: xc.to_vec(),
        com_velocity: xc_dot.to_vec(),
        momentum,
        gimbal,
        attachments,
        nodes,
        store_block,
    }
}

fn node_kernels(
    g: &mut Graph,
    system: &System,
    frame: Formulation,
    ctx_o: &V3,
    ctx_l: &M3,
) -> Vec<NodeKernel> {
    let mut external: Vec<Option<Vec<f64>>> = vec![None; system.points.len()];
    for f in &system.forces {
        let e = external[f.point].get_or_insert_with(|| vec![0.0; 3]);
        for (x, y) in e.iter_mut().zip(&f.force) {
            *x += y;
        }
    }
    let mut kinds: Vec<(Vec<u64>, NodeKernel)> = Vec::new();
    // A deploying tether's material nodes: their runs exist as far as the
    // deployed count `nd` goes.
    let material = system
        .deployers
        .first()
        .map_or(0..0, |d| d.first_point..d.first_point + d.capacity);
    for (pi, p) in system.points.iter().enumerate() {
        if !matches!(p.kind, PointKind::Free) {
            continue;
        }
        let deployed = material.contains(&pi).then_some(0);
        let mut key = vec![p.mass.to_bits()];
        if let Some(e) = &external[pi] {
            key.extend(e.iter().map(|x| x.to_bits()));
        }
        let ki = match kinds.iter().position(|(k, _)| *k == key) {
            Some(i) => i,
            None => {
                kinds.push((
                    key,
                    node_kernel(g, system, frame, p, external[pi].clone(), ctx_o, ctx_l),
                ));
                kinds.len() - 1
            }
        };
        let k = &mut kinds[ki].1;
        match k.runs.last_mut() {
            Some(r)
                if r.point + r.count == pi
                    && r.dof + 3 * r.count == p.dof_offset
                    && r.deployed == deployed =>
            {
                r.count += 1
            }
            _ => k.runs.push(PointRun {
                point: pi,
                dof: p.dof_offset,
                count: 1,
                deployed,
            }),
        }
    }
    kinds.into_iter().map(|(_, k)| k).collect()
}

fn node_kernel(
    g: &mut Graph,
    system: &System,
    frame: Formulation,
    p: &Point,
    external_force: Option<Vec<f64>>,
    ctx_o: &V3,
    ctx_l: &M3,
) -> NodeKernel {
    let m = p.mass;
    let q = symbols(g, "q", 3);
    let v = symbols(g, "v", 3);
    let fin = symbols(g, "f", 3);
    let ab = symbols(g, "ab", 6);
    let w = symbols(g, "w", 6);
    let (r, rd) = (v3(&q), v3(&v));
    let vt = v3(&w[..3]);
    let omega = v3(&w[3..]);
    // Position, frame velocity, frame rotation; `d = X − R₀` (inertial axes)
    // keeps its digits in both (never a difference of ~7e6 m numbers).
    let (x, d, vel, frame_omega) = match frame {
        Formulation::BodyFrame => {
            let d = mat_t_vec(g, ctx_l, &r);
            let x = add3(g, ctx_o, &d);
            let oxr = cross(g, &omega, &r);
            let s = add3(g, &vt, &oxr);
            (x, d, add3(g, &s, &rd), omega)
        }
        Formulation::Inertial => {
            // r = X − R₀, inertial axes: V = Ṙ₀ + ṙ, Ṙ₀ = V_c − Λᵀ(ω × c).
            let c = v3(&consts(g, &system.bodies[0].centre_of_mass));
            let oxc = cross(g, &omega, &c);
            let rot = mat_t_vec(g, ctx_l, &oxc);
            let r0_rate = sub3(g, &vt, &rot);
            let x = add3(g, ctx_o, &r);
            (x, r, add3(g, &r0_rate, &rd), [Graph::ZERO; 3])
        }
    };
    let inertial_velocity = match frame {
        Formulation::BodyFrame => mat_t_vec(g, ctx_l, &vel),
        Formulation::Inertial => vel,
    };
    let gravity = point_gravity(g, &system.gravity, m, &x, ctx_o, &d);
    let ext = match &external_force {
        Some(f) => {
            let k: Vec<ExprId> = f.iter().map(|&fi| g.constant(-fi)).collect();
            g.dot(&k, &x)
        }
        None => Graph::ZERO,
    };
    let potential = g.add(gravity, ext);
    let force: Vec<ExprId> = q
        .iter()
        .map(|&s| {
            let dv = g.diff(potential, s);
            g.neg(dv)
        })
        .collect();
    let jacobian = partials(g, &force, &q);
    // The force less the reference field's `m g(R₀)` (see `lower_body`).
    let force_rel: Vec<ExprId> = match (&system.gravity, frame) {
        (
            Gravity::Central {
                mu,
                linearised: false,
            },
            Formulation::Inertial,
        ) => {
            let tidal = encke_difference(g, *mu, ctx_o, &r);
            let mm = g.constant(m);
            let ext: Vec<ExprId> = match &external_force {
                Some(f) => consts(g, f),
                None => vec![Graph::ZERO; 3],
            };
            (0..3)
                .map(|i| {
                    let t = g.mul(mm, tidal[i]);
                    g.add(t, ext[i])
                })
                .collect()
        }
        _ => force.clone(),
    };

    // Kane: partial velocities, mass blocks, velocity terms.
    let p_i = partials(g, &vel, &v);
    let p_b = partials(g, &vel, &w);
    let identity = p_i
        .iter()
        .enumerate()
        .all(|(k, &e)| g.as_const(e) == Some(if k / 3 == k % 3 { 1.0 } else { 0.0 }));
    assert!(
        identity,
        "a node's own partial velocity must be the identity for the O(n) solve"
    );
    let mass_block = gram(g, m, &p_i, 3, &p_i, 3);
    let coupling = gram(g, m, &p_i, 3, &p_b, 6);
    let body_block = gram(g, m, &p_b, 6, &p_b, 6);
    if force_rel != force {
        // The reference field gives the body u̇₀ = (g(R₀), 0); the node's
        // share of it, P_b u̇₀, must be g(R₀) for its force to drop m g(R₀).
        let translates = (0..18).all(|e| {
            let (i, k) = (e / 6, e % 6);
            let want = if k < 3 && i == k { 1.0 } else { 0.0 };
            k >= 3 || g.as_const(p_b[e]) == Some(want)
        });
        assert!(
            translates,
            "a node's partial velocity on the body's translation must be the identity"
        );
    }
    // Velocity terms: the node's own rates and the rates of the context
    // it reads, `Λ̇ = −ω̃ Λ` (the frame velocity may carry `Λᵀ(ω × c)`).
    let c_i = {
        let mut xs: Vec<ExprId> = q.clone();
        let mut rates: Vec<ExprId> = v.clone();
        for j in 0..3 {
            let col = [ctx_l[j], ctx_l[3 + j], ctx_l[6 + j]];
            let wc = cross(g, &omega, &col);
            for i in 0..3 {
                xs.push(ctx_l[3 * i + j]);
                rates.push(g.neg(wc[i]));
            }
        }
        let t: Vec<ExprId> = vel.iter().map(|&e| rate(g, e, &xs, &rates)).collect();
        let oxv = cross(g, &frame_omega, &vel);
        add3(g, &v3(&t), &oxv)
    };
    // r̈ = (1/m)(F + f) − c − P_b u̇   (M_ii = m E, M_ib = m P_b).
    let inv_m = g.constant(1.0 / m);
    let acceleration: Vec<ExprId> = (0..3)
        .map(|i| {
            let ff = g.add(force_rel[i], fin[i]);
            let a = g.mul(inv_m, ff);
            let pb: Vec<ExprId> = (0..6).map(|k| g.mul(p_b[6 * i + k], ab[k])).collect();
            let pbu = g.sum(pb);
            let s = g.add(c_i[i], pbu);
            g.sub(a, s)
        })
        .collect();
    let kinetic = {
        let vv = g.dot(&vel, &vel);
        let hm = g.constant(0.5 * m);
        g.mul(hm, vv)
    };
    let mm = g.constant(m);
    let lin = scale3(g, mm, &inertial_velocity);
    let ang = cross(g, &x, &lin);
    NodeKernel {
        mass: m,
        external_force,
        coords: q,
        rates: v,
        force_inputs: fin,
        position: x.to_vec(),
        velocity: inertial_velocity.to_vec(),
        kinetic,
        gravity,
        external: ext,
        force,
        jacobian,
        acceleration,
        mass_block,
        coupling,
        body_block,
        momentum: lin.iter().chain(&ang).copied().collect(),
        runs: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tape::Tape;

    /// `encke_difference` evaluated at `(r0, d)` and the naive
    /// `g(R₀ + d) − g(R₀)` in f64.
    fn encke_and_naive(mu: f64, r0: [f64; 3], d: [f64; 3]) -> ([f64; 3], [f64; 3]) {
        let mut g = Graph::new();
        let rs = v3(&symbols(&mut g, "r", 3));
        let ds = v3(&symbols(&mut g, "d", 3));
        let out = encke_difference(&mut g, mu, &rs, &ds);
        let mut env = vec![0.0; g.symbols().len()];
        for i in 0..3 {
            env[g.symbol_index(&format!("r{i}")).unwrap() as usize] = r0[i];
            env[g.symbol_index(&format!("d{i}")).unwrap() as usize] = d[i];
        }
        let e = Tape::new(&g, &out).eval_vec(&env);
        let field = |x: [f64; 3]| {
            let r = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
            x.map(|c| -mu * c / (r * r * r))
        };
        let x = [0, 1, 2].map(|i| r0[i] + d[i]);
        let (gx, g0) = (field(x), field(r0));
        ([e[0], e[1], e[2]], [0, 1, 2].map(|i| gx[i] - g0[i]))
    }

    fn norm(a: [f64; 3]) -> f64 {
        (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
    }

    #[test]
    fn encke_difference_is_the_field_difference() {
        // Where the naive difference is accurate (|d| ~ |R₀|: its rounding
        // is a few ε of |g| ~ |Δg|), the rearrangement must agree to
        // rounding; 1e-13 of |Δg| fails for any wrong term (the terms of f
        // are O(q), O(q²), O(q³)). Outward, inward (q < 0), sideways.
        let mu = 3.986e14;
        let r0 = [4.0e6, -3.0e6, 2.5e6];
        for d in [
            [1.0e6, 2.0e5, -3.0e5],
            [-2.0e6, 1.5e6, -1.25e6],
            [0.0, 2.0e6, 2.4e6],
            [3.0e5, -7.0e5, 9.0e5],
        ] {
            let (e, n) = encke_and_naive(mu, r0, d);
            let rel = norm([0, 1, 2].map(|i| e[i] - n[i])) / norm(n);
            assert!(rel < 1e-13, "d = {d:?}: {rel:e}");
        }
        // In orbit (|d|/R ≈ 1.5e-4) against the tidal expansion to second
        // order, −(μ/R³)[d − 3aR₀ + R₀(7.5a² − 1.5b) − 3a d], a = ν·d/R,
        // b = |d|²/R²: the third-order rest is ~(d/R)² ≈ 2e-8 relative.
        let r0 = [6.0e6, 2.0e6, -2.5e6];
        let d = [-700.0, 400.0, 500.0];
        let (e, _) = encke_and_naive(mu, r0, d);
        let r = norm(r0);
        let a = (0..3).map(|i| r0[i] * d[i]).sum::<f64>() / (r * r);
        let b = (0..3).map(|i| d[i] * d[i]).sum::<f64>() / (r * r);
        let k = -mu / (r * r * r);
        let series = [0, 1, 2].map(|i| {
            k * (d[i] - 3.0 * a * r0[i] + r0[i] * (7.5 * a * a - 1.5 * b) - 3.0 * a * d[i])
        });
        let rel = norm([0, 1, 2].map(|i| e[i] - series[i])) / norm(series);
        assert!(rel < 1e-7, "{rel:e}");
    }
}
