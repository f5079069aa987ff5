use super::{Aabb, Vec3, check_finite};
use crate::{Error, Result};

/// A non-empty set of 3D points with finite coordinates, optionally with per-point normals.
#[derive(Debug, Clone, PartialEq)]
pub struct PointCloud {
    points: Vec<Vec3>,
    normals: Option<Vec<Vec3>>,
}

impl PointCloud {
    /// Validates that there is at least one point and every coordinate is finite.
    pub fn new(points: Vec<Vec3>) -> Result<Self> {
        if points.is_empty() {
            return Err(Error::Geometry("a point cloud needs at least one point".into()));
        }
        check_finite(&points, "point")?;
        Ok(PointCloud { points, normals: None })
    }

    /// Like [`PointCloud::new`], with one finite normal per point.
    pub fn with_normals(points: Vec<Vec3>, normals: Vec<Vec3>) -> Result<Self> {
        if normals.len() != points.len() {
            return Err(Error::Geometry(format!("{} points but {} normals", points.len(), normals.len())));
        }
        check_finite(&normals, "normal")?;
        let mut pc = Self::new(points)?;
        pc.normals = Some(normals);
        Ok(pc)
    }

    /// Builds a cloud from a flat `[x0, y0, z0, x1, ...]` slice.
    pub fn from_flat(flat: &[f32]) -> Result<Self> {
        if !flat.len().is_multiple_of(3) {
            return Err(Error::Geometry(format!(
                "a flat point array needs a multiple of 3 values, got {}",
                flat.len()
            )));
        }
        Self::new(super::vec3s_from_flat(flat))
    }

    /// The points.
    pub fn points(&self) -> &[Vec3] {
        &self.points
    }

    /// One normal per point, when the cloud has them.
    pub fn normals(&self) -> Option<&[Vec3]> {
        self.normals.as_deref()
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Always false: a `PointCloud` is never empty.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Coordinates as one flat `[x0, y0, z0, x1, ...]` vector.
    pub fn to_flat(&self) -> Vec<f32> {
        self.points.iter().flatten().copied().collect()
    }

    /// Box of the points.
    pub fn bounding_box(&self) -> Aabb {
        Aabb::from_points(&self.points).expect("a PointCloud is never empty")
    }

    /// Applies `p * scale + offset` to every point (normals are unchanged for positive scale).
    pub fn scaled_translated(&self, scale: f32, offset: Vec3) -> Result<Self> {
        let points = self
            .points
            .iter()
            .map(|p| [p[0] * scale + offset[0], p[1] * scale + offset[1], p[2] * scale + offset[2]])
            .collect();
        let mut out = Self::new(points)?;
        out.normals = self.normals.clone();
        Ok(out)
    }

    /// The points, consuming the cloud (normals dropped).
    pub fn into_points(self) -> Vec<Vec3> {
        self.points
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_empty_and_non_finite() {
        assert!(matches!(PointCloud::new(vec![]), Err(Error::Geometry(_))));
        let err = PointCloud::new(vec![[0.0, 1.0, 2.0], [f32::NAN, 0.0, 0.0]]).unwrap_err();
        assert!(err.to_string().contains("point 1"), "{err}");
        assert!(PointCloud::new(vec![[f32::INFINITY, 0.0, 0.0]]).is_err());
        assert!(PointCloud::from_flat(&[1.0, 2.0]).is_err());
    }
}
