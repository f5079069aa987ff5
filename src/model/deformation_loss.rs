use burn::tensor::Tensor;

use crate::Result;
use crate::ops::chamfer::{ChamferOptions, chamfer_distance};
use crate::ops::ffd::FfdBasis;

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
/// `target` with the default [`ChamferOptions`] (DeformNet's and the reference network's loss).
/// Differentiable in `offsets`; on the CPU backends the Chamfer gradient comes in closed form.
///
/// # Shapes
/// - `offsets`: `[B, l+1, m+1, n+1, 3]` indexed `[b, i, j, k, xyz]`; `basis`: `B` templates of `N` points
/// - `target`: `[B, M, 3]`
/// - output: points `[B, N, 3]`, loss `[1]`
///
/// # Errors
/// [`Error::Shape`](crate::Error::Shape) when the offsets do not fit the basis, or the target
/// does not fit the deformed points (batch size, empty, non-finite coordinates).
pub fn chamfer_deformation_loss(offsets: Tensor<5>, basis: &FfdBasis, target: Tensor<3>) -> Result<Deformation> {
    let points = basis.deform_grid(offsets)?;
    let loss = chamfer_distance(points.clone(), target, &ChamferOptions::default())?.distance.reduced()?;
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
}
