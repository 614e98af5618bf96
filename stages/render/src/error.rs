//! Why an object could not be rendered; the pipeline quarantines the object with this reason.

use langshape_geometry::MeshError;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RenderError {
    #[error("invalid render parameter `{field}`: {reason}")]
    InvalidParam { field: &'static str, reason: String },
    #[error("bad mesh: {0}")]
    Mesh(#[from] MeshError),
    #[error("{labels} face labels given for a mesh of {faces} triangles")]
    LabelCount { labels: usize, faces: usize },
    #[error("the mesh has no surface area to sample")]
    NoSurface,
    #[error("the convex hull of the mesh is degenerate (a point or a segment)")]
    DegenerateHull,
    #[error("placement {placement}, viewpoint {viewpoint}: no camera ray hit the object")]
    EmptyView { placement: u16, viewpoint: u16 },
}
