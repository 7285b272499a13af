//! The `tros` binary end to end: run a bundled spec (shortened), check that
//! every output exists and parses; bad specs and other subcommands.

use std::path::{Path, PathBuf};
use std::process::Command;

fn tros() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tros"))
}

fn bundled(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../model-spec/models/{name}.toml"))
}

/// A copy of a bundled spec with a shorter end time (so it is interpreted:
/// its text differs from the compiled one).
fn shortened(dir: &Path, name: &str, t_end: &str) -> PathBuf {
    let text = std::fs::read_to_string(bundled(name)).unwrap();
    let mut out = String::new();
    for line in text.lines() {
        if line.trim_start().starts_with("t_end") {
            out.push_str(&format!("t_end = {t_end}\n"));
        } else if line.trim_start().starts_with("shape_times") {
            // The bundled shape times lie beyond the shortened end.
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, out).unwrap();
    p
}

#[test]
fn run_writes_every_output_and_they_parse() {
    let dir = tempfile::tempdir().unwrap();
    let spec = shortened(dir.path(), "falling-5kg", "0.5");
    let out = dir.path().join("result");
    let o = tros()
        .args([
            "run",
            spec.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "tros run failed: {stderr}");
    assert!(
        stderr.contains("interpreting"),
        "a changed spec must say it is interpreted: {stderr}"
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.lines().last().unwrap().ends_with("result"),
        "{stdout}"
    );

    let read = |f: &str| csv::Reader::from_path(out.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    let mut nodes = read("nodes.csv");
    assert_eq!(
        nodes.headers().unwrap(),
        vec!["t", "node", "x", "y", "z", "vx", "vy", "vz"]
    );
    let rows: Vec<csv::StringRecord> = nodes.records().map(|r| r.unwrap()).collect();
    // 23 points (pin, payload, 21 interior) at every output time.
    let times: std::collections::BTreeSet<String> = rows.iter().map(|r| r[0].to_string()).collect();
    assert_eq!(rows.len(), times.len() * 23);
    assert!(
        rows.iter().any(|r| &r[1] == "pin"),
        "anchors appear in nodes.csv"
    );
    assert!(rows.iter().any(|r| &r[1] == "cable[21]"));
    for r in &rows {
        for c in [0, 2, 3, 4, 5, 6, 7] {
            r[c].parse::<f64>().unwrap();
        }
    }
    let mut el = read("elements.csv");
    assert_eq!(
        el.headers().unwrap(),
        vec!["t", "element", "tension", "length", "strain"]
    );
    assert_eq!(el.records().count(), times.len() * 22);
    let mut en = read("energy.csv");
    assert_eq!(
        en.headers().unwrap(),
        vec!["t", "kinetic", "elastic", "gravity", "work", "total"]
    );
    assert_eq!(en.records().count(), times.len());

    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(summary.to_string().contains("accepted"), "{summary}");
    for png in ["coordinates.png", "shapes.png", "energy.png"] {
        let bytes = std::fs::read(out.join(png)).unwrap_or_else(|e| panic!("{png}: {e}"));
        assert!(
            bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 10_000,
            "{png}"
        );
    }
}

#[test]
fn check_reports_errors_with_positions_and_fails() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "[model]\nname = \"bad\"\ndimensions = 2\n[[tether]]\nname = \"t\"\nfrom = \"nowhere\"\nto = \"nothing\"\nelements = 0\nrest_length = -1.0\naxial_stiffness = 1.0\nmass_per_length = 1.0\n[solver]\nt_end = 1.0\n",
    )
    .unwrap();
    let o = tros()
        .args(["check", bad.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    for needle in ["nowhere", "nothing", "elements", "rest_length"] {
        assert!(err.contains(needle), "missing `{needle}` in:\n{err}");
    }
}

#[test]
fn check_list_and_equations_on_bundled_specs() {
    let o = tros()
        .args(["check", bundled("towing").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = tros().arg("list").output().unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    for m in ["falling-5kg", "falling-120kg", "towing"] {
        assert!(s.contains(m), "{m} not listed: {s}");
    }
    let o = tros()
        .args(["equations", bundled("towing").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success());
    let md = String::from_utf8_lossy(&o.stdout);
    assert!(
        md.contains("$$") || md.contains("\\frac"),
        "no LaTeX in the report"
    );
}

#[test]
fn static_solves_the_towing_sag() {
    let o = tros()
        .args(["static", bundled("towing").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("Newton"), "{s}");
}

#[test]
fn solver_overrides_keep_the_compiled_kernels() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = tros()
        .args([
            "run",
            bundled("falling-5kg").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args([
            "--method",
            "dop853",
            "--t-end",
            "0.2",
            "--atol",
            "1e-10",
            "--no-plots",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        !stderr.contains("interpreting"),
        "overrides must not force the interpreter: {stderr}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["t_last"].as_f64(), Some(0.2), "{summary}");

    let o = tros()
        .args([
            "run",
            bundled("falling-5kg").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--atol=-1"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--atol"));
}
