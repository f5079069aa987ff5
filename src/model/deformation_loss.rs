//! DeformNet's training objective, one definition for the training loop, the benchmarks and the
//! tests: the point-set term between the deformed templates and the targets, plus the offset
//! regularizers.

use burn::tensor::{Int, Tensor};
use serde::{Deserialize, Serialize};

use crate::ops::BatchReduction;
use crate::ops::chamfer::{ChamferOptions, chamfer_distance};
use crate::ops::emd::emd_loss;
use crate::ops::ffd::FfdBasis;
use crate::ops::regularize::{DeformRegularization, DeformRegularizer, DeformRegularizerConfig};
use crate::{Error, Result};

/// The point-set term of the training loss (the paper's Table 3 compares the two).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum PointLoss {
    /// Chamfer distance between the deformed template and the target (closed-form gradient).
    #[default]
    Chamfer,
    /// The paper's EMD loss: the distance of each deformed template point to the target point
    /// the exact EMD matched it with before deformation (the matching is given to
    /// [`DeformationLoss::forward`]).
    EmdCorrespondence,
}

impl PointLoss {
    /// Whether this is the default (configs leave the default out, so that older ones still match).
    pub fn is_chamfer(&self) -> bool {
        *self == PointLoss::Chamfer
    }
}

/// The terms of one batch's loss, each `[1]` (batch means).
#[derive(Debug, Clone)]
pub struct DeformationTerms {
    /// What is trained on: the point-set term plus the regularization.
    pub total: Tensor<1>,
    /// Chamfer distance (squared L2, mean over the points of each direction, both directions
    /// summed); computed whichever the point-set term is, for the log.
    pub chamfer: Tensor<1>,
    /// The EMD term, when it is the point-set term.
    pub emd: Option<Tensor<1>>,
    /// The regularizers, when the loss has them.
    pub regularization: Option<DeformRegularization>,
}

/// DeformNet's training loss: a [`PointLoss`] between the deformed templates and the targets,
/// plus the L1 and smoothness regularizers of the predicted offsets.
#[derive(Debug, Clone)]
pub struct DeformationLoss {
    point: PointLoss,
    regularizer: Option<DeformRegularizer>,
}

impl DeformationLoss {
    /// `point` plus the regularizers of `regularizer`.
    ///
    /// # Errors
    /// Regularizer weights that are negative or not finite.
    pub fn new(point: PointLoss, regularizer: &DeformRegularizerConfig) -> Result<Self> {
        Ok(DeformationLoss { point, regularizer: Some(regularizer.init()?) })
    }

    /// The Chamfer distance alone (what the PyTorch reference network trains on).
    pub fn chamfer() -> Self {
        DeformationLoss { point: PointLoss::Chamfer, regularizer: None }
    }

    /// The point-set distance term.
    pub fn point_loss(&self) -> PointLoss {
        self.point
    }

    /// The loss of the deformed templates `points` (from `offsets`) against `target`.
    /// Differentiable in `points` and `offsets`; on the CPU backends the Chamfer gradient comes
    /// in closed form.
    ///
    /// # Shapes
    /// - `points`: `[B, N, 3]`; `offsets`: `[B, l+1, m+1, n+1, 3]`; `target`: `[B, M, 3]`
    /// - `matching`: `[B, N]` (template point -> target point, `M == N`), needed by
    ///   [`PointLoss::EmdCorrespondence`] and ignored by [`PointLoss::Chamfer`]
    /// - every output `[1]`
    ///
    /// # Errors
    /// [`Error::Shape`] for shapes that do not fit, non-finite coordinates, or a missing matching.
    pub fn forward(
        &self,
        points: Tensor<3>,
        offsets: Tensor<5>,
        target: Tensor<3>,
        matching: Option<Tensor<2, Int>>,
    ) -> Result<DeformationTerms> {
        let chamfer =
            chamfer_distance(points.clone(), target.clone(), &ChamferOptions::default())?.distance.reduced()?;
        let emd = match (self.point, matching) {
            (PointLoss::EmdCorrespondence, Some(m)) => Some(emd_loss(points, target, m, BatchReduction::Mean)?),
            (PointLoss::EmdCorrespondence, None) => {
                return Err(Error::shape("DeformationLoss", "the EMD loss needs the template -> target matching"));
            }
            (PointLoss::Chamfer, _) => None,
        };
        let regularization = self.regularizer.map(|r| r.forward(offsets)).transpose()?;
        let fit = emd.clone().unwrap_or_else(|| chamfer.clone());
        let total = match &regularization {
            Some(r) => fit + r.total.clone(),
            None => fit,
        };
        Ok(DeformationTerms { total, chamfer, emd, regularization })
    }
}

/// The templates deformed by predicted offsets, and their Chamfer loss against the targets.
#[derive(Debug, Clone)]
pub struct Deformation {
    /// `[B, N, 3]`.
    pub points: Tensor<3>,
    /// `[1]`: the batch mean of each item's Chamfer distance (squared L2, mean over the points
    /// of each direction, both directions summed).
    pub loss: Tensor<1>,
}

/// Deforms the templates of `basis` by `offsets` (FFD) and measures the result against
/// `target` with [`DeformationLoss::chamfer`] (the reference network's loss).
///
/// # Shapes
/// - `offsets`: `[B, l+1, m+1, n+1, 3]` indexed `[b, i, j, k, xyz]`; `basis`: `B` templates of `N` points
/// - `target`: `[B, M, 3]`
/// - output: points `[B, N, 3]`, loss `[1]`
///
/// # Errors
/// [`Error::Shape`] when the offsets do not fit the basis, or the target does not fit the
/// deformed points (batch size, empty, non-finite coordinates).
pub fn chamfer_deformation_loss(offsets: Tensor<5>, basis: &FfdBasis, target: Tensor<3>) -> Result<Deformation> {
    let points = basis.deform_grid(offsets.clone())?;
    let loss = DeformationLoss::chamfer().forward(points.clone(), offsets, target, None)?.total;
    Ok(Deformation { points, loss })
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, TensorData};

    use super::*;

    /// Zero offsets keep the template; the loss is then the Chamfer distance of two clouds
    /// worked out by hand.
    #[test]
    fn zero_offsets_give_the_chamfer_of_the_template() {
        let device = Device::flex();
        let template = [[0.0f32, 0.0, 0.0], [1.0, 1.0, 1.0]];
        let basis = FfdBasis::from_template(&template, [3, 3, 3], &device).unwrap();
        let target = Tensor::<3>::from_data(TensorData::new(vec![0.0f32, 0.0, 0.5], [1, 1, 3]), &device);
        let out = chamfer_deformation_loss(Tensor::zeros([1, 4, 4, 4, 3], &device), &basis, target).unwrap();
        let points = out.points.try_into_vec_as::<f32>().unwrap();
        assert!(points.iter().zip(template.as_flattened()).all(|(a, b)| (a - b).abs() < 1e-6), "{points:?}");
        // x -> y: (0.25 + 2.25) / 2; y -> x: 0.25.
        let loss = out.loss.try_into_vec_as::<f32>().unwrap()[0];
        assert!((loss - 1.5).abs() < 1e-6, "{loss}");
    }

    #[test]
    fn offsets_of_the_wrong_lattice_are_refused() {
        let device = Device::flex();
        let basis = FfdBasis::from_template(&[[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]], [3, 3, 3], &device).unwrap();
        let target = Tensor::<3>::zeros([1, 1, 3], &device);
        assert!(chamfer_deformation_loss(Tensor::zeros([1, 3, 3, 3, 3], &device), &basis, target).is_err());
    }

    /// The regularized loss is the Chamfer plus the regularizers' weighted sum, each computed
    /// on its own; the EMD loss is the mean distance to the matched points, worked out by hand.
    #[test]
    fn the_total_adds_the_regularizers_and_the_emd_uses_the_matching() {
        use crate::ops::regularize::DeformRegularizerConfig;
        let device = Device::flex();
        let points = Tensor::<3>::from_data(TensorData::new(vec![0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0], [1, 2, 3]), &device);
        let target = Tensor::<3>::from_data(TensorData::new(vec![1.0f32, 0.0, 1.0, 0.0, 0.0, 1.0], [1, 2, 3]), &device);
        let offsets = Tensor::<5>::full([1, 4, 4, 4, 3], 0.1, &device);
        let reg = DeformRegularizerConfig::new().with_l1_weight(2.0).with_smoothness_weight(3.0);
        let loss = DeformationLoss::new(PointLoss::Chamfer, &reg).unwrap();
        let t = loss.forward(points.clone(), offsets.clone(), target.clone(), None).unwrap();
        let value = |x: Tensor<1>| x.try_into_vec_as::<f32>().unwrap()[0];
        let r = reg.init().unwrap().forward(offsets.clone()).unwrap();
        // Nearest pairs: (0,0,0)-(0,0,1) and (1,0,0)-(1,0,1), squared distance 1 each way.
        assert!((value(t.chamfer.clone()) - 2.0).abs() < 1e-6);
        let expected = 2.0 + value(r.total.clone());
        assert!((value(t.total) - expected).abs() < 1e-6);
        // Uniform offsets: L1 mean 0.1, no smoothness term.
        assert!((value(r.total) - 2.0 * 0.1).abs() < 1e-6);

        let emd = DeformationLoss::new(PointLoss::EmdCorrespondence, &reg).unwrap();
        assert!(emd.forward(points.clone(), offsets.clone(), target.clone(), None).is_err());
        // Crossed matching: each point to the target above the other one, at distance sqrt(2).
        let crossed = Tensor::<2, burn::tensor::Int>::from_data(TensorData::new(vec![0i64, 1], [1, 2]), &device);
        let t = emd.forward(points, offsets, target, Some(crossed)).unwrap();
        let e = value(t.emd.clone().unwrap());
        assert!((e - 2f32.sqrt()).abs() < 1e-5, "{e}");
        assert!((value(t.total) - e - 0.2).abs() < 1e-5, "total is the EMD plus the regularizers");
    }
}
