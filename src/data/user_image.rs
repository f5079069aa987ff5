//! Users' images as the networks were trained to see them: the object cut out (from the alpha
//! channel, a given mask, or the plain background's colour) and framed like a 3D-R2N2 rendering.

use image::imageops::FilterType;
use image::{GrayImage, RgbaImage};

use crate::render::R2N2_IMAGE_SIZE;
use crate::{Error, Result};

/// Median share of the image side that the object's longer side spans in the renderings
/// (measured on 60 random views of the built-in dataset: 0.64, range 0.34 to 0.88).
pub const RENDERING_FILL: f32 = 0.64;

/// Where the object's mask came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MaskSource {
    /// The image's own alpha channel.
    Alpha,
    /// A mask image given with it.
    Given,
    /// Pixels that differ from the colour of the image's border.
    BorderColour,
}

/// Channel difference from the border colour above which a pixel is the object's.
const BACKGROUND_TOLERANCE: i32 = 24;

/// Cuts the object out of `image` and frames it like a rendering: `R2N2_IMAGE_SIZE` square,
/// transparent around the object, the object's longer side [`RENDERING_FILL`] of the side,
/// centred. The mask is `mask` when given (non-zero = object; same size as the image), else
/// the alpha channel when some pixel is not opaque, else everything that differs from the
/// median colour of the image's border.
///
/// # Errors
/// [`Error::InvalidArgument`] for an empty image, a mask of another size, or a mask that finds
/// no object (or finds only object, with no background around it).
pub fn frame_object(image: &RgbaImage, mask: Option<&GrayImage>) -> Result<(RgbaImage, MaskSource)> {
    let (w, h) = image.dimensions();
    if w == 0 || h == 0 {
        return Err(Error::InvalidArgument("the image is empty".into()));
    }
    let (inside, source): (Vec<bool>, MaskSource) = match mask {
        Some(m) if m.dimensions() != (w, h) => {
            return Err(Error::InvalidArgument(format!(
                "the mask is {} x {} but the image is {w} x {h}",
                m.width(),
                m.height()
            )));
        }
        Some(m) => (m.pixels().map(|p| p[0] > 0).collect(), MaskSource::Given),
        None if image.pixels().any(|p| p[3] < 255) => {
            (image.pixels().map(|p| p[3] >= 128).collect(), MaskSource::Alpha)
        }
        None => {
            let bg = border_colour(image);
            let differs =
                |p: &image::Rgba<u8>| (0..3).any(|c| (p[c] as i32 - bg[c] as i32).abs() > BACKGROUND_TOLERANCE);
            (image.pixels().map(differs).collect(), MaskSource::BorderColour)
        }
    };
    let count = inside.iter().filter(|&&v| v).count();
    if count == 0 {
        return Err(Error::InvalidArgument(format!(
            "no object found ({source:?} mask is empty): give an image with a transparent or plain background, or --mask"
        )));
    }
    let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
    for (i, _) in inside.iter().enumerate().filter(|(_, v)| **v) {
        let (x, y) = (i as u32 % w, i as u32 / w);
        (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
    }
    let (bw, bh) = (x1 - x0 + 1, y1 - y0 + 1);
    if source == MaskSource::BorderColour && bw == w && bh == h && count * 100 > (w * h) as usize * 98 {
        return Err(Error::InvalidArgument(
            "no background found: the object fills the whole image; give a mask with --mask".into(),
        ));
    }
    let mut cut = RgbaImage::new(bw, bh);
    for y in 0..bh {
        for x in 0..bw {
            let mut p = *image.get_pixel(x0 + x, y0 + y);
            if !inside[((y0 + y) * w + x0 + x) as usize] {
                p[3] = 0;
            } else if source != MaskSource::Alpha {
                p[3] = 255;
            }
            cut.put_pixel(x, y, p);
        }
    }
    let side = R2N2_IMAGE_SIZE;
    let target = (RENDERING_FILL * side as f32).round().max(1.0);
    let scale = target / bw.max(bh) as f32;
    let (nw, nh) = (((bw as f32 * scale).round() as u32).max(1), ((bh as f32 * scale).round() as u32).max(1));
    let resized = image::imageops::resize(&cut, nw, nh, FilterType::Triangle);
    let mut out = RgbaImage::new(side, side);
    image::imageops::overlay(&mut out, &resized, i64::from((side - nw) / 2), i64::from((side - nh) / 2));
    Ok((out, source))
}

/// Per-channel median of the image's outermost pixels.
fn border_colour(image: &RgbaImage) -> [u8; 3] {
    let (w, h) = image.dimensions();
    let mut border = Vec::new();
    for x in 0..w {
        border.push(*image.get_pixel(x, 0));
        border.push(*image.get_pixel(x, h - 1));
    }
    for y in 0..h {
        border.push(*image.get_pixel(0, y));
        border.push(*image.get_pixel(w - 1, y));
    }
    std::array::from_fn(|c| {
        let mut v: Vec<u8> = border.iter().map(|p| p[c]).collect();
        v.sort_unstable();
        v[v.len() / 2]
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgba;

    /// A red 40 x 20 box on a grey 200 x 100 background.
    fn boxed(background: [u8; 4]) -> RgbaImage {
        RgbaImage::from_fn(200, 100, |x, y| {
            if (50..90).contains(&x) && (30..50).contains(&y) { Rgba([200, 20, 20, 255]) } else { Rgba(background) }
        })
    }

    fn object_box(img: &RgbaImage) -> (u32, u32, u32, u32) {
        let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
        for (x, y, p) in img.enumerate_pixels() {
            if p[3] > 0 {
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
            }
        }
        (x0, y0, x1, y1)
    }

    #[test]
    fn plain_and_transparent_backgrounds_give_the_same_framing() {
        let (plain, s1) = frame_object(&boxed([128, 128, 128, 255]), None).unwrap();
        let (clear, s2) = frame_object(&boxed([0, 0, 0, 0]), None).unwrap();
        assert_eq!((s1, s2), (MaskSource::BorderColour, MaskSource::Alpha));
        assert_eq!(plain.dimensions(), (137, 137));
        // 40 px wide -> 88 px (0.64 * 137), 20 high -> 44; centred.
        let (x0, y0, x1, y1) = object_box(&plain);
        assert_eq!((x1 - x0 + 1, y1 - y0 + 1), (88, 44));
        assert!((x0 as i32 - (137 - 88) / 2).abs() <= 1 && (y0 as i32 - (137 - 44) / 2).abs() <= 1, "{x0} {y0}");
        assert_eq!(object_box(&clear), (x0, y0, x1, y1));
        assert_eq!(*plain.get_pixel(68, 68), Rgba([200, 20, 20, 255]));
    }

    #[test]
    fn images_without_an_object_or_background_are_refused() {
        let e = frame_object(&RgbaImage::from_pixel(10, 10, Rgba([9, 9, 9, 255])), None).unwrap_err().to_string();
        assert!(e.contains("no object found"), "{e}");
        let e = frame_object(&RgbaImage::new(0, 0), None).unwrap_err().to_string();
        assert!(e.contains("empty"), "{e}");
        let mask = GrayImage::new(3, 3);
        let e = frame_object(&boxed([0, 0, 0, 255]), Some(&mask)).unwrap_err().to_string();
        assert!(e.contains("3 x 3") && e.contains("200 x 100"), "{e}");
    }
}
