//! Step `render`: the 13 observations of every object (full cloud plus 3 placements x 4
//! views by BVH ray casting), written as the public `clouds` table.

use langshape_schema::tables::{clouds_to_batch, mesh_labels_from_batch, objects_from_batch};

use super::label_transfer::load_scaled;
use super::{map_objects, quarantine, read_upstream, table_err};
use crate::engine::{EngineError, ShardResult, Step, StepInput, TableSpec};
use crate::manifest::Manifest;

pub struct Render;

pub const NAME: &str = "render";

impl Step for Render {
    fn name(&self) -> &'static str {
        NAME
    }

    fn version(&self) -> u32 {
        1
    }

    fn deps(&self) -> &'static [&'static str] {
        &[super::label_transfer::NAME]
    }

    fn outputs(&self) -> &'static [TableSpec] {
        &[TableSpec {
            name: "clouds",
            public: true,
        }]
    }

    fn params(&self, m: &Manifest) -> serde_json::Value {
        serde_json::json!({ "seed": m.build.seed, "render": m.render })
    }

    fn row_group_rows(&self, m: &Manifest) -> Vec<usize> {
        let per_object = 1 + (m.render.placements * m.render.views_per_placement) as usize;
        vec![per_object * m.output.cloud_objects_per_row_group as usize]
    }

    fn run(&self, input: &StepInput<'_>) -> Result<ShardResult, EngineError> {
        let (i, n) = (input.shard.index, input.shard.count);
        let objects = objects_from_batch(&read_upstream(input, "objects", true)?)
            .map_err(table_err(input.dir.table("objects", true, i, n)))?;
        let labels = mesh_labels_from_batch(&read_upstream(input, "mesh_labels", true)?)
            .map_err(table_err(input.dir.table("mesh_labels", true, i, n)))?;
        let pairs: Vec<_> = objects.iter().zip(labels.iter()).collect();
        let (clouds, quarantined) = map_objects(input, &pairs, |(rec, lab)| {
            let (mesh, _) = load_scaled(input, NAME, rec)?;
            if lab.object_id != rec.object_id || lab.face_labels.len() != mesh.triangles.len() {
                return Err(quarantine(
                    NAME,
                    &rec.object_id,
                    &rec.mesh_path,
                    format!(
                        "face labels ({}) do not match the mesh ({} faces); the source changed since label transfer",
                        lab.face_labels.len(),
                        mesh.triangles.len()
                    ),
                ));
            }
            langshape_render::render_object(
                &mesh,
                &lab.face_labels,
                &rec.object_id,
                &rec.category,
                input.manifest.build.seed,
                &input.manifest.render,
            )
            .map_err(|e| quarantine(NAME, &rec.object_id, &rec.mesh_path, e))
        });
        let objects_done = clouds.len() as u64;
        let rows: Vec<_> = clouds.into_iter().flatten().collect();
        let batch =
            clouds_to_batch(&rows).map_err(table_err(input.dir.table("clouds", true, i, n)))?;
        Ok(ShardResult {
            tables: vec![batch],
            objects_done,
            quarantined,
        })
    }
}
