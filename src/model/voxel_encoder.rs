use crate::ops::conv::{Conv3dFast, channels_last};
use burn::config::Config;
use burn::module::Module;
use burn::nn::PaddingConfig3d;
use burn::nn::conv::{Conv3d, Conv3dConfig};
use burn::tensor::{Device, Tensor};

use crate::Error;
use crate::ops::activation::leaky_relu;

/// A stack of 3D convolutions (each + LeakyReLU) over an occupancy grid, keeping every level's
/// activation for the decoder's skip connections. The activations are channels-last (`[B, D,
/// H, W, C]`), as the decoder and the head take them: the convolutions then need no layout
/// conversion.
#[derive(Config, Debug)]
pub struct VoxelEncoderConfig {
    /// Input channels, then each level's output channels: `[1, 16, 32, 64, 128]` is four levels.
    pub channels: Vec<usize>,
    /// The stride of each level's convolution, one per level.
    pub strides: Vec<usize>,
    /// Cubic kernel size; odd, padded by `kernel_size / 2` so stride 1 keeps the resolution.
    #[config(default = 3)]
    pub kernel_size: usize,
    /// Slope of the LeakyReLUs for negative inputs.
    #[config(default = 0.2)]
    pub negative_slope: f64,
}

/// See [`VoxelEncoderConfig`].
#[derive(Module, Debug)]
pub struct VoxelEncoder {
    /// One convolution per level, finest first.
    pub convs: Vec<Conv3d>,
    negative_slope: f64,
}

/// Every level of a [`VoxelEncoder`]: the last (coarsest) activation and the ones before it,
/// channels-last.
#[derive(Debug, Clone)]
pub struct VoxelFeatures {
    /// The last level's activation, `[B, D_L, H_L, W_L, C_L]`.
    pub last: Tensor<5>,
    /// Levels `1..L-1`, finest first (the order [`UNetDecoder::forward`](super::UNetDecoder::forward) takes).
    pub skips: Vec<Tensor<5>>,
}

impl VoxelEncoderConfig {
    /// # Errors
    /// [`Error::InvalidArgument`] when there is no level, a stride per level is missing, a
    /// channel count or stride is 0, or the kernel size is even.
    pub fn init(&self, device: &Device) -> crate::Result<VoxelEncoder> {
        let levels = self.channels.len().saturating_sub(1);
        let bad = |m: String| Err(Error::InvalidArgument(format!("VoxelEncoderConfig: {m}")));
        if levels == 0 || self.strides.len() != levels {
            return bad(format!(
                "channels {:?} give {levels} level(s), strides {:?} must have one stride per level (at least one)",
                self.channels, self.strides
            ));
        }
        if self.channels.contains(&0) || self.strides.contains(&0) || self.kernel_size.is_multiple_of(2) {
            return bad(format!(
                "channels {:?} and strides {:?} must be positive, kernel size {} odd",
                self.channels, self.strides, self.kernel_size
            ));
        }
        let p = self.kernel_size / 2;
        let convs = self
            .channels
            .windows(2)
            .zip(&self.strides)
            .map(|(io, &s)| {
                Conv3dConfig::new([io[0], io[1]], [self.kernel_size; 3])
                    .with_stride([s; 3])
                    .with_padding(PaddingConfig3d::Explicit(p, p, p))
                    .init(device)
            })
            .collect();
        Ok(VoxelEncoder { convs, negative_slope: self.negative_slope })
    }
}

impl VoxelEncoder {
    /// # Shapes
    /// - `voxels`: `[B, C_0, D, H, W]` (channels-first, as the data layer gives them)
    /// - level `l` (1-based), channels-last: `[B, D / (s_1 ... s_l), ..., C_l]` (each size
    ///   rounded up); [`VoxelFeatures::last`] is level `L`, [`VoxelFeatures::skips`] levels
    ///   `1..L-1`
    pub fn forward(&self, voxels: Tensor<5>) -> VoxelFeatures {
        let mut levels = Vec::with_capacity(self.convs.len());
        let mut x = channels_last(voxels);
        for conv in &self.convs {
            x = leaky_relu(conv.forward_channels_last(x), self.negative_slope);
            levels.push(x.clone());
        }
        let last = levels.pop().expect("init guarantees at least one level");
        VoxelFeatures { last, skips: levels }
    }

    /// Output channels of each level, finest first.
    pub fn level_channels(&self) -> Vec<usize> {
        self.convs.iter().map(|c| c.weight.lazy_shape()[0]).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_have_the_configured_channels_and_strides() {
        let device = Device::flex();
        let enc = VoxelEncoderConfig::new(vec![1, 2, 3, 4], vec![1, 2, 2]).init(&device).unwrap();
        assert_eq!(enc.level_channels(), vec![2, 3, 4]);
        let out = enc.forward(Tensor::zeros([2, 1, 8, 8, 8], &device));
        assert_eq!(out.last.dims(), [2, 2, 2, 2, 4]);
        let dims: Vec<_> = out.skips.iter().map(|s| s.dims()).collect();
        assert_eq!(dims, vec![[2, 8, 8, 8, 2], [2, 4, 4, 4, 3]]);
    }

    #[test]
    fn invalid_configs_are_refused() {
        let device = Device::flex();
        assert!(VoxelEncoderConfig::new(vec![1], vec![]).init(&device).is_err());
        assert!(VoxelEncoderConfig::new(vec![1, 2], vec![1, 2]).init(&device).is_err());
        assert!(VoxelEncoderConfig::new(vec![1, 0], vec![1]).init(&device).is_err());
        assert!(VoxelEncoderConfig::new(vec![1, 2], vec![1]).with_kernel_size(4).init(&device).is_err());
    }
}
