use std::io::{BufReader, Read};
use std::path::Path;

use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{ElementDef, Header, PropertyAccess, PropertyType, ScalarType};

use super::rows::{FaceRow, INDEX_NAMES, SkipRow, VertexRow};
use crate::geometry::{PointCloud, TriMesh, Vec3};
use crate::{Error, Result};

/// Reads the `vertex` element of a PLY file, with normals when it has `nx ny nz`.
/// Faces, if any, are skipped.
pub fn read_ply_points(path: impl AsRef<Path>) -> Result<PointCloud> {
    let path = path.as_ref();
    let parts = read_parts(path, false)?;
    let cloud = match parts.normals {
        Some(n) => PointCloud::with_normals(parts.points, n),
        None => PointCloud::new(parts.points),
    };
    cloud.map_err(|e| e.in_file(path))
}

/// Reads the vertices and faces of a PLY file; polygons are fan-triangulated.
pub fn read_ply_mesh(path: impl AsRef<Path>) -> Result<TriMesh> {
    let path = path.as_ref();
    let parts = read_parts(path, true)?;
    TriMesh::new(parts.points, parts.triangles).map_err(|e| e.in_file(path))
}

struct Parts {
    points: Vec<Vec3>,
    normals: Option<Vec<Vec3>>,
    triangles: Vec<[u32; 3]>,
}

fn read_parts(path: &Path, want_faces: bool) -> Result<Parts> {
    let bad = |m: String| Error::format(path, m);
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = Reader::new(BufReader::new(file));
    let header = Parser::<SkipRow>::new().read_header(&mut reader).map_err(|e| bad(format!("PLY header: {e}")))?;
    let vertex_def = header.elements.get("vertex").ok_or_else(|| bad("PLY file has no `vertex` element".into()))?;
    let has_normals = vertex_layout(vertex_def).map_err(bad)?;
    if want_faces {
        let face_def = header
            .elements
            .get("face")
            .ok_or_else(|| bad("PLY file has no `face` element, so it holds points, not a mesh".into()))?;
        face_layout(face_def).map_err(bad)?;
    }

    let mut parts = Parts { points: Vec::new(), normals: None, triangles: Vec::new() };
    let mut faces: Vec<FaceRow> = Vec::new();
    for (name, def) in &header.elements {
        let context = |e: ply_rs_bw::parser::ParseError| {
            let hint = if e.kind() == std::io::ErrorKind::UnexpectedEof {
                " (an element count in the header is larger than the data)"
            } else {
                ""
            };
            bad(format!("element `{name}`: {e}{hint}"))
        };
        match name.as_str() {
            "vertex" => {
                let rows: Vec<VertexRow> = payload(&mut reader, def, &header).map_err(context)?;
                parts.points = rows.iter().map(VertexRow::p).collect();
                parts.normals = has_normals.then(|| rows.iter().map(VertexRow::n).collect());
            }
            "face" if want_faces => {
                faces = payload(&mut reader, def, &header).map_err(context)?;
            }
            _ => {
                payload::<SkipRow>(&mut reader, def, &header).map_err(context)?;
            }
        }
    }
    let mut rest = Vec::new();
    reader.get_mut().read_to_end(&mut rest).map_err(|e| Error::io(path, e))?;
    if !rest.iter().all(u8::is_ascii_whitespace) {
        let last = header.elements.keys().last().map(String::as_str).unwrap_or("");
        return Err(bad(format!(
            "{} bytes of data follow the last element `{last}`: an element count in the header is smaller than the data",
            rest.len()
        )));
    }
    // Only once the counts are known to match the data, so a miscounted file reports that.
    parts.triangles = fan_triangulate(&faces).map_err(bad)?;
    Ok(parts)
}

fn payload<E: PropertyAccess>(
    reader: &mut Reader<BufReader<std::fs::File>>,
    def: &ElementDef,
    header: &Header,
) -> std::result::Result<Vec<E>, ply_rs_bw::parser::ParseError> {
    Parser::<E>::new().read_payload_for_element(reader, def, header)
}

fn is_real(t: &PropertyType) -> bool {
    matches!(t, PropertyType::Scalar(ScalarType::Float | ScalarType::Double))
}

/// Checks `x y z` are float/double and `nx ny nz` all or none; returns whether normals exist.
fn vertex_layout(def: &ElementDef) -> std::result::Result<bool, String> {
    let check = |name: &str| match def.properties.get(name) {
        None => Ok(false),
        Some(p) if is_real(&p.data_type) => Ok(true),
        Some(p) => Err(format!("vertex property `{name}` must be float or double, found {:?}", p.data_type)),
    };
    for axis in ["x", "y", "z"] {
        if !check(axis)? {
            return Err(format!("the vertex element has no property `{axis}`"));
        }
    }
    let normals = [check("nx")?, check("ny")?, check("nz")?];
    match normals {
        [true, true, true] => Ok(true),
        [false, false, false] => Ok(false),
        _ => Err("the vertex element has some of nx, ny, nz but not all three".into()),
    }
}

fn face_layout(def: &ElementDef) -> std::result::Result<(), String> {
    let Some(p) = INDEX_NAMES.iter().find_map(|n| def.properties.get(*n)) else {
        return Err("the face element has no `vertex_indices` or `vertex_index` list".into());
    };
    match &p.data_type {
        PropertyType::List(_, ScalarType::Float | ScalarType::Double) | PropertyType::Scalar(_) => {
            Err(format!("face property `{}` must be a list of integers, found {:?}", p.name, p.data_type))
        }
        PropertyType::List(..) => Ok(()),
    }
}

/// `a b c d ...` -> `a b c`, `a c d`, ...
fn fan_triangulate(rows: &[FaceRow]) -> std::result::Result<Vec<[u32; 3]>, String> {
    let mut out = Vec::with_capacity(rows.len());
    let mut corners = Vec::new();
    for (f, row) in rows.iter().enumerate() {
        row.corners(&mut corners).map_err(|()| format!("face {f} has a negative vertex index"))?;
        if corners.len() < 3 {
            return Err(format!("face {f} has {} vertex indices; a face needs at least 3", corners.len()));
        }
        out.extend(corners.windows(2).skip(1).map(|w| [corners[0], w[0], w[1]]));
    }
    Ok(out)
}
