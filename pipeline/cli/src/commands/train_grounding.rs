//! `langshape train-grounding`: train the 3D part language grounding model (PointNet++ + frozen all-MiniLM-L6-v2 +

use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `langshape train-grounding`.
#[derive(clap::Args)]
pub struct Args {
    pub input: PathBuf,
    /// With a manifest: the build folder (default build/<build.name>).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// The checkpoint folder (default: <build>-models/<method>-<split mode>[-<subset>-<train>]).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// langpartgpd, scratch or zero.
    #[arg(long)]
    pub method: Option<String>,
    /// part_wise or object_wise.
    #[arg(long)]
    pub split_mode: Option<String>,
    /// Language modes to train on (comma-separated; the paper's Table I: full_data).
    #[arg(long, value_delimiter = ',')]
    pub modes: Option<Vec<String>>,
    /// A compositional subset instead of the split: table or mug (the paper's Table III).
    #[arg(long)]
    pub compositional: Option<String>,
    /// With --compositional: related or non_related training data.
    #[arg(long)]
    pub compositional_train: Option<String>,
    /// partial (one camera view), merged (a placement's views) or full (10,000 points).
    #[arg(long)]
    pub input_kind: Option<String>,
    /// Epochs in all (the paper: 160); a resumed run continues up to this.
    #[arg(long)]
    pub epochs: Option<u32>,
    /// The paper: 128.
    #[arg(long)]
    pub batch_size: Option<usize>,
    /// Adam learning rate (the paper: 1e-3).
    #[arg(long)]
    pub lr: Option<f64>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// At most this many training examples per epoch (a seeded subset).
    #[arg(long)]
    pub max_examples: Option<usize>,
    /// Validation examples scored after each epoch for model selection.
    #[arg(long)]
    pub val_max_examples: Option<usize>,
    /// A BERT-family checkpoint folder (config.json, tokenizer.json, model.safetensors);
    /// default: all-MiniLM-L6-v2 from .tools/venv.
    #[arg(long)]
    pub encoder: Option<PathBuf>,
    /// cpu, or cuda (a build with `--features cuda`).
    #[arg(long, default_value = "cpu")]
    pub device: String,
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
            method,
            split_mode,
            modes,
            compositional,
            compositional_train,
            input: input_kind,
            epochs,
            batch_size,
            learning_rate: lr,
            seed,
            max_examples,
            val_max_examples,
            encoder,
        },
        device,
    )?;
    let summary = langshape_downstream::grounding::train(&req)?;
    match &summary.report {
        Some(r) => {
            langshape_dataset::outln!(
                "best epoch {} on validation:",
                summary.record.best_epoch.unwrap_or(0)
            );
            print_metrics(r);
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

fn print_metrics(r: &langshape_grounding::MetricsReport) {
    langshape_dataset::outln!(
        "samples {}: Accuracy {:.1}  Part avg IoU {:.1}  Object avg IoU {:.1}  Instance avg IoU {:.1}",
        r.samples,
        100.0 * r.accuracy,
        100.0 * r.part_avg_iou,
        100.0 * r.object_avg_iou,
        100.0 * r.instance_avg_iou
    );
}
