//! Differentiable geometry ops on burn tensors: FFD, Chamfer, EMD and the deformation regularizers.
//!
//! Every op validates its inputs and says what it expected; all run on every backend.

pub mod chamfer;
pub mod conv;
pub mod emd;
pub mod ffd;
pub mod host;
pub mod reduction;
pub mod regularize;

pub use reduction::{BatchReduction, PointReduction};
