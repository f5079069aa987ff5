//! The input gradient: at stride 1 a forward with the kernel flipped; at larger strides every
//! voxel of x gathers from the output voxels whose windows cover it, so that its sums stay in
//! registers and slabs of x are independent.

use rayon::prelude::*;

#[cfg(target_arch = "x86_64")]
use super::avx512;
use super::forward::forward_laid_out;
use super::geometry::{Axes, Geometry};
use super::layout::{Layout, from_rows, padded_rows};
use super::simd::{LANES, Lanes, fma, lanes, padded_to_lanes};
use super::weights::{Taps, WeightLayout, relayout_weight};

/// Voxels of x's gradient blocked together along w, largest first: 6 (12 accumulators with
/// two chunks of channels), then 2 for what is left of a run, then 1.
const X_BLOCKS: [usize; 3] = [6, 2, 1];

/// The (tap, output coordinate) pairs of a block's first voxel along z, y and x.
pub(super) type Pairs<'a> = [&'a [(usize, usize)]; 3];

/// What every block of one item's strided input gradient reads.
#[derive(Clone, Copy)]
pub(super) struct Gather<'a> {
    /// The item's output gradient, `[do, ho, wo, o]`.
    pub(super) grad: &'a [f32],
    /// The weight as `[taps, out, in (padded)]`.
    pub(super) wt: &'a [f32],
    /// The pairs covering each coordinate of x, per axis.
    pub(super) axes: &'a Axes,
    pub(super) g: &'a Geometry,
    /// Input channels padded to whole chunks of `LANES` (the row length of x's gradient).
    pub(super) c_pad: usize,
}

/// `N` x voxels along w, `stride` apart, whose windows along w are the same taps at output
/// columns `ox[v] = ox[0] + v` (the x pairs are the first voxel's), times `CH` chunks of input
/// channels from `chunk`: `N * CH` accumulators, each gradient value feeding `CH` FMAs and
/// each weight vector `N`.
#[inline(always)]
pub(super) fn input_grad_block<const N: usize, const CH: usize>(
    p: &Gather<'_>,
    [zpairs, ypairs, xpairs]: Pairs<'_>,
    chunk: usize,
) -> [[Lanes; CH]; N] {
    let Gather { grad, wt, g, c_pad, .. } = *p;
    let o = g.out_channels;
    let [_, oh, ow] = g.output().expect("valid geometry");
    let [_, kh, kw] = g.kernel;
    let mut acc = [[[0.0f32; LANES]; CH]; N];
    for &(a, oz) in zpairs {
        for &(b, oy) in ypairs {
            for &(c, ox) in xpairs {
                let k = (a * kh + b) * kw + c;
                let gs = &grad[((oz * oh + oy) * ow + ox) * o..][..N * o];
                let wk = &wt[k * o * c_pad..][..o * c_pad];
                for oc in 0..o {
                    let w: [&Lanes; CH] = std::array::from_fn(|h| lanes(wk, oc * c_pad + chunk + h * LANES));
                    for v in 0..N {
                        let gv = gs[v * o + oc];
                        for h in 0..CH {
                            fma(&mut acc[v][h], gv, w[h]);
                        }
                    }
                }
            }
        }
    }
    acc
}

/// One block of `N` voxels from `x0`, `stride` apart along w at row `y`, over every chunk of
/// channels (two at a time), stored into the slab `gx`.
#[inline(always)]
fn input_grad_run<const N: usize>(gx: &mut [f32], p: &Gather<'_>, pairs: Pairs<'_>, (x0, y): (usize, usize)) {
    let (w, s, c_pad) = (p.g.input[2], p.g.stride[2], p.c_pad);
    let mut store = |v: usize, chunk: usize, acc: &Lanes| {
        gx[(y * w + x0 + v * s) * c_pad + chunk..][..LANES].copy_from_slice(acc);
    };
    for chunk in (0..c_pad).step_by(2 * LANES) {
        if chunk + LANES < c_pad {
            let acc = input_grad_block::<N, 2>(p, pairs, chunk);
            for (v, acc) in acc.iter().enumerate() {
                store(v, chunk, &acc[0]);
                store(v, chunk + LANES, &acc[1]);
            }
        } else {
            let acc = input_grad_block::<N, 1>(p, pairs, chunk);
            for (v, [acc]) in acc.iter().enumerate() {
                store(v, chunk, acc);
            }
        }
    }
}

/// How [`input_grad_slab_with`] computes a block of `N` voxels over every chunk of channels:
/// [`input_grad_run`] on 8-lane arrays, or on AVX-512 registers.
pub(super) trait GatherRun {
    /// The block of `N` voxels from `at = (x0, y)` with the first voxel's `pairs`, into `gx`.
    ///
    /// # Safety
    /// The CPU must have the features the implementation uses.
    unsafe fn run<const N: usize>(gx: &mut [f32], p: &Gather<'_>, pairs: Pairs<'_>, at: (usize, usize));
}

/// The 8-lane blocks.
struct Narrow;

impl GatherRun for Narrow {
    #[inline(always)]
    unsafe fn run<const N: usize>(gx: &mut [f32], p: &Gather<'_>, pairs: Pairs<'_>, at: (usize, usize)) {
        input_grad_run::<N>(gx, p, pairs, at)
    }
}

multiversion!(
    fn input_grad_slab(gx: &mut [f32], z: usize, p: &Gather<'_>) {
        // SAFETY: the 8-lane blocks need no CPU feature.
        unsafe { input_grad_slab_with::<Narrow>(gx, z, p) }
    }
);

/// One `[h, w, c_pad]` slab of x's gradient, blocks computed by `R`.
///
/// # Safety
/// The CPU must have the features `R` uses.
#[inline(always)]
pub(super) unsafe fn input_grad_slab_with<R: GatherRun>(gx: &mut [f32], z: usize, p: &Gather<'_>) {
    // gx: the [h, w, c_pad] slab of x's gradient at depth z of one item; p.grad: the item's
    // [do, ho, wo, o].
    let (g, axes) = (p.g, p.axes);
    let [h, w] = [g.input[1], g.input[2]];
    let s = g.stride[2];
    let pairs = |axis: usize, i: usize| {
        let (starts, pairs) = &axes[axis];
        &pairs[starts[i]..starts[i + 1]]
    };
    // A block of `n` voxels `s` apart from x0, none done yet, is regular when each reads the
    // same taps as the first, one output column further on.
    let regular = |x0: usize, n: usize, done: &[bool]| {
        let first = pairs(2, x0);
        x0 + s * (n - 1) < w
            && (1..n).all(|v| {
                let other = pairs(2, x0 + v * s);
                !done[x0 + v * s]
                    && other.len() == first.len()
                    && other.iter().zip(first).all(|(a, b)| a.0 == b.0 && a.1 == b.1 + v)
            })
    };
    let mut done = vec![false; w];
    for y in 0..h {
        let (zp, yp) = (pairs(0, z), pairs(1, y));
        done.fill(false);
        for x0 in 0..w {
            if done[x0] {
                continue;
            }
            let n = X_BLOCKS.into_iter().find(|&n| regular(x0, n, &done)).unwrap_or(1);
            let at = [zp, yp, pairs(2, x0)];
            match n {
                // SAFETY: the caller's CPU has what `R` uses.
                6 => unsafe { R::run::<6>(gx, p, at, (x0, y)) },
                2 => unsafe { R::run::<2>(gx, p, at, (x0, y)) },
                _ => unsafe { R::run::<1>(gx, p, at, (x0, y)) },
            }
            for v in 0..n {
                done[x0 + v * s] = true;
            }
        }
    }
}

/// The gradient of [`forward`](super::forward())'s output with respect to x, given the output's
/// gradient `grad` (`[batch, out, do, ho, wo]`); returns `[batch, in, d, h, w]`, both in
/// `layout`. This is also the transposed convolution of `grad` (with `weight` read as `[in_t,
/// out_t, k]` = `[out, in, k]`).
///
/// # Panics
/// When the slice lengths do not match `g` (callers validate shapes first).
pub fn input_grad(g: &Geometry, layout: Layout, weight: &[f32], grad: &[f32]) -> Vec<f32> {
    let out_size = g.output().expect("valid geometry");
    let (_, nw, ng) = g.lengths().expect("valid geometry");
    assert_eq!((weight.len(), grad.len()), (nw, ng), "conv3d input_grad: slice lengths");
    if g.stride == [1; 3] && (0..3).all(|i| g.padding[i] < g.kernel[i]) {
        return flipped_forward(g, layout, weight, grad);
    }
    let (c, o) = (g.in_channels, g.out_channels);
    let c_pad = padded_to_lanes(c);
    let grad_cl = padded_rows(grad, layout, g.out_volume(), [0; 3], o);
    let wt = relayout_weight(g, weight, WeightLayout::OutIn, Taps::AsIs);
    let axes: Axes = [0, 1, 2].map(|i| g.covering(i));
    let [d, h, w] = g.input;
    let item_grad = out_size.iter().product::<usize>() * o;
    let mut gx = vec![0.0f32; g.batch * d * h * w * c_pad];
    // One task per (item, z) slab of x: batch 1 (inference through a transposed convolution)
    // uses every thread too.
    gx.par_chunks_mut(h * w * c_pad).enumerate().for_each(|(task, gx)| {
        let (b, z) = (task / d, task % d);
        let p = Gather { grad: &grad_cl[b * item_grad..][..item_grad], wt: &wt, axes: &axes, g, c_pad };
        #[cfg(target_arch = "x86_64")]
        if avx512::available() {
            // SAFETY: the CPU has AVX-512F.
            return unsafe { avx512::input_grad_slab(gx, z, &p) };
        }
        input_grad_slab(gx, z, &p);
    });
    from_rows(gx, layout, g.x_volume(), c_pad)
}

/// The input gradient at stride 1 (and padding below the kernel): a convolution of `grad` with
/// the kernel flipped and in/out swapped, padded by `kernel - 1 - padding`, so that the
/// forward's blocking over output voxels (any run of them, not only voxels a stride apart)
/// serves it.
fn flipped_forward(g: &Geometry, layout: Layout, weight: &[f32], grad: &[f32]) -> Vec<f32> {
    let flipped = Geometry {
        batch: g.batch,
        in_channels: g.out_channels,
        out_channels: g.in_channels,
        input: g.output().expect("valid geometry"),
        kernel: g.kernel,
        stride: [1; 3],
        padding: [0, 1, 2].map(|i| g.kernel[i] - 1 - g.padding[i]),
    };
    // The flipped convolution's own forward layout, `[taps, its in = o, its out = c]`.
    let wt = relayout_weight(g, weight, WeightLayout::OutIn, Taps::Flipped);
    forward_laid_out(&flipped, layout, grad, &wt)
}
