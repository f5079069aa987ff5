//! Similarity normalizations `p' = p * scale + offset` fitted to a shape, applied alike to a
//! prediction and its ground truth before they are compared.

use std::fmt;
use std::str::FromStr;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::{Aabb, PointCloud, TriMesh, Vec3, check_finite};
use crate::{Error, Result};

/// Radius of the bounding hemisphere after [`Normalization::hemisphere`]: one unit is a tenth
/// of a 32-cell grid, as in template_ffd's evaluation.
pub const HEMISPHERE_RADIUS: f32 = 3.2;

/// The uniform scale and translation `p' = p * scale + offset` (`scale > 0`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Normalization {
    /// Uniform scale factor (> 0).
    pub scale: f32,
    /// Translation added after scaling.
    pub offset: Vec3,
}

/// Which normalization [`Normalization::fit`] computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NormalizationKind {
    /// [`Normalization::unit_diagonal`].
    UnitDiagonal,
    /// [`Normalization::unit_cube`].
    UnitCube,
    /// [`Normalization::hemisphere`].
    Hemisphere,
}

impl NormalizationKind {
    /// Every kind, in declaration order.
    pub const ALL: [NormalizationKind; 3] = [Self::UnitDiagonal, Self::UnitCube, Self::Hemisphere];

    /// The kebab-case name used in configs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::UnitDiagonal => "unit-diagonal",
            Self::UnitCube => "unit-cube",
            Self::Hemisphere => "hemisphere",
        }
    }
}

impl fmt::Display for NormalizationKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for NormalizationKind {
    type Err = Error;

    /// Accepts the kebab-case name, with `_` for `-` and any letter case.
    fn from_str(s: &str) -> Result<Self> {
        let wanted = s.trim().to_ascii_lowercase().replace('_', "-");
        Self::ALL.into_iter().find(|k| k.name() == wanted).ok_or_else(|| {
            Error::InvalidArgument(format!(
                "unknown normalization {s:?}, expected one of unit-diagonal, unit-cube, hemisphere"
            ))
        })
    }
}

impl Normalization {
    /// The normalization that leaves points unchanged (scale 1, offset 0).
    pub const IDENTITY: Normalization = Normalization { scale: 1.0, offset: [0.0; 3] };

    /// Checks that `scale` is finite and positive and `offset` finite.
    pub fn new(scale: f32, offset: Vec3) -> Result<Self> {
        let n = Normalization { scale, offset };
        n.validate()?;
        Ok(n)
    }

    /// Computes the normalization of the given kind for `points`.
    pub fn fit(kind: NormalizationKind, points: &[Vec3]) -> Result<Self> {
        match kind {
            NormalizationKind::UnitDiagonal => Self::unit_diagonal(points),
            NormalizationKind::UnitCube => Self::unit_cube(points),
            NormalizationKind::Hemisphere => Self::hemisphere(points),
        }
    }

    /// Centres the bounding box at the origin and scales its diagonal to 1 (the convention of
    /// ShapeNetCore v1 models).
    pub fn unit_diagonal(points: &[Vec3]) -> Result<Self> {
        let bbox = bounding_box(points, "unit_diagonal")?;
        Self::centre_and_scale(bbox, f64::from(bbox.diagonal()), "unit_diagonal")
    }

    /// Centres the bounding box at the origin and scales its largest side to 1, so the shape
    /// fits in `[-0.5, 0.5]^3`.
    pub fn unit_cube(points: &[Vec3]) -> Result<Self> {
        let bbox = bounding_box(points, "unit_cube")?;
        let side = bbox.extent().into_iter().fold(0.0f32, f32::max);
        Self::centre_and_scale(bbox, f64::from(side), "unit_cube")
    }

    fn centre_and_scale(bbox: Aabb, size: f64, what: &str) -> Result<Self> {
        if !(size.is_finite() && size > 0.0) {
            return Err(Error::Geometry(format!(
                "{what}: all points are the single point {:?}, there is no size to normalize",
                bbox.min
            )));
        }
        let scale = 1.0 / size;
        let center = bbox.center();
        Self::new(scale as f32, center.map(|c| (-f64::from(c) * scale) as f32))
    }

    /// The evaluation normalization of PSGN-style point-set metrics: the lowest point moves to
    /// `y = 0`, the ground-plane centre `(cx, 0, cz)` of the smallest enclosing hemisphere moves
    /// to the origin, and the hemisphere's radius becomes [`HEMISPHERE_RADIUS`].
    ///
    /// This follows `get_normalization_params` in template_ffd's `eval/normalize.py`
    /// (github.com/jackd/template_ffd): there `vertices[:, 1] -= min(y)`, the centre minimizes
    /// `max |v - (x, 0, z)|^2` (with `scipy.optimize.minimize` from `(0, 0)`), and points map to
    /// `(p - offset) / (radius / 3.2)` with `offset = (x, min(y), z)`. Here the minimax problem
    /// is solved exactly (a Welzl-style minimum enclosing ball, see `min_hemisphere`) instead of
    /// by a local smooth optimizer. template_ffd fits it to the ground-truth mesh's vertices and
    /// applies the same map to the prediction.
    pub fn hemisphere(points: &[Vec3]) -> Result<Self> {
        check_points(points, "hemisphere")?;
        let fit = min_hemisphere(points);
        let radius = fit.r2.sqrt();
        if !(radius.is_finite() && radius > 0.0) {
            return Err(Error::Geometry(format!(
                "hemisphere: all points are the single point {:?}, there is no size to normalize",
                points[0]
            )));
        }
        let scale = f64::from(HEMISPHERE_RADIUS) / radius;
        let centre = [fit.center[0], fit.ground, fit.center[1]];
        Self::new(scale as f32, centre.map(|c| (-c * scale) as f32))
            .map_err(|e| Error::Geometry(format!("hemisphere: radius {radius} cannot be normalized: {e}")))
    }

    /// `p * scale + offset`.
    #[inline]
    pub fn apply_point(&self, p: Vec3) -> Vec3 {
        std::array::from_fn(|k| p[k] * self.scale + self.offset[k])
    }

    /// Applies the map to every point; normals are unchanged (the scale is positive).
    pub fn apply_points(&self, cloud: &PointCloud) -> Result<PointCloud> {
        self.validate()?;
        cloud.scaled_translated(self.scale, self.offset)
    }

    /// Applies the map to every vertex.
    pub fn apply_mesh(&self, mesh: &TriMesh) -> Result<TriMesh> {
        self.validate()?;
        mesh.scaled_translated(self.scale, self.offset)
    }

    /// The inverse map `p = (p' - offset) / scale`. Assumes a valid normalization (every
    /// constructor returns one); `apply_*` reject the result otherwise.
    pub fn inverse(&self) -> Self {
        let inv = 1.0 / f64::from(self.scale);
        Normalization { scale: inv as f32, offset: self.offset.map(|o| (-f64::from(o) * inv) as f32) }
    }

    fn validate(&self) -> Result<()> {
        if !self.scale.is_finite() || self.scale <= 0.0 || !self.offset.iter().all(|o| o.is_finite()) {
            return Err(Error::InvalidArgument(format!(
                "a normalization needs a finite positive scale and a finite offset, got scale {}, offset {:?}",
                self.scale, self.offset
            )));
        }
        Ok(())
    }
}

fn check_points(points: &[Vec3], what: &str) -> Result<()> {
    if points.is_empty() {
        return Err(Error::Geometry(format!("{what}: cannot fit a normalization to zero points")));
    }
    check_finite(points, &format!("{what}: point"))
}

fn bounding_box(points: &[Vec3], what: &str) -> Result<Aabb> {
    check_points(points, what)?;
    Aabb::from_points(points).ok_or_else(|| Error::Geometry(format!("{what}: no points")))
}

/// The smallest hemisphere standing on the plane of the lowest point and holding all points.
#[derive(Debug, Clone, Copy)]
pub(crate) struct HemisphereFit {
    /// `y` of the lowest point: the ground plane.
    pub ground: f64,
    /// `(cx, cz)` of the centre on the ground plane.
    pub center: [f64; 2],
    /// Squared radius: `max |p - (cx, ground, cz)|^2`, evaluated over all points at `center`.
    pub r2: f64,
    /// Indices of the points that define the optimum (1 to 3), for the optimality certificate.
    #[cfg_attr(not(test), allow(dead_code))]
    pub basis: [Option<usize>; 3],
}

/// A point seen from the ground plane: `f(c) = |c - a|^2 + w` is its squared distance from the
/// plane point `c`, with `a = (x, z)` and `w = (y - ground)^2`.
#[derive(Debug, Clone, Copy)]
struct Site {
    a: [f64; 2],
    w: f64,
}

impl Site {
    #[inline]
    fn at(&self, c: [f64; 2]) -> f64 {
        let (dx, dz) = (c[0] - self.a[0], c[1] - self.a[1]);
        dx * dx + dz * dz + self.w
    }
}

/// Solves `min over c of max_i f_i(c)` exactly: a minimum enclosing ball whose centre is held
/// on a plane. Mirroring every point through the plane makes it the ordinary 3D minimum
/// enclosing ball of a symmetric set, whose centre lies on the plane by uniqueness; it is
/// LP-type with bases of at most 3 sites, so Welzl's randomized incremental algorithm (the
/// iterative move-to-front form, fixed shuffle, expected linear time) solves it. The final
/// radius is re-evaluated over every point, so it always encloses them; tests certify the
/// optimality by a Lagrangian lower bound from the basis (see `lower_bound`).
pub(crate) fn min_hemisphere(points: &[Vec3]) -> HemisphereFit {
    let ground = points.iter().map(|p| f64::from(p[1])).fold(f64::INFINITY, f64::min);
    // Work relative to the middle of the footprint, for conditioning.
    let bbox = Aabb::from_points(points).expect("non-empty");
    let mid = [f64::from(bbox.center()[0]), f64::from(bbox.center()[2])];
    let sites: Vec<Site> = points
        .iter()
        .map(|p| {
            let h = f64::from(p[1]) - ground;
            Site { a: [f64::from(p[0]) - mid[0], f64::from(p[2]) - mid[1]], w: h * h }
        })
        .collect();
    let magnitude = sites.iter().map(|s| s.at([0.0; 2])).fold(0.0, f64::max);
    let tol = 1e-12 * magnitude;

    let mut order: Vec<usize> = (0..sites.len()).collect();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(0x5eed));
    let site = |i: usize| sites[order[i]];
    let outside = |d: &Disk, s: Site| s.at(d.c) > d.r2 + tol;
    // Footprints closer than this (squared) count as the same: far below f32 resolution.
    let same_d2 = 1e-24 * magnitude;

    let mut disk = Disk::one(site(0));
    let mut basis = [Some(0), None, None];
    for i in 1..order.len() {
        if !outside(&disk, site(i)) {
            continue;
        }
        disk = Disk::one(site(i));
        basis = [Some(i), None, None];
        for j in 0..i {
            if !outside(&disk, site(j)) {
                continue;
            }
            disk = Disk::two(site(i), site(j), same_d2);
            basis = [Some(i), Some(j), None];
            for k in 0..j {
                if outside(&disk, site(k)) {
                    disk = Disk::three(site(i), site(j), site(k), same_d2);
                    basis = [Some(i), Some(j), Some(k)];
                }
            }
        }
    }
    let r2 = sites.iter().map(|s| s.at(disk.c)).fold(0.0, f64::max);
    HemisphereFit {
        ground,
        center: [disk.c[0] + mid[0], disk.c[1] + mid[1]],
        r2,
        basis: basis.map(|b| b.map(|i| order[i])),
    }
}

/// A candidate centre with the largest `f` over the sites that define it.
#[derive(Debug, Clone, Copy)]
struct Disk {
    c: [f64; 2],
    r2: f64,
}

impl Disk {
    fn at(c: [f64; 2], sites: &[Site]) -> Disk {
        Disk { c, r2: sites.iter().map(|s| s.at(c)).fold(0.0, f64::max) }
    }

    /// The smallest for one site: right above it.
    fn one(s: Site) -> Disk {
        Disk { c: s.a, r2: s.w }
    }

    /// The smallest with both sites on the boundary: `f_i = f_j` is a line perpendicular to
    /// `a_j - a_i`, and `f_i` is smallest on it where it crosses the line through `a_i, a_j`.
    fn two(si: Site, sj: Site, same_d2: f64) -> Disk {
        let d = [sj.a[0] - si.a[0], sj.a[1] - si.a[1]];
        let d2 = d[0] * d[0] + d[1] * d[1];
        if d2 <= same_d2 {
            // Same footprint: the higher site covers the lower one.
            return if sj.w > si.w { Disk::one(sj) } else { Disk::one(si) };
        }
        let t = (d2 + sj.w - si.w) / (2.0 * d2);
        Disk::at([si.a[0] + t * d[0], si.a[1] + t * d[1]], &[si, sj])
    }

    /// The one with all three sites on the boundary: `f_i = f_j = f_k`, two linear equations.
    /// When their footprints are (nearly) collinear the system is singular; then the best of
    /// the smaller candidates is taken, which exact arithmetic would never need.
    fn three(si: Site, sj: Site, sk: Site, same_d2: f64) -> Disk {
        let p = [sj.a[0] - si.a[0], sj.a[1] - si.a[1]];
        let q = [sk.a[0] - si.a[0], sk.a[1] - si.a[1]];
        let det = p[0] * q[1] - p[1] * q[0];
        let (pp, qq) = (p[0] * p[0] + p[1] * p[1], q[0] * q[0] + q[1] * q[1]);
        let all = [si, sj, sk];
        if det.abs() > 1e-10 * (pp * qq).sqrt() {
            // 2 u.p = |p|^2 + w_j - w_i and 2 u.q = |q|^2 + w_k - w_i, with u = c - a_i.
            let (bp, bq) = (0.5 * (pp + sj.w - si.w), 0.5 * (qq + sk.w - si.w));
            let u = [(bp * q[1] - bq * p[1]) / det, (p[0] * bq - q[0] * bp) / det];
            return Disk::at([si.a[0] + u[0], si.a[1] + u[1]], &all);
        }
        [
            Disk::two(si, sj, same_d2),
            Disk::two(si, sk, same_d2),
            Disk::two(sj, sk, same_d2),
            Disk::one(si),
            Disk::one(sj),
            Disk::one(sk),
        ]
        .into_iter()
        .map(|d| Disk::at(d.c, &all))
        .min_by(|a, b| a.r2.total_cmp(&b.r2))
        .expect("six candidates")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    /// Weak duality: for any weights `l` on sites (summing to 1),
    /// `min_c sum l_i f_i(c) = sum l_i f_i(cbar)` with `cbar = sum l_i a_i` is at most
    /// `min_c max_i f_i(c)`. Weights are the barycentric coordinates of the centre in the basis
    /// footprints (any subset, clamped to the simplex), the best bound kept.
    fn lower_bound(points: &[Vec3], fit: &HemisphereFit) -> f64 {
        let site = |i: usize| {
            let p = points[i].map(f64::from);
            Site { a: [p[0], p[2]], w: (p[1] - fit.ground).powi(2) }
        };
        let basis: Vec<Site> = fit.basis.iter().flatten().map(|&i| site(i)).collect();
        let c = fit.center;
        let bound = |ls: &[(f64, Site)]| {
            let cbar = [0, 1].map(|k| ls.iter().map(|(l, s)| l * s.a[k]).sum::<f64>());
            ls.iter().map(|(l, s)| l * s.at(cbar)).sum::<f64>()
        };
        let mut best = f64::NEG_INFINITY;
        for s in &basis {
            best = best.max(bound(&[(1.0, *s)]));
        }
        for (i, si) in basis.iter().enumerate() {
            for sj in &basis[i + 1..] {
                let d = [sj.a[0] - si.a[0], sj.a[1] - si.a[1]];
                let d2 = d[0] * d[0] + d[1] * d[1];
                if d2 > 0.0 {
                    let t = (((c[0] - si.a[0]) * d[0] + (c[1] - si.a[1]) * d[1]) / d2).clamp(0.0, 1.0);
                    best = best.max(bound(&[(1.0 - t, *si), (t, *sj)]));
                }
            }
        }
        if let [si, sj, sk] = basis[..] {
            let (p, q) = ([sj.a[0] - si.a[0], sj.a[1] - si.a[1]], [sk.a[0] - si.a[0], sk.a[1] - si.a[1]]);
            let det = p[0] * q[1] - p[1] * q[0];
            if det != 0.0 {
                let u = [c[0] - si.a[0], c[1] - si.a[1]];
                let lj = ((u[0] * q[1] - u[1] * q[0]) / det).max(0.0);
                let lk = ((p[0] * u[1] - p[1] * u[0]) / det).max(0.0);
                let li = (1.0 - lj - lk).max(0.0);
                let sum = li + lj + lk;
                best = best.max(bound(&[(li / sum, si), (lj / sum, sj), (lk / sum, sk)]));
            }
        }
        best
    }

    fn objective(points: &[Vec3], ground: f64, c: [f64; 2]) -> f64 {
        points
            .iter()
            .map(|p| {
                let p = p.map(f64::from);
                (p[0] - c[0]).powi(2) + (p[1] - ground).powi(2) + (p[2] - c[1]).powi(2)
            })
            .fold(0.0, f64::max)
    }

    fn random_cloud(seed: u64, n: usize) -> Vec<Vec3> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n).map(|_| [rng.random_range(-2.0..3.0), rng.random_range(0.5..4.0), rng.random_range(-1.0..1.5)]).collect()
    }

    #[test]
    fn hemisphere_of_a_known_hemisphere() {
        // Radius 2 about (1, 5, -3), standing on y = 5: the upper half sphere and its base disc.
        let (c, r) = ([1.0f32, 5.0, -3.0], 2.0f32);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut points = Vec::new();
        for i in 0..64 {
            let phi = std::f32::consts::TAU * i as f32 / 64.0;
            points.push([c[0] + r * phi.cos(), c[1], c[2] + r * phi.sin()]); // rim
        }
        while points.len() < 2000 {
            let v: [f32; 3] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if l > 0.1 && l <= 1.0 {
                points.push([c[0] + r * v[0] / l, c[1] + r * v[1].abs() / l, c[2] + r * v[2] / l]);
                points.push([c[0] + r * v[0], c[1], c[2] + r * v[2]]); // base disc
            }
        }
        let n = Normalization::hemisphere(&points).unwrap();
        assert!((n.scale - 3.2 / 2.0).abs() < 1e-6, "{n:?}");
        for k in 0..3 {
            assert!((n.offset[k] + c[k] * 1.6).abs() < 1e-5, "{n:?}");
        }
        let mapped: Vec<Vec3> = points.iter().map(|&p| n.apply_point(p)).collect();
        let max_r = mapped.iter().map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()).fold(0.0, f32::max);
        assert!((max_r - 3.2).abs() < 1e-5, "{max_r}");
        let min_y = mapped.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min);
        assert!(min_y.abs() < 1e-5, "{min_y}");
        assert_eq!(Normalization::fit(NormalizationKind::Hemisphere, &points).unwrap(), n);
    }

    #[test]
    fn hemisphere_centre_is_optimal_against_grid_search_and_certificate() {
        for seed in 0..4u64 {
            let points = random_cloud(seed, 150);
            let fit = min_hemisphere(&points);
            let upper = objective(&points, fit.ground, fit.center);
            assert!((upper - fit.r2).abs() <= 1e-12 * upper);
            let lower = lower_bound(&points, &fit);
            assert!(upper - lower <= 1e-9 * upper, "seed {seed}: gap {} of {upper}", upper - lower);
            // Brute force over a 301^2 grid of centres covering the footprint (which holds the optimum).
            let (n, lo, hi) = (300, [-2.0, -1.0], [3.0, 1.5]);
            let mut grid_best = f64::INFINITY;
            for i in 0..=n {
                for j in 0..=n {
                    let c = [0, 1].map(|k| lo[k] + (hi[k] - lo[k]) * [i, j][k] as f64 / n as f64);
                    grid_best = grid_best.min(objective(&points, fit.ground, c));
                }
            }
            assert!(fit.r2 <= grid_best * (1.0 + 1e-12), "seed {seed}: {} > grid {grid_best}", fit.r2);
            // The nearest grid node is within delta of the optimum and every f_i has gradient
            // 2 |c - a_i| <= 2 * diam there, so the grid is at most 2 diam delta + delta^2 worse.
            let delta = 0.5 * ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2)).sqrt() / n as f64;
            let diam = ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2)).sqrt();
            assert!(grid_best - fit.r2 <= 2.0 * diam * delta + delta * delta, "seed {seed}");
        }
    }

    #[test]
    fn hemisphere_degenerate_inputs_are_certified() {
        let line: Vec<Vec3> = (0..50).map(|i| [i as f32 * 0.1, (i % 7) as f32 * 0.3, i as f32 * 0.2]).collect();
        let square: Vec<Vec3> = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 1.0], [0.0, 0.0, 1.0]].repeat(5);
        let lattice: Vec<Vec3> = (0..100).map(|i| [(i % 10) as f32, ((i / 10) % 3) as f32, (i / 10) as f32]).collect();
        let tower: Vec<Vec3> = (0..20).map(|i| [0.5, i as f32, -0.25]).collect();
        let mut single_tall = random_cloud(9, 40);
        single_tall.push([0.3, 50.0, 0.2]);
        for (name, points) in
            [("line", line), ("square", square), ("lattice", lattice), ("tower", tower), ("tall", single_tall)]
        {
            let fit = min_hemisphere(&points);
            let upper = objective(&points, fit.ground, fit.center);
            let lower = lower_bound(&points, &fit);
            assert!(upper - lower <= 1e-9 * upper, "{name}: gap {} of {upper}", upper - lower);
        }
        // Closed forms: the square's centre (0.5, 0.5), the tower stands on (0.5, -0.25) with height 19.
        let n =
            Normalization::hemisphere(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 1.0], [0.0, 0.0, 1.0]]).unwrap();
        let s = 3.2 / 0.5f32.sqrt();
        assert!(
            (n.scale - s).abs() < 1e-5 && (n.offset[0] + 0.5 * s).abs() < 1e-5 && (n.offset[2] + 0.5 * s).abs() < 1e-5
        );
        let n = Normalization::hemisphere(&(0..20).map(|i| [0.5, i as f32, -0.25]).collect::<Vec<_>>()).unwrap();
        assert!((n.scale - 3.2 / 19.0).abs() < 1e-7, "{n:?}");
    }

    #[test]
    fn box_normalizations_in_closed_form() {
        // Box [1, 4] x [2, 6] x [3, 15]: sides 3, 4, 12, diagonal 13, centre (2.5, 4, 9).
        let points = vec![[1.0, 6.0, 3.0], [4.0, 2.0, 15.0], [2.0, 3.0, 7.0]];
        let d = Normalization::unit_diagonal(&points).unwrap();
        let want = Normalization { scale: 1.0 / 13.0, offset: [-2.5 / 13.0, -4.0 / 13.0, -9.0 / 13.0] };
        assert!(close(d, want), "{d:?}");
        let c = Normalization::unit_cube(&points).unwrap();
        let want = Normalization { scale: 1.0 / 12.0, offset: [-2.5 / 12.0, -4.0 / 12.0, -9.0 / 12.0] };
        assert!(close(c, want), "{c:?}");
        assert_eq!(Normalization::fit(NormalizationKind::UnitCube, &points).unwrap(), c);
        assert_eq!(Normalization::fit(NormalizationKind::UnitDiagonal, &points).unwrap(), d);
        let mapped: Vec<Vec3> = points.iter().map(|&p| c.apply_point(p)).collect();
        assert!(mapped.iter().flatten().all(|v| (-0.5 - 1e-6..=0.5 + 1e-6).contains(v)));
        assert!((mapped[1][2] - 0.5).abs() < 1e-6);
    }

    fn close(a: Normalization, b: Normalization) -> bool {
        (a.scale - b.scale).abs() <= 1e-7 * b.scale && (0..3).all(|k| (a.offset[k] - b.offset[k]).abs() <= 1e-6)
    }

    #[test]
    fn inverse_round_trips_points_and_meshes() {
        let points = random_cloud(2, 200);
        let cloud = PointCloud::with_normals(points.clone(), vec![[0.0, 1.0, 0.0]; 200]).unwrap();
        let mesh = crate::geometry::primitives::cuboid([1.0, -2.0, 0.5], [0.3, 0.7, 2.0]).unwrap();
        for kind in NormalizationKind::ALL {
            let n = Normalization::fit(kind, &points).unwrap();
            let back = n.inverse().apply_points(&n.apply_points(&cloud).unwrap()).unwrap();
            for (p, q) in points.iter().zip(back.points()) {
                assert!((0..3).all(|k| (p[k] - q[k]).abs() <= 1e-5 * (1.0 + p[k].abs())), "{kind}: {p:?} -> {q:?}");
            }
            assert_eq!(back.normals(), cloud.normals());
            let m = n.inverse().apply_mesh(&n.apply_mesh(&mesh).unwrap()).unwrap();
            for (p, q) in mesh.vertices().iter().zip(m.vertices()) {
                assert!((0..3).all(|k| (p[k] - q[k]).abs() <= 1e-5 * (1.0 + p[k].abs())));
            }
            let composed = n.inverse().inverse();
            assert!(close(composed, n));
        }
    }

    #[test]
    fn rejects_bad_input() {
        for kind in NormalizationKind::ALL {
            assert!(matches!(Normalization::fit(kind, &[]), Err(Error::Geometry(_))), "{kind}");
            let err = Normalization::fit(kind, &[[0.0; 3], [1.0, f32::NAN, 0.0]]).unwrap_err();
            assert!(err.to_string().contains("point 1"), "{kind}: {err}");
            let err = Normalization::fit(kind, &[[1.0, 2.0, 3.0]; 4]).unwrap_err();
            assert!(err.to_string().contains("single point"), "{kind}: {err}");
        }
        assert!(Normalization::new(0.0, [0.0; 3]).is_err());
        assert!(Normalization::new(1.0, [f32::INFINITY, 0.0, 0.0]).is_err());
        let bad = Normalization { scale: -1.0, offset: [0.0; 3] };
        let cloud = PointCloud::new(vec![[0.0; 3]]).unwrap();
        assert!(matches!(bad.apply_points(&cloud), Err(Error::InvalidArgument(_))));
        assert_eq!("Unit_Cube".parse::<NormalizationKind>().unwrap(), NormalizationKind::UnitCube);
        assert!("sphere".parse::<NormalizationKind>().is_err());
        let json = serde_json::to_string(&NormalizationKind::UnitDiagonal).unwrap();
        assert_eq!(json, "\"unit-diagonal\"");
        let n = Normalization { scale: 0.5, offset: [1.0, 2.0, 3.0] };
        let back: Normalization = serde_json::from_str(&serde_json::to_string(&n).unwrap()).unwrap();
        assert_eq!(back, n);
    }
}
