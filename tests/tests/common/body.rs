//! Helpers of the rigid-body tests (issue 3): running a spec text with the
//! interpreter, small 3-vector and 3×3 (row-major `[f64; 9]`, as in
//! `BodyState::rotation`) algebra, and orbital axes of a body state.

use tros_runtime::simulate::{integrator_options, run_with, RunOptions};
use tros_runtime::{BodyState, RunRecord};
use tros_spec::System;

/// Parses `spec` and runs it with the interpreted kernels and the spec's
/// solver settings (output times stepped onto); also returns the wall time
/// of the run (s).
pub fn run_spec(spec: &str) -> (System, RunRecord, f64) {
    run_spec_with(spec, false)
}

/// [`run_spec`], with the output times interpolated by the method's dense
/// output when `dense` (the steps are then the error controller's alone).
pub fn run_spec_with(spec: &str, dense: bool) -> (System, RunRecord, f64) {
    let system = super::parse(spec);
    let model = super::interpreted(&system);
    let mut opts = integrator_options(&system);
    opts.dense_output = dense;
    let t0 = std::time::Instant::now();
    let record = run_with(&system, model.as_ref(), &RunOptions::default(), &opts)
        .unwrap_or_else(|e| panic!("{e}"));
    (system, record, t0.elapsed().as_secs_f64())
}

/// The body state of every sample (panics when a sample has none).
pub fn body_states(record: &RunRecord) -> Vec<BodyState> {
    record
        .samples
        .iter()
        .map(|s| s.body.expect("a body state in every sample"))
        .collect()
}

pub type V3 = [f64; 3];

pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

pub fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}

pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub fn scale(k: f64, a: V3) -> V3 {
    [k * a[0], k * a[1], k * a[2]]
}

pub fn unit(a: V3) -> V3 {
    scale(1.0 / norm(a), a)
}

/// `M x` for row-major `m`.
pub fn mat_vec(m: &[f64; 9], x: V3) -> V3 {
    [
        m[0] * x[0] + m[1] * x[1] + m[2] * x[2],
        m[3] * x[0] + m[4] * x[1] + m[5] * x[2],
        m[6] * x[0] + m[7] * x[1] + m[8] * x[2],
    ]
}

/// `Mᵀ x` for row-major `m`.
pub fn mat_t_vec(m: &[f64; 9], x: V3) -> V3 {
    [
        m[0] * x[0] + m[3] * x[1] + m[6] * x[2],
        m[1] * x[0] + m[4] * x[1] + m[7] * x[2],
        m[2] * x[0] + m[5] * x[1] + m[8] * x[2],
    ]
}

/// Largest entry of `|a − b|`.
pub fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Row-major `[f64; 9]` of a `Mat3`.
pub fn flat(m: &tros_spec::attitude::Mat3) -> [f64; 9] {
    std::array::from_fn(|k| m[k / 3][k % 3])
}

/// Rotation matrix (active) by `angle` about the unit `axis`, row-major.
pub fn axis_rotation(axis: V3, angle: f64) -> [f64; 9] {
    let (s, c) = angle.sin_cos();
    let [x, y, z] = unit(axis);
    let t = 1.0 - c;
    [
        c + x * x * t,
        x * y * t - z * s,
        x * z * t + y * s,
        y * x * t + z * s,
        c + y * y * t,
        y * z * t - x * s,
        z * x * t - y * s,
        z * y * t + x * s,
        c + z * z * t,
    ]
}

/// `A B`, row-major.
pub fn mat_mul(a: &[f64; 9], b: &[f64; 9]) -> [f64; 9] {
    std::array::from_fn(|k| {
        let (i, j) = (k / 3, k % 3);
        (0..3).map(|l| a[3 * i + l] * b[3 * l + j]).sum()
    })
}

pub fn transpose(m: &[f64; 9]) -> [f64; 9] {
    std::array::from_fn(|k| m[3 * (k % 3) + k / 3])
}

/// Orbital axes (rows `e_r`, `e_t`, `e_n`) of the body's reference point.
pub fn orbital_axes(b: &BodyState) -> [V3; 3] {
    let e_r = unit(b.position);
    let e_n = unit(cross(b.position, b.velocity));
    [e_r, cross(e_n, e_r), e_n]
}

/// Components of `x` in the axes `c` (rows).
pub fn components(c: &[V3; 3], x: V3) -> V3 {
    [dot(c[0], x), dot(c[1], x), dot(c[2], x)]
}
