//! The engine's part of a build folder's layout: table shards, completion markers, run state.

use std::path::{Path, PathBuf};

/// A build output folder.
#[derive(Debug, Clone)]
pub struct BuildDir {
    /// The folder itself.
    pub root: PathBuf,
}

/// `shard-00003-of-00016`
pub fn shard_stem(index: u32, count: u32) -> String {
    format!("shard-{index:05}-of-{count:05}")
}

impl BuildDir {
    /// The build folder at `root`.
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    /// `_state/`: markers, locks and run state.
    pub fn state(&self) -> PathBuf {
        self.root.join("_state")
    }

    /// `_state/quarantine.jsonl`: every quarantined object.
    pub fn quarantine(&self) -> PathBuf {
        self.state().join("quarantine.jsonl")
    }

    /// The completion marker of one (stage, shard).
    pub fn marker(&self, stage: &str, index: u32, count: u32) -> PathBuf {
        self.state()
            .join(stage)
            .join(format!("{}.done.json", shard_stem(index, count)))
    }

    /// Relative path of a table shard: public tables at the top, internal ones under `_work/`.
    pub fn table_rel(table: &str, public: bool, index: u32, count: u32) -> PathBuf {
        let file = format!("{}.parquet", shard_stem(index, count));
        if public {
            Path::new(table).join(file)
        } else {
            Path::new("_work").join(table).join(file)
        }
    }

    /// Absolute path of a table shard.
    pub fn table(&self, table: &str, public: bool, index: u32, count: u32) -> PathBuf {
        self.root.join(Self::table_rel(table, public, index, count))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        let d = BuildDir::new("/b");
        assert_eq!(
            d.table("clouds", true, 3, 16),
            PathBuf::from("/b/clouds/shard-00003-of-00016.parquet")
        );
        assert_eq!(
            d.table("ingest", false, 0, 1),
            PathBuf::from("/b/_work/ingest/shard-00000-of-00001.parquet")
        );
        assert_eq!(
            d.marker("render", 1, 2),
            PathBuf::from("/b/_state/render/shard-00001-of-00002.done.json")
        );
    }
}
