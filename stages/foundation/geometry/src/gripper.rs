//! The parallel-jaw gripper's geometry: one definition (boxes in the grasp frame) shared by the
//! grasp sampler's collision checks and the MuJoCo model of the grasp trial.
//!
//! Grasp frame (dex-net / PointNetGPD): x = approach, y = closing (jaw) axis, z = x cross y;
//! the origin is the centre between the finger pads (the fingertips), where the contacts are.
//! The fingers reach `finger_bite_m` beyond the origin along +x; the palm sits behind them.

use nalgebra::{Translation3, UnitQuaternion, Vector3};
use parry3d::math::{Pose as ParryPose, Rotation, Vector};
use parry3d::shape::{Compound, Cuboid, SharedShape};
use serde::{Deserialize, Serialize};

use crate::frames::Pose;

/// A gripper setting that cannot describe a real gripper.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GripperError {
    /// A field of [`GripperConfig`] is out of its range.
    #[error("`{field}` {problem}")]
    Invalid {
        /// Name of the field.
        field: &'static str,
        /// What is wrong with its value.
        problem: String,
    },
}

/// Parallel-jaw gripper dimensions, metres (Robotiq-2F-85-like defaults from DESIGN.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct GripperConfig {
    /// Largest distance between the finger pads.
    pub max_opening_m: f64,
    /// Finger extent along z (across the pad).
    pub finger_width_m: f64,
    /// Finger extent along x (the approach direction), the "finger depth".
    pub finger_length_m: f64,
    /// Finger extent along y (the jaw axis).
    pub finger_thickness_m: f64,
    /// How far the finger ends reach beyond the grasp origin along the approach (0 <
    /// bite <= finger length): the contacts sit this far behind the fingertips' ends.
    pub finger_bite_m: f64,
    /// Palm (hand body) extent along x, behind the fingers.
    pub hand_depth_m: f64,
    /// Palm extent along z.
    pub hand_height_m: f64,
    /// The default jaw's set grip force: each pad squeezes this hard at any width once closed,
    /// newtons (Robotiq 2F-85: 20-235 N over its force register 0-255; the default is the
    /// register's quarter, 64, docs/decisions/0059-the-default-jaw-is-a-2f-85.md).
    pub grip_force_n: f64,
    /// The rate at which the default jaw's pads close their gap, m/s (2F-85: 0.02-0.15; the
    /// default is its full speed, the drivers' usual setting).
    pub closing_speed_m_s: f64,
}

impl Default for GripperConfig {
    fn default() -> Self {
        Self {
            max_opening_m: 0.085,
            finger_width_m: 0.0255,
            finger_length_m: 0.045,
            finger_thickness_m: 0.01,
            finger_bite_m: 0.01,
            hand_depth_m: 0.125,
            hand_height_m: 0.03,
            grip_force_n: 20.0 + 215.0 * 64.0 / 255.0,
            closing_speed_m_s: 0.15,
        }
    }
}

/// Which body of the gripper a box is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GripperPart {
    /// The finger on the -y side (at the first contact).
    LeftFinger,
    /// The finger on the +y side (at the second contact).
    RightFinger,
    /// The hand body behind the fingers.
    Palm,
}

/// One box of the gripper: half extents and pose in the grasp frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperBox {
    /// The gripper body the box belongs to.
    pub part: GripperPart,
    /// Half extents along the box's own x, y, z axes, m.
    pub half_extents_m: [f64; 3],
    /// Pose of the box centre in the grasp frame (axis-aligned with it).
    pub grasp_from_box: Pose,
}

impl GripperBox {
    /// The volume this box sweeps when it moves `distance_m` along the grasp x axis to its
    /// pose: the same box stretched backwards, since the approach is a pure x translation.
    pub fn swept_back(&self, distance_m: f64) -> GripperBox {
        let d = distance_m.max(0.0);
        let mut out = *self;
        out.half_extents_m[0] += 0.5 * d;
        // Boxes are axis-aligned in the grasp frame, so the grasp x axis is the box's x axis.
        out.grasp_from_box.translation.vector.x -= 0.5 * d;
        out
    }

    /// The eight corners in the grasp frame.
    pub fn corners_grasp(&self) -> [nalgebra::Point3<f64>; 8] {
        let [hx, hy, hz] = self.half_extents_m;
        let mut out = [nalgebra::Point3::origin(); 8];
        for (i, o) in out.iter_mut().enumerate() {
            let s = |bit: usize| if i & (1 << bit) != 0 { 1.0 } else { -1.0 };
            *o = self.grasp_from_box * nalgebra::Point3::new(s(0) * hx, s(1) * hy, s(2) * hz);
        }
        out
    }
}

impl GripperConfig {
    /// Checks every dimension, naming the first bad field.
    pub fn validate(&self) -> Result<(), GripperError> {
        let fields = [
            ("max_opening_m", self.max_opening_m),
            ("finger_width_m", self.finger_width_m),
            ("finger_length_m", self.finger_length_m),
            ("finger_thickness_m", self.finger_thickness_m),
            ("finger_bite_m", self.finger_bite_m),
            ("hand_depth_m", self.hand_depth_m),
            ("hand_height_m", self.hand_height_m),
        ];
        for (field, v) in fields {
            if !(v.is_finite() && v > 0.0 && v <= 2.0) {
                return Err(GripperError::Invalid {
                    field,
                    problem: format!("must be a length in (0, 2] metres, got {v}"),
                });
            }
        }
        if !(self.grip_force_n.is_finite() && (1.0..=1000.0).contains(&self.grip_force_n)) {
            return Err(GripperError::Invalid {
                field: "grip_force_n",
                problem: format!(
                    "must be a force in [1, 1000] newtons, got {}",
                    self.grip_force_n
                ),
            });
        }
        if !(self.closing_speed_m_s.is_finite() && (0.001..=2.0).contains(&self.closing_speed_m_s))
        {
            return Err(GripperError::Invalid {
                field: "closing_speed_m_s",
                problem: format!(
                    "must be a speed in [0.001, 2] m/s, got {}",
                    self.closing_speed_m_s
                ),
            });
        }
        if self.finger_bite_m > self.finger_length_m {
            return Err(GripperError::Invalid {
                field: "finger_bite_m",
                problem: format!(
                    "must not exceed finger_length_m ({}), got {}",
                    self.finger_length_m, self.finger_bite_m
                ),
            });
        }
        Ok(())
    }

    /// Outer width of the palm along y: it carries the fingers at their widest.
    pub fn palm_width_m(&self) -> f64 {
        self.max_opening_m + 2.0 * self.finger_thickness_m
    }

    /// The gripper's boxes in the grasp frame with the finger pads `opening_m` apart (clamped
    /// to `[0, max_opening_m]`): left finger, right finger, palm, in that order.
    pub fn boxes(&self, opening_m: f64) -> [GripperBox; 3] {
        let w = opening_m.clamp(0.0, self.max_opening_m);
        let finger_x = self.finger_bite_m - 0.5 * self.finger_length_m;
        let finger_y = 0.5 * w + 0.5 * self.finger_thickness_m;
        let finger_half = [
            0.5 * self.finger_length_m,
            0.5 * self.finger_thickness_m,
            0.5 * self.finger_width_m,
        ];
        let at = |x: f64, y: f64| {
            Pose::from_parts(Translation3::new(x, y, 0.0), UnitQuaternion::identity())
        };
        let palm_x = self.finger_bite_m - self.finger_length_m - 0.5 * self.hand_depth_m;
        [
            GripperBox {
                part: GripperPart::LeftFinger,
                half_extents_m: finger_half,
                grasp_from_box: at(finger_x, -finger_y),
            },
            GripperBox {
                part: GripperPart::RightFinger,
                half_extents_m: finger_half,
                grasp_from_box: at(finger_x, finger_y),
            },
            GripperBox {
                part: GripperPart::Palm,
                half_extents_m: [
                    0.5 * self.hand_depth_m,
                    0.5 * self.palm_width_m(),
                    0.5 * self.hand_height_m,
                ],
                grasp_from_box: at(palm_x, 0.0),
            },
        ]
    }
}

/// parry's pose of a nalgebra pose (f32: parry's precision).
pub fn to_parry_pose(p: &Pose) -> ParryPose {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    ParryPose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

/// The boxes as one parry `Compound` in the grasp frame (sub-shape ids follow the input order).
pub fn compound_from_boxes(boxes: &[GripperBox]) -> Compound {
    let shapes = boxes
        .iter()
        .map(|b| {
            let h = b.half_extents_m;
            (
                to_parry_pose(&b.grasp_from_box),
                SharedShape::new(Cuboid::new(Vector::new(
                    h[0] as f32,
                    h[1] as f32,
                    h[2] as f32,
                ))),
            )
        })
        .collect();
    Compound::new(shapes)
}

/// Unit grasp-frame axes in the frame the grasp is expressed in.
pub fn grasp_axes(p: &Pose) -> [Vector3<f64>; 3] {
    let m = p.rotation.to_rotation_matrix();
    [
        m.matrix().column(0).into_owned(),
        m.matrix().column(1).into_owned(),
        m.matrix().column(2).into_owned(),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_bracket_the_opening_and_sit_behind_the_tips() {
        let g = GripperConfig::default();
        g.validate().unwrap();
        let [l, r, palm] = g.boxes(0.04);
        // Inner faces of the fingers are exactly the opening apart.
        let inner_l = l.grasp_from_box.translation.vector.y + l.half_extents_m[1];
        let inner_r = r.grasp_from_box.translation.vector.y - r.half_extents_m[1];
        assert!((inner_r - inner_l - 0.04).abs() < 1e-12);
        // Fingertips reach the bite beyond the origin; the palm touches the finger roots.
        let tip = l.grasp_from_box.translation.vector.x + l.half_extents_m[0];
        assert!((tip - g.finger_bite_m).abs() < 1e-12);
        let palm_front = palm.grasp_from_box.translation.vector.x + palm.half_extents_m[0];
        assert!((palm_front - (g.finger_bite_m - g.finger_length_m)).abs() < 1e-12);
        let s = l.swept_back(0.05);
        let back = s.grasp_from_box.translation.vector.x - s.half_extents_m[0];
        let tip_s = s.grasp_from_box.translation.vector.x + s.half_extents_m[0];
        assert!((tip_s - tip).abs() < 1e-12);
        assert!((back - (tip - g.finger_length_m - 0.05)).abs() < 1e-12);
        assert_eq!(compound_from_boxes(&g.boxes(0.08)).shapes().len(), 3);
    }

    #[test]
    fn bad_fields_are_named() {
        let g = GripperConfig {
            finger_bite_m: 0.1,
            ..GripperConfig::default()
        };
        assert!(
            g.validate()
                .unwrap_err()
                .to_string()
                .contains("finger_bite_m")
        );
        let g = GripperConfig {
            max_opening_m: -1.0,
            ..GripperConfig::default()
        };
        assert!(
            g.validate()
                .unwrap_err()
                .to_string()
                .contains("max_opening_m")
        );
    }
}
