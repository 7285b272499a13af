//! The lazy output grid gives exactly the times the materialised list of
//! earlier versions gave (kept here as the oracle), and its size without
//! generating them.

use tros_runtime::simulate::OutputGrid;

/// The materialised output times of tros before the grid was lazy.
fn oracle(t_end: f64, dt: f64, shape_times: &[f64]) -> Vec<f64> {
    let eps = if dt > 0.0 {
        1e-9 * dt
    } else {
        1e-12 * t_end.abs()
    };
    let mut times = vec![0.0];
    if dt > 0.0 && dt.is_finite() {
        let n = (t_end / dt + 1e-9).floor() as usize;
        times.extend((1..=n).map(|k| k as f64 * dt).filter(|&t| t_end - t > eps));
    }
    if t_end > 0.0 {
        times.push(t_end);
    }
    for &t in shape_times {
        if !(t.is_finite() && (0.0..=t_end).contains(&t)) {
            continue;
        }
        match times.iter().position(|&u| (u - t).abs() <= eps) {
            Some(i) if times[i] != 0.0 && times[i] != t_end => times[i] = t,
            Some(_) => {}
            None => times.push(t),
        }
    }
    times.sort_by(f64::total_cmp);
    times.dedup();
    times
}

fn system(t_end: f64, dt: f64, shape_times: &[f64]) -> tros_spec::System {
    let shapes: Vec<String> = shape_times.iter().map(|t| format!("{t:?}")).collect();
    let text = format!(
        r#"
[model]
name = "grid"
dimensions = 2
[[anchor]]
name = "pin"
position = [0.0, 0.0]
[[node]]
name = "bob"
mass = 1.0
position = [1.0, 0.0]
[[tether]]
name = "rod"
from = "pin"
to = "bob"
elements = 1
rest_length = 1.0
young_modulus = 1e9
area = 1e-6
density = 1000.0
[solver]
t_end = {t_end:?}
[output]
interval = {dt:?}
shape_times = [{}]
"#,
        shapes.join(", ")
    );
    tros_spec::parse(&text, "grid.toml").unwrap_or_else(|e| panic!("{e:?}\n{text}"))
}

#[test]
fn lazy_grid_equals_the_materialised_times() {
    let cases: &[(f64, f64, &[f64])] = &[
        (12.0, 0.01, &[0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0]),
        (1.8, 0.001, &[]),
        (0.35, 0.1, &[0.25]),
        (1.0, 0.3, &[0.3, 0.6000000001, 0.95, 0.95, 1.0]),
        (5.0, 0.7, &[0.35, 1.4, 4.9, 2.1]),
        (10.0, 3.0, &[9.0]),
        (6000.0, 10.0, &[1000.0, 2500.0, 5555.5]),
        (1.0, 2.0, &[0.5]),
        (0.3, 0.1, &[]), // 3·0.1 ≠ 0.3 in binary: within eps of t_end
        (7.0, 1e-3, &[3.0004, 0.0005]),
    ];
    for &(t_end, dt, shapes) in cases {
        let sys = system(t_end, dt, shapes);
        let grid = OutputGrid::new(&sys);
        let lazy: Vec<f64> = grid.clone().collect();
        let want = oracle(t_end, dt, shapes);
        assert_eq!(
            lazy, want,
            "t_end {t_end}, interval {dt}, shapes {shapes:?}"
        );
        assert_eq!(
            grid.len_total(),
            want.len() as u64,
            "t_end {t_end}, interval {dt}"
        );
    }
}

#[test]
fn a_ten_million_sample_grid_costs_nothing_up_front() {
    // t_end = 1e6 s at 0.1 s: 1e7 times; the grid holds two counters.
    let sys = system(1e6, 0.1, &[5e5]);
    let mut grid = OutputGrid::new(&sys);
    assert_eq!(grid.len_total(), 10_000_001);
    assert_eq!(grid.next(), Some(0.0));
    assert_eq!(grid.next(), Some(0.1));
    assert_eq!(grid.peek(), Some(0.2));
}

#[test]
fn an_absurdly_fine_grid_is_counted_without_overflow() {
    // 12 s at 1e-300 s: the count saturates instead of overflowing, and the
    // grid still starts at 0 (the size estimate refuses such a run).
    let mut sys = system(12.0, 0.1, &[]);
    sys.output.interval = 1e-300;
    let mut grid = OutputGrid::new(&sys);
    assert!(grid.len_total() >= 1 << 53);
    assert_eq!(grid.next(), Some(0.0));
    assert!(grid.next().is_some_and(|t| t > 0.0 && t < 1e-299));
}
