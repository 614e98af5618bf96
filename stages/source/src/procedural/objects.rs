//! One generator per ShapeNet-part category: random proportions, every part present, built from
//! the primitives in model units (normalised to a unit diagonal afterwards by the caller).
//!
//! Axes follow ShapeNetCore v2: +Y up, the front of the object towards +Z. Part labels are the
//! local (1-based) labels of `langshape_schema::CATEGORIES`.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use langshape_geometry::Rng;

use super::prim::{
    Builder, Place, V3, aabox, arc, cuboid, cylinder, ellipsoid, extrude, frustum, lathe,
    lathe_loop, refine, refine_loop, sphere, sweep, torus, v3,
};

/// Writes an object of the named category into `b`.
pub(crate) fn build(category: &str, b: &mut Builder, r: &mut Rng) {
    match category {
        "airplane" => airplane(b, r),
        "bag" => bag(b, r),
        "cap" => cap(b, r),
        "car" => car(b, r),
        "chair" => chair(b, r),
        "earphone" => earphone(b, r),
        "guitar" => guitar(b, r),
        "knife" => knife(b, r),
        "lamp" => lamp(b, r),
        "laptop" => laptop(b, r),
        "motorbike" => motorbike(b, r),
        "mug" => mug(b, r),
        "pistol" => pistol(b, r),
        "rocket" => rocket(b, r),
        "skateboard" => skateboard(b, r),
        "table" => table(b, r),
        // Only the 16 categories exist; a lone box keeps an unknown name from being fatal.
        _ => aabox(b.part(1), V3::zeros(), v3(0.5, 0.5, 0.5), 8),
    }
}

fn chance(r: &mut Rng, p: f64) -> bool {
    r.f64() < p
}

/// Uniform integer in `lo..=hi`.
fn count(r: &mut Rng, lo: usize, hi: usize) -> usize {
    lo + r.below((hi - lo + 1) as u64) as usize
}

/// A box whose long axis runs from `a` to `c`, with half-sizes `hx` and `hz` across it.
fn beam(b: &mut Builder, a: V3, c: V3, hx: f64, hz: f64, n: usize) {
    let half = 0.5 * (c - a).norm();
    let mid = 0.5 * (a + c);
    cuboid(b, &Place::along(mid, c).scaled(v3(hx, half, hz)), n);
}

/// Points on the quadratic Bezier curve through `p0`, `p2` pulled towards `p1`.
fn bezier(p0: V3, p1: V3, p2: V3, n: usize) -> Vec<V3> {
    (0..=n)
        .map(|k| {
            let t = k as f64 / n as f64;
            let s = 1.0 - t;
            p0 * (s * s) + p1 * (2.0 * s * t) + p2 * (t * t)
        })
        .collect()
}

/// An ellipsoid with semi-axis `along` in direction `dir` and `across` perpendicular to it.
fn spindle(b: &mut Builder, centre: V3, dir: V3, along: f64, across: f64, segments: usize) {
    let place = Place::along(centre, centre + dir).scaled(v3(across, along, across));
    sphere(b, &place, segments);
}

fn mug(b: &mut Builder, r: &mut Rng) {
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

fn bag(b: &mut Builder, r: &mut Rng) {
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

fn cap(b: &mut Builder, r: &mut Rng) {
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

fn car(b: &mut Builder, r: &mut Rng) {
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

fn chair(b: &mut Builder, r: &mut Rng) {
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

fn table(b: &mut Builder, r: &mut Rng) {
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

fn airplane(b: &mut Builder, r: &mut Rng) {
    const BODY: u8 = 1;
    const WING: u8 = 2;
    const TAIL: u8 = 3;
    const ENGINE: u8 = 4;
    let len = r.range(3.0, 4.0);
    let rf = len * r.range(0.045, 0.065);
    let rows = 48;
    let nose = r.range(0.08, 0.14);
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
    let tail_z = -0.5 * len;
    let mark = b.mark();
    lathe(
        b.part(BODY),
        &Place::forward(v3(0.0, 0.0, tail_z)),
        &profile,
        40,
    );
    // The tail cone rises towards the fin, as airliner tails do.
    let rise_len = 0.3 * len;
    let rise = move |z: f64| {
        let s = ((tail_z + rise_len - z) / rise_len).clamp(0.0, 1.0);
        0.6 * rf * s * s
    };
    b.deform_since(mark, |p| p + V3::y() * rise(p.z));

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

    let fin_c = cr * r.range(0.6, 0.9);
    let fin_h = rf * r.range(2.0, 3.2);
    let fin_te = tail_z + 0.03 * len;
    let fin_le = fin_te + fin_c;
    let fin_y = rise(0.5 * (fin_te + fin_le)) + 0.2 * rf;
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
        (fin_te + hc * 1.1, rise(fin_te + hc) + 0.1 * rf)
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

fn earphone(b: &mut Builder, r: &mut Rng) {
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

fn guitar(b: &mut Builder, r: &mut Rng) {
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

fn knife(b: &mut Builder, r: &mut Rng) {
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

fn lamp(b: &mut Builder, r: &mut Rng) {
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

fn laptop(b: &mut Builder, r: &mut Rng) {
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

fn motorbike(b: &mut Builder, r: &mut Rng) {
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
        let c = v3(0.0, rw, z);
        let side = Place::side(c);
        torus(b.part(WHEEL), &side, rw - rt, rt, 48, 14);
        torus(b.part(WHEEL), &side, rw - 1.9 * rt, 0.25 * rt, 48, 8);
        cylinder(
            b.part(WHEEL),
            c - V3::x() * 0.06,
            c + V3::x() * 0.06,
            rw * 0.18,
            24,
        );
        for k in 0..spokes {
            let a = TAU * k as f64 / spokes as f64;
            let d = v3(0.0, a.sin(), a.cos());
            cylinder(
                b.part(WHEEL),
                c + d * (rw * 0.15),
                c + d * (rw - 1.9 * rt),
                0.008,
                8,
            );
        }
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

fn pistol(b: &mut Builder, r: &mut Rng) {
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

fn rocket(b: &mut Builder, r: &mut Rng) {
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

fn skateboard(b: &mut Builder, r: &mut Rng) {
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
