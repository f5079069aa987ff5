//! [`weight_grad()`](super::super::weight_grad())'s blocks on 16-lane registers.

use std::arch::x86_64::*;

use super::super::simd::LANES;
use super::super::weight_grad::{TILE, WeightSums, weight_chunk};
use super::{WIDE, wide};

/// Input channels per weight-gradient block with two registers of output channels (16
/// accumulators) and with one (16), then smaller blocks.
const PAIR_CHANNELS: [usize; 4] = [8, 4, 2, 1];
const SINGLE_CHANNELS: [usize; 4] = [16, 4, 2, 1];

/// `N` input channels from `ic` times `CH` registers of 16 output channels from `chunk` of tap
/// `k`, summed over the tile's output voxels, then added to `out` (`[taps, in, out (padded)]`):
/// the same sums in the same order as the 8-lane blocks.
#[inline(always)]
unsafe fn weight_block<const N: usize, const CH: usize>(
    out: &mut [f32],
    s: &WeightSums<'_>,
    (k, offset): (usize, usize),
    (ic, chunk): (usize, usize),
) {
    let WeightSums { x, grad, rows, c, o_pad, .. } = *s;
    // SAFETY (the intrinsics): the caller runs with AVX-512F; `wide` returns 16 in-bounds values.
    unsafe {
        let mut acc = [[_mm512_setzero_ps(); CH]; N];
        for (z, &row) in rows.iter().enumerate() {
            let gz: [__m512; CH] =
                std::array::from_fn(|h| _mm512_loadu_ps(wide(grad, z * o_pad + chunk + h * WIDE).as_ptr()));
            let xs = &x[(row + offset) * c + ic..][..N];
            for i in 0..N {
                let xv = _mm512_set1_ps(xs[i]);
                for h in 0..CH {
                    acc[i][h] = _mm512_fmadd_ps(xv, gz[h], acc[i][h]);
                }
            }
        }
        for (i, sums) in acc.iter().enumerate() {
            for (h, s) in sums.iter().enumerate() {
                let at = (k * c + ic + i) * o_pad + chunk + h * WIDE;
                let dst = &mut out[at..at + WIDE];
                _mm512_storeu_ps(dst.as_mut_ptr(), _mm512_add_ps(_mm512_loadu_ps(dst.as_ptr()), *s));
            }
        }
    }
}

/// Every input channel of one tap in blocks (the largest of `sizes` that fits), `CH` registers
/// of output channels from `chunk`.
#[inline(always)]
unsafe fn weight_channels<const CH: usize, const BIG: usize>(
    out: &mut [f32],
    s: &WeightSums<'_>,
    tap: (usize, usize),
    chunk: usize,
    sizes: [usize; 4],
) {
    let c = s.c;
    let mut ic = 0;
    while ic < c {
        let n = sizes.into_iter().find(|&n| ic + n <= c).unwrap_or(1);
        // SAFETY: the caller runs with AVX-512F.
        unsafe {
            match n {
                4 => weight_block::<4, CH>(out, s, tap, (ic, chunk)),
                2 => weight_block::<2, CH>(out, s, tap, (ic, chunk)),
                1 => weight_block::<1, CH>(out, s, tap, (ic, chunk)),
                _ => weight_block::<BIG, CH>(out, s, tap, (ic, chunk)),
            }
        }
        ic += n;
    }
}

/// One item's weight gradient on 16-lane registers: output channels 32 at a time, then 16, and
/// a last 8 on the 8-lane blocks.
///
/// # Safety
/// The CPU must have AVX-512F ([`super::available`]).
#[target_feature(enable = "avx512f,avx2,fma")]
pub(in super::super) unsafe fn weight_grad_item(acc: &mut [f32], item: &WeightSums<'_>) {
    let o_pad = item.o_pad;
    for (t, tile) in item.rows.chunks(TILE).enumerate() {
        let s = &item.tile(t * TILE, tile.len());
        for (k, &offset) in s.offsets.iter().enumerate() {
            let tap = (k, offset);
            let mut chunk = 0;
            while chunk < o_pad {
                // SAFETY: this function runs with AVX-512F.
                unsafe {
                    if chunk + 2 * WIDE <= o_pad {
                        weight_channels::<2, 8>(acc, s, tap, chunk, PAIR_CHANNELS);
                        chunk += 2 * WIDE;
                    } else if chunk + WIDE <= o_pad {
                        weight_channels::<1, 16>(acc, s, tap, chunk, SINGLE_CHANNELS);
                        chunk += WIDE;
                    } else {
                        // The last chunk of 8 (`chunk + LANES == o_pad`): the 8-lane blocks.
                        weight_chunk(acc, s, tap, chunk);
                        chunk += LANES;
                    }
                }
            }
        }
    }
}
