//! Sampler tests on exact shapes (box, sphere, a finger inside a solid) and on procedural
//! mugs, knives and tables with their part labels.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use langshape_geometry::gripper::{GripperConfig, to_parry_pose};
use langshape_geometry::{Mesh, Pose, Similarity, pose_from_row_major};
use langshape_schema::Category;
use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};
use parry3d::math::{Pose as ParryPose, Vector};
use parry3d::query::{PointQuery, intersection_test};
use parry3d::shape::{Cuboid, TriMesh, TriMeshFlags};

use crate::{GraspParams, GraspRecord, GraspScene, GripperVerdict, sample_object_grasps};

fn cube(half: f32) -> Mesh {
    langshape_geometry::shapes::box_mesh([half as f64; 3])
}

fn sphere(r: f64, slices: u32, stacks: u32) -> Mesh {
    langshape_geometry::shapes::uv_sphere(r, slices, stacks)
}

/// Resting on the table with its lowest point at z = 0 (object +z up).
fn on_table(mesh: &Mesh) -> Pose {
    Pose::from_parts(
        Translation3::new(0.0, 0.0, -mesh.aabb().min[2]),
        UnitQuaternion::identity(),
    )
}

/// Independent re-check of a kept grasp: each box alone against a fresh mesh BVH, and each
/// box's centre outside the mesh.
fn recheck_free(mesh: &Mesh, gripper: &GripperConfig, params: &GraspParams, g: &GraspRecord) {
    let vertices = mesh
        .vertices
        .iter()
        .map(|v| Vector::new(v[0], v[1], v[2]))
        .collect();
    let tm = TriMesh::with_flags(vertices, mesh.triangles.clone(), TriMeshFlags::ORIENTED).unwrap();
    let ofg = pose_from_row_major(&g.object_from_grasp);
    for b in gripper.boxes(g.open_width_m) {
        for sweep in [0.0, params.approach_distance_m] {
            let b = b.swept_back(sweep);
            let h = b.half_extents_m;
            let cub = Cuboid::new(Vector::new(h[0] as f32, h[1] as f32, h[2] as f32));
            let pose = to_parry_pose(&(ofg * b.grasp_from_box));
            assert!(
                !intersection_test(&pose, &cub, &ParryPose::IDENTITY, &tm)
                    .unwrap()
                    .intersecting,
                "{:?} collides for grasp {} of part {}",
                b.part,
                g.grasp_index,
                g.part_label
            );
            assert!(!tm.contains_point(&ParryPose::IDENTITY, pose.translation));
        }
    }
}

fn point_on_face(mesh: &Mesh, face: u32, p: [f64; 3]) {
    let [a, b, c] = mesh.triangle_points(mesh.triangles[face as usize]);
    let n = (b - a).cross(&(c - a)).normalize();
    let d = n.dot(&(Point3::from(p) - a)).abs();
    assert!(d < 1e-5, "contact {d} m off its face");
}

#[test]
fn box_faces_give_antipodal_grasps_with_zero_friction() {
    let mesh = cube(0.02);
    let labels = vec![7u8; mesh.triangles.len()];
    let gripper = GripperConfig::default();
    let params = GraspParams {
        sampling_friction: 0.01,
        ..GraspParams::default()
    };
    let place = [on_table(&mesh)];
    let parts =
        sample_object_grasps(&mesh, &labels, &[7], &place, &gripper, &params, 1, "t/box").unwrap();
    let p = &parts[0];
    assert_eq!(p.grasps.len(), 60, "trials {}", p.trials);
    assert!(!p.trial_cap_reached);
    let (mut up, mut down) = (0, 0);
    for g in &p.grasps {
        assert!(g.force_closure_mu < 0.011, "{}", g.force_closure_mu);
        assert!((g.width_m - 0.04).abs() < 1e-5, "{}", g.width_m);
        let na = Vector3::from(g.normal_a);
        let nb = Vector3::from(g.normal_b);
        assert!(na.dot(&nb) < -0.9999);
        assert!(g.ferrari_canny_l1 > 0.36, "{}", g.ferrari_canny_l1);
        point_on_face(&mesh, g.face_a, g.contact_a_m);
        point_on_face(&mesh, g.face_b, g.contact_b_m);
        // The grasp frame: y along the contact line, x the approach, right-handed.
        let [x, y, z] = crate::record_axes(g);
        let line = (Vector3::from(g.contact_b_m) - Vector3::from(g.contact_a_m)).normalize();
        assert!(y.dot(&line) > 0.999999);
        assert!(x.cross(&y).dot(&z) > 0.999999);
        recheck_free(&mesh, &gripper, &params, g);
        // A hand approaching upwards from below the box would pass through the table.
        // From straight above, it is reachable when the fingertips end above the table.
        let centre_z = g.position_m[2] + 0.02;
        if x.z > 0.5 {
            assert!(!g.reachable[0]);
            up += 1;
        } else if x.z < -0.9999 {
            assert_eq!(g.reachable[0], centre_z > gripper.finger_bite_m + 1e-6);
            down += 1;
        }
    }
    assert!(
        up > 0 && down > 0,
        "approaches from above {down}, below {up}"
    );
    let trials: u32 = p.grasps.iter().map(|g| g.trials_since_previous).sum();
    assert_eq!(trials, p.grasps.last().unwrap().trial_index);
}

#[test]
fn sphere_grasps_are_diametral() {
    let mesh = sphere(0.025, 96, 48);
    let labels = vec![3u8; mesh.triangles.len()];
    let gripper = GripperConfig::default();
    let params = GraspParams {
        sampling_friction: 0.05,
        ..GraspParams::default()
    };
    let parts = sample_object_grasps(
        &mesh,
        &labels,
        &[3],
        &[on_table(&mesh)],
        &gripper,
        &params,
        2,
        "t/sphere",
    )
    .unwrap();
    let p = &parts[0];
    assert_eq!(p.grasps.len(), 60, "{} trials: {:?}", p.trials, p.rejected);
    for g in &p.grasps {
        let a = Vector3::from(g.contact_a_m);
        let b = Vector3::from(g.contact_b_m);
        // The contact line passes (nearly) through the centre, so the width is the diameter.
        let v = (b - a).normalize();
        let off = (a - v * a.dot(&v)).norm();
        assert!(off < 0.003, "line misses the centre by {off}");
        assert!(g.width_m > 0.0498, "{}", g.width_m);
        assert!(g.force_closure_mu < 0.05, "{}", g.force_closure_mu);
        assert!((Vector3::from(g.position_m)).norm() < 0.004);
        recheck_free(&mesh, &gripper, &params, g);
    }
}

#[test]
fn finger_inside_the_object_is_rejected() {
    // A 0.5 m solid cube: a gripper at its centre touches no surface at all, which
    // `intersection_test` alone would call free.
    let mesh = cube(0.25);
    let labels = vec![0u8; mesh.triangles.len()];
    let scene = GraspScene::new(&mesh, &labels).unwrap();
    let gripper = GripperConfig::default();
    let boxes = gripper.boxes(0.05).map(|b| b.swept_back(0.05));
    // parry's own test, on the gripper as one Compound.
    let compound = langshape_geometry::gripper::compound_from_boxes(&boxes);
    let inside = Pose::identity();
    let vertices = mesh
        .vertices
        .iter()
        .map(|v| Vector::new(v[0], v[1], v[2]))
        .collect();
    let tm = TriMesh::new(vertices, mesh.triangles.clone()).unwrap();
    assert!(
        !intersection_test(
            &to_parry_pose(&inside),
            &compound,
            &ParryPose::IDENTITY,
            &tm
        )
        .unwrap()
        .intersecting
    );
    assert_eq!(scene.check_gripper(&inside, &boxes), GripperVerdict::Inside);
    // Straddling the surface collides; far outside is free.
    let straddle = Pose::from_parts(
        Translation3::new(0.25, 0.0, 0.0),
        UnitQuaternion::identity(),
    );
    assert_eq!(
        scene.check_gripper(&straddle, &boxes),
        GripperVerdict::Collides
    );
    let outside = Pose::from_parts(Translation3::new(1.0, 0.0, 0.0), UnitQuaternion::identity());
    assert_eq!(scene.check_gripper(&outside, &boxes), GripperVerdict::Free);
    // Too thick to grasp anywhere: the sampler keeps nothing and records the cap.
    let params = GraspParams {
        max_trials_per_part: 200,
        ..GraspParams::default()
    };
    let p = scene
        .sample_part(0, &[], &gripper, &params, 1, "t/big")
        .unwrap();
    assert!(p.grasps.is_empty());
    assert!(p.trial_cap_reached);
    assert_eq!(p.trials, 200);
}

fn procedural(category: &'static Category, i: u32, size_m: f64) -> (Mesh, Vec<u8>) {
    let obj = langshape_source::generate::procedural_tree_object(5, category, i);
    let extent = obj.mesh.aabb().extents().into_iter().fold(0.0f64, f64::max);
    let mesh = obj
        .mesh
        .transformed(&Similarity::from_scaling(size_m / extent));
    let labels = obj
        .face_labels_local
        .iter()
        .map(|l| category.global_label(*l).unwrap())
        .collect();
    (mesh, labels)
}

/// The v2 frame is +Y up: rest the object on the table by turning +Y to +Z.
fn upright(mesh: &Mesh) -> Vec<Pose> {
    let rot = UnitQuaternion::rotation_between(&Vector3::y(), &Vector3::z()).unwrap();
    let min_z = mesh
        .vertices
        .iter()
        .map(|v| (rot * Point3::new(v[0] as f64, v[1] as f64, v[2] as f64)).z)
        .fold(f64::INFINITY, f64::min);
    let flip = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    vec![
        Pose::from_parts(Translation3::new(0.0, 0.0, -min_z), rot),
        Pose::from_parts(Translation3::new(0.0, 0.0, 0.5), flip * rot),
    ]
}

#[test]
fn procedural_parts_get_grasps_on_their_own_surface() {
    let gripper = GripperConfig::default();
    let params = GraspParams::default();
    for (name, size) in [("mug", 0.11), ("knife", 0.22), ("table", 0.3)] {
        let category = langshape_schema::category_by_name(name).unwrap();
        for i in 0..2 {
            let (mesh, labels) = procedural(category, i, size);
            let mut parts: Vec<u8> = labels.clone();
            parts.sort_unstable();
            parts.dedup();
            let places = upright(&mesh);
            let id = format!("{}/{i}", category.synset);
            let t0 = std::time::Instant::now();
            let out =
                sample_object_grasps(&mesh, &labels, &parts, &places, &gripper, &params, 9, &id)
                    .unwrap();
            eprintln!(
                "{name} {i}: {:.2} ms for {} parts",
                t0.elapsed().as_secs_f64() * 1e3,
                parts.len()
            );
            let again =
                sample_object_grasps(&mesh, &labels, &parts, &places, &gripper, &params, 9, &id)
                    .unwrap();
            assert_eq!(out, again, "same seed, same grasps");
            for p in &out {
                if p.trial_cap_reached {
                    assert_eq!(p.trials, params.max_trials_per_part);
                    assert!(p.grasps.len() < 60);
                } else {
                    assert_eq!(p.grasps.len(), 60, "{name} part {}", p.part_label);
                }
                eprintln!(
                    "{name} {i} part {}: {} grasps in {} trials; {:?}",
                    p.part_label,
                    p.grasps.len(),
                    p.trials,
                    p.rejected
                );
                for g in &p.grasps {
                    assert_eq!(labels[g.face_a as usize], p.part_label);
                    assert_eq!(labels[g.face_b as usize], p.part_label);
                    point_on_face(&mesh, g.face_a, g.contact_a_m);
                    point_on_face(&mesh, g.face_b, g.contact_b_m);
                    assert!(g.width_m <= gripper.max_opening_m);
                    assert!(g.width_m >= params.min_contact_distance_m);
                    assert!(g.force_closure_mu <= params.sampling_friction + 1e-9);
                    assert_eq!(g.reachable.len(), 2);
                    assert_eq!(g.part_trials, p.trials);
                    recheck_free(&mesh, &gripper, &params, g);
                    // The second placement floats 0.5 m up: everything is reachable there.
                    assert!(g.reachable[1] || g.position_m.iter().any(|c| c.abs() > 0.2));
                }
            }
            // The mug's handle and body, the knife's blade and handle get their 60.
            if name != "table" {
                assert!(out.iter().all(|p| p.grasps.len() == 60), "{name} {i}");
            }
        }
    }
}

#[test]
fn other_seed_other_grasps_and_bad_params_named() {
    let mesh = cube(0.02);
    let labels = vec![1u8; mesh.triangles.len()];
    let g = GripperConfig::default();
    let p = GraspParams::default();
    let a = sample_object_grasps(&mesh, &labels, &[1], &[], &g, &p, 1, "x").unwrap();
    let b = sample_object_grasps(&mesh, &labels, &[1], &[], &g, &p, 2, "x").unwrap();
    assert_ne!(a, b);
    let bad = GraspParams {
        sampling_friction: -1.0,
        ..GraspParams::default()
    };
    let e = sample_object_grasps(&mesh, &labels, &[1], &[], &g, &bad, 1, "x").unwrap_err();
    assert!(e.to_string().contains("sampling_friction"), "{e}");
    let e = sample_object_grasps(&mesh, &labels, &[2], &[], &g, &p, 1, "x").unwrap_err();
    assert!(e.to_string().contains("part 2"), "{e}");
}
