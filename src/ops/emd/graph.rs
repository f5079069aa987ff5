//! The sparse candidate graph the assignment solvers work on: for each point of `x`
//! (a row), a short list of points of `y` (columns) with their costs, from k-nearest
//! neighbour queries on the column tree.

use rayon::prelude::*;

use super::tree::ColumnTree;
use crate::geometry::Vec3;

/// Euclidean distance (not squared) in f64, the EMD cost of one pair: the dense solver's own
/// (`deformnet_kernels::assignment::cost`), so that both solvers price a pair alike.
pub(crate) use deformnet_kernels::assignment::cost;

/// Squared distance in f64. Every cost in the solvers is the square root of this, computed
/// in this order, so that bounds and costs agree to the last bit.
#[inline]
pub(crate) fn dist2(p: &[f64; 3], q: &[f64; 3]) -> f64 {
    let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
    dx * dx + dy * dy + dz * dz
}

/// Row-major (CSR) candidate edges; each row's columns are distinct and sorted.
#[derive(Debug, Clone)]
pub(crate) struct Graph {
    start: Vec<usize>,
    cols: Vec<u32>,
    costs: Vec<f64>,
}

impl Graph {
    /// For every `x[i]` its `k` nearest columns of `ty` (the tree over `y`; columns are
    /// numbered by tree position), plus for every column its `k_reverse` nearest `x` (so
    /// that no column is left without an edge). Also returns, per row, a lower bound of the
    /// cost to every column outside its `k` nearest: the k-th distance (infinite when `k`
    /// covers all).
    pub(crate) fn k_nearest(x: &[Vec3], ty: &ColumnTree, k: usize, k_reverse: usize) -> (Graph, Vec<f64>) {
        let (n, m) = (x.len(), ty.pos.len());
        let k = k.clamp(1, m);
        let k_reverse = k_reverse.min(n);
        let forward: Vec<(Vec<u32>, f64)> = x
            .par_iter()
            .map_init(Vec::new, |near, p| {
                ty.nearest_n(&p.map(|c| c as f64), k, near);
                let radius = if k < m { near[k - 1].0.sqrt() } else { f64::INFINITY };
                (near.iter().map(|&(_, pos)| pos).collect(), radius)
            })
            .collect();
        let (mut rows, radius): (Vec<Vec<u32>>, Vec<f64>) = forward.into_iter().unzip();
        if k_reverse > 0 {
            let tx = ColumnTree::new(x);
            let reverse: Vec<Vec<u32>> = ty
                .pos
                .par_iter()
                .map_init(Vec::new, |near, q| {
                    tx.nearest_n(q, k_reverse, near);
                    near.iter().map(|&(_, pos)| tx.order[pos as usize]).collect()
                })
                .collect();
            for (j, near) in reverse.iter().enumerate() {
                for &i in near {
                    rows[i as usize].push(j as u32);
                }
            }
        }
        let mut start = Vec::with_capacity(n + 1);
        start.push(0);
        let mut cols = Vec::with_capacity(n * (k + k_reverse));
        for row in rows.iter_mut() {
            row.sort_unstable();
            row.dedup();
            cols.extend_from_slice(row);
            start.push(cols.len());
        }
        let costs = (0..n)
            .into_par_iter()
            .flat_map_iter(|i| cols[start[i]..start[i + 1]].iter().map(move |&j| (i, j)))
            .map(|(i, j)| dist2(&x[i].map(|c| c as f64), &ty.pos[j as usize]).sqrt())
            .collect();
        (Graph { start, cols, costs }, radius)
    }

    /// From CSR arrays; each row's columns distinct and sorted.
    pub(crate) fn from_parts(start: Vec<usize>, cols: Vec<u32>, costs: Vec<f64>) -> Graph {
        Graph { start, cols, costs }
    }

    pub(crate) fn rows(&self) -> usize {
        self.start.len() - 1
    }

    #[inline]
    pub(crate) fn row(&self, i: usize) -> (&[u32], &[f64]) {
        let r = self.start[i]..self.start[i + 1];
        (&self.cols[r.clone()], &self.costs[r])
    }

    /// Adds edges `(row, col, cost)`; those already present are skipped.
    pub(crate) fn add(&mut self, mut extra: Vec<(u32, u32, f64)>) {
        extra.sort_unstable_by_key(|e| (e.0, e.1));
        extra.dedup_by_key(|e| (e.0, e.1));
        let n = self.rows();
        let mut start = Vec::with_capacity(n + 1);
        start.push(0);
        let mut cols = Vec::with_capacity(self.cols.len() + extra.len());
        let mut costs = Vec::with_capacity(self.cols.len() + extra.len());
        let mut e = 0;
        for i in 0..n {
            // Both lists are sorted by column: merge them.
            let (rc, rk) = self.row(i);
            let mut a = 0;
            while e < extra.len() && extra[e].0 as usize == i {
                let (_, j, c) = extra[e];
                while a < rc.len() && rc[a] < j {
                    cols.push(rc[a]);
                    costs.push(rk[a]);
                    a += 1;
                }
                if a == rc.len() || rc[a] != j {
                    cols.push(j);
                    costs.push(c);
                }
                e += 1;
            }
            cols.extend_from_slice(&rc[a..]);
            costs.extend_from_slice(&rk[a..]);
            start.push(cols.len());
        }
        self.start = start;
        self.cols = cols;
        self.costs = costs;
    }

    /// Makes row `i` complete: an edge to every column.
    pub(crate) fn densify_row(&mut self, i: usize, x: &[Vec3], y: &[Vec3]) {
        let extra = (0..y.len()).map(|j| (i as u32, j as u32, cost(&x[i], &y[j]))).collect();
        self.add(extra);
    }
}
