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
    /// `n_coords`, `coordinate_rates` (point systems) and `exit_state`.
    pub methods: TokenStream,
    /// `exit_state` alone (a body system writes its own rates).
    pub exit_state: TokenStream,
}

/// `qa<i>` → `q[a + i]`, `qe<i>` → `q[e + i]` (a deployer at a node),
/// `qb<i>` → `q[b + i]` (the newest element's node `n`), `exit_l` → the
/// exit rest length slot.
fn exit_load(name: &str, att: Option<usize>) -> TokenStream {
    if name == "exit_l" {
        return quote!(q[q.len() - 2]);
    }
    let i: usize = name[2..].parse().expect("symbol index");
    // A deploying body: `E` is the attachment's frame position.
    if let (Some(k), "qe") = (att, &name[..2]) {
        let ix = usize_lit(3 * k + i);
        return quote!(att[#ix]);
    }
    let base = match &name[..2] {
        "qe" => quote!(e),
        "qb" => quote!(b),
        _ => quote!(a),
    };
    let ix = crate::emit::index(base, i);
    quote!(q[#ix])
}

/// Global dof of local coordinate `i` of a kernel over `[a, second]`.
fn local_dof(i: usize, dim: usize, second: &TokenStream) -> TokenStream {
    if i < dim {
        crate::emit::index(quote!(a), i)
    } else {
        crate::emit::index(second.clone(), i - dim)
    }
}

/// One of the two deployment kernels as emitted: where its ends are and
/// under which condition it exists.
struct Placed<'k> {
    k: &'k crate::lower::ExitKernel,
    /// `let a = …; let e/b = …;`
    ends: TokenStream,
    /// The second end's dof variable (`e` or `b`), if it has one.
    second: TokenStream,
    /// `if` condition for the kernel to exist (`nd > 0` for the newest).
    guard: Option<TokenStream>,
    /// `E`'s attachment index when `E` is on a body: its symbols read
    /// `att`, its forces go to `fa`, it has no Jacobian rows.
    att: Option<usize>,
}

impl Placed<'_> {
    fn block(&self, g: &crate::ir::Graph, outs: &[crate::lower::ExitOutput]) -> TokenStream {
        if outs.is_empty() {
            return TokenStream::new();
        }
        let ids: Vec<_> = outs.iter().map(|o| o.0).collect();
        let att = self.att;
        let body = Body::new(g, &ids, &|n| exit_load(n, att));
        let stmts = &body.stmts;
        let stores = outs.iter().map(|(id, store)| store(body.expr(*id)));
        let ends = &self.ends;
        let code = quote!({ #ends #(#stmts)* #(#stores)* });
        match &self.guard {
            Some(c) => quote!(if #c #code),
            None => code,
        }
    }

    fn forces(&self, g: &crate::ir::Graph, dim: usize) -> TokenStream {
        let outs: Vec<_> = (0..self.k.n_local())
            .filter(|&i| self.k.eval_force[i] != crate::ir::Graph::ZERO)
            .map(|i| match self.att {
                Some(k) if i >= dim => {
                    let ix = usize_lit(3 * k + i - dim);
                    accumulate(g, self.k.eval_force[i], quote!(fa[#ix]))
                }
                _ => {
                    let ix = local_dof(i, dim, &self.second);
                    accumulate(g, self.k.eval_force[i], quote!(f[#ix]))
                }
            })
            .collect();
        self.block(g, &outs)
    }

    fn jacobian(&self, g: &crate::ir::Graph, dim: usize) -> TokenStream {
        let n = self.k.n_local();
        let own = |i: usize| self.att.is_none() || i < dim;
        let outs: Vec<_> = (0..n * n)
            .filter(|&e| self.k.eval_jacobian[e] != crate::ir::Graph::ZERO)
            .filter(|&e| own(e / n) && own(e % n))
            .map(|e| {
                let (r, c) = (
                    local_dof(e / n, dim, &self.second),
                    local_dof(e % n, dim, &self.second),
                );
                let st: crate::emit::Store =
                    crate::emit::store(move |x| quote!(jac.push(#r, #c, #x);));
                (self.k.eval_jacobian[e], st)
            })
            .collect();
        self.block(g, &outs)
    }
}

pub(crate) fn exit_code(ir: &ModelIr) -> ExitCode {
    let Some(d) = &ir.deploy else {
        return ExitCode::default();
    };
    let g = &ir.graph;
    let dim = ir.dimensions;
    let (first, far, dl) = (usize_lit(d.first_dof), usize_lit(d.far_dof), usize_lit(dim));
    // The exit element's node: the newest material node, or the far end;
    // `E`'s dof for a deployer at a node.
    let e_dof = d.exit_dof.map(|e| {
        let e = usize_lit(e);
        quote!(let e = #e;)
    });
    let exit = Placed {
        k: &d.exit,
        ends: quote!(let a = if nd > 0 { #first + (nd - 1) * #dl } else { #far }; #e_dof),
        second: quote!(e),
        guard: None,
        att: d.exit_attachment,
    };
    // The newest element: from node n − 1 (the far end for n = 1) to node n.
    let newest = Placed {
        k: &d.newest,
        ends: quote! {
            let a = if nd > 1 { #first + (nd - 2) * #dl } else { #far };
            let b = #first + (nd - 1) * #dl;
        },
        second: quote!(b),
        guard: Some(quote!(nd > 0)),
        att: None,
    };
    let both = [&exit, &newest];
    let forces: TokenStream = both.iter().map(|p| p.forces(g, dim)).collect();
    let jacobian: TokenStream = both.iter().map(|p| p.jacobian(g, dim)).collect();
    let energy: TokenStream = both
        .iter()
        .map(|p| {
            p.block(
                g,
                &[(p.k.energy, crate::emit::store(|e| quote!(elastic += #e;)))],
            )
        })
        .collect();
    let exit_element = usize_lit(d.exit_element);
    let first_element = usize_lit(d.first_element);
    let states: TokenStream = [
        (&exit, quote!(#exit_element)),
        (&newest, quote!(#first_element + nd - 1)),
    ]
    .into_iter()
    .map(|(p, at)| {
        let k = p.k;
        let att = p.att;
        let body = Body::new(g, &[k.tension, k.length, k.strain], &|n| exit_load(n, att));
        let stmts = &body.stmts;
        let (t, l, s) = (
            body.expr(k.tension),
            body.expr(k.length),
            body.expr(k.strain),
        );
        let ends = &p.ends;
        let code = quote!({
            #ends #(#stmts)*
            out[#at] = ::tros_runtime::ElementState { tension: #t, length: #l, strain: #s };
        });
        match &p.guard {
            Some(c) => quote!(if #c #code),
            None => code,
        }
    })
    .collect();
    let mut events = TokenStream::new();
    if let (Some(ev), Some(i)) = (d.exit.event, d.exit_event) {
        let i = usize_lit(i);
        events.extend(exit.block(g, &[(ev, crate::emit::store(move |x| quote!(g[#i] = #x;)))]));
    }
    if let (Some(ev), Some(i)) = (d.newest.event, d.first_event) {
        let i = usize_lit(i);
        events.extend(newest.block(
            g,
            &[(
                ev,
                crate::emit::store(move |x| quote!(g[#i + nd - 1] = #x;)),
            )],
        ));
    }
    let exit_state = {
        let k = &d.exit;
        let ids = [k.tension, k.length, k.strain, k.energy_rate];
        let att = d.exit_attachment;
        let body = Body::new(g, &ids, &|n| exit_load(n, att));
        let stmts = &body.stmts;
        let (t, l, s, r) = (
            body.expr(k.tension),
            body.expr(k.length),
            body.expr(k.strain),
            body.expr(k.energy_rate),
        );
        // The newest element's compliance moves with l₁ too: its ∂U/∂l₁
        // is part of the deployer's power.
        let newest_rate = newest.block(
            g,
            &[(
                d.newest.energy_rate,
                crate::emit::store(|x| quote!(energy_rate += #x;)),
            )],
        );
        let ends = &exit.ends;
        let base = usize_lit(d.first_dof + 2 + d.body_coords);
        // A deploying body's `E` is an attachment, from the body's state.
        let att = d.exit_attachment.map(|_| {
            quote! {
                let ctx = Self::context(q);
                let att = Self::attachments(q, &ctx);
            }
        });
        quote! {
            fn exit_state(&self, q: &[f64]) -> Option<::tros_runtime::ExitState> {
                let nd = (q.len() - #base) / #dl;
                #att
                let (tension, length, strain, mut energy_rate) = {
                    #ends
                    #(#stmts)*
                    (#t, #l, #s, #r)
                };
                #newest_rate
                Some(::tros_runtime::ExitState {
                    tension,
                    length,
                    strain,
                    rest_length: q[q.len() - 2],
                    energy_rate,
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
        exit_state,
    }
}
