//! Shared helpers of the workspace tests: bundled specs, reproducible random
//! states, and the paper's hand formulas as an independent oracle.
#![allow(dead_code)]

pub mod body;

use std::path::PathBuf;

use tros_runtime::Model;
use tros_spec::{Gravity, Law, PointKind, System};

pub fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../model-spec/models")
}

/// Every bundled spec, sorted by file name.
pub fn bundled_specs() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(models_dir())
        .expect("model-spec/models")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    assert!(!v.is_empty(), "no bundled specs");
    v
}

pub fn load(name: &str) -> System {
    tros_spec::load(&models_dir().join(format!("{name}.toml"))).unwrap_or_else(|e| panic!("{e}"))
}

pub fn parse(text: &str) -> System {
    tros_spec::parse(text, "test.toml").unwrap_or_else(|e| panic!("{e}"))
}

/// The compiled kernels of a bundled model.
pub fn compiled(system: &System) -> Box<dyn Model> {
    let (m, backend) = tros::kernels_for(system, false);
    assert_eq!(
        backend,
        tros::Backend::Compiled,
        "{} should be compiled",
        system.name
    );
    m
}

pub fn interpreted(system: &System) -> Box<dyn Model> {
    Box::new(tros::interpreted::InterpretedModel::new(system))
}

/// The text of a test spec (`tests/specs/…`, relative to this crate).
pub fn spec_text(path: &str) -> String {
    std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path))
        .unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// A run of `system` without the peak tracker, which must complete.
pub fn run_completed(system: &System, model: &dyn Model) -> tros_runtime::RunRecord {
    let opts = tros_runtime::simulate::RunOptions {
        no_peaks: true,
        ..Default::default()
    };
    let rec = tros_runtime::simulate::run(system, model, &opts).unwrap();
    assert_eq!(
        rec.outcome,
        tros_runtime::Outcome::Completed,
        "{:?}",
        rec.outcome
    );
    rec
}

/// xorshift64*: reproducible and dependency-free.
pub struct Rng(u64);
impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    /// Uniform in [-1, 1).
    pub fn sym(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
        2.0 * u - 1.0
    }
}

/// A random state near the initial one: positions moved by up to `dx`
/// (a fraction of an element, so elements are stretched and compressed),
/// velocities up to `dv`.
pub fn random_state(system: &System, rng: &mut Rng, dx: f64, dv: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut q, mut v) = system.initial_state();
    for x in q.iter_mut() {
        *x += dx * rng.sym();
    }
    for x in v.iter_mut() {
        *x += dv * rng.sym();
    }
    (q, v)
}

pub fn positions(system: &System, q: &[f64]) -> Vec<Vec<f64>> {
    system.points.iter().map(|p| p.position_at(q)).collect()
}

/// Gravitational acceleration at `x`: uniform, or `−μ x/|x|³`.
fn gravity_at(system: &System, x: &[f64]) -> Vec<f64> {
    match &system.gravity {
        Gravity::Uniform(g) => g.clone(),
        Gravity::Central { mu, .. } => {
            let r = x.iter().map(|c| c * c).sum::<f64>().sqrt();
            x.iter().map(|c| -mu * c / (r * r * r)).collect()
        }
        Gravity::None => vec![0.0; system.dimensions],
    }
}

/// Gravity potential of mass `m` at `x`: `−m g·x`, or `−μ m/|x|`.
fn gravity_potential(system: &System, m: f64, x: &[f64]) -> f64 {
    match &system.gravity {
        Gravity::Uniform(g) => -m * g.iter().zip(x).map(|(a, b)| a * b).sum::<f64>(),
        Gravity::Central { mu, .. } => -mu * m / x.iter().map(|c| c * c).sum::<f64>().sqrt(),
        Gravity::None => 0.0,
    }
}

/// Axial force of an element by eq. 13/26 (and its tension-only variant).
pub fn hand_tension(law: Law, ea: f64, rest: f64, length: f64) -> f64 {
    let n = ea * (length - rest) / rest;
    match law {
        Law::Bilateral => n,
        Law::TensionOnly => n.max(0.0),
    }
}

/// Physical force on every point by the paper's eq. 15 (plus gravity and the
/// external forces), `dimensions` per point.
pub fn hand_point_forces(system: &System, q: &[f64]) -> Vec<Vec<f64>> {
    let x = positions(system, q);
    let mut f: Vec<Vec<f64>> = system
        .points
        .iter()
        .zip(&x)
        .map(|(p, xp)| {
            gravity_at(system, xp)
                .iter()
                .map(|gi| p.mass * gi)
                .collect()
        })
        .collect();
    for e in &system.elements {
        let d: Vec<f64> = x[e.b].iter().zip(&x[e.a]).map(|(b, a)| b - a).collect();
        let len = d.iter().map(|c| c * c).sum::<f64>().sqrt();
        let n = hand_tension(e.law, e.ea, e.rest_length, len);
        for (k, dk) in d.iter().enumerate() {
            f[e.a][k] += n / len * dk;
            f[e.b][k] -= n / len * dk;
        }
    }
    for ext in &system.forces {
        for (fk, pk) in f[ext.point].iter_mut().zip(&ext.force) {
            *fk += pk;
        }
    }
    f
}

/// Generalized forces from the physical ones: projected on each point's
/// constraint directions.
pub fn hand_generalized_forces(system: &System, q: &[f64]) -> Vec<f64> {
    let fp = hand_point_forces(system, q);
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut out = vec![0.0; system.n_dof];
    for (p, f) in system.points.iter().zip(&fp) {
        let o = p.dof_offset;
        match &p.kind {
            PointKind::Fixed | PointKind::Attached { .. } => {}
            PointKind::Free => out[o..o + system.dimensions].copy_from_slice(f),
            PointKind::Line { direction, .. } => out[o] = dot(direction, f),
            PointKind::Plane { e1, e2, .. } => {
                out[o] = dot(e1, f);
                out[o + 1] = dot(e2, f);
            }
        }
    }
    out
}

/// Energies by eq. 28/30: (kinetic, elastic, gravity, external potential).
pub fn hand_energy(system: &System, q: &[f64], v: &[f64]) -> [f64; 4] {
    let x = positions(system, q);
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut kinetic = 0.0;
    let mut grav = 0.0;
    for (p, xp) in system.points.iter().zip(&x) {
        let o = p.dof_offset;
        let speed2 = match &p.kind {
            PointKind::Fixed | PointKind::Attached { .. } => 0.0,
            PointKind::Free => dot(&v[o..o + system.dimensions], &v[o..o + system.dimensions]),
            PointKind::Line { .. } => v[o] * v[o],
            PointKind::Plane { .. } => v[o] * v[o] + v[o + 1] * v[o + 1],
        };
        kinetic += 0.5 * p.mass * speed2;
        if !matches!(p.kind, PointKind::Fixed) {
            grav += gravity_potential(system, p.mass, xp);
        }
    }
    let mut elastic = 0.0;
    for e in &system.elements {
        let d: Vec<f64> = x[e.b].iter().zip(&x[e.a]).map(|(b, a)| b - a).collect();
        let n = hand_tension(e.law, e.ea, e.rest_length, dot(&d, &d).sqrt());
        elastic += n * n * e.rest_length / (2.0 * e.ea);
    }
    let external = -system
        .forces
        .iter()
        .map(|f| dot(&f.force, &x[f.point]))
        .sum::<f64>();
    [kinetic, elastic, grav, external]
}

/// |a − b| ≤ tol·max(1, |a|, |b|) elementwise, with a message naming the index.
pub fn assert_close(what: &str, a: &[f64], b: &[f64], scale: f64, tol: f64) {
    assert_eq!(a.len(), b.len(), "{what}: lengths differ");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let s = scale.max(x.abs()).max(y.abs());
        assert!(
            (x - y).abs() <= tol * s,
            "{what}[{i}]: {x} vs {y} (tol {tol} × {s})"
        );
    }
}

/// The worst relative disagreement of the peaks' closed-form rates
/// (`Quantities::eval_with_rates`) with central differences of their values
/// along `f = [v, l̇₁, Ẇ, v̇]` (a point system's `q̇ = v`), `l̇₁` and `v̇`
/// random, at the state `y`; and the exit element's alone. A rate without
/// `l₁`'s term would be off by `(∂N/∂l₁) l̇₁`, of the order of the rate.
pub fn rate_errors(model: &dyn Model, system: &System, y: &[f64], seed: u64) -> (f64, f64) {
    use tros_runtime::peaks::{ModelQuantities, Quantities};
    let (q0, v0) = system.initial_state();
    let y0: Vec<f64> = q0.iter().chain(&v0).copied().collect();
    let mut mq = ModelQuantities::new(model, system, &y0);
    let m = mq.len();
    let extra = system.n_coords - system.n_dof;
    let nq = (y.len() + extra) / 2;
    let nv = y.len() - nq;
    let mut x = seed;
    let mut rnd = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    // Velocities of a metre per second between neighbours (a state's own
    // are close to each other: the rates would be near the differences'
    // rounding, u·EA·X/(l ε)).
    let mut y = y.to_vec();
    for v in &mut y[nq..] {
        *v += rnd();
    }
    let y = &y[..];
    let mut f = vec![0.0; y.len()];
    f[..nv].copy_from_slice(&y[nq..]);
    f[nq - 2] = rnd();
    f[nq - 1] = rnd();
    for a in &mut f[nq..] {
        *a = 10.0 * rnd();
    }
    let eps = 1e-6;
    let (mut s, mut r, mut sp, mut sm) = (vec![0.0; m], vec![0.0; m], vec![0.0; m], vec![0.0; m]);
    assert!(mq.eval_with_rates(y, &f, eps, &mut s, &mut r));
    let along = |k: f64| -> Vec<f64> { y.iter().zip(&f).map(|(y, f)| y + k * f).collect() };
    mq.eval(&along(eps), &mut sp);
    mq.eval(&along(-eps), &mut sm);
    let exit = system.deployers[0].exit_element;
    let (mut worst, mut at_exit) = (0.0f64, f64::NAN);
    for i in 0..m {
        if s[i].is_nan() {
            assert!(
                r[i].is_nan(),
                "quantity {i}: a rate for what does not exist"
            );
            continue;
        }
        let diff = (sp[i] - sm[i]) / (2.0 * eps);
        let err = (r[i] - diff).abs() / (r[i].abs() + diff.abs()).max(1e-300);
        worst = worst.max(err);
        if i == exit {
            at_exit = err;
        }
    }
    (worst, at_exit)
}
