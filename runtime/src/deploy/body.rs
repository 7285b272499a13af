//! A deploying body (`docs/deployment.md`, "A deployer at a body"): the
//! rigid composite of the body and its store (a point mass `m_s(n)` at the
//! exit attachment `E`), and the changes of its motion that births,
//! captures and the exit dashpot make.
//!
//! Node unknowns are relative to the body (`docs/spatial-model.md`), so a
//! change of the body's velocity moves every node's rates unless they are
//! corrected: [`Composite::rigid_change`] changes the body's motion and keeps
//! every node's inertial velocity (or acceleration: the relations are
//! linear, so the same code serves `v` and `v̇`). Every vector here is
//! relative (to the body's `O` or the composite's centre of mass), never a
//! difference of ~7·10⁶ m positions.

use tros_spec::{Formulation, PointKind, System};

use crate::model::BodyState;

pub(crate) type V3 = [f64; 3];
type M3 = [[f64; 3]; 3];

pub(crate) fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
pub(crate) fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub(crate) fn scale(k: f64, a: V3) -> V3 {
    [k * a[0], k * a[1], k * a[2]]
}
pub(crate) fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
pub(crate) fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn mul(m: &M3, x: V3) -> V3 {
    [dot(m[0], x), dot(m[1], x), dot(m[2], x)]
}
fn mul_t(m: &M3, x: V3) -> V3 {
    [0, 1, 2].map(|j| m[0][j] * x[0] + m[1][j] * x[1] + m[2][j] * x[2])
}
fn inverse(m: &M3) -> M3 {
    let c = |i: usize, j: usize| {
        let (i1, i2, j1, j2) = ((i + 1) % 3, (i + 2) % 3, (j + 1) % 3, (j + 2) % 3);
        m[i1][j1] * m[i2][j2] - m[i1][j2] * m[i2][j1]
    };
    let det = m[0][0] * c(0, 0) + m[0][1] * c(0, 1) + m[0][2] * c(0, 2);
    // The adjugate is the cofactors' transpose.
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = c(j, i) / det;
        }
    }
    out
}
/// Solve `K x = b` (3×3).
pub(crate) fn solve(k: &M3, b: V3) -> V3 {
    mul(&inverse(k), b)
}

/// The body and its store as one rigid body at an instant.
pub(crate) struct Composite {
    pub mass: f64,
    /// Centre of mass from `O`, body axes.
    com_body: V3,
    /// `E` from `O`, body axes.
    pub exit_body: V3,
    /// Inverse inertia about the centre of mass, inertial axes.
    inertia_inv: M3,
    /// `Λ` (inertial → body components).
    pub lambda: M3,
    /// `ω`, body axes.
    pub omega: V3,
    formulation: Formulation,
    /// The body's own centre of mass from `O`, body axes (the inertial
    /// formulation's translational velocity is its velocity).
    body_com: V3,
}

impl Composite {
    /// The composite with `n` nodes deployed (store `m_s(n)`), in the body
    /// state `s`.
    pub fn of(system: &System, n: usize, s: &BodyState) -> Self {
        let d = system.deployers.first().expect("a deployer");
        let b = &system.bodies[0];
        let PointKind::Attached { offset: p, .. } = system.points[d.exit].kind else {
            unreachable!("a deploying body's exit is an attachment")
        };
        let (mb, c) = (b.mass, b.centre_of_mass);
        let ms = d.store_mass(n).max(0.0);
        let m = mb + ms;
        let g = scale(1.0 / m, add(scale(mb, c), scale(ms, p)));
        let parallel = |k: f64, r: V3| -> M3 {
            let rr = dot(r, r);
            std::array::from_fn(|i| {
                std::array::from_fn(|j| k * ((if i == j { rr } else { 0.0 }) - r[i] * r[j]))
            })
        };
        let (pb, ps) = (parallel(mb, sub(c, g)), parallel(ms, sub(p, g)));
        let j: M3 = std::array::from_fn(|i| {
            std::array::from_fn(|k| b.inertia[3 * i + k] + pb[i][k] + ps[i][k])
        });
        let lambda: M3 = std::array::from_fn(|i| std::array::from_fn(|k| s.rotation[3 * i + k]));
        // Inertial axes: Λᵀ J Λ; its inverse Λᵀ J⁻¹ Λ.
        let ji = inverse(&j);
        let inertia_inv: M3 = std::array::from_fn(|i| {
            std::array::from_fn(|k| {
                let mut x = 0.0;
                for a in 0..3 {
                    for bb in 0..3 {
                        x += lambda[a][i] * ji[a][bb] * lambda[bb][k];
                    }
                }
                x
            })
        });
        Composite {
            mass: m,
            com_body: g,
            exit_body: p,
            inertia_inv,
            lambda,
            omega: s.angular_velocity,
            formulation: system.formulation,
            body_com: c,
        }
    }

    /// A body-fixed point (from `O`, body axes) relative to the centre of
    /// mass, inertial axes.
    pub fn relative_to_com(&self, x_body: V3) -> V3 {
        mul_t(&self.lambda, sub(x_body, self.com_body))
    }

    /// A frame vector (the formulation's components) in inertial axes.
    pub fn to_inertial(&self, x: V3) -> V3 {
        match self.formulation {
            Formulation::BodyFrame => mul_t(&self.lambda, x),
            Formulation::Inertial => x,
        }
    }
    pub fn to_frame(&self, x: V3) -> V3 {
        match self.formulation {
            Formulation::BodyFrame => mul(&self.lambda, x),
            Formulation::Inertial => x,
        }
    }

    /// A node's frame coordinates (relative to `O`) in body axes.
    pub fn node_body(&self, r: V3) -> V3 {
        match self.formulation {
            Formulation::BodyFrame => r,
            Formulation::Inertial => mul(&self.lambda, r),
        }
    }

    /// `ω` in inertial axes.
    pub fn omega_inertial(&self) -> V3 {
        mul_t(&self.lambda, self.omega)
    }

    /// The collision matrix of the composite at `r` (from the centre of
    /// mass, inertial axes) for a point mass `m`:
    /// `K = (1/m + 1/M) E − [r]× I⁻¹ [r]×`.
    pub fn collision(&self, m: f64, r: V3) -> M3 {
        let e = |i: usize| {
            let mut x = [0.0; 3];
            x[i] = 1.0;
            x
        };
        let cols = [0, 1, 2].map(|i| {
            let t = cross(r, mul(&self.inertia_inv, cross(r, e(i))));
            sub(scale(1.0 / m + 1.0 / self.mass, e(i)), t)
        });
        std::array::from_fn(|i| [cols[0][i], cols[1][i], cols[2][i]])
    }

    /// Velocity changes `(ΔV_G, Δω)` (inertial) of an impulse `j` at `r`.
    pub fn impulse(&self, j: V3, r: V3) -> (V3, V3) {
        (
            scale(1.0 / self.mass, j),
            mul(&self.inertia_inv, cross(r, j)),
        )
    }

    /// The body turns by `Δω` (inertial).
    pub fn turn(&mut self, dw: V3) {
        self.omega = add(self.omega, mul(&self.lambda, dw));
    }

    /// `Δω` (inertial) of an angular impulse `h` (a couple).
    pub fn couple(&self, h: V3) -> V3 {
        mul(&self.inertia_inv, h)
    }

    /// Change the body's motion by `(ΔV_G, Δω)` (inertial; velocities or
    /// accelerations) in `slots` (`v` or `v̇`), keeping every node's
    /// inertial one: `q` holds the nodes' frame coordinates, the body's
    /// slots start at `db`.
    pub fn rigid_change(&self, q: &[f64], slots: &mut [f64], db: usize, dvg: V3, dw: V3) {
        // O's: ΔṘ₀ = ΔV_G + Δω × (R₀ − X_G).
        let dr0 = add(dvg, cross(dw, self.relative_to_com([0.0; 3])));
        let dwb = mul(&self.lambda, dw);
        let dt = match self.formulation {
            Formulation::BodyFrame => mul(&self.lambda, dr0),
            // The body's own centre of mass: ΔṘ₀ + Δω × Λᵀc.
            Formulation::Inertial => add(dr0, cross(dw, mul_t(&self.lambda, self.body_com))),
        };
        for i in 0..3 {
            slots[db + i] += dt[i];
            slots[db + 3 + i] += dwb[i];
        }
        for d in (0..db).step_by(3) {
            let dn = match self.formulation {
                Formulation::BodyFrame => {
                    let r = [q[d], q[d + 1], q[d + 2]];
                    add(dt, cross(dwb, r))
                }
                Formulation::Inertial => dr0,
            };
            for i in 0..3 {
                slots[d + i] -= dn[i];
            }
        }
    }

    /// Translate the body by `delta` (inertial), keeping every node's
    /// inertial position and velocity: `R₀` at `q[db..]`.
    pub fn shift(&self, q: &mut [f64], v: &mut [f64], db: usize, delta: V3) {
        for i in 0..3 {
            q[db + i] += delta[i];
        }
        let df = self.to_frame(delta);
        // Body axes: a node's rates are relative to the turning axes, so
        // moving its coordinates by −Λδ moves its rates by ω × Λδ.
        let dv = match self.formulation {
            Formulation::BodyFrame => cross(self.omega, df),
            Formulation::Inertial => [0.0; 3],
        };
        for d in (0..db).step_by(3) {
            for i in 0..3 {
                q[d + i] -= df[i];
                v[d + i] += dv[i];
            }
        }
    }

    /// A body-axes vector in inertial axes.
    pub fn body_to_inertial(&self, x: V3) -> V3 {
        mul_t(&self.lambda, x)
    }

    /// `E` in the formulation's frame coordinates (from `O`).
    pub fn exit_frame(&self) -> V3 {
        match self.formulation {
            Formulation::BodyFrame => self.exit_body,
            Formulation::Inertial => mul_t(&self.lambda, self.exit_body),
        }
    }

    /// A node's velocity relative to the body point it is at (inertial
    /// axes), from its frame coordinates `r` and rates `rd`.
    pub fn relative_velocity(&self, r: V3, rd: V3) -> V3 {
        match self.formulation {
            Formulation::BodyFrame => mul_t(&self.lambda, rd),
            Formulation::Inertial => sub(rd, cross(self.omega_inertial(), r)),
        }
    }

    /// The frame rates a node at frame coordinates `r` needs for the
    /// velocity `w` (inertial) relative to the body point it is at.
    pub fn rates_for(&self, r: V3, w: V3) -> V3 {
        match self.formulation {
            Formulation::BodyFrame => mul(&self.lambda, w),
            Formulation::Inertial => add(w, cross(self.omega_inertial(), r)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn collision_matrix_is_the_impulse_response() {
        // K J is the relative velocity an impulse pair J makes between a
        // point mass m and the body point at r: J/m + ΔV_G + Δω × r.
        let k = [[2.0, 0.3, -0.1], [0.3, 3.0, 0.2], [-0.1, 0.2, 4.0]];
        let c = Composite {
            mass: 7.0,
            com_body: [0.0; 3],
            exit_body: [0.0; 3],
            inertia_inv: inverse(&k),
            lambda: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            omega: [0.0; 3],
            formulation: Formulation::Inertial,
            body_com: [0.0; 3],
        };
        let (m, r, j) = (0.5, [0.4, -1.2, 0.7], [0.3, 0.1, -0.8]);
        let (dv, dw) = c.impulse(scale(-1.0, j), r);
        let rel = sub(scale(1.0 / m, j), add(dv, cross(dw, r)));
        let kj = mul(&c.collision(m, r), j);
        for i in 0..3 {
            assert!((rel[i] - kj[i]).abs() < 1e-14, "{rel:?} {kj:?}");
        }
    }
}
