//! The row scans: a cost row filled from a point, and the least two reduced costs of a row.

#[cfg(target_arch = "x86_64")]
use super::avx2;

/// One row of costs from `p` to the columns (coordinates by axis), in f64 and f32: the
/// operations of [`cost`](super::cost) in its order, so the same bits.
pub(super) fn fill_row(r64: &mut [f64], r32: &mut [f32], p: [f64; 3], columns: &[Vec<f64>; 3]) {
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
pub(super) fn min_two(row: &[f64], v: &[f64]) -> (f64, usize, f64) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { avx2::min_two_f64(row, v) };
    }
    min_two_scalar(row, v)
}

/// [`min_two`] on f32 values.
pub(super) fn min_two_f32(row: &[f32], v: &[f32]) -> (f32, usize, f32) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { avx2::min_two_f32(row, v) };
    }
    min_two_scalar(row, v)
}

/// The portable [`min_two`], also the tail of the SIMD ones.
pub(super) fn min_two_scalar<T: Copy + PartialOrd + std::ops::Sub<Output = T> + Infinite>(
    row: &[T],
    v: &[T],
) -> (T, usize, T) {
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

pub(super) trait Infinite {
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
pub(super) fn merge_lanes<T: Copy + PartialOrd>(
    lanes: impl Iterator<Item = (T, usize, T)>,
    init: (T, usize, T),
) -> (T, usize, T) {
    lanes.fold(init, |(h1, j1, h2), (a1, aj, a2)| {
        let lower = |a: T, b: T| if a < b { a } else { b };
        if a1 < h1 || (a1 == h1 && aj < j1) { (a1, aj, lower(a2, h1)) } else { (h1, j1, lower(h2, a1)) }
    })
}
