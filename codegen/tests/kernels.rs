//! Lowered kernels, evaluated by the interpreter, against the paper's hand
//! formulas: nodal forces (eq. 15 plus gravity), total energy (eq. 28), the
//! tension-only law, line-constrained ends, and the Jacobian against central
//! differences of the forces.

#![allow(clippy::needless_range_loop)] // index loops mirror the formulas
mod common;

use common::*;
use tros_codegen::Interpreter;
use tros_spec::{Law, System};

fn sub(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x - y).collect()
}
fn norm(a: &[f64]) -> f64 {
    a.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Per element `(N, L)` by hand (eq. 13-14), with the law's cut-off.
fn hand_tensions(sys: &System, x: &[Vec<f64>]) -> Vec<(f64, f64)> {
    sys.elements
        .iter()
        .map(|e| {
            let len = norm(&sub(&x[e.b], &x[e.a]));
            let stretch = len - e.rest_length;
            let stretch = match e.law {
                Law::Bilateral => stretch,
                Law::TensionOnly => stretch.max(0.0),
            };
            (e.ea * stretch / e.rest_length, len)
        })
        .collect()
}

/// Physical force on every point: eq. 15 (each element pulls its ends
/// towards each other with N/L·(x_other − x_self)) plus m g plus P.
fn hand_point_forces(sys: &System, q: &[f64]) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let dim = sys.dimensions;
    let x = positions(sys, q);
    let nl = hand_tensions(sys, &x);
    let g = match &sys.gravity {
        tros_spec::Gravity::Uniform(g) => g.clone(),
        tros_spec::Gravity::None => vec![0.0; dim],
        // This oracle covers the uniform field; the workspace tests check
        // the central one (tests/tests/kernels.rs).
        tros_spec::Gravity::Central { .. } => panic!("uniform gravity only"),
    };
    let mut f: Vec<Vec<f64>> = sys
        .points
        .iter()
        .map(|p| g.iter().map(|gi| p.mass * gi).collect())
        .collect();
    // Magnitudes of the summed terms, for a cancellation-aware tolerance.
    let mut scale: Vec<Vec<f64>> = f
        .iter()
        .map(|v| v.iter().map(|c| c.abs()).collect())
        .collect();
    for (e, &(n, len)) in sys.elements.iter().zip(&nl) {
        for i in 0..dim {
            let t = n / len * (x[e.b][i] - x[e.a][i]);
            f[e.a][i] += t;
            f[e.b][i] -= t;
            scale[e.a][i] += t.abs();
            scale[e.b][i] += t.abs();
        }
    }
    for p in &sys.forces {
        for i in 0..dim {
            f[p.point][i] += p.force[i];
            scale[p.point][i] += p.force[i].abs();
        }
    }
    (f, scale)
}

#[test]
fn free_node_forces_are_eq_15_plus_weight() {
    let sys = falling(22, 5.0, Law::Bilateral);
    let it = Interpreter::new(&sys);
    assert_eq!(it.n_dof(), 2 * 22);
    let mut rng = Rng(7);
    for _ in 0..20 {
        let (q, _) = random_state(&sys, &mut rng, 0.3, 0.0);
        let mut f = vec![0.0; it.n_dof()];
        it.forces(&q, &mut f);
        let (hand, scale) = hand_point_forces(&sys, &q);
        for (pi, p) in sys.points.iter().enumerate().skip(1) {
            for i in 0..2 {
                assert_close(
                    f[p.dof_offset + i],
                    hand[pi][i],
                    scale[pi][i],
                    1e-12,
                    &format!("force on {}[{i}]", p.name),
                );
            }
        }
    }
}

#[test]
fn element_states_and_energy_are_eq_13_and_28() {
    let sys = falling(22, 120.0, Law::Bilateral);
    let it = Interpreter::new(&sys);
    let mut rng = Rng(11);
    for _ in 0..20 {
        let (q, v) = random_state(&sys, &mut rng, 0.3, 2.0);
        let x = positions(&sys, &q);
        let nl = hand_tensions(&sys, &x);
        let states = it.element_states(&q);
        for (k, (s, &(n, len))) in states.iter().zip(&nl).enumerate() {
            let l = sys.elements[k].rest_length;
            assert_close(
                s[0],
                n,
                n.abs() + sys.elements[k].ea * len / l,
                1e-12,
                "tension",
            );
            assert_close(s[1], len, len, 1e-12, "length");
            assert_close(s[2], (len - l) / l, len / l, 1e-12, "strain");
        }
        // Eq. 28 (with the corrected sign convention: g points down, so the
        // potential is + m g0 x2).
        let mut kinetic = 0.0;
        let mut elastic = 0.0;
        let mut gravity = 0.0;
        for p in sys.points.iter().skip(1) {
            let vel = &v[p.dof_offset..p.dof_offset + 2];
            kinetic += 0.5 * p.mass * (vel[0] * vel[0] + vel[1] * vel[1]);
            gravity += 9.8 * p.mass * q[p.dof_offset + 1];
        }
        for (e, &(n, _)) in sys.elements.iter().zip(&nl) {
            elastic += 0.5 * n * n * e.rest_length / e.ea;
        }
        let [k, el, gr, ex] = it.energy(&q, &v);
        assert_close(k, kinetic, kinetic, 1e-12, "kinetic");
        assert_close(el, elastic, elastic, 1e-12, "elastic");
        let gscale: f64 = sys
            .points
            .iter()
            .skip(1)
            .map(|p| 9.8 * p.mass * q[p.dof_offset + 1].abs())
            .sum();
        assert_close(gr, gravity, gscale, 1e-12, "gravity");
        assert_eq!(ex, 0.0);
        // Positions and velocities of all points, anchors included.
        let mut pos = vec![0.0; 2 * sys.points.len()];
        it.positions(&q, &mut pos);
        let mut vel = vec![1.0; 2 * sys.points.len()];
        it.velocities(&q, &v, &mut vel);
        for (pi, p) in sys.points.iter().enumerate() {
            assert_eq!(
                &pos[2 * pi..2 * pi + 2],
                &x[pi][..],
                "position of {}",
                p.name
            );
            if pi == 0 {
                assert_eq!(&vel[0..2], &[0.0, 0.0]);
            } else {
                assert_eq!(&vel[2 * pi..2 * pi + 2], &v[p.dof_offset..p.dof_offset + 2]);
            }
        }
    }
}

#[test]
fn slack_tension_only_elements_carry_nothing() {
    let sys = falling(10, 5.0, Law::TensionOnly);
    let it = Interpreter::new(&sys);
    assert_eq!(it.n_events(), 10);
    let mut rng = Rng(3);
    let mut slack_seen = 0;
    for _ in 0..20 {
        // Spread large enough that some elements are shorter than rest.
        let (q, _) = random_state(&sys, &mut rng, 0.8, 0.0);
        let x = positions(&sys, &q);
        let mut f = vec![0.0; it.n_dof()];
        it.forces(&q, &mut f);
        let (hand, scale) = hand_point_forces(&sys, &q);
        for (pi, p) in sys.points.iter().enumerate().skip(1) {
            for i in 0..2 {
                assert_close(
                    f[p.dof_offset + i],
                    hand[pi][i],
                    scale[pi][i],
                    1e-12,
                    "force",
                );
            }
        }
        let states = it.element_states(&q);
        let mut g = vec![0.0; it.n_events()];
        it.events(&q, &mut g);
        for (k, e) in sys.elements.iter().enumerate() {
            let len = norm(&sub(&x[e.b], &x[e.a]));
            assert_eq!(it.event_element(k), k);
            assert_close(g[k], len - e.rest_length, len, 1e-12, "event L − l");
            if len < e.rest_length {
                slack_seen += 1;
                assert_eq!(states[k][0], 0.0, "slack element {k} has no tension");
            }
        }
        // A node between two slack elements feels only its weight.
        for (pi, p) in sys.points.iter().enumerate().skip(2) {
            let (ea, eb) = (pi - 2, pi - 1); // interior node k has elements k-1, k
            if states[ea][0] == 0.0 && states[eb][0] == 0.0 {
                assert_eq!(f[p.dof_offset], 0.0);
                assert_close(
                    f[p.dof_offset + 1],
                    -9.8 * p.mass,
                    9.8 * p.mass,
                    1e-15,
                    "weight only",
                );
            }
        }
    }
    assert!(
        slack_seen > 10,
        "the test must see slack elements ({slack_seen})"
    );
}

#[test]
fn line_constrained_end_force_is_projected() {
    let sys = towing(17, Law::Bilateral);
    let it = Interpreter::new(&sys);
    assert_eq!(it.n_dof(), 2 + 2 * 16);
    let mut rng = Rng(5);
    for _ in 0..20 {
        let (q, v) = random_state(&sys, &mut rng, 0.05, 1.0);
        let mut f = vec![0.0; it.n_dof()];
        it.forces(&q, &mut f);
        let (hand, scale) = hand_point_forces(&sys, &q);
        // Generalized force of a sliding end = direction · (element + weight + P).
        for pi in [0, 1] {
            let p = &sys.points[pi];
            let tros_spec::PointKind::Line { direction, .. } = &p.kind else {
                panic!()
            };
            let want: f64 = direction.iter().zip(&hand[pi]).map(|(d, h)| d * h).sum();
            let sc: f64 = direction
                .iter()
                .zip(&scale[pi])
                .map(|(d, s)| d.abs() * s)
                .sum();
            assert_close(f[p.dof_offset], want, sc, 1e-12, &p.name);
        }
        // Accelerations: sliding ends a = F/m, nodes a = F/m per component.
        let mut a = vec![0.0; it.n_dof()];
        it.accelerations(&q, &v, &mut a);
        for p in &sys.points {
            for i in 0..p.kind.n_dof(2) {
                let k = p.dof_offset + i;
                assert_close(
                    a[k],
                    f[k] / p.mass,
                    (f[k] / p.mass).abs(),
                    1e-15,
                    "acceleration",
                );
            }
        }
        // External potential −P·x of the tug.
        let x = positions(&sys, &q);
        let [_, _, _, ext] = it.energy(&q, &v);
        assert_close(ext, 1e4 * x[0][0], 1e4 * x[0][0].abs(), 1e-15, "external");
    }
    // Mass matrix: diagonal, lumped masses.
    let (q, _) = sys.initial_state();
    let mut m = vec![0.0; it.n_dof()];
    for (r, c, val) in it.mass_matrix(&q) {
        assert_eq!(r, c);
        m[r] += val;
    }
    for p in &sys.points {
        for i in 0..p.kind.n_dof(2) {
            assert_eq!(m[p.dof_offset + i], p.mass);
        }
    }
}

/// Dense Jacobian from the interpreter's triplets.
fn dense(n: usize, t: &[(usize, usize, f64)]) -> Vec<Vec<f64>> {
    let mut m = vec![vec![0.0; n]; n];
    for &(r, c, v) in t {
        m[r][c] += v;
    }
    m
}

fn check_jacobian(sys: &System, spread: f64, seed: u64) {
    let it = Interpreter::new(sys);
    let n = it.n_dof();
    let mut rng = Rng(seed);
    let mut tested = 0;
    while tested < 5 {
        let (q, _) = random_state(sys, &mut rng, spread, 0.0);
        // Central differences across a tension-only kink are meaningless.
        let x = positions(sys, &q);
        if sys
            .elements
            .iter()
            .any(|e| (norm(&sub(&x[e.b], &x[e.a])) - e.rest_length).abs() < 1e-3)
        {
            continue;
        }
        tested += 1;
        let j = dense(n, &it.jacobian(&q));
        let jmax = j.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let h = 1e-6;
        for c in 0..n {
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[c] += h;
            qm[c] -= h;
            let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
            it.forces(&qp, &mut fp);
            it.forces(&qm, &mut fm);
            for r in 0..n {
                let fd = (fp[r] - fm[r]) / (2.0 * h);
                // Rounding ε·|F|/h ~ 1e-16·1e4/1e-6 = 1e-6 against entries
                // ~1e5-1e6: 1e-8 of the largest entry is a safe bound.
                assert!(
                    (j[r][c] - fd).abs() <= 1e-8 * jmax,
                    "J[{r}][{c}] = {} vs fd {fd} (max {jmax})",
                    j[r][c]
                );
            }
        }
        // Symmetric (Hessian of the potential).
        for r in 0..n {
            for c in 0..n {
                assert!((j[r][c] - j[c][r]).abs() <= 1e-12 * jmax);
            }
        }
    }
}

#[test]
fn jacobian_matches_finite_differences() {
    check_jacobian(&falling(8, 5.0, Law::Bilateral), 0.3, 1);
    check_jacobian(&falling(8, 5.0, Law::TensionOnly), 0.5, 2);
    check_jacobian(&towing(6, Law::Bilateral), 0.1, 3);
    check_jacobian(&mixed3d(), 0.4, 4);
}

#[test]
fn every_point_kind_in_3d() {
    let sys = mixed3d();
    let it = Interpreter::new(&sys);
    let mut rng = Rng(9);
    for _ in 0..10 {
        let (q, v) = random_state(&sys, &mut rng, 0.3, 1.0);
        let mut f = vec![0.0; it.n_dof()];
        it.forces(&q, &mut f);
        let (hand, scale) = hand_point_forces(&sys, &q);
        // Generalized force of every point = (∂x/∂q)ᵀ · physical force.
        for (pi, p) in sys.points.iter().enumerate() {
            let basis: Vec<Vec<f64>> = match &p.kind {
                tros_spec::PointKind::Fixed | tros_spec::PointKind::Attached { .. } => vec![],
                tros_spec::PointKind::Free => (0..3)
                    .map(|i| (0..3).map(|j| f64::from(u8::from(i == j))).collect())
                    .collect(),
                tros_spec::PointKind::Line { direction, .. } => vec![direction.clone()],
                tros_spec::PointKind::Plane { e1, e2, .. } => vec![e1.clone(), e2.clone()],
            };
            for (i, b) in basis.iter().enumerate() {
                let want: f64 = b.iter().zip(&hand[pi]).map(|(d, h)| d * h).sum();
                let sc: f64 = b.iter().zip(&scale[pi]).map(|(d, s)| d.abs() * s).sum();
                assert_close(
                    f[p.dof_offset + i],
                    want,
                    sc,
                    1e-12,
                    &format!("{}[{i}]", p.name),
                );
            }
        }
        // Kinetic energy from physical velocities.
        let mut vel = vec![0.0; 3 * sys.points.len()];
        it.velocities(&q, &v, &mut vel);
        let kinetic: f64 = sys
            .points
            .iter()
            .enumerate()
            .map(|(pi, p)| 0.5 * p.mass * norm(&vel[3 * pi..3 * pi + 3]).powi(2))
            .sum();
        let [k, _, _, ext] = it.energy(&q, &v);
        assert_close(k, kinetic, kinetic, 1e-12, "kinetic");
        let x = positions(&sys, &q);
        let want_ext = -(10.0 * x[3][0] - 20.0 * x[3][1] + 30.0 * x[3][2]);
        assert_close(ext, want_ext, 100.0 * norm(&x[3]), 1e-14, "external");
        // Finite-difference velocity check: x(q + v dt) − x(q − v dt).
        let dt = 1e-6;
        let qp: Vec<f64> = q.iter().zip(&v).map(|(a, b)| a + b * dt).collect();
        let qm: Vec<f64> = q.iter().zip(&v).map(|(a, b)| a - b * dt).collect();
        let (xp, xm) = (positions(&sys, &qp), positions(&sys, &qm));
        for pi in 0..sys.points.len() {
            for i in 0..3 {
                let fd = (xp[pi][i] - xm[pi][i]) / (2.0 * dt);
                assert!(
                    (vel[3 * pi + i] - fd).abs() < 1e-7,
                    "velocity of point {pi}"
                );
            }
        }
    }
    assert_eq!(it.n_events(), 4);
    for k in 0..4 {
        assert_eq!(sys.elements[it.event_element(k)].law, Law::TensionOnly);
    }
}

#[test]
fn long_tether_crosses_evaluation_blocks() {
    // 100 elements: the interior run spans several 32-lane blocks of the
    // interpreter, with a partial last block.
    let sys = falling(100, 5.0, Law::TensionOnly);
    let it = Interpreter::new(&sys);
    let mut rng = Rng(21);
    for _ in 0..5 {
        let (q, _) = random_state(&sys, &mut rng, 0.05, 0.0);
        let mut f = vec![0.0; it.n_dof()];
        it.forces(&q, &mut f);
        let (hand, scale) = hand_point_forces(&sys, &q);
        for (pi, p) in sys.points.iter().enumerate().skip(1) {
            for i in 0..2 {
                assert_close(
                    f[p.dof_offset + i],
                    hand[pi][i],
                    scale[pi][i],
                    1e-12,
                    &format!("force on {}", p.name),
                );
            }
        }
        let x = positions(&sys, &q);
        let states = it.element_states(&q);
        let mut g = vec![0.0; it.n_events()];
        it.events(&q, &mut g);
        for (k, e) in sys.elements.iter().enumerate() {
            let len = norm(&sub(&x[e.b], &x[e.a]));
            assert_close(states[k][1], len, len, 1e-14, "length");
            assert_close(g[k], len - e.rest_length, len, 1e-12, "event");
        }
        let mut pos = vec![0.0; 2 * sys.points.len()];
        it.positions(&q, &mut pos);
        for (pi, xp) in x.iter().enumerate() {
            assert_eq!(&pos[2 * pi..2 * pi + 2], &xp[..]);
        }
    }
}

#[test]
fn two_identical_tethers_share_kinds() {
    // Two tethers of one make from one anchor: their interiors are one kind
    // each for elements and nodes, laid out as several runs.
    let mut sys = falling(6, 5.0, Law::Bilateral);
    let dof = sys.n_dof;
    sys.points.push(tros_spec::Point {
        name: "second".into(),
        mass: 5.0,
        position: vec![0.0, -30.0],
        velocity: vec![0.0, 0.0],
        kind: tros_spec::PointKind::Free,
        dof_offset: dof,
        origin: tros_spec::PointOrigin::Node,
    });
    let second = sys.points.len() - 1;
    add_tether(
        &mut sys,
        "other",
        0,
        second,
        6,
        30.0,
        1.6e9 * 1.5e-4,
        1.1e3 * 1.5e-4,
        Law::Bilateral,
        dof + 2,
    );
    let ir = tros_codegen::compile(&sys);
    let free_free = ir
        .elements
        .iter()
        .filter(|k| k.n_a == 2 && k.n_b == 2)
        .count();
    assert_eq!(
        free_free, 1,
        "one kind for every free–free element of this make"
    );
    assert!(
        ir.elements.iter().any(|k| k.runs.len() > 1),
        "several runs of one kind"
    );
    let it = Interpreter::new(&sys);
    let mut rng = Rng(77);
    let (q, _) = random_state(&sys, &mut rng, 0.3, 0.0);
    let mut f = vec![0.0; it.n_dof()];
    it.forces(&q, &mut f);
    let (hand, scale) = hand_point_forces(&sys, &q);
    for (pi, p) in sys.points.iter().enumerate().skip(1) {
        for i in 0..2 {
            assert_close(
                f[p.dof_offset + i],
                hand[pi][i],
                scale[pi][i],
                1e-12,
                &p.name,
            );
        }
    }
}
