//! Input images: loading renderings and normalizing them.

use std::path::Path;

use image::RgbaImage;
use image::imageops::FilterType;

use crate::io;
use crate::render::R2N2_IMAGE_SIZE;
use crate::{Error, Result};

/// How a rendering becomes the network's input image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageConfig {
    /// Side of the square input, in pixels (137, the renderings' own size, by default).
    pub size: u32,
    /// Colour composited behind the transparent background of the RGBA renderings.
    pub background: [u8; 3],
    /// Per-channel normalization `(v / 255 - mean) / std`; the default maps to [-1, 1].
    pub mean: [f32; 3],
    /// See `mean`.
    pub std: [f32; 3],
}

impl Default for ImageConfig {
    fn default() -> Self {
        ImageConfig { size: R2N2_IMAGE_SIZE, background: [255; 3], mean: [0.5; 3], std: [0.5; 3] }
    }
}

impl ImageConfig {
    /// Checks the size is 1 to 4096, the mean finite and the std positive.
    pub fn validate(&self) -> Result<()> {
        if self.size == 0 || self.size > 4096 {
            return Err(Error::InvalidArgument(format!("image size must be 1 to 4096, got {}", self.size)));
        }
        if !self.std.iter().all(|s| s.is_finite() && *s > 0.0) || !self.mean.iter().all(|m| m.is_finite()) {
            return Err(Error::InvalidArgument(format!(
                "image mean must be finite and std positive, got {:?} and {:?}",
                self.mean, self.std
            )));
        }
        Ok(())
    }

    /// Values a pixel channel can take after normalization, `(lo, hi)`.
    pub fn value_range(&self) -> [(f32, f32); 3] {
        std::array::from_fn(|c| ((0.0 - self.mean[c]) / self.std[c], (1.0 - self.mean[c]) / self.std[c]))
    }
}

/// Loads one rendering as a `[3, size, size]` CHW buffer with [`preprocess_rgba`]. The second
/// value is a warning when the file is not 137 x 137 (it is resized anyway).
///
/// # Shapes
/// - returns `3 * size * size` values, index `(c * size + y) * size + x`
pub fn load_view_image(path: &Path, config: &ImageConfig) -> Result<(Vec<f32>, Option<String>)> {
    let rgba = io::load_image_rgba(path)?;
    let (w, h) = rgba.dimensions();
    let warning = ((w, h) != (R2N2_IMAGE_SIZE, R2N2_IMAGE_SIZE)).then(|| {
        format!(
            "{} is {w} x {h}, not {R2N2_IMAGE_SIZE} x {R2N2_IMAGE_SIZE}; resized to {} x {}",
            path.display(),
            config.size,
            config.size
        )
    });
    Ok((preprocess_rgba(&rgba, config), warning))
}

/// The one image preprocessing of the networks, at training and at query time: composited
/// over `config.background` (before resizing, so hidden colours never bleed), resized to
/// `config.size` square (bilinear), normalized.
///
/// # Shapes
/// - returns `3 * size * size` values, index `(c * size + y) * size + x`
pub fn preprocess_rgba(image: &RgbaImage, config: &ImageConfig) -> Vec<f32> {
    let mut rgb = io::composite(image, config.background);
    if rgb.dimensions() != (config.size, config.size) {
        rgb = image::imageops::resize(&rgb, config.size, config.size, FilterType::Triangle);
    }
    io::image_to_chw(&rgb, config.mean, config.std)
}
