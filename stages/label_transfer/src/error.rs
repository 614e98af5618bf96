//! Why an alignment or a label transfer failed; every variant is a quarantine reason.

use langshape_geometry::MeshError;

/// Errors of this stage. [`TransferError::PoorAlignment`] is kept apart from the input errors so
/// the pipeline can quarantine an object whose ICP ran but did not fit, with the numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransferError {
    #[error("invalid parameter `{field}`: {reason}")]
    InvalidParams { field: &'static str, reason: String },
    #[error("invalid mesh: {0}")]
    Mesh(#[from] MeshError),
    #[error("{what} is empty")]
    Empty { what: &'static str },
    #[error("{what} has a non-finite value at index {index}")]
    NonFinite { what: &'static str, index: usize },
    #[error("{what} is degenerate: bounding-box extents {extents:?}")]
    Degenerate {
        what: &'static str,
        extents: [f64; 3],
    },
    #[error("{points} annotation points but {labels} labels")]
    LabelCountMismatch { points: usize, labels: usize },
    #[error("k-d tree over {what} could not be built: {reason}")]
    KdTree { what: &'static str, reason: String },
    #[error("ICP diverged (non-finite or non-positive scale) for candidate {candidate}")]
    Diverged { candidate: usize },
    #[error(
        "poor alignment: rmse {rmse_m:.6} m (max {max_rmse_m:.6} m), fitness {fitness:.4} (min {min_fitness:.4})"
    )]
    PoorAlignment {
        rmse_m: f64,
        fitness: f64,
        max_rmse_m: f64,
        min_fitness: f64,
    },
}
