//! The file scheme both models' checkpoints share: step-named weight and optimiser files,
//! then a JSON that names them, each written under a temporary name, fsynced and renamed,
//! and only then the files the new JSON does not name removed. A save killed at any point
//! leaves the previous checkpoint whole.

use std::path::{Path, PathBuf};

use candle_core::Tensor;
use candle_nn::VarMap;

use crate::Adam;

/// A checkpoint file that could not be written or removed.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointFileError {
    /// A file could not be written, read or removed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A checkpoint's JSON could not be encoded or decoded.
    #[error("{path}: {source}")]
    Json {
        /// The JSON file.
        path: PathBuf,
        /// serde_json's error.
        source: serde_json::Error,
    },
    /// candle could not save or load a tensor file.
    #[error("candle: {0}")]
    Candle(#[from] candle_core::Error),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointFileError + '_ {
    move |source| CheckpointFileError::Io {
        path: path.to_owned(),
        source,
    }
}

fn sync(path: &Path) -> Result<(), CheckpointFileError> {
    std::fs::File::open(path)
        .and_then(|f| f.sync_all())
        .map_err(io(path))
}

/// Writes `dir/name` through a fsynced temporary in `dir`.
fn commit(
    dir: &Path,
    name: &str,
    write: impl FnOnce(&Path) -> Result<(), CheckpointFileError>,
) -> Result<(), CheckpointFileError> {
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    write(&tmp)?;
    sync(&tmp)?;
    let path = dir.join(name);
    std::fs::rename(&tmp, &path).map_err(io(&path))
}

/// The progress a checkpoint records (both models' JSON carry it).
#[derive(Debug, Clone)]
pub struct CheckpointInfo<'a> {
    /// The caller's digest of the training data.
    pub dataset_fingerprint: &'a str,
    /// Epochs completed.
    pub epoch: u32,
    /// Optimiser steps completed (the `STEP` of the file names).
    pub step: u64,
    /// The caller's record of how it was trained (options, validation history).
    pub training: serde_json::Value,
}

/// The step files a checkpoint's JSON names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StepFiles {
    /// `model-STEP.safetensors`, beside the JSON.
    pub weights_file: String,
    /// `optimizer-STEP.safetensors`, when the optimiser's moments were saved.
    pub optimizer_file: Option<String>,
}

/// Writes `model-STEP.safetensors` (every variable of `varmap`) and, with an optimiser,
/// `optimizer-STEP.safetensors` (its moments) into `dir` (created if missing).
pub fn save_step_files(
    dir: &Path,
    step: u64,
    varmap: &VarMap,
    optimizer: Option<&Adam>,
) -> Result<StepFiles, CheckpointFileError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let weights_file = format!("model-{step:08}.safetensors");
    commit(dir, &weights_file, |tmp| Ok(varmap.save(tmp)?))?;
    let optimizer_file = match optimizer {
        Some(adam) => {
            let name = format!("optimizer-{step:08}.safetensors");
            commit(dir, &name, |tmp| {
                Ok(candle_core::safetensors::save(&adam.state(), tmp)?)
            })?;
            Some(name)
        }
        None => None,
    };
    Ok(StepFiles {
        weights_file,
        optimizer_file,
    })
}

/// Commits the checkpoint's JSON `text` as `dir/meta_file` (the checkpoint is then the new
/// one), then removes the weight and optimiser files and temporaries it does not name.
pub fn commit_meta(
    dir: &Path,
    meta_file: &str,
    text: &str,
    files: &StepFiles,
) -> Result<(), CheckpointFileError> {
    commit(dir, meta_file, |tmp| {
        std::fs::write(tmp, format!("{text}\n")).map_err(io(tmp))
    })?;
    sync(dir)?;
    let keep = [
        Some(files.weights_file.as_str()),
        files.optimizer_file.as_deref(),
    ];
    for entry in std::fs::read_dir(dir).map_err(io(dir))? {
        let entry = entry.map_err(io(dir))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        // `model.safetensors`: a scorer checkpoint from before step-named files.
        let ours = (name.starts_with("model") || name.starts_with("optimizer-"))
            && name.ends_with(".safetensors")
            || name.starts_with('.') && name.contains(".tmp-");
        if ours && entry.path().is_file() && !keep.contains(&Some(name.as_str())) {
            std::fs::remove_file(entry.path()).map_err(io(&entry.path()))?;
        }
    }
    Ok(())
}

/// Commits `meta` as pretty JSON in `dir/meta_file` through [`commit_meta`].
pub fn write_meta<M: serde::Serialize>(
    dir: &Path,
    meta_file: &str,
    meta: &M,
    files: &StepFiles,
) -> Result<(), CheckpointFileError> {
    let text = serde_json::to_string_pretty(meta).map_err(|source| CheckpointFileError::Json {
        path: dir.join(meta_file),
        source,
    })?;
    commit_meta(dir, meta_file, &text, files)
}

/// Reads a checkpoint's JSON `dir/meta_file` (no weights).
pub fn read_meta<M: serde::de::DeserializeOwned>(
    dir: &Path,
    meta_file: &str,
) -> Result<M, CheckpointFileError> {
    let path = dir.join(meta_file);
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    serde_json::from_str(&text).map_err(|source| CheckpointFileError::Json { path, source })
}

/// The optimiser moments a checkpoint saved (none when it names no optimiser file), for
/// [`Adam::load_state`].
pub fn load_optimizer_file(
    dir: &Path,
    optimizer_file: Option<&str>,
    device: &candle_core::Device,
) -> Result<Option<std::collections::HashMap<String, Tensor>>, CheckpointFileError> {
    optimizer_file
        .map(|name| Ok(candle_core::safetensors::load(dir.join(name), device)?))
        .transpose()
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Device};
    use candle_nn::{Init, VarBuilder};

    #[test]
    fn a_new_checkpoint_replaces_the_old_step_files_only_after_its_meta() {
        let dir = tempfile::tempdir().unwrap();
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        vb.get_with_hints(3, "w", Init::Const(1.0)).unwrap();
        let names = || {
            let mut n: Vec<String> = std::fs::read_dir(dir.path())
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            n.sort();
            n
        };
        let first = save_step_files(dir.path(), 3, &varmap, None).unwrap();
        commit_meta(dir.path(), "checkpoint.json", "{}", &first).unwrap();
        // A legacy weights file and a stray temporary are ours to clean; `notes.txt` is not.
        std::fs::write(dir.path().join("model.safetensors"), b"x").unwrap();
        std::fs::write(dir.path().join(".model-9.tmp-1"), b"x").unwrap();
        std::fs::write(dir.path().join("notes.txt"), b"x").unwrap();
        let adam = Adam::new(
            varmap
                .all_vars()
                .into_iter()
                .map(|v| ("w".into(), v))
                .collect(),
            crate::AdamParams::with_learning_rate(0.1),
        )
        .unwrap();
        let second = save_step_files(dir.path(), 4, &varmap, Some(&adam)).unwrap();
        // Killed here: the old checkpoint's files are all still there.
        assert!(names().contains(&first.weights_file));
        commit_meta(dir.path(), "checkpoint.json", "{}", &second).unwrap();
        assert_eq!(
            names(),
            [
                "checkpoint.json",
                "model-00000004.safetensors",
                "notes.txt",
                "optimizer-00000004.safetensors"
            ]
        );
        let state = load_optimizer_file(dir.path(), second.optimizer_file.as_deref(), &Device::Cpu)
            .unwrap()
            .unwrap();
        assert_eq!(state.len(), 2);
        assert!(
            load_optimizer_file(dir.path(), None, &Device::Cpu)
                .unwrap()
                .is_none()
        );
    }
}
