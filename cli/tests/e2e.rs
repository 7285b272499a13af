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
    // Without a body, none of the rigid-body outputs.
    for f in [
        "body.csv",
        "orbital.csv",
        "libration.csv",
        "orbital-shape.png",
        "libration.png",
    ] {
        assert!(!out.join(f).exists(), "{f} written for a point model");
    }
    assert!(summary.get("momentum_audit").is_none(), "{summary}");
    assert!(!stdout.contains("momentum"), "{stdout}");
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

/// A CSV file as its header and rows.
fn table(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let header = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(String::from).collect())
        .collect();
    (header, rows)
}

fn num(s: &str) -> f64 {
    s.parse::<f64>()
        .unwrap_or_else(|e| panic!("`{s}` is not a number: {e}"))
}

fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column `{name}` in {header:?}"))
}

/// Run a bundled spec with `--t-end`; returns the output folder and stdout.
fn run_bundled(dir: &Path, name: &str, t_end: &str) -> (PathBuf, String) {
    let out = dir.join(name);
    let o = tros()
        .args([
            "run",
            bundled(name).to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--t-end",
            t_end,
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "tros run {name} failed: {stderr}");
    (out, String::from_utf8_lossy(&o.stdout).into_owned())
}

#[test]
fn body_run_writes_orbital_frame_attitude_momentum_and_libration() {
    use tros_spec::attitude::{
        apply_transpose, euler_matrix, norm, orbit_rate, orbital_axes, quaternion_matrix,
    };
    let dir = tempfile::tempdir().unwrap();
    let (out, stdout) = run_bundled(dir.path(), "tethered-satellite-body-frame", "60");
    let momentum_line = stdout
        .lines()
        .find(|l| l.starts_with("momentum"))
        .unwrap_or_else(|| panic!("no momentum line in:\n{stdout}"));
    assert!(momentum_line.contains("|ΔH|/|H|"), "{momentum_line}");

    // body.csv: one row per output time.
    let (bh, body) = table(&out.join("body.csv"));
    assert_eq!(
        bh,
        [
            "t",
            "x",
            "y",
            "z",
            "vx",
            "vy",
            "vz",
            "q0",
            "q1",
            "q2",
            "q3",
            "theta1_deg",
            "theta2_deg",
            "theta3_deg",
            "omega1",
            "omega2",
            "omega3",
            "orbital_theta1_deg",
            "orbital_theta2_deg",
            "orbital_theta3_deg"
        ]
    );
    assert_eq!(body.len(), 7, "t = 0, 10, …, 60");
    let vec3 = |row: &[String], first: usize| -> [f64; 3] {
        [num(&row[first]), num(&row[first + 1]), num(&row[first + 2])]
    };
    let mut axes_at = std::collections::HashMap::new();
    for row in &body {
        let nums: Vec<f64> = row.iter().map(|c| num(c)).collect();
        let (r, v) = (vec3(row, 1), vec3(row, 4));
        let q = [nums[7], nums[8], nums[9], nums[10]];
        let qn = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((qn - 1.0).abs() < 1e-12, "|q| = {qn}");
        // the quaternion and the paper's angles describe the same Λ
        let theta = [nums[11], nums[12], nums[13]].map(f64::to_radians);
        let (a, b) = (quaternion_matrix(q), euler_matrix(theta));
        for i in 0..3 {
            for j in 0..3 {
                assert!(
                    (a[i][j] - b[i][j]).abs() < 1e-9,
                    "Λ(q) ≠ Λ(θ) at t = {}",
                    row[0]
                );
            }
        }
        axes_at.insert(row[0].clone(), (r, orbital_axes(r, v).unwrap()));
    }
    // t = 0: aligned with the orbital axes, turning with them at the orbit rate.
    let first: Vec<f64> = body[0].iter().map(|c| num(c)).collect();
    assert_eq!(first[0], 0.0);
    for k in 17..20 {
        assert!(first[k].abs() < 1e-9, "orbital angles at t = 0: {first:?}");
    }
    let rate = orbit_rate(vec3(&body[0], 1), vec3(&body[0], 4));
    assert!((first[16] - rate).abs() < 1e-15 && first[14].abs() < 1e-15 && first[15].abs() < 1e-15);

    // orbital.csv reproduces the inertial positions of nodes.csv.
    let (oh, orbital) = table(&out.join("orbital.csv"));
    assert_eq!(oh, ["t", "node", "radial", "along_track", "cross_track"]);
    let (_, nodes) = table(&out.join("nodes.csv"));
    assert_eq!(orbital.len(), nodes.len());
    assert!(
        orbital.iter().any(|r| r[1] == "sat.boom"),
        "attachments are points too"
    );
    for (o, n) in orbital.iter().zip(&nodes) {
        assert_eq!((&o[0], &o[1]), (&n[0], &n[1]));
        let (r, c) = axes_at[&o[0]];
        let back = apply_transpose(&c, vec3(o, 2));
        let x = vec3(n, 2);
        let err = norm([
            r[0] + back[0] - x[0],
            r[1] + back[1] - x[1],
            r[2] + back[2] - x[2],
        ]);
        assert!(
            err < 1e-6,
            "{} at t = {}: |R + Cᵀ x − X| = {err} m",
            o[1],
            o[0]
        );
    }
    let boom0 = orbital
        .iter()
        .find(|r| r[0] == "0" && r[1] == "sat.boom")
        .unwrap();
    assert!((num(&boom0[2]) + 2.0).abs() < 1e-9 && num(&boom0[3]).abs() < 1e-9);

    // energy.csv: momentum columns; H is conserved in the central field, p
    // turns with the orbit.
    let (eh, energy) = table(&out.join("energy.csv"));
    assert_eq!(
        eh,
        [
            "t", "kinetic", "elastic", "gravity", "work", "total", "px", "py", "pz", "hx", "hy",
            "hz"
        ]
    );
    let p = |row: &[String]| vec3(row, column(&eh, "px"));
    let h = |row: &[String]| vec3(row, column(&eh, "hx"));
    let (h0, p0) = (h(&energy[0]), p(&energy[0]));
    for row in &energy {
        let hi = h(row);
        let dh = norm([hi[0] - h0[0], hi[1] - h0[1], hi[2] - h0[2]]);
        assert!(
            dh / norm(h0) < 1e-9,
            "|ΔH|/|H| = {} at t = {}",
            dh / norm(h0),
            row[0]
        );
    }
    let p_end = p(energy.last().unwrap());
    let turned = (tros_spec::attitude::dot(p0, p_end) / (norm(p0) * norm(p_end))).acos();
    assert!(
        (turned / (rate * 60.0) - 1.0).abs() < 1e-2,
        "p turned {turned} rad in 60 s, the orbit {} rad",
        rate * 60.0
    );

    // summary.json: the momentum audit and the libration range.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let rel = summary["momentum_audit"]["angular"]["relative"]
        .as_f64()
        .unwrap();
    assert!(rel < 1e-9, "{}", summary["momentum_audit"]);
    assert_eq!(summary["libration"][0]["reference"], "nadir");
    assert_eq!(summary["libration"][0]["to"], "payload");

    // libration.csv: released 5° ahead of the local vertical, in the orbit plane.
    let (lh, libration) = table(&out.join("libration.csv"));
    assert_eq!(
        lh,
        [
            "t",
            "tether",
            "in_plane_deg",
            "out_of_plane_deg",
            "length_m"
        ]
    );
    assert_eq!(libration.len(), 7);
    assert_eq!(
        (&libration[0][0][..], &libration[0][1][..]),
        ("0", "tether")
    );
    let l0: Vec<f64> = libration[0][2..].iter().map(|c| num(c)).collect();
    assert!((l0[0] - 5.0).abs() < 1e-9, "in-plane at t = 0: {}", l0[0]);
    assert!(l0[1].abs() < 1e-9, "out-of-plane at t = 0: {}", l0[1]);
    assert!((l0[2] - 1000.0).abs() < 1e-6, "chord at t = 0: {}", l0[2]);
    for row in &libration {
        let (a, b) = (num(&row[2]), num(&row[3]));
        assert!(a > 4.0 && a <= 5.0 + 1e-9 && b.abs() < 1e-6, "{row:?}");
    }

    for png in ["orbital-shape.png", "libration.png"] {
        let bytes = std::fs::read(out.join(png)).unwrap_or_else(|e| panic!("{png}: {e}"));
        assert!(
            bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 10_000,
            "{png}"
        );
    }
    let files: Vec<&str> = summary["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    for f in [
        "body.csv",
        "orbital.csv",
        "libration.csv",
        "orbital-shape.svg",
        "libration.svg",
    ] {
        assert!(files.contains(&f), "{f} not in {files:?}");
    }
}

#[test]
fn body_outputs_agree_between_the_two_formulations() {
    let dir = tempfile::tempdir().unwrap();
    let (a, _) = run_bundled(dir.path(), "tethered-satellite-body-frame", "30");
    let (b, _) = run_bundled(dir.path(), "tethered-satellite-inertial", "30");
    for (file, tol) in [
        ("libration.csv", 1e-6),
        ("orbital.csv", 1e-6),
        ("body.csv", 1e-6),
    ] {
        let (ha, ra) = table(&a.join(file));
        let (hb, rb) = table(&b.join(file));
        assert_eq!(ha, hb, "{file}");
        assert_eq!(ra.len(), rb.len(), "{file}");
        for (x, y) in ra.iter().zip(&rb) {
            for (c, (u, v)) in x.iter().zip(y).enumerate() {
                match (u.parse::<f64>(), v.parse::<f64>()) {
                    (Ok(u), Ok(v)) => assert!(
                        (u - v).abs() <= tol * (1.0 + u.abs()),
                        "{file} column {}: {u} vs {v}",
                        ha[c]
                    ),
                    _ => assert_eq!(u, v, "{file}"),
                }
            }
        }
    }
}
