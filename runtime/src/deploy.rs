//! Deployment at run time (`docs/deployment.md`): the deployer law's rates
//! for the exit element's rest length `l₁` and the deployer's work `W_dep`
//! (two coordinates after the deployed nodes in `q`), the events of births
//! and captures as impulse exchanges at the exit, and the ledger that keeps
//! the energy audit closed across them.
//!
//! The kernels know the deployed configuration only through the state's
//! length (`n` material nodes); everything here works on the state vector
//! `y = [q, v]` and the [`Model`] methods, so compiled and interpreted
//! kernels deploy alike.

use serde::{Deserialize, Serialize};
use tros_spec::{Deployer, DeployerLaw, Mechanism, PointKind, Programme, System};

use crate::model::Model;

mod body;
use body::{add, cross, dot, scale, solve, sub, Composite, V3};

/// Where a deploying tether's nodes and elements sit (for the outputs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct DeployLayout {
    /// Point index of material node 1.
    pub first_point: usize,
    /// Element index of element `F–1`.
    pub first_element: usize,
    pub capacity: usize,
    pub exit_element: usize,
}

impl DeployLayout {
    pub fn of(d: &Deployer) -> Self {
        DeployLayout {
            first_point: d.first_point,
            first_element: d.first_element,
            capacity: d.capacity,
            exit_element: d.exit_element,
        }
    }
    /// Whether point `p` exists with `n` nodes deployed.
    pub fn point_exists(&self, p: usize, n: usize) -> bool {
        !(self.first_point..self.first_point + self.capacity).contains(&p)
            || p - self.first_point < n
    }
    /// Whether element `e` exists with `n` nodes deployed.
    pub fn element_exists(&self, e: usize, n: usize) -> bool {
        !(self.first_element..self.first_element + self.capacity).contains(&e)
            || e - self.first_element < n
    }
}

/// The deployer's figures at an output sample.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct DeploySample {
    /// Material nodes deployed.
    pub nodes: usize,
    /// `s = n·l + l₁` (m).
    pub deployed_length: f64,
    /// `ṡ` (m/s); a brake's `u`, the newest node's speed away from `E`; a
    /// mechanism's state `u`.
    pub rate: f64,
    /// The exit element's tension `N₁` (N): the force on the deployer (a
    /// brake's `T₀ + k u²`).
    pub exit_tension: f64,
    /// `l₁` (m).
    pub exit_rest_length: f64,
    /// The force the deployer's mechanism applies to the tether at the
    /// exit (N): a mechanism's `F_c` as applied (while a brake holds, the
    /// pull it holds), a brake's own `T₀ + (k − μ) u²`, for a kinematic
    /// law the pull that holds the programme, `N_exit` and the dashpot's.
    #[serde(default)]
    pub mechanism_force: f64,
    /// `W_dep = ∫ ∂U₁/∂l₁ l̇₁ dt` (J): energy the deployer put in.
    pub work: f64,
    /// Σ of the energy changes at births and captures (J).
    pub event_energy: f64,
}

/// A birth or a capture.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DeployEvent {
    pub t: f64,
    /// Material index `k` of the node (`<tether>[k]`).
    pub node: usize,
    /// `true` for a birth, `false` for a capture.
    pub birth: bool,
    /// The exit element's tension just before the event (N).
    pub tension: f64,
    /// Change of the system's energy at the event (J): for a birth at an
    /// anchor `½ m u² + m φ(E)` (the node's kinetic and potential energy
    /// entering), for a capture the node's leaving, less the exit element's.
    pub energy: f64,
    /// Linear momentum the deployer received: from outside the system
    /// for an anchor, from the node (internal, the total unchanged) for a
    /// deployer at a node.
    pub momentum: [f64; 3],
    /// Angular momentum about the origin the deployer received: the
    /// impulse's moment at `E` for a birth, the captured node's for a
    /// capture at an anchor (taken where the node is). A deployer at a
    /// node is a point mass: a capture merges the node into it at their
    /// centre of mass, and the pair's relative angular momentum
    /// `m_red (r_n − r_E) × (v_n − v_E)` (a spin a point cannot hold) is
    /// what it receives and the system loses.
    pub angular_momentum: [f64; 3],
}

/// The unit vector `τ` from `E` to a node at `x` moving at `w` relative to
/// it (along `w` for a node on `E`: one just born leaves along its
/// velocity), their distance and the node's speed away from `E`, `τ·w` (a
/// brake's `u`). "On `E`" is within `10⁻⁹ l` (`l` the element length, the
/// exit kernel's regularisation) and the rounding of `x − e`: a node born
/// at `E` has no chord, and a chord of rounding's size would turn `τ`, and
/// so the brake's force, at random (the integrator's round-off probe
/// perturbs the state by that much, and read the newborn's force as noise
/// of `N/m`, loosening its tolerance for the steps that followed).
pub(crate) fn away_from_exit(
    x: &[f64],
    e: &[f64],
    w: &[f64],
    element_length: f64,
) -> ([f64; 3], f64, f64) {
    let dim = w.len();
    let mut d = [0.0; 3];
    let mut scale = 0.0;
    for i in 0..dim {
        d[i] = x[i] - e[i];
        scale += x[i].abs() + e[i].abs();
    }
    let norm = |a: &[f64; 3]| a.iter().map(|c| c * c).sum::<f64>().sqrt();
    let length = norm(&d);
    let on_exit = 1e-9 * element_length + 16.0 * f64::EPSILON * scale;
    let mut tau = [0.0; 3];
    if length > on_exit {
        tau = d.map(|c| c / length);
    } else {
        tau[..dim].copy_from_slice(w);
        let s = norm(&tau);
        if s > 0.0 {
            tau = tau.map(|c| c / s);
        }
    }
    let rate = (0..dim).map(|i| tau[i] * w[i]).sum();
    (tau, length, rate)
}

/// `m (r × v)` of a point in 2 or 3 dimensions (z alone in 2).
fn moment(m: f64, r: &[f64], v: &[f64]) -> [f64; 3] {
    let c = |a: usize, b: usize| {
        let (ra, rb) = (
            r.get(a).copied().unwrap_or(0.0),
            r.get(b).copied().unwrap_or(0.0),
        );
        let (va, vb) = (
            v.get(a).copied().unwrap_or(0.0),
            v.get(b).copied().unwrap_or(0.0),
        );
        m * (ra * vb - rb * va)
    };
    [c(1, 2), c(2, 0), c(0, 1)]
}

fn vec3(x: &[f64], scale: f64) -> [f64; 3] {
    [0, 1, 2].map(|i| scale * x.get(i).copied().unwrap_or(0.0))
}

/// What the deployer carries from step to step (checkpointed).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DeployState {
    /// The programme piece in force (`None` once past the last).
    pub piece: Option<usize>,
    /// A brake-only mechanism holding the tether at `u = 0`.
    #[serde(default)]
    pub held: bool,
    pub event_energy: f64,
    pub births: u64,
    pub captures: u64,
    /// Every event, in order (the summary lists them).
    pub events: Vec<DeployEvent>,
}

/// The deployer of a system, as the run drives it.
#[derive(Debug, Clone, Copy)]
pub struct DeployDriver<'s> {
    pub system: &'s System,
    pub deployer: &'s Deployer,
    /// The kinematic law's `s(t)`.
    programme: Option<&'s Programme>,
    /// The brake law's `(T₀, k)`.
    brake: Option<(f64, f64)>,
    /// The mechanism law: its `u` is the last entry of the state, after
    /// `v` (`y = [q, v, u]`), so the kernels see the kinematic layout.
    mechanism: Option<&'s Mechanism>,
}

/// What a mechanism's law reads at one instant.
#[derive(Debug, Clone, Copy)]
pub struct MechanismInput<'e> {
    /// The programme piece in force, and whether a brake holds the tether.
    pub piece: Option<usize>,
    pub held: bool,
    pub t: f64,
    /// The exit element's rest length `l₁` and the payout rate `u`.
    pub l1: f64,
    pub u: f64,
    pub exit: &'e crate::model::ExitState,
    /// The exit dashpot's tension `c (Ḋ − u)`.
    pub damping_tension: f64,
}

/// The exit of a brake as a force boundary on the newest node `n` (the far
/// end while `n = 0`): the massless stretch of tether between it and `E`
/// carries the brake's tension `N = T₀ + k u²` along `τ`
/// (`docs/deployment.md`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Boundary {
    /// Deployed material nodes `n`.
    pub node: usize,
    /// Dof of the node the boundary acts on, and its mass.
    pub dof: usize,
    pub mass: f64,
    /// Unit vector from `E` to the node (along its velocity relative to
    /// `E` while it sits on `E`, just born; 0 if it is also at rest), in
    /// inertial axes (a point system's coordinate axes).
    pub tau: [f64; 3],
    /// `u = τ · (v − v_E)`: the node's speed away from `E`, the payout rate.
    pub rate: f64,
    /// `N = T₀ + k u²` (N).
    pub tension: f64,
    /// `D = |x_n − E|` (m).
    pub length: f64,
    /// `l₁ = D/(1 + N/EA)`: the unstretched tether between the node and `E`.
    pub rest_length: f64,
}

/// How a birth releases its node: at `u τ` relative to `E` (`τ` inertial;
/// `None`: along the exit element), placed `offset` out along `τ`, the
/// exit's rest length moved back by `rest_shift`, the exit's `tension`
/// recorded.
struct Kick {
    u: f64,
    tau: Option<[f64; 3]>,
    tension: f64,
    offset: f64,
    rest_shift: f64,
}

/// Why a deployment cannot go on.
#[derive(Debug, Clone, PartialEq)]
pub enum DeployStop {
    /// A birth was due but the store is empty.
    Exhausted { node: usize },
    /// The far end reached the exit.
    FullyRetrieved,
    /// The tether would go back into a brake (`u` fell through 0).
    BrakeWouldPush { node: String, rate: f64 },
}

impl DeployStop {
    /// The reason and the point it is about, for [`crate::record::Outcome::Diverged`].
    pub fn reason(&self) -> (String, Option<String>) {
        let point = match self {
            DeployStop::BrakeWouldPush { node, .. } => Some(node.clone()),
            _ => None,
        };
        (self.to_string(), point)
    }
}

impl std::fmt::Display for DeployStop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DeployStop::Exhausted { node } => write!(
                f,
                "the stored tether is exhausted: node {node} was due to be born but every node the tether has is deployed"
            ),
            DeployStop::FullyRetrieved => write!(
                f,
                "the tether is fully retrieved: the far end reached the exit"
            ),
            DeployStop::BrakeWouldPush { node, rate } => write!(
                f,
                "the brake would have to push: `{node}`, next to the exit, moves back towards it \
                 (u = {rate:e} m/s); a brake cannot reel in, and holding the tether at rest is not \
                 in its law T₀ + k·u²"
            ),
        }
    }
}

impl<'s> DeployDriver<'s> {
    /// The deployer of `system`, if it has one.
    pub fn of(system: &'s System) -> Option<Self> {
        let deployer = system.deployers.first()?;
        let brake = match deployer.law {
            DeployerLaw::Brake { force, coefficient } => Some((force, coefficient)),
            _ => None,
        };
        Some(DeployDriver {
            system,
            deployer,
            programme: deployer.law.programme(),
            brake,
            mechanism: deployer.law.mechanism(),
        })
    }

    pub fn initial_state(&self) -> DeployState {
        DeployState {
            piece: self.programme.and_then(|p| p.piece_at(0.0)),
            ..DeployState::default()
        }
    }

    /// `l̇₁ = ṡ` at `t` by the piece in force (a step never crosses a piece's
    /// end: the driver stops there and moves to the next piece); a
    /// mechanism's nominal `ṡ_p`.
    pub fn rate(&self, piece: Option<usize>, t: f64) -> f64 {
        self.programme.map_or(0.0, |p| p.rate_in(piece, t))
    }

    /// The mechanism law, if it is one.
    pub fn mechanism(&self) -> Option<&'s Mechanism> {
        self.mechanism
    }

    /// Entries of the state after `[q, v]`: a mechanism's `u`.
    pub fn tail(&self) -> usize {
        usize::from(self.mechanism.is_some())
    }

    /// The payout rate `l̇₁` in the state `y` at `t`: the programme's, or a
    /// mechanism's `u` (the state's last entry).
    pub fn payout(&self, piece: Option<usize>, t: f64, y: &[f64]) -> f64 {
        match self.mechanism {
            Some(_) => y[y.len() - 1],
            None => self.rate(piece, t),
        }
    }

    /// The mechanism's kinetic energy `½ m₃ u²` in the state `y` (0 for
    /// the other laws): the system's, beside the kernels' energy. A reel's
    /// `m₃` includes the tether wound on it; at a body its spin relative
    /// to the body also turns with the body, `m₃ r_r u (â·ω)`.
    pub fn kinetic(&self, model: &dyn Model, y: &[f64]) -> f64 {
        let n = self.nodes(self.split(y.len()).0);
        let Some(_) = self.mechanism else {
            return 0.0;
        };
        let (m3, u) = (self.inertia(n), y[y.len() - 1]);
        let mut t = 0.5 * m3 * u * u;
        if let Some((r, a)) = self.body_reel() {
            let (q, v, _) = self.parts(y);
            let s = model.body_state(q, v).expect("a deploying body");
            t += m3 * r * u * dot(a, s.angular_velocity);
        }
        t
    }

    /// A rotating reel at a body: its radius and axis `â` (body axes).
    fn body_reel(&self) -> Option<(f64, [f64; 3])> {
        match self.deployer.exit_kind {
            tros_spec::ExitKind::Reel {
                radius,
                axis: Some(a),
                ..
            } if self.at_body() => Some((radius, a)),
            _ => None,
        }
    }

    /// A reel's spin at a body, `m₃ r_r u â` (inertial axes): angular
    /// momentum beside the kernels' (a pure spin, the same about any
    /// point). `None` without a reel at a body.
    pub fn spin(&self, model: &dyn Model, y: &[f64]) -> Option<[f64; 3]> {
        let (r, a) = self.body_reel()?;
        let (q, v, tail) = self.parts(y);
        let n = self.nodes(q.len());
        let lambda = model.body_state(q, v)?.rotation;
        // Λᵀ â: Λ (row-major) takes inertial components to body ones.
        let ai: V3 = std::array::from_fn(|i| (0..3).map(|k| lambda[3 * k + i] * a[k]).sum());
        Some(scale(self.inertia(n) * r * tail[0], ai))
    }

    /// The payout and the body's turning coupled by a reel at a body
    /// (`docs/deployment.md`, "A reel at a body"): with `h = m₃ r_r` and
    /// the spin `h u â`, the body feels `−ω × h u â − h u̇ â` and the reel
    /// `m₃ u̇ + h â·ω̇ = N_exit − F`. `u_rate` is `(N_exit − F)/m₃`, the
    /// rate without the body; returns the coupled `u̇` and adds the
    /// reel's couples to the accelerations `acc` (the composite's, and
    /// every node's relative one with it).
    pub fn reel_coupling(
        &self,
        model: &dyn Model,
        q: &[f64],
        v: &[f64],
        u: f64,
        u_rate: f64,
        acc: &mut [f64],
    ) -> f64 {
        let Some((r, a)) = self.body_reel() else {
            return u_rate;
        };
        let n = self.nodes(q.len());
        let s = model.body_state(q, v).expect("a deploying body");
        let comp = Composite::of(self.system, n, &s);
        let (m3, db) = (self.inertia(n), self.deployer.first_dof + 3 * n);
        let h = m3 * r;
        let ai = comp.body_to_inertial(a);
        let gyro = comp.couple(scale(-h * u, cross(comp.omega_inertial(), ai)));
        // â·ω̇ with the gyroscopic couple but without the reel's own
        // (`â·Λ Δω = âᵢ·Δω`), and the response to a unit couple along â:
        // the Schur complement of the coupled pair. Both couples then
        // change the accelerations in one pass over the nodes.
        let beta = dot(a, Self::v3(acc, db + 3)) + dot(ai, gyro);
        let unit = comp.couple(ai);
        let du = (m3 * u_rate - h * beta) / (m3 - h * h * dot(ai, unit));
        comp.rigid_change(q, acc, db, [0.0; 3], add(gyro, scale(-h * du, unit)));
        du
    }

    /// A birth or capture moves `m` between the reel at a body and a node
    /// at `E`: the spin `m r_r u â` it had on the reel goes to the body as
    /// a couple (`sign` +1 for a birth, −1 for a capture), so the angular
    /// momentum, the spin's included, is kept.
    fn reel_exchange(
        &self,
        comp: &Composite,
        q: &[f64],
        v: &mut [f64],
        db: usize,
        u: f64,
        sign: f64,
    ) {
        if let Some((r, a)) = self.body_reel() {
            let m = self.deployer.node_mass;
            let h = scale(sign * m * r * u, comp.body_to_inertial(a));
            comp.rigid_change(q, v, db, [0.0; 3], comp.couple(h));
        }
    }

    /// A mechanism's `m₃` with `n` nodes deployed: its own, and for a
    /// rotating reel `I_r/r_r²` plus the store, which turns with it at
    /// the payout rate (`docs/deployment.md`, "The rotating reel").
    pub fn inertia(&self, n: usize) -> f64 {
        let own = self.mechanism.map_or(0.0, |m| m.inertia);
        match self.deployer.exit_kind {
            tros_spec::ExitKind::Reel { .. } => own + self.deployer.store_mass(n),
            tros_spec::ExitKind::Spool => own,
        }
    }

    /// `(q, v, tail)` of the state `y`.
    pub fn parts<'y>(&self, y: &'y [f64]) -> (&'y [f64], &'y [f64], &'y [f64]) {
        let (nq, nv) = self.split(y.len());
        let (q, rest) = y.split_at(nq);
        let (v, tail) = rest.split_at(nv);
        (q, v, tail)
    }

    /// `u̇` of a mechanism, `(N_exit − F)/m₃` with `N_exit = −∂U/∂l₁ +
    /// c (Ḋ − u)` (the elastic pull on the exit's rest length and the
    /// dashpot's) and `F` the force applied ([`Mechanism::applied`]), and
    /// `F u`, its power. A brake holding the tether (`held`) has `u̇ = 0`.
    pub fn mechanism_rates(&self, x: &MechanismInput) -> Option<(f64, f64)> {
        let m = self.mechanism?;
        if x.held {
            return Some((0.0, 0.0));
        }
        let f = m.applied(self.feedback(m, x));
        let pull = -x.exit.energy_rate + x.damping_tension;
        Some(((pull - f) / self.inertia(x.exit.node), f * x.u))
    }

    /// The feedback force `F_c` of `m` in `x`.
    fn feedback(&self, m: &Mechanism, x: &MechanismInput) -> f64 {
        let s = x.exit.node as f64 * self.deployer.element_length + x.l1;
        m.control_force(x.piece, x.t, s, x.u, self.inertia(x.exit.node))
    }

    /// A brake-only mechanism's two event functions: its feedback force
    /// `F_c` (where the clamp `max(F_c, 0)` has its kink), and `u` while it
    /// pays out (falling through 0: it holds) or `N_exit − max(F_c, 0)`
    /// while it holds (rising through 0: it lets go).
    pub fn brake_events(&self, x: &MechanismInput) -> Option<[f64; 2]> {
        let m = self.mechanism.filter(|m| m.brake_only)?;
        let fc = self.feedback(m, x);
        let pull = -x.exit.energy_rate + x.damping_tension;
        Some([fc, if x.held { pull - m.applied(fc) } else { x.u }])
    }

    /// Event functions of the law beyond births and captures: a brake-only
    /// mechanism's two ([`DeployDriver::brake_events`]).
    pub fn n_law_events(&self) -> usize {
        if self.mechanism.is_some_and(|m| m.brake_only) {
            2
        } else {
            0
        }
    }

    /// The end of the piece in force, where the run must stop.
    pub fn piece_end(&self, piece: Option<usize>) -> Option<f64> {
        Some(self.programme?.pieces[piece?].until())
    }

    /// The piece after `piece` (at its end).
    pub fn next_piece(&self, piece: Option<usize>) -> Option<usize> {
        let i = piece? + 1;
        (i < self.programme?.pieces.len()).then_some(i)
    }

    /// Whether the law is a brake (a force boundary, [`Boundary`]).
    pub fn is_brake(&self) -> bool {
        self.brake.is_some()
    }

    /// The brake's boundary in the state `(q, v)`; `None` for another law.
    pub fn boundary(&self, model: &dyn Model, q: &[f64], v: &[f64]) -> Option<Boundary> {
        self.brake?;
        self.boundary_in(self.composite(model, q, v).as_ref(), q, v)
    }

    /// A deploying body's composite in the state `(q, v)`; `None` for a
    /// deployer elsewhere.
    fn composite(&self, model: &dyn Model, q: &[f64], v: &[f64]) -> Option<Composite> {
        if !self.at_body() {
            return None;
        }
        let s = model.body_state(q, v).expect("a deploying body");
        Some(Composite::of(self.system, self.nodes(q.len()), &s))
    }

    /// [`DeployDriver::boundary`] with the composite `comp` of a deploying
    /// body.
    fn boundary_in(&self, comp: Option<&Composite>, q: &[f64], v: &[f64]) -> Option<Boundary> {
        let (t0, k) = self.brake?;
        let n = self.nodes(q.len());
        let (dof, mass) = self.exit_node_dof(n);
        let (tau, length, rate) = self.exit_chord(comp, q, v, n);
        let tension = t0 + k * rate * rate;
        let ea = self.system.tethers[self.deployer.tether].ea;
        Some(Boundary {
            node: n,
            dof,
            mass,
            tau,
            rate,
            tension,
            length,
            rest_length: length / (1.0 + tension / ea),
        })
    }

    /// `τ`, `D` and `u` of the exit element's node relative to `E`
    /// ([`away_from_exit`]; inertial axes). At a body, from the node's
    /// frame coordinates and `E`'s attachment: relative vectors only.
    fn exit_chord(
        &self,
        comp: Option<&Composite>,
        q: &[f64],
        v: &[f64],
        n: usize,
    ) -> ([f64; 3], f64, f64) {
        let (a, _) = self.exit_node_dof(n);
        if let Some(comp) = comp {
            let (ra, va) = (Self::v3(q, a), Self::v3(v, a));
            let rel = comp.to_inertial(sub(ra, comp.exit_frame()));
            let w = add(
                comp.relative_velocity(ra, va),
                cross(comp.omega_inertial(), rel),
            );
            return away_from_exit(&rel, &[0.0; 3], &w, self.deployer.element_length);
        }
        // No allocation: this runs in every right-hand side of a brake.
        let dim = self.system.dimensions;
        let (mut e, mut w) = ([0.0; 3], [0.0; 3]);
        w[..dim].copy_from_slice(&v[a..a + dim]);
        match self.deployer.exit_dof {
            Some(ed) => {
                e[..dim].copy_from_slice(&q[ed..ed + dim]);
                for i in 0..dim {
                    w[i] -= v[ed + i];
                }
            }
            None => e[..dim].copy_from_slice(&self.system.points[self.deployer.exit].position),
        }
        away_from_exit(
            &q[a..a + dim],
            &e[..dim],
            &w[..dim],
            self.deployer.element_length,
        )
    }

    /// The brake's boundary in the state `(q, v)` and its forces, added to
    /// the accelerations `acc`: its tension on the exit element's node,
    /// `−N τ`, and its reaction `+N τ` on a deployer at a node (a point:
    /// `/M`) or at a body (at `E` on the composite, which moves every
    /// node's relative acceleration with it). `None` for another law.
    pub fn brake_accelerations(
        &self,
        model: &dyn Model,
        q: &[f64],
        v: &[f64],
        acc: &mut [f64],
    ) -> Option<Boundary> {
        self.brake?;
        let comp = self.composite(model, q, v);
        let b = self.boundary_in(comp.as_ref(), q, v)?;
        let f = scale(-b.tension, b.tau);
        if let Some(comp) = comp {
            let ff = comp.to_frame(f);
            for i in 0..3 {
                acc[b.dof + i] += ff[i] / b.mass;
            }
            let db = self.deployer.first_dof + 3 * b.node;
            let (dvg, dw) = comp.impulse(scale(-1.0, f), comp.relative_to_com(comp.exit_body));
            comp.rigid_change(q, acc, db, dvg, dw);
            return Some(b);
        }
        let dim = self.system.dimensions;
        for i in 0..dim {
            acc[b.dof + i] += f[i] / b.mass;
        }
        if let (Some(ed), Some(big)) = (self.deployer.exit_dof, self.deployer_mass(b.node)) {
            for i in 0..dim {
                acc[ed + i] -= f[i] / big;
            }
        }
        Some(b)
    }

    /// `(nq, nv)` of a state of `y_len` entries (a mechanism's `u` after).
    pub fn split(&self, y_len: usize) -> (usize, usize) {
        let extra = self.system.n_coords - self.system.n_dof;
        let y_len = y_len - self.tail();
        ((y_len + extra) / 2, (y_len - extra) / 2)
    }

    /// Deployed nodes in a state with `nq` coordinates.
    pub fn nodes(&self, nq: usize) -> usize {
        self.deployer.nodes_in(nq, self.system.dimensions)
    }

    /// Event functions the deployer adds ([`DeployDriver::events`]).
    pub const N_EVENTS: usize = 2;

    /// The event functions the deployer adds: birth `l₁ − l` (rising),
    /// capture `l₁` (falling); for a brake, birth `l₁ − l` of its
    /// [`Boundary`] and the payout rate `u` (its falling through 0 ends
    /// the run: [`DeployStop::BrakeWouldPush`]).
    pub fn events(&self, model: &dyn Model, q: &[f64], v: &[f64], g: &mut [f64]) {
        if let Some(b) = self.boundary(model, q, v) {
            g[0] = b.rest_length - self.deployer.element_length;
            g[1] = b.rate;
            return;
        }
        let l1 = q[q.len() - 2];
        g[0] = l1 - self.deployer.element_length;
        g[1] = l1;
    }

    /// Whether the deployer is a body (`E` one of its attachments).
    pub fn at_body(&self) -> bool {
        matches!(
            self.system.points[self.deployer.exit].kind,
            PointKind::Attached { .. }
        )
    }

    /// The exit point `E`: an anchor's position, or the deployer node's.
    pub fn exit_position(&self, q: &[f64]) -> Vec<f64> {
        let dim = self.system.dimensions;
        match self.deployer.exit_dof {
            Some(e) => q[e..e + dim].to_vec(),
            None => self.system.points[self.deployer.exit].position.clone(),
        }
    }

    /// `E`'s velocity (zero at an anchor).
    fn exit_velocity(&self, v: &[f64]) -> Vec<f64> {
        let dim = self.system.dimensions;
        match self.deployer.exit_dof {
            Some(e) => v[e..e + dim].to_vec(),
            None => vec![0.0; dim],
        }
    }

    /// The deployer node's mass (its own and the store's) with `n` nodes
    /// deployed; `None` at an anchor.
    pub fn deployer_mass(&self, n: usize) -> Option<f64> {
        self.deployer.exit_dof?;
        Some(self.system.points[self.deployer.exit].mass + self.deployer.store_mass(n))
    }

    /// Position of the exit element's node (node `n`, or the far end).
    fn exit_node_position(&self, q: &[f64], n: usize) -> Vec<f64> {
        let dim = self.system.dimensions;
        if n > 0 {
            let a = self.deployer.first_dof + (n - 1) * dim;
            return q[a..a + dim].to_vec();
        }
        let far = &self.system.points[self.deployer.far];
        match far.kind {
            PointKind::Free => q[far.dof_offset..far.dof_offset + dim].to_vec(),
            _ => far.position.clone(),
        }
    }

    /// The exit element's dashpot `−c (Ḋ − l̇₁) τ` on its node (and `+` on
    /// `E` for a deployer at a node), added to the accelerations `acc`
    /// (point masses: the blocks are diagonal). Returns its power on the
    /// system, `−c (Ḋ − l̇₁) Ḋ`, which the ledger integrates with the
    /// deployer's work, and its tension `c (Ḋ − l̇₁)` (a mechanism feels
    /// it). A slack tension-only exit element has none.
    pub fn exit_damper(
        &self,
        model: &dyn Model,
        q: &[f64],
        v: &[f64],
        l1_rate: f64,
        exit: &crate::model::ExitState,
        acc: &mut [f64],
    ) -> (f64, f64) {
        let c = self.deployer.exit_damping;
        let taut = exit.length > exit.rest_length
            || self.system.tethers[self.deployer.tether].law == tros_spec::Law::Bilateral;
        if c == 0.0 || !taut {
            return (0.0, 0.0);
        }
        if self.at_body() {
            return self.body_damper(model, q, v, l1_rate, exit, acc);
        }
        let dim = self.system.dimensions;
        let n = exit.node;
        let (e, ve) = (self.exit_position(q), self.exit_velocity(v));
        let (a, m) = self.exit_node_dof(n);
        // D is regularised (never 0): τ = (x_n − x_E)/D.
        let d_len = exit.length;
        let rate: f64 = (0..dim)
            .map(|i| (q[a + i] - e[i]) * (v[a + i] - ve[i]))
            .sum::<f64>()
            / d_len;
        let k = -c * (rate - l1_rate) / d_len;
        for i in 0..dim {
            acc[a + i] += k * (q[a + i] - e[i]) / m;
        }
        if let (Some(ed), Some(big)) = (self.deployer.exit_dof, self.deployer_mass(n)) {
            for i in 0..dim {
                acc[ed + i] -= k * (q[a + i] - e[i]) / big;
            }
        }
        (k * rate * d_len, -k * d_len)
    }

    /// The figures of the state `y` at `t` for the outputs.
    pub fn sample(&self, model: &dyn Model, st: &DeployState, t: f64, y: &[f64]) -> DeploySample {
        let (q, v, _) = self.parts(y);
        let nq = q.len();
        let n = self.nodes(nq);
        if let Some(b) = self.boundary(model, q, v) {
            let mu = self.deployer.node_mass / self.deployer.element_length;
            return DeploySample {
                nodes: n,
                deployed_length: n as f64 * self.deployer.element_length + b.rest_length,
                rate: b.rate,
                exit_tension: b.tension,
                exit_rest_length: b.rest_length,
                mechanism_force: b.tension - mu * b.rate * b.rate,
                work: q[nq - 1],
                event_energy: st.event_energy,
            };
        }
        let exit = model.exit_state(q).unwrap_or_default();
        let l1 = q[nq - 2];
        let u = self.payout(st.piece, t, y);
        // The dashpot's tension (its accelerations are not wanted here).
        let mut scratch = vec![0.0; v.len()];
        let (_, damping) = self.exit_damper(model, q, v, u, &exit, &mut scratch);
        let pull = -exit.energy_rate + damping;
        let mechanism_force = match self.mechanism {
            Some(_) if st.held => pull,
            Some(m) => {
                let x = MechanismInput {
                    piece: st.piece,
                    held: false,
                    t,
                    l1,
                    u,
                    exit: &exit,
                    damping_tension: damping,
                };
                m.applied(self.feedback(m, &x))
            }
            None => pull,
        };
        DeploySample {
            nodes: n,
            deployed_length: n as f64 * self.deployer.element_length + l1,
            rate: u,
            exit_tension: exit.tension,
            exit_rest_length: l1,
            mechanism_force,
            work: q[nq - 1],
            event_energy: st.event_energy,
        }
    }

    /// A birth at `t` (`l₁` has reached `l`): node `n + 1` is created at `E`
    /// with the payout velocity `u τ` relative to it (`τ` along the old exit
    /// element), the old exit element becomes element `n–(n+1)` and the new
    /// one starts at `l₁ − l`. Returns the new state.
    pub fn birth(
        &self,
        model: &dyn Model,
        st: &mut DeployState,
        t: f64,
        y: &[f64],
    ) -> Result<Vec<f64>, DeployStop> {
        let (q, _, _) = self.parts(y);
        // The node is born where the new exit element, softened to l_s,
        // carries the old one's tension N: D_b = N l_s/EA out along τ. The
        // newest element, of compliance l − l_s now, then carries N too:
        // no tension step at either, and the elastic energy is continuous
        // (docs/deployment.md, "Births without a transient").
        let tension = model.exit_state(q).map_or(0.0, |x| x.tension);
        let ea = self.system.tethers[self.deployer.tether].ea;
        // A compressed exit (a bilateral tether) cannot be matched: a node
        // at E cannot push. The newest element then holds ½N² l l_s/(EA(l −
        // l_s)) more, booked with the event.
        let kick = Kick {
            u: self.payout(st.piece, t, y),
            tau: None,
            tension,
            offset: tension.max(0.0) * self.deployer.exit_softening / ea,
            rest_shift: self.deployer.element_length,
        };
        if self.at_body() {
            return self.body_birth(model, st, t, y, &kick);
        }
        self.point_birth(model, st, t, y, &kick)
    }

    /// A birth at an anchor or a node by `kick`.
    fn point_birth(
        &self,
        model: &dyn Model,
        st: &mut DeployState,
        t: f64,
        y: &[f64],
        kick: &Kick,
    ) -> Result<Vec<f64>, DeployStop> {
        let dim = self.system.dimensions;
        let (q, v, tail) = self.parts(y);
        let nq = q.len();
        let n = self.nodes(nq);
        if n + 1 > self.deployer.capacity {
            return Err(DeployStop::Exhausted { node: n + 1 });
        }
        let e = self.exit_position(q);
        let tau: Vec<f64> = match kick.tau {
            Some(tau) => tau[..dim].to_vec(),
            None => {
                let a = self.exit_node_position(q, n);
                let d: Vec<f64> = (0..dim).map(|i| a[i] - e[i]).collect();
                let len = d.iter().map(|x| x * x).sum::<f64>().sqrt();
                // Along the exit element; a tether folded onto its exit has
                // no direction, and the node is then released at rest.
                if len > 0.0 {
                    d.iter().map(|x| x / len).collect()
                } else {
                    vec![0.0; dim]
                }
            }
        };
        let (u, tension, d_b) = (kick.u, kick.tension, kick.offset);
        let before = model.energy(q, v).total();
        let m = self.deployer.node_mass;
        // At a node, the two share the move so that their centre of mass
        // stays: the node goes M/(m + M) of it, the deployer back m/(m + M).
        let (to_node, to_deployer) = match self.deployer_mass(n + 1) {
            Some(big) => (big / (m + big), m / (m + big)),
            None => (1.0, 0.0),
        };
        let cut = self.deployer.first_dof + n * dim;
        let mut out = Vec::with_capacity(y.len() + 2 * dim);
        out.extend_from_slice(&q[..cut]);
        if let Some(ed) = self.deployer.exit_dof {
            for i in 0..dim {
                out[ed + i] -= to_deployer * d_b * tau[i];
            }
        }
        out.extend((0..dim).map(|i| e[i] + to_node * d_b * tau[i]));
        out.push(q[nq - 2] - kick.rest_shift);
        out.push(q[nq - 1]);
        // The node leaves E at u τ relative to the deployer: the impulse
        // pair J = u τ/(1/m + 1/M) at E, M the deployer's mass after the
        // birth (an anchor's infinite: J = m u τ).
        let ve = self.exit_velocity(v);
        let start = out.len();
        out.extend_from_slice(v);
        if let Some(ed) = self.deployer.exit_dof {
            for i in 0..dim {
                out[start + ed + i] -= to_deployer * u * tau[i];
            }
        }
        out.extend((0..dim).map(|i| ve[i] + to_node * u * tau[i]));
        let (q2, v2) = out.split_at(nq + dim);
        let mut after = model.energy(q2, v2).total();
        // A mechanism's u goes on: the event moves no rest length. A reel's
        // inertia loses the node's mass (its ½ m u² is the node's now).
        out.extend_from_slice(tail);
        after += self.kinetic(model, &out) - self.kinetic(model, y);
        st.event_energy += after - before;
        st.births += 1;
        // The deployer pushes the node out: it receives −J at E.
        let push: Vec<f64> = tau.iter().map(|x| -m * to_node * u * x).collect();
        st.events.push(DeployEvent {
            t,
            node: n + 1,
            birth: true,
            tension,
            energy: after - before,
            momentum: vec3(&push, 1.0),
            angular_momentum: moment(1.0, &e, &push),
        });
        Ok(out)
    }

    /// A capture at `t` (`l₁` has fallen to 0): node `n` is absorbed where it
    /// is (the anchor takes its momentum), element `(n−1)–n` becomes the
    /// exit element with `l₁ + l`. Returns the new state.
    pub fn capture(
        &self,
        model: &dyn Model,
        st: &mut DeployState,
        t: f64,
        y: &[f64],
    ) -> Result<Vec<f64>, DeployStop> {
        if self.at_body() {
            return self.body_capture(model, st, t, y);
        }
        let dim = self.system.dimensions;
        let (q, v, tail) = self.parts(y);
        let (nq, nv) = (q.len(), v.len());
        let n = self.nodes(nq);
        if n == 0 {
            return Err(DeployStop::FullyRetrieved);
        }
        let before = model.energy(q, v).total();
        let tension = model.exit_state(q).map_or(0.0, |x| x.tension);
        let cut = self.deployer.first_dof + (n - 1) * dim;
        let mut out = Vec::with_capacity(y.len());
        out.extend_from_slice(&q[..cut]);
        out.push(q[nq - 2] + self.deployer.element_length);
        out.push(q[nq - 1]);
        out.extend_from_slice(&v[..nv - dim]);
        let m = self.deployer.node_mass;
        let (r, vn) = (&q[cut..cut + dim], &v[cut..cut + dim]);
        let (momentum, angular_momentum) = match (self.deployer.exit_dof, self.deployer_mass(n)) {
            // A point-mass deployer takes the node in at their centre of
            // mass, so linear momentum and the centre of mass are kept.
            (Some(ed), Some(big)) => {
                let (re, ve) = (self.exit_position(q), self.exit_velocity(v));
                let w = m / (m + big);
                let (dr, dv): (Vec<f64>, Vec<f64>) =
                    (0..dim).map(|i| (r[i] - re[i], vn[i] - ve[i])).unzip();
                for i in 0..dim {
                    out[ed + i] = re[i] + w * dr[i];
                    out[nq - dim + ed + i] = ve[i] + w * dv[i];
                }
                let gain: Vec<f64> = dv.iter().map(|x| big * w * x).collect();
                (vec3(&gain, 1.0), moment(big * w, &dr, &dv))
            }
            _ => (vec3(vn, m), moment(m, r, vn)),
        };
        let (q2, v2) = out.split_at(nq - dim);
        let mut after = model.energy(q2, v2).total();
        out.extend_from_slice(tail);
        after += self.kinetic(model, &out) - self.kinetic(model, y);
        st.event_energy += after - before;
        st.captures += 1;
        st.events.push(DeployEvent {
            t,
            node: n,
            birth: false,
            tension,
            energy: after - before,
            momentum,
            angular_momentum,
        });
        Ok(out)
    }
}

/// A deploying body (`docs/deployment.md`, "A deployer at a body"): its
/// events and exit dashpot act on the rigid composite of the body and its
/// store ([`Composite`]).
impl DeployDriver<'_> {
    fn v3(x: &[f64], at: usize) -> V3 {
        [x[at], x[at + 1], x[at + 2]]
    }

    /// The exit element's node, its dof and mass: the newest material
    /// node, or the far end.
    fn exit_node_dof(&self, n: usize) -> (usize, f64) {
        if n > 0 {
            (
                self.deployer.first_dof + (n - 1) * self.system.dimensions,
                self.deployer.node_mass,
            )
        } else {
            let far = &self.system.points[self.deployer.far];
            (far.dof_offset, far.mass)
        }
    }

    /// The exit dashpot of a deploying body: `k (x_n − x_E)` on the node,
    /// its reaction at `E` on the composite, which moves every node's
    /// relative acceleration with it.
    fn body_damper(
        &self,
        model: &dyn Model,
        q: &[f64],
        v: &[f64],
        l1_rate: f64,
        exit: &crate::model::ExitState,
        acc: &mut [f64],
    ) -> (f64, f64) {
        let c = self.deployer.exit_damping;
        let n = exit.node;
        let Some(s) = model.body_state(q, v) else {
            return (0.0, 0.0);
        };
        let comp = Composite::of(self.system, n, &s);
        let (a, m) = self.exit_node_dof(n);
        let (ra, va) = (Self::v3(q, a), Self::v3(v, a));
        let e = comp.exit_frame();
        let rel = comp.to_inertial(sub(ra, e));
        // V_n − V_E, inertial.
        let w = add(
            comp.relative_velocity(ra, va),
            cross(comp.omega_inertial(), rel),
        );
        let d_len = exit.length;
        let rate = dot(rel, w) / d_len;
        let k = -c * (rate - l1_rate) / d_len;
        let f = scale(k, rel);
        let ff = comp.to_frame(f);
        for i in 0..3 {
            acc[a + i] += ff[i] / m;
        }
        let db = self.deployer.first_dof + 3 * n;
        let (dvg, dw) = comp.impulse(scale(-1.0, f), comp.relative_to_com(comp.exit_body));
        comp.rigid_change(q, acc, db, dvg, dw);
        (k * rate * d_len, -k * d_len)
    }

    /// A birth at a body: node `n + 1` leaves `E` at `u τ` relative to it,
    /// by the impulse pair `J = K⁻¹ u τ` (`K` the composite's collision
    /// matrix at `E`, the store already without the node); it is placed
    /// `N l_s/EA` out along `τ` and the body moved back so that the pair's
    /// centre of mass stays, and the angular momentum that move carries,
    /// `m δ × (ω × r_E)`, is given back to the body as a couple.
    fn body_birth(
        &self,
        model: &dyn Model,
        st: &mut DeployState,
        t: f64,
        y: &[f64],
        kick: &Kick,
    ) -> Result<Vec<f64>, DeployStop> {
        let (q, v, tail) = self.parts(y);
        let nq = q.len();
        let n = self.nodes(nq);
        if n + 1 > self.deployer.capacity {
            return Err(DeployStop::Exhausted { node: n + 1 });
        }
        let s = model.body_state(q, v).expect("a deploying body");
        let mut comp = Composite::of(self.system, n + 1, &s);
        let (a, _) = self.exit_node_dof(n);
        let e = comp.exit_frame();
        let tau = kick.tau.unwrap_or_else(|| {
            let chord = comp.to_inertial(sub(Self::v3(q, a), e));
            let len = dot(chord, chord).sqrt();
            if len > 0.0 {
                scale(1.0 / len, chord)
            } else {
                [0.0; 3]
            }
        });
        let (u, tension, d_b) = (kick.u, kick.tension, kick.offset);
        let before = model.energy(q, v).total();
        let m = self.deployer.node_mass;
        let big = comp.mass;
        let (to_node, to_deployer) = (big / (m + big), m / (m + big));
        let r = comp.relative_to_com(comp.exit_body);
        let j = solve(&comp.collision(m, r), scale(u, tau));
        // The node inserted after node n, before the body's unknowns.
        let cut = self.deployer.first_dof + 3 * n;
        let delta_n = scale(to_node * d_b, tau);
        let node = add(e, comp.to_frame(delta_n));
        // Its velocity relative to the body point it is at, V_E + J/m less
        // that point's: J/m − ω × δ.
        let w = sub(scale(1.0 / m, j), cross(comp.omega_inertial(), delta_n));
        let rates = comp.rates_for(node, w);
        let mut out_q = Vec::with_capacity(nq + 3);
        out_q.extend_from_slice(&q[..cut]);
        out_q.extend_from_slice(&node);
        out_q.extend_from_slice(&q[cut..]);
        let l1 = out_q.len() - 2;
        out_q[l1] -= kick.rest_shift;
        let mut out_v = Vec::with_capacity(v.len() + 3);
        out_v.extend_from_slice(&v[..cut]);
        out_v.extend_from_slice(&rates);
        out_v.extend_from_slice(&v[cut..]);
        let db = cut + 3;
        let (dvg, dw) = comp.impulse(scale(-1.0, j), r);
        comp.rigid_change(&out_q, &mut out_v, db, dvg, dw);
        comp.turn(dw);
        comp.shift(&mut out_q, &mut out_v, db, scale(-to_deployer * d_b, tau));
        let dl = scale(m, cross(delta_n, cross(comp.omega_inertial(), r)));
        let dw = comp.couple(scale(-1.0, dl));
        comp.rigid_change(&out_q, &mut out_v, db, [0.0; 3], dw);
        self.reel_exchange(&comp, &out_q, &mut out_v, db, u, 1.0);
        let mut after = model.energy(&out_q, &out_v).total();
        let mut out = out_q;
        out.extend_from_slice(&out_v);
        out.extend_from_slice(tail);
        // A mechanism's ½ m₃ u² (a reel's loses the node, and its spin
        // term turns with the body).
        after += self.kinetic(model, &out) - self.kinetic(model, y);
        st.event_energy += after - before;
        st.births += 1;
        let push = scale(-1.0, j);
        let x_e = add(s.position, comp.to_inertial(e));
        st.events.push(DeployEvent {
            t,
            node: n + 1,
            birth: true,
            tension,
            energy: after - before,
            momentum: push,
            angular_momentum: cross(x_e, push),
        });
        Ok(out)
    }

    /// A capture at a body: node `n` hits the body where it is, perfectly
    /// inelastically (the impulse `K⁻¹ Δv` at its place, `Δv` its velocity
    /// relative to the body point there), and its mass joins the store at
    /// `E`, the body moved so that their centre of mass stays; the linear
    /// and angular momentum that move carries are given back to the body.
    fn body_capture(
        &self,
        model: &dyn Model,
        st: &mut DeployState,
        t: f64,
        y: &[f64],
    ) -> Result<Vec<f64>, DeployStop> {
        let (q, v, tail) = self.parts(y);
        let nq = q.len();
        let n = self.nodes(nq);
        if n == 0 {
            return Err(DeployStop::FullyRetrieved);
        }
        let s = model.body_state(q, v).expect("a deploying body");
        let mut comp = Composite::of(self.system, n, &s);
        let before = model.energy(q, v).total();
        let tension = model.exit_state(q).map_or(0.0, |x| x.tension);
        let m = self.deployer.node_mass;
        let cut = self.deployer.first_dof + 3 * (n - 1);
        let (rn, vn) = (Self::v3(q, cut), Self::v3(v, cut));
        let e = comp.exit_frame();
        let r_c = comp.relative_to_com(comp.node_body(rn));
        let j = solve(&comp.collision(m, r_c), comp.relative_velocity(rn, vn));
        let mut out_q = Vec::with_capacity(nq - 3);
        out_q.extend_from_slice(&q[..cut]);
        out_q.extend_from_slice(&q[cut + 3..]);
        let l1 = out_q.len() - 2;
        out_q[l1] += self.deployer.element_length;
        let mut out_v = Vec::with_capacity(v.len() - 3);
        out_v.extend_from_slice(&v[..cut]);
        out_v.extend_from_slice(&v[cut + 3..]);
        let db = cut;
        let (dvg, dw) = comp.impulse(j, r_c);
        comp.rigid_change(&out_q, &mut out_v, db, dvg, dw);
        comp.turn(dw);
        // The node, now moving with the body at X_n, joins the store at E.
        let mut merged = Composite::of(self.system, n - 1, &s);
        merged.omega = comp.omega;
        let (big, total) = (comp.mass, merged.mass);
        let ne = comp.to_inertial(sub(rn, e)); // X_n − X_E
        merged.shift(&mut out_q, &mut out_v, db, scale(m / total, ne));
        let delta_n = scale(-big / total, ne);
        let om = comp.omega_inertial();
        let dp = scale(m, cross(om, scale(-1.0, ne)));
        let r_e = comp.relative_to_com(comp.exit_body);
        let dl = add(
            scale(m, cross(delta_n, cross(om, r_e))),
            cross(scale(big / total, r_c), dp),
        );
        merged.rigid_change(
            &out_q,
            &mut out_v,
            db,
            scale(-1.0 / total, dp),
            merged.couple(scale(-1.0, dl)),
        );
        let u = self.payout(st.piece, t, y);
        self.reel_exchange(&merged, &out_q, &mut out_v, db, u, -1.0);
        let mut after = model.energy(&out_q, &out_v).total();
        let mut out = out_q;
        out.extend_from_slice(&out_v);
        out.extend_from_slice(tail);
        after += self.kinetic(model, &out) - self.kinetic(model, y);
        st.event_energy += after - before;
        st.captures += 1;
        let x_n = add(s.position, comp.to_inertial(rn));
        st.events.push(DeployEvent {
            t,
            node: n,
            birth: false,
            tension,
            energy: after - before,
            momentum: j,
            angular_momentum: cross(x_n, j),
        });
        Ok(out)
    }
}

impl DeployDriver<'_> {
    /// The exit element's state for the outputs with a brake: the stretch
    /// between the newest node and `E` at the brake's tension.
    pub fn brake_element_state(
        &self,
        model: &dyn Model,
        q: &[f64],
        v: &[f64],
    ) -> Option<crate::model::ElementState> {
        let b = self.boundary(model, q, v)?;
        Some(crate::model::ElementState {
            tension: b.tension,
            length: b.length,
            strain: b.tension / self.system.tethers[self.deployer.tether].ea,
        })
    }

    /// A birth under a brake (its [`Boundary`]'s `l₁` has reached `l`):
    /// node `n + 1` is created at `E`, leaving it at `u τ` (by the impulse
    /// pair with a deployer at a node or a body, as any birth there), and
    /// the stretch that was the boundary becomes the ordinary element
    /// `n–(n+1)` of rest length `l` and length `D = l (1 + N/EA)`: it
    /// carries the tension `N` the boundary did, so neither node's force
    /// jumps. The event's energy is the node's `½ m u² + m φ(E)` (at an
    /// anchor) and the element's `½ N² l/EA`. Returns the new state.
    pub fn brake_birth(
        &self,
        model: &dyn Model,
        st: &mut DeployState,
        t: f64,
        y: &[f64],
    ) -> Result<Vec<f64>, DeployStop> {
        let (q, v, _) = self.parts(y);
        let b = self.boundary(model, q, v).expect("a brake");
        // l₁'s slot is not the brake's (its l₁ follows from the state).
        let kick = Kick {
            u: b.rate,
            tau: Some(b.tau),
            tension: b.tension,
            offset: 0.0,
            rest_shift: 0.0,
        };
        if self.at_body() {
            return self.body_birth(model, st, t, y, &kick);
        }
        self.point_birth(model, st, t, y, &kick)
    }

    /// Why a brake's run must stop at the state `y`, if it must: the
    /// tether moving back into the brake.
    pub fn brake_stop(&self, model: &dyn Model, y: &[f64]) -> Option<DeployStop> {
        let (q, v, _) = self.parts(y);
        let b = self.boundary(model, q, v)?;
        let p = if b.node > 0 {
            self.deployer.first_point + b.node - 1
        } else {
            self.deployer.far
        };
        Some(DeployStop::BrakeWouldPush {
            node: self.system.points[p].name.clone(),
            rate: b.rate,
        })
    }
}

/// The deployer's part of a run's record.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DeployReport {
    pub births: u64,
    pub captures: u64,
    pub events: Vec<DeployEvent>,
    /// At the end of the run.
    pub nodes: usize,
    pub deployed_length: f64,
    pub work: f64,
    pub event_energy: f64,
}

/// A deploying model seen with `q` of [`Model::n_dof`] entries: the exit
/// element's `l₁` and `W_dep` appended to every call from `tail`. The
/// static solver works on the dofs alone.
pub(crate) struct WithExit<'a> {
    pub model: &'a dyn Model,
    pub tail: [f64; 2],
}

impl WithExit<'_> {
    fn full(&self, q: &[f64]) -> Vec<f64> {
        let mut x = Vec::with_capacity(q.len() + 2);
        x.extend_from_slice(q);
        x.extend_from_slice(&self.tail);
        x
    }
}

impl Model for WithExit<'_> {
    fn name(&self) -> &str {
        self.model.name()
    }
    fn spec_hash(&self) -> &str {
        self.model.spec_hash()
    }
    fn dimensions(&self) -> usize {
        self.model.dimensions()
    }
    fn n_dof(&self) -> usize {
        self.model.n_dof()
    }
    fn n_points(&self) -> usize {
        self.model.n_points()
    }
    fn n_elements(&self) -> usize {
        self.model.n_elements()
    }
    fn n_events(&self) -> usize {
        self.model.n_events()
    }
    fn forces(&self, q: &[f64], f: &mut [f64]) {
        self.model.forces(&self.full(q), f)
    }
    fn accelerations(&self, q: &[f64], v: &[f64], a: &mut [f64]) {
        self.model.accelerations(&self.full(q), v, a)
    }
    fn jacobian(&self, q: &[f64], jac: &mut crate::model::Triplets) {
        self.model.jacobian(&self.full(q), jac)
    }
    fn mass_matrix(&self, q: &[f64], m: &mut crate::model::Triplets) {
        self.model.mass_matrix(&self.full(q), m)
    }
    fn energy(&self, q: &[f64], v: &[f64]) -> crate::model::Energy {
        self.model.energy(&self.full(q), v)
    }
    fn element_states(&self, q: &[f64], out: &mut [crate::model::ElementState]) {
        self.model.element_states(&self.full(q), out)
    }
    fn events(&self, q: &[f64], g: &mut [f64]) {
        self.model.events(&self.full(q), g)
    }
    fn event_element(&self, k: usize) -> usize {
        self.model.event_element(k)
    }
    fn positions(&self, q: &[f64], out: &mut [f64]) {
        self.model.positions(&self.full(q), out)
    }
    fn velocities(&self, q: &[f64], v: &[f64], out: &mut [f64]) {
        self.model.velocities(&self.full(q), v, out)
    }
}
