//! Earth Mover's distance: exact assignment, approximate auction, differentiable loss.
//!
//! EMD here is the optimal bijection between two clouds of equal size under the Euclidean
//! distance (not squared), reported as the mean matched distance:
//! `EMD(X, Y) = min over permutations m of (1/n) sum_i |x_i - y_m(i)|`.
//!
//! - [`emd_exact`]: the optimal matching, for evaluation. Up to 2048 points on the full
//!   cost matrix (`deformnet_kernels::assignment`: an f32 auction for the prices, Jonker-Volgenant in f64, SIMD
//!   row scans); above, the auction's prices and candidates, finished by sparse
//!   Jonker-Volgenant. Either way certified optimal by the dual over all pairs.
//! - [`emd_approx`]: an epsilon-scaling auction, guaranteed within
//!   [`AuctionOptions::relative_gap`] (default 1%) of optimal, for training.
//! - [`emd_loss`]: the differentiable loss for a given matching (burn `gather`, gradients
//!   through the distances); [`emd_distance`] solves the matchings and applies it.
//! - [`EmdCorrespondence`]: a matching computed once on the undeformed template and cached,
//!   as the paper trains with.
//!
//! The solvers work on `&[Vec3]` with costs in f64 and know nothing of burn; the k-d tree
//! over the target cloud (`tree.rs`) serves the neighbour queries, the auction's searches
//! and the certificate.

mod approx;
mod assignment;
mod auction;
mod correspondence;
mod exact;
mod graph;
mod lap;
mod loss;
mod tree;

pub use approx::{AuctionOptions, emd_approx};
pub use assignment::Assignment;
pub use correspondence::EmdCorrespondence;
pub use exact::emd_exact;
pub use loss::{EmdMethod, emd_distance, emd_loss, emd_matching};

#[cfg(test)]
mod reference;
