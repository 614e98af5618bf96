//! `langshape source`: work with sources (write the embedded procedural one to disk).

use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `langshape source`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub command: SourceCommand,
}

/// `langshape source` subcommands.
#[derive(clap::Subcommand)]
pub enum SourceCommand {
    /// Write the procedural source tree in the ShapeNetCore v2 / ShapeNet-part v0 layouts.
    Generate {
        /// The folder to write the tree into (created if missing).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Objects per category.
        #[arg(long, default_value_t = 1, value_name = "N")]
        per_category: u32,
        /// Seed of the objects' shapes and sizes.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Comma-separated categories (default: all 16).
        #[arg(
            long,
            value_delimiter = ',',
            value_parser = clap::builder::PossibleValuesParser::new(
                langshape_schema::CATEGORIES.iter().map(|c| c.name)
            )
        )]
        categories: Option<Vec<String>>,
    },
}

/// Runs `langshape source`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Args {
        command:
            SourceCommand::Generate {
                out,
                per_category,
                seed,
                categories,
            },
    } = args;
    let n = langshape_dataset::commands::generate_source(&out, per_category, seed, categories)?;
    langshape_dataset::outln!("wrote {n} procedural objects under {}", out.display());
    Ok(ExitCode::SUCCESS)
}
