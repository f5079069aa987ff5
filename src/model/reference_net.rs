use std::path::Path;

use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};

use super::{
    ConvImageEncoder, ConvImageEncoderConfig, FfdHead, FfdHeadConfig, TorchStateDict, UNetDecoder, UNetDecoderConfig,
    VoxelEncoder, VoxelEncoderConfig, fuse_tiled,
};
use crate::Error;

/// The DeformNet-shaped reference network of `tests/refdata/README.md`, whose weights,
/// outputs and gradients an independent PyTorch implementation provides. Width divisor 1 is
/// `net` (3,681,987 parameters), 4 is `netsmall` (235,251): every channel count but the
/// inputs' divided by it.
#[derive(Config, Debug)]
pub struct ReferenceNetConfig {
    /// Divides every channel count but the inputs': 1 (`net`) or 4 (`netsmall`).
    pub width_divisor: usize,
}

/// See [`ReferenceNetConfig`].
#[derive(Module, Debug)]
pub struct ReferenceNet {
    /// The image encoder.
    pub img: ConvImageEncoder,
    /// The voxel encoder.
    pub vox: VoxelEncoder,
    /// The U-Net decoder.
    pub decoder: UNetDecoder,
    /// The control-lattice head.
    pub head: FfdHead,
}

/// Full-width channel counts of the reference network.
const IMAGE_CHANNELS: [usize; 5] = [32, 64, 128, 256, 256];
const IMAGE_FEATURE: usize = 128;
const VOXEL_CHANNELS: [usize; 4] = [16, 32, 64, 128];
const BOTTLENECK: usize = 128;
/// Input image side and voxel grid side.
const IMAGE_SIZE: usize = 128;
const GRID_SIZE: usize = 32;
const LATTICE_SIZE: usize = 4;

impl ReferenceNetConfig {
    /// # Errors
    /// [`Error::InvalidArgument`] for a divisor of 0 or one that leaves a layer without channels (above 16).
    pub fn init(&self, device: &Device) -> crate::Result<ReferenceNet> {
        let d = self.width_divisor;
        if d == 0 || VOXEL_CHANNELS[0] / d == 0 {
            return Err(Error::InvalidArgument(format!(
                "ReferenceNetConfig: width divisor {d} must be in 1..={}",
                VOXEL_CHANNELS[0]
            )));
        }
        let div = |cs: &[usize]| cs.iter().map(|c| c / d).collect::<Vec<_>>();
        let image_channels = [vec![3], div(&IMAGE_CHANNELS)].concat();
        let voxel_channels = [vec![1], div(&VOXEL_CHANNELS)].concat();
        let levels = voxel_channels.len() - 1;
        // Decoder levels mirror the encoder's levels below the last, coarsest first.
        let mut skip_channels = voxel_channels[1..levels].to_vec();
        skip_channels.reverse();
        let strides = [vec![1], vec![2; levels - 1]].concat();
        let (image_feature, bottleneck) = (IMAGE_FEATURE / d, BOTTLENECK / d);
        Ok(ReferenceNet {
            img: ConvImageEncoderConfig::new(image_channels, IMAGE_SIZE, image_feature).init(device)?,
            vox: VoxelEncoderConfig::new(voxel_channels.clone(), strides).init(device)?,
            decoder: UNetDecoderConfig::new(
                voxel_channels[levels] + image_feature,
                bottleneck,
                skip_channels.clone(),
                skip_channels,
            )
            .init(device)?,
            head: FfdHeadConfig::new(voxel_channels[1]).with_downsample(GRID_SIZE / LATTICE_SIZE).init(device),
        })
    }
}

impl ReferenceNet {
    /// The control-lattice offsets for each image and template voxelization.
    ///
    /// # Shapes
    /// - `image`: `[B, 3, 128, 128]`
    /// - `voxels`: `[B, 1, 32, 32, 32]` indexed `[b, 0, ix, iy, iz]`
    /// - output: `[B, 4, 4, 4, 3]` indexed `[b, i, j, k, xyz]`
    pub fn forward(&self, image: Tensor<4>, voxels: Tensor<5>) -> Tensor<5> {
        let z = self.img.forward(image);
        let features = self.vox.forward(voxels);
        let grid = self.decoder.forward(fuse_tiled(features.last, z), &features.skips);
        self.head.forward(grid)
    }

    /// This network with the weights of a PyTorch state dict saved as `.npz` (keys
    /// `img.c1.weight` ... `head.bias`, see [`ReferenceNet::torch_key`]).
    ///
    /// # Errors
    /// The file's read errors; [`Error::Format`] naming the file and key for a missing or
    /// unexpected key or a shape that does not fit this network's width.
    pub fn load_torch_npz(self, path: impl AsRef<Path>) -> crate::Result<Self> {
        TorchStateDict::read(path)?.load_into(self, Self::torch_key)
    }

    /// The PyTorch key of a parameter path of this module (`decoder.ups.0.weight` -> `up3.weight`).
    pub fn torch_key(path: &str) -> Option<String> {
        let (module, rest) = path.split_once('.')?;
        let (inner, param) = rest.rsplit_once('.')?;
        let levels = VOXEL_CHANNELS.len() - 1;
        // Decoder levels are numbered from the finest (1) in PyTorch, listed coarsest first here.
        let level = |i: usize| levels.checked_sub(i).filter(|&l| l > 0);
        let indexed = |prefix: &str| inner.strip_prefix(prefix).and_then(|i| i.parse::<usize>().ok());
        let name = match (module, inner) {
            ("img", "fc") => "img_fc".to_string(),
            ("img", _) => format!("img.c{}", indexed("convs.")? + 1),
            ("vox", _) => format!("vox.e{}", indexed("convs.")? + 1),
            ("decoder", "bottleneck") => "bott".to_string(),
            ("decoder", _) if inner.starts_with("ups.") => {
                format!("up{}", level(indexed("ups.")?)?)
            }
            ("decoder", _) => format!("dec{}", level(indexed("convs.")?)?),
            ("head", "conv") => "head".to_string(),
            _ => return None,
        };
        Some(format!("{name}.{param}"))
    }
}

#[cfg(test)]
#[path = "reference_net_tests.rs"]
mod tests;
