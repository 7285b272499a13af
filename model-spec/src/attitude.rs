//! Attitude conventions of the rigid-body model, in one place (numeric, f64).
//!
//! - `Λ` ("lambda") maps **inertial components to body components**:
//!   `x_body = Λ X`. Its rows are the body axes in inertial components; `Λᵀ`
//!   is the rotation from body to inertial axes.
//! - The paper's angles `θ = (θ₁, θ₂, θ₃)` (eq. 23 with the two signs
//!   corrected in `NOTES.md`): `Λ = Rx(θ₁)·Rz(θ₃)·Ry(θ₂)` with the *passive*
//!   elementary rotations
//!   `Rx(a) = [[1,0,0],[0,c,s],[0,−s,c]]`,
//!   `Ry(b) = [[c,0,−s],[0,1,0],[s,0,c]]`,
//!   `Rz(g) = [[c,s,0],[−s,c,0],[0,0,1]]`
//!   — rotate about y by θ₂, then about the new z by θ₃, then about the new x
//!   by θ₁. Body angular velocity `ω = A(θ) θ̇` (eq. 24), singular at
//!   `cos θ₃ = 0` (gimbal lock). `ω̃ = −Λ̇ Λᵀ`.
//! - A quaternion `q = (q₀, q₁, q₂, q₃)`, scalar first, describes the rotation
//!   from body to inertial axes: `Λᵀ = R(q)/|q|²` with `R` the standard
//!   active rotation matrix (Hamilton product, `R(p ⊗ q) = R(p) R(q)`).
//! - Orbital axes of a position `R` and velocity `V` (inertial): rows
//!   `e_r = R/|R|` (radial, outward), `e_t = e_n × e_r` (along-track),
//!   `e_n = R×V/|R×V|` (orbit normal); orbital components are `C·X`. They
//!   rotate at the orbit rate `Ω = |R×V|/|R|²` about `e_n`.

/// A 3×3 matrix, row-major: `m[row][column]`.
pub type Mat3 = [[f64; 3]; 3];

/// `Λ(θ) = Rx(θ₁)·Rz(θ₃)·Ry(θ₂)` (eq. 23, corrected): inertial → body components.
pub fn euler_matrix(theta: [f64; 3]) -> Mat3 {
    let (s1, c1) = theta[0].sin_cos();
    let (s2, c2) = theta[1].sin_cos();
    let (s3, c3) = theta[2].sin_cos();
    [
        [c2 * c3, s3, -s2 * c3],
        [s1 * s2 - c1 * c2 * s3, c1 * c3, s1 * c2 + c1 * s2 * s3],
        [c1 * s2 + s1 * c2 * s3, -s1 * c3, c1 * c2 - s1 * s2 * s3],
    ]
}

/// `A(θ)` of eq. 24: the body angular velocity is `ω = A(θ) θ̇`.
/// Singular where `cos θ₃ = 0`.
pub fn euler_rate_matrix(theta: [f64; 3]) -> Mat3 {
    let (s1, c1) = theta[0].sin_cos();
    let (s3, c3) = theta[2].sin_cos();
    [[1.0, s3, 0.0], [0.0, c1 * c3, s1], [0.0, -s1 * c3, c1]]
}

/// The standard active rotation matrix `R(q)` of a unit quaternion (scalar
/// first); for a non-unit `q` it is `|q|²` times a rotation.
fn active(q: [f64; 4]) -> Mat3 {
    let [q0, q1, q2, q3] = q;
    [
        [
            q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3,
            2.0 * (q1 * q2 - q0 * q3),
            2.0 * (q1 * q3 + q0 * q2),
        ],
        [
            2.0 * (q1 * q2 + q0 * q3),
            q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3,
            2.0 * (q2 * q3 - q0 * q1),
        ],
        [
            2.0 * (q1 * q3 - q0 * q2),
            2.0 * (q2 * q3 + q0 * q1),
            q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3,
        ],
    ]
}

/// `Λ` of a quaternion `q` (scalar first) of the body → inertial rotation:
/// `Λᵀ = R(q)/|q|²`, so any nonzero `q` gives a rotation.
pub fn quaternion_matrix(q: [f64; 4]) -> Mat3 {
    let n2 = q.iter().map(|x| x * x).sum::<f64>();
    let r = active(q);
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = r[j][i] / n2;
        }
    }
    m
}

/// Hamilton product `p ⊗ q` (scalar first).
pub fn quaternion_product(p: [f64; 4], q: [f64; 4]) -> [f64; 4] {
    [
        p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3],
        p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2],
        p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1],
        p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0],
    ]
}

/// The unit quaternion of the paper's angles: the body → inertial rotation
/// `Λᵀ = Rot_y(θ₂)·Rot_z(θ₃)·Rot_x(θ₁)` (active), so
/// `q = q_y(θ₂) ⊗ q_z(θ₃) ⊗ q_x(θ₁)`; the sign is chosen with `q₀ ≥ 0`.
pub fn euler_to_quaternion(theta: [f64; 3]) -> [f64; 4] {
    let half = |a: f64| (a / 2.0).sin_cos();
    let (s1, c1) = half(theta[0]);
    let (s2, c2) = half(theta[1]);
    let (s3, c3) = half(theta[2]);
    let q = quaternion_product(
        quaternion_product([c2, 0.0, s2, 0.0], [c3, 0.0, 0.0, s3]),
        [c1, s1, 0.0, 0.0],
    );
    canonical(q)
}

/// The paper's angles of a rotation `Λ` (inertial → body): `θ₃ ∈ [−π/2, π/2]`
/// from `Λ₁₂ = sin θ₃`, then `θ₂ = atan2(−Λ₁₃, Λ₁₁)`, `θ₁ = atan2(−Λ₃₂, Λ₂₂)`
/// (1-based indices). At gimbal lock (`cos θ₃ = 0`) only `θ₁ + θ₂` or
/// `θ₁ − θ₂` is determined; this returns some valid triple.
pub fn matrix_to_euler(m: &Mat3) -> [f64; 3] {
    let c3 = m[0][0].hypot(m[0][2]);
    let theta3 = m[0][1].atan2(c3);
    if c3 > 1e-12 {
        [(-m[2][1]).atan2(m[1][1]), (-m[0][2]).atan2(m[0][0]), theta3]
    } else {
        // θ₂ = 0; the rest of the rotation goes to θ₁ (from rows 2 and 3,
        // column 1: [s1 s2 − c1 c2 s3, c1 s2 + s1 c2 s3] = s3·[−c1, s1] at θ₂ = 0).
        let s3 = theta3.sin();
        [(m[2][0] * s3).atan2(-m[1][0] * s3), 0.0, theta3]
    }
}

/// The paper's angles of a quaternion (scalar first, body → inertial; any
/// nonzero norm): [`matrix_to_euler`] of [`quaternion_matrix`].
pub fn quaternion_to_euler(q: [f64; 4]) -> [f64; 3] {
    matrix_to_euler(&quaternion_matrix(q))
}

/// The unit quaternion (scalar first, `q₀ ≥ 0`) of a rotation `Λ`
/// (inertial → body), so that `quaternion_matrix(q) = Λ` (Shepperd's method:
/// the largest of the four squared components first).
pub fn matrix_to_quaternion(m: &Mat3) -> [f64; 4] {
    // R = Λᵀ is the active body → inertial rotation.
    let r = |i: usize, j: usize| m[j][i];
    let t = r(0, 0) + r(1, 1) + r(2, 2);
    let candidates = [t, r(0, 0), r(1, 1), r(2, 2)];
    let mut k = 0;
    for i in 1..4 {
        if candidates[i] > candidates[k] {
            k = i;
        }
    }
    let q = match k {
        0 => {
            let s = 2.0 * (1.0 + t).sqrt();
            [
                s / 4.0,
                (r(2, 1) - r(1, 2)) / s,
                (r(0, 2) - r(2, 0)) / s,
                (r(1, 0) - r(0, 1)) / s,
            ]
        }
        1 => {
            let s = 2.0 * (1.0 + r(0, 0) - r(1, 1) - r(2, 2)).sqrt();
            [
                (r(2, 1) - r(1, 2)) / s,
                s / 4.0,
                (r(0, 1) + r(1, 0)) / s,
                (r(0, 2) + r(2, 0)) / s,
            ]
        }
        2 => {
            let s = 2.0 * (1.0 - r(0, 0) + r(1, 1) - r(2, 2)).sqrt();
            [
                (r(0, 2) - r(2, 0)) / s,
                (r(0, 1) + r(1, 0)) / s,
                s / 4.0,
                (r(1, 2) + r(2, 1)) / s,
            ]
        }
        _ => {
            let s = 2.0 * (1.0 - r(0, 0) - r(1, 1) + r(2, 2)).sqrt();
            [
                (r(1, 0) - r(0, 1)) / s,
                (r(0, 2) + r(2, 0)) / s,
                (r(1, 2) + r(2, 1)) / s,
                s / 4.0,
            ]
        }
    };
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    canonical(q.map(|x| x / n))
}

/// `q` or `−q` (the same rotation), whichever has `q₀ ≥ 0`.
fn canonical(q: [f64; 4]) -> [f64; 4] {
    if q[0] < 0.0 {
        q.map(|x| -x)
    } else {
        q
    }
}

/// The orbital axes of position `r` and velocity `v` (inertial): rows
/// `e_r = R/|R|`, `e_t = e_n × e_r`, `e_n = R×V/|R×V|`, so that orbital
/// components are `C·X`. `None` when `R×V = 0` (no orbit plane).
pub fn orbital_axes(r: [f64; 3], v: [f64; 3]) -> Option<Mat3> {
    let h = cross(r, v);
    let (nr, nh) = (norm(r), norm(h));
    if nr == 0.0 || nh == 0.0 || !(nr * nh).is_finite() {
        return None;
    }
    let e_r = r.map(|x| x / nr);
    let e_n = h.map(|x| x / nh);
    let e_t = cross(e_n, e_r);
    Some([e_r, e_t, e_n])
}

/// The orbit rate `Ω = |R×V|/|R|²` (rad/s): the angular velocity of the
/// orbital axes about `e_n` (exact for Keplerian motion, whose plane is fixed).
pub fn orbit_rate(r: [f64; 3], v: [f64; 3]) -> f64 {
    norm(cross(r, v)) / dot(r, r)
}

/// `a × b`.
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `a · b`.
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `|a|`.
pub fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// `m x`.
pub fn apply(m: &Mat3, x: [f64; 3]) -> [f64; 3] {
    [dot(m[0], x), dot(m[1], x), dot(m[2], x)]
}

/// `mᵀ x`.
pub fn apply_transpose(m: &Mat3, x: [f64; 3]) -> [f64; 3] {
    let mut out = [0.0; 3];
    for (row, xi) in m.iter().zip(x) {
        for (o, r) in out.iter_mut().zip(row) {
            *o += r * xi;
        }
    }
    out
}

/// `a b`.
pub fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

/// `mᵀ`.
pub fn transpose(m: &Mat3) -> Mat3 {
    let mut t = [[0.0; 3]; 3];
    for (i, row) in m.iter().enumerate() {
        for (j, x) in row.iter().enumerate() {
            t[j][i] = *x;
        }
    }
    t
}

/// Below this `|cos θ₃|` the Euler-angle rates (`∝ 1/cos θ₃`) are treated as
/// singular (gimbal lock) and a run stops.
pub const GIMBAL_LIMIT: f64 = 1e-3;

/// `Some(message)` when Euler angles with `cos θ₃ = cos_theta3` are at gimbal
/// lock: what a run that stops there says.
pub fn gimbal_lock(body: &str, cos_theta3: f64, theta3: f64) -> Option<String> {
    (cos_theta3.abs() < GIMBAL_LIMIT).then(|| {
        format!(
            "gimbal lock of body '{body}': cos θ3 = {cos_theta3:.2e} (θ3 = {theta3:.4} rad); the Euler-angle rates are singular there — use attitude = \"quaternion\", which has no singularity"
        )
    })
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    /// Deterministic angles covering all quadrants (θ₃ away from ±π/2).
    fn angles() -> Vec<[f64; 3]> {
        let mut out = vec![[0.0; 3], [0.3, -0.2, 0.1]];
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        for _ in 0..200 {
            let mut u = || {
                x ^= x >> 12;
                x ^= x << 25;
                x ^= x >> 27;
                (x.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
            };
            let t1 = (2.0 * u() - 1.0) * std::f64::consts::PI;
            let t2 = (2.0 * u() - 1.0) * std::f64::consts::PI;
            let t3 = (2.0 * u() - 1.0) * 1.5;
            out.push([t1, t2, t3]);
        }
        out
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

    fn det(m: &Mat3) -> f64 {
        dot(m[0], cross(m[1], m[2]))
    }

    fn passive_x(a: f64) -> Mat3 {
        let (s, c) = a.sin_cos();
        [[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]]
    }
    fn passive_y(b: f64) -> Mat3 {
        let (s, c) = b.sin_cos();
        [[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]]
    }
    fn passive_z(g: f64) -> Mat3 {
        let (s, c) = g.sin_cos();
        [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]
    }

    #[test]
    fn euler_matrix_is_the_product_of_elementary_rotations() {
        for t in angles() {
            let product = mat_mul(
                &passive_x(t[0]),
                &mat_mul(&passive_z(t[2]), &passive_y(t[1])),
            );
            assert!(max_diff(&euler_matrix(t), &product) < 1e-15, "{t:?}");
        }
    }

    #[test]
    fn euler_matrix_is_a_rotation() {
        let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        for t in angles() {
            let m = euler_matrix(t);
            assert!(max_diff(&mat_mul(&m, &transpose(&m)), &identity) < 1e-15);
            assert!((det(&m) - 1.0).abs() < 1e-15);
        }
    }

    #[test]
    fn rate_matrix_matches_finite_differences() {
        // ω̃ = −Λ̇ Λᵀ for θ(t) = θ + t θ̇, and ω = A θ̇.
        let rates = [0.7, -1.3, 0.4];
        let h = 1e-6;
        for t in angles() {
            let at = |s: f64| euler_matrix([0, 1, 2].map(|i| t[i] + s * rates[i]));
            let (mp, mm) = (at(h), at(-h));
            let mut dm = [[0.0; 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    dm[i][j] = (mp[i][j] - mm[i][j]) / (2.0 * h);
                }
            }
            let w = mat_mul(&dm, &transpose(&euler_matrix(t)));
            // w = −ω̃ = [[0, ω₃, −ω₂], [−ω₃, 0, ω₁], [ω₂, −ω₁, 0]].
            let omega = [w[1][2], w[2][0], w[0][1]];
            let want = apply(&euler_rate_matrix(t), rates);
            for k in 0..3 {
                assert!(
                    (omega[k] - want[k]).abs() < 1e-8,
                    "{t:?}: {omega:?} {want:?}"
                );
            }
            // Skew-symmetric.
            for i in 0..3 {
                for j in 0..3 {
                    assert!((w[i][j] + w[j][i]).abs() < 1e-8);
                }
            }
        }
    }

    #[test]
    fn quaternion_matrix_is_the_transposed_active_rotation() {
        // A rotation by a about the inertial z axis, body → inertial: the
        // body x axis is (cos a, sin a, 0) in inertial components, which is
        // the first row of Λ.
        let a: f64 = 0.6;
        let q = [(a / 2.0).cos(), 0.0, 0.0, (a / 2.0).sin()];
        let m = quaternion_matrix(q);
        assert!(max_diff(&m, &passive_z(a)) < 1e-15);
        // Scaling q changes nothing.
        let m2 = quaternion_matrix(q.map(|x| 3.0 * x));
        assert!(max_diff(&m, &m2) < 1e-15);
        // A product composes: R(p ⊗ q) = R(p) R(q), i.e. Λ(p ⊗ q) = Λ(q) Λ(p).
        let p = [0.9f64, 0.1, -0.3, 0.2];
        let pq = quaternion_product(p, q);
        let want = mat_mul(&quaternion_matrix(q), &quaternion_matrix(p));
        assert!(max_diff(&quaternion_matrix(pq), &want) < 1e-15);
    }

    #[test]
    fn euler_and_quaternion_agree_and_round_trip() {
        for t in angles() {
            let q = euler_to_quaternion(t);
            assert!((q.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-15);
            assert!(q[0] >= 0.0);
            assert!(max_diff(&quaternion_matrix(q), &euler_matrix(t)) < 1e-15);
            // Back to the angles: the same rotation; the same angles when
            // θ₁, θ₂ ∈ (−π, π] and θ₃ ∈ (−π/2, π/2).
            let back = quaternion_to_euler(q);
            assert!(max_diff(&euler_matrix(back), &euler_matrix(t)) < 1e-14);
            if t[2].abs() < std::f64::consts::FRAC_PI_2 {
                for k in 0..3 {
                    assert!((back[k] - t[k]).abs() < 1e-13, "{t:?} -> {back:?}");
                }
            }
            // Matrix → quaternion → matrix.
            let m = euler_matrix(t);
            let q2 = matrix_to_quaternion(&m);
            assert!(max_diff(&quaternion_matrix(q2), &m) < 1e-15);
            for k in 0..4 {
                assert!((q2[k] - q[k]).abs() < 1e-15, "{q:?} {q2:?}");
            }
        }
    }

    #[test]
    fn euler_extraction_at_gimbal_lock_gives_the_same_rotation() {
        for t in [
            [0.3, 0.5, std::f64::consts::FRAC_PI_2],
            [-1.0, 2.0, -std::f64::consts::FRAC_PI_2],
        ] {
            let m = euler_matrix(t);
            let back = matrix_to_euler(&m);
            assert!(max_diff(&euler_matrix(back), &m) < 1e-12, "{back:?}");
        }
    }

    #[test]
    fn orbital_axes_are_right_handed_and_follow_the_orbit() {
        let r = [7e6, 1e5, -2e5];
        let v = [10.0, 7.5e3, 1e3];
        let c = orbital_axes(r, v).unwrap();
        let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(max_diff(&mat_mul(&c, &transpose(&c)), &identity) < 1e-15);
        assert!((det(&c) - 1.0).abs() < 1e-15);
        // R is radial; V lies in the (radial, along-track) plane with a
        // positive along-track component.
        let rc = apply(&c, r);
        assert!((rc[0] - norm(r)).abs() < 1e-8 && rc[1].abs() < 1e-8 && rc[2].abs() < 1e-8);
        let vc = apply(&c, v);
        assert!(vc[1] > 0.0 && vc[2].abs() < 1e-10);
        assert!((orbit_rate(r, v) - vc[1] / norm(r)).abs() < 1e-18);
        assert!(orbital_axes(r, r).is_none());
        assert_eq!(apply_transpose(&c, apply(&c, v)).map(|x| x.round()), v);
    }
}
