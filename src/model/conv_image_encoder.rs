use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{Linear, LinearConfig, PaddingConfig2d};
use burn::tensor::{Device, Tensor};

use crate::Error;
use crate::ops::activation::leaky_relu;
use crate::ops::conv::Conv2dFast;

/// The reference network's image encoder: `Conv2d` k3 s2 p1 layers (each halves the image,
/// rounding up), each + LeakyReLU, then the activation flattened in (C, H, W) order into a
/// `Linear` + LeakyReLU. Only the reference network uses it; DeformNet has an Inception trunk.
#[derive(Config, Debug)]
pub struct ConvImageEncoderConfig {
    /// Input channels, then each layer's output channels: `[3, 32, 64, 128, 256, 256]`.
    pub channels: Vec<usize>,
    /// Height and width of the (square) input image.
    pub image_size: usize,
    /// Length of the output feature.
    pub feature_size: usize,
    /// Slope of the LeakyReLUs for negative inputs.
    #[config(default = 0.2)]
    pub negative_slope: f64,
}

/// See [`ConvImageEncoderConfig`].
#[derive(Module, Debug)]
pub struct ConvImageEncoder {
    /// The stride-2 convolutions, first to last.
    pub convs: Vec<Conv2d>,
    /// The fully connected layer on the flattened last activation.
    pub fc: Linear,
    negative_slope: f64,
}

impl ConvImageEncoderConfig {
    /// # Errors
    /// [`Error::InvalidArgument`] for no layer or a size or channel count of 0.
    pub fn init(&self, device: &Device) -> crate::Result<ConvImageEncoder> {
        if self.channels.len() < 2 || self.channels.contains(&0) || self.image_size == 0 || self.feature_size == 0 {
            return Err(Error::InvalidArgument(format!(
                "ConvImageEncoderConfig: channels {:?} need at least one layer, all positive; image size {} and \
                 feature size {} must be positive",
                self.channels, self.image_size, self.feature_size
            )));
        }
        let convs = self
            .channels
            .windows(2)
            .map(|io| {
                Conv2dConfig::new([io[0], io[1]], [3, 3])
                    .with_stride([2, 2])
                    .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                    .init(device)
            })
            .collect();
        let side = (0..self.channels.len() - 1).fold(self.image_size, |s, _| s.div_ceil(2));
        let flat = self.channels[self.channels.len() - 1] * side * side;
        Ok(ConvImageEncoder {
            convs,
            fc: LinearConfig::new(flat, self.feature_size).init(device),
            negative_slope: self.negative_slope,
        })
    }
}

impl ConvImageEncoder {
    /// # Shapes
    /// - `image`: `[B, C_0, S, S]` (`S` the configured image size)
    /// - output: `[B, feature_size]`
    pub fn forward(&self, image: Tensor<4>) -> Tensor<2> {
        // Channels-last between the convolutions (no layout conversion around each); the fc
        // takes the last map flattened in (C, H, W) order, as PyTorch's flatten of NCHW.
        let x = image.permute([0, 2, 3, 1]);
        let x = self.convs.iter().fold(x, |x, conv| leaky_relu(conv.forward_channels_last(x), self.negative_slope));
        leaky_relu(self.fc.forward(x.permute([0, 3, 1, 2]).flatten::<2>(1, 3)), self.negative_slope)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn odd_sizes_round_up_and_the_feature_has_the_configured_length() {
        let device = Device::flex();
        let enc = ConvImageEncoderConfig::new(vec![3, 4, 5], 9, 7).init(&device).unwrap();
        // 9 -> 5 -> 3: fc takes 5 * 3 * 3.
        assert_eq!(enc.fc.weight.dims(), [45, 7]);
        assert_eq!(enc.forward(Tensor::zeros([2, 3, 9, 9], &device)).dims(), [2, 7]);
        assert!(ConvImageEncoderConfig::new(vec![3], 9, 7).init(&device).is_err());
        assert!(ConvImageEncoderConfig::new(vec![3, 4], 0, 7).init(&device).is_err());
    }
}
