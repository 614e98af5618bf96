//! Generators of the flying vehicles: airplane and rocket.
//!
//! Axes and labels as in `objects`: +Y up, the front towards +Z, local (1-based) part labels.

use std::f64::consts::{FRAC_PI_2, TAU};

use langshape_geometry::Rng;

use super::objects::{chance, count};
use super::prim::{Builder, Place, V3, aabox, extrude, frustum, lathe, refine, refine_loop, v3};

/// An airliner: fuselage, swept wings, tail fin and stabilisers, and wing engines.
pub(super) fn airplane(b: &mut Builder, r: &mut Rng) {
    let body = fuselage(b, r);
    let wing = wings(b, r, &body);
    tail(b, r, &body, &wing);
    engines(b, r, &body, &wing);
}

/// The fuselage's size, which every other part of the airplane is placed from (model units,
/// the nose towards +z).
#[derive(Clone, Copy)]
struct Fuselage {
    /// Nose-to-tail length.
    len: f64,
    /// Radius of the constant section.
    rf: f64,
    /// Where the tail ends.
    tail_z: f64,
}

impl Fuselage {
    /// How far the tail cone has risen at `z`: nothing ahead of the last 30% of the length,
    /// rising quadratically towards the tail, as airliner tails do.
    fn rise(&self, z: f64) -> f64 {
        let rise_len = 0.3 * self.len;
        let s = ((self.tail_z + rise_len - z) / rise_len).clamp(0.0, 1.0);
        0.6 * self.rf * s * s
    }
}

/// The main wing's planform, which the tailplane is sized from and the engines hang under
/// (model units).
#[derive(Clone, Copy)]
struct Wing {
    /// Height of the wing root's mid-plane.
    wing_y: f64,
    /// Where the root's leading edge is along z.
    zw: f64,
    /// Root chord.
    cr: f64,
    /// Half span, root to tip.
    span: f64,
    /// How far the tip's leading edge lies behind the root's.
    sweep_back: f64,
    /// Half thickness.
    thick: f64,
    /// Rise per unit of span.
    dihedral: f64,
}

/// Lathes the fuselage (label `BODY`) with its rising tail cone; draws its length, radius
/// and nose share.
fn fuselage(b: &mut Builder, r: &mut Rng) -> Fuselage {
    const BODY: u8 = 1;
    let len = r.range(3.0, 4.0);
    let rf = len * r.range(0.045, 0.065);
    let nose = r.range(0.08, 0.14);
    let rows = 48;
    let profile: Vec<[f64; 2]> = (0..=rows)
        .map(|i| {
            let t = i as f64 / rows as f64;
            let shape = if t < 0.3 {
                0.3 + 0.7 * (FRAC_PI_2 * t / 0.3).sin()
            } else if t > 1.0 - nose {
                (1.0 - ((t - 1.0 + nose) / nose).powi(2)).max(0.0).sqrt()
            } else {
                1.0
            };
            [rf * shape, len * t]
        })
        .collect();
    let body = Fuselage {
        len,
        rf,
        tail_z: -0.5 * len,
    };
    let mark = b.mark();
    lathe(
        b.part(BODY),
        &Place::forward(v3(0.0, 0.0, body.tail_z)),
        &profile,
        40,
    );
    b.deform_since(mark, |p| p + V3::y() * body.rise(p.z));
    body
}

/// Extrudes both wings (label `WING`), bent up by the dihedral; draws the planform.
fn wings(b: &mut Builder, r: &mut Rng, body: &Fuselage) -> Wing {
    const WING: u8 = 2;
    let Fuselage { len, rf, .. } = *body;
    let wing_y = r.range(-0.45, 0.3) * rf;
    let zw = r.range(0.05, 0.15) * len;
    let cr = len * r.range(0.14, 0.2);
    let ct = cr * r.range(0.25, 0.5);
    let span = len * r.range(0.4, 0.55);
    let sweep_back = span * r.range(0.15, 0.6);
    let thick = cr * 0.05;
    let dihedral = r.range(0.0, 0.1);
    for s in [-1.0, 1.0] {
        let outline = refine_loop(
            &[
                [0.0, zw],
                [s * span, zw - sweep_back],
                [s * span, zw - sweep_back - ct],
                [0.0, zw - cr],
            ],
            span / 12.0,
        );
        let mark = b.mark();
        extrude(
            b.part(WING),
            &Place::flat(v3(0.0, wing_y, 0.0)),
            &outline,
            -thick,
            thick,
            2,
        );
        b.deform_since(mark, |p| p + V3::y() * (p.x.abs() * dihedral));
    }
    Wing {
        wing_y,
        zw,
        cr,
        span,
        sweep_back,
        thick,
        dihedral,
    }
}

/// Extrudes the fin and the two stabilisers (label `TAIL`), the stabilisers on top of the fin
/// (a T-tail) a quarter of the time, else on the tail cone.
fn tail(b: &mut Builder, r: &mut Rng, body: &Fuselage, wing: &Wing) {
    const TAIL: u8 = 3;
    let Fuselage { len, rf, tail_z } = *body;
    let Wing {
        cr, span, thick, ..
    } = *wing;
    let fin_c = cr * r.range(0.6, 0.9);
    let fin_h = rf * r.range(2.0, 3.2);
    let fin_te = tail_z + 0.03 * len;
    let fin_le = fin_te + fin_c;
    let fin_y = body.rise(0.5 * (fin_te + fin_le)) + 0.2 * rf;
    let fin_sweep = fin_c * r.range(0.4, 0.8);
    let fin_tip = fin_c * r.range(0.35, 0.6);
    let fin = [
        [fin_te, fin_y],
        [fin_le, fin_y],
        [fin_le - fin_sweep, fin_y + fin_h],
        [fin_le - fin_sweep - fin_tip, fin_y + fin_h],
    ];
    let fin_t = fin_c * 0.05;
    extrude(
        b.part(TAIL),
        &Place::side(V3::zeros()),
        &fin,
        -fin_t,
        fin_t,
        2,
    );
    let t_tail = chance(r, 0.25);
    let hs = span * r.range(0.3, 0.4);
    let hc = cr * r.range(0.45, 0.6);
    let (stab_le, stab_y) = if t_tail {
        (
            fin_le - fin_sweep + 0.1 * fin_tip,
            fin_y + fin_h - 0.05 * rf,
        )
    } else {
        (fin_te + hc * 1.1, body.rise(fin_te + hc) + 0.1 * rf)
    };
    for s in [-1.0, 1.0] {
        let outline = [
            [0.0, stab_le],
            [s * hs, stab_le - 0.6 * hs],
            [s * hs, stab_le - 0.6 * hs - 0.5 * hc],
            [0.0, stab_le - hc],
        ];
        extrude(
            b.part(TAIL),
            &Place::flat(v3(0.0, stab_y, 0.0)),
            &outline,
            -0.6 * thick,
            0.6 * thick,
            2,
        );
    }
}

/// Lathes one or (30% of the time) two pairs of nacelles under the wings, each on a pylon
/// (label `ENGINE`).
fn engines(b: &mut Builder, r: &mut Rng, body: &Fuselage, wing: &Wing) {
    const ENGINE: u8 = 4;
    let rf = body.rf;
    let Wing {
        wing_y,
        zw,
        cr,
        span,
        sweep_back,
        thick,
        dihedral,
    } = *wing;
    let pairs = if chance(r, 0.3) { 2 } else { 1 };
    let rn = rf * r.range(0.32, 0.45);
    let ln = cr * r.range(0.55, 0.8);
    let nacelle = refine(
        &[
            [0.0, 0.0],
            [rn * 0.55, 0.0],
            [rn * 0.9, ln * 0.25],
            [rn, ln * 0.6],
            [rn, ln],
            [rn * 0.82, ln],
            [rn * 0.82, ln * 0.75],
            [0.0, ln * 0.75],
        ],
        ln / 10.0,
    );
    for k in 0..pairs {
        let frac = if pairs == 1 {
            r.range(0.28, 0.38)
        } else if k == 0 {
            0.28
        } else {
            0.55
        };
        let x = span * frac;
        let le = zw - sweep_back * frac;
        let wy = wing_y + x * dihedral - thick;
        let ny = wy - rn * 1.4;
        let front = le + ln * 0.35;
        for s in [-1.0, 1.0] {
            lathe(
                b.part(ENGINE),
                &Place::forward(v3(s * x, ny, front - ln)),
                &nacelle,
                32,
            );
            let pylon_h = 0.5 * (wy + thick - (ny + 0.5 * rn));
            aabox(
                b.part(ENGINE),
                v3(s * x, ny + 0.5 * rn + pylon_h, front - 0.5 * ln),
                v3(rn * 0.12, pylon_h, ln * 0.3),
                2,
            );
        }
    }
}

/// A rocket: a lathed body, fins and a nose cone.
pub(super) fn rocket(b: &mut Builder, r: &mut Rng) {
    const BODY: u8 = 1;
    const FIN: u8 = 2;
    const NOSE: u8 = 3;
    let rb = r.range(0.08, 0.13);
    let lb = r.range(0.7, 1.1);
    let ln = rb * r.range(2.0, 4.0);
    let body = refine(
        &[
            [0.0, 0.0],
            [rb * 0.85, 0.0],
            [rb, 0.1 * lb],
            [rb, lb],
            [0.0, lb],
        ],
        lb / 24.0,
    );
    lathe(b.part(BODY), &Place::at(V3::zeros()), &body, 48);
    let noz = rb * r.range(0.4, 0.8);
    frustum(
        b.part(BODY),
        v3(0.0, 0.01, 0.0),
        v3(0.0, -noz, 0.0),
        rb * 0.5,
        rb * 0.75,
        32,
    );

    let p = r.range(1.5, 2.5);
    let q = r.range(0.5, 0.8);
    let k = 24;
    let nose: Vec<[f64; 2]> = (0..=k)
        .map(|i| {
            let s = i as f64 / k as f64;
            [rb * (1.0 - s.powf(p)).max(0.0).powf(q), lb - 0.01 + ln * s]
        })
        .collect();
    lathe(b.part(NOSE), &Place::at(V3::zeros()), &nose, 48);

    let fins = count(r, 3, 4);
    let fc = lb * r.range(0.2, 0.35);
    let fs = rb * r.range(1.0, 2.2);
    let ft = fc * r.range(0.3, 0.7);
    let fsw = fc * r.range(0.2, 0.8);
    let yb = lb * r.range(-0.05, 0.05);
    let tip_te = yb - 0.4 * fsw;
    let outline = refine_loop(
        &[
            [rb * 0.7, yb],
            [rb + fs, tip_te],
            [rb + fs, tip_te + ft],
            [rb * 0.7, yb + fc],
        ],
        fc / 6.0,
    );
    let thick = r.range(0.006, 0.012);
    let phase = r.range(0.0, TAU);
    for i in 0..fins {
        let a = phase + TAU * i as f64 / fins as f64;
        let radial = v3(a.cos(), 0.0, a.sin());
        let place = Place::axes(V3::zeros(), radial, V3::y(), radial.cross(&V3::y()));
        extrude(b.part(FIN), &place, &outline, -thick, thick, 2);
    }
}
