//! The two bundled tethered-satellite specs describe one system in the two
//! formulations.

use std::path::Path;

#[test]
fn the_two_tethered_satellite_specs_differ_only_in_name_and_formulation() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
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
