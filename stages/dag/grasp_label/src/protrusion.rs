//! How far the convex pieces stand proud of the mesh, and the split that bounds it. A piece is
//! the hull of mesh triangles; where those triangles wrap a concavity (a handle's hole, the gap
//! between a chair's legs) the hull bridges it, and MuJoCo's pads meet that bridge, not the
//! surface the sampler checked: an open jaw that clears the mesh overlaps the hull ("initial
//! penetration"), or closes on air. Pieces whose hull surface lies further than the bound
//! outside the mesh are cut in two, recursively, until none does.

use parry3d::math::Vector;
use parry3d::query::PointQuery;
use parry3d::shape::{TriMesh, TriMeshFlags};

use crate::decompose::{ConvexPiece, MIN_PIECE_VOLUME_M3, hull_of, piece_aabb};

/// The mesh as a point-query target: distance to its surface and which side a point is on.
pub(crate) struct MeshProbe {
    trimesh: TriMesh,
    /// Each connected shell of the mesh on its own, with its box: a point inside any shell is
    /// inside the object. One oriented mesh of overlapping shells (a car's wheels through its
    /// body) calls a point in the overlap outside the shell nearest to it.
    shells: Vec<(parry3d::bounding_volume::Aabb, TriMesh)>,
    vertices: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
}

/// The mesh's triangles grouped by shared vertices (union-find), in first-triangle order.
fn shells_of(vertex_count: usize, triangles: &[[u32; 3]]) -> Vec<Vec<[u32; 3]>> {
    let mut parent: Vec<usize> = (0..vertex_count).collect();
    fn root(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    for t in triangles {
        let a = root(&mut parent, t[0] as usize);
        for &v in &t[1..] {
            let b = root(&mut parent, v as usize);
            parent[b] = a;
        }
    }
    let mut index_of_root = std::collections::HashMap::new();
    let mut shells: Vec<Vec<[u32; 3]>> = Vec::new();
    for t in triangles {
        let r = root(&mut parent, t[0] as usize);
        let k = *index_of_root.entry(r).or_insert_with(|| {
            shells.push(Vec::new());
            shells.len() - 1
        });
        shells[k].push(*t);
    }
    shells
}

/// Longest spacing of the points sampled on a hull triangle, metres.
const SAMPLE_SPACING_M: f32 = 0.003;
/// At most this many subdivisions of a hull triangle's edge.
const MAX_SUBDIVISIONS: usize = 12;
/// Points this close to a hull's face count as on it (f32 hulls of millimetre objects).
const HULL_EPS_M: f32 = 1e-5;

impl MeshProbe {
    /// `None` when parry cannot orient the mesh's shells (or an index is out of range): then
    /// no point can be called outside, and pieces are kept as VHACD made them.
    pub(crate) fn new(vertices: &[[f32; 3]], triangles: &[[u32; 3]]) -> Option<Self> {
        let v: Vec<Vector> = vertices
            .iter()
            .map(|p| Vector::new(p[0], p[1], p[2]))
            .collect();
        if triangles
            .iter()
            .flatten()
            .any(|&i| i as usize >= vertices.len())
        {
            return None;
        }
        let mut shells = Vec::new();
        // Each shell keeps only its own vertices: a scanned or ShapeNet mesh may have
        // thousands of loose pieces, and a full copy of the vertices for each would not fit.
        let mut local = vec![u32::MAX; vertices.len()];
        for tris in shells_of(vertices.len(), triangles) {
            let mut shell_vertices = Vec::new();
            let mut remap = |i: u32| {
                let slot = &mut local[i as usize];
                if *slot == u32::MAX {
                    *slot = shell_vertices.len() as u32;
                    shell_vertices.push(v[i as usize]);
                }
                *slot
            };
            let shell_tris: Vec<[u32; 3]> = tris.iter().map(|t| t.map(&mut remap)).collect();
            let shell =
                TriMesh::with_flags(shell_vertices, shell_tris, TriMeshFlags::ORIENTED).ok()?;
            shells.push((shell.local_aabb(), shell));
        }
        let trimesh = TriMesh::new(v, triangles.to_vec()).ok()?;
        Some(Self {
            trimesh,
            shells,
            vertices: vertices.to_vec(),
            triangles: triangles.to_vec(),
        })
    }

    /// Distance from `p` to the mesh when `p` is outside the solid, else 0.
    fn outside_distance_m(&self, p: [f32; 3]) -> f32 {
        let q = Vector::new(p[0], p[1], p[2]);
        let inside = self.shells.iter().any(|(aabb, shell)| {
            aabb.contains_local_point(q) && shell.project_local_point(q, true).is_inside
        });
        if inside {
            0.0
        } else {
            (self.trimesh.project_local_point(q, false).point - q).length()
        }
    }

    /// The largest outward distance of the piece's surface from the mesh, metres: the
    /// maximum over points on a barycentric grid of every hull triangle, at most
    /// [`SAMPLE_SPACING_M`] apart along its longest edge.
    pub(crate) fn protrusion_m(&self, piece: &ConvexPiece) -> f32 {
        let mut worst = 0.0f32;
        for t in &piece.triangles {
            let [a, b, c] = t.map(|i| piece.vertices_m[i as usize]);
            let edge = |u: [f32; 3], v: [f32; 3]| {
                ((u[0] - v[0]).powi(2) + (u[1] - v[1]).powi(2) + (u[2] - v[2]).powi(2)).sqrt()
            };
            let longest = edge(a, b).max(edge(b, c)).max(edge(c, a));
            let k = ((longest / SAMPLE_SPACING_M).ceil() as usize).clamp(1, MAX_SUBDIVISIONS);
            for i in 0..=k {
                for j in 0..=k - i {
                    let (u, v) = (i as f32 / k as f32, j as f32 / k as f32);
                    let w = 1.0 - u - v;
                    let p = [0, 1, 2].map(|d| u * a[d] + v * b[d] + w * c[d]);
                    worst = worst.max(self.outside_distance_m(p));
                }
            }
        }
        worst
    }

    /// Cuts `piece` through its centre, across its longest extent, into the hulls of the mesh
    /// triangles it holds on each side (triangles across the cut give both sides the points
    /// where their edges cross it, so no surface falls between the halves). `None` when a
    /// side has no solid hull.
    fn split(&self, piece: &ConvexPiece) -> Option<[ConvexPiece; 2]> {
        let planes = hull_planes(piece)?;
        let inside = |p: &[f32; 3]| {
            planes
                .iter()
                .all(|(n, d)| n[0] * p[0] + n[1] * p[1] + n[2] * p[2] - d <= HULL_EPS_M)
        };
        let (lo, hi) = piece_aabb(piece);
        let axis = (0..3)
            .max_by(|&x, &y| (hi[x] - lo[x]).total_cmp(&(hi[y] - lo[y])))
            .unwrap_or(0);
        let cut = 0.5 * (lo[axis] + hi[axis]);
        let mut sides: [Vec<Vector>; 2] = [Vec::new(), Vec::new()];
        for t in &self.triangles {
            let pts = t.map(|i| self.vertices[i as usize]);
            if !pts.iter().all(inside) {
                continue;
            }
            for (k, p) in pts.iter().enumerate() {
                let side = usize::from(p[axis] > cut);
                sides[side].push(Vector::new(p[0], p[1], p[2]));
                let q = pts[(k + 1) % 3];
                if (p[axis] > cut) != (q[axis] > cut) {
                    let s = (cut - p[axis]) / (q[axis] - p[axis]);
                    let x = [0, 1, 2].map(|d| p[d] + s * (q[d] - p[d]));
                    let x = Vector::new(x[0], x[1], x[2]);
                    sides[0].push(x);
                    sides[1].push(x);
                }
            }
        }
        let [a, b] = sides;
        Some([hull_piece(&a)?, hull_piece(&b)?])
    }
}

/// The outward planes (unit normal, offset) of a piece's hull faces.
fn hull_planes(piece: &ConvexPiece) -> Option<Vec<([f32; 3], f32)>> {
    let n = piece.vertices_m.len() as f32;
    let mut centre = [0.0f32; 3];
    for v in &piece.vertices_m {
        for d in 0..3 {
            centre[d] += v[d] / n;
        }
    }
    let mut planes = Vec::with_capacity(piece.triangles.len());
    for t in &piece.triangles {
        let [a, b, c] = t.map(|i| piece.vertices_m[i as usize]);
        let (u, v) = (
            [0, 1, 2].map(|d| b[d] - a[d]),
            [0, 1, 2].map(|d| c[d] - a[d]),
        );
        let mut nrm = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let len = (nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]).sqrt();
        if len < 1e-12 {
            continue;
        }
        nrm = nrm.map(|x| x / len);
        let mut d = nrm[0] * a[0] + nrm[1] * a[1] + nrm[2] * a[2];
        // The vertex centroid is inside: orient every normal away from it.
        if nrm[0] * centre[0] + nrm[1] * centre[1] + nrm[2] * centre[2] > d {
            nrm = nrm.map(|x| -x);
            d = -d;
        }
        planes.push((nrm, d));
    }
    (!planes.is_empty()).then_some(planes)
}

/// The convex hull of `points` as a piece, `None` when it is degenerate or flat.
fn hull_piece(points: &[Vector]) -> Option<ConvexPiece> {
    hull_of(points).filter(|p| p.volume_m3 >= MIN_PIECE_VOLUME_M3)
}

/// Cuts every piece that stands more than `bound_m` proud of the mesh, recursively (at most
/// `max_depth` cuts deep, and while the pieces number at most `max_pieces`), and returns the
/// pieces with the largest protrusion left, metres. A cut that leaves a side without a solid
/// hull keeps the piece whole.
pub(crate) fn bound_protrusion(
    probe: &MeshProbe,
    pieces: Vec<ConvexPiece>,
    bound_m: f32,
    max_depth: u32,
    max_pieces: usize,
) -> (Vec<ConvexPiece>, f32) {
    let mut work: Vec<(ConvexPiece, f32, u32)> = pieces
        .into_iter()
        .map(|p| {
            let proud = probe.protrusion_m(&p);
            (p, proud, 0)
        })
        .collect();
    // Worst first, ties to the lowest index: deterministic whatever the budget cuts off.
    loop {
        let candidate = work
            .iter()
            .enumerate()
            .filter(|(_, (_, proud, depth))| *proud > bound_m && *depth < max_depth)
            .max_by(|a, b| a.1.1.total_cmp(&b.1.1).then(b.0.cmp(&a.0)))
            .map(|(i, _)| i);
        let Some(i) = candidate else { break };
        if work.len() >= max_pieces {
            break;
        }
        let (piece, _, depth) = &work[i];
        match probe.split(piece) {
            Some([a, b]) => {
                let depth = depth + 1;
                let (pa, pb) = (probe.protrusion_m(&a), probe.protrusion_m(&b));
                work[i] = (a, pa, depth);
                work.insert(i + 1, (b, pb, depth));
            }
            // Uncuttable: never try it again.
            None => work[i].2 = max_depth,
        }
    }
    let worst = work.iter().map(|w| w.1).fold(0.0f32, f32::max);
    (work.into_iter().map(|w| w.0).collect(), worst)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed prism: the counter-clockwise polygon `xy_m` (star-shaped about its vertex
    /// mean) extruded from z = 0 to `height_m`, caps fanned from their centres.
    fn prism(xy_m: &[[f32; 2]], height_m: f32) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        let n = xy_m.len() as u32;
        let mut v: Vec<[f32; 3]> = Vec::new();
        for z in [0.0, height_m] {
            v.extend(xy_m.iter().map(|p| [p[0], p[1], z]));
        }
        let c = xy_m
            .iter()
            .fold([0.0f32; 2], |a, p| [a[0] + p[0], a[1] + p[1]]);
        let c = [c[0] / n as f32, c[1] / n as f32];
        v.push([c[0], c[1], 0.0]);
        v.push([c[0], c[1], height_m]);
        let (c0, c1) = (2 * n, 2 * n + 1);
        let mut t = Vec::new();
        for i in 0..n {
            let j = (i + 1) % n;
            t.push([c0, j, i]);
            t.push([c1, n + i, n + j]);
            t.push([i, j, n + j]);
            t.push([i, n + j, n + i]);
        }
        (v, t)
    }

    /// A 6 x 5 x 2 cm block with a V notch 1.5 cm deep and 2 cm wide in its top (y = 5 cm).
    fn notched_block() -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        let cm = |x: f32, y: f32| [x * 0.01, y * 0.01];
        prism(
            &[
                cm(0.0, 0.0),
                cm(6.0, 0.0),
                cm(6.0, 5.0),
                cm(4.0, 5.0),
                cm(3.0, 3.5),
                cm(2.0, 5.0),
                cm(0.0, 5.0),
            ],
            0.02,
        )
    }

    fn whole_hull(v: &[[f32; 3]]) -> ConvexPiece {
        let pts: Vec<Vector> = v.iter().map(|p| Vector::new(p[0], p[1], p[2])).collect();
        hull_piece(&pts).unwrap()
    }

    fn contains(piece: &ConvexPiece, p: [f32; 3]) -> bool {
        hull_planes(piece)
            .unwrap()
            .iter()
            .all(|(n, d)| n[0] * p[0] + n[1] * p[1] + n[2] * p[2] - d <= HULL_EPS_M)
    }

    #[test]
    fn a_convex_mesh_has_no_protrusion() {
        let (v, t) = prism(&[[0.0, 0.0], [0.05, 0.0], [0.05, 0.03], [0.0, 0.03]], 0.02);
        let probe = MeshProbe::new(&v, &t).unwrap();
        assert!(probe.protrusion_m(&whole_hull(&v)) < 1e-5);
    }

    /// Closed form: the hull's face across the notch's mouth is furthest from the mesh at the
    /// mouth's middle, 1.5 cm / sqrt(1 + 1.5^2) = 8.32 mm from the notch's walls.
    #[test]
    fn a_hull_across_a_notch_stands_out_by_the_notch_walls_distance() {
        let (v, t) = notched_block();
        let probe = MeshProbe::new(&v, &t).unwrap();
        let proud = probe.protrusion_m(&whole_hull(&v));
        let exact = 0.015 / (1.0f32 + 2.25).sqrt();
        assert!((proud - exact).abs() < 0.02 * exact, "{proud} vs {exact}");
    }

    #[test]
    fn cutting_bounds_the_protrusion_and_keeps_the_solid() {
        let (v, t) = notched_block();
        let probe = MeshProbe::new(&v, &t).unwrap();
        let (pieces, worst) = bound_protrusion(&probe, vec![whole_hull(&v)], 0.002, 6, 64);
        assert!(worst <= 0.002, "{worst}");
        assert!(pieces.len() > 1);
        for p in &pieces {
            assert!(probe.protrusion_m(p) <= 0.002);
        }
        // The notch's mouth, 8 mm outside the mesh, is in no piece; the solid still is.
        let mouth = [0.03, 0.0495, 0.01];
        assert!(!pieces.iter().any(|p| contains(p, mouth)));
        for inside in [
            [0.01, 0.01, 0.01],
            [0.05, 0.045, 0.005],
            [0.03, 0.03, 0.015],
        ] {
            assert!(pieces.iter().any(|p| contains(p, inside)), "{inside:?}");
        }
        // Without the bound the one hull keeps the mouth: the check can fail.
        let (kept, _) = bound_protrusion(&probe, vec![whole_hull(&v)], 0.002, 0, 64);
        assert!(kept.iter().any(|p| contains(p, mouth)));
    }
}
