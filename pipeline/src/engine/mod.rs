//! The DAG engine: stages, shards, fingerprints, completion markers, the executor, locks and
//! finalize. It knows nothing of the domain; steps (in `crate::steps`) plug into it.

pub mod executor;
pub mod fingerprint;
pub mod layout;
pub mod lock;
pub mod plan;
pub mod step;

use std::path::PathBuf;

pub use layout::BuildDir;
pub use step::{Quarantine, Shard, ShardResult, Step, StepInput, TableSpec};

/// Failures of the engine itself (as opposed to one object's failure, which is quarantined).
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Writer(#[from] crate::writer::WriterError),
    #[error("{path}: {source}")]
    Table {
        path: PathBuf,
        source: langshape_schema::tables::TableError,
    },
    #[error(
        "the build folder is in use: {lock} is held by another langshape build (pid {pid}). Wait for it to finish, stop it, or build into another --out folder"
    )]
    Locked { lock: PathBuf, pid: String },
    #[error(transparent)]
    Source(#[from] langshape_source::SourceError),
    #[error(transparent)]
    Manifest(#[from] crate::manifest::ManifestError),
    #[error("{0}")]
    Incomplete(String),
    #[error("bad state file {path}: {message}")]
    State { path: PathBuf, message: String },
}

impl EngineError {
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        EngineError::Io {
            path: path.into(),
            source,
        }
    }
}
