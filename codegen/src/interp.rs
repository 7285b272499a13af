//! The interpreter: evaluates the lowered kernels of a [`ModelIr`] numerically,
//! one compiled [`Tape`] per kernel and method, mirroring the methods of
//! `tros_runtime::Model`. It is the reference the emitted code is tested
//! against, and a way to run a spec without compiling it.
//!
//! Instances of a run are evaluated in blocks of [`BLOCK`] lanes (one
//! instruction dispatch per block), and results are accumulated instance by
//! instance in the same order as the emitted code, so both agree bit for bit.

use std::sync::Mutex;

use tros_spec::System;

use crate::ir::{ExprId, Graph, Node};
use crate::lower::{compile, DeployIr, ElementRun, ModelIr, PointRun};
use crate::tape::{Tape, BLOCK};

/// Entries of a row-major `n×n` block that are not the constant zero:
/// `(row, col, expr)`.
pub(crate) fn nonzero_block(block: &[ExprId], n: usize) -> Vec<(usize, usize, ExprId)> {
    (0..n * n)
        .filter(|&k| block[k] != Graph::ZERO)
        .map(|k| (k / n, k % n, block[k]))
        .collect()
}

fn sym_number(g: &Graph, id: ExprId) -> u32 {
    match g.node(id) {
        Node::Sym(k) => k,
        _ => unreachable!("kernel inputs are symbols"),
    }
}

/// A tape and, per input, which local value feeds it: for elements the local
/// coordinate index, for points `(0 = q | 1 = v | 2 = f, index)` packed as
/// `3·index + source`.
struct KTape {
    tape: Tape,
    locals: Vec<usize>,
}

impl KTape {
    fn new(g: &Graph, outputs: &[ExprId], local_of: &dyn Fn(u32) -> usize) -> Self {
        let tape = Tape::new(g, outputs);
        let locals = tape.input_symbols().iter().map(|&s| local_of(s)).collect();
        KTape { tape, locals }
    }
}

struct ElementTapes {
    n_a: usize,
    n_b: usize,
    stride: usize,
    force: KTape,
    jacobian: KTape,
    jacobian_at: Vec<(usize, usize)>,
    states: KTape,
    energy: KTape,
    event: Option<KTape>,
    runs: Vec<ElementRun>,
}

/// Where one element instance sits.
#[derive(Clone, Copy)]
struct ElementAt {
    da: usize,
    db: usize,
    element: usize,
    event: usize,
}

impl ElementAt {
    fn new(t: &ElementTapes, r: &ElementRun, k: usize) -> Self {
        ElementAt {
            da: r.dof_a + if t.n_a > 0 { k * t.stride } else { 0 },
            db: r.dof_b + if t.n_b > 0 { k * t.stride } else { 0 },
            element: r.element + k,
            event: r.event + k,
        }
    }
    /// Global dof of local coordinate `i`.
    #[inline]
    fn dof(&self, t: &ElementTapes, i: usize) -> usize {
        if i < t.n_a {
            self.da + i
        } else {
            self.db + i - t.n_a
        }
    }
}

struct PointTapes {
    n: usize,
    /// The force is a constant: set before the elements add theirs.
    constant_force: bool,
    position: KTape,
    velocity: KTape,
    force: KTape,
    jacobian: KTape,
    jacobian_at: Vec<(usize, usize)>,
    mass: KTape,
    mass_at: Vec<(usize, usize)>,
    energy: KTape,
    acceleration: KTape,
    runs: Vec<PointRun>,
}

/// The arrays point kernels read: coordinates, rates, forces; and the
/// store's mass a deployer's node carries.
struct Sources<'s> {
    q: &'s [f64],
    v: &'s [f64],
    f: &'s [f64],
    store_m: f64,
}

/// The local of the symbol `store_m` in a point tape.
const STORE_LOCAL: usize = usize::MAX;

impl Sources<'_> {
    #[inline]
    fn get(&self, local: usize, dof: usize) -> f64 {
        if local == STORE_LOCAL {
            return self.store_m;
        }
        let i = dof + local / 3;
        match local % 3 {
            0 => self.q[i],
            1 => self.v[i],
            _ => self.f[i],
        }
    }
}

struct Scratch {
    slots: Vec<f64>,
    forces: Vec<f64>,
}

/// One of a deploying tether's two kernels (the exit element, the newest
/// element): its tapes read the first end's coordinates (locals
/// `0 … dim−1`), `l₁` (local `dim`) and the second end's (locals
/// `dim + 1 …`: `E` at a node, node `n` for the newest). Force and
/// Jacobian run over `[first, second]`.
struct KernelTapes {
    force: KTape,
    jacobian: KTape,
    jacobian_at: Vec<(usize, usize)>,
    states: KTape,
    energy: KTape,
    event: Option<KTape>,
    /// tension, length, strain, ∂U/∂l₁.
    exit_state: KTape,
}

impl KernelTapes {
    fn new(g: &Graph, k: &crate::lower::ExitKernel) -> Self {
        let syms: Vec<u32> = k.coords.iter().map(|&c| sym_number(g, c)).collect();
        let local_of = |s: u32| {
            syms.iter()
                .position(|&x| x == s)
                .expect("a deployment kernel's input is a coordinate or l1")
        };
        let jac = nonzero_block(&k.eval_jacobian, k.n_local());
        let jac_exprs: Vec<ExprId> = jac.iter().map(|e| e.2).collect();
        KernelTapes {
            force: KTape::new(g, &k.eval_force, &local_of),
            jacobian: KTape::new(g, &jac_exprs, &local_of),
            jacobian_at: jac.iter().map(|e| (e.0, e.1)).collect(),
            states: KTape::new(g, &[k.tension, k.length, k.strain], &local_of),
            energy: KTape::new(g, &[k.energy], &local_of),
            event: k.event.map(|e| KTape::new(g, &[e], &local_of)),
            exit_state: KTape::new(
                g,
                &[k.tension, k.length, k.strain, k.energy_rate],
                &local_of,
            ),
        }
    }
}

/// Which deployment kernel.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Which {
    Exit,
    Newest,
}

/// A deploying tether's kernels and where their instances sit.
struct DeployTapes {
    exit: KernelTapes,
    newest: KernelTapes,
    first_dof: usize,
    far_dof: usize,
    exit_element: usize,
    exit_event: Option<usize>,
    exit_dof: Option<usize>,
    first_element: usize,
    first_event: Option<usize>,
    /// `(μ, L_tot, l)` of the store at a deployer's node.
    store: Option<[f64; 3]>,
}

impl DeployTapes {
    fn new(g: &Graph, d: &DeployIr) -> Self {
        DeployTapes {
            exit: KernelTapes::new(g, &d.exit),
            newest: KernelTapes::new(g, &d.newest),
            first_dof: d.first_dof,
            far_dof: d.far_dof,
            exit_element: d.exit_element,
            exit_event: d.exit_event,
            exit_dof: d.exit_dof,
            first_element: d.first_element,
            first_event: d.first_event,
            store: d.store,
        }
    }

    fn tapes(&self, which: Which) -> &KernelTapes {
        match which {
            Which::Exit => &self.exit,
            Which::Newest => &self.newest,
        }
    }

    /// The dofs of a kernel's two ends with `nd` nodes deployed (as
    /// emitted), or `None` if it does not exist (the newest while `nd = 0`).
    fn ends(&self, which: Which, nd: usize, dim: usize) -> Option<(usize, usize)> {
        let node = |k: usize| self.first_dof + (k - 1) * dim;
        match which {
            Which::Exit => Some((
                if nd > 0 { node(nd) } else { self.far_dof },
                self.exit_dof.unwrap_or(0),
            )),
            Which::Newest if nd > 0 => {
                Some((if nd > 1 { node(nd - 1) } else { self.far_dof }, node(nd)))
            }
            Which::Newest => None,
        }
    }
}

/// Global dof of local `i` of a deployment kernel with ends at `(a, b)`.
#[inline]
fn end_dof(i: usize, (a, b): (usize, usize), dim: usize) -> usize {
    if i < dim {
        a + i
    } else {
        b + i - dim
    }
}

/// Instances of `count` that exist with `nd` deployed nodes (as the emitted
/// `run_count`).
pub(crate) fn live(count: usize, deployed: Option<isize>, nd: usize) -> usize {
    match deployed {
        None => count,
        Some(off) => (nd as isize + off).clamp(0, count as isize) as usize,
    }
}

/// Numerical evaluation of a system's kernels.
pub struct Interpreter {
    name: String,
    spec_hash: String,
    dimensions: usize,
    n_dof: usize,
    n_points: usize,
    n_elements: usize,
    event_elements: Vec<usize>,
    /// Constant point forces initialise every dof (no zero fill).
    loads_cover_dofs: bool,
    elements: Vec<ElementTapes>,
    points: Vec<PointTapes>,
    deploy: Option<DeployTapes>,
    scratch: Mutex<Scratch>,
}

// Scratch buffers live behind a mutex so the interpreter is `Sync` (the
// `Model` trait asks for it); a caller that finds it busy (another thread)
// works with fresh buffers instead of waiting.

impl Interpreter {
    pub fn new(system: &System) -> Self {
        Self::from_ir(&compile(system))
    }

    /// Panics on a system with a rigid body: that is
    /// [`crate::BodyInterpreter`]'s.
    pub fn from_ir(ir: &ModelIr) -> Self {
        assert!(
            ir.body.is_none(),
            "a system with a rigid body is interpreted by BodyInterpreter"
        );
        let g = &ir.graph;
        let elements = ir
            .elements
            .iter()
            .map(|k| {
                let n = k.n_local();
                let syms: Vec<u32> = k.coords.iter().map(|&c| sym_number(g, c)).collect();
                let local_of = |s: u32| {
                    syms.iter()
                        .position(|&x| x == s)
                        .expect("element input is a coordinate")
                };
                let jac = nonzero_block(&k.eval_jacobian, n);
                let jac_exprs: Vec<ExprId> = jac.iter().map(|e| e.2).collect();
                ElementTapes {
                    n_a: k.n_a,
                    n_b: k.n_b,
                    stride: k.stride,
                    force: KTape::new(g, &k.eval_force, &local_of),
                    jacobian: KTape::new(g, &jac_exprs, &local_of),
                    jacobian_at: jac.iter().map(|e| (e.0, e.1)).collect(),
                    states: KTape::new(g, &[k.tension, k.length, k.strain], &local_of),
                    energy: KTape::new(g, &[k.energy], &local_of),
                    event: k.event.map(|e| KTape::new(g, &[e], &local_of)),
                    runs: k.runs.clone(),
                }
            })
            .collect();
        let points = ir
            .points
            .iter()
            .map(|k| {
                let n = k.n_dof;
                let groups = [&k.coords, &k.rates, &k.force_inputs];
                let store = g.symbol_index("store_m");
                let local_of = |s: u32| {
                    for (src, group) in groups.iter().enumerate() {
                        if let Some(i) = group.iter().position(|&x| sym_number(g, x) == s) {
                            return 3 * i + src;
                        }
                    }
                    assert_eq!(Some(s), store, "point input is q, v, f or store_m");
                    STORE_LOCAL
                };
                let jac = nonzero_block(&k.jacobian, n);
                let mass = nonzero_block(&k.mass_matrix, n);
                let exprs =
                    |b: &[(usize, usize, ExprId)]| b.iter().map(|e| e.2).collect::<Vec<_>>();
                PointTapes {
                    n,
                    constant_force: k.constant_force(g),
                    position: KTape::new(g, &k.position, &local_of),
                    velocity: KTape::new(g, &k.velocity, &local_of),
                    force: KTape::new(g, &k.force, &local_of),
                    jacobian: KTape::new(g, &exprs(&jac), &local_of),
                    jacobian_at: jac.iter().map(|e| (e.0, e.1)).collect(),
                    mass: KTape::new(g, &exprs(&mass), &local_of),
                    mass_at: mass.iter().map(|e| (e.0, e.1)).collect(),
                    energy: KTape::new(g, &[k.kinetic, k.gravity, k.external], &local_of),
                    acceleration: KTape::new(g, &k.acceleration, &local_of),
                    runs: k.runs.clone(),
                }
            })
            .collect();
        Interpreter {
            name: ir.name.clone(),
            spec_hash: ir.spec_hash.clone(),
            dimensions: ir.dimensions,
            n_dof: ir.n_dof,
            n_points: ir.n_points,
            n_elements: ir.n_elements,
            event_elements: ir.event_elements.clone(),
            loads_cover_dofs: ir.loads_cover_dofs(),
            elements,
            points,
            deploy: ir.deploy.as_ref().map(|d| DeployTapes::new(g, d)),
            scratch: Mutex::new(Scratch {
                slots: Vec::new(),
                forces: Vec::new(),
            }),
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }
    pub fn spec_hash(&self) -> &str {
        &self.spec_hash
    }
    pub fn dimensions(&self) -> usize {
        self.dimensions
    }
    pub fn n_dof(&self) -> usize {
        self.n_dof
    }
    pub fn n_points(&self) -> usize {
        self.n_points
    }
    pub fn n_elements(&self) -> usize {
        self.n_elements
    }
    pub fn n_events(&self) -> usize {
        self.event_elements.len()
    }
    /// Element index of event `k`.
    pub fn event_element(&self, k: usize) -> usize {
        self.event_elements[k]
    }

    /// Deployed material nodes `n` read from the length of `q`
    /// (`[fixed dofs, nodes 1 … n, l₁, W]`); 0 without a deployer.
    fn deployed_nodes(&self, q: &[f64]) -> usize {
        match &self.deploy {
            Some(x) => (q.len() - x.first_dof - 2) / self.dimensions,
            None => 0,
        }
    }

    /// The store's mass a deployer's node carries (as emitted).
    fn store_mass(&self, q: &[f64]) -> f64 {
        match self.deploy.as_ref().and_then(|x| x.store) {
            Some([mu, total, l]) => mu * (total - (self.deployed_nodes(q) as f64 + 0.5) * l),
            None => 0.0,
        }
    }

    /// Length of `q`: [`Self::n_dof`] plus `l₁` and `W_dep` with a deployer.
    pub fn n_coords(&self) -> usize {
        self.n_dof + if self.deploy.is_some() { 2 } else { 0 }
    }

    /// Current dofs (the deployed nodes' included).
    fn dofs_now(&self, q: &[f64]) -> usize {
        match &self.deploy {
            Some(x) => x.first_dof + self.deployed_nodes(q) * self.dimensions,
            None => self.n_dof,
        }
    }

    /// Evaluate a deployment kernel's tape at `q`, then `sink(outputs,
    /// ends, nd)`; nothing if the kernel does not exist.
    fn deploy_eval(
        &self,
        slots: &mut Vec<f64>,
        q: &[f64],
        which: Which,
        pick: impl Fn(&KernelTapes) -> Option<&KTape>,
        sink: impl FnOnce(&dyn Fn(usize) -> f64, (usize, usize), usize),
    ) {
        let Some(x) = &self.deploy else { return };
        let Some(kt) = pick(x.tapes(which)) else {
            return;
        };
        let dim = self.dimensions;
        let nd = self.deployed_nodes(q);
        let Some((a, b)) = x.ends(which, nd, dim) else {
            return;
        };
        let l1 = q[q.len() - 2];
        kt.tape.eval_block(1, slots, |i, _| {
            let local = kt.locals[i];
            match local.cmp(&dim) {
                std::cmp::Ordering::Less => q[a + local],
                std::cmp::Ordering::Equal => l1,
                std::cmp::Ordering::Greater => q[b + local - dim - 1],
            }
        });
        let s: &[f64] = slots;
        sink(&|o| kt.tape.block_output(s, o, 0), (a, b), nd);
    }

    /// The exit element's `[tension, length, strain, ∂U/∂l₁]` (the rate
    /// the exit's and the newest element's together) and the deployed node
    /// count, for a model with a deployer.
    pub fn exit_state(&self, q: &[f64]) -> Option<([f64; 4], usize)> {
        self.deploy.as_ref()?;
        let mut out = [0.0; 4];
        self.with_scratch(|s| {
            self.deploy_eval(
                &mut s.slots,
                q,
                Which::Exit,
                |x| Some(&x.exit_state),
                |o, _, _| out = [o(0), o(1), o(2), o(3)],
            );
            self.deploy_eval(
                &mut s.slots,
                q,
                Which::Newest,
                |x| Some(&x.exit_state),
                |o, _, _| out[3] += o(3),
            );
        });
        Some((out, self.deployed_nodes(q)))
    }

    /// Run `f` with the scratch buffers (fresh ones if another thread holds
    /// them).
    fn with_scratch<R>(&self, f: impl FnOnce(&mut Scratch) -> R) -> R {
        match self.scratch.try_lock() {
            Ok(mut s) => f(&mut s),
            Err(_) => f(&mut Scratch {
                slots: Vec::new(),
                forces: Vec::new(),
            }),
        }
    }

    /// Evaluate the tape `pick` chooses for every element instance, then hand
    /// each instance's outputs to `sink(tapes, outputs, at)` in order.
    fn elements_eval<'a>(
        &'a self,
        slots: &mut Vec<f64>,
        q: &[f64],
        pick: impl Fn(&'a ElementTapes) -> Option<&'a KTape>,
        mut sink: impl FnMut(&ElementTapes, &dyn Fn(usize) -> f64, ElementAt),
    ) {
        let nd = self.deployed_nodes(q);
        for t in &self.elements {
            let Some(kt) = pick(t) else { continue };
            for r in &t.runs {
                let count = live(r.count, r.deployed, nd);
                let mut start = 0;
                while start < count {
                    let n = (count - start).min(BLOCK);
                    kt.tape.eval_block(n, slots, |i, lane| {
                        let at = ElementAt::new(t, r, start + lane);
                        q[at.dof(t, kt.locals[i])]
                    });
                    for lane in 0..n {
                        let at = ElementAt::new(t, r, start + lane);
                        let s: &[f64] = slots;
                        sink(t, &|o| kt.tape.block_output(s, o, lane), at);
                    }
                    start += n;
                }
            }
        }
    }

    /// Like [`Self::elements_eval`] for points; `sink(tapes, outputs, dof, point)`.
    fn points_eval<'a>(
        &'a self,
        slots: &mut Vec<f64>,
        src: &Sources,
        pick: impl Fn(&'a PointTapes) -> Option<&'a KTape>,
        mut sink: impl FnMut(&PointTapes, &dyn Fn(usize) -> f64, usize, usize),
    ) {
        let nd = self.deployed_nodes(src.q);
        for t in &self.points {
            let Some(kt) = pick(t) else { continue };
            for r in &t.runs {
                let count = live(r.count, r.deployed, nd);
                let mut start = 0;
                while start < count {
                    let n = (count - start).min(BLOCK);
                    kt.tape.eval_block(n, slots, |i, lane| {
                        src.get(kt.locals[i], r.dof + (start + lane) * t.n)
                    });
                    for lane in 0..n {
                        let k = start + lane;
                        let s: &[f64] = slots;
                        sink(
                            t,
                            &|o| kt.tape.block_output(s, o, lane),
                            r.dof + k * t.n,
                            r.point + k,
                        );
                    }
                    start += n;
                }
            }
        }
    }

    /// Generalized forces `F(q)` (overwrites `f`), in the emitted order:
    /// constant point forces, elements, the other point forces.
    pub fn forces(&self, q: &[f64], f: &mut [f64]) {
        if !self.loads_cover_dofs {
            f[..self.dofs_now(q)].fill(0.0);
        }
        self.with_scratch(|s| {
            let src = Sources {
                q,
                v: &[],
                f: &[],
                store_m: self.store_mass(q),
            };
            self.points_eval(
                &mut s.slots,
                &src,
                |t| t.constant_force.then_some(&t.force),
                |t, out, dof, _| {
                    for i in 0..t.n {
                        f[dof + i] = out(i);
                    }
                },
            );
            self.elements_eval(
                &mut s.slots,
                q,
                |t| Some(&t.force),
                |t, out, at| {
                    for i in 0..t.n_a + t.n_b {
                        f[at.dof(t, i)] += out(i);
                    }
                },
            );
            let dim = self.dimensions;
            for which in [Which::Exit, Which::Newest] {
                let n = self
                    .deploy
                    .as_ref()
                    .map_or(0, |x| x.tapes(which).force.tape.n_outputs());
                self.deploy_eval(
                    &mut s.slots,
                    q,
                    which,
                    |x| Some(&x.force),
                    |out, ends, _| {
                        for i in 0..n {
                            f[end_dof(i, ends, dim)] += out(i);
                        }
                    },
                );
            }
            self.points_eval(
                &mut s.slots,
                &src,
                |t| (t.n > 0 && !t.constant_force).then_some(&t.force),
                |t, out, dof, _| {
                    for i in 0..t.n {
                        f[dof + i] += out(i);
                    }
                },
            );
        });
    }

    /// Generalized accelerations `M⁻¹ F(q)`.
    pub fn accelerations(&self, q: &[f64], _v: &[f64], a: &mut [f64]) {
        self.forces(q, a);
        self.with_scratch(|s| {
            let mut forces = std::mem::take(&mut s.forces);
            forces.clear();
            forces.extend_from_slice(&a[..self.dofs_now(q)]);
            let src = Sources {
                q,
                v: &[],
                f: &forces,
                store_m: self.store_mass(q),
            };
            self.points_eval(
                &mut s.slots,
                &src,
                |t| (t.n > 0).then_some(&t.acceleration),
                |t, out, dof, _| {
                    for i in 0..t.n {
                        a[dof + i] = out(i);
                    }
                },
            );
            s.forces = forces;
        });
    }

    /// Static Jacobian `∂F/∂q` as triplets (duplicates add up).
    pub fn jacobian(&self, q: &[f64]) -> Vec<(usize, usize, f64)> {
        let mut jac = Vec::new();
        self.with_scratch(|s| {
            self.elements_eval(
                &mut s.slots,
                q,
                |t| Some(&t.jacobian),
                |t, out, at| {
                    for (k, &(r, c)) in t.jacobian_at.iter().enumerate() {
                        jac.push((at.dof(t, r), at.dof(t, c), out(k)));
                    }
                },
            );
            if let Some(x) = &self.deploy {
                let dim = self.dimensions;
                for which in [Which::Exit, Which::Newest] {
                    let at = &x.tapes(which).jacobian_at;
                    self.deploy_eval(
                        &mut s.slots,
                        q,
                        which,
                        |x| Some(&x.jacobian),
                        |out, ends, _| {
                            for (k, &(r, c)) in at.iter().enumerate() {
                                jac.push((end_dof(r, ends, dim), end_dof(c, ends, dim), out(k)));
                            }
                        },
                    );
                }
            }
            let src = Sources {
                q,
                v: &[],
                f: &[],
                store_m: self.store_mass(q),
            };
            self.points_eval(
                &mut s.slots,
                &src,
                |t| (!t.jacobian_at.is_empty()).then_some(&t.jacobian),
                |t, out, dof, _| {
                    for (k, &(r, c)) in t.jacobian_at.iter().enumerate() {
                        jac.push((dof + r, dof + c, out(k)));
                    }
                },
            );
        });
        jac
    }

    /// Mass matrix as triplets.
    pub fn mass_matrix(&self, q: &[f64]) -> Vec<(usize, usize, f64)> {
        let mut m = Vec::new();
        self.with_scratch(|s| {
            let src = Sources {
                q,
                v: &[],
                f: &[],
                store_m: self.store_mass(q),
            };
            self.points_eval(
                &mut s.slots,
                &src,
                |t| (!t.mass_at.is_empty()).then_some(&t.mass),
                |t, out, dof, _| {
                    for (k, &(r, c)) in t.mass_at.iter().enumerate() {
                        m.push((dof + r, dof + c, out(k)));
                    }
                },
            );
        });
        m
    }

    /// `[kinetic, elastic, gravity, external]` (J).
    pub fn energy(&self, q: &[f64], v: &[f64]) -> [f64; 4] {
        let mut e = [0.0; 4];
        self.with_scratch(|s| {
            self.elements_eval(
                &mut s.slots,
                q,
                |t| Some(&t.energy),
                |_, out, _| e[1] += out(0),
            );
            for which in [Which::Exit, Which::Newest] {
                self.deploy_eval(
                    &mut s.slots,
                    q,
                    which,
                    |x| Some(&x.energy),
                    |out, _, _| e[1] += out(0),
                );
            }
            let src = Sources {
                q,
                v,
                f: &[],
                store_m: self.store_mass(q),
            };
            self.points_eval(
                &mut s.slots,
                &src,
                |t| (t.n > 0).then_some(&t.energy),
                |_, out, _, _| {
                    e[0] += out(0);
                    e[2] += out(1);
                    e[3] += out(2);
                },
            );
        });
        e
    }

    /// `[tension, length, strain]` of every element.
    pub fn element_states(&self, q: &[f64]) -> Vec<[f64; 3]> {
        let mut states = vec![[0.0; 3]; self.n_elements];
        self.with_scratch(|s| {
            self.elements_eval(
                &mut s.slots,
                q,
                |t| Some(&t.states),
                |_, out, at| {
                    states[at.element] = [out(0), out(1), out(2)];
                },
            );
            let (exit, first) = self
                .deploy
                .as_ref()
                .map_or((0, 0), |x| (x.exit_element, x.first_element));
            self.deploy_eval(
                &mut s.slots,
                q,
                Which::Exit,
                |x| Some(&x.states),
                |out, _, _| states[exit] = [out(0), out(1), out(2)],
            );
            self.deploy_eval(
                &mut s.slots,
                q,
                Which::Newest,
                |x| Some(&x.states),
                |out, _, nd| states[first + nd - 1] = [out(0), out(1), out(2)],
            );
        });
        states
    }

    /// Event functions `L − l` of the tension-only elements.
    pub fn events(&self, q: &[f64], g: &mut [f64]) {
        self.with_scratch(|s| {
            self.elements_eval(
                &mut s.slots,
                q,
                |t| t.event.as_ref(),
                |_, out, at| g[at.event] = out(0),
            );
            // Elements not deployed yet stay "taut" (as emitted).
            let nd = self.deployed_nodes(q);
            for t in self.elements.iter().filter(|t| t.event.is_some()) {
                for r in t.runs.iter().filter(|r| r.deployed.is_some()) {
                    for k in live(r.count, r.deployed, nd)..r.count {
                        g[r.event + k] = 1.0;
                    }
                }
            }
            let (ev, first) = self
                .deploy
                .as_ref()
                .map_or((None, None), |x| (x.exit_event, x.first_event));
            self.deploy_eval(
                &mut s.slots,
                q,
                Which::Exit,
                |x| x.event.as_ref(),
                |out, _, _| {
                    if let Some(i) = ev {
                        g[i] = out(0);
                    }
                },
            );
            self.deploy_eval(
                &mut s.slots,
                q,
                Which::Newest,
                |x| x.event.as_ref(),
                |out, _, nd| {
                    if let Some(i) = first {
                        g[i + nd - 1] = out(0);
                    }
                },
            );
        });
    }

    /// Positions of all points, `dimensions` each.
    pub fn positions(&self, q: &[f64], out: &mut [f64]) {
        let d = self.dimensions;
        self.with_scratch(|s| {
            let src = Sources {
                q,
                v: &[],
                f: &[],
                store_m: self.store_mass(q),
            };
            self.points_eval(
                &mut s.slots,
                &src,
                |t| Some(&t.position),
                |_, x, _, p| {
                    for i in 0..d {
                        out[p * d + i] = x(i);
                    }
                },
            );
        });
    }

    /// Velocities of all points, `dimensions` each.
    pub fn velocities(&self, q: &[f64], v: &[f64], out: &mut [f64]) {
        let d = self.dimensions;
        self.with_scratch(|s| {
            let src = Sources {
                q,
                v,
                f: &[],
                store_m: self.store_mass(q),
            };
            self.points_eval(
                &mut s.slots,
                &src,
                |t| Some(&t.velocity),
                |_, x, _, p| {
                    for i in 0..d {
                        out[p * d + i] = x(i);
                    }
                },
            );
        });
    }
}
