//! `model!` on a 3D spec with every point kind: the expanded kernels agree
//! bit for bit with the codegen interpreter of the same spec.

use std::path::Path;

use tros_codegen::Interpreter;
use tros_runtime::{ElementState, Model, Triplets};

mod mixed {
    tros_macro::model!("tests/specs/mixed3d.toml");
}

#[test]
fn macro_kernels_match_the_interpreter() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/specs/mixed3d.toml");
    let sys = tros_spec::load(&path).expect("spec loads");
    let it = Interpreter::new(&sys);
    let m = mixed::Kernels;
    assert_eq!(m.name(), "mixed-3d");
    assert_eq!(m.spec_hash(), sys.spec_hash);
    assert_eq!(
        (m.dimensions(), m.n_dof(), m.n_points(), m.n_elements()),
        (3, sys.n_dof, sys.points.len(), sys.elements.len())
    );
    assert_eq!(m.n_events(), 4);
    let (q0, v0) = sys.initial_state();
    let n = sys.n_dof;
    let mut seed = 12345u64;
    let mut r = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for _ in 0..10 {
        let q: Vec<f64> = q0.iter().map(|x| x + 0.6 * r()).collect();
        let v: Vec<f64> = v0.iter().map(|x| x + 4.0 * r()).collect();
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        m.forces(&q, &mut a);
        it.forces(&q, &mut b);
        assert_eq!(a, b, "forces");
        m.accelerations(&q, &v, &mut a);
        it.accelerations(&q, &v, &mut b);
        assert_eq!(a, b, "accelerations");
        let mut j = Triplets::new(n);
        m.jacobian(&q, &mut j);
        assert_eq!(j.entries, it.jacobian(&q));
        let mut mm = Triplets::new(n);
        m.mass_matrix(&q, &mut mm);
        assert_eq!(mm.entries, it.mass_matrix(&q));
        let e = m.energy(&q, &v);
        assert_eq!(
            [e.kinetic, e.elastic, e.gravity, e.external],
            it.energy(&q, &v)
        );
        let mut st = vec![ElementState::default(); sys.elements.len()];
        m.element_states(&q, &mut st);
        let got: Vec<[f64; 3]> = st.iter().map(|s| [s.tension, s.length, s.strain]).collect();
        assert_eq!(got, it.element_states(&q));
        let (mut ga, mut gb) = (vec![0.0; 4], vec![0.0; 4]);
        m.events(&q, &mut ga);
        it.events(&q, &mut gb);
        assert_eq!(ga, gb);
        let np = 3 * sys.points.len();
        let (mut pa, mut pb) = (vec![f64::NAN; np], vec![f64::NAN; np]);
        m.positions(&q, &mut pa);
        it.positions(&q, &mut pb);
        assert_eq!(pa, pb, "positions");
        m.velocities(&q, &v, &mut pa);
        it.velocities(&q, &v, &mut pb);
        assert_eq!(pa, pb, "velocities");
    }
    for k in 0..4 {
        assert_eq!(m.event_element(k), it.event_element(k));
    }
}
