//! The in-hand crop of PointNetGPD: the cloud points inside the gripper's closing region,
//! expressed in the grasp frame and resampled to a fixed count, plus the approach vector.
//!
//! Grasp frame (dex-net / PointNetGPD, `langshape_geometry::gripper`): x = approach, y =
//! closing (jaw) axis, z = x cross y; the origin is the centre between the finger pads. The
//! closing region is the box the fingers sweep when they close from their full opening:
//! along x the fingers' extent (`finger_bite_m - finger_length_m` .. `finger_bite_m`), along
//! y the full opening (`+-max_opening_m / 2`, the fingers' inner faces), along z the pad
//! (`+-finger_width_m / 2`). The full opening rather than a candidate's own opening keeps the
//! crop a function of the pose alone, as PointNetGPD does with its hand's width.

use langshape_geometry::gripper::GripperConfig;
use langshape_geometry::{Pose, Rng};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::ScoreError;

/// The closing region as an axis-aligned box in the grasp frame, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClosingRegion {
    /// Extent along the approach (grasp x): from the finger roots to the fingertips.
    pub x_min_m: f64,
    /// Fingertip end of the region along grasp x.
    pub x_max_m: f64,
    /// Half extent along the closing axis (grasp y).
    pub half_width_m: f64,
    /// Half extent across the pads (grasp z).
    pub half_height_m: f64,
}

impl ClosingRegion {
    /// The region between the fingers of `gripper` at its full opening.
    pub fn from_gripper(gripper: &GripperConfig) -> Self {
        Self {
            x_min_m: gripper.finger_bite_m - gripper.finger_length_m,
            x_max_m: gripper.finger_bite_m,
            half_width_m: 0.5 * gripper.max_opening_m,
            half_height_m: 0.5 * gripper.finger_width_m,
        }
    }

    /// Whether a grasp-frame point lies in the region (faces included).
    pub fn contains(&self, p_in_grasp: &Point3<f64>) -> bool {
        p_in_grasp.x >= self.x_min_m
            && p_in_grasp.x <= self.x_max_m
            && p_in_grasp.y.abs() <= self.half_width_m
            && p_in_grasp.z.abs() <= self.half_height_m
    }
}

/// A non-empty crop, ready for the network.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspCrop {
    /// Exactly the requested count of grasp-frame points, metres: every inside point once
    /// (a seeded subset when there are more), topped up by seeded repeats when fewer.
    pub points_in_grasp_m: Vec<[f32; 3]>,
    /// Unit approach direction (grasp x) in the cloud's frame.
    pub approach_in_cloud: [f32; 3],
    /// Distinct cloud points inside the region before resampling.
    pub points_inside: usize,
}

/// The outcome of [`crop_in_gripper`].
#[derive(Debug, Clone, PartialEq)]
pub enum CroppedGrasp {
    /// No cloud point lies between the fingers: nothing observed to grasp; reject the
    /// candidate (the scorer gives it no probability).
    Empty,
    /// The points between the fingers, resampled.
    Points(GraspCrop),
}

impl CroppedGrasp {
    /// The crop; `None` when nothing lies between the fingers.
    pub fn crop(&self) -> Option<&GraspCrop> {
        match self {
            CroppedGrasp::Empty => None,
            CroppedGrasp::Points(c) => Some(c),
        }
    }
}

/// Crops `cloud_points_m` (any frame: the "cloud frame") to the closing region of the grasp
/// `cloud_from_grasp` (the same frame), transforms the inside points into the grasp frame and
/// resamples them to `num_points` with a generator seeded by `seed`.
pub fn crop_in_gripper(
    cloud_points_m: &[[f32; 3]],
    cloud_from_grasp: &Pose,
    gripper: &GripperConfig,
    num_points: usize,
    seed: u64,
) -> Result<CroppedGrasp, ScoreError> {
    if num_points == 0 {
        return Err(ScoreError::Config(
            "the crop needs num_points > 0".to_owned(),
        ));
    }
    let region = ClosingRegion::from_gripper(gripper);
    let grasp_from_cloud = cloud_from_grasp.inverse();
    let inside: Vec<[f32; 3]> = cloud_points_m
        .iter()
        .filter_map(|p| {
            let q =
                grasp_from_cloud * Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            region
                .contains(&q)
                .then_some([q.x as f32, q.y as f32, q.z as f32])
        })
        .collect();
    if inside.is_empty() {
        return Ok(CroppedGrasp::Empty);
    }
    let mut rng = Rng::from_u64(seed);
    let points = resample(&inside, num_points, &mut rng);
    let a: Vector3<f64> = cloud_from_grasp.rotation * Vector3::x();
    Ok(CroppedGrasp::Points(GraspCrop {
        points_in_grasp_m: points,
        approach_in_cloud: [a.x as f32, a.y as f32, a.z as f32],
        points_inside: inside.len(),
    }))
}

/// `n` points of `points` (non-empty): a seeded subset in index order when there are at least
/// `n`, otherwise all of them followed by seeded draws with replacement.
fn resample(points: &[[f32; 3]], n: usize, rng: &mut Rng) -> Vec<[f32; 3]> {
    if points.len() >= n {
        let mut idx: Vec<usize> = (0..points.len()).collect();
        rng.shuffle(&mut idx);
        idx.truncate(n);
        idx.sort_unstable();
        return idx.iter().map(|&i| points[i]).collect();
    }
    let mut out = points.to_vec();
    while out.len() < n {
        out.push(points[rng.below(points.len() as u64) as usize]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    /// A grasp at (0.1, 0.2, 0.3) whose approach is cloud -z, closing axis cloud +x, so grasp
    /// z = x cross y = (-z) x (+x) = -y in the cloud.
    fn rotated_grasp() -> Pose {
        let x = Vector3::new(0.0, 0.0, -1.0);
        let y = Vector3::new(1.0, 0.0, 0.0);
        let z = x.cross(&y);
        Pose::from_parts(
            Translation3::new(0.1, 0.2, 0.3),
            langshape_geometry::frames::rotation_from_axes(x, y, z),
        )
    }

    #[test]
    fn closing_region_of_the_default_gripper() {
        let r = ClosingRegion::from_gripper(&GripperConfig::default());
        assert!((r.x_min_m - (-0.035)).abs() < 1e-12);
        assert!((r.x_max_m - 0.01).abs() < 1e-12);
        assert!((r.half_width_m - 0.0425).abs() < 1e-12);
        assert!((r.half_height_m - 0.01275).abs() < 1e-12);
    }

    #[test]
    fn crops_the_points_between_the_fingers_of_a_rotated_gripper() {
        let g = GripperConfig::default();
        let pose = rotated_grasp();
        // cloud = grasp origin + a * approach + b * closing + c * (grasp z = cloud -y)
        let at = |a: f64, b: f64, c: f64| -> [f32; 3] {
            [(0.1 + b) as f32, (0.2 - c) as f32, (0.3 - a) as f32]
        };
        let cloud = vec![
            at(0.0, 0.0, 0.0), // the centre: inside
            // near a fingertip and the right finger: inside, though 4 cm along cloud x
            // would be beyond an unrotated gripper's fingertips
            at(0.005, 0.04, 0.01),
            at(-0.03, -0.04, -0.012), // near the finger roots: inside
            at(0.02, 0.0, 0.0),       // beyond the fingertips: outside
            at(-0.04, 0.0, 0.0),      // behind the finger roots (palm side): outside
            at(0.0, 0.05, 0.0),       // outside the jaw, along the closing axis
            at(0.0, 0.0, 0.02),       // beside the pads
            // 3 cm along cloud +y = grasp -z: outside the pads, though an unrotated
            // gripper's box (y = closing axis) would contain it
            [0.1, 0.23, 0.3],
        ];
        let out = crop_in_gripper(&cloud, &pose, &g, 5, 1).unwrap();
        let crop = out.crop().unwrap();
        assert_eq!(crop.points_inside, 3);
        assert_eq!(crop.points_in_grasp_m.len(), 5);
        // the first three are the inside points in cloud order, in the grasp frame
        let expect = [[0.0, 0.0, 0.0], [0.005, 0.04, 0.01], [-0.03, -0.04, -0.012]];
        for (got, want) in crop.points_in_grasp_m.iter().zip(expect) {
            for k in 0..3 {
                assert!((got[k] - want[k]).abs() < 1e-6, "{got:?} vs {want:?}");
            }
        }
        // the top-up repeats inside points
        for p in &crop.points_in_grasp_m[3..] {
            assert!(
                expect
                    .iter()
                    .any(|q| (0..3).all(|k| (p[k] - q[k]).abs() < 1e-6))
            );
        }
        assert_eq!(crop.approach_in_cloud, [0.0, 0.0, -1.0]);
        // same seed, same crop; the top-up differs for some other seed
        assert_eq!(crop_in_gripper(&cloud, &pose, &g, 5, 1).unwrap(), out);
        assert!((2..20).any(|s| crop_in_gripper(&cloud, &pose, &g, 5, s).unwrap() != out));
    }

    #[test]
    fn subsets_without_repeats_and_reports_empty() {
        let g = GripperConfig::default();
        let pose = rotated_grasp();
        // 50 distinct points on the closing axis between the pads
        let cloud: Vec<[f32; 3]> = (0..50)
            .map(|i| [0.1 + (i as f32 - 25.0) * 0.001, 0.2, 0.3])
            .collect();
        let crop = crop_in_gripper(&cloud, &pose, &g, 20, 3).unwrap();
        let c = crop.crop().unwrap();
        assert_eq!((c.points_inside, c.points_in_grasp_m.len()), (50, 20));
        let mut ys: Vec<f32> = c.points_in_grasp_m.iter().map(|p| p[1]).collect();
        ys.dedup();
        assert_eq!(ys.len(), 20, "a subset repeats no point");
        // the same points seen from a grasp 10 cm away: empty
        let far = Pose::from_parts(Translation3::new(0.5, 0.5, 0.5), UnitQuaternion::identity());
        assert_eq!(
            crop_in_gripper(&cloud, &far, &g, 20, 3).unwrap(),
            CroppedGrasp::Empty
        );
        assert_eq!(
            crop_in_gripper(&[], &pose, &g, 20, 3).unwrap(),
            CroppedGrasp::Empty
        );
        assert!(crop_in_gripper(&cloud, &pose, &g, 0, 3).is_err());
    }
}
