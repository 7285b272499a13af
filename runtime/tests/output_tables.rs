//! The CSV tables read back with the csv crate: headers, row counts and
//! values bit for bit.

mod output_common;

use std::path::Path;

use output_common::{record, N_SAMPLES};
use tros_runtime::output::{format_f64, write_run, OutputOptions};

fn read(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut rdr = csv::Reader::from_path(path).unwrap();
    let header = rdr.headers().unwrap().iter().map(String::from).collect();
    let rows = rdr
        .records()
        .map(|r| r.unwrap().iter().map(String::from).collect())
        .collect();
    (header, rows)
}

fn num(s: &str) -> f64 {
    s.parse()
        .unwrap_or_else(|e| panic!("{s:?} is not a number: {e}"))
}

fn no_plots() -> OutputOptions {
    OutputOptions {
        plots: false,
        shape_times: vec![],
        nodes: None,
    }
}

#[test]
fn nodes_elements_energy_round_trip_2d_and_3d() {
    for dims in [2, 3] {
        let rec = record(dims);
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        let written = write_run(&rec, &dir, &no_plots()).unwrap();
        assert_eq!(written.dir, dir);
        for f in ["nodes.csv", "elements.csv", "energy.csv", "summary.json"] {
            assert!(written.files.contains(&dir.join(f)), "{f} not listed");
            assert!(dir.join(f).is_file(), "{f} missing");
        }

        let (header, rows) = read(&dir.join("nodes.csv"));
        assert_eq!(header, ["t", "node", "x", "y", "z", "vx", "vy", "vz"]);
        assert_eq!(rows.len(), N_SAMPLES * 3);
        for (i, s) in rec.samples.iter().enumerate() {
            for (p, name) in rec.point_names.iter().enumerate() {
                let row = &rows[i * 3 + p];
                assert_eq!(num(&row[0]).to_bits(), s.t.to_bits());
                assert_eq!(&row[1], name);
                for c in 0..3 {
                    let (x, v) = if c < dims {
                        (s.positions[p * dims + c], s.velocities[p * dims + c])
                    } else {
                        (0.0, 0.0)
                    };
                    assert_eq!(num(&row[2 + c]).to_bits(), x.to_bits(), "{row:?}");
                    assert_eq!(num(&row[5 + c]).to_bits(), v.to_bits(), "{row:?}");
                }
            }
        }

        let (header, rows) = read(&dir.join("elements.csv"));
        assert_eq!(header, ["t", "element", "tension", "length", "strain"]);
        assert_eq!(rows.len(), N_SAMPLES * 2);
        for (i, s) in rec.samples.iter().enumerate() {
            for (k, e) in s.elements.iter().enumerate() {
                let row = &rows[i * 2 + k];
                assert_eq!(num(&row[0]), s.t);
                assert_eq!(row[1], rec.element_names[k]);
                assert_eq!(num(&row[2]).to_bits(), e.tension.to_bits());
                assert_eq!(num(&row[3]).to_bits(), e.length.to_bits());
                assert_eq!(num(&row[4]).to_bits(), e.strain.to_bits());
            }
        }

        let (header, rows) = read(&dir.join("energy.csv"));
        assert_eq!(
            header,
            ["t", "kinetic", "elastic", "gravity", "work", "total"]
        );
        assert_eq!(rows.len(), N_SAMPLES);
        for (s, row) in rec.samples.iter().zip(&rows) {
            let [t, k, e, g, w, total] = [0, 1, 2, 3, 4, 5].map(|c| num(&row[c]));
            assert_eq!(t, s.t);
            assert_eq!(k.to_bits(), s.energy.kinetic.to_bits());
            assert_eq!(e.to_bits(), s.energy.elastic.to_bits());
            assert_eq!(g.to_bits(), s.energy.gravity.to_bits());
            assert_eq!(w.to_bits(), s.work.to_bits());
            // total is kinetic + elastic + gravity − work, from the columns
            assert_eq!(total, k + e + g - w);
        }
    }
}

#[test]
fn numbers_are_shortest_round_trip_text() {
    let awkward = [
        0.0,
        -0.0,
        0.1 + 0.2,
        1.0 / 3.0,
        -2.5e-300,
        f64::MIN_POSITIVE,
        5e-324,
        f64::MAX,
        -f64::MAX,
        1e16,
        9.999999999999998e15,
        1e-5,
        9.99999e-6,
        123456.789,
        std::f64::consts::PI,
        f64::EPSILON,
    ];
    let mut bits: u64 = 0x9E37_79B9_7F4A_7C15;
    let random = (0..2000).map(|_| {
        // xorshift: arbitrary finite bit patterns
        bits ^= bits << 13;
        bits ^= bits >> 7;
        bits ^= bits << 17;
        f64::from_bits(bits)
    });
    for x in awkward.into_iter().chain(random).filter(|x| x.is_finite()) {
        let s = format_f64(x);
        let back: f64 = s.parse().unwrap();
        assert_eq!(back.to_bits(), x.to_bits(), "{x:e} written as {s}");
        assert!(s.len() <= 25, "{x:e} written as {s} ({} chars)", s.len());
        // shortest: the same significant digits as Rust's exponent form,
        // which is the shortest that round-trips
        let sig = |t: &str| {
            let m: String = t
                .split('e')
                .next()
                .unwrap()
                .chars()
                .filter(char::is_ascii_digit)
                .collect();
            m.trim_start_matches('0').trim_end_matches('0').to_string()
        };
        assert_eq!(sig(&s), sig(&format!("{x:e}")), "{x:e} written as {s}");
    }
    assert_eq!(format_f64(0.5), "0.5");
    assert_eq!(format_f64(-3.0), "-3");
    assert_eq!(format_f64(2.5e-12), "2.5e-12");
    assert_eq!(format_f64(f64::NAN), "NaN");
}
