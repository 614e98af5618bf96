//! Generators of the things that stand on a floor or a desk: chair, table, lamp and laptop.
//!
//! Axes and labels as in `objects`: +Y up, the front towards +Z, local (1-based) part labels.

use std::f64::consts::{PI, TAU};

use langshape_geometry::Rng;

use super::objects::{beam, chance, count};
use super::prim::{
    Builder, Place, V3, aabox, cuboid, cylinder, ellipsoid, frustum, lathe, lathe_loop, refine,
    sweep, v3,
};

/// A chair: seat, back, legs and arms.
pub(super) fn chair(b: &mut Builder, r: &mut Rng) {
    const BACK: u8 = 1;
    const SEAT: u8 = 2;
    const LEG: u8 = 3;
    const ARM: u8 = 4;
    let seat_h = r.range(0.42, 0.5);
    let sw = r.range(0.21, 0.28);
    let sd = r.range(0.2, 0.26);
    let st = r.range(0.02, 0.04);
    aabox(b.part(SEAT), v3(0.0, seat_h, 0.0), v3(sw, st, sd), 12);

    let round = chance(r, 0.5);
    let leg_r = r.range(0.015, 0.03);
    let inset = leg_r + r.range(0.0, 0.03);
    let splay = r.range(0.0, 0.05);
    let leg_top = seat_h - st;
    for (sx, sz) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
        let top = v3(sx * (sw - inset), seat_h, sz * (sd - inset));
        let foot = v3(top.x + sx * splay, 0.0, top.z + sz * splay);
        if round {
            frustum(b.part(LEG), foot, top, leg_r * 0.8, leg_r, 32);
        } else {
            beam(b.part(LEG), foot, top, leg_r, leg_r, 6);
        }
    }
    if chance(r, 0.5) {
        let y = leg_top * r.range(0.2, 0.4);
        let t = y / seat_h;
        for sx in [-1.0, 1.0] {
            let x = sx * (sw - inset + splay * (1.0 - t));
            let z = sd - inset + splay * (1.0 - t);
            cylinder(b.part(LEG), v3(x, y, -z), v3(x, y, z), leg_r * 0.6, 16);
        }
    }

    let back_h = r.range(0.38, 0.6);
    let back_t = r.range(0.018, 0.03);
    let tilt = r.range(0.05, 0.25);
    let bottom = v3(0.0, seat_h - st, -sd + back_t);
    let centre = bottom + v3(0.0, tilt.cos(), -tilt.sin()) * (0.5 * back_h);
    let back_w = sw * r.range(0.85, 1.0);
    let back = Place::at(centre)
        .rotated(V3::x(), -tilt)
        .scaled(v3(back_w, 0.5 * back_h, back_t));
    cuboid(b.part(BACK), &back, 12);

    let arm_h = seat_h + r.range(0.18, 0.26);
    let arm_w = r.range(0.025, 0.04);
    let arm_t = r.range(0.012, 0.025);
    let post_r = r.range(0.012, 0.02);
    for sx in [-1.0, 1.0] {
        let x = sx * (sw + 0.5 * arm_w);
        aabox(
            b.part(ARM),
            v3(x, arm_h, 0.0),
            v3(arm_w, arm_t, sd * 0.95),
            6,
        );
        let front = sd * 0.75;
        cylinder(
            b.part(ARM),
            v3(x, seat_h, front),
            v3(x, arm_h, front),
            post_r,
            16,
        );
        let rear = -sd * 0.7;
        beam(
            b.part(ARM),
            v3(x, seat_h, rear),
            v3(x, arm_h, rear),
            post_r,
            post_r,
            2,
        );
    }
}

/// A table: top, legs and a drawer.
pub(super) fn table(b: &mut Builder, r: &mut Rng) {
    const TOP: u8 = 1;
    const LEG: u8 = 2;
    const DRAWER: u8 = 3;
    let height = r.range(0.7, 0.78);
    let tt = r.range(0.015, 0.03);
    let under = height - 2.0 * tt;
    let leg_r = r.range(0.02, 0.04);
    let round_legs = chance(r, 0.5);
    let leg = |b: &mut Builder, x: f64, z: f64| {
        let (foot, top) = (v3(x, 0.0, z), v3(x, height - tt, z));
        if round_legs {
            frustum(b.part(LEG), foot, top, leg_r * 0.75, leg_r, 40);
        } else {
            beam(b.part(LEG), foot, top, leg_r, leg_r, 8);
        }
    };
    // Drawer half-sizes and centre, chosen to fit under the top between the legs.
    let (dw, dd, dx, dz);
    if chance(r, 0.3) {
        let radius = r.range(0.45, 0.65);
        let top = refine(
            &[
                [0.0, 0.0],
                [radius, 0.0],
                [radius, 2.0 * tt],
                [0.0, 2.0 * tt],
            ],
            radius / 16.0,
        );
        lathe(b.part(TOP), &Place::at(v3(0.0, under, 0.0)), &top, 96);
        let legs = count(r, 3, 4);
        let at = radius * r.range(0.6, 0.75);
        let phase = r.range(0.0, TAU);
        for k in 0..legs {
            let a = phase + TAU * k as f64 / legs as f64;
            leg(b, at * a.cos(), at * a.sin());
        }
        dw = radius * r.range(0.25, 0.35);
        dd = radius * r.range(0.25, 0.35);
        dx = 0.0;
        dz = radius * 0.3;
    } else {
        let hl = r.range(0.5, 0.9);
        let hw = r.range(0.3, 0.5);
        aabox(b.part(TOP), v3(0.0, height - tt, 0.0), v3(hl, tt, hw), 16);
        let inset = leg_r + r.range(0.01, 0.06);
        for (sx, sz) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            leg(b, sx * (hl - inset), sz * (hw - inset));
        }
        dw = hl * r.range(0.25, 0.45);
        dd = hw * r.range(0.5, 0.8);
        let room = (hl - 2.0 * inset - dw).max(0.0);
        dx = r.range(-1.0, 1.0) * room;
        dz = hw - dd - 0.01;
    }
    let dh = r.range(0.04, 0.07);
    let centre = v3(dx, under - dh, dz);
    aabox(b.part(DRAWER), centre, v3(dw, dh, dd), 8);
    ellipsoid(
        b.part(DRAWER),
        centre + v3(0.0, 0.0, dd + 0.008),
        v3(0.018, 0.018, 0.012),
        16,
    );
}

/// A lamp: base, tube, shade and canopy.
pub(super) fn lamp(b: &mut Builder, r: &mut Rng) {
    const BASE: u8 = 1;
    const SHADE: u8 = 2;
    const CANOPY: u8 = 3;
    const TUBE: u8 = 4;
    let base_r = r.range(0.12, 0.22);
    let base_h = r.range(0.02, 0.05);
    let base = refine(
        &[
            [0.0, 0.0],
            [base_r, 0.0],
            [base_r, base_h * 0.6],
            [base_r * 0.8, base_h],
            [0.0, base_h],
        ],
        base_r / 6.0,
    );
    lathe(b.part(BASE), &Place::at(V3::zeros()), &base, 64);
    let tube_r = r.range(0.01, 0.016);
    let cr = r.range(0.038, 0.055);
    let ch = r.range(0.07, 0.11);
    let sh = r.range(0.15, 0.3);
    let wall = 0.006;
    if chance(r, 0.5) {
        // A table or floor lamp: straight stem, socket, shade around the socket.
        let top = r.range(0.35, 0.9);
        cylinder(
            b.part(TUBE),
            v3(0.0, 0.5 * base_h, 0.0),
            v3(0.0, top, 0.0),
            tube_r,
            20,
        );
        let socket = refine(
            &[
                [0.0, 0.0],
                [cr * 0.6, 0.0],
                [cr, ch * 0.3],
                [cr, ch],
                [0.0, ch],
            ],
            ch / 4.0,
        );
        lathe(
            b.part(CANOPY),
            &Place::at(v3(0.0, top - 0.01, 0.0)),
            &socket,
            32,
        );
        let r_bot = r.range(0.12, 0.25);
        let r_top = r_bot * r.range(0.45, 0.9);
        let y0 = top + 0.5 * ch - sh * r.range(0.4, 0.7);
        let shade = refine(
            &[
                [r_bot, 0.0],
                [r_top, sh],
                [r_top - wall, sh],
                [r_bot - wall, 0.0],
            ],
            sh / 10.0,
        );
        lathe_loop(b.part(SHADE), &Place::at(v3(0.0, y0, 0.0)), &shade, 72);
        // The harp arms holding the shade belong to the fitting.
        let arms = 3;
        let hub = v3(0.0, top + ch, 0.0);
        for k in 0..arms {
            let a = TAU * k as f64 / arms as f64;
            let rim = v3((r_top - wall) * a.cos(), y0 + sh, (r_top - wall) * a.sin());
            cylinder(b.part(CANOPY), hub, rim, 0.006, 8);
        }
    } else {
        // An arc floor lamp: the stem curves over and the shade hangs from its end.
        let y_up = r.range(0.8, 1.3);
        let ar = r.range(0.25, 0.45);
        let ar_y = r.range(0.2, 0.4);
        let mut path = Vec::with_capacity(48);
        for i in 0..8 {
            path.push(v3(
                0.0,
                0.5 * base_h + (y_up - 0.5 * base_h) * i as f64 / 8.0,
                0.0,
            ));
        }
        let n = 40;
        for i in 0..=n {
            let t = PI * i as f64 / n as f64;
            path.push(v3(ar - ar * t.cos(), y_up + ar_y * t.sin(), 0.0));
        }
        sweep(b.part(TUBE), &path, false, 14, V3::z(), |_| {
            (tube_r, tube_r)
        });
        let tip = v3(2.0 * ar, y_up, 0.0);
        let cup = refine(
            &[
                [0.0, 0.0],
                [cr, 0.0],
                [cr, ch * 0.7],
                [cr * 0.6, ch],
                [0.0, ch],
            ],
            ch / 4.0,
        );
        lathe(
            b.part(CANOPY),
            &Place::along(tip + V3::y() * 0.01, tip - V3::y()),
            &cup,
            32,
        );
        let r_bot = r.range(0.14, 0.26);
        let r_top = cr * 1.1;
        let k = 14;
        let curve = r.range(0.4, 1.0);
        let mut shade = Vec::with_capacity(2 * k + 2);
        for i in 0..=k {
            let s = i as f64 / k as f64;
            shade.push([r_top + (r_bot - r_top) * (1.0 - s).powf(curve), sh * s]);
        }
        for i in (0..=k).rev() {
            let [rr, h] = shade[i];
            shade.push([rr - wall, h]);
        }
        let y0 = tip.y - 0.4 * ch - sh;
        lathe_loop(b.part(SHADE), &Place::at(v3(tip.x, y0, 0.0)), &shade, 72);
    }
}

/// An open laptop: the keyboard half and the screen half.
pub(super) fn laptop(b: &mut Builder, r: &mut Rng) {
    const KEYBOARD: u8 = 1;
    const SCREEN: u8 = 2;
    let hw = 0.5;
    let hd = hw * r.range(0.62, 0.75);
    let ht = r.range(0.008, 0.016);
    aabox(b.part(KEYBOARD), v3(0.0, ht, 0.0), v3(hw, ht, hd), 14);
    let rows = count(r, 5, 6);
    let cols = count(r, 12, 14);
    let px = 1.76 * hw / cols as f64;
    let z0 = -hd * 0.8;
    let pz = hd * 0.95 / rows as f64;
    let key_h = 0.003;
    for i in 0..rows {
        for j in 0..cols {
            let x = -0.88 * hw + px * (j as f64 + 0.5);
            let z = z0 + pz * (i as f64 + 0.5);
            aabox(
                b.part(KEYBOARD),
                v3(x, 2.0 * ht + key_h, z),
                v3(0.4 * px, key_h, 0.4 * pz),
                1,
            );
        }
    }
    aabox(
        b.part(KEYBOARD),
        v3(0.0, 2.0 * ht + 0.001, hd * 0.58),
        v3(hw * 0.2, 0.0015, hd * 0.2),
        2,
    );

    let tilt = r.range(5f64, 40.0).to_radians();
    let st = r.range(0.005, 0.01);
    let sh = 2.0 * hd * r.range(0.92, 1.0);
    let hinge = v3(0.0, 2.0 * ht, -hd + st);
    let up = v3(0.0, tilt.cos(), -tilt.sin());
    let front = v3(0.0, tilt.sin(), tilt.cos());
    let centre = hinge + up * (0.5 * sh);
    let lid = Place::at(centre).rotated(V3::x(), -tilt);
    cuboid(b.part(SCREEN), &lid.scaled(v3(hw * 0.99, 0.5 * sh, st)), 14);
    let panel = Place::at(centre + front * st).rotated(V3::x(), -tilt);
    cuboid(
        b.part(SCREEN),
        &panel.scaled(v3(hw * 0.9, 0.44 * sh, st * 0.3)),
        8,
    );
    cylinder(
        b.part(SCREEN),
        hinge - V3::x() * (hw * 0.8),
        hinge + V3::x() * (hw * 0.8),
        st * 1.2,
        16,
    );
}
