use crate::ops::conv::Conv3dFast;
use burn::config::Config;
use burn::module::Module;
use burn::nn::PaddingConfig3d;
use burn::nn::conv::{Conv3d, Conv3dConfig, ConvTranspose3d, ConvTranspose3dConfig};
use burn::tensor::{Device, Tensor};

use crate::Error;
use crate::ops::activation::leaky_relu;

/// The 3D U-Net decoder: a bottleneck convolution on the fused input, then per level an
/// upsampling `ConvTranspose3d` (k4 s2 p1: doubles the resolution), the encoder's skip of that
/// resolution concatenated after it (unless `skips` is false), and a `Conv3d` (k3 p1); every
/// convolution followed by LeakyReLU. Volumes are channels-last (`[B, D, H, W, C]`), as the
/// [`VoxelEncoder`](super::VoxelEncoder) gives them.
#[derive(Config, Debug)]
pub struct UNetDecoderConfig {
    /// Channels of the fused input (coarsest encoder level plus the tiled image feature).
    pub in_channels: usize,
    /// Output channels of the bottleneck convolution (k3 s1 p1).
    pub bottleneck_channels: usize,
    /// Output channels of each level, coarsest first (of its transposed conv and its conv).
    pub level_channels: Vec<usize>,
    /// Channels of the skip joined at each level, coarsest first: the encoder's levels before
    /// the last, in reverse. Unused (may be empty) without skips.
    pub skip_channels: Vec<usize>,
    /// Whether each level joins the encoder's skip; false gives the no-skip variant.
    #[config(default = true)]
    pub skips: bool,
    /// Slope of the LeakyReLUs for negative inputs.
    #[config(default = 0.2)]
    pub negative_slope: f64,
}

/// See [`UNetDecoderConfig`].
#[derive(Module, Debug)]
pub struct UNetDecoder {
    /// The k3 s1 p1 convolution on the fused input.
    pub bottleneck: Conv3d,
    /// Coarsest level first.
    pub ups: Vec<ConvTranspose3d>,
    /// Coarsest level first.
    pub convs: Vec<Conv3d>,
    skips: bool,
    negative_slope: f64,
}

fn conv3(channels: [usize; 2], device: &Device) -> Conv3d {
    Conv3dConfig::new(channels, [3; 3]).with_padding(PaddingConfig3d::Explicit(1, 1, 1)).init(device)
}

impl UNetDecoderConfig {
    /// # Errors
    /// [`Error::InvalidArgument`] for no level, a missing skip channel count (with skips), or a
    /// channel count of 0.
    pub fn init(&self, device: &Device) -> crate::Result<UNetDecoder> {
        let levels = self.level_channels.len();
        let skip_ok = !self.skips || self.skip_channels.len() == levels;
        let zero = self.in_channels == 0
            || self.bottleneck_channels == 0
            || self.level_channels.contains(&0)
            || (self.skips && self.skip_channels.contains(&0));
        if levels == 0 || !skip_ok || zero {
            return Err(Error::InvalidArgument(format!(
                "UNetDecoderConfig: level channels {:?} need at least one level, one skip channel count per level \
                 (skips {}, got {:?}) and no channel count of 0 (in {}, bottleneck {})",
                self.level_channels, self.skips, self.skip_channels, self.in_channels, self.bottleneck_channels
            )));
        }
        let mut ups = Vec::with_capacity(levels);
        let mut convs = Vec::with_capacity(levels);
        let mut prev = self.bottleneck_channels;
        for (l, &c) in self.level_channels.iter().enumerate() {
            let up = ConvTranspose3dConfig::new([prev, c], [4; 3]).with_stride([2; 3]).with_padding([1; 3]);
            ups.push(up.init(device));
            let skip = if self.skips { self.skip_channels[l] } else { 0 };
            convs.push(conv3([c + skip, c], device));
            prev = c;
        }
        Ok(UNetDecoder {
            bottleneck: conv3([self.in_channels, self.bottleneck_channels], device),
            ups,
            convs,
            skips: self.skips,
            negative_slope: self.negative_slope,
        })
    }
}

impl UNetDecoder {
    /// # Shapes
    /// - `fused`: `[B, n, n, n, C_in]`
    /// - `skips`: finest first, as [`VoxelFeatures::skips`](super::VoxelFeatures::skips); the
    ///   one joined at level `l` (coarsest first) is `[B, 2^(l+1) n, ..., skip_channels[l]]`.
    ///   Ignored (pass `&[]`) in the no-skip variant.
    /// - output: `[B, 2^L n, 2^L n, 2^L n, level_channels[L-1]]`
    ///
    /// # Panics
    /// With skips, when `skips` does not hold one tensor per level (a wiring error).
    pub fn forward(&self, fused: Tensor<5>, skips: &[Tensor<5>]) -> Tensor<5> {
        if self.skips {
            assert_eq!(skips.len(), self.ups.len(), "UNetDecoder: one skip per level, finest first");
        }
        let act = |x| leaky_relu(x, self.negative_slope);
        let mut x = act(self.bottleneck.forward_channels_last(fused));
        for (l, (up, conv)) in self.ups.iter().zip(&self.convs).enumerate() {
            x = act(up.forward_channels_last(x));
            if self.skips {
                x = Tensor::cat(vec![x, skips[skips.len() - 1 - l].clone()], 4);
            }
            x = act(conv.forward_channels_last(x));
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_level_doubles_the_resolution_with_and_without_skips() {
        let device = Device::flex();
        let fused = Tensor::<5>::zeros([2, 2, 2, 2, 6], &device);
        let skips = vec![Tensor::<5>::zeros([2, 8, 8, 8, 1], &device), Tensor::<5>::zeros([2, 4, 4, 4, 3], &device)];
        let with = UNetDecoderConfig::new(6, 5, vec![4, 2], vec![3, 1]).init(&device).unwrap();
        assert_eq!(with.forward(fused.clone(), &skips).dims(), [2, 8, 8, 8, 2]);
        assert_eq!(with.convs[0].weight.dims(), [4, 4 + 3, 3, 3, 3]);
        let without = UNetDecoderConfig::new(6, 5, vec![4, 2], vec![]).with_skips(false).init(&device).unwrap();
        assert_eq!(without.forward(fused, &[]).dims(), [2, 8, 8, 8, 2]);
        assert_eq!(without.convs[0].weight.dims(), [4, 4, 3, 3, 3]);
        assert_eq!(without.ups[1].weight.dims(), [4, 2, 4, 4, 4]);
    }

    #[test]
    fn invalid_configs_are_refused() {
        let device = Device::flex();
        assert!(UNetDecoderConfig::new(6, 5, vec![], vec![]).init(&device).is_err());
        assert!(UNetDecoderConfig::new(6, 5, vec![4, 2], vec![3]).init(&device).is_err());
        assert!(UNetDecoderConfig::new(6, 0, vec![4], vec![3]).init(&device).is_err());
    }
}
