//! Expansion of specs with a rigid body: mass properties (lumped tether mass
//! folded in by the parallel-axis theorem), orbits, attitudes relative to the
//! orbital axes, nodes given relative to the body, the dof layout and the
//! initial state of both formulations.

use std::path::Path;
use tros_spec::attitude::{self, Mat3};
use tros_spec::*;

fn draft(name: &str) -> System {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models")
        .join(name);
    match load(&path) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    }
}

fn parsed(text: &str) -> System {
    match parse(text, "body.toml") {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    }
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

fn close3(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    let scale = attitude::norm(b).max(1.0);
    (0..3).all(|i| (a[i] - b[i]).abs() <= tol * scale)
}

fn v3(v: &[f64]) -> [f64; 3] {
    [v[0], v[1], v[2]]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn max_diff(a: &Mat3, b: &Mat3) -> f64 {
    let mut d: f64 = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            d = d.max((a[i][j] - b[i][j]).abs());
        }
    }
    d
}

const MU: f64 = GAMMA * EARTH_MASS;

#[test]
fn draft_layout_names_and_lumped_mass_on_the_body() {
    let s = draft("tethered-satellite-body-frame.toml");
    assert_eq!(s.formulation, Formulation::BodyFrame);
    assert_eq!(
        s.gravity,
        Gravity::Central {
            mu: MU,
            linearised: false
        }
    );
    // payload, sat.boom, then the 9 interior nodes.
    let names: Vec<&str> = s.points.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names[..2], ["payload", "sat.boom"]);
    for k in 1..10 {
        assert_eq!(names[1 + k], format!("tether[{k}]"));
    }
    let boom = &s.points[1];
    assert_eq!(
        boom.kind,
        PointKind::Attached {
            body: 0,
            offset: [-2.0, 0.0, 0.0]
        }
    );
    assert_eq!(
        boom.origin,
        PointOrigin::Attachment {
            body: 0,
            attachment: 0
        }
    );
    assert_eq!(s.tethers[0].from, 1);
    assert_eq!(s.tethers[0].to, 0);
    // dof: 10 free points, then the body (Euler angles: 6 coordinates).
    assert_eq!(s.n_dof, 3 * 10 + 6);
    assert_eq!(s.n_coords, s.n_dof);
    let b = &s.bodies[0];
    assert_eq!((b.coord_offset, b.dof_offset), (30, 30));
    assert_eq!(b.attitude, Attitude::EulerAngles);
    assert_eq!(b.attachments, vec![("boom".to_string(), [-2.0, 0.0, 0.0])]);
    // Kevlar 49, 1 mm: 1440 kg/m³ · π (0.5 mm)² · 100 m per element.
    let m_e = 1440.0 * std::f64::consts::PI * 0.25e-6 * 100.0;
    assert!(close(boom.mass, m_e / 2.0, 1e-12));
    assert!(close(s.points[0].mass, 20.0 + m_e / 2.0, 1e-12));
    // The body: 500 kg plus m_e/2 at (−2, 0, 0). Centre of mass by moments;
    // inertia about it: the x moment is unchanged, y and z grow by the
    // reduced mass times d² (two point masses d = 2 m apart).
    let m_a = m_e / 2.0;
    assert!(close(b.mass, 500.0 + m_a, 1e-14));
    let cx = -2.0 * m_a / (500.0 + m_a);
    assert!(close3(b.centre_of_mass, [cx, 0.0, 0.0], 1e-15));
    let reduced = 500.0 * m_a / (500.0 + m_a);
    let want = [
        300.0,
        0.0,
        0.0,
        0.0,
        350.0 + 4.0 * reduced,
        0.0,
        0.0,
        0.0,
        400.0 + 4.0 * reduced,
    ];
    for (x, w) in b.inertia.iter().zip(want) {
        assert!(close(*x, w, 1e-13), "{:?}", b.inertia);
    }
    // Total mass: body, payload and the whole tether.
    let total = b.mass
        + s.points
            .iter()
            .filter(|p| p.kind == PointKind::Free)
            .map(|p| p.mass)
            .sum::<f64>();
    assert!(close(total, 500.0 + 20.0 + 10.0 * m_e, 1e-13));
}

#[test]
fn draft_orbit_and_orbital_attitude() {
    let s = draft("tethered-satellite-body-frame.toml");
    let b = &s.bodies[0];
    let (r, v) = (b.position, b.velocity);
    let radius = EARTH_RADIUS + 400e3;
    assert_eq!(r, [radius, 0.0, 0.0]);
    assert!(close(attitude::norm(v), (MU / radius).sqrt(), 1e-15));
    assert_eq!(attitude::dot(r, v), 0.0);
    let h = attitude::cross(r, v);
    let inclination = (h[2] / attitude::norm(h)).acos().to_degrees();
    assert!(close(inclination, 51.6, 1e-13));
    // Ascending node on +x: the orbit normal has no x component.
    assert_eq!(h[0], 0.0);
    // Body axes = orbital axes, rotating at the orbit rate about the normal.
    let c = attitude::orbital_axes(r, v).unwrap();
    assert!(max_diff(&b.attitude_matrix(), &c) < 1e-15);
    let rate = attitude::orbit_rate(r, v);
    assert!(close3(b.angular_velocity, [0.0, 0.0, rate], 1e-15));
    // The period in the spec is one orbit.
    let period = 2.0 * std::f64::consts::PI / rate;
    assert!(close(s.solver.t_end, period, 1e-12), "{period}");
    assert_eq!((s.solver.atol, s.solver.rtol), (1e-12, 1e-11));
}

#[test]
fn draft_payload_and_tether_co_rotate_with_the_orbital_axes() {
    let s = draft("tethered-satellite-body-frame.toml");
    let b = &s.bodies[0];
    let c = attitude::orbital_axes(b.position, b.velocity).unwrap();
    let rate = attitude::orbit_rate(b.position, b.velocity);
    let e_n = c[2];
    // Rigid co-rotation: Ẋ = Ṙ₀ + Ω e_n × (X − R₀) for every point.
    for p in &s.points {
        let x = v3(&p.position);
        let rel = sub(x, b.position);
        let want = add(b.velocity, attitude::cross(e_n.map(|e| rate * e), rel));
        assert!(close3(v3(&p.velocity), want, 1e-14), "{}", p.name);
    }
    let boom = v3(&s.points[1].position);
    let payload = v3(&s.points[0].position);
    // The boom tip 2 m below O (toward the Earth), the payload 1 km beyond,
    // 5° from the local vertical, in the orbit plane.
    assert!(close3(sub(boom, b.position), c[0].map(|e| -2.0 * e), 1e-15));
    // (Inertial coordinates of 6.8e6 m carry 1e-9 m of round-off.)
    let d = sub(payload, boom);
    assert!(close(attitude::norm(d), 1000.0, 1e-11));
    let down = attitude::dot(d, c[0]) / 1000.0;
    assert!(close(down, -5f64.to_radians().cos(), 1e-11));
    assert!(attitude::dot(d, c[2]).abs() < 1e-9);
    assert!(attitude::norm(payload) < attitude::norm(b.position));
    // Interior nodes straight between the ends.
    for k in 1..10 {
        let x = v3(&s.points[1 + k].position);
        let want = add(boom, d.map(|e| e * k as f64 / 10.0));
        assert!(close3(x, want, 1e-15));
    }
}

/// Inverse of the body-frame coordinates: inertial positions and velocities.
fn inertial_from_body_frame(s: &System, q: &[f64], v: &[f64]) -> Vec<([f64; 3], [f64; 3])> {
    let b = &s.bodies[0];
    let r0 = v3(&q[b.coord_offset..]);
    let a = &q[b.coord_offset + 3..b.coord_offset + 3 + b.attitude.n_coords()];
    let lambda = match b.attitude {
        Attitude::EulerAngles => attitude::euler_matrix([a[0], a[1], a[2]]),
        Attitude::Quaternion => attitude::quaternion_matrix([a[0], a[1], a[2], a[3]]),
    };
    let v0 = v3(&v[b.dof_offset..]);
    let omega = v3(&v[b.dof_offset + 3..]);
    s.points
        .iter()
        .map(|p| match p.kind {
            PointKind::Free => {
                let r = v3(&q[p.dof_offset..]);
                let rdot = v3(&v[p.dof_offset..]);
                let x = add(r0, attitude::apply_transpose(&lambda, r));
                let body_velocity = add(add(v0, attitude::cross(omega, r)), rdot);
                (x, attitude::apply_transpose(&lambda, body_velocity))
            }
            PointKind::Attached { offset, .. } => {
                let x = add(r0, attitude::apply_transpose(&lambda, offset));
                let u = add(v0, attitude::cross(omega, offset));
                (x, attitude::apply_transpose(&lambda, u))
            }
            _ => unreachable!(),
        })
        .collect()
}

#[test]
fn body_frame_initial_state_transforms_back_exactly() {
    for quaternion in [false, true] {
        let mut text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("models/tethered-satellite-body-frame.toml"),
        )
        .unwrap();
        // A tilted, spinning body so that nothing is trivially aligned.
        text = text.replace(
            "attitude_relative_to = \"orbital\"",
            "attitude_relative_to = \"orbital\"\neuler_angles_deg = [10.0, -20.0, 30.0]",
        );
        text = text.replace(
            "angular_velocity = \"orbital\"",
            "angular_velocity = [0.01, -0.02, 0.003]",
        );
        if quaternion {
            text = text.replace("attitude = \"euler-angles\"", "attitude = \"quaternion\"");
        }
        let s = parsed(&text);
        let b = &s.bodies[0];
        let (q, v) = s.initial_state();
        assert_eq!(q.len(), s.n_coords);
        assert_eq!(v.len(), s.n_dof);
        assert_eq!(s.n_coords, s.n_dof + usize::from(quaternion));
        assert_eq!(&q[b.coord_offset..b.coord_offset + 3], &b.position);
        assert_eq!(&q[b.coord_offset + 3..], &b.attitude_coords[..]);
        assert_eq!(&v[b.dof_offset + 3..], &b.angular_velocity);
        let v0 = attitude::apply(&b.attitude_matrix(), b.velocity);
        assert_eq!(&v[b.dof_offset..b.dof_offset + 3], &v0);
        // r = Λ (X − R₀) is of the order of the tether, not of the orbit.
        let payload = &s.points[0];
        assert!(attitude::norm(v3(&q[payload.dof_offset..])) < 1100.0);
        for (p, (x, xdot)) in s.points.iter().zip(inertial_from_body_frame(&s, &q, &v)) {
            assert!(
                close3(x, v3(&p.position), 1e-12),
                "{}: {x:?} {:?}",
                p.name,
                p.position
            );
            assert!(
                close3(xdot, v3(&p.velocity), 1e-12),
                "{}: {xdot:?} {:?}",
                p.name,
                p.velocity
            );
        }
    }
}

#[test]
fn body_frame_rates_vanish_for_a_rigidly_co_rotating_start() {
    // The draft: body axes = orbital axes, everything co-rotating, so every
    // node is at rest relative to the body.
    let s = draft("tethered-satellite-body-frame.toml");
    let (_, v) = s.initial_state();
    let speed = attitude::norm(s.bodies[0].velocity);
    for p in s.points.iter().filter(|p| p.kind == PointKind::Free) {
        let rdot = v3(&v[p.dof_offset..]);
        assert!(attitude::norm(rdot) < 1e-12 * speed, "{}: {rdot:?}", p.name);
    }
}

#[test]
fn inertial_formulation_holds_nodes_relative_to_the_body_in_inertial_axes() {
    let a = draft("tethered-satellite-body-frame.toml");
    let s = draft("tethered-satellite-inertial.toml");
    assert_eq!(s.formulation, Formulation::Inertial);
    // Same system otherwise.
    assert_eq!(a.points, s.points);
    assert_eq!(a.bodies, s.bodies);
    let (q, v) = s.initial_state();
    // x = X − R₀, ẋ = Ẋ − Ṙ₀ (inertial axes): the differences themselves.
    let b = &s.bodies[0];
    for p in s.points.iter().filter(|p| p.kind == PointKind::Free) {
        let x: Vec<f64> = (0..3).map(|i| p.position[i] - b.position[i]).collect();
        let xdot: Vec<f64> = (0..3).map(|i| p.velocity[i] - b.velocity[i]).collect();
        assert_eq!(&q[p.dof_offset..p.dof_offset + 3], &x[..], "{}", p.name);
        assert_eq!(&v[p.dof_offset..p.dof_offset + 3], &xdot[..], "{}", p.name);
    }
    // The translational velocity is the centre of mass's: Ṙ₀ + Λᵀ(ω × c).
    let w = attitude::apply_transpose(
        &b.attitude_matrix(),
        attitude::cross(b.angular_velocity, b.centre_of_mass),
    );
    for i in 0..3 {
        let vc = b.velocity[i] + w[i];
        assert!((v[b.dof_offset + i] - vc).abs() <= 1e-12 * vc.abs().max(1.0));
    }
    assert!(
        attitude::norm(w) > 0.0,
        "the draft's centre of mass is off O"
    );
    assert_eq!(&v[b.dof_offset + 3..], &b.angular_velocity);
}

const FREE_BODY: &str = r#"
[model]
name = "free"
dimensions = 3
[[body]]
name = "box"
mass = 2.0
inertia = [[3.0, 0.1, 0.0], [0.1, 4.0, 0.2], [0.0, 0.2, 5.0]]
centre_of_mass = [0.1, -0.2, 0.3]
attachments = { a = [1.0, 0.0, 0.0], b = [0.0, 1.0, 0.0] }
attitude = "quaternion"
quaternion = [0.5, 0.5, 0.5, 0.5000001]
position = [1.0, 2.0, 3.0]
velocity = [0.1, 0.0, 0.0]
angular_velocity = [0.0, 0.0, 1.0]
[[node]]
name = "bob"
mass = 1.0
relative_to = "box"
axes = "body"
position = [0.0, 0.0, -2.0]
velocity = [0.0, 0.5, 0.0]
[[node]]
name = "ball"
mass = 1.0
relative_to = "box"
axes = "inertial"
position = [0.0, 0.0, 3.0]
velocity = [1.0, 0.0, 0.0]
[[tether]]
name = "rope"
from = "box.a"
to = "bob"
elements = 1
rest_length = 2.0
axial_stiffness = 100.0
mass_per_length = 0.0
[solver]
t_end = 1.0
"#;

#[test]
fn inertia_about_the_reference_point_is_moved_to_the_centre_of_mass() {
    let s = parsed(FREE_BODY);
    let b = &s.bodies[0];
    // Massless tether: nothing folded in.
    assert_eq!(b.mass, 2.0);
    assert_eq!(b.centre_of_mass, [0.1, -0.2, 0.3]);
    // J_c = J_O − m (|c|² E − c cᵀ), |c|² = 0.14.
    let c = [0.1, -0.2, 0.3];
    let j_o = [[3.0, 0.1, 0.0], [0.1, 4.0, 0.2], [0.0, 0.2, 5.0]];
    for i in 0..3 {
        for k in 0..3 {
            let delta = if i == k { 0.14 } else { 0.0 };
            let want = j_o[i][k] - 2.0 * (delta - c[i] * c[k]);
            assert!(close(b.inertia[3 * i + k], want, 1e-15), "{i}{k}");
        }
    }
    // Two attachments, both points after the nodes, in table order.
    let names: Vec<&str> = s.points.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["bob", "ball", "box.a", "box.b"]);
    assert_eq!(s.points[3].mass, 0.0);
    // The quaternion was normalised; n_coords counts its 4 components.
    let n: f64 = b.attitude_coords.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!(close(n, 1.0, 1e-15));
    assert_eq!(s.n_dof, 3 + 3 + 6);
    assert_eq!(s.n_coords, 13);
    assert_eq!(b.coord_offset, 6);
}

#[test]
fn nodes_relative_to_the_body_axes_and_to_translating_axes() {
    let s = parsed(FREE_BODY);
    let b = &s.bodies[0];
    let l = b.attitude_matrix();
    // q = (1, 1, 1, 1)/2: a rotation by 120° about (1, 1, 1) (body →
    // inertial), which sends body x → inertial y, y → z, z → x.
    let bt = attitude::transpose(&l);
    let perm = [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    assert!(max_diff(&bt, &perm) < 1e-6);
    // bob: X = R₀ + Λᵀ p, Ẋ = Ṙ₀ + Λᵀ (u + ω × p).
    let p = [0.0, 0.0, -2.0];
    let u = [0.0, 0.5, 0.0];
    let x = add(b.position, attitude::apply_transpose(&l, p));
    let w = attitude::cross(b.angular_velocity, p);
    let xdot = add(b.velocity, attitude::apply_transpose(&l, add(u, w)));
    assert!(close3(v3(&s.points[0].position), x, 1e-15));
    assert!(close3(v3(&s.points[0].velocity), xdot, 1e-15));
    // ball: plain offsets from R₀ and Ṙ₀.
    assert!(close3(v3(&s.points[1].position), [1.0, 2.0, 6.0], 1e-15));
    assert!(close3(v3(&s.points[1].velocity), [1.1, 0.0, 0.0], 1e-15));
    // Attachments at X = R₀ + Λᵀ p with Ẋ = Ṙ₀ + Λᵀ(ω × p).
    let a = &s.points[2];
    let want = add(b.position, attitude::apply_transpose(&l, [1.0, 0.0, 0.0]));
    assert!(close3(v3(&a.position), want, 1e-15));
    let wa = attitude::cross(b.angular_velocity, [1.0, 0.0, 0.0]);
    let want = add(b.velocity, attitude::apply_transpose(&l, wa));
    assert!(close3(v3(&a.velocity), want, 1e-15));
}

#[test]
fn euler_angles_given_in_inertial_axes_are_the_coordinates() {
    let text = FREE_BODY
        .replace("attitude = \"quaternion\"\n", "")
        .replace(
            "quaternion = [0.5, 0.5, 0.5, 0.5000001]",
            "euler_angles_deg = [30.0, 200.0, -45.0]",
        );
    let s = parsed(&text);
    let b = &s.bodies[0];
    assert_eq!(b.attitude, Attitude::EulerAngles);
    let want = [30f64, 200.0, -45.0].map(f64::to_radians);
    assert_eq!(b.attitude_coords, want.to_vec());
    assert_eq!(s.n_coords, s.n_dof);
    // The same attitude as a quaternion: the same Λ.
    let quat = text.replace("mass = 2.0", "mass = 2.0\nattitude = \"quaternion\"");
    let sq = parsed(&quat);
    assert_eq!(sq.bodies[0].attitude, Attitude::Quaternion);
    assert!(max_diff(&sq.bodies[0].attitude_matrix(), &b.attitude_matrix()) < 1e-15);
    for (p, q) in sq.points.iter().zip(&s.points) {
        assert!(close3(v3(&p.position), v3(&q.position), 1e-15));
        assert!(close3(v3(&p.velocity), v3(&q.velocity), 1e-15));
    }
}

#[test]
fn orbital_attitude_composes_with_the_orbital_axes() {
    let s = draft("tethered-satellite-body-frame.toml");
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("models/tethered-satellite-body-frame.toml"),
    )
    .unwrap()
    .replace(
        "attitude_relative_to = \"orbital\"",
        "attitude_relative_to = \"orbital\"\neuler_angles_deg = [0.0, 0.0, 10.0]",
    );
    let t = parsed(&text);
    let b = &t.bodies[0];
    let c = attitude::orbital_axes(b.position, b.velocity).unwrap();
    let rel = attitude::euler_matrix([0.0, 0.0, 10f64.to_radians()]);
    assert!(max_diff(&b.attitude_matrix(), &attitude::mat_mul(&rel, &c)) < 1e-15);
    // ω = Λ (Ω e_n): still the orbit rate, in the tilted body axes (θ₃ is
    // about body z = orbit normal, so ω stays along body z).
    assert!(close3(
        b.angular_velocity,
        s.bodies[0].angular_velocity,
        1e-15
    ));
}

#[test]
fn eccentric_orbit_starts_at_perigee_and_linearised_gravity_needs_a_body() {
    let text = FREE_BODY
        .replace(
            "position = [1.0, 2.0, 3.0]\nvelocity = [0.1, 0.0, 0.0]\n",
            "orbit = { radius = 7e6, eccentricity = 0.1 }\n",
        )
        .replace(
            "[solver]",
            "[gravity]\ncentral = { mu = 4e14, field = \"linearised\" }\n[solver]",
        );
    let s = parsed(&text);
    assert_eq!(
        s.gravity,
        Gravity::Central {
            mu: 4e14,
            linearised: true
        }
    );
    let b = &s.bodies[0];
    assert_eq!(b.position, [7e6, 0.0, 0.0]);
    assert!(close3(
        b.velocity,
        [0.0, (4e14 * 1.1 / 7e6f64).sqrt(), 0.0],
        1e-15
    ));
}
