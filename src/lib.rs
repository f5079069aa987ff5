//! DeformNet: single-image 3D reconstruction by template retrieval and learned
//! free-form deformation (Kurenkov et al., 2017), on burn 0.22.
//!
//! Layers, lowest first (each imports only from those below it):
//! - [`geometry`]: point clouds, triangle meshes, sampling, voxelization, normalization.
//! - [`io`]: OBJ, PLY, binvox, images, `.npy`.
//! - [`ops`]: differentiable FFD, Chamfer and EMD on burn tensors.
//! - [`render`] and [`data`]: the software renderer, dataset layouts and the synthetic generator.
//! - [`model`]: the Inception trunk and the retrieval embedding network.
//! - [`retrieval`]: metric-learning losses, the shape index and the retrieval template sampler.
//! - [`train`] and [`eval`]: training loops and evaluations (the retrieval embedding).
//! - [`backend`]: picking a burn [`Device`](burn::tensor::Device) at run time.

pub mod backend;
pub mod data;
pub mod error;
pub mod eval;
pub mod geometry;
pub mod io;
pub mod model;
pub mod ops;
pub mod progress;
pub mod render;
pub mod retrieval;
pub mod train;

#[cfg(test)]
mod testing;

pub use error::{Error, Result};
