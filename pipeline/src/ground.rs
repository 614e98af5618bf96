//! `langshape ground`: the grounding model's inference interface (the paper's P(R | C, Q) as
//! a tool an LLM or a person calls). Reads a cloud (PLY, NPY or one row of a build's `clouds`
//! table), runs a trained checkpoint on it with a query, and reports the per-point
//! probability and mask of the instructed part over *every input point*, the grounded
//! region's centroid and box (metres, in the input cloud's own frame), a JSON or NPY file and
//! a PNG preview.
//!
//! The model sees exactly `config.num_points` points, normalised into the unit sphere as in
//! training; every input point then takes the probability of its nearest model point, so a
//! cloud of any size gets one answer per point.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use langshape_geometry::SeedKey;
use langshape_grounding::{GroundingBatch, GroundingModel, PointHierarchy, normalize_unit_sphere};
use langshape_preview::raster::{Frame, mix, scale};
use langshape_preview::{Camera, Canvas, Viewport, encode_png};
use nalgebra::Point3;
use rayon::prelude::*;
use serde::Serialize;

use crate::grounding::LoadedModel;
use crate::writer::{commit_bytes, read_parquet};

/// The mask's default: probability above one half, the model's own decision boundary.
pub const DEFAULT_THRESHOLD: f32 = 0.5;

/// A cloud read from a file, with a one-line description of where it came from.
#[derive(Debug, Clone)]
pub struct Cloud {
    pub points_m: Vec<[f32; 3]>,
    pub description: String,
}

// ---------------------------------------------------------------------------------------
// Cloud readers

/// Reads a cloud by its extension: `.ply`, `.npy`, or `.parquet` (a build's `clouds` table;
/// `row` picks the cloud). Every point must be finite and there must be at least one.
pub fn read_cloud(path: &Path, row: Option<usize>) -> Result<Cloud> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if row.is_some() && ext != "parquet" {
        bail!(
            "{}: --row picks a row of a Parquet `clouds` table; a .{ext} file holds one cloud (drop --row)",
            path.display()
        );
    }
    let cloud = match ext.as_str() {
        "ply" => Cloud {
            points_m: read_ply(path)?,
            description: format!("{} (PLY)", path.display()),
        },
        "npy" => Cloud {
            points_m: read_npy(path)?,
            description: format!("{} (NPY)", path.display()),
        },
        "parquet" => {
            let Some(row) = row else {
                let rows = clouds_rows(path)?;
                bail!(
                    "{}: a `clouds` table holds {} clouds; pick one with --row N (0 to {})",
                    path.display(),
                    rows.len(),
                    rows.len().saturating_sub(1)
                );
            };
            read_clouds_row(path, row)?
        }
        _ => bail!(
            "{}: unknown cloud format `.{ext}`; langshape ground reads .ply (ascii or binary_little_endian), .npy (float32/float64, shape (N, 3+)) or a build's clouds/shard-*.parquet with --row N",
            path.display()
        ),
    };
    check_points(path, &cloud.points_m)?;
    Ok(cloud)
}

/// At least one point, all finite.
fn check_points(path: &Path, points_m: &[[f32; 3]]) -> Result<()> {
    if points_m.is_empty() {
        bail!("{}: the cloud has no points", path.display());
    }
    if let Some(i) = points_m
        .iter()
        .position(|p| p.iter().any(|v| !v.is_finite()))
    {
        bail!(
            "{}: point {i} is {:?}: every coordinate must be finite (drop NaN / inf points first)",
            path.display(),
            points_m[i]
        );
    }
    Ok(())
}

fn clouds_rows(path: &Path) -> Result<Vec<langshape_schema::CloudRecord>> {
    let batch = read_parquet(path)?;
    langshape_schema::tables::clouds_from_batch(&batch).with_context(|| {
        format!(
            "{}: not a `clouds` table of a langshape build",
            path.display()
        )
    })
}

/// One row of a build's `clouds` table (object frame, metres).
pub fn read_clouds_row(path: &Path, row: usize) -> Result<Cloud> {
    let rows = clouds_rows(path)?;
    let n = rows.len();
    let r = rows.into_iter().nth(row).ok_or_else(|| {
        anyhow!(
            "{}: row {row} is out of range: the table has {n} rows (0 to {})",
            path.display(),
            n.saturating_sub(1)
        )
    })?;
    Ok(Cloud {
        description: format!(
            "{} row {row}: {} ({}), observation {} ({} view)",
            path.display(),
            r.object_id,
            r.category,
            r.observation,
            r.kind.as_str()
        ),
        points_m: r.points,
    })
}

/// The `x y z` of a PLY file's `vertex` element.
pub fn read_ply(path: &Path) -> Result<Vec<[f32; 3]>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    parse_ply(&bytes).map_err(|e| anyhow!("{}: {e}", path.display()))
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }

    /// A little-endian value; `b` has exactly `size()` bytes. A float stays exact: f32
    /// through f64 is lossless.
    fn read_le(self, b: &[u8]) -> f64 {
        let a = |n: usize| -> [u8; 8] {
            let mut out = [0u8; 8];
            out[..n].copy_from_slice(&b[..n]);
            out
        };
        match self {
            Self::I8 => f64::from(b[0] as i8),
            Self::U8 => f64::from(b[0]),
            Self::I16 => f64::from(i16::from_le_bytes([b[0], b[1]])),
            Self::U16 => f64::from(u16::from_le_bytes([b[0], b[1]])),
            Self::I32 => f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Self::U32 => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Self::F32 => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Self::F64 => f64::from_le_bytes(a(8)),
        }
    }

    /// An ASCII token; a `float` is parsed as f32 directly (through f64 could round twice).
    fn parse_token(self, t: &str) -> Option<f64> {
        match self {
            Self::F32 => t.parse::<f32>().ok().map(f64::from),
            _ => t.parse::<f64>().ok(),
        }
    }
}

#[derive(Debug, Clone)]
enum Property {
    Scalar { name: String, ty: Scalar },
    List { count: Scalar, item: Scalar },
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum PlyFormat {
    Ascii,
    BinaryLittleEndian,
}

/// Parses a PLY file (message without the file name; [`read_ply`] adds it).
fn parse_ply(bytes: &[u8]) -> Result<Vec<[f32; 3]>, String> {
    // The header is ASCII lines up to `end_header`; the body starts after its newline.
    let mut pos = 0usize;
    let mut next_line = || -> Option<String> {
        if pos >= bytes.len() {
            return None;
        }
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |i| pos + i);
        let line = String::from_utf8_lossy(&bytes[pos..end]).trim().to_string();
        pos = (end + 1).min(bytes.len());
        Some(line)
    };
    if next_line().as_deref() != Some("ply") {
        return Err("not a PLY file (its first line must be `ply`)".into());
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        let Some(line) = next_line() else {
            return Err("the header has no `end_header` line".into());
        };
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            [] | ["comment", ..] | ["obj_info", ..] => {}
            ["end_header"] => break,
            ["format", f, _version] => {
                format = Some(match *f {
                    "ascii" => PlyFormat::Ascii,
                    "binary_little_endian" => PlyFormat::BinaryLittleEndian,
                    "binary_big_endian" => {
                        return Err("binary_big_endian PLY is not supported; convert it to binary_little_endian or ascii (e.g. with Open3D or meshlab)".into());
                    }
                    other => return Err(format!("unknown PLY format `{other}`")),
                });
            }
            ["element", name, count] => {
                let count = count
                    .parse::<usize>()
                    .map_err(|_| format!("element `{name}` has a bad count `{count}`"))?;
                elements.push(Element {
                    name: (*name).to_string(),
                    count,
                    properties: Vec::new(),
                });
            }
            ["property", "list", count, item, _name] => {
                let (Some(count), Some(item)) = (Scalar::parse(count), Scalar::parse(item)) else {
                    return Err(format!("unknown type in `{line}`"));
                };
                if matches!(count, Scalar::F32 | Scalar::F64) {
                    return Err(format!("a list count must be an integer type: `{line}`"));
                }
                let el = elements
                    .last_mut()
                    .ok_or_else(|| format!("`{line}` comes before any element"))?;
                el.properties.push(Property::List { count, item });
            }
            ["property", ty, name] => {
                let ty = Scalar::parse(ty).ok_or_else(|| format!("unknown type in `{line}`"))?;
                let el = elements
                    .last_mut()
                    .ok_or_else(|| format!("`{line}` comes before any element"))?;
                el.properties.push(Property::Scalar {
                    name: (*name).to_string(),
                    ty,
                });
            }
            _ => return Err(format!("cannot read header line `{line}`")),
        }
    }
    let body_start = pos;
    let format = format.ok_or("the header has no `format` line")?;
    let vertex = elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or("no `vertex` element (a point cloud PLY needs `element vertex N` with x, y, z)")?;
    let mut xyz_slot = [usize::MAX; 3];
    for (k, axis) in ["x", "y", "z"].iter().enumerate() {
        xyz_slot[k] = elements[vertex]
            .properties
            .iter()
            .position(|p| matches!(p, Property::Scalar { name, .. } if name == axis))
            .ok_or_else(|| {
                format!("the vertex element has no scalar `{axis}` property (needs float x, y, z)")
            })?;
    }
    let body = &bytes[body_start..];
    match format {
        PlyFormat::Ascii => ply_ascii_body(body, &elements, vertex, xyz_slot),
        PlyFormat::BinaryLittleEndian => ply_binary_body(body, &elements, vertex, xyz_slot),
    }
}

fn ply_ascii_body(
    body: &[u8],
    elements: &[Element],
    vertex: usize,
    xyz_slot: [usize; 3],
) -> Result<Vec<[f32; 3]>, String> {
    let text = String::from_utf8_lossy(body);
    let mut tokens = text.split_ascii_whitespace();
    let mut points = Vec::new();
    for (ei, el) in elements.iter().enumerate() {
        if ei == vertex {
            points.reserve(el.count.min(body.len() / 6));
        }
        for inst in 0..el.count {
            let early = || {
                format!(
                    "the data ends early in element `{}` ({} of {})",
                    el.name,
                    inst + 1,
                    el.count
                )
            };
            let mut p = [0f32; 3];
            for (slot, prop) in el.properties.iter().enumerate() {
                match prop {
                    Property::Scalar { ty, .. } => {
                        let t = tokens.next().ok_or_else(early)?;
                        if ei == vertex
                            && let Some(k) = xyz_slot.iter().position(|&s| s == slot)
                        {
                            let v = ty
                                .parse_token(t)
                                .ok_or_else(|| format!("vertex {inst}: `{t}` is not a number"))?;
                            p[k] = v as f32;
                        }
                    }
                    Property::List { .. } => {
                        let t = tokens.next().ok_or_else(early)?;
                        let n: usize = t.parse().map_err(|_| {
                            format!("element `{}` {inst}: bad list count `{t}`", el.name)
                        })?;
                        for _ in 0..n {
                            tokens.next().ok_or_else(early)?;
                        }
                    }
                }
            }
            if ei == vertex {
                points.push(p);
            }
        }
        if ei == vertex {
            // Later elements (faces) do not matter for the cloud.
            break;
        }
    }
    Ok(points)
}

fn ply_binary_body(
    body: &[u8],
    elements: &[Element],
    vertex: usize,
    xyz_slot: [usize; 3],
) -> Result<Vec<[f32; 3]>, String> {
    let mut pos = 0usize;
    let mut points = Vec::new();
    for (ei, el) in elements.iter().enumerate() {
        let fixed: Option<usize> = el
            .properties
            .iter()
            .map(|p| match p {
                Property::Scalar { ty, .. } => Some(ty.size()),
                Property::List { .. } => None,
            })
            .sum();
        let early = |inst: usize| {
            format!(
                "the data ends early in element `{}` ({} of {}): the file is truncated or its header is wrong",
                el.name,
                inst + 1,
                el.count
            )
        };
        if ei != vertex
            && let Some(size) = fixed
        {
            // Skip a fixed-size element in one step.
            let len = size
                .checked_mul(el.count)
                .filter(|&l| l <= body.len() - pos)
                .ok_or_else(|| early(el.count.saturating_sub(1)))?;
            pos += len;
            continue;
        }
        if ei == vertex {
            if let Some(size) = fixed
                && size
                    .checked_mul(el.count)
                    .is_none_or(|l| l > body.len() - pos)
            {
                return Err(early((body.len() - pos) / size.max(1)));
            }
            points.reserve(el.count.min(body.len()));
        }
        for inst in 0..el.count {
            let mut p = [0f32; 3];
            for (slot, prop) in el.properties.iter().enumerate() {
                match prop {
                    Property::Scalar { ty, .. } => {
                        let b = body.get(pos..pos + ty.size()).ok_or_else(|| early(inst))?;
                        if ei == vertex
                            && let Some(k) = xyz_slot.iter().position(|&s| s == slot)
                        {
                            p[k] = ty.read_le(b) as f32;
                        }
                        pos += ty.size();
                    }
                    Property::List { count, item } => {
                        let b = body
                            .get(pos..pos + count.size())
                            .ok_or_else(|| early(inst))?;
                        let n = count.read_le(b);
                        if n < 0.0 {
                            return Err(format!(
                                "element `{}` {inst}: negative list count {n}",
                                el.name
                            ));
                        }
                        pos += count.size() + n as usize * item.size();
                        if pos > body.len() {
                            return Err(early(inst));
                        }
                    }
                }
            }
            if ei == vertex {
                points.push(p);
            }
        }
        if ei == vertex {
            break;
        }
    }
    Ok(points)
}

/// The first three columns of an `(N, C >= 3)` float32 / float64 NPY array.
pub fn read_npy(path: &Path) -> Result<Vec<[f32; 3]>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    parse_npy(&bytes).map_err(|e| anyhow!("{}: {e}", path.display()))
}

/// The value after `'key':` in an NPY header dict.
fn npy_field<'a>(header: &'a str, key: &str) -> Option<&'a str> {
    let at = header
        .find(&format!("'{key}'"))
        .or_else(|| header.find(&format!("\"{key}\"")))?;
    let rest = &header[at + key.len() + 2..];
    let colon = rest.find(':')?;
    Some(rest[colon + 1..].trim_start())
}

fn parse_npy(bytes: &[u8]) -> Result<Vec<[f32; 3]>, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not an NPY file (no \\x93NUMPY magic); save it with numpy.save".into());
    }
    let (header_len, start) = match bytes[6] {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => {
            return Err(format!(
                "NPY format version {v} is not supported (1, 2 or 3)"
            ));
        }
    };
    let header = bytes
        .get(start..start + header_len)
        .ok_or("the NPY header is truncated")?;
    let header = String::from_utf8_lossy(header);
    let descr = npy_field(&header, "descr")
        .and_then(|v| {
            let q = v.chars().next()?;
            let rest = &v[1..];
            rest.find(q).map(|e| &rest[..e])
        })
        .ok_or("the NPY header has no `descr`")?;
    let size = match descr {
        "<f4" => 4,
        "<f8" => 8,
        ">f4" | ">f8" => {
            return Err(format!(
                "dtype {descr} is big-endian; save a little-endian copy with arr.astype('<f4')"
            ));
        }
        other => {
            return Err(format!(
                "dtype {other} is not supported: langshape reads float32 or float64 (<f4 / <f8); convert with arr.astype(numpy.float32)"
            ));
        }
    };
    let fortran =
        npy_field(&header, "fortran_order").ok_or("the NPY header has no `fortran_order`")?;
    if fortran.starts_with("True") {
        return Err(
            "the array is in Fortran order; save numpy.ascontiguousarray(arr) instead".into(),
        );
    }
    let shape_text = npy_field(&header, "shape")
        .and_then(|v| v.strip_prefix('('))
        .and_then(|v| v.find(')').map(|e| &v[..e]))
        .ok_or("the NPY header has no `shape`")?;
    let shape: Vec<usize> = shape_text
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<usize>()
                .map_err(|_| format!("bad shape ({shape_text})"))
        })
        .collect::<Result<_, _>>()?;
    let [n, c] = shape.as_slice() else {
        return Err(format!(
            "shape ({shape_text}): a cloud is a 2-D array (N, 3) or (N, C >= 3) with x, y, z first"
        ));
    };
    let (n, c) = (*n, *c);
    if c < 3 {
        return Err(format!(
            "shape ({n}, {c}): a cloud needs at least 3 columns (x, y, z)"
        ));
    }
    let data = &bytes[start + header_len..];
    let expected = n
        .checked_mul(c)
        .and_then(|v| v.checked_mul(size))
        .ok_or("the NPY shape is too large")?;
    if data.len() != expected {
        return Err(format!(
            "shape ({n}, {c}) of {descr} needs {expected} data bytes but the file has {}: it is truncated or not written by numpy.save",
            data.len()
        ));
    }
    let value = |i: usize| -> f32 {
        let b = &data[i * size..(i + 1) * size];
        if size == 4 {
            f32::from_le_bytes([b[0], b[1], b[2], b[3]])
        } else {
            f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]) as f32
        }
    };
    Ok((0..n)
        .map(|r| [value(r * c), value(r * c + 1), value(r * c + 2)])
        .collect())
}

// ---------------------------------------------------------------------------------------
// Inference

/// The grounded region: the points of the mask, in the input cloud's frame, metres.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Region {
    pub centroid_m: [f64; 3],
    pub aabb_min_m: [f64; 3],
    pub aabb_max_m: [f64; 3],
}

/// The model's answer over every input point.
#[derive(Debug, Clone, PartialEq)]
pub struct Grounded {
    /// Probability that each input point belongs to the instructed part.
    pub probability: Vec<f32>,
    /// `probability > threshold`, per input point.
    pub mask: Vec<bool>,
    pub threshold: f32,
    /// The input points the model saw (`config.num_points` of them; repeats when the cloud
    /// is smaller).
    pub sampled: Vec<usize>,
    /// None when no point passes the threshold.
    pub region: Option<Region>,
}

impl Grounded {
    pub fn grounded_points(&self) -> usize {
        self.mask.iter().filter(|&&m| m).count()
    }

    /// Re-cuts the mask and the region at another threshold.
    pub fn set_threshold(&mut self, points_m: &[[f32; 3]], threshold: f32) {
        self.threshold = threshold;
        self.mask = self.probability.iter().map(|&p| p > threshold).collect();
        self.region = region(points_m, &self.mask);
    }
}

/// Centroid and axis-aligned box of the masked points (None when the mask is empty).
pub fn region(points_m: &[[f32; 3]], mask: &[bool]) -> Option<Region> {
    let mut sum = [0f64; 3];
    let mut min = [f64::INFINITY; 3];
    let mut max = [f64::NEG_INFINITY; 3];
    let mut n = 0usize;
    for (p, _) in points_m.iter().zip(mask).filter(|(_, m)| **m) {
        for k in 0..3 {
            let v = f64::from(p[k]);
            sum[k] += v;
            min[k] = min[k].min(v);
            max[k] = max[k].max(v);
        }
        n += 1;
    }
    (n > 0).then(|| Region {
        centroid_m: sum.map(|s| s / n as f64),
        aabb_min_m: min,
        aabb_max_m: max,
    })
}

/// Which input points the model sees: a seeded subset of `n_model` when the cloud is
/// larger, else every point once plus seeded repeats up to `n_model` (every input point is
/// then its own nearest model point).
pub fn sample_indices(n_input: usize, n_model: usize, seed: u64) -> Vec<usize> {
    let rng = SeedKey {
        build_seed: seed,
        stage: "ground_sample",
        object_id: "",
        part: 0,
        index: n_input as u64,
    }
    .rng();
    crate::grounding::sample_indices(n_input, n_model, rng)
}

/// A uniform grid over a small point set for exact nearest-neighbour queries (ties go to the
/// lowest index, so the answer never depends on visiting order).
struct Grid {
    points: Vec<[f64; 3]>,
    min: [f64; 3],
    cell_m: f64,
    dims: [usize; 3],
    /// CSR: points of cell c are `items[start[c]..start[c + 1]]`, ascending.
    start: Vec<usize>,
    items: Vec<usize>,
}

impl Grid {
    fn new(points: &[[f32; 3]]) -> Self {
        let points: Vec<[f64; 3]> = points.iter().map(|p| p.map(f64::from)).collect();
        let mut min = [f64::INFINITY; 3];
        let mut max = [f64::NEG_INFINITY; 3];
        for p in &points {
            for k in 0..3 {
                min[k] = min[k].min(p[k]);
                max[k] = max[k].max(p[k]);
            }
        }
        let ext = [max[0] - min[0], max[1] - min[1], max[2] - min[2]];
        let longest = ext[0].max(ext[1]).max(ext[2]);
        // About two points per cell of a solid box; at least 1/64 of the longest side, so a
        // flat or thin cloud does not make millions of empty cells.
        let per_volume = (ext[0] * ext[1] * ext[2] / (points.len() as f64 / 2.0).max(1.0)).cbrt();
        let mut cell_m = per_volume.max(longest / 64.0);
        if !(cell_m.is_finite() && cell_m > 0.0) {
            cell_m = 1.0;
        }
        let dims = ext.map(|e| ((e / cell_m).floor() as usize + 1).max(1));
        let mut grid = Self {
            points,
            min,
            cell_m,
            dims,
            start: Vec::new(),
            items: Vec::new(),
        };
        let cells = dims[0] * dims[1] * dims[2];
        let cell_of: Vec<usize> = grid
            .points
            .iter()
            .map(|p| grid.flat(grid.cell(p)))
            .collect();
        let mut count = vec![0usize; cells + 1];
        for &c in &cell_of {
            count[c + 1] += 1;
        }
        for c in 0..cells {
            count[c + 1] += count[c];
        }
        let mut fill = count.clone();
        let mut items = vec![0usize; cell_of.len()];
        for (i, &c) in cell_of.iter().enumerate() {
            items[fill[c]] = i;
            fill[c] += 1;
        }
        grid.start = count;
        grid.items = items;
        grid
    }

    /// The cell holding `p`, clamped to the grid.
    fn cell(&self, p: &[f64; 3]) -> [usize; 3] {
        let mut c = [0usize; 3];
        for k in 0..3 {
            let v = ((p[k] - self.min[k]) / self.cell_m).floor();
            c[k] = if v <= 0.0 {
                0
            } else {
                (v as usize).min(self.dims[k] - 1)
            };
        }
        c
    }

    fn flat(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    /// Index of the point nearest `q` (lowest index among equals).
    fn nearest(&self, q: &[f64; 3]) -> usize {
        let c = self.cell(q);
        let mut best = (f64::INFINITY, usize::MAX);
        let max_r = self.dims.iter().copied().max().unwrap_or(1);
        for r in 0..=max_r {
            // Every point not yet visited is in a cell at least r cells away along some axis,
            // hence at least r - 1 cells' width from q (also when q lies outside the grid):
            // stop once the best beats that, strictly, so that an equally near point of
            // lower index is still found.
            let bound = r.saturating_sub(1) as f64 * self.cell_m;
            if best.0 < bound * bound {
                break;
            }
            let lo = |k: usize| c[k].saturating_sub(r);
            let hi = |k: usize| (c[k] + r).min(self.dims[k] - 1);
            for z in lo(2)..=hi(2) {
                for y in lo(1)..=hi(1) {
                    for x in lo(0)..=hi(0) {
                        let shell = x.abs_diff(c[0]).max(y.abs_diff(c[1])).max(z.abs_diff(c[2]));
                        if shell != r {
                            continue;
                        }
                        let f = self.flat([x, y, z]);
                        for &i in &self.items[self.start[f]..self.start[f + 1]] {
                            let p = &self.points[i];
                            let d = (p[0] - q[0]).powi(2)
                                + (p[1] - q[1]).powi(2)
                                + (p[2] - q[2]).powi(2);
                            if d < best.0 || (d == best.0 && i < best.1) {
                                best = (d, i);
                            }
                        }
                    }
                }
            }
        }
        best.1
    }
}

/// Grounds a cloud with any per-cloud probability function: sample the model's point
/// count, normalise into the unit sphere, ask `probabilities_of` for one probability per
/// model point, and carry each to the input points nearest it. The mask is cut at
/// [`DEFAULT_THRESHOLD`].
pub fn ground_with(
    probabilities_of: impl FnOnce(&[[f32; 3]]) -> Result<Vec<f32>>,
    num_points: usize,
    points_m: &[[f32; 3]],
    seed: u64,
) -> Result<Grounded> {
    if points_m.is_empty() {
        bail!("the cloud has no points");
    }
    let sampled = sample_indices(points_m.len(), num_points, seed);
    let model_points: Vec<[f32; 3]> = sampled.iter().map(|&i| points_m[i]).collect();
    let model_probability = probabilities_of(&normalize_unit_sphere(&model_points))?;
    if model_probability.len() != model_points.len() {
        bail!(
            "the model returned {} probabilities for {} points",
            model_probability.len(),
            model_points.len()
        );
    }
    // Nearest in metres: the unit-sphere map is a translation and a uniform scale, so it
    // does not change which model point is nearest.
    let grid = Grid::new(&model_points);
    let probability: Vec<f32> = points_m
        .par_iter()
        .map(|p| model_probability[grid.nearest(&p.map(f64::from))])
        .collect();
    let mut g = Grounded {
        probability,
        mask: Vec::new(),
        threshold: DEFAULT_THRESHOLD,
        sampled,
        region: None,
    };
    g.set_threshold(points_m, DEFAULT_THRESHOLD);
    Ok(g)
}

/// [`ground_with`] for a LangPartGPD network and a given frozen sentence embedding.
pub fn ground_with_model(
    model: &GroundingModel,
    sentence_embedding: &[f32],
    points_m: &[[f32; 3]],
    seed: u64,
) -> Result<Grounded> {
    let config = &model.config;
    if sentence_embedding.len() != config.text_embedding_dim {
        bail!(
            "the model takes {}-d sentence embeddings but the encoder gives {}-d: pass the --encoder the model was trained with",
            config.text_embedding_dim,
            sentence_embedding.len()
        );
    }
    let forward = |unit: &[[f32; 3]]| -> Result<Vec<f32>> {
        let hierarchy = PointHierarchy::build(unit, config)?;
        let batch = GroundingBatch::new(
            config,
            &[hierarchy],
            &[sentence_embedding.to_vec()],
            None,
            model.device(),
        )?;
        let logits = model.forward(&batch)?.to_vec2::<f32>()?;
        let row = logits
            .into_iter()
            .next()
            .ok_or_else(|| anyhow!("the model returned no row"))?;
        Ok(row.into_iter().map(sigmoid).collect())
    };
    ground_with(forward, config.num_points, points_m, seed)
}

/// [`ground_with`] for a trained model of any method (LangPartGPD, Scratch- or
/// Zero-grounding) as `train-grounding` saved it.
pub fn ground_loaded(
    model: &mut LoadedModel,
    query: &str,
    points_m: &[[f32; 3]],
    seed: u64,
) -> Result<Grounded> {
    if query.trim().is_empty() {
        bail!("the query is empty: say which part to find, e.g. --query \"the handle of the mug\"");
    }
    let n = model.num_points();
    let device = candle_core::Device::Cpu;
    ground_with(
        |unit| model.probabilities(unit, query, &device),
        n,
        points_m,
        seed,
    )
}

fn sigmoid(x: f32) -> f32 {
    // Split by sign so exp never overflows.
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    }
}

/// Loads a training folder's model (its `best/` epoch when there is one) with a message
/// that says where models come from.
pub fn load_model(model_dir: &Path, encoder_dir: Option<&Path>) -> Result<LoadedModel> {
    LoadedModel::load(model_dir, encoder_dir, &candle_core::Device::Cpu).map_err(|e| {
        anyhow!(
            "loading the grounding model in {}: {e:#} (a model is a folder with checkpoint.json and its weights; train one with `langshape train-grounding MANIFEST --out {}`)",
            model_dir.display(),
            model_dir.display()
        )
    })
}

/// Grounds `query` in a cloud (metres, any frame) with the model in `model_dir`.
pub fn ground_points(
    model_dir: &Path,
    encoder_dir: Option<&Path>,
    points_m: &[[f32; 3]],
    query: &str,
    seed: u64,
) -> Result<Grounded> {
    let mut model = load_model(model_dir, encoder_dir)?;
    ground_loaded(&mut model, query, points_m, seed)
}

// ---------------------------------------------------------------------------------------
// Output files

/// What `--out FILE.json` holds.
#[derive(Debug, Serialize)]
pub struct GroundJson<'a> {
    pub query: &'a str,
    pub model: String,
    pub cloud: &'a str,
    pub seed: u64,
    pub points: usize,
    pub threshold: f32,
    pub grounded_points: usize,
    /// null when no point passes the threshold
    pub region: Option<&'a Region>,
    pub probability: &'a [f32],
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
    Json,
    Npy,
}

impl OutputKind {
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

/// The `langshape ground` command line.
#[derive(Debug, Clone)]
pub struct GroundRequest {
    pub cloud: PathBuf,
    pub row: Option<usize>,
    pub query: String,
    pub model: PathBuf,
    pub encoder: Option<PathBuf>,
    pub out: Option<PathBuf>,
    pub preview: Option<PathBuf>,
    pub threshold: f32,
    pub seed: u64,
}

fn fmt3(v: &[f64; 3]) -> String {
    format!("[{:.4}, {:.4}, {:.4}]", v[0], v[1], v[2])
}

/// `langshape ground`: reads the cloud, grounds the query, prints the result and writes the
/// requested files. Inputs are checked before the model runs.
pub fn ground_command(req: &GroundRequest) -> Result<Grounded> {
    if !(0.0..=1.0).contains(&req.threshold) {
        bail!(
            "--threshold {}: a probability between 0 and 1 (default 0.5)",
            req.threshold
        );
    }
    if let Some(out) = &req.out {
        OutputKind::of(out)?;
    }
    let cloud = read_cloud(&req.cloud, req.row)?;
    let mut model = load_model(&req.model, req.encoder.as_deref())?;
    let mut g = ground_loaded(&mut model, &req.query, &cloud.points_m, req.seed)?;
    g.set_threshold(&cloud.points_m, req.threshold);
    let n = cloud.points_m.len();
    let m = model.num_points();
    let meta = model.meta.clone();
    crate::outln!("cloud: {}: {n} points", cloud.description);
    crate::outln!(
        "model: {} (epoch {}, trained on {}); it saw {m} points ({})",
        model.dir.display(),
        meta.epoch,
        meta.dataset_fingerprint,
        if n >= m {
            format!("a seeded subset, seed {}", req.seed)
        } else {
            format!("all {n}, {} repeated", m - n)
        }
    );
    crate::outln!("query: \"{}\"", req.query);
    let k = g.grounded_points();
    match &g.region {
        Some(r) => {
            crate::outln!(
                "grounded: {k} of {n} points ({:.1}%) with probability > {:.2}",
                100.0 * k as f64 / n as f64,
                g.threshold
            );
            let size = [0, 1, 2].map(|i| r.aabb_max_m[i] - r.aabb_min_m[i]);
            crate::outln!("region centroid (m, cloud frame): {}", fmt3(&r.centroid_m));
            crate::outln!(
                "region box (m, cloud frame): min {} max {} size {}",
                fmt3(&r.aabb_min_m),
                fmt3(&r.aabb_max_m),
                fmt3(&size)
            );
        }
        None => {
            let highest = g.probability.iter().copied().fold(0f32, f32::max);
            crate::outln!(
                "grounded: no point of {n} has probability > {:.2} (highest {highest:.3}): the part may be out of view, or try a lower --threshold",
                g.threshold
            );
        }
    }
    if let Some(out) = &req.out {
        let cloud_text = req.cloud.display().to_string();
        write_output(
            out,
            &GroundJson {
                query: &req.query,
                model: req.model.display().to_string(),
                cloud: &cloud_text,
                seed: req.seed,
                points: n,
                threshold: g.threshold,
                grounded_points: k,
                region: g.region.as_ref(),
                probability: &g.probability,
                mask: &g.mask,
            },
        )?;
        crate::outln!("wrote {}", out.display());
    }
    if let Some(path) = &req.preview {
        let png = preview_png(&cloud.points_m, &g, &req.query)?;
        commit_bytes(path, &png)?;
        crate::outln!(
            "preview: {} ({PREVIEW_WIDTH_PX}x{PREVIEW_HEIGHT_PX})",
            path.display()
        );
    }
    Ok(g)
}

// ---------------------------------------------------------------------------------------
// Preview

/// Size of `--preview` images: a 1024 x 720 panel over a caption band of four text lines.
pub const PREVIEW_WIDTH_PX: usize = 1024;
pub const PREVIEW_PANEL_H_PX: usize = 720;
const TEXT_SCALE: usize = 2;
const CELL_PX: usize = langshape_preview::text::GLYPH_PX * TEXT_SCALE;
const LINE_PX: usize = CELL_PX + 8;
const PAD_PX: usize = 16;
const CAPTION_LINES: usize = 4;
pub const PREVIEW_HEIGHT_PX: usize = PREVIEW_PANEL_H_PX + 2 * PAD_PX + CAPTION_LINES * LINE_PX;
const SUPERSAMPLE: usize = 2;

const REST_COLOUR: [u8; 3] = [170, 172, 178];
const LOW_RED: [u8; 3] = [244, 150, 128];
const HIGH_RED: [u8; 3] = [196, 20, 24];
const INK: [u8; 3] = [30, 32, 38];
const MUTED: [u8; 3] = [110, 116, 128];
const RULE: [u8; 3] = [214, 216, 222];

/// Grounded points red (deeper with probability), the rest grey with a faint tint.
fn point_colour(p: f32, grounded: bool, threshold: f32) -> [u8; 3] {
    if grounded {
        mix(
            LOW_RED,
            HIGH_RED,
            (p - threshold) / (1.0 - threshold).max(1e-6),
        )
    } else {
        mix(REST_COLOUR, LOW_RED, 0.35 * p / threshold.max(1e-6))
    }
}

/// Draws the cloud from a 3/4 view (+y up, as ShapeNet objects stand) with the grounded
/// points in red and the query as the caption; a PNG of
/// [`PREVIEW_WIDTH_PX`] x [`PREVIEW_HEIGHT_PX`].
pub fn preview_png(points_m: &[[f32; 3]], g: &Grounded, query: &str) -> Result<Vec<u8>> {
    if points_m.len() != g.probability.len() {
        bail!(
            "{} points but {} probabilities",
            points_m.len(),
            g.probability.len()
        );
    }
    let mut min = [f64::INFINITY; 3];
    let mut max = [f64::NEG_INFINITY; 3];
    for p in points_m {
        for k in 0..3 {
            min[k] = min[k].min(f64::from(p[k]));
            max[k] = max[k].max(f64::from(p[k]));
        }
    }
    let cam = Camera::three_quarter(min, max);
    let projected: Vec<Option<([f64; 2], f64)>> = points_m
        .iter()
        .map(|p| {
            cam.project(&Point3::new(
                f64::from(p[0]),
                f64::from(p[1]),
                f64::from(p[2]),
            ))
        })
        .collect();
    let mut min_px = [f64::INFINITY; 2];
    let mut max_px = [f64::NEG_INFINITY; 2];
    let (mut z_min, mut z_max, mut z_sum, mut visible) = (f64::INFINITY, 0f64, 0f64, 0usize);
    for (uv, z) in projected.iter().flatten() {
        for k in 0..2 {
            min_px[k] = min_px[k].min(uv[k]);
            max_px[k] = max_px[k].max(uv[k]);
        }
        z_min = z_min.min(*z);
        z_max = z_max.max(*z);
        z_sum += z;
        visible += 1;
    }
    if visible == 0 {
        bail!("no point of the cloud is in front of the preview camera");
    }
    let (w, h) = (PREVIEW_WIDTH_PX, PREVIEW_PANEL_H_PX);
    let vp = Viewport::fit(min_px, max_px, w as f64, h as f64, 0.06);
    let ss = SUPERSAMPLE as f64;
    let vp_ss = Viewport {
        scale: vp.scale * ss,
        offset_px: [vp.offset_px[0] * ss, vp.offset_px[1] * ss],
    };
    // Splats sized so the visible points about cover the cloud's projected box: a surface,
    // not dust, for any point count.
    let area_px =
        (max_px[0] - min_px[0]).max(1e-9) * (max_px[1] - min_px[1]).max(1e-9) * vp.scale * vp.scale;
    let radius_px = (0.55 * (area_px / visible as f64).sqrt()).clamp(1.2, 5.0);
    let z_mean = z_sum / visible as f64;
    let z_span = (z_max - z_min).max(1e-9);
    let mut frame = Frame::new(
        w * SUPERSAMPLE,
        h * SUPERSAMPLE,
        [250, 250, 248],
        [226, 228, 232],
    );
    for (i, pr) in projected.iter().enumerate() {
        let Some((uv, z)) = pr else { continue };
        let depth_t = (z - z_min) / z_span;
        let colour = scale(
            point_colour(g.probability[i], g.mask[i], g.threshold),
            (1.0 - 0.25 * depth_t) as f32,
        );
        let r = radius_px * (z_mean / z).clamp(0.5, 2.0) * ss;
        frame.splat(vp_ss.apply(*uv), r, *z as f32, colour);
    }
    let mut canvas = Canvas::new(w, PREVIEW_HEIGHT_PX, [255, 255, 255]);
    frame.resolve(SUPERSAMPLE, &mut canvas, 0, 0);

    // Caption: the result, a probability scale, then the query (at most three lines).
    let top = PREVIEW_PANEL_H_PX;
    canvas.fill_rect(0, top, w, 1, RULE);
    let mut y = top + PAD_PX;
    canvas.fill_rect(PAD_PX, y, CELL_PX - 2, CELL_PX - 2, HIGH_RED);
    let n = g.probability.len();
    let k = g.grounded_points();
    let heading = if k == 0 {
        format!(
            "nothing grounded: no point of {n} has p > {:.2}",
            g.threshold
        )
    } else {
        format!(
            "grounded: {k} of {n} points ({:.1}%), p > {:.2}",
            100.0 * k as f64 / n as f64,
            g.threshold
        )
    };
    canvas.text(PAD_PX + CELL_PX + 6, y, &heading, TEXT_SCALE, MUTED, false);
    y += LINE_PX;
    // The probability scale in the panel's top-right corner, in the colours of the points.
    let bar_w = 160;
    let bar_x = w - PAD_PX - bar_w - CELL_PX - 4;
    let label = "probability 0";
    canvas.text(
        bar_x - 4 - langshape_preview::text::text_width_px(label, TEXT_SCALE),
        PAD_PX,
        label,
        TEXT_SCALE,
        MUTED,
        false,
    );
    for dx in 0..bar_w {
        let p = dx as f32 / (bar_w - 1) as f32;
        let c = point_colour(p, p > g.threshold, g.threshold);
        canvas.fill_rect(bar_x + dx, PAD_PX, 1, CELL_PX - 2, c);
    }
    canvas.text(bar_x + bar_w + 4, PAD_PX, "1", TEXT_SCALE, MUTED, false);
    let max_chars = (w - 2 * PAD_PX) / CELL_PX;
    let mut lines = langshape_preview::text::wrap(&format!("\"{query}\""), max_chars);
    if lines.len() > CAPTION_LINES - 1 {
        lines.truncate(CAPTION_LINES - 1);
        if let Some(last) = lines.last_mut() {
            let keep: String = last.chars().take(max_chars.saturating_sub(3)).collect();
            *last = format!("{keep}...");
        }
    }
    for line in &lines {
        canvas.text(PAD_PX, y, line, TEXT_SCALE, INK, true);
        y += LINE_PX;
    }
    Ok(encode_png(&canvas)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use langshape_grounding::{FpConfig, GroundingConfig, SaConfig};

    fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }

    const PTS: [[f32; 3]; 3] = [
        [0.1, -0.25, 3.5],
        [1e-7, 2.0, -0.125],
        [0.333_333_34, 0.0, 1.0],
    ];

    fn f32le(v: &[f32]) -> Vec<u8> {
        v.iter().flat_map(|x| x.to_le_bytes()).collect()
    }

    #[test]
    fn ascii_ply_skips_other_properties_and_elements() {
        let dir = tempfile::tempdir().unwrap();
        let mut text = String::from(
            "ply\r\nformat ascii 1.0\r\ncomment made by a test\r\nelement camera 1\r\nproperty float a\r\nproperty list uchar int idx\r\nelement vertex 3\r\nproperty uchar red\r\nproperty float x\r\nproperty double y\r\nproperty list uint8 float extra\r\nproperty float z\r\nelement face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n",
        );
        text.push_str("7.5 2 4 5\n");
        for p in PTS {
            text.push_str(&format!("200 {} {} 2 9 9 {}\n", p[0], p[1], p[2]));
        }
        text.push_str("3 0 1 2\n");
        let p = write(dir.path(), "a.ply", text.as_bytes());
        assert_eq!(read_ply(&p).unwrap(), PTS.to_vec());
        let c = read_cloud(&p, None).unwrap();
        assert_eq!(c.points_m, PTS.to_vec());
    }

    #[test]
    fn binary_ply_reads_float_and_double_and_skips_lists() {
        let dir = tempfile::tempdir().unwrap();
        let mut bytes = b"ply\nformat binary_little_endian 1.0\nelement meta 2\nproperty short s\nproperty double d\nelement vertex 3\nproperty double x\nproperty list ushort int l\nproperty float y\nproperty float z\nproperty uchar alpha\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n".to_vec();
        for i in 0..2i16 {
            bytes.extend_from_slice(&i.to_le_bytes());
            bytes.extend_from_slice(&1.5f64.to_le_bytes());
        }
        for (i, p) in PTS.iter().enumerate() {
            bytes.extend_from_slice(&f64::from(p[0]).to_le_bytes());
            bytes.extend_from_slice(&(i as u16).to_le_bytes());
            for j in 0..i as i32 {
                bytes.extend_from_slice(&j.to_le_bytes());
            }
            bytes.extend_from_slice(&f32le(&[p[1], p[2]]));
            bytes.push(255);
        }
        bytes.push(3);
        for j in 0..3i32 {
            bytes.extend_from_slice(&j.to_le_bytes());
        }
        let p = write(dir.path(), "b.ply", &bytes);
        assert_eq!(read_ply(&p).unwrap(), PTS.to_vec());
        // truncated inside the vertex data
        let cut = write(dir.path(), "cut.ply", &bytes[..bytes.len() - 20]);
        let e = format!("{:#}", read_ply(&cut).unwrap_err());
        assert!(e.contains("cut.ply") && e.contains("ends early"), "{e}");
    }

    #[test]
    fn bad_plys_fail_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let cases: [(&str, &str, &str); 5] = [
            (
                "big.ply",
                "ply\nformat binary_big_endian 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
                "big_endian",
            ),
            (
                "noz.ply",
                "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n",
                "`z`",
            ),
            (
                "nohead.ply",
                "ply\nformat ascii 1.0\nelement vertex 1\n",
                "end_header",
            ),
            ("notply.ply", "solid cube\n", "first line"),
            (
                "short.ply",
                "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n4 5\n",
                "ends early",
            ),
        ];
        for (name, text, what) in cases {
            let p = write(dir.path(), name, text.as_bytes());
            let e = format!("{:#}", read_cloud(&p, None).unwrap_err());
            assert!(e.contains(name) && e.contains(what), "{name}: {e}");
        }
        // zero vertices and a NaN are refused by read_cloud
        let empty = write(
            dir.path(),
            "empty.ply",
            b"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
        );
        let e = format!("{:#}", read_cloud(&empty, None).unwrap_err());
        assert!(e.contains("empty.ply") && e.contains("no points"), "{e}");
        let nan = write(
            dir.path(),
            "nan.ply",
            b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\nnan 0 inf\n",
        );
        let e = format!("{:#}", read_cloud(&nan, None).unwrap_err());
        assert!(e.contains("nan.ply") && e.contains("point 1"), "{e}");
    }

    /// An NPY file as numpy.save writes it (version 1 or 2 header).
    fn npy(version: u8, descr: &str, fortran: bool, shape: &str, data: &[u8]) -> Vec<u8> {
        let dict = format!(
            "{{'descr': '{descr}', 'fortran_order': {}, 'shape': {shape}, }}",
            if fortran { "True" } else { "False" }
        );
        let prefix = if version == 1 { 10 } else { 12 };
        let pad = (64 - (prefix + dict.len() + 1) % 64) % 64;
        let header = format!("{dict}{}\n", " ".repeat(pad));
        let mut out = b"\x93NUMPY".to_vec();
        out.extend_from_slice(&[version, 0]);
        if version == 1 {
            out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        } else {
            out.extend_from_slice(&(header.len() as u32).to_le_bytes());
        }
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(data);
        out
    }

    #[test]
    fn npy_reads_f4_f8_v1_v2_and_the_first_three_columns() {
        let dir = tempfile::tempdir().unwrap();
        let flat: Vec<f32> = PTS.iter().flatten().copied().collect();
        let p = write(
            dir.path(),
            "a.npy",
            &npy(1, "<f4", false, "(3, 3)", &f32le(&flat)),
        );
        assert_eq!(read_npy(&p).unwrap(), PTS.to_vec());
        // (N, 5) float64, version 2: columns 3 and 4 are ignored
        let mut wide = Vec::new();
        for q in PTS {
            for v in [q[0], q[1], q[2], 9.0, -9.0] {
                wide.extend_from_slice(&f64::from(v).to_le_bytes());
            }
        }
        let p = write(dir.path(), "b.npy", &npy(2, "<f8", false, "(3, 5)", &wide));
        assert_eq!(read_cloud(&p, None).unwrap().points_m, PTS.to_vec());
        // our own writer's output reads back as a vector header numpy accepts
        let v = npy_f32_vector(&[0.25, 1.0]);
        assert_eq!((10 + u16::from_le_bytes([v[8], v[9]]) as usize) % 64, 0);
        assert!(String::from_utf8_lossy(&v).contains("'shape': (2,)"));
        assert_eq!(&v[v.len() - 8..], &f32le(&[0.25, 1.0])[..]);
    }

    #[test]
    fn bad_npys_fail_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let nine = f32le(&[0.0; 9]);
        let cases: Vec<(&str, Vec<u8>, &str)> = vec![
            (
                "fortran.npy",
                npy(1, "<f4", true, "(3, 3)", &nine),
                "Fortran",
            ),
            ("int.npy", npy(1, "<i4", false, "(3, 3)", &nine), "<i4"),
            (
                "be.npy",
                npy(1, ">f4", false, "(3, 3)", &nine),
                "big-endian",
            ),
            ("flat.npy", npy(1, "<f4", false, "(9,)", &nine), "2-D"),
            (
                "two.npy",
                npy(1, "<f4", false, "(4, 2)", &f32le(&[0.0; 8])),
                "3 columns",
            ),
            (
                "short.npy",
                npy(1, "<f4", false, "(4, 3)", &nine),
                "truncated",
            ),
            ("junk.npy", b"hello world, not numpy".to_vec(), "magic"),
        ];
        for (name, bytes, what) in cases {
            let p = write(dir.path(), name, &bytes);
            let e = format!("{:#}", read_cloud(&p, None).unwrap_err());
            assert!(e.contains(name) && e.contains(what), "{name}: {e}");
        }
        let p = write(dir.path(), "x.npy", &npy(1, "<f4", false, "(3, 3)", &nine));
        let e = format!("{:#}", read_cloud(&p, Some(0)).unwrap_err());
        assert!(e.contains("--row"), "{e}");
        let e = format!(
            "{:#}",
            read_cloud(&dir.path().join("c.xyz"), None).unwrap_err()
        );
        assert!(e.contains("c.xyz") && e.contains(".ply"), "{e}");
    }

    #[test]
    fn parquet_rows_of_a_clouds_table() {
        use langshape_schema::{CloudKind, CloudRecord};
        let dir = tempfile::tempdir().unwrap();
        let row = |obs: u16, points: Vec<[f32; 3]>| CloudRecord {
            object_id: "03797390/m0".into(),
            category: "mug".into(),
            observation: obs,
            kind: if obs == 0 {
                CloudKind::Full
            } else {
                CloudKind::Partial
            },
            placement: (obs > 0).then_some(0),
            viewpoint: (obs > 0).then_some(obs - 1),
            normals: vec![[0.0, 1.0, 0.0]; points.len()],
            labels: vec![36; points.len()],
            face_index: vec![0; points.len()],
            hit_count: points.len() as u32,
            world_from_object: None,
            world_from_camera: None,
            intrinsics: None,
            points,
        };
        let rows = vec![row(0, PTS.to_vec()), row(1, vec![[f32::NAN, 0.0, 0.0]])];
        let batch = langshape_schema::tables::clouds_to_batch(&rows).unwrap();
        let p = dir.path().join("shard-00000-of-00001.parquet");
        crate::writer::write_parquet(&p, &batch, 1024, &[]).unwrap();
        let c = read_cloud(&p, Some(0)).unwrap();
        assert_eq!(c.points_m, PTS.to_vec());
        assert!(c.description.contains("03797390/m0"), "{}", c.description);
        for (r, what) in [
            (None, "--row N (0 to 1)"),
            (Some(2), "out of range"),
            (Some(1), "finite"),
        ] {
            let e = format!("{:#}", read_cloud(&p, r).unwrap_err());
            assert!(e.contains("shard-00000") && e.contains(what), "{r:?}: {e}");
        }
    }

    #[test]
    fn sampling_is_seeded_and_covers_small_clouds() {
        let a = sample_indices(100, 16, 1);
        assert_eq!(a, sample_indices(100, 16, 1));
        assert_ne!(a, sample_indices(100, 16, 2));
        assert_eq!(a.len(), 16);
        assert!(a.windows(2).all(|w| w[0] < w[1]) && a[15] < 100);
        let b = sample_indices(5, 16, 1);
        assert_eq!(b.len(), 16);
        assert_eq!(&b[..5], &[0, 1, 2, 3, 4]);
        assert!(b.iter().all(|&i| i < 5));
    }

    #[test]
    fn grid_nearest_matches_brute_force() {
        let mut rng = langshape_geometry::Rng::from_u64(5);
        let mut cloud: Vec<[f32; 3]> = (0..300)
            .map(|_| {
                [
                    rng.range(-1.0, 1.0) as f32,
                    rng.range(0.0, 0.3) as f32,
                    rng.range(-2.0, 2.0) as f32,
                ]
            })
            .collect();
        // exact duplicates: the lower index wins
        cloud.push(cloud[7]);
        cloud.push([0.5, 0.5, 0.0]);
        let flat: Vec<[f32; 3]> = (0..50).map(|i| [i as f32 * 0.1, 1.0, 0.0]).collect();
        for points in [cloud, flat, vec![[1.0, 1.0, 1.0]; 3]] {
            let grid = Grid::new(&points);
            for _ in 0..400 {
                let q = [
                    rng.range(-3.0, 3.0),
                    rng.range(-1.0, 2.0),
                    rng.range(-3.0, 3.0),
                ];
                let brute = (0..points.len())
                    .map(|i| {
                        let p = points[i].map(f64::from);
                        (
                            (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2),
                            i,
                        )
                    })
                    .fold(
                        (f64::INFINITY, usize::MAX),
                        |b, c| if c.0 < b.0 { c } else { b },
                    );
                assert_eq!(grid.nearest(&q), brute.1, "{q:?}");
            }
            // every point is its own nearest (duplicates: the first copy)
            for (i, p) in points.iter().enumerate() {
                let j = grid.nearest(&p.map(f64::from));
                assert!(j == i || (j < i && points[j] == *p), "{i} -> {j}");
            }
        }
    }

    fn tiny_model() -> GroundingModel {
        let config = GroundingConfig {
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
            seed: 3,
            batch_norm: false,
        };
        GroundingModel::new(config, &candle_core::Device::Cpu).unwrap()
    }

    #[test]
    fn grounding_gives_one_probability_per_input_point() {
        let model = tiny_model();
        let emb = [0.3, -0.2, 0.5, 0.0, 1.0, -1.0];
        let mut rng = langshape_geometry::Rng::from_u64(9);
        for n in [1usize, 10, 64, 500] {
            let cloud: Vec<[f32; 3]> = (0..n)
                .map(|_| {
                    [
                        rng.range(-0.1, 0.1) as f32,
                        rng.range(0.0, 0.2) as f32,
                        rng.range(-0.1, 0.1) as f32,
                    ]
                })
                .collect();
            let g = ground_with_model(&model, &emb, &cloud, 4).unwrap();
            assert_eq!(g.probability.len(), n);
            assert_eq!(g.mask.len(), n);
            assert_eq!(g.sampled.len(), 64);
            assert!(g.probability.iter().all(|p| (0.0..=1.0).contains(p)));
            assert_eq!(g, ground_with_model(&model, &emb, &cloud, 4).unwrap());
            // a model point's own input point carries its probability unchanged, and an
            // input point shares it with the model point nearest it
            if n > 64 {
                let grid = Grid::new(&g.sampled.iter().map(|&i| cloud[i]).collect::<Vec<_>>());
                for (i, p) in cloud.iter().enumerate() {
                    let j = g.sampled[grid.nearest(&p.map(f64::from))];
                    assert_eq!(g.probability[i], g.probability[j]);
                }
            }
            // the threshold cuts the mask and the region follows it
            let mut g2 = g.clone();
            g2.set_threshold(&cloud, 0.0);
            assert!(g2.mask.iter().all(|&m| m) || g2.probability.contains(&0.0));
            g2.set_threshold(&cloud, 1.0);
            assert_eq!(g2.grounded_points(), 0);
            assert_eq!(g2.region, None);
        }
        let e = ground_with_model(&model, &[0.0; 5], &[[0.0; 3]], 0).unwrap_err();
        assert!(e.to_string().contains("--encoder"), "{e}");
    }

    #[test]
    fn a_missing_model_says_how_to_train_one() {
        let dir = tempfile::tempdir().unwrap();
        let Err(e) = load_model(&dir.path().join("none"), None) else {
            panic!("a folder without a checkpoint loaded");
        };
        let e = format!("{e:#}");
        assert!(e.contains("none") && e.contains("train-grounding"), "{e}");
    }

    #[test]
    fn region_is_the_masked_points_box_and_centroid() {
        let pts = [[0.0, 0.0, 0.0], [2.0, -1.0, 4.0], [4.0, 1.0, 0.0]];
        let r = region(&pts, &[false, true, true]).unwrap();
        assert_eq!(r.centroid_m, [3.0, 0.0, 2.0]);
        assert_eq!(r.aabb_min_m, [2.0, -1.0, 0.0]);
        assert_eq!(r.aabb_max_m, [4.0, 1.0, 4.0]);
        assert_eq!(region(&pts, &[false; 3]), None);
    }

    #[test]
    fn preview_has_its_fixed_size_and_shows_red_only_where_grounded() {
        let model = tiny_model();
        let mut rng = langshape_geometry::Rng::from_u64(2);
        // a tall thin column, so its upper and lower halves project apart
        let cloud: Vec<[f32; 3]> = (0..400)
            .map(|_| {
                [
                    rng.range(-0.02, 0.02) as f32,
                    rng.range(0.0, 0.3) as f32,
                    rng.range(-0.02, 0.02) as f32,
                ]
            })
            .collect();
        let mut g = ground_with_model(&model, &[0.1; 6], &cloud, 1).unwrap();
        let decode = |png_bytes: &[u8]| {
            let mut r = png::Decoder::new(std::io::Cursor::new(png_bytes))
                .read_info()
                .unwrap();
            let mut buf = vec![0; r.output_buffer_size().unwrap()];
            let info = r.next_frame(&mut buf).unwrap();
            (info.width as usize, info.height as usize, buf)
        };
        // half the cloud (the upper half) grounded by hand
        for (i, p) in cloud.iter().enumerate() {
            g.probability[i] = if p[1] > 0.15 { 0.9 } else { 0.1 };
        }
        g.set_threshold(&cloud, 0.5);
        let png_bytes = preview_png(&cloud, &g, "the top half").unwrap();
        assert_eq!(png_bytes, preview_png(&cloud, &g, "the top half").unwrap());
        let (w, h, px) = decode(&png_bytes);
        assert_eq!((w, h), (PREVIEW_WIDTH_PX, PREVIEW_HEIGHT_PX));
        let reddish = |y0: usize, y1: usize| {
            (y0..y1)
                .flat_map(|y| (0..w).map(move |x| (y * w + x) * 3))
                .filter(|&i| {
                    let [r, g, b] = [px[i], px[i + 1], px[i + 2]].map(i32::from);
                    r > 100 && r > g + 60 && r > b + 60
                })
                .count()
        };
        // +y is up in the 3/4 view: red above the panel's middle, grey below
        let mid = PREVIEW_PANEL_H_PX / 2;
        assert!(reddish(0, mid) > 1000, "{}", reddish(0, mid));
        assert!(reddish(0, mid) > 5 * reddish(mid, PREVIEW_PANEL_H_PX).max(1));
        // nothing grounded still draws
        g.set_threshold(&cloud, 1.0);
        let (w2, h2, _) = decode(&preview_png(&cloud, &g, "nothing").unwrap());
        assert_eq!((w2, h2), (w, h));
    }
}
