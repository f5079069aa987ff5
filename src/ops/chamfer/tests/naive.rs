//! A naive O(NM) Chamfer in f64 loops on the host, written from pytorch3d's definition,
//! as a second reference for the options.

use crate::ops::chamfer::{ChamferNorm, ChamferOptions};
use crate::ops::{BatchReduction, PointReduction};

/// One padded batch of clouds on the host.
#[derive(Debug, Clone)]
pub(crate) struct HostCloud {
    pub data: Vec<f64>,
    pub p: usize,
    pub lengths: Vec<usize>,
}

impl HostCloud {
    pub fn full(data: Vec<f64>, b: usize, p: usize) -> Self {
        HostCloud { data, p, lengths: vec![p; b] }
    }

    pub fn point(&self, b: usize, i: usize) -> [f64; 3] {
        let k = (b * self.p + i) * 3;
        [self.data[k], self.data[k + 1], self.data[k + 2]]
    }
}

pub(crate) fn distance(a: [f64; 3], b: [f64; 3], norm: ChamferNorm) -> f64 {
    (0..3)
        .map(|k| match norm {
            ChamferNorm::L2Squared => (a[k] - b[k]).powi(2),
            ChamferNorm::L1 => (a[k] - b[k]).abs(),
        })
        .sum()
}

/// For each used point of `q` (row major `[B, P]`, 0 on padding): index of and distance to
/// the nearest used point of `r`.
pub(crate) fn nearest_one(q: &HostCloud, r: &HostCloud, norm: ChamferNorm) -> (Vec<usize>, Vec<f64>) {
    let b = q.lengths.len();
    let (mut idx, mut dist) = (vec![0; b * q.p], vec![0.0; b * q.p]);
    for item in 0..b {
        for i in 0..q.lengths[item] {
            let (mut best, mut best_d) = (0, f64::INFINITY);
            for j in 0..r.lengths[item] {
                let d = distance(q.point(item, i), r.point(item, j), norm);
                if d < best_d {
                    (best, best_d) = (j, d);
                }
            }
            idx[item * q.p + i] = best;
            dist[item * q.p + i] = best_d;
        }
    }
    (idx, dist)
}

/// A Chamfer term after the reductions.
#[derive(Debug, Clone)]
pub(crate) enum NaiveValue {
    Reduced(Vec<f64>),
    PerPoint(Vec<f64>, Option<Vec<f64>>),
}

#[derive(Debug, Clone)]
pub(crate) struct NaiveOutput {
    pub distance: NaiveValue,
    pub normals: Option<NaiveValue>,
    pub idx_xy: Vec<usize>,
    pub idx_yx: Option<Vec<usize>>,
}

fn cosine(a: [f64; 3], b: [f64; 3]) -> f64 {
    let len = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-6);
    (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (len(a) * len(b))
}

/// pytorch3d's `chamfer_distance`, option by option, in plain loops. Normals (host, same
/// layout as the clouds) come in separately; the options' own normals are ignored.
pub(crate) fn chamfer(
    x: &HostCloud,
    y: &HostCloud,
    normals: Option<(&HostCloud, &HostCloud)>,
    o: &ChamferOptions,
) -> NaiveOutput {
    let b = x.lengths.len();
    let weight = |item: usize| o.weights.as_ref().map_or(1.0, |w| f64::from(w[item]));
    // Per-point values of one direction, weighted, 0 on padding.
    let direction = |q: &HostCloud, r: &HostCloud, nq: Option<&HostCloud>, nr: Option<&HostCloud>| {
        let (idx, dist) = nearest_one(q, r, o.norm);
        let mut d = vec![0.0; b * q.p];
        let mut n = vec![0.0; b * q.p];
        for item in 0..b {
            for i in 0..q.lengths[item] {
                let k = item * q.p + i;
                d[k] = weight(item) * dist[k];
                if let (Some(nq), Some(nr)) = (nq, nr) {
                    let c = cosine(nq.point(item, i), nr.point(item, idx[k]));
                    n[k] = weight(item) * (1.0 - if o.abs_cosine { c.abs() } else { c });
                }
            }
        }
        (idx, d, n)
    };
    let (nx, ny) = (normals.map(|n| n.0), normals.map(|n| n.1));
    let (idx_xy, dx, nxv) = direction(x, y, nx, ny);
    let yx = (!o.single_directional).then(|| direction(y, x, ny, nx));

    let reduce_points = |v: &[f64], c: &HostCloud| -> Vec<f64> {
        (0..b)
            .map(|item| {
                let row = &v[item * c.p..(item + 1) * c.p];
                match o.point_reduction {
                    PointReduction::Sum => row.iter().sum(),
                    PointReduction::Mean => row.iter().sum::<f64>() / c.lengths[item] as f64,
                    PointReduction::Max => row.iter().cloned().fold(0.0, f64::max),
                    PointReduction::None => unreachable!(),
                }
            })
            .collect()
    };
    let reduce = |vx: Vec<f64>, vy: Option<Vec<f64>>| -> NaiveValue {
        if o.point_reduction == PointReduction::None {
            return NaiveValue::PerPoint(vx, vy);
        }
        let rx = reduce_points(&vx, x);
        let per_item: Vec<f64> = match vy {
            None => rx,
            Some(vy) => {
                let ry = reduce_points(&vy, y);
                rx.iter()
                    .zip(&ry)
                    .map(|(a, c)| if o.point_reduction == PointReduction::Max { a.max(*c) } else { a + c })
                    .collect()
            }
        };
        NaiveValue::Reduced(match o.batch_reduction {
            BatchReduction::None => per_item,
            BatchReduction::Sum => vec![per_item.iter().sum()],
            BatchReduction::Mean => {
                let div = match &o.weights {
                    None => b as f64,
                    Some(w) => Some(w.iter().map(|&v| f64::from(v)).sum::<f64>()).filter(|s| *s > 0.0).unwrap_or(1.0),
                };
                vec![per_item.iter().sum::<f64>() / div]
            }
        })
    };
    let (idx_yx, dy, nyv) = match yx {
        Some((i, d, n)) => (Some(i), Some(d), Some(n)),
        None => (None, None, None),
    };
    NaiveOutput { distance: reduce(dx, dy), normals: normals.map(|_| reduce(nxv, nyv)), idx_xy, idx_yx }
}
