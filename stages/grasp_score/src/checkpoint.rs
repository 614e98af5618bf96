//! Scorer checkpoints: `model.safetensors` (every trainable variable by name) beside
//! `checkpoint.json` (the network's [`ScorerConfig`], the gripper whose closing region the
//! crops used, the caller's dataset fingerprint and training progress).
//!
//! Each file is written under a temporary name in the folder, fsynced and renamed, the JSON
//! last, then the folder is fsynced: a reader that finds `checkpoint.json` finds the weights
//! it describes, and a killed save leaves the previous checkpoint readable.

use std::io::Write as _;
use std::path::Path;

use candle_core::Device;
use langshape_geometry::gripper::GripperConfig;
use serde::{Deserialize, Serialize};

use crate::{ScoreError, ScorerConfig, ScorerModel};

pub const CHECKPOINT_VERSION: u32 = 1;
/// What `checkpoint.json`'s `model` says, so a grounding checkpoint is not taken for a scorer.
pub const MODEL_KIND: &str = "langshape-grasp-scorer";
pub const WEIGHTS_FILE: &str = "model.safetensors";
pub const META_FILE: &str = "checkpoint.json";

/// What `checkpoint.json` records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    pub model: String,
    pub checkpoint_version: u32,
    pub config: ScorerConfig,
    /// The gripper of the training data: its closing region defines the crop at inference.
    pub gripper: GripperConfig,
    /// The caller's digest of the training data (the pipeline: SHA-256 of dataset.json).
    pub dataset_fingerprint: String,
    /// Epochs and optimiser steps completed.
    pub epoch: u32,
    pub step: u64,
    /// The caller's training options and last metrics, kept for the record.
    #[serde(default)]
    pub training: serde_json::Value,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ScoreError + '_ {
    move |source| ScoreError::Io {
        path: path.to_owned(),
        source,
    }
}

fn sync_file(path: &Path) -> Result<(), ScoreError> {
    std::fs::File::open(path)
        .and_then(|f| f.sync_all())
        .map_err(io(path))
}

/// Writes the model's weights and the metadata into `dir` (created if missing).
pub fn save_checkpoint(
    model: &ScorerModel,
    gripper: &GripperConfig,
    dir: &Path,
    dataset_fingerprint: &str,
    epoch: u32,
    step: u64,
    training: serde_json::Value,
) -> Result<CheckpointMeta, ScoreError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let meta = CheckpointMeta {
        model: MODEL_KIND.to_owned(),
        checkpoint_version: CHECKPOINT_VERSION,
        config: model.config.clone(),
        gripper: gripper.clone(),
        dataset_fingerprint: dataset_fingerprint.to_owned(),
        epoch,
        step,
        training,
    };
    let pid = std::process::id();
    let weights = dir.join(WEIGHTS_FILE);
    let weights_tmp = dir.join(format!(".{WEIGHTS_FILE}.tmp-{pid}"));
    model.varmap.save(&weights_tmp)?;
    sync_file(&weights_tmp)?;
    std::fs::rename(&weights_tmp, &weights).map_err(io(&weights))?;
    let meta_path = dir.join(META_FILE);
    let meta_tmp = dir.join(format!(".{META_FILE}.tmp-{pid}"));
    let text = serde_json::to_string_pretty(&meta).map_err(|source| ScoreError::Json {
        path: meta_path.clone(),
        source,
    })?;
    let mut f = std::fs::File::create(&meta_tmp).map_err(io(&meta_tmp))?;
    f.write_all(text.as_bytes())
        .and_then(|()| f.write_all(b"\n"))
        .and_then(|()| f.sync_all())
        .map_err(io(&meta_tmp))?;
    std::fs::rename(&meta_tmp, &meta_path).map_err(io(&meta_path))?;
    sync_file(dir)?;
    Ok(meta)
}

/// Reads `checkpoint.json` alone (no weights).
pub fn read_meta(dir: &Path) -> Result<CheckpointMeta, ScoreError> {
    let meta_path = dir.join(META_FILE);
    let text = std::fs::read_to_string(&meta_path).map_err(io(&meta_path))?;
    let meta: CheckpointMeta = serde_json::from_str(&text).map_err(|source| ScoreError::Json {
        path: meta_path.clone(),
        source,
    })?;
    if meta.model != MODEL_KIND {
        return Err(ScoreError::Config(format!(
            "{}: a `{}` checkpoint, not a grasp scorer (train one with langshape train-scorer)",
            meta_path.display(),
            meta.model
        )));
    }
    if meta.checkpoint_version != CHECKPOINT_VERSION {
        return Err(ScoreError::Config(format!(
            "{}: checkpoint version {} (this build reads {CHECKPOINT_VERSION}); retrain it",
            meta_path.display(),
            meta.checkpoint_version
        )));
    }
    Ok(meta)
}

/// Rebuilds the model a checkpoint folder describes and loads its weights.
pub fn load_checkpoint(
    dir: &Path,
    device: &Device,
) -> Result<(ScorerModel, CheckpointMeta), ScoreError> {
    let meta = read_meta(dir)?;
    let mut model = ScorerModel::new(meta.config.clone(), device)?;
    // VarMap::load overwrites every existing variable by name and fails on a missing one, so
    // weights of another architecture cannot load half-way
    let weights = dir.join(WEIGHTS_FILE);
    model.varmap.load(&weights).map_err(|e| {
        ScoreError::Config(format!(
            "{}: {e} (the weights do not match checkpoint.json)",
            weights.display()
        ))
    })?;
    Ok((model, meta))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::EncoderKind;

    fn weights(model: &ScorerModel) -> Vec<(String, Vec<f32>)> {
        model.named_values()
    }

    #[test]
    fn checkpoint_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let mut config = ScorerConfig::new(EncoderKind::PointNetPlusPlus);
        config.num_points = 32;
        config.sa[0].npoint = Some(8);
        config.sa[1].npoint = Some(4);
        let model = ScorerModel::new(config.clone(), &Device::Cpu).unwrap();
        // move one variable off its seeded init, so a load that merely re-initialised from the
        // config's seed would not pass
        let (_, first) = model.sorted_vars().unwrap().remove(0);
        first.set(&(first.as_tensor() + 1.5).unwrap()).unwrap();
        let gripper = GripperConfig {
            max_opening_m: 0.07,
            ..GripperConfig::default()
        };
        let training = serde_json::json!({"split_mode": "part_wise"});
        let saved =
            save_checkpoint(&model, &gripper, dir.path(), "sha256:abc", 2, 40, training).unwrap();
        let (loaded, meta) = load_checkpoint(dir.path(), &Device::Cpu).unwrap();
        assert_eq!(meta, saved);
        assert_eq!(meta.gripper.max_opening_m, 0.07);
        assert_eq!((meta.epoch, meta.step), (2, 40));
        assert_eq!(meta.training["split_mode"], "part_wise");
        assert_eq!(weights(&loaded), weights(&model));
        // no temp files are left behind
        let names: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names.len(), 2, "{names:?}");
        // another model's checkpoint replaces it
        config.seed += 1;
        let other = ScorerModel::new(config, &Device::Cpu).unwrap();
        save_checkpoint(
            &other,
            &gripper,
            dir.path(),
            "x",
            0,
            0,
            serde_json::Value::Null,
        )
        .unwrap();
        let (loaded, _) = load_checkpoint(dir.path(), &Device::Cpu).unwrap();
        assert_eq!(weights(&loaded), weights(&other));
        assert!(load_checkpoint(&dir.path().join("missing"), &Device::Cpu).is_err());
        // a checkpoint of another model kind is refused by name
        let text = std::fs::read_to_string(dir.path().join(META_FILE)).unwrap();
        std::fs::write(
            dir.path().join(META_FILE),
            text.replace(MODEL_KIND, "langshape-grounding"),
        )
        .unwrap();
        let Err(e) = load_checkpoint(dir.path(), &Device::Cpu) else {
            panic!("a grounding checkpoint loaded as a scorer");
        };
        let e = e.to_string();
        assert!(e.contains("not a grasp scorer"), "{e}");
    }
}
