//! Every bundled model's compiled kernels against the codegen interpreter
//! (the reference semantics) at random states. Both evaluate the same DAG in
//! the same order with the same f64 operations, so they must agree bit for
//! bit; any difference is an emission bug.

use std::path::Path;

use tros_codegen::{BodyInterpreter, Interpreter};
use tros_runtime::{ElementState, Triplets};

/// The interpreter's methods the kernels are compared with, for point
/// systems and systems with a body alike.
trait Reference {
    fn n_events(&self) -> usize;
    fn event_element(&self, k: usize) -> usize;
    fn forces(&self, q: &[f64], f: &mut [f64]);
    fn accelerations(&self, q: &[f64], v: &[f64], a: &mut [f64]);
    fn jacobian(&self, q: &[f64]) -> Vec<(usize, usize, f64)>;
    fn mass_matrix(&self, q: &[f64]) -> Vec<(usize, usize, f64)>;
    fn energy(&self, q: &[f64], v: &[f64]) -> [f64; 4];
    fn element_states(&self, q: &[f64]) -> Vec<[f64; 3]>;
    fn events(&self, q: &[f64], g: &mut [f64]);
    fn positions(&self, q: &[f64], out: &mut [f64]);
    fn velocities(&self, q: &[f64], v: &[f64], out: &mut [f64]);
    /// `q̇`, momentum, body state, where the system has a body.
    fn body_extras(&self, q: &[f64], v: &[f64]) -> Option<Vec<f64>>;
}

macro_rules! reference {
    ($t:ty, $extras:expr) => {
        impl Reference for $t {
            fn n_events(&self) -> usize {
                <$t>::n_events(self)
            }
            fn event_element(&self, k: usize) -> usize {
                <$t>::event_element(self, k)
            }
            fn forces(&self, q: &[f64], f: &mut [f64]) {
                <$t>::forces(self, q, f)
            }
            fn accelerations(&self, q: &[f64], v: &[f64], a: &mut [f64]) {
                <$t>::accelerations(self, q, v, a)
            }
            fn jacobian(&self, q: &[f64]) -> Vec<(usize, usize, f64)> {
                <$t>::jacobian(self, q)
            }
            fn mass_matrix(&self, q: &[f64]) -> Vec<(usize, usize, f64)> {
                <$t>::mass_matrix(self, q)
            }
            fn energy(&self, q: &[f64], v: &[f64]) -> [f64; 4] {
                <$t>::energy(self, q, v)
            }
            fn element_states(&self, q: &[f64]) -> Vec<[f64; 3]> {
                <$t>::element_states(self, q)
            }
            fn events(&self, q: &[f64], g: &mut [f64]) {
                <$t>::events(self, q, g)
            }
            fn positions(&self, q: &[f64], out: &mut [f64]) {
                <$t>::positions(self, q, out)
            }
            fn velocities(&self, q: &[f64], v: &[f64], out: &mut [f64]) {
                <$t>::velocities(self, q, v, out)
            }
            fn body_extras(&self, q: &[f64], v: &[f64]) -> Option<Vec<f64>> {
                let f: fn(&$t, &[f64], &[f64]) -> Option<Vec<f64>> = $extras;
                f(self, q, v)
            }
        }
    };
}

reference!(Interpreter, |_, _, _| None);
reference!(BodyInterpreter, |it, q, v| {
    let mut qdot = vec![0.0; it.n_coords()];
    it.coordinate_rates(q, v, &mut qdot);
    qdot.extend(it.momentum(q, v));
    qdot.extend(it.body_state(q, v));
    Some(qdot)
});

/// `q̇`, momentum and body state of compiled kernels, as `body_extras`.
fn compiled_extras(m: &dyn tros_runtime::Model, q: &[f64], v: &[f64]) -> Option<Vec<f64>> {
    let b = m.body_state(q, v)?;
    let mut qdot = vec![0.0; m.n_coords()];
    m.coordinate_rates(q, v, &mut qdot);
    let h = m.momentum(q, v)?;
    qdot.extend(h.linear.iter().chain(&h.angular));
    qdot.extend(
        b.position
            .iter()
            .chain(&b.velocity)
            .chain(&b.rotation)
            .chain(&b.angular_velocity),
    );
    Some(qdot)
}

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
        let ir = tros_codegen::compile(&sys);
        let it: Box<dyn Reference> = if ir.body.is_some() {
            Box::new(BodyInterpreter::from_ir(&ir))
        } else {
            Box::new(Interpreter::from_ir(&ir))
        };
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
            assert_eq!(q.len(), m.n_coords(), "{}: coordinates", entry.name);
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
            match (compiled_extras(m.as_ref(), &q, &v), it.body_extras(&q, &v)) {
                (Some(a), Some(b)) => same(&a, &b, "coordinate rates, momentum, body state", name),
                (None, None) => {}
                _ => panic!("{name}: only one side knows a body"),
            }
            assert!(m.singularity(&q).is_none(), "{name}: no gimbal lock here");
        }
    }
}
