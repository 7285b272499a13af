//! What writing costs: a bundled run with its samples discarded (the
//! samples still formed: positions, velocities, tensions, energy) against
//! the same run streamed to disk by the writer (tables, summary; no plots),
//! interleaved, medians of 7. `cargo bench -p tros --bench output`

use std::time::Instant;

use tros_runtime::checkpoint::{CheckpointMeta, StreamSink};
use tros_runtime::output::{OutputOptions, RunWriter};
use tros_runtime::simulate::{self, RunOptions, RunSink};
use tros_runtime::Sample;

/// Forms every sample (the driver does) and throws it away.
struct Discard(u64);
impl RunSink for Discard {
    fn sample(&mut self, s: &Sample) -> Result<(), String> {
        self.0 += s.positions.len() as u64;
        Ok(())
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let dir = tempfile::tempdir().unwrap();
    println!(
        "{:<28} {:>10} {:>12} {:>12} {:>9}",
        "model", "samples", "discard s", "written s", "writing"
    );
    for name in [
        "falling-5kg",
        "falling-120kg",
        "towing",
        "falling-5kg-tension-only",
        "tethered-satellite-body-frame",
    ] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("../model-spec/models/{name}.toml"));
        let system = tros_spec::load(&path).unwrap();
        let (model, _) = tros::kernels_for(&system, false);
        let iopts = simulate::integrator_options(&system);
        let ro = RunOptions::default();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        let mut samples = 0;
        for i in 0..7 {
            let t = Instant::now();
            let mut d = Discard(0);
            simulate::run_to(&system, model.as_ref(), &ro, &iopts, &mut d).unwrap();
            a.push(t.elapsed().as_secs_f64());

            let out = dir.path().join(format!("{name}-{i}"));
            let t = Instant::now();
            let writer = RunWriter::create(
                &out,
                &simulate::record_header(&system),
                &OutputOptions {
                    plots: false,
                    shape_times: vec![],
                    nodes: None,
                },
            )
            .unwrap();
            let mut sink = StreamSink {
                writer,
                meta: CheckpointMeta {
                    tros_version: String::new(),
                    spec_path: String::new(),
                    spec_hash: String::new(),
                    model: String::new(),
                    backend: String::new(),
                    n_coords: 0,
                    n_dof: 0,
                    args: String::new(),
                },
                checkpoints: 0,
            };
            let rec = simulate::run_to(&system, model.as_ref(), &ro, &iopts, &mut sink).unwrap();
            samples = sink.writer.n_samples();
            sink.writer.finish(&rec).unwrap();
            b.push(t.elapsed().as_secs_f64());
            let _ = std::fs::remove_dir_all(&out);
        }
        let (a, b) = (median(a), median(b));
        println!(
            "{name:<28} {samples:>10} {a:>12.4} {b:>12.4} {:>8.1}%",
            100.0 * (b - a) / b
        );
    }
}
