//! Floating-point operation counts of the networks' convolutions and fully connected layers,
//! from their shapes, at a given batch: the work the network benches' times are divided into.
//!
//! Dense counts, as PyTorch's profilers give them: 2 flops (a multiply and an add) per weight
//! tap per output value, padding taps included; a convolution's forward is
//! `2 * batch * out_voxels * out_channels * in_channels * taps`, a transposed convolution's
//! `2 * batch * in_voxels * in_channels * out_channels * taps`. The input gradient is the
//! transposed operation and the weight gradient the correlation of input and output gradient:
//! the same count each. A layer whose input is the network's input (image or voxels) needs no
//! input gradient, and autodiff computes none, so it counts 0. Biases, activations,
//! normalizations, pools and the FFD and loss are left out (a few per cent of the total).

use burn::module::Param;
use burn::nn::conv::{Conv2d, Conv3d, ConvTranspose3d};
use burn::nn::{Linear, PaddingConfig2d, PaddingConfig3d};
use burn::tensor::Tensor;

use super::inception::{BranchWidths, InceptionTrunkConfig};
use super::{DeformNet, DeformNetConfig, FfdHead, ReferenceNet, UNetDecoder, VoxelEncoder};

/// The flops of one layer over a batch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LayerFlops {
    /// The layer's module path (`vox.convs.1`, `decoder.ups.0`, `trunk.stages.1.0.threes.1`).
    pub name: String,
    /// Forward flops.
    pub forward: u64,
    /// 0 where the layer's input is the network's input.
    pub input_grad: u64,
    /// Weight-gradient flops.
    pub weight_grad: u64,
}

impl LayerFlops {
    /// Forward and both gradients: the layer's share of a training step.
    pub fn training(&self) -> u64 {
        self.forward + self.input_grad + self.weight_grad
    }
}

/// Every counted layer of a network, in the order the forward pass runs them.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct NetworkFlops {
    /// The counted layers, in forward order.
    pub layers: Vec<LayerFlops>,
}

impl NetworkFlops {
    /// The forward pass (a forward without autodiff, or inference).
    pub fn forward(&self) -> u64 {
        self.layers.iter().map(|l| l.forward).sum()
    }

    /// The input gradients of every layer.
    pub fn input_grad(&self) -> u64 {
        self.layers.iter().map(|l| l.input_grad).sum()
    }

    /// The weight gradients of every layer.
    pub fn weight_grad(&self) -> u64 {
        self.layers.iter().map(|l| l.weight_grad).sum()
    }

    /// Forward, input and weight gradients: a training step (the optimizer's update aside).
    pub fn training(&self) -> u64 {
        self.layers.iter().map(LayerFlops::training).sum()
    }

    /// The [`ReferenceNet`] on `[batch, 3, image_size, image_size]` images and
    /// `[batch, 1, grid_size, grid_size, grid_size]` voxels (128 and 32 for the PyTorch
    /// reference's data).
    pub fn reference_net(net: &ReferenceNet, image_size: usize, grid_size: usize, batch: usize) -> Self {
        let mut count = Counter { batch, flops: NetworkFlops::default() };
        let mut side = [image_size; 2];
        for (i, conv) in net.img.convs.iter().enumerate() {
            side = count.conv2d(format!("img.convs.{i}"), conv, side, i > 0);
        }
        count.linear("img.fc".into(), &net.img.fc);
        count.voxel_unet(&net.vox, &net.decoder, &net.head, grid_size);
        count.flops
    }

    /// A [`DeformNet`] built from `config`, at `config`'s image and grid sizes. The Inception
    /// trunk is counted from `config.image` (its modules keep their layers private).
    pub fn deformnet(net: &DeformNet, config: &DeformNetConfig, batch: usize) -> Self {
        let mut count = Counter { batch, flops: NetworkFlops::default() };
        count.inception_trunk(&config.image);
        count.linear("image_fc".into(), &net.image_fc);
        count.voxel_unet(&net.voxels, &net.decoder, &net.head, config.grid_size);
        count.flops
    }
}

/// Output size of a convolution along one axis.
fn conv_out(size: usize, kernel: usize, stride: usize, padding: [usize; 2]) -> usize {
    (size + padding[0] + padding[1] - kernel) / stride + 1
}

/// GoogLeNet's 3x3 stride-2 max pools, rounding up.
fn pool_out(size: usize) -> usize {
    (size - 3).div_ceil(2) + 1
}

fn dims<const D: usize>(param: &Param<Tensor<D>>) -> [usize; D] {
    param.lazy_shape().dims()
}

struct Counter {
    batch: usize,
    flops: NetworkFlops,
}

impl Counter {
    /// One layer of `macs` multiply-adds per batch item, each gradient as many.
    fn push(&mut self, name: String, macs: usize, input_grad: bool) {
        let flops = 2 * (self.batch * macs) as u64;
        let layer =
            LayerFlops { name, forward: flops, input_grad: if input_grad { flops } else { 0 }, weight_grad: flops };
        self.flops.layers.push(layer);
    }

    /// A convolution of `taps` weight taps per channel pair over `out_voxels` output voxels.
    fn conv(&mut self, name: String, channels: [usize; 2], taps: usize, out_voxels: usize, input_grad: bool) {
        self.push(name, out_voxels * channels[0] * channels[1] * taps, input_grad);
    }

    fn conv2d(&mut self, name: String, conv: &Conv2d, size: [usize; 2], input_grad: bool) -> [usize; 2] {
        let [out_channels, in_per_group, kh, kw] = dims(&conv.weight);
        let padding = match conv.padding {
            PaddingConfig2d::Explicit(top, left, bottom, right) => [[top, bottom], [left, right]],
            PaddingConfig2d::Same => [[(kh - 1) / 2, kh / 2], [(kw - 1) / 2, kw / 2]],
            PaddingConfig2d::Valid => [[0, 0]; 2],
        };
        let out = [0, 1].map(|a| conv_out(size[a], conv.kernel_size[a], conv.stride[a], padding[a]));
        self.conv(name, [in_per_group, out_channels], kh * kw, out[0] * out[1], input_grad);
        out
    }

    fn conv3d(&mut self, name: String, conv: &Conv3d, size: [usize; 3], input_grad: bool) -> [usize; 3] {
        let [out_channels, in_per_group, kd, kh, kw] = dims(&conv.weight);
        let padding = match conv.padding {
            PaddingConfig3d::Explicit(d, h, w) => [[d; 2], [h; 2], [w; 2]],
            PaddingConfig3d::Same => [kd, kh, kw].map(|k| [(k - 1) / 2, k / 2]),
            PaddingConfig3d::Valid => [[0, 0]; 3],
        };
        let out = [0, 1, 2].map(|a| conv_out(size[a], conv.kernel_size[a], conv.stride[a], padding[a]));
        self.conv(name, [in_per_group, out_channels], kd * kh * kw, out.iter().product(), input_grad);
        out
    }

    /// Every input voxel scatters its channels through all taps.
    fn conv_transpose3d(&mut self, name: String, conv: &ConvTranspose3d, size: [usize; 3]) -> [usize; 3] {
        let [in_channels, out_per_group, kd, kh, kw] = dims(&conv.weight);
        self.conv(name, [in_channels, out_per_group], kd * kh * kw, size.iter().product(), true);
        [0, 1, 2]
            .map(|a| (size[a] - 1) * conv.stride[a] + conv.kernel_size[a] + conv.padding_out[a] - 2 * conv.padding[a])
    }

    /// Every fully connected layer here follows a convolution, so its input needs a gradient.
    fn linear(&mut self, name: String, linear: &Linear) {
        let [inputs, outputs] = dims(&linear.weight);
        self.push(name, inputs * outputs, true);
    }

    /// The voxel encoder from the `grid`^3 input, the U-Net decoder from its last level, the head.
    fn voxel_unet(&mut self, vox: &VoxelEncoder, decoder: &UNetDecoder, head: &FfdHead, grid: usize) {
        let mut size = [grid; 3];
        for (i, conv) in vox.convs.iter().enumerate() {
            size = self.conv3d(format!("vox.convs.{i}"), conv, size, i > 0);
        }
        size = self.conv3d("decoder.bottleneck".into(), &decoder.bottleneck, size, true);
        for (l, (up, conv)) in decoder.ups.iter().zip(&decoder.convs).enumerate() {
            size = self.conv_transpose3d(format!("decoder.ups.{l}"), up, size);
            size = self.conv3d(format!("decoder.convs.{l}"), conv, size, true);
        }
        self.conv3d("head.conv".into(), &head.conv, size, true);
    }

    /// GoogLeNet's layers (see [`InceptionTrunkConfig`]): "same"-padded convolutions, so a
    /// stride-`s` layer gives `ceil(side / s)`.
    fn inception_trunk(&mut self, config: &InceptionTrunkConfig) {
        let [c0, c1] = config.stem_channels;
        let mut side = config.input_size.div_ceil(2);
        let square = |side: usize| side * side;
        let k = config.stem_kernel;
        self.conv("trunk.stem.0".into(), [3, c0], k * k, square(side), false);
        side = pool_out(side);
        self.conv("trunk.stem.1".into(), [c0, c0], 1, square(side), true);
        self.conv("trunk.stem.2".into(), [c0, c1], 9, square(side), true);
        side = pool_out(side);
        let mut in_channels = c1;
        for (s, stage) in config.stages.iter().enumerate() {
            if s > 0 {
                side = pool_out(side);
            }
            for (b, w) in stage.iter().enumerate() {
                self.inception_block(&format!("trunk.stages.{s}.{b}"), in_channels, w, square(side));
                in_channels = w.out_channels();
            }
        }
    }

    fn inception_block(&mut self, name: &str, in_channels: usize, w: &BranchWidths, voxels: usize) {
        let branches = [
            ("ones", [in_channels, w.ones], 1),
            ("threes.0", [in_channels, w.threes_reduce], 1),
            ("threes.1", [w.threes_reduce, w.threes], 9),
            ("fives.0", [in_channels, w.fives_reduce], 1),
            ("fives.1", [w.fives_reduce, w.fives], 25),
            ("pool_proj", [in_channels, w.pool_proj], 1),
        ];
        for (branch, channels, taps) in branches {
            self.conv(format!("{name}.{branch}"), channels, taps, voxels, true);
        }
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::Device;

    use super::*;
    use crate::model::ReferenceNetConfig;

    fn layer<'a>(flops: &'a NetworkFlops, name: &str) -> &'a LayerFlops {
        flops.layers.iter().find(|l| l.name == name).unwrap_or_else(|| panic!("no layer {name}"))
    }

    #[test]
    fn reference_layers_match_hand_counts() {
        // netsmall: voxel channels 1 -> 4 -> 8 -> 16 -> 32, strides 1, 2, 2, 2 from 32^3.
        let net = ReferenceNetConfig::new(4).init(&Device::flex()).unwrap();
        let batch = 3;
        let flops = NetworkFlops::reference_net(&net, 128, 32, batch);
        // vox.convs.1: 4 -> 8 channels, k3 s2 p1 from 32^3 to 16^3.
        let e2 = layer(&flops, "vox.convs.1");
        let want = 2 * batch as u64 * 16 * 16 * 16 * 8 * 4 * 3 * 3 * 3;
        assert_eq!((e2.forward, e2.input_grad, e2.weight_grad), (want, want, want));
        // The first layers convolve the inputs, which need no gradient.
        let e1 = layer(&flops, "vox.convs.0");
        assert_eq!((e1.forward, e1.input_grad), (2 * batch as u64 * 32 * 32 * 32 * 4 * 3 * 3 * 3, 0));
        assert_eq!(layer(&flops, "img.convs.0").input_grad, 0);
        // img.convs.1: 8 -> 16 channels, k3 s2 p1 from 64^2 to 32^2.
        assert_eq!(layer(&flops, "img.convs.1").forward, 2 * batch as u64 * 32 * 32 * 16 * 8 * 3 * 3);
        // decoder.ups.0: bottleneck 32 -> 16 channels, k4 s2 from the 4^3 coarsest level.
        assert_eq!(layer(&flops, "decoder.ups.0").forward, 2 * batch as u64 * 4 * 4 * 4 * 32 * 16 * 4 * 4 * 4);
        // decoder.convs.2 at 32^3: (4 + 4 skip) -> 4 channels; head: 4 -> 3 channels, k8 s8 to 4^3.
        assert_eq!(layer(&flops, "decoder.convs.2").forward, 2 * batch as u64 * 32 * 32 * 32 * 4 * 8 * 27);
        assert_eq!(layer(&flops, "head.conv").forward, 2 * batch as u64 * 4 * 4 * 4 * 3 * 4 * 8 * 8 * 8);
        // img.fc: 64 channels x 4^2 -> 32.
        assert_eq!(layer(&flops, "img.fc").forward, 2 * batch as u64 * 64 * 16 * 32);
    }

    #[test]
    fn totals_are_the_sums_of_the_layers_and_scale_with_the_batch() {
        let net = ReferenceNetConfig::new(4).init(&Device::flex()).unwrap();
        let one = NetworkFlops::reference_net(&net, 128, 32, 1);
        let sixteen = NetworkFlops::reference_net(&net, 128, 32, 16);
        // 5 image convolutions and the fc, 4 voxel levels, bottleneck, 3 x (up, conv), head.
        assert_eq!(one.layers.len(), 5 + 1 + 4 + 1 + 6 + 1);
        let by_hand = |f: fn(&LayerFlops) -> u64| one.layers.iter().map(f).sum::<u64>();
        assert_eq!(one.forward(), by_hand(|l| l.forward));
        assert_eq!(one.input_grad(), by_hand(|l| l.input_grad));
        assert_eq!(one.weight_grad(), by_hand(|l| l.weight_grad));
        assert_eq!(one.training(), one.forward() + one.input_grad() + one.weight_grad());
        assert_eq!(sixteen.training(), 16 * one.training());
    }

    #[test]
    fn small_deformnet_counts_every_layer_at_its_resolution() {
        let config = DeformNetConfig::small();
        let net = config.init(&Device::flex()).unwrap();
        let flops = NetworkFlops::deformnet(&net, &config, 2);
        // Stem 3, 4 blocks of 6, fc; 3 voxel levels, bottleneck, 2 x (up, conv), head.
        assert_eq!(flops.layers.len(), 3 + 4 * 6 + 1 + 3 + 1 + 4 + 1);
        // 64 px: stem conv k5 s2 to 32^2; pools to 16^2, 8^2 (stage 0) and 4^2 (stage 1).
        assert_eq!(layer(&flops, "trunk.stem.0").forward, 2 * 2 * 32 * 32 * 32 * 3 * 5 * 5);
        assert_eq!(layer(&flops, "trunk.stem.2").forward, 2 * 2 * 16 * 16 * 64 * 32 * 3 * 3);
        // Block 1.1 takes block 1.0's 32 + 48 + 16 + 16 = 112 channels; its 5x5 branch 8 -> 16.
        assert_eq!(layer(&flops, "trunk.stages.1.1.pool_proj").forward, 2 * 2 * 4 * 4 * 16 * 112);
        assert_eq!(layer(&flops, "trunk.stages.1.1.fives.1").forward, 2 * 2 * 4 * 4 * 16 * 8 * 25);
        // The first level is stride 2: 32^3 -> 16^3, 1 -> 8 channels.
        assert_eq!(layer(&flops, "vox.convs.0").forward, 2 * 2 * 16 * 16 * 16 * 8 * 27);
        // 144 trunk features -> 64.
        assert_eq!(layer(&flops, "image_fc").forward, 2 * 2 * 144 * 64);
    }
}
