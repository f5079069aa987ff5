//! Z-buffered, flat-shaded triangle meshes.

use image::RgbaImage;

use super::raster::Target;
use super::{Camera, RenderOptions};
use crate::geometry::{TriMesh, cross, dot, norm, sub};

/// Renders `mesh` in `color` with the default [`RenderOptions`] (2x2 supersampling):
/// an RGBA image of the camera's size, alpha 0 where no face is seen.
pub fn render_mesh(mesh: &TriMesh, camera: &Camera, color: [u8; 3]) -> RgbaImage {
    render_mesh_with(mesh, camera, color, &RenderOptions::default())
}

/// [`render_mesh`] with explicit options.
///
/// Faces are two-sided (ShapeNet meshes are not consistently oriented): each is lit with its
/// normal turned towards the camera. Faces with a corner behind the camera are skipped, which
/// never happens for an object seen from outside its bounding sphere.
pub fn render_mesh_with(mesh: &TriMesh, camera: &Camera, color: [u8; 3], options: &RenderOptions) -> RgbaImage {
    let s = options.samples();
    let cam = camera.upscaled(s);
    let mut target = Target::new(cam.width(), cam.height());
    // Project every vertex once so that shared edges rasterize from identical coordinates.
    let projected: Vec<Option<[f32; 3]>> = mesh.vertices().iter().map(|&v| cam.project(v)).collect();
    let (right, up, forward, eye) = (cam.right(), cam.up(), cam.forward(), cam.eye());
    for (f, tri) in mesh.triangles().iter().enumerate() {
        let [Some(a), Some(b), Some(c)] = tri.map(|i| projected[i as usize]) else {
            continue;
        };
        let [p0, p1, p2] = mesh.corners(f);
        let n = cross(sub(p1, p0), sub(p2, p0));
        let len = norm(n);
        if !(len > 0.0) {
            continue;
        }
        let mut n = n.map(|x| x / len);
        if dot(n, sub(eye, p0)) < 0.0 {
            n = n.map(|x| -x);
        }
        let n_cam = [dot(n, right), dot(n, up), -dot(n, forward)];
        target.triangle([a, b, c], options.shade(n_cam, color));
    }
    target.resolve(s as usize)
}
