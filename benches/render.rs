//! The software renderer at the size of 3D-R2N2's views (137 x 137, 2x2 supersampling), on the
//! procedural shapes and on a mesh of about 5k faces (the speed target: one view of such a mesh):
//! `cargo bench --bench render [-- WORD...]` (the cases whose names contain every WORD).
//!
//! `-- --sheet=PATH` also writes the renders of the synthetic shapes as a contact sheet, one row
//! per category (the figure of datasets/README.md: `--sheet=datasets/contact_sheet.png`), and
//! prints each shape's description.

#[path = "ops/timing.rs"]
mod timing;

use std::io::Cursor;

use deformnet::data::Category;
use deformnet::data::synth::{SynthShape, generate};
use deformnet::geometry::primitives::uv_sphere;
use deformnet::render::{Camera, R2N2_DISTANCE_SCALE, R2N2_FOV_DEG, R2N2_IMAGE_SIZE, ViewParams, render_mesh};
use image::{ImageFormat, Rgb, RgbImage, RgbaImage};

/// Shapes per category (seeds 0 to 7), one row of the sheet.
const PER_ROW: u32 = 8;
const GAP: u32 = 4;
const BACKGROUND: [u8; 3] = [244, 244, 244];

/// Writes `renders` (row by row, [`PER_ROW`] to a row) as one PNG with a gap around each.
fn write_sheet(path: &str, renders: &[RgbaImage]) -> deformnet::Result<()> {
    let s = R2N2_IMAGE_SIZE;
    let rows = renders.len() as u32 / PER_ROW;
    let mut sheet = RgbImage::from_pixel(PER_ROW * (s + GAP) + GAP, rows * (s + GAP) + GAP, Rgb([255, 255, 255]));
    for (i, img) in renders.iter().enumerate() {
        let (row, col) = (i as u32 / PER_ROW, i as u32 % PER_ROW);
        let (x0, y0) = (GAP + col * (s + GAP), GAP + row * (s + GAP));
        for (x, y, p) in img.enumerate_pixels() {
            let a = p[3] as f32 / 255.0;
            let c = std::array::from_fn(|k| (p[k] as f32 * a + BACKGROUND[k] as f32 * (1.0 - a)).round() as u8);
            sheet.put_pixel(x0 + x, y0 + y, Rgb(c));
        }
    }
    let mut png = Cursor::new(Vec::new());
    sheet
        .write_to(&mut png, ImageFormat::Png)
        .map_err(|e| deformnet::Error::InvalidArgument(format!("PNG encoding of the contact sheet failed: {e}")))?;
    deformnet::io::write_atomic_bytes(path, png.get_ref())
}

fn main() -> deformnet::Result<()> {
    let allocator = timing::steady_state_allocator();
    let filter = timing::Filter::from_args();
    let sheet = std::env::args().find_map(|a| a.strip_prefix("--sheet=").map(str::to_owned));
    println!("render_mesh, {} threads, {allocator}", deformnet::backend::cpu_threads());
    timing::print_header();
    // One fixed front-right view (the camera on the +X, +Z side) so that the sheet's rows compare.
    let view = ViewParams {
        azimuth_deg: 35.0,
        elevation_deg: 25.0,
        inplane_deg: 0.0,
        distance: 0.8 * R2N2_DISTANCE_SCALE,
        fov_deg: R2N2_FOV_DEG,
    };
    let s = R2N2_IMAGE_SIZE;
    let camera = Camera::from_view(&view, s, s)?;

    let mut shapes: Vec<(Category, u64, SynthShape)> = Vec::new();
    for category in Category::ALL {
        for seed in 0..u64::from(PER_ROW) {
            shapes.push((category, seed, generate(category, seed)?));
        }
    }
    let name = format!("render_mesh, {} synthetic shapes, {s} x {s}", shapes.len());
    if filter.matches(&name) {
        timing::time_case(&name, 1, 10, 10.0, || {
            for (_, _, shape) in &shapes {
                std::hint::black_box(render_mesh(&shape.mesh, &camera, shape.color));
            }
        });
    }
    let sphere = uv_sphere([0.0; 3], 0.45, 50, 50)?;
    let name = format!("render_mesh, {}-face sphere, {s} x {s}", sphere.triangles().len());
    if filter.matches(&name) {
        timing::time_case(&name, 1, 25, 10.0, || {
            std::hint::black_box(render_mesh(&sphere, &camera, [200, 200, 200]));
        });
    }

    if let Some(path) = sheet {
        for (category, seed, shape) in &shapes {
            println!("{category} {seed}: {} faces; {}", shape.mesh.triangles().len(), shape.description);
        }
        let renders: Vec<RgbaImage> = shapes.iter().map(|(_, _, s)| render_mesh(&s.mesh, &camera, s.color)).collect();
        write_sheet(&path, &renders)?;
        println!("wrote {path}");
    }
    Ok(())
}
