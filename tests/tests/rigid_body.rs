//! A lone rigid body without gravity (issue 3): the torque-free motion
//! conserves the inertial angular momentum and the energy; the Euler-angle
//! and quaternion parametrisations, and the body-frame and inertial
//! formulations, give the same motion; an axisymmetric body follows the
//! closed-form precession; and Euler angles stop at gimbal lock where
//! quaternions carry on.

mod common;
use common::body::*;
use tros_runtime::{BodyState, Outcome, RunRecord};

/// Principal moments about the centre of mass (kg m²).
const MOMENTS: [f64; 3] = [300.0, 350.0, 400.0];

/// Error estimates: a run at tolerance `rtol` is compared with one at
/// `rtol / REFINE`. DOP853's global error is about proportional to the
/// tolerance, so the difference is the coarse run's error to within
/// 1/REFINE. (Halving the tolerance scatters too much: DOP853's steps then
/// change by only 2^(1/8), and the two runs' errors are not in the ratio 2
/// at every output time.)
const REFINE: f64 = 16.0;
/// Factor on an error estimate before it bounds a measured difference:
/// tolerance proportionality holds to some tens of per cent.
const SLACK: f64 = 2.0;

struct Body<'a> {
    formulation: &'a str,
    attitude: &'a str,
    moments: [f64; 3],
    omega: [f64; 3],
    /// Extra `[[body]]` lines (initial attitude, centre of mass, …).
    extra: String,
    position: [f64; 3],
    velocity: [f64; 3],
    t_end: f64,
    interval: f64,
    rtol: f64,
}

impl Body<'_> {
    fn spec(&self) -> String {
        format!(
            r#"
[model]
name = "lone-body"
dimensions = 3
formulation = "{formulation}"
[[body]]
name = "sat"
mass = 500.0
principal_moments = {moments:?}
attitude = "{attitude}"
position = {position:?}
velocity = {velocity:?}
angular_velocity = {omega:?}
{extra}
[solver]
method = "dop853"
t_end = {t_end:?}
atol = {atol:?}
rtol = {rtol:?}
[output]
interval = {interval:?}
shape_times = [0.0]
plots = false
"#,
            formulation = self.formulation,
            attitude = self.attitude,
            moments = self.moments,
            position = self.position,
            velocity = self.velocity,
            omega = self.omega,
            extra = self.extra,
            t_end = self.t_end,
            interval = self.interval,
            // Angles and ω are O(0.1–1); positions are near zero or grow
            // slowly: the absolute tolerance is the relative one at unit
            // scale.
            atol = self.rtol,
            rtol = self.rtol,
        )
    }

    fn run(&self) -> (RunRecord, f64) {
        let (_, record, wall) = run_spec_with(&self.spec(), true);
        (record, wall)
    }
}

fn tumble(attitude: &str, rtol: f64) -> Body<'_> {
    Body {
        formulation: "body-frame",
        attitude,
        moments: MOMENTS,
        // Mostly about the intermediate axis, below the separatrix
        // (2T B − H² = A(B−A)ω1² − C(C−B)ω3² < 0): the polhode circles the
        // major axis and ω2 flips sign every ~120 s, ω ≈ 0.5 rad/s is a spin
        // period of 12.6 s.
        omega: [0.02, 0.5, 0.03],
        extra: String::new(),
        position: [0.0; 3],
        velocity: [0.0; 3],
        t_end: 600.0,
        interval: 2.0,
        rtol,
    }
}

/// Largest difference over the run of Λ (entries) and of ω (rad/s).
fn state_difference(a: &[BodyState], b: &[BodyState]) -> (f64, f64) {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).fold((0.0f64, 0.0f64), |(dl, dw), (x, y)| {
        (
            dl.max(max_diff(&x.rotation, &y.rotation)),
            dw.max(max_diff(&x.angular_velocity, &y.angular_velocity)),
        )
    })
}

/// Relative drifts of the inertial angular momentum and of the energy,
/// max over the samples; and the linear momentum's largest component.
fn conservation(record: &RunRecord) -> (f64, f64, f64) {
    let s0 = &record.samples[0];
    let h0 = s0.momentum.expect("momentum").angular;
    let e0 = s0.energy.total();
    let mut dh = 0.0f64;
    let mut de = 0.0f64;
    let mut p = 0.0f64;
    for s in &record.samples {
        let m = s.momentum.expect("momentum");
        dh = dh.max(norm(sub(m.angular, h0)) / norm(h0));
        de = de.max((s.energy.total() - e0).abs() / e0.abs());
        p = p.max(m.linear.iter().fold(0.0, |a: f64, x| a.max(x.abs())));
    }
    (dh, de, p)
}

#[test]
fn torque_free_tumble_conserves_momentum_and_energy_in_both_parametrisations() {
    let rtol = 1e-10;
    let (euler, w1) = tumble("euler-angles", rtol).run();
    let (euler2, w2) = tumble("euler-angles", rtol / REFINE).run();
    let (quat, w3) = tumble("quaternion", rtol).run();
    let (quat2, w4) = tumble("quaternion", rtol / REFINE).run();
    for r in [&euler, &euler2, &quat, &quat2] {
        assert_eq!(r.outcome, Outcome::Completed);
    }
    let (se, se2, sq, sq2) = (
        body_states(&euler),
        body_states(&euler2),
        body_states(&quat),
        body_states(&quat2),
    );
    // Global error of each run: its difference from a run at a tolerance
    // REFINE times tighter.
    let (el, ew) = state_difference(&se, &se2);
    let (ql, qw) = state_difference(&sq, &sq2);
    let (dl, dw) = state_difference(&se, &sq);
    // Away from gimbal lock: sin θ3 = Λ₁₂.
    let min_cos = se
        .iter()
        .map(|b| (1.0 - b.rotation[1] * b.rotation[1]).sqrt())
        .fold(f64::INFINITY, f64::min);
    let flips = se
        .windows(2)
        .filter(|w| w[0].angular_velocity[1] * w[1].angular_velocity[1] < 0.0)
        .count();
    let (eh, ee, ep) = conservation(&euler);
    let (qh, qe, qp) = conservation(&quat);
    println!(
        "tumble 600 s (48 spin periods, {flips} flips of ω2): min |cos θ3| = {min_cos:.3}\n  \
         euler-angles: |ΔH|/|H| = {eh:.2e}, |ΔE|/E = {ee:.2e}, |p| = {ep:.1e}; \
         error estimate: Λ {el:.2e}, ω {ew:.2e} rad/s; {} steps, {w1:.2} s (+{w2:.2} s)\n  \
         quaternion:   |ΔH|/|H| = {qh:.2e}, |ΔE|/E = {qe:.2e}, |p| = {qp:.1e}; \
         error estimate: Λ {ql:.2e}, ω {qw:.2e} rad/s; {} steps, {w3:.2} s (+{w4:.2} s)\n  \
         euler-angles vs quaternion: Λ {dl:.2e}, ω {dw:.2e} rad/s",
        euler.stats.accepted_steps, quat.stats.accepted_steps
    );
    assert!(min_cos > 0.5, "the tumble came near gimbal lock");
    assert!(flips >= 4, "not a tumble: {flips} flips of ω2");
    // The two parametrisations integrate different coordinates, so they may
    // differ by up to the sum of their errors (SLACK on the estimates).
    let floor = 1e-14; // rounding of O(1) entries over ~1e3 steps
    assert!(dl <= SLACK * (el + ql) + floor, "Λ differs by {dl:e}");
    assert!(dw <= SLACK * (ew + qw) + floor, "ω differs by {dw:e}");
    // Conserved quantities can drift no more than the state errors allow:
    // H = Λᵀ J ω gives |ΔH|/|H| ≤ 3 |ΔΛ|_max + (C/A) |Δω|/|ω|, and
    // E = ½ ωᵀ J ω gives |ΔE|/E ≤ 2 (C/A) |Δω|/|ω|, with |ω| ≥ 0.4 rad/s
    // throughout (|ω|² ≥ 2T/C = 0.22 rad²/s²); SLACK on the error
    // estimates, plus the rounding floor of sums of O(1e2) terms.
    let ratio = MOMENTS[2] / MOMENTS[0];
    for (what, h, e, l, w) in [("euler", eh, ee, el, ew), ("quaternion", qh, qe, ql, qw)] {
        let bound_h = SLACK * (3.0 * l + ratio * w / 0.4) + 1e-13;
        let bound_e = SLACK * 2.0 * ratio * w / 0.4 + 1e-13;
        assert!(h <= bound_h, "{what}: |ΔH|/|H| = {h:e} > {bound_h:e}");
        assert!(e <= bound_e, "{what}: |ΔE|/E = {e:e} > {bound_e:e}");
    }
    // The body is at rest at the origin: its linear momentum stays zero.
    assert!(ep < 1e-12 && qp < 1e-12, "linear momentum {ep:e}, {qp:e}");
}

/// `Λ(t)` of a torque-free axisymmetric body (A = B): the body → inertial
/// rotation is `Q(t) = R_h(Ω_I t) Q(0) R_z(−Ω_p t)`, the body turning about
/// its symmetry axis at `Ω_p = (C − A)/A ω3` relative to a frame that turns
/// about `H` at `Ω_I = |H|/A`; in body axes `ω = (ω⊥ cos Ω_p t, ω⊥ sin Ω_p t, ω3)`.
fn axisymmetric_closed_form(
    lambda0: &[f64; 9],
    omega0: [f64; 3],
    a: f64,
    c: f64,
    t: f64,
) -> ([f64; 9], [f64; 3]) {
    let h_body = [a * omega0[0], a * omega0[1], c * omega0[2]];
    let h = mat_t_vec(lambda0, h_body);
    let omega_i = norm(h) / a;
    let omega_p = (c - a) / a * omega0[2];
    let q0 = transpose(lambda0);
    let q = mat_mul(
        &mat_mul(&axis_rotation(h, omega_i * t), &q0),
        &axis_rotation([0.0, 0.0, 1.0], -omega_p * t),
    );
    let (s, co) = (omega_p * t).sin_cos();
    let w = [
        omega0[0] * co - omega0[1] * s,
        omega0[0] * s + omega0[1] * co,
        omega0[2],
    ];
    (transpose(&q), w)
}

#[test]
fn axisymmetric_body_precesses_at_the_closed_form_rate() {
    let (a, c) = (300.0, 400.0);
    let omega0 = [0.1, 0.0, 0.5];
    // Body z (the symmetry axis, nearly along H) on the inertial y axis:
    // the body x axis then stays far from it, away from gimbal lock.
    let angles = [-90.0f64, 0.0, 0.0];
    let lambda0 = flat(&tros_spec::attitude::euler_matrix(
        angles.map(f64::to_radians),
    ));
    let omega_p = (c - a) / a * omega0[2];
    let t_end = 300.0;
    let body = |attitude, rtol| Body {
        formulation: "body-frame",
        attitude,
        moments: [a, a, c],
        omega: omega0,
        extra: format!("euler_angles_deg = {angles:?}"),
        position: [0.0; 3],
        velocity: [0.0; 3],
        t_end,
        interval: 1.0,
        rtol,
    };
    let rtol = 1e-10;
    for attitude in ["euler-angles", "quaternion"] {
        let (rec, wall) = body(attitude, rtol).run();
        let (rec2, _) = body(attitude, rtol / REFINE).run();
        assert_eq!(rec.outcome, Outcome::Completed);
        let (s, s2) = (body_states(&rec), body_states(&rec2));
        let (hl, hw) = state_difference(&s, &s2);
        let mut el = 0.0f64;
        let mut ew = 0.0f64;
        let mut min_cos = f64::INFINITY;
        for (b, sample) in s.iter().zip(&rec.samples) {
            let (l, w) = axisymmetric_closed_form(&lambda0, omega0, a, c, sample.t);
            el = el.max(max_diff(&b.rotation, &l));
            ew = ew.max(max_diff(&b.angular_velocity, &w));
            min_cos = min_cos.min((1.0 - b.rotation[1] * b.rotation[1]).sqrt());
        }
        println!(
            "axisymmetric {attitude}: Ω_p = {omega_p:.6} rad/s ({:.1} precession periods in {t_end} s); \
             closed form vs run: Λ {el:.2e}, ω {ew:.2e} rad/s; error estimate: Λ {hl:.2e}, \
             ω {hw:.2e}; min |cos θ3| = {min_cos:.3}; {} steps, {wall:.2} s",
            omega_p * t_end / std::f64::consts::TAU,
            rec.stats.accepted_steps
        );
        assert!(min_cos > 0.5);
        // The closed form is exact: the difference is the run's global
        // error (SLACK on its estimate), plus rounding of O(1) values.
        assert!(
            el <= SLACK * hl + 1e-13,
            "{attitude}: Λ off the closed form by {el:e}"
        );
        assert!(
            ew <= SLACK * hw + 1e-13,
            "{attitude}: ω off the closed form by {ew:e}"
        );
    }
}

#[test]
fn euler_angles_stop_at_gimbal_lock_and_quaternions_carry_on() {
    // A steady spin about the major principal axis (an exact torque-free
    // motion): Q(t) = R_n(ω t) Q(0), n the body z axis (inertial). With n
    // tilted by δ out of the plane normal to the inertial y axis, the body
    // x axis sweeps the plane normal to n and passes within δ of y at
    // t* — the gimbal lock of the sequence x-z-y, sin θ3 = Λ₁₂ = x·y —
    // where θ1, θ2 turn by ~π within ~δ/ω.
    let w = 0.2;
    let delta: f64 = 2e-4;
    let t_star = 10.0; // ω t* = 2 rad < π: the first pass near ±y
    let alpha = 30f64.to_radians();
    let n = [
        delta.cos() * alpha.sin(),
        delta.sin(),
        delta.cos() * alpha.cos(),
    ];
    let y = [0.0, 1.0, 0.0];
    let p = unit(sub(y, scale(dot(y, n), n)));
    let x0 = mat_vec(&axis_rotation(n, -w * t_star), p);
    let y0 = cross(n, x0);
    // Λ's rows are the body axes in inertial components.
    let lambda0 = [x0[0], x0[1], x0[2], y0[0], y0[1], y0[2], n[0], n[1], n[2]];
    let m3: tros_spec::attitude::Mat3 =
        std::array::from_fn(|i| std::array::from_fn(|j| lambda0[3 * i + j]));
    let q0 = tros_spec::attitude::matrix_to_quaternion(&m3);
    let t_end = 20.0;
    let body = |attitude| Body {
        formulation: "body-frame",
        attitude,
        moments: MOMENTS,
        omega: [0.0, 0.0, w],
        extra: format!("quaternion = {q0:?}"),
        position: [0.0; 3],
        velocity: [0.0; 3],
        t_end,
        interval: 0.5,
        rtol: 1e-10,
    };
    // The spin ends where |cos θ3| < 1e-3 (GIMBAL_LIMIT of the kernels,
    // codegen/src/emit_body.rs): 1 − (x·y)² = sin²δ + cos²δ sin²(ω τ) < 1e-6,
    // so at |τ| = |t − t*| < √(1e-6 − δ²)/ω.
    let window = (1e-6 - delta * delta).sqrt() / w;

    let (euler, wall_e) = body("euler-angles").run();
    let Outcome::Diverged { t, point, reason } = &euler.outcome else {
        panic!(
            "the Euler-angle run went through gimbal lock: {:?}",
            euler.outcome
        );
    };
    println!(
        "gimbal lock: predicted at t* = {t_star} s (window ±{:.2} ms), stopped at t = {t:.6} s \
             (t − t* = {:+.3} ms) after {} steps, {wall_e:.2} s: {reason}",
        window * 1e3,
        (t - t_star) * 1e3,
        euler.stats.accepted_steps
    );
    assert!(
        reason.contains("gimbal lock") && reason.contains("quaternion"),
        "{reason}"
    );
    assert!(
        reason.contains("sat"),
        "the message names the body: {reason}"
    );
    assert!(
        point.is_none() || point.as_deref() == Some("sat"),
        "{point:?}"
    );
    assert!(
        (t - t_star).abs() <= window,
        "stopped at {t}, not within {window} s of {t_star}"
    );

    let (quat, wall_q) = body("quaternion").run();
    assert_eq!(quat.outcome, Outcome::Completed);
    // Through the lock and on: against the closed form.
    let mut err = 0.0f64;
    for (b, s) in body_states(&quat).iter().zip(&quat.samples) {
        let q = mat_mul(&axis_rotation(n, w * s.t), &transpose(&lambda0));
        err = err.max(max_diff(&b.rotation, &transpose(&q)));
        err = err.max(max_diff(&b.angular_velocity, &[0.0, 0.0, w]));
    }
    println!(
        "quaternion: completed {t_end} s ({} steps, {wall_q:.2} s), max |Λ − closed form| = {err:.2e}",
        quat.stats.accepted_steps
    );
    // 4 rad of spin at rtol 1e-10 over a few dozen steps: the global error
    // is some 1e-10 per radian; 1e-8 leaves a hundredfold margin yet fails
    // for any wrong rate.
    assert!(err < 1e-8, "quaternion run off the closed form by {err:e}");
}

#[test]
fn lone_body_moves_alike_in_both_formulations() {
    // Centre of mass off O and a drift: the formulations' translational
    // unknowns differ (v₀ = Λ Ṙ₀ in body axes, turning with the body, or
    // the centre of mass's inertial velocity).
    let c = [0.3, -0.2, 0.1];
    let v = [1.0, 2.0, 3.0];
    let body = |formulation, attitude, rtol| Body {
        formulation,
        attitude,
        moments: MOMENTS,
        omega: [0.02, 0.5, 0.03],
        extra: format!("centre_of_mass = {c:?}"),
        position: [10.0, -20.0, 30.0],
        velocity: v,
        t_end: 300.0,
        interval: 2.0,
        rtol,
    };
    let rtol = 1e-10;
    for attitude in ["euler-angles", "quaternion"] {
        let runs: Vec<Vec<BodyState>> = [
            ("body-frame", rtol),
            ("body-frame", rtol / REFINE),
            ("inertial", rtol),
            ("inertial", rtol / REFINE),
        ]
        .iter()
        .map(|&(f, r)| {
            let (rec, _) = body(f, attitude, r).run();
            assert_eq!(rec.outcome, Outcome::Completed, "{f} {attitude}");
            body_states(&rec)
        })
        .collect();
        let pos = |s: &[BodyState]| -> Vec<f64> { s.iter().flat_map(|b| b.position).collect() };
        let vel = |s: &[BodyState]| -> Vec<f64> { s.iter().flat_map(|b| b.velocity).collect() };
        let (bl, bw) = state_difference(&runs[0], &runs[1]);
        let (il, iw) = state_difference(&runs[2], &runs[3]);
        let (dl, dw) = state_difference(&runs[0], &runs[2]);
        let bx = max_diff(&pos(&runs[0]), &pos(&runs[1]));
        let ix = max_diff(&pos(&runs[2]), &pos(&runs[3]));
        let dx = max_diff(&pos(&runs[0]), &pos(&runs[2]));
        let bv = max_diff(&vel(&runs[0]), &vel(&runs[1]));
        let iv = max_diff(&vel(&runs[2]), &vel(&runs[3]));
        let dv = max_diff(&vel(&runs[0]), &vel(&runs[2]));
        // The centre of mass drifts uniformly in both.
        let xc = |b: &BodyState| add(b.position, mat_t_vec(&b.rotation, c));
        let vc0 = add(
            v,
            mat_t_vec(&runs[0][0].rotation, cross(runs[0][0].angular_velocity, c)),
        );
        let mut line = [0.0f64; 2];
        for (k, f) in [0, 2].iter().enumerate() {
            let x0 = xc(&runs[*f][0]);
            for (i, b) in runs[*f].iter().enumerate() {
                let t = 2.0 * i as f64;
                line[k] = line[k].max(norm(sub(xc(b), add(x0, scale(t, vc0)))));
            }
        }
        println!(
            "lone body, {attitude}: body-frame vs inertial: Λ {dl:.2e}, ω {dw:.2e}, R₀ {dx:.2e} m, Ṙ₀ {dv:.2e} m/s; \
             error estimates (body-frame / inertial): Λ {bl:.2e}/{il:.2e}, ω {bw:.2e}/{iw:.2e}, \
             R₀ {bx:.2e}/{ix:.2e}, Ṙ₀ {bv:.2e}/{iv:.2e}; centre of mass off its line by {:.2e}/{:.2e} m",
            line[0], line[1]
        );
        // As above: the two may differ by the sum of their errors; the
        // floors are rounding of O(1) angles and O(1e3) m positions.
        assert!(dl <= SLACK * (bl + il) + 1e-14, "Λ differs by {dl:e}");
        assert!(dw <= SLACK * (bw + iw) + 1e-14, "ω differs by {dw:e}");
        assert!(dx <= SLACK * (bx + ix) + 1e-11, "R₀ differs by {dx:e}");
        assert!(dv <= SLACK * (bv + iv) + 1e-13, "Ṙ₀ differs by {dv:e}");
        // The centre of mass's line is exact: off it by the run's error.
        for (k, h) in [(0, bx), (1, ix)] {
            assert!(
                line[k] <= SLACK * h + 1e-11,
                "centre of mass off its line by {:e}",
                line[k]
            );
        }
    }
}
