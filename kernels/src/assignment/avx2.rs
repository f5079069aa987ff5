//! The row scans on AVX2: four f64 or eight f32 lanes per step, merged in column order so that
//! ties resolve as in the scalar scans.

use std::arch::x86_64::*;

use super::lap::Step;
use super::scan::{Infinite, merge_lanes, min_two_scalar};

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

/// The lap's `relax`: keys and predecessors blended where `h < key`, and the least key
/// above -inf tracked per lane (the first column on ties, as the scalar scan).
#[target_feature(enable = "avx2")]
pub(super) fn relax(step: Step<'_>, key: &mut [f64], pred: &mut [f64]) -> (f64, usize) {
    let Step { row, v, offset, i } = step;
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
            let live = _mm256_and_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(new, ninf), _mm256_cmp_pd::<_CMP_LT_OQ>(new, best));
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
    super::lap::relax_scalar(step, key, pred, body, head)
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
