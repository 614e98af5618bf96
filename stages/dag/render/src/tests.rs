//! End-to-end tests of `render_object` (the per-module tests sit beside their code).

use std::collections::HashSet;

use langshape_geometry::{Aabb3, Pose, pose_from_row_major};
use langshape_schema::{CloudKind, CloudRecord, Intrinsics};
use nalgebra::{Point3, Vector3};

use super::*;
use crate::test_meshes::{box_mesh, mug_like, point_triangle_distance};

fn p64(p: &[f32; 3]) -> Point3<f64> {
    Point3::new(p[0] as f64, p[1] as f64, p[2] as f64)
}

fn render(mesh: &Mesh, labels: &[u8], id: &str, seed: u64) -> Vec<CloudRecord> {
    render_object(mesh, labels, id, "mug", seed, &RenderParams::default()).unwrap()
}

fn poses(r: &CloudRecord) -> (Pose, Pose) {
    (
        pose_from_row_major(&r.world_from_object.unwrap()),
        pose_from_row_major(&r.world_from_camera.unwrap()),
    )
}

#[test]
fn thirteen_records_with_exact_counts_and_numbering() {
    let (mesh, labels) = mug_like();
    let recs = render(&mesh, &labels, "03797390/mug0", 7);
    assert_eq!(recs.len(), 13);
    let full = &recs[0];
    assert_eq!((full.kind, full.observation), (CloudKind::Full, 0));
    assert_eq!((full.placement, full.viewpoint), (None, None));
    assert_eq!(full.points.len(), 10_000);
    assert_eq!(full.hit_count, 10_000);
    assert!(full.world_from_object.is_none() && full.world_from_camera.is_none());
    assert!(full.intrinsics.is_none());
    for (i, r) in recs.iter().enumerate().skip(1) {
        assert_eq!(r.kind, CloudKind::Partial);
        assert_eq!(r.observation as usize, i);
        assert_eq!(r.placement, Some(((i - 1) / 4) as u16));
        assert_eq!(r.viewpoint, Some(((i - 1) % 4) as u16));
        assert_eq!(r.points.len(), 4096);
        assert!(r.hit_count >= 4096, "view {i} has {} hits", r.hit_count);
        assert_eq!(r.intrinsics, Some(Intrinsics::default()));
        // Without padding every kept point is a distinct ray hit.
        let distinct: HashSet<[u32; 3]> = r.points.iter().map(|p| p.map(f32::to_bits)).collect();
        assert_eq!(distinct.len(), 4096);
    }
    for r in &recs {
        assert_eq!(r.object_id, "03797390/mug0");
        assert_eq!(r.category, "mug");
        let n = r.points.len();
        assert_eq!(
            (r.normals.len(), r.labels.len(), r.face_index.len()),
            (n, n, n)
        );
    }
    // Both parts are seen somewhere.
    let seen: HashSet<u8> = recs[1..].iter().flat_map(|r| r.labels.clone()).collect();
    assert_eq!(seen, HashSet::from([36, 37]));
}

#[test]
fn points_lie_on_their_faces_with_their_labels() {
    let (mesh, labels) = mug_like();
    let recs = render(&mesh, &labels, "03797390/mug1", 3);
    for r in &recs {
        let camera_object = r.world_from_camera.map(|_| {
            let (w_from_o, w_from_c) = poses(r);
            Point3::from((w_from_o.inverse() * w_from_c).translation.vector)
        });
        for i in 0..r.points.len() {
            let p = p64(&r.points[i]);
            let f = r.face_index[i] as usize;
            let tri = mesh.triangle_points(mesh.triangles[f]);
            let d = point_triangle_distance(p, tri);
            assert!(
                d < 1e-5,
                "obs {}: point {i} is {d} m off its face",
                r.observation
            );
            assert_eq!(r.labels[i], labels[f]);
            let n = Vector3::new(
                r.normals[i][0] as f64,
                r.normals[i][1] as f64,
                r.normals[i][2] as f64,
            );
            let fn_ = mesh.triangle_normal(mesh.triangles[f]);
            assert!(
                (n.dot(&fn_).abs() - 1.0).abs() < 1e-5,
                "normal is not the face's"
            );
            match camera_object {
                Some(c) => assert!(n.dot(&(c - p)) > 0.0, "normal faces away from camera"),
                None => assert!(n.dot(&fn_) > 0.0, "full-view normal not by winding"),
            }
        }
    }
}

#[test]
fn no_table_points_and_placements_rest_on_the_table() {
    let (mesh, labels) = mug_like();
    let recs = render(&mesh, &labels, "03797390/mug2", 11);
    for r in &recs[1..] {
        let (w_from_o, _) = poses(r);
        let min_z = mesh
            .vertices
            .iter()
            .map(|v| (w_from_o * p64(v)).z)
            .fold(f64::INFINITY, f64::min);
        assert!(min_z.abs() < 1e-7, "lowest vertex at {min_z}");
        for p in &r.points {
            let z = (w_from_o * p64(p)).z;
            assert!(z >= -1e-6, "table point at z = {z}");
        }
    }
}

#[test]
fn deterministic_and_seeded_by_object_and_build() {
    let (mesh, labels) = mug_like();
    let a = render(&mesh, &labels, "03797390/a", 1);
    let b = render(&mesh, &labels, "03797390/a", 1);
    assert_eq!(a, b);
    let c = render(&mesh, &labels, "03797390/b", 1);
    let d = render(&mesh, &labels, "03797390/a", 2);
    for other in [&c, &d] {
        assert_ne!(a[0].points, other[0].points);
        for i in 1..13 {
            assert_ne!(a[i].world_from_camera, other[i].world_from_camera);
            assert_ne!(a[i].points, other[i].points);
        }
        for p in 0..3 {
            assert_ne!(
                a[1 + 4 * p].world_from_object,
                other[1 + 4 * p].world_from_object
            );
        }
    }
    // Placements of one object differ from each other too.
    assert_ne!(a[1].world_from_object, a[5].world_from_object);
}

#[test]
fn small_object_is_padded_with_replacement() {
    let mesh = box_mesh([0.006, 0.005, 0.004]);
    let labels = vec![12u8; mesh.triangles.len()];
    let recs = render(&mesh, &labels, "03001627/tiny", 5);
    assert_eq!(recs.len(), 13);
    for r in &recs[1..] {
        assert_eq!(r.points.len(), 4096);
        assert!(r.hit_count > 0 && r.hit_count < 4096, "{}", r.hit_count);
        let distinct: HashSet<[u32; 3]> = r.points.iter().map(|p| p.map(f32::to_bits)).collect();
        assert_eq!(distinct.len(), r.hit_count as usize);
        assert!(r.labels.iter().all(|&l| l == 12));
    }
    assert_eq!(recs[0].points.len(), 10_000);
}

#[test]
fn cameras_look_at_the_object_unrolled() {
    let (mesh, labels) = mug_like();
    let recs = render(&mesh, &labels, "03797390/mug3", 9);
    let k = Intrinsics::default();
    for r in &recs[1..] {
        let (w_from_o, w_from_c) = poses(r);
        let bbox = Aabb3::from_points(mesh.vertices.iter().map(|v| {
            let p = w_from_o * p64(v);
            [p.x, p.y, p.z]
        }));
        let c = w_from_c.inverse() * Point3::from(bbox.center());
        assert!(c.z > 0.4, "target at camera z = {}", c.z);
        let u = k.fx * c.x / c.z + k.cx;
        let v = k.fy * c.y / c.z + k.cy;
        assert!(
            (u - k.cx).abs() < 1e-3 && (v - k.cy).abs() < 1e-3,
            "({u}, {v})"
        );
        let rot = w_from_c.rotation.to_rotation_matrix();
        assert!(rot.matrix()[(2, 0)].abs() < 1e-9, "image is rolled");
        let eye = w_from_c.translation.vector;
        assert!(eye.z > bbox.center()[2], "camera below the target");
        // Most of the object is in front of the camera.
        let in_front = mesh
            .vertices
            .iter()
            .filter(|v| (w_from_c.inverse() * (w_from_o * p64(v))).z > 0.0)
            .count();
        assert_eq!(in_front, mesh.vertices.len());
    }
}

#[test]
fn failures_are_reported() {
    let (mesh, labels) = mug_like();
    let away = RenderParams {
        intrinsics: Intrinsics {
            cx: -4000.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let e = render_object(&mesh, &labels, "x/y", "mug", 1, &away).unwrap_err();
    assert_eq!(
        e,
        RenderError::EmptyView {
            placement: 0,
            viewpoint: 0
        }
    );
    let e = render_object(
        &mesh,
        &labels[1..],
        "x/y",
        "mug",
        1,
        &RenderParams::default(),
    );
    assert!(matches!(e, Err(RenderError::LabelCount { .. })));
    let bad = RenderParams {
        placements: 0,
        ..Default::default()
    };
    let e = render_object(&mesh, &labels, "x/y", "mug", 1, &bad);
    assert!(matches!(
        e,
        Err(RenderError::InvalidParam {
            field: "placements",
            ..
        })
    ));
}

/// Not a correctness test: `cargo test --release -p langshape-render -- --ignored
/// --nocapture timing` prints the time per object of a ~10k-triangle mesh on one core.
#[test]
#[ignore]
fn timing_10k_triangles() {
    let (mesh, labels) = mug_like();
    let params = RenderParams::default();
    let _ = render_object(&mesh, &labels, "warm/up", "mug", 0, &params).unwrap();
    let n = 20;
    let t = std::time::Instant::now();
    let mut hits = 0u64;
    for i in 0..n {
        let recs = render_object(&mesh, &labels, &format!("t/{i}"), "mug", 0, &params).unwrap();
        hits += recs.iter().map(|r| r.hit_count as u64).sum::<u64>();
    }
    let per = t.elapsed().as_secs_f64() / n as f64;
    let t_stable = std::time::Instant::now();
    for _ in 0..n {
        let _ = stable_placements(&mesh).unwrap();
    }
    let per_stable = t_stable.elapsed().as_secs_f64() / n as f64;
    let t_bvh = std::time::Instant::now();
    for _ in 0..n {
        let _ = ObjectRenderer::new(&mesh).unwrap();
    }
    let per_bvh = t_bvh.elapsed().as_secs_f64() / n as f64;
    // The ray-casting share alone, through the public pieces.
    let stable = stable_placements(&mesh).unwrap();
    let mut renderer = ObjectRenderer::new(&mesh).unwrap();
    let mut rng = Rng::from_u64(1);
    let (mut rays, mut cast_s, mut views) = (0usize, 0.0f64, 0usize);
    for _ in 0..n {
        for _ in 0..params.placements {
            let pl = sample_placement(&mesh, &stable, &params, &mut rng);
            let target = Point3::from(pl.world_aabb.center());
            for cam in ring_cameras(&target, 0.5 * pl.world_aabb.diagonal(), &params, &mut rng) {
                let t = std::time::Instant::now();
                let s = renderer.cast_view(
                    &pl.world_from_object,
                    &cam.world_from_camera,
                    &params.intrinsics,
                    params.max_depth_m,
                );
                cast_s += t.elapsed().as_secs_f64();
                rays += s.rays_cast;
                views += 1;
            }
        }
    }
    eprintln!(
        "ray casting: {:.2} ms per view, {:.0} BVH rays per view, {:.1} M rays/s",
        cast_s / views as f64 * 1e3,
        rays as f64 / views as f64,
        rays as f64 / cast_s / 1e6
    );
    eprintln!(
        "{} triangles: {:.1} ms per object (stable placements {:.1} ms, BVH {:.1} ms), \
         {:.0} hits per object",
        mesh.triangles.len(),
        per * 1e3,
        per_stable * 1e3,
        per_bvh * 1e3,
        hits as f64 / n as f64
    );
}
