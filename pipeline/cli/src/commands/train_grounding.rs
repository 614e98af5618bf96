//! `langshape train-grounding`: train a 3D part language grounding model (LangPartGPD or a
//! baseline) on a finished build, checkpointing every epoch and resuming from it.

use std::path::PathBuf;
use std::process::ExitCode;

use super::values::{
    CompositionalArg, CompositionalTrainArg, DeviceArg, InputKindArg, MethodArg, ModeArg,
    SplitModeArg,
};

/// The arguments of `langshape train-grounding`.
#[derive(clap::Args)]
pub struct Args {
    /// A manifest with a `[grounding]` section, or a finished build folder (its recorded
    /// manifest's `[grounding]` is used).
    pub input: PathBuf,
    /// With a manifest: the build folder (default build/<build.name>).
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// The checkpoint folder (default: <build>-models/<method>-<split mode>[-<subset>-<train>]).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// The grounding method (default: the section's method, langpartgpd).
    #[arg(long, value_enum)]
    pub method: Option<MethodArg>,
    /// Which split the examples come from (default: the section's, part_wise).
    #[arg(long, value_enum)]
    pub split_mode: Option<SplitModeArg>,
    /// Language modes to train on (comma-separated; the paper's Table I: full_data).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub modes: Option<Vec<ModeArg>>,
    /// A compositional subset to train on instead of the split (the paper's Table III).
    #[arg(long, value_enum)]
    pub compositional: Option<CompositionalArg>,
    /// With --compositional: which training data (default: related).
    #[arg(long, value_enum)]
    pub compositional_train: Option<CompositionalTrainArg>,
    /// Which cloud an example shows the model (default: the section's, partial).
    #[arg(long, value_enum)]
    pub input_kind: Option<InputKindArg>,
    /// Epochs in all (the paper: 160); a resumed run continues up to this.
    #[arg(long)]
    pub epochs: Option<u32>,
    /// Examples per optimiser step (the paper: 128).
    #[arg(long)]
    pub batch_size: Option<usize>,
    /// Adam learning rate (the paper: 1e-3).
    #[arg(long)]
    pub lr: Option<f64>,
    /// Seed of the weights, the example order and the subsets (default: the build's seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// At most this many training examples per epoch (a seeded subset).
    #[arg(long, value_name = "N")]
    pub max_examples: Option<usize>,
    /// Validation examples scored after each epoch for model selection.
    #[arg(long, value_name = "N")]
    pub val_max_examples: Option<usize>,
    /// A BERT-family checkpoint folder (config.json, tokenizer.json, model.safetensors);
    /// default: all-MiniLM-L6-v2 from .tools/venv.
    #[arg(long, value_name = "DIR")]
    pub encoder: Option<PathBuf>,
    /// Where the model trains (cuda needs a binary built with `--features cuda`).
    #[arg(long, value_enum, default_value_t = DeviceArg::Cpu)]
    pub device: DeviceArg,
}

/// Runs `langshape train-grounding`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Args {
        input,
        data,
        out,
        method,
        split_mode,
        modes,
        compositional,
        compositional_train,
        input_kind,
        epochs,
        batch_size,
        lr,
        seed,
        max_examples,
        val_max_examples,
        encoder,
        device,
    } = args;
    use langshape_downstream::grounding::{TrainOverrides, resolve_training};
    let req = resolve_training(
        &input,
        data,
        out,
        TrainOverrides {
            method: method.map(|m| langshape_grounding::Method::from(m).as_str().to_string()),
            split_mode: split_mode.map(|m| m.as_str().to_string()),
            modes: modes.as_deref().map(ModeArg::names),
            compositional: compositional.map(|c| c.as_str().to_string()),
            compositional_train: compositional_train.map(|t| t.as_str().to_string()),
            input: input_kind.map(|k| langshape_grounding::InputKind::from(k).as_str().to_string()),
            epochs,
            batch_size,
            learning_rate: lr,
            seed,
            max_examples,
            val_max_examples,
            encoder,
        },
        device.as_str().to_string(),
    )?;
    let summary = langshape_downstream::grounding::train(&req)?;
    match &summary.report {
        Some(r) => {
            langshape_dataset::outln!(
                "best epoch {} on validation:",
                summary.record.best_epoch.unwrap_or(0)
            );
            print_metrics(r)?;
        }
        None => match (
            summary.record.best_epoch,
            summary.record.best_val_part_avg_iou,
        ) {
            (Some(e), Some(iou)) => langshape_dataset::outln!(
                "best epoch {e} (an earlier run): validation Part avg IoU {:.1}",
                100.0 * iou
            ),
            _ => langshape_dataset::outln!("no validation split: the last epoch is the model"),
        },
    }
    langshape_dataset::outln!("checkpoint: {}", summary.best_dir.display());
    Ok(ExitCode::SUCCESS)
}

fn print_metrics(
    r: &langshape_grounding::MetricsReport,
) -> Result<(), langshape_dataset::StdoutClosed> {
    langshape_dataset::outln!(
        "samples {}: Accuracy {:.1}  Part avg IoU {:.1}  Object avg IoU {:.1}  Instance avg IoU {:.1}",
        r.samples,
        100.0 * r.accuracy,
        100.0 * r.part_avg_iou,
        100.0 * r.object_avg_iou,
        100.0 * r.instance_avg_iou
    );
    Ok(())
}
