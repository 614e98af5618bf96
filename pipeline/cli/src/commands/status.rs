//! `langshape status`: per stage: shards done / stale / missing, objects done and quarantined.

use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `langshape status`.
#[derive(clap::Args)]
pub struct Args {
    /// The build folder.
    pub dir: PathBuf,
    /// Print the status as JSON.
    #[arg(long)]
    pub json: bool,
    /// Do not hash the committed files to tell whether `dataset.json` still describes them
    /// (hashing runs at disk speed: seconds for the tiny build, minutes at paper scale).
    #[arg(long)]
    pub no_verify: bool,
}

/// Runs `langshape status`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Args {
        dir,
        json,
        no_verify,
    } = args;
    let s = langshape_dataset::commands::status(&dir, !no_verify)?;
    if json {
        langshape_dataset::outln!("{}", serde_json::to_string_pretty(&s)?);
    } else {
        langshape_dataset::commands::print_status(&s, Some(&dir))?;
    }
    Ok(ExitCode::SUCCESS)
}
