//! The linearised (gravity-gradient) central field of eq. 21 against the
//! exact one (issue 3): free nodes at distances d = 1 … 32 km from a body in
//! a 400 km orbit. The linearised field is the exact one to first order in
//! d about the body's reference point `R₀`, so their difference is the
//! second-order term of the expansion of `−μ (R₀ + d)/|R₀ + d|³`,
//!
//!     Δa = −(g₀/2) (d/R)² [(15 c² − 3) ν − 6 c e] + O((d/R)³ g₀),
//!
//! `d = d e`, `ν = R₀/R`, `c = ν·e`, `g₀ = μ/R²` — the gradient of the
//! `n = 3` Legendre term `−μ d³ P₃(c)/R⁴` of
//! `μ/|R₀ + d| = (μ/R) Σ (d/R)ⁿ Pₙ(−c)`, `P₃(c) = (5c³ − 3c)/2`. Radially
//! it is `−3 g₀ (d/R)² ν` (the `3ρ²` of `−g₀ (1 + ρ)⁻²`), along track (and
//! along the normal) `+1.5 g₀ (d/R)² ν`, and on the diagonal `c = 1/√3` of
//! size `√2 g₀ (d/R)²`.

mod common;
use common::body::*;
use common::*;
use tros_spec::Gravity;

const DISTANCES_KM: [f64; 6] = [1.0, 2.0, 4.0, 8.0, 16.0, 32.0];

/// Directions in orbital axes (radial out, along-track, normal).
fn directions() -> [(&'static str, [f64; 3]); 4] {
    let s = 1.0 / 3f64.sqrt();
    [
        ("radial (down)", [-1.0, 0.0, 0.0]),
        ("along-track", [0.0, 1.0, 0.0]),
        ("orbit normal", [0.0, 0.0, 1.0]),
        ("oblique", [s, s, s]),
    ]
}

fn node_name(k: usize, j: usize) -> String {
    format!("probe-{k}-{j}")
}

fn spec(formulation: &str, field: &str) -> String {
    let mut nodes = String::new();
    for (k, (_, e)) in directions().iter().enumerate() {
        for (j, d) in DISTANCES_KM.iter().enumerate() {
            let p = scale(d * 1e3, *e);
            nodes.push_str(&format!(
                "[[node]]\nname = \"{}\"\nmass = 1.0\nrelative_to = \"sat\"\naxes = \"orbital\"\n\
                 position = {p:?}\n",
                node_name(k, j)
            ));
        }
    }
    format!(
        r#"
[model]
name = "gravity-gradient"
dimensions = 3
formulation = "{formulation}"
[gravity]
central = {field}
[[body]]
name = "sat"
mass = 500.0
principal_moments = [300.0, 350.0, 400.0]
attitude_relative_to = "orbital"
orbit = {{ altitude = 400e3, inclination_deg = 51.6 }}
angular_velocity = "orbital"
{nodes}
[solver]
t_end = 1.0
"#
    )
}

/// Gravity acceleration of every probe at the initial state, orbital
/// components, `[direction][distance]`; and `(R, μ)`.
fn probe_accelerations(formulation: &str, field: &str) -> (Vec<Vec<V3>>, Vec<f64>, f64, f64) {
    let system = parse(&spec(formulation, field));
    let model = interpreted(&system);
    let (q, v) = system.initial_state();
    let mut f = vec![0.0; system.n_dof];
    model.forces(&q, &mut f);
    let body = model.body_state(&q, &v).expect("a body");
    let c = orbital_axes(&body);
    // Generalized forces are in the formulation's frame: body axes (which
    // start on the orbital axes, checked below) or inertial axes.
    let to_orbital = |x: V3| -> V3 {
        match formulation {
            "body-frame" => {
                let inertial = mat_t_vec(&body.rotation, x);
                components(&c, inertial)
            }
            _ => components(&c, x),
        }
    };
    let acc = (0..directions().len())
        .map(|k| {
            (0..DISTANCES_KM.len())
                .map(|j| {
                    let name = node_name(k, j);
                    let p = system.points.iter().find(|p| p.name == name).unwrap();
                    let o = p.dof_offset;
                    to_orbital([f[o], f[o + 1], f[o + 2]].map(|x| x / p.mass))
                })
                .collect()
        })
        .collect();
    let Gravity::Central { mu, .. } = system.gravity else {
        panic!("central gravity")
    };
    (acc, q, norm(body.position), mu)
}

/// Least-squares line `y = s x + b`.
fn fit_line(x: &[f64], y: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    let s = sxy / sxx;
    (s, my - s * mx)
}

#[test]
fn linearised_gravity_departs_from_exact_as_the_square_of_the_distance() {
    for formulation in ["body-frame", "inertial"] {
        let (exact, q_exact, r, mu) = probe_accelerations(formulation, "{}");
        let (linear, q_linear, _, _) =
            probe_accelerations(formulation, "{ field = \"linearised\" }");
        assert_eq!(q_exact, q_linear, "same initial state");
        let g0 = mu / (r * r);
        let nu = [1.0, 0.0, 0.0]; // e_r in orbital axes
        for (k, (what, e)) in directions().iter().enumerate() {
            let c = dot(nu, *e);
            let leading = scale(-0.5, sub(scale(15.0 * c * c - 3.0, nu), scale(6.0 * c, *e)));
            let mut xs = Vec::new();
            let mut ys = Vec::new();
            let mut worst = 0.0f64;
            let mut line = String::new();
            for (j, d) in DISTANCES_KM.iter().enumerate() {
                let rho = d * 1e3 / r;
                let da = sub(exact[k][j], linear[k][j]);
                // Measured prefactor vector: Δa / (g₀ ρ²).
                let pre = scale(1.0 / (g0 * rho * rho), da);
                let rel = norm(sub(pre, leading)) / norm(leading);
                worst = worst.max(rel / rho);
                xs.push(rho.ln());
                ys.push((norm(da) / g0).ln());
                line.push_str(&format!(" {d} km: {:.3e} ({:+.2e});", norm(da) / g0, rel));
            }
            let (slope, b) = fit_line(&xs, &ys);
            // The prefactor two ways: the free fit's intercept (at d = R,
            // far out of the data, so a slope error of 0.002 moves it by
            // 0.002 ln(R/d) ≈ 1.5 %), and the fit with the slope held at 2
            // (the geometric mean of |Δa|/(g₀ ρ²)).
            let prefactor = b.exp();
            let mean_2 =
                (ys.iter().zip(&xs).map(|(y, x)| y - 2.0 * x).sum::<f64>() / xs.len() as f64).exp();
            let expected = norm(leading);
            println!(
                "{formulation}, {what}: |Δa|/g0 (rel. error of the leading term):{line} \
                 slope {slope:.4}, prefactor {prefactor:.4} (slope 2: {mean_2:.4}; closed form \
                 {expected:.4}: {:+.2}%, {:+.2}%); worst |error|/(d/R) = {worst:.2}",
                100.0 * (prefactor / expected - 1.0),
                100.0 * (mean_2 / expected - 1.0)
            );
            // The next term is O((d/R)³) against O((d/R)²), K d/R relative
            // with K ≤ 4/3 (below): from 1 to 32 km it bends the log-log
            // line by at most 0.6 %, a slope error of ~0.002, which moves
            // the free intercept by ~1.5 % and the slope-2 one by < 0.6 %.
            assert!(
                (slope - 2.0).abs() < 0.05,
                "{formulation}, {what}: slope {slope}"
            );
            assert!(
                (prefactor / expected - 1.0).abs() < 0.03,
                "{formulation}, {what}: prefactor {prefactor} vs {expected}"
            );
            assert!(
                (mean_2 / expected - 1.0).abs() < 0.01,
                "{formulation}, {what}: prefactor (slope 2) {mean_2} vs {expected}"
            );
            // The whole vector, at every distance: off the leading term by
            // the next one, |Δ − leading|/|leading| ≈ K d/R. K is the ratio of
            // the n = 4 to the n = 3 Legendre term's gradient: 4/3 radially
            // (−g₀(1 + ρ)⁻² = −g₀(1 − 2ρ + 3ρ² − 4ρ³ …)), 1 along track
            // (−g₀(ν + ρ e)(1 + ρ²)^(−3/2)), 1.23 on the diagonal; 1.5 allows
            // for the O((d/R)²) rest at 32 km. Rounding of the exact field
            // (1e-16 g₀ against Δa ≥ 3e-8 g₀ at 1 km) is far below.
            assert!(worst < 1.5, "{formulation}, {what}: error {worst} (d/R)");
        }
    }
}

#[test]
fn both_fields_give_the_gravity_gradient_torque_on_the_body() {
    // A tilted body alone (centre of mass at O): the generalized forces on
    // ω are the gravity torque about O in body axes, which both fields give
    // as 3 μ/R³ n × J n (n = Λ R₀/R): MacCullagh's term of the exact field,
    // eq. 21 integrated over the body in the linearised one.
    let moments = [300.0, 350.0, 400.0];
    for formulation in ["body-frame", "inertial"] {
        for field in ["{}", "{ field = \"linearised\" }"] {
            let text = format!(
                r#"
[model]
name = "gravity-gradient-torque"
dimensions = 3
formulation = "{formulation}"
[gravity]
central = {field}
[[body]]
name = "sat"
mass = 500.0
principal_moments = {moments:?}
attitude_relative_to = "orbital"
euler_angles_deg = [10.0, 20.0, 30.0]
orbit = {{ altitude = 400e3, inclination_deg = 51.6 }}
angular_velocity = "orbital"
[solver]
t_end = 1.0
"#
            );
            let system = parse(&text);
            let model = interpreted(&system);
            let (q, v) = system.initial_state();
            let mut f = vec![0.0; system.n_dof];
            model.forces(&q, &mut f);
            let body = model.body_state(&q, &v).unwrap();
            let Gravity::Central { mu, .. } = system.gravity else {
                unreachable!()
            };
            let r = norm(body.position);
            let n = mat_vec(&body.rotation, scale(1.0 / r, body.position));
            let jn = [moments[0] * n[0], moments[1] * n[1], moments[2] * n[2]];
            let expected = scale(3.0 * mu / (r * r * r), cross(n, jn));
            let o = system.bodies[0].dof_offset;
            let torque = [f[o + 3], f[o + 4], f[o + 5]];
            let force = [f[o], f[o + 1], f[o + 2]];
            let rel = norm(sub(torque, expected)) / norm(expected);
            // The force on the body: −μ m/R² toward the centre, plus (exact
            // field only) MacCullagh's O(J/(m R²)) ≈ 2e-14 relative.
            let g0 = mu / (r * r);
            let fi = match formulation {
                "body-frame" => mat_t_vec(&body.rotation, force),
                _ => force,
            };
            let frel = norm(add(fi, scale(500.0 * g0 / r, body.position))) / (500.0 * g0);
            println!(
                "{formulation}, central = {field}: torque {:.4e} N m, off 3μ/R³ n×Jn by {rel:.1e}; \
                 force off −μ m/R² by {frel:.1e}",
                norm(torque)
            );
            // Both are this closed form: the kernels differentiate the
            // potentials symbolically, so the torque is a sum of terms of
            // its own size and agrees to rounding (~1e-15); 1e-9 leaves a
            // wide margin yet fails for any missing or wrong-signed term.
            assert!(rel < 1e-9, "{formulation} {field}: torque off by {rel:e}");
            assert!(frel < 1e-9, "{formulation} {field}: force off by {frel:e}");
        }
    }
}
