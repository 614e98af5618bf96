//! `langshape eval-scorer`: the grasp scorer's metrics (accuracy, precision, recall, AUC,
//! top-1 success per part) on one split of a build.

use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;

use super::values::{ExamplesArg, SplitArg, SplitModeArg};

/// The arguments of `langshape eval-scorer`.
#[derive(clap::Args)]
pub struct Args {
    /// A finished build folder (with dataset.json and grasp_labels).
    #[arg(value_name = "BUILD")]
    pub dir: PathBuf,
    /// A checkpoint folder from train-scorer (its best/ when it has one).
    #[arg(long, value_name = "DIR")]
    pub model: PathBuf,
    /// Which split the examples come from.
    #[arg(long, value_enum, default_value_t = SplitModeArg::PartWise)]
    pub split_mode: SplitModeArg,
    /// The set of the split to evaluate on.
    #[arg(long, value_enum, default_value_t = SplitArg::Test)]
    pub split: SplitArg,
    /// Which grasps are scored.
    #[arg(long, value_enum, default_value_t = ExamplesArg::Dataset)]
    pub examples: ExamplesArg,
    /// With --examples detected: sample with this manifest's [grasp_detect] (the one
    /// the scorer was trained under, e.g. manifests/grounding-occluded.toml) instead of
    /// the build's.
    #[arg(long, value_name = "MANIFEST")]
    pub detect: Option<PathBuf>,
    /// Also write the metrics as JSON to this file.
    #[arg(long, value_name = "FILE")]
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
    let examples: langshape_grasp_score::ExampleSource = examples.into();
    let split = split.as_str();
    if detect.is_some() && examples != langshape_grasp_score::ExampleSource::Detected {
        anyhow::bail!("--detect sets how detected examples are sampled; add --examples detected");
    }
    let m = langshape_downstream::scorer::eval(
        &dir,
        &model,
        split_mode.library(),
        split,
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
