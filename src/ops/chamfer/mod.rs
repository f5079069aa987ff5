//! Chamfer distance between point sets, differentiable, on every backend.
//!
//! Nearest neighbours are found off the autodiff graph: a kiddo KD-tree per item on the host
//! CPU backends (flex, ndarray), tiled brute force with tensor ops elsewhere (wgpu). The
//! distances are then recomputed from the gathered neighbours with ordinary tensor ops, so
//! gradients reach both clouds and every backend returns the same values. On the CPU
//! backends the mean and sum reductions (the training loss) skip the gathers: value and
//! gradients come in closed form from the host (`closed_form`), tied to the inputs by a
//! product whose value is exactly zero.
//!
//! The options and their semantics follow pytorch3d's `pytorch3d.loss.chamfer_distance`;
//! the differences are listed on [`chamfer_distance`].

pub(crate) mod closed_form;
pub(crate) mod distance;
mod fscore;
mod input;
mod kdtree;
mod nearest;
mod options;
mod output;
mod tiled;

#[cfg(test)]
mod tests;

pub use distance::chamfer_distance;
pub use fscore::{FScore, fscore, fscore_padded};
pub use nearest::{NearestNeighbors, nearest_neighbors};
pub use options::{ChamferNorm, ChamferOptions};
pub use output::{ChamferOutput, ChamferValue};
