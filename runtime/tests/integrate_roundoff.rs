//! DOP853 near round-off: a stiff spring chain far from the origin, where
//! rounding the stage inputs (half an ulp of 1e6 m ≈ 6e-11 m) perturbs the
//! spring forces by more than the velocity tolerance allows. The error
//! estimate is then noise, and the controller must not chase it.

use tros_runtime::integrate::{integrate, FnSystem, Method, NoObserver, Options, Solution};

const N: usize = 6;
const K: f64 = 1e4; // spring stiffness / mass (1/s²): ω up to 200 rad/s
const L: f64 = 10.0;

/// Free chain of `N` unit masses and springs of rest length `L`:
/// `y = [x, v]`.
fn chain() -> FnSystem<impl FnMut(f64, &[f64], &mut [f64])> {
    FnSystem::new(2 * N, |_t, y: &[f64], dy: &mut [f64]| {
        let (x, v) = y.split_at(N);
        let (dx, dv) = dy.split_at_mut(N);
        dx.copy_from_slice(v);
        dv.fill(0.0);
        for i in 0..N - 1 {
            let f = K * (x[i + 1] - x[i] - L);
            dv[i] += f;
            dv[i + 1] -= f;
        }
    })
}

/// The chain's first node at `x0`.
fn start(x0: f64) -> Vec<f64> {
    let mut y0 = vec![0.0; 2 * N];
    for (i, x) in y0[..N].iter_mut().enumerate() {
        // Stretched by 1 mm at the ends, at rest: oscillates about x0 + i L.
        *x = x0
            + i as f64 * L
            + if i == 0 {
                -1e-3
            } else if i == N - 1 {
                1e-3
            } else {
                0.0
            };
    }
    y0
}

fn run(x0: f64, method: Method) -> Solution {
    let (mut sys, y0) = (chain(), start(x0));
    let opts = Options {
        method,
        ..Options::with_tolerances(1e-12, 1e-11)
    };
    integrate(&mut sys, 0.0, &y0, 0.5, &[], &opts, &mut NoObserver).unwrap()
}

#[test]
fn dop853_does_not_chase_round_off_far_from_the_origin() {
    let near = run(0.0, Method::Dop853);
    let far = run(1e6, Method::Dop853);
    let rkf = run(1e6, Method::Rkf45);
    println!(
        "DOP853 accepted/rejected at x0 = 0: {}/{}, at x0 = 1e6: {}/{}; RKF45 at 1e6: {}/{}",
        near.stats.accepted_steps,
        near.stats.rejected_steps,
        far.stats.accepted_steps,
        far.stats.rejected_steps,
        rkf.stats.accepted_steps,
        rkf.stats.rejected_steps
    );
    // Without the round-off floor the far chain took 1.66 M steps (5,300×
    // the near one's, 47× RKF45's); with it 89 (RKF45, whose error estimate
    // weights are 37× smaller, still chases it: 35,642).
    assert!(
        far.stats.accepted_steps < 2 * near.stats.accepted_steps,
        "far {} against near {}",
        far.stats.accepted_steps,
        near.stats.accepted_steps
    );
    assert!(far.stats.accepted_steps < rkf.stats.accepted_steps);
    // The far chain's relative motion is as accurate as round-off allows:
    // compare the stretch of the first spring with the near chain's.
    let stretch = |s: &Solution, x0: f64| (s.y[1] - s.y[0] - L, s.y[0] - x0);
    let (sn, _) = stretch(&near, 0.0);
    let (sf, _) = stretch(&far, 1e6);
    assert!((sn - sf).abs() < 1e-7, "stretch {sn:e} against {sf:e}");
}
