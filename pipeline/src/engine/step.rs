//! What a stage declares to the engine and what it hands back for one shard.

use arrow::array::RecordBatch;
use indicatif::ProgressBar;
use serde::{Deserialize, Serialize};

use super::{BuildDir, EngineError};
use crate::catalog::Catalog;
use crate::manifest::Manifest;

/// One output table of a stage.
#[derive(Debug, Clone, Copy)]
pub struct TableSpec {
    pub name: &'static str,
    /// Public tables are the dataset; internal ones live under `_work/`.
    pub public: bool,
}

/// One object that a stage could not process, and why.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Quarantine {
    pub stage: String,
    pub object_id: String,
    /// The file the problem is in, when there is one.
    pub path: String,
    pub reason: String,
}

/// The objects of one shard.
#[derive(Debug, Clone)]
pub struct Shard {
    pub index: u32,
    pub count: u32,
    /// Indices into `Catalog::objects`, in object-id order.
    pub objects: Vec<usize>,
}

/// Everything a step may read while it runs one shard.
pub struct StepInput<'a> {
    pub manifest: &'a Manifest,
    pub catalog: &'a Catalog,
    pub dir: &'a BuildDir,
    pub shard: &'a Shard,
    pub progress: &'a ProgressBar,
}

/// A step's output for one shard: one batch per declared table, in declaration order.
pub struct ShardResult {
    pub tables: Vec<RecordBatch>,
    pub objects_done: u64,
    pub quarantined: Vec<Quarantine>,
}

/// A stage of the DAG. Implementations are thin adapters over a stage library.
pub trait Step: Send + Sync {
    fn name(&self) -> &'static str;
    /// Bump when the stage's output for the same inputs changes.
    fn version(&self) -> u32;
    /// Upstream stages whose shard outputs this stage reads (same shard index).
    fn deps(&self) -> &'static [&'static str];
    fn outputs(&self) -> &'static [TableSpec];
    /// The parameters that enter the fingerprint.
    fn params(&self, manifest: &Manifest) -> serde_json::Value;
    /// Digest of data files read by this shard beyond upstream tables (source files,
    /// templates...). Empty when there are none.
    fn input_digest(&self, _catalog: &Catalog, _shard: &Shard) -> Result<String, EngineError> {
        Ok(String::new())
    }
    /// Rows per Parquet row group for each output (same order as `outputs`).
    fn row_group_rows(&self, _manifest: &Manifest) -> Vec<usize> {
        vec![4096; self.outputs().len()]
    }
    fn run(&self, input: &StepInput<'_>) -> Result<ShardResult, EngineError>;
}
