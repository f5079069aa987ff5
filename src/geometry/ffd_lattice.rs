//! The CPU half of trivariate Bernstein free-form deformation (Sederberg & Parry 1986):
//! the control lattice over a template's bounding box and the Bernstein basis of points in it.
//!
//! Pure geometry, no tensors: the data pipeline precomputes the basis of each template once
//! and `ops::ffd` turns it into a tensor. Conventions (shared with tests/refdata):
//! - `(s, t, u) = (p - bbmin) / (bbmax - bbmin)` per axis;
//! - control point `P_ijk = bbmin + (i/l, j/m, k/n) * (bbmax - bbmin)` for degree `(l, m, n)`;
//! - flattened control index `c = i*(m+1)*(n+1) + j*(n+1) + k`;
//! - basis `B[p, c] = b_{l,i}(s) b_{m,j}(t) b_{n,k}(u)` with `b_{d,i}(x) = C(d,i) x^i (1-x)^(d-i)`,
//!   so that `p' = B (P + D)` for control-point offsets `D` (`[C, 3]`, same order).
//!
//! Points outside the box are not clamped: the same polynomials are evaluated there
//! (extrapolation). The result is still smooth in `p` and in `D`, and exact for `D = 0`,
//! because Bernstein polynomials reproduce linear functions (`sum_i (i/d) b_{d,i}(x) = x`,
//! also for `x` outside `[0, 1]`). Far outside the box the basis values grow like `|x|^d`,
//! so offsets move such points much more than points inside.

use rayon::prelude::*;

use super::{Aabb, TriMesh, Vec3, check_finite};
use crate::{Error, Result};

/// Highest supported degree per axis. 12 gives 13^3 = 2197 control points; beyond that
/// the basis of a point cloud no longer fits a sensible memory budget and the
/// polynomials are badly conditioned in f32.
pub const MAX_FFD_DEGREE: usize = 12;

/// Below this many points the basis is built on the calling thread.
const PARALLEL_MIN_POINTS: usize = 4096;

/// A box whose extent along an axis is at most this fraction of its largest extent is
/// flat: `s, t, u` would divide by (nearly) zero and the control points along that axis
/// would coincide in f32.
const FLAT_RELATIVE_EXTENT: f64 = 1e-6;

/// A Bernstein control lattice of degree `(l, m, n)` (`(l+1)(m+1)(n+1)` control points)
/// spanning an axis-aligned box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FfdLattice {
    /// The box the control points span.
    pub bbox: Aabb,
    /// Degree `(l, m, n)` along x, y, z, each in `1..=MAX_FFD_DEGREE`.
    pub degree: [usize; 3],
}

impl FfdLattice {
    /// The lattice of degree `degree` over `bbox`.
    ///
    /// Fails when a degree is 0 or above [`MAX_FFD_DEGREE`], when a corner is not finite,
    /// or when the box is flat along an axis (extent 0, or at most 1e-6 of the largest extent).
    pub fn new(bbox: Aabb, degree: [usize; 3]) -> Result<Self> {
        for (a, &d) in degree.iter().enumerate() {
            if d == 0 || d > MAX_FFD_DEGREE {
                return Err(Error::InvalidArgument(format!(
                    "FFD degree along {} is {d}; expected 1..={MAX_FFD_DEGREE}",
                    AXES[a]
                )));
            }
        }
        check_finite(&[bbox.min, bbox.max], "FFD lattice box corner")?;
        let ext = bbox.extent().map(f64::from);
        let largest = ext.iter().copied().fold(0.0, f64::max);
        for a in 0..3 {
            if !(ext[a] > FLAT_RELATIVE_EXTENT * largest) {
                return Err(Error::Geometry(format!(
                    "FFD lattice box is flat along {}: extent {} (min {:?}, max {:?}); \
                     (p - bbmin)/(bbmax - bbmin) would divide by zero",
                    AXES[a], ext[a], bbox.min, bbox.max
                )));
            }
        }
        Ok(FfdLattice { bbox, degree })
    }

    /// The lattice of degree `degree` over the bounding box of `points` (a template).
    ///
    /// Fails for no points, a non-finite coordinate, or a box that is flat along an axis
    /// (for example a planar template).
    pub fn from_points(points: &[Vec3], degree: [usize; 3]) -> Result<Self> {
        check_finite(points, "FFD template point")?;
        let bbox = Aabb::from_points(points)
            .ok_or_else(|| Error::Geometry("an FFD lattice needs at least one template point".into()))?;
        Self::new(bbox, degree)
    }

    /// Control points per axis: `[l+1, m+1, n+1]`.
    pub fn lattice_shape(&self) -> [usize; 3] {
        self.degree.map(|d| d + 1)
    }

    /// `(l+1)(m+1)(n+1)`.
    pub fn num_control_points(&self) -> usize {
        self.lattice_shape().iter().product()
    }

    /// The undeformed control points `P_ijk` in flattened order `c = i*(m+1)(n+1) + j*(n+1) + k`.
    pub fn control_points(&self) -> Vec<Vec3> {
        self.control_points_f64().iter().map(|p| p.map(|v| v as f32)).collect()
    }

    fn control_points_f64(&self) -> Vec<[f64; 3]> {
        let [l, m, n] = self.degree;
        let (min, ext) = (self.bbox.min.map(f64::from), self.bbox.extent().map(f64::from));
        let coord = |a: usize, i: usize, d: usize| min[a] + ext[a] * i as f64 / d as f64;
        let mut out = Vec::with_capacity(self.num_control_points());
        for i in 0..=l {
            for j in 0..=m {
                for k in 0..=n {
                    out.push([coord(0, i, l), coord(1, j, m), coord(2, k, n)]);
                }
            }
        }
        out
    }

    /// The Bernstein basis of `points`, row-major `N x C` (`C` = [`num_control_points`](Self::num_control_points)),
    /// computed in f64 and rounded to f32. Rows sum to 1. Parallel for large `N`.
    ///
    /// Fails on a non-finite coordinate.
    pub fn basis(&self, points: &[Vec3]) -> Result<Vec<f32>> {
        check_finite(points, "FFD point")?;
        let c = self.num_control_points();
        let mut out = vec![0f32; points.len() * c];
        if points.len() < PARALLEL_MIN_POINTS {
            for (p, row) in points.iter().zip(out.chunks_exact_mut(c)) {
                self.basis_row(*p, row);
            }
        } else {
            // Blocks of rows keep the per-task overhead small against 64 products per row.
            const ROWS: usize = 256;
            out.par_chunks_mut(ROWS * c).zip(points.par_chunks(ROWS)).for_each(|(rows, pts)| {
                for (p, row) in pts.iter().zip(rows.chunks_exact_mut(c)) {
                    self.basis_row(*p, row);
                }
            });
        }
        Ok(out)
    }

    /// `p' = B (P + D)` on the CPU in f64, for points and meshes at inference time.
    /// `offsets` are the `C` control-point offsets in flattened order.
    pub fn deform_points(&self, points: &[Vec3], offsets: &[Vec3]) -> Result<Vec<Vec3>> {
        let c = self.num_control_points();
        if offsets.len() != c {
            return Err(Error::shape(
                "FfdLattice::deform_points",
                format!("expected {c} control-point offsets for degree {:?}, got {}", self.degree, offsets.len()),
            ));
        }
        check_finite(points, "FFD point")?;
        check_finite(offsets, "FFD control-point offset")?;
        let moved: Vec<[f64; 3]> = self
            .control_points_f64()
            .iter()
            .zip(offsets)
            .map(|(p, d)| [0, 1, 2].map(|a| p[a] + f64::from(d[a])))
            .collect();
        let deform = |p: &Vec3| {
            let (mut q, mut c) = ([0f64; 3], 0);
            self.for_each_weight(*p, |w| {
                for a in 0..3 {
                    q[a] += w * moved[c][a];
                }
                c += 1;
            });
            q.map(|v| v as f32)
        };
        let out: Vec<Vec3> = if points.len() < PARALLEL_MIN_POINTS {
            points.iter().map(deform).collect()
        } else {
            points.par_iter().map(deform).collect()
        };
        check_finite(&out, "deformed FFD point")?;
        Ok(out)
    }

    /// A mesh with every vertex deformed by [`deform_points`](Self::deform_points); same triangles.
    /// Use the lattice of the template the offsets were predicted for.
    pub fn deform_mesh(&self, mesh: &TriMesh, offsets: &[Vec3]) -> Result<TriMesh> {
        let vertices = self.deform_points(mesh.vertices(), offsets)?;
        TriMesh::new(vertices, mesh.triangles().to_vec())
    }

    fn basis_row(&self, p: Vec3, row: &mut [f32]) {
        let mut out = row.iter_mut();
        self.for_each_weight(p, |w| {
            if let Some(o) = out.next() {
                *o = w as f32;
            }
        });
    }

    /// Calls `f` with each basis value of `p` in f64, in control-point order: the outer
    /// product of the three univariate Bernstein vectors.
    fn for_each_weight(&self, p: Vec3, mut f: impl FnMut(f64)) {
        let (min, ext) = (self.bbox.min.map(f64::from), self.bbox.extent().map(f64::from));
        let [bs, bt, bu] = [0, 1, 2].map(|a| bernstein(self.degree[a], (f64::from(p[a]) - min[a]) / ext[a]));
        let [l, m, n] = self.degree;
        for wi in &bs[..=l] {
            for wj in &bt[..=m] {
                let wij = wi * wj;
                for wk in &bu[..=n] {
                    f(wij * wk);
                }
            }
        }
    }
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// `[b_{d,0}(x), ..., b_{d,d}(x)]`, `b_{d,i}(x) = C(d,i) x^i (1-x)^(d-i)`.
fn bernstein(d: usize, x: f64) -> [f64; MAX_FFD_DEGREE + 1] {
    let mut out = [0f64; MAX_FFD_DEGREE + 1];
    let y = 1.0 - x;
    let mut binom = 1.0; // C(d, i), updated in place
    for (i, o) in out.iter_mut().enumerate().take(d + 1) {
        *o = binom * x.powi(i as i32) * y.powi((d - i) as i32);
        binom = binom * (d - i) as f64 / (i + 1) as f64;
    }
    out
}

/// A deliberately plain second implementation, for tests: the textbook triple sum of
/// Sederberg & Parry with binomials from factorials and its own lattice construction.
#[cfg(test)]
pub(crate) mod naive {
    use crate::geometry::{Aabb, Vec3};

    fn binomial(n: usize, k: usize) -> f64 {
        let fact = |x: usize| (1..=x).map(|v| v as f64).product::<f64>();
        fact(n) / (fact(k) * fact(n - k))
    }

    /// `p' = sum_ijk (P_ijk + D[i][j][k]) B_{l,i}(s) B_{m,j}(t) B_{n,k}(u)`, in f64.
    pub fn ffd(bbox: &Aabb, degree: [usize; 3], offsets: &[Vec<Vec<[f64; 3]>>], p: Vec3) -> [f64; 3] {
        let [l, m, n] = degree;
        let lo = bbox.min.map(f64::from);
        let hi = bbox.max.map(f64::from);
        let stu: Vec<f64> = (0..3).map(|a| (f64::from(p[a]) - lo[a]) / (hi[a] - lo[a])).collect();
        let b = |deg: usize, i: usize, x: f64| binomial(deg, i) * x.powi(i as i32) * (1.0 - x).powi((deg - i) as i32);
        let mut out = [0.0; 3];
        for i in 0..=l {
            for j in 0..=m {
                for k in 0..=n {
                    let frac = [i as f64 / l as f64, j as f64 / m as f64, k as f64 / n as f64];
                    let w = b(l, i, stu[0]) * b(m, j, stu[1]) * b(n, k, stu[2]);
                    for a in 0..3 {
                        let control = lo[a] + frac[a] * (hi[a] - lo[a]) + offsets[i][j][k][a];
                        out[a] += w * control;
                    }
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    fn random_points(rng: &mut ChaCha8Rng, n: usize, lo: Vec3, hi: Vec3) -> Vec<Vec3> {
        (0..n).map(|_| [0, 1, 2].map(|a| rng.random_range(lo[a]..hi[a]))).collect()
    }

    #[test]
    fn partition_of_unity_and_linear_precision_inside_and_outside() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for degree in [[3, 3, 3], [2, 3, 4], [1, 5, 2]] {
            let template = random_points(&mut rng, 200, [-1.0, 0.5, 2.0], [1.0, 2.0, 2.5]);
            let lattice = FfdLattice::from_points(&template, degree).unwrap();
            let mut pts = template.clone();
            // Up to ~10% of the extent outside the box on every side.
            pts.extend(random_points(&mut rng, 100, [-1.2, 0.35, 1.95], [1.2, 2.15, 2.55]));
            let basis = lattice.basis(&pts).unwrap();
            let cps = lattice.control_points();
            let c = lattice.num_control_points();
            assert_eq!(c, (degree[0] + 1) * (degree[1] + 1) * (degree[2] + 1));
            for (p, row) in pts.iter().zip(basis.chunks_exact(c)) {
                let sum: f64 = row.iter().map(|&w| f64::from(w)).sum();
                assert!((sum - 1.0).abs() < 1e-6, "degree {degree:?}: row sum {sum}");
                // Linear precision: f(x) = 0.3x - 1.2y + 2z + 0.7 is reproduced from f(P_c).
                let f = |q: Vec3| 0.3 * f64::from(q[0]) - 1.2 * f64::from(q[1]) + 2.0 * f64::from(q[2]) + 0.7;
                let interp: f64 = row.iter().zip(&cps).map(|(&w, &q)| f64::from(w) * f(q)).sum();
                assert!((interp - f(*p)).abs() < 1e-5, "degree {degree:?}: {interp} vs {}", f(*p));
            }
        }
    }

    #[test]
    fn zero_offsets_are_the_identity_inside_and_outside_the_box() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let template = random_points(&mut rng, 300, [0.0; 3], [1.0; 3]);
        let lattice = FfdLattice::from_points(&template, [3, 3, 3]).unwrap();
        let mut pts = template.clone();
        pts.extend(random_points(&mut rng, 300, [-0.2; 3], [1.2; 3]));
        let out = lattice.deform_points(&pts, &vec![[0.0; 3]; 64]).unwrap();
        for (p, q) in pts.iter().zip(&out) {
            for a in 0..3 {
                assert!((p[a] - q[a]).abs() <= 1e-6, "{p:?} -> {q:?}");
            }
        }
    }

    #[test]
    fn matches_the_naive_triple_sum_for_degree_2_3_4() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let degree = [2, 3, 4];
        let template = random_points(&mut rng, 100, [-0.5, 0.0, 1.0], [0.5, 3.0, 1.5]);
        let lattice = FfdLattice::from_points(&template, degree).unwrap();
        let grid: Vec<Vec<Vec<[f64; 3]>>> = (0..3)
            .map(|_| {
                (0..4)
                    .map(|_| (0..5).map(|_| [0; 3].map(|_| rng.random_range(-0.2..0.2f32) as f64)).collect())
                    .collect()
            })
            .collect();
        let mut flat = Vec::new();
        for plane in &grid {
            for row in plane {
                for d in row {
                    flat.push(d.map(|v| v as f32));
                }
            }
        }
        let mut pts = template.clone();
        pts.extend(random_points(&mut rng, 50, [-0.6, -0.3, 0.95], [0.6, 3.3, 1.55]));
        let out = lattice.deform_points(&pts, &flat).unwrap();
        // The f32 basis rounded once, against the naive f64 sum.
        let basis = lattice.basis(&pts).unwrap();
        let cps = lattice.control_points();
        for (n, p) in pts.iter().enumerate() {
            let want = naive::ffd(&lattice.bbox, degree, &grid, *p);
            let row = &basis[n * 60..(n + 1) * 60];
            for a in 0..3 {
                assert!((f64::from(out[n][a]) - want[a]).abs() < 1e-5, "point {n}: {:?} vs {want:?}", out[n]);
                let via_basis: f64 =
                    row.iter().zip(&cps).zip(&flat).map(|((&w, q), d)| f64::from(w) * f64::from(q[a] + d[a])).sum();
                assert!((via_basis - want[a]).abs() < 1e-5, "point {n}: basis gives {via_basis}, naive {}", want[a]);
            }
        }
    }

    #[test]
    fn control_points_follow_the_reference_order() {
        let bbox = Aabb { min: [0.0, 10.0, -4.0], max: [3.0, 12.0, 4.0] };
        let lattice = FfdLattice::new(bbox, [3, 2, 4]).unwrap();
        let cps = lattice.control_points();
        assert_eq!(cps.len(), 4 * 3 * 5);
        // c = i*(m+1)(n+1) + j*(n+1) + k with P = bbmin + (i/l, j/m, k/n) * extent.
        let (i, j, k) = (2, 1, 3);
        assert_eq!(cps[i * 15 + j * 5 + k], [2.0, 11.0, 2.0]);
        assert_eq!(cps[59], [3.0, 12.0, 4.0]);
    }

    #[test]
    fn parallel_basis_equals_serial_rows() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let pts = random_points(&mut rng, PARALLEL_MIN_POINTS + 300, [0.0; 3], [1.0; 3]);
        let lattice = FfdLattice::from_points(&pts, [3, 3, 3]).unwrap();
        let all = lattice.basis(&pts).unwrap();
        let tail = lattice.basis(&pts[PARALLEL_MIN_POINTS..]).unwrap();
        assert_eq!(&all[PARALLEL_MIN_POINTS * 64..], &tail[..]);
    }

    #[test]
    fn rejects_flat_boxes_non_finite_points_and_bad_degrees() {
        let flat = [[0.0, 0.0, 1.0], [1.0, 2.0, 1.0], [0.5, 1.0, 1.0]];
        let e = FfdLattice::from_points(&flat, [3, 3, 3]).unwrap_err().to_string();
        assert!(e.contains("flat along z") && e.contains("divide by zero"), "{e}");
        let e = FfdLattice::from_points(&[[1.0, 2.0, 3.0]], [3, 3, 3]).unwrap_err().to_string();
        assert!(e.contains("flat along x"), "{e}");
        let e = FfdLattice::from_points(&[], [3, 3, 3]).unwrap_err().to_string();
        assert!(e.contains("at least one"), "{e}");
        let nan = [[0.0, 0.0, 0.0], [1.0, f32::NAN, 1.0]];
        let e = FfdLattice::from_points(&nan, [3, 3, 3]).unwrap_err().to_string();
        assert!(e.contains("point 1") && e.contains("non-finite"), "{e}");
        let lattice = FfdLattice::from_points(&[[0.0; 3], [1.0; 3]], [3, 3, 3]).unwrap();
        let e = lattice.basis(&[[0.5; 3], [0.1, f32::INFINITY, 0.2]]).unwrap_err().to_string();
        assert!(e.contains("point 1") && e.contains("non-finite"), "{e}");
        let e = lattice.deform_points(&[[0.5; 3]], &[[0.0; 3]; 27]).unwrap_err().to_string();
        assert!(e.contains("expected 64 control-point offsets") && e.contains("got 27"), "{e}");
        let bbox = Aabb { min: [0.0; 3], max: [1.0; 3] };
        let e = FfdLattice::new(bbox, [3, 0, 3]).unwrap_err().to_string();
        assert!(e.contains("degree along y is 0"), "{e}");
        assert!(FfdLattice::new(bbox, [MAX_FFD_DEGREE + 1, 3, 3]).is_err());
    }
}
