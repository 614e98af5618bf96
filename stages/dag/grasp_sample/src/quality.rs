//! Antipodal grasp quality: the force-closure friction coefficient and the Ferrari-Canny L1
//! force-only metric of two point contacts with friction.

use langshape_geometry::directions::perpendicular;
use nalgebra::Vector3;

/// Smallest friction coefficient at which contacts at `a` and `b` with outward normals
/// `n_a`, `n_b` are force-closure: the contact line must lie inside both friction cones, so
/// mu = tan of the larger angle between the line and an inward normal. Infinite when the line
/// leaves through a contact's outside (angle >= 90 degrees).
pub fn force_closure_mu(
    a: &Vector3<f64>,
    n_a: &Vector3<f64>,
    b: &Vector3<f64>,
    n_b: &Vector3<f64>,
) -> f64 {
    let d = b - a;
    let len = d.norm();
    if len <= 0.0 {
        return f64::INFINITY;
    }
    let v = d / len;
    // Inward normal at a is -n_a, the line goes a -> b; at b it goes b -> a and the inward
    // normal is -n_b.
    let cos_a = (-v).dot(n_a).clamp(-1.0, 1.0);
    let cos_b = v.dot(n_b).clamp(-1.0, 1.0);
    let cos = cos_a.min(cos_b);
    if cos <= 0.0 {
        return f64::INFINITY;
    }
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    sin / cos
}

/// Ferrari-Canny L1 metric on forces only: the radius of the largest ball around the origin
/// inside the convex hull of the two contacts' friction-cone edges (unit normal force plus
/// `mu` times a tangent, `faces` edges per cone). 0 when the origin is not strictly inside.
///
/// With two contacts there are at most 2 * 64 points; the hull's facets are found by testing
/// every triple, which needs no allocation and is exact (a few microseconds at 8 faces).
pub fn ferrari_canny_l1(n_a: &Vector3<f64>, n_b: &Vector3<f64>, mu: f64, faces: u32) -> f64 {
    const MAX: usize = 128;
    let faces = (faces as usize).clamp(3, MAX / 2);
    let mut pts = [Vector3::zeros(); MAX];
    let mut n = 0;
    for normal in [n_a, n_b] {
        let inward = -normal;
        let t1 = perpendicular(&inward);
        let t2 = inward.cross(&t1);
        for j in 0..faces {
            let phi = std::f64::consts::TAU * j as f64 / faces as f64;
            pts[n] = inward + (t1 * phi.cos() + t2 * phi.sin()) * mu;
            n += 1;
        }
    }
    let pts = &pts[..n];
    let eps = 1e-9;
    let mut best = f64::INFINITY;
    let mut found = false;
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let normal = (pts[j] - pts[i]).cross(&(pts[k] - pts[i]));
                let len = normal.norm();
                if len < 1e-12 {
                    continue;
                }
                let u = normal / len;
                let d = u.dot(&pts[i]);
                let (mut above, mut below) = (false, false);
                for p in pts {
                    let s = u.dot(p) - d;
                    above |= s > eps;
                    below |= s < -eps;
                    if above && below {
                        break;
                    }
                }
                if above && below {
                    continue;
                }
                // A facet: the origin's distance to its plane, signed positive inside.
                let inside = if above { -d } else { d };
                found = true;
                if inside <= eps {
                    return 0.0;
                }
                best = best.min(inside);
            }
        }
    }
    if found { best } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn antipodal_contacts_need_no_friction_and_score_the_cone_radius() {
        let a = Vector3::new(0.0, -0.02, 0.0);
        let b = Vector3::new(0.0, 0.02, 0.0);
        let (na, nb) = (Vector3::new(0.0, -1.0, 0.0), Vector3::new(0.0, 1.0, 0.0));
        assert!(force_closure_mu(&a, &na, &b, &nb) < 1e-12);
        let q = ferrari_canny_l1(&na, &nb, 0.4, 8);
        // Octagonal prism of circumradius 0.4 (cones share their tangent basis up to a
        // reflection): the in-radius is between 0.4 cos(pi/8) and 0.4.
        assert!(
            q > 0.4 * (std::f64::consts::PI / 8.0).cos() - 1e-6 && q <= 0.4 + 1e-9,
            "{q}"
        );
        // Tilting one normal by 30 degrees needs mu = tan 30 and lowers the metric.
        let t = 30f64.to_radians();
        let nb2 = Vector3::new(t.sin(), t.cos(), 0.0);
        let mu = force_closure_mu(&a, &na, &b, &nb2);
        assert!((mu - t.tan()).abs() < 1e-9, "{mu}");
        let q2 = ferrari_canny_l1(&na, &nb2, 0.4, 8);
        assert!(q2 < q && q2 >= 0.0, "{q2} {q}");
        // Beyond the cone (atan 0.4 = 21.8 degrees of total misalignment) no force closure.
        let t = 60f64.to_radians();
        let nb3 = Vector3::new(t.sin(), t.cos(), 0.0);
        assert_eq!(ferrari_canny_l1(&na, &nb3, 0.4, 8), 0.0);
        // Same-side normals: not force-closure at any friction.
        assert!(force_closure_mu(&a, &na, &b, &na).is_infinite());
    }
}
