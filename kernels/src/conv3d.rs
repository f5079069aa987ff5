//! Direct 3D convolution: forward, input gradient and weight gradient.
//!
//! `out[b, o, z] = sum_{c, k} w[o, c, k] * x[b, c, z * stride + k - padding]` (zero outside).

use std::borrow::Cow;

use rayon::prelude::*;

#[cfg(target_arch = "x86_64")]
mod avx512;

/// Sizes of one convolution. The output size per axis is `(input + 2 padding - kernel) / stride + 1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Geometry {
    pub batch: usize,
    pub in_channels: usize,
    pub out_channels: usize,
    pub input: [usize; 3],
    pub kernel: [usize; 3],
    pub stride: [usize; 3],
    pub padding: [usize; 3],
}

impl Geometry {
    /// The output's spatial size, or `None` when the kernel does not fit the padded input or a
    /// size or stride is zero.
    pub fn output(&self) -> Option<[usize; 3]> {
        let mut out = [0; 3];
        for i in 0..3 {
            let padded = self.input[i] + 2 * self.padding[i];
            if self.stride[i] == 0 || self.kernel[i] == 0 || self.input[i] == 0 || padded < self.kernel[i] {
                return None;
            }
            out[i] = (padded - self.kernel[i]) / self.stride[i] + 1;
        }
        Some(out)
    }

    fn padded(&self) -> [usize; 3] {
        [0, 1, 2].map(|i| self.input[i] + 2 * self.padding[i])
    }

    fn taps(&self) -> usize {
        self.kernel.iter().product()
    }

    /// Length of x (`[batch, in, d, h, w]`), the weight (`[out, in, kd, kh, kw]`) and the output.
    pub fn lengths(&self) -> Option<(usize, usize, usize)> {
        let out = self.output()?;
        Some((
            self.batch * self.in_channels * self.input.iter().product::<usize>(),
            self.out_channels * self.in_channels * self.taps(),
            self.batch * self.out_channels * out.iter().product::<usize>(),
        ))
    }

    /// The padded input row (voxel) of every output voxel's first tap, z-y-x order.
    fn output_rows(&self) -> Vec<usize> {
        let [od, oh, ow] = self.output().expect("valid geometry");
        let [_, hp, wp] = self.padded();
        let mut rows = Vec::with_capacity(od * oh * ow);
        for z in 0..od {
            for y in 0..oh {
                for x in 0..ow {
                    rows.push((z * self.stride[0] * hp + y * self.stride[1]) * wp + x * self.stride[2]);
                }
            }
        }
        rows
    }

    /// Row offset (in padded channels-last voxels) of every tap, z-y-x order.
    fn tap_offsets(&self) -> Vec<usize> {
        let [_, hp, wp] = self.padded();
        let [kd, kh, kw] = self.kernel;
        let mut offsets = Vec::with_capacity(self.taps());
        for a in 0..kd {
            for b in 0..kh {
                for c in 0..kw {
                    offsets.push((a * hp + b) * wp + c);
                }
            }
        }
        offsets
    }
}

/// Calls `f(out, in, tap, index)` for every weight value, `index` its place in burn's
/// `[out, in, kd, kh, kw]` layout.
fn for_each_weight(g: &Geometry, mut f: impl FnMut(usize, usize, usize, usize)) {
    let (c, taps) = (g.in_channels, g.taps());
    for oc in 0..g.out_channels {
        for ic in 0..c {
            for k in 0..taps {
                f(oc, ic, k, (oc * c + ic) * taps + k);
            }
        }
    }
}

/// The kernels' weight layouts: per tap, a matrix with one channel kind's values contiguous
/// (and padded to whole SIMD chunks).
#[derive(Clone, Copy)]
enum WeightLayout {
    /// `[taps, in, out (padded)]`, the forward's.
    InOut,
    /// `[taps, out, in (padded)]`, the input gradient's.
    OutIn,
}

/// Whether taps keep their order or are mirrored (a convolution's adjoint at stride 1).
#[derive(Clone, Copy, PartialEq)]
enum Taps {
    AsIs,
    Flipped,
}

/// burn's `[out, in, kd, kh, kw]` weight in one of the kernels' layouts (this runs on every
/// call: at batch 1 it was 15-18% of a network's inference). One task per thread, each a run of
/// taps: one task per tap read every cache line of the weight once per tap for one value, and
/// writing in the weight's order touched a new cache line on every store.
fn relayout_weight(g: &Geometry, weight: &[f32], layout: WeightLayout, taps_order: Taps) -> Vec<f32> {
    let (c, o, taps) = (g.in_channels, g.out_channels, g.taps());
    let (rows, cols) = match layout {
        WeightLayout::InOut => (c, o),
        WeightLayout::OutIn => (o, c),
    };
    let cols_pad = cols.div_ceil(LANES) * LANES;
    let tap_len = rows * cols_pad;
    let mut out = vec![0.0f32; taps * tap_len];
    let per_task = taps.div_ceil(rayon::current_num_threads());
    out.par_chunks_mut(per_task * tap_len).enumerate().for_each(|(t, out)| {
        let first = t * per_task;
        // In the output's order, row by row: each tap's row fills whole cache lines, and the
        // weight is read as one run of taps per (out, in) pair, neighbouring runs in turn.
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

/// The order of a volume's values at a kernel's boundary.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Layout {
    /// `[batch, channels, d, h, w]`, burn's and PyTorch's: converted to rows of channels and back
    /// around every kernel (a transposing pass each way).
    ChannelsFirst,
    /// `[batch, d, h, w, channels]`, the kernels' own: used as it is where no padding is needed,
    /// else copied row by row.
    ChannelsLast,
}

/// A volume as the kernels read it: `[batch, d + 2p, h + 2p, w + 2p, stride]` with `padding`
/// zeros on every side, channels `0..channels` of each row of `stride >= channels` values filled
/// (the rest zero). Borrowed when `x` is already that (channels-last, no padding, `stride ==
/// channels`).
fn padded_rows<'a>(
    x: &'a [f32],
    layout: Layout,
    batch: usize,
    channels: usize,
    size: [usize; 3],
    padding: [usize; 3],
    stride: usize,
) -> Cow<'a, [f32]> {
    if layout == Layout::ChannelsLast && padding == [0; 3] && stride == channels {
        return Cow::Borrowed(x);
    }
    let [d, h, w] = size;
    let [dp, hp, wp] = [0, 1, 2].map(|i| size[i] + 2 * padding[i]);
    let item_in = channels * d * h * w;
    let slab = hp * wp * stride;
    let mut out = vec![0.0f32; batch * dp * slab];
    // One task per padded (item, z) slab, so that batch 1 uses every thread too.
    out.par_chunks_mut(slab).enumerate().for_each(|(task, out)| {
        let (b, zp) = (task / dp, task % dp);
        if zp < padding[0] || zp >= d + padding[0] {
            return;
        }
        let (x, z) = (&x[b * item_in..][..item_in], zp - padding[0]);
        for y in 0..h {
            let row = (y + padding[1]) * wp + padding[2];
            match layout {
                Layout::ChannelsFirst => {
                    for c in 0..channels {
                        let src = &x[((c * d + z) * h + y) * w..][..w];
                        for (i, v) in src.iter().enumerate() {
                            out[(row + i) * stride + c] = *v;
                        }
                    }
                }
                Layout::ChannelsLast => {
                    let src = &x[(z * h + y) * w * channels..][..w * channels];
                    if stride == channels {
                        out[row * stride..][..w * channels].copy_from_slice(src);
                    } else {
                        for (i, v) in src.chunks_exact(channels).enumerate() {
                            out[(row + i) * stride..][..channels].copy_from_slice(v);
                        }
                    }
                }
            }
        }
    });
    Cow::Owned(out)
}

/// Rows of `stride >= channels` values (`[batch, d, h, w, stride]`, channels `0..channels` of
/// each row) in `layout`; moved as they are when that is already channels-last.
fn from_rows(x: Vec<f32>, layout: Layout, batch: usize, channels: usize, size: [usize; 3], stride: usize) -> Vec<f32> {
    let voxels = size.iter().product::<usize>();
    match layout {
        Layout::ChannelsLast if stride == channels => x,
        Layout::ChannelsLast => {
            let mut out = vec![0.0f32; batch * voxels * channels];
            out.par_chunks_mut(voxels * channels).zip(x.par_chunks(voxels * stride)).for_each(|(out, x)| {
                for (o, x) in out.chunks_exact_mut(channels).zip(x.chunks_exact(stride)) {
                    o.copy_from_slice(&x[..channels]);
                }
            });
            out
        }
        Layout::ChannelsFirst => {
            let item_in = voxels * stride;
            let mut out = vec![0.0f32; batch * channels * voxels];
            // One task per (item, channel) volume, so that batch 1 uses every thread too.
            out.par_chunks_mut(voxels).enumerate().for_each(|(task, out)| {
                let (b, c) = (task / channels, task % channels);
                let x = &x[b * item_in..][..item_in];
                for (i, v) in out.iter_mut().enumerate() {
                    *v = x[i * stride + c];
                }
            });
            out
        }
    }
}

/// SIMD width the kernels are blocked for: 8 f32 lanes (one AVX2 register); channel counts are
/// padded to a multiple of it inside.
pub(crate) const LANES: usize = 8;
/// Output voxels computed together in the forward, sharing each weight vector loaded (with two
/// chunks of output channels: 12 accumulators of the 16 AVX2 registers).
const VOXELS: usize = 6;
/// Input channels accumulated together in the weight gradient, sharing each gradient vector.
const CHANNELS: usize = 4;
/// Output voxels per tile of the weight gradient.
pub(crate) const TILE: usize = 64;

type Lanes = [f32; LANES];

#[inline(always)]
fn lanes(s: &[f32], at: usize) -> &Lanes {
    s[at..at + LANES].try_into().expect("LANES values")
}

/// `acc += a * b`, fused: one `vfmadd` per 8 lanes under AVX2 + FMA, native on aarch64 (a CPU
/// without FMA takes the slow but exact software path).
#[inline(always)]
fn fma(acc: &mut Lanes, a: f32, b: &Lanes) {
    for j in 0..LANES {
        acc[j] = a.mul_add(b[j], acc[j]);
    }
}

/// Runs `$body` compiled for AVX2 + FMA where the CPU has them, else for the baseline target.
macro_rules! multiversion {
    ($name:ident($($arg:ident: $ty:ty),*) $body:block) => {
        #[allow(clippy::too_many_arguments)]
        fn $name($($arg: $ty),*) {
            #[inline(always)]
            #[allow(clippy::too_many_arguments)]
            fn body($($arg: $ty),*) $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2,fma")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn avx2($($arg: $ty),*) {
                    body($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                    // SAFETY: the CPU supports the features `avx2` was compiled for.
                    return unsafe { avx2($($arg),*) };
                }
            }
            body($($arg),*)
        }
    };
}

/// `N` output voxels (rows `rows`) times `CH` chunks of `LANES` output channels from `chunk`,
/// summed over taps and input channels in registers (`N * CH` accumulators: each broadcast
/// input value feeds `CH` FMAs and each weight vector `N`).
#[inline(always)]
fn forward_block<const N: usize, const CH: usize>(
    x: &[f32],
    wt: &[f32],
    rows: &[usize],
    offsets: &[usize],
    c: usize,
    o_pad: usize,
    chunk: usize,
) -> [[Lanes; CH]; N] {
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

/// Output voxels blocked together in the forward, largest first: `VOXELS`, then smaller blocks
/// for what is left of a task (a lone voxel has one accumulator per chunk, and its FMAs wait
/// on each other).
const FORWARD_BLOCKS: [usize; 4] = [VOXELS, 4, 2, 1];
/// Output voxels per tile of the forward: every chunk of output channels is done for a tile
/// before the next, so that its input rows stay in cache across the chunks.
pub(crate) const FORWARD_TILE: usize = 16 * VOXELS;

/// The `N` output voxels from `v0` of a tile (rows `rows`), output channels `chunk` (and the
/// next chunk of `LANES` with `pair`), stored into the tile's `[voxels, o]` output.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn forward_run<const N: usize>(
    out: &mut [f32],
    x: &[f32],
    wt: &[f32],
    rows: &[usize],
    offsets: &[usize],
    (c, o): (usize, usize),
    (chunk, pair): (usize, bool),
    v0: usize,
) {
    let o_pad = o.div_ceil(LANES) * LANES;
    let mut store = |v: usize, chunk: usize, acc: &Lanes| {
        let n = LANES.min(o - chunk);
        out[(v0 + v) * o + chunk..][..n].copy_from_slice(&acc[..n]);
    };
    let rows = &rows[v0..v0 + N];
    if pair {
        let acc = forward_block::<N, 2>(x, wt, rows, offsets, c, o_pad, chunk);
        for (v, acc) in acc.iter().enumerate() {
            store(v, chunk, &acc[0]);
            store(v, chunk + LANES, &acc[1]);
        }
    } else {
        let acc = forward_block::<N, 1>(x, wt, rows, offsets, c, o_pad, chunk);
        for (v, [acc]) in acc.iter().enumerate() {
            store(v, chunk, acc);
        }
    }
}

/// Every voxel of a tile in blocks of [`FORWARD_BLOCKS`], output channels `chunk` (and the next
/// chunk of `LANES` with `pair`).
#[inline(always)]
pub(crate) fn forward_chunk(
    out: &mut [f32],
    x: &[f32],
    wt: &[f32],
    rows: &[usize],
    offsets: &[usize],
    co: (usize, usize),
    at: (usize, bool),
) {
    let mut v0 = 0;
    while v0 < rows.len() {
        let n = FORWARD_BLOCKS.into_iter().find(|&n| v0 + n <= rows.len()).unwrap_or(1);
        match n {
            VOXELS => forward_run::<VOXELS>(out, x, wt, rows, offsets, co, at, v0),
            4 => forward_run::<4>(out, x, wt, rows, offsets, co, at, v0),
            2 => forward_run::<2>(out, x, wt, rows, offsets, co, at, v0),
            _ => forward_run::<1>(out, x, wt, rows, offsets, co, at, v0),
        }
        v0 += n;
    }
}

multiversion!(forward_task(
    out: &mut [f32],
    x: &[f32],
    wt: &[f32],
    rows: &[usize],
    offsets: &[usize],
    c: usize,
    o: usize
) {
    // out: [voxels, o] for the output voxels whose first-tap rows (into all of x) are `rows`.
    let o_pad = o.div_ceil(LANES) * LANES;
    for (t, rows) in rows.chunks(FORWARD_TILE).enumerate() {
        let out = &mut out[t * FORWARD_TILE * o..][..rows.len() * o];
        // Pairs of chunks (the last one alone when their number is odd), then voxels in blocks.
        for chunk in (0..o_pad).step_by(2 * LANES) {
            forward_chunk(out, x, wt, rows, offsets, (c, o), (chunk, chunk + LANES < o_pad));
        }
    }
});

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
fn forward_laid_out(g: &Geometry, layout: Layout, x: &[f32], wt: &[f32]) -> Vec<f32> {
    let out_size = g.output().expect("valid geometry");
    let (c, o) = (g.in_channels, g.out_channels);
    let xp = padded_rows(x, layout, g.batch, c, g.input, g.padding, c);
    // Every output voxel's first-tap row in all of x: tasks may span items (at 4^3 an item
    // has too few voxels to reuse the weight).
    let (item_rows, offsets) = (g.output_rows(), g.tap_offsets());
    let item = g.padded().iter().product::<usize>();
    let rows: Vec<usize> = (0..g.batch).flat_map(|b| item_rows.iter().map(move |r| r + b * item)).collect();
    let task = task_voxels(rows.len());
    let mut out = vec![0.0f32; rows.len() * o];
    out.par_chunks_mut(task * o).zip(rows.par_chunks(task)).for_each(|(out, rows)| {
        #[cfg(target_arch = "x86_64")]
        if avx512::available() {
            // SAFETY: the CPU has AVX-512F.
            return unsafe { avx512::forward_task(out, &xp, wt, rows, &offsets, c, o) };
        }
        forward_task(out, &xp, wt, rows, &offsets, c, o);
    });
    from_rows(out, layout, g.batch, o, out_size, o)
}

/// [`covering`] of each axis (z, y, x).
pub(crate) type Axes = [(Vec<usize>, Vec<(usize, usize)>); 3];

/// Per coordinate of one axis of x: the (tap, output coordinate) pairs whose window covers it,
/// `o * stride + k - padding = i`, flattened with their start offsets (`starts[i]..starts[i + 1]`).
fn covering(
    size: usize,
    out: usize,
    kernel: usize,
    stride: usize,
    padding: usize,
) -> (Vec<usize>, Vec<(usize, usize)>) {
    let (mut starts, mut pairs) = (vec![0], Vec::new());
    for i in 0..size {
        for k in 0..kernel {
            let shifted = i + padding;
            if shifted >= k && (shifted - k).is_multiple_of(stride) && (shifted - k) / stride < out {
                pairs.push((k, (shifted - k) / stride));
            }
        }
        starts.push(pairs.len());
    }
    (starts, pairs)
}

/// `N` x voxels along w, `stride` apart, whose windows along w are the same taps at output
/// columns `ox[v] = ox[0] + v` (`xpairs` are the first voxel's), times `CH` chunks of input
/// channels from `chunk`: `N * CH` accumulators, each gradient value feeding `CH` FMAs and
/// each weight vector `N`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn input_grad_block<const N: usize, const CH: usize>(
    grad: &[f32],
    wt: &[f32],
    zpairs: &[(usize, usize)],
    ypairs: &[(usize, usize)],
    xpairs: &[(usize, usize)],
    g: &Geometry,
    c_pad: usize,
    chunk: usize,
) -> [[Lanes; CH]; N] {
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

/// Voxels of x's gradient blocked together along w, largest first: 6 (12 accumulators with
/// two chunks of channels), then 2 for what is left of a run, then 1.
const X_BLOCKS: [usize; 3] = [6, 2, 1];

/// One block of `N` voxels from `x0`, `stride` apart along w at row `y`, over every chunk of
/// channels (two at a time), stored into the slab `gx`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn input_grad_run<const N: usize>(
    gx: &mut [f32],
    grad: &[f32],
    wt: &[f32],
    pairs: [&[(usize, usize)]; 3],
    g: &Geometry,
    c_pad: usize,
    (x0, y): (usize, usize),
) {
    let (w, s) = (g.input[2], g.stride[2]);
    let [zp, yp, xp] = pairs;
    let mut store = |v: usize, chunk: usize, acc: &Lanes| {
        gx[(y * w + x0 + v * s) * c_pad + chunk..][..LANES].copy_from_slice(acc);
    };
    for chunk in (0..c_pad).step_by(2 * LANES) {
        if chunk + LANES < c_pad {
            let acc = input_grad_block::<N, 2>(grad, wt, zp, yp, xp, g, c_pad, chunk);
            for (v, acc) in acc.iter().enumerate() {
                store(v, chunk, &acc[0]);
                store(v, chunk + LANES, &acc[1]);
            }
        } else {
            let acc = input_grad_block::<N, 1>(grad, wt, zp, yp, xp, g, c_pad, chunk);
            for (v, [acc]) in acc.iter().enumerate() {
                store(v, chunk, acc);
            }
        }
    }
}

/// How [`input_grad_slab_with`] computes a block of `N` voxels over every chunk of channels:
/// [`input_grad_run`] on 8-lane arrays, or on AVX-512 registers.
pub(crate) trait GatherRun {
    /// # Safety
    /// The CPU must have the features the implementation uses.
    #[allow(clippy::too_many_arguments)]
    unsafe fn run<const N: usize>(
        gx: &mut [f32],
        grad: &[f32],
        wt: &[f32],
        pairs: [&[(usize, usize)]; 3],
        g: &Geometry,
        c_pad: usize,
        at: (usize, usize),
    );
}

/// The 8-lane blocks.
struct Narrow;

impl GatherRun for Narrow {
    #[inline(always)]
    unsafe fn run<const N: usize>(
        gx: &mut [f32],
        grad: &[f32],
        wt: &[f32],
        pairs: [&[(usize, usize)]; 3],
        g: &Geometry,
        c_pad: usize,
        at: (usize, usize),
    ) {
        input_grad_run::<N>(gx, grad, wt, pairs, g, c_pad, at)
    }
}

multiversion!(input_grad_slab(
    gx: &mut [f32],
    z: usize,
    grad: &[f32],
    wt: &[f32],
    axes: &Axes,
    g: &Geometry,
    c_pad: usize
) {
    // SAFETY: the 8-lane blocks need no CPU feature.
    unsafe { input_grad_slab_with::<Narrow>(gx, z, grad, wt, axes, g, c_pad) }
});

/// One `[h, w, c_pad]` slab of x's gradient, blocks computed by `R`.
///
/// # Safety
/// The CPU must have the features `R` uses.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) unsafe fn input_grad_slab_with<R: GatherRun>(
    gx: &mut [f32],
    z: usize,
    grad: &[f32],
    wt: &[f32],
    axes: &Axes,
    g: &Geometry,
    c_pad: usize,
) {
    // gx: the [h, w, c_pad] slab of x's gradient at depth z of one item; grad: the item's
    // [do, ho, wo, o]. Every x voxel gathers from the output voxels whose taps read it, so the
    // sums stay in registers and slabs are independent.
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
                    && other.iter().zip(first).all(|(p, q)| p.0 == q.0 && p.1 == q.1 + v)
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
                6 => unsafe { R::run::<6>(gx, grad, wt, at, g, c_pad, (x0, y)) },
                2 => unsafe { R::run::<2>(gx, grad, wt, at, g, c_pad, (x0, y)) },
                _ => unsafe { R::run::<1>(gx, grad, wt, at, g, c_pad, (x0, y)) },
            }
            for v in 0..n {
                done[x0 + v * s] = true;
            }
        }
    }
}

/// The gradient of [`forward`]'s output with respect to x, given the output's gradient `grad`
/// (`[batch, out, do, ho, wo]`); returns `[batch, in, d, h, w]`, both in `layout`. This is also
/// the transposed convolution of `grad` (with `weight` read as `[in_t, out_t, k]` = `[out, in, k]`).
///
/// # Panics
/// When the slice lengths do not match `g` (callers validate shapes first).
pub fn input_grad(g: &Geometry, layout: Layout, weight: &[f32], grad: &[f32]) -> Vec<f32> {
    let out_size = g.output().expect("valid geometry");
    let (_, nw, ng) = g.lengths().expect("valid geometry");
    assert_eq!((weight.len(), grad.len()), (nw, ng), "conv3d input_grad: slice lengths");
    let (c, o) = (g.in_channels, g.out_channels);
    if g.stride == [1; 3] && (0..3).all(|i| g.padding[i] < g.kernel[i]) {
        // At stride 1 the input gradient is a convolution of `grad` with the kernel flipped
        // and in/out swapped, padded by `kernel - 1 - padding`: the forward's blocking over
        // output voxels (any run of them, not only voxels a stride apart) then serves it.
        let flipped = Geometry {
            batch: g.batch,
            in_channels: o,
            out_channels: c,
            input: out_size,
            kernel: g.kernel,
            stride: [1; 3],
            padding: [0, 1, 2].map(|i| g.kernel[i] - 1 - g.padding[i]),
        };
        // The flipped convolution's own forward layout, `[taps, its in = o, its out = c]`.
        let wt = relayout_weight(g, weight, WeightLayout::OutIn, Taps::Flipped);
        return forward_laid_out(&flipped, layout, grad, &wt);
    }
    let c_pad = c.div_ceil(LANES) * LANES;
    let grad_cl = padded_rows(grad, layout, g.batch, o, out_size, [0; 3], o);
    let wt = relayout_weight(g, weight, WeightLayout::OutIn, Taps::AsIs);
    let axes = [0, 1, 2].map(|i| covering(g.input[i], out_size[i], g.kernel[i], g.stride[i], g.padding[i]));
    let [d, h, w] = g.input;
    let item_grad = out_size.iter().product::<usize>() * o;
    let mut gx = vec![0.0f32; g.batch * d * h * w * c_pad];
    // One task per (item, z) slab of x: batch 1 (inference through a transposed convolution)
    // uses every thread too.
    gx.par_chunks_mut(h * w * c_pad).enumerate().for_each(|(task, gx)| {
        let (b, z) = (task / d, task % d);
        let grad = &grad_cl[b * item_grad..][..item_grad];
        #[cfg(target_arch = "x86_64")]
        if avx512::available() {
            // SAFETY: the CPU has AVX-512F.
            return unsafe { avx512::input_grad_slab(gx, z, grad, &wt, &axes, g, c_pad) };
        }
        input_grad_slab(gx, z, grad, &wt, &axes, g, c_pad);
    });
    from_rows(gx, layout, g.batch, c, g.input, c_pad)
}

/// `N` input channels from `ic` times `CH` chunks of `LANES` output channels from `chunk` of
/// tap `k`, summed over the output voxels in registers, then added to `out` (`[taps, in,
/// out (padded)]`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn weight_block<const N: usize, const CH: usize>(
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

multiversion!(weight_grad_item(
    acc: &mut [f32],
    x: &[f32],
    grad: &[f32],
    rows: &[usize],
    offsets: &[usize],
    c: usize,
    o_pad: usize
) {
    // acc: [taps, in, out (padded)]; x: one item's padded channels-last input (rows of c);
    // grad: its [voxels, o_pad].
    // Tiles of output voxels, so that their gradient rows stay in L1 across the taps.
    for (t, tile) in rows.chunks(TILE).enumerate() {
        let grad = &grad[t * TILE * o_pad..][..tile.len() * o_pad];
        weight_grad_tile(acc, x, grad, tile, offsets, c, o_pad);
    }
});

#[inline(always)]
fn weight_grad_tile(
    acc: &mut [f32],
    x: &[f32],
    grad: &[f32],
    rows: &[usize],
    offsets: &[usize],
    c: usize,
    o_pad: usize,
) {
    for (k, &offset) in offsets.iter().enumerate() {
        // Pairs of chunks (the last one alone when their number is odd).
        for chunk in (0..o_pad).step_by(2 * LANES) {
            weight_chunk(acc, x, grad, rows, (k, offset), (c, o_pad), chunk);
        }
    }
}

/// Every input channel of tap `tap` in blocks of [`CHANNELS`] (then one by one), output
/// channels `chunk` and, when there is one, the next chunk of `LANES`.
#[inline(always)]
pub(crate) fn weight_chunk(
    acc: &mut [f32],
    x: &[f32],
    grad: &[f32],
    rows: &[usize],
    tap: (usize, usize),
    (c, o_pad): (usize, usize),
    chunk: usize,
) {
    let pair = chunk + LANES < o_pad;
    let mut ic = 0;
    while ic + CHANNELS <= c {
        if pair {
            weight_block::<CHANNELS, 2>(acc, x, grad, rows, tap, c, o_pad, ic, chunk);
        } else {
            weight_block::<CHANNELS, 1>(acc, x, grad, rows, tap, c, o_pad, ic, chunk);
        }
        ic += CHANNELS;
    }
    while ic < c {
        for chunk in (chunk..o_pad.min(chunk + 2 * LANES)).step_by(LANES) {
            weight_block::<1, 1>(acc, x, grad, rows, tap, c, o_pad, ic, chunk);
        }
        ic += 1;
    }
}

/// The gradient of [`forward`]'s output with respect to the weight, given x and the output's
/// gradient `grad`, both in `layout`; returns `[out, in, kd, kh, kw]`.
///
/// # Panics
/// When the slice lengths do not match `g` (callers validate shapes first).
pub fn weight_grad(g: &Geometry, layout: Layout, x: &[f32], grad: &[f32]) -> Vec<f32> {
    let out_size = g.output().expect("valid geometry");
    let (nx, nw, ng) = g.lengths().expect("valid geometry");
    assert_eq!((x.len(), grad.len()), (nx, ng), "conv3d weight_grad: slice lengths");
    let (c, o, taps) = (g.in_channels, g.out_channels, g.taps());
    let o_pad = o.div_ceil(LANES) * LANES;
    let xp = padded_rows(x, layout, g.batch, c, g.input, g.padding, c);
    let grad_cl = padded_rows(grad, layout, g.batch, o, out_size, [0; 3], o_pad);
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
                #[cfg(target_arch = "x86_64")]
                if avx512::available() {
                    // SAFETY: the CPU has AVX-512F.
                    unsafe { avx512::weight_grad_item(&mut acc, x, grad, &rows, &offsets, c, o_pad) };
                    return acc;
                }
                weight_grad_item(&mut acc, x, grad, &rows, &offsets, c, o_pad);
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

#[cfg(test)]
mod tests {
    use super::*;

    fn values(n: usize, seed: u32) -> Vec<f32> {
        (0..n)
            .map(|i| {
                ((i as u32).wrapping_mul(2_654_435_761).wrapping_add(seed) >> 8) as f32 / (1u32 << 24) as f32 - 0.5
            })
            .collect()
    }

    /// `f(b, o, c, out_voxel, x_voxel, tap)` for every term of the naive convolution sum.
    fn naive_terms(g: &Geometry, mut f: impl FnMut(usize, usize, usize, usize, usize, usize)) {
        let out = g.output().unwrap();
        let [d, h, w] = g.input;
        let [kd, kh, kw] = g.kernel;
        for b in 0..g.batch {
            for (oz, oy, ox) in
                (0..out[0]).flat_map(|z| (0..out[1]).flat_map(move |y| (0..out[2]).map(move |x| (z, y, x))))
            {
                for (a, bb, cc) in (0..kd).flat_map(|a| (0..kh).flat_map(move |b| (0..kw).map(move |c| (a, b, c)))) {
                    let iz = (oz * g.stride[0] + a) as isize - g.padding[0] as isize;
                    let iy = (oy * g.stride[1] + bb) as isize - g.padding[1] as isize;
                    let ix = (ox * g.stride[2] + cc) as isize - g.padding[2] as isize;
                    if iz < 0 || iy < 0 || ix < 0 || iz >= d as isize || iy >= h as isize || ix >= w as isize {
                        continue;
                    }
                    let xv = ((iz as usize) * h + iy as usize) * w + ix as usize;
                    let ov = (oz * out[1] + oy) * out[2] + ox;
                    for o in 0..g.out_channels {
                        for c in 0..g.in_channels {
                            f(b, o, c, ov, xv, (a * kh + bb) * kw + cc);
                        }
                    }
                }
            }
        }
    }

    fn close(a: &[f32], b: &[f32], what: &str) {
        assert_eq!(a.len(), b.len(), "{what}: lengths");
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!((x - y).abs() <= 1e-4 * (1.0 + y.abs()), "{what}[{i}]: {x} vs naive {y}");
        }
    }

    #[cfg(target_arch = "x86_64")]
    fn avx512_on() -> bool {
        avx512::available()
    }

    #[cfg(not(target_arch = "x86_64"))]
    fn avx512_on() -> bool {
        false
    }

    /// The 8-lane path too on a CPU with AVX-512 (the only test of this crate that runs
    /// convolutions, so turning the wide path off does not race another test).
    #[test]
    fn kernels_match_naive_sums() {
        kernels_match_naive_sums_on_this_path();
        #[cfg(target_arch = "x86_64")]
        if avx512::available() {
            avx512::allow(false);
            kernels_match_naive_sums_on_this_path();
            avx512::allow(true);
        }
    }

    /// The three kernels against the naive sums, for strides 1 to 4, channel counts that leave
    /// partial SIMD chunks or an odd number of them, and more voxels than one block.
    fn kernels_match_naive_sums_on_this_path() {
        let geometries = [
            (2, 3, 5, [5, 6, 7], [3, 3, 3], [1, 1, 1], [1, 1, 1]),
            (1, 16, 19, [4, 5, 6], [3, 3, 3], [1, 1, 1], [1, 1, 1]),
            (2, 9, 33, [6, 6, 6], [4, 4, 4], [2, 2, 2], [1, 1, 1]),
            (1, 1, 16, [7, 6, 5], [3, 2, 3], [1, 2, 1], [0, 1, 1]),
            (2, 32, 8, [4, 4, 4], [4, 4, 4], [4, 4, 4], [0, 0, 0]),
            // Strided input gradients wide enough for blocks of voxels along w.
            (1, 24, 5, [3, 5, 16], [4, 4, 4], [2, 2, 2], [1, 1, 1]),
            (2, 8, 16, [4, 4, 13], [3, 3, 3], [1, 1, 2], [1, 1, 1]),
            (1, 16, 32, [2, 3, 20], [3, 3, 4], [2, 1, 3], [1, 0, 1]),
        ];
        for (batch, c, o, input, kernel, stride, padding) in geometries {
            let g = Geometry { batch, in_channels: c, out_channels: o, input, kernel, stride, padding };
            let (nx, nw, ng) = g.lengths().unwrap();
            let (x, w, grad) = (values(nx, 1), values(nw, 2), values(ng, 3));
            let (vin, vout, taps) = (input.iter().product::<usize>(), ng / (batch * o), g.taps());
            let (mut out, mut gx, mut gw) = (vec![0.0f32; ng], vec![0.0f32; nx], vec![0.0f32; nw]);
            naive_terms(&g, |b, oc, ic, ov, xv, k| {
                let (oi, xi, wi) = ((b * o + oc) * vout + ov, (b * c + ic) * vin + xv, (oc * c + ic) * taps + k);
                out[oi] += w[wi] * x[xi];
                gx[xi] += w[wi] * grad[oi];
                gw[wi] += x[xi] * grad[oi];
            });
            let what = format!("{g:?}, AVX-512 {}", avx512_on());
            let first = Layout::ChannelsFirst;
            close(&forward(&g, first, &x, &w), &out, &format!("forward {what}"));
            close(&input_grad(&g, first, &w, &grad), &gx, &format!("input_grad {what}"));
            close(&weight_grad(&g, first, &x, &grad), &gw, &format!("weight_grad {what}"));
            // The same sums with x, the output and their gradients channels-last.
            let last = Layout::ChannelsLast;
            let (xl, gl) = (channels_last(&x, batch, c), channels_last(&grad, batch, o));
            close(&forward(&g, last, &xl, &w), &channels_last(&out, batch, o), &format!("forward, last {what}"));
            close(&input_grad(&g, last, &w, &gl), &channels_last(&gx, batch, c), &format!("input_grad, last {what}"));
            close(&weight_grad(&g, last, &xl, &gl), &gw, &format!("weight_grad, last {what}"));
        }
    }

    /// `[batch, channels, voxels...]` as `[batch, voxels..., channels]`.
    fn channels_last(v: &[f32], batch: usize, channels: usize) -> Vec<f32> {
        let voxels = v.len() / (batch * channels);
        let mut out = vec![0.0; v.len()];
        for b in 0..batch {
            for c in 0..channels {
                for i in 0..voxels {
                    out[(b * voxels + i) * channels + c] = v[(b * channels + c) * voxels + i];
                }
            }
        }
        out
    }
}
