//! One shape's `.npz` cache file: its arrays, written, checked and read.

use std::path::Path;

use npyz::npz::NpzArchive;

use super::{CACHE_FORMAT_VERSION, PrepareConfig};
use crate::geometry::{Aabb, Normalization, NormalizationKind};
use crate::{Error, Result};

/// Where a cached occupancy grid came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VoxelSource {
    /// The dataset's binvox file (ShapeNetVox32).
    Binvox,
    /// `geometry::voxelize` of the mesh (no binvox, or one that did not fit the mesh).
    Voxelized,
}

/// Which surface samples of a cached shape to read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleSet {
    /// The `points` array: `PrepareConfig::sparse_points` samples (1024), for training.
    Sparse,
    /// The `dense_points` array: `PrepareConfig::dense_points` samples (16384), for evaluation.
    Dense,
}

/// Everything the cache stores for one shape (see the table in `crate::data::cache`).
#[derive(Debug, Clone, PartialEq)]
pub struct CachedShape {
    /// `[S * 3]` sparse surface samples.
    pub points: Vec<f32>,
    /// `[D * 3]` dense surface samples.
    pub dense_points: Vec<f32>,
    /// `[R^3]` occupancy 0/1 in `[ix, iy, iz]` order.
    pub voxels: Vec<f32>,
    /// Grid `translate`.
    pub voxel_translate: [f32; 3],
    /// Grid `scale` (side of the cube it covers).
    pub voxel_scale: f32,
    /// Where `voxels` came from.
    pub voxel_source: VoxelSource,
    /// Box of the FFD lattice.
    pub ffd_box: Aabb,
    /// `[S * C]` row-major basis of `points`.
    pub ffd_basis: Vec<f32>,
    /// The three normalizations of the mesh, in [`NormalizationKind::ALL`] order.
    pub normalizations: [Normalization; 3],
}

/// The arrays a template contributes to a training item.
#[derive(Debug, Clone, PartialEq)]
pub struct TemplateArrays {
    /// `[S * 3]`.
    pub points: Vec<f32>,
    /// `[R^3]` 0/1.
    pub voxels: Vec<f32>,
    /// `[S * C]`.
    pub ffd_basis: Vec<f32>,
}

const POINTS: &str = "points";
const DENSE: &str = "dense_points";
const VOXELS: &str = "voxels";
const VOXEL_BOX: &str = "voxel_box";
const FFD_BOX: &str = "ffd_box";
const FFD_BASIS: &str = "ffd_basis";
const META: &str = "meta";

fn norm_name(kind: NormalizationKind) -> String {
    format!("norm_{}", kind.name().replace('-', "_"))
}

/// Names and shapes of every array of a file made with `config`.
fn expected(config: &PrepareConfig) -> Vec<(String, Vec<usize>)> {
    let r = config.voxel_resolution;
    let mut v = vec![
        (POINTS.to_string(), vec![config.sparse_points, 3]),
        (DENSE.to_string(), vec![config.dense_points, 3]),
        (VOXELS.to_string(), vec![r, r, r]),
        (VOXEL_BOX.to_string(), vec![4]),
        (FFD_BOX.to_string(), vec![2, 3]),
        (FFD_BASIS.to_string(), vec![config.sparse_points, config.control_points()]),
        (META.to_string(), vec![2]),
    ];
    v.extend(NormalizationKind::ALL.map(|k| (norm_name(k), vec![4])));
    v
}

fn shape_of(config: &PrepareConfig, name: &str) -> Vec<usize> {
    expected(config).into_iter().find(|(n, _)| n == name).map(|(_, s)| s).unwrap_or_default()
}

impl CachedShape {
    /// Writes the shape's `.npz` atomically. The arrays must match `config`.
    pub fn write(&self, path: &Path, config: &PrepareConfig) -> Result<()> {
        let voxel_box = [self.voxel_translate[0], self.voxel_translate[1], self.voxel_translate[2], self.voxel_scale];
        let ffd_box = [
            self.ffd_box.min[0],
            self.ffd_box.min[1],
            self.ffd_box.min[2],
            self.ffd_box.max[0],
            self.ffd_box.max[1],
            self.ffd_box.max[2],
        ];
        let source = match self.voxel_source {
            VoxelSource::Binvox => 0.0,
            VoxelSource::Voxelized => 1.0,
        };
        let meta = [CACHE_FORMAT_VERSION as f32, source];
        let norms: Vec<[f32; 4]> =
            self.normalizations.iter().map(|n| [n.scale, n.offset[0], n.offset[1], n.offset[2]]).collect();
        let norm_names: Vec<String> = NormalizationKind::ALL.iter().map(|&k| norm_name(k)).collect();
        let shapes: Vec<Vec<usize>> = expected(config).into_iter().map(|(_, s)| s).collect();
        let mut arrays: Vec<(&str, &[usize], &[f32])> = vec![
            (POINTS, &shapes[0], &self.points),
            (DENSE, &shapes[1], &self.dense_points),
            (VOXELS, &shapes[2], &self.voxels),
            (VOXEL_BOX, &shapes[3], &voxel_box),
            (FFD_BOX, &shapes[4], &ffd_box),
            (FFD_BASIS, &shapes[5], &self.ffd_basis),
            (META, &shapes[6], &meta),
        ];
        for (i, n) in norms.iter().enumerate() {
            arrays.push((&norm_names[i], &shapes[7 + i], n));
        }
        crate::io::write_npz_f32(path, &arrays)
    }

    /// Checks that `path` holds every array `config` expects with the right shape and the
    /// current format version, reading only headers and `meta`.
    pub fn check(path: &Path, config: &PrepareConfig) -> Result<()> {
        let mut npz = open(path)?;
        for (name, shape) in expected(config) {
            let file = entry(&mut npz, path, &name)?;
            check_header(path, &name, &shape, &file)?;
        }
        let meta = read_array(&mut npz, path, META, &[2])?;
        check_meta(path, &meta)?;
        Ok(())
    }

    /// Reads and validates every array.
    pub fn read(path: &Path, config: &PrepareConfig) -> Result<CachedShape> {
        let mut npz = open(path)?;
        let mut get = |name: &str| read_array(&mut npz, path, name, &shape_of(config, name));
        let meta = get(META)?;
        check_meta(path, &meta)?;
        let points = get(POINTS)?;
        let dense_points = get(DENSE)?;
        let voxels = get(VOXELS)?;
        let vb = get(VOXEL_BOX)?;
        let fb = get(FFD_BOX)?;
        let ffd_basis = get(FFD_BASIS)?;
        let mut normalizations = [Normalization::IDENTITY; 3];
        for (slot, kind) in normalizations.iter_mut().zip(NormalizationKind::ALL) {
            let n = get(&norm_name(kind))?;
            *slot = Normalization::new(n[0], [n[1], n[2], n[3]]).map_err(|e| e.in_file(path))?;
        }
        let ffd_box = Aabb { min: [fb[0], fb[1], fb[2]], max: [fb[3], fb[4], fb[5]] };
        let voxel_source = if meta[1] == 0.0 { VoxelSource::Binvox } else { VoxelSource::Voxelized };
        Ok(CachedShape {
            points,
            dense_points,
            voxels,
            voxel_translate: [vb[0], vb[1], vb[2]],
            voxel_scale: vb[3],
            voxel_source,
            ffd_box,
            ffd_basis,
            normalizations,
        })
    }

    /// Reads the sparse or dense surface samples only.
    pub fn read_points(path: &Path, config: &PrepareConfig, set: SampleSet) -> Result<Vec<f32>> {
        let mut npz = open(path)?;
        let name = match set {
            SampleSet::Sparse => POINTS,
            SampleSet::Dense => DENSE,
        };
        read_array(&mut npz, path, name, &shape_of(config, name))
    }

    /// Reads the arrays of a template.
    pub fn read_template(path: &Path, config: &PrepareConfig) -> Result<TemplateArrays> {
        let mut npz = open(path)?;
        let mut get = |name: &str| read_array(&mut npz, path, name, &shape_of(config, name));
        Ok(TemplateArrays { points: get(POINTS)?, voxels: get(VOXELS)?, ffd_basis: get(FFD_BASIS)? })
    }

    /// The normalization of the given kind.
    pub fn normalization(&self, kind: NormalizationKind) -> Normalization {
        let i = NormalizationKind::ALL.iter().position(|&k| k == kind).unwrap_or(0);
        self.normalizations[i]
    }
}

type Archive = NpzArchive<std::io::BufReader<std::fs::File>>;

fn open(path: &Path) -> Result<Archive> {
    NpzArchive::open(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound | std::io::ErrorKind::PermissionDenied => Error::io(path, e),
        _ => Error::format(path, format!("not a readable .npz cache file: {e}")),
    })
}

fn entry<'a>(npz: &'a mut Archive, path: &Path, name: &str) -> Result<npyz::NpyFile<npyz::zip::read::ZipFile<'a>>> {
    npz.by_name(name).map_err(|e| Error::format(path, format!("array `{name}` is unreadable: {e}")))?.ok_or_else(|| {
        Error::format(path, format!("has no array `{name}` (made by another version? rebuild the cache)"))
    })
}

fn check_header<R: std::io::Read>(path: &Path, name: &str, shape: &[usize], file: &npyz::NpyFile<R>) -> Result<()> {
    let got: Vec<usize> = file.shape().iter().map(|&d| d as usize).collect();
    if got != shape {
        return Err(Error::format(
            path,
            format!("array `{name}` has shape {got:?}, expected {shape:?} for this cache's configuration"),
        ));
    }
    Ok(())
}

fn read_array(npz: &mut Archive, path: &Path, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
    let file = entry(npz, path, name)?;
    check_header(path, name, shape, &file)?;
    let data: Vec<f32> = file
        .into_vec::<f32>()
        .map_err(|e| Error::format(path, format!("array `{name}` is not readable as float32: {e}")))?;
    let want: usize = shape.iter().product();
    if data.len() != want {
        return Err(Error::format(path, format!("array `{name}` holds {} values, expected {want}", data.len())));
    }
    if let Some(i) = data.iter().position(|v| !v.is_finite()) {
        return Err(Error::format(path, format!("array `{name}` has a non-finite value at {i}")));
    }
    Ok(data)
}

fn check_meta(path: &Path, meta: &[f32]) -> Result<()> {
    if meta[0] != CACHE_FORMAT_VERSION as f32 {
        return Err(Error::format(
            path,
            format!("cache file format version {} but this build reads {CACHE_FORMAT_VERSION}", meta[0]),
        ));
    }
    Ok(())
}
