//! tests/refdata `chamfer_*`: per-item values (f64 reference), nearest-neighbour indices
//! and the gradients of the batch-mean CD, computed by PyTorch / SciPy.

use burn::tensor::{DType, Device};

use super::naive::{HostCloud, distance};
use super::{assert_close, ndarray, read_npy, tensor3, to_f64, to_i64};
use crate::ops::BatchReduction;
use crate::ops::chamfer::{ChamferNorm, ChamferOptions, chamfer_distance};

/// A query point whose neighbour differs from the reference's: `(item, query, ours, reference)`.
type Tie = (usize, usize, usize, usize);

/// Indices agree except where both candidates are (to f32 precision) equally near.
fn check_indices(what: &str, got: &[i64], want: &[i64], q: &HostCloud, r: &HostCloud) -> Vec<Tie> {
    let mut ties = Vec::new();
    for (k, (&g, &w)) in got.iter().zip(want).enumerate() {
        if g != w {
            let (item, i, g, w) = (k / q.p, k % q.p, g as usize, w as usize);
            let dg = distance(q.point(item, i), r.point(item, g), ChamferNorm::L2Squared);
            let dw = distance(q.point(item, i), r.point(item, w), ChamferNorm::L2Squared);
            assert!(
                (dg - dw).abs() <= 1e-6 * dw.max(1e-12),
                "{what}[{item}, {i}]: {g} (d = {dg}) vs reference {w} (d = {dw})"
            );
            ties.push((item, i, g, w));
        }
    }
    assert!(ties.len() * 1000 <= got.len(), "{what}: {} tie mismatches of {}", ties.len(), got.len());
    ties
}

/// Points whose gradient a tie changes: the query point, and both candidate neighbours in
/// the other cloud. Returns (points of the query cloud, points of the other cloud), as
/// flat `item * p + i` indices.
fn tie_points(ties: &[Tie], q_p: usize, r_p: usize) -> (Vec<usize>, Vec<usize>) {
    let queries = ties.iter().map(|&(b, i, _, _)| b * q_p + i).collect();
    let candidates = ties.iter().flat_map(|&(b, _, g, w)| [b * r_p + g, b * r_p + w]).collect();
    (queries, candidates)
}

/// d(batch-mean CD)/d q in f64 from the reference's own neighbour indices (the closed form
/// `2 (q_i - r_nn(i)) / (B N_q) + sum over r_j whose neighbour is q_i of 2 (q_i - r_j) / (B N_r)`).
fn closed_form_gradient(q: &HostCloud, r: &HostCloud, idx_qr: &[i64], idx_rq: &[i64]) -> Vec<f64> {
    let b = q.lengths.len();
    let mut g = vec![0.0; q.data.len()];
    for item in 0..b {
        for i in 0..q.p {
            let (qi, rn) = (q.point(item, i), r.point(item, idx_qr[item * q.p + i] as usize));
            for c in 0..3 {
                g[(item * q.p + i) * 3 + c] += 2.0 * (qi[c] - rn[c]) / (b * q.p) as f64;
            }
        }
        for j in 0..r.p {
            let i = idx_rq[item * r.p + j] as usize;
            let (qi, rj) = (q.point(item, i), r.point(item, j));
            for c in 0..3 {
                g[(item * q.p + i) * 3 + c] += 2.0 * (qi[c] - rj[c]) / (b * r.p) as f64;
            }
        }
    }
    g
}

/// Points (flat `item * p + i`) where `a` and `b` differ by more than the tolerance of
/// [`check_gradient`].
fn differing_points(a: &[f64], b: &[f64]) -> Vec<usize> {
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut points: Vec<usize> =
        (0..a.len()).filter(|&k| (a[k] - b[k]).abs() > 1e-4 * b[k].abs() + 1e-5 * scale).map(|k| k / 3).collect();
    points.dedup();
    points
}

/// Gradient `got` against `want`: per element within 1e-4 relative (with a floor of 1e-5 of
/// the largest element, where f32 cancellation dominates both sides), and the whole vector
/// within 1e-4 in relative L2 norm. `skip`: points left out of the comparison.
fn check_gradient(what: &str, got: &[f64], want: &[f64], skip: &[usize]) {
    let (mut got, mut want) = (got.to_vec(), want.to_vec());
    for &k in skip {
        for c in 0..3 {
            (got[k * 3 + c], want[k * 3 + c]) = (0.0, 0.0);
        }
    }
    let scale = want.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert_close(what, &got, &want, 1e-4, 1e-5 * scale);
    let norm = |v: &mut dyn Iterator<Item = f64>| v.map(|e| e * e).sum::<f64>().sqrt();
    let err = norm(&mut got.iter().zip(&want).map(|(a, b)| a - b));
    let reference = norm(&mut want.iter().copied());
    assert!(err <= 1e-4 * reference, "{what}: relative L2 error {}", err / reference);
}

/// Our gradient against the reference file and against the closed form from the reference
/// indices. The 16384 file disagrees with its own indices at a handful of points (10 of
/// 16384 in x): its gradient came from PyTorch's f32 matmul form `|x|^2 - 2 x.y + |y|^2`,
/// whose error (~1e-6) exceeds the gap between the two nearest candidates there, so it used
/// the other one. Those points, at most 0.1%, are compared with the closed form only.
fn check_gradients(tag: &str, name: &str, got: &[f64], closed_form: &[f64], skip: &[usize]) {
    let (_, file) = read_npy::<f32>(&format!("chamfer_{tag}_grad_{name}.npy"));
    let file: Vec<f64> = file.into_iter().map(f64::from).collect();
    let inconsistent = differing_points(&file, closed_form);
    let points = got.len() / 3;
    assert!(
        inconsistent.len() * 1000 <= points,
        "{tag} grad_{name}: reference file off its own indices at {} points",
        inconsistent.len()
    );
    eprintln!("{tag} grad_{name}: the reference file disagrees with its own indices at points {inconsistent:?}");
    check_gradient(&format!("{tag} d CD / d {name} vs closed form"), got, closed_form, skip);
    let skip_file: Vec<usize> = skip.iter().chain(&inconsistent).copied().collect();
    check_gradient(&format!("{tag} d CD / d {name} vs reference file"), got, &file, &skip_file);
}

fn check_case(tag: &str, device: &Device) {
    let (shape, x) = read_npy::<f32>(&format!("chamfer_{tag}_x.npy"));
    let (_, y) = read_npy::<f32>(&format!("chamfer_{tag}_y.npy"));
    let (_, cd_ref) = read_npy::<f64>(&format!("chamfer_{tag}_cd_ref.npy"));
    let (_, idx_xy_ref) = read_npy::<i64>(&format!("chamfer_{tag}_idx_xy.npy"));
    let (_, idx_yx_ref) = read_npy::<i64>(&format!("chamfer_{tag}_idx_yx.npy"));
    let (b, p) = (shape[0], shape[1]);
    let x: Vec<f64> = x.into_iter().map(f64::from).collect();
    let y: Vec<f64> = y.into_iter().map(f64::from).collect();
    let (hx, hy) = (HostCloud::full(x.clone(), b, p), HostCloud::full(y.clone(), b, p));

    let ad = device.clone().autodiff();
    let xt = tensor3(&x, [b, p, 3], &ad, DType::F32).require_grad();
    let yt = tensor3(&y, [b, p, 3], &ad, DType::F32).require_grad();
    let out =
        chamfer_distance(xt.clone(), yt.clone(), &ChamferOptions::new().with_batch_reduction(BatchReduction::None))
            .unwrap();
    let per_item = out.distance.reduced().unwrap();
    assert_close(&format!("{tag} per-item CD"), &to_f64(per_item.clone()), &cd_ref, 1e-5, 0.0);
    let ties_xy = check_indices(&format!("{tag} idx_xy"), &to_i64(out.idx_xy), &idx_xy_ref, &hx, &hy);
    let ties_yx = check_indices(&format!("{tag} idx_yx"), &to_i64(out.idx_yx.unwrap()), &idx_yx_ref, &hy, &hx);

    // The batch mean of the per-item values is the reference's loss.
    let grads = per_item.mean().backward();
    let (x_queries, y_candidates) = tie_points(&ties_xy, p, p);
    let (y_queries, x_candidates) = tie_points(&ties_yx, p, p);
    let skip_x: Vec<usize> = x_queries.into_iter().chain(x_candidates).collect();
    let skip_y: Vec<usize> = y_queries.into_iter().chain(y_candidates).collect();
    let cf_x = closed_form_gradient(&hx, &hy, &idx_xy_ref, &idx_yx_ref);
    let cf_y = closed_form_gradient(&hy, &hx, &idx_yx_ref, &idx_xy_ref);
    check_gradients(tag, "x", &to_f64(xt.grad(&grads).unwrap()), &cf_x, &skip_x);
    check_gradients(tag, "y", &to_f64(yt.grad(&grads).unwrap()), &cf_y, &skip_y);
}

#[test]
fn refdata_1024_batch16_values_indices_gradients() {
    check_case("1024", &ndarray());
}

#[test]
fn refdata_16384_values_indices_gradients() {
    check_case("16384", &ndarray());
}

#[test]
fn refdata_1024_values_indices_gradients_on_flex() {
    check_case("1024", &Device::flex());
}
