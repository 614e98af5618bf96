//! Integrity of committed shards: every file a completion marker vouches for is present, of
//! its recorded size and of its recorded SHA-256. Hashing streams each file once (disk
//! speed) and runs over files in parallel.

use std::collections::{BTreeMap, BTreeSet};

use rayon::prelude::*;
use serde::Serialize;

use crate::plan::{Marker, Plan};
use crate::step::{Context, Step};
use crate::{BuildDir, fingerprint};

/// One committed file that is not what its marker recorded, or a marker that cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub struct FileProblem {
    /// The file, relative to the build folder.
    pub path: String,
    /// What is wrong with it.
    pub problem: String,
}

impl std::fmt::Display for FileProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({})", self.path, self.problem)
    }
}

/// The problems of one marker's files: missing, truncated or grown, changed, unreadable.
pub fn check_marker_files(dir: &BuildDir, marker: &Marker) -> Vec<FileProblem> {
    let mut out = Vec::new();
    for t in marker.tables.values() {
        let path = dir.root.join(&t.path);
        let problem = match std::fs::metadata(&path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Some("missing".to_string()),
            Err(e) => Some(format!("unreadable: {e}")),
            Ok(md) if md.len() != t.bytes => Some(format!(
                "{} bytes where {} were committed",
                md.len(),
                t.bytes
            )),
            Ok(_) => match fingerprint::of_file(&path) {
                Err(e) => Some(format!("unreadable: {e}")),
                Ok(h) if h != t.sha256 => {
                    Some("its sha256 differs from the committed one: the file changed".into())
                }
                Ok(_) => None,
            },
        };
        if let Some(problem) = problem {
            out.push(FileProblem {
                path: t.path.clone(),
                problem,
            });
        }
    }
    out
}

/// The problems of one (stage, shard): its marker unreadable (when the file exists), or its
/// files' problems. A missing marker is no problem here (the shard is simply not committed).
pub fn check_shard(dir: &BuildDir, stage: &str, index: u32, count: u32) -> Vec<FileProblem> {
    let path = dir.marker(stage, index, count);
    if !path.exists() {
        return Vec::new();
    }
    match Marker::read(&path) {
        Some(m) => check_marker_files(dir, &m),
        None => vec![FileProblem {
            path: path
                .strip_prefix(&dir.root)
                .unwrap_or(&path)
                .display()
                .to_string(),
            problem: "the completion marker is not valid JSON (truncated or overwritten)".into(),
        }],
    }
}

/// Every (stage index, shard index) of `plan` whose marker or files have a problem, with the
/// problems; the shards `keep` selects are checked, in parallel.
pub fn verify_plan<C: Context>(
    dir: &BuildDir,
    plan: &Plan,
    steps: &[&dyn Step<C>],
    keep: impl Fn(u32) -> bool,
) -> BTreeMap<(usize, u32), Vec<FileProblem>> {
    let jobs: Vec<(usize, u32, u32)> = steps
        .iter()
        .enumerate()
        .flat_map(|(k, _)| plan.shards.iter().map(move |s| (k, s.index, s.count)))
        .filter(|&(_, i, _)| keep(i))
        .collect();
    jobs.par_iter()
        .filter_map(|&(k, i, n)| {
            let p = check_shard(dir, steps[k].name(), i, n);
            (!p.is_empty()).then_some(((k, i), p))
        })
        .collect()
}

/// The (stage index, shard index) pairs to re-run for `bad` ones: each bad shard and the
/// same shard of every stage downstream of its stage (their inputs may have been read
/// corrupted).
pub fn with_downstream<C: Context>(
    steps: &[&dyn Step<C>],
    bad: impl IntoIterator<Item = (usize, u32)>,
) -> BTreeSet<(usize, u32)> {
    let mut out: BTreeSet<(usize, u32)> = bad.into_iter().collect();
    let shards: BTreeSet<u32> = out.iter().map(|&(_, i)| i).collect();
    for i in shards {
        for (k, step) in steps.iter().enumerate() {
            let upstream_bad = step.deps().iter().any(|d| {
                steps
                    .iter()
                    .position(|s| s.name() == *d)
                    .is_some_and(|j| out.contains(&(j, i)))
            });
            if upstream_bad {
                out.insert((k, i));
            }
        }
    }
    out
}
