//! Source readers of langshape: ShapeNetCore v2 meshes with ShapeNet-part v0 (or `_normal`)
//! annotations, a user's own folder of grouped OBJ files, and the writer of ShapeNet-layout
//! trees (which the procedural source uses so that the real readers run in every build).
//!
//! - [`obj`] reads OBJ files (tobj, with a strict pre-scan) and writes them deterministically;
//! - [`shapenet`] scans the real layouts ([`shapenet::scan`]) and loads one object of any kind,
//!   mesh folders included ([`shapenet::load`]);
//! - [`mesh_folder`] scans `ROOT/*.obj` + `ROOT/parts.toml` (format in its module doc);
//! - [`tree`] writes ShapeNet trees ([`tree::write_shapenet_tree`]);
//! - [`generate`] writes the procedural source tree ([`generate::generate_procedural_tree`]);
//! - [`text`] reads `.pts`, `.seg` and `_normal` files;
//! - [`error`] holds [`SourceError`], which always names the file at fault.

#![warn(missing_docs)]

pub mod error;
pub mod generate;
pub mod mesh_folder;
pub mod obj;
pub mod procedural;
pub mod shapenet;
pub mod text;
pub mod tree;

pub use error::{SourceError, check_model_id};
pub use mesh_folder::{MassRule, PartMap, SIDECAR_FILE, SizeRule, UpAxis, scan_mesh_folder};
pub use obj::{DEFAULT_MAX_TRIANGLES, ObjGroup, ObjMesh, ReadOptions, read_obj, write_obj};
pub use shapenet::{
    Annotation, LoadedObject, ObjectSource, PartVariant, Scan, ScanIssue, ShapeNetLayout,
    SourceKind, load, scan,
};
pub use tree::{TreeObject, TreeWriter, write_shapenet_tree};

#[cfg(test)]
mod test_fixtures;
