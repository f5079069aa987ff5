//! Nearest neighbours between padded batches of clouds, on whatever backend the tensors live:
//! a KD-tree on the host CPU backends, tiled brute force with tensor ops elsewhere.

use burn::tensor::{Device, Int, Tensor, TensorData};

use super::ChamferNorm;
use super::input::{CloudPair, check_finite_device, check_finite_host, padding_mask, zero_padding};
use super::kdtree::{self, Padded};
use super::tiled::{self, TILE_BUDGET};
use crate::Result;
use crate::ops::host::read_vec;

/// Result of [`nearest_neighbors`].
#[derive(Debug, Clone)]
pub struct NearestNeighbors {
    /// `[B, N]`: index into `y[b]` of the nearest neighbour of `x[b, i]`; 0 on padding.
    pub idx: Tensor<2, Int>,
    /// `[B, N]`: the distance (under the chosen norm) to that neighbour, recomputed from the
    /// gathered points so it is differentiable with respect to `x` and `y`; 0 on padding.
    pub dist: Tensor<2>,
}

/// The nearest point of `y` to each point of `x`, per item (pytorch3d `knn_points` with K = 1).
///
/// # Shapes
/// - `x`: `[B, N, 3]`, `y`: `[B, M, 3]`
/// - `x_lengths`, `y_lengths`: `[B]`, points in use per item (default all); padding is ignored
/// - output `idx`, `dist`: `[B, N]`
///
/// Ties go to either point. Errors on empty clouds, mismatched batches, lengths out of
/// `1..=N` / `1..=M`, and non-finite coordinates (in the used part).
pub fn nearest_neighbors(
    x: Tensor<3>,
    y: Tensor<3>,
    x_lengths: Option<&[usize]>,
    y_lengths: Option<&[usize]>,
    norm: ChamferNorm,
) -> Result<NearestNeighbors> {
    const OP: &str = "nearest_neighbors";
    let pair = CloudPair::new(OP, &x, &y, x_lengths, y_lengths)?;
    let x = zero_padding(x, &pair.x_len);
    let y = zero_padding(y, &pair.y_len);
    let (idx, _) = search(OP, &x, &y, &pair, norm, false)?;
    let mut dist = gathered_distance(x, y, idx.clone(), norm);
    if pair.x_padded() {
        dist = dist.mask_fill(padding_mask(&pair.x_len, pair.n, &idx.device()), 0.0);
    }
    Ok(NearestNeighbors { idx, dist })
}

/// Whether `device` is a host CPU backend (flex, ndarray), where a KD-tree wins.
pub(super) fn is_host_cpu(device: &Device) -> bool {
    let d = device.clone().inner();
    #[allow(deprecated)]
    let ndarray = Device::ndarray();
    d == Device::flex() || d == ndarray
}

/// Checks the used coordinates are finite, then finds `x -> y` and (when `both`) `y -> x`
/// neighbours. `x` and `y` have zeroed padding; their autodiff graphs are not touched.
pub(super) fn search(
    op: &'static str,
    x: &Tensor<3>,
    y: &Tensor<3>,
    pair: &CloudPair,
    norm: ChamferNorm,
    both: bool,
) -> Result<(Tensor<2, Int>, Option<Tensor<2, Int>>)> {
    let device = x.device();
    if is_host_cpu(&device) {
        let xs = read_vec::<f32, 3, _>(op, x.clone())?;
        let ys = read_vec::<f32, 3, _>(op, y.clone())?;
        let (xy, yx) = search_host(op, &xs, &ys, pair, norm, both)?;
        Ok((index_tensor(xy, pair.b, &device), yx.map(|v| index_tensor(v, pair.b, &device))))
    } else {
        let (xi, yi) = (x.clone().inner(), y.clone().inner());
        check_finite_device(op, "x", &xi, &pair.x_len)?;
        check_finite_device(op, "y", &yi, &pair.y_len)?;
        let xy = tiled::nearest_one(xi.clone(), yi.clone(), pair, norm, TILE_BUDGET);
        let yx = both.then(|| tiled::nearest_one(yi, xi, &pair.swapped(), norm, TILE_BUDGET));
        Ok((xy, yx))
    }
}

/// [`search`] on host copies `xs [B, N, 3]`, `ys [B, M, 3]` (row major, padding zeroed):
/// checks the used coordinates are finite, then runs the KD-tree searches, both directions
/// in parallel. Indices as in [`kdtree::nearest_one`].
pub(super) fn search_host(
    op: &'static str,
    xs: &[f32],
    ys: &[f32],
    pair: &CloudPair,
    norm: ChamferNorm,
    both: bool,
) -> Result<(Vec<i64>, Option<Vec<i64>>)> {
    check_finite_host(op, "x", xs, pair.n, &pair.x_len)?;
    check_finite_host(op, "y", ys, pair.m, &pair.y_len)?;
    let xp = Padded { data: xs, p: pair.n, lengths: &pair.x_len };
    let yp = Padded { data: ys, p: pair.m, lengths: &pair.y_len };
    Ok(if both {
        let (xy, yx) = rayon::join(|| kdtree::nearest_one(xp, yp, norm), || kdtree::nearest_one(yp, xp, norm));
        (xy, Some(yx))
    } else {
        (kdtree::nearest_one(xp, yp, norm), None)
    })
}

/// Host indices `[B * P]` as a `[B, P]` tensor on `device`.
pub(super) fn index_tensor(idx: Vec<i64>, b: usize, device: &Device) -> Tensor<2, Int> {
    let p = idx.len() / b;
    Tensor::from_data(TensorData::new(idx, [b, p]), device)
}

/// `t [B, P, C]` gathered at `idx [B, Q]` along the points: `[B, Q, C]`, differentiable in `t`.
///
/// A row `select` on the flattened batch rather than `gather` with the index repeated over
/// C: whole rows are copied, and the backward is a row-wise index add (2-3x faster on flex).
pub(super) fn gather_points(t: Tensor<3>, idx: Tensor<2, Int>) -> Tensor<3> {
    let [b, p, c] = t.dims();
    let q = idx.dims()[1];
    let offsets = Tensor::<1, Int>::arange(0..b as i64, &idx.device()).mul_scalar(p as i64).reshape([b, 1]);
    let rows = (idx + offsets).reshape([b * q]);
    t.reshape([b * p, c]).select(0, rows).reshape([b, q, c])
}

/// `[B, P]`: distance of each point of `query` to `reference[idx]`, recomputed with tensor
/// ops so it is differentiable in both clouds and equal on every backend.
pub(super) fn gathered_distance(
    query: Tensor<3>,
    reference: Tensor<3>,
    idx: Tensor<2, Int>,
    norm: ChamferNorm,
) -> Tensor<2> {
    let [b, p, _] = query.dims();
    let diff = query - gather_points(reference, idx);
    let per_axis = match norm {
        ChamferNorm::L2Squared => diff.square(),
        ChamferNorm::L1 => diff.abs(),
    };
    per_axis.sum_dim(2).reshape([b, p])
}
