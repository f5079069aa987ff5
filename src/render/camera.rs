//! A pinhole camera looking at the origin, built from a 3D-R2N2 viewpoint.

use super::ViewParams;
use crate::geometry::{Vec3, cross, dot, norm, sub};
use crate::{Error, Result};

/// Points closer to the camera plane than this (world units) are not projected.
const NEAR: f32 = 1e-3;

/// A pinhole camera. Pixel `(i, j)` covers `[i, i+1) x [j, j+1)`; `x` grows to the right and
/// `y` downwards; the principal point is the image centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    eye: Vec3,
    right: Vec3,
    up: Vec3,
    forward: Vec3,
    focal_px: f32,
    width: u32,
    height: u32,
}

impl Camera {
    /// The camera of a 3D-R2N2 view, for an object in the ShapeNetCore v1 frame
    /// (up +Y, front +X, right side +Z).
    ///
    /// With azimuth `a`, elevation `e` and distance `d`, the camera sits at
    /// `d (cos e cos a, sin e, cos e sin a)` and looks at the origin with image-right
    /// `(sin a, 0, -cos a)` and image-up `(-sin e cos a, cos e, -sin e sin a)`: azimuth 0
    /// looks at the front, azimuth 90 at the right side (+Z), positive elevation looks down.
    /// The in-plane angle `t` rolls the camera: right' = cos t right - sin t up,
    /// up' = cos t up + sin t right.
    ///
    /// Sources: 3D-R2N2's lib/blender_renderer.py rests the camera at `(d, 0, 0)` looking
    /// down -X with up +Z, parents it to an empty rotated by Euler XYZ
    /// `(-in_plane, -elevation, -azimuth)`, and Blender imports the OBJ with
    /// `(x, y, z) -> (x, -z, y)`; Mesh R-CNN's `compute_extrinsic_matrix`
    /// (shapenet/utils/coords.py) writes out the same matrix, and Pixel2Mesh's `camera_info`
    /// gives the same position and axes directly in the OBJ frame.
    ///
    /// `fov_deg` is the vertical field of view; horizontal pixels are square.
    pub fn from_view(view: &ViewParams, width: u32, height: u32) -> Result<Camera> {
        view.validate()?;
        let (sa, ca) = view.azimuth_deg.to_radians().sin_cos();
        let (se, ce) = view.elevation_deg.to_radians().sin_cos();
        let (st, ct) = view.inplane_deg.to_radians().sin_cos();
        let d = view.distance;
        let eye = [d * ce * ca, d * se, d * ce * sa];
        let right0 = [sa, 0.0, -ca];
        let up0 = [-se * ca, ce, -se * sa];
        let right = lin(ct, right0, -st, up0);
        let up = lin(ct, up0, st, right0);
        let forward = [-ce * ca, -se, -ce * sa];
        Camera::with_axes(eye, right, up, forward, view.fov_deg, width, height)
    }

    /// A camera at `eye` looking at `target`, with `up` projected to the image's up direction.
    pub fn look_at(eye: Vec3, target: Vec3, up: Vec3, fov_deg: f32, width: u32, height: u32) -> Result<Camera> {
        let f = sub(target, eye);
        let right = cross(f, up);
        if !(norm(f) > 0.0 && norm(right) > 1e-6 * norm(f) * norm(up)) {
            return Err(Error::InvalidArgument(format!(
                "look_at needs a target apart from the eye and an up vector not along the view, got eye {eye:?} target {target:?} up {up:?}"
            )));
        }
        let forward = unit(f);
        let right = unit(right);
        let up = cross(right, forward);
        Camera::with_axes(eye, right, up, forward, fov_deg, width, height)
    }

    fn with_axes(
        eye: Vec3,
        right: Vec3,
        up: Vec3,
        forward: Vec3,
        fov_deg: f32,
        width: u32,
        height: u32,
    ) -> Result<Camera> {
        if width == 0 || height == 0 {
            return Err(Error::InvalidArgument(format!("image size must be positive, got {width} x {height}")));
        }
        if !(fov_deg > 0.0 && fov_deg < 180.0) {
            return Err(Error::InvalidArgument(format!("field of view must be in (0, 180) degrees, got {fov_deg}")));
        }
        if !eye.iter().all(|c| c.is_finite()) {
            return Err(Error::InvalidArgument(format!("camera position must be finite, got {eye:?}")));
        }
        let focal_px = 0.5 * height as f32 / (0.5 * fov_deg.to_radians()).tan();
        Ok(Camera { eye, right: unit(right), up: unit(up), forward: unit(forward), focal_px, width, height })
    }

    /// Pixel position `[x, y]` (continuous, y down) and depth along the viewing axis of `p`;
    /// `None` if `p` is not finite or not in front of the camera. Points outside the image
    /// still project (to coordinates outside `[0, width) x [0, height)`).
    pub fn project(&self, p: Vec3) -> Option<[f32; 3]> {
        let q = sub(p, self.eye);
        let depth = dot(q, self.forward);
        if !(depth > NEAR) {
            return None;
        }
        let s = self.focal_px / depth;
        let x = 0.5 * self.width as f32 + s * dot(q, self.right);
        let y = 0.5 * self.height as f32 - s * dot(q, self.up);
        (x.is_finite() && y.is_finite()).then_some([x, y, depth])
    }

    /// Camera position in world coordinates.
    pub fn eye(&self) -> Vec3 {
        self.eye
    }

    /// Unit viewing direction.
    pub fn forward(&self) -> Vec3 {
        self.forward
    }

    /// Unit image-right direction in world coordinates.
    pub fn right(&self) -> Vec3 {
        self.right
    }

    /// Unit image-up direction in world coordinates.
    pub fn up(&self) -> Vec3 {
        self.up
    }

    /// Focal length in pixels: `height / 2 / tan(fov / 2)`.
    pub fn focal_px(&self) -> f32 {
        self.focal_px
    }

    /// Image width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The same view on an image `factor` times larger in each direction (for supersampling).
    pub(crate) fn upscaled(&self, factor: u32) -> Camera {
        Camera {
            focal_px: self.focal_px * factor as f32,
            width: self.width * factor,
            height: self.height * factor,
            ..*self
        }
    }
}

fn lin(a: f32, x: Vec3, b: f32, y: Vec3) -> Vec3 {
    [a * x[0] + b * y[0], a * x[1] + b * y[1], a * x[2] + b * y[2]]
}

fn unit(v: Vec3) -> Vec3 {
    let l = norm(v);
    [v[0] / l, v[1] / l, v[2] / l]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::R2N2_FOV_DEG;

    fn view(az: f32, el: f32, inplane: f32, distance: f32) -> ViewParams {
        ViewParams { azimuth_deg: az, elevation_deg: el, inplane_deg: inplane, distance, fov_deg: R2N2_FOV_DEG }
    }

    fn close(a: [f32; 3], b: [f32; 3], tol: f32) -> bool {
        a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= tol)
    }

    /// Mesh R-CNN's `compute_extrinsic_matrix` (world = Blender frame after the OBJ import's
    /// `(x, y, z) -> (x, -z, y)`), transcribed independently: camera coordinates are
    /// OpenGL-style (x right, y up, z backwards).
    fn meshrcnn_world_to_camera(az: f64, el: f64, d: f64, p: [f64; 3]) -> [f64; 3] {
        let (a, e) = (-az.to_radians(), -el.to_radians());
        let (sa, ca, se, ce) = (a.sin(), a.cos(), e.sin(), e.cos());
        let r_world2obj = [[ca * ce, sa * ce, -se], [-sa, ca, 0.0], [ca * se, sa * se, ce]];
        let b = [p[0], -p[2], p[1]]; // Blender's import rotation
        let o: Vec<f64> = r_world2obj.iter().map(|r| r[0] * b[0] + r[1] * b[1] + r[2] * b[2]).collect();
        // R_obj2cam permutes (x, y, z) -> (y, z, x); T = (0, 0, -d).
        [o[1], o[2], o[0] - d]
    }

    #[test]
    fn matches_meshrcnn_extrinsics_and_blender_intrinsics() {
        let points = [[0.3, -0.2, 0.1], [-0.4, 0.25, -0.3], [0.0, 0.0, 0.45], [0.1, 0.4, 0.0]];
        for (az, el) in [(0.0, 25.0), (37.0, 28.0), (145.0, 26.5), (270.0, 30.0), (333.3, 0.0)] {
            let d = 0.8 * 1.75;
            let cam = Camera::from_view(&view(az, el, 0.0, d), 137, 137).unwrap();
            for p in points {
                let c = meshrcnn_world_to_camera(az as f64, el as f64, d as f64, p.map(|x: f32| x as f64));
                // Blender's NDC: x_ndc = 2.1875 x / -z, mapped to pixels with y down.
                let (xn, yn) = (2.1875 * c[0] / -c[2], 2.1875 * c[1] / -c[2]);
                let expected = [(68.5 * (1.0 + xn)) as f32, (68.5 * (1.0 - yn)) as f32, -c[2] as f32];
                let got = cam.project(p).unwrap();
                assert!(close(got, expected, 2e-3), "az {az} el {el} p {p:?}: {got:?} vs {expected:?}");
            }
        }
    }

    #[test]
    fn closed_form_axes() {
        // Azimuth 0, elevation 0: the camera is on +X looking at the front; +Z (the object's
        // right side) appears on the image's left, +Y up.
        let cam = Camera::from_view(&view(0.0, 0.0, 0.0, 2.0), 100, 100).unwrap();
        assert!(close(cam.eye(), [2.0, 0.0, 0.0], 1e-6));
        let f = cam.focal_px();
        let p = cam.project([0.0, 0.0, 0.5]).unwrap();
        assert!(close(p, [50.0 - f * 0.25, 50.0, 2.0], 1e-4), "{p:?}");
        let p = cam.project([0.0, 0.5, 0.0]).unwrap();
        assert!(close(p, [50.0, 50.0 - f * 0.25, 2.0], 1e-4), "{p:?}");
        // Azimuth 90 puts the camera on +Z; elevation 90 puts it straight above.
        let cam = Camera::from_view(&view(90.0, 0.0, 0.0, 2.0), 100, 100).unwrap();
        assert!(close(cam.eye(), [0.0, 0.0, 2.0], 1e-6));
        let cam = Camera::from_view(&view(0.0, 30.0, 0.0, 2.0), 100, 100).unwrap();
        assert!(cam.eye()[1] > 0.99 && cam.forward()[1] < 0.0);
        // The focal length follows from the fov: tan(fov / 2) = (h / 2) / f.
        let cam = Camera::from_view(&ViewParams { fov_deg: 90.0, ..view(0.0, 0.0, 0.0, 2.0) }, 100, 80).unwrap();
        assert!((cam.focal_px() - 40.0).abs() < 1e-4);
        // Behind the camera: no projection.
        assert!(cam.project([3.0, 0.0, 0.0]).is_none());
        assert!(cam.project([f32::NAN, 0.0, 0.0]).is_none());
    }

    #[test]
    fn inplane_rolls_about_the_view_axis() {
        let base = Camera::from_view(&view(30.0, 25.0, 0.0, 1.5), 137, 137).unwrap();
        let rolled = Camera::from_view(&view(30.0, 25.0, 90.0, 1.5), 137, 137).unwrap();
        assert!(close(base.eye(), rolled.eye(), 1e-6));
        // Rolling by 90 degrees: the new right is -old up, the new up is the old right.
        assert!(close(rolled.right(), base.up().map(|c| -c), 1e-6));
        assert!(close(rolled.up(), base.right(), 1e-6));
        // So a point right of the centre now appears above it.
        let p = [0.0, 0.0, 0.0];
        let r = base.right();
        let q = [p[0] + 0.1 * r[0], p[1] + 0.1 * r[1], p[2] + 0.1 * r[2]];
        let a = base.project(q).unwrap();
        let b = rolled.project(q).unwrap();
        assert!(a[0] > 68.6 && (a[1] - 68.5).abs() < 1e-3, "{a:?}");
        assert!((b[0] - 68.5).abs() < 1e-3 && b[1] < 68.4, "{b:?}");
    }

    #[test]
    fn rejects_bad_views() {
        assert!(Camera::from_view(&view(0.0, 0.0, 0.0, 0.0), 10, 10).is_err());
        assert!(Camera::from_view(&view(f32::NAN, 0.0, 0.0, 1.0), 10, 10).is_err());
        assert!(Camera::from_view(&view(0.0, 0.0, 0.0, 1.0), 0, 10).is_err());
        assert!(Camera::from_view(&ViewParams { fov_deg: 180.0, ..view(0.0, 0.0, 0.0, 1.0) }, 10, 10).is_err());
        assert!(Camera::look_at([0.0, 1.0, 0.0], [0.0; 3], [0.0, 1.0, 0.0], 40.0, 10, 10).is_err());
        let c = Camera::look_at([2.0, 0.0, 0.0], [0.0; 3], [0.0, 1.0, 0.0], 40.0, 10, 10).unwrap();
        let v = Camera::from_view(&ViewParams { fov_deg: 40.0, ..view(0.0, 0.0, 0.0, 2.0) }, 10, 10).unwrap();
        assert!(close(c.right(), v.right(), 1e-6) && close(c.up(), v.up(), 1e-6));
    }
}
