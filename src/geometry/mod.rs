//! Geometry on the CPU: point clouds, triangle meshes and what is computed from them.

mod aabb;
mod ffd_lattice;
mod mesh;
mod normalize;
mod point_cloud;
pub mod primitives;
mod sampling;
mod voxel_grid;
mod voxelize;

pub use aabb::Aabb;
#[cfg(test)]
pub(crate) use ffd_lattice::naive::ffd as ffd_lattice_naive;
pub use ffd_lattice::{FfdLattice, MAX_FFD_DEGREE};
pub use mesh::TriMesh;
pub use normalize::{HEMISPHERE_RADIUS, Normalization, NormalizationKind};
pub use point_cloud::PointCloud;
pub use sampling::{SurfaceNormals, sample_surface};
pub use voxel_grid::VoxelGrid;
pub use voxelize::{BOUNDING_CUBE_MARGIN, MAX_VOXEL_RESOLUTION, voxelize, voxelize_in};

/// A point or vector in 3D.
pub type Vec3 = [f32; 3];

/// A flat `[x0, y0, z0, x1, ...]` slice as points; a trailing partial point is dropped.
/// No validation: [`PointCloud::from_flat`] also checks the length and the values.
pub fn vec3s_from_flat(flat: &[f32]) -> Vec<Vec3> {
    flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

pub(crate) fn check_finite(points: &[Vec3], what: &str) -> crate::Result<()> {
    if let Some(i) = points.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(crate::Error::Geometry(format!("{what} {i} has a non-finite coordinate {:?}", points[i])));
    }
    Ok(())
}

#[inline]
pub(crate) fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
pub(crate) fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

#[inline]
pub(crate) fn dot(a: Vec3, b: Vec3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
pub(crate) fn norm(a: Vec3) -> f32 {
    dot(a, a).sqrt()
}
