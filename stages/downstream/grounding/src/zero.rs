//! Zero-grounding, the paper's untrained-fusion baseline: per point, the cosine between the
//! point feature of a part-segmentation-pretrained PointNet++ and the frozen sentence
//! embedding decides whether the point is grounded.
//!
//! * [`SegModel`] / [`SegTrainer`]: the grounding model's PointNet++ encoder with a per-point
//!   linear head to the dataset's part labels, trained with softmax cross-entropy and Adam;
//!   [`save_seg_model`] / [`load_seg_model`] persist it.
//! * [`ZeroGrounding`]: the frozen sentence embedding (e.g. 384-d MiniLM) and the 128-d point
//!   features live in different spaces and the paper trains nothing to align them, so the
//!   embedding is mapped to the point-feature width by a fixed seeded Gaussian random
//!   projection (Johnson-Lindenstrauss: it keeps the geometry of the sentence space, and adds
//!   no learned alignment). This projection is our reading of the paper, which does not say
//!   how the widths were matched.

use std::path::Path;

use candle_core::{D, DType, Device, Module, Tensor};
use candle_nn::{Linear, VarBuilder, VarMap};
use langshape_geometry::Rng;
use serde::{Deserialize, Serialize};

use crate::{GroundingBatch, GroundingConfig, GroundingError, GroundingModel, seeded_init};

/// The dataset's global ShapeNet-part label count.
pub const SHAPENET_PART_CLASSES: usize = 50;

/// Version of the segmentation model's layout; [`load_seg_model`] refuses any other.
pub const SEG_VERSION: u32 = 1;
/// The segmentation model's weights file.
pub const SEG_WEIGHTS_FILE: &str = "seg_model.safetensors";
/// The segmentation model's JSON ([`SegMeta`]).
pub const SEG_META_FILE: &str = "seg_model.json";

/// A part-segmentation network: the grounding model's point encoder plus `seg_head`.
///
/// It wraps a whole [`GroundingModel`] so the encoder is the very same code (and variable
/// names) as LangPartGPD's; the text and fusion variables exist in its map but take no part in
/// the loss, so they get no gradient and stay at their seeded values.
pub struct SegModel {
    /// The wrapped grounding model, whose point encoder the segmentation uses.
    pub grounding: GroundingModel,
    seg_head: Linear,
    num_classes: usize,
}

impl SegModel {
    /// A freshly initialised model: every variable, `seg_head` included, seeded from
    /// `config.seed`. Labels are `0..num_classes` (at most 256, they are u8).
    pub fn new(
        config: GroundingConfig,
        num_classes: usize,
        device: &Device,
    ) -> Result<Self, GroundingError> {
        if num_classes == 0 || num_classes > 256 {
            return Err(GroundingError::Config(format!(
                "{num_classes} part classes: want 1..=256 (labels are u8)"
            )));
        }
        let seed = config.seed;
        let grounding = GroundingModel::new(config, device)?;
        let vb = VarBuilder::from_varmap(&grounding.varmap, DType::F32, device);
        let width = grounding.config.point_feature_dim()?;
        let seg_head = candle_nn::linear(width, num_classes, vb.pp("seg_head"))?;
        // re-seed the whole map: the new head must not be left at candle's unseeded init
        seeded_init(&grounding.varmap, seed, device)?;
        Ok(Self {
            grounding,
            seg_head,
            num_classes,
        })
    }

    /// The wrapped model's configuration.
    pub fn config(&self) -> &GroundingConfig {
        &self.grounding.config
    }

    /// Part classes of the head (labels `0..num_classes`).
    pub fn num_classes(&self) -> usize {
        self.num_classes
    }

    /// Every variable, the head's included.
    pub fn varmap(&self) -> &VarMap {
        &self.grounding.varmap
    }

    /// Per-point features [B, N, point_feature_dim] (what Zero-grounding compares).
    pub fn point_features(&self, batch: &GroundingBatch) -> Result<Tensor, GroundingError> {
        self.grounding.point_features(batch)
    }

    /// Per-point class logits [B, N, num_classes] at inference.
    pub fn logits(&self, batch: &GroundingBatch) -> Result<Tensor, GroundingError> {
        self.logits_t(batch, false)
    }

    fn logits_t(&self, batch: &GroundingBatch, train: bool) -> Result<Tensor, GroundingError> {
        Ok(self
            .seg_head
            .forward(&self.grounding.point_features_t(batch, train)?)?)
    }

    /// Mean softmax cross-entropy against `labels` [B, N] u32 (see [`labels_tensor`]), in
    /// training mode.
    pub fn loss(&self, batch: &GroundingBatch, labels: &Tensor) -> Result<Tensor, GroundingError> {
        let logits = self.logits_t(batch, true)?;
        let (b, n, k) = logits.dims3()?;
        if labels.dims() != [b, n] {
            return Err(GroundingError::Shape(format!(
                "labels {:?} for a batch of {b} clouds of {n} points",
                labels.dims()
            )));
        }
        let labels = labels.to_dtype(DType::U32)?.flatten_all()?;
        Ok(candle_nn::loss::cross_entropy(
            &logits.reshape((b * n, k))?,
            &labels,
        )?)
    }

    /// The arg-max label of every point, per cloud.
    pub fn predict_labels(&self, batch: &GroundingBatch) -> Result<Vec<Vec<u8>>, GroundingError> {
        let best = self.logits(batch)?.argmax(D::Minus1)?.to_vec2::<u32>()?;
        // num_classes <= 256, so every arg-max fits a u8
        Ok(best
            .into_iter()
            .map(|row| row.into_iter().map(|c| c.min(255) as u8).collect())
            .collect())
    }
}

/// Per-point u8 labels (one Vec per cloud, all of the same length) as the [B, N] u32 tensor
/// [`SegModel::loss`] takes.
pub fn labels_tensor(labels: &[Vec<u8>], device: &Device) -> Result<Tensor, GroundingError> {
    let n = labels.first().map_or(0, Vec::len);
    if labels.is_empty() || n == 0 || labels.iter().any(|l| l.len() != n) {
        return Err(GroundingError::Shape(format!(
            "labels for {} clouds of lengths {:?}: want one equal-length row per cloud",
            labels.len(),
            labels.iter().map(Vec::len).collect::<Vec<_>>()
        )));
    }
    let flat: Vec<u32> = labels.iter().flatten().map(|&l| u32::from(l)).collect();
    Ok(Tensor::from_vec(flat, (labels.len(), n), device)?)
}

/// Adam (the crate's, with checkpointable moments) over the segmentation model.
pub struct SegTrainer {
    /// The model being trained.
    pub model: SegModel,
    /// Adam over every variable of the model's map.
    pub optimizer: langshape_nn::Adam,
}

impl SegTrainer {
    /// Adam with PyTorch's betas and eps at `learning_rate`, over every variable (`seg_head`
    /// included).
    pub fn new(model: SegModel, learning_rate: f64) -> Result<Self, GroundingError> {
        // sorted_vars reads the shared map, so seg_head is included
        let optimizer = langshape_nn::Adam::new(
            model.grounding.sorted_vars()?,
            langshape_nn::AdamParams::with_learning_rate(learning_rate),
        )?;
        Ok(Self { model, optimizer })
    }

    /// One optimiser step; returns the loss before the step.
    pub fn step(&mut self, batch: &GroundingBatch, labels: &Tensor) -> Result<f32, GroundingError> {
        let loss = self.model.loss(batch, labels)?;
        self.optimizer.backward_step(&loss)?;
        Ok(loss.to_scalar::<f32>()?)
    }
}

/// What `seg_model.json` records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegMeta {
    /// [`SEG_VERSION`] when written
    pub seg_version: u32,
    /// the network without its head, to rebuild it
    pub config: GroundingConfig,
    /// part classes of the head
    pub num_classes: usize,
    /// the caller's digest of the training data
    pub dataset_fingerprint: String,
    /// epochs and optimiser steps completed
    pub epoch: u32,
    /// optimiser steps completed
    pub step: u64,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> GroundingError + '_ {
    move |source| GroundingError::Io {
        path: path.to_owned(),
        source,
    }
}

/// Writes `dir/seg_model.safetensors` (every variable by name) and `dir/seg_model.json`
/// ([`SegMeta`]), creating `dir`. Each goes to a temporary name and is renamed, JSON last, so a
/// reader that finds the JSON finds the weights it describes and a killed save leaves the
/// previous pair readable. The file names differ from the grounding checkpoint's, so both can
/// share a folder.
pub fn save_seg_model(
    model: &SegModel,
    dir: &Path,
    dataset_fingerprint: &str,
    epoch: u32,
    step: u64,
) -> Result<SegMeta, GroundingError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let meta = SegMeta {
        seg_version: SEG_VERSION,
        config: model.config().clone(),
        num_classes: model.num_classes,
        dataset_fingerprint: dataset_fingerprint.to_owned(),
        epoch,
        step,
    };
    let weights = dir.join(SEG_WEIGHTS_FILE);
    let weights_tmp = dir.join(format!(".{SEG_WEIGHTS_FILE}.tmp-{}", std::process::id()));
    model.varmap().save(&weights_tmp)?;
    std::fs::rename(&weights_tmp, &weights).map_err(io(&weights))?;
    let meta_path = dir.join(SEG_META_FILE);
    let meta_tmp = dir.join(format!(".{SEG_META_FILE}.tmp-{}", std::process::id()));
    let text = serde_json::to_string_pretty(&meta).map_err(|source| GroundingError::Json {
        path: meta_path.clone(),
        source,
    })?;
    std::fs::write(&meta_tmp, text + "\n").map_err(io(&meta_tmp))?;
    std::fs::rename(&meta_tmp, &meta_path).map_err(io(&meta_path))?;
    Ok(meta)
}

/// Rebuilds the model [`save_seg_model`] wrote into `dir` and loads its weights.
pub fn load_seg_model(dir: &Path, device: &Device) -> Result<(SegModel, SegMeta), GroundingError> {
    let meta_path = dir.join(SEG_META_FILE);
    let text = std::fs::read_to_string(&meta_path).map_err(io(&meta_path))?;
    let meta: SegMeta = serde_json::from_str(&text).map_err(|source| GroundingError::Json {
        path: meta_path.clone(),
        source,
    })?;
    if meta.seg_version != SEG_VERSION {
        return Err(GroundingError::Config(format!(
            "{}: segmentation model version {} (this build reads {SEG_VERSION}); retrain it",
            meta_path.display(),
            meta.seg_version
        )));
    }
    let mut model = SegModel::new(meta.config.clone(), meta.num_classes, device)?;
    // VarMap::load fails on a variable the file lacks, so another architecture cannot load
    // half its weights silently
    let weights = dir.join(SEG_WEIGHTS_FILE);
    model.grounding.varmap.load(&weights).map_err(|e| {
        GroundingError::Config(format!(
            "{}: {e} (the weights do not match {}; save the pair again)",
            weights.display(),
            meta_path.display()
        ))
    })?;
    Ok((model, meta))
}

/// Zero-grounding (see the module note): `cosine(point feature, sentence embedding @
/// projection) > threshold` per point.
#[derive(Debug, Clone)]
pub struct ZeroGrounding {
    /// [text_embedding_dim, point_feature_dim], entries N(0, 1 / point_feature_dim)
    pub projection: Tensor,
    /// cosine above which a point is grounded (default 0)
    pub threshold: f32,
}

impl ZeroGrounding {
    /// The seed [`Self::for_seg_model`] uses when the caller has no reason to pick another.
    pub const DEFAULT_SEED: u64 = 2026;

    /// A seeded Gaussian projection from `text_dim` to `point_dim`, threshold 0. The same
    /// seed gives the same projection on any machine (our generator, row-major order).
    pub fn new(
        text_dim: usize,
        point_dim: usize,
        seed: u64,
        device: &Device,
    ) -> Result<Self, GroundingError> {
        if text_dim == 0 || point_dim == 0 {
            return Err(GroundingError::Config(format!(
                "projection {text_dim} -> {point_dim}: both widths must be positive"
            )));
        }
        let mut rng = Rng::from_u64(seed);
        // the 1/sqrt(k) scale keeps norms (JL); cosine would not care, but logs of it do
        let scale = 1.0 / (point_dim as f64).sqrt();
        let values: Vec<f32> = (0..text_dim * point_dim)
            .map(|_| (rng.normal() * scale) as f32)
            .collect();
        Ok(Self {
            projection: Tensor::from_vec(values, (text_dim, point_dim), device)?,
            threshold: 0.0,
        })
    }

    /// The projection for a segmentation model's widths (its config's
    /// `text_embedding_dim` to its point-feature width).
    pub fn for_seg_model(seg: &SegModel, seed: u64) -> Result<Self, GroundingError> {
        let config = seg.config();
        Self::new(
            config.text_embedding_dim,
            config.point_feature_dim()?,
            seed,
            seg.grounding.device(),
        )
    }

    /// Cosine [B, N] between `point_features` [B, N, C] and the projected
    /// `sentence_embedding` [B, T]. A zero vector has cosine 0 with everything.
    pub fn cosine(
        &self,
        point_features: &Tensor,
        sentence_embedding: &Tensor,
    ) -> Result<Tensor, GroundingError> {
        let (b, _, c) = point_features.dims3()?;
        let (t, k) = self.projection.dims2()?;
        if sentence_embedding.dims() != [b, t] || c != k {
            return Err(GroundingError::Shape(format!(
                "point features {:?}, sentence embedding {:?}, projection {t} -> {k}",
                point_features.dims(),
                sentence_embedding.dims()
            )));
        }
        let sentence = unit_rows(&sentence_embedding.matmul(&self.projection)?)?; // [B, C]
        let points = unit_rows(point_features)?; // [B, N, C]
        Ok(points
            .broadcast_mul(&sentence.unsqueeze(1)?)?
            .sum(D::Minus1)?)
    }

    /// Grounded masks per cloud for a batch whose `sentence_embedding` is the frozen
    /// encoder's output.
    pub fn predict(
        &self,
        seg: &SegModel,
        batch: &GroundingBatch,
    ) -> Result<Vec<Vec<bool>>, GroundingError> {
        let cosine = self
            .cosine(&seg.point_features(batch)?, &batch.sentence_embedding)?
            .to_vec2::<f32>()?;
        Ok(cosine
            .into_iter()
            .map(|row| row.into_iter().map(|c| c > self.threshold).collect())
            .collect())
    }
}

/// Each vector along the last dim scaled to unit length (zero vectors stay zero).
fn unit_rows(x: &Tensor) -> Result<Tensor, GroundingError> {
    let norm = x
        .sqr()?
        .sum_keepdim(D::Minus1)?
        .sqrt()?
        .clamp(1e-12f32, f32::MAX)?;
    Ok(x.broadcast_div(&norm)?)
}

/// Small configs and fixed batches shared by this crate's baseline tests.
#[cfg(test)]
pub(crate) mod test_batches {
    use super::*;
    use crate::{FpConfig, PointHierarchy, SaConfig};

    /// Runs in well under a second on CPU.
    pub(crate) fn tiny_config(text_embedding_dim: usize) -> GroundingConfig {
        GroundingConfig {
            num_points: 256,
            sa: vec![
                SaConfig {
                    npoint: Some(64),
                    radius: 0.3,
                    nsample: 8,
                    mlp: vec![16, 32],
                },
                SaConfig {
                    npoint: None,
                    radius: 0.0,
                    nsample: 0,
                    mlp: vec![64],
                },
            ],
            fp: vec![FpConfig { mlp: vec![32] }, FpConfig { mlp: vec![32, 32] }],
            text_embedding_dim,
            text_hidden_dim: 32,
            sentence_feature_dim: 16,
            fusion_mlp: vec![32],
            seed: 7,
            batch_norm: false,
        }
    }

    /// `clouds` random slabs in the unit sphere, with the instructed-part mask "x > 0" for
    /// even clouds and "x < 0" for odd ones, and one-hot sentence embeddings (slot 0 or 1)
    /// saying which; returns the batch and the coordinates.
    pub(crate) fn half_space_batch(
        config: &GroundingConfig,
        clouds: usize,
        seed: u64,
    ) -> (GroundingBatch, Vec<Vec<[f32; 3]>>) {
        let mut rng = Rng::from_u64(seed);
        let (mut hier, mut masks, mut sentences, mut coords) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for b in 0..clouds {
            let cloud = crate::model::tests::blob_cloud(&mut rng, config.num_points);
            let positive = b.is_multiple_of(2);
            masks.push(cloud.iter().map(|p| (p[0] > 0.0) == positive).collect());
            hier.push(PointHierarchy::build(&cloud, config).unwrap());
            let mut e = vec![0.0f32; config.text_embedding_dim];
            e[usize::from(!positive)] = 1.0;
            sentences.push(e);
            coords.push(cloud);
        }
        let batch =
            GroundingBatch::new(config, &hier, &sentences, Some(&masks), &Device::Cpu).unwrap();
        (batch, coords)
    }
}

#[cfg(test)]
mod tests {
    use super::test_batches::{half_space_batch, tiny_config};
    use super::*;

    /// Global-style labels (not 0 / 1) for the two sides of the x = 0 plane.
    fn plane_labels(coords: &[Vec<[f32; 3]>]) -> Vec<Vec<u8>> {
        coords
            .iter()
            .map(|c| c.iter().map(|p| if p[0] > 0.0 { 12 } else { 37 }).collect())
            .collect()
    }

    fn accuracy(pred: &[Vec<u8>], truth: &[Vec<u8>]) -> f64 {
        let hits: usize = pred
            .iter()
            .zip(truth)
            .map(|(p, t)| p.iter().zip(t).filter(|(a, b)| a == b).count())
            .sum();
        hits as f64 / truth.iter().map(Vec::len).sum::<usize>() as f64
    }

    #[test]
    fn seg_loss_falls_on_a_fixed_batch() {
        let config = tiny_config(8);
        let (batch, coords) = half_space_batch(&config, 4, 11);
        let truth = plane_labels(&coords);
        let labels = labels_tensor(&truth, &Device::Cpu).unwrap();
        let model = SegModel::new(config, SHAPENET_PART_CLASSES, &Device::Cpu).unwrap();
        assert_eq!(model.logits(&batch).unwrap().dims(), &[4, 256, 50]);
        let mut trainer = SegTrainer::new(model, 3e-3).unwrap();
        let first = trainer.step(&batch, &labels).unwrap();
        // 50 classes start near ln(50)
        assert!((first - 50f32.ln()).abs() < 2.0, "first loss {first}");
        let mut last = first;
        for _ in 0..40 {
            last = trainer.step(&batch, &labels).unwrap();
        }
        assert!(last < 0.3 * first, "loss {first} -> {last}");
        let pred = trainer.model.predict_labels(&batch).unwrap();
        assert!(accuracy(&pred, &truth) > 0.9, "{}", accuracy(&pred, &truth));
        // wrong label shape and out-of-range class counts are errors
        let short = labels_tensor(&truth[..2], &Device::Cpu).unwrap();
        assert!(trainer.model.loss(&batch, &short).is_err());
        assert!(SegModel::new(tiny_config(8), 0, &Device::Cpu).is_err());
        assert!(SegModel::new(tiny_config(8), 257, &Device::Cpu).is_err());
        assert!(labels_tensor(&[vec![1, 2], vec![3]], &Device::Cpu).is_err());
    }

    #[test]
    fn seg_save_load_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let config = tiny_config(8);
        let (batch, coords) = half_space_batch(&config, 2, 5);
        let labels = labels_tensor(&plane_labels(&coords), &Device::Cpu).unwrap();
        let mut trainer =
            SegTrainer::new(SegModel::new(config, 50, &Device::Cpu).unwrap(), 3e-3).unwrap();
        // trained off its seeded init, so a load that re-seeded would not pass
        for _ in 0..5 {
            trainer.step(&batch, &labels).unwrap();
        }
        let saved = save_seg_model(&trainer.model, dir.path(), "sha256:abc", 1, 5).unwrap();
        let (loaded, meta) = load_seg_model(dir.path(), &Device::Cpu).unwrap();
        assert_eq!(meta, saved);
        assert_eq!((meta.num_classes, meta.epoch, meta.step), (50, 1, 5));
        let logits = |m: &SegModel| {
            m.logits(&batch)
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap()
        };
        assert_eq!(logits(&loaded), logits(&trainer.model));
        assert_eq!(
            loaded.predict_labels(&batch).unwrap(),
            trainer.model.predict_labels(&batch).unwrap()
        );
        let fresh = SegModel::new(tiny_config(8), 50, &Device::Cpu).unwrap();
        assert_ne!(logits(&fresh), logits(&loaded));
        // no temporary files left beside the pair
        let mut names: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, vec![SEG_META_FILE, SEG_WEIGHTS_FILE]);
        // a pair for another class count does not load half its weights
        let other = dir.path().join("other");
        save_seg_model(&fresh, &other, "x", 0, 0).unwrap();
        let text = std::fs::read_to_string(other.join(SEG_META_FILE)).unwrap();
        std::fs::write(
            other.join(SEG_META_FILE),
            text.replace("\"num_classes\": 50", "\"num_classes\": 7"),
        )
        .unwrap();
        assert!(load_seg_model(&other, &Device::Cpu).is_err());
        assert!(load_seg_model(&dir.path().join("missing"), &Device::Cpu).is_err());
    }

    #[test]
    fn zero_grounding_cosine_on_hand_made_features() {
        let dev = Device::Cpu;
        // 3-d sentence space, 2-d point features; the projection keeps x, drops z, flips y
        let zero = ZeroGrounding {
            projection: Tensor::new(&[[1.0f32, 0.0], [0.0, -1.0], [0.0, 0.0]], &dev).unwrap(),
            threshold: 0.0,
        };
        let points = Tensor::new(
            &[
                [
                    [1.0f32, 0.0],
                    [0.0, 1.0],
                    [-1.0, 0.1],
                    [0.5, 0.5],
                    [0.0, 0.0],
                ],
                [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.1], [0.5, 0.5], [3.0, -2.0]],
            ],
            &dev,
        )
        .unwrap();
        // cloud 0: sentence along +x (z ignored); cloud 1: along -y in sentence space = +y
        let sentences = Tensor::new(&[[2.0f32, 0.0, 9.0], [0.0, -1.0, 0.0]], &dev).unwrap();
        let cos = zero
            .cosine(&points, &sentences)
            .unwrap()
            .to_vec2::<f32>()
            .unwrap();
        let half = std::f32::consts::FRAC_1_SQRT_2;
        let expect = [
            [1.0, 0.0, -1.0 / 1.01f32.sqrt(), half, 0.0],
            [0.0, 1.0, 0.1 / 1.01f32.sqrt(), half, -2.0 / 13f32.sqrt()],
        ];
        for (row, want) in cos.iter().zip(expect) {
            for (got, want) in row.iter().zip(want) {
                assert!((got - want).abs() < 1e-5, "{row:?} vs {want}");
            }
        }
        let mask = |threshold: f32| -> Vec<Vec<bool>> {
            let z = ZeroGrounding {
                threshold,
                ..zero.clone()
            };
            z.cosine(&points, &sentences)
                .unwrap()
                .to_vec2::<f32>()
                .unwrap()
                .into_iter()
                .map(|r| r.into_iter().map(|c| c > z.threshold).collect())
                .collect()
        };
        assert_eq!(
            mask(0.0),
            vec![
                vec![true, false, false, true, false],
                vec![false, true, true, true, false]
            ]
        );
        assert_eq!(mask(0.8)[1], vec![false, true, false, false, false]);
        // mismatched widths are an error
        assert!(
            zero.cosine(&points, &Tensor::zeros((2, 4), DType::F32, &dev).unwrap())
                .is_err()
        );
    }

    #[test]
    fn zero_grounding_predicts_through_the_seg_encoder() {
        let config = tiny_config(8);
        let (batch, _) = half_space_batch(&config, 2, 3);
        let seg = SegModel::new(config, 50, &Device::Cpu).unwrap();
        let zero = ZeroGrounding::for_seg_model(&seg, ZeroGrounding::DEFAULT_SEED).unwrap();
        assert_eq!(zero.projection.dims(), &[8, 32]);
        let masks = zero.predict(&seg, &batch).unwrap();
        assert_eq!((masks.len(), masks[0].len()), (2, 256));
        // predict is the thresholded cosine of the encoder's features
        let cos = zero
            .cosine(
                &seg.point_features(&batch).unwrap(),
                &batch.sentence_embedding,
            )
            .unwrap()
            .to_vec2::<f32>()
            .unwrap();
        let expect: Vec<Vec<bool>> = cos
            .iter()
            .map(|r| r.iter().map(|&c| c > 0.0).collect())
            .collect();
        assert_eq!(masks, expect);
        assert!(cos.iter().flatten().all(|c| c.abs() <= 1.0 + 1e-5));
    }

    #[test]
    fn projection_is_deterministic_for_a_seed() {
        let p = |seed: u64| {
            ZeroGrounding::new(384, 128, seed, &Device::Cpu)
                .unwrap()
                .projection
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap()
        };
        let a = p(9);
        assert_eq!(a, p(9));
        assert_ne!(a, p(10));
        // N(0, 1/128): mean ~0, variance ~1/128 over 49,152 entries
        let n = a.len() as f64;
        let mean = a.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
        let var = a
            .iter()
            .map(|&v| (f64::from(v) - mean).powi(2))
            .sum::<f64>()
            / n;
        assert!(mean.abs() < 0.003, "mean {mean}");
        assert!((var * 128.0 - 1.0).abs() < 0.05, "variance {var}");
        assert!(ZeroGrounding::new(0, 128, 1, &Device::Cpu).is_err());
    }

    /// Not a check: prints the training step time the brief asks for. Run with
    /// `cargo test --release -p langshape-grounding seg_step_speed -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn seg_step_speed() {
        let config = GroundingConfig::paper_2048(384);
        let (batch, coords) = half_space_batch(&config, 8, 1);
        let labels = labels_tensor(&plane_labels(&coords), &Device::Cpu).unwrap();
        let mut trainer =
            SegTrainer::new(SegModel::new(config, 50, &Device::Cpu).unwrap(), 1e-3).unwrap();
        trainer.step(&batch, &labels).unwrap();
        let steps = 5;
        let start = std::time::Instant::now();
        for _ in 0..steps {
            trainer.step(&batch, &labels).unwrap();
        }
        let step_s = start.elapsed().as_secs_f64() / f64::from(steps);
        let start = std::time::Instant::now();
        trainer.model.predict_labels(&batch).unwrap();
        let forward_s = start.elapsed().as_secs_f64();
        // LangPartGPD's step on the same batch, for scale
        let mut grounding = crate::Trainer::new(
            GroundingModel::new(GroundingConfig::paper_2048(384), &Device::Cpu).unwrap(),
            1e-3,
        )
        .unwrap();
        grounding.step(&batch).unwrap();
        let start = std::time::Instant::now();
        for _ in 0..steps {
            grounding.step(&batch).unwrap();
        }
        let grounding_s = start.elapsed().as_secs_f64() / f64::from(steps);
        println!(
            "batch 8 x 2048 points, paper_2048(384), {} threads: seg {step_s:.3} s per training \
             step, {forward_s:.3} s per forward; LangPartGPD {grounding_s:.3} s per step",
            candle_core::utils::get_num_threads()
        );
    }
}
