//! The evaluation's point-set metrics: both clouds under the ground-aligned hemisphere
//! normalization of the ground truth, then Chamfer, exact EMD and F-scores, all from `ops`.

use burn::prelude::*;
use serde::{Deserialize, Serialize};

use crate::geometry::{Aabb, Normalization, Vec3};
use crate::ops::chamfer::{ChamferOptions, chamfer_distance, fscore};
use crate::ops::emd::emd_exact;
use crate::ops::host::read_scalar;
use crate::{Error, Result};

/// F-score thresholds as fractions of the ground truth's bounding-box diagonal (Tatarchenko et al. 2019).
pub const FSCORE_FRACTIONS: [f32; 2] = [0.01, 0.02];

/// The metrics of one prediction against its ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PointMetrics {
    /// Chamfer distance: squared Euclidean nearest-neighbour distances, mean over each cloud's
    /// points, the two directions summed (the paper's definition with means instead of sums).
    pub cd: f64,
    /// Exact EMD: the mean Euclidean distance of the optimal one-to-one matching.
    pub emd: f64,
    /// F-score at 1% of the ground truth's box diagonal.
    pub fscore_1: f64,
    /// F-score at 2% of the ground truth's box diagonal.
    pub fscore_2: f64,
}

/// Metrics of `prediction` against `truth` after both are mapped by the hemisphere
/// normalization fitted to `truth` (template_ffd's evaluation frame).
///
/// # Errors
/// Empty or non-finite clouds, or clouds of unequal size (EMD needs a bijection).
pub fn point_metrics(prediction: &[Vec3], truth: &[Vec3], device: &Device) -> Result<PointMetrics> {
    if prediction.len() != truth.len() || truth.is_empty() {
        return Err(Error::shape(
            "point_metrics",
            format!("EMD needs two clouds of one size, got {} and {} points", prediction.len(), truth.len()),
        ));
    }
    let n = Normalization::hemisphere(truth)?;
    let p: Vec<Vec3> = prediction.iter().map(|&q| n.apply_point(q)).collect();
    let t: Vec<Vec3> = truth.iter().map(|&q| n.apply_point(q)).collect();
    let (cd, [fscore_1, fscore_2]) = chamfer_and_fscores(&p, &t, device)?;
    let emd = emd_exact(&p, &t)?.mean_cost();
    Ok(PointMetrics { cd, emd, fscore_1, fscore_2 })
}

/// The metrics of a dense prediction (16384 points, say), where an exact EMD is too slow.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DenseMetrics {
    /// As [`PointMetrics::cd`].
    pub cd: f64,
    /// F-score at 1% of the ground truth's box diagonal.
    pub fscore_1: f64,
    /// F-score at 2% of the ground truth's box diagonal.
    pub fscore_2: f64,
}

/// [`point_metrics`] without the EMD: the clouds may differ in size.
///
/// # Errors
/// Empty or non-finite clouds.
pub fn dense_metrics(prediction: &[Vec3], truth: &[Vec3], device: &Device) -> Result<DenseMetrics> {
    if prediction.is_empty() || truth.is_empty() {
        return Err(Error::shape("dense_metrics", "empty cloud"));
    }
    let n = Normalization::hemisphere(truth)?;
    let p: Vec<Vec3> = prediction.iter().map(|&q| n.apply_point(q)).collect();
    let t: Vec<Vec3> = truth.iter().map(|&q| n.apply_point(q)).collect();
    let (cd, [fscore_1, fscore_2]) = chamfer_and_fscores(&p, &t, device)?;
    Ok(DenseMetrics { cd, fscore_1, fscore_2 })
}

/// Chamfer and the F-scores at [`FSCORE_FRACTIONS`] of the truth's box diagonal, of two
/// normalized clouds.
fn chamfer_and_fscores(p: &[Vec3], t: &[Vec3], device: &Device) -> Result<(f64, [f64; 2])> {
    let tensor =
        |c: &[Vec3]| Tensor::<3>::from_data(TensorData::new(c.as_flattened().to_vec(), [1, c.len(), 3]), device);
    let (x, y) = (tensor(p), tensor(t));
    let cd = read_scalar(
        "point_metrics",
        chamfer_distance(x.clone(), y.clone(), &ChamferOptions::default())?.distance.reduced()?,
    )?;
    let bbox = Aabb::from_points(t).ok_or_else(|| Error::shape("point_metrics", "empty ground truth"))?;
    let diagonal = bbox.diagonal();
    let mut f = [0.0f64; 2];
    for (out, frac) in f.iter_mut().zip(FSCORE_FRACTIONS) {
        *out = f64::from(fscore(x.clone(), y.clone(), frac * diagonal)?.fscore[0]);
    }
    Ok((cd, f))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two clouds whose Chamfer, EMD and F-scores are known in closed form, under a
    /// normalization that is itself closed-form.
    #[test]
    fn a_shifted_cloud_has_the_closed_form_metrics() {
        // Truth: the 8 corners of a cube of side 2 standing on the ground (y from 0 to 2). Its
        // minimal ground-aligned hemisphere is centred at (0, 0, 0) with radius sqrt(1 + 4 + 1).
        let truth: Vec<Vec3> = (0..8)
            .map(|i| {
                [
                    if i & 1 == 0 { -1.0 } else { 1.0 },
                    if i & 2 == 0 { 0.0 } else { 2.0 },
                    if i & 4 == 0 { -1.0 } else { 1.0 },
                ]
            })
            .collect();
        let scale = 3.2 / 6.0f32.sqrt();
        // Prediction: the truth moved by 0.01 along x (in the truth's own units): every point's
        // nearest neighbour and match is its own corner.
        let prediction: Vec<Vec3> = truth.iter().map(|p| [p[0] + 0.01, p[1], p[2]]).collect();
        let m = point_metrics(&prediction, &truth, &Device::flex()).unwrap();
        let d = 0.01 * scale as f64;
        assert!((m.cd - 2.0 * d * d).abs() < 1e-4 * 2.0 * d * d, "{m:?} vs {}", 2.0 * d * d);
        assert!((m.emd - d).abs() < 1e-6, "{m:?}");
        // Box diagonal 2 sqrt(6) * scale = 6.4: 1% is 0.064 > d, so every point counts.
        assert_eq!((m.fscore_1, m.fscore_2), (1.0, 1.0));
        let far: Vec<Vec3> = truth.iter().map(|p| [p[0] + 0.1, p[1], p[2]]).collect();
        // 0.1 * scale = 0.131: beyond 1% (0.064) and 2% (0.128) of the diagonal.
        let m = point_metrics(&far, &truth, &Device::flex()).unwrap();
        assert_eq!((m.fscore_1, m.fscore_2), (0.0, 0.0));
        assert!(point_metrics(&far[..4], &truth, &Device::flex()).is_err());
        // Without the EMD, clouds of other sizes are fine. The 4 corners at z = -1 predict
        // exactly; each of the 4 truth corners at z = 1 is 2 * scale from its nearest: the
        // truth -> prediction mean is 4 * (2 scale)^2 / 8.
        let d = dense_metrics(&truth[..4], &truth, &Device::flex()).unwrap();
        let want = 2.0 * f64::from(scale * scale);
        assert!((d.cd - want).abs() < 1e-5 * want, "{d:?} vs {want}");
    }

    /// The metrics of independent reference pairs (`tests/refdata`): EMD against SciPy's
    /// optimal assignment of `emd_1024_*`, Chamfer against the float64 value of
    /// `chamfer_16384_*`. The hemisphere normalization is a similarity (scale `s`, then a
    /// shift), so the normalized EMD is `s` times the reference and the Chamfer `s^2` times it.
    #[test]
    fn refdata_pairs_give_the_reference_values_scaled_by_the_normalization() {
        let points = |name: &str| {
            let npy = crate::io::read_npy_f32(crate::testing::refdata(name)).unwrap();
            crate::geometry::vec3s_from_flat(&npy.data)
        };
        let (x, y) = (points("emd_1024_x.npy"), points("emd_1024_y.npy"));
        let assignment = crate::io::read_npy_i64(crate::testing::refdata("emd_1024_assignment.npy")).unwrap().data;
        let cost: f64 = x
            .iter()
            .zip(&assignment)
            .map(|(p, &j)| {
                let q = y[j as usize];
                (0..3).map(|k| (f64::from(p[k]) - f64::from(q[k])).powi(2)).sum::<f64>().sqrt()
            })
            .sum();
        let s = f64::from(Normalization::hemisphere(&y).unwrap().scale);
        let m = point_metrics(&x, &y, &Device::flex()).unwrap();
        let want = s * cost / 1024.0;
        assert!((m.emd - want).abs() < 1e-5 * want, "EMD {} vs {want}", m.emd);

        let (x, y) = (points("chamfer_16384_x.npy"), points("chamfer_16384_y.npy"));
        let reference = crate::io::read_npy_f64(crate::testing::refdata("chamfer_16384_cd_ref.npy")).unwrap().data[0];
        let s = f64::from(Normalization::hemisphere(&y).unwrap().scale);
        let d = dense_metrics(&x, &y, &Device::flex()).unwrap();
        let want = s * s * reference;
        assert!((d.cd - want).abs() < 1e-4 * want, "CD {} vs {want}", d.cd);
    }
}
