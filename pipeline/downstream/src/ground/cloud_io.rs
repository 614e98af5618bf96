//! The clouds `langshape ground` and `langshape grasp` read: PLY (ascii or binary little endian),
//! NPY (float32 / float64, (N, 3) or (N, C >= 3)) and one row of a build's `clouds` table, each
//! checked for finite points.

use anyhow::Context;
use anyhow::Result;
use anyhow::anyhow;
use anyhow::bail;
use std::path::Path;

/// A cloud read from a file, with a one-line description of where it came from.
#[derive(Debug, Clone)]
pub struct Cloud {
    /// The cloud's points, metres, in the file's own frame (the object frame for a build's row).
    pub points_m: Vec<[f32; 3]>,
    /// Where the cloud came from (path and format, or the build row), for messages.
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
pub(crate) fn check_points(path: &Path, points_m: &[[f32; 3]]) -> Result<()> {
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

pub(crate) fn clouds_rows(path: &Path) -> Result<Vec<langshape_schema::CloudRecord>> {
    langshape_dataset::reader::read_table_file::<langshape_schema::CloudRecord>(path).with_context(
        || {
            format!(
                "{}: not a `clouds` table of a langshape build",
                path.display()
            )
        },
    )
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
pub(crate) enum Scalar {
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
pub(crate) enum Property {
    Scalar { name: String, ty: Scalar },
    List { count: Scalar, item: Scalar },
}

#[derive(Debug, Clone)]
pub(crate) struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum PlyFormat {
    Ascii,
    BinaryLittleEndian,
}

/// Parses a PLY file (message without the file name; [`read_ply`] adds it).
pub(crate) fn parse_ply(bytes: &[u8]) -> Result<Vec<[f32; 3]>, String> {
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

pub(crate) fn ply_ascii_body(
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

pub(crate) fn ply_binary_body(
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
pub(crate) fn npy_field<'a>(header: &'a str, key: &str) -> Option<&'a str> {
    let at = header
        .find(&format!("'{key}'"))
        .or_else(|| header.find(&format!("\"{key}\"")))?;
    let rest = &header[at + key.len() + 2..];
    let colon = rest.find(':')?;
    Some(rest[colon + 1..].trim_start())
}

pub(crate) fn parse_npy(bytes: &[u8]) -> Result<Vec<[f32; 3]>, String> {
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
