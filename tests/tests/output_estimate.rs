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
                nodes: None,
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

/// With nodes.csv coarsened (`[output] nodes` naming each declared node and
/// the first tether, `interior_stride = 3`) the estimate follows: the same
/// bounds against what such a run writes.
#[test]
fn estimate_of_a_coarsened_nodes_csv_is_within_1_to_1_6_of_what_is_written() {
    use tros_spec::{NodeRef, NodeSelection, PointOrigin};
    for path in common::bundled_specs() {
        let mut system = tros_spec::load(&path).unwrap();
        system.solver.t_end = (system.output.interval * 60.0).min(system.solver.t_end);
        system.output.shape_times.clear();
        let mut names: Vec<NodeRef> = (0..system.points.len())
            .filter(|&p| system.points[p].origin == PointOrigin::Node)
            .map(NodeRef::Point)
            .collect();
        names.push(NodeRef::Tether(0));
        system.output.nodes = NodeSelection {
            names: Some(names),
            interior_stride: 3,
        };
        let points = system.output.nodes.points(&system);
        assert!(
            points.len() < system.points.len(),
            "{}: the selection keeps every point",
            system.name
        );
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
                nodes: Some(points.clone()),
            },
        )
        .unwrap();
        let size = |name: &str| std::fs::metadata(out.join(name)).unwrap().len();
        let bytes: u64 = written
            .files
            .iter()
            .filter(|f| f.extension().is_some_and(|e| e == "csv"))
            .map(|f| std::fs::metadata(f).unwrap().len())
            .sum();
        let n = record.samples.len() as u64;
        let e = estimate(&system, n);
        if system.deployers.is_empty() {
            assert_eq!(e.node_points, points.len() as u64);
        } else {
            // A deploying tether's selected nodes count at the share of
            // them deployed on average over the run.
            assert!(e.node_points <= points.len() as u64);
        }
        let ratio = e.bytes as f64 / bytes as f64;
        let node_ratio = e.node_bytes as f64 / size("nodes.csv") as f64;
        println!(
            "{} coarsened to {} of {} points: ratio {ratio:.2}, nodes.csv {node_ratio:.2}",
            system.name,
            points.len(),
            system.points.len()
        );
        assert!(
            (1.0..=1.6).contains(&ratio) && (1.0..=1.6).contains(&node_ratio),
            "{}: estimate {} B ({} nodes.csv), written {bytes} B ({} nodes.csv)",
            system.name,
            e.bytes,
            e.node_bytes,
            size("nodes.csv")
        );
    }
}
