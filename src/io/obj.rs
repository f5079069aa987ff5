//! Wavefront OBJ: vertex positions and polygonal faces, parsed by `tobj`.
//!
//! Every object and group of a file is merged into one [`TriMesh`]; polygons are
//! fan-triangulated (`a b c d` -> `a b c`, `a c d`). Vertices keep the file's order and
//! numbering (unused ones included), so `read_obj(write_obj(m)) == m` bit for bit.
//! Texture coordinates, normals, lines, points and MTL files are ignored.

use std::path::Path;

use super::obj_scan::{self, Scan};
use super::write_atomic;
use crate::geometry::TriMesh;
use crate::{Error, Result};

/// What [`read_obj_with`] reads besides geometry.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ObjOptions {
    /// Record the `usemtl` name in force for every triangle. The MTL files are not read.
    pub materials: bool,
}

/// `usemtl` names per triangle, as read by [`read_obj_with`] with `materials: true`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FaceMaterials {
    /// Distinct material names in order of first use.
    pub names: Vec<String>,
    /// For every triangle of the mesh, an index into `names`, or `None` before any `usemtl`.
    pub per_face: Vec<Option<usize>>,
}

impl FaceMaterials {
    /// The material name of triangle `face`, if it has one.
    pub fn name_of(&self, face: usize) -> Option<&str> {
        self.per_face.get(face).copied().flatten().and_then(|i| self.names.get(i)).map(String::as_str)
    }
}

/// An OBJ file's mesh and, when asked for, its per-triangle materials.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjContents {
    /// The positions and triangles (polygons fan-triangulated).
    pub mesh: TriMesh,
    /// Per-triangle materials; `None` unless asked for.
    pub materials: Option<FaceMaterials>,
}

/// Reads the positions and faces of an OBJ file into one triangle mesh.
pub fn read_obj(path: impl AsRef<Path>) -> Result<TriMesh> {
    Ok(read_obj_with(path, &ObjOptions::default())?.mesh)
}

/// [`read_obj`], optionally with the `usemtl` material of every triangle.
pub fn read_obj_with(path: impl AsRef<Path>, options: &ObjOptions) -> Result<ObjContents> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    // Lossy: non-UTF-8 bytes only ever occur in comments and names, which are ignored.
    let text = String::from_utf8_lossy(&bytes);
    let scan = obj_scan::scan(&text, options.materials).map_err(|m| Error::format(path, m))?;
    let mesh = parse_with_tobj(&text, &scan).map_err(|m| Error::format(path, m))?;
    let mesh = mesh.map_err(|e| e.in_file(path))?;
    let materials = scan.materials.map(|(names, per_face)| FaceMaterials { names, per_face });
    Ok(ObjContents { mesh, materials })
}

/// Runs tobj on the filtered text. The outer error is a format message, the inner one
/// comes from validating the mesh.
fn parse_with_tobj(text: &str, scan: &Scan) -> std::result::Result<Result<TriMesh>, String> {
    let options = tobj::LoadOptions { triangulate: true, single_index: false, ignore_points: true, ignore_lines: true };
    let mut reader = scan.filtered.as_bytes();
    let (models, _) = tobj::load_obj_buf(&mut reader, &options, |_| Err(tobj::LoadError::OpenFileFailed))
        .map_err(|e| obj_scan::explain(text, scan.vertex_count, e))?;
    let [model] = models.as_slice() else {
        return Err(format!("expected the filtered file to give one object, tobj gave {}", models.len()));
    };
    let m = &model.mesh;
    if m.positions.len() != 3 * scan.vertex_count {
        return Err(format!("tobj kept {} of the {} vertices", m.positions.len() / 3, scan.vertex_count));
    }
    let vertices = crate::geometry::vec3s_from_flat(&m.positions);
    if let Some(i) = vertices.iter().position(|v| !v.iter().all(|c| c.is_finite())) {
        return Err(format!(
            "vertex {} (1-based, as `f` lines count) has a non-finite coordinate {:?}",
            i + 1,
            vertices[i]
        ));
    }
    let skip = 3 * scan.synthetic_triangles;
    let indices = m.indices.get(skip..).unwrap_or(&[]);
    if indices.len() != 3 * scan.triangle_count {
        return Err(format!(
            "expected {} triangles from the `f` lines, tobj gave {}",
            scan.triangle_count,
            indices.len() / 3
        ));
    }
    let triangles = indices.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    Ok(TriMesh::new(vertices, triangles))
}

/// Writes `mesh` as OBJ (`v` and 1-based `f` lines), atomically.
///
/// Coordinates are printed with Rust's `{}` for `f32`, the shortest decimal that parses
/// back to the same bits, so reading the file gives the mesh back exactly.
pub fn write_obj(path: impl AsRef<Path>, mesh: &TriMesh) -> Result<()> {
    write_atomic(path, |w| {
        writeln!(w, "# deformnet: {} vertices, {} triangles", mesh.vertices().len(), mesh.triangles().len())?;
        for v in mesh.vertices() {
            writeln!(w, "v {} {} {}", v[0], v[1], v[2])?;
        }
        for t in mesh.triangles() {
            writeln!(w, "f {} {} {}", t[0] as u64 + 1, t[1] as u64 + 1, t[2] as u64 + 1)?;
        }
        Ok(())
    })
}

#[cfg(test)]
#[path = "obj_tests.rs"]
mod tests;
