//! `langshape train-grounding`: the epoch loop with validation-IoU model selection into `best/`,
//! exact resume from the last epoch, the training record, and the request resolved from a manifest
//! or a build folder with the command line's overrides.

use crate::grounding::Example;
use crate::grounding::Examples;
use crate::grounding::Net;
use crate::grounding::evaluate_refs;
use crate::grounding::load_examples;
use crate::grounding::spec_of;
use crate::input::BEST_DIR;
use crate::input::best_or_self;
use crate::input::dataset_fingerprint;
use crate::input::device;
use crate::input::encoder_dir;
use crate::input::manifest_and_data;
use crate::input::progress_bar;
use anyhow::Context;
use anyhow::Result;
use anyhow::bail;
use candle_core::Device;
use langshape_geometry::Rng;
use langshape_grounding::Adam;
use langshape_grounding::AdamParams;
use langshape_grounding::CheckpointInfo;
use langshape_grounding::CheckpointMeta;
use langshape_grounding::GroundingParams;
use langshape_grounding::InputKind;
use langshape_grounding::Method;
use langshape_grounding::MetricsReport;
use langshape_grounding::ScratchTextConfig;
use langshape_grounding::ScratchTokenizer;
use langshape_grounding::load_optimizer_state;
use langshape_grounding::read_meta;
use langshape_grounding::save_checkpoint;
use serde::Deserialize;
use serde::Serialize;
use std::path::Path;
use std::path::PathBuf;

/// How a checkpoint was trained: written into `checkpoint.json`, compared on resume, and
/// read by `eval` to pick the test examples of the model's own split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingRecord {
    /// The grounding method trained.
    pub method: Method,
    /// `part_wise` or `object_wise`.
    pub split_mode: String,
    /// The language modes trained on.
    pub modes: Vec<String>,
    /// The compositional subset trained on (`table` or `mug`), instead of the split; `None` for the
    /// split.
    pub compositional: Option<String>,
    /// With `compositional`: `related` or `non_related` training data.
    pub compositional_train: String,
    /// Which clouds the examples show (partial, merged or full).
    pub input: InputKind,
    /// Examples per optimiser step.
    pub batch_size: usize,
    /// Adam's learning rate.
    pub learning_rate: f64,
    /// Seed of the examples, the shuffles and the initial weights.
    pub seed: u64,
    /// Epochs the run was asked for.
    pub epochs: u32,
    /// Cap on training examples per epoch (a seeded subset each epoch); `None`: all.
    pub max_examples_per_epoch: Option<usize>,
    /// the sentence encoder folder's name (not its path: checkpoints move between machines)
    pub encoder: String,
    /// Scratch-grounding's Transformer (its weights are in the checkpoint beside the rest)
    pub scratch: Option<ScratchTextConfig>,
    /// Zero-grounding's cosine threshold
    pub zero_threshold: f64,
    /// `[grounding] batch_norm` (absent, i.e. off, in records from before it existed)
    #[serde(default)]
    pub batch_norm: bool,
    /// Training examples of the split.
    pub train_examples: usize,
    /// Validation examples scored after every epoch (the seeded subset).
    pub val_examples: usize,
    /// Every epoch run so far, in order (kept across resumes).
    pub history: Vec<EpochRecord>,
    /// The epoch (1-based) saved in `best/`, if any.
    pub best_epoch: Option<u32>,
    /// Validation part average IoU of that epoch, if there was a validation split.
    pub best_val_part_avg_iou: Option<f64>,
}

impl TrainingRecord {
    /// The first setting a resumed run does not share with the checkpoint (progress aside).
    fn differing_setting(&self, other: &TrainingRecord) -> Option<&'static str> {
        let pairs: [(&'static str, bool); 12] = [
            ("method", self.method == other.method),
            ("split_mode", self.split_mode == other.split_mode),
            ("modes", self.modes == other.modes),
            ("compositional", self.compositional == other.compositional),
            (
                "compositional_train",
                self.compositional_train == other.compositional_train,
            ),
            ("input", self.input == other.input),
            ("batch_size", self.batch_size == other.batch_size),
            ("learning_rate", self.learning_rate == other.learning_rate),
            ("seed", self.seed == other.seed),
            (
                "max_examples_per_epoch",
                self.max_examples_per_epoch == other.max_examples_per_epoch,
            ),
            ("scratch", self.scratch == other.scratch),
            ("batch_norm", self.batch_norm == other.batch_norm),
        ];
        pairs.into_iter().find(|(_, same)| !same).map(|(k, _)| k)
    }
}

/// One epoch's figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    /// The epoch, 1-based.
    pub epoch: u32,
    /// Mean training loss over the epoch's batches.
    pub mean_loss: f64,
    /// Validation part average IoU after the epoch; `None` without a validation split.
    pub val_part_avg_iou: Option<f64>,
    /// Validation instance average IoU after the epoch; `None` without a validation split.
    pub val_instance_avg_iou: Option<f64>,
    /// Wall-clock seconds of the epoch, validation included.
    pub seconds: f64,
}

/// What `langshape train-grounding` needs.
#[derive(Debug, Clone)]
pub struct TrainRequest {
    /// the finished build folder
    pub data: PathBuf,
    /// the checkpoint folder: the last epoch here, the best validation epoch in `best/`
    pub out: PathBuf,
    /// the `[grounding]` section with command-line overrides applied
    pub params: GroundingParams,
    /// the build seed, used when `params.seed` is absent
    pub build_seed: u64,
    /// Compute device: `cpu` or `cuda`.
    pub device: String,
}

/// What a training run ends with.
#[derive(Debug)]
pub struct TrainSummary {
    /// The training record as last saved.
    pub record: TrainingRecord,
    /// the best model's validation metrics (None without a validation split)
    pub report: Option<MetricsReport>,
    /// The folder of the selected model (`best/` when it was written).
    pub best_dir: PathBuf,
}

/// The folder `eval` and `ground` load from a training folder: its `best/` when there is one.
pub fn model_dir(dir: &Path) -> PathBuf {
    best_or_self(dir, langshape_grounding::checkpoint::META_FILE)
}

pub(crate) fn fresh_record(
    p: &GroundingParams,
    seed: u64,
    encoder_dir: &Path,
) -> Result<TrainingRecord> {
    let scratch = match p.method {
        Method::Scratch => {
            let tokenizer = ScratchTokenizer::from_encoder_dir(encoder_dir, p.scratch_max_tokens)?;
            let mut cfg = ScratchTextConfig::paper(tokenizer.vocab_size());
            cfg.max_len = p.scratch_max_tokens;
            cfg.d_model = p.scratch_d_model;
            cfg.heads = p.scratch_heads;
            cfg.layers = p.scratch_layers;
            cfg.ffn_dim = 2 * p.scratch_d_model;
            cfg.seed = seed;
            Some(cfg)
        }
        _ => None,
    };
    Ok(TrainingRecord {
        method: p.method,
        split_mode: p.split_mode.clone(),
        modes: p.modes.clone(),
        compositional: p.compositional.clone(),
        compositional_train: p.compositional_train.clone(),
        input: p.input,
        batch_size: p.batch_size,
        learning_rate: p.learning_rate,
        seed,
        epochs: p.epochs,
        max_examples_per_epoch: p.max_examples_per_epoch,
        encoder: encoder_dir
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
        scratch,
        zero_threshold: p.zero_threshold,
        batch_norm: true,
        train_examples: 0,
        val_examples: 0,
        history: Vec::new(),
        best_epoch: None,
        best_val_part_avg_iou: None,
    })
}

/// `langshape train-grounding`: trains the method of `req.params` on the train split,
/// scores a fixed validation subset after every epoch, checkpoints the last epoch (with
/// Adam's moments) into `out` and the best validation epoch into `out/best`, and resumes from
/// `out` when it holds a checkpoint of the same dataset and settings.
pub fn train(req: &TrainRequest) -> Result<TrainSummary> {
    let p = &req.params;
    p.validate().map_err(anyhow::Error::msg)?;
    let device = device(&req.device)?;
    let seed = p.seed.unwrap_or(req.build_seed);
    let fingerprint = dataset_fingerprint(&req.data)?;
    let enc_dir = encoder_dir(p.encoder.as_deref())?;
    let mut record = fresh_record(p, seed, &enc_dir)?;
    let train_data = load_examples(&req.data, &spec_of(p, seed, "train")?)?;
    let val_data = load_examples(&req.data, &spec_of(p, seed, "val")?)?;
    if train_data.examples.is_empty() {
        bail!(
            "{}: no training examples for split {} / modes {:?}{}",
            req.data.display(),
            p.split_mode,
            p.modes,
            p.compositional
                .as_deref()
                .map_or(String::new(), |c| format!(" / compositional subset {c}"))
        );
    }
    let val_subset = val_data.subset(p.val_max_examples, seed ^ 0x5EED_F7A1);
    record.train_examples = train_data.examples.len();
    record.val_examples = val_subset.len();
    let resumed = resumable_checkpoint(req, &fingerprint, &record)?;
    let mut net = Net::build(
        &record,
        p.num_points,
        &enc_dir,
        resumed.as_ref().map(|(meta, _)| (req.out.as_path(), meta)),
        &device,
    )?;
    let mut optimizer = Adam::new(
        net.model().sorted_vars()?,
        AdamParams::with_learning_rate(p.learning_rate),
    )?;
    let (start_epoch, mut step) = match &resumed {
        Some((meta, saved)) => {
            eprintln!(
                "resuming from {} (epoch {}, step {})",
                req.out.display(),
                meta.epoch,
                meta.step
            );
            if let Some(state) = load_optimizer_state(&req.out, meta, &device)? {
                optimizer.load_state(&state, meta.step)?;
            }
            record.history = saved.history.clone();
            record.best_epoch = saved.best_epoch;
            record.best_val_part_avg_iou = saved.best_val_part_avg_iou;
            (meta.epoch, meta.step)
        }
        None => (0, 0),
    };
    let all_sentences: Vec<&str> = train_data
        .examples
        .iter()
        .chain(val_subset.iter().copied())
        .map(|e| e.sentence.as_str())
        .collect();
    net.precompute(&all_sentences)?;
    announce(p, &train_data, val_subset.len());
    let mut best_report = None;
    for epoch in start_epoch..p.epochs {
        let started = std::time::Instant::now();
        let mut order: Vec<&Example> = train_data.examples.iter().collect();
        Rng::from_u64(seed ^ u64::from(epoch).wrapping_mul(0x9E37_79B9_7F4A_7C15))
            .shuffle(&mut order);
        if let Some(m) = p.max_examples_per_epoch {
            order.truncate(m);
        }
        let bar = progress_bar(
            order.len() as u64,
            &format!("epoch {}/{}", epoch + 1, p.epochs),
        );
        let mean_loss = run_epoch(
            &mut net,
            &mut optimizer,
            &train_data,
            &order,
            p.batch_size,
            &mut step,
            &bar,
            &device,
        )?;
        let val = if val_subset.is_empty() {
            None
        } else {
            Some(evaluate_refs(
                &mut net,
                &val_data,
                &val_subset,
                p.batch_size,
                &device,
            )?)
        };
        record.history.push(EpochRecord {
            epoch: epoch + 1,
            mean_loss,
            val_part_avg_iou: val.as_ref().map(|v| v.part_avg_iou),
            val_instance_avg_iou: val.as_ref().map(|v| v.instance_avg_iou),
            seconds: started.elapsed().as_secs_f64(),
        });
        let improved = match (&val, record.best_val_part_avg_iou) {
            (Some(v), Some(best)) => v.part_avg_iou > best,
            // the first validated epoch, or no validation split: the latest is the best
            _ => true,
        };
        eprintln!(
            "epoch {}/{}: mean loss {mean_loss:.4}{}{}",
            epoch + 1,
            p.epochs,
            val.as_ref().map_or(String::new(), |v| format!(
                ", val part avg IoU {:.3}, instance avg IoU {:.3}",
                v.part_avg_iou, v.instance_avg_iou
            )),
            if improved && val.is_some() {
                " (best so far)"
            } else {
                ""
            }
        );
        if improved {
            record.best_epoch = Some(epoch + 1);
            record.best_val_part_avg_iou = val.as_ref().map(|v| v.part_avg_iou);
            best_report = val.clone();
        }
        let info = || -> Result<CheckpointInfo<'_>> {
            Ok(CheckpointInfo {
                dataset_fingerprint: &fingerprint,
                epoch: epoch + 1,
                step,
                training: serde_json::to_value(&record)?,
            })
        };
        if improved {
            save_checkpoint(net.model(), None, &req.out.join(BEST_DIR), info()?)?;
        }
        save_checkpoint(net.model(), Some(&optimizer), &req.out, info()?)?;
    }
    Ok(TrainSummary {
        record,
        report: best_report,
        best_dir: model_dir(&req.out),
    })
}

/// The checkpoint in `req.out` to resume from, when there is one: refused when it was
/// trained on another build or with other settings than `record`'s.
fn resumable_checkpoint(
    req: &TrainRequest,
    fingerprint: &str,
    record: &TrainingRecord,
) -> Result<Option<(CheckpointMeta, TrainingRecord)>> {
    if !req
        .out
        .join(langshape_grounding::checkpoint::META_FILE)
        .exists()
    {
        return Ok(None);
    }
    let meta = read_meta(&req.out)
        .with_context(|| format!("reading the checkpoint in {}", req.out.display()))?;
    if meta.dataset_fingerprint != fingerprint {
        bail!(
            "{}: checkpoint trained on {} but this build is {fingerprint}; use another --out",
            req.out.display(),
            meta.dataset_fingerprint
        );
    }
    let saved: TrainingRecord = serde_json::from_value(meta.training.clone())
        .with_context(|| format!("{}: checkpoint.json `training`", req.out.display()))?;
    if let Some(key) = saved.differing_setting(record) {
        bail!(
            "{}: the checkpoint was trained with another `{key}`; use another --out or the same settings",
            req.out.display()
        );
    }
    Ok(Some((meta, saved)))
}

/// One epoch's optimiser steps over `order` in batches; returns the mean loss and advances
/// `step`.
#[allow(clippy::too_many_arguments)]
fn run_epoch(
    net: &mut Net,
    optimizer: &mut Adam,
    data: &Examples,
    order: &[&Example],
    batch_size: usize,
    step: &mut u64,
    bar: &indicatif::ProgressBar,
    device: &Device,
) -> Result<f64> {
    let mut loss_sum = 0.0f64;
    let mut batches = 0u32;
    for chunk in order.chunks(batch_size) {
        let loss = net.loss(data, chunk, device)?;
        optimizer.backward_step(&loss)?;
        let loss = loss.to_scalar::<f32>()?;
        loss_sum += f64::from(loss);
        batches += 1;
        *step += 1;
        bar.inc(chunk.len() as u64);
        bar.set_message(format!("loss {loss:.4}"));
    }
    bar.finish_and_clear();
    Ok(loss_sum / f64::from(batches.max(1)))
}

/// Command-line overrides of the `[grounding]` section.
#[derive(Debug, Default, Clone)]
pub struct TrainOverrides {
    /// `[grounding] method` (`langpartgpd`, `scratch` or `zero`).
    pub method: Option<String>,
    /// `[grounding] split_mode`.
    pub split_mode: Option<String>,
    /// `[grounding] modes`.
    pub modes: Option<Vec<String>>,
    /// `[grounding] compositional`.
    pub compositional: Option<String>,
    /// `[grounding] compositional_train`.
    pub compositional_train: Option<String>,
    /// `[grounding] input` (`partial`, `merged` or `full`).
    pub input: Option<String>,
    /// `[grounding] epochs`.
    pub epochs: Option<u32>,
    /// `[grounding] batch_size`.
    pub batch_size: Option<usize>,
    /// `[grounding] learning_rate`.
    pub learning_rate: Option<f64>,
    /// `[grounding] seed`.
    pub seed: Option<u64>,
    /// `[grounding] max_examples_per_epoch`.
    pub max_examples: Option<usize>,
    /// `[grounding] val_max_examples`.
    pub val_max_examples: Option<usize>,
    /// `[grounding] encoder`.
    pub encoder: Option<PathBuf>,
}

impl TrainOverrides {
    /// Applies the overrides given to `p` and validates the result (language modes included).
    pub fn apply(self, p: &mut GroundingParams) -> Result<()> {
        if let Some(m) = self.method {
            p.method = m.parse().map_err(anyhow::Error::msg)?;
        }
        if let Some(v) = self.split_mode {
            p.split_mode = v;
        }
        if let Some(v) = self.modes {
            p.modes = v;
        }
        if let Some(v) = self.compositional {
            p.compositional = Some(v);
        }
        if let Some(v) = self.compositional_train {
            p.compositional_train = v;
        }
        if let Some(v) = self.input {
            p.input = v.parse().map_err(anyhow::Error::msg)?;
        }
        if let Some(v) = self.epochs {
            p.epochs = v;
        }
        if let Some(v) = self.batch_size {
            p.batch_size = v;
        }
        if let Some(v) = self.learning_rate {
            p.learning_rate = v;
        }
        if let Some(v) = self.seed {
            p.seed = Some(v);
        }
        if let Some(v) = self.max_examples {
            p.max_examples_per_epoch = Some(v);
        }
        if let Some(v) = self.val_max_examples {
            p.val_max_examples = v;
        }
        if let Some(v) = self.encoder {
            p.encoder = Some(v);
        }
        for mode in &p.modes {
            if langshape_language::Mode::parse(mode).is_none() {
                bail!(
                    "--modes: `{mode}` is not a language mode (expected one of {})",
                    langshape_language::Mode::ALL.map(|m| m.as_str()).join(", ")
                );
            }
        }
        p.validate().map_err(anyhow::Error::msg)
    }
}

/// The training request of `langshape train-grounding INPUT`: INPUT is a manifest (the build
/// folder is `data`, default `build/<build.name>`) or a build folder (its recorded manifest).
pub fn resolve_training(
    input: &Path,
    data: Option<PathBuf>,
    out: Option<PathBuf>,
    overrides: TrainOverrides,
    device: String,
) -> Result<TrainRequest> {
    let (manifest, data) = manifest_and_data(input, data)?;
    let mut params = manifest.grounding.clone();
    overrides.apply(&mut params)?;
    let out = out.unwrap_or_else(|| {
        let mut name = format!("{}-{}", params.method.as_str(), params.split_mode);
        if let Some(c) = &params.compositional {
            name = format!(
                "{}-{c}-{}",
                params.method.as_str(),
                params.compositional_train
            );
        }
        let base = data
            .file_name()
            .map_or_else(|| "build".to_owned(), |n| n.to_string_lossy().into_owned());
        data.with_file_name(format!("{base}-models")).join(name)
    });
    Ok(TrainRequest {
        data,
        out,
        params,
        build_seed: manifest.dataset.build.seed,
        device,
    })
}

/// The one line that says what is trained on what.
fn announce(p: &GroundingParams, train_data: &Examples, val_examples: usize) {
    eprintln!(
        "{} on {} {} clouds: {} training examples over {} clouds; {} validation examples",
        p.method.paper_name(),
        p.compositional
            .as_deref()
            .map_or(p.split_mode.clone(), |c| format!(
                "compositional {c} ({})",
                p.compositional_train
            )),
        p.input.as_str(),
        train_data.examples.len(),
        train_data.views.len(),
        val_examples
    );
}
