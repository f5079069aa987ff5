//! The solver against brute force, its scans against the scalar ones.

use super::lap::second_best;
use super::scan::{min_two, min_two_f32, min_two_scalar};
use super::*;

/// A deterministic cloud in the unit cube (xorshift).
fn cloud(n: usize, seed: u64) -> Vec<[f32; 3]> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 40) as f32 / (1u64 << 24) as f32
    };
    (0..n).map(|_| [next(), next(), next()]).collect()
}

/// The SIMD scans against the scalar one, ties and lengths that leave a tail included.
#[test]
fn min_two_matches_scalar_scan() {
    for n in [1, 2, 3, 5, 8, 9, 31, 64, 100] {
        let x = cloud(n, n as u64);
        let row: Vec<f64> = x.iter().map(|p| f64::from(p[0])).collect();
        let v: Vec<f64> = x.iter().map(|p| f64::from(p[1]) * 0.5).collect();
        assert_eq!(min_two(&row, &v), min_two_scalar(&row, &v), "n={n}");
        let (r32, v32): (Vec<f32>, Vec<f32>) = row.iter().zip(&v).map(|(&a, &b)| (a as f32, b as f32)).unzip();
        assert_eq!(min_two_f32(&r32, &v32), min_two_scalar(&r32, &v32), "n={n}");
        // Ties: a coarse grid of values, the least one repeated.
        let coarse: Vec<f64> = row.iter().map(|a| (a * 4.0).floor()).collect();
        let zero = vec![0.0; n];
        let (h1, j1, h2) = min_two(&coarse, &zero);
        assert_eq!((h1, j1, h2), min_two_scalar(&coarse, &zero), "ties n={n}");
        assert_eq!(j1, coarse.iter().position(|&a| a == h1).unwrap());
    }
}

#[test]
fn naive_second_least() {
    let row = [3.0, 1.0, 1.0, 0.5, 2.0];
    let v = [0.0; 5];
    assert_eq!(min_two_scalar(&row, &v), (0.5, 3, 1.0));
    assert_eq!(second_best(&row, &v, 3), 1);
    assert_eq!(min_two_scalar(&[2.0], &[0.5]), (1.5, 0, f64::INFINITY));
}

/// Every permutation of up to 7 points: the least cost, and a zero certificate.
#[test]
fn brute_force_small() {
    fn best(x: &[[f32; 3]], y: &[[f32; 3]], used: &mut Vec<bool>, i: usize) -> f64 {
        if i == x.len() {
            return 0.0;
        }
        let mut b = f64::INFINITY;
        for j in 0..y.len() {
            if !used[j] {
                used[j] = true;
                b = b.min(cost(&x[i], &y[j]) + best(x, y, used, i + 1));
                used[j] = false;
            }
        }
        b
    }
    for n in 1..=7 {
        for seed in 0..6 {
            let (x, y) = (cloud(n, 10 + seed), cloud(n, 20 + seed));
            let a = solve_dense(&x, &y);
            let mut seen = vec![false; n];
            a.matching.iter().for_each(|&j| seen[j as usize] = true);
            assert!(seen.iter().all(|&s| s), "n={n}: not a permutation");
            let total: f64 = a.matching.iter().enumerate().map(|(i, &j)| cost(&x[i], &y[j as usize])).sum();
            let optimum = best(&x, &y, &mut vec![false; n], 0);
            assert!((total - optimum).abs() <= 1e-12, "n={n} seed={seed}: {total} vs {optimum}");
            assert!(a.gap <= 1e-12, "n={n}: gap {}", a.gap);
        }
    }
    // Coincident points: every cost is zero.
    let a = solve_dense(&[[0.5; 3]; 4], &[[0.5; 3]; 4]);
    assert_eq!((a.matching, a.gap), (vec![0, 1, 2, 3], 0.0));
}
