//! Direct 3D convolution: forward, input gradient and weight gradient.
//!
//! `out[b, o, z] = sum_{c, k} w[o, c, k] * x[b, c, z * stride + k - padding]` (zero outside).

use rayon::prelude::*;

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

/// The weight in one of the kernels' layouts: `len` zeros, value `(out, in, tap)` at `at(out, in, tap)`.
fn relayout_weight(g: &Geometry, weight: &[f32], len: usize, at: impl Fn(usize, usize, usize) -> usize) -> Vec<f32> {
    let mut out = vec![0.0f32; len];
    for_each_weight(g, |oc, ic, k, from| out[at(oc, ic, k)] = weight[from]);
    out
}

/// Channels-first `[batch, channels, d, h, w]` to channels-last with `padding` zeros on every
/// side: `[batch, d + 2p, h + 2p, w + 2p, stride]`, channels `0..channels` of each row of
/// `stride >= channels` values filled (the rest zero).
fn pad_channels_last(
    x: &[f32],
    batch: usize,
    channels: usize,
    size: [usize; 3],
    padding: [usize; 3],
    stride: usize,
) -> Vec<f32> {
    let [d, h, w] = size;
    let [dp, hp, wp] = [0, 1, 2].map(|i| size[i] + 2 * padding[i]);
    let item_in = channels * d * h * w;
    let item_out = dp * hp * wp * stride;
    let mut out = vec![0.0f32; batch * item_out];
    out.par_chunks_mut(item_out).zip(x.par_chunks(item_in)).for_each(|(out, x)| {
        for z in 0..d {
            for y in 0..h {
                let row = ((z + padding[0]) * hp + y + padding[1]) * wp + padding[2];
                for c in 0..channels {
                    let src = &x[((c * d + z) * h + y) * w..][..w];
                    for (i, v) in src.iter().enumerate() {
                        out[(row + i) * stride + c] = *v;
                    }
                }
            }
        }
    });
    out
}

/// Channels-last `[batch, d, h, w, stride]` (or a window of a padded one: `offset` and `full`
/// size; channels `0..channels` of each row) back to channels-first `[batch, channels, d, h, w]`.
fn to_channels_first(
    x: &[f32],
    batch: usize,
    channels: usize,
    size: [usize; 3],
    full: [usize; 3],
    offset: [usize; 3],
    stride: usize,
) -> Vec<f32> {
    let [d, h, w] = size;
    let item_in = full.iter().product::<usize>() * stride;
    let item_out = channels * d * h * w;
    let mut out = vec![0.0f32; batch * item_out];
    out.par_chunks_mut(item_out).zip(x.par_chunks(item_in)).for_each(|(out, x)| {
        for z in 0..d {
            for y in 0..h {
                let row = ((z + offset[0]) * full[1] + y + offset[1]) * full[2] + offset[2];
                for c in 0..channels {
                    let dst = &mut out[((c * d + z) * h + y) * w..][..w];
                    for (i, v) in dst.iter_mut().enumerate() {
                        *v = x[(row + i) * stride + c];
                    }
                }
            }
        }
    });
    out
}

/// SIMD width the kernels are blocked for: 8 f32 lanes (one AVX2 register); channel counts are
/// padded to a multiple of it inside.
const LANES: usize = 8;
/// Output voxels computed together in the forward, sharing each weight vector loaded.
const VOXELS: usize = 4;
/// Input channels accumulated together in the weight gradient, sharing each gradient vector.
const CHANNELS: usize = 4;
/// Output voxels per tile of the weight gradient.
const TILE: usize = 64;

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

/// `N` output voxels (rows `rows`) times one chunk of `LANES` output channels, summed over
/// taps and input channels in registers.
#[inline(always)]
fn forward_block<const N: usize>(
    x: &[f32],
    wt: &[f32],
    rows: &[usize],
    offsets: &[usize],
    c: usize,
    o_pad: usize,
    chunk: usize,
) -> [Lanes; N] {
    let mut acc = [[0.0f32; LANES]; N];
    for (k, &offset) in offsets.iter().enumerate() {
        // Fixed-length rows, so that the loop over input channels needs no bounds checks.
        let xs: [&[f32]; N] = std::array::from_fn(|v| &x[(rows[v] + offset) * c..][..c]);
        let wk = &wt[k * c * o_pad..][..c * o_pad];
        for ic in 0..c {
            let w = lanes(wk, ic * o_pad + chunk);
            for v in 0..N {
                fma(&mut acc[v], xs[v][ic], w);
            }
        }
    }
    acc
}

multiversion!(forward_slab(
    out: &mut [f32],
    x: &[f32],
    wt: &[f32],
    rows: &[usize],
    offsets: &[usize],
    c: usize,
    o: usize
) {
    // out: [voxels, o] for the output voxels whose first-tap rows are `rows`.
    let o_pad = o.div_ceil(LANES) * LANES;
    let store = |out: &mut [f32], v: usize, chunk: usize, acc: &Lanes| {
        let n = LANES.min(o - chunk);
        out[v * o + chunk..v * o + chunk + n].copy_from_slice(&acc[..n]);
    };
    let mut v0 = 0;
    while v0 + VOXELS <= rows.len() {
        for chunk in (0..o_pad).step_by(LANES) {
            let acc = forward_block::<VOXELS>(x, wt, &rows[v0..v0 + VOXELS], offsets, c, o_pad, chunk);
            for (v, acc) in acc.iter().enumerate() {
                store(out, v0 + v, chunk, acc);
            }
        }
        v0 += VOXELS;
    }
    for v in v0..rows.len() {
        for chunk in (0..o_pad).step_by(LANES) {
            let [acc] = forward_block::<1>(x, wt, &rows[v..v + 1], offsets, c, o_pad, chunk);
            store(out, v, chunk, &acc);
        }
    }
});

/// The convolution. `x`: `[batch, in, d, h, w]`, `weight`: `[out, in, kd, kh, kw]`; returns
/// `[batch, out, do, ho, wo]`.
///
/// # Panics
/// When the slice lengths do not match `g` (callers validate shapes first).
pub fn forward(g: &Geometry, x: &[f32], weight: &[f32]) -> Vec<f32> {
    let out_size = g.output().expect("valid geometry");
    let (nx, nw, _) = g.lengths().expect("valid geometry");
    assert_eq!((x.len(), weight.len()), (nx, nw), "conv3d forward: slice lengths");
    let (c, o, taps) = (g.in_channels, g.out_channels, g.taps());
    let o_pad = o.div_ceil(LANES) * LANES;
    let xp = pad_channels_last(x, g.batch, c, g.input, g.padding, c);
    // [taps, in, out (padded)]: the out channels of one (tap, in) pair contiguous.
    let wt = relayout_weight(g, weight, taps * c * o_pad, |oc, ic, k| (k * c + ic) * o_pad + oc);
    let (rows, offsets) = (g.output_rows(), g.tap_offsets());
    let item = g.padded().iter().product::<usize>() * c;
    let [od, oh, ow] = out_size;
    let slab = oh * ow;
    let mut out = vec![0.0f32; g.batch * od * slab * o];
    // One task per output (item, z) slab.
    out.par_chunks_mut(slab * o).enumerate().for_each(|(task, out)| {
        let (b, z) = (task / od, task % od);
        forward_slab(out, &xp[b * item..][..item], &wt, &rows[z * slab..][..slab], &offsets, c, o);
    });
    to_channels_first(&out, g.batch, o, out_size, out_size, [0; 3], o)
}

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

multiversion!(input_grad_slab(
    gx: &mut [f32],
    z: usize,
    grad: &[f32],
    wt: &[f32],
    axes: &[(Vec<usize>, Vec<(usize, usize)>); 3],
    g: &Geometry,
    c_pad: usize
) {
    // gx: the [h, w, c_pad] slab of x's gradient at depth z of one item; grad: the item's
    // [do, ho, wo, o]. Every x voxel gathers from the output voxels whose taps read it, so the
    // sums stay in registers and slabs are independent.
    let o = g.out_channels;
    let [_, oh, ow] = g.output().expect("valid geometry");
    let [_, kh, kw] = g.kernel;
    let [h, w] = [g.input[1], g.input[2]];
    let pairs = |axis: usize, i: usize| {
        let (starts, pairs) = &axes[axis];
        &pairs[starts[i]..starts[i + 1]]
    };
    for y in 0..h {
        for x in 0..w {
            for chunk in (0..c_pad).step_by(LANES) {
                let mut acc = [0.0f32; LANES];
                for &(a, oz) in pairs(0, z) {
                    for &(b, oy) in pairs(1, y) {
                        for &(c, ox) in pairs(2, x) {
                            let k = (a * kh + b) * kw + c;
                            let gs = &grad[((oz * oh + oy) * ow + ox) * o..][..o];
                            let wk = &wt[k * o * c_pad..][..o * c_pad];
                            for (oc, &gv) in gs.iter().enumerate() {
                                fma(&mut acc, gv, lanes(wk, oc * c_pad + chunk));
                            }
                        }
                    }
                }
                gx[(y * w + x) * c_pad + chunk..][..LANES].copy_from_slice(&acc);
            }
        }
    }
});

/// The gradient of [`forward`]'s output with respect to x, given the output's gradient `grad`
/// (`[batch, out, do, ho, wo]`); returns `[batch, in, d, h, w]`. This is also the transposed
/// convolution of `grad` (with `weight` read as `[in_t, out_t, k]` = `[out, in, k]`).
///
/// # Panics
/// When the slice lengths do not match `g` (callers validate shapes first).
pub fn input_grad(g: &Geometry, weight: &[f32], grad: &[f32]) -> Vec<f32> {
    let out_size = g.output().expect("valid geometry");
    let (_, nw, ng) = g.lengths().expect("valid geometry");
    assert_eq!((weight.len(), grad.len()), (nw, ng), "conv3d input_grad: slice lengths");
    let (c, o, taps) = (g.in_channels, g.out_channels, g.taps());
    let c_pad = c.div_ceil(LANES) * LANES;
    let grad_cl = pad_channels_last(grad, g.batch, o, out_size, [0; 3], o);
    // [taps, out, in (padded)]: the in channels of one (tap, out) pair contiguous.
    let wt = relayout_weight(g, weight, taps * o * c_pad, |oc, ic, k| (k * o + oc) * c_pad + ic);
    let axes = [0, 1, 2].map(|i| covering(g.input[i], out_size[i], g.kernel[i], g.stride[i], g.padding[i]));
    let [d, h, w] = g.input;
    let item_grad = out_size.iter().product::<usize>() * o;
    let mut gx = vec![0.0f32; g.batch * d * h * w * c_pad];
    // One task per (item, z) slab of x: batch 1 (inference through a transposed convolution)
    // uses every thread too.
    gx.par_chunks_mut(h * w * c_pad).enumerate().for_each(|(task, gx)| {
        let (b, z) = (task / d, task % d);
        input_grad_slab(gx, z, &grad_cl[b * item_grad..][..item_grad], &wt, &axes, g, c_pad);
    });
    to_channels_first(&gx, g.batch, c, g.input, g.input, [0; 3], c_pad)
}

/// `N` input channels from `ic` times one chunk of `LANES` output channels of one tap, summed
/// over the output voxels in registers.
#[inline(always)]
fn weight_block<const N: usize>(
    x: &[f32],
    grad: &[f32],
    rows: &[usize],
    offset: usize,
    c: usize,
    o_pad: usize,
    ic: usize,
    chunk: usize,
) -> [Lanes; N] {
    let mut acc = [[0.0f32; LANES]; N];
    for (z, &row) in rows.iter().enumerate() {
        let gv = lanes(grad, z * o_pad + chunk);
        let xs = &x[(row + offset) * c + ic..][..N];
        for i in 0..N {
            fma(&mut acc[i], xs[i], gv);
        }
    }
    acc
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
        for chunk in (0..o_pad).step_by(LANES) {
            let mut ic = 0;
            let mut add = |ic: usize, sums: &[Lanes]| {
                for (i, s) in sums.iter().enumerate() {
                    let at = (k * c + ic + i) * o_pad + chunk;
                    for j in 0..LANES {
                        acc[at + j] += s[j];
                    }
                }
            };
            while ic + CHANNELS <= c {
                add(ic, &weight_block::<CHANNELS>(x, grad, rows, offset, c, o_pad, ic, chunk));
                ic += CHANNELS;
            }
            while ic < c {
                add(ic, &weight_block::<1>(x, grad, rows, offset, c, o_pad, ic, chunk));
                ic += 1;
            }
        }
    }
}

/// The gradient of [`forward`]'s output with respect to the weight, given x and the output's
/// gradient `grad`; returns `[out, in, kd, kh, kw]`.
///
/// # Panics
/// When the slice lengths do not match `g` (callers validate shapes first).
pub fn weight_grad(g: &Geometry, x: &[f32], grad: &[f32]) -> Vec<f32> {
    let out_size = g.output().expect("valid geometry");
    let (nx, nw, ng) = g.lengths().expect("valid geometry");
    assert_eq!((x.len(), grad.len()), (nx, ng), "conv3d weight_grad: slice lengths");
    let (c, o, taps) = (g.in_channels, g.out_channels, g.taps());
    let o_pad = o.div_ceil(LANES) * LANES;
    let xp = pad_channels_last(x, g.batch, c, g.input, g.padding, c);
    let grad_cl = pad_channels_last(grad, g.batch, o, out_size, [0; 3], o_pad);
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
