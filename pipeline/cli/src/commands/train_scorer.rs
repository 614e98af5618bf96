//! `langshape train-scorer`: train the PointNetGPD-style grasp scorer on a build's
//! MuJoCo-labelled grasps, checkpointing every epoch and keeping the best validation epoch.

use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;

use super::values::{ExamplesArg, ScorerEncoderArg, SplitModeArg};

/// The arguments of `langshape train-scorer`.
#[derive(clap::Args)]
pub struct Args {
    /// A manifest (its build folder is --data, default build/<build.name>) or a finished
    /// build folder (with dataset.json and grasp_labels; its recorded manifest is used).
    pub input: PathBuf,
    /// The build folder when INPUT is a manifest.
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// The checkpoint folder (model.safetensors + checkpoint.json); default
    /// <build>-models/scorer-<split_mode>.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Whose train split supplies the examples (default: [grasp_score] split_mode,
    /// part_wise).
    #[arg(long, value_enum)]
    pub split_mode: Option<SplitModeArg>,
    /// Epochs in all (default 60); a resumed run continues up to this.
    #[arg(long)]
    pub epochs: Option<u32>,
    /// Crops per optimiser step (default 64).
    #[arg(long)]
    pub batch_size: Option<usize>,
    /// Adam learning rate (default 5e-3).
    #[arg(long)]
    pub lr: Option<f64>,
    /// Seed of a fresh model's weights and of the crops and batch order (default 2026).
    #[arg(long)]
    pub seed: Option<u64>,
    /// The point encoder of a fresh model (a resumed one keeps its checkpoint's;
    /// default: pointnet).
    #[arg(long, value_enum)]
    pub encoder: Option<ScorerEncoderArg>,
    /// Points per crop (a fresh model only; default 256).
    #[arg(long, value_name = "N")]
    pub num_points: Option<usize>,
    /// At most this many training examples per epoch (default: all).
    #[arg(long, value_name = "N")]
    pub max_examples: Option<usize>,
    /// Which grasps the scorer learns from (default: [grasp_score] examples, dataset).
    #[arg(long, value_enum)]
    pub examples: Option<ExamplesArg>,
    /// Also write the final metrics and training figures as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}

/// Runs `langshape train-scorer`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Args {
        input,
        data,
        out,
        split_mode,
        epochs,
        batch_size,
        lr,
        seed,
        encoder,
        num_points,
        max_examples,
        examples,
        json,
    } = args;
    let (mut p, detect, dir) = langshape_downstream::scorer::resolve_input(&input, data)?;
    if let Some(v) = examples {
        p.examples = v.into();
    }
    if let Some(v) = split_mode {
        p.split_mode = v.as_str().to_string();
    }
    if let Some(v) = epochs {
        p.epochs = v;
    }
    if let Some(v) = batch_size {
        p.batch_size = v;
    }
    if let Some(v) = lr {
        p.learning_rate = v;
    }
    if let Some(v) = seed {
        p.seed = v;
    }
    if let Some(v) = encoder {
        p.encoder = v.into();
    }
    if let Some(v) = num_points {
        p.num_points = v;
    }
    if max_examples.is_some() {
        p.max_examples_per_epoch = max_examples;
    }
    let out = out.unwrap_or_else(|| langshape_downstream::scorer::default_out(&dir, &p.split_mode));
    let r =
        langshape_downstream::scorer::train(&langshape_downstream::scorer::TrainScorerOptions {
            dir,
            out: out.clone(),
            params: p,
            detect,
        })?;
    langshape_dataset::outln!(
        "{} split: {}",
        r.evaluated_on,
        langshape_downstream::scorer::format_metrics(&r.metrics)
    );
    if let Some(eps) = r.train_examples_per_s {
        langshape_dataset::outln!("training: {eps:.0} examples/s");
    }
    langshape_dataset::outln!(
        "checkpoint: {} (the best validation epoch, {}, in {}: what --scorer {} loads)",
        out.display(),
        r.best_epoch,
        out.join(langshape_downstream::input::BEST_DIR).display(),
        out.display()
    );
    if let Some(path) = json {
        std::fs::write(&path, serde_json::to_string_pretty(&r)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}
