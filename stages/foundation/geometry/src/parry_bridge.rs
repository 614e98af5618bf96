//! The one place where nalgebra (our poses, ICP) meets parry3d's glam math.

use nalgebra::{Point3, Vector3};
use parry3d::math::Vector;
use parry3d::shape::{TriMesh, TriMeshFlags};

use crate::mesh::{Mesh, MeshError};

/// A point as parry's f32 vector.
pub fn to_vector(p: &Point3<f64>) -> Vector {
    Vector::new(p.x as f32, p.y as f32, p.z as f32)
}

/// A direction as parry's f32 vector.
pub fn dir_to_vector(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// A parry f32 vector as an f64 point.
pub fn from_vector(v: Vector) -> Point3<f64> {
    Point3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// Builds parry's BVH-backed triangle mesh. Topology flags are not requested: ShapeNet meshes
/// are rarely manifold, and ray casting and sampling do not need them.
pub fn to_trimesh(mesh: &Mesh) -> Result<TriMesh, MeshError> {
    let vertices = mesh
        .vertices
        .iter()
        .map(|v| Vector::new(v[0], v[1], v[2]))
        .collect();
    TriMesh::with_flags(vertices, mesh.triangles.clone(), TriMeshFlags::empty())
        .map_err(|_| MeshError::NoTriangles)
}
