//! The IR interpreter of `tros-codegen` behind the runtime's [`Model`] trait:
//! any spec runs without a rebuild, and tests use it as the reference
//! semantics of the generated kernels.

use tros_codegen::Interpreter;
use tros_runtime::{ElementState, Energy, Model, Triplets};
use tros_spec::System;

/// A model evaluated by interpreting its symbolic kernels.
pub struct InterpretedModel {
    name: String,
    spec_hash: String,
    dimensions: usize,
    n_points: usize,
    n_elements: usize,
    interp: Interpreter,
}

impl InterpretedModel {
    pub fn new(system: &System) -> Self {
        Self {
            name: system.name.clone(),
            spec_hash: system.spec_hash.clone(),
            dimensions: system.dimensions,
            n_points: system.points.len(),
            n_elements: system.elements.len(),
            interp: Interpreter::new(system),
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
        self.interp.n_dof()
    }
    fn n_points(&self) -> usize {
        self.n_points
    }
    fn n_elements(&self) -> usize {
        self.n_elements
    }
    fn n_events(&self) -> usize {
        self.interp.n_events()
    }
    fn forces(&self, q: &[f64], f: &mut [f64]) {
        self.interp.forces(q, f)
    }
    fn accelerations(&self, q: &[f64], v: &[f64], a: &mut [f64]) {
        self.interp.accelerations(q, v, a)
    }
    fn jacobian(&self, q: &[f64], jac: &mut Triplets) {
        for (r, c, x) in self.interp.jacobian(q) {
            jac.push(r, c, x);
        }
    }
    fn mass_matrix(&self, q: &[f64], m: &mut Triplets) {
        for (r, c, x) in self.interp.mass_matrix(q) {
            m.push(r, c, x);
        }
    }
    fn energy(&self, q: &[f64], v: &[f64]) -> Energy {
        let [kinetic, elastic, gravity, external] = self.interp.energy(q, v);
        Energy {
            kinetic,
            elastic,
            gravity,
            external,
        }
    }
    fn element_states(&self, q: &[f64], out: &mut [ElementState]) {
        for (o, [tension, length, strain]) in out.iter_mut().zip(self.interp.element_states(q)) {
            *o = ElementState {
                tension,
                length,
                strain,
            };
        }
    }
    fn events(&self, q: &[f64], g: &mut [f64]) {
        self.interp.events(q, g)
    }
    fn event_element(&self, k: usize) -> usize {
        self.interp.event_element(k)
    }
    fn positions(&self, q: &[f64], out: &mut [f64]) {
        self.interp.positions(q, out)
    }
    fn velocities(&self, q: &[f64], v: &[f64], out: &mut [f64]) {
        self.interp.velocities(q, v, out)
    }
}
