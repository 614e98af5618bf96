//! Generators of the things carried or worn: mug, bag, cap and earphone.
//!
//! Axes and labels as in `objects`: +Y up, the front towards +Z, local (1-based) part labels.

use std::f64::consts::{FRAC_PI_2, PI};

use langshape_geometry::Rng;

use super::objects::{bezier, chance, count, spindle};
use super::prim::{
    Builder, Place, V3, aabox, arc, ellipsoid, extrude, lathe, refine, refine_loop, sweep, torus,
    v3,
};

/// A mug: a lathed body and a swept handle on its side.
pub(super) fn mug(b: &mut Builder, r: &mut Rng) {
    const HANDLE: u8 = 1;
    const BODY: u8 = 2;
    let radius = r.range(0.32, 0.5);
    let height = r.range(0.75, 1.25);
    let top = radius * r.range(0.9, 1.12);
    let wall = r.range(0.025, 0.045);
    let floor = r.range(0.04, 0.08);
    let outer_at = |y: f64| radius + (top - radius) * y / height;
    let profile = refine(
        &[
            [0.0, 0.0],
            [radius, 0.0],
            [top, height],
            [top - wall, height],
            [outer_at(floor) - wall, floor],
            [0.0, floor],
        ],
        height / 16.0,
    );
    lathe(b.part(BODY), &Place::at(V3::zeros()), &profile, 72);

    // A C-shaped handle whose ends sink into the wall, leaving a real hole.
    let end_angle = r.range(1.7, 1.95);
    let cy = height * r.range(0.45, 0.55);
    let hy = height * r.range(0.26, 0.36);
    let hx = radius * r.range(0.45, 0.75);
    let cx = outer_at(cy) - 0.5 * wall - hx * end_angle.cos();
    let path = arc(
        v3(cx, cy, 0.0),
        V3::x() * hx,
        V3::y() * hy,
        -end_angle,
        end_angle,
        48,
    );
    let thick = r.range(0.035, 0.055);
    let width = thick * r.range(1.0, 1.6);
    sweep(b.part(HANDLE), &path, false, 18, V3::z(), |_| {
        (width, thick)
    });
}

/// A bag: the body and one or two handles.
pub(super) fn bag(b: &mut Builder, r: &mut Rng) {
    const HANDLE: u8 = 1;
    const BODY: u8 = 2;
    let w0 = r.range(0.45, 0.6);
    let w1 = w0 * r.range(0.7, 1.0);
    let h = r.range(0.5, 0.8);
    let depth = r.range(0.15, 0.3);
    let bevel = h * r.range(0.05, 0.12);
    let outline = refine_loop(
        &[
            [-w0 + bevel, 0.0],
            [w0 - bevel, 0.0],
            [w0, bevel],
            [w1, h],
            [-w1, h],
            [-w0, bevel],
        ],
        0.03,
    );
    extrude(
        b.part(BODY),
        &Place::at(V3::zeros()),
        &outline,
        -0.5 * depth,
        0.5 * depth,
        8,
    );
    // A flap over the top front, part of the body as on ShapeNet bags.
    if chance(r, 0.5) {
        let flap_h = h * r.range(0.25, 0.45);
        aabox(
            b.part(BODY),
            v3(0.0, h - 0.5 * flap_h, 0.5 * depth),
            v3(w1 * 0.95, 0.5 * flap_h, 0.01),
            4,
        );
    }
    let handles = count(r, 1, 2);
    let span = w1 * r.range(0.35, 0.65);
    let rise = r.range(0.18, 0.4);
    let tube = r.range(0.019, 0.028);
    let flat = r.range(0.6, 1.0);
    for k in 0..handles {
        let z = if handles == 1 {
            0.0
        } else {
            depth * if k == 0 { -0.3 } else { 0.3 }
        };
        let path = arc(
            v3(0.0, h - tube, z),
            V3::x() * span,
            V3::y() * rise,
            0.0,
            PI,
            48,
        );
        sweep(b.part(HANDLE), &path, false, 14, V3::z(), |_| {
            (tube, tube * flat)
        });
    }
}

/// A cap: the crown panels and the peak.
pub(super) fn cap(b: &mut Builder, r: &mut Rng) {
    const PANEL: u8 = 1;
    const PEAK: u8 = 2;
    let radius = 0.5;
    let shell = r.range(0.012, 0.02);
    let crown_y = r.range(0.6, 0.95);
    let inner = radius - shell;
    let k = 24;
    let mut profile = Vec::with_capacity(2 * k + 2);
    // Down the inside from the inner pole, across the rim, up the outside to the outer pole.
    for i in 0..=k {
        let t = FRAC_PI_2 * (1.0 - i as f64 / k as f64);
        profile.push([inner * t.cos(), inner * t.sin()]);
    }
    for i in 0..=k {
        let t = FRAC_PI_2 * i as f64 / k as f64;
        profile.push([radius * t.cos(), radius * t.sin()]);
    }
    let crown = Place::at(V3::zeros()).scaled(v3(1.0, crown_y, 1.0));
    lathe(b.part(PANEL), &crown, &profile, 72);
    ellipsoid(
        b.part(PANEL),
        v3(0.0, radius * crown_y, 0.0),
        v3(0.04, 0.02, 0.04),
        16,
    );

    let w = radius * r.range(0.8, 0.98);
    let d = radius * (1.0 + r.range(0.45, 0.8));
    let n = 40;
    let visor: Vec<[f64; 2]> = (0..=n)
        .map(|i| {
            let t = PI * i as f64 / n as f64;
            [w * t.cos(), d * t.sin()]
        })
        .collect();
    let thick = r.range(0.012, 0.02);
    let mark = b.mark();
    extrude(
        b.part(PEAK),
        &Place::flat(v3(0.0, thick, 0.0)),
        &visor,
        0.0,
        thick,
        2,
    );
    let tilt = r.range(0.1, 0.35);
    let bend = r.range(0.0, 0.5);
    b.deform_since(mark, |p| {
        let z = p.z.max(0.0);
        p - V3::y() * (tilt * z * z / d + bend * p.x * p.x)
    });
}

/// A headset: two cups on a headband arc and a microphone boom.
pub(super) fn earphone(b: &mut Builder, r: &mut Rng) {
    const CUP: u8 = 1;
    const BAND: u8 = 2;
    const MIC: u8 = 3;
    let half_w = r.range(0.75, 0.9);
    let cup_r = r.range(0.28, 0.4);
    let cup_d = r.range(0.14, 0.24);
    let cup = refine(
        &[
            [0.0, 0.0],
            [cup_r * 0.85, 0.0],
            [cup_r, cup_d * 0.25],
            [cup_r, cup_d],
            [0.0, cup_d],
        ],
        cup_d / 4.0,
    );
    let minor = cup_r * r.range(0.2, 0.28);
    for s in [-1.0, 1.0] {
        let inner = v3(s * half_w, 0.0, 0.0);
        let outer = v3(s * (half_w + cup_d), 0.0, 0.0);
        lathe(b.part(CUP), &Place::along(outer, inner), &cup, 48);
        let cushion = v3(s * (half_w - 0.4 * minor), 0.0, 0.0);
        torus(
            b.part(CUP),
            &Place::side(cushion),
            cup_r - 0.9 * minor,
            minor,
            48,
            16,
        );
    }

    let band_x = half_w + 0.5 * cup_d;
    let band_h = r.range(0.85, 1.15);
    let band_w = r.range(0.045, 0.075);
    let band_t = r.range(0.018, 0.03);
    let path = arc(
        v3(0.0, cup_r * 0.7, 0.0),
        V3::x() * band_x,
        V3::y() * band_h,
        0.0,
        PI,
        64,
    );
    sweep(b.part(BAND), &path, false, 16, V3::z(), |_| {
        (band_w, band_t)
    });

    let start = v3(-(half_w + 0.6 * cup_d), -0.35 * cup_r, 0.45 * cup_r);
    let bend = v3(-(half_w + 0.5 * cup_d), -0.9 * cup_r, 1.6 * cup_r);
    let tip = v3(
        -half_w * r.range(0.2, 0.5),
        -cup_r * r.range(1.2, 1.7),
        cup_r * r.range(1.7, 2.3),
    );
    let boom = bezier(start, bend, tip, 40);
    let boom_r = r.range(0.024, 0.034);
    sweep(b.part(MIC), &boom, false, 12, V3::y(), |_| (boom_r, boom_r));
    let dir = tip - bend;
    spindle(b.part(MIC), tip, dir, boom_r * 3.0, boom_r * 2.0, 20);
}
