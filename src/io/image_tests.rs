use image::{Rgb, Rgba};

use super::*;
use crate::testing::{assert_format_err, assert_io_err, put};

#[test]
fn compositing_rounds_to_nearest_for_every_value() {
    // Pixel (x, y) has colour x and alpha y; compare with a float reference for every background.
    let rgba = RgbaImage::from_fn(256, 256, |x, y| Rgba([x as u8, x as u8, 255 - x as u8, y as u8]));
    for bg in 0..=255u8 {
        let rgb = composite(&rgba, [bg, 255 - bg, bg]);
        for (x, y, p) in rgb.enumerate_pixels() {
            let reference = |c: u32, b: u8| ((c * y + b as u32 * (255 - y)) as f64 / 255.0).round() as u8;
            assert_eq!(p[0], reference(x, bg), "c={x} a={y} bg={bg}");
            assert_eq!(p[1], reference(x, 255 - bg));
            assert_eq!(p[2], reference(255 - x, bg));
        }
    }
}

#[test]
fn loads_composites_and_resizes() {
    let dir = tempfile::tempdir().unwrap();
    // Left half opaque white, right half transparent with a hidden pure red.
    let rgba = RgbaImage::from_fn(8, 4, |x, _| if x < 4 { Rgba([255, 255, 255, 255]) } else { Rgba([255, 0, 0, 0]) });
    let p = dir.path().join("view.png");
    rgba.save(&p).unwrap();
    assert_eq!(load_image_rgba(&p).unwrap(), rgba);

    let same = load_image_rgb(&p, &ImageOptions { background: [0, 0, 0], ..Default::default() }).unwrap();
    assert_eq!(same.get_pixel(0, 0), &Rgb([255, 255, 255]));
    assert_eq!(same.get_pixel(7, 3), &Rgb([0, 0, 0]));

    let opts = ImageOptions { background: [0, 0, 0], size: Some((3, 2)), filter: FilterType::Triangle };
    let small = load_image_rgb(&p, &opts).unwrap();
    assert_eq!(small.dimensions(), (3, 2));
    // Composited before resizing: only greys, no red bled in from the hidden pixels.
    assert!(small.pixels().all(|q| q[0] == q[1] && q[1] == q[2]), "{small:?}");
    assert!(small.pixels().any(|q| q[0] > 0) && small.pixels().any(|q| q[0] < 255));

    let zero = ImageOptions { size: Some((0, 4)), ..Default::default() };
    assert!(matches!(load_image_rgb(&p, &zero), Err(Error::InvalidArgument(_))));
}

#[test]
fn bad_images_are_format_errors() {
    let dir = tempfile::tempdir().unwrap();
    let p = put(dir.path(), "empty.png", b"");
    assert_format_err(load_image_rgba(&p), &p, &["not a readable image"]);
    assert_format_err(load_image_rgb(&p, &ImageOptions::default()), &p, &["not a readable image"]);
    let p = put(dir.path(), "text.png", b"this is not a png");
    assert_format_err(load_image_rgba(&p), &p, &["not a readable image"]);
    let p = dir.path().join("missing.png");
    assert_io_err(load_image_rgba(&p), &p);
    assert_io_err(load_image_rgb(&p, &ImageOptions::default()), &p);
}

#[test]
fn chw_layout_and_normalization() {
    let img = RgbImage::from_fn(2, 1, |x, _| if x == 0 { Rgb([255, 0, 51]) } else { Rgb([0, 255, 102]) });
    let chw = image_to_chw(&img, [0.5, 0.5, 0.5], [0.5, 0.25, 2.0]);
    // (v/255 - 0.5)/std: R 1, -1; G -2, 2; B (0.2-0.5)/2, (0.4-0.5)/2.
    let expected = [1.0, -1.0, -2.0, 2.0, -0.15, -0.05];
    assert_eq!(chw.len(), 6);
    for (a, b) in chw.iter().zip(expected) {
        assert!((a - b).abs() < 1e-6, "{chw:?}");
    }
}
