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
use crate::protrusion::{MeshProbe, bound_protrusion};

/// A piece is cut in two at most this many times over (16 pieces from one).
const MAX_PROTRUSION_CUTS: u32 = 3;

/// One convex piece: hull vertices and triangles in the object frame, metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConvexPiece {
    /// Hull vertices, metres.
    pub vertices_m: Vec<[f32; 3]>,
    /// Hull triangles, indexing `vertices_m`.
    pub triangles: Vec<[u32; 3]>,
    /// Volume of the hull, cubic metres.
    pub volume_m3: f64,
}

/// An object's decomposition and the mesh volume its mass comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Decomposition {
    /// The convex pieces, one MuJoCo mesh geom each.
    pub pieces: Vec<ConvexPiece>,
    /// |signed volume| of the mesh itself (a thin-walled mug weighs its walls, not its hull).
    pub mesh_volume_m3: f64,
    /// How far the pieces' surfaces stand outside the mesh at most, metres, after the cuts of
    /// `vhacd.max_protrusion_m` (the later cuts for the sampled grasps,
    /// [`crate::clear_sampled_grasps`], only lower it); `None` when parry cannot orient the
    /// mesh (no point can be called outside it).
    #[serde(default)]
    pub max_protrusion_m: Option<f32>,
}

/// Pieces thinner than this (in volume) are dropped: MuJoCo refuses near-flat meshes and they
/// carry no collision that a neighbour does not.
pub(crate) const MIN_PIECE_VOLUME_M3: f64 = 1e-10;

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

/// The convex hull of `points` as a piece; `None` when degenerate.
pub(crate) fn hull_of(points: &[Vector]) -> Option<ConvexPiece> {
    let (verts, triangles) = parry3d::transformation::try_convex_hull(points).ok()?;
    let vertices_m: Vec<[f32; 3]> = verts.iter().map(|v| [v.x, v.y, v.z]).collect();
    if vertices_m.len() < 4 || triangles.is_empty() {
        return None;
    }
    let volume_m3 = hull_volume_m3(&vertices_m, &triangles);
    Some(ConvexPiece {
        vertices_m,
        triangles,
        volume_m3,
    })
}

/// Convex hull of two pieces' vertices, as a piece; `None` when degenerate.
fn joint_hull(a: &ConvexPiece, b: &ConvexPiece) -> Option<ConvexPiece> {
    let points: Vec<Vector> = a
        .vertices_m
        .iter()
        .chain(&b.vertices_m)
        .map(|v| Vector::new(v[0], v[1], v[2]))
        .collect();
    hull_of(&points)
}

/// The axis-aligned box of a piece's vertices: (min, max), metres.
pub(crate) fn piece_aabb(p: &ConvexPiece) -> ([f32; 3], [f32; 3]) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for v in &p.vertices_m {
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    (lo, hi)
}

/// Greedily merges touching pieces whose joint convex hull adds at most `tolerance` of its
/// own volume beyond the two pieces' volumes (VHACD's own merge criterion, re-applied to the
/// exact hulls). VHACD cuts even a convex box into voxel slabs; the slabs' internal faces give
/// a finger pressing into the object contacts whose normals point along the slab instead of
/// the surface, which squirts the object out of the grip. A handle's hole or a mug's inside
/// adds far more than the tolerance to a joint hull, so those stay separate. Deterministic:
/// always the cheapest pair, ties to the lowest indices.
fn merge_pieces(mut pieces: Vec<ConvexPiece>, tolerance: f64) -> Vec<ConvexPiece> {
    if tolerance <= 0.0 {
        return pieces;
    }
    loop {
        let boxes: Vec<_> = pieces.iter().map(piece_aabb).collect();
        let mut best: Option<(f64, usize, usize, ConvexPiece)> = None;
        for i in 0..pieces.len() {
            for j in i + 1..pieces.len() {
                let ((alo, ahi), (blo, bhi)) = (boxes[i], boxes[j]);
                // Only pieces whose boxes touch (1 mm slack) can merge cheaply.
                if (0..3).any(|k| alo[k] > bhi[k] + 1e-3 || blo[k] > ahi[k] + 1e-3) {
                    continue;
                }
                let Some(h) = joint_hull(&pieces[i], &pieces[j]) else {
                    continue;
                };
                if h.volume_m3.is_nan() || h.volume_m3 <= 0.0 {
                    continue;
                }
                let cost = (h.volume_m3 - pieces[i].volume_m3 - pieces[j].volume_m3) / h.volume_m3;
                if cost <= tolerance && best.as_ref().is_none_or(|b| cost < b.0) {
                    best = Some((cost, i, j, h));
                }
            }
        }
        let Some((_, i, j, h)) = best else {
            return pieces;
        };
        pieces.remove(j);
        pieces[i] = h;
    }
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
    let pieces = merge_pieces(pieces, f64::from(p.merge_tolerance));
    let (pieces, max_protrusion_m) = match MeshProbe::new(&mesh.vertices, &mesh.triangles) {
        Some(probe) => {
            // A bound of 0 measures the pieces and cuts none.
            let cuts = if p.max_protrusion_m > 0.0 {
                MAX_PROTRUSION_CUTS
            } else {
                0
            };
            let budget = p.max_convex_hulls as usize;
            let (pieces, worst) =
                bound_protrusion(&probe, pieces, p.max_protrusion_m, cuts, budget);
            (pieces, Some(worst))
        }
        None => (pieces, None),
    };
    Ok(Decomposition {
        pieces,
        mesh_volume_m3: mesh_signed_volume_m3(mesh).abs(),
        max_protrusion_m,
    })
}
