//! The one error type of the source readers and the tree writer. Every variant carries the file
//! it is about (`path`), so a quarantine entry or a build report can say which file to fix, and
//! its message says what is wrong and, where there is one, what to do about it.

use std::path::{Path, PathBuf};

use langshape_geometry::MeshError;

/// Why a source file (or a whole source) cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// The file exists (or should) but the OS refused to read or write it.
    #[error("cannot access {}: {source}", .path.display())]
    Io {
        /// The file or folder the OS refused.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },

    /// A file the layout requires is not there.
    #[error("{what} {} does not exist; {hint}", .path.display())]
    MissingFile {
        /// Where the file should be.
        path: PathBuf,
        /// What the file is (`mesh`, `label file`, `folder`, ...).
        what: &'static str,
        /// Why it is needed or how to restore it.
        hint: String,
    },

    /// A source root is missing: the whole source is unusable until the manifest is fixed.
    #[error("{} is not a folder: fix `{key}` in the manifest", .path.display())]
    RootMissing {
        /// The root the manifest names.
        path: PathBuf,
        /// The manifest key that names it (`source.part_root`, ...).
        key: &'static str,
    },

    /// tobj rejected the OBJ file.
    #[error("{}: OBJ parse error: {source}", .path.display())]
    ObjParse {
        /// The OBJ file.
        path: PathBuf,
        /// tobj's error.
        #[source]
        source: tobj::LoadError,
    },

    /// A `v` or `f` line that cannot be read (found by our own pre-scan, which knows the line).
    #[error("{}:{line}: malformed OBJ line: {reason}", .path.display())]
    ObjMalformed {
        /// The OBJ file.
        path: PathBuf,
        /// The 1-based line number.
        line: usize,
        /// What is wrong with the line.
        reason: String,
    },

    /// The file stops in the middle of a geometry line: an interrupted download or copy.
    #[error(
        "{}:{line}: the file ends in the middle of a `{keyword}` line (no final newline): it is \
         probably truncated, extract or copy it again (if it is complete, append a newline or \
         set ReadOptions::allow_unterminated_last_line)",
        .path.display()
    )]
    ObjTruncated {
        /// The OBJ file.
        path: PathBuf,
        /// The 1-based number of the unterminated last line.
        line: usize,
        /// Its keyword (`v`, `vt`, `vn` or `f`).
        keyword: String,
    },

    /// The geometry breaks a mesh invariant (NaN/inf vertex, face indexing a missing vertex, no
    /// triangles, every face degenerate). `line` is the OBJ line where it is known.
    #[error("{}{}: invalid mesh: {source}", .path.display(), fmt_line(*.line))]
    MeshInvalid {
        /// The mesh file.
        path: PathBuf,
        /// The 1-based OBJ line, when known.
        line: Option<usize>,
        /// The broken invariant.
        #[source]
        source: MeshError,
    },

    /// More triangles than the configured limit (a runaway scan, or an object that would stall
    /// every later stage).
    #[error(
        "{}: {triangles} triangles, above the limit of {limit} (raise ReadOptions::max_triangles \
         or simplify the mesh)",
        .path.display()
    )]
    MeshTooLarge {
        /// The mesh file.
        path: PathBuf,
        /// Its triangle count (after triangulation).
        triangles: usize,
        /// [`crate::ReadOptions::max_triangles`].
        limit: usize,
    },

    /// A point file (`.pts`, or a `_normal` variant `.txt`) line that cannot be read.
    #[error("{}:{line}: bad point line: {reason}", .path.display())]
    PtsParse {
        /// The point file.
        path: PathBuf,
        /// The 1-based line number.
        line: usize,
        /// What is wrong with the line.
        reason: String,
    },

    /// A label file (`.seg` or ground-truth `.faces`) line that cannot be read.
    #[error("{}:{line}: bad label line: {reason}", .path.display())]
    SegParse {
        /// The label file.
        path: PathBuf,
        /// The 1-based line number.
        line: usize,
        /// What is wrong with the line.
        reason: String,
    },

    /// Labels and the things they label differ in number.
    #[error(
        "{}: {labels} labels for {items} {what} in {}; the two files must have one line per item",
        .path.display(),
        .other.display()
    )]
    LengthMismatch {
        /// The label file.
        path: PathBuf,
        /// The file of the labelled items (points or mesh).
        other: PathBuf,
        /// What the items are (`points` or `faces`).
        what: &'static str,
        /// How many items `other` has.
        items: usize,
        /// How many labels `path` has.
        labels: usize,
    },

    /// A label that does not belong to the object's category.
    #[error(
        "{}{}: label {label} is outside {category}'s range {min}..={max}",
        .path.display(),
        fmt_line(*.line)
    )]
    LabelOutOfRange {
        /// The file holding the label.
        path: PathBuf,
        /// Its 1-based line, when known.
        line: Option<usize>,
        /// The label as read.
        label: i64,
        /// The object's category name.
        category: &'static str,
        /// The lowest label the file may use for it (local 1, or the first GLOBAL label).
        min: u32,
        /// The highest label the file may use for it.
        max: u32,
    },

    /// An annotation without a single point or label.
    #[error("{}: the annotation is empty (no points or labels)", .path.display())]
    EmptyAnnotation {
        /// The annotation file.
        path: PathBuf,
    },

    /// A synset that is not one of the 16 ShapeNet-part categories.
    #[error(
        "{}: synset `{synset}` is not one of the 16 ShapeNet-part categories",
        .path.display()
    )]
    UnknownSynset {
        /// The file or folder naming it.
        path: PathBuf,
        /// The synset as written.
        synset: String,
    },

    /// A category asked for (in a filter or a sidecar) that does not exist.
    #[error(
        "{}: `{name}` is not a ShapeNet-part category (use a name such as `mug`, `Mug` or a \
         synset such as `03797390`)",
        .path.display()
    )]
    UnknownCategory {
        /// The file the name was checked against (or the output root of a generated tree).
        path: PathBuf,
        /// The name as given.
        name: String,
    },

    /// Two files give the same object id.
    #[error(
        "{}: object id `{object_id}` is also given by {}; rename one of them",
        .path.display(),
        .other.display()
    )]
    DuplicateModelId {
        /// The file seen second.
        path: PathBuf,
        /// The object id both give (`<synset>/<model_id>`).
        object_id: String,
        /// The file seen first, which keeps the id.
        other: PathBuf,
    },

    /// A model id that would not be a plain file name (it could escape the output folder).
    #[error("{}: model id {model_id:?} is not a plain name: {reason}", .path.display())]
    BadModelId {
        /// The file the id comes from.
        path: PathBuf,
        /// The id as found.
        model_id: String,
        /// Why it is not a plain name.
        reason: &'static str,
    },

    /// The mesh-folder side-car (`parts.toml`) is wrong; `key` is the TOML key at fault.
    #[error("{}{}: {reason}", .path.display(), fmt_key(.key))]
    BadSidecar {
        /// The side-car file.
        path: PathBuf,
        /// The TOML key at fault, when there is one.
        key: Option<String>,
        /// What is wrong.
        reason: String,
    },

    /// Faces of an OBJ group that the side-car gives no part.
    #[error(
        "{}: group `{group}` has no part: map it under `{key}.groups` in {} or set `{key}.\
         unlabelled`",
        .path.display(),
        .sidecar.display()
    )]
    UnmappedGroup {
        /// The OBJ file holding the group.
        path: PathBuf,
        /// The side-car that should map it.
        sidecar: PathBuf,
        /// The side-car key of the object's mapping.
        key: String,
        /// The OBJ group name.
        group: String,
    },

    /// A malformed line of `synsetoffset2category.txt`.
    #[error("{}:{line}: {reason}", .path.display())]
    BadSynsetOffset {
        /// The category file.
        path: PathBuf,
        /// The 1-based line number.
        line: usize,
        /// What is wrong with the line.
        reason: String,
    },

    /// A `shuffled_*_file_list.json` that is not a list of `shape_data/<synset>/<model_id>`.
    #[error("{}: bad split file: {reason} (fix or delete the file)", .path.display())]
    BadSplit {
        /// The split file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },

    /// The tree writer was handed an object that cannot be written consistently.
    #[error("{}: cannot write: {reason}", .path.display())]
    BadTreeObject {
        /// The file the object would be written to.
        path: PathBuf,
        /// What is inconsistent.
        reason: String,
    },
}

fn fmt_line(line: Option<usize>) -> String {
    line.map(|l| format!(":{l}")).unwrap_or_default()
}

fn fmt_key(key: &Option<String>) -> String {
    key.as_ref()
        .map(|k| format!(": key `{k}`"))
        .unwrap_or_default()
}

impl SourceError {
    /// The file this error is about.
    pub fn path(&self) -> &Path {
        match self {
            Self::Io { path, .. }
            | Self::MissingFile { path, .. }
            | Self::RootMissing { path, .. }
            | Self::ObjParse { path, .. }
            | Self::ObjMalformed { path, .. }
            | Self::ObjTruncated { path, .. }
            | Self::MeshInvalid { path, .. }
            | Self::MeshTooLarge { path, .. }
            | Self::PtsParse { path, .. }
            | Self::SegParse { path, .. }
            | Self::LengthMismatch { path, .. }
            | Self::LabelOutOfRange { path, .. }
            | Self::EmptyAnnotation { path }
            | Self::UnknownSynset { path, .. }
            | Self::UnknownCategory { path, .. }
            | Self::DuplicateModelId { path, .. }
            | Self::BadModelId { path, .. }
            | Self::BadSidecar { path, .. }
            | Self::UnmappedGroup { path, .. }
            | Self::BadSynsetOffset { path, .. }
            | Self::BadSplit { path, .. }
            | Self::BadTreeObject { path, .. } => path,
        }
    }

    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Reads a whole file, turning "not found" into [`SourceError::MissingFile`] so the message
/// says which file of the layout is absent rather than a bare OS error.
pub(crate) fn read_file(
    path: &Path,
    what: &'static str,
    hint: &str,
) -> Result<Vec<u8>, SourceError> {
    std::fs::read(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            SourceError::MissingFile {
                path: path.to_path_buf(),
                what,
                hint: hint.to_string(),
            }
        } else {
            SourceError::io(path, e)
        }
    })
}

/// Checks that a model id is a plain file name: it becomes a path component of every output,
/// so `..`, separators or a leading dot would let it escape or hide in the output folder.
pub fn check_model_id(model_id: &str) -> Result<(), &'static str> {
    if model_id.is_empty() {
        return Err("it is empty");
    }
    if model_id.contains('/') || model_id.contains('\\') {
        return Err("it contains a path separator");
    }
    if model_id.contains("..") {
        return Err("it contains `..`");
    }
    if model_id.contains('\0') {
        return Err("it contains a NUL byte");
    }
    if model_id.starts_with('.') {
        return Err("it starts with `.`");
    }
    // Control characters (a newline above all) would break the line-based files we write.
    if model_id.chars().any(char::is_control) {
        return Err("it contains a control character");
    }
    Ok(())
}
