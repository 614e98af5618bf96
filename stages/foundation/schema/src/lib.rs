//! The data contract shared by every stage and by consumers: the 16 ShapeNet-part categories
//! and their 50 global part labels (plus the categories a source declares), the record types of each table, and their Arrow schemas.

#![warn(missing_docs)]

mod arrow_util;
pub mod categories;
pub mod grasp_labels;
pub mod grasps;
pub mod language;
pub mod records;
pub mod splits;
pub mod tables;
pub mod user_categories;

pub use categories::{
    CATEGORIES, Category, PART_LABELS_BUILTIN, PART_NAMES, categories, category_by_name,
    category_by_synset, category_of_label, num_labels, part_names,
};
pub use records::{CloudKind, CloudRecord, Intrinsics, ObjectRecord, PartStats};
pub use tables::MeshLabelsRecord;
pub use user_categories::{CategoryDecl, CategoryError, CategoryLabels, PartLabel};

/// Version of the on-disk schema, written into Parquet metadata and `dataset.json`.
pub const SCHEMA_VERSION: &str = "1.1.0";
