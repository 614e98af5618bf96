//! One generator per ShapeNet-part category: random proportions, every part present, built from
//! the primitives in model units (normalised to a unit diagonal afterwards by the caller).
//!
//! Axes follow ShapeNetCore v2: +Y up, the front of the object towards +Z. Part labels are the
//! local (1-based) labels of `langshape_schema::CATEGORIES`.
//!
//! The generators live by kind in `carried`, `furniture`, `vehicles`, `aircraft` and `tools`;
//! this module dispatches on the category name and holds the small helpers they share.

use langshape_geometry::Rng;

use super::aircraft::{airplane, rocket};
use super::carried::{bag, cap, earphone, mug};
use super::furniture::{chair, lamp, laptop, table};
use super::prim::{Builder, Place, V3, aabox, cuboid, sphere, v3};
use super::tools::{guitar, knife, pistol};
use super::vehicles::{car, motorbike, skateboard};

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

/// True with probability `p` (one draw).
pub(super) fn chance(r: &mut Rng, p: f64) -> bool {
    r.f64() < p
}

/// Uniform integer in `lo..=hi`.
pub(super) fn count(r: &mut Rng, lo: usize, hi: usize) -> usize {
    lo + r.below((hi - lo + 1) as u64) as usize
}

/// A box whose long axis runs from `a` to `c`, with half-sizes `hx` and `hz` across it.
pub(super) fn beam(b: &mut Builder, a: V3, c: V3, hx: f64, hz: f64, n: usize) {
    let half = 0.5 * (c - a).norm();
    let mid = 0.5 * (a + c);
    cuboid(b, &Place::along(mid, c).scaled(v3(hx, half, hz)), n);
}

/// Points on the quadratic Bezier curve through `p0`, `p2` pulled towards `p1`.
pub(super) fn bezier(p0: V3, p1: V3, p2: V3, n: usize) -> Vec<V3> {
    (0..=n)
        .map(|k| {
            let t = k as f64 / n as f64;
            let s = 1.0 - t;
            p0 * (s * s) + p1 * (2.0 * s * t) + p2 * (t * t)
        })
        .collect()
}

/// An ellipsoid with semi-axis `along` in direction `dir` and `across` perpendicular to it.
pub(super) fn spindle(
    b: &mut Builder,
    centre: V3,
    dir: V3,
    along: f64,
    across: f64,
    segments: usize,
) {
    let place = Place::along(centre, centre + dir).scaled(v3(across, along, across));
    sphere(b, &place, segments);
}
