//! Which part of the object a finger holds: each recorded contact point (object frame) takes
//! the label of the nearest mesh triangle. MuJoCo's contacts lie on the convex pieces, a
//! fraction of a millimetre from the mesh, and pieces can span parts, so the mesh (not the
//! piece) decides.

use langshape_geometry::Mesh;
use parry3d::math::Vector;
use parry3d::query::PointQueryWithLocation;
use parry3d::shape::TriMesh;

use crate::error::LabelError;
use crate::trial::FingerContacts;

/// The object's mesh with its per-triangle part labels, for contact-point look-ups.
pub struct PartLookup {
    trimesh: TriMesh,
    face_labels: Vec<u8>,
}

impl PartLookup {
    /// A look-up over `mesh` (object frame) with one part label per triangle.
    pub fn new(mesh: &Mesh, face_labels: &[u8]) -> Result<Self, LabelError> {
        if face_labels.len() != mesh.triangles.len() || mesh.triangles.is_empty() {
            return Err(LabelError::Param {
                field: "face_labels",
                problem: format!(
                    "{} labels for a mesh of {} faces; re-read mesh_labels of the same build",
                    face_labels.len(),
                    mesh.triangles.len()
                ),
            });
        }
        let vertices = mesh
            .vertices
            .iter()
            .map(|v| Vector::new(v[0], v[1], v[2]))
            .collect();
        // No flags: the triangles keep their order, so a hit's index is a face index.
        let trimesh = TriMesh::new(vertices, mesh.triangles.clone())
            .map_err(|e| LabelError::Decomposition(format!("part look-up mesh: {e}")))?;
        Ok(Self {
            trimesh,
            face_labels: face_labels.to_vec(),
        })
    }

    /// The part label of every mesh face, in face order.
    pub fn face_labels(&self) -> &[u8] {
        &self.face_labels
    }

    /// The part label of the triangle nearest to `p_m` (object frame).
    pub fn label_at(&self, p_m: [f64; 3]) -> u8 {
        let p = Vector::new(p_m[0] as f32, p_m[1] as f32, p_m[2] as f32);
        let (_, (face, _)) = self.trimesh.project_local_point_and_get_location(p, false);
        self.face_labels.get(face as usize).copied().unwrap_or(0)
    }

    /// The part labels of each finger's contact points (left, right), in recorded order.
    pub fn finger_labels(&self, contacts: &FingerContacts) -> [Vec<u8>; 2] {
        contacts
            .points_m
            .clone()
            .map(|pts| pts.iter().map(|p| self.label_at(*p)).collect())
    }
}
