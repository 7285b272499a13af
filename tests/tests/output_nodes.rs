//! `[output] nodes` and `interior_stride` thin nodes.csv only: its rows are
//! the full run's rows of the points kept, byte for byte and in the same
//! order; every other table, the summary and the plots (drawn from every
//! point) are the full run's.

mod common;

use std::collections::BTreeSet;
use std::path::Path;

use tros_runtime::output::{write_run, OutputOptions};
use tros_runtime::simulate::{run, RunOptions};
use tros_runtime::RunRecord;

/// `system`'s spec text with `keys` added to its `[output]` table.
fn with_output_keys(name: &str, keys: &str) -> tros_spec::System {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../model-spec/models/{name}.toml"));
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(
        text.contains("\n[output]\n"),
        "{name} has an [output] table"
    );
    let text = text.replace("\n[output]\n", &format!("\n[output]\n{keys}\n"));
    tros_spec::parse(&text, &format!("{name}.toml")).unwrap_or_else(|e| panic!("{e}"))
}

fn write(record: &RunRecord, dir: &Path, opts: &OutputOptions) -> Vec<String> {
    let w = write_run(record, dir, opts).unwrap();
    w.files
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect()
}

/// The data rows of a table (its header apart).
fn rows(dir: &Path, table: &str) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join(table)).unwrap();
    text.lines().skip(1).map(str::to_string).collect()
}

fn node_of(row: &str) -> &str {
    row.split(',').nth(1).unwrap()
}

/// Runs `full` (the bundled spec, shortened) and writes it twice, whole and
/// with `coarse`'s node selection; checks everything but nodes.csv is the
/// same and returns nodes.csv's rows (full, coarse) and the folders' files.
fn full_and_coarse(
    full: &tros_spec::System,
    coarse: &tros_spec::System,
    plots: bool,
) -> (Vec<String>, Vec<String>) {
    let model = common::compiled(full);
    let record = run(full, model.as_ref(), &RunOptions::default()).unwrap();
    assert!(record.samples.len() > 5, "{} samples", record.samples.len());
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("full"), tmp.path().join("coarse"));
    let opts = OutputOptions {
        plots,
        shape_times: full.output.shape_times.clone(),
        nodes: None,
    };
    let files_a = write(&record, &a, &opts);
    let files_b = write(
        &record,
        &b,
        &OutputOptions {
            nodes: Some(coarse.output.nodes.points(coarse)),
            ..opts
        },
    );
    assert_eq!(files_a, files_b);
    for f in &files_a {
        if f == "nodes.csv" {
            continue;
        }
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(x == y, "{}: {f} differs with a node subset", full.name);
    }
    let header = |d: &Path| {
        std::fs::read_to_string(d.join("nodes.csv"))
            .unwrap()
            .lines()
            .next()
            .unwrap()
            .to_string()
    };
    assert_eq!(header(&a), header(&b));
    (rows(&a, "nodes.csv"), rows(&b, "nodes.csv"))
}

/// The coarse rows are exactly the full rows of the `kept` points.
fn check_rows(full: &[String], coarse: &[String], kept: &[&str], samples: usize) {
    let set: BTreeSet<&str> = kept.iter().copied().collect();
    let expected: Vec<&String> = full.iter().filter(|r| set.contains(node_of(r))).collect();
    assert_eq!(coarse.len(), kept.len() * samples);
    assert_eq!(expected.len(), coarse.len());
    for (i, (e, c)) in expected.iter().zip(coarse).enumerate() {
        assert_eq!(*e, c, "row {i}");
    }
    // the points of one sample, in point order
    let first: Vec<&str> = coarse.iter().take(kept.len()).map(|r| node_of(r)).collect();
    assert_eq!(first, kept);
}

#[test]
fn a_subset_with_a_stride_writes_the_full_runs_rows_of_its_points() {
    let keys = "nodes = [\"cable\", \"payload\"]\ninterior_stride = 5";
    let mut coarse = with_output_keys("falling-5kg", keys);
    let mut full = common::load("falling-5kg");
    for s in [&mut full, &mut coarse] {
        s.solver.t_end = 0.5;
        s.output.shape_times = vec![0.0, 0.25, 0.5];
    }
    let (a, b) = full_and_coarse(&full, &coarse, true);
    let samples = a.len() / full.points.len();
    assert_eq!(samples, 51);
    // the cable's ends (pin, payload) and cable[k] for k a multiple of 5
    let kept = [
        "pin",
        "payload",
        "cable[5]",
        "cable[10]",
        "cable[15]",
        "cable[20]",
    ];
    check_rows(&a, &b, &kept, samples);
}

#[test]
fn a_subset_of_a_body_run_leaves_orbital_csv_whole() {
    // an attachment and one interior node, named explicitly; the stride
    // does not touch a named interior node
    let keys = "nodes = [\"tether[7]\", \"sat.boom\"]\ninterior_stride = 2";
    let mut coarse = with_output_keys("tethered-satellite-body-frame", keys);
    let mut full = common::load("tethered-satellite-body-frame");
    for s in [&mut full, &mut coarse] {
        s.solver.t_end = 60.0;
        s.output.shape_times.clear();
    }
    let (a, b) = full_and_coarse(&full, &coarse, false);
    let samples = a.len() / full.points.len();
    assert_eq!(samples, 7);
    check_rows(&a, &b, &["sat.boom", "tether[7]"], samples);
}
