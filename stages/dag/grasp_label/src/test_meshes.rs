//! Small closed meshes with closed-form geometry for the unit tests: an extruded polygon and
//! a block with a V notch.

/// A closed prism: the counter-clockwise polygon `xy_m` (star-shaped about its vertex
/// mean) extruded from z = 0 to `height_m`, caps fanned from their centres.
pub(crate) fn prism(xy_m: &[[f32; 2]], height_m: f32) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let n = xy_m.len() as u32;
    let mut v: Vec<[f32; 3]> = Vec::new();
    for z in [0.0, height_m] {
        v.extend(xy_m.iter().map(|p| [p[0], p[1], z]));
    }
    let c = xy_m
        .iter()
        .fold([0.0f32; 2], |a, p| [a[0] + p[0], a[1] + p[1]]);
    let c = [c[0] / n as f32, c[1] / n as f32];
    v.push([c[0], c[1], 0.0]);
    v.push([c[0], c[1], height_m]);
    let (c0, c1) = (2 * n, 2 * n + 1);
    let mut t = Vec::new();
    for i in 0..n {
        let j = (i + 1) % n;
        t.push([c0, j, i]);
        t.push([c1, n + i, n + j]);
        t.push([i, j, n + j]);
        t.push([i, n + j, n + i]);
    }
    (v, t)
}

/// A 6 x 5 x 2 cm block with a V notch 1.5 cm deep and 2 cm wide in its top (y = 5 cm).
pub(crate) fn notched_block() -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let cm = |x: f32, y: f32| [x * 0.01, y * 0.01];
    prism(
        &[
            cm(0.0, 0.0),
            cm(6.0, 0.0),
            cm(6.0, 5.0),
            cm(4.0, 5.0),
            cm(3.0, 3.5),
            cm(2.0, 5.0),
            cm(0.0, 5.0),
        ],
        0.02,
    )
}
