//! Chairs: a seat on four legs, a swivel star, a sled or a pedestal; a solid, slatted or
//! railed back; optional armrests and seat cushion. Sizes in metres before normalisation;
//! the sitter faces +X.

use std::f32::consts::TAU;
use std::ops::{Range, RangeInclusive};

use super::SynthShape;
use super::assembly::Assembly;
use super::dice::Dice;
use super::params::{Chance, Palette, list_table, params, rows_of};
use super::parts::{beam, rod, rotate_y, rotate_z, rounded_box, symmetric_offsets};
use crate::Result;
use crate::geometry::TriMesh;
use crate::geometry::primitives::{cuboid, uv_sphere};

/// What the seat stands on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Base {
    /// Four legs.
    FourLegs,
    /// An office swivel base.
    Swivel,
    /// A sled base.
    Sled,
    /// A single pedestal.
    Pedestal,
}

/// The section of four legs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Leg {
    /// A square beam, slightly tapered towards the foot.
    Square,
    /// A round beam.
    Round,
    /// A round leg whose foot is 55 % of its top.
    Tapered,
}

/// The back's construction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Back {
    /// A solid panel.
    Solid,
    /// A top rail over vertical slats.
    Slats,
    /// A top rail over horizontal rails.
    Rails,
}

params! {
    /// A chair's parameters, in the order of the parts built.
    pub struct ChairParams {
        /// The seat.
        pub seat: SeatParams,
        /// Four legs.
        pub legs: LegParams,
        /// The swivel base.
        pub swivel: SwivelParams,
        /// The sled base.
        pub sled: SledParams,
        /// The pedestal.
        pub pedestal: PedestalParams,
        /// The back.
        pub back: BackParams,
        /// Armrests.
        pub arms: ArmParams,
        /// The seat cushion.
        pub cushion: CushionParams,
        /// Colours.
        pub palette: Palette,
    }
}

params! {
    /// The seat board.
    pub struct SeatParams {
        /// Seat width (z), metres.
        pub width: Range<f32>,
        /// Seat depth (x), metres.
        pub depth: Range<f32>,
        /// Height of the seat's top above the floor, metres.
        pub height: Range<f32>,
        /// Seat thickness, metres.
        pub thickness: Range<f32>,
        /// What the seat stands on, by weight.
        pub base: [(Base, f32); 4],
        /// Edge rounding, as a fraction of half the thickness.
        pub rounding: Range<f32>,
    }
}

params! {
    /// A base of four legs.
    pub struct LegParams {
        /// Leg section, by weight.
        pub style: [(Leg, f32); 3],
        /// Leg thickness at the top, metres.
        pub thickness: Range<f32>,
        /// Inset of the legs from the seat's edges, metres.
        pub inset: Range<f32>,
        /// Probability that the feet splay outwards.
        pub splay_chance: Chance,
        /// Outward offset of each foot in x and z, metres.
        pub splay: Range<f32>,
        /// Probability of side stretchers between the front and back legs.
        pub stretcher_chance: Chance,
        /// Height of the stretchers, metres.
        pub stretcher_height: Range<f32>,
        /// Probability of a cross bar between the stretchers (an H).
        pub h_bar_chance: Chance,
    }
}

params! {
    /// A swivel base: a column on a star of spokes with casters.
    pub struct SwivelParams {
        /// Number of spokes, by weight.
        pub spokes: [(usize, f32); 2],
        /// Spoke length from the axis, metres.
        pub spoke_length: Range<f32>,
        /// Height of the spokes' hub, metres.
        pub hub_height: Range<f32>,
        /// Column radius, metres.
        pub column_radius: Range<f32>,
        /// Radius of the spherical casters, metres.
        pub caster_radius: Range<f32>,
        /// Probability of a thicker cover around the column's foot.
        pub cover_chance: Chance,
        /// Cover radius, as a multiple of the column radius.
        pub cover_radius: Range<f32>,
        /// Height of the cover's top above the hub, metres.
        pub cover_height: Range<f32>,
    }
}

params! {
    /// A sled base: two floor runners with front and back uprights.
    pub struct SledParams {
        /// Tube radius, metres.
        pub radius: Range<f32>,
        /// Inset of the runners from the seat's sides, metres.
        pub inset: Range<f32>,
        /// How far the runners reach beyond the seat's front and back, metres.
        pub overhang: Range<f32>,
        /// How far the uprights lean in towards the seat's middle, metres.
        pub lean: Range<f32>,
    }
}

params! {
    /// A pedestal base: a column on a disc or cone foot.
    pub struct PedestalParams {
        /// Column radius at the foot, metres.
        pub column_radius: Range<f32>,
        /// Radius of the foot, metres.
        pub foot_radius: Range<f32>,
        /// Height of the foot, metres.
        pub foot_height: Range<f32>,
        /// Column radius at the top, as a fraction of its radius at the foot.
        pub column_taper: Range<f32>,
        /// Radius of the foot's top, as a fraction of its radius.
        pub foot_taper: Range<f32>,
    }
}

params! {
    /// The back, built upright and then tilted backwards about the seat's rear top edge.
    pub struct BackParams {
        /// Construction, by weight.
        pub style: [(Back, f32); 3],
        /// Height above the seat, metres.
        pub height: Range<f32>,
        /// Thickness, metres.
        pub thickness: Range<f32>,
        /// Width, as a fraction of the seat width.
        pub width: Range<f32>,
        /// Backward tilt, degrees.
        pub tilt: Range<f32>,
        /// Probability that a solid back is raised on two posts.
        pub raised_chance: Chance,
        /// Gap between the seat and a raised back, metres.
        pub raise: Range<f32>,
        /// Width of the posts (of slatted, railed and raised backs), metres.
        pub post_width: Range<f32>,
        /// Edge rounding of a solid back, as a fraction of half the thickness.
        pub rounding: Range<f32>,
        /// Height of the top rail of slatted and railed backs, metres.
        pub top_rail: Range<f32>,
        /// Number of vertical slats.
        pub slats: RangeInclusive<usize>,
        /// Slat width, metres.
        pub slat_width: Range<f32>,
        /// Number of horizontal rails below the top rail.
        pub rails: RangeInclusive<usize>,
        /// Rail height, metres.
        pub rail_height: Range<f32>,
    }
}

params! {
    /// Armrests.
    pub struct ArmParams {
        /// Probability of armrests on a chair without a swivel base.
        pub chance: Chance,
        /// Probability of armrests on a swivel chair.
        pub swivel_chance: Chance,
        /// Height of the armrest above the seat, metres.
        pub height: Range<f32>,
        /// Armrest width, metres.
        pub width: Range<f32>,
        /// Armrest thickness, metres.
        pub thickness: Range<f32>,
        /// Armrest length from the back, as a fraction of the seat depth.
        pub length: Range<f32>,
        /// Outward offset of the armrests beyond the seat's sides, metres.
        pub outset: Range<f32>,
        /// Probability of side panels under the armrests instead of front posts.
        pub panel_chance: Chance,
    }
}

params! {
    /// A seat cushion.
    pub struct CushionParams {
        /// Probability of a cushion.
        pub chance: Chance,
        /// Cushion thickness, metres.
        pub thickness: Range<f32>,
    }
}

/// The chairs' table.
pub const CHAIR: ChairParams = ChairParams {
    seat: SeatParams {
        width: 0.42..0.62,
        depth: 0.40..0.56,
        height: 0.40..0.52,
        thickness: 0.02..0.10,
        base: [(Base::FourLegs, 0.55), (Base::Swivel, 0.2), (Base::Sled, 0.12), (Base::Pedestal, 0.13)],
        rounding: 0.2..0.9,
    },
    legs: LegParams {
        style: [(Leg::Square, 0.4), (Leg::Round, 0.35), (Leg::Tapered, 0.25)],
        thickness: 0.025..0.06,
        inset: 0.0..0.04,
        splay_chance: Chance(0.4),
        splay: 0.01..0.06,
        stretcher_chance: Chance(0.35),
        stretcher_height: 0.08..0.2,
        h_bar_chance: Chance(0.5),
    },
    swivel: SwivelParams {
        spokes: [(5, 0.8), (4, 0.2)],
        spoke_length: 0.24..0.33,
        hub_height: 0.06..0.10,
        column_radius: 0.02..0.035,
        caster_radius: 0.02..0.03,
        cover_chance: Chance(0.5),
        cover_radius: 1.3..1.8,
        cover_height: 0.1..0.2,
    },
    sled: SledParams { radius: 0.01..0.018, inset: 0.0..0.03, overhang: 0.0..0.05, lean: 0.0..0.08 },
    pedestal: PedestalParams {
        column_radius: 0.03..0.06,
        foot_radius: 0.18..0.27,
        foot_height: 0.015..0.05,
        column_taper: 0.6..1.0,
        foot_taper: 0.4..1.0,
    },
    back: BackParams {
        style: [(Back::Solid, 0.45), (Back::Slats, 0.3), (Back::Rails, 0.25)],
        height: 0.3..0.62,
        thickness: 0.02..0.06,
        width: 0.8..1.0,
        tilt: 0.0..15.0,
        raised_chance: Chance(0.35),
        raise: 0.04..0.14,
        post_width: 0.025..0.045,
        rounding: 0.2..0.9,
        top_rail: 0.04..0.12,
        slats: 2..=6,
        slat_width: 0.015..0.04,
        rails: 1..=4,
        rail_height: 0.02..0.05,
    },
    arms: ArmParams {
        chance: Chance(0.3),
        swivel_chance: Chance(0.7),
        height: 0.17..0.26,
        width: 0.03..0.07,
        thickness: 0.02..0.05,
        length: 0.6..0.95,
        outset: 0.0..0.03,
        panel_chance: Chance(0.3),
    },
    cushion: CushionParams { chance: Chance(0.25), thickness: 0.04..0.09 },
    palette: Palette {
        colors: &[
            [122, 82, 50],
            [62, 62, 68],
            [170, 45, 40],
            [45, 75, 140],
            [205, 175, 125],
            [35, 35, 38],
            [90, 130, 85],
        ],
        jitter: 18.0,
    },
};

/// The chairs' table as datasets/README.md shows it.
pub fn readme_table() -> String {
    list_table(&rows_of(&CHAIR))
}

/// The seat as drawn (metres).
struct Seat {
    w: f32,
    depth: f32,
    h: f32,
    t: f32,
}

impl Seat {
    fn bottom(&self) -> f32 {
        self.h - self.t
    }
}

/// Draws and builds one chair.
pub fn build(d: &mut Dice) -> Result<SynthShape> {
    let p = &CHAIR;
    let w = d.draw(&p.seat.width);
    let depth = d.draw(&p.seat.depth);
    let h = d.draw(&p.seat.height);
    let t = d.draw(&p.seat.thickness);
    let s = Seat { w, depth, h, t };
    let base = d.pick(&p.seat.base);
    let mut a = Assembly::new();
    let mut desc = vec![format!("seat {w:.2} x {depth:.2} x {t:.2} at {h:.2}")];

    let seat_round = d.draw(&p.seat.rounding) * 0.5 * t;
    a.add(rounded_box([0.0, h - 0.5 * t, 0.0], [0.5 * depth, 0.5 * t, 0.5 * w], seat_round, 1)?);
    match base {
        Base::FourLegs => four_legs(d, &p.legs, &s, &mut a, &mut desc)?,
        Base::Swivel => swivel(d, &p.swivel, &s, &mut a, &mut desc)?,
        Base::Sled => sled(d, &p.sled, &s, &mut a, &mut desc)?,
        Base::Pedestal => pedestal(d, &p.pedestal, &s, &mut a, &mut desc)?,
    }
    back(d, &p.back, &s, &mut a, &mut desc)?;
    let arm_chance = if base == Base::Swivel { p.arms.swivel_chance } else { p.arms.chance };
    if d.chance(arm_chance) {
        arms(d, &p.arms, &s, &mut a, &mut desc)?;
    }
    if d.chance(p.cushion.chance) {
        let ct = d.draw(&p.cushion.thickness);
        a.add(rounded_box([0.0, h + 0.5 * ct - 0.005, 0.0], [0.47 * depth, 0.5 * ct, 0.47 * w], 0.45 * ct, 2)?);
        desc.push("cushion".into());
    }
    let color = d.color(&p.palette);
    a.finish(color, format!("chair: {}", desc.join(", ")))
}

fn four_legs(d: &mut Dice, p: &LegParams, s: &Seat, a: &mut Assembly, desc: &mut Vec<String>) -> Result<()> {
    let leg = d.pick(&p.style);
    let lt = d.draw(&p.thickness);
    let inset = d.draw(&p.inset);
    let splay = if d.chance(p.splay_chance) { d.draw(&p.splay) } else { 0.0 };
    let (xt, zt) = (0.5 * s.depth - inset - 0.5 * lt, 0.5 * s.w - inset - 0.5 * lt);
    let top_y = s.bottom() + 0.005;
    for sx in [1.0f32, -1.0] {
        let top = [sx * xt, top_y, zt];
        let foot = [sx * (xt + splay), 0.0, zt + splay];
        a.add_pair(leg_part(leg, foot, top, 0.5 * lt)?);
    }
    desc.push(format!("4 {leg:?} legs {lt:.3} splay {splay:.2}").to_lowercase());
    if d.chance(p.stretcher_chance) {
        // Side stretchers between the front and back legs, optionally an H bar.
        let ys = d.draw(&p.stretcher_height);
        let f = ys / top_y;
        let at = |sx: f32| [sx * (xt + splay * (1.0 - f)), ys, zt + splay * (1.0 - f)];
        let r = 0.3 * lt;
        a.add_pair(rod(at(-1.0), at(1.0), r, r, 8)?);
        if d.chance(p.h_bar_chance) {
            let z = zt + splay * (1.0 - f);
            a.add(rod([0.0, ys, -z], [0.0, ys, z], r, r, 8)?);
        }
        desc.push("stretchers".into());
    }
    Ok(())
}

fn leg_part(leg: Leg, foot: [f32; 3], top: [f32; 3], half: f32) -> Result<TriMesh> {
    match leg {
        Leg::Square => beam(foot, top, 0.85 * half, half, [1.0, 0.0, 0.0]),
        Leg::Round => rod(foot, top, half, half, 10),
        Leg::Tapered => rod(foot, top, 0.55 * half, half, 10),
    }
}

fn swivel(d: &mut Dice, p: &SwivelParams, s: &Seat, a: &mut Assembly, desc: &mut Vec<String>) -> Result<()> {
    let spokes = d.pick(&p.spokes);
    let len = d.draw(&p.spoke_length);
    let hub_y = d.draw(&p.hub_height);
    let col_r = d.draw(&p.column_radius);
    let caster = d.draw(&p.caster_radius);
    a.add(rod([0.0, hub_y - 0.03, 0.0], [0.0, s.bottom() + 0.005, 0.0], col_r, col_r, 12)?);
    if d.chance(p.cover_chance) {
        let cover = d.draw(&p.cover_radius) * col_r;
        a.add(rod([0.0, hub_y - 0.03, 0.0], [0.0, hub_y + d.draw(&p.cover_height), 0.0], cover, cover, 12)?);
    }
    a.add(cuboid([0.0, s.bottom() - 0.02, 0.0], [0.09, 0.02, 0.08])?);
    let spoke = beam([0.0, hub_y, 0.0], [len, 2.0 * caster, 0.0], 0.022, 0.014, [0.0, 1.0, 0.0])?;
    let wheel = uv_sphere([len, caster, 0.0], caster, 6, 8)?;
    for k in 0..spokes {
        let angle = TAU * k as f32 / spokes as f32;
        a.add(rotate_y(&spoke, angle, [0.0; 3]));
        a.add(rotate_y(&wheel, angle, [0.0; 3]));
    }
    desc.push(format!("swivel base, {spokes} spokes of {len:.2}"));
    Ok(())
}

fn sled(d: &mut Dice, p: &SledParams, s: &Seat, a: &mut Assembly, desc: &mut Vec<String>) -> Result<()> {
    let r = d.draw(&p.radius);
    let z = 0.5 * s.w - d.draw(&p.inset);
    let x = 0.5 * s.depth + d.draw(&p.overhang);
    a.add_pair(rod([-x, r, z], [x, r, z], r, r, 8)?);
    let lean = d.draw(&p.lean);
    let top = s.bottom() + 0.005;
    a.add_pair(rod([x - 0.01, r, z], [x - 0.01 - lean, top, z], r, r, 8)?);
    a.add_pair(rod([-x + 0.01, r, z], [-x + 0.01 + lean, top, z], r, r, 8)?);
    desc.push("sled base".into());
    Ok(())
}

fn pedestal(d: &mut Dice, p: &PedestalParams, s: &Seat, a: &mut Assembly, desc: &mut Vec<String>) -> Result<()> {
    let col_r = d.draw(&p.column_radius);
    let base_r = d.draw(&p.foot_radius);
    let base_h = d.draw(&p.foot_height);
    a.add(rod([0.0, 0.01, 0.0], [0.0, s.bottom() + 0.005, 0.0], col_r, col_r * d.draw(&p.column_taper), 16)?);
    a.add(rod([0.0, 0.0, 0.0], [0.0, base_h, 0.0], base_r, base_r * d.draw(&p.foot_taper), 24)?);
    desc.push(format!("pedestal base r {base_r:.2}"));
    Ok(())
}

/// The back as drawn (metres): height, thickness, width, its x and its posts' width.
struct BackFrame {
    bh: f32,
    bt: f32,
    bw: f32,
    xb: f32,
    pw: f32,
}

/// Parts of the back: on the symmetry plane, and beside it (to mirror).
#[derive(Default)]
struct BackParts {
    single: Vec<TriMesh>,
    pairs: Vec<TriMesh>,
}

fn back(d: &mut Dice, p: &BackParams, s: &Seat, a: &mut Assembly, desc: &mut Vec<String>) -> Result<()> {
    let style = d.pick(&p.style);
    let bh = d.draw(&p.height);
    let bt = d.draw(&p.thickness);
    let bw = s.w * d.draw(&p.width);
    let tilt = d.draw(&p.tilt);
    let xb = -0.5 * s.depth + 0.5 * bt;
    let gap = if style == Back::Solid && d.chance(p.raised_chance) { d.draw(&p.raise) } else { 0.0 };
    let pw = d.draw(&p.post_width);
    let f = BackFrame { bh, bt, bw, xb, pw };
    let (h, t) = (s.h, s.t);
    let mut parts = BackParts::default();
    if style != Back::Solid || gap > 0.0 {
        parts
            .pairs
            .push(cuboid([xb, h + 0.5 * bh - 0.5 * t, 0.5 * bw - 0.5 * pw], [0.5 * bt, 0.5 * (bh + t), 0.5 * pw])?);
    }
    match style {
        Back::Solid => {
            let ph = bh - gap;
            let round = d.draw(&p.rounding) * 0.5 * bt;
            parts.single.push(rounded_box([xb, h + gap + 0.5 * ph, 0.0], [0.5 * bt, 0.5 * ph, 0.5 * bw], round, 2)?);
            desc.push(format!("solid back {bh:.2}"));
        }
        Back::Slats | Back::Rails => open_back(d, p, style, s, &f, &mut parts, desc)?,
    }
    let pivot = [-0.5 * s.depth, h, 0.0];
    for part in parts.single {
        a.add(rotate_z(&part, tilt.to_radians(), pivot));
    }
    for part in parts.pairs {
        a.add_pair(rotate_z(&part, tilt.to_radians(), pivot));
    }
    desc.push(format!("tilt {tilt:.0} deg"));
    Ok(())
}

/// A top rail over vertical slats or horizontal rails.
fn open_back(
    d: &mut Dice,
    p: &BackParams,
    style: Back,
    s: &Seat,
    f: &BackFrame,
    parts: &mut BackParts,
    desc: &mut Vec<String>,
) -> Result<()> {
    let BackFrame { bh, bt, bw, xb, pw } = *f;
    let h = s.h;
    let rh = d.draw(&p.top_rail);
    parts.single.push(rounded_box([xb, h + bh - 0.5 * rh, 0.0], [0.5 * bt, 0.5 * rh, 0.5 * bw], 0.4 * bt, 1)?);
    if style == Back::Slats {
        let n = d.count(&p.slats);
        let sw = d.draw(&p.slat_width);
        let span = bw - 2.0 * pw;
        let (offsets, centre) = symmetric_offsets(n, span / (n + 1) as f32);
        let slat = |z: f32| cuboid([xb, h + 0.5 * (bh - rh), z], [0.4 * bt, 0.5 * (bh - rh) + 0.005, 0.5 * sw]);
        for &z in &offsets {
            parts.pairs.push(slat(z)?);
        }
        if centre {
            parts.single.push(slat(0.0)?);
        }
        desc.push(format!("back of {n} slats {bh:.2}"));
    } else {
        let n = d.count(&p.rails);
        let rail_h = d.draw(&p.rail_height);
        for i in 0..n {
            let y = h + 0.1 * bh + (bh - rh - 0.1 * bh) * i as f32 / n as f32;
            parts.single.push(cuboid([xb, y, 0.0], [0.4 * bt, 0.5 * rail_h, 0.5 * bw - 0.5 * pw])?);
        }
        desc.push(format!("back of {n} rails {bh:.2}"));
    }
    Ok(())
}

fn arms(d: &mut Dice, p: &ArmParams, s: &Seat, a: &mut Assembly, desc: &mut Vec<String>) -> Result<()> {
    let (h, t) = (s.h, s.t);
    let ah = d.draw(&p.height);
    let aw = d.draw(&p.width);
    let at = d.draw(&p.thickness);
    let len = s.depth * d.draw(&p.length);
    let z = 0.5 * s.w - 0.5 * aw + d.draw(&p.outset);
    let x0 = -0.5 * s.depth;
    a.add_pair(rounded_box([x0 + 0.5 * len, h + ah, z], [0.5 * len, 0.5 * at, 0.5 * aw], 0.45 * at.min(aw), 1)?);
    if d.chance(p.panel_chance) {
        a.add_pair(cuboid([x0 + 0.5 * len, h + 0.5 * ah - 0.5 * t, z], [0.5 * len, 0.5 * (ah + t), 0.3 * aw])?);
        desc.push("panel arms".into());
    } else {
        let r = 0.35 * aw;
        let xf = x0 + len - 0.04;
        a.add_pair(rod([xf, h - 0.5 * t, z], [xf, h + ah, z], r, r, 8)?);
        desc.push("post arms".into());
    }
    Ok(())
}
