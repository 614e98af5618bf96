//! The grasp scorer on a build: its examples (labelled grasps or detected candidates), the
//! training loop and its evaluation.

pub mod eval;
pub mod examples;
pub mod train;

pub use eval::*;
pub use examples::*;
pub use train::*;
