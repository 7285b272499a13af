//! The expanded, validated system a spec describes: every point (anchors, nodes,
//! the interior nodes made along tethers), every element, and the generalized
//! coordinates (`dof`) that parametrise the points. Codegen derives kernels from
//! it; the runtime lays out state, initial conditions and outputs from it.

/// Spatial dimension of a model: 2 (planar, `x, y`) or 3.
pub type Dim = usize;

/// A fully expanded model, ready for code generation and simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct System {
    /// `[model] name`.
    pub name: String,
    /// File name of the spec it came from (as given to the loader).
    pub source: String,
    /// FNV-1a 64-bit hash of the spec's text, as 16 hex digits; the generated
    /// kernels carry it so a run can tell a stale build from a fresh one.
    pub spec_hash: String,
    /// 2 or 3.
    pub dimensions: Dim,
    pub gravity: Gravity,
    /// All points. Order: as declared anchors and nodes, then the attachment
    /// points of the body (`<body>.<attachment>`, in the order of its
    /// `attachments` table), then for each tether its interior nodes
    /// `<tether>[1] … <tether>[n-1]` from its `from` end.
    pub points: Vec<Point>,
    /// All elements, tether by tether, each tether's from its `from` end.
    pub elements: Vec<Element>,
    pub tethers: Vec<Tether>,
    /// Constant external forces (work is audited separately from potentials).
    pub forces: Vec<ExternalForce>,
    pub initial: Initial,
    pub solver: Solver,
    pub output: Output,
    /// Rigid bodies (at most one for now). Their unknowns come after every
    /// point's in `q` and `v`: see [`Body::coord_offset`], [`Body::dof_offset`].
    pub bodies: Vec<Body>,
    /// How the unknowns of a system with a body are chosen (ignored without).
    pub formulation: Formulation,
    /// Tethers paid out or reeled in during the run (at most one for now;
    /// `docs/deployment.md`). A deploying tether's points are all the
    /// material nodes it can ever have; at time `t` nodes `1 … n(t)` exist,
    /// and [`System::n_dof`] / [`System::n_coords`] are the sizes at `t = 0`.
    pub deployers: Vec<crate::deploy::Deployer>,
    /// Total number of generalized velocities (the length of `v`): every
    /// point's dofs, then 6 per body.
    pub n_dof: usize,
    /// Total number of generalized coordinates (the length of `q`): `n_dof`
    /// plus one per quaternion-attitude body (4 parameters for 3 rotations).
    pub n_coords: usize,
}

/// The unknowns of a system with a rigid body (`[model] formulation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Formulation {
    /// The paper's (eqs. 1–3, 17–22): node coordinates `r_i` relative to the
    /// body's reference point in body axes, rates `ṙ_i` relative to the body;
    /// the body's `R₀`, attitude, `v₀ = Λ Ṙ₀` (body axes) and `ω` (body axes).
    #[default]
    BodyFrame,
    /// Inertial axes: every node's coordinates `x = X − R₀` relative to the
    /// body's reference point and its rates `ẋ = Ẋ − Ṙ₀` (so that element
    /// lengths are differences of ~1e3 m numbers, not of ~7e6 m ones in
    /// orbit); the body's `R₀`, attitude, the centre of mass's velocity
    /// `Ṙ₀ + Λᵀ(ω × c)` (inertial axes) and `ω` (body axes): Newton–Euler
    /// about the centre of mass for the body.
    Inertial,
}

/// How a body's attitude is parametrised in `q`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Attitude {
    /// The paper's angles `θ = (θ₁, θ₂, θ₃)` with `Λ = Rx(θ₁)·Rz(θ₃)·Ry(θ₂)`
    /// and `ω = A(θ) θ̇` (eqs. 22–24); singular at `cos θ₃ = 0`.
    EulerAngles,
    /// A quaternion `(q₀, q₁, q₂, q₃)` (scalar first) of the rotation from
    /// body to inertial axes, `Λᵀ = R(q)/|q|²`; `q̇ = ½ q ⊗ (0, ω)`. No
    /// singularity.
    Quaternion,
}

impl Body {
    /// `Λ` of the initial attitude (inertial → body components): see
    /// [`crate::attitude`].
    pub fn attitude_matrix(&self) -> crate::attitude::Mat3 {
        let c = &self.attitude_coords;
        match self.attitude {
            Attitude::EulerAngles => crate::attitude::euler_matrix([c[0], c[1], c[2]]),
            Attitude::Quaternion => crate::attitude::quaternion_matrix([c[0], c[1], c[2], c[3]]),
        }
    }
}

impl Attitude {
    /// Number of attitude coordinates.
    pub fn n_coords(self) -> usize {
        match self {
            Attitude::EulerAngles => 3,
            Attitude::Quaternion => 4,
        }
    }
}

/// A rigid body (spacecraft). Body axes are fixed in it with the origin at
/// its reference point `O`. Mass properties include the tether masses lumped
/// at its attachment points.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    pub name: String,
    /// Total mass `m_B` (kg).
    pub mass: f64,
    /// Centre of mass relative to `O`, body axes (m).
    pub centre_of_mass: [f64; 3],
    /// Inertia tensor about the centre of mass, body axes, row-major (kg m²).
    pub inertia: [f64; 9],
    /// Named points fixed in the body (body axes, relative to `O`).
    pub attachments: Vec<(String, [f64; 3])>,
    pub attitude: Attitude,
    /// Initial inertial position of `O` (m).
    pub position: [f64; 3],
    /// Initial inertial velocity of `O` (m/s).
    pub velocity: [f64; 3],
    /// Initial attitude coordinates (`attitude.n_coords()` of them).
    pub attitude_coords: Vec<f64>,
    /// Initial angular velocity, body axes (rad/s).
    pub angular_velocity: [f64; 3],
    /// Index of the body's first coordinate in `q`: `R₀` (3), then the
    /// attitude (3 or 4).
    pub coord_offset: usize,
    /// Index of the body's first velocity in `v`: its translational velocity
    /// (3; `v₀ = Λ Ṙ₀` in body axes in the body-frame formulation, the centre
    /// of mass's inertial velocity in the inertial one), then `ω` (3, body
    /// axes).
    pub dof_offset: usize,
}

/// The paper's gravitational constant γ (m³/(kg s²), eq. 21).
pub const GAMMA: f64 = 6.67e-11;
/// The paper's Earth mass M (kg, eq. 21).
pub const EARTH_MASS: f64 = 5.9763e24;
/// The paper's Earth radius (m, eq. 21).
pub const EARTH_RADIUS: f64 = 6.3711e6;

/// Gravity field. Vectors have `dimensions` components.
#[derive(Debug, Clone, PartialEq)]
pub enum Gravity {
    None,
    /// Uniform field `g` (m/s²), potential `−m g·x`.
    Uniform(Vec<f64>),
    /// The exact central field of a point mass at the origin: acceleration
    /// `−μ x/|x|³`, potential `−μ m/|x|`; `μ = γM` (m³/s²).
    Central {
        mu: f64,
        /// Linearised about the body's reference point `R₀` (the
        /// gravity-gradient form of eq. 21) instead of exact; only with a body.
        linearised: bool,
    },
}

/// A point of the model: an anchor or a point mass.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    pub name: String,
    /// Lumped mass (kg): the node's own mass plus half of each adjacent
    /// element's tether mass. Anchors carry the lumped tether mass too but it
    /// never moves. For a body's attachment point ([`PointKind::Attached`])
    /// it is the tether mass lumped there, which is **already included** in
    /// the body's [`Body::mass`], [`Body::centre_of_mass`] and
    /// [`Body::inertia`]: do not count it again.
    pub mass: f64,
    /// Initial position (`dimensions` components). For interior tether nodes,
    /// straight between the tether's ends.
    pub position: Vec<f64>,
    /// Initial velocity (`dimensions` components); zero for anchors.
    pub velocity: Vec<f64>,
    pub kind: PointKind,
    /// Index of this point's first generalized coordinate in `q`; its
    /// coordinates are `q[dof_offset .. dof_offset + kind.n_dof(dimensions)]`.
    /// Meaningless (0) when the point has no dof.
    pub dof_offset: usize,
    /// Where it came from.
    pub origin: PointOrigin,
}

#[derive(Debug, Clone, PartialEq)]
pub enum PointOrigin {
    Anchor,
    Node,
    /// Interior node `k` (1-based from the `from` end) of tether `tether`.
    TetherInterior {
        tether: usize,
        k: usize,
    },
    /// Attachment `attachment` (index into [`Body::attachments`]) of body
    /// `body` (index into [`System::bodies`]).
    Attachment {
        body: usize,
        attachment: usize,
    },
}

/// How a point's position depends on its generalized coordinates.
#[derive(Debug, Clone, PartialEq)]
pub enum PointKind {
    /// Fixed in space (an anchor, or a node with a `fixed` constraint): no dof.
    Fixed,
    /// Fixed in body `body` at `offset` (body axes, relative to its `O`): a
    /// body's attachment point, no dof of its own. `Point::position` is its
    /// initial inertial position; its mass is lumped into the body.
    Attached { body: usize, offset: [f64; 3] },
    /// Free: `x = q[off..off+dim]`.
    Free,
    /// Slides on a line: `x = origin + s·direction`, `|direction| = 1`, dof `s`.
    Line {
        origin: Vec<f64>,
        direction: Vec<f64>,
    },
    /// Slides in a plane (3D only): `x = origin + a·e1 + b·e2`, `e1 ⟂ e2`,
    /// both unit; dof `(a, b)`.
    Plane {
        origin: Vec<f64>,
        e1: Vec<f64>,
        e2: Vec<f64>,
    },
}

impl PointKind {
    /// Number of generalized coordinates of a point of this kind.
    pub fn n_dof(&self, dimensions: Dim) -> usize {
        match self {
            PointKind::Fixed | PointKind::Attached { .. } => 0,
            PointKind::Free => dimensions,
            PointKind::Line { .. } => 1,
            PointKind::Plane { .. } => 2,
        }
    }
}

impl Point {
    /// Position for generalized coordinates `q` (full state vector).
    pub fn position_at(&self, q: &[f64]) -> Vec<f64> {
        let o = self.dof_offset;
        match &self.kind {
            PointKind::Fixed | PointKind::Attached { .. } => self.position.clone(),
            PointKind::Free => q[o..o + self.position.len()].to_vec(),
            PointKind::Line { origin, direction } => origin
                .iter()
                .zip(direction)
                .map(|(p, d)| p + q[o] * d)
                .collect(),
            PointKind::Plane { origin, e1, e2 } => origin
                .iter()
                .zip(e1.iter().zip(e2))
                .map(|(p, (a, b))| p + q[o] * a + q[o + 1] * b)
                .collect(),
        }
    }

    /// Generalized coordinates of this point at physical position `x`
    /// (orthogonal projection for constrained points).
    pub fn coordinates_of(&self, x: &[f64]) -> Vec<f64> {
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(u, v)| u * v).sum::<f64>();
        match &self.kind {
            PointKind::Fixed | PointKind::Attached { .. } => vec![],
            PointKind::Free => x.to_vec(),
            PointKind::Line { origin, direction } => {
                let r: Vec<f64> = x.iter().zip(origin).map(|(a, b)| a - b).collect();
                vec![dot(&r, direction)]
            }
            PointKind::Plane { origin, e1, e2 } => {
                let r: Vec<f64> = x.iter().zip(origin).map(|(a, b)| a - b).collect();
                vec![dot(&r, e1), dot(&r, e2)]
            }
        }
    }
}

/// A straight elastic tether element between two points.
#[derive(Debug, Clone, PartialEq)]
pub struct Element {
    /// `<tether>#k`, k = 1 … elements from the tether's `from` end.
    pub name: String,
    /// Index into [`System::tethers`].
    pub tether: usize,
    /// Point indices of its ends (`a` nearer the tether's `from` end).
    pub a: usize,
    pub b: usize,
    /// Unstretched length `l_i` (m).
    pub rest_length: f64,
    /// Axial stiffness `EF` (N).
    pub ea: f64,
    pub law: Law,
}

/// Elastic law of an element. Tension `N = EF (L − l)/l` (eq. 13).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Law {
    /// Eq. 26 as printed: compression allowed, energy `N² l / (2 EF)` always.
    Bilateral,
    /// `N = EF max(L − l, 0)/l`: a slack element carries nothing.
    TensionOnly,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Tether {
    pub name: String,
    /// Point indices of its `from` and `to` ends.
    pub from: usize,
    pub to: usize,
    /// Element index range in [`System::elements`].
    pub elements: std::ops::Range<usize>,
    /// Interior point index range in [`System::points`] (k = 1 … n−1 in order).
    pub interior: std::ops::Range<usize>,
    pub rest_length: f64,
    pub ea: f64,
    /// Mass per unit unstretched length (kg/m).
    pub mass_per_length: f64,
    pub law: Law,
}

/// A constant external force on a point.
#[derive(Debug, Clone, PartialEq)]
pub struct ExternalForce {
    pub point: usize,
    /// `dimensions` components (N).
    pub force: Vec<f64>,
}

/// How the initial state is set up.
#[derive(Debug, Clone, PartialEq)]
pub enum Initial {
    /// Positions and velocities as in [`Point::position`] / [`Point::velocity`]
    /// (interior tether nodes straight between the ends, at the interpolated
    /// velocity of the ends).
    AsGiven,
    /// Static equilibrium found first by Newton with the listed points held at
    /// their given positions, then released at rest.
    Static { held: Vec<usize> },
    /// A system with a body in the central field, at rest in the orbital
    /// axes of the body: the body keeps its given position and attitude,
    /// the nodes and the orbit rate are solved for so that every mass is in
    /// equilibrium in the frame turning about the orbit normal (gravity with
    /// its gradient, elastic and centrifugal forces; Coriolis vanishes at
    /// rest), and the whole system is released in that rigid rotation.
    RelativeEquilibrium,
}

/// Time-integration method (`solver.method`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    /// Runge–Kutta–Fehlberg 4(5), `"rkf45"` (the default).
    #[default]
    Rkf45,
    /// Dormand–Prince 5(4) with FSAL and a 4th-order continuous extension,
    /// `"dopri5"`.
    Dopri5,
    /// Hairer's DOP853: order 8 with the 5th/3rd-order error estimator and a
    /// 7th-order continuous extension, `"dop853"`.
    Dop853,
}

/// How the step-size controller combines the per-component scaled errors
/// (`solver.error_norm`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum ErrorNorm {
    /// `max_i |e_i|/sc_i`, `"max"` (the default): every component within
    /// its tolerance.
    #[default]
    Max,
    /// `sqrt(mean_i (e_i/sc_i)²)`, `"rms"`: Hairer's and SciPy's norm.
    Rms,
}

/// What the integrator does at the slack/taut switches of tension-only
/// elements (`solver.kinks`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Kinks {
    /// Locate each switch as an event and step onto it, `"locate"` (the
    /// default).
    #[default]
    Locate,
    /// Step across them; the error controller alone copes, `"step-across"`.
    StepAcross,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Solver {
    pub method: Method,
    pub error_norm: ErrorNorm,
    pub kinks: Kinks,
    pub t_end: f64,
    pub atol: f64,
    pub rtol: f64,
    /// First trial step; `None` picks one from the initial derivative.
    pub initial_step: Option<f64>,
    /// Smallest step before a run is declared diverging.
    pub min_step: f64,
    /// Largest step allowed.
    pub max_step: f64,
    /// Step budget before the run is stopped.
    pub max_steps: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Output {
    /// Interval between output rows (s).
    pub interval: f64,
    /// Times at which tether shapes are plotted.
    pub shape_times: Vec<f64>,
    /// Whether plots are drawn.
    pub plots: bool,
    /// The points `nodes.csv` writes (`nodes`, `interior_stride`); every
    /// other table and the plots have every point.
    pub nodes: NodeSelection,
}

/// Which points `nodes.csv` writes, as a rule on a point's identity — a
/// declared point, a tether, or an interior node by its material index `k`
/// along its tether — rather than a frozen list of indices into
/// [`System::points`]: when tethers deploy (nodes born at a deployer and
/// absorbed during a run) the set of interior nodes changes, and the same
/// rule still says which of the nodes existing at a time are written.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeSelection {
    /// `[output] nodes`: the points and tethers named; `None` (the default)
    /// selects every point.
    pub names: Option<Vec<NodeRef>>,
    /// `[output] interior_stride` (≥ 1): of a selected tether's interior
    /// nodes only those whose `k` is a multiple of it; its end points are
    /// always written. An interior node named explicitly is written whatever
    /// its `k`.
    pub interior_stride: usize,
}

impl Default for NodeSelection {
    fn default() -> Self {
        NodeSelection {
            names: None,
            interior_stride: 1,
        }
    }
}

/// A name in `[output] nodes`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NodeRef {
    /// An anchor, node or body attachment: its index in [`System::points`]
    /// (these come first and never change during a run).
    Point(usize),
    /// A tether (index into [`System::tethers`]): its end points and its
    /// interior nodes (these thinned by the stride).
    Tether(usize),
    /// Interior node `k` (material index, 1-based from the `from` end) of a
    /// tether.
    Interior { tether: usize, k: usize },
}

impl NodeSelection {
    /// Whether every point is written (no subset, stride 1).
    pub fn is_all(&self) -> bool {
        self.names.is_none() && self.interior_stride <= 1
    }

    /// Whether point `p` of `system` is written to `nodes.csv`.
    pub fn writes(&self, system: &System, p: usize) -> bool {
        Rule::new(self, system).writes(system, p)
    }

    /// The indices of the points written, in point order (the order of
    /// `nodes.csv`'s rows within a sample).
    pub fn points(&self, system: &System) -> Vec<usize> {
        if self.is_all() {
            return (0..system.points.len()).collect();
        }
        let rule = Rule::new(self, system);
        (0..system.points.len())
            .filter(|&p| rule.writes(system, p))
            .collect()
    }
}

/// A [`NodeSelection`] with its names in a set, for asking about many points.
struct Rule {
    names: Option<std::collections::HashSet<NodeRef>>,
    stride: usize,
    /// Points that are an end of a named tether.
    ends: std::collections::HashSet<usize>,
}

impl Rule {
    fn new(sel: &NodeSelection, system: &System) -> Self {
        let names: Option<std::collections::HashSet<NodeRef>> =
            sel.names.as_ref().map(|n| n.iter().copied().collect());
        let mut ends = std::collections::HashSet::new();
        if let Some(names) = &names {
            for (i, t) in system.tethers.iter().enumerate() {
                if names.contains(&NodeRef::Tether(i)) {
                    ends.extend([t.from, t.to]);
                }
            }
        }
        Rule {
            names,
            stride: sel.interior_stride.max(1),
            ends,
        }
    }

    fn writes(&self, system: &System, p: usize) -> bool {
        let Some(point) = system.points.get(p) else {
            return false;
        };
        let Some(names) = &self.names else {
            return match point.origin {
                PointOrigin::TetherInterior { k, .. } => k.is_multiple_of(self.stride),
                _ => true,
            };
        };
        match point.origin {
            PointOrigin::TetherInterior { tether, k } => {
                names.contains(&NodeRef::Interior { tether, k })
                    || (names.contains(&NodeRef::Tether(tether)) && k.is_multiple_of(self.stride))
            }
            _ => names.contains(&NodeRef::Point(p)) || self.ends.contains(&p),
        }
    }
}

impl System {
    /// Index of the point with this name.
    pub fn point_index(&self, name: &str) -> Option<usize> {
        self.points.iter().position(|p| p.name == name)
    }

    /// Initial generalized coordinates `q` (length [`System::n_coords`]) and
    /// velocities `v` (length [`System::n_dof`]) from the points' given
    /// positions and velocities.
    ///
    /// With a body, `q = [node coordinates …, R₀ (3), attitude (3 or 4)]` and
    /// `v = [node rates …, translational velocity (3), ω (3, body axes)]`.
    /// In the [`Formulation::BodyFrame`] the translational velocity is
    /// `v₀ = Λ Ṙ₀` (body axes) and a free node's coordinates are
    /// `r = Λ (X − R₀)`, its rates `ṙ = Λ Ẋ − v₀ − ω × r` (relative to the
    /// body axes, body components); in the [`Formulation::Inertial`] a free
    /// node's coordinates are `x = X − R₀` and its rates `ẋ = Ẋ − Ṙ₀`
    /// (inertial axes) and the translational velocity is the centre of
    /// mass's, `Ṙ₀ + Λᵀ(ω × c)` (Newton–Euler about it).
    pub fn initial_state(&self) -> (Vec<f64>, Vec<f64>) {
        let mut q = vec![0.0; self.n_coords];
        let mut v = vec![0.0; self.n_dof];
        use crate::attitude::{apply, apply_transpose, cross};
        // The frame nodes are expressed in: its origin's position and
        // velocity, and its axes (`Λ` for the body's, `E` for inertial ones).
        let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let frame = match (self.bodies.first(), self.formulation) {
            (Some(b), Formulation::BodyFrame) => {
                let lambda = b.attitude_matrix();
                Some((b, lambda, apply(&lambda, b.velocity), b.angular_velocity))
            }
            (Some(b), Formulation::Inertial) => Some((b, identity, b.velocity, [0.0; 3])),
            _ => None,
        };
        for b in &self.bodies {
            let c = b.coord_offset;
            q[c..c + 3].copy_from_slice(&b.position);
            q[c + 3..c + 3 + b.attitude_coords.len()].copy_from_slice(&b.attitude_coords);
            let d = b.dof_offset;
            // Inertial formulation: the centre of mass's velocity
            // `Ṙ₀ + Λᵀ(ω × c)`, so the body's mass matrix is constant.
            let translational = match (&frame, self.formulation) {
                (Some((_, _, v0, _)), Formulation::BodyFrame) => *v0,
                _ => {
                    let lambda = b.attitude_matrix();
                    let w = apply_transpose(&lambda, cross(b.angular_velocity, b.centre_of_mass));
                    [0, 1, 2].map(|i| b.velocity[i] + w[i])
                }
            };
            v[d..d + 3].copy_from_slice(&translational);
            v[d + 3..d + 6].copy_from_slice(&b.angular_velocity);
        }
        for (i, p) in self.points.iter().enumerate() {
            // Material nodes not yet born have no unknowns.
            if !self.exists_at_start(i) {
                continue;
            }
            if let (Some((b, lambda, v0, omega)), PointKind::Free, 3) =
                (&frame, &p.kind, p.position.len())
            {
                let x = [0, 1, 2].map(|i| p.position[i] - b.position[i]);
                let r = apply(lambda, x);
                let vx = apply(lambda, [p.velocity[0], p.velocity[1], p.velocity[2]]);
                let w = cross(*omega, r);
                let rdot = [0, 1, 2].map(|i| vx[i] - v0[i] - w[i]);
                q[p.dof_offset..p.dof_offset + 3].copy_from_slice(&r);
                v[p.dof_offset..p.dof_offset + 3].copy_from_slice(&rdot);
                continue;
            }
            let n = p.kind.n_dof(self.dimensions);
            if n == 0 {
                continue;
            }
            let qc = p.coordinates_of(&p.position);
            let vc = match &p.kind {
                PointKind::Free => p.velocity.clone(),
                PointKind::Line { direction, .. } => {
                    vec![direction.iter().zip(&p.velocity).map(|(a, b)| a * b).sum()]
                }
                PointKind::Plane { e1, e2, .. } => vec![
                    e1.iter().zip(&p.velocity).map(|(a, b)| a * b).sum(),
                    e2.iter().zip(&p.velocity).map(|(a, b)| a * b).sum(),
                ],
                PointKind::Fixed | PointKind::Attached { .. } => vec![],
            };
            q[p.dof_offset..p.dof_offset + n].copy_from_slice(&qc);
            v[p.dof_offset..p.dof_offset + n].copy_from_slice(&vc);
        }
        // The exit element's rest length l₁ and the deployer's work W_dep.
        if let Some(d) = self.deployers.first() {
            let n = self.n_coords;
            q[n - 2] = d.initial_exit_length();
            q[n - 1] = 0.0;
        }
        (q, v)
    }

    /// Material nodes deployed in a state whose `q` has `q_len` entries
    /// (`None` without a deployer).
    pub fn deployed_nodes(&self, q_len: usize) -> Option<usize> {
        let d = self.deployers.first()?;
        Some(d.nodes_in(q_len, self.dimensions))
    }

    /// Whether point `p` exists with `n` material nodes deployed.
    pub fn point_exists(&self, p: usize, n: usize) -> bool {
        match self.deployers.first() {
            Some(d) if (d.first_point..d.first_point + d.capacity).contains(&p) => {
                p - d.first_point < n
            }
            _ => true,
        }
    }

    /// Whether element `e` exists with `n` material nodes deployed (element
    /// `(k−1)–k` once node `k` does; the exit element always).
    pub fn element_exists(&self, e: usize, n: usize) -> bool {
        match self.deployers.first() {
            Some(d) if (d.first_element..d.first_element + d.capacity).contains(&e) => {
                e - d.first_element < n
            }
            _ => true,
        }
    }

    fn exists_at_start(&self, p: usize) -> bool {
        self.point_exists(p, self.deployers.first().map_or(0, |d| d.initial_nodes))
    }
}

/// FNV-1a, 64 bit: a stable fingerprint of a spec's text.
pub fn fingerprint(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.as_bytes() {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}
