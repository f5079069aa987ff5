//! Chairs: a seat on four legs, a swivel star, a sled or a pedestal; a solid, slatted or
//! railed back; optional armrests and seat cushion. Sizes in metres before normalisation;
//! the sitter faces +X.

use std::f32::consts::TAU;

use super::SynthShape;
use super::assembly::Assembly;
use super::dice::Dice;
use super::parts::{beam, rod, rotate_y, rotate_z, rounded_box, symmetric_offsets};
use crate::Result;
use crate::geometry::TriMesh;
use crate::geometry::primitives::{cuboid, uv_sphere};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Base {
    FourLegs,
    Swivel,
    Sled,
    Pedestal,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Leg {
    Square,
    Round,
    Tapered,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Back {
    Solid,
    Slats,
    Rails,
}

const PALETTE: [[u8; 3]; 7] =
    [[122, 82, 50], [62, 62, 68], [170, 45, 40], [45, 75, 140], [205, 175, 125], [35, 35, 38], [90, 130, 85]];

pub fn build(d: &mut Dice) -> Result<SynthShape> {
    let w = d.range(0.42, 0.62); // seat width (z)
    let depth = d.range(0.40, 0.56); // seat depth (x)
    let h = d.range(0.40, 0.52); // seat top above the floor
    let t = d.range(0.02, 0.10); // seat thickness
    let base = d.pick(&[(Base::FourLegs, 0.55), (Base::Swivel, 0.2), (Base::Sled, 0.12), (Base::Pedestal, 0.13)]);
    let bottom = h - t;
    let mut a = Assembly::new();
    let mut desc = vec![format!("seat {w:.2} x {depth:.2} x {t:.2} at {h:.2}")];

    let seat_round = d.range(0.2, 0.9) * 0.5 * t;
    a.add(rounded_box([0.0, h - 0.5 * t, 0.0], [0.5 * depth, 0.5 * t, 0.5 * w], seat_round, 1)?);

    match base {
        Base::FourLegs => {
            let leg = d.pick(&[(Leg::Square, 0.4), (Leg::Round, 0.35), (Leg::Tapered, 0.25)]);
            let lt = d.range(0.025, 0.06); // leg thickness
            let inset = d.range(0.0, 0.04);
            let splay = if d.chance(0.4) { d.range(0.01, 0.06) } else { 0.0 };
            let (xt, zt) = (0.5 * depth - inset - 0.5 * lt, 0.5 * w - inset - 0.5 * lt);
            let top_y = bottom + 0.005;
            for sx in [1.0f32, -1.0] {
                let top = [sx * xt, top_y, zt];
                let foot = [sx * (xt + splay), 0.0, zt + splay];
                a.add_pair(leg_part(leg, foot, top, 0.5 * lt)?);
            }
            desc.push(format!("4 {leg:?} legs {lt:.3} splay {splay:.2}").to_lowercase());
            if d.chance(0.35) {
                // Side stretchers between the front and back legs, optionally an H bar.
                let ys = d.range(0.08, 0.2);
                let f = ys / top_y;
                let at = |sx: f32| [sx * (xt + splay * (1.0 - f)), ys, zt + splay * (1.0 - f)];
                let r = 0.3 * lt;
                a.add_pair(rod(at(-1.0), at(1.0), r, r, 8)?);
                if d.chance(0.5) {
                    let z = zt + splay * (1.0 - f);
                    a.add(rod([0.0, ys, -z], [0.0, ys, z], r, r, 8)?);
                }
                desc.push("stretchers".into());
            }
        }
        Base::Swivel => {
            let spokes = d.pick(&[(5usize, 0.8), (4, 0.2)]);
            let len = d.range(0.24, 0.33);
            let hub_y = d.range(0.06, 0.10);
            let col_r = d.range(0.02, 0.035);
            let caster = d.range(0.02, 0.03);
            a.add(rod([0.0, hub_y - 0.03, 0.0], [0.0, bottom + 0.005, 0.0], col_r, col_r, 12)?);
            if d.chance(0.5) {
                let cover = d.range(1.3, 1.8) * col_r;
                a.add(rod([0.0, hub_y - 0.03, 0.0], [0.0, hub_y + d.range(0.1, 0.2), 0.0], cover, cover, 12)?);
            }
            a.add(cuboid([0.0, bottom - 0.02, 0.0], [0.09, 0.02, 0.08])?);
            let spoke = beam([0.0, hub_y, 0.0], [len, 2.0 * caster, 0.0], 0.022, 0.014, [0.0, 1.0, 0.0])?;
            let wheel = uv_sphere([len, caster, 0.0], caster, 6, 8)?;
            for k in 0..spokes {
                let angle = TAU * k as f32 / spokes as f32;
                a.add(rotate_y(&spoke, angle, [0.0; 3]));
                a.add(rotate_y(&wheel, angle, [0.0; 3]));
            }
            desc.push(format!("swivel base, {spokes} spokes of {len:.2}"));
        }
        Base::Sled => {
            let r = d.range(0.01, 0.018);
            let z = 0.5 * w - d.range(0.0, 0.03);
            let x = 0.5 * depth + d.range(0.0, 0.05);
            a.add_pair(rod([-x, r, z], [x, r, z], r, r, 8)?);
            let lean = d.range(0.0, 0.08);
            a.add_pair(rod([x - 0.01, r, z], [x - 0.01 - lean, bottom + 0.005, z], r, r, 8)?);
            a.add_pair(rod([-x + 0.01, r, z], [-x + 0.01 + lean, bottom + 0.005, z], r, r, 8)?);
            desc.push("sled base".into());
        }
        Base::Pedestal => {
            let col_r = d.range(0.03, 0.06);
            let base_r = d.range(0.18, 0.27);
            let base_h = d.range(0.015, 0.05);
            a.add(rod([0.0, 0.01, 0.0], [0.0, bottom + 0.005, 0.0], col_r, col_r * d.range(0.6, 1.0), 16)?);
            a.add(rod([0.0, 0.0, 0.0], [0.0, base_h, 0.0], base_r, base_r * d.range(0.4, 1.0), 24)?);
            desc.push(format!("pedestal base r {base_r:.2}"));
        }
    }

    // The back, built upright and then tilted backwards about the seat's rear top edge.
    let style = d.pick(&[(Back::Solid, 0.45), (Back::Slats, 0.3), (Back::Rails, 0.25)]);
    let bh = d.range(0.3, 0.62);
    let bt = d.range(0.02, 0.06);
    let bw = w * d.range(0.8, 1.0);
    let tilt = d.range(0.0, 15.0);
    let xb = -0.5 * depth + 0.5 * bt;
    let mut back: Vec<TriMesh> = Vec::new();
    let mut back_pairs: Vec<TriMesh> = Vec::new();
    let gap = if style == Back::Solid && d.chance(0.35) { d.range(0.04, 0.14) } else { 0.0 };
    let pw = d.range(0.025, 0.045); // post width
    if style != Back::Solid || gap > 0.0 {
        back_pairs
            .push(cuboid([xb, h + 0.5 * bh - 0.5 * t, 0.5 * bw - 0.5 * pw], [0.5 * bt, 0.5 * (bh + t), 0.5 * pw])?);
    }
    match style {
        Back::Solid => {
            let ph = bh - gap;
            back.push(rounded_box(
                [xb, h + gap + 0.5 * ph, 0.0],
                [0.5 * bt, 0.5 * ph, 0.5 * bw],
                d.range(0.2, 0.9) * 0.5 * bt,
                2,
            )?);
            desc.push(format!("solid back {bh:.2}"));
        }
        Back::Slats | Back::Rails => {
            let rh = d.range(0.04, 0.12); // top rail height
            back.push(rounded_box([xb, h + bh - 0.5 * rh, 0.0], [0.5 * bt, 0.5 * rh, 0.5 * bw], 0.4 * bt, 1)?);
            if style == Back::Slats {
                let n = d.int(2, 6);
                let sw = d.range(0.015, 0.04);
                let span = bw - 2.0 * pw;
                let (offsets, centre) = symmetric_offsets(n, span / (n + 1) as f32);
                let slat = |z: f32| cuboid([xb, h + 0.5 * (bh - rh), z], [0.4 * bt, 0.5 * (bh - rh) + 0.005, 0.5 * sw]);
                for &z in &offsets {
                    back_pairs.push(slat(z)?);
                }
                if centre {
                    back.push(slat(0.0)?);
                }
                desc.push(format!("back of {n} slats {bh:.2}"));
            } else {
                let n = d.int(1, 4);
                let rail_h = d.range(0.02, 0.05);
                for i in 0..n {
                    let y = h + 0.1 * bh + (bh - rh - 0.1 * bh) * i as f32 / n as f32;
                    back.push(cuboid([xb, y, 0.0], [0.4 * bt, 0.5 * rail_h, 0.5 * bw - 0.5 * pw])?);
                }
                desc.push(format!("back of {n} rails {bh:.2}"));
            }
        }
    }
    let pivot = [-0.5 * depth, h, 0.0];
    for part in back {
        a.add(rotate_z(&part, tilt.to_radians(), pivot));
    }
    for part in back_pairs {
        a.add_pair(rotate_z(&part, tilt.to_radians(), pivot));
    }
    desc.push(format!("tilt {tilt:.0} deg"));

    let arm_chance = if base == Base::Swivel { 0.7 } else { 0.3 };
    if d.chance(arm_chance) {
        let ah = d.range(0.17, 0.26);
        let aw = d.range(0.03, 0.07);
        let at = d.range(0.02, 0.05);
        let len = depth * d.range(0.6, 0.95);
        let z = 0.5 * w - 0.5 * aw + d.range(0.0, 0.03);
        let x0 = -0.5 * depth;
        a.add_pair(rounded_box([x0 + 0.5 * len, h + ah, z], [0.5 * len, 0.5 * at, 0.5 * aw], 0.45 * at.min(aw), 1)?);
        if d.chance(0.3) {
            a.add_pair(cuboid([x0 + 0.5 * len, h + 0.5 * ah - 0.5 * t, z], [0.5 * len, 0.5 * (ah + t), 0.3 * aw])?);
            desc.push("panel arms".into());
        } else {
            let r = 0.35 * aw;
            let xf = x0 + len - 0.04;
            a.add_pair(rod([xf, h - 0.5 * t, z], [xf, h + ah, z], r, r, 8)?);
            desc.push("post arms".into());
        }
    }
    if d.chance(0.25) {
        let ct = d.range(0.04, 0.09);
        a.add(rounded_box([0.0, h + 0.5 * ct - 0.005, 0.0], [0.47 * depth, 0.5 * ct, 0.47 * w], 0.45 * ct, 2)?);
        desc.push("cushion".into());
    }
    let color = d.color(&PALETTE, 18.0);
    a.finish(color, format!("chair: {}", desc.join(", ")))
}

fn leg_part(leg: Leg, foot: [f32; 3], top: [f32; 3], half: f32) -> Result<TriMesh> {
    match leg {
        Leg::Square => beam(foot, top, 0.85 * half, half, [1.0, 0.0, 0.0]),
        Leg::Round => rod(foot, top, half, half, 10),
        Leg::Tapered => rod(foot, top, 0.55 * half, half, 10),
    }
}
