//! A brake at a node (a spacecraft as a point mass) and at a rigid body
//! (docs/deployment.md, "A brake at a node or a body"): the boundary's
//! tension `N = T₀ + k u²` pulls the newest node back and the deployer
//! forward, and every birth is the impulse pair of any birth there.
//! Checked against the continuum's recoil (the deployer feels `F_mech = N
//! − μu²` on average), against what must hold exactly (momentum through
//! every event, the ledger), and the body against the point it reduces to.

use tros_runtime::Sample;
use tros_spec::{DeployerLaw, System};

mod common;

mod spacecraft {
    tros_macro::model!("specs/brake-spacecraft.toml");
}
mod body {
    tros_macro::model!("specs/brake-body.toml");
}

use common::{run_completed as run_it, spec_text as text};

fn parse(text: &str, name: &str) -> System {
    tros_spec::parse(text, name).unwrap_or_else(|e| panic!("{e}"))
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
        let halved = w[1][..2]
            .iter()
            .zip(&w[0][..2])
            .all(|(fine, coarse)| *fine <= 0.5 * coarse);
        assert!(halved, "errors {errors:?}");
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

/// The spacecraft spec spinning: the end mass leaves sideways as well, so
/// the pair turns while it pays out.
fn spinning(system: &mut System) {
    let (ship, tip) = (point(system, "ship"), point(system, "tip"));
    system.points[ship].velocity = vec![-0.1, 0.2, 0.05];
    system.points[tip].velocity = vec![3.0, 0.8, -0.4];
}

/// Linear and angular momentum (about the origin) of what exists, and the
/// scale `Σ m |x| |v|` they are judged against.
fn momenta(system: &System, s: &Sample) -> ([f64; 3], [f64; 3], f64) {
    let n = s.deployment.unwrap().nodes;
    let (mut p, mut h, mut scale) = ([0.0; 3], [0.0; 3], 0.0);
    for k in (0..system.points.len()).filter(|&k| system.point_exists(k, n)) {
        let m = point_mass(system, k, s);
        let (x, v) = (
            &s.positions[3 * k..3 * k + 3],
            &s.velocities[3 * k..3 * k + 3],
        );
        for i in 0..3 {
            p[i] += m * v[i];
        }
        h[0] += m * (x[1] * v[2] - x[2] * v[1]);
        h[1] += m * (x[2] * v[0] - x[0] * v[2]);
        h[2] += m * (x[0] * v[1] - x[1] * v[0]);
        let norm = |a: &[f64]| a.iter().map(|c| c * c).sum::<f64>().sqrt();
        scale += m * norm(x) * norm(v);
    }
    (p, h, scale)
}

#[test]
fn a_spinning_spacecraft_with_a_brake_keeps_its_momentum_through_100_births() {
    let mut system = parse(
        &text("specs/brake-spacecraft.toml"),
        "specs/brake-spacecraft.toml",
    );
    system.solver.t_end = 6.0;
    spinning(&mut system);
    let rec = run_it(&system, &spacecraft::Kernels);
    let births = rec.deployment.as_ref().unwrap().births;
    let (p0, h0, scale) = momenta(&system, &rec.samples[0]);
    let (mut dp, mut dh) = (0.0f64, 0.0f64);
    for s in &rec.samples {
        let (p, h, _) = momenta(&system, s);
        for i in 0..3 {
            dp = dp.max((p[i] - p0[i]).abs());
            dh = dh.max((h[i] - h0[i]).abs());
        }
    }
    let p_norm = p0.iter().map(|c| c * c).sum::<f64>().sqrt();
    eprintln!(
        "{births} births, |Δp| {:.2e} of {p_norm:.3}, |ΔH| {:.2e} of Σ m|x||v| {scale:.3}, ledger {:.2e}",
        dp,
        dh,
        rec.audit.relative_to_peak_kinetic
    );
    assert!(births >= 100, "{births} births");
    // The boundary's pair and every birth's impulse pair are internal:
    // momentum holds to rounding (1e-12 relative: a few hundred roundings
    // of the totals).
    assert!(dp <= 1e-12 * p_norm, "linear momentum drifts {dp:e}");
    assert!(dh <= 1e-12 * scale, "angular momentum drifts {dh:e}");
    assert!(
        rec.audit.relative_to_peak_kinetic <= 1e-9,
        "ledger {:e}",
        rec.audit.relative_to_peak_kinetic
    );
    // The interpreter runs the same kernels: the same run to rounding.
    let interp = common::interpreted(&system);
    let other = run_it(&system, interp.as_ref());
    let (a, b) = (rec.samples.last().unwrap(), other.samples.last().unwrap());
    assert_eq!(a.q.len(), b.q.len());
    let worst = a
        .positions
        .iter()
        .zip(&b.positions)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    eprintln!("compiled and interpreted differ by {worst:.2e} m");
    assert!(
        worst <= 1e-9,
        "compiled and interpreted differ by {worst:e} m"
    );
}

/// The brake's tension rate `2 k u u̇`, `u̇` relative to the moving
/// spacecraft, is the derivative of its tension (the peaks' closed form).
#[test]
fn the_peaks_rate_of_a_brake_at_a_spacecraft_is_the_derivative() {
    let mut system = parse(
        &text("specs/brake-spacecraft.toml"),
        "specs/brake-spacecraft.toml",
    );
    system.solver.t_end = 2.0;
    spinning(&mut system);
    let rec = run_it(&system, &spacecraft::Kernels);
    let k = rec.samples.len();
    for (j, s) in [1, k / 2, k - 1].into_iter().enumerate() {
        let s = &rec.samples[s];
        let y: Vec<f64> = s.q.iter().chain(&s.v).copied().collect();
        let (worst, exit) = common::rate_errors(&spacecraft::Kernels, &system, &y, 20 + j as u64);
        eprintln!(
            "t = {}, {} nodes: worst {worst:.2e}, exit {exit:.2e}",
            s.t,
            s.deployment.unwrap().nodes
        );
        assert!(worst < 1e-6, "at {}: {worst:e}", s.t);
        assert!(exit < 1e-6, "the brake's rate at {}: {exit:e}", s.t);
    }
}

#[test]
fn a_brake_at_a_body_moves_it_as_the_point_mass_it_reduces_to() {
    // The body along the line of the forces does not turn: in both
    // formulations it must move as brake-spacecraft.toml's point mass, its
    // port as the ship, every node alike (births at the same times).
    let point_system = parse(
        &text("specs/brake-spacecraft.toml"),
        "specs/brake-spacecraft.toml",
    );
    let point_rec = run_it(&point_system, &spacecraft::Kernels);
    let frame_system = parse(&text("specs/brake-body.toml"), "specs/brake-body.toml");
    let inertial_text = text("specs/brake-body.toml")
        .replace("formulation = \"body-frame\"", "formulation = \"inertial\"");
    let inertial_system = parse(&inertial_text, "brake-body-inertial.toml");
    let frame_rec = run_it(&frame_system, &body::Kernels);
    let interp = common::interpreted(&inertial_system);
    let inertial_rec = run_it(&inertial_system, interp.as_ref());
    let births = point_rec.deployment.as_ref().unwrap().births;
    for (what, system, rec) in [
        ("body frame", &frame_system, &frame_rec),
        ("inertial", &inertial_system, &inertial_rec),
    ] {
        let d = rec.deployment.as_ref().unwrap();
        assert_eq!(d.births, births, "{what}");
        for (a, b) in d
            .events
            .iter()
            .zip(&point_rec.deployment.as_ref().unwrap().events)
        {
            assert!(
                (a.t - b.t).abs() <= 1e-9,
                "{what}: a birth at {} against {}",
                a.t,
                b.t
            );
        }
        // Every point both runs have (by name; the port is the ship), where
        // both have it deployed.
        let layout = rec.deploy_layout.unwrap();
        let pairs: Vec<(usize, usize)> = system
            .points
            .iter()
            .enumerate()
            .filter_map(|(i, p)| {
                let name = if p.name == "ship.port" {
                    "ship"
                } else {
                    &p.name
                };
                point_system
                    .points
                    .iter()
                    .position(|x| x.name == name)
                    .map(|j| (i, j))
            })
            .collect();
        let mut worst = 0.0f64;
        for (x, y) in rec.samples.iter().zip(&point_rec.samples) {
            let n = x.deployment.unwrap().nodes.min(y.deployment.unwrap().nodes);
            for &(i, j) in pairs.iter().filter(|&&(i, _)| layout.point_exists(i, n)) {
                for c in 0..3 {
                    worst = worst.max((x.positions[3 * i + c] - y.positions[3 * j + c]).abs());
                }
            }
        }
        eprintln!(
            "{what}: {} births, differs from the point mass by {worst:.2e} m, ledger {:.2e}",
            d.births, rec.audit.relative_to_peak_kinetic
        );
        // DOP853 at rtol 1e-10 over ~10 m and 5 s: each run's global error
        // is ~1e-9 m (measured: they agree to 6e-11 m). A newborn's
        // direction read from a chord of rounding's size had loosened the
        // body runs' tolerance: they were 1e-7 m and 7e-6 s (births) off.
        assert!(worst <= 1e-9, "{what}: {worst:e} m from the point mass");
        assert!(rec.audit.relative_to_peak_kinetic <= 1e-9);
    }
}
