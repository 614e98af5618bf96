//! One grasp trial: open gripper at a pre-grasp offset, approach, close until the pads squeeze
//! at the grip force, lift, shake about two axes, hold, every move jerk-limited; held means
//! the object's centre of mass and orientation stay with the pads. Stops as soon as the
//! outcome is certain. Deterministic:
//! the state is reset before every trial, so results do not depend on which worker's `MjData`
//! runs it or in what order.

use langshape_geometry::Pose;
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::traits::ModelType;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::params::{min_jerk, shake_profile};
use crate::scene::{Hand, TrialScene};

pub use crate::outcome::{FailureReason, FingerContacts, TrialOutcome};

/// Finger speed below which the fingers count as settled on the object.
const SETTLED_SPEED_M_S: f64 = 0.005;
/// A user gripper's close lasts at least this long before it may count as settled.
const MIN_CLOSE_TIME_S: f64 = 0.03;
/// The default jaw's close ends once both pads have touched the object with the servo at
/// this share of the grip force for [`FORCE_STEPS`] steps in a row.
const FORCE_SHARE: f64 = 0.95;
/// Consecutive steps at the grip force that end the default jaw's close (10 ms).
const FORCE_STEPS: u32 = 5;
/// The default jaw's pads closer than this without a contact have closed on nothing.
const EMPTY_GAP_M: f64 = 0.001;
/// "Missed" is judged over the close's last this many steps: a grasp is missed unless both
/// fingers touched the object in at least half of them (a single step's contact list flickers
/// on a curved surface).
const MISSED_WINDOW: usize = 10;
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
    /// also placed there) or closing, `closing_s` into the close: the default jaw's target
    /// gap closes at the closing speed (up to its cap), a user gripper's control moves from
    /// open to closed over [`USER_CLOSE_RAMP_S`].
    fn set_hand<M: ModelType>(&self, d: &mut MjData<M>, closed: bool, open_w: f64, closing_s: f64) {
        match &self.ids.hand {
            Hand::Jaw {
                finger_qpos,
                act,
                closing_speed_m_s,
                ..
            } => {
                // The gap tendon's length is q_left + q_right = max opening - pad distance.
                let open_len = self.gripper.max_opening_m - open_w;
                if closed {
                    let cap = crate::scene::jaw_target_cap_m(&self.gripper);
                    d.ctrl_mut()[*act] = (open_len + closing_speed_m_s * closing_s).min(cap);
                } else {
                    for &q in finger_qpos {
                        d.qpos_mut()[q] = 0.5 * open_len;
                    }
                    d.ctrl_mut()[*act] = open_len;
                }
            }
            Hand::User {
                act,
                ctrl_open,
                ctrl_closed,
            } => {
                let s = if closed {
                    (closing_s / USER_CLOSE_RAMP_S).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                d.ctrl_mut()[*act] = ctrl_open + (ctrl_closed - ctrl_open) * s;
            }
        }
    }

    /// A user gripper's closing actuator has stopped moving.
    fn user_settled<M: ModelType>(&self, d: &MjData<M>) -> bool {
        let v = d.actuator_velocity();
        match &self.ids.hand {
            Hand::Jaw { .. } => false,
            Hand::User { act, .. } => v.get(*act).is_some_and(|x| x.abs() < SETTLED_SPEED_M_S),
        }
    }

    /// The default jaw's servo pushes at (nearly) the grip force and its fingers have stopped.
    pub(crate) fn jaw_at_force<M: ModelType>(&self, d: &MjData<M>) -> bool {
        match &self.ids.hand {
            Hand::Jaw {
                act, grip_force_n, ..
            } => {
                let f = d.actuator_force().get(*act).copied().unwrap_or(0.0);
                let v = d.actuator_velocity().get(*act).copied().unwrap_or(0.0);
                f >= FORCE_SHARE * grip_force_n && v.abs() < SETTLED_SPEED_M_S
            }
            Hand::User { .. } => false,
        }
    }

    /// After the close, the default jaw's target goes to its cap: the servo stays clamped at
    /// the grip force however the object moves in the pads (force control, not position).
    fn hold_grip<M: ModelType>(&self, d: &mut MjData<M>) {
        if let Hand::Jaw { act, .. } = &self.ids.hand {
            d.ctrl_mut()[*act] = crate::scene::jaw_target_cap_m(&self.gripper);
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

    /// The object's pose in the palm (pad) frame; its centre of mass in that frame.
    pub(crate) fn object_in_palm<M: ModelType>(&self, d: &MjData<M>) -> (Pose, Point3<f64>) {
        let palm_from_sim = self.body_pose(d, self.ids.palm_body).inverse();
        let pose = palm_from_sim * self.body_pose(d, self.ids.object_body);
        let c = d.xipos()[self.ids.object_body];
        (pose, palm_from_sim * Point3::new(c[0], c[1], c[2]))
    }

    /// Sum of the contact normal forces of each finger on the object, newtons.
    pub(crate) fn pad_normal_n<M: ModelType>(&self, d: &MjData<M>) -> [f64; 2] {
        let mut sum = [0.0; 2];
        for (i, c) in d.contact().iter().enumerate() {
            if let Some(Some(k)) = self.object_contact_finger(c.geom1, c.geom2) {
                sum[k] += d.contact_force(i)[0];
            }
        }
        sum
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
        let out = self.trial(
            data,
            object_from_grasp,
            open_width_m,
            &mut contacts,
            &mut |_| {},
        );
        (out, contacts)
    }

    /// [`Self::run_trial`], calling `watch` after every step of the close, the lift, the
    /// shake and the hold (it only reads the state, so the outcome is `run_trial`'s): the
    /// physics tests measure the trial itself through it.
    #[cfg(test)]
    pub(crate) fn run_trial_watching<M: ModelType>(
        &self,
        data: &mut MjData<M>,
        object_from_grasp: &Pose,
        open_width_m: f64,
        watch: &mut dyn FnMut(&Run<'_, '_, M>),
    ) -> TrialOutcome {
        let mut contacts = FingerContacts::default();
        self.trial(data, object_from_grasp, open_width_m, &mut contacts, watch)
    }

    /// The trial itself: the penetration check at the grasp pose, then approach, close and
    /// lift-shake-hold ([`Run`]), stopping at the first failure.
    fn trial<M: ModelType>(
        &self,
        data: &mut MjData<M>,
        object_from_grasp: &Pose,
        open_width_m: f64,
        contacts: &mut FingerContacts,
        watch: &mut dyn FnMut(&Run<'_, '_, M>),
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
            .and_then(|()| run.close_with(open_w, &mut out, contacts, watch))
            .and_then(|()| run.lift_shake_hold_with(object_from_grasp, &mut out, watch));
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

/// The part of the trial a step of the hand's motion after the close belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Phase {
    /// The minimum-jerk lift.
    Lift,
    /// The shake about the two axes.
    Shake,
    /// Still at the top.
    Hold,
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

    /// The open hand moves from the pre-grasp pose `pre` to the grasp along a minimum-jerk
    /// profile.
    pub(crate) fn approach(&mut self, pre: &Pose, object_from_grasp: &Pose) -> Result<(), Failure> {
        let t = &self.scene.params.trial;
        let n_approach = (t.approach_time_s / t.timestep_s).ceil().max(1.0) as u32;
        for i in 1..=n_approach {
            let s = min_jerk(i as f64 / n_approach as f64);
            let pose = pre.lerp_slerp(object_from_grasp, s);
            self.scene.set_target(self.data, &pose);
            self.step()?;
        }
        Ok(())
    }

    /// Closes until the pads squeeze at the grip force (a user gripper: until its fingers
    /// stop), or time runs out, then records the closing width and the finger contacts; fails
    /// as missed unless both fingers touched the object over the close's last steps. Calls
    /// `watch` after every step (it only reads the state, so the steps are the trial's).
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
        let (ramp_s, close_s) = match (&scene.ids.hand, &scene.user_measured) {
            // The pads meet after open_w / v at the closing speed.
            (
                Hand::Jaw {
                    closing_speed_m_s, ..
                },
                _,
            ) => (0.0, open_w / closing_speed_m_s + t.max_close_time_s),
            // A user jaw may need longer than the default close: it gets the time it took to
            // close on nothing (measured from its MJCF) after the ramp.
            (Hand::User { .. }, Some(m)) => (
                USER_CLOSE_RAMP_S,
                t.max_close_time_s.max(USER_CLOSE_RAMP_S + m.close_time_s),
            ),
            (Hand::User { .. }, None) => (USER_CLOSE_RAMP_S, t.max_close_time_s),
        };
        let n_close = (close_s / dt).ceil().max(1.0) as u32;
        let n_min = ((MIN_CLOSE_TIME_S.max(ramp_s)) / dt).ceil() as u32;
        let mut both = [false; MISSED_WINDOW];
        let mut at_force = 0u32;
        for i in 1..=n_close {
            scene.set_hand(self.data, true, open_w, i as f64 * dt);
            self.step()?;
            watch(self);
            let (touch, _) = scene.contacts(self.data);
            both[i as usize % MISSED_WINDOW] = touch[0] && touch[1];
            if touch[0] && touch[1] && scene.jaw_at_force(self.data) {
                at_force += 1;
            } else {
                at_force = 0;
            }
            if at_force >= FORCE_STEPS || (i >= n_min && scene.user_settled(self.data)) {
                break;
            }
            // The default jaw closed on nothing: its pads met each other.
            if matches!(scene.ids.hand, Hand::Jaw { .. })
                && !(touch[0] || touch[1])
                && scene.closing_width_m(self.data) < EMPTY_GAP_M
            {
                break;
            }
        }
        scene.hold_grip(self.data);
        out.closing_width_m = scene.closing_width_m(self.data);
        *contacts = scene.finger_contact_points(self.data);
        let (touch, _) = scene.contacts(self.data);
        out.finger_contacts = touch.iter().filter(|&&b| b).count() as u8;
        if 2 * both.iter().filter(|&&b| b).count() < MISSED_WINDOW {
            return Err(FailureReason::Missed.into());
        }
        Ok(())
    }

    /// Where the hand is at step `i` (from 1) after the close: the minimum-jerk lift, one
    /// shake cycle about each of `axes` (through the grasp origin), then still at the top.
    pub(crate) fn hand_target(
        &self,
        object_from_grasp: &Pose,
        i: u32,
        axes: &[Vector3<f64>; 2],
    ) -> (Pose, Phase) {
        let t = &self.scene.params.trial;
        let dt = t.timestep_s;
        let n_lift = (t.lift_time_s / dt).ceil().max(1.0) as u32;
        let n_cycle = (t.shake_period_s / dt).ceil() as u32;
        let n_shake = n_cycle * t.shake_cycles;
        let lifted = Isometry3::from_parts(
            Translation3::from(
                object_from_grasp.translation.vector + self.scene.up * t.lift_height_m,
            ),
            object_from_grasp.rotation,
        );
        if i <= n_lift {
            let pose = object_from_grasp.lerp_slerp(&lifted, min_jerk(i as f64 / n_lift as f64));
            return (pose, Phase::Lift);
        }
        let j = i - n_lift;
        if j > 2 * n_shake {
            return (lifted, Phase::Hold);
        }
        let (axis, j) = if j <= n_shake {
            (axes[0], j)
        } else {
            (axes[1], j - n_shake)
        };
        let in_cycle = (j - 1) % n_cycle.max(1) + 1;
        let period_s = n_cycle as f64 * dt;
        let ang = shake_profile(in_cycle as f64 * dt, period_s, t.shake_amplitude_rad);
        let r = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), ang);
        (
            Isometry3::from_parts(lifted.translation, r * lifted.rotation),
            Phase::Shake,
        )
    }

    /// Steps of the lift, the shake and the hold.
    pub(crate) fn after_close_steps(&self) -> u32 {
        let t = &self.scene.params.trial;
        let dt = t.timestep_s;
        let n_lift = (t.lift_time_s / dt).ceil().max(1.0) as u32;
        let n_shake = (t.shake_period_s / dt).ceil() as u32 * t.shake_cycles;
        n_lift + 2 * n_shake + (t.hold_time_s / dt).ceil() as u32
    }

    /// Lifts, shakes about the grasp's z then x axis, and holds, watching the object relative
    /// to the pads: it is lost when its centre of mass moves or it turns too far, or no finger
    /// touches it for a while. Calls `watch` after every step (it only reads the state).
    pub(crate) fn lift_shake_hold_with(
        &mut self,
        object_from_grasp: &Pose,
        out: &mut TrialOutcome,
        watch: &mut dyn FnMut(&Self),
    ) -> Result<(), Failure> {
        let scene = self.scene;
        let t = &scene.params.trial;
        scene.support(self.data, false);
        let (held_pose, held_com) = scene.object_in_palm(self.data);
        // The shake's axes: the grasp's z, then its approach x (decision 0059: the closing
        // axis's torsion is loaded by gravity already; these two load the pads' shear).
        let axes = [
            object_from_grasp.rotation * Vector3::z(),
            object_from_grasp.rotation * Vector3::x(),
        ];
        let mut no_contact = 0u32;
        let (mut grip_sum, mut grip_steps) = (0.0, 0u32);
        for i in 1..=self.after_close_steps() {
            let (target, phase) = self.hand_target(object_from_grasp, i, &axes);
            scene.set_target(self.data, &target);
            self.step()?;
            watch(self);
            let (pose, com) = scene.object_in_palm(self.data);
            let slip = (com - held_com).norm();
            let turned = (held_pose.rotation.inverse() * pose.rotation).angle();
            out.slip_m = out.slip_m.max(slip);
            out.slip_rad = out.slip_rad.max(turned);
            let (touch, _) = scene.contacts(self.data);
            if touch[0] || touch[1] {
                no_contact = 0;
            } else {
                no_contact += 1;
            }
            out.finger_contacts = touch.iter().filter(|&&b| b).count() as u8;
            if phase == Phase::Hold {
                let [l, r] = scene.pad_normal_n(self.data);
                grip_sum += 0.5 * (l + r);
                grip_steps += 1;
            }
            if slip > t.drop_distance_m
                || turned > t.drop_angle_rad
                || no_contact >= LOST_CONTACT_STEPS
            {
                let reason = if phase == Phase::Lift {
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
        out.grip_force_n = Some(if grip_steps > 0 {
            grip_sum / f64::from(grip_steps)
        } else {
            let [l, r] = scene.pad_normal_n(self.data);
            0.5 * (l + r)
        });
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
