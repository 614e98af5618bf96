//! The typed reader of a finished build: `dataset.json` as a struct, and every public table
//! read shard by shard from the files `dataset.json` lists (never a folder listing), so a
//! consumer in this workspace reads exactly the bytes the build vouches for.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use langshape_engine::writer::{WriterError, read_parquet, sha256_hex};
use langshape_engine::{BuildDir, StageRecord, TableEntry};
use langshape_schema::grasp_labels::{GraspLabelRecord, grasp_labels_from_batch};
use langshape_schema::grasps::{
    GraspPartRecord, GraspRecord, grasp_parts_from_batch, grasps_from_batch,
};
use langshape_schema::language::{LanguageRecord, language_from_batch};
use langshape_schema::splits::{SplitRecord, splits_from_batch};
use langshape_schema::tables::{
    MeshLabelsRecord, TableError, clouds_from_batch, mesh_labels_from_batch, objects_from_batch,
};
use langshape_schema::{CloudRecord, ObjectRecord};
use serde::{Deserialize, Serialize};

use crate::layout::DatasetPaths;
use crate::manifest::Manifest;

/// `dataset.json`: what a finalized build holds and how it was made. Field order is the
/// file's key order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetJson {
    /// The dataset schema version (`langshape_schema::SCHEMA_VERSION`).
    pub schema_version: String,
    /// The manifest's `build.name`.
    pub name: String,
    /// `langshape <version>` that finalized the build.
    pub generator: String,
    /// The build seed.
    pub seed: u64,
    /// The shard count.
    pub shards: u32,
    /// The manifest the build was made with.
    pub manifest: Manifest,
    /// Every stage with its per-shard fingerprints, in DAG order.
    pub stages: Vec<StageRecord>,
    /// Every public table: rows and shard files (path, rows, bytes, sha256).
    pub tables: BTreeMap<String, TableEntry>,
    /// Object counts.
    pub counts: Counts,
    /// Every category's part labels with their names (ShapeNet-part's 0..49 and those the
    /// source declared), so a consumer maps labels to names without langshape.
    #[serde(default)]
    pub categories: Vec<langshape_schema::CategoryLabels>,
    /// How far the grasp labels can be trusted (robust probability, flip rate, AUCs,
    /// calibration); absent in builds from before the report existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label_quality: Option<crate::label_quality::LabelQuality>,
}

/// The object counts of `dataset.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    /// Objects the source scan found.
    pub objects_in_source: u64,
    /// Objects the source scan rejected.
    pub source_issues: u64,
    /// Objects each stage completed.
    pub objects_done: BTreeMap<String, u64>,
    /// Objects each stage quarantined.
    pub quarantined: BTreeMap<String, u64>,
}

impl DatasetJson {
    /// The file's text: pretty JSON with sorted keys, as every build writes it.
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        // Through a Value, whose maps are sorted: the bytes never depend on field order.
        serde_json::to_string_pretty(&serde_json::to_value(self)?)
    }
}

/// A build that cannot be read as one.
#[derive(Debug, thiserror::Error)]
pub enum ReaderError {
    /// No `dataset.json`: the build is not finished.
    #[error(
        "{path}: not a finished build ({source}); run `langshape build` (or `langshape finalize` after a multi-rank build)"
    )]
    NotFinished {
        /// The expected `dataset.json`.
        path: PathBuf,
        /// Why it could not be read.
        source: std::io::Error,
    },
    /// The categories `dataset.json` records cannot be installed in this process.
    #[error("{path}: {source}")]
    Categories {
        /// The file.
        path: PathBuf,
        /// Why.
        source: langshape_schema::CategoryError,
    },
    /// `dataset.json` is not this version's format.
    #[error("{path}: not a langshape dataset.json: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// serde_json's error.
        source: serde_json::Error,
    },
    /// The build has no such public table.
    #[error("{path}: no `{table}` table in this build (tables: {known})")]
    NoTable {
        /// The build's `dataset.json`.
        path: PathBuf,
        /// The table asked for.
        table: String,
        /// The tables it has.
        known: String,
    },
    /// A shard file could not be read.
    #[error(transparent)]
    Read(#[from] WriterError),
    /// A shard file does not hold its table's schema.
    #[error("{path}: {source}")]
    Table {
        /// The shard file.
        path: PathBuf,
        /// What does not fit.
        source: TableError,
    },
}

/// A public table's record type and its decoder.
pub trait TableRecord: Sized {
    /// The table's name in a build.
    const TABLE: &'static str;
    /// Decodes one shard's batch.
    fn from_batch(batch: &arrow::array::RecordBatch) -> Result<Vec<Self>, TableError>;
}

macro_rules! table_record {
    ($ty:ty, $name:literal, $decode:path) => {
        impl TableRecord for $ty {
            const TABLE: &'static str = $name;
            fn from_batch(batch: &arrow::array::RecordBatch) -> Result<Vec<Self>, TableError> {
                $decode(batch)
            }
        }
    };
}

table_record!(ObjectRecord, "objects", objects_from_batch);
table_record!(MeshLabelsRecord, "mesh_labels", mesh_labels_from_batch);
table_record!(CloudRecord, "clouds", clouds_from_batch);
table_record!(GraspRecord, "grasps", grasps_from_batch);
table_record!(GraspPartRecord, "grasp_parts", grasp_parts_from_batch);
table_record!(GraspLabelRecord, "grasp_labels", grasp_labels_from_batch);
table_record!(LanguageRecord, "language", language_from_batch);
table_record!(SplitRecord, "splits", splits_from_batch);

/// Reads one table file (a build's shard, or a copy of one) into records.
pub fn read_table_file<R: TableRecord>(path: &Path) -> Result<Vec<R>, ReaderError> {
    R::from_batch(&read_parquet(path)?).map_err(|source| ReaderError::Table {
        path: path.to_path_buf(),
        source,
    })
}

/// A finished build, opened through its `dataset.json`.
#[derive(Debug, Clone)]
pub struct Dataset {
    dir: BuildDir,
    doc: DatasetJson,
}

impl Dataset {
    /// Opens the build at `dir`; refuses one that is not finalized.
    pub fn open(dir: &Path) -> Result<Self, ReaderError> {
        let dir = BuildDir::new(dir);
        let path = dir.dataset_json();
        let text = std::fs::read_to_string(&path).map_err(|source| ReaderError::NotFinished {
            path: path.clone(),
            source,
        })?;
        let doc: DatasetJson = serde_json::from_str(&text).map_err(|source| ReaderError::Json {
            path: path.clone(),
            source,
        })?;
        // The lookups (names, part labels) must know the categories the source declared.
        langshape_schema::user_categories::install_table(&doc.categories)
            .map_err(|source| ReaderError::Categories { path, source })?;
        Ok(Self { dir, doc })
    }

    /// The build folder.
    pub fn root(&self) -> &Path {
        &self.dir.root
    }

    /// The build folder, as the engine names its parts.
    pub fn build_dir(&self) -> &BuildDir {
        &self.dir
    }

    /// `dataset.json`.
    pub fn doc(&self) -> &DatasetJson {
        &self.doc
    }

    /// The manifest the build was made with.
    pub fn manifest(&self) -> &Manifest {
        &self.doc.manifest
    }

    /// The data's fingerprint: SHA-256 of `dataset.json`'s `tables` entry (every shard's
    /// path, rows and sha256), so a model names exactly the bytes it was trained on. The rest
    /// (the manifest with its downstream sections, the generator version) stays out:
    /// retuning training must not make the data "other".
    pub fn fingerprint(&self) -> String {
        let text = serde_json::to_value(&self.doc.tables)
            .map(|v| v.to_string())
            .unwrap_or_default();
        format!("sha256:{}", sha256_hex(text.as_bytes()))
    }

    /// The shard files of a public table, in shard order, as `dataset.json` lists them.
    pub fn shard_paths(&self, table: &str) -> Result<Vec<PathBuf>, ReaderError> {
        let entry = self
            .doc
            .tables
            .get(table)
            .ok_or_else(|| ReaderError::NoTable {
                path: self.dir.dataset_json(),
                table: table.to_string(),
                known: self
                    .doc
                    .tables
                    .keys()
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
        Ok(entry
            .shards
            .iter()
            .map(|f| self.dir.root.join(&f.path))
            .collect())
    }

    /// A table's records, one shard at a time (each shard's rows in file order), so a
    /// consumer holds one shard in memory.
    pub fn shards<R: TableRecord>(
        &self,
    ) -> Result<impl Iterator<Item = Result<Vec<R>, ReaderError>>, ReaderError> {
        Ok(self
            .shard_paths(R::TABLE)?
            .into_iter()
            .map(|p| read_table_file::<R>(&p)))
    }

    /// Every record of a table whose `keep` holds, in shard and row order.
    pub fn read_where<R: TableRecord>(
        &self,
        mut keep: impl FnMut(&R) -> bool,
    ) -> Result<Vec<R>, ReaderError> {
        let mut out = Vec::new();
        for rows in self.shards::<R>()? {
            out.extend(rows?.into_iter().filter(&mut keep));
        }
        Ok(out)
    }
}

/// A finished build's objects as the MuJoCo trials saw them: meshes re-read from the
/// build's source and scaled into the object frame, convex decompositions from its cache.
#[derive(Debug)]
pub struct ObjectMeshes {
    catalog: crate::catalog::Catalog,
    vhacd_cache: PathBuf,
    label: langshape_grasp_label::LabelParams,
}

impl Dataset {
    /// The meshes of this build's objects (scans the build's source once).
    pub fn meshes(&self) -> Result<ObjectMeshes, crate::DatasetError> {
        Ok(ObjectMeshes {
            catalog: crate::catalog::Catalog::prepare(self.manifest(), &self.dir)?,
            vhacd_cache: self.dir.root.join("_cache").join("vhacd"),
            label: self.manifest().grasp_label.clone(),
        })
    }
}

impl ObjectMeshes {
    /// The object's mesh in the object frame (the source mesh scaled by `rec.scale`).
    pub fn mesh(&self, rec: &ObjectRecord) -> Result<langshape_geometry::Mesh, String> {
        let idx = self
            .catalog
            .objects
            .binary_search_by(|o| o.object_id.as_str().cmp(&rec.object_id))
            .map_err(|_| format!("{}: no longer in the build's source", rec.object_id))?;
        let loaded = self
            .catalog
            .load(idx)
            .map_err(|e| format!("{}: loading its mesh: {e}", rec.object_id))?;
        Ok(loaded
            .mesh
            .transformed(&langshape_geometry::Similarity::from_scaling(rec.scale)))
    }

    /// The convex decomposition the labels used (from the build's cache, or computed and
    /// cached the same way).
    pub fn decomposition(
        &self,
        mesh: &langshape_geometry::Mesh,
    ) -> Result<langshape_grasp_label::Decomposition, String> {
        crate::steps::grasp_label::cached_decomposition(&self.vhacd_cache, mesh, &self.label)
            .map(|(d, _)| d)
    }
}
