//! LangSHAPE's 3D part language grounding (the paper's P(R | C, Q)): given a point cloud and
//! an instruction, a per-point probability that the point belongs to the instructed part.
//!
//! * [`model`]: the PointNet++ point encoder (set abstraction + feature propagation to 128-d
//!   per point), the sentence head (two FC layers from a frozen encoder's embedding to 128-d),
//!   the fusion MLP with a per-point logit, the BCE loss and an Adam trainer, on candle;
//! * [`text`]: the frozen BERT-family sentence encoder (all-MiniLM-L6-v2 by default), its
//!   forward pass in [`bert`] on candle-nn, with masked mean pooling;
//! * [`params`]: the `[grounding]` manifest section (method, split, modes, input, the
//!   paper's hyper-parameters);
//! * [`metrics`]: the paper's Accuracy, Part / Object / Instance avg IoU;
//! * [`scratch`]: Scratch-grounding's text encoder, a Transformer trained from scratch in
//!   place of the frozen one, with its tokenizer wrapper;
//! * [`zero`]: Zero-grounding, cosine between a part-segmentation encoder's point features
//!   and the projected frozen sentence embedding, with that segmentation model's trainer.
//!
//! This crate knows nothing of Parquet or build folders: the pipeline reads the dataset and
//! hands clouds, masks and sentences in.

#![warn(missing_docs)]

pub mod bert;
pub mod checkpoint;
pub mod metrics;
pub mod model;
pub mod params;
pub mod scratch;
pub mod text;
pub mod zero;

pub use checkpoint::{
    CheckpointInfo, CheckpointMeta, load_checkpoint, load_optimizer_state, read_meta,
    save_checkpoint,
};
pub use langshape_nn::{Adam, AdamParams};
pub use metrics::{GroundingMetrics, MetricsReport, sample_iou};
pub use model::{
    FpConfig, GroundingBatch, GroundingConfig, GroundingModel, PointHierarchy, SaConfig, Trainer,
    bce_with_logits, normalize_unit_sphere, seeded_init,
};
pub use params::{GroundingParams, InputKind, Method};
pub use scratch::{ScratchTextConfig, ScratchTextEncoder, ScratchTokenizer};
pub use text::{SentenceEncoder, minilm_dir_in_venv};
pub use zero::{
    SHAPENET_PART_CLASSES, SegMeta, SegModel, SegTrainer, ZeroGrounding, labels_tensor,
    load_seg_model, save_seg_model,
};

impl From<langshape_cloud::ShapeError> for GroundingError {
    fn from(e: langshape_cloud::ShapeError) -> Self {
        GroundingError::Shape(e.0)
    }
}

/// Errors of the grounding crate.
#[derive(Debug, thiserror::Error)]
pub enum GroundingError {
    /// Inputs whose lengths or shapes do not fit each other.
    #[error("shape mismatch: {0}")]
    Shape(String),
    /// An empty input: no samples to evaluate, no sentences to tokenize.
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
    /// The tokenizer failed to load or to encode a sentence.
    #[error("tokenizer: {0}")]
    Tokenizer(String),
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
    /// The sentence encoder's files are not where they were looked for.
    #[error("sentence encoder files not found: {0}")]
    MissingEncoder(String),
}
