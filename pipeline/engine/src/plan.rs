//! Shards, fingerprints and the state of each (stage, shard): what a build would run or skip.

use std::collections::BTreeMap;
use std::path::Path;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::step::{Context, Quarantine, Shard, Step};
use crate::{BuildDir, EngineError, fingerprint};

/// Contiguous runs of the sorted object ids: shard i holds objects [i*n/S, (i+1)*n/S).
/// Independent of threads and machines by construction.
pub fn cut_shards(num_objects: usize, count: u32) -> Vec<Shard> {
    let s = count.max(1) as usize;
    (0..s)
        .map(|i| Shard {
            index: i as u32,
            count: s as u32,
            objects: (i * num_objects / s..(i + 1) * num_objects / s).collect(),
        })
        .collect()
}

/// A committed table file, as recorded in a marker and in `dataset.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TableFile {
    /// Relative to the build folder.
    pub path: String,
    /// Rows in the file.
    pub rows: u64,
    /// Size of the file in bytes.
    pub bytes: u64,
    /// SHA-256 (hex) of the file's bytes.
    pub sha256: String,
}

/// The completion marker of one (stage, shard), written after its tables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    /// The stage.
    pub stage: String,
    /// The stage's version when it ran.
    pub version: u32,
    /// The shard's index.
    pub shard: u32,
    /// The number of shards.
    pub shards: u32,
    /// The (stage, shard) fingerprint the outputs were made under.
    pub fingerprint: String,
    /// Each output table's committed file.
    pub tables: BTreeMap<String, TableFile>,
    /// Objects the stage completed.
    pub objects_done: u64,
    /// Objects the stage refused.
    pub quarantined: Vec<Quarantine>,
}

impl Marker {
    /// The marker at `path`; `None` when it is missing or unreadable (the shard then runs
    /// again).
    pub fn read(path: &Path) -> Option<Marker> {
        let text = std::fs::read_to_string(path).ok()?;
        serde_json::from_str(&text).ok()
    }
}

/// Where a (stage, shard) stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ShardState {
    /// Committed with the current fingerprint: skipped.
    Done,
    /// Committed with another fingerprint (inputs or parameters changed): re-run.
    Stale,
    /// Never committed (or its files are gone): run.
    Missing,
}

/// The fingerprints of one stage, per shard.
#[derive(Debug, Clone)]
pub struct StagePlan {
    /// The stage.
    pub name: &'static str,
    /// Its upstream stages.
    pub deps: &'static [&'static str],
    /// One fingerprint per shard, by shard index.
    pub fingerprints: Vec<String>,
}

/// The shards of a build and every (stage, shard) fingerprint.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The shards, by index.
    pub shards: Vec<Shard>,
    /// The stages, in DAG order.
    pub stages: Vec<StagePlan>,
}

impl Plan {
    /// The plan of stage `name`.
    pub fn stage(&self, name: &str) -> Option<&StagePlan> {
        self.stages.iter().find(|s| s.name == name)
    }
}

/// Fingerprint of every (stage, shard): stage version + parameters + the shard's object ids +
/// its data-file digest + the fingerprints of the same shard of every upstream stage.
pub fn make_plan<C: Context>(ctx: &C, steps: &[&dyn Step<C>]) -> Result<Plan, C::Error> {
    let shards = cut_shards(ctx.object_count(), ctx.shard_count());
    let mut stages: Vec<StagePlan> = Vec::with_capacity(steps.len());
    for step in steps {
        let params = step.params(ctx);
        let digests: Vec<String> = shards
            .par_iter()
            .map(|s| step.input_digest(ctx, s))
            .collect::<Result<_, _>>()?;
        let mut fps = Vec::with_capacity(shards.len());
        for (shard, digest) in shards.iter().zip(digests) {
            let mut deps = serde_json::Map::new();
            for d in step.deps() {
                let up = stages.iter().find(|s| s.name == *d).ok_or_else(|| {
                    EngineError::Incomplete(format!(
                        "stage `{}` depends on `{d}`, which is not before it in the DAG",
                        step.name()
                    ))
                })?;
                deps.insert(
                    (*d).to_string(),
                    up.fingerprints[shard.index as usize].clone().into(),
                );
            }
            let ids: Vec<&str> = shard.objects.iter().map(|&i| ctx.object_id(i)).collect();
            let v = serde_json::json!({
                "stage": step.name(),
                "version": step.version(),
                "params": params,
                "shard": shard.index,
                "shards": shard.count,
                "objects": ids,
                "inputs": digest,
                "deps": deps,
            });
            fps.push(fingerprint::of_json(&v));
        }
        stages.push(StagePlan {
            name: step.name(),
            deps: step.deps(),
            fingerprints: fps,
        });
    }
    Ok(Plan { shards, stages })
}

/// Whether a (stage, shard) is committed with `fingerprint`; table files must still exist with
/// their recorded size.
pub fn shard_state(dir: &BuildDir, stage: &str, shard: &Shard, fingerprint: &str) -> ShardState {
    let Some(m) = Marker::read(&dir.marker(stage, shard.index, shard.count)) else {
        return ShardState::Missing;
    };
    let files_ok = m.tables.values().all(|t| {
        std::fs::metadata(dir.root.join(&t.path))
            .map(|md| md.len() == t.bytes)
            .unwrap_or(false)
    });
    if !files_ok {
        ShardState::Missing
    } else if m.fingerprint == fingerprint {
        ShardState::Done
    } else {
        ShardState::Stale
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_cover_every_object_once_in_order() {
        for n in [0usize, 1, 5, 16, 33] {
            for s in [1u32, 2, 4, 7] {
                let shards = cut_shards(n, s);
                assert_eq!(shards.len(), s as usize);
                let all: Vec<usize> = shards.iter().flat_map(|s| s.objects.clone()).collect();
                assert_eq!(all, (0..n).collect::<Vec<_>>());
            }
        }
    }
}
