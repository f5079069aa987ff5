//! The dataset writer: the procedural shapes in the real datasets' layouts
//! (ShapeNetCore v1, ShapeNetRendering, ShapeNetVox32; see datasets/LAYOUT.md), so every
//! loader runs unchanged on it.

use std::collections::HashSet;
use std::io::Cursor;
use std::path::Path;

use rayon::prelude::*;
use serde::Serialize;

use super as synth;
use crate::data::key::derive_seed;
use crate::data::layout::{self, RENDERING_METADATA_TXT, RENDERINGS_TXT, ShapeNetVersion};
use crate::data::roots::{SYNTH_RENDERING_DIR, SYNTH_SHAPENET_DIR, SYNTH_VOXEL_DIR};
use crate::data::{Category, DatasetRoots, ShapeKey};
use crate::progress::Progress;
use crate::render::{Camera, R2N2_IMAGE_SIZE};
use crate::{Error, Result};

/// Most views per shape (3D-R2N2 renders 24; names are two digits).
pub const MAX_SYNTH_VIEWS: usize = 24;

/// The manifest written beside the three layouts.
pub const SYNTH_MANIFEST: &str = "synth.json";

/// What [`write_synthetic`] generates.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SynthConfig {
    /// Shapes per category.
    pub per_category: usize,
    /// Rendered views per shape, 1 to [`MAX_SYNTH_VIEWS`].
    pub views: usize,
    /// Seed of everything: shape parameters, views and ids.
    pub seed: u64,
    /// Categories to generate (default: all five).
    pub categories: Vec<Category>,
    /// Occupancy grid side for ShapeNetVox32 (32).
    pub voxel_resolution: usize,
    /// Replace the three layout folders if `out` already has them (they are deleted first).
    pub overwrite: bool,
}

impl Default for SynthConfig {
    /// 20 shapes per category, 24 views, seed 0, 32^3 voxels.
    fn default() -> Self {
        SynthConfig {
            per_category: 20,
            views: MAX_SYNTH_VIEWS,
            seed: 0,
            categories: Category::ALL.to_vec(),
            voxel_resolution: 32,
            overwrite: false,
        }
    }
}

/// What [`write_synthetic`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SynthSummary {
    /// Roots to pass to the loaders ([`DatasetRoots::synthetic`] of `out`).
    pub roots: DatasetRoots,
    /// Shapes written.
    pub shapes: usize,
    /// Images written.
    pub images: usize,
}

#[derive(Serialize)]
struct Manifest<'a> {
    generator: &'static str,
    seed: u64,
    per_category: usize,
    views: usize,
    voxel_resolution: usize,
    shapes: Vec<ManifestShape<'a>>,
}

#[derive(Serialize)]
struct ManifestShape<'a> {
    synset: &'static str,
    category: &'static str,
    id: &'a str,
    color: [u8; 3],
    description: String,
}

/// The id of shape `k` of `category`: 32 hex digits (like ShapeNet's) from the seed.
pub fn synth_shape_id(seed: u64, category: Category, k: usize) -> String {
    let part = |salt: u64| derive_seed(&[seed, category.index() as u64, k as u64, salt]);
    format!("{:016x}{:016x}", part(2), part(3))
}

/// Generates `per_category` shapes of each category and writes, under `out`:
/// `ShapeNetCore.v1/<synset>/<id>/model.obj`, `ShapeNetVox32/<synset>/<id>/model.binvox`
/// (voxelized mesh), `ShapeNetRendering/<synset>/<id>/rendering/` with `NN.png`
/// (137 x 137 RGBA, the shape's own colour), `renderings.txt` and `rendering_metadata.txt`
/// in 3D-R2N2's format, and `synth.json` (ids, colours, descriptions).
///
/// Deterministic: the same config gives byte-identical files, whatever the thread count.
/// Shapes are generated in parallel; `progress` advances once per shape.
pub fn write_synthetic(out: impl AsRef<Path>, config: &SynthConfig, progress: &dyn Progress) -> Result<SynthSummary> {
    let out = out.as_ref();
    if config.per_category == 0 {
        return Err(Error::InvalidArgument("per_category must be at least 1".into()));
    }
    if !(1..=MAX_SYNTH_VIEWS).contains(&config.views) {
        return Err(Error::InvalidArgument(format!("views must be 1 to {MAX_SYNTH_VIEWS}, got {}", config.views)));
    }
    if config.categories.is_empty() {
        return Err(Error::InvalidArgument("no categories to generate".into()));
    }
    let roots = DatasetRoots::synthetic(out);
    let dirs = [out.join(SYNTH_SHAPENET_DIR), out.join(SYNTH_RENDERING_DIR), out.join(SYNTH_VOXEL_DIR)];
    for dir in &dirs {
        let occupied = std::fs::read_dir(dir).map(|mut d| d.next().is_some()).unwrap_or(false);
        if occupied {
            if !config.overwrite {
                return Err(Error::InvalidArgument(format!(
                    "{} already exists and is not empty; write to another folder or set `SynthConfig::overwrite`",
                    dir.display()
                )));
            }
            std::fs::remove_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
    }

    let mut categories = config.categories.clone();
    categories.sort();
    categories.dedup();
    let jobs: Vec<(ShapeKey, usize)> = categories
        .iter()
        .flat_map(|&c| (0..config.per_category).map(move |k| (ShapeKey::new(c, synth_shape_id(config.seed, c, k)), k)))
        .collect();
    let mut seen = HashSet::new();
    for (key, _) in &jobs {
        if !seen.insert(key) {
            return Err(Error::InvalidArgument(format!("two synthetic shapes got the id {key}; use another seed")));
        }
    }

    progress.start("synth", jobs.len() as u64);
    let written: Result<Vec<(synth::SynthShape, &ShapeKey)>> = jobs
        .par_iter()
        .map(|(key, k)| {
            let shape = write_shape(&roots, key, *k, config)?;
            progress.advance(1);
            Ok((shape, key))
        })
        .collect();
    progress.finish();
    let written = written?;

    let manifest = Manifest {
        generator: concat!("deformnet ", env!("CARGO_PKG_VERSION")),
        seed: config.seed,
        per_category: config.per_category,
        views: config.views,
        voxel_resolution: config.voxel_resolution,
        shapes: written
            .iter()
            .map(|(s, key)| ManifestShape {
                synset: key.category.synset(),
                category: key.category.name(),
                id: &key.id,
                color: s.color,
                description: s.description.clone(),
            })
            .collect(),
    };
    let text = serde_json::to_string_pretty(&manifest)
        .map_err(|e| Error::InvalidArgument(format!("cannot serialize the synth manifest: {e}")))?;
    crate::io::write_atomic_bytes(out.join(SYNTH_MANIFEST), text.as_bytes())?;
    Ok(SynthSummary { roots, shapes: written.len(), images: written.len() * config.views })
}

fn write_shape(roots: &DatasetRoots, key: &ShapeKey, k: usize, config: &SynthConfig) -> Result<synth::SynthShape> {
    let shape_seed = derive_seed(&[config.seed, key.category.index() as u64, k as u64, 0]);
    let view_seed = derive_seed(&[config.seed, key.category.index() as u64, k as u64, 1]);
    let shape = synth::generate(key.category, shape_seed)?;
    let (Some(shapenet), Some(renderings), Some(voxels)) = (&roots.shapenet, &roots.renderings, &roots.voxels) else {
        return Err(Error::InvalidArgument("synthetic roots are incomplete".into()));
    };

    crate::io::write_obj(ShapeNetVersion::V1.mesh_path(shapenet, key), &shape.mesh)?;
    let grid = crate::geometry::voxelize(&shape.mesh, config.voxel_resolution)?;
    crate::io::write_binvox(layout::voxel_path(voxels, key), &grid)?;

    let dir = layout::rendering_dir(renderings, key);
    let views = synth::sample_views(view_seed, config.views);
    let mut names = String::new();
    let mut metadata = String::new();
    for (i, view) in views.iter().enumerate() {
        let name = format!("{i:02}.png");
        let camera = Camera::from_view(view, R2N2_IMAGE_SIZE, R2N2_IMAGE_SIZE)?;
        let image = crate::render::render_mesh(&shape.mesh, &camera, shape.color);
        let path = dir.join(&name);
        crate::io::write_atomic_bytes(&path, &encode_png(&image, &path)?)?;
        names.push_str(&name);
        names.push('\n');
        metadata.push_str(&view.to_r2n2_metadata_line()?);
        metadata.push('\n');
    }
    crate::io::write_atomic_bytes(dir.join(RENDERINGS_TXT), names.as_bytes())?;
    crate::io::write_atomic_bytes(dir.join(RENDERING_METADATA_TXT), metadata.as_bytes())?;
    Ok(shape)
}

fn encode_png(image: &image::RgbaImage, path: &Path) -> Result<Vec<u8>> {
    let mut bytes = Cursor::new(Vec::new());
    image
        .write_to(&mut bytes, image::ImageFormat::Png)
        .map_err(|e| Error::format(path, format!("cannot encode PNG: {e}")))?;
    Ok(bytes.into_inner())
}
