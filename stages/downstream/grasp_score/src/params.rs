//! The scorer's training settings as a manifest section (`[grasp_score]`), every field
//! defaulted to the paper's PointNetGPD training (batch 64, 60 epochs, lr 5e-3).

use serde::{Deserialize, Serialize};

use crate::EncoderKind;

/// Where the training examples come from.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum ExampleSource {
    /// The build's labelled grasps (`grasps` with `grasp_labels`: sampled on the mesh and
    /// tried in the labels' table-less scene), each cropped from one partial view.
    #[default]
    Dataset,
    /// The detector's candidates on one partial view of each (object, part) of the split,
    /// sampled in the part's ground-truth region and each tried in MuJoCo on the view's
    /// table: PointNetGPD's own recipe (candidates from the sampler on observed clouds),
    /// the distribution the benchmark scores.
    Detected,
}

impl std::str::FromStr for ExampleSource {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "dataset" => Ok(Self::Dataset),
            "detected" => Ok(Self::Detected),
            o => Err(format!("examples `{o}`: expected dataset or detected")),
        }
    }
}

/// `[grasp_score]`: how `langshape train-scorer` trains; command-line flags override it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ScorerParams {
    /// part_wise or object_wise: whose train split supplies the examples.
    pub split_mode: String,
    /// Passes over the training examples.
    pub epochs: u32,
    /// Crops per optimiser step.
    pub batch_size: usize,
    /// Adam's step size.
    pub learning_rate: f64,
    /// Seed of a fresh model's weights and of the crops and batch order.
    pub seed: u64,
    /// Network of a fresh model (a resumed one keeps its checkpoint's).
    pub encoder: EncoderKind,
    /// Points per crop, resampled with a seed.
    pub num_points: usize,
    /// Cap on training examples per epoch (a quick run on a big build); none: all.
    pub max_examples_per_epoch: Option<usize>,
    /// The examples: the dataset's labelled grasps, or detected candidates tried on the
    /// views' tables.
    pub examples: ExampleSource,
}

impl Default for ScorerParams {
    fn default() -> Self {
        Self {
            split_mode: "part_wise".into(),
            epochs: 60,
            batch_size: 64,
            learning_rate: 5e-3,
            seed: 2026,
            encoder: EncoderKind::PointNet,
            num_points: 256,
            max_examples_per_epoch: None,
            examples: ExampleSource::Dataset,
        }
    }
}

impl ScorerParams {
    /// Checks ranges; the message names the field (`epochs must be ...`).
    pub fn validate(&self) -> Result<(), String> {
        if !matches!(self.split_mode.as_str(), "part_wise" | "object_wise") {
            return Err(format!(
                "split_mode `{}`: expected part_wise or object_wise",
                self.split_mode
            ));
        }
        if !(1..=100_000).contains(&self.epochs) {
            return Err(format!("epochs must be in 1..=100000, got {}", self.epochs));
        }
        if !(1..=65_536).contains(&self.batch_size) {
            return Err(format!(
                "batch_size must be in 1..=65536, got {}",
                self.batch_size
            ));
        }
        if !(self.learning_rate.is_finite()
            && self.learning_rate > 0.0
            && self.learning_rate < 10.0)
        {
            return Err(format!(
                "learning_rate must be in (0, 10), got {}",
                self.learning_rate
            ));
        }
        if !(16..=8192).contains(&self.num_points) {
            return Err(format!(
                "num_points must be in 16..=8192, got {}",
                self.num_points
            ));
        }
        if self.max_examples_per_epoch == Some(0) {
            return Err("max_examples_per_epoch must be at least 1 (or left out)".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_papers_and_bad_fields_are_named() {
        let p = ScorerParams::default();
        p.validate().unwrap();
        assert_eq!((p.batch_size, p.epochs, p.learning_rate), (64, 60, 5e-3));
        let e = ScorerParams {
            batch_size: 0,
            ..ScorerParams::default()
        }
        .validate()
        .unwrap_err();
        assert!(e.contains("batch_size"), "{e}");
        let e = ScorerParams {
            split_mode: "by_part".into(),
            ..ScorerParams::default()
        }
        .validate()
        .unwrap_err();
        assert!(e.contains("split_mode"), "{e}");
    }
}
