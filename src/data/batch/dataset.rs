//! Training items: a view of a target shape with its template, read from the cache.

use std::collections::HashSet;
use std::sync::{Arc, Mutex};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::image::{ImageConfig, load_view_image};
use super::template::{TemplatePool, TemplateSampler};
use crate::data::cache::{CachedShape, SampleSet, ShapeCache};
use crate::data::key::derive_seed;
use crate::data::{RenderingSet, ShapeKey, ShapeRecord, Skipped};
use crate::progress::Progress;
use crate::{Error, Result};

const VIEW_SALT: u64 = 0x71e3_0c2b;

/// What a [`ShapeViewDataset`] item contains besides the cache's arrays.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DatasetConfig {
    /// How renderings become input images.
    pub image: ImageConfig,
    /// Ground truth from the dense cloud instead of the sparse one.
    pub dense_targets: bool,
    /// Seeds the view drawn per shape and epoch.
    pub seed: u64,
}

/// One training example: a view of a target shape and the template to deform into it.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeViewItem {
    /// The target shape.
    pub target: ShapeKey,
    /// Index of the view in the shape's `renderings.txt`.
    pub view: usize,
    /// The template shape.
    pub template: ShapeKey,
    /// `[3 * size * size]` CHW, normalized (see [`ImageConfig`]).
    pub image: Vec<f32>,
    /// Side of `image`, in pixels.
    pub image_size: u32,
    /// `[R^3]` 0/1 occupancy of the template, `[ix, iy, iz]`.
    pub template_voxels: Vec<f32>,
    /// Side `R` of the template grid.
    pub voxel_resolution: usize,
    /// `[S * 3]`.
    pub template_points: Vec<f32>,
    /// `[S * C]`, row-major.
    pub template_basis: Vec<f32>,
    /// Lattice control points `C` per basis row.
    pub control_points: usize,
    /// `[M * 3]` ground truth surface samples of the target.
    pub target_points: Vec<f32>,
}

struct Target {
    key: ShapeKey,
    renderings: RenderingSet,
}

/// Target shapes with renderings, read from the cache one item at a time (nothing is kept
/// in memory but the file lists). Items are deterministic in `(index, epoch)`.
pub struct ShapeViewDataset {
    targets: Vec<Target>,
    pool: TemplatePool,
    sampler: Box<dyn TemplateSampler>,
    cache: ShapeCache,
    config: DatasetConfig,
    progress: Arc<dyn Progress + Send + Sync>,
    warned: Mutex<HashSet<String>>,
}

impl ShapeViewDataset {
    /// Targets are the given records that have renderings and a valid cache file; the
    /// others are returned as skipped (with the reason). Warnings met while loading
    /// (resized or unreadable images) go to `progress`, once per file.
    pub fn new(
        records: &[&ShapeRecord],
        cache: ShapeCache,
        pool: TemplatePool,
        sampler: Box<dyn TemplateSampler>,
        config: DatasetConfig,
        progress: Arc<dyn Progress + Send + Sync>,
    ) -> Result<(Self, Vec<Skipped>)> {
        config.image.validate()?;
        let checked: Vec<std::result::Result<Target, Skipped>> = records
            .par_iter()
            .map(|r| {
                let Some(renderings) = r.renderings.clone() else {
                    let why = r.problems.first().cloned().unwrap_or_else(|| "no rendering folder".into());
                    return Err(Skipped::new(r.key.clone(), format!("no usable renderings: {why}")));
                };
                if let Err(e) = CachedShape::check(&cache.entry_path(&r.key), cache.config()) {
                    return Err(Skipped::new(
                        r.key.clone(),
                        format!("not in the cache (prepare the cache first): {e}"),
                    ));
                }
                Ok(Target { key: r.key.clone(), renderings })
            })
            .collect();
        let mut targets = Vec::new();
        let mut skipped = Vec::new();
        for c in checked {
            match c {
                Ok(t) => targets.push(t),
                Err(s) => skipped.push(s),
            }
        }
        Ok((
            ShapeViewDataset { targets, pool, sampler, cache, config, progress, warned: Mutex::new(HashSet::new()) },
            skipped,
        ))
    }

    /// The same targets with another template sampler (e.g. one built from this dataset's images).
    pub fn with_sampler(mut self, sampler: Box<dyn TemplateSampler>) -> Self {
        self.sampler = sampler;
        self
    }

    /// Number of items (target shapes).
    pub fn len(&self) -> usize {
        self.targets.len()
    }

    /// Whether there is no item.
    pub fn is_empty(&self) -> bool {
        self.targets.is_empty()
    }

    /// The target shapes, in item order.
    pub fn keys(&self) -> impl Iterator<Item = &ShapeKey> {
        self.targets.iter().map(|t| &t.key)
    }

    /// The target shape of item `index`.
    pub fn key(&self, index: usize) -> Option<&ShapeKey> {
        self.targets.get(index).map(|t| &t.key)
    }

    /// The template pool.
    pub fn pool(&self) -> &TemplatePool {
        &self.pool
    }

    /// The preprocessing cache.
    pub fn cache(&self) -> &ShapeCache {
        &self.cache
    }

    /// The dataset's configuration.
    pub fn config(&self) -> &DatasetConfig {
        &self.config
    }

    /// The view drawn for target `index` in `epoch` (before any fallback to another view).
    pub fn drawn_view(&self, index: usize, epoch: u64) -> Option<usize> {
        let t = self.targets.get(index)?;
        let mut rng =
            ChaCha8Rng::seed_from_u64(derive_seed(&[self.config.seed, epoch, t.key.stable_hash(), VIEW_SALT]));
        Some(rng.random_range(0..t.renderings.len()))
    }

    /// View `view` of target `index` preprocessed with `config` (another network's input size,
    /// say), without the item's other arrays.
    pub fn view_image(&self, index: usize, view: usize, config: &ImageConfig) -> Result<Vec<f32>> {
        let t = self.targets.get(index).ok_or_else(|| {
            Error::InvalidArgument(format!("item {index} out of range for a dataset of {} shapes", self.targets.len()))
        })?;
        let path = t.renderings.image_path(view).ok_or_else(|| {
            Error::InvalidArgument(format!("{} has no view {view} ({} views)", t.key, t.renderings.len()))
        })?;
        Ok(load_view_image(&path, config)?.0)
    }

    /// The image file of view `view` of target `index`.
    pub fn view_path(&self, index: usize, view: usize) -> Option<std::path::PathBuf> {
        self.targets.get(index)?.renderings.image_path(view)
    }

    /// The camera of view `view` of target `index` (from its `rendering_metadata.txt`).
    pub fn view_params(&self, index: usize, view: usize) -> Option<crate::render::ViewParams> {
        self.targets.get(index)?.renderings.views().get(view).copied()
    }

    /// Loads item `index` for `epoch`: the drawn view (the next readable one if its image
    /// cannot be decoded), the sampler's template and the cached arrays.
    pub fn get(&self, index: usize, epoch: u64) -> Result<ShapeViewItem> {
        let t = self.targets.get(index).ok_or_else(|| {
            Error::InvalidArgument(format!("item {index} out of range for a dataset of {} shapes", self.targets.len()))
        })?;
        let first = self.drawn_view(index, epoch).unwrap_or(0);
        let n = t.renderings.len();
        let mut image = None;
        let mut last_error = None;
        for k in 0..n {
            let v = (first + k) % n;
            let Some(path) = t.renderings.image_path(v) else { continue };
            match load_view_image(&path, &self.config.image) {
                Ok((pixels, warning)) => {
                    if let Some(w) = warning {
                        self.warn_once(&path.display().to_string(), &w);
                    }
                    image = Some((v, pixels));
                    break;
                }
                Err(e) => {
                    self.warn_once(&path.display().to_string(), &format!("skipped view: {e}"));
                    last_error = Some(e);
                }
            }
        }
        let Some((view, pixels)) = image else {
            return Err(last_error.unwrap_or_else(|| Error::InvalidArgument(format!("{} has no views", t.key))));
        };

        let template_index = self.sampler.choose(&t.key, &self.pool, epoch).ok_or_else(|| {
            Error::InvalidArgument(format!("no template for {} in a pool of {} shapes", t.key, self.pool.len()))
        })?;
        let template = self.pool.keys().get(template_index).cloned().ok_or_else(|| {
            Error::InvalidArgument(format!("template sampler returned {template_index}, pool has {}", self.pool.len()))
        })?;
        let arrays = self.cache.read_template(&template)?;
        let set = if self.config.dense_targets { SampleSet::Dense } else { SampleSet::Sparse };
        let target_points = self.cache.read_points(&t.key, set)?;
        let config = self.cache.config();
        Ok(ShapeViewItem {
            target: t.key.clone(),
            view,
            template,
            image: pixels,
            image_size: self.config.image.size,
            template_voxels: arrays.voxels,
            voxel_resolution: config.voxel_resolution,
            template_points: arrays.points,
            template_basis: arrays.ffd_basis,
            control_points: config.control_points(),
            target_points,
        })
    }

    fn warn_once(&self, file: &str, message: &str) {
        let first = self.warned.lock().unwrap_or_else(|p| p.into_inner()).insert(file.to_string());
        if first {
            self.progress.warn(message);
        }
    }

    pub(crate) fn progress(&self) -> &dyn Progress {
        &*self.progress
    }
}
