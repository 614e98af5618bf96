//! The grasp-label stage's errors: bad parameters, a failed decomposition, a model MuJoCo
//! rejects, and a user gripper that does not fit its adapter (naming the file and element).

use std::path::PathBuf;

/// Errors of the grasp-label stage.
#[derive(Debug, thiserror::Error)]
pub enum LabelError {
    /// A parameter or input is out of range.
    #[error("`{field}`: {problem}")]
    Param {
        /// The parameter's (or input's) name.
        field: &'static str,
        /// What is wrong with it.
        problem: String,
    },
    /// VHACD (or a look-up mesh built from the object) failed.
    #[error("convex decomposition failed: {0}")]
    Decomposition(String),
    /// MuJoCo would not compile the scene, or the scene lacks an element the trial needs.
    #[error("MuJoCo rejected the trial model: {0}")]
    Compile(String),
    /// The user's gripper file or its adapter section is wrong; `element` names the MJCF
    /// element or adapter key at fault.
    #[error("user gripper {}: {element}: {problem}", path.display())]
    UserGripper {
        /// The gripper's MJCF file.
        path: PathBuf,
        /// The MJCF element or adapter key at fault.
        element: String,
        /// What is wrong with it.
        problem: String,
    },
    /// MuJoCo could not allocate an `MjData` for the scene.
    #[error("MuJoCo data allocation failed: {0}")]
    Data(String),
}
