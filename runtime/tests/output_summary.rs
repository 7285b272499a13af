//! `summary.json`: parses, and holds what the record says.

mod output_common;

use output_common::{diverged, record, times, EA};
use serde_json::Value;
use tros_runtime::output::{summary_json, write_run, OutputOptions};

/// The written summary, parsed, and its text.
fn written_summary(rec: &tros_runtime::RunRecord) -> (tempfile::TempDir, Value, String) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("out");
    write_run(
        rec,
        &dir,
        &OutputOptions {
            plots: false,
            shape_times: vec![],
            nodes: None,
        },
    )
    .unwrap();
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    (tmp, serde_json::from_str(&text).unwrap(), text)
}

#[test]
fn summary_holds_max_tension_stats_audit_statics_and_files() {
    let rec = record(2);
    let (_tmp, s, text) = written_summary(&rec);
    assert_eq!(s["model"], "swinging-chain");
    assert_eq!(s["outcome"]["status"], "completed");
    assert_eq!(s["n_samples"], 401);

    // e1's tension 2000 · 0.01 (1 − cos t) peaks at t = π: the sample nearest π.
    let mt = &s["max_tension"];
    assert_eq!(mt["element"], "e1");
    let t_near_pi = times()
        .into_iter()
        .min_by(|a, b| {
            (a - std::f64::consts::PI)
                .abs()
                .total_cmp(&(b - std::f64::consts::PI).abs())
        })
        .unwrap();
    assert_eq!(mt["t"].as_f64().unwrap(), t_near_pi);
    let expected = EA[1] * 0.01 * (1.0 - t_near_pi.cos());
    // serde_json's default parser may be an ulp off; the in-memory value is exact
    assert_eq!(
        summary_json(&rec)["max_tension"]["tension"].as_f64(),
        Some(expected)
    );
    assert!((mt["tension"].as_f64().unwrap() - expected).abs() <= 2.0 * f64::EPSILON * expected);
    assert!((expected - 40.0).abs() < 40.0 * 1e-5);

    let st = &s["integrator"];
    assert_eq!(st["accepted_steps"], 1234);
    assert_eq!(st["rejected_steps"], 56);
    assert_eq!(st["rhs_evaluations"], 7890);
    assert_eq!(st["events_located"], 3);
    assert_eq!(st["smallest_step"].as_f64(), Some(1e-7));
    assert_eq!(st["largest_step"].as_f64(), Some(2.5e-3));
    assert_eq!(st["wall_time_s"].as_f64(), Some(0.125));

    let a = &s["energy_audit"];
    assert_eq!(a["initial_total"].as_f64(), Some(rec.samples[0].total()));
    assert_eq!(a["max_abs_drift"].as_f64(), Some(3e-9));
    assert_eq!(a["max_drift_time"].as_f64(), Some(1.5));
    assert_eq!(a["relative_to_peak_kinetic"].as_f64(), Some(1e-9));
    assert_eq!(a["final_drift"].as_f64(), Some(-1e-9));

    assert_eq!(s["statics"]["iterations"], 4);
    assert_eq!(s["statics"]["held"][0], "pin");

    let files: Vec<&str> = s["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    assert_eq!(
        files,
        ["nodes.csv", "elements.csv", "energy.csv", "summary.json"]
    );

    // the written summary is summary_json plus the file list, digit for digit
    let mut direct = summary_json(&rec);
    direct
        .as_object_mut()
        .unwrap()
        .insert("files".into(), s["files"].clone());
    assert_eq!(serde_json::to_string_pretty(&direct).unwrap() + "\n", text);
}

#[test]
fn diverged_run_is_written_with_its_status_and_samples() {
    let rec = diverged(2);
    let (tmp, s, _) = written_summary(&rec);
    let o = &s["outcome"];
    assert_eq!(o["status"], "diverged");
    assert_eq!(o["t"].as_f64(), Some(2.005));
    assert_eq!(o["point"], "tip");
    assert_eq!(o["reason"], "state is not finite");
    assert_eq!(s["n_samples"], 201);
    assert_eq!(s["t_last"].as_f64(), Some(2.0));
    // non-finite values reach the CSV as NaN / inf and read back as such
    let mut rdr = csv::Reader::from_path(tmp.path().join("out/nodes.csv")).unwrap();
    let rows: Vec<csv::StringRecord> = rdr.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 201 * 3);
    let tip_last = &rows[rows.len() - 1];
    assert_eq!(&tip_last[1], "tip");
    assert!(tip_last[2].parse::<f64>().unwrap().is_nan());
    assert_eq!(tip_last[5].parse::<f64>().unwrap(), f64::INFINITY);
}

#[test]
fn no_samples_no_elements_gives_null_max_tension() {
    let mut rec = record(2);
    rec.samples.clear();
    let s = summary_json(&rec);
    assert!(s["max_tension"].is_null());
    assert!(s["t_first"].is_null());
    rec = record(2);
    rec.element_names.clear();
    rec.element_ends.clear();
    for smp in &mut rec.samples {
        smp.elements.clear();
    }
    assert!(summary_json(&rec)["max_tension"].is_null());
}
