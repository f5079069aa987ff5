//! Forward auction with epsilon scaling (Bertsekas), on nearest-neighbour candidates.
//!
//! Each free row bids for the column of best value `-c[i][j] - p[j]`, raising its price by
//! the margin over the second best plus `epsilon`. When a phase ends every row holds a
//! column within `epsilon` of its best over all columns (epsilon-complementary slackness),
//! which bounds the total cost: summing it over the rows gives
//! `cost <= sum_i min_j (c[i][j] + p[j]) - sum_j p[j] + n epsilon <= optimum + n epsilon`
//! (the middle term is the dual value of the prices, a lower bound of the optimum).
//!
//! A bid scans the row's candidate columns. Every other column lies at least `r[i]` away
//! (the k-th neighbour distance) and the columns sit in a k-d tree whose nodes keep their
//! lowest price, so the best outside value is found by branch and bound; since prices only
//! rise, the value found stays an upper bound and most bids need no search. Outside columns
//! that compete join the row's candidates. Phases above the target epsilon only shape the
//! prices and bid on candidates alone; the final phase bids over all columns.
//! Columns are numbered by tree position throughout.

use super::graph::{Graph, cost};
use super::lap::NONE;
use super::tree::{ColumnTree, LEAF, NO_CHILD, box_dist2};
use crate::geometry::Vec3;

/// Tree nodes a search may open before it scans all columns instead: where the transport is
/// not local the prices vary along with the distances, the tree's bounds prune little and
/// a plain scan is cheaper.
const SEARCH_NODES: usize = 96;
/// Outside columns learned per search.
const LEARN: usize = 4;
/// Room per row for learned columns.
const EXTRA: usize = 16;
/// A candidates-only phase may have no complete matching (a price war): after this many
/// bids per row it is redone over all columns.
const WAR_BIDS: usize = 20;

/// When the auction stops.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Stop {
    /// Once the certified gap is at most `gap` times a lower bound of the optimum (the best
    /// of `lower` and the dual values of the prices).
    Relative { gap: f64, lower: f64 },
    /// After the phase at this epsilon (bidding over all columns): gap at most `n epsilon`.
    Epsilon(f64),
}

pub(crate) struct AuctionOutcome {
    /// Column (tree position) of each row.
    pub(crate) matching: Vec<u32>,
    pub(crate) total_cost: f64,
    /// Certified bound of `total_cost - optimum`: the smaller of `n epsilon` and the gap to
    /// the dual value of the final prices.
    pub(crate) gap_bound: f64,
}

/// Candidate columns per row, sorted, in fixed-capacity slots so that a row can learn the
/// outside columns that turned out to compete.
struct Candidates {
    stride: usize,
    len: Vec<u32>,
    cols: Vec<u32>,
    costs: Vec<f64>,
}

impl Candidates {
    fn new(g: &Graph, extra: usize) -> Self {
        let n = g.rows();
        let widest = (0..n).map(|i| g.row(i).0.len()).max().unwrap_or(0);
        let stride = widest + extra;
        let mut c = Candidates { stride, len: vec![0; n], cols: vec![0; n * stride], costs: vec![0.0; n * stride] };
        for i in 0..n {
            let (cols, costs) = g.row(i);
            c.cols[i * stride..i * stride + cols.len()].copy_from_slice(cols);
            c.costs[i * stride..i * stride + cols.len()].copy_from_slice(costs);
            c.len[i] = cols.len() as u32;
        }
        c
    }

    #[inline]
    fn row(&self, i: usize) -> (&[u32], &[f64]) {
        let r = i * self.stride..i * self.stride + self.len[i] as usize;
        (&self.cols[r.clone()], &self.costs[r])
    }

    /// Removes the candidate at position `at` of row `i`; returns its cost.
    fn remove(&mut self, i: usize, at: usize) -> f64 {
        let (base, len) = (i * self.stride, self.len[i] as usize);
        let c = self.costs[base + at];
        self.cols.copy_within(base + at + 1..base + len, base + at);
        self.costs.copy_within(base + at + 1..base + len, base + at);
        self.len[i] -= 1;
        c
    }

    /// Inserts column `j` (not present) keeping the row sorted; false when the row is full.
    fn insert(&mut self, i: usize, j: u32, c: f64) -> bool {
        let len = self.len[i] as usize;
        if len == self.stride {
            return false;
        }
        let base = i * self.stride;
        let at = self.cols[base..base + len].partition_point(|&k| k < j);
        self.cols.copy_within(base + at..base + len, base + at + 1);
        self.costs.copy_within(base + at..base + len, base + at + 1);
        self.cols[base + at] = j;
        self.costs[base + at] = c;
        self.len[i] += 1;
        true
    }
}

pub(crate) struct Auction<'a> {
    x: &'a [Vec3],
    tree: &'a ColumnTree,
    g: Candidates,
    /// Per row, a lower bound of the cost of every non-candidate column.
    radius: Vec<f64>,
    prices: Vec<f64>,
    min_price: Vec<f64>,
    row_match: Vec<u32>,
    col_match: Vec<u32>,
    stack: Vec<(u32, f64)>,
    /// Per row, an upper bound of the value of every non-candidate column.
    outside: Vec<f64>,
    /// Whether bids look beyond the candidates.
    global: bool,
    /// Column coordinates by axis, in tree order, for the scans.
    columns: [Vec<f64>; 3],
    bids: usize,
    /// Columns the searches outside the candidates may have visited (a tree node counts as
    /// its leaf size): the auction's work beyond the bids themselves.
    searched: usize,
    /// The run gives up once `searched` exceeds this.
    search_budget: usize,
}

impl<'a> Auction<'a> {
    /// `g` and `radius` must be built against the columns in tree order.
    pub(crate) fn new(x: &'a [Vec3], tree: &'a ColumnTree, g: &Graph, radius: &[f64]) -> Self {
        let n = x.len();
        Auction {
            x,
            tree,
            g: Candidates::new(g, EXTRA),
            radius: radius.to_vec(),
            prices: vec![0.0; n],
            min_price: vec![0.0; tree.nodes.len()],
            row_match: vec![NONE; n],
            col_match: vec![NONE; n],
            stack: Vec::with_capacity(64),
            // All prices start at 0 and non-candidates are at least radius away.
            outside: radius.iter().map(|r| -r).collect(),
            global: true,
            columns: [0, 1, 2].map(|a| tree.pos.iter().map(|q| q[a]).collect()),
            bids: 0,
            searched: 0,
            search_budget: usize::MAX,
        }
    }

    /// Makes [`run`](Self::run) give up (`None`) once its searches outside the candidates have
    /// visited more than `budget` columns: where transport is not local they cost the most.
    pub(crate) fn limit_search(&mut self, budget: usize) {
        self.search_budget = budget;
    }

    /// Phases from `eps0`, dividing epsilon by `factor` (never below `floor > 0`), until
    /// `stop` is met. A phase bids over all columns once `n epsilon` is within the target.
    /// `None` only past a search budget ([`limit_search`](Self::limit_search)).
    pub(crate) fn run(&mut self, eps0: f64, factor: f64, floor: f64, stop: Stop) -> Option<AuctionOutcome> {
        let n = self.x.len();
        let nf = n as f64;
        let mut eps = eps0.max(floor);
        let mut lower = match stop {
            Stop::Relative { lower, .. } => lower,
            Stop::Epsilon(_) => 0.0,
        };
        let mut queue: Vec<u32> = Vec::with_capacity(n);
        // Once the candidates alone could not settle a phase, every later phase bids globally.
        let mut war = false;
        loop {
            let last = eps <= floor;
            let global = war
                || last
                || match stop {
                    Stop::Relative { gap, .. } => nf * eps <= gap * lower,
                    Stop::Epsilon(e) => eps <= e,
                };
            if !global && self.candidates_phase(eps, &mut queue) {
                war = true;
            }
            let global = global || war;
            if global && !self.phase(eps, true, usize::MAX, &mut queue) {
                return None;
            }
            self.global = true; // the bounds below look at all columns
            // A phase that bid over all columns throughout ends in epsilon-CS: gap <= n eps.
            let eps_gap = if global { nf * eps } else { f64::INFINITY };
            let certified = match stop {
                Stop::Epsilon(e) => (eps <= e || last).then(|| self.bounds()),
                // Certify (a search per row at worst) only when it may succeed.
                Stop::Relative { gap, .. } if last || nf * eps <= 2.0 * gap * self.total_cost() => {
                    let (total, bound) = self.bounds();
                    lower = lower.max(bound);
                    (eps_gap.min(total - bound) <= gap * lower || last).then_some((total, bound))
                }
                Stop::Relative { .. } => None,
            };
            if self.searched > self.search_budget {
                return None;
            }
            if let Some((total, bound)) = certified {
                return Some(AuctionOutcome {
                    matching: self.row_match.clone(),
                    total_cost: total,
                    gap_bound: eps_gap.min((total - bound).max(0.0)),
                });
            }
            // No finer than the target needs: the first epsilon at which n epsilon fits.
            let needed = match stop {
                Stop::Relative { gap, .. } => gap * lower / nf,
                Stop::Epsilon(e) => e,
            };
            eps = (eps / factor).max(needed.min(eps)).max(floor);
        }
    }

    /// The prices, by tree position.
    pub(crate) fn prices(&self) -> &[f64] {
        &self.prices
    }

    /// The candidates as they are now (the nearest neighbours and the columns learned).
    pub(crate) fn candidates(&self) -> Graph {
        let n = self.x.len();
        let mut start = Vec::with_capacity(n + 1);
        start.push(0);
        let (mut cols, mut costs) = (Vec::new(), Vec::new());
        for i in 0..n {
            let (c, k) = self.g.row(i);
            cols.extend_from_slice(c);
            costs.extend_from_slice(k);
            start.push(cols.len());
        }
        Graph::from_parts(start, cols, costs)
    }

    /// One phase from an empty assignment; false if it gave up after `max_bids` or past the
    /// search budget.
    fn phase(&mut self, eps: f64, global: bool, max_bids: usize, queue: &mut Vec<u32>) -> bool {
        self.row_match.fill(NONE);
        self.col_match.fill(NONE);
        queue.clear();
        queue.extend((0..self.x.len() as u32).rev());
        self.global = global;
        if global {
            // Outside columns are at least `radius` away and cost at least the lowest price.
            let p_min = self.min_price[0];
            for (o, r) in self.outside.iter_mut().zip(&self.radius) {
                *o = o.min(-r - p_min);
            }
        }
        let limit = self.bids.saturating_add(max_bids);
        while let Some(i) = queue.pop() {
            if let Some(old) = self.bid(i as usize, eps) {
                queue.push(old);
            }
            if self.bids > limit || self.searched > self.search_budget {
                return false;
            }
        }
        true
    }

    /// A phase on the candidates alone. They may hold no complete matching, which shows as
    /// a price war; then the prices are put back as they were and this returns true.
    fn candidates_phase(&mut self, eps: f64, queue: &mut Vec<u32>) -> bool {
        let saved = self.prices.clone();
        if self.phase(eps, false, WAR_BIDS * self.x.len(), queue) {
            return false;
        }
        self.prices = saved;
        // Bounds found at the higher prices no longer hold: start again from the radius.
        self.rebuild_min_price();
        let p_min = self.min_price[0];
        for (o, r) in self.outside.iter_mut().zip(&self.radius) {
            *o = -r - p_min;
        }
        true
    }

    fn rebuild_min_price(&mut self) {
        for (k, node) in self.tree.nodes.iter().enumerate().rev() {
            self.min_price[k] = if node.left == NO_CHILD {
                self.prices[node.start as usize..node.end as usize].iter().copied().fold(f64::INFINITY, f64::min)
            } else {
                self.min_price[node.left as usize].min(self.min_price[node.right as usize])
            };
        }
    }

    fn total_cost(&self) -> f64 {
        (0..self.x.len()).map(|i| cost(&self.x[i], &self.tree_point(self.row_match[i] as usize))).sum()
    }

    /// Row `i` bids; returns the row it displaced.
    fn bid(&mut self, i: usize, eps: f64) -> Option<u32> {
        self.bids += 1;
        let (w1, j1, w2) = self.best_two(i);
        let w2 = if w2.is_finite() { w2 } else { w1 }; // a single column
        let j1 = j1 as usize;
        // w1 >= w2 by construction; the max only guards prices against ever falling.
        self.raise_price(j1, self.prices[j1] + (w1 - w2).max(0.0) + eps);
        let old = self.col_match[j1];
        if old != NONE {
            self.row_match[old as usize] = NONE;
        }
        self.col_match[j1] = i as u32;
        self.row_match[i] = j1 as u32;
        (old != NONE).then_some(old)
    }

    /// The best and second best value `-c[i][j] - p[j]` over row `i`'s candidate columns,
    /// with the best column; -inf (and `NONE`) where there are too few candidates.
    #[inline]
    fn best_candidates(&self, i: usize) -> (f64, u32, f64) {
        let (cols, costs) = self.g.row(i);
        let (mut w1, mut w2, mut j1) = (f64::NEG_INFINITY, f64::NEG_INFINITY, NONE);
        for (&j, &c) in cols.iter().zip(costs) {
            let w = -c - self.prices[j as usize];
            if w > w2 {
                if w > w1 {
                    (w2, w1, j1) = (w1, w, j);
                } else {
                    w2 = w;
                }
            }
        }
        (w1, j1, w2)
    }

    /// The best and second best value `-c[i][j] - p[j]` over all columns, with the best column.
    fn best_two(&mut self, i: usize) -> (f64, u32, f64) {
        let (w1, j1, w2) = self.best_candidates(i);
        if !self.global {
            return (w1, j1, if w2.is_finite() { w2 } else { w1 });
        }
        // Prices only rise, so the best outside value found earlier still bounds it.
        let o = self.outside[i];
        if o <= w2 {
            return (w1, j1, w2);
        }
        if o <= w1 && w1 - o >= 0.5 * (w1 - w2) {
            // The best column is a candidate. Taking the bound for the second best only
            // makes the bid smaller (epsilon-CS still holds); refresh it instead when that
            // would lose more than half the increment, or bids crawl at epsilon.
            return (w1, j1, o);
        }
        // Search the outside; the best outside columns join the candidates while there is room.
        self.searched += SEARCH_NODES * LEAF;
        let found = match self.best_outside(i, SEARCH_NODES) {
            Ok(found) => found,
            // The bounds prune little here: scan every column from what was found so far
            // (a hair below, so that rounding cannot drop those columns).
            Err(partial) => {
                let f = partial[LEARN].0;
                self.searched += self.x.len();
                self.scan_outside(i, f - 1e-9 * (1.0 + f.abs()))
            }
        };
        let mut learned = 0;
        let mut evicted = f64::NEG_INFINITY;
        while learned < LEARN && found[learned].1 != NONE {
            let (w, j) = found[learned];
            match self.learn(i, j, w) {
                Some(e) => evicted = evicted.max(e),
                None => break,
            }
            learned += 1;
        }
        // Outside columns left: the best is found[learned] or an evicted one; all others
        // are at most the next entry (or the last, which bounds everything not listed).
        self.outside[i] = found[learned].0.max(evicted);
        let next = found[(learned + 1).min(LEARN)].0;
        let (w1, j1, w2) = self.best_candidates(i);
        let (o, jo) = found[learned];
        let next = next.max(evicted);
        // An outside column beats every candidate only when the row is full (else it was
        // learned); `o` then names a column: the scans list every column at their bound.
        if o > w1 && jo != NONE { (o, jo, w1.max(next)) } else { (w1, j1, w2.max(o).max(evicted)) }
    }

    /// Makes column `j` (value `w`) a candidate of row `i`. A full row drops its candidate
    /// of lowest value for it, unless `j` is lower still (then `None`). Returns the dropped
    /// value (or -inf): it is an outside column from now on, and if it was one of the
    /// nearest the radius shrinks to keep bounding the outside.
    fn learn(&mut self, i: usize, j: u32, w: f64) -> Option<f64> {
        let c = -w - self.prices[j as usize];
        if self.g.insert(i, j, c) {
            return Some(f64::NEG_INFINITY);
        }
        let (cols, costs) = self.g.row(i);
        let (worst, w_worst) = cols
            .iter()
            .zip(costs)
            .map(|(&k, &ck)| -ck - self.prices[k as usize])
            .enumerate()
            .fold((0, f64::INFINITY), |a, (at, v)| if v < a.1 { (at, v) } else { a });
        if w_worst >= w {
            return None;
        }
        let c_worst = self.g.remove(i, worst);
        self.radius[i] = self.radius[i].min(c_worst);
        self.g.insert(i, j, c);
        Some(w_worst)
    }

    /// The `LEARN + 1` best values (with their columns) among row `i`'s non-candidate
    /// columns at or above `floor`, best first, by a scan of all columns; unfilled entries
    /// hold `floor` and no column, so the last entry always bounds every column not listed.
    fn scan_outside(&self, i: usize, floor: f64) -> [(f64, u32); LEARN + 1] {
        let cols = self.g.row(i).0;
        let p = self.x[i].map(|c| c as f64);
        let [xs, ys, zs] = &self.columns;
        let mut top = [(floor, NONE); LEARN + 1];
        for (j, (((&qx, &qy), &qz), &pj)) in xs.iter().zip(ys).zip(zs).zip(&self.prices).enumerate() {
            // At least the worst kept: -d - p >= w, i.e. d <= t, compared squared.
            let t = -top[LEARN].0 - pj;
            let (dx, dy, dz) = (p[0] - qx, p[1] - qy, p[2] - qz);
            let d2 = dx * dx + dy * dy + dz * dz;
            if t >= 0.0 && d2 <= t * t && cols.binary_search(&(j as u32)).is_err() {
                let w = -d2.sqrt() - pj;
                let mut at = LEARN;
                while at > 0 && top[at - 1].0 < w {
                    top[at] = top[at - 1];
                    at -= 1;
                }
                top[at] = (w, j as u32);
            }
        }
        top
    }

    /// The `LEARN + 1` best values (with their columns) among row `i`'s non-candidate
    /// columns, best first, by branch and bound on the tree; `Err` with what it found so
    /// far once it has opened `budget` nodes.
    fn best_outside(&mut self, i: usize, budget: usize) -> Result<[(f64, u32); LEARN + 1], [(f64, u32); LEARN + 1]> {
        let tree = self.tree;
        let cols = self.g.row(i).0;
        let p = self.x[i].map(|c| c as f64);
        let ri2 = self.radius[i] * self.radius[i];
        let mut top = [(f64::NEG_INFINITY, NONE); LEARN + 1];
        self.stack.clear();
        self.stack.push((0, f64::INFINITY));
        let mut opened = 0;
        while let Some((k, ub)) = self.stack.pop() {
            if ub <= top[LEARN].0 {
                continue;
            }
            opened += 1;
            if opened > budget {
                return Err(top);
            }
            let node = &tree.nodes[k as usize];
            if node.left != NO_CHILD {
                // A child can hold a better value only if its distance bound d satisfies
                // -d - min_price > worst kept, i.e. d < t: compared squared, no root.
                let floor = top[LEARN].0;
                let mut kids = [(node.left, f64::NEG_INFINITY), (node.right, f64::NEG_INFINITY)];
                for kid in kids.iter_mut() {
                    let c = &tree.nodes[kid.0 as usize];
                    let mp = self.min_price[kid.0 as usize];
                    let t = -floor - mp;
                    let d2 = box_dist2(&p, &c.lo, &c.hi).max(ri2);
                    if t > 0.0 && d2 < t * t {
                        kid.1 = -d2.sqrt() - mp;
                    }
                }
                // The more promising child goes on top.
                if kids[0].1 < kids[1].1 {
                    kids.swap(0, 1);
                }
                for &(c, b) in kids.iter().rev() {
                    if b > floor {
                        self.stack.push((c, b));
                    }
                }
                continue;
            }
            for j in node.start..node.end {
                let q = &tree.pos[j as usize];
                let pj = self.prices[j as usize];
                let t = -top[LEARN].0 - pj;
                let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
                let d2 = dx * dx + dy * dy + dz * dz;
                if t > 0.0 && d2 < t * t && cols.binary_search(&j).is_err() {
                    let w = -d2.sqrt() - pj;
                    let mut at = LEARN;
                    while at > 0 && top[at - 1].0 < w {
                        top[at] = top[at - 1];
                        at -= 1;
                    }
                    top[at] = (w, j);
                }
            }
        }
        Ok(top)
    }

    /// Prices only rise: a node's minimum changes only when the old price was that minimum.
    fn raise_price(&mut self, j: usize, new: f64) {
        let old = self.prices[j];
        self.prices[j] = new;
        let mut k = self.tree.leaf_of[j] as usize;
        if old > self.min_price[k] {
            return;
        }
        let node = &self.tree.nodes[k];
        self.min_price[k] =
            self.prices[node.start as usize..node.end as usize].iter().copied().fold(f64::INFINITY, f64::min);
        while self.tree.nodes[k].parent != NO_CHILD {
            k = self.tree.nodes[k].parent as usize;
            let node = &self.tree.nodes[k];
            let m = self.min_price[node.left as usize].min(self.min_price[node.right as usize]);
            if m == self.min_price[k] {
                break;
            }
            self.min_price[k] = m;
        }
    }

    /// Cost of the current (complete) matching and the dual lower bound of the optimum,
    /// `sum_i min_j (c[i][j] + p[j]) - sum_j p[j]` (weak duality holds for any prices).
    fn bounds(&mut self) -> (f64, f64) {
        let mut lb = -self.prices.iter().sum::<f64>();
        for i in 0..self.x.len() {
            let (w1, _, _) = self.best_two(i);
            lb -= w1;
        }
        (self.total_cost(), lb)
    }

    fn tree_point(&self, j: usize) -> Vec3 {
        self.tree.pos[j].map(|c| c as f32)
    }
}
