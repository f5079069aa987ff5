//! Closed primitive meshes (outward, counter-clockwise faces): the building blocks of the
//! synthetic shapes and of closed-form test cases.

use super::{TriMesh, Vec3, cross, norm, sub};
use crate::Result;

// Every constructor builds its faces from its own vertex numbering, so `TriMesh::new` can only
// reject the caller's numbers: a non-finite centre, size or radius is an `Error::Geometry`.

/// An axis-aligned box with the given centre and half extents.
pub fn cuboid(center: Vec3, half: Vec3) -> Result<TriMesh> {
    let [cx, cy, cz] = center;
    let [hx, hy, hz] = half;
    let v: Vec<Vec3> = (0..8)
        .map(|i| {
            [
                cx + if i & 1 == 0 { -hx } else { hx },
                cy + if i & 2 == 0 { -hy } else { hy },
                cz + if i & 4 == 0 { -hz } else { hz },
            ]
        })
        .collect();
    // Two triangles per face, wound so the normal points out of the box.
    let quads: [[u32; 4]; 6] = [
        [0, 4, 6, 2], // -x
        [1, 3, 7, 5], // +x
        [0, 1, 5, 4], // -y
        [2, 6, 7, 3], // +y
        [0, 2, 3, 1], // -z
        [4, 5, 7, 6], // +z
    ];
    let t = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
    TriMesh::new(v, t)
}

/// A UV sphere with `rings` latitude bands and `segments` longitude slices.
pub fn uv_sphere(center: Vec3, radius: f32, rings: usize, segments: usize) -> Result<TriMesh> {
    let (rings, segments) = (rings.max(2), segments.max(3));
    let mut v = vec![[center[0], center[1] + radius, center[2]]];
    for r in 1..rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            v.push([
                center[0] + radius * theta.sin() * phi.cos(),
                center[1] + radius * theta.cos(),
                center[2] - radius * theta.sin() * phi.sin(),
            ]);
        }
    }
    v.push([center[0], center[1] - radius, center[2]]);
    let bottom = (v.len() - 1) as u32;
    let ring = |r: usize, s: usize| (1 + (r - 1) * segments + s % segments) as u32;
    let mut t = Vec::new();
    for s in 0..segments {
        t.push([0, ring(1, s), ring(1, s + 1)]);
        t.push([bottom, ring(rings - 1, s + 1), ring(rings - 1, s)]);
    }
    for r in 1..rings - 1 {
        for s in 0..segments {
            let (a, b, c, d) = (ring(r, s), ring(r, s + 1), ring(r + 1, s), ring(r + 1, s + 1));
            t.push([a, c, d]);
            t.push([a, d, b]);
        }
    }
    TriMesh::new(v, t)
}

/// A closed frustum (a cylinder when `r0 == r1`) from `a` (radius `r0`) to `b` (radius `r1`).
pub fn frustum(a: Vec3, b: Vec3, r0: f32, r1: f32, segments: usize) -> Result<TriMesh> {
    let segments = segments.max(3);
    let axis = sub(b, a);
    let len = norm(axis).max(f32::MIN_POSITIVE);
    let w = [axis[0] / len, axis[1] / len, axis[2] / len];
    let helper = if w[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let u = {
        let c = cross(w, helper);
        let l = norm(c);
        [c[0] / l, c[1] / l, c[2] / l]
    };
    let v2 = cross(w, u);
    let mut v = Vec::with_capacity(2 * segments + 2);
    for (base, r) in [(a, r0), (b, r1)] {
        for s in 0..segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            let (c, sn) = (phi.cos() * r, phi.sin() * r);
            v.push([base[0] + c * u[0] + sn * v2[0], base[1] + c * u[1] + sn * v2[1], base[2] + c * u[2] + sn * v2[2]]);
        }
    }
    v.push(a);
    v.push(b);
    let n = segments as u32;
    let (ca, cb) = (2 * n, 2 * n + 1);
    let mut t = Vec::new();
    for s in 0..n {
        let s1 = (s + 1) % n;
        t.push([s, s1, n + s1]);
        t.push([s, n + s1, n + s]);
        t.push([ca, s1, s]);
        t.push([cb, n + s, n + s1]);
    }
    TriMesh::new(v, t)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Signed volume by the divergence theorem: positive iff faces point outward.
    fn volume(m: &TriMesh) -> f64 {
        (0..m.triangles().len())
            .map(|f| {
                let [a, b, c] = m.corners(f);
                super::super::dot(a, cross(b, c)) as f64 / 6.0
            })
            .sum()
    }

    #[test]
    fn closed_outward_with_known_volume() {
        let b = cuboid([1.0, 2.0, 3.0], [0.5, 1.0, 1.5]).unwrap();
        assert!((volume(&b) - 6.0).abs() < 1e-5);
        let s = uv_sphere([0.0; 3], 1.0, 64, 128).unwrap();
        assert!((volume(&s) - 4.0 / 3.0 * std::f64::consts::PI).abs() < 0.01);
        let c = frustum([0.0, 0.0, 0.0], [0.0, 2.0, 0.0], 1.0, 1.0, 256).unwrap();
        assert!((volume(&c) - 2.0 * std::f64::consts::PI).abs() < 0.01, "{}", volume(&c));
    }

    #[test]
    fn non_finite_input_is_an_error_not_a_panic() {
        use crate::Error;
        assert!(matches!(cuboid([0.0; 3], [f32::NAN, 1.0, 1.0]), Err(Error::Geometry(_))));
        assert!(matches!(uv_sphere([f32::INFINITY, 0.0, 0.0], 1.0, 4, 6), Err(Error::Geometry(_))));
        assert!(matches!(frustum([0.0; 3], [0.0, 1.0, 0.0], f32::NAN, 1.0, 8), Err(Error::Geometry(_))));
    }
}
