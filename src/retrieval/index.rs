//! The shape index: one key per shape, the normalized mean of its views' embeddings.
//!
//! On disk, beside the checkpoint, two files written atomically:
//! - `retrieval_index.bpk`: the keys, float32 `[shapes, dim]` in index order, as the tensor
//!   `keys` of a burnpack file (burn-store);
//! - `retrieval_index.json`: `{"format": "deformnet-retrieval-index", "version": 2, "dim",
//!   "count", "config": <EmbeddingNetConfig>, "shapes": [[synset, id], ...]}` in key order.
//!
//! Version 1 indexes (keys in `retrieval_index.npy`) still load. Keys are searched as host
//! data, so an index loads the same whatever backend the embedding network runs on.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use burn::module::Param;
use burn::prelude::*;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::data::{Category, ShapeKey};
use crate::model::embedding::EmbeddingNetConfig;
use crate::{Error, Result};

/// File name of the index's keys (burnpack) in its folder.
pub const INDEX_KEYS_FILE: &str = "retrieval_index.bpk";
/// File name of the index's metadata (JSON) in its folder.
pub const INDEX_META_FILE: &str = "retrieval_index.json";
/// Where version 1 kept the keys.
const LEGACY_KEYS_FILE: &str = "retrieval_index.npy";
const FORMAT: &str = "deformnet-retrieval-index";
const VERSION: u32 = 2;

/// The keys as a module, so that burn-store writes and checks them.
#[derive(Module, Debug)]
struct StoredKeys {
    keys: Param<Tensor<2>>,
}

/// One retrieved shape.
#[derive(Debug, Clone, PartialEq)]
pub struct Hit {
    /// The shape.
    pub key: ShapeKey,
    /// Euclidean distance between the unit query and the unit key, in [0, 2].
    pub distance: f32,
}

/// What to search for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Search<'a> {
    /// How many shapes to return at most.
    pub k: usize,
    /// Only shapes of this category.
    pub category: Option<Category>,
    /// Never this shape (the target itself at training time).
    pub exclude: Option<&'a ShapeKey>,
}

impl Search<'_> {
    /// The `k` nearest shapes of any category.
    pub fn top(k: usize) -> Self {
        Search { k, category: None, exclude: None }
    }
}

/// The answer to a query: the category (given, or the majority of the hits) and the hits.
#[derive(Debug, Clone, PartialEq)]
pub struct Retrieved {
    /// The given category, or the majority category of the hits.
    pub category: Category,
    /// The nearest shapes, nearest first.
    pub hits: Vec<Hit>,
}

/// The shape index: one unit key per shape, searched by Euclidean distance.
#[derive(Debug, Clone)]
pub struct RetrievalIndex {
    config: EmbeddingNetConfig,
    keys: Vec<f32>,
    shapes: Vec<ShapeKey>,
}

#[derive(Serialize, Deserialize)]
struct Meta {
    format: String,
    version: u32,
    dim: usize,
    count: usize,
    config: EmbeddingNetConfig,
    shapes: Vec<[String; 2]>,
}

impl RetrievalIndex {
    /// Keys from each shape's view embeddings (`views * dim` values, row-major).
    pub fn from_view_embeddings(config: EmbeddingNetConfig, shapes: Vec<(ShapeKey, Vec<f32>)>) -> Result<Self> {
        let dim = config.dim;
        let mut seen = HashSet::new();
        let mut keys = Vec::with_capacity(shapes.len() * dim);
        let mut ids = Vec::with_capacity(shapes.len());
        for (key, views) in shapes {
            if views.is_empty() || views.len() % dim != 0 {
                return Err(Error::shape(
                    "retrieval index",
                    format!("{key}: {} values, not views x {dim}", views.len()),
                ));
            }
            if !seen.insert(key.clone()) {
                return Err(Error::InvalidArgument(format!("shape {key} given twice to the retrieval index")));
            }
            let mut mean = vec![0.0f32; dim];
            for v in views.chunks_exact(dim) {
                mean.iter_mut().zip(v).for_each(|(m, x)| *m += x);
            }
            keys.extend(normalized(&mean));
            ids.push(key);
        }
        Ok(RetrievalIndex { config, keys, shapes: ids })
    }

    /// The embedding network's config the keys come from.
    pub fn config(&self) -> &EmbeddingNetConfig {
        &self.config
    }

    /// Key dimension D.
    pub fn dim(&self) -> usize {
        self.config.dim
    }

    /// Number of shapes.
    pub fn len(&self) -> usize {
        self.shapes.len()
    }

    /// Whether the index holds no shape.
    pub fn is_empty(&self) -> bool {
        self.shapes.is_empty()
    }

    /// The shapes, in key order.
    pub fn shapes(&self) -> &[ShapeKey] {
        &self.shapes
    }

    /// The unit key of shape `i`.
    pub fn key(&self, i: usize) -> &[f32] {
        &self.keys[i * self.dim()..(i + 1) * self.dim()]
    }

    /// The `search.k` nearest shapes to `embedding` (normalized here), nearest first; ties
    /// go to the lower index.
    pub fn search(&self, embedding: &[f32], search: &Search) -> Result<Vec<Hit>> {
        let dim = self.dim();
        if embedding.len() != dim {
            return Err(Error::shape(
                "retrieval search",
                format!("query has {} values, index keys {dim}", embedding.len()),
            ));
        }
        let q = normalized(embedding);
        let keep = |i: usize| {
            let s = &self.shapes[i];
            search.category.is_none_or(|c| s.category == c) && search.exclude != Some(s)
        };
        const CHUNK: usize = 2048;
        let mut scored: Vec<(f32, usize)> = self
            .keys
            .par_chunks(CHUNK * dim)
            .enumerate()
            .flat_map_iter(|(c, block)| {
                let (q, keep) = (&q, &keep);
                block.chunks_exact(dim).enumerate().filter_map(move |(j, key)| {
                    let i = c * CHUNK + j;
                    keep(i).then(|| (dot(q, key), i))
                })
            })
            .collect();
        let better = |a: &(f32, usize), b: &(f32, usize)| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1));
        let k = search.k.min(scored.len());
        if k < scored.len() && k > 0 {
            scored.select_nth_unstable_by(k - 1, better);
        }
        scored.truncate(k);
        scored.sort_unstable_by(better);
        Ok(scored
            .into_iter()
            .map(|(s, i)| Hit { key: self.shapes[i].clone(), distance: (2.0 - 2.0 * s).max(0.0).sqrt() })
            .collect())
    }

    /// The top `k` shapes of `category`, or, without one, the top `k` overall and the majority
    /// category among them (a tie goes to the category of the nearer hit).
    pub fn query(&self, embedding: &[f32], category: Option<Category>, k: usize) -> Result<Retrieved> {
        if k == 0 {
            return Err(Error::InvalidArgument("k must be at least 1".into()));
        }
        let hits = self.search(embedding, &Search { k, category, exclude: None })?;
        let category = match category {
            Some(c) => c,
            None => majority(&hits).ok_or_else(|| Error::InvalidArgument("the retrieval index is empty".into()))?,
        };
        Ok(Retrieved { category, hits })
    }

    /// The keys file in `dir`.
    pub fn keys_path(dir: &Path) -> PathBuf {
        dir.join(INDEX_KEYS_FILE)
    }

    /// The metadata file in `dir`.
    pub fn meta_path(dir: &Path) -> PathBuf {
        dir.join(INDEX_META_FILE)
    }

    /// Writes the two files into `dir` (keys first; the metadata, written last, names the count
    /// and the version), then removes a version 1 key file left there.
    pub fn save(&self, dir: impl AsRef<Path>) -> Result<()> {
        let dir = dir.as_ref();
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let data = TensorData::new(self.keys.clone(), [self.len(), self.dim()]);
        let stored = StoredKeys { keys: Param::from_tensor(Tensor::from_data(data, &Device::flex())) };
        super::embed::save_module_atomic(stored, &Self::keys_path(dir))?;
        let meta = Meta {
            format: FORMAT.into(),
            version: VERSION,
            dim: self.dim(),
            count: self.len(),
            config: self.config.clone(),
            shapes: self.shapes.iter().map(|k| [k.category.synset().to_string(), k.id.clone()]).collect(),
        };
        let path = Self::meta_path(dir);
        let text = serde_json::to_string_pretty(&meta).map_err(|e| Error::format(&path, e.to_string()))?;
        crate::io::write_atomic_bytes(path, text.as_bytes())?;
        let legacy = dir.join(LEGACY_KEYS_FILE);
        match std::fs::remove_file(&legacy) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(Error::io(&legacy, e)),
            _ => Ok(()),
        }
    }

    /// Reads an index saved by `save` (version 1 or 2) from `dir`.
    pub fn load(dir: impl AsRef<Path>) -> Result<Self> {
        let dir = dir.as_ref();
        let meta_path = Self::meta_path(dir);
        let meta: Meta = crate::io::read_json(&meta_path, "a retrieval index description")?;
        if meta.format != FORMAT || !(1..=VERSION).contains(&meta.version) || meta.dim != meta.config.dim {
            return Err(Error::format(
                &meta_path,
                format!(
                    "expected {FORMAT} version 1 to {VERSION} with dim = config.dim, got {} {}",
                    meta.format, meta.version
                ),
            ));
        }
        if meta.shapes.len() != meta.count {
            return Err(Error::format(
                &meta_path,
                format!("count {} but {} shapes listed", meta.count, meta.shapes.len()),
            ));
        }
        let keys = if meta.version == 1 { read_legacy_keys(dir, &meta)? } else { read_keys(dir, &meta)? };
        let shapes = meta
            .shapes
            .iter()
            .map(|[synset, id]| {
                let c = Category::from_synset(synset)
                    .ok_or_else(|| Error::format(&meta_path, format!("unknown synset {synset:?}")))?;
                Ok(ShapeKey::new(c, id.clone()))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(RetrievalIndex { config: meta.config, keys, shapes })
    }
}

/// The burnpack keys of a version 2 index; burn-store checks the shape against the metadata.
fn read_keys(dir: &Path, meta: &Meta) -> Result<Vec<f32>> {
    let path = RetrievalIndex::keys_path(dir);
    let device = Device::flex();
    let empty = StoredKeys { keys: Param::from_tensor(Tensor::zeros([meta.count, meta.dim], &device)) };
    let stored = empty
        .try_load_file(&path)
        .map_err(|e| Error::format(&path, format!("cannot read {} keys of dim {}: {e}", meta.count, meta.dim)))?;
    stored
        .keys
        .val()
        .into_data()
        .try_to_vec::<f32>()
        .map_err(|e| Error::format(&path, format!("keys are not float32: {e:?}")))
}

fn read_legacy_keys(dir: &Path, meta: &Meta) -> Result<Vec<f32>> {
    let path = dir.join(LEGACY_KEYS_FILE);
    let keys = crate::io::read_npy_f32(&path)?;
    if keys.shape != [meta.count, meta.dim] {
        return Err(Error::format(
            &path,
            format!("keys of shape {:?}, but the index lists {} shapes of dim {}", keys.shape, meta.count, meta.dim),
        ));
    }
    Ok(keys.data)
}

fn majority(hits: &[Hit]) -> Option<Category> {
    let mut counts = [0usize; 5];
    hits.iter().for_each(|h| counts[h.key.category.index()] += 1);
    let best = *counts.iter().max()?;
    hits.iter().map(|h| h.key.category).find(|c| counts[c.index()] == best)
}

/// Dot product in eight independent lanes, which the compiler vectorizes.
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ca.zip(cb) {
        // Fixed-size arrays: no bounds checks, so the lanes vectorize even at low opt-levels.
        let (x, y): (&[f32; 8], &[f32; 8]) = (x.try_into().expect("8 lanes"), y.try_into().expect("8 lanes"));
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    acc.iter().sum::<f32>() + tail
}

pub(crate) fn normalized(v: &[f32]) -> Vec<f32> {
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt().max(1e-12);
    v.iter().map(|x| x / n).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny_config() -> EmbeddingNetConfig {
        EmbeddingNetConfig::small().with_dim(3)
    }

    fn index() -> RetrievalIndex {
        let s = |c, id: &str, v: Vec<f32>| (ShapeKey::new(c, id), v);
        RetrievalIndex::from_view_embeddings(
            tiny_config(),
            vec![
                s(Category::Chair, "a", vec![1.0, 0.0, 0.0, 0.8, 0.6, 0.0]), // two views
                s(Category::Chair, "b", vec![0.0, 1.0, 0.0]),
                s(Category::Car, "c", vec![0.9, 0.1, 0.0]),
                s(Category::Car, "d", vec![0.0, 0.0, 2.0]),
            ],
        )
        .unwrap()
    }

    #[test]
    fn keys_are_normalized_view_means() {
        let idx = index();
        // mean of (1,0,0) and (0.8,0.6,0) is (0.9,0.3,0); unit: divide by sqrt(0.9).
        let n = 0.9f32.sqrt();
        for (a, b) in idx.key(0).iter().zip([0.9 / n, 0.3 / n, 0.0]) {
            assert!((a - b).abs() < 1e-6);
        }
        assert_eq!(idx.key(3), [0.0, 0.0, 1.0]);
    }

    #[test]
    fn search_ranks_by_distance_and_filters() {
        let idx = index();
        let q = [1.0, 0.0, 0.0];
        let hits = idx.search(&q, &Search::top(4)).unwrap();
        let ids: Vec<&str> = hits.iter().map(|h| h.key.id.as_str()).collect();
        // cosines: a 0.949, c 0.994, b 0, d 0; b before d (lower index) on the tie.
        assert_eq!(ids, ["c", "a", "b", "d"]);
        let cos_c = 0.9 / (0.82f32).sqrt();
        assert!((hits[0].distance - (2.0 - 2.0 * cos_c).sqrt()).abs() < 1e-5);
        assert!((hits[2].distance - 2f32.sqrt()).abs() < 1e-6);

        let chairs = idx.search(&q, &Search { k: 5, category: Some(Category::Chair), exclude: None }).unwrap();
        assert_eq!(chairs.iter().map(|h| h.key.id.as_str()).collect::<Vec<_>>(), ["a", "b"]);
        let a = ShapeKey::new(Category::Chair, "a");
        let no_a = idx.search(&q, &Search { k: 1, category: Some(Category::Chair), exclude: Some(&a) }).unwrap();
        assert_eq!(no_a[0].key.id, "b");

        // Top-3 overall: c (car), a, b (chairs): majority chair.
        let r = idx.query(&q, None, 3).unwrap();
        assert_eq!(r.category, Category::Chair);
        assert!(idx.search(&[1.0, 0.0], &Search::top(1)).is_err());
    }

    #[test]
    fn disk_round_trip_equals_the_in_memory_index() {
        let dir = tempfile::tempdir().unwrap();
        let idx = index();
        idx.save(dir.path()).unwrap();
        let back = RetrievalIndex::load(dir.path()).unwrap();
        assert_eq!(back.shapes(), idx.shapes());
        assert_eq!(back.keys, idx.keys);
        assert_eq!(back.config(), idx.config());
        let q = [0.3, 0.2, 0.9];
        assert_eq!(back.search(&q, &Search::top(4)).unwrap(), idx.search(&q, &Search::top(4)).unwrap());

        assert!(dir.path().join(INDEX_KEYS_FILE).is_file() && !dir.path().join(LEGACY_KEYS_FILE).exists());

        // Keys of another count than the metadata's: burn-store's shape check, naming the file.
        let other = RetrievalIndex::from_view_embeddings(
            tiny_config(),
            vec![(ShapeKey::new(Category::Car, "x"), vec![1.0, 0.0, 0.0])],
        )
        .unwrap();
        let elsewhere = tempfile::tempdir().unwrap();
        other.save(elsewhere.path()).unwrap();
        std::fs::copy(elsewhere.path().join(INDEX_KEYS_FILE), dir.path().join(INDEX_KEYS_FILE)).unwrap();
        let e = RetrievalIndex::load(dir.path()).unwrap_err().to_string();
        assert!(e.contains(INDEX_KEYS_FILE) && e.contains("4 keys of dim 3"), "{e}");
        std::fs::remove_file(dir.path().join(INDEX_KEYS_FILE)).unwrap();
        let e = RetrievalIndex::load(dir.path()).unwrap_err().to_string();
        assert!(e.contains(INDEX_KEYS_FILE), "{e}");

        std::fs::write(RetrievalIndex::meta_path(dir.path()), "{}").unwrap();
        let e = RetrievalIndex::load(dir.path()).unwrap_err().to_string();
        assert!(e.contains(INDEX_META_FILE), "{e}");
    }

    /// A version 1 index (keys in .npy, written here by hand as that version did) loads, and
    /// saving it again writes version 2 and removes the old key file.
    #[test]
    fn a_version_1_index_still_loads() {
        let dir = tempfile::tempdir().unwrap();
        let idx = index();
        crate::io::write_npy_f32(dir.path().join(LEGACY_KEYS_FILE), &[idx.len(), idx.dim()], &idx.keys).unwrap();
        let meta = serde_json::json!({
            "format": FORMAT, "version": 1, "dim": 3, "count": 4, "config": tiny_config(),
            "shapes": idx.shapes().iter().map(|k| [k.category.synset(), k.id.as_str()]).collect::<Vec<_>>(),
        });
        std::fs::write(RetrievalIndex::meta_path(dir.path()), meta.to_string()).unwrap();
        let back = RetrievalIndex::load(dir.path()).unwrap();
        assert_eq!((back.shapes(), &back.keys), (idx.shapes(), &idx.keys));
        back.save(dir.path()).unwrap();
        assert!(!dir.path().join(LEGACY_KEYS_FILE).exists());
        assert_eq!(RetrievalIndex::load(dir.path()).unwrap().keys, idx.keys);
    }
}
