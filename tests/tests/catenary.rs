//! Statics: the lumped static shape converges at second order to Irvine's
//! elastic catenary (docs/physics.md) as the tether is refined. The issue's
//! case: span 400 m, height 200 m, length 500 m, EA 7.51e12 N, 200 N/m →
//! H = 43,694.60 N, vertical end forces 22,365.59 N and 77,634.41 N.

mod common;
use common::*;
use tros_runtime::simulate::initial_state;
use tros_runtime::ElementState;

const SPAN: f64 = 400.0;
const HEIGHT: f64 = 200.0;
const LENGTH: f64 = 500.0;
const EA: f64 = 7.51e12;
const W: f64 = 200.0; // N per unstretched metre: mass 20 kg/m under g = 10 m/s²

/// End point of the elastic catenary for horizontal tension `h`, vertical
/// tension component `v0` at s = 0, and its shape at `s`.
fn catenary(h: f64, v0: f64, s: f64) -> (f64, f64) {
    let v = v0 + W * s;
    let x = h * s / EA + h / W * ((v / h).asinh() - (v0 / h).asinh());
    let y =
        (v0 * s + W * s * s / 2.0) / EA + ((h * h + v * v).sqrt() - (h * h + v0 * v0).sqrt()) / W;
    (x, y)
}

/// Solve the two end conditions for (H, V0) by Newton with a finite-difference Jacobian.
fn irvine() -> (f64, f64) {
    let (mut h, mut v0) = (4e4, -2e4);
    for _ in 0..50 {
        let r = |h: f64, v0: f64| {
            let (x, y) = catenary(h, v0, LENGTH);
            (x - SPAN, y - HEIGHT)
        };
        let (r1, r2) = r(h, v0);
        if r1.abs() + r2.abs() < 1e-11 {
            break;
        }
        let d = 1e-3;
        let (a1, a2) = r(h + d, v0);
        let (b1, b2) = r(h, v0 + d);
        let (j11, j21, j12, j22) = ((a1 - r1) / d, (a2 - r2) / d, (b1 - r1) / d, (b2 - r2) / d);
        let det = j11 * j22 - j12 * j21;
        h -= (r1 * j22 - r2 * j12) / det;
        v0 -= (j11 * r2 - j21 * r1) / det;
    }
    (h, v0)
}

struct Lumped {
    h: f64,
    v_lower: f64,
    v_upper: f64,
    shape_error: f64,
}

fn lumped(n: usize, h_exact: f64, v0_exact: f64) -> Lumped {
    let spec = format!(
        r#"
[model]
name = "irvine-{n}"
dimensions = 2
[gravity]
uniform = [0.0, -10.0]
[[anchor]]
name = "lower"
position = [0.0, 0.0]
[[anchor]]
name = "upper"
position = [{SPAN}, {HEIGHT}]
[[tether]]
name = "cable"
from = "lower"
to = "upper"
elements = {n}
rest_length = {LENGTH}
axial_stiffness = {EA}
mass_per_length = 20.0
[initial]
state = "static"
held = []
[solver]
t_end = 1.0
"#
    );
    let system = parse(&spec);
    let model = interpreted(&system);
    let (q, _, report) = initial_state(&system, model.as_ref()).unwrap();
    let report = report.expect("a static solve");
    let mut st = vec![ElementState::default(); n];
    model.element_states(&q, &mut st);
    let x = positions(&system, &q);
    let tether = &system.tethers[0];
    // Point sequence along the tether: from, interior 1..n-1, to.
    let mut seq = vec![tether.from];
    seq.extend(tether.interior.clone());
    seq.push(tether.to);
    let comp = |e: usize, k: usize| {
        let (a, b) = (&x[seq[e]], &x[seq[e + 1]]);
        st[e].tension * (b[k] - a[k]) / st[e].length
    };
    let half_weight = W * LENGTH / n as f64 / 2.0;
    let mut shape_error = 0.0f64;
    for (k, &p) in seq.iter().enumerate() {
        let (cx, cy) = catenary(h_exact, v0_exact, LENGTH * k as f64 / n as f64);
        shape_error = shape_error.max(((x[p][0] - cx).powi(2) + (x[p][1] - cy).powi(2)).sqrt());
    }
    eprintln!(
        "n = {n}: Newton {} iterations, residual {:.2e} N",
        report.iterations, report.residual
    );
    Lumped {
        h: comp(0, 0),
        // Support reactions: the end element's vertical force plus the weight lumped on the support.
        v_lower: -(comp(0, 1) - half_weight),
        v_upper: comp(n - 1, 1) + half_weight,
        shape_error,
    }
}

#[test]
fn irvine_closed_form_matches_the_issue() {
    let (h, v0) = irvine();
    assert!((h - 43_694.60).abs() < 0.01, "H = {h}");
    assert!((-v0 - 22_365.59).abs() < 0.01, "V0 = {v0}");
    assert!((v0 + W * LENGTH - 77_634.41).abs() < 0.01);
}

#[test]
fn lumped_statics_converge_to_the_elastic_catenary_at_second_order() {
    let (h, v0) = irvine();
    let ns = [10, 20, 40, 80];
    let res: Vec<Lumped> = ns.iter().map(|&n| lumped(n, h, v0)).collect();
    let errs = |f: &dyn Fn(&Lumped) -> f64| -> Vec<f64> { res.iter().map(f).collect() };
    let quantities: [(&str, Vec<f64>); 4] = [
        ("H", errs(&|l| (l.h - h).abs())),
        ("V lower", errs(&|l| (l.v_lower + v0).abs())),
        ("V upper", errs(&|l| (l.v_upper - (v0 + W * LENGTH)).abs())),
        ("shape", errs(&|l| l.shape_error)),
    ];
    for (what, e) in &quantities {
        eprintln!(
            "{what}: errors {:?}",
            e.iter().map(|x| format!("{x:.3e}")).collect::<Vec<_>>()
        );
        for w in e.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!(
                (1.8..2.3).contains(&order),
                "{what}: observed order {order:.3} ({e:?})"
            );
        }
    }
    // At 80 elements the lumped model is within 0.01 % of the continuum.
    assert!(quantities[0].1[3] < 1e-4 * h);
}
