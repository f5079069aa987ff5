//! [`forward()`](super::super::forward())'s blocks on 16-lane registers.

use std::arch::x86_64::*;

use super::super::forward::{FORWARD_TILE, ForwardPass, forward_chunk};
use super::super::simd::LANES;
use super::{WIDE, wide};

/// Output voxels per block with two registers of channels (16 accumulators: more make LLVM
/// spill them to the stack) and with one (16), then smaller blocks for the rest of a tile.
const PAIR_BLOCKS: [usize; 4] = [8, 4, 2, 1];
const SINGLE_BLOCKS: [usize; 4] = [16, 4, 2, 1];

/// `N` output voxels times `CH` registers of 16 output channels from `chunk`, summed over taps
/// and input channels.
#[inline(always)]
unsafe fn block<const N: usize, const CH: usize>(
    p: &ForwardPass<'_>,
    rows: &[usize],
    chunk: usize,
) -> [[__m512; CH]; N] {
    let ForwardPass { x, wt, offsets, c, o_pad, .. } = *p;
    // SAFETY (the intrinsics): the caller runs with AVX-512F; `wide` returns 16 in-bounds values.
    unsafe {
        let mut acc = [[_mm512_setzero_ps(); CH]; N];
        for (k, &offset) in offsets.iter().enumerate() {
            let xs: [&[f32]; N] = std::array::from_fn(|v| &x[(rows[v] + offset) * c..][..c]);
            let wk = &wt[k * c * o_pad..][..c * o_pad];
            for ic in 0..c {
                let w: [__m512; CH] =
                    std::array::from_fn(|h| _mm512_loadu_ps(wide(wk, ic * o_pad + chunk + h * WIDE).as_ptr()));
                for v in 0..N {
                    let xv = _mm512_set1_ps(xs[v][ic]);
                    for h in 0..CH {
                        acc[v][h] = _mm512_fmadd_ps(xv, w[h], acc[v][h]);
                    }
                }
            }
        }
        acc
    }
}

/// [`block`] for the `N` voxels from `v0` of a tile, stored into its `[voxels, o]` output.
#[inline(always)]
unsafe fn run<const N: usize, const CH: usize>(
    out: &mut [f32],
    p: &ForwardPass<'_>,
    rows: &[usize],
    chunk: usize,
    v0: usize,
) {
    let o = p.o;
    // SAFETY: the caller runs with AVX-512F.
    let acc = unsafe { block::<N, CH>(p, &rows[v0..v0 + N], chunk) };
    for (v, acc) in acc.iter().enumerate() {
        for (h, acc) in acc.iter().enumerate() {
            let at = chunk + h * WIDE;
            let mut sums = [0.0f32; WIDE];
            // SAFETY: `sums` holds 16 values.
            unsafe { _mm512_storeu_ps(sums.as_mut_ptr(), *acc) };
            let n = WIDE.min(o - at);
            out[(v0 + v) * o + at..][..n].copy_from_slice(&sums[..n]);
        }
    }
}

/// The blocks of `N` voxels (largest of `sizes` that fits) over one tile, `CH` registers of
/// channels from `chunk`.
#[inline(always)]
unsafe fn tile<const CH: usize, const BIG: usize>(
    out: &mut [f32],
    p: &ForwardPass<'_>,
    rows: &[usize],
    chunk: usize,
    sizes: [usize; 4],
) {
    let mut v0 = 0;
    while v0 < rows.len() {
        let n = sizes.into_iter().find(|&n| v0 + n <= rows.len()).unwrap_or(1);
        // SAFETY: the caller runs with AVX-512F.
        unsafe {
            match n {
                4 => run::<4, CH>(out, p, rows, chunk, v0),
                2 => run::<2, CH>(out, p, rows, chunk, v0),
                1 => run::<1, CH>(out, p, rows, chunk, v0),
                _ => run::<BIG, CH>(out, p, rows, chunk, v0),
            }
        }
        v0 += n;
    }
}

/// The forward's task on 16-lane registers: channels 32 at a time, then 16, and a last 8 on
/// the 8-lane blocks.
///
/// # Safety
/// The CPU must have AVX-512F ([`super::available`]).
#[target_feature(enable = "avx512f,avx2,fma")]
pub(in super::super) unsafe fn forward_task(out: &mut [f32], p: &ForwardPass<'_>, rows: &[usize]) {
    let (o, o_pad) = (p.o, p.o_pad);
    for (t, rows) in rows.chunks(FORWARD_TILE).enumerate() {
        let out = &mut out[t * FORWARD_TILE * o..][..rows.len() * o];
        let mut chunk = 0;
        while chunk < o_pad {
            // SAFETY: this function runs with AVX-512F.
            unsafe {
                if chunk + 2 * WIDE <= o_pad {
                    tile::<2, 8>(out, p, rows, chunk, PAIR_BLOCKS);
                    chunk += 2 * WIDE;
                } else if chunk + WIDE <= o_pad {
                    tile::<1, 16>(out, p, rows, chunk, SINGLE_BLOCKS);
                    chunk += WIDE;
                } else {
                    forward_chunk(out, p, rows, (chunk, false));
                    chunk += LANES;
                }
            }
        }
    }
}
