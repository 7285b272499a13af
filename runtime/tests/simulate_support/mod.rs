//! A hand-written planar spring-network [`Model`] and the matching
//! [`System`], shared by the statics and simulate tests (included with
//! `#[path]`). Forces, Jacobian and energy are written out by hand, so the
//! runtime is tested independently of the code generator.
#![allow(dead_code, clippy::needless_range_loop, clippy::too_many_arguments)]

use tros_runtime::{ElementState, Energy, Model, Triplets};
use tros_spec::{
    Element, ErrorNorm, ExternalForce, Gravity, Initial, Kinks, Law, Method, Output, Point,
    PointKind, PointOrigin, Solver, System, Tether,
};

#[derive(Debug, Clone)]
pub struct Spring {
    pub a: usize,
    pub b: usize,
    pub rest_length: f64,
    pub ea: f64,
    pub tension_only: bool,
}

/// Planar points joined by springs `N = EF (L − l)/l`, in a uniform field.
#[derive(Debug, Clone)]
pub struct SpringNet {
    pub names: Vec<String>,
    pub mass: Vec<f64>,
    /// `Some(position)` for a fixed point.
    pub fixed: Vec<Option<[f64; 2]>>,
    pub offset: Vec<usize>,
    pub springs: Vec<Spring>,
    pub gravity: [f64; 2],
    pub external: Vec<(usize, [f64; 2])>,
    /// Forces become NaN once this point's x exceeds the value.
    pub nan_beyond_x: Option<(usize, f64)>,
    pub n_dof: usize,
    pub hash: String,
}

impl SpringNet {
    pub fn new(gravity: [f64; 2]) -> Self {
        SpringNet {
            names: vec![],
            mass: vec![],
            fixed: vec![],
            offset: vec![],
            springs: vec![],
            gravity,
            external: vec![],
            nan_beyond_x: None,
            n_dof: 0,
            hash: "0000000000000000".into(),
        }
    }
    pub fn add_point(&mut self, name: &str, mass: f64, fixed: Option<[f64; 2]>) -> usize {
        self.names.push(name.into());
        self.mass.push(mass);
        self.fixed.push(fixed);
        self.offset
            .push(if fixed.is_some() { 0 } else { self.n_dof });
        if fixed.is_none() {
            self.n_dof += 2;
        }
        self.names.len() - 1
    }
    pub fn add_spring(&mut self, a: usize, b: usize, rest_length: f64, ea: f64) {
        self.springs.push(Spring {
            a,
            b,
            rest_length,
            ea,
            tension_only: false,
        });
    }
    pub fn pos(&self, q: &[f64], i: usize) -> [f64; 2] {
        match self.fixed[i] {
            Some(p) => p,
            None => [q[self.offset[i]], q[self.offset[i] + 1]],
        }
    }
    fn tension(&self, s: &Spring, len: f64) -> f64 {
        let n = s.ea * (len - s.rest_length) / s.rest_length;
        if s.tension_only {
            n.max(0.0)
        } else {
            n
        }
    }
    fn poisoned(&self, q: &[f64]) -> bool {
        self.nan_beyond_x
            .is_some_and(|(i, x)| self.pos(q, i)[0] > x)
    }

    /// The matching expanded system: point `i` has position from `q0`
    /// (free points) or its fixed position; each spring is one element of
    /// its own one-element tether, unless `tethers` groups them.
    pub fn system(&self, q0: &[f64], v0: &[f64], tethers: &[Tether]) -> System {
        let points = (0..self.names.len())
            .map(|i| Point {
                name: self.names[i].clone(),
                mass: self.mass[i],
                position: self.pos(q0, i).to_vec(),
                velocity: match self.fixed[i] {
                    Some(_) => vec![0.0, 0.0],
                    None => vec![v0[self.offset[i]], v0[self.offset[i] + 1]],
                },
                kind: if self.fixed[i].is_some() {
                    PointKind::Fixed
                } else {
                    PointKind::Free
                },
                dof_offset: self.offset[i],
                origin: PointOrigin::Node,
            })
            .collect();
        let elements = self
            .springs
            .iter()
            .enumerate()
            .map(|(k, s)| Element {
                name: format!("spring#{}", k + 1),
                tether: 0,
                a: s.a,
                b: s.b,
                rest_length: s.rest_length,
                ea: s.ea,
                law: if s.tension_only {
                    Law::TensionOnly
                } else {
                    Law::Bilateral
                },
            })
            .collect();
        System {
            name: "springs".into(),
            source: "test".into(),
            spec_hash: self.hash.clone(),
            dimensions: 2,
            gravity: Gravity::Uniform(self.gravity.to_vec()),
            points,
            elements,
            tethers: tethers.to_vec(),
            forces: self
                .external
                .iter()
                .map(|(p, f)| ExternalForce {
                    point: *p,
                    force: f.to_vec(),
                })
                .collect(),
            initial: Initial::AsGiven,
            solver: Solver {
                method: Method::Rkf45,
                error_norm: ErrorNorm::Max,
                kinks: Kinks::Locate,
                t_end: 1.0,
                atol: 1e-10,
                rtol: 1e-10,
                initial_step: None,
                min_step: 1e-14,
                max_step: f64::INFINITY,
                max_steps: 10_000_000,
            },
            output: Output {
                interval: 0.1,
                shape_times: vec![],
                plots: false,
                nodes: Default::default(),
            },
            n_dof: self.n_dof,
            n_coords: self.n_dof,
            bodies: Vec::new(),
            deployers: Vec::new(),
            formulation: Default::default(),
        }
    }
}

impl Model for SpringNet {
    fn name(&self) -> &str {
        "springs"
    }
    fn spec_hash(&self) -> &str {
        &self.hash
    }
    fn dimensions(&self) -> usize {
        2
    }
    fn n_dof(&self) -> usize {
        self.n_dof
    }
    fn n_points(&self) -> usize {
        self.names.len()
    }
    fn n_elements(&self) -> usize {
        self.springs.len()
    }
    fn n_events(&self) -> usize {
        self.springs.iter().filter(|s| s.tension_only).count()
    }
    fn forces(&self, q: &[f64], f: &mut [f64]) {
        f.iter_mut().for_each(|x| *x = 0.0);
        if self.poisoned(q) {
            f.iter_mut().for_each(|x| *x = f64::NAN);
            return;
        }
        for i in 0..self.names.len() {
            if self.fixed[i].is_none() {
                let o = self.offset[i];
                f[o] += self.mass[i] * self.gravity[0];
                f[o + 1] += self.mass[i] * self.gravity[1];
            }
        }
        for &(i, p) in &self.external {
            if self.fixed[i].is_none() {
                f[self.offset[i]] += p[0];
                f[self.offset[i] + 1] += p[1];
            }
        }
        for s in &self.springs {
            let (xa, xb) = (self.pos(q, s.a), self.pos(q, s.b));
            let d = [xb[0] - xa[0], xb[1] - xa[1]];
            let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
            let n = self.tension(s, len);
            let fa = [n * d[0] / len, n * d[1] / len];
            if self.fixed[s.a].is_none() {
                f[self.offset[s.a]] += fa[0];
                f[self.offset[s.a] + 1] += fa[1];
            }
            if self.fixed[s.b].is_none() {
                f[self.offset[s.b]] -= fa[0];
                f[self.offset[s.b] + 1] -= fa[1];
            }
        }
    }
    fn accelerations(&self, q: &[f64], _v: &[f64], a: &mut [f64]) {
        self.forces(q, a);
        for i in 0..self.names.len() {
            if self.fixed[i].is_none() {
                a[self.offset[i]] /= self.mass[i];
                a[self.offset[i] + 1] /= self.mass[i];
            }
        }
    }
    fn jacobian(&self, q: &[f64], jac: &mut Triplets) {
        for s in &self.springs {
            let (xa, xb) = (self.pos(q, s.a), self.pos(q, s.b));
            let d = [xb[0] - xa[0], xb[1] - xa[1]];
            let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
            let n = self.tension(s, len);
            let u = [d[0] / len, d[1] / len];
            let axial = if s.tension_only && len <= s.rest_length {
                0.0
            } else {
                s.ea / s.rest_length
            };
            // ∂f_a/∂x_b = (EF/l) u uᵀ + (N/L)(I − u uᵀ).
            let mut k = [[0.0; 2]; 2];
            for r in 0..2 {
                for c in 0..2 {
                    let id = if r == c { 1.0 } else { 0.0 };
                    k[r][c] = axial * u[r] * u[c] + n / len * (id - u[r] * u[c]);
                }
            }
            let blocks = [
                (s.a, s.b, 1.0),
                (s.a, s.a, -1.0),
                (s.b, s.a, 1.0),
                (s.b, s.b, -1.0),
            ];
            for (row_pt, col_pt, sign) in blocks {
                if self.fixed[row_pt].is_some() || self.fixed[col_pt].is_some() {
                    continue;
                }
                for r in 0..2 {
                    for c in 0..2 {
                        jac.push(
                            self.offset[row_pt] + r,
                            self.offset[col_pt] + c,
                            sign * k[r][c],
                        );
                    }
                }
            }
        }
    }
    fn mass_matrix(&self, _q: &[f64], m: &mut Triplets) {
        for i in 0..self.names.len() {
            if self.fixed[i].is_none() {
                m.push(self.offset[i], self.offset[i], self.mass[i]);
                m.push(self.offset[i] + 1, self.offset[i] + 1, self.mass[i]);
            }
        }
    }
    fn energy(&self, q: &[f64], v: &[f64]) -> Energy {
        let mut e = Energy::default();
        for i in 0..self.names.len() {
            if self.fixed[i].is_none() {
                let o = self.offset[i];
                e.kinetic += 0.5 * self.mass[i] * (v[o] * v[o] + v[o + 1] * v[o + 1]);
                e.gravity -= self.mass[i] * (self.gravity[0] * q[o] + self.gravity[1] * q[o + 1]);
            }
        }
        for &(i, p) in &self.external {
            let x = self.pos(q, i);
            e.external -= p[0] * x[0] + p[1] * x[1];
        }
        for s in &self.springs {
            let (xa, xb) = (self.pos(q, s.a), self.pos(q, s.b));
            let len = ((xb[0] - xa[0]).powi(2) + (xb[1] - xa[1]).powi(2)).sqrt();
            let n = self.tension(s, len);
            e.elastic += n * n * s.rest_length / (2.0 * s.ea);
        }
        e
    }
    fn element_states(&self, q: &[f64], out: &mut [ElementState]) {
        for (s, o) in self.springs.iter().zip(out) {
            let (xa, xb) = (self.pos(q, s.a), self.pos(q, s.b));
            let len = ((xb[0] - xa[0]).powi(2) + (xb[1] - xa[1]).powi(2)).sqrt();
            *o = ElementState {
                tension: self.tension(s, len),
                length: len,
                strain: (len - s.rest_length) / s.rest_length,
            };
        }
    }
    fn events(&self, q: &[f64], g: &mut [f64]) {
        for (s, g) in self.springs.iter().filter(|s| s.tension_only).zip(g) {
            let (xa, xb) = (self.pos(q, s.a), self.pos(q, s.b));
            let len = ((xb[0] - xa[0]).powi(2) + (xb[1] - xa[1]).powi(2)).sqrt();
            *g = len - s.rest_length;
        }
    }
    fn event_element(&self, k: usize) -> usize {
        self.springs
            .iter()
            .enumerate()
            .filter(|(_, s)| s.tension_only)
            .nth(k)
            .map(|(i, _)| i)
            .unwrap_or(0)
    }
    fn positions(&self, q: &[f64], out: &mut [f64]) {
        for i in 0..self.names.len() {
            let p = self.pos(q, i);
            out[2 * i] = p[0];
            out[2 * i + 1] = p[1];
        }
    }
    fn velocities(&self, _q: &[f64], v: &[f64], out: &mut [f64]) {
        for i in 0..self.names.len() {
            let (a, b) = match self.fixed[i] {
                Some(_) => (0.0, 0.0),
                None => (v[self.offset[i]], v[self.offset[i] + 1]),
            };
            out[2 * i] = a;
            out[2 * i + 1] = b;
        }
    }
}

/// A tether `from` → `to` through `n − 1` free interior nodes of mass
/// `node_mass`, `n` equal elements of rest length `rest/n`. Returns the net,
/// its initial `q` (interior nodes straight between the ends) and the
/// tether record (points: from, to, then interior).
pub fn straight_tether(
    from: [f64; 2],
    to: [f64; 2],
    from_fixed: bool,
    to_fixed: bool,
    end_mass: f64,
    n: usize,
    rest: f64,
    ea: f64,
    node_mass: f64,
    gravity: [f64; 2],
) -> (SpringNet, Vec<f64>, Tether) {
    let mut net = SpringNet::new(gravity);
    let mut q = Vec::new();
    let a = net.add_point("from", end_mass, if from_fixed { Some(from) } else { None });
    if !from_fixed {
        q.extend_from_slice(&from);
    }
    let b = net.add_point("to", end_mass, if to_fixed { Some(to) } else { None });
    if !to_fixed {
        q.extend_from_slice(&to);
    }
    let mut prev = a;
    for k in 1..n {
        let u = k as f64 / n as f64;
        let p = net.add_point(&format!("t[{k}]"), node_mass, None);
        q.push(from[0] + u * (to[0] - from[0]));
        q.push(from[1] + u * (to[1] - from[1]));
        net.add_spring(prev, p, rest / n as f64, ea);
        prev = p;
    }
    net.add_spring(prev, b, rest / n as f64, ea);
    let tether = Tether {
        name: "t".into(),
        from: a,
        to: b,
        elements: 0..n,
        interior: 2..n + 1,
        rest_length: rest,
        ea,
        mass_per_length: 0.0,
        law: Law::Bilateral,
    };
    (net, q, tether)
}
