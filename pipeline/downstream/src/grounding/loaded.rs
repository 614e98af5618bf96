//! A trained grounding model loaded for evaluation and inference: its record, its network and its
//! sentence encoder.

use crate::grounding::Example;
use crate::grounding::Examples;
use crate::grounding::Grounder;
use crate::grounding::Net;
use crate::grounding::TrainingRecord;
use crate::grounding::View;
use crate::grounding::model_dir;
use crate::input::encoder_dir;
use anyhow::Context;
use anyhow::Result;
use candle_core::Device;
use langshape_grounding::CheckpointMeta;
use langshape_grounding::read_meta;
use std::path::Path;
use std::path::PathBuf;

/// A trained model loaded for evaluation or inference.
pub struct LoadedModel {
    /// How the model was trained (method, split, modes, seed, history), from `checkpoint.json`.
    pub record: TrainingRecord,
    /// The checkpoint's metadata: network configuration, epoch, dataset fingerprint.
    pub meta: CheckpointMeta,
    /// The folder the model was loaded from (`best/` when present).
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

    /// Points per cloud the network takes.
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
