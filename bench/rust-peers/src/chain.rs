//! The idiomatic hand-written peer: a pinned chain of point masses joined by
//! bilateral elastic elements (`N = EF (L − l)/l`), written directly with
//! nalgebra points and vectors for the `differential-equations` crate.
//!
//! State `y = [p₁ … pₙ, v₁ … vₙ]` (2-D, `pₙ` the payload), a statically sized
//! `SVector<f64, S>` with `S = 4n` (no allocation anywhere in the RHS or the
//! solver's stage vectors). One pass over the elements: element `e` joins
//! `p_{e−1}` (the pin for `e = 0`) and `p_e`; its force `f_e = N_e (p_e −
//! p_{e−1})/L_e` pulls `p_{e−1}` forward and `p_e` back, so node `j` feels
//! `f_{j+1} − f_j` (with `f_n = 0`) plus gravity. One square root and one
//! division per element.

use differential_equations::control::ControlFlag;
use differential_equations::interpolate::Interpolation;
use differential_equations::prelude::{Solout, ODE};
use differential_equations::solution::Solution;
use nalgebra::{Point2, SVector, Vector2};
use std::cell::Cell;

/// The tether of falling-5kg (or any pinned chain like it).
#[derive(Debug, Clone)]
pub struct Chain {
    /// Free nodes (the payload is the last).
    pub nodes: usize,
    /// Element rest length `l` (m).
    pub rest: f64,
    /// Axial stiffness `EF` (N).
    pub ea: f64,
    /// Lumped mass of an interior node (kg).
    pub mass: f64,
    /// Lumped mass of the last node: the payload plus half an element (kg).
    pub end_mass: f64,
    pub gravity: Vector2<f64>,
    pub pin: Point2<f64>,
    /// RHS evaluations (a check on the solver's own count).
    pub calls: Cell<usize>,
}

impl Chain {
    /// falling-5kg: 22 elements over 30 m, EF = 1.6e9 Pa · 1.5e-4 m², tether
    /// mass 1100 kg/m³ · 1.5e-4 m² per metre, lumped as tros does (each
    /// element's mass split half and half onto its ends: 0.225 kg per
    /// interior node, 5 + 0.1125 kg on the payload).
    pub fn falling_5kg() -> Self {
        let elements = 22;
        let mass_per_length = 1100.0 * 1.5e-4;
        let rest = 30.0 / elements as f64;
        let element_mass = mass_per_length * 30.0 / elements as f64;
        Chain {
            nodes: elements,
            rest,
            ea: 1.6e9 * 1.5e-4,
            mass: element_mass,
            end_mass: 5.0 + element_mass / 2.0,
            gravity: Vector2::new(0.0, -9.8),
            pin: Point2::origin(),
            calls: Cell::new(0),
        }
    }

    /// At rest, straight along +x from the pin, unstretched.
    pub fn initial_state<const S: usize>(&self) -> SVector<f64, S> {
        assert_eq!(S, 4 * self.nodes, "state size must be 4 × nodes");
        let mut y = SVector::<f64, S>::zeros();
        for i in 0..self.nodes {
            let p = self.pin + Vector2::x() * (self.rest * (i + 1) as f64);
            y[2 * i] = p.x;
            y[2 * i + 1] = p.y;
        }
        y
    }

    #[inline]
    fn point(q: &[f64], i: usize) -> Point2<f64> {
        Point2::new(q[2 * i], q[2 * i + 1])
    }

    fn node_mass(&self, i: usize) -> f64 {
        if i + 1 == self.nodes {
            self.end_mass
        } else {
            self.mass
        }
    }

    /// Position of the last node (the payload).
    pub fn payload<const S: usize>(&self, y: &SVector<f64, S>) -> Point2<f64> {
        Self::point(y.as_slice(), self.nodes - 1)
    }

    /// Kinetic + elastic + gravitational energy (J).
    pub fn energy<const S: usize>(&self, y: &SVector<f64, S>) -> f64 {
        let (q, v) = y.as_slice().split_at(2 * self.nodes);
        let mut e = 0.0;
        let mut prev = self.pin;
        let k = self.ea / self.rest;
        for i in 0..self.nodes {
            let p = Self::point(q, i);
            let u = Self::point(v, i).coords;
            let m = self.node_mass(i);
            let stretch = (p - prev).norm() - self.rest;
            e += 0.5 * m * u.norm_squared() + 0.5 * k * stretch * stretch
                - m * self.gravity.dot(&p.coords);
            prev = p;
        }
        e
    }
}

impl<const S: usize> ODE<f64, SVector<f64, S>> for Chain {
    fn diff(&self, _t: f64, y: &SVector<f64, S>, dydt: &mut SVector<f64, S>) {
        self.calls.set(self.calls.get() + 1);
        let n = self.nodes;
        let (q, v) = y.as_slice().split_at(2 * n);
        let (dq, dv) = dydt.as_mut_slice().split_at_mut(2 * n);
        dq.copy_from_slice(v);
        let k = self.ea / self.rest;
        let inv_m = 1.0 / self.mass;
        let mut prev = self.pin;
        let mut f_prev = Vector2::zeros();
        for e in 0..n {
            let p = Self::point(q, e);
            let d = p - prev;
            let len = d.norm();
            let f = d * (k * (len - self.rest) / len);
            if e > 0 {
                let a = (f - f_prev) * inv_m + self.gravity;
                dv[2 * (e - 1)] = a.x;
                dv[2 * (e - 1) + 1] = a.y;
            }
            f_prev = f;
            prev = p;
        }
        let a = -f_prev / self.end_mass + self.gravity;
        dv[2 * (n - 1)] = a.x;
        dv[2 * (n - 1) + 1] = a.y;
    }
}

/// A `Solout` that audits the energy on every accepted step (as tros's run
/// driver does) and records the payload at the checkpoint times (the
/// solver's own state where a step ends on one, else its interpolant, as the
/// crate's `TEvalSolout` does). Stores nothing else.
pub struct Audit<'a> {
    pub chain: &'a Chain,
    pub e0: f64,
    pub max_drift: f64,
    pub checkpoints: Vec<f64>,
    next: usize,
    pub payload: Vec<(f64, [f64; 2])>,
    pub steps: usize,
}

impl<'a> Audit<'a> {
    pub fn new<const S: usize>(
        chain: &'a Chain,
        y0: &SVector<f64, S>,
        checkpoints: Vec<f64>,
    ) -> Self {
        Audit {
            chain,
            e0: chain.energy(y0),
            max_drift: 0.0,
            checkpoints,
            next: 0,
            payload: Vec::new(),
            steps: 0,
        }
    }
}

impl<const S: usize> Solout<f64, SVector<f64, S>> for Audit<'_> {
    fn solout<I>(
        &mut self,
        t_curr: f64,
        t_prev: f64,
        y_curr: &SVector<f64, S>,
        _y_prev: &SVector<f64, S>,
        interpolator: &mut I,
        _solution: &mut Solution<f64, SVector<f64, S>>,
    ) -> ControlFlag<f64, SVector<f64, S>>
    where
        I: Interpolation<f64, SVector<f64, S>> + ?Sized,
    {
        if t_curr > t_prev {
            self.steps += 1;
        }
        let drift = (self.chain.energy(y_curr) - self.e0).abs();
        self.max_drift = self.max_drift.max(drift);
        while self.next < self.checkpoints.len() {
            let tc = self.checkpoints[self.next];
            let inside =
                tc == t_curr || (tc > t_prev && tc < t_curr) || (tc == t_prev && self.next == 0);
            if !inside {
                break;
            }
            let p = if tc == t_curr {
                self.chain.payload(y_curr)
            } else {
                let y = interpolator.interpolate(tc).expect("interpolate");
                self.chain.payload(&y)
            };
            self.payload.push((tc, [p.x, p.y]));
            self.next += 1;
        }
        ControlFlag::Continue
    }
}
