//! The pipeline side of the grasp scorer (issue 11): reads a build's `splits`, `grasps`,
//! `grasp_labels` and `clouds` into labelled gripper-frame crops, trains
//! `langshape-grasp-score`'s network with checkpoints and resume, and evaluates it.
//!
//! An example is one labelled grasp of a split key (object, part) with one partial view of
//! its object. Grasps and clouds are both stored in the object frame, so the crop needs no
//! transform: the view's points are cropped to the grasp's closing region directly. The
//! view is drawn by a seeded shuffle among the views of the placements in which the grasp is
//! reachable (`grasps.reachable`), then the other views; the first whose crop is not empty
//! is used, and a grasp every view leaves empty is skipped (counted). The MuJoCo label is the
//! same whichever view is used: the trial runs on the object alone.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use langshape_geometry::gripper::GripperConfig;
use langshape_geometry::{Rng, SeedKey, pose_from_row_major};
use langshape_grasp_score::{
    CheckpointInfo, CroppedGrasp, EncoderKind, ExampleSource, GraspCrop, ScoreMetrics, Scorer,
    ScorerBatch, ScorerConfig, ScorerModel, Trainer, crop_in_gripper, load_checkpoint,
    load_optimizer_state, save_checkpoint, score_metrics,
};
use langshape_schema::CloudKind;
use rayon::prelude::*;
use serde::Serialize;

use crate::grounding::shard_files;
pub use crate::grounding::{SplitMode, dataset_fingerprint};
use crate::writer::read_parquet;

/// Loads a checkpoint folder of `langshape train-scorer` for scoring candidates.
pub fn load_scorer(model_dir: &Path) -> Result<Scorer> {
    let model_dir = &scorer_model_dir(model_dir);
    Scorer::load(model_dir).with_context(|| {
        format!(
            "loading the grasp scorer in {} (train one with langshape train-scorer)",
            model_dir.display()
        )
    })
}

/// The checkpoint a training folder selected: its `best/` (the best validation epoch) when
/// there is one, else the folder itself (a checkpoint from before best-epoch selection).
pub fn scorer_model_dir(dir: &Path) -> PathBuf {
    crate::grounding::best_or_self(dir, langshape_grasp_score::checkpoint::META_FILE)
}

/// Whether an epoch with validation AUC `auc` replaces the best so far (`best`): a higher AUC
/// does, a tie keeps the earlier epoch, and without an AUC on either side (no val split, or
/// one class only) the latest epoch is the best.
fn improves(auc: Option<f64>, best: Option<f64>) -> bool {
    match (auc, best) {
        (Some(a), Some(b)) => a > b,
        _ => true,
    }
}

/// Where `train-scorer` keeps the best validation epoch inside its `--out`.
pub use crate::grounding::BEST_DIR;

/// One labelled crop.
#[derive(Debug, Clone)]
pub struct ScorerExample {
    pub object_id: String,
    pub part_label: u8,
    pub grasp_index: u32,
    /// The `clouds` observation the crop was taken from.
    pub observation: u16,
    pub success: bool,
    /// Index of (object, part) among the split's keys with examples, in key order.
    pub group: usize,
    pub crop: GraspCrop,
}

/// The examples of one split and what was left out.
#[derive(Debug, Default)]
pub struct ScorerExamples {
    pub examples: Vec<ScorerExample>,
    /// Split keys (object, part) with at least one example.
    pub groups: usize,
    /// Labelled grasps of the split whose crop was empty in every view.
    pub skipped_empty: usize,
    /// Grasps of the split without a `grasp_labels` row (a build without labels).
    pub unlabelled: usize,
}

/// The gripper a build was made with: `manifest.gripper` of its `dataset.json`.
pub fn dataset_gripper(dir: &Path) -> Result<GripperConfig> {
    let path = dir.join("dataset.json");
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{}: not a finished build (run langshape finalize)",
            path.display()
        )
    })?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    match v.get("manifest").and_then(|m| m.get("gripper")) {
        Some(g) => serde_json::from_value(g.clone())
            .with_context(|| format!("{}: manifest.gripper", path.display())),
        None => bail!(
            "{}: no manifest.gripper (written by another langshape version?)",
            path.display()
        ),
    }
}

struct View {
    placement: u16,
    observation: u16,
    points: Vec<[f32; 3]>,
}

/// The (object, part) keys the `splits` table puts in `split` (train, val or test) of
/// `split_mode`.
pub(crate) fn split_keys(
    dir: &Path,
    split_mode: SplitMode,
    split: &str,
) -> Result<BTreeSet<(String, u8)>> {
    let mut keys: BTreeSet<(String, u8)> = BTreeSet::new();
    for f in shard_files(dir, "splits")? {
        let rows = langshape_schema::splits::splits_from_batch(&read_parquet(&f)?)
            .with_context(|| f.display().to_string())?;
        for r in rows {
            let s = match split_mode {
                SplitMode::PartWise => &r.part_wise,
                SplitMode::ObjectWise => &r.object_wise,
            };
            if s == split {
                keys.insert((r.object_id, r.part_label));
            }
        }
    }
    Ok(keys)
}

/// Reads the labelled crops of one split (`split` = train, val or test).
pub fn load_scorer_examples(
    dir: &Path,
    split_mode: SplitMode,
    split: &str,
    gripper: &GripperConfig,
    num_points: usize,
    seed: u64,
) -> Result<ScorerExamples> {
    let keys = split_keys(dir, split_mode, split)?;
    let mut labels: BTreeMap<(String, u8, u32), bool> = BTreeMap::new();
    for f in shard_files(dir, "grasp_labels")? {
        let rows = langshape_schema::grasp_labels::grasp_labels_from_batch(&read_parquet(&f)?)
            .with_context(|| f.display().to_string())?;
        for r in rows {
            if keys.contains(&(r.object_id.clone(), r.part_label)) {
                labels.insert((r.object_id, r.part_label, r.grasp_index), r.success);
            }
        }
    }
    // (object, part, index, object_from_grasp, reachable per placement, success)
    type Labelled = (String, u8, u32, [f64; 16], Vec<bool>, bool);
    let mut grasps: Vec<Labelled> = Vec::new();
    let mut unlabelled = 0usize;
    for f in shard_files(dir, "grasps")? {
        let rows = langshape_schema::grasps::grasps_from_batch(&read_parquet(&f)?)
            .with_context(|| f.display().to_string())?;
        for r in rows {
            if !keys.contains(&(r.object_id.clone(), r.part_label)) {
                continue;
            }
            match labels.get(&(r.object_id.clone(), r.part_label, r.grasp_index)) {
                Some(&success) => grasps.push((
                    r.object_id,
                    r.part_label,
                    r.grasp_index,
                    r.object_from_grasp,
                    r.reachable,
                    success,
                )),
                None => unlabelled += 1,
            }
        }
    }
    grasps.sort_by(|a, b| (&a.0, a.1, a.2).cmp(&(&b.0, b.1, b.2)));
    let objects: BTreeSet<&str> = grasps.iter().map(|g| g.0.as_str()).collect();
    let mut views: BTreeMap<String, Vec<View>> = BTreeMap::new();
    for f in shard_files(dir, "clouds")? {
        let rows = langshape_schema::tables::clouds_from_batch(&read_parquet(&f)?)
            .with_context(|| f.display().to_string())?;
        for r in rows {
            if r.kind != CloudKind::Partial || !objects.contains(r.object_id.as_str()) {
                continue;
            }
            let Some(placement) = r.placement else {
                continue;
            };
            views.entry(r.object_id).or_default().push(View {
                placement,
                observation: r.observation,
                points: r.points,
            });
        }
    }
    for v in views.values_mut() {
        v.sort_by_key(|v| v.observation);
    }
    let crops: Vec<Option<(u16, GraspCrop)>> = grasps
        .par_iter()
        .map(|(object_id, part, index, pose, reachable, _)| {
            let Some(object_views) = views.get(object_id) else {
                return Ok(None);
            };
            let key = |stage: &'static str| SeedKey {
                build_seed: seed,
                stage,
                object_id,
                part: i64::from(*part),
                index: u64::from(*index),
            };
            let reach = |v: &View| reachable.get(usize::from(v.placement)).copied() == Some(true);
            let mut first: Vec<&View> = object_views.iter().filter(|v| reach(v)).collect();
            let mut rest: Vec<&View> = object_views.iter().filter(|v| !reach(v)).collect();
            let mut rng = key("grasp_score_view").rng();
            rng.shuffle(&mut first);
            rng.shuffle(&mut rest);
            let object_from_grasp = pose_from_row_major(pose);
            let crop_seed = key("grasp_score_crop").seed()[0];
            for v in first.into_iter().chain(rest) {
                let c = crop_in_gripper(
                    &v.points,
                    &object_from_grasp,
                    gripper,
                    num_points,
                    crop_seed,
                )?;
                if let CroppedGrasp::Points(c) = c {
                    return Ok(Some((v.observation, c)));
                }
            }
            Ok(None)
        })
        .collect::<Result<_, langshape_grasp_score::ScoreError>>()?;
    let mut out = ScorerExamples {
        unlabelled,
        ..ScorerExamples::default()
    };
    let mut group_of: BTreeMap<(String, u8), usize> = BTreeMap::new();
    for ((object_id, part_label, grasp_index, _, _, success), crop) in grasps.into_iter().zip(crops)
    {
        let Some((observation, crop)) = crop else {
            out.skipped_empty += 1;
            continue;
        };
        let next = group_of.len();
        let group = *group_of
            .entry((object_id.clone(), part_label))
            .or_insert(next);
        out.examples.push(ScorerExample {
            object_id,
            part_label,
            grasp_index,
            observation,
            success,
            group,
            crop,
        });
    }
    out.groups = group_of.len();
    Ok(out)
}

/// The metrics of a model on examples.
pub fn evaluate(model: &ScorerModel, data: &ScorerExamples) -> Result<ScoreMetrics> {
    let mut probs = Vec::with_capacity(data.examples.len());
    for chunk in data.examples.chunks(langshape_grasp_score::SCORE_BATCH) {
        let crops: Vec<&GraspCrop> = chunk.iter().map(|e| &e.crop).collect();
        let batch = ScorerBatch::new(&model.config, &crops, None, model.device())?;
        probs.extend(model.probabilities(&batch)?);
    }
    let labels: Vec<bool> = data.examples.iter().map(|e| e.success).collect();
    let groups: Vec<usize> = data.examples.iter().map(|e| e.group).collect();
    Ok(score_metrics(&probs, &labels, &groups)?)
}

/// Options of `langshape train-scorer`.
#[derive(Debug, Clone)]
pub struct TrainScorerOptions {
    pub dir: PathBuf,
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
    let (manifest, dir) = crate::grounding::manifest_and_data(input, data)?;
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
    pub dataset_fingerprint: String,
    pub split_mode: String,
    pub encoder: EncoderKind,
    pub epochs_done: u32,
    pub steps_done: u64,
    pub train_examples: usize,
    pub train_skipped_empty: usize,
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

fn split_name(m: SplitMode) -> &'static str {
    match m {
        SplitMode::PartWise => "part_wise",
        SplitMode::ObjectWise => "object_wise",
    }
}

/// The train split's size, as a finished checkpoint records it.
#[derive(Debug, Clone, Copy)]
struct TrainCounts {
    examples: usize,
    skipped_empty: usize,
}

/// The counts in a checkpoint's `training` record (none before they were kept).
fn recorded_counts(training: &serde_json::Value) -> Option<TrainCounts> {
    let count = |key: &str| usize::try_from(training.get(key)?.as_u64()?).ok();
    Some(TrainCounts {
        examples: count("train_examples")?,
        skipped_empty: count("train_skipped_empty")?,
    })
}

/// `langshape train-scorer`: trains on the train split, reports validation metrics per epoch,
/// checkpoints into `out` after every epoch and resumes from it (same dataset only), and
/// keeps the epoch of the highest validation AUC in `out/best` (what loading `out` reads).
pub fn train(opts: &TrainScorerOptions) -> Result<TrainScorerReport> {
    let p = &opts.params;
    p.validate()
        .map_err(|e| anyhow::anyhow!("train-scorer: grasp_score.{e}"))?;
    let split_mode: SplitMode = p.split_mode.parse()?;
    let fingerprint = dataset_fingerprint(&opts.dir)?;
    let gripper = dataset_gripper(&opts.dir)?;
    let meta_path = opts.out.join(langshape_grasp_score::checkpoint::META_FILE);
    // Detected examples depend on the detector's settings: the checkpoint records them, so
    // a resume never mixes two example distributions.
    let detect_json = (p.examples == ExampleSource::Detected)
        .then(|| serde_json::to_value(&opts.detect))
        .transpose()?;
    let (model, start_epoch, mut step, moments, recorded) = if meta_path.exists() {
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
        if meta.gripper != gripper {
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
                "note: {} holds no optimiser state (saved before it was kept): Adam's moments restart",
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
        (model, meta.epoch, meta.step, moments, recorded)
    } else {
        let mut config = ScorerConfig::new(p.encoder);
        config.num_points = p.num_points;
        config.seed = p.seed;
        (
            ScorerModel::new(config, &candle_core::Device::Cpu)?,
            0,
            0,
            None,
            None,
        )
    };
    let (num_points, data_seed) = (model.config.num_points, model.config.seed);
    let load = |split: &str| match p.examples {
        ExampleSource::Dataset => load_scorer_examples(
            &opts.dir, split_mode, split, &gripper, num_points, data_seed,
        ),
        ExampleSource::Detected => {
            eprintln!(
                "detecting and trying the {split} split's candidates in MuJoCo (examples = detected)"
            );
            crate::grasp_bench::detected_scorer_examples(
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
    // A finished run trains nothing: its train split's size comes from the checkpoint
    // instead of detecting and trying the split again (minutes of MuJoCo), unless the
    // report has to be of the train split.
    let (train_data, counts) = match recorded {
        Some(c) if !val_data.examples.is_empty() => {
            eprintln!(
                "train: {} examples, {} empty crops skipped (recorded in the finished checkpoint, not loaded again); val: {} examples",
                c.examples,
                c.skipped_empty,
                val_data.examples.len()
            );
            (ScorerExamples::default(), c)
        }
        _ => {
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
            (train_data, c)
        }
    };
    // The best AUC so far when resuming: what `best/` recorded (none before best-epoch
    // selection existed: the first resumed epoch starts the record).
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
        let bar = indicatif::ProgressBar::new(order.len() as u64);
        let (mut loss_sum, mut batches) = (0.0f64, 0u32);
        let started = std::time::Instant::now();
        for chunk in order.chunks(p.batch_size.max(1)) {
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
            step += 1;
            bar.inc(chunk.len() as u64);
            bar.set_message(format!("epoch {} loss {loss:.4}", epoch + 1));
        }
        bar.finish_and_clear();
        let elapsed = started.elapsed().as_secs_f64();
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
            loss_sum / f64::from(batches.max(1)),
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
    // The report is of the model `out` loads: `best/` (or `out` itself when it predates
    // best-epoch selection and no epoch ran).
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

/// The `[grasp_detect]` settings a detected-examples checkpoint was trained with (parsed,
/// so a setting added since reads as its default); `None` for a dataset-examples one, or
/// one saved before they were recorded.
pub fn recorded_detect(
    meta: &langshape_grasp_score::CheckpointMeta,
) -> Option<langshape_grasp_detect::DetectParams> {
    meta.training
        .get("detect")
        .filter(|v| !v.is_null())
        .and_then(|v| serde_json::from_value(v.clone()).ok())
}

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
    let scorer = load_scorer(model_dir)?;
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
            let (detect, source) = crate::grasp_bench::detect_in_use(detect_manifest, Some(dir))?;
            let name = format!("the scorer in {}", model_dir.display());
            let trained = scorer.meta().and_then(recorded_detect);
            if let Some(note) =
                crate::grasp_bench::detect_mismatch_note(&name, trained.as_ref(), &detect, source)
            {
                eprintln!("{note}");
            }
            crate::grasp_bench::detected_scorer_examples(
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

fn fmt_opt(v: Option<f64>) -> String {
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
