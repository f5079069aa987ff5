//! Network building blocks for DeformNet, the retrieval embedding and the reference network.
//!
//! [`inception`] is the GoogLeNet-style image trunk; [`embedding`] puts the retrieval head on it.
//!
//! The 3D parts ([`VoxelEncoder`], [`fuse_tiled`], [`UNetDecoder`], [`FfdHead`]) and the loss
//! ([`DeformationLoss`]) are shared by every model; [`ConvImageEncoder`] and
//! [`ReferenceNet`] exist to reproduce the independent PyTorch reference network of
//! `tests/refdata/README.md` (weights, outputs, gradients), which pins down the layouts and
//! conventions the real model relies on. [`TorchStateDict`] loads PyTorch weights exported
//! as `.npz`.

mod conv_image_encoder;
mod deformation_loss;
mod deformnet;
pub mod embedding;
mod ffd_head;
mod flops;
mod fusion;
pub mod inception;
mod param_path;
mod preset;
mod reference_net;
mod torch_state;
mod unet_decoder;
mod voxel_encoder;

pub use conv_image_encoder::{ConvImageEncoder, ConvImageEncoderConfig};
pub use deformation_loss::{Deformation, DeformationLoss, DeformationTerms, PointLoss, chamfer_deformation_loss};
pub use deformnet::{DeformNet, DeformNetConfig};
pub use ffd_head::{FfdHead, FfdHeadConfig};
pub use flops::{LayerFlops, NetworkFlops};
pub use fusion::fuse_tiled;
pub use preset::{NetworkChoice, NetworkPreset};
pub use reference_net::{ReferenceNet, ReferenceNetConfig};
pub use torch_state::TorchStateDict;
pub use unet_decoder::{UNetDecoder, UNetDecoderConfig};
pub use voxel_encoder::{VoxelEncoder, VoxelEncoderConfig, VoxelFeatures};
