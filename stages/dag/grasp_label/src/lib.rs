//! Grasp success labels from MuJoCo physics (mujoco-rs, libmujoco 3.17): VHACD convex
//! decomposition of the object, the MJCF model of object and gripper, and the close-lift-shake
//! trial with its metrics and failure reason, and the trial's analytic twin.
//!
//! Pure domain code: no shards, no files beyond a user gripper's MJCF. Threading is the
//! caller's: compile one [`TrialScene`] per object (its `MjModel` is `Sync`), give every
//! worker its own `MjData` from [`TrialScene::make_data`], and call
//! [`TrialScene::run_trial`]; each trial resets the state, so results do not depend on the
//! thread count.

#![warn(missing_docs)]

pub mod clearance;
pub mod contact_parts;
pub mod decompose;
pub mod error;
pub mod measure;
pub mod outcome;
pub mod params;
#[cfg(test)]
mod probe;
mod protrusion;
pub mod robust;
pub mod scene;
pub mod trial;
pub mod twin;
pub mod user_gripper;

pub use clearance::{Clearance, clear_grasps_with, clear_sampled_grasps};
pub use contact_parts::PartLookup;
pub use decompose::{ConvexPiece, Decomposition, decompose};
pub use error::LabelError;
pub use measure::{FrameBox, MeasuredGripper, PadStation};
pub use params::{LabelParams, TrialParams, VhacdParams};
pub use robust::{Perturbation, RobustOutcome, RobustParams, RobustWorker};
pub use scene::{TablePlane, TrialScene};
pub use trial::{FailureReason, FingerContacts, TrialOutcome};
pub use twin::{TwinLimit, TwinObject, TwinVerdict};
pub use user_gripper::{MeasureCache, UserGripper};

#[cfg(test)]
mod physics_report;
#[cfg(test)]
mod physics_tests;
#[cfg(test)]
mod robust_tests;
#[cfg(test)]
mod test_meshes;
#[cfg(test)]
mod tests;
