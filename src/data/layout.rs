//! Where each dataset keeps a shape's files, and the ShapeNetCore v2 -> v1 rotation.
//!
//! | layout | file |
//! |---|---|
//! | ShapeNetCore v1 | `<root>/<synset>/<id>/model.obj` |
//! | ShapeNetCore v2 | `<root>/<synset>/<id>/models/model_normalized.obj` |
//! | ShapeNetRendering (3D-R2N2) | `<root>/<synset>/<id>/rendering/{renderings.txt, rendering_metadata.txt, NN.png}` |
//! | ShapeNetVox32 (3D-R2N2) | `<root>/<synset>/<id>/model.binvox` |

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use super::ShapeKey;
use crate::geometry::{TriMesh, Vec3};
use crate::{Error, Result};

/// Which ShapeNetCore release a mesh root holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ShapeNetVersion {
    /// `model.obj`, up +Y, front +X: the frame every dataset here is expressed in.
    #[default]
    V1,
    /// `models/model_normalized.obj`, up +Y, front -Z: rotated into the v1 frame on load.
    V2,
}

impl ShapeNetVersion {
    /// The mesh file of `key` under a root of this version.
    pub fn mesh_path(self, root: &Path, key: &ShapeKey) -> PathBuf {
        let dir = shape_dir(root, key);
        match self {
            ShapeNetVersion::V1 => dir.join("model.obj"),
            ShapeNetVersion::V2 => dir.join("models").join("model_normalized.obj"),
        }
    }

    /// Maps a vertex of a mesh of this version into the canonical (v1) frame.
    pub fn to_canonical(self, p: Vec3) -> Vec3 {
        match self {
            ShapeNetVersion::V1 => p,
            ShapeNetVersion::V2 => rotate(&V2_TO_V1, p),
        }
    }

    /// Reads a mesh file of this version (`.obj`) and expresses it in the canonical frame.
    pub fn read_mesh(self, path: &Path) -> Result<TriMesh> {
        let mesh = crate::io::read_obj(path)?;
        match self {
            ShapeNetVersion::V1 => Ok(mesh),
            ShapeNetVersion::V2 => mesh.map_vertices(|p| rotate(&V2_TO_V1, p)).map_err(|e| e.in_file(path)),
        }
    }
}

impl fmt::Display for ShapeNetVersion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ShapeNetVersion::V1 => "v1",
            ShapeNetVersion::V2 => "v2",
        })
    }
}

/// Accepts `v1`, `1`, `v2`, `2` (any case).
impl FromStr for ShapeNetVersion {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "v1" | "1" => Ok(ShapeNetVersion::V1),
            "v2" | "2" => Ok(ShapeNetVersion::V2),
            _ => Err(Error::InvalidArgument(format!("unknown ShapeNetCore version {s:?}; expected v1 or v2"))),
        }
    }
}

/// Rotation (row-major, `p_v1 = R p_v2`) from the ShapeNetCore v2 frame (up +Y, front -Z)
/// into the v1 frame (up +Y, front +X): -90 degrees about +Y, `(x, y, z) -> (-z, y, x)`.
/// It sends the v2 front -Z to +X, keeps +Y and sends +X to +Z; its determinant is +1, so
/// faces keep their winding.
pub const V2_TO_V1: [[f32; 3]; 3] = [[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]];

fn rotate(r: &[[f32; 3]; 3], p: Vec3) -> Vec3 {
    std::array::from_fn(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2])
}

/// `<root>/<synset>/<id>`, the folder of a shape in every layout.
pub fn shape_dir(root: &Path, key: &ShapeKey) -> PathBuf {
    root.join(key.category.synset()).join(&key.id)
}

/// `<root>/<synset>/<id>/rendering`, the ShapeNetRendering folder of a shape.
pub fn rendering_dir(root: &Path, key: &ShapeKey) -> PathBuf {
    shape_dir(root, key).join("rendering")
}

/// `<root>/<synset>/<id>/model.binvox`, the ShapeNetVox32 grid of a shape.
pub fn voxel_path(root: &Path, key: &ShapeKey) -> PathBuf {
    shape_dir(root, key).join("model.binvox")
}

/// File names inside a ShapeNetRendering folder.
pub const RENDERINGS_TXT: &str = "renderings.txt";
/// The cameras file: one `azimuth elevation in_plane distance_ratio fov` line per listed image.
pub const RENDERING_METADATA_TXT: &str = "rendering_metadata.txt";

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Category;

    fn det(r: &[[f32; 3]; 3]) -> f32 {
        r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1]) - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
            + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0])
    }

    #[test]
    fn v2_rotation_sends_front_to_x_and_keeps_up() {
        // The defining facts of the two frames, not values from the code.
        assert_eq!(ShapeNetVersion::V2.to_canonical([0.0, 0.0, -1.0]), [1.0, 0.0, 0.0], "v2 front -Z -> v1 front +X");
        assert_eq!(ShapeNetVersion::V2.to_canonical([0.0, 1.0, 0.0]), [0.0, 1.0, 0.0], "up stays +Y");
        assert_eq!(det(&V2_TO_V1), 1.0, "a proper rotation keeps handedness and face winding");
        // Orthonormal: R R^T = I.
        for (i, ri) in V2_TO_V1.iter().enumerate() {
            for (j, rj) in V2_TO_V1.iter().enumerate() {
                let d: f32 = ri.iter().zip(rj).map(|(a, b)| a * b).sum();
                assert_eq!(d, if i == j { 1.0 } else { 0.0 });
            }
        }
        // -90 degrees about +Y: the closed form R_y(t) = [[cos t, 0, sin t], [0, 1, 0], [-sin t, 0, cos t]].
        let t = (-90.0f32).to_radians();
        let p = [0.3, -0.2, 0.7];
        let expect = [t.cos() * p[0] + t.sin() * p[2], p[1], -t.sin() * p[0] + t.cos() * p[2]];
        let got = ShapeNetVersion::V2.to_canonical(p);
        for k in 0..3 {
            assert!((got[k] - expect[k]).abs() < 1e-6, "{got:?} vs {expect:?}");
        }
        assert_eq!(ShapeNetVersion::V1.to_canonical(p), p);
    }

    #[test]
    fn paths_follow_each_layout() {
        let key = ShapeKey::new(Category::Car, "abc");
        let root = Path::new("/r");
        assert_eq!(ShapeNetVersion::V1.mesh_path(root, &key), Path::new("/r/02958343/abc/model.obj"));
        assert_eq!(ShapeNetVersion::V2.mesh_path(root, &key), Path::new("/r/02958343/abc/models/model_normalized.obj"));
        assert_eq!(rendering_dir(root, &key), Path::new("/r/02958343/abc/rendering"));
        assert_eq!(voxel_path(root, &key), Path::new("/r/02958343/abc/model.binvox"));
        assert_eq!("V2".parse::<ShapeNetVersion>().unwrap(), ShapeNetVersion::V2);
        assert_eq!("1".parse::<ShapeNetVersion>().unwrap(), ShapeNetVersion::V1);
        assert!("v3".parse::<ShapeNetVersion>().is_err());
    }
}
