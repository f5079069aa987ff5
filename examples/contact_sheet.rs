//! Renders 8 procedural shapes per category (one row per category) into
//! datasets/contact_sheet.png: `cargo run --example contact_sheet [-- OUT.png]`.
//! Also prints each shape's description and the time per 137 x 137 render.

use std::io::Cursor;
use std::time::Instant;

use deformnet::data::Category;
use deformnet::data::synth::generate;
use deformnet::geometry::primitives::uv_sphere;
use deformnet::render::{Camera, R2N2_DISTANCE_SCALE, R2N2_FOV_DEG, R2N2_IMAGE_SIZE, ViewParams, render_mesh};
use image::{ImageFormat, Rgb, RgbImage};

const PER_ROW: u32 = 8;
const GAP: u32 = 4;
const BACKGROUND: [u8; 3] = [244, 244, 244];

fn main() -> deformnet::Result<()> {
    let out = std::env::args().nth(1).unwrap_or_else(|| "datasets/contact_sheet.png".into());
    // One fixed front-right view (the camera on the +X, +Z side) so that rows compare.
    let view = ViewParams {
        azimuth_deg: 35.0,
        elevation_deg: 25.0,
        inplane_deg: 0.0,
        distance: 0.8 * R2N2_DISTANCE_SCALE,
        fov_deg: R2N2_FOV_DEG,
    };
    let s = R2N2_IMAGE_SIZE;
    let camera = Camera::from_view(&view, s, s)?;
    let rows = Category::ALL.len() as u32;
    let mut sheet = RgbImage::from_pixel(PER_ROW * (s + GAP) + GAP, rows * (s + GAP) + GAP, Rgb([255, 255, 255]));
    let mut render_ms = Vec::new();
    for (row, category) in Category::ALL.into_iter().enumerate() {
        for col in 0..PER_ROW {
            let shape = generate(category, col as u64)?;
            let t = Instant::now();
            let img = render_mesh(&shape.mesh, &camera, shape.color);
            render_ms.push(t.elapsed().as_secs_f64() * 1e3);
            println!("{category} {col}: {} faces; {}", shape.mesh.triangles().len(), shape.description);
            let (x0, y0) = (GAP + col * (s + GAP), GAP + row as u32 * (s + GAP));
            for (x, y, p) in img.enumerate_pixels() {
                let a = p[3] as f32 / 255.0;
                let c = std::array::from_fn(|k| (p[k] as f32 * a + BACKGROUND[k] as f32 * (1.0 - a)).round() as u8);
                sheet.put_pixel(x0 + x, y0 + y, Rgb(c));
            }
        }
    }
    render_ms.sort_by(f64::total_cmp);
    println!("render_mesh of the {} shapes: median {:.3} ms", render_ms.len(), render_ms[render_ms.len() / 2]);

    // The speed target: one 137 x 137 view of a mesh of about 5k faces.
    let sphere = uv_sphere([0.0; 3], 0.45, 50, 50).unwrap();
    let mut times: Vec<f64> = (0..25)
        .map(|_| {
            let t = Instant::now();
            std::hint::black_box(render_mesh(&sphere, &camera, [200, 200, 200]));
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    println!(
        "render_mesh, {}-face sphere, {s} x {s}, 2x2 supersampling: median {:.3} ms, min {:.3} ms",
        sphere.triangles().len(),
        times[12],
        times[0]
    );

    let mut png = Cursor::new(Vec::new());
    sheet
        .write_to(&mut png, ImageFormat::Png)
        .map_err(|e| deformnet::Error::InvalidArgument(format!("PNG encoding of the contact sheet failed: {e}")))?;
    deformnet::io::write_atomic_bytes(&out, png.get_ref())?;
    println!("wrote {out}");
    Ok(())
}
