//! The relative equilibrium of a tethered body in the central field
//! (`[initial] state = "relative-equilibrium"`): the state in which the whole
//! system turns rigidly at the orbit rate `Ω` about the orbit normal `n`
//! through the Earth's centre, at rest in the body's orbital axes.
//!
//! Unknowns: the nodes' coordinates and `Ω`; the body keeps its given
//! position `R₀` and attitude `Λ`. Velocities are those of the rigid
//! rotation (`Ẋ = Ω n × X` for every point; for the body `ω = Λ Ω n`), so the
//! Coriolis forces vanish and what is left is gravity (with its gradient),
//! elastic and centrifugal forces. The conditions are the model's own
//! accelerations:
//!
//! - body-frame formulation: every node's `r̈` (relative to the body axes)
//!   vanishes when the body's `u̇` does, and so does the radial part of the
//!   body's `v̇₀` (its axes turn with it, so `v₀` is constant in a rigid
//!   rotation);
//! - inertial formulation: every node's `Ẍ = −Ω² X⊥` (centripetal, `X⊥` the
//!   part of `X` in the orbit plane), and radially the same for the body's
//!   centre of mass. The nodes' unknowns are `x = X − R₀`, whose model
//!   acceleration is `ẍ = Ẍ − R̈₀`: the node's condition is taken with the
//!   body's `R̈₀` added back, `Ẍ + Ω² X⊥ = (ẍ + Ω² x⊥) + (R̈₀ + Ω² R₀⊥)`.
//!
//! Newton on the nodes at fixed `Ω` (the nodes' equations with the body's
//! acceleration taken out, whose Jacobian is exactly the model's node
//! stiffness plus the centrifugal `m Ω² (E − n nᵀ)`), inside a secant
//! iteration on `Ω` for the body's radial balance. The body's torque balance
//! is not imposed; its residual angular acceleration is reported.

use tros_spec::attitude::{apply, apply_transpose, cross, dot, norm};
use tros_spec::{Formulation, Gravity, PointKind, System};

use crate::model::{Model, Triplets};
use crate::statics::{sparse_solve, StaticError};

/// A converged relative equilibrium.
#[derive(Debug, Clone, PartialEq)]
pub struct RelativeEquilibrium {
    pub q: Vec<f64>,
    pub v: Vec<f64>,
    /// The rotation rate `Ω` (rad/s).
    pub rate: f64,
    /// Newton iterations in all (every secant step's included).
    pub iterations: usize,
    /// Max-norm of the nodes' residual forces `m·(relative acceleration)` (N).
    pub residual: f64,
    /// The body's residual radial acceleration (m/s²) and angular
    /// acceleration (rad/s²), both zero in an exact relative equilibrium.
    pub body_radial: f64,
    pub body_angular: f64,
}

struct Problem<'a> {
    system: &'a System,
    model: &'a dyn Model,
    /// Node dofs (`< db`) and their masses.
    masses: Vec<(usize, f64)>,
    n_nodes: usize,
    db: usize,
    r0: [f64; 3],
    normal: [f64; 3],
    lambda: [[f64; 3]; 3],
    centre: [f64; 3],
    q0: Vec<f64>,
}

impl Problem<'_> {
    /// State of the rigid rotation at `Ω` with node coordinates `qn`.
    fn state(&self, qn: &[f64], rate: f64) -> (Vec<f64>, Vec<f64>) {
        let mut q = self.q0.clone();
        q[..self.n_nodes].copy_from_slice(qn);
        let mut v = vec![0.0; self.system.n_dof];
        let w = self.normal.map(|x| rate * x);
        let db = self.db;
        match self.system.formulation {
            Formulation::BodyFrame => {
                let v0 = apply(&self.lambda, cross(w, self.r0));
                v[db..db + 3].copy_from_slice(&v0);
            }
            Formulation::Inertial => {
                // ẋ = Ẋ − Ṙ₀ = Ω n × (X − R₀).
                for &(d, _) in &self.masses {
                    let x = [q[d], q[d + 1], q[d + 2]];
                    v[d..d + 3].copy_from_slice(&cross(w, x));
                }
                let c = apply_transpose(&self.lambda, self.centre);
                let xc = [0, 1, 2].map(|i| self.r0[i] + c[i]);
                v[db..db + 3].copy_from_slice(&cross(w, xc));
            }
        }
        v[db + 3..db + 6].copy_from_slice(&apply(&self.lambda, w));
        (q, v)
    }

    /// Node residual forces (into `res`), the body's radial and angular
    /// residual accelerations.
    fn residual(&self, qn: &[f64], rate: f64, res: &mut [f64]) -> (f64, f64) {
        let (q, v) = self.state(qn, rate);
        let mut a = vec![0.0; self.system.n_dof];
        self.model.accelerations(&q, &v, &mut a);
        let n = self.normal;
        let w2 = rate * rate;
        let perp = |x: [f64; 3]| {
            let k = dot(x, n);
            [0, 1, 2].map(|i| x[i] - k * n[i])
        };
        let db = self.db;
        let er = self.r0.map(|x| x / norm(self.r0));
        let radial = match self.system.formulation {
            Formulation::BodyFrame => {
                // A node's equation with the body's acceleration taken out
                // (it is zero in the equilibrium, and is the body's own
                // condition): m (r̈ + v̇₀ + ω̇ × r) = F − m c.
                let v0dot = [a[db], a[db + 1], a[db + 2]];
                let wdot = [a[db + 3], a[db + 4], a[db + 5]];
                for &(d, m) in &self.masses {
                    let wr = cross(wdot, [q[d], q[d + 1], q[d + 2]]);
                    for i in 0..3 {
                        res[d + i] = m * (a[d + i] + v0dot[i] + wr[i]);
                    }
                }
                dot(apply(&self.lambda, er), [a[db], a[db + 1], a[db + 2]])
            }
            Formulation::Inertial => {
                // R̈₀ = V̇_c − Λᵀ(ω̇ × c + ω × (ω × c)) and its own
                // centripetal balance R̈₀ + Ω² R₀⊥, both ~g: summed first.
                let c = apply_transpose(&self.lambda, self.centre);
                let wi = n.map(|x| rate * x);
                let wdot = apply_transpose(&self.lambda, [a[db + 3], a[db + 4], a[db + 5]]);
                let rot = cross(wdot, c);
                let cen = cross(wi, cross(wi, c));
                let r0p = perp(self.r0);
                let origin = [0, 1, 2].map(|i| (a[db + i] + w2 * r0p[i]) - rot[i] - cen[i]);
                for &(d, m) in &self.masses {
                    let xp = perp([q[d], q[d + 1], q[d + 2]]);
                    for i in 0..3 {
                        res[d + i] = m * ((a[d + i] + w2 * xp[i]) + origin[i]);
                    }
                }
                let xp = perp([0, 1, 2].map(|i| self.r0[i] + c[i]));
                dot(er, [0, 1, 2].map(|i| a[db + i] + w2 * xp[i]))
            }
        };
        let angular = norm([a[db + 3], a[db + 4], a[db + 5]]);
        (radial, angular)
    }

    /// Newton on the nodes at fixed `Ω`; returns the iterations used.
    fn solve_nodes(
        &self,
        qn: &mut [f64],
        rate: f64,
        tol: f64,
        max_iterations: usize,
    ) -> Result<(usize, f64), StaticError> {
        let nn = self.n_nodes;
        let mut res = vec![0.0; nn];
        let mut jac = Triplets::new(self.system.n_dof);
        let max = |r: &[f64]| r.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        self.residual(qn, rate, &mut res);
        let mut r_norm = max(&res);
        let w = rate * rate;
        for it in 0..max_iterations {
            if !r_norm.is_finite() {
                return Err(StaticError::NonFinite {
                    iteration: it,
                    dof: None,
                });
            }
            if r_norm <= tol {
                return Ok((it, r_norm));
            }
            let (q, _) = self.state(qn, rate);
            jac.clear();
            self.model.jacobian(&q, &mut jac);
            // ∂(m·a)/∂x = ∂F/∂x + m Ω² (E − n nᵀ) in either formulation: the
            // centrifugal term (−ω×(ω×r) in body axes, +Ω² X⊥ inertially).
            let nb = match self.system.formulation {
                Formulation::BodyFrame => apply(&self.lambda, self.normal),
                Formulation::Inertial => self.normal,
            };
            let mut entries: Vec<(usize, usize, f64)> = jac
                .entries
                .iter()
                .filter(|e| e.0 < nn && e.1 < nn)
                .copied()
                .collect();
            for &(d, m) in &self.masses {
                for i in 0..3 {
                    for j in 0..3 {
                        let e = if i == j { 1.0 } else { 0.0 } - nb[i] * nb[j];
                        entries.push((d + i, d + j, m * w * e));
                    }
                }
            }
            let b: Vec<f64> = res.iter().map(|x| -x).collect();
            let dx =
                sparse_solve(nn, &mut entries, &b).map_err(|_| StaticError::SingularJacobian {
                    iteration: it,
                    dof: 0,
                })?;
            // Backtracking on the residual norm.
            let mut step = 1.0;
            let base = qn.to_vec();
            loop {
                for i in 0..nn {
                    qn[i] = base[i] + step * dx[i];
                }
                self.residual(qn, rate, &mut res);
                let new = max(&res);
                if new < r_norm || step < 1e-6 {
                    if new >= r_norm {
                        // No decrease even for tiny steps: the round-off floor.
                        qn.copy_from_slice(&base);
                        self.residual(qn, rate, &mut res);
                        return Ok((it + 1, r_norm));
                    }
                    r_norm = new;
                    break;
                }
                step *= 0.5;
            }
        }
        Ok((max_iterations, r_norm))
    }
}

/// First guess: a tether hanging from one of the body's attachments is
/// turned about that attachment onto the local vertical (toward the side its
/// chord points to), each node keeping its distance from the attachment.
/// A single tether's relative equilibrium is radial; Newton from a tilted
/// stiff tether would have to turn it by steps limited by its axial
/// stiffness.
fn radial_guess(p: &Problem, qn: &mut [f64]) {
    let s = p.system;
    let er = p.r0.map(|x| x / norm(p.r0));
    let er_frame = match s.formulation {
        Formulation::BodyFrame => apply(&p.lambda, er),
        Formulation::Inertial => er,
    };
    for t in &s.tethers {
        let PointKind::Attached { offset, .. } = s.points[t.from].kind else {
            continue;
        };
        let anchor = match s.formulation {
            Formulation::BodyFrame => offset,
            Formulation::Inertial => apply_transpose(&p.lambda, offset),
        };
        let mut nodes: Vec<usize> = t.interior.clone().collect();
        nodes.push(t.to);
        if nodes.iter().any(|&k| s.points[k].kind != PointKind::Free) {
            continue;
        }
        let at = |qn: &[f64], k: usize| {
            let d = s.points[k].dof_offset;
            [0, 1, 2].map(|i| qn[d + i] - anchor[i])
        };
        let side = if dot(at(qn, t.to), er_frame) > 0.0 {
            1.0
        } else {
            -1.0
        };
        for &k in &nodes {
            let dist = norm(at(qn, k));
            let d = s.points[k].dof_offset;
            for i in 0..3 {
                qn[d + i] = anchor[i] + side * dist * er_frame[i];
            }
        }
    }
}

/// The relative equilibrium of `system` (one body, central gravity): see
/// the module docs. The given node positions are the first guess, with each
/// tether hanging from the body turned onto the local vertical.
pub fn relative_equilibrium(
    system: &System,
    model: &dyn Model,
) -> Result<RelativeEquilibrium, StaticError> {
    let body = system.bodies.first().expect("a system with a body");
    let mu = match system.gravity {
        Gravity::Central { mu, .. } => mu,
        _ => panic!("relative equilibrium needs central gravity (the spec checks it)"),
    };
    let (q0, _) = system.initial_state();
    let masses: Vec<(usize, f64)> = system
        .points
        .iter()
        .filter(|p| p.kind == PointKind::Free)
        .map(|p| (p.dof_offset, p.mass))
        .collect();
    let h = cross(body.position, body.velocity);
    let normal = h.map(|x| x / norm(h));
    let p = Problem {
        system,
        model,
        masses,
        n_nodes: body.dof_offset,
        db: body.dof_offset,
        r0: body.position,
        normal,
        lambda: body.attitude_matrix(),
        centre: body.centre_of_mass,
        q0: q0.clone(),
    };
    // Tolerances: forces far below the ones that matter (`1e-12` of the
    // largest weight), down to the round-off floor the line search finds.
    let r = norm(body.position);
    let g0 = mu / (r * r);
    let weight = p.masses.iter().map(|m| m.1).fold(0.0, f64::max) * g0;
    // Coordinates are only known to ε·|x|: the residual cannot go below
    // ~16 ε |x| k_max (|x| the nodes' distances from the body's `O`).
    let x_scale = q0[..p.n_nodes].iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let k_max = system
        .elements
        .iter()
        .map(|e| e.ea / e.rest_length)
        .fold(0.0, f64::max);
    let floor = 16.0 * f64::EPSILON * x_scale * k_max;
    let tol = (1e-12 * weight).max(floor);
    let accept = (1e-9 * weight).max(floor);
    let mut qn = q0[..p.n_nodes].to_vec();
    radial_guess(&p, &mut qn);
    let mut iterations = 0;
    let mut rates = [(mu / r.powi(3)).sqrt(), 0.0];
    rates[1] = rates[0] * (1.0 + 1e-7);
    let mut f = [0.0; 2];
    let mut res = vec![0.0; p.n_nodes];
    for k in 0..2 {
        let (it, _) = p.solve_nodes(&mut qn, rates[k], tol, 100)?;
        iterations += it;
        f[k] = p.residual(&qn, rates[k], &mut res).0;
    }
    // Secant on Ω for the body's radial balance.
    let mut best = if f[1].abs() < f[0].abs() { 1 } else { 0 };
    for _ in 0..30 {
        if f[best].abs() <= 1e-13 * g0 || f[1] == f[0] {
            break;
        }
        let next = rates[1] - f[1] * (rates[1] - rates[0]) / (f[1] - f[0]);
        let (it, _) = p.solve_nodes(&mut qn, next, tol, 100)?;
        iterations += it;
        let fn_ = p.residual(&qn, next, &mut res).0;
        rates = [rates[1], next];
        f = [f[1], fn_];
        best = 1;
        if (rates[1] - rates[0]).abs() <= 1e-15 * rates[1] {
            break;
        }
    }
    let rate = rates[best];
    let (it, residual) = p.solve_nodes(&mut qn, rate, tol, 100)?;
    iterations += it;
    let (body_radial, body_angular) = p.residual(&qn, rate, &mut res);
    if residual > accept || body_radial.abs() > 1e-9 * g0 {
        return Err(StaticError::NotConverged {
            iterations,
            residual: residual.max(body_radial.abs() * body.mass),
            tol_force: accept,
        });
    }
    let (q, v) = p.state(&qn, rate);
    Ok(RelativeEquilibrium {
        q,
        v,
        rate,
        iterations,
        residual,
        body_radial,
        body_angular,
    })
}
