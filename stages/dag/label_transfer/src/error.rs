//! Why an alignment or a label transfer failed; every variant is a quarantine reason.

use langshape_geometry::MeshError;

/// Errors of this stage. [`TransferError::PoorAlignment`] is kept apart from the input errors so
/// the pipeline can quarantine an object whose ICP ran but did not fit, with the numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransferError {
    /// A parameter (or an input's size) is out of range.
    #[error("invalid parameter `{field}`: {reason}")]
    InvalidParams {
        /// The parameter's name.
        field: &'static str,
        /// What is wrong with its value.
        reason: String,
    },
    /// The mesh breaks a mesh invariant.
    #[error("invalid mesh: {0}")]
    Mesh(#[from] MeshError),
    /// An input has no points.
    #[error("{what} is empty")]
    Empty {
        /// Which input.
        what: &'static str,
    },
    /// An input holds NaN or an infinity.
    #[error("{what} has a non-finite value at index {index}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// The first bad point's index.
        index: usize,
    },
    /// An input is flat or has no area, so no pose can be fitted to it.
    #[error("{what} is degenerate: bounding-box extents {extents:?}")]
    Degenerate {
        /// Which input.
        what: &'static str,
        /// Its bounding-box extents, in its own units.
        extents: [f64; 3],
    },
    /// The annotation has a different number of points and labels.
    #[error("{points} annotation points but {labels} labels")]
    LabelCountMismatch {
        /// Annotation points.
        points: usize,
        /// Point labels.
        labels: usize,
    },
    /// kiddo refused to build a nearest-neighbour tree.
    #[error("k-d tree over {what} could not be built: {reason}")]
    KdTree {
        /// What the tree was over.
        what: &'static str,
        /// kiddo's error.
        reason: String,
    },
    /// The ICP of one candidate produced a non-finite pose or score.
    #[error("ICP diverged (non-finite or non-positive scale) for candidate {candidate}")]
    Diverged {
        /// Index (0..24) of the axis-permutation candidate.
        candidate: usize,
    },
    /// The ICP ran but the best pose misses the quality gate ([`crate::Alignment::check`]).
    #[error(
        "poor alignment: rmse {rmse_m:.6} m (max {max_rmse_m:.6} m), fitness {fitness:.4} (min {min_fitness:.4})"
    )]
    PoorAlignment {
        /// RMSE of the annotation points to the surface, metres.
        rmse_m: f64,
        /// Share of annotation points within the inlier distance.
        fitness: f64,
        /// The largest RMSE the gate accepts, metres.
        max_rmse_m: f64,
        /// The smallest fitness the gate accepts.
        min_fitness: f64,
    },
}
