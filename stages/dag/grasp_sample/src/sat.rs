//! Oriented box against triangle mesh: the mesh BVH yields the triangles near the box's
//! bounding box, and a separating-axis test (Akenine-Moller's 13 axes) decides each one in
//! f64. Allocation-free, and several times faster than the generic shape-pair dispatch.

use langshape_geometry::Mesh;
use nalgebra::{Matrix3, Point3, Vector3};
use parry3d::bounding_volume::Aabb;
use parry3d::math::Vector;
use parry3d::shape::TriMesh;

/// Whether the box (half extents `h`, pose: rotation `r` whose columns are the box axes in the
/// mesh frame, centre `c`) touches any triangle of the mesh.
pub fn box_hits_mesh(
    mesh: &Mesh,
    trimesh: &TriMesh,
    r: &Matrix3<f64>,
    c: &Point3<f64>,
    h: &[f64; 3],
) -> bool {
    let mut ext = [0.0f64; 3];
    for (i, e) in ext.iter_mut().enumerate() {
        *e = (0..3).map(|j| r[(i, j)].abs() * h[j]).sum::<f64>();
    }
    // Slightly padded in f32 so rounding never drops a triangle the f64 test would keep.
    let pad = 1e-6;
    let aabb = Aabb::new(
        Vector::new(
            (c.x - ext[0] - pad) as f32,
            (c.y - ext[1] - pad) as f32,
            (c.z - ext[2] - pad) as f32,
        ),
        Vector::new(
            (c.x + ext[0] + pad) as f32,
            (c.y + ext[1] + pad) as f32,
            (c.z + ext[2] + pad) as f32,
        ),
    );
    let rt = r.transpose();
    trimesh.bvh().intersect_aabb(&aabb).any(|face| {
        let Some(t) = mesh.triangles.get(face as usize) else {
            return false;
        };
        let [a, b, cc] = mesh.triangle_points(*t);
        tri_box(
            &(rt * (a - c)),
            &(rt * (b - c)),
            &(rt * (cc - c)),
            &Vector3::new(h[0], h[1], h[2]),
        )
    })
}

/// Triangle (in the box frame) against the box centred at the origin with half extents `h`.
fn tri_box(v0: &Vector3<f64>, v1: &Vector3<f64>, v2: &Vector3<f64>, h: &Vector3<f64>) -> bool {
    // Box face normals.
    for k in 0..3 {
        let lo = v0[k].min(v1[k]).min(v2[k]);
        let hi = v0[k].max(v1[k]).max(v2[k]);
        if lo > h[k] || hi < -h[k] {
            return false;
        }
    }
    let e = [v1 - v0, v2 - v1, v0 - v2];
    // Triangle normal.
    let n = e[0].cross(&e[1]);
    let d = n.dot(v0);
    let rad = h.x * n.x.abs() + h.y * n.y.abs() + h.z * n.z.abs();
    if d.abs() > rad {
        return false;
    }
    // Edge x box axis cross products.
    for edge in &e {
        for k in 0..3 {
            let mut axis = Vector3::zeros();
            axis[k] = 1.0;
            let a = axis.cross(edge);
            let (p0, p1, p2) = (a.dot(v0), a.dot(v1), a.dot(v2));
            let r = h.x * a.x.abs() + h.y * a.y.abs() + h.z * a.z.abs();
            if p0.min(p1).min(p2) > r || p0.max(p1).max(p2) < -r {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separating_axes() {
        let h = Vector3::new(1.0, 1.0, 1.0);
        let t = |a: [f64; 3], b: [f64; 3], c: [f64; 3]| {
            tri_box(&Vector3::from(a), &Vector3::from(b), &Vector3::from(c), &h)
        };
        assert!(t([0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [0.0, 5.0, 0.0]));
        assert!(!t([2.0, 0.0, 0.0], [5.0, 0.0, 0.0], [2.0, 5.0, 0.0]));
        // A large triangle passing through the box without any vertex inside.
        assert!(t([-10.0, -10.0, 0.5], [10.0, -10.0, 0.5], [0.0, 10.0, 0.5]));
        // A vertical plane cutting off a box edge, or just missing it.
        assert!(!t([2.1, 0.0, -5.0], [0.0, 2.1, -5.0], [1.05, 1.05, 5.0]));
        assert!(t([1.9, 0.0, -5.0], [0.0, 1.9, -5.0], [0.95, 0.95, 5.0]));
    }
}
