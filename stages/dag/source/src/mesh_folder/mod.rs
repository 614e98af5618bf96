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
//! mass_kg = [0.4, 0.7]    # needed unless every entry gives its own mass_kg
//!
//! # A metric scan keeps its own size (`native`: OBJ units are metres), or a given scale
//! # (`scale = 0.001` for millimetres); by default the size is drawn from the category range.
//! [objects.ycb_hammer]
//! category = "hammer"
//! size = "native"
//! mass_kg = 0.665         # optional: this object's mass (kg)
//! up = "+z"               # optional: the file's up axis (default +y, ShapeNet's)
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

mod rules;

pub use rules::{MassRule, SizeRule, UpAxis};
use rules::{check_range, mass_rule, size_rule};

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
    mass_kg: Option<[f64; 2]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct EntryFile {
    category: String,
    #[serde(default)]
    groups: BTreeMap<String, String>,
    unlabelled: Option<String>,
    split: Option<String>,
    size: Option<String>,
    scale: Option<f64>,
    mass_kg: Option<f64>,
    up: Option<String>,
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
    mass: MassRule,
    up: UpAxis,
}

/// The side-car's ranges of its declared categories, by name.
#[derive(Default)]
struct Ranges {
    size_m: BTreeMap<String, [f64; 2]>,
    mass_kg: BTreeMap<String, [f64; 2]>,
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

/// Installs the side-car's `[categories]` for this process and returns their ranges.
fn declare_categories(
    sidecar: &Path,
    categories: BTreeMap<String, CategoryFile>,
) -> Result<Ranges, SourceError> {
    let mut decls = Vec::with_capacity(categories.len());
    let mut ranges = Ranges::default();
    for (name, c) in categories {
        let key = format!("categories.{name:?}");
        check_range(sidecar, format!("{key}.size_m"), c.size_m, 10.0, "metres")?;
        check_range(sidecar, format!("{key}.mass_kg"), c.mass_kg, 100.0, "kg")?;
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
            ranges.size_m.insert(name.clone(), r);
        }
        if let Some(r) = c.mass_kg {
            ranges.mass_kg.insert(name, r);
        }
        decls.push(decl);
    }
    user_categories::install(&decls)
        .map_err(|e| sidecar_err(sidecar, "categories".into(), e.to_string()))?;
    Ok(ranges)
}

fn resolve(
    sidecar: &Path,
    key: String,
    entry: EntryFile,
    require_listed_groups: bool,
    ranges: &Ranges,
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
    let size = size_rule(sidecar, &key, category, &entry, &ranges.size_m)?;
    let mass = mass_rule(sidecar, &key, category, &entry, &ranges.mass_kg)?;
    let up = match entry.up.as_deref() {
        None => UpAxis::PlusY,
        Some(u) => UpAxis::parse(u).ok_or_else(|| {
            sidecar_err(
                sidecar,
                format!("{key}.up"),
                format!("`{u}` is not one of +x, -x, +y, -y, +z, -z (the file's up axis)"),
            )
        })?,
    };
    Ok(Entry {
        category,
        size,
        mass,
        up,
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
    let ranges = declare_categories(&sidecar, file.categories)?;
    let default = file
        .default
        .map(|e| resolve(&sidecar, "default".to_string(), e, false, &ranges))
        .transpose()?;
    let mut entries = BTreeMap::new();
    for (name, e) in file.objects {
        let entry = resolve(&sidecar, object_key(&name), e, true, &ranges)?;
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
            mass: entry.mass,
            up: entry.up,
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
mod tests;
