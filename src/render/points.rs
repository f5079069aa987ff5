//! Point clouds as small shaded discs (sphere impostors), for figures.

use image::RgbaImage;

use super::raster::Target;
use super::{Camera, RenderOptions};
use crate::geometry::Vec3;

/// Largest disc radius in pixels; larger requests are clamped (as are radii below 0.5).
pub const MAX_POINT_RADIUS_PX: f32 = 64.0;

/// Renders each point as a disc of `radius_px` pixels, shaded like a small sphere and
/// depth-tested against the others, with the default [`RenderOptions`].
pub fn render_points(points: &[Vec3], camera: &Camera, color: [u8; 3], radius_px: f32) -> RgbaImage {
    render_points_with(points, camera, color, radius_px, &RenderOptions::default())
}

/// [`render_points`] with explicit options. Points that are not finite or not in front of the
/// camera are skipped; `radius_px` is clamped to `[0.5, MAX_POINT_RADIUS_PX]` (NaN gives 0.5).
pub fn render_points_with(
    points: &[Vec3],
    camera: &Camera,
    color: [u8; 3],
    radius_px: f32,
    options: &RenderOptions,
) -> RgbaImage {
    let s = options.samples();
    let cam = camera.upscaled(s);
    // max/min, not clamp: a NaN radius becomes 0.5 instead of staying NaN.
    #[allow(clippy::manual_clamp)]
    let r = radius_px.max(0.5).min(MAX_POINT_RADIUS_PX) * s as f32;
    let mut target = Target::new(cam.width(), cam.height());
    let (w, h) = (cam.width() as f32, cam.height() as f32);
    for &p in points {
        let Some([cx, cy, depth]) = cam.project(p) else { continue };
        // The sphere's radius in world units at that depth, for its depth profile.
        let world_r = r * depth / cam.focal_px();
        let x0 = (cx - r - 0.5).ceil().max(0.0);
        let x1 = (cx + r - 0.5).floor().min(w - 1.0);
        let y0 = (cy - r - 0.5).ceil().max(0.0);
        let y1 = (cy + r - 0.5).floor().min(h - 1.0);
        if x0 > x1 || y0 > y1 {
            continue;
        }
        for y in y0 as usize..=y1 as usize {
            let dy = (cy - (y as f32 + 0.5)) / r; // up is positive
            for x in x0 as usize..=x1 as usize {
                let dx = (x as f32 + 0.5 - cx) / r;
                let rr = dx * dx + dy * dy;
                if rr > 1.0 {
                    continue;
                }
                let nz = (1.0 - rr).sqrt();
                let d = (depth - world_r * nz).max(f32::MIN_POSITIVE);
                target.test_and_set(x, y, 1.0 / d, options.shade([dx, dy, nz], color));
            }
        }
    }
    target.resolve(s as usize)
}
