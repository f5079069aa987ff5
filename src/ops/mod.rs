//! Differentiable geometry ops on burn tensors: FFD, Chamfer, EMD and the deformation regularizers,
//! plus the convolutions and the activation the networks run on (their own kernels and backward).
//!
//! Every op validates its inputs and says what it expected; all run on every backend.

pub mod activation;
pub mod chamfer;
pub mod conv;
pub mod emd;
pub mod ffd;
mod flex_slices;
pub mod host;
pub mod reduction;
pub mod regularize;

pub use reduction::{BatchReduction, PointReduction};
