//! What `--out` writes: the JSON report (mask, probabilities, region) or the probabilities as an
//! NPY float32 vector, committed atomically.

use super::*;
use anyhow::Result;
use anyhow::bail;
use langshape_engine::writer::commit_bytes;
use serde::Serialize;
use std::path::Path;

// ---------------------------------------------------------------------------------------
// Output files
/// What `--out FILE.json` holds.
#[derive(Debug, Serialize)]
pub struct GroundJson<'a> {
    /// The query grounded.
    pub query: &'a str,
    /// The model folder, as given.
    pub model: String,
    /// The cloud file, as given.
    pub cloud: &'a str,
    /// Seed of the subset of points the model saw.
    pub seed: u64,
    /// Points of the input cloud.
    pub points: usize,
    /// The probability the mask was cut at.
    pub threshold: f32,
    /// Points with probability above the threshold.
    pub grounded_points: usize,
    /// null when no point passes the threshold
    pub region: Option<&'a Region>,
    /// Probability of the instructed part, per input point.
    pub probability: &'a [f32],
    /// Whether each input point is grounded.
    pub mask: &'a [bool],
}

/// The probabilities as an NPY v1 array, `<f4`, shape (N,).
pub fn npy_f32_vector(values: &[f32]) -> Vec<u8> {
    let dict = format!(
        "{{'descr': '<f4', 'fortran_order': False, 'shape': ({},), }}",
        values.len()
    );
    // magic (6) + version (2) + length (2) + dict + padding + '\n' is a multiple of 64
    let unpadded = 10 + dict.len() + 1;
    let pad = (64 - unpadded % 64) % 64;
    let header = format!("{dict}{}\n", " ".repeat(pad));
    let mut out = Vec::with_capacity(10 + header.len() + 4 * values.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// What `--out` writes, by the file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    /// `.json`: the [`GroundJson`] report.
    Json,
    /// `.npy`: the probabilities, float32, shape (N,).
    Npy,
}

impl OutputKind {
    /// The kind of `path` by its extension (case-insensitive); any other extension is an error.
    pub fn of(path: &Path) -> Result<Self> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "json" => Ok(Self::Json),
            "npy" => Ok(Self::Npy),
            _ => bail!(
                "{}: --out writes .json (mask, probabilities and region) or .npy (probabilities, float32, shape (N,)); pick one of these extensions",
                path.display()
            ),
        }
    }
}

/// Writes the result to `path` by its extension (`.json` or `.npy`), atomically.
pub fn write_output(path: &Path, json: &GroundJson) -> Result<()> {
    let bytes = match OutputKind::of(path)? {
        OutputKind::Json => (serde_json::to_string_pretty(json)? + "\n").into_bytes(),
        OutputKind::Npy => npy_f32_vector(json.probability),
    };
    commit_bytes(path, &bytes)?;
    Ok(())
}
