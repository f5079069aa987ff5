//! The same inputs on ndarray (KD-tree) and wgpu (tiled brute force) give the same values,
//! indices and gradients. Tiny, because lavapipe is slow.

use burn::tensor::{DType, Device};

use super::options_matrix::Case;
use super::{assert_close, ndarray, tensor3, to_f64, to_i64};
use crate::backend::test_wgpu_device;
use crate::ops::chamfer::{
    ChamferNorm, ChamferOptions, ChamferValue, chamfer_distance, fscore_padded, nearest_neighbors,
};
use crate::ops::{BatchReduction, PointReduction};

fn values(v: ChamferValue) -> Vec<f64> {
    match v {
        ChamferValue::Reduced(t) => to_f64(t),
        ChamferValue::PerPoint { x, y } => {
            let mut all = to_f64(x);
            all.extend(y.map(to_f64).unwrap_or_default());
            all
        }
    }
}

/// What one device computed for one case.
#[derive(Debug)]
struct Run {
    values: Vec<f64>,
    normal_term: Vec<f64>,
    idx_xy: Vec<i64>,
    idx_yx: Vec<i64>,
    /// Gradients w.r.t. x then y.
    grads: Vec<f64>,
}

fn run(case: &Case, base: &ChamferOptions, device: &Device) -> Run {
    let ad = device.clone().autodiff();
    let b = case.b();
    let x = tensor3(&case.x.data, [b, case.x.p, 3], &ad, DType::F32).require_grad();
    let y = tensor3(&case.y.data, [b, case.y.p, 3], &ad, DType::F32).require_grad();
    let out = chamfer_distance(x.clone(), y.clone(), &case.options(base.clone(), &ad, DType::F32)).unwrap();
    let loss = match out.distance.clone() {
        ChamferValue::Reduced(t) => t.sum(),
        ChamferValue::PerPoint { x, .. } => x.sum(),
    };
    let g = loss.backward();
    let mut grads = to_f64(x.grad(&g).unwrap());
    grads.extend(to_f64(y.grad(&g).unwrap()));
    Run {
        values: values(out.distance),
        normal_term: out.normals.map(values).unwrap_or_default(),
        idx_xy: to_i64(out.idx_xy),
        idx_yx: out.idx_yx.map(to_i64).unwrap_or_default(),
        grads,
    }
}

#[test]
fn wgpu_matches_ndarray() {
    let Some(gpu) = test_wgpu_device() else { return };
    let cpu = ndarray();
    let plain = Case::padded(51, false);
    let with_normals = Case::padded(52, true);
    let configs = [
        (&plain, ChamferOptions::new()),
        (&plain, ChamferOptions::new().with_norm(ChamferNorm::L1).with_weights(vec![1.0, 0.5, 2.0])),
        (
            &plain,
            ChamferOptions::new().with_point_reduction(PointReduction::Max).with_batch_reduction(BatchReduction::None),
        ),
        (
            &plain,
            ChamferOptions::new()
                .with_point_reduction(PointReduction::None)
                .with_batch_reduction(BatchReduction::None)
                .with_single_directional(true),
        ),
        (&with_normals, ChamferOptions::new().with_point_reduction(PointReduction::Sum)),
    ];
    for (case, o) in configs {
        let label = format!("{:?}/{:?} {:?}", o.point_reduction, o.batch_reduction, o.norm);
        let (cpu_run, gpu_run) = (run(case, &o, &cpu), run(case, &o, &gpu));
        assert_close(&format!("{label} values"), &gpu_run.values, &cpu_run.values, 1e-4, 1e-7);
        assert_close(&format!("{label} normal term"), &gpu_run.normal_term, &cpu_run.normal_term, 1e-4, 1e-7);
        assert_eq!(gpu_run.idx_xy, cpu_run.idx_xy, "{label} idx_xy");
        assert_eq!(gpu_run.idx_yx, cpu_run.idx_yx, "{label} idx_yx");
        assert_close(&format!("{label} gradients"), &gpu_run.grads, &cpu_run.grads, 1e-4, 1e-6);
    }
    // The other public fns take the device path too.
    let c = &plain;
    let b = c.b();
    let on = |d: &Device| {
        let x = tensor3(&c.x.data, [b, c.x.p, 3], d, DType::F32);
        let y = tensor3(&c.y.data, [b, c.y.p, 3], d, DType::F32);
        let nn =
            nearest_neighbors(x.clone(), y.clone(), Some(&c.x.lengths), Some(&c.y.lengths), ChamferNorm::L2Squared)
                .unwrap();
        let f = fscore_padded(x, y, 0.3, Some(&c.x.lengths), Some(&c.y.lengths)).unwrap();
        (to_i64(nn.idx), to_f64(nn.dist), f)
    };
    let (i_cpu, d_cpu, f_cpu) = on(&cpu);
    let (i_gpu, d_gpu, f_gpu) = on(&gpu);
    assert_eq!(i_gpu, i_cpu);
    assert_close("nearest distances", &d_gpu, &d_cpu, 1e-4, 1e-7);
    assert_eq!(f_gpu, f_cpu);
}
