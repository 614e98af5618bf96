//! End-to-end label transfer on the procedural objects, the way a build runs it: generate, write
//! the OBJ and read it back (welding bit-identical vertices), scale to tabletop size, align the
//! v0 annotation and vote face labels, then compare with the generator's ground truth by area.
//! Every category must agree on at least 99% of its surface.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::needless_range_loop,
    clippy::type_complexity
)]

use langshape_geometry::Similarity;
use langshape_label_transfer::{TransferParams, align_and_transfer, area_agreement};
use langshape_schema::CATEGORIES;
use langshape_source::generate::procedural_tree_object;
use langshape_source::{ReadOptions, read_obj, write_obj};

const MIN_AGREEMENT: f64 = 0.99;

/// (seed, index) pairs: the build's own ids (seed 2026, indices 0 and 1) and a few more.
const CASES: [(u64, u32); 6] = [(2026, 0), (2026, 1), (7, 0), (11, 3), (123, 2), (99, 5)];

struct Outcome {
    agreement: f64,
    /// (truth, predicted, area fraction), largest first.
    confusion: Vec<(u8, u8, f64)>,
}

fn run_one(dir: &std::path::Path, seed: u64, ci: usize, index: u32) -> Outcome {
    let category = &CATEGORIES[ci];
    let obj = procedural_tree_object(seed, category, index);
    let path = dir.join(format!("{}-{seed}-{index}.obj", category.name));
    write_obj::<&str>(&path, &obj.mesh, &[]).unwrap();
    let read = read_obj(&path, &ReadOptions::default()).unwrap();
    assert_eq!(read.mesh.triangles.len(), obj.mesh.triangles.len());
    // Tabletop size: longest bounding-box side 0.1-0.6 m, varied per case.
    let ext = read.mesh.aabb().extents();
    let longest = ext[0].max(ext[1]).max(ext[2]);
    let target =
        0.1 + 0.5 * (((seed as usize * 7 + ci * 5 + index as usize * 3) % 11) as f64 / 10.0);
    let mesh = read
        .mesh
        .transformed(&Similarity::from_scaling(target / longest));
    let gl = |l: &u8| category.global_label(*l).unwrap();
    let point_labels: Vec<u8> = obj.point_labels_local.iter().map(gl).collect();
    let truth: Vec<u8> = obj.face_labels_local.iter().map(gl).collect();
    let t = align_and_transfer(
        &mesh,
        &obj.points_v0,
        &point_labels,
        &TransferParams::default(),
        seed,
        &obj.model_id,
    )
    .unwrap_or_else(|e| panic!("{} seed {seed} index {index}: {e}", category.name));
    let predicted = &t.face_labels.labels;
    let agreement = area_agreement(&mesh, predicted, &truth);
    let areas = mesh.triangle_areas();
    let total: f64 = areas.iter().sum();
    let mut confusion: Vec<(u8, u8, f64)> = Vec::new();
    for ((&p, &q), &a) in predicted.iter().zip(&truth).zip(&areas) {
        if p != q {
            match confusion.iter_mut().find(|c| c.0 == q && c.1 == p) {
                Some(c) => c.2 += a / total,
                None => confusion.push((q, p, a / total)),
            }
        }
    }
    confusion.sort_by(|a, b| b.2.total_cmp(&a.2));
    Outcome {
        agreement,
        confusion,
    }
}

/// `LT_ONLY=<category>-<seed>-<index>` runs one case (for diagnosis).
#[test]
fn every_procedural_category_agrees_with_ground_truth() {
    let dir = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for ci in 0..CATEGORIES.len() {
        let name = CATEGORIES[ci].name;
        let mut worst: Option<(f64, u64, u32, Vec<(u8, u8, f64)>)> = None;
        for &(seed, index) in &CASES {
            if std::env::var("LT_ONLY").is_ok_and(|only| only != format!("{name}-{seed}-{index}")) {
                continue;
            }
            let o = run_one(dir.path(), seed, ci, index);
            if worst.as_ref().is_none_or(|w| o.agreement < w.0) {
                worst = Some((o.agreement, seed, index, o.confusion));
            }
        }
        let Some((agreement, seed, index, confusion)) = worst else {
            continue;
        };
        let part = |g: u8| CATEGORIES[ci].part_name(g).unwrap_or("?");
        let top: Vec<String> = confusion
            .iter()
            .take(3)
            .map(|&(q, p, f)| format!("{}->{} {:.2}%", part(q), part(p), 100.0 * f))
            .collect();
        println!(
            "{name:<11} worst agreement {agreement:.4} (seed {seed}, index {index}) {}",
            top.join(", ")
        );
        if agreement < MIN_AGREEMENT {
            failures.push(format!(
                "{name} {agreement:.4} (seed {seed}, index {index})"
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "agreement below {MIN_AGREEMENT}: {}",
        failures.join("; ")
    );
}
