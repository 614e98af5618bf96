//! Line-oriented readers of the small text formats (`.pts`, `.seg`, `_normal` `.txt`, ground
//! truth `.faces`): one read of the file, no allocation per line, every error with its line.

use std::path::Path;

use langshape_schema::Category;

use crate::error::{SourceError, read_file};

/// The non-blank lines of a file with their 1-based numbers, trimmed.
fn lines(bytes: &[u8]) -> impl Iterator<Item = (usize, &[u8])> {
    bytes
        .split(|&b| b == b'\n')
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_ascii()))
        .filter(|(_, l)| !l.is_empty())
}

fn pts_err(path: &Path, line: usize, reason: String) -> SourceError {
    SourceError::PtsParse {
        path: path.to_path_buf(),
        line,
        reason,
    }
}

fn seg_err(path: &Path, line: usize, reason: String) -> SourceError {
    SourceError::SegParse {
        path: path.to_path_buf(),
        line,
        reason,
    }
}

/// Parses exactly `N` finite numbers from a line.
fn numbers<const N: usize>(
    path: &Path,
    line_no: usize,
    line: &[u8],
) -> Result<[f64; N], SourceError> {
    let s = std::str::from_utf8(line)
        .map_err(|_| pts_err(path, line_no, "not UTF-8 text".to_string()))?;
    let mut out = [0f64; N];
    let mut words = s.split_ascii_whitespace();
    for (k, slot) in out.iter_mut().enumerate() {
        let w = words.next().ok_or_else(|| {
            pts_err(
                path,
                line_no,
                format!("expected {N} numbers, found {k} (truncated line?)"),
            )
        })?;
        *slot = w
            .parse()
            .map_err(|_| pts_err(path, line_no, format!("`{w}` is not a number")))?;
        if !slot.is_finite() {
            return Err(pts_err(path, line_no, format!("`{w}` is not finite")));
        }
    }
    if words.next().is_some() {
        return Err(pts_err(
            path,
            line_no,
            format!("expected {N} numbers, found more"),
        ));
    }
    Ok(out)
}

/// Reads a ShapeNet-part v0 `.pts` file: `x y z` per line.
pub fn read_pts(path: &Path) -> Result<Vec<[f64; 3]>, SourceError> {
    let bytes = read_file(path, "point file", "the annotation is incomplete")?;
    // ~24 bytes per line in ShapeNet's files: reserve once.
    let mut out = Vec::with_capacity(bytes.len() / 24 + 1);
    for (line_no, line) in lines(&bytes) {
        out.push(numbers::<3>(path, line_no, line)?);
    }
    if out.is_empty() {
        return Err(SourceError::EmptyAnnotation {
            path: path.to_path_buf(),
        });
    }
    Ok(out)
}

/// Reads a file of LOCAL labels (1..k of `category`), one per line (`.seg`, `.faces`), and
/// returns them as GLOBAL labels.
pub fn read_local_labels(path: &Path, category: &Category) -> Result<Vec<u8>, SourceError> {
    let bytes = read_file(path, "label file", "the annotation is incomplete")?;
    let mut out = Vec::with_capacity(bytes.len() / 2 + 1);
    for (line_no, line) in lines(&bytes) {
        let s = std::str::from_utf8(line)
            .map_err(|_| seg_err(path, line_no, "not UTF-8 text".to_string()))?;
        let label: i64 = s
            .parse()
            .map_err(|_| seg_err(path, line_no, format!("`{s}` is not one integer label")))?;
        let global = u8::try_from(label)
            .ok()
            .and_then(|l| category.global_label(l))
            .ok_or(SourceError::LabelOutOfRange {
                path: path.to_path_buf(),
                line: Some(line_no),
                label,
                category: category.name,
                min: 1,
                max: category.num_parts() as u32,
            })?;
        out.push(global);
    }
    if out.is_empty() {
        return Err(SourceError::EmptyAnnotation {
            path: path.to_path_buf(),
        });
    }
    Ok(out)
}

/// Points, normals and GLOBAL labels of a `_normal` variant file.
pub type NormalPoints = (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<u8>);

/// Reads a `_normal` variant `.txt` file: `x y z nx ny nz label` per line, with a GLOBAL label
/// (ShapeNet writes it as a float, `36.000000`) that must belong to `category`.
pub fn read_normal_points(path: &Path, category: &Category) -> Result<NormalPoints, SourceError> {
    let bytes = read_file(path, "point file", "the annotation is incomplete")?;
    let n = bytes.len() / 60 + 1;
    let (mut points, mut normals, mut labels) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    let first = category.first_label as u32;
    let last = first + category.num_parts() as u32 - 1;
    for (line_no, line) in lines(&bytes) {
        let v = numbers::<7>(path, line_no, line)?;
        let label = v[6];
        if label.fract() != 0.0 {
            return Err(pts_err(
                path,
                line_no,
                format!("label {label} is not an integer"),
            ));
        }
        if label < first as f64 || label > last as f64 {
            return Err(SourceError::LabelOutOfRange {
                path: path.to_path_buf(),
                line: Some(line_no),
                label: label as i64,
                category: category.name,
                min: first,
                max: last,
            });
        }
        points.push([v[0], v[1], v[2]]);
        normals.push([v[3], v[4], v[5]]);
        labels.push(label as u8);
    }
    if points.is_empty() {
        return Err(SourceError::EmptyAnnotation {
            path: path.to_path_buf(),
        });
    }
    Ok((points, normals, labels))
}
