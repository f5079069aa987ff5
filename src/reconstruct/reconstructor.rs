//! Image in, template and deformed points and mesh out, from a model bundle.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use burn::prelude::*;
use image::RgbaImage;
use serde::Serialize;

use super::bundle::BundleConfig;
use crate::data::batch::preprocess_rgba;
use crate::data::cache::{CachedShape, prepare_shape};
use crate::data::{Category, IndexOptions, ShapeIndex, ShapeKey, ShapeRecord, derive_seed};
use crate::geometry::{FfdLattice, SurfaceNormals, TriMesh, Vec3, sample_surface, vec3s_from_flat};
use crate::model::DeformNet;
use crate::ops::ffd::FfdBasis;
use crate::ops::host::read_vec;
use crate::progress::NoProgress;
use crate::retrieval::{Embedder, Hit, RETRIEVAL_CANDIDATES, RetrievalIndex};
use crate::{Error, Result};

/// How [`Reconstructor::reconstruct`] works.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReconstructOptions {
    /// The object's category; `None`: the majority of the nearest shapes.
    pub category: Option<Category>,
    /// Templates reconstructed, nearest first (1 to the candidates retrieved).
    pub templates: usize,
    /// Points of the output cloud: the template's own 1024 or 16384 samples, or this many new ones.
    pub points: usize,
    /// Deform the template (false: the retrieved template as it is, the "Rtrv" baseline).
    pub deform: bool,
}

impl Default for ReconstructOptions {
    fn default() -> Self {
        ReconstructOptions { category: None, templates: 1, points: 1024, deform: true }
    }
}

/// How the category was decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CategorySource {
    /// Given in the options.
    Given,
    /// The majority category of the nearest shapes in the index.
    MajorityOfNearest,
}

/// Milliseconds spent per stage.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Timings {
    /// Embedding the image.
    pub embed_ms: f64,
    /// Searching the index.
    pub retrieve_ms: f64,
    /// Preparing the templates (loaded once, then kept).
    pub template_ms: f64,
    /// Running the network and deforming the templates.
    pub deform_ms: f64,
}

/// One reconstruction: a template and what the network made of it.
#[derive(Debug, Clone)]
pub struct Reconstruction {
    /// The retrieved template shape.
    pub template: ShapeKey,
    /// Distance of the template's key to the image's embedding.
    pub distance: f32,
    /// The output cloud (the template's own points when not deformed).
    pub points: Vec<Vec3>,
    /// The template mesh with its vertices moved by the same deformation.
    pub mesh: TriMesh,
    /// The undeformed template's points (as many as `points`), for comparison.
    pub template_points: Vec<Vec3>,
    /// `[N^3 * 3]` control-point offsets (zeros when not deformed).
    pub offsets: Vec<f32>,
}

/// The result for one image.
#[derive(Debug, Clone)]
pub struct ImageReconstruction {
    /// The category the templates were retrieved from.
    pub category: Category,
    /// How the category was decided.
    pub category_source: CategorySource,
    /// The retrieved shapes of the category, nearest first.
    pub hits: Vec<Hit>,
    /// One per template, nearest first.
    pub reconstructions: Vec<Reconstruction>,
    /// Milliseconds per stage.
    pub timings: Timings,
}

/// A template of the library, prepared as the training cache prepared it.
struct Template {
    shape: CachedShape,
    mesh: TriMesh,
    lattice: FfdLattice,
}

/// A loaded bundle. Loads on any device; templates are prepared on first use and kept.
pub struct Reconstructor {
    config: BundleConfig,
    model: DeformNet,
    embedder: Embedder,
    index: RetrievalIndex,
    library: HashMap<ShapeKey, ShapeRecord>,
    prepared: Mutex<HashMap<ShapeKey, Arc<Template>>>,
    device: Device,
    dir: PathBuf,
}

impl Reconstructor {
    /// Loads the bundle in `dir` (as [`export_bundle`](super::export_bundle) writes it) onto `device`.
    ///
    /// # Errors
    /// A missing or foreign file of the bundle, weights that do not fit its config, or an index
    /// built with another embedding network.
    pub fn load(dir: impl AsRef<Path>, device: &Device) -> Result<Self> {
        let dir = dir.as_ref();
        let config = BundleConfig::read(dir)?;
        let model = config.load_model(dir, device)?;
        let embedder = Embedder::load(dir, device)?;
        let index = RetrievalIndex::load(dir)?;
        if index.config() != embedder.config() {
            return Err(Error::format(
                RetrievalIndex::meta_path(dir),
                "the index was built with another embedding network",
            ));
        }
        let options = IndexOptions { require_voxels: true, ..IndexOptions::default() };
        let shapes = ShapeIndex::scan(&BundleConfig::template_roots(dir), &options, &NoProgress)?;
        let library: HashMap<ShapeKey, ShapeRecord> =
            shapes.records().iter().map(|r| (r.key.clone(), r.clone())).collect();
        if let Some(missing) = index.shapes().iter().find(|k| !library.contains_key(k)) {
            return Err(Error::format(
                dir.join(super::bundle::TEMPLATES_DIR),
                format!("the index lists {missing} but the template library has no mesh and voxels for it"),
            ));
        }
        Ok(Reconstructor {
            config,
            model,
            embedder,
            index,
            library,
            prepared: Mutex::new(HashMap::new()),
            device: device.clone(),
            dir: dir.to_path_buf(),
        })
    }

    /// The bundle's config.
    pub fn config(&self) -> &BundleConfig {
        &self.config
    }

    /// The bundle folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Shapes in the template library.
    pub fn library_len(&self) -> usize {
        self.index.len()
    }

    /// The undeformed mesh of a library template.
    pub fn template_mesh(&self, key: &ShapeKey) -> Result<TriMesh> {
        Ok(self.template(key)?.mesh.clone())
    }

    fn template(&self, key: &ShapeKey) -> Result<Arc<Template>> {
        if let Some(t) = self.prepared.lock().unwrap_or_else(|p| p.into_inner()).get(key) {
            return Ok(Arc::clone(t));
        }
        let record = self
            .library
            .get(key)
            .ok_or_else(|| Error::InvalidArgument(format!("{key} is not in the template library")))?;
        let (shape, _) = prepare_shape(record, &self.config.prepare)?;
        let mesh = record.read_mesh()?;
        let lattice = FfdLattice { bbox: shape.ffd_box, degree: self.config.prepare.ffd_degree };
        let t = Arc::new(Template { shape, mesh, lattice });
        self.prepared.lock().unwrap_or_else(|p| p.into_inner()).insert(key.clone(), Arc::clone(&t));
        Ok(t)
    }

    /// Reconstructs the object of `image`, an RGBA image framed like a rendering (see
    /// [`frame_object`](crate::data::user_image::frame_object) for users' images).
    ///
    /// # Errors
    /// Invalid options, or a template of the library that cannot be read.
    pub fn reconstruct(&self, image: &RgbaImage, options: &ReconstructOptions) -> Result<ImageReconstruction> {
        if options.templates == 0 || options.templates > RETRIEVAL_CANDIDATES || options.points == 0 {
            return Err(Error::InvalidArgument(format!(
                "templates must be 1 to {RETRIEVAL_CANDIDATES} and points at least 1, got {} and {}",
                options.templates, options.points
            )));
        }
        let mut timings = Timings::default();
        let t = Instant::now();
        let embedding = self.embedder.embed_rgba(std::slice::from_ref(image))?;
        timings.embed_ms = ms(t);
        let t = Instant::now();
        let found = self.index.query(&embedding, options.category, RETRIEVAL_CANDIDATES)?;
        // Without a category the top k may mix categories: keep the majority's shapes.
        let hits = match options.category {
            Some(_) => found.hits,
            None => self.index.query(&embedding, Some(found.category), RETRIEVAL_CANDIDATES)?.hits,
        };
        timings.retrieve_ms = ms(t);
        let size = self.config.model.image_size() as u32;
        let input = preprocess_rgba(image, &self.config.image.config(size));
        let mut reconstructions = Vec::new();
        for hit in hits.iter().take(options.templates) {
            let t = Instant::now();
            let template = self.template(&hit.key)?;
            timings.template_ms += ms(t);
            let t = Instant::now();
            reconstructions.push(self.deform(&template, &hit.key, hit.distance, &input, options)?);
            timings.deform_ms += ms(t);
        }
        Ok(ImageReconstruction {
            category: found.category,
            category_source: if options.category.is_some() {
                CategorySource::Given
            } else {
                CategorySource::MajorityOfNearest
            },
            hits,
            reconstructions,
            timings,
        })
    }

    fn deform(
        &self,
        template: &Template,
        key: &ShapeKey,
        distance: f32,
        input: &[f32],
        options: &ReconstructOptions,
    ) -> Result<Reconstruction> {
        let prepare = &self.config.prepare;
        let points: Vec<Vec3> = if options.points == prepare.sparse_points {
            vec3s_from_flat(&template.shape.points)
        } else if options.points == prepare.dense_points {
            vec3s_from_flat(&template.shape.dense_points)
        } else {
            let seed = derive_seed(&[prepare.seed, key.stable_hash(), options.points as u64]);
            sample_surface(&template.mesh, options.points, seed, SurfaceNormals::Omit)?.points().to_vec()
        };
        let c = template.lattice.num_control_points();
        if !options.deform {
            return Ok(Reconstruction {
                template: key.clone(),
                distance,
                template_points: points.clone(),
                points,
                mesh: template.mesh.clone(),
                offsets: vec![0.0; c * 3],
            });
        }
        let (s, g) = (self.config.model.image_size(), self.config.model.grid_size);
        let image = Tensor::<4>::from_data(TensorData::new(input.to_vec(), [1, 3, s, s]), &self.device);
        let voxels =
            Tensor::<5>::from_data(TensorData::new(template.shape.voxels.clone(), [1, 1, g, g, g]), &self.device);
        let offsets = self.model.forward(image, voxels);
        let basis = FfdBasis::new(&template.lattice, &points, &self.device)?;
        let moved: Vec<f32> = read_vec("reconstruct", basis.deform_grid(offsets.clone())?)?;
        let offsets: Vec<f32> = read_vec("reconstruct", offsets)?;
        let grid: Vec<Vec3> = vec3s_from_flat(&offsets);
        let mesh = template.lattice.deform_mesh(&template.mesh, &grid)?;
        Ok(Reconstruction {
            template: key.clone(),
            distance,
            points: vec3s_from_flat(&moved),
            mesh,
            template_points: points,
            offsets,
        })
    }
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
