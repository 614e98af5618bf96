//! Step `splits`: the part-wise / object-wise 8:1:1 assignment and the compositional subsets
//! of every (object, part) of `objects`, written as the public `splits` table.
//!
//! Globally consistent without reading other shards: each group (category, part name) is
//! ranked over the whole *catalog* (every source object with every part label of its
//! category), which every rank knows at plan time; a shard writes the rows of its own
//! `objects`. The catalog's ids enter the fingerprint, so adding an object re-ranks all shards.

use langshape_schema::splits::splits_to_batch;
use langshape_schema::tables::objects_from_batch;
use langshape_splits::{Key, Splits};

use super::{read_upstream, table_err};
use crate::catalog::Catalog;
use crate::{BuildContext, DatasetError, StepInput};
use langshape_engine::{Shard, ShardResult, Step, TableSpec};

/// The `splits` step: assigns every (object, part) to the part-wise and object-wise splits into
/// `splits`.
pub struct SplitsStep;

/// The step's name, as in markers, fingerprints and `deps`.
pub const NAME: &str = "splits";

/// The ranking population: every catalog object with all part labels of its category.
fn catalog_splits(catalog: &Catalog, seed: u64) -> Splits {
    let objects: Vec<(&str, &'static langshape_schema::Category)> = catalog
        .objects
        .iter()
        .map(|o| (o.object_id.as_str(), o.category))
        .collect();
    Splits::assign(seed, &langshape_splits::population(&objects))
}

impl Step<BuildContext> for SplitsStep {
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
            name: "splits",
            public: true,
        }]
    }

    fn params(&self, ctx: &BuildContext) -> serde_json::Value {
        let m = &ctx.manifest;
        serde_json::json!({
            "seed": m.build.seed,
            "ratios": langshape_splits::RATIOS,
            "compositional": langshape_splits::COMPOSITIONAL
                .iter()
                .map(|c| serde_json::json!({
                    "column": c.column,
                    "test_category": c.test_category,
                    "test_parts": c.test_parts,
                    "related_categories": c.related_categories,
                    "similar_parts": c.similar_parts,
                }))
                .collect::<Vec<_>>(),
        })
    }

    /// Every shard's split depends on the whole catalog (the ranking groups span shards).
    fn input_digest(&self, ctx: &BuildContext, _shard: &Shard) -> Result<String, DatasetError> {
        let catalog = &ctx.catalog;
        let mut text = String::new();
        for o in &catalog.objects {
            text.push_str(&o.object_id);
            text.push('\t');
            text.push_str(o.category.name);
            text.push('\n');
        }
        Ok(langshape_engine::writer::sha256_hex(text.as_bytes()))
    }

    fn run(&self, input: &StepInput<'_>) -> Result<ShardResult, DatasetError> {
        let (i, n) = (input.shard.index, input.shard.count);
        let objects = objects_from_batch(&read_upstream(input, "objects", true)?)
            .map_err(table_err(input.dir.table("objects", true, i, n)))?;
        let splits = catalog_splits(&input.ctx.catalog, input.ctx.manifest.build.seed);
        let mut rows = Vec::new();
        let mut quarantined = Vec::new();
        for o in &objects {
            let Some(category) = langshape_schema::category_by_name(&o.category) else {
                quarantined.push(super::quarantine(
                    NAME,
                    &o.object_id,
                    &o.mesh_path,
                    format!("unknown category `{}`", o.category),
                ));
                continue;
            };
            let before = rows.len();
            for p in &o.parts {
                let key = Key {
                    object_id: &o.object_id,
                    category,
                    part_label: p.part_label,
                };
                match splits.record(&key) {
                    Some(r) => rows.push(r),
                    None => {
                        rows.truncate(before);
                        quarantined.push(super::quarantine(
                            NAME,
                            &o.object_id,
                            &o.mesh_path,
                            format!(
                                "part label {} is not a label of {} or the object is not in the catalog",
                                p.part_label, o.category
                            ),
                        ));
                        break;
                    }
                }
            }
            input.progress.inc(1);
        }
        let objects_done = (objects.len() - quarantined.len()) as u64;
        let batch =
            splits_to_batch(&rows).map_err(table_err(input.dir.table("splits", true, i, n)))?;
        Ok(ShardResult {
            tables: vec![batch],
            objects_done,
            quarantined,
        })
    }
}
