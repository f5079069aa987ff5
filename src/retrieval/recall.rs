use super::index::{RetrievalIndex, Search};
use crate::Result;
use crate::data::ShapeKey;
use crate::model::embedding::EmbeddingNetConfig;

/// Recall@k of shapes from their own views: each shape's key is the mean of its even views
/// (0, 2, ...), every odd view queries the index of all keys, and a query counts when its shape
/// is among the `k` nearest. Shapes with one view are skipped. One value per entry of `ks`.
///
/// `views` holds each shape's view embeddings (`views * dim` values).
pub fn split_view_recall(
    config: &EmbeddingNetConfig,
    views: &[(ShapeKey, Vec<f32>)],
    ks: &[usize],
) -> Result<Vec<f32>> {
    let dim = config.dim;
    let halves = |parity: usize, v: &[f32]| -> Vec<f32> {
        v.chunks_exact(dim).enumerate().filter(|(i, _)| i % 2 == parity).flat_map(|(_, c)| c.to_vec()).collect()
    };
    let usable: Vec<&(ShapeKey, Vec<f32>)> = views.iter().filter(|(_, v)| v.len() >= 2 * dim).collect();
    let keys = usable.iter().map(|(k, v)| (k.clone(), halves(0, v))).collect();
    let index = RetrievalIndex::from_view_embeddings(config.clone(), keys)?;
    let kmax = ks.iter().copied().max().unwrap_or(1);
    let mut hits = vec![0usize; ks.len()];
    let mut queries = 0usize;
    for (key, v) in &usable {
        for q in halves(1, v).chunks_exact(dim) {
            let found = index.search(q, &Search::top(kmax))?;
            let rank = found.iter().position(|h| &h.key == key);
            for (h, &k) in hits.iter_mut().zip(ks) {
                *h += usize::from(rank.is_some_and(|r| r < k));
            }
            queries += 1;
        }
    }
    Ok(hits.iter().map(|&h| h as f32 / queries.max(1) as f32).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Category;

    #[test]
    fn recall_counts_queries_whose_shape_ranks_within_k() {
        let config = EmbeddingNetConfig::small().with_dim(2);
        let s = |id: &str, v: Vec<f32>| (ShapeKey::new(Category::Car, id), v);
        // a: key (1,0), query (0.9,0.1) -> a first. b: key (0,1), query (1,0.05) -> a first, b second.
        let views = vec![s("a", vec![1.0, 0.0, 0.9, 0.1]), s("b", vec![0.0, 1.0, 1.0, 0.05]), s("c", vec![5.0, 5.0])];
        let r = split_view_recall(&config, &views, &[1, 2]).unwrap();
        assert_eq!(r, [0.5, 1.0]);
    }
}
