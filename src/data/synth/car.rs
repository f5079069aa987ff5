//! Cars: a lofted lower body, a lofted cabin (greenhouse), four wheels with hubs, mirrors,
//! optionally a spoiler or a pickup bed. Metres; the car drives towards +X.

use super::SynthShape;
use super::assembly::Assembly;
use super::dice::Dice;
use super::parts::{cabin_section, loft, rod, rounded_box, rounded_rect_yz};
use crate::Result;
use crate::geometry::primitives::cuboid;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Body {
    Sedan,
    Hatchback,
    Wagon,
    Suv,
    Van,
    Sports,
    Pickup,
}

/// Ranges of one body type (metres, fractions of the length, degrees).
struct Spec {
    len: (f32, f32),
    clearance: (f32, f32),
    body_h: (f32, f32),
    cabin_h: (f32, f32),
    hood: (f32, f32),
    wheel_r: (f32, f32),
    rake: (f32, f32),
    deck: (f32, f32),
    rear: (f32, f32),
}

impl Body {
    /// Columns: length, ground clearance, lower body height, cabin height, hood (fraction of
    /// the length), wheel radius, windshield rake, deck behind the cabin (fraction of the
    /// length: trunk, or the pickup's bed), rear window angle.
    #[rustfmt::skip]
    fn spec(self) -> Spec {
        let [len, clearance, body_h, cabin_h, hood, wheel_r, rake, deck, rear] = match self {
            Body::Sedan =>     [(4.2, 5.1), (0.1, 0.2),   (0.45, 0.65), (0.36, 0.52), (0.22, 0.34), (0.28, 0.35), (24.0, 38.0), (0.12, 0.22), (22.0, 42.0)],
            Body::Hatchback => [(3.6, 4.4), (0.1, 0.2),   (0.48, 0.66), (0.42, 0.58), (0.18, 0.28), (0.27, 0.33), (24.0, 36.0), (0.0, 0.04),  (48.0, 72.0)],
            Body::Wagon =>     [(4.4, 5.1), (0.12, 0.22), (0.48, 0.65), (0.42, 0.55), (0.22, 0.3),  (0.29, 0.35), (26.0, 36.0), (0.0, 0.03),  (72.0, 88.0)],
            Body::Suv =>       [(4.2, 5.1), (0.2, 0.32),  (0.6, 0.82),  (0.48, 0.68), (0.16, 0.26), (0.33, 0.43), (32.0, 48.0), (0.0, 0.03),  (68.0, 86.0)],
            Body::Van =>       [(4.4, 5.3), (0.14, 0.22), (0.6, 0.8),   (0.65, 0.9),  (0.08, 0.16), (0.3, 0.36),  (28.0, 40.0), (0.0, 0.02),  (80.0, 88.0)],
            Body::Sports =>    [(3.9, 4.7), (0.07, 0.13), (0.36, 0.5),  (0.28, 0.4),  (0.3, 0.42),  (0.3, 0.37),  (20.0, 28.0), (0.04, 0.14), (14.0, 26.0)],
            Body::Pickup =>    [(4.8, 5.8), (0.2, 0.32),  (0.62, 0.82), (0.48, 0.62), (0.18, 0.26), (0.35, 0.43), (35.0, 50.0), (0.3, 0.4),   (80.0, 88.0)],
        };
        Spec { len, clearance, body_h, cabin_h, hood, wheel_r, rake, deck, rear }
    }
}

const PALETTE: [[u8; 3]; 8] = [
    [180, 30, 35],
    [30, 60, 140],
    [200, 200, 205],
    [40, 40, 45],
    [235, 235, 230],
    [70, 120, 80],
    [220, 160, 40],
    [110, 110, 120],
];

pub fn build(d: &mut Dice) -> Result<SynthShape> {
    let body = d.pick(&[
        (Body::Sedan, 0.22),
        (Body::Hatchback, 0.15),
        (Body::Wagon, 0.1),
        (Body::Suv, 0.17),
        (Body::Van, 0.1),
        (Body::Sports, 0.13),
        (Body::Pickup, 0.13),
    ]);
    let sp = body.spec();
    let mut draw = |r: (f32, f32)| d.range(r.0, r.1);
    let (len, clearance, body_h, cabin_h, hood, wheel_r) =
        (draw(sp.len), draw(sp.clearance), draw(sp.body_h), draw(sp.cabin_h), draw(sp.hood), draw(sp.wheel_r));
    let (rake, deck, rear_angle) = (draw(sp.rake), draw(sp.deck), draw(sp.rear));
    let width = if body == Body::Van { d.range(1.8, 2.0) } else { d.range(1.6, 2.0) };
    let hw = 0.5 * width;
    let belt = clearance + body_h;
    let nose_h = belt - d.range(0.08, 0.25);
    let tail_h = belt - d.range(0.0, 0.12);
    let r_body = d.range(0.04, 0.2);
    let mut a = Assembly::new();

    // Lower body: rounded-rectangle sections from the rear bumper to the nose.
    let x_w0 = 0.5 * len - hood * len; // windshield base
    let stations = [
        (-0.5 * len, clearance + 0.12, tail_h - 0.07, hw - 0.08),
        (-0.5 * len + 0.12, clearance, tail_h, hw),
        (x_w0, clearance, belt, hw),
        (0.5 * (x_w0 + 0.5 * len), clearance, 0.5 * (belt + nose_h) + 0.02, hw),
        (0.5 * len - 0.12, clearance + 0.02, nose_h, hw - 0.03),
        (0.5 * len, clearance + 0.1, nose_h - 0.08, hw - 0.12),
    ];
    let rings: Vec<_> = stations.iter().map(|&(x, y0, y1, h)| rounded_rect_yz(x, y0, y1, h, r_body, 3)).collect();
    a.add(loft(&rings)?);

    // Cabin: windshield, roof, rear window.
    let x_w1 = x_w0 - cabin_h / rake.to_radians().tan();
    // The rear window comes down to the deck; the roof keeps at least 0.1.
    let x_r1 = (-0.5 * len + 0.06 + deck * len).min(x_w1 - 0.15);
    let x_r0 = (x_r1 + cabin_h / rear_angle.to_radians().tan()).min(x_w1 - 0.1);
    let tumble = d.range(0.72, 0.92);
    let roof = belt + cabin_h;
    let low = belt + 0.03;
    let cabin = [
        cabin_section(x_w0, belt - 0.05, low, hw - 0.05, hw - 0.1, 0.02),
        cabin_section(x_w1, belt - 0.05, roof, hw - 0.04, hw * tumble, 0.08),
        cabin_section(x_r0, belt - 0.05, roof, hw - 0.04, hw * tumble, 0.08),
        cabin_section(x_r1, belt - 0.05, low, hw - 0.05, hw - 0.1, 0.02),
    ];
    a.add(loft(&cabin)?);

    // Wheels and hubs on the +z side, mirrored.
    let wheelbase = len * d.range(0.56, 0.64);
    let front_overhang = (len - wheelbase) * d.range(0.42, 0.55);
    let x_front = 0.5 * len - front_overhang;
    let ww = d.range(0.18, 0.3);
    let z_out = hw + d.range(-0.02, 0.03);
    for x in [x_front, x_front - wheelbase] {
        a.add_pair(rod([x, wheel_r, z_out - ww], [x, wheel_r, z_out], wheel_r, wheel_r, 18)?);
        a.add_pair(rod([x, wheel_r, z_out - 0.02], [x, wheel_r, z_out + 0.015], 0.6 * wheel_r, 0.5 * wheel_r, 12)?);
    }
    // Side mirrors.
    a.add_pair(cuboid([x_w0 - 0.1, belt + 0.08, hw + 0.06], [0.06, 0.05, 0.07])?);

    let mut desc = vec![format!(
        "car: {body:?} {len:.2} x {width:.2}, belt {belt:.2}, roof {roof:.2}, cabin {x_r1:.2}..{x_w0:.2}, wheels r {wheel_r:.2} base {wheelbase:.2}"
    )
    .to_lowercase()];
    if body == Body::Pickup {
        // An open bed behind the cab: floor, side walls, headboard and tailgate.
        let (bx0, bx1) = (-0.5 * len + 0.04, x_r1 - 0.05);
        let (by0, by1) = (belt - 0.35, belt + 0.1);
        let wt = 0.04;
        let mid = 0.5 * (bx0 + bx1);
        a.add(cuboid([mid, by0, 0.0], [0.5 * (bx1 - bx0), 0.03, hw - 0.02])?);
        a.add_pair(cuboid([mid, 0.5 * (by0 + by1), hw - 0.02 - wt], [0.5 * (bx1 - bx0), 0.5 * (by1 - by0), wt])?);
        a.add(cuboid([bx0 + wt, 0.5 * (by0 + by1), 0.0], [wt, 0.5 * (by1 - by0), hw - 0.02])?);
        a.add(cuboid([bx1 - wt, 0.5 * (by0 + by1), 0.0], [wt, 0.5 * (by1 - by0), hw - 0.02])?);
        desc.push("bed".into());
    } else if d.chance(if body == Body::Sports { 0.6 } else { 0.2 }) {
        let y = tail_h + d.range(0.1, 0.2);
        let x = -0.5 * len + d.range(0.12, 0.25);
        a.add(rounded_box([x, y, 0.0], [d.range(0.1, 0.16), 0.018, hw - 0.08], 0.015, 1)?);
        a.add_pair(cuboid([x, 0.5 * (y + tail_h) - 0.02, 0.6 * hw], [0.04, 0.5 * (y - tail_h) + 0.03, 0.015])?);
        desc.push("spoiler".into());
    }
    let color = d.color(&PALETTE, 15.0);
    a.finish(color, desc.join(", "))
}
