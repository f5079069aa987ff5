//! What [`chamfer_distance`](super::chamfer_distance) computes: the options of pytorch3d's
//! `chamfer_distance`, as a builder.

use burn::tensor::Tensor;

use crate::ops::{BatchReduction, PointReduction};

/// The distance between two points that Chamfer sums.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ChamferNorm {
    /// Squared Euclidean distance `|x - y|^2`, as in the paper (pytorch3d `norm=2`).
    #[default]
    L2Squared,
    /// Manhattan distance `|x - y|_1` (pytorch3d `norm=1`). Neighbours are then the nearest
    /// in L1 too.
    L1,
}

/// Options of [`chamfer_distance`](super::chamfer_distance). `Default` is pytorch3d's default:
/// both directions, squared L2, mean over points, mean over the batch, no padding, no weights,
/// no normals, `abs_cosine = true`.
#[derive(Debug, Clone)]
pub struct ChamferOptions {
    /// Points of each item of `x` in use (`[B]`, each in `1..=N`); the rest is padding and
    /// ignored, whatever its values (even NaN). `None`: all N.
    pub x_lengths: Option<Vec<usize>>,
    /// Same for `y` (each in `1..=M`).
    pub y_lengths: Option<Vec<usize>>,
    /// Normals of `x` `[B, N, 3]` and `y` `[B, M, 3]` for the normal-consistency term.
    /// They need not be unit length.
    pub normals: Option<(Tensor<3>, Tensor<3>)>,
    /// Non-negative weight of each item (`[B]`): scales every per-point value of the item; the
    /// batch mean divides by the sum of the weights (by 1 when they are all zero).
    pub weights: Option<Vec<f32>>,
    /// Over the points of each item and direction; max takes the larger of the two
    /// directions' maxima (the Hausdorff distance, squared under [`ChamferNorm::L2Squared`]).
    /// The normal term has no max.
    pub point_reduction: PointReduction,
    /// Over the items; must be none when the point reduction is none.
    pub batch_reduction: BatchReduction,
    /// The point-to-point distance, used both to find neighbours and to sum.
    pub norm: ChamferNorm,
    /// Only `x -> y` (each x to its nearest y), not `y -> x`.
    pub single_directional: bool,
    /// Normal term `1 - |cos|` (orientation ignored) when true, `1 - cos` when false.
    pub abs_cosine: bool,
}

impl Default for ChamferOptions {
    fn default() -> Self {
        ChamferOptions {
            x_lengths: None,
            y_lengths: None,
            normals: None,
            weights: None,
            point_reduction: PointReduction::Mean,
            batch_reduction: BatchReduction::Mean,
            norm: ChamferNorm::L2Squared,
            single_directional: false,
            abs_cosine: true,
        }
    }
}

impl ChamferOptions {
    /// pytorch3d's defaults, as `Default`.
    pub fn new() -> Self {
        Self::default()
    }

    /// Points of each item of `x` in use (`[B]`, each in `1..=N`).
    pub fn with_x_lengths(mut self, lengths: Vec<usize>) -> Self {
        self.x_lengths = Some(lengths);
        self
    }

    /// Points of each item of `y` in use (`[B]`, each in `1..=M`).
    pub fn with_y_lengths(mut self, lengths: Vec<usize>) -> Self {
        self.y_lengths = Some(lengths);
        self
    }

    /// Normals of `x` `[B, N, 3]` and of `y` `[B, M, 3]`; adds the normal term to the output.
    pub fn with_normals(mut self, x_normals: Tensor<3>, y_normals: Tensor<3>) -> Self {
        self.normals = Some((x_normals, y_normals));
        self
    }

    /// Non-negative weight of each item (`[B]`).
    pub fn with_weights(mut self, weights: Vec<f32>) -> Self {
        self.weights = Some(weights);
        self
    }

    /// The reduction over the points of each item and direction.
    pub fn with_point_reduction(mut self, reduction: PointReduction) -> Self {
        self.point_reduction = reduction;
        self
    }

    /// The reduction over the items.
    pub fn with_batch_reduction(mut self, reduction: BatchReduction) -> Self {
        self.batch_reduction = reduction;
        self
    }

    /// The point-to-point distance.
    pub fn with_norm(mut self, norm: ChamferNorm) -> Self {
        self.norm = norm;
        self
    }

    /// Only `x -> y` when true, both directions when false.
    pub fn with_single_directional(mut self, single: bool) -> Self {
        self.single_directional = single;
        self
    }

    /// Normal term `1 - |cos|` when true, `1 - cos` when false.
    pub fn with_abs_cosine(mut self, abs_cosine: bool) -> Self {
        self.abs_cosine = abs_cosine;
        self
    }
}
