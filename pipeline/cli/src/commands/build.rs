//! `langshape build`: run (or resume) a build: every stage over every shard, skipping
//! committed shards.

use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `langshape build`.
#[derive(clap::Args)]
pub struct Args {
    /// The build manifest (TOML), e.g. manifests/tiny.toml.
    pub manifest: PathBuf,
    /// Output folder (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Worker threads (default: all cores); the output bytes do not depend on it.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// This worker's rank, for a build split over N machines sharing one --out folder
    /// (default: $SLURM_ARRAY_TASK_ID or $JOB_COMPLETION_INDEX, else 0).
    #[arg(long)]
    pub rank: Option<u32>,
    /// Number of workers; each takes shards i with i % N == rank. Run `finalize` after all
    /// (default: $SLURM_ARRAY_TASK_COUNT or $LANGSHAPE_WORLD_SIZE, else 1).
    #[arg(long, value_name = "N")]
    pub world_size: Option<u32>,
    /// No progress bars, only errors and the summary.
    #[arg(long, short)]
    pub quiet: bool,
    /// Print the LLM requests the language stage would send (payloads and hashes, never
    /// the key) and exit without building or sending anything.
    #[arg(long)]
    pub dry_run: bool,
    /// Hash every committed shard before skipping it: shards whose files are missing,
    /// truncated, changed or unreadable (or whose marker is) run again, with the same shard
    /// of every stage downstream of them. Without it a committed shard is trusted by its
    /// marker and file size; finalize hashes everything either way.
    #[arg(long)]
    pub verify: bool,
}

/// Runs `langshape build`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Args {
        manifest,
        out,
        threads,
        rank,
        world_size,
        quiet,
        dry_run,
        verify,
    } = args;
    // The dataset application keeps the downstream sections untyped; check them before work.
    langshape_downstream::sections::DownstreamManifest::check_sections(&manifest)?;
    if dry_run {
        langshape_dataset::steps::language::dry_run(&manifest, &out)?;
        return Ok(ExitCode::SUCCESS);
    }
    let ranks =
        langshape_dataset::scale_out::resolve_ranks(rank, world_size, &|k| std::env::var(k).ok())?;
    for note in &ranks.overridden {
        tracing::warn!("{note}");
    }
    let (rank, world_size) = (ranks.rank, ranks.world_size);
    let opts = langshape_dataset::run::BuildOptions {
        threads,
        rank,
        world_size,
        quiet,
        verify,
    };
    let report = langshape_dataset::commands::build(&manifest, &out, &opts)
        .with_context(|| format!("build of {} into {}", manifest.display(), out.display()))?;
    langshape_dataset::outln!(
        "{:<16} {:>8} {:>8} {:>9} {:>12} {:>9}",
        "stage",
        "run",
        "skipped",
        "objects",
        "quarantined",
        "seconds"
    );
    for s in &report.stages {
        langshape_dataset::outln!(
            "{:<16} {:>8} {:>8} {:>9} {:>12} {:>9.2}",
            s.stage,
            s.shards_run,
            s.shards_skipped,
            s.objects_done,
            s.quarantined,
            s.seconds
        );
    }
    langshape_dataset::outln!(
        "{} objects in the source, {} rejected by the scan; quarantine report: {}",
        report.objects_in_source,
        report.source_issues,
        out.join("_state/quarantine.jsonl").display()
    );
    if report.finalized {
        langshape_dataset::outln!("dataset written: {}", out.join("dataset.json").display());
    } else {
        langshape_dataset::outln!(
            "rank {rank} of {world_size} done; run `langshape finalize {}` after every rank",
            out.display()
        );
    }
    if report.objects_built() == 0 && report.objects_in_source > 0 {
        eprintln!("error: no object could be built; see the quarantine report");
        return Ok(ExitCode::from(2));
    }
    if report.objects_in_source == 0 {
        eprintln!("error: the source has no objects; check the manifest's [source]");
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}
