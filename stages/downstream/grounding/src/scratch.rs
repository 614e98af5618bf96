//! Scratch-grounding's text encoder (the paper's baseline that trains "a Transformer encoder
//! from scratch instead of BERT"): token embedding + sinusoidal positions, pre-LN encoder
//! layers with key-padding-masked self-attention, masked mean pooling to `[B, d_model]`, plus
//! the tokenizer wrapper that turns sentences into padded id / mask tensors.
//!
//! The paper used PyTorch's `word_language_model` example (6 encoder layers). We follow it in
//! the sinusoidal position table (fixed, so it needs no seeding and no rows are left
//! untrained for lengths rare in the data) and ReLU feed-forward, and depart from it in two
//! places, both for training from scratch with the paper's Adam at lr 1e-3 and no warm-up:
//! layers are pre-LN with a final LayerNorm (post-LN stacks of six layers tend to diverge
//! without a warm-up schedule), and there is no dropout (candle's CPU generator cannot be
//! seeded, and the same seed must give the same weights).
//!
//! The encoder's variables live in a caller-given [`VarBuilder`] prefix, so they sit in the
//! same `VarMap` as the rest of the grounding model and one optimiser trains them all.
//! Attention, LayerNorm and softmax are composed from differentiable tensor ops here because
//! candle-nn's fused `layer_norm` and `softmax_last_dim` have no backward pass.

use std::path::Path;

use candle_core::{D, DType, Device, Module, Tensor};
use candle_nn::{Linear, VarBuilder, VarMap};
use serde::{Deserialize, Serialize};
use tokenizers::Tokenizer;

use crate::{GroundingError, seeded_init};

/// Added to the attention score of a padded key: `exp` of it underflows to exactly 0 in f32,
/// so real tokens never see pad tokens and the pooled output does not depend on the padding.
const MASKED_SCORE: f64 = -1e9;
const LAYER_NORM_EPS: f64 = 1e-5;

/// The encoder's shape, serialised beside a checkpoint so it can be rebuilt.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScratchTextConfig {
    /// token ids are `0..vocab_size` (the tokenizer's, special tokens included)
    pub vocab_size: usize,
    /// sentences are truncated to this many tokens (special tokens included)
    pub max_len: usize,
    /// width of the token embeddings and of every layer
    pub d_model: usize,
    /// attention heads; `d_model` must be a multiple
    pub heads: usize,
    /// Transformer layers
    pub layers: usize,
    /// hidden width of each layer's feed-forward block
    pub ffn_dim: usize,
    /// seeds [`ScratchTextEncoder::initialise`]
    pub seed: u64,
}

impl ScratchTextConfig {
    /// The default: 6 layers as in the paper, 128-d (the paper's sentence feature width), 4
    /// heads of 32, feed-forward 256, sentences up to 48 tokens (instructions are a few
    /// dozen).
    pub fn paper(vocab_size: usize) -> Self {
        Self {
            vocab_size,
            max_len: 48,
            d_model: 128,
            heads: 4,
            layers: 6,
            ffn_dim: 256,
            seed: 2026,
        }
    }

    fn validate(&self) -> Result<(), GroundingError> {
        if self.vocab_size == 0
            || self.max_len == 0
            || self.d_model == 0
            || self.heads == 0
            || self.ffn_dim == 0
            || !self.d_model.is_multiple_of(self.heads)
        {
            return Err(GroundingError::Config(format!(
                "scratch text encoder: vocab {}, max_len {}, d_model {} over {} heads, ffn {} \
                 (all must be positive and d_model a multiple of heads)",
                self.vocab_size, self.max_len, self.d_model, self.heads, self.ffn_dim
            )));
        }
        Ok(())
    }
}

/// LayerNorm from differentiable ops (see the module note on candle-nn's fused one).
#[derive(Debug)]
struct Norm {
    gain: Tensor,
    shift: Tensor,
}

impl Norm {
    fn new(dim: usize, vb: VarBuilder) -> Result<Self, GroundingError> {
        Ok(Self {
            gain: vb.get(dim, "weight")?,
            shift: vb.get(dim, "bias")?,
        })
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor, GroundingError> {
        let mean = x.mean_keepdim(D::Minus1)?;
        let centred = x.broadcast_sub(&mean)?;
        let var = centred.sqr()?.mean_keepdim(D::Minus1)?;
        let normed = centred.broadcast_div(&(var + LAYER_NORM_EPS)?.sqrt()?)?;
        Ok(normed
            .broadcast_mul(&self.gain)?
            .broadcast_add(&self.shift)?)
    }
}

/// One pre-LN encoder layer: x + MHA(LN(x)), then x + FFN(LN(x)).
#[derive(Debug)]
struct EncoderLayer {
    norm1: Norm,
    qkv: Linear,
    out: Linear,
    norm2: Norm,
    ffn1: Linear,
    ffn2: Linear,
}

impl EncoderLayer {
    fn new(config: &ScratchTextConfig, vb: VarBuilder) -> Result<Self, GroundingError> {
        let d = config.d_model;
        Ok(Self {
            norm1: Norm::new(d, vb.pp("norm1"))?,
            qkv: candle_nn::linear(d, 3 * d, vb.pp("qkv"))?,
            out: candle_nn::linear(d, d, vb.pp("out"))?,
            norm2: Norm::new(d, vb.pp("norm2"))?,
            ffn1: candle_nn::linear(d, config.ffn_dim, vb.pp("ffn1"))?,
            ffn2: candle_nn::linear(config.ffn_dim, d, vb.pp("ffn2"))?,
        })
    }

    /// `x` [B, L, d]; `key_bias` [B, 1, 1, L]: 0 for a real key, [`MASKED_SCORE`] for a pad.
    fn forward(
        &self,
        x: &Tensor,
        key_bias: &Tensor,
        heads: usize,
    ) -> Result<Tensor, GroundingError> {
        let (b, l, d) = x.dims3()?;
        let dh = d / heads;
        let qkv = self
            .qkv
            .forward(&self.norm1.forward(x)?)?
            .reshape((b, l, 3, heads, dh))?
            .permute((2, 0, 3, 1, 4))?; // [3, B, H, L, dh]
        let q = qkv.get(0)?.contiguous()?;
        let k = qkv.get(1)?.contiguous()?;
        let v = qkv.get(2)?.contiguous()?;
        let scores = (q.matmul(&k.t()?.contiguous()?)? / (dh as f64).sqrt())?;
        let weights = candle_nn::ops::softmax(&scores.broadcast_add(key_bias)?, D::Minus1)?;
        let attended = weights
            .matmul(&v)?
            .transpose(1, 2)?
            .contiguous()?
            .reshape((b, l, d))?;
        let x = (x + self.out.forward(&attended)?)?;
        let hidden = self.ffn1.forward(&self.norm2.forward(&x)?)?.relu()?;
        Ok((&x + self.ffn2.forward(&hidden)?)?)
    }
}

/// The from-scratch sentence encoder (see the module note).
#[derive(Debug)]
pub struct ScratchTextEncoder {
    /// the encoder's shape
    pub config: ScratchTextConfig,
    /// the VarBuilder prefix its variables live under ("" = the whole map)
    prefix: String,
    token_embedding: Tensor,
    /// [max_len, d_model], fixed
    positions: Tensor,
    layers: Vec<EncoderLayer>,
    final_norm: Norm,
}

impl ScratchTextEncoder {
    /// Creates the encoder's variables under `vb` (e.g. `VarBuilder::from_varmap(&model.varmap,
    /// ..).pp("scratch_text")`). The prefix must hold nothing else. The variables are
    /// uninitialised until [`Self::initialise`] is called with the same map.
    pub fn new(config: ScratchTextConfig, vb: VarBuilder) -> Result<Self, GroundingError> {
        config.validate()?;
        let d = config.d_model;
        let token_embedding = vb.get((config.vocab_size, d), "token_embedding")?;
        let layers = (0..config.layers)
            .map(|i| EncoderLayer::new(&config, vb.pp(format!("layer{i}"))))
            .collect::<Result<Vec<_>, _>>()?;
        let final_norm = Norm::new(d, vb.pp("final_norm"))?;
        let positions = sinusoidal_positions(config.max_len, d, vb.device())?;
        Ok(Self {
            prefix: vb.prefix(),
            config,
            token_embedding,
            positions,
            layers,
            final_norm,
        })
    }

    /// Seeds this encoder's variables (and only them) from `config.seed` with the crate's
    /// [`seeded_init`] scheme, then sets every LayerNorm gain to 1 and shift to 0 (that scheme
    /// treats every 1-D variable as a bias). `varmap` is the map the encoder was built in;
    /// call this after any `seeded_init` of the whole map, since that one would overwrite
    /// the LayerNorms too.
    pub fn initialise(&self, varmap: &VarMap, device: &Device) -> Result<(), GroundingError> {
        let own = VarMap::new();
        {
            let data = varmap
                .data()
                .lock()
                .map_err(|_| GroundingError::Config("variable map lock poisoned".into()))?;
            let mut mine = own
                .data()
                .lock()
                .map_err(|_| GroundingError::Config("variable map lock poisoned".into()))?;
            let start = if self.prefix.is_empty() {
                String::new()
            } else {
                format!("{}.", self.prefix)
            };
            // a Var clone shares its storage, so seeding the copy seeds the caller's map
            for (name, var) in data.iter().filter(|(n, _)| n.starts_with(&start)) {
                mine.insert(name[start.len()..].to_owned(), var.clone());
            }
            if mine.is_empty() {
                return Err(GroundingError::Config(format!(
                    "no scratch text encoder variables under '{}' in this VarMap (pass the map \
                     the encoder was built in)",
                    self.prefix
                )));
            }
        }
        seeded_init(&own, self.config.seed, device)?;
        let data = own
            .data()
            .lock()
            .map_err(|_| GroundingError::Config("variable map lock poisoned".into()))?;
        for (name, var) in data.iter() {
            let module = name.rsplit('.').nth(1).unwrap_or_default();
            if module.starts_with("norm") || module == "final_norm" {
                let value = if name.ends_with(".weight") { 1.0 } else { 0.0 };
                var.set(&Tensor::full(value, var.dims(), device)?.to_dtype(var.dtype())?)?;
            }
        }
        Ok(())
    }

    /// Pooled sentence features [B, d_model] from `token_ids` [B, L] u32 and `mask` [B, L]
    /// f32 (1 for a real token, 0 for padding), L <= `max_len`.
    pub fn forward(&self, token_ids: &Tensor, mask: &Tensor) -> Result<Tensor, GroundingError> {
        let (b, l) = token_ids.dims2()?;
        if mask.dims() != [b, l] || l == 0 || l > self.config.max_len {
            return Err(GroundingError::Shape(format!(
                "token ids {:?}, mask {:?}: want equal [B, L] with 0 < L <= {}",
                token_ids.dims(),
                mask.dims(),
                self.config.max_len
            )));
        }
        let d = self.config.d_model;
        let mask = mask.to_dtype(DType::F32)?;
        let embedded = self
            .token_embedding
            .index_select(&token_ids.flatten_all()?, 0)?
            .reshape((b, l, d))?;
        // scaled as in word_language_model, so tokens are not drowned by the +-1 positions
        let mut x = (embedded * (d as f64).sqrt())?
            .broadcast_add(&self.positions.narrow(0, 0, l)?.unsqueeze(0)?)?;
        let key_bias = ((&mask - 1.0)? * -MASKED_SCORE)?.reshape((b, 1, 1, l))?;
        for layer in &self.layers {
            x = layer.forward(&x, &key_bias, self.config.heads)?;
        }
        let x = self.final_norm.forward(&x)?;
        let weights = mask.unsqueeze(2)?; // [B, L, 1]
        let summed = x.broadcast_mul(&weights)?.sum(1)?; // [B, d]
        // an all-padding row pools to 0 instead of 0 / 0
        let counts = weights.sum(1)?.clamp(1.0f32, f32::MAX)?; // [B, 1]
        Ok(summed.broadcast_div(&counts)?)
    }
}

/// The fixed table of "Attention is all you need": sin on even, cos on odd channels.
fn sinusoidal_positions(
    max_len: usize,
    d: usize,
    device: &Device,
) -> Result<Tensor, GroundingError> {
    let mut table = vec![0f32; max_len * d];
    for pos in 0..max_len {
        for i in 0..d {
            let rate = 10000f64.powf((2 * (i / 2)) as f64 / d as f64);
            let angle = pos as f64 / rate;
            table[pos * d + i] = if i.is_multiple_of(2) {
                angle.sin()
            } else {
                angle.cos()
            } as f32;
        }
    }
    Ok(Tensor::from_vec(table, (max_len, d), device)?)
}

/// Sentences to padded id / mask tensors for [`ScratchTextEncoder`], from a Hugging Face
/// `tokenizer.json` (the MiniLM one by default, so both text encoders see the same word
/// pieces). Deterministic: no sampling, no batch-order effects.
pub struct ScratchTokenizer {
    tokenizer: Tokenizer,
    max_len: usize,
}

impl ScratchTokenizer {
    /// Wraps a tokenizer, truncating to `max_len` tokens (special tokens included).
    pub fn new(mut tokenizer: Tokenizer, max_len: usize) -> Result<Self, GroundingError> {
        if max_len == 0 {
            return Err(GroundingError::Config("scratch tokenizer max_len 0".into()));
        }
        // the MiniLM file pads to 128 itself; padding is ours (to max_len, with a mask)
        tokenizer.with_padding(None);
        tokenizer
            .with_truncation(Some(tokenizers::TruncationParams {
                max_length: max_len,
                ..Default::default()
            }))
            .map_err(|e| GroundingError::Tokenizer(e.to_string()))?;
        Ok(Self { tokenizer, max_len })
    }

    /// Loads a `tokenizer.json` file.
    pub fn from_file(path: &Path, max_len: usize) -> Result<Self, GroundingError> {
        let tokenizer = Tokenizer::from_file(path).map_err(|e| {
            GroundingError::Tokenizer(format!(
                "{}: {e} (point at a Hugging Face tokenizer.json, e.g. the MiniLM folder's)",
                path.display()
            ))
        })?;
        Self::new(tokenizer, max_len)
    }

    /// Loads `tokenizer.json` from a sentence-encoder folder (e.g. [`crate::minilm_dir_in_venv`]).
    pub fn from_encoder_dir(dir: &Path, max_len: usize) -> Result<Self, GroundingError> {
        Self::from_file(&dir.join("tokenizer.json"), max_len)
    }

    /// Token ids are below this (added special tokens included): the encoder's `vocab_size`.
    pub fn vocab_size(&self) -> usize {
        self.tokenizer.get_vocab_size(true)
    }

    /// Sentences are truncated to this many ids (special tokens included).
    pub fn max_len(&self) -> usize {
        self.max_len
    }

    /// One sentence's ids, special tokens added, at most `max_len` of them.
    pub fn ids(&self, sentence: &str) -> Result<Vec<u32>, GroundingError> {
        let encoding = self
            .tokenizer
            .encode(sentence, true)
            .map_err(|e| GroundingError::Tokenizer(format!("'{sentence}': {e}")))?;
        let mut ids = encoding.get_ids().to_vec();
        ids.truncate(self.max_len);
        Ok(ids)
    }

    /// `(token_ids [B, max_len] u32, mask [B, max_len] f32)` for a batch; padding ids are 0
    /// and masked out.
    pub fn encode(
        &self,
        sentences: &[&str],
        device: &Device,
    ) -> Result<(Tensor, Tensor), GroundingError> {
        if sentences.is_empty() {
            return Err(GroundingError::Empty("no sentences to tokenize".into()));
        }
        let l = self.max_len;
        let mut ids = vec![0u32; sentences.len() * l];
        let mut mask = vec![0f32; sentences.len() * l];
        for (row, sentence) in sentences.iter().enumerate() {
            for (t, id) in self.ids(sentence)?.into_iter().enumerate() {
                ids[row * l + t] = id;
                mask[row * l + t] = 1.0;
            }
        }
        Ok((
            Tensor::from_vec(ids, (sentences.len(), l), device)?,
            Tensor::from_vec(mask, (sentences.len(), l), device)?,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Var;
    use candle_nn::Optimizer;
    use std::str::FromStr;

    fn tiny() -> ScratchTextConfig {
        ScratchTextConfig {
            vocab_size: 12,
            max_len: 10,
            d_model: 16,
            heads: 2,
            layers: 2,
            ffn_dim: 32,
            seed: 3,
        }
    }

    fn build(config: ScratchTextConfig) -> (VarMap, ScratchTextEncoder) {
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let encoder = ScratchTextEncoder::new(config, vb.pp("scratch_text")).unwrap();
        encoder.initialise(&varmap, &Device::Cpu).unwrap();
        (varmap, encoder)
    }

    fn batch(rows: &[&[u32]], len: usize) -> (Tensor, Tensor) {
        let mut ids = vec![0u32; rows.len() * len];
        let mut mask = vec![0f32; rows.len() * len];
        for (r, row) in rows.iter().enumerate() {
            for (t, &id) in row.iter().enumerate() {
                ids[r * len + t] = id;
                mask[r * len + t] = 1.0;
            }
        }
        (
            Tensor::from_vec(ids, (rows.len(), len), &Device::Cpu).unwrap(),
            Tensor::from_vec(mask, (rows.len(), len), &Device::Cpu).unwrap(),
        )
    }

    fn sorted_weights(varmap: &VarMap) -> Vec<(String, Vec<f32>)> {
        let data = varmap.data().lock().unwrap();
        let mut w: Vec<(String, Vec<f32>)> = data
            .iter()
            .map(|(n, v)| {
                (
                    n.clone(),
                    v.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
                )
            })
            .collect();
        w.sort_by(|a, b| a.0.cmp(&b.0));
        w
    }

    #[test]
    fn output_shape_and_layer_norm_init() {
        let (varmap, encoder) = build(tiny());
        let (ids, mask) = batch(&[&[1, 2, 3], &[4, 5, 6, 7, 8]], 7);
        assert_eq!(encoder.forward(&ids, &mask).unwrap().dims(), &[2, 16]);
        let w = sorted_weights(&varmap);
        let gain = w
            .iter()
            .find(|(n, _)| n == "scratch_text.layer1.norm2.weight")
            .unwrap();
        assert!(gain.1.iter().all(|&g| g == 1.0));
        let shift = w
            .iter()
            .find(|(n, _)| n == "scratch_text.final_norm.bias")
            .unwrap();
        assert!(shift.1.iter().all(|&s| s == 0.0));
        // every layer of the paper's 6 exists, each with its attention and FFN
        assert_eq!(
            w.iter().filter(|(n, _)| n.ends_with("qkv.weight")).count(),
            2
        );
        // too long, or mismatched mask: an error, not a silent truncation
        let (long_ids, long_mask) = batch(&[&[1]], 11);
        assert!(encoder.forward(&long_ids, &long_mask).is_err());
        assert!(encoder.forward(&ids, &long_mask).is_err());
    }

    #[test]
    fn padding_does_not_change_the_pooled_output() {
        let (_, encoder) = build(tiny());
        let sentence: &[u32] = &[3, 9, 4, 1];
        let pooled = |len: usize| -> Vec<f32> {
            // pad ids differ from 0 on purpose: masked tokens must not matter whatever they are
            let (ids, mask) = batch(&[sentence, &[5, 5, 5, 5, 5, 5]], len);
            let ids = (ids + mask.ne(1f32).unwrap().to_dtype(DType::U32).unwrap() * 7.0)
                .unwrap()
                .to_dtype(DType::U32)
                .unwrap();
            encoder
                .forward(&ids, &mask)
                .unwrap()
                .get(0)
                .unwrap()
                .to_vec1()
                .unwrap()
        };
        let short = pooled(6);
        for len in [7, 10] {
            let long = pooled(len);
            let diff = short
                .iter()
                .zip(&long)
                .map(|(a, b)| (a - b).abs())
                .fold(0f32, f32::max);
            assert!(diff < 1e-5, "padding to {len} moved the output by {diff}");
        }
        // and the output does depend on the real tokens
        let (ids, mask) = batch(&[&[3, 9, 4, 2]], 6);
        let other: Vec<f32> = encoder
            .forward(&ids, &mask)
            .unwrap()
            .get(0)
            .unwrap()
            .to_vec1()
            .unwrap();
        assert!(short.iter().zip(&other).any(|(a, b)| (a - b).abs() > 1e-3));
    }

    /// Two classes of sentences (token 2 present or token 3 present, at varying positions)
    /// told apart by a linear probe on the pooled output: the encoder must learn to tell them.
    #[test]
    fn adam_steps_reduce_a_toy_loss() {
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let encoder = ScratchTextEncoder::new(tiny(), vb.pp("scratch_text")).unwrap();
        let probe = candle_nn::linear(16, 1, vb.pp("probe")).unwrap();
        seeded_init(&varmap, 1, &Device::Cpu).unwrap();
        encoder.initialise(&varmap, &Device::Cpu).unwrap();
        let rows: Vec<Vec<u32>> = (0..8u32)
            .map(|i| {
                let mut r = vec![1, 4 + i % 5, 5 + (i * 3) % 6];
                r.insert((i % 3) as usize, if i.is_multiple_of(2) { 2 } else { 3 });
                r
            })
            .collect();
        let refs: Vec<&[u32]> = rows.iter().map(Vec::as_slice).collect();
        let (ids, mask) = batch(&refs, 8);
        let target = Tensor::from_vec(
            (0..8u32)
                .map(|i| f32::from(u8::from(i.is_multiple_of(2))))
                .collect::<Vec<_>>(),
            (8, 1),
            &Device::Cpu,
        )
        .unwrap();
        let mut vars: Vec<(String, Var)> = varmap
            .data()
            .lock()
            .unwrap()
            .iter()
            .map(|(n, v)| (n.clone(), v.clone()))
            .collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        let params = candle_nn::ParamsAdamW {
            lr: 1e-3,
            weight_decay: 0.0,
            ..Default::default()
        };
        let mut adam =
            candle_nn::AdamW::new(vars.into_iter().map(|(_, v)| v).collect(), params).unwrap();
        let loss = || {
            let logits = probe
                .forward(&encoder.forward(&ids, &mask).unwrap())
                .unwrap();
            crate::bce_with_logits(&logits, &target).unwrap()
        };
        let first = loss().to_scalar::<f32>().unwrap();
        for _ in 0..30 {
            adam.backward_step(&loss()).unwrap();
        }
        let last = loss().to_scalar::<f32>().unwrap();
        assert!(first.is_finite() && last.is_finite());
        assert!(last < 0.5 * first, "loss {first} -> {last}");
    }

    #[test]
    fn same_seed_same_weights() {
        let (a, _) = build(tiny());
        let (b, _) = build(tiny());
        assert_eq!(sorted_weights(&a), sorted_weights(&b));
        let (c, _) = build(ScratchTextConfig { seed: 4, ..tiny() });
        assert_ne!(sorted_weights(&a), sorted_weights(&c));
    }

    /// The wiring Scratch-grounding needs: the encoder in the grounding model's own map
    /// (so `Trainer` picks its variables up), its pooled output as the batch's sentence
    /// embedding; the loss falls and the encoder's weights move, so gradients reach it.
    #[test]
    fn trains_inside_the_grounding_model() {
        use crate::zero::test_batches::{half_space_batch, tiny_config};
        let config = ScratchTextConfig {
            layers: 2,
            ..tiny()
        };
        let model = crate::GroundingModel::new(tiny_config(config.d_model), &Device::Cpu).unwrap();
        let vb = VarBuilder::from_varmap(&model.varmap, DType::F32, &Device::Cpu);
        let encoder = ScratchTextEncoder::new(config, vb.pp("scratch_text")).unwrap();
        encoder.initialise(&model.varmap, &Device::Cpu).unwrap();
        let before = sorted_weights(&model.varmap);
        let mut trainer = crate::Trainer::new(model, 3e-3).unwrap();
        let (mut clouds, _) = half_space_batch(&trainer.model.config, 4, 11);
        // even clouds: "x > 0" said with token 4, odd: "x < 0" with token 5
        let (ids, mask) = batch(&[&[2, 4, 3], &[2, 5, 3], &[2, 4, 3], &[2, 5, 3]], 5);
        let mut step = |trainer: &mut crate::Trainer| {
            clouds.sentence_embedding = encoder.forward(&ids, &mask).unwrap();
            trainer.step(&clouds).unwrap()
        };
        let first = step(&mut trainer);
        let mut last = first;
        for _ in 0..40 {
            last = step(&mut trainer);
        }
        assert!(last < 0.8 * first, "loss {first} -> {last}");
        let after = sorted_weights(&trainer.model.varmap);
        let moved = |name: &str| {
            let a = before.iter().find(|(n, _)| n == name).unwrap();
            let b = after.iter().find(|(n, _)| n == name).unwrap();
            a.1 != b.1
        };
        assert!(moved("scratch_text.layer0.qkv.weight"));
        assert!(moved("scratch_text.token_embedding"));
    }

    /// Not a check: prints the paper-size encoder's cost. Run with `cargo test --release -p
    /// langshape-grounding scratch_step_speed -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn scratch_step_speed() {
        // MiniLM's vocabulary, a batch of 32 sentences of 16 tokens padded to 48
        let config = ScratchTextConfig::paper(30522);
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let encoder = ScratchTextEncoder::new(config, vb.pp("scratch_text")).unwrap();
        encoder.initialise(&varmap, &Device::Cpu).unwrap();
        let rows: Vec<Vec<u32>> = (0..32u32)
            .map(|i| (0..16u32).map(|t| 1000 + 37 * i + t).collect())
            .collect();
        let refs: Vec<&[u32]> = rows.iter().map(Vec::as_slice).collect();
        let (ids, mask) = batch(&refs, 48);
        let vars: Vec<Var> = varmap.all_vars();
        let mut adam = candle_nn::AdamW::new_lr(vars, 1e-3).unwrap();
        let loss = || {
            encoder
                .forward(&ids, &mask)
                .unwrap()
                .sqr()
                .unwrap()
                .mean_all()
                .unwrap()
        };
        adam.backward_step(&loss()).unwrap();
        let steps = 5;
        let start = std::time::Instant::now();
        for _ in 0..steps {
            adam.backward_step(&loss()).unwrap();
        }
        let step_s = start.elapsed().as_secs_f64() / f64::from(steps);
        let start = std::time::Instant::now();
        encoder.forward(&ids, &mask).unwrap();
        println!(
            "scratch encoder paper(30522), batch 32 x 48 tokens, {} threads: {step_s:.3} s per \
             Adam step, {:.3} s per forward",
            candle_core::utils::get_num_threads(),
            start.elapsed().as_secs_f64()
        );
    }

    /// The default tokenizer file (the venv's MiniLM, as `tests/minilm.rs` uses): its own
    /// 128-token padding is off, truncation keeps the closing [SEP].
    #[test]
    fn minilm_tokenizer_file() {
        let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../.tools/venv");
        let dir = crate::minilm_dir_in_venv(&venv)
            .unwrap_or_else(|e| panic!("all-MiniLM-L6-v2 missing: {e}; run scripts/setup.sh"));
        let tok = ScratchTokenizer::from_encoder_dir(&dir, 8).unwrap();
        assert_eq!(tok.vocab_size(), 30522);
        let ids = tok.ids("grasp the mug").unwrap();
        assert!(
            ids.len() < 8 && ids[0] == 101 && ids[ids.len() - 1] == 102,
            "{ids:?}"
        );
        let long = tok
            .ids("grasp the large blue mug by the curved handle on its left side")
            .unwrap();
        assert_eq!((long.len(), long[0], long[7]), (8, 101, 102));
        let (ids, mask) = tok.encode(&["grasp the mug"], &Device::Cpu).unwrap();
        assert_eq!(ids.dims(), &[1, 8]);
        let real: f32 = mask.sum_all().unwrap().to_scalar().unwrap();
        assert!(real < 8.0);
    }

    /// A word-level tokenizer with a [CLS] ... [SEP] template, in the Hugging Face JSON format
    /// the MiniLM folder uses.
    const TOY_TOKENIZER: &str = r#"{
      "version": "1.0", "truncation": null, "padding": null, "added_tokens": [],
      "normalizer": {"type": "Lowercase"},
      "pre_tokenizer": {"type": "Whitespace"},
      "post_processor": {"type": "TemplateProcessing",
        "single": [{"SpecialToken": {"id": "[CLS]", "type_id": 0}},
                   {"Sequence": {"id": "A", "type_id": 0}},
                   {"SpecialToken": {"id": "[SEP]", "type_id": 0}}],
        "pair": [{"Sequence": {"id": "A", "type_id": 0}}, {"Sequence": {"id": "B", "type_id": 1}}],
        "special_tokens": {
          "[CLS]": {"id": "[CLS]", "ids": [2], "tokens": ["[CLS]"]},
          "[SEP]": {"id": "[SEP]", "ids": [3], "tokens": ["[SEP]"]}}},
      "decoder": null,
      "model": {"type": "WordLevel", "unk_token": "[UNK]",
        "vocab": {"[PAD]": 0, "[UNK]": 1, "[CLS]": 2, "[SEP]": 3, "grab": 4, "the": 5,
                  "mug": 6, "by": 7, "handle": 8, "open": 9, "lid": 10, "its": 11}}
    }"#;

    #[test]
    fn tokenizer_pads_truncates_and_feeds_the_encoder() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("tokenizer.json"), TOY_TOKENIZER).unwrap();
        let tok = ScratchTokenizer::from_encoder_dir(dir.path(), 6).unwrap();
        assert_eq!(tok.vocab_size(), 12);
        assert_eq!(tok.ids("Grab the mug").unwrap(), vec![2, 4, 5, 6, 3]);
        // truncated to max_len, unknown words to [UNK]
        assert_eq!(
            tok.ids("grab the mug by its zebra handle").unwrap().len(),
            6
        );
        assert_eq!(tok.ids("zebra").unwrap(), vec![2, 1, 3]);
        let (ids, mask) = tok
            .encode(&["grab the mug", "open its lid"], &Device::Cpu)
            .unwrap();
        assert_eq!(
            ids.to_vec2::<u32>().unwrap(),
            vec![vec![2, 4, 5, 6, 3, 0], vec![2, 9, 11, 10, 3, 0]]
        );
        assert_eq!(
            mask.to_vec2::<f32>().unwrap()[0],
            vec![1.0, 1.0, 1.0, 1.0, 1.0, 0.0]
        );
        let (_, encoder) = build(ScratchTextConfig {
            vocab_size: tok.vocab_size(),
            max_len: tok.max_len(),
            ..tiny()
        });
        assert_eq!(encoder.forward(&ids, &mask).unwrap().dims(), &[2, 16]);
        // deterministic, and the same tokenizer from a string gives the same ids
        let again = ScratchTokenizer::new(Tokenizer::from_str(TOY_TOKENIZER).unwrap(), 6).unwrap();
        assert_eq!(
            again
                .encode(&["grab the mug", "open its lid"], &Device::Cpu)
                .unwrap()
                .0
                .to_vec2::<u32>()
                .unwrap(),
            ids.to_vec2::<u32>().unwrap()
        );
        assert!(ScratchTokenizer::from_encoder_dir(&dir.path().join("missing"), 6).is_err());
    }
}
