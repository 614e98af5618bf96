//! `langshape validate DIR`: re-checks a build folder from its committed shards only (so it
//! works on a build in progress): checksums against the completion markers and
//! `dataset.json`, Arrow schemas and Parquet metadata, and the dataset's invariants. Every
//! problem is collected as a [`Violation`] naming the file, the row and what is wrong.

use std::collections::BTreeMap;
use std::path::Path;

mod invariants;
use invariants::check_invariants;

use arrow::array::RecordBatch;
use arrow::datatypes::SchemaRef;

use crate::DatasetError;
use crate::layout::DatasetPaths;
use crate::run::read_manifest_copy;
use crate::steps;
use langshape_engine::BuildDir;
use langshape_engine::writer::{read_parquet, read_parquet_metadata, sha256_hex};
use langshape_engine::{Marker, TableFile};

/// One problem found in a build.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
pub struct Violation {
    /// Relative to the build folder.
    pub file: String,
    /// 0-based row within the file, where the problem is one row's.
    pub row: Option<usize>,
    /// What is wrong, in words.
    pub what: String,
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.row {
            Some(r) => write!(f, "{} row {r}: {}", self.file, self.what),
            None => write!(f, "{}: {}", self.file, self.what),
        }
    }
}

/// What `validate` looked at and what it found.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Report {
    /// Committed table files (shard files of every table) checked.
    pub files_checked: u64,
    /// Rows of the files that decoded cleanly, over every table.
    pub rows_checked: u64,
    /// Committed shards per table.
    pub shards: BTreeMap<String, u64>,
    /// Every problem found, sorted and without duplicates.
    pub violations: Vec<Violation>,
}

impl Report {
    /// Whether no problem was found.
    pub fn ok(&self) -> bool {
        self.violations.is_empty()
    }
}

/// The expected schema of each public table.
pub fn public_schemas() -> Vec<(&'static str, SchemaRef)> {
    use langshape_schema::{grasp_labels, grasps, language, splits, tables};
    vec![
        ("objects", tables::objects_schema()),
        ("mesh_labels", tables::mesh_labels_schema()),
        ("clouds", tables::clouds_schema()),
        ("grasps", grasps::grasps_schema()),
        ("grasp_parts", grasps::grasp_parts_schema()),
        ("grasp_labels", grasp_labels::grasp_labels_schema()),
        ("language", language::language_schema()),
        ("splits", splits::splits_schema()),
    ]
}

/// Committed table files of this build's shard count, per table, in shard order, with the
/// fingerprint of the marker that vouches for each; a marker that exists but cannot be read
/// is a violation (its shard is then not committed).
fn committed(
    dir: &BuildDir,
    shards: u32,
    v: &mut Vec<Violation>,
) -> BTreeMap<String, Vec<(TableFile, String)>> {
    let mut out: BTreeMap<String, Vec<(TableFile, String)>> = BTreeMap::new();
    for step in steps::all() {
        for i in 0..shards {
            let path = dir.marker(step.name(), i, shards);
            if !path.exists() {
                continue;
            }
            let Some(m) = Marker::read(&path) else {
                v.push(Violation {
                    file: path
                        .strip_prefix(&dir.root)
                        .unwrap_or(&path)
                        .display()
                        .to_string(),
                    row: None,
                    what: "completion marker is not valid JSON (truncated or overwritten); `langshape validate DIR --repair` runs its shard again".into(),
                });
                continue;
            };
            for spec in step.outputs().iter().filter(|t| t.public) {
                if let Some(t) = m.tables.get(spec.name) {
                    out.entry(spec.name.to_string())
                        .or_default()
                        .push((t.clone(), m.fingerprint.clone()));
                }
            }
        }
    }
    out
}

/// Validates the build in `root`.
pub fn validate(root: &Path) -> Result<Report, DatasetError> {
    let dir = BuildDir::new(root);
    let manifest = read_manifest_copy(&dir)?;
    crate::run::install_categories(&dir, &manifest)?;
    let mut report = Report::default();
    let mut v = Vec::new();
    let files = committed(&dir, manifest.build.shards, &mut v);
    check_dataset_json(&dir, &files, &mut v);

    let schemas: BTreeMap<&str, SchemaRef> = public_schemas().into_iter().collect();
    // Decoded batches of every readable, checksum-clean file, per table.
    let mut batches: BTreeMap<String, Vec<(String, RecordBatch)>> = BTreeMap::new();
    for (table, list) in &files {
        report.shards.insert(table.clone(), list.len() as u64);
        for (tf, fingerprint) in list {
            report.files_checked += 1;
            if let Some(b) = check_file(&dir, table, tf, fingerprint, &schemas, &mut v) {
                report.rows_checked += b.num_rows() as u64;
                batches
                    .entry(table.clone())
                    .or_default()
                    .push((tf.path.clone(), b));
            }
        }
    }
    check_invariants(&manifest, &batches, &mut v)?;
    v.sort();
    v.dedup();
    report.violations = v;
    Ok(report)
}

fn check_dataset_json(
    dir: &BuildDir,
    files: &BTreeMap<String, Vec<(TableFile, String)>>,
    v: &mut Vec<Violation>,
) {
    let path = dir.dataset_json();
    let Ok(text) = std::fs::read_to_string(&path) else {
        return; // not finalized yet: the markers alone vouch for the shards
    };
    let doc: crate::reader::DatasetJson = match serde_json::from_str(&text) {
        Ok(d) => d,
        Err(e) => {
            v.push(Violation {
                file: "dataset.json".into(),
                row: None,
                what: format!("not a valid dataset.json ({e}): truncated or overwritten; `langshape finalize DIR` writes it again"),
            });
            return;
        }
    };
    if doc.schema_version != langshape_schema::SCHEMA_VERSION {
        v.push(Violation {
            file: "dataset.json".into(),
            row: None,
            what: format!(
                "schema_version {} is not this langshape's {}",
                doc.schema_version,
                langshape_schema::SCHEMA_VERSION
            ),
        });
    }
    let by_path: BTreeMap<&str, &TableFile> = files
        .values()
        .flatten()
        .map(|(t, _)| (t.path.as_str(), t))
        .collect();
    for (name, t) in &doc.tables {
        let mut rows = 0u64;
        for s in &t.shards {
            rows += s.rows;
            match by_path.get(s.path.as_str()) {
                None => v.push(Violation {
                    file: s.path.clone(),
                    row: None,
                    what: "listed in dataset.json but no completion marker vouches for it".into(),
                }),
                Some(m) if m.sha256 != s.sha256 => v.push(Violation {
                    file: s.path.clone(),
                    row: None,
                    what: "sha256 in dataset.json differs from its completion marker".into(),
                }),
                Some(_) => {}
            }
        }
        if t.rows != rows {
            v.push(Violation {
                file: "dataset.json".into(),
                row: None,
                what: format!(
                    "table `{name}`: rows {} != sum over its shards {rows}",
                    t.rows
                ),
            });
        }
    }
}

/// Checksum, schema and metadata of one file; its batch when it can be trusted.
fn check_file(
    dir: &BuildDir,
    table: &str,
    tf: &TableFile,
    fingerprint: &str,
    schemas: &BTreeMap<&str, SchemaRef>,
    v: &mut Vec<Violation>,
) -> Option<RecordBatch> {
    let mut bad = |what: String| {
        v.push(Violation {
            file: tf.path.clone(),
            row: None,
            what,
        })
    };
    let path = dir.root.join(&tf.path);
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) => {
            bad(format!("cannot read: {e}"));
            return None;
        }
    };
    if bytes.len() as u64 != tf.bytes {
        bad(format!(
            "size {} bytes, its completion marker says {}",
            bytes.len(),
            tf.bytes
        ));
    }
    let sha = sha256_hex(&bytes);
    if sha != tf.sha256 {
        bad(format!(
            "sha256 {sha} does not match its completion marker ({}): the file changed after it was committed",
            tf.sha256
        ));
        return None;
    }
    let batch = match read_parquet(&path) {
        Ok(b) => b,
        Err(e) => {
            bad(format!("not readable as Parquet: {e}"));
            return None;
        }
    };
    if batch.num_rows() as u64 != tf.rows {
        bad(format!(
            "{} rows, its completion marker says {}",
            batch.num_rows(),
            tf.rows
        ));
    }
    if let Some(expected) = schemas.get(table)
        && batch.schema().fields() != expected.fields()
    {
        bad(format!(
            "schema differs from the `{table}` schema of langshape {}",
            env!("CARGO_PKG_VERSION")
        ));
        return None;
    }
    match read_parquet_metadata(&path) {
        Ok(kv) => {
            let get = |k: &str| kv.iter().find(|(key, _)| key == k).map(|(_, v)| v.as_str());
            if get("langshape.schema_version") != Some(langshape_schema::SCHEMA_VERSION) {
                bad("Parquet metadata lacks langshape.schema_version or it differs".into());
            }
            if get("langshape.fingerprint") != Some(fingerprint) {
                bad("Parquet metadata langshape.fingerprint differs from its marker's".into());
            }
        }
        Err(e) => bad(format!("cannot read Parquet metadata: {e}")),
    }
    Some(batch)
}

pub(crate) type Batches = BTreeMap<String, Vec<(String, RecordBatch)>>;

/// Decodes every batch of `table` with `decode`, reporting undecodable files.
pub(crate) fn rows_of<T, E: std::fmt::Display>(
    batches: &Batches,
    table: &str,
    decode: fn(&RecordBatch) -> Result<Vec<T>, E>,
    v: &mut Vec<Violation>,
) -> Vec<(String, Vec<T>)> {
    let mut out = Vec::new();
    for (file, b) in batches.get(table).map(Vec::as_slice).unwrap_or(&[]) {
        match decode(b) {
            Ok(rows) => out.push((file.clone(), rows)),
            Err(e) => v.push(Violation {
                file: file.clone(),
                row: None,
                what: format!("cannot decode: {e}"),
            }),
        }
    }
    out
}
