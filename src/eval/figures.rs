//! The evaluation's figures as PNGs, drawn with the image crate (axes without text: the report
//! that embeds a figure says what its axes are and their ranges).

use image::{Rgba, RgbaImage};

const WHITE: Rgba<u8> = Rgba([255, 255, 255, 255]);
const AXIS: Rgba<u8> = Rgba([60, 60, 60, 255]);
const GUIDE: Rgba<u8> = Rgba([170, 170, 170, 255]);
/// Series colours, in order.
pub const COLOURS: [[u8; 3]; 4] = [[200, 80, 50], [60, 110, 200], [60, 160, 80], [150, 80, 170]];
const MARGIN: u32 = 30;

/// A plot area mapping data ranges to pixels.
struct Frame {
    image: RgbaImage,
    x: (f64, f64),
    y: (f64, f64),
}

impl Frame {
    fn new(size: (u32, u32), x: (f64, f64), y: (f64, f64)) -> Self {
        let mut image = RgbaImage::from_pixel(size.0, size.1, WHITE);
        let (w, h) = size;
        for px in MARGIN..w - MARGIN / 2 {
            image.put_pixel(px, h - MARGIN, AXIS);
        }
        for py in MARGIN / 2..=h - MARGIN {
            image.put_pixel(MARGIN, py, AXIS);
        }
        // Ticks at tenths of each axis.
        for t in 0..=10 {
            let px = MARGIN + (w - MARGIN - MARGIN / 2) * t / 10;
            let py = h - MARGIN - (h - MARGIN - MARGIN / 2) * t / 10;
            for d in 0..4 {
                image.put_pixel(px, h - MARGIN + d, AXIS);
                image.put_pixel(MARGIN - d, py, AXIS);
            }
        }
        Frame { image, x, y }
    }

    fn to_px(&self, x: f64, y: f64) -> (f64, f64) {
        let (w, h) = self.image.dimensions();
        let fx = (x - self.x.0) / (self.x.1 - self.x.0).max(f64::MIN_POSITIVE);
        let fy = (y - self.y.0) / (self.y.1 - self.y.0).max(f64::MIN_POSITIVE);
        (
            MARGIN as f64 + fx * f64::from(w - MARGIN - MARGIN / 2),
            f64::from(h - MARGIN) - fy * f64::from(h - MARGIN - MARGIN / 2),
        )
    }

    fn dot(&mut self, x: f64, y: f64, colour: [u8; 3]) {
        let (px, py) = self.to_px(x, y);
        for dy in -1..=1 {
            for dx in -1..=1 {
                let (qx, qy) = (px.round() as i64 + dx, py.round() as i64 + dy);
                if qx >= 0 && qy >= 0 && (qx as u32) < self.image.width() && (qy as u32) < self.image.height() {
                    self.image.put_pixel(qx as u32, qy as u32, Rgba([colour[0], colour[1], colour[2], 255]));
                }
            }
        }
    }

    fn line(&mut self, a: (f64, f64), b: (f64, f64), colour: Rgba<u8>) {
        let (p, q) = (self.to_px(a.0, a.1), self.to_px(b.0, b.1));
        let n = ((q.0 - p.0).abs().max((q.1 - p.1).abs()).ceil() as usize).max(1);
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let (x, y) = (p.0 + t * (q.0 - p.0), p.1 + t * (q.1 - p.1));
            if x >= 0.0 && y >= 0.0 && (x as u32) < self.image.width() && (y as u32) < self.image.height() {
                self.image.put_pixel(x as u32, y as u32, colour);
            }
        }
    }
}

/// The range `[0, max]` of the values, a little wider so nothing sits on the border.
fn upper(values: impl Iterator<Item = f64>) -> f64 {
    let m = values.filter(|v| v.is_finite()).fold(0.0f64, f64::max);
    if m > 0.0 { m * 1.05 } else { 1.0 }
}

/// A scatter of `(x, y)` series with the line `y = x`, both axes from 0 to the largest value
/// (returned, for the caption).
pub fn scatter_with_diagonal(series: &[&[(f64, f64)]], size: u32) -> (RgbaImage, f64) {
    let top = upper(series.iter().flat_map(|s| s.iter().flat_map(|&(x, y)| [x, y])));
    let mut f = Frame::new((size, size), (0.0, top), (0.0, top));
    f.line((0.0, 0.0), (top, top), GUIDE);
    for (k, s) in series.iter().enumerate() {
        for &(x, y) in s.iter() {
            f.dot(x, y, COLOURS[k % COLOURS.len()]);
        }
    }
    (f.image, top)
}

/// Lines through each series' `(x, y)` points (x ascending), axes from 0 to the largest x and
/// y (returned, for the caption).
pub fn line_chart(series: &[&[(f64, f64)]], size: (u32, u32)) -> (RgbaImage, (f64, f64)) {
    let xmax = upper(series.iter().flat_map(|s| s.iter().map(|p| p.0)));
    let ymax = upper(series.iter().flat_map(|s| s.iter().map(|p| p.1)));
    let mut f = Frame::new(size, (0.0, xmax), (0.0, ymax));
    for (k, s) in series.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        for w in s.windows(2) {
            f.line(w[0], w[1], Rgba([c[0], c[1], c[2], 255]));
        }
        for &(x, y) in s.iter() {
            f.dot(x, y, c);
        }
    }
    (f.image, (xmax, ymax))
}

/// One row of the visual grid: the input image and three clouds seen from the input's camera.
pub struct GridRow<'a> {
    pub input: &'a RgbaImage,
    pub view: crate::render::ViewParams,
    /// Template, output, ground truth.
    pub clouds: [&'a [crate::geometry::Vec3]; 3],
}

/// The visual grid: per row, the input image, the retrieved template, the output and the ground
/// truth, each `cell` pixels square, the clouds rendered from the input's view.
///
/// # Errors
/// A view the camera cannot be built from.
pub fn visual_grid(rows: &[GridRow], cell: u32) -> crate::Result<RgbaImage> {
    let mut sheet = RgbaImage::from_pixel(4 * cell, cell * rows.len().max(1) as u32, WHITE);
    for (r, row) in rows.iter().enumerate() {
        let y = i64::from(cell) * r as i64;
        let input = image::imageops::resize(row.input, cell, cell, image::imageops::FilterType::Triangle);
        image::imageops::overlay(&mut sheet, &input, 0, y);
        let camera = crate::render::Camera::from_view(&row.view, cell, cell)?;
        let colours = [[120, 120, 200], [200, 90, 60], [90, 160, 90]];
        for (k, (cloud, colour)) in row.clouds.iter().zip(colours).enumerate() {
            let img = crate::render::render_points(cloud, &camera, colour, 1.5);
            image::imageops::overlay(&mut sheet, &img, i64::from(cell) * (k as i64 + 1), y);
        }
    }
    Ok(sheet)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The diagonal runs corner to corner; a point lands where its value says.
    #[test]
    fn scatter_puts_points_and_the_diagonal_where_the_values_say() {
        let (img, top) = scatter_with_diagonal(&[&[(1.0, 1.0), (2.0, 0.5)]], 200);
        assert!((top - 2.1).abs() < 1e-9);
        // (2, 0.5): x at 2/2.1 of the plot width, y at 0.5/2.1 of its height from the bottom.
        let (px, py): (f64, f64) = (30.0 + 2.0 / 2.1 * 155.0, 170.0 - 0.5 / 2.1 * 155.0);
        assert_eq!(img.get_pixel(px.round() as u32, py.round() as u32), &Rgba([200, 80, 50, 255]));
        // The diagonal's middle is grey (the guide), the background white.
        assert_eq!(img.get_pixel(30 + 155 / 4, 170 - 155 / 4), &GUIDE);
        assert_eq!(img.get_pixel(190, 20), &WHITE);
        let painted = img.pixels().filter(|p| **p != WHITE).count();
        assert!(painted > 400, "axes, ticks, guide and dots: {painted} pixels");
    }

    #[test]
    fn the_grid_has_one_row_per_item_with_every_panel_drawn() {
        let input = RgbaImage::from_pixel(137, 137, Rgba([10, 20, 30, 255]));
        let cloud: Vec<crate::geometry::Vec3> =
            (0..200).map(|i| [(i % 10) as f32 * 0.04 - 0.2, (i / 10) as f32 * 0.02 - 0.2, 0.0]).collect();
        let view = crate::render::ViewParams {
            azimuth_deg: 30.0,
            elevation_deg: 20.0,
            inplane_deg: 0.0,
            distance: 1.6,
            fov_deg: crate::render::R2N2_FOV_DEG,
        };
        let row = GridRow { input: &input, view, clouds: [&cloud, &cloud, &cloud] };
        let grid = visual_grid(&[row], 100).unwrap();
        assert_eq!(grid.dimensions(), (400, 100));
        assert_eq!(grid.get_pixel(50, 50), &Rgba([10, 20, 30, 255]));
        for k in 1..4 {
            let painted = (0..100)
                .flat_map(|y| (0..100).map(move |x| (x, y)))
                .filter(|&(x, y)| grid.get_pixel(100 * k + x, y).0[..3] != [255u8, 255, 255])
                .count();
            assert!(painted > 50, "panel {k}: {painted} pixels drawn");
        }
    }

    #[test]
    fn line_chart_connects_consecutive_points() {
        let (img, (xm, ym)) = line_chart(&[&[(0.0, 0.0), (10.0, 4.0)]], (220, 120));
        assert!((xm - 10.5).abs() < 1e-9 && (ym - 4.2).abs() < 1e-9);
        let colour = Rgba([200, 80, 50, 255]);
        // Halfway along the segment.
        let (px, py): (f64, f64) = (30.0 + 5.0 / 10.5 * 175.0, 90.0 - 2.0 / 4.2 * 75.0);
        let near = (-1i64..=1)
            .flat_map(|d| (-1i64..=1).map(move |e| (d, e)))
            .any(|(d, e)| img.get_pixel((px as i64 + d) as u32, (py as i64 + e) as u32) == &colour);
        assert!(near, "no line near ({px}, {py})");
    }
}
