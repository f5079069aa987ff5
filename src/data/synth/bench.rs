//! Benches: a slab or slatted seat long along z, on legs, end slabs, trestles or tube
//! frames, with or without a back and armrests. Metres; the sitter faces +X.

use super::SynthShape;
use super::assembly::Assembly;
use super::dice::Dice;
use super::parts::{beam, rod, rotate_z, rounded_box, symmetric_offsets};
use crate::Result;
use crate::geometry::TriMesh;
use crate::geometry::primitives::cuboid;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Support {
    Legs,
    Slabs,
    Trestles,
    Frames,
}

const PALETTE: [[u8; 3]; 6] =
    [[140, 95, 55], [100, 70, 45], [70, 75, 80], [165, 165, 160], [45, 85, 60], [185, 145, 95]];

pub fn build(d: &mut Dice) -> Result<SynthShape> {
    let len = d.range(1.0, 2.0); // along z
    let dp = d.range(0.3, 0.5); // seat depth (x)
    let h = d.range(0.4, 0.5);
    let t = d.range(0.03, 0.08);
    let bottom = h - t;
    let mut a = Assembly::new();
    let mut desc = vec![format!("seat {len:.2} x {dp:.2} at {h:.2}")];

    if d.chance(0.5) {
        a.add(rounded_box([0.0, h - 0.5 * t, 0.0], [0.5 * dp, 0.5 * t, 0.5 * len], d.range(0.1, 0.45) * t, 1)?);
        desc.push("slab seat".into());
    } else {
        let n = d.int(3, 6);
        let gap = d.range(0.01, 0.025);
        let pitch = dp / n as f32;
        for i in 0..n {
            let x = -0.5 * dp + (i as f32 + 0.5) * pitch;
            a.add(rounded_box(
                [x, h - 0.5 * t, 0.0],
                [0.5 * (pitch - gap), 0.5 * t, 0.5 * len],
                0.3 * t.min(pitch - gap),
                1,
            )?);
        }
        desc.push(format!("{n} slats"));
    }

    let support =
        d.pick(&[(Support::Legs, 0.4), (Support::Slabs, 0.25), (Support::Trestles, 0.15), (Support::Frames, 0.2)]);
    let end_z = 0.5 * len - d.range(0.03, 0.2);
    match support {
        Support::Legs => {
            let lt = d.range(0.03, 0.07);
            let square = d.chance(0.5);
            let x = 0.5 * dp - d.range(0.0, 0.05) - 0.5 * lt;
            let leg = |x: f32, z: f32| -> Result<TriMesh> {
                let (foot, top) = ([x, 0.0, z], [x, bottom + 0.005, z]);
                if square {
                    beam(foot, top, 0.5 * lt, 0.5 * lt, [1.0, 0.0, 0.0])
                } else {
                    rod(foot, top, 0.5 * lt, 0.5 * lt, 10)
                }
            };
            a.add_pair(leg(x, end_z)?);
            a.add_pair(leg(-x, end_z)?);
            let middle = len > 1.5 && d.chance(0.6);
            if middle {
                a.add(leg(x, 0.0)?);
                a.add(leg(-x, 0.0)?);
            }
            // Rails under the seat along each end.
            a.add_pair(cuboid([0.0, bottom - 0.03, end_z], [x, 0.03, 0.4 * lt])?);
            let n = if middle { 6 } else { 4 };
            desc.push(format!("{n} {} legs", if square { "square" } else { "round" }));
        }
        Support::Slabs => {
            let pt = d.range(0.03, 0.08);
            let w = dp * d.range(0.75, 1.0);
            a.add_pair(cuboid([0.0, 0.5 * bottom, end_z], [0.5 * w, 0.5 * bottom + 0.005, 0.5 * pt])?);
            if d.chance(0.5) {
                a.add_pair(cuboid([0.0, 0.02, end_z], [0.5 * w + 0.03, 0.02, 0.5 * pt + 0.02])?);
            }
            desc.push(format!("slab ends {pt:.2}"));
        }
        Support::Trestles => {
            let r = d.range(0.02, 0.035);
            let foot = 0.5 * dp * d.range(1.0, 1.25);
            let top = 0.5 * dp * d.range(0.2, 0.5);
            for sx in [1.0f32, -1.0] {
                a.add_pair(rod([sx * foot, 0.0, end_z], [sx * top, bottom + 0.005, end_z], r, r, 8)?);
            }
            a.add_pair(cuboid([0.0, bottom - 0.025, end_z], [0.5 * dp, 0.025, r])?);
            let ys = d.range(0.1, 0.2);
            a.add(rod([0.0, ys, -end_z], [0.0, ys, end_z], 0.8 * r, 0.8 * r, 8)?);
            desc.push("trestles".into());
        }
        Support::Frames => {
            let r = d.range(0.012, 0.022);
            let x = 0.5 * dp - d.range(0.01, 0.05);
            for sx in [1.0f32, -1.0] {
                a.add_pair(rod([sx * x, 0.0, end_z], [sx * x, bottom + 0.005, end_z], r, r, 8)?);
            }
            a.add_pair(rod([-x - r, r, end_z], [x + r, r, end_z], r, r, 8)?);
            a.add_pair(rod([-x - r, bottom - r, end_z], [x + r, bottom - r, end_z], r, r, 8)?);
            desc.push("tube frames".into());
        }
    }

    let has_back = d.chance(0.5);
    if has_back {
        let bh = d.range(0.25, 0.45);
        let tilt = d.range(0.0, 15.0);
        let pt = d.range(0.03, 0.06);
        let xb = -0.5 * dp + 0.5 * pt;
        let pivot = [-0.5 * dp, h, 0.0];
        let tilted = |m: TriMesh| rotate_z(&m, tilt.to_radians(), pivot);
        a.add_pair(tilted(cuboid(
            [xb, 0.5 * (bottom + h + bh), end_z],
            [0.5 * pt, 0.5 * (h + bh - bottom), 0.5 * pt],
        )?));
        if d.chance(0.5) {
            let n = d.int(2, 4);
            let bw = d.range(0.05, 0.1);
            let (offsets, centre) = symmetric_offsets(n, (bh - bw) / (n as f32 - 1.0).max(1.0));
            let yc = h + 0.5 * bh + 0.02;
            let board = |y: f32| {
                Ok::<_, crate::Error>(tilted(rounded_box(
                    [xb - 0.3 * pt, y, 0.0],
                    [0.4 * pt, 0.5 * bw, 0.5 * len - 0.01],
                    0.35 * pt,
                    1,
                )?))
            };
            for &o in &offsets {
                a.add(board(yc + o)?);
                a.add(board(yc - o)?);
            }
            if centre {
                a.add(board(yc)?);
            }
            desc.push(format!("back of {n} boards {bh:.2}"));
        } else {
            let ph = bh * d.range(0.5, 0.8);
            a.add(tilted(rounded_box(
                [xb - 0.3 * pt, h + bh - 0.5 * ph, 0.0],
                [0.4 * pt, 0.5 * ph, 0.5 * len - 0.01],
                0.35 * pt,
                1,
            )?));
            desc.push(format!("panel back {bh:.2}"));
        }
        desc.push(format!("tilt {tilt:.0} deg"));
    } else {
        desc.push("backless".into());
    }
    if d.chance(if has_back { 0.4 } else { 0.15 }) {
        let ah = d.range(0.18, 0.26);
        let aw = d.range(0.04, 0.08);
        let z = 0.5 * len - 0.5 * aw;
        a.add_pair(rounded_box([0.0, h + ah, z], [0.5 * dp, 0.02, 0.5 * aw], 0.015, 1)?);
        a.add_pair(cuboid([0.35 * dp, h + 0.5 * ah, z], [0.025, 0.5 * ah + 0.005, 0.4 * aw])?);
        desc.push("armrests".into());
    }
    let color = d.color(&PALETTE, 15.0);
    a.finish(color, format!("bench: {}", desc.join(", ")))
}
