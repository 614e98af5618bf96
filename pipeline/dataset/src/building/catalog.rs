//! The build's object catalog: prepares the source (writing the procedural tree when the
//! manifest asks for it), scans it through the real readers and loads objects on demand.

use std::path::{Path, PathBuf};

use langshape_source::shapenet::{self, ObjectSource, PartVariant, ShapeNetLayout};
use langshape_source::{LoadedObject, ReadOptions, SourceError};

use langshape_engine::{BuildDir, Quarantine};

use crate::DatasetError;
use crate::layout::DatasetPaths;
use crate::manifest::{Manifest, PartVariantName, SourceSection};

/// Version of the procedural tree writer; bump to regenerate every procedural source tree.
const PROCEDURAL_TREE_VERSION: u32 = 2;

/// Every object the build's source holds, as scanned from the manifest's source, with the options
/// objects are loaded with.
#[derive(Debug)]
pub struct Catalog {
    /// The roots object paths are recorded relative to (core, part) or (folder, folder).
    pub roots: (PathBuf, PathBuf),
    /// `shapenet`, `shapenet-normal` or `mesh-folder`.
    pub source_kind: &'static str,
    /// The objects the scan accepted, in scan order; a step's object index points into this list.
    pub objects: Vec<ObjectSource>,
    /// Objects the scan rejected (stage `source`).
    pub issues: Vec<Quarantine>,
    /// How objects are read: the manifest's triangle limit, other options at their defaults.
    pub read_options: ReadOptions,
}

impl Catalog {
    /// Prepares and scans the manifest's source.
    pub fn prepare(manifest: &Manifest, dir: &BuildDir) -> Result<Self, DatasetError> {
        let categories: Vec<&str> = manifest.categories().iter().map(|c| c.name).collect();
        let (scan, roots, kind) = match &manifest.source {
            SourceSection::Procedural {
                per_category, seed, ..
            } => {
                let seed = seed.unwrap_or(manifest.build.seed);
                let tree = dir.source_tree();
                ensure_procedural_tree(&tree, &categories, *per_category, seed)?;
                let layout = ShapeNetLayout {
                    core_root: tree.join("core"),
                    part_root: tree.join("part"),
                    variant: PartVariant::V0,
                };
                let scan = shapenet::scan(&layout, Some(&categories))?;
                (scan, (layout.core_root, layout.part_root), "shapenet")
            }
            SourceSection::Shapenet {
                core_root,
                part_root,
                variant,
                ..
            } => {
                let variant = match variant {
                    PartVariantName::V0 => PartVariant::V0,
                    PartVariantName::Normal => PartVariant::Normal,
                };
                let layout = ShapeNetLayout {
                    core_root: core_root.clone(),
                    part_root: part_root.clone(),
                    variant,
                };
                let scan = shapenet::scan(&layout, Some(&categories))?;
                let kind = match variant {
                    PartVariant::V0 => "shapenet",
                    PartVariant::Normal => "shapenet-normal",
                };
                (scan, (core_root.clone(), part_root.clone()), kind)
            }
            SourceSection::MeshFolder { root, .. } => {
                let scan = langshape_source::mesh_folder::scan_mesh_folder(root)?;
                (scan, (root.clone(), root.clone()), "mesh-folder")
            }
        };
        let mut issues: Vec<Quarantine> = scan
            .issues
            .iter()
            .map(|i| Quarantine {
                stage: "source".into(),
                object_id: i.object_id.clone().unwrap_or_default(),
                path: i.path.display().to_string(),
                reason: i.error.to_string(),
            })
            .collect();
        issues.sort();
        Ok(Self {
            roots,
            source_kind: kind,
            objects: scan.objects,
            issues,
            read_options: ReadOptions {
                max_triangles: manifest.max_triangles(),
                ..ReadOptions::default()
            },
        })
    }

    /// Loads (reads and parses) the object at `index` of [`Catalog::objects`].
    pub fn load(&self, index: usize) -> Result<LoadedObject, SourceError> {
        shapenet::load(&self.objects[index], &self.read_options)
    }

    /// A path relative to the source root it lives under, for the `objects` table.
    pub fn relative(&self, path: &Path) -> String {
        for root in [&self.roots.0, &self.roots.1] {
            if let Ok(rel) = path.strip_prefix(root) {
                return rel.display().to_string();
            }
        }
        path.display().to_string()
    }
}

/// Writes the procedural tree into `tree` unless it is there with the same parameters. The
/// tree is generated beside it and renamed into place, so N ranks may race harmlessly.
fn ensure_procedural_tree(
    tree: &Path,
    categories: &[&str],
    per_category: u32,
    seed: u64,
) -> Result<(), DatasetError> {
    let stamp = serde_json::json!({
        "generator_version": PROCEDURAL_TREE_VERSION,
        "categories": categories,
        "per_category": per_category,
        "seed": seed,
    })
    .to_string();
    let stamp_path = tree.join("langshape-source.json");
    if std::fs::read_to_string(&stamp_path).ok().as_deref() == Some(stamp.as_str()) {
        return Ok(());
    }
    let parent = tree.parent().unwrap_or(Path::new("."));
    let tmp = parent.join(format!(
        ".source.tmp-{}",
        langshape_engine::writer::temp_tag()
    ));
    let _ = std::fs::remove_dir_all(&tmp);
    tracing::info!(path = %tree.display(), "writing the procedural source tree");
    langshape_source::generate::generate_procedural_tree(&tmp, categories, per_category, seed)?;
    langshape_engine::writer::commit_bytes(&tmp.join("langshape-source.json"), stamp.as_bytes())?;
    // Another rank may have committed the same tree meanwhile: use it rather than moving it
    // away under that rank's readers.
    if std::fs::read_to_string(&stamp_path).ok().as_deref() == Some(stamp.as_str()) {
        let _ = std::fs::remove_dir_all(&tmp);
        return Ok(());
    }
    if tree.exists() {
        let old = parent.join(format!(
            ".source.old-{}",
            langshape_engine::writer::temp_tag()
        ));
        std::fs::rename(tree, &old).map_err(|e| DatasetError::io(tree, e))?;
        let _ = std::fs::remove_dir_all(&old);
    }
    match std::fs::rename(&tmp, tree) {
        Ok(()) => Ok(()),
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            // Another rank won the race with the same parameters: use its tree.
            if std::fs::read_to_string(&stamp_path).ok().as_deref() == Some(stamp.as_str()) {
                Ok(())
            } else {
                Err(DatasetError::io(tree, e))
            }
        }
    }
}
