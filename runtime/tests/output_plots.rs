//! Plots: PNG/SVG files exist and are real images, for completed and
//! diverged runs, in 2-D and 3-D, with text drawn from the embedded font only.

mod output_common;

use std::fs;
use std::path::Path;

use output_common::{diverged, record};
use tros_runtime::output::{write_run, OutputOptions};

/// Width and height from a PNG's signature and IHDR chunk.
fn png_size(path: &Path) -> (u32, u32, usize) {
    let bytes = fs::read(path).unwrap();
    assert!(bytes.len() > 24, "{} is too short", path.display());
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is not a PNG",
        path.display()
    );
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    (be(16), be(20), bytes.len())
}

fn with_plots(shape_times: Vec<f64>) -> OutputOptions {
    OutputOptions {
        plots: true,
        shape_times,
        nodes: None,
    }
}

fn check_plots(dir: &Path, files: &[std::path::PathBuf], dims: usize) {
    for stem in ["coordinates", "shapes", "energy"] {
        let png = dir.join(format!("{stem}.png"));
        let svg = dir.join(format!("{stem}.svg"));
        assert!(
            files.contains(&png) && files.contains(&svg),
            "{stem} not listed"
        );
        let (w, h, len) = png_size(&png);
        assert!(
            (1000..=1800).contains(&w) && (700..=1200).contains(&h),
            "{stem}: {w}×{h}"
        );
        // A blank 1200×800 PNG compresses to a few hundred bytes; axes, text
        // and curves take tens of kilobytes.
        assert!(len > 20_000, "{stem}.png is only {len} bytes");
        let text = fs::read_to_string(&svg).unwrap();
        assert!(text.starts_with("<svg"), "{stem}.svg");
        assert!(
            text.contains("t (s)") || stem == "shapes",
            "{stem}.svg lacks the time axis title"
        );
        assert!(
            text.contains("(m)") || stem == "energy",
            "{stem}.svg lacks a length axis title"
        );
    }
    let shapes = fs::read_to_string(dir.join("shapes.svg")).unwrap();
    if dims == 3 {
        assert!(shapes.contains("z (m)"));
    }
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let listed: Vec<String> = summary["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap().to_string())
        .collect();
    assert!(listed.iter().any(|f| f == "shapes.png"));
    for f in &listed {
        assert!(dir.join(f).is_file(), "{f} listed but missing");
    }
}

#[test]
fn plots_are_valid_images_2d_and_3d() {
    // (fonts: see output_fonts.rs, which proves no system font is used)
    for dims in [2, 3] {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        let w = write_run(
            &record(dims),
            &dir,
            &with_plots(vec![0.0, 1.0, 2.0, 3.0, 4.0]),
        )
        .unwrap();
        check_plots(&dir, &w.files, dims);
        // keep one for looking at: TROS_KEEP_PLOTS=/some/dir
        if let Ok(keep) = std::env::var("TROS_KEEP_PLOTS") {
            let to = Path::new(&keep).join(format!("{dims}d"));
            let _ = fs::remove_dir_all(&to);
            fs::create_dir_all(to.parent().unwrap()).unwrap();
            fs::rename(&dir, &to).unwrap();
        }
    }
}

#[test]
fn diverged_run_is_plotted_too() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let w = write_run(&diverged(2), &dir, &with_plots(vec![])).unwrap();
    check_plots(&dir, &w.files, 2);
    let svg = fs::read_to_string(dir.join("coordinates.svg")).unwrap();
    assert!(svg.contains("diverged at t = 2.005 s"));
}

#[test]
fn empty_record_still_plots() {
    let mut rec = record(2);
    rec.samples.clear();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    write_run(&rec, &dir, &with_plots(vec![1.0])).unwrap();
    for stem in ["coordinates", "shapes", "energy"] {
        png_size(&dir.join(format!("{stem}.png")));
    }
}

#[test]
fn shape_legend_names_the_nearest_samples() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    // 1.234 → the sample at 1.23; 9 is past the end → the last, 4 s; 4.0 twice → once
    write_run(&record(2), &dir, &with_plots(vec![1.234, 9.0, 4.0])).unwrap();
    let svg = fs::read_to_string(dir.join("shapes.svg")).unwrap();
    assert!(svg.contains("t = 1.23 s"), "no t = 1.23 s in the legend");
    assert_eq!(svg.matches("t = 4 s").count(), 1);
    assert!(!svg.contains("t = 9"));
}

#[test]
fn without_element_ends_points_are_joined_in_record_order() {
    let mut rec = record(2);
    rec.element_ends.clear();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let w = write_run(&rec, &dir, &with_plots(vec![2.0])).unwrap();
    check_plots(&dir, &w.files, 2);
    // one shape, one legend entry
    let svg = fs::read_to_string(dir.join("shapes.svg")).unwrap();
    assert_eq!(svg.matches("t = 2 s").count(), 1);
}
