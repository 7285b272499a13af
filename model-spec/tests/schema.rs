//! `schema.json` is the committed JSON Schema of the format; it must match
//! `json_schema()`, and its properties must be exactly the keys the parser
//! accepts.

use std::path::Path;

const SCHEMA_FILE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/schema.json");

#[test]
fn committed_schema_is_current() {
    let fresh = tros_spec::json_schema();
    if std::env::var_os("UPDATE_SCHEMA").is_some() {
        std::fs::write(SCHEMA_FILE, &fresh).unwrap();
        return;
    }
    let committed = std::fs::read_to_string(Path::new(SCHEMA_FILE)).unwrap_or_default();
    assert!(
        committed == fresh,
        "model-spec/schema.json is out of date; regenerate it with\n  UPDATE_SCHEMA=1 cargo test -p tros-spec --test schema"
    );
}

fn schema() -> serde_json::Value {
    serde_json::from_str(&tros_spec::json_schema()).unwrap()
}

/// Property names of a schema object, following a `$ref` if needed.
fn properties(schema: &serde_json::Value, object: &serde_json::Value) -> Vec<String> {
    let mut object = object;
    if let Some(r) = object.get("$ref").and_then(|r| r.as_str()) {
        object = &schema["definitions"][r.trim_start_matches("#/definitions/")];
    }
    if let Some(all) = object.get("allOf") {
        return properties(schema, &all[0]);
    }
    let mut keys: Vec<String> = object["properties"]
        .as_object()
        .unwrap()
        .keys()
        .cloned()
        .collect();
    keys.sort();
    keys
}

/// A spec whose `section` holds only `key`; `array` for `[[section]]`.
fn spec_with(section: &str, array: bool, key: &str) -> String {
    let header = if array {
        format!("[[{section}]]")
    } else {
        format!("[{section}]")
    };
    let mut text = String::new();
    if section != "model" {
        text.push_str("[model]\nname = \"m\"\ndimensions = 2\n");
    }
    text.push_str(&format!("{header}\n{key} = 1\n"));
    text
}

#[test]
fn schema_properties_are_the_accepted_keys() {
    let s = schema();
    let top = properties(&s, &s);
    assert_eq!(
        top,
        [
            "anchor", "body", "force", "gravity", "initial", "model", "node", "output", "solver",
            "tether"
        ]
    );
    for section in &top {
        let prop = &s["properties"][section.as_str()];
        let array = prop.get("type").and_then(|t| t.as_str()) == Some("array");
        let item = if array { &prop["items"] } else { prop };
        let keys = properties(&s, item);
        assert!(!keys.is_empty(), "{section}");
        for key in &keys {
            let text = spec_with(section, array, key);
            let errors = tros_spec::parse(&text, "s.toml").unwrap_err();
            let unknown: Vec<String> = errors
                .errors
                .iter()
                .filter(|e| e.message.starts_with("unknown key"))
                .map(ToString::to_string)
                .collect();
            assert!(
                unknown.is_empty(),
                "{section}.{key} is in the schema but rejected: {unknown:?}"
            );
        }
        // And a key that is not in the schema is rejected.
        let text = spec_with(section, array, "zzz");
        let errors = tros_spec::parse(&text, "s.toml").unwrap_err();
        assert!(
            errors
                .errors
                .iter()
                .any(|e| e.message.starts_with("unknown key") && e.field.ends_with("zzz")),
            "{section}.zzz accepted"
        );
    }
}

#[test]
fn schema_lists_the_enumerated_words() {
    let text = tros_spec::json_schema();
    for word in [
        "\"bilateral\"",
        "\"tension-only\"",
        "\"as-given\"",
        "\"static\"",
        "\"rkf45\"",
        "\"fixed\"",
        "\"body-frame\"",
        "\"euler-angles\"",
        "\"linearised\"",
        "\"orbital\"",
    ] {
        assert!(text.contains(word), "{word}");
    }
}
