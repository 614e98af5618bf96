//! Scorer checkpoints: `model-STEP.safetensors` (every trainable variable by name),
//! `optimizer-STEP.safetensors` (Adam's moments) and `checkpoint.json` (the network's
//! [`ScorerConfig`], the gripper whose closing region the crops used, the caller's dataset
//! fingerprint, training progress and which step files it describes).
//!
//! The files follow [`langshape_nn::files`]' scheme (each fsynced and renamed, the JSON last,
//! stale step files removed after it): a save killed at any point leaves the previous
//! checkpoint whole. A checkpoint from before the step names (`model.safetensors`, no
//! optimiser state, 2026-12-21 and earlier) is refused with the command that retrains it.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{Device, Tensor};
use langshape_geometry::gripper::GripperConfig;
use langshape_nn::Adam;
pub use langshape_nn::files::CheckpointInfo;
use langshape_nn::files::{load_optimizer_file, save_step_files, write_meta};
use serde::{Deserialize, Serialize};

use crate::{ScoreError, ScorerConfig, ScorerModel};

/// Version of the checkpoint layout; [`read_meta`] refuses any other.
pub const CHECKPOINT_VERSION: u32 = 1;
/// What `checkpoint.json`'s `model` says, so a grounding checkpoint is not taken for a scorer.
pub const MODEL_KIND: &str = "langshape-grasp-scorer";
/// The checkpoint's JSON, written last.
pub const META_FILE: &str = "checkpoint.json";

/// What `checkpoint.json` records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// [`MODEL_KIND`], which [`read_meta`] checks.
    pub model: String,
    /// [`CHECKPOINT_VERSION`] when written.
    pub checkpoint_version: u32,
    /// The network, to rebuild it before loading the weights.
    pub config: ScorerConfig,
    /// The gripper of the training data: its closing region defines the crop at inference.
    pub gripper: GripperConfig,
    /// The caller's digest of the training data (the pipeline: SHA-256 of dataset.json).
    pub dataset_fingerprint: String,
    /// Epochs and optimiser steps completed.
    pub epoch: u32,
    /// Optimiser steps completed (the `STEP` of the step files).
    pub step: u64,
    /// The weights file beside this one (empty in a checkpoint from before step-named files,
    /// which is refused).
    #[serde(default)]
    pub weights_file: String,
    /// Adam's moments after `step` updates (absent when saved without the optimiser, and in
    /// checkpoints from before they were kept).
    #[serde(default)]
    pub optimizer_file: Option<String>,
    /// The caller's training options and last metrics, kept for the record.
    #[serde(default)]
    pub training: serde_json::Value,
}

/// Writes the model's weights, the optimiser's moments (if given) and the metadata into
/// `dir` (created if missing), with [`langshape_nn::files`]' scheme.
pub fn save_checkpoint(
    model: &ScorerModel,
    optimizer: Option<&Adam>,
    gripper: &GripperConfig,
    dir: &Path,
    info: CheckpointInfo<'_>,
) -> Result<CheckpointMeta, ScoreError> {
    let files = save_step_files(dir, info.step, &model.varmap, optimizer)?;
    let meta = CheckpointMeta {
        model: MODEL_KIND.to_owned(),
        checkpoint_version: CHECKPOINT_VERSION,
        config: model.config.clone(),
        gripper: gripper.clone(),
        dataset_fingerprint: info.dataset_fingerprint.to_owned(),
        epoch: info.epoch,
        step: info.step,
        weights_file: files.weights_file.clone(),
        optimizer_file: files.optimizer_file.clone(),
        training: info.training,
    };
    write_meta(dir, META_FILE, &meta, &files)?;
    Ok(meta)
}

/// Reads `checkpoint.json` alone (no weights).
pub fn read_meta(dir: &Path) -> Result<CheckpointMeta, ScoreError> {
    let meta_path = dir.join(META_FILE);
    let meta: CheckpointMeta = langshape_nn::files::read_meta(dir, META_FILE)?;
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
    if meta.weights_file.is_empty() {
        return Err(ScoreError::Config(format!(
            "{}: a scorer checkpoint from before step-named weight files (2026-12-21 or earlier), which this version no longer reads; retrain it with langshape train-scorer",
            meta_path.display()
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
    let weights = dir.join(&meta.weights_file);
    model.varmap.load(&weights).map_err(|e| {
        ScoreError::Config(format!(
            "{}: {e} (the weights do not match checkpoint.json)",
            weights.display()
        ))
    })?;
    Ok((model, meta))
}

/// The optimiser moments a checkpoint saved (none in one saved without them), for
/// [`crate::Trainer::restore_optimizer`].
pub fn load_optimizer_state(
    dir: &Path,
    meta: &CheckpointMeta,
    device: &Device,
) -> Result<Option<HashMap<String, Tensor>>, ScoreError> {
    Ok(load_optimizer_file(
        dir,
        meta.optimizer_file.as_deref(),
        device,
    )?)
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
        let info = |dataset_fingerprint, epoch, step, training| CheckpointInfo {
            dataset_fingerprint,
            epoch,
            step,
            training,
        };
        let training = serde_json::json!({"split_mode": "part_wise"});
        let saved = save_checkpoint(
            &model,
            None,
            &gripper,
            dir.path(),
            info("sha256:abc", 2, 40, training),
        )
        .unwrap();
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
            None,
            &gripper,
            dir.path(),
            info("x", 3, 41, serde_json::Value::Null),
        )
        .unwrap();
        let (loaded, _) = load_checkpoint(dir.path(), &Device::Cpu).unwrap();
        assert_eq!(weights(&loaded), weights(&other));
        // the previous step's weights are gone once the new meta names its own
        let mut names: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, [META_FILE, "model-00000041.safetensors"]);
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

    #[test]
    fn a_checkpoint_from_before_step_named_files_is_refused_with_the_retraining_command() {
        let dir = tempfile::tempdir().unwrap();
        let model =
            ScorerModel::new(ScorerConfig::new(EncoderKind::PointNet), &Device::Cpu).unwrap();
        let info = CheckpointInfo {
            dataset_fingerprint: "d",
            epoch: 1,
            step: 7,
            training: serde_json::Value::Null,
        };
        let meta =
            save_checkpoint(&model, None, &GripperConfig::default(), dir.path(), info).unwrap();
        // What such a folder held: `model.safetensors` and a JSON naming no file.
        std::fs::rename(
            dir.path().join(&meta.weights_file),
            dir.path().join("model.safetensors"),
        )
        .unwrap();
        let mut json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join(META_FILE)).unwrap())
                .unwrap();
        let o = json.as_object_mut().unwrap();
        o.remove("weights_file");
        o.remove("optimizer_file");
        std::fs::write(dir.path().join(META_FILE), json.to_string()).unwrap();
        let Err(e) = load_checkpoint(dir.path(), &Device::Cpu) else {
            panic!("a checkpoint without step-named files loaded");
        };
        let e = e.to_string();
        assert!(e.contains("retrain it with langshape train-scorer"), "{e}");
    }
}
