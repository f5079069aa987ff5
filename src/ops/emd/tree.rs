//! A k-d tree over the columns (`y`) whose nodes know their bounding box: the candidates'
//! nearest-neighbour queries, and reasoning about all `n * n` pairs without visiting them,
//! for the exact solver's optimality certificate (below) and the auction's search outside
//! the candidates (in `auction.rs`).
//!
//! The certificate is dual feasibility over all pairs, not just the graph. If
//! `c[i][j] >= u[i] + v[j] - tol` for every pair and `c[i][m(i)] = u[i] + v[m(i)]` on the
//! matching `m`, then for any permutation `p`, `sum c[i][p(i)] >= sum u + sum v - n tol
//! = cost(m) - n tol`: the matching is optimal up to `n tol`. The check is exact but skips
//! most pairs: a whole node is cleared for row `i` when the distance from `x[i]` to its box
//! is at least `u[i] + max v` over the node.

use rayon::prelude::*;

use crate::geometry::Vec3;

pub(crate) const LEAF: usize = 8;
pub(crate) const NO_CHILD: u32 = u32::MAX;

#[derive(Debug, Clone)]
pub(crate) struct Node {
    pub(crate) lo: [f64; 3],
    pub(crate) hi: [f64; 3],
    /// The node's columns are `order[start..end]`.
    pub(crate) start: u32,
    pub(crate) end: u32,
    /// `NO_CHILD` for a leaf.
    pub(crate) left: u32,
    pub(crate) right: u32,
    pub(crate) parent: u32,
}

/// The columns (`y`) in a k-d tree, built once per solve. Nodes are in pre-order (a parent
/// before its children), so a reverse sweep visits children first.
pub(crate) struct ColumnTree {
    /// Column at each tree position; every node covers a contiguous range of positions.
    pub(crate) order: Vec<u32>,
    pub(crate) pos: Vec<[f64; 3]>,
    pub(crate) nodes: Vec<Node>,
    /// The leaf holding each position.
    pub(crate) leaf_of: Vec<u32>,
}

impl ColumnTree {
    pub(crate) fn new(y: &[Vec3]) -> Self {
        let mut order: Vec<u32> = (0..y.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * y.len() / LEAF + 2);
        build(y, &mut order, 0, &mut nodes);
        let pos = order.iter().map(|&j| y[j as usize].map(|c| c as f64)).collect();
        let mut leaf_of = vec![0; y.len()];
        for (k, node) in nodes.iter().enumerate() {
            if node.left == NO_CHILD {
                leaf_of[node.start as usize..node.end as usize].fill(k as u32);
            }
        }
        ColumnTree { order, pos, nodes, leaf_of }
    }

    /// Every pair `(i, k, c)` (`k` a tree position, `c` its cost) whose reduced cost
    /// `c - u[i] - v[k]` is below `-tol`; `v` is indexed by tree position.
    pub(crate) fn violations(&self, x: &[Vec3], u: &[f64], v: &[f64], tol: f64) -> Vec<(u32, u32, f64)> {
        // The largest threshold `v - tol` under each node.
        let mut vmax = vec![f64::NEG_INFINITY; self.nodes.len()];
        for (k, node) in self.nodes.iter().enumerate().rev() {
            vmax[k] = if node.left == NO_CHILD {
                v[node.start as usize..node.end as usize].iter().copied().fold(f64::NEG_INFINITY, f64::max) - tol
            } else {
                vmax[node.left as usize].max(vmax[node.right as usize])
            };
        }
        (0..x.len())
            .into_par_iter()
            .with_min_len(16)
            .fold(Vec::new, |mut found, i| {
                self.row_violations(&x[i].map(|c| c as f64), i as u32, u[i], v, &vmax, tol, &mut found);
                found
            })
            .reduce(Vec::new, |mut a, mut b| {
                a.append(&mut b);
                a
            })
    }

    #[allow(clippy::too_many_arguments)]
    fn row_violations(
        &self,
        p: &[f64; 3],
        i: u32,
        ui: f64,
        v: &[f64],
        vmax: &[f64],
        tol: f64,
        found: &mut Vec<(u32, u32, f64)>,
    ) {
        // Depth is log2(n / LEAF): median splits halve every node, duplicates or not.
        let mut stack = [0u32; 64];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            // c < t with t = u + v - tol  <=>  t > 0 and c^2 < t^2: no square root.
            let t = ui + vmax[stack[top] as usize];
            if t <= 0.0 || box_dist2(p, &node.lo, &node.hi) >= t * t {
                continue;
            }
            if node.left != NO_CHILD {
                stack[top] = node.left;
                stack[top + 1] = node.right;
                top += 2;
                continue;
            }
            for k in node.start as usize..node.end as usize {
                let t = ui + v[k] - tol;
                let q = &self.pos[k];
                let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
                let d2 = dx * dx + dy * dy + dz * dz;
                if t > 0.0 && d2 < t * t {
                    let c = d2.sqrt();
                    if c - ui - v[k] < -tol {
                        found.push((i, k as u32, c));
                    }
                }
            }
        }
    }
}

impl ColumnTree {
    /// The `k` tree positions nearest to `p` (squared distance in f64, exactly as `cost`
    /// computes it), nearest first, into `out`.
    pub(crate) fn nearest_n(&self, p: &[f64; 3], k: usize, out: &mut Vec<(f64, u32)>) {
        out.clear();
        if k == 0 {
            return;
        }
        let mut worst = f64::INFINITY;
        let mut stack = [(0u32, 0.0f64); 64];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let (k_node, d2) = stack[top];
            if d2 >= worst {
                continue;
            }
            let node = &self.nodes[k_node as usize];
            if node.left == NO_CHILD {
                for j in node.start..node.end {
                    let q = &self.pos[j as usize];
                    let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
                    let d2 = dx * dx + dy * dy + dz * dz;
                    if d2 < worst || out.len() < k {
                        let at = out.partition_point(|e| e.0 <= d2);
                        out.insert(at, (d2, j));
                        out.truncate(k);
                        if out.len() == k {
                            worst = out[k - 1].0;
                        }
                    }
                }
                continue;
            }
            let (l, r) = (node.left, node.right);
            let dl = box_dist2(p, &self.nodes[l as usize].lo, &self.nodes[l as usize].hi);
            let dr = box_dist2(p, &self.nodes[r as usize].lo, &self.nodes[r as usize].hi);
            // The nearer child on top, searched first.
            let (far, near) = if dl <= dr { ((r, dr), (l, dl)) } else { ((l, dl), (r, dr)) };
            stack[top] = far;
            stack[top + 1] = near;
            top += 2;
        }
    }
}

pub(crate) fn box_dist2(p: &[f64; 3], lo: &[f64; 3], hi: &[f64; 3]) -> f64 {
    let mut d2 = 0.0;
    for a in 0..3 {
        let d = (lo[a] - p[a]).max(p[a] - hi[a]).max(0.0);
        d2 += d * d;
    }
    d2
}

/// Splits `order` (columns, starting at `offset` of the full order) at the median of the
/// widest axis until leaves hold at most `LEAF` columns. Returns the node's index.
fn build(y: &[Vec3], order: &mut [u32], offset: usize, nodes: &mut Vec<Node>) -> u32 {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &j in order.iter() {
        for a in 0..3 {
            lo[a] = lo[a].min(y[j as usize][a] as f64);
            hi[a] = hi[a].max(y[j as usize][a] as f64);
        }
    }
    let me = nodes.len() as u32;
    let (start, end) = (offset as u32, (offset + order.len()) as u32);
    nodes.push(Node { lo, hi, start, end, left: NO_CHILD, right: NO_CHILD, parent: NO_CHILD });
    if order.len() > LEAF {
        let axis = (0..3).max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b]))).unwrap_or(0);
        let mid = order.len() / 2;
        order.select_nth_unstable_by(mid, |&a, &b| y[a as usize][axis].total_cmp(&y[b as usize][axis]));
        let (l, r) = order.split_at_mut(mid);
        let left = build(y, l, offset, nodes);
        let right = build(y, r, offset + mid, nodes);
        nodes[me as usize].left = left;
        nodes[me as usize].right = right;
        nodes[left as usize].parent = me;
        nodes[right as usize].parent = me;
    }
    me
}
