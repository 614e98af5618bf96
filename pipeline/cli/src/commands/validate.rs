//! `langshape validate`: re-check a build folder: checksums, schemas and the dataset's invariants.

use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `langshape validate`.
#[derive(clap::Args)]
pub struct Args {
    /// The build folder (the --out of `langshape build`).
    pub dir: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// When a committed file is missing, truncated, changed or unreadable (or its marker or
    /// dataset.json is), re-run exactly those shards and the ones downstream of them with
    /// the build's recorded manifest, finalize, and validate again.
    #[arg(long)]
    pub repair: bool,
    /// With --repair: worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Runs `langshape validate`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Args {
        dir,
        json,
        repair,
        threads,
    } = args;
    let mut report = langshape_dataset::validate::validate(&dir)
        .with_context(|| format!("validating {}", dir.display()))?;
    if repair && !report.ok() {
        if !json {
            for v in &report.violations {
                langshape_dataset::outln!("{v}");
            }
            langshape_dataset::outln!(
                "{} violation(s); repairing: re-running the damaged shards and those downstream of them",
                report.violations.len()
            );
        }
        let built = langshape_dataset::commands::repair(&dir, threads)
            .with_context(|| format!("repairing {}", dir.display()))?;
        if !json {
            let ran: u32 = built.stages.iter().map(|s| s.shards_run).sum();
            langshape_dataset::outln!(
                "repaired: {ran} (stage, shard) run(s) again; validating again"
            );
        }
        report = langshape_dataset::validate::validate(&dir)
            .with_context(|| format!("validating {}", dir.display()))?;
    }
    if json {
        langshape_dataset::outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        for v in &report.violations {
            langshape_dataset::outln!("{v}");
        }
        langshape_dataset::outln!(
            "{}: {} files, {} rows checked, {} violation(s)",
            dir.display(),
            report.files_checked,
            report.rows_checked,
            report.violations.len()
        );
    }
    Ok(if report.ok() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
