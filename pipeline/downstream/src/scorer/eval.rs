//! `langshape eval-scorer`: a trained scorer's metrics on one split.

use crate::input::SplitMode;
use crate::input::dataset_fingerprint;
use crate::scorer::evaluate;
use crate::scorer::load_scorer_examples;
use crate::scorer::split_name;
use crate::scoring::load_scorer_checkpoint;
use crate::scoring::recorded_detect;
use anyhow::Result;
use anyhow::bail;
use langshape_grasp_score::ExampleSource;
use langshape_grasp_score::ScoreMetrics;
use std::path::Path;

/// `langshape eval-scorer`: the metrics of a checkpoint on one split of a build.
/// `detect_manifest`: the manifest whose `[grasp_detect]` samples detected examples
/// (default: the build's).
pub fn eval(
    dir: &Path,
    model_dir: &Path,
    split_mode: SplitMode,
    split: &str,
    examples: ExampleSource,
    detect_manifest: Option<&Path>,
) -> Result<ScoreMetrics> {
    let scorer = load_scorer_checkpoint(model_dir)?;
    let fingerprint = dataset_fingerprint(dir)?;
    if let Some(meta) = scorer.meta()
        && meta.dataset_fingerprint != fingerprint
    {
        eprintln!(
            "note: the scorer was trained on another dataset ({})",
            meta.dataset_fingerprint
        );
    }
    let data = match examples {
        ExampleSource::Dataset => load_scorer_examples(
            dir,
            split_mode,
            split,
            scorer.gripper(),
            scorer.config().num_points,
            scorer.config().seed,
        )?,
        ExampleSource::Detected => {
            // Only detected examples read [grasp_detect]: the dataset's need no manifest.
            let (detect, source) = crate::scoring::detect_in_use(detect_manifest, Some(dir))?;
            let name = format!("the scorer in {}", model_dir.display());
            let trained = scorer.meta().and_then(recorded_detect);
            if let Some(note) =
                crate::scoring::detect_mismatch_note(&name, trained.as_ref(), &detect, source)
            {
                eprintln!("{note}");
            }
            crate::detected::detected_scorer_examples(
                dir,
                split_mode,
                split,
                &detect,
                scorer.gripper(),
                scorer.config().num_points,
                scorer.config().seed,
            )?
        }
    };
    if data.examples.is_empty() {
        bail!(
            "{}: no labelled grasps with a non-empty crop in the {} {split} split",
            dir.display(),
            split_name(split_mode)
        );
    }
    evaluate(scorer.model(), &data)
}

pub(crate) fn fmt_opt(v: Option<f64>) -> String {
    v.map_or_else(|| "n/a".to_owned(), |x| format!("{x:.3}"))
}

/// One line of the metrics, as the CLI prints them.
pub fn format_metrics(m: &ScoreMetrics) -> String {
    format!(
        "examples {} ({} successes): accuracy {:.3}  precision {}  recall {}  AUC {}  top-1 success per part {} (random pick {}) over {} parts",
        m.examples,
        m.positives,
        m.accuracy,
        fmt_opt(m.precision),
        fmt_opt(m.recall),
        fmt_opt(m.auc),
        fmt_opt(m.top1_success_rate),
        fmt_opt(m.random_success_rate),
        m.groups
    )
}
