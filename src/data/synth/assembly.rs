//! Collecting parts into one mesh, then normalising and checking it.

use super::SynthShape;
use super::parts::mirror_z;
use crate::geometry::TriMesh;
use crate::{Error, Result};

/// Faces smaller than this (in the unit-diagonal frame) count as degenerate.
pub const MIN_FACE_AREA: f32 = 1e-9;

/// The parts of a shape collected so far, merged into one mesh.
#[derive(Default)]
pub struct Assembly {
    mesh: Option<TriMesh>,
}

impl Assembly {
    /// An empty assembly.
    pub fn new() -> Assembly {
        Assembly::default()
    }

    /// Adds a part as it is (it must be symmetric about z = 0 itself to keep the shape so).
    pub fn add(&mut self, part: TriMesh) {
        match &mut self.mesh {
            Some(m) => m.append(&part),
            None => self.mesh = Some(part),
        }
    }

    /// Adds a part and its mirror image through z = 0.
    pub fn add_pair(&mut self, part: TriMesh) {
        let mirror = mirror_z(&part);
        self.add(part);
        self.add(mirror);
    }

    /// Centres the bounding box at the origin, scales its diagonal to 1 and checks that the
    /// result is finite with no degenerate face.
    pub fn finish(self, color: [u8; 3], description: String) -> Result<SynthShape> {
        let mesh = self.mesh.ok_or_else(|| Error::Geometry(format!("{description}: no parts")))?;
        let bb = mesh.bounding_box();
        let diagonal = bb.diagonal();
        if !(diagonal.is_finite() && diagonal > 0.0) {
            return Err(Error::Geometry(format!("{description}: bounding box diagonal {diagonal}")));
        }
        let c = bb.center();
        let s = 1.0 / diagonal;
        let mesh = mesh.map_vertices(|p| [(p[0] - c[0]) * s, (p[1] - c[1]) * s, (p[2] - c[2]) * s])?;
        if let Some((f, a)) = mesh.face_areas().into_iter().enumerate().find(|&(_, a)| !(a >= MIN_FACE_AREA)) {
            return Err(Error::Geometry(format!("{description}: face {f} is degenerate (area {a})")));
        }
        Ok(SynthShape { mesh, color, description })
    }
}
