use burn::nn::PaddingConfig2d;
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::prelude::*;
use serde::{Deserialize, Serialize};

use super::conv::{ConvBnRelu, ConvBnReluConfig};

/// Output channels of the four branches of one Inception block (GoogLeNet's table 1 columns).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct BranchWidths {
    /// 1x1 branch.
    pub ones: usize,
    /// 1x1 reduction before the 3x3 convolution, then the 3x3 output.
    pub threes_reduce: usize,
    /// 3x3 branch output.
    pub threes: usize,
    /// 1x1 reduction before the 5x5 convolution, then the 5x5 output.
    pub fives_reduce: usize,
    /// 5x5 branch output.
    pub fives: usize,
    /// 1x1 projection after the 3x3 max pool.
    pub pool_proj: usize,
}

impl BranchWidths {
    /// Widths from the 1x1 branch, `[reduce, out]` of the 3x3 and 5x5 branches, and the pool projection.
    pub const fn new(ones: usize, threes: [usize; 2], fives: [usize; 2], pool_proj: usize) -> Self {
        BranchWidths {
            ones,
            threes_reduce: threes[0],
            threes: threes[1],
            fives_reduce: fives[0],
            fives: fives[1],
            pool_proj,
        }
    }

    /// Channels of the block's output (the four branches concatenated).
    pub fn out_channels(&self) -> usize {
        self.ones + self.threes + self.fives + self.pool_proj
    }
}

/// One Inception block: 1x1, 1x1 -> 3x3, 1x1 -> 5x5 and 3x3 max pool -> 1x1 branches at the
/// same resolution, concatenated along channels.
#[derive(Config, Debug)]
pub struct InceptionBlockConfig {
    /// Channels of the block's input.
    pub in_channels: usize,
    /// Output channels of the four branches.
    pub widths: BranchWidths,
    /// Group normalization with this many groups instead of batch normalization.
    pub group_norm: Option<usize>,
}

/// See `InceptionBlockConfig`.
#[derive(Module, Debug)]
pub struct InceptionBlock {
    ones: ConvBnRelu,
    threes: Vec<ConvBnRelu>,
    fives: Vec<ConvBnRelu>,
    pool: MaxPool2d,
    pool_proj: ConvBnRelu,
}

impl InceptionBlockConfig {
    /// A fresh, randomly initialized block.
    pub fn init(&self, device: &Device) -> InceptionBlock {
        let w = &self.widths;
        let conv =
            |i: usize, o: usize, k: usize| ConvBnReluConfig::new(i, o, k).with_group_norm(self.group_norm).init(device);
        InceptionBlock {
            ones: conv(self.in_channels, w.ones, 1),
            threes: vec![conv(self.in_channels, w.threes_reduce, 1), conv(w.threes_reduce, w.threes, 3)],
            fives: vec![conv(self.in_channels, w.fives_reduce, 1), conv(w.fives_reduce, w.fives, 5)],
            pool: MaxPool2dConfig::new([3, 3])
                .with_strides([1, 1])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(),
            pool_proj: conv(self.in_channels, w.pool_proj, 1),
        }
    }
}

impl InceptionBlock {
    /// # Shapes
    /// - `x`: `[batch, in_channels, h, w]`
    /// - returns `[batch, widths.out_channels(), h, w]`
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let chain = |convs: &[ConvBnRelu], x: Tensor<4>| convs.iter().fold(x, |x, c| c.forward(x));
        let branches = vec![
            self.ones.forward(x.clone()),
            chain(&self.threes, x.clone()),
            chain(&self.fives, x.clone()),
            self.pool_proj.forward(self.pool.forward(x)),
        ];
        Tensor::cat(branches, 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn branches_concatenate_along_channels_at_the_input_resolution() {
        let device = Device::flex();
        let widths = BranchWidths::new(3, [2, 4], [1, 2], 5);
        let block = InceptionBlockConfig::new(6, widths).init(&device);
        let y = block.forward(Tensor::random([2, 6, 7, 5], burn::tensor::Distribution::Default, &device));
        assert_eq!(y.dims(), [2, 14, 7, 5]);
        assert_eq!(widths.out_channels(), 14);
    }
}
