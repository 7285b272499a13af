//! The peaks a run reports are the true ones: located inside the steps,
//! above the largest output sample, and in agreement with the largest
//! sample of a run with a very fine output grid (whose steps land on every
//! output time, so its samples are the integrator's own states).

mod common;

use tros_runtime::simulate::{integrator_options, run_to, RunOptions, RunSink};
use tros_runtime::Sample;

/// Keeps only the largest tension and speed of the samples.
#[derive(Default)]
struct Largest {
    tension: (f64, f64),
    speed: f64,
    samples: u64,
}

impl RunSink for Largest {
    fn sample(&mut self, s: &Sample) -> Result<(), String> {
        self.samples += 1;
        for e in &s.elements {
            if e.tension > self.tension.0 {
                self.tension = (e.tension, s.t);
            }
        }
        let d = 2; // both models are planar
        for v in s.velocities.chunks(d) {
            self.speed = self.speed.max(v.iter().map(|x| x * x).sum::<f64>().sqrt());
        }
        Ok(())
    }
}

#[test]
fn located_peak_tension_and_speed_agree_with_a_fine_output_grid() {
    // Each run up to just past its peak tension (9.4024 s and 9.7127 s).
    // (Not the tension-only run: after its slack/taut kinks two runs with
    // different steps part ways, as a chaotic motion does.)
    for (name, t_end) in [("falling-5kg", 9.45), ("falling-120kg", 9.76)] {
        let mut system = common::load(name);
        system.solver.t_end = t_end;
        system.output.shape_times.clear();
        let model = common::compiled(&system);
        let iopts = integrator_options(&system);
        let mut coarse = Largest::default();
        let rec = run_to(
            &system,
            model.as_ref(),
            &RunOptions::default(),
            &iopts,
            &mut coarse,
        )
        .unwrap();
        let peaks = rec.peaks.expect("peaks are located by default");
        let pt = peaks.max_tension.unwrap();
        let ps = peaks.max_speed.unwrap();
        assert!(
            pt.t < t_end - 0.01,
            "{name}: the peak should lie inside the run"
        );

        // The fine grid: 2e-5 s (500 samples per 10 ms output interval).
        system.output.interval = 2e-5;
        let mut fine = Largest::default();
        run_to(
            &system,
            model.as_ref(),
            &RunOptions {
                no_peaks: true,
                ..RunOptions::default()
            },
            &iopts,
            &mut fine,
        )
        .unwrap();
        println!(
            "{name}: located {:.12} N at {:.9} s; fine grid {:.12} N at {:.9} s; 10 ms grid {:.6} N; speed {:.12} / {:.12} m/s",
            pt.value, pt.t, fine.tension.0, fine.tension.1, coarse.tension.0, ps.speed, fine.speed
        );
        // The located peak is above every sample of the coarse run (it is
        // their supremum) and above the fine grid's but for the two runs'
        // integration errors (rtol 1e-11 per step: ~1e-9 relative over the run).
        assert!(
            pt.value >= coarse.tension.0,
            "{name}: below a coarse sample"
        );
        assert!(
            pt.value >= fine.tension.0 * (1.0 - 1e-8),
            "{name}: below the fine grid's peak"
        );
        // The fine grid misses the peak by at most ½|T̈|(Δ/2)²: with the
        // tension's time scale τ ≥ 1 ms (element vibrations), Δ = 2e-5 s gives
        // a relative miss ≤ ½(Δ/2τ)² = 5e-5; both runs' errors are far below.
        let rel = (pt.value - fine.tension.0) / pt.value;
        assert!(
            rel.abs() < 5e-5,
            "{name}: located and fine-grid peaks differ by {rel:e}"
        );
        assert!(
            (pt.t - fine.tension.1).abs() < 2e-5,
            "{name}: peak times differ"
        );
        let rel = (ps.speed - fine.speed) / ps.speed;
        assert!(
            (-1e-8..5e-5).contains(&rel),
            "{name}: speeds differ by {rel:e}"
        );
    }
}
