//! The equations report (feature `report`): a LaTeX printer of the IR and a
//! Markdown document, rendered with a `tera` template, listing per kind of
//! element and of point the derived equations (energy, tension, forces,
//! Jacobian entries, mass block) exactly as the compiler derived them.

use serde::Serialize;
use tros_spec::{Law, PointKind, System};

use crate::interp::nonzero_block;
use crate::ir::{ExprId, Graph, Op};
use crate::lower::{compile, ModelIr};

const P_ADD: u8 = 1;
const P_MUL: u8 = 2;
const P_UNARY: u8 = 3;
const P_ATOM: u8 = 4;

/// LaTeX of a number: shortest round-trip digits, `a \cdot 10^{b}` for
/// exponents.
pub fn latex_number(v: f64) -> String {
    let s = format!("{:?}", v.abs());
    let body = match s.split_once('e') {
        Some((m, e)) => format!("{m} \\cdot 10^{{{e}}}"),
        None => s.strip_suffix(".0").unwrap_or(&s).to_string(),
    };
    if v < 0.0 {
        format!("-{body}")
    } else {
        body
    }
}

/// LaTeX name of a kernel symbol: `qa0` → `q_{a,1}`, `v1` → `\dot q_{2}`.
pub fn latex_symbol(name: &str) -> String {
    // `fa<k>_<i>`: component i of the element force on attachment k.
    if let Some((k, i)) = name.strip_prefix("fa").and_then(|r| r.split_once('_')) {
        let i = i.parse::<usize>().map_or(0, |i| i + 1);
        return format!("F_{{a{k},{i}}}");
    }
    // The exit element's rest length (a deploying tether's; `l<k>` are a
    // body's rotation entries).
    if name == "exit_l" {
        return "l_1".into();
    }
    // The store's mass at a deployer's node.
    if name == "store_m" {
        return "m_{\\mathrm{store}}".into();
    }
    let digits = name.trim_start_matches(|c: char| c.is_ascii_alphabetic());
    let prefix = &name[..name.len() - digits.len()];
    let i = digits.parse::<usize>().map(|i| i + 1).unwrap_or(0);
    match prefix {
        "qa" => format!("q_{{a,{i}}}"),
        "qb" => format!("q_{{b,{i}}}"),
        "qe" => format!("q_{{E,{i}}}"),
        "q" => format!("q_{{{i}}}"),
        "v" => format!("\\dot q_{{{i}}}"),
        "f" => format!("F_{{{i}}}"),
        "bq" => format!("q_{{B,{i}}}"),
        "w" => format!("u_{{{i}}}"),
        "ab" => format!("\\dot u_{{{i}}}"),
        "o" => format!("R_{{0,{i}}}"),
        "l" => format!("\\Lambda_{{{}{}}}", (i - 1) / 3 + 1, (i - 1) % 3 + 1),
        _ => format!("\\mathrm{{{name}}}"),
    }
}

/// Prints IR nodes as LaTeX; nodes with a name (given, or shared and
/// numbered by [`LatexPrinter::share`]) print as that name.
pub struct LatexPrinter<'g> {
    g: &'g Graph,
    names: Vec<Option<String>>,
}

impl<'g> LatexPrinter<'g> {
    pub fn new(g: &'g Graph) -> Self {
        LatexPrinter {
            g,
            names: vec![None; g.len()],
        }
    }

    /// Print `id` as `name` from now on.
    pub fn name(&mut self, id: ExprId, name: &str) {
        if !matches!(self.g.op(id), Op::Const(_) | Op::Sym(_)) {
            self.names[id.index()] = Some(name.to_string());
        }
    }

    /// Name every non-trivial node used more than once among `outputs` as
    /// `t_k`; returns the definitions `(name, latex)` in dependency order.
    pub fn share(&mut self, outputs: &[ExprId]) -> Vec<(String, String)> {
        let order = self.g.reachable(outputs);
        let mut uses = vec![0u32; self.g.len()];
        for &id in &order {
            for c in self.g.op(id).operands() {
                uses[c.index()] += 1;
            }
        }
        let mut defs = Vec::new();
        let mut temps = 0;
        for &id in &order {
            let trivial = matches!(self.g.op(id), Op::Const(_) | Op::Sym(_) | Op::Neg(_));
            if trivial {
                continue;
            }
            let named = self.names[id.index()].clone();
            if named.is_some() || uses[id.index()] >= 2 {
                // Define it by its structure, then refer to it by name.
                self.names[id.index()] = None;
                let body = self.latex(id);
                let name = named.unwrap_or_else(|| {
                    temps += 1;
                    format!("t_{{{temps}}}")
                });
                self.names[id.index()] = Some(name.clone());
                defs.push((name, body));
            }
        }
        defs
    }

    pub fn latex(&self, id: ExprId) -> String {
        self.render(id).0
    }

    fn operand(&self, id: ExprId, min: u8) -> String {
        let (s, p) = self.render(id);
        if p >= min {
            s
        } else {
            format!("\\left({s}\\right)")
        }
    }

    fn render(&self, id: ExprId) -> (String, u8) {
        if let Some(n) = &self.names[id.index()] {
            return (n.clone(), P_ATOM);
        }
        match self.g.op(id) {
            Op::Const(c) => (latex_number(c), if c < 0.0 { P_UNARY } else { P_ATOM }),
            Op::Sym(s) => (latex_symbol(self.g.symbol_name(s)), P_ATOM),
            Op::Add(a, b) if self.g.as_const(a).is_some() && self.g.as_const(b).is_none() => {
                let c = self.g.as_const(a).unwrap_or(0.0);
                let x = self.operand(b, P_ADD);
                if c < 0.0 {
                    (format!("{x} - {}", latex_number(-c)), P_ADD)
                } else {
                    (format!("{x} + {}", latex_number(c)), P_ADD)
                }
            }
            Op::Add(a, b) => {
                let (l, r) = (self.operand(a, P_ADD), self.render(b));
                if r.0.starts_with('-') {
                    (format!("{l} {}", r.0), P_ADD)
                } else {
                    (format!("{l} + {}", self.operand(b, P_ADD)), P_ADD)
                }
            }
            Op::Sub(a, b) => (
                format!("{} - {}", self.operand(a, P_ADD), self.operand(b, P_MUL)),
                P_ADD,
            ),
            Op::Mul(a, b) => {
                let l = self.operand(a, P_MUL);
                let r = self.operand(b, P_MUL);
                let sep = if self.g.as_const(b).is_some()
                    || r.starts_with(|c: char| c.is_ascii_digit())
                {
                    " \\cdot "
                } else {
                    " \\, "
                };
                (format!("{l}{sep}{r}"), P_MUL)
            }
            Op::Div(a, b) => (
                format!("\\frac{{{}}}{{{}}}", self.latex(a), self.latex(b)),
                P_ATOM,
            ),
            Op::Neg(a) => (format!("-{}", self.operand(a, P_MUL)), P_UNARY),
            Op::Recip(a) => (format!("\\frac{{1}}{{{}}}", self.latex(a)), P_ATOM),
            Op::Powi(a, n) if n < 0 => {
                let base = self.operand(a, P_ATOM);
                let p = if n == -1 {
                    base
                } else {
                    format!("{base}^{{{}}}", -n)
                };
                (format!("\\frac{{1}}{{{p}}}"), P_ATOM)
            }
            Op::Powi(a, n) => (format!("{}^{{{n}}}", self.operand(a, P_ATOM)), P_ATOM),
            Op::Sqrt(a) => (format!("\\sqrt{{{}}}", self.latex(a)), P_ATOM),
            Op::Relu(a) => (format!("\\max\\left({}, 0\\right)", self.latex(a)), P_ATOM),
            Op::Step(a) => (format!("H\\left({}\\right)", self.latex(a)), P_ATOM),
            Op::Sin(a) => (format!("\\sin\\left({}\\right)", self.latex(a)), P_ATOM),
            Op::Cos(a) => (format!("\\cos\\left({}\\right)", self.latex(a)), P_ATOM),
        }
    }
}

#[derive(Serialize)]
struct Eq {
    lhs: String,
    rhs: String,
}

#[derive(Serialize)]
struct KindSection {
    title: String,
    instances: String,
    definitions: Vec<Eq>,
    equations: Vec<Eq>,
}

#[derive(Serialize)]
struct Report {
    name: String,
    source: String,
    spec_hash: String,
    version: &'static str,
    elements: Vec<KindSection>,
    points: Vec<KindSection>,
}

const TEMPLATE: &str = r#"# Equations of `{{ name }}`

Derived by tros-codegen {{ version }} from `{{ source }}` (spec hash `{{ spec_hash }}`).
Symbols: $q_{a,i}$, $q_{b,i}$ are the generalized coordinates of an element's
ends, $q_i$, $\dot q_i$ those of a point and their rates, $F_i$ the total
generalized force on a point; $H$ is the Heaviside step ($H(0) = 0$).
Numbers are the folded constants of the kernels.

## Element kinds
{% for k in elements %}
### {{ loop.index }}. {{ k.title }}

{{ k.instances }}
{% if k.definitions %}
where
{% for d in k.definitions %}
$$ {{ d.lhs }} = {{ d.rhs }} $$
{% endfor %}{% endif %}
{% for e in k.equations %}
$$ {{ e.lhs }} = {{ e.rhs }} $$
{% endfor %}
{% endfor %}
## Point kinds
{% for k in points %}
### {{ loop.index }}. {{ k.title }}

{{ k.instances }}
{% if k.definitions %}
where
{% for d in k.definitions %}
$$ {{ d.lhs }} = {{ d.rhs }} $$
{% endfor %}{% endif %}
{% for e in k.equations %}
$$ {{ e.lhs }} = {{ e.rhs }} $$
{% endfor %}
{% endfor %}"#;

fn kind_name(k: &PointKind) -> &'static str {
    match k {
        PointKind::Fixed => "fixed",
        PointKind::Free => "free",
        PointKind::Line { .. } => "on a line",
        PointKind::Attached { .. } => "attached to a body",
        PointKind::Plane { .. } => "in a plane",
    }
}

/// An element end's kind; a body's attachment reads its frame position.
fn end_name(k: &crate::lower::ElementKernel, end: usize) -> &'static str {
    if k.attached[end].is_some() {
        "attached to a body"
    } else if end == 0 {
        kind_name(&k.kind_a)
    } else {
        kind_name(&k.kind_b)
    }
}

fn element_sections(ir: &ModelIr, system: &System) -> Vec<KindSection> {
    let g = &ir.graph;
    ir.elements
        .iter()
        .map(|k| {
            let mut p = LatexPrinter::new(g);
            p.name(k.length, "L");
            p.name(k.tension, "N");
            let n = k.n_local();
            let jac = nonzero_block(&k.jacobian, n);
            let mut outputs = vec![k.length, k.tension, k.energy, k.strain];
            outputs.extend(&k.force);
            outputs.extend(jac.iter().map(|e| e.2));
            let defs = p.share(&outputs);
            let coord = |i: usize| {
                let name = g.symbol_name(match g.node(k.coords[i]) {
                    crate::ir::Node::Sym(s) => s,
                    _ => 0,
                });
                latex_symbol(name)
            };
            let mut eqs = vec![
                Eq {
                    lhs: "V".into(),
                    rhs: p.latex(k.energy),
                },
                Eq {
                    lhs: "\\varepsilon".into(),
                    rhs: p.latex(k.strain),
                },
            ];
            for i in 0..n {
                eqs.push(Eq {
                    lhs: format!("F_{{{}}}", coord(i)),
                    rhs: p.latex(k.force[i]),
                });
            }
            for (r, c, e) in &jac {
                eqs.push(Eq {
                    lhs: format!(
                        "\\frac{{\\partial F_{{{}}}}}{{\\partial {}}}",
                        coord(*r),
                        coord(*c)
                    ),
                    rhs: p.latex(*e),
                });
            }
            let count: usize = k.runs.iter().map(|r| r.count).sum();
            let first = &system.elements[k.runs[0].element].name;
            let deployed = if k.runs.iter().any(|r| r.is_dynamic()) {
                " (a deploying tether's: those whose nodes are born)"
            } else {
                ""
            };
            let law = match k.law {
                Law::Bilateral => "bilateral",
                Law::TensionOnly => "tension-only",
            };
            KindSection {
                title: format!(
                    "{law}, EF = {} N, l = {} m, ends {} – {}",
                    k.ea,
                    k.rest_length,
                    end_name(k, 0),
                    end_name(k, 1)
                ),
                instances: format!(
                    "{count} element(s){deployed}, first `{first}`, in {} run(s).",
                    k.runs.len()
                ),
                definitions: defs.into_iter().map(|(lhs, rhs)| Eq { lhs, rhs }).collect(),
                equations: eqs,
            }
        })
        .collect()
}

/// The exit element of a deploying tether: its softened energy in the
/// node's coordinates and `l₁`, its force on the node and `∂U₁/∂l₁`.
fn exit_section(ir: &ModelIr, system: &System) -> Option<KindSection> {
    let d = ir.deploy.as_ref()?;
    let k = &d.exit;
    let g = &ir.graph;
    let mut p = LatexPrinter::new(g);
    p.name(k.length, "D");
    p.name(k.tension, "N_1");
    let mut outputs = vec![k.length, k.tension, k.energy, k.strain, k.energy_rate];
    outputs.extend(&k.force);
    let defs = p.share(&outputs);
    let mut eqs = vec![
        Eq {
            lhs: "V_1".into(),
            rhs: p.latex(k.energy),
        },
        Eq {
            lhs: "\\varepsilon_1".into(),
            rhs: p.latex(k.strain),
        },
        Eq {
            lhs: "\\frac{\\partial V_1}{\\partial l_1}".into(),
            rhs: p.latex(k.energy_rate),
        },
    ];
    let dim = ir.dimensions;
    for (i, f) in k.force.iter().enumerate() {
        let q = if i < dim {
            format!("qa{i}")
        } else {
            format!("qe{}", i - dim)
        };
        eqs.push(Eq {
            lhs: format!("F_{{{}}}", latex_symbol(&q)),
            rhs: p.latex(*f),
        });
    }
    let law = match k.law {
        Law::Bilateral => "bilateral",
        Law::TensionOnly => "tension-only",
    };
    Some(KindSection {
        title: format!(
            "exit element, {law}, EF = {} N, l₁ from the state, softened to l_s = {} m, regularised by δ = {:e} m",
            k.ea, k.softening, k.regularisation
        ),
        instances: format!(
            "1 element, `{}`, from the newest node (of {} the tether can have) to the exit.",
            system.elements[d.exit_element].name, d.capacity
        ),
        definitions: defs.into_iter().map(|(lhs, rhs)| Eq { lhs, rhs }).collect(),
        equations: eqs,
    })
}

/// The newest nominal element of a deploying tether: its compliance
/// `q(l₁) = l + l₁ − p(l₁)` and `∂V/∂l₁`.
fn newest_section(ir: &ModelIr, system: &System) -> Option<KindSection> {
    let d = ir.deploy.as_ref()?;
    let k = &d.newest;
    let g = &ir.graph;
    let mut p = LatexPrinter::new(g);
    p.name(k.length, "L");
    p.name(k.tension, "N");
    let mut outputs = vec![k.length, k.tension, k.energy, k.strain, k.energy_rate];
    outputs.extend(&k.force);
    let defs = p.share(&outputs);
    let mut eqs = vec![
        Eq {
            lhs: "V".into(),
            rhs: p.latex(k.energy),
        },
        Eq {
            lhs: "\\frac{\\partial V}{\\partial l_1}".into(),
            rhs: p.latex(k.energy_rate),
        },
    ];
    let dim = ir.dimensions;
    for (i, f) in k.force.iter().enumerate() {
        let q = if i < dim {
            format!("qa{i}")
        } else {
            format!("qb{}", i - dim)
        };
        eqs.push(Eq {
            lhs: format!("F_{{{}}}", latex_symbol(&q)),
            rhs: p.latex(*f),
        });
    }
    let tether = &system.tethers[system.elements[d.exit_element].tether];
    Some(KindSection {
        title: format!(
            "newest element of `{}`, EF = {} N, l = {} m, compliance l + l₁ − p(l₁) (from l − l_s after a birth to l at the next)",
            tether.name, k.ea, system.elements[d.first_element].rest_length
        ),
        instances: format!(
            "1 element, `{}#n`, from node n − 1 (the far end for n = 1) to the newest node n, while n ≥ 1.",
            tether.name
        ),
        definitions: defs.into_iter().map(|(lhs, rhs)| Eq { lhs, rhs }).collect(),
        equations: eqs,
    })
}

/// `T`, `V_g`, `V_P` (when there is one) and the generalized forces `Q_i`
/// of a point or node kind.
fn energies_and_forces(p: &LatexPrinter, energies: [ExprId; 3], force: &[ExprId]) -> Vec<Eq> {
    let [kinetic, gravity, external] = energies;
    let mut eqs = vec![
        Eq {
            lhs: "T".into(),
            rhs: p.latex(kinetic),
        },
        Eq {
            lhs: "V_g".into(),
            rhs: p.latex(gravity),
        },
    ];
    if external != Graph::ZERO {
        eqs.push(Eq {
            lhs: "V_P".into(),
            rhs: p.latex(external),
        });
    }
    eqs.extend(force.iter().enumerate().map(|(i, &f)| Eq {
        lhs: format!("Q_{{{}}}", i + 1),
        rhs: p.latex(f),
    }));
    eqs
}

fn point_sections(ir: &ModelIr, system: &System) -> Vec<KindSection> {
    let g = &ir.graph;
    ir.points
        .iter()
        .map(|k| {
            let mut p = LatexPrinter::new(g);
            let n = k.n_dof;
            let mass = nonzero_block(&k.mass_matrix, n);
            let jac = nonzero_block(&k.jacobian, n);
            let mut outputs = vec![k.kinetic, k.gravity, k.external];
            outputs.extend(&k.position);
            outputs.extend(&k.force);
            outputs.extend(&k.acceleration);
            let defs = p.share(&outputs);
            let axis = ["x", "y", "z"];
            let mut eqs: Vec<Eq> = k
                .position
                .iter()
                .enumerate()
                .map(|(i, &x)| Eq {
                    lhs: axis[i].to_string(),
                    rhs: p.latex(x),
                })
                .collect();
            if n > 0 {
                eqs.extend(energies_and_forces(
                    &p,
                    [k.kinetic, k.gravity, k.external],
                    &k.force,
                ));
                for (r, c, e) in &jac {
                    eqs.push(Eq {
                        lhs: format!(
                            "\\frac{{\\partial Q_{{{}}}}}{{\\partial q_{{{}}}}}",
                            r + 1,
                            c + 1
                        ),
                        rhs: p.latex(*e),
                    });
                }
                for (r, c, e) in &mass {
                    eqs.push(Eq {
                        lhs: format!("M_{{{}{}}}", r + 1, c + 1),
                        rhs: p.latex(*e),
                    });
                }
                for i in 0..n {
                    eqs.push(Eq {
                        lhs: format!("\\ddot q_{{{}}}", i + 1),
                        rhs: p.latex(k.acceleration[i]),
                    });
                }
            }
            let count: usize = k.runs.iter().map(|r| r.count).sum();
            let first = &system.points[k.runs[0].point].name;
            KindSection {
                title: if n > 0 {
                    format!("{}, m = {} kg", kind_name(&k.kind), k.mass)
                } else {
                    "fixed".into()
                },
                instances: format!(
                    "{count} point(s), first `{first}`, in {} run(s).",
                    k.runs.len()
                ),
                definitions: defs.into_iter().map(|(lhs, rhs)| Eq { lhs, rhs }).collect(),
                equations: eqs,
            }
        })
        .collect()
}

/// The rigid body (kinematics, constant mass matrix, accelerations) and its
/// node kinds (position, energies, forces, accelerations).
fn body_sections(ir: &ModelIr, system: &System) -> Vec<KindSection> {
    let g = &ir.graph;
    let b = ir.body.as_ref().expect("a body system");
    let mut out = Vec::new();
    let mut p = LatexPrinter::new(g);
    let mut outputs = b.coordinate_rates.clone();
    outputs.extend(&b.acceleration);
    outputs.extend(&b.reference_acceleration);
    outputs.extend([b.kinetic, b.gravity]);
    let defs = p.share(&outputs);
    let mut eqs: Vec<Eq> = b
        .coordinate_rates
        .iter()
        .enumerate()
        .map(|(i, &e)| Eq {
            lhs: format!("\\dot q_{{B,{}}}", i + 1),
            rhs: p.latex(e),
        })
        .collect();
    eqs.push(Eq {
        lhs: "T_B".into(),
        rhs: p.latex(b.kinetic),
    });
    eqs.push(Eq {
        lhs: "V_{g,B}".into(),
        rhs: p.latex(b.gravity),
    });
    for (e, &m) in b.mass_matrix.iter().enumerate() {
        if m != 0.0 {
            eqs.push(Eq {
                lhs: format!("M_{{B,{}{}}}", e / 6 + 1, e % 6 + 1),
                rhs: latex_number(m),
            });
        }
    }
    let relative = b.reference_acceleration.iter().any(|&e| e != Graph::ZERO);
    for (i, &e) in b.acceleration.iter().enumerate() {
        eqs.push(Eq {
            lhs: if relative {
                format!("\\dot u_{{{}}} - \\dot u_{{0,{}}}", i + 1, i + 1)
            } else {
                format!("\\dot u_{{{}}}", i + 1)
            },
            rhs: p.latex(e),
        });
    }
    for (i, &e) in b.reference_acceleration.iter().enumerate() {
        if e != Graph::ZERO {
            eqs.push(Eq {
                lhs: format!("\\dot u_{{0,{}}}", i + 1),
                rhs: p.latex(e),
            });
        }
    }
    out.push(KindSection {
        title: format!(
            "rigid body `{}` ({:?}, {:?})",
            b.name, b.formulation, b.attitude
        ),
        instances: match &ir.deploy {
            None => format!(
                "Coordinates $q_B$ = (R₀, attitude) at q[{}..], velocities $u$ at v[{}..]; \\
             $F_{{a,k}}$ are the element forces on attachment k.",
                b.coord_offset, b.dof_offset
            ),
            // A deploying body's unknowns follow the deployed nodes.
            Some(d) => format!(
                "Coordinates $q_B$ = (R₀, attitude) at q[{0} + 3n..], velocities $u$ at \\
                 v[{0} + 3n..] with n nodes deployed; $F_{{a,k}}$ are the element forces on \\
                 attachment k; $m_s$ (store\\_m) is the stored tether's mass at the exit \\
                 attachment, $\\mu (L - (n + \\tfrac12) l)$.",
                d.first_dof
            ),
        },
        definitions: defs.into_iter().map(|(lhs, rhs)| Eq { lhs, rhs }).collect(),
        equations: eqs,
    });
    for k in &b.nodes {
        let mut p = LatexPrinter::new(g);
        let mut outputs = vec![k.kinetic, k.gravity, k.external];
        outputs.extend(&k.position);
        outputs.extend(&k.force);
        outputs.extend(&k.acceleration);
        let defs = p.share(&outputs);
        let axis = ["X", "Y", "Z"];
        let mut eqs: Vec<Eq> = k
            .position
            .iter()
            .enumerate()
            .map(|(i, &x)| Eq {
                lhs: axis[i].to_string(),
                rhs: p.latex(x),
            })
            .collect();
        eqs.extend(energies_and_forces(
            &p,
            [k.kinetic, k.gravity, k.external],
            &k.force,
        ));
        for i in 0..3 {
            eqs.push(Eq {
                lhs: format!("\\ddot q_{{{}}}", i + 1),
                rhs: p.latex(k.acceleration[i]),
            });
        }
        let count: usize = k.runs.iter().map(|r| r.count).sum();
        let first = &system.points[k.runs[0].point].name;
        out.push(KindSection {
            title: format!("node, m = {} kg", k.mass),
            instances: format!(
                "{count} node(s), first `{first}`, in {} run(s).",
                k.runs.len()
            ),
            definitions: defs.into_iter().map(|(lhs, rhs)| Eq { lhs, rhs }).collect(),
            equations: eqs,
        });
    }
    out
}

/// Markdown (with `$$` LaTeX) of the equations the compiler derived for each
/// kind of element and point of `system`.
pub fn equations_markdown(system: &System) -> String {
    let ir = compile(system);
    let report = Report {
        name: ir.name.clone(),
        source: ir.source.clone(),
        spec_hash: ir.spec_hash.clone(),
        version: env!("CARGO_PKG_VERSION"),
        elements: element_sections(&ir, system)
            .into_iter()
            .chain(exit_section(&ir, system))
            .chain(newest_section(&ir, system))
            .collect(),
        points: match &ir.body {
            Some(_) => body_sections(&ir, system),
            None => point_sections(&ir, system),
        },
    };
    let ctx = tera::Context::from_serialize(&report).expect("report context serializes");
    tera::Tera::one_off(TEMPLATE, &ctx, false).expect("the report template renders")
}
