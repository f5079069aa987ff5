//! The result of an EMD solve and the input checks shared by the solvers.

use super::graph::cost;
use crate::geometry::{Vec3, check_finite};
use crate::{Error, Result};

/// A bijection between two equal-size clouds and its cost.
#[derive(Debug, Clone, PartialEq)]
pub struct Assignment {
    /// `matching[i]` is the index of the point of `y` matched to `x[i]`; a permutation of `0..n`.
    pub matching: Vec<usize>,
    /// `sum_i |x[i] - y[matching[i]]|` (Euclidean, not squared), summed in f64.
    pub total_cost: f64,
    /// A certified bound: `total_cost - optimum <= gap_bound`. About `n * 1e-10 *` extent for
    /// [`emd_exact`](super::emd_exact); at most `n * epsilon` for [`emd_approx`](super::emd_approx).
    pub gap_bound: f64,
}

impl Assignment {
    /// The EMD as a mean over points: `total_cost / n`.
    pub fn mean_cost(&self) -> f64 {
        self.total_cost / self.matching.len() as f64
    }

    /// Number of matched pairs.
    pub fn len(&self) -> usize {
        self.matching.len()
    }

    /// Always false: solvers reject empty clouds.
    pub fn is_empty(&self) -> bool {
        self.matching.is_empty()
    }

    /// The cost of `matching` between `x` and `y`; the caller guarantees a permutation.
    pub(crate) fn from_matching(x: &[Vec3], y: &[Vec3], matching: Vec<usize>, gap_bound: f64) -> Self {
        let total_cost = x.iter().zip(&matching).map(|(p, &j)| cost(p, &y[j])).sum();
        Assignment { matching, total_cost, gap_bound }
    }
}

/// Both clouds non-empty, of equal size, with finite coordinates.
pub(crate) fn check_clouds(op: &'static str, x: &[Vec3], y: &[Vec3]) -> Result<()> {
    if x.is_empty() || y.is_empty() {
        return Err(Error::shape(op, format!("empty point cloud (x has {} points, y has {})", x.len(), y.len())));
    }
    if x.len() != y.len() {
        return Err(Error::shape(
            op,
            format!("EMD needs clouds of equal size for a bijection, got {} and {} points", x.len(), y.len()),
        ));
    }
    if x.len() >= u32::MAX as usize {
        return Err(Error::shape(op, format!("{} points is more than the solver indexes", x.len())));
    }
    check_finite(x, "x point")?;
    check_finite(y, "y point")
}

/// `matching` is a permutation of `0..n`.
pub(crate) fn check_permutation(op: &'static str, matching: &[usize], n: usize) -> Result<()> {
    if matching.len() != n {
        return Err(Error::shape(op, format!("matching has {} entries, expected one per point ({n})", matching.len())));
    }
    let mut seen = vec![false; n];
    for (i, &j) in matching.iter().enumerate() {
        if j >= n {
            return Err(Error::shape(op, format!("matching[{i}] = {j} is out of range 0..{n}")));
        }
        if std::mem::replace(&mut seen[j], true) {
            return Err(Error::shape(op, format!("matching[{i}] = {j} repeats an index: not a permutation")));
        }
    }
    Ok(())
}

/// The diagonal of the box around both clouds: no cost exceeds it.
pub(crate) fn scale(x: &[Vec3], y: &[Vec3]) -> f64 {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in x.iter().chain(y) {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a] as f64);
            hi[a] = hi[a].max(p[a] as f64);
        }
    }
    (0..3).map(|a| (hi[a] - lo[a]).powi(2)).sum::<f64>().sqrt()
}
