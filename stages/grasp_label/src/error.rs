//! The grasp-label stage's errors: bad parameters, a failed decomposition, a model MuJoCo
//! rejects, and a user gripper that does not fit its adapter (naming the file and element).

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum LabelError {
    #[error("`{field}`: {problem}")]
    Param {
        field: &'static str,
        problem: String,
    },
    #[error("convex decomposition failed: {0}")]
    Decomposition(String),
    #[error("MuJoCo rejected the trial model: {0}")]
    Compile(String),
    /// The user's gripper file or its adapter section is wrong; `element` names the MJCF
    /// element or adapter key at fault.
    #[error("user gripper {}: {element}: {problem}", path.display())]
    UserGripper {
        path: PathBuf,
        element: String,
        problem: String,
    },
    #[error("MuJoCo data allocation failed: {0}")]
    Data(String),
}
