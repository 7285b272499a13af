//! Emission of a deploying tether's exit element ([`crate::lower::ExitKernel`]):
//! one instance, on the newest material node (the far end while none is
//! deployed), its rest length `l₁` read from the state, and the methods a
//! deploying model adds to the `Model` trait (`coordinate_rates`,
//! `n_coords`, `exit_state`).

use proc_macro2::TokenStream;
use quote::quote;

use crate::emit::{accumulate, usize_lit, Body};
use crate::lower::ModelIr;

/// The exit element's code in each method, empty without a deployer.
#[derive(Default)]
pub(crate) struct ExitCode {
    pub forces: TokenStream,
    pub jacobian: TokenStream,
    pub energy: TokenStream,
    pub states: TokenStream,
    pub events: TokenStream,
    pub methods: TokenStream,
}

/// `qa<i>` → `q[a + i]`, `qe<i>` → `q[e + i]` (a deployer at a node),
/// `exit_l` → the exit rest length slot.
fn exit_load(name: &str) -> TokenStream {
    if name == "exit_l" {
        return quote!(q[q.len() - 2]);
    }
    let i: usize = name[2..].parse().expect("symbol index");
    let base = if name.starts_with("qe") {
        quote!(e)
    } else {
        quote!(a)
    };
    let ix = crate::emit::index(base, i);
    quote!(q[#ix])
}

/// Global dof of the exit kernel's local coordinate `i`: the node's
/// (`a`), then `E`'s (`e`).
fn exit_dof(i: usize, dim: usize) -> TokenStream {
    if i < dim {
        crate::emit::index(quote!(a), i)
    } else {
        crate::emit::index(quote!(e), i - dim)
    }
}

pub(crate) fn exit_code(ir: &ModelIr) -> ExitCode {
    let Some(d) = &ir.deploy else {
        return ExitCode::default();
    };
    let g = &ir.graph;
    let k = &d.exit;
    let dim = ir.dimensions;
    let (first, far, dl) = (usize_lit(d.first_dof), usize_lit(d.far_dof), usize_lit(dim));
    // The exit element's node: the newest material node, or the far end;
    // `E`'s dof for a deployer at a node.
    let e_dof = d.exit_dof.map(|e| {
        let e = usize_lit(e);
        quote!(let e = #e;)
    });
    let a = quote!(let a = if nd > 0 { #first + (nd - 1) * #dl } else { #far }; #e_dof);
    let n = k.n_local();
    let block = |outs: &[crate::lower::ExitOutput]| -> TokenStream {
        let ids: Vec<_> = outs.iter().map(|o| o.0).collect();
        let body = Body::new(g, &ids, &exit_load);
        let stmts = &body.stmts;
        let stores = outs.iter().map(|(id, store)| store(body.expr(*id)));
        quote!({ #a #(#stmts)* #(#stores)* })
    };
    let forces = block(
        &(0..n)
            .filter(|&i| k.eval_force[i] != crate::ir::Graph::ZERO)
            .map(|i| {
                let ix = exit_dof(i, dim);
                accumulate(g, k.eval_force[i], quote!(f[#ix]))
            })
            .collect::<Vec<_>>(),
    );
    let jacobian = block(
        &(0..n * n)
            .filter(|&e| k.eval_jacobian[e] != crate::ir::Graph::ZERO)
            .map(|e| {
                let (r, c) = (exit_dof(e / n, dim), exit_dof(e % n, dim));
                let st: crate::emit::Store =
                    crate::emit::store(move |x| quote!(jac.push(#r, #c, #x);));
                (k.eval_jacobian[e], st)
            })
            .collect::<Vec<_>>(),
    );
    let energy = block(&[(k.energy, crate::emit::store(|e| quote!(elastic += #e;)))]);
    let element = usize_lit(d.exit_element);
    let states = {
        let body = Body::new(g, &[k.tension, k.length, k.strain], &exit_load);
        let stmts = &body.stmts;
        let (t, l, s) = (
            body.expr(k.tension),
            body.expr(k.length),
            body.expr(k.strain),
        );
        quote!({
            #a #(#stmts)*
            out[#element] = ::tros_runtime::ElementState { tension: #t, length: #l, strain: #s };
        })
    };
    let events = match (k.event, d.exit_event) {
        (Some(ev), Some(i)) => {
            let i = usize_lit(i);
            block(&[(ev, crate::emit::store(move |x| quote!(g[#i] = #x;)))])
        }
        _ => TokenStream::new(),
    };
    let exit_state = {
        let ids = [k.tension, k.length, k.strain, k.energy_rate];
        let body = Body::new(g, &ids, &exit_load);
        let stmts = &body.stmts;
        let (t, l, s, r) = (
            body.expr(k.tension),
            body.expr(k.length),
            body.expr(k.strain),
            body.expr(k.energy_rate),
        );
        let base = usize_lit(d.first_dof + 2);
        quote! {
            fn exit_state(&self, q: &[f64]) -> Option<::tros_runtime::ExitState> {
                let nd = (q.len() - #base) / #dl;
                #a
                #(#stmts)*
                Some(::tros_runtime::ExitState {
                    tension: #t,
                    length: #l,
                    strain: #s,
                    rest_length: q[q.len() - 2],
                    energy_rate: #r,
                    node: nd,
                })
            }
        }
    };
    let n_coords = usize_lit(ir.n_dof + 2);
    let methods = quote! {
        fn n_coords(&self) -> usize { #n_coords }
        fn coordinate_rates(&self, q: &[f64], v: &[f64], qdot: &mut [f64]) {
            // l₁ and W_dep move by the deployer law (the runtime's).
            let n = v.len();
            qdot[..n].copy_from_slice(v);
            qdot[n..].fill(0.0);
        }
        #exit_state
    };
    ExitCode {
        forces,
        jacobian,
        energy,
        states,
        events,
        methods,
    }
}
