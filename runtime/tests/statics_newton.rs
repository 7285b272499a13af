//! Newton statics against closed forms and independent computations.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

#[path = "simulate_support/mod.rs"]
mod support;

use support::{straight_tether, SpringNet};
use tros_runtime::statics::{
    default_tol_force, free_dofs, sag_guess, solve, StaticError, StaticOptions,
};
use tros_runtime::Model;

const G: f64 = 9.81;

/// A vertical chain of `n` masses `m` on springs of rest length `l` and
/// stiffness `EF/l`, hanging from a pin at the origin. Spring `j` (counted
/// from the pin) carries the weight of the `n − j + 1` masses below it, so
/// node `j` hangs at `y_j = −Σ_{i≤j} l (1 + (n − i + 1) m g / EF)`.
#[test]
fn hanging_chain_matches_closed_form() {
    let (n, m, l, ea) = (20usize, 0.5, 0.5, 1e4);
    let mut net = SpringNet::new([0.0, -G]);
    let pin = net.add_point("pin", 0.0, Some([0.0, 0.0]));
    let mut prev = pin;
    let mut q0 = Vec::new();
    for j in 1..=n {
        let p = net.add_point(&format!("n{j}"), m, None);
        net.add_spring(prev, p, l, ea);
        prev = p;
        // Start away from the answer: stretched 20 %, zig-zagging sideways
        // by 10 % of an element.
        let side = if j % 2 == 0 { 0.1 * l } else { -0.1 * l };
        q0.extend_from_slice(&[side, -1.2 * l * j as f64]);
    }
    let free = vec![true; net.n_dof];
    let opts = StaticOptions {
        tol_force: 1e-9,
        ..StaticOptions::default()
    };
    let sol = solve(&net, &q0, &free, &opts).expect("converges");
    eprintln!(
        "hanging chain: {} iterations, residual {:.2e} N",
        sol.iterations, sol.residual
    );
    assert!(sol.residual <= 1e-9);
    // The residual claim is true: recompute it independently.
    let mut f = vec![0.0; net.n_dof];
    net.forces(&sol.q, &mut f);
    assert!(f.iter().all(|x| x.abs() <= 1e-9));
    let mut y = 0.0;
    for j in 1..=n {
        y -= l * (1.0 + (n - j + 1) as f64 * m * G / ea);
        let (qx, qy) = (sol.q[2 * (j - 1)], sol.q[2 * (j - 1) + 1]);
        assert!(qx.abs() < 1e-10, "node {j}: x = {qx:e}");
        assert!((qy - y).abs() < 1e-10, "node {j}: y = {qy}, expected {y}");
    }
}

/// A free node touched by no spring and no load: its coordinates are not
/// restrained, and the error says which.
#[test]
fn unrestrained_node_is_a_singular_jacobian() {
    let mut net = SpringNet::new([0.0, 0.0]);
    let pin = net.add_point("pin", 0.0, Some([0.0, 0.0]));
    let a = net.add_point("a", 1.0, None);
    let _loose = net.add_point("loose", 1.0, None);
    net.add_spring(pin, a, 1.0, 100.0);
    net.external.push((a, [10.0, 1.0]));
    let q0 = [1.5, 0.0, 5.0, 5.0];
    let free = vec![true; 4];
    match solve(&net, &q0, &free, &StaticOptions::default()) {
        Err(StaticError::SingularJacobian { iteration, dof }) => {
            assert_eq!(iteration, 1);
            assert!(dof == 2 || dof == 3, "dof {dof}");
            let msg = StaticError::SingularJacobian { iteration, dof }.to_string();
            assert!(
                msg.contains("singular") && msg.contains(&dof.to_string()),
                "{msg}"
            );
        }
        other => panic!("expected a singular Jacobian, got {other:?}"),
    }
}

/// Independent solution of the sagging tether by shooting: with both ends
/// held and uniform node weights `w`, the element tension vectors are
/// `T_j = (H, V + j w)` (node equilibrium), element `j` has length
/// `l (1 + |T_j|/EF)` along `T_j`; `(H, V)` are found so the chain ends at
/// the far end. Returns the node positions.
fn shoot(
    a: [f64; 2],
    b: [f64; 2],
    n: usize,
    l: f64,
    ea: f64,
    w: f64,
    guess: [f64; 2],
) -> Vec<[f64; 2]> {
    let end = |h: f64, v: f64| {
        let mut p = a;
        let mut nodes = vec![a];
        for j in 0..n {
            let t = [h, v + j as f64 * w];
            let tn = (t[0] * t[0] + t[1] * t[1]).sqrt();
            let len = l * (1.0 + tn / ea);
            p = [p[0] + len * t[0] / tn, p[1] + len * t[1] / tn];
            nodes.push(p);
        }
        nodes
    };
    let (mut h, mut v) = (guess[0], guess[1]);
    for _ in 0..100 {
        let e = *end(h, v).last().unwrap();
        let r = [e[0] - b[0], e[1] - b[1]];
        if r[0].abs().max(r[1].abs()) < 1e-13 {
            break;
        }
        let dh = 1e-6 * h.abs().max(1.0);
        let e_h = *end(h + dh, v).last().unwrap();
        let e_v = *end(h, v + dh).last().unwrap();
        let j = [
            [(e_h[0] - e[0]) / dh, (e_v[0] - e[0]) / dh],
            [(e_h[1] - e[1]) / dh, (e_v[1] - e[1]) / dh],
        ];
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        h -= (j[1][1] * r[0] - j[0][1] * r[1]) / det;
        v -= (-j[1][0] * r[0] + j[0][0] * r[1]) / det;
    }
    end(h, v)
}

/// The towing example's static sag: 6 m of polyethylene over a 5.10 m
/// chord, 17 elements, both ends held. From `sag_guess` Newton converges
/// (the guess is the chain's own equilibrium, so in one or two iterations),
/// and the shape agrees with an independent shooting solution.
#[test]
fn towing_sag_from_sag_guess_matches_shooting() {
    let (n, rest, ea) = (17usize, 6.0, 900e6 * 5e-4);
    let node_mass = 940.0 * 5e-4 * rest / n as f64;
    let (a, b) = ([0.0, 1.0], [5.0, 0.0]);
    let (net, mut q, tether) = straight_tether(
        a,
        b,
        false,
        false,
        1000.0,
        n,
        rest,
        ea,
        node_mass,
        [0.0, -9.8],
    );
    let system = net.system(&q, &vec![0.0; q.len()], &[tether]);
    sag_guess(&system, &mut q);
    // The guess: every interior node below the chord, polyline length the
    // rest length stretched by a small estimated strain (elements start in
    // tension).
    let mut length = 0.0;
    let mut prev = a;
    let mut order: Vec<[f64; 2]> = (0..n - 1).map(|k| [q[4 + 2 * k], q[5 + 2 * k]]).collect();
    order.push(b);
    for p in &order {
        length += ((p[0] - prev[0]).powi(2) + (p[1] - prev[1]).powi(2)).sqrt();
        prev = *p;
    }
    eprintln!("sag guess polyline length {length:.6} m (rest {rest} m)");
    assert!(length > rest && length < 1.0001 * rest, "length {length}");
    for p in &order[..n - 1] {
        let chord_y = a[1] + (p[0] - a[0]) / (b[0] - a[0]) * (b[1] - a[1]);
        assert!(p[1] < chord_y, "node {p:?} not below the chord");
    }
    let held = [0usize, 1];
    let free = free_dofs(&system, &held);
    assert_eq!(free.iter().filter(|f| !**f).count(), 4);
    let opts = StaticOptions::for_system(&system);
    let sol = solve(&net, &q, &free, &opts).expect("converges from the sag guess");
    assert!(sol.iterations <= 2, "{} iterations", sol.iterations);
    eprintln!(
        "towing sag: {} iterations, residual {:.2e} N (tol {:.2e} N)",
        sol.iterations, sol.residual, sol.tol_force
    );
    assert!(sol.residual <= opts.tol_force);
    assert_eq!(&sol.q[..4], &[a[0], a[1], b[0], b[1]], "held ends moved");
    // Shooting, started 20 % off the Newton answer's end tension.
    let t0 = [sol.q[4] - a[0], sol.q[5] - a[1]];
    let mut states = vec![Default::default(); n];
    net.element_states(&sol.q, &mut states);
    let n0 = states[0].tension;
    let len0 = (t0[0] * t0[0] + t0[1] * t0[1]).sqrt();
    let guess = [1.2 * n0 * t0[0] / len0, 0.8 * n0 * t0[1] / len0];
    let nodes = shoot(a, b, n, rest / n as f64, ea, node_mass * 9.8, guess);
    for k in 1..n {
        let p = [sol.q[4 + 2 * (k - 1)], sol.q[5 + 2 * (k - 1)]];
        let d = ((p[0] - nodes[k][0]).powi(2) + (p[1] - nodes[k][1]).powi(2)).sqrt();
        assert!(d < 1e-9, "node {k}: {p:?} vs shooting {:?}", nodes[k]);
    }
    // Every element in tension (the sag took up the slack).
    assert!(states.iter().all(|s| s.tension > 0.0));
}

/// The default residual tolerance of the towing example is reachable and
/// scaled to its loads.
#[test]
fn default_tolerance_is_scaled_to_the_loads() {
    let (net, q, tether) = straight_tether(
        [0.0, 1.0],
        [5.0, 0.0],
        false,
        false,
        8000.0,
        17,
        6.0,
        4.5e5,
        0.17,
        [0.0, -9.8],
    );
    let system = net.system(&q, &vec![0.0; q.len()], &[tether]);
    let tol = default_tol_force(&system);
    assert!((tol - 1e-9 * 8000.0 * 9.8).abs() < 1e-15, "tol {tol}");
}

/// Iteration budget exhausted (one iteration from the straight, compressed
/// line): a clear NotConverged with the residual.
#[test]
fn not_converged_is_reported() {
    let (net, q, tether) = straight_tether(
        [0.0, 1.0],
        [5.0, 0.0],
        false,
        false,
        1.0,
        17,
        6.0,
        4.5e5,
        0.17,
        [0.0, -9.8],
    );
    let system = net.system(&q, &vec![0.0; q.len()], &[tether]);
    let free = free_dofs(&system, &[0, 1]);
    let opts = StaticOptions {
        max_iterations: 1,
        ..StaticOptions::for_system(&system)
    };
    match solve(&net, &q, &free, &opts) {
        Err(
            e @ StaticError::NotConverged {
                iterations: 1,
                residual,
                ..
            },
        ) => {
            assert!(residual > opts.tol_force);
            assert!(e.to_string().contains("not found"), "{e}");
        }
        other => panic!("expected NotConverged, got {other:?}"),
    }
}

/// A 10,000-element tether (20,000 unknowns) sagging between held ends
/// solves quickly: RCM gives a band of a few dofs, banded LU is O(n).
#[test]
fn ten_thousand_elements_solve_fast() {
    let n = 10_000;
    let (net, mut q, tether) = straight_tether(
        [0.0, 0.0],
        [100.0, 0.0],
        true,
        true,
        1.0,
        n,
        101.0,
        1e5,
        0.01,
        [0.0, -9.8],
    );
    let system = net.system(&q, &vec![0.0; q.len()], &[tether]);
    sag_guess(&system, &mut q);
    let free = vec![true; q.len()];
    let start = std::time::Instant::now();
    let sol = solve(&net, &q, &free, &StaticOptions::for_system(&system)).expect("converges");
    let secs = start.elapsed().as_secs_f64();
    eprintln!(
        "10,000 elements: {} iterations, residual {:.2e} N, {secs:.2} s",
        sol.iterations, sol.residual
    );
    assert!(secs < 20.0, "took {secs} s");
    // Symmetric problem: the middle node is the lowest and on the axis.
    let mid = n / 2 - 1;
    assert!((sol.q[2 * mid] - 50.0).abs() < 1e-6);
    assert!(sol.q.chunks(2).all(|p| p[1] >= sol.q[2 * mid + 1] - 1e-12));
}

/// A near-inextensible cable (Irvine's case: span 400 m, height 200 m,
/// length 500 m, EF = 7.51e12 N, 200 N/m): the sag guess starts Newton at
/// the chain's equilibrium, so it converges at once even though the axial
/// stiffness is 1e11 N/m per element. The horizontal tension agrees with
/// the continuous elastic catenary (H = 43,694.60 N) to the lumping error,
/// which is O(1/n²): well under 0.5 % at 40 elements.
#[test]
fn stiff_catenary_converges_from_the_sag_guess() {
    let n = 40;
    let (net, mut q, tether) = straight_tether(
        [0.0, 0.0],
        [400.0, 200.0],
        true,
        true,
        0.0,
        n,
        500.0,
        7.51e12,
        20.0 * 500.0 / n as f64,
        [0.0, -10.0],
    );
    let system = net.system(&q, &vec![0.0; q.len()], &[tether]);
    sag_guess(&system, &mut q);
    let free = vec![true; q.len()];
    let sol = solve(&net, &q, &free, &StaticOptions::for_system(&system)).expect("converges");
    eprintln!(
        "stiff catenary: {} iterations, residual {:.2e} N (tol {:.2e} N)",
        sol.iterations, sol.residual, sol.tol_force
    );
    assert!(sol.iterations <= 3);
    let mut states = vec![Default::default(); n];
    net.element_states(&sol.q, &mut states);
    let h = states[0].tension * sol.q[0] / states[0].length;
    eprintln!("H = {h:.2} N (continuum 43694.60 N)");
    assert!((h - 43_694.60).abs() < 5e-3 * 43_694.60, "H = {h}");
}

/// Without gravity the sag goes on a parabola (an arbitrary side) whose
/// polyline is the rest length (no weight: no stretch), nodes symmetric.
#[test]
fn parabola_without_gravity() {
    let n = 8;
    let (net, mut q, tether) = straight_tether(
        [0.0, 0.0],
        [4.0, 0.0],
        true,
        true,
        0.0,
        n,
        5.0,
        1e4,
        0.1,
        [0.0, 0.0],
    );
    let system = net.system(&q, &vec![0.0; q.len()], &[tether]);
    sag_guess(&system, &mut q);
    let mut pts = vec![[0.0, 0.0]];
    pts.extend(q.chunks(2).map(|c| [c[0], c[1]]));
    pts.push([4.0, 0.0]);
    let length: f64 = pts
        .windows(2)
        .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
        .sum();
    assert!((length - 5.0).abs() < 1e-9, "length {length}");
    // Parabola through the ends: y = c x (4 − x) for every node.
    let c = pts[1][1] / (pts[1][0] * (4.0 - pts[1][0]));
    for p in &pts[1..n] {
        assert!((p[1] - c * p[0] * (4.0 - p[0])).abs() < 1e-9, "{p:?}");
    }
    for k in 1..n {
        let (p, m) = (pts[k], pts[n - k]);
        assert!((p[0] - (4.0 - m[0])).abs() < 1e-9 && (p[1] - m[1]).abs() < 1e-9);
    }
}
