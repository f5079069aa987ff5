//! The sizes of one convolution and the row indices the kernels read.

use super::layout::Volume;

/// Sizes of one convolution. The output size per axis is `(input + 2 padding - kernel) / stride + 1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Geometry {
    /// Items in the batch.
    pub batch: usize,
    /// Channels of x (the weight's second axis).
    pub in_channels: usize,
    /// Channels of the output (the weight's first axis).
    pub out_channels: usize,
    /// x's spatial size, `[d, h, w]`.
    pub input: [usize; 3],
    /// The kernel's size, `[kd, kh, kw]`.
    pub kernel: [usize; 3],
    /// Step between neighbouring output voxels' windows, per axis.
    pub stride: [usize; 3],
    /// Zeros added on both sides of x, per axis.
    pub padding: [usize; 3],
}

/// One axis's (tap, output coordinate) pairs per coordinate of x ([`Geometry::covering`]).
pub(super) type Covering = (Vec<usize>, Vec<(usize, usize)>);

/// [`Geometry::covering`] of each axis (z, y, x).
pub(super) type Axes = [Covering; 3];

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

    /// Length of x (`[batch, in, d, h, w]`), the weight (`[out, in, kd, kh, kw]`) and the output.
    pub fn lengths(&self) -> Option<(usize, usize, usize)> {
        let out = self.output()?;
        Some((
            self.batch * self.in_channels * self.input.iter().product::<usize>(),
            self.out_channels * self.in_channels * self.taps(),
            self.batch * self.out_channels * out.iter().product::<usize>(),
        ))
    }

    pub(super) fn padded(&self) -> [usize; 3] {
        [0, 1, 2].map(|i| self.input[i] + 2 * self.padding[i])
    }

    pub(super) fn taps(&self) -> usize {
        self.kernel.iter().product()
    }

    /// x as a batch of volumes.
    pub(super) fn x_volume(&self) -> Volume {
        Volume { batch: self.batch, channels: self.in_channels, size: self.input }
    }

    /// The output as a batch of volumes.
    pub(super) fn out_volume(&self) -> Volume {
        Volume { batch: self.batch, channels: self.out_channels, size: self.output().expect("valid geometry") }
    }

    /// The padded input row (voxel) of every output voxel's first tap, z-y-x order.
    pub(super) fn output_rows(&self) -> Vec<usize> {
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
    pub(super) fn tap_offsets(&self) -> Vec<usize> {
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

    /// Per coordinate of x along `axis`: the (tap, output coordinate) pairs whose window covers
    /// it, `o * stride + k - padding = i`, flattened with their start offsets
    /// (`starts[i]..starts[i + 1]`).
    pub(super) fn covering(&self, axis: usize) -> Covering {
        let out = self.output().expect("valid geometry")[axis];
        let (size, kernel, stride, padding) =
            (self.input[axis], self.kernel[axis], self.stride[axis], self.padding[axis]);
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
}
