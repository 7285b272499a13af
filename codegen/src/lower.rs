//! Lowering of a [`System`] into the model IR: one symbolic kernel per *kind*
//! of element and of point, all derived from energies by differentiation.
//!
//! - An element kind is (law, `EF`, `l`, the kinds of its two endpoints with
//!   their constants). Its kernel has the local coordinates of its ends as
//!   symbols `qa*`, `qb*` and gives the elastic energy `V = N² l/(2 EF)`,
//!   tension `N`, length `L`, strain `(L − l)/l`, local forces `−∂V/∂q`, the
//!   dense local Jacobian `∂F/∂q` and, for tension-only elements, the event
//!   function `L − l`.
//! - A point kind is (its `PointKind` with constants, mass, the external force
//!   on it; fixed points also their position). Its kernel has symbols `q*`,
//!   `v*` (and `f*` for the accelerations) and gives the position `x(q)`,
//!   velocity `(∂x/∂q) v`, kinetic energy `T = ½ m |ẋ|²`, mass block
//!   `∂²T/∂v²`, gravity potential `−m g·x`, external potential `−P·x`, their
//!   forces and Jacobian, and `a = M⁻¹ f` (the block is constant for every
//!   current kind; it is inverted here, at compile time).
//!
//! Instances of a kind are grouped in [`ElementRun`]s / [`PointRun`]s: runs of
//! consecutive elements (points) whose dof offsets advance by a fixed stride,
//! so an interior of a tether is one run whatever its length, and the emitted
//! code's size follows the number of kinds, not of nodes.
//!
//! Fixed points carry no gravity or external potential (a constant).

use std::collections::HashMap;

use tros_spec::{Gravity, Law, PointKind, System};

pub use crate::body::{AttachmentIr, BodyIr, NodeKernel};
use crate::factor::factor_outputs;
use crate::ir::{ExprId, Graph};

/// The lowered model: kernels per kind and where their instances sit.
#[derive(Debug, Clone)]
pub struct ModelIr {
    pub name: String,
    pub source: String,
    pub spec_hash: String,
    pub dimensions: usize,
    pub n_dof: usize,
    pub n_points: usize,
    pub n_elements: usize,
    /// Element index of each event, in event order.
    pub event_elements: Vec<usize>,
    pub graph: Graph,
    pub elements: Vec<ElementKernel>,
    /// Point kinds (empty for a system with a body: its nodes are in
    /// [`BodyIr::nodes`]).
    pub points: Vec<PointKernel>,
    /// The rigid body and its nodes, for a system with one.
    pub body: Option<BodyIr>,
    /// The deploying tether, for a system with one.
    pub deploy: Option<DeployIr>,
}

/// Consecutive instances of an element kind: instance `k < count` is element
/// `element + k` with end dofs at `dof_a + k·stride`, `dof_b + k·stride`
/// and (tension-only) event `event + k`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ElementRun {
    pub element: usize,
    pub dof_a: usize,
    pub dof_b: usize,
    pub event: usize,
    pub count: usize,
    /// For a run along a deploying tether: the instances that exist are
    /// the first `clamp(n + offset, 0, count)`, `n` the deployed node
    /// count read from the state; `count` is then the capacity.
    pub deployed: Option<isize>,
}

/// Consecutive instances of a point kind: point `point + k` with dofs at
/// `dof + k·n_dof`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PointRun {
    pub point: usize,
    pub dof: usize,
    pub count: usize,
    /// As [`ElementRun::deployed`]: the material nodes of a deploying
    /// tether, of which the first `clamp(n + offset, 0, count)` exist.
    pub deployed: Option<isize>,
}

impl ElementRun {
    /// Whether the run's length is read from the state.
    pub fn is_dynamic(&self) -> bool {
        self.deployed.is_some()
    }
}

impl PointRun {
    pub fn is_dynamic(&self) -> bool {
        self.deployed.is_some()
    }
}

/// The exit element of a deploying tether (`docs/deployment.md`): from the
/// newest material node `n` (the far end while `n = 0`) to the exit point
/// `E`, rest length `l₁` read from the state, stiffness `EA/p(l₁)` (`p`
/// the softening cubic, `l_s` at `l₁ = 0`, `l₁` at `l₁ = l`),
/// length regularised as `D = √(|x_E − x_n|² + δ²)` so that a node born
/// at `E` has finite forces.
#[derive(Debug, Clone)]
pub struct ExitKernel {
    pub law: Law,
    pub ea: f64,
    /// `l_s = p(0)`.
    pub softening: f64,
    /// `δ` of the regularised length.
    pub regularisation: f64,
    /// `E` at an anchor (fixed); `None` when `E` is a node's `qe*`.
    pub exit_position: Option<Vec<f64>>,
    /// Symbols `qa*` (the node's coordinates), `exit_l` (l₁) and, for a
    /// deployer at a node, `qe*` (its coordinates).
    pub coords: Vec<ExprId>,
    pub rest_length: ExprId,
    pub energy: ExprId,
    pub tension: ExprId,
    pub length: ExprId,
    /// `(D − l₁)/p(l₁)`: the strain the tension is `EA` times.
    pub strain: ExprId,
    /// `D − l₁` for a tension-only tether.
    pub event: Option<ExprId>,
    /// `∂U₁/∂l₁`: the deployer's power is this times `l̇₁`.
    pub energy_rate: ExprId,
    /// `−∂U₁/∂[qa, qe]` (`qe` only for a deployer at a node).
    pub force: Vec<ExprId>,
    /// Row-major over `[qa, qe]`.
    pub jacobian: Vec<ExprId>,
    pub eval_force: Vec<ExprId>,
    pub eval_jacobian: Vec<ExprId>,
}

/// An output of the exit kernel and how it is stored (emission).
pub(crate) type ExitOutput = (ExprId, crate::emit::Store);

/// A deploying tether as the kernels see it.
#[derive(Debug, Clone)]
pub struct DeployIr {
    pub exit: ExitKernel,
    /// Dof of material node 1; node `k` at `first_dof + (k−1)·dim`.
    pub first_dof: usize,
    /// The far end's dof (the exit element's node while `n = 0`).
    pub far_dof: usize,
    pub capacity: usize,
    pub first_point: usize,
    pub exit_element: usize,
    /// Event of the exit element (tension-only tethers).
    pub exit_event: Option<usize>,
    /// `E`'s dof for a deployer at a node.
    pub exit_dof: Option<usize>,
    /// `E`'s attachment index for a deploying body (its `qe*` are the
    /// attachment's frame position, its forces there go to the body).
    pub exit_attachment: Option<usize>,
    /// Entries of `q` between the deployed nodes and `l₁`: a deploying
    /// body's coordinates (0 without a body).
    pub body_coords: usize,
    /// The newest nominal element `(n−1)–n` (`F–n` for `n = 1`): rest
    /// length `l`, stiffness `EA/q(l₁)` with `q = l + l₁ − p(l₁)`, so that it
    /// and the exit element together have the compliance of `l + l₁` of
    /// tether (`docs/deployment.md`, "Births without a transient"). Its
    /// coordinates are `[qa, exit_l, qb]` like the exit kernel's at a node.
    pub newest: ExitKernel,
    /// Element index of `F–1`; the newest is `first_element + n − 1`.
    pub first_element: usize,
    /// Event of element `F–1` (tension-only tethers); the newest's is
    /// `first_event + n − 1`.
    pub first_event: Option<usize>,
    /// `(μ, L_tot, l)` for a deployer at a node: its mass includes the
    /// store `μ (L_tot − (n + ½) l)`, the symbol `store_m` in its kernel.
    pub store: Option<[f64; 3]>,
}

impl ExitKernel {
    /// Local coordinates the force and Jacobian run over: the node's and,
    /// for a deployer at a node, `E`'s.
    pub fn n_local(&self) -> usize {
        self.force.len()
    }
}

/// Kernel of one element kind.
#[derive(Debug, Clone)]
pub struct ElementKernel {
    pub law: Law,
    pub ea: f64,
    pub rest_length: f64,
    pub kind_a: PointKind,
    pub kind_b: PointKind,
    /// Number of dofs of each end (`0` for a fixed end).
    pub n_a: usize,
    pub n_b: usize,
    /// For a system with a body: which end is which attachment (its local
    /// coordinates are the attachment's frame position, not dofs).
    pub attached: [Option<usize>; 2],
    /// Dof stride between consecutive instances of a run.
    pub stride: usize,
    /// Local coordinate symbols: `n_a` of end a then `n_b` of end b.
    pub coords: Vec<ExprId>,
    pub energy: ExprId,
    pub tension: ExprId,
    pub length: ExprId,
    pub strain: ExprId,
    /// `L − l` for tension-only elements.
    pub event: Option<ExprId>,
    /// `−∂V/∂q_local`, `n_a + n_b` entries.
    pub force: Vec<ExprId>,
    /// `∂force_i/∂q_j`, row-major `(n_a+n_b)²`.
    pub jacobian: Vec<ExprId>,
    /// `force` and `jacobian` as evaluated (emitted and interpreted): the
    /// same expressions with their common factors taken out once
    /// ([`crate::factor`]); the derivation and the report use the above.
    pub eval_force: Vec<ExprId>,
    pub eval_jacobian: Vec<ExprId>,
    pub runs: Vec<ElementRun>,
}

impl ElementKernel {
    pub fn n_local(&self) -> usize {
        self.n_a + self.n_b
    }
}

impl PointKernel {
    /// Whether the point's force is a constant (uniform gravity, constant
    /// loads): such points initialise the force vector instead of adding to
    /// it after the elements.
    pub fn constant_force(&self, g: &Graph) -> bool {
        self.n_dof > 0 && self.force.iter().all(|&e| g.as_const(e).is_some())
    }
}

impl ModelIr {
    /// Whether the points with a constant force own every dof, so their
    /// loads initialise the whole force vector (no zero fill first).
    pub fn loads_cover_dofs(&self) -> bool {
        let covered: usize = self
            .points
            .iter()
            .filter(|k| k.constant_force(&self.graph))
            .flat_map(|k| k.runs.iter().map(|r| r.count * k.n_dof))
            .sum();
        // With a deploying tether the counts are capacities: compare with
        // the dofs at capacity.
        let n_dof = match &self.deploy {
            Some(d) => d.first_dof + d.capacity * self.dimensions,
            None => self.n_dof,
        };
        self.body.is_none() && covered == n_dof
    }
}

/// Kernel of one point kind.
#[derive(Debug, Clone)]
pub struct PointKernel {
    pub kind: PointKind,
    pub mass: f64,
    /// Sum of the constant external forces on the point.
    pub external_force: Option<Vec<f64>>,
    pub n_dof: usize,
    /// Symbols `q*`, `v*`, `f*` (`n_dof` each).
    pub coords: Vec<ExprId>,
    pub rates: Vec<ExprId>,
    pub force_inputs: Vec<ExprId>,
    /// `dimensions` entries each.
    pub position: Vec<ExprId>,
    pub velocity: Vec<ExprId>,
    pub kinetic: ExprId,
    pub gravity: ExprId,
    pub external: ExprId,
    /// `−∂(gravity + external)/∂q`.
    pub force: Vec<ExprId>,
    /// `∂force_i/∂q_j`, row-major.
    pub jacobian: Vec<ExprId>,
    /// `∂²T/∂v_i∂v_j`, row-major.
    pub mass_matrix: Vec<ExprId>,
    /// `M⁻¹ f` in the `f*` symbols.
    pub acceleration: Vec<ExprId>,
    pub runs: Vec<PointRun>,
}

/// Identity of a point kind (floats by their bits).
fn kind_key(kind: &PointKind, position: &[f64]) -> Vec<u64> {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    match kind {
        PointKind::Fixed => [vec![0], bits(position)].concat(),
        PointKind::Free => vec![1],
        PointKind::Line { origin, direction } => [vec![2], bits(origin), bits(direction)].concat(),
        PointKind::Plane { origin, e1, e2 } => [vec![3], bits(origin), bits(e1), bits(e2)].concat(),
        PointKind::Attached { body, offset } => [vec![4, *body as u64], bits(offset)].concat(),
    }
}

/// Position `x(q)` of a point of `kind` with coordinate symbols `q`.
fn position_expr(
    g: &mut Graph,
    kind: &PointKind,
    fixed_at: &[f64],
    q: &[ExprId],
    dim: usize,
) -> Vec<ExprId> {
    (0..dim)
        .map(|i| match kind {
            PointKind::Fixed => g.constant(fixed_at[i]),
            PointKind::Attached { .. } => unreachable!("attachments are lowered with their body"),
            PointKind::Free => q[i],
            PointKind::Line { origin, direction } => {
                let o = g.constant(origin[i]);
                let d = g.constant(direction[i]);
                let t = g.mul(q[0], d);
                g.add(o, t)
            }
            PointKind::Plane { origin, e1, e2 } => {
                let o = g.constant(origin[i]);
                let a = g.constant(e1[i]);
                let b = g.constant(e2[i]);
                let ta = g.mul(q[0], a);
                let tb = g.mul(q[1], b);
                let s = g.add(o, ta);
                g.add(s, tb)
            }
        })
        .collect()
}

pub(crate) fn symbols(g: &mut Graph, prefix: &str, n: usize) -> Vec<ExprId> {
    (0..n).map(|i| g.symbol(&format!("{prefix}{i}"))).collect()
}

/// Dense `n×n` Jacobian of `f` w.r.t. `q`, using the symmetry of a Hessian
/// when `symmetric` (every force here is a potential's gradient).
fn jacobian(g: &mut Graph, f: &[ExprId], q: &[ExprId], symmetric: bool) -> Vec<ExprId> {
    let n = q.len();
    let mut j = vec![Graph::ZERO; n * n];
    for r in 0..n {
        for c in 0..n {
            j[r * n + c] = if symmetric && c < r {
                j[c * n + r]
            } else {
                g.diff(f[r], q[c])
            };
        }
    }
    j
}

/// Inverse of a small dense matrix (Gauss–Jordan with partial pivoting).
pub(crate) fn invert(m: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut a = m.to_vec();
    let mut inv: Vec<f64> = (0..n * n)
        .map(|k| if k / n == k % n { 1.0 } else { 0.0 })
        .collect();
    for col in 0..n {
        let piv =
            (col..n).max_by(|&x, &y| a[x * n + col].abs().total_cmp(&a[y * n + col].abs()))?;
        if a[piv * n + col].abs() < 1e-300 {
            return None;
        }
        for k in 0..n {
            a.swap(col * n + k, piv * n + k);
            inv.swap(col * n + k, piv * n + k);
        }
        let d = a[col * n + col];
        for k in 0..n {
            a[col * n + k] /= d;
            inv[col * n + k] /= d;
        }
        for r in 0..n {
            if r != col {
                let f = a[r * n + col];
                if f != 0.0 {
                    for k in 0..n {
                        a[r * n + k] -= f * a[col * n + k];
                        inv[r * n + k] -= f * inv[col * n + k];
                    }
                }
            }
        }
    }
    Some(inv)
}

/// The gravity field as the lowering sees it.
enum Field {
    /// `g` per component: potential `−m g·x`.
    Uniform(Vec<f64>),
    /// Potential `−μ m/|x|`.
    Central { mu: f64 },
}

/// Lower a validated system into kernels per kind.
///
/// Panics only on systems the spec validator rejects (non-finite constants,
/// a massless moving point).
pub fn compile(system: &System) -> ModelIr {
    let dim = system.dimensions;
    let mut g = Graph::new();
    let gravity = match &system.gravity {
        Gravity::None => Field::Uniform(vec![0.0; dim]),
        Gravity::Uniform(v) => Field::Uniform(v.clone()),
        Gravity::Central { mu, .. } => Field::Central { mu: *mu },
    };

    // External force per point (several add up).
    let mut external: Vec<Option<Vec<f64>>> = vec![None; system.points.len()];
    for f in &system.forces {
        let e = external[f.point].get_or_insert_with(|| vec![0.0; dim]);
        for (x, y) in e.iter_mut().zip(&f.force) {
            *x += y;
        }
    }

    if !system.bodies.is_empty() {
        return compile_with_body(system, g);
    }

    // The material nodes of a deploying tether (one for now).
    let material = system
        .deployers
        .first()
        .map_or(0..0, |d| d.first_point..d.first_point + d.capacity);
    // A deployer at a node: that node's mass includes the store, a
    // function of the deployed node count (the symbol `store_m`).
    let store_at = system
        .deployers
        .first()
        .filter(|d| d.exit_dof.is_some())
        .map(|d| d.exit);

    // ---- points
    let mut points: Vec<PointKernel> = Vec::new();
    let mut point_kinds: HashMap<Vec<u64>, usize> = HashMap::new();
    for (pi, p) in system.points.iter().enumerate() {
        let n = p.kind.n_dof(dim);
        let ext = if n == 0 { None } else { external[pi].clone() };
        let mut key = kind_key(&p.kind, &p.position);
        if n > 0 {
            key.push(p.mass.to_bits());
        }
        let store = (store_at == Some(pi)).then(|| g.symbol("store_m"));
        if store.is_some() {
            key.push(u64::MAX - 1);
        }
        if let Some(e) = &ext {
            key.push(u64::MAX);
            key.extend(e.iter().map(|x| x.to_bits()));
        }
        let next = points.len();
        let ki = *point_kinds.entry(key).or_insert(next);
        if ki == next {
            points.push(point_kernel(
                &mut g,
                &p.kind,
                &p.position,
                (p.mass, store),
                ext,
                &gravity,
                dim,
            ));
        }
        let k = &mut points[ki];
        // A point without dofs has dof 0 (and stride 0): only its index runs.
        let dof = if n > 0 { p.dof_offset } else { 0 };
        let deployed = material.contains(&pi).then_some(0);
        match k.runs.last_mut() {
            Some(r)
                if r.point + r.count == pi
                    && r.dof + r.count * k.n_dof == dof
                    && r.deployed == deployed =>
            {
                r.count += 1
            }
            _ => k.runs.push(PointRun {
                point: pi,
                dof,
                count: 1,
                deployed,
            }),
        }
    }

    // ---- elements
    let (elements, mut event_elements) =
        lower_elements(&mut g, system, dim, |pi| (system.points[pi].clone(), None));
    let deploy = deploy_ir(&mut g, system, dim, &mut event_elements, None);
    let mut ir = model_ir(system, g, (elements, event_elements), points, None);
    ir.deploy = deploy;
    ir
}

/// The deploying tether's kernels (exit and newest element) and where they
/// sit; `attachment` is `E`'s attachment index for a deploying body.
fn deploy_ir(
    g: &mut Graph,
    system: &System,
    dim: usize,
    event_elements: &mut Vec<usize>,
    attachment: Option<usize>,
) -> Option<DeployIr> {
    system.deployers.first().map(|d| {
        let exit = match d.law {
            tros_spec::DeployerLaw::Brake { .. } => {
                brake_exit_kernel(g, system, d, dim, attachment.is_some())
            }
            // A mechanism moves l₁ as a kinematic programme does, by a
            // rate the runtime supplies: the same elastic exit element.
            tros_spec::DeployerLaw::Kinematic(_) | tros_spec::DeployerLaw::Mechanism(_) => {
                exit_kernel(g, system, d, dim, attachment.is_some())
            }
        };
        let exit_event = exit.event.map(|_| {
            event_elements.push(d.exit_element);
            event_elements.len() - 1
        });
        let far = &system.points[d.far];
        let newest = newest_kernel(g, system, d, dim);
        let first_event = event_elements.iter().position(|&e| e == d.first_element);
        DeployIr {
            exit,
            newest,
            first_element: d.first_element,
            first_event,
            first_dof: d.first_dof,
            far_dof: far.dof_offset,
            capacity: d.capacity,
            first_point: d.first_point,
            exit_element: d.exit_element,
            exit_event,
            exit_dof: d.exit_dof,
            exit_attachment: attachment,
            body_coords: d.body_after.0,
            store: (d.exit_dof.is_some() || attachment.is_some()).then(|| {
                let l = d.element_length;
                [d.node_mass / l, d.total_length, l]
            }),
        }
    })
}

/// The exit of a brake ([`tros_spec::DeployerLaw::Brake`]): no elastic
/// element, only its length `D` for the outputs. The brake's tension
/// `T₀ + k u²` needs the newest node's velocity relative to `E`, so the
/// runtime applies it, and its reaction on a deployer at a node or a body
/// (`tros_runtime::deploy`); the kernels keep the exit element's place.
fn brake_exit_kernel(
    g: &mut Graph,
    system: &System,
    d: &tros_spec::Deployer,
    dim: usize,
    at_body: bool,
) -> ExitKernel {
    let t = &system.tethers[d.tether];
    let qa = symbols(g, "qa", dim);
    let l1 = g.symbol("exit_l");
    // E as the elastic exit has it: an anchor's position, or `qe*`.
    let (fixed_e, qe) = match (d.exit_dof, at_body) {
        (None, false) => (Some(system.points[d.exit].position.clone()), Vec::new()),
        _ => (None, symbols(g, "qe", dim)),
    };
    let e: Vec<ExprId> = match &fixed_e {
        Some(x) => x.iter().map(|&c| g.constant(c)).collect(),
        None => qe.clone(),
    };
    let delta = 1e-9 * d.element_length;
    let mut sq = Vec::new();
    for i in 0..dim {
        let di = g.sub(e[i], qa[i]);
        sq.push(g.powi(di, 2));
    }
    sq.push(g.constant(delta * delta));
    let s = g.sum(sq);
    let length = g.sqrt(s);
    let n_local = qa.len() + qe.len();
    let zero = vec![Graph::ZERO; n_local];
    let mut coords = qa.clone();
    coords.push(l1);
    coords.extend(&qe);
    ExitKernel {
        law: t.law,
        ea: t.ea,
        softening: d.exit_softening,
        regularisation: delta,
        exit_position: fixed_e,
        coords,
        rest_length: l1,
        energy: Graph::ZERO,
        tension: Graph::ZERO,
        length,
        strain: Graph::ZERO,
        event: None,
        energy_rate: Graph::ZERO,
        force: zero.clone(),
        jacobian: vec![Graph::ZERO; n_local * n_local],
        eval_force: zero,
        eval_jacobian: vec![Graph::ZERO; n_local * n_local],
    }
}

/// The exit element's kernel ([`ExitKernel`]).
fn exit_kernel(
    g: &mut Graph,
    system: &System,
    d: &tros_spec::Deployer,
    dim: usize,
    at_body: bool,
) -> ExitKernel {
    let t = &system.tethers[d.tether];
    let qa = symbols(g, "qa", dim);
    let l1 = g.symbol("exit_l");
    // E: an anchor's position, or `qe*`: a node's coordinates, a body
    // attachment's frame position.
    let (fixed_e, qe) = match (d.exit_dof, at_body) {
        (None, false) => (Some(system.points[d.exit].position.clone()), Vec::new()),
        _ => (None, symbols(g, "qe", dim)),
    };
    let e: Vec<ExprId> = match &fixed_e {
        Some(x) => x.iter().map(|&c| g.constant(c)).collect(),
        None => qe.clone(),
    };
    // δ: a nanometre per metre of element; D² = d² + δ² moves a length of
    // d by δ²/2d, below rounding once d ≫ δ.
    let delta = 1e-9 * d.element_length;
    let mut sq = Vec::new();
    for i in 0..dim {
        let di = g.sub(e[i], qa[i]);
        sq.push(g.powi(di, 2));
    }
    sq.push(g.constant(delta * delta));
    let s = g.sum(sq);
    let length = g.sqrt(s);
    // l_eff = p(l₁): the cubic with p(0) = l_s, p'(0) = 0, p(l) = l,
    // p'(l) = 1 (docs/deployment.md): smooth in l₁, so the integrator meets
    // no kink, and the element's own length at a birth.
    let l_eff = softening(g, d, l1);
    let mut k = compliant_element(g, t, length, l1, l_eff, (&qa, l1, &qe));
    k.softening = d.exit_softening;
    k.regularisation = delta;
    k.exit_position = fixed_e;
    k
}

/// An element of length `length`, rest length `rest` and compliance
/// `compliance` (its stiffness is `EA/compliance`; both may depend on
/// `l₁`): `U = ½ EA stretch²/compliance`, its tension, strain, forces and
/// Jacobian over `[qa, second]`, and `∂U/∂l₁`. The exit and the newest
/// element are this with their own length and compliance.
fn compliant_element(
    g: &mut Graph,
    t: &tros_spec::Tether,
    length: ExprId,
    rest: ExprId,
    compliance: ExprId,
    (qa, l1, second): (&[ExprId], ExprId, &[ExprId]),
) -> ExitKernel {
    let ext = g.sub(length, rest);
    let stretch = match t.law {
        Law::Bilateral => ext,
        Law::TensionOnly => g.relu(ext),
    };
    let ea = g.constant(t.ea);
    let strain_taut = g.div(stretch, compliance);
    let tension = g.mul(ea, strain_taut);
    let s2 = g.powi(stretch, 2);
    let half_ea = g.constant(0.5 * t.ea);
    let u = g.mul(half_ea, s2);
    let energy = g.div(u, compliance);
    let strain = g.div(ext, compliance);
    let local: Vec<ExprId> = qa.iter().chain(second).copied().collect();
    let force: Vec<ExprId> = local
        .iter()
        .map(|&qj| {
            let dv = g.diff(energy, qj);
            g.neg(dv)
        })
        .collect();
    let jac = jacobian(g, &force, &local, true);
    let energy_rate = g.diff(energy, l1);
    let eval_force = factor_outputs(g, &force);
    let eval_jacobian = factor_outputs(g, &jac);
    let mut coords = qa.to_vec();
    coords.push(l1);
    coords.extend(second);
    ExitKernel {
        law: t.law,
        ea: t.ea,
        softening: 0.0,
        regularisation: 0.0,
        exit_position: None,
        coords,
        rest_length: rest,
        energy,
        tension,
        length,
        strain,
        event: (t.law == Law::TensionOnly).then_some(ext),
        energy_rate,
        force,
        jacobian: jac,
        eval_force,
        eval_jacobian,
    }
}

/// The softening cubic `p(l₁) = l_s + a l₁² + b l₁³` of the exit element.
fn softening(g: &mut Graph, d: &tros_spec::Deployer, l1: ExprId) -> ExprId {
    let (l, lsv) = (d.element_length, d.exit_softening);
    let ls = g.constant(lsv);
    let ca = g.constant((2.0 * l - 3.0 * lsv) / (l * l));
    let cb = g.constant((2.0 * lsv - l) / (l * l * l));
    let l1sq = g.powi(l1, 2);
    let l1cu = g.powi(l1, 3);
    let ta = g.mul(ca, l1sq);
    let tb = g.mul(cb, l1cu);
    g.sum(vec![ls, ta, tb])
}

/// The newest nominal element's kernel ([`DeployIr::newest`]): an
/// ordinary element of rest length `l` whose compliance `q(l₁) = l + l₁ −
/// p(l₁)` hands the exit element's softening back, from `l − l_s` just
/// after a birth to `l` at the next.
fn newest_kernel(
    g: &mut Graph,
    system: &System,
    d: &tros_spec::Deployer,
    dim: usize,
) -> ExitKernel {
    let t = &system.tethers[d.tether];
    let qa = symbols(g, "qa", dim);
    let qb = symbols(g, "qb", dim);
    let l1 = g.symbol("exit_l");
    let diff: Vec<ExprId> = qb.iter().zip(&qa).map(|(&b, &a)| g.sub(b, a)).collect();
    let s = g.dot(&diff, &diff);
    let length = g.sqrt(s);
    let l = g.constant(d.element_length);
    // A brake has no softened exit element to hand back: its newest
    // element is an ordinary one.
    let compliance = match d.law {
        tros_spec::DeployerLaw::Brake { .. } => l,
        tros_spec::DeployerLaw::Kinematic(_) | tros_spec::DeployerLaw::Mechanism(_) => {
            let p = softening(g, d, l1);
            let lp = g.add(l, l1);
            g.sub(lp, p)
        }
    };
    let mut k = compliant_element(g, t, length, l, compliance, (&qa, l1, &qb));
    k.softening = d.exit_softening;
    k
}

/// The lowered model of `system` from its kernels.
fn model_ir(
    system: &System,
    graph: Graph,
    (elements, event_elements): (Vec<ElementKernel>, Vec<usize>),
    points: Vec<PointKernel>,
    body: Option<BodyIr>,
) -> ModelIr {
    ModelIr {
        name: system.name.clone(),
        source: system.source.clone(),
        spec_hash: system.spec_hash.clone(),
        dimensions: system.dimensions,
        n_dof: system.n_dof,
        n_points: system.points.len(),
        n_elements: system.elements.len(),
        event_elements,
        graph,
        elements,
        points,
        body,
        deploy: None,
    }
}

/// A system with a rigid body: the body and its node kinds
/// ([`crate::body`]), and element kinds on frame coordinates.
fn compile_with_body(system: &System, mut g: Graph) -> ModelIr {
    let body = crate::body::lower_body(&mut g, system);
    let attachment_of = |pi: usize| body.attachments.iter().position(|a| a.point == pi);
    // Both ends read frame coordinates (three each); an attachment's are its
    // position, computed from the body's state.
    let (elements, mut event_elements) = lower_elements(&mut g, system, 3, |pi| {
        let p = &system.points[pi];
        let free = tros_spec::Point {
            kind: PointKind::Free,
            ..p.clone()
        };
        (free, attachment_of(pi))
    });
    let exit_attachment = system.deployers.first().and_then(|d| attachment_of(d.exit));
    let deploy = deploy_ir(&mut g, system, 3, &mut event_elements, exit_attachment);
    let mut ir = model_ir(
        system,
        g,
        (elements, event_elements),
        Vec::new(),
        Some(body),
    );
    ir.deploy = deploy;
    ir
}

/// Element kinds and their runs, and the element of each event. `end(p)`
/// gives the point as the element kernel sees it and, in a body system,
/// which attachment it is (its coordinates are then not dofs).
fn lower_elements(
    g: &mut Graph,
    system: &System,
    dim: usize,
    end: impl Fn(usize) -> (tros_spec::Point, Option<usize>),
) -> (Vec<ElementKernel>, Vec<usize>) {
    let mut elements: Vec<ElementKernel> = Vec::new();
    let mut element_kinds: HashMap<Vec<u64>, usize> = HashMap::new();
    let mut event_elements = Vec::new();
    // A deploying tether's nominal elements exist while their b-end node
    // does: element `F–1` once n ≥ 1, element `(k−1)–k` once n ≥ k; the
    // newest, `(n−1)–n`, is its own kernel ([`DeployIr::newest`]), so the
    // runs hold `F–1` once n ≥ 2 and `(k−1)–k` once n ≥ k + 1.
    let dynamic = |ei: usize| -> Option<isize> {
        let d = system.deployers.first()?;
        if ei == d.first_element {
            Some(-1)
        } else if (d.first_element + 1..d.first_element + d.capacity).contains(&ei) {
            Some(-2)
        } else {
            None
        }
    };
    for (ei, e) in system.elements.iter().enumerate() {
        // The exit element is its own kernel ([`ExitKernel`]).
        if system.deployers.iter().any(|d| d.exit_element == ei) {
            continue;
        }
        let deployed = dynamic(ei);
        let ((pa, att_a), (pb, att_b)) = (end(e.a), end(e.b));
        let law_tag = match e.law {
            Law::Bilateral => 0,
            Law::TensionOnly => 1,
        };
        let tag = |a: Option<usize>| a.map_or(u64::MAX, |k| k as u64);
        let mut key = vec![law_tag, e.ea.to_bits(), e.rest_length.to_bits()];
        key.extend(kind_key(&pa.kind, &pa.position));
        key.extend([tag(att_a), u64::MAX]);
        key.extend(kind_key(&pb.kind, &pb.position));
        key.push(tag(att_b));
        let next = elements.len();
        let ki = *element_kinds.entry(key).or_insert(next);
        if ki == next {
            let mut k = element_kernel(g, e.law, e.ea, e.rest_length, &pa, &pb, dim);
            k.attached = [att_a, att_b];
            elements.push(k);
        }
        let event = if e.law == Law::TensionOnly {
            event_elements.push(ei);
            event_elements.len() - 1
        } else {
            0
        };
        let k = &mut elements[ki];
        // An end with dofs of its own: instance k of a run has it at
        // `dof + k·stride`; a fixed or attached end stays at 0. An element
        // without such an end never runs more than once.
        let own = |n: usize, att: Option<usize>| n > 0 && att.is_none();
        let (own_a, own_b) = (own(k.n_a, att_a), own(k.n_b, att_b));
        let (da, db) = (
            if own_a { pa.dof_offset } else { 0 },
            if own_b { pb.dof_offset } else { 0 },
        );
        let (sa, sb) = (
            if own_a { k.stride } else { 0 },
            if own_b { k.stride } else { 0 },
        );
        match k.runs.last_mut() {
            Some(r)
                if (sa > 0 || sb > 0)
                    && r.element + r.count == ei
                    && r.dof_a + r.count * sa == da
                    && r.dof_b + r.count * sb == db
                    && r.deployed == deployed =>
            {
                r.count += 1
            }
            _ => k.runs.push(ElementRun {
                element: ei,
                dof_a: da,
                dof_b: db,
                event,
                count: 1,
                deployed,
            }),
        }
    }
    (elements, event_elements)
}

fn point_kernel(
    g: &mut Graph,
    kind: &PointKind,
    position: &[f64],
    (mass, store): (f64, Option<ExprId>),
    external_force: Option<Vec<f64>>,
    gravity: &Field,
    dim: usize,
) -> PointKernel {
    // The mass: a constant, or `mass + store_m` for a deployer's node.
    let m_expr = |g: &mut Graph, scale: f64| {
        let c = g.constant(scale * mass);
        match store {
            None => c,
            Some(s) => {
                let k = g.constant(scale);
                let ks = g.mul(k, s);
                g.add(c, ks)
            }
        }
    };
    let n = kind.n_dof(dim);
    let q = symbols(g, "q", n);
    let v = symbols(g, "v", n);
    let fin = symbols(g, "f", n);
    let x = position_expr(g, kind, position, &q, dim);
    // ẋ = (∂x/∂q) v
    let xdot: Vec<ExprId> = x
        .iter()
        .map(|&xi| {
            let terms: Vec<ExprId> = q
                .iter()
                .zip(&v)
                .map(|(&qj, &vj)| {
                    let d = g.diff(xi, qj);
                    g.mul(d, vj)
                })
                .collect();
            g.sum(terms)
        })
        .collect();
    let (kinetic, gravity_e, external_e) = if n == 0 {
        (Graph::ZERO, Graph::ZERO, Graph::ZERO)
    } else {
        let sq = g.dot(&xdot, &xdot);
        let hm = m_expr(g, 0.5);
        let t = g.mul(hm, sq);
        let vg = match gravity {
            Field::Uniform(gv) => {
                let gm: Vec<ExprId> = gv.iter().map(|&gi| m_expr(g, -gi)).collect();
                g.dot(&gm, &x)
            }
            // −μ m/|x|: the exact central field of a point mass at the origin.
            Field::Central { mu } => {
                let r2 = g.dot(&x, &x);
                let r = g.sqrt(r2);
                let k = m_expr(g, -mu);
                g.div(k, r)
            }
        };
        let ve = match &external_force {
            Some(p) => {
                let mp: Vec<ExprId> = p.iter().map(|&pi| g.constant(-pi)).collect();
                g.dot(&mp, &x)
            }
            None => Graph::ZERO,
        };
        (t, vg, ve)
    };
    let potential = g.add(gravity_e, external_e);
    let force: Vec<ExprId> = q
        .iter()
        .map(|&qj| {
            let d = g.diff(potential, qj);
            g.neg(d)
        })
        .collect();
    let jac = jacobian(g, &force, &q, true);
    let dt: Vec<ExprId> = v.iter().map(|&vj| g.diff(kinetic, vj)).collect();
    let mass_matrix = jacobian(g, &dt, &v, true);
    // The mass block of every current kind is constant: invert it now. A
    // state-dependent block would need a symbolic (or runtime) solve here.
    let acceleration = if n == 0 {
        Vec::new()
    } else if store.is_some() {
        // A free node carrying a store: the block is `(m + store_m) I`.
        assert!(
            matches!(kind, PointKind::Free),
            "a deployer's node is free (validated)"
        );
        let m = m_expr(g, 1.0);
        fin.iter().map(|&f| g.div(f, m)).collect()
    } else {
        let m: Vec<f64> = mass_matrix
            .iter()
            .map(|&e| {
                g.as_const(e)
                    .expect("state-dependent mass blocks are not supported yet")
            })
            .collect();
        let inv = invert(&m, n).expect("singular mass block (massless moving point)");
        (0..n)
            .map(|r| {
                let terms: Vec<ExprId> = (0..n)
                    .map(|c| {
                        let k = g.constant(inv[r * n + c]);
                        g.mul(k, fin[c])
                    })
                    .collect();
                g.sum(terms)
            })
            .collect()
    };
    PointKernel {
        kind: kind.clone(),
        mass,
        external_force,
        n_dof: n,
        coords: q,
        rates: v,
        force_inputs: fin,
        position: x,
        velocity: xdot,
        kinetic,
        gravity: gravity_e,
        external: external_e,
        force,
        jacobian: jac,
        mass_matrix,
        acceleration,
        runs: Vec::new(),
    }
}

fn element_kernel(
    g: &mut Graph,
    law: Law,
    ea: f64,
    rest_length: f64,
    pa: &tros_spec::Point,
    pb: &tros_spec::Point,
    dim: usize,
) -> ElementKernel {
    let n_a = pa.kind.n_dof(dim);
    let n_b = pb.kind.n_dof(dim);
    let qa = symbols(g, "qa", n_a);
    let qb = symbols(g, "qb", n_b);
    let xa = position_expr(g, &pa.kind, &pa.position, &qa, dim);
    let xb = position_expr(g, &pb.kind, &pb.position, &qb, dim);
    let d: Vec<ExprId> = xb.iter().zip(&xa).map(|(&b, &a)| g.sub(b, a)).collect();
    let s = g.dot(&d, &d);
    let length = g.sqrt(s);
    let l = g.constant(rest_length);
    let ext = g.sub(length, l);
    let strain = g.div(ext, l);
    let stretch = match law {
        Law::Bilateral => ext,
        Law::TensionOnly => g.relu(ext),
    };
    // N = EF·(L − l)/l (eq. 13), V = N² l/(2 EF) (eq. 12).
    let k = g.constant(ea / rest_length);
    let tension = g.mul(k, stretch);
    let n2 = g.powi(tension, 2);
    let c = g.constant(rest_length / (2.0 * ea));
    let energy = g.mul(c, n2);
    let coords: Vec<ExprId> = qa.iter().chain(&qb).copied().collect();
    let force: Vec<ExprId> = coords
        .iter()
        .map(|&qj| {
            let dv = g.diff(energy, qj);
            g.neg(dv)
        })
        .collect();
    let jac = jacobian(g, &force, &coords, true);
    let eval_force = factor_outputs(g, &force);
    let eval_jacobian = factor_outputs(g, &jac);
    ElementKernel {
        law,
        ea,
        rest_length,
        kind_a: pa.kind.clone(),
        kind_b: pb.kind.clone(),
        n_a,
        n_b,
        attached: [None, None],
        stride: if n_a > 0 { n_a } else { n_b },
        coords,
        energy,
        tension,
        length,
        strain,
        event: (law == Law::TensionOnly).then_some(ext),
        force,
        jacobian: jac,
        eval_force,
        eval_jacobian,
        runs: Vec::new(),
    }
}
