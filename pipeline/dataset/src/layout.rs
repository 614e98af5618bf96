//! The dataset application's files in a build folder, beside the engine's shards and markers.

use std::path::PathBuf;

use langshape_engine::BuildDir;

/// The dataset's own paths of a build folder.
pub trait DatasetPaths {
    /// `_state/manifest.json`: the manifest this folder was last built with.
    fn manifest_copy(&self) -> PathBuf;
    /// `_state/source_issues.json`: objects the source scan rejected.
    fn source_issues(&self) -> PathBuf;
    /// `source/`: the procedural source tree of this build.
    fn source_tree(&self) -> PathBuf;
    /// `dataset.json`: the description of a finalized build.
    fn dataset_json(&self) -> PathBuf;
}

impl DatasetPaths for BuildDir {
    fn manifest_copy(&self) -> PathBuf {
        self.state().join("manifest.json")
    }

    fn source_issues(&self) -> PathBuf {
        self.state().join("source_issues.json")
    }

    fn source_tree(&self) -> PathBuf {
        self.root.join("source")
    }

    fn dataset_json(&self) -> PathBuf {
        self.root.join("dataset.json")
    }
}
