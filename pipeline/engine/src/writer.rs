//! The Parquet writer and reader of shard files and the atomic commit of any file: zstd, explicit row groups, key-value metadata
//! carrying the schema version and fingerprint, atomic commit (temp file, fsync, rename).

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use arrow::array::RecordBatch;
use arrow::compute::concat_batches;
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use sha2::{Digest, Sha256};

/// Failure to write or read a shard file; always names the file.
#[derive(Debug, thiserror::Error)]
pub enum WriterError {
    /// The file could not be written (or opened for reading).
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// Parquet encoding failed.
    #[error("cannot encode Parquet for {path}: {source}")]
    Parquet {
        /// The file.
        path: PathBuf,
        /// The encoder's error.
        source: parquet::errors::ParquetError,
    },
    /// The file is not readable Parquet.
    #[error("cannot read Parquet file {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The decoder's error.
        source: parquet::errors::ParquetError,
    },
    /// The file's Arrow data cannot be decoded.
    #[error("cannot decode Arrow data of {path}: {source}")]
    Arrow {
        /// The file.
        path: PathBuf,
        /// Arrow's error.
        source: arrow::error::ArrowError,
    },
}

/// What was committed.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct WrittenFile {
    /// Rows written.
    pub rows: u64,
    /// Size of the file in bytes.
    pub bytes: u64,
    /// SHA-256 (hex) of the file's bytes.
    pub sha256: String,
}

/// SHA-256 of `bytes`, as lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let d = Sha256::digest(bytes);
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// Encodes `batch` as Parquet in memory. Deterministic: same batch and metadata, same bytes.
pub fn encode_parquet(
    path_for_errors: &Path,
    batch: &RecordBatch,
    row_group_rows: usize,
    metadata: &[(String, String)],
) -> Result<Vec<u8>, WriterError> {
    let props = WriterProperties::builder()
        .set_compression(Compression::ZSTD(ZstdLevel::try_new(3).map_err(
            |source| WriterError::Parquet {
                path: path_for_errors.to_path_buf(),
                source,
            },
        )?))
        .set_max_row_group_row_count(Some(row_group_rows.max(1)))
        .set_key_value_metadata(Some(
            metadata
                .iter()
                .map(|(k, v)| KeyValue::new(k.clone(), v.clone()))
                .collect(),
        ))
        .build();
    let mut buf = Vec::new();
    let perr = |source| WriterError::Parquet {
        path: path_for_errors.to_path_buf(),
        source,
    };
    let mut w = ArrowWriter::try_new(&mut buf, batch.schema(), Some(props)).map_err(perr)?;
    w.write(batch).map_err(perr)?;
    w.close().map_err(perr)?;
    Ok(buf)
}

/// A tag unique to this process among all the workers sharing a build folder: host name and
/// pid. A pid alone is not (every pod of a Kubernetes Job may be pid 1 or 7), and two
/// workers writing the same temp file would corrupt each other's commit.
pub fn temp_tag() -> &'static str {
    static TAG: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    TAG.get_or_init(|| {
        let host: String = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .ok()
            .or_else(|| std::env::var("HOSTNAME").ok())
            .unwrap_or_default()
            .trim()
            .chars()
            .filter(|c| c.is_ascii_alphanumeric() || *c == '-' || *c == '.')
            .take(64)
            .collect();
        let host = if host.is_empty() {
            "host".to_string()
        } else {
            host
        };
        format!("{host}-{}", std::process::id())
    })
}

/// Removes the temp files and folders (`.<name>.tmp-<host>-<pid>`) that a killed process of
/// this host left in `dir`. Per-shard table temps are removed when their shard re-runs, but a
/// marker's, `dataset.json`'s or the procedural tree's temp of a SIGKILLed build would
/// otherwise stay forever. Temps of live processes and of other hosts are left alone (another
/// rank may be writing them).
pub fn remove_dead_temps(dir: &Path) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    let mine = temp_tag();
    let host = mine.rsplit_once('-').map(|(h, _)| h).unwrap_or_default();
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some((_, tag)) = name.split_once(".tmp-").filter(|_| name.starts_with('.')) else {
            continue;
        };
        let Some((h, pid)) = tag.rsplit_once('-') else {
            continue;
        };
        let dead = h == host
            && tag != mine
            && pid.parse::<u32>().is_ok()
            && !Path::new("/proc").join(pid).exists();
        if dead {
            let p = e.path();
            let _ = if p.is_dir() {
                std::fs::remove_dir_all(&p)
            } else {
                std::fs::remove_file(&p)
            };
        }
    }
}

/// Writes `bytes` to `path` atomically: a temp file beside it, fsync, rename, fsync the folder.
/// A reader never sees a partial file under the final name.
pub fn commit_bytes(path: &Path, bytes: &[u8]) -> Result<(), WriterError> {
    let io = |source| WriterError::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(io)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", temp_tag()));
    let result = (|| {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)?;
        if let Ok(d) = File::open(dir) {
            // Persist the rename itself; failure here only weakens durability, not atomicity.
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// Encodes and commits one shard file.
pub fn write_parquet(
    path: &Path,
    batch: &RecordBatch,
    row_group_rows: usize,
    metadata: &[(String, String)],
) -> Result<WrittenFile, WriterError> {
    let bytes = encode_parquet(path, batch, row_group_rows, metadata)?;
    commit_bytes(path, &bytes)?;
    Ok(WrittenFile {
        rows: batch.num_rows() as u64,
        bytes: bytes.len() as u64,
        sha256: sha256_hex(&bytes),
    })
}

/// Reads a whole Parquet file into one batch.
pub fn read_parquet(path: &Path) -> Result<RecordBatch, WriterError> {
    read_projected(path, None)
}

/// Reads only the named top-level columns of a Parquet file into one batch (a stage that
/// needs poses from `clouds` should not decode 60k points per object).
pub fn read_parquet_columns(path: &Path, columns: &[&str]) -> Result<RecordBatch, WriterError> {
    read_projected(path, Some(columns))
}

fn read_projected(path: &Path, columns: Option<&[&str]>) -> Result<RecordBatch, WriterError> {
    use arrow::array::RecordBatchReader;
    let file = File::open(path).map_err(|source| WriterError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let rerr = |source| WriterError::Read {
        path: path.to_path_buf(),
        source,
    };
    let aerr = |source| WriterError::Arrow {
        path: path.to_path_buf(),
        source,
    };
    let mut builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(rerr)?;
    if let Some(columns) = columns {
        let mask = parquet::arrow::ProjectionMask::columns(
            builder.parquet_schema(),
            columns.iter().copied(),
        );
        builder = builder.with_projection(mask);
    }
    let reader = builder.with_batch_size(8192).build().map_err(rerr)?;
    // The reader's schema is the projected one (the builder's is the file's).
    let schema = reader.schema();
    let batches = reader.collect::<Result<Vec<_>, _>>().map_err(aerr)?;
    concat_batches(&schema, &batches).map_err(aerr)
}

/// The key-value metadata of a Parquet file.
pub fn read_parquet_metadata(path: &Path) -> Result<Vec<(String, String)>, WriterError> {
    let file = File::open(path).map_err(|source| WriterError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let builder =
        ParquetRecordBatchReaderBuilder::try_new(file).map_err(|source| WriterError::Read {
            path: path.to_path_buf(),
            source,
        })?;
    Ok(builder
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .map(|kv| {
            kv.iter()
                .map(|k| (k.key.clone(), k.value.clone().unwrap_or_default()))
                .collect()
        })
        .unwrap_or_default())
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use arrow::array::{Int64Array, StringArray};
    use arrow::datatypes::{DataType, Field, Schema};

    use super::*;

    fn batch(n: usize) -> RecordBatch {
        let schema = Arc::new(Schema::new(vec![
            Field::new("id", DataType::Utf8, false),
            Field::new("value", DataType::Int64, false),
        ]));
        let ids: Vec<String> = (0..n).map(|i| format!("x/{i:03}")).collect();
        RecordBatch::try_new(
            schema,
            vec![
                Arc::new(StringArray::from(ids)),
                Arc::new(Int64Array::from_iter_values((0..n as i64).map(|i| i * i))),
            ],
        )
        .unwrap()
    }

    #[test]
    fn parquet_round_trip_is_deterministic_and_atomic() {
        let dir = tempfile::tempdir().unwrap();
        let b = batch(50);
        let meta = vec![("toy.fingerprint".to_string(), "abc".to_string())];
        let p = dir.path().join("t/shard-00000-of-00001.parquet");
        let w1 = write_parquet(&p, &b, 16, &meta).unwrap();
        let b1 = std::fs::read(&p).unwrap();
        let w2 = write_parquet(&p, &b, 16, &meta).unwrap();
        assert_eq!(w1, w2);
        assert_eq!(b1, std::fs::read(&p).unwrap());
        assert_eq!(w1.sha256, sha256_hex(&b1));
        assert_eq!(read_parquet(&p).unwrap(), b);
        let ids = read_parquet_columns(&p, &["id"]).unwrap();
        assert_eq!((ids.num_columns(), ids.num_rows()), (1, 50));
        assert_eq!(ids.schema().field(0).name(), "id");
        assert!(read_parquet_metadata(&p).unwrap().contains(&meta[0]));
        // No temp file is left beside the committed one.
        let names: Vec<_> = std::fs::read_dir(p.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1);
    }
}
