use super::{Aabb, Vec3, check_finite, cross, norm, sub};
use crate::{Error, Result};

/// A triangle mesh with at least one face, finite vertices and in-range indices.
#[derive(Debug, Clone, PartialEq)]
pub struct TriMesh {
    vertices: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// Validates the mesh. Degenerate (zero-area) faces are allowed here; sampling ignores them.
    pub fn new(vertices: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Result<Self> {
        if triangles.is_empty() {
            return Err(Error::Geometry("a mesh needs at least one triangle".into()));
        }
        check_finite(&vertices, "vertex")?;
        let n = vertices.len();
        if let Some((f, t)) = triangles.iter().enumerate().find(|(_, t)| t.iter().any(|&i| i as usize >= n)) {
            return Err(Error::Geometry(format!(
                "triangle {f} has vertex index {:?} but the mesh has {n} vertices",
                t
            )));
        }
        Ok(TriMesh { vertices, triangles })
    }

    /// The vertex positions.
    pub fn vertices(&self) -> &[Vec3] {
        &self.vertices
    }

    /// The faces, as indices into the vertices.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// The three corners of triangle `f`.
    pub fn corners(&self, f: usize) -> [Vec3; 3] {
        let t = self.triangles[f];
        [self.vertices[t[0] as usize], self.vertices[t[1] as usize], self.vertices[t[2] as usize]]
    }

    /// Area of every triangle.
    pub fn face_areas(&self) -> Vec<f32> {
        (0..self.triangles.len())
            .map(|f| {
                let [a, b, c] = self.corners(f);
                0.5 * norm(cross(sub(b, a), sub(c, a)))
            })
            .collect()
    }

    /// Unit normal of every triangle (counter-clockwise winding); zero for degenerate faces.
    pub fn face_normals(&self) -> Vec<Vec3> {
        (0..self.triangles.len())
            .map(|f| {
                let [a, b, c] = self.corners(f);
                let n = cross(sub(b, a), sub(c, a));
                let l = norm(n);
                if l > 0.0 { [n[0] / l, n[1] / l, n[2] / l] } else { [0.0; 3] }
            })
            .collect()
    }

    /// Total area of the faces (summed in f64).
    pub fn surface_area(&self) -> f64 {
        self.face_areas().iter().map(|&a| a as f64).sum()
    }

    /// Box of the vertices that faces use.
    pub fn bounding_box(&self) -> Aabb {
        let used: Vec<Vec3> = self.triangles.iter().flatten().map(|&i| self.vertices[i as usize]).collect();
        Aabb::from_points(&used).expect("a TriMesh has at least one triangle")
    }

    /// Applies `v * scale + offset` to every vertex.
    pub fn scaled_translated(&self, scale: f32, offset: Vec3) -> Result<Self> {
        let vertices = self
            .vertices
            .iter()
            .map(|p| [p[0] * scale + offset[0], p[1] * scale + offset[1], p[2] * scale + offset[2]])
            .collect();
        TriMesh::new(vertices, self.triangles.clone())
    }

    /// Applies an arbitrary map to the vertices, keeping the faces.
    pub fn map_vertices(&self, f: impl Fn(Vec3) -> Vec3) -> Result<Self> {
        TriMesh::new(self.vertices.iter().map(|&v| f(v)).collect(), self.triangles.clone())
    }

    /// Appends another mesh's vertices and faces (used to merge OBJ objects and build shapes).
    pub fn append(&mut self, other: &TriMesh) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.triangles.extend(other.triangles.iter().map(|t| [t[0] + base, t[1] + base, t[2] + base]));
    }

    /// The vertices and faces, consuming the mesh.
    pub fn into_parts(self) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        (self.vertices, self.triangles)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validates_indices_and_faces() {
        let v = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        assert!(TriMesh::new(v.clone(), vec![]).is_err());
        let err = TriMesh::new(v.clone(), vec![[0, 1, 3]]).unwrap_err();
        assert!(err.to_string().contains("index"), "{err}");
        let m = TriMesh::new(v, vec![[0, 1, 2]]).unwrap();
        assert!((m.surface_area() - 0.5).abs() < 1e-7);
        assert_eq!(m.face_normals()[0], [0.0, 0.0, 1.0]);
    }
}
