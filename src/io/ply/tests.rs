use super::*;
use crate::geometry::primitives::uv_sphere;
use crate::geometry::{PointCloud, TriMesh};
use crate::testing::{assert_format_err, assert_io_err, awkward_points, put, same_bits};

const FORMATS: [PlyFormat; 2] = [PlyFormat::Ascii, PlyFormat::BinaryLittleEndian];

#[test]
fn points_with_and_without_normals_round_trip_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let pts = awkward_points(50, 2);
    let normals = awkward_points(50, 3);
    for format in FORMATS {
        let p = dir.path().join(format!("{format:?}.ply"));
        let with = PointCloud::with_normals(pts.clone(), normals.clone()).unwrap();
        write_ply_points(&p, &with, format).unwrap();
        let back = read_ply_points(&p).unwrap();
        assert!(same_bits(back.points(), &pts), "{format:?}");
        assert!(same_bits(back.normals().unwrap(), &normals), "{format:?}");

        let without = PointCloud::new(pts.clone()).unwrap();
        write_ply_points(&p, &without, format).unwrap();
        let back = read_ply_points(&p).unwrap();
        assert!(same_bits(back.points(), &pts) && back.normals().is_none(), "{format:?}");
    }
}

#[test]
fn meshes_round_trip_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let sphere = uv_sphere([0.3, 0.1, -0.2], 0.9, 6, 11).unwrap();
    let odd = TriMesh::new(awkward_points(9, 4), vec![[8, 0, 3], [2, 2, 5], [1, 7, 6]]).unwrap();
    for format in FORMATS {
        let p = dir.path().join(format!("{format:?}.ply"));
        for mesh in [&sphere, &odd] {
            write_ply_mesh(&p, mesh, format).unwrap();
            let back = read_ply_mesh(&p).unwrap();
            assert!(same_bits(back.vertices(), mesh.vertices()), "{format:?}");
            assert_eq!(back.triangles(), mesh.triangles(), "{format:?}");
            // A mesh file read as points gives its vertices.
            assert!(same_bits(read_ply_points(&p).unwrap().points(), mesh.vertices()));
        }
    }
}

/// Doubles, an unused colour property, `vertex_index` as `list int uint`, a quad, and an
/// extra element after the faces.
const HAND_WRITTEN: &str = "\
ply
format ascii 1.0
comment hand written
element vertex 5
property double x
property double y
property double z
property uchar red
element face 2
property list int uint vertex_index
element edge 1
property int vertex1
property int vertex2
end_header
0 0 0 255
1 0 0 0
1 1 0 0
0 1 0 0
0.5 0.25 -2 7
4 0 1 2 3
3 0 2 4
0 4
";

#[test]
fn hand_written_ascii_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let p = put(dir.path(), "hand.ply", HAND_WRITTEN);
    let m = read_ply_mesh(&p).unwrap();
    assert_eq!(m.vertices(), &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.5, 0.25, -2.0]]);
    assert_eq!(m.triangles(), &[[0, 1, 2], [0, 2, 3], [0, 2, 4]]);
}

fn points_file(count: usize, lines: &[&str]) -> String {
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {count}\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    );
    for l in lines {
        s.push_str(l);
        s.push('\n');
    }
    s
}

#[test]
fn wrong_counts_and_bad_layouts_are_format_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let rows = ["0 0 0", "1 0 0", "0 1 0"];

    let p = put(d, "too_few.ply", points_file(4, &rows));
    assert_format_err(read_ply_points(&p), &p, &["vertex", "expected 4, got 3"]);
    let p = put(d, "too_many.ply", points_file(2, &rows));
    assert_format_err(read_ply_points(&p), &p, &["follow the last element", "smaller than the data"]);
    // The vertex count claims more rows than there are, so face rows are read as vertices
    // and the faces run out.
    let p = put(d, "mesh_count.ply", HAND_WRITTEN.replace("element vertex 5", "element vertex 6"));
    assert_format_err(read_ply_mesh(&p), &p, &["element `edge`", "end of file", "larger than the data"]);

    // Binary cut in the middle of the vertex data.
    let mesh = uv_sphere([0.0; 3], 1.0, 4, 5).unwrap();
    let full = d.join("full.ply");
    write_ply_mesh(&full, &mesh, PlyFormat::BinaryLittleEndian).unwrap();
    let bytes = std::fs::read(&full).unwrap();
    let p = put(d, "cut.ply", &bytes[..bytes.len() / 2]);
    assert_format_err(read_ply_mesh(&p), &p, &["end of file"]);

    let p = put(d, "points_only.ply", points_file(3, &rows));
    assert_format_err(read_ply_mesh(&p), &p, &["no `face` element"]);
    let p = put(d, "range.ply", HAND_WRITTEN.replace("3 0 2 4", "3 0 2 5"));
    assert_format_err(read_ply_mesh(&p), &p, &["index", "5 vertices"]);
    let p = put(d, "two_corners.ply", HAND_WRITTEN.replace("3 0 2 4", "2 0 2"));
    assert_format_err(read_ply_mesh(&p), &p, &["face 1", "at least 3"]);
    let p = put(d, "int_x.ply", points_file(3, &rows).replace("float x", "int x"));
    assert_format_err(read_ply_points(&p), &p, &["`x`", "float or double"]);
    let p =
        put(d, "half_normals.ply", points_file(1, &["0 0 0 1"]).replace("end_header", "property float nx\nend_header"));
    assert_format_err(read_ply_points(&p), &p, &["nx, ny, nz"]);
    // ASCII `nan` does not even parse as a number; binary NaN parses and is rejected after.
    let p = put(d, "nan_ascii.ply", points_file(2, &["0 0 0", "0 nan 0"]));
    assert_format_err(read_ply_points(&p), &p, &["element `vertex`", "Line 9"]);
    let mut nan = points_file(2, &[]).replace("ascii", "binary_little_endian").into_bytes();
    nan.extend([0.0f32, 0.0, 0.0, 0.0, f32::NAN, 0.0].iter().flat_map(|v| v.to_le_bytes()));
    let p = put(d, "nan_binary.ply", nan);
    assert_format_err(read_ply_points(&p), &p, &["point 1", "non-finite"]);
    let p = put(d, "not_ply.ply", "hello\n");
    assert_format_err(read_ply_points(&p), &p, &["PLY header"]);

    let p = d.join("missing.ply");
    assert_io_err(read_ply_points(&p), &p);
    assert_io_err(read_ply_mesh(&p), &p);
}
