use crate::ops::conv::Conv3dFast;
use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv3d, Conv3dConfig};
use burn::tensor::{Device, Tensor};

/// The control-lattice head: a `Conv3d` whose kernel equals its stride, from the decoder's
/// channels-last grid down to three channels (x, y, z offsets) at the lattice resolution, no
/// activation, channels last as [`FfdBasis::deform_grid`](crate::ops::ffd::FfdBasis::deform_grid)
/// takes them.
#[derive(Config, Debug)]
pub struct FfdHeadConfig {
    /// Channels of the decoder output.
    pub in_channels: usize,
    /// Kernel size and stride: grid size / lattice size (32 / 4 for DeformNet).
    #[config(default = 8)]
    pub downsample: usize,
}

/// See [`FfdHeadConfig`].
#[derive(Module, Debug)]
pub struct FfdHead {
    /// The kernel-equals-stride convolution to three channels.
    pub conv: Conv3d,
}

impl FfdHeadConfig {
    /// A fresh, randomly initialized head.
    pub fn init(&self, device: &Device) -> FfdHead {
        let s = self.downsample;
        FfdHead { conv: Conv3dConfig::new([self.in_channels, 3], [s; 3]).with_stride([s; 3]).init(device) }
    }
}

impl FfdHead {
    /// The decoder grid's axes (D, H, W) are the lattice's (i, j, k), as the voxel grid's
    /// `[b, 0, ix, iy, iz]` are (x, y, z).
    ///
    /// # Shapes
    /// - `grid`: `[B, N s, N s, N s, C]` (`s` the downsample factor), channels-last as the
    ///   [`UNetDecoder`](super::UNetDecoder) gives it
    /// - output: `[B, N, N, N, 3]` indexed `[b, i, j, k, xyz]`: control point `c = i N^2 + j N + k`
    ///   of [`FfdBasis::deform_grid`](crate::ops::ffd::FfdBasis::deform_grid)
    pub fn forward(&self, grid: Tensor<5>) -> Tensor<5> {
        self.conv.forward_channels_last(grid)
    }
}

#[cfg(test)]
mod tests {
    use burn::module::Param;
    use burn::tensor::TensorData;

    use super::*;

    /// With weight `(xyz + 1) / s^3` on one input channel and bias `10 xyz`, offset
    /// `[b, i, j, k, xyz]` is `(xyz + 1)` times the mean of block `(i, j, k)` plus `10 xyz`.
    #[test]
    fn offsets_come_out_channels_last_in_lattice_order() {
        let device = Device::flex();
        let (s, n, b) = (2, 3, 2);
        let g = n * s;
        let mut head = FfdHeadConfig::new(1).with_downsample(s).init(&device);
        let k = (s * s * s) as f32;
        let w: Vec<f32> = (0..3).flat_map(|c| vec![(c + 1) as f32 / k; s * s * s]).collect();
        head.conv.weight = Param::from_tensor(Tensor::from_data(TensorData::new(w, [3, 1, s, s, s]), &device));
        let bias = Tensor::from_data(TensorData::new(vec![0.0f32, 10.0, 20.0], [3]), &device);
        head.conv.bias = Some(Param::from_tensor(bias));
        let grid: Vec<f32> = (0..b * g * g * g).map(|v| ((v * 37) % 101) as f32 / 101.0).collect();
        // One channel: the channels-first values are the channels-last ones.
        let out = head.forward(Tensor::from_data(TensorData::new(grid.clone(), [b, g, g, g, 1]), &device));
        assert_eq!(out.dims(), [b, n, n, n, 3]);
        let out = out.try_into_vec_as::<f32>().unwrap();
        for (idx, &v) in out.iter().enumerate() {
            let (c, kk, j, i, bb) =
                (idx % 3, idx / 3 % n, idx / (3 * n) % n, idx / (3 * n * n) % n, idx / (3 * n * n * n));
            let mut sum = 0.0;
            for (x, y, z) in (0..s).flat_map(|x| (0..s).flat_map(move |y| (0..s).map(move |z| (x, y, z)))) {
                sum += grid[(((bb * g) + i * s + x) * g + j * s + y) * g + kk * s + z];
            }
            let want = (c + 1) as f32 * sum / k + 10.0 * c as f32;
            assert!((v - want).abs() < 1e-5, "[{bb}, {i}, {j}, {kk}, {c}]: {v} vs {want}");
        }
    }
}
