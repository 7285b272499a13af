//! Rust emission: a [`ModelIr`] becomes `pub struct Kernels;` and an
//! `impl ::tros_runtime::Model for Kernels`, built with `quote` and printed by
//! `prettyplease`, byte-for-byte deterministic.
//!
//! Each kernel body binds the symbols it reads (`let qa0 = q[a];`), then every
//! DAG node used more than once as a `let t<n>` in topological order; nodes
//! used once are inlined. Instances of a kind run in one loop (or a loop over
//! a small table of runs), so the code grows with the number of kinds only.
//! Floats are printed with `{:?}`, the shortest representation that
//! round-trips; the IR holds no NaN, infinity or negative zero.

use proc_macro2::{Ident, Literal, TokenStream};
use quote::{format_ident, quote};

use crate::interp::nonzero_block;
use crate::ir::{ExprId, Graph, Op};
use crate::lower::{ElementKernel, ModelIr, PointKernel, PointRun};

/// A float literal that round-trips exactly (sign handled by the caller).
pub(crate) fn float_lit(v: f64, suffixed: bool) -> TokenStream {
    debug_assert!(v.is_finite() && v >= 0.0);
    let mut s = format!("{v:?}");
    if suffixed {
        s.push_str("_f64");
    }
    let lit: Literal = s.parse().expect("float literal");
    quote!(#lit)
}

pub(crate) fn usize_lit(v: usize) -> Literal {
    Literal::usize_unsuffixed(v)
}

/// `base + k·stride` as an index expression (`k` the loop variable).
pub(crate) fn index(base: TokenStream, offset: usize) -> TokenStream {
    if offset == 0 {
        base
    } else {
        let o = usize_lit(offset);
        quote!(#base + #o)
    }
}

// Operator precedence of an emitted expression (higher binds tighter).
// `if` expressions: fine as a whole statement value, parenthesized as operands.
const P_IF: u8 = 0;
const P_ADD: u8 = 1;
const P_MUL: u8 = 2;
const P_UNARY: u8 = 3;
const P_ATOM: u8 = 4;

/// Emits one kernel body: symbol loads, shared temporaries, output exprs.
pub(crate) struct Body<'g> {
    g: &'g Graph,
    names: Vec<Option<Ident>>,
    pub(crate) stmts: Vec<TokenStream>,
}

impl<'g> Body<'g> {
    /// Prepare `outputs`; `load(sym)` is the expression reading a symbol.
    pub(crate) fn new(
        g: &'g Graph,
        outputs: &[ExprId],
        load: &dyn Fn(&str) -> TokenStream,
    ) -> Self {
        let order = g.reachable(outputs);
        let mut uses = vec![0u32; g.len()];
        for &id in &order {
            for c in g.op(id).operands() {
                uses[c.index()] += 1;
            }
        }
        for &o in outputs {
            uses[o.index()] += 1;
        }
        let mut body = Body {
            g,
            names: vec![None; g.len()],
            stmts: Vec::new(),
        };
        let mut n_temps = 0usize;
        for &id in &order {
            match g.op(id) {
                Op::Const(_) => {}
                Op::Sym(s) => {
                    let name = g.symbol_name(s);
                    let ident = format_ident!("{}", name);
                    let rhs = load(name);
                    body.stmts.push(quote!(let #ident = #rhs;));
                    body.names[id.index()] = Some(ident);
                }
                _ if uses[id.index()] >= 2 => {
                    let (e, _) = body.render(id);
                    let ident = format_ident!("t{}", n_temps);
                    n_temps += 1;
                    body.stmts.push(quote!(let #ident = #e;));
                    body.names[id.index()] = Some(ident);
                }
                _ => {}
            }
        }
        body
    }

    /// Render with at least precedence `min` (parenthesized otherwise).
    pub(crate) fn operand(&self, id: ExprId, min: u8) -> TokenStream {
        let (e, p) = self.render(id);
        if p >= min {
            e
        } else {
            quote!((#e))
        }
    }

    fn receiver(&self, id: ExprId) -> TokenStream {
        if let Op::Const(c) = self.g.op(id) {
            let lit = float_lit(c.abs(), true);
            return if c < 0.0 { quote!((-#lit)) } else { lit };
        }
        self.operand(id, P_ATOM)
    }

    fn render(&self, id: ExprId) -> (TokenStream, u8) {
        if let Some(n) = &self.names[id.index()] {
            return (quote!(#n), P_ATOM);
        }
        let bin = |a: ExprId, b: ExprId, p: u8, op: TokenStream| {
            // Left-associative parse: the right operand must bind tighter so
            // the evaluation order is exactly the DAG's.
            let l = self.operand(a, p);
            let r = self.operand(b, p + 1);
            (quote!(#l #op #r), p)
        };
        match self.g.op(id) {
            Op::Const(c) => {
                let lit = float_lit(c.abs(), false);
                if c < 0.0 {
                    (quote!(-#lit), P_UNARY)
                } else {
                    (lit, P_ATOM)
                }
            }
            Op::Sym(_) => unreachable!("symbols are bound"),
            // `c + x` prints as `x + c` / `x - |c|`: IEEE addition commutes
            // and `x - y` is `x + (-y)` exactly, so the value is unchanged.
            Op::Add(a, b) => match self.g.as_const(a) {
                Some(c) if self.g.as_const(b).is_none() => {
                    let x = self.operand(b, P_ADD);
                    let lit = float_lit(c.abs(), false);
                    if c < 0.0 {
                        (quote!(#x - #lit), P_ADD)
                    } else {
                        (quote!(#x + #lit), P_ADD)
                    }
                }
                // `x + (-c)·y` prints as `x - c·y`: `(-c)·y` is `-(c·y)`
                // exactly (the sign of a product is exact), so again the
                // value is unchanged.
                _ => match (self.negative_term(b), self.negative_term(a)) {
                    (Some(t), _) => {
                        let l = self.operand(a, P_ADD);
                        (quote!(#l - #t), P_ADD)
                    }
                    (None, Some(t)) => {
                        let l = self.operand(b, P_ADD);
                        (quote!(#l - #t), P_ADD)
                    }
                    _ => bin(a, b, P_ADD, quote!(+)),
                },
            },
            Op::Sub(a, b) => bin(a, b, P_ADD, quote!(-)),
            Op::Mul(a, b) => bin(a, b, P_MUL, quote!(*)),
            Op::Div(a, b) => bin(a, b, P_MUL, quote!(/)),
            Op::Neg(a) => {
                let x = self.operand(a, P_UNARY);
                (quote!(-#x), P_UNARY)
            }
            Op::Recip(a) => {
                let x = self.operand(a, P_MUL + 1);
                (quote!(1.0 / #x), P_MUL)
            }
            Op::Powi(a, n) => {
                let x = self.receiver(a);
                let n = Literal::i32_unsuffixed(n);
                (quote!(#x.powi(#n)), P_ATOM)
            }
            Op::Sqrt(a) => {
                let x = self.receiver(a);
                (quote!(#x.sqrt()), P_ATOM)
            }
            Op::Relu(a) => {
                let x = self.receiver(a);
                (quote!(#x.max(0.0)), P_ATOM)
            }
            Op::Step(a) => {
                let x = self.operand(a, P_ADD);
                (quote!(if #x > 0.0 { 1.0 } else { 0.0 }), P_IF)
            }
            Op::Sin(a) => {
                let x = self.receiver(a);
                (quote!(#x.sin()), P_ATOM)
            }
            Op::Cos(a) => {
                let x = self.receiver(a);
                (quote!(#x.cos()), P_ATOM)
            }
        }
    }

    /// For an unnamed `(-c)·y` with `c > 0`, the tokens of `c * y`.
    fn negative_term(&self, id: ExprId) -> Option<TokenStream> {
        if self.names[id.index()].is_some() {
            return None;
        }
        match self.g.op(id) {
            Op::Mul(k, y) | Op::Div(k, y) if self.g.as_const(y).is_none() => {
                let c = self.g.as_const(k).filter(|c| *c < 0.0)?;
                let lit = float_lit(-c, false);
                let r = self.operand(y, P_MUL + 1);
                Some(if matches!(self.g.op(id), Op::Div(..)) {
                    quote!(#lit / #r)
                } else {
                    quote!(#lit * #r)
                })
            }
            _ => None,
        }
    }

    pub(crate) fn expr(&self, id: ExprId) -> TokenStream {
        self.render(id).0
    }
}

/// Which loop variables a body needs.
#[derive(Clone, Copy)]
pub(crate) struct Need {
    pub(crate) element: bool,
    pub(crate) event: bool,
}

fn element_load(name: &str) -> TokenStream {
    let (end, i): (&str, usize) = (&name[..2], name[2..].parse().expect("symbol index"));
    let base = if end == "qa" { quote!(a) } else { quote!(b) };
    let ix = index(base, i);
    quote!(q[#ix])
}

/// `base + k·step` (`k·step` when `base` is the literal 0, `base + k` for a
/// step of 1).
fn advance(base: TokenStream, step: usize) -> TokenStream {
    let kk = if step == 1 {
        quote!(k)
    } else {
        let s = usize_lit(step);
        quote!(k * #s)
    };
    if base.to_string() == "0" {
        kk
    } else {
        quote!(#base + #kk)
    }
}

/// The instance count of a run: its literal count, or for a run along a
/// deploying tether the part of it that exists, from `nd` (the deployed
/// node count each method reads from the state first: [`deployed_nodes`]).
pub(crate) fn run_count(count: usize, deployed: Option<isize>) -> TokenStream {
    let cap = usize_lit(count);
    match deployed {
        None => quote!(#cap),
        Some(0) => quote!(nd.min(#cap)),
        Some(off) if off < 0 => {
            let o = usize_lit(off.unsigned_abs());
            quote!(nd.saturating_sub(#o).min(#cap))
        }
        Some(off) => {
            let o = usize_lit(off as usize);
            quote!((nd + #o).min(#cap))
        }
    }
}

/// `let nd = …;`: the deployed node count of a model with a deploying
/// tether, from the length of `q` (`[fixed dofs, nodes 1 … n, l₁, W]`).
pub(crate) fn deployed_nodes(ir: &ModelIr) -> TokenStream {
    match &ir.deploy {
        None => TokenStream::new(),
        Some(d) => {
            let base = usize_lit(d.first_dof + 2 + d.body_coords);
            let dim = usize_lit(ir.dimensions);
            // A deployer at a node carries the store, μ (L_tot − (n + ½) l).
            let store = d.store.map(|[mu, total, l]| {
                let (mu, total, l) = (
                    float_lit(mu, true),
                    float_lit(total, true),
                    float_lit(l, true),
                );
                quote!(let store_m = #mu * (#total - (nd as f64 + 0.5) * #l);)
            });
            quote!(let nd = (q.len() - #base) / #dim; #store)
        }
    }
}

/// Global dof of local coordinate `i` of an element.
fn element_dof(k: &ElementKernel, i: usize) -> TokenStream {
    if i < k.n_a {
        index(quote!(a), i)
    } else {
        index(quote!(b), i - k.n_a)
    }
}

/// Wrap `body` in the loop over an element kind's instances.
pub(crate) fn element_loop(k: &ElementKernel, need: Need, body: TokenStream) -> TokenStream {
    let bindings =
        |a: TokenStream, b: TokenStream, e: TokenStream, ev: TokenStream, single: bool| {
            let step = |x: TokenStream, s: usize| if single { x } else { advance(x, s) };
            let mut t = TokenStream::new();
            if k.n_a > 0 {
                let x = step(a, k.stride);
                t.extend(quote!(let a = #x;));
            }
            if k.n_b > 0 {
                let x = step(b, k.stride);
                t.extend(quote!(let b = #x;));
            }
            if need.element {
                let x = step(e, 1);
                t.extend(quote!(let e = #x;));
            }
            if need.event {
                let x = step(ev, 1);
                t.extend(quote!(let ev = #x;));
            }
            t
        };
    if k.runs.len() == 1 {
        let r = k.runs[0];
        let (a, b, e, ev) = (
            usize_lit(r.dof_a),
            usize_lit(r.dof_b),
            usize_lit(r.element),
            usize_lit(r.event),
        );
        if r.is_dynamic() {
            let n = run_count(r.count, r.deployed);
            let bd = bindings(quote!(#a), quote!(#b), quote!(#e), quote!(#ev), false);
            quote!(for k in 0..#n { #bd #body })
        } else if r.count == 1 {
            let bd = bindings(quote!(#a), quote!(#b), quote!(#e), quote!(#ev), true);
            quote!({ #bd #body })
        } else {
            let n = usize_lit(r.count);
            let bd = bindings(quote!(#a), quote!(#b), quote!(#e), quote!(#ev), false);
            quote!(for k in 0..#n { #bd #body })
        }
    } else {
        let rows = k.runs.iter().map(|r| {
            let (a, b, e, ev, n) = (
                usize_lit(r.dof_a),
                usize_lit(r.dof_b),
                usize_lit(r.element),
                usize_lit(r.event),
                run_count(r.count, r.deployed),
            );
            quote!((#a, #b, #e, #ev, #n))
        });
        let bd = bindings(quote!(a0), quote!(b0), quote!(e0), quote!(ev0), false);
        quote! {
            for &(a0, b0, e0, ev0, n) in [#(#rows),*].iter() {
                for k in 0..n { #bd #body }
            }
        }
    }
}

/// Whether an element kind's runs are chains worth carrying: both ends own
/// dofs, and in every run element `k`'s b end is element `k + 1`'s a end
/// (a run of one trivially), with at least one run longer than one.
fn is_chain(k: &ElementKernel) -> bool {
    k.n_a > 0
        && k.n_a == k.n_b
        && k.stride == k.n_a
        && k.runs.iter().any(|r| r.count > 1)
        && k.runs
            .iter()
            .all(|r| r.count == 1 || r.dof_b == r.dof_a + k.stride)
}

/// Elements per block of a chain run's force loop ([`chain_forces`]).
const CHAIN_BLOCK: usize = 16;

/// The force loop of an element kind whose runs are chains ([`is_chain`]),
/// `f[..] += force` element by element but with the shared node's b-end
/// contribution carried in registers (`fb<i>`) to the next element, which
/// writes the node once: `f[a] = f[a] - fb0 + x0[j];`. Nothing is read back
/// from a store of the previous iteration, so iterations overlap instead of
/// serialising on store-to-load forwarding. Each node still receives the
/// same additions in the same order (`(f + F_b(k−1)) + F_a(k)`), so the
/// result is bit for bit the element-by-element one the interpreter
/// computes; the first element adds `∓0.0` (exact: `x − 0.0` and
/// `x + (−0.0)` are `x`), the run's last b end is written after its loop.
///
/// A run is walked in blocks of up to [`CHAIN_BLOCK`] elements, each in two
/// passes: the element outputs (the same expressions as element by element)
/// into a small array `x` over chunks `qa`/`qb` of `q` (no bounds checks and
/// no stores to `f` between elements), a loop LLVM vectorises across
/// elements (`sqrtpd`/`divpd`); then the chain accumulation into `f`. A chain
/// has no attached end, so every symbol is read from a chunk.
pub(crate) fn chain_forces(g: &Graph, k: &ElementKernel) -> Option<TokenStream> {
    if !is_chain(k) {
        return None;
    }
    let n = k.n_a;
    // Per component: the a and b outputs as (value, negated).
    let term = |e: ExprId| {
        (e != Graph::ZERO).then(|| match g.op(e) {
            Op::Neg(x) => (x, true),
            _ => (e, false),
        })
    };
    let terms: Vec<_> = (0..n)
        .map(|i| (term(k.eval_force[i]), term(k.eval_force[n + i])))
        .collect();
    let ids: Vec<ExprId> = terms
        .iter()
        .flat_map(|(ta, tb)| ta.iter().chain(tb.iter()).map(|t| t.0))
        .collect();
    if ids.is_empty() {
        return Some(TokenStream::new());
    }
    // The distinct output values, each kept in array `x<i>` by a block.
    let mut uniq: Vec<ExprId> = Vec::new();
    for &id in &ids {
        if !uniq.contains(&id) {
            uniq.push(id);
        }
    }
    let slot = |id: ExprId| {
        let i = usize_lit(uniq.iter().position(|&u| u == id).expect("output"));
        quote!(x[#i])
    };
    // The writes to `f` and the carries, from the block's array `x`.
    let (mut writes, mut carry) = (TokenStream::new(), TokenStream::new());
    for (i, (ta, tb)) in terms.iter().enumerate() {
        let ix = index(quote!(a), i);
        let fb = format_ident!("fb{}", i);
        let op = |neg: bool| if neg { quote!(-) } else { quote!(+) };
        let op_assign = |neg: bool| if neg { quote!(-=) } else { quote!(+=) };
        match (ta, tb) {
            (Some((xa, na)), Some((xb, nb))) => {
                let (oa, ob, va, vb) = (op(*na), op(*nb), slot(*xa), slot(*xb));
                writes.extend(quote!(f[#ix] = f[#ix] #ob #fb #oa #va;));
                carry.extend(quote!(#fb = #vb;));
            }
            (Some((xa, na)), None) => {
                let (oa, va) = (op_assign(*na), slot(*xa));
                writes.extend(quote!(f[#ix] #oa #va;));
            }
            (None, Some((xb, nb))) => {
                let (ob, vb) = (op_assign(*nb), slot(*xb));
                writes.extend(quote!(f[#ix] #ob #fb;));
                carry.extend(quote!(#fb = #vb;));
            }
            (None, None) => {}
        }
    }
    let (mut before, mut after) = (TokenStream::new(), TokenStream::new());
    for (i, (_, tb)) in terms.iter().enumerate() {
        if let Some((_, nb)) = tb {
            let ib = index(quote!(b), i);
            let fb = format_ident!("fb{}", i);
            let zero = if *nb { quote!(0.0) } else { quote!(-0.0) };
            before.extend(quote!(let mut #fb = #zero;));
            let ob = if *nb { quote!(-=) } else { quote!(+=) };
            after.extend(quote!(f[#ib] #ob #fb;));
        }
    }
    // The block's pass over the elements reads chunks `qa`/`qb` of `q`.
    let chunk_load = |name: &str| {
        let (end, i): (&str, usize) = (&name[..2], name[2..].parse().expect("symbol index"));
        let (c, i) = (format_ident!("{}", end), usize_lit(i));
        quote!(#c[#i])
    };
    let body1 = Body::new(g, &ids, &chunk_load);
    let stmts = &body1.stmts;
    let stores = uniq.iter().enumerate().map(|(i, &id)| {
        let i = usize_lit(i);
        let v = body1.expr(id);
        quote!(x[#i] = #v;)
    });
    let w = usize_lit(CHAIN_BLOCK);
    let nx = usize_lit(uniq.len());
    let stride = usize_lit(k.stride);
    let ka = advance(quote!(a0), k.stride);
    let kb = advance(quote!(b0), k.stride);
    let (mlen, last) = if k.stride == 1 {
        (quote!(m), quote!(b0 + (n - 1)))
    } else {
        (quote!(m * #stride), quote!(b0 + (n - 1) * #stride))
    };
    let run = quote! {
        #before
        for k in (0..n).step_by(#w) {
            let m = (n - k).min(#w);
            let mut x = [[0.0; #nx]; #w];
            let qa = &q[#ka..][..#mlen];
            let qb = &q[#kb..][..#mlen];
            for (x, (qa, qb)) in x.iter_mut().zip(qa.chunks_exact(#stride).zip(qb.chunks_exact(#stride))) {
                #(#stmts)*
                #(#stores)*
            }
            let f = &mut f[#ka..][..#mlen];
            for (x, f) in x.iter().zip(f.chunks_exact_mut(#stride)) {
                let a = 0;
                #writes
                #carry
            }
        }
        let b = #last;
        #after
    };
    let rows = k.runs.iter().map(|r| {
        let (a, b, n) = (
            usize_lit(r.dof_a),
            usize_lit(r.dof_b),
            run_count(r.count, r.deployed),
        );
        quote!((#a, #b, #n))
    });
    // A run along a deploying tether may be empty; the last b end is only
    // written after at least one element.
    let run = if k.runs.iter().any(|r| r.is_dynamic()) {
        quote!(if n > 0 { #run })
    } else {
        run
    };
    Some(if k.runs.len() == 1 {
        let row = rows.into_iter().next().expect("one run");
        quote!({
            let (a0, b0, n) = #row;
            #run
        })
    } else {
        quote! {
            for &(a0, b0, n) in [#(#rows),*].iter() {
                #run
            }
        }
    })
}

fn point_load(name: &str) -> TokenStream {
    if name == "store_m" {
        return quote!(store_m);
    }
    let (var, i): (&str, usize) = (&name[..1], name[1..].parse().expect("symbol index"));
    let ix = index(quote!(d), i);
    match var {
        "q" => quote!(q[#ix]),
        "v" => quote!(v[#ix]),
        _ => quote!(acc[#ix]),
    }
}

/// Wrap `body` in the loop over a point kind's instances (`d` dof, `p`
/// point): `runs` of points with `n_dof` coordinates each.
pub(crate) fn point_loop(
    n_dof: usize,
    runs: &[PointRun],
    need_point: bool,
    body: TokenStream,
) -> TokenStream {
    let bindings = |d: TokenStream, p: TokenStream, single: bool| {
        let mut t = TokenStream::new();
        if n_dof > 0 {
            let x = if single { d } else { advance(d, n_dof) };
            t.extend(quote!(let d = #x;));
        }
        if need_point {
            let x = if single { p } else { advance(p, 1) };
            t.extend(quote!(let p = #x;));
        }
        t
    };
    if runs.len() == 1 {
        let r = runs[0];
        let (d, p) = (usize_lit(r.dof), usize_lit(r.point));
        if r.is_dynamic() {
            let n = run_count(r.count, r.deployed);
            let bd = bindings(quote!(#d), quote!(#p), false);
            quote!(for k in 0..#n { #bd #body })
        } else if r.count == 1 {
            let bd = bindings(quote!(#d), quote!(#p), true);
            quote!({ #bd #body })
        } else {
            let n = usize_lit(r.count);
            let bd = bindings(quote!(#d), quote!(#p), false);
            quote!(for k in 0..#n { #bd #body })
        }
    } else {
        let rows = runs.iter().map(|r| {
            let (d, p, n) = (
                usize_lit(r.dof),
                usize_lit(r.point),
                run_count(r.count, r.deployed),
            );
            quote!((#d, #p, #n))
        });
        let bd = bindings(quote!(d0), quote!(p0), false);
        quote! {
            for &(d0, p0, n) in [#(#rows),*].iter() {
                for k in 0..n { #bd #body }
            }
        }
    }
}

/// Per-kind element code for one method: the body's outputs and how each is
/// stored.
/// With `chain` (the forces), a kind whose runs are chains gets
/// [`chain_forces`]'s loop instead.
fn for_elements(
    ir: &ModelIr,
    need: Need,
    chain: bool,
    outputs: impl Fn(&ElementKernel) -> Vec<(ExprId, Box<dyn Fn(TokenStream) -> TokenStream>)>,
) -> TokenStream {
    let mut code = TokenStream::new();
    for k in &ir.elements {
        if let Some(c) = chain.then(|| chain_forces(&ir.graph, k)).flatten() {
            code.extend(c);
            continue;
        }
        let outs = outputs(k);
        if outs.is_empty() {
            continue;
        }
        let ids: Vec<ExprId> = outs.iter().map(|o| o.0).collect();
        let body = Body::new(&ir.graph, &ids, &element_load);
        let mut stmts = body.stmts.clone();
        for (id, store) in &outs {
            stmts.push(store(body.expr(*id)));
        }
        code.extend(element_loop(k, need, quote!(#(#stmts)*)));
    }
    code
}

fn for_points(
    ir: &ModelIr,
    need_point: bool,
    outputs: impl Fn(&PointKernel) -> Vec<(ExprId, Box<dyn Fn(TokenStream) -> TokenStream>)>,
) -> TokenStream {
    let mut code = TokenStream::new();
    for k in &ir.points {
        let outs = outputs(k);
        if outs.is_empty() {
            continue;
        }
        let ids: Vec<ExprId> = outs.iter().map(|o| o.0).collect();
        let body = Body::new(&ir.graph, &ids, &point_load);
        let mut stmts = body.stmts.clone();
        for (id, store) in &outs {
            stmts.push(store(body.expr(*id)));
        }
        code.extend(point_loop(k.n_dof, &k.runs, need_point, quote!(#(#stmts)*)));
    }
    code
}

pub(crate) type Store = Box<dyn Fn(TokenStream) -> TokenStream>;

pub(crate) fn store(f: impl Fn(TokenStream) -> TokenStream + 'static) -> Store {
    Box::new(f)
}

/// `target += e`, or `target -= x` for `e = −x`: the same value (IEEE
/// `a + (−x)` is `a − x` exactly), so the interpreter's `+= e` agrees.
pub(crate) fn accumulate(g: &Graph, e: ExprId, target: TokenStream) -> (ExprId, Store) {
    match g.op(e) {
        Op::Neg(x) => (x, store(move |v| quote!(#target -= #v;))),
        _ => (e, store(move |v| quote!(#target += #v;))),
    }
}

/// The items `pub struct Kernels;` and its `Model` implementation.
pub fn emit_tokens(ir: &ModelIr) -> TokenStream {
    if let Some(body) = &ir.body {
        return crate::emit_body::emit_body_tokens(ir, body);
    }
    let g = &ir.graph;
    let name = &ir.name;
    let hash = &ir.spec_hash;
    let dim = usize_lit(ir.dimensions);
    let n_dof = usize_lit(ir.n_dof);
    let n_points = usize_lit(ir.n_points);
    let n_elements = usize_lit(ir.n_elements);
    let n_events = usize_lit(ir.event_elements.len());
    let not_zero = |e: ExprId| e != Graph::ZERO;
    let no = Need {
        element: false,
        event: false,
    };

    // forces
    let el_forces = for_elements(ir, no, true, |k| {
        (0..k.n_local())
            .filter(|&i| not_zero(k.eval_force[i]))
            .map(|i| {
                let ix = element_dof(k, i);
                accumulate(g, k.eval_force[i], quote!(f[#ix]))
            })
            .collect()
    });
    // Points with a constant force set theirs first (all of `f` when they
    // own every dof, else over a zero fill); the others add after the
    // elements.
    let cover = ir.loads_cover_dofs();
    // Without the fill, a reslice still proves `f`'s length once, so the
    // indexing below needs no bounds check each (it is ~1.6× slower without).
    let n_dof_now = match &ir.deploy {
        None => quote!(#n_dof),
        Some(d) => {
            let (base, dl) = (usize_lit(d.first_dof), usize_lit(ir.dimensions));
            quote!(#base + nd * #dl)
        }
    };
    let fill = if cover {
        quote!(let f = &mut f[..#n_dof_now];)
    } else {
        quote!(f[..#n_dof_now].fill(0.0);)
    };
    let pt_loads = for_points(ir, false, |k| {
        if !k.constant_force(g) {
            return Vec::new();
        }
        (0..k.n_dof)
            .filter(|&i| cover || not_zero(k.force[i]))
            .map(|i| {
                let ix = index(quote!(d), i);
                (k.force[i], store(move |e| quote!(f[#ix] = #e;)))
            })
            .collect()
    });
    let pt_forces = for_points(ir, false, |k| {
        if k.constant_force(g) {
            return Vec::new();
        }
        (0..k.n_dof)
            .filter(|&i| not_zero(k.force[i]))
            .map(|i| {
                let ix = index(quote!(d), i);
                (k.force[i], store(move |e| quote!(f[#ix] += #e;)))
            })
            .collect()
    });

    // accelerations: a = M⁻¹ F per point, in place.
    let pt_acc = for_points(ir, false, |k| {
        (0..k.acceleration.len())
            .map(|i| {
                let ix = index(quote!(d), i);
                (k.acceleration[i], store(move |e| quote!(acc[#ix] = #e;)))
            })
            .collect()
    });

    // jacobian
    let el_jac = for_elements(ir, no, false, |k| {
        let n = k.n_local();
        nonzero_block(&k.eval_jacobian, n)
            .into_iter()
            .map(|(r, c, e)| {
                let (ri, ci) = (element_dof(k, r), element_dof(k, c));
                (e, store(move |x| quote!(jac.push(#ri, #ci, #x);)))
            })
            .collect()
    });
    let pt_jac = for_points(ir, false, |k| {
        nonzero_block(&k.jacobian, k.n_dof)
            .into_iter()
            .map(|(r, c, e)| {
                let (ri, ci) = (index(quote!(d), r), index(quote!(d), c));
                (e, store(move |x| quote!(jac.push(#ri, #ci, #x);)))
            })
            .collect()
    });
    let pt_mass = for_points(ir, false, |k| {
        nonzero_block(&k.mass_matrix, k.n_dof)
            .into_iter()
            .map(|(r, c, e)| {
                let (ri, ci) = (index(quote!(d), r), index(quote!(d), c));
                (e, store(move |x| quote!(m.push(#ri, #ci, #x);)))
            })
            .collect()
    });

    // energy
    let has_kinetic = ir.points.iter().any(|k| not_zero(k.kinetic));
    let has_gravity = ir.points.iter().any(|k| not_zero(k.gravity));
    let has_external = ir.points.iter().any(|k| not_zero(k.external));
    let has_elastic = ir.elements.iter().any(|k| not_zero(k.energy)) || ir.deploy.is_some();
    let decl = |name: &str, has: bool| {
        let id = format_ident!("{}", name);
        if has {
            quote!(let mut #id = 0.0;)
        } else {
            quote!(let #id = 0.0;)
        }
    };
    let energy_decls = [
        decl("kinetic", has_kinetic),
        decl("elastic", has_elastic),
        decl("gravity", has_gravity),
        decl("external", has_external),
    ];
    let el_energy = for_elements(ir, no, false, |k| {
        if not_zero(k.energy) {
            vec![(k.energy, store(|e| quote!(elastic += #e;)))]
        } else {
            vec![]
        }
    });
    let pt_energy = for_points(ir, false, |k| {
        let mut v: Vec<(ExprId, Store)> = Vec::new();
        if not_zero(k.kinetic) {
            v.push((k.kinetic, store(|e| quote!(kinetic += #e;))));
        }
        if not_zero(k.gravity) {
            v.push((k.gravity, store(|e| quote!(gravity += #e;))));
        }
        if not_zero(k.external) {
            v.push((k.external, store(|e| quote!(external += #e;))));
        }
        v
    });

    // element states
    let el_states = {
        let mut code = TokenStream::new();
        for k in &ir.elements {
            let ids = [k.tension, k.length, k.strain];
            let body = Body::new(g, &ids, &element_load);
            let stmts = &body.stmts;
            let (t, l, s) = (
                body.expr(k.tension),
                body.expr(k.length),
                body.expr(k.strain),
            );
            let b = quote! {
                #(#stmts)*
                out[e] = ::tros_runtime::ElementState { tension: #t, length: #l, strain: #s };
            };
            code.extend(element_loop(
                k,
                Need {
                    element: true,
                    event: false,
                },
                b,
            ));
        }
        code
    };
    let el_events = {
        let mut code = TokenStream::new();
        for k in &ir.elements {
            if let Some(ev) = k.event {
                let body = Body::new(g, &[ev], &element_load);
                let stmts = &body.stmts;
                let x = body.expr(ev);
                code.extend(element_loop(
                    k,
                    Need {
                        element: false,
                        event: true,
                    },
                    quote!(#(#stmts)* g[ev] = #x;),
                ));
                // Elements not deployed yet: a constant "taut", so no sign
                // change is ever seen for them.
                for r in k.runs.iter().filter(|r| r.is_dynamic()) {
                    let (ev0, cap) = (usize_lit(r.event), usize_lit(r.count));
                    let n = run_count(r.count, r.deployed);
                    code.extend(quote!(for k in #n..#cap { g[#ev0 + k] = 1.0; }));
                }
            }
        }
        code
    };
    // event → element: contiguous blocks as match arms.
    let event_arms = {
        let mut blocks: Vec<(usize, usize, usize)> = Vec::new(); // (event0, element0, count)
        for (ev, &el) in ir.event_elements.iter().enumerate() {
            match blocks.last_mut() {
                Some(b) if b.0 + b.2 == ev && b.1 + b.2 == el => b.2 += 1,
                _ => blocks.push((ev, el, 1)),
            }
        }
        blocks
            .iter()
            .map(|&(k0, e0, n)| {
                let (lo, hi) = (usize_lit(k0), usize_lit(k0 + n - 1));
                let e0 = usize_lit(e0);
                if n == 1 {
                    quote!(#lo => #e0,)
                } else if k0 == 0 {
                    quote!(#lo..=#hi => k + #e0,)
                } else {
                    quote!(#lo..=#hi => k - #lo + #e0,)
                }
            })
            .collect::<Vec<_>>()
    };

    let dim_n = ir.dimensions;
    let pt_positions = for_points(ir, true, |k| {
        (0..dim_n)
            .map(|i| {
                let dl = usize_lit(dim_n);
                let ix = index(quote!(#dl * p), i);
                (k.position[i], store(move |e| quote!(out[#ix] = #e;)))
            })
            .collect()
    });
    let pt_velocities = for_points(ir, true, |k| {
        (0..dim_n)
            .map(|i| {
                let dl = usize_lit(dim_n);
                let ix = index(quote!(#dl * p), i);
                (k.velocity[i], store(move |e| quote!(out[#ix] = #e;)))
            })
            .collect()
    });

    let exit = crate::emit_deploy::exit_code(ir);
    let (ex_forces, ex_jac, ex_energy, ex_states, ex_events, ex_methods) = (
        &exit.forces,
        &exit.jacobian,
        &exit.energy,
        &exit.states,
        &exit.events,
        &exit.methods,
    );
    let nd = deployed_nodes(ir);
    let [kd, ed, gd, xd] = &energy_decls;
    quote! {
        /// Kernels of the model, generated by tros-codegen.
        pub struct Kernels;

        #[allow(unused_variables, clippy::all, clippy::pedantic)]
        impl ::tros_runtime::Model for Kernels {
            fn name(&self) -> &str { #name }
            fn spec_hash(&self) -> &str { #hash }
            fn dimensions(&self) -> usize { #dim }
            fn n_dof(&self) -> usize { #n_dof }
            fn n_points(&self) -> usize { #n_points }
            fn n_elements(&self) -> usize { #n_elements }
            fn n_events(&self) -> usize { #n_events }
            fn forces(&self, q: &[f64], f: &mut [f64]) {
                #nd
                #fill
                #pt_loads
                #el_forces
                #ex_forces
                #pt_forces
            }
            fn accelerations(&self, q: &[f64], v: &[f64], acc: &mut [f64]) {
                #nd
                <Self as ::tros_runtime::Model>::forces(self, q, acc);
                #pt_acc
            }
            fn jacobian(&self, q: &[f64], jac: &mut ::tros_runtime::Triplets) {
                #nd
                #el_jac
                #ex_jac
                #pt_jac
            }
            fn mass_matrix(&self, q: &[f64], m: &mut ::tros_runtime::Triplets) {
                #nd
                #pt_mass
            }
            fn energy(&self, q: &[f64], v: &[f64]) -> ::tros_runtime::Energy {
                #nd
                #kd #ed #gd #xd
                #el_energy
                #ex_energy
                #pt_energy
                ::tros_runtime::Energy { kinetic, elastic, gravity, external }
            }
            fn element_states(&self, q: &[f64], out: &mut [::tros_runtime::ElementState]) {
                #nd
                #el_states
                #ex_states
            }
            fn events(&self, q: &[f64], g: &mut [f64]) {
                #nd
                #el_events
                #ex_events
            }
            fn event_element(&self, k: usize) -> usize {
                match k {
                    #(#event_arms)*
                    _ => panic!("event {} out of range (the model has {} events)", k, #n_events),
                }
            }
            fn positions(&self, q: &[f64], out: &mut [f64]) {
                #nd
                #pt_positions
            }
            fn velocities(&self, q: &[f64], v: &[f64], out: &mut [f64]) {
                #nd
                #pt_velocities
            }
            #ex_methods
        }
    }
}

/// Pretty-printed items of [`emit_tokens`] (no header).
pub fn format_tokens(tokens: TokenStream) -> String {
    let file: syn::File = syn::parse2(tokens).expect("emitted tokens parse as a Rust file");
    prettyplease::unparse(&file)
}

/// The header line of a generated file.
pub fn header(source: &str, spec_hash: &str) -> String {
    format!(
        "// @generated by tros-codegen {} from {} (spec hash {}). Do not edit.\n",
        env!("CARGO_PKG_VERSION"),
        source,
        spec_hash
    )
}

/// Header plus formatted kernels of a lowered model.
pub fn emit_ir_file(ir: &ModelIr) -> String {
    let mut s = header(&ir.source, &ir.spec_hash);
    s.push_str(&format_tokens(emit_tokens(ir)));
    s
}
