//! The equations report and its LaTeX printer.
#![cfg(feature = "report")]

mod common;

use common::*;
use tros_codegen::report::{latex_number, LatexPrinter};
use tros_codegen::{equations_markdown, Graph};
use tros_spec::Law;

#[test]
fn latex_of_expressions() {
    let mut g = Graph::new();
    let x = g.symbol("qa0");
    let y = g.symbol("qb1");
    let d = g.sub(y, x);
    let s = g.powi(d, 2);
    let l = g.sqrt(s);
    let c = g.constant(2.4e5);
    let n = g.mul(c, l);
    let q = g.div(n, x);
    let r = g.relu(q);
    let p = LatexPrinter::new(&g);
    assert_eq!(p.latex(l), "\\sqrt{\\left(q_{b,2} - q_{a,1}\\right)^{2}}");
    assert_eq!(p.latex(r), "\\max\\left(240000 \\, \\frac{\\sqrt{\\left(q_{b,2} - q_{a,1}\\right)^{2}}}{q_{a,1}}, 0\\right)");
    assert_eq!(latex_number(1e-300), "1 \\cdot 10^{-300}");
    assert_eq!(latex_number(2.5e20), "2.5 \\cdot 10^{20}");
    assert_eq!(latex_number(0.1), "0.1");
    assert_eq!(latex_number(-0.5), "-0.5");
}

#[test]
fn report_lists_every_kind_with_its_equations() {
    let sys = towing(5, Law::TensionOnly);
    let md = equations_markdown(&sys);
    assert!(md.starts_with("# Equations of `towing`"));
    assert!(md.contains(&sys.spec_hash));
    let ir = tros_codegen::compile(&sys);
    assert_eq!(
        md.matches("\n### ").count(),
        ir.elements.len() + ir.points.len(),
        "one section per kind"
    );
    assert!(md.contains("$$ N = "), "tension");
    assert!(md.contains("$$ L = \\sqrt{"), "length");
    assert!(md.contains("\\max\\left("), "tension-only law");
    assert!(md.contains("$$ M_{11} = 7000"), "tug mass block");
    std::fs::write(std::env::temp_dir().join("tros-report-towing.md"), &md).ok();
    assert!(
        md.contains("$$ V_P = 10000 \\, q_{1} $$"),
        "external potential −P·x of the tug"
    );
    assert_eq!(md, equations_markdown(&sys), "deterministic");
}
