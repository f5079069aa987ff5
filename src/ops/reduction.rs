//! How per-point and per-item values are reduced, shared by the point-set losses.

use burn::tensor::{Tensor, TensorData};

/// Reduction over the points of one item.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PointReduction {
    #[default]
    Mean,
    Sum,
    /// The largest per-point distance (Hausdorff for Chamfer).
    Max,
    /// Keep per-point values.
    None,
}

/// Reduction over the items of a batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BatchReduction {
    #[default]
    Mean,
    Sum,
    /// Keep per-item values.
    None,
}

impl PointReduction {
    /// Reduces per-point values to one per item; `None` for [`PointReduction::None`].
    ///
    /// The values must be non-negative and 0 on padding (as distances with padding masked
    /// out are), so that padding adds nothing to a sum and never wins a max. Mean divides by
    /// the points in use, `lengths[b]` (each at least 1).
    ///
    /// # Shapes
    /// - `values`: `[B, P]`, `lengths`: `[B]`
    /// - output: `[B]`
    pub fn reduce(self, values: Tensor<2>, lengths: &[usize]) -> Option<Tensor<1>> {
        let [b, _] = values.dims();
        match self {
            PointReduction::Sum => Some(values.sum_dim(1).reshape([b])),
            PointReduction::Max => Some(values.max_dim(1).reshape([b])),
            PointReduction::Mean => {
                let counts: Vec<f32> = lengths.iter().map(|&l| l as f32).collect();
                let counts = Tensor::<1>::from_data(TensorData::new(counts, [b]), (&values.device(), values.dtype()));
                Some(values.sum_dim(1).reshape([b]) / counts)
            }
            PointReduction::None => None,
        }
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
    pub fn reduce(self, values: Tensor<1>, weights: Option<&[f32]>) -> Tensor<1> {
        match self {
            BatchReduction::None => values,
            BatchReduction::Sum => values.sum(),
            BatchReduction::Mean => {
                let div = match weights {
                    None => values.dims()[0] as f64,
                    Some(w) => match w.iter().map(|&v| f64::from(v)).sum::<f64>() {
                        s if s > 0.0 => s,
                        _ => 1.0,
                    },
                };
                values.sum().div_scalar(div)
            }
        }
    }
}
