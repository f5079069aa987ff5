//! The kernels' blocks on 16-lane AVX-512 registers. On a core with full-width 512-bit FMA
//! units (AMD Zen 5, Intel server cores) one `vfmadd` here does the work of two 8-lane ones, and
//! the 32 registers hold twice the accumulators. Same sums, same order per output value, as the
//! 8-lane blocks, so results do not depend on the path taken.

use std::arch::x86_64::*;
use std::sync::atomic::{AtomicBool, Ordering};

use super::{Axes, FORWARD_TILE, GatherRun, Geometry, LANES, TILE, forward_chunk, input_grad_slab_with, weight_chunk};

/// Off in tests that check the 8-lane path on a CPU that has AVX-512.
static ALLOWED: AtomicBool = AtomicBool::new(true);

/// Whether the kernels take the AVX-512 path (the CPU has it and tests have not turned it off).
pub(super) fn available() -> bool {
    ALLOWED.load(Ordering::Relaxed) && std::arch::is_x86_feature_detected!("avx512f")
}

/// Turns the AVX-512 path off (or back on) for the whole process.
#[cfg(test)]
pub(super) fn allow(on: bool) {
    ALLOWED.store(on, Ordering::Relaxed);
}

/// 16 lanes of output channels.
const WIDE: usize = 16;
/// Output voxels per block with two registers of channels (16 accumulators: with 24, LLVM
/// spilled them to the stack and the layers at 8^3 and 16^3 took twice as long) and with one
/// (16), then smaller blocks for the rest of a tile.
const PAIR_BLOCKS: [usize; 4] = [8, 4, 2, 1];
const SINGLE_BLOCKS: [usize; 4] = [16, 4, 2, 1];

#[inline(always)]
fn wide(s: &[f32], at: usize) -> &[f32; WIDE] {
    s[at..at + WIDE].try_into().expect("WIDE values")
}

/// `N` output voxels times `CH` registers of 16 output channels from `chunk`, summed over taps
/// and input channels.
#[inline(always)]
unsafe fn block<const N: usize, const CH: usize>(
    x: &[f32],
    wt: &[f32],
    rows: &[usize],
    offsets: &[usize],
    c: usize,
    o_pad: usize,
    chunk: usize,
) -> [[__m512; CH]; N] {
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
#[allow(clippy::too_many_arguments)]
#[inline(always)]
unsafe fn run<const N: usize, const CH: usize>(
    out: &mut [f32],
    x: &[f32],
    wt: &[f32],
    rows: &[usize],
    offsets: &[usize],
    (c, o): (usize, usize),
    chunk: usize,
    v0: usize,
) {
    let o_pad = o.div_ceil(LANES) * LANES;
    // SAFETY: the caller runs with AVX-512F.
    let acc = unsafe { block::<N, CH>(x, wt, &rows[v0..v0 + N], offsets, c, o_pad, chunk) };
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
#[allow(clippy::too_many_arguments)]
#[inline(always)]
unsafe fn tile<const CH: usize, const BIG: usize>(
    out: &mut [f32],
    x: &[f32],
    wt: &[f32],
    rows: &[usize],
    offsets: &[usize],
    co: (usize, usize),
    chunk: usize,
    sizes: [usize; 4],
) {
    let mut v0 = 0;
    while v0 < rows.len() {
        let n = sizes.into_iter().find(|&n| v0 + n <= rows.len()).unwrap_or(1);
        // SAFETY: the caller runs with AVX-512F.
        unsafe {
            match n {
                4 => run::<4, CH>(out, x, wt, rows, offsets, co, chunk, v0),
                2 => run::<2, CH>(out, x, wt, rows, offsets, co, chunk, v0),
                1 => run::<1, CH>(out, x, wt, rows, offsets, co, chunk, v0),
                _ => run::<BIG, CH>(out, x, wt, rows, offsets, co, chunk, v0),
            }
        }
        v0 += n;
    }
}

/// [`super::forward_task`] on 16-lane registers: channels 32 at a time, then 16, and a last
/// 8 on the 8-lane blocks.
///
/// # Safety
/// The CPU must have AVX-512F ([`available`]).
#[target_feature(enable = "avx512f,avx2,fma")]
pub(super) unsafe fn forward_task(
    out: &mut [f32],
    x: &[f32],
    wt: &[f32],
    rows: &[usize],
    offsets: &[usize],
    c: usize,
    o: usize,
) {
    let o_pad = o.div_ceil(LANES) * LANES;
    for (t, rows) in rows.chunks(FORWARD_TILE).enumerate() {
        let out = &mut out[t * FORWARD_TILE * o..][..rows.len() * o];
        let mut chunk = 0;
        while chunk < o_pad {
            // SAFETY: this function runs with AVX-512F.
            unsafe {
                if chunk + 2 * WIDE <= o_pad {
                    tile::<2, 8>(out, x, wt, rows, offsets, (c, o), chunk, PAIR_BLOCKS);
                    chunk += 2 * WIDE;
                } else if chunk + WIDE <= o_pad {
                    tile::<1, 16>(out, x, wt, rows, offsets, (c, o), chunk, SINGLE_BLOCKS);
                    chunk += WIDE;
                } else {
                    forward_chunk(out, x, wt, rows, offsets, (c, o), (chunk, false));
                    chunk += LANES;
                }
            }
        }
    }
}

/// Input channels per weight-gradient block with two registers of output channels (16
/// accumulators) and with one (16), then smaller blocks.
const PAIR_CHANNELS: [usize; 4] = [8, 4, 2, 1];
const SINGLE_CHANNELS: [usize; 4] = [16, 4, 2, 1];

/// `N` input channels from `ic` times `CH` registers of 16 output channels from `chunk` of tap
/// `k`, summed over the tile's output voxels, then added to `out` (`[taps, in, out (padded)]`):
/// the same sums in the same order as [`super::weight_block`].
#[allow(clippy::too_many_arguments)]
#[inline(always)]
unsafe fn weight_block<const N: usize, const CH: usize>(
    out: &mut [f32],
    x: &[f32],
    grad: &[f32],
    rows: &[usize],
    (k, offset): (usize, usize),
    c: usize,
    o_pad: usize,
    ic: usize,
    chunk: usize,
) {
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
#[allow(clippy::too_many_arguments)]
#[inline(always)]
unsafe fn weight_channels<const CH: usize, const BIG: usize>(
    out: &mut [f32],
    x: &[f32],
    grad: &[f32],
    rows: &[usize],
    tap: (usize, usize),
    (c, o_pad): (usize, usize),
    chunk: usize,
    sizes: [usize; 4],
) {
    let mut ic = 0;
    while ic < c {
        let n = sizes.into_iter().find(|&n| ic + n <= c).unwrap_or(1);
        // SAFETY: the caller runs with AVX-512F.
        unsafe {
            match n {
                4 => weight_block::<4, CH>(out, x, grad, rows, tap, c, o_pad, ic, chunk),
                2 => weight_block::<2, CH>(out, x, grad, rows, tap, c, o_pad, ic, chunk),
                1 => weight_block::<1, CH>(out, x, grad, rows, tap, c, o_pad, ic, chunk),
                _ => weight_block::<BIG, CH>(out, x, grad, rows, tap, c, o_pad, ic, chunk),
            }
        }
        ic += n;
    }
}

/// [`super::weight_grad_item`] on 16-lane registers: output channels 32 at a time, then 16,
/// and a last 8 on the 8-lane blocks.
///
/// # Safety
/// The CPU must have AVX-512F ([`available`]).
#[target_feature(enable = "avx512f,avx2,fma")]
pub(super) unsafe fn weight_grad_item(
    acc: &mut [f32],
    x: &[f32],
    grad: &[f32],
    rows: &[usize],
    offsets: &[usize],
    c: usize,
    o_pad: usize,
) {
    for (t, tile) in rows.chunks(TILE).enumerate() {
        let grad = &grad[t * TILE * o_pad..][..tile.len() * o_pad];
        for (k, &offset) in offsets.iter().enumerate() {
            let tap = (k, offset);
            let mut chunk = 0;
            while chunk < o_pad {
                // SAFETY: this function runs with AVX-512F.
                unsafe {
                    if chunk + 2 * WIDE <= o_pad {
                        weight_channels::<2, 8>(acc, x, grad, tile, tap, (c, o_pad), chunk, PAIR_CHANNELS);
                        chunk += 2 * WIDE;
                    } else if chunk + WIDE <= o_pad {
                        weight_channels::<1, 16>(acc, x, grad, tile, tap, (c, o_pad), chunk, SINGLE_CHANNELS);
                        chunk += WIDE;
                    } else {
                        // The last chunk of 8 (`chunk + LANES == o_pad`): the 8-lane blocks.
                        weight_chunk(acc, x, grad, tile, tap, (c, o_pad), chunk);
                        chunk += LANES;
                    }
                }
            }
        }
    }
}

/// [`super::input_grad_block`] on 16-lane registers: `N` x voxels `stride` apart times `CH`
/// registers of input channels from `chunk`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
unsafe fn gather_block<const N: usize, const CH: usize>(
    grad: &[f32],
    wt: &[f32],
    [zpairs, ypairs, xpairs]: [&[(usize, usize)]; 3],
    g: &Geometry,
    c_pad: usize,
    chunk: usize,
) -> [[__m512; CH]; N] {
    let o = g.out_channels;
    let [_, oh, ow] = g.output().expect("valid geometry");
    let [_, kh, kw] = g.kernel;
    // SAFETY (the intrinsics): the caller runs with AVX-512F; `wide` returns 16 in-bounds values.
    unsafe {
        let mut acc = [[_mm512_setzero_ps(); CH]; N];
        for &(a, oz) in zpairs {
            for &(b, oy) in ypairs {
                for &(c, ox) in xpairs {
                    let k = (a * kh + b) * kw + c;
                    let gs = &grad[((oz * oh + oy) * ow + ox) * o..][..N * o];
                    let wk = &wt[k * o * c_pad..][..o * c_pad];
                    for oc in 0..o {
                        let w: [__m512; CH] =
                            std::array::from_fn(|h| _mm512_loadu_ps(wide(wk, oc * c_pad + chunk + h * WIDE).as_ptr()));
                        for v in 0..N {
                            let gv = _mm512_set1_ps(gs[v * o + oc]);
                            for h in 0..CH {
                                acc[v][h] = _mm512_fmadd_ps(gv, w[h], acc[v][h]);
                            }
                        }
                    }
                }
            }
        }
        acc
    }
}

/// The strided input gradient's blocks on 16-lane registers: channels 32 at a time, then 16,
/// and a last 8 on the 8-lane blocks.
struct Wide;

impl GatherRun for Wide {
    #[inline(always)]
    unsafe fn run<const N: usize>(
        gx: &mut [f32],
        grad: &[f32],
        wt: &[f32],
        pairs: [&[(usize, usize)]; 3],
        g: &Geometry,
        c_pad: usize,
        (x0, y): (usize, usize),
    ) {
        let (w, s) = (g.input[2], g.stride[2]);
        let at = |v: usize, chunk: usize| (y * w + x0 + v * s) * c_pad + chunk;
        let mut chunk = 0;
        // SAFETY: the caller runs with AVX-512F; every store is 16 (or 8) values in bounds.
        unsafe {
            while chunk < c_pad {
                if chunk + 2 * WIDE <= c_pad {
                    for (v, acc) in gather_block::<N, 2>(grad, wt, pairs, g, c_pad, chunk).iter().enumerate() {
                        for (h, acc) in acc.iter().enumerate() {
                            _mm512_storeu_ps(gx[at(v, chunk + h * WIDE)..][..WIDE].as_mut_ptr(), *acc);
                        }
                    }
                    chunk += 2 * WIDE;
                } else if chunk + WIDE <= c_pad {
                    for (v, [acc]) in gather_block::<N, 1>(grad, wt, pairs, g, c_pad, chunk).iter().enumerate() {
                        _mm512_storeu_ps(gx[at(v, chunk)..][..WIDE].as_mut_ptr(), *acc);
                    }
                    chunk += WIDE;
                } else {
                    let [zp, yp, xp] = pairs;
                    let acc = super::input_grad_block::<N, 1>(grad, wt, zp, yp, xp, g, c_pad, chunk);
                    for (v, [acc]) in acc.iter().enumerate() {
                        gx[at(v, chunk)..][..LANES].copy_from_slice(acc);
                    }
                    chunk += LANES;
                }
            }
        }
    }
}

/// [`super::input_grad_slab`] on 16-lane registers.
///
/// # Safety
/// The CPU must have AVX-512F ([`available`]).
#[target_feature(enable = "avx512f,avx2,fma")]
pub(super) unsafe fn input_grad_slab(
    gx: &mut [f32],
    z: usize,
    grad: &[f32],
    wt: &[f32],
    axes: &Axes,
    g: &Geometry,
    c_pad: usize,
) {
    // SAFETY: this function runs with AVX-512F.
    unsafe { input_grad_slab_with::<Wide>(gx, z, grad, wt, axes, g, c_pad) }
}
