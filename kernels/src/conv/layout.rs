//! Volumes at the kernels' boundary (channels-first or channels-last) and inside (rows of
//! channels with the padding materialized, so that every tap reads one contiguous row).

use std::borrow::Cow;

use rayon::prelude::*;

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

/// A batch of volumes: x's or the output's sizes.
#[derive(Clone, Copy)]
pub(super) struct Volume {
    pub(super) batch: usize,
    pub(super) channels: usize,
    /// `[d, h, w]`.
    pub(super) size: [usize; 3],
}

/// A volume as the kernels read it: `[batch, d + 2p, h + 2p, w + 2p, row_len]` with `padding`
/// zeros on every side, channels `0..channels` of each row of `row_len >= channels` values
/// filled (the rest zero). Borrowed when `x` is already that (channels-last, no padding,
/// `row_len == channels`).
pub(super) fn padded_rows<'a>(
    x: &'a [f32],
    layout: Layout,
    volume: Volume,
    padding: [usize; 3],
    row_len: usize,
) -> Cow<'a, [f32]> {
    let Volume { batch, channels, size } = volume;
    if layout == Layout::ChannelsLast && padding == [0; 3] && row_len == channels {
        return Cow::Borrowed(x);
    }
    let [d, h, w] = size;
    let [dp, hp, wp] = [0, 1, 2].map(|i| size[i] + 2 * padding[i]);
    let item_in = channels * d * h * w;
    let slab = hp * wp * row_len;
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
                            out[(row + i) * row_len + c] = *v;
                        }
                    }
                }
                Layout::ChannelsLast => {
                    let src = &x[(z * h + y) * w * channels..][..w * channels];
                    if row_len == channels {
                        out[row * row_len..][..w * channels].copy_from_slice(src);
                    } else {
                        for (i, v) in src.chunks_exact(channels).enumerate() {
                            out[(row + i) * row_len..][..channels].copy_from_slice(v);
                        }
                    }
                }
            }
        }
    });
    Cow::Owned(out)
}

/// Rows of `row_len >= channels` values (`[batch, d, h, w, row_len]`, channels `0..channels`
/// of each row) in `layout`; moved as they are when that is already channels-last.
pub(super) fn from_rows(x: Vec<f32>, layout: Layout, volume: Volume, row_len: usize) -> Vec<f32> {
    let Volume { batch, channels, size } = volume;
    let voxels = size.iter().product::<usize>();
    match layout {
        Layout::ChannelsLast if row_len == channels => x,
        Layout::ChannelsLast => {
            let mut out = vec![0.0f32; batch * voxels * channels];
            out.par_chunks_mut(voxels * channels).zip(x.par_chunks(voxels * row_len)).for_each(|(out, x)| {
                for (o, x) in out.chunks_exact_mut(channels).zip(x.chunks_exact(row_len)) {
                    o.copy_from_slice(&x[..channels]);
                }
            });
            out
        }
        Layout::ChannelsFirst => {
            let item_in = voxels * row_len;
            let mut out = vec![0.0f32; batch * channels * voxels];
            // One task per (item, channel) volume, so that batch 1 uses every thread too.
            out.par_chunks_mut(voxels).enumerate().for_each(|(task, out)| {
                let (b, c) = (task / channels, task % channels);
                let x = &x[b * item_in..][..item_in];
                for (i, v) in out.iter_mut().enumerate() {
                    *v = x[i * row_len + c];
                }
            });
            out
        }
    }
}
