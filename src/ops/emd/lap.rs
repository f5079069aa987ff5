//! Sparse linear assignment (minimum cost) on a [`Graph`]: Jonker-Volgenant's augmenting
//! row reduction and Dijkstra shortest augmenting paths, over the candidate edges only.
//! The column potentials start from the auction's prices (see `exact.rs`).
//!
//! Invariant between the steps (dual feasibility on the graph): for every edge,
//! the reduced cost `c[i][j] - u[i] - v[j] >= 0`, with equality on matched edges.
//! Free rows carry no constraint: their `u` is set when an augmentation starts there.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::graph::Graph;

pub(crate) const NONE: u32 = u32::MAX;

pub(crate) struct SparseLap {
    pub(crate) u: Vec<f64>,
    pub(crate) v: Vec<f64>,
    pub(crate) row_match: Vec<u32>,
    pub(crate) col_match: Vec<u32>,
    // Dijkstra scratch, valid where the stamp matches.
    dist: Vec<f64>,
    pred: Vec<u32>,
    seen: Vec<u32>,
    done: Vec<u32>,
    stamp: u32,
    heap: BinaryHeap<Reverse<(u64, u32)>>,
    scanned: Vec<u32>,
}

/// Augmentation from this row found no free column through the graph.
pub(crate) struct Stuck;

impl SparseLap {
    pub(crate) fn new(n: usize) -> Self {
        SparseLap {
            u: vec![0.0; n],
            v: vec![0.0; n],
            row_match: vec![NONE; n],
            col_match: vec![NONE; n],
            dist: vec![0.0; n],
            pred: vec![NONE; n],
            seen: vec![0; n],
            done: vec![0; n],
            stamp: 0,
            heap: BinaryHeap::new(),
            scanned: Vec::new(),
        }
    }

    /// One pass of augmenting row reduction (an auction with zero increment) over `free`;
    /// `free` becomes the rows still free. Stops pushing a displaced row after `max_steps`.
    pub(crate) fn row_reduction(&mut self, g: &Graph, free: &mut Vec<u32>, max_steps: usize) {
        let prv = free.len();
        let (mut k, mut nfree, mut steps) = (0, 0, 0);
        while k < prv {
            let i = free[k] as usize;
            k += 1;
            let (cols, costs) = g.row(i);
            if cols.len() < 2 {
                free[nfree] = i as u32;
                nfree += 1;
                continue;
            }
            let (mut u1, mut u2, mut j1, mut j2) = (f64::INFINITY, f64::INFINITY, NONE, NONE);
            for (&j, &c) in cols.iter().zip(costs) {
                let h = c - self.v[j as usize];
                if h < u2 {
                    if h >= u1 {
                        u2 = h;
                        j2 = j;
                    } else {
                        u2 = u1;
                        j2 = j1;
                        u1 = h;
                        j1 = j;
                    }
                }
            }
            let mut i0 = self.col_match[j1 as usize];
            let strict = u1 < u2;
            if strict {
                self.v[j1 as usize] -= u2 - u1;
            } else if i0 != NONE {
                j1 = j2;
                i0 = self.col_match[j2 as usize];
            }
            self.row_match[i] = j1;
            self.col_match[j1 as usize] = i as u32;
            self.u[i] = u2;
            steps += 1;
            if i0 != NONE {
                self.row_match[i0 as usize] = NONE;
                if strict && steps < max_steps {
                    k -= 1;
                    free[k] = i0;
                } else {
                    free[nfree] = i0;
                    nfree += 1;
                }
            }
        }
        free.truncate(nfree);
    }

    /// Dijkstra from the free row `s` over reduced costs to the nearest free column, then
    /// the potential update and the flip of the path. Touches only the scanned part.
    pub(crate) fn augment(&mut self, g: &Graph, s: usize) -> Result<(), Stuck> {
        if self.stamp == u32::MAX {
            self.seen.fill(0);
            self.done.fill(0);
            self.stamp = 0;
        }
        self.stamp += 1;
        let st = self.stamp;
        self.heap.clear();
        self.scanned.clear();
        let (cols, costs) = g.row(s);
        let mut us = f64::INFINITY;
        for (&j, &c) in cols.iter().zip(costs) {
            us = us.min(c - self.v[j as usize]);
        }
        if !us.is_finite() {
            return Err(Stuck);
        }
        self.u[s] = us;
        // Free columns never enter the heap: only the nearest one found so far matters, and
        // nothing at or beyond its distance needs to be queued.
        let mut best = (f64::INFINITY, NONE);
        for (&j, &c) in cols.iter().zip(costs) {
            let d = (c - self.v[j as usize] - us).max(0.0);
            self.relax(j as usize, d, s as u32, st, &mut best);
        }
        let (sink, dsink) = loop {
            let next = self.heap.pop();
            let (d, j) = match next {
                Some(Reverse((bits, j))) if f64::from_bits(bits) < best.0 => (f64::from_bits(bits), j as usize),
                _ if best.1 != NONE => {
                    let j = best.1 as usize;
                    self.scanned.push(j as u32);
                    break (j, best.0);
                }
                _ => return Err(Stuck),
            };
            if self.done[j] == st {
                continue;
            }
            self.done[j] = st;
            self.scanned.push(j as u32);
            let i = self.col_match[j];
            let ui = self.u[i as usize];
            let (cols, costs) = g.row(i as usize);
            for (&k, &c) in cols.iter().zip(costs) {
                let k = k as usize;
                if self.done[k] != st {
                    let nd = d + (c - ui - self.v[k]).max(0.0);
                    self.relax(k, nd, i, st, &mut best);
                }
            }
        };
        for &j in &self.scanned {
            let j = j as usize;
            let delta = dsink - self.dist[j];
            self.v[j] -= delta;
            let i = self.col_match[j];
            if i != NONE {
                self.u[i as usize] += delta;
            }
        }
        self.u[s] += dsink;
        let mut j = sink;
        loop {
            let i = self.pred[j];
            self.col_match[j] = i;
            let next = self.row_match[i as usize];
            self.row_match[i as usize] = j as u32;
            if i as usize == s {
                break;
            }
            j = next as usize;
        }
        Ok(())
    }

    #[inline]
    fn relax(&mut self, j: usize, d: f64, from: u32, st: u32, best: &mut (f64, u32)) {
        if d < best.0 && (self.seen[j] != st || d < self.dist[j]) {
            self.seen[j] = st;
            self.dist[j] = d;
            self.pred[j] = from;
            if self.col_match[j] == NONE {
                *best = (d, j as u32);
            } else {
                self.heap.push(Reverse((d.to_bits(), j as u32)));
            }
        }
    }

    /// Frees row `i` (and its column).
    pub(crate) fn unassign(&mut self, i: usize) {
        let j = self.row_match[i];
        if j != NONE {
            self.col_match[j as usize] = NONE;
            self.row_match[i] = NONE;
        }
    }
}
