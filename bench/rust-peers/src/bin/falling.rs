//! Part 1: falling-5kg (12 s), tros against a hand-written nalgebra RHS
//! integrated by the `differential-equations` crate, in one process.
//!
//! `cargo run --release --bin falling [-- --reps N]`
//!
//! Writes `bench/results/rust-falling-5kg.csv` (work-precision rows) and
//! `bench/results/rust-falling-5kg-checkpoints.csv` (payload error at every
//! 1 s checkpoint at the paper's tolerances).

use differential_equations::interpolate::Interpolation;
use differential_equations::ode::{solve_ode, OrdinaryNumericalMethod};
use differential_equations::prelude::ExplicitRungeKutta;
use nalgebra::SVector;
use std::fmt::Write as _;
use tros_rust_peers::chain::{Audit, Chain};
use tros_rust_peers::*;
use tros_spec::Method;

const S: usize = 88;
type Y = SVector<f64, S>;
const T_END: f64 = 12.0;

struct PeerRun {
    wall: f64,
    evals: usize,
    accepted: usize,
    rejected: usize,
    payload: Vec<(f64, [f64; 2])>,
    drift: f64,
    rss: Option<u64>,
}

fn peer_solve<M>(chain: &Chain, mut method: M) -> PeerRun
where
    M: OrdinaryNumericalMethod<f64, Y> + Interpolation<f64, Y>,
{
    let y0: Y = chain.initial_state();
    let checkpoints: Vec<f64> = (1..=12).map(|k| k as f64).collect();
    let mut audit = Audit::new(chain, &y0, checkpoints);
    reset_peak_rss();
    chain.calls.set(0);
    let (wall, sol) = timed(|| solve_ode(&mut method, chain, 0.0, T_END, &y0, &mut audit));
    let sol = sol.expect("differential-equations solve");
    let rss = peak_rss_kb();
    assert_eq!(audit.payload.len(), 12, "all checkpoints recorded");
    // The solver's own count leaves out the starting-step heuristic's calls;
    // ours counts every call of `diff`.
    let evals = chain.calls.get().max(sol.evals.function);
    PeerRun {
        wall,
        evals,
        accepted: sol.steps.accepted,
        rejected: sol.steps.rejected,
        payload: audit.payload,
        drift: audit.max_drift,
        rss,
    }
}

fn peer_run(chain: &Chain, method: &str, rtol: f64, atol: f64) -> PeerRun {
    let max_steps = 100_000_000;
    match method {
        "rkf45" => peer_solve(
            chain,
            ExplicitRungeKutta::rkf45()
                .rtol(rtol)
                .atol(atol)
                .max_steps(max_steps),
        ),
        "dop853" => peer_solve(
            chain,
            ExplicitRungeKutta::dop853()
                .rtol(rtol)
                .atol(atol)
                .max_steps(max_steps),
        ),
        "dopri5" => peer_solve(
            chain,
            ExplicitRungeKutta::dopri5()
                .rtol(rtol)
                .atol(atol)
                .max_steps(max_steps),
        ),
        m => panic!("unknown method {m}"),
    }
}

struct TrosRun {
    wall: f64,
    evals: usize,
    accepted: usize,
    rejected: usize,
    payload: Vec<(f64, [f64; 2])>,
    drift: f64,
    rss: Option<u64>,
}

fn tros_once(
    system: &tros_spec::System,
    model: &dyn tros_runtime::Model,
    method: Method,
    rtol: f64,
    atol: f64,
    payload: usize,
) -> TrosRun {
    let opts = options(system, method, rtol, atol);
    reset_peak_rss();
    let (wall, rec) = tros_run(system, model, &opts);
    let rss = peak_rss_kb();
    let track: Vec<_> = point_track(&rec, payload)
        .into_iter()
        .filter(|(t, _)| *t > 0.0)
        .collect();
    TrosRun {
        wall,
        evals: rec.stats.rhs_evaluations,
        accepted: rec.stats.accepted_steps,
        rejected: rec.stats.rejected_steps,
        payload: track,
        drift: rec.audit.max_abs_drift,
        rss,
    }
}

fn method_of(name: &str) -> Method {
    match name {
        "rkf45" => Method::Rkf45,
        "dopri5" => Method::Dopri5,
        "dop853" => Method::Dop853,
        m => panic!("unknown method {m}"),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let reps: usize = args
        .iter()
        .position(|a| a == "--reps")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let sweep_reps = 3.min(reps);

    let (mut system, model) = bundled("falling-5kg");
    checkpoints_every(&mut system, 1.0);
    let payload = system.point_index("payload").expect("payload point");
    let chain = Chain::falling_5kg();
    println!(
        "falling-5kg, {} — {}",
        machine_line(),
        env!("CARGO_PKG_NAME")
    );

    // The two right-hand sides agree (the peer is the same physics).
    {
        use differential_equations::prelude::ODE;
        let y0: Y = chain.initial_state();
        let mut y = y0;
        for (i, c) in y.iter_mut().enumerate() {
            *c += 1e-3 * ((i as f64) * 0.7).sin(); // a perturbed, moving state
        }
        let mut dy = Y::zeros();
        chain.diff(0.0, &y, &mut dy);
        // tros: dof 0–1 payload, then nodes cable[1..21]
        let n = system.n_dof;
        let to_tros = |peer_node: usize| -> usize {
            if peer_node == 21 {
                0
            } else {
                2 + 2 * peer_node
            }
        };
        let mut q = vec![0.0; n];
        let mut v = vec![0.0; n];
        for node in 0..22 {
            let d = to_tros(node);
            q[d] = y[2 * node];
            q[d + 1] = y[2 * node + 1];
            v[d] = y[44 + 2 * node];
            v[d + 1] = y[44 + 2 * node + 1];
        }
        let mut a = vec![0.0; n];
        model.accelerations(&q, &v, &mut a);
        let mut worst = 0.0f64;
        for node in 0..22 {
            let d = to_tros(node);
            for c in 0..2 {
                let x = dy[44 + 2 * node + c];
                worst = worst.max((x - a[d + c]).abs() / x.abs().max(1.0));
            }
        }
        let e_tros = model.energy(&q, &v).total();
        let e_peer = chain.energy(&y);
        println!(
            "RHS check: max relative difference peer/tros accelerations {worst:.2e}; energy {e_peer:.12e} vs {e_tros:.12e}"
        );
        assert!(worst < 1e-9, "the peer is not the same model");

        // The right-hand sides alone, as the integrators call them
        // (`y' = [v, a]`, the copy of v included).
        use std::hint::black_box;
        let yt: Vec<f64> = q.iter().chain(&v).copied().collect();
        let mut dyt = vec![0.0; 2 * n];
        let t_tros = time_per_call(&mut || {
            let (q, v) = black_box(&yt).split_at(n);
            let (dq, dv) = dyt.split_at_mut(n);
            dq.copy_from_slice(v);
            model.accelerations(q, v, dv);
            black_box(&mut dyt);
        });
        let t_peer = time_per_call(&mut || {
            chain.diff(0.0, black_box(&y), &mut dy);
            black_box(&mut dy);
        });
        println!(
            "RHS alone: tros {:.1} ns ({:.2} ns/element), peer {:.1} ns ({:.2} ns/element); peer/tros {:.2}",
            t_tros * 1e9,
            t_tros * 1e9 / 22.0,
            t_peer * 1e9,
            t_peer * 1e9 / 22.0,
            t_peer / t_tros
        );
    }
    if let Some(i) = args.iter().position(|a| a == "--only") {
        // One run at the paper's tolerances, for a profiler.
        let what = args.get(i + 1).map(String::as_str).unwrap_or("tros");
        let method = args.get(i + 2).map(String::as_str).unwrap_or("rkf45");
        let (w, ev) = if what == "tros" {
            let r = tros_once(
                &system,
                model.as_ref(),
                method_of(method),
                1e-11,
                1e-12,
                payload,
            );
            (r.wall, r.evals)
        } else {
            let r = peer_run(&chain, method, 1e-11, 1e-12);
            (r.wall, r.evals)
        };
        println!("{what} {method}: {w:.4} s, {ev} RHS evaluations");
        return;
    }

    // Reference: tros DOP853 at rtol = atol = 1e-13. Its own error is
    // estimated against rtol 1e-12 (a smaller atol, or rtol 3e-14, only adds
    // round-off: with atol 1e-15 the velocity components' tolerance is below
    // their round-off and the step collapses to 3e-6 s, 4.4 million steps;
    // 1e-13 and 3e-14 agree to 1.8e-11 m, `tros run --rtol 3e-14 --atol 3e-14`).
    let reference = tros_once(
        &system,
        model.as_ref(),
        Method::Dop853,
        1e-13,
        1e-13,
        payload,
    );
    let coarser = tros_once(
        &system,
        model.as_ref(),
        Method::Dop853,
        1e-12,
        1e-13,
        payload,
    );
    let ref_check = max_distance(&reference.payload, &coarser.payload);
    println!(
        "reference: tros dop853 rtol 1e-13 atol 1e-13, {} steps, {:.2} s; against rtol 1e-12: {ref_check:.2e} m",
        reference.accepted, reference.wall
    );
    let ref_track = reference.payload.clone();

    let mut rows: Vec<Row> = Vec::new();
    let mut checkpoints = String::from("tool,method,t,payload_x,payload_y,error_m\n");
    for (t, p) in &ref_track {
        writeln!(
            checkpoints,
            "reference,dop853-rtol1e-13,{t},{:.15e},{:.15e},0",
            p[0], p[1]
        )
        .unwrap();
    }

    // The paper's tolerances, interleaved tros/peer, `reps` times each.
    let (rtol, atol) = (1e-11, 1e-12);
    println!("\npaper tolerances rtol {rtol:e} atol {atol:e}, median of {reps}:");
    println!(
        "{:<34} {:>9} {:>9} {:>9} {:>10} {:>10} {:>11} {:>10}",
        "tool/method",
        "wall s",
        "accepted",
        "rejected",
        "RHS evals",
        "max err m",
        "drift J",
        "rss kB"
    );
    let mut ratio_lines = Vec::new();
    for method in ["rkf45", "dop853"] {
        let mut tw = Vec::new();
        let mut pw = Vec::new();
        let mut last_t = None;
        let mut last_p = None;
        for _ in 0..reps {
            let t = tros_once(
                &system,
                model.as_ref(),
                method_of(method),
                rtol,
                atol,
                payload,
            );
            let p = peer_run(&chain, method, rtol, atol);
            tw.push(t.wall);
            pw.push(p.wall);
            last_t = Some(t);
            last_p = Some(p);
        }
        let (t, p) = (last_t.unwrap(), last_p.unwrap());
        let (tm, pm) = (median(&mut tw), median(&mut pw));
        let te = max_distance(&t.payload, &ref_track);
        let pe = max_distance(&p.payload, &ref_track);
        for (name, wall, acc, rej, ev, err, drift, rss) in [
            (
                "tros", tm, t.accepted, t.rejected, t.evals, te, t.drift, t.rss,
            ),
            (
                "nalgebra+differential-equations",
                pm,
                p.accepted,
                p.rejected,
                p.evals,
                pe,
                p.drift,
                p.rss,
            ),
        ] {
            println!(
                "{:<34} {:>9.4} {:>9} {:>9} {:>10} {:>10.2e} {:>11.2e} {:>10}",
                format!("{name} {method}"),
                wall,
                acc,
                rej,
                ev,
                err,
                drift,
                rss.map(|r| r.to_string()).unwrap_or_default()
            );
            rows.push(Row {
                problem: "falling-5kg".into(),
                tool: name.into(),
                method: method.into(),
                rtol: Some(rtol),
                atol: Some(atol),
                wall_s: Some(wall),
                rhs_evals: Some(ev),
                steps: Some(acc + rej),
                payload_error_m: Some(err),
                energy_drift_j: Some(drift),
                peak_rss_kb: rss,
                ..Row::default()
            });
        }
        for ((tt, tp), (_, pp)) in t.payload.iter().zip(&p.payload) {
            let r = ref_track
                .iter()
                .find(|(u, _)| (u - tt).abs() < 1e-9)
                .unwrap()
                .1;
            let d = |a: &[f64; 2]| ((a[0] - r[0]).powi(2) + (a[1] - r[1]).powi(2)).sqrt();
            writeln!(
                checkpoints,
                "tros,{method},{tt},{:.15e},{:.15e},{:.6e}",
                tp[0],
                tp[1],
                d(tp)
            )
            .unwrap();
            writeln!(
                checkpoints,
                "nalgebra+differential-equations,{method},{tt},{:.15e},{:.15e},{:.6e}",
                pp[0],
                pp[1],
                d(pp)
            )
            .unwrap();
        }
        ratio_lines.push(format!(
            "{method}: peer/tros wall {:.2}× (tros {tm:.4} s, peer {pm:.4} s); per RHS evaluation {:.1} ns vs {:.1} ns",
            pm / tm,
            tm * 1e9 / t.evals as f64,
            pm * 1e9 / p.evals as f64
        ));
    }
    for l in &ratio_lines {
        println!("{l}");
    }

    // Work-precision sweep: both tools, rkf45 and dop853.
    println!("\nsweep (median of {sweep_reps}):");
    for exp in 6..=12 {
        let rtol = 10f64.powi(-exp);
        let atol = rtol / 10.0;
        for method in ["rkf45", "dop853"] {
            let mut tw = Vec::new();
            let mut pw = Vec::new();
            let mut last = None;
            for _ in 0..sweep_reps {
                let t = tros_once(
                    &system,
                    model.as_ref(),
                    method_of(method),
                    rtol,
                    atol,
                    payload,
                );
                let p = peer_run(&chain, method, rtol, atol);
                tw.push(t.wall);
                pw.push(p.wall);
                last = Some((t, p));
            }
            let (t, p) = last.unwrap();
            let (tm, pm) = (median(&mut tw), median(&mut pw));
            let te = max_distance(&t.payload, &ref_track);
            let pe = max_distance(&p.payload, &ref_track);
            println!(
                "rtol {rtol:.0e} {method:<6}: tros {tm:.4} s err {te:.2e} evals {:>8} | peer {pm:.4} s err {pe:.2e} evals {:>8} | peer/tros {:.2}×",
                t.evals,
                p.evals,
                pm / tm
            );
            if exp == 11 {
                continue; // already in the table above, with more repetitions
            }
            for (name, wall, acc, rej, ev, err, drift, rss) in [
                (
                    "tros", tm, t.accepted, t.rejected, t.evals, te, t.drift, t.rss,
                ),
                (
                    "nalgebra+differential-equations",
                    pm,
                    p.accepted,
                    p.rejected,
                    p.evals,
                    pe,
                    p.drift,
                    p.rss,
                ),
            ] {
                rows.push(Row {
                    problem: "falling-5kg".into(),
                    tool: name.into(),
                    method: method.into(),
                    rtol: Some(rtol),
                    atol: Some(atol),
                    wall_s: Some(wall),
                    rhs_evals: Some(ev),
                    steps: Some(acc + rej),
                    payload_error_m: Some(err),
                    energy_drift_j: Some(drift),
                    peak_rss_kb: rss,
                    ..Row::default()
                });
            }
        }
    }
    rows.push(Row {
        problem: "falling-5kg".into(),
        tool: "tros".into(),
        method: "dop853-reference".into(),
        rtol: Some(1e-13),
        atol: Some(1e-13),
        wall_s: Some(reference.wall),
        rhs_evals: Some(reference.evals),
        steps: Some(reference.accepted + reference.rejected),
        payload_error_m: Some(ref_check),
        energy_drift_j: Some(reference.drift),
        peak_rss_kb: reference.rss,
        ..Row::default()
    });
    let p1 = write_rows("rust-falling-5kg.csv", &rows);
    let p2 = write_text("rust-falling-5kg-checkpoints.csv", &checkpoints);
    println!("\nwrote {} and {}", p1.display(), p2.display());
}
