//! A model bundle: everything a reconstruction needs, in one folder that loads on any backend.
//!
//! ```text
//! deformnet.json          BundleConfig: format version, network, template preparation, provenance
//! deformnet.bpk           DeformNet weights (burnpack), or deformnet.safetensors
//! embedding.json/.bpk     the retrieval embedding network
//! retrieval_index.*       the keys of the template library's shapes
//! templates/              the template library: ShapeNetCore.v1/ meshes and ShapeNetVox32/ grids
//! ```

use std::path::{Path, PathBuf};

use burn::module::Module;
use serde::{Deserialize, Serialize};

use crate::data::batch::ImageConfig;
use crate::data::cache::PrepareConfig;
use crate::data::{DatasetRoots, IndexOptions, ShapeIndex};
use crate::model::{DeformNet, DeformNetConfig};
use crate::progress::Progress;
use crate::retrieval::{EMBEDDING_CONFIG_FILE, EMBEDDING_WEIGHTS_FILE, RetrievalIndex};
use crate::train::deformnet::load_trained;
use crate::{Error, Result};

/// File name of the bundle's config (`BundleConfig`).
pub const BUNDLE_CONFIG_FILE: &str = "deformnet.json";
/// File name of the network's weights as burnpack.
pub const BUNDLE_WEIGHTS_FILE: &str = "deformnet.bpk";
/// The weights' name when the bundle was exported as safetensors.
pub const BUNDLE_SAFETENSORS_FILE: &str = "deformnet.safetensors";
/// Folder of the template library (meshes and voxel grids) in the bundle.
pub const TEMPLATES_DIR: &str = "templates";
/// Bumped when the bundle's files change meaning.
pub const BUNDLE_FORMAT_VERSION: u32 = 1;

/// How the network's weights are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WeightsFormat {
    /// burn's burnpack (`deformnet.bpk`).
    #[default]
    Burnpack,
    /// safetensors (`deformnet.safetensors`), readable outside burn; tensors named by module path.
    Safetensors,
}

impl WeightsFormat {
    /// The weights' file name in the bundle.
    pub fn file_name(self) -> &'static str {
        match self {
            WeightsFormat::Burnpack => BUNDLE_WEIGHTS_FILE,
            WeightsFormat::Safetensors => BUNDLE_SAFETENSORS_FILE,
        }
    }

    /// Writes `model`'s weights into `dir` in this format.
    pub fn save(self, model: &DeformNet, dir: &Path) -> Result<()> {
        use burn::store::{ModuleSnapshot, SafetensorsStore};
        let path = dir.join(self.file_name());
        let err = |e: String| Error::format(&path, format!("cannot write the weights: {e}"));
        match self {
            WeightsFormat::Burnpack => model.clone().save_file(&path).map_err(|e| err(e.to_string())),
            WeightsFormat::Safetensors => {
                let mut store = SafetensorsStore::from_file(path.clone());
                model.save_into(&mut store).map_err(|e| err(e.to_string()))
            }
        }
    }
}

/// How input images are normalized for the network, `(v / 255 - mean) / std` after compositing
/// over `background` (the training `ImageConfig`; its size is the model's `image_size`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImageNormalization {
    /// RGB colour the images are composited over.
    pub background: [u8; 3],
    /// Per-channel (RGB) mean subtracted, on the 0..1 scale.
    pub mean: [f32; 3],
    /// Per-channel (RGB) standard deviation divided by.
    pub std: [f32; 3],
}

impl Default for ImageNormalization {
    fn default() -> Self {
        let c = ImageConfig::default();
        ImageNormalization { background: c.background, mean: c.mean, std: c.std }
    }
}

impl ImageNormalization {
    /// The preprocessing of images of side `size`.
    pub fn config(&self, size: u32) -> ImageConfig {
        ImageConfig { size, background: self.background, mean: self.mean, std: self.std }
    }
}

/// The bundle's `deformnet.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BundleConfig {
    /// The bundle format, `BUNDLE_FORMAT_VERSION` when written by this build.
    pub format_version: u32,
    /// Format of the weights file (burnpack when absent).
    #[serde(default)]
    pub weights: WeightsFormat,
    /// The network's config.
    pub model: DeformNetConfig,
    /// The network's image preprocessing (the training default when absent).
    #[serde(default)]
    pub image: ImageNormalization,
    /// How the templates' points, voxels and lattices are computed (as the training cache did).
    pub prepare: PrepareConfig,
    /// Where the model came from: run folder, step, and what it was trained with.
    pub provenance: serde_json::Value,
}

impl BundleConfig {
    /// Reads and validates `deformnet.json` in `dir`.
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join(BUNDLE_CONFIG_FILE);
        let c: BundleConfig = crate::io::read_json(&path, "a DeformNet bundle")?;
        if c.format_version != BUNDLE_FORMAT_VERSION {
            return Err(Error::format(
                &path,
                format!("bundle format {} but this build reads format {BUNDLE_FORMAT_VERSION}", c.format_version),
            ));
        }
        c.model.validate().map_err(|e| e.in_file(&path))?;
        c.image.config(c.model.image_size() as u32).validate().map_err(|e| e.in_file(&path))?;
        c.prepare.validate().map_err(|e| e.in_file(&path))?;
        Ok(c)
    }

    /// The network with the bundle's weights on `device`.
    ///
    /// # Errors
    /// A weights file that is missing, truncated or made for another config (burn-store names
    /// the tensor that does not fit).
    pub fn load_model(&self, dir: &Path, device: &burn::tensor::Device) -> Result<DeformNet> {
        use burn::store::{ModuleSnapshot, SafetensorsStore};
        let path = dir.join(self.weights.file_name());
        let err = |e: String| Error::format(&path, format!("cannot load the weights for this config: {e}"));
        let model = self.model.init(device)?;
        match self.weights {
            WeightsFormat::Burnpack => model.try_load_file(&path).map_err(|e| err(e.to_string())),
            WeightsFormat::Safetensors => {
                if !path.is_file() {
                    return Err(err("the file does not exist".into()));
                }
                let mut model = model;
                let mut store = SafetensorsStore::from_file(path.clone());
                let applied = model.load_from(&mut store).map_err(|e| err(e.to_string()))?;
                if !applied.missing.is_empty() || !applied.errors.is_empty() {
                    let missing: Vec<&str> = applied.missing.iter().map(|(p, _)| p.as_str()).collect();
                    return Err(err(format!("missing tensors {missing:?}, errors {:?}", applied.errors)));
                }
                Ok(model)
            }
        }
    }

    /// The template library's roots inside the bundle.
    pub fn template_roots(dir: &Path) -> DatasetRoots {
        DatasetRoots { renderings: None, ..DatasetRoots::synthetic(dir.join(TEMPLATES_DIR)) }
    }
}

/// What [`export_bundle`] packs.
pub struct ExportSource<'a> {
    /// A `deformnet train` run, and its checkpoint (default: the best, else the newest).
    pub run: &'a Path,
    /// The checkpoint's step; `None`: the best, else the newest.
    pub step: Option<u64>,
    /// The retrieval run (embedding network and the index of the train split).
    pub retrieval: &'a Path,
    /// The dataset the templates come from (with meshes and voxels).
    pub dataset: &'a DatasetRoots,
    /// The cache settings the model was trained with.
    pub prepare: &'a PrepareConfig,
    /// Templates per category kept (the index's shapes, in its order); `None`: all.
    pub per_category: Option<usize>,
    /// Format of the exported weights.
    pub weights: WeightsFormat,
}

/// Writes a bundle into `out` (created; refused when it already holds one). The library is
/// the retrieval index's shapes (at most `per_category` of each category), their meshes and
/// grids copied from the dataset, and the index restricted to them.
pub fn export_bundle(source: &ExportSource, out: &Path, progress: &dyn Progress) -> Result<BundleConfig> {
    if out.join(BUNDLE_CONFIG_FILE).exists() {
        return Err(Error::InvalidArgument(format!("{} already holds a bundle; choose another folder", out.display())));
    }
    let device = burn::tensor::Device::flex();
    let (model, train_config, step) = load_trained(source.run, source.step, &device)?;
    let index = RetrievalIndex::load(source.retrieval)?;
    let options = IndexOptions { require_voxels: true, ..IndexOptions::default() };
    let shapes = ShapeIndex::scan(source.dataset, &options, progress)?;

    let mut kept = Vec::new();
    let mut counts = [0usize; 5];
    for (i, key) in index.shapes().iter().enumerate() {
        let c = key.category.index();
        if source.per_category.is_some_and(|n| counts[c] >= n) {
            continue;
        }
        let Some(record) = shapes.records().iter().find(|r| &r.key == key) else { continue };
        counts[c] += 1;
        kept.push((record, index.key(i).to_vec()));
    }
    if kept.is_empty() {
        return Err(Error::InvalidArgument("none of the index's shapes has a mesh and voxels in the dataset".into()));
    }

    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let roots = BundleConfig::template_roots(out);
    progress.start("templates", kept.len() as u64);
    for (record, _) in &kept {
        let copy = |from: Option<&PathBuf>, to: Option<PathBuf>| -> Result<()> {
            let (Some(from), Some(to)) = (from, to) else { return Ok(()) };
            if let Some(dir) = to.parent() {
                std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
            }
            std::fs::copy(from, &to).map(|_| ()).map_err(|e| Error::io(from, e))
        };
        copy(record.mesh.as_ref(), roots.mesh_path(&record.key))?;
        copy(record.voxels.as_ref(), roots.voxel_path(&record.key))?;
        progress.advance(1);
    }
    progress.finish();
    let keys: Vec<_> = kept.iter().map(|(r, k)| (r.key.clone(), k.clone())).collect();
    RetrievalIndex::from_view_embeddings(index.config().clone(), keys)?.save(out)?;
    for name in [EMBEDDING_CONFIG_FILE, EMBEDDING_WEIGHTS_FILE] {
        let from = source.retrieval.join(name);
        std::fs::copy(&from, out.join(name)).map_err(|e| Error::io(&from, e))?;
    }
    source.weights.save(&model, out)?;
    let config = BundleConfig {
        format_version: BUNDLE_FORMAT_VERSION,
        weights: source.weights,
        image: ImageNormalization::default(),
        model: train_config.model.clone(),
        prepare: source.prepare.clone(),
        provenance: serde_json::json!({
            "run": source.run.display().to_string(),
            "step": step,
            "templates": train_config.templates,
            "retrieval": source.retrieval.display().to_string(),
            "library_shapes": kept.len(),
        }),
    };
    let json = serde_json::to_vec_pretty(&config).map_err(|e| Error::InvalidArgument(e.to_string()))?;
    crate::io::write_atomic_bytes(out.join(BUNDLE_CONFIG_FILE), &json)?;
    Ok(config)
}
