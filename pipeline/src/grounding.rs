//! The pipeline side of the grounding model (issue 10): reads a build's `splits`, `language`
//! and `clouds` tables into examples, trains `langshape-grounding`'s models (LangPartGPD and
//! the Scratch- and Zero-grounding baselines) with resumable checkpoints and validation-IoU
//! model selection, and evaluates them with the paper's four metrics.
//!
//! An example is (cloud, instructed part, sentence). The cloud is one of the object's partial
//! views (or a placement's merged views, or the full cloud), drawn per example by a seeded
//! hash, downsampled to the model's point count by a seeded subset and normalised into the
//! unit sphere; the mask is the cloud's points whose global label is the instructed part's.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use candle_core::Device;
use candle_core::Tensor;
use langshape_geometry::{Rng, SeedKey};
use langshape_grounding::{
    Adam, AdamParams, CheckpointInfo, CheckpointMeta, GroundingBatch, GroundingConfig,
    GroundingMetrics, GroundingModel, GroundingParams, InputKind, Method, MetricsReport,
    PointHierarchy, SHAPENET_PART_CLASSES, ScratchTextConfig, ScratchTextEncoder, ScratchTokenizer,
    SegModel, SentenceEncoder, ZeroGrounding, labels_tensor, load_optimizer_state,
    minilm_dir_in_venv, normalize_unit_sphere, read_meta, save_checkpoint,
};
use langshape_schema::CloudKind;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::writer::read_parquet;

/// Which split column selects the examples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SplitMode {
    PartWise,
    ObjectWise,
}

impl SplitMode {
    pub fn as_str(&self) -> &'static str {
        match self {
            SplitMode::PartWise => "part_wise",
            SplitMode::ObjectWise => "object_wise",
        }
    }

    /// The tables' "Split Mode" column.
    pub fn paper_name(&self) -> &'static str {
        match self {
            SplitMode::PartWise => "Part-wise",
            SplitMode::ObjectWise => "Object-wise",
        }
    }
}

impl std::str::FromStr for SplitMode {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "part_wise" => Ok(Self::PartWise),
            "object_wise" => Ok(Self::ObjectWise),
            other => bail!("split mode `{other}`: expected part_wise or object_wise"),
        }
    }
}

/// What to read from a build.
#[derive(Debug, Clone)]
pub struct DataSpec {
    pub split_mode: SplitMode,
    /// train, val or test
    pub split: String,
    /// language modes to keep (empty: all)
    pub modes: Vec<String>,
    /// a compositional subset (`table`, `mug`) instead of the split column
    pub compositional: Option<String>,
    /// with `compositional`, the training role: `related` or `non_related`
    pub compositional_train: String,
    pub input: InputKind,
    pub seed: u64,
    pub num_points: usize,
}

impl DataSpec {
    fn selects(&self, r: &langshape_schema::splits::SplitRecord) -> bool {
        match self.compositional.as_deref() {
            Some(subset) => {
                let role = match subset {
                    "table" => r.compositional_table.as_deref(),
                    _ => r.compositional_mug.as_deref(),
                };
                let wanted = match self.split.as_str() {
                    "train" => format!("{}_train", self.compositional_train),
                    "test" => "test".to_owned(),
                    // the subsets have no validation role: nothing is selected
                    _ => return false,
                };
                role == Some(wanted.as_str())
            }
            None => {
                let split = match self.split_mode {
                    SplitMode::PartWise => &r.part_wise,
                    SplitMode::ObjectWise => &r.object_wise,
                };
                *split == self.split
            }
        }
    }
}

/// One downsampled, normalised cloud.
#[derive(Debug, Clone)]
pub struct View {
    pub object_id: String,
    pub category: String,
    /// the partial view's observation, the merged placement's index, or 0 for the full cloud
    pub observation: u16,
    pub points: Vec<[f32; 3]>,
    pub labels: Vec<u8>,
}

/// One training / evaluation example.
#[derive(Debug, Clone)]
pub struct Example {
    /// index into [`Examples::views`]
    pub view: usize,
    pub part_label: u8,
    pub part_name: String,
    pub sentence: String,
    pub mode: String,
}

#[derive(Debug, Default)]
pub struct Examples {
    pub views: Vec<View>,
    pub examples: Vec<Example>,
}

impl Examples {
    pub fn mask(&self, e: &Example) -> Vec<bool> {
        self.views[e.view]
            .labels
            .iter()
            .map(|&l| l == e.part_label)
            .collect()
    }

    /// A seeded subset of at most `n` examples (all when fewer), in their original order.
    pub fn subset(&self, n: usize, seed: u64) -> Vec<&Example> {
        if self.examples.len() <= n {
            return self.examples.iter().collect();
        }
        sample_indices(self.examples.len(), n, Rng::from_u64(seed))
            .into_iter()
            .map(|i| &self.examples[i])
            .collect()
    }
}

/// The committed shard files of one table of a build, sorted.
pub fn shard_files(dir: &Path, table: &str) -> Result<Vec<PathBuf>> {
    let folder = dir.join(table);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&folder)
        .with_context(|| {
            format!(
                "{}: no `{table}` table (build the dataset first: langshape build MANIFEST --out DIR)",
                folder.display()
            )
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|e| e == "parquet")
                && p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("shard-"))
        })
        .collect();
    files.sort();
    if files.is_empty() {
        bail!("{}: no shard files", folder.display());
    }
    Ok(files)
}

/// The training data's fingerprint: SHA-256 of the `tables` entry of the build's
/// `dataset.json` (every shard's path, rows and sha256), so a checkpoint names exactly the
/// bytes it was trained on. The rest of dataset.json (the manifest with its `[grounding]`
/// section, generator version) stays out: retuning training must not make the data "other".
pub fn dataset_fingerprint(dir: &Path) -> Result<String> {
    let path = dir.join("dataset.json");
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{}: not a finished build (run langshape finalize)",
            path.display()
        )
    })?;
    let value: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let tables = value
        .get("tables")
        .with_context(|| format!("{}: no `tables` entry", path.display()))?;
    Ok(format!(
        "sha256:{}",
        crate::writer::sha256_hex(serde_json::to_string(tables)?.as_bytes())
    ))
}

/// The clouds of one object an example may show, before downsampling.
struct RawCloud {
    observation: u16,
    points: Vec<[f32; 3]>,
    labels: Vec<u8>,
}

fn raw_clouds_of(
    rows: Vec<langshape_schema::CloudRecord>,
    input: InputKind,
) -> BTreeMap<String, (String, Vec<RawCloud>)> {
    let mut out: BTreeMap<String, (String, Vec<RawCloud>)> = BTreeMap::new();
    // merged views: (object, placement) -> points of its views in observation order
    let mut merged: BTreeMap<(String, u16), (String, RawCloud)> = BTreeMap::new();
    for r in rows {
        match (input, r.kind) {
            (InputKind::Partial, CloudKind::Partial) | (InputKind::Full, CloudKind::Full) => {
                out.entry(r.object_id)
                    .or_insert_with(|| (r.category.clone(), Vec::new()))
                    .1
                    .push(RawCloud {
                        observation: r.observation,
                        points: r.points,
                        labels: r.labels,
                    });
            }
            (InputKind::Merged, CloudKind::Partial) => {
                let placement = r.placement.unwrap_or(0);
                let entry = merged.entry((r.object_id, placement)).or_insert_with(|| {
                    (
                        r.category.clone(),
                        RawCloud {
                            observation: placement,
                            points: Vec::new(),
                            labels: Vec::new(),
                        },
                    )
                });
                // every view is in the object frame, so merging is concatenation
                entry.1.points.extend_from_slice(&r.points);
                entry.1.labels.extend_from_slice(&r.labels);
            }
            _ => {}
        }
    }
    for ((object_id, _), (category, cloud)) in merged {
        out.entry(object_id)
            .or_insert_with(|| (category, Vec::new()))
            .1
            .push(cloud);
    }
    out
}

/// Reads the examples of one split of a build.
pub fn load_examples(dir: &Path, spec: &DataSpec) -> Result<Examples> {
    // (object, part) keys of the split
    let mut keys: BTreeMap<(String, u8), String> = BTreeMap::new();
    for f in shard_files(dir, "splits")? {
        let rows = langshape_schema::splits::splits_from_batch(&read_parquet(&f)?)
            .with_context(|| f.display().to_string())?;
        for r in rows {
            if spec.selects(&r) {
                keys.insert((r.object_id, r.part_label), r.part_name);
            }
        }
    }
    let modes: BTreeSet<&str> = spec.modes.iter().map(String::as_str).collect();
    let mut sentences: Vec<(String, u8, String, String, String)> = Vec::new();
    for f in shard_files(dir, "language")? {
        let rows = langshape_schema::language::language_from_batch(&read_parquet(&f)?)
            .with_context(|| f.display().to_string())?;
        for r in rows {
            if keys.contains_key(&(r.object_id.clone(), r.part_label))
                && (modes.is_empty() || modes.contains(r.mode.as_str()))
            {
                sentences.push((r.object_id, r.part_label, r.part_name, r.text, r.mode));
            }
        }
    }
    let objects: BTreeSet<&str> = keys.keys().map(|(o, _)| o.as_str()).collect();
    let mut out = Examples::default();
    let mut views_of: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for f in shard_files(dir, "clouds")? {
        let batch = read_parquet(&f)?;
        let rows: Vec<_> = langshape_schema::tables::clouds_from_batch(&batch)
            .with_context(|| f.display().to_string())?
            .into_iter()
            .filter(|r| objects.contains(r.object_id.as_str()))
            .collect();
        for (object_id, (category, clouds)) in raw_clouds_of(rows, spec.input) {
            for c in clouds {
                let (points, labels) =
                    downsample(&c.points, &c.labels, spec, &object_id, c.observation)?;
                views_of
                    .entry(object_id.clone())
                    .or_default()
                    .push(out.views.len());
                out.views.push(View {
                    object_id: object_id.clone(),
                    category: category.clone(),
                    observation: c.observation,
                    points: normalize_unit_sphere(&points),
                    labels,
                });
            }
        }
    }
    for (k, (object_id, part_label, part_name, text, mode)) in sentences.into_iter().enumerate() {
        let Some(views) = views_of.get(&object_id) else {
            continue;
        };
        let seed = SeedKey {
            build_seed: spec.seed,
            stage: "grounding_view",
            object_id: &object_id,
            part: i64::from(part_label),
            index: k as u64,
        };
        let view = views[seed.rng().below(views.len() as u64) as usize];
        out.examples.push(Example {
            view,
            part_label,
            part_name,
            sentence: text,
            mode,
        });
    }
    Ok(out)
}

/// Exactly `spec.num_points` of a cloud: a seeded subset, or every point plus seeded repeats
/// when the cloud is smaller.
fn downsample(
    points: &[[f32; 3]],
    labels: &[u8],
    spec: &DataSpec,
    object_id: &str,
    observation: u16,
) -> Result<(Vec<[f32; 3]>, Vec<u8>)> {
    let n = spec.num_points;
    if points.is_empty() || labels.len() != points.len() {
        bail!(
            "{object_id} cloud {observation}: {} points and {} labels",
            points.len(),
            labels.len()
        );
    }
    let idx = sample_indices(
        points.len(),
        n,
        SeedKey {
            build_seed: spec.seed,
            stage: "grounding_downsample",
            object_id,
            part: 0,
            index: u64::from(observation),
        }
        .rng(),
    );
    Ok((
        idx.iter().map(|&i| points[i]).collect(),
        idx.iter().map(|&i| labels[i]).collect(),
    ))
}

/// `n` indices into `len` items: a seeded subset in ascending order, or, when `len < n`,
/// every item once in order followed by seeded repeats (so item `i` is at position `i`).
pub fn sample_indices(len: usize, n: usize, mut rng: Rng) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..len).collect();
    if len >= n {
        rng.shuffle(&mut idx);
        idx.truncate(n);
        idx.sort_unstable();
    } else {
        while idx.len() < n {
            idx.push(rng.below(len as u64) as usize);
        }
    }
    idx
}

/// A bar over examples with the running loss as its message (hidden when stderr is no terminal).
pub fn progress_bar(len: u64, prefix: &str) -> indicatif::ProgressBar {
    let style = indicatif::ProgressStyle::with_template(
        "{prefix:>12} [{bar:30}] {pos}/{len} examples  {per_sec}  ETA {eta}  {msg}",
    )
    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
    .progress_chars("=> ");
    indicatif::ProgressBar::new(len)
        .with_style(style)
        .with_prefix(prefix.to_owned())
}

/// The device named on the command line; `cuda` needs a build with the `cuda` feature.
pub fn device(name: &str) -> Result<Device> {
    match name {
        "cpu" => Ok(Device::Cpu),
        "cuda" => Device::new_cuda(0).map_err(|e| {
            anyhow::anyhow!(
                "--device cuda: {e} (build with `cargo build --release -p langshape --features cuda` on a machine with the CUDA toolkit)"
            )
        }),
        other => bail!("--device `{other}`: expected cpu or cuda"),
    }
}

/// The venv `scripts/setup.sh` fills, found from the working directory or the binary's
/// checkout (`target/release/langshape` -> the repository root).
pub fn default_encoder_dir() -> Result<PathBuf> {
    let mut roots = vec![std::env::current_dir()?];
    if let Ok(exe) = std::env::current_exe()
        && let Some(root) = exe.ancestors().nth(3)
    {
        roots.push(root.to_path_buf());
    }
    for root in &roots {
        if let Ok(dir) = minilm_dir_in_venv(&root.join(".tools/venv")) {
            return Ok(dir);
        }
    }
    bail!(
        "all-MiniLM-L6-v2 not found under .tools/venv (run scripts/setup.sh, or set grounding.encoder / --encoder DIR)"
    )
}

fn encoder_dir(path: Option<&Path>) -> Result<PathBuf> {
    match path {
        Some(p) => Ok(p.to_path_buf()),
        None => default_encoder_dir(),
    }
}

fn load_encoder(dir: &Path, device: &Device) -> Result<SentenceEncoder> {
    SentenceEncoder::load(dir, device)
        .with_context(|| format!("loading the sentence encoder from {}", dir.display()))
}

/// How a checkpoint was trained: written into `checkpoint.json`, compared on resume, and
/// read by `eval` to pick the test examples of the model's own split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingRecord {
    pub method: Method,
    pub split_mode: String,
    pub modes: Vec<String>,
    pub compositional: Option<String>,
    pub compositional_train: String,
    pub input: InputKind,
    pub batch_size: usize,
    pub learning_rate: f64,
    pub seed: u64,
    pub epochs: u32,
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
    pub train_examples: usize,
    pub val_examples: usize,
    pub history: Vec<EpochRecord>,
    pub best_epoch: Option<u32>,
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
    pub epoch: u32,
    pub mean_loss: f64,
    pub val_part_avg_iou: Option<f64>,
    pub val_instance_avg_iou: Option<f64>,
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
    pub device: String,
}

/// What a training run ends with.
#[derive(Debug)]
pub struct TrainSummary {
    pub record: TrainingRecord,
    /// the best model's validation metrics (None without a validation split)
    pub report: Option<MetricsReport>,
    pub best_dir: PathBuf,
}

/// The folder `eval` and `ground` load from a training folder: its `best/` when there is one.
pub fn model_dir(dir: &Path) -> PathBuf {
    best_or_self(dir, langshape_grounding::checkpoint::META_FILE)
}

/// Where a trainer keeps its best validation epoch inside its output folder.
pub const BEST_DIR: &str = "best";

/// `dir/best` when it holds a checkpoint (its `meta_file` written, which a save writes
/// last), else `dir`: how every trainer's folder names the model it selected.
pub(crate) fn best_or_self(dir: &Path, meta_file: &str) -> PathBuf {
    let best = dir.join(BEST_DIR);
    if best.join(meta_file).is_file() {
        best
    } else {
        dir.to_path_buf()
    }
}

fn spec_of(params: &GroundingParams, seed: u64, split: &str) -> Result<DataSpec> {
    Ok(DataSpec {
        split_mode: params.split_mode.parse()?,
        split: split.to_owned(),
        modes: params.modes.clone(),
        compositional: params.compositional.clone(),
        compositional_train: params.compositional_train.clone(),
        input: params.input,
        seed,
        num_points: params.num_points,
    })
}

/// The text side of a network: frozen sentence embeddings (cached by text) or, for
/// Scratch-grounding, token ids for the Transformer trained with the rest.
enum TextSide {
    Frozen(SentenceEncoder),
    Scratch {
        tokenizer: ScratchTokenizer,
        encoder: ScratchTextEncoder,
    },
}

/// One of the three grounding networks, with what it needs to turn examples into batches.
enum Net {
    /// LangPartGPD or Scratch-grounding: the fused network
    Fused {
        model: GroundingModel,
        text: TextSide,
    },
    /// Zero-grounding: a part-segmentation network and the cosine rule
    Zero {
        seg: SegModel,
        zero: ZeroGrounding,
        encoder: SentenceEncoder,
    },
}

impl Net {
    /// A fresh network for `record` (seeded by `record.seed`), or the checkpoint's weights.
    fn build(
        record: &TrainingRecord,
        num_points: usize,
        encoder_dir: &Path,
        weights: Option<(&Path, &CheckpointMeta)>,
        device: &Device,
    ) -> Result<Self> {
        let config_for = |text_dim: usize| {
            let mut c = GroundingConfig::paper_2048(text_dim);
            c.num_points = num_points;
            c.seed = record.seed;
            c.batch_norm = record.batch_norm;
            c
        };
        let mut net = match record.method {
            Method::Langpartgpd => {
                let encoder = load_encoder(encoder_dir, device)?;
                let config = match weights {
                    Some((_, meta)) => meta.config.clone(),
                    None => config_for(encoder.dim()),
                };
                Net::Fused {
                    model: GroundingModel::new(config, device)?,
                    text: TextSide::Frozen(encoder),
                }
            }
            Method::Scratch => {
                let cfg = record.scratch.clone().context(
                    "a Scratch-grounding record without its Transformer config (retrain it)",
                )?;
                let tokenizer = ScratchTokenizer::from_encoder_dir(encoder_dir, cfg.max_len)?;
                let config = match weights {
                    Some((_, meta)) => meta.config.clone(),
                    None => config_for(cfg.d_model),
                };
                let model = GroundingModel::new(config, device)?;
                let vb = candle_nn::VarBuilder::from_varmap(
                    &model.varmap,
                    candle_core::DType::F32,
                    device,
                );
                let encoder = ScratchTextEncoder::new(cfg, vb.pp("scratch_text"))?;
                encoder.initialise(&model.varmap, device)?;
                Net::Fused {
                    model,
                    text: TextSide::Scratch { tokenizer, encoder },
                }
            }
            Method::Zero => {
                let encoder = load_encoder(encoder_dir, device)?;
                let config = match weights {
                    Some((_, meta)) => meta.config.clone(),
                    None => config_for(encoder.dim()),
                };
                let seg = SegModel::new(config, SHAPENET_PART_CLASSES, device)?;
                let mut zero = ZeroGrounding::for_seg_model(&seg, ZeroGrounding::DEFAULT_SEED)?;
                zero.threshold = record.zero_threshold as f32;
                Net::Zero { seg, zero, encoder }
            }
        };
        if let Some((dir, meta)) = weights {
            // every variable of the network (scratch Transformer and seg head included) is in
            // the one map by now, so a file missing any of them fails here
            net.model_mut()
                .varmap
                .load(dir.join(&meta.weights_file))
                .with_context(|| format!("loading the weights in {}", dir.display()))?;
        }
        Ok(net)
    }

    /// The module whose variable map holds every trainable variable.
    fn model(&self) -> &GroundingModel {
        match self {
            Net::Fused { model, .. } => model,
            Net::Zero { seg, .. } => &seg.grounding,
        }
    }

    fn model_mut(&mut self) -> &mut GroundingModel {
        match self {
            Net::Fused { model, .. } => model,
            Net::Zero { seg, .. } => &mut seg.grounding,
        }
    }

    fn precompute(&mut self, sentences: &[&str]) -> Result<()> {
        match self {
            Net::Fused {
                text: TextSide::Frozen(e),
                ..
            }
            | Net::Zero { encoder: e, .. } => Ok(e.precompute(sentences)?),
            Net::Fused { .. } => Ok(()),
        }
    }

    /// The batch of a chunk: hierarchies, sentence embeddings (the Transformer's output for
    /// Scratch-grounding, zeros for segmentation training), instructed-part masks.
    fn batch(
        &mut self,
        data: &Examples,
        chunk: &[&Example],
        with_masks: bool,
        device: &Device,
    ) -> Result<GroundingBatch> {
        let config = self.model().config.clone();
        let hierarchies: Vec<PointHierarchy> = chunk
            .par_iter()
            .map(|e| PointHierarchy::build(&data.views[e.view].points, &config))
            .collect::<Result<_, _>>()?;
        let texts: Vec<&str> = chunk.iter().map(|e| e.sentence.as_str()).collect();
        let (emb, tokens) = match self {
            Net::Fused {
                text: TextSide::Frozen(enc),
                ..
            }
            | Net::Zero { encoder: enc, .. } => (enc.encode(&texts)?, None),
            Net::Fused {
                text: TextSide::Scratch { tokenizer, .. },
                ..
            } => (
                vec![vec![0f32; config.text_embedding_dim]; chunk.len()],
                Some(tokenizer.encode(&texts, device)?),
            ),
        };
        let masks: Vec<Vec<bool>> = chunk.iter().map(|e| data.mask(e)).collect();
        let mut batch = GroundingBatch::new(
            &config,
            &hierarchies,
            &emb,
            with_masks.then_some(masks.as_slice()),
            device,
        )?;
        if let (
            Net::Fused {
                text: TextSide::Scratch { encoder, .. },
                ..
            },
            Some((ids, mask)),
        ) = (&*self, tokens)
        {
            batch.sentence_embedding = encoder.forward(&ids, &mask)?;
        }
        Ok(batch)
    }

    /// The training loss of a chunk: BCE on the instructed part, or (Zero-grounding's
    /// pre-training) cross-entropy on every point's part label.
    fn loss(&mut self, data: &Examples, chunk: &[&Example], device: &Device) -> Result<Tensor> {
        let batch = self.batch(data, chunk, true, device)?;
        match self {
            Net::Fused { model, .. } => Ok(model.loss(&batch)?),
            Net::Zero { seg, .. } => {
                let labels: Vec<Vec<u8>> = chunk
                    .iter()
                    .map(|e| data.views[e.view].labels.clone())
                    .collect();
                Ok(seg.loss(&batch, &labels_tensor(&labels, device)?)?)
            }
        }
    }

    /// Per-point probabilities [B][N] of being in the instructed part (Zero-grounding:
    /// (cosine + 1) / 2, so 0.5 is cosine 0).
    fn probabilities(
        &mut self,
        data: &Examples,
        chunk: &[&Example],
        device: &Device,
    ) -> Result<Vec<Vec<f32>>> {
        let batch = self.batch(data, chunk, false, device)?;
        let p = match self {
            Net::Fused { model, .. } => candle_nn::ops::sigmoid(&model.forward(&batch)?)?,
            Net::Zero { seg, zero, .. } => {
                ((zero.cosine(&seg.point_features(&batch)?, &batch.sentence_embedding)? + 1.0)?
                    * 0.5)?
            }
        };
        Ok(p.to_vec2::<f32>()?)
    }

    /// The probability above which a point is grounded.
    fn threshold(&self) -> f32 {
        match self {
            Net::Fused { .. } => 0.5,
            Net::Zero { zero, .. } => (zero.threshold + 1.0) * 0.5,
        }
    }
}

/// Something that predicts masks for a chunk of examples.
pub trait Grounder {
    fn predict(
        &mut self,
        data: &Examples,
        chunk: &[&Example],
        device: &Device,
    ) -> Result<Vec<Vec<bool>>>;
}

impl Grounder for Net {
    fn predict(
        &mut self,
        data: &Examples,
        chunk: &[&Example],
        device: &Device,
    ) -> Result<Vec<Vec<bool>>> {
        let t = self.threshold();
        Ok(self
            .probabilities(data, chunk, device)?
            .into_iter()
            .map(|row| row.into_iter().map(|p| p > t).collect())
            .collect())
    }
}

/// The paper's four metrics of a grounder over some examples.
pub fn evaluate_refs(
    grounder: &mut dyn Grounder,
    data: &Examples,
    examples: &[&Example],
    batch_size: usize,
    device: &Device,
) -> Result<MetricsReport> {
    let mut metrics = GroundingMetrics::new();
    for chunk in examples.chunks(batch_size.max(1)) {
        let predicted = grounder.predict(data, chunk, device)?;
        for (e, p) in chunk.iter().zip(predicted) {
            let view = &data.views[e.view];
            metrics.add(&p, &data.mask(e), &e.part_name, &view.category)?;
        }
    }
    Ok(metrics.report()?)
}

fn fresh_record(p: &GroundingParams, seed: u64, encoder_dir: &Path) -> Result<TrainingRecord> {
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
        batch_norm: p.batch_norm,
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

    let resumed = if req
        .out
        .join(langshape_grounding::checkpoint::META_FILE)
        .exists()
    {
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
        if let Some(key) = saved.differing_setting(&record) {
            bail!(
                "{}: the checkpoint was trained with another `{key}`; use another --out or the same settings",
                req.out.display()
            );
        }
        Some((meta, saved))
    } else {
        None
    };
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
        val_subset.len()
    );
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
        let mut loss_sum = 0.0f64;
        let mut batches = 0u32;
        for chunk in order.chunks(p.batch_size) {
            let loss = net.loss(&train_data, chunk, &device)?;
            optimizer.backward_step(&loss)?;
            let loss = loss.to_scalar::<f32>()?;
            loss_sum += f64::from(loss);
            batches += 1;
            step += 1;
            bar.inc(chunk.len() as u64);
            bar.set_message(format!("loss {loss:.4}"));
        }
        bar.finish_and_clear();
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
        let mean_loss = loss_sum / f64::from(batches.max(1));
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
            save_checkpoint(
                net.model(),
                None,
                &req.out.join(BEST_DIR),
                CheckpointInfo {
                    dataset_fingerprint: &fingerprint,
                    epoch: epoch + 1,
                    step,
                    training: serde_json::to_value(&record)?,
                },
            )?;
        }
        save_checkpoint(
            net.model(),
            Some(&optimizer),
            &req.out,
            CheckpointInfo {
                dataset_fingerprint: &fingerprint,
                epoch: epoch + 1,
                step,
                training: serde_json::to_value(&record)?,
            },
        )?;
    }
    Ok(TrainSummary {
        record,
        report: best_report,
        best_dir: model_dir(&req.out),
    })
}

/// A trained model loaded for evaluation or inference.
pub struct LoadedModel {
    pub record: TrainingRecord,
    pub meta: CheckpointMeta,
    pub dir: PathBuf,
    net: Net,
}

impl LoadedModel {
    /// Loads the model a training folder selected (`best/` when present).
    pub fn load(dir: &Path, encoder: Option<&Path>, device: &Device) -> Result<Self> {
        let dir = model_dir(dir);
        let meta =
            read_meta(&dir).with_context(|| format!("loading the model in {}", dir.display()))?;
        let record: TrainingRecord = serde_json::from_value(meta.training.clone())
            .with_context(|| format!("{}: checkpoint.json `training`", dir.display()))?;
        let enc_dir = encoder_dir(encoder)?;
        let net = Net::build(
            &record,
            meta.config.num_points,
            &enc_dir,
            Some((&dir, &meta)),
            device,
        )?;
        Ok(Self {
            record,
            meta,
            dir,
            net,
        })
    }

    pub fn num_points(&self) -> usize {
        self.meta.config.num_points
    }

    /// The probability above which a point counts as grounded.
    pub fn threshold(&self) -> f32 {
        self.net.threshold()
    }

    /// Per-point probabilities for one cloud of exactly `num_points()` unit-sphere points.
    pub fn probabilities(
        &mut self,
        cloud: &[[f32; 3]],
        query: &str,
        device: &Device,
    ) -> Result<Vec<f32>> {
        let data = Examples {
            views: vec![View {
                object_id: String::new(),
                category: String::new(),
                observation: 0,
                points: cloud.to_vec(),
                labels: vec![0; cloud.len()],
            }],
            examples: vec![Example {
                view: 0,
                part_label: 0,
                part_name: String::new(),
                sentence: query.to_owned(),
                mode: String::new(),
            }],
        };
        let refs: Vec<&Example> = data.examples.iter().collect();
        let p = self.net.probabilities(&data, &refs, device)?;
        p.into_iter()
            .next()
            .context("the network returned no cloud for one input")
    }
}

impl Grounder for LoadedModel {
    fn predict(
        &mut self,
        data: &Examples,
        chunk: &[&Example],
        device: &Device,
    ) -> Result<Vec<Vec<bool>>> {
        self.net.predict(data, chunk, device)
    }
}

/// Command-line overrides of the `[grounding]` section.
#[derive(Debug, Default, Clone)]
pub struct TrainOverrides {
    pub method: Option<String>,
    pub split_mode: Option<String>,
    pub modes: Option<Vec<String>>,
    pub compositional: Option<String>,
    pub compositional_train: Option<String>,
    pub input: Option<String>,
    pub epochs: Option<u32>,
    pub batch_size: Option<usize>,
    pub learning_rate: Option<f64>,
    pub seed: Option<u64>,
    pub max_examples: Option<usize>,
    pub val_max_examples: Option<usize>,
    pub encoder: Option<PathBuf>,
}

impl TrainOverrides {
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

/// A downstream command's INPUT: a build folder (its recorded manifest; `data` defaults to
/// it) or a manifest (the build folder is `data`, default `build/<build.name>`).
pub fn manifest_and_data(
    input: &Path,
    data: Option<PathBuf>,
) -> Result<(crate::manifest::Manifest, PathBuf)> {
    if input.is_dir() {
        let dir = crate::engine::layout::BuildDir::new(input);
        let manifest = crate::engine::executor::read_manifest_copy(&dir)
            .with_context(|| format!("{}: not a build folder", input.display()))?;
        Ok((manifest, data.unwrap_or_else(|| input.to_path_buf())))
    } else {
        let manifest = crate::manifest::Manifest::load(input)?;
        let data = data.unwrap_or_else(|| Path::new("build").join(&manifest.build.name));
        Ok((manifest, data))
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
        build_seed: manifest.build.seed,
        device,
    })
}
