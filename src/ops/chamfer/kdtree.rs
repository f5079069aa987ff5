//! Nearest neighbours on the CPU backends: one kiddo KD-tree per item, items and query
//! chunks in parallel on rayon.

use kiddo::immutable::float::kdtree::ImmutableKdTree;
use kiddo::{Manhattan, SquaredEuclidean};
use rayon::prelude::*;

use super::ChamferNorm;

/// Queries per rayon task: large enough to amortise scheduling, small enough to balance
/// one big item over every core.
const QUERY_CHUNK: usize = 512;

/// Points per leaf. Measured (release, 16 x 1024 uniform points, both directions, one
/// thread): 8 -> 8.2 ms, 16 -> 8.7 ms, 32 -> 15.2 ms, 64 -> 19.9 ms; 16 also gives the
/// fastest 16384-point query. Small leaves win because 3D pruning is cheap and leaf scans
/// are not.
const LEAF_SIZE: usize = 16;

/// Point counts in one item of a padded batch.
#[derive(Debug, Clone, Copy)]
pub(super) struct Padded<'a> {
    /// `[B, P, 3]`, row major.
    pub data: &'a [f32],
    /// Padded size P.
    pub p: usize,
    /// Points in use per item.
    pub lengths: &'a [usize],
}

impl Padded<'_> {
    fn item(&self, b: usize) -> &[f32] {
        &self.data[b * self.p * 3..(b * self.p + self.lengths[b]) * 3]
    }
}

/// `[B * P_query]`: for each used query point, the index of the nearest used reference point
/// of the same item under `norm`; 0 on padding (pytorch3d's convention).
pub(super) fn nearest_one(query: Padded<'_>, reference: Padded<'_>, norm: ChamferNorm) -> Vec<i64> {
    let mut out = vec![0i64; query.lengths.len() * query.p];
    out.par_chunks_mut(query.p).enumerate().for_each(|(b, row)| {
        let points = crate::geometry::vec3s_from_flat(reference.item(b));
        let tree: ImmutableKdTree<f32, u32, 3, LEAF_SIZE> = ImmutableKdTree::new_from_slice(&points);
        let q = query.item(b);
        row[..query.lengths[b]].par_chunks_mut(QUERY_CHUNK).enumerate().for_each(|(c, out)| {
            for (k, slot) in out.iter_mut().enumerate() {
                let i = (c * QUERY_CHUNK + k) * 3;
                let p = [q[i], q[i + 1], q[i + 2]];
                let hit = match norm {
                    ChamferNorm::L2Squared => tree.nearest_one::<SquaredEuclidean>(&p),
                    ChamferNorm::L1 => tree.nearest_one::<Manhattan>(&p),
                };
                *slot = i64::from(hit.item);
            }
        });
    });
    out
}
