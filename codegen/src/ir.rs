//! The expression IR: a hash-consed DAG in an arena ([`Graph`]), addressed by
//! [`ExprId`]. Structurally equal subexpressions are one node, so common
//! subexpression elimination is free. Constructors simplify as they build.
//!
//! # Simplification rules and their domain
//! Every rule is an identity of real arithmetic under the assumption that every
//! subexpression evaluates to a *finite* number (which holds for the models we
//! compile: lengths stay positive and forces finite):
//! - constant folding (only when the result is finite, so no NaN or infinity
//!   is ever a constant; `-0.0` is stored as `0.0`);
//! - `x + 0 → x`, `x·1 → x`, `x·0 → 0` (finite `x`), `−(−x) → x`;
//! - like terms: `c·x + d·x → (c+d)·x`, hence `a − a → 0` and `x + x → 2·x`;
//!   constants are pulled to the front of products, `c·(d·x) → (cd)·x`;
//! - powers: `x·x → x²`, `xⁿ·xᵐ → xⁿ⁺ᵐ` only for exponents of one sign
//!   (`x²·x⁻¹` stays: it is NaN at 0, `x` is not; `1/x` counts as `x⁻¹`),
//!   `(xⁿ)ᵐ → xⁿᵐ`, `1/xⁿ → x⁻ⁿ`, `1/(1/x) → x`;
//! - `relu(x)·step(x) → relu(x)`, `step(x)ⁿ → step(x)`, `relu(relu x) → relu x`.
//!
//! Never applied: `x/x → 1`, `x·x⁻¹ → 1`, `√(x²) → x` (all wrong at zero or
//! for negative `x`).
//!
//! Commutative operands are ordered canonically (constants first, then by
//! node id), so `a + b` and `b + a` are the same node. Node ids follow
//! creation order and children are always created before their parents, so
//! sorting ids gives a topological order.

use std::collections::HashMap;

/// Index of a node in a [`Graph`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ExprId(pub u32);

impl ExprId {
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// A node of the DAG. `Const` holds the bits of a finite `f64` (never `-0.0`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    Const(u64),
    /// Index into the graph's symbol table.
    Sym(u32),
    Add(ExprId, ExprId),
    Mul(ExprId, ExprId),
    Neg(ExprId),
    Recip(ExprId),
    Powi(ExprId, i32),
    Sqrt(ExprId),
    /// `max(x, 0)`.
    Relu(ExprId),
    /// Heaviside: `1` for `x > 0`, else `0` (the derivative of `relu`).
    Step(ExprId),
    Sin(ExprId),
    Cos(ExprId),
}

/// The operation a node stands for, with the two fusions printers and the
/// tape use: `a + (−b)` is `Sub(a, b)` and `a · (1/b)` is `Div(a, b)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Op {
    Const(f64),
    Sym(u32),
    Add(ExprId, ExprId),
    Sub(ExprId, ExprId),
    Mul(ExprId, ExprId),
    Div(ExprId, ExprId),
    Neg(ExprId),
    Recip(ExprId),
    Powi(ExprId, i32),
    Sqrt(ExprId),
    Relu(ExprId),
    Step(ExprId),
    Sin(ExprId),
    Cos(ExprId),
}

impl Op {
    /// Operands, in evaluation order.
    pub fn children(&self) -> ([Option<ExprId>; 2], usize) {
        use Op::*;
        match *self {
            Const(_) | Sym(_) => ([None, None], 0),
            Add(a, b) | Sub(a, b) | Mul(a, b) | Div(a, b) => ([Some(a), Some(b)], 2),
            Neg(a) | Recip(a) | Powi(a, _) | Sqrt(a) | Relu(a) | Step(a) | Sin(a) | Cos(a) => {
                ([Some(a), None], 1)
            }
        }
    }

    /// Iterator over the operands.
    pub fn operands(&self) -> impl Iterator<Item = ExprId> {
        let (c, _) = self.children();
        c.into_iter().flatten()
    }
}

/// Hash-consed expression arena with a symbol table.
#[derive(Debug, Clone)]
pub struct Graph {
    nodes: Vec<Node>,
    index: HashMap<Node, ExprId>,
    symbols: Vec<String>,
    sym_index: HashMap<String, u32>,
    pub(crate) diff_memo: HashMap<(ExprId, u32), ExprId>,
}

impl Default for Graph {
    fn default() -> Self {
        Self::new()
    }
}

impl Graph {
    /// The constant `0`, always node 0.
    pub const ZERO: ExprId = ExprId(0);
    /// The constant `1`, always node 1.
    pub const ONE: ExprId = ExprId(1);

    pub fn new() -> Self {
        let mut g = Graph {
            nodes: Vec::new(),
            index: HashMap::new(),
            symbols: Vec::new(),
            sym_index: HashMap::new(),
            diff_memo: HashMap::new(),
        };
        let z = g.intern(Node::Const(0.0f64.to_bits()));
        let o = g.intern(Node::Const(1.0f64.to_bits()));
        debug_assert_eq!((z, o), (Self::ZERO, Self::ONE));
        g
    }

    /// Number of nodes in the arena.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    pub fn node(&self, id: ExprId) -> Node {
        self.nodes[id.index()]
    }

    /// Symbol names, indexed by `Node::Sym`.
    pub fn symbols(&self) -> &[String] {
        &self.symbols
    }

    pub fn symbol_name(&self, sym: u32) -> &str {
        &self.symbols[sym as usize]
    }

    /// Index of a symbol by name, if it exists.
    pub fn symbol_index(&self, name: &str) -> Option<u32> {
        self.sym_index.get(name).copied()
    }

    fn intern(&mut self, node: Node) -> ExprId {
        if let Some(&id) = self.index.get(&node) {
            return id;
        }
        let id =
            ExprId(u32::try_from(self.nodes.len()).expect("expression graph exceeds u32 nodes"));
        self.nodes.push(node);
        self.index.insert(node, id);
        id
    }

    /// The value of a constant node.
    pub fn as_const(&self, id: ExprId) -> Option<f64> {
        match self.node(id) {
            Node::Const(bits) => Some(f64::from_bits(bits)),
            _ => None,
        }
    }

    /// The operation `id` stands for, with `a + (−b)` shown as `Sub` and
    /// `a·(1/b)` as `Div`.
    pub fn op(&self, id: ExprId) -> Op {
        match self.node(id) {
            Node::Const(b) => Op::Const(f64::from_bits(b)),
            Node::Sym(s) => Op::Sym(s),
            Node::Add(a, b) => match (self.node(a), self.node(b)) {
                (_, Node::Neg(nb)) => Op::Sub(a, nb),
                (Node::Neg(na), _) => Op::Sub(b, na),
                _ => Op::Add(a, b),
            },
            Node::Mul(a, b) => match (self.node(a), self.node(b)) {
                (_, Node::Recip(rb)) => Op::Div(a, rb),
                (Node::Recip(ra), _) => Op::Div(b, ra),
                _ => Op::Mul(a, b),
            },
            Node::Neg(a) => Op::Neg(a),
            Node::Recip(a) => Op::Recip(a),
            Node::Powi(a, n) => Op::Powi(a, n),
            Node::Sqrt(a) => Op::Sqrt(a),
            Node::Relu(a) => Op::Relu(a),
            Node::Step(a) => Op::Step(a),
            Node::Sin(a) => Op::Sin(a),
            Node::Cos(a) => Op::Cos(a),
        }
    }

    /// A named symbol (created on first use).
    pub fn symbol(&mut self, name: &str) -> ExprId {
        let s = match self.sym_index.get(name) {
            Some(&s) => s,
            None => {
                let s = u32::try_from(self.symbols.len()).expect("too many symbols");
                self.symbols.push(name.to_string());
                self.sym_index.insert(name.to_string(), s);
                s
            }
        };
        self.intern(Node::Sym(s))
    }

    /// A constant. Panics on a non-finite value (the compiler only builds
    /// constants from validated specs).
    pub fn constant(&mut self, v: f64) -> ExprId {
        assert!(v.is_finite(), "non-finite constant {v} in an expression");
        let v = if v == 0.0 { 0.0 } else { v };
        self.intern(Node::Const(v.to_bits()))
    }

    /// A constant if `v` is finite.
    fn fold(&mut self, v: f64) -> Option<ExprId> {
        v.is_finite().then(|| self.constant(v))
    }

    /// Canonical order of commutative operands: constants first, then by id.
    fn order(&self, a: ExprId, b: ExprId) -> (ExprId, ExprId) {
        let key = |id: ExprId| (self.as_const(id).is_none(), id);
        if key(a) <= key(b) {
            (a, b)
        } else {
            (b, a)
        }
    }

    /// Split `e` into `(coefficient, base)` with `e = coefficient · base`;
    /// constants split as `(c, 1)`.
    fn split(&self, e: ExprId) -> (f64, ExprId) {
        match self.node(e) {
            Node::Const(b) => (f64::from_bits(b), Self::ONE),
            Node::Neg(x) => (-1.0, x),
            Node::Mul(a, x) => match self.as_const(a) {
                Some(c) => (c, x),
                None => (1.0, e),
            },
            _ => (1.0, e),
        }
    }

    /// `c · base` for a base that carries no coefficient of its own.
    fn scale(&mut self, c: f64, base: ExprId) -> ExprId {
        if base == Self::ONE {
            return self.constant(c);
        }
        if c == 0.0 {
            Self::ZERO
        } else if c == 1.0 {
            base
        } else if c == -1.0 {
            self.intern(Node::Neg(base))
        } else {
            let k = self.constant(c);
            self.intern(Node::Mul(k, base))
        }
    }

    pub fn add(&mut self, a: ExprId, b: ExprId) -> ExprId {
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            if let Some(r) = self.fold(x + y) {
                return r;
            }
        }
        if a == Self::ZERO {
            return b;
        }
        if b == Self::ZERO {
            return a;
        }
        // c + (d + x) → (c + d) + x
        for (c, other) in [(a, b), (b, a)] {
            if let (Some(cv), Node::Add(d, x)) = (self.as_const(c), self.node(other)) {
                if let Some(dv) = self.as_const(d) {
                    if let Some(k) = self.fold(cv + dv) {
                        return self.add(k, x);
                    }
                }
            }
        }
        let (ca, xa) = self.split(a);
        let (cb, xb) = self.split(b);
        if xa == xb && xa != Self::ONE && (ca + cb).is_finite() {
            return self.scale(ca + cb, xa);
        }
        let (a, b) = self.order(a, b);
        self.intern(Node::Add(a, b))
    }

    pub fn neg(&mut self, a: ExprId) -> ExprId {
        match self.node(a) {
            Node::Const(b) => self.constant(-f64::from_bits(b)),
            Node::Neg(x) => x,
            _ => {
                let (c, x) = self.split(a);
                self.scale(-c, x)
            }
        }
    }

    pub fn sub(&mut self, a: ExprId, b: ExprId) -> ExprId {
        let nb = self.neg(b);
        self.add(a, nb)
    }

    pub fn mul(&mut self, a: ExprId, b: ExprId) -> ExprId {
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            if let Some(r) = self.fold(x * y) {
                return r;
            }
        }
        if a == Self::ZERO || b == Self::ZERO {
            return Self::ZERO;
        }
        let (ca, xa) = self.split(a);
        let (cb, xb) = self.split(b);
        let c = ca * cb;
        if !c.is_finite() {
            let (a, b) = self.order(a, b);
            return self.intern(Node::Mul(a, b));
        }
        let base = if xa == Self::ONE {
            xb
        } else if xb == Self::ONE {
            xa
        } else {
            self.mul_base(xa, xb)
        };
        let (c2, base) = self.split(base);
        self.scale(c * c2, base)
    }

    /// A rule for two coefficient-free factors, if one applies.
    fn combine(&mut self, x: ExprId, y: ExprId) -> Option<ExprId> {
        if x == y {
            return Some(self.powi(x, 2));
        }
        // Both factors as powers `base^n` (`1/b` is `b^-1`); merging is exact
        // in real arithmetic and, with exponents of one sign, never turns a
        // 0·∞ (NaN) into a number.
        let power = |g: &Graph, e: ExprId| match g.node(e) {
            Node::Powi(b, n) => (b, n),
            Node::Recip(b) => (b, -1),
            _ => (e, 1),
        };
        let ((bx, n), (by, m)) = (power(self, x), power(self, y));
        if bx == by && n.signum() == m.signum() {
            if let Some(k) = n.checked_add(m) {
                return Some(self.powi(bx, k));
            }
        }
        match (self.node(x), self.node(y)) {
            (Node::Relu(p), Node::Step(r)) if p == r => Some(x),
            (Node::Step(r), Node::Relu(p)) if p == r => Some(y),
            _ => None,
        }
    }

    /// Product of two coefficient-free factors; looks one level into
    /// products so `relu·(step·y)` still meets its rule.
    fn mul_base(&mut self, x: ExprId, y: ExprId) -> ExprId {
        if let Some(r) = self.combine(x, y) {
            return r;
        }
        for (p, other) in [(x, y), (y, x)] {
            if let Node::Mul(u, w) = self.node(other) {
                if self.as_const(u).is_none() {
                    if let Some(r) = self.combine(p, u) {
                        return self.mul(r, w);
                    }
                    if let Some(r) = self.combine(p, w) {
                        return self.mul(r, u);
                    }
                }
            }
        }
        let (a, b) = self.order(x, y);
        self.intern(Node::Mul(a, b))
    }

    pub fn recip(&mut self, a: ExprId) -> ExprId {
        match self.node(a) {
            Node::Const(b) => {
                let v = f64::from_bits(b);
                match self.fold(1.0 / v) {
                    Some(r) => r,
                    None => self.intern(Node::Recip(a)),
                }
            }
            Node::Recip(x) => x,
            Node::Powi(x, n) => self.powi(x, -n),
            Node::Neg(x) => {
                let r = self.recip(x);
                self.neg(r)
            }
            Node::Mul(k, x) if self.as_const(k).is_some() => {
                let c = self.as_const(k).unwrap_or(1.0);
                let inv = 1.0 / c;
                if inv.is_finite() {
                    let r = self.recip(x);
                    let (c2, base) = self.split(r);
                    self.scale(inv * c2, base)
                } else {
                    self.intern(Node::Recip(a))
                }
            }
            _ => self.intern(Node::Recip(a)),
        }
    }

    /// The product `a·b` as one node, unsimplified (operands in canonical
    /// order): for the evaluation forms of [`crate::factor`], which choose
    /// their association on purpose. Not meant for differentiation.
    pub fn mul_as_is(&mut self, a: ExprId, b: ExprId) -> ExprId {
        let (a, b) = self.order(a, b);
        self.intern(Node::Mul(a, b))
    }

    /// `−a` as one node, unsimplified (see [`Graph::mul_as_is`]).
    pub fn neg_as_is(&mut self, a: ExprId) -> ExprId {
        self.intern(Node::Neg(a))
    }

    pub fn div(&mut self, a: ExprId, b: ExprId) -> ExprId {
        let r = self.recip(b);
        self.mul(a, r)
    }

    pub fn powi(&mut self, a: ExprId, n: i32) -> ExprId {
        if n == 0 {
            return Self::ONE;
        }
        if n == 1 {
            return a;
        }
        match self.node(a) {
            Node::Const(b) => match self.fold(f64::from_bits(b).powi(n)) {
                Some(r) => r,
                None => self.intern(Node::Powi(a, n)),
            },
            Node::Powi(x, m) => match m.checked_mul(n) {
                Some(k) => self.powi(x, k),
                None => self.intern(Node::Powi(a, n)),
            },
            Node::Recip(x) => self.powi(x, -n),
            Node::Step(_) if n >= 1 => a,
            Node::Neg(x) => {
                let p = self.powi(x, n);
                if n % 2 == 0 {
                    p
                } else {
                    self.neg(p)
                }
            }
            Node::Mul(k, x) if self.as_const(k).is_some() => {
                let c = self.as_const(k).unwrap_or(1.0).powi(n);
                if c.is_finite() && c != 0.0 {
                    let p = self.powi(x, n);
                    let (c2, base) = self.split(p);
                    self.scale(c * c2, base)
                } else {
                    self.intern(Node::Powi(a, n))
                }
            }
            _ => self.intern(Node::Powi(a, n)),
        }
    }

    pub fn sqrt(&mut self, a: ExprId) -> ExprId {
        if let Some(v) = self.as_const(a) {
            if v >= 0.0 {
                return self.constant(v.sqrt());
            }
        }
        self.intern(Node::Sqrt(a))
    }

    pub fn relu(&mut self, a: ExprId) -> ExprId {
        match self.node(a) {
            Node::Const(b) => self.constant(f64::from_bits(b).max(0.0)),
            Node::Relu(_) | Node::Step(_) => a,
            _ => self.intern(Node::Relu(a)),
        }
    }

    pub fn step(&mut self, a: ExprId) -> ExprId {
        match self.node(a) {
            Node::Const(b) => self.constant(if f64::from_bits(b) > 0.0 { 1.0 } else { 0.0 }),
            Node::Step(_) => a,
            Node::Relu(x) => self.step(x),
            _ => self.intern(Node::Step(a)),
        }
    }

    pub fn sin(&mut self, a: ExprId) -> ExprId {
        match self.as_const(a) {
            Some(v) => self.constant(v.sin()),
            None => self.intern(Node::Sin(a)),
        }
    }

    pub fn cos(&mut self, a: ExprId) -> ExprId {
        match self.as_const(a) {
            Some(v) => self.constant(v.cos()),
            None => self.intern(Node::Cos(a)),
        }
    }

    /// Sum of several terms (`0` for none).
    pub fn sum(&mut self, terms: impl IntoIterator<Item = ExprId>) -> ExprId {
        terms
            .into_iter()
            .fold(Self::ZERO, |acc, t| self.add(acc, t))
    }

    /// Dot product of two equally long vectors.
    pub fn dot(&mut self, a: &[ExprId], b: &[ExprId]) -> ExprId {
        let mut acc = Self::ZERO;
        for (&x, &y) in a.iter().zip(b) {
            let p = self.mul(x, y);
            acc = self.add(acc, p);
        }
        acc
    }

    /// Whether `e` depends on symbol `sym`.
    pub fn depends_on(&self, e: ExprId, sym: u32) -> bool {
        let mut stack = vec![e];
        let mut seen = vec![false; self.len()];
        while let Some(x) = stack.pop() {
            if std::mem::replace(&mut seen[x.index()], true) {
                continue;
            }
            match self.op(x) {
                Op::Sym(s) if s == sym => return true,
                op => stack.extend(op.operands()),
            }
        }
        false
    }

    /// All nodes reachable from `roots` through [`Graph::op`] operands, in
    /// topological (increasing id) order.
    pub fn reachable(&self, roots: &[ExprId]) -> Vec<ExprId> {
        let mut seen = vec![false; self.len()];
        let mut stack: Vec<ExprId> = roots.to_vec();
        while let Some(x) = stack.pop() {
            if std::mem::replace(&mut seen[x.index()], true) {
                continue;
            }
            stack.extend(self.op(x).operands());
        }
        seen.iter()
            .enumerate()
            .filter(|(_, s)| **s)
            .map(|(i, _)| ExprId(i as u32))
            .collect()
    }
}
