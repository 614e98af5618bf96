//! Part-constrained antipodal grasp sampling (PointNetGPD / dex-net style): 6-DoF parallel-jaw
//! grasps drawn on one part's surface of an object, kept when both contacts lie on the part,
//! the jaws fit, and the gripper is collision-free at the grasp and along its final approach;
//! each grasp carries its force-closure friction, Ferrari-Canny value, sampler trial cost and
//! table reachability per placement.
//!
//! Pure domain code: meshes and labels in, [`GraspRecord`]s out. The object's BVH is built
//! once ([`GraspScene::new`]) and shared by all its parts.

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
    #[error("grasp_sample.{field} {problem}")]
    Param {
        field: &'static str,
        problem: String,
    },
    #[error("gripper: {0}")]
    Gripper(#[from] langshape_geometry::gripper::GripperError),
    #[error("face labels ({labels}) do not match the mesh ({faces} faces)")]
    LabelCount { labels: usize, faces: usize },
    #[error("mesh is empty or invalid: {0}")]
    Mesh(#[from] langshape_geometry::MeshError),
    #[error("part {part_label} has no surface on this mesh")]
    EmptyPart { part_label: u8 },
}
