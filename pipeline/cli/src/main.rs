//! The `langshape` command line: parses the subcommand, sets up logging and runs it.

mod commands;

use std::process::ExitCode;

use clap::Parser;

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
    command: commands::Command,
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
    match cli.command.run() {
        Ok(code) => code,
        // A closed stdout (`langshape status DIR | head`) is the reader being done.
        Err(e) if stdout_closed(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Whether a command stopped because its stdout was closed ([`outln!`]'s broken pipe), as
/// the error itself or inside the dataset application's error.
///
/// [`outln!`]: langshape_dataset::outln
fn stdout_closed(e: &anyhow::Error) -> bool {
    use langshape_dataset::{DatasetError, StdoutClosed};
    e.chain().any(|c| {
        c.is::<StdoutClosed>()
            || matches!(
                c.downcast_ref::<DatasetError>(),
                Some(DatasetError::StdoutClosed(_))
            )
    })
}
