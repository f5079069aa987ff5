//! Closed parts the shapes are assembled from, beyond `geometry::primitives`: rounded boxes,
//! lofts through cross-sections (wings, fuselages, car bodies), mirrored and rotated copies.
//!
//! Every part is a closed, consistently outward-oriented triangle mesh. Parts that straddle
//! the symmetry plane z = 0 are built with vertex sets symmetric about it; the others are
//! built on the +z side and added with [`mirror_z`].

use std::collections::HashMap;
use std::f32::consts::{FRAC_PI_4, PI, TAU};

use crate::Result;
use crate::geometry::{TriMesh, Vec3, cross, dot, norm, sub};

/// A box with rounded edges and corners: the Minkowski sum of a box and a sphere of
/// `radius`, tessellated as a cube-sphere with `steps` segments per rounded quarter.
/// `radius` is clamped so that the flat part of every side keeps some width.
pub fn rounded_box(center: Vec3, half: Vec3, radius: f32, steps: usize) -> Result<TriMesh> {
    let m = steps.max(1);
    let r = radius.clamp(1e-4, 0.9 * half[0].min(half[1]).min(half[2]));
    let inner = half.map(|h| h - r);
    let n = 2 * m + 1; // lattice segments per axis: m rounded, 1 flat, m rounded
    // Lattice coordinate -> (side, direction component of the rounding normal).
    let coord = |a: usize| -> (f32, f32) {
        if a <= m {
            (-1.0, (FRAC_PI_4 * (a as f32 / m as f32 - 1.0)).tan())
        } else {
            (1.0, (FRAC_PI_4 * ((a - m - 1) as f32 / m as f32)).tan())
        }
    };
    let mut index: HashMap<[usize; 3], u32> = HashMap::new();
    let mut vertices: Vec<Vec3> = Vec::new();
    let mut vertex = |l: [usize; 3]| -> u32 {
        *index.entry(l).or_insert_with(|| {
            let c = l.map(coord);
            let d = [c[0].1, c[1].1, c[2].1];
            let len = norm(d);
            let v: Vec3 = std::array::from_fn(|k| center[k] + c[k].0 * inner[k] + r * d[k] / len);
            vertices.push(v);
            (vertices.len() - 1) as u32
        })
    };
    let mut triangles = Vec::new();
    // For the face normal to +axis k, (u, v) = (k+1, k+2) gives u x v = +e_k.
    for k in 0..3 {
        let (u, v) = ((k + 1) % 3, (k + 2) % 3);
        for (side, outward) in [(0usize, false), (n, true)] {
            for i in 0..n {
                for j in 0..n {
                    let at = |di: usize, dj: usize| {
                        let mut l = [0usize; 3];
                        l[k] = side;
                        l[u] = i + di;
                        l[v] = j + dj;
                        l
                    };
                    let q = [vertex(at(0, 0)), vertex(at(1, 0)), vertex(at(1, 1)), vertex(at(0, 1))];
                    if outward {
                        triangles.push([q[0], q[1], q[2]]);
                        triangles.push([q[0], q[2], q[3]]);
                    } else {
                        triangles.push([q[0], q[2], q[1]]);
                        triangles.push([q[0], q[3], q[2]]);
                    }
                }
            }
        }
    }
    TriMesh::new(vertices, triangles)
}

/// A closed tube through `rings` (each a closed polygon with the same number of points, in
/// order around the tube), capped at both ends with fans around the end rings' centroids.
/// The end rings must be star-shaped around their centroids (convex sections are).
pub fn loft(rings: &[Vec<Vec3>]) -> Result<TriMesh> {
    assert!(rings.len() >= 2 && rings[0].len() >= 3, "loft needs two rings of 3+ points");
    let k = rings[0].len();
    assert!(rings.iter().all(|r| r.len() == k), "loft rings must have equal lengths");
    let mut vertices: Vec<Vec3> = rings.iter().flatten().copied().collect();
    let centroid = |r: &[Vec3]| {
        let s = r.iter().fold([0.0f32; 3], |a, p| [a[0] + p[0], a[1] + p[1], a[2] + p[2]]);
        s.map(|c| c / r.len() as f32)
    };
    let last = rings.len() - 1;
    vertices.push(centroid(&rings[0]));
    vertices.push(centroid(&rings[last]));
    let (c0, c1) = ((vertices.len() - 2) as u32, (vertices.len() - 1) as u32);
    let id = |i: usize, j: usize| (i * k + j % k) as u32;
    let mut triangles = Vec::new();
    for i in 0..last {
        for j in 0..k {
            triangles.push([id(i, j), id(i, j + 1), id(i + 1, j + 1)]);
            triangles.push([id(i, j), id(i + 1, j + 1), id(i + 1, j)]);
        }
    }
    for j in 0..k {
        triangles.push([c0, id(0, j + 1), id(0, j)]);
        triangles.push([c1, id(last, j), id(last, j + 1)]);
    }
    Ok(outward(TriMesh::new(vertices, triangles)?))
}

/// Flips every face if the mesh's signed volume is negative (faces pointing inwards).
pub fn outward(mesh: TriMesh) -> TriMesh {
    if signed_volume(&mesh) >= 0.0 {
        return mesh;
    }
    let (v, t) = mesh.into_parts();
    TriMesh::new(v, t.into_iter().map(|[a, b, c]| [a, c, b]).collect()).expect("same indices")
}

/// Volume enclosed by a closed mesh, positive when its faces point outwards.
pub fn signed_volume(mesh: &TriMesh) -> f64 {
    (0..mesh.triangles().len())
        .map(|f| {
            let [a, b, c] = mesh.corners(f);
            dot(a, cross(b, c)) as f64 / 6.0
        })
        .sum()
}

/// The mirror image through the plane z = 0, with faces re-wound to stay outward.
pub fn mirror_z(mesh: &TriMesh) -> TriMesh {
    let v = mesh.vertices().iter().map(|p| [p[0], p[1], -p[2]]).collect();
    let t = mesh.triangles().iter().map(|&[a, b, c]| [a, c, b]).collect();
    TriMesh::new(v, t).expect("same indices")
}

/// Applies a rigid or affine map `f` with positive determinant to every vertex.
pub fn mapped(mesh: &TriMesh, f: impl Fn(Vec3) -> Vec3) -> TriMesh {
    mesh.map_vertices(f).expect("the maps used here keep vertices finite")
}

/// Rotation by `angle` (radians, counter-clockwise seen from +z) about the line through
/// `pivot` parallel to z: it keeps the plane z = 0, so symmetric parts stay symmetric.
pub fn rotate_z(mesh: &TriMesh, angle: f32, pivot: Vec3) -> TriMesh {
    let (s, c) = angle.sin_cos();
    mapped(mesh, |p| {
        let (x, y) = (p[0] - pivot[0], p[1] - pivot[1]);
        [pivot[0] + c * x - s * y, pivot[1] + s * x + c * y, p[2]]
    })
}

/// Rotation by `angle` about the vertical line through `pivot` (counter-clockwise seen from +y).
pub fn rotate_y(mesh: &TriMesh, angle: f32, pivot: Vec3) -> TriMesh {
    let (s, c) = angle.sin_cos();
    mapped(mesh, |p| {
        let (x, z) = (p[0] - pivot[0], p[2] - pivot[2]);
        [pivot[0] + c * x + s * z, p[1], pivot[2] - s * x + c * z]
    })
}

/// Rotation by `angle` about the line through `pivot` parallel to x (counter-clockwise seen
/// from +x: +y turns towards +z).
pub fn rotate_x(mesh: &TriMesh, angle: f32, pivot: Vec3) -> TriMesh {
    let (s, c) = angle.sin_cos();
    mapped(mesh, |p| {
        let (y, z) = (p[1] - pivot[1], p[2] - pivot[2]);
        [p[0], pivot[1] + c * y - s * z, pivot[2] + s * y + c * z]
    })
}

/// A cylinder (or cone frustum) between two points, with an even segment count so that
/// parts centred on z = 0 stay symmetric.
pub fn rod(a: Vec3, b: Vec3, r0: f32, r1: f32, segments: usize) -> Result<TriMesh> {
    crate::geometry::primitives::frustum(a, b, r0, r1, segments.div_ceil(2) * 2)
}

/// A square-section beam from `a` to `b` (a loft of two squares), `half0` and `half1` the
/// half sides at each end; the square's sides are aligned with `side` projected
/// perpendicular to the beam.
pub fn beam(a: Vec3, b: Vec3, half0: f32, half1: f32, side: Vec3) -> Result<TriMesh> {
    let w = unit(sub(b, a));
    let u = unit(sub(side, scale(w, dot(side, w))));
    let v = cross(w, u);
    let square = |c: Vec3, h: f32| {
        [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
            .map(|(su, sv)| add(c, add(scale(u, su * h), scale(v, sv * h))))
            .to_vec()
    };
    loft(&[square(a, half0), square(b, half1)])
}

/// Ring of an ellipse around `center` in the plane x = center.x (radii along y and z).
pub fn ring_yz(center: Vec3, ry: f32, rz: f32, k: usize) -> Vec<Vec3> {
    (0..k)
        .map(|j| {
            let t = TAU * j as f32 / k as f32;
            [center[0], center[1] + ry * t.cos(), center[2] + rz * t.sin()]
        })
        .collect()
}

/// A rounded rectangle in the plane x = `x`, spanning `y0..y1` and `-half_z..half_z`, with
/// corner radius `r` and `steps` segments per corner (4 * (steps + 1) points).
pub fn rounded_rect_yz(x: f32, y0: f32, y1: f32, half_z: f32, r: f32, steps: usize) -> Vec<Vec3> {
    let r = r.min(0.49 * (y1 - y0)).min(0.99 * half_z).max(1e-4);
    let corners = [
        (y1 - r, half_z - r, 0.0),
        (y1 - r, -half_z + r, 0.5 * PI),
        (y0 + r, -half_z + r, PI),
        (y0 + r, half_z - r, 1.5 * PI),
    ];
    let mut ring = Vec::new();
    for (cy, cz, start) in corners {
        for s in 0..=steps {
            let t = start + 0.5 * PI * s as f32 / steps.max(1) as f32;
            ring.push([x, cy + r * t.sin(), cz + r * t.cos()]);
        }
    }
    ring
}

/// A trapezoid-like section for car cabins: bottom half width `half_bottom` at `y0`, top
/// half width `half_top` at `y1`, rounded top corners.
pub fn cabin_section(x: f32, y0: f32, y1: f32, half_bottom: f32, half_top: f32, r: f32) -> Vec<Vec3> {
    let r = r.min(0.45 * (y1 - y0)).min(0.9 * half_top).max(1e-4);
    let mut ring = vec![[x, y0, half_bottom]];
    for s in 0..=3 {
        let t = 0.5 * PI * s as f32 / 3.0;
        ring.push([x, y1 - r + r * t.sin(), half_top - r + r * t.cos()]);
    }
    for s in 0..=3 {
        let t = 0.5 * PI + 0.5 * PI * s as f32 / 3.0;
        ring.push([x, y1 - r + r * t.sin(), -half_top + r + r * t.cos()]);
    }
    ring.push([x, y0, -half_bottom]);
    ring
}

/// NACA 00xx-like symmetric airfoil in the plane z = `z`: leading edge at `le` (x, y),
/// chord along -x, thickness `t * chord`; `2 * m + 1` points. The trailing edge keeps a
/// small thickness so that no face degenerates.
pub fn airfoil_xy(le: [f32; 2], chord: f32, t: f32, z: f32, m: usize) -> Vec<Vec3> {
    let half = |s: f32| {
        let y = 5.0 * t * (0.2969 * s.sqrt() - 0.126 * s - 0.3516 * s * s + 0.2843 * s.powi(3) - 0.1015 * s.powi(4));
        y.max(0.004 * s) * chord
    };
    let s_at = |i: usize| 0.5 * (1.0 - (PI * i as f32 / m as f32).cos());
    let mut ring = vec![[le[0], le[1], z]];
    for i in 1..=m {
        let s = s_at(i);
        ring.push([le[0] - s * chord, le[1] + half(s), z]);
    }
    for i in (1..=m).rev() {
        let s = s_at(i);
        ring.push([le[0] - s * chord, le[1] - half(s), z]);
    }
    ring
}

/// The same airfoil in the plane y = `y` with its thickness along z (for vertical fins):
/// symmetric about z = 0.
pub fn airfoil_xz(le_x: f32, chord: f32, t: f32, y: f32, m: usize) -> Vec<Vec3> {
    airfoil_xy([le_x, 0.0], chord, t, 0.0, m).into_iter().map(|p| [p[0], y, p[1]]).collect()
}

/// Positions of `n` items spaced `spacing` apart and centred on 0, as the positive offsets
/// (to add with their mirror images) and whether one item sits at 0 (odd `n`).
pub fn symmetric_offsets(n: usize, spacing: f32) -> (Vec<f32>, bool) {
    let offsets =
        (0..n).map(|i| (i as f32 - 0.5 * (n as f32 - 1.0)) * spacing).filter(|&o| o > 1e-6 * spacing).collect();
    (offsets, n % 2 == 1)
}

/// The sum `a + b`.
pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `a` scaled by `s`.
pub fn scale(a: Vec3, s: f32) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

fn unit(a: Vec3) -> Vec3 {
    scale(a, 1.0 / norm(a))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every directed edge has exactly one opposite: closed and consistently oriented.
    pub(crate) fn is_closed_oriented(m: &TriMesh) -> bool {
        let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
        for t in m.triangles() {
            for k in 0..3 {
                *edges.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
            }
        }
        edges.iter().all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1))
    }

    #[test]
    fn rounded_box_volume_matches_minkowski_sum() {
        // A box of inner half sides (a, b, c) grown by a ball of radius r has volume
        // 8abc + 8r(ab + bc + ca) + 2 pi r^2 (a + b + c) + 4/3 pi r^3
        // (the box, six face slabs, twelve quarter cylinders, eight ball octants).
        let (half, r) = ([0.5f32, 0.3, 0.2], 0.1f32);
        let m = rounded_box([1.0, 2.0, 3.0], half, r, 12).unwrap();
        let [a, b, c] = half.map(|h| (h - r) as f64);
        let r = r as f64;
        let pi = std::f64::consts::PI;
        let expected = 8.0 * a * b * c
            + 8.0 * r * (a * b + b * c + c * a)
            + 2.0 * pi * r * r * (a + b + c)
            + 4.0 / 3.0 * pi * r.powi(3);
        let v = signed_volume(&m);
        assert!((v / expected - 1.0).abs() < 2e-3, "{v} vs {expected}");
        assert!(is_closed_oriented(&m));
        let bb = m.bounding_box();
        assert!((bb.min[0] - 0.5).abs() < 1e-5 && (bb.max[2] - 3.2).abs() < 1e-5, "{bb:?}");
    }

    #[test]
    fn loft_of_squares_is_a_closed_box() {
        let m = beam([0.0, 0.0, 0.0], [0.0, 2.0, 0.0], 0.5, 0.5, [1.0, 0.0, 0.0]).unwrap();
        assert!((signed_volume(&m) - 2.0).abs() < 1e-5);
        assert!(is_closed_oriented(&m));
        // A frustum of squares: V = h/3 (A0 + A1 + sqrt(A0 A1)).
        let m = beam([0.0, 0.0, 0.0], [0.0, 0.0, 3.0], 0.5, 0.25, [0.0, 1.0, 0.0]).unwrap();
        let expected = 3.0 / 3.0 * (1.0 + 0.25 + 0.5);
        assert!((signed_volume(&m) - expected).abs() < 1e-5);
    }

    #[test]
    fn mirror_and_rotations_keep_volume_and_orientation() {
        let m = rounded_box([0.3, 0.1, 0.4], [0.2, 0.1, 0.1], 0.03, 2).unwrap();
        let v = signed_volume(&m);
        for t in [
            mirror_z(&m),
            rotate_z(&m, 0.4, [0.1, 0.2, 0.0]),
            rotate_y(&m, 1.1, [0.0; 3]),
            rotate_x(&m, -0.3, [0.0, 1.0, 0.0]),
        ] {
            assert!((signed_volume(&t) - v).abs() < 1e-5 * v.abs().max(1.0));
            assert!(is_closed_oriented(&t));
        }
        // rotate_x turns +y towards +z.
        let p = rotate_x(&m, std::f32::consts::FRAC_PI_2, [0.0; 3]);
        assert!((p.vertices()[0][2] - m.vertices()[0][1]).abs() < 1e-6);
    }

    #[test]
    fn offsets_are_centred() {
        assert_eq!(symmetric_offsets(3, 0.5), (vec![0.5], true));
        assert_eq!(symmetric_offsets(4, 1.0), (vec![0.5, 1.5], false));
        assert_eq!(symmetric_offsets(1, 1.0), (vec![], true));
    }

    #[test]
    fn sections_are_symmetric_about_z() {
        let rings = [
            rounded_rect_yz(0.0, 0.1, 0.5, 0.4, 0.1, 3),
            cabin_section(0.0, 0.1, 0.5, 0.4, 0.3, 0.05),
            airfoil_xz(0.0, 1.0, 0.12, 0.0, 6),
            ring_yz([0.0, 0.3, 0.0], 0.2, 0.1, 16),
        ];
        for ring in rings {
            for p in &ring {
                let d = ring.iter().map(|q| norm(sub(*q, [p[0], p[1], -p[2]]))).fold(f32::MAX, f32::min);
                assert!(d < 1e-6, "{p:?}");
            }
        }
    }
}
