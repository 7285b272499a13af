//! Symbolic differentiation `∂e/∂sym` on the [`Graph`], memoized per
//! `(node, symbol)`; results go through the simplifying constructors.

use crate::ir::{ExprId, Graph, Node};

impl Graph {
    /// `∂e/∂s` where `s` is a symbol node (see [`Graph::symbol`]).
    pub fn diff(&mut self, e: ExprId, s: ExprId) -> ExprId {
        match self.node(s) {
            Node::Sym(k) => self.diff_sym(e, k),
            _ => panic!("diff: {s:?} is not a symbol"),
        }
    }

    /// `∂e/∂(symbol number k)`.
    pub fn diff_sym(&mut self, e: ExprId, k: u32) -> ExprId {
        if let Some(&d) = self.diff_memo.get(&(e, k)) {
            return d;
        }
        let d = match self.node(e) {
            Node::Const(_) => Graph::ZERO,
            Node::Sym(s) => {
                if s == k {
                    Graph::ONE
                } else {
                    Graph::ZERO
                }
            }
            Node::Add(a, b) => {
                let da = self.diff_sym(a, k);
                let db = self.diff_sym(b, k);
                self.add(da, db)
            }
            Node::Mul(a, b) => {
                let da = self.diff_sym(a, k);
                let db = self.diff_sym(b, k);
                let l = self.mul(da, b);
                let r = self.mul(a, db);
                self.add(l, r)
            }
            Node::Neg(a) => {
                let da = self.diff_sym(a, k);
                self.neg(da)
            }
            Node::Recip(a) => {
                // d(1/a) = −da / a²
                let da = self.diff_sym(a, k);
                if da == Graph::ZERO {
                    Graph::ZERO
                } else {
                    let p = self.powi(a, -2);
                    let m = self.mul(da, p);
                    self.neg(m)
                }
            }
            Node::Powi(a, n) => {
                let da = self.diff_sym(a, k);
                if da == Graph::ZERO {
                    Graph::ZERO
                } else {
                    let c = self.constant(f64::from(n));
                    let p = self.powi(a, n - 1);
                    let m = self.mul(p, da);
                    self.mul(c, m)
                }
            }
            Node::Sqrt(a) => {
                // d√a = da / (2√a)
                let da = self.diff_sym(a, k);
                if da == Graph::ZERO {
                    Graph::ZERO
                } else {
                    let r = self.recip(e);
                    let h = self.constant(0.5);
                    let m = self.mul(da, r);
                    self.mul(h, m)
                }
            }
            Node::Relu(a) => {
                let da = self.diff_sym(a, k);
                if da == Graph::ZERO {
                    Graph::ZERO
                } else {
                    let st = self.step(a);
                    self.mul(st, da)
                }
            }
            // Zero almost everywhere; the kink is handled by event location.
            Node::Step(_) => Graph::ZERO,
            Node::Sin(a) => {
                let da = self.diff_sym(a, k);
                if da == Graph::ZERO {
                    Graph::ZERO
                } else {
                    let c = self.cos(a);
                    self.mul(c, da)
                }
            }
            Node::Cos(a) => {
                let da = self.diff_sym(a, k);
                if da == Graph::ZERO {
                    Graph::ZERO
                } else {
                    let s = self.sin(a);
                    let m = self.mul(s, da);
                    self.neg(m)
                }
            }
        };
        self.diff_memo.insert((e, k), d);
        d
    }

    /// Gradient of `e` with respect to the given symbols.
    pub fn gradient(&mut self, e: ExprId, syms: &[ExprId]) -> Vec<ExprId> {
        syms.iter().map(|&s| self.diff(e, s)).collect()
    }
}
