//! DeformNet: single-image 3D reconstruction by template retrieval and learned
//! free-form deformation (Kurenkov et al., 2017), on burn 0.22.
//!
//! Layers, lowest first (each imports only from those below it):
//! - [`geometry`]: point clouds, triangle meshes, sampling, voxelization, normalization, the FFD lattice.
//! - [`io`] (OBJ, PLY, binvox, images, `.npy`/`.npz`, atomic writes) and [`render`] (the software
//!   rasterizer and the 3D-R2N2 camera), both on top of `geometry`.
//! - [`ops`]: differentiable FFD, Chamfer, EMD and the deformation regularizers on burn tensors
//!   (on `geometry`, and `io` for cached EMD correspondences), and reading tensors back to the host
//!   ([`ops::host`]).
//! - [`data`]: ShapeNet / 3D-R2N2 layouts, the procedural generator ([`data::synth`]), the
//!   preprocessing cache and training batches (on `io`, `render` and `geometry`).
//! - [`model`]: the networks' burn modules: the Inception trunk and the retrieval embedding, the
//!   voxel encoder, U-Net decoder, FFD head and fusion, the one training loss, PyTorch `.npz` weights
//!   and the reference network (on `ops`).
//! - [`retrieval`]: metric-learning losses, augmentation, the shape index and the retrieval
//!   template sampler (on `model` and `data`).
//! - [`train`] and [`eval`]: the one run driver ([`train::drive`]: a run folder's rules and the
//!   step loop) with the tasks it drives (DeformNet, the retrieval embedding) and what they share
//!   (checkpoints that resume exactly, the configuration record and metrics log); the evaluations.
//!
//! Leaves that any layer may use: [`error`] (the one error enum), [`progress`] (the callback long
//! jobs report through) and [`backend`] (which burn [`Device`](burn::tensor::Device) to run on; the
//! library takes a `&Device`, only the binary picks one).

// Numeric code throughout: `!(x > 0.0)` is how a check rejects NaN as well, counted loops index
// several arrays (or fixed-size accumulators) at once, and a few tuples of tensors are clearest
// spelled out.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop, clippy::type_complexity)]
#![warn(missing_docs)]

pub mod backend;
pub mod data;
pub mod error;
pub mod eval;
pub mod geometry;
pub mod io;
pub mod model;
pub mod ops;
pub mod progress;
pub mod reconstruct;
pub mod render;
pub mod retrieval;
pub mod train;

#[cfg(test)]
mod testing;

pub use error::{CheckpointProblem, Error, Result};
