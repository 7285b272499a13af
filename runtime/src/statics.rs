//! Static equilibrium by Newton's method, and the sparse linear algebra it
//! needs (reverse Cuthill–McKee ordering, banded LU with partial pivoting).
//!
//! This module owns the solution of `F(q) = 0` for the free generalized
//! coordinates (those of held points are removed: they stay where they are),
//! with `F` from [`Model::forces`] and its Jacobian from [`Model::jacobian`].
//! It also owns [`sag_guess`], the starting shape for slack tethers.
//!
//! # Convergence
//! An iterate is accepted when **both**
//! - the residual `max_i |F_i(q)|` over free dofs is ≤ `tol_force`, and
//! - the Newton step `max_i |Δq_i|` is ≤ `step_tol·(1 + max_i |q_i|)`
//!   (`step_tol = 1e-12`), i.e. the position is settled to round-off;
//!
//! or when the residual is ≤ `tol_force` and the line search can no longer
//! reduce it (the residual is at its round-off floor, so a further step means
//! nothing).
//!
//! The default `tol_force` ([`StaticOptions::for_system`]) is
//! `max(1e-9·load_scale, 16·ε·X·k_max)`. `load_scale` is the largest single
//! load (`m_i |g|` of a non-fixed point, or `|P|` of an external force): the
//! residual must be small against what the tether carries. The second term
//! is the round-off floor of an element force `EF (L − l)/l`: `L` comes
//! from coordinates of size up to `X` (largest coordinate or tether length),
//! so it is uncertain by about `ε·X`, times the stiffness `k = EF/l`; the
//! factor 16 covers the few operations and the two elements at a node. For
//! the towing example this is 7.8e-5 N against 7.8e4 N of cargo weight; for
//! a 10,000-element, 100 m tether of `EF = 1e5 N` it is 3.5e-6 N (round-off
//! there was seen at 2.5e-7 N).
//!
//! Newton steps are damped by backtracking (Armijo) on `½|F|²`; a step is
//! also accepted if it satisfies Armijo on the potential `V` (elastic +
//! gravity + external, from [`Model::energy`] at rest) when the Newton
//! direction descends `V`: the statics of these models minimise `V`, and far
//! from the solution `V` is a much better-behaved merit than `|F|²` with
//! stiff elements.

//! # Linear solve
//! The Jacobian (assembled from triplets, duplicates summed) is reordered by
//! reverse Cuthill–McKee on the graph of `J + Jᵀ`, which for a tether gives a
//! bandwidth of a few dofs; then LU with partial pivoting within the band,
//! `O(n·kl·(kl + ku))`. The Jacobian of a slack or compressed configuration
//! is indefinite, so no Cholesky/LDLᵀ.

use std::fmt;

use tros_spec::{Gravity, PointKind, System};

use crate::model::{Model, Triplets};

/// Settings of the Newton solve.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticOptions {
    /// Residual (N, generalized force) below which the solve may stop.
    pub tol_force: f64,
    /// Relative step tolerance (see the module docs).
    pub step_tol: f64,
    pub max_iterations: usize,
}

impl Default for StaticOptions {
    fn default() -> Self {
        StaticOptions {
            tol_force: 1e-8,
            step_tol: 1e-12,
            max_iterations: 100,
        }
    }
}

impl StaticOptions {
    /// Defaults with the residual tolerance scaled to the system's loads.
    pub fn for_system(system: &System) -> Self {
        StaticOptions {
            tol_force: default_tol_force(system),
            ..Self::default()
        }
    }
}

/// `max(1e-9·load_scale, 16·ε·X·k_max)`, or 1e-8 N for a system with
/// neither loads nor elements (see the module docs).
pub fn default_tol_force(system: &System) -> f64 {
    let mut load: f64 = 0.0;
    for p in &system.points {
        if !matches!(p.kind, PointKind::Fixed) {
            let g = match &system.gravity {
                Gravity::None => 0.0,
                Gravity::Uniform(g) => norm(g),
                // The field strength where the point starts.
                Gravity::Central { mu, .. } => mu / norm(&p.position).powi(2),
            };
            load = load.max(p.mass * g);
        }
    }
    for f in &system.forces {
        load = load.max(norm(&f.force));
    }
    let k_max = system
        .elements
        .iter()
        .filter(|e| e.rest_length > 0.0)
        .map(|e| e.ea / e.rest_length)
        .fold(0.0, f64::max);
    let x_max = system
        .points
        .iter()
        .flat_map(|p| p.position.iter())
        .map(|x| x.abs())
        .chain(system.tethers.iter().map(|t| t.rest_length))
        .fold(0.0, f64::max);
    let tol = (1e-9 * load).max(16.0 * f64::EPSILON * x_max * k_max);
    if tol > 0.0 && tol.is_finite() {
        tol
    } else {
        1e-8
    }
}

/// Result of a converged solve.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticSolution {
    /// Full generalized coordinates (held dofs unchanged).
    pub q: Vec<f64>,
    /// Newton iterations (Jacobian factorizations).
    pub iterations: usize,
    /// Max-norm of the residual over free dofs at `q`.
    pub residual: f64,
    pub tol_force: f64,
}

/// Why a static solve failed.
#[derive(Debug, Clone, PartialEq)]
pub enum StaticError {
    /// The iteration budget ran out (or the line search stalled) with the
    /// residual still above the tolerance.
    NotConverged {
        iterations: usize,
        residual: f64,
        tol_force: f64,
    },
    /// The Jacobian is singular: generalized coordinate `dof` is not
    /// restrained (a mechanism, an unloaded slack node, a missing support).
    SingularJacobian { iteration: usize, dof: usize },
    /// The forces or the Jacobian became NaN or infinite.
    NonFinite {
        iteration: usize,
        dof: Option<usize>,
    },
    /// `q0` or the free-dof mask does not match the model.
    DimensionMismatch { expected: usize, got: usize },
}

impl fmt::Display for StaticError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StaticError::NotConverged {
                iterations,
                residual,
                tol_force,
            } => write!(
                f,
                "static equilibrium not found: after {iterations} Newton iterations the \
                 residual force is {residual:.3e} N (tolerance {tol_force:.3e} N); check that \
                 the held points and loads admit an equilibrium"
            ),
            StaticError::SingularJacobian { iteration, dof } => write!(
                f,
                "static equilibrium: the stiffness matrix is singular at coordinate {dof} \
                 (Newton iteration {iteration}); that coordinate is not restrained by any \
                 element or load"
            ),
            StaticError::NonFinite { iteration, dof } => match dof {
                Some(d) => write!(
                    f,
                    "static equilibrium: NaN or infinite force at coordinate {d} (Newton \
                     iteration {iteration})"
                ),
                None => write!(
                    f,
                    "static equilibrium: NaN or infinite values (Newton iteration {iteration})"
                ),
            },
            StaticError::DimensionMismatch { expected, got } => {
                write!(
                    f,
                    "static solve: {got} coordinates given, the model has {expected}"
                )
            }
        }
    }
}

impl std::error::Error for StaticError {}

/// Mask of the free generalized coordinates: all but those of `held` points.
pub fn free_dofs(system: &System, held: &[usize]) -> Vec<bool> {
    let mut free = vec![true; system.n_dof];
    for &i in held {
        if let Some(p) = system.points.get(i) {
            let n = p.kind.n_dof(system.dimensions);
            for f in free.iter_mut().skip(p.dof_offset).take(n) {
                *f = false;
            }
        }
    }
    free
}

/// Solves `F(q) = 0` for the coordinates with `free[i]`, starting from `q0`.
pub fn solve(
    model: &dyn Model,
    q0: &[f64],
    free: &[bool],
    opts: &StaticOptions,
) -> Result<StaticSolution, StaticError> {
    let n = model.n_dof();
    if q0.len() != n || free.len() != n {
        return Err(StaticError::DimensionMismatch {
            expected: n,
            got: if q0.len() != n { q0.len() } else { free.len() },
        });
    }
    // Reduced numbering of the free dofs.
    let mut index = vec![usize::MAX; n];
    let mut dofs = Vec::new();
    for i in 0..n {
        if free[i] {
            index[i] = dofs.len();
            dofs.push(i);
        }
    }
    let m = dofs.len();
    let mut q = q0.to_vec();
    let mut f_full = vec![0.0; n];
    let residual_of = |q: &[f64], f_full: &mut [f64]| -> Result<(f64, f64), Option<usize>> {
        model.forces(q, f_full);
        let mut max = 0.0f64;
        let mut sq = 0.0;
        for &d in &dofs {
            let v = f_full[d];
            if !v.is_finite() {
                return Err(Some(d));
            }
            max = max.max(v.abs());
            sq += v * v;
        }
        Ok((max, 0.5 * sq))
    };
    let (mut r, mut phi) =
        residual_of(&q, &mut f_full).map_err(|dof| StaticError::NonFinite { iteration: 0, dof })?;
    if m == 0 {
        return Ok(StaticSolution {
            q,
            iterations: 0,
            residual: r,
            tol_force: opts.tol_force,
        });
    }
    let zero_v = vec![0.0; n];
    let potential = |q: &[f64]| {
        let e = model.energy(q, &zero_v);
        e.elastic + e.gravity + e.external
    };
    let mut jac = Triplets::new(n);
    let mut rhs = vec![0.0; m];
    let mut q_trial = q.clone();
    let mut f_trial = vec![0.0; n];
    for iteration in 1..=opts.max_iterations {
        jac.clear();
        model.jacobian(&q, &mut jac);
        let entries = jac.entries.iter().filter_map(|&(i, j, v)| {
            if i < n && j < n && free[i] && free[j] {
                Some((index[i], index[j], v))
            } else {
                None
            }
        });
        let mut reduced: Vec<(usize, usize, f64)> = entries.collect();
        if let Some(&(i, _, _)) = reduced.iter().find(|e| !e.2.is_finite()) {
            return Err(StaticError::NonFinite {
                iteration,
                dof: Some(dofs[i]),
            });
        }
        // J Δ = −F.
        for (k, &d) in dofs.iter().enumerate() {
            rhs[k] = -f_full[d];
        }
        let step = match sparse_solve(m, &mut reduced, &rhs) {
            Ok(x) => x,
            Err(LinearError::Singular { unknown }) => {
                return Err(StaticError::SingularJacobian {
                    iteration,
                    dof: dofs[unknown],
                })
            }
        };
        let step_max = step.iter().fold(0.0f64, |a, s| a.max(s.abs()));
        let q_max = q.iter().fold(0.0f64, |a, s| a.max(s.abs()));
        if !step_max.is_finite() {
            return Err(StaticError::NonFinite {
                iteration,
                dof: None,
            });
        }
        if r <= opts.tol_force && step_max <= opts.step_tol * (1.0 + q_max) {
            return Ok(StaticSolution {
                q,
                iterations: iteration,
                residual: r,
                tol_force: opts.tol_force,
            });
        }
        // Backtracking. Merit ½|F|² = φ: the Newton direction has slope
        // −2φ, so Armijo asks φ(α) ≤ (1 − 2cα) φ. The statics of a
        // conservative model are also a minimum of the potential V
        // (F = −∇V), and where the Newton direction descends V
        // (slope −F·Δ < 0) a step that satisfies Armijo on V is accepted too:
        // stiff elements make |F|² a very curved merit far from the
        // solution, V much less so.
        let c = 1e-4;
        let slope_v: f64 = -dofs
            .iter()
            .zip(&step)
            .map(|(&d, s)| f_full[d] * s)
            .sum::<f64>();
        let use_v = slope_v < 0.0;
        let v0 = if use_v { potential(&q) } else { 0.0 };
        let mut alpha = 1.0;
        let mut accepted = false;
        for _ in 0..40 {
            q_trial.copy_from_slice(&q);
            for (k, &d) in dofs.iter().enumerate() {
                q_trial[d] += alpha * step[k];
            }
            if let Ok((r_t, phi_t)) = residual_of(&q_trial, &mut f_trial) {
                let ok_f = phi_t <= (1.0 - 2.0 * c * alpha) * phi;
                let ok_v = use_v && potential(&q_trial) <= v0 + c * alpha * slope_v;
                if ok_f || ok_v {
                    r = r_t;
                    phi = phi_t;
                    accepted = true;
                    break;
                }
            }
            alpha *= 0.5;
        }
        if !accepted {
            if r <= opts.tol_force {
                // Residual at its round-off floor: nothing left to gain.
                return Ok(StaticSolution {
                    q,
                    iterations: iteration,
                    residual: r,
                    tol_force: opts.tol_force,
                });
            }
            return Err(StaticError::NotConverged {
                iterations: iteration,
                residual: r,
                tol_force: opts.tol_force,
            });
        }
        std::mem::swap(&mut q, &mut q_trial);
        std::mem::swap(&mut f_full, &mut f_trial);
    }
    Err(StaticError::NotConverged {
        iterations: opts.max_iterations,
        residual: r,
        tol_force: opts.tol_force,
    })
}

// ---------------------------------------------------------------------------
// Sparse linear algebra.

/// Failure of a linear solve.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinearError {
    /// No usable pivot for this unknown (original numbering).
    Singular { unknown: usize },
}

/// Reverse Cuthill–McKee ordering of the symmetric graph with `n` vertices
/// and the given edges (self-loops and duplicates allowed). Returns `perm`
/// with `perm[new] = old`. Each connected component starts from a
/// pseudo-peripheral vertex (George–Liu).
pub fn rcm(n: usize, edges: impl IntoIterator<Item = (usize, usize)>) -> Vec<usize> {
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (i, j) in edges {
        if i != j && i < n && j < n {
            adj[i].push(j);
            adj[j].push(i);
        }
    }
    for a in &mut adj {
        a.sort_unstable();
        a.dedup();
    }
    let degree: Vec<usize> = adj.iter().map(|a| a.len()).collect();
    let mut visited = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut level = vec![usize::MAX; n];
    // BFS from `s` over unvisited vertices; returns (eccentricity, last level).
    let bfs_levels = |s: usize, visited: &[bool], level: &mut [usize]| -> (usize, Vec<usize>) {
        let mut frontier = vec![s];
        let mut touched = vec![s];
        level[s] = 0;
        let mut depth = 0;
        loop {
            let mut next = Vec::new();
            for &u in &frontier {
                for &w in &adj[u] {
                    if !visited[w] && level[w] == usize::MAX {
                        level[w] = depth + 1;
                        next.push(w);
                        touched.push(w);
                    }
                }
            }
            if next.is_empty() {
                for &t in &touched {
                    level[t] = usize::MAX;
                }
                return (depth, frontier);
            }
            depth += 1;
            frontier = next;
        }
    };
    let mut by_degree: Vec<usize> = (0..n).collect();
    by_degree.sort_by_key(|&v| degree[v]);
    for &seed in &by_degree {
        if visited[seed] {
            continue;
        }
        // Pseudo-peripheral start.
        let mut start = seed;
        let (mut ecc, mut last) = bfs_levels(start, &visited, &mut level);
        for _ in 0..8 {
            let cand = *last.iter().min_by_key(|&&v| degree[v]).unwrap_or(&start);
            let (e2, l2) = bfs_levels(cand, &visited, &mut level);
            if e2 > ecc {
                start = cand;
                ecc = e2;
                last = l2;
            } else {
                break;
            }
        }
        // Cuthill–McKee from `start`.
        let begin = order.len();
        visited[start] = true;
        order.push(start);
        let mut head = begin;
        let mut nbrs = Vec::new();
        while head < order.len() {
            let u = order[head];
            head += 1;
            nbrs.clear();
            nbrs.extend(adj[u].iter().copied().filter(|&w| !visited[w]));
            nbrs.sort_by_key(|&w| degree[w]);
            for &w in &nbrs {
                visited[w] = true;
                order.push(w);
            }
        }
    }
    order.reverse();
    order
}

/// LU factorization with partial pivoting of a banded matrix, in place.
///
/// Row `i` stores columns `i − kl ..= i + kl + ku` (the upper band grows by
/// `kl` through row interchanges), as LAPACK's `gbtrf` does.
#[derive(Debug, Clone)]
pub struct BandedLu {
    n: usize,
    kl: usize,
    ku: usize,
    width: usize,
    data: Vec<f64>,
    pivots: Vec<usize>,
}

impl BandedLu {
    /// An `n × n` zero matrix with `kl` sub- and `ku` super-diagonals.
    pub fn new(n: usize, kl: usize, ku: usize) -> Self {
        let width = 2 * kl + ku + 1;
        BandedLu {
            n,
            kl,
            ku,
            width,
            data: vec![0.0; n * width],
            pivots: vec![0; n],
        }
    }

    /// Storage index of `(i, j)`: row `i` starts at `i·width`, column
    /// `i − kl` first, i.e. `i·width + j + kl − i`.
    #[inline]
    fn at(&self, i: usize, j: usize) -> usize {
        i * (self.width - 1) + self.kl + j
    }

    /// Adds `v` to entry `(i, j)`; must lie within the band.
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        debug_assert!(j + self.kl >= i && j <= i + self.ku);
        let k = self.at(i, j);
        self.data[k] += v;
    }

    /// Factorizes in place. A pivot of magnitude ≤ `ε·max|a_ij|` (or zero) is
    /// singular; the error names the elimination step (the caller maps it to
    /// its unknown).
    pub fn factorize(&mut self) -> Result<(), usize> {
        let (n, kl, ku) = (self.n, self.kl, self.ku);
        let scale = self.data.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let thresh = f64::EPSILON * scale;
        for k in 0..n {
            let last_row = (k + kl).min(n - 1);
            let last_col = (k + kl + ku).min(n - 1);
            let mut p = k;
            let mut best = self.data[self.at(k, k)].abs();
            for i in k + 1..=last_row {
                let v = self.data[self.at(i, k)].abs();
                if v > best {
                    best = v;
                    p = i;
                }
            }
            self.pivots[k] = p;
            if best <= thresh || best == 0.0 {
                return Err(k);
            }
            if p != k {
                for j in k..=last_col {
                    let (a, b) = (self.at(k, j), self.at(p, j));
                    self.data.swap(a, b);
                }
            }
            let piv = self.data[self.at(k, k)];
            for i in k + 1..=last_row {
                let ik = self.at(i, k);
                let l = self.data[ik] / piv;
                self.data[ik] = l;
                if l != 0.0 {
                    for j in k + 1..=last_col {
                        let akj = self.data[self.at(k, j)];
                        let ij = self.at(i, j);
                        self.data[ij] -= l * akj;
                    }
                }
            }
        }
        Ok(())
    }

    /// Solves `A x = b` in place with the factors.
    pub fn solve(&self, b: &mut [f64]) {
        let (n, kl, ku) = (self.n, self.kl, self.ku);
        for k in 0..n {
            let p = self.pivots[k];
            if p != k {
                b.swap(k, p);
            }
            let bk = b[k];
            if bk != 0.0 {
                let last = (k + kl).min(n - 1);
                for (i, bi) in b.iter_mut().enumerate().take(last + 1).skip(k + 1) {
                    *bi -= self.data[self.at(i, k)] * bk;
                }
            }
        }
        for i in (0..n).rev() {
            let jmax = (i + kl + ku).min(n - 1);
            let mut s = b[i];
            if jmax > i {
                // Row i of U, columns i+1 ..= jmax, is contiguous.
                let row = &self.data[self.at(i, i + 1)..=self.at(i, jmax)];
                s -= row
                    .iter()
                    .zip(&b[i + 1..=jmax])
                    .map(|(u, x)| u * x)
                    .sum::<f64>();
            }
            b[i] = s / self.data[self.at(i, i)];
        }
    }
}

/// Solves the sparse system given as triplets (duplicates summed) by RCM
/// reordering and banded LU. The triplets are sorted in place.
pub fn sparse_solve(
    n: usize,
    entries: &mut [(usize, usize, f64)],
    b: &[f64],
) -> Result<Vec<f64>, LinearError> {
    if n == 0 {
        return Ok(Vec::new());
    }
    let perm = rcm(n, entries.iter().map(|e| (e.0, e.1)));
    let mut inv = vec![0; n];
    for (new, &old) in perm.iter().enumerate() {
        inv[old] = new;
    }
    let (mut kl, mut ku) = (0usize, 0usize);
    for &(i, j, _) in entries.iter() {
        let (pi, pj) = (inv[i], inv[j]);
        if pi > pj {
            kl = kl.max(pi - pj);
        } else {
            ku = ku.max(pj - pi);
        }
    }
    let mut lu = BandedLu::new(n, kl, ku);
    for &(i, j, v) in entries.iter() {
        lu.add(inv[i], inv[j], v);
    }
    lu.factorize()
        .map_err(|k| LinearError::Singular { unknown: perm[k] })?;
    let mut x: Vec<f64> = perm.iter().map(|&old| b[old]).collect();
    lu.solve(&mut x);
    let mut out = vec![0.0; n];
    for (new, &old) in perm.iter().enumerate() {
        out[old] = x[new];
    }
    Ok(out)
}

// ---------------------------------------------------------------------------
// Starting shape.

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `G(p) = ∫₀ᵖ sqrt(1 + s²) ds`.
fn arc_primitive(p: f64) -> f64 {
    0.5 * (p * (1.0 + p * p).sqrt() + p.asinh())
}

/// Slope `m` at the ends of a parabola over chord `d` whose arc length is
/// `length` (> d): length = (d/m)·G(m).
fn parabola_end_slope(d: f64, length: f64) -> f64 {
    let arc = |m: f64| {
        if m < 1e-8 {
            d * (1.0 + m * m / 6.0)
        } else {
            d / m * arc_primitive(m)
        }
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    while arc(hi) < length && hi < 1e12 {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if arc(mid) < length {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-15 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// Starting shape for tethers whose chord is shorter than their rest length
/// (a straight, compressed line is a poor start for Newton).
///
/// With gravity (not along the chord) the interior nodes are put at the
/// exact equilibrium of the tether alone with its ends where they are: the
/// lumped weights `m_k |g|` on an elastic chain, found by shooting on the
/// tension `(H, V)` at the `from` end (tension vectors `T_k = T_0 + Σ w`,
/// element `k` of length `l_k (1 + |T_k|/EF)` along `T_k`, two equations
/// for the far end), started from the inextensible catenary through the
/// ends. This is the static solution itself when the tether's ends are
/// anchors or held points and nothing else loads it, and otherwise a close
/// one; stiff, near-inextensible tethers need it (from a parabola, Newton
/// fights length changes of second order in the shape error).
///
/// Otherwise (no gravity, gravity along the chord, shooting not converging)
/// the nodes go on a parabola through the ends, in the plane of the chord
/// and gravity (or an arbitrary fixed plane), node `k` at the arc-length
/// fraction of the rest lengths before it, the parabola's length chosen so
/// that the polyline is the rest length stretched by an estimate of the sag
/// tension (elements slightly in tension: positive definite Jacobian).
///
/// Tethers that are taut (chord ≥ rest length) are left as they are. Only
/// points with generalized coordinates are moved (projected onto their
/// constraints).
pub fn sag_guess(system: &System, q: &mut [f64]) {
    let dim = system.dimensions;
    let g = match &system.gravity {
        Gravity::Uniform(g) => g.clone(),
        // A tether in orbit hangs by the gravity gradient of a moving frame,
        // which a straight-chord parabola does not model: start from it
        // without gravity.
        Gravity::None | Gravity::Central { .. } => vec![0.0; dim],
    };
    for (ti, tether) in system.tethers.iter().enumerate() {
        // A deploying tether starts straight, its nodes at their arc lengths.
        if system.deployers.iter().any(|d| d.tether == ti) {
            continue;
        }
        let (Some(pa), Some(pb)) = (system.points.get(tether.from), system.points.get(tether.to))
        else {
            continue;
        };
        let a = pa.position_at(q);
        let b = pb.position_at(q);
        let chord: Vec<f64> = b.iter().zip(&a).map(|(x, y)| x - y).collect();
        let d = norm(&chord);
        let rest = tether.rest_length;
        if d.is_nan() || d <= 0.0 || d >= rest || !rest.is_finite() {
            continue;
        }
        let elements = &system.elements[tether.elements.clone()];
        if let Some(nodes) = hanging_chain(system, tether, &a, &chord, &g) {
            set_interior(system, tether, &nodes, q);
            continue;
        }
        let e: Vec<f64> = chord.iter().map(|c| c / d).collect();
        // Sag direction: gravity's part normal to the chord.
        let ge = dot(&g, &e);
        let mut s: Vec<f64> = g.iter().zip(&e).map(|(gi, ei)| gi - ge * ei).collect();
        if norm(&s) <= 1e-9 * norm(&g).max(1e-300) || norm(&s) == 0.0 {
            s = any_normal(&e);
        }
        let sn = norm(&s);
        s.iter_mut().for_each(|x| *x /= sn);
        // Arc-length fraction of each interior node (by the rest lengths of
        // the elements before it).
        let total: f64 = elements.iter().map(|el| el.rest_length).sum();
        let n_int = tether.interior.len();
        let mut fracs = Vec::with_capacity(n_int);
        let mut acc = 0.0;
        for k in 0..n_int {
            acc += elements.get(k).map_or(0.0, |el| el.rest_length);
            fracs.push(if total > 0.0 {
                acc / total
            } else {
                (k + 1) as f64 / (n_int + 1) as f64
            });
        }
        // The nodes' chords are shorter than the parabola's arc, which would
        // leave the elements compressed (an indefinite Jacobian, poor Newton
        // steps). So the arc is lengthened until the polyline is as long as
        // the rest length stretched by an estimate of the sag tension:
        // weight W of the interior nodes, horizontal tension W·d/(8·depth),
        // vertical W/2 at the ends.
        let weight: f64 = tether
            .interior
            .clone()
            .filter_map(|i| system.points.get(i))
            .map(|p| p.mass)
            .sum::<f64>()
            * norm(&g);
        let mut arc = rest;
        let mut nodes = parabola_nodes(d, arc, &fracs);
        let mut strain = 0.0;
        for _ in 0..6 {
            let poly = polyline_length(d, &nodes);
            let depth = parabola_end_slope(d, arc) * d / 4.0;
            if tether.ea > 0.0 && depth > 0.0 {
                let h = weight * d / (8.0 * depth);
                strain = (h * h + 0.25 * weight * weight).sqrt() / tether.ea;
            }
            let target = rest * (1.0 + strain);
            if poly.is_nan() || poly <= 0.0 || (poly - target).abs() <= 1e-14 * target {
                break;
            }
            arc *= target / poly;
            if arc <= d {
                break;
            }
            nodes = parabola_nodes(d, arc, &fracs);
        }
        let world: Vec<Vec<f64>> = nodes
            .iter()
            .map(|&(u, sag)| (0..dim).map(|i| a[i] + u * chord[i] + sag * s[i]).collect())
            .collect();
        set_interior(system, tether, &world, q);
    }
}

/// Writes physical positions of a tether's interior nodes into `q`.
fn set_interior(system: &System, tether: &tros_spec::Tether, world: &[Vec<f64>], q: &mut [f64]) {
    for (x, pi) in world.iter().zip(tether.interior.clone()) {
        let Some(point) = system.points.get(pi) else {
            continue;
        };
        let nd = point.kind.n_dof(system.dimensions);
        if nd == 0 {
            continue;
        }
        let c = point.coordinates_of(x);
        q[point.dof_offset..point.dof_offset + nd].copy_from_slice(&c);
    }
}

/// Interior node positions of the tether hanging in equilibrium between `a`
/// and `a + chord` under gravity `g` (see [`sag_guess`]); `None` when the
/// construction does not apply or the shooting does not converge.
fn hanging_chain(
    system: &System,
    tether: &tros_spec::Tether,
    a: &[f64],
    chord: &[f64],
    g: &[f64],
) -> Option<Vec<Vec<f64>>> {
    let gn = norm(g);
    if gn <= 0.0 || !gn.is_finite() {
        return None;
    }
    let up: Vec<f64> = g.iter().map(|x| -x / gn).collect();
    let hv = dot(chord, &up);
    let perp: Vec<f64> = chord.iter().zip(&up).map(|(c, u)| c - hv * u).collect();
    let span = norm(&perp);
    if span <= 1e-9 * norm(chord) {
        return None; // vertical chord: no sag plane
    }
    let ex: Vec<f64> = perp.iter().map(|x| x / span).collect();
    let elements = &system.elements[tether.elements.clone()];
    let n = elements.len();
    if n < 2 || tether.interior.len() != n - 1 {
        return None;
    }
    let rest: Vec<f64> = elements.iter().map(|e| e.rest_length).collect();
    let flex: Vec<f64> = elements
        .iter()
        .map(|e| if e.ea > 0.0 { 1.0 / e.ea } else { 0.0 })
        .collect();
    let weights: Vec<f64> = tether
        .interior
        .clone()
        .map(|i| system.points.get(i).map_or(0.0, |p| p.mass) * gn)
        .collect();
    let length: f64 = rest.iter().sum();
    let total_weight: f64 = weights.iter().sum();
    if total_weight.is_nan() || total_weight <= 0.0 || length * length - hv * hv <= span * span {
        return None;
    }
    // Inextensible catenary through (0, 0) and (span, hv) with this length:
    // sinh(z)/z = sqrt(L² − hv²)/span, α = span/(2z), lowest point at
    // u1 = atanh(hv/L) − z; H = w α, V0 = H sinh(u1).
    let ratio = (length * length - hv * hv).sqrt() / span;
    let sinhc = |z: f64| {
        if z < 1e-8 {
            1.0 + z * z / 6.0
        } else {
            z.sinh() / z
        }
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    while sinhc(hi) < ratio && hi < 700.0 {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if sinhc(mid) < ratio {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let z = 0.5 * (lo + hi);
    let alpha = span / (2.0 * z);
    let u1 = (hv / length).atanh() - z;
    let mut h = total_weight / length * alpha;
    let mut v0 = h * u1.sinh();

    // Shooting: end point and its Jacobian in (H, V0).
    let shoot = |h: f64, v0: f64, nodes: Option<&mut Vec<(f64, f64)>>| {
        let (mut x, mut y) = (0.0, 0.0);
        let (mut jxh, mut jxv, mut jyh, mut jyv) = (0.0, 0.0, 0.0, 0.0);
        let mut tv = v0;
        let mut out = nodes;
        for k in 0..n {
            if k > 0 {
                tv += weights[k - 1];
            }
            let nk = (h * h + tv * tv).sqrt();
            // Element k: l_k (1/N + 1/EF) T_k.
            let c = rest[k] * (1.0 / nk + flex[k]);
            x += c * h;
            y += c * tv;
            // d(c T)/dT = l_k [(1/N + 1/EF) I − T Tᵀ/N³].
            let n3 = nk * nk * nk;
            jxh += c - rest[k] * h * h / n3;
            jxv += -rest[k] * h * tv / n3;
            jyh += -rest[k] * tv * h / n3;
            jyv += c - rest[k] * tv * tv / n3;
            if let Some(o) = out.as_deref_mut() {
                if k + 1 < n {
                    o.push((x, y));
                }
            }
        }
        (x - span, y - hv, [[jxh, jxv], [jyh, jyv]])
    };
    let tol = 1e-13 * length;
    let mut converged = false;
    for _ in 0..100 {
        let (rx, ry, j) = shoot(h, v0, None);
        let r = rx.abs().max(ry.abs());
        if !r.is_finite() {
            return None;
        }
        if r <= tol {
            converged = true;
            break;
        }
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let dh = -(j[1][1] * rx - j[0][1] * ry) / det;
        let dv = -(-j[1][0] * rx + j[0][0] * ry) / det;
        // Damped: keep H > 0 and reduce the miss.
        let mut step = 1.0;
        loop {
            let (h2, v2) = (h + step * dh, v0 + step * dv);
            if h2 > 0.0 {
                let (sx, sy, _) = shoot(h2, v2, None);
                if sx.abs().max(sy.abs()) < r || step < 1e-6 {
                    h = h2;
                    v0 = v2;
                    break;
                }
            }
            step *= 0.5;
            if step < 1e-12 {
                return None;
            }
        }
    }
    if !converged {
        return None;
    }
    let mut nodes = Vec::with_capacity(n - 1);
    shoot(h, v0, Some(&mut nodes));
    Some(
        nodes
            .iter()
            .map(|&(x, y)| (0..a.len()).map(|i| a[i] + x * ex[i] + y * up[i]).collect())
            .collect(),
    )
}

/// Chord fraction `u` and sag of the nodes at arc-length fractions `fracs`
/// of a parabola over chord `d` with arc length `arc` (> d).
fn parabola_nodes(d: f64, arc: f64, fracs: &[f64]) -> Vec<(f64, f64)> {
    let m = parabola_end_slope(d, arc);
    let depth = m * d / 4.0;
    // Arc length from the `from` end to the point of slope p:
    // S(p) = (d / 2m)·(G(m) − G(p)), p from m down to −m.
    let gm = arc_primitive(m);
    fracs
        .iter()
        .map(|&frac| {
            let target = gm - 2.0 * m * frac * arc / d;
            // Solve G(p) = target for p in [−m, m] (G increasing).
            let (mut lo, mut hi) = (-m, m);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if arc_primitive(mid) < target {
                    lo = mid;
                } else {
                    hi = mid;
                }
                if hi - lo <= 1e-15 * m {
                    break;
                }
            }
            let p = 0.5 * (lo + hi);
            let u = 0.5 * (1.0 - p / m);
            (u, 4.0 * depth * u * (1.0 - u))
        })
        .collect()
}

/// Length of the polyline from `(0, 0)` through the nodes `(u·d, sag)` to
/// `(d, 0)`.
fn polyline_length(d: f64, nodes: &[(f64, f64)]) -> f64 {
    let mut prev = (0.0, 0.0);
    let mut len = 0.0;
    for &(u, sag) in nodes.iter().chain(std::iter::once(&(1.0, 0.0))) {
        len += ((u * d - prev.0).powi(2) + (sag - prev.1).powi(2)).sqrt();
        prev = (u * d, sag);
    }
    len
}

/// A unit vector normal to unit `e`: in 2D the clockwise normal, in 3D
/// normal to `e` and to the coordinate axis least aligned with it.
fn any_normal(e: &[f64]) -> Vec<f64> {
    if e.len() == 2 {
        return vec![e[1], -e[0]];
    }
    let axis = (0..e.len())
        .min_by(|&i, &j| e[i].abs().total_cmp(&e[j].abs()))
        .unwrap_or(0);
    let mut s: Vec<f64> = (0..e.len())
        .map(|i| if i == axis { 1.0 } else { 0.0 })
        .collect();
    let se = dot(&s, e);
    s.iter_mut().zip(e).for_each(|(x, ei)| *x -= se * ei);
    s
}
