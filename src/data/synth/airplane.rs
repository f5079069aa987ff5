//! Airplanes: a lofted fuselage with nose and upswept tail cone, tapered swept wings,
//! engines (under the wings, on the rear fuselage, propellers or none) and a conventional,
//! T, twin-fin or V tail. Fuselage length 1 before normalisation; the nose points to +X.

use std::ops::Range;

use super::SynthShape;
use super::assembly::Assembly;
use super::dice::Dice;
use super::params::{Chance, Palette, Row, kind_table, list_table, params, rows_of};
use super::parts::{airfoil_xy, airfoil_xz, loft, mapped, ring_yz, rod, rotate_x};
use crate::Result;
use crate::geometry::TriMesh;
use crate::geometry::primitives::cuboid;

/// The kind of airplane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// An airliner (engines under the wings).
    Airliner,
    /// A fighter jet.
    Fighter,
    /// A propeller plane.
    Prop,
    /// A business jet (engines on the rear fuselage).
    Bizjet,
}

/// The tail's layout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tail {
    /// A fin, with the tailplane on the fuselage.
    Conventional,
    /// A T-tail: the tailplane on top of the fin.
    T,
    /// Two canted fins over the tailplane.
    TwinFin,
    /// A V-tail: two canted fins and no tailplane.
    V,
}

params! {
    /// An airplane's parameters shared by all kinds (fuselage length 1).
    pub struct AirplaneParams {
        /// Kind, by weight.
        pub kind: [(Kind, f32); 4],
        /// Tail cone length, as a fraction of the fuselage length.
        pub tail_cone: Range<f32>,
        /// Rise of the tail cone's end, as a fraction of the fuselage radius.
        pub tail_rise: Range<f32>,
        /// Fuselage width over height.
        pub oval: Range<f32>,
        /// Wing thickness at the root, as a fraction of the chord.
        pub wing_thickness: Range<f32>,
        /// Fin root chord, as a fraction of the fuselage length.
        pub fin_chord: Range<f32>,
        /// Fin tip chord over root chord.
        pub fin_taper: Range<f32>,
        /// Outward cant of twin fins, degrees.
        pub twin_fin_cant: Range<f32>,
        /// Cant of the halves of a V-tail from the vertical, degrees.
        pub v_tail_cant: Range<f32>,
        /// Airliner engines.
        pub airliner_engines: AirlinerEngines,
        /// Business jet engines.
        pub bizjet_engines: BizjetEngines,
        /// Propellers of propeller planes.
        pub propellers: Propellers,
    }
}

params! {
    /// An airliner's nacelles under the wings, on pylons.
    pub struct AirlinerEngines {
        /// Nacelles per wing, by weight.
        pub per_wing: [(usize, f32); 2],
        /// Nacelle radius, as a fraction of the fuselage radius.
        pub radius: Range<f32>,
        /// Nacelle length, in nacelle radii.
        pub length: Range<f32>,
    }
}

params! {
    /// A business jet's two nacelles on the rear fuselage.
    pub struct BizjetEngines {
        /// Nacelle radius, as a fraction of the fuselage radius.
        pub radius: Range<f32>,
        /// Nacelle length, in nacelle radii.
        pub length: Range<f32>,
    }
}

params! {
    /// A propeller plane's propellers: one on the nose, or two on wing nacelles with spinners.
    /// Their tips stay below the top of the tail.
    pub struct Propellers {
        /// Propeller radius, as a multiple of the fuselage radius.
        pub radius: Range<f32>,
        /// Probability of two wing nacelles (else a nose propeller).
        pub twin_chance: Chance,
    }
}

params! {
    /// Ranges of one kind of airplane (lengths as fractions of the fuselage length).
    pub struct KindSpec {
        /// Fuselage radius.
        pub fuselage_radius: Range<f32>,
        /// Nose length (a fighter's is pointed).
        pub nose: Range<f32>,
        /// Probability of a high wing (else low; fighters have a mid wing).
        pub high_wing: Option<Chance>,
        /// Dihedral of a high wing, degrees.
        pub high_wing_dihedral: Option<Range<f32>>,
        /// Wing span.
        pub wing_span: Range<f32>,
        /// Wing root chord.
        pub wing_chord: Range<f32>,
        /// Wing tip chord over root chord.
        pub wing_taper: Range<f32>,
        /// Leading-edge sweep, degrees.
        pub wing_sweep: Range<f32>,
        /// Dihedral, degrees.
        pub wing_dihedral: Range<f32>,
        /// x of the wing root's leading edge (the fuselage's middle at 0).
        pub wing_position: Range<f32>,
        /// Probability of winglets.
        pub winglet_chance: Option<Chance>,
        /// Tail layout, by weight.
        pub tail: &'static [(Tail, f32)],
        /// Fin height.
        pub fin_height: Range<f32>,
        /// Fin sweep, degrees.
        pub fin_sweep: Range<f32>,
        /// Horizontal stabiliser span, as a fraction of the wing span.
        pub stabiliser_span: Range<f32>,
        /// Horizontal stabiliser chord.
        pub stabiliser_chord: Range<f32>,
        /// Horizontal stabiliser sweep, degrees (without one: the wing's sweep + 5).
        pub stabiliser_sweep: Option<Range<f32>>,
        /// Colours.
        pub palette: Palette,
    }
}

/// The airplanes' shared table.
pub const AIRPLANE: AirplaneParams = AirplaneParams {
    kind: [(Kind::Airliner, 0.4), (Kind::Fighter, 0.2), (Kind::Prop, 0.2), (Kind::Bizjet, 0.2)],
    tail_cone: 0.2..0.35,
    tail_rise: 0.2..0.7,
    oval: 1.0..1.12,
    wing_thickness: 0.09..0.14,
    fin_chord: 0.12..0.2,
    fin_taper: 0.3..0.7,
    twin_fin_cant: 10.0..25.0,
    v_tail_cant: 35.0..45.0,
    airliner_engines: AirlinerEngines { per_wing: [(1, 0.7), (2, 0.3)], radius: 0.4..0.65, length: 3.0..4.5 },
    bizjet_engines: BizjetEngines { radius: 0.45..0.65, length: 3.0..4.0 },
    propellers: Propellers { radius: 1.2..1.8, twin_chance: Chance(0.5) },
};

const JET_COLORS: &[[u8; 3]] = &[[235, 235, 238], [200, 205, 210], [170, 190, 215], [225, 225, 215]];

/// The kinds' tables, in the order of [`Kind`].
#[rustfmt::skip]
pub const KINDS: [(Kind, KindSpec); 4] = [
    (Kind::Airliner, KindSpec {
        fuselage_radius: 0.045..0.065, nose: 0.08..0.18, high_wing: None, high_wing_dihedral: None,
        wing_span: 0.85..1.2, wing_chord: 0.14..0.22, wing_taper: 0.25..0.45, wing_sweep: 22.0..38.0,
        wing_dihedral: 3.0..7.0, wing_position: 0.02..0.15, winglet_chance: Some(Chance(0.4)),
        tail: &[(Tail::Conventional, 0.75), (Tail::T, 0.25)],
        fin_height: 0.1..0.18, fin_sweep: 25.0..50.0,
        stabiliser_span: 0.3..0.45, stabiliser_chord: 0.07..0.12, stabiliser_sweep: None,
        palette: Palette { colors: JET_COLORS, jitter: 10.0 },
    }),
    (Kind::Fighter, KindSpec {
        fuselage_radius: 0.04..0.06, nose: 0.18..0.28, high_wing: None, high_wing_dihedral: None,
        wing_span: 0.45..0.7, wing_chord: 0.3..0.45, wing_taper: 0.08..0.25, wing_sweep: 38.0..60.0,
        wing_dihedral: -6.0..0.0, wing_position: -0.1..0.05, winglet_chance: None,
        tail: &[(Tail::TwinFin, 0.6), (Tail::Conventional, 0.4)],
        fin_height: 0.08..0.13, fin_sweep: 25.0..50.0,
        stabiliser_span: 0.5..0.7, stabiliser_chord: 0.12..0.18, stabiliser_sweep: None,
        palette: Palette { colors: &[[120, 125, 130], [95, 105, 85], [150, 155, 160]], jitter: 10.0 },
    }),
    (Kind::Prop, KindSpec {
        fuselage_radius: 0.045..0.07, nose: 0.08..0.18,
        high_wing: Some(Chance(0.7)), high_wing_dihedral: Some(0.0..3.0),
        wing_span: 1.0..1.35, wing_chord: 0.12..0.17, wing_taper: 0.5..1.0, wing_sweep: 0.0..6.0,
        wing_dihedral: 4.0..7.0, wing_position: 0.02..0.15, winglet_chance: None,
        tail: &[(Tail::Conventional, 0.6), (Tail::T, 0.2), (Tail::V, 0.2)],
        fin_height: 0.1..0.18, fin_sweep: 10.0..35.0,
        stabiliser_span: 0.3..0.45, stabiliser_chord: 0.07..0.12, stabiliser_sweep: Some(0.0..10.0),
        palette: Palette { colors: &[[235, 235, 230], [220, 190, 60], [190, 40, 35], [60, 90, 160]], jitter: 10.0 },
    }),
    (Kind::Bizjet, KindSpec {
        fuselage_radius: 0.04..0.055, nose: 0.08..0.18, high_wing: None, high_wing_dihedral: None,
        wing_span: 0.8..1.05, wing_chord: 0.12..0.18, wing_taper: 0.3..0.5, wing_sweep: 18.0..32.0,
        wing_dihedral: 2.0..5.0, wing_position: 0.02..0.15, winglet_chance: None,
        tail: &[(Tail::T, 1.0)],
        fin_height: 0.1..0.18, fin_sweep: 25.0..50.0,
        stabiliser_span: 0.3..0.45, stabiliser_chord: 0.07..0.12, stabiliser_sweep: None,
        palette: Palette { colors: JET_COLORS, jitter: 10.0 },
    }),
];

impl Kind {
    fn spec(self) -> &'static KindSpec {
        &KINDS[self as usize].1
    }
}

/// The airplanes' tables as datasets/README.md shows them: the shared one, then one column
/// per kind.
pub fn readme_table() -> String {
    let kinds: Vec<(String, Vec<Row>)> =
        KINDS.iter().map(|(kind, spec)| (format!("{kind:?}").to_lowercase(), rows_of(spec))).collect();
    format!("{}\n{}", list_table(&rows_of(&AIRPLANE)), kind_table(&kinds))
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

/// Fuselage length.
const LF: f32 = 1.0;
/// x of the nose tip and of the tail's end.
const X_NOSE: f32 = 0.5 * LF;
const X_TAIL: f32 = -0.5 * LF;

/// The fuselage as drawn: radius, tail cone length and rise.
struct Fuselage {
    rf: f32,
    tail_len: f32,
    tail_up: f32,
}

impl Fuselage {
    /// Height of the tail cone's axis, `s` from its start (0) to its end (1).
    fn tail_y(&self, s: f32) -> f32 {
        self.tail_up * s.powf(1.5)
    }

    /// Where the tail cone starts.
    fn x_tail0(&self) -> f32 {
        X_TAIL + self.tail_len
    }
}

/// The wing as drawn.
struct Wing {
    surface: Surface,
    span: f32,
    sweep: f32,
    high: bool,
}

/// The tail's proportions as drawn: fin height, root chord, taper, sweep, root leading edge
/// and height; stabiliser span, chord and sweep.
struct TailSize {
    hf: f32,
    cf: f32,
    taper_f: f32,
    sweep_f: f32,
    fin_le: f32,
    fin_y: f32,
    stab_span: f32,
    ch: f32,
    stab_sweep: f32,
}

impl TailSize {
    /// A horizontal stabiliser from `z0`, its root's leading edge at `le`.
    fn stab(&self, le: [f32; 2], z0: f32) -> Surface {
        Surface {
            le0: le,
            chord0: self.ch,
            taper: 0.55,
            sweep_deg: self.stab_sweep,
            dihedral_deg: 3.0,
            thickness: 0.1,
            z0,
            z1: 0.5 * self.stab_span,
        }
    }

    /// The lowest the tail reaches up (V and twin fins are canted by up to 45 degrees).
    fn top(&self, rf: f32) -> f32 {
        self.fin_y - 0.3 * rf + 0.7 * self.hf
    }

    fn fin(&self, y0: f32, height: f32, t: f32) -> Result<TriMesh> {
        fin(self.fin_le, self.cf, self.taper_f, self.sweep_f, y0, height, t)
    }
}

/// Draws and builds one airplane.
pub fn build(d: &mut Dice) -> Result<SynthShape> {
    let p = &AIRPLANE;
    let kind = d.pick(&p.kind);
    let k = kind.spec();
    let mut a = Assembly::new();
    let f = fuselage(d, p, k, kind, &mut a)?;
    let (wing, summary) = wing(d, p, k, kind, &f)?;
    a.add_pair(wing.surface.mesh()?);
    let mut desc = vec![summary];
    if k.winglet_chance.is_some_and(|c| d.chance(c)) {
        let w = &wing.surface;
        let (le, c) = w.at(w.z1);
        let winglet = fin(le[0] - 0.2 * c, 0.7 * c, 0.5, 35.0, le[1], 0.06 * wing.span, 0.1)?;
        a.add_pair(mapped(&winglet, |p| [p[0], p[1], p[2] + w.z1 - 0.003]));
        desc.push("winglets".into());
    }

    // Tail proportions (drawn before the engines, which stay below the fin's top).
    // A single layout needs no draw.
    let tail = if let [(only, _)] = k.tail { *only } else { d.pick(k.tail) };
    let ts = tail_size(d, p, k, &f, &wing);
    let tail_top = ts.top(f.rf);
    desc.push(match kind {
        Kind::Airliner => airliner_engines(d, &p.airliner_engines, &f, &wing.surface, &mut a)?,
        Kind::Bizjet => bizjet_engines(d, &p.bizjet_engines, &f, &mut a)?,
        Kind::Prop => propellers(d, &p.propellers, &f, &wing, tail_top, &mut a)?,
        Kind::Fighter => {
            let (rf, y) = (f.rf, f.tail_y(1.0));
            a.add(rod([X_TAIL - 0.04, y, 0.0], [X_TAIL + 0.02, y, 0.0], 0.55 * rf, 0.6 * rf, 14)?);
            a.add_pair(cuboid([0.1 * LF, -0.1 * rf, 0.95 * rf], [0.12 * LF, 0.45 * rf, 0.35 * rf])?);
            "intakes".into()
        }
    });
    tail_surfaces(d, p, tail, &ts, &f, &mut a)?;
    desc.push(
        match tail {
            Tail::Conventional => "conventional tail",
            Tail::T => "T-tail",
            Tail::TwinFin => "twin fins",
            Tail::V => "V-tail",
        }
        .into(),
    );
    let color = d.color(&k.palette);
    a.finish(color, desc.join(", "))
}

/// The fuselage, nose tip to tail end.
fn fuselage(d: &mut Dice, p: &AirplaneParams, k: &KindSpec, kind: Kind, a: &mut Assembly) -> Result<Fuselage> {
    let rf = d.draw(&k.fuselage_radius);
    let nose_len = LF * d.draw(&k.nose);
    let tail_len = LF * d.draw(&p.tail_cone);
    let tail_up = rf * d.draw(&p.tail_rise);
    let oval = d.draw(&p.oval);
    let f = Fuselage { rf, tail_len, tail_up };
    let mut rings = Vec::new();
    for s in [0.03f32, 0.12, 0.3, 0.55, 0.8, 1.0] {
        let r = if kind == Kind::Fighter { rf * s.powf(0.8) } else { rf * (1.0 - (1.0 - s) * (1.0 - s)).sqrt() };
        let y = -0.15 * rf * (1.0 - s);
        rings.push(ring_yz([X_NOSE - (1.0 - s) * nose_len, y, 0.0], oval * r, r, 16));
    }
    for s in [0.0f32, 0.35, 0.7, 1.0] {
        let r = rf * (1.0 - 0.82 * s);
        rings.push(ring_yz([f.x_tail0() - s * tail_len, f.tail_y(s), 0.0], oval * r, r, 16));
    }
    rings.reverse(); // tail first, so that stations go along +x
    a.add(loft(&rings)?);
    Ok(f)
}

/// The wing and the summary line of the airplane.
fn wing(d: &mut Dice, p: &AirplaneParams, k: &KindSpec, kind: Kind, f: &Fuselage) -> Result<(Wing, String)> {
    let rf = f.rf;
    let high_wing = k.high_wing.is_some_and(|c| d.chance(c));
    let wing_y = match kind {
        Kind::Fighter => 0.0,
        _ if high_wing => 0.8 * rf,
        _ => -0.55 * rf,
    };
    // A kind that may have a high wing draws its dihedral first.
    let early_dihedral = k.high_wing.map(|_| match (&k.high_wing_dihedral, high_wing) {
        (Some(high), true) => d.draw(high),
        _ => d.draw(&k.wing_dihedral),
    });
    let span = d.draw(&k.wing_span);
    let chord = d.draw(&k.wing_chord);
    let taper = d.draw(&k.wing_taper);
    let sweep = d.draw(&k.wing_sweep);
    let dihedral = match early_dihedral {
        Some(v) => v,
        None => d.draw(&k.wing_dihedral),
    };
    let x_le = d.draw(&k.wing_position).max(X_TAIL + chord + 0.02);
    let surface = Surface {
        le0: [x_le, wing_y],
        chord0: chord,
        taper,
        sweep_deg: sweep,
        dihedral_deg: dihedral,
        thickness: d.draw(&p.wing_thickness),
        z0: 0.3 * rf,
        z1: 0.5 * span,
    };
    let summary = format!(
        "airplane: {kind:?}, fuselage r {rf:.3}, wing span {span:.2} chord {chord:.2} taper {taper:.2} sweep {sweep:.0} dihedral {dihedral:.1}{}",
        if high_wing { " high" } else { "" }
    )
    .to_lowercase();
    Ok((Wing { surface, span, sweep, high: high_wing }, summary))
}

fn tail_size(d: &mut Dice, p: &AirplaneParams, k: &KindSpec, f: &Fuselage, wing: &Wing) -> TailSize {
    let hf = LF * d.draw(&k.fin_height);
    let cf = LF * d.draw(&p.fin_chord);
    let taper_f = d.draw(&p.fin_taper);
    let sweep_f = d.draw(&k.fin_sweep);
    let fin_le = X_TAIL + cf + 0.01;
    let fin_y = f.tail_y(0.8) + 0.3 * f.rf;
    let stab_span = wing.span * d.draw(&k.stabiliser_span);
    let ch = LF * d.draw(&k.stabiliser_chord);
    let stab_sweep = match &k.stabiliser_sweep {
        Some(r) => d.draw(r),
        None => wing.sweep + 5.0,
    };
    TailSize { hf, cf, taper_f, sweep_f, fin_le, fin_y, stab_span, ch, stab_sweep }
}

/// One or two nacelles under each wing, on pylons.
fn airliner_engines(
    d: &mut Dice,
    p: &AirlinerEngines,
    f: &Fuselage,
    wing: &Surface,
    a: &mut Assembly,
) -> Result<String> {
    let per_side = d.pick(&p.per_wing);
    let re = f.rf * d.draw(&p.radius);
    let len = re * d.draw(&p.length);
    let fractions: &[f32] = if per_side == 1 { &[0.35] } else { &[0.3, 0.62] };
    for &frac in fractions {
        let z = wing.z0 + frac * (wing.z1 - wing.z0);
        let (le, c) = wing.at(z);
        let (front, y) = (le[0] + 0.4 * len, le[1] - re - 0.01);
        a.add_pair(rod([front - len, y, z], [front, y, z], 0.75 * re, re, 14)?);
        a.add_pair(cuboid([le[0] - 0.2 * c, y + 0.5 * re, z], [0.3 * c, 0.5 * re + 0.01, 0.15 * re])?);
    }
    Ok(format!("{} engines", 2 * per_side))
}

/// Two nacelles on the rear fuselage.
fn bizjet_engines(d: &mut Dice, p: &BizjetEngines, f: &Fuselage, a: &mut Assembly) -> Result<String> {
    let rf = f.rf;
    let re = rf * d.draw(&p.radius);
    let len = re * d.draw(&p.length);
    let x = f.x_tail0() - 0.1 * f.tail_len;
    let (y, z) = (f.tail_y(0.1) + 0.4 * rf, rf + 1.2 * re);
    a.add_pair(rod([x - len, y, z], [x, y, z], 0.8 * re, re, 14)?);
    a.add_pair(cuboid([x - 0.5 * len, y, 0.5 * z], [0.3 * len, 0.2 * re, 0.5 * z])?);
    Ok("rear engines".into())
}

/// Two wing nacelles with spinners and propellers, or one nose propeller; the tips stay
/// below `tail_top`.
fn propellers(
    d: &mut Dice,
    p: &Propellers,
    f: &Fuselage,
    wing: &Wing,
    tail_top: f32,
    a: &mut Assembly,
) -> Result<String> {
    let rf = f.rf;
    let prop_r = rf * d.draw(&p.radius);
    if d.chance(p.twin_chance) {
        let w = &wing.surface;
        let z = w.z0 + 0.3 * (w.z1 - w.z0);
        let (le, c) = w.at(z);
        let re = 0.6 * rf;
        let y = le[1] - if wing.high { 0.8 } else { 0.3 } * re; // hung under a high wing
        let prop_r = prop_r.min(0.9 * (tail_top - y));
        let front = le[0] + 0.35 * c;
        a.add_pair(rod([front - 1.1 * c, y, z], [front, y, z], 0.6 * re, re, 12)?);
        a.add_pair(rod([front, y, z], [front + 0.5 * re, y, z], 0.7 * re, 0.15 * re, 12)?);
        a.add_pair(cuboid([front + 0.1 * re, y, z], [0.006, prop_r, 0.015])?);
        Ok("twin propellers".into())
    } else {
        let y = -0.15 * rf * 0.97;
        a.add(rod([X_NOSE - 0.01, y, 0.0], [X_NOSE + 0.05, y, 0.0], 0.35 * rf, 0.06 * rf, 12)?);
        let prop_r = prop_r.min(0.9 * tail_top);
        a.add(cuboid([X_NOSE + 0.015, 0.0, 0.0], [0.006, prop_r, 0.02])?);
        Ok("nose propeller".into())
    }
}

fn tail_surfaces(
    d: &mut Dice,
    p: &AirplaneParams,
    tail: Tail,
    t: &TailSize,
    f: &Fuselage,
    a: &mut Assembly,
) -> Result<()> {
    let rf = f.rf;
    let tail_x = X_TAIL + t.ch + 0.02;
    match tail {
        Tail::Conventional => {
            a.add(t.fin(t.fin_y, t.hf, 0.1)?);
            a.add_pair(t.stab([tail_x, f.tail_y(0.85)], 0.2 * rf).mesh()?);
        }
        Tail::T => {
            a.add(t.fin(t.fin_y, t.hf, 0.12)?);
            let top_le = t.fin_le - t.hf * t.sweep_f.to_radians().tan();
            a.add_pair(t.stab([top_le + 0.2 * t.ch, t.fin_y + 0.95 * t.hf], 0.005).mesh()?);
        }
        Tail::TwinFin => {
            a.add_pair(t.stab([tail_x, f.tail_y(0.85)], 0.2 * rf).mesh()?);
            let cant = d.draw(&p.twin_fin_cant);
            let z = 0.35 * t.stab_span;
            let one = rotate_x(&t.fin(t.fin_y - 0.3 * rf, t.hf, 0.08)?, cant.to_radians(), [0.0, t.fin_y, 0.0]);
            a.add_pair(mapped(&one, |p| [p[0], p[1], p[2] + z]));
        }
        Tail::V => {
            let cant = d.draw(&p.v_tail_cant);
            let one = t.fin(t.fin_y - 0.3 * rf, 1.1 * t.hf, 0.1)?;
            a.add_pair(rotate_x(&one, cant.to_radians(), [0.0, t.fin_y - 0.3 * rf, 0.0]));
        }
    }
    Ok(())
}
