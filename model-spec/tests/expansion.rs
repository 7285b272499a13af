//! Expansion of the bundled specs into `System`s, checked against values
//! computed independently from the paper's numbers (section 2).

use std::path::{Path, PathBuf};
use tros_spec::*;

fn models_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models")
}

fn bundled(name: &str) -> System {
    let path = models_dir().join(name);
    match load(&path) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    }
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

#[test]
fn falling_5kg_lumped_masses_names_and_layout() {
    let s = bundled("falling-5kg.toml");
    assert_eq!(s.name, "falling-5kg");
    assert_eq!(s.dimensions, 2);
    assert_eq!(s.gravity, Gravity::Uniform(vec![0.0, -9.8]));
    // pin, payload, then 21 interior nodes.
    assert_eq!(s.points.len(), 23);
    assert_eq!(s.elements.len(), 22);
    assert_eq!(s.points[0].name, "pin");
    assert_eq!(s.points[0].kind, PointKind::Fixed);
    assert_eq!(s.points[0].origin, PointOrigin::Anchor);
    assert_eq!(s.points[1].name, "payload");
    assert_eq!(s.points[1].origin, PointOrigin::Node);
    for k in 1..22 {
        let p = &s.points[1 + k];
        assert_eq!(p.name, format!("cable[{k}]"));
        assert_eq!(p.origin, PointOrigin::TetherInterior { tether: 0, k });
        assert_eq!(p.kind, PointKind::Free);
    }
    // Tether mass 1100 kg/m³ · 1.5e-4 m² · 30 m = 4.95 kg over 22 elements.
    let element_mass = 4.95 / 22.0;
    assert!(close(element_mass, 0.225, 1e-15));
    for p in &s.points[2..] {
        assert!(close(p.mass, 0.225, 1e-12), "{} has {}", p.name, p.mass);
    }
    assert!(
        close(s.points[1].mass, 5.0 + 0.1125, 1e-12),
        "{}",
        s.points[1].mass
    );
    assert!(close(s.points[0].mass, 0.1125, 1e-12));
    // Total mass is tether + payload.
    let total: f64 = s.points.iter().map(|p| p.mass).sum();
    assert!(close(total, 4.95 + 5.0, 1e-12));
    // EF = 1.6e9 · 1.5e-4 = 2.4e5 N; element rest length 30/22 m.
    let t = &s.tethers[0];
    assert!(close(t.ea, 2.4e5, 1e-12));
    assert!(close(t.mass_per_length, 0.165, 1e-12));
    assert_eq!((t.from, t.to), (0, 1));
    assert_eq!(t.elements, 0..22);
    assert_eq!(t.interior, 2..23);
    assert_eq!(t.law, Law::Bilateral);
    // Element k joins point k-1 and k along the tether.
    let chain: Vec<usize> = std::iter::once(0)
        .chain(2..23)
        .chain(std::iter::once(1))
        .collect();
    for (k, e) in s.elements.iter().enumerate() {
        assert_eq!(e.name, format!("cable#{}", k + 1));
        assert_eq!((e.a, e.b), (chain[k], chain[k + 1]));
        assert!(close(e.rest_length, 30.0 / 22.0, 1e-14));
        assert!(close(e.ea, 2.4e5, 1e-12));
    }
    // dof: payload first (2), then the interior nodes; 22 free points.
    assert_eq!(s.n_dof, 44);
    assert_eq!(s.points[1].dof_offset, 0);
    for k in 1..22 {
        assert_eq!(s.points[1 + k].dof_offset, 2 * k);
    }
    // Interior positions straight along +x, unstretched.
    for k in 1..22 {
        let x = &s.points[1 + k].position;
        assert!(close(x[0], 30.0 * k as f64 / 22.0, 1e-14) && x[1] == 0.0);
        assert_eq!(s.points[1 + k].velocity, vec![0.0, 0.0]);
    }
    assert_eq!(s.initial, Initial::AsGiven);
    assert_eq!(s.solver.method, Method::Rkf45);
    assert_eq!(
        (s.solver.t_end, s.solver.atol, s.solver.rtol),
        (12.0, 1e-12, 1e-11)
    );
    assert_eq!(s.solver.initial_step, None);
    assert_eq!(s.solver.min_step, 1e-14 * 12.0);
    assert_eq!(s.solver.max_step, 12.0);
    assert_eq!(s.solver.max_steps, 100_000_000);
    assert_eq!(s.output.interval, 0.01);
    assert_eq!(
        s.output.shape_times,
        vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0]
    );
    assert!(s.output.plots);
    assert!(s.forces.is_empty());
    let text = std::fs::read_to_string(models_dir().join("falling-5kg.toml")).unwrap();
    assert_eq!(s.spec_hash, fingerprint(&text));
    assert_eq!(
        s.source,
        models_dir().join("falling-5kg.toml").display().to_string()
    );
    // Initial state: q is the free points' positions.
    let (q, v) = s.initial_state();
    assert_eq!(q.len(), 44);
    assert_eq!(&q[0..2], &[30.0, 0.0]);
    assert!(v.iter().all(|x| *x == 0.0));
}

#[test]
fn falling_120kg_differs_only_in_payload() {
    let a = bundled("falling-5kg.toml");
    let b = bundled("falling-120kg.toml");
    assert_eq!(b.name, "falling-120kg");
    assert!(close(b.points[1].mass, 120.0 + 0.1125, 1e-12));
    assert_eq!(a.points.len(), b.points.len());
    assert_eq!(a.elements, b.elements);
    for (p, q) in a.points.iter().zip(&b.points).skip(2) {
        assert_eq!(p, q);
    }
}

#[test]
fn towing_layout_constraints_and_static_start() {
    let s = bundled("towing.toml");
    // tug, cargo, 16 interior nodes = 18 nodes, 17 elements.
    assert_eq!(s.points.len(), 18);
    assert_eq!(s.elements.len(), 17);
    let tug = s.point_index("tug").unwrap();
    let cargo = s.point_index("cargo").unwrap();
    assert_eq!((tug, cargo), (0, 1));
    let line = PointKind::Line {
        origin: vec![0.0, 1.0],
        direction: vec![1.0, 0.0],
    };
    assert_eq!(s.points[tug].kind, line);
    // Tether mass 940 · 5e-4 · 6 = 2.82 kg over 17 elements.
    let element_mass = 940.0 * 5e-4 * 6.0 / 17.0;
    assert!(close(
        s.points[tug].mass,
        7000.0 + element_mass / 2.0,
        1e-12
    ));
    assert!(close(
        s.points[cargo].mass,
        8000.0 + element_mass / 2.0,
        1e-12
    ));
    for p in &s.points[2..] {
        assert!(close(p.mass, element_mass, 1e-12));
    }
    assert!(close(s.tethers[0].ea, 9e8 * 5e-4, 1e-12));
    // One dof per end, two per interior node.
    assert_eq!(s.n_dof, 2 + 2 * 16);
    assert_eq!(
        (
            s.points[0].dof_offset,
            s.points[1].dof_offset,
            s.points[2].dof_offset
        ),
        (0, 1, 2)
    );
    // Interior node k lies at tug + (k/17)(cargo - tug).
    for k in 1..17 {
        let x = &s.points[1 + k].position;
        let s_k = k as f64 / 17.0;
        assert!(close(x[0], 5.0 * s_k, 1e-14) && close(x[1], 1.0 - s_k, 1e-14));
    }
    assert_eq!(
        s.forces,
        vec![ExternalForce {
            point: tug,
            force: vec![-10000.0, 0.0]
        }]
    );
    assert_eq!(
        s.initial,
        Initial::Static {
            held: vec![tug, cargo]
        }
    );
    assert_eq!(s.solver.t_end, 1.8);
    assert_eq!(s.output.interval, 0.005);
    assert_eq!(
        s.output.shape_times,
        vec![0.0, 0.3, 0.6, 0.9, 1.1, 1.4, 1.8]
    );
    // Line coordinates: q = projection on the direction from the origin.
    let (q, _) = s.initial_state();
    assert_eq!(&q[0..2], &[0.0, 0.0]);
    let p = &s.points[cargo];
    assert_eq!(p.coordinates_of(&[7.5, 3.0]), vec![2.5]);
    let mut q = vec![0.0; s.n_dof];
    q[p.dof_offset] = 2.5;
    assert_eq!(p.position_at(&q), vec![7.5, 0.0]);
}

const MINIMAL_3D: &str = r#"
[model]
name = "rig"
dimensions = 3
[[anchor]]
name = "top"
position = [0.0, 0.0, 10.0]
[[node]]
name = "puck"
mass = 2.0
position = [1.0, 2.0, 3.0]
velocity = [0.5, 0.0, 7.0]
constraint = { plane = [0.0, 0.0, 2.0] }
[[node]]
name = "bead"
mass = 1.0
position = [0.0, 0.0, 0.0]
constraint = { line = [3.0, 4.0, 0.0] }
[[node]]
name = "post"
mass = 1.0
position = [5.0, 5.0, 5.0]
constraint = "fixed"
[[tether]]
name = "rope"
from = "top"
to = "puck"
elements = 1
rest_length = 7.0
axial_stiffness = 1000.0
mass_per_length = 0.0
law = "tension-only"
[[tether]]
name = "link"
from = "puck"
to = "post"
elements = 2
rest_length = 4.0
axial_stiffness = 10.0
mass_per_length = 0.5
[solver]
t_end = 2.0
[output]
plots = false
"#;

#[test]
fn constraints_defaults_and_projections_3d() {
    let s = parse(MINIMAL_3D, "rig.toml").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.source, "rig.toml");
    assert_eq!(s.gravity, Gravity::None);
    let puck = &s.points[s.point_index("puck").unwrap()];
    let PointKind::Plane { origin, e1, e2 } = &puck.kind else {
        panic!("{:?}", puck.kind)
    };
    assert_eq!(origin, &vec![1.0, 2.0, 3.0]);
    // Orthonormal and both perpendicular to the normal (0, 0, 1).
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let n = [0.0, 0.0, 1.0];
    for (a, b, want) in [(e1, e1, 1.0), (e2, e2, 1.0), (e1, e2, 0.0)] {
        assert!((dot(a, b) - want).abs() < 1e-15);
    }
    assert!(dot(e1, &n).abs() < 1e-15 && dot(e2, &n).abs() < 1e-15);
    // Right-handed: e1 × e2 = n.
    let cross_z = e1[0] * e2[1] - e1[1] * e2[0];
    assert!((cross_z - 1.0).abs() < 1e-15);
    // Projection of a point off the plane, and the velocity's in-plane part.
    let mut q = vec![0.0; s.n_dof];
    q[puck.dof_offset..puck.dof_offset + 2]
        .copy_from_slice(&puck.coordinates_of(&[4.0, -1.0, 9.0]));
    assert_eq!(puck.position_at(&q), vec![4.0, -1.0, 3.0]);
    let bead = &s.points[s.point_index("bead").unwrap()];
    assert_eq!(
        bead.kind,
        PointKind::Line {
            origin: vec![0.0; 3],
            direction: vec![0.6, 0.8, 0.0]
        }
    );
    assert!((bead.coordinates_of(&[3.0, 4.0, 1.0])[0] - 5.0).abs() < 1e-14);
    let post = s.point_index("post").unwrap();
    assert_eq!(s.points[post].kind, PointKind::Fixed);
    assert_eq!(s.points[post].origin, PointOrigin::Node);
    // dof: puck (2), bead (1), link[1] (3).
    assert_eq!(s.n_dof, 6);
    let link1 = s.point_index("link[1]").unwrap();
    assert_eq!(s.points[link1].dof_offset, 3);
    assert_eq!(s.points[link1].position, vec![3.0, 3.5, 4.0]);
    // Interpolated velocity: half the puck's (the post is fixed).
    assert_eq!(s.points[link1].velocity, vec![0.25, 0.0, 3.5]);
    let (_, v) = s.initial_state();
    assert_eq!(&v[0..2], &[0.5, 0.0]);
    // Masses: massless rope adds nothing; link elements weigh 0.5·2 = 1 kg.
    assert!((puck.mass - 2.5).abs() < 1e-15);
    assert!((s.points[link1].mass - 1.0).abs() < 1e-15);
    assert_eq!(s.tethers[0].law, Law::TensionOnly);
    assert_eq!(s.tethers[1].law, Law::Bilateral);
    assert_eq!(s.tethers[1].interior, link1..link1 + 1);
    assert_eq!(s.elements[1].name, "link#1");
    // Defaults.
    assert_eq!(s.solver.min_step, 1e-14 * 2.0);
    assert_eq!(s.solver.max_step, 2.0);
    assert_eq!(s.output.interval, 0.02);
    assert_eq!(s.output.shape_times, vec![0.0, 0.5, 1.0, 1.5, 2.0]);
    assert!(!s.output.plots);
}

#[test]
fn min_step_default_uses_one_second_floor() {
    let text = MINIMAL_3D.replace("t_end = 2.0", "t_end = 0.5");
    let s = parse(&text, "rig.toml").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.solver.min_step, 1e-14);
}

#[test]
fn solver_method_names() {
    let text = std::fs::read_to_string(models_dir().join("falling-5kg.toml")).unwrap();
    assert!(text.contains("method = \"rkf45\""));
    for (word, method) in [
        ("rkf45", Method::Rkf45),
        ("dopri5", Method::Dopri5),
        ("dop853", Method::Dop853),
    ] {
        let edited = text.replace("method = \"rkf45\"", &format!("method = \"{word}\""));
        match parse(&edited, "falling-5kg.toml") {
            Ok(s) => assert_eq!(s.solver.method, method),
            Err(e) => panic!("{word}: {e}"),
        }
    }
    // Error norm and kinks: defaults and both words.
    let s = parse(&text, "falling-5kg.toml").unwrap();
    assert_eq!(
        (s.solver.error_norm, s.solver.kinks),
        (ErrorNorm::Max, Kinks::Locate)
    );
    let edited = text.replace(
        "method = \"rkf45\"",
        "method = \"rkf45\"\nerror_norm = \"rms\"\nkinks = \"step-across\"",
    );
    let s = parse(&edited, "falling-5kg.toml").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        (s.solver.error_norm, s.solver.kinks),
        (ErrorNorm::Rms, Kinks::StepAcross)
    );
    // Left out, it is RKF45.
    let without = text.replace("method = \"rkf45\"", "");
    assert_eq!(
        parse(&without, "falling-5kg.toml").unwrap().solver.method,
        Method::Rkf45
    );
}

/// `[output] nodes` and `interior_stride`: which points nodes.csv writes,
/// by name, for a spec with two tethers of 6 and 3 elements.
#[test]
fn output_node_selection_names_and_stride() {
    let spec = |output: &str| {
        format!(
            r#"[model]
name = "m"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "mid"
mass = 1.0
position = [6.0, 0.0]
[[node]]
name = "end"
mass = 1.0
position = [9.0, 0.0]
[[tether]]
name = "a"
from = "pin"
to = "mid"
elements = 6
rest_length = 6.0
axial_stiffness = 100.0
mass_per_length = 0.5
[[tether]]
name = "b"
from = "mid"
to = "end"
elements = 3
rest_length = 3.0
axial_stiffness = 100.0
mass_per_length = 0.5
[solver]
t_end = 1.0
{output}
"#
        )
    };
    let written = |output: &str| -> Vec<String> {
        let s = parse(&spec(output), "m.toml").unwrap_or_else(|e| panic!("{e}"));
        s.output
            .nodes
            .points(&s)
            .into_iter()
            .map(|p| s.points[p].name.clone())
            .collect()
    };
    let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let all = names(&[
        "pin", "mid", "end", "a[1]", "a[2]", "a[3]", "a[4]", "a[5]", "b[1]", "b[2]",
    ]);
    assert_eq!(written(""), all);
    assert_eq!(written("[output]\ninterval = 0.1"), all);
    // the stride thins every tether's interior; ends and nodes stay
    assert_eq!(
        written("[output]\ninterior_stride = 2"),
        names(&["pin", "mid", "end", "a[2]", "a[4]", "b[2]"])
    );
    // a tether's name is its ends and interior; rows in point order,
    // whatever the order of the list
    assert_eq!(
        written("[output]\nnodes = [\"b\"]"),
        names(&["mid", "end", "b[1]", "b[2]"])
    );
    // subset and stride together: the stride thins the named tethers'
    // interiors, an interior node named explicitly is kept whatever its k
    assert_eq!(
        written("[output]\nnodes = [\"a[5]\", \"a\", \"end\"]\ninterior_stride = 3"),
        names(&["pin", "mid", "end", "a[3]", "a[5]"])
    );
    // overlapping names write a point once
    assert_eq!(
        written("[output]\nnodes = [\"end\", \"end\", \"b[2]\", \"b\"]\ninterior_stride = 5"),
        names(&["mid", "end", "b[2]"])
    );
    assert_eq!(written("[output]\nnodes = []"), Vec::<String>::new());
    let s = parse(&spec("[output]\ninterior_stride = 2"), "m.toml").unwrap();
    assert_eq!(s.output.nodes.interior_stride, 2);
    assert_eq!(s.output.nodes.names, None);
    assert!(parse(&spec(""), "m.toml").unwrap().output.nodes.is_all());
}

/// A deploying tether's nodes are named `<tether>[k]` by material index
/// for their whole life: `[output] nodes` and `interior_stride` select by
/// that index, over every node it can ever have.
#[test]
fn output_node_selection_of_a_deploying_tether() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/specs/free-space-payout.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let with = |keys: &str| text.replace("\n[output]\n", &format!("\n[output]\n{keys}\n"));
    let s = parse(
        &with("nodes = [\"line\", \"line[7]\"]\ninterior_stride = 50"),
        "p.toml",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = s
        .output
        .nodes
        .points(&s)
        .into_iter()
        .map(|p| s.points[p].name.as_str())
        .collect();
    assert_eq!(
        names,
        [
            "hub",
            "tip",
            "line[7]",
            "line[50]",
            "line[100]",
            "line[150]",
            "line[200]"
        ]
    );
    let e = parse(&with("nodes = [\"line[201]\", \"line[0]\"]"), "p.toml")
        .unwrap_err()
        .lines();
    assert_eq!(e.len(), 2, "{e:?}");
    assert!(
        e[0].contains("output.nodes[0]: tether line deploys at most the material nodes line[1] … line[200]; found \"line[201]\""),
        "{e:?}"
    );
    assert!(
        e[1].ends_with("output.nodes[1]: tether line deploys at most the material nodes line[1] … line[200]; found \"line[0]\" (\"line[0]\" is its `far` end: name it \"tip\")"),
        "{e:?}"
    );
}
