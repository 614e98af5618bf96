//! Part-aware 6-DoF grasp detection on an observed point cloud (the paper's LangPartGPD
//! detection module) and the arithmetic of its simulation benchmark (Table IV).
//!
//! Pure domain code: a cloud (metres, any frame; the dataset's clouds are in the object
//! frame), an optional region mask from a grounding model and a gripper in, grasp candidates
//! out. Normals come from PCA over k nearest neighbours (kiddo k-d tree). Two samplers
//! ([`Sampler`]): the closing-region one (GPD / PointNetGPD: approach along a seed's inward
//! normal, the hand pushed in as deep as it goes free, the contacts the outermost points
//! between the pads; one observed side suffices) and the antipodal one (an axis in the
//! friction cone, the far contact on the closing line among the cloud's points; needs both
//! sides). Either keeps a grasp only when its contacts are in the region, no cloud point lies
//! inside the gripper's finger and palm boxes (swept along the final approach) and the
//! gripper stays above the table (and, with `occluded_depth_m` on a single view, out of the
//! slab the view hides behind its points). Sampling stops at `max_trials` (150) or `max_candidates`
//! (20), the paper's rule. A scorer ([`GraspScorer`]) ranks candidates; selection is the
//! highest score or a random candidate.

#![warn(missing_docs)]

mod closing;
mod detect;
mod hidden;
mod metrics;
mod normals;
mod params;
mod select;
mod table_stop;

pub use detect::{Candidate, CloudScene, Detection, Rejections, STAGE};
pub use metrics::{ConfigMetrics, InstructionOutcome, finger_part, relative_increase, summarize};
pub use normals::estimate_normals;
pub use params::{DetectParams, Sampler};
pub use select::{
    Configuration, GraspScorer, QualityScorer, RegionGrounder, SamplingArea, Selection,
    paper_configurations, select,
};

/// Why detection cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DetectError {
    /// A detection parameter is out of its range.
    #[error("grasp_detect.{field} {problem}")]
    Param {
        /// Name of the `[grasp_detect]` field.
        field: &'static str,
        /// What is wrong with its value.
        problem: String,
    },
    /// The gripper's dimensions are invalid.
    #[error("gripper: {0}")]
    Gripper(#[from] langshape_geometry::gripper::GripperError),
    /// The cloud has too few points for the normals' neighbourhoods.
    #[error(
        "the cloud has {points} points; detection needs at least {needed} (k nearest neighbours + 1 for the normals)"
    )]
    TooFewPoints {
        /// Points in the cloud.
        points: usize,
        /// Points needed (`normal_neighbours` + 1).
        needed: usize,
    },
    /// A point has a NaN or infinite coordinate.
    #[error("the cloud has a non-finite point at index {index}")]
    NonFinite {
        /// Index of the first such point.
        index: usize,
    },
    /// The region mask does not have one entry per point.
    #[error("the region mask has {mask} entries but the cloud has {points} points")]
    RegionLength {
        /// Entries in the mask.
        mask: usize,
        /// Points in the cloud.
        points: usize,
    },
    /// A merged cloud's viewpoints are not one per point.
    #[error("{viewpoints} viewpoints for a merged cloud of {points} points (one per point)")]
    ViewpointLength {
        /// Viewpoints given.
        viewpoints: usize,
        /// Points in the cloud.
        points: usize,
    },
    /// The k-d tree over the cloud could not be built.
    #[error("k-d tree over the cloud: {0}")]
    KdTree(String),
}
