//! Augmentation of renderings so that images unlike the generator's (other colours,
//! backgrounds, framing, sharpness) still embed near their shape's views.
//!
//! Works on the RGBA rendering before [`preprocess_rgba`](crate::data::batch::preprocess_rgba):
//! the result is opaque, so the preprocessing's compositing leaves it unchanged.

use image::{Rgba, RgbaImage};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Strengths of each perturbation; [`AugmentConfig::none`] turns all off.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AugmentConfig {
    /// The crop's side is a uniform fraction of the image's in `[crop_min, 1]`.
    pub crop_min: f32,
    /// Brightness, contrast, saturation and per-channel gain amplitudes.
    pub jitter: f32,
    /// Chance of repainting the object in a random colour (keeping its shading).
    pub recolor: f32,
    /// Chance of a random background (plain colour, gradient or noise image) instead of white.
    pub background: f32,
    /// Gaussian blur with a sigma uniform in `[0, blur_sigma]`, half of the time.
    pub blur_sigma: f32,
    /// Chance of another light: the object's shading remapped by a random tone curve (see
    /// [`Look::shading`]). Runs saved before it existed read 0.
    #[serde(default)]
    pub relight: f32,
}

impl Default for AugmentConfig {
    fn default() -> Self {
        AugmentConfig { crop_min: 0.85, jitter: 0.35, recolor: 0.7, background: 0.9, blur_sigma: 1.2, relight: 0.6 }
    }
}

impl AugmentConfig {
    /// Chances in `[0, 1]`, `crop_min` in `(0, 1]`, amplitudes finite and not negative.
    pub fn validate(&self) -> crate::Result<()> {
        let chances = [("recolor", self.recolor), ("background", self.background), ("relight", self.relight)];
        for (name, p) in chances {
            if !(0.0..=1.0).contains(&p) {
                return Err(crate::Error::InvalidArgument(format!(
                    "augmentation {name} is a chance in [0, 1], got {p}"
                )));
            }
        }
        if !(self.crop_min > 0.0 && self.crop_min <= 1.0) {
            return Err(crate::Error::InvalidArgument(format!("crop_min must be in (0, 1], got {}", self.crop_min)));
        }
        for (name, v) in [("jitter", self.jitter), ("blur_sigma", self.blur_sigma)] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(crate::Error::InvalidArgument(format!("augmentation {name} must be 0 or more, got {v}")));
            }
        }
        Ok(())
    }

    /// No augmentation: the full image, unchanged.
    pub fn none() -> Self {
        AugmentConfig { crop_min: 1.0, jitter: 0.0, recolor: 0.0, background: 0.0, blur_sigma: 0.0, relight: 0.0 }
    }
}

/// A background drawn behind the alpha mask.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Backdrop {
    /// One colour.
    Plain([u8; 3]),
    /// Top-left colour to bottom-right colour.
    Gradient([u8; 3], [u8; 3]),
    /// Squares of `cell` pixels in two colours.
    Checker([u8; 3], [u8; 3], u32),
    /// Smooth random colour blobs: colours drawn from `seed` on a grid of `cell` pixels,
    /// interpolated bilinearly (a random image behind the alpha mask).
    Noise {
        /// Seed of the random colours.
        seed: u64,
        /// Side of a grid cell, in pixels.
        cell: u32,
    },
}

impl Backdrop {
    fn at(&self, x: u32, y: u32, w: u32, h: u32) -> [f32; 3] {
        let f = |c: [u8; 3]| c.map(f32::from);
        match *self {
            Backdrop::Plain(c) => f(c),
            Backdrop::Gradient(a, b) => {
                let t = (x + y) as f32 / (w + h).saturating_sub(2).max(1) as f32;
                let (a, b) = (f(a), f(b));
                std::array::from_fn(|k| a[k] + (b[k] - a[k]) * t)
            }
            Backdrop::Checker(a, b, cell) => {
                f(if ((x / cell.max(1)) + (y / cell.max(1))).is_multiple_of(2) { a } else { b })
            }
            Backdrop::Noise { seed, cell } => {
                let (gx, gy) = (x as f32 / cell.max(1) as f32, y as f32 / cell.max(1) as f32);
                let (i, j) = (gx.floor() as u64, gy.floor() as u64);
                let (tx, ty) = (gx.fract(), gy.fract());
                let corner = |a: u64, b: u64| {
                    let h = crate::data::derive_seed(&[seed, a, b]).to_le_bytes();
                    [f32::from(h[0]), f32::from(h[1]), f32::from(h[2])]
                };
                let (c00, c10, c01, c11) = (corner(i, j), corner(i + 1, j), corner(i, j + 1), corner(i + 1, j + 1));
                std::array::from_fn(|k| {
                    let top = c00[k] + (c10[k] - c00[k]) * tx;
                    let bottom = c01[k] + (c11[k] - c01[k]) * tx;
                    top + (bottom - top) * ty
                })
            }
        }
    }
}

fn random_colour(rng: &mut impl Rng) -> [u8; 3] {
    std::array::from_fn(|_| rng.random_range(0..=255u8))
}

/// One random perturbation of `image` under `config`; opaque RGBA of a (possibly cropped) size.
pub fn augment(image: &RgbaImage, config: &AugmentConfig, rng: &mut impl Rng) -> RgbaImage {
    let cropped = random_crop(image, config.crop_min, rng);
    let j = config.jitter;
    let mut u = |amp: f32| {
        if amp > 0.0 { rng.random_range(-amp..=amp) } else { 0.0 }
    };
    let look = Look {
        brightness: u(j) * 0.5,
        contrast: 1.0 + u(j),
        saturation: 1.0 + u(2.0 * j),
        gains: [1.0 + u(j * 0.5), 1.0 + u(j * 0.5), 1.0 + u(j * 0.5)],
        recolor: None,
        shading: None,
    };
    let look = Look {
        recolor: rng.random_bool(f64::from(config.recolor)).then(|| random_colour(rng)),
        // No draw at all when off, so runs made before relighting existed draw the same images.
        shading: (config.relight > 0.0 && rng.random_bool(f64::from(config.relight)))
            .then(|| std::array::from_fn(|_| rng.random_range(0.05..1.0))),
        ..look
    };
    let backdrop = if rng.random_bool(f64::from(config.background)) {
        match rng.random_range(0..3) {
            0 => Backdrop::Plain(random_colour(rng)),
            1 => Backdrop::Gradient(random_colour(rng), random_colour(rng)),
            _ => Backdrop::Noise { seed: rng.random(), cell: rng.random_range(4..24) },
        }
    } else {
        Backdrop::Plain([255; 3])
    };
    let sigma =
        if config.blur_sigma > 0.0 && rng.random_bool(0.5) { rng.random_range(0.0..config.blur_sigma) } else { 0.0 };
    restyle(&cropped, &look, &backdrop, sigma)
}

/// Colour changes of the object's pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Look {
    /// Added to every channel, on the 0..1 scale.
    pub brightness: f32,
    /// Scale about mid grey.
    pub contrast: f32,
    /// Scale of the distance to the pixel's grey level.
    pub saturation: f32,
    /// Per-channel (R, G, B) scale.
    pub gains: [f32; 3],
    /// Repaint in this colour, keeping the shading (the grey level).
    pub recolor: Option<[u8; 3]>,
    /// Another light, in 2D: the grey level `g` of each object pixel becomes `curve(g)`, the
    /// piecewise-linear curve through these values at `g = 0, 1/3, 2/3, 1` (it need not be
    /// monotone, so faces that were lit can turn dark), and the pixel's colour is scaled to it.
    pub shading: Option<[f32; 4]>,
}

impl Look {
    /// No change.
    pub const IDENTITY: Look =
        Look { brightness: 0.0, contrast: 1.0, saturation: 1.0, gains: [1.0; 3], recolor: None, shading: None };

    /// The grey level `g` (0..1) under [`Look::shading`].
    fn shade(&self, g: f32) -> f32 {
        let Some(k) = self.shading else {
            return g;
        };
        let t = g.clamp(0.0, 1.0) * 3.0;
        let i = (t.floor() as usize).min(2);
        k[i] + (k[i + 1] - k[i]) * (t - i as f32)
    }
}

/// `image`'s object recoloured by `look`, over `backdrop`, blurred by `sigma` (0: none).
pub fn restyle(image: &RgbaImage, look: &Look, backdrop: &Backdrop, sigma: f32) -> RgbaImage {
    let (w, h) = image.dimensions();
    let mut out = RgbaImage::new(w, h);
    for (x, y, p) in image.enumerate_pixels() {
        let c = p.0.map(|v| f32::from(v) / 255.0);
        let grey = 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2];
        let shaded = look.shade(grey);
        let base: [f32; 3] = match look.recolor {
            // Shading kept: the colour scaled by the grey level relative to a lit mid grey.
            Some(col) => col.map(|v| f32::from(v) / 255.0 * (shaded * 1.6).min(1.4)),
            // The ratio is bounded so that near-black pixels do not turn into noise.
            None if look.shading.is_some() => {
                let r = (shaded / grey.max(1e-3)).min(4.0);
                [c[0] * r, c[1] * r, c[2] * r]
            }
            None => [c[0], c[1], c[2]],
        };
        let g = 0.299 * base[0] + 0.587 * base[1] + 0.114 * base[2];
        let a = c[3];
        let bg = backdrop.at(x, y, w, h);
        let px: [u8; 3] = std::array::from_fn(|k| {
            let v = g + (base[k] - g) * look.saturation;
            let v = ((v - 0.5) * look.contrast + 0.5 + look.brightness) * look.gains[k];
            let v = v.clamp(0.0, 1.0) * 255.0;
            (v * a + bg[k] * (1.0 - a)).round().clamp(0.0, 255.0) as u8
        });
        out.put_pixel(x, y, Rgba([px[0], px[1], px[2], 255]));
    }
    if sigma > 0.05 { image::imageops::blur(&out, sigma) } else { out }
}

fn random_crop(image: &RgbaImage, crop_min: f32, rng: &mut impl Rng) -> RgbaImage {
    let (w, h) = image.dimensions();
    if crop_min >= 1.0 || w < 4 || h < 4 {
        return image.clone();
    }
    let f = rng.random_range(crop_min.max(0.1)..=1.0);
    let (cw, ch) = (((w as f32 * f).round() as u32).clamp(1, w), ((h as f32 * f).round() as u32).clamp(1, h));
    let (x, y) = (rng.random_range(0..=w - cw), rng.random_range(0..=h - ch));
    image::imageops::crop_imm(image, x, y, cw, ch).to_image()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn disc() -> RgbaImage {
        RgbaImage::from_fn(20, 20, |x, y| {
            let inside = (x as i32 - 10).pow(2) + (y as i32 - 10).pow(2) < 36;
            if inside { Rgba([200, 40, 40, 255]) } else { Rgba([0, 0, 0, 0]) }
        })
    }

    #[test]
    fn identity_look_on_white_is_plain_compositing() {
        let im = disc();
        let out = restyle(&im, &Look::IDENTITY, &Backdrop::Plain([255; 3]), 0.0);
        let want = crate::io::composite(&im, [255; 3]);
        for (a, b) in out.pixels().zip(want.pixels()) {
            assert_eq!([a[0], a[1], a[2], a[3]], [b[0], b[1], b[2], 255]);
        }
    }

    /// The tone curve by hand: a mid grey (level 0.502, on the middle segment of the knots)
    /// and a dark red (grey level 0.089, on the first segment) scaled to their new levels.
    #[test]
    fn relighting_follows_the_tone_curve() {
        let im =
            RgbaImage::from_fn(2, 1, |x, _| if x == 0 { Rgba([128, 128, 128, 255]) } else { Rgba([76, 0, 0, 255]) });
        let look = Look { shading: Some([0.1, 0.2, 0.9, 1.0]), ..Look::IDENTITY };
        let out = restyle(&im, &look, &Backdrop::Plain([0; 3]), 0.0);
        let g0 = 128.0 / 255.0;
        let want0 = g0 * (0.2 + 0.7 * (g0 * 3.0 - 1.0)) / g0 * 255.0;
        assert!((f32::from(out.get_pixel(0, 0)[0]) - want0).abs() <= 0.5, "{:?} vs {want0}", out.get_pixel(0, 0));
        let (r, g) = (76.0f32 / 255.0, 0.299f32 * 76.0 / 255.0);
        let want1 = (r * (0.1 + 0.1 * g * 3.0) / g * 255.0).min(255.0);
        let p = out.get_pixel(1, 0);
        assert!((f32::from(p[0]) - want1).abs() <= 0.5 && p[1] == 0 && p[2] == 0, "{p:?} vs {want1}");
        // Without a curve the pixels are unchanged.
        let same = restyle(&im, &Look::IDENTITY, &Backdrop::Plain([0; 3]), 0.0);
        assert_eq!(same.get_pixel(0, 0).0, [128, 128, 128, 255]);
    }

    #[test]
    fn augmentation_is_opaque_seeded_and_keeps_the_object_inside_the_backdrop() {
        let im = disc();
        let config = AugmentConfig::default();
        assert!(config.validate().is_ok() && AugmentConfig::none().validate().is_ok());
        let bad = AugmentConfig { relight: 1.5, ..config };
        assert!(bad.validate().unwrap_err().to_string().contains("relight"));
        let a = augment(&im, &config, &mut ChaCha8Rng::seed_from_u64(5));
        let b = augment(&im, &config, &mut ChaCha8Rng::seed_from_u64(5));
        assert_eq!(a, b);
        assert!(a.pixels().all(|p| p[3] == 255));
        let (w, h) = a.dimensions();
        assert!((17..=20).contains(&w) && w == h, "crop of 0.85..1 of 20: {w} x {h}");
        // Recoloured object over a checker: the centre takes the new colour, a corner the backdrop.
        let look = Look { recolor: Some([0, 0, 255]), ..Look::IDENTITY };
        let out = restyle(&im, &look, &Backdrop::Checker([10, 200, 10], [0, 0, 0], 4), 0.0);
        let c = out.get_pixel(10, 10);
        assert!(c[2] > 100 && c[0] == 0 && c[1] == 0, "{c:?}");
        assert_eq!(out.get_pixel(0, 0).0, [10, 200, 10, 255]);
    }
}
