//! The evaluation's figures as PNGs: charts drawn with plotters (text in the embedded DejaVu
//! Sans, so no system font is needed), clouds and meshes with the project's renderer.

use std::sync::Once;

use image::{Rgba, RgbaImage};
use plotters::prelude::*;

use crate::{Error, Result};

const WHITE_PX: Rgba<u8> = Rgba([255, 255, 255, 255]);
/// Series colours, in order.
pub const COLOURS: [[u8; 3]; 4] = [[200, 80, 50], [60, 110, 200], [60, 160, 80], [150, 80, 170]];
const GUIDE: RGBColor = RGBColor(150, 150, 150);
const FONT: &str = "sans-serif";

static FONT_ONCE: Once = Once::new();

/// plotters' ab_glyph backend draws only fonts registered by name.
fn register_font() {
    FONT_ONCE.call_once(|| {
        debug_assert_eq!(FONT, crate::render::label::FONT_FAMILY);
        crate::render::label::register_embedded_font();
    });
}

/// One named series of `(x, y)` points.
#[derive(Debug, Clone, Copy)]
pub struct Series<'a> {
    /// The series' name in the legend.
    pub label: &'a str,
    /// The series' `(x, y)` points.
    pub points: &'a [(f64, f64)],
}

/// A chart's title and axis names.
#[derive(Debug, Clone, Copy)]
pub struct ChartText<'a> {
    /// The chart's title.
    pub title: &'a str,
    /// The x axis' name.
    pub x: &'a str,
    /// The y axis' name.
    pub y: &'a str,
}

fn colour(k: usize) -> RGBColor {
    let c = COLOURS[k % COLOURS.len()];
    RGBColor(c[0], c[1], c[2])
}

fn chart_error(e: impl std::fmt::Display) -> Error {
    Error::InvalidArgument(format!("drawing a chart: {e}"))
}

/// The range `[0, max]` of the values, a little wider so nothing sits on the border.
fn upper(values: impl Iterator<Item = f64>) -> f64 {
    let m = values.filter(|v| v.is_finite()).fold(0.0f64, f64::max);
    if m > 0.0 { m * 1.05 } else { 1.0 }
}

/// Draws into an RGB buffer of `size` with `draw`, then hands it back as RGBA.
fn draw_rgb(
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend, plotters::coord::Shift>) -> Result<()>,
) -> Result<RgbaImage> {
    register_font();
    let mut buffer = vec![255u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, size).into_drawing_area();
        draw(&root)?;
        root.present().map_err(chart_error)?;
    }
    let rgb = image::RgbImage::from_raw(size.0, size.1, buffer)
        .ok_or_else(|| Error::InvalidArgument("chart buffer of the wrong size".into()))?;
    Ok(image::DynamicImage::ImageRgb8(rgb).to_rgba8())
}

/// Tick labels: whole numbers from 10 up (steps), otherwise the shortest decimal of the
/// value rounded to 6 places (no float noise such as 0.30000000000000004).
fn tick(v: &f64) -> String {
    if v.abs() >= 10.0 { format!("{v:.0}") } else { format!("{}", (v * 1e6).round() / 1e6) }
}

/// A chart of `series` on axes `[0, x_max] x [0, y_max]`, as dots or as lines with dots.
fn chart(
    size: (u32, u32),
    text: &ChartText,
    series: &[Series],
    (x_max, y_max): (f64, f64),
    diagonal: bool,
    lines: bool,
) -> Result<RgbaImage> {
    draw_rgb(size, |root| {
        root.fill(&WHITE).map_err(chart_error)?;
        let mut chart = ChartBuilder::on(root)
            .caption(text.title, (FONT, 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(0f64..x_max, 0f64..y_max)
            .map_err(chart_error)?;
        chart
            .configure_mesh()
            .light_line_style(RGBColor(235, 235, 235))
            .x_desc(text.x)
            .y_desc(text.y)
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .label_style((FONT, 12))
            .axis_desc_style((FONT, 13))
            .draw()
            .map_err(chart_error)?;
        if diagonal {
            let top = x_max.min(y_max);
            chart
                .draw_series(LineSeries::new([(0.0, 0.0), (top, top)], GUIDE.stroke_width(1)))
                .map_err(chart_error)?
                .label("y = x")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], GUIDE));
        }
        for (k, s) in series.iter().enumerate() {
            let c = colour(k);
            if lines {
                chart.draw_series(LineSeries::new(s.points.iter().copied(), c.stroke_width(2))).map_err(chart_error)?;
            }
            chart
                .draw_series(s.points.iter().map(|&p| Circle::new(p, 2, c.filled())))
                .map_err(chart_error)?
                .label(format!("{} ({})", s.label, s.points.len()))
                .legend(move |(x, y)| Circle::new((x + 9, y), 4, c.filled()));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font((FONT, 12))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .draw()
            .map_err(chart_error)?;
        Ok(())
    })
}

/// A scatter of the series with the guide `y = x`, both axes from 0 to the largest value
/// (returned, for the caption).
///
/// # Errors
/// plotters failing to draw (for example a size too small for the axes).
pub fn scatter_with_diagonal(series: &[Series], text: &ChartText, size: u32) -> Result<(RgbaImage, f64)> {
    let top = upper(series.iter().flat_map(|s| s.points.iter().flat_map(|&(x, y)| [x, y])));
    Ok((chart((size, size), text, series, (top, top), true, false)?, top))
}

/// Lines through each series' points (x ascending), axes from 0 to the largest x and y.
///
/// # Errors
/// plotters failing to draw.
pub fn line_chart(series: &[Series], text: &ChartText, size: (u32, u32)) -> Result<RgbaImage> {
    let x_max = upper(series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
    let y_max = upper(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
    chart(size, text, series, (x_max, y_max), false, true)
}

/// What one panel of a grid row shows.
#[derive(Debug, Clone, Copy)]
pub enum Panel<'a> {
    /// A point cloud, rendered as dots.
    Cloud(&'a [crate::geometry::Vec3]),
    /// A triangle mesh, rendered as its surface.
    Mesh(&'a crate::geometry::TriMesh),
}

/// One row of a grid: the input image and three panels (template, output, ground truth) seen
/// from the input's camera.
pub struct GridRow<'a> {
    /// The input image.
    pub input: &'a RgbaImage,
    /// The input's camera, the panels' view.
    pub view: crate::render::ViewParams,
    /// The template, the output and the ground truth, in that order.
    pub panels: [Panel<'a>; 3],
}

/// The column headers of [`visual_grid`].
pub const GRID_HEADERS: [&str; 4] = ["input", "retrieved template", "Ours", "truth"];

/// A grid of reconstructions: per row, the input image, then the template (blue), the output
/// (orange) and the ground truth (green), each `cell` pixels square and rendered from the
/// input's view, under a band of [`GRID_HEADERS`] ([`crate::render::label::HEADER_BAND_PX`] tall).
///
/// # Errors
/// A view the camera cannot be built from.
pub fn visual_grid(rows: &[GridRow], cell: u32) -> Result<RgbaImage> {
    labelled_grid(rows, &[], cell)
}

/// The captions of one [`labelled_grid`] row: the category on the input, the Chamfer distance
/// to the truth on the template and on the output, nothing on the truth.
pub fn grid_captions(category: &str, template_cd: f64, output_cd: f64) -> [String; 4] {
    [category.to_string(), format!("CD {template_cd:.4}"), format!("CD {output_cd:.4}"), String::new()]
}

/// [`visual_grid`] with `captions[r][k]` written at the bottom of panel `k` of row `r` (say the
/// category on the input and the CD on the others); rows past the end or empty strings get none.
///
/// # Errors
/// A view the camera cannot be built from.
pub fn labelled_grid(rows: &[GridRow], captions: &[[String; 4]], cell: u32) -> Result<RgbaImage> {
    let mut sheet = RgbaImage::from_pixel(4 * cell, cell * rows.len().max(1) as u32, WHITE_PX);
    for (r, row) in rows.iter().enumerate() {
        let y = i64::from(cell) * r as i64;
        let input = image::imageops::resize(row.input, cell, cell, image::imageops::FilterType::Triangle);
        image::imageops::overlay(&mut sheet, &input, 0, y);
        let camera = crate::render::Camera::from_view(&row.view, cell, cell)?;
        let colours = [[120, 120, 200], [200, 90, 60], [90, 160, 90]];
        for (k, (panel, colour)) in row.panels.iter().zip(colours).enumerate() {
            let img = match panel {
                // Denser clouds get smaller dots so that they stay readable.
                Panel::Cloud(c) => {
                    let radius = if c.len() > 4096 { 0.8 } else { 1.5 };
                    crate::render::render_points(c, &camera, colour, radius)
                }
                Panel::Mesh(m) => crate::render::render_mesh(m, &camera, colour),
            };
            image::imageops::overlay(&mut sheet, &img, i64::from(cell) * (k as i64 + 1), y);
        }
        for (k, text) in captions.get(r).into_iter().flatten().enumerate() {
            if !text.is_empty() {
                crate::render::label::caption(&mut sheet, text, (cell * k as u32, cell * r as u32, cell))?;
            }
        }
    }
    crate::render::label::with_headers(&sheet, &GRID_HEADERS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec3;

    fn count(img: &RgbaImage, f: impl Fn(&Rgba<u8>) -> bool) -> usize {
        img.pixels().filter(|p| f(p)).count()
    }

    fn is(c: [u8; 3]) -> impl Fn(&Rgba<u8>) -> bool {
        move |p| p.0[..3] == c
    }

    /// Mean pixel position of a colour.
    fn centroid(img: &RgbaImage, c: [u8; 3]) -> (f64, f64) {
        let hits: Vec<(u32, u32)> =
            img.enumerate_pixels().filter(|(_, _, p)| p.0[..3] == c).map(|(x, y, _)| (x, y)).collect();
        let n = hits.len().max(1) as f64;
        (hits.iter().map(|h| f64::from(h.0)).sum::<f64>() / n, hits.iter().map(|h| f64::from(h.1)).sum::<f64>() / n)
    }

    fn right_half(img: &RgbaImage) -> RgbaImage {
        let (w, h) = img.dimensions();
        image::imageops::crop_imm(img, w / 2, 0, w - w / 2, h).to_image()
    }

    const TEXT: ChartText = ChartText { title: "title", x: "x axis", y: "y axis" };

    /// A point far right and low lands in the right, lower part of the plot; the guide, the
    /// axes' text and the legend are drawn.
    #[test]
    fn scatter_puts_points_where_the_values_say_with_text() {
        let points = [(2.0, 0.2)];
        let (img, top) = scatter_with_diagonal(&[Series { label: "a", points: &points }], &TEXT, 300).unwrap();
        assert!((top - 2.1).abs() < 1e-9);
        assert_eq!(img.dimensions(), (300, 300));
        // The plot's dot plus the legend's marker; the dot dominates the right half.
        let (cx, cy) = centroid(&right_half(&img), COLOURS[0]);
        assert!(cx > 0.5 * 150.0 && cy > 0.6 * 300.0, "dot centroid ({cx}, {cy}) of the right half");
        let guide = count(&img, |p| p.0[..3].iter().all(|&v| (140..=160).contains(&v)));
        assert!(guide > 150, "the y = x guide (grey 150, blended at its edges): {guide} pixels");
        let dark = count(&img, |p| p.0[..3].iter().all(|&v| v < 90));
        assert!(dark > 300, "axes, tick labels and titles: {dark} dark pixels");
    }

    /// A rising line: its colour is painted, and more of it in the upper right than the lower right.
    #[test]
    fn line_chart_draws_each_series_along_its_values() {
        let rising: Vec<(f64, f64)> = (0..=10).map(|i| (f64::from(i), f64::from(i))).collect();
        let flat: Vec<(f64, f64)> = (0..=10).map(|i| (f64::from(i), 0.5)).collect();
        let series = [Series { label: "rising", points: &rising }, Series { label: "flat", points: &flat }];
        let img = line_chart(&series, &TEXT, (400, 240)).unwrap();
        assert_eq!(img.dimensions(), (400, 240));
        let right = right_half(&img);
        let (_, rising_y) = centroid(&right, COLOURS[0]);
        let (_, flat_y) = centroid(&right, COLOURS[1]);
        assert!(rising_y < flat_y, "the rising line is above the flat one on the right: {rising_y} vs {flat_y}");
        assert!(count(&img, is(COLOURS[0])) > 200 && count(&img, is(COLOURS[1])) > 200);
    }

    #[test]
    fn the_grid_has_one_row_per_item_with_every_panel_drawn() {
        let input = RgbaImage::from_pixel(137, 137, Rgba([10, 20, 30, 255]));
        let cloud: Vec<Vec3> =
            (0..200).map(|i| [(i % 10) as f32 * 0.04 - 0.2, (i / 10) as f32 * 0.02 - 0.2, 0.0]).collect();
        let mesh = crate::geometry::primitives::cuboid([0.0; 3], [0.2, 0.2, 0.2]).unwrap();
        let view = crate::render::ViewParams {
            azimuth_deg: 30.0,
            elevation_deg: 20.0,
            inplane_deg: 0.0,
            distance: 1.6,
            fov_deg: crate::render::R2N2_FOV_DEG,
        };
        let row =
            GridRow { input: &input, view, panels: [Panel::Cloud(&cloud), Panel::Mesh(&mesh), Panel::Cloud(&cloud)] };
        let grid = visual_grid(std::slice::from_ref(&row), 100).unwrap();
        let band = crate::render::label::HEADER_BAND_PX;
        assert_eq!(grid.dimensions(), (400, 100 + band));
        assert_eq!(grid.get_pixel(50, band + 50), &Rgba([10, 20, 30, 255]));
        for k in 1..4 {
            let painted = (0..100)
                .flat_map(|y| (0..100).map(move |x| (x, y)))
                .filter(|&(x, y)| grid.get_pixel(100 * k + x, band + y).0[..3] != [255u8, 255, 255])
                .count();
            assert!(painted > 50, "panel {k}: {painted} pixels drawn");
        }
        // Each column's header is inked in the band above it.
        for k in 0..4 {
            let inked = (0..100)
                .flat_map(|x| (0..band).map(move |y| (x, y)))
                .filter(|&(x, y)| grid.get_pixel(100 * k + x, y).0[..3].iter().all(|&v| v < 128))
                .count();
            assert!(inked > 10, "header {k}: {inked} dark pixels");
        }
        // A caption changes its panel's bottom strip and only that.
        let mut captions = grid_captions("chair", 0.1, 0.012);
        captions[0].clear();
        captions[1].clear();
        let captions = [captions];
        let captioned = labelled_grid(&[row], &captions, 100).unwrap();
        let changed: Vec<(u32, u32)> = captioned
            .enumerate_pixels()
            .filter(|&(x, y, p)| p != grid.get_pixel(x, y))
            .map(|(x, y, _)| (x, y))
            .collect();
        assert!(changed.len() > 30, "{} pixels changed", changed.len());
        assert!(changed.iter().all(|&(x, y)| (200..300).contains(&x) && y >= band + 70), "{:?}", changed.first());
    }
}
