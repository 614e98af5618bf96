//! Depth rendering by ray casting the object's BVH in its own frame, with the table as the
//! opaque plane z = 0.
//!
//! The BVH is built once per object in the object frame; each view transforms its rays into
//! that frame instead of rebuilding the BVH per placement. Only pixels inside the projection
//! of the object's bounding box are considered, and of those only rays that pass a slab test
//! against the box reach the BVH. Hits are refined in f64 against the exact plane of the hit
//! triangle, so depths and points are exact to f64 rounding rather than to parry's f32.

use langshape_geometry::parry_bridge::to_trimesh;
use langshape_geometry::{Aabb3, Mesh, Pose};
use langshape_schema::Intrinsics;
use nalgebra::{Matrix3, Point3, Vector3};
use parry3d::math::Vector;
use parry3d::query::Ray;
use parry3d::shape::{CompositeShapeRef, TriMesh};

use crate::error::RenderError;

/// One camera ray that hit the object before the table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceHit {
    /// Pixel column and row (pixel centres at integer coordinates, OpenCV).
    pub pixel: [u32; 2],
    /// Mesh triangle hit.
    pub face: u32,
    /// Camera-frame z of the hit (what a depth sensor reports), m.
    pub depth_m: f32,
    /// Hit point, object frame, m.
    pub point_object: [f32; 3],
    /// Unit normal of the hit face, object frame, turned towards the camera.
    pub normal_object: [f32; 3],
}

/// Inclusive pixel rectangle a view considered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelRect {
    /// First column.
    pub u_min: u32,
    /// Last column.
    pub u_max: u32,
    /// First row.
    pub v_min: u32,
    /// Last row.
    pub v_max: u32,
}

impl PixelRect {
    /// Number of pixels in the rectangle.
    pub fn area(&self) -> usize {
        (self.u_max - self.u_min + 1) as usize * (self.v_max - self.v_min + 1) as usize
    }
}

/// What one view cost and produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ViewStats {
    /// Pixels inside the projected bounding box (none when the box is out of view).
    pub pixel_rect: Option<PixelRect>,
    /// Rays that passed the slab test and were cast against the BVH.
    pub rays_cast: usize,
    /// Rays that hit the object before the table.
    pub hits: usize,
}

/// A rendered depth image: row-major, `depth_m[v * width + u]`, camera-frame z in metres,
/// NaN where the pixel does not see the object (background, beyond range, or the table).
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Depth per pixel, m (NaN where the object is not seen).
    pub depth_m: Vec<f32>,
}

impl DepthImage {
    /// Depth at column `u`, row `v`, m; NaN for no hit or a pixel outside the image.
    pub fn at(&self, u: u32, v: u32) -> f32 {
        self.depth_m
            .get(v as usize * self.width as usize + u as usize)
            .copied()
            .unwrap_or(f32::NAN)
    }
}

/// The per-object ray caster: the BVH, the object-frame bounds and the reusable hit buffer.
pub struct ObjectRenderer<'m> {
    mesh: &'m Mesh,
    trimesh: TriMesh,
    /// Object-frame bounding box, inflated a hair so faces lying on it pass the slab test.
    bounds_object: Aabb3,
    hits: Vec<SurfaceHit>,
}

/// Slab test of a ray against a box; the entry and exit parameters clipped to `[0, t_max]`.
#[inline]
fn slab(o: &Vector3<f64>, d: &Vector3<f64>, b: &Aabb3, t_max: f64) -> Option<(f64, f64)> {
    let mut t0 = 0.0f64;
    let mut t1 = t_max;
    for k in 0..3 {
        let inv = 1.0 / d[k];
        let mut ta = (b.min[k] - o[k]) * inv;
        let mut tb = (b.max[k] - o[k]) * inv;
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
        }
        // f64::max/min ignore the NaN of 0 * inf (a ray along a face plane): keep going.
        t0 = t0.max(ta);
        t1 = t1.min(tb);
        if t0 > t1 {
            return None;
        }
    }
    Some((t0, t1))
}

impl<'m> ObjectRenderer<'m> {
    /// Builds the BVH of `mesh` (object frame).
    pub fn new(mesh: &'m Mesh) -> Result<Self, RenderError> {
        mesh.validate()?;
        let trimesh = to_trimesh(mesh)?;
        let b = mesh.aabb();
        let pad = 1e-6 * b.diagonal() + 1e-9;
        let bounds_object = Aabb3 {
            min: b.min.map(|x| x - pad),
            max: b.max.map(|x| x + pad),
        };
        Ok(Self {
            mesh,
            trimesh,
            bounds_object,
            hits: Vec::new(),
        })
    }

    /// The mesh the renderer casts against (object frame).
    pub fn mesh(&self) -> &'m Mesh {
        self.mesh
    }

    /// The hits of the last view cast, in raster order.
    pub fn hits(&self) -> &[SurfaceHit] {
        &self.hits
    }

    /// Casts one view into the internal hit buffer (see [`Self::hits`]); the buffer keeps its
    /// capacity across views, so a steady-state view allocates nothing.
    pub fn cast_view(
        &mut self,
        world_from_object: &Pose,
        world_from_camera: &Pose,
        intrinsics: &Intrinsics,
        max_depth_m: f64,
    ) -> ViewStats {
        self.cast_impl(
            world_from_object,
            world_from_camera,
            intrinsics,
            max_depth_m,
            None,
        )
    }

    /// Casts one view and also returns its depth image (allocated per call: for tests and
    /// tools, not the dataset hot path).
    pub fn render_depth_view(
        &mut self,
        world_from_object: &Pose,
        world_from_camera: &Pose,
        intrinsics: &Intrinsics,
        max_depth_m: f64,
    ) -> (DepthImage, ViewStats) {
        let n = intrinsics.width as usize * intrinsics.height as usize;
        let mut depth_m = vec![f32::NAN; n];
        let stats = self.cast_impl(
            world_from_object,
            world_from_camera,
            intrinsics,
            max_depth_m,
            Some(&mut depth_m),
        );
        (
            DepthImage {
                width: intrinsics.width,
                height: intrinsics.height,
                depth_m,
            },
            stats,
        )
    }

    /// The pixels the object's box can cover: its 8 corners projected, clamped to the image.
    /// A corner at or behind the camera plane makes the projection unbounded: the whole image.
    fn pixel_rect(&self, camera_from_object: &Pose, k: &Intrinsics) -> Option<PixelRect> {
        let (w, h) = (k.width as f64, k.height as f64);
        let (mut u0, mut u1, mut v0, mut v1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for c in self.bounds_object.corners() {
            let p = camera_from_object * Point3::from(c);
            if p.z <= 1e-9 {
                return Some(PixelRect {
                    u_min: 0,
                    u_max: k.width - 1,
                    v_min: 0,
                    v_max: k.height - 1,
                });
            }
            let u = k.fx * p.x / p.z + k.cx;
            let v = k.fy * p.y / p.z + k.cy;
            u0 = u0.min(u);
            u1 = u1.max(u);
            v0 = v0.min(v);
            v1 = v1.max(v);
        }
        let (u0, u1) = (u0.floor().max(0.0), u1.ceil().min(w - 1.0));
        let (v0, v1) = (v0.floor().max(0.0), v1.ceil().min(h - 1.0));
        (u0 <= u1 && v0 <= v1).then_some(PixelRect {
            u_min: u0 as u32,
            u_max: u1 as u32,
            v_min: v0 as u32,
            v_max: v1 as u32,
        })
    }

    fn cast_impl(
        &mut self,
        world_from_object: &Pose,
        world_from_camera: &Pose,
        k: &Intrinsics,
        max_depth_m: f64,
        mut depth: Option<&mut [f32]>,
    ) -> ViewStats {
        self.hits.clear();
        let camera_from_object = world_from_camera.inverse() * world_from_object;
        let Some(rect) = self.pixel_rect(&camera_from_object, k) else {
            return ViewStats::default();
        };
        self.hits.reserve(rect.area());
        let object_from_camera = camera_from_object.inverse();

        // A pixel's ray, camera frame: d = ((u - cx) / fx, (v - cy) / fy, 1); its parameter t
        // is then the camera-frame depth directly. Rotated into the object frame (lengths
        // kept) it is affine in (u, v): d_obj = ex * u + ey * v + e0.
        let r_obj: Matrix3<f64> = *object_from_camera.rotation.to_rotation_matrix().matrix();
        let origin_object = object_from_camera.translation.vector;
        let ex: Vector3<f64> = r_obj.column(0) / k.fx;
        let ey: Vector3<f64> = r_obj.column(1) / k.fy;
        let e0: Vector3<f64> = r_obj.column(2) - ex * k.cx - ey * k.cy;
        // The same for the world z of the ray, for the table plane.
        let r_w: Matrix3<f64> = *world_from_camera.rotation.to_rotation_matrix().matrix();
        let wz_u = r_w[(2, 0)] / k.fx;
        let wz_v = r_w[(2, 1)] / k.fy;
        let wz_0 = r_w[(2, 2)] - wz_u * k.cx - wz_v * k.cy;
        let camera_z_world = world_from_camera.translation.vector.z;

        let origin_f32 = Vector::new(
            origin_object.x as f32,
            origin_object.y as f32,
            origin_object.z as f32,
        );
        let shape = CompositeShapeRef(&self.trimesh);
        let mut rays_cast = 0usize;
        let width = k.width as usize;

        for v in rect.v_min..=rect.v_max {
            let row_dir = e0 + ey * v as f64;
            let row_wz = wz_0 + wz_v * v as f64;
            for u in rect.u_min..=rect.u_max {
                let d = row_dir + ex * u as f64;
                let dwz = row_wz + wz_u * u as f64;
                // The table plane z = 0 is opaque: nothing beyond it along the ray is seen.
                let t_table = -camera_z_world / dwz;
                let t_max = if t_table > 0.0 {
                    t_table.min(max_depth_m)
                } else {
                    max_depth_m
                };
                let Some((_, t_exit)) = slab(&origin_object, &d, &self.bounds_object, t_max) else {
                    continue;
                };
                rays_cast += 1;
                let ray = Ray::new(origin_f32, Vector::new(d.x as f32, d.y as f32, d.z as f32));
                // The f32 cast is bounded by the box exit and the table; the slack covers
                // f32 rounding so a hit exactly on the box face is not lost.
                let toi_max = (t_exit.min(t_max) * (1.0 + 1e-6) + 1e-7) as f32;
                let Some((face, toi)) = shape.cast_local_ray(&ray, toi_max, false) else {
                    continue;
                };
                let Some(tri) = self.mesh.triangles.get(face as usize) else {
                    continue;
                };
                let [a, b, c] = self.mesh.triangle_points(*tri);
                let n = (b - a).cross(&(c - a));
                let n_len = n.norm();
                let denom = n.dot(&d);
                let toi = toi as f64;
                // Exact ray/plane parameter in f64; kept unless the ray grazes the plane
                // (ill-conditioned), where parry's value is as good.
                let mut t = toi;
                if denom.abs() > 1e-9 * n_len * d.norm() {
                    let t_plane = n.dot(&(a - Point3::from(origin_object))) / denom;
                    if (t_plane - toi).abs() <= 1e-4 * toi.max(1e-3) {
                        t = t_plane;
                    }
                }
                if t > t_max {
                    // The refinement moved the hit just past the table or the range limit.
                    continue;
                }
                let p = origin_object + d * t;
                // Face normal turned towards the camera (the ray comes from the camera).
                let s = if denom > 0.0 {
                    -1.0 / n_len
                } else {
                    1.0 / n_len
                };
                let nn = n * s;
                self.hits.push(SurfaceHit {
                    pixel: [u, v],
                    face,
                    depth_m: t as f32,
                    point_object: [p.x as f32, p.y as f32, p.z as f32],
                    normal_object: [nn.x as f32, nn.y as f32, nn.z as f32],
                });
                if let Some(img) = depth.as_deref_mut()
                    && let Some(px) = img.get_mut(v as usize * width + u as usize)
                {
                    *px = t as f32;
                }
            }
        }
        ViewStats {
            pixel_rect: Some(rect),
            rays_cast,
            hits: self.hits.len(),
        }
    }
}

/// One-shot depth rendering of a single camera (builds the BVH each call; use
/// [`ObjectRenderer`] to render many views of one object).
pub fn render_depth_view(
    mesh_in_object: &Mesh,
    world_from_object: &Pose,
    world_from_camera: &Pose,
    intrinsics: &Intrinsics,
    max_depth_m: f64,
) -> Result<DepthImage, RenderError> {
    let mut r = ObjectRenderer::new(mesh_in_object)?;
    Ok(r.render_depth_view(
        world_from_object,
        world_from_camera,
        intrinsics,
        max_depth_m,
    )
    .0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::look_at;
    use crate::test_meshes::{box_mesh, point_triangle_distance, ray_triangle, uv_sphere};
    use nalgebra::{Translation3, UnitQuaternion};

    /// The camera ray of pixel (u, v) in the object frame: origin and direction with unit
    /// camera-frame z, so its parameter is the depth.
    fn pixel_ray(
        object_from_camera: &Pose,
        k: &Intrinsics,
        u: u32,
        v: u32,
    ) -> (Point3<f64>, Vector3<f64>) {
        let d_cam = Vector3::new((u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy, 1.0);
        (
            Point3::from(object_from_camera.translation.vector),
            object_from_camera.rotation * d_cam,
        )
    }

    fn table_t(world_from_camera: &Pose, k: &Intrinsics, u: u32, v: u32) -> f64 {
        let (o, d) = pixel_ray(world_from_camera, k, u, v);
        let t = -o.z / d.z;
        if t > 0.0 { t } else { f64::INFINITY }
    }

    fn scene(center_world: [f64; 3], yaw: f64, eye: [f64; 3]) -> (Pose, Pose) {
        let w_from_o = Pose::from_parts(
            Translation3::new(center_world[0], center_world[1], center_world[2]),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        );
        let w_from_c = look_at(&Point3::from(eye), &Point3::from(center_world));
        (w_from_o, w_from_c)
    }

    #[test]
    fn box_depth_matches_analytic_planes() {
        let half = [0.05, 0.04, 0.03];
        let mesh = box_mesh(half);
        let (w_from_o, w_from_c) = scene([0.01, -0.02, 0.03], 0.4, [0.35, -0.3, 0.3]);
        let k = Intrinsics::default();
        let mut r = ObjectRenderer::new(&mesh).unwrap();
        let (img, stats) = r.render_depth_view(&w_from_o, &w_from_c, &k, 10.0);
        assert!(stats.hits > 5000, "{stats:?}");
        assert_eq!(stats.hits, r.hits().len());
        assert!(stats.rays_cast < stats.pixel_rect.unwrap().area());
        let o_from_c = w_from_o.inverse() * w_from_c;
        let (mut both, mut mismatch, mut max_err) = (0usize, 0usize, 0.0f64);
        for v in 0..k.height {
            for u in 0..k.width {
                let (o, d) = pixel_ray(&o_from_c, &k, u, v);
                // Exact ray/box: the f32 box corners are the planes of the mesh's faces.
                let mut t0 = 0.0f64;
                let mut t1 = f64::INFINITY;
                for a in 0..3 {
                    let h = half[a] as f32 as f64;
                    let (mut ta, mut tb) = ((-h - o[a]) / d[a], (h - o[a]) / d[a]);
                    if ta > tb {
                        std::mem::swap(&mut ta, &mut tb);
                    }
                    t0 = t0.max(ta);
                    t1 = t1.min(tb);
                }
                let analytic =
                    (t0 <= t1 && t0 > 0.0 && t0 < table_t(&w_from_c, &k, u, v)).then_some(t0);
                let got = img.at(u, v);
                match (analytic, got.is_nan()) {
                    (Some(t), false) => {
                        both += 1;
                        max_err = max_err.max((got as f64 - t).abs());
                    }
                    (None, true) => {}
                    _ => mismatch += 1,
                }
            }
        }
        assert!(max_err < 1e-5, "max depth error {max_err} m");
        // Only rays grazing an edge within rounding may disagree on hit/miss.
        assert!(mismatch * 2000 <= both, "{mismatch} mismatches of {both}");
        eprintln!("box: {both} hits, {mismatch} hit/miss mismatches, max error {max_err:e} m");
        // Every kept point is on its face and its normal faces the camera.
        let cam_o = Point3::from(o_from_c.translation.vector);
        for h in r.hits() {
            let p = Point3::new(
                h.point_object[0] as f64,
                h.point_object[1] as f64,
                h.point_object[2] as f64,
            );
            let tri = mesh.triangle_points(mesh.triangles[h.face as usize]);
            assert!(point_triangle_distance(p, tri) < 1e-5);
            let n = Vector3::new(
                h.normal_object[0] as f64,
                h.normal_object[1] as f64,
                h.normal_object[2] as f64,
            );
            assert!((n.norm() - 1.0).abs() < 1e-5);
            assert!(n.dot(&(cam_o - p)) > 0.0);
            let pc = o_from_c.inverse() * p;
            assert!((pc.z - h.depth_m as f64).abs() < 1e-5);
        }
    }

    #[test]
    fn sphere_depth_matches_analytic_sphere_and_exact_triangles() {
        let radius = 0.05;
        let mesh = uv_sphere(radius, 96, 48);
        // Resting on the table at its south pole.
        let (w_from_o, w_from_c) = scene([0.0, 0.0, radius], 1.0, [0.25, 0.2, 0.3]);
        let k = Intrinsics::default();
        let mut r = ObjectRenderer::new(&mesh).unwrap();
        let (img, stats) = r.render_depth_view(&w_from_o, &w_from_c, &k, 10.0);
        assert!(stats.hits > 5000, "{stats:?}");
        let o_from_c = w_from_o.inverse() * w_from_c;
        let tris: Vec<[Point3<f64>; 3]> = mesh
            .triangles
            .iter()
            .map(|t| mesh.triangle_points(*t))
            .collect();
        // The inscribed polyhedron lies between the ball of the smallest face-plane distance
        // and the circumscribed ball of radius r.
        let r_min = tris
            .iter()
            .map(|t| {
                let n = (t[1] - t[0]).cross(&(t[2] - t[0])).normalize();
                n.dot(&t[0].coords).abs()
            })
            .fold(f64::INFINITY, f64::min);
        assert!(r_min > 0.99 * radius && r_min < radius);
        let sphere_t = |o: Point3<f64>, d: Vector3<f64>, rr: f64| -> Option<f64> {
            let a = d.dot(&d);
            let b = o.coords.dot(&d);
            let c = o.coords.dot(&o.coords) - rr * rr;
            let disc = b * b - a * c;
            (disc >= 0.0).then(|| (-b - disc.sqrt()) / a)
        };
        let rect = stats.pixel_rect.unwrap();
        let (mut checked, mut max_err, mut edge_mismatch) = (0usize, 0.0f64, 0usize);
        for v in rect.v_min.saturating_sub(2)..(rect.v_max + 3).min(k.height) {
            for u in rect.u_min.saturating_sub(2)..(rect.u_max + 3).min(k.width) {
                let (o, d) = pixel_ray(&o_from_c, &k, u, v);
                let t_table = table_t(&w_from_c, &k, u, v);
                let got = img.at(u, v);
                let outer = sphere_t(o, d, radius);
                let inner = sphere_t(o, d, r_min);
                if !got.is_nan() {
                    let t = got as f64;
                    let outer = outer.expect("a mesh hit must hit the circumscribed ball");
                    assert!(t >= outer - 1e-6, "hit before the ball: {t} < {outer}");
                    let p = o + d * t;
                    let dist = p.coords.norm();
                    assert!(dist >= r_min - 1e-6 && dist <= radius + 1e-6, "{dist}");
                    if let Some(ti) = inner {
                        assert!(t <= ti + 1e-6);
                    }
                } else if let Some(ti) = inner
                    && ti < t_table - 1e-3
                {
                    panic!("pixel ({u}, {v}) misses although the inscribed ball is hit");
                }
                // Brute force over every triangle (and the table) on a pixel lattice.
                if (u + v) % 2 == 0 {
                    let bf = tris
                        .iter()
                        .filter_map(|t| ray_triangle(o, d, *t))
                        .fold(f64::INFINITY, f64::min);
                    let expect = (bf < t_table).then_some(bf);
                    match (expect, got.is_nan()) {
                        (Some(t), false) => {
                            checked += 1;
                            max_err = max_err.max((got as f64 - t).abs());
                        }
                        (None, true) => {}
                        _ => edge_mismatch += 1,
                    }
                }
            }
        }
        eprintln!("sphere: {checked} brute-forced, {edge_mismatch} mismatches, max {max_err:e} m");
        assert!(checked > 2000, "{checked}");
        assert!(
            max_err < 1e-5,
            "max depth error against exact triangles {max_err} m"
        );
        assert!(edge_mismatch * 1000 <= checked, "{edge_mismatch}");
        // The reported face is the one hit: its exact plane gives the same depth.
        for h in r.hits() {
            let (o, d) = pixel_ray(&o_from_c, &k, h.pixel[0], h.pixel[1]);
            let t = tris[h.face as usize];
            let n = (t[1] - t[0]).cross(&(t[2] - t[0]));
            let tp = n.dot(&(t[0] - o)) / n.dot(&d);
            assert!((tp - h.depth_m as f64).abs() < 1e-5);
            let p = Point3::new(
                h.point_object[0] as f64,
                h.point_object[1] as f64,
                h.point_object[2] as f64,
            );
            assert!(point_triangle_distance(p, t) < 1e-5);
        }
    }

    #[test]
    fn table_is_opaque_and_never_kept() {
        let mesh = box_mesh([0.05, 0.05, 0.05]);
        let k = Intrinsics::default();
        let mut r = ObjectRenderer::new(&mesh).unwrap();
        // Entirely under the table: nothing is seen.
        let (w_from_o, w_from_c) = scene([0.0, 0.0, -0.06], 0.0, [0.3, 0.1, 0.4]);
        assert_eq!(r.cast_view(&w_from_o, &w_from_c, &k, 10.0).hits, 0);
        // Half sunk: only the part above the table is seen.
        let (w_from_o, w_from_c) = scene([0.0, 0.0, 0.0], 0.3, [0.3, 0.1, 0.4]);
        let s = r.cast_view(&w_from_o, &w_from_c, &k, 10.0);
        assert!(s.hits > 1000);
        for h in r.hits() {
            let p = w_from_o
                * Point3::new(
                    h.point_object[0] as f64,
                    h.point_object[1] as f64,
                    h.point_object[2] as f64,
                );
            assert!(p.z >= -1e-6, "table point kept at z = {}", p.z);
        }
        // Out of range: nothing.
        assert_eq!(r.cast_view(&w_from_o, &w_from_c, &k, 0.2).hits, 0);
    }

    #[test]
    fn back_faces_of_an_open_cup_get_normals_towards_the_camera() {
        // A box without its top (+z) face, seen from above: the inner walls and floor are
        // back faces, whose winding normals point away from the camera.
        let mut mesh = box_mesh([0.05, 0.05, 0.03]);
        mesh.triangles.retain(|t| !t.iter().all(|&i| i >= 4));
        assert_eq!(mesh.triangles.len(), 10);
        let (w_from_o, w_from_c) = scene([0.0, 0.0, 0.03], 0.2, [0.05, 0.02, 0.5]);
        let k = Intrinsics::default();
        let mut r = ObjectRenderer::new(&mesh).unwrap();
        r.cast_view(&w_from_o, &w_from_c, &k, 10.0);
        let cam_o = Point3::from((w_from_o.inverse() * w_from_c).translation.vector);
        let mut back = 0;
        for h in r.hits() {
            let p = Point3::new(
                h.point_object[0] as f64,
                h.point_object[1] as f64,
                h.point_object[2] as f64,
            );
            let n = Vector3::new(
                h.normal_object[0] as f64,
                h.normal_object[1] as f64,
                h.normal_object[2] as f64,
            );
            assert!(n.dot(&(cam_o - p)) > 0.0);
            let winding = mesh.triangle_normal(mesh.triangles[h.face as usize]);
            if winding.dot(&n) < 0.0 {
                back += 1;
            }
        }
        assert!(back > 1000, "{back} back-face hits");
    }

    #[test]
    fn one_shot_matches_renderer_and_off_image_is_empty() {
        let mesh = uv_sphere(0.04, 32, 16);
        let (w_from_o, w_from_c) = scene([0.0, 0.0, 0.04], 0.0, [0.3, 0.0, 0.3]);
        let k = Intrinsics::default();
        let img = render_depth_view(&mesh, &w_from_o, &w_from_c, &k, 10.0).unwrap();
        let mut r = ObjectRenderer::new(&mesh).unwrap();
        let (img2, _) = r.render_depth_view(&w_from_o, &w_from_c, &k, 10.0);
        assert_eq!(img.depth_m.len(), 640 * 480);
        assert!(
            img.depth_m
                .iter()
                .zip(&img2.depth_m)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
        // The object's centre is at the principal point, so the centre pixel sees it.
        assert!(!img.at(320, 240).is_nan());
        assert!(img.at(0, 0).is_nan());
        let away = Intrinsics {
            cx: -4000.0,
            ..Default::default()
        };
        let s = r.cast_view(&w_from_o, &w_from_c, &away, 10.0);
        assert_eq!((s.hits, s.pixel_rect), (0, None));
    }
}
