//! Deformation regularizers on FFD control-point offsets (DeformNet, Sec. 3.4): an L1 term
//! that keeps the deformation small and an L2 term on neighbouring offsets that keeps it smooth.
//!
//! For offsets `D` of shape `[B, I, J, K, 3]` (`I = l+1`, `J = m+1`, `K = n+1`):
//! - **L1** (per item): `mean_{i,j,k,xyz} |D[i,j,k,xyz]|`, the mean over all `3IJK` values.
//! - **smoothness** (per item): the lattice's 6-neighbourhood edges are the pairs of control
//!   points one step apart along exactly one of i, j, k; there are
//!   `E = (I-1)JK + I(J-1)K + IJ(K-1)` of them (144 for 4x4x4). The term is
//!   `(1/E) sum_{edges (a,b)} |D_a - D_b|^2` (squared Euclidean norm over xyz), so it is
//!   zero exactly for a translation of the whole lattice.
//!
//! The batch is reduced with [`BatchReduction`] (mean over items by default).

use burn::config::Config;
use burn::tensor::Tensor;

use super::BatchReduction;
// Not `crate::Result`: the `Config` derive expands to code that names `Result<T, E>`.
use crate::Error;

/// Weights of the two regularizers.
///
/// `l1_weight` defaults to the paper's `lambda = 0.05` ("we use lambda = 0.05 for
/// regularization on control point offsets"). The paper gives no separate weight for the
/// smoothness term; both terms are regularization on control-point offsets, so
/// `smoothness_weight` defaults to the same 0.05. At that weight the squared term stays the
/// smaller one for the offsets DeformNet predicts on unit-diagonal shapes (|D| ~ 0.05..0.1 gives
/// |D_a - D_b|^2 ~ 0.01 against mean |D| ~ 0.05) and only grows for jagged fields, which are what
/// it is there to penalise (crossing faces in deformed meshes, paper Sec. 4.3).
#[derive(Config, Debug, PartialEq)]
pub struct DeformRegularizerConfig {
    /// Weight of the mean absolute offset.
    #[config(default = 0.05)]
    pub l1_weight: f64,
    /// Weight of the mean squared difference of 6-neighbour offsets.
    #[config(default = 0.05)]
    pub smoothness_weight: f64,
}

impl DeformRegularizerConfig {
    /// Checks the weights (finite, non-negative). The batch is reduced by its mean; see
    /// [`DeformRegularizer::with_reduction`].
    pub fn init(&self) -> crate::Result<DeformRegularizer> {
        for (name, w) in [("l1_weight", self.l1_weight), ("smoothness_weight", self.smoothness_weight)] {
            if !(w.is_finite() && w >= 0.0) {
                return Err(Error::InvalidArgument(format!(
                    "DeformRegularizerConfig::{name} must be finite and >= 0, got {w}"
                )));
            }
        }
        Ok(DeformRegularizer {
            l1_weight: self.l1_weight,
            smoothness_weight: self.smoothness_weight,
            reduction: BatchReduction::Mean,
        })
    }
}

/// The weighted sum of [`offset_l1`] and [`offset_smoothness`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeformRegularizer {
    /// Weight of the mean absolute offset (`offset_l1`).
    pub l1_weight: f64,
    /// Weight of the mean squared difference of 6-neighbour offsets (`offset_smoothness`).
    pub smoothness_weight: f64,
    /// Reduction over the items of the batch (mean unless `with_reduction` changed it).
    pub reduction: BatchReduction,
}

/// The two terms (unweighted, for logging) and their weighted sum (for the loss).
#[derive(Debug, Clone)]
pub struct DeformRegularization {
    /// The unweighted `offset_l1` term.
    pub l1: Tensor<1>,
    /// The unweighted `offset_smoothness` term.
    pub smoothness: Tensor<1>,
    /// `l1_weight * l1 + smoothness_weight * smoothness`.
    pub total: Tensor<1>,
}

impl DeformRegularizer {
    /// The same weights with another batch reduction.
    pub fn with_reduction(mut self, reduction: BatchReduction) -> Self {
        self.reduction = reduction;
        self
    }

    /// # Shapes
    /// - `offsets`: `[B, l+1, m+1, n+1, 3]`
    /// - each output: `[1]` for `Mean`/`Sum`, `[B]` for `None`
    pub fn forward(&self, offsets: Tensor<5>) -> crate::Result<DeformRegularization> {
        let l1 = offset_l1(offsets.clone(), self.reduction)?;
        let smoothness = offset_smoothness(offsets, self.reduction)?;
        let total = l1.clone().mul_scalar(self.l1_weight) + smoothness.clone().mul_scalar(self.smoothness_weight);
        Ok(DeformRegularization { l1, smoothness, total })
    }
}

/// Mean absolute control-point offset, per item, then reduced over the batch.
///
/// # Shapes
/// - `offsets`: `[B, l+1, m+1, n+1, 3]`
/// - output: `[1]` for `Mean`/`Sum`, `[B]` for `None`
pub fn offset_l1(offsets: Tensor<5>, reduction: BatchReduction) -> crate::Result<Tensor<1>> {
    let [b, ni, nj, nk, x] = check_offsets("offset_l1", &offsets, 1)?;
    let per_item = offsets.abs().reshape([b, ni * nj * nk * x]).mean_dim(1).reshape([b]);
    Ok(reduce(per_item, reduction))
}

/// Mean over the lattice's 6-neighbourhood edges of the squared difference of the two
/// offsets, per item, then reduced over the batch (definition in the module docs).
///
/// # Shapes
/// - `offsets`: `[B, l+1, m+1, n+1, 3]`, each lattice size >= 2
/// - output: `[1]` for `Mean`/`Sum`, `[B]` for `None`
pub fn offset_smoothness(offsets: Tensor<5>, reduction: BatchReduction) -> crate::Result<Tensor<1>> {
    let [b, ni, nj, nk, _] = check_offsets("offset_smoothness", &offsets, 2)?;
    let edges = (ni - 1) * nj * nk + ni * (nj - 1) * nk + ni * nj * (nk - 1);
    // Differences of consecutive control points along one lattice axis, squared and summed per item.
    let along = |axis: usize, len: usize| {
        let diff = offsets.clone().narrow(axis, 1, len - 1) - offsets.clone().narrow(axis, 0, len - 1);
        let count = diff.shape().num_elements() / b;
        diff.square().reshape([b, count]).sum_dim(1).reshape([b])
    };
    let per_item = (along(1, ni) + along(2, nj) + along(3, nk)).div_scalar(edges as f64);
    Ok(reduce(per_item, reduction))
}

fn check_offsets(op: &'static str, offsets: &Tensor<5>, min_size: usize) -> crate::Result<[usize; 5]> {
    let dims = offsets.dims();
    let [b, ni, nj, nk, x] = dims;
    if b == 0 || x != 3 || [ni, nj, nk].iter().any(|&s| s < min_size) {
        return Err(Error::shape(
            op,
            format!(
                "offsets must be [B, l+1, m+1, n+1, 3] with B >= 1 and each lattice size >= {min_size}, got {dims:?}"
            ),
        ));
    }
    Ok(dims)
}

fn reduce(per_item: Tensor<1>, reduction: BatchReduction) -> Tensor<1> {
    match reduction {
        BatchReduction::Mean => per_item.mean(),
        BatchReduction::Sum => per_item.sum(),
        BatchReduction::None => per_item,
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::{DType, Device, TensorData};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    #[allow(deprecated)]
    fn ndarray() -> Device {
        Device::ndarray()
    }

    fn f64_grid(values: Vec<f64>, shape: [usize; 5], device: &Device) -> Tensor<5> {
        Tensor::from_data(TensorData::new(values, shape), (device, DType::F64))
    }

    /// Values of `f(b, i, j, k, xyz)` on a `[B, I, J, K, 3]` grid, row-major.
    fn grid_of(shape: [usize; 5], f: impl Fn(usize, usize, usize, usize, usize) -> f64) -> Vec<f64> {
        let [b, ni, nj, nk, _] = shape;
        let mut out = Vec::new();
        for bi in 0..b {
            for i in 0..ni {
                for j in 0..nj {
                    for k in 0..nk {
                        for a in 0..3 {
                            out.push(f(bi, i, j, k, a));
                        }
                    }
                }
            }
        }
        out
    }

    #[test]
    fn closed_form_values() {
        let device = ndarray();
        let shape = [2, 4, 3, 5, 3];
        // Item 0: a translation (smoothness 0); item 1: D = (0.5 i, 0, -0.25 k).
        let values = grid_of(shape, |b, i, _, k, a| match (b, a) {
            (0, 0) => 0.3,
            (0, 1) => -0.6,
            (0, _) => 0.9,
            (_, 0) => 0.5 * i as f64,
            (_, 1) => 0.0,
            (_, _) => -0.25 * k as f64,
        });
        let d = f64_grid(values, shape, &device);
        let l1 = offset_l1(d.clone(), BatchReduction::None).unwrap().try_into_vec_as::<f64>().unwrap();
        // Item 1: mean over i of 0.5 i is 0.75, mean over k of 0.25 k is 0.5, y is 0.
        assert!((l1[0] - 0.6).abs() < 1e-12 && (l1[1] - (0.75 + 0.5) / 3.0).abs() < 1e-12, "{l1:?}");
        let smooth = offset_smoothness(d.clone(), BatchReduction::None).unwrap().try_into_vec_as::<f64>().unwrap();
        // Edges: along i (4-1)*3*5 = 45 with |diff|^2 = 0.25, along j 4*2*5 = 40 with 0,
        // along k 4*3*4 = 48 with 0.0625; E = 133.
        let want = (45.0 * 0.25 + 48.0 * 0.0625) / 133.0;
        assert!(smooth[0].abs() < 1e-12 && (smooth[1] - want).abs() < 1e-12, "{smooth:?} vs {want}");
        let mean = offset_smoothness(d.clone(), BatchReduction::Mean).unwrap().into_scalar::<f64>();
        let sum = offset_smoothness(d.clone(), BatchReduction::Sum).unwrap().into_scalar::<f64>();
        assert!((mean - want / 2.0).abs() < 1e-12 && (sum - want).abs() < 1e-12);

        let reg = DeformRegularizerConfig::new().with_l1_weight(2.0).with_smoothness_weight(3.0).init().unwrap();
        let out = reg.forward(d).unwrap();
        let l1_mean = (0.6 + 1.25 / 3.0) / 2.0;
        let total = out.total.into_scalar::<f64>();
        assert!((total - (2.0 * l1_mean + 3.0 * want / 2.0)).abs() < 1e-12, "{total}");
    }

    #[test]
    fn defaults_and_bad_weights() {
        let cfg = DeformRegularizerConfig::new();
        assert_eq!((cfg.l1_weight, cfg.smoothness_weight), (0.05, 0.05));
        let e = DeformRegularizerConfig::new().with_l1_weight(-1.0).init().unwrap_err().to_string();
        assert!(e.contains("l1_weight must be finite and >= 0, got -1"), "{e}");
        assert!(DeformRegularizerConfig::new().with_smoothness_weight(f64::NAN).init().is_err());
    }

    #[test]
    fn gradients_match_finite_differences_in_f64() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let device = ndarray().autodiff();
        let shape = [2, 3, 2, 4, 3];
        // |D| >= 0.05 everywhere so that +-h never crosses the kink of |.| at 0.
        let d0: Vec<f64> = (0..shape.iter().product())
            .map(|_| {
                let v: f64 = rng.random_range(0.05..0.5);
                if rng.random_bool(0.5) { v } else { -v }
            })
            .collect();
        let reg = DeformRegularizerConfig::new().with_l1_weight(0.7).with_smoothness_weight(1.3).init().unwrap();
        type Loss<'a> = Box<dyn Fn(Tensor<5>) -> Tensor<1> + 'a>;
        let losses: [(&str, Loss); 3] = [
            ("l1", Box::new(|d| offset_l1(d, BatchReduction::Sum).unwrap())),
            ("smoothness", Box::new(|d| offset_smoothness(d, BatchReduction::Mean).unwrap())),
            ("total", Box::new(|d| reg.forward(d).unwrap().total)),
        ];
        let h = 1e-6;
        for (name, loss) in &losses {
            let d = f64_grid(d0.clone(), shape, &device).require_grad();
            let grads = loss(d.clone()).backward();
            let analytic = d.grad(&grads).unwrap().try_into_vec_as::<f64>().unwrap();
            for idx in 0..d0.len() {
                let eval = |delta: f64| {
                    let mut v = d0.clone();
                    v[idx] += delta;
                    loss(f64_grid(v, shape, &device)).into_scalar::<f64>()
                };
                let fd = (eval(h) - eval(-h)) / (2.0 * h);
                assert!(
                    (fd - analytic[idx]).abs() <= 1e-7 * (1.0 + fd.abs()),
                    "{name}: d/dD[{idx}] analytic {} vs FD {fd}",
                    analytic[idx]
                );
            }
        }
    }

    #[test]
    fn rejects_bad_shapes() {
        let device = ndarray();
        let e = offset_smoothness(Tensor::zeros([2, 4, 1, 4, 3], &device), BatchReduction::Mean).unwrap_err();
        assert_eq!(
            e.to_string(),
            "offset_smoothness: offsets must be [B, l+1, m+1, n+1, 3] with B >= 1 and each lattice size >= 2, got [2, 4, 1, 4, 3]"
        );
        let e = offset_l1(Tensor::zeros([2, 4, 4, 4, 2], &device), BatchReduction::Mean).unwrap_err();
        assert!(e.to_string().starts_with("offset_l1: offsets must be [B, l+1, m+1, n+1, 3]"), "{e}");
    }
}
