//! `langshape eval-scorer`: the grasp scorer's metrics (accuracy, precision, recall, AUC, top-1 success per part)

use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `langshape eval-scorer`.
#[derive(clap::Args)]
pub struct Args {
    pub dir: PathBuf,
    /// A checkpoint folder from train-scorer (its best/ when it has one).
    #[arg(long)]
    pub model: PathBuf,
    #[arg(long, default_value = "part_wise")]
    pub split_mode: String,
    #[arg(long, default_value = "test")]
    pub split: String,
    /// dataset (the build's labelled grasps) or detected (the detector's candidates on
    /// the split's views, tried in MuJoCo on each view's table).
    #[arg(long, default_value = "dataset")]
    pub examples: String,
    /// With --examples detected: sample with this manifest's [grasp_detect] (the one
    /// the scorer was trained under, e.g. manifests/grounding-occluded.toml) instead of
    /// the build's.
    #[arg(long, value_name = "MANIFEST")]
    pub detect: Option<PathBuf>,
    /// Also write the metrics as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Runs `langshape eval-scorer`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Args {
        dir,
        model,
        split_mode,
        split,
        examples,
        detect,
        json,
    } = args;
    let examples: langshape_grasp_score::ExampleSource =
        examples.parse().map_err(|e: String| anyhow::anyhow!(e))?;
    if detect.is_some() && examples != langshape_grasp_score::ExampleSource::Detected {
        anyhow::bail!("--detect sets how detected examples are sampled; add --examples detected");
    }
    let m = langshape_downstream::scorer::eval(
        &dir,
        &model,
        split_mode.parse()?,
        &split,
        examples,
        detect.as_deref(),
    )?;
    langshape_dataset::outln!(
        "{split} split: {}",
        langshape_downstream::scorer::format_metrics(&m)
    );
    if let Some(path) = json {
        std::fs::write(&path, serde_json::to_string_pretty(&m)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}
