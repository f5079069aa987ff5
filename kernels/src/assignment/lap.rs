//! Jonker-Volgenant on the dense cost matrix: augmenting row reduction, then Dijkstra shortest
//! augmenting paths, each step one SIMD pass over a row.

#[cfg(target_arch = "x86_64")]
use super::avx2;
use super::scan::min_two;
use super::{CostMatrix, NONE, ROW_REDUCTION_BIDS};

/// Jonker-Volgenant's state on the dense matrix. Dual feasibility holds between the steps:
/// `c[i][j] - u[i] - v[j] >= 0` for every pair, with equality on the matching, where
/// `u[i] = c[i][m(i)] - v[m(i)]` (kept implicit).
pub(super) struct DenseLap {
    pub(super) v: Vec<f64>,
    pub(super) row_match: Vec<u32>,
    col_match: Vec<u32>,
    // Dijkstra scratch: tentative distances, final ones, predecessor rows (as f64, to blend
    // in the same lanes), the columns done.
    key: Vec<f64>,
    dist: Vec<f64>,
    pred: Vec<f64>,
    done: Vec<u32>,
}

impl DenseLap {
    pub(super) fn new(n: usize) -> Self {
        DenseLap {
            v: vec![0.0; n],
            row_match: vec![NONE; n],
            col_match: vec![NONE; n],
            key: vec![0.0; n],
            dist: vec![0.0; n],
            pred: vec![0.0; n],
            done: Vec::with_capacity(n),
        }
    }

    /// One pass of augmenting row reduction (an auction with zero increment) over `free`,
    /// which becomes the rows left free.
    pub(super) fn row_reduction(&mut self, m: &CostMatrix, free: &mut Vec<u32>) {
        let (mut k, mut nfree, mut steps) = (0, 0, 0);
        let (prv, max_steps) = (free.len(), ROW_REDUCTION_BIDS * m.n);
        while k < prv {
            let mut i = free[k] as usize;
            k += 1;
            loop {
                steps += 1;
                let (h1, mut j, h2) = min_two(m.row(i), &self.v);
                let h2 = if h2.is_finite() { h2 } else { h1 };
                if h1 < h2 {
                    self.v[j] -= h2 - h1;
                } else if self.col_match[j] != NONE {
                    // A tie: the other best column, which may be free.
                    j = second_best(m.row(i), &self.v, j);
                }
                let displaced = self.col_match[j];
                if displaced != NONE {
                    self.row_match[displaced as usize] = NONE;
                }
                self.row_match[i] = j as u32;
                self.col_match[j] = i as u32;
                if displaced == NONE {
                    break;
                }
                if h1 < h2 && steps < max_steps {
                    i = displaced as usize;
                    continue;
                }
                free[nfree] = displaced;
                nfree += 1;
                break;
            }
        }
        free.truncate(nfree);
    }

    /// Dijkstra shortest augmenting path from the free row `f` over all columns. `key[j]` is
    /// column `j`'s tentative distance, -inf once it is done (its distance then in `dist`), so
    /// that one SIMD pass per step relaxes the row just reached and finds the next column.
    pub(super) fn augment(&mut self, m: &CostMatrix, f: usize) {
        let (key, pred, dist, done) = (&mut self.key, &mut self.pred, &mut self.dist, &mut self.done);
        done.clear();
        pred.fill(f as f64);
        key.fill(f64::INFINITY);
        // From f: h = c[f][j] - v[j] (the offset u[f] is the same for every column).
        let (mut min, mut j1) = relax(Step { row: m.row(f), v: &self.v, offset: 0.0, i: f as f64 }, key, pred);
        let end = loop {
            dist[j1] = min;
            key[j1] = f64::NEG_INFINITY;
            done.push(j1 as u32);
            let i = self.col_match[j1];
            if i == NONE {
                break j1;
            }
            let row = m.row(i as usize);
            // Reduced costs through i: h = c[i][j] - v[j] - u[i] + min, tight on (i, j1).
            let offset = row[j1] - self.v[j1] - min;
            (min, j1) = relax(Step { row, v: &self.v, offset, i: f64::from(i) }, key, pred);
        };
        // Potentials of the columns done keep the reduced costs non-negative and the new
        // matching tight.
        for &j in done.iter() {
            let j = j as usize;
            self.v[j] += dist[j] - min;
        }
        let mut j = end;
        loop {
            let i = pred[j] as usize;
            self.col_match[j] = i as u32;
            let next = std::mem::replace(&mut self.row_match[i], j as u32);
            if i == f {
                break;
            }
            j = next as usize;
        }
    }
}

/// One Dijkstra step's scan: `h = row[j] - v[j] - offset` for every column `j`, reached
/// through row `i` (an f64, to blend in the same lanes as the keys).
#[derive(Clone, Copy)]
pub(super) struct Step<'a> {
    pub(super) row: &'a [f64],
    pub(super) v: &'a [f64],
    pub(super) offset: f64,
    pub(super) i: f64,
}

/// One Dijkstra step over all columns: where `h` improves `key[j]` it takes it, with
/// predecessor `i`; returns the least key above -inf and its column.
fn relax(step: Step<'_>, key: &mut [f64], pred: &mut [f64]) -> (f64, usize) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { avx2::relax(step, key, pred) };
    }
    relax_scalar(step, key, pred, 0, (f64::INFINITY, 0))
}

/// [`relax`] from column `from` on, continuing the least `(key, column)` found before it.
pub(super) fn relax_scalar(
    step: Step<'_>,
    key: &mut [f64],
    pred: &mut [f64],
    from: usize,
    mut best: (f64, usize),
) -> (f64, usize) {
    let Step { row, v, offset, i } = step;
    for j in from..row.len() {
        let h = row[j] - v[j] - offset;
        if h < key[j] {
            key[j] = h;
            pred[j] = i;
        }
        if key[j] > f64::NEG_INFINITY && key[j] < best.0 {
            best = (key[j], j);
        }
    }
    best
}

/// The column other than `j1` of least `row[j] - v[j]`.
pub(super) fn second_best(row: &[f64], v: &[f64], j1: usize) -> usize {
    let mut best = (f64::INFINITY, j1);
    for (j, (&c, &vj)) in row.iter().zip(v).enumerate() {
        let h = c - vj;
        if j != j1 && h < best.0 {
            best = (h, j);
        }
    }
    best.1
}
