//! The size estimate that guards a run's outputs is generous but close: on
//! every bundled model it is at least what a short run writes per sample and
//! at most 1.6× that (so a refusal is never far off).

mod common;

use tros_runtime::output::estimate::estimate;
use tros_runtime::output::{write_run, OutputOptions};
use tros_runtime::simulate::{run, RunOptions};

#[test]
fn estimate_is_within_1_to_1_6_of_what_is_written() {
    for path in common::bundled_specs() {
        let mut system = tros_spec::load(&path).unwrap();
        // sixty samples of the real run
        system.solver.t_end = (system.output.interval * 60.0).min(system.solver.t_end);
        system.output.shape_times.clear();
        let model = common::compiled(&system);
        let record = run(&system, model.as_ref(), &RunOptions::default()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("run");
        let written = write_run(
            &record,
            &out,
            &OutputOptions {
                plots: false,
                shape_times: vec![],
            },
        )
        .unwrap();
        let bytes: u64 = written
            .files
            .iter()
            .filter(|f| f.extension().is_some_and(|e| e == "csv"))
            .map(|f| std::fs::metadata(f).unwrap().len())
            .sum();
        let n = record.samples.len() as u64;
        let e = estimate(&system, n);
        let ratio = e.bytes as f64 / bytes as f64;
        println!(
            "{}: {} B/sample estimated, {} written, ratio {ratio:.2}",
            system.name,
            e.bytes_per_sample,
            bytes / n
        );
        assert!(
            (1.0..=1.6).contains(&ratio),
            "{}: estimate {} B, written {bytes} B (ratio {ratio:.2})",
            system.name,
            e.bytes
        );
    }
}
