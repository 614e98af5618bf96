//! One grasp trial: open gripper at a pre-grasp offset, approach, close to the force limit,
//! lift, shake about two axes, hold. Stops as soon as the outcome is certain. Deterministic:
//! the state is reset before every trial, so results do not depend on which worker's `MjData`
//! runs it or in what order.

use langshape_geometry::Pose;
use mujoco_rs::prelude::*;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::scene::{Hand, TrialScene};

/// Why a grasp failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureReason {
    /// The fingers closed without both touching the object.
    Missed,
    SlippedDuringLift,
    LostDuringShake,
    /// A gripper box already overlaps the object at the grasp pose with open fingers.
    InitialPenetration,
    /// Non-finite state, a solver warning or an exploding velocity.
    Instability,
}

impl FailureReason {
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Missed => "missed",
            Self::SlippedDuringLift => "slipped_during_lift",
            Self::LostDuringShake => "lost_during_shake",
            Self::InitialPenetration => "initial_penetration",
            Self::Instability => "instability",
        }
    }
}

/// What the trial measured; the label follows from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialOutcome {
    pub success: bool,
    pub failure: Option<FailureReason>,
    /// Object height gained (along +y) at the end of the trial.
    pub lift_m: f64,
    /// Largest displacement of the object relative to the palm after closing.
    pub slip_m: f64,
    /// Fingers (0, 1 or 2) touching the object at the end.
    pub finger_contacts: u8,
    /// Distance between the finger pads when the fingers stopped closing.
    pub closing_width_m: f64,
    /// Simulated time at which the object was lost (failures after closing only).
    pub drop_time_s: Option<f64>,
    pub sim_time_s: f64,
    pub steps: u32,
}

/// Contact points of each finger with the object (left = -y finger, right = +y), metres in
/// the object's body frame, which is the mesh frame the scene was built in (the object body
/// starts at the origin unrotated; points are mapped back through its current pose).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FingerContacts {
    pub points_m: [Vec<[f64; 3]>; 2],
}

/// Finger speed below which the fingers count as settled on the object.
const SETTLED_SPEED_M_S: f64 = 0.005;
/// Closing lasts at least this long before it may count as settled.
const MIN_CLOSE_TIME_S: f64 = 0.03;
/// Consecutive steps without a finger contact after which the object counts as lost.
const LOST_CONTACT_STEPS: u32 = 15;
/// Faster than this, the simulation has blown up.
const MAX_SPEED_M_S: f64 = 20.0;
/// A user gripper's control goes from open to closed over this time: a position servo handed
/// the closed control at once slams light fingers into the object within a step or two (a
/// 10 g pad under 30 N moves a centimetre per 2 ms step) and squirts it out; the ramp bounds
/// the closing speed whatever the gripper's own gains, as a real gripper's speed setting does.
const USER_CLOSE_RAMP_S: f64 = 0.1;
/// The object must keep this share of the commanded lift to count as lifted.
const LIFTED_SHARE: f64 = 0.5;

fn smoothstep(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

fn mj_quat(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

type Data<'a> = MjData<&'a MjModel>;

impl TrialScene {
    fn set_target(&self, d: &mut Data<'_>, pose: &Pose) {
        let t = pose.translation.vector;
        d.mocap_pos_mut()[0] = [t.x, t.y, t.z];
        d.mocap_quat_mut()[0] = mj_quat(&pose.rotation);
    }

    fn body_pose(&self, d: &Data<'_>, body: usize) -> Pose {
        let p = d.xpos()[body];
        let q = d.xquat()[body];
        Isometry3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3])),
        )
    }

    /// (left, right) finger touching the object, and the deepest gripper-object penetration.
    fn contacts(&self, d: &Data<'_>) -> ([bool; 2], f64) {
        let mut touch = [false; 2];
        let mut deepest = 0.0f64;
        for c in d.contact() {
            let Some(finger) = self.object_contact_finger(c.geom1, c.geom2) else {
                continue;
            };
            if let Some(k) = finger {
                touch[k] = true;
            }
            deepest = deepest.min(c.dist);
        }
        (touch, -deepest)
    }

    /// For a contact between the object and something else: `Some(finger)` with the finger
    /// (0 left, 1 right) that something belongs to, or `Some(None)` for another gripper part;
    /// `None` when the object is not one side (or both are).
    fn object_contact_finger(&self, geom1: i32, geom2: i32) -> Option<Option<usize>> {
        let ids = &self.ids;
        let (g1, g2) = (geom1 as usize, geom2 as usize);
        let other = match (
            ids.object_geoms.contains(&g1),
            ids.object_geoms.contains(&g2),
        ) {
            (true, false) => g2,
            (false, true) => g1,
            _ => return None,
        };
        // The table holds the object up; it neither grasps nor counts as penetration.
        if Some(other) == self.table_geom {
            return None;
        }
        let finger = self
            .model
            .geom_bodyid()
            .get(other)
            .and_then(|&b| ids.finger_of_body.get(b as usize));
        Some(match finger {
            Some(1) => Some(0),
            Some(2) => Some(1),
            _ => None,
        })
    }

    /// Sets the hand's controls to open (at `open_w` for the default jaw, whose fingers are
    /// also placed there) or closed; `closed_share` in [0, 1] moves a user gripper's control
    /// that far from open to closed (the default jaw closes at once: its servo is damped).
    fn set_hand(&self, d: &mut Data<'_>, closed: bool, open_w: f64, closed_share: f64) {
        match &self.ids.hand {
            Hand::Jaw {
                finger_qpos,
                finger_act,
            } => {
                let g = &self.gripper;
                let q_open = 0.5 * (g.max_opening_m - open_w);
                for k in 0..2 {
                    if closed {
                        d.ctrl_mut()[finger_act[k]] = 0.5 * g.max_opening_m;
                    } else {
                        d.qpos_mut()[finger_qpos[k]] = q_open;
                        d.ctrl_mut()[finger_act[k]] = q_open;
                    }
                }
            }
            Hand::User {
                act,
                ctrl_open,
                ctrl_closed,
            } => {
                let s = if closed {
                    closed_share.clamp(0.0, 1.0)
                } else {
                    0.0
                };
                d.ctrl_mut()[*act] = ctrl_open + (ctrl_closed - ctrl_open) * s;
            }
        }
    }

    /// The hand's closing actuators have stopped moving.
    fn settled(&self, d: &Data<'_>) -> bool {
        let v = d.actuator_velocity();
        match &self.ids.hand {
            Hand::Jaw { finger_act, .. } => finger_act
                .iter()
                .all(|&a| v.get(a).is_some_and(|x| x.abs() < SETTLED_SPEED_M_S)),
            Hand::User { act, .. } => v.get(*act).is_some_and(|x| x.abs() < SETTLED_SPEED_M_S),
        }
    }

    /// Distance between the pads: from the joints for the default jaw, from the finger
    /// bodies' origins along the closing axis for a user gripper.
    fn closing_width_m(&self, d: &Data<'_>) -> f64 {
        match &self.ids.hand {
            Hand::Jaw { finger_qpos, .. } => {
                let q = d.qpos();
                (self.gripper.max_opening_m - q[finger_qpos[0]] - q[finger_qpos[1]]).max(0.0)
            }
            Hand::User { .. } => {
                let palm = self.body_pose(d, self.ids.palm_body);
                let p = |b: usize| {
                    let x = d.xpos()[b];
                    palm.inverse_transform_point(&Point3::new(x[0], x[1], x[2]))
                };
                (p(self.ids.finger_body[1]).y - p(self.ids.finger_body[0]).y).abs()
            }
        }
    }

    fn unstable(&self, d: &Data<'_>) -> bool {
        if d.qpos().iter().any(|v| !v.is_finite()) {
            return true;
        }
        let o = self.ids.object_dof;
        let v = &d.qvel()[o..o + 3];
        if (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() > MAX_SPEED_M_S {
            return true;
        }
        let warn = &d.ffi().warning;
        warn[MjtWarning::mjWARN_BADQACC as usize].number > 0
    }

    /// The object's origin in the palm frame.
    fn object_in_palm(&self, d: &Data<'_>) -> Point3<f64> {
        let palm = self.body_pose(d, self.ids.palm_body);
        let p = d.xpos()[self.ids.object_body];
        palm.inverse_transform_point(&Point3::new(p[0], p[1], p[2]))
    }

    /// Where each finger touches the object now, in the object's body frame.
    fn finger_contact_points(&self, d: &Data<'_>) -> FingerContacts {
        let object_from_sim = self.body_pose(d, self.ids.object_body).inverse();
        let mut out = FingerContacts::default();
        for c in d.contact() {
            let Some(Some(k)) = self.object_contact_finger(c.geom1, c.geom2) else {
                continue;
            };
            let p = object_from_sim * Point3::new(c.pos[0], c.pos[1], c.pos[2]);
            out.points_m[k].push([p.x, p.y, p.z]);
        }
        out
    }

    /// Runs one trial of the grasp `object_from_grasp` whose jaws approach `open_width_m`
    /// apart. `data` is any `MjData` of this scene's model; it is reset first.
    pub fn run_trial(
        &self,
        data: &mut Data<'_>,
        object_from_grasp: &Pose,
        open_width_m: f64,
    ) -> TrialOutcome {
        self.run_trial_with_contacts(data, object_from_grasp, open_width_m)
            .0
    }

    /// [`Self::run_trial`], also returning where each finger touched the object when the
    /// fingers stopped closing (empty when the trial ended before closing), for judging
    /// which part a grasp holds (part-specific success). Recording only reads the state, so
    /// the outcome is the same as `run_trial`'s.
    pub fn run_trial_with_contacts(
        &self,
        data: &mut Data<'_>,
        object_from_grasp: &Pose,
        open_width_m: f64,
    ) -> (TrialOutcome, FingerContacts) {
        let mut contacts = FingerContacts::default();
        let out = self.trial(data, object_from_grasp, open_width_m, &mut contacts);
        (out, contacts)
    }

    fn trial(
        &self,
        data: &mut Data<'_>,
        object_from_grasp: &Pose,
        open_width_m: f64,
        contacts: &mut FingerContacts,
    ) -> TrialOutcome {
        let t = &self.params.trial;
        let ids = &self.ids;
        // Up in the object frame (gravity points the other way).
        let up = self.up;
        let dt = t.timestep_s;
        let g = &self.gripper;
        let mut out = TrialOutcome {
            success: false,
            failure: None,
            lift_m: 0.0,
            slip_m: 0.0,
            finger_contacts: 0,
            closing_width_m: open_width_m,
            drop_time_s: None,
            sim_time_s: 0.0,
            steps: 0,
        };
        data.reset();
        let open_w = open_width_m.clamp(0.0, g.max_opening_m);
        let approach = object_from_grasp.rotation * Vector3::x();
        let pre = Isometry3::from_parts(
            Translation3::from(
                object_from_grasp.translation.vector - approach * t.pre_grasp_offset_m,
            ),
            object_from_grasp.rotation,
        );
        let set_palm = |d: &mut Data<'_>, pose: &Pose| {
            let v = pose.translation.vector;
            let q = mj_quat(&pose.rotation);
            let qp = d.qpos_mut();
            qp[ids.palm_qpos..ids.palm_qpos + 7]
                .copy_from_slice(&[v.x, v.y, v.z, q[0], q[1], q[2], q[3]]);
        };
        self.set_hand(data, false, open_w, 0.0);
        // Penetration check at the grasp pose itself, fingers open.
        set_palm(data, object_from_grasp);
        self.set_target(data, object_from_grasp);
        data.forward();
        let (_, depth) = self.contacts(data);
        if depth > t.penetration_tolerance_m {
            out.failure = Some(FailureReason::InitialPenetration);
            return out;
        }
        set_palm(data, &pre);
        self.set_target(data, &pre);
        data.forward();

        let mass = self.mass_kg;
        let support = |d: &mut Data<'_>, on: bool| {
            // Holds the object against gravity until the lift, as a table would.
            let f = if on {
                up * (mass * 9.81)
            } else {
                Vector3::zeros()
            };
            d.xfrc_applied_mut()[ids.object_body] = [f.x, f.y, f.z, 0.0, 0.0, 0.0];
        };
        support(data, true);
        let object_start = data.xpos()[ids.object_body];
        let mut steps = 0u32;
        let mut step = |d: &mut Data<'_>| -> bool {
            d.step();
            steps += 1;
            !self.unstable(d)
        };
        macro_rules! fail {
            ($reason:expr, $drop:expr) => {{
                out.failure = Some($reason);
                out.drop_time_s = $drop;
                out.steps = steps;
                out.sim_time_s = data.ffi().time;
                let oz = data.xpos()[ids.object_body];
                out.lift_m = (Vector3::from(oz) - Vector3::from(object_start)).dot(&up);
                return out;
            }};
        }

        // Approach.
        let n_approach = (t.approach_time_s / dt).ceil().max(1.0) as u32;
        for i in 1..=n_approach {
            let s = smoothstep(i as f64 / n_approach as f64);
            let pose = pre.lerp_slerp(object_from_grasp, s);
            self.set_target(data, &pose);
            if !step(data) {
                fail!(FailureReason::Instability, None);
            }
        }

        // Close until the fingers stop (or time runs out).
        let ramp_s = match ids.hand {
            Hand::Jaw { .. } => 0.0,
            Hand::User { .. } => USER_CLOSE_RAMP_S,
        };
        let n_close = (t.max_close_time_s / dt).ceil().max(1.0) as u32;
        let n_min = ((MIN_CLOSE_TIME_S.max(ramp_s)) / dt).ceil() as u32;
        for i in 1..=n_close {
            let share = if ramp_s > 0.0 {
                i as f64 * dt / ramp_s
            } else {
                1.0
            };
            self.set_hand(data, true, open_w, share);
            if !step(data) {
                fail!(FailureReason::Instability, None);
            }
            if i >= n_min && self.settled(data) {
                break;
            }
        }
        out.closing_width_m = self.closing_width_m(data);
        *contacts = self.finger_contact_points(data);
        let (touch, _) = self.contacts(data);
        out.finger_contacts = touch.iter().filter(|&&b| b).count() as u8;
        if !(touch[0] && touch[1]) {
            fail!(FailureReason::Missed, None);
        }

        // Lift, shake, hold; the object is watched relative to the palm.
        support(data, false);
        let held_at = self.object_in_palm(data);
        let lifted = Isometry3::from_parts(
            Translation3::from(object_from_grasp.translation.vector + up * t.lift_height_m),
            object_from_grasp.rotation,
        );
        let n_lift = (t.lift_time_s / dt).ceil().max(1.0) as u32;
        let n_shake = (t.shake_period_s * t.shake_cycles as f64 / dt).ceil() as u32;
        let n_hold = (t.hold_time_s / dt).ceil() as u32;
        let axes = [
            object_from_grasp.rotation * Vector3::y(),
            object_from_grasp.rotation * Vector3::z(),
        ];
        let mut no_contact = 0u32;
        let total = n_lift + 2 * n_shake + n_hold;
        for i in 1..=total {
            let phase_lift = i <= n_lift;
            let target = if phase_lift {
                object_from_grasp.lerp_slerp(&lifted, smoothstep(i as f64 / n_lift as f64))
            } else if i <= n_lift + 2 * n_shake {
                let j = i - n_lift;
                let (axis, j) = if j <= n_shake {
                    (axes[0], j)
                } else {
                    (axes[1], j - n_shake)
                };
                let ang = t.shake_amplitude_rad
                    * (std::f64::consts::TAU * (j as f64 * dt) / t.shake_period_s).sin();
                let r = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), ang);
                Isometry3::from_parts(lifted.translation, r * lifted.rotation)
            } else {
                lifted
            };
            self.set_target(data, &target);
            if !step(data) {
                fail!(FailureReason::Instability, None);
            }
            let slip = (self.object_in_palm(data) - held_at).norm();
            out.slip_m = out.slip_m.max(slip);
            let (touch, _) = self.contacts(data);
            if touch[0] || touch[1] {
                no_contact = 0;
            } else {
                no_contact += 1;
            }
            out.finger_contacts = touch.iter().filter(|&&b| b).count() as u8;
            if slip > t.drop_distance_m || no_contact >= LOST_CONTACT_STEPS {
                let reason = if phase_lift {
                    FailureReason::SlippedDuringLift
                } else {
                    FailureReason::LostDuringShake
                };
                let time = data.ffi().time;
                fail!(reason, Some(time));
            }
        }
        out.steps = steps;
        out.sim_time_s = data.ffi().time;
        let oz = data.xpos()[ids.object_body];
        out.lift_m = (Vector3::from(oz) - Vector3::from(object_start)).dot(&up);
        let (touch, _) = self.contacts(data);
        out.finger_contacts = touch.iter().filter(|&&b| b).count() as u8;
        if touch[0] && touch[1] && out.lift_m >= LIFTED_SHARE * t.lift_height_m {
            out.success = true;
        } else {
            out.failure = Some(FailureReason::LostDuringShake);
            out.drop_time_s = Some(out.sim_time_s);
        }
        out
    }
}
