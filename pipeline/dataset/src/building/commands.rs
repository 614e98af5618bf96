//! The commands behind the CLI: build, plan, status, finalize, source generate.

use std::path::Path;

use serde::Serialize;

use langshape_engine::complete::collect_quarantine;
use langshape_engine::plan::{ShardState, make_plan, shard_state};
use langshape_engine::{BuildDir, Marker};

use crate::catalog::Catalog;
use crate::layout::DatasetPaths;
use crate::manifest::Manifest;
use crate::run::{self, BuildOptions, BuildReport, read_manifest_copy};
use crate::{BuildContext, DatasetError, steps};

/// Builds the dataset of the manifest at `manifest_path` into the folder `out`, writing the dataset
/// card when the build is finalized.
pub fn build(
    manifest_path: &Path,
    out: &Path,
    opts: &BuildOptions,
) -> Result<BuildReport, DatasetError> {
    let manifest = Manifest::load(manifest_path)?;
    let dir = BuildDir::new(out);
    let report = run::run_build(&manifest, &dir, opts)?;
    if report.finalized {
        crate::card::write_from_dataset_json(&dir)?;
    }
    Ok(report)
}

/// Checks completeness, writes `dataset.json` (the engine) and the dataset card.
pub fn finalize(out: &Path) -> Result<(), DatasetError> {
    let dir = BuildDir::new(out);
    run::finalize(&dir)?;
    crate::card::write_from_dataset_json(&dir)
}

/// Per-stage counts of shard states.
#[derive(Debug, Clone, Serialize)]
pub struct StageStatus {
    /// The stage's name (e.g. `ingest`).
    pub stage: String,
    /// The stages it runs after.
    pub deps: Vec<String>,
    /// Shards whose committed output matches the current fingerprint.
    pub done: u32,
    /// Shards committed under an older fingerprint, to be re-run.
    pub stale: u32,
    /// Shards with no committed output yet.
    pub missing: u32,
    /// Objects processed by the done shards, from their completion markers.
    pub objects_done: u64,
    /// Objects the done shards quarantined.
    pub quarantined: u64,
}

/// The state of a build folder (or of a planned build): its size and, per stage, how many shards
/// are done, stale or missing.
#[derive(Debug, Clone, Serialize)]
pub struct BuildStatus {
    /// The build's name, from the manifest.
    pub name: String,
    /// The number of shards the build is split into.
    pub shards: u32,
    /// Objects the source scan accepted.
    pub objects_in_source: usize,
    /// Objects the source scan rejected.
    pub source_issues: usize,
    /// Shard counts of every stage, in dependency order.
    pub stages: Vec<StageStatus>,
    /// Quarantined objects over the whole build, source rejections included.
    pub quarantined_total: usize,
    /// Whether `dataset.json` exists, i.e. the build was finalized.
    pub finalized: bool,
    /// What the finalized check looked at, or why the build is not finalized.
    pub finalized_note: String,
}

fn status_for(
    ctx: &BuildContext,
    dir: &BuildDir,
    verify: bool,
) -> Result<BuildStatus, DatasetError> {
    let steps = steps::all();
    let plan = make_plan(ctx, &steps)?;
    let mut stages = Vec::new();
    for (k, step) in steps.iter().enumerate() {
        let mut s = StageStatus {
            stage: step.name().to_string(),
            deps: step.deps().iter().map(|d| d.to_string()).collect(),
            done: 0,
            stale: 0,
            missing: 0,
            objects_done: 0,
            quarantined: 0,
        };
        for shard in &plan.shards {
            let fp = &plan.stages[k].fingerprints[shard.index as usize];
            match shard_state(dir, step.name(), shard, fp) {
                ShardState::Done => {
                    s.done += 1;
                    if let Some(m) =
                        Marker::read(&dir.marker(step.name(), shard.index, shard.count))
                    {
                        s.objects_done += m.objects_done;
                        s.quarantined += m.quarantined.len() as u64;
                    }
                }
                ShardState::Stale => s.stale += 1,
                ShardState::Missing => s.missing += 1,
            }
        }
        stages.push(s);
    }
    let quarantined_total = collect_quarantine(dir, &plan, &steps, &ctx.catalog.issues).len();
    let finalized = finalized_state(ctx, dir, &plan, &steps, verify);
    Ok(BuildStatus {
        name: ctx.manifest.build.name.clone(),
        shards: ctx.manifest.build.shards,
        objects_in_source: ctx.catalog.objects.len(),
        source_issues: ctx.catalog.issues.len(),
        stages,
        quarantined_total,
        finalized: finalized.is_ok(),
        finalized_note: match finalized {
            Ok(note) | Err(note) => note,
        },
    })
}

/// Whether `dataset.json` describes the build as it is now: it parses, and its tables are
/// the completion record of the current markers, whose files are hashed unless `verify` is
/// off (then only their sizes are checked). The note says what was checked, or why not.
fn finalized_state(
    ctx: &BuildContext,
    dir: &BuildDir,
    plan: &langshape_engine::Plan,
    steps: &[&dyn langshape_engine::Step<BuildContext>],
    verify: bool,
) -> Result<String, String> {
    let path = dir.dataset_json();
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Err("no dataset.json".into());
    };
    let doc: crate::reader::DatasetJson = serde_json::from_str(&text)
        .map_err(|e| format!("dataset.json is not valid ({e}); run `langshape finalize`"))?;
    let record = if verify {
        langshape_engine::complete::completion(dir, plan, steps)
    } else {
        langshape_engine::complete::completion_unverified(dir, plan, steps)
    };
    match record {
        Err(langshape_engine::EngineError::Corrupt { problems }) => Err(format!(
            "{} committed file(s) differ from their markers (first: {}); run `langshape validate {} --repair`",
            problems.len(),
            problems.first().map(|p| p.to_string()).unwrap_or_default(),
            dir.root.display()
        )),
        Err(e) => Err(format!("the shards are not all committed: {e}")),
        Ok(r) if r.tables != doc.tables || doc.manifest != ctx.manifest => Err(
            "dataset.json describes other shards or another manifest than the build's; run `langshape finalize`"
                .into(),
        ),
        Ok(r) => {
            let files: usize = r.tables.values().map(|t| t.shards.len()).sum();
            Ok(if verify {
                format!("every committed file's sha256 checked against dataset.json ({files} public shard files)")
            } else {
                format!("sizes checked, checksums not verified (--no-verify; {files} public shard files)")
            })
        }
    }
}

/// The state of a build folder; reads only committed shards.
/// `verify` hashes every committed file to tell whether `dataset.json` still describes it.
pub fn status(out: &Path, verify: bool) -> Result<BuildStatus, DatasetError> {
    let dir = BuildDir::new(out);
    let manifest = read_manifest_copy(&dir)?;
    let (ctx, _tree) = context_without_writing(manifest, &dir)?;
    status_for(&ctx, &dir, verify)
}

/// What a build of `manifest` into `out` would run or skip (everything runs without `out`).
pub fn plan(manifest_path: &Path, out: Option<&Path>) -> Result<BuildStatus, DatasetError> {
    let manifest = Manifest::load(manifest_path)?;
    let scratch =
        Scratch(std::env::temp_dir().join(format!("langshape-plan-{}", std::process::id())));
    let dir = BuildDir::new(out.unwrap_or(&scratch.0));
    let (ctx, _tree) = context_without_writing(manifest, &dir)?;
    status_for(&ctx, &dir, false)
}

/// A scratch folder removed when dropped.
struct Scratch(std::path::PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Status and plan must not change the folder they look at. A procedural source that is not
/// written yet is generated into a scratch folder that lives as long as the returned guard
/// (fingerprints hash file contents, so they equal those a real build computes).
fn context_without_writing(
    manifest: Manifest,
    dir: &BuildDir,
) -> Result<(BuildContext, Option<Scratch>), DatasetError> {
    if matches!(
        manifest.source,
        crate::manifest::SourceSection::Procedural { .. }
    ) && !dir.source_tree().join("langshape-source.json").exists()
    {
        let scratch =
            Scratch(std::env::temp_dir().join(format!("langshape-scan-{}", std::process::id())));
        let catalog = Catalog::prepare(&manifest, &BuildDir::new(&scratch.0))?;
        return Ok((BuildContext { manifest, catalog }, Some(scratch)));
    }
    let catalog = Catalog::prepare(&manifest, dir)?;
    Ok((BuildContext { manifest, catalog }, None))
}

/// Prints a status as a table, one row per stage; with `dir`, also the quarantine total (and where
/// its details are) and whether the build is finalized; a closed stdout stops it.
pub fn print_status(s: &BuildStatus, dir: Option<&Path>) -> Result<(), crate::StdoutClosed> {
    crate::outln!(
        "dataset `{}`: {} objects in the source ({} rejected by the scan), {} shards",
        s.name,
        s.objects_in_source,
        s.source_issues,
        s.shards
    );
    crate::outln!(
        "{:<16} {:<22} {:>6} {:>6} {:>8} {:>9} {:>12}",
        "stage",
        "after",
        "done",
        "stale",
        "missing",
        "objects",
        "quarantined"
    );
    for st in &s.stages {
        crate::outln!(
            "{:<16} {:<22} {:>6} {:>6} {:>8} {:>9} {:>12}",
            st.stage,
            if st.deps.is_empty() {
                "-".to_string()
            } else {
                st.deps.join(",")
            },
            st.done,
            st.stale,
            st.missing,
            st.objects_done,
            st.quarantined
        );
    }
    if let Some(d) = dir {
        crate::outln!(
            "quarantined objects: {} (details: {})",
            s.quarantined_total,
            d.join("_state/quarantine.jsonl").display()
        );
        crate::outln!(
            "finalized: {} ({})",
            if s.finalized { "yes" } else { "no" },
            s.finalized_note
        );
    }
    Ok(())
}

/// Writes a procedural source tree of `per_category` objects for each of `categories` (every known
/// category when `None`) into `out`, seeded by `seed`; returns the number of objects written.
pub fn generate_source(
    out: &Path,
    per_category: u32,
    seed: u64,
    categories: Option<Vec<String>>,
) -> Result<usize, DatasetError> {
    let names: Vec<&str> = match &categories {
        Some(c) => c.iter().map(String::as_str).collect(),
        None => langshape_schema::CATEGORIES
            .iter()
            .map(|c| c.name)
            .collect(),
    };
    for n in &names {
        if langshape_schema::category_by_name(n).is_none() {
            return Err(DatasetError::Incomplete(format!(
                "unknown category `{n}`; known: {}",
                langshape_schema::CATEGORIES
                    .iter()
                    .map(|c| c.name)
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    }
    langshape_source::generate::generate_procedural_tree(out, &names, per_category, seed)?;
    Ok(names.len() * per_category as usize)
}

/// `langshape validate DIR --repair`: re-runs, with the manifest the folder was built with,
/// every shard whose files (or marker) are damaged and the same shard of every stage
/// downstream of it, then finalizes (dataset.json and the card).
pub fn repair(out: &Path, threads: Option<usize>) -> Result<BuildReport, DatasetError> {
    let dir = BuildDir::new(out);
    let manifest = read_manifest_copy(&dir)?;
    let opts = BuildOptions {
        threads,
        quiet: true,
        verify: true,
        ..BuildOptions::default()
    };
    let report = run::run_build(&manifest, &dir, &opts)?;
    crate::card::write_from_dataset_json(&dir)?;
    Ok(report)
}
