//! `langshape eval`: the paper's grounding metrics (Accuracy, Part / Object / Instance avg
//! IoU) of trained models on a build, laid out like the paper's Table I, II or III.

use std::path::PathBuf;
use std::process::ExitCode;

use super::values::{DeviceArg, ModeArg, SplitArg, TableArg};

/// The arguments of `langshape eval`.
#[derive(clap::Args)]
pub struct Args {
    /// A finished build folder.
    #[arg(value_name = "BUILD")]
    pub dir: PathBuf,
    /// A training folder from train-grounding (its best/ epoch is used); repeatable.
    #[arg(long, required = true, value_name = "DIR")]
    pub model: Vec<PathBuf>,
    /// The paper's table to lay the rows out as (1, 2 and 3 are accepted too).
    #[arg(long, value_enum, default_value_t = TableArg::One)]
    pub table: TableArg,
    /// The set to evaluate on (test; val or train to inspect).
    #[arg(long, value_enum, default_value_t = SplitArg::Test)]
    pub split: SplitArg,
    /// Evaluate on these language modes instead of the model's own (comma-separated).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub modes: Option<Vec<ModeArg>>,
    /// Print the paper's numbers beside ours.
    #[arg(long)]
    pub paper: bool,
    /// The frozen sentence encoder's folder (config.json, tokenizer.json,
    /// model.safetensors) the models were trained with; default: all-MiniLM-L6-v2 from
    /// .tools/venv.
    #[arg(long, value_name = "DIR")]
    pub encoder: Option<PathBuf>,
    /// Examples per forward pass.
    #[arg(long, default_value_t = 32)]
    pub batch_size: usize,
    /// At most this many test examples per row (a seeded subset; default: all).
    #[arg(long, value_name = "N")]
    pub max_examples: Option<usize>,
    /// Where the models run (cuda needs a binary built with `--features cuda`).
    #[arg(long, value_enum, default_value_t = DeviceArg::Cpu)]
    pub device: DeviceArg,
    /// Also write the rows as JSON to this file.
    #[arg(long, value_name = "FILE")]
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
    let table: langshape_downstream::grounding::eval::Table = table.into();
    let rows = langshape_downstream::grounding::eval::eval_table(
        &langshape_downstream::grounding::eval::EvalRequest {
            dir,
            models: model,
            table,
            split: split.as_str().to_string(),
            modes: modes.as_deref().map(ModeArg::names),
            encoder,
            batch_size,
            max_examples,
            device: device.as_str().to_string(),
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
