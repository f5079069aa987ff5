//! The preprocessing cache: one `.npz` per shape with everything training reads, so a
//! 22k-shape dataset streams from disk instead of living in memory.
//!
//! Folder layout: `<cache>/cache.json` (the [`PrepareConfig`] it was built with) and
//! `<cache>/<synset>/<id>.npz`. Each `.npz` holds float32 arrays (see [`CachedShape`]):
//!
//! | name | shape | content |
//! |---|---|---|
//! | `points` | `[S, 3]` | `S` (1024) surface samples, canonical frame |
//! | `dense_points` | `[D, 3]` | `D` (16384) surface samples, canonical frame |
//! | `voxels` | `[R, R, R]` | occupancy 0/1, `[ix, iy, iz]`, over the cube `voxel_box` |
//! | `voxel_box` | `[4]` | the grid's `translate` (3) and `scale`, as in binvox |
//! | `ffd_box` | `[2, 3]` | min and max corner of the FFD lattice (the box of `points`) |
//! | `ffd_basis` | `[S, C]` | Bernstein basis of `points` in that lattice, `C = 64` for degree 3 |
//! | `norm_unit_diagonal`, `norm_unit_cube`, `norm_hemisphere` | `[4]` | `scale`, `offset` (3) of each [`Normalization`](crate::geometry::Normalization) of the mesh |
//! | `meta` | `[2]` | format version, voxel source (0 binvox, 1 voxelized from the mesh) |

mod entry;
mod prepare;

pub use entry::{CachedShape, SampleSet, TemplateArrays, VoxelSource};
pub use prepare::{MIN_BINVOX_FIT, PrepareSummary, binvox_fit, prepare_cache, prepare_shape};

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::ShapeKey;
use crate::geometry::{MAX_FFD_DEGREE, MAX_VOXEL_RESOLUTION};
use crate::{Error, Result};

/// Version of the per-shape file format; bumped when arrays change meaning.
pub const CACHE_FORMAT_VERSION: u32 = 1;

const CONFIG_FILE: &str = "cache.json";

/// What `deformnet prepare` computes per shape.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PrepareConfig {
    /// Surface samples for training (the template cloud and the ground truth).
    pub sparse_points: usize,
    /// Dense surface samples (evaluation, dense deformation).
    pub dense_points: usize,
    /// Side of the occupancy grid.
    pub voxel_resolution: usize,
    /// FFD lattice degree per axis (`[3, 3, 3]` is DeformNet's 4 x 4 x 4 lattice).
    pub ffd_degree: [usize; 3],
    /// Base seed of the surface sampling (each shape derives its own from its id).
    pub seed: u64,
}

impl Default for PrepareConfig {
    /// DeformNet's settings: 1024 and 16384 points, 32^3 voxels, a 4x4x4 lattice, seed 0.
    fn default() -> Self {
        PrepareConfig { sparse_points: 1024, dense_points: 16384, voxel_resolution: 32, ffd_degree: [3, 3, 3], seed: 0 }
    }
}

impl PrepareConfig {
    /// Checks the point counts, voxel resolution and FFD degrees are in range.
    pub fn validate(&self) -> Result<()> {
        if self.sparse_points == 0 || self.dense_points == 0 {
            return Err(Error::InvalidArgument(format!(
                "point counts must be positive, got {} and {}",
                self.sparse_points, self.dense_points
            )));
        }
        if !(1..=MAX_VOXEL_RESOLUTION).contains(&self.voxel_resolution) {
            return Err(Error::InvalidArgument(format!(
                "voxel resolution must be in 1..={MAX_VOXEL_RESOLUTION}, got {}",
                self.voxel_resolution
            )));
        }
        if self.ffd_degree.iter().any(|&d| d == 0 || d > MAX_FFD_DEGREE) {
            return Err(Error::InvalidArgument(format!(
                "FFD degree must be 1..={MAX_FFD_DEGREE} per axis, got {:?}",
                self.ffd_degree
            )));
        }
        Ok(())
    }

    /// Control points of the lattice, `(l+1)(m+1)(n+1)`.
    pub fn control_points(&self) -> usize {
        self.ffd_degree.iter().map(|d| d + 1).product()
    }
}

#[derive(Debug, Serialize, Deserialize)]
struct CacheManifest {
    format_version: u32,
    config: PrepareConfig,
}

/// What to do with what a cache folder already holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ExistingFiles {
    /// Keep valid files; a cache built with another configuration is an error.
    #[default]
    Reuse,
    /// Start afresh: the manifest is rewritten and every shape file recomputed.
    Rebuild,
}

/// A cache folder and the configuration its files were built with.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShapeCache {
    dir: PathBuf,
    config: PrepareConfig,
}

impl ShapeCache {
    /// Opens an existing cache (reads `cache.json`).
    pub fn open(dir: impl AsRef<Path>) -> Result<Self> {
        let dir = dir.as_ref();
        let path = dir.join(CONFIG_FILE);
        let manifest: CacheManifest = crate::io::read_json(&path, "a deformnet cache manifest")?;
        if manifest.format_version != CACHE_FORMAT_VERSION {
            return Err(Error::format(
                &path,
                format!(
                    "cache format version {} but this build reads version {CACHE_FORMAT_VERSION}; rebuild the cache (`ExistingFiles::Rebuild`)",
                    manifest.format_version
                ),
            ));
        }
        manifest.config.validate().map_err(|e| e.in_file(&path))?;
        Ok(ShapeCache { dir: dir.to_path_buf(), config: manifest.config })
    }

    /// Opens `dir` for writing with `config`, creating it if needed. An existing cache built
    /// with another configuration is an error under [`ExistingFiles::Reuse`]; under
    /// [`ExistingFiles::Rebuild`] it starts afresh (its shape files are then rebuilt as they are reached).
    pub fn create(dir: impl AsRef<Path>, config: &PrepareConfig, existing: ExistingFiles) -> Result<Self> {
        config.validate()?;
        let dir = dir.as_ref();
        let path = dir.join(CONFIG_FILE);
        if path.exists() && existing == ExistingFiles::Reuse {
            let existing = Self::open(dir)?;
            if &existing.config != config {
                return Err(Error::InvalidArgument(format!(
                    "cache {} was built with {:?}, not {:?}; use another folder, or rebuild it with `ExistingFiles::Rebuild`",
                    dir.display(),
                    existing.config,
                    config
                )));
            }
            return Ok(existing);
        }
        let manifest = CacheManifest { format_version: CACHE_FORMAT_VERSION, config: config.clone() };
        let text = serde_json::to_string_pretty(&manifest)
            .map_err(|e| Error::InvalidArgument(format!("cannot serialize the cache manifest: {e}")))?;
        crate::io::write_atomic_bytes(&path, text.as_bytes())?;
        Ok(ShapeCache { dir: dir.to_path_buf(), config: config.clone() })
    }

    /// The cache folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The configuration the cache was built with.
    pub fn config(&self) -> &PrepareConfig {
        &self.config
    }

    /// `<cache>/<synset>/<id>.npz`.
    pub fn entry_path(&self, key: &ShapeKey) -> PathBuf {
        self.dir.join(key.category.synset()).join(format!("{}.npz", key.id))
    }

    /// Whether the shape's file exists and its arrays have the names and shapes this
    /// configuration expects (only the `.npy` headers are read).
    pub fn is_valid(&self, key: &ShapeKey) -> bool {
        CachedShape::check(&self.entry_path(key), &self.config).is_ok()
    }

    /// Reads every array of a shape.
    pub fn read(&self, key: &ShapeKey) -> Result<CachedShape> {
        CachedShape::read(&self.entry_path(key), &self.config)
    }

    /// Reads only one set of surface samples of a shape, flat `[N * 3]`.
    pub fn read_points(&self, key: &ShapeKey, set: SampleSet) -> Result<Vec<f32>> {
        CachedShape::read_points(&self.entry_path(key), &self.config, set)
    }

    /// Reads what a template needs: sparse points, voxels and the FFD basis.
    pub fn read_template(&self, key: &ShapeKey) -> Result<TemplateArrays> {
        CachedShape::read_template(&self.entry_path(key), &self.config)
    }
}

#[cfg(test)]
mod tests;
