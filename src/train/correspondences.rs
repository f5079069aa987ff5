//! The paper's EMD training loss needs, per (template, target) pair, the exact EMD matching of
//! the undeformed template's points to the target's: computed the first time a pair is drawn
//! and kept on disk, so later epochs (and later runs on the same cache) only read it.

use std::path::{Path, PathBuf};

use burn::prelude::*;
use rayon::prelude::*;

use crate::data::batch::ShapeViewBatch;
use crate::data::cache::ShapeCache;
use crate::data::{FNV_OFFSET, ShapeKey, fnv1a};
use crate::geometry::vec3s_from_flat;
use crate::ops::emd::EmdCorrespondence;
use crate::ops::host::read_vec;
use crate::progress::Progress;
use crate::{Error, Result};

/// Exact EMD matchings between training templates and targets, one `.npy` per pair under `dir`
/// (`TEMPLATE_SYNSET/TEMPLATE_ID/TARGET_SYNSET-TARGET_ID.npy`).
#[derive(Debug, Clone, PartialEq)]
pub struct CorrespondenceStore {
    dir: PathBuf,
}

impl CorrespondenceStore {
    /// A store of the matchings under `dir`.
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        CorrespondenceStore { dir: dir.into() }
    }

    /// The store inside a cache: its matchings are between that cache's sparse points. The
    /// folder is named after the cache's settings (`emd-exact-HASH`), so a cache rebuilt with
    /// other points never reuses matchings solved for the old ones.
    pub fn in_cache(cache: &ShapeCache) -> Result<Self> {
        let settings = serde_json::to_vec(cache.config())
            .map_err(|e| Error::InvalidArgument(format!("cannot serialize the cache settings: {e}")))?;
        let hash = fnv1a(FNV_OFFSET, &settings);
        Ok(Self::new(cache.dir().join("correspondences").join(format!("emd-exact-{hash:016x}"))))
    }

    /// The store's folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Where the matching of `template` to `target` is kept.
    pub fn path(&self, template: &ShapeKey, target: &ShapeKey) -> PathBuf {
        self.dir.join(template.category.synset()).join(&template.id).join(format!(
            "{}-{}.npy",
            target.category.synset(),
            target.id
        ))
    }

    /// The matching of each item's template points to its target points, as
    /// [`emd_loss`](crate::ops::emd::emd_loss) takes it. Missing pairs are solved in parallel
    /// and written; a cached file that cannot be used (corrupt, another size) is solved again
    /// and replaced, with a warning.
    ///
    /// # Shapes
    /// - `batch.template_points` and `batch.target_points`: `[B, N, 3]` (equal `N`)
    /// - output: `[B, N]` on the batch's device
    ///
    /// # Errors
    /// Clouds of unequal size, non-finite points, or a file that cannot be written.
    pub fn matchings(&self, batch: &ShapeViewBatch, progress: &dyn Progress) -> Result<Tensor<2, Int>> {
        const OP: &str = "CorrespondenceStore::matchings";
        let [b, n, _] = batch.template_points.dims();
        let [tb, m, _] = batch.target_points.dims();
        if tb != b || m != n {
            return Err(Error::shape(
                OP,
                format!(
                    "an EMD matching pairs equal clouds: templates [{b}, {n}, 3] against targets [{tb}, {m}, 3] \
                     (prepare the cache with equal sparse point counts)"
                ),
            ));
        }
        let templates: Vec<f32> = read_vec(OP, batch.template_points.clone())?;
        let targets: Vec<f32> = read_vec(OP, batch.target_points.clone())?;
        let items: Vec<EmdCorrespondence> = (0..b)
            .into_par_iter()
            .map(|i| {
                let template = vec3s_from_flat(&templates[i * n * 3..(i + 1) * n * 3]);
                let target = vec3s_from_flat(&targets[i * n * 3..(i + 1) * n * 3]);
                let path = self.path(&batch.templates[i], &batch.targets[i]);
                if let Some(parent) = path.parent() {
                    std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
                }
                match EmdCorrespondence::load_or_compute(&path, &template, &target) {
                    Err(e) if path.exists() => {
                        progress.warn(&format!("{e}; solving the matching again"));
                        let c = EmdCorrespondence::compute(&template, &target)?;
                        c.save(&path)?;
                        Ok(c)
                    }
                    other => other,
                }
            })
            .collect::<Result<_>>()?;
        EmdCorrespondence::batch_tensor(&items, &batch.template_points.device())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Category;
    use crate::progress::NoProgress;

    fn batch(template: &[[f32; 3]], target: &[[f32; 3]], device: &Device) -> ShapeViewBatch {
        let n = template.len();
        let cloud =
            |p: &[[f32; 3]]| Tensor::<3>::from_data(TensorData::new(p.as_flattened().to_vec(), [1, n, 3]), device);
        ShapeViewBatch {
            images: Tensor::zeros([1, 3, 2, 2], device),
            template_voxels: Tensor::zeros([1, 1, 2, 2, 2], device),
            template_points: cloud(template),
            template_basis: Tensor::zeros([1, n, 1], device),
            target_points: cloud(target),
            categories: Tensor::zeros([1], device),
            targets: vec![ShapeKey::new(Category::Chair, "target")],
            templates: vec![ShapeKey::new(Category::Chair, "template")],
            views: vec![0],
        }
    }

    /// Three points on a line shifted by a little: the optimal matching pairs each with its
    /// shifted copy, whatever order the target lists them in. The second call reads the file,
    /// and a corrupt file is solved again.
    #[test]
    fn solves_once_then_reads_and_repairs_a_corrupt_file() {
        let device = Device::flex();
        let dir = tempfile::tempdir().unwrap();
        let store = CorrespondenceStore::new(dir.path());
        let template = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
        let target = [[2.1, 0.0, 0.0], [0.1, 0.0, 0.0], [1.1, 0.0, 0.0]];
        let b = batch(&template, &target, &device);
        let expected = vec![1i64, 2, 0];
        let got: Vec<i64> = read_vec("test", store.matchings(&b, &NoProgress).unwrap()).unwrap();
        assert_eq!(got, expected);
        let path = store.path(&b.templates[0], &b.targets[0]);
        assert_eq!(EmdCorrespondence::load(&path).unwrap().matching(), &[1, 2, 0]);

        std::fs::write(&path, b"not an npy").unwrap();
        let got: Vec<i64> = read_vec("test", store.matchings(&b, &NoProgress).unwrap()).unwrap();
        assert_eq!(got, expected);
        assert_eq!(EmdCorrespondence::load(&path).unwrap().matching(), &[1, 2, 0]);
    }

    #[test]
    fn unequal_clouds_are_refused() {
        let device = Device::flex();
        let store = CorrespondenceStore::new("/nonexistent");
        let mut b = batch(&[[0.0; 3], [1.0; 3]], &[[0.0; 3], [1.0; 3]], &device);
        b.target_points = Tensor::zeros([1, 3, 3], &device);
        let e = store.matchings(&b, &NoProgress).unwrap_err().to_string();
        assert!(e.contains("[1, 2, 3] against targets [1, 3, 3]"), "{e}");
    }
}
