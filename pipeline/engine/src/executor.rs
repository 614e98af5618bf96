//! The executor: runs every stage over the shards of this rank, skipping committed ones,
//! committing each shard's tables atomically and its marker last.

use std::collections::BTreeMap;
use std::time::Instant;

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;

use crate::layout::shard_stem;
use crate::plan::{Marker, Plan, ShardState, TableFile, shard_state};
use crate::step::{Context, Shard, Step, StepInput};
use crate::writer::{commit_bytes, write_parquet};
use crate::{BuildDir, EngineError};

/// How this process takes part in a build.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// This worker's rank: it runs the shards `i % world_size == rank`.
    pub rank: u32,
    /// The number of workers sharing the build folder.
    pub world_size: u32,
    /// No progress bars.
    pub quiet: bool,
    /// Prefix of the engine's own Parquet footer keys (`<prefix>.table`, `.stage`,
    /// `.shard`, `.fingerprint`).
    pub metadata_prefix: String,
    /// Footer key-value pairs the application writes into every shard file, before the
    /// engine's own.
    pub file_metadata: Vec<(String, String)>,
    /// Hash every committed shard before trusting it: a shard whose files are missing,
    /// truncated, changed or unreadable (or whose marker is) runs again, with the same shard
    /// of every stage downstream of it.
    pub verify: bool,
}

/// What one stage did in this run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct StageSummary {
    /// The stage.
    pub stage: String,
    /// Shards run.
    pub shards_run: u32,
    /// Shards skipped because they were committed with their current fingerprint.
    pub shards_skipped: u32,
    /// Objects completed in this rank's shards (run or skipped).
    pub objects_done: u64,
    /// Objects quarantined in this rank's shards.
    pub quarantined: u64,
    /// Wall seconds of the stage.
    pub seconds: f64,
    /// User + system CPU seconds of the whole process during the stage (all threads).
    pub cpu_seconds: f64,
}

/// Runs `f` on a rayon pool of `threads` workers (all cores when `None`); every parallel
/// loop of the engine and the steps runs inside it.
pub fn in_pool<R: Send>(
    threads: Option<usize>,
    f: impl FnOnce() -> R + Send,
) -> Result<R, EngineError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| EngineError::Incomplete(format!("cannot start thread pool: {e}")))?;
    Ok(pool.install(f))
}

fn progress_style() -> ProgressStyle {
    ProgressStyle::with_template(
        "{prefix:>15} [{bar:30}] {pos}/{len} objects  {per_sec}  ETA {eta}  {msg}",
    )
    .unwrap_or_else(|_| ProgressStyle::default_bar())
    .progress_chars("=> ")
}

/// Runs every stage of `plan` over this rank's shards, in DAG order, skipping the shards
/// committed with their current fingerprint. Stops after the first stage with a failed shard
/// (its other shards still commit) with that shard's error.
pub fn run_stages<C: Context>(
    ctx: &C,
    dir: &BuildDir,
    plan: &Plan,
    steps: &[&dyn Step<C>],
    opts: &RunOptions,
) -> Result<Vec<StageSummary>, C::Error> {
    let mine: Vec<&Shard> = plan
        .shards
        .iter()
        .filter(|s| s.index % opts.world_size.max(1) == opts.rank)
        .collect();
    let multi = MultiProgress::with_draw_target(if opts.quiet {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    });
    let forced = if opts.verify {
        let world = opts.world_size.max(1);
        let bad = crate::verify::verify_plan(dir, plan, steps, |i| i % world == opts.rank);
        for ((k, i), problems) in &bad {
            for p in problems {
                tracing::warn!(
                    stage = steps[*k].name(),
                    shard = i,
                    "{p}; the shard runs again"
                );
            }
        }
        crate::verify::with_downstream(steps, bad.into_keys())
    } else {
        Default::default()
    };
    let mut summaries = Vec::with_capacity(steps.len());
    for (k, step) in steps.iter().enumerate() {
        let started = Instant::now();
        let cpu_started = crate::procfs::process_cpu_seconds();
        let fingerprints = &plan.stages[k].fingerprints;
        let total: usize = mine.iter().map(|s| s.objects.len()).sum();
        let bar = multi.add(ProgressBar::new(total as u64));
        bar.set_style(progress_style());
        bar.set_prefix(step.name());
        let outcomes: Vec<Result<ShardOutcome, C::Error>> = mine
            .par_iter()
            .map(|shard| {
                let fp = &fingerprints[shard.index as usize];
                let state = if forced.contains(&(k, shard.index)) {
                    ShardState::Stale
                } else {
                    shard_state(dir, step.name(), shard, fp)
                };
                match state {
                    ShardState::Done => {
                        bar.inc(shard.objects.len() as u64);
                        let m = Marker::read(&dir.marker(step.name(), shard.index, shard.count));
                        Ok(ShardOutcome {
                            ran: false,
                            objects_done: m.as_ref().map(|m| m.objects_done).unwrap_or(0),
                            quarantined: m.map(|m| m.quarantined.len() as u64).unwrap_or(0),
                        })
                    }
                    ShardState::Stale | ShardState::Missing => {
                        run_shard(ctx, dir, *step, shard, fp, &bar, opts)
                    }
                }
            })
            .collect();
        let mut summary = StageSummary {
            stage: step.name().to_string(),
            ..Default::default()
        };
        let mut first_error = None;
        for o in outcomes {
            match o {
                Ok(o) => {
                    if o.ran {
                        summary.shards_run += 1;
                    } else {
                        summary.shards_skipped += 1;
                    }
                    summary.objects_done += o.objects_done;
                    summary.quarantined += o.quarantined;
                }
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        summary.seconds = started.elapsed().as_secs_f64();
        summary.cpu_seconds = match (cpu_started, crate::procfs::process_cpu_seconds()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        };
        bar.finish_with_message(format!(
            "{} run, {} skipped, {} quarantined",
            summary.shards_run, summary.shards_skipped, summary.quarantined
        ));
        summaries.push(summary);
        if let Some(e) = first_error {
            return Err(e);
        }
    }
    Ok(summaries)
}

struct ShardOutcome {
    ran: bool,
    objects_done: u64,
    quarantined: u64,
}

fn run_shard<C: Context>(
    ctx: &C,
    dir: &BuildDir,
    step: &dyn Step<C>,
    shard: &Shard,
    fingerprint: &str,
    bar: &ProgressBar,
    opts: &RunOptions,
) -> Result<ShardOutcome, C::Error> {
    let marker_path = dir.marker(step.name(), shard.index, shard.count);
    // The marker goes first so a crash between table commits can never leave an old marker
    // vouching for a mix of old and new tables.
    if marker_path.exists() {
        std::fs::remove_file(&marker_path).map_err(|e| EngineError::io(&marker_path, e))?;
    }
    for t in step.outputs() {
        remove_stale_temps(&dir.table(t.name, t.public, shard.index, shard.count));
    }
    let input = StepInput {
        ctx,
        dir,
        shard,
        progress: bar,
    };
    let result = step.run(&input)?;
    let mut tables = BTreeMap::new();
    let row_groups = step.row_group_rows(ctx);
    for ((spec, batch), rg) in step.outputs().iter().zip(&result.tables).zip(row_groups) {
        let rel = BuildDir::table_rel(spec.name, spec.public, shard.index, shard.count);
        let prefix = &opts.metadata_prefix;
        let mut meta = opts.file_metadata.clone();
        meta.extend([
            (format!("{prefix}.table"), spec.name.to_string()),
            (format!("{prefix}.stage"), step.name().to_string()),
            (
                format!("{prefix}.shard"),
                shard_stem(shard.index, shard.count),
            ),
            (format!("{prefix}.fingerprint"), fingerprint.to_string()),
        ]);
        let written =
            write_parquet(&dir.root.join(&rel), batch, rg, &meta).map_err(EngineError::from)?;
        tables.insert(
            spec.name.to_string(),
            TableFile {
                path: rel.to_string_lossy().into_owned(),
                rows: written.rows,
                bytes: written.bytes,
                sha256: written.sha256,
            },
        );
    }
    let mut quarantined = result.quarantined;
    quarantined.sort();
    let marker = Marker {
        stage: step.name().to_string(),
        version: step.version(),
        shard: shard.index,
        shards: shard.count,
        fingerprint: fingerprint.to_string(),
        tables,
        objects_done: result.objects_done,
        quarantined,
    };
    let text = serde_json::to_string_pretty(&marker).map_err(|e| EngineError::State {
        path: marker_path.clone(),
        message: e.to_string(),
    })?;
    commit_bytes(&marker_path, text.as_bytes()).map_err(EngineError::from)?;
    Ok(ShardOutcome {
        ran: true,
        objects_done: marker.objects_done,
        quarantined: marker.quarantined.len() as u64,
    })
}

/// Temp files of a killed writer of this shard (only this shard's owner writes them).
fn remove_stale_temps(final_path: &std::path::Path) {
    let (Some(dir), Some(name)) = (final_path.parent(), final_path.file_name()) else {
        return;
    };
    let prefix = format!(".{}.tmp-", name.to_string_lossy());
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            if e.file_name().to_string_lossy().starts_with(&prefix) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}
