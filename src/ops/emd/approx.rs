//! Approximate EMD for training: the epsilon-scaling auction with a guaranteed bound.

use super::assignment::{Assignment, check_clouds, scale};
use super::auction::{Auction, AuctionOutcome, Stop};
use super::graph::Graph;
use super::tree::ColumnTree;
use crate::geometry::Vec3;
use crate::{Error, Result};

/// Nearest `x` of each `y` added to the candidates, so that a complete matching on the
/// candidates alone is likely (the early phases use only those).
const REVERSE_NEIGHBOURS: usize = 4;
/// Smallest epsilon, relative to the clouds' extent, reached where the optimum is 0 (or no
/// positive lower bound of it shows up).
const MIN_EPSILON: f64 = 1e-9;
/// Smallest first epsilon, relative to the extent: with many coincident points the mean
/// nearest-neighbour distance says little about the prices to come.
const START_EPSILON: f64 = 0.125;

/// Settings of [`emd_approx`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AuctionOptions {
    /// The accuracy guaranteed: the auction stops once its certified gap is at most
    /// `relative_gap` times a lower bound of the optimum, so
    /// `total_cost <= (1 + relative_gap) * optimum`. Default `0.01`.
    pub relative_gap: f64,
    /// Instead of `relative_gap`: run down to this epsilon (absolute, in distance units)
    /// and stop, whatever the gap. The final phase bids over all points, so
    /// `total_cost <= optimum + n * final_epsilon`. Default `None`.
    pub final_epsilon: Option<f64>,
    /// Candidate columns per point: its nearest points of `y`. Others are reached through a
    /// k-d tree when they compete; more candidates mean longer bids and fewer searches.
    /// Default 24.
    pub neighbours: usize,
    /// Epsilon is divided by this from phase to phase, starting at the larger of the mean
    /// nearest-neighbour distance and an eighth of the clouds' extent. Default 8.
    pub epsilon_factor: f64,
}

impl Default for AuctionOptions {
    fn default() -> Self {
        AuctionOptions { relative_gap: 0.01, final_epsilon: None, neighbours: 24, epsilon_factor: 8.0 }
    }
}

impl AuctionOptions {
    /// Sets [`relative_gap`](Self::relative_gap).
    pub fn with_relative_gap(mut self, relative_gap: f64) -> Self {
        self.relative_gap = relative_gap;
        self
    }

    /// Sets [`final_epsilon`](Self::final_epsilon).
    pub fn with_final_epsilon(mut self, final_epsilon: Option<f64>) -> Self {
        self.final_epsilon = final_epsilon;
        self
    }

    /// Sets [`neighbours`](Self::neighbours).
    pub fn with_neighbours(mut self, neighbours: usize) -> Self {
        self.neighbours = neighbours;
        self
    }

    /// Sets [`epsilon_factor`](Self::epsilon_factor).
    pub fn with_epsilon_factor(mut self, epsilon_factor: f64) -> Self {
        self.epsilon_factor = epsilon_factor;
        self
    }

    fn check(&self) -> Result<()> {
        if !(self.relative_gap.is_finite() && self.relative_gap > 0.0) {
            return Err(Error::InvalidArgument(format!(
                "AuctionOptions::relative_gap must be positive and finite, got {}",
                self.relative_gap
            )));
        }
        if let Some(e) = self.final_epsilon
            && !(e.is_finite() && e > 0.0)
        {
            return Err(Error::InvalidArgument(format!(
                "AuctionOptions::final_epsilon must be positive and finite, got {e}"
            )));
        }
        if self.neighbours == 0 {
            return Err(Error::InvalidArgument("AuctionOptions::neighbours must be at least 1".into()));
        }
        if !(self.epsilon_factor.is_finite() && self.epsilon_factor > 1.0) {
            return Err(Error::InvalidArgument(format!(
                "AuctionOptions::epsilon_factor must be a finite number above 1, got {}",
                self.epsilon_factor
            )));
        }
        Ok(())
    }
}

/// An approximate Earth Mover's assignment between equal-size clouds, by a forward auction
/// with epsilon scaling on nearest-neighbour candidates (bids over all points, through a
/// k-d tree, once epsilon nears the target).
///
/// Guarantees: a phase whose bids cover all points ends in epsilon-complementary slackness,
/// so its matching costs at most `optimum + n epsilon`. The auction stops at the first
/// phase whose certified gap (the smaller of `n epsilon` and the distance to the dual value
/// of its prices) is at most `options.relative_gap` times a lower bound of the optimum (the
/// larger of the nearest-neighbour sum and that dual value): then
/// `total_cost <= (1 + relative_gap) * optimum`. With `options.final_epsilon = Some(e)` it
/// stops after the phase at `e` instead: `total_cost <= optimum + n e`.
/// [`Assignment::gap_bound`] holds the certified gap. If the optimum is 0 the auction runs
/// down to epsilon `1e-9 *` the clouds' extent.
///
/// Errors: empty clouds, unequal sizes, non-finite coordinates, invalid options.
pub fn emd_approx(x: &[Vec3], y: &[Vec3], options: &AuctionOptions) -> Result<Assignment> {
    check_clouds("emd_approx", x, y)?;
    options.check()?;
    let n = x.len();
    if n == 1 || scale(x, y) == 0.0 {
        return Ok(Assignment::from_matching(x, y, (0..n).collect(), 0.0));
    }
    let prepared = Prepared::new(x, y, options.neighbours);
    let (_, outcome) = prepared.auction(x, options);
    let matching = outcome.matching.iter().map(|&k| prepared.tree.order[k as usize] as usize).collect();
    let mut a = Assignment::from_matching(x, y, matching, outcome.gap_bound);
    // Same pairs, summed in another order: keep the bound consistent with this total.
    a.gap_bound += (a.total_cost - outcome.total_cost).abs();
    Ok(a)
}

/// What the auction works on: the column tree and the candidates, columns numbered by tree
/// position. Shared with the exact solver, which starts from the auction's prices.
pub(crate) struct Prepared {
    pub(crate) tree: ColumnTree,
    graph: Graph,
    radius: Vec<f64>,
    nearest_sum: f64,
    extent: f64,
}

impl Prepared {
    pub(crate) fn new(x: &[Vec3], y: &[Vec3], neighbours: usize) -> Self {
        let tree = ColumnTree::new(y);
        let (graph, radius) = Graph::k_nearest(x, &tree, neighbours, REVERSE_NEIGHBOURS);
        let nearest_sum = (0..x.len()).map(|i| graph.row(i).1.iter().copied().fold(f64::INFINITY, f64::min)).sum();
        Prepared { tree, graph, radius, nearest_sum, extent: scale(x, y) }
    }

    /// Runs the auction as `options` say; the auction itself comes back for its prices and
    /// candidates.
    pub(crate) fn auction<'a>(&'a self, x: &'a [Vec3], options: &AuctionOptions) -> (Auction<'a>, AuctionOutcome) {
        let (auction, outcome) = self.auction_within(x, options, usize::MAX);
        (auction, outcome.expect("an auction without a search budget always finishes"))
    }

    /// [`auction`](Self::auction), giving up (`None`) once its searches outside the candidates
    /// have visited more than `search_budget` columns.
    pub(crate) fn auction_within<'a>(
        &'a self,
        x: &'a [Vec3],
        options: &AuctionOptions,
        search_budget: usize,
    ) -> (Auction<'a>, Option<AuctionOutcome>) {
        let n = x.len() as f64;
        let floor = MIN_EPSILON * self.extent;
        let stop = match options.final_epsilon {
            Some(e) => Stop::Epsilon(e.max(floor)),
            None => Stop::Relative { gap: options.relative_gap, lower: self.nearest_sum },
        };
        let start = (self.nearest_sum / n).max(START_EPSILON * self.extent);
        let mut auction = Auction::new(x, &self.tree, &self.graph, &self.radius);
        auction.limit_search(search_budget);
        let outcome = auction.run(start, options.epsilon_factor, floor, stop);
        (auction, outcome)
    }
}

#[cfg(test)]
mod tests {
    use super::super::reference::*;
    use super::*;

    const SLACK: f64 = 1e-9;

    /// The relative guarantee: cost within `relative_gap` of the optimum (from the test's
    /// own Hungarian or brute force), and the certified gap really bounds the excess.
    fn check_relative(x: &[Vec3], y: &[Vec3], optimum: f64, relative_gap: f64) -> Assignment {
        let a = emd_approx(x, y, &AuctionOptions::default().with_relative_gap(relative_gap)).unwrap();
        let slack = SLACK * optimum.max(1.0);
        assert!(is_permutation(&a.matching));
        assert!((a.total_cost - matching_cost(x, y, &a.matching)).abs() <= slack);
        assert!(a.total_cost >= optimum - slack, "below the optimum: {} < {optimum}", a.total_cost);
        assert!(
            a.total_cost - optimum <= a.gap_bound + slack,
            "excess {} over its bound {}",
            a.total_cost - optimum,
            a.gap_bound
        );
        // Where the optimum is (near) 0 the floor epsilon decides instead.
        let floor = x.len() as f64 * MIN_EPSILON * super::scale(x, y);
        let allowed = (relative_gap * optimum).max(floor);
        assert!(a.gap_bound <= allowed + slack, "bound {} over {relative_gap} x {optimum}", a.gap_bound);
        a
    }

    /// The stated epsilon bound: a final phase at `e` costs at most `optimum + n e`.
    fn check_epsilon(x: &[Vec3], y: &[Vec3], optimum: f64, e: f64) {
        let a = emd_approx(x, y, &AuctionOptions::default().with_final_epsilon(Some(e))).unwrap();
        let (n, slack) = (x.len() as f64, SLACK * optimum.max(1.0));
        assert!(is_permutation(&a.matching));
        assert!(a.total_cost >= optimum - slack);
        assert!(a.total_cost - optimum <= n * e + slack, "excess {} over n e = {}", a.total_cost - optimum, n * e);
        assert!(a.total_cost - optimum <= a.gap_bound + slack && a.gap_bound <= n * e + slack);
    }

    #[test]
    fn bounds_against_hungarian() {
        for (k, n) in [50, 90, 160].into_iter().enumerate() {
            let x = random_cloud(n, 40 + k as u64);
            let y = random_cloud(n, 50 + k as u64);
            let (_, optimum) = hungarian(&x, &y);
            for relative_gap in [0.2, 0.01, 1e-4] {
                check_relative(&x, &y, optimum, relative_gap);
            }
            let mean_nn = nearest_sum(&x, &y) / n as f64;
            for e in [mean_nn, 0.05 * mean_nn, 1e-3 * mean_nn] {
                check_epsilon(&x, &y, optimum, e);
            }
        }
    }

    #[test]
    fn bounds_with_ties_and_far_clusters() {
        let x = grid_cloud(120, 3);
        let y = grid_cloud(120, 4);
        let (_, optimum) = hungarian(&x, &y);
        check_relative(&x, &y, optimum, 0.01);
        check_epsilon(&x, &y, optimum, 1e-3);
        let x = random_cloud(100, 61);
        let mut y = random_cloud(100, 62);
        for p in y.iter_mut().take(50) {
            *p = [5.0 + 0.1 * p[0], 0.1 * p[1], 0.1 * p[2]];
        }
        let (_, optimum) = hungarian(&x, &y);
        check_relative(&x, &y, optimum, 0.01);
        check_epsilon(&x, &y, optimum, 1e-3);
        // Every point of x also in y: the nearest-neighbour bound is 0.
        let y = random_cloud(80, 63);
        let x: Vec<Vec3> = (0..80).map(|i| y[i % 9]).collect();
        assert_eq!(nearest_sum(&x, &y), 0.0);
        let (_, optimum) = hungarian(&x, &y);
        check_relative(&x, &y, optimum, 0.01);
        // A permutation of the same points: the optimum is 0.
        let x: Vec<Vec3> = y.iter().rev().copied().collect();
        let a = check_relative(&x, &y, 0.0, 0.01);
        assert!(a.total_cost <= 1e-6, "{}", a.total_cost);
    }

    #[test]
    fn refdata_1024_within_one_percent() {
        let (n, sum_ref) = REF_SUMS[0];
        let x = ref_points(&format!("emd_{n}_x.npy"));
        let y = ref_points(&format!("emd_{n}_y.npy"));
        let a = emd_approx(&x, &y, &AuctionOptions::default()).unwrap();
        assert!(is_permutation(&a.matching));
        assert!(a.total_cost >= sum_ref * (1.0 - 1e-9));
        assert!(a.total_cost <= sum_ref * 1.01, "{} vs {sum_ref}", a.total_cost);
        assert!(a.total_cost - sum_ref <= a.gap_bound + 1e-9);
    }

    #[test]
    fn small_and_degenerate() {
        let x = random_cloud(1, 1);
        let y = random_cloud(1, 2);
        let a = emd_approx(&x, &y, &AuctionOptions::default()).unwrap();
        assert_eq!(a.matching, vec![0]);
        assert!((a.total_cost - dist(&x[0], &y[0])).abs() < 1e-12);
        for n in 2..=7 {
            let x = random_cloud(n, 70 + n as u64);
            let y = random_cloud(n, 80 + n as u64);
            check_relative(&x, &y, brute_force(&x, &y), 0.01);
        }
        let same = vec![[1.0f32, 2.0, 3.0]; 30];
        assert_eq!(emd_approx(&same, &same, &AuctionOptions::default()).unwrap().total_cost, 0.0);
    }

    #[test]
    fn bad_input() {
        let x = random_cloud(5, 1);
        let y = random_cloud(4, 2);
        let o = AuctionOptions::default();
        assert!(emd_approx(&x, &y, &o).unwrap_err().to_string().contains("equal size"));
        assert!(emd_approx(&[], &[], &o).unwrap_err().to_string().contains("empty"));
        let mut z = x.clone();
        z[0][2] = f32::NAN;
        assert!(emd_approx(&x, &z, &o).unwrap_err().to_string().contains("non-finite"));
        for bad in [
            o.with_relative_gap(0.0),
            o.with_relative_gap(f64::NAN),
            o.with_neighbours(0),
            o.with_epsilon_factor(1.0),
            o.with_final_epsilon(Some(0.0)),
            o.with_final_epsilon(Some(f64::INFINITY)),
        ] {
            let e = emd_approx(&x, &x, &bad).unwrap_err();
            assert!(matches!(e, Error::InvalidArgument(_)), "{e}");
        }
    }
}
