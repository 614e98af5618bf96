//! LangSHAPE's grasp scorer (PointNetGPD-style, the paper's part-aware grasp pose detection
//! score): for a candidate grasp, the cloud points between the fingers in the grasp frame
//! plus the approach vector, encoded by PointNet or PointNet++, to a success probability.
//!
//! * [`crop`]: the closing region and `crop_in_gripper`;
//! * [`model`]: the network, BCE with logits and an Adam trainer on candle;
//! * [`checkpoint`]: safetensors + JSON checkpoints with the gripper and dataset fingerprint;
//! * [`scorer`]: a loaded model scoring candidates on a cloud;
//! * [`metrics`]: accuracy, precision, recall, AUC, top-1 success per group;
//! * [`params`]: the `[grasp_score]` manifest section.
//!
//! This crate knows nothing of Parquet or build folders: the pipeline (`langshape
//! train-scorer`) reads grasps, labels and clouds and hands crops in.

#![warn(missing_docs)]

pub mod checkpoint;
pub mod crop;
pub mod metrics;
pub mod model;
pub mod params;
pub mod scorer;

pub use checkpoint::{
    CheckpointInfo, CheckpointMeta, load_checkpoint, load_optimizer_state, read_meta,
    save_checkpoint,
};
pub use crop::{ClosingRegion, CroppedGrasp, GraspCrop, crop_in_gripper};
pub use metrics::{ScoreMetrics, score_metrics};
pub use model::{
    EncoderKind, SaLevel, ScorerBatch, ScorerConfig, ScorerModel, Trainer, bce_with_logits,
};
pub use params::{ExampleSource, ScorerParams};
pub use scorer::{SCORE_BATCH, Scorer, crop_seed};

/// Errors of the grasp-score crate.
#[derive(Debug, thiserror::Error)]
pub enum ScoreError {
    /// Inputs whose lengths or shapes do not fit each other.
    #[error("shape mismatch: {0}")]
    Shape(String),
    /// No examples to evaluate.
    #[error("nothing to evaluate: {0}")]
    Empty(String),
    /// An invalid configuration, or a checkpoint this build does not read.
    #[error("invalid config: {0}")]
    Config(String),
    /// A tensor operation failed.
    #[error("candle: {0}")]
    Candle(#[from] candle_core::Error),
    /// The optimiser state does not load.
    #[error(transparent)]
    Adam(#[from] langshape_nn::AdamError),
    /// A checkpoint file could not be written or read.
    #[error(transparent)]
    CheckpointFile(#[from] langshape_nn::files::CheckpointFileError),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// What went wrong.
        source: std::io::Error,
    },
    /// A JSON file does not parse.
    #[error("{path}: {source}")]
    Json {
        /// The file.
        path: std::path::PathBuf,
        /// What went wrong.
        source: serde_json::Error,
    },
}

impl From<langshape_cloud::ShapeError> for ScoreError {
    fn from(e: langshape_cloud::ShapeError) -> Self {
        ScoreError::Shape(e.0)
    }
}
