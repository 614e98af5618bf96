//! Unit directions: a deterministic perpendicular and uniform draws inside a cone, shared by
//! the grasp sampler (friction cones on the mesh) and the detector (cones on a cloud).

use nalgebra::Vector3;

use crate::Rng;

/// Any unit vector perpendicular to the unit `v`; deterministic, so cones built on it are
/// reproducible.
pub fn perpendicular(v: &Vector3<f64>) -> Vector3<f64> {
    let helper = if v.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    v.cross(&helper).normalize()
}

/// A direction drawn uniformly over the spherical cap within `acos(cos_min)` of the unit
/// `axis` (uniform cosine is uniform solid angle). Draws the cosine, then the azimuth.
pub fn in_cone(axis: &Vector3<f64>, cos_min: f64, rng: &mut Rng) -> Vector3<f64> {
    let t1 = perpendicular(axis);
    let t2 = axis.cross(&t1);
    let cos_t = rng.range(cos_min, 1.0);
    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
    let phi = rng.range(0.0, std::f64::consts::TAU);
    axis * cos_t + (t1 * phi.cos() + t2 * phi.sin()) * sin_t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn perpendicular_is_unit_and_orthogonal_and_cone_draws_stay_inside() {
        let mut rng = Rng::from_u64(3);
        for v in [
            Vector3::x(),
            Vector3::y(),
            Vector3::new(1.0, 2.0, -3.0).normalize(),
        ] {
            let p = perpendicular(&v);
            assert!((p.norm() - 1.0).abs() < 1e-12 && p.dot(&v).abs() < 1e-12);
            for _ in 0..200 {
                let d = in_cone(&v, 0.8, &mut rng);
                assert!((d.norm() - 1.0).abs() < 1e-9);
                assert!(d.dot(&v) >= 0.8 - 1e-12);
            }
        }
    }
}
