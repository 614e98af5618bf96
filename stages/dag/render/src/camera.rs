//! Cameras on a ring around a placed object: OpenCV camera frame (x right, y down, z forward),
//! levelled against world z so that images are never rolled.

use std::f64::consts::TAU;

use langshape_geometry::frames::rotation_from_axes;
use langshape_geometry::{Pose, Rng};
use nalgebra::{Point3, Translation3, Vector3};

use crate::params::RenderParams;

/// One camera of a placement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraView {
    /// Camera pose, OpenCV camera frame, world frame metres.
    pub world_from_camera: Pose,
    /// The evenly spaced ring azimuth this camera belongs to, before jitter, radians.
    pub azimuth_slot_rad: f64,
    /// Azimuth of the camera around the target (from world +x towards +y), radians.
    pub azimuth_rad: f64,
    /// Elevation above the horizontal plane through the target, radians.
    pub elevation_rad: f64,
    /// Distance from the target, m.
    pub distance_m: f64,
}

/// A camera at `eye_world` looking at `target_world` with world +z as "up": camera x (right)
/// is horizontal, camera y points down the image, camera z points at the target.
pub fn look_at(eye_world: &Point3<f64>, target_world: &Point3<f64>) -> Pose {
    let forward = (target_world - eye_world)
        .try_normalize(0.0)
        .unwrap_or_else(|| -Vector3::z());
    // Straight down (or up) leaves the roll free; fix it with world +x as the image right.
    let right = forward
        .cross(&Vector3::z())
        .try_normalize(1e-12)
        .unwrap_or_else(Vector3::x);
    let down = forward.cross(&right);
    Pose::from_parts(
        Translation3::from(eye_world.coords),
        rotation_from_axes(right, down, forward),
    )
}

/// One camera in the ring slot `azimuth_slot_rad`: jittered azimuth, elevation and distance
/// drawn from the parameter ranges, never closer than `camera_min_distance_radii` bounding
/// radii to the target.
pub fn draw_camera(
    target_world: &Point3<f64>,
    bounding_radius_m: f64,
    azimuth_slot_rad: f64,
    params: &RenderParams,
    rng: &mut Rng,
) -> CameraView {
    let j = params.azimuth_jitter_rad;
    let azimuth_rad = (azimuth_slot_rad + rng.range(-j, j)).rem_euclid(TAU);
    let [e0, e1] = params.camera_elevation_rad;
    let elevation_rad = rng.range(e0, e1);
    let [d0, d1] = params.camera_distance_m;
    let distance_m = rng
        .range(d0, d1)
        .max(params.camera_min_distance_radii * bounding_radius_m);
    let dir = Vector3::new(
        elevation_rad.cos() * azimuth_rad.cos(),
        elevation_rad.cos() * azimuth_rad.sin(),
        elevation_rad.sin(),
    );
    let eye = target_world + dir * distance_m;
    CameraView {
        world_from_camera: look_at(&eye, target_world),
        azimuth_slot_rad,
        azimuth_rad,
        elevation_rad,
        distance_m,
    }
}

/// `params.views_per_placement` cameras evenly spaced in azimuth from a random start.
pub fn ring_cameras(
    target_world: &Point3<f64>,
    bounding_radius_m: f64,
    params: &RenderParams,
    rng: &mut Rng,
) -> Vec<CameraView> {
    let n = params.views_per_placement.max(1) as usize;
    let start = rng.range(0.0, TAU);
    (0..n)
        .map(|v| {
            let slot = (start + TAU * v as f64 / n as f64).rem_euclid(TAU);
            draw_camera(target_world, bounding_radius_m, slot, params, rng)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn look_at_is_opencv_and_level() {
        let eye = Point3::new(0.3, -0.4, 0.35);
        let target = Point3::new(0.01, 0.02, 0.05);
        let w_from_c = look_at(&eye, &target);
        let c = w_from_c.inverse() * target;
        assert!(c.x.abs() < 1e-12 && c.y.abs() < 1e-12 && c.z > 0.0);
        assert!((c.z - (target - eye).norm()).abs() < 1e-12);
        let r = w_from_c.rotation.to_rotation_matrix();
        // Camera x is horizontal (no roll); camera y (image down) has a negative world z.
        assert!(r.matrix()[(2, 0)].abs() < 1e-12);
        assert!(r.matrix()[(2, 1)] < 0.0);
        assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
        // A point above the target appears above the image centre (smaller v).
        let above = w_from_c.inverse() * (target + Vector3::z() * 0.05);
        assert!(above.y < 0.0);
        // Straight down is still a proper rotation.
        let down = look_at(&Point3::new(0.0, 0.0, 1.0), &Point3::origin());
        assert!((down.inverse() * Point3::origin()).z > 0.99);
    }

    #[test]
    fn ring_spacing_and_ranges() {
        let p = RenderParams::default();
        let target = Point3::new(0.02, -0.03, 0.04);
        let mut rng = Rng::from_u64(9);
        for _ in 0..50 {
            let cams = ring_cameras(&target, 0.05, &p, &mut rng);
            assert_eq!(cams.len(), 4);
            for (i, c) in cams.iter().enumerate() {
                assert!(c.elevation_rad >= 0.35 && c.elevation_rad < 1.1);
                assert!(c.distance_m >= 0.45 && c.distance_m < 0.75);
                let eye = Point3::from(c.world_from_camera.translation.vector);
                assert!(((eye - target).norm() - c.distance_m).abs() < 1e-12);
                assert!(eye.z > target.z);
                let next = cams[(i + 1) % 4].azimuth_slot_rad;
                let gap = (next - c.azimuth_slot_rad).rem_euclid(TAU);
                assert!((gap - TAU / 4.0).abs() < 1e-9);
                let dev =
                    (c.azimuth_rad - c.azimuth_slot_rad + TAU / 2.0).rem_euclid(TAU) - TAU / 2.0;
                assert!(dev.abs() <= p.azimuth_jitter_rad + 1e-12);
            }
        }
        // A large object pushes the camera back.
        let c = draw_camera(&target, 1.0, 0.0, &p, &mut rng);
        assert!((c.distance_m - 1.5).abs() < 1e-12);
    }
}
