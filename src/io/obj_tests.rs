use super::*;
use crate::geometry::primitives::uv_sphere;
use crate::testing::{assert_format_err, assert_io_err, awkward_points, put, same_bits};

#[test]
fn round_trip_is_exact_and_keeps_unused_vertices() {
    let dir = tempfile::tempdir().unwrap();
    // Vertices in an order that faces do not follow, one vertex (index 9) used by no face.
    let v = awkward_points(10, 1);
    let t = vec![[5, 2, 7], [0, 8, 3], [1, 6, 4], [4, 4, 4]];
    let mesh = TriMesh::new(v, t).unwrap();
    let p = dir.path().join("m.obj");
    write_obj(&p, &mesh).unwrap();
    let back = read_obj(&p).unwrap();
    assert!(same_bits(back.vertices(), mesh.vertices()), "{:?} vs {:?}", back.vertices(), mesh.vertices());
    assert_eq!(back.triangles(), mesh.triangles());

    let sphere = uv_sphere([0.1, -0.2, 0.3], 0.7, 7, 9).unwrap();
    write_obj(&p, &sphere).unwrap();
    assert_eq!(read_obj(&p).unwrap(), sphere);
}

const TWO_OBJECTS: &str = "\
# two objects, a quad and a triangle; uv and normals present but ignored
mtllib missing.mtl
o a
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
vt 0 0
vn 0 0 1
usemtl red
f 1/1/1 2/1/1 3/1/1 4/1/1
o b
g inner
v 0 0 2.5
v 1 0 2.5
v 0 1 2.5
usemtl blue
f -3//1 -2//1 -1//1
l 1 5
";

#[test]
fn objects_are_merged_and_quads_fanned() {
    let dir = tempfile::tempdir().unwrap();
    let p = put(dir.path(), "two.obj", TWO_OBJECTS);
    let m = read_obj(&p).unwrap();
    let expected_v = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 2.5],
        [1.0, 0.0, 2.5],
        [0.0, 1.0, 2.5],
    ];
    assert_eq!(m.vertices(), &expected_v);
    // Quad 1 2 3 4 fans to (1 2 3), (1 3 4); relative -3 -2 -1 after 7 vertices is 5 6 7.
    // The `l` polyline is not a face.
    assert_eq!(m.triangles(), &[[0, 1, 2], [0, 2, 3], [4, 5, 6]]);

    let with = read_obj_with(&p, &ObjOptions { materials: true }).unwrap();
    assert_eq!(with.mesh, m);
    let mats = with.materials.unwrap();
    assert_eq!(mats.names, ["red", "blue"]);
    assert_eq!(mats.per_face, [Some(0), Some(0), Some(1)]);
    assert_eq!(mats.name_of(2), Some("blue"));
    assert!(read_obj_with(&p, &ObjOptions::default()).unwrap().materials.is_none());
}

#[test]
fn pentagon_fans_from_first_corner() {
    let dir = tempfile::tempdir().unwrap();
    let text = "v 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 1 0\nf 1 2 3 4 5\n";
    let m = read_obj(put(dir.path(), "p.obj", text)).unwrap();
    assert_eq!(m.triangles(), &[[0, 1, 2], [0, 2, 3], [0, 3, 4]]);
}

#[test]
fn bad_files_give_format_errors_with_lines() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let head = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";

    // Cut inside a face line: tobj alone would make a zero-area triangle of it.
    let p = put(d, "cut_face.obj", format!("{head}f 1 2 3\nf 1 2"));
    assert_format_err(read_obj(&p), &p, &["line 5", "at least 3 vertices", "truncated"]);
    // Cut inside a vertex line.
    let p = put(d, "cut_vertex.obj", format!("{head}v 0.5 0."));
    assert_format_err(read_obj(&p), &p, &["line 4", "`v` line", "found 2 values"]);
    // Cut before any face.
    let p = put(d, "no_faces.obj", head);
    assert_format_err(read_obj(&p), &p, &["at least one triangle"]);

    let p = put(d, "range.obj", format!("{head}f 1 2 9\n"));
    assert_format_err(read_obj(&p), &p, &["line 4", "vertex 9", "3 vertices"]);
    let p = put(d, "zero.obj", format!("{head}f 0 1 2\n"));
    assert_format_err(read_obj(&p), &p, &["line 4", "index 0"]);
    let p = put(d, "relative.obj", format!("{head}f -1 -2 -4\n"));
    assert_format_err(read_obj(&p), &p, &["line 4", "-4"]);
    let p = put(d, "word.obj", format!("{head}f 1 2 x\n"));
    assert_format_err(read_obj(&p), &p, &["line 4", "`x`"]);

    let p = put(d, "nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n");
    assert_format_err(read_obj(&p), &p, &["vertex 2", "non-finite"]);
    let p = put(d, "inf.obj", "v 0 0 0\nv 1 0 0\nv 0 1e39 0\nf 1 2 3\n");
    assert_format_err(read_obj(&p), &p, &["vertex 3", "non-finite"]);

    let p = d.join("missing.obj");
    assert_io_err(read_obj(&p), &p);
}
