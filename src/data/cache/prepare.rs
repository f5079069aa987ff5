//! Building the cache: each shape's samples, occupancy grid and FFD basis, from its mesh and binvox.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::{CachedShape, ExistingFiles, PrepareConfig, ShapeCache, VoxelSource};
use crate::Result;
use crate::data::key::derive_seed;
use crate::data::{ShapeIndex, ShapeRecord, Skipped};
use crate::geometry::{self, FfdLattice, Normalization, NormalizationKind, SurfaceNormals, TriMesh, Vec3, VoxelGrid};
use crate::progress::Progress;

/// A binvox grid is used only when at least this fraction of the shape's surface samples
/// fall in or next to an occupied cell; otherwise it does not describe the mesh (another
/// frame, axis order or shape) and the mesh is voxelized instead.
pub const MIN_BINVOX_FIT: f32 = 0.9;

/// What [`prepare_cache`] did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PrepareSummary {
    /// Shapes computed and written.
    pub prepared: usize,
    /// Shapes whose valid cache file was kept.
    pub reused: usize,
    /// Written shapes whose grid came from voxelizing the mesh.
    pub voxelized: usize,
    /// Shapes left out (broken mesh, ...), with the reason.
    pub skipped: Vec<Skipped>,
}

/// Computes the cache file of every shape of `index` (in parallel), skipping those whose
/// file already exists and is valid unless `existing` is [`ExistingFiles::Rebuild`]. A shape that fails (unreadable or
/// degenerate mesh) is reported in the summary and through `progress.warn`, not fatal;
/// only a failure to write into the cache folder stops the run.
pub fn prepare_cache(
    index: &ShapeIndex,
    cache: &ShapeCache,
    existing: ExistingFiles,
    progress: &dyn Progress,
) -> Result<PrepareSummary> {
    let config = cache.config();
    let prepared = AtomicUsize::new(0);
    let reused = AtomicUsize::new(0);
    let voxelized = AtomicUsize::new(0);
    let skipped = Mutex::new(Vec::new());
    progress.start("prepare", index.len() as u64);
    let result = index.records().par_iter().try_for_each(|record| -> Result<()> {
        let path = cache.entry_path(&record.key);
        if existing == ExistingFiles::Reuse && CachedShape::check(&path, config).is_ok() {
            reused.fetch_add(1, Ordering::Relaxed);
            progress.advance(1);
            return Ok(());
        }
        match prepare_shape(record, config) {
            Ok((shape, warnings)) => {
                for w in warnings {
                    progress.warn(&format!("{}: {w}", record.key));
                }
                if shape.voxel_source == VoxelSource::Voxelized {
                    voxelized.fetch_add(1, Ordering::Relaxed);
                }
                shape.write(&path, config)?;
                prepared.fetch_add(1, Ordering::Relaxed);
            }
            Err(e) => {
                let s = Skipped::new(record.key.clone(), e.to_string());
                progress.warn(&format!("skipped {s}"));
                skipped.lock().unwrap_or_else(|p| p.into_inner()).push(s);
            }
        }
        progress.advance(1);
        Ok(())
    });
    progress.finish();
    result?;
    let mut skipped = skipped.into_inner().unwrap_or_else(|p| p.into_inner());
    skipped.sort_by(|a, b| a.key.cmp(&b.key));
    Ok(PrepareSummary {
        prepared: prepared.into_inner(),
        reused: reused.into_inner(),
        voxelized: voxelized.into_inner(),
        skipped,
    })
}

/// Computes one shape's cache arrays from its mesh (and binvox when it has one), with the
/// non-fatal problems met on the way. Deterministic: the sampling seed derives from the
/// config's seed and the shape's key, not from thread scheduling.
pub fn prepare_shape(record: &ShapeRecord, config: &PrepareConfig) -> Result<(CachedShape, Vec<String>)> {
    let mesh = record.read_mesh()?;
    let mut warnings = Vec::new();
    let key_hash = record.key.stable_hash();
    let sparse = geometry::sample_surface(
        &mesh,
        config.sparse_points,
        derive_seed(&[config.seed, key_hash, 0]),
        SurfaceNormals::Omit,
    )?;
    let dense = geometry::sample_surface(
        &mesh,
        config.dense_points,
        derive_seed(&[config.seed, key_hash, 1]),
        SurfaceNormals::Omit,
    )?;

    let res = config.voxel_resolution;
    let binvox = match record.read_voxels() {
        None => None,
        Some(Err(e)) => {
            warnings.push(format!("{e}; voxelizing the mesh instead"));
            None
        }
        Some(Ok(grid)) if grid.dims() != [res; 3] => {
            warnings.push(format!("binvox grid is {:?}, expected {res}^3; voxelizing the mesh instead", grid.dims()));
            None
        }
        Some(Ok(grid)) => {
            let fit = binvox_fit(&grid, sparse.points());
            if fit >= MIN_BINVOX_FIT {
                Some(grid)
            } else {
                warnings.push(format!(
                    "binvox grid holds only {:.0}% of the surface samples (placement or axes differ from the mesh); voxelizing the mesh instead",
                    fit * 100.0
                ));
                None
            }
        }
    };
    let (grid, voxel_source) = match binvox {
        Some(g) => (g, VoxelSource::Binvox),
        None => (geometry::voxelize(&mesh, res)?, VoxelSource::Voxelized),
    };

    let used = used_vertices(&mesh);
    let mut normalizations = [Normalization::IDENTITY; 3];
    for (slot, kind) in normalizations.iter_mut().zip(NormalizationKind::ALL) {
        *slot = Normalization::fit(kind, &used)?;
    }
    let lattice = FfdLattice::from_points(sparse.points(), config.ffd_degree)?;
    let ffd_basis = lattice.basis(sparse.points())?;
    let shape = CachedShape {
        points: sparse.to_flat(),
        dense_points: dense.to_flat(),
        voxels: grid.to_f32(),
        voxel_translate: grid.translate,
        voxel_scale: grid.scale,
        voxel_source,
        ffd_box: lattice.bbox,
        ffd_basis,
        normalizations,
    };
    Ok((shape, warnings))
}

/// The vertices that faces use (ShapeNet OBJs carry stray unused ones).
fn used_vertices(mesh: &TriMesh) -> Vec<Vec3> {
    let mut used = vec![false; mesh.vertices().len()];
    for t in mesh.triangles() {
        for &i in t {
            used[i as usize] = true;
        }
    }
    mesh.vertices().iter().zip(used).filter(|(_, u)| *u).map(|(v, _)| *v).collect()
}

/// Fraction of `points` lying in an occupied cell of `grid` or one of its 26 neighbours.
pub fn binvox_fit(grid: &VoxelGrid, points: &[Vec3]) -> f32 {
    if points.is_empty() {
        return 0.0;
    }
    let dims = grid.dims();
    let cell = grid.cell_size();
    let hits = points
        .iter()
        .filter(|p| {
            let c: [i64; 3] = std::array::from_fn(|a| ((p[a] - grid.translate[a]) / cell[a]).floor() as i64);
            (-1..=1).any(|dx| {
                (-1..=1).any(|dy| {
                    (-1..=1).any(|dz| {
                        let (x, y, z) = (c[0] + dx, c[1] + dy, c[2] + dz);
                        let inside = |v: i64, d: usize| v >= 0 && (v as usize) < d;
                        inside(x, dims[0])
                            && inside(y, dims[1])
                            && inside(z, dims[2])
                            && grid.get(x as usize, y as usize, z as usize)
                    })
                })
            })
        })
        .count();
    hits as f32 / points.len() as f32
}
