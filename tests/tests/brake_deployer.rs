//! A brake at a node (a spacecraft as a point mass) and at a rigid body
//! (docs/deployment.md, "A brake at a node or a body"): the boundary's
//! tension `N = T₀ + k u²` pulls the newest node back and the deployer
//! forward, and every birth is the impulse pair of any birth there.
//! Checked against the continuum's recoil (the deployer feels `F_mech = N
//! − μu²` on average), against what must hold exactly (momentum through
//! every event, the ledger), and the body against the point it reduces to.

use std::path::Path;

use tros_runtime::simulate::{run, RunOptions};
use tros_runtime::{Model, Outcome, RunRecord, Sample};
use tros_spec::{DeployerLaw, System};

mod common;

mod spacecraft {
    tros_macro::model!("specs/brake-spacecraft.toml");
}

fn text(path: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(path)).unwrap()
}

fn parse(text: &str, name: &str) -> System {
    tros_spec::parse(text, name).unwrap_or_else(|e| panic!("{e}"))
}

fn run_it(system: &System, model: &dyn Model) -> RunRecord {
    // Peaks: the rates test below checks the brake's.
    let opts = RunOptions {
        no_peaks: true,
        ..RunOptions::default()
    };
    let rec = run(system, model, &opts).unwrap();
    assert_eq!(rec.outcome, Outcome::Completed, "{:?}", rec.outcome);
    rec
}

fn point(system: &System, name: &str) -> usize {
    system.points.iter().position(|p| p.name == name).unwrap()
}

/// The continuum of the spec's pair along x (module docs of the spec):
/// `(s, u, V, X)` at `t` (`X` the spacecraft's position) by RK4 at 10⁻⁴ s
/// (its error ~1e-14, far below the discretisation's). Without `recoil`
/// the spacecraft feels the whole `N`, as it would if births did not push
/// it back: what the test tells apart.
fn continuum(system: &System, t_end: f64, recoil: bool) -> [f64; 4] {
    let d = &system.deployers[0];
    let DeployerLaw::Brake { force, coefficient } = d.law else {
        panic!("a brake")
    };
    let mu = system.tethers[d.tether].mass_per_length;
    let own = system.points[d.exit].mass;
    // The far end's own mass: the spec's, before its lumped half element.
    let m = system.points[d.far].mass - d.node_mass / 2.0;
    let l_tot = d.total_length;
    let f = |y: [f64; 4]| {
        let [s, u, v, _] = y;
        let n = force + coefficient * u * u;
        let felt = if recoil { n - mu * u * u } else { n };
        let vd = felt / (own + mu * (l_tot - s));
        [u, -n / (m + mu * s) - vd, vd, v]
    };
    let (ship, far) = (&system.points[d.exit], &system.points[d.far]);
    let u0 = far.velocity[0] - ship.velocity[0];
    let mut y = [d.initial_length, u0, ship.velocity[0], ship.position[0]];
    let steps = (t_end / 1e-4).round() as usize;
    let h = t_end / steps as f64;
    let add = |y: [f64; 4], k: [f64; 4], c: f64| std::array::from_fn(|i| y[i] + c * k[i]);
    for _ in 0..steps {
        let k1 = f(y);
        let k2 = f(add(y, k1, h / 2.0));
        let k3 = f(add(y, k2, h / 2.0));
        let k4 = f(add(y, k3, h));
        y = std::array::from_fn(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    y
}

fn spacecraft_system(l: f64) -> System {
    let t = text("specs/brake-spacecraft.toml")
        .replace("element_length = 0.1 ", &format!("element_length = {l:?} "));
    parse(&t, "specs/brake-spacecraft.toml")
}

#[test]
fn a_brake_at_a_spacecraft_follows_the_continuum_and_its_recoil() {
    // (s, ship's position, ship's velocity) errors at t_end.
    let mut errors: Vec<[f64; 3]> = Vec::new();
    let mut recoil_effect = 0.0;
    for l in [0.4, 0.2, 0.1] {
        let system = spacecraft_system(l);
        let model = common::interpreted(&system);
        let rec = run_it(&system, model.as_ref());
        let last = rec.samples.last().unwrap();
        let ds = last.deployment.unwrap();
        let [s, u, v, x] = continuum(&system, last.t, true);
        let without = continuum(&system, last.t, false);
        recoil_effect = (without[3] - x).abs();
        let ship = point(&system, "ship");
        let (v_ship, x_ship) = (last.velocities[3 * ship], last.positions[3 * ship]);
        let e = [
            (ds.deployed_length - s).abs(),
            (x_ship - x).abs(),
            (v_ship - v).abs(),
        ];
        eprintln!(
            "l = {l}: {} births, s {:.6} against {s:.6} ({:.2e}), ship at {x_ship:.7} against {x:.7} ({:.2e}; {:.4} without the recoil), moving {v_ship:.6} against {v:.6} ({:.2e}), u {:.4} against {u:.4}, ledger {:.2e}",
            rec.deployment.as_ref().unwrap().births,
            ds.deployed_length,
            e[0],
            e[1],
            without[3],
            e[2],
            ds.rate,
            rec.audit.relative_to_peak_kinetic
        );
        // The ledger closes to DOP853's error at rtol 1e-10.
        assert!(
            rec.audit.relative_to_peak_kinetic <= 1e-9,
            "l = {l}: ledger {:e}",
            rec.audit.relative_to_peak_kinetic
        );
        // Momentum along x: the impulse pairs and the boundary's pair are
        // internal (the pair moves along x alone).
        let p = |s: &Sample| -> f64 {
            (0..system.points.len())
                .filter(|&k| system.point_exists(k, s.deployment.unwrap().nodes))
                .map(|k| point_mass(&system, k, s) * s.velocities[3 * k])
                .sum()
        };
        let (p0, p1) = (p(&rec.samples[0]), p(last));
        assert!(
            (p1 - p0).abs() <= 1e-13 * p0.abs(),
            "l = {l}: momentum {p0} → {p1}"
        );
        errors.push(e);
    }
    // Halving l at least halves the errors of the length paid out and of
    // the spacecraft's place (measured: ×2.4 and ×3.4, ×2.8 and ×10).
    for w in errors.windows(2) {
        for k in 0..2 {
            assert!(w[1][k] <= 0.5 * w[0][k], "errors {errors:?}");
        }
    }
    let fine = errors[2];
    // At l = 0.1 m: s within 5e-3 m of 9.53 m; the spacecraft within 3e-3
    // m of the continuum, against the 0.76 m that a spacecraft feeling the
    // whole N (no recoil at births) would be off.
    assert!(fine[0] <= 5e-3, "s off by {:e}", fine[0]);
    assert!(
        fine[1] <= 1e-2 * recoil_effect,
        "the spacecraft off by {:e} m against the recoil's {recoil_effect:e} m",
        fine[1]
    );
    // Its velocity jumps back by μ l u M/(m + M)/M ≈ 1.6e-3 m/s at each
    // birth: within two jumps.
    assert!(fine[2] <= 3.2e-3, "its velocity off by {:e}", fine[2]);
}

/// A point's mass in the sample's state: the deployer's includes its
/// store (`μ (L − (n + ½) l)`).
fn point_mass(system: &System, k: usize, s: &Sample) -> f64 {
    let d = &system.deployers[0];
    let n = s.deployment.unwrap().nodes;
    if k == d.exit {
        system.points[k].mass + d.store_mass(n)
    } else {
        system.points[k].mass
    }
}
