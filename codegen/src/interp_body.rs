//! The interpreter of a system with a rigid body: the kernels of a
//! [`BodyIr`] evaluated by tapes in the order the emitted code uses (context,
//! attachments, element forces, body accelerations, nodes). Scalar and
//! unhurried: it is the reference semantics and runs uncompiled specs.

use crate::interp::{live, nonzero_block};
use crate::ir::{ExprId, Graph};
use crate::lower::{BodyIr, ElementRun, ModelIr, PointRun};
use crate::tape::Tape;

struct T {
    tape: Tape,
}

impl T {
    fn new(g: &Graph, outputs: &[ExprId]) -> Self {
        T {
            tape: Tape::new(g, outputs),
        }
    }
    /// `env` holds every symbol's value, by symbol number.
    fn eval(&self, env: &[f64]) -> Vec<f64> {
        self.tape.eval_vec(env)
    }
}

struct ElementT {
    attached: [Option<usize>; 2],
    stride: usize,
    force: T,
    jacobian: T,
    jacobian_at: Vec<(usize, usize)>,
    states: T,
    energy: T,
    event: Option<T>,
    runs: Vec<ElementRun>,
}

struct NodeT {
    force: T,
    jacobian: T,
    jacobian_at: Vec<(usize, usize)>,
    acceleration: T,
    energy: T,
    position: T,
    velocity: T,
    momentum: T,
    mass: T,
    mass_at: Vec<(usize, usize)>,
    runs: Vec<PointRun>,
}

/// One of a deploying tether's kernels (the exit element, the newest).
struct DeployT {
    force: T,
    /// Every entry of the local Jacobian (`[qa, second]` row-major).
    jacobian: T,
    states: T,
    energy: T,
    event: Option<T>,
    /// tension, length, strain, ∂U/∂l₁.
    exit_state: T,
}

impl DeployT {
    fn new(g: &Graph, k: &crate::lower::ExitKernel) -> Self {
        DeployT {
            force: T::new(g, &k.eval_force),
            jacobian: T::new(g, &k.eval_jacobian),
            states: T::new(g, &[k.tension, k.length, k.strain]),
            energy: T::new(g, &[k.energy]),
            event: k.event.map(|e| T::new(g, &[e])),
            exit_state: T::new(g, &[k.tension, k.length, k.strain, k.energy_rate]),
        }
    }
}

/// A deploying body's tether: its two kernels and where they sit.
struct BodyDeploy {
    exit: DeployT,
    newest: DeployT,
    first_dof: usize,
    far_dof: usize,
    /// `E`'s attachment.
    attachment: usize,
    exit_element: usize,
    exit_event: Option<usize>,
    first_element: usize,
    first_event: Option<usize>,
    /// `(μ, L_tot, l)` of the store.
    store: [f64; 3],
    body_coords: usize,
}

/// Symbol numbers of a group `prefix0 … prefix{n−1}` (`None` if unused).
fn syms(g: &Graph, prefix: &str, n: usize) -> Vec<Option<usize>> {
    (0..n)
        .map(|i| g.symbol_index(&format!("{prefix}{i}")).map(|s| s as usize))
        .collect()
}

/// Interpreter of a body system.
pub struct BodyInterpreter {
    n_symbols: usize,
    n_dof: usize,
    n_points: usize,
    n_elements: usize,
    cb: usize,
    db: usize,
    n_body_coords: usize,
    n_attachments: usize,
    attachment_points: Vec<usize>,
    event_elements: Vec<usize>,
    body_name: String,
    s_bq: Vec<Option<usize>>,
    s_w: Vec<Option<usize>>,
    s_o: Vec<Option<usize>>,
    s_l: Vec<Option<usize>>,
    s_q: Vec<Option<usize>>,
    s_v: Vec<Option<usize>>,
    s_f: Vec<Option<usize>>,
    s_ab: Vec<Option<usize>>,
    s_fa: Vec<Option<usize>>,
    s_qa: Vec<Option<usize>>,
    s_qb: Vec<Option<usize>>,
    s_qe: Vec<Option<usize>>,
    s_l1: Option<usize>,
    s_store: Option<usize>,
    deploy: Option<BodyDeploy>,
    context: T,
    attachments: T,
    body_force: T,
    body_acc: T,
    body_acc_reference: T,
    body_rates: T,
    body_energy: T,
    body_momentum: T,
    body_state: T,
    att_position: T,
    att_velocity: T,
    gimbal: Option<T>,
    mass_matrix: Vec<f64>,
    store_block: Option<T>,
    elements: Vec<ElementT>,
    nodes: Vec<NodeT>,
}

fn set(env: &mut [f64], s: &[Option<usize>], vals: &[f64]) {
    for (k, x) in s.iter().zip(vals) {
        if let Some(k) = k {
            env[*k] = *x;
        }
    }
}

impl BodyInterpreter {
    pub fn from_ir(ir: &ModelIr) -> Self {
        let b: &BodyIr = ir.body.as_ref().expect("a body system");
        let g = &ir.graph;
        let na = b.attachments.len();
        let fa_names: Vec<Option<usize>> = (0..na)
            .flat_map(|k| syms(g, &format!("fa{k}_"), 3))
            .collect();
        let elements = ir
            .elements
            .iter()
            .map(|k| {
                let n = k.n_local();
                let jac = nonzero_block(&k.eval_jacobian, n);
                ElementT {
                    attached: k.attached,
                    stride: k.stride,
                    force: T::new(g, &k.eval_force),
                    jacobian: T::new(g, &jac.iter().map(|e| e.2).collect::<Vec<_>>()),
                    jacobian_at: jac.iter().map(|e| (e.0, e.1)).collect(),
                    states: T::new(g, &[k.tension, k.length, k.strain]),
                    energy: T::new(g, &[k.energy]),
                    event: k.event.map(|e| T::new(g, &[e])),
                    runs: k.runs.clone(),
                }
            })
            .collect();
        let nodes = b
            .nodes
            .iter()
            .map(|k| {
                // Entries that are not the constant zero, in the emitted
                // order: own block, coupling (and its transpose), body share.
                let mut blocks = Vec::new();
                let mut at = Vec::new();
                let parts: [(&[ExprId], usize, usize, usize); 3] = [
                    (&k.mass_block, 3, 0, 0),
                    (&k.coupling, 6, 0, 3),
                    (&k.body_block, 6, 3, 3),
                ];
                for (block, cols, r0, c0) in parts {
                    for (e, &x) in block.iter().enumerate() {
                        if x != Graph::ZERO {
                            blocks.push(x);
                            at.push((r0 + e / cols, c0 + e % cols));
                        }
                    }
                }
                let jac = nonzero_block(&k.jacobian, 3);
                NodeT {
                    force: T::new(g, &k.force),
                    jacobian: T::new(g, &jac.iter().map(|e| e.2).collect::<Vec<_>>()),
                    jacobian_at: jac.iter().map(|e| (e.0, e.1)).collect(),
                    acceleration: T::new(g, &k.acceleration),
                    energy: T::new(g, &[k.kinetic, k.gravity, k.external]),
                    position: T::new(g, &k.position),
                    velocity: T::new(g, &k.velocity),
                    momentum: T::new(g, &k.momentum),
                    mass: T::new(g, &blocks),
                    mass_at: at,
                    runs: k.runs.clone(),
                }
            })
            .collect();
        let att_pos: Vec<ExprId> = b
            .attachments
            .iter()
            .flat_map(|a| a.position.clone())
            .collect();
        let att_vel: Vec<ExprId> = b
            .attachments
            .iter()
            .flat_map(|a| a.velocity.clone())
            .collect();
        let att_frame: Vec<ExprId> = b
            .attachments
            .iter()
            .flat_map(|a| a.frame_position.clone())
            .collect();
        let mut state = b.coords[..3].to_vec();
        state.extend(&b.origin_velocity);
        state.extend(&b.context[3..]);
        state.extend(&b.rates[3..]);
        BodyInterpreter {
            n_symbols: g.symbols().len(),
            n_dof: ir.n_dof,
            n_points: ir.n_points,
            n_elements: ir.n_elements,
            cb: b.coord_offset,
            db: b.dof_offset,
            n_body_coords: b.coords.len(),
            n_attachments: na,
            attachment_points: b.attachments.iter().map(|a| a.point).collect(),
            event_elements: ir.event_elements.clone(),
            body_name: b.name.clone(),
            s_bq: syms(g, "bq", b.coords.len()),
            s_w: syms(g, "w", 6),
            s_o: syms(g, "o", 3),
            s_l: syms(g, "l", 9),
            s_q: syms(g, "q", 3),
            s_v: syms(g, "v", 3),
            s_f: syms(g, "f", 3),
            s_ab: syms(g, "ab", 6),
            s_fa: fa_names,
            s_qa: syms(g, "qa", 3),
            s_qb: syms(g, "qb", 3),
            s_qe: syms(g, "qe", 3),
            s_l1: g.symbol_index("exit_l").map(|s| s as usize),
            s_store: g.symbol_index("store_m").map(|s| s as usize),
            deploy: ir.deploy.as_ref().map(|d| BodyDeploy {
                exit: DeployT::new(g, &d.exit),
                newest: DeployT::new(g, &d.newest),
                first_dof: d.first_dof,
                far_dof: d.far_dof,
                attachment: d
                    .exit_attachment
                    .expect("a deploying body's E is an attachment"),
                exit_element: d.exit_element,
                exit_event: d.exit_event,
                first_element: d.first_element,
                first_event: d.first_event,
                store: d.store.expect("a deploying body carries the store"),
                body_coords: d.body_coords,
            }),
            context: T::new(g, &b.context),
            attachments: T::new(g, &att_frame),
            body_force: T::new(g, &b.force),
            body_acc: T::new(g, &b.acceleration),
            body_acc_reference: T::new(g, &b.reference_acceleration),
            body_rates: T::new(g, &b.coordinate_rates),
            body_energy: T::new(g, &[b.kinetic, b.gravity]),
            body_momentum: T::new(g, &b.momentum),
            body_state: T::new(g, &state),
            att_position: T::new(g, &att_pos),
            att_velocity: T::new(g, &att_vel),
            gimbal: b.gimbal.map(|c| T::new(g, &[c])),
            mass_matrix: b.mass_matrix.clone(),
            store_block: b.store_block.as_ref().map(|x| T::new(g, x)),
            elements,
            nodes,
        }
    }

    pub fn n_dof(&self) -> usize {
        self.n_dof
    }
    pub fn n_coords(&self) -> usize {
        self.cb + self.n_body_coords + if self.deploy.is_some() { 2 } else { 0 }
    }

    /// Deployed material nodes in `q` (0 without a deployer).
    fn nd(&self, q: &[f64]) -> usize {
        match &self.deploy {
            Some(d) => (q.len() - d.first_dof - 2 - d.body_coords) / 3,
            None => 0,
        }
    }

    /// Where the body's coordinates and velocities start: after the
    /// deployed nodes for a deploying body (the same in `q` and `v`).
    fn offsets(&self, q: &[f64]) -> (usize, usize) {
        match &self.deploy {
            Some(d) => {
                let c = d.first_dof + 3 * self.nd(q);
                (c, c)
            }
            None => (self.cb, self.db),
        }
    }
    pub fn n_events(&self) -> usize {
        self.event_elements.len()
    }
    pub fn event_element(&self, k: usize) -> usize {
        self.event_elements[k]
    }
    pub fn n_points(&self) -> usize {
        self.n_points
    }
    pub fn n_elements(&self) -> usize {
        self.n_elements
    }

    /// Environment with the body's coordinates, velocities (if given), the
    /// context and the attachment positions set; returns it and the
    /// attachment positions.
    fn env(&self, q: &[f64], v: Option<&[f64]>) -> (Vec<f64>, Vec<f64>) {
        let mut env = vec![0.0; self.n_symbols];
        let (cb, db) = self.offsets(q);
        set(&mut env, &self.s_bq, &q[cb..cb + self.n_body_coords]);
        if let Some(v) = v {
            set(&mut env, &self.s_w, &v[db..db + 6]);
        }
        if let Some(d) = &self.deploy {
            let [mu, total, l] = d.store;
            let store = mu * (total - (self.nd(q) as f64 + 0.5) * l);
            set(&mut env, &[self.s_store], &[store]);
            set(&mut env, &[self.s_l1], &[q[q.len() - 2]]);
        }
        let ctx = self.context.eval(&env);
        set(&mut env, &self.s_o, &ctx[..3]);
        set(&mut env, &self.s_l, &ctx[3..]);
        let att = self.attachments.eval(&env);
        (env, att)
    }

    /// Calls `f(kernel, instance, element, dof_a, dof_b, event)` for every
    /// element with its end coordinates loaded into `env`.
    fn each_element(
        &self,
        env: &mut [f64],
        q: &[f64],
        att: &[f64],
        mut f: impl FnMut(&ElementT, &[f64], usize, usize, usize, usize),
    ) {
        let nd = self.nd(q);
        for k in &self.elements {
            for r in &k.runs {
                for i in 0..live(r.count, r.deployed, nd) {
                    let da = r.dof_a
                        + if k.attached[0].is_none() {
                            i * k.stride
                        } else {
                            0
                        };
                    let db = r.dof_b
                        + if k.attached[1].is_none() {
                            i * k.stride
                        } else {
                            0
                        };
                    let ends = [
                        (k.attached[0], da, &self.s_qa),
                        (k.attached[1], db, &self.s_qb),
                    ];
                    for (attached, d, s) in ends {
                        let x = match attached {
                            Some(a) => &att[3 * a..3 * a + 3],
                            None => &q[d..d + 3],
                        };
                        set(env, s, x);
                    }
                    f(k, env, r.element + i, da, db, r.event + i);
                }
            }
        }
    }

    /// Element forces into `f` (node dofs) and the attachment forces.
    fn element_forces(&self, env: &mut [f64], q: &[f64], att: &[f64], f: &mut [f64]) -> Vec<f64> {
        let mut fa = vec![0.0; 3 * self.n_attachments];
        self.each_element(env, q, att, |k, env, _, da, db, _| {
            let out = k.force.eval(env);
            for (i, x) in out.iter().enumerate() {
                let (which, j) = (i / 3, i % 3);
                match k.attached[which] {
                    Some(a) => fa[3 * a + j] += x,
                    None => f[if which == 0 { da } else { db } + j] += x,
                }
            }
        });
        let e = self.deploy.as_ref().map_or(0, |d| d.attachment);
        self.each_deploy(env, q, att, |k, exit, env, _, a, b, _| {
            for (i, x) in k.force.eval(env).iter().enumerate() {
                match (i < 3, exit) {
                    (true, _) => f[a + i] += x,
                    (false, true) => fa[3 * e + i - 3] += x,
                    (false, false) => f[b + i - 3] += x,
                }
            }
        });
        fa
    }

    /// Calls `f(kernel, element, dof_a, dof_b, event)` for the deploying
    /// tether's exit and newest elements (those that exist) with their
    /// coordinates loaded into `env`: `dof_b` is the newest's node `n`;
    /// the exit's second end is the attachment `E`.
    fn each_deploy(
        &self,
        env: &mut [f64],
        q: &[f64],
        att: &[f64],
        mut f: impl FnMut(&DeployT, bool, &[f64], usize, usize, usize, Option<usize>),
    ) {
        let Some(d) = &self.deploy else { return };
        let nd = self.nd(q);
        let node = |k: usize| d.first_dof + 3 * (k - 1);
        let a = if nd > 0 { node(nd) } else { d.far_dof };
        set(env, &self.s_qa, &q[a..a + 3]);
        let k = d.attachment;
        set(env, &self.s_qe, &att[3 * k..3 * k + 3]);
        f(&d.exit, true, env, d.exit_element, a, 0, d.exit_event);
        if nd > 0 {
            let a = if nd > 1 { node(nd - 1) } else { d.far_dof };
            let b = node(nd);
            set(env, &self.s_qa, &q[a..a + 3]);
            set(env, &self.s_qb, &q[b..b + 3]);
            let ev = d.first_event.map(|e| e + nd - 1);
            f(&d.newest, false, env, d.first_element + nd - 1, a, b, ev);
        }
    }

    /// The exit element's `[tension, length, strain, ∂U/∂l₁]` (the rate
    /// the exit's and the newest element's together) and the deployed
    /// node count, for a deploying body.
    pub fn exit_state(&self, q: &[f64]) -> Option<([f64; 4], usize)> {
        self.deploy.as_ref()?;
        let (mut env, att) = self.env(q, None);
        let mut out = [0.0; 4];
        self.each_deploy(&mut env, q, &att, |k, exit, env, _, _, _, _| {
            let s = k.exit_state.eval(env);
            if exit {
                out = [s[0], s[1], s[2], s[3]];
            } else {
                out[3] += s[3];
            }
        });
        Some((out, self.nd(q)))
    }

    fn each_node(&self, q: &[f64], mut f: impl FnMut(&NodeT, usize, usize)) {
        let nd = self.nd(q);
        for k in &self.nodes {
            for r in &k.runs {
                for i in 0..live(r.count, r.deployed, nd) {
                    f(k, r.dof + 3 * i, r.point + i);
                }
            }
        }
    }

    fn set_node(&self, env: &mut [f64], q: &[f64], v: Option<&[f64]>, d: usize) {
        set(env, &self.s_q, &q[d..d + 3]);
        if let Some(v) = v {
            set(env, &self.s_v, &v[d..d + 3]);
        }
    }

    pub fn coordinate_rates(&self, q: &[f64], v: &[f64], qdot: &mut [f64]) {
        let (cb, db) = self.offsets(q);
        qdot[..db].copy_from_slice(&v[..db]);
        let (env, _) = self.env(q, Some(v));
        let r = self.body_rates.eval(&env);
        qdot[cb..cb + r.len()].copy_from_slice(&r);
        // l₁ and W_dep move by the deployer law (the runtime's).
        if self.deploy.is_some() {
            let n = q.len();
            qdot[n - 2..].fill(0.0);
        }
    }

    pub fn forces(&self, q: &[f64], f: &mut [f64]) {
        let (_, db) = self.offsets(q);
        f[..db + 6].fill(0.0);
        let (mut env, att) = self.env(q, None);
        let fa = self.element_forces(&mut env, q, &att, f);
        set(&mut env, &self.s_fa, &fa);
        self.each_node(q, |k, d, _| {
            self.set_node(&mut env, q, None, d);
            for (i, x) in k.force.eval(&env).iter().enumerate() {
                f[d + i] += x;
            }
        });
        let bf = self.body_force.eval(&env);
        f[db..db + 6].copy_from_slice(&bf);
    }

    pub fn accelerations(&self, q: &[f64], v: &[f64], acc: &mut [f64]) {
        let (_, db) = self.offsets(q);
        acc[..db + 6].fill(0.0);
        let (mut env, att) = self.env(q, Some(v));
        let fa = self.element_forces(&mut env, q, &att, acc);
        set(&mut env, &self.s_fa, &fa);
        let ub = self.body_acc.eval(&env);
        set(&mut env, &self.s_ab, &ub);
        self.each_node(q, |k, d, _| {
            self.set_node(&mut env, q, Some(v), d);
            set(&mut env, &self.s_f, &acc[d..d + 3]);
            let a = k.acceleration.eval(&env);
            acc[d..d + 3].copy_from_slice(&a);
        });
        let u0 = self.body_acc_reference.eval(&env);
        for (a, (u, r)) in acc[db..db + 6].iter_mut().zip(ub.iter().zip(u0)) {
            *a = u + r;
        }
    }

    pub fn jacobian(&self, q: &[f64]) -> Vec<(usize, usize, f64)> {
        let mut out = Vec::new();
        let (mut env, att) = self.env(q, None);
        self.each_element(&mut env, q, &att, |k, env, _, da, db, _| {
            let vals = k.jacobian.eval(env);
            for (&(r, c), x) in k.jacobian_at.iter().zip(vals) {
                let dof = |i: usize| {
                    let which = i / 3;
                    k.attached[which]
                        .is_none()
                        .then(|| if which == 0 { da } else { db } + i % 3)
                };
                if let (Some(r), Some(c)) = (dof(r), dof(c)) {
                    out.push((r, c, x));
                }
            }
        });
        self.each_deploy(&mut env, q, &att, |k, exit, env, _, a, b, _| {
            let vals = k.jacobian.eval(env);
            for (e, x) in vals.into_iter().enumerate() {
                let (r, c) = (e / 6, e % 6);
                if x == 0.0 || (exit && (r >= 3 || c >= 3)) {
                    continue;
                }
                let at = |i: usize| if i < 3 { a + i } else { b + i - 3 };
                out.push((at(r), at(c), x));
            }
        });
        self.each_node(q, |k, d, _| {
            self.set_node(&mut env, q, None, d);
            for (&(r, c), x) in k.jacobian_at.iter().zip(k.jacobian.eval(&env)) {
                out.push((d + r, d + c, x));
            }
        });
        out
    }

    pub fn mass_matrix(&self, q: &[f64]) -> Vec<(usize, usize, f64)> {
        let mut out = Vec::new();
        let (_, db) = self.offsets(q);
        for (e, &x) in self.mass_matrix.iter().enumerate() {
            if x != 0.0 {
                out.push((db + e / 6, db + e % 6, x));
            }
        }
        let (mut env, _) = self.env(q, None);
        if let Some(t) = &self.store_block {
            for (e, x) in t.eval(&env).into_iter().enumerate() {
                if x != 0.0 {
                    out.push((db + e / 6, db + e % 6, x));
                }
            }
        }
        self.each_node(q, |k, d, _| {
            self.set_node(&mut env, q, None, d);
            let at = |i: usize| if i < 3 { d + i } else { db + i - 3 };
            for (&(r, c), x) in k.mass_at.iter().zip(k.mass.eval(&env)) {
                out.push((at(r), at(c), x));
                if r < 3 && c >= 3 {
                    out.push((at(c), at(r), x));
                }
            }
        });
        out
    }

    /// `[kinetic, elastic, gravity, external]`.
    pub fn energy(&self, q: &[f64], v: &[f64]) -> [f64; 4] {
        let (mut env, att) = self.env(q, Some(v));
        let be = self.body_energy.eval(&env);
        let mut e = [be[0], 0.0, be[1], 0.0];
        self.each_element(&mut env, q, &att, |k, env, _, _, _, _| {
            e[1] += k.energy.eval(env)[0];
        });
        self.each_deploy(&mut env, q, &att, |k, _, env, _, _, _, _| {
            e[1] += k.energy.eval(env)[0];
        });
        self.each_node(q, |k, d, _| {
            self.set_node(&mut env, q, Some(v), d);
            let x = k.energy.eval(&env);
            e[0] += x[0];
            e[2] += x[1];
            e[3] += x[2];
        });
        e
    }

    /// `[tension, length, strain]` per element.
    pub fn element_states(&self, q: &[f64]) -> Vec<[f64; 3]> {
        let mut out = vec![[0.0; 3]; self.n_elements];
        let (mut env, att) = self.env(q, None);
        self.each_element(&mut env, q, &att, |k, env, e, _, _, _| {
            let s = k.states.eval(env);
            out[e] = [s[0], s[1], s[2]];
        });
        self.each_deploy(&mut env, q, &att, |k, _, env, e, _, _, _| {
            let s = k.states.eval(env);
            out[e] = [s[0], s[1], s[2]];
        });
        out
    }

    pub fn events(&self, q: &[f64], g: &mut [f64]) {
        let (mut env, att) = self.env(q, None);
        self.each_element(&mut env, q, &att, |k, env, _, _, _, ev| {
            if let Some(t) = &k.event {
                g[ev] = t.eval(env)[0];
            }
        });
        self.each_deploy(&mut env, q, &att, |k, _, env, _, _, _, ev| {
            if let (Some(t), Some(ev)) = (&k.event, ev) {
                g[ev] = t.eval(env)[0];
            }
        });
    }

    pub fn positions(&self, q: &[f64], out: &mut [f64]) {
        let (mut env, _) = self.env(q, None);
        let ap = self.att_position.eval(&env);
        for (k, &p) in self.attachment_points.iter().enumerate() {
            out[3 * p..3 * p + 3].copy_from_slice(&ap[3 * k..3 * k + 3]);
        }
        self.each_node(q, |k, d, p| {
            self.set_node(&mut env, q, None, d);
            out[3 * p..3 * p + 3].copy_from_slice(&k.position.eval(&env));
        });
    }

    pub fn velocities(&self, q: &[f64], v: &[f64], out: &mut [f64]) {
        let (mut env, _) = self.env(q, Some(v));
        let av = self.att_velocity.eval(&env);
        for (k, &p) in self.attachment_points.iter().enumerate() {
            out[3 * p..3 * p + 3].copy_from_slice(&av[3 * k..3 * k + 3]);
        }
        self.each_node(q, |k, d, p| {
            self.set_node(&mut env, q, Some(v), d);
            out[3 * p..3 * p + 3].copy_from_slice(&k.velocity.eval(&env));
        });
    }

    /// Linear then angular momentum.
    pub fn momentum(&self, q: &[f64], v: &[f64]) -> [f64; 6] {
        let (mut env, _) = self.env(q, Some(v));
        let mut h: [f64; 6] = self.body_momentum.eval(&env).try_into().expect("6");
        self.each_node(q, |k, d, _| {
            self.set_node(&mut env, q, Some(v), d);
            for (a, b) in h.iter_mut().zip(k.momentum.eval(&env)) {
                *a += b;
            }
        });
        h
    }

    pub fn singularity(&self, q: &[f64]) -> Option<String> {
        let t = self.gimbal.as_ref()?;
        let (env, _) = self.env(q, None);
        let c = t.eval(&env)[0];
        tros_spec::attitude::gimbal_lock(&self.body_name, c, q[self.offsets(q).0 + 5])
    }

    /// Position (3), velocity (3) of `O`, `Λ` (9), `ω` (3).
    pub fn body_state(&self, q: &[f64], v: &[f64]) -> [f64; 18] {
        let (env, _) = self.env(q, Some(v));
        self.body_state.eval(&env).try_into().expect("18")
    }
}
