//! What [`chamfer_distance`](super::chamfer_distance) returns.

use burn::tensor::{Int, Tensor};

use crate::{Error, Result};

/// A Chamfer term (the distance or the normal term) after the requested reductions.
// Tensors are handles of equal size; boxing the larger variant would only add an indirection.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum ChamferValue {
    /// Point reduction mean, sum or max. Shape `[1]` after batch reduction mean or sum,
    /// `[B]` (one value per item) after batch reduction none.
    Reduced(Tensor<1>),
    /// Point reduction none: the value of each point of `x` (`[B, N]`) and, unless
    /// single-directional, of each point of `y` (`[B, M]`). Weighted; 0 on padding.
    PerPoint {
        /// `[B, N]`: the value of each point of `x`.
        x: Tensor<2>,
        /// `[B, M]`: the value of each point of `y`; `None` when single-directional.
        y: Option<Tensor<2>>,
    },
}

impl ChamferValue {
    /// The reduced value; an error for per-point values.
    pub fn reduced(self) -> Result<Tensor<1>> {
        match self {
            ChamferValue::Reduced(t) => Ok(t),
            ChamferValue::PerPoint { .. } => {
                Err(Error::InvalidArgument("chamfer value is per point (point reduction none); use per_point()".into()))
            }
        }
    }

    /// The per-point values `(x [B, N], y [B, M])`; an error for reduced values.
    pub fn per_point(self) -> Result<(Tensor<2>, Option<Tensor<2>>)> {
        match self {
            ChamferValue::PerPoint { x, y } => Ok((x, y)),
            ChamferValue::Reduced(_) => Err(Error::InvalidArgument(
                "chamfer value is reduced; per-point values need point reduction none".into(),
            )),
        }
    }
}

/// Result of [`chamfer_distance`](super::chamfer_distance).
#[derive(Debug, Clone)]
pub struct ChamferOutput {
    /// The Chamfer distance; differentiable with respect to both clouds.
    pub distance: ChamferValue,
    /// The normal-consistency term (`1 - |cos|` or `1 - cos`), when normals were given.
    pub normals: Option<ChamferValue>,
    /// `[B, N]`: index into `y[b]` of the nearest neighbour of `x[b, i]`; 0 on padding.
    pub idx_xy: Tensor<2, Int>,
    /// `[B, M]`: index into `x[b]` of the nearest neighbour of `y[b, j]`; 0 on padding.
    /// `None` when single-directional.
    pub idx_yx: Option<Tensor<2, Int>>,
}
