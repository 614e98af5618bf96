//! The state of a whole build: its quarantine report and its completion record, the
//! engine's half of finalize (the application writes its dataset description from it).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::layout::shard_stem;
use crate::plan::{Marker, Plan, ShardState, TableFile, shard_state};
use crate::step::{Context, Quarantine};
use crate::writer::commit_bytes;
use crate::{BuildDir, EngineError, Step};

/// One stage of a complete build.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageRecord {
    /// The stage.
    pub name: String,
    /// Its version.
    pub version: u32,
    /// Its upstream stages.
    pub deps: Vec<String>,
    /// One fingerprint per shard, by shard index.
    pub fingerprints: Vec<String>,
}

/// One public table of a complete build: its rows and its shard files in shard order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TableEntry {
    /// Rows over every shard.
    pub rows: u64,
    /// The shard files, by shard index.
    pub shards: Vec<TableFile>,
}

/// A build in which every (stage, shard) is committed with its current fingerprint.
#[derive(Debug, Clone, PartialEq)]
pub struct Completion {
    /// The stages, in DAG order.
    pub stages: Vec<StageRecord>,
    /// The public tables by name.
    pub tables: BTreeMap<String, TableEntry>,
    /// Objects each stage completed, by stage name.
    pub objects_done: BTreeMap<String, u64>,
    /// Objects each stage quarantined, by stage name.
    pub quarantined: BTreeMap<String, u64>,
}

/// Every quarantined object: `before` (the application's own, e.g. objects its source scan
/// rejected), then each stage's committed, current shards, each group sorted.
pub fn collect_quarantine<C: Context>(
    dir: &BuildDir,
    plan: &Plan,
    steps: &[&dyn Step<C>],
    before: &[Quarantine],
) -> Vec<Quarantine> {
    let mut out: Vec<Quarantine> = before.to_vec();
    out.sort();
    for (k, step) in steps.iter().enumerate() {
        let mut stage: Vec<Quarantine> = Vec::new();
        for shard in &plan.shards {
            let fp = &plan.stages[k].fingerprints[shard.index as usize];
            if let Some(m) = Marker::read(&dir.marker(step.name(), shard.index, shard.count))
                && &m.fingerprint == fp
            {
                stage.extend(m.quarantined);
            }
        }
        stage.sort();
        out.extend(stage);
    }
    out
}

/// Writes `_state/quarantine.jsonl` from [`collect_quarantine`]: regenerated from the
/// current markers, so it is deterministic and never loses an entry on resume.
pub fn write_quarantine<C: Context>(
    dir: &BuildDir,
    plan: &Plan,
    steps: &[&dyn Step<C>],
    before: &[Quarantine],
) -> Result<(), EngineError> {
    let mut text = String::new();
    for q in collect_quarantine(dir, plan, steps, before) {
        if let Ok(line) = serde_json::to_string(&q) {
            text.push_str(&line);
            text.push('\n');
        }
    }
    commit_bytes(&dir.quarantine(), text.as_bytes())?;
    Ok(())
}

/// The completion record of a build, or the refusal naming every committed file that is not
/// what its marker recorded (size, SHA-256; every file is hashed) and every shard that is
/// not committed with its current fingerprint (and the stages it lacks). Identical for one
/// process or N ranks.
pub fn completion<C: Context>(
    dir: &BuildDir,
    plan: &Plan,
    steps: &[&dyn Step<C>],
) -> Result<Completion, EngineError> {
    let corrupt = crate::verify::verify_plan(dir, plan, steps, |_| true);
    if !corrupt.is_empty() {
        let mut problems: Vec<_> = corrupt.into_values().flatten().collect();
        problems.sort();
        return Err(EngineError::Corrupt { problems });
    }
    completion_unverified(dir, plan, steps)
}

/// [`completion`] without hashing: committed files are only checked for their recorded
/// size (a quick look, as `status --no-verify` takes).
pub fn completion_unverified<C: Context>(
    dir: &BuildDir,
    plan: &Plan,
    steps: &[&dyn Step<C>],
) -> Result<Completion, EngineError> {
    // Shard index -> the stages not committed for it.
    let mut missing: BTreeMap<u32, Vec<&str>> = BTreeMap::new();
    let mut out = Completion {
        stages: Vec::with_capacity(steps.len()),
        tables: BTreeMap::new(),
        objects_done: BTreeMap::new(),
        quarantined: BTreeMap::new(),
    };
    for (k, step) in steps.iter().enumerate() {
        let sp = &plan.stages[k];
        let (mut done, mut q) = (0u64, 0u64);
        for shard in &plan.shards {
            let fp = &sp.fingerprints[shard.index as usize];
            if shard_state(dir, step.name(), shard, fp) != ShardState::Done {
                missing.entry(shard.index).or_default().push(step.name());
                continue;
            }
            if let Some(m) = Marker::read(&dir.marker(step.name(), shard.index, shard.count)) {
                done += m.objects_done;
                q += m.quarantined.len() as u64;
                for spec in step.outputs().iter().filter(|t| t.public) {
                    if let Some(t) = m.tables.get(spec.name) {
                        let entry =
                            out.tables
                                .entry(spec.name.to_string())
                                .or_insert_with(|| TableEntry {
                                    rows: 0,
                                    shards: Vec::new(),
                                });
                        entry.rows += t.rows;
                        entry.shards.push(t.clone());
                    }
                }
            }
        }
        out.quarantined.insert(step.name().to_string(), q);
        out.objects_done.insert(step.name().to_string(), done);
        out.stages.push(StageRecord {
            name: step.name().to_string(),
            version: step.version(),
            deps: sp.deps.iter().map(|d| d.to_string()).collect(),
            fingerprints: sp.fingerprints.clone(),
        });
    }
    if !missing.is_empty() {
        return Err(EngineError::Incomplete(missing_shards_message(
            &missing,
            plan.shards.len(),
            steps.len(),
        )));
    }
    Ok(out)
}

/// The refusal of an incomplete build: every incomplete shard (none left out) with the
/// stages it lacks, and which rank of an N-rank build owns it.
fn missing_shards_message(
    missing: &BTreeMap<u32, Vec<&str>>,
    shards: usize,
    stages: usize,
) -> String {
    let count = shards as u32;
    let list: Vec<String> = missing
        .iter()
        .map(|(&i, st)| {
            let what = if st.len() == stages {
                "all stages".to_string()
            } else {
                st.join(", ")
            };
            format!("{} ({what})", shard_stem(i, count))
        })
        .collect();
    let indices: Vec<String> = missing.keys().map(u32::to_string).collect();
    format!(
        "cannot finalize: {} of {shards} shard(s) are not committed with their current fingerprint: {}. Shard i belongs to rank i % N of an N-rank build (missing shard indices: {}); run `langshape build` for those ranks (or every rank) first",
        missing.len(),
        list.join("; "),
        indices.join(" ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finalize_refusal_lists_every_missing_shard_and_its_stages() {
        let mut missing: BTreeMap<u32, Vec<&str>> = BTreeMap::new();
        for i in [1u32, 5, 9, 13, 17, 21, 25, 29, 33, 37, 41, 45] {
            missing.insert(i, vec!["ingest", "render"]);
        }
        missing.insert(2, vec!["render"]);
        let m = missing_shards_message(&missing, 48, 2);
        assert!(m.starts_with("cannot finalize: 13 of 48 shard(s)"), "{m}");
        assert!(m.contains("shard-00001-of-00048 (all stages)"), "{m}");
        assert!(m.contains("shard-00045-of-00048 (all stages)"), "{m}");
        assert!(m.contains("shard-00002-of-00048 (render)"), "{m}");
        assert!(
            m.contains("missing shard indices: 1 2 5 9 13 17 21 25 29 33 37 41 45)"),
            "{m}"
        );
        assert!(!m.contains("..."), "{m}");
    }
}
