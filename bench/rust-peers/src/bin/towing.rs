//! Part 2: the stiff towing case (1.8 s after the static sag), tros RKF45 and
//! DOP853 against diffsol's BDF and SDIRK (TR-BDF2, ESDIRK34) driven by the
//! same compiled kernels: `rhs` from `Model::accelerations`, and the Jacobian
//! action `J w = [w_v; M⁻¹ (∂F/∂q) w_q]` from the generated static Jacobian
//! `Model::jacobian` (triplets, cached per state so that diffsol's
//! column-by-column assembly computes it once per Jacobian).
//!
//! `cargo run --release --bin towing [-- --reps N]`
//!
//! Writes `bench/results/rust-towing.csv`.

use std::cell::{Cell, RefCell};

use diffsol::{NalgebraLU, NalgebraMat, OdeBuilder, OdeSolverMethod, OdeSolverStopReason, Vector};
use tros_runtime::{Model, Triplets};
use tros_rust_peers::*;
use tros_spec::Method;

type M = NalgebraMat<f64>;
type LS = NalgebraLU<f64>;

const CHECK_DT: f64 = 0.1;

struct Run {
    wall: f64,
    rhs: usize,
    jvp: usize,
    steps: usize,
    rejected: usize,
    extra: String,
    track: Vec<(f64, [f64; 2])>,
    drift: f64,
    rss: Option<u64>,
}

fn tros_once(
    system: &tros_spec::System,
    model: &dyn Model,
    method: Method,
    rtol: f64,
    atol: f64,
    cargo: usize,
) -> Run {
    let opts = options(system, method, rtol, atol);
    reset_peak_rss();
    let (wall, rec) = tros_run(system, model, &opts);
    Run {
        wall,
        rhs: rec.stats.rhs_evaluations,
        jvp: 0,
        steps: rec.stats.accepted_steps,
        rejected: rec.stats.rejected_steps,
        extra: String::new(),
        track: point_track(&rec, cargo)
            .into_iter()
            .filter(|(t, _)| *t > 0.0)
            .collect(),
        drift: rec.audit.max_abs_drift,
        rss: peak_rss_kb(),
    }
}

/// diffsol on `y = [q, v]` with method `method` ("bdf", "tr_bdf2", "esdirk34").
fn diffsol_once(
    system: &tros_spec::System,
    model: &dyn Model,
    q0: &[f64],
    method: &str,
    rtol: f64,
    atol: f64,
    cargo: usize,
) -> Result<Run, String> {
    let n = system.n_dof;
    // Diagonal mass matrix of the generated kernels (point masses).
    let mut mt = Triplets::new(n);
    model.mass_matrix(q0, &mut mt);
    let mut inv_m = vec![0.0; n];
    for &(r, c, v) in &mt.entries {
        assert_eq!(r, c, "point masses: diagonal mass matrix");
        inv_m[r] += v;
    }
    for x in &mut inv_m {
        *x = 1.0 / *x;
    }
    let rhs_calls = Cell::new(0usize);
    let jvp_calls = Cell::new(0usize);
    // (q the Jacobian was taken at, its triplets)
    let jac_cache: RefCell<(Vec<f64>, Triplets)> =
        RefCell::new((vec![f64::NAN; n], Triplets::new(n)));
    let y0: Vec<f64> = q0
        .iter()
        .copied()
        .chain(std::iter::repeat_n(0.0, n))
        .collect();

    let mut problem = OdeBuilder::<M>::new()
        .rtol(rtol)
        .atol([atol])
        .rhs_implicit(
            |x: &[f64], _p: &[f64], _t: f64, y: &mut [f64]| {
                rhs_calls.set(rhs_calls.get() + 1);
                let (q, v) = x.split_at(n);
                let (dq, dv) = y.split_at_mut(n);
                dq.copy_from_slice(v);
                model.accelerations(q, v, dv);
            },
            |x: &[f64], _p: &[f64], _t: f64, w: &[f64], y: &mut [f64]| {
                jvp_calls.set(jvp_calls.get() + 1);
                let q = &x[..n];
                let mut cache = jac_cache.borrow_mut();
                if cache.0.as_slice() != q {
                    cache.1.clear();
                    model.jacobian(q, &mut cache.1);
                    cache.0.copy_from_slice(q);
                }
                let (yq, yv) = y.split_at_mut(n);
                yq.copy_from_slice(&w[n..]);
                yv.fill(0.0);
                for &(r, c, k) in &cache.1.entries {
                    yv[r] += k * w[c];
                }
                for (a, im) in yv.iter_mut().zip(&inv_m) {
                    *a *= im;
                }
            },
        )
        .init(
            move |_p: &[f64], _t: f64, y: &mut [f64]| y.copy_from_slice(&y0),
            2 * n,
        )
        .build()
        .map_err(|e| e.to_string())?;
    problem.ode_options.max_number_timesteps = 50_000_000;

    let t_end = system.solver.t_end;
    let checks: Vec<f64> = (1..)
        .map(|k| k as f64 * CHECK_DT)
        .take_while(|t| *t <= t_end + 1e-12)
        .collect();
    let energy = |y: &[f64]| model.energy(&y[..n], &y[n..]).total();
    let e0 = energy(&problem_y0(q0, n));
    let mut drift = 0.0f64;
    let mut track = Vec::new();
    let mut ybuf = vec![0.0; 2 * n];
    reset_peak_rss();
    let start = std::time::Instant::now();
    macro_rules! drive {
        ($solver:expr) => {{
            let mut s = $solver.map_err(|e| e.to_string())?;
            for &tc in &checks {
                s.set_stop_time(tc).map_err(|e| e.to_string())?;
                loop {
                    let r = s
                        .step()
                        .map_err(|e| format!("{method} at t = {}: {e}", s.state().t))?;
                    let y = s.state().y;
                    for (i, b) in ybuf.iter_mut().enumerate() {
                        *b = y.get_index(i);
                    }
                    drift = drift.max((energy(&ybuf) - e0).abs());
                    if let OdeSolverStopReason::TstopReached = r {
                        break;
                    }
                }
                let mut pos = vec![0.0; system.points.len() * 2];
                model.positions(&ybuf[..n], &mut pos);
                track.push((tc, [pos[2 * cargo], pos[2 * cargo + 1]]));
            }
            let st = s.get_statistics().clone();
            (
                st.number_of_steps,
                st.number_of_error_test_failures,
                format!(
                    "newton iterations {}, newton failures {}, LU setups {}",
                    st.number_of_nonlinear_solver_iterations,
                    st.number_of_nonlinear_solver_fails,
                    st.number_of_linear_solver_setups
                ),
            )
        }};
    }
    let (steps, rejected, extra) = match method {
        "bdf" => drive!(problem.bdf::<LS>()),
        "tr_bdf2" => drive!(problem.tr_bdf2::<LS>()),
        "esdirk34" => drive!(problem.esdirk34::<LS>()),
        m => panic!("unknown diffsol method {m}"),
    };
    let wall = start.elapsed().as_secs_f64();
    Ok(Run {
        wall,
        rhs: rhs_calls.get(),
        jvp: jvp_calls.get(),
        steps,
        rejected,
        extra,
        track,
        drift,
        rss: peak_rss_kb(),
    })
}

fn problem_y0(q0: &[f64], n: usize) -> Vec<f64> {
    q0.iter()
        .copied()
        .chain(std::iter::repeat_n(0.0, n))
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let reps: usize = args
        .iter()
        .position(|a| a == "--reps")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let (mut system, model) = bundled("towing");
    checkpoints_every(&mut system, CHECK_DT);
    let cargo = system.point_index("cargo").expect("cargo point");
    let (q0, _v0, _) =
        tros_runtime::simulate::initial_state(&system, model.as_ref()).expect("statics");
    println!("towing, {}", machine_line());

    let reference = tros_once(&system, model.as_ref(), Method::Dop853, 1e-13, 1e-13, cargo);
    let coarser = tros_once(&system, model.as_ref(), Method::Dop853, 1e-12, 1e-13, cargo);
    let ref_err = max_distance(&reference.track, &coarser.track);
    println!(
        "reference: tros dop853 rtol = atol = 1e-13, {} steps, {:.3} s; against rtol 1e-12: {ref_err:.2e} m",
        reference.steps, reference.wall
    );
    let mut rows = vec![Row {
        problem: "towing".into(),
        tool: "tros".into(),
        method: "dop853-reference".into(),
        rtol: Some(1e-13),
        atol: Some(1e-13),
        wall_s: Some(reference.wall),
        rhs_evals: Some(reference.rhs),
        steps: Some(reference.steps + reference.rejected),
        payload_error_m: Some(ref_err),
        energy_drift_j: Some(reference.drift),
        peak_rss_kb: reference.rss,
        ..Row::default()
    }];

    println!(
        "{:<8} {:<16} {:>8} {:>9} {:>9} {:>9} {:>9} {:>10} {:>10}  notes",
        "rtol", "tool method", "wall s", "steps", "rejected", "RHS", "J·v", "cargo err", "drift J"
    );
    // tros at the paper's tolerance and a sweep; diffsol over the same sweep.
    let tols: Vec<f64> = (4..=11).map(|e| 10f64.powi(-e)).collect();
    for &rtol in &tols {
        let atol = if rtol == 1e-11 { 1e-12 } else { rtol / 10.0 };
        let r = if rtol == 1e-11 { reps } else { 3.min(reps) };
        let mut cases: Vec<(&str, &str)> = vec![("tros", "rkf45"), ("tros", "dop853")];
        for m in ["bdf", "tr_bdf2", "esdirk34"] {
            cases.push(("diffsol", m));
        }
        for (tool, method) in cases {
            let mut walls = Vec::new();
            let mut last: Option<Run> = None;
            let mut failed = None;
            for _ in 0..r {
                let run = if tool == "tros" {
                    let m = if method == "rkf45" {
                        Method::Rkf45
                    } else {
                        Method::Dop853
                    };
                    Ok(tros_once(&system, model.as_ref(), m, rtol, atol, cargo))
                } else {
                    diffsol_once(&system, model.as_ref(), &q0, method, rtol, atol, cargo)
                };
                match run {
                    Ok(run) => {
                        walls.push(run.wall);
                        // A slow case is not repeated.
                        let slow = run.wall > 5.0;
                        last = Some(run);
                        if slow {
                            break;
                        }
                    }
                    Err(e) => {
                        failed = Some(e);
                        break;
                    }
                }
            }
            let Some(run) = last else {
                println!(
                    "{rtol:<8.0e} {:<16} failed: {}",
                    format!("{tool} {method}"),
                    failed.unwrap_or_default()
                );
                continue;
            };
            let wall = median(&mut walls);
            let err = max_distance(&run.track, &reference.track);
            println!(
                "{rtol:<8.0e} {:<16} {wall:>8.4} {:>9} {:>9} {:>9} {:>9} {err:>10.2e} {:>10.2e}  {}",
                format!("{tool} {method}"),
                run.steps,
                run.rejected,
                run.rhs,
                run.jvp,
                run.drift,
                run.extra
            );
            rows.push(Row {
                problem: "towing".into(),
                tool: tool.into(),
                method: method.into(),
                rtol: Some(rtol),
                atol: Some(atol),
                wall_s: Some(wall),
                rhs_evals: Some(run.rhs),
                steps: Some(run.steps + run.rejected),
                payload_error_m: Some(err),
                energy_drift_j: Some(run.drift),
                peak_rss_kb: run.rss,
                ..Row::default()
            });
        }
    }
    let p = write_rows("rust-towing.csv", &rows);
    println!("wrote {}", p.display());
}
