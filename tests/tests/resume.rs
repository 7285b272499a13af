//! Stopping and resuming: a run stopped in the middle of an event-located
//! step (the stop request arrives while the integrator is locating a
//! slack/taut switch) and resumed from its checkpoint writes the same bytes
//! as the run left alone — every table and the summary but its wall time.

mod common;

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use tros_runtime::checkpoint::{Checkpoint, CheckpointMeta, StreamSink, CHECKPOINT_FILE};
use tros_runtime::output::{in_progress_dir, OutputOptions, RunWriter};
use tros_runtime::simulate::{self, RunOptions};
use tros_runtime::{ElementState, Energy, Model, Outcome, Triplets};

/// The compiled kernels, raising `stop` the first time an event function
/// comes out negative: an element went slack inside the trial step being
/// checked, so the stop arrives while that step's kink is being located.
struct StopAtSlack<'a> {
    inner: &'a dyn Model,
    stop: Arc<AtomicBool>,
}

impl Model for StopAtSlack<'_> {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn spec_hash(&self) -> &str {
        self.inner.spec_hash()
    }
    fn dimensions(&self) -> usize {
        self.inner.dimensions()
    }
    fn n_dof(&self) -> usize {
        self.inner.n_dof()
    }
    fn n_points(&self) -> usize {
        self.inner.n_points()
    }
    fn n_elements(&self) -> usize {
        self.inner.n_elements()
    }
    fn n_events(&self) -> usize {
        self.inner.n_events()
    }
    fn forces(&self, q: &[f64], f: &mut [f64]) {
        self.inner.forces(q, f)
    }
    fn accelerations(&self, q: &[f64], v: &[f64], a: &mut [f64]) {
        self.inner.accelerations(q, v, a)
    }
    fn jacobian(&self, q: &[f64], jac: &mut Triplets) {
        self.inner.jacobian(q, jac)
    }
    fn mass_matrix(&self, q: &[f64], m: &mut Triplets) {
        self.inner.mass_matrix(q, m)
    }
    fn energy(&self, q: &[f64], v: &[f64]) -> Energy {
        self.inner.energy(q, v)
    }
    fn element_states(&self, q: &[f64], out: &mut [ElementState]) {
        self.inner.element_states(q, out)
    }
    fn events(&self, q: &[f64], g: &mut [f64]) {
        self.inner.events(q, g);
        // (the unstretched start has g at rounding level, either sign)
        if g.iter().any(|&x| x < -1e-9) {
            self.stop.store(true, Ordering::SeqCst);
        }
    }
    fn event_element(&self, k: usize) -> usize {
        self.inner.event_element(k)
    }
    fn positions(&self, q: &[f64], out: &mut [f64]) {
        self.inner.positions(q, out)
    }
    fn velocities(&self, q: &[f64], v: &[f64], out: &mut [f64]) {
        self.inner.velocities(q, v, out)
    }
}

fn meta(system: &tros_spec::System) -> CheckpointMeta {
    CheckpointMeta {
        tros_version: "test".into(),
        spec_path: system.source.clone(),
        spec_hash: system.spec_hash.clone(),
        model: system.name.clone(),
        backend: "compiled".into(),
        n_coords: system.n_coords,
        n_dof: system.n_dof,
        args: String::new(),
    }
}

fn opts(system: &tros_spec::System) -> OutputOptions {
    OutputOptions {
        plots: false,
        shape_times: system.output.shape_times.clone(),
        nodes: (!system.output.nodes.is_all()).then(|| system.output.nodes.points(system)),
    }
}

/// Runs `model` into `dir` with the stop flag `stop`; returns the outcome.
fn run_into(
    system: &tros_spec::System,
    model: &dyn Model,
    dir: &Path,
    stop: Arc<AtomicBool>,
) -> Outcome {
    let writer = RunWriter::create(dir, &simulate::record_header(system), &opts(system)).unwrap();
    let mut sink = StreamSink {
        writer,
        meta: meta(system),
        checkpoints: 0,
    };
    let ro = RunOptions {
        stop: Some(stop),
        ..RunOptions::default()
    };
    let record = simulate::run_to(
        system,
        model,
        &ro,
        &simulate::integrator_options(system),
        &mut sink,
    )
    .unwrap();
    if record.outcome == Outcome::Completed {
        sink.writer.remove_file(CHECKPOINT_FILE).unwrap();
    }
    sink.writer.finish(&record).unwrap();
    record.outcome
}

fn without_wall_time(summary: &str) -> String {
    summary
        .lines()
        .filter(|l| !l.contains("wall_time_s"))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn a_run_stopped_while_locating_a_kink_resumes_to_the_same_bytes() {
    let system = common::load("falling-5kg-tension-only");
    stopped_and_resumed_writes_the_same_bytes(&system);
}

/// The same with nodes.csv coarsened (`[output] nodes`, `interior_stride`):
/// the resumed writer keeps the checkpoint's subset.
#[test]
fn a_run_with_a_node_subset_resumes_to_the_same_bytes() {
    let mut system = common::load("falling-5kg-tension-only");
    let payload = system.point_index("payload").unwrap();
    system.output.nodes = tros_spec::NodeSelection {
        names: Some(vec![
            tros_spec::NodeRef::Point(payload),
            tros_spec::NodeRef::Tether(0),
        ]),
        interior_stride: 4,
    };
    let rows = stopped_and_resumed_writes_the_same_bytes(&system);
    // pin, payload and cable[4], [8], …, [20] per sample
    let per_sample = 2 + (system.tethers[0].interior.len()) / 4;
    assert_eq!(per_sample, 7);
    assert!(
        rows > 0 && rows.is_multiple_of(per_sample),
        "{rows} nodes.csv rows, not whole samples of {per_sample}"
    );
}

/// Runs `system` whole and stopped at its first slack element then
/// resumed; asserts the tables and summary agree. Returns the data rows of
/// nodes.csv.
fn stopped_and_resumed_writes_the_same_bytes(system: &tros_spec::System) -> usize {
    let system = system.clone();
    let model = common::compiled(&system);
    let tmp = tempfile::tempdir().unwrap();
    let (whole, parts) = (tmp.path().join("whole"), tmp.path().join("parts"));

    let never = Arc::new(AtomicBool::new(false));
    assert_eq!(
        run_into(&system, model.as_ref(), &whole, never),
        Outcome::Completed
    );

    let stop = Arc::new(AtomicBool::new(false));
    let stopping = StopAtSlack {
        inner: model.as_ref(),
        stop: stop.clone(),
    };
    let Outcome::Interrupted { t } = run_into(&system, &stopping, &parts, stop) else {
        panic!("the run should have been interrupted");
    };
    assert!(t > 0.0 && t < system.solver.t_end, "stopped at {t}");
    // It stopped on the located kink: the step ended on an element at its
    // rest length (within the locator's 1e-10 of the step, times the rate).
    let elements = std::fs::read_to_string(parts.join("elements.csv")).unwrap();
    let at_t: Vec<f64> = elements
        .lines()
        .filter(|l| l.split(',').next().and_then(|x| x.parse::<f64>().ok()) == Some(t))
        .map(|l| l.split(',').nth(4).unwrap().parse::<f64>().unwrap())
        .collect();
    assert_eq!(
        at_t.len(),
        system.elements.len(),
        "the last sample is at t = {t}"
    );
    let closest = at_t.iter().fold(f64::INFINITY, |m, s| m.min(s.abs()));
    assert!(
        closest < 1e-9,
        "no element at its rest length at the stop: min |strain| {closest:e}"
    );
    let interrupted = std::fs::read_to_string(parts.join("summary.json")).unwrap();
    assert!(interrupted.contains("\"interrupted\""), "{interrupted}");
    assert!(parts.join(CHECKPOINT_FILE).exists());

    // Resume, as `tros resume` does: the folder goes back to in-progress.
    let checkpoint = Checkpoint::read(&parts).unwrap();
    let tmp_dir = in_progress_dir(&parts).unwrap();
    std::fs::rename(&parts, &tmp_dir).unwrap();
    let writer = RunWriter::resume(
        &parts,
        &tmp_dir,
        &simulate::record_header(&system),
        &opts(&system),
        checkpoint.writer,
    )
    .unwrap();
    let mut sink = StreamSink {
        writer,
        meta: checkpoint.meta,
        checkpoints: 0,
    };
    let record = simulate::resume_to(
        &system,
        model.as_ref(),
        &RunOptions::default(),
        &simulate::integrator_options(&system),
        checkpoint.driver,
        &mut sink,
    )
    .unwrap();
    assert_eq!(record.outcome, Outcome::Completed);
    sink.writer.remove_file(CHECKPOINT_FILE).unwrap();
    sink.writer.finish(&record).unwrap();

    for f in ["nodes.csv", "elements.csv", "energy.csv"] {
        let (a, b) = (
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(parts.join(f)).unwrap(),
        );
        assert!(
            a == b,
            "{f} differs after the resume ({} vs {} bytes)",
            a.len(),
            b.len()
        );
    }
    let (a, b) = (
        std::fs::read_to_string(whole.join("summary.json")).unwrap(),
        std::fs::read_to_string(parts.join("summary.json")).unwrap(),
    );
    assert_eq!(without_wall_time(&a), without_wall_time(&b));
    assert!(!parts.join(CHECKPOINT_FILE).exists());
    std::fs::read_to_string(whole.join("nodes.csv"))
        .unwrap()
        .lines()
        .count()
        - 1
}

#[test]
fn a_checkpoint_from_another_format_is_refused_clearly() {
    let mut bytes = b"TROSCKPT".to_vec();
    bytes.extend_from_slice(&99u32.to_le_bytes());
    bytes.extend_from_slice(&[0; 16]);
    let e = Checkpoint::decode(&bytes).unwrap_err().to_string();
    assert!(e.contains("format 99") && e.contains("reads format"), "{e}");
    let e = Checkpoint::decode(b"hello world, not a checkpoint")
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a tros checkpoint"), "{e}");
    let mut damaged = b"TROSCKPT".to_vec();
    damaged.extend_from_slice(&tros_runtime::checkpoint::CHECKPOINT_VERSION.to_le_bytes());
    damaged.extend_from_slice(&[0xff; 5]);
    let e = Checkpoint::decode(&damaged).unwrap_err().to_string();
    assert!(e.contains("damaged"), "{e}");
}
