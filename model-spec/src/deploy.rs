//! Deployers: the exit of a tether paid out or reeled in during a run, and
//! the kinematic programme `s(t)` of its deployed length (`docs/deployment.md`).
//!
//! The programme is part of a spec's meaning: validation evaluates it (a
//! programme must not ask for more tether than is stored) and the runtime
//! drives the exit element with it, so its evaluation lives here, once.

/// What the deployer does at the exit point `E`.
#[derive(Debug, Clone, PartialEq)]
pub struct Deployer {
    /// Index into [`crate::System::tethers`].
    pub tether: usize,
    /// Point index of the exit point `E`: an anchor, or a free node (a
    /// spacecraft as a point mass, whose mass then includes the store).
    pub exit: usize,
    /// Dof offset of `E` when it is a node (`None` at an anchor).
    pub exit_dof: Option<usize>,
    /// Point index of the tether's far end `F`.
    pub far: usize,
    /// Nominal element length `l` (m): a node is born every `l` of payout.
    pub element_length: f64,
    /// `l_s`: the exit element's stiffness is `EA/p(l₁)`, `p` the cubic
    /// from `p(0) = l_s` to `p(l) = l` (`docs/deployment.md`).
    pub exit_softening: f64,
    /// `c` (N·s/m) of the exit element's dashpot `c (Ḋ − l̇₁)`.
    pub exit_damping: f64,
    /// Unstretched length deployed at `t = 0` (m).
    pub initial_length: f64,
    /// The tether's whole unstretched length, deployed and stored (m).
    pub total_length: f64,
    pub exit_kind: ExitKind,
    pub law: DeployerLaw,
    /// Most material nodes the tether can have (`⌊L_tot/l⌋`, not counting
    /// the far end).
    pub capacity: usize,
    /// Material nodes deployed at `t = 0`.
    pub initial_nodes: usize,
    /// Point index of material node 1; node `k` is point `first_point + k − 1`.
    pub first_point: usize,
    /// Dof offset (in `q` and `v`) of node 1; node `k` at `first_dof + (k−1)·d`.
    pub first_dof: usize,
    /// Element index of `F–1`; element `(k−1)–k` is `first_element + k − 1`.
    pub first_element: usize,
    /// Element index of the exit element `n–E`.
    pub exit_element: usize,
    /// Mass of a material node, `μ l` (kg).
    pub node_mass: f64,
    /// Entries of `q` and of `v` after the deployed nodes and before `l₁`,
    /// `W_dep`: a deploying body's coordinates (`R₀`, attitude) and its six
    /// velocities, which follow the nodes; `(0, 0)` without a body.
    pub body_after: (usize, usize),
}

impl Deployer {
    /// The stored tether's mass with `n` material nodes deployed,
    /// `μ (L_tot − (n + ½) l)`: the tether's mass not in nodes (the far end
    /// holds `μ l/2`). It sits at `E`; validation keeps it `≥ 0`.
    pub fn store_mass(&self, n: usize) -> f64 {
        let mu = self.node_mass / self.element_length;
        mu * (self.total_length - (n as f64 + 0.5) * self.element_length)
    }

    /// Material nodes deployed in a state whose `q` has `nq` entries.
    pub fn nodes_in(&self, nq: usize, dimensions: usize) -> usize {
        (nq - self.first_dof - 2 - self.body_after.0) / dimensions
    }

    /// Exit element rest length at `t = 0`: `s₀ − n₀ l`.
    pub fn initial_exit_length(&self) -> f64 {
        self.initial_length - self.initial_nodes as f64 * self.element_length
    }
}

/// How the tether leaves the deployer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ExitKind {
    /// A stationary spool: the material is at rest inside and leaves at the
    /// payout rate (a velocity jump at `E`).
    Spool,
    /// A rotating reel (a mechanism law): the stored tether turns with it
    /// at the payout rate, so the mechanism's inertia is `I_r/r_r²` plus
    /// the store's mass, and nothing jumps at `E` (`docs/deployment.md`,
    /// "The rotating reel").
    Reel {
        /// `I_r` (kg m²).
        inertia: f64,
        /// `r_r` (m).
        radius: f64,
        /// At a body: the reel's axis `â` (unit, body axes), about which
        /// the payout turns it positively; its spin `m₃ r_r u â` is part
        /// of the body's angular momentum.
        axis: Option<[f64; 3]>,
    },
}

/// What moves the exit.
#[derive(Debug, Clone, PartialEq)]
pub enum DeployerLaw {
    /// `s(t)` prescribed.
    Kinematic(Programme),
    /// The tether's tension at the exit is `T₀ + k u²` (`u` the payout rate):
    /// a force boundary on the newest node, the payout following from the
    /// motion (`docs/deployment.md`). The mechanism's own force is
    /// `T₀ + (k − μ) u²` (`μ u²` of the tension brings the stored material
    /// from rest to `u`), so a brake that never pushes has `T₀ ≥ 0` and
    /// `k ≥ μ`.
    Brake {
        /// `T₀` (N).
        force: f64,
        /// `k` (kg/m).
        coefficient: f64,
    },
    /// A mechanism with inertia: `m₃ u̇ = N_exit − F_c`, `u = ṡ = l̇₁` a
    /// state, and the feedback force around the nominal programme
    /// `s_p(t)`: `F_c = F_n + K_L (s − s_p) + K_V (u − ṡ_p)`
    /// (`docs/deployment.md`). `N_exit` is the exit element's pull on its
    /// rest length, `−∂U/∂l₁` plus its dashpot.
    Mechanism(Mechanism),
}

/// The mechanism law's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct Mechanism {
    /// The nominal programme `s_p(t)`, `ṡ_p(t)`.
    pub programme: Programme,
    /// `m₃` (kg): the mechanism's equivalent mass (a reel's `I/r²`).
    pub inertia: f64,
    /// `F_n`: a constant, or from the programme's nominal tension.
    pub nominal: NominalForce,
    /// `K_L` (N/m).
    pub position_gain: f64,
    /// `K_V` (N·s/m).
    pub rate_gain: f64,
    /// A brake that cannot push: the applied force is `max(F_c, 0)` while
    /// the tether pays out, and at `u = 0` it holds the tether as long as
    /// the exit's pull is at most that (`docs/deployment.md`).
    pub brake_only: bool,
}

/// `F_n` of the feedback law.
#[derive(Debug, Clone, PartialEq)]
pub enum NominalForce {
    /// `F_n` (N), whatever the programme.
    Constant(f64),
    /// `F_n = N_p(s_p, ṡ_p, s̈_p) − m₃ s̈_p`: the exit tension the nominal
    /// programme needs, less what the mechanism's own inertia takes to
    /// follow it, so that `F_c = F_n` keeps a load on the programme.
    Tension(NominalTension),
}

/// The exit tension `N_p` that moves an end mass `m` on a straight tether
/// (`μ` per length) along the programme: the far end and the deployed
/// tether all slide out at `ṡ_p` (`docs/deployment.md`, "The nominal
/// tension").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalTension {
    /// `m` (kg).
    pub end_mass: f64,
    /// `μ` (kg/m): the tether's.
    pub mass_per_length: f64,
    pub field: NominalField,
}

/// What pulls the end mass away from the exit in [`NominalTension`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NominalField {
    /// Nothing: `N_p = −(m + μ s) s̈`.
    Free,
    /// Uniform gravity `g` along the tether: `N_p = (m + μ s)(g − s̈)`.
    Gravity(f64),
    /// A circular orbit at rate `Ω`, the tether at the steady angle of
    /// `c = ṡ/s` (`sin 2φ = 4c/(3Ω)`, 45° beyond `c = 3Ω/4`):
    /// `N_p = 3Ω² cos²φ (m s + μ s²/2) − (m + μ s) s̈`.
    Orbit(f64),
}

impl NominalTension {
    /// `N_p` at deployed length `s`, rate `u` and acceleration `a`.
    pub fn tension(&self, s: f64, u: f64, a: f64) -> f64 {
        let (m, mu) = (self.end_mass, self.mass_per_length);
        let inertia = (m + mu * s) * a;
        match self.field {
            NominalField::Free => -inertia,
            NominalField::Gravity(g) => (m + mu * s) * g - inertia,
            NominalField::Orbit(w) => {
                let x = if s > 0.0 {
                    (4.0 * u / (3.0 * w * s)).abs()
                } else {
                    1.0
                };
                let cos2 = (1.0 - x.min(1.0).powi(2)).sqrt();
                let cos_sq = 0.5 * (1.0 + cos2);
                3.0 * w * w * cos_sq * (m * s + 0.5 * mu * s * s) - inertia
            }
        }
    }
}

impl Mechanism {
    /// `F_c` at `t` by programme piece `piece` (as [`Programme::rate_in`]),
    /// deployed length `s` and payout rate `u`: the feedback law's, before
    /// a brake-only mechanism's clamp. `m3` is the mechanism's inertia now
    /// (a reel's includes the tether wound on it).
    pub fn control_force(&self, piece: Option<usize>, t: f64, s: f64, u: f64, m3: f64) -> f64 {
        let p = &self.programme;
        let (sp, up) = (p.length_in(piece, t), p.rate_in(piece, t));
        self.nominal_force(piece, t, m3) + self.position_gain * (s - sp) + self.rate_gain * (u - up)
    }

    /// `F_n` at `t` by programme piece `piece`, with the mechanism's
    /// inertia `m3` now: `N_p − m3 s̈_p` for a nominal tension.
    pub fn nominal_force(&self, piece: Option<usize>, t: f64, m3: f64) -> f64 {
        match &self.nominal {
            NominalForce::Constant(f) => *f,
            NominalForce::Tension(n) => {
                let p = &self.programme;
                let a = p.acceleration_in(piece, t);
                n.tension(p.length_in(piece, t), p.rate_in(piece, t), a) - m3 * a
            }
        }
    }

    /// The force the mechanism applies for the feedback's `F_c`: `F_c`, or
    /// `max(F_c, 0)` for a brake.
    pub fn applied(&self, fc: f64) -> f64 {
        if self.brake_only {
            fc.max(0.0)
        } else {
            fc
        }
    }
}

impl DeployerLaw {
    /// The programme of a kinematic law, or a mechanism's nominal one.
    pub fn programme(&self) -> Option<&Programme> {
        match self {
            DeployerLaw::Kinematic(p) => Some(p),
            DeployerLaw::Mechanism(m) => Some(&m.programme),
            DeployerLaw::Brake { .. } => None,
        }
    }

    /// The mechanism law, if it is one.
    pub fn mechanism(&self) -> Option<&Mechanism> {
        match self {
            DeployerLaw::Mechanism(m) => Some(m),
            _ => None,
        }
    }
}

/// One piece of a programme, from the previous piece's end (or `t = 0`).
#[derive(Debug, Clone, PartialEq)]
pub enum Piece {
    /// `ṡ = rate` until `until`.
    Rate { until: f64, rate: f64 },
    /// `ṡ = c s`, i.e. `s = s_a e^{c (t − t_a)}`, until `until`.
    Exponential { until: f64, coefficient: f64 },
    /// `s(t)` through the points `(t_i, s_i)` by monotone cubic Hermite
    /// interpolation (Fritsch–Carlson slopes: `C¹`, no overshoot between
    /// points); it ends at its last time.
    Table {
        times: Vec<f64>,
        lengths: Vec<f64>,
        /// `ṡ` at each point.
        slopes: Vec<f64>,
    },
}

impl Piece {
    /// The time the piece ends.
    pub fn until(&self) -> f64 {
        match self {
            Piece::Rate { until, .. } | Piece::Exponential { until, .. } => *until,
            Piece::Table { times, .. } => *times.last().unwrap_or(&0.0),
        }
    }
}

/// A deployed length `s(t)`: pieces one after another from `s(0)`, then a
/// hold at the last length.
#[derive(Debug, Clone, PartialEq)]
pub struct Programme {
    pub pieces: Vec<Piece>,
    /// `(t_a, s_a)` where each piece starts.
    starts: Vec<(f64, f64)>,
    /// `(t, s)` at the end of the last piece.
    end: (f64, f64),
}

impl Programme {
    /// The programme from `s(0) = initial_length`. Tables must start at
    /// their piece's start time and length (validation checks it).
    pub fn new(initial_length: f64, pieces: Vec<Piece>) -> Self {
        let mut starts = Vec::with_capacity(pieces.len());
        let (mut t, mut s) = (0.0, initial_length);
        for p in &pieces {
            starts.push((t, s));
            s = piece_length(p, (t, s), p.until());
            t = p.until();
        }
        Programme {
            pieces,
            starts,
            end: (t, s),
        }
    }

    /// Times at which `ṡ` or `s̈` may jump: piece ends and table points
    /// (the integrator stops there rather than step across).
    pub fn breakpoints(&self) -> Vec<f64> {
        let mut b = Vec::new();
        for p in &self.pieces {
            if let Piece::Table { times, .. } = p {
                b.extend_from_slice(times);
            }
            b.push(p.until());
        }
        b.dedup();
        b.retain(|&t| t > 0.0);
        b
    }

    /// The piece in force at `t` (pieces hold on `[t_a, until)`), or `None`
    /// after the last one.
    pub fn piece_at(&self, t: f64) -> Option<usize> {
        self.pieces.iter().position(|p| t < p.until())
    }

    /// `ṡ(t)` by piece `piece`'s formula whatever `t` (`None`: the hold
    /// after the last piece). An integrator step stays inside one piece,
    /// and its stages must not switch formula at the piece's end.
    pub fn rate_in(&self, piece: Option<usize>, t: f64) -> f64 {
        match piece {
            Some(i) => piece_rate(&self.pieces[i], self.starts[i], t),
            None => 0.0,
        }
    }

    /// `s̈(t)` by piece `piece`'s formula (as [`Programme::rate_in`]).
    pub fn acceleration_in(&self, piece: Option<usize>, t: f64) -> f64 {
        match piece {
            Some(i) => piece_acceleration(&self.pieces[i], self.starts[i], t),
            None => 0.0,
        }
    }

    /// `s(t)` by piece `piece`'s formula (as [`Programme::rate_in`]).
    pub fn length_in(&self, piece: Option<usize>, t: f64) -> f64 {
        match piece {
            Some(i) => piece_length(&self.pieces[i], self.starts[i], t),
            None => self.end.1,
        }
    }

    /// `s(t)`.
    pub fn length(&self, t: f64) -> f64 {
        match self.piece_at(t) {
            Some(i) => piece_length(&self.pieces[i], self.starts[i], t),
            None => self.end.1,
        }
    }

    /// `ṡ(t)` (from the right at a breakpoint).
    pub fn rate(&self, t: f64) -> f64 {
        match self.piece_at(t) {
            Some(i) => piece_rate(&self.pieces[i], self.starts[i], t),
            None => 0.0,
        }
    }

    /// Smallest and largest `s` on `[0, t_end]`, with the times they are
    /// reached. Every piece is monotone between breakpoints, so the extremes
    /// are at breakpoints or at `t_end`.
    pub fn extremes(&self, t_end: f64) -> ((f64, f64), (f64, f64)) {
        let mut times = vec![0.0];
        times.extend(self.breakpoints().into_iter().filter(|&t| t < t_end));
        times.push(t_end);
        let mut lo = (0.0, self.length(0.0));
        let mut hi = lo;
        // Pieces join continuously, so the value at a breakpoint is the one
        // the piece ending there reaches.
        for &t in &times {
            let s = self.length(t);
            if s < lo.1 {
                lo = (t, s);
            }
            if s > hi.1 {
                hi = (t, s);
            }
        }
        (lo, hi)
    }
}

/// `s(t)` by piece `p` started at `(t_a, s_a)`.
pub(crate) fn piece_length(p: &Piece, (ta, sa): (f64, f64), t: f64) -> f64 {
    match p {
        Piece::Rate { rate, .. } => sa + rate * (t - ta),
        Piece::Exponential { coefficient, .. } => sa * (coefficient * (t - ta)).exp(),
        Piece::Table {
            times,
            lengths,
            slopes,
        } => hermite(times, lengths, slopes, t).0,
    }
}

fn piece_rate(p: &Piece, (ta, sa): (f64, f64), t: f64) -> f64 {
    match p {
        Piece::Rate { rate, .. } => *rate,
        Piece::Exponential { coefficient, .. } => coefficient * sa * (coefficient * (t - ta)).exp(),
        Piece::Table {
            times,
            lengths,
            slopes,
        } => hermite(times, lengths, slopes, t).1,
    }
}

fn piece_acceleration(p: &Piece, (ta, sa): (f64, f64), t: f64) -> f64 {
    match p {
        Piece::Rate { .. } => 0.0,
        Piece::Exponential { coefficient, .. } => {
            coefficient * coefficient * sa * (coefficient * (t - ta)).exp()
        }
        Piece::Table {
            times,
            lengths,
            slopes,
        } => hermite_second(times, lengths, slopes, t),
    }
}

/// Second derivative of the cubic Hermite interpolant at `t` (0 outside the
/// table's range; it jumps at the points, which are breakpoints).
fn hermite_second(x: &[f64], y: &[f64], d: &[f64], t: f64) -> f64 {
    let n = x.len();
    if n == 1 || t < x[0] || t >= x[n - 1] {
        return 0.0;
    }
    let i = x.partition_point(|&xi| xi <= t) - 1;
    let h = x[i + 1] - x[i];
    let s = (t - x[i]) / h;
    ((12.0 * s - 6.0) * (y[i] - y[i + 1]) / h + (6.0 * s - 4.0) * d[i] + (6.0 * s - 2.0) * d[i + 1])
        / h
}

/// Value and derivative of the cubic Hermite interpolant at `t` (clamped
/// to the table's range).
fn hermite(x: &[f64], y: &[f64], d: &[f64], t: f64) -> (f64, f64) {
    let n = x.len();
    if n == 1 || t <= x[0] {
        return (y[0], if n == 1 { 0.0 } else { d[0] });
    }
    if t >= x[n - 1] {
        return (y[n - 1], d[n - 1]);
    }
    // The interval [x_i, x_{i+1}] holding t.
    let i = x.partition_point(|&xi| xi <= t) - 1;
    let h = x[i + 1] - x[i];
    let s = (t - x[i]) / h;
    let (s2, s3) = (s * s, s * s * s);
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    let value = h00 * y[i] + h10 * h * d[i] + h01 * y[i + 1] + h11 * h * d[i + 1];
    let dh00 = (6.0 * s2 - 6.0 * s) / h;
    let dh10 = 3.0 * s2 - 4.0 * s + 1.0;
    let dh01 = (-6.0 * s2 + 6.0 * s) / h;
    let dh11 = 3.0 * s2 - 2.0 * s;
    let rate = dh00 * y[i] + dh10 * d[i] + dh01 * y[i + 1] + dh11 * d[i + 1];
    (value, rate)
}

/// Fritsch–Carlson slopes for monotone cubic Hermite interpolation through
/// `(x_i, y_i)` (`x` strictly increasing): harmonic-mean interior slopes
/// (zero where the data turn), one-sided three-point end slopes limited so
/// that no interval overshoots.
pub fn monotone_slopes(x: &[f64], y: &[f64]) -> Vec<f64> {
    let n = x.len();
    if n < 2 {
        return vec![0.0; n];
    }
    let h: Vec<f64> = (0..n - 1).map(|i| x[i + 1] - x[i]).collect();
    let delta: Vec<f64> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
    if n == 2 {
        return vec![delta[0], delta[0]];
    }
    let mut d = vec![0.0; n];
    for i in 1..n - 1 {
        let (a, b) = (delta[i - 1], delta[i]);
        if a * b > 0.0 {
            // Weighted harmonic mean (Fritsch–Butland), as in PCHIP.
            let w1 = 2.0 * h[i] + h[i - 1];
            let w2 = h[i] + 2.0 * h[i - 1];
            d[i] = (w1 + w2) / (w1 / a + w2 / b);
        }
    }
    let end = |h0: f64, h1: f64, d0: f64, d1: f64| {
        let s = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
        if s * d0 <= 0.0 {
            0.0
        } else if d0 * d1 <= 0.0 && s.abs() > 3.0 * d0.abs() {
            3.0 * d0
        } else {
            s
        }
    };
    d[0] = end(h[0], h[1], delta[0], delta[1]);
    d[n - 1] = end(h[n - 2], h[n - 3], delta[n - 2], delta[n - 3]);
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(times: &[f64], lengths: &[f64]) -> Piece {
        Piece::Table {
            times: times.to_vec(),
            lengths: lengths.to_vec(),
            slopes: monotone_slopes(times, lengths),
        }
    }

    #[test]
    fn pieces_join_continuously_and_hold_after_the_last() {
        // 2 m/s for 10 s, then e^{0.1 t} for 5 s, then a table, then a hold.
        let s1 = 5.0 + 20.0;
        let s2 = s1 * (0.5f64).exp();
        let p = Programme::new(
            5.0,
            vec![
                Piece::Rate {
                    until: 10.0,
                    rate: 2.0,
                },
                Piece::Exponential {
                    until: 15.0,
                    coefficient: 0.1,
                },
                table(&[15.0, 20.0, 30.0], &[s2, s2 + 10.0, s2 + 12.0]),
            ],
        );
        assert_eq!(p.length(0.0), 5.0);
        assert_eq!(p.length(4.0), 13.0);
        assert_eq!(p.rate(4.0), 2.0);
        assert!((p.length(10.0) - s1).abs() < 1e-12);
        assert!((p.length(12.0) - s1 * (0.2f64).exp()).abs() < 1e-12);
        assert!((p.rate(12.0) - 0.1 * s1 * (0.2f64).exp()).abs() < 1e-12);
        assert!((p.length(15.0) - s2).abs() < 1e-12);
        assert!((p.length(20.0) - (s2 + 10.0)).abs() < 1e-12);
        assert_eq!(p.length(40.0), s2 + 12.0);
        assert_eq!(p.rate(40.0), 0.0);
        assert_eq!(p.breakpoints(), vec![10.0, 15.0, 20.0, 30.0]);
        let ((t_lo, lo), (t_hi, hi)) = p.extremes(100.0);
        assert_eq!((t_lo, lo), (0.0, 5.0));
        assert_eq!(t_hi, 30.0);
        assert!((hi - (s2 + 12.0)).abs() < 1e-12);
    }

    #[test]
    fn the_table_rate_is_the_derivative_of_its_length() {
        let p = Programme::new(
            0.0,
            vec![table(
                &[0.0, 1.0, 3.0, 4.0, 7.0],
                &[0.0, 0.5, 3.0, 3.1, 9.0],
            )],
        );
        // Between the points (at a point the second derivative jumps and a
        // central difference errs by h·|Δs''|/4).
        for k in 0..700 {
            let t = k as f64 * 0.01 + 0.005;
            let h = 1e-6;
            let fd = (p.length(t + h) - p.length(t - h)) / (2.0 * h);
            // Central difference error h²·s''' ~ 1e-12 here; rounding
            // 1e-16·10/1e-6 = 1e-9.
            assert!(
                (fd - p.rate(t)).abs() < 1e-7,
                "t = {t}: {fd} vs {}",
                p.rate(t)
            );
        }
    }

    #[test]
    fn the_acceleration_is_the_derivative_of_the_rate() {
        let p = Programme::new(
            2.0,
            vec![
                Piece::Exponential {
                    until: 3.0,
                    coefficient: 0.4,
                },
                table(
                    &[3.0, 4.0, 6.0, 7.0],
                    &[2.0 * 1.2f64.exp(), 9.0, 12.0, 12.5],
                ),
            ],
        );
        for k in 0..700 {
            let t = k as f64 * 0.01 + 0.005;
            let piece = p.piece_at(t);
            let h = 1e-6;
            let fd = (p.rate_in(piece, t + h) - p.rate_in(piece, t - h)) / (2.0 * h);
            // Inside one cubic (the points are at whole seconds) the central
            // difference is exact but for rounding, ~1e-16·10/1e-6.
            let a = p.acceleration_in(piece, t);
            assert!((fd - a).abs() < 1e-7, "t = {t}: {fd} vs {a}");
        }
    }

    #[test]
    fn the_orbit_s_nominal_tension_is_the_steady_exponential_one() {
        // Light tether, s = s₀ e^{ct}: the physics notes' steady tension
        // T = m l (3Ω² cos²φ₀ − c²) with sin 2φ₀ = 4c/(3Ω).
        let (w, m, s) = (1.1e-3, 26.0, 3000.0);
        for c in [0.0, 0.1 * w, 0.3 * w, 0.75 * w] {
            let n = NominalTension {
                end_mass: m,
                mass_per_length: 0.0,
                field: NominalField::Orbit(w),
            };
            let phi = 0.5 * (4.0 * c / (3.0 * w)).asin();
            let closed = m * s * (3.0 * w * w * phi.cos().powi(2) - c * c);
            let got = n.tension(s, c * s, c * c * s);
            assert!(
                (got - closed).abs() < 1e-12 * closed.abs(),
                "c = {c}: {got} vs {closed}"
            );
        }
        // Hanging in uniform gravity: the whole deployed mass's weight less
        // its inertia.
        let n = NominalTension {
            end_mass: 100.0,
            mass_per_length: 0.01,
            field: NominalField::Gravity(9.81),
        };
        assert!((n.tension(50.0, 2.0, 0.5) - 100.5 * (9.81 - 0.5)).abs() < 1e-12);
    }

    #[test]
    fn monotone_data_give_a_monotone_interpolant_through_the_points() {
        // A fast-then-slow deployment with a flat stretch: a natural spline
        // would overshoot the plateau; the monotone one must not.
        let x = [0.0, 10.0, 20.0, 21.0, 40.0, 50.0];
        let y = [0.0, 100.0, 105.0, 105.0, 105.0, 300.0];
        let p = Programme::new(0.0, vec![table(&x, &y)]);
        for (xi, yi) in x.iter().zip(&y) {
            assert!((p.length(*xi) - yi).abs() < 1e-12);
        }
        let mut last = 0.0;
        for k in 0..=5000 {
            let s = p.length(k as f64 * 0.01);
            assert!(s >= last - 1e-12, "not monotone at t = {}", k as f64 * 0.01);
            assert!(p.rate(k as f64 * 0.01) >= -1e-12);
            last = s;
        }
        // The plateau stays flat.
        for k in 0..=1900 {
            let t = 21.0 + k as f64 * 0.01;
            assert!((p.length(t) - 105.0).abs() < 1e-12, "t = {t}");
        }
    }

    #[test]
    fn extremes_find_a_retrieval_minimum_between_pieces() {
        let p = Programme::new(
            50.0,
            vec![
                Piece::Rate {
                    until: 10.0,
                    rate: 3.0,
                },
                Piece::Rate {
                    until: 30.0,
                    rate: -4.0,
                },
                Piece::Rate {
                    until: 40.0,
                    rate: 1.0,
                },
            ],
        );
        let ((t_lo, lo), (t_hi, hi)) = p.extremes(35.0);
        assert_eq!((t_hi, hi), (10.0, 80.0));
        assert_eq!((t_lo, lo), (30.0, 0.0));
    }
}
