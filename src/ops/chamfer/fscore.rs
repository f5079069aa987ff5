//! F-score at a distance threshold (Tatarchenko et al. 2019, "What do single-view 3D
//! reconstruction networks learn?").

use burn::tensor::{Int, Tensor};

use super::ChamferNorm;
use super::input::{CloudPair, padding_mask, zero_padding};
use super::nearest::{gathered_distance, search};
use crate::ops::host::read_vec;
use crate::{Error, Result};

/// Per-item precision, recall and F-score, each in `[0, 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct FScore {
    /// Fraction of the points of `x` (the reconstruction) closer than the threshold to `y`.
    pub precision: Vec<f32>,
    /// Fraction of the points of `y` (the ground truth) closer than the threshold to `x`.
    pub recall: Vec<f32>,
    /// `2 P R / (P + R)`, 0 when both are 0.
    pub fscore: Vec<f32>,
}

/// F-score of reconstruction `x` against ground truth `y` at Euclidean (not squared)
/// distance `threshold`: a point counts when its nearest neighbour in the other cloud is
/// strictly closer than `threshold`.
///
/// # Shapes
/// - `x`: `[B, N, 3]`, `y`: `[B, M, 3]`
/// - output: `[B]` per field
pub fn fscore(x: Tensor<3>, y: Tensor<3>, threshold: f32) -> Result<FScore> {
    fscore_padded(x, y, threshold, None, None)
}

/// [`fscore`] of padded batches: `x_lengths[b]`, `y_lengths[b]` points of each item are used.
///
/// # Shapes
/// - `x`: `[B, N, 3]`, `y`: `[B, M, 3]`, `x_lengths`, `y_lengths`: `[B]`
/// - output: `[B]` per field
pub fn fscore_padded(
    x: Tensor<3>,
    y: Tensor<3>,
    threshold: f32,
    x_lengths: Option<&[usize]>,
    y_lengths: Option<&[usize]>,
) -> Result<FScore> {
    const OP: &str = "fscore";
    if !(threshold.is_finite() && threshold > 0.0) {
        return Err(Error::InvalidArgument(format!("{OP}: threshold must be finite and positive, got {threshold}")));
    }
    let pair = CloudPair::new(OP, &x, &y, x_lengths, y_lengths)?;
    let x = zero_padding(x.inner(), &pair.x_len);
    let y = zero_padding(y.inner(), &pair.y_len);
    let (idx_xy, idx_yx) = search(OP, &x, &y, &pair, ChamferNorm::L2Squared, true)?;
    let threshold_sq = f64::from(threshold) * f64::from(threshold);
    let fraction_within =
        |query: &Tensor<3>, reference: &Tensor<3>, idx: Tensor<2, Int>, lengths: &[usize]| -> Result<Vec<f32>> {
            let [b, p, _] = query.dims();
            let d = gathered_distance(query.clone(), reference.clone(), idx, ChamferNorm::L2Squared)
                .mask_fill(padding_mask(lengths, p, &query.device()), f32::INFINITY);
            let counts = d.lower_elem(threshold_sq).int().sum_dim(1).reshape([b]);
            let counts = read_vec::<i64, 1, _>(OP, counts)?;
            Ok(counts.iter().zip(lengths).map(|(&c, &l)| c as f32 / l as f32).collect())
        };
    let precision = fraction_within(&x, &y, idx_xy, &pair.x_len)?;
    let idx_yx = idx_yx.ok_or_else(|| Error::shape(OP, "internal: missing y -> x neighbours"))?;
    let recall = fraction_within(&y, &x, idx_yx, &pair.y_len)?;
    let fscore =
        precision.iter().zip(&recall).map(|(&p, &r)| if p + r > 0.0 { 2.0 * p * r / (p + r) } else { 0.0 }).collect();
    Ok(FScore { precision, recall, fscore })
}
