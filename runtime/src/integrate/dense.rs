//! The continuous extension of an accepted step.

use super::tableau::combine_h;

/// The continuous extension of one accepted step `t_start → t_end`:
/// `y(t_start + s·h) = y0 + s·(F0 + (1−s)·(F1 + s·(F2 + (1−s)·(F3 + …))))`,
/// with 3 rows `F` (cubic Hermite, RKF45), 4 (Dormand–Prince, 4th order) or
/// 7 (DOP853, 7th order).
#[derive(Debug, Clone, PartialEq)]
pub struct Interpolant {
    t0: f64,
    h: f64,
    y0: Vec<f64>,
    /// Row-major, `rows × n`.
    f: Vec<f64>,
    rows: usize,
}

impl Interpolant {
    pub(super) fn new(n: usize, rows: usize) -> Self {
        Interpolant {
            t0: 0.0,
            h: 0.0,
            y0: vec![0.0; n],
            f: vec![0.0; rows * n],
            rows,
        }
    }
    /// Start of the step.
    pub fn t_start(&self) -> f64 {
        self.t0
    }
    /// End of the step.
    pub fn t_end(&self) -> f64 {
        self.t0 + self.h
    }
    /// Writes the interpolated state at `t` into `out` (meant for `t` within
    /// the step; outside it is an extrapolation).
    pub fn eval(&self, t: f64, out: &mut [f64]) {
        let n = self.y0.len();
        let s = if self.h != 0.0 {
            (t - self.t0) / self.h
        } else {
            0.0
        };
        let s1 = 1.0 - s;
        let row = |j: usize| &self.f[j * n..(j + 1) * n];
        out[..n].copy_from_slice(row(self.rows - 1));
        for j in (0..self.rows - 1).rev() {
            let fac = if j % 2 == 0 { s1 } else { s };
            for (o, fj) in out.iter_mut().zip(row(j)) {
                *o = fj + fac * *o;
            }
        }
        for (o, y) in out.iter_mut().zip(&self.y0) {
            *o = y + s * *o;
        }
    }
    /// The first three rows: cubic Hermite from the step ends' states and
    /// derivatives `f0`, `f1`.
    pub(super) fn set_hermite(
        &mut self,
        t0: f64,
        h: f64,
        y0: &[f64],
        y1: &[f64],
        f0: &[f64],
        f1: &[f64],
    ) {
        let n = y0.len();
        self.t0 = t0;
        self.h = h;
        self.y0.copy_from_slice(y0);
        let (r0, rest) = self.f.split_at_mut(n);
        let (r1, rest) = rest.split_at_mut(n);
        let r2 = &mut rest[..n];
        for i in 0..n {
            let d = y1[i] - y0[i];
            r0[i] = d;
            r1[i] = h * f0[i] - d;
            r2[i] = 2.0 * d - h * (f0[i] + f1[i]);
        }
    }
    /// Row `j` as `h·Σ d·k` over the stages.
    pub(super) fn set_row(&mut self, j: usize, k1: &[f64], ks: &[Vec<f64>], d: &[f64]) {
        let n = self.y0.len();
        let h = self.h;
        combine_h(&mut self.f[j * n..(j + 1) * n], h, k1, ks, d);
    }
}
