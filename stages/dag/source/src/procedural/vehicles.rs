//! Generators of the wheeled vehicles: car, motorbike and skateboard.
//!
//! Axes and labels as in `objects`: +Y up, the front towards +Z, local (1-based) part labels.

use std::f64::consts::{PI, TAU};

use langshape_geometry::Rng;

use super::objects::{bezier, count};
use super::prim::{
    Builder, Place, V3, aabox, arc, cylinder, ellipsoid, extrude, lathe, refine, refine_loop,
    sweep, torus, v3,
};

/// A car: body, hood, roof and four wheels.
pub(super) fn car(b: &mut Builder, r: &mut Rng) {
    const ROOF: u8 = 1;
    const HOOD: u8 = 2;
    const WHEEL: u8 = 3;
    const BODY: u8 = 4;
    let len = r.range(3.8, 4.8);
    let width = r.range(1.6, 1.9);
    let wheel_r = r.range(0.3, 0.38);
    let tire = r.range(0.09, 0.13);
    let sill = wheel_r * r.range(0.45, 0.65);
    let belt = sill + r.range(0.45, 0.65);
    let hl = 0.5 * len;
    let bevel_f = r.range(0.15, 0.3);
    let bevel_r = r.range(0.1, 0.25);
    let side = Place::side(V3::zeros());
    let lower = refine_loop(
        &[
            [-hl, sill + bevel_r],
            [-hl + bevel_r, sill],
            [hl - bevel_f, sill],
            [hl, sill + bevel_f],
            [hl, belt - 0.08],
            [hl - 0.08, belt],
            [-hl + 0.08, belt],
            [-hl, belt - 0.08],
        ],
        0.12,
    );
    extrude(b.part(BODY), &side, &lower, -0.5 * width, 0.5 * width, 8);

    let hood_len = len * r.range(0.22, 0.3);
    let hood_z0 = hl - hood_len;
    let hood = refine_loop(
        &[
            [hood_z0, belt - 0.03],
            [hl - 0.06, belt - 0.06],
            [hl - 0.06, belt],
            [hood_z0, belt + 0.05],
        ],
        0.15,
    );
    extrude(b.part(HOOD), &side, &hood, -0.47 * width, 0.47 * width, 6);

    let zc0 = -hl + len * r.range(0.12, 0.22);
    let zc1 = hood_z0 - 0.02;
    let cabin_h = r.range(0.38, 0.5);
    let zt0 = zc0 + len * r.range(0.06, 0.12);
    let zt1 = zc1 - len * r.range(0.12, 0.2);
    let top = belt + cabin_h;
    let cabin = refine_loop(
        &[
            [zc0, belt - 0.02],
            [zc1, belt - 0.02],
            [zt1, top],
            [zt0, top],
        ],
        0.15,
    );
    extrude(b.part(BODY), &side, &cabin, -0.43 * width, 0.43 * width, 6);
    let roof = refine_loop(
        &[
            [zt0 - 0.04, top - 0.03],
            [zt1 + 0.04, top - 0.03],
            [zt1 + 0.04, top + 0.035],
            [zt0 - 0.04, top + 0.035],
        ],
        0.15,
    );
    extrude(b.part(ROOF), &side, &roof, -0.45 * width, 0.45 * width, 6);

    let zf = hl - len * r.range(0.15, 0.2);
    let zr = -hl + len * r.range(0.15, 0.2);
    for z in [zf, zr] {
        for s in [-1.0, 1.0] {
            let c = v3(s * (0.5 * width - 0.35 * tire), wheel_r, z);
            torus(b.part(WHEEL), &Place::side(c), wheel_r - tire, tire, 48, 16);
            let hub = V3::x() * (0.8 * tire);
            cylinder(b.part(WHEEL), c - hub, c + hub, wheel_r - tire, 32);
        }
    }
}

/// A motorbike: body, tank, seat, handlebar, light and two wheels.
pub(super) fn motorbike(b: &mut Builder, r: &mut Rng) {
    const TANK: u8 = 1;
    const SEAT: u8 = 2;
    const WHEEL: u8 = 3;
    const HANDLE: u8 = 4;
    const LIGHT: u8 = 5;
    const BODY: u8 = 6;
    let rw = r.range(0.3, 0.36);
    let wb = r.range(1.3, 1.6);
    let rt = rw * r.range(0.18, 0.28);
    let (zf, zr) = (0.5 * wb, -0.5 * wb);
    let spokes = count(r, 5, 8);
    for z in [zf, zr] {
        spoked_wheel(b.part(WHEEL), v3(0.0, rw, z), rw, rt, spokes);
    }

    let head = v3(0.0, rw + r.range(0.55, 0.7), zf - r.range(0.25, 0.35));
    for s in [-1.0, 1.0] {
        let dx = V3::x() * (s * 0.07);
        cylinder(
            b.part(BODY),
            v3(0.0, rw, zf) + dx,
            head + dx + V3::y() * 0.08,
            0.025,
            16,
        );
    }
    let frame_r = r.range(0.022, 0.032);
    let low = v3(0.0, rw * 0.8, zr * 0.3);
    let rails = [
        bezier(v3(0.0, rw, zr), v3(0.0, head.y, zr * 0.3), head, 32),
        bezier(head, v3(0.0, rw * 0.9, zf * 0.3), low, 32),
        bezier(low, v3(0.0, rw * 0.85, zr * 0.7), v3(0.0, rw, zr), 16),
    ];
    for rail in &rails {
        sweep(b.part(BODY), rail, false, 12, V3::x(), |_| {
            (frame_r, frame_r)
        });
    }
    let engine = v3(0.0, rw * 1.05, zr * 0.05);
    aabox(b.part(BODY), engine, v3(0.12, 0.14, 0.18), 3);
    cylinder(
        b.part(BODY),
        engine + v3(0.0, 0.1, 0.05),
        engine + v3(0.0, 0.3, 0.12),
        0.08,
        20,
    );
    let exhaust = bezier(
        engine + v3(0.1, -0.1, 0.15),
        v3(0.18, rw * 0.55, 0.0),
        v3(0.18, rw * 0.8, zr * 0.85),
        24,
    );
    sweep(b.part(BODY), &exhaust, false, 12, V3::x(), |_| (0.03, 0.03));
    let fender = arc(v3(0.0, rw, zr), V3::z(), V3::y(), 0.3 * PI, 1.0 * PI, 24);
    let fender: Vec<V3> = fender
        .iter()
        .map(|p| v3(0.0, rw, zr) + (p - v3(0.0, rw, zr)) * (rw + 0.05))
        .collect();
    sweep(b.part(BODY), &fender, false, 12, V3::x(), |_| {
        (rt * 1.2, 0.012)
    });

    let tank_c = v3(0.0, head.y - 0.05, head.z - 0.32);
    let tank_r = v3(
        r.range(0.13, 0.17),
        r.range(0.09, 0.12),
        r.range(0.22, 0.28),
    );
    ellipsoid(b.part(TANK), tank_c, tank_r, 40);
    let seat_c = v3(0.0, head.y - 0.1, tank_c.z - tank_r.z - r.range(0.15, 0.25));
    ellipsoid(b.part(SEAT), seat_c, v3(0.14, 0.05, r.range(0.22, 0.3)), 40);

    let hx = r.range(0.3, 0.4);
    let bar_y = head.y + r.range(0.1, 0.18);
    let bar = bezier(
        v3(-hx, bar_y, head.z - 0.12),
        v3(0.0, bar_y - 0.02, head.z + 0.08),
        v3(hx, bar_y, head.z - 0.12),
        32,
    );
    sweep(b.part(HANDLE), &bar, false, 12, V3::y(), |_| (0.018, 0.018));
    for s in [-1.0, 1.0] {
        let end = v3(s * hx, bar_y, head.z - 0.12);
        cylinder(
            b.part(HANDLE),
            end - V3::x() * (s * 0.12),
            end + V3::x() * (s * 0.01),
            0.028,
            16,
        );
    }
    cylinder(
        b.part(HANDLE),
        head,
        v3(0.0, bar_y, head.z - 0.01),
        0.022,
        12,
    );

    let lr = r.range(0.1, 0.14);
    let depth = lr * 0.9;
    let light = refine(
        &[
            [0.0, 0.0],
            [lr * 0.6, 0.0],
            [lr, depth * 0.6],
            [lr, depth],
            [0.0, depth],
        ],
        depth / 4.0,
    );
    let back = head + v3(0.0, -0.02, 0.05);
    lathe(
        b.part(LIGHT),
        &Place::along(back, back + V3::z()),
        &light,
        36,
    );
    aabox(
        b.part(LIGHT),
        v3(0.0, rw + 0.42, zr - 0.02),
        v3(0.07, 0.03, 0.03),
        2,
    );
}

/// A motorbike wheel in the y-z plane centred on `c`: tyre (outer radius `rw`, tube radius
/// `rt`), rim, hub and `spokes` spokes, all in the builder's current part.
fn spoked_wheel(b: &mut Builder, c: V3, rw: f64, rt: f64, spokes: usize) {
    let side = Place::side(c);
    torus(b, &side, rw - rt, rt, 48, 14);
    torus(b, &side, rw - 1.9 * rt, 0.25 * rt, 48, 8);
    cylinder(b, c - V3::x() * 0.06, c + V3::x() * 0.06, rw * 0.18, 24);
    for k in 0..spokes {
        let a = TAU * k as f64 / spokes as f64;
        let d = v3(0.0, a.sin(), a.cos());
        cylinder(b, c + d * (rw * 0.15), c + d * (rw - 1.9 * rt), 0.008, 8);
    }
}

/// A skateboard: deck, wheels and their bearings.
pub(super) fn skateboard(b: &mut Builder, r: &mut Rng) {
    const WHEEL: u8 = 1;
    const DECK: u8 = 2;
    const BEARING: u8 = 3;
    let hl = 0.5;
    let hw = r.range(0.1, 0.135);
    let dt = r.range(0.008, 0.012);
    let wr = r.range(0.025, 0.035);
    let ww = r.range(0.028, 0.04);
    let th = r.range(0.04, 0.055);
    let deck_bottom = wr + th;
    let zc = hl - hw;
    let n = 24;
    let mut outline = Vec::with_capacity(2 * n + 2);
    for i in 0..=n {
        let t = PI * i as f64 / n as f64;
        outline.push([hw * t.cos(), zc + hw * t.sin()]);
    }
    for i in 0..=n {
        let t = PI + PI * i as f64 / n as f64;
        outline.push([hw * t.cos(), -zc + hw * t.sin()]);
    }
    let outline = refine_loop(&outline, 0.02);
    let mark = b.mark();
    let top = deck_bottom + 2.0 * dt;
    extrude(
        b.part(DECK),
        &Place::flat(v3(0.0, top, 0.0)),
        &outline,
        0.0,
        2.0 * dt,
        3,
    );
    let zk = hl * r.range(0.62, 0.72);
    let kick = r.range(0.04, 0.07) / ((hl - zk) * (hl - zk));
    let concave = r.range(0.0, 1.5);
    b.deform_since(mark, |p| {
        let over = (p.z.abs() - zk).max(0.0);
        p + V3::y() * (kick * over * over + concave * p.x * p.x)
    });

    let zt = hl * r.range(0.5, 0.6);
    let ha = hw * r.range(0.75, 0.95);
    let wheel = refine(
        &[
            [0.0, 0.0],
            [wr * 0.8, 0.0],
            [wr, ww * 0.25],
            [wr, ww * 0.75],
            [wr * 0.8, ww],
            [0.0, ww],
        ],
        ww / 3.0,
    );
    for z in [-zt, zt] {
        aabox(
            b.part(BEARING),
            v3(0.0, deck_bottom - 0.006, z),
            v3(0.035, 0.006, 0.045),
            2,
        );
        let hanger = refine_loop(
            &[
                [-hw * 0.7, wr - 0.012],
                [hw * 0.7, wr - 0.012],
                [0.025, deck_bottom - 0.01],
                [-0.025, deck_bottom - 0.01],
            ],
            0.02,
        );
        extrude(
            b.part(BEARING),
            &Place::at(v3(0.0, 0.0, z)),
            &hanger,
            -0.016,
            0.016,
            2,
        );
        cylinder(b.part(BEARING), v3(-ha, wr, z), v3(ha, wr, z), 0.007, 12);
        for s in [-1.0, 1.0] {
            let a = v3(s * (ha - 0.6 * ww), wr, z);
            let e = a + V3::x() * (s * ww);
            lathe(b.part(WHEEL), &Place::along(a, e), &wheel, 48);
        }
    }
}
