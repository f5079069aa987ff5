use std::collections::HashMap;

use super::embed::Embedder;
use super::index::{RetrievalIndex, Search};
use crate::Result;
use crate::data::ShapeKey;
use crate::data::batch::{PairsTable, ShapeViewDataset, TemplatePool, TemplateSampler};

/// Candidates kept per target, as in DeformNet (the 5 nearest shapes).
pub const RETRIEVAL_CANDIDATES: usize = 5;

/// DeformNet's template choice: uniform at random, seeded by `(target, epoch)`, among the
/// `candidates` shapes of the target's category nearest to the target's embedding, never the
/// target itself (at training time the target is in the index).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RetrievalSampler {
    table: PairsTable,
}

impl RetrievalSampler {
    /// `queries` are each target's embedding (for a shape in the index, its key); candidates
    /// are searched once here.
    pub fn new(index: &RetrievalIndex, queries: &[(ShapeKey, Vec<f32>)], candidates: usize, seed: u64) -> Result<Self> {
        let mut pairs = HashMap::new();
        for (target, embedding) in queries {
            let search = Search { k: candidates, category: Some(target.category), exclude: Some(target) };
            let hits = index.search(embedding, &search)?;
            pairs.insert(target.clone(), hits.into_iter().map(|h| h.key).collect());
        }
        Ok(RetrievalSampler { table: PairsTable::new(seed, pairs) })
    }

    /// DeformNet's test-time choice for `dataset`'s items: each target queried with the image of
    /// the view the dataset draws for it in `epoch` (targets need not be in the index).
    pub fn for_images(
        index: &RetrievalIndex,
        embedder: &Embedder,
        dataset: &ShapeViewDataset,
        epoch: u64,
        seed: u64,
    ) -> Result<Self> {
        let config = embedder.image_config();
        let mut keys = Vec::with_capacity(dataset.len());
        let mut images = Vec::with_capacity(dataset.len());
        for i in 0..dataset.len() {
            keys.push(dataset.key(i).cloned().expect("in range"));
            images.push(dataset.view_image(i, dataset.drawn_view(i, epoch).unwrap_or(0), &config)?);
        }
        let embeddings = embedder.embed_inputs(&images)?;
        let dim = embedder.config().dim;
        let queries: Vec<(ShapeKey, Vec<f32>)> =
            keys.into_iter().zip(embeddings.chunks_exact(dim)).map(|(k, e)| (k, e.to_vec())).collect();
        Self::new(index, &queries, RETRIEVAL_CANDIDATES, seed)
    }

    /// Every shape of the index as a target, queried with its own key.
    pub fn for_index(index: &RetrievalIndex, candidates: usize, seed: u64) -> Result<Self> {
        let queries: Vec<(ShapeKey, Vec<f32>)> =
            index.shapes().iter().enumerate().map(|(i, k)| (k.clone(), index.key(i).to_vec())).collect();
        Self::new(index, &queries, candidates, seed)
    }

    /// The candidates of `target`, nearest first.
    pub fn candidates(&self, target: &ShapeKey) -> &[ShapeKey] {
        self.table.candidates(target)
    }
}

impl TemplateSampler for RetrievalSampler {
    /// One of the target's candidates present in `pool`; `None` for an unknown target or when
    /// none is in the pool.
    fn choose(&self, target: &ShapeKey, pool: &TemplatePool, epoch: u64) -> Option<usize> {
        self.table.choose(target, pool, epoch)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Category;
    use crate::model::embedding::EmbeddingNetConfig;

    #[test]
    fn never_the_target_deterministic_and_among_the_nearest_of_its_category() {
        // 8 chairs on a circle in the xy plane, 3 cars along z.
        let mut shapes = Vec::new();
        for i in 0..8 {
            let a = i as f32 * 0.3;
            shapes.push((ShapeKey::new(Category::Chair, format!("ch{i}")), vec![a.cos(), a.sin(), 0.0]));
        }
        for i in 0..3 {
            shapes.push((ShapeKey::new(Category::Car, format!("car{i}")), vec![0.1 * i as f32, 0.0, 1.0]));
        }
        let index = RetrievalIndex::from_view_embeddings(EmbeddingNetConfig::small().with_dim(3), shapes).unwrap();
        let pool = TemplatePool::new(index.shapes().to_vec());
        let sampler = RetrievalSampler::for_index(&index, RETRIEVAL_CANDIDATES, 3).unwrap();
        let target = ShapeKey::new(Category::Chair, "ch0");
        // Angles 0.3 i from ch0: the 5 nearest others are ch1..ch5, in order.
        let want: Vec<String> = (1..=5).map(|i| format!("ch{i}")).collect();
        assert_eq!(sampler.candidates(&target).iter().map(|k| k.id.clone()).collect::<Vec<_>>(), want);
        let mut seen = std::collections::BTreeSet::new();
        for epoch in 0..100 {
            let i = sampler.choose(&target, &pool, epoch).unwrap();
            assert_ne!(pool.keys()[i], target);
            assert_eq!(sampler.choose(&target, &pool, epoch), Some(i), "deterministic per (target, epoch)");
            assert_eq!(RetrievalSampler::for_index(&index, 5, 3).unwrap().choose(&target, &pool, epoch), Some(i));
            seen.insert(pool.keys()[i].id.clone());
        }
        // Uniform over 5: all come up in 100 draws (miss chance 5 * 0.8^100).
        assert_eq!(seen.into_iter().collect::<Vec<_>>(), want);
        // A car has only two other cars.
        let car = ShapeKey::new(Category::Car, "car1");
        assert_eq!(sampler.candidates(&car).len(), 2);
        assert!(sampler.candidates(&car).iter().all(|k| k.category == Category::Car && *k != car));
    }
}
