//! Detection parameters (manifest-style, every field defaulted), with validation naming the
//! offending field.

use serde::{Deserialize, Serialize};

use crate::DetectError;

/// Which candidate generator runs.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Sampler {
    /// GPD / PointNetGPD style (the default): approach along a seed's inward normal, jaw
    /// axis turned about it, the hand pushed in as deep as it goes free; the contacts are the
    /// outermost cloud points between the fingers. It needs one side of a part only, so it
    /// works on a single partial view, where the far side is not observed.
    #[default]
    ClosingRegion,
    /// Dex-Net style: an axis in the seed's friction cone and the far contact found on the
    /// closing line among the cloud's points. Needs both sides observed (merged or full
    /// clouds).
    Antipodal,
}

impl Sampler {
    /// The manifest spelling (`closing_region`, `antipodal`).
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::ClosingRegion => "closing_region",
            Self::Antipodal => "antipodal",
        }
    }
}

impl std::str::FromStr for Sampler {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "closing_region" => Ok(Self::ClosingRegion),
            "antipodal" => Ok(Self::Antipodal),
            other => Err(format!(
                "unknown sampler {other:?}: use closing_region or antipodal"
            )),
        }
    }
}

/// How candidates are sampled on an observed cloud.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct DetectParams {
    /// The candidate generator.
    pub sampler: Sampler,
    /// Sampling trials at most (the paper: 150).
    pub max_trials: u32,
    /// Sampling stops once this many good candidates are found (the paper: 20).
    pub max_candidates: u32,
    /// Neighbours of the PCA normal estimate (the point itself included).
    pub normal_neighbours: u32,
    /// Friction coefficient of the sampling cone: the closing axis is drawn within atan(mu)
    /// of the seed's inward normal and must lie within the far contact's cone too. 0.6, the
    /// MuJoCo trial's friction, as in `grasp_sample.sampling_friction`.
    pub friction: f64,
    /// A cloud point this close to the closing line counts as lying on it (about the
    /// partial views' point spacing: 4,096 points on a tabletop object's visible side).
    pub line_radius_m: f64,
    /// Contacts closer than this are rejected: a "pair" of neighbours on one surface.
    pub min_width_m: f64,
    /// Extra jaw opening on each side of the contacts during the approach (clamped by the
    /// gripper's maximum opening), as in `grasp_sample.pregrasp_clearance_m`.
    pub pregrasp_clearance_m: f64,
    /// Approach directions tried around the closing axis per trial, evenly spaced from a
    /// random start; the first collision-free one is kept.
    pub approach_angles: u32,
    /// Length of the final straight approach along +x whose swept boxes must be free too.
    pub approach_distance_m: f64,
    /// A seed or contact point belongs to the grounded region when its nearest region point
    /// is at most this far (the paper's nearest-neighbour constraint).
    pub region_radius_m: f64,
    /// With a table plane (`world_from_cloud`), every gripper corner must stay this far above
    /// world z = 0.
    pub table_clearance_m: f64,
    /// Closing region: the approach is drawn within this angle of the seed's inward normal.
    pub approach_tilt_rad: f64,
    /// Closing region: fewer cloud points between the finger pads, behind the bite line
    /// (grasp x <= 0), reject the pose: noise, a grazing edge, or a part only the fingertips
    /// would touch.
    pub min_closing_points: u32,
    /// Closing region: the points that count as held lie at least this far behind the bite
    /// line (grasp x <= -this): a pose whose part only reaches the fingertips slips or, on
    /// a single view, hides a wider unobserved body right under them.
    pub min_hold_depth_m: f64,
    /// Closing region: a hand that the table stops (one `depth_step_m` deeper would put a
    /// fingertip below it) holds every point between its pads, not only those
    /// `min_hold_depth_m` behind the bite line. A part lying on the table (a knife's blade, a
    /// pistol's grip, a cap's visor) cannot reach deeper into the jaw than the table lets the
    /// fingers go, and no unobserved body can hide under it; without this, parts flatter than
    /// the bite plus the hold depth (2 cm) have no grasp at all. Off without a table.
    pub table_stops_hold: bool,
    /// Closing region: the hand is pushed in from its deepest position (the seed at the
    /// fingers' base) out towards the fingertips in steps of this length; the deepest free
    /// pose is kept.
    pub depth_step_m: f64,
    /// Closing region: the hand is checked free and executed at the gripper's full opening
    /// (GPD's hand model) instead of the contacts' width plus `pregrasp_clearance_m`. One
    /// view does not show how far a part reaches behind its silhouette; a jaw opened just
    /// around the visible points lands inside the unobserved rest.
    pub full_opening: bool,
    /// Closing region: candidates one trial (one sampled point) may yield, each at its own
    /// jaw angle (the deepest free pose of that angle), so at most `approach_angles`. GPD's
    /// and PointNetGPD's samplers keep every free hand of a sampled point and count sampled
    /// points against the 150-trial limit; 1 keeps only the trial's deepest free pose. The
    /// stop (`max_candidates`) is checked after every candidate.
    pub hands_per_trial: u32,
    /// Single views: a hand (opened for the approach, at the grasp pose) with any part
    /// more than `line_radius_m` and less than this far behind an observed point, along the
    /// sensor's view axis, is rejected: one view does not show the object's far side, and
    /// what it hides is most likely right behind its visible surface. 0 turns the check
    /// off; merged and full clouds are not checked.
    pub occluded_depth_m: f64,
}

impl Default for DetectParams {
    fn default() -> Self {
        Self {
            sampler: Sampler::default(),
            max_trials: 150,
            max_candidates: 20,
            normal_neighbours: 16,
            friction: 0.6,
            line_radius_m: 0.003,
            min_width_m: 0.003,
            pregrasp_clearance_m: 0.01,
            approach_angles: 8,
            approach_distance_m: 0.05,
            region_radius_m: 0.005,
            table_clearance_m: 0.0,
            approach_tilt_rad: 0.35,
            min_closing_points: 8,
            min_hold_depth_m: 0.01,
            table_stops_hold: true,
            depth_step_m: 0.005,
            full_opening: false,
            hands_per_trial: 8,
            occluded_depth_m: 0.02,
        }
    }
}

impl DetectParams {
    /// Checks ranges, naming the first bad field.
    pub fn validate(&self) -> Result<(), DetectError> {
        let bad = |field: &'static str, problem: String| Err(DetectError::Param { field, problem });
        if self.max_trials == 0 || self.max_trials > 1_000_000 {
            return bad(
                "max_trials",
                format!("must be in 1..=1000000, got {}", self.max_trials),
            );
        }
        if self.max_candidates == 0 || self.max_candidates > self.max_trials {
            return bad(
                "max_candidates",
                format!(
                    "must be in 1..=max_trials ({}), got {}",
                    self.max_trials, self.max_candidates
                ),
            );
        }
        if !(3..=256).contains(&self.normal_neighbours) {
            return bad(
                "normal_neighbours",
                format!("must be in 3..=256, got {}", self.normal_neighbours),
            );
        }
        if !(self.friction.is_finite() && self.friction > 0.0 && self.friction <= 100.0) {
            return bad(
                "friction",
                format!("must be in (0, 100], got {}", self.friction),
            );
        }
        if !(1..=360).contains(&self.approach_angles) {
            return bad(
                "approach_angles",
                format!("must be in 1..=360, got {}", self.approach_angles),
            );
        }
        for (field, v) in [
            ("line_radius_m", self.line_radius_m),
            ("region_radius_m", self.region_radius_m),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 1.0) {
                return bad(field, format!("must be a length in (0, 1] metres, got {v}"));
            }
        }
        if !(self.approach_tilt_rad.is_finite()
            && (0.0..=std::f64::consts::FRAC_PI_2).contains(&self.approach_tilt_rad))
        {
            return bad(
                "approach_tilt_rad",
                format!(
                    "must be in [0, pi/2] radians, got {}",
                    self.approach_tilt_rad
                ),
            );
        }
        if self.hands_per_trial == 0 {
            return bad(
                "hands_per_trial",
                "must be at least 1 (1: one candidate per trial)".to_owned(),
            );
        }
        if !(1..=100_000).contains(&self.min_closing_points) {
            return bad(
                "min_closing_points",
                format!("must be in 1..=100000, got {}", self.min_closing_points),
            );
        }
        if !(self.depth_step_m.is_finite()
            && self.depth_step_m >= 0.0005
            && self.depth_step_m <= 0.1)
        {
            return bad(
                "depth_step_m",
                format!(
                    "must be a length in [0.0005, 0.1] metres, got {}",
                    self.depth_step_m
                ),
            );
        }
        for (field, v) in [
            ("min_width_m", self.min_width_m),
            ("pregrasp_clearance_m", self.pregrasp_clearance_m),
            ("approach_distance_m", self.approach_distance_m),
            ("table_clearance_m", self.table_clearance_m),
            ("min_hold_depth_m", self.min_hold_depth_m),
            ("occluded_depth_m", self.occluded_depth_m),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return bad(field, format!("must be a length in [0, 1] metres, got {v}"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_papers_stopping_rule_and_bad_fields_are_named() {
        let p = DetectParams::default();
        p.validate().unwrap();
        assert_eq!((p.max_trials, p.max_candidates), (150, 20));
        let e = DetectParams {
            max_candidates: 151,
            ..DetectParams::default()
        }
        .validate()
        .unwrap_err();
        assert!(e.to_string().contains("grasp_detect.max_candidates"), "{e}");
        let e = DetectParams {
            line_radius_m: 0.0,
            ..DetectParams::default()
        }
        .validate()
        .unwrap_err();
        assert!(e.to_string().contains("line_radius_m"), "{e}");
    }
}
