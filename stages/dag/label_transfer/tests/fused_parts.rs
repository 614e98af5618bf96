//! Parts fused into one connected surface (a mug's handle growing out of its wall, a chair's
//! legs out of its seat, a lamp's tube and shade out of its base) keep their faces through
//! label transfer, with clean, noisy and incomplete annotations; and the annotation-based
//! quality flags a part the cleanup would otherwise erase.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use langshape_geometry::{Mesh, Rng, Similarity};
use langshape_label_transfer::{TransferParams, align_and_transfer, area_agreement};
use langshape_schema::{CATEGORIES, Category};
use langshape_source::TreeObject;
use langshape_source::generate::procedural_tree_object;

/// The fused variant of a category (odd indices are fused) at tabletop size, with its
/// annotation in global labels.
fn fused(name: &str, seed: u64) -> (&'static Category, TreeObject, Mesh) {
    let category = CATEGORIES.iter().find(|c| c.name == name).unwrap();
    let obj = procedural_tree_object(seed, category, 1);
    let ext = obj.mesh.aabb().extents();
    let longest = ext[0].max(ext[1]).max(ext[2]);
    let mesh = obj
        .mesh
        .transformed(&Similarity::from_scaling(0.15 / longest));
    (category, obj, mesh)
}

/// How the annotation is damaged before transfer.
#[derive(Clone, Copy, Debug)]
enum Annotation {
    Clean,
    /// Gaussian noise of 1% of the v0 unit radius on every point (about 1 mm on a 15 cm object).
    Noisy,
    /// The 5% of points nearest one random point are missing (a region not scanned).
    Incomplete,
}

fn annotation(obj: &TreeObject, kind: Annotation, seed: u64) -> (Vec<[f64; 3]>, Vec<u8>) {
    let mut rng = Rng::from_u64(seed ^ 0xA11C_E5ED);
    let mut points = obj.points_v0.clone();
    let mut labels = obj.point_labels_local.clone();
    match kind {
        Annotation::Clean => {}
        Annotation::Noisy => {
            for p in &mut points {
                for c in p.iter_mut() {
                    *c += 0.01 * rng.normal();
                }
            }
        }
        Annotation::Incomplete => {
            let centre = points[rng.below(points.len() as u64) as usize];
            let d = |p: &[f64; 3]| (0..3).map(|k| (p[k] - centre[k]).powi(2)).sum::<f64>();
            let mut order: Vec<usize> = (0..points.len()).collect();
            order.sort_by(|&a, &b| d(&points[a]).total_cmp(&d(&points[b])));
            let drop: std::collections::BTreeSet<usize> =
                order[..points.len() / 20].iter().copied().collect();
            let keep = |i: &usize| !drop.contains(i);
            points = (0..points.len()).filter(keep).map(|i| points[i]).collect();
            labels = (0..labels.len()).filter(keep).map(|i| labels[i]).collect();
        }
    }
    (points, labels)
}

#[test]
fn fused_parts_keep_their_faces_with_clean_noisy_and_incomplete_annotations() {
    for name in ["mug", "chair", "lamp"] {
        for seed in [2026u64, 7, 31] {
            for kind in [Annotation::Clean, Annotation::Noisy, Annotation::Incomplete] {
                let (category, obj, mesh) = fused(name, seed);
                let what = format!("fused {name} seed {seed} {kind:?}");
                let (points, local) = annotation(&obj, kind, seed);
                let gl = |l: &u8| category.global_label(*l).unwrap();
                let labels: Vec<u8> = local.iter().map(gl).collect();
                let truth: Vec<u8> = obj.face_labels_local.iter().map(gl).collect();
                let t = align_and_transfer(
                    &mesh,
                    &points,
                    &labels,
                    &TransferParams::default(),
                    seed,
                    &obj.model_id,
                )
                .unwrap_or_else(|e| panic!("{what}: {e}"));
                assert_eq!(t.face_labels.components, 1, "{what}: not one component");
                let agreement = area_agreement(&mesh, &t.face_labels.labels, &truth);
                assert!(agreement >= 0.98, "{what}: agreement {agreement:.4}");
                let ann = &t.face_labels.annotation;
                for p in &ann.per_part {
                    let recall = p.recall().unwrap_or(0.0);
                    assert!(recall >= 0.9, "{what}: part {} recall {recall:.3}", p.label);
                }
                assert!(ann.lost_parts(8, 0.5).is_empty(), "{what}");
                assert!(ann.agreement >= 0.95, "{what}: {}", ann.agreement);
            }
        }
    }
}

/// The bug this guards: with the component-majority cleanup alone, a handle fused into its
/// mug's body (one component, about 5% of its area) was relabelled `body` as a whole, and
/// nothing said so. The annotation-based recall names the lost part.
#[test]
fn a_fused_handle_is_erased_by_the_majority_cleanup_without_annotation_support_and_flagged() {
    let (category, obj, mesh) = fused("mug", 2026);
    let labels: Vec<u8> = obj
        .point_labels_local
        .iter()
        .map(|l| category.global_label(*l).unwrap())
        .collect();
    let handle = category.global_label(1).unwrap();
    let unprotected = TransferParams {
        part_support_points: usize::MAX,
        ..TransferParams::default()
    };
    let t = align_and_transfer(&mesh, &obj.points_v0, &labels, &unprotected, 1, "m").unwrap();
    assert!(
        !t.face_labels.labels.contains(&handle),
        "the handle survived anyway"
    );
    assert_eq!(t.face_labels.annotation.lost_parts(8, 0.5), vec![handle]);
    let kept = align_and_transfer(
        &mesh,
        &obj.points_v0,
        &labels,
        &TransferParams::default(),
        1,
        "m",
    )
    .unwrap();
    assert!(kept.face_labels.protected_faces > 0);
    assert!(kept.face_labels.annotation.lost_parts(8, 0.5).is_empty());
}
