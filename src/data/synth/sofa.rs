//! Sofas: a base block on feet or a skirt, one to four seat cushions, a block or cushioned
//! back, and box, slim, rolled or sloped arms (or none). Metres; the sitter faces +X.

use std::ops::Range;

use super::SynthShape;
use super::assembly::Assembly;
use super::dice::Dice;
use super::params::{Chance, Palette, list_table, params, rows_of};
use super::parts::{loft, mapped, rod, rotate_z, rounded_box, rounded_rect_yz, symmetric_offsets};
use crate::Result;
use crate::geometry::TriMesh;
use crate::geometry::primitives::cuboid;

/// The arms' shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Arm {
    /// No arms.
    None,
    /// A box.
    Box,
    /// A slim panel.
    Slim,
    /// A box with a cylinder along its top.
    Rolled,
    /// Lower at the front than at the back.
    Sloped,
}

params! {
    /// A sofa's parameters, in the order of the parts built.
    pub struct SofaParams {
        /// The seat cushions.
        pub seats: SeatParams,
        /// The base.
        pub base: BaseParams,
        /// The back.
        pub back: BackParams,
        /// The arms.
        pub arms: ArmParams,
        /// Colours.
        pub palette: Palette,
    }
}

params! {
    /// The seats, one cushion each.
    pub struct SeatParams {
        /// Number of seats, by weight.
        pub count: [(usize, f32); 4],
        /// Width per seat (z), metres.
        pub width: Range<f32>,
        /// Depth of the sofa (x), metres.
        pub depth: Range<f32>,
        /// Seat cushion thickness, metres.
        pub cushion_thickness: Range<f32>,
    }
}

params! {
    /// The base: a rounded block on feet or a skirt to the floor.
    pub struct BaseParams {
        /// Probability of feet (else a skirt).
        pub feet_chance: Chance,
        /// Height of the feet, metres.
        pub feet_height: Range<f32>,
        /// Height of the block above the feet (or the floor), metres.
        pub height: Range<f32>,
        /// Edge rounding of the block, metres.
        pub rounding: Range<f32>,
        /// Foot radius at the top, metres.
        pub foot_radius: Range<f32>,
        /// Foot radius at the floor, as a fraction of its radius at the top.
        pub foot_taper: Range<f32>,
        /// Number of seats from which a middle pair of feet is added.
        pub middle_feet_from: usize,
    }
}

params! {
    /// The back: one block, or a thinner frame with one cushion per seat; tilted backwards.
    pub struct BackParams {
        /// Height above the seat, metres.
        pub height: Range<f32>,
        /// Depth (x), metres.
        pub thickness: Range<f32>,
        /// Backward tilt, degrees.
        pub tilt: Range<f32>,
        /// Probability of one block (else a frame with cushions).
        pub block_chance: Chance,
    }
}

params! {
    /// The arms.
    pub struct ArmParams {
        /// Shape, by weight.
        pub style: [(Arm, f32); 5],
        /// Width of box, rolled and sloped arms, metres.
        pub width: Range<f32>,
        /// Width of slim arms, metres.
        pub slim_width: Range<f32>,
        /// Height of box, rolled and sloped arms above the seat, metres.
        pub height: Range<f32>,
        /// Height of slim arms above the seat, metres.
        pub slim_height: Range<f32>,
        /// Highest an arm reaches, as a fraction of the back's height.
        pub max_height: f32,
        /// How far the arms reach beyond the base's front, metres.
        pub overhang: Range<f32>,
        /// Edge rounding, as a fraction of the arm width.
        pub rounding: Range<f32>,
        /// Height of a sloped arm's front, as a fraction of its height.
        pub sloped_front: Range<f32>,
    }
}

/// The sofas' table.
pub const SOFA: SofaParams = SofaParams {
    seats: SeatParams {
        count: [(1, 0.15), (2, 0.3), (3, 0.4), (4, 0.15)],
        width: 0.48..0.7,
        depth: 0.75..1.1,
        cushion_thickness: 0.06..0.2,
    },
    base: BaseParams {
        feet_chance: Chance(0.6),
        feet_height: 0.03..0.2,
        height: 0.15..0.32,
        rounding: 0.01..0.05,
        foot_radius: 0.02..0.035,
        foot_taper: 0.5..1.0,
        middle_feet_from: 3,
    },
    back: BackParams { height: 0.22..0.6, thickness: 0.12..0.3, tilt: 3.0..18.0, block_chance: Chance(0.5) },
    arms: ArmParams {
        style: [(Arm::None, 0.1), (Arm::Box, 0.35), (Arm::Rolled, 0.2), (Arm::Slim, 0.15), (Arm::Sloped, 0.2)],
        width: 0.12..0.26,
        slim_width: 0.05..0.1,
        height: 0.05..0.32,
        slim_height: 0.1..0.3,
        max_height: 0.8,
        overhang: 0.0..0.04,
        rounding: 0.02..0.4,
        sloped_front: 0.2..0.6,
    },
    palette: Palette {
        colors: &[
            [150, 60, 55],
            [70, 90, 130],
            [120, 120, 125],
            [190, 170, 140],
            [60, 95, 75],
            [95, 70, 55],
            [40, 40, 45],
        ],
        jitter: 15.0,
    },
};

/// The sofas' table as datasets/README.md shows it.
pub fn readme_table() -> String {
    list_table(&rows_of(&SOFA))
}

/// A sofa as drawn (metres): seats, their width, the arm's shape and width, the depth, the
/// feet's height, the base's top, the seat cushions' thickness and top, the back's height,
/// depth and tilt (degrees).
struct Sofa {
    n: usize,
    sw: f32,
    arm: Arm,
    aw: f32,
    depth: f32,
    legs_h: f32,
    yb: f32,
    ct: f32,
    ys: f32,
    bh: f32,
    bt: f32,
    tilt: f32,
}

impl Sofa {
    /// Width of the seats together.
    fn inner_width(&self) -> f32 {
        self.n as f32 * self.sw
    }

    fn half_width(&self) -> f32 {
        0.5 * self.inner_width() + self.aw
    }
}

/// Draws and builds one sofa.
pub fn build(d: &mut Dice) -> Result<SynthShape> {
    let p = &SOFA;
    let s = draw_sofa(d, p);
    let mut a = Assembly::new();
    let Sofa { n, sw, depth, ys, .. } = s;
    let mut desc = vec![format!("{n} seats of {sw:.2}, depth {depth:.2}, seat at {ys:.2}")];
    base(d, &p.base, &s, &mut a, &mut desc)?;

    // Seat cushions, overhanging the front a little.
    let (x0, x1) = (-0.5 * depth + 0.9 * s.bt, 0.5 * depth + 0.01);
    let (yb, ct) = (s.yb, s.ct);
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

    back(d, &p.back, &s, &mut a, &mut desc)?;
    if s.arm != Arm::None {
        arms(d, &p.arms, &s, &mut a, &mut desc)?;
    } else {
        desc.push("no arms".into());
    }
    let color = d.color(&p.palette);
    a.finish(color, format!("sofa: {}", desc.join(", ")))
}

fn draw_sofa(d: &mut Dice, p: &SofaParams) -> Sofa {
    let n = d.pick(&p.seats.count);
    let sw = d.draw(&p.seats.width);
    let arm = d.pick(&p.arms.style);
    let aw = match arm {
        Arm::None => 0.0,
        Arm::Slim => d.draw(&p.arms.slim_width),
        _ => d.draw(&p.arms.width),
    };
    let depth = d.draw(&p.seats.depth);
    let legs_h = if d.chance(p.base.feet_chance) { d.draw(&p.base.feet_height) } else { 0.0 };
    let yb = legs_h + d.draw(&p.base.height); // top of the base platform
    let ct = d.draw(&p.seats.cushion_thickness);
    let ys = yb + ct;
    let bh = d.draw(&p.back.height);
    let bt = d.draw(&p.back.thickness);
    let tilt = d.draw(&p.back.tilt);
    Sofa { n, sw, arm, aw, depth, legs_h, yb, ct, ys, bh, bt, tilt }
}

/// The base block and its feet.
fn base(d: &mut Dice, p: &BaseParams, s: &Sofa, a: &mut Assembly, desc: &mut Vec<String>) -> Result<()> {
    let Sofa { depth, legs_h, yb, .. } = *s;
    let half_w = s.half_width();
    let base_bottom = legs_h.max(0.0);
    a.add(rounded_box(
        [0.0, 0.5 * (base_bottom + yb), 0.0],
        [0.5 * depth, 0.5 * (yb - base_bottom), half_w],
        d.draw(&p.rounding),
        1,
    )?);
    if legs_h > 0.0 {
        let r = d.draw(&p.foot_radius);
        let taper = d.draw(&p.foot_taper);
        let (x, z) = (0.5 * depth - 0.07, half_w - 0.07);
        let leg = |x: f32, z: f32| rod([x, 0.0, z], [x, legs_h + 0.01, z], r * taper, r, 10);
        a.add_pair(leg(x, z)?);
        a.add_pair(leg(-x, z)?);
        if s.n >= p.middle_feet_from {
            a.add(leg(x, 0.0)?);
            a.add(leg(-x, 0.0)?);
        }
        desc.push(format!("feet {legs_h:.2}"));
    } else {
        desc.push("skirt".into());
    }
    Ok(())
}

/// The back: one block, or a thinner frame with one cushion per seat; tilted backwards.
fn back(d: &mut Dice, p: &BackParams, s: &Sofa, a: &mut Assembly, desc: &mut Vec<String>) -> Result<()> {
    let Sofa { n, sw, depth, yb, ys, bh, bt, tilt, .. } = *s;
    let pivot = [-0.5 * depth, ys, 0.0];
    let tilted = |m: TriMesh| rotate_z(&m, tilt.to_radians(), pivot);
    let back_half_w = if s.arm == Arm::None { s.half_width() } else { s.half_width() - 0.5 * s.aw };
    if d.chance(p.block_chance) {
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
        let (offsets, centre) = symmetric_offsets(n, sw);
        for &z in &offsets {
            a.add_pair(cushion(z)?);
        }
        if centre {
            a.add(cushion(0.0)?);
        }
        desc.push(format!("cushioned back {bh:.2}"));
    }
    desc.push(format!("tilt {tilt:.0} deg"));
    Ok(())
}

fn arms(d: &mut Dice, p: &ArmParams, s: &Sofa, a: &mut Assembly, desc: &mut Vec<String>) -> Result<()> {
    let Sofa { arm, aw, depth, ys, bh, .. } = *s;
    let base_bottom = s.legs_h.max(0.0);
    let ah = match arm {
        Arm::Slim => d.draw(&p.slim_height),
        _ => d.draw(&p.height),
    }
    .min(p.max_height * bh); // arms stay below the back
    let z = 0.5 * s.inner_width() + 0.5 * aw;
    let (xa0, xa1) = (-0.5 * depth, 0.5 * depth + d.draw(&p.overhang));
    let top = ys + ah;
    let r = d.draw(&p.rounding) * aw;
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
            let front_top = ys + ah * d.draw(&p.sloped_front);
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
    Ok(())
}
