//! Single-component variants: the parts fused into one connected, closed surface, as real
//! scans and many ShapeNet models are (a handle that grows out of its mug's wall, legs that
//! grow out of a seat). Label transfer cannot tell such parts apart by connectivity; these
//! objects make the tiny build and the tests exercise that path.
//!
//! Built from grid surfaces by two operations that keep the surface closed and consistently
//! wound: *extrude* (cut a disk-shaped patch of triangles, sweep its boundary loop through a
//! sequence of rigid or scaling maps, cap it) and *bridge* (sweep one patch's loop until it
//! lands on a second patch's loop, and stitch the two).

use std::collections::{BTreeMap, BTreeSet};

use langshape_geometry::Rng;
use nalgebra::{Rotation3, Unit};

use super::prim::{Builder, V3, v3};

/// The triangles of `b` whose every vertex `inside` accepts.
fn patch_where(b: &Builder, inside: impl Fn(&V3) -> bool) -> BTreeSet<usize> {
    b.triangles
        .iter()
        .enumerate()
        .filter(|(_, t)| t.iter().all(|&v| inside(&b.vertices[v as usize])))
        .map(|(i, _)| i)
        .collect()
}

/// A cut patch: its boundary loop (in the direction its triangles ran) and its triangles.
struct Cut {
    boundary: Vec<u32>,
    triangles: Vec<[u32; 3]>,
}

/// Removes the disk-shaped `patch` from `b`; its boundary is left open.
fn cut(b: &mut Builder, patch: &BTreeSet<usize>) -> Cut {
    let triangles: Vec<[u32; 3]> = patch.iter().map(|&i| b.triangles[i]).collect();
    let directed: BTreeSet<(u32, u32)> = triangles
        .iter()
        .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
        .collect();
    let next: BTreeMap<u32, u32> = directed
        .iter()
        .filter(|(a, c)| !directed.contains(&(*c, *a)))
        .map(|&(a, c)| (a, c))
        .collect();
    let mut boundary = Vec::with_capacity(next.len());
    if let Some((&start, _)) = next.iter().next() {
        let mut v = start;
        loop {
            boundary.push(v);
            match next.get(&v) {
                Some(&n) if n != start && boundary.len() <= next.len() => v = n,
                _ => break,
            }
        }
    }
    let keep: Vec<bool> = (0..b.triangles.len())
        .map(|i| !patch.contains(&i))
        .collect();
    let mut k = keep.iter();
    b.triangles.retain(|_| *k.next().unwrap_or(&true));
    let mut k = keep.iter();
    b.labels.retain(|_| *k.next().unwrap_or(&true));
    Cut {
        boundary,
        triangles,
    }
}

/// Joins ring `from` to ring `to` (same length, same order) with two triangles per loop edge,
/// wound so the wall continues the surface the loop was cut from.
fn wall(b: &mut Builder, from: &[u32], to: &[u32]) {
    let n = from.len();
    for k in 0..n {
        let (a, c) = (from[k], from[(k + 1) % n]);
        let (a2, c2) = (to[k], to[(k + 1) % n]);
        b.tri(a, c, c2);
        b.tri(a, c2, a2);
    }
}

/// Copies of `vertices` mapped by `f`, returning their new indices.
fn mapped(b: &mut Builder, vertices: &[u32], f: &impl Fn(V3) -> V3) -> Vec<u32> {
    vertices
        .iter()
        .map(|&v| {
            let p = f(b.vertices[v as usize]);
            b.push(p)
        })
        .collect()
}

/// Extrudes `patch` through the maps `steps` (the last one places the cap) as part `label`.
/// Returns the cap's triangle indices in `b`, to extrude again.
fn extrude(
    b: &mut Builder,
    patch: &BTreeSet<usize>,
    steps: &[&dyn Fn(V3) -> V3],
    label: u8,
) -> BTreeSet<usize> {
    let c = cut(b, patch);
    b.part(label);
    let mut ring = c.boundary.clone();
    let mut last = None;
    for step in steps {
        let next = mapped(b, &c.boundary, step);
        wall(b, &ring, &next);
        ring = next;
        last = Some(step);
    }
    let Some(last) = last else {
        return BTreeSet::new();
    };
    // The cap: the patch's triangles on the last step's copies (the boundary ones reused).
    let mut copy: BTreeMap<u32, u32> = c
        .boundary
        .iter()
        .copied()
        .zip(ring.iter().copied())
        .collect();
    let first_cap = b.triangles.len();
    for t in &c.triangles {
        let t2 = t.map(|v| {
            *copy.entry(v).or_insert_with(|| {
                let p = last(b.vertices[v as usize]);
                b.push(p)
            })
        });
        b.tri(t2[0], t2[1], t2[2]);
    }
    (first_cap..b.triangles.len()).collect()
}

/// Bridges patch `a` to patch `b_patch` as part `label`: `a`'s loop swept through `steps`
/// (rigid maps) and stitched to `b_patch`'s loop, whose vertex nearest each swept vertex under
/// `land` (the map that takes `a` onto `b_patch`) is its partner.
fn bridge(
    b: &mut Builder,
    a: &BTreeSet<usize>,
    b_patch: &BTreeSet<usize>,
    steps: &[&dyn Fn(V3) -> V3],
    land: &dyn Fn(V3) -> V3,
    label: u8,
) {
    // Cut the later patch first so the earlier one's indices stay valid.
    let (first, second) = if a.first() > b_patch.first() {
        (a, b_patch)
    } else {
        (b_patch, a)
    };
    let c1 = cut(b, first);
    let shifted: BTreeSet<usize> = second
        .iter()
        .map(|&i| i - first.iter().filter(|&&j| j < i).count())
        .collect();
    let c2 = cut(b, &shifted);
    let (ca, cb) = if std::ptr::eq(first, a) {
        (c1, c2)
    } else {
        (c2, c1)
    };
    b.part(label);
    let mut ring = ca.boundary.clone();
    for step in steps {
        let next = mapped(b, &ca.boundary, step);
        wall(b, &ring, &next);
        ring = next;
    }
    let partner: Vec<u32> = ca
        .boundary
        .iter()
        .map(|&v| {
            let target = land(b.vertices[v as usize]);
            *cb.boundary
                .iter()
                .min_by(|&&p, &&q| {
                    (b.vertices[p as usize] - target)
                        .norm_squared()
                        .total_cmp(&(b.vertices[q as usize] - target).norm_squared())
                })
                .unwrap_or(&v)
        })
        .collect();
    wall(b, &ring, &partner);
}

/// A closed box `centre +- half` whose six faces are `n x n` grids sharing their edges.
fn grid_box(b: &mut Builder, centre: V3, half: V3, n: usize, label: u8) {
    b.part(label);
    let n = n.max(1);
    let mut index: BTreeMap<[usize; 3], u32> = BTreeMap::new();
    let mut vertex = |b: &mut Builder, g: [usize; 3]| -> u32 {
        *index.entry(g).or_insert_with(|| {
            let t = |k: usize| -1.0 + 2.0 * g[k] as f64 / n as f64;
            let p = v3(t(0), t(1), t(2));
            b.push(centre + p.component_mul(&half))
        })
    };
    // For each face: the axis it is normal to, its side, and two in-face axes (u, v) with
    // u x v along the outward normal.
    for (axis, side) in [(0usize, 0usize), (0, 1), (1, 0), (1, 1), (2, 0), (2, 1)] {
        let (mut u, mut w) = ((axis + 1) % 3, (axis + 2) % 3);
        if side == 0 {
            std::mem::swap(&mut u, &mut w);
        }
        let at = |i: usize, j: usize| {
            let mut g = [0usize; 3];
            g[axis] = side * n;
            g[u] = i;
            g[w] = j;
            g
        };
        for i in 0..n {
            for j in 0..n {
                let p00 = vertex(b, at(i, j));
                let p10 = vertex(b, at(i + 1, j));
                let p11 = vertex(b, at(i + 1, j + 1));
                let p01 = vertex(b, at(i, j + 1));
                b.tri(p00, p10, p11);
                b.tri(p00, p11, p01);
            }
        }
    }
}

/// A mug whose handle grows out of its wall: a 48-sided body (each wall strip between two
/// rulings is planar) and a handle bridging two patches of one strip, a real hole between.
pub(super) fn fused_mug(b: &mut Builder, r: &mut Rng) {
    const HANDLE: u8 = 1;
    const BODY: u8 = 2;
    const SEGMENTS: usize = 48;
    const ROWS: usize = 18;
    let radius = r.range(0.32, 0.45);
    let height = r.range(0.8, 1.2);
    let wall_m = r.range(0.03, 0.045);
    let floor = r.range(0.05, 0.08);
    // The lathe profile, counter-clockwise around the solid's cross-section: outer wall in
    // ROWS equal steps (the handle picks rows of it), rim, inner wall, floor.
    let mut profile: Vec<[f64; 2]> = vec![[0.0, 0.0]];
    for k in 0..=ROWS {
        profile.push([radius, height * k as f64 / ROWS as f64]);
    }
    profile.push([radius - wall_m, height]);
    for k in 1..=6 {
        let h = height - (height - floor) * k as f64 / 6.0;
        profile.push([radius - wall_m, h]);
    }
    profile.push([0.0, floor]);
    super::prim::lathe(
        b.part(BODY),
        &super::prim::Place::at(V3::zeros()),
        &profile,
        SEGMENTS,
    );
    // The strip between rulings at angles 0 and one segment: its outward normal points along
    // the bisecting angle (the lathe runs from +z towards +x).
    let step = std::f64::consts::TAU / SEGMENTS as f64;
    let (s0, c0) = (0.0f64).sin_cos();
    let (s1, c1) = step.sin_cos();
    let on_strip = |p: &V3, lo: f64, hi: f64| {
        let e0 = v3(radius * s0, 0.0, radius * c0);
        let e1 = v3(radius * s1, 0.0, radius * c1);
        let at_ruling = |e: V3| ((p.x - e.x).powi(2) + (p.z - e.z).powi(2)).sqrt() < 1e-9;
        (at_ruling(e0) || at_ruling(e1)) && p.y >= lo - 1e-9 && p.y <= hi + 1e-9
    };
    let row = height / ROWS as f64;
    let (a0, b0) = (r.below(3) as usize + 11, r.below(3) as usize + 3);
    let top = (a0 as f64 * row, (a0 + 3) as f64 * row);
    let bottom = (b0 as f64 * row, (b0 + 3) as f64 * row);
    let pa = patch_where(b, |p| on_strip(p, top.0, top.1));
    let pb = patch_where(b, |p| on_strip(p, bottom.0, bottom.1));
    // Rotation by +pi about the in-plane axis perpendicular to the rulings, through the
    // midpoint between the patches: takes the top patch onto the bottom one, bulging out.
    let centre_y = 0.25 * (top.0 + top.1 + bottom.0 + bottom.1);
    let mid =
        0.5 * (v3(radius * s0, centre_y, radius * c0) + v3(radius * s1, centre_y, radius * c1));
    let axis = Unit::new_normalize(v3(radius * (s1 - s0), 0.0, radius * (c1 - c0)));
    let turn = |theta: f64| {
        let rot = Rotation3::from_axis_angle(&axis, theta);
        move |p: V3| mid + rot * (p - mid)
    };
    let k = 16;
    let maps: Vec<Box<dyn Fn(V3) -> V3>> = (1..k)
        .map(|i| {
            Box::new(turn(std::f64::consts::PI * i as f64 / k as f64)) as Box<dyn Fn(V3) -> V3>
        })
        .collect();
    let refs: Vec<&dyn Fn(V3) -> V3> = maps.iter().map(|m| m.as_ref()).collect();
    let land = turn(std::f64::consts::PI);
    bridge(b, &pa, &pb, &refs, &land, HANDLE);
}

/// A chair in one piece: a grid seat out of whose underside grow four legs and out of whose
/// top, along its back edge, grows the back.
pub(super) fn fused_chair(b: &mut Builder, r: &mut Rng) {
    const BACK: u8 = 1;
    const SEAT: u8 = 2;
    const LEG: u8 = 3;
    const N: usize = 10;
    let (sw, st, sd) = (r.range(0.4, 0.55), r.range(0.04, 0.07), r.range(0.4, 0.55));
    let seat_y = r.range(0.8, 1.1);
    let leg_len = seat_y - st;
    let back_h = r.range(0.8, 1.2);
    grid_box(b, v3(0.0, seat_y, 0.0), v3(sw, st, sd), N, SEAT);
    let cell = |half: f64| 2.0 * half / N as f64;
    let (bottom, top) = (seat_y - st, seat_y + st);
    let eps = 1e-9;
    // One leg per corner, inset by one cell and two cells square.
    for (sx, sz) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
        let (x_in, x_out) = (sx * (sw - cell(sw)), sx * (sw - 3.0 * cell(sw)));
        let (z_in, z_out) = (sz * (sd - cell(sd)), sz * (sd - 3.0 * cell(sd)));
        let within = |v: f64, a: f64, c: f64| v >= a.min(c) - eps && v <= a.max(c) + eps;
        let patch = patch_where(b, |p| {
            (p.y - bottom).abs() < eps && within(p.x, x_in, x_out) && within(p.z, z_in, z_out)
        });
        let steps: Vec<Box<dyn Fn(V3) -> V3>> = (1..=6)
            .map(|k| {
                let dy = leg_len * k as f64 / 6.0;
                Box::new(move |p: V3| p - v3(0.0, dy, 0.0)) as Box<dyn Fn(V3) -> V3>
            })
            .collect();
        let refs: Vec<&dyn Fn(V3) -> V3> = steps.iter().map(|m| m.as_ref()).collect();
        extrude(b, &patch, &refs, LEG);
    }
    // The back: the top face's strip along the back edge (z = -sd), one cell deep.
    let patch = patch_where(b, |p| {
        (p.y - top).abs() < eps && p.z <= -sd + cell(sd) + eps
    });
    let steps: Vec<Box<dyn Fn(V3) -> V3>> = (1..=8)
        .map(|k| {
            let dy = back_h * k as f64 / 8.0;
            Box::new(move |p: V3| p + v3(0.0, dy, 0.0)) as Box<dyn Fn(V3) -> V3>
        })
        .collect();
    let refs: Vec<&dyn Fn(V3) -> V3> = steps.iter().map(|m| m.as_ref()).collect();
    extrude(b, &patch, &refs, BACK);
}

/// A lamp in one piece: a flat base, a tube growing out of its centre and a shade flaring out
/// of the tube's top.
pub(super) fn fused_lamp(b: &mut Builder, r: &mut Rng) {
    const BASE: u8 = 1;
    const SHADE: u8 = 2;
    const TUBE: u8 = 4;
    const N: usize = 8;
    let (bw, bt) = (r.range(0.25, 0.35), r.range(0.04, 0.07));
    let tube_h = r.range(0.9, 1.4);
    let (shade_h, flare) = (r.range(0.3, 0.45), r.range(3.0, 4.5));
    grid_box(b, v3(0.0, bt, 0.0), v3(bw, bt, bw), N, BASE);
    let top = 2.0 * bt;
    let eps = 1e-9;
    let cell = 2.0 * bw / N as f64;
    let patch = patch_where(b, |p| {
        (p.y - top).abs() < eps && p.x.abs() <= cell + eps && p.z.abs() <= cell + eps
    });
    let steps: Vec<Box<dyn Fn(V3) -> V3>> = (1..=10)
        .map(|k| {
            let dy = tube_h * k as f64 / 10.0;
            Box::new(move |p: V3| p + v3(0.0, dy, 0.0)) as Box<dyn Fn(V3) -> V3>
        })
        .collect();
    let refs: Vec<&dyn Fn(V3) -> V3> = steps.iter().map(|m| m.as_ref()).collect();
    let cap = extrude(b, &patch, &refs, TUBE);
    // The shade: the tube's cap swept up while its cross-section grows about the tube axis.
    let steps: Vec<Box<dyn Fn(V3) -> V3>> = (1..=6)
        .map(|k| {
            let t = k as f64 / 6.0;
            let (dy, s) = (shade_h * t, 1.0 + (flare - 1.0) * t);
            Box::new(move |p: V3| v3(p.x * s, p.y + dy, p.z * s)) as Box<dyn Fn(V3) -> V3>
        })
        .collect();
    let refs: Vec<&dyn Fn(V3) -> V3> = steps.iter().map(|m| m.as_ref()).collect();
    extrude(b, &cap, &refs, SHADE);
}

/// Builds the fused variant of `category` into `b`; false for a category without one.
pub(super) fn build_fused(category: &str, b: &mut Builder, r: &mut Rng) -> bool {
    match category {
        "mug" => fused_mug(b, r),
        "chair" => fused_chair(b, r),
        "lamp" => fused_lamp(b, r),
        _ => return false,
    }
    true
}
