//! Checkpoints of the grounding model: `model-STEP.safetensors` (every trainable variable by
//! name), `optimizer-STEP.safetensors` (Adam's moments) and `checkpoint.json` (the
//! [`GroundingConfig`] to rebuild the network, the fingerprint of the dataset it was trained
//! on, training progress and the caller's record of how it was trained).
//!
//! The weight files carry the step in their names and `checkpoint.json`, written last, says
//! which ones it describes ([`langshape_nn::files`]): a save killed at any point leaves the
//! previous checkpoint whole, and stale step files are removed only after the rename.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::{GroundingConfig, GroundingError, GroundingModel};
use langshape_nn::Adam;
pub use langshape_nn::files::CheckpointInfo;
use langshape_nn::files::{load_optimizer_file, save_step_files, write_meta};

/// Version of the checkpoint layout; [`read_meta`] refuses any other.
pub const CHECKPOINT_VERSION: u32 = 2;
/// The checkpoint's JSON, written last.
pub const META_FILE: &str = "checkpoint.json";

/// What `checkpoint.json` records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// [`CHECKPOINT_VERSION`] when written
    pub checkpoint_version: u32,
    /// the network, to rebuild it before loading the weights
    pub config: GroundingConfig,
    /// the caller's digest of the training data (the pipeline: the dataset's fingerprints)
    pub dataset_fingerprint: String,
    /// epochs and optimiser steps completed
    pub epoch: u32,
    /// optimiser steps completed (the `STEP` of the step files)
    pub step: u64,
    /// the weights file beside this one
    pub weights_file: String,
    /// Adam's moments after `step` updates (absent for a model saved without its optimiser)
    pub optimizer_file: Option<String>,
    /// how the caller trained it (method, split, hyper-parameters, validation history)
    #[serde(default)]
    pub training: serde_json::Value,
}

/// Writes the model's weights, the optimiser's moments (if given) and the meta into `dir`
/// (created if missing), with [`langshape_nn::files`]' scheme.
pub fn save_checkpoint(
    model: &GroundingModel,
    optimizer: Option<&Adam>,
    dir: &Path,
    info: CheckpointInfo<'_>,
) -> Result<CheckpointMeta, GroundingError> {
    let files = save_step_files(dir, info.step, &model.varmap, optimizer)?;
    let meta = CheckpointMeta {
        checkpoint_version: CHECKPOINT_VERSION,
        config: model.config.clone(),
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

/// Reads `checkpoint.json` alone (config, fingerprint, training record).
pub fn read_meta(dir: &Path) -> Result<CheckpointMeta, GroundingError> {
    let meta_path = dir.join(META_FILE);
    let meta: CheckpointMeta = langshape_nn::files::read_meta(dir, META_FILE)?;
    if meta.checkpoint_version != CHECKPOINT_VERSION {
        return Err(GroundingError::Config(format!(
            "{}: checkpoint version {} (this build reads {CHECKPOINT_VERSION}; retrain the model)",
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
) -> Result<(GroundingModel, CheckpointMeta), GroundingError> {
    let meta = read_meta(dir)?;
    let mut model = GroundingModel::new(meta.config.clone(), device)?;
    // VarMap::load overwrites every existing variable by name and fails on a missing one,
    // so a checkpoint of another architecture cannot load half its weights silently
    model.varmap.load(dir.join(&meta.weights_file))?;
    Ok((model, meta))
}

/// The optimiser moments a checkpoint saved, for [`Adam::load_state`].
pub fn load_optimizer_state(
    dir: &Path,
    meta: &CheckpointMeta,
    device: &Device,
) -> Result<Option<HashMap<String, Tensor>>, GroundingError> {
    Ok(load_optimizer_file(
        dir,
        meta.optimizer_file.as_deref(),
        device,
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{FpConfig, SaConfig};

    fn config(seed: u64) -> GroundingConfig {
        GroundingConfig {
            num_points: 64,
            sa: vec![
                SaConfig {
                    npoint: Some(16),
                    radius: 0.5,
                    nsample: 4,
                    mlp: vec![8],
                },
                SaConfig {
                    npoint: None,
                    radius: 0.0,
                    nsample: 0,
                    mlp: vec![16],
                },
            ],
            fp: vec![FpConfig { mlp: vec![16] }, FpConfig { mlp: vec![8] }],
            text_embedding_dim: 6,
            text_hidden_dim: 8,
            sentence_feature_dim: 4,
            fusion_mlp: vec![8],
            seed,
            batch_norm: false,
        }
    }

    fn weights(model: &GroundingModel) -> Vec<(String, Vec<f32>)> {
        model
            .sorted_vars()
            .unwrap()
            .into_iter()
            .map(|(n, v)| {
                (
                    n,
                    v.as_tensor()
                        .flatten_all()
                        .unwrap()
                        .to_vec1::<f32>()
                        .unwrap(),
                )
            })
            .collect()
    }

    #[test]
    fn checkpoint_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let model = GroundingModel::new(config(3), &Device::Cpu).unwrap();
        // move one variable off its seeded init, so a load that merely re-initialised from
        // the config's seed would not pass
        let (_, first) = model.sorted_vars().unwrap().remove(0);
        first.set(&(first.as_tensor() + 1.5).unwrap()).unwrap();
        let info = |fp, epoch, step| CheckpointInfo {
            dataset_fingerprint: fp,
            epoch,
            step,
            training: serde_json::json!({"method": "test"}),
        };
        let adam = Adam::new(
            model.sorted_vars().unwrap(),
            langshape_nn::AdamParams::with_learning_rate(1e-3),
        )
        .unwrap();
        let saved =
            save_checkpoint(&model, Some(&adam), dir.path(), info("sha256:abc", 2, 40)).unwrap();
        let state = load_optimizer_state(dir.path(), &saved, &Device::Cpu)
            .unwrap()
            .unwrap();
        assert_eq!(state.len(), 2 * model.sorted_vars().unwrap().len());
        let (loaded, meta) = load_checkpoint(dir.path(), &Device::Cpu).unwrap();
        assert_eq!(meta, saved);
        assert_eq!(meta.dataset_fingerprint, "sha256:abc");
        assert_eq!((meta.epoch, meta.step), (2, 40));
        // the loaded weights are the saved (perturbed) ones; a second save replaces them
        assert_eq!(weights(&loaded), weights(&model));
        let other = GroundingModel::new(config(4), &Device::Cpu).unwrap();
        save_checkpoint(&other, None, dir.path(), info("sha256:def", 0, 0)).unwrap();
        let (loaded, meta) = load_checkpoint(dir.path(), &Device::Cpu).unwrap();
        assert_eq!(meta.optimizer_file, None);
        assert_eq!(meta.training["method"], "test");
        // only the committed step's file is left
        let names: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names.len(), 2, "{names:?}");
        assert_eq!(weights(&loaded), weights(&other));
        assert_ne!(weights(&loaded), weights(&model));
        assert!(load_checkpoint(&dir.path().join("missing"), &Device::Cpu).is_err());
    }

    #[test]
    fn batch_norm_running_statistics_survive_a_checkpoint() {
        let dir = tempfile::tempdir().unwrap();
        let mut c = config(3);
        c.batch_norm = true;
        let model = GroundingModel::new(c, &Device::Cpu).unwrap();
        // a running variance off its start of 1, as training leaves it
        let vars = model.sorted_vars().unwrap();
        let (_, running) = vars
            .iter()
            .find(|(n, _)| n.ends_with("running_var"))
            .unwrap();
        running.set(&(running.as_tensor() * 3.0).unwrap()).unwrap();
        let info = CheckpointInfo {
            dataset_fingerprint: "sha256:abc",
            epoch: 1,
            step: 5,
            training: serde_json::json!({}),
        };
        save_checkpoint(&model, None, dir.path(), info).unwrap();
        let (loaded, meta) = load_checkpoint(dir.path(), &Device::Cpu).unwrap();
        assert!(meta.config.batch_norm);
        assert_eq!(weights(&loaded), weights(&model));
    }
}
