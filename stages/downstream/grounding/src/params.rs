//! The `[grounding]` manifest section: which model to train on which examples, with the
//! paper's hyper-parameters as defaults (160 epochs, batch 128, Adam at lr 1e-3).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// The grounding methods of the paper's Table I.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// LangPartGPD: frozen BERT-family sentence encoder, PointNet++, fusion MLP.
    #[default]
    Langpartgpd,
    /// Scratch-grounding: the same network with a Transformer text encoder trained from scratch.
    Scratch,
    /// Zero-grounding: cosine between part-segmentation point features and the frozen sentence
    /// embedding; only the segmentation network is trained.
    Zero,
}

impl Method {
    /// Every method, in the order the paper's tables list them.
    pub const ALL: [Method; 3] = [Method::Zero, Method::Scratch, Method::Langpartgpd];

    /// The manifest spelling (`langpartgpd`, `scratch`, `zero`).
    pub fn as_str(&self) -> &'static str {
        match self {
            Method::Langpartgpd => "langpartgpd",
            Method::Scratch => "scratch",
            Method::Zero => "zero",
        }
    }

    /// The name the paper's tables use.
    pub fn paper_name(&self) -> &'static str {
        match self {
            Method::Langpartgpd => "LangPartGPD",
            Method::Scratch => "Scratch-grounding",
            Method::Zero => "Zero-grounding",
        }
    }

    /// The tables' "Language Encoder" column.
    pub fn language_encoder(&self) -> &'static str {
        match self {
            Method::Scratch => "Transformer",
            Method::Langpartgpd | Method::Zero => "BERT-family (frozen)",
        }
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "langpartgpd" => Ok(Self::Langpartgpd),
            "scratch" => Ok(Self::Scratch),
            "zero" => Ok(Self::Zero),
            other => Err(format!(
                "method `{other}`: expected langpartgpd, scratch or zero"
            )),
        }
    }
}

/// Which cloud an example shows the model.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum InputKind {
    /// one rendered camera view (the paper's setting)
    #[default]
    Partial,
    /// the views of one table placement merged (object frame)
    Merged,
    /// the 10,000-point cloud sampled on the whole surface
    Full,
}

impl InputKind {
    /// The manifest spelling (`partial`, `merged`, `full`).
    pub fn as_str(&self) -> &'static str {
        match self {
            InputKind::Partial => "partial",
            InputKind::Merged => "merged",
            InputKind::Full => "full",
        }
    }
}

impl std::str::FromStr for InputKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "partial" => Ok(Self::Partial),
            "merged" => Ok(Self::Merged),
            "full" => Ok(Self::Full),
            other => Err(format!("input `{other}`: expected partial, merged or full")),
        }
    }
}

/// `[grounding]`: how `langshape train-grounding` trains the grounding model; command-line
/// flags override it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct GroundingParams {
    /// which grounding model to train
    pub method: Method,
    /// `part_wise` or `object_wise` (the `splits` table's columns)
    pub split_mode: String,
    /// language modes to train on (the paper's Table I: `full_data`)
    pub modes: Vec<String>,
    /// a compositional subset instead of the split: `table` or `mug` (the paper's Table III)
    pub compositional: Option<String>,
    /// with `compositional`: train on `related` or `non_related` data
    pub compositional_train: String,
    /// which cloud an example shows the model
    pub input: InputKind,
    /// points per cloud fed to the network
    pub num_points: usize,
    /// passes over the training examples
    pub epochs: u32,
    /// examples per optimiser step
    pub batch_size: usize,
    /// Adam's step size
    pub learning_rate: f64,
    /// the build seed when absent
    pub seed: Option<u64>,
    /// cap on training examples per epoch (a seeded subset each epoch)
    pub max_examples_per_epoch: Option<usize>,
    /// validation examples scored after every epoch (a fixed seeded subset) for model selection
    pub val_max_examples: usize,
    /// a BERT-family checkpoint folder (safetensors + config.json + tokenizer.json); the
    /// all-MiniLM-L6-v2 of `scripts/setup.sh` when absent
    pub encoder: Option<PathBuf>,
    /// Zero-grounding: a point is grounded when its cosine exceeds this
    pub zero_threshold: f64,
    /// Scratch-grounding's Transformer text encoder
    pub scratch_layers: usize,
    /// its attention heads
    pub scratch_heads: usize,
    /// its model width (the feed-forward block is twice as wide)
    pub scratch_d_model: usize,
    /// sentences are truncated to this many tokens (special tokens included)
    pub scratch_max_tokens: usize,
}

impl Default for GroundingParams {
    fn default() -> Self {
        Self {
            method: Method::Langpartgpd,
            split_mode: "part_wise".into(),
            modes: vec!["full_data".into()],
            compositional: None,
            compositional_train: "related".into(),
            input: InputKind::Partial,
            num_points: 2048,
            epochs: 160,
            batch_size: 128,
            learning_rate: 1e-3,
            seed: None,
            max_examples_per_epoch: None,
            val_max_examples: 1024,
            encoder: None,
            zero_threshold: 0.0,
            scratch_layers: 6,
            scratch_heads: 2,
            scratch_d_model: 128,
            scratch_max_tokens: 48,
        }
    }
}

impl GroundingParams {
    /// Checks what serde cannot; the message names the key.
    pub fn validate(&self) -> Result<(), String> {
        if !matches!(self.split_mode.as_str(), "part_wise" | "object_wise") {
            return Err(format!(
                "grounding.split_mode = `{}`: expected part_wise or object_wise",
                self.split_mode
            ));
        }
        if let Some(c) = &self.compositional
            && !matches!(c.as_str(), "table" | "mug")
        {
            return Err(format!(
                "grounding.compositional = `{c}`: expected table or mug"
            ));
        }
        if !matches!(self.compositional_train.as_str(), "related" | "non_related") {
            return Err(format!(
                "grounding.compositional_train = `{}`: expected related or non_related",
                self.compositional_train
            ));
        }
        for (key, v) in [
            ("num_points", self.num_points),
            ("batch_size", self.batch_size),
            ("scratch_layers", self.scratch_layers),
            ("scratch_heads", self.scratch_heads),
            ("scratch_max_tokens", self.scratch_max_tokens),
        ] {
            if v == 0 {
                return Err(format!("grounding.{key} must be at least 1"));
            }
        }
        if self.num_points < 512 {
            return Err(format!(
                "grounding.num_points = {}: the PointNet++ layout samples 512 centres, so at least 512",
                self.num_points
            ));
        }
        if !self.scratch_d_model.is_multiple_of(self.scratch_heads) {
            return Err(format!(
                "grounding.scratch_d_model = {} must be a multiple of scratch_heads = {}",
                self.scratch_d_model, self.scratch_heads
            ));
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return Err(format!(
                "grounding.learning_rate = {}: must be positive",
                self.learning_rate
            ));
        }
        if !self.zero_threshold.is_finite() || self.zero_threshold.abs() > 1.0 {
            return Err(format!(
                "grounding.zero_threshold = {}: a cosine, in [-1, 1]",
                self.zero_threshold
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_papers() {
        let p = GroundingParams::default();
        assert_eq!((p.epochs, p.batch_size), (160, 128));
        assert_eq!(p.learning_rate, 1e-3);
        assert_eq!(p.num_points, 2048);
        assert_eq!(p.modes, ["full_data"]);
        assert!(p.validate().is_ok());
    }

    #[test]
    fn bad_values_name_their_key() {
        let mut p = GroundingParams {
            split_mode: "partwise".into(),
            ..Default::default()
        };
        assert!(p.validate().unwrap_err().contains("grounding.split_mode"));
        p.split_mode = "object_wise".into();
        p.compositional = Some("chair".into());
        assert!(
            p.validate()
                .unwrap_err()
                .contains("grounding.compositional")
        );
        p.compositional = Some("mug".into());
        p.scratch_heads = 3;
        assert!(p.validate().unwrap_err().contains("scratch_d_model"));
        p.scratch_heads = 2;
        p.num_points = 100;
        assert!(p.validate().unwrap_err().contains("num_points"));
    }

    #[test]
    fn method_and_input_parse_their_names() {
        for m in Method::ALL {
            assert_eq!(m.as_str().parse::<Method>(), Ok(m));
        }
        assert!("bert".parse::<Method>().is_err());
        assert_eq!("merged".parse::<InputKind>(), Ok(InputKind::Merged));
        assert!("both".parse::<InputKind>().is_err());
    }
}
