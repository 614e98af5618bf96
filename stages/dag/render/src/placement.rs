//! Stable table placements: the convex hull's facets on which the object can rest, with
//! quasi-static drop probabilities, and random placements drawn from them.
//!
//! An object dropped onto a table comes to rest on a facet of its convex hull whose plane
//! has the centre of mass projecting inside it. Dropped from a random orientation, it lands
//! on a facet with a probability about proportional to the solid angle the facet subtends from
//! the centre of mass (the quasi-static model of Goldberg et al., also used by trimesh's
//! `compute_stable_poses`); facets that are not stable are dropped and the rest renormalised.

use std::collections::{HashMap, HashSet};
use std::f64::consts::{PI, TAU};

use langshape_geometry::{Aabb3, Mesh, Pose, Rng};
use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};
use parry3d::math::Vector;
use parry3d::transformation::try_convex_hull;

use crate::error::RenderError;
use crate::params::RenderParams;

/// One hull facet the object can rest on, in the object frame.
#[derive(Debug, Clone, PartialEq)]
pub struct StableFacet {
    /// Outward unit normal of the facet; placing the object turns it to world -z.
    pub normal_object: Vector3<f64>,
    /// Distance from the centre of mass to the facet plane, m.
    pub com_height_m: f64,
    /// The hull triangles merged into this facet (their union is the support polygon).
    pub triangles_object: Vec<[Point3<f64>; 3]>,
    /// Solid angle the facet subtends from the centre of mass, sr.
    pub solid_angle_sr: f64,
    /// Probability of resting on this facet; the probabilities of all facets sum to 1.
    pub probability: f64,
}

/// The centre of mass and the stable facets of one object.
#[derive(Debug, Clone, PartialEq)]
pub struct StablePlacements {
    /// The centre of mass, object frame, m.
    pub com_object: Point3<f64>,
    /// Whether `com_object` is the volume centroid (closed mesh) or the area-weighted surface
    /// centroid (open or inconsistently wound meshes, which have no well-defined volume).
    pub com_from_volume: bool,
    /// Stable facets, most probable first.
    pub facets: Vec<StableFacet>,
}

/// One drawn table placement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Index into [`StablePlacements::facets`].
    pub facet: usize,
    /// Random rotation about world z after the facet was turned down, radians.
    pub yaw_rad: f64,
    /// The object on the table: lowest vertex at z = 0, xy centre in the table range.
    pub world_from_object: Pose,
    /// Bounding box of the placed mesh's vertices in the world frame, m.
    pub world_aabb: Aabb3,
}

fn p64(v: &[f32; 3]) -> Point3<f64> {
    Point3::new(v[0] as f64, v[1] as f64, v[2] as f64)
}

/// Whether the mesh is closed and consistently wound once vertices at identical positions
/// are welded (many generators duplicate vertices along seams for UVs or normals).
pub fn is_closed(mesh: &Mesh) -> bool {
    let mut weld: HashMap<[u32; 3], u32> = HashMap::with_capacity(mesh.vertices.len());
    let ids: Vec<u32> = mesh
        .vertices
        .iter()
        .map(|v| {
            let key = [v[0].to_bits(), v[1].to_bits(), v[2].to_bits()];
            let next = weld.len() as u32;
            *weld.entry(key).or_insert(next)
        })
        .collect();
    let mut edges: HashSet<(u32, u32)> = HashSet::with_capacity(mesh.triangles.len() * 3);
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| ids[i as usize]);
        if a == b || b == c || a == c {
            return false;
        }
        for e in [(a, b), (b, c), (c, a)] {
            // A directed edge used twice means two faces disagree on orientation or the
            // surface is non-manifold there.
            if !edges.insert(e) {
                return false;
            }
        }
    }
    edges.iter().all(|&(a, b)| edges.contains(&(b, a)))
}

/// Centre of mass of the object, object frame: the volume centroid of a closed mesh (uniform
/// density solid), else the area-weighted surface centroid. Returns `(com, from_volume)`.
pub fn center_of_mass(mesh: &Mesh) -> (Point3<f64>, bool) {
    let bbox = mesh.aabb();
    // Shift to the bbox centre so the tetrahedra are small and the sums do not cancel.
    let o = Point3::from(bbox.center());
    let diag = bbox.diagonal().max(f64::MIN_POSITIVE);
    let mut area = 0.0;
    let mut area_sum = Vector3::zeros();
    let mut vol = 0.0;
    let mut vol_sum = Vector3::zeros();
    for t in &mesh.triangles {
        let [a, b, c] = mesh.triangle_points(*t).map(|p| p - o);
        let cr = (b - a).cross(&(c - a));
        let ar = 0.5 * cr.norm();
        area += ar;
        area_sum += (a + b + c) * (ar / 3.0);
        let v6 = a.dot(&b.cross(&c)) / 6.0;
        vol += v6;
        vol_sum += (a + b + c) * (v6 / 4.0);
    }
    if vol.abs() > 1e-9 * diag * diag * diag && is_closed(mesh) {
        return (o + vol_sum / vol, true);
    }
    if area > 0.0 {
        (o + area_sum / area, false)
    } else {
        (o, false)
    }
}

/// Solid angle of a triangle seen from the origin (Van Oosterom & Strackee), sr.
fn solid_angle(a: Vector3<f64>, b: Vector3<f64>, c: Vector3<f64>) -> f64 {
    let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
    let num = a.dot(&b.cross(&c));
    let den = la * lb * lc + a.dot(&b) * lc + a.dot(&c) * lb + b.dot(&c) * la;
    2.0 * num.abs().atan2(den)
}

/// Whether `p` (on the triangle's plane) lies inside the triangle, up to `tol` m.
fn in_triangle(p: &Point3<f64>, tri: &[Point3<f64>; 3], n: &Vector3<f64>, tol: f64) -> bool {
    (0..3).all(|i| {
        let a = tri[i];
        let b = tri[(i + 1) % 3];
        let e = b - a;
        let l = e.norm();
        // Signed distance of p from the edge line, positive inside for a CCW-about-n triangle.
        l <= 0.0 || n.cross(&e).dot(&(p - a)) / l >= -tol
    })
}

/// A convex hull: f64 vertices and triangles indexing them.
type Hull = (Vec<Point3<f64>>, Vec<[u32; 3]>);

/// The hull of the mesh's vertices, or an error for a point or a segment.
fn hull(mesh: &Mesh) -> Result<Hull, RenderError> {
    let pts: Vec<Vector> = mesh
        .vertices
        .iter()
        .map(|v| Vector::new(v[0], v[1], v[2]))
        .collect();
    let (v, t) = match try_convex_hull(&pts) {
        Ok(h) => h,
        // The hull can fail on numerically awkward inputs; the bounding box's hull is a
        // conservative stand-in (the box's faces are always stable for an interior COM).
        Err(_) => {
            let corners: Vec<Vector> = mesh
                .aabb()
                .corners()
                .iter()
                .map(|c| Vector::new(c[0] as f32, c[1] as f32, c[2] as f32))
                .collect();
            try_convex_hull(&corners).map_err(|_| RenderError::DegenerateHull)?
        }
    };
    let v: Vec<Point3<f64>> = v
        .iter()
        .map(|p| Point3::new(p.x as f64, p.y as f64, p.z as f64))
        .collect();
    if v.len() < 3 || t.is_empty() {
        return Err(RenderError::DegenerateHull);
    }
    Ok((v, t))
}

/// Finds the stable resting facets of the object's convex hull.
pub fn stable_placements(mesh: &Mesh) -> Result<StablePlacements, RenderError> {
    mesh.validate()?;
    let (com, from_volume) = center_of_mass(mesh);
    let (hv, ht) = hull(mesh)?;
    let interior =
        Point3::from(hv.iter().map(|p| p.coords).sum::<Vector3<f64>>() / hv.len() as f64);
    let diag = Aabb3::from_points(hv.iter().map(|p| [p.x, p.y, p.z])).diagonal();
    // Coplanarity tolerance: f32 vertices carry ~1e-7 relative rounding; 1e-5 of the size
    // merges what is flat by construction without merging genuinely distinct planes.
    let dist_tol = 1e-5 * diag;

    // Outward unit normals; the hull interior point fixes the orientation whatever winding
    // the hull routine used.
    let mut tris: Vec<[Point3<f64>; 3]> = Vec::with_capacity(ht.len());
    let mut normals: Vec<Vector3<f64>> = Vec::with_capacity(ht.len());
    let mut volume6 = 0.0;
    for t in &ht {
        let mut tri = t.map(|i| hv[i as usize]);
        let mut n = (tri[1] - tri[0]).cross(&(tri[2] - tri[0]));
        let out = n.dot(&(tri[0] - interior));
        if out < 0.0 {
            tri.swap(1, 2);
            n = -n;
        }
        volume6 += out.abs();
        normals.push(n.try_normalize(0.0).unwrap_or_else(Vector3::z));
        tris.push(tri);
    }

    let mut facets = if volume6 <= 1e-9 * diag * diag * diag {
        flat_facets(&tris, &normals)
    } else {
        merge_facets(&ht, &tris, &normals, dist_tol)
    };

    for f in &mut facets {
        f.com_height_m = f.normal_object.dot(&(f.triangles_object[0][0] - com));
        f.solid_angle_sr = f
            .triangles_object
            .iter()
            .map(|t| solid_angle(t[0] - com, t[1] - com, t[2] - com))
            .sum();
    }
    let nearest = facets
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.com_height_m.total_cmp(&b.1.com_height_m))
        .map(|(i, _)| i);
    let in_tol = 1e-9 * diag;
    let mut stable: Vec<StableFacet> = facets
        .iter()
        .filter(|f| {
            let foot = com + f.normal_object * f.com_height_m;
            f.triangles_object
                .iter()
                .any(|t| in_triangle(&foot, t, &f.normal_object, in_tol))
        })
        .cloned()
        .collect();
    if stable.is_empty() {
        // Physically the facet nearest the COM is always stable; only rounding can get here.
        if let Some(i) = nearest {
            stable.push(facets[i].clone());
        }
    }
    let total: f64 = stable.iter().map(|f| f.solid_angle_sr).sum();
    let count = stable.len() as f64;
    for f in &mut stable {
        // A flat object seen from its own plane subtends no solid angle: split evenly.
        f.probability = if total > 0.0 {
            f.solid_angle_sr / total
        } else {
            1.0 / count
        };
    }
    stable.sort_by(|a, b| b.probability.total_cmp(&a.probability));
    if stable.is_empty() {
        return Err(RenderError::NoSurface);
    }
    Ok(StablePlacements {
        com_object: com,
        com_from_volume: from_volume,
        facets: stable,
    })
}

/// A planar object (a sheet) rests on either side of its plane.
fn flat_facets(tris: &[[Point3<f64>; 3]], normals: &[Vector3<f64>]) -> Vec<StableFacet> {
    let mut best = 0;
    let mut best_area = -1.0;
    for (i, t) in tris.iter().enumerate() {
        let a = (t[1] - t[0]).cross(&(t[2] - t[0])).norm();
        if a > best_area {
            best_area = a;
            best = i;
        }
    }
    let n = normals.get(best).copied().unwrap_or_else(Vector3::z);
    [n, -n]
        .into_iter()
        .map(|normal| StableFacet {
            normal_object: normal,
            com_height_m: 0.0,
            triangles_object: tris
                .iter()
                .map(|t| {
                    if ((t[1] - t[0]).cross(&(t[2] - t[0]))).dot(&normal) >= 0.0 {
                        *t
                    } else {
                        [t[0], t[2], t[1]]
                    }
                })
                .collect(),
            solid_angle_sr: 0.0,
            probability: 0.0,
        })
        .collect()
}

/// Merges coplanar hull triangles into facets by flood fill over shared edges, always
/// comparing against the seed triangle's plane so that gently curved regions do not chain.
fn merge_facets(
    ht: &[[u32; 3]],
    tris: &[[Point3<f64>; 3]],
    normals: &[Vector3<f64>],
    dist_tol: f64,
) -> Vec<StableFacet> {
    let mut by_edge: HashMap<(u32, u32), Vec<usize>> = HashMap::with_capacity(ht.len() * 2);
    for (i, t) in ht.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            by_edge.entry((a.min(b), a.max(b))).or_default().push(i);
        }
    }
    let mut facet_of = vec![usize::MAX; ht.len()];
    let mut out = Vec::new();
    let mut stack = Vec::new();
    for seed in 0..ht.len() {
        if facet_of[seed] != usize::MAX {
            continue;
        }
        let id = out.len();
        let n = normals[seed];
        let p0 = tris[seed][0];
        let mut members = vec![seed];
        facet_of[seed] = id;
        stack.push(seed);
        while let Some(i) = stack.pop() {
            let t = ht[i];
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let Some(nb) = by_edge.get(&(a.min(b), a.max(b))) else {
                    continue;
                };
                for &j in nb {
                    if facet_of[j] != usize::MAX {
                        continue;
                    }
                    let coplanar = normals[j].dot(&n) > 0.99
                        && tris[j].iter().all(|p| n.dot(&(p - p0)).abs() <= dist_tol);
                    if coplanar {
                        facet_of[j] = id;
                        members.push(j);
                        stack.push(j);
                    }
                }
            }
        }
        // The area-weighted mean normal is the best estimate of the merged plane.
        let mut nsum = Vector3::zeros();
        for &m in &members {
            let t = &tris[m];
            nsum += (t[1] - t[0]).cross(&(t[2] - t[0]));
        }
        out.push(StableFacet {
            normal_object: nsum.try_normalize(0.0).unwrap_or(n),
            com_height_m: 0.0,
            triangles_object: members.iter().map(|&m| tris[m]).collect(),
            solid_angle_sr: 0.0,
            probability: 0.0,
        });
    }
    out
}

/// Draws one placement: a stable facet by probability, turned to face the table, a random
/// yaw, the lowest vertex on z = 0 and the xy centre uniform in the table range.
pub fn sample_placement(
    mesh: &Mesh,
    stable: &StablePlacements,
    params: &RenderParams,
    rng: &mut Rng,
) -> Placement {
    let total: f64 = stable.facets.iter().map(|f| f.probability).sum();
    let u = rng.f64() * total;
    let mut acc = 0.0;
    let mut facet = stable.facets.len().saturating_sub(1);
    for (i, f) in stable.facets.iter().enumerate() {
        acc += f.probability;
        if u < acc {
            facet = i;
            break;
        }
    }
    let normal = stable
        .facets
        .get(facet)
        .map(|f| f.normal_object)
        .unwrap_or_else(|| -Vector3::z());
    let down = -Vector3::z();
    // rotation_between has no answer for opposite vectors; any half turn about a horizontal
    // axis then does it.
    let tilt = UnitQuaternion::rotation_between(&normal, &down)
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI));
    let yaw_rad = rng.range(0.0, TAU);
    let rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_rad) * tilt;
    let rotated = Aabb3::from_points(mesh.vertices.iter().map(|v| {
        let p = rotation * p64(v);
        [p.x, p.y, p.z]
    }));
    let h = params.table_xy_half_extent_m;
    let (x, y) = (rng.range(-h, h), rng.range(-h, h));
    let c = rotated.center();
    let shift = [x - c[0], y - c[1], -rotated.min[2]];
    let world_aabb = Aabb3 {
        min: [0, 1, 2].map(|k| rotated.min[k] + shift[k]),
        max: [0, 1, 2].map(|k| rotated.max[k] + shift[k]),
    };
    Placement {
        facet,
        yaw_rad,
        world_from_object: Pose::from_parts(
            Translation3::new(shift[0], shift[1], shift[2]),
            rotation,
        ),
        world_aabb,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_meshes::{box_mesh, tetra_leaning, torus, uv_sphere};

    fn check_placements(mesh: &Mesh, seed: u64) {
        let st = stable_placements(mesh).unwrap();
        let psum: f64 = st.facets.iter().map(|f| f.probability).sum();
        assert!((psum - 1.0).abs() < 1e-9);
        let params = RenderParams::default();
        let mut rng = Rng::from_u64(seed);
        for _ in 0..20 {
            let pl = sample_placement(mesh, &st, &params, &mut rng);
            let w: Vec<Point3<f64>> = mesh
                .vertices
                .iter()
                .map(|v| pl.world_from_object * p64(v))
                .collect();
            let minz = w.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
            assert!(minz.abs() < 1e-9, "lowest vertex at {minz}");
            let f = &st.facets[pl.facet];
            let tol = 1e-5 * mesh.aabb().diagonal() + 1e-9;
            let mut support = Vec::new();
            for t in &f.triangles_object {
                let tw = t.map(|p| pl.world_from_object * p);
                for p in &tw {
                    assert!(p.z.abs() < tol, "facet vertex at z = {}", p.z);
                }
                support.push(tw);
            }
            let com = pl.world_from_object * st.com_object;
            let foot = Point3::new(com.x, com.y, 0.0);
            let inside = support.iter().any(|t| {
                let t0 = t.map(|p| Point3::new(p.x, p.y, 0.0));
                // Sign-agnostic 2D point-in-triangle (support triangles may wind either way
                // once seen from above).
                let s = |a: Point3<f64>, b: Point3<f64>| {
                    (b.x - a.x) * (foot.y - a.y) - (b.y - a.y) * (foot.x - a.x)
                };
                let d = [s(t0[0], t0[1]), s(t0[1], t0[2]), s(t0[2], t0[0])];
                d.iter().all(|&x| x >= -1e-12) || d.iter().all(|&x| x <= 1e-12)
            });
            assert!(inside, "COM projects outside the support polygon");
            let c = pl.world_aabb.center();
            let h = params.table_xy_half_extent_m + 1e-9;
            assert!(c[0].abs() <= h && c[1].abs() <= h);
            assert!((pl.world_aabb.min[2]).abs() < 1e-9);
        }
    }

    #[test]
    fn cube_has_six_equal_facets() {
        let m = box_mesh([0.05, 0.05, 0.05]);
        let st = stable_placements(&m).unwrap();
        assert!(st.com_from_volume);
        assert!(st.com_object.coords.norm() < 1e-9);
        assert_eq!(st.facets.len(), 6);
        for f in &st.facets {
            assert!(
                (f.probability - 1.0 / 6.0).abs() < 1e-9,
                "{}",
                f.probability
            );
            assert!((f.solid_angle_sr - 4.0 * PI / 6.0).abs() < 1e-9);
            assert_eq!(f.triangles_object.len(), 2);
            assert!((f.com_height_m - 0.05).abs() < 1e-7);
        }
        check_placements(&m, 1);
    }

    #[test]
    fn flat_box_prefers_its_large_faces() {
        let m = box_mesh([0.1, 0.06, 0.01]);
        let st = stable_placements(&m).unwrap();
        assert_eq!(st.facets.len(), 6);
        assert!(st.facets[0].normal_object.z.abs() > 0.999);
        assert!(st.facets[0].probability > 0.3);
        check_placements(&m, 2);
    }

    #[test]
    fn leaning_tetrahedron_drops_its_unstable_face() {
        let m = tetra_leaning();
        let st = stable_placements(&m).unwrap();
        assert!(st.com_from_volume);
        // The base z = 0 triangle has its COM projection outside (checked by hand: the COM
        // is the vertex mean (1, 0.075, 0.075), outside the base (0,0)-(1,0)-(0,0.2)).
        assert!(
            st.facets.iter().all(|f| f.normal_object.z > -0.999),
            "{:?}",
            st.facets
        );
        assert!(!st.facets.is_empty() && st.facets.len() < 4);
        check_placements(&m, 3);
    }

    #[test]
    fn curved_and_open_shapes() {
        check_placements(&uv_sphere(0.04, 24, 12), 4);
        check_placements(&torus(0.05, 0.015, 48, 16), 5);
        // An open mesh (one face removed) uses the surface centroid.
        let mut open = box_mesh([0.05, 0.03, 0.02]);
        open.triangles.pop();
        let (_, from_volume) = center_of_mass(&open);
        assert!(!from_volume);
        check_placements(&open, 6);
    }

    #[test]
    fn closedness_welds_seams() {
        let mut m = box_mesh([0.05, 0.03, 0.02]);
        assert!(is_closed(&m));
        // Duplicate vertex 0 and make one triangle use the copy: still closed once welded.
        m.vertices.push(m.vertices[0]);
        let dup = (m.vertices.len() - 1) as u32;
        let t = m.triangles.iter().position(|t| t.contains(&0)).unwrap();
        for i in m.triangles[t].iter_mut() {
            if *i == 0 {
                *i = dup;
            }
        }
        assert!(is_closed(&m));
        m.triangles[0].swap(1, 2);
        assert!(!is_closed(&m));
    }

    #[test]
    fn flat_sheet_rests_on_either_side() {
        let m = Mesh::new(
            vec![
                [0.0, 0.0, 0.0],
                [0.1, 0.0, 0.0],
                [0.1, 0.1, 0.0],
                [0.0, 0.1, 0.0],
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        );
        let st = stable_placements(&m).unwrap();
        assert_eq!(st.facets.len(), 2);
        assert!((st.facets[0].probability - 0.5).abs() < 1e-12);
        let pl = sample_placement(&m, &st, &RenderParams::default(), &mut Rng::from_u64(1));
        assert!(pl.world_aabb.extents()[2].abs() < 1e-9);
    }
}
