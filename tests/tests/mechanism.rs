//! The mechanism law (docs/deployment.md): a deployer with inertia `m₃`,
//! `m₃ u̇ = N_exit − F_c`, `F_c = F_n + K_L (s − s_p) + K_V (u − ṡ_p)`.
//! A winch lowering a load in uniform gravity on a light stiff line,
//! against the closed forms of a rigid line: the load and the mechanism
//! move together, `(M + m₃) s̈ = M g − F_c`.

use std::path::Path;

use tros_runtime::simulate::{run, RunOptions};
use tros_runtime::{Outcome, RunRecord};
use tros_spec::System;

const SPEC: &str = "specs/mechanism-winch.toml";
const G: f64 = 9.81;

fn system(law: &str, programme: &str, t_end: f64) -> System {
    system_with(law, programme, t_end, 1.0)
}

/// [`system`] with `element_length` = `l` (the brake-only and nominal
/// tension tests take 2 m: half the steps of the stiff 1 m line, whose
/// axial mode sets them).
fn system_with(law: &str, programme: &str, t_end: f64, l: f64) -> System {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(SPEC))
        .unwrap()
        .replace("element_length = 1.0", &format!("element_length = {l:?}"))
        .replace("nominal_force = 600.0", law)
        .replace(
            "programme = [{ rate = 0.0, until = 4.0 }]",
            &format!("programme = {programme}"),
        )
        .replace("t_end = 4.0", &format!("t_end = {t_end:?}"));
    tros_spec::parse(&text, SPEC).unwrap()
}

fn run_it(system: &System) -> RunRecord {
    let model = tros::interpreted::InterpretedModel::new(system);
    let rec = run(system, &model, &RunOptions::default()).unwrap();
    assert_eq!(rec.outcome, Outcome::Completed, "{:?}", rec.outcome);
    rec
}

/// `(M, m₃, μ, l, EA)` of the test spec.
fn figures(system: &System) -> (f64, f64, f64, f64, f64) {
    let d = &system.deployers[0];
    let m3 = d.law.mechanism().unwrap().inertia;
    let load = system.points.iter().find(|p| p.name == "load").unwrap();
    // The far end's lumped mass includes half an element of line.
    let mu = d.node_mass / d.element_length;
    let big = load.mass - d.node_mass / 2.0;
    let ea = system.tethers[d.tether].ea;
    (big, m3, mu, d.element_length, ea)
}

#[test]
fn a_constant_control_force_lowers_the_load_with_the_mechanism_s_inertia() {
    let system = system(
        "nominal_force = 600.0",
        "[{ rate = 0.0, until = 4.0 }]",
        4.0,
    );
    let rec = run_it(&system);
    let (big, m3, mu, l, ea) = figures(&system);
    let fc = 600.0;
    let a = (big * G - fc) / (big + m3);
    let s0 = system.deployers[0].initial_length;
    let s_max = s0 + 0.5 * a * 16.0;
    // What the rigid light line leaves out, to first order in the line's
    // mass: the hanging line μs (at most μ(s + l) lumped) adds to both the
    // weight and the inertia, ∂a/∂(μs) = (g − a)/(M + m₃), so |Δs| ≤
    // μ (s_max + l)(g − a)/(M + m₃)·t²/2; and the static start, where the
    // line carries M g rather than the moving F_c + m₃ a, rings by the
    // stretch difference (M g − F_c − m₃ a) s/EA.
    let mass_bound = |t: f64| mu * (s_max + l) * (G - a) / (big + m3) * t * t / 2.0;
    let ring = (big * G - fc - m3 * a) * s_max / ea;
    let mut worst = 0.0f64;
    for s in &rec.samples {
        let x = s.deployment.unwrap();
        let closed = s0 + 0.5 * a * s.t * s.t;
        let err = (x.deployed_length - closed).abs();
        let bound = mass_bound(s.t) + ring;
        assert!(
            err <= bound,
            "t = {}: s off by {err:e} m, bound {bound:e}",
            s.t
        );
        worst = worst.max(err / bound);
    }
    let last = rec.samples.last().unwrap().deployment.unwrap();
    let u_closed = a * 4.0;
    println!(
        "constant F_c: s(4) = {:.4} m (closed form {:.4}), u = {:.4} m/s ({u_closed:.4}); \
         error up to {worst:.2} of its bound; ledger drift {:.2e} of peak kinetic {:.3e} J; {} births, {} steps",
        last.deployed_length,
        s0 + 8.0 * a,
        last.rate,
        rec.audit.max_abs_drift / rec.audit.peak_kinetic,
        rec.audit.peak_kinetic,
        rec.deployment.as_ref().unwrap().births,
        rec.stats.accepted_steps,
    );
    // The rate obeys the same bound's derivative.
    assert!((last.rate - u_closed).abs() <= mu * (s_max + l) * (G - a) / (big + m3) * 4.0 + 1e-2);
    // The ledger E + ½ m₃ u² − W_dep − Σ events (W_dep = −∫F_c u dt and the
    // dashpot's loss): the integrator's error alone (rtol 1e-9).
    assert!(
        rec.audit.max_abs_drift < 1e-8 * rec.audit.peak_kinetic,
        "{:e}",
        rec.audit.max_abs_drift
    );
}

#[test]
fn the_feedback_tracks_a_constant_rate_with_the_closed_loop_s_error() {
    // s_p = s₀ + v t from a static start (u(0) = 0): e = s − s_p obeys
    // (M + m₃) ë + K_V ė + K_L e = M g − F_n, e(0) = 0, ė(0) = −v.
    let (fn_, kl, kv, v, t_end) = (900.0, 200.0, 400.0, 2.0, 20.0);
    let system = system(
        &format!("nominal_force = {fn_:?}\nposition_gain = {kl:?}\nrate_gain = {kv:?}"),
        &format!("[{{ rate = {v:?}, until = {t_end:?} }}]"),
        t_end,
    );
    let rec = run_it(&system);
    let (big, m3, mu, l, _) = figures(&system);
    let s0 = system.deployers[0].initial_length;
    let mt = big + m3;
    // The line hanging at t = 0 is in the constant forcing; what it gains,
    // μ g (s − s₀), is a slow ramp the loop follows quasi-statically.
    let force = (big + mu * s0) * G - fn_;
    let e_inf = force / kl;
    let disc = kv * kv - 4.0 * mt * kl;
    assert!(disc > 0.0, "the test's loop is overdamped");
    let (r1, r2) = (
        (-kv + disc.sqrt()) / (2.0 * mt),
        (-kv - disc.sqrt()) / (2.0 * mt),
    );
    let a = (-v + r2 * e_inf) / (r1 - r2);
    let b = -e_inf - a;
    let closed =
        |t: f64, s: f64| e_inf + a * (r1 * t).exp() + b * (r2 * t).exp() + mu * G * (s - s0) / kl;
    // The ramp's lag μ g v K_V/K_L² (and a transient of that size), the
    // lumped line's half element μ g l/K_L, the line's stretch (EA) a mm.
    let lag = mu * G * v * kv / (kl * kl);
    let tol = 2.0 * lag + mu * G * l / kl + 1e-3;
    let mut worst = 0.0f64;
    for s in &rec.samples {
        let x = s.deployment.unwrap();
        let e = x.deployed_length - (s0 + v * s.t);
        let err = (e - closed(s.t, x.deployed_length)).abs();
        assert!(
            err <= tol,
            "t = {}: e = {e} m, closed form {}, tol {tol:e}",
            s.t,
            closed(s.t, x.deployed_length)
        );
        worst = worst.max(err);
    }
    let last = rec.samples.last().unwrap().deployment.unwrap();
    let e_end = last.deployed_length - (s0 + v * t_end);
    let steady = ((big + mu * last.deployed_length) * G - fn_) / kl;
    println!(
        "tracking: e(t_end) = {e_end:.5} m, steady ((M + μs) g − F_n)/K_L = {steady:.5} m \
         (rigid (M g − F_n)/K_L = {:.5}); worst |e − closed form| {worst:.2e} m (tol {tol:.2e}); \
         u = {:.6} m/s; ledger drift {:.2e} of peak kinetic; {} births",
        (big * G - fn_) / kl,
        last.rate,
        rec.audit.max_abs_drift / rec.audit.peak_kinetic,
        rec.deployment.as_ref().unwrap().births,
    );
    assert!((e_end - steady).abs() <= tol, "{e_end} vs {steady}");
    // The ramp μ g (s − s₀)/K_L in e makes u run ahead of v by μ g v/K_L
    // (9.8e-4 m/s here); measured within 4e-5 of it, the births' ringing.
    let u_steady = v + mu * G * v / kl;
    assert!(
        (last.rate - u_steady).abs() < 1e-4,
        "u = {} vs {u_steady}",
        last.rate
    );
    assert!(
        rec.audit.max_abs_drift < 1e-8 * rec.audit.peak_kinetic,
        "{:e}",
        rec.audit.max_abs_drift
    );
}

/// Every sample's deployed length, rate and time.
fn track(rec: &RunRecord) -> Vec<(f64, f64, f64)> {
    rec.samples
        .iter()
        .map(|s| {
            let x = s.deployment.unwrap();
            (s.t, x.deployed_length, x.rate)
        })
        .collect()
}

#[test]
fn a_brake_only_mechanism_lets_the_load_fall_freely_where_its_feedback_would_push() {
    // F_c = K_V (u − v) from rest wants to push the tether out (F_c < 0)
    // until u reaches v; a brake cannot, so the load falls with the
    // mechanism's inertia unbraked, (M + m₃) u̇ = M g, and from u = v (F_c
    // = 0, located) the brake's (M + m₃) u̇ = M g − K_V (u − v) takes u
    // to v + M g/K_V.
    let (kv, v, t_end) = (400.0, 1.5, 3.0);
    let system = system_with(
        &format!("nominal_force = 0.0\nrate_gain = {kv:?}\nbrake_only = true"),
        &format!("[{{ rate = {v:?}, until = {t_end:?} }}]"),
        t_end,
        2.0,
    );
    let rec = run_it(&system);
    let (big, m3, mu, l, ea) = figures(&system);
    let s0 = system.deployers[0].initial_length;
    let mt = big + m3;
    let a0 = big * G / mt;
    let t1 = v / a0;
    let (du, tau) = (big * G / kv, mt / kv);
    let closed = |t: f64| {
        if t <= t1 {
            (s0 + 0.5 * a0 * t * t, a0 * t)
        } else {
            let x = (-(t - t1) / tau).exp();
            let s1 = s0 + 0.5 * a0 * t1 * t1;
            (
                s1 + (v + du) * (t - t1) - du * tau * (1.0 - x),
                v + du * (1.0 - x),
            )
        }
    };
    // What the rigid light line leaves out, as in the constant-force test:
    // the hanging line's weight and inertia, to first order in μ(s + l),
    // a fraction μ (s_max + l)/(M + m₃) of the load's acceleration and of
    // the distance fallen, and the static start's ringing stretch.
    let s_max = closed(t_end).0;
    let frac = mu * (s_max + l) / mt;
    let ring = big * G * s_max / ea;
    // The release from the static hold rings: the line, stretched for M g,
    // settles to the free fall's m₃ M g/(M + m₃) (what drives the
    // mechanism), and the mechanism swings on the line's stiffness EA/s₀,
    // u by ΔN/√(m₃ EA/s₀), damped by the exit dashpot at c/(2 m₃) or faster.
    let dn = big * G - m3 * big * G / mt;
    let u_ring = dn / (m3 * ea / s0).sqrt();
    let c = system.deployers[0].exit_damping;
    let ring_u = |t: f64| u_ring * (-c * t / (2.0 * m3)).exp();
    let (mut worst_s, mut worst_u) = (0.0f64, 0.0f64);
    for (t, s, u) in track(&rec) {
        let (sc, uc) = closed(t);
        let (es, eu) = ((s - sc).abs(), (u - uc).abs());
        // u: the line's share of the free fall, the braked speed's
        // (M + μ s) g/K_V (u∞ grows by μ (s + l) g/K_V), the release's
        // ring, and the births' ringing (4e-5 m/s in the tracking test).
        let bu = frac * uc + mu * (s_max + l) * G / kv + ring_u(t) + 1e-4;
        let bs = frac * (sc - s0) + mu * (s_max + l) * G / kv * (t - t1).max(0.0) + ring;
        assert!(es <= bs, "t = {t}: s = {s} vs {sc} (bound {bs:e})");
        // u from 2.5 of the ring's decay times on (the release swings the
        // light mechanism by as much as the free fall's first 0.1 s).
        if t >= 5.0 * m3 / c {
            assert!(eu <= bu, "t = {t}: u = {u} vs {uc} (bound {bu:e})");
            worst_u = worst_u.max(eu / bu);
        }
        worst_s = worst_s.max(es / bs);
    }
    // The clamp is active at first: the pushing law would have run away
    // from the free fall (u ahead of v, the load driven faster than g).
    let free = closed(t1).0;
    println!(
        "brake only: free fall to u = v at t1 = {t1:.4} s (s = {free:.4} m), then u -> {:.4} m/s; \
         worst errors {worst_s:.2} (s), {worst_u:.2} (u) of their bounds; ledger {:.2e} of peak \
         kinetic; {} steps",
        v + du,
        rec.audit.max_abs_drift / rec.audit.peak_kinetic,
        rec.stats.accepted_steps
    );
    // The ledger: W_dep is the work of the force applied, max(F_c, 0).
    assert!(
        rec.audit.max_abs_drift < 1e-8 * rec.audit.peak_kinetic,
        "{:e}",
        rec.audit.max_abs_drift
    );
}

#[test]
fn a_brake_only_mechanism_holds_the_load_where_it_comes_to_rest() {
    // F_c = K_L (s − s₀) alone: the load falls into the spring-like brake,
    // (M + m₃) ë + K_L e = M g from rest, e = e*(1 − cos ωt), e* = M g/K_L,
    // until u = e* ω sin ωt falls to 0 at ωt = π; there the brake's 2 M g
    // exceeds the pull M g and it holds the tether: s stays s₀ + 2 e*.
    let (kl, t_end) = (200.0, 3.5);
    let system = system_with(
        &format!("nominal_force = 0.0\nposition_gain = {kl:?}\nbrake_only = true"),
        &format!("[{{ rate = 0.0, until = {t_end:?} }}]"),
        t_end,
        2.0,
    );
    let rec = run_it(&system);
    let (big, m3, mu, l, ea) = figures(&system);
    let s0 = system.deployers[0].initial_length;
    let mt = big + m3;
    let (e_star, w) = (big * G / kl, (kl / mt).sqrt());
    let t_hold = std::f64::consts::PI / w;
    let closed = |t: f64| s0 + e_star * (1.0 - (w * t.min(t_hold)).cos());
    // The hanging line, to first order (a fraction μ (s + l)/(M + m₃) of the
    // fall, which also moves the stop), and the static start's stretch.
    let s_max = s0 + 2.0 * e_star;
    let frac = mu * (s_max + l) / mt;
    let bound = frac * 2.0 * e_star + big * G * s_max / ea + 1e-4;
    let mut held_at = None;
    for (t, s, u) in track(&rec) {
        let err = (s - closed(t)).abs();
        assert!(
            err <= bound,
            "t = {t}: s = {s} vs {} (bound {bound:e})",
            closed(t)
        );
        if u == 0.0 && t > 0.0 {
            held_at.get_or_insert((t, s));
        }
    }
    let (t_h, s_h) = held_at.expect("the brake holds");
    // Held: u exactly 0 and s fixed to the last bit from the first sample
    // after the stop.
    for (t, s, u) in track(&rec).into_iter().filter(|x| x.0 >= t_h) {
        assert_eq!(u, 0.0, "t = {t}");
        assert_eq!(s, s_h, "t = {t}");
    }
    // The stop is within a sample interval (0.05 s) of ωt = π.
    assert!(
        t_h >= t_hold - 1e-6 && t_h <= t_hold + 0.05 + 1e-3,
        "{t_h} vs {t_hold}"
    );
    println!(
        "brake holds: at s = {s_h:.5} m (closed form {:.5}, bound {bound:.1e}) from t <= {t_h} s \
         (ωt = π at {t_hold:.4} s); ledger {:.2e} of peak kinetic",
        s_max,
        rec.audit.max_abs_drift / rec.audit.peak_kinetic
    );
    assert!(
        rec.audit.max_abs_drift < 1e-8 * rec.audit.peak_kinetic,
        "{:e}",
        rec.audit.max_abs_drift
    );
}

/// The worst tracking error `|s − s_p|` of a run of the winch spec whose
/// programme is `programme` (as [`system`]), with control law `law`.
fn worst_error(law: &str, programme: &str, t_end: f64) -> (f64, RunRecord) {
    let system = system_with(law, programme, t_end, 2.0);
    let rec = run_it(&system);
    let p = &system.deployers[0].law.mechanism().unwrap().programme;
    let worst = track(&rec)
        .iter()
        .map(|&(t, s, _)| (s - p.length(t)).abs())
        .fold(0.0, f64::max);
    (worst, rec)
}

#[test]
fn the_nominal_tension_keeps_the_winch_on_an_accelerating_programme() {
    // A programme that accelerates and decelerates the load (a rest, then a
    // smooth table ending flat, so that ṡ_p is continuous): with F_n = N_p − m₃ s̈_p, N_p = (M + μ s_p)(g − s̈_p)
    // the tension that moves load and hanging line along it, the loop has
    // nothing left to correct but the model's departures from a rigid line
    // (stretch, lumping); a constant F_n = (M + μ s₀) g leaves the
    // closed loop's (M + m₃) s̈_p/K_L.
    let programme = "[{ table = [[0.0, 5.0], [1.0, 5.0], [3.0, 8.0], [5.0, 16.0], [7.0, 22.0], [8.0, 23.0], [9.0, 23.0]] }]";
    let gains = "position_gain = 200.0\nrate_gain = 400.0";
    let t_end = 9.0;
    let (nominal, rec) = worst_error(
        &format!("nominal_tension = {{ gravity = {G:?} }}\n{gains}"),
        programme,
        t_end,
    );
    let system = system_with("", programme, t_end, 2.0);
    let (big, m3, mu, l, ea) = figures(&system);
    let g0 = (big + mu * 5.0) * G;
    let (constant, _) = worst_error(
        &format!("nominal_force = {g0:?}\n{gains}"),
        programme,
        t_end,
    );
    // The nominal tension's residue: where s̈_p jumps (the table's points,
    // by up to 2 max|s̈_p|) F_n jumps with it while the line's tension
    // cannot, and the mechanism rings on the line's stiffness EA/s
    // against m₃ (50 rad/s, lightly damped by the exit dashpot): s
    // overshoots by up to twice ΔF_n s/EA, ΔF_n = (M + m₃) Δs̈_p; and the
    // lumped line (the newest node up to μ l off the hanging μ s) leaves
    // μ l (g + s̈_p)/K_L.
    let p = &system.deployers[0].law.mechanism().unwrap().programme;
    let a_max = (0..=800)
        .map(|k| {
            let t = k as f64 * 0.01;
            p.acceleration_in(p.piece_at(t), t).abs()
        })
        .fold(0.0, f64::max);
    let s_max = 23.0;
    let tol = 2.0 * (big + m3) * 2.0 * a_max * s_max / ea + mu * l * (G + a_max) / 200.0;
    println!(
        "nominal tension: worst |s − s_p| {nominal:.3e} m (tol {tol:.2e}); constant F_n: \
         {constant:.3e} m ({:.0}×); ledger {:.2e}",
        constant / nominal,
        rec.audit.max_abs_drift / rec.audit.peak_kinetic
    );
    assert!(nominal <= tol, "{nominal:e} > {tol:e}");
    // What the feed-forward removes is far above what it leaves.
    assert!(constant > 10.0 * tol, "{constant} vs {tol}");
    assert!(
        rec.audit.max_abs_drift < 1e-8 * rec.audit.peak_kinetic,
        "{:e}",
        rec.audit.max_abs_drift
    );
}

/// The largest tension of any element over a run's samples: value, time,
/// element; and that element's tensions at the samples before and after.
#[derive(Default)]
struct Largest {
    max: (f64, f64, usize),
    around: (f64, f64),
    last: Vec<f64>,
    next_pending: bool,
}

impl tros_runtime::simulate::RunSink for Largest {
    fn sample(&mut self, s: &tros_runtime::Sample) -> Result<(), String> {
        if self.next_pending {
            self.around.1 = s.elements[self.max.2].tension;
            self.next_pending = false;
        }
        self.last.resize(s.elements.len(), f64::NAN);
        for (e, x) in s.elements.iter().enumerate() {
            if x.tension > self.max.0 {
                self.max = (x.tension, s.t, e);
                self.around.0 = self.last[e];
                self.next_pending = true;
            }
            self.last[e] = x.tension;
        }
        Ok(())
    }
}

/// True peaks of a mechanism run (its `u` a state after `[q, v]`, the exit
/// and newest elements' tension rates with `l̇₁ = u`): the winch pays out at
/// 2 m/s, then its programme stops and the feedback brakes the load; the
/// largest tension, in the newest element while the load decelerates, is
/// located inside a step, above every sample and in agreement with a run
/// sampled 500 times as finely.
#[test]
fn a_mechanism_run_locates_its_peak_tension_inside_the_steps() {
    use tros_runtime::simulate::{integrator_options, run_to};
    let (fn_, kl, kv, t_stop, t_end) = (900.0, 200.0, 400.0, 3.0, 5.0);
    let system = system(
        &format!("nominal_force = {fn_:?}\nposition_gain = {kl:?}\nrate_gain = {kv:?}"),
        &format!("[{{ rate = 2.0, until = {t_stop:?} }}, {{ rate = 0.0, until = {t_end:?} }}]"),
        t_end,
    );
    let iopts = integrator_options(&system);
    let model = tros::interpreted::InterpretedModel::new(&system);
    let mut coarse = Largest::default();
    let rec = run_to(&system, &model, &RunOptions::default(), &iopts, &mut coarse).unwrap();
    assert_eq!(rec.outcome, Outcome::Completed, "{:?}", rec.outcome);
    let births = rec.deployment.as_ref().unwrap().births;
    assert!(births >= 5, "{births} births");
    let pt = rec
        .peaks
        .as_ref()
        .expect("mechanism runs locate their peaks")
        .max_tension
        .clone()
        .unwrap();
    // While braking, away from the run's ends and from the stop, in an
    // element whose rate has l̇₁ = u in it (the exit or the newest).
    assert!(pt.t > t_stop && pt.t < t_end - 0.1, "{pt:?}");
    let d = &system.deployers[0];
    let events = &rec.deployment.as_ref().unwrap().events;
    let n = d.initial_nodes + events.iter().filter(|e| e.birth && e.t <= pt.t).count();
    assert!(
        pt.element_index == d.exit_element || pt.element_index == d.first_element + n - 1,
        "{pt:?} with {n} nodes"
    );
    assert!(
        pt.value >= coarse.max.0,
        "{pt:?} below a sample {:?}",
        coarse.max
    );

    // The fine grid, 1e-4 s: its steps land on every output time, so its
    // samples are the integrator's own states.
    let mut fine_system = system.clone();
    fine_system.output.interval = 1e-4;
    let mut fine = Largest::default();
    let no_peaks = RunOptions {
        no_peaks: true,
        ..RunOptions::default()
    };
    run_to(&fine_system, &model, &no_peaks, &iopts, &mut fine).unwrap();
    let rel = (pt.value - fine.max.0) / pt.value;
    // The grid's own curvature at its largest sample, T̈ ≈ (T₋ − 2T + T₊)/Δ².
    let dt = fine_system.output.interval;
    let curvature = (fine.around.0 - 2.0 * fine.max.0 + fine.around.1) / (dt * dt);
    println!(
        "winch braked at {t_stop} s: located {:.9} N at {:.6} s in {}; fine grid {:.9} N at {:.6} s; \
         0.05 s grid {:.9} N at {:.6} s; located − fine {rel:.3e} of it; T̈ {curvature:.3e} N/s²; \
         {births} births",
        pt.value, pt.t, pt.element, fine.max.0, fine.max.1, coarse.max.0, coarse.max.1,
    );
    // Below the fine grid's largest sample only by the two runs'
    // integration errors (rtol 1e-9 per step, different steps: 1e-8 is ten
    // of it); above it by at most the grid's miss ½|T̈|(Δ/2)², with T̈ the
    // grid's own (the light nodes ring at √(EA/(l m)) ~ 10⁴ rad/s on the
    // load's swing), a quarter more for its change over ±Δ.
    let miss = 1.25 * 0.5 * curvature.abs() * (0.5 * dt).powi(2);
    assert!(curvature < 0.0, "not a maximum of the grid: {curvature:e}");
    assert!(
        rel > -1e-8 && pt.value - fine.max.0 <= miss + 1e-8 * pt.value,
        "{rel:e}, the grid's miss up to {miss:e} N"
    );
    assert!(
        (pt.t - fine.max.1).abs() <= 0.5e-4 + 1e-9,
        "{} vs {}",
        pt.t,
        fine.max.1
    );
    assert_eq!(pt.element_index, fine.max.2);
}
