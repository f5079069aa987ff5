//! Row types that ply-rs parses into and writes from, without a hash map per element.

use ply_rs_bw::ply::{BeginList, Property, PropertyAccess, PropertyAccessResult};

use crate::geometry::Vec3;

/// The face list property names in use: `vertex_indices` (the PLY paper) and `vertex_index`.
pub(super) const INDEX_NAMES: [&str; 2] = ["vertex_indices", "vertex_index"];

/// One vertex: `x y z nx ny nz` (the normal stays zero when the file has none).
#[derive(Debug, Default, Clone, Copy)]
pub(super) struct VertexRow {
    /// `x y z nx ny nz`.
    pub v: [f32; 6],
}

const VERTEX_FIELDS: [&str; 6] = ["x", "y", "z", "nx", "ny", "nz"];

impl VertexRow {
    /// A vertex at `p` with normal `n`.
    pub fn new_with(p: Vec3, n: Vec3) -> Self {
        VertexRow { v: [p[0], p[1], p[2], n[0], n[1], n[2]] }
    }
    /// The position.
    pub fn p(&self) -> Vec3 {
        [self.v[0], self.v[1], self.v[2]]
    }
    /// The normal (zero when the file has none).
    pub fn n(&self) -> Vec3 {
        [self.v[3], self.v[4], self.v[5]]
    }
    fn set(&mut self, name: &str, x: f32) -> PropertyAccessResult {
        match VERTEX_FIELDS.iter().position(|f| *f == name) {
            Some(i) => {
                self.v[i] = x;
                PropertyAccessResult::Set
            }
            None => PropertyAccessResult::Ignored,
        }
    }
}

impl PropertyAccess for VertexRow {
    fn new() -> Self {
        Self::default()
    }
    fn set_float(&mut self, name: &str, x: f32) -> PropertyAccessResult {
        self.set(name, x)
    }
    fn set_double(&mut self, name: &str, x: f64) -> PropertyAccessResult {
        // Rounds to the nearest f32; values beyond f32's range become infinite and are
        // rejected when the point cloud or mesh is validated.
        self.set(name, x as f32)
    }
    fn get_float(&self, name: &str) -> Option<f32> {
        VERTEX_FIELDS.iter().position(|f| *f == name).map(|i| self.v[i])
    }
}

/// One face's corner list, kept in the integer type the file declares.
#[derive(Debug, Default)]
pub(super) struct FaceRow {
    /// Indices the file stores as `int`, in corner order.
    pub ints: Vec<i32>,
    uints: Vec<u32>,
    /// Indices of the narrower integer types, widened.
    small: Vec<u32>,
    negative: bool,
}

impl FaceRow {
    /// A face of the three corners `t`.
    pub fn from_triangle(t: [i32; 3]) -> Self {
        FaceRow { ints: t.to_vec(), ..Default::default() }
    }

    /// The corners as `u32`, or `Err` when the file stores a negative index.
    pub fn corners(&self, out: &mut Vec<u32>) -> Result<(), ()> {
        out.clear();
        if self.negative || self.ints.iter().any(|&i| i < 0) {
            return Err(());
        }
        out.extend(self.ints.iter().map(|&i| i as u32));
        out.extend_from_slice(&self.uints);
        out.extend_from_slice(&self.small);
        Ok(())
    }
}

impl PropertyAccess for FaceRow {
    fn new() -> Self {
        Self::default()
    }
    fn begin_list_int(&mut self, name: &str, _len: usize) -> BeginList<'_, i32> {
        if INDEX_NAMES.contains(&name) { BeginList::Fill(&mut self.ints) } else { BeginList::UseSetter }
    }
    fn begin_list_uint(&mut self, name: &str, _len: usize) -> BeginList<'_, u32> {
        if INDEX_NAMES.contains(&name) { BeginList::Fill(&mut self.uints) } else { BeginList::UseSetter }
    }
    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        if !INDEX_NAMES.contains(&name) {
            return PropertyAccessResult::Ignored;
        }
        match property.to_u32_list() {
            Some(v) => self.small = v,
            None => self.negative = true,
        }
        PropertyAccessResult::Set
    }
    fn get_list_int(&self, name: &str) -> Option<&[i32]> {
        INDEX_NAMES.contains(&name).then_some(self.ints.as_slice())
    }
}

/// An element this crate does not use (edges, materials, ...): parsed and dropped.
#[derive(Debug)]
pub(super) struct SkipRow;

impl PropertyAccess for SkipRow {
    fn new() -> Self {
        SkipRow
    }
}
