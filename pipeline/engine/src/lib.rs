//! A domain-free DAG engine for batch builds: steps over shards of sorted work items
//! ("objects"), fingerprints of parameters and inputs, completion markers written last, an
//! advisory lock per rank, atomic Parquet commits and the completeness check of a finished
//! build. An application plugs in its context (what it builds from) and its steps; the engine
//! knows nothing of what the objects are.

#![warn(missing_docs)]

pub mod complete;
pub mod executor;
pub mod fingerprint;
pub mod layout;
pub mod lock;
pub mod plan;
pub mod procfs;
pub mod step;
pub mod verify;
pub mod writer;

use std::path::PathBuf;

pub use complete::{Completion, StageRecord, TableEntry};
pub use executor::{RunOptions, StageSummary};
pub use layout::{BuildDir, shard_stem};
pub use plan::{Marker, Plan, ShardState, TableFile};
pub use step::{Context, Quarantine, Shard, ShardResult, Step, StepInput, TableSpec};
pub use verify::FileProblem;

/// Failures of the engine itself (as opposed to one object's failure, which a step
/// quarantines). Every variant names the file or the state it is about.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// A file or folder could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A Parquet shard could not be encoded, committed or read.
    #[error(transparent)]
    Writer(#[from] writer::WriterError),
    /// Another live process holds the build folder's lock.
    #[error(
        "the build folder is in use: {lock} is held by another langshape build (pid {pid}). Wait for it to finish, stop it, or build into another --out folder"
    )]
    Locked {
        /// The lock file.
        lock: PathBuf,
        /// The holder's pid, as it wrote it into the lock file.
        pid: String,
    },
    /// The build is not complete, or a request does not fit it (the message says what).
    #[error("{0}")]
    Incomplete(String),
    /// Committed files are not what their markers recorded (or a marker is unreadable).
    #[error(
        "{} committed file(s) do not match their completion markers: {}",
        problems.len(),
        problems.iter().map(|p| p.to_string()).collect::<Vec<_>>().join("; ")
    )]
    Corrupt {
        /// Every problem found.
        problems: Vec<verify::FileProblem>,
    },
    /// A state file (marker, manifest copy) is unreadable or cannot be encoded.
    #[error("bad state file {path}: {message}")]
    State {
        /// The state file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
}

impl EngineError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        EngineError::Io {
            path: path.into(),
            source,
        }
    }
}
