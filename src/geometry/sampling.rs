//! Area-weighted uniform sampling of points on a triangle mesh's surface.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{PointCloud, TriMesh, Vec3};
use crate::{Error, Result};

/// Whether [`sample_surface`] gives each point the normal of the face it lies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SurfaceNormals {
    /// Points only.
    Omit,
    /// Each point with the unit normal of its face.
    Compute,
}

/// Draws `n` points uniformly (by area) from the surface of `mesh`, reproducibly from `seed`.
///
/// A face is picked with probability proportional to its area (cumulative areas and a
/// binary search, so the cost is `O(faces + n log faces)`), then a point uniformly inside
/// it by the square-root barycentric rule
/// `p = (1 - sqrt(r1)) a + sqrt(r1) (1 - r2) b + sqrt(r1) r2 c`.
/// Zero-area faces are never picked. With [`SurfaceNormals::Compute`], each point carries the unit
/// normal of its face (counter-clockwise winding).
///
/// Errors: `n == 0` ([`Error::InvalidArgument`]) or a mesh whose faces all have zero area
/// ([`Error::Geometry`]).
pub fn sample_surface(mesh: &TriMesh, n: usize, seed: u64, normals: SurfaceNormals) -> Result<PointCloud> {
    let with_normals = normals == SurfaceNormals::Compute;
    if n == 0 {
        return Err(Error::InvalidArgument("sample_surface: the number of samples must be positive, got 0".into()));
    }
    // Areas in f64: sums over 10^5 faces stay exact enough and tiny faces keep a non-zero weight.
    let faces = mesh.triangles().len();
    let mut cumulative = Vec::with_capacity(faces);
    let mut total = 0.0f64;
    let mut last_positive = None;
    for f in 0..faces {
        let area = 0.5 * norm64(face_cross(corners64(mesh, f)));
        if area > 0.0 {
            last_positive = Some(f);
        }
        total += area;
        cumulative.push(total);
    }
    let Some(last_positive) = last_positive else {
        return Err(Error::Geometry(format!(
            "sample_surface: all {faces} faces of the mesh have zero area, there is no surface to sample"
        )));
    };

    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut points: Vec<Vec3> = Vec::with_capacity(n);
    let mut normals: Vec<Vec3> = if with_normals { Vec::with_capacity(n) } else { Vec::new() };
    for _ in 0..n {
        let target = rng.random::<f64>() * total;
        // First face whose cumulative area exceeds the target: a zero-area face never does,
        // since its cumulative value equals its predecessor's. `target * total` can round up
        // to `total` itself, hence the fallback to the last face with area.
        let f = cumulative.partition_point(|&c| c <= target);
        let f = if f < faces { f } else { last_positive };
        let [a, b, c] = corners64(mesh, f);
        let s = rng.random::<f64>().sqrt();
        let r2 = rng.random::<f64>();
        let (wa, wb, wc) = (1.0 - s, s * (1.0 - r2), s * r2);
        points.push(std::array::from_fn(|k| (wa * a[k] + wb * b[k] + wc * c[k]) as f32));
        if with_normals {
            let nrm = face_cross([a, b, c]);
            let l = norm64(nrm);
            normals.push(std::array::from_fn(|k| (nrm[k] / l) as f32));
        }
    }
    if with_normals { PointCloud::with_normals(points, normals) } else { PointCloud::new(points) }
}

fn corners64(mesh: &TriMesh, f: usize) -> [[f64; 3]; 3] {
    mesh.corners(f).map(|p: Vec3| p.map(f64::from))
}

fn face_cross([a, b, c]: [[f64; 3]; 3]) -> [f64; 3] {
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
}

fn norm64(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{cross, dot, sub};

    /// Two separate triangles in different planes: area 1 (in z = 0) and area 3 (in x = 5).
    fn two_triangles() -> TriMesh {
        let v =
            vec![[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [5.0, 0.0, 0.0], [5.0, 3.0, 0.0], [5.0, 0.0, 2.0]];
        TriMesh::new(v, vec![[0, 1, 2], [3, 4, 5]]).unwrap()
    }

    /// Barycentric coordinates of `p` in triangle `t` and the distance from `t`'s plane.
    fn barycentric(t: [Vec3; 3], p: Vec3) -> ([f32; 3], f32) {
        let n = cross(sub(t[1], t[0]), sub(t[2], t[0]));
        let area2 = dot(n, n);
        let plane_dist = dot(sub(p, t[0]), n) / area2.sqrt();
        let sub_area = |a: Vec3, b: Vec3| dot(cross(sub(a, p), sub(b, p)), n) / area2;
        ([sub_area(t[1], t[2]), sub_area(t[2], t[0]), sub_area(t[0], t[1])], plane_dist)
    }

    #[test]
    fn area_weighted_on_the_surface_with_face_normals() {
        let mesh = two_triangles();
        assert_eq!(mesh.face_areas(), vec![1.0, 3.0]);
        let n = 100_000;
        let cloud = sample_surface(&mesh, n, 7, SurfaceNormals::Compute).unwrap();
        assert_eq!(cloud.len(), n);
        let face_normals = mesh.face_normals();
        let mut in_first = 0usize;
        for (p, nrm) in cloud.points().iter().zip(cloud.normals().unwrap()) {
            // Each triangle lies in its own plane (z = 0 or x = 5), which tells them apart.
            let f = if p[2].abs() < 1e-6 && p[0] < 4.0 { 0 } else { 1 };
            in_first += (f == 0) as usize;
            let (bary, plane_dist) = barycentric(mesh.corners(f), *p);
            assert!(plane_dist.abs() < 1e-5, "{p:?} is {plane_dist} off face {f}'s plane");
            assert!(bary.iter().all(|&b| (-1e-5..=1.0 + 1e-5).contains(&b)), "{p:?} bary {bary:?}");
            assert!((bary.iter().sum::<f32>() - 1.0).abs() < 1e-5);
            assert_eq!(*nrm, face_normals[f]);
        }
        let share = in_first as f64 / n as f64;
        assert!((share - 0.25).abs() < 0.02 * 0.25, "share of the area-1 face {share}, want 1/4");
        assert!(((1.0 - share) - 0.75).abs() < 0.02 * 0.75, "share of the area-3 face {}", 1.0 - share);
    }

    #[test]
    fn uniform_inside_a_triangle() {
        // The sqrt rule is uniform: the share of samples in the corner sub-triangle cut at half
        // the edge lengths (a quarter of the area) is 1/4; a naive (r1, r2) rule gives 1/2.
        let mesh = TriMesh::new(vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]]).unwrap();
        let cloud = sample_surface(&mesh, 40_000, 3, SurfaceNormals::Omit).unwrap();
        let near_a = cloud.points().iter().filter(|p| p[0] + p[1] < 0.5).count() as f64 / 40_000.0;
        assert!((near_a - 0.25).abs() < 0.01, "{near_a}");
    }

    #[test]
    fn seeded() {
        let mesh = two_triangles();
        let a = sample_surface(&mesh, 500, 11, SurfaceNormals::Omit).unwrap();
        let b = sample_surface(&mesh, 500, 11, SurfaceNormals::Omit).unwrap();
        let c = sample_surface(&mesh, 500, 12, SurfaceNormals::Omit).unwrap();
        assert_eq!(a, b);
        assert_ne!(a.points(), c.points());
        assert!(a.normals().is_none());
    }

    #[test]
    fn zero_area_faces_are_never_picked() {
        // Degenerate faces first, between and last, where an off-by-one would land.
        let v = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [2.0, 2.0, 2.0], [3.0, 3.0, 3.0]];
        let t = vec![[3, 3, 3], [0, 1, 2], [3, 4, 4], [3, 4, 3]];
        let mesh = TriMesh::new(v, t).unwrap();
        let cloud = sample_surface(&mesh, 20_000, 5, SurfaceNormals::Compute).unwrap();
        assert!(cloud.points().iter().all(|p| p[2] == 0.0 && p[0] + p[1] <= 1.0 + 1e-6));
        assert!(cloud.normals().unwrap().iter().all(|n| *n == [0.0, 0.0, 1.0]));
    }

    #[test]
    fn rejects_no_samples_and_no_surface() {
        let mesh = two_triangles();
        assert!(matches!(sample_surface(&mesh, 0, 0, SurfaceNormals::Omit), Err(Error::InvalidArgument(_))));
        let flat = TriMesh::new(vec![[0.0; 3], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0]], vec![[0, 1, 2], [0, 0, 1]]).unwrap();
        let err = sample_surface(&flat, 10, 0, SurfaceNormals::Omit).unwrap_err();
        assert!(matches!(err, Error::Geometry(_)) && err.to_string().contains("zero area"), "{err}");
    }
}
