//! Generated kernels against the IR interpreter and against the paper's hand
//! formulas (eqs. 15, 25, 28, 29-31) at random states, and every generated
//! Jacobian against central finite differences of the generated forces.

mod common;
use common::*;
use tros_runtime::{ElementState, Triplets};

const STATES: usize = 25;

/// Largest |force| the hand formula gives: the scale for relative comparisons.
fn scale(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

#[test]
fn compiled_matches_interpreter_and_hand_formulas() {
    for spec in bundled_specs() {
        let system = tros_spec::load(&spec).unwrap();
        if !system.bodies.is_empty() || !system.deployers.is_empty() {
            // The hand oracle here is the paper's planar one; body systems
            // are checked against eqs. 17–19 in `spacecraft.rs` and bit for
            // bit against the interpreter in `generated/tests`, deploying
            // ones (their state holds n nodes, l₁ and W) in `deployment.rs`.
            continue;
        }
        let compiled = compiled(&system);
        let interp = interpreted(&system);
        let mut rng = Rng::new(7);
        let n = system.n_dof;
        for _ in 0..STATES {
            // Up to 5 % of an element: both stretched and compressed elements.
            let dx = 0.05 * system.elements[0].rest_length;
            let (q, v) = random_state(&system, &mut rng, dx, 1.0);

            let hand = hand_generalized_forces(&system, &q);
            let s = scale(&hand);
            let mut fc = vec![0.0; n];
            let mut fi = vec![0.0; n];
            compiled.forces(&q, &mut fc);
            interp.forces(&q, &mut fi);
            assert_close(
                &format!("{} forces: compiled vs hand", system.name),
                &fc,
                &hand,
                s,
                1e-12,
            );
            assert_close(
                &format!("{} forces: compiled vs interpreter", system.name),
                &fc,
                &fi,
                s,
                1e-12,
            );

            // Accelerations: the mass matrix is diagonal (m per coordinate).
            let mut ac = vec![0.0; n];
            compiled.accelerations(&q, &v, &mut ac);
            let mut mass = Triplets::new(n);
            compiled.mass_matrix(&q, &mut mass);
            let m = mass.to_dense();
            for i in 0..n {
                for (j, mij) in m[i].iter().enumerate() {
                    assert!(
                        i == j || *mij == 0.0,
                        "mass matrix not diagonal at ({i}, {j})"
                    );
                }
                let expect = hand[i] / m[i][i];
                assert!(
                    (ac[i] - expect).abs() <= 1e-12 * (s / m[i][i]).max(1.0),
                    "{} acceleration[{i}]: {} vs {}",
                    system.name,
                    ac[i],
                    expect
                );
            }

            let e = compiled.energy(&q, &v);
            let ei = interp.energy(&q, &v);
            let eh = hand_energy(&system, &q, &v);
            let got = [e.kinetic, e.elastic, e.gravity, e.external];
            let inter = [ei.kinetic, ei.elastic, ei.gravity, ei.external];
            let es = scale(&eh);
            assert_close(
                &format!("{} energy: compiled vs hand", system.name),
                &got,
                &eh,
                es,
                1e-12,
            );
            assert_close(
                &format!("{} energy: compiled vs interpreter", system.name),
                &got,
                &inter,
                es,
                1e-12,
            );

            let mut st = vec![ElementState::default(); system.elements.len()];
            compiled.element_states(&q, &mut st);
            let x = positions(&system, &q);
            for (el, s) in system.elements.iter().zip(&st) {
                let len = x[el.a]
                    .iter()
                    .zip(&x[el.b])
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>()
                    .sqrt();
                let n_hand = hand_tension(el.law, el.ea, el.rest_length, len);
                assert!((s.length - len).abs() <= 1e-13 * len, "{}: length", el.name);
                // N = EF (L − l)/l cancels in L − l: its round-off is a few ε·EF.
                assert!(
                    (s.tension - n_hand).abs() <= 1e-13 * el.ea,
                    "{}: tension {} vs {}",
                    el.name,
                    s.tension,
                    n_hand
                );
                assert!(
                    (s.strain - (len - el.rest_length) / el.rest_length).abs() <= 1e-12,
                    "{}: strain",
                    el.name
                );
            }

            let dim = system.dimensions;
            let mut pc = vec![0.0; dim * system.points.len()];
            compiled.positions(&q, &mut pc);
            let flat: Vec<f64> = x.concat();
            assert_close(
                &format!("{} positions", system.name),
                &pc,
                &flat,
                1.0,
                1e-15,
            );
        }
    }
}

#[test]
fn generated_jacobians_match_central_differences() {
    for spec in bundled_specs() {
        let system = tros_spec::load(&spec).unwrap();
        if !system.deployers.is_empty() {
            // `deployment.rs`: the exit element's energy rate against a
            // difference, compiled against interpreted at every node count.
            continue;
        }
        let model = compiled(&system);
        let n = system.n_dof;
        // With a body, `jacobian` is the node block at a fixed body state:
        // rows and columns of the nodes' coordinates (before the body's).
        let nb = system.bodies.first().map_or(n, |b| b.dof_offset);
        let mut rng = Rng::new(11);
        for _ in 0..3 {
            let dx = 0.05 * system.elements[0].rest_length;
            let q = if system.bodies.is_empty() {
                random_state(&system, &mut rng, dx, 0.0).0
            } else {
                let mut q = system.initial_state().0;
                for x in q.iter_mut().take(nb) {
                    *x += dx * rng.sym();
                }
                q
            };
            let mut jac = Triplets::new(n);
            model.jacobian(&q, &mut jac);
            let j = jac.to_dense();
            // Central differences: truncation O(h²·F'''), round-off O(ε·F/h);
            // h = 1e-6 m balances them for these stiffnesses (EF/l ≈ 1e5–1e6 N/m).
            let h = 1e-6;
            let mut fp = vec![0.0; n];
            let mut fm = vec![0.0; n];
            let mut jmax = 0.0f64;
            for row in &j {
                for v in row {
                    jmax = jmax.max(v.abs());
                }
            }
            for c in 0..nb {
                // Inertial coordinates of an orbit (~7e6 m) need a larger
                // step to stay above their rounding; the step actually taken
                // is `qp − qm`, exact.
                let hc = h * (1.0 + q[c].abs() / 1e3);
                let mut qp = q.clone();
                let mut qm = q.clone();
                qp[c] += hc;
                qm[c] -= hc;
                model.forces(&qp, &mut fp);
                model.forces(&qm, &mut fm);
                for r in 0..nb {
                    let fd = (fp[r] - fm[r]) / (qp[c] - qm[c]);
                    assert!(
                        (fd - j[r][c]).abs() <= 1e-6 * jmax,
                        "{}: dF[{r}]/dq[{c}] = {} but central difference gives {fd}",
                        system.name,
                        j[r][c]
                    );
                }
            }
        }
    }
}

/// Central gravity: a tether between two masses in orbit, interpreted
/// kernels against the hand formulas (`−μ m x/|x|³` at every mass).
#[test]
fn central_gravity_matches_hand_formulas() {
    let system = parse(
        r#"
[model]
name = "orbit-pair"
dimensions = 3
[gravity]
central = {}
[[node]]
name = "craft"
mass = 500.0
position = [6771100.0, 0.0, 0.0]
velocity = [0.0, 7672.0, 0.0]
[[node]]
name = "payload"
mass = 20.0
position = [6772100.0, 0.0, 0.0]
velocity = [0.0, 7673.0, 0.0]
[[tether]]
name = "line"
from = "craft"
to = "payload"
elements = 4
rest_length = 1000.0
axial_stiffness = 2.0e5
mass_per_length = 0.01
[solver]
t_end = 1.0
"#,
    );
    let model = interpreted(&system);
    let mut rng = Rng::new(5);
    for _ in 0..STATES {
        let (q, v) = random_state(&system, &mut rng, 10.0, 1.0);
        let hand = hand_generalized_forces(&system, &q);
        let mut f = vec![0.0; system.n_dof];
        model.forces(&q, &mut f);
        assert_close("central forces", &f, &hand, scale(&hand), 1e-12);
        let e = model.energy(&q, &v);
        let eh = hand_energy(&system, &q, &v);
        assert_close(
            "central energy",
            &[e.kinetic, e.elastic, e.gravity, e.external],
            &eh,
            scale(&eh),
            1e-12,
        );
    }
}
