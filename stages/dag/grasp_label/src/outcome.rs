//! What one grasp trial reports: its outcome and metrics, the failure reason, and where each
//! finger touched the object.

use serde::{Deserialize, Serialize};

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
    /// Largest displacement of the object's centre of mass relative to the pads after closing.
    pub slip_m: f64,
    /// Largest rotation of the object relative to the pads after closing, radians.
    pub slip_rad: f64,
    /// Mean normal force per pad over the hold (the grip a robot's fingers would feel),
    /// newtons; `None` when the trial ended before the hold.
    pub grip_force_n: Option<f64>,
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
            slip_rad: 0.0,
            grip_force_n: None,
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
