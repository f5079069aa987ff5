//! burn's `[out, in, kd, kh, kw]` weight in the kernels' layouts and back.

use rayon::prelude::*;

use super::geometry::Geometry;
use super::simd::padded_to_lanes;

/// The kernels' weight layouts: per tap, a matrix with one channel kind's values contiguous
/// (and padded to whole SIMD chunks).
#[derive(Clone, Copy)]
pub(super) enum WeightLayout {
    /// `[taps, in, out (padded)]`, the forward's.
    InOut,
    /// `[taps, out, in (padded)]`, the input gradient's.
    OutIn,
}

/// Whether taps keep their order or are mirrored (a convolution's adjoint at stride 1).
#[derive(Clone, Copy, PartialEq)]
pub(super) enum Taps {
    AsIs,
    Flipped,
}

/// Calls `f(out, in, tap, index)` for every weight value, `index` its place in burn's
/// `[out, in, kd, kh, kw]` layout.
pub(super) fn for_each_weight(g: &Geometry, mut f: impl FnMut(usize, usize, usize, usize)) {
    let (c, taps) = (g.in_channels, g.taps());
    for oc in 0..g.out_channels {
        for ic in 0..c {
            for k in 0..taps {
                f(oc, ic, k, (oc * c + ic) * taps + k);
            }
        }
    }
}

/// burn's `[out, in, kd, kh, kw]` weight in one of the kernels' layouts. This runs on every
/// call, so it is threaded and written in the output's order: one task per thread, each a run
/// of taps, because a task per tap would read every cache line of the weight once per tap for
/// one value, and writing in the weight's order would touch a new cache line on every store.
pub(super) fn relayout_weight(g: &Geometry, weight: &[f32], layout: WeightLayout, taps_order: Taps) -> Vec<f32> {
    let (c, o, taps) = (g.in_channels, g.out_channels, g.taps());
    let (rows, cols) = match layout {
        WeightLayout::InOut => (c, o),
        WeightLayout::OutIn => (o, c),
    };
    let cols_pad = padded_to_lanes(cols);
    let tap_len = rows * cols_pad;
    let mut out = vec![0.0f32; taps * tap_len];
    let per_task = taps.div_ceil(rayon::current_num_threads());
    out.par_chunks_mut(per_task * tap_len).enumerate().for_each(|(t, out)| {
        let first = t * per_task;
        // Row by row: each tap's row fills whole cache lines, and the weight is read as one run
        // of taps per (out, in) pair, neighbouring runs in turn.
        for r in 0..rows {
            for col in 0..cols {
                let (oc, ic) = match layout {
                    WeightLayout::InOut => (col, r),
                    WeightLayout::OutIn => (r, col),
                };
                let src = &weight[(oc * c + ic) * taps..][..taps];
                for (j, out) in out.chunks_exact_mut(tap_len).enumerate() {
                    let k = first + j;
                    out[r * cols_pad + col] = src[if taps_order == Taps::Flipped { taps - 1 - k } else { k }];
                }
            }
        }
    });
    out
}
