//! Every bundled model's compiled kernels against the codegen interpreter
//! (the reference semantics) at random states. Both evaluate the same DAG in
//! the same order with the same f64 operations, so they must agree bit for
//! bit; any difference is an emission bug.

use std::path::Path;

use tros_codegen::Interpreter;
use tros_runtime::{ElementState, Triplets};

struct Rng(u64);
impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

fn same(a: &[f64], b: &[f64], what: &str, model: &str) {
    assert_eq!(a.len(), b.len(), "{model}: {what} length");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            x.to_bits() == y.to_bits(),
            "{model}: {what}[{i}]: compiled {x} vs interpreted {y}"
        );
    }
}

#[test]
fn compiled_kernels_match_the_interpreter() {
    let models = tros_generated::models();
    assert!(!models.is_empty(), "bundled models are registered");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for entry in models {
        let sys = tros_spec::load(&root.join(entry.source)).expect("bundled spec loads");
        assert_eq!(
            sys.spec_hash, entry.spec_hash,
            "{}: registry hash is the spec's",
            entry.name
        );
        let it = Interpreter::new(&sys);
        let m = (entry.make)();
        let name = entry.name;
        assert_eq!(m.name(), sys.name);
        assert_eq!(m.spec_hash(), entry.spec_hash);
        assert_eq!(m.dimensions(), sys.dimensions);
        assert_eq!(m.n_dof(), sys.n_dof);
        assert_eq!(m.n_points(), sys.points.len());
        assert_eq!(m.n_elements(), sys.elements.len());
        assert_eq!(m.n_events(), it.n_events());
        for k in 0..m.n_events() {
            assert_eq!(m.event_element(k), it.event_element(k), "{name}: event {k}");
        }
        let n = sys.n_dof;
        let np = sys.points.len() * sys.dimensions;
        let (q0, _) = sys.initial_state();
        for _ in 0..10 {
            // Perturb the initial state, some elements slack, some stretched.
            let q: Vec<f64> = q0.iter().map(|x| x + rng.uniform(-0.2, 0.2)).collect();
            let v: Vec<f64> = (0..n).map(|_| rng.uniform(-3.0, 3.0)).collect();
            let (mut fa, mut fb) = (vec![0.0; n], vec![0.0; n]);
            m.forces(&q, &mut fa);
            it.forces(&q, &mut fb);
            same(&fa, &fb, "forces", name);
            m.accelerations(&q, &v, &mut fa);
            it.accelerations(&q, &v, &mut fb);
            same(&fa, &fb, "accelerations", name);
            let mut jac = Triplets::new(n);
            m.jacobian(&q, &mut jac);
            assert_eq!(jac.entries, it.jacobian(&q), "{name}: jacobian");
            let mut mm = Triplets::new(n);
            m.mass_matrix(&q, &mut mm);
            assert_eq!(mm.entries, it.mass_matrix(&q), "{name}: mass matrix");
            let e = m.energy(&q, &v);
            same(
                &[e.kinetic, e.elastic, e.gravity, e.external],
                &it.energy(&q, &v),
                "energy",
                name,
            );
            let mut st = vec![ElementState::default(); sys.elements.len()];
            m.element_states(&q, &mut st);
            let flat: Vec<f64> = st
                .iter()
                .flat_map(|s| [s.tension, s.length, s.strain])
                .collect();
            let want: Vec<f64> = it.element_states(&q).into_iter().flatten().collect();
            same(&flat, &want, "element states", name);
            let (mut ga, mut gb) = (vec![0.0; m.n_events()], vec![0.0; m.n_events()]);
            m.events(&q, &mut ga);
            it.events(&q, &mut gb);
            same(&ga, &gb, "events", name);
            let (mut pa, mut pb) = (vec![f64::NAN; np], vec![f64::NAN; np]);
            m.positions(&q, &mut pa);
            it.positions(&q, &mut pb);
            same(&pa, &pb, "positions", name);
            m.velocities(&q, &v, &mut pa);
            it.velocities(&q, &v, &mut pb);
            same(&pa, &pb, "velocities", name);
        }
    }
}
