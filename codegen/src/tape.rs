//! The interpreter's evaluation form of the IR: a flat tape of instructions in
//! topological order for a fixed set of outputs, evaluated without hashing or
//! recursion. This is the reference semantics the tests compare against.

use crate::ir::{apply, ExprId, Graph, Op};

#[derive(Debug, Clone, Copy)]
enum Arg {
    None,
    Slot(u32),
    Input(u32),
}

#[derive(Debug, Clone)]
struct Instr {
    op: Op,
    a: Arg,
    b: Arg,
}

/// Compiled evaluation of a list of outputs.
#[derive(Debug, Clone)]
pub struct Tape {
    instrs: Vec<Instr>,
    outputs: Vec<Arg>,
    n_inputs: usize,
}

impl Tape {
    /// A tape for `outputs`; symbol `k` of the graph is `inputs[k]` at
    /// evaluation.
    pub fn new(g: &Graph, outputs: &[ExprId]) -> Self {
        let order = g.reachable(outputs);
        let mut slot = vec![u32::MAX; g.len()];
        let mut instrs = Vec::new();
        let arg = |slot: &[u32], g: &Graph, id: ExprId| match g.op(id) {
            Op::Sym(s) => Arg::Input(s),
            _ => Arg::Slot(slot[id.index()]),
        };
        for &id in &order {
            let op = g.op(id);
            if let Op::Sym(_) = op {
                continue;
            }
            let (ch, _) = op.children();
            let a = ch[0].map_or(Arg::None, |c| arg(&slot, g, c));
            let b = ch[1].map_or(Arg::None, |c| arg(&slot, g, c));
            slot[id.index()] = instrs.len() as u32;
            instrs.push(Instr { op, a, b });
        }
        let outputs = outputs.iter().map(|&o| arg(&slot, g, o)).collect();
        Tape {
            instrs,
            outputs,
            n_inputs: g.symbols().len(),
        }
    }

    pub fn n_outputs(&self) -> usize {
        self.outputs.len()
    }

    /// Number of instructions (a size measure).
    pub fn len(&self) -> usize {
        self.instrs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.instrs.is_empty()
    }

    /// Evaluate: `inputs` indexed by symbol number (at least as many as the
    /// graph had symbols when the tape was built), results into `out`.
    /// `scratch` is reused between calls.
    pub fn eval(&self, inputs: &[f64], scratch: &mut Vec<f64>, out: &mut [f64]) {
        debug_assert!(inputs.len() >= self.n_inputs);
        scratch.clear();
        scratch.reserve(self.instrs.len());
        let get = |s: &[f64], a: Arg| match a {
            Arg::Slot(i) => s[i as usize],
            Arg::Input(i) => inputs[i as usize],
            Arg::None => 0.0,
        };
        for ins in &self.instrs {
            let x = get(scratch, ins.a);
            let y = get(scratch, ins.b);
            let v = apply(&ins.op, x, y);
            scratch.push(v);
        }
        for (o, &a) in out.iter_mut().zip(&self.outputs) {
            *o = get(scratch, a);
        }
    }

    /// Convenience: evaluate into a fresh vector.
    pub fn eval_vec(&self, inputs: &[f64]) -> Vec<f64> {
        let mut s = Vec::new();
        let mut out = vec![0.0; self.outputs.len()];
        self.eval(inputs, &mut s, &mut out);
        out
    }
}

impl Graph {
    /// Evaluate `outputs` with symbol values `inputs` (indexed by symbol).
    pub fn eval(&self, outputs: &[ExprId], inputs: &[f64]) -> Vec<f64> {
        Tape::new(self, outputs).eval_vec(inputs)
    }
}
