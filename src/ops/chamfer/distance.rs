//! [`chamfer_distance`]: neighbours off the graph, then distances recomputed from gathered
//! points, so gradients flow to both clouds with plain tensor ops on every backend.

use burn::tensor::{Int, Tensor, TensorData};

use super::closed_form;
use super::input::{CloudPair, check_finite_device, check_weights, zero_padding};
use super::nearest::{gather_points, gathered_distance, is_host_cpu, search};
use super::{ChamferOptions, ChamferOutput, ChamferValue};
use crate::ops::{BatchReduction, PointReduction};
use crate::{Error, Result};

/// `eps` of the cosine: each normal's length is clamped to at least this (as torch's
/// `cosine_similarity(eps=1e-6)`), so zero normals give cosine 0, not NaN.
const COSINE_EPS: f64 = 1e-6;

/// Chamfer distance between two batches of point clouds (pytorch3d `chamfer_distance`).
///
/// With default options, per item `mean_i min_j |x_i - y_j|^2 + mean_j min_i |x_i - y_j|^2`,
/// then the mean over the batch: DeformNet's loss. [`ChamferOptions`] adds padding lengths,
/// item weights, point reductions mean / sum / max (Hausdorff: the larger of the two
/// directions' maxima) / none, batch reductions mean / sum / none, the L1 norm, one
/// direction only, and the normal-consistency term.
///
/// # Shapes
/// - `x`: `[B, N, 3]`, `y`: `[B, M, 3]`; normals (options) the same
/// - lengths, weights (options): `[B]`
/// - output: see [`ChamferValue`]; `idx_xy` `[B, N]`, `idx_yx` `[B, M]`
///
/// # Errors
/// [`Error::Shape`] for wrong shapes, mismatched batch sizes, empty clouds, lengths outside
/// `1..=N` / `1..=M`, weights of the wrong length or negative, NaN or infinite coordinates
/// or normals (padding excepted); [`Error::InvalidArgument`] for option combinations
/// pytorch3d also refuses (point reduction none with a batch reduction; max with normals).
///
/// # Differences from pytorch3d
/// Lengths of 0 are refused (pytorch3d returns 0 for such items); padding may hold anything;
/// with all weights zero the result is zeros of the usual shape; at an exact tie the chosen
/// neighbour may differ, as may the L1 gradient where a coordinate difference is exactly 0.
pub fn chamfer_distance(x: Tensor<3>, y: Tensor<3>, options: &ChamferOptions) -> Result<ChamferOutput> {
    chamfer_distance_with(x, y, options, true)
}

/// [`chamfer_distance`]; `closed_form: false` keeps the mean and sum reductions on the
/// general tensor-op path on the CPU backends too (for tests comparing the two).
pub(super) fn chamfer_distance_with(
    x: Tensor<3>,
    y: Tensor<3>,
    options: &ChamferOptions,
    closed_form: bool,
) -> Result<ChamferOutput> {
    const OP: &str = "chamfer_distance";
    let pair = CloudPair::new(OP, &x, &y, options.x_lengths.as_deref(), options.y_lengths.as_deref())?;
    let weights = options.weights.as_deref();
    check_weights(OP, weights, pair.b)?;
    let (points, batch) = (options.point_reduction, options.batch_reduction);
    if points == PointReduction::None && batch != BatchReduction::None {
        return Err(Error::InvalidArgument(format!(
            "{OP}: point reduction none keeps per-point values, so the batch reduction must be none too, not {batch:?}"
        )));
    }
    if points == PointReduction::Max && options.normals.is_some() {
        return Err(Error::InvalidArgument(format!(
            "{OP}: the normal term has no max reduction; drop the normals or use mean or sum"
        )));
    }
    let normals = match &options.normals {
        Some((nx, ny)) => Some(check_normals(OP, nx, ny, &x, &y, &pair)?),
        None => None,
    };

    if closed_form && is_host_cpu(&x.device()) && closed_form::applies(options) {
        return closed_form::chamfer(OP, x, y, &pair, options);
    }
    let x = zero_padding(x, &pair.x_len);
    let y = zero_padding(y, &pair.y_len);
    let both = !options.single_directional;
    let (idx_xy, idx_yx) = search(OP, &x, &y, &pair, options.norm, both)?;

    let scale_x = point_scale(&pair.x_len, pair.n, weights, &x);
    let scale_y = point_scale(&pair.y_len, pair.m, weights, &x);
    let dist_x = scaled(gathered_distance(x.clone(), y.clone(), idx_xy.clone(), options.norm), &scale_x);
    let dist_y = idx_yx.clone().map(|idx| scaled(gathered_distance(y.clone(), x.clone(), idx, options.norm), &scale_y));
    let normal_terms = normals.map(|(nx, ny)| {
        let term_x = scaled(normal_term(nx.clone(), ny.clone(), idx_xy.clone(), options.abs_cosine), &scale_x);
        let term_y = idx_yx.clone().map(|idx| scaled(normal_term(ny, nx, idx, options.abs_cosine), &scale_y));
        (term_x, term_y)
    });

    let reduce = |(px, py): (Tensor<2>, Option<Tensor<2>>)| -> Result<ChamferValue> {
        let Some(rx) = points.reduce(px.clone(), &pair.x_len)? else {
            return Ok(ChamferValue::PerPoint { x: px, y: py });
        };
        let ry = match py {
            Some(py) => points.reduce(py, &pair.y_len)?,
            None => None,
        };
        let per_item = match ry {
            Some(ry) if points == PointReduction::Max => rx.max_pair(ry),
            Some(ry) => rx + ry,
            None => rx,
        };
        Ok(ChamferValue::Reduced(batch.reduce(per_item, weights)?))
    };
    Ok(ChamferOutput {
        distance: reduce((dist_x, dist_y))?,
        normals: normal_terms.map(reduce).transpose()?,
        idx_xy,
        idx_yx,
    })
}

/// Normals with the shapes of their clouds, on the same device, finite; padding zeroed.
fn check_normals(
    op: &'static str,
    nx: &Tensor<3>,
    ny: &Tensor<3>,
    x: &Tensor<3>,
    y: &Tensor<3>,
    pair: &CloudPair,
) -> Result<(Tensor<3>, Tensor<3>)> {
    if nx.dims() != x.dims() || ny.dims() != y.dims() {
        return Err(Error::shape(
            op,
            format!(
                "normals must have the shapes of their clouds: x {:?} / x_normals {:?}, y {:?} / y_normals {:?}",
                x.dims(),
                nx.dims(),
                y.dims(),
                ny.dims()
            ),
        ));
    }
    if nx.device() != x.device() || ny.device() != x.device() {
        return Err(Error::shape(op, "normals must be on the device of the clouds"));
    }
    let nx = zero_padding(nx.clone(), &pair.x_len);
    let ny = zero_padding(ny.clone(), &pair.y_len);
    check_finite_device(op, "x_normals", &nx, &pair.x_len)?;
    check_finite_device(op, "y_normals", &ny, &pair.y_len)?;
    Ok((nx, ny))
}

/// `[B, P]` factor for per-point values: the item's weight on used points, 0 on padding;
/// `None` when it would be all ones.
fn point_scale(lengths: &[usize], p: usize, weights: Option<&[f32]>, like: &Tensor<3>) -> Option<Tensor<2>> {
    if weights.is_none() && lengths.iter().all(|&l| l == p) {
        return None;
    }
    let scale: Vec<f32> = lengths
        .iter()
        .enumerate()
        .flat_map(|(b, &l)| {
            let w = weights.map_or(1.0, |w| w[b]);
            (0..p).map(move |i| if i < l { w } else { 0.0 })
        })
        .collect();
    Some(Tensor::from_data(TensorData::new(scale, [lengths.len(), p]), (&like.device(), like.dtype())))
}

fn scaled(values: Tensor<2>, scale: &Option<Tensor<2>>) -> Tensor<2> {
    match scale {
        Some(s) => values * s.clone(),
        None => values,
    }
}

/// `[B, P]`: `1 - |cos|` (or `1 - cos`) between each normal of `query` and the normal of its
/// neighbour in `reference`.
fn normal_term(query: Tensor<3>, reference: Tensor<3>, idx: Tensor<2, Int>, abs_cosine: bool) -> Tensor<2> {
    let [b, p, _] = query.dims();
    let near = gather_points(reference, idx);
    // Clamp the squared length before the sqrt: a zero normal then has a finite gradient.
    let length = |n: Tensor<3>| n.square().sum_dim(2).clamp_min(COSINE_EPS * COSINE_EPS).sqrt();
    let dot = (query.clone() * near.clone()).sum_dim(2);
    let cos = (dot / (length(query) * length(near))).reshape([b, p]);
    let cos = if abs_cosine { cos.abs() } else { cos };
    cos.neg().add_scalar(1.0)
}
