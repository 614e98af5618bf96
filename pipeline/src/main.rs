//! The `langshape` command line: build, plan, status, finalize, source generate, bench.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use langshape::commands;
use langshape::engine::executor::BuildOptions;

/// Build LangSHAPE-style datasets (part-labelled point clouds in a table scene) from
/// part-annotated meshes: ShapeNet, your own OBJ folders, or the embedded procedural source.
///
/// Quick start:  langshape build manifests/tiny.toml --out build/tiny
///               langshape status build/tiny
#[derive(Parser)]
#[command(name = "langshape", version, about, long_about, verbatim_doc_comment)]
struct Cli {
    /// Log filter (tracing syntax: `info`, `langshape=debug`); RUST_LOG also works.
    #[arg(long, global = true, default_value = "warn", env = "LANGSHAPE_LOG")]
    log: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run (or resume) a build: every stage over every shard, skipping committed shards.
    ///
    /// Re-running a finished build does nothing; a killed build resumes where it stopped; a
    /// changed parameter re-runs only the stages that depend on it. Objects that fail are
    /// quarantined in DIR/_state/quarantine.jsonl and the build goes on.
    Build {
        /// The build manifest (TOML), e.g. manifests/tiny.toml.
        manifest: PathBuf,
        /// Output folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Worker threads (default: all cores). Output bytes do not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// This worker's rank, for a build split over N machines sharing one --out folder.
        #[arg(long, default_value_t = 0, requires = "world_size")]
        rank: u32,
        /// Number of workers; each takes shards i with i % N == rank. Run `finalize` after all.
        #[arg(long, default_value_t = 1)]
        world_size: u32,
        /// No progress bars, only errors and the summary.
        #[arg(long, short)]
        quiet: bool,
        /// Print the LLM requests the language stage would send (payloads and hashes, never
        /// the key) and exit without building or sending anything.
        #[arg(long)]
        dry_run: bool,
    },
    /// Print the stage DAG, the shard count, and what a build would run or skip.
    Plan {
        manifest: PathBuf,
        /// Compare against this existing build folder.
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Per stage: shards done / stale / missing, objects done and quarantined.
    Status {
        dir: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Check that every stage is complete and write dataset.json (after multi-rank builds).
    Finalize { dir: PathBuf },
    /// Work with sources.
    Source {
        #[command(subcommand)]
        command: SourceCommand,
    },
    /// Time the per-object stages (label transfer, rendering) on procedural objects.
    Bench {
        /// Objects per category.
        #[arg(long, default_value_t = 2)]
        per_category: u32,
        #[arg(long, default_value_t = 7)]
        seed: u64,
        /// Repeat each measurement and keep the fastest run.
        #[arg(long, default_value_t = 3)]
        repeats: u32,
    },
}

#[derive(Subcommand)]
enum SourceCommand {
    /// Write the procedural source tree in the ShapeNetCore v2 / ShapeNet-part v0 layouts.
    Generate {
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 1)]
        per_category: u32,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Comma-separated categories (default: all 16).
        #[arg(long, value_delimiter = ',')]
        categories: Option<Vec<String>>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .or_else(|_| tracing_subscriber::EnvFilter::try_new(&cli.log))
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    match run(cli.command) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(command: Command) -> anyhow::Result<ExitCode> {
    match command {
        Command::Build {
            manifest,
            out,
            threads,
            rank,
            world_size,
            quiet,
            dry_run,
        } => {
            if dry_run {
                langshape::steps::language::dry_run(&manifest, &out)?;
                return Ok(ExitCode::SUCCESS);
            }
            let opts = BuildOptions {
                threads,
                rank,
                world_size,
                quiet,
            };
            let report = commands::build(&manifest, &out, &opts).with_context(|| {
                format!("build of {} into {}", manifest.display(), out.display())
            })?;
            println!(
                "{:<16} {:>8} {:>8} {:>9} {:>12} {:>9}",
                "stage", "run", "skipped", "objects", "quarantined", "seconds"
            );
            for s in &report.stages {
                println!(
                    "{:<16} {:>8} {:>8} {:>9} {:>12} {:>9.2}",
                    s.stage,
                    s.shards_run,
                    s.shards_skipped,
                    s.objects_done,
                    s.quarantined,
                    s.seconds
                );
            }
            println!(
                "{} objects in the source, {} rejected by the scan; quarantine report: {}",
                report.objects_in_source,
                report.source_issues,
                out.join("_state/quarantine.jsonl").display()
            );
            if report.finalized {
                println!("dataset written: {}", out.join("dataset.json").display());
            } else {
                println!(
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
        Command::Plan {
            manifest,
            out,
            json,
        } => {
            let s = commands::plan(&manifest, out.as_deref())?;
            if json {
                println!("{}", serde_json::to_string_pretty(&s)?);
            } else {
                commands::print_status(&s, None);
                println!(
                    "a build would run the shards counted as stale or missing and skip those done"
                );
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Status { dir, json } => {
            let s = commands::status(&dir)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&s)?);
            } else {
                commands::print_status(&s, Some(&dir));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Finalize { dir } => {
            commands::finalize(&dir)?;
            println!("dataset written: {}", dir.join("dataset.json").display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Source {
            command:
                SourceCommand::Generate {
                    out,
                    per_category,
                    seed,
                    categories,
                },
        } => {
            let n = commands::generate_source(&out, per_category, seed, categories)?;
            println!("wrote {n} procedural objects under {}", out.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench {
            per_category,
            seed,
            repeats,
        } => {
            langshape::bench::run(per_category, seed, repeats)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}
