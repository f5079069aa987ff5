//! EMD as a differentiable loss: solve the matching off the graph, then gather and measure.

use burn::tensor::{Int, Tensor, TensorData};
use rayon::prelude::*;

use super::approx::{AuctionOptions, emd_approx};
use super::assignment::check_permutation;
use super::exact::emd_exact;
use crate::geometry::Vec3;
use crate::ops::BatchReduction;
use crate::ops::host::read_vec;
use crate::{Error, Result};

/// Squared distances at or below this count as zero: `sqrt` has no finite gradient at 0,
/// so such pairs contribute neither value (at most 1e-6) nor gradient.
const SQRT_GUARD: f64 = 1e-12;

/// How [`emd_distance`] finds each item's matching.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EmdMethod {
    /// [`emd_exact`]: optimal, for evaluation.
    Exact,
    /// [`emd_approx`]: within `relative_gap` of optimal, for training.
    Approx(AuctionOptions),
}

impl Default for EmdMethod {
    fn default() -> Self {
        EmdMethod::Approx(AuctionOptions::default())
    }
}

/// The EMD loss for a given matching: per item, `mean_i |pred[i] - target[matching[i]]|`
/// (Euclidean, not squared), then reduced over the batch. Differentiable in `pred` and
/// `target` (the matching is a constant); pairs at distance 0 get a zero gradient.
///
/// # Shapes
/// - `pred`: `[B, N, 3]`
/// - `target`: `[B, N, 3]`
/// - `matching`: `[B, N]`, each row a permutation of `0..N`
/// - output: `[1]` for `Mean` / `Sum`, `[B]` for `None`
///
/// Errors: mismatched shapes, a row of `matching` that is not a permutation, or a
/// non-finite result (non-finite coordinates in `pred` or `target`).
pub fn emd_loss(
    pred: Tensor<3>,
    target: Tensor<3>,
    matching: Tensor<2, Int>,
    reduction: BatchReduction,
) -> Result<Tensor<1>> {
    const OP: &str = "emd_loss";
    let [b, n] = check_pair(OP, &pred, &target)?;
    let m = matching.dims();
    if m != [b, n] {
        return Err(Error::shape(
            OP,
            format!("matching has shape {m:?}, expected [{b}, {n}] (one index per predicted point)"),
        ));
    }
    let indices: Vec<i64> = read_vec(OP, matching.clone())?;
    for (k, row) in indices.chunks(n).enumerate() {
        let row: Vec<usize> = row.iter().map(|&j| usize::try_from(j).unwrap_or(usize::MAX)).collect();
        check_permutation(OP, &row, n).map_err(|e| in_item(e, k))?;
    }
    let index = matching.unsqueeze_dim::<3>(2).repeat_dim(2, 3);
    let diff = pred.clone() - target.gather(1, index);
    let squared = (diff.clone() * diff).sum_dim(2);
    let near = squared.clone().lower_equal_elem(SQRT_GUARD);
    let dist = squared.clamp_min(SQRT_GUARD).sqrt().mask_fill(near, 0.0);
    let per_item = dist.mean_dim(1).reshape([b]);
    let values: Vec<f64> = read_vec(OP, per_item.clone())?;
    if let Some(k) = values.iter().position(|v| !v.is_finite()) {
        return Err(Error::shape(
            OP,
            format!("item {k}: the loss is {}: pred or target holds a non-finite coordinate", values[k]),
        ));
    }
    Ok(match reduction {
        BatchReduction::Mean => per_item.mean(),
        BatchReduction::Sum => per_item.sum(),
        BatchReduction::None => per_item,
    })
}

/// Solves every item's assignment between `x` and `y` (in parallel, on the CPU, from the
/// tensors' current values) and returns it as an index tensor on `x`'s device.
///
/// # Shapes
/// - `x`, `y`: `[B, N, 3]`
/// - output: `[B, N]`, row `b` the permutation matching `x[b, i]` to `y[b, output[b, i]]`
pub fn emd_matching(x: &Tensor<3>, y: &Tensor<3>, method: EmdMethod) -> Result<Tensor<2, Int>> {
    const OP: &str = "emd_matching";
    let [b, n] = check_pair(OP, x, y)?;
    let xs = points(OP, x)?;
    let ys = points(OP, y)?;
    let matchings: Vec<Vec<usize>> = (0..b)
        .into_par_iter()
        .map(|k| {
            let (xk, yk) = (&xs[k * n..(k + 1) * n], &ys[k * n..(k + 1) * n]);
            let a = match method {
                EmdMethod::Exact => emd_exact(xk, yk),
                EmdMethod::Approx(options) => emd_approx(xk, yk, &options),
            };
            a.map(|a| a.matching).map_err(|e| in_item(e, k))
        })
        .collect::<Result<_>>()?;
    let flat: Vec<i64> = matchings.into_iter().flatten().map(|j| j as i64).collect();
    Ok(Tensor::from_data(TensorData::new(flat, [b, n]), &x.device()))
}

/// The Earth Mover's distance between point clouds: [`emd_matching`] then [`emd_loss`].
/// Per item the mean matched distance (Euclidean, not squared), reduced over the batch;
/// gradients flow through the distances of the matched pairs into both `x` and `y`.
///
/// # Shapes
/// - `x`, `y`: `[B, N, 3]` (equal sizes: EMD is a bijection)
/// - output: `[1]` for `Mean` / `Sum`, `[B]` for `None`
pub fn emd_distance(x: Tensor<3>, y: Tensor<3>, method: EmdMethod, reduction: BatchReduction) -> Result<Tensor<1>> {
    let matching = emd_matching(&x, &y, method)?;
    emd_loss(x, y, matching, reduction)
}

/// `[B, N]` of two `[B, N, 3]` tensors with `B, N > 0`.
fn check_pair(op: &'static str, x: &Tensor<3>, y: &Tensor<3>) -> Result<[usize; 2]> {
    let (dx, dy) = (x.dims(), y.dims());
    if dx[2] != 3 || dy[2] != 3 {
        return Err(Error::shape(op, format!("expected [B, N, 3] points, got {dx:?} and {dy:?}")));
    }
    if dx[0] != dy[0] {
        return Err(Error::shape(op, format!("batch sizes differ: {dx:?} and {dy:?}")));
    }
    if dx[1] != dy[1] {
        return Err(Error::shape(
            op,
            format!(
                "EMD needs clouds of equal size for a bijection, got {} and {} points ({dx:?}, {dy:?})",
                dx[1], dy[1]
            ),
        ));
    }
    if dx[0] == 0 || dx[1] == 0 {
        return Err(Error::shape(op, format!("empty batch or point cloud: {dx:?}")));
    }
    Ok([dx[0], dx[1]])
}

/// The tensor's values as points, `B * N` of them.
fn points(op: &'static str, t: &Tensor<3>) -> Result<Vec<Vec3>> {
    let flat: Vec<f32> = read_vec(op, t.clone())?;
    Ok(crate::geometry::vec3s_from_flat(&flat))
}

/// Names the batch item in an error about one item.
fn in_item(e: Error, k: usize) -> Error {
    match e {
        Error::Shape { op, message } => Error::shape(op, format!("item {k}: {message}")),
        Error::Geometry(m) => Error::Geometry(format!("item {k}: {m}")),
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::{DType, Device};

    use super::super::reference::*;
    use super::*;

    #[allow(deprecated)]
    fn ndarray() -> Device {
        Device::ndarray()
    }

    fn flat(items: &[Vec<Vec3>]) -> Vec<f64> {
        items.iter().flatten().flat_map(|p| p.map(|c| c as f64)).collect()
    }

    fn tensor_f64(values: Vec<f64>, b: usize, n: usize, device: &Device) -> Tensor<3> {
        Tensor::from_data(TensorData::new(values, [b, n, 3]), (device, DType::F64))
    }

    fn tensor_f32(items: &[Vec<Vec3>], device: &Device) -> Tensor<3> {
        let values: Vec<f32> = items.iter().flatten().flatten().copied().collect();
        Tensor::from_data(TensorData::new(values, [items.len(), items[0].len(), 3]), device)
    }

    fn index_tensor(matchings: &[Vec<usize>], device: &Device) -> Tensor<2, Int> {
        let values: Vec<i64> = matchings.iter().flatten().map(|&j| j as i64).collect();
        Tensor::from_data(TensorData::new(values, [matchings.len(), matchings[0].len()]), device)
    }

    /// The loss written out in f64: per item the mean matched distance.
    fn closed_form(pred: &[f64], target: &[f64], matchings: &[Vec<usize>]) -> Vec<f64> {
        let n = matchings[0].len();
        matchings
            .iter()
            .enumerate()
            .map(|(b, m)| {
                (0..n)
                    .map(|i| {
                        let (p, q) = (&pred[(b * n + i) * 3..][..3], &target[(b * n + m[i]) * 3..][..3]);
                        (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>().sqrt()
                    })
                    .sum::<f64>()
                    / n as f64
            })
            .collect()
    }

    fn values(t: Tensor<1>) -> Vec<f64> {
        t.try_into_vec_as::<f64>().unwrap()
    }

    #[test]
    fn loss_matches_closed_form_for_each_reduction() {
        let d = ndarray();
        let (x, y) = ([random_cloud(7, 1), random_cloud(7, 2)], [random_cloud(7, 3), random_cloud(7, 4)]);
        let matchings: Vec<Vec<usize>> =
            (0..2).map(|b| emd_approx(&x[b], &y[b], &AuctionOptions::default()).unwrap().matching).collect();
        let (px, py) = (flat(&x), flat(&y));
        let expected = closed_form(&px, &py, &matchings);
        let loss = |r| {
            let t = emd_loss(
                tensor_f64(px.clone(), 2, 7, &d),
                tensor_f64(py.clone(), 2, 7, &d),
                index_tensor(&matchings, &d),
                r,
            );
            values(t.unwrap())
        };
        let none = loss(BatchReduction::None);
        assert_eq!(none.len(), 2);
        for (a, e) in none.iter().zip(&expected) {
            assert!((a - e).abs() < 1e-12, "{a} vs {e}");
        }
        assert!((loss(BatchReduction::Mean)[0] - (expected[0] + expected[1]) / 2.0).abs() < 1e-12);
        assert!((loss(BatchReduction::Sum)[0] - (expected[0] + expected[1])).abs() < 1e-12);
    }

    /// Gradients of the approximate-EMD loss (its matching held fixed) against central
    /// differences of the closed form, in f64.
    #[test]
    fn gradient_matches_finite_differences() {
        let d = ndarray().autodiff();
        let (b, n) = (2, 6);
        let x = [random_cloud(n, 11), random_cloud(n, 12)];
        let y = [random_cloud(n, 13), random_cloud(n, 14)];
        let matchings: Vec<Vec<usize>> =
            (0..b).map(|k| emd_approx(&x[k], &y[k], &AuctionOptions::default()).unwrap().matching).collect();
        let (px, py) = (flat(&x), flat(&y));
        let pred = tensor_f64(px.clone(), b, n, &d).require_grad();
        let target = tensor_f64(py.clone(), b, n, &d).require_grad();
        let loss = emd_loss(pred.clone(), target.clone(), index_tensor(&matchings, &d), BatchReduction::Mean).unwrap();
        let grads = loss.backward();
        let analytic =
            [pred.grad(&grads).unwrap(), target.grad(&grads).unwrap()].map(|g| g.try_into_vec_as::<f64>().unwrap());
        let mean = |p: &[f64], q: &[f64]| closed_form(p, q, &matchings).iter().sum::<f64>() / b as f64;
        let h = 1e-6;
        for (which, g) in analytic.iter().enumerate() {
            for k in 0..b * n * 3 {
                let (mut lo, mut hi) = ([px.clone(), py.clone()], [px.clone(), py.clone()]);
                lo[which][k] -= h;
                hi[which][k] += h;
                let fd = (mean(&hi[0], &hi[1]) - mean(&lo[0], &lo[1])) / (2.0 * h);
                assert!((g[k] - fd).abs() < 1e-7, "d/d{}[{k}]: {} vs {fd}", ["pred", "target"][which], g[k]);
            }
        }
    }

    #[test]
    fn coincident_points_have_zero_gradient_not_nan() {
        let d = ndarray().autodiff();
        let x = random_cloud(5, 21);
        let mut y = random_cloud(5, 22);
        y[2] = x[2];
        let identity = vec![(0..5).collect::<Vec<usize>>()];
        let pred = tensor_f64(flat(std::slice::from_ref(&x)), 1, 5, &d).require_grad();
        let target = tensor_f64(flat(&[y]), 1, 5, &d).require_grad();
        let loss = emd_loss(pred.clone(), target, index_tensor(&identity, &d), BatchReduction::Mean).unwrap();
        let g = pred.grad(&loss.backward()).unwrap().try_into_vec_as::<f64>().unwrap();
        assert!(g.iter().all(|v| v.is_finite()), "{g:?}");
        assert_eq!(&g[6..9], &[0.0, 0.0, 0.0]);
        // Identical clouds: loss 0, gradient 0.
        let pred = tensor_f64(flat(std::slice::from_ref(&x)), 1, 5, &d).require_grad();
        let loss =
            emd_loss(pred.clone(), tensor_f64(flat(&[x]), 1, 5, &d), index_tensor(&identity, &d), BatchReduction::Sum)
                .unwrap();
        assert_eq!(values(loss.clone().inner())[0], 0.0);
        let g = pred.grad(&loss.backward()).unwrap().try_into_vec_as::<f64>().unwrap();
        assert!(g.iter().all(|&v| v == 0.0), "{g:?}");
    }

    #[test]
    fn exact_distance_reproduces_refdata() {
        let (n, sum_ref) = REF_SUMS[0];
        let x = ref_points(&format!("emd_{n}_x.npy"));
        let y = ref_points(&format!("emd_{n}_y.npy"));
        let d = ndarray();
        let v = values(
            emd_distance(tensor_f32(&[x], &d), tensor_f32(&[y], &d), EmdMethod::Exact, BatchReduction::None).unwrap(),
        );
        // f32 tensor arithmetic: a few ulps per distance.
        assert!((v[0] - sum_ref / n as f64).abs() < 1e-5 * sum_ref / n as f64, "{} vs {}", v[0], sum_ref / n as f64);
    }

    #[test]
    fn approx_distance_within_its_gap_per_item() {
        let d = ndarray();
        let x: Vec<Vec<Vec3>> = (0..3).map(|k| random_cloud(64, 30 + k)).collect();
        let y: Vec<Vec<Vec3>> = (0..3).map(|k| random_cloud(64, 40 + k)).collect();
        let options = AuctionOptions::default();
        let v = values(
            emd_distance(tensor_f32(&x, &d), tensor_f32(&y, &d), EmdMethod::Approx(options), BatchReduction::None)
                .unwrap(),
        );
        for k in 0..3 {
            let (_, optimum) = hungarian(&x[k], &y[k]);
            let exact = optimum / 64.0;
            assert!(
                v[k] >= exact * (1.0 - 1e-5) && v[k] <= exact * (1.0 + options.relative_gap + 1e-5),
                "{} vs {exact}",
                v[k]
            );
        }
    }

    #[test]
    fn ndarray_and_wgpu_agree() {
        let Some(wgpu) = crate::backend::test_wgpu_device() else { return };
        let x: Vec<Vec<Vec3>> = (0..2).map(|k| random_cloud(16, 50 + k)).collect();
        let y: Vec<Vec<Vec3>> = (0..2).map(|k| random_cloud(16, 60 + k)).collect();
        let run = |d: &Device| {
            values(emd_distance(tensor_f32(&x, d), tensor_f32(&y, d), EmdMethod::Exact, BatchReduction::None).unwrap())
        };
        let (a, b) = (run(&ndarray()), run(&wgpu));
        for (u, v) in a.iter().zip(&b) {
            assert!((u - v).abs() < 1e-4, "ndarray {u} vs wgpu {v}");
        }
    }

    #[test]
    fn bad_input() {
        let d = ndarray();
        let x = tensor_f32(&[random_cloud(5, 1), random_cloud(5, 2)], &d);
        let y6 = tensor_f32(&[random_cloud(6, 3), random_cloud(6, 4)], &d);
        let e = emd_distance(x.clone(), y6, EmdMethod::Exact, BatchReduction::Mean).unwrap_err().to_string();
        assert!(e.contains("equal size"), "{e}");
        let y1 = tensor_f32(&[random_cloud(5, 3)], &d);
        let e = emd_distance(x.clone(), y1, EmdMethod::Exact, BatchReduction::Mean).unwrap_err().to_string();
        assert!(e.contains("batch sizes differ"), "{e}");
        let flat2: Tensor<3> = Tensor::from_data(TensorData::new(vec![0.0f32; 20], [2, 5, 2]), &d);
        assert!(emd_distance(flat2.clone(), flat2, EmdMethod::Exact, BatchReduction::Mean).is_err());
        let empty: Tensor<3> = Tensor::from_data(TensorData::new(Vec::<f32>::new(), [2, 0, 3]), &d);
        let e = emd_distance(empty.clone(), empty, EmdMethod::Exact, BatchReduction::Mean).unwrap_err().to_string();
        assert!(e.contains("empty"), "{e}");
        let mut bad = random_cloud(5, 2);
        bad[4][0] = f32::NAN;
        let xn = tensor_f32(&[random_cloud(5, 1), bad], &d);
        let e = emd_distance(xn.clone(), x.clone(), EmdMethod::Exact, BatchReduction::Mean).unwrap_err().to_string();
        assert!(e.contains("item 1") && e.contains("non-finite"), "{e}");
        let ok = vec![(0..5).collect::<Vec<usize>>(); 2];
        let e = emd_loss(xn, x.clone(), index_tensor(&ok, &d), BatchReduction::Mean).unwrap_err().to_string();
        assert!(e.contains("item 1") && e.contains("non-finite"), "{e}");
        for (m, what) in [
            (vec![vec![0, 1, 2, 3, 4], vec![0, 1, 2, 3, 5]], "out of range"),
            (vec![vec![0, 1, 2, 3, 4], vec![0, 1, 1, 3, 4]], "not a permutation"),
        ] {
            let e = emd_loss(x.clone(), x.clone(), index_tensor(&m, &d), BatchReduction::Mean).unwrap_err().to_string();
            assert!(e.contains(what) && e.contains("item 1"), "{e}");
        }
        let e =
            emd_loss(x.clone(), x.clone(), index_tensor(&ok[..1], &d), BatchReduction::Mean).unwrap_err().to_string();
        assert!(e.contains("matching has shape"), "{e}");
    }
}
