//! Atomic writing: a complete output folder or none, never half of one.

mod output_common;

use std::fs;
use std::path::Path;

use output_common::record;
use tros_runtime::output::{write_run, OutputError, OutputOptions};

fn opts() -> OutputOptions {
    OutputOptions {
        plots: false,
        shape_times: vec![],
        nodes: None,
    }
}

fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn parent_is_a_regular_file_fails_cleanly() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("not-a-dir");
    fs::write(&file, "x").unwrap();
    let err = write_run(&record(2), &file.join("run"), &opts()).unwrap_err();
    assert!(matches!(err, OutputError::Io { .. }), "{err:?}");
    assert!(!err.to_string().is_empty());
    assert_eq!(entries(tmp.path()), ["not-a-dir"]);
    assert_eq!(fs::read_to_string(&file).unwrap(), "x");
}

#[test]
fn destination_that_is_a_file_is_refused_and_kept() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("run");
    fs::write(&file, "keep me").unwrap();
    let err = write_run(&record(2), &file, &opts()).unwrap_err();
    assert!(matches!(err, OutputError::Destination { .. }), "{err}");
    assert_eq!(entries(tmp.path()), ["run"]);
    assert_eq!(fs::read_to_string(&file).unwrap(), "keep me");
}

#[test]
fn previous_output_is_replaced_on_success() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    fs::create_dir(&dir).unwrap();
    fs::write(dir.join("stale.txt"), "old").unwrap();
    fs::write(dir.join("nodes.csv"), "old").unwrap();
    write_run(&record(2), &dir, &opts()).unwrap();
    assert_eq!(
        entries(&dir),
        ["elements.csv", "energy.csv", "nodes.csv", "summary.json"]
    );
    assert_ne!(fs::read_to_string(dir.join("nodes.csv")).unwrap(), "old");
    // nothing but the output folder remains next to it
    assert_eq!(entries(tmp.path()), ["run"]);
}

#[test]
fn previous_output_is_untouched_on_failure() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    fs::create_dir(&dir).unwrap();
    fs::write(dir.join("nodes.csv"), "old").unwrap();
    let mut bad = record(2);
    bad.samples[7].positions.pop(); // a sample one coordinate short
    let err = write_run(&bad, &dir, &opts()).unwrap_err();
    assert!(matches!(err, OutputError::InvalidRecord(_)), "{err}");
    assert!(err.to_string().contains("t = 0.07"), "{err}");
    assert_eq!(entries(&dir), ["nodes.csv"]);
    assert_eq!(fs::read_to_string(dir.join("nodes.csv")).unwrap(), "old");
    assert_eq!(entries(tmp.path()), ["run"]);

    let mut bad = record(2);
    bad.element_ends[1] = (1, 3); // there is no point 3
    let err = write_run(&bad, &dir, &opts()).unwrap_err();
    assert!(err.to_string().contains("e1"), "{err}");
    assert_eq!(entries(tmp.path()), ["run"]);
}

#[test]
fn stale_temporary_folder_is_cleared() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let stale = tmp.path().join(format!("run.tmp-{}", std::process::id()));
    fs::create_dir(&stale).unwrap();
    fs::write(stale.join("junk"), "x").unwrap();
    write_run(&record(2), &dir, &opts()).unwrap();
    assert_eq!(entries(tmp.path()), ["run"]);
    assert!(!dir.join("junk").exists());
}

#[test]
fn missing_parents_are_created() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("a/b/run");
    let w = write_run(&record(3), &dir, &opts()).unwrap();
    assert!(w.files.iter().all(|f| f.starts_with(&dir) && f.is_file()));
    assert_eq!(entries(&tmp.path().join("a/b")), ["run"]);
}
