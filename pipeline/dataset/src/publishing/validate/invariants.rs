//! The dataset's invariants, table by table: what every committed shard's rows must satisfy
//! beyond their schema (labels of the object's category, observation and point counts,
//! grasps per part or a recorded trial cap, sentences obeying their mode, split keys).

use std::collections::{BTreeMap, BTreeSet};

use langshape_schema::{CloudKind, category_by_name};
use langshape_schema::{grasp_labels, grasps, language, splits, tables};

use super::{Batches, Violation, rows_of};
use crate::DatasetError;
use crate::manifest::Manifest;
use crate::steps;

/// Where row violations go: one per (file, row, what).
struct Report<'a>(&'a mut Vec<Violation>);

impl Report<'_> {
    fn at(&mut self, file: &str, row: usize, what: String) {
        self.0.push(Violation {
            file: file.to_string(),
            row: Some(row),
            what,
        });
    }
}

/// Checks every table's invariants; row violations first, then shards that cannot be
/// decoded.
pub(super) fn check_invariants(
    m: &Manifest,
    batches: &Batches,
    v: &mut Vec<Violation>,
) -> Result<(), DatasetError> {
    let mut undecodable = Vec::new();
    let mut report = Report(v);
    let parts_of = check_objects(batches, &mut report, &mut undecodable);
    check_clouds(m, batches, &mut report, &mut undecodable);
    let grasp_count = check_grasps(m, batches, &parts_of, &mut report, &mut undecodable);
    check_grasp_labels(batches, &grasp_count, &mut report, &mut undecodable);
    check_language(m, batches, &mut report, &mut undecodable)?;
    check_splits(batches, &parts_of, &mut report, &mut undecodable);
    v.extend(undecodable);
    Ok(())
}

/// objects: part labels of the category. Returns each object's part labels, the key set of
/// the other tables.
fn check_objects(
    batches: &Batches,
    report: &mut Report<'_>,
    undecodable: &mut Vec<Violation>,
) -> BTreeMap<String, BTreeSet<u8>> {
    let mut parts_of = BTreeMap::new();
    for (file, rows) in rows_of(batches, "objects", tables::objects_from_batch, undecodable) {
        for (i, r) in rows.iter().enumerate() {
            let Some(cat) = category_by_name(&r.category) else {
                report.at(&file, i, format!("unknown category `{}`", r.category));
                continue;
            };
            for p in &r.parts {
                if cat.local_label(p.part_label).is_none() {
                    report.at(
                        &file,
                        i,
                        format!("part label {} is not a label of {}", p.part_label, cat.name),
                    );
                }
            }
            if !r.lost_parts.is_empty() {
                report.at(
                    &file,
                    i,
                    format!(
                        "object {} lost annotated part(s) {:?} in label transfer (recall below label_transfer.min_part_recall); check its annotation or quarantine such objects with label_transfer.quarantine_lost_parts = true",
                        r.object_id, r.lost_parts
                    ),
                );
            }
            parts_of.insert(
                r.object_id.clone(),
                r.parts.iter().map(|p| p.part_label).collect(),
            );
        }
    }
    parts_of
}

/// clouds: 1 + placements x views observations per object, point counts, labels in range.
fn check_clouds(
    m: &Manifest,
    batches: &Batches,
    report: &mut Report<'_>,
    undecodable: &mut Vec<Violation>,
) {
    let views = 1 + usize::from(m.render.placements) * usize::from(m.render.views_per_placement);
    let mut observations: BTreeMap<String, (String, usize, usize)> = BTreeMap::new();
    for (file, rows) in rows_of(batches, "clouds", tables::clouds_from_batch, undecodable) {
        for (i, r) in rows.iter().enumerate() {
            let expected = match r.kind {
                CloudKind::Full => m.render.full_points,
                CloudKind::Partial => m.render.points_per_view,
            } as usize;
            if r.points.len() != expected {
                report.at(
                    &file,
                    i,
                    format!(
                        "{} cloud of {} (observation {}) has {} points, expected {expected}",
                        r.kind.as_str(),
                        r.object_id,
                        r.observation,
                        r.points.len()
                    ),
                );
            }
            if r.labels.len() != r.points.len() || r.normals.len() != r.points.len() {
                report.at(
                    &file,
                    i,
                    format!(
                        "{} points but {} labels and {} normals",
                        r.points.len(),
                        r.labels.len(),
                        r.normals.len()
                    ),
                );
            }
            match category_by_name(&r.category) {
                Some(cat) => {
                    if let Some(l) = r.labels.iter().find(|l| cat.local_label(**l).is_none()) {
                        report.at(
                            &file,
                            i,
                            format!("point label {l} is not a label of {}", cat.name),
                        );
                    }
                }
                None => report.at(&file, i, format!("unknown category `{}`", r.category)),
            }
            let e = observations
                .entry(r.object_id.clone())
                .or_insert((file.clone(), i, 0));
            e.2 += 1;
        }
    }
    for (id, (file, first, n)) in &observations {
        if *n != views {
            report.at(
                file,
                *first,
                format!("object {id} has {n} observations, expected {views}"),
            );
        }
    }
}

/// grasps against grasp_parts: grasps on the object's parts, `grasps_per_part` per part or
/// fewer with the trial cap recorded. Returns the grasp count per (object, part).
fn check_grasps(
    m: &Manifest,
    batches: &Batches,
    parts_of: &BTreeMap<String, BTreeSet<u8>>,
    report: &mut Report<'_>,
    undecodable: &mut Vec<Violation>,
) -> BTreeMap<(String, u8), usize> {
    let per_part = m.grasp_sample.grasps_per_part as usize;
    let mut grasp_count: BTreeMap<(String, u8), usize> = BTreeMap::new();
    for (file, rows) in rows_of(batches, "grasps", grasps::grasps_from_batch, undecodable) {
        for (i, r) in rows.iter().enumerate() {
            if parts_of
                .get(&r.object_id)
                .is_some_and(|p| !p.contains(&r.part_label))
            {
                report.at(
                    &file,
                    i,
                    format!(
                        "grasp on part {} which {} does not have",
                        r.part_label, r.object_id
                    ),
                );
            }
            *grasp_count
                .entry((r.object_id.clone(), r.part_label))
                .or_default() += 1;
        }
    }
    let have_grasps = batches.contains_key("grasps");
    for (file, rows) in rows_of(
        batches,
        "grasp_parts",
        grasps::grasp_parts_from_batch,
        undecodable,
    ) {
        for (i, r) in rows.iter().enumerate() {
            let n = grasp_count
                .get(&(r.object_id.clone(), r.part_label))
                .copied()
                .unwrap_or(0);
            if have_grasps && n != r.grasps as usize {
                report.at(
                    &file,
                    i,
                    format!(
                        "{} part {}: {} grasps recorded, {n} rows in grasps",
                        r.object_id, r.part_label, r.grasps
                    ),
                );
            }
            if r.grasps as usize > per_part
                || (r.grasps as usize) < per_part && !r.trial_cap_reached
            {
                report.at(
                    &file,
                    i,
                    format!(
                        "{} part {}: {} grasps, expected {per_part} or a recorded trial cap",
                        r.object_id, r.part_label, r.grasps
                    ),
                );
            }
        }
    }
    grasp_count
}

/// grasp_labels: success and failure reason agree, keys are grasps.
fn check_grasp_labels(
    batches: &Batches,
    grasp_count: &BTreeMap<(String, u8), usize>,
    report: &mut Report<'_>,
    undecodable: &mut Vec<Violation>,
) {
    let have_grasps = batches.contains_key("grasps");
    for (file, rows) in rows_of(
        batches,
        "grasp_labels",
        grasp_labels::grasp_labels_from_batch,
        undecodable,
    ) {
        for (i, r) in rows.iter().enumerate() {
            if r.success == r.failure_reason.is_some() {
                report.at(&file, i, "success and failure_reason disagree".into());
            }
            if have_grasps && !grasp_count.contains_key(&(r.object_id.clone(), r.part_label)) {
                report.at(
                    &file,
                    i,
                    format!(
                        "label of a grasp not in grasps: {} part {}",
                        r.object_id, r.part_label
                    ),
                );
            }
        }
    }
}

/// language: every sentence obeys its mode (the generator's own checker).
fn check_language(
    m: &Manifest,
    batches: &Batches,
    report: &mut Report<'_>,
    undecodable: &mut Vec<Violation>,
) -> Result<(), DatasetError> {
    let language_rows = rows_of(
        batches,
        "language",
        language::language_from_batch,
        undecodable,
    );
    if language_rows.is_empty() {
        return Ok(());
    }
    let data = steps::language::load_data(m)?;
    for (file, rows) in &language_rows {
        for (i, r) in rows.iter().enumerate() {
            if let Err(e) = langshape_language::check_row(&data, r) {
                report.at(
                    file,
                    i,
                    format!(
                        "sentence breaks mode {} ({}): {:?}",
                        r.mode, e.problem, r.text
                    ),
                );
            }
        }
    }
    Ok(())
}

/// splits: valid values, every key an (object, part) of `objects`.
fn check_splits(
    batches: &Batches,
    parts_of: &BTreeMap<String, BTreeSet<u8>>,
    report: &mut Report<'_>,
    undecodable: &mut Vec<Violation>,
) {
    for (file, rows) in rows_of(batches, "splits", splits::splits_from_batch, undecodable) {
        for (i, r) in rows.iter().enumerate() {
            for (col, val) in [("part_wise", &r.part_wise), ("object_wise", &r.object_wise)] {
                if !splits::SPLIT_NAMES.contains(&val.as_str()) {
                    report.at(&file, i, format!("{col} is `{val}`, not train/val/test"));
                }
            }
            for val in [&r.compositional_table, &r.compositional_mug]
                .into_iter()
                .flatten()
            {
                if !splits::COMPOSITIONAL_ROLES.contains(&val.as_str()) {
                    report.at(&file, i, format!("compositional role `{val}` is unknown"));
                }
            }
            if !parts_of
                .get(&r.object_id)
                .is_some_and(|p| p.contains(&r.part_label))
            {
                report.at(
                    &file,
                    i,
                    format!(
                        "split key ({}, {}) is not an object part in `objects`",
                        r.object_id, r.part_label
                    ),
                );
            }
        }
    }
}
