//! Exact EMD: the auction's prices and candidates, finished by Jonker-Volgenant (shortest
//! augmenting paths), certified optimal over all pairs; on the full cost matrix
//! (`deformnet_kernels::assignment`) or on a sparse candidate graph.

use deformnet_kernels::assignment::{DENSE_MAX_POINTS, solve_dense};

use super::approx::{AuctionOptions, Prepared};
use super::assignment::{Assignment, check_clouds, scale};
use super::graph::{Graph, cost};
use super::lap::{NONE, SparseLap};
use crate::geometry::Vec3;
use crate::{Error, Result};

/// Candidates per point of `x` for the auction (which learns more as it goes).
const NEIGHBOURS: usize = 24;
/// Augmenting row reduction passes (Jonker-Volgenant use two).
const ROW_REDUCTION_PASSES: usize = 2;
/// Reduced costs down to `-TOL * scale` count as zero: f64 rounding in the potentials.
/// The optimality gap is then at most `n * TOL * scale`.
const TOL: f64 = 1e-10;
/// Certificate rounds before settling for a bound. Random clouds need a handful; the cap
/// only guards against rounding keeping a violation alive.
const MAX_ROUNDS: usize = 64;
/// Up to this many points the dense solver always runs (it is the faster one on every kind
/// of pair measured at 1024).
const DENSE_ALWAYS: usize = 1024;
/// Above [`DENSE_ALWAYS`] and up to [`DENSE_MAX_POINTS`] the sparse solver goes first and
/// gives way to the dense one once its auction's searches outside the candidates have visited
/// this many times `n * n` columns: similar clouds need 0.4-0.8, dissimilar ones 7-12 (the
/// bench pairs), where the dense solver is two to three times faster.
const SPARSE_SEARCH_BUDGET: usize = 1;

/// The exact Earth Mover's assignment between equal-size clouds: the permutation `m`
/// minimising `sum_i |x[i] - y[m[i]]|` (Euclidean distance, not squared; costs in f64).
///
/// Up to 1024 points the solver works on the full cost matrix (12 bytes per pair): an f32
/// auction for the prices, Jonker-Volgenant in f64, each row scan a SIMD pass, and the dual
/// certified over all pairs in one more pass. Up to 2048 it does so where the transport is
/// not local (the sparse solver's searches give it away), else, and above 2048, it uses the
/// sparse solver, in three steps. (1) The epsilon-scaling auction of [`emd_approx`](super::emd_approx) (to
/// within 1%) yields prices and a sparse candidate graph: each point's 24 nearest
/// neighbours, 4 reverse ones, and the columns the auction found to compete, wherever they
/// are (so transport that is not local is covered). (2) Jonker-Volgenant on that graph, from
/// the prices as column potentials: augmenting row reduction, then Dijkstra shortest
/// augmenting paths. (3) The dual is checked over *all* `n * n` pairs (pruned by a k-d
/// tree); pairs that violate it join the graph and their rows are solved again, until none
/// is left. The result is optimal up to [`Assignment::gap_bound`]
/// (`n * 1e-10 *` the clouds' extent). Where costs tie, any optimal permutation may come back.
///
/// Errors: empty clouds, unequal sizes, non-finite coordinates.
pub fn emd_exact(x: &[Vec3], y: &[Vec3]) -> Result<Assignment> {
    check_clouds("emd_exact", x, y)?;
    let n = x.len();
    let extent = scale(x, y);
    if n == 1 || extent == 0.0 {
        return Ok(Assignment::from_matching(x, y, (0..n).collect(), 0.0));
    }
    if n <= DENSE_ALWAYS {
        return Ok(dense(x, y, extent));
    }
    let budget = if n <= DENSE_MAX_POINTS { SPARSE_SEARCH_BUDGET * n * n } else { usize::MAX };
    match sparse(x, y, extent, budget)? {
        Some(a) => Ok(a),
        None => Ok(dense(x, y, extent)),
    }
}

/// The dense solver (`deformnet_kernels::assignment`) on checked clouds; its certificate plus
/// the rounding tolerance the sparse solver allows.
fn dense(x: &[Vec3], y: &[Vec3], extent: f64) -> Assignment {
    let a = solve_dense(x, y);
    let matching = a.matching.into_iter().map(|j| j as usize).collect();
    Assignment::from_matching(x, y, matching, a.gap + x.len() as f64 * TOL * extent)
}

/// The sparse solver on checked clouds of more than one point and positive extent; `None`
/// when its auction's searches went past `search_budget` columns.
fn sparse(x: &[Vec3], y: &[Vec3], extent: f64, search_budget: usize) -> Result<Option<Assignment>> {
    let n = x.len();
    // Columns are numbered by tree position from here on.
    let prepared = Prepared::new(x, y, NEIGHBOURS);
    let tree = &prepared.tree;
    let y_tree: Vec<Vec3> = tree.order.iter().map(|&j| y[j as usize]).collect();
    let (mut g, mut lap) = {
        let (auction, outcome) = prepared.auction_within(x, &AuctionOptions::default(), search_budget);
        if outcome.is_none() {
            return Ok(None);
        }
        let mut lap = SparseLap::new(n);
        // Auction prices p are potentials v = -p: c - u - v = (c + p) - u.
        for (v, p) in lap.v.iter_mut().zip(auction.prices()) {
            *v = -p;
        }
        (auction.candidates(), lap)
    };
    let mut free: Vec<u32> = (0..n as u32).collect();
    for _ in 0..ROW_REDUCTION_PASSES {
        lap.row_reduction(&g, &mut free, 4 * n);
    }
    let tol = TOL * extent;
    let mut gap_bound = n as f64 * tol;
    for round in 0.. {
        for &i in &free {
            augment(&mut lap, &mut g, i as usize, x, &y_tree)?;
        }
        // Tight by construction on the matching, so only the other pairs need checking.
        for i in 0..n {
            let j = lap.row_match[i] as usize;
            lap.u[i] = cost(&x[i], &y_tree[j]) - lap.v[j];
        }
        let violations = tree.violations(x, &lap.u, &lap.v, tol);
        if violations.is_empty() {
            break;
        }
        if round == MAX_ROUNDS {
            // Lowering each row's potential by its worst violation makes the dual feasible
            // over all pairs; the gap grows by what that costs.
            let mut worst = vec![0.0f64; n];
            for &(i, j, c) in &violations {
                let r = c - lap.u[i as usize] - lap.v[j as usize];
                worst[i as usize] = worst[i as usize].max(-r);
            }
            gap_bound += worst.iter().sum::<f64>();
            break;
        }
        free.clear();
        for &(i, _, _) in &violations {
            if lap.row_match[i as usize] != NONE {
                lap.unassign(i as usize);
                free.push(i);
            }
        }
        g.add(violations);
    }
    let matching = lap.row_match.iter().map(|&k| tree.order[k as usize] as usize).collect();
    Ok(Some(Assignment::from_matching(x, y, matching, gap_bound)))
}

/// Shortest augmenting path from the free row `i`. Where the graph holds no path to a free
/// column the row is made complete, which reaches every free column directly.
fn augment(lap: &mut SparseLap, g: &mut Graph, i: usize, x: &[Vec3], y: &[Vec3]) -> Result<()> {
    if lap.augment(g, i).is_ok() {
        return Ok(());
    }
    g.densify_row(i, x, y);
    lap.augment(g, i).map_err(|_| Error::shape("emd_exact", "internal error: a complete row found no free column"))
}

#[cfg(test)]
mod tests {
    use super::super::reference::*;
    use super::*;

    /// `emd_exact`, and where the clouds have more than one point and some extent both
    /// solvers it picks from: the dense one (up to 2048 points) and the sparse one (without a
    /// search budget).
    fn solvers(x: &[Vec3], y: &[Vec3]) -> Vec<(&'static str, Assignment)> {
        let mut out = vec![("emd_exact", emd_exact(x, y).unwrap())];
        let extent = scale(x, y);
        if x.len() > 1 && extent > 0.0 {
            if x.len() <= DENSE_MAX_POINTS {
                out.push(("dense", dense(x, y, extent)));
            }
            out.push(("sparse", sparse(x, y, extent, usize::MAX).unwrap().expect("no search budget")));
        }
        out
    }

    /// The refdata cases (SciPy's linear_sum_assignment): same optimal sum, and the same
    /// assignment except where a tie would allow another optimal one.
    fn check_refdata(n: usize, sum_ref: f64) {
        let x = ref_points(&format!("emd_{n}_x.npy"));
        let y = ref_points(&format!("emd_{n}_y.npy"));
        let reference: Vec<usize> = ref_i64(&format!("emd_{n}_assignment.npy")).iter().map(|&j| j as usize).collect();
        assert!(is_permutation(&reference));
        for (solver, a) in solvers(&x, &y) {
            assert!(is_permutation(&a.matching), "{solver} {n}: not a permutation");
            let sum = a.total_cost;
            assert!((sum - sum_ref).abs() <= 1e-6 * sum_ref, "{solver} {n}: sum {sum} vs reference {sum_ref}");
            assert!((a.mean_cost() - sum_ref / n as f64).abs() <= 1e-6 * sum_ref / n as f64);
            let ours = matching_cost(&x, &y, &a.matching);
            let theirs = matching_cost(&x, &y, &reference);
            assert!((ours - theirs).abs() <= 1e-9 * theirs, "{solver} {n}: {ours} vs {theirs}");
            // Rows may differ from SciPy's only through a tie: both matchings cost the same.
            assert!(a.gap_bound < 1e-6, "{solver} {n}: gap bound {}", a.gap_bound);
        }
    }

    #[test]
    fn refdata_1024() {
        check_refdata(REF_SUMS[0].0, REF_SUMS[0].1);
    }

    #[test]
    fn refdata_2048() {
        check_refdata(REF_SUMS[1].0, REF_SUMS[1].1);
    }

    #[test]
    fn refdata_4096() {
        check_refdata(REF_SUMS[2].0, REF_SUMS[2].1);
    }

    #[test]
    fn brute_force_small() {
        for n in 1..=8 {
            for seed in 0..4 {
                let x = random_cloud(n, 100 + seed);
                let y = random_cloud(n, 200 + seed);
                let best = brute_force(&x, &y);
                for (solver, a) in solvers(&x, &y) {
                    assert!(is_permutation(&a.matching));
                    assert!(
                        (a.total_cost - best).abs() <= 1e-12,
                        "{solver} n={n} seed={seed}: {} vs {best}",
                        a.total_cost
                    );
                }
            }
        }
    }

    #[test]
    fn hungarian_random() {
        for (k, n) in [50, 77, 120, 200].into_iter().enumerate() {
            let x = random_cloud(n, 10 + k as u64);
            let y = random_cloud(n, 20 + k as u64);
            let (_, best) = hungarian(&x, &y);
            for (solver, a) in solvers(&x, &y) {
                assert!(is_permutation(&a.matching));
                assert!((a.total_cost - best).abs() <= 1e-9 * best, "{solver} n={n}: {} vs {best}", a.total_cost);
            }
        }
    }

    #[test]
    fn hungarian_ties_and_duplicates() {
        // Coarse grids: many equal costs and coincident points.
        for (n, seed) in [(60, 1), (150, 2)] {
            let x = grid_cloud(n, seed);
            let y = grid_cloud(n, seed + 10);
            let (_, best) = hungarian(&x, &y);
            for (solver, a) in solvers(&x, &y) {
                assert!(is_permutation(&a.matching));
                let sum = a.total_cost;
                assert!((sum - best).abs() <= 1e-9 * best.max(1.0), "{solver} grid n={n}: {sum} vs {best}");
            }
        }
        // y repeats a few points of x many times.
        let x = random_cloud(100, 5);
        let y: Vec<Vec3> = (0..100).map(|i| x[i % 7]).collect();
        let (_, best) = hungarian(&x, &y);
        for (solver, a) in solvers(&x, &y) {
            assert!((a.total_cost - best).abs() <= 1e-9 * best, "{solver}: {} vs {best}", a.total_cost);
        }
        // Identical clouds cost nothing.
        for (solver, a) in solvers(&x, &x) {
            assert!(a.total_cost.abs() < 1e-12, "{solver}: {}", a.total_cost);
        }
    }

    #[test]
    fn hungarian_far_clusters() {
        // Half of y sits in a small far ball: nearest neighbours are useless for it, so the
        // certificate has to bring in the long edges.
        let x = random_cloud(120, 31);
        let mut y = random_cloud(120, 32);
        for p in y.iter_mut().take(60) {
            *p = [5.0 + 0.1 * p[0], 0.1 * p[1], 0.1 * p[2]];
        }
        let (_, best) = hungarian(&x, &y);
        for (solver, a) in solvers(&x, &y) {
            assert!(is_permutation(&a.matching));
            assert!((a.total_cost - best).abs() <= 1e-9 * best, "{solver}: {} vs {best}", a.total_cost);
        }
    }

    /// `n` points on the sphere of radius 0.5 at the origin (random cloud points pushed out).
    fn sphere_surface(n: usize, seed: u64) -> Vec<Vec3> {
        random_cloud(n, seed)
            .iter()
            .map(|p| {
                let v = p.map(|c| c - 0.5);
                let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-6);
                v.map(|c| 0.5 * c / l)
            })
            .collect()
    }

    #[test]
    fn hungarian_transport_that_is_not_local() {
        // A sphere's surface against a shifted cube's volume, and a plain shift: every
        // optimal pair is long compared with the neighbour spacing.
        let y = random_cloud(150, 41);
        let sphere = sphere_surface(150, 42);
        let shifted: Vec<Vec3> = random_cloud(150, 43).iter().map(|p| [p[0] + 0.7, p[1], p[2]]).collect();
        for x in [sphere, shifted] {
            let (_, best) = hungarian(&x, &y);
            for (solver, a) in solvers(&x, &y) {
                assert!(is_permutation(&a.matching));
                assert!((a.total_cost - best).abs() <= 1e-9 * best, "{solver}: {} vs {best}", a.total_cost);
            }
        }
    }

    /// From 1025 to 2048 points the sparse solver's search budget picks the solver: similar
    /// clouds stay on it, a sphere against a shifted box goes to the dense one, and both
    /// answers are the optimum (the other solver's, without a budget).
    #[test]
    fn search_budget_picks_the_solver() {
        let budget = |n: usize| SPARSE_SEARCH_BUDGET * n * n;
        let (x, y) = (ref_points("emd_2048_x.npy"), ref_points("emd_2048_y.npy"));
        assert!(sparse(&x, &y, scale(&x, &y), budget(2048)).unwrap().is_some(), "uniform clouds stay sparse");
        let n = 1100;
        let sphere = sphere_surface(n, 51);
        let shifted_box: Vec<Vec3> =
            random_cloud(n, 52).iter().map(|p| [0.5 + 0.3 * p[0], 0.3 * p[1], 0.3 * p[2]]).collect();
        let extent = scale(&sphere, &shifted_box);
        assert!(sparse(&sphere, &shifted_box, extent, budget(n)).unwrap().is_none(), "not local: past the budget");
        let a = emd_exact(&sphere, &shifted_box).unwrap();
        let reference = sparse(&sphere, &shifted_box, extent, usize::MAX).unwrap().unwrap();
        assert!(is_permutation(&a.matching));
        assert!((a.total_cost - reference.total_cost).abs() <= 1e-9 * reference.total_cost);
        assert!(a.gap_bound < 1e-6, "gap bound {}", a.gap_bound);
    }

    #[test]
    fn all_points_equal() {
        let x = vec![[0.5f32, 0.5, 0.5]; 40];
        let a = emd_exact(&x, &x).unwrap();
        assert!(is_permutation(&a.matching));
        assert_eq!(a.total_cost, 0.0);
    }

    #[test]
    fn bad_input() {
        let x = random_cloud(5, 1);
        let y = random_cloud(6, 2);
        let e = emd_exact(&x, &y).unwrap_err().to_string();
        assert!(e.contains("equal size") && e.contains('5') && e.contains('6'), "{e}");
        let e = emd_exact(&[], &[]).unwrap_err().to_string();
        assert!(e.contains("empty"), "{e}");
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let mut z = y[..5].to_vec();
            z[3][1] = bad;
            let e = emd_exact(&x, &z).unwrap_err().to_string();
            assert!(e.contains("non-finite") && e.contains('3'), "{e}");
            let e = emd_exact(&z, &x).unwrap_err().to_string();
            assert!(e.contains("non-finite"), "{e}");
        }
    }
}
