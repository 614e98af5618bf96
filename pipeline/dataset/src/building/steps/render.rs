//! Step `render`: the 13 observations of every object (full cloud plus 3 placements x 4
//! views by BVH ray casting), written as the public `clouds` table.

use langshape_schema::tables::clouds_to_batch;

use super::{load_labelled_mesh, map_objects, quarantine, read_labelled_objects, table_err};
use crate::{BuildContext, DatasetError, StepInput};
use langshape_engine::{ShardResult, Step, TableSpec};

/// The `render` step: renders every object's observations into `clouds`.
pub struct Render;

/// The step's name, as in markers, fingerprints and `deps`.
pub const NAME: &str = "render";

impl Step<BuildContext> for Render {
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

    fn params(&self, ctx: &BuildContext) -> serde_json::Value {
        let m = &ctx.manifest;
        // The row-group size shapes the shard's bytes, so it enters the fingerprint too.
        serde_json::json!({
            "seed": m.build.seed,
            "render": m.render,
            "cloud_objects_per_row_group": m.output.cloud_objects_per_row_group,
        })
    }

    fn row_group_rows(&self, ctx: &BuildContext) -> Vec<usize> {
        let m = &ctx.manifest;
        let per_object = 1 + (m.render.placements * m.render.views_per_placement) as usize;
        vec![per_object * m.output.cloud_objects_per_row_group as usize]
    }

    fn run(&self, input: &StepInput<'_>) -> Result<ShardResult, DatasetError> {
        let (i, n) = (input.shard.index, input.shard.count);
        let pairs = read_labelled_objects(input)?;
        let (clouds, quarantined) = map_objects(input, &pairs, |(rec, lab)| {
            let mesh = load_labelled_mesh(input, NAME, rec, lab)?;
            langshape_render::render_object(
                &mesh,
                &lab.face_labels,
                &rec.object_id,
                &rec.category,
                input.ctx.manifest.build.seed,
                &input.ctx.manifest.render,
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
