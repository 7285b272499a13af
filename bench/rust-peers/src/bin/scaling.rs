//! Part 3: a long tether (falling-5kg's elements, 10 … 100,000 of them).
//!
//! (a) the RHS kernel alone (`Model::accelerations`), ns per element per
//!     evaluation, at every size;
//! (b) its lower bound from its own operation count (counted in the emitted
//!     Rust, `tros_rust_peers::opcount`), the core's measured clock and
//!     divider/square-root throughput, and the assumed peak rates;
//! (c) whole runs of 5 ms of motion (RKF45 and DOP853 at the paper's
//!     tolerances): steps, RHS evaluations, wall time;
//! (d) codegen time and generated-code size of these specs (rustc time: see
//!     `build_time.sh` beside this file).
//!
//! `cargo run --release --bin scaling`
//!
//! Writes `bench/results/rust-scaling-kernel.csv`, `rust-scaling-run.csv`
//! and `rust-scaling-ops.csv`.

use std::arch::asm;
use std::fmt::Write as _;
use std::hint::black_box;
use std::time::Instant;

use tros_rust_peers::opcount::{self, Ops};
use tros_rust_peers::scaling::scaling_models;
use tros_rust_peers::*;
use tros_spec::Method;

const ITERS: usize = 2_000_000;

/// ns per `addsd` in one dependent chain (its latency).
fn add_latency_ns() -> f64 {
    let mut x = 1.0f64;
    let y = black_box(1e-300f64);
    let t = Instant::now();
    for _ in 0..ITERS {
        // SAFETY: register-only scalar SSE2 arithmetic.
        unsafe {
            asm!(
                "addsd {x}, {y}", "addsd {x}, {y}", "addsd {x}, {y}", "addsd {x}, {y}",
                "addsd {x}, {y}", "addsd {x}, {y}", "addsd {x}, {y}", "addsd {x}, {y}",
                x = inout(xmm_reg) x, y = in(xmm_reg) y, options(nomem, nostack, pure)
            );
        }
    }
    black_box(x);
    t.elapsed().as_secs_f64() * 1e9 / (8 * ITERS) as f64
}

/// ns per scalar `divsd` or `sqrtsd` with 8 independent chains (throughput).
fn div_sqrt_throughput_ns(sqrt: bool) -> f64 {
    let mut x = [1.5f64; 8];
    let c = black_box(1.0000001f64);
    let t = Instant::now();
    for _ in 0..ITERS / 4 {
        // SAFETY: register-only scalar SSE2 arithmetic.
        unsafe {
            if sqrt {
                asm!(
                    "sqrtsd {a}, {a}", "sqrtsd {b}, {b}", "sqrtsd {c}, {c}", "sqrtsd {d}, {d}",
                    "sqrtsd {e}, {e}", "sqrtsd {f}, {f}", "sqrtsd {g}, {g}", "sqrtsd {h}, {h}",
                    a = inout(xmm_reg) x[0], b = inout(xmm_reg) x[1], c = inout(xmm_reg) x[2],
                    d = inout(xmm_reg) x[3], e = inout(xmm_reg) x[4], f = inout(xmm_reg) x[5],
                    g = inout(xmm_reg) x[6], h = inout(xmm_reg) x[7],
                    options(nomem, nostack, pure)
                );
            } else {
                asm!(
                    "divsd {a}, {k}", "divsd {b}, {k}", "divsd {c}, {k}", "divsd {d}, {k}",
                    "divsd {e}, {k}", "divsd {f}, {k}", "divsd {g}, {k}", "divsd {h}, {k}",
                    a = inout(xmm_reg) x[0], b = inout(xmm_reg) x[1], c = inout(xmm_reg) x[2],
                    d = inout(xmm_reg) x[3], e = inout(xmm_reg) x[4], f = inout(xmm_reg) x[5],
                    g = inout(xmm_reg) x[6], h = inout(xmm_reg) x[7], k = in(xmm_reg) c,
                    options(nomem, nostack, pure)
                );
            }
        }
    }
    black_box(x);
    t.elapsed().as_secs_f64() * 1e9 / (8 * (ITERS / 4)) as f64
}

/// ns per packed `divpd`/`sqrtpd` on 2 lanes (xmm, SSE2) with 8 independent
/// chains (throughput per instruction).
fn packed2_throughput_ns(sqrt: bool) -> f64 {
    use std::arch::x86_64::{__m128d, _mm_set1_pd};
    // SAFETY: SSE2 is part of x86_64.
    let mut x: [__m128d; 8] = unsafe { [_mm_set1_pd(1.5); 8] };
    let c: __m128d = unsafe { _mm_set1_pd(black_box(1.0000001)) };
    let t = Instant::now();
    for _ in 0..ITERS / 4 {
        // SAFETY: register-only SSE2 arithmetic.
        unsafe {
            if sqrt {
                asm!(
                    "sqrtpd {a}, {a}", "sqrtpd {b}, {b}", "sqrtpd {c}, {c}", "sqrtpd {d}, {d}",
                    "sqrtpd {e}, {e}", "sqrtpd {f}, {f}", "sqrtpd {g}, {g}", "sqrtpd {h}, {h}",
                    a = inout(xmm_reg) x[0], b = inout(xmm_reg) x[1], c = inout(xmm_reg) x[2],
                    d = inout(xmm_reg) x[3], e = inout(xmm_reg) x[4], f = inout(xmm_reg) x[5],
                    g = inout(xmm_reg) x[6], h = inout(xmm_reg) x[7],
                    options(nomem, nostack, pure)
                );
            } else {
                asm!(
                    "divpd {a}, {k}", "divpd {b}, {k}", "divpd {c}, {k}", "divpd {d}, {k}",
                    "divpd {e}, {k}", "divpd {f}, {k}", "divpd {g}, {k}", "divpd {h}, {k}",
                    a = inout(xmm_reg) x[0], b = inout(xmm_reg) x[1], c = inout(xmm_reg) x[2],
                    d = inout(xmm_reg) x[3], e = inout(xmm_reg) x[4], f = inout(xmm_reg) x[5],
                    g = inout(xmm_reg) x[6], h = inout(xmm_reg) x[7], k = in(xmm_reg) c,
                    options(nomem, nostack, pure)
                );
            }
        }
    }
    black_box(x);
    t.elapsed().as_secs_f64() * 1e9 / (8 * (ITERS / 4)) as f64
}

/// The same on 4 lanes (`vdivpd`/`vsqrtpd` ymm, AVX); the caller checks AVX.
#[target_feature(enable = "avx")]
fn packed4_throughput_ns(sqrt: bool) -> f64 {
    use std::arch::x86_64::{__m256d, _mm256_set1_pd};
    let mut x: [__m256d; 8] = [_mm256_set1_pd(1.5); 8];
    let c: __m256d = _mm256_set1_pd(black_box(1.0000001));
    let t = Instant::now();
    for _ in 0..ITERS / 4 {
        // SAFETY: register-only AVX arithmetic; AVX is enabled for this fn.
        unsafe {
            if sqrt {
                asm!(
                    "vsqrtpd {a}, {a}", "vsqrtpd {b}, {b}", "vsqrtpd {c}, {c}", "vsqrtpd {d}, {d}",
                    "vsqrtpd {e}, {e}", "vsqrtpd {f}, {f}", "vsqrtpd {g}, {g}", "vsqrtpd {h}, {h}",
                    a = inout(ymm_reg) x[0], b = inout(ymm_reg) x[1], c = inout(ymm_reg) x[2],
                    d = inout(ymm_reg) x[3], e = inout(ymm_reg) x[4], f = inout(ymm_reg) x[5],
                    g = inout(ymm_reg) x[6], h = inout(ymm_reg) x[7],
                    options(nomem, nostack, pure)
                );
            } else {
                asm!(
                    "vdivpd {a}, {a}, {k}", "vdivpd {b}, {b}, {k}", "vdivpd {c}, {c}, {k}", "vdivpd {d}, {d}, {k}",
                    "vdivpd {e}, {e}, {k}", "vdivpd {f}, {f}, {k}", "vdivpd {g}, {g}, {k}", "vdivpd {h}, {h}, {k}",
                    a = inout(ymm_reg) x[0], b = inout(ymm_reg) x[1], c = inout(ymm_reg) x[2],
                    d = inout(ymm_reg) x[3], e = inout(ymm_reg) x[4], f = inout(ymm_reg) x[5],
                    g = inout(ymm_reg) x[6], h = inout(ymm_reg) x[7], k = in(ymm_reg) c,
                    options(nomem, nostack, pure)
                );
            }
        }
    }
    black_box(x);
    t.elapsed().as_secs_f64() * 1e9 / (8 * (ITERS / 4)) as f64
}

fn best_of(n: usize, f: impl Fn() -> f64) -> f64 {
    (0..n).map(|_| f()).fold(f64::INFINITY, f64::min)
}

fn ops_str(o: &Ops) -> String {
    format!(
        "{} flops ({} add/sub, {} mul, {} div, {} sqrt), {} loads, {} stores",
        o.flops(),
        o.add,
        o.mul,
        o.div,
        o.sqrt,
        o.loads,
        o.stores
    )
}

fn main() {
    println!("long tether scaling, {}", machine_line());

    // The core: clock from the addsd latency (3 cycles on Zen 1, Agner Fog),
    // then the divider and square-root throughput in cycles.
    let add_ns = best_of(5, add_latency_ns);
    let ghz = 3.0 / add_ns;
    let div_cyc = best_of(5, || div_sqrt_throughput_ns(false)) * ghz;
    let sqrt_cyc = best_of(5, || div_sqrt_throughput_ns(true)) * ghz;
    println!(
        "core: addsd latency {add_ns:.3} ns = 3 cycles → {ghz:.2} GHz; divsd {div_cyc:.2} cycles, sqrtsd {sqrt_cyc:.2} cycles each (throughput, 8 independent chains)"
    );
    // The vector divider: cycles per lane, the better of 2 and 4 lanes.
    let mut vdiv_lane = best_of(5, || packed2_throughput_ns(false)) * ghz / 2.0;
    let mut vsqrt_lane = best_of(5, || packed2_throughput_ns(true)) * ghz / 2.0;
    println!(
        "core: divpd {:.2}, sqrtpd {:.2} cycles per lane (2 lanes)",
        vdiv_lane, vsqrt_lane
    );
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: AVX was just detected.
        let d4 = best_of(5, || unsafe { packed4_throughput_ns(false) }) * ghz / 4.0;
        let s4 = best_of(5, || unsafe { packed4_throughput_ns(true) }) * ghz / 4.0;
        println!("core: vdivpd {d4:.2}, vsqrtpd {s4:.2} cycles per lane (4 lanes)");
        vdiv_lane = vdiv_lane.min(d4);
        vsqrt_lane = vsqrt_lane.min(s4);
    }

    let models = scaling_models();
    let mut kernel_csv = String::from(
        "elements,n_dof,ns_per_call,ns_per_element,cycles_per_element,bound_simd_ns_per_element,bound_scalar_ns_per_element,bound_divider_ns_per_element,measured_over_simd,measured_over_scalar,measured_over_divider,bound_simd_vector_divider_ns_per_element,measured_over_simd_vector_divider\n",
    );
    let mut ops_csv = String::from("elements,kernel,count,add,mul,div,sqrt,flops,loads,stores,codegen_s,generated_bytes,generated_lines\n");
    let mut per_element_ops: Option<Ops> = None;

    println!(
        "\n(a, b) RHS kernel alone (accelerations), best of 5 batches\n{:>8} {:>12} {:>10} {:>10} {:>9} {:>9} {:>9} {:>9}",
        "elements", "ns/call", "ns/elem", "cyc/elem", "/simd", "/simd-div", "/scalar", "/divider"
    );
    for m in &models {
        let system = tros_spec::parse(m.spec, m.file).expect("spec");
        let model = (m.make)();
        // (b) operation counts and codegen of this size.
        let (codegen_s, code) = timed(|| tros_codegen::emit_file(&system));
        let forces = opcount::function_kernels(&code, "forces");
        let acc = opcount::function_kernels(&code, "accelerations");
        let n_el = system.elements.len();
        // interior kernel (the run of n − 1 elements between two free nodes,
        // and the last element onto the payload) + per node: gravity in
        // forces and the mass solve in accelerations.
        let (elem, elem_count) = forces.element_loops[0];
        let (grav, grav_count) = forces.point_loops[0];
        let (solve, _) = acc.point_loops[0];
        let per_el = elem.plus(grav).plus(solve);
        for (name, o, count) in [
            ("element (interior run)", elem, elem_count),
            ("point gravity (forces)", grav, grav_count),
            ("point mass solve (accelerations)", solve, grav_count),
        ] {
            writeln!(
                ops_csv,
                "{n_el},{name},{count},{},{},{},{},{},{},{},{codegen_s:.4},{},{}",
                o.add,
                o.mul,
                o.div,
                o.sqrt,
                o.flops(),
                o.loads,
                o.stores,
                code.len(),
                code.lines().count()
            )
            .unwrap();
        }
        if per_element_ops.is_none() {
            println!(
                "ops per interior element (from the emitted Rust): element kernel {}; + per node: gravity {}, mass solve {}; total {}",
                ops_str(&elem),
                ops_str(&grav),
                ops_str(&solve),
                ops_str(&per_el)
            );
            per_element_ops = Some(per_el);
        } else {
            assert_eq!(
                per_element_ops,
                Some(per_el),
                "the kernel is the same at every size"
            );
        }
        // Bounds in cycles per element:
        // SIMD peak: 2 pipes × 4 f64 lanes (AVX2) = 8 adds-or-muls a cycle,
        //   div and sqrt counted like them;
        // scalar issue: 2 add and 2 mul pipes, one scalar op each a cycle;
        // divider: the scalar div/sqrt throughput measured above, plus
        //   nothing else (they overlap with the adds and muls).
        let o = per_el;
        let simd_cyc = o.flops() as f64 / 8.0;
        // SIMD with the vector divider's measured rate: the adds and muls at
        // 8 a cycle, div and sqrt at the best packed throughput per lane.
        let vdivider_cyc =
            (o.add + o.mul) as f64 / 8.0 + o.div as f64 * vdiv_lane + o.sqrt as f64 * vsqrt_lane;
        let vdivider_cyc = vdivider_cyc.max(simd_cyc);
        let scalar_cyc = (o.add as f64 / 2.0)
            .max(o.mul as f64 / 2.0)
            .max(o.flops() as f64 / 4.0);
        let divider_cyc = o.div as f64 * div_cyc + o.sqrt as f64 * sqrt_cyc;
        let scalar_cyc = scalar_cyc.max(divider_cyc);

        let (q, v) = system.initial_state();
        let mut q = q;
        for (i, x) in q.iter_mut().enumerate() {
            *x += 1e-4 * ((i as f64) * 0.37).sin();
        }
        let mut a = vec![0.0; system.n_dof];
        let t = time_per_call(&mut || {
            model.accelerations(black_box(&q), black_box(&v), black_box(&mut a))
        });
        let ns_el = t * 1e9 / n_el as f64;
        let cyc_el = ns_el * ghz;
        println!(
            "{n_el:>8} {:>12.1} {ns_el:>10.2} {cyc_el:>10.1} {:>9.2} {:>9.2} {:>9.2} {:>9.2}",
            t * 1e9,
            cyc_el / simd_cyc,
            cyc_el / vdivider_cyc,
            cyc_el / scalar_cyc,
            cyc_el / divider_cyc
        );
        writeln!(
            kernel_csv,
            "{n_el},{},{:.1},{ns_el:.3},{cyc_el:.2},{:.3},{:.3},{:.3},{:.2},{:.2},{:.2},{:.3},{:.2}",
            system.n_dof,
            t * 1e9,
            simd_cyc / ghz,
            scalar_cyc / ghz,
            divider_cyc / ghz,
            cyc_el / simd_cyc,
            cyc_el / scalar_cyc,
            cyc_el / divider_cyc,
            vdivider_cyc / ghz,
            cyc_el / vdivider_cyc
        )
        .unwrap();
    }

    // (c) whole runs: 5 ms of motion.
    println!(
        "\n(c) whole runs, 5 ms of motion, rtol 1e-11 atol 1e-12, median of 3\n{:>8} {:>7} {:>9} {:>9} {:>10} {:>10} {:>12} {:>10}",
        "elements", "method", "accepted", "rejected", "RHS evals", "wall s", "ns/RHS/elem", "rss kB"
    );
    let mut run_csv = String::from(HEADER);
    run_csv.push_str(",elements,ns_per_rhs_per_element\n");
    for m in &models {
        let system = tros_spec::parse(m.spec, m.file).expect("spec");
        let model = (m.make)();
        let n_el = system.elements.len();
        for (name, method) in [("rkf45", Method::Rkf45), ("dop853", Method::Dop853)] {
            let opts = options(&system, method, 1e-11, 1e-12);
            let mut walls = Vec::new();
            let mut last = None;
            for _ in 0..3 {
                reset_peak_rss();
                let (w, rec) = tros_run(&system, model.as_ref(), &opts);
                walls.push(w);
                last = Some((rec, peak_rss_kb()));
            }
            let (rec, rss) = last.unwrap();
            let wall = median(&mut walls);
            let st = &rec.stats;
            let ns = wall * 1e9 / st.rhs_evaluations as f64 / n_el as f64;
            println!(
                "{n_el:>8} {name:>7} {:>9} {:>9} {:>10} {wall:>10.5} {ns:>12.2} {:>10}",
                st.accepted_steps,
                st.rejected_steps,
                st.rhs_evaluations,
                rss.map(|r| r.to_string()).unwrap_or_default()
            );
            let row = Row {
                problem: format!("long-{n_el}"),
                tool: "tros".into(),
                method: name.into(),
                rtol: Some(1e-11),
                atol: Some(1e-12),
                wall_s: Some(wall),
                rhs_evals: Some(st.rhs_evaluations),
                steps: Some(st.accepted_steps + st.rejected_steps),
                energy_drift_j: Some(rec.audit.max_abs_drift),
                peak_rss_kb: rss,
                ..Row::default()
            };
            writeln!(run_csv, "{},{n_el},{ns:.3}", row.csv()).unwrap();
        }
    }

    let a = write_text("rust-scaling-kernel.csv", &kernel_csv);
    let b = write_text("rust-scaling-ops.csv", &ops_csv);
    let c = write_text("rust-scaling-run.csv", &run_csv);
    println!(
        "\nwrote {}, {} and {}",
        a.display(),
        b.display(),
        c.display()
    );
}
