//! Rust emission of a system with a rigid body ([`BodyIr`]): the same
//! `Model` implementation as for point systems, evaluated in the order of the
//! O(n) solve — the body's context (`R₀`, `Λ`) and attachment positions,
//! element forces on node and attachment coordinates, the body's 6
//! accelerations from its constant inverse mass matrix, then each node's own
//! equation. Node and element kinds are loops, as everywhere.

use proc_macro2::TokenStream;
use quote::quote;

use crate::emit::{
    accumulate, chain_forces, element_loop, index, point_loop, store, usize_lit, Body, Need, Store,
};
use crate::ir::{ExprId, Graph};
use crate::lower::{BodyIr, ElementKernel, ModelIr, NodeKernel};

fn sym_index(name: &str, prefix: &str) -> Option<usize> {
    name.strip_prefix(prefix)?.parse().ok()
}

/// Where the body's coordinates and velocities start: fixed offsets, or
/// (a deploying body, after the deployed nodes) the locals `cb`, `db` each
/// method computes from the state's length.
#[derive(Clone, Copy)]
enum Offsets {
    Fixed(usize, usize),
    Deployed,
}

/// Where a symbol of a body-system kernel lives at run time.
fn load(name: &str, off: Offsets) -> TokenStream {
    if name == "store_m" {
        return quote!(store_m);
    }
    if let Some(rest) = name.strip_prefix("fa") {
        let (k, i) = rest.split_once('_').expect("fa<k>_<i>");
        let ix = usize_lit(3 * k.parse::<usize>().unwrap() + i.parse::<usize>().unwrap());
        return quote!(fa[#ix]);
    }
    let at = |coords: bool, i: usize| match off {
        Offsets::Fixed(cb, db) => {
            let x = usize_lit(if coords { cb } else { db } + i);
            quote!(#x)
        }
        Offsets::Deployed if coords => index(quote!(cb), i),
        Offsets::Deployed => index(quote!(db), i),
    };
    if let Some(i) = sym_index(name, "bq") {
        let ix = at(true, i);
        quote!(q[#ix])
    } else if let Some(i) = sym_index(name, "w") {
        let ix = at(false, i);
        quote!(v[#ix])
    } else if let Some(i) = sym_index(name, "ab") {
        let ix = usize_lit(i);
        quote!(ub[#ix])
    } else if let Some(i) = sym_index(name, "o") {
        let ix = usize_lit(i);
        quote!(ctx[#ix])
    } else if let Some(i) = sym_index(name, "l") {
        let ix = usize_lit(3 + i);
        quote!(ctx[#ix])
    } else if let Some(i) = sym_index(name, "q") {
        let ix = index(quote!(d), i);
        quote!(q[#ix])
    } else if let Some(i) = sym_index(name, "v") {
        let ix = index(quote!(d), i);
        quote!(v[#ix])
    } else if let Some(i) = sym_index(name, "f") {
        let ix = index(quote!(d), i);
        quote!(acc[#ix])
    } else {
        unreachable!("unknown symbol {name} in a body kernel")
    }
}

/// One straight-line block computing `outputs` and storing them.
fn block(g: &Graph, outs: Vec<(ExprId, Store)>, off: Offsets) -> TokenStream {
    if outs.is_empty() {
        return TokenStream::new();
    }
    let ids: Vec<ExprId> = outs.iter().map(|o| o.0).collect();
    let body = Body::new(g, &ids, &|n| load(n, off));
    let mut stmts = body.stmts.clone();
    for (id, st) in &outs {
        stmts.push(st(body.expr(*id)));
    }
    quote!(#(#stmts)*)
}

/// Element load: attached ends read the attachment positions `att`.
fn element_symbol(k: &ElementKernel, name: &str) -> TokenStream {
    let (end, i): (&str, usize) = (&name[..2], name[2..].parse().expect("symbol index"));
    let which = usize::from(end == "qb");
    match k.attached[which] {
        Some(a) => {
            let ix = usize_lit(3 * a + i);
            quote!(att[#ix])
        }
        None => {
            let base = if which == 0 { quote!(a) } else { quote!(b) };
            let ix = index(base, i);
            quote!(q[#ix])
        }
    }
}

/// Target of local coordinate `i` of an element: `(attached, index)`.
fn element_target(k: &ElementKernel, i: usize) -> (bool, TokenStream) {
    let (which, j) = if i < 3 { (0, i) } else { (1, i - 3) };
    match k.attached[which] {
        Some(a) => (true, {
            let ix = usize_lit(3 * a + j);
            quote!(#ix)
        }),
        None => (
            false,
            index(if which == 0 { quote!(a) } else { quote!(b) }, j),
        ),
    }
}

/// The loop over an element kind's instances, with attached ends bound to
/// nothing (they are not dofs).
/// With `chain` (the forces), a kind whose runs are chains gets
/// [`chain_forces`]'s loop instead.
fn elements_code(
    ir: &ModelIr,
    need: Need,
    chain: bool,
    outputs: impl Fn(&ElementKernel) -> Vec<(ExprId, Store)>,
) -> TokenStream {
    let mut code = TokenStream::new();
    for k in &ir.elements {
        let mut shape = k.clone();
        if k.attached[0].is_some() {
            shape.n_a = 0;
        }
        if k.attached[1].is_some() {
            shape.n_b = 0;
        }
        if chain {
            if let Some(c) = chain_forces(&ir.graph, &shape) {
                code.extend(c);
                continue;
            }
        }
        let outs = outputs(k);
        if outs.is_empty() {
            continue;
        }
        let ids: Vec<ExprId> = outs.iter().map(|o| o.0).collect();
        let body = Body::new(&ir.graph, &ids, &|n| element_symbol(k, n));
        let mut stmts = body.stmts.clone();
        for (id, st) in &outs {
            stmts.push(st(body.expr(*id)));
        }
        code.extend(element_loop(&shape, need, quote!(#(#stmts)*)));
    }
    code
}

/// The loop over a node kind's instances (`d` its dof, `p` its point).
fn nodes_code(
    ir: &ModelIr,
    b: &BodyIr,
    need_point: bool,
    outputs: impl Fn(&NodeKernel) -> Vec<(ExprId, Store)>,
) -> TokenStream {
    let mut code = TokenStream::new();
    for k in &b.nodes {
        let outs = outputs(k);
        if outs.is_empty() {
            continue;
        }
        let inner = block(&ir.graph, outs, offsets(ir, b));
        code.extend(point_loop(3, &k.runs, need_point, inner));
    }
    code
}

fn vec_store(
    exprs: &[ExprId],
    target: impl Fn(usize) -> TokenStream + Clone + 'static,
    add: bool,
) -> Vec<(ExprId, Store)> {
    exprs
        .iter()
        .enumerate()
        .filter(|(_, &e)| !add || e != Graph::ZERO)
        .map(|(i, &e)| {
            let t = target(i);
            let st: Store = if add {
                store(move |x| quote!(#t += #x;))
            } else {
                store(move |x| quote!(#t = #x;))
            };
            (e, st)
        })
        .collect()
}

fn offsets(ir: &ModelIr, b: &BodyIr) -> Offsets {
    match ir.deploy {
        Some(_) => Offsets::Deployed,
        None => Offsets::Fixed(b.coord_offset, b.dof_offset),
    }
}

/// The items `pub struct Kernels;` and its `Model` implementation for a
/// system with a body.
pub(crate) fn emit_body_tokens(ir: &ModelIr, b: &BodyIr) -> TokenStream {
    let g = &ir.graph;
    let off = offsets(ir, b);
    let deploying = ir.deploy.is_some();
    // The body's `i`-th coordinate or velocity slot: a literal, or after
    // the locals `cb`, `db` of a deploying body.
    let at_db = move |i: usize| match off {
        Offsets::Fixed(_, db) => {
            let x = usize_lit(db + i);
            quote!(#x)
        }
        Offsets::Deployed => index(quote!(db), i),
    };
    let at_cb = move |i: usize| match off {
        Offsets::Fixed(cb, _) => {
            let x = usize_lit(cb + i);
            quote!(#x)
        }
        Offsets::Deployed => index(quote!(cb), i),
    };
    // A deploying body's preamble in every method: the deployed count, the
    // store's mass, where the body's unknowns start (after the nodes, the
    // same in `q` and `v`).
    let nd = crate::emit::deployed_nodes(ir);
    let pre = match &ir.deploy {
        Some(d) => {
            let (first, dim) = (usize_lit(d.first_dof), usize_lit(ir.dimensions));
            quote!(#nd let cb = #first + #dim * nd; let db = cb;)
        }
        None => TokenStream::new(),
    };
    let exit = crate::emit_deploy::exit_code(ir);
    let (ex_forces, ex_jac, ex_energy, ex_states, ex_events, ex_state) = (
        &exit.forces,
        &exit.jacobian,
        &exit.energy,
        &exit.states,
        &exit.events,
        &exit.exit_state,
    );
    let name = &ir.name;
    let hash = &ir.spec_hash;
    let n_dof = usize_lit(ir.n_dof);
    let n_coords_v = b.coord_offset + b.coords.len() + if deploying { 2 } else { 0 };
    let n_coords = usize_lit(n_coords_v);
    let n_points = usize_lit(ir.n_points);
    let n_elements = usize_lit(ir.n_elements);
    let n_events = usize_lit(ir.event_elements.len());
    let na3 = usize_lit(3 * b.attachments.len());
    let no = Need {
        element: false,
        event: false,
    };
    let body_block = |outs: Vec<(ExprId, Store)>| block(g, outs, off);

    // Context and attachment positions.
    let ctx_code = body_block(vec_store(
        &b.context,
        |i| {
            let ix = usize_lit(i);
            quote!(ctx[#ix])
        },
        false,
    ));
    let att_exprs: Vec<ExprId> = b
        .attachments
        .iter()
        .flat_map(|a| a.frame_position.iter().copied())
        .collect();
    let att_code = body_block(vec_store(
        &att_exprs,
        |i| {
            let ix = usize_lit(i);
            quote!(att[#ix])
        },
        false,
    ));

    // Element forces on nodes (`f`) and attachments (`fa`).
    let el_forces = elements_code(ir, no, true, |k| {
        (0..k.n_local())
            .filter(|&i| k.eval_force[i] != Graph::ZERO)
            .map(|i| {
                let (att, ix) = element_target(k, i);
                let target = if att { quote!(fa[#ix]) } else { quote!(f[#ix]) };
                accumulate(&ir.graph, k.eval_force[i], target)
            })
            .collect()
    });

    // forces(): nodes' own, the body's generalized forces.
    let node_forces = nodes_code(ir, b, false, |k| {
        vec_store(
            &k.force,
            |i| {
                let ix = index(quote!(d), i);
                quote!(f[#ix])
            },
            true,
        )
    });
    let body_force = body_block(vec_store(
        &b.force,
        {
            let at = at_db;
            move |i| {
                let ix = at(i);
                quote!(f[#ix])
            }
        },
        false,
    ));
    let body_acc = body_block(vec_store(
        &b.acceleration,
        |i| {
            let ix = usize_lit(i);
            quote!(ub[#ix])
        },
        false,
    ));
    // The reference field's accelerations of the body, added to `ub` (the
    // body's accelerations relative to it) in `acc`.
    let body_acc_reference = body_block(vec_store(
        &b.reference_acceleration,
        {
            let at = at_db;
            move |i| {
                let ix = at(i);
                quote!(acc[#ix])
            }
        },
        true,
    ));
    let node_acc = nodes_code(ir, b, false, |k| {
        vec_store(
            &k.acceleration,
            |i| {
                let ix = index(quote!(d), i);
                quote!(acc[#ix])
            },
            false,
        )
    });
    let body_rates = body_block(vec_store(
        &b.coordinate_rates,
        {
            let at = at_cb;
            move |i| {
                let ix = at(i);
                quote!(qdot[#ix])
            }
        },
        false,
    ));

    // Jacobian: the node block at a fixed body state.
    let el_jac = elements_code(ir, no, false, |k| {
        let n = k.n_local();
        (0..n * n)
            .filter(|&e| k.eval_jacobian[e] != Graph::ZERO)
            .filter_map(|e| {
                let (r, c) = (e / n, e % n);
                let (ra, ri) = element_target(k, r);
                let (ca, ci) = element_target(k, c);
                (!ra && !ca).then(|| {
                    (
                        k.eval_jacobian[e],
                        store(move |x| quote!(jac.push(#ri, #ci, #x);)),
                    )
                })
            })
            .collect()
    });
    let node_jac = nodes_code(ir, b, false, |k| {
        (0..9)
            .filter(|&e| k.jacobian[e] != Graph::ZERO)
            .map(|e| {
                let (ri, ci) = (index(quote!(d), e / 3), index(quote!(d), e % 3));
                (
                    k.jacobian[e],
                    store(move |x| quote!(jac.push(#ri, #ci, #x);)),
                )
            })
            .collect()
    });

    // Mass matrix: the arrowhead.
    let node_mass = nodes_code(ir, b, false, move |k| {
        let mut v: Vec<(ExprId, Store)> = Vec::new();
        for e in 0..9 {
            if k.mass_block[e] != Graph::ZERO {
                let (ri, ci) = (index(quote!(d), e / 3), index(quote!(d), e % 3));
                v.push((
                    k.mass_block[e],
                    store(move |x| quote!(m.push(#ri, #ci, #x);)),
                ));
            }
        }
        for e in 0..18 {
            if k.coupling[e] != Graph::ZERO {
                let ri = index(quote!(d), e / 6);
                let ci = at_db(e % 6);
                let (r2, c2) = (ri.clone(), ci.clone());
                v.push((k.coupling[e], store(move |x| quote!(m.push(#ri, #ci, #x);))));
                v.push((k.coupling[e], store(move |x| quote!(m.push(#c2, #r2, #x);))));
            }
        }
        for e in 0..36 {
            if k.body_block[e] != Graph::ZERO {
                let (ri, ci) = (at_db(e / 6), at_db(e % 6));
                v.push((
                    k.body_block[e],
                    store(move |x| quote!(m.push(#ri, #ci, #x);)),
                ));
            }
        }
        v
    });
    let body_mass = {
        let rows = (0..36).filter(|&e| b.mass_matrix[e] != 0.0).map(|e| {
            let (ri, ci) = (at_db(e / 6), at_db(e % 6));
            let x = b.mass_matrix[e];
            let lit: proc_macro2::Literal = format!("{x:?}_f64").parse().unwrap();
            quote!(m.push(#ri, #ci, #lit);)
        });
        quote!(#(#rows)*)
    };
    // A deploying body's store, `m_s P_Eᵀ P_E`, in the body block.
    let store_mass = match &b.store_block {
        Some(block) => body_block(
            (0..36)
                .filter(|&e| block[e] != Graph::ZERO)
                .map(|e| {
                    let (ri, ci) = (at_db(e / 6), at_db(e % 6));
                    let st: Store = store(move |x| quote!(m.push(#ri, #ci, #x);));
                    (block[e], st)
                })
                .collect(),
        ),
        None => TokenStream::new(),
    };

    // Energy.
    let el_energy = elements_code(ir, no, false, |k| {
        if k.energy != Graph::ZERO {
            vec![(k.energy, store(|e| quote!(elastic += #e;)))]
        } else {
            vec![]
        }
    });
    let node_energy = nodes_code(ir, b, false, |k| {
        let mut v: Vec<(ExprId, Store)> = vec![(k.kinetic, store(|e| quote!(kinetic += #e;)))];
        if k.gravity != Graph::ZERO {
            v.push((k.gravity, store(|e| quote!(gravity += #e;))));
        }
        if k.external != Graph::ZERO {
            v.push((k.external, store(|e| quote!(external += #e;))));
        }
        v
    });
    let body_energy = body_block(vec![
        (b.kinetic, store(|e| quote!(kinetic += #e;))),
        (b.gravity, store(|e| quote!(gravity += #e;))),
    ]);

    // Element states and events.
    let el_states = elements_code(
        ir,
        Need {
            element: true,
            event: false,
        },
        false,
        |k| {
            vec![
                (k.tension, store(|e| quote!(out[e].tension = #e;))),
                (k.length, store(|e| quote!(out[e].length = #e;))),
                (k.strain, store(|e| quote!(out[e].strain = #e;))),
            ]
        },
    );
    let el_events = elements_code(
        ir,
        Need {
            element: false,
            event: true,
        },
        false,
        |k| match k.event {
            Some(ev) => vec![(ev, store(|e| quote!(g[ev] = #e;)))],
            None => vec![],
        },
    );
    let event_arms = ir.event_elements.iter().enumerate().map(|(ev, &el)| {
        let (ev, el) = (usize_lit(ev), usize_lit(el));
        quote!(#ev => #el,)
    });

    // Positions, velocities, momentum.
    let node_positions = nodes_code(ir, b, true, |k| {
        vec_store(
            &k.position,
            |i| {
                let ix = index(quote!(3 * p), i);
                quote!(out[#ix])
            },
            false,
        )
    });
    let node_velocities = nodes_code(ir, b, true, |k| {
        vec_store(
            &k.velocity,
            |i| {
                let ix = index(quote!(3 * p), i);
                quote!(out[#ix])
            },
            false,
        )
    });
    let att_positions = body_block(
        b.attachments
            .iter()
            .flat_map(|a| {
                let p = a.point;
                vec_store(
                    &a.position,
                    move |i| {
                        let ix = usize_lit(3 * p + i);
                        quote!(out[#ix])
                    },
                    false,
                )
            })
            .collect(),
    );
    let att_velocities = body_block(
        b.attachments
            .iter()
            .flat_map(|a| {
                let p = a.point;
                vec_store(
                    &a.velocity,
                    move |i| {
                        let ix = usize_lit(3 * p + i);
                        quote!(out[#ix])
                    },
                    false,
                )
            })
            .collect(),
    );
    let node_momentum = nodes_code(ir, b, false, |k| {
        vec_store(
            &k.momentum,
            |i| {
                let ix = usize_lit(i);
                quote!(h[#ix])
            },
            true,
        )
    });
    let body_momentum = body_block(vec_store(
        &b.momentum,
        |i| {
            let ix = usize_lit(i);
            quote!(h[#ix])
        },
        true,
    ));
    let body_state = {
        let mut exprs: Vec<ExprId> = b.coords[..3].to_vec();
        exprs.extend(&b.origin_velocity);
        exprs.extend(&b.context[3..]);
        exprs.extend(&b.rates[3..]);
        body_block(vec_store(
            &exprs,
            |i| {
                let ix = usize_lit(i);
                quote!(s[#ix])
            },
            false,
        ))
    };
    let singularity = match b.gimbal {
        Some(c) => {
            let check = body_block(vec![(c, store(|e| quote!(let cos_theta3 = #e;)))]);
            let body_name = &b.name;
            let th3 = at_cb(5);
            quote! {
                #check
                ::tros_runtime::gimbal_lock(#body_name, cos_theta3, q[#th3])
            }
        }
        None => quote!(None),
    };
    let att_len = na3.clone();

    // The body's slice of `acc` and the node rates before it.
    let (acc_body, rates_copy, rates_tail) = match off {
        Offsets::Fixed(cb, db) => {
            let (cb, db) = (usize_lit(cb), usize_lit(db));
            let _ = cb;
            (
                quote!(acc[#db..#n_dof].copy_from_slice(&ub);),
                quote!(qdot[..#db].copy_from_slice(&v[..#db]);),
                TokenStream::new(),
            )
        }
        Offsets::Deployed => (
            quote!(acc[db..db + 6].copy_from_slice(&ub);),
            quote!(qdot[..db].copy_from_slice(&v[..db]);),
            // l₁ and W_dep move by the deployer law (the runtime's).
            quote!(let nq = q.len(); qdot[nq - 2..].fill(0.0);),
        ),
    };
    let dims_fill = match off {
        Offsets::Fixed(..) => quote!(#n_dof),
        Offsets::Deployed => quote!(v.len()),
    };
    let f_fill = match off {
        Offsets::Fixed(..) => quote!(f[..#n_dof].fill(0.0);),
        Offsets::Deployed => quote!(f.fill(0.0);),
    };
    let exit_state_method = if deploying {
        ex_state.clone()
    } else {
        TokenStream::new()
    };
    let context_pre = match &ir.deploy {
        Some(d) => {
            let k = usize_lit(2 + d.body_coords);
            quote!(let cb = q.len() - #k;)
        }
        None => TokenStream::new(),
    };

    quote! {
        /// Kernels of the model, generated by tros-codegen.
        pub struct Kernels;

        #[allow(unused_variables, unused_mut, clippy::all, clippy::pedantic)]
        impl Kernels {
            /// `R₀` then `Λ` (row-major) of the body.
            #[inline]
            fn context(q: &[f64]) -> [f64; 12] {
                #context_pre
                let mut ctx = [0.0; 12];
                #ctx_code
                ctx
            }
            /// Attachment positions in the formulation's frame.
            #[inline]
            fn attachments(q: &[f64], ctx: &[f64; 12]) -> [f64; #att_len] {
                let mut att = [0.0; #att_len];
                #att_code
                att
            }
            /// Element forces on node coordinates (into `f`) and attachments.
            #[inline]
            fn element_forces(q: &[f64], att: &[f64; #att_len], f: &mut [f64], fa: &mut [f64; #att_len]) {
                #pre
                #el_forces
                #ex_forces
            }
        }

        #[allow(unused_variables, unused_mut, clippy::all, clippy::pedantic)]
        impl ::tros_runtime::Model for Kernels {
            fn name(&self) -> &str { #name }
            fn spec_hash(&self) -> &str { #hash }
            fn dimensions(&self) -> usize { 3 }
            fn n_dof(&self) -> usize { #n_dof }
            fn n_coords(&self) -> usize { #n_coords }
            fn n_points(&self) -> usize { #n_points }
            fn n_elements(&self) -> usize { #n_elements }
            fn n_events(&self) -> usize { #n_events }
            fn coordinate_rates(&self, q: &[f64], v: &[f64], qdot: &mut [f64]) {
                #pre
                #rates_copy
                #body_rates
                #rates_tail
            }
            fn forces(&self, q: &[f64], f: &mut [f64]) {
                #pre
                #f_fill
                let ctx = Self::context(q);
                let att = Self::attachments(q, &ctx);
                let mut fa = [0.0; #na3];
                Self::element_forces(q, &att, f, &mut fa);
                #node_forces
                #body_force
            }
            fn accelerations(&self, q: &[f64], v: &[f64], acc: &mut [f64]) {
                #pre
                acc[..#dims_fill].fill(0.0);
                let ctx = Self::context(q);
                let att = Self::attachments(q, &ctx);
                let mut fa = [0.0; #na3];
                Self::element_forces(q, &att, acc, &mut fa);
                let mut ub = [0.0; 6];
                #body_acc
                #node_acc
                #acc_body
                #body_acc_reference
            }
            fn jacobian(&self, q: &[f64], jac: &mut ::tros_runtime::Triplets) {
                #pre
                let ctx = Self::context(q);
                let att = Self::attachments(q, &ctx);
                #el_jac
                #ex_jac
                #node_jac
            }
            fn mass_matrix(&self, q: &[f64], m: &mut ::tros_runtime::Triplets) {
                #pre
                let ctx = Self::context(q);
                #body_mass
                #store_mass
                #node_mass
            }
            fn energy(&self, q: &[f64], v: &[f64]) -> ::tros_runtime::Energy {
                #pre
                let (mut kinetic, mut elastic, mut gravity, mut external) = (0.0, 0.0, 0.0, 0.0);
                let ctx = Self::context(q);
                let att = Self::attachments(q, &ctx);
                #body_energy
                #el_energy
                #ex_energy
                #node_energy
                ::tros_runtime::Energy { kinetic, elastic, gravity, external }
            }
            fn element_states(&self, q: &[f64], out: &mut [::tros_runtime::ElementState]) {
                #pre
                let ctx = Self::context(q);
                let att = Self::attachments(q, &ctx);
                #el_states
                #ex_states
            }
            fn events(&self, q: &[f64], g: &mut [f64]) {
                #pre
                let ctx = Self::context(q);
                let att = Self::attachments(q, &ctx);
                #el_events
                #ex_events
            }
            fn event_element(&self, k: usize) -> usize {
                match k {
                    #(#event_arms)*
                    _ => panic!("event {} out of range (the model has {} events)", k, #n_events),
                }
            }
            fn positions(&self, q: &[f64], out: &mut [f64]) {
                #pre
                let ctx = Self::context(q);
                #att_positions
                #node_positions
            }
            fn velocities(&self, q: &[f64], v: &[f64], out: &mut [f64]) {
                #pre
                let ctx = Self::context(q);
                #att_velocities
                #node_velocities
            }
            fn momentum(&self, q: &[f64], v: &[f64]) -> Option<::tros_runtime::Momentum> {
                #pre
                let ctx = Self::context(q);
                let mut h = [0.0; 6];
                #body_momentum
                #node_momentum
                Some(::tros_runtime::Momentum { linear: [h[0], h[1], h[2]], angular: [h[3], h[4], h[5]] })
            }
            fn singularity(&self, q: &[f64]) -> Option<String> {
                #pre
                #singularity
            }
            fn body_state(&self, q: &[f64], v: &[f64]) -> Option<::tros_runtime::BodyState> {
                #pre
                let mut s = [0.0; 18];
                #body_state
                Some(::tros_runtime::BodyState {
                    position: [s[0], s[1], s[2]],
                    velocity: [s[3], s[4], s[5]],
                    rotation: [s[6], s[7], s[8], s[9], s[10], s[11], s[12], s[13], s[14]],
                    angular_velocity: [s[15], s[16], s[17]],
                })
            }
            #exit_state_method
        }
    }
}
