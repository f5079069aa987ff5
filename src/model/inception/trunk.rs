use burn::nn::PaddingConfig2d;
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::prelude::*;

use super::block::{BranchWidths, InceptionBlock, InceptionBlockConfig};
use super::conv::{ConvBnRelu, ConvBnReluConfig};

/// A GoogLeNet-style trunk: stem convolutions, stages of Inception blocks separated by
/// stride-2 max pools, global average pooling.
///
/// The stem is a `stem_kernel` convolution of stride 2 to `stem_channels[0]`, a 3x3/2 max pool,
/// a 1x1 and a 3x3 convolution to `stem_channels[1]`, and another 3x3/2 max pool (GoogLeNet's
/// layers up to `pool2`). Every pool is 3x3, stride 2, rounding up (as torchvision's).
#[derive(Config, Debug, PartialEq)]
pub struct InceptionTrunkConfig {
    /// Side of the square input image.
    pub input_size: usize,
    /// Kernel side of the first (stride-2) stem convolution (odd).
    pub stem_kernel: usize,
    /// Output channels of the first stem convolution, then of its 3x3 convolution.
    pub stem_channels: [usize; 2],
    /// Inception blocks per stage; a max pool separates consecutive stages.
    pub stages: Vec<Vec<BranchWidths>>,
    /// Group normalization with this many groups instead of batch normalization in every
    /// convolution (GoogLeNet's, `None`): per-image statistics, for data-parallel training on
    /// small per-device batches. Must divide every convolution's output channels.
    pub group_norm: Option<usize>,
}

/// See `InceptionTrunkConfig`.
#[derive(Module, Debug)]
pub struct InceptionTrunk {
    stem: Vec<ConvBnRelu>,
    stages: Vec<Vec<InceptionBlock>>,
    pool: MaxPool2d,
}

impl InceptionTrunkConfig {
    /// GoogLeNet (Szegedy et al. 2015, table 1): 224 px input, blocks 3a-3b, 4a-4e, 5a-5b,
    /// 1024 features (with a true 5x5 branch, unlike torchvision's 3x3).
    pub fn paper() -> Self {
        let b = BranchWidths::new;
        InceptionTrunkConfig::new(
            224,
            7,
            [64, 192],
            vec![
                vec![b(64, [96, 128], [16, 32], 32), b(128, [128, 192], [32, 96], 64)],
                vec![
                    b(192, [96, 208], [16, 48], 64),
                    b(160, [112, 224], [24, 64], 64),
                    b(128, [128, 256], [24, 64], 64),
                    b(112, [144, 288], [32, 64], 64),
                    b(256, [160, 320], [32, 128], 128),
                ],
                vec![b(256, [160, 320], [32, 128], 128), b(384, [192, 384], [48, 128], 128)],
            ],
        )
    }

    /// A narrow trunk for 64 px inputs that trains on two CPU cores in minutes:
    /// two stages of two blocks, 144 features.
    pub fn small() -> Self {
        let b = BranchWidths::new;
        InceptionTrunkConfig::new(
            64,
            5,
            [32, 64],
            vec![
                vec![b(16, [16, 24], [4, 8], 8), b(24, [24, 32], [4, 8], 8)],
                vec![b(32, [32, 48], [8, 16], 16), b(48, [32, 64], [8, 16], 16)],
            ],
        )
    }

    /// Channels of the pooled feature vector (the last block's output, or the stem's).
    pub fn output_features(&self) -> usize {
        self.stages.iter().flatten().last().map_or(self.stem_channels[1], BranchWidths::out_channels)
    }

    /// Checks the input size, the stem kernel, the widths and the group count.
    pub fn validate(&self) -> crate::Result<()> {
        let widths_ok =
            self.stages.iter().flatten().all(|w| {
                [w.ones, w.threes_reduce, w.threes, w.fives_reduce, w.fives, w.pool_proj].iter().all(|&c| c > 0)
            });
        if self.input_size < 8 || self.stem_kernel.is_multiple_of(2) || self.stem_channels.contains(&0) || !widths_ok {
            return Err(crate::Error::InvalidArgument(format!(
                "inception trunk needs an input of at least 8 px, an odd stem kernel and positive widths, got {self:?}"
            )));
        }
        if let Some(g) = self.group_norm {
            let mut widths: Vec<usize> = self.stem_channels.to_vec();
            for w in self.stages.iter().flatten() {
                widths.extend([w.ones, w.threes_reduce, w.threes, w.fives_reduce, w.fives, w.pool_proj]);
            }
            if let Some(bad) = widths.iter().find(|&&c| g == 0 || c % g != 0) {
                return Err(crate::Error::InvalidArgument(format!(
                    "inception trunk: group_norm = {g} groups must divide every convolution's channels, not {bad}"
                )));
            }
        }
        Ok(())
    }

    /// A fresh, randomly initialized trunk.
    pub fn init(&self, device: &Device) -> InceptionTrunk {
        let [c0, c1] = self.stem_channels;
        let stem = vec![
            ConvBnReluConfig::new(3, c0, self.stem_kernel).with_stride(2).with_group_norm(self.group_norm).init(device),
            ConvBnReluConfig::new(c0, c0, 1).with_group_norm(self.group_norm).init(device),
            ConvBnReluConfig::new(c0, c1, 3).with_group_norm(self.group_norm).init(device),
        ];
        let mut in_channels = c1;
        let stages = self
            .stages
            .iter()
            .map(|stage| {
                stage
                    .iter()
                    .map(|w| {
                        let block =
                            InceptionBlockConfig::new(in_channels, *w).with_group_norm(self.group_norm).init(device);
                        in_channels = w.out_channels();
                        block
                    })
                    .collect()
            })
            .collect();
        let pool = MaxPool2dConfig::new([3, 3])
            .with_strides([2, 2])
            .with_padding(PaddingConfig2d::Valid)
            .with_ceil_mode(true)
            .init();
        InceptionTrunk { stem, stages, pool }
    }
}

impl InceptionTrunk {
    /// Spatial feature map before global pooling.
    ///
    /// # Shapes
    /// - `images`: `[batch, 3, size, size]`
    /// - returns `[batch, output_features, s, s]` (7 x 7 for the paper config at 224 px)
    pub fn features(&self, images: Tensor<4>) -> Tensor<4> {
        let mut x = self.stem[0].forward(images);
        x = self.pool.forward(x);
        x = self.stem[2].forward(self.stem[1].forward(x));
        x = self.pool.forward(x);
        for (i, stage) in self.stages.iter().enumerate() {
            if i > 0 {
                x = self.pool.forward(x);
            }
            x = stage.iter().fold(x, |x, b| b.forward(x));
        }
        x
    }

    /// Globally average-pooled features.
    ///
    /// # Shapes
    /// - `images`: `[batch, 3, size, size]`
    /// - returns `[batch, output_features]`
    pub fn forward(&self, images: Tensor<4>) -> Tensor<2> {
        let x = self.features(images);
        let [b, c, _, _] = x.dims();
        x.mean_dim(3).mean_dim(2).reshape([b, c])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    #[test]
    fn small_trunk_pools_to_its_declared_feature_size() {
        let device = Device::flex();
        let config = InceptionTrunkConfig::small();
        config.validate().unwrap();
        let trunk = config.init(&device);
        let x = Tensor::random([2, 3, 64, 64], Distribution::Default, &device);
        // 64 -> conv/2 32 -> pool 16 -> pool 8 -> pool 4 (ceil((n - 3) / 2) + 1 each).
        assert_eq!(trunk.features(x.clone()).dims(), [2, config.output_features(), 4, 4]);
        assert_eq!(trunk.forward(x).dims(), [2, 144]);
    }

    #[test]
    fn paper_trunk_has_googlenet_widths() {
        let config = InceptionTrunkConfig::paper();
        config.validate().unwrap();
        let outs: Vec<usize> = config.stages.iter().flatten().map(BranchWidths::out_channels).collect();
        // GoogLeNet table 1: 3a 256, 3b 480, 4a-4e 512 512 512 528 832, 5a 832, 5b 1024.
        assert_eq!(outs, [256, 480, 512, 512, 512, 528, 832, 832, 1024]);
        assert_eq!(config.output_features(), 1024);
    }

    #[test]
    fn paper_trunk_maps_224_to_7x7() {
        // Only the spatial arithmetic on a narrow copy (full widths are slow for a unit test).
        let mut config = InceptionTrunkConfig::paper();
        let thin = BranchWidths::new(2, [2, 2], [2, 2], 2);
        for stage in &mut config.stages {
            stage.iter_mut().for_each(|w| *w = thin);
        }
        config.stem_channels = [4, 4];
        let device = Device::flex();
        let x = Tensor::random([1, 3, 224, 224], Distribution::Default, &device);
        assert_eq!(config.init(&device).features(x).dims(), [1, 8, 7, 7]);
    }
}
