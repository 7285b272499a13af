//! Evaluation form of a kernel's output vector: the factors its outputs share
//! are multiplied once.
//!
//! Differentiation leaves every component of an element's force as its own
//! product, e.g. `F_i = c_i · s · (d_i / L)` with `s = L − l`: one division
//! and two multiplications per component. [`factor_outputs`] writes each
//! output as a coefficient times a multiset of factors (the leaves of its
//! tree of products), takes the factors common to all outputs and the first
//! output's coefficient out once, `S = |c| · s · (1/L)`, and gives
//! `F_i = (c_i/|c|) · (S · d_i)`, where a ratio of `−1` is a negation of the
//! shared product (emitted as a subtraction) and a ratio of `1` is the
//! product itself. When nothing but constants is shared, an output that is
//! exactly `−1` times another becomes the negation of that one.
//!
//! The result is the same real-valued expression, reassociated (so rounded
//! differently); its products are built as they stand ([`Graph::mul_as_is`]),
//! because the simplifier would pull the coefficient back to the front.
//! It is an evaluation form for the emitter and the interpreter, which
//! read the same nodes and so agree bit for bit; it is never differentiated.

use crate::ir::{ExprId, Graph, Node};

/// `e = coefficient · Π factors`: the leaves of `e`'s tree of products
/// (through negations), sorted; constants multiply into the coefficient.
fn factors(g: &Graph, e: ExprId) -> (f64, Vec<ExprId>) {
    let mut c = 1.0;
    let mut leaves = Vec::new();
    let mut stack = vec![e];
    while let Some(x) = stack.pop() {
        match g.node(x) {
            Node::Const(b) => c *= f64::from_bits(b),
            Node::Neg(y) => {
                c = -c;
                stack.push(y);
            }
            Node::Mul(a, b) => stack.extend([a, b]),
            _ => leaves.push(x),
        }
    }
    leaves.sort();
    (c, leaves)
}

/// Multiset intersection of two sorted lists.
fn intersect(a: &[ExprId], b: &[ExprId]) -> Vec<ExprId> {
    let (mut i, mut j, mut out) = (0, 0, Vec::new());
    while i < a.len() && j < b.len() {
        match a[i].cmp(&b[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                out.push(a[i]);
                i += 1;
                j += 1;
            }
        }
    }
    out
}

/// Multiset difference `a − b` of two sorted lists (`b ⊆ a`).
fn remove(a: &[ExprId], b: &[ExprId]) -> Vec<ExprId> {
    let (mut j, mut out) = (0, Vec::new());
    for &x in a {
        if j < b.len() && b[j] == x {
            j += 1;
        } else {
            out.push(x);
        }
    }
    out
}

/// The evaluation form of `outputs` (same length; zeros stay zero), see the
/// module documentation. Outputs are returned unchanged when fewer than two
/// are non-zero.
pub fn factor_outputs(g: &mut Graph, outputs: &[ExprId]) -> Vec<ExprId> {
    let live: Vec<usize> = (0..outputs.len())
        .filter(|&i| outputs[i] != Graph::ZERO)
        .collect();
    let mut out = outputs.to_vec();
    if live.len() < 2 {
        return out;
    }
    let parts: Vec<(f64, Vec<ExprId>)> = live.iter().map(|&i| factors(g, outputs[i])).collect();
    if parts.iter().any(|(c, _)| !c.is_finite() || *c == 0.0) {
        return out;
    }
    let common = parts
        .iter()
        .skip(1)
        .fold(parts[0].1.clone(), |acc, p| intersect(&acc, &p.1));

    if common.is_empty() {
        // Only constants in common: share negations.
        for (n, &i) in live.iter().enumerate() {
            let (c, f) = &parts[n];
            if *c >= 0.0 || f.is_empty() {
                continue;
            }
            let twin = live
                .iter()
                .zip(&parts)
                .find(|(_, (d, h))| *d == -c && h == f)
                .map(|(&j, _)| j);
            if let Some(j) = twin {
                out[i] = g.neg_as_is(outputs[j]);
            }
        }
        return out;
    }

    // S = |c| · (numerator factors) · (reciprocals last, so `x · (1/y)` is a
    // division).
    let c0 = parts[0].0.abs();
    let (recips, nums): (Vec<ExprId>, Vec<ExprId>) = common
        .iter()
        .partition(|&&x| matches!(g.node(x), Node::Recip(_)));
    let mut core = Graph::ONE;
    for x in nums.into_iter().chain(recips) {
        core = g.mul(core, x);
    }
    let k = g.constant(c0);
    let shared = g.mul(k, core);
    for (n, &i) in live.iter().enumerate() {
        let (c, f) = &parts[n];
        let mut rest = Graph::ONE;
        for x in remove(f, &common) {
            rest = g.mul(rest, x);
        }
        let m = if rest == Graph::ONE {
            shared
        } else {
            g.mul_as_is(shared, rest)
        };
        let ratio = c / c0;
        out[i] = if ratio == 1.0 {
            m
        } else if ratio == -1.0 {
            g.neg_as_is(m)
        } else {
            let r = g.constant(ratio);
            g.mul_as_is(r, m)
        };
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ir::Op;

    #[test]
    fn shares_the_common_scalar_and_negations() {
        let mut g = Graph::new();
        let (x, y, s, l) = (g.symbol("x"), g.symbol("y"), g.symbol("s"), g.symbol("l"));
        let k = g.constant(3.0);
        let mk = g.constant(-3.0);
        let fx = {
            let d = g.div(x, l);
            let p = g.mul(s, d);
            g.mul(k, p)
        };
        let fy = {
            let d = g.div(y, l);
            let p = g.mul(s, d);
            g.mul(mk, p)
        };
        let out = factor_outputs(&mut g, &[fx, Graph::ZERO, fy]);
        assert_eq!(out[1], Graph::ZERO);
        let Node::Neg(m) = g.node(out[2]) else {
            panic!("the second output is a negation")
        };
        let inputs = |xv: f64, yv: f64| vec![xv, yv, 2.0, 4.0];
        let v = g.eval(&[out[0], m, fx, fy], &inputs(1.5, 2.5));
        assert!((v[0] - v[2]).abs() < 1e-15 && (-v[1] - v[3]).abs() < 1e-15);
        // One division in the whole form.
        let divs = g
            .reachable(&out)
            .iter()
            .filter(|&&e| matches!(g.op(e), Op::Div(..) | Op::Recip(_)))
            .count();
        assert_eq!(divs, 1);
    }

    #[test]
    fn constant_only_sharing_negates_twins() {
        let mut g = Graph::new();
        let (x, y) = (g.symbol("x"), g.symbol("y"));
        let sum = g.add(x, y);
        let k = g.constant(2.0);
        let a = g.mul(k, sum);
        let b = g.neg(a);
        let c = g.mul(k, x);
        let out = factor_outputs(&mut g, &[a, b, c]);
        assert_eq!(out[0], a);
        assert_eq!(g.node(out[1]), Node::Neg(a));
        assert_eq!(out[2], c);
    }
}
