//! Ground-floor geometry shared by all stages: triangle meshes, surface sampling, frames,
//! the parry3d bridge and seeded randomness.

#![warn(missing_docs)]

pub mod directions;
pub mod frames;
pub mod gripper;
pub mod mesh;
pub mod parry_bridge;
pub mod rng;
pub mod sample;
pub mod shapes;
pub mod stats;

pub use frames::{Pose, Similarity, pose_from_row_major, pose_to_row_major};
pub use mesh::{Aabb3, Mesh, MeshError, MeshStats};
pub use rng::{Rng, SeedKey};
pub use sample::{SurfaceSample, SurfaceSampler};
