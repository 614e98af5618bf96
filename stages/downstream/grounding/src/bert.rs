//! BERT's encoder on candle-nn (the architecture of all-MiniLM-L6-v2, the frozen sentence
//! encoder): embeddings, self-attention layers with a padding mask, GELU feed-forward blocks;
//! weights read by their Hugging Face names. The grounding model needs only this forward pass,
//! which is why the crate does not compile a model zoo for it.

use candle_core::{D, DType, Module, Tensor};
use candle_nn::{Embedding, LayerNorm, Linear, VarBuilder, embedding, layer_norm, linear};

use crate::GroundingError;

/// The `config.json` fields the encoder reads (a Hugging Face BERT configuration).
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct BertConfig {
    /// Tokens in the vocabulary.
    pub vocab_size: usize,
    /// Width of every token's state.
    pub hidden_size: usize,
    /// Encoder layers.
    pub num_hidden_layers: usize,
    /// Attention heads per layer (`hidden_size` is a multiple of it).
    pub num_attention_heads: usize,
    /// Width of the feed-forward block.
    pub intermediate_size: usize,
    /// The feed-forward activation: `gelu` (the erf form), `gelu_new` or
    /// `gelu_pytorch_tanh` (the tanh approximation), or `relu`.
    pub hidden_act: String,
    /// Positions the position table holds.
    pub max_position_embeddings: usize,
    /// Token types the type table holds.
    pub type_vocab_size: usize,
    /// The layer norms' epsilon.
    pub layer_norm_eps: f64,
}

#[derive(Debug, Clone, Copy)]
enum Activation {
    GeluErf,
    GeluTanh,
    Relu,
}

impl Activation {
    fn of(name: &str) -> Result<Self, GroundingError> {
        match name {
            "gelu" => Ok(Self::GeluErf),
            "gelu_new" | "gelu_pytorch_tanh" => Ok(Self::GeluTanh),
            "relu" => Ok(Self::Relu),
            other => Err(GroundingError::Config(format!(
                "config.json: hidden_act {other:?} is not supported (gelu, gelu_new, \
                 gelu_pytorch_tanh or relu)"
            ))),
        }
    }

    fn apply(self, xs: &Tensor) -> candle_core::Result<Tensor> {
        match self {
            Self::GeluErf => xs.gelu_erf(),
            Self::GeluTanh => xs.gelu(),
            Self::Relu => xs.relu(),
        }
    }
}

struct Embeddings {
    word: Embedding,
    position: Embedding,
    token_type: Embedding,
    norm: LayerNorm,
}

impl Embeddings {
    fn load(vb: VarBuilder, c: &BertConfig) -> candle_core::Result<Self> {
        Ok(Self {
            word: embedding(c.vocab_size, c.hidden_size, vb.pp("word_embeddings"))?,
            position: embedding(
                c.max_position_embeddings,
                c.hidden_size,
                vb.pp("position_embeddings"),
            )?,
            token_type: embedding(
                c.type_vocab_size,
                c.hidden_size,
                vb.pp("token_type_embeddings"),
            )?,
            norm: layer_norm(c.hidden_size, c.layer_norm_eps, vb.pp("LayerNorm"))?,
        })
    }

    fn forward(&self, ids: &Tensor, token_type: &Tensor) -> candle_core::Result<Tensor> {
        let (_, len) = ids.dims2()?;
        let words = self.word.forward(ids)?;
        let types = self.token_type.forward(token_type)?;
        let positions = Tensor::arange(0u32, len as u32, ids.device())?;
        let positions = self.position.forward(&positions)?;
        self.norm
            .forward(&(words + types)?.broadcast_add(&positions)?)
    }
}

struct Layer {
    query: Linear,
    key: Linear,
    value: Linear,
    attention_out: Linear,
    attention_norm: LayerNorm,
    intermediate: Linear,
    out: Linear,
    out_norm: LayerNorm,
    heads: usize,
    head_dim: usize,
    act: Activation,
}

impl Layer {
    fn load(vb: VarBuilder, c: &BertConfig, act: Activation) -> candle_core::Result<Self> {
        let h = c.hidden_size;
        let attention = vb.pp("attention");
        let this = attention.pp("self");
        Ok(Self {
            query: linear(h, h, this.pp("query"))?,
            key: linear(h, h, this.pp("key"))?,
            value: linear(h, h, this.pp("value"))?,
            attention_out: linear(h, h, attention.pp("output").pp("dense"))?,
            attention_norm: layer_norm(
                h,
                c.layer_norm_eps,
                attention.pp("output").pp("LayerNorm"),
            )?,
            intermediate: linear(h, c.intermediate_size, vb.pp("intermediate").pp("dense"))?,
            out: linear(c.intermediate_size, h, vb.pp("output").pp("dense"))?,
            out_norm: layer_norm(h, c.layer_norm_eps, vb.pp("output").pp("LayerNorm"))?,
            heads: c.num_attention_heads,
            head_dim: h / c.num_attention_heads,
            act,
        })
    }

    /// `xs` [B, L, H]; `mask` [B, 1, 1, L]: 0 on real tokens, the most negative float on pads.
    fn forward(&self, xs: &Tensor, mask: &Tensor) -> candle_core::Result<Tensor> {
        let heads = |t: Tensor| -> candle_core::Result<Tensor> {
            let (b, l, _) = t.dims3()?;
            t.reshape((b, l, self.heads, self.head_dim))?
                .transpose(1, 2)?
                .contiguous()
        };
        let q = heads(self.query.forward(xs)?)?;
        let k = heads(self.key.forward(xs)?)?;
        let v = heads(self.value.forward(xs)?)?;
        let scores = (q.matmul(&k.t()?)? / (self.head_dim as f64).sqrt())?;
        let probs = candle_nn::ops::softmax(&scores.broadcast_add(mask)?, D::Minus1)?;
        let context = probs
            .matmul(&v)?
            .transpose(1, 2)?
            .contiguous()?
            .flatten_from(D::Minus2)?;
        let attended = self
            .attention_norm
            .forward(&(self.attention_out.forward(&context)? + xs)?)?;
        let inner = self.act.apply(&self.intermediate.forward(&attended)?)?;
        self.out_norm
            .forward(&(self.out.forward(&inner)? + attended)?)
    }
}

/// A BERT encoder: token ids in, every token's last hidden state out.
pub struct Bert {
    embeddings: Embeddings,
    layers: Vec<Layer>,
}

impl Bert {
    /// Loads the weights from `vb` by their Hugging Face names (`embeddings.*`,
    /// `encoder.layer.N.*`, with or without a `bert.` prefix).
    pub fn load(vb: VarBuilder, config: &BertConfig) -> Result<Self, GroundingError> {
        let act = Activation::of(&config.hidden_act)?;
        if config.num_attention_heads == 0
            || !config
                .hidden_size
                .is_multiple_of(config.num_attention_heads)
        {
            return Err(GroundingError::Config(format!(
                "config.json: hidden_size {} is not a multiple of num_attention_heads {}",
                config.hidden_size, config.num_attention_heads
            )));
        }
        let vb = if vb.contains_tensor("embeddings.word_embeddings.weight") {
            vb
        } else {
            vb.pp("bert")
        };
        let embeddings = Embeddings::load(vb.pp("embeddings"), config)?;
        let encoder = vb.pp("encoder").pp("layer");
        let layers = (0..config.num_hidden_layers)
            .map(|i| Layer::load(encoder.pp(i.to_string()), config, act))
            .collect::<candle_core::Result<Vec<_>>>()?;
        Ok(Self { embeddings, layers })
    }

    /// `ids`, `token_type` and `mask` [B, L] (u32; the mask 1 on real tokens, 0 on pads):
    /// the last hidden states [B, L, H].
    pub fn forward(
        &self,
        ids: &Tensor,
        token_type: &Tensor,
        mask: &Tensor,
    ) -> candle_core::Result<Tensor> {
        let mask = mask.unsqueeze(1)?.unsqueeze(1)?.to_dtype(DType::F32)?;
        // Pads get the most negative float, so softmax gives them no weight (as transformers'
        // `torch.finfo(dtype).min`).
        let pad = Tensor::new(f32::MIN, mask.device())?;
        let mask = (mask.ones_like()? - &mask)?.broadcast_mul(&pad)?;
        let mut xs = self.embeddings.forward(ids, token_type)?;
        for layer in &self.layers {
            xs = layer.forward(&xs, &mask)?;
        }
        Ok(xs)
    }
}
