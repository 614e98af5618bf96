//! One grasp trial: open gripper at a pre-grasp offset, approach, close to the force limit,
//! lift, shake about two axes, hold. Stops as soon as the outcome is certain. Deterministic:
//! the state is reset before every trial, so results do not depend on which worker's `MjData`
//! runs it or in what order.

use langshape_geometry::Pose;
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::traits::ModelType;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::scene::{Hand, TrialScene};

/// Why a grasp failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureReason {
    /// The fingers closed without both touching the object.
    Missed,
    /// During the lift, the object slid too far in the grip or lost both fingers.
    SlippedDuringLift,
    /// During the shake or the hold, the object slid too far or lost both fingers (or it was
    /// not held by both and lifted enough at the end).
    LostDuringShake,
    /// A gripper box already overlaps the object at the grasp pose with open fingers.
    InitialPenetration,
    /// Non-finite state, a solver warning or an exploding velocity.
    Instability,
}

impl FailureReason {
    /// The reason's snake_case name, as serialised.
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
    /// Whether the object was lifted and held to the end.
    pub success: bool,
    /// Why not, for a failed trial.
    pub failure: Option<FailureReason>,
    /// Object height gained (along the scene's up, +y without a table) at the end of the trial.
    pub lift_m: f64,
    /// Largest displacement of the object relative to the palm after closing.
    pub slip_m: f64,
    /// Fingers (0, 1 or 2) touching the object at the end.
    pub finger_contacts: u8,
    /// Distance between the finger pads when the fingers stopped closing.
    pub closing_width_m: f64,
    /// Simulated time at which the object was lost (failures after closing only).
    pub drop_time_s: Option<f64>,
    /// Simulated time when the trial ended.
    pub sim_time_s: f64,
    /// Simulation steps taken.
    pub steps: u32,
}

impl TrialOutcome {
    /// The outcome before any phase ran: no success, no failure yet, the fingers open at
    /// `closing_width_m`.
    pub(crate) fn not_started(closing_width_m: f64) -> Self {
        Self {
            success: false,
            failure: None,
            lift_m: 0.0,
            slip_m: 0.0,
            finger_contacts: 0,
            closing_width_m,
            drop_time_s: None,
            sim_time_s: 0.0,
            steps: 0,
        }
    }
}

/// Contact points of each finger with the object (left = -y finger, right = +y), metres in
/// the object's body frame, which is the mesh frame the scene was built in (the object body
/// starts at the origin unrotated; points are mapped back through its current pose).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FingerContacts {
    /// The left finger's contact points, then the right finger's.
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

pub(crate) fn smoothstep(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

fn mj_quat(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

impl TrialScene {
    pub(crate) fn set_target<M: ModelType>(&self, d: &mut MjData<M>, pose: &Pose) {
        let t = pose.translation.vector;
        d.mocap_pos_mut()[0] = [t.x, t.y, t.z];
        d.mocap_quat_mut()[0] = mj_quat(&pose.rotation);
    }

    pub(crate) fn body_pose<M: ModelType>(&self, d: &MjData<M>, body: usize) -> Pose {
        let p = d.xpos()[body];
        let q = d.xquat()[body];
        Isometry3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3])),
        )
    }

    /// (left, right) finger touching the object, and the deepest gripper-object penetration.
    pub(crate) fn contacts<M: ModelType>(&self, d: &MjData<M>) -> ([bool; 2], f64) {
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
    pub(crate) fn object_contact_finger(&self, geom1: i32, geom2: i32) -> Option<Option<usize>> {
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
    fn set_hand<M: ModelType>(
        &self,
        d: &mut MjData<M>,
        closed: bool,
        open_w: f64,
        closed_share: f64,
    ) {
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
    fn settled<M: ModelType>(&self, d: &MjData<M>) -> bool {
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
    fn closing_width_m<M: ModelType>(&self, d: &MjData<M>) -> f64 {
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

    fn unstable<M: ModelType>(&self, d: &MjData<M>) -> bool {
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
    fn object_in_palm<M: ModelType>(&self, d: &MjData<M>) -> Point3<f64> {
        let palm = self.body_pose(d, self.ids.palm_body);
        let p = d.xpos()[self.ids.object_body];
        palm.inverse_transform_point(&Point3::new(p[0], p[1], p[2]))
    }

    /// Where each finger touches the object now, in the object's body frame.
    fn finger_contact_points<M: ModelType>(&self, d: &MjData<M>) -> FingerContacts {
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
    pub fn run_trial<M: ModelType>(
        &self,
        data: &mut MjData<M>,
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
    pub fn run_trial_with_contacts<M: ModelType>(
        &self,
        data: &mut MjData<M>,
        object_from_grasp: &Pose,
        open_width_m: f64,
    ) -> (TrialOutcome, FingerContacts) {
        let mut contacts = FingerContacts::default();
        let out = self.trial(data, object_from_grasp, open_width_m, &mut contacts);
        (out, contacts)
    }

    /// The trial itself: the penetration check at the grasp pose, then approach, close and
    /// lift-shake-hold ([`Run`]), stopping at the first failure.
    fn trial<M: ModelType>(
        &self,
        data: &mut MjData<M>,
        object_from_grasp: &Pose,
        open_width_m: f64,
        contacts: &mut FingerContacts,
    ) -> TrialOutcome {
        let mut out = TrialOutcome::not_started(open_width_m);
        let executed = self.executed_pose(object_from_grasp, open_width_m);
        let object_from_grasp = &executed;
        let (mut run, pre, open_w) = match self.begin(data, object_from_grasp, open_width_m) {
            Ok(started) => started,
            Err(reason) => {
                out.failure = Some(reason);
                return out;
            }
        };
        let phases = run
            .approach(&pre, object_from_grasp)
            .and_then(|()| run.close(open_w, &mut out, contacts))
            .and_then(|()| run.lift_shake_hold(object_from_grasp, &mut out));
        match phases {
            Err(Failure {
                reason,
                drop_time_s,
            }) => run.fail(&mut out, reason, drop_time_s),
            Ok(()) => run.finish(&mut out),
        }
        out
    }

    /// Everything before the approach, shared by the trial and the physics probes
    /// (`crate::probe`): resets `data`, checks for an initial penetration at the grasp pose
    /// with open fingers, and places the open hand at the pre-grasp pose with the object
    /// supported. Returns the run, the pre-grasp pose and the clamped opening.
    pub(crate) fn begin<'s, 'd, M: ModelType>(
        &'s self,
        data: &'d mut MjData<M>,
        object_from_grasp: &Pose,
        open_width_m: f64,
    ) -> Result<(Run<'s, 'd, M>, Pose, f64), FailureReason> {
        let t = &self.params.trial;
        data.reset();
        let open_w = open_width_m.clamp(0.0, self.gripper.max_opening_m);
        let approach = object_from_grasp.rotation * Vector3::x();
        let pre = Isometry3::from_parts(
            Translation3::from(
                object_from_grasp.translation.vector - approach * t.pre_grasp_offset_m,
            ),
            object_from_grasp.rotation,
        );
        // Penetration check at the grasp pose itself, fingers open.
        self.place_open_hand(data, object_from_grasp, open_w);
        let (_, depth) = self.contacts(data);
        if depth > t.penetration_tolerance_m {
            return Err(FailureReason::InitialPenetration);
        }
        self.set_palm(data, &pre);
        self.set_target(data, &pre);
        data.forward();

        self.support(data, true);
        let run = Run {
            scene: self,
            object_start: data.xpos()[self.ids.object_body],
            data,
            steps: 0,
        };
        Ok((run, pre, open_w))
    }

    /// The hand open to `open_w` at `object_from_grasp`, the state forwarded (no step): the
    /// configuration of the initial-penetration check. `data` is reset first.
    fn place_open_hand<M: ModelType>(&self, data: &mut MjData<M>, pose: &Pose, open_w: f64) {
        data.reset();
        self.set_hand(data, false, open_w, 0.0);
        self.set_palm(data, pose);
        self.set_target(data, pose);
        data.forward();
    }

    /// The object's pieces (indices into the decomposition, ascending) that the open hand of
    /// the grasp `object_from_grasp`, placed as the trial places it, sinks into deeper than
    /// the trial's penetration tolerance. `data` is reset first.
    pub(crate) fn pieces_met<M: ModelType>(
        &self,
        data: &mut MjData<M>,
        object_from_grasp: &Pose,
        open_width_m: f64,
    ) -> Vec<usize> {
        let executed = self.executed_pose(object_from_grasp, open_width_m);
        let open_w = open_width_m.clamp(0.0, self.gripper.max_opening_m);
        self.place_open_hand(data, &executed, open_w);
        let tolerance_m = self.params.trial.penetration_tolerance_m;
        let geoms = &self.ids.object_geoms;
        let mut met = Vec::new();
        for c in data.contact() {
            if -c.dist <= tolerance_m || self.object_contact_finger(c.geom1, c.geom2).is_none() {
                continue;
            }
            let piece = [c.geom1, c.geom2]
                .into_iter()
                .map(|g| g as usize)
                .find(|g| geoms.contains(g))
                .map(|g| g - geoms.start);
            if let Some(k) = piece {
                met.push(k);
            }
        }
        met.sort_unstable();
        met.dedup();
        met
    }

    /// Where the palm goes for the grasp `object_from_grasp` opened to `open_width_m`: the
    /// grasp itself for the default jaw; for a user gripper, moved back along the approach (and
    /// across the jaw) by the distance its pads travel between the open jaw, where the adapter's
    /// grasp origin is defined, and this opening, so the pads meet the sampled contacts.
    pub(crate) fn executed_pose(&self, object_from_grasp: &Pose, open_width_m: f64) -> Pose {
        match &self.user_measured {
            Some(m) => {
                let [dx, dz] = m.pad_shift_m(open_width_m);
                object_from_grasp * Translation3::new(-dx, 0.0, -dz)
            }
            None => *object_from_grasp,
        }
    }

    /// Places the free palm at `pose` directly (before the weld pulls it anywhere).
    fn set_palm<M: ModelType>(&self, d: &mut MjData<M>, pose: &Pose) {
        let ids = &self.ids;
        let v = pose.translation.vector;
        let q = mj_quat(&pose.rotation);
        let qp = d.qpos_mut();
        qp[ids.palm_qpos..ids.palm_qpos + 7]
            .copy_from_slice(&[v.x, v.y, v.z, q[0], q[1], q[2], q[3]]);
    }

    /// Holds the object against gravity until the lift, as a table would (`on`), or lets
    /// it go.
    pub(crate) fn support<M: ModelType>(&self, d: &mut MjData<M>, on: bool) {
        // The model's mass, not `self.mass_kg`: a robust trial runs on a perturbed model.
        let f = if on {
            self.up * (d.model().body_mass()[self.ids.object_body] * 9.81)
        } else {
            Vector3::zeros()
        };
        d.xfrc_applied_mut()[self.ids.object_body] = [f.x, f.y, f.z, 0.0, 0.0, 0.0];
    }
}

/// How a trial phase failed: the reason, and when the object was lost (lift or shake).
pub(crate) struct Failure {
    pub(crate) reason: FailureReason,
    drop_time_s: Option<f64>,
}

impl From<FailureReason> for Failure {
    fn from(reason: FailureReason) -> Self {
        Self {
            reason,
            drop_time_s: None,
        }
    }
}

/// One trial past the penetration check: the simulation it steps and what every phase
/// needs to report an outcome.
pub(crate) struct Run<'s, 'd, M: ModelType> {
    pub(crate) scene: &'s TrialScene,
    pub(crate) data: &'d mut MjData<M>,
    /// Simulation steps taken so far.
    pub(crate) steps: u32,
    /// The object body's world position when the gripper started its approach.
    object_start: [f64; 3],
}

impl<M: ModelType> Run<'_, '_, M> {
    /// One simulation step; an unstable state fails the trial.
    pub(crate) fn step(&mut self) -> Result<(), Failure> {
        self.data.step();
        self.steps += 1;
        if self.scene.unstable(self.data) {
            Err(FailureReason::Instability.into())
        } else {
            Ok(())
        }
    }

    /// Height the object gained along up since the approach started, metres.
    fn lift_m(&self) -> f64 {
        let oz = self.data.xpos()[self.scene.ids.object_body];
        (Vector3::from(oz) - Vector3::from(self.object_start)).dot(&self.scene.up)
    }

    /// The open hand moves from the pre-grasp pose `pre` to the grasp along a smoothstep.
    pub(crate) fn approach(&mut self, pre: &Pose, object_from_grasp: &Pose) -> Result<(), Failure> {
        let t = &self.scene.params.trial;
        let n_approach = (t.approach_time_s / t.timestep_s).ceil().max(1.0) as u32;
        for i in 1..=n_approach {
            let s = smoothstep(i as f64 / n_approach as f64);
            let pose = pre.lerp_slerp(object_from_grasp, s);
            self.scene.set_target(self.data, &pose);
            self.step()?;
        }
        Ok(())
    }

    /// Closes until the fingers stop (or time runs out), then records the closing width and
    /// the finger contacts; fails as missed unless both fingers touch the object.
    pub(crate) fn close(
        &mut self,
        open_w: f64,
        out: &mut TrialOutcome,
        contacts: &mut FingerContacts,
    ) -> Result<(), Failure> {
        self.close_with(open_w, out, contacts, &mut |_| {})
    }

    /// [`Self::close`], calling `watch` after every step (it only reads the state, so the
    /// steps are the trial's).
    pub(crate) fn close_with(
        &mut self,
        open_w: f64,
        out: &mut TrialOutcome,
        contacts: &mut FingerContacts,
        watch: &mut dyn FnMut(&Self),
    ) -> Result<(), Failure> {
        let scene = self.scene;
        let t = &scene.params.trial;
        let dt = t.timestep_s;
        let ramp_s = match scene.ids.hand {
            Hand::Jaw { .. } => 0.0,
            Hand::User { .. } => USER_CLOSE_RAMP_S,
        };
        // A user jaw may need longer than the default jaw to close: it gets the time it took to
        // close on nothing (measured from its MJCF) after the ramp.
        let close_s = match &scene.user_measured {
            Some(m) => t.max_close_time_s.max(ramp_s + m.close_time_s),
            None => t.max_close_time_s,
        };
        let n_close = (close_s / dt).ceil().max(1.0) as u32;
        let n_min = ((MIN_CLOSE_TIME_S.max(ramp_s)) / dt).ceil() as u32;
        for i in 1..=n_close {
            let share = if ramp_s > 0.0 {
                i as f64 * dt / ramp_s
            } else {
                1.0
            };
            scene.set_hand(self.data, true, open_w, share);
            self.step()?;
            watch(self);
            if i >= n_min && scene.settled(self.data) {
                break;
            }
        }
        out.closing_width_m = scene.closing_width_m(self.data);
        *contacts = scene.finger_contact_points(self.data);
        let (touch, _) = scene.contacts(self.data);
        out.finger_contacts = touch.iter().filter(|&&b| b).count() as u8;
        if !(touch[0] && touch[1]) {
            return Err(FailureReason::Missed.into());
        }
        Ok(())
    }

    /// Lifts, shakes about the grasp's y then z axis, and holds, watching the object relative
    /// to the palm: it is lost when it slips too far or no finger touches it for a while.
    fn lift_shake_hold(
        &mut self,
        object_from_grasp: &Pose,
        out: &mut TrialOutcome,
    ) -> Result<(), Failure> {
        let scene = self.scene;
        let t = &scene.params.trial;
        let dt = t.timestep_s;
        let up = scene.up;
        scene.support(self.data, false);
        let held_at = scene.object_in_palm(self.data);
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
            scene.set_target(self.data, &target);
            self.step()?;
            let slip = (scene.object_in_palm(self.data) - held_at).norm();
            out.slip_m = out.slip_m.max(slip);
            let (touch, _) = scene.contacts(self.data);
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
                return Err(Failure {
                    reason,
                    drop_time_s: Some(self.data.ffi().time),
                });
            }
        }
        Ok(())
    }

    /// Records a failure with the time, steps and lift at which it happened.
    fn fail(&self, out: &mut TrialOutcome, reason: FailureReason, drop_time_s: Option<f64>) {
        out.failure = Some(reason);
        out.drop_time_s = drop_time_s;
        out.steps = self.steps;
        out.sim_time_s = self.data.ffi().time;
        out.lift_m = self.lift_m();
    }

    /// Judges a trial that ran to the end: held by both fingers and lifted by at least
    /// [`LIFTED_SHARE`] of the commanded height, else lost during the shake at the end.
    fn finish(&self, out: &mut TrialOutcome) {
        let t = &self.scene.params.trial;
        out.steps = self.steps;
        out.sim_time_s = self.data.ffi().time;
        out.lift_m = self.lift_m();
        let (touch, _) = self.scene.contacts(self.data);
        out.finger_contacts = touch.iter().filter(|&&b| b).count() as u8;
        if touch[0] && touch[1] && out.lift_m >= LIFTED_SHARE * t.lift_height_m {
            out.success = true;
        } else {
            out.failure = Some(FailureReason::LostDuringShake);
            out.drop_time_s = Some(out.sim_time_s);
        }
    }
}
