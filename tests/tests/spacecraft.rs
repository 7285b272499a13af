//! The paper's spatial model (issue 3): a rigid spacecraft in Earth's central
//! field, alone and with its tether.
//!
//! - A lone spacecraft keeps its Kepler orbit in both formulations.
//! - The body-frame kernels (derived by Kane's method from the kinematics)
//!   equal a dense solve of the hand-written eqs. 17–19 of
//!   `docs/spatial-model.md` at random states.
//! - The bundled tethered satellite conserves energy and angular momentum
//!   over one orbit at the paper's tolerances, and its two formulations give
//!   the same inertial trajectory of every node.

mod common;
use common::*;
use tros_runtime::simulate::{run, RunOptions};
use tros_runtime::{Outcome, RunRecord};

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn lone_spacecraft(
    formulation: &str,
    attitude: &str,
    omega: &str,
    periods: f64,
    output: f64,
) -> String {
    let mu = tros_spec::GAMMA * tros_spec::EARTH_MASS;
    let r = tros_spec::EARTH_RADIUS + 400e3;
    let period = 2.0 * std::f64::consts::PI * (r * r * r / mu).sqrt();
    format!(
        r#"
[model]
name = "lone-spacecraft"
dimensions = 3
formulation = "{formulation}"
[gravity]
central = {{}}
[[body]]
name = "sat"
mass = 500.0
principal_moments = [300.0, 350.0, 400.0]
attitude = "{attitude}"
attitude_relative_to = "orbital"
euler_angles_deg = [10.0, 20.0, 30.0]
orbit = {{ altitude = 400e3, inclination_deg = 51.6 }}
angular_velocity = {omega}
[solver]
method = "dop853"
t_end = {t_end:?}
atol = 1e-13
rtol = 1e-13
[output]
interval = {interval:?}
"#,
        t_end = periods * period,
        interval = output * period,
    )
}

/// After every period the body is back at its start within 1e-9 of the
/// radius; energy and angular momentum are conserved to 1e-10 relative over
/// ten orbits.
///
/// The body's gravity is its monopole plus the MacCullagh quadrupole term;
/// the quadrupole's force on the orbit is `~ J/(m R²) ≈ 1.7e-14` of the
/// monopole's, below what the test can see, so the Kepler closed form holds.
#[test]
fn lone_spacecraft_keeps_its_kepler_orbit() {
    // Euler angles with the body near its orbital attitude (librating in
    // the gravity gradient, far from gimbal lock); the quaternion tumbling.
    for (formulation, attitude, omega) in [
        ("body-frame", "euler-angles", "\"orbital\""),
        ("inertial", "quaternion", "[0.001, -0.002, 0.0015]"),
        ("body-frame", "quaternion", "[0.001, -0.002, 0.0015]"),
    ] {
        let system = parse(&lone_spacecraft(formulation, attitude, omega, 10.0, 1.0));
        let model = interpreted(&system);
        let rec = run(&system, model.as_ref(), &RunOptions::default()).unwrap();
        assert_eq!(rec.outcome, Outcome::Completed);
        let s0 = &rec.samples[0];
        let b0 = s0.body.unwrap();
        let r0 = norm(b0.position);
        let h0 = s0.momentum.unwrap().angular;
        let e0 = s0.energy.total();
        let mut worst_return = 0.0f64;
        let mut worst_e = 0.0f64;
        let mut worst_h = 0.0f64;
        let mu = tros_spec::GAMMA * tros_spec::EARTH_MASS;
        let period = 2.0 * std::f64::consts::PI * (r0 * r0 * r0 / mu).sqrt();
        let mut returns = 0;
        for s in &rec.samples[1..] {
            let b = s.body.unwrap();
            let d: f64 = (0..3)
                .map(|i| (b.position[i] - b0.position[i]).powi(2))
                .sum::<f64>()
                .sqrt();
            // The output grid is the period; the default shape times add
            // samples in between, which only enter the conservation checks.
            let k = s.t / period;
            if (k - k.round()).abs() < 1e-9 {
                returns += 1;
                worst_return = worst_return.max(d / r0);
            }
            worst_e = worst_e.max(((s.energy.total() - e0) / e0).abs());
            let h = s.momentum.unwrap().angular;
            let dh = norm([h[0] - h0[0], h[1] - h0[1], h[2] - h0[2]]);
            worst_h = worst_h.max(dh / norm(h0));
        }
        println!(
            "{formulation}/{attitude}: {returns} periods, return {worst_return:.2e} of r, energy {worst_e:.2e}, |ΔH|/|H| {worst_h:.2e}, {} steps",
            rec.stats.accepted_steps
        );
        assert_eq!(returns, 10);
        assert!(worst_return < 1e-9, "{worst_return:e}");
        assert!(worst_e < 1e-10, "{worst_e:e}");
        assert!(worst_h < 1e-10, "{worst_h:e}");
    }
}

/// `ã` as a row-major 3×3.
fn skew(a: [f64; 3]) -> [[f64; 3]; 3] {
    [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]]
}

fn mat_vec(m: &[[f64; 3]; 3], x: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| m[i][0] * x[0] + m[i][1] * x[1] + m[i][2] * x[2])
}

/// Dense Gaussian elimination with partial pivoting.
fn dense_solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for c in 0..n {
        let p = (c..n)
            .max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))
            .unwrap();
        a.swap(c, p);
        b.swap(c, p);
        for r in c + 1..n {
            let f = a[r][c] / a[c][c];
            let (top, bottom) = a.split_at_mut(r);
            for (x, p) in bottom[0][c..].iter_mut().zip(&top[c][c..]) {
                *x -= f * p;
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|k| a[r][k] * x[k]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    x
}

const HAND_SPEC: &str = r#"
[model]
name = "hand"
dimensions = 3
formulation = "body-frame"
[gravity]
uniform = [0.3, -9.81, 1.2]
[[body]]
name = "sat"
mass = 40.0
inertia = [[30.0, 1.0, -2.0], [1.0, 25.0, 0.5], [-2.0, 0.5, 20.0]]
centre_of_mass = [0.2, -0.1, 0.3]
attachments = { boom = [1.5, 0.5, -0.5] }
attitude = "euler-angles"
position = [10.0, 20.0, 30.0]
velocity = [1.0, -2.0, 0.5]
euler_angles_deg = [20.0, -30.0, 40.0]
angular_velocity = [0.3, -0.2, 0.5]
[[node]]
name = "payload"
mass = 3.0
position = [15.0, 18.0, 31.0]
[[tether]]
name = "tether"
from = "sat.boom"
to = "payload"
elements = 3
rest_length = 5.0
axial_stiffness = 2000.0
mass_per_length = 0.2
[solver]
t_end = 1.0
"#;

/// Eqs. 17–19 (moments about `O`, body axes) assembled by hand into the
/// dense `(6 + 3n)` system and solved, against the derived kernels'
/// accelerations at random states. Uniform gravity keeps the body's own
/// force and moment exact in closed form: `m_B Λg` at the centre of mass.
#[test]
fn body_frame_kernels_equal_equations_17_to_19() {
    let system = parse(HAND_SPEC);
    let body = &system.bodies[0];
    let model = interpreted(&system);
    let g_inertial = match &system.gravity {
        tros_spec::Gravity::Uniform(g) => [g[0], g[1], g[2]],
        _ => unreachable!(),
    };
    let nodes: Vec<&tros_spec::Point> = system
        .points
        .iter()
        .filter(|p| p.kind == tros_spec::PointKind::Free)
        .collect();
    let nn = nodes.len();
    let (cb, db) = (body.coord_offset, body.dof_offset);
    let mut rng = Rng::new(17);
    let (q0, v0) = system.initial_state();
    let mut worst = 0.0f64;
    for _ in 0..20 {
        let mut q = q0.clone();
        let mut v = v0.clone();
        for x in q.iter_mut().take(cb) {
            *x += 0.5 * rng.sym();
        }
        for x in q[cb + 3..].iter_mut() {
            *x += 0.3 * rng.sym();
        }
        for x in v.iter_mut() {
            *x += 0.5 * rng.sym();
        }
        // Model: v̇ from the kernels.
        let mut acc = vec![0.0; system.n_dof];
        model.accelerations(&q, &v, &mut acc);
        // Hand: eqs. 17–19.
        let th = [q[cb + 3], q[cb + 4], q[cb + 5]];
        let lambda = tros_spec::attitude::euler_matrix(th);
        let gb = mat_vec(&lambda, g_inertial);
        let v0b = [v[db], v[db + 1], v[db + 2]];
        let w = [v[db + 3], v[db + 4], v[db + 5]];
        let c = body.centre_of_mass;
        let mb = body.mass;
        let sb = c.map(|x| mb * x);
        // J_O,B = J_c − m_B c̃ c̃.
        let cc = skew(c);
        let mut jo = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                let ccc: f64 = (0..3).map(|k| cc[i][k] * cc[k][j]).sum();
                jo[i][j] = body.inertia[3 * i + j] - mb * ccc;
            }
        }
        // Elastic forces on nodes: −∂Π/∂r_i, from the kernels' forces with
        // gravity removed (the uniform field's part is m_i Λg).
        let mut f = vec![0.0; system.n_dof];
        model.forces(&q, &mut f);
        let n = 6 + 3 * nn;
        let mut a = vec![vec![0.0; n]; n];
        let mut b = vec![0.0; n];
        let mut m_tot = mb;
        let mut l = sb;
        let mut inertia = jo;
        let mut p_ext = gb.map(|x| mb * x);
        let mut m_ext = cross(sb, gb);
        let mut bracket17 = mat_vec(&skew(w), mat_vec(&skew(sb), w)); // ω̃ L̃ ω (body part)
        let mut extra18 = [0.0; 3]; // −2 Σ m_i r̃_i (ṙ_i)~ ω
        for (k, p) in nodes.iter().enumerate() {
            let d = p.dof_offset;
            let m = p.mass;
            let r = [q[d], q[d + 1], q[d + 2]];
            let rd = [v[d], v[d + 1], v[d + 2]];
            m_tot += m;
            for i in 0..3 {
                l[i] += m * r[i];
            }
            let rr = skew(r);
            for i in 0..3 {
                for j in 0..3 {
                    let s: f64 = (0..3).map(|x| rr[i][x] * rr[x][j]).sum();
                    inertia[i][j] -= m * s;
                }
            }
            for i in 0..3 {
                p_ext[i] += m * gb[i];
            }
            let mg = cross(r, gb.map(|x| m * x));
            for i in 0..3 {
                m_ext[i] += mg[i];
            }
            let two_rd_w = cross(rd, w).map(|x| 2.0 * m * x); // 2 m (ṙ)~ ω
            let wr_w = mat_vec(&skew(w), mat_vec(&rr, w)).map(|x| m * x); // m ω̃ r̃ ω
            for i in 0..3 {
                bracket17[i] += wr_w[i] + two_rd_w[i];
            }
            let e18 = mat_vec(&rr, cross(rd, w)).map(|x| -2.0 * m * x);
            for i in 0..3 {
                extra18[i] += e18[i];
            }
            // Row block of (19): m a0 − m r̃ ω̇ + m r̈ = m g + F_el + m(ω̃ r̃ + 2 ṙ~) ω.
            let row = 6 + 3 * k;
            for i in 0..3 {
                a[row + i][i] = m;
                for j in 0..3 {
                    a[row + i][3 + j] = -m * rr[i][j];
                }
                a[row + i][row + i] = m;
                let f_el = f[d + i] - m * gb[i];
                b[row + i] = m * gb[i] + f_el + wr_w[i] + two_rd_w[i];
            }
            // Columns of r̈_k in (17) and (18): m E and m r̃.
            for i in 0..3 {
                a[i][row + i] = m;
                for j in 0..3 {
                    a[3 + i][row + j] = m * rr[i][j];
                }
            }
        }
        let ll = skew(l);
        for i in 0..3 {
            a[i][i] = m_tot;
            for j in 0..3 {
                a[i][3 + j] = -ll[i][j];
                a[3 + i][j] = ll[i][j];
                a[3 + i][3 + j] = inertia[i][j];
            }
            // (17): + (ω̃ L̃ + 2 Σ m (ṙ)~) ω on the right.
            b[i] = p_ext[i] + bracket17[i];
        }
        let iw = mat_vec(&inertia, w);
        let wiw = cross(w, iw);
        for i in 0..3 {
            b[3 + i] = m_ext[i] - wiw[i] - extra18[i];
        }
        // bracket17 holds the body's ω̃ S̃ ω plus the nodes' terms: ω̃ L̃ ω.
        let x = dense_solve(a, b);
        // a0 = v̇0 + ω × v0.
        let wv = cross(w, v0b);
        let mut hand = vec![0.0; system.n_dof];
        for i in 0..3 {
            hand[db + i] = x[i] - wv[i];
            hand[db + 3 + i] = x[3 + i];
        }
        for (k, p) in nodes.iter().enumerate() {
            for i in 0..3 {
                hand[p.dof_offset + i] = x[6 + 3 * k + i];
            }
        }
        let scale = hand.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for (i, (h, m)) in hand.iter().zip(&acc).enumerate() {
            let e = (h - m).abs() / scale;
            worst = worst.max(e);
            assert!(e < 1e-10, "dof {i}: hand {h}, kernels {m}");
        }
    }
    println!("eqs. 17–19 against the kernels: worst {worst:.2e} of the largest acceleration");
}

fn one_orbit(name: &str) -> RunRecord {
    let system = load(name);
    let model = compiled(&system);
    let rec = run(&system, model.as_ref(), &RunOptions::default()).unwrap();
    assert_eq!(rec.outcome, Outcome::Completed, "{name}");
    rec
}

/// One orbit of the bundled tethered satellite in both formulations at the
/// paper's tolerances (RKF45, atol 1e-12, rtol 1e-11): energy and angular
/// momentum conserved, and the same inertial trajectory of every node.
#[test]
fn tethered_satellite_one_orbit_in_both_formulations() {
    let (bf, inertial) = std::thread::scope(|s| {
        let a = s.spawn(|| one_orbit("tethered-satellite-body-frame"));
        let b = s.spawn(|| one_orbit("tethered-satellite-inertial"));
        (a.join().unwrap(), b.join().unwrap())
    });
    for rec in [&bf, &inertial] {
        let s0 = &rec.samples[0];
        let h0 = s0.momentum.unwrap().angular;
        let mut worst_h = 0.0f64;
        for s in &rec.samples {
            let h = s.momentum.unwrap().angular;
            worst_h = worst_h.max(norm([h[0] - h0[0], h[1] - h0[1], h[2] - h0[2]]) / norm(h0));
        }
        let e_rel = rec.audit.max_abs_drift / rec.audit.initial_total.abs();
        println!(
            "{}: {} accepted / {} rejected steps, {} RHS, {:.2} s; energy drift {:.3e} J ({e_rel:.2e} of |E|), |ΔH|/|H| {worst_h:.2e}",
            rec.model,
            rec.stats.accepted_steps,
            rec.stats.rejected_steps,
            rec.stats.rhs_evaluations,
            rec.stats.wall_time_s,
            rec.audit.max_abs_drift
        );
        // The energy is ~1.5e10 J (orbital): drifts of a few mJ are ~1e-13
        // of it, the rounding of the energy sum itself is ~1e-16 · 1.5e10.
        assert!(e_rel < 1e-12, "{e_rel:e}");
        assert!(worst_h < 1e-12, "{worst_h:e}");
    }
    // Same inertial positions at every output time, within the integrator's
    // global error: each run against itself at rtol 1e-12, atol 1e-13
    // (measured with `tros run`, 2026-12-13) differs by 1.6e-5 m (body
    // frame) and 4.3e-5 m (inertial) at the payload, 1.4e-4 m at the worst
    // (vibrating) interior node; the inertial run then carried 7e6 m
    // coordinates, whose rounding (ε·7e6 ≈ 1.5e-9 m a step over ~3.8e6
    // steps) was part of that, and the formulations differed by 6.8e-6 m
    // (payload) and 1.3e-4 m. With nodes relative to O in both (2026-12-18)
    // they differ by 1.6e-5 m, the payload being the worst node.
    let mut worst = 0.0f64;
    let mut worst_payload = 0.0f64;
    let payload = bf.point_names.iter().position(|n| n == "payload").unwrap();
    for (a, b) in bf.samples.iter().zip(&inertial.samples) {
        assert_eq!(a.t, b.t);
        for p in 0..bf.point_names.len() {
            let d = norm([0, 1, 2].map(|i| a.positions[3 * p + i] - b.positions[3 * p + i]));
            worst = worst.max(d);
            if p == payload {
                worst_payload = worst_payload.max(d);
            }
        }
    }
    println!("body-frame vs inertial over one orbit: worst node {worst:.2e} m, payload {worst_payload:.2e} m");
    assert!(worst_payload < 2e-5, "{worst_payload:e}");
    assert!(worst < 5e-4, "{worst:e}");
}
