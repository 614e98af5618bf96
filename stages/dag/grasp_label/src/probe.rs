//! Contact probes for the physics tests (`physics_tests`): the trial's own setup, approach,
//! close and minimum-jerk lift, then a still hold in place of the shake, recording what closed-form
//! contact mechanics predicts (slip, pivoting, penetration, pad normal forces). Not on the
//! label path: [`TrialScene::run_trial`] never calls it.

use langshape_geometry::Pose;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};

use crate::params::min_jerk;
use crate::scene::TrialScene;
use crate::trial::{FailureReason, FingerContacts, Run, TrialOutcome};
use mujoco_rs::prelude::MjData;
use mujoco_rs::wrappers::mj_model::traits::ModelType;

/// What one close-lift-hold probe measured, from the moment the fingers stopped closing.
#[derive(Debug, Clone, Default)]
pub(crate) struct HoldRecord {
    /// Why the probe stopped early (missed, initial penetration, instability), if it did.
    pub failure: Option<FailureReason>,
    /// Largest displacement of the object's origin in the palm frame, lift and hold.
    pub slip_m: f64,
    /// Displacement of the object's origin in the palm frame over the hold alone.
    pub creep_m: f64,
    /// Largest rotation of the object relative to the palm, lift and hold.
    pub rotation_rad: f64,
    /// Deepest pad-object penetration while closing (the impact).
    pub close_penetration_m: f64,
    /// Deepest pad-object penetration from the end of closing to the end of the hold.
    pub grip_penetration_m: f64,
    /// Sum of the contact normal forces of each finger (left, right) when closing ended.
    pub pad_normal_n: [f64; 2],
    /// Contact points of each finger with the object when closing ended.
    pub contacts: FingerContacts,
    /// Steps after closing in which no finger touched the object (collision dropouts, or
    /// the object gone).
    pub no_contact_steps: u32,
    /// How far the palm trailed its target along the approach when the approach ended
    /// (the weld is a spring-damper, so closing starts before the palm arrives).
    pub approach_lag_m: f64,
}

impl TrialScene {
    /// Runs the trial's setup, approach and close on `object_from_grasp` opened to
    /// `open_width_m`, then the trial's minimum-jerk lift (`lift_height_m` in `lift_time_s`)
    /// and a still hold of `hold_time_s`, without the shake. Never stops for slip: the tests
    /// judge the record against their formulas.
    pub(crate) fn run_close_lift_hold<M: ModelType>(
        &self,
        data: &mut MjData<M>,
        object_from_grasp: &Pose,
        open_width_m: f64,
    ) -> HoldRecord {
        let mut rec = HoldRecord::default();
        let (mut run, pre, open_w) = match self.begin(data, object_from_grasp, open_width_m) {
            Ok(started) => started,
            Err(reason) => {
                rec.failure = Some(reason);
                return rec;
            }
        };
        if let Err(f) = run.approach(&pre, object_from_grasp) {
            rec.failure = Some(f.reason);
            return rec;
        }
        let palm = self.body_pose(run.data, self.ids.palm_body);
        let approach = object_from_grasp.rotation * nalgebra::Vector3::x();
        rec.approach_lag_m =
            (object_from_grasp.translation.vector - palm.translation.vector).dot(&approach);
        let mut out = TrialOutcome::not_started(open_w);
        let mut close_depth_m = 0.0f64;
        if let Err(f) = run.close_watching(open_w, &mut out, &mut rec.contacts, &mut close_depth_m)
        {
            rec.failure = Some(f.reason);
            rec.close_penetration_m = close_depth_m;
            return rec;
        }
        rec.close_penetration_m = close_depth_m;
        rec.pad_normal_n = run.pad_normal_n();
        rec.grip_penetration_m = self.contacts(run.data).1;
        if let Err(f) = run.lift_and_hold(object_from_grasp, &mut rec) {
            rec.failure = Some(f.reason);
        }
        rec
    }
}

impl<M: ModelType> Run<'_, '_, M> {
    /// The trial's close ([`Run::close`]) with the deepest penetration of every step kept in
    /// `depth_m`: the same steps, as the closing loop only reads the state.
    fn close_watching(
        &mut self,
        open_w: f64,
        out: &mut TrialOutcome,
        contacts: &mut FingerContacts,
        depth_m: &mut f64,
    ) -> Result<(), crate::trial::Failure> {
        let watch = |run: &Run<'_, '_, M>, depth: &mut f64| {
            *depth = depth.max(run.scene.contacts(run.data).1);
        };
        self.close_with(open_w, out, contacts, &mut |run| watch(run, depth_m))
    }

    /// Sum of the contact normal forces of each finger on the object, newtons.
    fn pad_normal_n(&self) -> [f64; 2] {
        self.scene.pad_normal_n(self.data)
    }

    /// The object's pose in the palm frame.
    fn object_pose_in_palm(&self) -> Pose {
        let s = self.scene;
        s.body_pose(self.data, s.ids.palm_body).inverse()
            * s.body_pose(self.data, s.ids.object_body)
    }

    /// Lets go of the support, lifts along the trial's minimum-jerk profile and holds still, recording
    /// slip, creep, rotation and penetration every step.
    fn lift_and_hold(
        &mut self,
        object_from_grasp: &Pose,
        rec: &mut HoldRecord,
    ) -> Result<(), crate::trial::Failure> {
        let scene = self.scene;
        let t = &scene.params.trial;
        let dt = t.timestep_s;
        scene.support(self.data, false);
        let held_at = self.object_pose_in_palm();
        let lifted = Isometry3::from_parts(
            Translation3::from(object_from_grasp.translation.vector + scene.up * t.lift_height_m),
            object_from_grasp.rotation,
        );
        let n_lift = (t.lift_time_s / dt).ceil().max(1.0) as u32;
        let n_hold = (t.hold_time_s / dt).ceil() as u32;
        let mut hold_start: Option<Point3<f64>> = None;
        let origin = |p: &Pose| Point3::from(p.translation.vector);
        for i in 1..=n_lift + n_hold {
            let target = if i <= n_lift {
                object_from_grasp.lerp_slerp(&lifted, min_jerk(i as f64 / n_lift as f64))
            } else {
                lifted
            };
            scene.set_target(self.data, &target);
            self.step()?;
            let now = self.object_pose_in_palm();
            rec.slip_m = rec.slip_m.max((origin(&now) - origin(&held_at)).norm());
            let turned: UnitQuaternion<f64> = held_at.rotation.inverse() * now.rotation;
            rec.rotation_rad = rec.rotation_rad.max(turned.angle());
            let (touch, depth) = scene.contacts(self.data);
            rec.grip_penetration_m = rec.grip_penetration_m.max(depth);
            if !(touch[0] || touch[1]) {
                rec.no_contact_steps += 1;
            }
            if i == n_lift {
                hold_start = Some(origin(&now));
            }
            if let Some(p0) = hold_start {
                rec.creep_m = (origin(&now) - p0).norm();
            }
        }
        Ok(())
    }
}
