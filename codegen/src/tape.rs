//! The interpreter's evaluation form of the IR: a flat tape of instructions in
//! topological order for a fixed set of outputs, evaluated without hashing or
//! recursion. This is the reference semantics the tests compare against:
//! each instruction is one f64 operation, the same the emitter prints
//! (`relu` is `max(x, 0)`, `step` is `x > 0 ? 1 : 0`).

use crate::ir::{ExprId, Graph, Op};

/// One instruction; operands are slot numbers. Slots `0..n_inputs` hold the
/// tape's inputs, slot `n_inputs + k` the result of instruction `k`.
#[derive(Debug, Clone, Copy)]
enum Ins {
    Const(f64),
    Add(u32, u32),
    Sub(u32, u32),
    Mul(u32, u32),
    Div(u32, u32),
    Neg(u32),
    Recip(u32),
    Powi(u32, i32),
    Sqrt(u32),
    Relu(u32),
    Step(u32),
    Sin(u32),
    Cos(u32),
}

/// Lanes of [`Tape::eval_block`].
pub const BLOCK: usize = 32;

/// Compiled evaluation of a list of outputs.
#[derive(Debug, Clone)]
pub struct Tape {
    /// Symbol number of each input slot.
    inputs: Vec<u32>,
    instrs: Vec<Ins>,
    outputs: Vec<u32>,
}

impl Tape {
    /// A tape for `outputs`; symbol `k` of the graph is `inputs[k]` at
    /// evaluation.
    pub fn new(g: &Graph, outputs: &[ExprId]) -> Self {
        let order = g.reachable(outputs);
        let mut slot = vec![u32::MAX; g.len()];
        let mut inputs = Vec::new();
        for &id in &order {
            if let Op::Sym(s) = g.op(id) {
                slot[id.index()] = inputs.len() as u32;
                inputs.push(s);
            }
        }
        let n_in = inputs.len() as u32;
        let mut instrs = Vec::new();
        for &id in &order {
            let s = |e: ExprId| slot[e.index()];
            let ins = match g.op(id) {
                Op::Sym(_) => continue,
                Op::Const(c) => Ins::Const(c),
                Op::Add(a, b) => Ins::Add(s(a), s(b)),
                Op::Sub(a, b) => Ins::Sub(s(a), s(b)),
                Op::Mul(a, b) => Ins::Mul(s(a), s(b)),
                Op::Div(a, b) => Ins::Div(s(a), s(b)),
                Op::Neg(a) => Ins::Neg(s(a)),
                Op::Recip(a) => Ins::Recip(s(a)),
                Op::Powi(a, n) => Ins::Powi(s(a), n),
                Op::Sqrt(a) => Ins::Sqrt(s(a)),
                Op::Relu(a) => Ins::Relu(s(a)),
                Op::Step(a) => Ins::Step(s(a)),
                Op::Sin(a) => Ins::Sin(s(a)),
                Op::Cos(a) => Ins::Cos(s(a)),
            };
            slot[id.index()] = n_in + instrs.len() as u32;
            instrs.push(ins);
        }
        let outputs = outputs.iter().map(|&o| slot[o.index()]).collect();
        Tape {
            inputs,
            instrs,
            outputs,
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

    /// Evaluate: `inputs` indexed by symbol number, results into `out`.
    /// `slots` is scratch space reused between calls.
    pub fn eval(&self, inputs: &[f64], slots: &mut Vec<f64>, out: &mut [f64]) {
        let n_in = self.inputs.len();
        slots.resize(n_in + self.instrs.len(), 0.0);
        for (x, &s) in slots.iter_mut().zip(&self.inputs) {
            *x = inputs[s as usize];
        }
        for (k, ins) in self.instrs.iter().enumerate() {
            let v = |i: u32| slots[i as usize];
            let r = match *ins {
                Ins::Const(c) => c,
                Ins::Add(a, b) => v(a) + v(b),
                Ins::Sub(a, b) => v(a) - v(b),
                Ins::Mul(a, b) => v(a) * v(b),
                Ins::Div(a, b) => v(a) / v(b),
                Ins::Neg(a) => -v(a),
                Ins::Recip(a) => 1.0 / v(a),
                Ins::Powi(a, n) => v(a).powi(n),
                Ins::Sqrt(a) => v(a).sqrt(),
                Ins::Relu(a) => v(a).max(0.0),
                Ins::Step(a) => {
                    if v(a) > 0.0 {
                        1.0
                    } else {
                        0.0
                    }
                }
                Ins::Sin(a) => v(a).sin(),
                Ins::Cos(a) => v(a).cos(),
            };
            slots[n_in + k] = r;
        }
        for (o, &s) in out.iter_mut().zip(&self.outputs) {
            *o = slots[s as usize];
        }
    }

    /// Symbol number of each input, in the order [`Tape::eval_block`] asks
    /// for them.
    pub fn input_symbols(&self) -> &[u32] {
        &self.inputs
    }

    /// Evaluate `n ≤ BLOCK` instances at once, instruction by instruction
    /// over all lanes (one dispatch per instruction, not per instance).
    /// `load(i, lane)` gives input `i` (see [`Tape::input_symbols`]) of lane
    /// `lane`; read results with [`Tape::block_output`].
    pub fn eval_block(&self, n: usize, slots: &mut Vec<f64>, load: impl Fn(usize, usize) -> f64) {
        debug_assert!(n <= BLOCK);
        let n_in = self.inputs.len();
        slots.resize((n_in + self.instrs.len()) * BLOCK, 0.0);
        for i in 0..n_in {
            for (lane, x) in slots[i * BLOCK..i * BLOCK + n].iter_mut().enumerate() {
                *x = load(i, lane);
            }
        }
        for (k, ins) in self.instrs.iter().enumerate() {
            // Operands always precede the result: split there.
            let (done, rest) = slots.split_at_mut((n_in + k) * BLOCK);
            let dst = &mut rest[..n];
            let src = |a: u32| &done[a as usize * BLOCK..a as usize * BLOCK + n];
            match *ins {
                Ins::Const(c) => dst.fill(c),
                Ins::Add(a, b) => dst
                    .iter_mut()
                    .zip(src(a).iter().zip(src(b)))
                    .for_each(|(d, (x, y))| *d = x + y),
                Ins::Sub(a, b) => dst
                    .iter_mut()
                    .zip(src(a).iter().zip(src(b)))
                    .for_each(|(d, (x, y))| *d = x - y),
                Ins::Mul(a, b) => dst
                    .iter_mut()
                    .zip(src(a).iter().zip(src(b)))
                    .for_each(|(d, (x, y))| *d = x * y),
                Ins::Div(a, b) => dst
                    .iter_mut()
                    .zip(src(a).iter().zip(src(b)))
                    .for_each(|(d, (x, y))| *d = x / y),
                Ins::Neg(a) => dst.iter_mut().zip(src(a)).for_each(|(d, x)| *d = -x),
                Ins::Recip(a) => dst.iter_mut().zip(src(a)).for_each(|(d, x)| *d = 1.0 / x),
                Ins::Powi(a, p) => dst.iter_mut().zip(src(a)).for_each(|(d, x)| *d = x.powi(p)),
                Ins::Sqrt(a) => dst.iter_mut().zip(src(a)).for_each(|(d, x)| *d = x.sqrt()),
                Ins::Relu(a) => dst
                    .iter_mut()
                    .zip(src(a))
                    .for_each(|(d, x)| *d = x.max(0.0)),
                Ins::Step(a) => dst
                    .iter_mut()
                    .zip(src(a))
                    .for_each(|(d, x)| *d = if *x > 0.0 { 1.0 } else { 0.0 }),
                Ins::Sin(a) => dst.iter_mut().zip(src(a)).for_each(|(d, x)| *d = x.sin()),
                Ins::Cos(a) => dst.iter_mut().zip(src(a)).for_each(|(d, x)| *d = x.cos()),
            }
        }
    }

    /// Output `o` of lane `lane` after [`Tape::eval_block`].
    #[inline]
    pub fn block_output(&self, slots: &[f64], o: usize, lane: usize) -> f64 {
        slots[self.outputs[o] as usize * BLOCK + lane]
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
