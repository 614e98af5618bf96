//! A user's own objects: a folder of OBJ files whose parts are OBJ groups, with a side-car
//! `parts.toml` saying which category each file is and which part each group is.
//!
//! Layout: `ROOT/<name>.obj` (extension in any case; sub-folders are not searched) and
//! `ROOT/parts.toml`. Object ids are `<synset>/<name>`; `<name>` must be a plain name (no
//! separators, no `..`, no leading `.`). Two files giving the same id (`a.obj`, `a.OBJ`) are
//! both left out as scan issues.
//!
//! ```toml
//! # Applies to every OBJ without its own [objects.<name>] entry (optional).
//! [default]
//! category = "mug"        # name (`mug`), ShapeNet name (`Mug`) or synset (`03797390`)
//! unlabelled = "body"     # optional: part of faces whose group is not mapped
//! split = "train"         # optional: train | val | test
//! [default.groups]        # OBJ group (or object) name -> part name of the category
//! Handle = "handle"
//! Cup = "body"
//!
//! # One file, ROOT/chair_07.obj; replaces [default] entirely for that file.
//! [objects.chair_07]
//! category = "chair"
//! [objects.chair_07.groups]
//! backrest = "back"
//! cushion = "seat"
//! legs = "leg"
//!
//! # A category beyond ShapeNet-part's 16 (optional, any number): its parts in label order,
//! # optionally its object-id prefix (the name by default) and its size range.
//! [categories.hammer]
//! parts = ["head", "handle"]
//! size_m = [0.25, 0.35]   # longest side, metres; needed unless its entries keep their size
//!
//! # A metric scan keeps its own size (`native`: OBJ units are metres), or a given scale
//! # (`scale = 0.001` for millimetres); by default the size is drawn from the category range.
//! [objects.ycb_hammer]
//! category = "hammer"
//! size = "native"
//! ```
//!
//! Rules, checked strictly (every error names `parts.toml` and the key at fault):
//! - unknown keys anywhere are errors; `category` is required in every entry;
//! - a part name must be one of the entry category's parts; its global label is the first
//!   label with that name (the lamp's two `base` labels give the first);
//! - a group whose name is itself a part name of the category (`g handle` in a mug) needs no
//!   line: it maps to that part (so trees written by [`crate::tree`] read back with only a
//!   `category`);
//! - faces in a group that is neither mapped nor a part name take `unlabelled`, and without it
//!   the object fails to load, naming the group;
//! - every group listed under `[objects.<name>.groups]` must exist in that OBJ (a typo would
//!   otherwise leave faces unlabelled); groups under `[default.groups]` need not, since the
//!   default serves files with different groups;
//! - an `[objects.<name>]` entry without `ROOT/<name>.obj` is an error, an OBJ with neither its
//!   own entry nor `[default]` is a scan issue;
//! - faces before any `g`/`o` line are in tobj's group `unnamed_object`;
//! - declared categories get labels after ShapeNet-part's 0..49 (see
//!   [`langshape_schema::user_categories`]); their names and synsets may not reuse a built-in
//!   one; a declared category's entries need `size_m` unless they keep their size;
//! - `size` is `category` (the default) or `native`; `scale` (mesh units to metres) may stand
//!   with `native` or alone.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use langshape_schema::{
    Category, CategoryDecl, category_by_name, category_by_synset, part_names, user_categories,
};
use serde::Deserialize;

use crate::error::{SourceError, check_model_id, read_file};
use crate::obj::ObjGroup;
use crate::shapenet::{ObjectSource, SPLITS, Scan, ScanIssue, SourceKind, sorted_dir};

/// File name of the side-car.
pub const SIDECAR_FILE: &str = "parts.toml";

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SidecarFile {
    default: Option<EntryFile>,
    #[serde(default)]
    objects: BTreeMap<String, EntryFile>,
    #[serde(default)]
    categories: BTreeMap<String, CategoryFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CategoryFile {
    parts: Vec<String>,
    synset: Option<String>,
    size_m: Option<[f64; 2]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct EntryFile {
    category: String,
    #[serde(default)]
    groups: BTreeMap<String, String>,
    unlabelled: Option<String>,
    split: Option<String>,
    size: Option<String>,
    scale: Option<f64>,
}

/// How an object's metric size is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SizeRule {
    /// The longest side is drawn from a range: the side-car's `size_m` for a declared
    /// category, the manifest's `[scale]` for a built-in one (`None`).
    CategoryRange(Option<[f64; 2]>),
    /// The mesh's units are metres: scale 1.
    Native,
    /// Mesh units times this factor are metres.
    Given(f64),
}

impl SizeRule {
    /// The `scale_source` column's value.
    pub fn source_name(&self) -> &'static str {
        match self {
            SizeRule::CategoryRange(_) => "category_range",
            SizeRule::Native => "native",
            SizeRule::Given(_) => "given",
        }
    }
}

/// The resolved group -> GLOBAL label mapping of one side-car entry.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PartMap {
    /// The side-car file the mapping comes from.
    pub sidecar: PathBuf,
    /// TOML key of the entry: `default` or `objects.<name>`.
    pub key: String,
    /// OBJ group name -> GLOBAL part label, as listed under the entry's `groups`.
    pub groups: BTreeMap<String, u8>,
    /// GLOBAL label of faces whose group is neither listed nor a part name, when set.
    pub unlabelled: Option<u8>,
    /// Whether every listed group must exist in the OBJ (per-object entries).
    pub require_listed_groups: bool,
}

struct Entry {
    category: &'static Category,
    map: PartMap,
    split: Option<String>,
    size: SizeRule,
}

/// `objects.<name>` with the name quoted when TOML needs it.
fn object_key(name: &str) -> String {
    if !name.is_empty()
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
    {
        format!("objects.{name}")
    } else {
        format!("objects.{name:?}")
    }
}

fn sidecar_err(path: &Path, key: String, reason: String) -> SourceError {
    SourceError::BadSidecar {
        path: path.to_path_buf(),
        key: Some(key),
        reason,
    }
}

/// Global label of the first local label of `category` named `part`.
pub fn part_label(category: &Category, part: &str) -> Option<u8> {
    category
        .parts
        .iter()
        .position(|p| *p == part)
        .map(|i| category.first_label + i as u8)
}

/// The size rule of one entry (`size`, `scale`, and the category's `size_m`).
fn size_rule(
    sidecar: &Path,
    key: &str,
    category: &Category,
    entry: &EntryFile,
    sizes: &BTreeMap<String, [f64; 2]>,
) -> Result<SizeRule, SourceError> {
    if let Some(f) = entry.scale
        && !(f.is_finite() && f > 0.0 && f <= 1000.0)
    {
        return Err(sidecar_err(
            sidecar,
            format!("{key}.scale"),
            format!("must be a factor from mesh units to metres in (0, 1000], got {f}"),
        ));
    }
    match (entry.size.as_deref(), entry.scale) {
        (None | Some("native"), Some(f)) => Ok(SizeRule::Given(f)),
        (Some("native"), None) => Ok(SizeRule::Native),
        (Some("category"), Some(_)) => Err(sidecar_err(
            sidecar,
            format!("{key}.scale"),
            "a given scale keeps the mesh's size; leave out size = \"category\" or the scale"
                .into(),
        )),
        (None | Some("category"), None) => {
            if category.is_builtin() {
                return Ok(SizeRule::CategoryRange(None));
            }
            match sizes.get(category.name) {
                Some(r) => Ok(SizeRule::CategoryRange(Some(*r))),
                None => Err(sidecar_err(
                    sidecar,
                    format!("{key}.size"),
                    format!(
                        "{c} is a declared category without a size range: add size_m = [min, max] to [categories.{c}], or keep the meshes' own size with size = \"native\"",
                        c = category.name
                    ),
                )),
            }
        }
        (Some(other), _) => Err(sidecar_err(
            sidecar,
            format!("{key}.size"),
            format!("`{other}` is not `category` or `native`"),
        )),
    }
}

/// Installs the side-car's `[categories]` for this process and returns their size ranges.
fn declare_categories(
    sidecar: &Path,
    categories: BTreeMap<String, CategoryFile>,
) -> Result<BTreeMap<String, [f64; 2]>, SourceError> {
    let mut decls = Vec::with_capacity(categories.len());
    let mut sizes = BTreeMap::new();
    for (name, c) in categories {
        let key = format!("categories.{name:?}");
        if let Some([lo, hi]) = c.size_m
            && !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi && hi <= 10.0)
        {
            return Err(sidecar_err(
                sidecar,
                format!("{key}.size_m"),
                format!("must be [min, max] metres with 0 < min <= max <= 10, got [{lo}, {hi}]"),
            ));
        }
        let decl = CategoryDecl {
            synset: c
                .synset
                .unwrap_or_else(|| user_categories::default_synset(&name)),
            parts: c.parts,
            name: name.clone(),
        };
        decl.check()
            .map_err(|e| sidecar_err(sidecar, key.clone(), e.to_string()))?;
        if let Some(r) = c.size_m {
            sizes.insert(name, r);
        }
        decls.push(decl);
    }
    user_categories::install(&decls)
        .map_err(|e| sidecar_err(sidecar, "categories".into(), e.to_string()))?;
    Ok(sizes)
}

fn resolve(
    sidecar: &Path,
    key: String,
    entry: EntryFile,
    require_listed_groups: bool,
    sizes: &BTreeMap<String, [f64; 2]>,
) -> Result<Entry, SourceError> {
    let category = category_by_name(&entry.category)
        .or_else(|| category_by_synset(&entry.category))
        .ok_or_else(|| {
            sidecar_err(
                sidecar,
                format!("{key}.category"),
                format!(
                    "`{c}` is neither a ShapeNet-part category (a name such as `mug` or a synset) nor declared here; declare it with [categories.{c}] parts = [...]",
                    c = entry.category
                ),
            )
        })?;
    let part = |k: String, name: &str| {
        part_label(category, name).ok_or_else(|| {
            let parts = category.parts.join(", ");
            let reason = if part_names().contains(&name) {
                format!(
                    "`{name}` is not a part of {} (its parts: {parts})",
                    category.name
                )
            } else {
                format!(
                    "`{name}` is not a part name ({}'s parts: {parts})",
                    category.name
                )
            };
            sidecar_err(sidecar, k, reason)
        })
    };
    let mut groups = BTreeMap::new();
    for (group, name) in &entry.groups {
        groups.insert(
            group.clone(),
            part(format!("{key}.groups.{group:?}"), name)?,
        );
    }
    let unlabelled = entry
        .unlabelled
        .as_deref()
        .map(|n| part(format!("{key}.unlabelled"), n))
        .transpose()?;
    if let Some(s) = &entry.split
        && !SPLITS.contains(&s.as_str())
    {
        return Err(sidecar_err(
            sidecar,
            format!("{key}.split"),
            format!("`{s}` is not one of train, val, test"),
        ));
    }
    let size = size_rule(sidecar, &key, category, &entry, sizes)?;
    Ok(Entry {
        category,
        size,
        map: PartMap {
            sidecar: sidecar.to_path_buf(),
            key,
            groups,
            unlabelled,
            require_listed_groups,
        },
        split: entry.split,
    })
}

/// Reads `ROOT/parts.toml` and installs its `[categories]` for this process (what a scan
/// does first), for readers of a build that do not scan its objects.
pub fn install_declared_categories(root: &Path) -> Result<(), SourceError> {
    let sidecar = root.join(SIDECAR_FILE);
    let file = read_sidecar(&sidecar)?;
    declare_categories(&sidecar, file.categories).map(|_| ())
}

fn read_sidecar(sidecar: &Path) -> Result<SidecarFile, SourceError> {
    let bytes = read_file(
        sidecar,
        "side-car",
        "a mesh folder needs parts.toml naming each OBJ's category and parts \
         (see the langshape_source::mesh_folder documentation)",
    )?;
    let text = String::from_utf8(bytes).map_err(|_| SourceError::BadSidecar {
        path: sidecar.to_path_buf(),
        key: None,
        reason: "not UTF-8 text".to_string(),
    })?;
    toml::from_str(&text).map_err(|e| SourceError::BadSidecar {
        path: sidecar.to_path_buf(),
        key: None,
        reason: e.to_string().trim_end().to_string(),
    })
}

/// Scans `ROOT/*.obj` with `ROOT/parts.toml` (format in the module doc). A missing root or
/// side-car, or a side-car error, is a hard error; a bad file is a scan issue.
pub fn scan_mesh_folder(root: &Path) -> Result<Scan, SourceError> {
    if !root.is_dir() {
        return Err(SourceError::RootMissing {
            path: root.to_path_buf(),
            key: "source.root",
        });
    }
    let sidecar = root.join(SIDECAR_FILE);
    let file = read_sidecar(&sidecar)?;
    let sizes = declare_categories(&sidecar, file.categories)?;
    let default = file
        .default
        .map(|e| resolve(&sidecar, "default".to_string(), e, false, &sizes))
        .transpose()?;
    let mut entries = BTreeMap::new();
    for (name, e) in file.objects {
        let entry = resolve(&sidecar, object_key(&name), e, true, &sizes)?;
        entries.insert(name, entry);
    }

    // Stem -> files giving it, in name order.
    let mut files: BTreeMap<String, Vec<PathBuf>> = BTreeMap::new();
    let mut out = Scan::default();
    for (name, path) in sorted_dir(root)? {
        let is_obj = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("obj"));
        if !is_obj || !path.is_file() {
            continue;
        }
        let Some(stem) = name
            .as_deref()
            .and_then(|n| n.len().checked_sub(4).and_then(|l| n.get(..l)))
        else {
            out.issues.push(ScanIssue::new(
                None,
                SourceError::BadModelId {
                    model_id: path.to_string_lossy().into_owned(),
                    path,
                    reason: "the file name is not UTF-8",
                },
            ));
            continue;
        };
        files.entry(stem.to_string()).or_default().push(path);
    }
    for name in entries.keys() {
        if !files.contains_key(name) {
            return Err(sidecar_err(
                &sidecar,
                object_key(name),
                format!("there is no file {name}.obj in {}", root.display()),
            ));
        }
    }

    for (stem, paths) in files {
        let entry = entries.get(&stem).or(default.as_ref());
        let id = |e: Option<&Entry>| e.map(|e| format!("{}/{stem}", e.category.synset));
        if paths.len() > 1 {
            for (i, path) in paths.iter().enumerate() {
                let other = paths[if i == 0 { 1 } else { 0 }].clone();
                out.issues.push(ScanIssue::new(
                    id(entry),
                    SourceError::DuplicateModelId {
                        path: path.clone(),
                        object_id: id(entry).unwrap_or_else(|| stem.clone()),
                        other,
                    },
                ));
            }
            continue;
        }
        let Some(mesh_path) = paths.into_iter().next() else {
            continue;
        };
        if let Err(reason) = check_model_id(&stem) {
            out.issues.push(ScanIssue::new(
                id(entry),
                SourceError::BadModelId {
                    path: mesh_path,
                    model_id: stem,
                    reason,
                },
            ));
            continue;
        }
        let Some(entry) = entry else {
            out.issues.push(ScanIssue::new(
                None,
                SourceError::BadSidecar {
                    path: sidecar.clone(),
                    key: Some(object_key(&stem)),
                    reason: format!(
                        "{} has no entry and there is no [default]: add [{}] with its category",
                        mesh_path.display(),
                        object_key(&stem)
                    ),
                },
            ));
            continue;
        };
        let synset = entry.category.synset;
        out.objects.push(ObjectSource {
            object_id: format!("{synset}/{stem}"),
            synset: synset.to_string(),
            model_id: stem,
            category: entry.category,
            mesh_path,
            points_path: sidecar.clone(),
            labels_path: None,
            split: entry.split.clone(),
            kind: SourceKind::MeshFolder,
            ground_truth_path: None,
            part_map: Some(entry.map.clone()),
            size: entry.size,
        });
    }
    Ok(out.finish())
}

/// GLOBAL label of every face of an OBJ (file order) from its groups and a part map.
pub fn face_labels(
    map: &PartMap,
    category: &Category,
    obj_path: &Path,
    groups: &[ObjGroup],
    faces: usize,
) -> Result<Vec<u8>, SourceError> {
    let mut labels = vec![0u8; faces];
    for g in groups {
        let label = map
            .groups
            .get(&g.name)
            .copied()
            .or_else(|| part_label(category, &g.name))
            .or(map.unlabelled)
            .ok_or_else(|| SourceError::UnmappedGroup {
                path: obj_path.to_path_buf(),
                sidecar: map.sidecar.clone(),
                key: map.key.clone(),
                group: g.name.clone(),
            })?;
        if let Some(slice) = labels.get_mut(g.faces.clone()) {
            slice.fill(label);
        }
    }
    if map.require_listed_groups {
        let present: BTreeSet<&str> = groups.iter().map(|g| g.name.as_str()).collect();
        if let Some(missing) = map.groups.keys().find(|k| !present.contains(k.as_str())) {
            let have: Vec<&str> = present.into_iter().collect();
            return Err(sidecar_err(
                &map.sidecar,
                format!("{}.groups.{missing:?}", map.key),
                format!(
                    "{} has no group `{missing}` (its groups: {})",
                    obj_path.display(),
                    have.join(", ")
                ),
            ));
        }
    }
    Ok(labels)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::obj::ReadOptions;
    use crate::shapenet::{Annotation, load};

    const MUG: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n\
        g Handle_geo\nf 1 2 3\nf 1 2 4\ng Cup\nf 1 3 4\ng body\nf 2 3 4\n";

    fn folder(sidecar: &str, files: &[(&str, &str)]) -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(SIDECAR_FILE), sidecar).unwrap();
        for (name, text) in files {
            std::fs::write(dir.path().join(name), text).unwrap();
        }
        dir
    }

    fn sidecar_error(sidecar: &str) -> SourceError {
        let dir = folder(sidecar, &[("m.obj", MUG)]);
        let e = scan_mesh_folder(dir.path()).unwrap_err();
        assert!(e.path().ends_with(SIDECAR_FILE), "{e}");
        assert!(e.to_string().contains("parts.toml"), "{e}");
        e
    }

    #[test]
    fn groups_become_face_labels() {
        let dir = folder(
            "[objects.m]\ncategory = \"mug\"\nsplit = \"val\"\n\
             [objects.m.groups]\nHandle_geo = \"handle\"\nCup = \"body\"\n\
             [default]\ncategory = \"03797390\"\nunlabelled = \"body\"\n",
            &[("m.obj", MUG), ("other.OBJ", MUG), ("notes.txt", "x")],
        );
        let s = scan_mesh_folder(dir.path()).unwrap();
        assert!(s.issues.is_empty(), "{:?}", s.issues);
        let ids: Vec<&str> = s.objects.iter().map(|o| o.object_id.as_str()).collect();
        assert_eq!(ids, ["03797390/m", "03797390/other"]);
        let m = &s.objects[0];
        assert_eq!(m.kind, SourceKind::MeshFolder);
        assert_eq!(m.split.as_deref(), Some("val"));
        assert_eq!(m.points_path, dir.path().join(SIDECAR_FILE));
        let got = load(m, &ReadOptions::default()).unwrap();
        // Handle_geo -> handle (36), Cup -> body (37), `body` maps to itself.
        assert_eq!(got.annotation, Annotation::FaceLabels(vec![36, 36, 37, 37]));
        // The default maps nothing but `body`; the rest is `unlabelled`.
        let got = load(&s.objects[1], &ReadOptions::default()).unwrap();
        assert_eq!(got.annotation, Annotation::FaceLabels(vec![37, 37, 37, 37]));
    }

    /// The one set of declared categories this test process installs (a process holds one).
    const DECLARED: &str = "[categories.hammer]\nparts = [\"head\", \"handle\"]\nsize_m = [0.25, 0.35]\n\
        [categories.spoon]\nparts = [\"bowl\", \"handle\"]\n";

    #[test]
    fn declared_categories_and_sizes_resolve() {
        let hammer = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\ng head\nf 1 2 3\ng grip\nf 1 2 4\n";
        let dir = folder(
            &format!(
                "{DECLARED}[objects.h]\ncategory = \"hammer\"\n[objects.h.groups]\ngrip = \"handle\"\n\
                 [objects.s]\ncategory = \"spoon\"\nsize = \"native\"\n\
                 [objects.m]\ncategory = \"mug\"\nscale = 0.001\n"
            ),
            &[("h.obj", hammer), ("s.obj", MUG), ("m.obj", MUG)],
        );
        let s = scan_mesh_folder(dir.path()).unwrap();
        let by: BTreeMap<&str, &ObjectSource> =
            s.objects.iter().map(|o| (o.model_id.as_str(), o)).collect();
        assert_eq!(by["h"].object_id, "hammer/h");
        assert_eq!(by["h"].size, SizeRule::CategoryRange(Some([0.25, 0.35])));
        assert_eq!(by["s"].size, SizeRule::Native);
        assert_eq!(by["m"].size, SizeRule::Given(0.001));
        let got = load(by["h"], &ReadOptions::default()).unwrap();
        assert_eq!(got.annotation, Annotation::FaceLabels(vec![50, 51]));
    }

    #[test]
    fn bad_declarations_and_sizes_are_named() {
        let cases = [
            (
                "[categories.mug]\nparts = [\"x\"]\n",
                "categories.\"mug\"",
                "built-in",
            ),
            (
                "[categories.hammer]\nparts = [\"head\"]\nsize_m = [0.3, 0.1]\n",
                "size_m",
                "0 < min <= max",
            ),
            (
                &format!("{DECLARED}[default]\ncategory = \"spoon\"\n"),
                "default.size",
                "size_m = [min, max]",
            ),
            (
                &format!("{DECLARED}[default]\ncategory = \"hammer\"\nsize = \"huge\"\n"),
                "default.size",
                "`huge`",
            ),
            (
                &format!(
                    "{DECLARED}[default]\ncategory = \"mug\"\nsize = \"category\"\nscale = 2.0\n"
                ),
                "default.scale",
                "keeps the mesh's size",
            ),
            (
                &format!("{DECLARED}[default]\ncategory = \"hammer\"\nscale = -1.0\n"),
                "default.scale",
                "(0, 1000]",
            ),
            (
                "[default]\ncategory = \"wrench\"\n",
                "default.category",
                "[categories.wrench]",
            ),
        ];
        for (text, key, want) in cases {
            let e = sidecar_error(text).to_string();
            assert!(e.contains(key) && e.contains(want), "{text}: {e}");
        }
    }

    #[test]
    fn labels_follow_cleaning() {
        let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n\
            g handle\nf 1 2 3\nf 1 1 2\ng body\nf 3 2 1\nf 2 3 4\n";
        let dir = folder("[default]\ncategory = \"mug\"\n", &[("m.obj", text)]);
        let s = scan_mesh_folder(dir.path()).unwrap();
        let got = load(&s.objects[0], &ReadOptions::default()).unwrap();
        assert_eq!(got.clean.degenerate_removed, 1);
        assert_eq!(got.clean.duplicates_removed, 1);
        assert_eq!(got.kept_faces, vec![0, 3]);
        assert_eq!(got.annotation, Annotation::FaceLabels(vec![36, 37]));
    }

    #[test]
    fn unmapped_and_missing_groups_fail_at_load() {
        let dir = folder("[default]\ncategory = \"mug\"\n", &[("m.obj", MUG)]);
        let s = scan_mesh_folder(dir.path()).unwrap();
        let e = load(&s.objects[0], &ReadOptions::default()).unwrap_err();
        assert!(
            matches!(&e, SourceError::UnmappedGroup { group, .. } if group == "Handle_geo"),
            "{e}"
        );
        assert!(e.path().ends_with("m.obj"));
        assert!(
            e.to_string().contains("parts.toml") && e.to_string().contains("default"),
            "{e}"
        );

        let dir = folder(
            "[objects.m]\ncategory = \"mug\"\nunlabelled = \"body\"\n[objects.m.groups]\nHandel = \"handle\"\n",
            &[("m.obj", MUG)],
        );
        let s = scan_mesh_folder(dir.path()).unwrap();
        let e = load(&s.objects[0], &ReadOptions::default()).unwrap_err();
        assert!(
            matches!(&e, SourceError::BadSidecar { key: Some(k), .. } if k == "objects.m.groups.\"Handel\""),
            "{e}"
        );
        assert!(e.to_string().contains("Handle_geo"), "{e}");
    }

    #[test]
    fn sidecar_is_strict() {
        let e = sidecar_error("[default]\ncategory = \"mug\"\ncolour = \"red\"\n");
        assert!(e.to_string().contains("colour"), "{e}");
        let e = sidecar_error("[defaults]\ncategory = \"mug\"\n");
        assert!(e.to_string().contains("defaults"), "{e}");
        let e = sidecar_error("[default]\ncategory = \"teapot\"\n");
        assert!(
            matches!(&e, SourceError::BadSidecar { key: Some(k), .. } if k == "default.category"),
            "{e}"
        );
        let e = sidecar_error("[default]\ncategory = \"mug\"\n[default.groups]\nCup = \"blade\"\n");
        assert!(
            matches!(&e, SourceError::BadSidecar { key: Some(k), .. } if k == "default.groups.\"Cup\""),
            "{e}"
        );
        assert!(e.to_string().contains("handle, body"), "{e}");
        let e = sidecar_error("[default]\ncategory = \"mug\"\nunlabelled = \"lid\"\n");
        assert!(e.to_string().contains("default.unlabelled"), "{e}");
        let e = sidecar_error("[default]\ncategory = \"mug\"\nsplit = \"holdout\"\n");
        assert!(e.to_string().contains("default.split"), "{e}");
        let e = sidecar_error("[objects.ghost]\ncategory = \"mug\"\n");
        assert!(e.to_string().contains("objects.ghost"), "{e}");
        let e = sidecar_error("[default\n");
        assert!(
            matches!(e, SourceError::BadSidecar { key: None, .. }),
            "{e}"
        );

        let dir = tempfile::tempdir().unwrap();
        let e = scan_mesh_folder(dir.path()).unwrap_err();
        assert!(matches!(e, SourceError::MissingFile { .. }), "{e}");
        let e = scan_mesh_folder(&dir.path().join("none")).unwrap_err();
        assert!(e.to_string().contains("source.root"), "{e}");
    }

    #[test]
    fn scan_issues_for_duplicates_bad_names_and_missing_entries() {
        let dir = folder(
            "[objects.a]\ncategory = \"mug\"\n[objects.b]\ncategory = \"mug\"\n",
            &[
                ("a.obj", MUG),
                ("a.OBJ", MUG),
                ("b.obj", MUG),
                ("c.obj", MUG),
                (".hidden.obj", MUG),
                ("x..y.obj", MUG),
            ],
        );
        let s = scan_mesh_folder(dir.path()).unwrap();
        let ids: Vec<&str> = s.objects.iter().map(|o| o.object_id.as_str()).collect();
        assert_eq!(ids, ["03797390/b"]);
        let dups: Vec<&ScanIssue> = s
            .issues
            .iter()
            .filter(|i| matches!(i.error, SourceError::DuplicateModelId { .. }))
            .collect();
        assert_eq!(dups.len(), 2, "{:#?}", s.issues);
        assert!(
            dups.iter()
                .all(|i| i.object_id.as_deref() == Some("03797390/a"))
        );
        assert!(
            dups[0].error.to_string().contains("a.obj"),
            "{}",
            dups[0].error
        );
        let bad_ids = s
            .issues
            .iter()
            .filter(|i| matches!(i.error, SourceError::BadModelId { .. }))
            .count();
        assert_eq!(bad_ids, 2, "{:#?}", s.issues);
        assert!(s.issues.iter().any(|i| {
            matches!(&i.error, SourceError::BadSidecar { key: Some(k), .. } if k == "objects.c")
        }));
        assert_eq!(s.issues.len(), 5, "{:#?}", s.issues);
    }
}
