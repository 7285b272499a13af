//! Hand-built systems for the tests (the spec parser is not used here, so
//! these tests pin the compiler alone).
#![allow(dead_code)]

use tros_spec::*;

/// A tiny deterministic random generator (xorshift64*).
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

fn point(
    name: &str,
    mass: f64,
    position: Vec<f64>,
    kind: PointKind,
    dof: usize,
    origin: PointOrigin,
) -> Point {
    let d = position.len();
    Point {
        name: name.into(),
        mass,
        position,
        velocity: vec![0.0; d],
        kind,
        dof_offset: dof,
        origin,
    }
}

fn solver() -> Solver {
    Solver {
        method: Method::Rkf45,
        error_norm: ErrorNorm::Max,
        kinks: Kinks::Locate,
        t_end: 12.0,
        atol: 1e-12,
        rtol: 1e-11,
        initial_step: None,
        min_step: 1e-14,
        max_step: 0.1,
        max_steps: 10_000_000,
    }
}

/// One tether from point `from` to point `to` (both already in `points`),
/// with `n` elements and interior nodes appended; dofs laid out consecutively
/// after `next_dof`. Returns the next free dof.
#[allow(clippy::too_many_arguments)]
pub fn add_tether(
    sys: &mut System,
    name: &str,
    from: usize,
    to: usize,
    n: usize,
    length: f64,
    ea: f64,
    mass_per_length: f64,
    law: Law,
    mut next_dof: usize,
) -> usize {
    let dim = sys.dimensions;
    let l = length / n as f64;
    let tether = sys.tethers.len();
    let (pa, pb) = (
        sys.points[from].position.clone(),
        sys.points[to].position.clone(),
    );
    let first_interior = sys.points.len();
    for k in 1..n {
        let t = k as f64 / n as f64;
        let x: Vec<f64> = pa.iter().zip(&pb).map(|(a, b)| a + t * (b - a)).collect();
        sys.points.push(point(
            &format!("{name}[{k}]"),
            mass_per_length * l,
            x,
            PointKind::Free,
            next_dof,
            PointOrigin::TetherInterior { tether, k },
        ));
        next_dof += dim;
    }
    let interior = first_interior..sys.points.len();
    let first_element = sys.elements.len();
    for k in 0..n {
        let a = if k == 0 { from } else { first_interior + k - 1 };
        let b = if k + 1 == n { to } else { first_interior + k };
        sys.elements.push(Element {
            name: format!("{name}#{}", k + 1),
            tether,
            a,
            b,
            rest_length: l,
            ea,
            law,
        });
    }
    sys.points[from].mass += mass_per_length * l / 2.0;
    sys.points[to].mass += mass_per_length * l / 2.0;
    sys.tethers.push(Tether {
        name: name.into(),
        from,
        to,
        elements: first_element..sys.elements.len(),
        interior,
        rest_length: length,
        ea,
        mass_per_length,
        law,
    });
    sys.n_dof = next_dof;
    sys.n_coords = next_dof;
    next_dof
}

fn empty(name: &str, dim: usize, gravity: Gravity) -> System {
    System {
        name: name.into(),
        source: format!("{name}.toml"),
        spec_hash: fingerprint(name),
        dimensions: dim,
        gravity,
        points: vec![],
        elements: vec![],
        tethers: vec![],
        forces: vec![],
        initial: Initial::AsGiven,
        solver: solver(),
        output: Output {
            interval: 0.01,
            shape_times: vec![],
            plots: false,
            nodes: Default::default(),
        },
        n_dof: 0,
        n_coords: 0,
        bodies: Vec::new(),
        deployers: Vec::new(),
        formulation: Default::default(),
    }
}

/// Paper 2.1: pin at the origin, payload at (30, 0), `n` elements of
/// polyamide (EF = 2.4e5 N, 0.165 kg/m), uniform g = 9.8 down.
pub fn falling(n: usize, payload: f64, law: Law) -> System {
    let mut s = empty("falling", 2, Gravity::Uniform(vec![0.0, -9.8]));
    s.points.push(point(
        "pin",
        0.0,
        vec![0.0, 0.0],
        PointKind::Fixed,
        0,
        PointOrigin::Anchor,
    ));
    s.points.push(point(
        "payload",
        payload,
        vec![30.0, 0.0],
        PointKind::Free,
        0,
        PointOrigin::Node,
    ));
    add_tether(
        &mut s,
        "tether",
        0,
        1,
        n,
        30.0,
        1.6e9 * 1.5e-4,
        1.1e3 * 1.5e-4,
        law,
        2,
    );
    s
}

/// Paper 2.2-like: tug at (0, 1) and cargo at (5, 0), both sliding along x,
/// 6 m of polyethylene, P = 10 kN on the tug in −x.
pub fn towing(n: usize, law: Law) -> System {
    let mut s = empty("towing", 2, Gravity::Uniform(vec![0.0, -9.8]));
    let line = |o: Vec<f64>| PointKind::Line {
        origin: o,
        direction: vec![1.0, 0.0],
    };
    s.points.push(point(
        "tug",
        7000.0,
        vec![0.0, 1.0],
        line(vec![0.0, 1.0]),
        0,
        PointOrigin::Node,
    ));
    s.points.push(point(
        "cargo",
        8000.0,
        vec![5.0, 0.0],
        line(vec![5.0, 0.0]),
        1,
        PointOrigin::Node,
    ));
    add_tether(
        &mut s,
        "rope",
        0,
        1,
        n,
        6.0,
        9e8 * 5e-4,
        940.0 * 5e-4,
        law,
        2,
    );
    s.forces.push(ExternalForce {
        point: 0,
        force: vec![-1e4, 0.0],
    });
    s
}

/// A 3D system exercising every point kind: a fixed anchor, a node on a
/// tilted line, a node in a tilted plane, a free node with an external force.
pub fn mixed3d() -> System {
    let mut s = empty("mixed3d", 3, Gravity::Uniform(vec![0.0, 0.0, -9.81]));
    let inv3 = 1.0 / 3f64.sqrt();
    let inv2 = 1.0 / 2f64.sqrt();
    s.points.push(point(
        "anchor",
        0.0,
        vec![0.0, 0.0, 10.0],
        PointKind::Fixed,
        0,
        PointOrigin::Anchor,
    ));
    s.points.push(point(
        "slider",
        2.0,
        vec![3.0, 1.0, 9.0],
        PointKind::Line {
            origin: vec![3.0, 1.0, 9.0],
            direction: vec![inv3, inv3, inv3],
        },
        0,
        PointOrigin::Node,
    ));
    s.points.push(point(
        "skater",
        3.0,
        vec![6.0, 0.0, 8.0],
        PointKind::Plane {
            origin: vec![6.0, 0.0, 8.0],
            e1: vec![inv2, inv2, 0.0],
            e2: vec![0.0, 0.0, 1.0],
        },
        1,
        PointOrigin::Node,
    ));
    s.points.push(point(
        "buoy",
        4.0,
        vec![6.0, 5.0, 5.0],
        PointKind::Free,
        3,
        PointOrigin::Node,
    ));
    let mut dof = 6;
    dof = add_tether(&mut s, "a", 0, 1, 3, 3.5, 1e5, 0.1, Law::Bilateral, dof);
    dof = add_tether(&mut s, "b", 1, 2, 4, 3.0, 2e5, 0.2, Law::TensionOnly, dof);
    add_tether(&mut s, "c", 2, 3, 2, 6.0, 5e4, 0.3, Law::Bilateral, dof);
    s.forces.push(ExternalForce {
        point: 3,
        force: vec![10.0, -20.0, 30.0],
    });
    s
}

/// A random state near the initial configuration: coordinates perturbed by
/// up to `spread`, rates up to `speed`.
pub fn random_state(sys: &System, rng: &mut Rng, spread: f64, speed: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut q, mut v) = sys.initial_state();
    for x in &mut q {
        *x += rng.uniform(-spread, spread);
    }
    for x in &mut v {
        *x = rng.uniform(-speed, speed);
    }
    (q, v)
}

/// Positions of all points at `q` (via the spec's own `position_at`).
pub fn positions(sys: &System, q: &[f64]) -> Vec<Vec<f64>> {
    sys.points.iter().map(|p| p.position_at(q)).collect()
}

/// `|a − b| ≤ tol·scale`, with a message.
pub fn assert_close(a: f64, b: f64, scale: f64, tol: f64, what: &str) {
    assert!(
        (a - b).abs() <= tol * scale,
        "{what}: {a} vs {b} (|diff| {} > {tol}·{scale})",
        (a - b).abs()
    );
}
