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

use rayon::prelude::*;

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
const ROW_REDUCTION_BIDS: usize = 4;
const NONE: u32 = u32::MAX;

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
    fn row(&self, i: usize) -> &[f64] {
        &self.c64[i * self.n..(i + 1) * self.n]
    }

    #[inline]
    fn row32(&self, i: usize) -> &[f32] {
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

/// Jonker-Volgenant's state on the dense matrix. Dual feasibility holds between the steps:
/// `c[i][j] - u[i] - v[j] >= 0` for every pair, with equality on the matching, where
/// `u[i] = c[i][m(i)] - v[m(i)]` (kept implicit).
struct DenseLap {
    v: Vec<f64>,
    row_match: Vec<u32>,
    col_match: Vec<u32>,
    // Dijkstra scratch: tentative distances, final ones, predecessor rows (as f64, to blend
    // in the same lanes), the columns done.
    key: Vec<f64>,
    dist: Vec<f64>,
    pred: Vec<f64>,
    done: Vec<u32>,
}

impl DenseLap {
    fn new(n: usize) -> Self {
        DenseLap {
            v: vec![0.0; n],
            row_match: vec![NONE; n],
            col_match: vec![NONE; n],
            key: vec![0.0; n],
            dist: vec![0.0; n],
            pred: vec![0.0; n],
            done: Vec::with_capacity(n),
        }
    }

    /// One pass of augmenting row reduction (an auction with zero increment) over `free`,
    /// which becomes the rows left free.
    fn row_reduction(&mut self, m: &CostMatrix, free: &mut Vec<u32>) {
        let (mut k, mut nfree, mut steps) = (0, 0, 0);
        let (prv, max_steps) = (free.len(), ROW_REDUCTION_BIDS * m.n);
        while k < prv {
            let mut i = free[k] as usize;
            k += 1;
            loop {
                steps += 1;
                let (h1, mut j, h2) = min_two(m.row(i), &self.v);
                let h2 = if h2.is_finite() { h2 } else { h1 };
                if h1 < h2 {
                    self.v[j] -= h2 - h1;
                } else if self.col_match[j] != NONE {
                    // A tie: the other best column, which may be free.
                    j = second_best(m.row(i), &self.v, j);
                }
                let displaced = self.col_match[j];
                if displaced != NONE {
                    self.row_match[displaced as usize] = NONE;
                }
                self.row_match[i] = j as u32;
                self.col_match[j] = i as u32;
                if displaced == NONE {
                    break;
                }
                if h1 < h2 && steps < max_steps {
                    i = displaced as usize;
                    continue;
                }
                free[nfree] = displaced;
                nfree += 1;
                break;
            }
        }
        free.truncate(nfree);
    }

    /// Dijkstra shortest augmenting path from the free row `f` over all columns. `key[j]` is
    /// column `j`'s tentative distance, -inf once it is done (its distance then in `dist`), so
    /// that one SIMD pass per step relaxes the row just reached and finds the next column.
    fn augment(&mut self, m: &CostMatrix, f: usize) {
        let (key, pred, dist, done) = (&mut self.key, &mut self.pred, &mut self.dist, &mut self.done);
        done.clear();
        pred.fill(f as f64);
        key.fill(f64::INFINITY);
        // From f: h = c[f][j] - v[j] (the offset u[f] is the same for every column).
        let (mut min, mut j1) = relax(m.row(f), &self.v, 0.0, key, pred, f as f64);
        let end = loop {
            dist[j1] = min;
            key[j1] = f64::NEG_INFINITY;
            done.push(j1 as u32);
            let i = self.col_match[j1];
            if i == NONE {
                break j1;
            }
            let row = m.row(i as usize);
            // Reduced costs through i: h = c[i][j] - v[j] - u[i] + min, tight on (i, j1).
            let offset = row[j1] - self.v[j1] - min;
            (min, j1) = relax(row, &self.v, offset, key, pred, f64::from(i));
        };
        // Potentials of the columns done keep the reduced costs non-negative and the new
        // matching tight.
        for &j in done.iter() {
            let j = j as usize;
            self.v[j] += dist[j] - min;
        }
        let mut j = end;
        loop {
            let i = pred[j] as usize;
            self.col_match[j] = i as u32;
            let next = std::mem::replace(&mut self.row_match[i], j as u32);
            if i == f {
                break;
            }
            j = next as usize;
        }
    }
}

/// One Dijkstra step over all columns: where `h = row[j] - v[j] - offset` improves `key[j]`
/// it takes it, with predecessor `i`; returns the least key above -inf and its column.
fn relax(row: &[f64], v: &[f64], offset: f64, key: &mut [f64], pred: &mut [f64], i: f64) -> (f64, usize) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { avx2::relax(row, v, offset, key, pred, i) };
    }
    relax_scalar(row, v, offset, key, pred, i, 0, (f64::INFINITY, 0))
}

/// [`relax`] from column `from` on, continuing the least `(key, column)` found before it.
#[allow(clippy::too_many_arguments)]
fn relax_scalar(
    row: &[f64],
    v: &[f64],
    offset: f64,
    key: &mut [f64],
    pred: &mut [f64],
    i: f64,
    from: usize,
    mut best: (f64, usize),
) -> (f64, usize) {
    for j in from..row.len() {
        let h = row[j] - v[j] - offset;
        if h < key[j] {
            key[j] = h;
            pred[j] = i;
        }
        if key[j] > f64::NEG_INFINITY && key[j] < best.0 {
            best = (key[j], j);
        }
    }
    best
}

/// The column other than `j1` of least `row[j] - v[j]`.
fn second_best(row: &[f64], v: &[f64], j1: usize) -> usize {
    let mut best = (f64::INFINITY, j1);
    for (j, (&c, &vj)) in row.iter().zip(v).enumerate() {
        let h = c - vj;
        if j != j1 && h < best.0 {
            best = (h, j);
        }
    }
    best.1
}

/// One row of costs from `p` to the columns (coordinates by axis), in f64 and f32: the
/// operations of [`cost`] in its order, so the same bits.
fn fill_row(r64: &mut [f64], r32: &mut [f32], p: [f64; 3], columns: &[Vec<f64>; 3]) {
    #[inline(always)]
    fn body(r64: &mut [f64], r32: &mut [f32], p: [f64; 3], [xs, ys, zs]: &[Vec<f64>; 3]) {
        let coordinates = xs.iter().zip(ys).zip(zs);
        for ((c64, c32), ((&qx, &qy), &qz)) in r64.iter_mut().zip(r32.iter_mut()).zip(coordinates) {
            let (dx, dy, dz) = (p[0] - qx, p[1] - qy, p[2] - qz);
            *c64 = (dx * dx + dy * dy + dz * dz).sqrt();
            *c32 = *c64 as f32;
        }
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[target_feature(enable = "avx2")]
        fn avx2(r64: &mut [f64], r32: &mut [f32], p: [f64; 3], columns: &[Vec<f64>; 3]) {
            body(r64, r32, p, columns)
        }
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { avx2(r64, r32, p, columns) };
    }
    body(r64, r32, p, columns)
}

/// `(h1, j1, h2)`: the least value `h = row[j] - v[j]`, its column, and the second least
/// value (equal to `h1` on a tie; +inf for a single column).
fn min_two(row: &[f64], v: &[f64]) -> (f64, usize, f64) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { avx2::min_two_f64(row, v) };
    }
    min_two_scalar(row, v)
}

/// [`min_two`] on f32 values.
fn min_two_f32(row: &[f32], v: &[f32]) -> (f32, usize, f32) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { avx2::min_two_f32(row, v) };
    }
    min_two_scalar(row, v)
}

/// The portable [`min_two`], also the tail of the SIMD ones.
fn min_two_scalar<T: Copy + PartialOrd + std::ops::Sub<Output = T> + Infinite>(row: &[T], v: &[T]) -> (T, usize, T) {
    let (mut h1, mut j1, mut h2) = (T::INFINITY, 0, T::INFINITY);
    for (j, (&c, &vj)) in row.iter().zip(v).enumerate() {
        let h = c - vj;
        if h < h2 {
            if h < h1 {
                (h2, h1, j1) = (h1, h, j);
            } else {
                h2 = h;
            }
        }
    }
    (h1, j1, h2)
}

trait Infinite {
    const INFINITY: Self;
}

impl Infinite for f32 {
    const INFINITY: f32 = f32::INFINITY;
}

impl Infinite for f64 {
    const INFINITY: f64 = f64::INFINITY;
}

/// Merges per-lane `(least, column, second least)` into one, lanes in column order so that
/// ties keep the lowest column as the scalar scan does.
fn merge_lanes<T: Copy + PartialOrd>(lanes: impl Iterator<Item = (T, usize, T)>, init: (T, usize, T)) -> (T, usize, T) {
    lanes.fold(init, |(h1, j1, h2), (a1, aj, a2)| {
        let lower = |a: T, b: T| if a < b { a } else { b };
        if a1 < h1 || (a1 == h1 && aj < j1) { (a1, aj, lower(a2, h1)) } else { (h1, j1, lower(h2, a1)) }
    })
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    use super::{Infinite, merge_lanes, min_two_scalar};

    /// Per lane: `h = row - v`, then `h2 = min(h2, max(h1, h))`, `h1 = min(h1, h)`, and the
    /// column of `h1` where `h < h1` (strictly, so a lane keeps its first column on ties).
    #[target_feature(enable = "avx2")]
    pub(super) fn min_two_f64(row: &[f64], v: &[f64]) -> (f64, usize, f64) {
        const L: usize = 4;
        let n = row.len().min(v.len());
        let body = n / L * L;
        let (mut a1, mut a2, mut aj) = ([f64::INFINITY; L], [f64::INFINITY; L], [0.0f64; L]);
        // SAFETY: every load reads `L` values below `body <= n`; stores go to local arrays.
        unsafe {
            let (mut h1, mut h2, mut jj) =
                (_mm256_set1_pd(f64::INFINITY), _mm256_set1_pd(f64::INFINITY), _mm256_setzero_pd());
            let (mut idx, step) = (_mm256_setr_pd(0.0, 1.0, 2.0, 3.0), _mm256_set1_pd(L as f64));
            for k in (0..body).step_by(L) {
                let h = _mm256_sub_pd(_mm256_loadu_pd(row.as_ptr().add(k)), _mm256_loadu_pd(v.as_ptr().add(k)));
                let lt = _mm256_cmp_pd::<_CMP_LT_OQ>(h, h1);
                h2 = _mm256_min_pd(h2, _mm256_max_pd(h1, h));
                h1 = _mm256_min_pd(h1, h);
                jj = _mm256_blendv_pd(jj, idx, lt);
                idx = _mm256_add_pd(idx, step);
            }
            _mm256_storeu_pd(a1.as_mut_ptr(), h1);
            _mm256_storeu_pd(a2.as_mut_ptr(), h2);
            _mm256_storeu_pd(aj.as_mut_ptr(), jj);
        }
        finish(row, v, body, (0..L).map(|l| (a1[l], aj[l] as usize, a2[l])))
    }

    /// [`super::relax`]: keys and predecessors blended where `h < key`, and the least key
    /// above -inf tracked per lane (the first column on ties, as the scalar scan).
    #[target_feature(enable = "avx2")]
    pub(super) fn relax(
        row: &[f64],
        v: &[f64],
        offset: f64,
        key: &mut [f64],
        pred: &mut [f64],
        i: f64,
    ) -> (f64, usize) {
        const L: usize = 4;
        let n = row.len().min(v.len()).min(key.len()).min(pred.len());
        let body = n / L * L;
        let (mut a1, mut aj) = ([f64::INFINITY; L], [0.0f64; L]);
        // SAFETY: every load and store touches `L` values below `body <= n` of slices of at
        // least `n` values; the final stores go to local arrays.
        unsafe {
            let (off, row_i, ninf) = (_mm256_set1_pd(offset), _mm256_set1_pd(i), _mm256_set1_pd(f64::NEG_INFINITY));
            let (mut best, mut bj) = (_mm256_set1_pd(f64::INFINITY), _mm256_setzero_pd());
            let (mut idx, step) = (_mm256_setr_pd(0.0, 1.0, 2.0, 3.0), _mm256_set1_pd(L as f64));
            for k in (0..body).step_by(L) {
                let h = _mm256_sub_pd(
                    _mm256_sub_pd(_mm256_loadu_pd(row.as_ptr().add(k)), _mm256_loadu_pd(v.as_ptr().add(k))),
                    off,
                );
                let kp = key.as_mut_ptr().add(k);
                let pp = pred.as_mut_ptr().add(k);
                let old = _mm256_loadu_pd(kp);
                let better = _mm256_cmp_pd::<_CMP_LT_OQ>(h, old);
                let new = _mm256_blendv_pd(old, h, better);
                _mm256_storeu_pd(kp, new);
                _mm256_storeu_pd(pp, _mm256_blendv_pd(_mm256_loadu_pd(pp), row_i, better));
                let live =
                    _mm256_and_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(new, ninf), _mm256_cmp_pd::<_CMP_LT_OQ>(new, best));
                best = _mm256_blendv_pd(best, new, live);
                bj = _mm256_blendv_pd(bj, idx, live);
                idx = _mm256_add_pd(idx, step);
            }
            _mm256_storeu_pd(a1.as_mut_ptr(), best);
            _mm256_storeu_pd(aj.as_mut_ptr(), bj);
        }
        // Lanes in column order: the least key, the lowest column on ties.
        let head = (0..L).fold((f64::INFINITY, 0usize), |(b, bj), l| {
            let j = aj[l] as usize;
            if a1[l] < b || (a1[l] == b && j < bj) { (a1[l], j) } else { (b, bj) }
        });
        super::relax_scalar(row, v, offset, key, pred, i, body, head)
    }

    /// [`min_two_f64`] on f32, eight lanes, the columns as i32.
    #[target_feature(enable = "avx2")]
    pub(super) fn min_two_f32(row: &[f32], v: &[f32]) -> (f32, usize, f32) {
        const L: usize = 8;
        let n = row.len().min(v.len());
        let body = n / L * L;
        let (mut a1, mut a2, mut aj) = ([f32::INFINITY; L], [f32::INFINITY; L], [0i32; L]);
        // SAFETY: every load reads `L` values below `body <= n`; stores go to local arrays.
        unsafe {
            let (mut h1, mut h2, mut jj) =
                (_mm256_set1_ps(f32::INFINITY), _mm256_set1_ps(f32::INFINITY), _mm256_setzero_si256());
            let (mut idx, step) = (_mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7), _mm256_set1_epi32(L as i32));
            for k in (0..body).step_by(L) {
                let h = _mm256_sub_ps(_mm256_loadu_ps(row.as_ptr().add(k)), _mm256_loadu_ps(v.as_ptr().add(k)));
                let lt = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(h, h1));
                h2 = _mm256_min_ps(h2, _mm256_max_ps(h1, h));
                h1 = _mm256_min_ps(h1, h);
                jj = _mm256_blendv_epi8(jj, idx, lt);
                idx = _mm256_add_epi32(idx, step);
            }
            _mm256_storeu_ps(a1.as_mut_ptr(), h1);
            _mm256_storeu_ps(a2.as_mut_ptr(), h2);
            _mm256_storeu_si256(aj.as_mut_ptr().cast(), jj);
        }
        finish(row, v, body, (0..L).map(|l| (a1[l], aj[l] as usize, a2[l])))
    }

    /// The lanes merged, then the columns past the last full vector.
    fn finish<T: Copy + PartialOrd + std::ops::Sub<Output = T> + Infinite>(
        row: &[T],
        v: &[T],
        body: usize,
        lanes: impl Iterator<Item = (T, usize, T)>,
    ) -> (T, usize, T) {
        let head = merge_lanes(lanes, (T::INFINITY, 0, T::INFINITY));
        let (t1, tj, t2) = min_two_scalar(&row[body..], &v[body..]);
        merge_lanes(std::iter::once((t1, tj + body, t2)), head)
    }
}

#[cfg(test)]
mod tests {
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
}
