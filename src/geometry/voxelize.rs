//! Solid voxelization of a triangle mesh: surface cells by exact triangle/box overlap,
//! interior cells by a flood fill of the outside.

use super::{TriMesh, Vec3, VoxelGrid};
use crate::{Error, Result};

/// The largest grid side accepted (1024^3 cells is already 1 GiB of `bool`s).
pub const MAX_VOXEL_RESOLUTION: usize = 1024;

/// Relative enlargement of the bounding cube in [`voxelize`]: faces on the mesh's bounding
/// box then sit `res * 5e-5` cells inside the grid instead of exactly on its boundary, where
/// rounding could put them a hair outside and lose them.
pub const BOUNDING_CUBE_MARGIN: f32 = 1e-4;

/// Voxelizes `mesh` into a `res^3` grid over its bounding cube.
///
/// The cube is centred on the centre of the mesh's bounding box and its side is the largest
/// extent times `1 + BOUNDING_CUBE_MARGIN`, so the mesh fills the grid along its longest axis.
/// See [`voxelize_in`] for which cells are occupied.
pub fn voxelize(mesh: &TriMesh, res: usize) -> Result<VoxelGrid> {
    let bbox = mesh.bounding_box();
    let extent = bbox.extent().into_iter().fold(0.0f32, f32::max);
    if extent <= 0.0 {
        return Err(Error::Geometry(format!(
            "voxelize: every vertex of the mesh is the point {:?}, its bounding cube is empty",
            bbox.min
        )));
    }
    let scale = extent * (1.0 + BOUNDING_CUBE_MARGIN);
    let center = bbox.center();
    let translate = center.map(|c| c - 0.5 * scale);
    voxelize_in(mesh, res, translate, scale)
}

/// Voxelizes `mesh` into a `res^3` grid over the cube `translate + [0, scale]^3`
/// (the [`VoxelGrid`] placement convention).
///
/// A cell is occupied when its closed box overlaps a triangle (an exact separating-axis test,
/// so cells merely touching a face count) or when it cannot be reached from outside the grid
/// through empty cells (6-connected flood fill seeded at every empty boundary cell). For a
/// closed mesh inside the cube every cell that meets the enclosed solid is occupied (a path of
/// empty cells cannot cross the surface); for a convex solid exactly those are, while a
/// concave one also gets the pockets its surface cells seal off (gaps under a cell wide).
/// An open mesh leaks: its inside is then reached and only the surface cells remain.
/// Parts of the mesh outside the cube are ignored.
pub fn voxelize_in(mesh: &TriMesh, res: usize, translate: Vec3, scale: f32) -> Result<VoxelGrid> {
    if res == 0 || res > MAX_VOXEL_RESOLUTION {
        return Err(Error::InvalidArgument(format!(
            "voxelize: the resolution must be in 1..={MAX_VOXEL_RESOLUTION}, got {res}"
        )));
    }
    let mut grid = VoxelGrid::new([res; 3], translate, scale)?;
    let mut state = vec![EMPTY; res * res * res];
    mark_surface(mesh, res, translate, scale, &mut state);
    flood_outside(res, &mut state);
    for (cell, s) in grid.data_mut().iter_mut().zip(&state) {
        *cell = *s != OUTSIDE;
    }
    Ok(grid)
}

const EMPTY: u8 = 0;
const SURFACE: u8 = 1;
const OUTSIDE: u8 = 2;

/// Marks every cell whose box overlaps a triangle, testing only the cells in each triangle's
/// bounding range. Work happens in grid units (cell `i` spans `[i, i + 1]`), in f64.
fn mark_surface(mesh: &TriMesh, res: usize, translate: Vec3, scale: f32, state: &mut [u8]) {
    let to_grid = res as f64 / scale as f64;
    let verts: Vec<[f64; 3]> = mesh
        .vertices()
        .iter()
        .map(|v| std::array::from_fn(|k| (v[k] as f64 - translate[k] as f64) * to_grid))
        .collect();
    let top = res as f64;
    for t in mesh.triangles() {
        let tri = t.map(|i| verts[i as usize]);
        let mut lo = [0usize; 3];
        let mut hi = [0usize; 3];
        let mut outside = false;
        for k in 0..3 {
            let min = tri[0][k].min(tri[1][k]).min(tri[2][k]);
            let max = tri[0][k].max(tri[1][k]).max(tri[2][k]);
            if max < 0.0 || min > top {
                outside = true;
                break;
            }
            // Closed boxes: a triangle touching the plane x = i also meets cell i - 1.
            lo[k] = (min.ceil() - 1.0).max(0.0) as usize;
            hi[k] = (max.floor() as usize).min(res - 1);
        }
        if outside {
            continue;
        }
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    let i = (x * res + y) * res + z;
                    if state[i] == EMPTY {
                        let center = [x as f64 + 0.5, y as f64 + 0.5, z as f64 + 0.5];
                        if triangle_box_overlap(center, [0.5; 3], tri) {
                            state[i] = SURFACE;
                        }
                    }
                }
            }
        }
    }
}

/// Marks as outside every empty cell reachable from an empty boundary cell (6-connected),
/// which is the same as flooding from a one-cell padding around the grid.
fn flood_outside(res: usize, state: &mut [u8]) {
    let idx = |x: usize, y: usize, z: usize| (x * res + y) * res + z;
    let mut stack: Vec<[u32; 3]> = Vec::new();
    let seed = |x: usize, y: usize, z: usize, state: &mut [u8], stack: &mut Vec<[u32; 3]>| {
        let i = idx(x, y, z);
        if state[i] == EMPTY {
            state[i] = OUTSIDE;
            stack.push([x as u32, y as u32, z as u32]);
        }
    };
    let last = res - 1;
    for a in 0..res {
        for b in 0..res {
            seed(0, a, b, state, &mut stack);
            seed(last, a, b, state, &mut stack);
            seed(a, 0, b, state, &mut stack);
            seed(a, last, b, state, &mut stack);
            seed(a, b, 0, state, &mut stack);
            seed(a, b, last, state, &mut stack);
        }
    }
    while let Some([x, y, z]) = stack.pop() {
        let (x, y, z) = (x as usize, y as usize, z as usize);
        let mut visit = |nx: usize, ny: usize, nz: usize| {
            let i = idx(nx, ny, nz);
            if state[i] == EMPTY {
                state[i] = OUTSIDE;
                stack.push([nx as u32, ny as u32, nz as u32]);
            }
        };
        if x > 0 {
            visit(x - 1, y, z);
        }
        if x < last {
            visit(x + 1, y, z);
        }
        if y > 0 {
            visit(x, y - 1, z);
        }
        if y < last {
            visit(x, y + 1, z);
        }
        if z > 0 {
            visit(x, y, z - 1);
        }
        if z < last {
            visit(x, y, z + 1);
        }
    }
}

/// Whether the triangle `tri` meets the closed box `center ± half` (touching counts).
///
/// The separating axis test of Akenine-Moller ("Fast 3D triangle-box overlap testing", 2001):
/// the 3 box axes, the triangle's normal and the 9 cross products of box axes with triangle
/// edges. Degenerate triangles (segments, points) are handled: their zero axes never separate
/// and the remaining ones are exactly the separating axes of a segment or point.
pub(crate) fn triangle_box_overlap(center: [f64; 3], half: [f64; 3], tri: [[f64; 3]; 3]) -> bool {
    let v = tri.map(|p| [p[0] - center[0], p[1] - center[1], p[2] - center[2]]);
    // Box axes first: the cheapest and most often separating.
    for k in 0..3 {
        let min = v[0][k].min(v[1][k]).min(v[2][k]);
        let max = v[0][k].max(v[1][k]).max(v[2][k]);
        if min > half[k] || max < -half[k] {
            return false;
        }
    }
    let edges = [sub3(v[1], v[0]), sub3(v[2], v[1]), sub3(v[0], v[2])];
    // Triangle plane: the box's projection onto the normal is [-r, r] around 0.
    let n = cross3(edges[0], edges[1]);
    let r = half[0] * n[0].abs() + half[1] * n[1].abs() + half[2] * n[2].abs();
    if dot3(n, v[0]).abs() > r {
        return false;
    }
    for e in edges {
        for axis in [[0.0, -e[2], e[1]], [e[2], 0.0, -e[0]], [-e[1], e[0], 0.0]] {
            // axis = unit_k x e
            let p = [dot3(axis, v[0]), dot3(axis, v[1]), dot3(axis, v[2])];
            let r = half[0] * axis[0].abs() + half[1] * axis[1].abs() + half[2] * axis[2].abs();
            if p[0].min(p[1]).min(p[2]) > r || p[0].max(p[1]).max(p[2]) < -r {
                return false;
            }
        }
    }
    true
}

fn sub3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::primitives::{cuboid, uv_sphere};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::PI;

    /// Distance from `p` to the box `center ± half`.
    fn point_box_distance(p: [f64; 3], center: [f64; 3], half: [f64; 3]) -> f64 {
        let d: Vec<f64> = (0..3).map(|k| ((p[k] - center[k]).abs() - half[k]).max(0.0)).collect();
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
    }

    /// Against a brute force: the distance from the box to a dense barycentric lattice of
    /// points on the triangle (spacing `step` times the edges). A lattice point inside the box
    /// proves overlap; every triangle point is within `max_edge * step` of a lattice point,
    /// so a lattice distance above that proves separation.
    #[test]
    fn triangle_box_overlap_matches_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (center, half) = ([0.5, 0.5, 0.5], [0.5, 0.5, 0.5]);
        let steps = 150;
        let (mut hits, mut misses) = (0, 0);
        for _ in 0..300 {
            let tri: [[f64; 3]; 3] = std::array::from_fn(|_| std::array::from_fn(|_| rng.random_range(-1.0..2.0)));
            let max_edge = (0..3).map(|i| norm3(sub3(tri[i], tri[(i + 1) % 3]))).fold(0.0, f64::max);
            let mut dist = f64::INFINITY;
            for i in 0..=steps {
                for j in 0..=steps - i {
                    let (a, b) = (i as f64 / steps as f64, j as f64 / steps as f64);
                    let p =
                        std::array::from_fn(|k| tri[0][k] + a * (tri[1][k] - tri[0][k]) + b * (tri[2][k] - tri[0][k]));
                    dist = dist.min(point_box_distance(p, center, half));
                }
            }
            let overlap = triangle_box_overlap(center, half, tri);
            if dist == 0.0 {
                assert!(overlap, "{tri:?} has a point inside the box");
                hits += 1;
            } else if dist > max_edge / steps as f64 {
                assert!(!overlap, "{tri:?} is {dist} away from the box");
                misses += 1;
            }
        }
        assert!(hits > 50 && misses > 50, "too few decided cases: {hits} hits, {misses} misses");
    }

    #[test]
    fn triangle_box_overlap_closed_form_cases() {
        let (c, h) = ([0.0; 3], [1.0; 3]);
        // Large triangle around the box in the plane z = 0.5 (no vertex inside the box).
        assert!(triangle_box_overlap(c, h, [[-10.0, -10.0, 0.5], [10.0, -10.0, 0.5], [0.0, 10.0, 0.5]]));
        // Same triangle moved to z = 1 touches the top face; to z = 1.001 it misses.
        assert!(triangle_box_overlap(c, h, [[-10.0, -10.0, 1.0], [10.0, -10.0, 1.0], [0.0, 10.0, 1.0]]));
        assert!(!triangle_box_overlap(c, h, [[-10.0, -10.0, 1.001], [10.0, -10.0, 1.001], [0.0, 10.0, 1.001]]));
        // Plane x + y + z = 3.01 passes just outside the corner (1, 1, 1): only the normal separates.
        let s = 3.01;
        assert!(!triangle_box_overlap(c, h, [[s, 0.0, 0.0], [0.0, s, 0.0], [0.0, 0.0, s]]));
        let s = 2.99;
        assert!(triangle_box_overlap(c, h, [[s, 0.0, 0.0], [0.0, s, 0.0], [0.0, 0.0, s]]));
        // In the plane z = 0 (which cuts the box), beyond the line x + y = 2.1 past the box edge
        // x = y = 1: the bounding boxes overlap, only the axis z x edge = (1, 1, 0) separates.
        assert!(!triangle_box_overlap(c, h, [[1.5, 0.6, 0.0], [0.6, 1.5, 0.0], [2.0, 2.0, 0.0]]));
        assert!(triangle_box_overlap(c, h, [[1.4, 0.5, 0.0], [0.5, 1.4, 0.0], [2.0, 2.0, 0.0]]));
        // Degenerate: a segment through the box, a point inside, a point outside.
        assert!(triangle_box_overlap(c, h, [[-3.0, 0.0, 0.0], [3.0, 0.0, 0.0], [3.0, 0.0, 0.0]]));
        assert!(triangle_box_overlap(c, h, [[0.2, 0.3, 0.4]; 3]));
        assert!(!triangle_box_overlap(c, h, [[1.2, 0.3, 0.4]; 3]));
    }

    fn norm3(a: [f64; 3]) -> f64 {
        dot3(a, a).sqrt()
    }

    /// Cell centres of `grid` in f64, with their occupancy.
    fn cells(grid: &VoxelGrid) -> impl Iterator<Item = ([f64; 3], bool)> + '_ {
        let n = grid.dims();
        (0..n[0]).flat_map(move |x| {
            (0..n[1]).flat_map(move |y| {
                (0..n[2]).map(move |z| (grid.cell_center(x, y, z).map(f64::from), grid.get(x, y, z)))
            })
        })
    }

    // Discretization bound. For a closed convex mesh inside the grid the occupied cells are
    // exactly the cells meeting the solid K, so (with cell side h, diagonal d = h sqrt 3)
    //     vol(K) <= occupied * h^3 <= vol(K + d B)        (B the unit ball),
    // because those cells cover K and each lies within d of K. For convex K Steiner's formula
    // gives vol(K + d B) = vol(K) + A d + M d^2 + 4/3 pi d^3 (A the surface area): the excess
    // is at most about A * d / h^3 cells (surface area x cell diagonal / cell volume).
    // The same argument on cell centres: a centre deeper than d inside has its whole cell
    // inside K (occupied); a centre farther than d outside has its cell disjoint from K (empty).

    #[test]
    fn cuboid_volume_interior_and_outside() {
        let (center, half) = ([0.13f32, -0.21, 0.05], [0.61f32, 0.37, 0.29]);
        let mesh = cuboid(center, half).unwrap();
        let res = 32;
        let grid = voxelize_in(&mesh, res, [-1.0, -1.0, -1.0], 2.0).unwrap();
        let h = 2.0 / res as f64;
        let d = h * 3f64.sqrt();
        let [a, b, c] = half.map(|v| 2.0 * v as f64);
        let volume = a * b * c;
        let area = 2.0 * (a * b + b * c + c * a);
        let mean_width_term = PI * (a + b + c); // M for a box
        let upper = volume + area * d + mean_width_term * d * d + 4.0 / 3.0 * PI * d.powi(3);
        let occupied = grid.occupied_count() as f64 * h.powi(3);
        assert!(occupied >= volume && occupied <= upper, "occupied volume {occupied} not in [{volume}, {upper}]");
        // Tighter for a box: each cell meeting it lies inside the box grown by h per side.
        let box_upper = (a + 2.0 * h) * (b + 2.0 * h) * (c + 2.0 * h);
        assert!(occupied <= box_upper, "{occupied} > {box_upper}");

        let cen = center.map(f64::from);
        let hf = half.map(f64::from);
        let (mut deep, mut far) = (0, 0);
        for (p, occ) in cells(&grid) {
            // Signed distance to the box (negative inside).
            let q: Vec<f64> = (0..3).map(|k| (p[k] - cen[k]).abs() - hf[k]).collect();
            let outside = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
            let sd = if outside > 0.0 { outside } else { q.iter().copied().fold(f64::MIN, f64::max) };
            if sd < -d {
                assert!(occ, "cell at {p:?} is {} deep inside but empty", -sd);
                deep += 1;
            } else if sd > d {
                assert!(!occ, "cell at {p:?} is {sd} outside but occupied");
                far += 1;
            }
        }
        assert!(deep > 100 && far > 1000);
        let centre_cell = center.map(|v| ((v as f64 + 1.0) / h) as usize);
        assert!(grid.get(centre_cell[0], centre_cell[1], centre_cell[2]));
    }

    #[test]
    fn sphere_volume_interior_and_outside() {
        let (center, radius) = ([0.1f32, 0.2, -0.15], 0.7f32);
        let (rings, segments) = (64, 128);
        let mesh = uv_sphere(center, radius, rings, segments).unwrap();
        let grid = voxelize(&mesh, 32).unwrap();
        let h = grid.scale as f64 / 32.0;
        let d = h * 3f64.sqrt();
        let r = radius as f64;
        // The mesh P is inscribed in the sphere: every face's corners are at most
        // alpha = pi / rings + 2 pi / segments apart (one ring step plus one segment step),
        // so P contains the ball of radius r cos(alpha) and lies in the ball of radius r.
        let alpha = PI / rings as f64 + 2.0 * PI / segments as f64;
        let r_in = r * alpha.cos();
        let lower = 4.0 / 3.0 * PI * r_in.powi(3);
        let upper = 4.0 / 3.0 * PI * (r + d).powi(3); // ball + d B, Steiner for a ball
        let occupied = grid.occupied_count() as f64 * h.powi(3);
        assert!(occupied >= lower && occupied <= upper, "occupied volume {occupied} not in [{lower}, {upper}]");

        let cen = center.map(f64::from);
        let (mut deep, mut far) = (0, 0);
        for (p, occ) in cells(&grid) {
            let dist = norm3(sub3(p, cen));
            if dist < r_in - d {
                assert!(occ, "cell at {p:?} (radius {dist}) is deep inside but empty");
                deep += 1;
            } else if dist > r + d {
                assert!(!occ, "cell at {p:?} (radius {dist}) is outside but occupied");
                far += 1;
            }
        }
        assert!(deep > 1000 && far > 1000, "{deep} {far}");
        assert!(grid.get(16, 16, 16) && grid.get(15, 15, 15));
    }

    #[test]
    fn bounding_cube_placement() {
        let (center, half) = ([1.0f32, 2.0, 3.0], [0.5f32, 2.0, 1.0]);
        let grid = voxelize(&cuboid(center, half).unwrap(), 16).unwrap();
        let scale = 4.0 * (1.0 + BOUNDING_CUBE_MARGIN);
        assert!((grid.scale - scale).abs() < 1e-6);
        for k in 0..3 {
            assert!((grid.translate[k] - (center[k] - 0.5 * scale)).abs() < 1e-6);
        }
        // The box spans all 16 cells along y; along x it covers cells 6..=9 (x in [0.5, 1.5]).
        assert!(grid.get(7, 0, 8) && grid.get(7, 15, 8));
        assert!(grid.get(6, 8, 8) && grid.get(9, 8, 8) && !grid.get(5, 8, 8) && !grid.get(10, 8, 8));
    }

    #[test]
    fn open_surface_is_not_filled_and_outside_parts_are_ignored() {
        // One unit square (two triangles) in z = 0.55: only the cell layer z = 5 of a 10^3 grid
        // over [0, 1]^3 gets it; there is no inside to fill.
        let v = vec![[-1.0, -1.0, 0.55], [2.0, -1.0, 0.55], [2.0, 2.0, 0.55], [-1.0, 2.0, 0.55]];
        let mesh = TriMesh::new(v, vec![[0, 1, 2], [0, 2, 3]]).unwrap();
        let grid = voxelize_in(&mesh, 10, [0.0; 3], 1.0).unwrap();
        assert_eq!(grid.occupied_count(), 100);
        assert!((0..10).all(|x| (0..10).all(|y| grid.get(x, y, 5))));
        let far = mesh.scaled_translated(1.0, [0.0, 0.0, 5.0]).unwrap();
        assert_eq!(voxelize_in(&far, 10, [0.0; 3], 1.0).unwrap().occupied_count(), 0);
    }

    #[test]
    fn rejects_bad_arguments() {
        let mesh = cuboid([0.0; 3], [1.0; 3]).unwrap();
        assert!(matches!(voxelize(&mesh, 0), Err(Error::InvalidArgument(_))));
        assert!(matches!(voxelize(&mesh, MAX_VOXEL_RESOLUTION + 1), Err(Error::InvalidArgument(_))));
        assert!(voxelize_in(&mesh, 8, [0.0; 3], 0.0).is_err());
        assert!(voxelize_in(&mesh, 8, [f32::NAN, 0.0, 0.0], 1.0).is_err());
        let point = TriMesh::new(vec![[1.0, 2.0, 3.0]], vec![[0, 0, 0]]).unwrap();
        let err = voxelize(&point, 8).unwrap_err();
        assert!(err.to_string().contains("bounding cube"), "{err}");
    }
}
