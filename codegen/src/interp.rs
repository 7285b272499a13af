//! The interpreter: evaluates the lowered kernels of a [`ModelIr`] numerically,
//! one compiled [`Tape`] per kernel and method, mirroring the methods of
//! `tros_runtime::Model`. It is the reference the emitted code is tested
//! against, and a way to run a spec without compiling it.

use std::sync::Mutex;

use tros_spec::System;

use crate::ir::{ExprId, Graph, Node};
use crate::lower::{compile, ElementRun, ModelIr, PointRun};
use crate::tape::Tape;

/// Entries of a row-major `n×n` block that are not the constant zero:
/// `(row, col, expr)`.
pub(crate) fn nonzero_block(block: &[ExprId], n: usize) -> Vec<(usize, usize, ExprId)> {
    (0..n * n)
        .filter(|&k| block[k] != Graph::ZERO)
        .map(|k| (k / n, k % n, block[k]))
        .collect()
}

fn sym_index(g: &Graph, ids: &[ExprId]) -> Vec<usize> {
    ids.iter()
        .map(|&s| match g.node(s) {
            Node::Sym(k) => k as usize,
            _ => unreachable!("kernel inputs are symbols"),
        })
        .collect()
}

struct ElementTapes {
    n_a: usize,
    n_b: usize,
    stride: usize,
    inputs: Vec<usize>,
    force: Tape,
    jacobian: Tape,
    jacobian_at: Vec<(usize, usize)>,
    states: Tape,
    energy: Tape,
    event: Option<Tape>,
    runs: Vec<ElementRun>,
}

struct PointTapes {
    n: usize,
    coords: Vec<usize>,
    rates: Vec<usize>,
    force_inputs: Vec<usize>,
    position: Tape,
    velocity: Tape,
    force: Tape,
    jacobian: Tape,
    jacobian_at: Vec<(usize, usize)>,
    mass: Tape,
    mass_at: Vec<(usize, usize)>,
    energy: Tape,
    acceleration: Tape,
    runs: Vec<PointRun>,
}

struct Scratch {
    inputs: Vec<f64>,
    slots: Vec<f64>,
    out: Vec<f64>,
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
    elements: Vec<ElementTapes>,
    points: Vec<PointTapes>,
    n_symbols: usize,
    scratch: Mutex<Scratch>,
}

impl Scratch {
    fn new(n_symbols: usize) -> Self {
        Scratch {
            inputs: vec![0.0; n_symbols],
            slots: Vec::new(),
            out: Vec::new(),
        }
    }
}

// Scratch buffers live behind a mutex so the interpreter is `Sync` (the
// `Model` trait asks for it); a caller that finds it busy (another thread)
// works with fresh buffers instead of waiting.

impl Interpreter {
    pub fn new(system: &System) -> Self {
        Self::from_ir(&compile(system))
    }

    pub fn from_ir(ir: &ModelIr) -> Self {
        let g = &ir.graph;
        let elements = ir
            .elements
            .iter()
            .map(|k| {
                let n = k.n_local();
                let jac = nonzero_block(&k.jacobian, n);
                ElementTapes {
                    n_a: k.n_a,
                    n_b: k.n_b,
                    stride: k.stride,
                    inputs: sym_index(g, &k.coords),
                    force: Tape::new(g, &k.force),
                    jacobian: Tape::new(g, &jac.iter().map(|e| e.2).collect::<Vec<_>>()),
                    jacobian_at: jac.iter().map(|e| (e.0, e.1)).collect(),
                    states: Tape::new(g, &[k.tension, k.length, k.strain]),
                    energy: Tape::new(g, &[k.energy]),
                    event: k.event.map(|e| Tape::new(g, &[e])),
                    runs: k.runs.clone(),
                }
            })
            .collect();
        let points = ir
            .points
            .iter()
            .map(|k| {
                let n = k.n_dof;
                let jac = nonzero_block(&k.jacobian, n);
                let mass = nonzero_block(&k.mass_matrix, n);
                PointTapes {
                    n,
                    coords: sym_index(g, &k.coords),
                    rates: sym_index(g, &k.rates),
                    force_inputs: sym_index(g, &k.force_inputs),
                    position: Tape::new(g, &k.position),
                    velocity: Tape::new(g, &k.velocity),
                    force: Tape::new(g, &k.force),
                    jacobian: Tape::new(g, &jac.iter().map(|e| e.2).collect::<Vec<_>>()),
                    jacobian_at: jac.iter().map(|e| (e.0, e.1)).collect(),
                    mass: Tape::new(g, &mass.iter().map(|e| e.2).collect::<Vec<_>>()),
                    mass_at: mass.iter().map(|e| (e.0, e.1)).collect(),
                    energy: Tape::new(g, &[k.kinetic, k.gravity, k.external]),
                    acceleration: Tape::new(g, &k.acceleration),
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
            elements,
            points,
            n_symbols: g.symbols().len(),
            scratch: Mutex::new(Scratch::new(g.symbols().len())),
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

    /// Visit every element instance: `(tapes, element, dof_a, dof_b, event)`.
    fn each_element(&self, mut f: impl FnMut(&ElementTapes, usize, usize, usize, usize)) {
        for t in &self.elements {
            for r in &t.runs {
                for k in 0..r.count {
                    let da = r.dof_a + if t.n_a > 0 { k * t.stride } else { 0 };
                    let db = r.dof_b + if t.n_b > 0 { k * t.stride } else { 0 };
                    f(t, r.element + k, da, db, r.event + k);
                }
            }
        }
    }

    fn each_point(&self, mut f: impl FnMut(&PointTapes, usize, usize)) {
        for t in &self.points {
            for r in &t.runs {
                for k in 0..r.count {
                    f(t, r.point + k, r.dof + k * t.n);
                }
            }
        }
    }

    /// Evaluate an element tape at the element's end coordinates.
    fn run_element(
        s: &mut Scratch,
        t: &ElementTapes,
        tape: &Tape,
        q: &[f64],
        da: usize,
        db: usize,
    ) {
        for (i, &sym) in t.inputs.iter().enumerate() {
            s.inputs[sym] = if i < t.n_a {
                q[da + i]
            } else {
                q[db + i - t.n_a]
            };
        }
        s.out.resize(tape.n_outputs(), 0.0);
        tape.eval(&s.inputs, &mut s.slots, &mut s.out);
    }

    /// Global dof of local coordinate `i` of an element.
    fn element_dof(t: &ElementTapes, i: usize, da: usize, db: usize) -> usize {
        if i < t.n_a {
            da + i
        } else {
            db + i - t.n_a
        }
    }

    fn run_point(
        s: &mut Scratch,
        t: &PointTapes,
        tape: &Tape,
        q: &[f64],
        v: Option<&[f64]>,
        dof: usize,
    ) {
        for (i, &sym) in t.coords.iter().enumerate() {
            s.inputs[sym] = q[dof + i];
        }
        if let Some(v) = v {
            for (i, &sym) in t.rates.iter().enumerate() {
                s.inputs[sym] = v[dof + i];
            }
        }
        s.out.resize(tape.n_outputs(), 0.0);
        tape.eval(&s.inputs, &mut s.slots, &mut s.out);
    }

    /// Generalized forces `F(q)` (overwrites `f`).
    pub fn forces(&self, q: &[f64], f: &mut [f64]) {
        f[..self.n_dof].fill(0.0);
        let mut local;
        let mut guard = self.scratch.try_lock();
        let s: &mut Scratch = match guard.as_deref_mut() {
            Ok(s) => s,
            Err(_) => {
                local = Scratch::new(self.n_symbols);
                &mut local
            }
        };
        self.each_element(|t, _, da, db, _| {
            Self::run_element(s, t, &t.force, q, da, db);
            for i in 0..t.n_a + t.n_b {
                f[Self::element_dof(t, i, da, db)] += s.out[i];
            }
        });
        self.each_point(|t, _, dof| {
            if t.n > 0 {
                Self::run_point(s, t, &t.force, q, None, dof);
                for i in 0..t.n {
                    f[dof + i] += s.out[i];
                }
            }
        });
    }

    /// Generalized accelerations `M⁻¹ F(q)`.
    pub fn accelerations(&self, q: &[f64], _v: &[f64], a: &mut [f64]) {
        self.forces(q, a);
        let mut local;
        let mut guard = self.scratch.try_lock();
        let s: &mut Scratch = match guard.as_deref_mut() {
            Ok(s) => s,
            Err(_) => {
                local = Scratch::new(self.n_symbols);
                &mut local
            }
        };
        self.each_point(|t, _, dof| {
            if t.n == 0 {
                return;
            }
            for i in 0..t.n {
                s.inputs[t.force_inputs[i]] = a[dof + i];
            }
            Self::run_point(s, t, &t.acceleration, q, None, dof);
            a[dof..dof + t.n].copy_from_slice(&s.out[..t.n]);
        });
    }

    /// Static Jacobian `∂F/∂q` as triplets (duplicates add up).
    pub fn jacobian(&self, q: &[f64]) -> Vec<(usize, usize, f64)> {
        let mut out = Vec::new();
        let mut local;
        let mut guard = self.scratch.try_lock();
        let s: &mut Scratch = match guard.as_deref_mut() {
            Ok(s) => s,
            Err(_) => {
                local = Scratch::new(self.n_symbols);
                &mut local
            }
        };
        self.each_element(|t, _, da, db, _| {
            Self::run_element(s, t, &t.jacobian, q, da, db);
            for (k, &(r, c)) in t.jacobian_at.iter().enumerate() {
                out.push((
                    Self::element_dof(t, r, da, db),
                    Self::element_dof(t, c, da, db),
                    s.out[k],
                ));
            }
        });
        self.each_point(|t, _, dof| {
            if !t.jacobian_at.is_empty() {
                Self::run_point(s, t, &t.jacobian, q, None, dof);
                for (k, &(r, c)) in t.jacobian_at.iter().enumerate() {
                    out.push((dof + r, dof + c, s.out[k]));
                }
            }
        });
        out
    }

    /// Mass matrix as triplets.
    pub fn mass_matrix(&self, q: &[f64]) -> Vec<(usize, usize, f64)> {
        let mut out = Vec::new();
        let mut local;
        let mut guard = self.scratch.try_lock();
        let s: &mut Scratch = match guard.as_deref_mut() {
            Ok(s) => s,
            Err(_) => {
                local = Scratch::new(self.n_symbols);
                &mut local
            }
        };
        self.each_point(|t, _, dof| {
            if !t.mass_at.is_empty() {
                Self::run_point(s, t, &t.mass, q, None, dof);
                for (k, &(r, c)) in t.mass_at.iter().enumerate() {
                    out.push((dof + r, dof + c, s.out[k]));
                }
            }
        });
        out
    }

    /// `[kinetic, elastic, gravity, external]` (J).
    pub fn energy(&self, q: &[f64], v: &[f64]) -> [f64; 4] {
        let mut e = [0.0; 4];
        let mut local;
        let mut guard = self.scratch.try_lock();
        let s: &mut Scratch = match guard.as_deref_mut() {
            Ok(s) => s,
            Err(_) => {
                local = Scratch::new(self.n_symbols);
                &mut local
            }
        };
        self.each_element(|t, _, da, db, _| {
            Self::run_element(s, t, &t.energy, q, da, db);
            e[1] += s.out[0];
        });
        self.each_point(|t, _, dof| {
            if t.n > 0 {
                Self::run_point(s, t, &t.energy, q, Some(v), dof);
                e[0] += s.out[0];
                e[2] += s.out[1];
                e[3] += s.out[2];
            }
        });
        e
    }

    /// `[tension, length, strain]` of every element.
    pub fn element_states(&self, q: &[f64]) -> Vec<[f64; 3]> {
        let mut out = vec![[0.0; 3]; self.n_elements];
        let mut local;
        let mut guard = self.scratch.try_lock();
        let s: &mut Scratch = match guard.as_deref_mut() {
            Ok(s) => s,
            Err(_) => {
                local = Scratch::new(self.n_symbols);
                &mut local
            }
        };
        self.each_element(|t, e, da, db, _| {
            Self::run_element(s, t, &t.states, q, da, db);
            out[e] = [s.out[0], s.out[1], s.out[2]];
        });
        out
    }

    /// Event functions `L − l` of the tension-only elements.
    pub fn events(&self, q: &[f64], g: &mut [f64]) {
        let mut local;
        let mut guard = self.scratch.try_lock();
        let s: &mut Scratch = match guard.as_deref_mut() {
            Ok(s) => s,
            Err(_) => {
                local = Scratch::new(self.n_symbols);
                &mut local
            }
        };
        self.each_element(|t, _, da, db, ev| {
            if let Some(tape) = &t.event {
                Self::run_element(s, t, tape, q, da, db);
                g[ev] = s.out[0];
            }
        });
    }

    /// Positions of all points, `dimensions` each.
    pub fn positions(&self, q: &[f64], out: &mut [f64]) {
        let d = self.dimensions;
        let mut local;
        let mut guard = self.scratch.try_lock();
        let s: &mut Scratch = match guard.as_deref_mut() {
            Ok(s) => s,
            Err(_) => {
                local = Scratch::new(self.n_symbols);
                &mut local
            }
        };
        self.each_point(|t, p, dof| {
            Self::run_point(s, t, &t.position, q, None, dof);
            out[p * d..(p + 1) * d].copy_from_slice(&s.out[..d]);
        });
    }

    /// Velocities of all points, `dimensions` each.
    pub fn velocities(&self, q: &[f64], v: &[f64], out: &mut [f64]) {
        let d = self.dimensions;
        let mut local;
        let mut guard = self.scratch.try_lock();
        let s: &mut Scratch = match guard.as_deref_mut() {
            Ok(s) => s,
            Err(_) => {
                local = Scratch::new(self.n_symbols);
                &mut local
            }
        };
        self.each_point(|t, p, dof| {
            Self::run_point(s, t, &t.velocity, q, Some(v), dof);
            out[p * d..(p + 1) * d].copy_from_slice(&s.out[..d]);
        });
    }
}
