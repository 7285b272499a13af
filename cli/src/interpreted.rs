//! The IR interpreter of `tros-codegen` behind the runtime's [`Model`] trait:
//! any spec runs without a rebuild, and tests use it as the reference
//! semantics of the generated kernels.

use tros_codegen::{BodyInterpreter, Interpreter};
use tros_runtime::{BodyState, ElementState, Energy, ExitState, Model, Momentum, Triplets};
use tros_spec::System;

/// A model evaluated by interpreting its symbolic kernels.
pub struct InterpretedModel {
    name: String,
    spec_hash: String,
    dimensions: usize,
    n_points: usize,
    n_elements: usize,
    interp: Kernels,
}

/// The interpreter of a point system or of a system with a body.
enum Kernels {
    Points(Box<Interpreter>),
    Body(Box<BodyInterpreter>),
}

/// `self.interp.<method>(args)` on whichever interpreter it is.
macro_rules! both {
    ($s:expr, $m:ident($($a:expr),*)) => {
        match &$s.interp {
            Kernels::Points(k) => k.$m($($a),*),
            Kernels::Body(k) => k.$m($($a),*),
        }
    };
}

impl InterpretedModel {
    pub fn new(system: &System) -> Self {
        Self {
            name: system.name.clone(),
            spec_hash: system.spec_hash.clone(),
            dimensions: system.dimensions,
            n_points: system.points.len(),
            n_elements: system.elements.len(),
            interp: {
                let ir = tros_codegen::compile(system);
                if ir.body.is_some() {
                    Kernels::Body(Box::new(BodyInterpreter::from_ir(&ir)))
                } else {
                    Kernels::Points(Box::new(Interpreter::from_ir(&ir)))
                }
            },
        }
    }
}

impl Model for InterpretedModel {
    fn name(&self) -> &str {
        &self.name
    }
    fn spec_hash(&self) -> &str {
        &self.spec_hash
    }
    fn dimensions(&self) -> usize {
        self.dimensions
    }
    fn n_dof(&self) -> usize {
        both!(self, n_dof())
    }
    fn n_points(&self) -> usize {
        self.n_points
    }
    fn n_elements(&self) -> usize {
        self.n_elements
    }
    fn n_events(&self) -> usize {
        both!(self, n_events())
    }
    fn forces(&self, q: &[f64], f: &mut [f64]) {
        both!(self, forces(q, f))
    }
    fn accelerations(&self, q: &[f64], v: &[f64], a: &mut [f64]) {
        both!(self, accelerations(q, v, a))
    }
    fn jacobian(&self, q: &[f64], jac: &mut Triplets) {
        for (r, c, x) in both!(self, jacobian(q)) {
            jac.push(r, c, x);
        }
    }
    fn mass_matrix(&self, q: &[f64], m: &mut Triplets) {
        for (r, c, x) in both!(self, mass_matrix(q)) {
            m.push(r, c, x);
        }
    }
    fn energy(&self, q: &[f64], v: &[f64]) -> Energy {
        let [kinetic, elastic, gravity, external] = both!(self, energy(q, v));
        Energy {
            kinetic,
            elastic,
            gravity,
            external,
        }
    }
    fn element_states(&self, q: &[f64], out: &mut [ElementState]) {
        for (o, [tension, length, strain]) in out.iter_mut().zip(both!(self, element_states(q))) {
            *o = ElementState {
                tension,
                length,
                strain,
            };
        }
    }
    fn events(&self, q: &[f64], g: &mut [f64]) {
        both!(self, events(q, g))
    }
    fn event_element(&self, k: usize) -> usize {
        both!(self, event_element(k))
    }
    fn positions(&self, q: &[f64], out: &mut [f64]) {
        both!(self, positions(q, out))
    }
    fn velocities(&self, q: &[f64], v: &[f64], out: &mut [f64]) {
        both!(self, velocities(q, v, out))
    }
    fn n_coords(&self) -> usize {
        match &self.interp {
            Kernels::Points(k) => k.n_coords(),
            Kernels::Body(k) => k.n_coords(),
        }
    }
    fn coordinate_rates(&self, q: &[f64], v: &[f64], qdot: &mut [f64]) {
        match &self.interp {
            // l₁ and W_dep of a deployer (after v's length) move by the
            // deployer law, which the runtime applies.
            Kernels::Points(_) => {
                let n = v.len();
                qdot[..n].copy_from_slice(v);
                qdot[n..].fill(0.0);
            }
            Kernels::Body(k) => k.coordinate_rates(q, v, qdot),
        }
    }
    fn exit_state(&self, q: &[f64]) -> Option<ExitState> {
        let x = match &self.interp {
            Kernels::Points(k) => k.exit_state(q),
            Kernels::Body(k) => k.exit_state(q),
        };
        x.map(|(x, node)| ExitState {
            tension: x[0],
            length: x[1],
            strain: x[2],
            rest_length: q[q.len() - 2],
            energy_rate: x[3],
            node,
        })
    }
    fn momentum(&self, q: &[f64], v: &[f64]) -> Option<Momentum> {
        match &self.interp {
            Kernels::Points(_) => None,
            Kernels::Body(k) => {
                let h = k.momentum(q, v);
                Some(Momentum {
                    linear: [h[0], h[1], h[2]],
                    angular: [h[3], h[4], h[5]],
                })
            }
        }
    }
    fn singularity(&self, q: &[f64]) -> Option<String> {
        match &self.interp {
            Kernels::Points(_) => None,
            Kernels::Body(k) => k.singularity(q),
        }
    }
    fn body_state(&self, q: &[f64], v: &[f64]) -> Option<BodyState> {
        match &self.interp {
            Kernels::Points(_) => None,
            Kernels::Body(k) => {
                let s = k.body_state(q, v);
                Some(BodyState {
                    position: [s[0], s[1], s[2]],
                    velocity: [s[3], s[4], s[5]],
                    rotation: s[6..15].try_into().expect("9"),
                    angular_velocity: [s[15], s[16], s[17]],
                })
            }
        }
    }
}
