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

    /// Cuts `piece` through its centre, across its longest extent, into the hulls of the part
    /// of the mesh surface inside it on each side: every mesh triangle clipped to the piece,
    /// its polygon then cut by the plane, both sides getting the points where its edges cross
    /// it, so no surface falls between the halves. Clipping, not keeping only the triangles
    /// wholly inside, matters for a piece that an earlier cut made: the triangles across that
    /// cut belong to both halves, and without them the next cut's halves lose the surface
    /// along it (a side left flat or empty, the piece uncuttable). `None` when a side has no
    /// solid hull.
    pub(crate) fn split(&self, piece: &ConvexPiece) -> Option<[ConvexPiece; 2]> {
        let planes = hull_planes(piece)?;
        let (lo, hi) = piece_aabb(piece);
        let axis = (0..3)
            .max_by(|&x, &y| (hi[x] - lo[x]).total_cmp(&(hi[y] - lo[y])))
            .unwrap_or(0);
        let cut = 0.5 * (lo[axis] + hi[axis]);
        let mut sides: [Vec<Vector>; 2] = [Vec::new(), Vec::new()];
        let (mut polygon, mut scratch) = (Vec::with_capacity(12), Vec::with_capacity(12));
        for t in &self.triangles {
            let pts = t.map(|i| self.vertices[i as usize]);
            let outside_box = (0..3).any(|d| {
                pts.iter().all(|p| p[d] < lo[d] - HULL_EPS_M)
                    || pts.iter().all(|p| p[d] > hi[d] + HULL_EPS_M)
            });
            if outside_box {
                continue;
            }
            polygon.clear();
            polygon.extend_from_slice(&pts);
            clip_to_planes(&mut polygon, &mut scratch, &planes);
            let n = polygon.len();
            for (k, p) in polygon.iter().enumerate() {
                let side = usize::from(p[axis] > cut);
                sides[side].push(Vector::new(p[0], p[1], p[2]));
                if n < 2 {
                    continue;
                }
                let q = polygon[(k + 1) % n];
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

/// Clips the convex polygon `polygon` (in order) to the half-spaces n . p <= d + eps of
/// `planes` (Sutherland-Hodgman), in place; `scratch` is reused storage. Empty when the
/// polygon lies outside.
fn clip_to_planes(
    polygon: &mut Vec<[f32; 3]>,
    scratch: &mut Vec<[f32; 3]>,
    planes: &[([f32; 3], f32)],
) {
    let dist = |n: &[f32; 3], d: f32, p: &[f32; 3]| n[0] * p[0] + n[1] * p[1] + n[2] * p[2] - d;
    for (n, d) in planes {
        if polygon.iter().all(|p| dist(n, *d, p) <= HULL_EPS_M) {
            continue;
        }
        scratch.clear();
        let len = polygon.len();
        for k in 0..len {
            let (p, q) = (polygon[k], polygon[(k + 1) % len]);
            let (dp, dq) = (dist(n, *d, &p), dist(n, *d, &q));
            if dp <= HULL_EPS_M {
                scratch.push(p);
            }
            if (dp <= HULL_EPS_M) != (dq <= HULL_EPS_M) {
                // On the plane itself (eps only classifies), within the edge.
                let s = (dp / (dp - dq)).clamp(0.0, 1.0);
                scratch.push([0, 1, 2].map(|c| p[c] + s * (q[c] - p[c])));
            }
        }
        std::mem::swap(polygon, scratch);
        if polygon.is_empty() {
            return;
        }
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
    use crate::test_meshes::{notched_block, prism};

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

    /// Regression (split keeping only the triangles wholly inside a piece): a 12 cm bar of 12
    /// triangles, cut once, could not be cut again, because every side triangle crosses the
    /// first cut and the half held only its end cap's (flat) triangles.
    #[test]
    fn a_second_cut_keeps_the_surface_along_the_first() {
        let bar = langshape_geometry::shapes::box_mesh([0.06, 0.01, 0.01]);
        let probe = MeshProbe::new(&bar.vertices, &bar.triangles).unwrap();
        let [left, right] = probe.split(&whole_hull(&bar.vertices)).unwrap();
        let mut quarters = Vec::new();
        for half in [left, right] {
            quarters.extend(probe.split(&half).unwrap());
        }
        let volume = 0.12 * 0.02 * 0.02;
        for q in &quarters {
            assert!(
                (q.volume_m3 - volume / 4.0).abs() < 1e-3 * volume,
                "{}",
                q.volume_m3
            );
            let (lo, hi) = piece_aabb(q);
            assert!((hi[0] - lo[0] - 0.03).abs() < 1e-5, "{lo:?} {hi:?}");
        }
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
