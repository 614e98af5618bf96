//! Reading and writing Wavefront OBJ meshes (positions and groups only).
//!
//! Reading goes through tobj (`triangulate`, positions only, points and lines ignored), but tobj
//! alone accepts too much: a face line cut to `f 1 2` becomes a zero-area triangle that cleaning
//! later drops without a word, a `v` line cut to `v 0.1 0.2 0.` parses, `l` polylines with three
//! or more points become triangles, and NaN/inf coordinates pass. So the file is read once into
//! memory, pre-scanned line by line (which also gives every complaint its line number), then
//! handed to tobj from memory, and the merged mesh is validated again.
//!
//! What the reader guarantees:
//! - faces are in file order, polygons fanned as tobj does (`n` vertices -> `n - 2` triangles),
//!   so per-face files (ground truth `.faces`) line up with `mesh.triangles`;
//! - every tobj model (`g`/`o` group, possibly split by tobj) becomes an [`ObjGroup`] with its
//!   name and face range; adjacent ranges of the same name are merged; faces before any `g`/`o`
//!   line are in tobj's group `unnamed_object`;
//! - vertices no face uses are dropped (tobj keeps only used ones); vertices with
//!   bit-identical coordinates are welded (tobj re-indexes every group separately, which
//!   would cut the surface at group seams); the vertex order is the order of first use by the
//!   faces, not the file's;
//! - a file whose last line is an unterminated `v`/`vt`/`vn`/`f` line is reported as truncated
//!   (a writer that finished writes the newline), unless
//!   [`ReadOptions::allow_unterminated_last_line`] is set.

use std::borrow::Cow;
use std::collections::HashMap;
use std::io::{BufWriter, Write};
use std::ops::Range;
use std::path::Path;
use std::str::SplitWhitespace;

use langshape_geometry::{Mesh, MeshError};

use crate::error::{SourceError, read_file};

/// Default limit on the number of triangles of one mesh.
pub const DEFAULT_MAX_TRIANGLES: usize = 2_000_000;

/// Options of the mesh readers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReadOptions {
    /// Meshes with more triangles (after triangulation) are refused before tobj loads them.
    pub max_triangles: usize,
    /// Accept a last `v`/`f` line without a newline (some exporters omit it); off by default
    /// because it is also what an interrupted copy looks like.
    pub allow_unterminated_last_line: bool,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self {
            max_triangles: DEFAULT_MAX_TRIANGLES,
            allow_unterminated_last_line: false,
        }
    }
}

/// One OBJ group (or object) and the faces it holds in the merged mesh.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ObjGroup {
    /// The `g`/`o` name (tobj's `unnamed_object` before any such line).
    pub name: String,
    /// Its faces, as indices into the merged mesh's triangles.
    pub faces: Range<usize>,
}

/// A whole OBJ file merged into one mesh, with its groups.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjMesh {
    /// Every face of the file in file order, vertices welded (validated, not cleaned).
    pub mesh: Mesh,
    /// In face order, non-overlapping, covering every face.
    pub groups: Vec<ObjGroup>,
}

/// Reads an OBJ file (see the module doc for what is checked).
pub fn read_obj(path: &Path, options: &ReadOptions) -> Result<ObjMesh, SourceError> {
    let bytes = read_file(path, "OBJ file", "check the source paths in the manifest")?;
    parse_obj(path, &bytes, options)
}

/// Parses OBJ text already in memory; `path` only names the file in errors.
pub fn parse_obj(path: &Path, bytes: &[u8], options: &ReadOptions) -> Result<ObjMesh, SourceError> {
    // Lossy decoding: a stray Latin-1 byte in a comment or group name must not make tobj fail
    // with a bare "read error"; geometry lines are ASCII and are checked by the pre-scan.
    let mut text = String::from_utf8_lossy(bytes);
    let scan = prescan(path, &text, options)?;
    if scan.triangles > options.max_triangles {
        return Err(SourceError::MeshTooLarge {
            path: path.to_path_buf(),
            triangles: scan.triangles,
            limit: options.max_triangles,
        });
    }
    if !scan.polyline_keywords.is_empty() {
        // tobj turns `l a b c` into a triangle; comment such lines out (rare, so the copy is
        // only paid by files that have them).
        let mut owned = text.into_owned().into_bytes();
        for &at in &scan.polyline_keywords {
            owned[at] = b'#';
        }
        text = Cow::Owned(String::from_utf8_lossy(&owned).into_owned());
    }

    // `..Default` stays although every field is set today: tobj's `merging`/`reordering`
    // features add fields, and any crate of the build may turn them on.
    #[allow(clippy::needless_update)]
    let load = tobj::LoadOptions {
        triangulate: true,
        // Multi-index mode keys vertices by position index alone, where single-index mode
        // would split them per (v, vt, vn) combination only for the weld to join them again.
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    let mut reader = std::io::Cursor::new(text.as_bytes());
    // Materials are never needed here: refuse to open `.mtl` files at all.
    let (models, _) =
        tobj::load_obj_buf(&mut reader, &load, |_| Err(tobj::LoadError::OpenFileFailed)).map_err(
            |source| SourceError::ObjParse {
                path: path.to_path_buf(),
                source,
            },
        )?;

    let mut mesh = Mesh::default();
    let mut groups: Vec<ObjGroup> = Vec::new();
    let mut weld: HashMap<[u32; 3], u32> = HashMap::with_capacity(scan.vertices);
    for model in &models {
        let m = &model.mesh;
        // Index of each tobj vertex of this model in the welded mesh.
        let local: Vec<u32> = m
            .positions
            .chunks_exact(3)
            .map(|p| {
                let v = [p[0], p[1], p[2]];
                // `+ 0.0` turns -0.0 into +0.0 so both weld together.
                let key = [
                    (v[0] + 0.0).to_bits(),
                    (v[1] + 0.0).to_bits(),
                    (v[2] + 0.0).to_bits(),
                ];
                *weld.entry(key).or_insert_with(|| {
                    mesh.vertices.push(v);
                    (mesh.vertices.len() - 1) as u32
                })
            })
            .collect();
        let start = mesh.triangles.len();
        for t in m.indices.chunks_exact(3) {
            let mut tri = [0u32; 3];
            for (k, &i) in t.iter().enumerate() {
                tri[k] = *local
                    .get(i as usize)
                    .ok_or_else(|| SourceError::MeshInvalid {
                        path: path.to_path_buf(),
                        line: None,
                        source: MeshError::IndexOutOfRange {
                            face: mesh.triangles.len(),
                            vertex: i,
                            count: local.len(),
                        },
                    })?;
            }
            mesh.triangles.push(tri);
        }
        let end = mesh.triangles.len();
        if end == start {
            continue;
        }
        match groups.last_mut() {
            Some(g) if g.name == model.name && g.faces.end == start => g.faces.end = end,
            _ => groups.push(ObjGroup {
                name: model.name.clone(),
                faces: start..end,
            }),
        }
    }
    // tobj keeps only the vertices faces use, so a file without faces has no vertices either:
    // "no triangles" is the message that says what is wrong.
    let checked = if mesh.triangles.is_empty() {
        Err(MeshError::NoTriangles)
    } else {
        mesh.validate()
    };
    checked.map_err(|source| SourceError::MeshInvalid {
        path: path.to_path_buf(),
        line: None,
        source,
    })?;
    if mesh.triangles.len() > options.max_triangles {
        return Err(SourceError::MeshTooLarge {
            path: path.to_path_buf(),
            triangles: mesh.triangles.len(),
            limit: options.max_triangles,
        });
    }
    Ok(ObjMesh { mesh, groups })
}

/// What [`prescan`] found: the size [`parse_obj`] checks and the lines it hides from tobj.
struct PreScan {
    /// `v` lines.
    vertices: usize,
    /// Triangles after fanning polygons.
    triangles: usize,
    /// Byte offsets of the `l` keyword of polyline lines.
    polyline_keywords: Vec<usize>,
}

/// The error for a geometry line that does not parse.
fn malformed(path: &Path, line: usize, reason: String) -> SourceError {
    SourceError::ObjMalformed {
        path: path.to_path_buf(),
        line,
        reason,
    }
}

/// One pass over the text checking every geometry line; no allocation per line.
fn prescan(path: &Path, text: &str, options: &ReadOptions) -> Result<PreScan, SourceError> {
    let mut scan = LineScan {
        path,
        vertices: 0,
        triangles: 0,
        polyline_keywords: Vec::new(),
        max_ref: None,
    };
    let unterminated_start = if text.ends_with('\n') {
        None
    } else {
        Some(text.rfind('\n').map_or(0, |p| p + 1))
    };

    let mut offset = 0usize;
    for (i, raw) in text.split('\n').enumerate() {
        let line_no = i + 1;
        let start = offset;
        offset += raw.len() + 1;
        let line = raw.strip_suffix('\r').unwrap_or(raw);
        let mut words = line.split_whitespace();
        let Some(keyword) = words.next() else {
            continue;
        };
        if matches!(keyword, "v" | "vt" | "vn" | "f")
            && unterminated_start == Some(start)
            && !options.allow_unterminated_last_line
        {
            return Err(SourceError::ObjTruncated {
                path: path.to_path_buf(),
                line: line_no,
                keyword: keyword.to_string(),
            });
        }
        match keyword {
            "v" => scan.vertex(line_no, words)?,
            "vt" | "vn" => scan.texture_or_normal(line_no, keyword, words)?,
            "f" => scan.face(line_no, words)?,
            "l" => {
                // `start` is the line start; the keyword may follow leading whitespace.
                scan.polyline_keywords
                    .push(start + (line.len() - line.trim_start().len()));
            }
            _ => {}
        }
    }
    scan.finish()
}

/// The running counts of [`prescan`], with one checker per kind of geometry line.
struct LineScan<'p> {
    /// The file, for errors.
    path: &'p Path,
    /// `v` lines so far.
    vertices: usize,
    /// Triangles so far, polygons counted as fanned.
    triangles: usize,
    /// Byte offsets of the `l` keyword of polyline lines.
    polyline_keywords: Vec<usize>,
    /// Largest absolute vertex reference seen: (1-based index, line, face index). OBJ readers
    /// (tobj included) accept forward references, so the bound is checked at the end.
    max_ref: Option<(usize, usize, usize)>,
}

impl LineScan<'_> {
    /// A `v x y z [w | r g b]` line: numbers, a non-zero weight, finite coordinates.
    fn vertex(&mut self, line_no: usize, words: SplitWhitespace<'_>) -> Result<(), SourceError> {
        let path = self.path;
        let mut xyz = [0f32; 3];
        let mut w: Option<&str> = None;
        let mut n = 0usize;
        for word in words {
            if n < 3 {
                xyz[n] = word.parse().map_err(|_| {
                    malformed(
                        path,
                        line_no,
                        format!("vertex coordinate `{word}` is not a number"),
                    )
                })?;
            } else if n == 3 {
                w = Some(word);
            }
            n += 1;
        }
        match n {
            3 | 6 => {}
            4 => {
                let w: f32 = w.unwrap_or_default().parse().map_err(|_| {
                    malformed(path, line_no, "vertex weight w is not a number".to_string())
                })?;
                if w == 0.0 {
                    return Err(malformed(path, line_no, "vertex weight w is 0".to_string()));
                }
                for c in &mut xyz {
                    *c /= w;
                }
            }
            _ => {
                return Err(malformed(
                    path,
                    line_no,
                    format!("a vertex needs 3 numbers (or x y z w, or x y z r g b), found {n}"),
                ));
            }
        }
        if !xyz.iter().all(|c| c.is_finite()) {
            return Err(SourceError::MeshInvalid {
                path: path.to_path_buf(),
                line: Some(line_no),
                source: MeshError::NonFiniteVertex {
                    index: self.vertices,
                    value: xyz,
                },
            });
        }
        self.vertices += 1;
        Ok(())
    }

    /// A `vt u v` or `vn x y z` line: enough numbers (tobj checks the references to them).
    fn texture_or_normal(
        &self,
        line_no: usize,
        keyword: &str,
        words: SplitWhitespace<'_>,
    ) -> Result<(), SourceError> {
        let path = self.path;
        let need = if keyword == "vt" { 2 } else { 3 };
        let mut n = 0usize;
        for word in words.take(need) {
            if word.parse::<f32>().is_err() {
                return Err(malformed(
                    path,
                    line_no,
                    format!("`{keyword}` value `{word}` is not a number"),
                ));
            }
            n += 1;
        }
        if n < need {
            return Err(malformed(
                path,
                line_no,
                format!("`{keyword}` needs {need} numbers, found {n}"),
            ));
        }
        Ok(())
    }

    /// An `f v[/vt[/vn]] ...` line: at least 3 well-formed vertex references, relative ones
    /// inside the vertices defined so far; counts its fanned triangles.
    fn face(&mut self, line_no: usize, words: SplitWhitespace<'_>) -> Result<(), SourceError> {
        let mut n = 0usize;
        for word in words {
            self.face_vertex(line_no, word)?;
            n += 1;
        }
        if n < 3 {
            return Err(malformed(
                self.path,
                line_no,
                format!("a face needs at least 3 vertices, found {n}"),
            ));
        }
        self.triangles += n - 2;
        Ok(())
    }

    /// One `v[/vt[/vn]]` word of a face line.
    fn face_vertex(&mut self, line_no: usize, word: &str) -> Result<(), SourceError> {
        let path = self.path;
        let vertices = self.vertices;
        let mut parts = word.split('/');
        let v = parts.next().unwrap_or_default();
        let index: isize = v.parse().map_err(|_| {
            malformed(
                path,
                line_no,
                format!("face vertex `{word}` is not an index"),
            )
        })?;
        for p in parts.by_ref().take(2) {
            if !p.is_empty() && p.parse::<isize>().is_err() {
                return Err(malformed(
                    path,
                    line_no,
                    format!("face vertex `{word}` has a non-numeric texture/normal index"),
                ));
            }
        }
        if parts.next().is_some() {
            return Err(malformed(
                path,
                line_no,
                format!("face vertex `{word}` has more than three `/`-separated indices"),
            ));
        }
        if index == 0 {
            return Err(malformed(
                path,
                line_no,
                "vertex index 0 (OBJ counts vertices from 1)".to_string(),
            ));
        } else if index < 0 {
            if index.unsigned_abs() > vertices {
                return Err(malformed(
                    path,
                    line_no,
                    format!(
                        "relative vertex index {index} reaches before the first vertex ({vertices} defined so far)"
                    ),
                ));
            }
        } else if self.max_ref.is_none_or(|(m, _, _)| index as usize > m) {
            self.max_ref = Some((index as usize, line_no, self.triangles));
        }
        Ok(())
    }

    /// Checks the largest forward reference against the final vertex count.
    fn finish(self) -> Result<PreScan, SourceError> {
        if let Some((index, line, face)) = self.max_ref
            && index > self.vertices
        {
            return Err(SourceError::MeshInvalid {
                path: self.path.to_path_buf(),
                line: Some(line),
                source: MeshError::IndexOutOfRange {
                    face,
                    vertex: u32::try_from(index - 1).unwrap_or(u32::MAX),
                    count: self.vertices,
                },
            });
        }
        // Texture and normal references are tobj's to check (positions are all we keep).
        Ok(PreScan {
            vertices: self.vertices,
            triangles: self.triangles,
            polyline_keywords: self.polyline_keywords,
        })
    }
}

/// Writes a mesh as plain OBJ: `v x y z` (`{:.6}`), then faces (1-based) with a `g name` line
/// where each group starts. `groups`, when not empty, must tile the faces in order (as
/// [`ObjMesh::groups`] do); the bytes depend only on the inputs. Parent folders are created.
pub fn write_obj<S: AsRef<str>>(
    path: &Path,
    mesh: &Mesh,
    groups: &[(S, Range<usize>)],
) -> Result<(), SourceError> {
    mesh.validate().map_err(|source| SourceError::MeshInvalid {
        path: path.to_path_buf(),
        line: None,
        source,
    })?;
    let bad = |reason: String| SourceError::BadTreeObject {
        path: path.to_path_buf(),
        reason,
    };
    let mut next = 0usize;
    for (name, range) in groups {
        let name = name.as_ref();
        if range.start != next || range.end < range.start {
            return Err(bad(format!(
                "group `{name}` covers faces {range:?}, expected it to start at face {next}"
            )));
        }
        if name.is_empty() || name.trim() != name || name.contains(['\n', '\r']) {
            return Err(bad(format!(
                "group name {name:?} must be non-empty, on one line, without surrounding spaces"
            )));
        }
        next = range.end;
    }
    if !groups.is_empty() && next != mesh.triangles.len() {
        return Err(bad(format!(
            "groups cover {next} faces, the mesh has {}",
            mesh.triangles.len()
        )));
    }

    create_parent(path)?;
    let file = std::fs::File::create(path).map_err(|e| SourceError::io(path, e))?;
    let mut w = BufWriter::with_capacity(1 << 16, file);
    let io = |e| SourceError::io(path, e);
    for v in &mesh.vertices {
        writeln!(w, "v {:.6} {:.6} {:.6}", v[0], v[1], v[2]).map_err(io)?;
    }
    let mut starts = groups.iter().filter(|(_, r)| !r.is_empty()).peekable();
    for (i, t) in mesh.triangles.iter().enumerate() {
        while let Some((name, _)) = starts.next_if(|(_, r)| r.start == i) {
            writeln!(w, "g {}", name.as_ref()).map_err(io)?;
        }
        writeln!(w, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1).map_err(io)?;
    }
    w.flush().map_err(io)?;
    Ok(())
}

pub(crate) fn create_parent(path: &Path) -> Result<(), SourceError> {
    if let Some(parent) = path.parent()
        && !parent.as_os_str().is_empty()
    {
        std::fs::create_dir_all(parent).map_err(|e| SourceError::io(parent, e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<ObjMesh, SourceError> {
        parse_obj(Path::new("t.obj"), text.as_bytes(), &ReadOptions::default())
    }

    const TWO_GROUPS: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n\
        g handle\nf 1 2 3\nf 1 2 4\ng body\nf 1 3 4\nf 2 3 4\n";

    #[test]
    fn groups_and_faces_in_file_order() {
        let m = parse(TWO_GROUPS).unwrap();
        assert_eq!(m.mesh.vertices.len(), 4, "vertices welded across groups");
        assert_eq!(m.mesh.triangles.len(), 4);
        assert_eq!(m.mesh.triangles[2], [0, 2, 3]);
        assert_eq!(
            m.groups,
            vec![
                ObjGroup {
                    name: "handle".into(),
                    faces: 0..2
                },
                ObjGroup {
                    name: "body".into(),
                    faces: 2..4
                },
            ]
        );
    }

    #[test]
    fn quads_fan_and_polylines_are_not_faces() {
        let m = parse("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nl 1 2 3\nl 1 2\n").unwrap();
        assert_eq!(m.mesh.triangles.len(), 2);
        assert_eq!(m.groups[0].name, "unnamed_object");
    }

    #[test]
    fn rejects_truncated_and_malformed() {
        let e = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nv 0.5 0.").unwrap_err();
        assert!(
            matches!(e, SourceError::ObjTruncated { line: 5, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("t.obj:5"), "{e}");
        let e = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2").unwrap_err();
        assert!(
            matches!(e, SourceError::ObjTruncated { line: 4, .. }),
            "{e}"
        );
        let opts = ReadOptions {
            allow_unterminated_last_line: true,
            ..Default::default()
        };
        let e = parse_obj(
            Path::new("t.obj"),
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2",
            &opts,
        )
        .unwrap_err();
        assert!(
            matches!(e, SourceError::ObjMalformed { line: 4, .. }),
            "{e}"
        );
        assert!(
            parse_obj(
                Path::new("t.obj"),
                b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3",
                &opts
            )
            .is_ok()
        );
        let e = parse("v 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap_err();
        assert!(
            matches!(e, SourceError::ObjMalformed { line: 1, .. }),
            "{e}"
        );
        let e = parse("v 0 0 x\n").unwrap_err();
        assert!(
            matches!(e, SourceError::ObjMalformed { line: 1, .. }),
            "{e}"
        );
        let e = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n").unwrap_err();
        assert!(
            matches!(e, SourceError::ObjMalformed { line: 4, .. }),
            "{e}"
        );
        let e = parse("v 0 0 0\nf -2 -1 -1\n").unwrap_err();
        assert!(
            matches!(e, SourceError::ObjMalformed { line: 2, .. }),
            "{e}"
        );
        let e = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 a\n").unwrap_err();
        assert!(
            matches!(e, SourceError::ObjMalformed { line: 4, .. }),
            "{e}"
        );
    }

    #[test]
    fn rejects_non_finite_and_missing_vertex() {
        for bad in ["nan", "NaN", "inf", "-inf", "1e99"] {
            let text = format!("v 0 0 0\nv 1 {bad} 0\nv 0 1 0\nf 1 2 3\n");
            let e = parse(&text).unwrap_err();
            assert!(
                matches!(
                    e,
                    SourceError::MeshInvalid {
                        line: Some(2),
                        source: MeshError::NonFiniteVertex { index: 1, .. },
                        ..
                    }
                ),
                "{bad}: {e}"
            );
        }
        let e = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 7\n").unwrap_err();
        assert!(
            matches!(
                e,
                SourceError::MeshInvalid {
                    line: Some(5),
                    source: MeshError::IndexOutOfRange {
                        face: 1,
                        vertex: 6,
                        count: 3
                    },
                    ..
                }
            ),
            "{e}"
        );
        let e = parse("v 0 0 0\nv 1 0 0\n").unwrap_err();
        assert!(
            matches!(
                e,
                SourceError::MeshInvalid {
                    source: MeshError::NoTriangles,
                    ..
                }
            ),
            "{e}"
        );
        let e = parse("").unwrap_err();
        assert!(matches!(e, SourceError::MeshInvalid { .. }), "{e}");
    }

    #[test]
    fn too_large_and_binary_garbage() {
        let opts = ReadOptions {
            max_triangles: 3,
            ..Default::default()
        };
        let e = parse_obj(Path::new("t.obj"), TWO_GROUPS.as_bytes(), &opts).unwrap_err();
        assert!(
            matches!(
                e,
                SourceError::MeshTooLarge {
                    triangles: 4,
                    limit: 3,
                    ..
                }
            ),
            "{e}"
        );
        let mut bytes = b"# caf\xe9\n".to_vec();
        bytes.extend_from_slice(TWO_GROUPS.as_bytes());
        assert!(parse_obj(Path::new("t.obj"), &bytes, &ReadOptions::default()).is_ok());
        let e = parse_obj(
            Path::new("t.obj"),
            &[0xff, 0x00, 0x13, b'\n', b'f', b' ', 0x80],
            &ReadOptions::default(),
        );
        assert!(e.is_err());
    }

    #[test]
    fn write_then_read_is_identical() {
        let m = parse(TWO_GROUPS).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a/b.obj");
        let groups: Vec<(&str, Range<usize>)> = m
            .groups
            .iter()
            .map(|g| (g.name.as_str(), g.faces.clone()))
            .collect();
        write_obj(&p, &m.mesh, &groups).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let text = String::from_utf8(bytes.clone()).unwrap();
        assert!(text.starts_with("v 0.000000 0.000000 0.000000\n"), "{text}");
        assert!(text.contains("g handle\nf 1 2 3\n"), "{text}");
        let back = read_obj(&p, &ReadOptions::default()).unwrap();
        assert_eq!(back, m);
        write_obj(&p, &m.mesh, &groups).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), bytes, "deterministic bytes");
        let e = write_obj(&p, &m.mesh, &[("a", 0..1)]).unwrap_err();
        assert!(matches!(e, SourceError::BadTreeObject { .. }), "{e}");
    }
}

#[cfg(test)]
mod perf {
    use super::*;

    /// `cargo test --release -p langshape-source perf -- --ignored --nocapture`
    #[test]
    #[ignore = "timing only"]
    fn read_a_million_triangles() {
        let n = 708usize; // (n-1)^2 * 2 ~ 1M triangles
        let mut text = String::new();
        use std::fmt::Write as _;
        for i in 0..n {
            for j in 0..n {
                writeln!(
                    text,
                    "v {:.6} {:.6} {:.6}",
                    i as f32 * 0.01,
                    j as f32 * 0.01,
                    0.5
                )
                .unwrap();
            }
        }
        writeln!(text, "g body").unwrap();
        for i in 0..n - 1 {
            for j in 0..n - 1 {
                let a = i * n + j + 1;
                writeln!(text, "f {} {} {}", a, a + 1, a + n).unwrap();
                writeln!(text, "f {} {} {}", a + 1, a + n + 1, a + n).unwrap();
            }
        }
        let t = std::time::Instant::now();
        prescan(Path::new("big.obj"), &text, &ReadOptions::default()).unwrap();
        eprintln!("prescan {:?}", t.elapsed());
        let t = std::time::Instant::now();
        let m = parse_obj(
            Path::new("big.obj"),
            text.as_bytes(),
            &ReadOptions::default(),
        )
        .unwrap();
        eprintln!(
            "{} MB, {} triangles in {:?}",
            text.len() / 1_000_000,
            m.mesh.triangles.len(),
            t.elapsed()
        );
    }
}
