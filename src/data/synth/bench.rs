//! Benches: a slab or slatted seat long along z, on legs, end slabs, trestles or tube
//! frames, with or without a back and armrests. Metres; the sitter faces +X.

use std::ops::{Range, RangeInclusive};

use super::SynthShape;
use super::assembly::Assembly;
use super::dice::Dice;
use super::params::{Chance, Palette, list_table, params, rows_of};
use super::parts::{beam, rod, rotate_z, rounded_box, symmetric_offsets};
use crate::Result;
use crate::geometry::TriMesh;
use crate::geometry::primitives::cuboid;

/// What holds the seat up, at both ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Support {
    /// Legs at both ends (and sometimes in the middle).
    Legs,
    /// End slabs.
    Slabs,
    /// Trestles.
    Trestles,
    /// Tube frames.
    Frames,
}

params! {
    /// A bench's parameters, in the order of the parts built.
    pub struct BenchParams {
        /// The seat.
        pub seat: SeatParams,
        /// Legs.
        pub legs: LegParams,
        /// End slabs.
        pub slabs: SlabParams,
        /// Trestles.
        pub trestles: TrestleParams,
        /// Tube frames.
        pub frames: FrameParams,
        /// The back.
        pub back: BackParams,
        /// Armrests.
        pub arms: ArmParams,
        /// Colours.
        pub palette: Palette,
    }
}

params! {
    /// The seat and where its supports stand.
    pub struct SeatParams {
        /// Seat length (z), metres.
        pub length: Range<f32>,
        /// Seat depth (x), metres.
        pub depth: Range<f32>,
        /// Height of the seat's top above the floor, metres.
        pub height: Range<f32>,
        /// Seat thickness, metres.
        pub thickness: Range<f32>,
        /// Probability of one slab (else slats along the length).
        pub slab_chance: Chance,
        /// Edge rounding of a slab, as a fraction of the thickness.
        pub slab_rounding: Range<f32>,
        /// Number of slats.
        pub slats: RangeInclusive<usize>,
        /// Gap between slats, metres.
        pub slat_gap: Range<f32>,
        /// The supports, by weight.
        pub support: [(Support, f32); 4],
        /// Inset of the supports from the seat's ends, metres.
        pub end_inset: Range<f32>,
    }
}

params! {
    /// Legs, with a rail under the seat at each end.
    pub struct LegParams {
        /// Leg thickness, metres.
        pub thickness: Range<f32>,
        /// Probability of square legs (else round).
        pub square_chance: Chance,
        /// Inset of the legs from the seat's front and back, metres.
        pub inset: Range<f32>,
        /// Seat length from which a middle pair of legs may be added, metres.
        pub middle_min_length: f32,
        /// Probability of a middle pair of legs on a bench that long.
        pub middle_chance: Chance,
    }
}

params! {
    /// Slab ends.
    pub struct SlabParams {
        /// Slab thickness, metres.
        pub thickness: Range<f32>,
        /// Slab width, as a fraction of the seat depth.
        pub width: Range<f32>,
        /// Probability of a foot under each slab.
        pub foot_chance: Chance,
    }
}

params! {
    /// Trestles: A-shaped leg pairs and a long low stretcher.
    pub struct TrestleParams {
        /// Tube radius, metres.
        pub radius: Range<f32>,
        /// Spread of the feet, as a fraction of half the seat depth.
        pub foot: Range<f32>,
        /// Spread of the legs' tops, as a fraction of half the seat depth.
        pub top: Range<f32>,
        /// Height of the stretcher, metres.
        pub stretcher_height: Range<f32>,
    }
}

params! {
    /// Rectangular tube frames.
    pub struct FrameParams {
        /// Tube radius, metres.
        pub radius: Range<f32>,
        /// Inset of the uprights from the seat's front and back, metres.
        pub inset: Range<f32>,
    }
}

params! {
    /// The back: two posts holding boards or a panel, tilted backwards about the seat's rear
    /// top edge.
    pub struct BackParams {
        /// Probability of a back.
        pub chance: Chance,
        /// Height above the seat, metres.
        pub height: Range<f32>,
        /// Backward tilt, degrees.
        pub tilt: Range<f32>,
        /// Post thickness, metres.
        pub post_thickness: Range<f32>,
        /// Probability of boards (else one panel).
        pub boards_chance: Chance,
        /// Number of boards.
        pub boards: RangeInclusive<usize>,
        /// Board height, metres.
        pub board_height: Range<f32>,
        /// Panel height, as a fraction of the back's height.
        pub panel_height: Range<f32>,
    }
}

params! {
    /// Armrests at both ends.
    pub struct ArmParams {
        /// Probability of armrests on a bench with a back.
        pub chance: Chance,
        /// Probability of armrests on a backless bench.
        pub backless_chance: Chance,
        /// Height of the armrest above the seat, metres.
        pub height: Range<f32>,
        /// Armrest width, metres.
        pub width: Range<f32>,
    }
}

/// The benches' table.
pub const BENCH: BenchParams = BenchParams {
    seat: SeatParams {
        length: 1.0..2.0,
        depth: 0.3..0.5,
        height: 0.4..0.5,
        thickness: 0.03..0.08,
        slab_chance: Chance(0.5),
        slab_rounding: 0.1..0.45,
        slats: 3..=6,
        slat_gap: 0.01..0.025,
        support: [(Support::Legs, 0.4), (Support::Slabs, 0.25), (Support::Trestles, 0.15), (Support::Frames, 0.2)],
        end_inset: 0.03..0.2,
    },
    legs: LegParams {
        thickness: 0.03..0.07,
        square_chance: Chance(0.5),
        inset: 0.0..0.05,
        middle_min_length: 1.5,
        middle_chance: Chance(0.6),
    },
    slabs: SlabParams { thickness: 0.03..0.08, width: 0.75..1.0, foot_chance: Chance(0.5) },
    trestles: TrestleParams { radius: 0.02..0.035, foot: 1.0..1.25, top: 0.2..0.5, stretcher_height: 0.1..0.2 },
    frames: FrameParams { radius: 0.012..0.022, inset: 0.01..0.05 },
    back: BackParams {
        chance: Chance(0.5),
        height: 0.25..0.45,
        tilt: 0.0..15.0,
        post_thickness: 0.03..0.06,
        boards_chance: Chance(0.5),
        boards: 2..=4,
        board_height: 0.05..0.1,
        panel_height: 0.5..0.8,
    },
    arms: ArmParams { chance: Chance(0.4), backless_chance: Chance(0.15), height: 0.18..0.26, width: 0.04..0.08 },
    palette: Palette {
        colors: &[[140, 95, 55], [100, 70, 45], [70, 75, 80], [165, 165, 160], [45, 85, 60], [185, 145, 95]],
        jitter: 15.0,
    },
};

/// The benches' table as datasets/README.md shows it.
pub fn readme_table() -> String {
    list_table(&rows_of(&BENCH))
}

/// The seat as drawn (metres): length, depth, top height, thickness, and the supports' z.
struct Seat {
    len: f32,
    dp: f32,
    h: f32,
    t: f32,
    end_z: f32,
}

impl Seat {
    fn bottom(&self) -> f32 {
        self.h - self.t
    }
}

/// Draws and builds one bench.
pub fn build(d: &mut Dice) -> Result<SynthShape> {
    let p = &BENCH;
    let len = d.draw(&p.seat.length);
    let dp = d.draw(&p.seat.depth);
    let h = d.draw(&p.seat.height);
    let t = d.draw(&p.seat.thickness);
    let mut a = Assembly::new();
    let mut desc = vec![format!("seat {len:.2} x {dp:.2} at {h:.2}")];
    seat(d, &p.seat, [len, dp, h, t], &mut a, &mut desc)?;

    let support = d.pick(&p.seat.support);
    let end_z = 0.5 * len - d.draw(&p.seat.end_inset);
    let s = Seat { len, dp, h, t, end_z };
    match support {
        Support::Legs => legs(d, &p.legs, &s, &mut a, &mut desc)?,
        Support::Slabs => slabs(d, &p.slabs, &s, &mut a, &mut desc)?,
        Support::Trestles => trestles(d, &p.trestles, &s, &mut a, &mut desc)?,
        Support::Frames => frames(d, &p.frames, &s, &mut a, &mut desc)?,
    }

    let has_back = d.chance(p.back.chance);
    if has_back {
        back(d, &p.back, &s, &mut a, &mut desc)?;
    } else {
        desc.push("backless".into());
    }
    if d.chance(if has_back { p.arms.chance } else { p.arms.backless_chance }) {
        let ah = d.draw(&p.arms.height);
        let aw = d.draw(&p.arms.width);
        let z = 0.5 * len - 0.5 * aw;
        a.add_pair(rounded_box([0.0, h + ah, z], [0.5 * dp, 0.02, 0.5 * aw], 0.015, 1)?);
        a.add_pair(cuboid([0.35 * dp, h + 0.5 * ah, z], [0.025, 0.5 * ah + 0.005, 0.4 * aw])?);
        desc.push("armrests".into());
    }
    let color = d.color(&p.palette);
    a.finish(color, format!("bench: {}", desc.join(", ")))
}

/// One slab or slats along the length; `[len, dp, h, t]` as drawn.
fn seat(
    d: &mut Dice,
    p: &SeatParams,
    [len, dp, h, t]: [f32; 4],
    a: &mut Assembly,
    desc: &mut Vec<String>,
) -> Result<()> {
    if d.chance(p.slab_chance) {
        a.add(rounded_box([0.0, h - 0.5 * t, 0.0], [0.5 * dp, 0.5 * t, 0.5 * len], d.draw(&p.slab_rounding) * t, 1)?);
        desc.push("slab seat".into());
    } else {
        let n = d.count(&p.slats);
        let gap = d.draw(&p.slat_gap);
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
    Ok(())
}

fn legs(d: &mut Dice, p: &LegParams, s: &Seat, a: &mut Assembly, desc: &mut Vec<String>) -> Result<()> {
    let (bottom, end_z) = (s.bottom(), s.end_z);
    let lt = d.draw(&p.thickness);
    let square = d.chance(p.square_chance);
    let x = 0.5 * s.dp - d.draw(&p.inset) - 0.5 * lt;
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
    let middle = s.len > p.middle_min_length && d.chance(p.middle_chance);
    if middle {
        a.add(leg(x, 0.0)?);
        a.add(leg(-x, 0.0)?);
    }
    // Rails under the seat along each end.
    a.add_pair(cuboid([0.0, bottom - 0.03, end_z], [x, 0.03, 0.4 * lt])?);
    let n = if middle { 6 } else { 4 };
    desc.push(format!("{n} {} legs", if square { "square" } else { "round" }));
    Ok(())
}

fn slabs(d: &mut Dice, p: &SlabParams, s: &Seat, a: &mut Assembly, desc: &mut Vec<String>) -> Result<()> {
    let (bottom, end_z) = (s.bottom(), s.end_z);
    let pt = d.draw(&p.thickness);
    let w = s.dp * d.draw(&p.width);
    a.add_pair(cuboid([0.0, 0.5 * bottom, end_z], [0.5 * w, 0.5 * bottom + 0.005, 0.5 * pt])?);
    if d.chance(p.foot_chance) {
        a.add_pair(cuboid([0.0, 0.02, end_z], [0.5 * w + 0.03, 0.02, 0.5 * pt + 0.02])?);
    }
    desc.push(format!("slab ends {pt:.2}"));
    Ok(())
}

fn trestles(d: &mut Dice, p: &TrestleParams, s: &Seat, a: &mut Assembly, desc: &mut Vec<String>) -> Result<()> {
    let (bottom, end_z, dp) = (s.bottom(), s.end_z, s.dp);
    let r = d.draw(&p.radius);
    let foot = 0.5 * dp * d.draw(&p.foot);
    let top = 0.5 * dp * d.draw(&p.top);
    for sx in [1.0f32, -1.0] {
        a.add_pair(rod([sx * foot, 0.0, end_z], [sx * top, bottom + 0.005, end_z], r, r, 8)?);
    }
    a.add_pair(cuboid([0.0, bottom - 0.025, end_z], [0.5 * dp, 0.025, r])?);
    let ys = d.draw(&p.stretcher_height);
    a.add(rod([0.0, ys, -end_z], [0.0, ys, end_z], 0.8 * r, 0.8 * r, 8)?);
    desc.push("trestles".into());
    Ok(())
}

fn frames(d: &mut Dice, p: &FrameParams, s: &Seat, a: &mut Assembly, desc: &mut Vec<String>) -> Result<()> {
    let (bottom, end_z) = (s.bottom(), s.end_z);
    let r = d.draw(&p.radius);
    let x = 0.5 * s.dp - d.draw(&p.inset);
    for sx in [1.0f32, -1.0] {
        a.add_pair(rod([sx * x, 0.0, end_z], [sx * x, bottom + 0.005, end_z], r, r, 8)?);
    }
    a.add_pair(rod([-x - r, r, end_z], [x + r, r, end_z], r, r, 8)?);
    a.add_pair(rod([-x - r, bottom - r, end_z], [x + r, bottom - r, end_z], r, r, 8)?);
    desc.push("tube frames".into());
    Ok(())
}

fn back(d: &mut Dice, p: &BackParams, s: &Seat, a: &mut Assembly, desc: &mut Vec<String>) -> Result<()> {
    let Seat { len, dp, h, end_z, .. } = *s;
    let bottom = s.bottom();
    let bh = d.draw(&p.height);
    let tilt = d.draw(&p.tilt);
    let pt = d.draw(&p.post_thickness);
    let xb = -0.5 * dp + 0.5 * pt;
    let pivot = [-0.5 * dp, h, 0.0];
    let tilted = |m: TriMesh| rotate_z(&m, tilt.to_radians(), pivot);
    a.add_pair(tilted(cuboid([xb, 0.5 * (bottom + h + bh), end_z], [0.5 * pt, 0.5 * (h + bh - bottom), 0.5 * pt])?));
    if d.chance(p.boards_chance) {
        let n = d.count(&p.boards);
        let bw = d.draw(&p.board_height);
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
        let ph = bh * d.draw(&p.panel_height);
        a.add(tilted(rounded_box(
            [xb - 0.3 * pt, h + bh - 0.5 * ph, 0.0],
            [0.4 * pt, 0.5 * ph, 0.5 * len - 0.01],
            0.35 * pt,
            1,
        )?));
        desc.push(format!("panel back {bh:.2}"));
    }
    desc.push(format!("tilt {tilt:.0} deg"));
    Ok(())
}
