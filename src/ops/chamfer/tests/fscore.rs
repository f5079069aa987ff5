//! F-score: closed-form cases (partners at known offsets, far from every other point) and
//! random clouds against the naive search.

use burn::tensor::DType;

use super::naive::{self, HostCloud};
use super::{assert_close, ndarray, random_cloud, tensor3};
use crate::ops::chamfer::{ChamferNorm, fscore, fscore_padded};

/// x: 10 points 1 apart on a line; y: each x moved up by 0.05 (first 6) or 0.3 (last 4),
/// then `extra` points far away.
fn line_pair(extra: usize) -> (Vec<f64>, Vec<f64>) {
    let x: Vec<f64> = (0..10).flat_map(|i| [i as f64, 0.0, 0.0]).collect();
    let mut y: Vec<f64> = (0..10).flat_map(|i| [i as f64, 0.0, if i < 6 { 0.05 } else { 0.3 }]).collect();
    y.extend((0..extra).flat_map(|k| [100.0 + k as f64, 0.0, 0.0]));
    (x, y)
}

#[test]
fn fscore_of_known_offsets() {
    let device = ndarray();
    let (x, y) = line_pair(0);
    let run = |t: f32| {
        let f = fscore(tensor3(&x, [1, 10, 3], &device, DType::F32), tensor3(&y, [1, 10, 3], &device, DType::F32), t)
            .unwrap();
        [f.precision[0], f.recall[0], f.fscore[0]].map(f64::from)
    };
    assert_close("threshold 0.1", &run(0.1), &[0.6, 0.6, 0.6], 1e-6, 0.0);
    assert_close("threshold 0.5", &run(0.5), &[1.0, 1.0, 1.0], 1e-6, 0.0);
    assert_close("threshold 0.01", &run(0.01), &[0.0, 0.0, 0.0], 0.0, 0.0);
}

#[test]
fn fscore_with_unmatched_ground_truth_and_padding() {
    let device = ndarray();
    let (x, y) = line_pair(5);
    let f = fscore(tensor3(&x, [1, 10, 3], &device, DType::F32), tensor3(&y, [1, 15, 3], &device, DType::F32), 0.1)
        .unwrap();
    // precision 6/10, recall 6/15, F = 2 * 0.6 * 0.4 / 1.0.
    assert_close("p, r, f", &[f.precision[0], f.recall[0], f.fscore[0]].map(f64::from), &[0.6, 0.4, 0.48], 1e-6, 0.0);
    // The 5 far points as padding of a 2-item batch (second item: y = x exactly).
    let mut x2 = x.clone();
    x2.extend(&x);
    let mut y2 = y.clone();
    y2.extend(&x);
    y2.extend(std::iter::repeat_n(f64::NAN, 15));
    let f = fscore_padded(
        tensor3(&x2, [2, 10, 3], &device, DType::F32),
        tensor3(&y2, [2, 15, 3], &device, DType::F32),
        0.1,
        None,
        Some(&[15, 10]),
    )
    .unwrap();
    assert_close(
        "padded precision",
        &f.precision.iter().map(|&v| f64::from(v)).collect::<Vec<_>>(),
        &[0.6, 1.0],
        1e-6,
        0.0,
    );
    assert_close("padded recall", &f.recall.iter().map(|&v| f64::from(v)).collect::<Vec<_>>(), &[0.4, 1.0], 1e-6, 0.0);
}

#[test]
fn fscore_matches_naive_on_random_clouds() {
    let device = ndarray();
    let (b, n, m) = (2, 50, 37);
    let (x, y) = (random_cloud(41, b, n), random_cloud(42, b, m));
    let (hx, hy) = (HostCloud::full(x.clone(), b, n), HostCloud::full(y.clone(), b, m));
    let t = 0.12f32;
    let f =
        fscore(tensor3(&x, [b, n, 3], &device, DType::F32), tensor3(&y, [b, m, 3], &device, DType::F32), t).unwrap();
    let within = |q: &HostCloud, r: &HostCloud| -> Vec<f64> {
        let (_, d) = naive::nearest_one(q, r, ChamferNorm::L2Squared);
        d.chunks(q.p).map(|row| row.iter().filter(|&&d| d.sqrt() < f64::from(t)).count() as f64 / q.p as f64).collect()
    };
    let (p, r) = (within(&hx, &hy), within(&hy, &hx));
    let fs: Vec<f64> = p.iter().zip(&r).map(|(p, r)| 2.0 * p * r / (p + r)).collect();
    let as64 = |v: &[f32]| v.iter().map(|&v| f64::from(v)).collect::<Vec<_>>();
    assert_close("precision", &as64(&f.precision), &p, 1e-6, 0.0);
    assert_close("recall", &as64(&f.recall), &r, 1e-6, 0.0);
    assert_close("fscore", &as64(&f.fscore), &fs, 1e-6, 0.0);
}
