//! RCM ordering and banded LU against a dense solve.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

use tros_runtime::statics::{rcm, sparse_solve, BandedLu, LinearError};

/// xorshift64*: deterministic pseudo-random numbers for the tests.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (x >> 11) as f64 / (1u64 << 53) as f64
    }
    fn shuffle(&mut self, v: &mut [usize]) {
        for i in (1..v.len()).rev() {
            let j = (self.next() * (i + 1) as f64) as usize % (i + 1);
            v.swap(i, j);
        }
    }
}

/// Dense Gaussian elimination with partial pivoting (the reference).
fn dense_solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for k in 0..n {
        let p = (k..n)
            .max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs()))
            .unwrap();
        a.swap(k, p);
        b.swap(k, p);
        for i in k + 1..n {
            let l = a[i][k] / a[k][k];
            for j in k..n {
                a[i][j] -= l * a[k][j];
            }
            b[i] -= l * b[k];
        }
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|j| a[i][j] * x[j]).sum();
        x[i] = (b[i] - s) / a[i][i];
    }
    x
}

fn bandwidth(perm: &[usize], edges: &[(usize, usize)]) -> usize {
    let mut inv = vec![0; perm.len()];
    for (new, &old) in perm.iter().enumerate() {
        inv[old] = new;
    }
    edges
        .iter()
        .map(|&(i, j)| inv[i].abs_diff(inv[j]))
        .max()
        .unwrap_or(0)
}

/// A random nonsymmetric matrix with the structure of a band of half-width
/// 3, its unknowns scrambled by a random permutation (so the given
/// numbering has a bandwidth near n). Small diagonal: partial pivoting has
/// to swap rows. The sparse solve must agree with a dense solve.
#[test]
fn rcm_banded_lu_matches_dense_solve() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    for &n in &[1usize, 2, 7, 200] {
        let mut scramble: Vec<usize> = (0..n).collect();
        rng.shuffle(&mut scramble);
        let mut entries = Vec::new();
        for i in 0..n {
            for j in i.saturating_sub(3)..(i + 4).min(n) {
                let v = if i == j {
                    0.05 * (rng.next() - 0.5)
                } else {
                    2.0 * rng.next() - 1.0
                };
                entries.push((scramble[i], scramble[j], v));
            }
            // A duplicate, to check they add up.
            entries.push((scramble[i], scramble[i], 0.01));
        }
        let mut dense = vec![vec![0.0; n]; n];
        for &(i, j, v) in &entries {
            dense[i][j] += v;
        }
        let b: Vec<f64> = (0..n).map(|_| rng.next() - 0.5).collect();
        let x = sparse_solve(n, &mut entries.clone(), &b).expect("nonsingular");
        let x_ref = dense_solve(dense.clone(), b.clone());
        let scale = x_ref.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        for i in 0..n {
            assert!(
                (x[i] - x_ref[i]).abs() < 1e-9 * scale,
                "n {n}, x[{i}] {} vs {}",
                x[i],
                x_ref[i]
            );
        }
        // And the residual is small.
        for i in 0..n {
            let r: f64 = (0..n).map(|j| dense[i][j] * x[j]).sum::<f64>() - b[i];
            assert!(r.abs() < 1e-10 * scale, "residual {r:e}");
        }
        if n == 200 {
            let edges: Vec<(usize, usize)> = entries.iter().map(|e| (e.0, e.1)).collect();
            let perm = rcm(n, edges.iter().copied());
            let before = bandwidth(&(0..n).collect::<Vec<_>>(), &edges);
            let after = bandwidth(&perm, &edges);
            eprintln!("bandwidth scrambled {before}, after RCM {after}");
            assert!(after <= 6, "RCM bandwidth {after}");
            assert!(before > 100);
        }
    }
}

/// RCM on a scrambled 8×50 grid graph gives a bandwidth of the order of the
/// short side, and is a permutation.
#[test]
fn rcm_on_a_grid() {
    let (w, h) = (8usize, 50usize);
    let n = w * h;
    let mut rng = Rng(42);
    let mut s: Vec<usize> = (0..n).collect();
    rng.shuffle(&mut s);
    let mut edges = Vec::new();
    for r in 0..h {
        for c in 0..w {
            let i = r * w + c;
            if c + 1 < w {
                edges.push((s[i], s[i + 1]));
            }
            if r + 1 < h {
                edges.push((s[i], s[i + w]));
            }
        }
    }
    let perm = rcm(n, edges.iter().copied());
    let mut sorted = perm.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, (0..n).collect::<Vec<_>>());
    let bw = bandwidth(&perm, &edges);
    eprintln!("grid 8x50 RCM bandwidth {bw}");
    assert!(bw <= 2 * w, "bandwidth {bw}");
}

/// A structurally or numerically singular matrix is reported, with the
/// unknown in the caller's numbering.
#[test]
fn singular_is_reported() {
    // Unknown 2 appears in no entry.
    let mut e = vec![
        (0, 0, 2.0),
        (0, 1, 1.0),
        (1, 0, 1.0),
        (1, 1, 3.0),
        (3, 3, 1.0),
    ];
    assert_eq!(
        sparse_solve(4, &mut e, &[1.0; 4]),
        Err(LinearError::Singular { unknown: 2 })
    );
    // Rank-deficient 2×2.
    let mut lu = BandedLu::new(2, 1, 1);
    lu.add(0, 0, 1.0);
    lu.add(0, 1, 2.0);
    lu.add(1, 0, 2.0);
    lu.add(1, 1, 4.0);
    assert_eq!(lu.factorize(), Err(1));
}
