//! Writes the procedural source tree: generated objects in the real ShapeNet layouts, so a
//! build reads them back through the same readers as real ShapeNet.

use std::path::Path;

use langshape_geometry::SeedKey;
use langshape_schema::{Category, category_by_name};

use crate::error::SourceError;
use crate::procedural::{self, DEFAULT_ANNOTATION_POINTS};
use crate::tree::{TreeObject, TreeWriter};

/// A 32-hex-digit model id, like ShapeNet's, derived from the seed, category and index.
pub fn procedural_model_id(seed: u64, category: &Category, index: u32) -> String {
    let mut rng = SeedKey {
        build_seed: seed,
        stage: "procedural-id",
        object_id: category.synset,
        part: -1,
        index: index as u64,
    }
    .rng();
    format!("{:016x}{:016x}", rng.next_u64(), rng.next_u64())
}

/// One generated object ready for the tree writer.
pub fn procedural_tree_object(seed: u64, category: &'static Category, index: u32) -> TreeObject {
    let model_id = procedural_model_id(seed, category, index);
    let key = |stage| SeedKey {
        build_seed: seed,
        stage,
        object_id: &model_id,
        part: -1,
        index: 0,
    };
    // Every second object of a category with a fused variant is one surface (see
    // `procedural::generate_fused`), so each build of two or more objects has one.
    let shape = || key("procedural-shape").rng();
    let obj = (index % 2 == 1)
        .then(|| procedural::generate_fused(category, &mut shape()))
        .flatten()
        .unwrap_or_else(|| procedural::generate(category, &mut shape()));
    let ann = procedural::annotate(
        &obj,
        &mut key("procedural-annotation").rng(),
        DEFAULT_ANNOTATION_POINTS,
    );
    // 8:1:1, like ShapeNet-part's own split files.
    let split = match key("procedural-split").rng().below(10) {
        0 => "val",
        1 => "test",
        _ => "train",
    };
    TreeObject {
        category,
        model_id,
        mesh: obj.mesh,
        face_labels_local: obj.face_labels,
        points_v0: ann.points,
        normals_v0: ann.normals,
        point_labels_local: ann.labels,
        split: split.to_string(),
    }
}

/// Generates `per_category` objects of each named category into `root` (the tree layout of
/// [`crate::tree::write_shapenet_tree`]).
pub fn generate_procedural_tree(
    root: &Path,
    categories: &[&str],
    per_category: u32,
    seed: u64,
) -> Result<(), SourceError> {
    // Streamed: each object is written and dropped before the next is generated, so memory
    // does not grow with `per_category`.
    // Every name is checked before the first file is written.
    let mut resolved = Vec::with_capacity(categories.len());
    for name in categories {
        match category_by_name(name) {
            Some(c) => resolved.push(c),
            None => {
                return Err(SourceError::UnknownCategory {
                    path: root.to_path_buf(),
                    name: name.to_string(),
                });
            }
        }
    }
    let mut writer = TreeWriter::new(root);
    for category in resolved {
        for i in 0..per_category {
            writer.add(&procedural_tree_object(seed, category, i))?;
        }
    }
    writer.finish()
}
