//! Reading and writing point clouds and meshes by file extension.

use std::path::Path;

use super::npy::read_npy_real;
use super::{PlyFormat, read_obj, read_ply_mesh, read_ply_points, write_npy_f32, write_ply_points};
use crate::geometry::{PointCloud, TriMesh, vec3s_from_flat};
use crate::{Error, Result};

fn extension(path: &Path) -> String {
    path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase()
}

fn unsupported(path: &Path, what: &str, supported: &str) -> Error {
    let ext = match extension(path) {
        e if e.is_empty() => "no extension".to_string(),
        e => format!("extension `.{e}`"),
    };
    Error::InvalidArgument(format!("{}: cannot tell a {what} file by {ext}; supported: {supported}", path.display()))
}

/// Reads a point cloud: `.ply` (vertices, normals if present) or `.npy` (`N x 3` points,
/// or `N x 6` points then normals; float32 or float64, float64 rounded to `f32`).
pub fn read_points(path: impl AsRef<Path>) -> Result<PointCloud> {
    let path = path.as_ref();
    match extension(path).as_str() {
        "ply" => read_ply_points(path),
        "npy" => {
            let a = read_npy_real(path)?;
            let cloud = match a.shape[..] {
                [_, 3] => PointCloud::new(vec3s_from_flat(&a.data)),
                [_, 6] => {
                    let (p, n): (Vec<_>, Vec<_>) = a.data.chunks_exact(6).map(|r| (&r[..3], &r[3..])).unzip();
                    PointCloud::with_normals(vec3s_from_flat(&p.concat()), vec3s_from_flat(&n.concat()))
                }
                _ => {
                    return Err(Error::format(
                        path,
                        format!("a point array must have shape N x 3 (or N x 6 with normals), found {:?}", a.shape),
                    ));
                }
            };
            cloud.map_err(|e| e.in_file(path))
        }
        _ => Err(unsupported(path, "point cloud", ".ply, .npy")),
    }
}

/// Writes a point cloud by extension, atomically: `.ply` (binary little-endian, normals
/// included) or `.npy` (float32, `N x 3`, or `N x 6` when the cloud has normals).
pub fn write_points(path: impl AsRef<Path>, cloud: &PointCloud) -> Result<()> {
    let path = path.as_ref();
    match extension(path).as_str() {
        "ply" => write_ply_points(path, cloud, PlyFormat::BinaryLittleEndian),
        "npy" => match cloud.normals() {
            None => write_npy_f32(path, &[cloud.len(), 3], &cloud.to_flat()),
            Some(n) => {
                let flat: Vec<f32> =
                    cloud.points().iter().zip(n).flat_map(|(p, n)| p.iter().chain(n).copied()).collect();
                write_npy_f32(path, &[cloud.len(), 6], &flat)
            }
        },
        _ => Err(unsupported(path, "point cloud", ".ply, .npy")),
    }
}

/// Reads a triangle mesh: `.obj` or `.ply`.
pub fn read_mesh(path: impl AsRef<Path>) -> Result<TriMesh> {
    let path = path.as_ref();
    match extension(path).as_str() {
        "obj" => read_obj(path),
        "ply" => read_ply_mesh(path),
        _ => Err(unsupported(path, "mesh", ".obj, .ply")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::primitives::cuboid;
    use crate::io::{write_obj, write_ply_mesh};
    use crate::testing::{assert_format_err, assert_io_err, awkward_points, same_bits};

    #[test]
    fn points_round_trip_by_extension() {
        let dir = tempfile::tempdir().unwrap();
        let plain = PointCloud::new(awkward_points(20, 5)).unwrap();
        let normals = PointCloud::with_normals(awkward_points(20, 5), awkward_points(20, 6)).unwrap();
        for name in ["a.ply", "b.npy", "C.NPY"] {
            let p = dir.path().join(name);
            for cloud in [&plain, &normals] {
                write_points(&p, cloud).unwrap();
                let back = read_points(&p).unwrap();
                assert!(same_bits(back.points(), cloud.points()), "{name}");
                match (back.normals(), cloud.normals()) {
                    (Some(a), Some(b)) => assert!(same_bits(a, b), "{name}"),
                    (None, None) => {}
                    other => panic!("{name}: normals {other:?}"),
                }
            }
        }
    }

    #[test]
    fn reads_reference_points_and_meshes() {
        // (1, 16384, 3) is not N x 3: the error says which shapes are accepted.
        let p = crate::testing::refdata("chamfer_16384_x.npy");
        assert_format_err(read_points(&p), &p, &["N x 3", "[1, 16384, 3]"]);
        let cloud = read_points(crate::testing::refdata("emd_1024_x.npy")).unwrap();
        assert_eq!(cloud.len(), 1024);

        let dir = tempfile::tempdir().unwrap();
        let cube = cuboid([0.0; 3], [1.0, 2.0, 3.0]).unwrap();
        let obj = dir.path().join("c.obj");
        write_obj(&obj, &cube).unwrap();
        assert_eq!(read_mesh(&obj).unwrap(), cube);
        let ply = dir.path().join("c.ply");
        write_ply_mesh(&ply, &cube, PlyFormat::Ascii).unwrap();
        assert_eq!(read_mesh(&ply).unwrap(), cube);
    }

    #[test]
    fn unknown_extensions_list_the_supported_ones() {
        let err = read_points("cloud.xyz").unwrap_err().to_string();
        assert!(err.contains("cloud.xyz") && err.contains("`.xyz`") && err.contains(".ply, .npy"), "{err}");
        let err = read_mesh("mesh").unwrap_err().to_string();
        assert!(err.contains("no extension") && err.contains(".obj, .ply"), "{err}");
        let cloud = PointCloud::new(vec![[0.0; 3]]).unwrap();
        assert!(write_points("x.txt", &cloud).unwrap_err().to_string().contains(".ply, .npy"));

        let dir = tempfile::tempdir().unwrap();
        for name in ["m.obj", "m.ply", "p.npy"] {
            let p = dir.path().join(name);
            if name.ends_with("npy") {
                assert_io_err(read_points(&p), &p);
            } else {
                assert_io_err(read_mesh(&p), &p);
            }
        }
    }
}
