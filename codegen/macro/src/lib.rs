//! `model!("path/to/spec.toml")`: a thin proc macro over `tros-codegen` (in progress).
use proc_macro::TokenStream;

#[proc_macro]
pub fn model(input: TokenStream) -> TokenStream {
    input
}
