//! One network over the three grounding methods (LangPartGPD, Scratch-grounding, Zero-grounding):
//! text side, forward, training step, prediction, checkpoints.

use crate::grounding::Example;
use crate::grounding::Examples;
use crate::grounding::TrainingRecord;
use crate::input::load_encoder;
use anyhow::Context;
use anyhow::Result;
use candle_core::Device;
use candle_core::Tensor;
use langshape_grounding::CheckpointMeta;
use langshape_grounding::GroundingBatch;
use langshape_grounding::GroundingConfig;
use langshape_grounding::GroundingMetrics;
use langshape_grounding::GroundingModel;
use langshape_grounding::Method;
use langshape_grounding::MetricsReport;
use langshape_grounding::PointHierarchy;
use langshape_grounding::ScratchTextEncoder;
use langshape_grounding::ScratchTokenizer;
use langshape_grounding::SegModel;
use langshape_grounding::SentenceEncoder;
use langshape_grounding::ZeroGrounding;
use langshape_grounding::labels_tensor;
use rayon::prelude::*;
use std::path::Path;

/// The text side of a network: frozen sentence embeddings (cached by text) or, for
/// Scratch-grounding, token ids for the Transformer trained with the rest.
pub(crate) enum TextSide {
    Frozen(SentenceEncoder),
    Scratch {
        tokenizer: ScratchTokenizer,
        encoder: ScratchTextEncoder,
    },
}

/// One of the three grounding networks, with what it needs to turn examples into batches.
pub(crate) enum Net {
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
    pub(crate) fn build(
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
                // One class per part label the dataset knows: ShapeNet-part's 50 and any the
                // source declared (the dataset is open, so its categories are installed).
                let seg = SegModel::new(config, langshape_schema::num_labels(), device)?;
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
    pub(crate) fn model(&self) -> &GroundingModel {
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

    pub(crate) fn precompute(&mut self, sentences: &[&str]) -> Result<()> {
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
    pub(crate) fn loss(
        &mut self,
        data: &Examples,
        chunk: &[&Example],
        device: &Device,
    ) -> Result<Tensor> {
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
    pub(crate) fn probabilities(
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
    pub(crate) fn threshold(&self) -> f32 {
        match self {
            Net::Fused { .. } => 0.5,
            Net::Zero { zero, .. } => (zero.threshold + 1.0) * 0.5,
        }
    }
}

/// Something that predicts masks for a chunk of examples.
pub trait Grounder {
    /// Predicts the grounded mask of each example of `chunk` (one `bool` per point of its view).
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
