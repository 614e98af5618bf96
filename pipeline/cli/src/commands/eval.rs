//! `langshape eval`: the paper's grounding metrics (Accuracy, Part / Object / Instance avg IoU) of trained

use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `langshape eval`.
#[derive(clap::Args)]
pub struct Args {
    /// A finished build folder.
    pub dir: PathBuf,
    /// A training folder from train-grounding (its best/ epoch is used); repeatable.
    #[arg(long, required = true)]
    pub model: Vec<PathBuf>,
    /// I, II or III.
    #[arg(long, default_value = "I")]
    pub table: String,
    /// The split to evaluate on (test; val or train to inspect).
    #[arg(long, default_value = "test")]
    pub split: String,
    /// Evaluate on these language modes instead of the model's own (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub modes: Option<Vec<String>>,
    /// Print the paper's numbers beside ours.
    #[arg(long)]
    pub paper: bool,
    #[arg(long)]
    pub encoder: Option<PathBuf>,
    #[arg(long, default_value_t = 32)]
    pub batch_size: usize,
    /// At most this many test examples per row (a seeded subset).
    #[arg(long)]
    pub max_examples: Option<usize>,
    #[arg(long, default_value = "cpu")]
    pub device: String,
    /// Also write the rows as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Runs `langshape eval`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Args {
        dir,
        model,
        table,
        split,
        modes,
        paper,
        encoder,
        batch_size,
        max_examples,
        device,
        json,
    } = args;
    let table: langshape_downstream::grounding::eval::Table = table.parse()?;
    let rows = langshape_downstream::grounding::eval::eval_table(
        &langshape_downstream::grounding::eval::EvalRequest {
            dir,
            models: model,
            table,
            split,
            modes,
            encoder,
            batch_size,
            max_examples,
            device,
        },
    )?;
    langshape_dataset::outln!(
        "{}",
        langshape_downstream::grounding::eval::render(table, &rows, paper)
    );
    if let Some(path) = json {
        langshape_downstream::grounding::eval::write_json(&path, table, &rows)?;
        langshape_dataset::outln!("rows written to {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}
