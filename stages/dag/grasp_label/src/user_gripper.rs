//! Adapter for a user's MJCF gripper (for example MuJoCo Menagerie's Robotiq 2F-85): which
//! actuator closes it and over what control range, which bodies are the fingers, where the
//! tool-centre point sits. [`UserGripper::load`] compiles the file and checks every named
//! element, so a wrong adapter fails with the file and the element at fault.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use mujoco_rs::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::LabelError;
use crate::measure::MeasuredGripper;

/// `[grasp_label.user_gripper]`: a user's MJCF gripper and the adapter naming its parts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct UserGripper {
    /// The gripper's MJCF file (absolute, or relative to the working directory).
    pub mjcf: PathBuf,
    /// The body that carries the gripper (welded to the mocap target).
    pub base_body: String,
    /// The actuator that opens and closes the jaws.
    pub close_actuator: String,
    /// Control value for fully open.
    pub ctrl_open: f64,
    /// Control value for fully closed.
    pub ctrl_closed: f64,
    /// The two finger (pad) bodies whose contacts with the object count as a grip.
    pub finger_bodies: [String; 2],
    /// Tool-centre point (between the pads) in the base body's frame, metres.
    pub tcp_offset_m: [f64; 3],
    /// Orientation of the grasp frame (x approach, y closing axis) in the base body's frame,
    /// quaternion (w, x, y, z); identity when the base already approaches along +x.
    #[serde(default = "identity_wxyz")]
    pub tcp_quat_wxyz: [f64; 4],
    /// The gripper as [`UserGripper::measure`] found it, once the manifest has measured it:
    /// every object's scene reuses it rather than simulating the bare gripper again (seconds
    /// per object). Not part of the manifest's text or of any fingerprint.
    #[serde(skip)]
    pub measured: MeasureCache,
}

/// A measurement carried beside the adapter. Two caches always compare equal, so adapters
/// (and the manifests holding them) compare by what their text says: a manifest read back
/// from a build's `dataset.json` carries none and still equals the one that built it.
#[derive(Debug, Clone, Default)]
pub struct MeasureCache(pub Option<Arc<MeasuredGripper>>);

impl PartialEq for MeasureCache {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

fn identity_wxyz() -> [f64; 4] {
    [1.0, 0.0, 0.0, 0.0]
}

/// A user gripper that compiled and matched its adapter: element ids in its own model.
#[derive(Debug, Clone)]
pub struct CheckedGripper {
    /// Body id of `base_body`.
    pub base_body: usize,
    /// Actuator id of `close_actuator`.
    pub close_actuator: usize,
    /// Body ids of the two finger bodies.
    pub finger_bodies: [usize; 2],
}

impl UserGripper {
    fn err(&self, element: impl Into<String>, problem: impl Into<String>) -> LabelError {
        LabelError::UserGripper {
            path: self.mjcf.clone(),
            element: element.into(),
            problem: problem.into(),
        }
    }

    /// Checks the adapter's own values (no file access).
    pub fn validate_fields(&self) -> Result<(), LabelError> {
        if !(self.ctrl_open.is_finite() && self.ctrl_closed.is_finite()) {
            return Err(self.err("ctrl_open/ctrl_closed", "must be finite numbers"));
        }
        if self.ctrl_open == self.ctrl_closed {
            return Err(self.err(
                "ctrl_open/ctrl_closed",
                "open and closed controls are equal",
            ));
        }
        if self.finger_bodies[0] == self.finger_bodies[1] {
            return Err(self.err(
                format!("finger_bodies `{}`", self.finger_bodies[0]),
                "the two finger bodies must differ",
            ));
        }
        if self
            .tcp_offset_m
            .iter()
            .any(|v| !v.is_finite() || v.abs() > 1.0)
        {
            return Err(self.err("tcp_offset_m", "must be finite and within 1 m"));
        }
        Ok(())
    }

    /// `base_from_grasp`: the grasp frame (TCP) in the base body's frame.
    pub fn base_from_grasp(&self) -> langshape_geometry::Pose {
        let [w, x, y, z] = self.tcp_quat_wxyz;
        let [tx, ty, tz] = self.tcp_offset_m;
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(tx, ty, tz),
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z)),
        )
    }

    /// Compiles the gripper's MJCF and checks that the adapter names real elements.
    pub fn load(&self) -> Result<(MjModel, CheckedGripper), LabelError> {
        self.validate_fields()?;
        let path: &Path = &self.mjcf;
        if !path.is_file() {
            return Err(self.err("mjcf", "file not found"));
        }
        // MuJoCo's own message names the XML element and line of a parse or compile error.
        let model = MjModel::from_xml(path).map_err(|e| match e {
            MjModelError::LoadFailed(m) => self.err("mjcf", m),
            other => self.err("mjcf", format!("{other:?}")),
        })?;
        let find = |kind: MjtObjBase, what: &str, name: &str| {
            model.name_to_id(kind, name).ok_or_else(|| {
                self.err(
                    format!("{what} `{name}`"),
                    format!("no {what} of that name in the model"),
                )
            })
        };
        let base_body = find(MjtObjBase::mjOBJ_BODY, "body", &self.base_body)?;
        let close_actuator = find(MjtObjBase::mjOBJ_ACTUATOR, "actuator", &self.close_actuator)?;
        let finger_bodies = [
            find(MjtObjBase::mjOBJ_BODY, "body", &self.finger_bodies[0])?,
            find(MjtObjBase::mjOBJ_BODY, "body", &self.finger_bodies[1])?,
        ];
        if model.actuator_ctrllimited()[close_actuator] {
            let [lo, hi] = model.actuator_ctrlrange()[close_actuator];
            for (key, v) in [
                ("ctrl_open", self.ctrl_open),
                ("ctrl_closed", self.ctrl_closed),
            ] {
                if v < lo || v > hi {
                    return Err(self.err(
                        format!("actuator `{}` ({key})", self.close_actuator),
                        format!("{v} is outside the actuator's ctrlrange [{lo}, {hi}]"),
                    ));
                }
            }
        }
        Ok((
            model,
            CheckedGripper {
                base_body,
                close_actuator,
                finger_bodies,
            },
        ))
    }
}
