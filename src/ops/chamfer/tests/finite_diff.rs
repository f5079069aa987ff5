//! Gradients of every reduction, norm and direction, and of the normal term, against central
//! finite differences in f64 on ndarray, on padded batches (NaN in the padding).

use burn::tensor::{DType, Device, Tensor, TensorData};

use super::naive::HostCloud;
use super::options_matrix::Case;
use super::{assert_close, ndarray, tensor3, to_f64};
use crate::ops::chamfer::{ChamferNorm, ChamferOptions, ChamferOutput, ChamferValue, chamfer_distance};
use crate::ops::{BatchReduction, PointReduction};

const H: f64 = 1e-6;

/// A scalar from every value of the output, each with its own fixed coefficient, so that
/// per-item and per-point outputs are checked element by element.
fn scalar(out: ChamferOutput) -> Tensor<1> {
    let mut parts: Vec<Tensor<1>> = Vec::new();
    for value in std::iter::once(out.distance).chain(out.normals) {
        match value {
            ChamferValue::Reduced(t) => parts.push(t),
            ChamferValue::PerPoint { x, y } => {
                parts.push(x.flatten(0, 1));
                parts.extend(y.map(|y| y.flatten(0, 1)));
            }
        }
    }
    let all = Tensor::cat(parts, 0);
    let len = all.dims()[0];
    let coef: Vec<f64> = (0..len).map(|k| 1.0 + 0.37 * (k % 7) as f64).collect();
    let coef = Tensor::<1>::from_data(TensorData::new(coef, [len]), (&all.device(), DType::F64));
    (all * coef).sum()
}

/// The four inputs (x, y, x normals, y normals) as host arrays with their shapes.
struct Inputs {
    clouds: Vec<HostCloud>,
}

impl Inputs {
    fn from_case(case: &Case) -> Self {
        let mut clouds = vec![case.x.clone(), case.y.clone()];
        if let Some((nx, ny)) = &case.normals {
            clouds.push(nx.clone());
            clouds.push(ny.clone());
        }
        Inputs { clouds }
    }

    fn tensors(&self, device: &Device) -> Vec<Tensor<3>> {
        let b = self.clouds[0].lengths.len();
        self.clouds.iter().map(|c| tensor3(&c.data, [b, c.p, 3], device, DType::F64)).collect()
    }

    fn loss(&self, tensors: Vec<Tensor<3>>, base: &ChamferOptions) -> Tensor<1> {
        let mut it = tensors.into_iter();
        let (x, y) = (it.next().unwrap(), it.next().unwrap());
        let mut o =
            base.clone().with_x_lengths(self.clouds[0].lengths.clone()).with_y_lengths(self.clouds[1].lengths.clone());
        if let (Some(nx), Some(ny)) = (it.next(), it.next()) {
            o = o.with_normals(nx, ny);
        }
        scalar(chamfer_distance(x, y, &o).unwrap())
    }
}

fn check_gradients(case: &Case, base: ChamferOptions) {
    let label = format!(
        "{:?}/{:?} {:?} single={}",
        base.point_reduction, base.batch_reduction, base.norm, base.single_directional
    );
    let inputs = Inputs::from_case(case);
    let ad = ndarray().autodiff();
    let leaves: Vec<Tensor<3>> = inputs.tensors(&ad).into_iter().map(|t| t.require_grad()).collect();
    let grads = inputs.loss(leaves.clone(), &base).backward();
    let plain = ndarray();
    for (k, leaf) in leaves.iter().enumerate() {
        let analytic = to_f64(leaf.grad(&grads).unwrap_or_else(|| panic!("{label}: no gradient for input {k}")));
        let cloud = &inputs.clouds[k];
        let mut numeric = vec![0.0; analytic.len()];
        for (item, &l) in cloud.lengths.iter().enumerate() {
            let used = (item * cloud.p * 3)..((item * cloud.p + l) * 3);
            for (c, slot) in numeric.iter_mut().enumerate().take(used.end).skip(used.start) {
                let eval = |delta: f64| {
                    let mut moved = Inputs { clouds: inputs.clouds.clone() };
                    moved.clouds[k].data[c] += delta;
                    to_f64(moved.loss(moved.tensors(&plain), &base))[0]
                };
                *slot = (eval(H) - eval(-H)) / (2.0 * H);
            }
        }
        // Padding: numeric stays 0, and so must the analytic gradient (finite, not NaN).
        assert_close(&format!("{label}: d loss / d input {k}"), &analytic, &numeric, 1e-5, 1e-7);
    }
}

fn options(pr: PointReduction, br: BatchReduction) -> ChamferOptions {
    ChamferOptions::new().with_point_reduction(pr).with_batch_reduction(br)
}

#[test]
fn gradients_of_each_reduction_match_finite_differences() {
    let case = Case::padded(21, false);
    for (pr, br) in [
        (PointReduction::Mean, BatchReduction::Mean),
        (PointReduction::Sum, BatchReduction::Sum),
        (PointReduction::Mean, BatchReduction::None),
        (PointReduction::Max, BatchReduction::Mean),
        (PointReduction::None, BatchReduction::None),
    ] {
        check_gradients(&case, options(pr, br).with_weights(vec![1.5, 0.5, 2.0]));
    }
}

#[test]
fn gradients_of_l1_and_single_direction_match_finite_differences() {
    let case = Case::padded(22, false);
    check_gradients(&case, ChamferOptions::new().with_norm(ChamferNorm::L1));
    check_gradients(&case, ChamferOptions::new().with_single_directional(true));
    check_gradients(
        &case,
        options(PointReduction::Max, BatchReduction::None).with_norm(ChamferNorm::L1).with_single_directional(true),
    );
}

#[test]
fn gradients_of_normal_term_match_finite_differences() {
    let case = Case::padded(23, true);
    check_gradients(&case, ChamferOptions::new());
    check_gradients(&case, ChamferOptions::new().with_abs_cosine(false).with_point_reduction(PointReduction::Sum));
    check_gradients(&case, options(PointReduction::None, BatchReduction::None).with_single_directional(true));
}
