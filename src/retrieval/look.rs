use image::RgbaImage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::augment::{Backdrop, Look, restyle};
use crate::Result;
use crate::geometry::TriMesh;
use crate::render::{Camera, R2N2_IMAGE_SIZE, RenderOptions, ViewParams, render_mesh_with};

/// A 137 x 137 render of `mesh` from `view` in a look unlike the generator's defaults, drawn
/// from `seed`: a random colour, another key light (direction, ambient, diffuse), a checker or
/// gradient backdrop behind the object, brightness and contrast changes and a slight blur. The
/// training augmentation never uses checkers nor changes the light (it recolours the 2D image).
pub fn render_other_look(mesh: &TriMesh, view: &ViewParams, seed: u64) -> Result<RgbaImage> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut colour = || -> [u8; 3] { std::array::from_fn(|_| rng.random_range(0..=255u8)) };
    let (object, a, b) = (colour(), colour(), colour());
    let options = RenderOptions {
        ambient: rng.random_range(0.15..0.5),
        diffuse: rng.random_range(0.5..0.9),
        light_dir: [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(0.2..1.0)],
        ..RenderOptions::default()
    };
    let camera = Camera::from_view(view, R2N2_IMAGE_SIZE, R2N2_IMAGE_SIZE)?;
    let image = render_mesh_with(mesh, &camera, object, &options);
    let backdrop =
        if rng.random_bool(0.5) { Backdrop::Checker(a, b, rng.random_range(6..20)) } else { Backdrop::Gradient(a, b) };
    let look = Look { brightness: rng.random_range(-0.1..0.1), contrast: rng.random_range(0.8..1.2), ..Look::IDENTITY };
    Ok(restyle(&image, &look, &backdrop, rng.random_range(0.0..0.8)))
}
