//! Sampler parameters (the manifest's `[grasp_sample]` section), with validation naming the
//! offending field.

use serde::{Deserialize, Serialize};

use crate::GraspError;

/// How grasps are sampled on one part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct GraspParams {
    /// Grasps kept per part (the paper's 60).
    pub grasps_per_part: u32,
    /// Surface points drawn per part at most before giving up on reaching `grasps_per_part`.
    pub max_trials_per_part: u32,
    /// Friction coefficient of the sampling cone: the grasp axis is drawn within
    /// atan(mu) of the inward normal and the far contact must be within it too. 0.6, the
    /// MuJoCo labelling friction (`grasp_label.friction`): every candidate is then
    /// force-closure at the simulated friction under the two-point model, and the labels split
    /// about 1:1 on what that model leaves out (weight torque, dynamics, hull contacts).
    /// dex-net's 2.0 (a 63 degree cone) made half the candidates unholdable at any realistic
    /// friction: 36% success on the tiny build, mostly squeezed out (`missed`).
    pub sampling_friction: f64,
    /// Friction coefficient of the Ferrari-Canny metric's friction cones (DESIGN: 0.4).
    pub quality_friction: f64,
    /// Faces of the linearised friction cone in the Ferrari-Canny metric.
    pub friction_cone_faces: u32,
    /// Contacts closer than this are rejected (a pinch on a sliver is not a grasp).
    pub min_contact_distance_m: f64,
    /// Extra jaw opening on each side of the contacts during the approach; clamped by the
    /// gripper's maximum opening.
    pub pregrasp_clearance_m: f64,
    /// Approach directions tried around the grasp axis, radians from the reference approach
    /// (the one pointing at the object's bounding-box centre). Tried from a random start.
    pub approach_angles_rad: Vec<f64>,
    /// Grasps kept per contact pair at most (different approaches), for variety.
    pub max_grasps_per_pair: u32,
    /// Length of the final straight approach along +x that must be collision-free too.
    pub approach_distance_m: f64,
    /// The gripper must stay this far above the table plane to count as reachable.
    pub table_clearance_m: f64,
}

impl Default for GraspParams {
    fn default() -> Self {
        Self {
            grasps_per_part: 60,
            max_trials_per_part: 3000,
            sampling_friction: 0.6,
            quality_friction: 0.4,
            friction_cone_faces: 8,
            min_contact_distance_m: 0.0005,
            pregrasp_clearance_m: 0.01,
            approach_angles_rad: (0..8)
                .map(|k| k as f64 * std::f64::consts::FRAC_PI_4)
                .collect(),
            max_grasps_per_pair: 2,
            approach_distance_m: 0.05,
            table_clearance_m: 0.0,
        }
    }
}

impl GraspParams {
    /// Checks ranges, naming the first bad field.
    pub fn validate(&self) -> Result<(), GraspError> {
        let bad = |field: &'static str, problem: String| Err(GraspError::Param { field, problem });
        if self.grasps_per_part == 0 || self.grasps_per_part > 10_000 {
            return bad(
                "grasps_per_part",
                format!("must be in 1..=10000, got {}", self.grasps_per_part),
            );
        }
        if self.max_trials_per_part < self.grasps_per_part || self.max_trials_per_part > 10_000_000
        {
            return bad(
                "max_trials_per_part",
                format!(
                    "must be in grasps_per_part..=10000000, got {}",
                    self.max_trials_per_part
                ),
            );
        }
        for (field, v, hi) in [
            ("sampling_friction", self.sampling_friction, 100.0),
            ("quality_friction", self.quality_friction, 100.0),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= hi) {
                return bad(field, format!("must be in (0, {hi}], got {v}"));
            }
        }
        if !(3..=64).contains(&self.friction_cone_faces) {
            return bad(
                "friction_cone_faces",
                format!("must be in 3..=64, got {}", self.friction_cone_faces),
            );
        }
        for (field, v) in [
            ("min_contact_distance_m", self.min_contact_distance_m),
            ("pregrasp_clearance_m", self.pregrasp_clearance_m),
            ("approach_distance_m", self.approach_distance_m),
            ("table_clearance_m", self.table_clearance_m),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return bad(field, format!("must be a length in [0, 1] metres, got {v}"));
            }
        }
        if self.approach_angles_rad.is_empty() || self.approach_angles_rad.len() > 360 {
            return bad(
                "approach_angles_rad",
                format!(
                    "must list 1 to 360 angles, got {}",
                    self.approach_angles_rad.len()
                ),
            );
        }
        if let Some(a) = self.approach_angles_rad.iter().find(|a| !a.is_finite()) {
            return bad("approach_angles_rad", format!("has a non-finite angle {a}"));
        }
        if self.max_grasps_per_pair == 0 {
            return bad("max_grasps_per_pair", "must be at least 1".into());
        }
        Ok(())
    }
}
