//! `model!("path/to/spec.toml")`: compiles a tros spec into kernels inside the
//! calling crate. The path is relative to the calling crate's
//! `CARGO_MANIFEST_DIR`. Expands to the items of `tros_codegen::emit_tokens`
//! (`pub struct Kernels;` and its `tros_runtime::Model` impl) plus an
//! `include_bytes!` of the spec so that editing it recompiles the crate. A
//! spec with errors expands to one `compile_error!` per error, each naming
//! `file:line:column: field: message`.

use std::path::{Path, PathBuf};

use proc_macro2::TokenStream;
use quote::quote;
use syn::LitStr;

#[proc_macro]
pub fn model(input: proc_macro::TokenStream) -> proc_macro::TokenStream {
    let lit = match syn::parse::<LitStr>(input) {
        Ok(l) => l,
        Err(e) => return e.to_compile_error().into(),
    };
    let dir = std::env::var("CARGO_MANIFEST_DIR")
        .map(PathBuf::from)
        .unwrap_or_default();
    expand(&lit, &dir).into()
}

/// The expansion for spec path `lit` relative to `manifest_dir`.
fn expand(lit: &LitStr, manifest_dir: &Path) -> TokenStream {
    let rel = lit.value();
    let path = manifest_dir.join(&rel);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) => {
            let msg = format!("{}: cannot read the spec: {e}", path.display());
            return quote::quote_spanned!(lit.span() => ::core::compile_error!(#msg););
        }
    };
    match tros_spec::parse(&text, &rel) {
        Ok(system) => {
            let items = tros_codegen::emit_tokens(&tros_codegen::compile(&system));
            let tracked = path.display().to_string();
            quote! {
                // Makes the spec a dependency of the crate: edits recompile.
                const _: &[u8] = include_bytes!(#tracked);
                #items
            }
        }
        Err(errors) => errors
            .errors
            .iter()
            .map(|e| {
                let msg = e.to_string();
                quote::quote_spanned!(lit.span() => ::core::compile_error!(#msg);)
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lit(s: &str) -> LitStr {
        LitStr::new(s, proc_macro2::Span::call_site())
    }

    #[test]
    fn spec_errors_become_one_compile_error_each() {
        let dir = std::env::temp_dir().join(format!("tros-macro-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("bad.toml"),
            "[model]\nname = \"bad\"\ndimensions = 4\n\n[[node]]\nname = \"n\"\nmass = -1.0\nposition = [0.0, 0.0]\n",
        )
        .unwrap();
        let out = expand(&lit("bad.toml"), &dir).to_string();
        let n = out.matches("compile_error").count();
        assert!(n >= 2, "one compile_error per spec error: {out}");
        assert!(
            out.contains("bad.toml:3:"),
            "messages name file:line:column: {out}"
        );
        assert!(!out.contains("Kernels"));
        let missing = expand(&lit("missing.toml"), &dir).to_string();
        assert!(missing.contains("compile_error") && missing.contains("cannot read the spec"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
