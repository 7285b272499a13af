//! Butcher tableaux and one trial step of each method: stages, the new state, the local error estimate and its norm; the starting-step heuristic and DOP853's round-off floor.

use super::{ErrorNorm, IntegratorStats, OdeSystem, Options};
use tros_spec::Method;

// Fehlberg's coefficients (Hairer, Nørsett & Wanner, Table II.5.1).
const C2: f64 = 1.0 / 4.0;
const C3: f64 = 3.0 / 8.0;
const C4: f64 = 12.0 / 13.0;
const C5: f64 = 1.0;
const C6: f64 = 1.0 / 2.0;
const A21: f64 = 1.0 / 4.0;
const A31: f64 = 3.0 / 32.0;
const A32: f64 = 9.0 / 32.0;
const A41: f64 = 1932.0 / 2197.0;
const A42: f64 = -7200.0 / 2197.0;
const A43: f64 = 7296.0 / 2197.0;
const A51: f64 = 439.0 / 216.0;
const A52: f64 = -8.0;
const A53: f64 = 3680.0 / 513.0;
const A54: f64 = -845.0 / 4104.0;
const A61: f64 = -8.0 / 27.0;
const A62: f64 = 2.0;
const A63: f64 = -3544.0 / 2565.0;
const A64: f64 = 1859.0 / 4104.0;
const A65: f64 = -11.0 / 40.0;
/// 4th-order weights.
const B4: [f64; 6] = [
    25.0 / 216.0,
    0.0,
    1408.0 / 2565.0,
    2197.0 / 4104.0,
    -1.0 / 5.0,
    0.0,
];
/// 5th-order weights.
const B5: [f64; 6] = [
    16.0 / 135.0,
    0.0,
    6656.0 / 12825.0,
    28561.0 / 56430.0,
    -9.0 / 50.0,
    2.0 / 55.0,
];

/// Work arrays of one integration (allocated once).
pub(super) struct Work {
    /// RKF45's stages; `k[0]` is the first stage `f(t, y)` of every method.
    pub(super) k: [Vec<f64>; 6],
    /// Stages 2, 3, … of Dormand–Prince and DOP853 (empty for RKF45).
    pub(super) ks: Vec<Vec<f64>>,
    pub(super) ytmp: Vec<f64>,
    /// Candidate state at the end of the trial step.
    pub(super) ynew: Vec<f64>,
    /// Local error estimate (`y5 − y4`; DOP853: its 5th-order estimate).
    pub(super) err: Vec<f64>,
    /// DOP853's 3rd-order error estimate.
    pub(super) err3: Vec<f64>,
    /// Whether `k[0]` holds `f(t, y)` of the current step start.
    pub(super) k1_valid: bool,
    /// DOP853's round-off floor ([`measure_roundoff`]).
    pub(super) roundoff: Roundoff,
}

/// DOP853's estimate of the round-off in its own error estimate.
///
/// Rounding the stage inputs `y + h·Σ a·k` to doubles (relative error up to
/// 2⁻⁵³ of each component) perturbs every stage derivative by some `δk_i`,
/// and the error estimate `h·Σ E5_j k_j` carries `h·‖E5‖₂·δk_i` of noise
/// that no step size removes (it shrinks only like `h`, not `h⁸`). DOP853's
/// weights are large (‖E5‖₂ = 2.18, ‖b‖₂ = 7.56; RKF45's `b5 − b4`: 0.059),
/// so where a tolerance is below that level — a stiff element between nodes
/// far from the origin, a velocity component near zero with a tiny atol —
/// the controller chased noise: 5× smaller steps than RKF45 on the tethered
/// satellite, 4.3× the steps for a tenfold tolerance on falling-5kg. The
/// floor `h·ν_i` is added to the component's scale (`sc_i = atol +
/// rtol·max(|y|,|ynew|) + h·ν_i`), so errors at round-off level no longer
/// shrink the step; accuracy below that level was not attainable anyway (the
/// step's own output carries `h·‖b‖₂·δk_i`).
pub(super) struct Roundoff {
    /// `ν_i = ‖E5‖₂·δk_i`, per component (empty unless DOP853).
    pub(super) floor: Vec<f64>,
    /// Mean square probe response of the previous measurement.
    pub(super) prev_sq: Vec<f64>,
    pub(super) probe_y: Vec<f64>,
    pub(super) probe_f: Vec<f64>,
    /// Probes so far (seeds the sign pattern; runs are reproducible).
    pub(super) probes: u64,
    /// Accepted steps since the last measurement.
    pub(super) since: usize,
}

/// Random-sign probes per round-off measurement, and accepted steps between
/// measurements (4 evaluations per 64 steps of 13: 0.5 % more).
const ROUNDOFF_PROBES: usize = 4;
pub(super) const ROUNDOFF_INTERVAL: usize = 64;

impl Work {
    pub(super) fn new(n: usize, method: Method) -> Self {
        let extra = match method {
            Method::Rkf45 => 0,
            Method::Dopri5 => 6,
            Method::Dop853 => 15,
        };
        Work {
            k: std::array::from_fn(|_| vec![0.0; n]),
            ks: (0..extra).map(|_| vec![0.0; n]).collect(),
            ytmp: vec![0.0; n],
            ynew: vec![0.0; n],
            err: vec![0.0; n],
            err3: vec![0.0; if method == Method::Dop853 { n } else { 0 }],
            k1_valid: false,
            roundoff: {
                let m = if method == Method::Dop853 { n } else { 0 };
                Roundoff {
                    floor: vec![0.0; m],
                    prev_sq: vec![0.0; m],
                    probe_y: vec![0.0; m],
                    probe_f: vec![0.0; m],
                    probes: 0,
                    since: 0,
                }
            },
        }
    }
}

/// Order used by the step-size controller and the starting step: the
/// exponent is `1/q`.
pub(super) fn controller_order(method: Method) -> f64 {
    match method {
        Method::Rkf45 | Method::Dopri5 => 5.0,
        Method::Dop853 => 8.0,
    }
}

// Dormand–Prince 5(4) (HNW I, Table II.5.2). Row i holds a_{i+2, 1..=i+1}.
const DP5_C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const DP5_A: [&[f64]; 6] = [
    &[1.0 / 5.0],
    &[3.0 / 40.0, 9.0 / 40.0],
    &[44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0],
    &[
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
    ],
    &[
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
    ],
    // 5th-order weights b (stage 7 is f at the new point: FSAL).
    &[
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// `b5 − b4` over the seven stages.
const DP5_E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];
/// Coefficients of the 4th-order continuous extension (Hairer's `CONTD5`).
pub(super) const DP5_D: [f64; 7] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

// DOP853 (Hairer, Nørsett & Wanner; the coefficients of `dop853.f`).
// Stages 1–12 make the step, stage 13 is f at the new point (FSAL), stages
// 14–16 only serve the dense output. Row i holds a_{i+2, 1..=i+1}.
#[allow(clippy::excessive_precision)] // the published digits
pub(super) const DOP853_C: [f64; 16] = [
    0.0,
    0.526001519587677318785587544488e-01,
    0.789002279381515978178381316732e-01,
    0.118350341907227396726757197510,
    0.281649658092772603273242802490,
    0.333333333333333333333333333333,
    0.25,
    0.307692307692307692307692307692,
    0.651282051282051282051282051282,
    0.6,
    0.857142857142857142857142857142,
    1.0,
    1.0,
    0.1,
    0.2,
    0.777777777777777777777777777778,
];
#[allow(clippy::excessive_precision)] // the published digits
pub(super) const DOP853_A: [&[f64]; 15] = [
    &[5.26001519587677318785587544488e-2],
    &[
        1.97250569845378994544595329183e-2,
        5.91751709536136983633785987549e-2,
    ],
    &[
        2.95875854768068491816892993775e-2,
        0.0,
        8.87627564304205475450678981324e-2,
    ],
    &[
        2.41365134159266685502369798665e-1,
        0.0,
        -8.84549479328286085344864962717e-1,
        9.24834003261792003115737966543e-1,
    ],
    &[
        3.7037037037037037037037037037e-2,
        0.0,
        0.0,
        1.70828608729473871279604482173e-1,
        1.25467687566822425016691814123e-1,
    ],
    &[
        3.7109375e-2,
        0.0,
        0.0,
        1.70252211019544039314978060272e-1,
        6.02165389804559606850219397283e-2,
        -1.7578125e-2,
    ],
    &[
        3.70920001185047927108779319836e-2,
        0.0,
        0.0,
        1.70383925712239993810214054705e-1,
        1.07262030446373284651809199168e-1,
        -1.53194377486244017527936158236e-2,
        8.27378916381402288758473766002e-3,
    ],
    &[
        6.24110958716075717114429577812e-1,
        0.0,
        0.0,
        -3.36089262944694129406857109825,
        -8.68219346841726006818189891453e-1,
        2.75920996994467083049415600797e1,
        2.01540675504778934086186788979e1,
        -4.34898841810699588477366255144e1,
    ],
    &[
        4.77662536438264365890433908527e-1,
        0.0,
        0.0,
        -2.48811461997166764192642586468,
        -5.90290826836842996371446475743e-1,
        2.12300514481811942347288949897e1,
        1.52792336328824235832596922938e1,
        -3.32882109689848629194453265587e1,
        -2.03312017085086261358222928593e-2,
    ],
    &[
        -9.3714243008598732571704021658e-1,
        0.0,
        0.0,
        5.18637242884406370830023853209,
        1.09143734899672957818500254654,
        -8.14978701074692612513997267357,
        -1.85200656599969598641566180701e1,
        2.27394870993505042818970056734e1,
        2.49360555267965238987089396762,
        -3.0467644718982195003823669022,
    ],
    &[
        2.27331014751653820792359768449,
        0.0,
        0.0,
        -1.05344954667372501984066689879e1,
        -2.00087205822486249909675718444,
        -1.79589318631187989172765950534e1,
        2.79488845294199600508499808837e1,
        -2.85899827713502369474065508674,
        -8.87285693353062954433549289258,
        1.23605671757943030647266201528e1,
        6.43392746015763530355970484046e-1,
    ],
    // 8th-order weights b (stage 13 is f at the new point).
    &[
        5.42937341165687622380535766363e-2,
        0.0,
        0.0,
        0.0,
        0.0,
        4.45031289275240888144113950566,
        1.89151789931450038304281599044,
        -5.8012039600105847814672114227,
        3.1116436695781989440891606237e-1,
        -1.52160949662516078556178806805e-1,
        2.01365400804030348374776537501e-1,
        4.47106157277725905176885569043e-2,
    ],
    &[
        5.61675022830479523392909219681e-2,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        2.53500210216624811088794765333e-1,
        -2.46239037470802489917441475441e-1,
        -1.24191423263816360469010140626e-1,
        1.5329179827876569731206322685e-1,
        8.20105229563468988491666602057e-3,
        7.56789766054569976138603589584e-3,
        -8.298e-3,
    ],
    &[
        3.18346481635021405060768473261e-2,
        0.0,
        0.0,
        0.0,
        0.0,
        2.83009096723667755288322961402e-2,
        5.35419883074385676223797384372e-2,
        -5.49237485713909884646569340306e-2,
        0.0,
        0.0,
        -1.08347328697249322858509316994e-4,
        3.82571090835658412954920192323e-4,
        -3.40465008687404560802977114492e-4,
        1.41312443674632500278074618366e-1,
    ],
    &[
        -4.28896301583791923408573538692e-1,
        0.0,
        0.0,
        0.0,
        0.0,
        -4.69762141536116384314449447206,
        7.68342119606259904184240953878,
        4.06898981839711007970213554331,
        3.56727187455281109270669543021e-1,
        0.0,
        0.0,
        0.0,
        -1.39902416515901462129418009734e-3,
        2.9475147891527723389556272149,
        -9.15095847217987001081870187138,
    ],
];
/// 5th-order error weights over stages 1–12.
#[allow(clippy::excessive_precision)] // the published digits
const DOP853_E5: [f64; 12] = [
    0.1312004499419488073250102996e-1,
    0.0,
    0.0,
    0.0,
    0.0,
    -0.1225156446376204440720569753e1,
    -0.4957589496572501915214079952,
    0.1664377182454986536961530415e1,
    -0.3503288487499736816886487290,
    0.3341791187130174790297318841,
    0.8192320648511571246570742613e-1,
    -0.2235530786388629525884427845e-1,
];
/// 3rd-order error weights are `b − bhh` with these `bhh` (stages 1, 9, 12).
#[allow(clippy::excessive_precision)] // the published digits
const DOP853_BHH: [f64; 3] = [
    0.244094488188976377952755905512,
    0.733846688281611857341361741547,
    0.220588235294117647058823529412e-1,
];
/// Rows 4–7 of the 7th-order continuous extension over stages 1–16.
#[allow(clippy::excessive_precision)] // the published digits
pub(super) const DOP853_D: [[f64; 16]; 4] = [
    [
        -0.84289382761090128651353491142e1,
        0.0,
        0.0,
        0.0,
        0.0,
        0.56671495351937776962531783590,
        -0.30689499459498916912797304727e1,
        0.23846676565120698287728149680e1,
        0.21170345824450282767155149946e1,
        -0.87139158377797299206789907490,
        0.22404374302607882758541771650e1,
        0.63157877876946881815570249290,
        -0.88990336451333310820698117400e-1,
        0.18148505520854727256656404962e2,
        -0.91946323924783554000451984436e1,
        -0.44360363875948939664310572000e1,
    ],
    [
        0.10427508642579134603413151009e2,
        0.0,
        0.0,
        0.0,
        0.0,
        0.24228349177525818288430175319e3,
        0.16520045171727028198505394887e3,
        -0.37454675472269020279518312152e3,
        -0.22113666853125306036270938578e2,
        0.77334326684722638389603898808e1,
        -0.30674084731089398182061213626e2,
        -0.93321305264302278729567221706e1,
        0.15697238121770843886131091075e2,
        -0.31139403219565177677282850411e2,
        -0.93529243588444783865713862664e1,
        0.35816841486394083752465898540e2,
    ],
    [
        0.19985053242002433820987653617e2,
        0.0,
        0.0,
        0.0,
        0.0,
        -0.38703730874935176555105901742e3,
        -0.18917813819516756882830838328e3,
        0.52780815920542364900561016686e3,
        -0.11573902539959630126141871134e2,
        0.68812326946963000169666922661e1,
        -0.10006050966910838403183860980e1,
        0.77771377980534432092869265740,
        -0.27782057523535084065932004339e1,
        -0.60196695231264120758267380846e2,
        0.84320405506677161018159903784e2,
        0.11992291136182789328035130030e2,
    ],
    [
        -0.25693933462703749003312586129e2,
        0.0,
        0.0,
        0.0,
        0.0,
        -0.15418974869023643374053993627e3,
        -0.23152937917604549567536039109e3,
        0.35763911791061412378285349910e3,
        0.93405324183624310003907691704e2,
        -0.37458323136451633156875139351e2,
        0.10409964950896230045147246184e3,
        0.29840293426660503123344363579e2,
        -0.43533456590011143754432175058e2,
        0.96324553959188282948394950600e2,
        -0.39177261675615439165231486172e2,
        -0.14972683625798562581422125276e3,
    ],
];

/// How a stage sum `s_i = a₀ k₁ᵢ + Σ_j a_j k_jᵢ` is finished.
#[derive(Clone, Copy)]
enum Sum {
    /// `y_i + h·s_i`: a stage input or the new state.
    Advance(f64),
    /// `s_i·h`: an error estimate or a dense-output row.
    Scaled(f64),
}

/// `out = fin(Σ_j a_j·k_j)` over the first stage `k1` and the stages `ks`
/// (`a[0]` weights `k1`, `a[j]` weights `ks[j − 1]`, zero weights skipped):
/// one vectorised pass per weight, the finishing `y + h·s` or `s·h` fused
/// into the last one (the same operations in the same order as a separate
/// pass, so bit-identical, with one pass over `out` fewer).
fn stage_sum(out: &mut [f64], y: &[f64], k1: &[f64], ks: &[Vec<f64>], a: &[f64], fin: Sum) {
    let n = out.len();
    let (k1, y) = (&k1[..n], &y[..n]);
    let last = a[1..].iter().zip(ks).rposition(|(aj, _)| *aj != 0.0);
    let finish = |o: &mut f64, s: f64, yi: f64| {
        *o = match fin {
            Sum::Advance(h) => yi + h * s,
            Sum::Scaled(h) => s * h,
        }
    };
    let a0 = a[0];
    match last {
        None => {
            for ((o, k), yi) in out.iter_mut().zip(k1).zip(y) {
                finish(o, a0 * k, *yi);
            }
        }
        Some(last) => {
            for (o, k) in out.iter_mut().zip(k1) {
                *o = a0 * k;
            }
            for (aj, kj) in a[1..last + 1].iter().zip(ks) {
                if *aj != 0.0 {
                    for (o, k) in out.iter_mut().zip(&kj[..n]) {
                        *o += aj * k;
                    }
                }
            }
            let (aj, kj) = (a[last + 1], &ks[last][..n]);
            for ((o, k), yi) in out.iter_mut().zip(kj).zip(y) {
                let s = *o + aj * k;
                finish(o, s, *yi);
            }
        }
    }
}

/// `out = h·Σ_j a_j·k_j`.
pub(super) fn combine_h(out: &mut [f64], h: f64, k1: &[f64], ks: &[Vec<f64>], a: &[f64]) {
    // `y` is not read for Sum::Scaled (k1 stands in for it).
    stage_sum(out, k1, k1, ks, a, Sum::Scaled(h));
}

/// `out = y + h·(a₀ k₁ + Σ a_j k_j)`: a stage input or the new state.
fn advance(out: &mut [f64], y: &[f64], h: f64, k1: &[f64], ks: &[Vec<f64>], a: &[f64]) {
    stage_sum(out, y, k1, ks, a, Sum::Advance(h));
}

/// Evaluates the explicit stages `2..=a.len() + 1` of a tableau into `ks`:
/// stage `s` at `t + c[s−1]·h`, from `y + h·Σ a·k`.
#[allow(clippy::too_many_arguments)]
pub(super) fn run_stages<S: OdeSystem>(
    sys: &mut S,
    t: f64,
    y: &[f64],
    h: f64,
    c: &[f64],
    a: &[&[f64]],
    first: usize,
    w: &mut Work,
    stats: &mut IntegratorStats,
) {
    let n = y.len();
    for (i, row) in a.iter().enumerate().skip(first) {
        let (done, rest) = w.ks.split_at_mut(i);
        let yt = &mut w.ytmp[..n];
        advance(yt, y, h, &w.k[0], done, row);
        sys.rhs(t + c[i + 1] * h, yt, &mut rest[0]);
        stats.rhs_evaluations += 1;
    }
}

/// One trial step of the selected method: fills `w.ynew` and `w.err` and
/// returns the error norm.
pub(super) fn rk_step<S: OdeSystem>(
    sys: &mut S,
    t: f64,
    y: &[f64],
    h: f64,
    opts: &Options,
    w: &mut Work,
    stats: &mut IntegratorStats,
) -> StepError {
    match opts.method {
        Method::Rkf45 => rkf45_step(sys, t, y, h, opts, w, stats),
        Method::Dopri5 => dopri5_step(sys, t, y, h, opts, w, stats),
        Method::Dop853 => dop853_step(sys, t, y, h, opts, w, stats),
    }
}

pub(super) fn ensure_k1<S: OdeSystem>(
    sys: &mut S,
    t: f64,
    y: &[f64],
    w: &mut Work,
    stats: &mut IntegratorStats,
) {
    if !w.k1_valid {
        sys.rhs(t, y, &mut w.k[0]);
        stats.rhs_evaluations += 1;
        w.k1_valid = true;
    }
}

/// One Dormand–Prince step; stage 7 (`w.ks[5]`) is `f(t + h, ynew)`.
fn dopri5_step<S: OdeSystem>(
    sys: &mut S,
    t: f64,
    y: &[f64],
    h: f64,
    opts: &Options,
    w: &mut Work,
    stats: &mut IntegratorStats,
) -> StepError {
    let n = y.len();
    ensure_k1(sys, t, y, w, stats);
    // Stages 2–7; the last one is taken at ynew = y + h·Σ b·k.
    run_stages(sys, t, y, h, &DP5_C, &DP5_A[..5], 0, w, stats);
    {
        let ynew = &mut w.ynew[..n];
        advance(ynew, y, h, &w.k[0], &w.ks, DP5_A[5]);
        sys.rhs(t + h, ynew, &mut w.ks[5]);
        stats.rhs_evaluations += 1;
    }
    combine_h(&mut w.err[..n], h, &w.k[0], &w.ks, &DP5_E);
    scaled_error(y, &w.ynew[..n], &w.err[..n], opts)
}

/// One DOP853 step (stages 1–12; `f(t + h, ynew)` is left to the caller).
fn dop853_step<S: OdeSystem>(
    sys: &mut S,
    t: f64,
    y: &[f64],
    h: f64,
    opts: &Options,
    w: &mut Work,
    stats: &mut IntegratorStats,
) -> StepError {
    let n = y.len();
    ensure_k1(sys, t, y, w, stats);
    run_stages(sys, t, y, h, &DOP853_C, &DOP853_A[..11], 0, w, stats);
    let b = DOP853_A[11];
    let ynew = &mut w.ynew[..n];
    advance(ynew, y, h, &w.k[0], &w.ks, b);
    combine_h(&mut w.err[..n], h, &w.k[0], &w.ks, &DOP853_E5);
    // b − bhh: the 3rd-order estimate.
    let mut e3 = [0.0; 12];
    e3.copy_from_slice(b);
    e3[0] -= DOP853_BHH[0];
    e3[8] -= DOP853_BHH[1];
    e3[11] -= DOP853_BHH[2];
    combine_h(&mut w.err3[..n], h, &w.k[0], &w.ks, &e3);
    // Hairer's combination: err = e5² / sqrt(e5² + 0.01·e3²) in the norm,
    // with the round-off floor h·ν_i in each component's scale.
    let ynew = &w.ynew[..n];
    let (e5, e3) = (&w.err[..n], &w.err3[..n]);
    let floor = &w.roundoff.floor[..n];
    // Lane-wise maxima and sums (4 lanes: the divisions vectorise).
    let (mut max5, mut max3, mut sum5, mut sum3) =
        ([0.0f64; 4], [0.0f64; 4], [0.0f64; 4], [0.0f64; 4]);
    let mut i = 0;
    while i < n {
        let m = 4.min(n - i);
        for l in 0..m {
            let j = i + l;
            let sc = opts.atol + opts.rtol * y[j].abs().max(ynew[j].abs()) + h * floor[j];
            let (r5, r3) = (e5[j].abs() / sc, e3[j].abs() / sc);
            max5[l] = max5[l].max(r5);
            max3[l] = max3[l].max(r3);
            sum5[l] += r5 * r5;
            sum3[l] += r3 * r3;
        }
        i += m;
    }
    let fold_max = |v: [f64; 4]| v[0].max(v[1]).max(v[2].max(v[3]));
    let (max5, max3) = (fold_max(max5), fold_max(max3));
    let (sum5, sum3) = (
        (sum5[0] + sum5[1]) + (sum5[2] + sum5[3]),
        (sum3[0] + sum3[1]) + (sum3[2] + sum3[3]),
    );
    if !(sum5 + sum3).is_finite() {
        let i = (0..n)
            .find(|&i| !(e5[i].is_finite() && e3[i].is_finite() && ynew[i].is_finite()))
            .unwrap_or(0);
        return StepError::NonFinite(i);
    }
    let (n5, n3) = match opts.norm {
        ErrorNorm::Max => (max5, max3),
        ErrorNorm::Rms if n > 0 => ((sum5 / n as f64).sqrt(), (sum3 / n as f64).sqrt()),
        ErrorNorm::Rms => (0.0, 0.0),
    };
    let den = n5 * n5 + 0.01 * n3 * n3;
    StepError::Finite(if den > 0.0 { n5 * n5 / den.sqrt() } else { 0.0 })
}

/// Measures DOP853's round-off floor `ν` ([`Roundoff`]) at `(t, y)`, where
/// `w.k[0] = f(t, y)` must be valid: `f` at `y` with every component moved
/// by one relative machine epsilon (`±ε·|y_j|`, pseudo-random signs) differs
/// from `f(t, y)` by about 5× what the rounding of a stage input (uniform
/// within half an ulp) does. The mean square over the probes of this and the
/// previous measurement (so a component whose couplings cancel for some sign
/// pattern is not left at 0) gives `δk_i`; `ν_i = ‖E5‖₂·δk_i`.
pub(super) fn measure_roundoff<S: OdeSystem>(
    sys: &mut S,
    t: f64,
    y: &[f64],
    w: &mut Work,
    stats: &mut IntegratorStats,
) {
    let n = y.len();
    let ro = &mut w.roundoff;
    if ro.floor.len() != n {
        return;
    }
    let first = ro.probes == 0;
    let mut sq = vec![0.0; n];
    for _ in 0..ROUNDOFF_PROBES {
        ro.probes += 1;
        for (j, (p, v)) in ro.probe_y.iter_mut().zip(y).enumerate() {
            // Fibonacci hashing of (component, probe): the top bit is the sign.
            let key = (j as u64) ^ ro.probes.wrapping_mul(0xD1B5_4A32_D192_ED03);
            let up = key.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 63 == 0;
            let d = f64::EPSILON * v.abs();
            *p = if up { v + d } else { v - d };
        }
        sys.rhs(t, &ro.probe_y, &mut ro.probe_f);
        stats.rhs_evaluations += 1;
        for ((s, f), k) in sq.iter_mut().zip(&ro.probe_f).zip(&w.k[0]) {
            let d = f - k;
            if d.is_finite() {
                *s += d * d;
            }
        }
    }
    let e5_norm = DOP853_E5.iter().map(|e| e * e).sum::<f64>().sqrt();
    for ((fl, prev), s) in ro.floor.iter_mut().zip(ro.prev_sq.iter_mut()).zip(&sq) {
        let cur = s / ROUNDOFF_PROBES as f64;
        let mean = if first { cur } else { 0.5 * (cur + *prev) };
        *prev = cur;
        *fl = e5_norm * mean.sqrt();
    }
}

/// Scaled norm of the error estimate `err` of a step `y → ynew`
/// (`sc_i = atol + rtol·max(|y_i|, |ynew_i|)`).
pub(super) fn scaled_error(y: &[f64], ynew: &[f64], err: &[f64], opts: &Options) -> StepError {
    let n = y.len();
    let (y, ynew, err) = (&y[..n], &ynew[..n], &err[..n]);
    let (atol, rtol) = (opts.atol, opts.rtol);
    // Four independent lanes, so the divisions and maxima vectorise (the
    // serial `max`/`sum` chains did not: one scalar division per component
    // was 16 % of a falling-5kg run). The maximum is the same value in any
    // order; the sum (only the RMS norm uses it) differs at rounding level.
    const L: usize = 4;
    let (mut mx, mut sm) = ([0.0f64; L], [0.0f64; L]);
    let mut chunks = y
        .chunks_exact(L)
        .zip(ynew.chunks_exact(L))
        .zip(err.chunks_exact(L));
    for ((yc, nc), ec) in &mut chunks {
        for l in 0..L {
            let sc = atol + rtol * yc[l].abs().max(nc[l].abs());
            let r = ec[l].abs() / sc;
            mx[l] = mx[l].max(r);
            sm[l] += r * r;
        }
    }
    let tail = n - n % L;
    for (l, i) in (tail..n).enumerate() {
        let sc = atol + rtol * y[i].abs().max(ynew[i].abs());
        let r = err[i].abs() / sc;
        mx[l] = mx[l].max(r);
        sm[l] += r * r;
    }
    let max = mx[0].max(mx[1]).max(mx[2].max(mx[3]));
    let sum = (sm[0] + sm[1]) + (sm[2] + sm[3]);
    // A NaN anywhere makes `sum` NaN (`max` would skip it).
    if !sum.is_finite() {
        let i = (0..n)
            .find(|&i| {
                !(err[i].abs() / (opts.atol + opts.rtol * y[i].abs())).is_finite()
                    || !ynew[i].is_finite()
            })
            .unwrap_or(0);
        return StepError::NonFinite(i);
    }
    match opts.norm {
        ErrorNorm::Max => StepError::Finite(max),
        ErrorNorm::Rms => StepError::Finite(if n == 0 { 0.0 } else { (sum / n as f64).sqrt() }),
    }
}

/// Outcome of one trial step's error estimate.
pub(super) enum StepError {
    Finite(f64),
    /// First non-finite component index.
    NonFinite(usize),
}

/// One RKF45 step of size `h` from `(t, y)`: fills `w.ynew` and `w.err` and
/// returns the error norm.
fn rkf45_step<S: OdeSystem>(
    sys: &mut S,
    t: f64,
    y: &[f64],
    h: f64,
    opts: &Options,
    w: &mut Work,
    stats: &mut IntegratorStats,
) -> StepError {
    let n = y.len();
    if !w.k1_valid {
        sys.rhs(t, y, &mut w.k[0]);
        stats.rhs_evaluations += 1;
        w.k1_valid = true;
    }
    let [k1, k2, k3, k4, k5, k6] = &mut w.k;
    // Stage sums as zipped iterators over equal-length slices: no bounds
    // checks, so the loops vectorise (this is most of a step's own work).
    let yt = &mut w.ytmp[..n];
    for (o, (yi, a)) in yt.iter_mut().zip(y.iter().zip(k1.iter())) {
        *o = yi + h * A21 * a;
    }
    sys.rhs(t + C2 * h, yt, k2);
    for (o, (yi, (a, b))) in yt.iter_mut().zip(y.iter().zip(k1.iter().zip(k2.iter()))) {
        *o = yi + h * (A31 * a + A32 * b);
    }
    sys.rhs(t + C3 * h, yt, k3);
    for (o, (yi, (a, (b, c)))) in yt
        .iter_mut()
        .zip(y.iter().zip(k1.iter().zip(k2.iter().zip(k3.iter()))))
    {
        *o = yi + h * (A41 * a + A42 * b + A43 * c);
    }
    sys.rhs(t + C4 * h, yt, k4);
    for (o, (yi, (a, (b, (c, d))))) in yt.iter_mut().zip(
        y.iter()
            .zip(k1.iter().zip(k2.iter().zip(k3.iter().zip(k4.iter())))),
    ) {
        *o = yi + h * (A51 * a + A52 * b + A53 * c + A54 * d);
    }
    sys.rhs(t + C5 * h, yt, k5);
    for (o, (yi, (a, (b, (c, (d, e)))))) in yt.iter_mut().zip(
        y.iter().zip(
            k1.iter()
                .zip(k2.iter().zip(k3.iter().zip(k4.iter().zip(k5.iter())))),
        ),
    ) {
        *o = yi + h * (A61 * a + A62 * b + A63 * c + A64 * d + A65 * e);
    }
    sys.rhs(t + C6 * h, yt, k6);
    stats.rhs_evaluations += 5;

    // New state and error estimate first (vectorised), then the scaled norm.
    let (ynew, err) = (&mut w.ynew[..n], &mut w.err[..n]);
    let (k1, k3, k4, k5, k6) = (&k1[..n], &k3[..n], &k4[..n], &k5[..n], &k6[..n]);
    for i in 0..n {
        let d4 = B4[0] * k1[i] + B4[2] * k3[i] + B4[3] * k4[i] + B4[4] * k5[i];
        let d5 = B5[0] * k1[i] + B5[2] * k3[i] + B5[3] * k4[i] + B5[4] * k5[i] + B5[5] * k6[i];
        let y4 = y[i] + h * d4;
        let y5 = y[i] + h * d5;
        err[i] = y5 - y4;
        ynew[i] = if opts.local_extrapolation { y5 } else { y4 };
    }
    scaled_error(y, ynew, err, opts)
}

/// Scaled norm used by the starting-step heuristic.
fn scaled_norm(v: &[f64], y: &[f64], opts: &Options) -> f64 {
    let mut max = 0.0f64;
    let mut sum = 0.0f64;
    for (vi, yi) in v.iter().zip(y) {
        let r = vi.abs() / (opts.atol + opts.rtol * yi.abs());
        max = max.max(r);
        sum += r * r;
    }
    match opts.norm {
        ErrorNorm::Max => max,
        ErrorNorm::Rms => {
            if v.is_empty() {
                0.0
            } else {
                (sum / v.len() as f64).sqrt()
            }
        }
    }
}

/// Hairer's starting step (HNW I, II.4), for the method's controller order.
/// Leaves `w.k[0] = f(t0, y0)` valid.
pub(super) fn initial_step<S: OdeSystem>(
    sys: &mut S,
    t0: f64,
    y0: &[f64],
    opts: &Options,
    w: &mut Work,
    stats: &mut IntegratorStats,
) -> f64 {
    sys.rhs(t0, y0, &mut w.k[0]);
    stats.rhs_evaluations += 1;
    w.k1_valid = true;
    let d0 = scaled_norm(y0, y0, opts);
    let d1 = scaled_norm(&w.k[0], y0, opts);
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    let h0 = h0.min(opts.max_step);
    for ((yt, y), f) in w.ytmp.iter_mut().zip(y0).zip(&w.k[0]) {
        *yt = y + h0 * f;
    }
    sys.rhs(t0 + h0, &w.ytmp, &mut w.k[1]);
    stats.rhs_evaluations += 1;
    for ((e, f1), f0) in w.err.iter_mut().zip(&w.k[1]).zip(&w.k[0]) {
        *e = (f1 - f0) / h0;
    }
    let d2 = scaled_norm(&w.err, y0, opts);
    let dm = d1.max(d2);
    let h1 = if dm <= 1e-15 || dm.is_nan() {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / dm).powf(1.0 / controller_order(opts.method))
    };
    let h = (100.0 * h0).min(h1);
    if h.is_finite() && h > 0.0 {
        h
    } else {
        1e-6
    }
}
