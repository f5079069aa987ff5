//! Test-only references the solvers are checked against: brute force over permutations, a
//! textbook O(n^3) Hungarian algorithm on the dense cost matrix, the refdata files, and
//! random clouds.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::geometry::Vec3;

pub(crate) fn dist(a: &Vec3, b: &Vec3) -> f64 {
    (0..3).map(|k| (a[k] as f64 - b[k] as f64).powi(2)).sum::<f64>().sqrt()
}

pub(crate) fn matching_cost(x: &[Vec3], y: &[Vec3], m: &[usize]) -> f64 {
    x.iter().zip(m).map(|(p, &j)| dist(p, &y[j])).sum()
}

pub(crate) fn is_permutation(m: &[usize]) -> bool {
    let mut seen = vec![false; m.len()];
    m.iter().all(|&j| j < m.len() && !std::mem::replace(&mut seen[j], true))
}

/// `sum_i min_j |x_i - y_j|`, by brute force: a lower bound of the EMD total.
pub(crate) fn nearest_sum(x: &[Vec3], y: &[Vec3]) -> f64 {
    x.iter().map(|p| y.iter().map(|q| dist(p, q)).fold(f64::INFINITY, f64::min)).sum()
}

/// The smallest total cost over all `n!` permutations (Heap's algorithm).
pub(crate) fn brute_force(x: &[Vec3], y: &[Vec3]) -> f64 {
    let n = x.len();
    let mut p: Vec<usize> = (0..n).collect();
    let mut best = matching_cost(x, y, &p);
    let mut c = vec![0; n];
    let mut i = 0;
    while i < n {
        if c[i] < i {
            if i % 2 == 0 {
                p.swap(0, i);
            } else {
                p.swap(c[i], i);
            }
            best = best.min(matching_cost(x, y, &p));
            c[i] += 1;
            i = 0;
        } else {
            c[i] = 0;
            i += 1;
        }
    }
    best
}

/// The Hungarian algorithm with potentials (Kuhn-Munkres, O(n^3)) on the full matrix.
/// Returns the optimal matching row -> column and its cost.
pub(crate) fn hungarian(x: &[Vec3], y: &[Vec3]) -> (Vec<usize>, f64) {
    let n = x.len();
    let c = |i: usize, j: usize| dist(&x[i - 1], &y[j - 1]);
    // 1-based, column 0 is the virtual start.
    let (mut u, mut v) = (vec![0.0f64; n + 1], vec![0.0f64; n + 1]);
    let mut p = vec![0usize; n + 1];
    let mut way = vec![0usize; n + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0;
        let mut minv = vec![f64::INFINITY; n + 1];
        let mut used = vec![false; n + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0;
            for j in 1..=n {
                if !used[j] {
                    let cur = c(i0, j) - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=n {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut m = vec![0; n];
    for j in 1..=n {
        m[p[j] - 1] = j - 1;
    }
    let total = matching_cost(x, y, &m);
    (m, total)
}

/// `n` points uniform in the unit cube.
pub(crate) fn random_cloud(n: usize, seed: u64) -> Vec<Vec3> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| [rng.random::<f32>(), rng.random::<f32>(), rng.random::<f32>()]).collect()
}

/// A cloud with many exact ties: points on a coarse 3x3x3 grid, repeated.
pub(crate) fn grid_cloud(n: usize, seed: u64) -> Vec<Vec3> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| [0, 1, 2].map(|_| rng.random_range(0..3) as f32 * 0.5)).collect()
}

pub(crate) use crate::testing::refdata;

fn read_npy(name: &str) -> npyz::NpyFile<std::io::Cursor<Vec<u8>>> {
    let bytes = std::fs::read(refdata(name)).unwrap_or_else(|e| panic!("refdata {name}: {e}"));
    npyz::NpyFile::new(std::io::Cursor::new(bytes)).unwrap_or_else(|e| panic!("refdata {name}: {e}"))
}

/// An `(N, 3)` float32 refdata array as points.
pub(crate) fn ref_points(name: &str) -> Vec<Vec3> {
    let v: Vec<f32> = read_npy(name).into_vec().unwrap_or_else(|e| panic!("refdata {name}: {e}"));
    crate::geometry::vec3s_from_flat(&v)
}

pub(crate) fn ref_i64(name: &str) -> Vec<i64> {
    read_npy(name).into_vec().unwrap_or_else(|e| panic!("refdata {name}: {e}"))
}

/// The sums of matched costs in refdata/README.md (SciPy linear_sum_assignment, float64).
pub(crate) const REF_SUMS: [(usize, f64); 3] =
    [(1024, 82.57483404605341), (2048, 130.46837541304055), (4096, 203.40465391252582)];
