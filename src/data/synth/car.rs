//! Cars: a lofted lower body, a lofted cabin (greenhouse), four wheels with hubs, mirrors,
//! optionally a spoiler or a pickup bed. Metres; the car drives towards +X.

use std::ops::Range;

use super::SynthShape;
use super::assembly::Assembly;
use super::dice::Dice;
use super::params::{Chance, Palette, Row, kind_table, list_table, params, rows_of};
use super::parts::{cabin_section, loft, rod, rounded_box, rounded_rect_yz};
use crate::Result;
use crate::geometry::primitives::cuboid;

/// The body type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Body {
    /// A sedan.
    Sedan,
    /// A hatchback.
    Hatchback,
    /// A station wagon.
    Wagon,
    /// An SUV.
    Suv,
    /// A van.
    Van,
    /// A sports car.
    Sports,
    /// A pickup truck.
    Pickup,
}

params! {
    /// A car's parameters shared by all body types.
    pub struct CarParams {
        /// Body type, by weight.
        pub body: [(Body, f32); 7],
        /// Drop of the nose below the beltline, metres.
        pub nose_drop: Range<f32>,
        /// Drop of the tail below the beltline, metres.
        pub tail_drop: Range<f32>,
        /// Corner radius of the lower body's sections, metres.
        pub body_rounding: Range<f32>,
        /// Width of the roof, as a fraction of the body width (the cabin's tumblehome).
        pub roof_width: Range<f32>,
        /// Wheelbase, as a fraction of the length.
        pub wheelbase: Range<f32>,
        /// Front overhang, as a fraction of the length outside the wheelbase.
        pub front_overhang: Range<f32>,
        /// Tyre width, metres.
        pub tyre_width: Range<f32>,
        /// Offset of the tyres' outer faces beyond the body's sides, metres.
        pub wheel_outset: Range<f32>,
        /// Probability of a rear spoiler on a sports car.
        pub sports_spoiler_chance: Chance,
        /// Probability of a rear spoiler on other cars (pickups get an open bed instead).
        pub spoiler_chance: Chance,
        /// Height of the spoiler above the tail, metres.
        pub spoiler_height: Range<f32>,
        /// Distance of the spoiler from the rear end, metres.
        pub spoiler_inset: Range<f32>,
        /// Half the spoiler's chord, metres.
        pub spoiler_chord: Range<f32>,
        /// Colours.
        pub palette: Palette,
    }
}

params! {
    /// Ranges of one body type.
    pub struct BodySpec {
        /// Length (x), metres.
        pub length: Range<f32>,
        /// Width (z), metres.
        pub width: Range<f32>,
        /// Ground clearance, metres.
        pub clearance: Range<f32>,
        /// Height of the lower body up to the beltline, metres.
        pub body_height: Range<f32>,
        /// Height of the cabin above the beltline, metres.
        pub cabin_height: Range<f32>,
        /// Hood, as a fraction of the length.
        pub hood: Range<f32>,
        /// Wheel radius, metres.
        pub wheel_radius: Range<f32>,
        /// Windshield rake, degrees from the horizontal.
        pub rake: Range<f32>,
        /// Deck behind the cabin (trunk, or the pickup's bed), as a fraction of the length.
        pub deck: Range<f32>,
        /// Rear window angle, degrees from the horizontal.
        pub rear_window: Range<f32>,
    }
}

/// The cars' shared table.
pub const CAR: CarParams = CarParams {
    body: [
        (Body::Sedan, 0.22),
        (Body::Hatchback, 0.15),
        (Body::Wagon, 0.1),
        (Body::Suv, 0.17),
        (Body::Van, 0.1),
        (Body::Sports, 0.13),
        (Body::Pickup, 0.13),
    ],
    nose_drop: 0.08..0.25,
    tail_drop: 0.0..0.12,
    body_rounding: 0.04..0.2,
    roof_width: 0.72..0.92,
    wheelbase: 0.56..0.64,
    front_overhang: 0.42..0.55,
    tyre_width: 0.18..0.3,
    wheel_outset: -0.02..0.03,
    sports_spoiler_chance: Chance(0.6),
    spoiler_chance: Chance(0.2),
    spoiler_height: 0.1..0.2,
    spoiler_inset: 0.12..0.25,
    spoiler_chord: 0.1..0.16,
    palette: Palette {
        colors: &[
            [180, 30, 35],
            [30, 60, 140],
            [200, 200, 205],
            [40, 40, 45],
            [235, 235, 230],
            [70, 120, 80],
            [220, 160, 40],
            [110, 110, 120],
        ],
        jitter: 15.0,
    },
};

/// The body types' tables, in the order of [`Body`].
#[rustfmt::skip]
pub const BODIES: [(Body, BodySpec); 7] = [
    (Body::Sedan, BodySpec {
        length: 4.2..5.1, width: 1.6..2.0, clearance: 0.1..0.2, body_height: 0.45..0.65, cabin_height: 0.36..0.52,
        hood: 0.22..0.34, wheel_radius: 0.28..0.35, rake: 24.0..38.0, deck: 0.12..0.22, rear_window: 22.0..42.0,
    }),
    (Body::Hatchback, BodySpec {
        length: 3.6..4.4, width: 1.6..2.0, clearance: 0.1..0.2, body_height: 0.48..0.66, cabin_height: 0.42..0.58,
        hood: 0.18..0.28, wheel_radius: 0.27..0.33, rake: 24.0..36.0, deck: 0.0..0.04, rear_window: 48.0..72.0,
    }),
    (Body::Wagon, BodySpec {
        length: 4.4..5.1, width: 1.6..2.0, clearance: 0.12..0.22, body_height: 0.48..0.65, cabin_height: 0.42..0.55,
        hood: 0.22..0.3, wheel_radius: 0.29..0.35, rake: 26.0..36.0, deck: 0.0..0.03, rear_window: 72.0..88.0,
    }),
    (Body::Suv, BodySpec {
        length: 4.2..5.1, width: 1.6..2.0, clearance: 0.2..0.32, body_height: 0.6..0.82, cabin_height: 0.48..0.68,
        hood: 0.16..0.26, wheel_radius: 0.33..0.43, rake: 32.0..48.0, deck: 0.0..0.03, rear_window: 68.0..86.0,
    }),
    (Body::Van, BodySpec {
        length: 4.4..5.3, width: 1.8..2.0, clearance: 0.14..0.22, body_height: 0.6..0.8, cabin_height: 0.65..0.9,
        hood: 0.08..0.16, wheel_radius: 0.3..0.36, rake: 28.0..40.0, deck: 0.0..0.02, rear_window: 80.0..88.0,
    }),
    (Body::Sports, BodySpec {
        length: 3.9..4.7, width: 1.6..2.0, clearance: 0.07..0.13, body_height: 0.36..0.5, cabin_height: 0.28..0.4,
        hood: 0.3..0.42, wheel_radius: 0.3..0.37, rake: 20.0..28.0, deck: 0.04..0.14, rear_window: 14.0..26.0,
    }),
    (Body::Pickup, BodySpec {
        length: 4.8..5.8, width: 1.6..2.0, clearance: 0.2..0.32, body_height: 0.62..0.82, cabin_height: 0.48..0.62,
        hood: 0.18..0.26, wheel_radius: 0.35..0.43, rake: 35.0..50.0, deck: 0.3..0.4, rear_window: 80.0..88.0,
    }),
];

impl Body {
    fn spec(self) -> &'static BodySpec {
        &BODIES[self as usize].1
    }
}

/// The cars' tables as datasets/README.md shows them: the shared one, then one column per
/// body type.
pub fn readme_table() -> String {
    let kinds: Vec<(String, Vec<Row>)> =
        BODIES.iter().map(|(body, spec)| (format!("{body:?}").to_lowercase(), rows_of(spec))).collect();
    format!(
        "{}
{}",
        list_table(&rows_of(&CAR)),
        kind_table(&kinds)
    )
}

/// A car's size as drawn (metres; angles in degrees).
struct Size {
    len: f32,
    clearance: f32,
    cabin_h: f32,
    hood: f32,
    wheel_r: f32,
    rake: f32,
    deck: f32,
    rear_angle: f32,
    width: f32,
    hw: f32,
    belt: f32,
    nose_h: f32,
    tail_h: f32,
    r_body: f32,
}

impl Size {
    /// The windshield's base, where the hood ends.
    fn windshield_x(&self) -> f32 {
        0.5 * self.len - self.hood * self.len
    }
}

/// Draws and builds one car.
pub fn build(d: &mut Dice) -> Result<SynthShape> {
    let p = &CAR;
    let body = d.pick(&p.body);
    let s = draw_size(d, p, body);
    let mut a = Assembly::new();
    lower_body(&s, &mut a)?;
    let (x_w0, x_r1, roof) = cabin(d, p, &s, &mut a)?;
    let wheelbase = wheels(d, p, &s, &mut a)?;
    // Side mirrors.
    a.add_pair(cuboid([x_w0 - 0.1, s.belt + 0.08, s.hw + 0.06], [0.06, 0.05, 0.07])?);
    let Size { len, width, belt, wheel_r, .. } = s;
    let mut desc = vec![format!(
        "car: {body:?} {len:.2} x {width:.2}, belt {belt:.2}, roof {roof:.2}, cabin {x_r1:.2}..{x_w0:.2}, wheels r {wheel_r:.2} base {wheelbase:.2}"
    )
    .to_lowercase()];
    if body == Body::Pickup {
        pickup_bed(&s, x_r1, &mut a)?;
        desc.push("bed".into());
    } else if d.chance(if body == Body::Sports { p.sports_spoiler_chance } else { p.spoiler_chance }) {
        spoiler(d, p, &s, &mut a)?;
        desc.push("spoiler".into());
    }
    let color = d.color(&p.palette);
    a.finish(color, desc.join(", "))
}

fn draw_size(d: &mut Dice, p: &CarParams, body: Body) -> Size {
    let sp = body.spec();
    let len = d.draw(&sp.length);
    let clearance = d.draw(&sp.clearance);
    let body_h = d.draw(&sp.body_height);
    let cabin_h = d.draw(&sp.cabin_height);
    let hood = d.draw(&sp.hood);
    let wheel_r = d.draw(&sp.wheel_radius);
    let rake = d.draw(&sp.rake);
    let deck = d.draw(&sp.deck);
    let rear_angle = d.draw(&sp.rear_window);
    let width = d.draw(&sp.width);
    let hw = 0.5 * width;
    let belt = clearance + body_h;
    let nose_h = belt - d.draw(&p.nose_drop);
    let tail_h = belt - d.draw(&p.tail_drop);
    let r_body = d.draw(&p.body_rounding);
    Size { len, clearance, cabin_h, hood, wheel_r, rake, deck, rear_angle, width, hw, belt, nose_h, tail_h, r_body }
}

/// Rounded-rectangle sections from the rear bumper to the nose.
fn lower_body(s: &Size, a: &mut Assembly) -> Result<()> {
    let Size { len, clearance, hw, belt, nose_h, tail_h, .. } = *s;
    let x_w0 = s.windshield_x();
    let stations = [
        (-0.5 * len, clearance + 0.12, tail_h - 0.07, hw - 0.08),
        (-0.5 * len + 0.12, clearance, tail_h, hw),
        (x_w0, clearance, belt, hw),
        (0.5 * (x_w0 + 0.5 * len), clearance, 0.5 * (belt + nose_h) + 0.02, hw),
        (0.5 * len - 0.12, clearance + 0.02, nose_h, hw - 0.03),
        (0.5 * len, clearance + 0.1, nose_h - 0.08, hw - 0.12),
    ];
    let rings: Vec<_> = stations.iter().map(|&(x, y0, y1, h)| rounded_rect_yz(x, y0, y1, h, s.r_body, 3)).collect();
    a.add(loft(&rings)?);
    Ok(())
}

/// The greenhouse: windshield, roof, rear window. Returns the windshield base's x, the rear
/// window's base x and the roof's height.
fn cabin(d: &mut Dice, p: &CarParams, s: &Size, a: &mut Assembly) -> Result<(f32, f32, f32)> {
    let Size { len, cabin_h, hw, belt, .. } = *s;
    let x_w0 = s.windshield_x();
    let x_w1 = x_w0 - cabin_h / s.rake.to_radians().tan();
    // The rear window comes down to the deck; the roof keeps at least 0.1.
    let x_r1 = (-0.5 * len + 0.06 + s.deck * len).min(x_w1 - 0.15);
    let x_r0 = (x_r1 + cabin_h / s.rear_angle.to_radians().tan()).min(x_w1 - 0.1);
    let tumble = d.draw(&p.roof_width);
    let roof = belt + cabin_h;
    let low = belt + 0.03;
    let cabin = [
        cabin_section(x_w0, belt - 0.05, low, hw - 0.05, hw - 0.1, 0.02),
        cabin_section(x_w1, belt - 0.05, roof, hw - 0.04, hw * tumble, 0.08),
        cabin_section(x_r0, belt - 0.05, roof, hw - 0.04, hw * tumble, 0.08),
        cabin_section(x_r1, belt - 0.05, low, hw - 0.05, hw - 0.1, 0.02),
    ];
    a.add(loft(&cabin)?);
    Ok((x_w0, x_r1, roof))
}

/// Wheels and hubs on the +z side, mirrored. Returns the wheelbase.
fn wheels(d: &mut Dice, p: &CarParams, s: &Size, a: &mut Assembly) -> Result<f32> {
    let Size { len, wheel_r, hw, .. } = *s;
    let wheelbase = len * d.draw(&p.wheelbase);
    let front_overhang = (len - wheelbase) * d.draw(&p.front_overhang);
    let x_front = 0.5 * len - front_overhang;
    let ww = d.draw(&p.tyre_width);
    let z_out = hw + d.draw(&p.wheel_outset);
    for x in [x_front, x_front - wheelbase] {
        a.add_pair(rod([x, wheel_r, z_out - ww], [x, wheel_r, z_out], wheel_r, wheel_r, 18)?);
        a.add_pair(rod([x, wheel_r, z_out - 0.02], [x, wheel_r, z_out + 0.015], 0.6 * wheel_r, 0.5 * wheel_r, 12)?);
    }
    Ok(wheelbase)
}

/// An open bed behind the cab (which ends at `x_r1`): floor, side walls, headboard and tailgate.
fn pickup_bed(s: &Size, x_r1: f32, a: &mut Assembly) -> Result<()> {
    let Size { len, hw, belt, .. } = *s;
    let (bx0, bx1) = (-0.5 * len + 0.04, x_r1 - 0.05);
    let (by0, by1) = (belt - 0.35, belt + 0.1);
    let wt = 0.04;
    let mid = 0.5 * (bx0 + bx1);
    a.add(cuboid([mid, by0, 0.0], [0.5 * (bx1 - bx0), 0.03, hw - 0.02])?);
    a.add_pair(cuboid([mid, 0.5 * (by0 + by1), hw - 0.02 - wt], [0.5 * (bx1 - bx0), 0.5 * (by1 - by0), wt])?);
    a.add(cuboid([bx0 + wt, 0.5 * (by0 + by1), 0.0], [wt, 0.5 * (by1 - by0), hw - 0.02])?);
    a.add(cuboid([bx1 - wt, 0.5 * (by0 + by1), 0.0], [wt, 0.5 * (by1 - by0), hw - 0.02])?);
    Ok(())
}

fn spoiler(d: &mut Dice, p: &CarParams, s: &Size, a: &mut Assembly) -> Result<()> {
    let Size { len, hw, tail_h, .. } = *s;
    let y = tail_h + d.draw(&p.spoiler_height);
    let x = -0.5 * len + d.draw(&p.spoiler_inset);
    a.add(rounded_box([x, y, 0.0], [d.draw(&p.spoiler_chord), 0.018, hw - 0.08], 0.015, 1)?);
    a.add_pair(cuboid([x, 0.5 * (y + tail_h) - 0.02, 0.6 * hw], [0.04, 0.5 * (y - tail_h) + 0.03, 0.015])?);
    Ok(())
}
