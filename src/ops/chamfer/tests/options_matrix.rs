//! Every combination of options against the naive implementation, on padded batches whose
//! padding holds NaN (which must be ignored).

use burn::tensor::{DType, Device};

use super::naive::{self, HostCloud, NaiveValue};
use super::{assert_close, ndarray, poison_padding, random_cloud, tensor3, to_f64, to_i64};
use crate::ops::chamfer::{ChamferNorm, ChamferOptions, ChamferValue, chamfer_distance};
use crate::ops::{BatchReduction, PointReduction};

/// Options on one batch, all compared with [`naive::chamfer`].
pub(super) struct Case {
    pub x: HostCloud,
    pub y: HostCloud,
    pub normals: Option<(HostCloud, HostCloud)>,
}

impl Case {
    /// B = 3 items of unequal sizes, N = 7, M = 5.
    pub fn padded(seed: u64, with_normals: bool) -> Case {
        let (b, n, m) = (3, 7, 5);
        let (xl, yl) = (vec![7, 4, 2], vec![5, 5, 1]);
        let mut x = random_cloud(seed, b, n);
        let mut y = random_cloud(seed + 1, b, m);
        poison_padding(&mut x, n, &xl, f64::NAN);
        poison_padding(&mut y, m, &yl, f64::INFINITY);
        let normals = with_normals.then(|| {
            let centred = |v: Vec<f64>| v.into_iter().map(|c| c - 0.5).collect::<Vec<_>>();
            let mut nx = centred(random_cloud(seed + 2, b, n));
            let mut ny = centred(random_cloud(seed + 3, b, m));
            poison_padding(&mut nx, n, &xl, f64::NAN);
            poison_padding(&mut ny, m, &yl, f64::NAN);
            (HostCloud { data: nx, p: n, lengths: xl.clone() }, HostCloud { data: ny, p: m, lengths: yl.clone() })
        });
        Case { x: HostCloud { data: x, p: n, lengths: xl }, y: HostCloud { data: y, p: m, lengths: yl }, normals }
    }

    pub fn b(&self) -> usize {
        self.x.lengths.len()
    }

    /// The options with this case's lengths (and normals as tensors on `device`).
    pub fn options(&self, base: ChamferOptions, device: &Device, dtype: DType) -> ChamferOptions {
        let mut o = base.with_x_lengths(self.x.lengths.clone()).with_y_lengths(self.y.lengths.clone());
        if let Some((nx, ny)) = &self.normals {
            o = o.with_normals(
                tensor3(&nx.data, [self.b(), nx.p, 3], device, dtype),
                tensor3(&ny.data, [self.b(), ny.p, 3], device, dtype),
            );
        }
        o
    }

    /// Runs both implementations and compares values and indices.
    pub fn check(&self, base: ChamferOptions, device: &Device, rel: f64, abs: f64) {
        let dtype = DType::F32;
        let o = self.options(base, device, dtype);
        let label = format!(
            "{:?}/{:?} {:?} single={} normals={} abs_cos={} weights={:?}",
            o.point_reduction,
            o.batch_reduction,
            o.norm,
            o.single_directional,
            o.normals.is_some(),
            o.abs_cosine,
            o.weights
        );
        let x = tensor3(&self.x.data, [self.b(), self.x.p, 3], device, dtype);
        let y = tensor3(&self.y.data, [self.b(), self.y.p, 3], device, dtype);
        let out = chamfer_distance(x, y, &o).unwrap_or_else(|e| panic!("{label}: {e}"));
        let want = naive::chamfer(&self.x, &self.y, self.normals.as_ref().map(|(a, b)| (a, b)), &o);
        compare(&format!("{label} distance"), out.distance, want.distance, rel, abs);
        match (out.normals, want.normals) {
            (Some(got), Some(want)) => compare(&format!("{label} normals"), got, want, rel, abs),
            (None, None) => {}
            (got, want) => panic!("{label}: normals {} vs naive {}", got.is_some(), want.is_some()),
        }
        let as_i64 = |v: Vec<usize>| v.into_iter().map(|i| i as i64).collect::<Vec<_>>();
        assert_eq!(to_i64(out.idx_xy), as_i64(want.idx_xy), "{label}: idx_xy");
        assert_eq!(out.idx_yx.map(to_i64), want.idx_yx.map(as_i64), "{label}: idx_yx");
    }
}

fn compare(label: &str, got: ChamferValue, want: NaiveValue, rel: f64, abs: f64) {
    match (got, want) {
        (ChamferValue::Reduced(g), NaiveValue::Reduced(w)) => assert_close(label, &to_f64(g), &w, rel, abs),
        (ChamferValue::PerPoint { x: gx, y: gy }, NaiveValue::PerPoint(wx, wy)) => {
            assert_close(&format!("{label} x"), &to_f64(gx), &wx, rel, abs);
            match (gy, wy) {
                (Some(gy), Some(wy)) => assert_close(&format!("{label} y"), &to_f64(gy), &wy, rel, abs),
                (None, None) => {}
                _ => panic!("{label}: y per-point presence differs"),
            }
        }
        (g, w) => panic!("{label}: got {g:?}, naive {w:?}"),
    }
}

/// Every valid combination of reductions, norms, directions and weights.
pub(super) fn all_options() -> Vec<ChamferOptions> {
    let mut all = Vec::new();
    let combos = [
        (PointReduction::Mean, BatchReduction::Mean),
        (PointReduction::Mean, BatchReduction::Sum),
        (PointReduction::Mean, BatchReduction::None),
        (PointReduction::Sum, BatchReduction::Mean),
        (PointReduction::Sum, BatchReduction::None),
        (PointReduction::Max, BatchReduction::Mean),
        (PointReduction::Max, BatchReduction::None),
        (PointReduction::None, BatchReduction::None),
    ];
    for (pr, br) in combos {
        for norm in [ChamferNorm::L2Squared, ChamferNorm::L1] {
            for single in [false, true] {
                for weights in [None, Some(vec![0.5, 2.0, 0.0]), Some(vec![0.0; 3])] {
                    let mut o = ChamferOptions::new()
                        .with_point_reduction(pr)
                        .with_batch_reduction(br)
                        .with_norm(norm)
                        .with_single_directional(single);
                    if let Some(w) = weights {
                        o = o.with_weights(w);
                    }
                    all.push(o);
                }
            }
        }
    }
    all
}

#[test]
fn every_option_matches_naive_with_nan_padding() {
    let device = ndarray();
    let case = Case::padded(7, false);
    for o in all_options() {
        case.check(o, &device, 1e-5, 1e-6);
    }
}

#[test]
fn normal_term_matches_naive() {
    let device = ndarray();
    let case = Case::padded(11, true);
    for o in all_options().into_iter().filter(|o| o.point_reduction != PointReduction::Max) {
        for abs_cosine in [true, false] {
            case.check(o.clone().with_abs_cosine(abs_cosine), &device, 1e-5, 1e-6);
        }
    }
}

#[test]
fn default_options_are_pytorch3d_defaults_on_flex() {
    // Unpadded, default options: the paper's CD, batch mean; flex takes the KD-tree path too.
    let (b, n, m) = (2, 40, 33);
    let case = Case {
        x: HostCloud::full(random_cloud(3, b, n), b, n),
        y: HostCloud::full(random_cloud(4, b, m), b, m),
        normals: None,
    };
    case.check(ChamferOptions::default(), &Device::flex(), 1e-5, 1e-7);
}

#[test]
fn degenerate_clouds_match_naive_distances() {
    // Points on axis-aligned planes (many equal coordinates per axis, as on CAD templates),
    // exact duplicates, and single-point items. Ties make indices ambiguous: compare the
    // per-point distances, which are not.
    let (b, n, m) = (2, 300, 200);
    let plane = |seed: u64, p: usize| -> Vec<f64> {
        let mut v = random_cloud(seed, b, p);
        for (k, point) in v.chunks_mut(3).enumerate() {
            point[k % 3] = (k % 2) as f64; // on the faces x, y or z = 0 or 1
            if k % 5 == 0 {
                point.copy_from_slice(&[0.5, 0.5, 1.0]); // duplicates
            }
        }
        v
    };
    let case = Case {
        x: HostCloud { data: plane(61, n), p: n, lengths: vec![n, 1] },
        y: HostCloud { data: plane(62, m), p: m, lengths: vec![m, 1] },
        normals: None,
    };
    let device = ndarray();
    let o = case.options(
        ChamferOptions::new().with_point_reduction(PointReduction::None).with_batch_reduction(BatchReduction::None),
        &device,
        DType::F32,
    );
    let x = tensor3(&case.x.data, [b, n, 3], &device, DType::F32);
    let y = tensor3(&case.y.data, [b, m, 3], &device, DType::F32);
    let (dx, dy) = chamfer_distance(x, y, &o).unwrap().distance.per_point().unwrap();
    let want = naive::chamfer(&case.x, &case.y, None, &o);
    let NaiveValue::PerPoint(wx, Some(wy)) = want.distance else { panic!("naive: {:?}", want.distance) };
    assert_close("x -> y", &to_f64(dx), &wx, 1e-5, 1e-7);
    assert_close("y -> x", &to_f64(dy.unwrap()), &wy, 1e-5, 1e-7);
}
