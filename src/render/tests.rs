//! Closed-form rendering checks: where a sphere or a cube must appear and how large.

use super::*;
use crate::geometry::primitives::{cuboid, uv_sphere};

fn front_view(distance: f32, fov_deg: f32) -> ViewParams {
    ViewParams { azimuth_deg: 0.0, elevation_deg: 0.0, inplane_deg: 0.0, distance, fov_deg }
}

/// Alpha-weighted area in pixels and alpha-weighted centroid.
fn mask_stats(img: &image::RgbaImage) -> (f64, [f64; 2]) {
    let (mut area, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for (x, y, p) in img.enumerate_pixels() {
        let a = p[3] as f64 / 255.0;
        area += a;
        sx += a * (x as f64 + 0.5);
        sy += a * (y as f64 + 0.5);
    }
    (area, [sx / area, sy / area])
}

#[test]
fn sphere_silhouette_radius_matches_closed_form() {
    // A sphere of radius R at distance d subtends asin(R / d); on the image plane its
    // silhouette is a circle of radius f R / sqrt(d^2 - R^2), f = (h / 2) / tan(fov / 2).
    let (r, d) = (0.5f64, 1.4f64);
    let sphere = uv_sphere([0.0; 3], r as f32, 96, 192).unwrap();
    for (fov, az, el) in [(R2N2_FOV_DEG, 0.0, 0.0), (R2N2_FOV_DEG, 123.0, 27.0), (25.0, 300.0, 25.0)] {
        let view =
            ViewParams { azimuth_deg: az, elevation_deg: el, inplane_deg: 0.0, distance: d as f32, fov_deg: fov };
        let cam = Camera::from_view(&view, 137, 137).unwrap();
        let img = render_mesh(&sphere, &cam, [200, 100, 50]);
        let f = 68.5 / (0.5 * (fov as f64).to_radians()).tan();
        let rho = f * r / (d * d - r * r).sqrt();
        let visible_area = std::f64::consts::PI * rho * rho;
        let (area, c) = mask_stats(&img);
        if rho < 68.0 {
            // 2x2 supersampling anti-aliases the outline.
            assert!(img.pixels().any(|p| p[3] > 0 && p[3] < 255));
            assert!((area / visible_area - 1.0).abs() < 0.01, "fov {fov}: area {area} vs {visible_area}");
            assert!((c[0] - 68.5).abs() < 0.05 && (c[1] - 68.5).abs() < 0.05, "centroid {c:?}");
        } else {
            // At fov 25 this sphere overflows the frame: the whole image is covered.
            assert!(area > 137.0 * 137.0 - 1.0, "fov {fov}: area {area}");
        }
    }
}

#[test]
fn cube_front_face_square_and_shading() {
    // Seen straight from the front (+X), the cube [-h, h]^3 shows its face x = h at depth
    // d - h: a square of half side f h / (d - h) pixels centred in the image.
    let (h, d) = (0.25f32, 1.5f32);
    let cube = cuboid([0.0; 3], [h; 3]).unwrap();
    let cam = Camera::from_view(&front_view(d, 40.0), 120, 120).unwrap();
    let options = RenderOptions { supersample: 1, ..RenderOptions::default() };
    let img = render_mesh_with(&cube, &cam, [255, 128, 0], &options);
    let half = cam.focal_px() * h / (d - h);
    let (lo, hi) = (60.0 - half, 60.0 + half);
    for (x, y, p) in img.enumerate_pixels() {
        let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
        let inside = px > lo && px < hi && py > lo && py < hi;
        let near_edge =
            (px - lo).abs() < 1e-3 || (px - hi).abs() < 1e-3 || (py - lo).abs() < 1e-3 || (py - hi).abs() < 1e-3;
        if !near_edge {
            assert_eq!(p[3] == 255, inside, "pixel ({x}, {y}) alpha {}", p[3]);
        }
        assert!(p[3] == 0 || p[3] == 255, "no partial alpha without supersampling");
    }
    // The face's normal points at the camera: Lambert gives ambient + diffuse * l_z.
    let l = options.light_dir;
    let lz = l[2] / (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt();
    let k = options.ambient + options.diffuse * lz;
    let p = img.get_pixel(60, 60);
    assert!((p[0] as f32 - 255.0 * k).abs() <= 1.0 && (p[1] as f32 - 128.0 * k).abs() <= 1.0 && p[2] == 0, "{p:?}");
    // With supersampling (the default) the same area up to edge quantisation.
    let aa = render_mesh(&cube, &cam, [255, 128, 0]);
    let (area, c) = mask_stats(&aa);
    assert!((area / (4.0 * half as f64 * half as f64) - 1.0).abs() < 0.01, "{area}");
    assert!((c[0] - 60.0).abs() < 0.05 && (c[1] - 60.0).abs() < 0.05);
}

#[test]
fn small_sphere_appears_at_its_projection() {
    // A sphere of radius 0.02 at a known point, seen from a 3D-R2N2 view: its mask's centroid
    // is the projection of its centre computed from the closed-form camera position.
    let centre = [0.3f32, -0.1, 0.2];
    let sphere = uv_sphere(centre, 0.02, 16, 32).unwrap();
    let (az, el, d) = (40f32, 28f32, 1.3f32);
    let view = ViewParams { azimuth_deg: az, elevation_deg: el, inplane_deg: 0.0, distance: d, fov_deg: R2N2_FOV_DEG };
    let cam = Camera::from_view(&view, 137, 137).unwrap();
    let img = render_mesh(&sphere, &cam, [255; 3]);
    let (a, e) = (az.to_radians(), el.to_radians());
    let eye = [d * e.cos() * a.cos(), d * e.sin(), d * e.cos() * a.sin()];
    let fwd = eye.map(|x| -x / d);
    let right = [a.sin(), 0.0, -a.cos()];
    let up = [-e.sin() * a.cos(), e.cos(), -e.sin() * a.sin()];
    let q = [centre[0] - eye[0], centre[1] - eye[1], centre[2] - eye[2]];
    let dotp = |u: [f32; 3]| u[0] * q[0] + u[1] * q[1] + u[2] * q[2];
    let f = 68.5 / (0.5 * R2N2_FOV_DEG.to_radians()).tan();
    let expected = [68.5 + f * dotp(right) / dotp(fwd), 68.5 - f * dotp(up) / dotp(fwd)];
    let (area, c) = mask_stats(&img);
    assert!(area > 5.0);
    assert!(
        (c[0] as f32 - expected[0]).abs() < 0.15 && (c[1] as f32 - expected[1]).abs() < 0.15,
        "{c:?} vs {expected:?}"
    );
}

#[test]
fn points_are_depth_tested_discs() {
    let cam = Camera::from_view(&front_view(2.0, 40.0), 64, 64).unwrap();
    // One point at the origin: a disc of radius 6 px centred in the image.
    let img = render_points(&[[0.0; 3]], &cam, [0, 255, 0], 6.0);
    let (area, c) = mask_stats(&img);
    assert!((area / (std::f64::consts::PI * 36.0) - 1.0).abs() < 0.03, "{area}");
    assert!((c[0] - 32.0).abs() < 0.05 && (c[1] - 32.0).abs() < 0.05);
    // Shaded as a sphere: at the pixel centre (32.5, 32.5) of a 10 px disc centred at
    // (32, 32) the normal is (dx, dy, sqrt(1 - dx^2 - dy^2)) with dx = 0.05, dy = -0.05
    // (camera axes right, up, towards the camera), lit by ambient + diffuse * n.l.
    let o = RenderOptions { supersample: 1, ..RenderOptions::default() };
    let img = render_points_with(&[[0.0; 3]], &cam, [0, 255, 0], 10.0, &o);
    let (dx, dy) = (0.05f32, -0.05f32);
    let n = [dx, dy, (1.0 - dx * dx - dy * dy).sqrt()];
    let l = o.light_dir;
    let ll = (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt();
    let ndotl = (n[0] * l[0] + n[1] * l[1] + n[2] * l[2]) / ll;
    let g = img.get_pixel(32, 32)[1] as f32;
    assert!((g - 255.0 * (o.ambient + o.diffuse * ndotl)).abs() <= 1.0, "{g}");
    // Two overlapping points: the nearer (larger x, towards the camera) is drawn on top.
    let near = [0.5, 0.0, 0.0];
    let far = [-0.5, 0.0, 0.0];
    let a = render_points_with(&[near, far], &cam, [255, 0, 0], 4.0, &o);
    let b = render_points_with(&[far, near], &cam, [255, 0, 0], 4.0, &o);
    assert_eq!(a, b, "drawing order must not matter");
    let only_near = render_points_with(&[near], &cam, [255, 0, 0], 4.0, &o);
    assert_eq!(a.get_pixel(32, 32), only_near.get_pixel(32, 32));
    // Points behind the camera or not finite are skipped; a NaN radius is clamped.
    let img = render_points(&[[5.0, 0.0, 0.0], [f32::NAN; 3]], &cam, [255; 3], f32::NAN);
    assert!(img.pixels().all(|p| p[3] == 0));
}

#[test]
fn nearer_faces_hide_farther_ones() {
    // A big box facing the camera behind a small box turned 35 degrees about +Y: the centre
    // pixel shows the small box's shading whichever order the faces come in.
    let back = cuboid([-0.3, 0.0, 0.0], [0.1, 0.4, 0.4]).unwrap();
    let (s, c) = 35f32.to_radians().sin_cos();
    let front = cuboid([0.0; 3], [0.1; 3])
        .unwrap()
        .map_vertices(|p| [0.2 + c * p[0] + s * p[2], p[1], -s * p[0] + c * p[2]])
        .unwrap();
    let cam = Camera::from_view(&front_view(2.0, 40.0), 64, 64).unwrap();
    let color = [255, 255, 255];
    let alone = render_mesh(&front, &cam, color);
    let behind = render_mesh(&back, &cam, color);
    assert_ne!(alone.get_pixel(32, 32), behind.get_pixel(32, 32), "the two faces must shade differently");
    for (first, second) in [(&back, &front), (&front, &back)] {
        let mut scene = first.clone();
        scene.append(second);
        let img = render_mesh(&scene, &cam, color);
        assert_eq!(img.get_pixel(32, 32), alone.get_pixel(32, 32));
        assert_eq!(img.get_pixel(32, 20), behind.get_pixel(32, 20));
        assert_eq!(behind.get_pixel(32, 20)[3], 255);
    }
}
