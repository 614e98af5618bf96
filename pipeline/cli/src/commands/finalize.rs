//! `langshape finalize`: check that every stage is complete and write dataset.json (after
//! multi-rank builds).

use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `langshape finalize`.
#[derive(clap::Args)]
pub struct Args {
    /// The build folder every rank wrote into (their shared --out).
    pub dir: PathBuf,
}

/// Runs `langshape finalize`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Args { dir } = args;
    langshape_dataset::commands::finalize(&dir)?;
    langshape_dataset::outln!("dataset written: {}", dir.join("dataset.json").display());
    Ok(ExitCode::SUCCESS)
}
