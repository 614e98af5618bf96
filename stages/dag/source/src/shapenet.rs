//! Scanning and loading ShapeNetCore v2 meshes with their ShapeNet-part annotations, and the
//! object types shared by every source kind.
//!
//! Layouts read (`core_root` = ShapeNetCore.v2, `part_root` = the part benchmark):
//! - meshes: `core_root/<synset>/<model_id>/models/model_normalized.obj`;
//! - both variants: `part_root/synsetoffset2category.txt` (`Category<TAB>synset` lines) and
//!   `part_root/train_test_split/shuffled_{train,val,test}_file_list.json` (JSON lists of
//!   `"shape_data/<synset>/<model_id>"`; a missing split file leaves those objects without
//!   split);
//! - [`PartVariant::V0`]: `part_root/<synset>/points/<model_id>.pts` (`x y z` per line) and
//!   `part_root/<synset>/points_label/<model_id>.seg` (one LOCAL label 1..k per line);
//! - [`PartVariant::Normal`]: `part_root/<synset>/<model_id>.txt` (`x y z nx ny nz label`, GLOBAL
//!   labels 0..49).
//!
//! Ground truth: when `core_root` has a sibling folder `gt` (i.e. `core_root/../gt`), a file
//! `gt/<synset>/<model_id>.faces` (one LOCAL label per face of the OBJ as written, in file
//! order, before cleaning) is picked up by [`scan`] and loaded by [`load`]. The tree writer
//! ([`crate::tree`]) writes it for procedural objects, so label transfer can be scored.
//!
//! A source root or the category file that is missing makes the whole source unusable: a hard
//! error naming the manifest key to fix. Anything wrong with one object (no mesh, no labels, an
//! unknown synset folder, a model id that is not a plain name, a duplicate) is a [`ScanIssue`]
//! and the scan goes on.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use langshape_geometry::Mesh;
use langshape_geometry::mesh::CleanReport;
use langshape_schema::{CATEGORIES, Category, category_by_name, category_by_synset};

use crate::error::{SourceError, check_model_id, read_file};
use crate::mesh_folder::{self, MassRule, PartMap, SizeRule, UpAxis};
use crate::obj::{ObjMesh, ReadOptions, read_obj};
use crate::text;

/// Name of the category file of both part variants.
pub const SYNSET_OFFSET_FILE: &str = "synsetoffset2category.txt";
/// Folder of the split lists, under the part root.
pub const SPLIT_DIR: &str = "train_test_split";
/// The split names, in the order a conflict is resolved (first wins).
pub const SPLITS: [&str; 3] = ["train", "val", "test"];
/// Sibling folder of `core_root` holding ground-truth face labels.
pub const GT_DIR: &str = "gt";

/// File name of split `split`'s list.
pub fn split_file_name(split: &str) -> String {
    format!("shuffled_{split}_file_list.json")
}

/// Which of the two published part annotations `part_root` holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PartVariant {
    /// `shapenetcore_partanno_segmentation_benchmark_v0`: `.pts` + `.seg`.
    V0,
    /// `shapenetcore_partanno_segmentation_benchmark_v0_normal`: `.txt` with normals.
    Normal,
}

/// Where the real ShapeNet data lie.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShapeNetLayout {
    /// The ShapeNetCore.v2 folder (`<synset>/<model_id>/models/model_normalized.obj`).
    pub core_root: PathBuf,
    /// The part benchmark folder (`synsetoffset2category.txt`, points, labels, splits).
    pub part_root: PathBuf,
    /// Which part annotation `part_root` holds.
    pub variant: PartVariant,
}

/// What kind of source an object comes from (decides how [`load`] reads its annotation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SourceKind {
    /// ShapeNetCore v2 mesh with a ShapeNet-part v0 `.pts` + `.seg` annotation.
    ShapeNetV0,
    /// ShapeNetCore v2 mesh with a `_normal` variant `.txt` annotation.
    ShapeNetNormal,
    /// A user's OBJ whose groups the side-car maps to parts (face labels, no points).
    MeshFolder,
}

/// One object found by a scan; nothing is read yet beyond file listings.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectSource {
    /// `<synset>/<model_id>`.
    pub object_id: String,
    /// The category's 8-digit synset.
    pub synset: String,
    /// The object's plain name within the synset.
    pub model_id: String,
    /// The object's category.
    pub category: &'static Category,
    /// The OBJ file.
    pub mesh_path: PathBuf,
    /// Where the annotation lives: the `.pts` (V0), the `.txt` (Normal), or the side-car
    /// `parts.toml` (mesh folder), so that fingerprinting it follows annotation changes.
    pub points_path: PathBuf,
    /// The `.seg` file (V0 only).
    pub labels_path: Option<PathBuf>,
    /// `train`, `val` or `test` when the source says so.
    pub split: Option<String>,
    /// Which reader [`load`] uses for the annotation.
    pub kind: SourceKind,
    /// Ground-truth face labels when present (see the module doc).
    pub ground_truth_path: Option<PathBuf>,
    /// Group -> label mapping (mesh folders only).
    pub part_map: Option<PartMap>,
    /// How the object's metric size is chosen (a mesh folder may keep the mesh's own).
    pub size: SizeRule,
    /// How the object's mass is chosen (a mesh folder may give it).
    pub mass: MassRule,
    /// The mesh file's up axis; [`load`] turns it to +y (a mesh folder may declare it).
    pub up: UpAxis,
}

impl ObjectSource {
    /// Every file [`load`] reads for this object, for fingerprints.
    pub fn input_files(&self) -> Vec<&Path> {
        let mut out = vec![self.mesh_path.as_path(), self.points_path.as_path()];
        out.extend(self.labels_path.as_deref());
        out.extend(self.ground_truth_path.as_deref());
        out
    }
}

/// An object (or a file) a scan had to leave out, and why.
#[derive(Debug)]
pub struct ScanIssue {
    /// The object left out, when the issue is about one.
    pub object_id: Option<String>,
    /// The file at fault (the error's own path).
    pub path: PathBuf,
    /// What is wrong.
    pub error: SourceError,
}

impl ScanIssue {
    pub(crate) fn new(object_id: Option<String>, error: SourceError) -> Self {
        Self {
            object_id,
            path: error.path().to_path_buf(),
            error,
        }
    }
}

/// The result of a scan: usable objects sorted by id, and the issues, sorted by path.
#[derive(Debug, Default)]
pub struct Scan {
    /// The usable objects, sorted by object id.
    pub objects: Vec<ObjectSource>,
    /// What was left out and why, sorted by path then object id.
    pub issues: Vec<ScanIssue>,
}

impl Scan {
    pub(crate) fn finish(mut self) -> Self {
        self.objects.sort_by(|a, b| a.object_id.cmp(&b.object_id));
        self.issues
            .sort_by(|a, b| (&a.path, &a.object_id).cmp(&(&b.path, &b.object_id)));
        self
    }
}

/// The part annotation of a loaded object.
#[derive(Debug, Clone, PartialEq)]
pub enum Annotation {
    /// ShapeNet-part points (NOT in the mesh frame) and their GLOBAL labels.
    Points {
        /// The points, in the annotation's own (v0) frame.
        points: Vec<[f64; 3]>,
        /// GLOBAL label of each point.
        labels: Vec<u8>,
    },
    /// One GLOBAL label per kept face of the cleaned mesh (mesh folders).
    FaceLabels(Vec<u8>),
}

/// An object read into memory: the cleaned mesh and its annotation.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedObject {
    /// Validated and cleaned.
    pub mesh: Mesh,
    /// What cleaning removed.
    pub clean: CleanReport,
    /// The part labels: points (ShapeNet) or one per kept face (mesh folders).
    pub annotation: Annotation,
    /// GLOBAL label per kept face, when a ground-truth file exists.
    pub ground_truth_faces: Option<Vec<u8>>,
    /// Per-point normals of the `_normal` variant (same order as the points).
    pub point_normals: Option<Vec<[f64; 3]>>,
    /// Index in the file's face order of each kept face (per-face data follow with it).
    pub kept_faces: Vec<usize>,
}

/// Scans a ShapeNet layout, optionally only some categories (names such as `mug`, ShapeNet
/// names such as `Mug`, or synsets).
pub fn scan(layout: &ShapeNetLayout, categories: Option<&[&str]>) -> Result<Scan, SourceError> {
    let part_root = &layout.part_root;
    check_roots(layout)?;
    let offset_path = part_root.join(SYNSET_OFFSET_FILE);
    let offset_bytes = read_file(
        &offset_path,
        "ShapeNet-part category file",
        "point `source.part_root` at the folder holding it \
         (shapenetcore_partanno_segmentation_benchmark_v0 or its _normal variant)",
    )?;
    let wanted = wanted_categories(&offset_path, categories)?;
    let wanted = wanted.as_deref();

    let mut out = Scan::default();
    let listed = parse_synset_offset(&offset_path, &offset_bytes, &mut out.issues);
    let splits = read_splits(part_root, &mut out.issues)?;
    report_unlisted(part_root, &offset_path, wanted, &listed, &mut out.issues);

    let mut objects = ObjectScan {
        layout,
        splits: &splits,
        seen: HashMap::new(),
    };
    for category in CATEGORIES
        .iter()
        .filter(|c| listed.contains(&c.synset) && is_wanted(wanted, c))
    {
        objects.category(category, wanted.is_some(), &mut out);
    }
    Ok(out.finish())
}

/// Both roots must be folders: without either the whole source is unusable.
fn check_roots(layout: &ShapeNetLayout) -> Result<(), SourceError> {
    if !layout.part_root.is_dir() {
        return Err(SourceError::RootMissing {
            path: layout.part_root.clone(),
            key: "source.part_root",
        });
    }
    if !layout.core_root.is_dir() {
        return Err(SourceError::RootMissing {
            path: layout.core_root.clone(),
            key: "source.core_root",
        });
    }
    Ok(())
}

/// The categories a scan asks for (`None`: all), each name resolved by name or synset; an
/// unknown one is an error naming the category file.
fn wanted_categories(
    offset_path: &Path,
    categories: Option<&[&str]>,
) -> Result<Option<Vec<&'static Category>>, SourceError> {
    categories
        .map(|names| {
            names
                .iter()
                .map(|n| {
                    category_by_name(n)
                        .or_else(|| category_by_synset(n))
                        .ok_or_else(|| SourceError::UnknownCategory {
                            path: offset_path.to_path_buf(),
                            name: (*n).to_string(),
                        })
                })
                .collect::<Result<Vec<_>, _>>()
        })
        .transpose()
}

/// Whether `c` is among the `wanted` categories (all are when none are named).
fn is_wanted(wanted: Option<&[&'static Category]>, c: &Category) -> bool {
    wanted.is_none_or(|w| w.iter().any(|x| x.synset == c.synset))
}

/// Issues for what the category file leaves out: requested categories it does not list
/// (rather than returning nothing for them), and synset-like folders that are not listed or
/// not known.
fn report_unlisted(
    part_root: &Path,
    offset_path: &Path,
    wanted: Option<&[&'static Category]>,
    listed: &BTreeSet<&'static str>,
    issues: &mut Vec<ScanIssue>,
) {
    if let Some(w) = wanted {
        for c in w {
            if !listed.contains(&c.synset) {
                issues.push(ScanIssue::new(
                    None,
                    SourceError::MissingFile {
                        path: offset_path.to_path_buf(),
                        what: "category file",
                        hint: format!(
                            "it does not list {} ({}), which the manifest asks for",
                            c.shapenet_name, c.synset
                        ),
                    },
                ));
            }
        }
    }
    for (name, path) in sorted_dir(part_root).unwrap_or_default() {
        let Some(name) = name else { continue };
        if !path.is_dir() || name.len() != 8 || !name.bytes().all(|b| b.is_ascii_digit()) {
            continue;
        }
        match category_by_synset(&name) {
            None => issues.push(ScanIssue::new(
                None,
                SourceError::UnknownSynset { path, synset: name },
            )),
            Some(c) if is_wanted(wanted, c) && !listed.contains(&c.synset) => {
                issues.push(ScanIssue::new(
                    None,
                    SourceError::MissingFile {
                        path: offset_path.to_path_buf(),
                        what: "category file",
                        hint: format!(
                            "it does not list synset {name}, whose folder {} is ignored",
                            path.display()
                        ),
                    },
                ))
            }
            Some(_) => {}
        }
    }
}

/// The per-object part of a scan: what it needs across categories, and the ids seen so far
/// (a second file with the same id is a duplicate).
struct ObjectScan<'a> {
    layout: &'a ShapeNetLayout,
    /// (synset, model_id) -> split, from [`read_splits`].
    splits: &'a BTreeMap<(String, String), &'static str>,
    /// Object id -> the annotation file that claimed it first.
    seen: HashMap<String, PathBuf>,
}

impl ObjectScan<'_> {
    /// Adds one listed category's objects (or issues) to `out`, in file-name order.
    /// `by_name`: the caller named the categories, so a missing folder is worth an issue.
    fn category(&mut self, category: &'static Category, by_name: bool, out: &mut Scan) {
        let part_root = &self.layout.part_root;
        let synset = category.synset;
        let (dir, ext) = match self.layout.variant {
            PartVariant::V0 => (part_root.join(synset).join("points"), "pts"),
            PartVariant::Normal => (part_root.join(synset), "txt"),
        };
        let entries = match sorted_dir(&dir) {
            Ok(e) => e,
            // A category the file lists but the tree lacks is worth an issue only when the
            // caller asked for it by name (trees written for some categories list all 16).
            Err(SourceError::MissingFile { .. }) if !by_name => return,
            Err(error) => {
                out.issues.push(ScanIssue::new(None, error));
                return;
            }
        };
        for (name, points_path) in entries {
            self.entry(category, ext, name, points_path, out);
        }
    }

    /// Adds one annotation file of a category's folder to `out`: its object or an issue
    /// (nothing for a file of another extension).
    fn entry(
        &mut self,
        category: &'static Category,
        ext: &str,
        name: Option<String>,
        points_path: PathBuf,
        out: &mut Scan,
    ) {
        let synset = category.synset;
        let Some(name) = name else {
            out.issues.push(ScanIssue::new(
                None,
                SourceError::BadModelId {
                    model_id: points_path.to_string_lossy().into_owned(),
                    path: points_path,
                    reason: "the file name is not UTF-8",
                },
            ));
            return;
        };
        let Some(model_id) = name.strip_suffix(ext).and_then(|s| s.strip_suffix('.')) else {
            return;
        };
        let object_id = format!("{synset}/{model_id}");
        self.object(category, model_id, object_id, points_path, out);
    }

    /// Adds the object of a plain, first-seen model id whose label file (V0) and mesh exist
    /// to `out`, or the issue with it.
    fn object(
        &mut self,
        category: &'static Category,
        model_id: &str,
        object_id: String,
        points_path: PathBuf,
        out: &mut Scan,
    ) {
        let layout = self.layout;
        let synset = category.synset;
        if let Err(reason) = check_model_id(model_id) {
            out.issues.push(ScanIssue::new(
                Some(object_id),
                SourceError::BadModelId {
                    path: points_path,
                    model_id: model_id.to_string(),
                    reason,
                },
            ));
            return;
        }
        if let Some(other) = self.seen.get(&object_id) {
            out.issues.push(ScanIssue::new(
                Some(object_id.clone()),
                SourceError::DuplicateModelId {
                    path: points_path,
                    object_id,
                    other: other.clone(),
                },
            ));
            return;
        }
        self.seen.insert(object_id.clone(), points_path.clone());
        let labels_path = match layout.variant {
            PartVariant::V0 => {
                let p = layout
                    .part_root
                    .join(synset)
                    .join("points_label")
                    .join(format!("{model_id}.seg"));
                if !p.is_file() {
                    out.issues.push(ScanIssue::new(
                        Some(object_id),
                        SourceError::MissingFile {
                            path: p,
                            what: "label file",
                            hint: format!(
                                "{} has no labels; restore it or remove the point file",
                                points_path.display()
                            ),
                        },
                    ));
                    return;
                }
                Some(p)
            }
            PartVariant::Normal => None,
        };
        let mesh_path = layout
            .core_root
            .join(synset)
            .join(model_id)
            .join("models")
            .join("model_normalized.obj");
        if !mesh_path.is_file() {
            out.issues.push(ScanIssue::new(
                Some(object_id),
                SourceError::MissingFile {
                    path: mesh_path,
                    what: "mesh",
                    hint: "the annotated object has no ShapeNetCore v2 mesh; check that \
                           `source.core_root` is the ShapeNetCore.v2 folder"
                        .to_string(),
                },
            ));
            return;
        }
        let ground_truth_path = ground_truth_path(&layout.core_root, synset, model_id);
        out.objects.push(ObjectSource {
            split: self
                .splits
                .get(&(synset.to_string(), model_id.to_string()))
                .map(|s| s.to_string()),
            object_id,
            synset: synset.to_string(),
            model_id: model_id.to_string(),
            category,
            mesh_path,
            points_path,
            labels_path,
            kind: match layout.variant {
                PartVariant::V0 => SourceKind::ShapeNetV0,
                PartVariant::Normal => SourceKind::ShapeNetNormal,
            },
            ground_truth_path,
            part_map: None,
            size: SizeRule::CategoryRange(None),
            mass: MassRule::CategoryRange(None),
            up: UpAxis::PlusY,
        });
    }
}

/// `core_root/../gt/<synset>/<model_id>.faces` when it exists.
fn ground_truth_path(core_root: &Path, synset: &str, model_id: &str) -> Option<PathBuf> {
    let p = core_root
        .parent()?
        .join(GT_DIR)
        .join(synset)
        .join(format!("{model_id}.faces"));
    p.is_file().then_some(p)
}

/// A folder's entries sorted by name (`None` for names that are not UTF-8).
pub(crate) fn sorted_dir(dir: &Path) -> Result<Vec<(Option<String>, PathBuf)>, SourceError> {
    let rd = std::fs::read_dir(dir).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            SourceError::MissingFile {
                path: dir.to_path_buf(),
                what: "folder",
                hint: "the source layout expects it".to_string(),
            }
        } else {
            SourceError::io(dir, e)
        }
    })?;
    let mut out = Vec::new();
    for entry in rd {
        let entry = entry.map_err(|e| SourceError::io(dir, e))?;
        out.push((entry.file_name().into_string().ok(), entry.path()));
    }
    out.sort_by(|a, b| a.1.cmp(&b.1));
    Ok(out)
}

/// The synsets `synsetoffset2category.txt` lists; bad lines become issues.
fn parse_synset_offset(
    path: &Path,
    bytes: &[u8],
    issues: &mut Vec<ScanIssue>,
) -> BTreeSet<&'static str> {
    let mut listed = BTreeSet::new();
    let text = String::from_utf8_lossy(bytes);
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let bad = |reason: String| {
            ScanIssue::new(
                None,
                SourceError::BadSynsetOffset {
                    path: path.to_path_buf(),
                    line: line_no,
                    reason,
                },
            )
        };
        let Some((name, synset)) = line.rsplit_once(char::is_whitespace) else {
            issues.push(bad(format!(
                "expected `Category<TAB>synset`, found `{line}`"
            )));
            continue;
        };
        let (name, synset) = (name.trim(), synset.trim());
        let Some(category) = category_by_synset(synset) else {
            issues.push(ScanIssue::new(
                None,
                SourceError::UnknownSynset {
                    path: path.to_path_buf(),
                    synset: synset.to_string(),
                },
            ));
            continue;
        };
        // The synset decides; a different name is worth a word but not the category.
        if category_by_name(name).is_none_or(|c| c.synset != synset) {
            issues.push(bad(format!(
                "name `{name}` does not match synset {synset} ({}); the synset is used",
                category.shapenet_name
            )));
        }
        listed.insert(category.synset);
    }
    listed
}

/// (synset, model_id) -> split, from the three JSON lists when present.
fn read_splits(
    part_root: &Path,
    issues: &mut Vec<ScanIssue>,
) -> Result<BTreeMap<(String, String), &'static str>, SourceError> {
    let mut out = BTreeMap::new();
    let dir = part_root.join(SPLIT_DIR);
    for split in SPLITS {
        let path = dir.join(split_file_name(split));
        if !path.is_file() {
            continue;
        }
        let bytes = read_file(&path, "split file", "")?;
        let entries: Vec<String> =
            serde_json::from_slice(&bytes).map_err(|e| SourceError::BadSplit {
                path: path.clone(),
                reason: format!("not a JSON list of strings: {e}"),
            })?;
        for entry in entries {
            let mut parts = entry.rsplit('/');
            let (Some(model_id), Some(synset)) = (parts.next(), parts.next()) else {
                return Err(SourceError::BadSplit {
                    path,
                    reason: format!("entry `{entry}` is not `shape_data/<synset>/<model_id>`"),
                });
            };
            let key = (synset.to_string(), model_id.to_string());
            match out.get(&key) {
                Some(first) if *first != split => issues.push(ScanIssue::new(
                    Some(format!("{synset}/{model_id}")),
                    SourceError::BadSplit {
                        path: path.clone(),
                        reason: format!("`{entry}` is also in the {first} list, which is kept"),
                    },
                )),
                Some(_) => {}
                None => {
                    out.insert(key, split);
                }
            }
        }
    }
    Ok(out)
}

/// Reads one object: its mesh (validated, then cleaned, with every per-face array following the
/// kept faces), its annotation and its ground truth when there is one.
pub fn load(obj: &ObjectSource, options: &ReadOptions) -> Result<LoadedObject, SourceError> {
    let ObjMesh { mut mesh, groups } = read_obj(&obj.mesh_path, options)?;
    if obj.up != UpAxis::PlusY {
        for v in &mut mesh.vertices {
            *v = obj.up.to_y_up(*v);
        }
    }
    let raw_faces = mesh.triangles.len();
    // Cleaning first: a mesh of nothing but degenerate faces is the problem to report, not
    // whatever per-face file goes with it. `groups` still index the file's faces.
    let (clean, kept_faces) = mesh.clean().map_err(|source| SourceError::MeshInvalid {
        path: obj.mesh_path.clone(),
        line: None,
        source,
    })?;
    let raw_face_labels = match (&obj.kind, &obj.part_map) {
        (SourceKind::MeshFolder, Some(map)) => Some(mesh_folder::face_labels(
            map,
            obj.category,
            &obj.mesh_path,
            &groups,
            raw_faces,
        )?),
        (SourceKind::MeshFolder, None) => {
            return Err(SourceError::BadSidecar {
                path: obj.points_path.clone(),
                key: None,
                reason: format!("no part mapping for {}", obj.mesh_path.display()),
            });
        }
        _ => None,
    };
    let raw_gt = obj
        .ground_truth_path
        .as_deref()
        .map(|p| {
            let labels = text::read_local_labels(p, obj.category)?;
            if labels.len() != raw_faces {
                return Err(SourceError::LengthMismatch {
                    path: p.to_path_buf(),
                    other: obj.mesh_path.clone(),
                    what: "faces",
                    items: raw_faces,
                    labels: labels.len(),
                });
            }
            Ok(labels)
        })
        .transpose()?;

    // `raw` has one entry per face of the file (checked above), so every kept index is in it.
    let follow = |raw: Vec<u8>| -> Vec<u8> {
        kept_faces
            .iter()
            .filter_map(|&i| raw.get(i).copied())
            .collect()
    };

    let mut point_normals = None;
    let annotation = match obj.kind {
        SourceKind::ShapeNetV0 => {
            let points = text::read_pts(&obj.points_path)?;
            let labels_path =
                obj.labels_path
                    .as_deref()
                    .ok_or_else(|| SourceError::MissingFile {
                        path: obj.points_path.with_extension("seg"),
                        what: "label file",
                        hint: "a V0 object needs its .seg file".to_string(),
                    })?;
            let labels = text::read_local_labels(labels_path, obj.category)?;
            if labels.len() != points.len() {
                return Err(SourceError::LengthMismatch {
                    path: labels_path.to_path_buf(),
                    other: obj.points_path.clone(),
                    what: "points",
                    items: points.len(),
                    labels: labels.len(),
                });
            }
            Annotation::Points { points, labels }
        }
        SourceKind::ShapeNetNormal => {
            let (points, normals, labels) =
                text::read_normal_points(&obj.points_path, obj.category)?;
            point_normals = Some(normals);
            Annotation::Points { points, labels }
        }
        SourceKind::MeshFolder => {
            Annotation::FaceLabels(follow(raw_face_labels.unwrap_or_default()))
        }
    };
    let ground_truth_faces = raw_gt.map(follow);
    Ok(LoadedObject {
        mesh,
        clean,
        annotation,
        ground_truth_faces,
        point_normals,
        kept_faces,
    })
}

#[cfg(test)]
mod tests;
