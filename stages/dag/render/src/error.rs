//! Why an object could not be rendered; the pipeline quarantines the object with this reason.

use langshape_geometry::MeshError;

/// Errors of the render stage.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RenderError {
    /// A `[render]` parameter is out of range.
    #[error("invalid render parameter `{field}`: {reason}")]
    InvalidParam {
        /// The parameter's name.
        field: &'static str,
        /// What is wrong with its value.
        reason: String,
    },
    /// The mesh breaks a mesh invariant.
    #[error("bad mesh: {0}")]
    Mesh(#[from] MeshError),
    /// Not one face label per triangle.
    #[error("{labels} face labels given for a mesh of {faces} triangles")]
    LabelCount {
        /// Labels given.
        labels: usize,
        /// Triangles of the mesh.
        faces: usize,
    },
    /// The mesh has zero area, so no point can be sampled on it.
    #[error("the mesh has no surface area to sample")]
    NoSurface,
    /// The mesh's convex hull is flat, so the object has no stable resting facet.
    #[error("the convex hull of the mesh is degenerate (a point or a segment)")]
    DegenerateHull,
    /// A partial view in which no ray hit the object, even after the retries.
    #[error("placement {placement}, viewpoint {viewpoint}: no camera ray hit the object")]
    EmptyView {
        /// Index of the table placement.
        placement: u16,
        /// Index of the viewpoint within the placement.
        viewpoint: u16,
    },
}
