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
