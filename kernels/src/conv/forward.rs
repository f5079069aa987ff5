//! The forward: blocks of output voxels times chunks of output channels, summed in registers
//! over taps and input channels.

use rayon::prelude::*;

#[cfg(target_arch = "x86_64")]
use super::avx512;
use super::geometry::Geometry;
use super::layout::{Layout, from_rows, padded_rows};
use super::simd::{LANES, Lanes, fma, lanes, padded_to_lanes};
use super::weights::{Taps, WeightLayout, relayout_weight};

/// Output voxels computed together in the forward, sharing each weight vector loaded (with two
/// chunks of output channels: 12 accumulators of the 16 AVX2 registers).
const VOXELS: usize = 6;
/// Output voxels blocked together in the forward, largest first: `VOXELS`, then smaller blocks
/// for what is left of a task (a lone voxel has one accumulator per chunk, and its FMAs wait
/// on each other).
const FORWARD_BLOCKS: [usize; 4] = [VOXELS, 4, 2, 1];
/// Output voxels per tile of the forward: every chunk of output channels is done for a tile
/// before the next, so that its input rows stay in cache across the chunks.
pub(super) const FORWARD_TILE: usize = 16 * VOXELS;

/// What every block of one forward call reads.
#[derive(Clone, Copy)]
pub(super) struct ForwardPass<'a> {
    /// The padded channels-last input (rows of `c` values), all items.
    pub(super) x: &'a [f32],
    /// The weight as `[taps, in, out (padded)]`.
    pub(super) wt: &'a [f32],
    /// Every tap's row offset from an output voxel's first-tap row.
    pub(super) offsets: &'a [usize],
    /// Input channels.
    pub(super) c: usize,
    /// Output channels.
    pub(super) o: usize,
    /// Output channels padded to whole chunks of `LANES` (the weight's row length).
    pub(super) o_pad: usize,
}

/// `N` output voxels (rows `rows`) times `CH` chunks of `LANES` output channels from `chunk`,
/// summed over taps and input channels in registers (`N * CH` accumulators: each broadcast
/// input value feeds `CH` FMAs and each weight vector `N`).
#[inline(always)]
fn forward_block<const N: usize, const CH: usize>(
    p: &ForwardPass<'_>,
    rows: &[usize],
    chunk: usize,
) -> [[Lanes; CH]; N] {
    let ForwardPass { x, wt, offsets, c, o_pad, .. } = *p;
    let mut acc = [[[0.0f32; LANES]; CH]; N];
    for (k, &offset) in offsets.iter().enumerate() {
        // Fixed-length rows, so that the loop over input channels needs no bounds checks.
        let xs: [&[f32]; N] = std::array::from_fn(|v| &x[(rows[v] + offset) * c..][..c]);
        let wk = &wt[k * c * o_pad..][..c * o_pad];
        for ic in 0..c {
            let w: [&Lanes; CH] = std::array::from_fn(|h| lanes(wk, ic * o_pad + chunk + h * LANES));
            for v in 0..N {
                let xv = xs[v][ic];
                for h in 0..CH {
                    fma(&mut acc[v][h], xv, w[h]);
                }
            }
        }
    }
    acc
}

/// The `N` output voxels from `v0` of a tile (rows `rows`), output channels `chunk` (and the
/// next chunk of `LANES` with `pair`), stored into the tile's `[voxels, o]` output.
#[inline(always)]
fn forward_run<const N: usize>(
    out: &mut [f32],
    p: &ForwardPass<'_>,
    rows: &[usize],
    (chunk, pair): (usize, bool),
    v0: usize,
) {
    let o = p.o;
    let mut store = |v: usize, chunk: usize, acc: &Lanes| {
        let n = LANES.min(o - chunk);
        out[(v0 + v) * o + chunk..][..n].copy_from_slice(&acc[..n]);
    };
    let rows = &rows[v0..v0 + N];
    if pair {
        let acc = forward_block::<N, 2>(p, rows, chunk);
        for (v, acc) in acc.iter().enumerate() {
            store(v, chunk, &acc[0]);
            store(v, chunk + LANES, &acc[1]);
        }
    } else {
        let acc = forward_block::<N, 1>(p, rows, chunk);
        for (v, [acc]) in acc.iter().enumerate() {
            store(v, chunk, acc);
        }
    }
}

/// Every voxel of a tile in blocks of [`FORWARD_BLOCKS`], output channels `chunk` (and the next
/// chunk of `LANES` with `pair`): `at` is `(chunk, pair)`.
#[inline(always)]
pub(super) fn forward_chunk(out: &mut [f32], p: &ForwardPass<'_>, rows: &[usize], at: (usize, bool)) {
    let mut v0 = 0;
    while v0 < rows.len() {
        let n = FORWARD_BLOCKS.into_iter().find(|&n| v0 + n <= rows.len()).unwrap_or(1);
        match n {
            VOXELS => forward_run::<VOXELS>(out, p, rows, at, v0),
            4 => forward_run::<4>(out, p, rows, at, v0),
            2 => forward_run::<2>(out, p, rows, at, v0),
            _ => forward_run::<1>(out, p, rows, at, v0),
        }
        v0 += n;
    }
}

multiversion!(
    fn forward_task(out: &mut [f32], p: &ForwardPass<'_>, rows: &[usize]) {
        // out: [voxels, o] for the output voxels whose first-tap rows (into all of x) are `rows`.
        let (o, o_pad) = (p.o, p.o_pad);
        for (t, rows) in rows.chunks(FORWARD_TILE).enumerate() {
            let out = &mut out[t * FORWARD_TILE * o..][..rows.len() * o];
            // Pairs of chunks (the last one alone when their number is odd), then voxels in blocks.
            for chunk in (0..o_pad).step_by(2 * LANES) {
                forward_chunk(out, p, rows, (chunk, chunk + LANES < o_pad));
            }
        }
    }
);

/// Voxels per parallel task: about 8 tasks per thread (so that a slow thread's work is taken
/// over), whole blocks, and at least one tile's worth where there are few voxels, so that a
/// large weight is reused across many blocks.
fn task_voxels(voxels: usize) -> usize {
    let share = voxels.div_ceil(8 * rayon::current_num_threads());
    share.div_ceil(VOXELS).max(FORWARD_TILE / VOXELS / 2) * VOXELS
}

/// The convolution. `x`: `[batch, in, d, h, w]` (or `[batch, d, h, w, in]` channels-last),
/// `weight`: `[out, in, kd, kh, kw]`; returns `[batch, out, do, ho, wo]` (or `[batch, do, ho,
/// wo, out]`): x and the output in `layout`.
///
/// # Panics
/// When the slice lengths do not match `g` (callers validate shapes first).
pub fn forward(g: &Geometry, layout: Layout, x: &[f32], weight: &[f32]) -> Vec<f32> {
    let (nx, nw, _) = g.lengths().expect("valid geometry");
    assert_eq!((x.len(), weight.len()), (nx, nw), "conv3d forward: slice lengths");
    forward_laid_out(g, layout, x, &relayout_weight(g, weight, WeightLayout::InOut, Taps::AsIs))
}

/// [`forward`] with the weight already in [`WeightLayout::InOut`].
pub(super) fn forward_laid_out(g: &Geometry, layout: Layout, x: &[f32], wt: &[f32]) -> Vec<f32> {
    let (c, o) = (g.in_channels, g.out_channels);
    let xp = padded_rows(x, layout, g.x_volume(), g.padding, c);
    // Every output voxel's first-tap row in all of x: tasks may span items (at 4^3 an item
    // has too few voxels to reuse the weight).
    let (item_rows, offsets) = (g.output_rows(), g.tap_offsets());
    let item = g.padded().iter().product::<usize>();
    let rows: Vec<usize> = (0..g.batch).flat_map(|b| item_rows.iter().map(move |r| r + b * item)).collect();
    let task = task_voxels(rows.len());
    let pass = ForwardPass { x: &xp, wt, offsets: &offsets, c, o, o_pad: padded_to_lanes(o) };
    let mut out = vec![0.0f32; rows.len() * o];
    out.par_chunks_mut(task * o).zip(rows.par_chunks(task)).for_each(|(out, rows)| {
        #[cfg(target_arch = "x86_64")]
        if avx512::available() {
            // SAFETY: the CPU has AVX-512F.
            return unsafe { avx512::forward_task(out, &pass, rows) };
        }
        forward_task(out, &pass, rows);
    });
    from_rows(out, layout, g.out_volume(), o)
}
