//! How per-point and per-item values are reduced, shared by the point-set losses.

use burn::tensor::{Tensor, TensorData};

use crate::{Error, Result};

/// Reduction over the points of one item.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PointReduction {
    /// Mean over the points in use of each item (`lengths[b]`).
    #[default]
    Mean,
    /// Sum over the points of each item.
    Sum,
    /// The largest per-point distance (Hausdorff for Chamfer).
    Max,
    /// Keep per-point values.
    None,
}

/// Reduction over the items of a batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BatchReduction {
    /// Mean over the items (over the sum of the weights when weighted).
    #[default]
    Mean,
    /// Sum over the items.
    Sum,
    /// Keep per-item values.
    None,
}

impl PointReduction {
    /// Reduces per-point values to one per item; `None` for [`PointReduction::None`].
    ///
    /// The values must be non-negative and 0 on padding (as distances with padding masked
    /// out are), so that padding adds nothing to a sum and never wins a max. Mean divides by
    /// the points in use, `lengths[b]`.
    ///
    /// # Shapes
    /// - `values`: `[B, P]`, `lengths`: `[B]`, each in `1..=P`
    /// - output: `[B]`
    pub fn reduce(self, values: Tensor<2>, lengths: &[usize]) -> Result<Option<Tensor<1>>> {
        let [b, p] = values.dims();
        if lengths.len() != b {
            return Err(Error::shape(
                "PointReduction::reduce",
                format!("{} lengths for values [{b}, {p}]; expected {b}", lengths.len()),
            ));
        }
        if let Some((i, l)) = lengths.iter().enumerate().find(|&(_, &l)| l == 0 || l > p) {
            return Err(Error::shape("PointReduction::reduce", format!("lengths[{i}] = {l} is outside 1..={p}")));
        }
        Ok(match self {
            PointReduction::Sum => Some(values.sum_dim(1).reshape([b])),
            PointReduction::Max => Some(values.max_dim(1).reshape([b])),
            PointReduction::Mean => {
                let counts: Vec<f32> = lengths.iter().map(|&l| l as f32).collect();
                let counts = Tensor::<1>::from_data(TensorData::new(counts, [b]), (&values.device(), values.dtype()));
                Some(values.sum_dim(1).reshape([b]) / counts)
            }
            PointReduction::None => None,
        })
    }
}

impl BatchReduction {
    /// Reduces per-item values: to `[1]` for mean and sum, unchanged for none. With `weights`
    /// (already applied to the values), the mean divides by their sum, or by 1 when they are
    /// all zero (pytorch3d's convention), instead of by B.
    ///
    /// # Shapes
    /// - `values`: `[B]`, `weights`: `[B]`
    /// - output: `[1]` or `[B]`
    pub fn reduce(self, values: Tensor<1>, weights: Option<&[f32]>) -> Result<Tensor<1>> {
        let [b] = values.dims();
        if let Some(w) = weights.filter(|w| w.len() != b) {
            return Err(Error::shape("BatchReduction::reduce", format!("{} weights for {b} values", w.len())));
        }
        Ok(match self {
            BatchReduction::None => values,
            BatchReduction::Sum => values.sum(),
            BatchReduction::Mean => values.sum().div_scalar(Self::mean_divisor(b, weights)),
        })
    }

    /// What the batch mean divides the sum of `b` per-item values by: `b`, or with weights
    /// their sum (1 when they are all zero, pytorch3d's convention).
    pub fn mean_divisor(b: usize, weights: Option<&[f32]>) -> f64 {
        match weights {
            None => b as f64,
            Some(w) => match w.iter().map(|&v| f64::from(v)).sum::<f64>() {
                s if s > 0.0 => s,
                _ => 1.0,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, Tensor, TensorData};

    use super::*;

    fn values() -> Tensor<2> {
        // Two items of 3 points, the second padded after 2 (0 there).
        Tensor::from_data(TensorData::new(vec![1.0f32, 2.0, 6.0, 4.0, 8.0, 0.0], [2, 3]), &Device::flex())
    }

    fn host(t: Tensor<1>) -> Vec<f32> {
        t.into_data().convert::<f32>().try_into_vec::<f32>().unwrap()
    }

    #[test]
    fn point_reductions_by_hand() {
        let lengths = [3, 2];
        let r = |pr: PointReduction| pr.reduce(values(), &lengths).unwrap().map(host);
        assert_eq!(r(PointReduction::Mean), Some(vec![3.0, 6.0]));
        assert_eq!(r(PointReduction::Sum), Some(vec![9.0, 12.0]));
        assert_eq!(r(PointReduction::Max), Some(vec![6.0, 8.0]));
        assert_eq!(r(PointReduction::None), None);
        assert!(PointReduction::Mean.reduce(values(), &[3]).is_err());
        assert!(PointReduction::Mean.reduce(values(), &[3, 4]).is_err());
    }

    #[test]
    fn batch_reductions_by_hand() {
        let v = || Tensor::<1>::from_data(TensorData::new(vec![1.0f32, 3.0], [2]), &Device::flex());
        assert_eq!(host(BatchReduction::Mean.reduce(v(), None).unwrap()), vec![2.0]);
        assert_eq!(host(BatchReduction::Sum.reduce(v(), None).unwrap()), vec![4.0]);
        assert_eq!(host(BatchReduction::None.reduce(v(), None).unwrap()), vec![1.0, 3.0]);
        // Weighted mean divides by the weights' sum, or by 1 when it is 0.
        assert_eq!(host(BatchReduction::Mean.reduce(v(), Some(&[0.5, 1.5])).unwrap()), vec![2.0]);
        assert_eq!(host(BatchReduction::Mean.reduce(v(), Some(&[0.0, 0.0])).unwrap()), vec![4.0]);
        assert!(BatchReduction::Mean.reduce(v(), Some(&[1.0])).is_err());
    }
}
