//! Templates: the pool they are drawn from and the samplers that pick them.

use std::collections::HashMap;
use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use rayon::prelude::*;

use crate::data::cache::{CachedShape, ShapeCache};
use crate::data::key::derive_seed;
use crate::data::{Category, ShapeKey, ShapeRecord, Skipped};
use crate::{Error, Result};

/// Salt that separates the template draw from the view draw of the same item.
const TEMPLATE_SALT: u64 = 0x7e3a_91a7;

/// The shapes templates are drawn from (usually the cached shapes of the train split),
/// sorted, with per-category lists.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TemplatePool {
    keys: Vec<ShapeKey>,
    by_category: [Vec<usize>; 5],
}

impl TemplatePool {
    /// A pool of `keys` (sorted, duplicates removed).
    pub fn new(mut keys: Vec<ShapeKey>) -> Self {
        keys.sort();
        keys.dedup();
        let mut by_category: [Vec<usize>; 5] = Default::default();
        for (i, k) in keys.iter().enumerate() {
            by_category[k.category.index()].push(i);
        }
        TemplatePool { keys, by_category }
    }

    /// The records with a valid cache file (headers checked); the others are skipped.
    pub fn cached(records: &[&ShapeRecord], cache: &ShapeCache) -> (Self, Vec<Skipped>) {
        let checked: Vec<std::result::Result<ShapeKey, Skipped>> = records
            .par_iter()
            .map(|r| match CachedShape::check(&cache.entry_path(&r.key), cache.config()) {
                Ok(()) => Ok(r.key.clone()),
                Err(e) => Err(Skipped::new(r.key.clone(), format!("not usable as a template: {e}"))),
            })
            .collect();
        let mut keys = Vec::new();
        let mut skipped = Vec::new();
        for c in checked {
            match c {
                Ok(k) => keys.push(k),
                Err(s) => skipped.push(s),
            }
        }
        (Self::new(keys), skipped)
    }

    /// The pool's shapes, sorted.
    pub fn keys(&self) -> &[ShapeKey] {
        &self.keys
    }

    /// Number of shapes.
    pub fn len(&self) -> usize {
        self.keys.len()
    }

    /// Whether the pool is empty.
    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// Positions (into [`keys`](Self::keys)) of the pool's shapes of `category`.
    pub fn category(&self, category: Category) -> &[usize] {
        &self.by_category[category.index()]
    }

    /// Position of `key` in `keys`, if in the pool.
    pub fn position(&self, key: &ShapeKey) -> Option<usize> {
        self.keys.binary_search(key).ok()
    }
}

/// Picks the template deformed towards a target. Implementations must be deterministic in
/// `(target, epoch)` so a run can be reproduced; retrieval-based samplers plug in here.
pub trait TemplateSampler: Send + Sync {
    /// The pool position of the template for `target` in `epoch`, or `None` when the pool
    /// has no suitable shape.
    fn choose(&self, target: &ShapeKey, pool: &TemplatePool, epoch: u64) -> Option<usize>;
}

fn draw(seed: u64, target: &ShapeKey, epoch: u64, n: usize) -> usize {
    let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(&[seed, epoch, target.stable_hash(), TEMPLATE_SALT]));
    rng.random_range(0..n)
}

/// The default: a random shape of the target's category other than the target itself
/// (the target only when it is its category's sole shape), drawn afresh each epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RandomSameCategory {
    /// Seeds the draws.
    pub seed: u64,
}

impl TemplateSampler for RandomSameCategory {
    fn choose(&self, target: &ShapeKey, pool: &TemplatePool, epoch: u64) -> Option<usize> {
        let same = pool.category(target.category);
        let own = pool.position(target);
        let others = same.len() - usize::from(own.is_some());
        if others == 0 {
            return own;
        }
        let mut pick = draw(self.seed, target, epoch, others);
        // Skip over the target's own slot without building a filtered list.
        if let Some(o) = own.and_then(|o| same.iter().position(|&p| p == o))
            && pick >= o
        {
            pick += 1;
        }
        Some(same[pick])
    }
}

/// Candidate templates per target (e.g. the 5 nearest shapes from retrieval, as in
/// DeformNet): each epoch one candidate present in the pool is drawn at random.
///
/// File format (text, `#` comments): one pair per line,
/// `<target category> <target id> <template category> <template id>` (categories as synset
/// ids or names); several lines for one target list its candidates.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PairsTable {
    /// Seeds the draws.
    pub seed: u64,
    pairs: HashMap<ShapeKey, Vec<ShapeKey>>,
}

impl PairsTable {
    /// A table of `pairs` (candidates per target).
    pub fn new(seed: u64, pairs: HashMap<ShapeKey, Vec<ShapeKey>>) -> Self {
        PairsTable { seed, pairs }
    }

    /// Reads a pairs file (format above).
    pub fn read(path: impl AsRef<Path>, seed: u64) -> Result<Self> {
        let mut pairs: HashMap<ShapeKey, Vec<ShapeKey>> = HashMap::new();
        let usage = "`<target category> <target id> <template category> <template id>`";
        crate::io::read_table(path.as_ref(), 4, usage, |f, bad| {
            let tc: Category = f[0].parse().map_err(|e: Error| bad(e.to_string()))?;
            let mc: Category = f[2].parse().map_err(|e: Error| bad(e.to_string()))?;
            pairs.entry(ShapeKey::new(tc, f[1])).or_default().push(ShapeKey::new(mc, f[3]));
            Ok(())
        })?;
        Ok(PairsTable { seed, pairs })
    }

    /// The candidates listed for `target`.
    pub fn candidates(&self, target: &ShapeKey) -> &[ShapeKey] {
        self.pairs.get(target).map(Vec::as_slice).unwrap_or(&[])
    }
}

impl TemplateSampler for PairsTable {
    fn choose(&self, target: &ShapeKey, pool: &TemplatePool, epoch: u64) -> Option<usize> {
        let present: Vec<usize> = self.candidates(target).iter().filter_map(|k| pool.position(k)).collect();
        if present.is_empty() {
            return None;
        }
        Some(present[draw(self.seed, target, epoch, present.len())])
    }
}

/// Draws from `first` with probability `first_fraction` and from `second` otherwise, per
/// `(target, epoch)`; when the drawn sampler has nothing for the target, the other one is asked.
/// Used to mix retrieved templates with random ones of the same category while training.
pub struct Mixture {
    /// The sampler drawn with probability `first_fraction`.
    pub first: Box<dyn TemplateSampler>,
    /// The sampler drawn otherwise.
    pub second: Box<dyn TemplateSampler>,
    /// Probability of drawing from `first`, in `[0, 1]`.
    pub first_fraction: f64,
    /// Seeds the choice between the two.
    pub seed: u64,
}

impl TemplateSampler for Mixture {
    fn choose(&self, target: &ShapeKey, pool: &TemplatePool, epoch: u64) -> Option<usize> {
        let mut rng =
            ChaCha8Rng::seed_from_u64(derive_seed(&[self.seed, epoch, target.stable_hash(), TEMPLATE_SALT ^ 1]));
        let (a, b) = if rng.random_bool(self.first_fraction.clamp(0.0, 1.0)) {
            (&self.first, &self.second)
        } else {
            (&self.second, &self.first)
        };
        a.choose(target, pool, epoch).or_else(|| b.choose(target, pool, epoch))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pool() -> TemplatePool {
        let mut keys = Vec::new();
        for i in 0..4 {
            keys.push(ShapeKey::new(Category::Chair, format!("ch{i}")));
        }
        keys.push(ShapeKey::new(Category::Car, "car0"));
        keys.push(ShapeKey::new(Category::Sofa, "so0"));
        TemplatePool::new(keys)
    }

    #[test]
    fn random_same_category_excludes_the_target_and_varies_by_epoch() {
        let pool = pool();
        let sampler = RandomSameCategory { seed: 7 };
        let target = ShapeKey::new(Category::Chair, "ch2");
        let mut seen = std::collections::BTreeSet::new();
        for epoch in 0..200 {
            let i = sampler.choose(&target, &pool, epoch).unwrap();
            let k = &pool.keys()[i];
            assert_eq!(k.category, Category::Chair);
            assert_ne!(k, &target, "a template other than the target exists");
            assert_eq!(sampler.choose(&target, &pool, epoch), Some(i), "deterministic");
            seen.insert(k.id.clone());
        }
        // The three other chairs all come up in 200 draws (chance of missing one: 3 (2/3)^200).
        assert_eq!(seen.len(), 3, "{seen:?}");
        // A target outside the pool can draw any shape of its category.
        let outside = ShapeKey::new(Category::Chair, "test-only");
        let picks: std::collections::BTreeSet<usize> =
            (0..200).filter_map(|e| sampler.choose(&outside, &pool, e)).collect();
        assert_eq!(picks.len(), 4);
        // Sole shape of its category: itself; empty category: none.
        let car = ShapeKey::new(Category::Car, "car0");
        assert_eq!(sampler.choose(&car, &pool, 0), pool.position(&car));
        assert_eq!(sampler.choose(&ShapeKey::new(Category::Bench, "b"), &pool, 0), None);
    }

    #[test]
    fn mixture_draws_each_sampler_at_its_fraction_and_falls_back() {
        let pool = pool();
        let target = ShapeKey::new(Category::Chair, "ch0");
        let listed = ShapeKey::new(Category::Chair, "ch3");
        let table = PairsTable::new(0, HashMap::from([(target.clone(), vec![listed.clone()])]));
        let mix = Mixture {
            first: Box::new(table),
            second: Box::new(RandomSameCategory { seed: 1 }),
            first_fraction: 0.75,
            seed: 2,
        };
        let from_table = (0..4000).filter(|&e| mix.choose(&target, &pool, e) == pool.position(&listed)).count();
        // ch3 comes from the table (3/4) or from the random draw among 3 chairs (1/4 * 1/3): 5/6.
        let expect = 4000.0 * 5.0 / 6.0;
        assert!((from_table as f64 - expect).abs() < 80.0, "{from_table} vs {expect}");
        assert_eq!(mix.choose(&target, &pool, 9), mix.choose(&target, &pool, 9));
        // A target the table does not list always gets the random draw.
        let other = ShapeKey::new(Category::Chair, "ch1");
        assert!((0..50).all(|e| mix.choose(&other, &pool, e).is_some_and(|i| pool.keys()[i] != other)));
    }

    #[test]
    fn pairs_table_draws_listed_candidates_present_in_the_pool() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("pairs.txt");
        std::fs::write(&p, "# target template\nchair t chair ch1\n03001627 t 03001627 ch3\nchair t chair gone\n")
            .unwrap();
        let table = PairsTable::read(&p, 1).unwrap();
        let pool = pool();
        let target = ShapeKey::new(Category::Chair, "t");
        assert_eq!(table.candidates(&target).len(), 3);
        let picks: std::collections::BTreeSet<String> =
            (0..100).map(|e| pool.keys()[table.choose(&target, &pool, e).unwrap()].id.clone()).collect();
        assert_eq!(picks.into_iter().collect::<Vec<_>>(), ["ch1", "ch3"]);
        assert_eq!(table.choose(&ShapeKey::new(Category::Chair, "unlisted"), &pool, 0), None);

        std::fs::write(&p, "chair t chair\n").unwrap();
        let e = PairsTable::read(&p, 1).unwrap_err().to_string();
        assert!(e.contains("pairs.txt") && e.contains("line 1"), "{e}");
    }
}
