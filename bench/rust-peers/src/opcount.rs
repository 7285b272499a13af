//! Floating-point operation counts of generated kernels, read off the emitted
//! Rust (`tros_codegen::emit_file`) with syn: exactly what rustc compiles.
//!
//! In `fn forces` the element kernel is the body of the inner `for k in 0..n`
//! loop inside `for &(a0, b0, e0, ev0, n) in [...]` (one copy per element
//! kind), or for a chain run in blocks the bodies of the per-element loops
//! inside its `for k in (0..n).step_by(W)` (the block's own slicing is
//! bookkeeping, not counted); the point loops are `for k in 0..COUNT` bodies. `fn accelerations`
//! adds the mass solve per point. Counted: `+ - * /` and their compound
//! assignments on floats, `.sqrt()`, `.powi(2)` (one multiplication),
//! `.powi(k)` otherwise as `|k|−1` multiplications (plus a division for
//! negative `k`), `.abs()`/`.max()`/`.min()` as one add-pipe op. Integer index
//! arithmetic (`a0 + k * 2`, `q[b + 1]`) is skipped: the `let` of the index
//! variables and everything inside `[...]` indices.

use syn::visit::Visit;

/// Operation counts of one kernel body.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Ops {
    /// Additions and subtractions (and compound `+=`, `-=`).
    pub add: usize,
    pub mul: usize,
    pub div: usize,
    pub sqrt: usize,
    /// Floating-point loads (`q[..]`, `v[..]`, `f[..]` reads, `acc[..]`).
    pub loads: usize,
    /// Floating-point stores (`f[..] +=`, `acc[..] =`).
    pub stores: usize,
}

impl Ops {
    pub fn flops(&self) -> usize {
        self.add + self.mul + self.div + self.sqrt
    }
    pub fn plus(self, o: Ops) -> Ops {
        Ops {
            add: self.add + o.add,
            mul: self.mul + o.mul,
            div: self.div + o.div,
            sqrt: self.sqrt + o.sqrt,
            loads: self.loads + o.loads,
            stores: self.stores + o.stores,
        }
    }
    pub fn times(self, k: usize) -> Ops {
        Ops {
            add: self.add * k,
            mul: self.mul * k,
            div: self.div * k,
            sqrt: self.sqrt * k,
            loads: self.loads * k,
            stores: self.stores * k,
        }
    }
}

const INDEX_VARS: &[&str] = &["a", "b", "d", "e", "p", "ev"];

struct Counter {
    ops: Ops,
}

fn is_index_let(local: &syn::Local) -> bool {
    if let syn::Pat::Ident(id) = &local.pat {
        INDEX_VARS.contains(&id.ident.to_string().as_str())
    } else {
        false
    }
}

impl<'ast> Visit<'ast> for Counter {
    fn visit_local(&mut self, local: &'ast syn::Local) {
        if is_index_let(local) {
            return;
        }
        syn::visit::visit_local(self, local);
    }
    fn visit_expr_index(&mut self, e: &'ast syn::ExprIndex) {
        // A float load; the index expression itself is integer arithmetic.
        self.ops.loads += 1;
        syn::visit::visit_expr(self, &e.expr);
    }
    fn visit_expr_assign(&mut self, e: &'ast syn::ExprAssign) {
        // `out[i] = rhs`: a store, not a load.
        if let syn::Expr::Index(_) = &*e.left {
            self.ops.stores += 1;
        } else {
            self.visit_expr(&e.left);
        }
        self.visit_expr(&e.right);
    }
    fn visit_expr_binary(&mut self, e: &'ast syn::ExprBinary) {
        use syn::BinOp::*;
        match e.op {
            Add(_) | Sub(_) => self.ops.add += 1,
            Mul(_) => self.ops.mul += 1,
            Div(_) => self.ops.div += 1,
            AddAssign(_) | SubAssign(_) => {
                self.ops.add += 1;
                if let syn::Expr::Index(_) = &*e.left {
                    // read-modify-write: a load (counted when visiting) and a store
                    self.ops.stores += 1;
                }
            }
            MulAssign(_) => self.ops.mul += 1,
            DivAssign(_) => self.ops.div += 1,
            _ => {}
        }
        syn::visit::visit_expr_binary(self, e);
    }
    fn visit_expr_method_call(&mut self, m: &'ast syn::ExprMethodCall) {
        match m.method.to_string().as_str() {
            "sqrt" => self.ops.sqrt += 1,
            "abs" | "max" | "min" => self.ops.add += 1,
            "powi" => {
                let k: i64 = m
                    .args
                    .first()
                    .map(|a| quote_expr(a).replace(' ', "").parse().unwrap_or(2))
                    .unwrap_or(2);
                let muls = (k.unsigned_abs() as usize).saturating_sub(1);
                self.ops.mul += muls;
                if k < 0 {
                    self.ops.div += 1;
                }
            }
            _ => {}
        }
        syn::visit::visit_expr_method_call(self, m);
    }
}

fn quote_expr(e: &syn::Expr) -> String {
    match e {
        syn::Expr::Lit(l) => match &l.lit {
            syn::Lit::Int(i) => i.base10_digits().to_string(),
            _ => String::new(),
        },
        syn::Expr::Unary(u) if matches!(u.op, syn::UnOp::Neg(_)) => {
            format!("-{}", quote_expr(&u.expr))
        }
        _ => String::new(),
    }
}

fn count_block(b: &syn::Block) -> Ops {
    let mut c = Counter {
        ops: Ops::default(),
    };
    c.visit_block(b);
    c.ops
}

/// Kernel bodies found in one generated function.
#[derive(Debug, Clone, Default)]
pub struct FnKernels {
    /// Per element kind (inner loop over a run table): ops per element, and
    /// how many elements the runs cover.
    pub element_loops: Vec<(Ops, usize)>,
    /// Straight-line element blocks (an element kind with a single instance).
    pub element_blocks: Vec<Ops>,
    /// Per point loop (`for k in 0..COUNT`): ops per point and COUNT.
    pub point_loops: Vec<(Ops, usize)>,
    /// Straight-line blocks outside loops (single points).
    pub single_blocks: Vec<Ops>,
}

fn range_count(e: &syn::Expr) -> Option<usize> {
    if let syn::Expr::Range(r) = e {
        if let Some(end) = &r.end {
            if let syn::Expr::Lit(l) = &**end {
                if let syn::Lit::Int(i) = &l.lit {
                    return i.base10_parse().ok();
                }
            }
        }
    }
    None
}

/// Sum of the `n` fields (last tuple element) of a run table `[(..), (..)].iter()`.
fn run_table_total(e: &syn::Expr) -> usize {
    let mut total = 0;
    let arr = match e {
        syn::Expr::MethodCall(m) => &*m.receiver,
        other => other,
    };
    if let syn::Expr::Array(a) = arr {
        for el in &a.elems {
            if let syn::Expr::Tuple(t) = el {
                if let Some(syn::Expr::Lit(l)) = t.elems.last() {
                    if let syn::Lit::Int(i) = &l.lit {
                        total += i.base10_parse::<usize>().unwrap_or(0);
                    }
                }
            }
        }
    }
    total
}

fn kernels_of(body: &syn::Block) -> FnKernels {
    let mut k = FnKernels::default();
    for stmt in &body.stmts {
        let expr = match stmt {
            syn::Stmt::Expr(e, _) => e,
            _ => continue,
        };
        match expr {
            syn::Expr::ForLoop(f) => {
                if let Some(n) = range_count(&f.expr) {
                    k.point_loops.push((count_block(&f.body), n));
                } else {
                    // element run table: the inner `for k in 0..n` body
                    let total = run_table_total(&f.expr);
                    for s in &f.body.stmts {
                        if let syn::Stmt::Expr(syn::Expr::ForLoop(inner), _) = s {
                            // A chain run in blocks (`for k in (0..n).step_by(W)`)
                            // does its per-element work in loops over the block:
                            // count those bodies, not the block's bookkeeping.
                            let per_element: Vec<Ops> = inner
                                .body
                                .stmts
                                .iter()
                                .filter_map(|s| match s {
                                    syn::Stmt::Expr(syn::Expr::ForLoop(l), _) => {
                                        Some(count_block(&l.body))
                                    }
                                    _ => None,
                                })
                                .collect();
                            let ops = if per_element.is_empty() {
                                count_block(&inner.body)
                            } else {
                                per_element.into_iter().fold(Ops::default(), Ops::plus)
                            };
                            k.element_loops.push((ops, total));
                        }
                    }
                }
            }
            syn::Expr::Block(b) => {
                let ops = count_block(&b.block);
                // an element block starts with `let b = …` (its other end is
                // fixed); a point block with `let d = …`
                let first = b.block.stmts.first().and_then(|s| match s {
                    syn::Stmt::Local(l) => match &l.pat {
                        syn::Pat::Ident(id) => Some(id.ident.to_string()),
                        _ => None,
                    },
                    _ => None,
                });
                if matches!(first.as_deref(), Some("a") | Some("b")) {
                    k.element_blocks.push(ops);
                } else {
                    k.single_blocks.push(ops);
                }
            }
            _ => {}
        }
    }
    k
}

/// The kernels of `fn name` in the generated `Model` impl.
pub fn function_kernels(code: &str, name: &str) -> FnKernels {
    let file: syn::File = syn::parse_file(code).expect("generated code parses");
    for item in &file.items {
        if let syn::Item::Impl(imp) = item {
            for it in &imp.items {
                if let syn::ImplItem::Fn(f) = it {
                    if f.sig.ident == name {
                        return kernels_of(&f.block);
                    }
                }
            }
        }
    }
    panic!("no fn {name} in the generated code");
}
