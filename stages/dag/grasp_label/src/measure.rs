//! The geometry of a user's MJCF gripper, measured in its grasp frame, so that the sampler,
//! the reachability checks and the previews use the jaw that will execute the grasps: the
//! pads' boxes and opening at the open control, the palm behind them, and a check that the
//! adapter's tool-centre point lies between the pads.

use langshape_geometry::Pose;
use langshape_geometry::gripper::GripperConfig;
use mujoco_rs::prelude::*;
use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::error::LabelError;
use crate::user_gripper::{CheckedGripper, UserGripper};

/// Simulated time the jaw gets to reach the open control before it is measured.
const SETTLE_S: f64 = 1.0;
/// Simulated time the jaw gets from one closing station to the next.
const STATION_SETTLE_S: f64 = 0.3;
/// Smallest palm depth the sampler's box model is given when nothing of the hand sits behind
/// the pads.
const MIN_HAND_DEPTH_M: f64 = 0.01;

/// An axis-aligned box in the grasp frame (x approach, y closing, z across the pads).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameBox {
    /// Smallest corner, metres.
    pub min_m: [f64; 3],
    /// Largest corner, metres.
    pub max_m: [f64; 3],
}

impl FrameBox {
    fn empty() -> Self {
        Self {
            min_m: [f64::INFINITY; 3],
            max_m: [f64::NEG_INFINITY; 3],
        }
    }

    fn add(&mut self, p: &Point3<f64>) {
        for k in 0..3 {
            self.min_m[k] = self.min_m[k].min(p[k]);
            self.max_m[k] = self.max_m[k].max(p[k]);
        }
    }

    fn is_empty(&self) -> bool {
        self.min_m[0] > self.max_m[0]
    }

    fn extent(&self, k: usize) -> f64 {
        self.max_m[k] - self.min_m[k]
    }
}

/// What [`UserGripper::measure`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredGripper {
    /// The box model the sampler uses, from the open jaw.
    pub config: GripperConfig,
    /// The two pads' collision geometry at the open control (left = lower y).
    pub open_pads: [FrameBox; 2],
    /// The pads at the closed control: a linkage jaw's pads also move along the approach
    /// while they close.
    pub closed_pads: [FrameBox; 2],
    /// Gap between the pads' inner faces at the closed control, metres (negative when the
    /// pads overlap).
    pub closed_gap_m: f64,
    /// Where the pads are while the jaw closes, from open to closed: a linkage jaw's pads
    /// travel along the approach, so the grasp origin the adapter gives (at the open jaw) is
    /// not where they meet a thin object.
    pub profile: Vec<PadStation>,
    /// Time the jaw takes from the open control to within 1 mm of its closed gap with nothing
    /// between the pads, seconds: a trial lets a slow jaw close that long.
    pub close_time_s: f64,
}

/// The pads at one opening of the jaw, grasp frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PadStation {
    /// Gap between the pads' inner faces, metres.
    pub gap_m: f64,
    /// The pads' tips along the approach (the nearer of the two), metres.
    pub tip_x_m: f64,
    /// The middle of the pads across the jaw (z), metres.
    pub centre_z_m: f64,
}

impl PadStation {
    fn of(pads: &[FrameBox; 2]) -> Self {
        let [l, r] = pads;
        Self {
            gap_m: r.min_m[1] - l.max_m[1],
            tip_x_m: l.max_m[0].min(r.max_m[0]),
            centre_z_m: 0.25 * (l.min_m[2] + l.max_m[2] + r.min_m[2] + r.max_m[2]),
        }
    }
}

/// Longest closing time measured; a jaw slower than this is reported at this value.
const MAX_CLOSE_S: f64 = 3.0;

/// Stations of the closing jaw measured between open and closed (both included).
const PROFILE_STATIONS: usize = 12;

impl MeasuredGripper {
    /// How far the pads sit from where they are at the open jaw when they are `gap_m` apart
    /// (linear between the measured stations): (along the approach, across the jaw), metres.
    /// A trial moves the palm back by this, so that the pads meet the sampled contacts at
    /// every opening as they do at the open one.
    pub fn pad_shift_m(&self, gap_m: f64) -> [f64; 2] {
        let Some(open) = self.profile.first() else {
            return [0.0; 2];
        };
        let at = |s: &PadStation| [s.tip_x_m - open.tip_x_m, s.centre_z_m - open.centre_z_m];
        // Stations run from the widest gap to the narrowest.
        for w in self.profile.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            if gap_m <= a.gap_m && gap_m >= b.gap_m {
                let t = if a.gap_m > b.gap_m {
                    (a.gap_m - gap_m) / (a.gap_m - b.gap_m)
                } else {
                    0.0
                };
                let (sa, sb) = (at(a), at(b));
                return [sa[0] + t * (sb[0] - sa[0]), sa[1] + t * (sb[1] - sa[1])];
            }
        }
        match self.profile.last() {
            Some(last) if gap_m < last.gap_m => at(last),
            _ => [0.0; 2],
        }
    }
}

impl UserGripper {
    /// The measurement the manifest took ([`UserGripper::measured`]), or a new one.
    pub fn measurement(&self) -> Result<MeasuredGripper, LabelError> {
        match &self.measured.0 {
            Some(m) => Ok(MeasuredGripper::clone(m)),
            None => self.measure(),
        }
    }

    /// Measures the gripper alone (no gravity): the pads at the open and closed controls in
    /// the grasp frame, and the palm. Fails, naming the adapter key to fix, when the
    /// tool-centre point is not between the pads.
    pub fn measure(&self) -> Result<MeasuredGripper, LabelError> {
        let (mut model, ids) = self.load()?;
        model.opt_mut().gravity = [0.0; 3];
        let mut data = model
            .try_make_data()
            .map_err(|e| LabelError::Data(format!("{e:?}")))?;
        let mut profile = Vec::with_capacity(PROFILE_STATIONS);
        let mut open = None;
        let mut closed = None;
        for i in 0..PROFILE_STATIONS {
            let share = i as f64 / (PROFILE_STATIONS - 1) as f64;
            let ctrl = self.ctrl_open + share * (self.ctrl_closed - self.ctrl_open);
            let settle_s = if i == 0 { SETTLE_S } else { STATION_SETTLE_S };
            let at = self.pads_and_hand(&model, &ids, &mut data, ctrl, settle_s)?;
            profile.push(PadStation::of(&at.0));
            if i == 0 {
                open = Some(at);
            } else if i == PROFILE_STATIONS - 1 {
                closed = Some(at);
            }
        }
        let (Some(open), Some(closed)) = (open, closed) else {
            return Err(LabelError::Data("no jaw stations measured".into()));
        };
        // Closing is monotone in the gap; a jaw that opens again would make the shift
        // ambiguous, so keep the stations in order of decreasing gap.
        profile.sort_by(|a, b| b.gap_m.total_cmp(&a.gap_m));
        let [l, r] = open.0;
        let open_gap_m = r.min_m[1] - l.max_m[1];
        let mm = |v: f64| format!("{:.1} mm", v * 1e3);
        if !(l.max_m[1] < 0.0 && r.min_m[1] > 0.0) {
            return Err(self.measure_err(
                "tcp_offset_m / tcp_quat_wxyz",
                format!(
                    "the grasp origin is not between the open pads (their inner faces at y = {} \
                     and {} in the grasp frame, y the closing axis)",
                    mm(l.max_m[1]),
                    mm(r.min_m[1])
                ),
            ));
        }
        let x = [l.min_m[0].max(r.min_m[0]), l.max_m[0].min(r.max_m[0])];
        let z = [l.min_m[2].max(r.min_m[2]), l.max_m[2].min(r.max_m[2])];
        if !(x[0] < 0.0 && x[1] > 0.0 && z[0] < 0.0 && z[1] > 0.0) {
            return Err(self.measure_err(
                "tcp_offset_m",
                format!(
                    "the grasp origin is off the pads: they span x (approach) {} to {} and z {} \
                     to {} around it; move the origin between the pads' faces",
                    mm(x[0]),
                    mm(x[1]),
                    mm(z[0]),
                    mm(z[1])
                ),
            ));
        }
        let hand = open.1;
        let hand_depth_m = if hand.is_empty() {
            MIN_HAND_DEPTH_M
        } else {
            (x[0] - hand.min_m[0]).max(MIN_HAND_DEPTH_M)
        };
        let finger_width_m = z[1] - z[0];
        let config = GripperConfig {
            max_opening_m: open_gap_m,
            finger_width_m,
            finger_length_m: x[1] - x[0],
            finger_thickness_m: 0.5 * (l.extent(1) + r.extent(1)),
            finger_bite_m: x[1],
            hand_depth_m,
            hand_height_m: if hand.is_empty() {
                finger_width_m
            } else {
                hand.extent(2).max(finger_width_m)
            },
            // A user gripper closes with its own actuator; these are the default jaw's.
            ..GripperConfig::default()
        };
        config
            .validate()
            .map_err(|e| self.measure_err("mjcf", format!("measured jaw: {e}")))?;
        let [cl, cr] = closed.0;
        let closed_gap_m = cr.min_m[1] - cl.max_m[1];
        let close_time_s = self.close_time_s(&model, &ids, closed_gap_m)?;
        Ok(MeasuredGripper {
            config,
            open_pads: [l, r],
            closed_pads: [cl, cr],
            closed_gap_m,
            profile,
            close_time_s,
        })
    }

    fn measure_err(&self, element: &str, problem: String) -> LabelError {
        LabelError::UserGripper {
            path: self.mjcf.clone(),
            element: element.into(),
            problem,
        }
    }

    /// Time from the open jaw to within 1 mm of `closed_gap_m` (at most [`MAX_CLOSE_S`]).
    fn close_time_s(
        &self,
        model: &MjModel,
        ids: &CheckedGripper,
        closed_gap_m: f64,
    ) -> Result<f64, LabelError> {
        let mut data = model
            .try_make_data()
            .map_err(|e| LabelError::Data(format!("{e:?}")))?;
        self.pads_and_hand(model, ids, &mut data, self.ctrl_open, SETTLE_S)?;
        let dt = model.opt().timestep.max(1e-5);
        let step_s = 0.01;
        let mut t = 0.0;
        while t < MAX_CLOSE_S {
            let (pads, _) = self.pads_and_hand(model, ids, &mut data, self.ctrl_closed, step_s)?;
            t += (step_s / dt).ceil() * dt;
            if PadStation::of(&pads).gap_m <= closed_gap_m + 0.001 {
                break;
            }
        }
        Ok(t)
    }

    /// The pads (sorted by y) and the rest of the hand's collision geometry in the grasp
    /// frame once the jaw has settled at `ctrl`.
    fn pads_and_hand(
        &self,
        model: &MjModel,
        ids: &CheckedGripper,
        data: &mut MjData<&MjModel>,
        ctrl: f64,
        settle_s: f64,
    ) -> Result<([FrameBox; 2], FrameBox), LabelError> {
        let steps = (settle_s / model.opt().timestep.max(1e-5)).ceil() as usize;
        for _ in 0..steps {
            data.ctrl_mut()[ids.close_actuator] = ctrl;
            data.step();
        }
        let base = ids.base_body;
        let p = data.xpos()[base];
        let q = data.xquat()[base];
        let world_from_base = Isometry3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3])),
        );
        let grasp_from_world: Pose = (world_from_base * self.base_from_grasp()).inverse();
        let mut pads = [FrameBox::empty(), FrameBox::empty()];
        let mut hand = FrameBox::empty();
        for g in 0..model.geom_bodyid().len() {
            if model.geom_contype()[g] == 0 && model.geom_conaffinity()[g] == 0 {
                continue;
            }
            let body = model.geom_bodyid()[g] as usize;
            let target = match ids.finger_bodies.iter().position(|&f| f == body) {
                Some(i) => &mut pads[i],
                None => &mut hand,
            };
            let aabb = model.geom_aabb()[g];
            let pos = Vector3::from(data.geom_xpos()[g]);
            let rot = Matrix3::from_row_slice(&data.geom_xmat()[g]);
            for corner in 0..8 {
                let local = Vector3::from_fn(|k, _| {
                    let sign = if corner >> k & 1 == 1 { 1.0 } else { -1.0 };
                    aabb[k] + sign * aabb[k + 3]
                });
                target.add(&(grasp_from_world * Point3::from(pos + rot * local)));
            }
        }
        if pads.iter().any(FrameBox::is_empty) {
            return Err(self.measure_err(
                "finger_bodies",
                "a finger body has no collision geom (contype or conaffinity set)".into(),
            ));
        }
        if pads[0].min_m[1] > pads[1].min_m[1] {
            pads.swap(0, 1);
        }
        Ok((pads, hand))
    }
}
