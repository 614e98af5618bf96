//! End-to-end tests of the crate on meshes built in `testkit`: pose recovery, label agreement,
//! input errors, the quality gate, determinism and timing.

use langshape_geometry::{Mesh, Rng};

use crate::testkit::{Labelled, annotate, chair, l_handle, mug, pose_error, random_truth};
use crate::{
    TransferError, TransferParams, align, align_and_transfer, area_agreement, bbox_diagonal_m,
    transfer_face_labels,
};

const NOISE: f64 = 0.002;
const POINTS: usize = 2_500;

fn objects() -> Vec<(&'static str, Labelled)> {
    vec![
        ("l_handle", l_handle(3)),
        ("mug", mug(3)),
        ("chair", chair(3)),
    ]
}

/// Aligns one simulated annotation and returns (max displacement m, rotation error deg).
fn recover(obj: &Labelled, perm: usize, extra_deg: f64, seed: u64) -> (f64, f64, crate::Alignment) {
    let mut rng = Rng::from_u64(seed);
    let truth = random_truth(&obj.mesh, perm, extra_deg, &mut rng);
    let (pts, _) = annotate(obj, &truth, POINTS, NOISE, &mut rng);
    let a = align(
        &obj.mesh,
        &pts,
        &TransferParams::default(),
        seed,
        "test/obj",
    )
    .unwrap();
    let (disp, rot) = pose_error(&obj.mesh, &truth, &a.object_from_annotation);
    (disp, rot, a)
}

#[test]
fn icp_recovers_permutations_with_extra_rotation() {
    let mut worst = (0.0f64, 0.0f64);
    for (name, obj) in objects() {
        for trial in 0..8u64 {
            let seed = 100 + trial;
            let perm = Rng::from_u64(seed * 7).below(24) as usize;
            let (disp, rot, a) = recover(&obj, perm, 15.0, seed);
            worst = (worst.0.max(disp), worst.1.max(rot));
            assert!(
                disp < 1e-3 && rot < 0.5,
                "{name} trial {trial} perm {perm}: disp {disp:.5} m rot {rot:.3} deg {a:?}"
            );
            assert!(
                a.check(&TransferParams::default(), bbox_diagonal_m(&obj.mesh))
                    .is_ok()
            );
        }
    }
    println!(
        "worst pose error: {:.4} mm, {:.4} deg",
        worst.0 * 1e3,
        worst.1
    );
}

#[test]
fn icp_recovers_every_pure_permutation() {
    let mut worst = (0.0f64, 0.0f64);
    for (name, obj) in [("l_handle", l_handle(3)), ("mug", mug(3))] {
        for perm in 0..24 {
            let (disp, rot, a) = recover(&obj, perm, 0.0, 1_000 + perm as u64);
            worst = (worst.0.max(disp), worst.1.max(rot));
            assert!(
                disp < 1e-3 && rot < 0.5,
                "{name} perm {perm}: disp {disp:.5} m rot {rot:.3} deg {a:?}"
            );
        }
    }
    println!(
        "worst pose error (pure permutations): {:.4} mm, {:.4} deg",
        worst.0 * 1e3,
        worst.1
    );
}

#[test]
fn icp_without_scale_refinement_keeps_bbox_scale() {
    // With the scale frozen at the bounding-box estimate the fit is worse but must not diverge;
    // the frozen scale is exactly the ratio of the diagonals.
    let obj = l_handle(2);
    let mut rng = Rng::from_u64(9);
    let truth = random_truth(&obj.mesh, 5, 0.0, &mut rng);
    let (pts, _) = annotate(&obj, &truth, POINTS, NOISE, &mut rng);
    let p = TransferParams {
        refine_scale: false,
        ..Default::default()
    };
    let a = align(&obj.mesh, &pts, &p, 1, "x").unwrap();
    let pb = langshape_geometry::Aabb3::from_points(pts.iter().copied());
    let s0 = bbox_diagonal_m(&obj.mesh) / pb.diagonal();
    assert!((a.object_from_annotation.scaling() - s0).abs() < 1e-12 * s0);
    assert!(a.fitness > 0.5, "{a:?}");
}

fn transfer_agreement(
    obj: &Labelled,
    params: &TransferParams,
    seed: u64,
) -> (f64, crate::Transfer) {
    let mut rng = Rng::from_u64(seed);
    let perm = rng.below(24) as usize;
    let truth = random_truth(&obj.mesh, perm, 10.0, &mut rng);
    let (pts, labels) = annotate(obj, &truth, POINTS, NOISE, &mut rng);
    let t = align_and_transfer(&obj.mesh, &pts, &labels, params, seed, "test/obj").unwrap();
    (
        area_agreement(&obj.mesh, &t.face_labels.labels, &obj.labels),
        t,
    )
}

#[test]
fn label_transfer_agrees_on_99_percent_of_area() {
    let off = TransferParams {
        component_cleanup: false,
        ..Default::default()
    };
    for (name, obj) in objects() {
        for seed in [1u64, 2, 3] {
            let (agree, t) = transfer_agreement(&obj, &TransferParams::default(), seed);
            let (agree_off, _) = transfer_agreement(&obj, &off, seed);
            println!("agreement {name} seed {seed}: {agree:.5} (cleanup off: {agree_off:.5})");
            assert!(
                agree >= 0.99,
                "{name} seed {seed}: {agree} {:?}",
                t.alignment
            );
            // The cleanup must never make things worse on part-structured objects.
            assert!(agree + 1e-12 >= agree_off, "{name}: {agree} < {agree_off}");
            let total: f64 = t.face_labels.per_label_area.iter().map(|x| x.1).sum();
            assert!((total - obj.mesh.surface_area()).abs() < 1e-9 * total);
            let mut want: Vec<u8> = obj.labels.clone();
            want.sort_unstable();
            want.dedup();
            let got: Vec<u8> = t.face_labels.per_label_area.iter().map(|x| x.0).collect();
            assert_eq!(got, want, "{name}");
        }
    }
}

#[test]
fn transfer_with_exact_points_is_exact_away_from_contacts() {
    // Points given directly in the object frame (no ICP): a separated two-box object is
    // labelled perfectly even without the cleanup.
    let mut obj = crate::testkit::box_mesh([0.0, 0.0, 0.0], [0.1, 0.1, 0.1], 2);
    let n = obj.triangles.len();
    obj.append(&crate::testkit::box_mesh(
        [0.2, 0.0, 0.0],
        [0.3, 0.1, 0.1],
        2,
    ));
    let truth: Vec<u8> = (0..obj.triangles.len())
        .map(|f| u8::from(f >= n) * 5)
        .collect();
    let l = Labelled {
        mesh: obj,
        labels: truth,
    };
    let mut rng = Rng::from_u64(4);
    let (pts, labels) = annotate(
        &l,
        &langshape_geometry::Similarity::identity(),
        500,
        0.0,
        &mut rng,
    );
    let p = TransferParams {
        component_cleanup: false,
        ..Default::default()
    };
    let fl = transfer_face_labels(&l.mesh, &pts, &labels, &p, 0, "two").unwrap();
    assert_eq!(fl.labels, l.labels);
    assert_eq!(fl.components, 2);
    assert_eq!(area_agreement(&l.mesh, &fl.labels, &l.labels), 1.0);
}

#[test]
fn component_majority_threshold_is_respected() {
    // One welded component (a subdivided box) of 48 equal-ish faces: a 1-face minority is
    // overridden at threshold 0.9, a large minority is not.
    let m = crate::testkit::box_mesh([0.0; 3], [1.0; 3], 2);
    let areas = m.triangle_areas();
    let (comp, count) = crate::labels::face_components(&m);
    assert_eq!(count, 1, "box sides must weld into one component");
    let mut small = vec![3u8; m.triangles.len()];
    small[5] = 4;
    let (nf, area, _) =
        crate::labels::component_majority(&mut small, &areas, &comp, count, 0.9, |_, _| false);
    assert_eq!((nf, small.iter().all(|&l| l == 3)), (1, true));
    assert!((area - areas[5]).abs() < 1e-12);
    let mut big = vec![3u8; m.triangles.len()];
    for l in big.iter_mut().take(m.triangles.len() / 4) {
        *l = 4;
    }
    let before = big.clone();
    let (nf, _, _) =
        crate::labels::component_majority(&mut big, &areas, &comp, count, 0.9, |_, _| false);
    assert_eq!(nf, 0);
    assert_eq!(big, before);
}

#[test]
fn cleanup_fixes_a_hidden_contact_cap() {
    // A leg (label 1) standing under a slab (label 0): the leg's top cap is covered by slab
    // points too, so raw voting is a coin toss there; the cleanup must make the leg whole.
    let mut o = Labelled {
        mesh: Mesh::default(),
        labels: Vec::new(),
    };
    let slab = crate::testkit::box_mesh([-0.05, -0.05, 0.1], [0.05, 0.05, 0.11], 4);
    o.labels
        .extend(std::iter::repeat_n(0u8, slab.triangles.len()));
    o.mesh.append(&slab);
    let leg = crate::testkit::box_mesh([-0.01, -0.01, 0.0], [0.01, 0.01, 0.1], 4);
    let leg_start = o.mesh.triangles.len();
    o.labels
        .extend(std::iter::repeat_n(1u8, leg.triangles.len()));
    o.mesh.append(&leg);
    let mut rng = Rng::from_u64(8);
    let (pts, labels) = annotate(
        &o,
        &langshape_geometry::Similarity::identity(),
        2_500,
        0.0,
        &mut rng,
    );
    let on =
        transfer_face_labels(&o.mesh, &pts, &labels, &TransferParams::default(), 0, "t").unwrap();
    let off = TransferParams {
        component_cleanup: false,
        contact_cleanup: false,
        ..Default::default()
    };
    let raw = transfer_face_labels(&o.mesh, &pts, &labels, &off, 0, "t").unwrap();
    assert!(on.labels[leg_start..].iter().all(|&l| l == 1));
    assert_eq!(area_agreement(&o.mesh, &on.labels, &o.labels), 1.0);
    assert!(
        raw.labels != on.labels,
        "the raw vote should have had errors at the contact"
    );
    assert!(on.relabelled_faces > 0);
}

/// Regression: a thin roof lying flush on a car body (coincident faces) voted about half body,
/// beyond the reach of the component-majority rule; car agreement was 0.82-0.90.
#[test]
fn contact_cleanup_fixes_a_slab_lying_flush_on_a_body() {
    let mut o = Labelled {
        mesh: Mesh::default(),
        labels: Vec::new(),
    };
    let body = crate::testkit::box_mesh([-0.1, -0.05, 0.0], [0.1, 0.05, 0.06], 6);
    o.labels
        .extend(std::iter::repeat_n(0u8, body.triangles.len()));
    o.mesh.append(&body);
    let roof = crate::testkit::box_mesh([-0.05, -0.04, 0.06], [0.05, 0.04, 0.065], 6);
    o.labels
        .extend(std::iter::repeat_n(1u8, roof.triangles.len()));
    o.mesh.append(&roof);
    let mut rng = Rng::from_u64(21);
    let (pts, labels) = annotate(
        &o,
        &langshape_geometry::Similarity::identity(),
        2_500,
        0.0005,
        &mut rng,
    );
    let with =
        transfer_face_labels(&o.mesh, &pts, &labels, &TransferParams::default(), 0, "t").unwrap();
    let without = TransferParams {
        contact_cleanup: false,
        ..Default::default()
    };
    let without = transfer_face_labels(&o.mesh, &pts, &labels, &without, 0, "t").unwrap();
    let a_with = area_agreement(&o.mesh, &with.labels, &o.labels);
    let a_without = area_agreement(&o.mesh, &without.labels, &o.labels);
    assert!(a_with >= 0.999, "{a_with}");
    assert!(
        a_without < 0.99,
        "the flush slab should defeat plain voting: {a_without}"
    );
}

/// Two parts inside ONE component (as real ShapeNet meshes have) are left apart: no other
/// component of the minority label touches them, so no vote is "explained" away.
#[test]
fn contact_cleanup_keeps_a_second_part_inside_one_component() {
    let body = crate::testkit::box_mesh([0.0; 3], [0.2, 0.1, 0.1], 6);
    let truth: Vec<u8> = body
        .triangles
        .iter()
        .map(|t| {
            let c = (body.vertex(t[0]).x + body.vertex(t[1]).x + body.vertex(t[2]).x) / 3.0;
            u8::from(c > 0.15)
        })
        .collect();
    let o = Labelled {
        mesh: body,
        labels: truth,
    };
    let mut rng = Rng::from_u64(5);
    let (pts, labels) = annotate(
        &o,
        &langshape_geometry::Similarity::identity(),
        2_500,
        0.0,
        &mut rng,
    );
    let params = TransferParams {
        component_cleanup: false,
        ..Default::default()
    };
    let got = transfer_face_labels(&o.mesh, &pts, &labels, &params, 0, "t").unwrap();
    assert_eq!(got.relabelled_faces, 0);
    assert!(got.labels.contains(&1) && got.labels.contains(&0));
}

fn unit_box() -> Mesh {
    crate::testkit::box_mesh([0.0; 3], [0.1, 0.2, 0.3], 1)
}

#[test]
fn errors_on_empty_nan_and_degenerate_inputs() {
    let p = TransferParams::default();
    let mesh = unit_box();
    let pts = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.5],
        [0.3, 0.2, 1.0],
    ];
    assert!(matches!(
        align(&mesh, &[], &p, 0, "x"),
        Err(TransferError::Empty { .. })
    ));
    assert!(matches!(
        align(&Mesh::default(), &pts, &p, 0, "x"),
        Err(TransferError::Mesh(_))
    ));
    let mut nan = pts.clone();
    nan[2][1] = f64::NAN;
    assert!(matches!(
        align(&mesh, &nan, &p, 0, "x"),
        Err(TransferError::NonFinite { index: 2, .. })
    ));
    let mut bad_mesh = mesh.clone();
    bad_mesh.vertices[1][0] = f32::INFINITY;
    assert!(matches!(
        align(&bad_mesh, &pts, &p, 0, "x"),
        Err(TransferError::Mesh(_))
    ));
    let same = vec![[0.5, 0.5, 0.5]; 10];
    assert!(matches!(
        align(&mesh, &same, &p, 0, "x"),
        Err(TransferError::Degenerate { .. })
    ));
    let line: Vec<[f64; 3]> = (0..10).map(|i| [i as f64, 0.0, 0.0]).collect();
    assert!(matches!(
        align(&mesh, &line, &p, 0, "x"),
        Err(TransferError::Degenerate { .. })
    ));
    let flat_mesh = Mesh::new(
        vec![[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
        vec![[0, 1, 2]],
    );
    assert!(matches!(
        align(&flat_mesh, &pts, &p, 0, "x"),
        Err(TransferError::Degenerate { .. })
    ));
    let bad_params = TransferParams {
        samples_per_face: 1_000,
        ..Default::default()
    };
    assert!(matches!(
        align(&mesh, &pts, &bad_params, 0, "x"),
        Err(TransferError::InvalidParams {
            field: "samples_per_face",
            ..
        })
    ));
    // Label transfer.
    assert!(matches!(
        transfer_face_labels(&mesh, &[], &[], &p, 0, "x"),
        Err(TransferError::Empty { .. })
    ));
    assert!(matches!(
        transfer_face_labels(&mesh, &pts, &[1, 2], &p, 0, "x"),
        Err(TransferError::LabelCountMismatch {
            points: 4,
            labels: 2
        })
    ));
    assert!(matches!(
        transfer_face_labels(&mesh, &nan, &[0; 4], &p, 0, "x"),
        Err(TransferError::NonFinite { index: 2, .. })
    ));
    assert!(matches!(
        align_and_transfer(&mesh, &pts, &[1], &p, 0, "x"),
        Err(TransferError::LabelCountMismatch { .. })
    ));
    // Agreement is robust to short slices and bad indices.
    assert_eq!(area_agreement(&mesh, &[], &[]), 0.0);
    let broken = Mesh::new(vec![[0.0; 3]], vec![[0, 0, 7]]);
    assert_eq!(area_agreement(&broken, &[1], &[1]), 0.0);
}

#[test]
fn points_from_another_shape_fail_the_check() {
    let chair = chair(3);
    let mug = mug(3);
    let p = TransferParams::default();
    let mut rng = Rng::from_u64(77);
    let truth = random_truth(&mug.mesh, 3, 5.0, &mut rng);
    let (pts, labels) = annotate(&mug, &truth, POINTS, NOISE, &mut rng);
    let a = align(&chair.mesh, &pts, &p, 1, "wrong").unwrap();
    let diag = bbox_diagonal_m(&chair.mesh);
    println!(
        "wrong shape: rmse/diag {:.4}, fitness {:.3}",
        a.rmse_m / diag,
        a.fitness
    );
    match a.check(&p, diag) {
        Err(TransferError::PoorAlignment {
            rmse_m, fitness, ..
        }) => {
            assert_eq!((rmse_m, fitness), (a.rmse_m, a.fitness));
        }
        other => panic!("expected PoorAlignment, got {other:?} for {a:?}"),
    }
    assert!(matches!(
        align_and_transfer(&chair.mesh, &pts, &labels, &p, 1, "wrong"),
        Err(TransferError::PoorAlignment { .. })
    ));
    // The same points on their own mesh pass.
    let good = align(&mug.mesh, &pts, &p, 1, "right").unwrap();
    assert!(
        good.check(&p, bbox_diagonal_m(&mug.mesh)).is_ok(),
        "{good:?}"
    );
}

#[test]
fn results_are_deterministic() {
    let obj = chair(3);
    let p = TransferParams::default();
    let mut rng = Rng::from_u64(21);
    let truth = random_truth(&obj.mesh, 17, 10.0, &mut rng);
    let (pts, labels) = annotate(&obj, &truth, POINTS, NOISE, &mut rng);
    let a = align_and_transfer(&obj.mesh, &pts, &labels, &p, 5, "03001627/x").unwrap();
    let b = align_and_transfer(&obj.mesh, &pts, &labels, &p, 5, "03001627/x").unwrap();
    assert_eq!(a, b);
    // Another seed changes the random streams but not the quality.
    let c = align_and_transfer(&obj.mesh, &pts, &labels, &p, 6, "03001627/x").unwrap();
    assert_ne!(a.alignment.rmse_m, c.alignment.rmse_m);
    let (da, _) = pose_error(&obj.mesh, &truth, &a.alignment.object_from_annotation);
    let (dc, _) = pose_error(&obj.mesh, &truth, &c.alignment.object_from_annotation);
    assert!(da < 1e-3 && dc < 1e-3, "{da} {dc}");
}

/// Times `align_and_transfer` on a ~10k-triangle chair with 2,500 points (release build;
/// run with `--nocapture` to see the numbers). The bound is loose so the test is not flaky on
/// a loaded machine; the target is 0.1 s.
#[test]
fn timing_10k_triangles() {
    let obj = chair(12);
    assert!(
        obj.mesh.triangles.len() >= 10_000,
        "{}",
        obj.mesh.triangles.len()
    );
    let p = TransferParams::default();
    let mut rng = Rng::from_u64(31);
    let truth = random_truth(&obj.mesh, 9, 10.0, &mut rng);
    let (pts, labels) = annotate(&obj, &truth, POINTS, NOISE, &mut rng);
    let mut times = Vec::new();
    let mut last = None;
    for run in 0..5 {
        let q0 = crate::align::QUERIES.with(|q| q.get());
        let t0 = std::time::Instant::now();
        let a = align(&obj.mesh, &pts, &p, run, "timing").unwrap();
        let t1 = std::time::Instant::now();
        let q1 = crate::align::QUERIES.with(|q| q.get());
        println!(
            "timing run {run}: align {:.1} ms, {} queries, {} iterations",
            (t1 - t0).as_secs_f64() * 1e3,
            q1 - q0,
            a.iterations
        );
        let aligned = a.transform_points(&pts);
        let fl = transfer_face_labels(&obj.mesh, &aligned, &labels, &p, run, "timing").unwrap();
        let t2 = std::time::Instant::now();
        times.push(((t1 - t0).as_secs_f64(), (t2 - t1).as_secs_f64()));
        last = Some((a, fl));
    }
    times.sort_by(|x, y| (x.0 + x.1).total_cmp(&(y.0 + y.1)));
    let (ta, tl) = times[times.len() / 2];
    let best = times[0].0 + times[0].1;
    let (a, fl) = last.unwrap();
    let agree = area_agreement(&obj.mesh, &fl.labels, &obj.labels);
    println!(
        "timing: {} triangles, {} points: align {:.1} ms, labels {:.1} ms, total {:.1} ms (median of 5, best {:.1} ms); \
         refine iterations {}, rmse {:.3} mm, agreement {:.4}",
        obj.mesh.triangles.len(),
        POINTS,
        ta * 1e3,
        tl * 1e3,
        (ta + tl) * 1e3,
        best * 1e3,
        a.iterations,
        a.rmse_m * 1e3,
        agree
    );
    assert!(agree >= 0.99);
    assert!(ta + tl < 1.0, "{ta} + {tl} s");
}

/// ShapeNet-part's points may relate to the v2 meshes by a reflection (a third-party
/// alignment of the two uses a matrix of determinant -1): a chiral object annotated in a
/// mirrored frame is aligned by a mirrored candidate, and its labels transfer.
#[test]
fn an_annotation_mirrored_against_its_chiral_mesh_aligns_by_a_reflection() {
    // A chiral arrangement of three labelled boxes: no rotation maps it onto its mirror.
    let mut mesh = langshape_geometry::shapes::box_mesh([0.06, 0.02, 0.02]);
    let mut truth = vec![1u8; mesh.triangles.len()];
    for (offset, half, label) in [
        ([0.06, 0.04, 0.0], [0.02, 0.02, 0.02], 2u8),
        ([0.06, 0.04, 0.06], [0.02, 0.02, 0.04], 3u8),
    ] {
        let part = langshape_geometry::shapes::box_mesh(half).transformed(
            &langshape_geometry::Similarity::from_parts(
                nalgebra::Translation3::new(offset[0], offset[1], offset[2]),
                nalgebra::UnitQuaternion::identity(),
                1.0,
            ),
        );
        let base = mesh.vertices.len() as u32;
        mesh.vertices.extend(part.vertices);
        mesh.triangles
            .extend(part.triangles.iter().map(|t| t.map(|v| v + base)));
        truth.extend(std::iter::repeat_n(label, part.triangles.len()));
    }
    let mut rng = langshape_geometry::Rng::from_u64(3);
    let sampler = langshape_geometry::SurfaceSampler::new(&mesh);
    let (mut points, mut labels) = (Vec::new(), Vec::new());
    for _ in 0..2500 {
        let s = sampler.sample(&mut rng).unwrap();
        // The annotation frame: mirrored in z, rotated, scaled to a unit sphere, shifted.
        let p = s.point;
        points.push([8.0 * p.y + 0.1, 8.0 * -p.z, 8.0 * p.x - 0.2]);
        labels.push(truth[s.face as usize]);
    }
    let p = TransferParams::default();
    let a = align(&mesh, &points, &p, 0, "chiral").unwrap();
    assert!(a.mirrored, "candidate {}", a.candidate);
    assert!(a.candidate >= 24);
    assert!(
        a.object_from_annotation_matrix()
            .fixed_view::<3, 3>(0, 0)
            .determinant()
            < 0.0
    );
    let aligned = a.transform_points(&points);
    let fl = transfer_face_labels(&mesh, &aligned, &labels, &p, 0, "chiral").unwrap();
    let agreement = crate::area_agreement(&mesh, &fl.labels, &truth);
    assert!(agreement > 0.99, "agreement {agreement}");
}
