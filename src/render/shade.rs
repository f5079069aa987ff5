//! Rendering settings shared by meshes and point clouds: supersampling and the light.

use crate::geometry::Vec3;

/// How images are rendered. The light is fixed relative to the camera, so every view of an
/// object is lit the same way (as a photographer's key light would be).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Samples per pixel along each axis (1 = aliased edges, 2 = 2x2 supersampling); 1 to 4.
    pub supersample: u32,
    /// Light reaching faces that turn away from the light, as a fraction of the colour.
    pub ambient: f32,
    /// Lambert term for a face facing the light.
    pub diffuse: f32,
    /// Direction towards the light in camera axes `(right, up, towards the camera)`.
    pub light_dir: Vec3,
}

impl Default for RenderOptions {
    fn default() -> Self {
        // Key light above, to the left and in front of the object.
        RenderOptions { supersample: 2, ambient: 0.3, diffuse: 0.7, light_dir: [-0.4, 0.6, 0.7] }
    }
}

impl RenderOptions {
    pub(crate) fn samples(&self) -> u32 {
        self.supersample.clamp(1, 4)
    }

    /// Unit light direction; a zero or non-finite setting falls back to the default light.
    pub(crate) fn light(&self) -> Vec3 {
        let l = self.light_dir;
        let n = (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt();
        if n.is_finite() && n > 0.0 { [l[0] / n, l[1] / n, l[2] / n] } else { RenderOptions::default().light() }
    }

    /// Lambert + ambient for a unit normal `n_cam` in camera axes (facing the camera).
    pub(crate) fn shade(&self, n_cam: Vec3, color: [u8; 3]) -> [f32; 3] {
        let l = self.light();
        let lambert = (n_cam[0] * l[0] + n_cam[1] * l[1] + n_cam[2] * l[2]).max(0.0);
        let k = (self.ambient + self.diffuse * lambert).clamp(0.0, 1.0);
        color.map(|c| c as f32 / 255.0 * k)
    }
}
