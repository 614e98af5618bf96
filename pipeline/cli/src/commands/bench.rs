//! `langshape bench`: per-stage timings on procedural objects, or end-to-end builds of a
//! manifest at several thread counts with throughput and peak memory.

use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `langshape bench`.
#[derive(clap::Args)]
pub struct Args {
    /// A build manifest to benchmark end to end (per-stage micro-benchmark when absent).
    pub manifest: Option<PathBuf>,
    /// With MANIFEST: thread counts to build with (comma-separated; scaling is relative
    /// to the first).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "1,2",
        value_name = "N,..."
    )]
    pub threads: Vec<usize>,
    /// With MANIFEST: skip the 2x-objects build that checks peak memory.
    #[arg(long)]
    pub no_memory_check: bool,
    /// With MANIFEST: also write the figures as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// With MANIFEST: keep the build folders here instead of a removed temp folder.
    #[arg(long, value_name = "DIR")]
    pub keep: Option<PathBuf>,
    /// Internal: run one benchmark configuration into this folder and print its figures.
    #[arg(long, hide = true)]
    pub child_out: Option<PathBuf>,
    /// Internal: the child's worker threads.
    #[arg(long, hide = true, default_value_t = 1)]
    pub child_threads: usize,
    /// Internal: the child's objects as a multiple of the manifest's.
    #[arg(long, hide = true, default_value_t = 1)]
    pub child_scale: u32,
    /// Without MANIFEST: procedural objects per category.
    #[arg(long, default_value_t = 2, value_name = "N")]
    pub per_category: u32,
    /// Without MANIFEST: seed of the procedural objects.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Without MANIFEST: repeat each measurement and keep the fastest run.
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub repeats: u32,
}

/// Runs `langshape bench`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Args {
        manifest,
        threads,
        no_memory_check,
        json,
        keep,
        child_out,
        child_threads,
        child_scale,
        per_category,
        seed,
        repeats,
    } = args;
    use langshape_dataset::throughput;
    match (manifest, child_out) {
        (None, _) => langshape_dataset::bench::run(per_category, seed, repeats)?,
        (Some(m), Some(out)) => {
            let fig = throughput::run_child(&m, &out, child_threads, child_scale)?;
            langshape_dataset::outln!(
                "{}{}",
                throughput::CHILD_LINE_PREFIX,
                serde_json::to_string(&fig)?
            );
        }
        (Some(m), None) => {
            let report = throughput::run(&throughput::BenchOptions {
                manifest: m,
                threads,
                memory_check: !no_memory_check,
                keep,
            })?;
            throughput::print(&report)?;
            if let Some(path) = json {
                throughput::write_json(&report, &path)?;
                langshape_dataset::outln!("figures written to {}", path.display());
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
