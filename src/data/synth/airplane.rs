//! Airplanes: a lofted fuselage with nose and upswept tail cone, tapered swept wings,
//! engines (under the wings, on the rear fuselage, propellers or none) and a conventional,
//! T, twin-fin or V tail. Fuselage length 1 before normalisation; the nose points to +X.

use super::SynthShape;
use super::assembly::Assembly;
use super::dice::Dice;
use super::parts::{airfoil_xy, airfoil_xz, loft, mapped, ring_yz, rod, rotate_x};
use crate::Result;
use crate::geometry::TriMesh;
use crate::geometry::primitives::cuboid;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Airliner,
    Fighter,
    Prop,
    Bizjet,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Tail {
    Conventional,
    T,
    TwinFin,
    V,
}

/// Points per airfoil ring: 2 * AIRFOIL + 1.
const AIRFOIL: usize = 8;

/// A tapered, swept surface from `z0` to `z1` (lofted along z): leading edge at `le0`
/// (x, y) at the root, moving back by `tan(sweep)` and up by `tan(dihedral)` per unit span.
struct Surface {
    le0: [f32; 2],
    chord0: f32,
    taper: f32,
    sweep_deg: f32,
    dihedral_deg: f32,
    thickness: f32,
    z0: f32,
    z1: f32,
}

impl Surface {
    fn at(&self, z: f32) -> ([f32; 2], f32) {
        let s = z - self.z0;
        let f = s / (self.z1 - self.z0);
        let le = [
            self.le0[0] - s * self.sweep_deg.to_radians().tan(),
            self.le0[1] + s * self.dihedral_deg.to_radians().tan(),
        ];
        (le, self.chord0 * (1.0 - (1.0 - self.taper) * f))
    }

    fn mesh(&self) -> Result<TriMesh> {
        let ring = |z: f32, t: f32| {
            let (le, c) = self.at(z);
            airfoil_xy(le, c, t, z, AIRFOIL)
        };
        loft(&[ring(self.z0, self.thickness), ring(self.z1, 0.85 * self.thickness)])
    }
}

/// A vertical fin from height `y0` to `y0 + height`, centred on z = 0 (lofted along y).
fn fin(le_x: f32, chord: f32, taper: f32, sweep_deg: f32, y0: f32, height: f32, t: f32) -> Result<TriMesh> {
    let tip_le = le_x - height * sweep_deg.to_radians().tan();
    loft(&[airfoil_xz(le_x, chord, t, y0, AIRFOIL), airfoil_xz(tip_le, chord * taper, t, y0 + height, AIRFOIL)])
}

pub fn build(d: &mut Dice) -> Result<SynthShape> {
    let kind = d.pick(&[(Kind::Airliner, 0.4), (Kind::Fighter, 0.2), (Kind::Prop, 0.2), (Kind::Bizjet, 0.2)]);
    let lf = 1.0f32;
    let rf = match kind {
        Kind::Airliner => d.range(0.045, 0.065),
        Kind::Fighter => d.range(0.04, 0.06),
        Kind::Prop => d.range(0.045, 0.07),
        Kind::Bizjet => d.range(0.04, 0.055),
    };
    let nose_len = lf * if kind == Kind::Fighter { d.range(0.18, 0.28) } else { d.range(0.08, 0.18) };
    let tail_len = lf * d.range(0.2, 0.35);
    let tail_up = rf * d.range(0.2, 0.7);
    let oval = d.range(1.0, 1.12);
    let mut a = Assembly::new();

    // Fuselage, nose tip to tail end.
    let (x_nose, x_tail) = (0.5 * lf, -0.5 * lf);
    let x_tail0 = x_tail + tail_len;
    let mut rings = Vec::new();
    for s in [0.03f32, 0.12, 0.3, 0.55, 0.8, 1.0] {
        let r = if kind == Kind::Fighter { rf * s.powf(0.8) } else { rf * (1.0 - (1.0 - s) * (1.0 - s)).sqrt() };
        let y = -0.15 * rf * (1.0 - s);
        rings.push(ring_yz([x_nose - (1.0 - s) * nose_len, y, 0.0], oval * r, r, 16));
    }
    let tail_y = |s: f32| tail_up * s.powf(1.5);
    for s in [0.0f32, 0.35, 0.7, 1.0] {
        let r = rf * (1.0 - 0.82 * s);
        rings.push(ring_yz([x_tail0 - s * tail_len, tail_y(s), 0.0], oval * r, r, 16));
    }
    rings.reverse(); // tail first, so that stations go along +x
    a.add(loft(&rings)?);

    // Wings.
    let high_wing = kind == Kind::Prop && d.chance(0.7);
    let wing_y = match kind {
        Kind::Fighter => 0.0,
        _ if high_wing => 0.8 * rf,
        _ => -0.55 * rf,
    };
    let (span, chord, taper, sweep, dihedral) = match kind {
        Kind::Airliner => {
            (d.range(0.85, 1.2), d.range(0.14, 0.22), d.range(0.25, 0.45), d.range(22.0, 38.0), d.range(3.0, 7.0))
        }
        Kind::Fighter => {
            (d.range(0.45, 0.7), d.range(0.3, 0.45), d.range(0.08, 0.25), d.range(38.0, 60.0), d.range(-6.0, 0.0))
        }
        Kind::Prop => {
            let dihedral = if high_wing { d.range(0.0, 3.0) } else { d.range(4.0, 7.0) };
            (d.range(1.0, 1.35), d.range(0.12, 0.17), d.range(0.5, 1.0), d.range(0.0, 6.0), dihedral)
        }
        Kind::Bizjet => {
            (d.range(0.8, 1.05), d.range(0.12, 0.18), d.range(0.3, 0.5), d.range(18.0, 32.0), d.range(2.0, 5.0))
        }
    };
    let x_le = match kind {
        Kind::Fighter => d.range(-0.1, 0.05),
        _ => d.range(0.02, 0.15),
    }
    .max(x_tail + chord + 0.02);
    let wing = Surface {
        le0: [x_le, wing_y],
        chord0: chord,
        taper,
        sweep_deg: sweep,
        dihedral_deg: dihedral,
        thickness: d.range(0.09, 0.14),
        z0: 0.3 * rf,
        z1: 0.5 * span,
    };
    a.add_pair(wing.mesh()?);
    let mut desc = vec![format!(
        "airplane: {kind:?}, fuselage r {rf:.3}, wing span {span:.2} chord {chord:.2} taper {taper:.2} sweep {sweep:.0} dihedral {dihedral:.1}{}",
        if high_wing { " high" } else { "" }
    )
    .to_lowercase()];
    if kind == Kind::Airliner && d.chance(0.4) {
        let (le, c) = wing.at(wing.z1);
        let winglet = fin(le[0] - 0.2 * c, 0.7 * c, 0.5, 35.0, le[1], 0.06 * span, 0.1)?;
        a.add_pair(mapped(&winglet, |p| [p[0], p[1], p[2] + wing.z1 - 0.003]));
        desc.push("winglets".into());
    }

    // Tail proportions (drawn before the engines, which stay below the fin's top).
    let tail = match kind {
        Kind::Airliner => d.pick(&[(Tail::Conventional, 0.75), (Tail::T, 0.25)]),
        Kind::Fighter => d.pick(&[(Tail::TwinFin, 0.6), (Tail::Conventional, 0.4)]),
        Kind::Prop => d.pick(&[(Tail::Conventional, 0.6), (Tail::T, 0.2), (Tail::V, 0.2)]),
        Kind::Bizjet => Tail::T,
    };
    let hf = lf * if kind == Kind::Fighter { d.range(0.08, 0.13) } else { d.range(0.1, 0.18) };
    let cf = lf * d.range(0.12, 0.2);
    let taper_f = d.range(0.3, 0.7);
    let sweep_f = if kind == Kind::Prop { d.range(10.0, 35.0) } else { d.range(25.0, 50.0) };
    let fin_le = x_tail + cf + 0.01;
    let fin_y = tail_y(0.8) + 0.3 * rf;
    let stab_span = span * if kind == Kind::Fighter { d.range(0.5, 0.7) } else { d.range(0.3, 0.45) };
    let ch = lf * if kind == Kind::Fighter { d.range(0.12, 0.18) } else { d.range(0.07, 0.12) };
    let stab_sweep = if kind == Kind::Prop { d.range(0.0, 10.0) } else { sweep + 5.0 };
    let stab = |le: [f32; 2], z0: f32| Surface {
        le0: le,
        chord0: ch,
        taper: 0.55,
        sweep_deg: stab_sweep,
        dihedral_deg: 3.0,
        thickness: 0.1,
        z0,
        z1: 0.5 * stab_span,
    };
    // The lowest the tail reaches up (V and twin fins are canted by up to 45 degrees).
    let tail_top = fin_y - 0.3 * rf + 0.7 * hf;

    // Engines.
    match kind {
        Kind::Airliner => {
            let per_side = d.pick(&[(1usize, 0.7), (2, 0.3)]);
            let re = rf * d.range(0.4, 0.65);
            let len = re * d.range(3.0, 4.5);
            let fractions: &[f32] = if per_side == 1 { &[0.35] } else { &[0.3, 0.62] };
            for &f in fractions {
                let z = wing.z0 + f * (wing.z1 - wing.z0);
                let (le, c) = wing.at(z);
                let (front, y) = (le[0] + 0.4 * len, le[1] - re - 0.01);
                a.add_pair(rod([front - len, y, z], [front, y, z], 0.75 * re, re, 14)?);
                a.add_pair(cuboid([le[0] - 0.2 * c, y + 0.5 * re, z], [0.3 * c, 0.5 * re + 0.01, 0.15 * re])?);
            }
            desc.push(format!("{} engines", 2 * per_side));
        }
        Kind::Bizjet => {
            let re = rf * d.range(0.45, 0.65);
            let len = re * d.range(3.0, 4.0);
            let x = x_tail0 - 0.1 * tail_len;
            let (y, z) = (tail_y(0.1) + 0.4 * rf, rf + 1.2 * re);
            a.add_pair(rod([x - len, y, z], [x, y, z], 0.8 * re, re, 14)?);
            a.add_pair(cuboid([x - 0.5 * len, y, 0.5 * z], [0.3 * len, 0.2 * re, 0.5 * z])?);
            desc.push("rear engines".into());
        }
        Kind::Prop => {
            let prop_r = rf * d.range(1.2, 1.8);
            if d.chance(0.5) {
                let z = wing.z0 + 0.3 * (wing.z1 - wing.z0);
                let (le, c) = wing.at(z);
                let re = 0.6 * rf;
                let y = le[1] - if high_wing { 0.8 } else { 0.3 } * re; // hung under a high wing
                let prop_r = prop_r.min(0.9 * (tail_top - y));
                let front = le[0] + 0.35 * c;
                a.add_pair(rod([front - 1.1 * c, y, z], [front, y, z], 0.6 * re, re, 12)?);
                a.add_pair(rod([front, y, z], [front + 0.5 * re, y, z], 0.7 * re, 0.15 * re, 12)?);
                a.add_pair(cuboid([front + 0.1 * re, y, z], [0.006, prop_r, 0.015])?);
                desc.push("twin propellers".into());
            } else {
                a.add(rod(
                    [x_nose - 0.01, -0.15 * rf * 0.97, 0.0],
                    [x_nose + 0.05, -0.15 * rf * 0.97, 0.0],
                    0.35 * rf,
                    0.06 * rf,
                    12,
                )?);
                let prop_r = prop_r.min(0.9 * tail_top);
                a.add(cuboid([x_nose + 0.015, 0.0, 0.0], [0.006, prop_r, 0.02])?);
                desc.push("nose propeller".into());
            }
        }
        Kind::Fighter => {
            a.add(rod([x_tail - 0.04, tail_y(1.0), 0.0], [x_tail + 0.02, tail_y(1.0), 0.0], 0.55 * rf, 0.6 * rf, 14)?);
            a.add_pair(cuboid([0.1 * lf, -0.1 * rf, 0.95 * rf], [0.12 * lf, 0.45 * rf, 0.35 * rf])?);
            desc.push("intakes".into());
        }
    }

    // Tail.
    let tail_x = x_tail + ch + 0.02;
    match tail {
        Tail::Conventional => {
            a.add(fin(fin_le, cf, taper_f, sweep_f, fin_y, hf, 0.1)?);
            a.add_pair(stab([tail_x, tail_y(0.85)], 0.2 * rf).mesh()?);
        }
        Tail::T => {
            a.add(fin(fin_le, cf, taper_f, sweep_f, fin_y, hf, 0.12)?);
            let top_le = fin_le - hf * sweep_f.to_radians().tan();
            a.add_pair(stab([top_le + 0.2 * ch, fin_y + 0.95 * hf], 0.005).mesh()?);
        }
        Tail::TwinFin => {
            a.add_pair(stab([tail_x, tail_y(0.85)], 0.2 * rf).mesh()?);
            let cant = d.range(10.0, 25.0);
            let z = 0.35 * stab_span;
            let one = rotate_x(
                &fin(fin_le, cf, taper_f, sweep_f, fin_y - 0.3 * rf, hf, 0.08)?,
                cant.to_radians(),
                [0.0, fin_y, 0.0],
            );
            a.add_pair(mapped(&one, |p| [p[0], p[1], p[2] + z]));
        }
        Tail::V => {
            let cant = d.range(35.0, 45.0);
            let one = fin(fin_le, cf, taper_f, sweep_f, fin_y - 0.3 * rf, 1.1 * hf, 0.1)?;
            a.add_pair(rotate_x(&one, cant.to_radians(), [0.0, fin_y - 0.3 * rf, 0.0]));
        }
    }
    desc.push(
        match tail {
            Tail::Conventional => "conventional tail",
            Tail::T => "T-tail",
            Tail::TwinFin => "twin fins",
            Tail::V => "V-tail",
        }
        .into(),
    );
    let palette: &[[u8; 3]] = match kind {
        Kind::Fighter => &[[120, 125, 130], [95, 105, 85], [150, 155, 160]],
        Kind::Prop => &[[235, 235, 230], [220, 190, 60], [190, 40, 35], [60, 90, 160]],
        _ => &[[235, 235, 238], [200, 205, 210], [170, 190, 215], [225, 225, 215]],
    };
    let color = d.color(palette, 10.0);
    a.finish(color, desc.join(", "))
}
