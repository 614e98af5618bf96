//! Step `label_transfer`: aligns each object's annotation points to its scaled mesh (ICP) and
//! gives every face a part label; writes the public `objects` and `mesh_labels` tables.

use langshape_geometry::frames::matrix_to_row_major;
use langshape_geometry::{Mesh, Similarity};
use langshape_schema::tables::{
    MeshLabelsRecord, mesh_labels_to_batch, objects_from_batch, objects_to_batch,
};
use langshape_schema::{ObjectRecord, PartStats, category_by_name};
use langshape_source::Annotation;

use super::{catalog_index, map_objects, quarantine, read_upstream, table_err};
use crate::{BuildContext, DatasetError, StepInput};
use langshape_engine::{Quarantine, ShardResult, Step, TableSpec};

/// The `label_transfer` step: transfers annotation points to the scaled mesh into `objects` and
/// `mesh_labels`.
pub struct LabelTransfer;

/// The step's name, as in markers, fingerprints and `deps`.
pub const NAME: &str = "label_transfer";

impl Step<BuildContext> for LabelTransfer {
    fn name(&self) -> &'static str {
        NAME
    }

    fn version(&self) -> u32 {
        1
    }

    fn deps(&self) -> &'static [&'static str] {
        &[super::ingest::NAME]
    }

    fn outputs(&self) -> &'static [TableSpec] {
        &[
            TableSpec {
                name: "objects",
                public: true,
            },
            TableSpec {
                name: "mesh_labels",
                public: true,
            },
        ]
    }

    fn params(&self, ctx: &BuildContext) -> serde_json::Value {
        let m = &ctx.manifest;
        serde_json::json!({ "seed": m.build.seed, "label_transfer": m.label_transfer })
    }

    fn run(&self, input: &StepInput<'_>) -> Result<ShardResult, DatasetError> {
        let path = input
            .dir
            .table("ingest", false, input.shard.index, input.shard.count);
        let upstream = read_upstream(input, "ingest", false)?;
        let records = objects_from_batch(&upstream).map_err(table_err(path))?;
        let (rows, quarantined) = map_objects(input, &records, |rec| transfer_one(input, rec));
        let (objects, labels): (Vec<ObjectRecord>, Vec<MeshLabelsRecord>) =
            rows.into_iter().unzip();
        let dir = input.dir;
        let (i, n) = (input.shard.index, input.shard.count);
        Ok(ShardResult {
            tables: vec![
                objects_to_batch(&objects).map_err(table_err(dir.table("objects", true, i, n)))?,
                mesh_labels_to_batch(&labels).map_err(table_err(dir.table(
                    "mesh_labels",
                    true,
                    i,
                    n,
                )))?,
            ],
            objects_done: objects.len() as u64,
            quarantined,
        })
    }
}

/// Loads an ingested object's mesh in the object frame (the source mesh times its scale).
pub(crate) fn load_scaled(
    input: &StepInput<'_>,
    stage: &str,
    rec: &ObjectRecord,
) -> Result<(Mesh, langshape_source::LoadedObject), Quarantine> {
    let idx = catalog_index(input, &rec.object_id).ok_or_else(|| {
        quarantine(
            stage,
            &rec.object_id,
            &rec.mesh_path,
            "object is no longer in the source",
        )
    })?;
    let loaded = input
        .ctx
        .catalog
        .load(idx)
        .map_err(|e| quarantine(stage, &rec.object_id, e.path().display(), &e))?;
    let object_from_source = Similarity::from_scaling(rec.scale);
    Ok((loaded.mesh.transformed(&object_from_source), loaded))
}

fn transfer_one(
    input: &StepInput<'_>,
    rec: &ObjectRecord,
) -> Result<(ObjectRecord, MeshLabelsRecord), Quarantine> {
    let params = &input.ctx.manifest.label_transfer;
    let seed = input.ctx.manifest.build.seed;
    let (mesh, loaded) = load_scaled(input, NAME, rec)?;
    let category = category_by_name(&rec.category)
        .ok_or_else(|| quarantine(NAME, &rec.object_id, &rec.mesh_path, "unknown category"))?;
    let fail = |e: &dyn std::fmt::Display| quarantine(NAME, &rec.object_id, &rec.points_path, e);
    let (face_labels, rmse_m, fitness, object_from_annotation, point_labels, annotation) =
        match &loaded.annotation {
            Annotation::Points { points, labels } => {
                let t = langshape_label_transfer::align_and_transfer(
                    &mesh,
                    points,
                    labels,
                    params,
                    seed,
                    &rec.object_id,
                )
                .map_err(|e| fail(&e))?;
                (
                    t.face_labels.labels,
                    t.alignment.rmse_m,
                    t.alignment.fitness,
                    t.alignment.object_from_annotation_matrix(),
                    labels.clone(),
                    Some(t.face_labels.annotation),
                )
            }
            // Face labels given with the mesh (a mesh folder) are the annotation itself.
            Annotation::FaceLabels(l) => (
                l.clone(),
                0.0,
                1.0,
                Similarity::from_scaling(rec.scale).to_homogeneous(),
                l.clone(),
                None,
            ),
        };
    let part_agreement = |label: u8| -> Option<&langshape_label_transfer::PartAgreement> {
        annotation
            .as_ref()
            .and_then(|a| a.per_part.iter().find(|p| p.label == label))
    };
    let areas = mesh.triangle_areas();
    let parts: Vec<PartStats> = category
        .global_labels()
        .map(|label| {
            let (mut faces, mut area) = (0u32, 0.0f64);
            for (l, a) in face_labels.iter().zip(&areas) {
                if *l == label {
                    faces += 1;
                    area += a;
                }
            }
            PartStats {
                part_label: label,
                part_name: category.part_name(label).unwrap_or("").to_string(),
                face_count: faces,
                area_m2: area,
                annotated_points: point_labels.iter().filter(|l| **l == label).count() as u32,
                annotation_precision: match &annotation {
                    Some(_) => part_agreement(label).and_then(|p| p.precision()),
                    None => (faces > 0).then_some(1.0),
                },
                annotation_recall: match &annotation {
                    Some(_) => part_agreement(label).and_then(|p| p.recall()),
                    None => (faces > 0).then_some(1.0),
                },
            }
        })
        .filter(|p| p.face_count > 0 || p.annotated_points > 0)
        .collect();
    let label_agreement = loaded
        .ground_truth_faces
        .as_ref()
        .map(|gt| langshape_label_transfer::area_agreement(&mesh, &face_labels, gt));
    let lost_parts = annotation.as_ref().map_or_else(Vec::new, |a| {
        a.lost_parts(params.part_support_points, params.min_part_recall)
    });
    if params.quarantine_lost_parts && !lost_parts.is_empty() {
        return Err(quarantine(
            NAME,
            &rec.object_id,
            &rec.points_path,
            lost_parts_reason(&lost_parts, category),
        ));
    }
    let object = ObjectRecord {
        parts,
        icp_rmse_m: rmse_m,
        icp_fitness: fitness,
        object_from_annotation: matrix_to_row_major(&object_from_annotation),
        label_agreement,
        annotation_agreement: annotation.as_ref().map_or(1.0, |a| a.agreement),
        lost_parts,
        ..rec.clone()
    };
    Ok((
        object,
        MeshLabelsRecord {
            object_id: rec.object_id.clone(),
            face_labels,
        },
    ))
}

/// Why an object that lost parts is quarantined: each lost part, by name and label.
fn lost_parts_reason(lost: &[u8], category: &langshape_schema::Category) -> String {
    let names: Vec<String> = lost
        .iter()
        .map(|&l| format!("{} (label {l})", category.part_name(l).unwrap_or("?")))
        .collect();
    format!(
        "label transfer lost annotated part(s) {}: too few of their annotation points lie on faces carrying their label (label_transfer.min_part_recall); check the annotation's alignment, or set label_transfer.quarantine_lost_parts = false to keep the object, flagged",
        names.join(", ")
    )
}
