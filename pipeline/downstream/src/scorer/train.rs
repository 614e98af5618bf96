//! `langshape train-scorer`: the epoch loop with validation-AUC model selection into `best/`,
//! exact resume, and the request resolved from a manifest or a build folder.

use crate::input::BEST_DIR;
use crate::input::SplitMode;
use crate::input::dataset_fingerprint;
use crate::input::dataset_gripper;
use crate::scorer::ScorerExample;
use crate::scorer::ScorerExamples;
use crate::scorer::evaluate;
use crate::scorer::fmt_opt;
use crate::scorer::load_scorer_examples;
use crate::scoring::recorded_detect;
use crate::scoring::scorer_model_dir;
use anyhow::Context;
use anyhow::Result;
use anyhow::bail;
use langshape_geometry::Rng;
use langshape_geometry::gripper::GripperConfig;
use langshape_grasp_score::CheckpointInfo;
use langshape_grasp_score::EncoderKind;
use langshape_grasp_score::ExampleSource;
use langshape_grasp_score::GraspCrop;
use langshape_grasp_score::ScoreMetrics;
use langshape_grasp_score::ScorerBatch;
use langshape_grasp_score::ScorerConfig;
use langshape_grasp_score::ScorerModel;
use langshape_grasp_score::Trainer;
use langshape_grasp_score::load_checkpoint;
use langshape_grasp_score::load_optimizer_state;
use langshape_grasp_score::save_checkpoint;
use serde::Serialize;
use std::path::Path;
use std::path::PathBuf;

/// Whether an epoch with validation AUC `auc` replaces the best so far (`best`): a higher AUC
/// does, a tie keeps the earlier epoch, and without an AUC on either side (no val split, or
/// one class only) the latest epoch is the best.
pub(crate) fn improves(auc: Option<f64>, best: Option<f64>) -> bool {
    match (auc, best) {
        (Some(a), Some(b)) => a > b,
        _ => true,
    }
}

/// Options of `langshape train-scorer`.
#[derive(Debug, Clone)]
pub struct TrainScorerOptions {
    /// The finished build folder.
    pub dir: PathBuf,
    /// The checkpoint folder: the last epoch here, the best validation epoch in `best/`.
    pub out: PathBuf,
    /// `[grasp_score]` with the flags applied (validated by `train`).
    pub params: langshape_grasp_score::ScorerParams,
    /// `[grasp_detect]`: how detected examples are sampled (`examples = "detected"`).
    pub detect: langshape_grasp_detect::DetectParams,
}

/// `train-scorer INPUT`: INPUT is a manifest (the build folder is `data`, default
/// `build/<build.name>`) or a build folder (its recorded manifest); its `[grasp_score]`.
pub fn resolve_input(
    input: &Path,
    data: Option<PathBuf>,
) -> Result<(
    langshape_grasp_score::ScorerParams,
    langshape_grasp_detect::DetectParams,
    PathBuf,
)> {
    let (manifest, dir) = crate::input::manifest_and_data(input, data)?;
    Ok((manifest.grasp_score, manifest.grasp_detect, dir))
}

/// The default checkpoint folder: `<build>-models/scorer-<split_mode>` beside the build.
pub fn default_out(dir: &Path, split_mode: &str) -> PathBuf {
    let base = dir
        .file_name()
        .map_or_else(|| "build".to_owned(), |n| n.to_string_lossy().into_owned());
    dir.with_file_name(format!("{base}-models"))
        .join(format!("scorer-{split_mode}"))
}

/// What `train-scorer` reports (and writes with `--json`).
#[derive(Debug, Clone, Serialize)]
pub struct TrainScorerReport {
    /// The build's fingerprint (the checkpoint refuses to resume on another build).
    pub dataset_fingerprint: String,
    /// `part_wise` or `object_wise`.
    pub split_mode: String,
    /// The point encoder of the scorer.
    pub encoder: EncoderKind,
    /// Epochs the checkpoint has trained, over every run.
    pub epochs_done: u32,
    /// Optimiser steps the checkpoint has taken, over every run.
    pub steps_done: u64,
    /// Training crops of the train split.
    pub train_examples: usize,
    /// Labelled train grasps left out because their crop was empty in every view.
    pub train_skipped_empty: usize,
    /// Validation crops of the val split.
    pub val_examples: usize,
    /// Mean training examples per second over the epochs this run trained (None if none).
    pub train_examples_per_s: Option<f64>,
    /// The epoch `best/` holds: the highest validation AUC (the latest without one).
    pub best_epoch: u32,
    /// The split the metrics are of: `val`, or `train` when the val split has no examples.
    pub evaluated_on: String,
    /// The metrics of the `best/` model.
    pub metrics: ScoreMetrics,
}

pub(crate) fn split_name(m: SplitMode) -> &'static str {
    match m {
        SplitMode::PartWise => "part_wise",
        SplitMode::ObjectWise => "object_wise",
    }
}

/// The train split's size, as a finished checkpoint records it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TrainCounts {
    examples: usize,
    skipped_empty: usize,
}

/// The counts in a checkpoint's `training` record (none before they were kept).
pub(crate) fn recorded_counts(training: &serde_json::Value) -> Option<TrainCounts> {
    let count = |key: &str| usize::try_from(training.get(key)?.as_u64()?).ok();
    Some(TrainCounts {
        examples: count("train_examples")?,
        skipped_empty: count("train_skipped_empty")?,
    })
}

/// `langshape train-scorer`: trains on the train split, reports validation metrics per epoch,
/// checkpoints into `out` after every epoch and resumes from it (same dataset only), and
/// keeps the epoch of the highest validation AUC in `out/best` (what loading `out` reads).
/// Where a training run starts: a fresh model, or the checkpoint in `--out`.
struct Start {
    model: ScorerModel,
    epoch: u32,
    step: u64,
    moments: Option<std::collections::HashMap<String, candle_core::Tensor>>,
    /// A finished run's recorded train-split size (nothing left to train).
    recorded: Option<TrainCounts>,
}

/// Resumes from `opts.out`'s checkpoint (refusing one of another dataset, gripper or
/// detector setting), or builds a fresh model from the parameters.
fn resume_or_new(
    opts: &TrainScorerOptions,
    fingerprint: &str,
    gripper: &GripperConfig,
) -> Result<Start> {
    let p = &opts.params;
    let meta_path = opts.out.join(langshape_grasp_score::checkpoint::META_FILE);
    if !meta_path.exists() {
        let mut config = ScorerConfig::new(p.encoder);
        config.num_points = p.num_points;
        config.seed = p.seed;
        return Ok(Start {
            model: ScorerModel::new(config, &candle_core::Device::Cpu)?,
            epoch: 0,
            step: 0,
            moments: None,
            recorded: None,
        });
    }
    let (model, meta) = load_checkpoint(&opts.out, &candle_core::Device::Cpu)
        .with_context(|| format!("reading the checkpoint in {}", opts.out.display()))?;
    if meta.dataset_fingerprint != fingerprint {
        bail!(
            "{}: checkpoint trained on {} but {} is {fingerprint}; use another --out",
            opts.out.display(),
            meta.dataset_fingerprint,
            opts.dir.display()
        );
    }
    if &meta.gripper != gripper {
        bail!(
            "{}: checkpoint's gripper differs from {}'s manifest; use another --out",
            opts.out.display(),
            opts.dir.display()
        );
    }
    if model.config.encoder != p.encoder || model.config.num_points != p.num_points {
        eprintln!(
            "note: resuming keeps the checkpoint's network ({:?}, {} points)",
            model.config.encoder, model.config.num_points
        );
    }
    // Read only once the folder is known to be this dataset's and gripper's.
    let moments = load_optimizer_state(&opts.out, &meta, &candle_core::Device::Cpu)
        .with_context(|| format!("reading the optimiser state in {}", opts.out.display()))?;
    if moments.is_none() && meta.epoch < p.epochs {
        eprintln!(
            "note: {} holds no optimiser state (saved without it): Adam's moments restart",
            opts.out.display()
        );
    }
    // Parsed, so a setting added since (at its default) is no difference.
    if p.examples == ExampleSource::Detected
        && let Some(then) = meta.training.get("detect").filter(|v| !v.is_null())
        && recorded_detect(&meta).as_ref() != Some(&opts.detect)
    {
        bail!(
            "{}: the checkpoint's examples were detected with other [grasp_detect] settings ({then}); use another --out",
            opts.out.display()
        );
    }
    eprintln!(
        "resuming from {} (epoch {}, step {})",
        opts.out.display(),
        meta.epoch,
        meta.step
    );
    let recorded = if meta.epoch >= p.epochs {
        recorded_counts(&meta.training)
    } else {
        None
    };
    Ok(Start {
        model,
        epoch: meta.epoch,
        step: meta.step,
        moments,
        recorded,
    })
}

/// The train split's examples and counts. A finished run trains nothing: its train split's
/// size comes from the checkpoint instead of detecting and trying the split again (minutes
/// of MuJoCo), unless the report has to be of the train split (no validation examples).
fn train_split(
    opts: &TrainScorerOptions,
    split_mode: SplitMode,
    recorded: Option<TrainCounts>,
    val_data: &ScorerExamples,
    load: impl Fn(&str) -> Result<ScorerExamples>,
) -> Result<(ScorerExamples, TrainCounts)> {
    if let Some(c) = recorded
        && !val_data.examples.is_empty()
    {
        eprintln!(
            "train: {} examples, {} empty crops skipped (recorded in the finished checkpoint, not loaded again); val: {} examples",
            c.examples,
            c.skipped_empty,
            val_data.examples.len()
        );
        return Ok((ScorerExamples::default(), c));
    }
    let train_data = load("train")?;
    if train_data.examples.is_empty() {
        bail!(
            "{}: no labelled grasps with a non-empty crop in the {} train split ({} unlabelled, {} empty)",
            opts.dir.display(),
            split_name(split_mode),
            train_data.unlabelled,
            train_data.skipped_empty
        );
    }
    let positives = train_data.examples.iter().filter(|e| e.success).count();
    let mut inside: Vec<usize> = train_data
        .examples
        .iter()
        .map(|e| e.crop.points_inside)
        .collect();
    inside.sort_unstable();
    eprintln!(
        "train: {} examples ({} successes) over {} parts, {} empty crops skipped, median {} points between the fingers; val: {} examples",
        train_data.examples.len(),
        positives,
        train_data.groups,
        train_data.skipped_empty,
        inside[inside.len() / 2],
        val_data.examples.len()
    );
    let c = TrainCounts {
        examples: train_data.examples.len(),
        skipped_empty: train_data.skipped_empty,
    };
    Ok((train_data, c))
}

/// One epoch's optimiser steps over `order` in batches; returns the mean loss and the wall
/// seconds it took, and advances `step`.
fn run_epoch(
    trainer: &mut Trainer,
    order: &[&ScorerExample],
    batch_size: usize,
    epoch: u32,
    step: &mut u64,
) -> Result<(f64, f64)> {
    let bar = indicatif::ProgressBar::new(order.len() as u64);
    let (mut loss_sum, mut batches) = (0.0f64, 0u32);
    let started = std::time::Instant::now();
    for chunk in order.chunks(batch_size.max(1)) {
        let crops: Vec<&GraspCrop> = chunk.iter().map(|e| &e.crop).collect();
        let labels: Vec<bool> = chunk.iter().map(|e| e.success).collect();
        let batch = ScorerBatch::new(
            &trainer.model.config,
            &crops,
            Some(&labels),
            trainer.model.device(),
        )?;
        let loss = trainer.step(&batch)?;
        loss_sum += f64::from(loss);
        batches += 1;
        *step += 1;
        bar.inc(chunk.len() as u64);
        bar.set_message(format!("epoch {} loss {loss:.4}", epoch + 1));
    }
    bar.finish_and_clear();
    Ok((
        loss_sum / f64::from(batches.max(1)),
        started.elapsed().as_secs_f64(),
    ))
}

/// `langshape train-scorer`: trains from the checkpoint in `out` (or fresh) to
/// `params.epochs`, keeping the best validation AUC in `out/best`, and reports the model
/// `out` loads.
pub fn train(opts: &TrainScorerOptions) -> Result<TrainScorerReport> {
    let p = &opts.params;
    p.validate()
        .map_err(|e| anyhow::anyhow!("train-scorer: grasp_score.{e}"))?;
    let split_mode: SplitMode = p.split_mode.parse()?;
    let fingerprint = dataset_fingerprint(&opts.dir)?;
    let gripper = dataset_gripper(&opts.dir)?;
    // Detected examples depend on the detector's settings: the checkpoint records them, so
    // a resume never mixes two example distributions.
    let detect_json = (p.examples == ExampleSource::Detected)
        .then(|| serde_json::to_value(&opts.detect))
        .transpose()?;
    let Start {
        model,
        epoch: start_epoch,
        mut step,
        moments,
        recorded,
    } = resume_or_new(opts, &fingerprint, &gripper)?;
    let (num_points, data_seed) = (model.config.num_points, model.config.seed);
    let load = |split: &str| match p.examples {
        ExampleSource::Dataset => load_scorer_examples(
            &opts.dir, split_mode, split, &gripper, num_points, data_seed,
        ),
        ExampleSource::Detected => {
            eprintln!(
                "detecting and trying the {split} split's candidates in MuJoCo (examples = detected)"
            );
            crate::detected::detected_scorer_examples(
                &opts.dir,
                split_mode,
                split,
                &opts.detect,
                &gripper,
                num_points,
                data_seed,
            )
        }
    };
    let val_data = load("val")?;
    let (train_data, counts) = train_split(opts, split_mode, recorded, &val_data, load)?;
    // The best AUC so far when resuming: what `best/` recorded.
    let best_dir = opts.out.join(BEST_DIR);
    let mut best_auc = if start_epoch > 0 {
        langshape_grasp_score::checkpoint::read_meta(&best_dir)
            .ok()
            .and_then(|meta| meta.training["val"]["auc"].as_f64())
    } else {
        None
    };
    let mut trainer = Trainer::new(model, p.learning_rate)?;
    if let Some(state) = &moments {
        trainer
            .restore_optimizer(state, step)
            .with_context(|| format!("restoring the optimiser state in {}", opts.out.display()))?;
    }
    let (mut trained, mut seconds) = (0usize, 0.0f64);
    let training_json = |epoch_metrics: Option<&ScoreMetrics>| {
        serde_json::json!({
            "split_mode": split_name(split_mode),
            "batch_size": p.batch_size,
            "learning_rate": p.learning_rate,
            "epochs": p.epochs,
            "max_examples": p.max_examples_per_epoch,
            "examples": p.examples,
            "detect": detect_json,
            "train_examples": counts.examples,
            "train_skipped_empty": counts.skipped_empty,
            "val": epoch_metrics,
        })
    };
    for epoch in start_epoch..p.epochs {
        let mut order: Vec<&ScorerExample> = train_data.examples.iter().collect();
        Rng::from_u64(data_seed ^ u64::from(epoch).wrapping_mul(0x9E37_79B9_7F4A_7C15))
            .shuffle(&mut order);
        if let Some(m) = p.max_examples_per_epoch {
            order.truncate(m);
        }
        let (mean_loss, elapsed) = run_epoch(&mut trainer, &order, p.batch_size, epoch, &mut step)?;
        trained += order.len();
        seconds += elapsed;
        let val = if val_data.examples.is_empty() {
            None
        } else {
            Some(evaluate(&trainer.model, &val_data)?)
        };
        let auc = val.as_ref().and_then(|v| v.auc);
        let improved = improves(auc, best_auc);
        eprintln!(
            "epoch {}/{}: mean loss {:.4}, {:.0} examples/s{}{}",
            epoch + 1,
            p.epochs,
            mean_loss,
            order.len() as f64 / elapsed.max(1e-9),
            val.as_ref().map_or(String::new(), |v| format!(
                ", val accuracy {:.3}, AUC {}, top-1 success {}",
                v.accuracy,
                fmt_opt(v.auc),
                fmt_opt(v.top1_success_rate)
            )),
            if improved && auc.is_some() {
                " (best so far)"
            } else {
                ""
            }
        );
        let info = || CheckpointInfo {
            dataset_fingerprint: &fingerprint,
            epoch: epoch + 1,
            step,
            training: training_json(val.as_ref()),
        };
        if improved {
            best_auc = auc;
            // `best/` is for loading, not resuming: no optimiser state.
            save_checkpoint(&trainer.model, None, &gripper, &best_dir, info())?;
        }
        save_checkpoint(
            &trainer.model,
            Some(trainer.optimizer()),
            &gripper,
            &opts.out,
            info(),
        )?;
    }
    // The report is of the model `out` loads: `best/`.
    let selected = scorer_model_dir(&opts.out);
    let (best, best_meta) = load_checkpoint(&selected, &candle_core::Device::Cpu)
        .with_context(|| format!("reading the checkpoint in {}", selected.display()))?;
    let (evaluated_on, metrics) = if val_data.examples.is_empty() {
        ("train", evaluate(&best, &train_data)?)
    } else {
        ("val", evaluate(&best, &val_data)?)
    };
    Ok(TrainScorerReport {
        dataset_fingerprint: fingerprint,
        split_mode: split_name(split_mode).to_owned(),
        encoder: trainer.model.config.encoder,
        epochs_done: p.epochs.max(start_epoch),
        steps_done: step,
        train_examples: counts.examples,
        train_skipped_empty: counts.skipped_empty,
        val_examples: val_data.examples.len(),
        train_examples_per_s: (seconds > 0.0).then(|| trained as f64 / seconds),
        best_epoch: best_meta.epoch,
        evaluated_on: evaluated_on.to_owned(),
        metrics,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_best_epoch_is_the_highest_validation_auc_and_ties_keep_the_earlier() {
        assert!(improves(Some(0.6), Some(0.5)));
        assert!(!improves(Some(0.5), Some(0.5)));
        assert!(!improves(Some(0.4), Some(0.5)));
        // the first validated epoch, or no AUC to compare: the latest is the best
        assert!(improves(Some(0.4), None));
        assert!(improves(None, Some(0.5)));
        assert!(improves(None, None));
    }

    #[test]
    fn a_training_folder_loads_from_best_when_it_has_one() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(scorer_model_dir(dir.path()), dir.path());
        let best = dir.path().join(BEST_DIR);
        std::fs::create_dir_all(&best).unwrap();
        // an empty best/ (a save killed before its JSON) is not a checkpoint
        assert_eq!(scorer_model_dir(dir.path()), dir.path());
        std::fs::write(
            best.join(langshape_grasp_score::checkpoint::META_FILE),
            "{}",
        )
        .unwrap();
        assert_eq!(scorer_model_dir(dir.path()), best);
    }
}
