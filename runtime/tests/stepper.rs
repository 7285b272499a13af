//! The stepping solver alone: a state whose dimension changes between steps,
//! a checkpoint restored into a fresh stepper continuing bit for bit (events
//! included, every method), and the real step `solve_at` against the dense
//! output and the closed form.

use tros_runtime::integrate::{Method, OdeSystem, Options, StepResult, Stepper};

/// `y_i' = −λ_i y_i` with `λ_i = 1 + i`, as many components as `n`; one
/// event per component, `y_i − ½` (each crosses once).
struct Decay {
    n: usize,
}

impl OdeSystem for Decay {
    fn len(&self) -> usize {
        self.n
    }
    fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) {
        for (i, (d, y)) in dy.iter_mut().zip(y).enumerate() {
            *d = -(1.0 + i as f64) * y;
        }
    }
    fn n_events(&self) -> usize {
        self.n
    }
    fn events(&mut self, _t: f64, y: &[f64], g: &mut [f64]) {
        for (g, y) in g.iter_mut().zip(y) {
            *g = y - 0.5;
        }
    }
}

fn opts(method: Method) -> Options {
    Options {
        method,
        ..Options::with_tolerances(1e-12, 1e-10)
    }
}

fn run_to_end(s: &mut Stepper<Decay>) -> Vec<(f64, Vec<f64>, Option<usize>)> {
    let mut out = Vec::new();
    loop {
        match s.step() {
            StepResult::Accepted(info) => out.push((info.t, s.y().to_vec(), info.event)),
            StepResult::Completed => return out,
            StepResult::Diverged { divergence, .. } => panic!("{divergence}"),
        }
    }
}

#[test]
fn the_state_can_grow_and_shrink_between_steps() {
    for method in [Method::Rkf45, Method::Dopri5, Method::Dop853] {
        let mut s = Stepper::new(Decay { n: 2 }, 0.0, &[1.0, 1.0], 3.0, &opts(method)).unwrap();
        s.set_stop_time(1.0);
        while s.t() < 1.0 {
            assert!(matches!(s.step(), StepResult::Accepted(_)));
        }
        assert_eq!(s.t(), 1.0, "landed on the stop time");
        // A third component is born at t = 1 with value 2.
        let mut y = s.y().to_vec();
        y.push(2.0);
        s.system_mut().n = 3;
        s.set_state(1.0, &y).unwrap();
        assert!(
            s.interpolant().is_none(),
            "no dense output across a state change"
        );
        s.set_stop_time(2.0);
        while s.t() < 2.0 {
            assert!(matches!(s.step(), StepResult::Accepted(_)));
        }
        let exact = [(-2.0f64).exp(), (-4.0f64).exp(), 2.0 * (-3.0f64).exp()];
        for (i, (y, e)) in s.y().iter().zip(exact).enumerate() {
            // rtol 1e-10 per step over a few hundred steps (RKF45 propagates
            // its 4th-order solution): ~1e-8; a botched reset would be O(1)
            assert!(
                (y - e).abs() < 1e-8 * e,
                "{method:?} component {i}: {y} vs {e}"
            );
        }
        // The first component is absorbed at t = 2.
        let y = s.y()[1..].to_vec();
        s.system_mut().n = 2;
        s.set_state(2.0, &y).unwrap();
        let steps = run_to_end(&mut s);
        assert!(!steps.is_empty());
        // The survivors moved down one index: their rates are now 1 and 2.
        let exact = [
            (-4.0f64).exp() * (-1.0f64).exp(),
            2.0 * (-3.0f64).exp() * (-2.0f64).exp(),
        ];
        for (y, e) in s.y().iter().zip(exact) {
            assert!((y - e).abs() < 1e-7 * e, "{method:?}: {y} vs {e}");
        }
        // A state of the wrong size is refused.
        assert!(s.set_state(3.0, &[1.0]).is_err());
    }
}

#[test]
fn a_restored_checkpoint_continues_bit_for_bit() {
    for method in [Method::Rkf45, Method::Dopri5, Method::Dop853] {
        let y0 = [1.0, 1.0, 1.0];
        let mut a = Stepper::new(Decay { n: 3 }, 0.0, &y0, 4.0, &opts(method)).unwrap();
        let whole = run_to_end(&mut a);
        assert!(
            whole.iter().filter(|s| s.2.is_some()).count() >= 3,
            "events located"
        );

        let mut b = Stepper::new(Decay { n: 3 }, 0.0, &y0, 4.0, &opts(method)).unwrap();
        // Stop on the second event step, checkpoint, continue in a new stepper.
        let mut first = Vec::new();
        let mut events = 0;
        while events < 2 {
            let StepResult::Accepted(info) = b.step() else {
                panic!()
            };
            first.push((info.t, b.y().to_vec(), info.event));
            events += usize::from(info.event.is_some());
        }
        let state = b.checkpoint();
        let mut c = Stepper::restore(Decay { n: 3 }, state, &opts(method)).unwrap();
        first.extend(run_to_end(&mut c));
        assert_eq!(first.len(), whole.len(), "{method:?}");
        for (x, y) in first.iter().zip(&whole) {
            assert_eq!(x.0.to_bits(), y.0.to_bits(), "{method:?}: times differ");
            assert!(
                x.1.iter()
                    .zip(&y.1)
                    .all(|(p, q)| p.to_bits() == q.to_bits()),
                "{method:?}: states differ at t = {}",
                x.0
            );
            assert_eq!(x.2, y.2);
        }
        assert_eq!(a.stats(), c.stats(), "{method:?}: statistics");
    }
}

#[test]
fn solve_at_is_the_integrators_own_solution_inside_the_step() {
    for method in [Method::Rkf45, Method::Dopri5, Method::Dop853] {
        let o = Options {
            locate_events: false,
            ..opts(method)
        };
        let mut s = Stepper::new(Decay { n: 1 }, 0.0, &[1.0], 2.0, &o).unwrap();
        for _ in 0..5 {
            s.step();
        }
        let StepResult::Accepted(info) = s.step() else {
            panic!()
        };
        let tm = 0.5 * (info.t_start + info.t);
        let (mut real, mut dense) = ([0.0], [0.0]);
        assert!(s.solve_at(tm, &mut real));
        assert!(s.interpolate(tm, &mut dense));
        let exact = (-tm).exp();
        // the real step carries the global error of the 6 steps before it
        // (each ≤ rtol = 1e-10 relative) and its own; the interpolant's is
        // larger for RKF45's cubic Hermite
        assert!(
            (real[0] - exact).abs() < 1e-9 * exact,
            "{method:?}: {} vs {exact}",
            real[0]
        );
        assert!(
            (dense[0] - exact).abs() < 1e-7 * exact,
            "{method:?}: {} vs {exact}",
            dense[0]
        );
        // probing does not count as integration work and changes nothing
        let y = s.y().to_vec();
        assert!(s.probe_evaluations() > 0);
        let after = run_to_end(&mut s);
        let mut t = Stepper::new(Decay { n: 1 }, 0.0, &[1.0], 2.0, &o).unwrap();
        let mut plain = run_to_end(&mut t);
        let split = plain.iter().position(|p| p.1 == y).unwrap() + 1;
        let plain_after = plain.split_off(split);
        assert_eq!(
            after, plain_after,
            "{method:?}: the probe changed the steps"
        );
    }
}
