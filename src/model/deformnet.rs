//! The DeformNet network (Kurenkov et al. 2017, figure 2): an image encoder and a voxel encoder
//! whose features are fused and decoded by a 3D U-Net into FFD control-point offsets.

use burn::config::Config;
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::{Device, Tensor};

use super::inception::{InceptionTrunk, InceptionTrunkConfig};
use super::{FfdHead, FfdHeadConfig, UNetDecoder, UNetDecoderConfig, VoxelEncoder, VoxelEncoderConfig, fuse_tiled};
use crate::Error;
use crate::ops::activation::leaky_relu;

/// The whole network. The voxel encoder goes from the template grid (`grid_size`^3) down to the
/// lattice resolution (`lattice_size`^3) by its strides; the image feature is tiled over that
/// last activation and concatenated along channels; the U-Net decoder climbs back up level by
/// level (joining the encoder's activation of the same resolution unless `skips` is false); the
/// head pools the decoder's output to `lattice_size`^3 x 3 offsets.
#[derive(Config, Debug, PartialEq)]
pub struct DeformNetConfig {
    /// The image encoder's trunk; its `input_size` is the image side.
    pub image: InceptionTrunkConfig,
    /// Width of the fully connected layer after the trunk: the image feature tiled over the volume.
    pub image_feature: usize,
    /// Side of the template's occupancy grid.
    #[config(default = 32)]
    pub grid_size: usize,
    /// Control points per axis, N (the cache's lattice degree + 1).
    #[config(default = 4)]
    pub lattice_size: usize,
    /// Each voxel encoder level's output channels, finest first.
    pub voxel_channels: Vec<usize>,
    /// Each voxel encoder level's stride; their product is `grid_size / lattice_size`.
    pub voxel_strides: Vec<usize>,
    /// Output channels of the decoder's bottleneck convolution on the fused volume.
    pub bottleneck: usize,
    /// Each decoder level's channels, coarsest first; every level doubles the resolution.
    pub decoder_channels: Vec<usize>,
    /// The U-Net's skip connections (false: the paper's "no skip" ablation).
    #[config(default = true)]
    pub skips: bool,
    /// Slope of the LeakyReLUs for negative inputs.
    #[config(default = 0.2)]
    pub negative_slope: f64,
    /// The head's output is multiplied by this to give the offsets (in the template's units: shapes
    /// have a unit diagonal). A tenth keeps the initial deformation small, so training starts
    /// from the template, and lets the head's weights work at their usual scale.
    #[config(default = 0.1)]
    pub offset_scale: f64,
}

/// See [`DeformNetConfig`].
#[derive(Module, Debug)]
pub struct DeformNet {
    /// The image encoder's Inception trunk.
    pub trunk: InceptionTrunk,
    /// The fully connected layer from the trunk's features to the image feature.
    pub image_fc: Linear,
    /// The voxel encoder of the template grid.
    pub voxels: VoxelEncoder,
    /// The U-Net decoder.
    pub decoder: UNetDecoder,
    /// The control-lattice head.
    pub head: FfdHead,
    negative_slope: f64,
    offset_scale: f64,
}

impl DeformNetConfig {
    /// The paper's sizes: the GoogLeNet trunk at 224 px, and the 3D part at the widths of the
    /// reference network (32^3 -> 16^3 -> 8^3 -> 4^3 and back up to 32^3, head k8 s8).
    pub fn paper() -> Self {
        DeformNetConfig::new(
            InceptionTrunkConfig::paper(),
            128,
            vec![16, 32, 64, 128],
            vec![1, 2, 2, 2],
            128,
            vec![64, 32, 16],
        )
    }

    /// Sized to train on two CPU cores: the small trunk at 64 px, and a 3D part that never
    /// convolves at full resolution (32^3 -> 16^3 by a stride-2 first level, decoder up to 16^3,
    /// head k4 s4), since stride-1 convolutions at 32^3 dominate the reference network's time.
    pub fn small() -> Self {
        DeformNetConfig::new(InceptionTrunkConfig::small(), 64, vec![8, 16, 32], vec![2, 2, 2], 32, vec![16, 8])
    }

    /// Side of the square input image.
    pub fn image_size(&self) -> usize {
        self.image.input_size
    }

    /// The decoder output's side, which the head pools down to the lattice.
    fn decoder_size(&self) -> usize {
        self.lattice_size << self.decoder_channels.len()
    }

    /// # Errors
    /// [`Error::InvalidArgument`] naming the fields that do not fit together.
    pub fn validate(&self) -> crate::Result<()> {
        self.image.validate()?;
        let bad = |m: String| Err(Error::InvalidArgument(format!("DeformNetConfig: {m}")));
        if !(self.offset_scale.is_finite() && self.offset_scale > 0.0) {
            return bad(format!("offset_scale must be finite and positive, got {}", self.offset_scale));
        }
        if self.image_feature == 0 || self.bottleneck == 0 || self.lattice_size < 2 {
            return bad(format!(
                "image_feature {} and bottleneck {} must be positive, lattice_size {} at least 2",
                self.image_feature, self.bottleneck, self.lattice_size
            ));
        }
        let reduction: usize = self.voxel_strides.iter().product();
        if reduction == 0 || self.grid_size != self.lattice_size * reduction {
            return bad(format!(
                "voxel strides {:?} take a {}^3 grid to {}^3, not to the {}^3 lattice",
                self.voxel_strides,
                self.grid_size,
                self.grid_size / reduction.max(1),
                self.lattice_size
            ));
        }
        if self.decoder_channels.is_empty() {
            return bad("the decoder needs at least one level".into());
        }
        if self.skips {
            // Level l of the decoder (coarsest first) works at lattice * 2^(l+1) and joins the
            // encoder level of that resolution.
            let mut size = self.grid_size;
            let mut sizes = Vec::new();
            for &s in &self.voxel_strides {
                size /= s;
                sizes.push(size);
            }
            let wanted: Vec<usize> = (1..=self.decoder_channels.len()).map(|l| self.lattice_size << l).collect();
            let skips: Vec<usize> = sizes[..sizes.len() - 1].iter().rev().copied().collect();
            if skips != wanted {
                return bad(format!(
                    "with skips, the decoder's levels (at {wanted:?}) must meet the encoder's levels before the last \
                     (at {skips:?}): give one decoder level per encoder level but the last"
                ));
            }
        }
        Ok(())
    }

    /// # Errors
    /// As [`validate`](Self::validate).
    pub fn init(&self, device: &Device) -> crate::Result<DeformNet> {
        self.validate()?;
        let voxels =
            VoxelEncoderConfig::new([vec![1], self.voxel_channels.clone()].concat(), self.voxel_strides.clone())
                .with_negative_slope(self.negative_slope)
                .init(device)?;
        let levels = self.voxel_channels.len();
        let skip_channels: Vec<usize> = self.voxel_channels[..levels - 1].iter().rev().copied().collect();
        let decoder = UNetDecoderConfig::new(
            self.voxel_channels[levels - 1] + self.image_feature,
            self.bottleneck,
            self.decoder_channels.clone(),
            if self.skips { skip_channels } else { Vec::new() },
        )
        .with_skips(self.skips)
        .with_negative_slope(self.negative_slope)
        .init(device)?;
        let last = *self.decoder_channels.last().expect("validated");
        Ok(DeformNet {
            trunk: self.image.init(device),
            image_fc: LinearConfig::new(self.image.output_features(), self.image_feature).init(device),
            voxels,
            decoder,
            head: FfdHeadConfig::new(last).with_downsample(self.decoder_size() / self.lattice_size).init(device),
            negative_slope: self.negative_slope,
            offset_scale: self.offset_scale,
        })
    }
}

impl DeformNet {
    /// Control-point offsets for each (image, template) pair.
    ///
    /// # Shapes
    /// - `images`: `[B, 3, S, S]` (`S` = [`DeformNetConfig::image_size`], preprocessed as the
    ///   data layer's `ImageConfig` does)
    /// - `voxels`: `[B, 1, G, G, G]` template occupancy, indexed `[b, 0, ix, iy, iz]`
    /// - output: `[B, N, N, N, 3]` offsets indexed `[b, i, j, k, xyz]`, as
    ///   [`FfdBasis::deform_grid`](crate::ops::ffd::FfdBasis::deform_grid) takes them
    pub fn forward(&self, images: Tensor<4>, voxels: Tensor<5>) -> Tensor<5> {
        let z = leaky_relu(self.image_fc.forward(self.trunk.forward(images)), self.negative_slope);
        let levels = self.voxels.forward(voxels);
        let fused = fuse_tiled(levels.last, z);
        self.head.forward(self.decoder.forward(fused, &levels.skips)).mul_scalar(self.offset_scale)
    }
}

#[cfg(test)]
#[path = "deformnet_tests.rs"]
mod tests;
