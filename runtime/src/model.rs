//! The narrow interface between generated kernels and the runtime.
//!
//! State is split into generalized coordinates `q` and their rates `v`
//! (`n_dof` each), laid out as in [`tros_spec::System`]. Everything physical
//! (forces, mass matrix, Jacobian, energy, tensions, positions) comes from the
//! kernels; the runtime only integrates, solves and writes.

/// Energy split of a state (J). `external` is the potential of the constant
/// external forces, `−Σ P·x`; its negative is their work since `x = 0`, so
/// `total = kinetic + elastic + gravity + external` is conserved.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Energy {
    pub kinetic: f64,
    pub elastic: f64,
    pub gravity: f64,
    pub external: f64,
}

impl Energy {
    pub fn total(&self) -> f64 {
        self.kinetic + self.elastic + self.gravity + self.external
    }
}

/// State of one element.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ElementState {
    /// Axial force `N` (N); negative is compression (bilateral law only).
    pub tension: f64,
    /// Current length `L` (m).
    pub length: f64,
    /// Engineering strain `(L − l)/l`.
    pub strain: f64,
}

/// The exit element of a deploying tether (`docs/deployment.md`).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ExitState {
    /// `N₁ = EA·(D − l₁)/p(l₁)` (0 when slack, tension-only; `p` the
    /// softening cubic of `docs/deployment.md`).
    pub tension: f64,
    /// Its regularised length `D` (m).
    pub length: f64,
    /// `(D − l₁)/p(l₁)`.
    pub strain: f64,
    /// `l₁` (m).
    pub rest_length: f64,
    /// `∂U₁/∂l₁` (N): the deployer's power is this times `l̇₁`.
    pub energy_rate: f64,
    /// Deployed material nodes `n`.
    pub node: usize,
}

/// Total linear and angular momentum (inertial axes; angular about the
/// inertial origin).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Momentum {
    pub linear: [f64; 3],
    pub angular: [f64; 3],
}

/// State of a rigid body in inertial terms.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BodyState {
    /// Position and velocity of its reference point `O`.
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    /// `Λ`, row-major: body components `x_b = Λ X` of an inertial vector.
    pub rotation: [f64; 9],
    /// Angular velocity, body axes.
    pub angular_velocity: [f64; 3],
}

/// Sparse matrix in triplet form, `(row, col, value)`; duplicates add up.
#[derive(Debug, Clone, Default)]
pub struct Triplets {
    pub n: usize,
    pub entries: Vec<(usize, usize, f64)>,
}

impl Triplets {
    pub fn new(n: usize) -> Self {
        Self {
            n,
            entries: Vec::new(),
        }
    }
    pub fn clear(&mut self) {
        self.entries.clear();
    }
    #[inline]
    pub fn push(&mut self, row: usize, col: usize, value: f64) {
        self.entries.push((row, col, value));
    }
    /// Dense copy (tests and small systems).
    pub fn to_dense(&self) -> Vec<Vec<f64>> {
        let mut m = vec![vec![0.0; self.n]; self.n];
        for &(r, c, v) in &self.entries {
            m[r][c] += v;
        }
        m
    }
}

/// What a compiled (or interpreted) model provides.
///
/// All slices are indexed by generalized coordinate; `positions`/`velocities`
/// of points are `dimensions` components each, for every point of the system
/// (anchors included), in the system's point order.
pub trait Model: Send + Sync {
    /// `[model] name` of the spec the kernels were built from.
    fn name(&self) -> &str;
    /// [`tros_spec::fingerprint`] of the spec's text.
    fn spec_hash(&self) -> &str;
    fn dimensions(&self) -> usize;
    fn n_dof(&self) -> usize;
    fn n_points(&self) -> usize;
    fn n_elements(&self) -> usize;
    /// Number of event functions (one per tension-only element).
    fn n_events(&self) -> usize;

    /// Generalized forces `F(q) = −∂V/∂q + Q_ext` (elastic, gravity, external).
    fn forces(&self, q: &[f64], f: &mut [f64]);
    /// Generalized accelerations `a = M⁻¹ F` (and, in moving frames, the
    /// velocity-dependent terms), written into `a`.
    fn accelerations(&self, q: &[f64], v: &[f64], a: &mut [f64]);
    /// Static Jacobian `∂F/∂q`, appended to `jac` (cleared by the caller).
    fn jacobian(&self, q: &[f64], jac: &mut Triplets);
    /// Mass matrix `M(q)`, appended to `m` (cleared by the caller).
    fn mass_matrix(&self, q: &[f64], m: &mut Triplets);
    fn energy(&self, q: &[f64], v: &[f64]) -> Energy;
    /// Tension, length and strain of every element.
    fn element_states(&self, q: &[f64], out: &mut [ElementState]);
    /// Event functions `g_k(q)` whose sign changes mark a kink of the forces
    /// (for tension-only elements, `L − l`).
    fn events(&self, q: &[f64], g: &mut [f64]);
    /// Element index of event `k`.
    fn event_element(&self, k: usize) -> usize;
    /// Physical positions of all points, `dimensions` per point, flattened.
    fn positions(&self, q: &[f64], out: &mut [f64]);
    /// Physical velocities of all points, flattened like `positions`.
    fn velocities(&self, q: &[f64], v: &[f64], out: &mut [f64]);

    /// Length of `q` (more than [`Model::n_dof`] when a quaternion carries
    /// three rotations in four coordinates).
    fn n_coords(&self) -> usize {
        self.n_dof()
    }
    /// `q̇` from the velocities `v` (the kinematic equations; `q̇ = v` for
    /// point models, `Ṙ₀ = Λᵀ v₀`, `θ̇ = A⁻¹ ω`, … for a body).
    fn coordinate_rates(&self, q: &[f64], v: &[f64], qdot: &mut [f64]) {
        let _ = q;
        qdot.copy_from_slice(v);
    }
    /// Total momentum, where the model knows it (systems with a body).
    fn momentum(&self, q: &[f64], v: &[f64]) -> Option<Momentum> {
        let _ = (q, v);
        None
    }
    /// Why the coordinates `q` cannot be continued (Euler angles at gimbal
    /// lock), if they cannot.
    fn singularity(&self, q: &[f64]) -> Option<String> {
        let _ = q;
        None
    }
    /// The exit element of the deploying tether, for a model with one
    /// (`q` holds the deployed nodes, then `l₁` and the deployer's work).
    fn exit_state(&self, q: &[f64]) -> Option<ExitState> {
        let _ = q;
        None
    }
    /// The rigid body's state, for a system with one.
    fn body_state(&self, q: &[f64], v: &[f64]) -> Option<BodyState> {
        let _ = (q, v);
        None
    }
}
