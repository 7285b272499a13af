//! Every spec in `model-spec/drafts/` (specs waiting for the compiler to
//! support them before they move to `models/`) parses.

use std::path::Path;

#[test]
fn every_draft_parses() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("drafts");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|x| x == "toml") {
            if let Err(e) = tros_spec::load(&path) {
                panic!("{e}");
            }
            n += 1;
        }
    }
    assert!(n >= 2);
}

#[test]
fn the_two_tethered_satellite_drafts_differ_only_in_name_and_formulation() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("drafts");
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
    let a = read("tethered-satellite-body-frame.toml");
    let b = read("tethered-satellite-inertial.toml");
    let normalise = |t: &str| {
        t.replace("tethered-satellite-body-frame", "X")
            .replace("tethered-satellite-inertial", "X")
            .replace("formulation = \"body-frame\"", "formulation = F")
            .replace("formulation = \"inertial\"", "formulation = F")
    };
    assert_eq!(normalise(&a), normalise(&b));
    assert!(a.contains("formulation = \"body-frame\"") && b.contains("formulation = \"inertial\""));
}
