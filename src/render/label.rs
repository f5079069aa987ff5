//! Text on images: column headers and per-panel captions, in the embedded DejaVu Sans (no system
//! font needed), rasterized by plotters' ab_glyph backend.

use std::sync::Once;

use image::{Rgba, RgbaImage};
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::{Error, Result};

/// The family name the embedded font is registered under (plotters draws only registered fonts).
pub const FONT_FAMILY: &str = "sans-serif";
/// Height of the band [`with_headers`] adds above an image.
pub const HEADER_BAND_PX: u32 = 28;
/// Font size of the headers.
pub const HEADER_FONT_PX: u32 = 17;
/// Font size of the captions.
pub const CAPTION_FONT_PX: u32 = 14;
const INK: [u8; 3] = [30, 30, 30];
/// Pixels around a caption's text on its backing.
const PAD: u32 = 3;

static FONT_ONCE: Once = Once::new();

/// Registers the embedded DejaVu Sans as [`FONT_FAMILY`] (once; later calls do nothing).
pub fn register_embedded_font() {
    FONT_ONCE.call_once(|| {
        static DEJAVU: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        // The bytes are a valid TrueType file, embedded at build time.
        plotters::style::register_font(FONT_FAMILY, FontStyle::Normal, DEJAVU).ok();
    });
}

fn label_error(e: impl std::fmt::Display) -> Error {
    Error::InvalidArgument(format!("drawing a label: {e}"))
}

/// Where plotters' ab_glyph backend puts a glyph: its outline's top at `y + size / 2 + min_y`,
/// with `min_y` down to about -0.9 em for accents, so the text is drawn this far down its box.
fn text_top(size_px: u32) -> u32 {
    (size_px * 2).div_ceil(5)
}

/// The box `(width, height)` that [`draw_text`] paints into for `text` at `size_px`: the text's
/// advance, and room for accents above and descenders below.
pub fn text_box(text: &str, size_px: u32) -> Result<(u32, u32)> {
    register_embedded_font();
    let (w, _) = (FONT_FAMILY, f64::from(size_px)).into_font().box_size(text).map_err(label_error)?;
    Ok((w + 2, text_top(size_px) + (size_px * 4).div_ceil(5) + 1))
}

/// `text`, cut at the end (with an ellipsis) until its box is at most `max_width` wide.
pub fn fit_text(text: &str, size_px: u32, max_width: u32) -> Result<String> {
    if text_box(text, size_px)?.0 <= max_width {
        return Ok(text.to_string());
    }
    let chars: Vec<char> = text.chars().collect();
    for keep in (0..chars.len()).rev() {
        let cut: String = chars[..keep].iter().chain(['…'].iter()).collect();
        if text_box(&cut, size_px)?.0 <= max_width {
            return Ok(cut);
        }
    }
    Ok(String::new())
}

/// Draws `text` in `colour` with its box's top-left at `(x, y)`, blended over what is there
/// (anti-aliased edges); parts outside the image are clipped. Nothing is painted outside
/// [`text_box`]. Returns that box's size.
pub fn draw_text(
    image: &mut RgbaImage,
    text: &str,
    (x, y): (i64, i64),
    size_px: u32,
    colour: [u8; 3],
) -> Result<(u32, u32)> {
    let (w, h) = text_box(text, size_px)?;
    // Black on white, so each pixel's darkness is the glyphs' coverage.
    let mut buffer = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        let style = TextStyle::from((FONT_FAMILY, f64::from(size_px)).into_font()).color(&BLACK);
        root.draw_text(text, &style, (1, text_top(size_px) as i32)).map_err(label_error)?;
        root.present().map_err(label_error)?;
    }
    for (i, px) in buffer.chunks_exact(3).enumerate() {
        let coverage = f32::from(255 - px[0]) / 255.0;
        let (tx, ty) = (x + (i as u32 % w) as i64, y + (i as u32 / w) as i64);
        if coverage == 0.0 || tx < 0 || ty < 0 || tx >= i64::from(image.width()) || ty >= i64::from(image.height()) {
            continue;
        }
        let p = image.get_pixel_mut(tx as u32, ty as u32);
        for c in 0..3 {
            p.0[c] = (f32::from(p.0[c]) * (1.0 - coverage) + f32::from(colour[c]) * coverage).round() as u8;
        }
        p.0[3] = p.0[3].max((coverage * 255.0).round() as u8);
    }
    Ok((w, h))
}

/// `image` with a white band of [`HEADER_BAND_PX`] above it holding `headers`, each centred over
/// its column (the width split evenly between them).
pub fn with_headers(image: &RgbaImage, headers: &[&str]) -> Result<RgbaImage> {
    let (w, h) = image.dimensions();
    let mut out = RgbaImage::from_pixel(w, h + HEADER_BAND_PX, Rgba([255, 255, 255, 255]));
    image::imageops::replace(&mut out, image, 0, i64::from(HEADER_BAND_PX));
    let column = w / headers.len().max(1) as u32;
    for (k, header) in headers.iter().enumerate() {
        let text = fit_text(header, HEADER_FONT_PX, column.saturating_sub(4))?;
        let (tw, th) = text_box(&text, HEADER_FONT_PX)?;
        let x = i64::from(column) * k as i64 + i64::from(column.saturating_sub(tw) / 2);
        draw_text(&mut out, &text, (x, i64::from(HEADER_BAND_PX.saturating_sub(th) / 2 + 1)), HEADER_FONT_PX, INK)?;
    }
    Ok(out)
}

/// Writes `text` at the bottom left of the panel `(x, y, size)` of `image`, on a light backing
/// so that it reads over any rendering; cut to fit the panel's width.
pub fn caption(image: &mut RgbaImage, text: &str, (x, y, size): (u32, u32, u32)) -> Result<()> {
    let text = fit_text(text, CAPTION_FONT_PX, size.saturating_sub(2 * PAD + 4))?;
    if text.is_empty() {
        return Ok(());
    }
    let (tw, th) = text_box(&text, CAPTION_FONT_PX)?;
    let (bx, by) = (x + 2, (y + size).saturating_sub(th + 2 * PAD + 2));
    for py in by..(by + th + 2 * PAD).min(image.height()) {
        for px in bx..(bx + tw + 2 * PAD).min(image.width()) {
            let p = image.get_pixel_mut(px, py);
            for c in 0..3 {
                p.0[c] = ((u16::from(p.0[c]) + 3 * 255) / 4) as u8;
            }
            p.0[3] = 255;
        }
    }
    draw_text(image, &text, (i64::from(bx + PAD), i64::from(by + PAD)), CAPTION_FONT_PX, INK)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dark(p: &Rgba<u8>) -> bool {
        p.0[..3].iter().all(|&v| v < 128)
    }

    /// A label paints dark pixels inside its box and leaves everything outside it as it was.
    #[test]
    fn text_is_drawn_inside_its_box_only() {
        let bg = Rgba([250, 240, 230, 255]);
        let mut img = RgbaImage::from_pixel(200, 60, bg);
        let (x, y) = (20u32, 10u32);
        let (w, h) = draw_text(&mut img, "Ours (gyp) 0.0123", (i64::from(x), i64::from(y)), 16, [0, 0, 0]).unwrap();
        assert!(w > 16 * 4 && w < 200 - x && h > 16 && h < 2 * 16, "box {w}x{h}");
        // Nothing is cut: the box's first and last rows stay blank (the glyphs fit inside it).
        for py in [y, y + h - 1] {
            assert!((x..x + w).all(|px| img.get_pixel(px, py) == &bg), "row {py} of the box is inked");
        }
        let inside = |px: u32, py: u32| (x..x + w).contains(&px) && (y..y + h).contains(&py);
        let mut dark_inside = 0;
        for (px, py, p) in img.enumerate_pixels() {
            if inside(px, py) {
                dark_inside += usize::from(dark(p));
            } else {
                assert_eq!(p, &bg, "pixel ({px}, {py}) outside the box changed");
            }
        }
        // Fifteen glyphs of a 16 px font: tens of fully inked pixels each, far from filling the box.
        assert!(dark_inside > 15 * 10 && dark_inside < (w * h / 2) as usize, "{dark_inside} dark pixels");
    }

    #[test]
    fn longer_text_has_a_wider_box_and_fitting_cuts_it() {
        let (short, _) = text_box("CD", 16).unwrap();
        let (long, _) = text_box("CD CD CD CD", 16).unwrap();
        assert!(long > 3 * short, "{short} vs {long}");
        let cut = fit_text("a rather long template name", 13, 60).unwrap();
        assert!(cut.ends_with('…') && text_box(&cut, 13).unwrap().0 <= 60, "{cut:?}");
        assert_eq!(fit_text("chair", 13, 200).unwrap(), "chair");
    }

    /// The band is added above, the image kept below it, and each column's header sits in its column.
    #[test]
    fn headers_add_a_band_with_one_label_per_column() {
        let img = RgbaImage::from_pixel(300, 50, Rgba([200, 10, 10, 255]));
        let out = with_headers(&img, &["input", "template", "deformed"]).unwrap();
        assert_eq!(out.dimensions(), (300, 50 + HEADER_BAND_PX));
        for (x, y, p) in img.enumerate_pixels() {
            assert_eq!(out.get_pixel(x, y + HEADER_BAND_PX), p);
        }
        for column in 0..3 {
            let inked = (column * 100..(column + 1) * 100)
                .flat_map(|x| (0..HEADER_BAND_PX).map(move |y| (x, y)))
                .filter(|&(x, y)| dark(out.get_pixel(x, y)))
                .count();
            assert!(inked > 20, "column {column}: {inked} dark pixels in the band");
        }
    }

    /// A caption darkens pixels at the panel's bottom and nothing in its top half.
    #[test]
    fn a_caption_sits_at_the_bottom_of_its_panel() {
        let mut img = RgbaImage::from_pixel(256, 128, Rgba([255, 255, 255, 255]));
        caption(&mut img, "chair, CD 0.0412", (128, 0, 128)).unwrap();
        let dark_at = |xs: std::ops::Range<u32>, ys: std::ops::Range<u32>| {
            xs.flat_map(|x| ys.clone().map(move |y| (x, y))).filter(|&(x, y)| dark(img.get_pixel(x, y))).count()
        };
        assert_eq!(dark_at(0..128, 0..128), 0, "the panel on the left is untouched");
        assert_eq!(dark_at(128..256, 0..64), 0);
        assert!(dark_at(128..256, 100..128) > 50);
    }
}
