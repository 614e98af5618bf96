//! Closed, outward-wound mesh primitives (lathes, sweeps, extrusions, boxes) written into a
//! part-labelled mesh builder; every primitive owns its vertices, so each is watertight alone.
//!
//! Winding convention: a primitive is a stack of rings of `m` vertices. When ring vertices run
//! counter-clockwise around the direction from one ring to the next, the triangle
//! `(ring_i[j], ring_i[j+1], ring_{i+1}[j])` faces outwards; all primitives are written in that
//! form, and placements only use linear maps with positive determinant, which keep it.

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

pub(crate) type V3 = Vector3<f64>;

pub(crate) fn v3(x: f64, y: f64, z: f64) -> V3 {
    Vector3::new(x, y, z)
}

/// Radii below this are treated as lying on the lathe axis (poles).
const AXIS_EPS: f64 = 1e-12;

/// A mesh under construction, with the part label of each triangle.
#[derive(Debug, Clone, Default)]
pub(crate) struct Builder {
    pub(crate) vertices: Vec<V3>,
    pub(crate) triangles: Vec<[u32; 3]>,
    pub(crate) labels: Vec<u8>,
    label: u8,
}

/// How a ring stack is closed at one end.
#[derive(Debug, Clone, Copy)]
pub(crate) enum End {
    /// A fan to this point (a pole of a lathe, or the centre of a star-shaped cap).
    Fan(V3),
    /// A fan to the mean of the end ring (caps of convex rings).
    Centroid,
    /// The last ring joins the first (tori); both ends must say so.
    Loop,
}

impl Builder {
    pub(crate) fn with_capacity(vertices: usize, triangles: usize) -> Self {
        Self {
            vertices: Vec::with_capacity(vertices),
            triangles: Vec::with_capacity(triangles),
            labels: Vec::with_capacity(triangles),
            label: 1,
        }
    }

    /// Sets the local part label of the triangles written next.
    pub(crate) fn part(&mut self, label: u8) -> &mut Self {
        self.label = label;
        self
    }

    /// The current vertex count, to transform what is written after it.
    pub(crate) fn mark(&self) -> usize {
        self.vertices.len()
    }

    pub(crate) fn push(&mut self, p: V3) -> u32 {
        self.vertices.push(p);
        (self.vertices.len() - 1) as u32
    }

    pub(crate) fn tri(&mut self, a: u32, b: u32, c: u32) {
        self.triangles.push([a, b, c]);
        self.labels.push(self.label);
    }

    /// Maps every vertex written since `mark` through `place`.
    pub(crate) fn place_since(&mut self, mark: usize, place: &Place) {
        for p in &mut self.vertices[mark..] {
            *p = place.apply(*p);
        }
    }

    /// Bends the vertices written since `mark`; `f` must keep orientation (positive Jacobian),
    /// e.g. adding a function of the other coordinates to one coordinate.
    pub(crate) fn deform_since(&mut self, mark: usize, f: impl Fn(V3) -> V3) {
        for p in &mut self.vertices[mark..] {
            *p = f(*p);
        }
    }

    /// Writes `rows` rings of `m` vertices given by `point(row, j)` and closes the ends.
    pub(crate) fn rings(
        &mut self,
        rows: usize,
        m: usize,
        start: End,
        end: End,
        mut point: impl FnMut(usize, usize) -> V3,
    ) {
        if rows == 0 || m < 3 {
            return;
        }
        let base = self.vertices.len() as u32;
        for i in 0..rows {
            for j in 0..m {
                let p = point(i, j);
                self.vertices.push(p);
            }
        }
        let m32 = m as u32;
        let ring = |i: usize| base + (i as u32) * m32;
        let looped = matches!(start, End::Loop);
        let strips = if looped { rows } else { rows - 1 };
        for i in 0..strips {
            let (r0, r1) = (ring(i), ring((i + 1) % rows));
            for j in 0..m32 {
                let j1 = (j + 1) % m32;
                self.tri(r0 + j, r0 + j1, r1 + j);
                self.tri(r0 + j1, r1 + j1, r1 + j);
            }
        }
        if looped {
            return;
        }
        if let Some(c) = self.cap_centre(start, ring(0), m) {
            let r0 = ring(0);
            for j in 0..m32 {
                self.tri(c, r0 + (j + 1) % m32, r0 + j);
            }
        }
        if let Some(c) = self.cap_centre(end, ring(rows - 1), m) {
            let r = ring(rows - 1);
            for j in 0..m32 {
                self.tri(c, r + j, r + (j + 1) % m32);
            }
        }
    }

    fn cap_centre(&mut self, end: End, ring: u32, m: usize) -> Option<u32> {
        match end {
            End::Fan(p) => Some(self.push(p)),
            End::Centroid => {
                let s = ring as usize;
                let sum: V3 = self.vertices[s..s + m].iter().sum();
                Some(self.push(sum / m as f64))
            }
            End::Loop => None,
        }
    }
}

/// An orientation-preserving affine map `world_from_local` (`lin` has positive determinant).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Place {
    lin: Matrix3<f64>,
    origin: V3,
}

impl Place {
    pub(crate) fn at(origin: V3) -> Self {
        Self {
            lin: Matrix3::identity(),
            origin,
        }
    }

    /// Local axes given as world vectors (they may be scaled; `x . (y x z)` must be > 0).
    pub(crate) fn axes(origin: V3, x: V3, y: V3, z: V3) -> Self {
        Self {
            lin: Matrix3::from_columns(&[x, y, z]),
            origin,
        }
    }

    /// Local +y along `a -> b` (unit length), origin at `a`.
    pub(crate) fn along(a: V3, b: V3) -> Self {
        let y = (b - a).try_normalize(AXIS_EPS).unwrap_or_else(V3::y);
        let (x, z) = perpendiculars(y);
        Self::axes(a, x, y, z)
    }

    /// Local axes x, y, z become world x, z, -y: local xy is the horizontal plane, local +z down.
    pub(crate) fn flat(origin: V3) -> Self {
        Self::axes(origin, V3::x(), V3::z(), -V3::y())
    }

    /// Local axes x, y, z become world z, y, -x: local xy is the side (z, y) plane of the object.
    pub(crate) fn side(origin: V3) -> Self {
        Self::axes(origin, V3::z(), V3::y(), -V3::x())
    }

    /// Local +y to world +z (noses, fuselages, barrels pointing to the front).
    pub(crate) fn forward(origin: V3) -> Self {
        Self::axes(origin, V3::x(), V3::z(), -V3::y())
    }

    /// Scales local coordinates before placing.
    pub(crate) fn scaled(mut self, s: V3) -> Self {
        self.lin *= Matrix3::from_diagonal(&s);
        self
    }

    /// Rotates local coordinates (about the local origin) before placing.
    pub(crate) fn rotated(mut self, axis: V3, angle: f64) -> Self {
        let r = Rotation3::from_axis_angle(&Unit::new_normalize(axis), angle);
        self.lin *= r.matrix();
        self
    }

    pub(crate) fn apply(&self, p: V3) -> V3 {
        self.lin * p + self.origin
    }
}

/// Two unit vectors completing `y` to a right-handed frame (x, y, z).
pub(crate) fn perpendiculars(y: V3) -> (V3, V3) {
    let helper = if y.x.abs() < 0.9 { V3::x() } else { V3::z() };
    let z = helper.cross(&y).normalize();
    let x = y.cross(&z);
    (x, z)
}

/// A surface of revolution about local +y of a profile `[r, h]` that runs counter-clockwise
/// around the solid's cross-section in the (r, h) half-plane. An end with `r == 0` becomes a
/// pole; an end off the axis is capped flat.
pub(crate) fn lathe(b: &mut Builder, place: &Place, profile: &[[f64; 2]], segments: usize) {
    let mut rings = profile;
    let mut start = End::Centroid;
    let mut end = End::Centroid;
    if let Some((first, rest)) = rings.split_first()
        && first[0] <= AXIS_EPS
    {
        start = End::Fan(v3(0.0, first[1], 0.0));
        rings = rest;
    }
    if let Some((last, rest)) = rings.split_last()
        && last[0] <= AXIS_EPS
    {
        end = End::Fan(v3(0.0, last[1], 0.0));
        rings = rest;
    }
    let mark = b.mark();
    lathe_rings(b, rings, segments, start, end);
    b.place_since(mark, place);
}

/// A lathe of a closed profile loop that never touches the axis (rings, tubes, open shades).
pub(crate) fn lathe_loop(b: &mut Builder, place: &Place, profile: &[[f64; 2]], segments: usize) {
    let mark = b.mark();
    lathe_rings(b, profile, segments, End::Loop, End::Loop);
    b.place_since(mark, place);
}

fn lathe_rings(b: &mut Builder, rings: &[[f64; 2]], segments: usize, start: End, end: End) {
    let step = std::f64::consts::TAU / segments as f64;
    b.rings(rings.len(), segments, start, end, |i, j| {
        let [r, h] = rings[i];
        let (s, c) = (j as f64 * step).sin_cos();
        // Counter-clockwise about +y: from +z towards +x.
        v3(r * s, h, r * c)
    });
}

/// Inserts points so that no profile segment is longer than `max_len` (keeps triangles from
/// becoming needles and spreads the triangle budget over the surface).
pub(crate) fn refine(profile: &[[f64; 2]], max_len: f64) -> Vec<[f64; 2]> {
    let mut out = Vec::with_capacity(profile.len() * 4);
    for w in profile.windows(2) {
        let (a, c) = (w[0], w[1]);
        let len = ((c[0] - a[0]).powi(2) + (c[1] - a[1]).powi(2)).sqrt();
        let n = ((len / max_len).ceil() as usize).max(1);
        for k in 0..n {
            let t = k as f64 / n as f64;
            out.push([a[0] + (c[0] - a[0]) * t, a[1] + (c[1] - a[1]) * t]);
        }
    }
    if let Some(last) = profile.last() {
        out.push(*last);
    }
    out
}

/// A capped frustum (cone when a radius is 0) from `a` (radius `ra`) to `c` (radius `rc`).
pub(crate) fn frustum(b: &mut Builder, a: V3, c: V3, ra: f64, rc: f64, segments: usize) {
    let h = (c - a).norm();
    let mut profile = [[0.0; 2]; 4];
    let mut n = 0;
    let mut push = |p: [f64; 2]| {
        profile[n] = p;
        n += 1;
    };
    push([0.0, 0.0]);
    if ra > AXIS_EPS {
        push([ra, 0.0]);
    }
    if rc > AXIS_EPS {
        push([rc, h]);
    }
    push([0.0, h]);
    lathe(b, &Place::along(a, c), &profile[..n], segments);
}

pub(crate) fn cylinder(b: &mut Builder, a: V3, c: V3, radius: f64, segments: usize) {
    frustum(b, a, c, radius, radius, segments);
}

/// The unit sphere mapped by `place` (an ellipsoid when `place` scales).
pub(crate) fn sphere(b: &mut Builder, place: &Place, segments: usize) {
    let stacks = (segments / 2).max(2);
    let mark = b.mark();
    let step = std::f64::consts::PI / stacks as f64;
    b.rings(
        stacks - 1,
        segments,
        End::Fan(v3(0.0, -1.0, 0.0)),
        End::Fan(v3(0.0, 1.0, 0.0)),
        |i, j| {
            let (sp, cp) = ((i + 1) as f64 * step).sin_cos();
            let (s, c) = (j as f64 * std::f64::consts::TAU / segments as f64).sin_cos();
            v3(sp * s, -cp, sp * c)
        },
    );
    b.place_since(mark, place);
}

/// An ellipsoid with semi-axes `radii` along the world axes.
pub(crate) fn ellipsoid(b: &mut Builder, centre: V3, radii: V3, segments: usize) {
    sphere(b, &Place::at(centre).scaled(radii), segments);
}

/// The cube `[-1, 1]^3` mapped by `place`, each face cut into `n x n` strips.
pub(crate) fn cuboid(b: &mut Builder, place: &Place, n: usize) {
    let n = n.max(1);
    let corners = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];
    let mark = b.mark();
    b.rings(n + 1, 4 * n, End::Centroid, End::Centroid, |i, j| {
        let (side, k) = (j / n, j % n);
        let (p, q) = (corners[side], corners[(side + 1) % 4]);
        let t = k as f64 / n as f64;
        let z = -1.0 + 2.0 * i as f64 / n as f64;
        v3(p[0] + (q[0] - p[0]) * t, p[1] + (q[1] - p[1]) * t, z)
    });
    b.place_since(mark, place);
}

/// An axis-aligned box.
pub(crate) fn aabox(b: &mut Builder, centre: V3, half: V3, n: usize) {
    cuboid(b, &Place::at(centre).scaled(half), n);
}

/// A tube of elliptical cross-section swept along `path`: semi-axis `ra` along the transported
/// normal (started from `hint` projected off the first tangent), `rb` along the binormal.
/// `closed` joins the end to the start (tori); otherwise both ends are capped.
pub(crate) fn sweep(
    b: &mut Builder,
    path: &[V3],
    closed: bool,
    m: usize,
    hint: V3,
    radii: impl Fn(usize) -> (f64, f64),
) {
    let n = path.len();
    if n < 2 {
        return;
    }
    let tangent = |i: usize| -> V3 {
        let (p, q) = if closed {
            (path[(i + n - 1) % n], path[(i + 1) % n])
        } else {
            (path[i.saturating_sub(1)], path[(i + 1).min(n - 1)])
        };
        (q - p).try_normalize(AXIS_EPS).unwrap_or_else(V3::y)
    };
    let mut frames: Vec<(V3, V3)> = Vec::with_capacity(n);
    let mut normal = hint;
    for i in 0..n {
        let t = tangent(i);
        let projected = normal - t * normal.dot(&t);
        normal = projected
            .try_normalize(AXIS_EPS)
            .unwrap_or_else(|| perpendiculars(t).0);
        frames.push((normal, t.cross(&normal)));
    }
    let (start, end) = if closed {
        (End::Loop, End::Loop)
    } else {
        (End::Centroid, End::Centroid)
    };
    let step = std::f64::consts::TAU / m as f64;
    b.rings(n, m, start, end, |i, j| {
        let (nrm, bin) = frames[i];
        let (ra, rb) = radii(i);
        let (s, c) = (j as f64 * step).sin_cos();
        path[i] + nrm * (ra * c) + bin * (rb * s)
    });
}

/// Points on the elliptical arc `centre + ax cos(t) + ay sin(t)` for t in `[t0, t1]`.
pub(crate) fn arc(centre: V3, ax: V3, ay: V3, t0: f64, t1: f64, n: usize) -> Vec<V3> {
    (0..=n)
        .map(|k| {
            let t = t0 + (t1 - t0) * k as f64 / n as f64;
            centre + ax * t.cos() + ay * t.sin()
        })
        .collect()
}

/// A torus about local +z (major radius `major`, tube radius `minor`), mapped by `place`.
pub(crate) fn torus(
    b: &mut Builder,
    place: &Place,
    major: f64,
    minor: f64,
    around: usize,
    m: usize,
) {
    let mark = b.mark();
    let path = arc(
        V3::zeros(),
        V3::x() * major,
        V3::y() * major,
        0.0,
        std::f64::consts::TAU,
        around,
    );
    // The arc repeats its first point at the end; a closed sweep must not.
    sweep(b, &path[..around], true, m, V3::z(), |_| (minor, minor));
    b.place_since(mark, place);
}

/// A polygon in local xy (either winding; star-shaped about its area centroid) extruded from
/// `z0` to `z1 > z0` in `layers` slices, mapped by `place`.
pub(crate) fn extrude(
    b: &mut Builder,
    place: &Place,
    polygon: &[[f64; 2]],
    z0: f64,
    z1: f64,
    layers: usize,
) {
    let m = polygon.len();
    if m < 3 {
        return;
    }
    let (area2, cx, cy) = polygon_moments(polygon);
    let ccw = area2 > 0.0;
    let vertex = |j: usize| if ccw { polygon[j] } else { polygon[m - 1 - j] };
    let layers = layers.max(1);
    let mark = b.mark();
    b.rings(
        layers + 1,
        m,
        End::Fan(v3(cx, cy, z0)),
        End::Fan(v3(cx, cy, z1)),
        |i, j| {
            let [x, y] = vertex(j);
            v3(x, y, z0 + (z1 - z0) * i as f64 / layers as f64)
        },
    );
    b.place_since(mark, place);
}

/// Twice the signed area and the area centroid of a polygon.
fn polygon_moments(polygon: &[[f64; 2]]) -> (f64, f64, f64) {
    let m = polygon.len();
    let (mut a2, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for j in 0..m {
        let [x0, y0] = polygon[j];
        let [x1, y1] = polygon[(j + 1) % m];
        let cross = x0 * y1 - x1 * y0;
        a2 += cross;
        cx += (x0 + x1) * cross;
        cy += (y0 + y1) * cross;
    }
    if a2.abs() <= AXIS_EPS {
        let n = m as f64;
        let sx: f64 = polygon.iter().map(|p| p[0]).sum();
        let sy: f64 = polygon.iter().map(|p| p[1]).sum();
        return (a2, sx / n, sy / n);
    }
    (a2, cx / (3.0 * a2), cy / (3.0 * a2))
}

/// Points along each edge of a polygon so no edge is longer than `max_len` (for extrusions
/// whose sides would otherwise be a few long needles).
pub(crate) fn refine_loop(polygon: &[[f64; 2]], max_len: f64) -> Vec<[f64; 2]> {
    let m = polygon.len();
    let mut out = Vec::with_capacity(m * 4);
    for j in 0..m {
        let (a, c) = (polygon[j], polygon[(j + 1) % m]);
        let len = ((c[0] - a[0]).powi(2) + (c[1] - a[1]).powi(2)).sqrt();
        let n = ((len / max_len).ceil() as usize).max(1);
        for k in 0..n {
            let t = k as f64 / n as f64;
            out.push([a[0] + (c[0] - a[0]) * t, a[1] + (c[1] - a[1]) * t]);
        }
    }
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use langshape_geometry::Mesh;
    use std::collections::HashMap;

    fn to_mesh(b: &Builder) -> Mesh {
        Mesh::new(
            b.vertices
                .iter()
                .map(|p| [p.x as f32, p.y as f32, p.z as f32])
                .collect(),
            b.triangles.clone(),
        )
    }

    /// Every undirected edge is used by exactly two triangles, once in each direction.
    pub(crate) fn assert_closed(m: &Mesh) {
        let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
        for t in &m.triangles {
            assert!(
                t[0] != t[1] && t[1] != t[2] && t[0] != t[2],
                "degenerate {t:?}"
            );
            for k in 0..3 {
                let (a, c) = (t[k], t[(k + 1) % 3]);
                let key = (a.min(c), a.max(c));
                *edges.entry(key).or_default() += if a < c { 1 } else { -1 };
            }
        }
        let mut uses: HashMap<(u32, u32), usize> = HashMap::new();
        for t in &m.triangles {
            for k in 0..3 {
                let (a, c) = (t[k], t[(k + 1) % 3]);
                *uses.entry((a.min(c), a.max(c))).or_default() += 1;
            }
        }
        for (e, n) in &uses {
            assert_eq!(*n, 2, "edge {e:?} used {n} times");
            assert_eq!(edges[e], 0, "edge {e:?} not used in opposite directions");
        }
    }

    fn check(b: &Builder, volume: f64, tol: f64) {
        let m = to_mesh(b);
        m.validate().unwrap();
        assert_closed(&m);
        let v = m.signed_volume();
        assert!(v > 0.0, "volume {v}");
        assert!((v - volume).abs() <= tol * volume, "volume {v} vs {volume}");
        assert!(m.triangle_areas().iter().all(|&a| a > 0.0));
    }

    use std::f64::consts::PI;

    #[test]
    fn box_volume_exact() {
        let mut b = Builder::default();
        let place = Place::at(v3(0.3, -1.0, 2.0))
            .rotated(v3(1.0, 2.0, 0.5), 0.7)
            .scaled(v3(0.5, 1.0, 2.0));
        cuboid(&mut b, &place, 3);
        check(&b, 8.0, 1e-5);
    }

    #[test]
    fn cylinder_and_cone_volume() {
        let mut b = Builder::default();
        cylinder(&mut b, v3(1.0, 0.0, 0.0), v3(1.0, 1.0, 2.0), 0.5, 128);
        check(&b, PI * 0.25 * 5f64.sqrt(), 2e-3);
        let mut b = Builder::default();
        frustum(&mut b, v3(0.0, 0.0, 0.0), v3(0.0, 0.0, -2.0), 1.0, 0.0, 128);
        check(&b, PI * 2.0 / 3.0, 2e-3);
    }

    #[test]
    fn sphere_and_ellipsoid_volume() {
        let mut b = Builder::default();
        ellipsoid(&mut b, v3(0.0, 1.0, 0.0), v3(1.0, 1.0, 1.0), 128);
        check(&b, 4.0 / 3.0 * PI, 2e-3);
        let mut b = Builder::default();
        ellipsoid(&mut b, v3(0.0, 1.0, 0.0), v3(1.0, 0.5, 2.0), 128);
        check(&b, 4.0 / 3.0 * PI, 2e-3);
    }

    #[test]
    fn torus_and_segment() {
        let mut b = Builder::default();
        let place = Place::along(v3(0.0, 0.0, 0.0), v3(1.0, 1.0, 0.0));
        torus(&mut b, &place, 1.0, 0.25, 128, 64);
        check(&b, 2.0 * PI * PI * 0.0625, 5e-3);
        let mut b = Builder::default();
        let path = arc(V3::zeros(), V3::x(), V3::y(), -2.0, 2.0, 64);
        sweep(&mut b, &path, false, 64, V3::z(), |_| (0.1, 0.2));
        // Pappus: area of the section times the path length of its centre.
        check(&b, PI * 0.02 * 4.0, 2e-2);
    }

    #[test]
    fn hollow_lathes_and_extrusion() {
        // A cup: cylinder of radius 1, height 2, minus an inner one of radius 0.9 from 0.1 up.
        let mut b = Builder::default();
        let profile = refine(
            &[
                [0.0, 0.0],
                [1.0, 0.0],
                [1.0, 2.0],
                [0.9, 2.0],
                [0.9, 0.1],
                [0.0, 0.1],
            ],
            0.2,
        );
        lathe(&mut b, &Place::at(V3::zeros()), &profile, 256);
        check(&b, PI * (2.0 - 0.81 * 1.9), 2e-3);
        // An open shade: a ring between radii 0.9 and 1 of height 1.
        let mut b = Builder::default();
        lathe_loop(
            &mut b,
            &Place::side(v3(0.0, 1.0, 0.0)),
            &[[1.0, 0.0], [1.0, 1.0], [0.9, 1.0], [0.9, 0.0]],
            256,
        );
        check(&b, PI * 0.19, 2e-3);
        // A clockwise L-shaped (star-shaped) polygon extruded by 0.5.
        let mut b = Builder::default();
        let poly = [
            [0.0, 0.0],
            [0.0, 2.0],
            [1.0, 2.0],
            [1.0, 1.0],
            [2.0, 1.0],
            [2.0, 0.0],
        ];
        extrude(
            &mut b,
            &Place::flat(V3::zeros()),
            &refine_loop(&poly, 0.3),
            0.0,
            0.5,
            3,
        );
        check(&b, 1.5, 1e-5);
    }
}
