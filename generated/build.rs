//! Compiles every `model-spec/models/*.toml` (sorted by file name) into
//! `$OUT_DIR/<module>.rs` with tros-codegen, and writes `$OUT_DIR/registry.rs`
//! with one module per model and the `models()` table. A spec that fails to
//! parse fails the build with its errors (file:line:column: field: message).

use std::path::{Path, PathBuf};
use std::{env, fs};

/// Rust module name of a model: non-identifier characters become `_`, and a
/// leading digit (or a keyword) gets an `m_` prefix.
fn module_name(model: &str) -> String {
    let mut s: String = model
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    const KEYWORDS: &[&str] = &[
        "as", "async", "await", "box", "break", "const", "continue", "crate", "do", "dyn", "else",
        "enum", "extern", "false", "final", "fn", "for", "gen", "if", "impl", "in", "let", "loop",
        "macro", "match", "mod", "move", "mut", "override", "priv", "pub", "ref", "return", "self",
        "static", "struct", "super", "trait", "true", "try", "type", "typeof", "unsafe", "unsized",
        "use", "virtual", "where", "while", "yield", "_",
    ];
    if s.is_empty() || s.starts_with(|c: char| c.is_ascii_digit()) || KEYWORDS.contains(&s.as_str())
    {
        s.insert_str(0, "m_");
    }
    s
}

fn rerun_for_dir(dir: &Path) {
    println!("cargo:rerun-if-changed={}", dir.display());
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    let mut paths: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    paths.sort();
    for p in paths {
        if p.is_dir() {
            rerun_for_dir(&p);
        } else if p.extension().is_some_and(|e| e == "rs") {
            println!("cargo:rerun-if-changed={}", p.display());
        }
    }
}

fn main() {
    let manifest = PathBuf::from(env::var("CARGO_MANIFEST_DIR").expect("CARGO_MANIFEST_DIR"));
    let out = PathBuf::from(env::var("OUT_DIR").expect("OUT_DIR"));
    let models = manifest.join("../model-spec/models");
    // The directory itself: a new or removed spec reruns the script.
    println!("cargo:rerun-if-changed={}", models.display());
    rerun_for_dir(&manifest.join("../codegen/src"));

    let mut specs: Vec<PathBuf> = match fs::read_dir(&models) {
        Ok(entries) => entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect(),
        Err(e) => {
            println!("cargo:warning=no model directory {}: {e}", models.display());
            Vec::new()
        }
    };
    specs.sort();

    let mut modules = String::new();
    let mut entries = String::new();
    let mut seen: Vec<String> = Vec::new();
    let mut failed = false;
    for path in &specs {
        println!("cargo:rerun-if-changed={}", path.display());
        let file_name = path
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default();
        // A workspace-relative name keeps headers and messages machine-independent.
        let shown = format!("model-spec/models/{file_name}");
        let text = match fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("{shown}: cannot read the spec: {e}");
                failed = true;
                continue;
            }
        };
        let system = match tros_spec::parse(&text, &shown) {
            Ok(s) => s,
            Err(errors) => {
                eprintln!("{errors}");
                failed = true;
                continue;
            }
        };
        let module = module_name(&system.name);
        if seen.contains(&module) {
            eprintln!(
                "{shown}: model name `{}` collides with another model's module `{module}`",
                system.name
            );
            failed = true;
            continue;
        }
        seen.push(module.clone());
        let code = tros_codegen::emit_file(&system);
        let target = out.join(format!("{module}.rs"));
        // Write only on change, so unchanged kernels keep their timestamps.
        if fs::read_to_string(&target).ok().as_deref() != Some(code.as_str()) {
            fs::write(&target, &code).expect("write generated kernels");
        }
        modules.push_str(&format!(
            "/// Kernels of `{name}` ({shown}).\npub mod {module} {{\n    include!(concat!(env!(\"OUT_DIR\"), \"/{module}.rs\"));\n}}\n",
            name = system.name
        ));
        entries.push_str(&format!(
            "    ModelEntry {{ name: {name:?}, spec_hash: {hash:?}, source: {shown:?}, make: || Box::new({module}::Kernels) }},\n",
            name = system.name,
            hash = system.spec_hash,
        ));
    }
    if failed {
        eprintln!("tros-generated: some model specs are invalid (see above)");
        std::process::exit(1);
    }
    let registry = format!(
        "{modules}\n/// Every bundled model, sorted by spec file name.\npub fn models() -> &'static [ModelEntry] {{\n    &[\n{entries}    ]\n}}\n"
    );
    fs::write(out.join("registry.rs"), registry).expect("write registry");
}
