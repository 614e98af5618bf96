//! Small analytic meshes built in-crate for the tests (no dependency on the source stage).

use std::f64::consts::TAU;

use langshape_geometry::Mesh;
use nalgebra::{Point3, Vector3};

pub use langshape_geometry::shapes::{box_mesh, uv_sphere};

/// A torus about z (major radius `big_r`, tube radius `r`), closed and outward-wound.
pub fn torus(big_r: f64, r: f64, major: u32, minor: u32) -> Mesh {
    let mut v = Vec::new();
    for i in 0..major {
        let u = TAU * i as f64 / major as f64;
        for j in 0..minor {
            let w = TAU * j as f64 / minor as f64;
            let rr = big_r + r * w.cos();
            v.push([
                (rr * u.cos()) as f32,
                (rr * u.sin()) as f32,
                (r * w.sin()) as f32,
            ]);
        }
    }
    let id = |i: u32, j: u32| (i % major) * minor + (j % minor);
    let mut t = Vec::new();
    for i in 0..major {
        for j in 0..minor {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i, j + 1), id(i + 1, j + 1));
            t.push([a, b, d]);
            t.push([a, d, c]);
        }
    }
    Mesh::new(v, t)
}

/// A tetrahedron whose apex leans far out, so its base is not a stable face.
pub fn tetra_leaning() -> Mesh {
    Mesh::new(
        vec![
            [0.0, 0.0, 0.0],
            [0.1, 0.0, 0.0],
            [0.0, 0.02, 0.0],
            [0.3, 0.01, 0.03],
        ],
        vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]],
    )
}

/// A mug-like test object of about 10k triangles: a torus "handle" attached to a sphere
/// "body" (two closed shells), with per-face labels 36 (body) and 37 (handle).
pub fn mug_like() -> (Mesh, Vec<u8>) {
    let mut body = uv_sphere(0.045, 80, 48);
    let n_body = body.triangles.len();
    let handle = torus(0.03, 0.008, 64, 16);
    let shifted = Mesh::new(
        handle
            .vertices
            .iter()
            .map(|v| [v[0] + 0.05, v[1], v[2]])
            .map(|v| [v[0], v[2], v[1]])
            .collect(),
        handle
            .triangles
            .iter()
            .map(|t| [t[0], t[2], t[1]])
            .collect(),
    );
    body.append(&shifted);
    let mut labels = vec![36u8; n_body];
    labels.resize(body.triangles.len(), 37);
    (body, labels)
}

/// Closest distance from `p` to triangle `abc` (Ericson, Real-Time Collision Detection 5.1.5).
pub fn point_triangle_distance(p: Point3<f64>, tri: [Point3<f64>; 3]) -> f64 {
    let [a, b, c] = tri;
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (p - a).norm();
    }
    let bp = p - b;
    let d3 = ab.dot(&bp);
    let d4 = ac.dot(&bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (p - b).norm();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (p - (a + ab * v)).norm();
    }
    let cp = p - c;
    let d5 = ab.dot(&cp);
    let d6 = ac.dot(&cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (p - c).norm();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (p - (a + ac * w)).norm();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (p - (b + (c - b) * w)).norm();
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    (p - (a + ab * v + ac * w)).norm()
}

/// Möller-Trumbore in f64: the ray parameter of the hit on triangle `abc`, if any.
pub fn ray_triangle(o: Point3<f64>, d: Vector3<f64>, tri: [Point3<f64>; 3]) -> Option<f64> {
    let [a, b, c] = tri;
    let e1 = b - a;
    let e2 = c - a;
    let pv = d.cross(&e2);
    let det = e1.dot(&pv);
    if det.abs() < 1e-18 {
        return None;
    }
    let inv = 1.0 / det;
    let tv = o - a;
    let u = tv.dot(&pv) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let qv = tv.cross(&e1);
    let v = d.dot(&qv) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(&qv) * inv;
    (t > 0.0).then_some(t)
}
