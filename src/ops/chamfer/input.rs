//! Validation of a pair of padded point clouds, shared by every public fn of this module.

use burn::tensor::{Bool, Device, Tensor, TensorData};

use crate::ops::host::read_vec;
use crate::{Error, Result};

/// Largest accepted coordinate magnitude: squared distances of up to 2e18 per axis stay
/// finite in f32, so no value or gradient can overflow to inf or NaN.
pub(super) const MAX_COORD: f32 = 1e18;

/// Shapes and per-item lengths of a validated pair of clouds `x [B, N, 3]`, `y [B, M, 3]`.
#[derive(Debug, Clone)]
pub(super) struct CloudPair {
    pub b: usize,
    pub n: usize,
    pub m: usize,
    pub x_len: Vec<usize>,
    pub y_len: Vec<usize>,
}

impl CloudPair {
    /// Checks shapes, devices and lengths (not the values: see [`check_finite_host`] and
    /// [`check_finite_device`]).
    pub fn new(
        op: &'static str,
        x: &Tensor<3>,
        y: &Tensor<3>,
        x_lengths: Option<&[usize]>,
        y_lengths: Option<&[usize]>,
    ) -> Result<Self> {
        let [b, n, dx] = x.dims();
        let [by, m, dy] = y.dims();
        if dx != 3 || dy != 3 {
            return Err(Error::shape(
                op,
                format!("expected x [B, N, 3] and y [B, M, 3], got x {:?} and y {:?}", x.dims(), y.dims()),
            ));
        }
        if b != by {
            return Err(Error::shape(op, format!("x has batch size {b} but y has {by}; they must match")));
        }
        if b == 0 {
            return Err(Error::shape(op, "empty batch (B = 0)"));
        }
        if n == 0 || m == 0 {
            return Err(Error::shape(
                op,
                format!("empty point cloud: x has N = {n} points, y has M = {m}; both need at least 1"),
            ));
        }
        if x.device() != y.device() {
            return Err(Error::shape(op, format!("x is on {:?} but y is on {:?}", x.device(), y.device())));
        }
        Ok(CloudPair {
            b,
            n,
            m,
            x_len: check_lengths(op, "x_lengths", x_lengths, b, n, "N")?,
            y_len: check_lengths(op, "y_lengths", y_lengths, b, m, "M")?,
        })
    }

    pub fn x_padded(&self) -> bool {
        self.x_len.iter().any(|&l| l < self.n)
    }

    pub fn y_padded(&self) -> bool {
        self.y_len.iter().any(|&l| l < self.m)
    }

    /// The same pair seen from `y` (`y` becomes the query cloud).
    pub fn swapped(&self) -> CloudPair {
        CloudPair { b: self.b, n: self.m, m: self.n, x_len: self.y_len.clone(), y_len: self.x_len.clone() }
    }
}

/// `lengths` (default: all `p`) after checking there is one per item, each in `1..=p`.
fn check_lengths(
    op: &'static str,
    name: &str,
    lengths: Option<&[usize]>,
    b: usize,
    p: usize,
    p_name: &str,
) -> Result<Vec<usize>> {
    let Some(lengths) = lengths else { return Ok(vec![p; b]) };
    if lengths.len() != b {
        return Err(Error::shape(op, format!("{name} has {} entries but the batch has B = {b} items", lengths.len())));
    }
    if let Some((i, &l)) = lengths.iter().enumerate().find(|&(_, &l)| l == 0 || l > p) {
        return Err(Error::shape(
            op,
            format!(
                "{name}[{i}] = {l} is out of range: each length must be in 1..={p} ({p_name}), an empty cloud has no nearest neighbour"
            ),
        ));
    }
    Ok(lengths.to_vec())
}

/// Item weights: one per item, finite and non-negative.
pub(super) fn check_weights(op: &'static str, weights: Option<&[f32]>, b: usize) -> Result<()> {
    let Some(w) = weights else { return Ok(()) };
    if w.len() != b {
        return Err(Error::shape(op, format!("weights has {} entries but the batch has B = {b} items", w.len())));
    }
    if let Some((i, v)) = w.iter().enumerate().find(|(_, v)| !v.is_finite() || **v < 0.0) {
        return Err(Error::shape(op, format!("weights[{i}] = {v}: weights must be finite and non-negative")));
    }
    Ok(())
}

/// `[B, P]`, true on padding (index `>= lengths[b]`).
pub(super) fn padding_mask(lengths: &[usize], p: usize, device: &Device) -> Tensor<2, Bool> {
    let mask: Vec<bool> = lengths.iter().flat_map(|&l| (0..p).map(move |i| i >= l)).collect();
    Tensor::from_data(TensorData::new(mask, [lengths.len(), p]), device)
}

/// `t [B, P, C]` with the padding set to 0, so that whatever the caller left there (even NaN)
/// reaches neither values nor gradients. The identity when nothing is padded.
pub(super) fn zero_padding(t: Tensor<3>, lengths: &[usize]) -> Tensor<3> {
    let [_, p, c] = t.dims();
    if lengths.iter().all(|&l| l == p) {
        return t;
    }
    let mask = padding_mask(lengths, p, &t.device()).unsqueeze_dim::<3>(2).repeat_dim(2, c);
    t.mask_fill(mask, 0.0)
}

/// Every used coordinate of `data` (`[B, P, 3]`, row major) is finite and below [`MAX_COORD`].
pub(super) fn check_finite_host(op: &'static str, name: &str, data: &[f32], p: usize, lengths: &[usize]) -> Result<()> {
    for (b, &l) in lengths.iter().enumerate() {
        let item = &data[b * p * 3..(b * p + l) * 3];
        if let Some(k) = item.iter().position(|v| v.is_nan() || v.abs() > MAX_COORD) {
            let i = k / 3;
            let point = &item[i * 3..i * 3 + 3];
            return Err(Error::shape(
                op,
                format!(
                    "{name}[{b}, {i}] = {point:?}: coordinates must be finite and at most {MAX_COORD:e} in magnitude"
                ),
            ));
        }
    }
    Ok(())
}

/// Like [`check_finite_host`] for a tensor whose padding is already zeroed, reading back one
/// flag (the whole tensor only to name the culprit).
pub(super) fn check_finite_device(op: &'static str, name: &str, t: &Tensor<3>, lengths: &[usize]) -> Result<()> {
    // Read as an integer: bool storage differs between backends (wgpu keeps u32).
    let bad = t.clone().inner().abs().lower_equal_elem(MAX_COORD).bool_not().any().int();
    let bad = read_vec::<i64, 1, _>(op, bad)?;
    if bad.first().is_some_and(|&v| v != 0) {
        let p = t.dims()[1];
        check_finite_host(op, name, &read_vec::<f32, 3, _>(op, t.clone())?, p, lengths)?;
        // The device saw a bad value the host copy did not: still refuse.
        return Err(Error::shape(op, format!("{name} has a non-finite coordinate")));
    }
    Ok(())
}
