//! Deployment (docs/deployment.md): a tether paid out and reeled in at an
//! anchor, nodes born and captured during the run. Checked against what
//! must hold exactly (angular momentum about the hub in free space, the
//! deployed length, the node count, the energy ledger) and against the
//! closed form of a light tether paid out from a spinning hub.

use std::path::Path;

use tros_codegen::Interpreter;
use tros_runtime::simulate::{run, RunOptions};
use tros_runtime::{ElementState, Model, Outcome, RunRecord, Sample};
use tros_spec::{DeployerLaw, System};

mod common;

/// The kernels of the test spec, compiled into this test by the macro.
mod free_space {
    tros_macro::model!("specs/free-space-payout.toml");
}

const SPEC: &str = "specs/free-space-payout.toml";

fn spec_text() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(SPEC)).unwrap()
}

/// The test spec with its programme (and `t_end`) replaced: the kernels do
/// not depend on the programme, only on the tether.
fn system_with(programme: &str, t_end: f64) -> System {
    let text = spec_text()
        .replace(
            "programme = [{ rate = 1.0, until = 120.0 }]",
            &format!("programme = {programme}"),
        )
        .replace("t_end = 120.0", &format!("t_end = {t_end:?}"));
    let mut system = tros_spec::parse(&text, SPEC).unwrap();
    // The run checks that kernels and spec match; these differ only in
    // what the kernels do not contain.
    system.spec_hash = free_space::Kernels.spec_hash().to_string();
    system
}

/// Angular momentum about the hub (the origin) of the points that exist.
fn angular_momentum(system: &System, s: &Sample) -> f64 {
    let n = s.deployment.unwrap().nodes;
    (0..system.points.len())
        .filter(|&p| system.point_exists(p, n))
        .map(|p| {
            let m = system.points[p].mass;
            let (x, v) = (&s.positions[2 * p..], &s.velocities[2 * p..]);
            m * (x[0] * v[1] - x[1] * v[0])
        })
        .sum()
}

fn run_it(system: &System) -> RunRecord {
    let rec = run(system, &free_space::Kernels, &RunOptions::default()).unwrap();
    assert_eq!(rec.outcome, Outcome::Completed, "{:?}", rec.outcome);
    rec
}

#[test]
fn paying_out_from_a_spinning_hub_conserves_what_it_must_and_follows_the_closed_form() {
    let system = system_with("[{ rate = 1.0, until = 120.0 }]", 120.0);
    let rec = run_it(&system);
    let d = &system.deployers[0];
    let report = rec.deployment.as_ref().unwrap();
    // s from 10.5 to 130.5 m: a birth at every whole metre from 11 to 130.
    assert_eq!((report.births, report.captures), (120, 0));
    assert_eq!(report.nodes, 130);

    let tip = system.points.iter().position(|p| p.name == "tip").unwrap();
    let m_tip = system.points[tip].mass;
    let h0 = angular_momentum(&system, &rec.samples[0]);
    let (mut worst_h, mut worst_s, mut worst_cf) = (0.0f64, 0.0f64, 0.0f64);
    for s in &rec.samples {
        let x = s.deployment.unwrap();
        let s_t = 10.5 + s.t;
        // l₁ is integrated with the motion (rtol 1e-10 on ~100 m).
        worst_s = worst_s.max((x.deployed_length - s_t).abs());
        // n = ⌊s/l⌋ but within an event's location of a whole metre.
        let frac = s_t - s_t.floor();
        if frac > 1e-6 && frac < 1.0 - 1e-6 {
            assert_eq!(x.nodes, s_t.floor() as usize, "t = {}", s.t);
        }
        // Every node is born at the hub with a radial velocity, and the
        // hub's reaction acts at the hub: about it, nothing but the
        // integrator's error changes the angular momentum.
        worst_h = worst_h.max((angular_momentum(&system, s) - h0).abs() / h0);
        // Massless tether: the tip keeps h = m r² φ̇. A straight tether
        // turning with the tip would hold a share μs/(3m) of h; this one
        // is born at rest tangentially at the hub and curves, and holds up
        // to 1.3·μs/m (measured, printed): the bound is 2μs/m (2.6e-3 at
        // the end).
        // A massless-tether model error, not the integrator's.
        let (p, v) = (&s.positions[2 * tip..], &s.velocities[2 * tip..]);
        let r2 = p[0] * p[0] + p[1] * p[1];
        let phi_dot = (p[0] * v[1] - p[1] * v[0]) / r2;
        let closed = h0 / (m_tip * r2);
        let share = 2.0 * d.node_mass / d.element_length * x.deployed_length / m_tip;
        let rel = (phi_dot / closed - 1.0).abs();
        assert!(
            rel <= share,
            "t = {}: φ̇ off by {rel:.2e}, bound {share:.2e}",
            s.t
        );
        worst_cf = worst_cf.max(rel / (share / 2.0));
    }
    println!(
        "120 births: |ΔH|/H {worst_h:.2e}, |s − s(t)| {worst_s:.2e} m, φ̇ vs closed form up to {worst_cf:.2}·μs/m; \
         ledger drift {:.2e} J of peak kinetic {:.3e} J; {} steps",
        rec.audit.max_abs_drift, rec.audit.peak_kinetic, rec.stats.accepted_steps
    );
    // Measured 2.7e-13: DOP853 at rtol 1e-10 over 2e5 steps.
    assert!(worst_h < 1e-12, "{worst_h:e}");
    assert!(worst_s < 1e-9, "{worst_s:e}");
    // The ledger: E − W_dep − Σ event energy. Measured 8e-11 of the peak
    // kinetic energy; the events' share is computed exactly, so only the
    // integration errs.
    assert!(
        rec.audit.max_abs_drift < 1e-9 * rec.audit.peak_kinetic,
        "{:e}",
        rec.audit.max_abs_drift
    );
}

#[test]
fn deploying_then_retrieving_returns_the_nodes_and_closes_the_ledger() {
    let system = system_with(
        "[{ rate = 1.0, until = 25.0 }, { rate = -1.0, until = 50.0 }]",
        50.0,
    );
    let rec = run_it(&system);
    let report = rec.deployment.as_ref().unwrap();
    assert_eq!(report.births, 25, "{report:?}");
    assert_eq!(report.captures, 25);
    assert_eq!(report.nodes, system.deployers[0].initial_nodes);
    // Each birth injects ½ m u² (the hub is at rest, no gravity) and, with
    // the exit element in tension, nothing elastic: both elements at E
    // carry N across it. A compressed exit cannot be matched (a node at E
    // cannot push): the newest element, stiffer by l/(l − l_s) just after
    // the birth, holds ½N² l l_s/(EA(l − l_s)) more. The events' energy is
    // exact, not integrated; it is the difference of two totals of ~5 J,
    // so it carries their rounding, ~1e-15 J.
    let d = &system.deployers[0];
    let (m, l, ls) = (d.node_mass, d.element_length, d.exit_softening);
    let ea = system.tethers[d.tether].ea;
    for e in report.events.iter().filter(|e| e.birth) {
        let n = e.tension.min(0.0);
        let expected = 0.5 * m + 0.5 * n * n * l * ls / (ea * (l - ls));
        assert!((e.energy - expected).abs() < 1e-14, "{e:?}: {expected}");
    }
    let last = rec.samples.last().unwrap().deployment.unwrap();
    assert!((last.deployed_length - 10.5).abs() < 1e-9, "{last:?}");
    assert!(
        rec.audit.max_abs_drift < 1e-9 * rec.audit.peak_kinetic,
        "ledger drift {:e} J of {:e}",
        rec.audit.max_abs_drift,
        rec.audit.peak_kinetic
    );
    // Captures take the node where it is, near the hub: the hub keeps
    // its momentum; the system's and the hub's together stay h.
    let h0 = angular_momentum(&system, &rec.samples[0]);
    let mut worst = 0.0f64;
    let n0 = system.deployers[0].initial_nodes as i64;
    for s in &rec.samples {
        // The events the sample's state has seen: those before it, and one
        // at its very time (an event can land on an output time) if the
        // node count says so.
        let before: Vec<_> = report.events.iter().filter(|e| e.t < s.t).collect();
        let count = |ev: &[&tros_runtime::deploy::DeployEvent]| {
            n0 + ev.iter().map(|e| if e.birth { 1 } else { -1 }).sum::<i64>()
        };
        let mut seen = before.clone();
        if count(&before) != s.deployment.unwrap().nodes as i64 {
            seen.extend(report.events.iter().filter(|e| e.t == s.t));
        }
        assert_eq!(
            count(&seen),
            s.deployment.unwrap().nodes as i64,
            "t = {}",
            s.t
        );
        let hub: f64 = seen.iter().map(|e| e.angular_momentum[2]).sum();
        worst = worst.max((angular_momentum(&system, s) + hub - h0).abs() / h0);
    }
    println!("25 births and 25 captures: |ΔH|/H with the hub's share {worst:.2e}");
    assert!(worst < 1e-12, "{worst:e}");
}

#[test]
fn a_retrieval_starting_on_a_node_captures_it_at_once() {
    // s₀ = 10 m = 10 l: l₁ starts at 0 and the first capture is due at
    // t = 0, where the event function shows no sign change; the step that
    // ends with l₁ < 0 does it.
    let text = spec_text()
        .replace("initial_length = 10.5", "initial_length = 10.0")
        .replace("position = [10.5, 0.0]", "position = [10.0, 0.0]")
        .replace("velocity = [1.0, 0.3]", "velocity = [-1.0, 0.3]")
        .replace(
            "programme = [{ rate = 1.0, until = 120.0 }]",
            "programme = [{ rate = -1.0, until = 5.5 }]",
        )
        .replace("t_end = 120.0", "t_end = 6.0");
    let mut system = tros_spec::parse(&text, SPEC).unwrap();
    system.spec_hash = free_space::Kernels.spec_hash().to_string();
    let rec = run_it(&system);
    let report = rec.deployment.as_ref().unwrap();
    // Captures at s = 10, 9, …, 5 m: six, the first at the first step.
    assert_eq!((report.births, report.captures), (0, 6), "{report:?}");
    assert!(report.events[0].t < 1e-2, "{:?}", report.events[0]);
    for s in &rec.samples {
        let x = s.deployment.unwrap();
        assert!(
            x.exit_rest_length >= -1e-12, // just past a root when a capture lands on an output time
            "t = {}: l₁ = {}",
            s.t,
            x.exit_rest_length
        );
        assert!(
            (x.deployed_length - (10.0 - s.t.min(5.5))).abs() < 1e-9,
            "t = {}",
            s.t
        );
    }
}

/// States of the deployed configuration with `n` nodes: the tip and the
/// nodes at scattered places, `l₁` and `W` anything.
fn state(system: &System, n: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let d = &system.deployers[0];
    let nv = d.first_dof + 2 * n;
    let mut x = seed;
    let mut rnd = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut q: Vec<f64> = (0..nv).map(|i| 3.0 * (i as f64) + rnd()).collect();
    q.push(0.6 * (rnd() + 0.5)); // l₁ ∈ [0, 0.6)
    q.push(rnd());
    let v: Vec<f64> = (0..nv).map(|_| rnd()).collect();
    (q, v)
}

#[test]
fn compiled_and_interpreted_deploying_kernels_agree_bit_for_bit() {
    let system = tros_spec::parse(&spec_text(), SPEC).unwrap();
    let interp = Interpreter::new(&system);
    let k = &free_space::Kernels;
    let cap = system.deployers[0].capacity;
    for (seed, n) in [0, 1, 2, 17, 40, cap].into_iter().enumerate() {
        let (q, v) = state(&system, n, seed as u64 + 1);
        let nv = v.len();
        let (mut fa, mut fb) = (vec![0.0; nv], vec![0.0; nv]);
        k.accelerations(&q, &v, &mut fa);
        interp.accelerations(&q, &v, &mut fb);
        assert_eq!(bits(&fa), bits(&fb), "accelerations, n = {n}");
        let e = k.energy(&q, &v);
        let ei = interp.energy(&q, &v);
        assert_eq!(
            bits(&[e.kinetic, e.elastic, e.gravity, e.external]),
            bits(&ei),
            "energy, n = {n}"
        );
        let mut states = vec![ElementState::default(); system.elements.len()];
        k.element_states(&q, &mut states);
        let si = interp.element_states(&q);
        for (i, (a, b)) in states.iter().zip(&si).enumerate() {
            if system.element_exists(i, n) {
                assert_eq!(
                    bits(&[a.tension, a.length, a.strain]),
                    bits(b),
                    "element {i}, n = {n}"
                );
            }
        }
        let x = k.exit_state(&q).unwrap();
        let (xi, ni) = interp.exit_state(&q).unwrap();
        assert_eq!(ni, n);
        assert_eq!(x.node, n);
        assert_eq!(
            bits(&[x.tension, x.length, x.strain, x.energy_rate]),
            bits(&xi),
            "exit state, n = {n}"
        );
        // The exit element's force is −∂U₁/∂x of its energy, and its
        // energy rate ∂U₁/∂l₁: central differences of the elastic energy.
        let h = 1e-6;
        let elastic = |q: &[f64]| k.energy(q, &v).elastic;
        let mut qp = q.clone();
        let mut qm = q.clone();
        let l1 = q.len() - 2;
        qp[l1] += h;
        qm[l1] -= h;
        let fd = (elastic(&qp) - elastic(&qm)) / (2.0 * h);
        assert!(
            (fd - x.energy_rate).abs() <= 1e-6 * (1.0 + x.energy_rate.abs()),
            "n = {n}: ∂U/∂l₁ {} vs difference {fd}",
            x.energy_rate
        );
    }
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

mod crane {
    tros_macro::model!("specs/crane-test.toml");
}

#[test]
fn a_crane_starts_from_static_equilibrium_and_follows_its_programme() {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/crane-test.toml"),
    )
    .unwrap();
    // The first 8 s: from rest, ramping up to 1.05 m/s, three births.
    let mut system = tros_spec::parse(&text, "specs/crane-test.toml").unwrap();
    system.solver.t_end = 8.0;
    let rec = run(&system, &crane::Kernels, &RunOptions::default()).unwrap();
    assert_eq!(rec.outcome, Outcome::Completed);
    let d = &system.deployers[0];
    let g = 9.81;
    // At rest the exit element carries everything below it: the load with
    // half a nominal element, and the five deployed nodes.
    let load = system.points.iter().find(|p| p.name == "load").unwrap();
    let weight = (load.mass + d.initial_nodes as f64 * d.node_mass) * g;
    let x0 = rec.samples[0].deployment.unwrap();
    assert!(
        (x0.exit_tension - weight).abs() < 1e-9 * weight,
        "exit tension {} vs weight {weight}",
        x0.exit_tension
    );
    let p = d.law.programme().expect("a kinematic crane");
    let report = rec.deployment.as_ref().unwrap();
    for s in &rec.samples {
        let x = s.deployment.unwrap();
        assert!(
            (x.deployed_length - p.length(s.t)).abs() < 1e-9,
            "t = {}",
            s.t
        );
        assert_eq!(x.rate, p.rate(s.t), "t = {}", s.t);
    }
    assert_eq!(report.births as usize, p.length(8.0).floor() as usize - 5);
    // Uniform gravity: a birth brings in the node's ½ m u² and its
    // potential m g y, born N l_s/EA below the sheave (y = 30 m) where the
    // softened exit element carries the rope's tension N; the elastic
    // energy is continuous (docs/deployment.md).
    let ea = system.tethers[d.tether].ea;
    for e in &report.events {
        let u = p.rate(e.t);
        let y = 30.0 - e.tension * d.exit_softening / ea;
        let expected = 0.5 * d.node_mass * u * u + d.node_mass * g * y;
        assert!(
            (e.energy - expected).abs() < 1e-9 * expected,
            "{e:?}: {expected}"
        );
    }
    println!(
        "crane: {} births in 8 s, ledger drift {:.2e} J of peak kinetic {:.3e} J",
        report.births, rec.audit.max_abs_drift, rec.audit.peak_kinetic
    );
    // rtol 1e-9 on a total of 1.2e5 J (mostly potential): measured 1.5e-7 J,
    // 5e-10 of the peak kinetic energy.
    assert!(
        rec.audit.max_abs_drift < 1e-8 * rec.audit.peak_kinetic,
        "{:e}",
        rec.audit.max_abs_drift
    );
}

/// `[output] interior_stride` on a deploying tether picks material nodes by
/// their index `k`: nodes.csv holds exactly the full run's rows of the
/// nodes `line[k]`, k a multiple of 4, that exist at each sample (and the
/// hub and tip), so the rows per sample grow as nodes are born.
#[test]
fn a_stride_on_a_deploying_tether_keeps_the_material_nodes_that_exist() {
    use tros_runtime::output::{write_run, OutputOptions};
    let mut system = system_with("[{ rate = 1.0, until = 120.0 }]", 8.0);
    let record = run_it(&system);
    let tmp = tempfile::tempdir().unwrap();
    let opts = OutputOptions {
        plots: false,
        shape_times: vec![],
        nodes: None,
    };
    write_run(&record, &tmp.path().join("full"), &opts).unwrap();
    system.output.nodes.interior_stride = 4;
    let coarse = OutputOptions {
        nodes: Some(system.output.nodes.points(&system)),
        ..opts
    };
    write_run(&record, &tmp.path().join("coarse"), &coarse).unwrap();
    let rows = |d: &str| -> Vec<String> {
        std::fs::read_to_string(tmp.path().join(d).join("nodes.csv"))
            .unwrap()
            .lines()
            .map(str::to_string)
            .collect()
    };
    let kept = |row: &String| {
        let name = row.split(',').nth(1).unwrap();
        match name.strip_prefix("line[").and_then(|k| k.strip_suffix(']')) {
            Some(k) => k.parse::<usize>().unwrap().is_multiple_of(4),
            None => true, // the header, hub and tip
        }
    };
    let full: Vec<String> = rows("full").into_iter().filter(kept).collect();
    assert_eq!(rows("coarse"), full);
    // 10 nodes at the start, 18 at the end: line[4], [8] then [12], [16]
    let at = |t: &str| {
        full.iter()
            .filter(|r| r.split(',').next() == Some(t))
            .count()
    };
    assert_eq!((at("0"), at("8")), (4, 6));
}

/// Keeps the samples and the first checkpoint a run hands it.
#[derive(Default)]
struct Keep {
    samples: Vec<Sample>,
    first: Option<tros_runtime::simulate::DriverState>,
}

impl tros_runtime::simulate::RunSink for Keep {
    fn sample(&mut self, s: &Sample) -> Result<(), String> {
        self.samples.push(s.clone());
        Ok(())
    }
    fn checkpoint(&mut self, d: &tros_runtime::simulate::DriverState) -> Result<(), String> {
        self.first.get_or_insert_with(|| d.clone());
        Ok(())
    }
}

#[test]
fn a_deploying_run_resumed_from_a_checkpoint_continues_bit_for_bit() {
    use tros_runtime::simulate::{integrator_options, resume_to, run_to};
    let system = system_with("[{ rate = 1.0, until = 25.0 }]", 25.0);
    let opts = RunOptions {
        checkpoint_every: Some(9.3),
        ..RunOptions::default()
    };
    let iopts = integrator_options(&system);
    let mut whole = Keep::default();
    let whole_rec = run_to(&system, &free_space::Kernels, &opts, &iopts, &mut whole).unwrap();
    let state = whole.first.clone().expect("a checkpoint");
    let t_cp = state.stepper.t;
    // Nine births before the checkpoint: the state there is longer than
    // at t = 0.
    assert!(state.stepper.y.len() > system.n_coords + system.n_dof);
    let mut rest = Keep::default();
    let rec = resume_to(
        &system,
        &free_space::Kernels,
        &opts,
        &iopts,
        state,
        &mut rest,
    )
    .unwrap();
    assert_eq!(rec.outcome, Outcome::Completed);
    let after: Vec<&Sample> = whole.samples.iter().filter(|s| s.t > t_cp).collect();
    assert_eq!(after.len(), rest.samples.len());
    for (a, b) in after.iter().zip(&rest.samples) {
        assert_eq!(a.t.to_bits(), b.t.to_bits());
        assert_eq!(bits(&a.q), bits(&b.q), "t = {}", a.t);
        assert_eq!(bits(&a.v), bits(&b.v), "t = {}", a.t);
        assert_eq!(a.deployment, b.deployment, "t = {}", a.t);
    }
    assert_eq!(rec.deployment.unwrap().births, 25);
    // The located peaks too, over elements born before and after it.
    assert!(rec.peaks.is_some());
    assert_eq!(whole_rec.peaks, rec.peaks);
}

#[test]
fn the_size_estimate_of_a_deploying_run_counts_the_nodes_deployed_on_average() {
    use tros_runtime::output::estimate::estimate;
    use tros_runtime::output::{write_run, OutputOptions};
    // 10.5 → 40.5 m over the run: 10 to 40 of the 200 nodes exist.
    let system = system_with("[{ rate = 1.0, until = 30.0 }]", 30.0);
    let rec = run_it(&system);
    let dir = tempfile::tempdir().unwrap();
    let written = write_run(
        &rec,
        &dir.path().join("run"),
        &OutputOptions {
            plots: false,
            shape_times: vec![],
            nodes: None,
        },
    )
    .unwrap();
    let bytes: u64 = written
        .files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "csv"))
        .map(|f| std::fs::metadata(f).unwrap().len())
        .sum();
    let e = estimate(&system, rec.samples.len() as u64);
    let ratio = e.bytes as f64 / bytes as f64;
    println!(
        "deploying run: estimate {} B, written {bytes} B, ratio {ratio:.2}",
        e.bytes
    );
    // The bounds of output_estimate.rs for fixed models; counting the
    // capacity (200 nodes and elements against 10–40) would overshoot them
    // several times.
    assert!((1.0..=1.6).contains(&ratio), "ratio {ratio:.2}");
}

const CAYLEY: &str = "specs/cayley-brake.toml";

/// Cayley's falling chain with an end mass `M` and a constant brake `T₀`
/// (k = μ), from rest at `x₀`: `d(m v)/dt = m g − T₀`, `m = M + μx`, so
/// `(m v)² = (2g/(3μ))(m³ − m₀³) − (T₀/μ)(m² − m₀²)`
/// (`../shared/physics/deployment.md`; from rest, `v₀ = 0`).
struct Cayley {
    end_mass: f64,
    mu: f64,
    brake: f64,
    x0: f64,
    v0: f64,
    g: f64,
}

impl Cayley {
    fn of(system: &System) -> Self {
        let d = &system.deployers[0];
        let DeployerLaw::Brake { force, coefficient } = d.law else {
            panic!("a brake")
        };
        let mu = system.tethers[d.tether].mass_per_length;
        assert_eq!(coefficient, mu, "the closed form is for k = μ");
        let end = &system.points[d.far];
        Cayley {
            // The spec's end mass (the lumped half element is the model's).
            end_mass: end.mass - d.node_mass / 2.0,
            mu,
            brake: force,
            x0: d.initial_length,
            v0: -end.velocity[1],
            g: 9.81,
        }
    }

    /// `(m v)²` at hanging length `x`.
    fn momentum2(&self, x: f64) -> f64 {
        let (m, m0) = (
            self.end_mass + self.mu * x,
            self.end_mass + self.mu * self.x0,
        );
        (m0 * self.v0).powi(2) + 2.0 * self.g / (3.0 * self.mu) * (m.powi(3) - m0.powi(3))
            - self.brake / self.mu * (m * m - m0 * m0)
    }

    fn speed(&self, x: f64) -> f64 {
        self.momentum2(x).max(0.0).sqrt() / (self.end_mass + self.mu * x)
    }

    /// `t(s) = ∫ dx/v` from rest at `x₀`: with `x = x₀ + w²` the integrand
    /// `2w/v` is smooth (`v ≈ √(2 a₀ w²)` at the start, `a₀ = g − T₀/m₀`);
    /// Simpson's rule on 4000 intervals errs ~1e-13 s.
    fn time(&self, s: f64) -> f64 {
        assert_eq!(self.v0, 0.0);
        let a0 = self.g - self.brake / (self.end_mass + self.mu * self.x0);
        let f = |w: f64| {
            if w == 0.0 {
                (2.0 / a0).sqrt()
            } else {
                2.0 * w / self.speed(self.x0 + w * w)
            }
        };
        let (n, wmax) = (4000, (s - self.x0).sqrt());
        let h = wmax / n as f64;
        let inner: f64 = (1..n)
            .map(|i| if i % 2 == 1 { 4.0 } else { 2.0 } * f(i as f64 * h))
            .sum();
        (f(0.0) + inner + f(wmax)) * h / 3.0
    }
}

/// The Cayley spec with its element length, end mass and brake replaced
/// (interpreted kernels: the node mass μl is in them).
fn cayley_system(l: f64, end_mass: f64, brake: f64) -> System {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(CAYLEY))
        .unwrap()
        .replace("element_length = 0.1", &format!("element_length = {l:?}"))
        .replace("mass = 1.0", &format!("mass = {end_mass:?}"))
        .replace("brake_force = 5.0 ", &format!("brake_force = {brake:?} "));
    tros_spec::parse(&text, CAYLEY).unwrap()
}

/// Puts the deployed chain where a release from rest has it: straight
/// below `E`, each element stretched to the tension that gives every point
/// the same acceleration `g − T₀/m` (`m` the lumped mass), the stretch to
/// `E` at `T₀`. Unstretched, the top node would feel the brake alone and
/// be pulled back in before the chain below took its load.
fn release_from_rest(system: &mut System) {
    let d = system.deployers[0].clone();
    let ea = system.tethers[d.tether].ea;
    let DeployerLaw::Brake { force, .. } = d.law else {
        panic!("a brake")
    };
    let l = d.element_length;
    let m_total = system.points[d.far].mass + d.initial_nodes as f64 * d.node_mass;
    let mut y = -d.initial_exit_length() * (1.0 + force / ea);
    let mut below = m_total;
    for k in (1..=d.initial_nodes).rev() {
        system.points[d.first_point + k - 1].position = vec![0.0, y];
        below -= d.node_mass;
        y -= l * (1.0 + below * force / m_total / ea);
    }
    system.points[d.far].position = vec![0.0, y];
}

fn run_interpreted(system: &System) -> RunRecord {
    let model = tros::interpreted::InterpretedModel::new(system);
    run(system, &model, &RunOptions::default()).unwrap()
}

/// The time node `k` was born (at `s = k l`).
fn birth_time(rec: &RunRecord, k: usize) -> f64 {
    let r = rec.deployment.as_ref().unwrap();
    r.events.iter().find(|e| e.birth && e.node == k).unwrap().t
}

/// Hanging length at `t` by the closed form (bisection on `t(s)`).
fn cayley_length(cf: &Cayley, t: f64) -> f64 {
    let (mut lo, mut hi) = (cf.x0, cf.x0 + 0.5 * cf.g * t * t + 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if cf.time(mid) < t {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Momentum of the points that exist (downward).
fn hanging_momentum(system: &System, s: &Sample) -> f64 {
    let n = s.deployment.unwrap().nodes;
    (0..system.points.len())
        .filter(|&p| system.point_exists(p, n))
        .map(|p| -system.points[p].mass * s.velocities[2 * p + 1])
        .sum()
}

#[test]
fn cayleys_chain_with_an_end_mass_and_a_brake_converges_to_the_closed_form() {
    let s_star = 4.0;
    let mut errors = Vec::new();
    for l in [0.4, 0.2, 0.1, 0.05] {
        let mut system = cayley_system(l, 1.0, 5.0);
        release_from_rest(&mut system);
        let cf = Cayley::of(&system);
        let rec = run_interpreted(&system);
        assert_eq!(rec.outcome, Outcome::Completed, "{:?}", rec.outcome);
        // Node k is born when s reaches k·l: at s* the closed form's t(s*).
        let k = (s_star / l).round() as usize;
        let t_err = (birth_time(&rec, k) - cf.time(s_star)).abs();
        let last = rec.samples.last().unwrap();
        let s_err = (last.deployment.unwrap().deployed_length - cayley_length(&cf, last.t)).abs();
        let mut p_err = 0.0f64;
        for s in rec.samples.iter().filter(|s| s.t > 0.2) {
            let x = s.deployment.unwrap().deployed_length;
            let p = (cf.end_mass + cf.mu * x) * cf.speed(x);
            p_err = p_err.max((hanging_momentum(&system, s) - p).abs() / p);
        }
        // Each sample's tension is the brake's, T₀ + μ u², and the exit
        // element's row is the stretch it holds.
        let exit = system.deployers[0].exit_element;
        for s in &rec.samples {
            let x = s.deployment.unwrap();
            assert!((x.exit_tension - (5.0 + x.rate * x.rate)).abs() < 1e-9);
            assert_eq!(s.elements[exit].tension, x.exit_tension);
            let ea = system.tethers[0].ea;
            let stretch = s.elements[exit].length / (1.0 + x.exit_tension / ea);
            assert!((stretch - x.exit_rest_length).abs() < 1e-12);
        }
        println!(
            "l = {l}: t(s = {s_star}) off by {t_err:.3e} s of {:.4} s, s(t_end) by {s_err:.3e} m, momentum by {p_err:.3e}; \
             ledger drift {:.1e} J of peak kinetic {:.2} J; {} steps",
            cf.time(s_star),
            rec.audit.max_abs_drift,
            rec.audit.peak_kinetic,
            rec.stats.accepted_steps
        );
        // The energy ledger closes with the boundary's work −∫N u dt and
        // the births' energy.
        assert!(
            rec.audit.max_abs_drift < 1e-8 * rec.audit.peak_kinetic,
            "{:e}",
            rec.audit.max_abs_drift
        );
        // The split of the loss: the brake's work −W_dep = ∫(T₀ + μu²)u dt
        // = T₀(x − x₀) + μ∫u² dx, the births' ½μl u² each, ½μ∫u² dx in
        // all (and ½N²l/EA of strain each, 4e-5 J at most here).
        let report = rec.deployment.as_ref().unwrap();
        let x = report.deployed_length;
        let n = 2000;
        let h = (x - cf.x0) / n as f64;
        let v2dx: f64 = (0..n)
            .map(|i| cf.speed(cf.x0 + (i as f64 + 0.5) * h).powi(2) * h)
            .sum();
        let (brake_cf, births_cf) = (cf.brake * (x - cf.x0) + cf.mu * v2dx, 0.5 * cf.mu * v2dx);
        let (brake_err, births_err) = (
            (-report.work / brake_cf - 1.0).abs(),
            (report.event_energy / births_cf - 1.0).abs(),
        );
        println!(
            "  brake's work {:.4} J (closed form {brake_cf:.4}), births {:.4} J ({births_cf:.4})",
            -report.work, report.event_energy
        );
        // Measured 3.8e-4, 1.3e-4, 4.1e-5, 4.7e-6 and 5.3 %, 2.3 %, 0.47 %,
        // 0.54 %: the brake's work follows the trajectory (second order),
        // at the finest within its error 5e-4 m times the tension ≈ 32 N,
        // 0.017 J (2e-4); the births are whole elements, off by the last
        // one's phase, up to ½μu²·l (0.7 J at l = 5 cm: 2 %).
        if l < 0.06 {
            assert!(brake_err < 2e-4, "{brake_err:e}");
            assert!(births_err < 0.02, "{births_err:e}");
        }
        errors.push((l, t_err, s_err, p_err));
    }
    let o = |a: f64, b: f64| (a / b).log2();
    for w in errors.windows(2) {
        println!(
            "order l = {} → {}: t(s*) {:.3}, s(t_end) {:.3}, momentum {:.3}",
            w[0].0,
            w[1].0,
            o(w[0].1, w[1].1),
            o(w[0].2, w[1].2),
            o(w[0].3, w[1].3)
        );
        // The momentum: first order. The lumped chain holds μ(n + ½)l
        // while μs is deployed, the newest node's half element ahead of
        // the material (a sawtooth of amplitude μl/2 per birth).
        let order = o(w[0].3, w[1].3);
        assert!((0.8..=1.3).contains(&order), "momentum order {order}");
        // The trajectory: second order (measured 1.65, 2.35, 2.16 for
        // t(s*); 1.66, 2.36, 2.09 for s(t_end)): centred lumping is the
        // midpoint rule of the mass paid out, whose first-order error
        // averages out over each birth's cycle.
        for (a, b) in [(w[0].1, w[1].1), (w[0].2, w[1].2)] {
            assert!(o(a, b) > 1.5, "trajectory order {}", o(a, b));
        }
    }
    let (l, t_err, s_err, p_err) = errors[errors.len() - 1];
    // Momentum: at most the lumping's μl/2 on the lightest chain compared
    // (t = 0.2 s); measured 0.83 of it.
    let cf = Cayley::of(&cayley_system(l, 1.0, 5.0));
    let bound = cf.mu * l / 2.0 / (cf.end_mass + cf.mu * cayley_length(&cf, 0.2));
    assert!(p_err < bound, "momentum off by {p_err:e}, bound {bound:e}");
    // Trajectory: a second-order error below l²/2 (1.25e-3 m at l = 5 cm;
    // measured 5.2e-4 m) and its time at s* below l²/2 / v(s*) ≈ 2.4e-4 s
    // (measured 9.2e-5 s).
    assert!(s_err < l * l / 2.0, "{s_err:e}");
    assert!(t_err < l * l / 2.0 / cf.speed(s_star), "{t_err:e}");
}

#[test]
fn a_light_chain_falls_at_a_third_of_g_and_loses_a_third_of_its_potential_energy() {
    // M → 0, no brake: Cayley's limit, v² = (2g/3)(x³ − x₀³)/x², so the
    // acceleration (g/3)(1 + 2x₀³/x³) → g/3, and the stationary pile's
    // Carnot loss ∫½μv³dt is a third of the released potential energy
    // for x₀ → 0. The model's loss is the ledger's: births inject ½μl u²,
    // the boundary removes μu³.
    let l = 0.05;
    let mut system = cayley_system(l, 1e-3, 0.0);
    // Unstretched for T₀ = 0 (the spec's stretch for 5 N would ring and
    // reverse the top node within 0.5 ms, ending the run).
    release_from_rest(&mut system);
    let cf = Cayley::of(&system);
    let rec = run_interpreted(&system);
    assert_eq!(rec.outcome, Outcome::Completed, "{:?}", rec.outcome);
    let (first, last) = (&rec.samples[0], rec.samples.last().unwrap());
    let released = first.energy.gravity - last.energy.gravity;
    let gained =
        (last.energy.kinetic + last.energy.elastic) - (first.energy.kinetic + first.energy.elastic);
    let lost = 1.0 - gained / released;
    let x = cayley_length(&cf, last.t);
    let m = cf.end_mass + cf.mu * x;
    let released_cf = cf.g * (cf.end_mass * (x - cf.x0) + cf.mu * (x * x - cf.x0 * cf.x0) / 2.0);
    let lost_cf = 1.0 - 0.5 * m * cf.speed(x).powi(2) / released_cf;
    // The acceleration over the last 0.3 s, by second differences of s(t).
    let s_at = |t: f64| {
        let s = rec.samples.iter().find(|s| (s.t - t).abs() < 1e-9).unwrap();
        s.deployment.unwrap().deployed_length
    };
    let dt = 0.15;
    let a = (s_at(1.3) - 2.0 * s_at(1.3 - dt) + s_at(1.3 - 2.0 * dt)) / (dt * dt);
    let xm = cayley_length(&cf, 1.3 - dt);
    let a_cf = cf.g / 3.0 * (1.0 + 2.0 * (cf.x0 / xm).powi(3));
    println!(
        "light chain to s = {x:.3} m: lost {lost:.4} of the released potential energy \
         (closed form {lost_cf:.4}, limit 1/3), acceleration {a:.4} m/s² (closed form {a_cf:.4}, g/3 = {:.4}); \
         ledger drift {:.1e} J",
        cf.g / 3.0,
        rec.audit.max_abs_drift
    );
    // The closed form's own x₀ and M put it 1.5 % below 1/3 here; the
    // model within 1 % of it (measured 0.7 %): the kinetic energy errs by
    // about the momentum's first-order share, μl/2 of the chain's mass
    // (5 cm of 4.6 m).
    assert!((lost_cf - 1.0 / 3.0).abs() < 0.01, "{lost_cf}");
    assert!(
        (lost - lost_cf).abs() < 0.01 * lost_cf,
        "{lost} vs {lost_cf}"
    );
    // Second differences of a trajectory erring ~5e-4 m (second order):
    // 4·5e-4/0.15² ≈ 0.09 m/s², 3 % of g/3.
    assert!((a - a_cf).abs() < 0.03 * cf.g / 3.0, "{a} vs {a_cf}");
    assert!((a - cf.g / 3.0).abs() < 0.03 * cf.g / 3.0, "{a}");
    assert!(rec.audit.max_abs_drift < 1e-8 * rec.audit.peak_kinetic);
}

#[test]
fn a_brake_that_stops_the_chain_ends_the_run_there_and_keeps_its_output() {
    // Falling at 3 m/s against T₀ = 40 N, more than the weight: the chain
    // stops where (m v)² = (m₀v₀)² + (2g/3μ)(m³ − m₀³) − (T₀/μ)(m² − m₀²)
    // reaches 0, and the brake cannot hold it (nor reel it in).
    let l = 0.05;
    let mut system = cayley_system(l, 1.0, 40.0);
    release_from_rest(&mut system);
    let d = system.deployers[0].clone();
    for p in (d.first_point..d.first_point + d.initial_nodes).chain([d.far]) {
        system.points[p].velocity = vec![0.0, -3.0];
    }
    let cf = Cayley::of(&system);
    let (mut lo, mut hi) = (cf.x0, 2.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if cf.momentum2(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let rec = run_interpreted(&system);
    let Outcome::Diverged { t, reason, point } = &rec.outcome else {
        panic!("{:?}", rec.outcome)
    };
    let node = point.as_deref().expect("the node the brake holds");
    assert!(
        node.starts_with("chain[") && reason.contains(node),
        "{node}: {reason}"
    );
    let last = rec.samples.last().unwrap();
    let s_stop = rec.deployment.as_ref().unwrap().deployed_length;
    println!(
        "stopped at t = {t:.4} s, s = {s_stop:.4} m (closed form {lo:.4} m), {} samples; {reason}",
        rec.samples.len()
    );
    assert!(
        reason.contains("the brake would have to push") && reason.contains("`chain["),
        "{reason}"
    );
    // The output up to the stop is kept.
    assert!(last.t <= *t && last.t > t - 0.02, "last sample {}", last.t);
    // The stop is where u = 0; the closed form's within the trajectory's
    // error and a node's spacing of the newest node from the chain's
    // average speed (l).
    assert!((s_stop - lo).abs() < l, "{s_stop} vs {lo}");
}

mod cayley {
    tros_macro::model!("specs/cayley-brake.toml");
}

#[test]
fn compiled_and_interpreted_brake_runs_agree_bit_for_bit() {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(CAYLEY)).unwrap();
    let mut system = tros_spec::parse(&text, CAYLEY).unwrap();
    system.solver.t_end = 0.3;
    release_from_rest(&mut system);
    let a = run(&system, &cayley::Kernels, &RunOptions::default()).unwrap();
    let b = run_interpreted(&system);
    assert_eq!(a.outcome, Outcome::Completed);
    assert!(a.deployment.as_ref().unwrap().births > 0);
    assert_eq!(a.samples.len(), b.samples.len());
    for (x, y) in a.samples.iter().zip(&b.samples) {
        assert_eq!(bits(&x.q), bits(&y.q), "t = {}", x.t);
        assert_eq!(bits(&x.v), bits(&y.v), "t = {}", x.t);
        assert_eq!(x.deployment, y.deployment);
    }
}

#[test]
fn a_brake_run_resumed_from_a_checkpoint_continues_bit_for_bit() {
    use tros_runtime::simulate::{integrator_options, resume_to, run_to};
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(CAYLEY)).unwrap();
    let mut system = tros_spec::parse(&text, CAYLEY).unwrap();
    system.solver.t_end = 0.6;
    let opts = RunOptions {
        checkpoint_every: Some(0.37),
        ..RunOptions::default()
    };
    let iopts = integrator_options(&system);
    let mut whole = Keep::default();
    let whole_rec = run_to(&system, &cayley::Kernels, &opts, &iopts, &mut whole).unwrap();
    let state = whole.first.clone().expect("a checkpoint");
    let t_cp = state.stepper.t;
    // Births before the checkpoint: the state there is longer than at 0.
    assert!(state.stepper.y.len() > system.n_coords + system.n_dof);
    let mut rest = Keep::default();
    let rec = resume_to(&system, &cayley::Kernels, &opts, &iopts, state, &mut rest).unwrap();
    assert_eq!(rec.outcome, Outcome::Completed);
    let after: Vec<&Sample> = whole.samples.iter().filter(|s| s.t > t_cp).collect();
    assert_eq!(after.len(), rest.samples.len());
    for (a, b) in after.iter().zip(&rest.samples) {
        assert_eq!(bits(&a.q), bits(&b.q), "t = {}", a.t);
        assert_eq!(bits(&a.v), bits(&b.v), "t = {}", a.t);
        assert_eq!(a.deployment, b.deployment, "t = {}", a.t);
    }
    assert!(rec.peaks.is_some());
    assert_eq!(whole_rec.peaks, rec.peaks);
}

/// Per element, the largest tension of the samples (the elements that do
/// not exist are 0 there), and the largest over all with its element and
/// time; keeps the first checkpoint.
#[derive(Default)]
struct Tensions {
    per_element: Vec<f64>,
    max: (f64, f64, usize),
    first: Option<tros_runtime::simulate::DriverState>,
}

impl tros_runtime::simulate::RunSink for Tensions {
    fn sample(&mut self, s: &Sample) -> Result<(), String> {
        self.per_element.resize(s.elements.len(), f64::NEG_INFINITY);
        for (e, x) in s.elements.iter().enumerate() {
            self.per_element[e] = self.per_element[e].max(x.tension);
            if x.tension > self.max.0 {
                self.max = (x.tension, s.t, e);
            }
        }
        Ok(())
    }
    fn checkpoint(&mut self, d: &tros_runtime::simulate::DriverState) -> Result<(), String> {
        self.first.get_or_insert_with(|| d.clone());
        Ok(())
    }
}

/// Material nodes deployed at `t` by a run's events (at an event's time
/// the larger count: both states are the run's there).
fn nodes_at(system: &System, rec: &RunRecord, t: f64) -> usize {
    let events = &rec.deployment.as_ref().unwrap().events;
    let born = events.iter().filter(|e| e.birth && e.t <= t).count();
    let gone = events.iter().filter(|e| !e.birth && e.t < t).count();
    system.deployers[0].initial_nodes + born - gone
}

/// The crane run's end: lowered, braked (20–22 s), held.
const T_CRANE: f64 = 24.0;

/// The true peaks of a deploying run (the crane lowering 500 kg, then
/// braking it to a hold: 18 births, the largest tension at the sheave while
/// the load decelerates): located inside the steps over the elements that
/// exist, above every output sample of every element, in agreement with a
/// run sampled 500 times as finely, and continued bit for bit from a
/// checkpoint.
#[test]
fn a_deploying_crane_locates_its_peak_tensions_inside_the_steps() {
    use tros_runtime::simulate::{integrator_options, resume_to, run_to};
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/crane-test.toml"),
    )
    .unwrap();
    let mut system = tros_spec::parse(&text, "specs/crane-test.toml").unwrap();
    system.solver.t_end = T_CRANE;
    let iopts = integrator_options(&system);
    let opts = RunOptions {
        checkpoint_every: Some(11.3),
        ..RunOptions::default()
    };
    let mut coarse = Tensions::default();
    let rec = run_to(&system, &crane::Kernels, &opts, &iopts, &mut coarse).unwrap();
    assert_eq!(rec.outcome, Outcome::Completed);
    let report = rec.deployment.as_ref().unwrap();
    assert!(report.births >= 10, "{}", report.births);
    let peaks = rec
        .peaks
        .as_ref()
        .expect("peaks are located in deploying runs");
    let pt = peaks.max_tension.clone().unwrap();
    // It names an element that existed then.
    let n = nodes_at(&system, &rec, pt.t);
    assert!(
        system.element_exists(pt.element_index, n),
        "{pt:?} with {n} nodes"
    );
    assert_eq!(pt.element, system.elements[pt.element_index].name);
    // Each element's located maximum (over its lifetime) is at least every
    // sample of it, and is reached while it exists; elements never born are
    // not reported.
    let d = &system.deployers[0];
    let born = d.initial_nodes + report.births as usize;
    let mut reported = 0;
    for (e, x) in system.elements.iter().enumerate() {
        let sampled = coarse.per_element[e];
        match peaks.elements.iter().find(|p| p.element == x.name) {
            Some(p) => {
                reported += 1;
                assert!(p.max_tension >= sampled, "{}: {p:?} < {sampled}", x.name);
                let n = nodes_at(&system, &rec, p.t_max);
                assert!(system.element_exists(e, n), "{p:?} with {n} nodes");
            }
            // (paying out only: the nodes never born are those past the last)
            None => assert!(e >= d.first_element + born, "{} is missing", x.name),
        }
    }
    assert_eq!(reported, system.elements.len() - (d.capacity - born));
    assert!(pt.value >= coarse.max.0);

    // The fine grid, 1e-4 s (500 samples per 0.05 s output interval): its
    // steps land on every output time, so its samples are the integrator's
    // own states.
    let mut fine_system = system.clone();
    fine_system.output.interval = 1e-4;
    let mut fine = Tensions::default();
    let no_peaks = RunOptions {
        no_peaks: true,
        ..RunOptions::default()
    };
    run_to(&fine_system, &crane::Kernels, &no_peaks, &iopts, &mut fine).unwrap();
    let rel = (pt.value - fine.max.0) / pt.value;
    println!(
        "crane to {T_CRANE} s: located {:.9} N at {:.6} s in {}; fine grid {:.9} N at {:.6} s in {}; \
         0.05 s grid {:.9} N at {:.6} s; located − fine {rel:.3e} of it; {} births",
        pt.value,
        pt.t,
        pt.element,
        fine.max.0,
        fine.max.1,
        system.elements[fine.max.2].name,
        coarse.max.0,
        coarse.max.1,
        report.births
    );
    // Below the fine grid's largest sample only by the two runs'
    // integration errors (rtol 1e-9 per step, different steps: 1e-8 is ten
    // of it); above it by at most the grid's miss ½|T̈|(Δ/2)²: the peak is
    // the load's deceleration on the rope (ω ≈ √(EA/(s m)) ≈ 30 rad/s,
    // |T̈| ≲ ΔT ω² ≈ 10⁶ N/s² with ΔT ≲ 1 kN) gives 1.3e-3 N, 2.2e-7 of it.
    // Measured 1.9e-9 (the located peak 8 µs from the nearest fine sample).
    assert!(rel > -1e-8 && rel < 5e-7, "{rel:e}");
    assert!(
        (pt.t - fine.max.1).abs() <= 0.5e-4 + 1e-9,
        "{} vs {}",
        pt.t,
        fine.max.1
    );
    assert_eq!(pt.element_index, fine.max.2);

    // Resumed from a checkpoint, the same peaks bit for bit.
    let state = coarse.first.clone().expect("a checkpoint");
    assert!(state.stepper.y.len() > system.n_coords + system.n_dof);
    let mut rest = Tensions::default();
    let resumed = resume_to(&system, &crane::Kernels, &opts, &iopts, state, &mut rest).unwrap();
    assert_eq!(resumed.peaks, rec.peaks);
}

/// The exit and newest elements' rates with `l₁` (and a brake's `2 k u u̇`)
/// are the derivatives of their values: a bilateral payout at random
/// states, the crane (tension-only, taut) and Cayley's brake along their
/// runs.
#[test]
fn the_peaks_closed_form_rates_of_a_deploying_tether_are_the_derivatives() {
    let system = tros_spec::parse(&spec_text(), SPEC).unwrap();
    for (n, seed) in [(0, 1), (1, 2), (4, 3), (12, 4)] {
        let (q, v) = state(&system, n, seed);
        let y: Vec<f64> = q.iter().chain(&v).copied().collect();
        let (worst, exit) = common::rate_errors(&free_space::Kernels, &system, &y, seed);
        println!("free-space payout, {n} nodes: worst {worst:.2e}, exit {exit:.2e}");
        assert!(worst < 1e-6, "{n} nodes: {worst:e}");
    }
    let crane_text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/crane-test.toml"),
    )
    .unwrap();
    let mut crane_system = tros_spec::parse(&crane_text, "specs/crane-test.toml").unwrap();
    crane_system.solver.t_end = 8.0;
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(CAYLEY)).unwrap();
    let mut cayley_system = tros_spec::parse(&text, CAYLEY).unwrap();
    cayley_system.solver.t_end = 0.6;
    let cases: [(&str, &System, &dyn Model); 2] = [
        ("crane", &crane_system, &crane::Kernels),
        ("cayley brake", &cayley_system, &cayley::Kernels),
    ];
    for (name, system, model) in cases {
        let rec = run(system, model, &RunOptions::default()).unwrap();
        let k = rec.samples.len();
        for (j, s) in [k / 3, 2 * k / 3, k - 1].into_iter().enumerate() {
            let s = &rec.samples[s];
            let y: Vec<f64> = s.q.iter().chain(&s.v).copied().collect();
            let (worst, exit) = common::rate_errors(model, system, &y, 10 + j as u64);
            println!(
                "{name} at t = {}, {} nodes: worst {worst:.2e}, exit {exit:.2e}",
                s.t,
                s.deployment.unwrap().nodes
            );
            assert!(worst < 1e-6, "{name} at {}: {worst:e}", s.t);
        }
    }
}
