//! `langshape plan`: print the stage DAG, the shard count, and what a build would run or skip.

use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `langshape plan`.
#[derive(clap::Args)]
pub struct Args {
    /// The build manifest (TOML), e.g. manifests/tiny.toml.
    pub manifest: PathBuf,
    /// Compare against this existing build folder (without it every shard counts as
    /// missing).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the plan as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `langshape plan`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Args {
        manifest,
        out,
        json,
    } = args;
    let s = langshape_dataset::commands::plan(&manifest, out.as_deref())?;
    if json {
        langshape_dataset::outln!("{}", serde_json::to_string_pretty(&s)?);
    } else {
        langshape_dataset::commands::print_status(&s, None)?;
        langshape_dataset::outln!(
            "a build would run the shards counted as stale or missing and skip those done"
        );
    }
    Ok(ExitCode::SUCCESS)
}
