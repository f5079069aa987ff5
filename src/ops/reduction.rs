//! How per-point and per-item values are reduced, shared by the point-set losses.

/// Reduction over the points of one item.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PointReduction {
    #[default]
    Mean,
    Sum,
    /// The largest per-point distance (Hausdorff for Chamfer).
    Max,
    /// Keep per-point values.
    None,
}

/// Reduction over the items of a batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BatchReduction {
    #[default]
    Mean,
    Sum,
    /// Keep per-item values.
    None,
}
