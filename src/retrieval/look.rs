use image::RgbaImage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::augment::{Backdrop, Look, restyle};
use crate::Result;
use crate::geometry::TriMesh;
use crate::render::{Camera, R2N2_IMAGE_SIZE, RenderOptions, ViewParams, render_mesh_with};

/// The backdrop family of an other-look render.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OtherLookBackdrop {
    /// Squares of 6 to 19 pixels in two colours (a texture the training never draws).
    Checker,
    /// A two-colour diagonal gradient.
    Gradient,
}

/// A 137 x 137 render of `mesh` from `view` in a look unlike the generator's defaults, drawn
/// from `seed`: a random colour, another key light (direction, ambient, diffuse), a checker or
/// gradient backdrop behind the object, brightness and contrast changes and a slight blur. The
/// training augmentation never uses checkers nor changes the light (it recolours the 2D image).
pub fn render_other_look(mesh: &TriMesh, view: &ViewParams, seed: u64) -> Result<RgbaImage> {
    render_other_look_on(mesh, view, seed, None)
}

/// [`render_other_look`] with the backdrop family forced (`None`: drawn from `seed`, half
/// each); everything else is the same draw as `render_other_look(mesh, view, seed)`.
pub fn render_other_look_on(
    mesh: &TriMesh,
    view: &ViewParams,
    seed: u64,
    backdrop: Option<OtherLookBackdrop>,
) -> Result<RgbaImage> {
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
    // The same draws as when the family is not forced (the coin, then a cell size only for a
    // drawn checker), so the rest of the look does not change; a forced checker that the coin
    // did not draw takes its cell size from a generator of its own.
    let coin = rng.random_bool(0.5);
    let drawn_cell = coin.then(|| rng.random_range(6..20));
    let drawn = if coin { OtherLookBackdrop::Checker } else { OtherLookBackdrop::Gradient };
    let cell = drawn_cell.unwrap_or_else(|| ChaCha8Rng::seed_from_u64(seed ^ 0xc4ec_6e55).random_range(6..20));
    let backdrop = match backdrop.unwrap_or(drawn) {
        OtherLookBackdrop::Checker => Backdrop::Checker(a, b, cell),
        OtherLookBackdrop::Gradient => Backdrop::Gradient(a, b),
    };
    let look = Look { brightness: rng.random_range(-0.1..0.1), contrast: rng.random_range(0.8..1.2), ..Look::IDENTITY };
    Ok(restyle(&image, &look, &backdrop, rng.random_range(0.0..0.8)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `render_other_look` before the backdrop could be forced, kept as the reference for the
    /// images that earlier other-look figures were measured on.
    fn old_render_other_look(mesh: &TriMesh, view: &ViewParams, seed: u64) -> RgbaImage {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut colour = || -> [u8; 3] { std::array::from_fn(|_| rng.random_range(0..=255u8)) };
        let (object, a, b) = (colour(), colour(), colour());
        let options = RenderOptions {
            ambient: rng.random_range(0.15..0.5),
            diffuse: rng.random_range(0.5..0.9),
            light_dir: [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(0.2..1.0)],
            ..RenderOptions::default()
        };
        let camera = Camera::from_view(view, R2N2_IMAGE_SIZE, R2N2_IMAGE_SIZE).unwrap();
        let image = render_mesh_with(mesh, &camera, object, &options);
        let backdrop = if rng.random_bool(0.5) {
            Backdrop::Checker(a, b, rng.random_range(6..20))
        } else {
            Backdrop::Gradient(a, b)
        };
        let look =
            Look { brightness: rng.random_range(-0.1..0.1), contrast: rng.random_range(0.8..1.2), ..Look::IDENTITY };
        restyle(&image, &look, &backdrop, rng.random_range(0.0..0.8))
    }

    /// Forcing the backdrop family changes nothing else: the unforced render is exactly the old
    /// one and the forced render of the family its seed drew, and both families occur.
    #[test]
    fn a_forced_backdrop_keeps_the_rest_of_the_look() {
        let mesh = crate::geometry::primitives::cuboid([0.0; 3], [0.2, 0.15, 0.1]).unwrap();
        let view = ViewParams {
            azimuth_deg: 40.0,
            elevation_deg: 25.0,
            inplane_deg: 0.0,
            distance: 1.5,
            fov_deg: crate::render::R2N2_FOV_DEG,
        };
        let mut drawn = Vec::new();
        for seed in 0..6 {
            let free = render_other_look(&mesh, &view, seed).unwrap();
            assert!(free == old_render_other_look(&mesh, &view, seed), "seed {seed}: not the old render");
            let checker = render_other_look_on(&mesh, &view, seed, Some(OtherLookBackdrop::Checker)).unwrap();
            let gradient = render_other_look_on(&mesh, &view, seed, Some(OtherLookBackdrop::Gradient)).unwrap();
            assert_ne!(checker, gradient, "seed {seed}");
            assert!(free == checker || free == gradient, "seed {seed}: the free render is neither forced one");
            drawn.push(free == checker);
        }
        assert!(drawn.contains(&true) && drawn.contains(&false), "{drawn:?}");
    }
}
