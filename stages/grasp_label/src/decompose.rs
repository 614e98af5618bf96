//! Convex decomposition of an object mesh with parry3d's VHACD. MuJoCo collides every mesh geom
//! as its convex hull, so one geom per convex piece is what keeps a mug's handle hole and its
//! open inside. The result is plain data (serde) so the pipeline can cache it per object.

use langshape_geometry::Mesh;
use parry3d::math::Vector;
use parry3d::transformation::vhacd::{VHACD, VHACDParameters};
use parry3d::transformation::voxelization::FillMode;
use serde::{Deserialize, Serialize};

use crate::error::LabelError;
use crate::params::VhacdParams;

/// One convex piece: hull vertices and triangles in the object frame, metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConvexPiece {
    pub vertices_m: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
    pub volume_m3: f64,
}

/// An object's decomposition and the mesh volume its mass comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Decomposition {
    pub pieces: Vec<ConvexPiece>,
    /// |signed volume| of the mesh itself (a thin-walled mug weighs its walls, not its hull).
    pub mesh_volume_m3: f64,
}

/// Pieces thinner than this (in volume) are dropped: MuJoCo refuses near-flat meshes and they
/// carry no collision that a neighbour does not.
const MIN_PIECE_VOLUME_M3: f64 = 1e-10;

/// Signed volume of a triangle mesh (divergence theorem), m^3.
pub fn mesh_signed_volume_m3(mesh: &Mesh) -> f64 {
    let mut v6 = 0.0;
    for t in &mesh.triangles {
        let p = |i: u32| {
            let q = mesh.vertices[i as usize];
            nalgebra::Vector3::new(q[0] as f64, q[1] as f64, q[2] as f64)
        };
        let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
        v6 += a.dot(&b.cross(&c));
    }
    v6 / 6.0
}

fn hull_volume_m3(vertices: &[[f32; 3]], triangles: &[[u32; 3]]) -> f64 {
    let mesh = Mesh::new(vertices.to_vec(), triangles.to_vec());
    mesh_signed_volume_m3(&mesh).abs()
}

/// Decomposes `mesh` (object frame, metres) into convex pieces.
pub fn decompose(mesh: &Mesh, p: &VhacdParams) -> Result<Decomposition, LabelError> {
    if mesh.triangles.is_empty() {
        return Err(LabelError::Decomposition(
            "the mesh has no triangles".into(),
        ));
    }
    let points: Vec<Vector> = mesh
        .vertices
        .iter()
        .map(|v| Vector::new(v[0], v[1], v[2]))
        .collect();
    let params = VHACDParameters {
        resolution: p.resolution,
        concavity: p.concavity,
        plane_downsampling: p.plane_downsampling,
        convex_hull_downsampling: p.convex_hull_downsampling,
        max_convex_hulls: p.max_convex_hulls,
        convex_hull_approximation: true,
        // Flood fill from outside: a cup's inside and a handle's hole are outside the solid,
        // so they stay empty.
        fill_mode: FillMode::FloodFill {
            detect_cavities: false,
        },
        ..VHACDParameters::default()
    };
    let vhacd = VHACD::decompose(&params, &points, &mesh.triangles, true);
    // Hulls of the mesh's own primitives in each part: exact surface, no half-voxel inflation
    // (the sampler's contacts and its collision checks were made on the mesh itself).
    let hulls = vhacd.compute_exact_convex_hulls(&points, &mesh.triangles);
    let mut pieces = Vec::with_capacity(hulls.len());
    for (verts, tris) in hulls {
        let vertices_m: Vec<[f32; 3]> = verts.iter().map(|v| [v.x, v.y, v.z]).collect();
        if vertices_m.len() < 4 || tris.is_empty() {
            continue;
        }
        let volume_m3 = hull_volume_m3(&vertices_m, &tris);
        if volume_m3 < MIN_PIECE_VOLUME_M3 {
            continue;
        }
        pieces.push(ConvexPiece {
            vertices_m,
            triangles: tris,
            volume_m3,
        });
    }
    if pieces.is_empty() {
        return Err(LabelError::Decomposition(
            "VHACD produced no solid convex piece".into(),
        ));
    }
    Ok(Decomposition {
        pieces,
        mesh_volume_m3: mesh_signed_volume_m3(mesh).abs(),
    })
}
