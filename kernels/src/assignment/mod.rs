//! Exact linear assignment on the full cost matrix of two point clouds (the Earth Mover's
//! matching under the Euclidean distance), for clouds of up to [`DENSE_MAX_POINTS`] points:
//! every row scan is a straight pass over contiguous memory, in SIMD lanes.
//!
//! Where the transport is not local (a template against another shape) a sparse solver's
//! auction spends most of its time searching for columns outside its candidates, because the
//! prices vary as much as the distances and spatial bounds prune little. Up to a few thousand
//! points a plain scan of the whole row is cheaper than that search, so here it runs on the
//! dense matrix in three steps:
//!
//! 1. an epsilon-scaling forward auction in f32 (the prices only need to be close),
//! 2. Jonker-Volgenant in f64 from those prices: augmenting row reduction, then Dijkstra
//!    shortest augmenting paths for the rows still free,
//! 3. the certificate: with `u[i] = min_j (c[i][j] - v[j])` the dual is feasible over all
//!    pairs by construction, so `cost - optimum <= sum_i (c[i][m(i)] - v[m(i)] - u[i])`,
//!    computed in one more pass (zero up to rounding for the Jonker-Volgenant result).
//!
//! The auction is here; `lap` holds Jonker-Volgenant's steps, `scan` the row scans both use
//! (with their AVX2 forms in `avx2`).

use rayon::prelude::*;

#[cfg(target_arch = "x86_64")]
mod avx2;
mod lap;
mod scan;
#[cfg(test)]
mod tests;

use lap::DenseLap;
use scan::{fill_row, min_two, min_two_f32};

/// Largest cloud [`solve_dense`] takes: 12 bytes per pair (f64 costs for the exact steps, an
/// f32 copy for the auction), 48 MB at 2048 points. For larger clouds a sparse solver on
/// nearest-neighbour candidates moves less memory.
pub const DENSE_MAX_POINTS: usize = 2048;
/// The auction's first epsilon as a fraction of the largest cost, its last one, and the
/// factor between phases (tuned on uniform, chair-vs-airplane and sphere-vs-box clouds).
const FIRST_EPSILON: f64 = 1.0 / 20.0;
const LAST_EPSILON: f64 = 1e-4;
const EPSILON_FACTOR: f64 = 5.0;
/// Augmenting row reduction passes (Jonker-Volgenant use two), each pushing displaced rows
/// for at most this many bids per row.
const ROW_REDUCTION_PASSES: usize = 2;
pub(super) const ROW_REDUCTION_BIDS: usize = 4;
pub(super) const NONE: u32 = u32::MAX;

/// The Euclidean distance in f64, squared components summed in this order: the callers'
/// costs must agree with it to the last bit.
#[inline]
pub fn cost(a: &[f32; 3], b: &[f32; 3]) -> f64 {
    let (dx, dy, dz) =
        (f64::from(a[0]) - f64::from(b[0]), f64::from(a[1]) - f64::from(b[1]), f64::from(a[2]) - f64::from(b[2]));
    (dx * dx + dy * dy + dz * dz).sqrt()
}

/// An optimal assignment and its certificate.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseAssignment {
    /// `matching[i]` indexes `y`; a permutation.
    pub matching: Vec<u32>,
    /// `cost - optimum <= gap`, from the dual (costs in f64; rounding is the caller's to add).
    pub gap: f64,
}

/// Costs `c[i][j] = |x[i] - y[j]|`, row-major, in f64 (as [`cost`] computes them) and f32.
struct CostMatrix {
    n: usize,
    c64: Vec<f64>,
    c32: Vec<f32>,
}

impl CostMatrix {
    fn new(x: &[[f32; 3]], y: &[[f32; 3]]) -> Self {
        let n = x.len();
        let columns: [Vec<f64>; 3] = [0, 1, 2].map(|a| y.iter().map(|q| f64::from(q[a])).collect());
        let (mut c64, mut c32) = (vec![0.0f64; n * n], vec![0.0f32; n * n]);
        c64.par_chunks_mut(n).zip(c32.par_chunks_mut(n)).zip(x).for_each(|((r64, r32), p)| {
            fill_row(r64, r32, p.map(f64::from), &columns);
        });
        CostMatrix { n, c64, c32 }
    }

    #[inline]
    pub(super) fn row(&self, i: usize) -> &[f64] {
        &self.c64[i * self.n..(i + 1) * self.n]
    }

    #[inline]
    pub(super) fn row32(&self, i: usize) -> &[f32] {
        &self.c32[i * self.n..(i + 1) * self.n]
    }
}

/// The minimum-cost bijection `x -> y` under [`cost`], with its certified gap.
///
/// # Panics
/// If the clouds differ in size or are larger than [`DENSE_MAX_POINTS`]. Coordinates must be
/// finite (the caller checks; a NaN cost would stall the auction's scans).
pub fn solve_dense(x: &[[f32; 3]], y: &[[f32; 3]]) -> DenseAssignment {
    assert_eq!(x.len(), y.len(), "solve_dense: clouds of unequal size");
    assert!(x.len() <= DENSE_MAX_POINTS, "solve_dense: {} points is more than {DENSE_MAX_POINTS}", x.len());
    if x.is_empty() {
        return DenseAssignment { matching: Vec::new(), gap: 0.0 };
    }
    let m = CostMatrix::new(x, y);
    let n = m.n;
    // All costs zero (coincident points): any permutation is optimal.
    let c_max = m.c64.iter().copied().fold(0.0, f64::max);
    if c_max == 0.0 {
        return DenseAssignment { matching: (0..n as u32).collect(), gap: 0.0 };
    }
    let mut lap = DenseLap::new(n);
    // Auction prices p are potentials v = -p.
    for (v, p) in lap.v.iter_mut().zip(auction(&m, c_max)) {
        *v = f64::from(p);
    }
    let mut free: Vec<u32> = (0..n as u32).collect();
    for _ in 0..ROW_REDUCTION_PASSES {
        lap.row_reduction(&m, &mut free);
    }
    for &i in &free {
        lap.augment(&m, i as usize);
    }
    let gap: f64 = (0..n)
        .into_par_iter()
        .map(|i| {
            let j = lap.row_match[i] as usize;
            let (u, _, _) = min_two(m.row(i), &lap.v);
            (m.row(i)[j] - lap.v[j] - u).max(0.0)
        })
        .sum();
    DenseAssignment { matching: lap.row_match, gap }
}

/// Epsilon-scaling forward auction (Gauss-Seidel) on the f32 costs; returns the potentials
/// `v = -p`. Every phase starts from an empty assignment and keeps the prices.
fn auction(m: &CostMatrix, c_max: f64) -> Vec<f32> {
    let n = m.n;
    let mut v = vec![0.0f32; n];
    let mut col_match = vec![NONE; n];
    let mut queue: Vec<u32> = Vec::with_capacity(n);
    let last = (LAST_EPSILON * c_max) as f32;
    let mut eps = ((FIRST_EPSILON * c_max) as f32).max(last);
    loop {
        col_match.fill(NONE);
        queue.clear();
        queue.extend((0..n as u32).rev());
        while let Some(i) = queue.pop() {
            let (h1, j1, h2) = min_two_f32(m.row32(i as usize), &v);
            let h2 = if h2.is_finite() { h2 } else { h1 }; // a single column
            // Raising the price by the margin plus epsilon keeps epsilon-complementary slackness.
            v[j1] -= (h2 - h1) + eps;
            let old = std::mem::replace(&mut col_match[j1], i);
            if old != NONE {
                queue.push(old);
            }
        }
        if eps <= last {
            return v;
        }
        eps = (eps / EPSILON_FACTOR as f32).max(last);
    }
}
