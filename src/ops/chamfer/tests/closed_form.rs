//! The host closed-form path (mean and sum reductions on the CPU backends) against the
//! general tensor-op path: same values, same indices, same gradients for both clouds, on
//! padded batches with NaN padding, for every option the closed form takes.

use burn::tensor::{DType, Tensor};

use super::options_matrix::{Case, all_options};
use super::{assert_close, ndarray, tensor3, to_f64, to_i64};
use crate::ops::chamfer::closed_form;
use crate::ops::chamfer::distance::chamfer_distance_with;

#[test]
fn closed_form_matches_the_general_path_with_gradients() {
    let case = Case::padded(23, false);
    let device = ndarray().autodiff();
    let options: Vec<_> = all_options().into_iter().filter(closed_form::applies).collect();
    assert!(options.len() >= 24, "the closed form should cover the mean and sum reductions");
    for base in options {
        let o = case.options(base, &device, DType::F64);
        let label = format!(
            "{:?}/{:?} {:?} single={} weights={:?}",
            o.point_reduction, o.batch_reduction, o.norm, o.single_directional, o.weights
        );
        let run = |closed: bool| {
            let x = tensor3(&case.x.data, [case.b(), case.x.p, 3], &device, DType::F64).require_grad();
            let y = tensor3(&case.y.data, [case.b(), case.y.p, 3], &device, DType::F64).require_grad();
            let out =
                chamfer_distance_with(x.clone(), y.clone(), &o, closed).unwrap_or_else(|e| panic!("{label}: {e}"));
            let value = out.distance.reduced().unwrap();
            // Unequal coefficients per item, so a gradient in the wrong item shows.
            let n = value.dims()[0];
            let coef = Tensor::<1>::from_data(
                burn::tensor::TensorData::new((0..n).map(|k| 1.0 + 0.5 * k as f64).collect::<Vec<_>>(), [n]),
                (&device, DType::F64),
            );
            let grads = (value.clone() * coef).sum().backward();
            let gx = to_f64(x.grad(&grads).expect("x is tracked"));
            let gy = to_f64(y.grad(&grads).expect("y is tracked"));
            (to_f64(value), gx, gy, to_i64(out.idx_xy), out.idx_yx.map(to_i64))
        };
        let (closed, general) = (run(true), run(false));
        // f64 throughout, but the general path differs by ~3e-8 relative in places (an f32
        // scalar inside burn's ops): far below the f32 resolution either path is used at.
        assert_close(&format!("{label}: value"), &closed.0, &general.0, 1e-6, 1e-12);
        assert_close(&format!("{label}: d/dx"), &closed.1, &general.1, 1e-6, 1e-12);
        assert_close(&format!("{label}: d/dy"), &closed.2, &general.2, 1e-6, 1e-12);
        assert_eq!(closed.3, general.3, "{label}: idx_xy");
        assert_eq!(closed.4, general.4, "{label}: idx_yx");
    }
}
