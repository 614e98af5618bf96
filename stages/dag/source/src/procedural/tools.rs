//! Generators of the hand-held tools and instruments: guitar, knife and pistol.
//!
//! Axes and labels as in `objects`: +Y up, the front towards +Z, local (1-based) part labels.

use std::f64::consts::{PI, TAU};

use langshape_geometry::Rng;

use super::prim::{
    Builder, Place, V3, aabox, arc, cylinder, ellipsoid, extrude, refine_loop, sweep, v3,
};

/// A guitar: body, neck and head.
pub(super) fn guitar(b: &mut Builder, r: &mut Rng) {
    const HEAD: u8 = 1;
    const NECK: u8 = 2;
    const BODY: u8 = 3;
    let lower = r.range(0.36, 0.44);
    let upper = lower * r.range(0.68, 0.85);
    let gap = lower * r.range(0.95, 1.15);
    let c = [0.0, 0.45 * gap];
    // Distance from `c` along `d` to the exit from a disk containing `c`.
    let exit = |d: [f64; 2], centre_y: f64, radius: f64| {
        let o = [c[0], c[1] - centre_y];
        let od = o[0] * d[0] + o[1] * d[1];
        let oo = o[0] * o[0] + o[1] * o[1];
        -od + (od * od - (oo - radius * radius)).max(0.0).sqrt()
    };
    let m = 192;
    // The union of the two bouts seen from a point inside both is star-shaped; a soft maximum
    // rounds the waist.
    let outline: Vec<[f64; 2]> = (0..m)
        .map(|j| {
            let a = TAU * j as f64 / m as f64;
            let d = [a.cos(), a.sin()];
            let t1 = exit(d, 0.0, lower);
            let t2 = exit(d, gap, upper);
            let t = (t1.powi(6) + t2.powi(6)).powf(1.0 / 6.0);
            [c[0] + t * d[0], c[1] + t * d[1]]
        })
        .collect();
    let body_t = r.range(0.05, 0.07);
    extrude(
        b.part(BODY),
        &Place::at(V3::zeros()),
        &outline,
        -body_t,
        body_t,
        6,
    );
    aabox(
        b.part(BODY),
        v3(0.0, -0.3 * lower, body_t),
        v3(lower * 0.3, 0.025, 0.008),
        2,
    );

    let neck_y0 = gap + 0.5 * upper;
    let body_len = gap + upper + lower;
    let neck_y1 = gap + upper + body_len * r.range(0.75, 1.0);
    let nw = r.range(0.035, 0.048);
    let nt = r.range(0.02, 0.03);
    let nz = 0.5 * body_t;
    let neck_mid = 0.5 * (neck_y0 + neck_y1);
    aabox(
        b.part(NECK),
        v3(0.0, neck_mid, nz),
        v3(nw, 0.5 * (neck_y1 - neck_y0), nt),
        10,
    );

    let hw = nw * r.range(1.3, 1.8);
    let hl = r.range(0.16, 0.24);
    let tilt = r.range(0.1, 0.25);
    let head_place = Place::at(v3(0.0, neck_y1 - 0.01, nz)).rotated(V3::x(), -tilt);
    let head = refine_loop(
        &[[-nw * 1.1, 0.0], [nw * 1.1, 0.0], [hw, hl], [-hw, hl]],
        0.01,
    );
    extrude(b.part(HEAD), &head_place, &head, -0.7 * nt, 0.7 * nt, 3);
    for k in 0..3 {
        let y = hl * (0.3 + 0.25 * k as f64);
        let edge = nw * 1.1 + (hw - nw * 1.1) * y / hl;
        for s in [-1.0, 1.0] {
            let a = head_place.apply(v3(s * (edge - 0.01), y, 0.0));
            let e = head_place.apply(v3(s * (edge + 0.05), y, 0.0));
            cylinder(b.part(HEAD), a, e, 0.01, 16);
            ellipsoid(b.part(HEAD), e, v3(0.012, 0.022, 0.008), 16);
        }
    }
}

/// A knife: blade and handle.
pub(super) fn knife(b: &mut Builder, r: &mut Rng) {
    const BLADE: u8 = 1;
    const HANDLE: u8 = 2;
    let hb = r.range(0.12, 0.2);
    let thick = r.range(0.006, 0.012);
    let straight = r.range(0.45, 0.7);
    let tip_y = hb * r.range(0.5, 0.85);
    let mut blade = Vec::with_capacity(20);
    blade.push([0.0, 0.0]);
    let k = 12;
    for i in 0..=k {
        let s = i as f64 / k as f64;
        blade.push([straight + (1.0 - straight) * s, tip_y * s * s]);
    }
    blade.push([r.range(0.6, 0.85), hb]);
    blade.push([0.0, hb]);
    let blade = refine_loop(&blade, 0.015);
    let mark = b.mark();
    extrude(
        b.part(BLADE),
        &Place::at(V3::zeros()),
        &blade,
        -thick,
        thick,
        3,
    );
    // Thin towards the cutting edge.
    b.deform_since(mark, |p| {
        v3(p.x, p.y, p.z * (0.3 + 0.7 * (p.y / hb).clamp(0.0, 1.0)))
    });

    let hc = hb * r.range(0.45, 0.6);
    let hlen = r.range(0.4, 0.6);
    let hr = hb * r.range(0.3, 0.42);
    let hz = hr * r.range(0.5, 0.75);
    let n = 48;
    let path: Vec<V3> = (0..n)
        .map(|i| v3(0.02 - (hlen + 0.02) * i as f64 / (n - 1) as f64, hc, 0.0))
        .collect();
    sweep(b.part(HANDLE), &path, false, 32, V3::y(), |i| {
        let s = i as f64 / (n - 1) as f64;
        let f = 0.85 + 0.25 * (PI * s).sin();
        (hr * f, hz * f)
    });
    aabox(
        b.part(HANDLE),
        v3(0.0, hc, 0.0),
        v3(0.02, hr * 1.15, hz * 1.2),
        2,
    );
}

/// A pistol: barrel, handle and trigger.
pub(super) fn pistol(b: &mut Builder, r: &mut Rng) {
    const BARREL: u8 = 1;
    const HANDLE: u8 = 2;
    const TRIGGER: u8 = 3;
    let ls = r.range(0.7, 0.9);
    let ws = r.range(0.04, 0.05);
    let hs = r.range(0.055, 0.075);
    aabox(b.part(BARREL), V3::zeros(), v3(ws, hs, 0.5 * ls), 10);
    let muzzle_y = hs * 0.2;
    cylinder(
        b.part(BARREL),
        v3(0.0, muzzle_y, 0.5 * ls - 0.05),
        v3(0.0, muzzle_y, 0.5 * ls + r.range(0.01, 0.08)),
        hs * 0.45,
        24,
    );
    aabox(
        b.part(BARREL),
        v3(0.0, hs + 0.008, 0.5 * ls - 0.03),
        v3(0.006, 0.01, 0.012),
        1,
    );

    let gl = ls * r.range(0.22, 0.3);
    let zg0 = -0.5 * ls + 0.01;
    let zg1 = zg0 + gl;
    let fh = hs * 0.35;
    let frame_bottom = -hs - 2.0 * fh;
    let frame_front = 0.5 * ls - 0.1;
    aabox(
        b.part(BARREL),
        v3(0.0, -hs - fh + 0.005, 0.5 * (zg0 + frame_front)),
        v3(ws * 0.92, fh + 0.005, 0.5 * (frame_front - zg0)),
        4,
    );
    let gh = r.range(0.28, 0.4);
    let tb = gh * r.range(0.15, 0.35);
    let ytop = -hs * 0.8;
    let ybot = -hs - gh;
    let grip = refine_loop(
        &[[zg0, ytop], [zg1, ytop], [zg1 - tb, ybot], [zg0 - tb, ybot]],
        0.015,
    );
    extrude(
        b.part(HANDLE),
        &Place::side(V3::zeros()),
        &grip,
        -ws * 1.1,
        ws * 1.1,
        5,
    );

    let ga = r.range(0.06, 0.09);
    let gb = r.range(0.07, 0.1);
    let zc = zg1 + ga - 0.01;
    let guard = arc(
        v3(0.0, frame_bottom + 0.005, zc),
        V3::z() * ga,
        -V3::y() * gb,
        0.0,
        PI,
        48,
    );
    let guard_t = r.range(0.012, 0.018);
    sweep(b.part(TRIGGER), &guard, false, 16, V3::x(), |_| {
        (ws * 0.6, guard_t)
    });
    let blade = [
        [zc - 0.012, frame_bottom + 0.01],
        [zc + 0.02, frame_bottom + 0.01],
        [zc + 0.005, frame_bottom - gb * 0.75],
        [zc - 0.015, frame_bottom - gb * 0.7],
    ];
    extrude(
        b.part(TRIGGER),
        &Place::side(V3::zeros()),
        &blade,
        -0.014,
        0.014,
        2,
    );
    aabox(
        b.part(BARREL),
        v3(0.0, hs * 0.6, -0.5 * ls - 0.01),
        v3(0.015, 0.02, 0.02),
        1,
    );
}
