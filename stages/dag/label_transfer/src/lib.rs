//! Label transfer from ShapeNet-part annotation points to mesh faces.
//!
//! ShapeNet-part points are not in the mesh's frame (axes permuted, unit-sphere normalisation,
//! noise), so [`align`] first finds `object_from_annotation` (a similarity) by trying the 24
//! axis permutations and running a trimmed similarity ICP (symmetric while searching);
//! [`transfer_face_labels`] then labels every face by nearest-neighbour voting with a
//! connected-component cleanup, and [`align_and_transfer`] does both with the quality gate in
//! between. Everything is single-threaded (the pipeline parallelises across
//! objects) and seeded from `SeedKey` streams of stage `"label_transfer"`.

#![warn(missing_docs)]

mod align;
mod error;
mod geom;
mod labels;
mod params;
mod support;

#[cfg(test)]
mod testkit;
#[cfg(test)]
mod tests;

pub use align::{Alignment, STAGE, align, candidate_rotations};
pub use error::TransferError;
pub use geom::{bbox_diagonal_m, referenced_bbox};
pub use labels::{FaceLabels, area_agreement, transfer_face_labels};
pub use params::TransferParams;
pub use support::{AnnotationAgreement, PartAgreement};

/// The result of [`align_and_transfer`].
#[derive(Debug, Clone, PartialEq)]
pub struct Transfer {
    /// The pose that maps the annotation onto the mesh, and its quality.
    pub alignment: Alignment,
    /// The annotation points mapped into the object frame, metres.
    pub aligned_points_in_object: Vec<[f64; 3]>,
    /// The label of every mesh face, with the per-label areas and what the cleanup changed.
    pub face_labels: FaceLabels,
}

/// Aligns, checks the alignment against the quarantine thresholds (failing with
/// [`TransferError::PoorAlignment`], whose labels would be meaningless), then labels the faces.
pub fn align_and_transfer(
    mesh_in_object: &langshape_geometry::Mesh,
    points_in_annotation: &[[f64; 3]],
    point_labels: &[u8],
    params: &TransferParams,
    build_seed: u64,
    object_id: &str,
) -> Result<Transfer, TransferError> {
    // Cheap input check first, so a label mismatch does not cost an ICP.
    if point_labels.len() != points_in_annotation.len() {
        return Err(TransferError::LabelCountMismatch {
            points: points_in_annotation.len(),
            labels: point_labels.len(),
        });
    }
    let alignment = align(
        mesh_in_object,
        points_in_annotation,
        params,
        build_seed,
        object_id,
    )?;
    alignment.check(params, bbox_diagonal_m(mesh_in_object))?;
    let aligned_points_in_object = alignment.transform_points(points_in_annotation);
    let face_labels = transfer_face_labels(
        mesh_in_object,
        &aligned_points_in_object,
        point_labels,
        params,
        build_seed,
        object_id,
    )?;
    Ok(Transfer {
        alignment,
        aligned_points_in_object,
        face_labels,
    })
}
