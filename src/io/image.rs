//! Images for the network: decoding, compositing transparent renders over a background,
//! resizing, and the CHW float layout.

use std::path::Path;

use image::imageops::FilterType;
use image::{ImageReader, RgbImage, RgbaImage};

use crate::{Error, Result};

/// How [`load_image_rgb`] turns a file into an RGB image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ImageOptions {
    /// Colour shown through transparent pixels (3D-R2N2's renders are RGBA).
    pub background: [u8; 3],
    /// Resize to `(width, height)` after compositing; `None` keeps the file's size.
    pub size: Option<(u32, u32)>,
    /// Resampling filter used when resizing.
    pub filter: FilterType,
}

impl Default for ImageOptions {
    /// White background, no resize, bilinear (`Triangle`) filter.
    fn default() -> Self {
        ImageOptions { background: [255; 3], size: None, filter: FilterType::Triangle }
    }
}

/// Decodes an image file (format from its content, else its extension) to RGBA8.
pub fn load_image_rgba(path: impl AsRef<Path>) -> Result<RgbaImage> {
    let path = path.as_ref();
    let reader = ImageReader::open(path).map_err(|e| Error::io(path, e))?;
    // Running out of bytes is a malformed (empty or truncated) file, not an I/O failure.
    let io_or_format = |e: std::io::Error| match e.kind() {
        std::io::ErrorKind::UnexpectedEof => {
            Error::format(path, "not a readable image: the file is empty or truncated")
        }
        _ => Error::io(path, e),
    };
    let reader = reader.with_guessed_format().map_err(io_or_format)?;
    let image = reader.decode().map_err(|e| match e {
        image::ImageError::IoError(e) => io_or_format(e),
        e => Error::format(path, format!("not a readable image: {e}")),
    })?;
    Ok(image.to_rgba8())
}

/// Writes `image` to `path` as a PNG, atomically.
///
/// # Errors
/// The encoder's failure (named as this file's), or the write's.
pub fn write_png(path: impl AsRef<Path>, image: &RgbaImage) -> Result<()> {
    let path = path.as_ref();
    let mut bytes = Vec::new();
    image
        .write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
        .map_err(|e| Error::format(path, format!("encoding PNG: {e}")))?;
    crate::io::write_atomic_bytes(path, &bytes)
}

/// Decodes an image, composites it over `options.background` and resizes it.
///
/// Each channel becomes `round((c * a + bg * (255 - a)) / 255)`, computed exactly in
/// integers as `(c * a + bg * (255 - a) + 127) / 255` (no ties occur since 255 is odd),
/// so opaque pixels keep their colour and fully transparent ones take the background.
/// Compositing happens before resizing, so hidden colours of transparent pixels never
/// bleed into the result.
pub fn load_image_rgb(path: impl AsRef<Path>, options: &ImageOptions) -> Result<RgbImage> {
    if let Some((w, h)) = options.size
        && (w == 0 || h == 0)
    {
        return Err(Error::InvalidArgument(format!("image size must be positive, got {w} x {h}")));
    }
    let rgba = load_image_rgba(path)?;
    let rgb = composite(&rgba, options.background);
    Ok(match options.size {
        Some((w, h)) if (w, h) != rgb.dimensions() => image::imageops::resize(&rgb, w, h, options.filter),
        _ => rgb,
    })
}

/// `rgba` over a plain `bg` colour, exactly as [`load_image_rgb`] does.
pub fn composite(rgba: &RgbaImage, bg: [u8; 3]) -> RgbImage {
    let (w, h) = rgba.dimensions();
    let mut out = RgbImage::new(w, h);
    for (o, p) in out.pixels_mut().zip(rgba.pixels()) {
        let a = p[3] as u32;
        for k in 0..3 {
            o[k] = ((p[k] as u32 * a + bg[k] as u32 * (255 - a) + 127) / 255) as u8;
        }
    }
    out
}

/// An RGB image as a `[3, H, W]` channel-first `f32` buffer, each channel normalized as
/// `(value / 255 - mean[c]) / std[c]` (torchvision's convention: `mean`, `std` on the 0..1
/// scale, e.g. ImageNet's `[0.485, 0.456, 0.406]`, `[0.229, 0.224, 0.225]`).
///
/// `std` entries must be positive and finite; they are program constants, not user input.
///
/// # Shapes
/// - returns `3 * H * W` values, index `(c * H + y) * W + x`
pub fn image_to_chw(image: &RgbImage, mean: [f32; 3], std: [f32; 3]) -> Vec<f32> {
    debug_assert!(std.iter().all(|s| s.is_finite() && *s > 0.0), "image_to_chw: std must be positive, got {std:?}");
    let (w, h) = image.dimensions();
    let plane = (w * h) as usize;
    let mut out = vec![0.0f32; 3 * plane];
    for (i, p) in image.pixels().enumerate() {
        for c in 0..3 {
            out[c * plane + i] = (p[c] as f32 / 255.0 - mean[c]) / std[c];
        }
    }
    out
}

#[cfg(test)]
#[path = "image_tests.rs"]
mod tests;
