//! Part-constrained antipodal grasp sampling (PointNetGPD / dex-net style): 6-DoF parallel-jaw
//! grasps drawn on one part's surface of an object, kept when both contacts lie on the part,
//! the jaws fit, and the gripper is collision-free at the grasp and along its final approach;
//! each grasp carries its force-closure friction, Ferrari-Canny value, sampler trial cost and
//! table reachability per placement.
//!
//! Pure domain code: meshes and labels in, [`GraspRecord`]s out. The object's BVH is built
//! once ([`GraspScene::new`]) and shared by all its parts.

#![warn(missing_docs)]

mod params;
pub mod quality;
mod sampler;
mod sat;

#[cfg(test)]
mod tests;

pub use langshape_schema::grasps::GraspRecord;
pub use params::GraspParams;
pub use sampler::{
    GraspScene, GripperVerdict, PartGrasps, Rejections, record_axes, sample_object_grasps,
};

/// Why grasps cannot be sampled.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GraspError {
    /// A `[grasp_sample]` parameter is out of range.
    #[error("grasp_sample.{field} {problem}")]
    Param {
        /// The parameter's name.
        field: &'static str,
        /// What is wrong with its value.
        problem: String,
    },
    /// The gripper configuration is invalid.
    #[error("gripper: {0}")]
    Gripper(#[from] langshape_geometry::gripper::GripperError),
    /// Not one face label per triangle.
    #[error("face labels ({labels}) do not match the mesh ({faces} faces)")]
    LabelCount {
        /// Labels given.
        labels: usize,
        /// Triangles of the mesh.
        faces: usize,
    },
    /// The mesh breaks a mesh invariant.
    #[error("mesh is empty or invalid: {0}")]
    Mesh(#[from] langshape_geometry::MeshError),
    /// No face of the mesh carries the part's label (or those faces have no area).
    #[error("part {part_label} has no surface on this mesh")]
    EmptyPart {
        /// The part's GLOBAL label.
        part_label: u8,
    },
}
