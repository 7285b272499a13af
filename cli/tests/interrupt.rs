//! `tros run` under signals, end to end: SIGINT stops after the current
//! step and `tros resume` continues to the same bytes as a run left alone;
//! a second signal aborts at once and still leaves readable tables; a run
//! whose outputs would not fit is refused before anything is created.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn tros() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tros"))
}

fn bundled(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../model-spec/models/{name}.toml"))
}

fn spawn_run(out: &Path, t_end: &str) -> Child {
    spawn(out, t_end, false)
}

fn spawn(out: &Path, t_end: &str, plots: bool) -> Child {
    let mut c = tros();
    c.args(["run", bundled("falling-5kg").to_str().unwrap(), "--quiet"]);
    if !plots {
        c.arg("--no-plots");
    }
    c.args(["--t-end", t_end, "--out", out.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {sig} failed");
}

/// Waits until the run's in-progress folder exists (it is started before the
/// first step) and has been running for `settle`.
fn wait_started(parent: &Path, settle: Duration) {
    let t0 = Instant::now();
    loop {
        let started = std::fs::read_dir(parent)
            .unwrap()
            .any(|e| e.unwrap().file_name().to_string_lossy().contains(".tmp-"));
        if started {
            std::thread::sleep(settle);
            return;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the run never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn without_wall_time(summary: &str) -> String {
    summary
        .lines()
        .filter(|l| !l.contains("wall_time_s"))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn sigint_then_resume_gives_the_bytes_of_an_uninterrupted_run() {
    let tmp = tempfile::tempdir().unwrap();
    let (whole, parts) = (tmp.path().join("whole"), tmp.path().join("parts"));
    let t_end = "20";
    let o = spawn_run(&whole, t_end).wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let child = spawn_run(&parts, t_end);
    wait_started(tmp.path(), Duration::from_millis(400));
    signal(&child, "-INT");
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success(),
        "an interrupted run exits with an error: {stderr}"
    );
    assert!(stderr.contains("tros resume"), "{stderr}");
    // The folder is in place, with the summary of an interrupted run and a
    // checkpoint; nothing in progress is left beside it.
    assert_eq!(entries(tmp.path()), ["parts", "whole"]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(parts.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["outcome"]["status"], "interrupted", "{summary}");
    let t = summary["outcome"]["t"].as_f64().unwrap();
    assert!(t > 0.0 && t < 20.0, "{t}");
    assert_eq!(
        summary["t_last"].as_f64(),
        Some(t),
        "the last sample is the state reached"
    );
    assert!(parts.join("checkpoint.bin").exists());

    let o = tros()
        .args(["resume", parts.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(entries(tmp.path()), ["parts", "whole"]);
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
    assert_eq!(
        without_wall_time(&std::fs::read_to_string(whole.join("summary.json")).unwrap()),
        without_wall_time(&std::fs::read_to_string(parts.join("summary.json")).unwrap())
    );
    // Nothing is left to resume.
    let o = tros()
        .args(["resume", parts.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("checkpoint.bin"));
}

#[test]
fn a_second_signal_aborts_at_once_leaving_whole_rows() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    // With plots: drawing them at the end takes long enough that the second
    // signal, sent right after the first, finds the run still going.
    let mut child = spawn(&out, "2000", true);
    // Long enough for rows to reach the files (flushed every 2 s).
    wait_started(tmp.path(), Duration::from_millis(2600));
    signal(&child, "-INT");
    // Not at once: two SIGINTs pending together are delivered as one. The
    // second goes as soon as the run says it took the first: a fixed wait
    // (100 ms) was at times longer than the stop and its plots took.
    let mut stderr = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut said = String::new();
    while !said.contains("stopping after the current step") {
        use std::io::BufRead;
        let mut line = String::new();
        if stderr.read_line(&mut line).unwrap() == 0 {
            break;
        }
        said.push_str(&line);
    }
    signal(&child, "-INT");
    let t0 = Instant::now();
    std::io::Read::read_to_string(&mut stderr, &mut said).unwrap();
    let status = child.wait().unwrap();
    assert!(
        t0.elapsed() < Duration::from_secs(20),
        "the abort took {:?}",
        t0.elapsed()
    );
    assert_eq!(status.code(), Some(130), "{said}");
    assert_eq!(entries(tmp.path()), ["run"], "the folder is put in place");
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(
        summary.contains("\"interrupted\"") || summary.contains("\"aborted\""),
        "{summary}"
    );
    let nodes = std::fs::read_to_string(out.join("nodes.csv")).unwrap();
    assert!(nodes.ends_with('\n'), "a row was cut");
    let mut rows = 0;
    let mut reader = csv::Reader::from_reader(nodes.as_bytes());
    for r in reader.records() {
        let r = r.unwrap();
        assert_eq!(r.len(), 8);
        for field in [0, 2, 3, 4, 5, 6, 7] {
            r[field].parse::<f64>().unwrap();
        }
        rows += 1;
    }
    assert!(rows > 0, "no rows were written before the abort");
}

#[test]
fn outputs_above_the_limit_are_refused_before_anything_is_made() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("big");
    let o = tros()
        .args([
            "run",
            bundled("falling-5kg").to_str().unwrap(),
            "--t-end",
            "100000",
        ])
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{stderr}");
    for needle in [
        "would take about",
        "interval = 0.01",
        "--max-output",
        "nodes.csv",
    ] {
        assert!(stderr.contains(needle), "`{needle}` missing from: {stderr}");
    }
    assert!(
        entries(tmp.path()).is_empty(),
        "a refused run creates nothing"
    );
    // The limit can be raised (a small run still passes a small limit).
    let o = tros()
        .args([
            "run",
            bundled("falling-5kg").to_str().unwrap(),
            "--t-end",
            "0.05",
            "--no-plots",
        ])
        .args([
            "--max-output",
            "1MB",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = tros()
        .args([
            "run",
            bundled("falling-5kg").to_str().unwrap(),
            "--t-end",
            "0.5",
        ])
        .args([
            "--max-output",
            "10kB",
            "--quiet",
            "--out",
            tmp.path().join("x").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(!tmp.path().join("x").exists());
}

/// A miette report as one line: its frame (`×`, `│`) and its wrapping
/// undone (a line broken after a hyphen is joined without a space).
fn unwrapped(report: &str) -> String {
    let mut out = String::new();
    for line in report.lines() {
        let text = line.trim_start().trim_start_matches(['×', '│']).trim();
        if !(out.is_empty() || out.ends_with('-')) {
            out.push(' ');
        }
        out.push_str(text);
    }
    out
}

/// The refusal names the `[output] interior_stride` that would fit, and a
/// run with it (`--interior-stride K`) passes the same limit and writes
/// only the cable's ends and every K-th interior node to nodes.csv.
#[test]
fn the_refusal_suggests_a_stride_that_fits() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("coarse");
    let run = |extra: &[&str]| {
        tros()
            .args(["run", bundled("falling-5kg").to_str().unwrap()])
            .args(["--t-end", "0.5", "--no-plots", "--quiet"])
            .args(["--max-output", "200kB", "--out", out.to_str().unwrap()])
            .args(extra)
            .output()
            .unwrap()
    };
    let o = run(&[]);
    let stderr = unwrapped(&String::from_utf8_lossy(&o.stderr));
    assert!(!o.status.success(), "{stderr}");
    for needle in ["[output] nodes = [\"payload\"]", "--interior-stride"] {
        assert!(stderr.contains(needle), "`{needle}` missing from: {stderr}");
    }
    // the interval suggested fits too (a copy of the spec with it, run by
    // the interpreter)
    let interval: f64 = stderr
        .split("`[output] interval = ")
        .nth(1)
        .and_then(|s| s.split('`').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no interval suggested in: {stderr}"));
    assert!(interval > 0.01 && interval < 0.02, "{stderr}");
    let text: String = std::fs::read_to_string(bundled("falling-5kg"))
        .unwrap()
        .lines()
        .map(|l| {
            if l.starts_with("interval =") {
                format!("interval = {interval}\n")
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    assert!(text.contains(&format!("\ninterval = {interval}\n")));
    let spec = tmp.path().join("falling-5kg.toml");
    std::fs::write(&spec, text).unwrap();
    let o = tros()
        .args(["run", spec.to_str().unwrap()])
        .args([
            "--t-end",
            "0.5",
            "--no-plots",
            "--quiet",
            "--max-output",
            "200kB",
        ])
        .args(["--out", tmp.path().join("sparse").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let k: usize = stderr
        .split("`[output] interior_stride = ")
        .nth(1)
        .and_then(|s| s.split('`').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no stride suggested in: {stderr}"));
    assert!(k >= 2, "{stderr}");
    assert!(!out.exists(), "a refused run creates nothing");
    let o = run(&["--interior-stride", &k.to_string()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let nodes = std::fs::read_to_string(out.join("nodes.csv")).unwrap();
    let first: Vec<&str> = nodes
        .lines()
        .skip(1)
        .filter(|l| l.starts_with("0,"))
        .map(|l| l.split(',').nth(1).unwrap())
        .collect();
    let mut want = vec!["pin".to_string(), "payload".to_string()];
    want.extend(
        (1..22)
            .filter(|j| j % k == 0)
            .map(|j| format!("cable[{j}]")),
    );
    assert_eq!(first, want);
    // the stride one below does not fit: the suggestion is the smallest
    // (but for the odd byte of names, which 200 kB is far from)
    let o = run(&["--interior-stride", &(k - 1).to_string()]);
    assert!(
        !o.status.success(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = run(&["--interior-stride", "0"]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && stderr.contains("--interior-stride: expected an integer >= 1"),
        "{stderr}"
    );
}
