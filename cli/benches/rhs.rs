//! The right-hand side kernel alone: nanoseconds per evaluation per element
//! for every compiled model, compiled against interpreted.
//! `cargo bench -p tros --bench rhs`

use std::hint::black_box;
use std::time::Instant;

fn time_per_call(f: &mut dyn FnMut()) -> f64 {
    // Calibrate to ~0.3 s, then take the best of 5 batches (noisy machines).
    let mut n = 1usize;
    loop {
        let t = Instant::now();
        for _ in 0..n {
            f();
        }
        if t.elapsed().as_secs_f64() > 0.05 {
            break;
        }
        n *= 2;
    }
    let n = n * 6;
    (0..5)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..n {
                f();
            }
            t.elapsed().as_secs_f64() / n as f64
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    println!(
        "{:<28} {:>9} {:>14} {:>14} {:>10}",
        "model", "elements", "compiled ns/el", "interp ns/el", "ratio"
    );
    for entry in tros_generated::models() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join(entry.source);
        let Ok(system) = tros_spec::load(&path) else {
            eprintln!("{}: spec not found at {}", entry.name, path.display());
            continue;
        };
        let compiled = (entry.make)();
        let interp = tros::interpreted::InterpretedModel::new(&system);
        let (q, v) = system.initial_state();
        let mut a = vec![0.0; system.n_dof];
        let ne = system.elements.len() as f64;
        let tc = time_per_call(&mut || {
            compiled.accelerations(black_box(&q), black_box(&v), black_box(&mut a))
        });
        let ti = time_per_call(&mut || {
            tros_runtime::Model::accelerations(
                &interp,
                black_box(&q),
                black_box(&v),
                black_box(&mut a),
            )
        });
        println!(
            "{:<28} {:>9} {:>14.2} {:>14.2} {:>10.1}",
            entry.name,
            system.elements.len(),
            tc * 1e9 / ne,
            ti * 1e9 / ne,
            ti / tc
        );
    }
}
