//! The sample grid: colour, coverage and a depth buffer, resolved to an RGBA image.

use image::{Rgba, RgbaImage};

/// One sample per pixel of the (possibly supersampled) grid.
pub(crate) struct Target {
    /// Samples per row.
    pub width: usize,
    /// Rows of samples.
    pub height: usize,
    /// `1 / depth` of the nearest surface so far; 0 where nothing was drawn.
    inv_depth: Vec<f32>,
    color: Vec<[f32; 3]>,
}

impl Target {
    /// A cleared grid of `width` x `height` samples.
    pub fn new(width: u32, height: u32) -> Target {
        let n = width as usize * height as usize;
        Target { width: width as usize, height: height as usize, inv_depth: vec![0.0; n], color: vec![[0.0; 3]; n] }
    }

    /// Writes `color` at sample `(x, y)` if `inv_depth` is nearer than what is there.
    #[inline]
    pub fn test_and_set(&mut self, x: usize, y: usize, inv_depth: f32, color: [f32; 3]) {
        let i = y * self.width + x;
        if inv_depth > self.inv_depth[i] {
            self.inv_depth[i] = inv_depth;
            self.color[i] = color;
        }
    }

    /// Rasterizes a screen-space triangle (`[x, y, depth]` per corner, y down) with a flat
    /// colour. Sample `(i, j)` sits at `(i + 0.5, j + 0.5)`.
    ///
    /// Watertight: each edge function is evaluated with its endpoints in a canonical order,
    /// so the two triangles sharing an edge get exactly opposite values, and samples exactly
    /// on an edge go to the triangle for which it is a top or left edge.
    pub fn triangle(&mut self, p: [[f32; 3]; 3], color: [f32; 3]) {
        let [a, mut b, mut c] = p;
        let area = edge(a, b, c);
        if !(area.abs() > 1e-12) {
            return; // seen edge-on (or not finite): covers no sample centre reliably
        }
        if area < 0.0 {
            std::mem::swap(&mut b, &mut c);
        }
        let area = area.abs();
        let (w, h) = (self.width as f32, self.height as f32);
        let x0 = (a[0].min(b[0]).min(c[0]) - 0.5).ceil().max(0.0);
        let x1 = (a[0].max(b[0]).max(c[0]) - 0.5).floor().min(w - 1.0);
        let y0 = (a[1].min(b[1]).min(c[1]) - 0.5).ceil().max(0.0);
        let y1 = (a[1].max(b[1]).max(c[1]) - 0.5).floor().min(h - 1.0);
        if x0 > x1 || y0 > y1 {
            return;
        }
        // Edge i is opposite corner i.
        let edges = [(b, c), (c, a), (a, b)].map(|(s, e)| Edge::new(s, e));
        let inv_z = [1.0 / a[2], 1.0 / b[2], 1.0 / c[2]];
        for y in y0 as usize..=y1 as usize {
            let py = y as f32 + 0.5;
            let rows = edges.map(|e| e.row(py));
            for x in x0 as usize..=x1 as usize {
                let px = x as f32 + 0.5;
                let mut wts = [0f32; 3];
                let mut inside = true;
                for k in 0..3 {
                    let e = edges[k].at(rows[k], px);
                    if e < 0.0 || (e == 0.0 && !edges[k].top_left) {
                        inside = false;
                        break;
                    }
                    wts[k] = e;
                }
                if inside {
                    // 1/depth is affine in screen space, so this is perspective-correct.
                    let iz = (wts[0] * inv_z[0] + wts[1] * inv_z[1] + wts[2] * inv_z[2]) / area;
                    self.test_and_set(x, y, iz, color);
                }
            }
        }
    }

    /// Averages `factor x factor` blocks: alpha is the covered fraction, colour the mean of
    /// the covered samples (straight, not premultiplied, alpha).
    pub fn resolve(&self, factor: usize) -> RgbaImage {
        let (w, h) = (self.width / factor, self.height / factor);
        RgbaImage::from_fn(w as u32, h as u32, |x, y| {
            let (mut sum, mut n) = ([0f32; 3], 0usize);
            for sy in 0..factor {
                for sx in 0..factor {
                    let i = (y as usize * factor + sy) * self.width + x as usize * factor + sx;
                    if self.inv_depth[i] > 0.0 {
                        n += 1;
                        for k in 0..3 {
                            sum[k] += self.color[i][k];
                        }
                    }
                }
            }
            if n == 0 {
                return Rgba([0, 0, 0, 0]);
            }
            let to_u8 = |v: f32| (v / n as f32 * 255.0).round().clamp(0.0, 255.0) as u8;
            let alpha = (255.0 * n as f32 / (factor * factor) as f32).round() as u8;
            Rgba([to_u8(sum[0]), to_u8(sum[1]), to_u8(sum[2]), alpha])
        })
    }
}

/// Twice the signed area of `(a, b, q)`; positive when `q` is right of `a -> b` with y down.
#[inline]
fn edge(a: [f32; 3], b: [f32; 3], q: [f32; 3]) -> f32 {
    (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0])
}

/// For a triangle whose inside has positive edge functions (y down): a top edge is
/// horizontal going right, a left edge goes up.
fn is_top_left(a: [f32; 3], b: [f32; 3]) -> bool {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    (dy == 0.0 && dx > 0.0) || dy < 0.0
}

/// An edge function `(b - a) x (q - a)` set up once per triangle, with its endpoints in a
/// canonical (lexicographic) order and the sign restored afterwards: every triangle sharing
/// the edge runs exactly the same float operations, so their values are exact negatives.
#[derive(Clone, Copy)]
struct Edge {
    origin: [f32; 2],
    dx: f32,
    dy: f32,
    sign: f32,
    top_left: bool,
}

impl Edge {
    fn new(a: [f32; 3], b: [f32; 3]) -> Edge {
        let (s, e, sign) = if (a[0], a[1]) < (b[0], b[1]) { (a, b, 1.0) } else { (b, a, -1.0) };
        Edge { origin: [s[0], s[1]], dx: e[0] - s[0], dy: e[1] - s[1], sign, top_left: is_top_left(a, b) }
    }

    /// The part of the edge function that depends on the row only.
    #[inline]
    fn row(&self, py: f32) -> f32 {
        self.dx * (py - self.origin[1])
    }

    #[inline]
    fn at(&self, row: f32, px: f32) -> f32 {
        self.sign * (row - self.dy * (px - self.origin[0]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn coverage(t: &Target) -> Vec<usize> {
        t.inv_depth.iter().map(|&d| usize::from(d > 0.0)).collect()
    }

    #[test]
    fn shared_edges_cover_each_sample_exactly_once() {
        // A fan of triangles around an off-grid centre, plus an axis-aligned square split on
        // its diagonal whose edges run exactly through sample centres: every sample inside
        // the union must be drawn exactly once (counted with an additive pass per triangle).
        let c = [10.37, 9.81, 1.0];
        let mut ring = Vec::new();
        for k in 0..13 {
            let t = k as f32 / 13.0 * std::f32::consts::TAU;
            ring.push([c[0] + 7.3 * t.cos(), c[1] + 6.9 * t.sin(), 1.0]);
        }
        let mut tris: Vec<[[f32; 3]; 3]> = (0..13).map(|k| [c, ring[k], ring[(k + 1) % 13]]).collect();
        let sq = |x: f32, y: f32| [x, y, 1.0];
        tris.push([sq(20.5, 2.5), sq(26.5, 2.5), sq(26.5, 8.5)]);
        tris.push([sq(20.5, 2.5), sq(26.5, 8.5), sq(20.5, 8.5)]);
        let mut counts = vec![0usize; 32 * 24];
        for t in &tris {
            let mut single = Target::new(32, 24);
            single.triangle(*t, [1.0; 3]);
            for (n, c) in counts.iter_mut().zip(coverage(&single)) {
                *n += c;
            }
        }
        assert!(counts.iter().all(|&n| n <= 1), "a sample was drawn twice");
        // Inside the polygon (with margin from its boundary) everything is drawn once.
        for y in 0..24 {
            for x in 0..32 {
                let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
                let r = ((px - c[0]) / 6.0).powi(2) + ((py - c[1]) / 5.6).powi(2);
                if r < 1.0 {
                    assert_eq!(counts[y * 32 + x], 1, "hole at ({x}, {y})");
                }
            }
        }
        // The square's samples: x 20.5..26.5 with the top-left rule includes columns 20..=25
        // and rows 2..=7 (left and top edges in, right and bottom out): 36 samples.
        let square: usize = (0..24).flat_map(|y| (20..32).map(move |x| (x, y))).map(|(x, y)| counts[y * 32 + x]).sum();
        assert_eq!(square, 36);
    }

    #[test]
    fn nearer_surface_wins_with_perspective_correct_depth() {
        let mut t = Target::new(8, 8);
        let far = [[0.0, 0.0, 4.0], [8.0, 0.0, 4.0], [0.0, 8.0, 4.0]];
        let near = [[0.0, 0.0, 2.0], [8.0, 0.0, 2.0], [0.0, 8.0, 2.0]];
        t.triangle(near, [1.0, 0.0, 0.0]);
        t.triangle(far, [0.0, 1.0, 0.0]);
        assert_eq!(t.color[0], [1.0, 0.0, 0.0]);
        assert!((t.inv_depth[0] - 0.5).abs() < 1e-6);
        // Depth 1 at one corner and 3 at the two others: 1/z is affine, so at the sample
        // with barycentrics (l0, l1, l2) the depth is 1 / (l0 / 1 + (l1 + l2) / 3).
        let mut t = Target::new(8, 8);
        t.triangle([[0.0, 0.0, 1.0], [8.0, 0.0, 3.0], [0.0, 8.0, 3.0]], [1.0; 3]);
        let l0 = 1.0 - (0.5 + 0.5) / 8.0;
        let expected = l0 / 1.0 + (1.0 - l0) / 3.0;
        assert!((t.inv_depth[0] - expected).abs() < 1e-5, "{} vs {expected}", t.inv_depth[0]);
        let img = t.resolve(2);
        assert_eq!(img.get_pixel(0, 0)[3], 255);
        assert_eq!(img.get_pixel(3, 3)[3], 0);
    }
}
