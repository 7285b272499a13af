//! Location of sign changes of the event functions within an accepted step.

use super::dense::Interpolant;
use super::tableau::{rk_step, StepError, Work};
use super::{IntegratorStats, OdeSystem, Options};
use tros_spec::Method;

/// Scratch space of the event locator (allocated only when there are events).
pub(super) struct EventWork {
    /// Cubic Hermite interpolant of the step being searched.
    pub(super) interp: Interpolant,
    /// `f` at the end of the accepted step.
    pub(super) f1: Vec<f64>,
    /// Interpolated state.
    pub(super) yi: Vec<f64>,
    /// Event values at the latest trial point.
    pub(super) g: Vec<f64>,
    /// Event values at the old-side end of the bracket.
    pub(super) g_at_a: Vec<f64>,
}

impl EventWork {
    pub(super) fn new(n: usize, n_events: usize) -> Self {
        EventWork {
            interp: Interpolant::new(n, 3),
            f1: vec![0.0; n],
            yi: vec![0.0; n],
            g: vec![0.0; n_events],
            g_at_a: vec![0.0; n_events],
        }
    }
}

/// The earliest crossing among the events whose sign at `hi` differs from
/// `signs`, by linear interpolation of `ga` (at `lo`) and `gb` (at `hi`).
fn earliest_crossing(ga: &[f64], gb: &[f64], lo: f64, hi: f64, signs: &[f64]) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for k in 0..gb.len() {
        if gb[k] * signs[k] < 0.0 {
            let denom = ga[k] - gb[k];
            let frac = if denom != 0.0 {
                (ga[k] / denom).clamp(0.0, 1.0)
            } else {
                0.5
            };
            let tc = lo + frac * (hi - lo);
            if best.is_none_or(|(_, b)| tc < b) {
                best = Some((k, tc));
            }
        }
    }
    best.map(|(k, _)| k)
}

/// A bracket of the earliest root in step length from the step start: `a`
/// on the old side of every event, `b` past the root of event `k`. `ga`,
/// `gb` are event `k`'s values there, Illinois-weighted.
struct Bracket {
    a: f64,
    b: f64,
    ga: f64,
    gb: f64,
    k: usize,
    /// Which end the last update kept (−1: `a`, 1: `b`, 0: neither).
    side: i32,
}

impl Bracket {
    /// The whole step `[0, h]`; `g_at_a` is set to `g_start`.
    fn new(h: f64, g_start: &[f64], g_end: &[f64], signs: &[f64], g_at_a: &mut [f64]) -> Self {
        let k =
            earliest_crossing(g_start, g_end, 0.0, h, signs).expect("caller checked a crossing");
        g_at_a.copy_from_slice(g_start);
        Bracket {
            a: 0.0,
            b: h,
            ga: g_start[k],
            gb: g_end[k],
            k,
            side: 0,
        }
    }
    /// The regula falsi point, strictly inside (bisection when it stalls at
    /// an end).
    fn trial(&self) -> f64 {
        let (a, b, ga, gb) = (self.a, self.b, self.ga, self.gb);
        let c = if ga != gb {
            b - gb * (b - a) / (gb - ga)
        } else {
            0.5 * (a + b)
        };
        if c > a && c < b {
            c
        } else {
            0.5 * (a + b)
        }
    }
    /// Records the event values `g` at `c` (inside the bracket); true when
    /// `c` is past the earliest root (it becomes `b`).
    fn update(&mut self, c: f64, g: &[f64], g_at_a: &mut [f64], signs: &[f64]) -> bool {
        if let Some(k2) = earliest_crossing(g_at_a, g, self.a, c, signs) {
            // Some event crossed before c: the earliest root lies in (a, c).
            self.b = c;
            if k2 != self.k {
                self.k = k2;
                self.ga = g_at_a[k2];
                self.gb = g[k2];
                self.side = 0;
            } else {
                self.gb = g[k2];
                // Illinois: the same end retained twice, halve its value.
                if self.side == -1 {
                    self.ga *= 0.5;
                }
                self.side = -1;
            }
            true
        } else {
            // c is on the old side of every event.
            self.a = c;
            self.ga = g[self.k];
            g_at_a.copy_from_slice(g);
            if self.side == 1 {
                self.gb *= 0.5;
            }
            self.side = 1;
            false
        }
    }
}

/// Locates the earliest sign change of the event functions within the
/// accepted step `(t, y) → t + h` and steps onto it: returns the step length
/// `tau` just past the root (within `tol` of it) and the event index; `w.ynew`
/// then holds the state at `t + tau`, from a real step of the method.
/// `Err(component)` if a trial step became non-finite.
///
/// The root is first found on the step's cubic Hermite interpolant (no
/// evaluations of `f` but one, at the step end), then confirmed on real
/// steps: one at the interpolated root, a Newton correction from its event
/// value with the interpolant's slope, accepted when the real step lands past
/// the root by at most `tol` (by that slope). Usually two real steps; when
/// the interpolant misleads, Illinois regula falsi on real steps from the
/// bracket the trials left.
#[allow(clippy::too_many_arguments)]
pub(super) fn locate_event<S: OdeSystem>(
    sys: &mut S,
    t: f64,
    y: &[f64],
    h: f64,
    err_h: f64,
    g_start: &[f64],
    g_end: &[f64],
    signs: &[f64],
    opts: &Options,
    w: &mut Work,
    stats: &mut IntegratorStats,
    ev: &mut EventWork,
) -> Result<(f64, usize, f64), usize> {
    // The k1 stage of the step start is still valid (same t, y), so every
    // trial costs the method's stages but the first (RKF45: 5 evaluations,
    // Dormand–Prince: 6, DOP853: 11).
    let tol = (1e-10 * h).max(8.0 * f64::EPSILON * t.abs().max(h));

    // 1. The root along the interpolant.
    if opts.method == Method::Dopri5 {
        ev.f1.copy_from_slice(&w.ks[5]);
    } else {
        sys.rhs(t + h, &w.ynew, &mut ev.f1);
        stats.rhs_evaluations += 1;
    }
    ev.interp.set_hermite(t, h, y, &w.ynew, &w.k[0], &ev.f1);
    let mut guess: Option<(usize, f64, f64)> = None; // (event, root, slope)
    if ev.f1.iter().all(|f| f.is_finite()) {
        let mut bi = Bracket::new(h, g_start, g_end, signs, &mut ev.g_at_a);
        let mut iterations = 0;
        // The real steps' root differs from the interpolant's by about the
        // local error, far more than the final tolerance.
        let tol_i = 1e-8 * h;
        while bi.b - bi.a > tol_i && iterations < 100 {
            iterations += 1;
            let c = bi.trial();
            ev.interp.eval(t + c, &mut ev.yi);
            sys.events(t + c, &ev.yi, &mut ev.g);
            if !ev.g.iter().all(|g| g.is_finite()) {
                break;
            }
            bi.update(c, &ev.g, &mut ev.g_at_a, signs);
        }
        if bi.b - bi.a <= tol_i {
            // Event k's slope along the interpolant, by a central difference
            // over a thousandth of the step.
            let (k, root) = (bi.k, 0.5 * (bi.a + bi.b));
            let d = 1e-3 * h;
            ev.interp.eval(t + root + d, &mut ev.yi);
            sys.events(t + root + d, &ev.yi, &mut ev.g);
            let g_plus = ev.g[k];
            ev.interp.eval(t + root - d, &mut ev.yi);
            sys.events(t + root - d, &ev.yi, &mut ev.g);
            let slope = (g_plus - ev.g[k]) / (2.0 * d);
            if slope.is_finite() && slope != 0.0 {
                guess = Some((k, root, slope));
            }
        }
    }

    // 2. Real steps, keeping a bracket of the earliest root.
    let mut br = Bracket::new(h, g_start, g_end, signs, &mut ev.g_at_a);
    // `w.ynew` holds the state at `b` (on entry: the accepted full step).
    let mut ynew_at_b = true;
    // The error norm of the real step onto b.
    let mut err_b = err_h;
    // One real trial step: its error norm, or the non-finite component.
    let real = |sys: &mut S, c: f64, w: &mut Work, stats: &mut IntegratorStats| match rk_step(
        sys, t, y, c, opts, w, stats,
    ) {
        StepError::Finite(e) => Ok(e),
        StepError::NonFinite(i) => Err(i),
    };
    if let Some((k, root, mut slope)) = guess {
        let mut aim = root + 0.5 * tol;
        // The previous real trial (point, event k's value), for the secant.
        let mut prev: Option<(f64, f64)> = None;
        for _ in 0..3 {
            if !(aim > br.a && aim < br.b) {
                break;
            }
            let e = real(sys, aim, w, stats)?;
            sys.events(t + aim, &w.ynew, &mut ev.g);
            ynew_at_b = br.update(aim, &ev.g, &mut ev.g_at_a, signs);
            if ynew_at_b {
                err_b = e;
            }
            if br.k != k {
                break;
            }
            let gk = ev.g[k];
            if let Some((c0, g0)) = prev {
                let s = (gk - g0) / (aim - c0);
                if s.is_finite() && s != 0.0 && s * slope > 0.0 {
                    slope = s;
                }
            }
            // Past the root by this much, by the slope.
            let over = gk / slope;
            if ynew_at_b && (0.0..=tol).contains(&over) {
                return Ok((aim, k, err_b));
            }
            prev = Some((aim, gk));
            // Newton from the real value.
            aim = aim - over + 0.5 * tol;
        }
    }

    // 3. Illinois regula falsi on real steps.
    let mut iterations = 0;
    while br.b - br.a > tol && iterations < 100 {
        iterations += 1;
        let c = br.trial();
        let e = real(sys, c, w, stats)?;
        sys.events(t + c, &w.ynew, &mut ev.g);
        ynew_at_b = br.update(c, &ev.g, &mut ev.g_at_a, signs);
        if ynew_at_b {
            err_b = e;
        }
    }
    // The step onto b (past the root), so the kink lies on its end.
    if !ynew_at_b {
        err_b = real(sys, br.b, w, stats)?;
    }
    Ok((br.b, br.k, err_b))
}
