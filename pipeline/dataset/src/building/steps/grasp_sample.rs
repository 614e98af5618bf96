//! Step `grasp_sample`: 60 antipodal parallel-jaw grasps on each part of every object (only
//! on that part's surface), with quality, trial cost and table reachability per placement,
//! written as the public `grasps` table (MuJoCo label columns left null for `grasp_label`).

use std::collections::BTreeMap;

use arrow::array::{Array, FixedSizeListArray, Float64Array, StringArray, UInt16Array};
use langshape_geometry::{Pose, pose_from_row_major};
use langshape_schema::grasps::{
    GraspPartRecord, GraspRecord, grasp_parts_to_batch, grasps_to_batch,
};
use langshape_schema::tables::TableError;

use super::{load_labelled_mesh, map_objects, quarantine, read_labelled_objects, table_err};
use crate::{BuildContext, DatasetError, StepInput};
use langshape_engine::writer::read_parquet_columns;
use langshape_engine::{ShardResult, Step, TableSpec};

/// The `grasp_sample` step: samples the antipodal grasps of every part into `grasps` and
/// `grasp_parts`.
pub struct GraspSample;

/// The step's name, as in markers, fingerprints and `deps`.
pub const NAME: &str = "grasp_sample";

impl Step<BuildContext> for GraspSample {
    fn name(&self) -> &'static str {
        NAME
    }

    fn version(&self) -> u32 {
        1
    }

    fn deps(&self) -> &'static [&'static str] {
        &[super::label_transfer::NAME, super::render::NAME]
    }

    fn outputs(&self) -> &'static [TableSpec] {
        &[
            TableSpec {
                name: "grasps",
                public: true,
            },
            TableSpec {
                name: "grasp_parts",
                public: true,
            },
        ]
    }

    fn params(&self, ctx: &BuildContext) -> serde_json::Value {
        let m = &ctx.manifest;
        serde_json::json!({
            "seed": m.build.seed,
            "gripper": m.gripper,
            "grasp_sample": m.grasp_sample,
        })
    }

    fn run(&self, input: &StepInput<'_>) -> Result<ShardResult, DatasetError> {
        let (i, n) = (input.shard.index, input.shard.count);
        let pairs = read_labelled_objects(input)?;
        let clouds_path = input.dir.table("clouds", true, i, n);
        let clouds = read_parquet_columns(
            &clouds_path,
            &["object_id", "placement", "world_from_object"],
        )?;
        let placements = placements_by_object(&clouds).map_err(table_err(clouds_path))?;
        let (per_object, quarantined) = map_objects(input, &pairs, |(rec, lab)| {
            let mesh = load_labelled_mesh(input, NAME, rec, lab)?;
            let world_from_object = placements
                .get(rec.object_id.as_str())
                .map(Vec::as_slice)
                .unwrap_or(&[]);
            let parts: Vec<u8> = rec
                .parts
                .iter()
                .filter(|p| p.face_count > 0)
                .map(|p| p.part_label)
                .collect();
            let grasps = langshape_grasp_sample::sample_object_grasps(
                &mesh,
                &lab.face_labels,
                &parts,
                world_from_object,
                &input.ctx.manifest.gripper,
                &input.ctx.manifest.grasp_sample,
                input.ctx.manifest.build.seed,
                &rec.object_id,
            )
            .map_err(|e| quarantine(NAME, &rec.object_id, &rec.mesh_path, e))?;
            let summary: Vec<GraspPartRecord> = grasps
                .iter()
                .map(|p| GraspPartRecord {
                    object_id: rec.object_id.clone(),
                    part_label: p.part_label,
                    grasps: p.grasps.len() as u32,
                    trials: p.trials,
                    trial_cap_reached: p.trial_cap_reached,
                    rejected_no_far_contact: p.rejected.no_far_contact,
                    rejected_other_part: p.rejected.other_part,
                    rejected_too_thick: p.rejected.too_thick,
                    rejected_too_close: p.rejected.too_close,
                    rejected_outside_cone: p.rejected.outside_cone,
                    rejected_no_free_approach: p.rejected.no_free_approach,
                    approaches_colliding: p.rejected.approach_collides,
                    approaches_inside: p.rejected.approach_inside,
                })
                .collect();
            let rows: Vec<GraspRecord> = grasps.into_iter().flat_map(|p| p.grasps).collect();
            Ok((rows, summary))
        });
        let objects_done = per_object.len() as u64;
        let (rows, parts): (Vec<Vec<GraspRecord>>, Vec<Vec<GraspPartRecord>>) =
            per_object.into_iter().unzip();
        let rows: Vec<GraspRecord> = rows.into_iter().flatten().collect();
        let parts: Vec<GraspPartRecord> = parts.into_iter().flatten().collect();
        let batch =
            grasps_to_batch(&rows).map_err(table_err(input.dir.table("grasps", true, i, n)))?;
        let parts_batch = grasp_parts_to_batch(&parts).map_err(table_err(input.dir.table(
            "grasp_parts",
            true,
            i,
            n,
        )))?;
        Ok(ShardResult {
            tables: vec![batch, parts_batch],
            objects_done,
            quarantined,
        })
    }
}

/// Each object's placement poses `world_from_object`, in placement order, from the partial
/// views of `clouds` (every view of a placement carries the same pose).
fn placements_by_object(
    b: &arrow::array::RecordBatch,
) -> Result<BTreeMap<String, Vec<Pose>>, TableError> {
    let column_err = |column, expected| TableError::Column { column, expected };
    let ids = b
        .column_by_name("object_id")
        .and_then(|c| c.as_any().downcast_ref::<StringArray>())
        .ok_or(column_err("object_id", "utf8"))?;
    let placement = b
        .column_by_name("placement")
        .and_then(|c| c.as_any().downcast_ref::<UInt16Array>())
        .ok_or(column_err("placement", "uint16"))?;
    let wfo = b
        .column_by_name("world_from_object")
        .and_then(|c| c.as_any().downcast_ref::<FixedSizeListArray>())
        .ok_or(column_err(
            "world_from_object",
            "fixed_size_list<float64, 16>",
        ))?;
    let mut by: BTreeMap<String, BTreeMap<u16, Pose>> = BTreeMap::new();
    for row in 0..b.num_rows() {
        if placement.is_null(row) || wfo.is_null(row) {
            continue;
        }
        let v = wfo.value(row);
        let v = v.as_any().downcast_ref::<Float64Array>().ok_or(column_err(
            "world_from_object",
            "fixed_size_list<float64, 16>",
        ))?;
        let m: [f64; 16] = v
            .values()
            .as_ref()
            .try_into()
            .map_err(|_| TableError::Value {
                column: "world_from_object",
                row,
                problem: format!("has {} values, expected 16", v.len()),
            })?;
        by.entry(ids.value(row).to_string())
            .or_default()
            .entry(placement.value(row))
            .or_insert_with(|| pose_from_row_major(&m));
    }
    Ok(by
        .into_iter()
        .map(|(k, v)| (k, v.into_values().collect()))
        .collect())
}
