use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, GroupNorm, GroupNormConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::relu;

use crate::ops::conv::Conv2dFast;

/// A convolution without bias, batch normalization and ReLU: the unit every Inception
/// branch is built from (torchvision's `BasicConv2d`, batch-norm epsilon 1e-3). With
/// `group_norm`, group normalization replaces batch normalization: each image is normalized
/// on its own, so results do not depend on how a batch is split (several devices, batch 1).
#[derive(Config, Debug)]
pub struct ConvBnReluConfig {
    /// Input channels.
    pub in_channels: usize,
    /// Output channels.
    pub out_channels: usize,
    /// Square kernel side (odd).
    pub kernel: usize,
    /// Stride of the convolution (both axes).
    #[config(default = 1)]
    pub stride: usize,
    /// Groups of a group normalization instead of batch normalization (must divide `out_channels`).
    pub group_norm: Option<usize>,
}

/// See `ConvBnReluConfig`.
#[derive(Module, Debug)]
pub struct ConvBnRelu {
    conv: Conv2d,
    /// `None` with group normalization; the field keeps its name so that batch-norm weights
    /// load from files written before the choice existed.
    norm: Option<BatchNorm>,
    group_norm: Option<GroupNorm>,
}

impl ConvBnReluConfig {
    /// "Same" padding `kernel / 2`, so a stride of 1 keeps the spatial size.
    pub fn init(&self, device: &Device) -> ConvBnRelu {
        let p = self.kernel / 2;
        ConvBnRelu {
            conv: Conv2dConfig::new([self.in_channels, self.out_channels], [self.kernel, self.kernel])
                .with_stride([self.stride, self.stride])
                .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
                .with_bias(false)
                .init(device),
            norm: self
                .group_norm
                .is_none()
                .then(|| BatchNormConfig::new(self.out_channels).with_epsilon(1e-3).init(device)),
            group_norm: self
                .group_norm
                .map(|g| GroupNormConfig::new(g, self.out_channels).with_epsilon(1e-3).init(device)),
        }
    }
}

impl ConvBnRelu {
    /// # Shapes
    /// - `x`: `[batch, in_channels, h, w]`
    /// - returns `[batch, out_channels, ceil(h / stride), ceil(w / stride)]`
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let x = self.conv.forward_fast(x);
        let x = match (&self.norm, &self.group_norm) {
            (Some(n), _) => n.forward(x),
            (None, Some(n)) => n.forward(x),
            (None, None) => x,
        };
        relu(x)
    }
}
