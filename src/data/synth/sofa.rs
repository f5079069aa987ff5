//! Sofas: a base block on feet or a skirt, one to four seat cushions, a block or cushioned
//! back, and box, slim, rolled or sloped arms (or none). Metres; the sitter faces +X.

use super::SynthShape;
use super::assembly::Assembly;
use super::dice::Dice;
use super::parts::{loft, mapped, rod, rotate_z, rounded_box, rounded_rect_yz, symmetric_offsets};
use crate::Result;
use crate::geometry::TriMesh;
use crate::geometry::primitives::cuboid;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Arm {
    None,
    Box,
    Slim,
    Rolled,
    Sloped,
}

const PALETTE: [[u8; 3]; 7] =
    [[150, 60, 55], [70, 90, 130], [120, 120, 125], [190, 170, 140], [60, 95, 75], [95, 70, 55], [40, 40, 45]];

pub fn build(d: &mut Dice) -> Result<SynthShape> {
    let n = d.pick(&[(1usize, 0.15), (2, 0.3), (3, 0.4), (4, 0.15)]);
    let sw = d.range(0.48, 0.7); // width per seat
    let arm = d.pick(&[(Arm::None, 0.1), (Arm::Box, 0.35), (Arm::Rolled, 0.2), (Arm::Slim, 0.15), (Arm::Sloped, 0.2)]);
    let aw = match arm {
        Arm::None => 0.0,
        Arm::Slim => d.range(0.05, 0.1),
        _ => d.range(0.12, 0.26),
    };
    let wi = n as f32 * sw;
    let half_w = 0.5 * wi + aw;
    let depth = d.range(0.75, 1.1);
    let legs_h = if d.chance(0.6) { d.range(0.03, 0.2) } else { 0.0 };
    let yb = legs_h + d.range(0.15, 0.32); // top of the base platform
    let ct = d.range(0.06, 0.2); // seat cushion thickness
    let ys = yb + ct;
    let bh = d.range(0.22, 0.6); // back height above the seat
    let bt = d.range(0.12, 0.3);
    let tilt = d.range(3.0, 18.0);
    let mut a = Assembly::new();
    let mut desc = vec![format!("{n} seats of {sw:.2}, depth {depth:.2}, seat at {ys:.2}")];

    let base_bottom = legs_h.max(0.0);
    a.add(rounded_box(
        [0.0, 0.5 * (base_bottom + yb), 0.0],
        [0.5 * depth, 0.5 * (yb - base_bottom), half_w],
        d.range(0.01, 0.05),
        1,
    )?);
    if legs_h > 0.0 {
        let r = d.range(0.02, 0.035);
        let taper = d.range(0.5, 1.0);
        let (x, z) = (0.5 * depth - 0.07, half_w - 0.07);
        let leg = |x: f32, z: f32| rod([x, 0.0, z], [x, legs_h + 0.01, z], r * taper, r, 10);
        a.add_pair(leg(x, z)?);
        a.add_pair(leg(-x, z)?);
        if n >= 3 {
            a.add(leg(x, 0.0)?);
            a.add(leg(-x, 0.0)?);
        }
        desc.push(format!("feet {legs_h:.2}"));
    } else {
        desc.push("skirt".into());
    }

    // Seat cushions, overhanging the front a little.
    let (x0, x1) = (-0.5 * depth + 0.9 * bt, 0.5 * depth + 0.01);
    let cushion = |z: f32| {
        rounded_box([0.5 * (x0 + x1), yb + 0.5 * ct, z], [0.5 * (x1 - x0), 0.5 * ct, 0.5 * sw - 0.008], 0.35 * ct, 2)
    };
    let (offsets, centre) = symmetric_offsets(n, sw);
    for &z in &offsets {
        a.add_pair(cushion(z)?);
    }
    if centre {
        a.add(cushion(0.0)?);
    }

    // Back: one block, or a thinner frame with one cushion per seat; tilted backwards.
    let pivot = [-0.5 * depth, ys, 0.0];
    let tilted = |m: TriMesh| rotate_z(&m, tilt.to_radians(), pivot);
    let back_half_w = if arm == Arm::None { half_w } else { half_w - 0.5 * aw };
    if d.chance(0.5) {
        let top = ys + bh;
        a.add(tilted(rounded_box(
            [-0.5 * depth + 0.5 * bt, 0.5 * (yb - 0.05 + top), 0.0],
            [0.5 * bt, 0.5 * (top - yb + 0.05), back_half_w],
            0.3 * bt,
            2,
        )?));
        desc.push(format!("block back {bh:.2}"));
    } else {
        let frame_t = 0.45 * bt;
        let top = ys + 0.8 * bh;
        a.add(tilted(cuboid(
            [-0.5 * depth + 0.5 * frame_t, 0.5 * (yb - 0.05 + top), 0.0],
            [0.5 * frame_t, 0.5 * (top - yb + 0.05), back_half_w],
        )?));
        let cx = -0.5 * depth + frame_t + 0.3 * bt;
        let cushion = |z: f32| {
            Ok::<_, crate::Error>(tilted(rounded_box(
                [cx, ys + 0.5 * bh - 0.01, z],
                [0.3 * bt + 0.01, 0.5 * bh, 0.5 * sw - 0.01],
                0.25 * bt,
                2,
            )?))
        };
        for &z in &offsets {
            a.add_pair(cushion(z)?);
        }
        if centre {
            a.add(cushion(0.0)?);
        }
        desc.push(format!("cushioned back {bh:.2}"));
    }
    desc.push(format!("tilt {tilt:.0} deg"));

    if arm != Arm::None {
        let ah = match arm {
            Arm::Slim => d.range(0.1, 0.3),
            _ => d.range(0.05, 0.32),
        }
        .min(0.8 * bh); // arms stay below the back
        let z = 0.5 * wi + 0.5 * aw;
        let (xa0, xa1) = (-0.5 * depth, 0.5 * depth + d.range(0.0, 0.04));
        let top = ys + ah;
        let r = d.range(0.02, 0.4) * aw;
        match arm {
            Arm::Box | Arm::Slim => {
                a.add_pair(rounded_box(
                    [0.5 * (xa0 + xa1), 0.5 * (base_bottom + top), z],
                    [0.5 * (xa1 - xa0), 0.5 * (top - base_bottom), 0.5 * aw],
                    r,
                    2,
                )?);
            }
            Arm::Rolled => {
                let roll = 0.55 * aw;
                a.add_pair(rounded_box(
                    [0.5 * (xa0 + xa1), 0.5 * (base_bottom + top - roll), z],
                    [0.5 * (xa1 - xa0), 0.5 * (top - roll - base_bottom), 0.5 * aw],
                    0.1 * aw,
                    1,
                )?);
                let zr = z + 0.1 * aw;
                a.add_pair(rod([xa0, top - roll, zr], [xa1 + 0.02, top - roll, zr], roll, roll, 16)?);
            }
            Arm::Sloped => {
                let front_top = ys + ah * d.range(0.2, 0.6);
                let rings: Vec<Vec<[f32; 3]>> =
                    [(xa0, top), (0.5 * (xa0 + xa1), 0.5 * (top + front_top) + 0.02), (xa1, front_top)]
                        .iter()
                        .map(|&(x, y1)| rounded_rect_yz(x, base_bottom, y1, 0.5 * aw, r.max(0.01), 2))
                        .collect();
                a.add_pair(mapped(&loft(&rings)?, |p| [p[0], p[1], p[2] + z]));
            }
            Arm::None => {}
        }
        desc.push(format!("{arm:?} arms {aw:.2} x {ah:.2}").to_lowercase());
    } else {
        desc.push("no arms".into());
    }
    let color = d.color(&PALETTE, 15.0);
    a.finish(color, format!("sofa: {}", desc.join(", ")))
}
