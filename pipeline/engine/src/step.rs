//! What an application declares to the engine (its context and its steps) and what a step
//! hands back for one shard.

use arrow::array::RecordBatch;
use indicatif::ProgressBar;
use serde::{Deserialize, Serialize};

use crate::{BuildDir, EngineError};

/// What the engine needs of the application it runs: the objects to cut into shards, the
/// shard count and the application's error type, into which engine failures convert.
pub trait Context: Sync {
    /// The application's error; a step's and the engine's failures meet in it.
    type Error: From<EngineError> + Send;
    /// Number of objects (work items) in the build.
    fn object_count(&self) -> usize;
    /// The id of object `index`; ids are sorted, so a shard's objects never depend on order
    /// of discovery, threads or machines.
    fn object_id(&self, index: usize) -> &str;
    /// How many shards the objects are cut into.
    fn shard_count(&self) -> u32;
}

/// One output table of a stage.
#[derive(Debug, Clone, Copy)]
pub struct TableSpec {
    /// The table's folder name in the build.
    pub name: &'static str,
    /// Public tables are the dataset; internal ones live under `_work/`.
    pub public: bool,
}

/// One object that a stage could not process, and why.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Quarantine {
    /// The stage that refused the object.
    pub stage: String,
    /// The object's id.
    pub object_id: String,
    /// The file the problem is in, when there is one.
    pub path: String,
    /// What is wrong, and how to fix it where that is known.
    pub reason: String,
}

/// The objects of one shard.
#[derive(Debug, Clone)]
pub struct Shard {
    /// This shard's index, from 0.
    pub index: u32,
    /// The number of shards in the build.
    pub count: u32,
    /// Object indices (into the context's sorted ids), in id order.
    pub objects: Vec<usize>,
}

/// Everything a step may read while it runs one shard.
pub struct StepInput<'a, C: ?Sized> {
    /// The application's context.
    pub ctx: &'a C,
    /// The build folder.
    pub dir: &'a BuildDir,
    /// The shard to run.
    pub shard: &'a Shard,
    /// Advanced by one per object done.
    pub progress: &'a ProgressBar,
}

/// A step's output for one shard: one batch per declared table, in declaration order.
pub struct ShardResult {
    /// One batch per entry of [`Step::outputs`].
    pub tables: Vec<RecordBatch>,
    /// Objects of the shard the step completed.
    pub objects_done: u64,
    /// Objects of the shard the step refused, with their reasons.
    pub quarantined: Vec<Quarantine>,
}

/// A stage of the DAG. Implementations are thin adapters over a stage library.
pub trait Step<C: Context>: Send + Sync {
    /// The stage's name: its marker folder and the key of its fingerprints.
    fn name(&self) -> &'static str;
    /// Bump when the stage's output for the same inputs changes.
    fn version(&self) -> u32;
    /// Upstream stages whose shard outputs this stage reads (same shard index).
    fn deps(&self) -> &'static [&'static str];
    /// The tables the stage writes per shard.
    fn outputs(&self) -> &'static [TableSpec];
    /// The parameters that enter the fingerprint.
    fn params(&self, ctx: &C) -> serde_json::Value;
    /// Digest of data files read by this shard beyond upstream tables (source files,
    /// templates...). Empty when there are none.
    fn input_digest(&self, _ctx: &C, _shard: &Shard) -> Result<String, C::Error> {
        Ok(String::new())
    }
    /// Rows per Parquet row group for each output (same order as `outputs`).
    fn row_group_rows(&self, _ctx: &C) -> Vec<usize> {
        vec![4096; self.outputs().len()]
    }
    /// Runs one shard.
    fn run(&self, input: &StepInput<'_, C>) -> Result<ShardResult, C::Error>;
}
