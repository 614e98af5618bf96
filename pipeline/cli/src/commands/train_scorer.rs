//! `langshape train-scorer`: train the PointNetGPD-style grasp scorer on a build's MuJoCo-labelled grasps: each

use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `langshape train-scorer`.
#[derive(clap::Args)]
pub struct Args {
    /// A manifest (its build folder is --data, default build/<build.name>) or a finished
    /// build folder (with dataset.json and grasp_labels; its recorded manifest is used).
    pub input: PathBuf,
    /// The build folder when INPUT is a manifest.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// The checkpoint folder (model.safetensors + checkpoint.json); default
    /// <build>-models/scorer-<split_mode>.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// part_wise or object_wise.
    #[arg(long)]
    pub split_mode: Option<String>,
    /// Epochs in all; a resumed run continues up to this.
    #[arg(long)]
    pub epochs: Option<u32>,
    #[arg(long)]
    pub batch_size: Option<usize>,
    /// Adam learning rate.
    #[arg(long)]
    pub lr: Option<f64>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// pointnet or pointnet++ (a fresh model only).
    #[arg(long)]
    pub encoder: Option<String>,
    /// Points per crop (a fresh model only).
    #[arg(long)]
    pub num_points: Option<usize>,
    /// At most this many training examples per epoch.
    #[arg(long)]
    pub max_examples: Option<usize>,
    /// dataset (the build's labelled grasps) or detected (the detector's candidates on
    /// the split's views, tried in MuJoCo on each view's table).
    #[arg(long)]
    pub examples: Option<String>,
    /// Also write the final metrics and training figures as JSON here.
    #[arg(long)]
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
        p.examples = v.parse().map_err(|e: String| anyhow::anyhow!(e))?;
    }
    if let Some(v) = split_mode {
        p.split_mode = v;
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
        p.encoder = v.parse()?;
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
