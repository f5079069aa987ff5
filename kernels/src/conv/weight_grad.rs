//! The weight gradient: per tap, blocks of input channels times chunks of output channels,
//! summed in registers over a tile of output voxels.

use rayon::prelude::*;

#[cfg(target_arch = "x86_64")]
use super::avx512;
use super::geometry::Geometry;
use super::layout::{Layout, padded_rows};
use super::simd::{LANES, fma, lanes, padded_to_lanes};
use super::weights::for_each_weight;

/// Input channels accumulated together in the weight gradient, sharing each gradient vector.
const CHANNELS: usize = 4;
/// Output voxels per tile of the weight gradient.
pub(super) const TILE: usize = 64;

/// What every block of one item's (or one tile's) weight gradient reads.
#[derive(Clone, Copy)]
pub(super) struct WeightSums<'a> {
    /// One item's padded channels-last input, rows of `c` values.
    pub(super) x: &'a [f32],
    /// The output gradient of the voxels `rows`, `[voxels, o_pad]`.
    pub(super) grad: &'a [f32],
    /// The output voxels' first-tap rows in x.
    pub(super) rows: &'a [usize],
    /// Every tap's row offset from an output voxel's first-tap row.
    pub(super) offsets: &'a [usize],
    /// Input channels.
    pub(super) c: usize,
    /// Output channels padded to whole chunks of `LANES` (the gradient's row length).
    pub(super) o_pad: usize,
}

impl<'a> WeightSums<'a> {
    /// The share of the voxels `rows[from..from + len]`.
    #[inline(always)]
    pub(super) fn tile(&self, from: usize, len: usize) -> WeightSums<'a> {
        WeightSums {
            grad: &self.grad[from * self.o_pad..][..len * self.o_pad],
            rows: &self.rows[from..][..len],
            ..*self
        }
    }
}

/// `N` input channels from `ic` times `CH` chunks of `LANES` output channels from `chunk` of
/// tap `k`, summed over the output voxels in registers, then added to `out` (`[taps, in,
/// out (padded)]`).
#[inline(always)]
fn weight_block<const N: usize, const CH: usize>(
    out: &mut [f32],
    s: &WeightSums<'_>,
    (k, offset): (usize, usize),
    (ic, chunk): (usize, usize),
) {
    let WeightSums { x, grad, rows, c, o_pad, .. } = *s;
    let mut acc = [[[0.0f32; LANES]; CH]; N];
    for (z, &row) in rows.iter().enumerate() {
        let gz = &grad[z * o_pad + chunk..][..CH * LANES];
        let xs = &x[(row + offset) * c + ic..][..N];
        for i in 0..N {
            for h in 0..CH {
                fma(&mut acc[i][h], xs[i], lanes(gz, h * LANES));
            }
        }
    }
    for (i, sums) in acc.iter().enumerate() {
        for (h, s) in sums.iter().enumerate() {
            let at = (k * c + ic + i) * o_pad + chunk + h * LANES;
            for (o, s) in out[at..at + LANES].iter_mut().zip(s) {
                *o += s;
            }
        }
    }
}

multiversion!(
    fn weight_grad_item(acc: &mut [f32], s: &WeightSums<'_>) {
        // acc: [taps, in, out (padded)].
        // Tiles of output voxels, so that their gradient rows stay in L1 across the taps.
        for (t, tile) in s.rows.chunks(TILE).enumerate() {
            weight_grad_tile(acc, &s.tile(t * TILE, tile.len()));
        }
    }
);

#[inline(always)]
fn weight_grad_tile(acc: &mut [f32], s: &WeightSums<'_>) {
    for (k, &offset) in s.offsets.iter().enumerate() {
        // Pairs of chunks (the last one alone when their number is odd).
        for chunk in (0..s.o_pad).step_by(2 * LANES) {
            weight_chunk(acc, s, (k, offset), chunk);
        }
    }
}

/// Every input channel of tap `tap` (its index and offset) in blocks of [`CHANNELS`] (then one
/// by one), output channels `chunk` and, when there is one, the next chunk of `LANES`.
#[inline(always)]
pub(super) fn weight_chunk(acc: &mut [f32], s: &WeightSums<'_>, tap: (usize, usize), chunk: usize) {
    let (c, o_pad) = (s.c, s.o_pad);
    let pair = chunk + LANES < o_pad;
    let mut ic = 0;
    while ic + CHANNELS <= c {
        if pair {
            weight_block::<CHANNELS, 2>(acc, s, tap, (ic, chunk));
        } else {
            weight_block::<CHANNELS, 1>(acc, s, tap, (ic, chunk));
        }
        ic += CHANNELS;
    }
    while ic < c {
        for chunk in (chunk..o_pad.min(chunk + 2 * LANES)).step_by(LANES) {
            weight_block::<1, 1>(acc, s, tap, (ic, chunk));
        }
        ic += 1;
    }
}

/// The gradient of [`forward`](super::forward())'s output with respect to the weight, given x and
/// the output's gradient `grad`, both in `layout`; returns `[out, in, kd, kh, kw]`.
///
/// # Panics
/// When the slice lengths do not match `g` (callers validate shapes first).
pub fn weight_grad(g: &Geometry, layout: Layout, x: &[f32], grad: &[f32]) -> Vec<f32> {
    let out_size = g.output().expect("valid geometry");
    let (nx, nw, ng) = g.lengths().expect("valid geometry");
    assert_eq!((x.len(), grad.len()), (nx, ng), "conv3d weight_grad: slice lengths");
    let (c, o, taps) = (g.in_channels, g.out_channels, g.taps());
    let o_pad = padded_to_lanes(o);
    let xp = padded_rows(x, layout, g.x_volume(), g.padding, c);
    let grad_cl = padded_rows(grad, layout, g.out_volume(), [0; 3], o_pad);
    let (rows, offsets) = (g.output_rows(), g.tap_offsets());
    let item_padded = g.padded().iter().product::<usize>() * c;
    let item_grad = out_size.iter().product::<usize>() * o_pad;
    let len = taps * c * o_pad;
    // Per-task sums, added at the end: items are independent.
    let acc = xp
        .par_chunks(item_padded)
        .zip(grad_cl.par_chunks(item_grad))
        .fold(
            || vec![0.0f32; len],
            |mut acc, (x, grad)| {
                let item = WeightSums { x, grad, rows: &rows, offsets: &offsets, c, o_pad };
                #[cfg(target_arch = "x86_64")]
                if avx512::available() {
                    // SAFETY: the CPU has AVX-512F.
                    unsafe { avx512::weight_grad_item(&mut acc, &item) };
                    return acc;
                }
                weight_grad_item(&mut acc, &item);
                acc
            },
        )
        .reduce(
            || vec![0.0f32; len],
            |mut a, b| {
                a.iter_mut().zip(&b).for_each(|(a, b)| *a += b);
                a
            },
        );
    let mut out = vec![0.0f32; nw];
    for_each_weight(g, |oc, ic, k, at| out[at] = acc[(k * c + ic) * o_pad + oc]);
    out
}
