use super::Vec3;
use crate::{Error, Result};

/// A dense boolean occupancy grid placed in space.
///
/// Cell `(x, y, z)` is stored at `(x * dims[1] + y) * dims[2] + z` (x slowest, z fastest),
/// the `[ix, iy, iz]` order the networks read; binvox's own x-z-y order is converted on I/O.
/// As in binvox, the grid covers the cube `translate + [0, scale]^3` and cell `(x, y, z)`
/// has its centre at `translate + (x + 0.5, y + 0.5, z + 0.5) * scale / dims`.
#[derive(Debug, Clone, PartialEq)]
pub struct VoxelGrid {
    dims: [usize; 3],
    data: Vec<bool>,
    /// Minimum corner of the cube the grid covers.
    pub translate: Vec3,
    /// Side length of the cube the grid covers.
    pub scale: f32,
}

impl VoxelGrid {
    /// An empty grid of `dims` cells over `translate + [0, scale]^3`.
    pub fn new(dims: [usize; 3], translate: Vec3, scale: f32) -> Result<Self> {
        if dims.contains(&0) {
            return Err(Error::Geometry(format!("voxel grid dims must be positive, got {dims:?}")));
        }
        if !scale.is_finite() || scale <= 0.0 || !translate.iter().all(|t| t.is_finite()) {
            return Err(Error::Geometry(format!(
                "voxel grid needs a finite positive scale and finite translate, got scale {scale}, translate {translate:?}"
            )));
        }
        Ok(VoxelGrid { dims, data: vec![false; dims[0] * dims[1] * dims[2]], translate, scale })
    }

    /// Wraps existing data in `[ix, iy, iz]` order.
    pub fn from_data(dims: [usize; 3], data: Vec<bool>, translate: Vec3, scale: f32) -> Result<Self> {
        let mut g = Self::new(dims, translate, scale)?;
        if data.len() != g.data.len() {
            return Err(Error::Geometry(format!(
                "voxel grid {dims:?} needs {} cells, got {}",
                g.data.len(),
                data.len()
            )));
        }
        g.data = data;
        Ok(g)
    }

    /// Cells per axis `[x, y, z]`.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Flat index of cell `(x, y, z)` in `data`.
    #[inline]
    pub fn index(&self, x: usize, y: usize, z: usize) -> usize {
        (x * self.dims[1] + y) * self.dims[2] + z
    }

    /// Whether cell `(x, y, z)` is occupied; the coordinates must be in range.
    #[inline]
    pub fn get(&self, x: usize, y: usize, z: usize) -> bool {
        self.data[self.index(x, y, z)]
    }

    /// Marks cell `(x, y, z)` occupied or empty; the coordinates must be in range.
    #[inline]
    pub fn set(&mut self, x: usize, y: usize, z: usize, v: bool) {
        let i = self.index(x, y, z);
        self.data[i] = v;
    }

    /// Cells in `[ix, iy, iz]` order.
    pub fn data(&self) -> &[bool] {
        &self.data
    }

    /// Cells in `[ix, iy, iz]` order, mutable.
    pub fn data_mut(&mut self) -> &mut [bool] {
        &mut self.data
    }

    /// Number of occupied cells.
    pub fn occupied_count(&self) -> usize {
        self.data.iter().filter(|&&v| v).count()
    }

    /// Side length of one cell along each axis.
    pub fn cell_size(&self) -> Vec3 {
        [self.scale / self.dims[0] as f32, self.scale / self.dims[1] as f32, self.scale / self.dims[2] as f32]
    }

    /// Centre of cell `(x, y, z)` in world coordinates.
    pub fn cell_center(&self, x: usize, y: usize, z: usize) -> Vec3 {
        let c = self.cell_size();
        [
            self.translate[0] + (x as f32 + 0.5) * c[0],
            self.translate[1] + (y as f32 + 0.5) * c[1],
            self.translate[2] + (z as f32 + 0.5) * c[2],
        ]
    }

    /// Occupancy as `f32` 0/1 in `[ix, iy, iz]` order, ready for a `[1, D, H, W]` tensor.
    pub fn to_f32(&self) -> Vec<f32> {
        self.data.iter().map(|&v| if v { 1.0 } else { 0.0 }).collect()
    }
}
