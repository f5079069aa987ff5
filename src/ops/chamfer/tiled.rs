//! Nearest neighbours on accelerator backends (wgpu and anything not a host CPU backend):
//! brute force with tensor ops, one tile of query rows at a time, so the full N x M distance
//! matrix never exists.

use burn::tensor::{Int, Tensor, TensorData};

use super::ChamferNorm;
use super::input::{CloudPair, padding_mask};

/// Most floats in one `[items, rows, M]` score tile (64 MiB of f32), whatever N and M are.
pub(super) const TILE_BUDGET: usize = 1 << 24;

/// `[B, N]`: for each used point of `x`, the index of the nearest used point of `y` of the
/// same item; 0 on padding. `x`, `y` carry no autodiff graph and have zeroed padding.
pub(super) fn nearest_one(
    x: Tensor<3>,
    y: Tensor<3>,
    pair: &CloudPair,
    norm: ChamferNorm,
    budget: usize,
) -> Tensor<2, Int> {
    let (b, n, m) = (pair.b, pair.n, pair.m);
    let device = x.device();
    // Distances do not change under a shift; centring on the used points of y keeps
    // |y|^2 - 2 x.y from cancelling catastrophically when the clouds sit far from the origin.
    let counts: Vec<f32> = pair.y_len.iter().map(|&l| l as f32).collect();
    let counts = Tensor::<1>::from_data(TensorData::new(counts, [b]), (&device, y.dtype())).reshape([b, 1, 1]);
    let centre = y.clone().sum_dim(1) / counts;
    let x = x - centre.clone();
    let y = y - centre;
    // +inf on padded y columns so argmin never picks them.
    let penalty = pair.y_padded().then(|| {
        Tensor::<2>::zeros([b, m], (&device, x.dtype()))
            .mask_fill(padding_mask(&pair.y_len, m, &device), f32::INFINITY)
            .unsqueeze_dim::<3>(1)
    });
    let per_row = m * if norm == ChamferNorm::L1 { 3 } else { 1 };
    let items = (budget / per_row).clamp(1, b);
    let mut chunks = Vec::new();
    for b0 in (0..b).step_by(items) {
        let bc = items.min(b - b0);
        let rows = (budget / (bc * per_row)).clamp(1, n);
        let xc = x.clone().narrow(0, b0, bc);
        let yc = y.clone().narrow(0, b0, bc);
        let pc = penalty.clone().map(|p| p.narrow(0, b0, bc));
        let mut tiles = Vec::new();
        match norm {
            ChamferNorm::L2Squared => {
                // argmin_j |x - y_j|^2 = argmin_j (|y_j|^2 - 2 x.y_j): |x|^2 is constant per row.
                let mut y_sq = yc.clone().square().sum_dim(2).reshape([bc, 1, m]);
                if let Some(p) = pc {
                    y_sq = y_sq + p;
                }
                let yt = yc.swap_dims(1, 2);
                for r0 in (0..n).step_by(rows) {
                    let xt = xc.clone().narrow(1, r0, rows.min(n - r0));
                    let score = y_sq.clone() - xt.matmul(yt.clone()).mul_scalar(2.0);
                    tiles.push(score.argmin(2));
                }
            }
            ChamferNorm::L1 => {
                let yb = yc.unsqueeze_dim::<4>(1);
                for r0 in (0..n).step_by(rows) {
                    let t = rows.min(n - r0);
                    let xt = xc.clone().narrow(1, r0, t).unsqueeze_dim::<4>(2);
                    let mut score = (xt - yb.clone()).abs().sum_dim(3).reshape([bc, t, m]);
                    if let Some(p) = pc.clone() {
                        score = score + p;
                    }
                    tiles.push(score.argmin(2));
                }
            }
        }
        chunks.push(Tensor::cat(tiles, 1));
    }
    let idx = Tensor::cat(chunks, 0).reshape([b, n]);
    if pair.x_padded() { idx.mask_fill(padding_mask(&pair.x_len, n, &device), 0) } else { idx }
}
