//! Chamfer on the host CPU backends with the gradient in closed form.
//!
//! With a mean or sum over the points, the distance is a sum of per-point terms whose
//! gradients are known: `d|x_i - y_j|^2 / dx_i = 2 (x_i - y_j)` (the L1 norm: the sign), and
//! the negative for `y_j`. After the KD-tree search the value and both gradients are
//! computed here, in f64, and the output is built as
//! `value + sum((x - const(x)) * g_x) + sum((y - const(y)) * g_y)`: exactly `value`, with
//! exactly `g_x` and `g_y` as gradients, in a few tensor ops instead of two gathers, the
//! reductions and all their backward passes (the time of DeformNet's training loss).
//! The other options (max and per-point values, normals) take the general path.
//! Second derivatives through this output are zero (pytorch3d's Chamfer has none either).

use burn::tensor::{Tensor, TensorData};
use rayon::prelude::*;

use super::input::{CloudPair, zero_padding};
use super::nearest::{index_tensor, search_host};
use super::{ChamferNorm, ChamferOptions, ChamferOutput, ChamferValue};
use crate::Result;
use crate::ops::host::read_vec;
use crate::ops::{BatchReduction, PointReduction};

/// Whether [`chamfer`] can compute these options.
pub(super) fn applies(options: &ChamferOptions) -> bool {
    matches!(options.point_reduction, PointReduction::Mean | PointReduction::Sum) && options.normals.is_none()
}

/// The Chamfer distance of validated clouds on a host CPU backend, for options where
/// [`applies`] holds.
pub(super) fn chamfer(
    op: &'static str,
    x: Tensor<3>,
    y: Tensor<3>,
    pair: &CloudPair,
    options: &ChamferOptions,
) -> Result<ChamferOutput> {
    let (device, dtype) = (x.device(), x.dtype());
    let x = zero_padding(x, &pair.x_len);
    let y = zero_padding(y, &pair.y_len);
    // f64 for the sums and gradients (f64 inputs keep their precision), f32 for the trees.
    let xs = read_vec::<f64, 3, _>(op, x.clone())?;
    let ys = read_vec::<f64, 3, _>(op, y.clone())?;
    let (xf, yf): (Vec<f32>, Vec<f32>) =
        (xs.iter().map(|&v| v as f32).collect(), ys.iter().map(|&v| v as f32).collect());
    let (idx_xy, idx_yx) = search_host(op, &xf, &yf, pair, options.norm, !options.single_directional)?;

    let terms = Terms::compute(&xs, &ys, &idx_xy, idx_yx.as_deref(), pair, options);
    let (values, scale) = terms.reduce(pair.b, options);
    let value = Tensor::<1>::from_data(TensorData::new(values, [pair.b_out(options)]), (&device, dtype));
    let distance = if device.is_autodiff() {
        // `t - const(t)` is exactly 0, so only the gradient of each product is added.
        let grad = |g: Vec<f64>, p: usize| {
            let g: Vec<f64> = g.into_iter().map(|v| v * scale).collect();
            Tensor::<3>::from_data(TensorData::new(g, [pair.b, p, 3]), (&device, dtype))
        };
        // An untracked copy: `detach` would keep `require_grad` and make a second leaf.
        let constant = |t: &Tensor<3>| Tensor::<3>::from_inner(t.clone().inner());
        let link_x = (x.clone() - constant(&x)) * grad(terms.grad_x, pair.n);
        let link_y = (y.clone() - constant(&y)) * grad(terms.grad_y, pair.m);
        let total = |t: Tensor<3>| match options.batch_reduction {
            BatchReduction::None => t.sum_dim(2).sum_dim(1).reshape([pair.b]),
            BatchReduction::Mean | BatchReduction::Sum => t.sum(),
        };
        value + total(link_x) + total(link_y)
    } else {
        value
    };
    Ok(ChamferOutput {
        distance: ChamferValue::Reduced(distance),
        normals: None,
        idx_xy: index_tensor(idx_xy, pair.b, &device),
        idx_yx: idx_yx.map(|v| index_tensor(v, pair.b, &device)),
    })
}

impl CloudPair {
    /// Items in the output of a reduced Chamfer value.
    fn b_out(&self, options: &ChamferOptions) -> usize {
        if options.batch_reduction == BatchReduction::None { self.b } else { 1 }
    }
}

/// Per-item values (point reduction and item weights applied) and their gradients.
struct Terms {
    per_item: Vec<f64>,
    /// `[B, N, 3]` and `[B, M, 3]`, zero on padding.
    grad_x: Vec<f64>,
    grad_y: Vec<f64>,
}

impl Terms {
    fn compute(
        xs: &[f64],
        ys: &[f64],
        idx_xy: &[i64],
        idx_yx: Option<&[i64]>,
        pair: &CloudPair,
        options: &ChamferOptions,
    ) -> Self {
        let (n, m) = (pair.n, pair.m);
        let mut grad_x = vec![0.0; pair.b * n * 3];
        let mut grad_y = vec![0.0; pair.b * m * 3];
        let mut per_item = vec![0.0; pair.b];
        let point_scale = |len: usize, b: usize| {
            let w = options.weights.as_ref().map_or(1.0, |w| f64::from(w[b]));
            match options.point_reduction {
                PointReduction::Mean => w / len as f64,
                _ => w,
            }
        };
        grad_x
            .par_chunks_mut(n * 3)
            .zip(grad_y.par_chunks_mut(m * 3))
            .zip(per_item.par_iter_mut())
            .enumerate()
            .for_each(|(b, ((gx, gy), value))| {
                let xb = &xs[b * n * 3..(b + 1) * n * 3];
                let yb = &ys[b * m * 3..(b + 1) * m * 3];
                let (lx, ly) = (pair.x_len[b], pair.y_len[b]);
                let sx = point_scale(lx, b);
                *value = sx * one_direction(xb, yb, &idx_xy[b * n..b * n + lx], sx, options.norm, gx, gy);
                if let Some(idx_yx) = idx_yx {
                    let sy = point_scale(ly, b);
                    *value += sy * one_direction(yb, xb, &idx_yx[b * m..b * m + ly], sy, options.norm, gy, gx);
                }
            });
        Terms { per_item, grad_x, grad_y }
    }

    /// The output values and the factor the batch reduction puts on every gradient.
    fn reduce(&self, b: usize, options: &ChamferOptions) -> (Vec<f64>, f64) {
        match options.batch_reduction {
            BatchReduction::None => (self.per_item.clone(), 1.0),
            BatchReduction::Sum => (vec![self.per_item.iter().sum()], 1.0),
            BatchReduction::Mean => {
                let div = BatchReduction::mean_divisor(b, options.weights.as_deref());
                (vec![self.per_item.iter().sum::<f64>() / div], 1.0 / div)
            }
        }
    }
}

/// `sum_i d(q_i, r_idx[i])` over the used query points; adds `scale` times the gradient of
/// each term to `grad_q` and `grad_r`.
fn one_direction(
    q: &[f64],
    r: &[f64],
    idx: &[i64],
    scale: f64,
    norm: ChamferNorm,
    grad_q: &mut [f64],
    grad_r: &mut [f64],
) -> f64 {
    let mut sum = 0.0;
    for (i, &j) in idx.iter().enumerate() {
        let j = j as usize;
        for a in 0..3 {
            let diff = q[i * 3 + a] - r[j * 3 + a];
            let (d, g) = match norm {
                ChamferNorm::L2Squared => (diff * diff, 2.0 * diff),
                // The subgradient 0 at 0, as torch's abs.
                ChamferNorm::L1 => (
                    diff.abs(),
                    if diff > 0.0 {
                        1.0
                    } else if diff < 0.0 {
                        -1.0
                    } else {
                        0.0
                    },
                ),
            };
            sum += d;
            grad_q[i * 3 + a] += scale * g;
            grad_r[j * 3 + a] -= scale * g;
        }
    }
    sum
}
