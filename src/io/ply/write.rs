use std::io::Write;
use std::path::Path;

use ply_rs_bw::ply::{Addable, ElementDef, Encoding, Header, PropertyAccess, PropertyDef, PropertyType, ScalarType};
use ply_rs_bw::writer::Writer;

use super::PlyFormat;
use super::rows::{FaceRow, VertexRow};
use crate::geometry::{PointCloud, TriMesh, Vec3};
use crate::io::write_atomic;
use crate::{Error, Result};

/// Writes a point cloud as a PLY `vertex` element (`float x y z`, plus `nx ny nz` when the
/// cloud has normals), atomically. ASCII floats use the shortest exactly-round-tripping form.
pub fn write_ply_points(path: impl AsRef<Path>, cloud: &PointCloud, format: PlyFormat) -> Result<()> {
    write_ply(path.as_ref(), format, cloud.points(), cloud.normals(), None)
}

/// Writes a mesh as PLY `vertex` (`float x y z`) and `face` (`list uchar int vertex_indices`)
/// elements, atomically.
pub fn write_ply_mesh(path: impl AsRef<Path>, mesh: &TriMesh, format: PlyFormat) -> Result<()> {
    if mesh.vertices().len() > i32::MAX as usize {
        return Err(Error::InvalidArgument(format!(
            "PLY faces store int indices; a mesh with {} vertices does not fit",
            mesh.vertices().len()
        )));
    }
    write_ply(path.as_ref(), format, mesh.vertices(), None, Some(mesh.triangles()))
}

fn scalar(name: &str, t: ScalarType) -> PropertyDef {
    PropertyDef::new(name.to_string(), PropertyType::Scalar(t))
}

fn write_ply(
    path: &Path,
    format: PlyFormat,
    points: &[Vec3],
    normals: Option<&[Vec3]>,
    triangles: Option<&[[u32; 3]]>,
) -> Result<()> {
    let mut header = Header::new();
    header.encoding = match format {
        PlyFormat::Ascii => Encoding::Ascii,
        PlyFormat::BinaryLittleEndian => Encoding::BinaryLittleEndian,
    };
    header.comments.push("written by deformnet".to_string());
    let mut vertex = ElementDef::new("vertex".to_string());
    vertex.count = points.len();
    let fields: &[&str] = if normals.is_some() { &["x", "y", "z", "nx", "ny", "nz"] } else { &["x", "y", "z"] };
    for f in fields {
        vertex.properties.add(scalar(f, ScalarType::Float));
    }
    header.elements.add(vertex.clone());
    let mut face = ElementDef::new("face".to_string());
    if let Some(t) = triangles {
        face.count = t.len();
        let list = PropertyType::List(ScalarType::UChar, ScalarType::Int);
        face.properties.add(PropertyDef::new("vertex_indices".to_string(), list));
        header.elements.add(face.clone());
    }

    write_atomic(path, |mut w| {
        Writer::<VertexRow>::new().write_header(&mut w, &header)?;
        for (i, &p) in points.iter().enumerate() {
            let n = normals.map_or([0.0; 3], |n| n[i]);
            write_row(&mut w, &header, &vertex, &VertexRow::new_with(p, n))?;
        }
        for t in triangles.unwrap_or(&[]) {
            // Indices fit in i32: checked against the vertex count by the caller.
            let row = FaceRow::from_triangle(t.map(|i| i as i32));
            write_row(&mut w, &header, &face, &row)?;
        }
        Ok(())
    })
}

fn write_row<E: PropertyAccess>(w: &mut impl Write, header: &Header, def: &ElementDef, row: &E) -> std::io::Result<()> {
    let writer = Writer::<E>::new();
    match header.encoding {
        Encoding::Ascii => writer.write_ascii_element(w, row, def)?,
        Encoding::BinaryLittleEndian => writer.write_little_endian_element(w, row, def)?,
        Encoding::BinaryBigEndian => writer.write_big_endian_element(w, row, def)?,
    };
    Ok(())
}
