//! The grasp-label stage's parameters (the manifest's `[grasp_label]` section): decomposition,
//! material, trial protocol and an optional user MJCF gripper.

use serde::{Deserialize, Serialize};

use crate::error::LabelError;
use crate::user_gripper::UserGripper;

/// VHACD settings (parry3d). Defaults keep a mug's handle hole and its open inside at tabletop
/// scale (voxels of 2.5 mm for a 0.12 m object) while staying well under a second; a finer
/// decomposition also halves the trials lost to hulls bridging concavities ("initial
/// penetration") relative to resolution 40 / concavity 0.01.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct VhacdParams {
    /// Voxels along the longest side of the object.
    pub resolution: u32,
    /// Largest accepted concavity, relative to the object's size.
    pub concavity: f32,
    /// At most this many convex pieces (MuJoCo's cost grows with them).
    pub max_convex_hulls: u32,
    /// Every hull is simplified to at most this many vertices in MuJoCo (`maxhullvert`).
    pub max_hull_vertices: u32,
    /// VHACD's granularity of the search for the best clipping plane (1-16).
    pub plane_downsampling: u32,
    /// VHACD's precision of the hulls built while choosing a clipping plane (1-16).
    pub convex_hull_downsampling: u32,
    /// Touching pieces are merged while their joint hull adds at most this share of its
    /// volume (0 keeps VHACD's pieces as they are); see `decompose::merge_pieces`.
    pub merge_tolerance: f32,
    /// Pieces whose surface stands further than this outside the mesh (a hull bridging a
    /// handle's hole or the gap between legs) are cut, up to 3 cuts deep and while the pieces
    /// number at most `max_convex_hulls`, metres; 0 keeps VHACD's pieces (still measured).
    /// At the trial's 3 mm penetration tolerance, an open jaw the sampler cleared of the mesh
    /// also clears the pieces: "initial penetration" fell from 272 to 103 of 2,820 trials
    /// (docs/decisions/0056-hull-protrusion.md).
    pub max_protrusion_m: f32,
}

impl Default for VhacdParams {
    fn default() -> Self {
        Self {
            resolution: 48,
            concavity: 0.005,
            max_convex_hulls: 48,
            max_hull_vertices: 32,
            plane_downsampling: 4,
            convex_hull_downsampling: 4,
            merge_tolerance: 0.02,
            max_protrusion_m: 0.003,
        }
    }
}

/// The close-lift-shake protocol. Times in seconds, distances in metres, angles in radians;
/// "up" is +y of the object frame (the ShapeNet v2 frame) and gravity points along -y. The
/// grip force and the closing speed are the gripper's (`[gripper]`); every motion of the hand
/// follows a jerk-limited profile that starts and ends at rest
/// (docs/decisions/0059-the-default-jaw-is-a-2f-85.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct TrialParams {
    /// MuJoCo's integration time step.
    pub timestep_s: f64,
    /// The open gripper starts this far back along the approach.
    pub pre_grasp_offset_m: f64,
    /// Duration of the approach from the pre-grasp pose to the grasp (a minimum-jerk move:
    /// 3 cm in 0.12 s is 0.25 m/s on average, 0.47 m/s at most, a robot's final approach).
    pub approach_time_s: f64,
    /// The close ends on force (both pads touching, the jaw's actuator at the grip force), or
    /// at the latest this long after the pads would have met at the closing speed.
    pub max_close_time_s: f64,
    /// How far the palm lifts the object.
    pub lift_height_m: f64,
    /// The lift is a minimum-jerk move (10u^3 - 15u^4 + 6u^5): peak acceleration
    /// 10 / sqrt(3) h / T^2, 0.12 m in 0.4 s is 4.33 m/s^2 (0.44 g, a brisk arm), with no
    /// step in velocity or acceleration.
    pub lift_time_s: f64,
    /// Shake: `shake_cycles` oscillations about each of two axes (the grasp's z axis, then
    /// its approach axis x), `shake_period_s` each, of peak angle `shake_amplitude_rad`. The
    /// profile A (sin wt - sin(2wt) / 2) starts and ends each cycle at rest with zero
    /// acceleration; its peak angle is 1.299 A and its peak angular acceleration 2.736 A w^2:
    /// 0.1 rad at 0.368 s is 61.4 rad/s^2 (0.6 g at 10 cm from the grip). The load is the
    /// peak acceleration; the peak angle only tilts gravity by that much, so it is kept small
    /// (a held trial's shake takes 368 steps, not 520 at 0.2 rad).
    pub shake_amplitude_rad: f64,
    /// Period of one shake oscillation.
    pub shake_period_s: f64,
    /// Oscillations about each of the two axes.
    pub shake_cycles: u32,
    /// Time the lifted object is held still after the shake.
    pub hold_time_s: f64,
    /// The object counts as lost once its centre of mass moved this far relative to the pads.
    pub drop_distance_m: f64,
    /// The object counts as lost once it turned this far relative to the pads (20 degrees: a
    /// robot placing it would see it pivoted out of the grasp).
    pub drop_angle_rad: f64,
    /// A contact deeper than this at the grasp pose with open fingers is an initial
    /// penetration (the sampler should have rejected it).
    pub penetration_tolerance_m: f64,
    /// An extra torsional friction coefficient on every contact point (MuJoCo condim 4,
    /// metres), on top of the patch. 0 (the default) counts torsion once: a pad touching at N
    /// points (`multi_point_contacts`) resists twist by Coulomb friction at their lever arms,
    /// T_pad = mu sum_i f_i r_i (docs/decisions/0059-the-default-jaw-is-a-2f-85.md); before
    /// 0059 it was 0.01, which counted a second, larger torsion on top.
    pub torsional_friction_m: f64,
    /// MuJoCo's multi-point convex collision (`multiccd`): flat pad-on-face contacts get
    /// several points instead of one, so the object cannot pivot on a single point.
    pub multi_point_contacts: bool,
    /// MuJoCo's `impratio`: friction rows of the elliptic cones are this many times harder
    /// (less regularised) than the normal rows, which slows the soft model's creep of a held
    /// object ("slow slippage") without changing the friction coefficient. At 1 a held box
    /// crept 3.6 mm and an off-centre slab turned 0.3 rad in 2 s; 100 keeps both under 1 mm
    /// for about 30% more time per trial (docs/decisions/0051-contact-physics.md).
    pub impratio: f64,
    /// MuJoCo's `noslip_iterations`: iterations of the post-solver that removes the soft
    /// model's creep in the friction rows (0 disables it). Off: with impratio 100 it is not
    /// needed, it costs 20-50% more per trial, and 1-2 iterations made heavy grasps creep more.
    pub noslip_iterations: u32,
}

impl Default for TrialParams {
    fn default() -> Self {
        Self {
            timestep_s: 0.002,
            pre_grasp_offset_m: 0.03,
            approach_time_s: 0.12,
            max_close_time_s: 0.1,
            lift_height_m: 0.12,
            lift_time_s: 0.4,
            shake_amplitude_rad: 0.1,
            shake_period_s: 0.368,
            shake_cycles: 1,
            hold_time_s: 0.06,
            drop_distance_m: 0.03,
            drop_angle_rad: 0.35,
            penetration_tolerance_m: 0.003,
            torsional_friction_m: 0.0,
            multi_point_contacts: true,
            impratio: 100.0,
            noslip_iterations: 0,
        }
    }
}

impl TrialParams {
    /// Peak acceleration of the minimum-jerk lift, m/s^2: 10 / sqrt(3) h / T^2.
    pub fn lift_peak_acceleration_m_s2(&self) -> f64 {
        10.0 / 3f64.sqrt() * self.lift_height_m / (self.lift_time_s * self.lift_time_s)
    }

    /// Peak angular acceleration of the shake, rad/s^2: 2.736 A w^2 with A the profile's
    /// amplitude (the peak angle over 1.299), from [`shake_profile`]'s extrema.
    pub fn shake_peak_angular_acceleration_rad_s2(&self) -> f64 {
        let w = std::f64::consts::TAU / self.shake_period_s;
        self.shake_amplitude_rad / SHAKE_PEAK_ANGLE * SHAKE_PEAK_ACCEL * w * w
    }
}

/// Peak of sin x - sin(2x) / 2 (at x = 2 pi / 3): 3 sqrt(3) / 4.
pub const SHAKE_PEAK_ANGLE: f64 = 1.299_038_105_676_658;
/// Peak of |-sin x + 2 sin 2x|, the profile's second derivative in x (at cos x = (1 - sqrt
/// 129) / 16).
pub const SHAKE_PEAK_ACCEL: f64 = 2.735_815_104_064_22;

/// The minimum-jerk blend 10u^3 - 15u^4 + 6u^5 of `u` clamped to [0, 1]: zero velocity and
/// acceleration at both ends.
pub fn min_jerk(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
}

/// The shake's angle at `t_s` into one cycle of `period_s` whose peak angle is
/// `peak_rad`: A (sin wt - sin(2wt) / 2), zero angle, velocity and acceleration at both ends.
pub fn shake_profile(t_s: f64, period_s: f64, peak_rad: f64) -> f64 {
    let x = std::f64::consts::TAU * (t_s / period_s).clamp(0.0, 1.0);
    peak_rad / SHAKE_PEAK_ANGLE * (x.sin() - 0.5 * (2.0 * x).sin())
}

/// Everything the grasp-label stage reads from the manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct LabelParams {
    /// The convex decomposition.
    pub vhacd: VhacdParams,
    /// Sliding friction of object and fingers (MuJoCo takes the larger of the two geoms').
    pub friction: f64,
    /// The close-lift-shake protocol.
    pub trial: TrialParams,
    /// A user MJCF gripper instead of the default parallel jaw.
    pub user_gripper: Option<UserGripper>,
    /// The perturbed trials behind the robust success probability.
    pub robust: crate::robust::RobustParams,
    /// Rounds of cuts for the sampled grasps (0: none): a piece that the open hand of a
    /// sampled grasp sinks into deeper than `trial.penetration_tolerance_m` stands proud of
    /// the mesh the sampler cleared the hand against, so it is cut in two, and the scene
    /// recompiled, until no grasp meets one (see `crate::clearance`).
    pub clearance_rounds: u32,
}

impl Default for LabelParams {
    fn default() -> Self {
        Self {
            vhacd: VhacdParams::default(),
            friction: 0.6,
            trial: TrialParams::default(),
            user_gripper: None,
            robust: crate::robust::RobustParams::default(),
            clearance_rounds: 4,
        }
    }
}

fn check(field: &'static str, ok: bool, value: impl std::fmt::Display) -> Result<(), LabelError> {
    if ok {
        Ok(())
    } else {
        Err(LabelError::Param {
            field,
            problem: format!("out of range: {value}"),
        })
    }
}

fn pos(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

impl LabelParams {
    /// Checks every field, naming the first bad one (`grasp_label.<field>`).
    pub fn validate(&self) -> Result<(), LabelError> {
        self.robust.validate()?;
        let v = &self.vhacd;
        check(
            "vhacd.resolution",
            (8..=256).contains(&v.resolution),
            v.resolution,
        )?;
        check(
            "vhacd.concavity",
            v.concavity.is_finite() && v.concavity > 0.0 && v.concavity < 1.0,
            v.concavity,
        )?;
        check(
            "vhacd.max_convex_hulls",
            (1..=256).contains(&v.max_convex_hulls),
            v.max_convex_hulls,
        )?;
        check(
            "vhacd.max_hull_vertices",
            (4..=1000).contains(&v.max_hull_vertices),
            v.max_hull_vertices,
        )?;
        check(
            "vhacd.plane_downsampling",
            v.plane_downsampling >= 1,
            v.plane_downsampling,
        )?;
        check(
            "vhacd.convex_hull_downsampling",
            v.convex_hull_downsampling >= 1,
            v.convex_hull_downsampling,
        )?;
        check(
            "vhacd.merge_tolerance",
            v.merge_tolerance.is_finite() && (0.0..=0.5).contains(&v.merge_tolerance),
            v.merge_tolerance,
        )?;
        check(
            "vhacd.max_protrusion_m",
            v.max_protrusion_m.is_finite() && (0.0..=0.05).contains(&v.max_protrusion_m),
            v.max_protrusion_m,
        )?;
        check(
            "clearance_rounds",
            self.clearance_rounds <= 16,
            self.clearance_rounds,
        )?;
        check(
            "friction",
            pos(self.friction) && self.friction <= 5.0,
            self.friction,
        )?;
        let t = &self.trial;
        check(
            "trial.timestep_s",
            pos(t.timestep_s) && t.timestep_s <= 0.01,
            t.timestep_s,
        )?;
        for (field, value) in [
            ("trial.pre_grasp_offset_m", t.pre_grasp_offset_m),
            ("trial.approach_time_s", t.approach_time_s),
            ("trial.max_close_time_s", t.max_close_time_s),
            ("trial.lift_height_m", t.lift_height_m),
            ("trial.lift_time_s", t.lift_time_s),
            ("trial.shake_period_s", t.shake_period_s),
            ("trial.drop_distance_m", t.drop_distance_m),
            ("trial.penetration_tolerance_m", t.penetration_tolerance_m),
            ("trial.drop_angle_rad", t.drop_angle_rad),
            ("trial.impratio", t.impratio),
        ] {
            check(field, pos(value), value)?;
        }
        check(
            "trial.shake_amplitude_rad",
            t.shake_amplitude_rad.is_finite() && (0.0..=1.5).contains(&t.shake_amplitude_rad),
            t.shake_amplitude_rad,
        )?;
        check(
            "trial.torsional_friction_m",
            t.torsional_friction_m.is_finite() && (0.0..=0.05).contains(&t.torsional_friction_m),
            t.torsional_friction_m,
        )?;
        check(
            "trial.noslip_iterations",
            t.noslip_iterations <= 100,
            t.noslip_iterations,
        )?;
        check(
            "trial.hold_time_s",
            t.hold_time_s.is_finite() && t.hold_time_s >= 0.0,
            t.hold_time_s,
        )?;
        if let Some(u) = &self.user_gripper {
            u.validate_fields()?;
        }
        Ok(())
    }
}
