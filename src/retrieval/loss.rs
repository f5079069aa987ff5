//! Metric-learning losses over a batch of P shapes x K views.

use burn::prelude::*;
use burn::tensor::activation::relu;
use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// Squared distances below this are clamped before the square root, so identical rows (the
/// diagonal) get a zero gradient instead of an infinite one.
const MIN_SQUARED_DISTANCE: f64 = 1e-12;

/// The loss that pulls views of one shape together and pushes other shapes apart.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum MetricLoss {
    /// Smoothed lifted structured loss (Song et al. 2016, eq. 4) over all pairs of the batch:
    /// for each positive pair (i, j),
    /// `J_ij = log(sum_{k in N(i)} exp(m - D_ik) + sum_{l in N(j)} exp(m - D_jl)) + D_ij`,
    /// and the loss is `1 / (2 |P|) sum_{(i,j) in P} max(0, J_ij)^2`, with `D` the Euclidean
    /// distance and `N(i)` the items of another label than `i`.
    LiftedStructured {
        /// The margin `m`.
        margin: f64,
    },
    /// Batch-hard triplet loss (Hermans et al. 2017): per anchor,
    /// `max(0, max_{p in P(a)} D_ap - min_{n in N(a)} D_an + m)`, averaged over anchors.
    Triplet {
        /// The margin `m`.
        margin: f64,
    },
}

impl Default for MetricLoss {
    /// Lifted structured with the paper's margin 1.
    fn default() -> Self {
        MetricLoss::LiftedStructured { margin: 1.0 }
    }
}

impl MetricLoss {
    /// The loss of a batch of embeddings, `labels[i]` the shape of row `i`. Every label must
    /// occur at least twice and there must be two labels or more.
    ///
    /// # Shapes
    /// - `embeddings`: `[n, d]`
    /// - returns `[1]`
    pub fn forward(&self, embeddings: Tensor<2>, labels: &[usize]) -> Result<Tensor<1>> {
        let [n, _] = embeddings.dims();
        let (pos, neg) = pair_masks(labels, n)?;
        let device = embeddings.device();
        let mask = |m: Vec<f32>| Tensor::<2>::from_data(TensorData::new(m, [n, n]), &device);
        let (pos_count, pos, neg) = (pos.iter().sum::<f32>() as f64, mask(pos), mask(neg));
        let d = pairwise_distances(embeddings);
        Ok(match *self {
            MetricLoss::LiftedStructured { margin } => {
                let s = (neg * d.clone().neg().add_scalar(margin).exp()).sum_dim(1); // [n, 1]
                let j = (s.clone() + s.transpose()).log() + d;
                // pos_count counts ordered pairs, 2 |P|; the sum over them is 2 sum over P.
                (pos * relu(j).powf_scalar(2.0)).sum().div_scalar(2.0 * pos_count)
            }
            MetricLoss::Triplet { margin } => {
                let hardest_pos = (d.clone() * pos).max_dim(1);
                // Non-negatives pushed out of the minimum by a large offset.
                let hardest_neg = (d + neg.neg().add_scalar(1.0).mul_scalar(1e4)).min_dim(1);
                relu((hardest_pos - hardest_neg).add_scalar(margin)).mean()
            }
        })
    }
}

/// Positive (same label, off the diagonal) and negative (other label) masks, row-major `[n, n]`.
fn pair_masks(labels: &[usize], n: usize) -> Result<(Vec<f32>, Vec<f32>)> {
    if labels.len() != n {
        return Err(Error::shape("metric loss", format!("{} labels for {n} embeddings", labels.len())));
    }
    let mut pos = vec![0.0f32; n * n];
    let mut neg = vec![0.0f32; n * n];
    for i in 0..n {
        for j in 0..n {
            if labels[i] != labels[j] {
                neg[i * n + j] = 1.0;
            } else if i != j {
                pos[i * n + j] = 1.0;
            }
        }
    }
    let lonely = (0..n).any(|i| pos[i * n..(i + 1) * n].iter().all(|&p| p == 0.0));
    let one_label = neg.iter().all(|&v| v == 0.0);
    if n == 0 || lonely || one_label {
        return Err(Error::shape(
            "metric loss",
            "every label needs two items or more, and the batch two labels or more".to_string(),
        ));
    }
    Ok((pos, neg))
}

/// Euclidean distances between all rows.
///
/// # Shapes
/// - `x`: `[n, d]`; returns `[n, n]`
pub fn pairwise_distances(x: Tensor<2>) -> Tensor<2> {
    let sq = x.clone().powf_scalar(2.0).sum_dim(1); // [n, 1]
    let gram = x.clone().matmul(x.transpose());
    (sq.clone() + sq.transpose() - gram.mul_scalar(2.0)).clamp_min(MIN_SQUARED_DISTANCE).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The definitions written out pair by pair in f64: the reference for value and gradient.
    fn naive(loss: MetricLoss, x: &[f64], n: usize, d: usize, labels: &[usize]) -> f64 {
        let dist = |i: usize, j: usize| {
            let s: f64 = (0..d).map(|k| (x[i * d + k] - x[j * d + k]).powi(2)).sum();
            s.max(MIN_SQUARED_DISTANCE).sqrt()
        };
        match loss {
            MetricLoss::LiftedStructured { margin } => {
                let neg_sum = |i: usize| -> f64 {
                    (0..n).filter(|&k| labels[k] != labels[i]).map(|k| (margin - dist(i, k)).exp()).sum()
                };
                let mut total = 0.0;
                let mut pairs = 0;
                for i in 0..n {
                    for j in i + 1..n {
                        if labels[i] == labels[j] {
                            let jij = (neg_sum(i) + neg_sum(j)).ln() + dist(i, j);
                            total += jij.max(0.0).powi(2);
                            pairs += 1;
                        }
                    }
                }
                total / (2.0 * pairs as f64)
            }
            MetricLoss::Triplet { margin } => {
                let per_anchor = (0..n).map(|a| {
                    let p = (0..n).filter(|&p| p != a && labels[p] == labels[a]).map(|p| dist(a, p));
                    let q = (0..n).filter(|&q| labels[q] != labels[a]).map(|q| dist(a, q));
                    (p.fold(f64::MIN, f64::max) - q.fold(f64::MAX, f64::min) + margin).max(0.0)
                });
                per_anchor.sum::<f64>() / n as f64
            }
        }
    }

    fn check(loss: MetricLoss) {
        let (n, d) = (6, 3);
        let labels = [0, 0, 1, 1, 2, 2];
        // Fixed, well-separated points (no ties in the triplet maxima and minima).
        let x: Vec<f64> = (0..n * d).map(|i| ((i * 7 % 11) as f64 * 0.37 - 1.6) * (1.0 + 0.05 * i as f64)).collect();
        let device = Device::flex().autodiff();
        let xt = Tensor::<2>::from_data(TensorData::new(x.iter().map(|&v| v as f32).collect(), [n, d]), &device)
            .require_grad();
        let value = loss.forward(xt.clone(), &labels).unwrap();
        let got = value.clone().into_scalar::<f32>() as f64;
        let want = naive(loss, &x, n, d, &labels);
        assert!((got - want).abs() < 1e-4 * want.abs().max(1.0), "{loss:?}: {got} vs naive {want}");
        assert!(want > 0.01, "the case must have a non-zero loss: {want}");

        let grads = value.backward();
        let g = xt.grad(&grads).unwrap().into_data().try_to_vec::<f32>().unwrap();
        let h = 1e-6;
        for i in 0..n * d {
            let (mut plus, mut minus) = (x.clone(), x.clone());
            plus[i] += h;
            minus[i] -= h;
            let fd = (naive(loss, &plus, n, d, &labels) - naive(loss, &minus, n, d, &labels)) / (2.0 * h);
            assert!((g[i] as f64 - fd).abs() < 1e-3 * fd.abs().max(0.1), "{loss:?} d/dx[{i}]: {} vs fd {fd}", g[i]);
        }
    }

    #[test]
    fn lifted_structured_value_and_gradient_match_the_definition() {
        check(MetricLoss::LiftedStructured { margin: 1.0 });
    }

    #[test]
    fn triplet_value_and_gradient_match_the_definition() {
        check(MetricLoss::Triplet { margin: 2.0 });
    }

    #[test]
    fn lonely_labels_are_an_error() {
        let device = Device::flex();
        let x = Tensor::<2>::zeros([3, 2], &device);
        assert!(MetricLoss::default().forward(x.clone(), &[0, 0, 1]).is_err());
        assert!(MetricLoss::default().forward(x, &[0, 0, 0]).is_err());
    }
}
