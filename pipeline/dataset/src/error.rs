//! The dataset application's error: what a step, the catalog or finalize can fail with,
//! always naming the file.

use std::path::PathBuf;

use langshape_engine::EngineError;
use langshape_engine::writer::WriterError;

/// A failure of a build (one object's failure is a quarantine, not an error).
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// The engine failed (lock, commit, state files, an incomplete build).
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A shard file could not be written or read.
    #[error(transparent)]
    Writer(#[from] WriterError),
    /// A table shard does not hold the table's schema.
    #[error("{path}: {source}")]
    Table {
        /// The shard file.
        path: PathBuf,
        /// What does not fit.
        source: langshape_schema::tables::TableError,
    },
    /// The source cannot be scanned or written.
    #[error(transparent)]
    Source(#[from] langshape_source::SourceError),
    /// The manifest is unreadable or invalid.
    #[error(transparent)]
    Manifest(#[from] crate::manifest::ManifestError),
    /// Stdout was closed by its reader while a command printed (not a failure: the CLI ends
    /// quietly with status 0).
    #[error(transparent)]
    StdoutClosed(#[from] crate::output::StdoutClosed),
    /// The request does not fit the build (the message says what to do).
    #[error("{0}")]
    Incomplete(String),
    /// Committed files do not match their completion markers: the build is not finalized.
    #[error(
        "{dir}: {} committed file(s) do not match their completion markers, so the dataset is not finalized{}: {}. Repair with `langshape validate {dir} --repair` (it re-runs exactly those shards and the ones downstream of them)",
        problems.len(),
        if *unpublished { " (its old dataset.json was removed)" } else { "" },
        problems.iter().map(|p| p.to_string()).collect::<Vec<_>>().join("; "),
        dir = dir.display()
    )]
    Corrupt {
        /// The build folder.
        dir: PathBuf,
        /// Every bad file and what is wrong with it.
        problems: Vec<langshape_engine::FileProblem>,
        /// Whether an old `dataset.json` was removed.
        unpublished: bool,
    },
    /// A state file (manifest copy, marker, dataset.json) is unreadable or cannot be encoded.
    #[error("bad state file {path}: {message}")]
    State {
        /// The state file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
}

impl DatasetError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        DatasetError::Io {
            path: path.into(),
            source,
        }
    }
}
