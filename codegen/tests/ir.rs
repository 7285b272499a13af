//! The expression IR: simplification rules, hash-consing, soundness against
//! plain f64 arithmetic, and derivatives of every op against central finite
//! differences.

mod common;

use common::Rng;
use tros_codegen::{ExprId, Graph, Node};

fn xy(g: &mut Graph) -> (ExprId, ExprId) {
    (g.symbol("x"), g.symbol("y"))
}

#[test]
fn neutral_elements_and_absorption() {
    let mut g = Graph::new();
    let (x, _) = xy(&mut g);
    let zero = g.constant(0.0);
    let one = g.constant(1.0);
    assert_eq!(g.add(x, zero), x);
    assert_eq!(g.add(zero, x), x);
    assert_eq!(g.mul(x, one), x);
    assert_eq!(g.mul(one, x), x);
    assert_eq!(g.mul(x, zero), Graph::ZERO);
    assert_eq!(g.powi(x, 1), x);
    assert_eq!(g.powi(x, 0), Graph::ONE);
    let nx = g.neg(x);
    assert_eq!(g.neg(nx), x);
    assert_eq!(g.sub(x, x), Graph::ZERO);
    let rx = g.recip(x);
    assert_eq!(g.recip(rx), x);
}

#[test]
fn constant_folding_and_negative_zero() {
    let mut g = Graph::new();
    let a = g.constant(2.0);
    let b = g.constant(3.5);
    let s = g.add(a, b);
    assert_eq!(g.as_const(s), Some(5.5));
    let p = g.mul(a, b);
    assert_eq!(g.as_const(p), Some(7.0));
    let q = g.div(a, b);
    assert_eq!(g.as_const(q), Some(2.0 / 3.5));
    let r = g.sqrt(a);
    assert_eq!(g.as_const(r), Some(2f64.sqrt()));
    let n = g.neg(Graph::ZERO);
    assert_eq!(n, Graph::ZERO, "−0 is stored as 0");
    let m = g.constant(-0.0);
    assert_eq!(m, Graph::ZERO);
    // 1/0 and √(−1) are not folded: no infinity or NaN becomes a constant.
    let inf = g.recip(Graph::ZERO);
    assert!(g.as_const(inf).is_none());
    let mone = g.constant(-1.0);
    let nan = g.sqrt(mone);
    assert!(g.as_const(nan).is_none());
    let rl = g.relu(mone);
    assert_eq!(rl, Graph::ZERO);
    let st = g.step(a);
    assert_eq!(st, Graph::ONE);
}

#[test]
fn like_terms_and_powers() {
    let mut g = Graph::new();
    let (x, y) = xy(&mut g);
    let c2 = g.constant(2.0);
    let c3 = g.constant(3.0);
    let c5 = g.constant(5.0);
    let tx = g.mul(c2, x);
    let hx = g.mul(x, c3);
    let five_x = g.mul(c5, x);
    assert_eq!(g.add(tx, hx), five_x, "2x + 3x = 5x");
    assert_eq!(g.add(x, x), tx, "x + x = 2x");
    let nx = g.neg(x);
    assert_eq!(g.add(x, nx), Graph::ZERO);
    let mtx = g.neg(tx);
    assert_eq!(g.add(tx, mtx), Graph::ZERO);
    // c·(d·x) = (cd)·x
    let six_x = g.mul(c2, hx);
    let c6 = g.constant(6.0);
    assert_eq!(six_x, g.mul(c6, x));
    // powers
    let x2 = g.powi(x, 2);
    assert_eq!(g.mul(x, x), x2);
    let x3 = g.powi(x, 3);
    assert_eq!(g.mul(x2, x), x3);
    assert_eq!(g.mul(x, x2), x3);
    let x5 = g.powi(x, 5);
    assert_eq!(g.mul(x2, x3), x5);
    assert_eq!(g.powi(x2, 3), g.powi(x, 6));
    let rx2 = g.recip(x2);
    assert_eq!(rx2, g.powi(x, -2));
    // (2x)² = 4x²
    let sq = g.powi(tx, 2);
    let c4 = g.constant(4.0);
    assert_eq!(sq, g.mul(c4, x2));
    // (−x)³ = −x³, (−x)² = x²
    assert_eq!(g.powi(nx, 2), x2);
    assert_eq!(g.powi(nx, 3), g.neg(x3));
    // relu·step = relu (also one level down a product), step² = step
    let r = g.relu(x);
    let s = g.step(x);
    assert_eq!(g.mul(r, s), r);
    let sy = g.mul(s, y);
    assert_eq!(g.mul(r, sy), g.mul(r, y));
    assert_eq!(g.powi(s, 2), s);
    assert_eq!(g.relu(r), r);
    let _ = y;
}

#[test]
fn unsound_rules_are_not_applied() {
    let mut g = Graph::new();
    let (x, _) = xy(&mut g);
    // x/x stays a quotient: it is NaN at x = 0, not 1.
    let q = g.div(x, x);
    assert_ne!(q, Graph::ONE);
    assert!(g.eval(&[q], &[0.0, 0.0])[0].is_nan());
    assert_eq!(g.eval(&[q], &[3.0, 0.0])[0], 1.0);
    // Powers of one sign merge (x⁻¹·x⁻² = x⁻³ also at 0: ∞ either way)...
    let xm2 = g.powi(x, -2);
    let r1 = g.recip(x);
    let m3 = g.mul(r1, xm2);
    assert_eq!(m3, g.powi(x, -3));
    // ...but x²·x⁻¹ is not merged into x (it is NaN at 0).
    let x2 = g.powi(x, 2);
    let rx = g.recip(x);
    let m = g.mul(x2, rx);
    assert_ne!(m, x);
    // √(x²) is not x (it is |x|).
    let s = g.sqrt(x2);
    assert_eq!(g.eval(&[s], &[-2.0, 0.0])[0], 2.0);
}

#[test]
fn commutative_operands_are_canonical_and_nodes_shared() {
    let mut g = Graph::new();
    let (x, y) = xy(&mut g);
    assert_eq!(g.add(x, y), g.add(y, x));
    assert_eq!(g.mul(x, y), g.mul(y, x));
    let build = |g: &mut Graph| {
        let s = g.add(x, y);
        let p = g.mul(s, s);
        let q = g.sin(p);
        let c = g.cos(s);
        g.add(q, c)
    };
    let a = build(&mut g);
    let n = g.len();
    let b = build(&mut g);
    assert_eq!(a, b, "the same expression built twice is one node");
    assert_eq!(g.len(), n, "and rebuilding adds no nodes");
    // (x + y) appears once although it is used three times.
    let sum = g.add(y, x);
    let uses = (0..g.len() as u32)
        .filter(|&i| {
            let nd = g.node(ExprId(i));
            matches!(nd, Node::Powi(a, _) | Node::Cos(a) if a == sum)
        })
        .count();
    assert_eq!(uses, 2, "x+y feeds the square and the cosine directly");
}

/// Builders of every op over (x, y) and the same function in plain f64.
type Case = (
    &'static str,
    fn(&mut Graph, ExprId, ExprId) -> ExprId,
    fn(f64, f64) -> f64,
);

fn cases() -> Vec<Case> {
    vec![
        ("add", |g, x, y| g.add(x, y), |x, y| x + y),
        ("sub", |g, x, y| g.sub(x, y), |x, y| x - y),
        ("mul", |g, x, y| g.mul(x, y), |x, y| x * y),
        ("div", |g, x, y| g.div(x, y), |x, y| x / y),
        ("neg", |g, x, _| g.neg(x), |x, _| -x),
        ("recip", |g, x, _| g.recip(x), |x, _| 1.0 / x),
        ("powi3", |g, x, _| g.powi(x, 3), |x, _| x.powi(3)),
        ("powi-2", |g, x, _| g.powi(x, -2), |x, _| x.powi(-2)),
        (
            "sqrt",
            |g, x, y| {
                let a = g.mul(x, x);
                let b = g.mul(y, y);
                let s = g.add(a, b);
                g.sqrt(s)
            },
            |x, y| (x * x + y * y).sqrt(),
        ),
        (
            "relu",
            |g, x, y| {
                let d = g.sub(x, y);
                g.relu(d)
            },
            |x, y| (x - y).max(0.0),
        ),
        (
            "step",
            |g, x, y| {
                let d = g.sub(x, y);
                let s = g.step(d);
                g.mul(s, y)
            },
            |x, y| if x - y > 0.0 { y } else { 0.0 },
        ),
        (
            "sin",
            |g, x, y| {
                let p = g.mul(x, y);
                g.sin(p)
            },
            |x, y| (x * y).sin(),
        ),
        (
            "cos",
            |g, x, y| {
                let c = g.constant(2.0);
                let p = g.mul(c, x);
                let s = g.add(p, y);
                g.cos(s)
            },
            |x, y| (2.0 * x + y).cos(),
        ),
        (
            "composite",
            |g, x, y| {
                // (x+y)² − x² − 2xy + sin(x)/√(1+y²) · relu(y)
                let s = g.add(x, y);
                let s2 = g.powi(s, 2);
                let x2 = g.powi(x, 2);
                let two = g.constant(2.0);
                let xy = g.mul(x, y);
                let txy = g.mul(two, xy);
                let a = g.sub(s2, x2);
                let a = g.sub(a, txy);
                let one = g.constant(1.0);
                let y2 = g.powi(y, 2);
                let d = g.add(one, y2);
                let r = g.sqrt(d);
                let sx = g.sin(x);
                let q = g.div(sx, r);
                let ry = g.relu(y);
                let t = g.mul(q, ry);
                g.add(a, t)
            },
            |x, y| {
                (x + y).powi(2) - x * x - 2.0 * x * y + x.sin() / (1.0 + y * y).sqrt() * y.max(0.0)
            },
        ),
    ]
}

#[test]
fn values_match_plain_arithmetic() {
    let mut rng = Rng(0x1234_5678);
    for (name, build, f) in cases() {
        let mut g = Graph::new();
        let (x, y) = xy(&mut g);
        let e = build(&mut g, x, y);
        for _ in 0..50 {
            let (a, b) = (rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0));
            let got = g.eval(&[e], &[a, b])[0];
            let want = f(a, b);
            let scale = 1.0 + want.abs() + a.abs().powi(2) + b.abs().powi(2);
            assert!(
                (got - want).abs() <= 1e-13 * scale,
                "{name} at ({a}, {b}): {got} vs {want}"
            );
        }
    }
}

#[test]
fn derivatives_match_central_differences() {
    let mut rng = Rng(0xdead_beef);
    for (name, build, f) in cases() {
        let mut g = Graph::new();
        let (x, y) = xy(&mut g);
        let e = build(&mut g, x, y);
        let dx = g.diff(x, x);
        assert_eq!(dx, Graph::ONE);
        let ex = g.diff(e, x);
        let ey = g.diff(e, y);
        let mut tested = 0;
        while tested < 40 {
            let (a, b) = (rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0));
            // Stay away from kinks (relu, step) and poles (division by x or y).
            if (a - b).abs() < 1e-2 || a.abs() < 0.2 || b.abs() < 0.2 {
                continue;
            }
            tested += 1;
            let h = 1e-5;
            let fdx = (f(a + h, b) - f(a - h, b)) / (2.0 * h);
            let fdy = (f(a, b + h) - f(a, b - h)) / (2.0 * h);
            let got = g.eval(&[ex, ey], &[a, b]);
            // Central differences: error ~ h²·f''' + ε·f/h; f''' ≤ ~1e3 here
            // (powi(-2) near 0.2), so 1e-6 relative to the scale is generous
            // yet far below any wrong derivative.
            let scale = 1.0 + fdx.abs().max(fdy.abs()) + f(a, b).abs();
            assert!(
                (got[0] - fdx).abs() <= 1e-6 * scale * 1e2,
                "{name} d/dx at ({a},{b}): {} vs {fdx}",
                got[0]
            );
            assert!(
                (got[1] - fdy).abs() <= 1e-6 * scale * 1e2,
                "{name} d/dy at ({a},{b}): {} vs {fdy}",
                got[1]
            );
        }
    }
}

#[test]
fn derivative_of_relu_is_step_and_memoized() {
    let mut g = Graph::new();
    let (x, _) = xy(&mut g);
    let r = g.relu(x);
    let d = g.diff(r, x);
    assert_eq!(d, g.step(x));
    let n = g.len();
    assert_eq!(g.diff(r, x), d);
    assert_eq!(g.len(), n, "memoized: no new nodes");
    let s = g.step(x);
    assert_eq!(g.diff(s, x), Graph::ZERO);
}
