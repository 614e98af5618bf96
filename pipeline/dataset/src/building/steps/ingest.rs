//! Step `ingest`: reads every object of the shard through the source readers, validates and
//! cleans its mesh, checks its annotation and draws its tabletop scale.

use langshape_geometry::SeedKey;
use langshape_schema::ObjectRecord;
use langshape_schema::tables::objects_to_batch;
use langshape_source::{Annotation, MassRule, ObjectSource, SizeRule, SourceError};
use rayon::prelude::*;

use super::{map_objects, quarantine};
use crate::{BuildContext, DatasetError, StepInput};
use langshape_engine::Shard;
use langshape_engine::{ShardResult, Step, TableSpec, fingerprint};

/// The `ingest` step: reads and validates every object of the shard into the internal `ingest`
/// table.
pub struct Ingest;

/// The step's name, as in markers, fingerprints and `deps`.
pub const NAME: &str = "ingest";

impl Step<BuildContext> for Ingest {
    fn name(&self) -> &'static str {
        NAME
    }

    fn version(&self) -> u32 {
        1
    }

    fn deps(&self) -> &'static [&'static str] {
        &[]
    }

    fn outputs(&self) -> &'static [TableSpec] {
        &[TableSpec {
            name: "ingest",
            public: false,
        }]
    }

    fn params(&self, ctx: &BuildContext) -> serde_json::Value {
        let m = &ctx.manifest;
        serde_json::json!({
            "seed": m.build.seed,
            "source": m.source,
            "scale": m.scale,
            "mass": m.mass,
        })
    }

    /// The contents of every source file of the shard's objects.
    fn input_digest(&self, ctx: &BuildContext, shard: &Shard) -> Result<String, DatasetError> {
        let catalog = &ctx.catalog;
        let per_object: Vec<String> = shard
            .objects
            .par_iter()
            .map(|&i| {
                let o = &catalog.objects[i];
                let mut parts = vec![o.object_id.clone()];
                for p in o.input_files() {
                    parts.push(if p.exists() {
                        fingerprint::of_file(p)?
                    } else {
                        "missing".to_string()
                    });
                }
                Ok(parts.join(":"))
            })
            .collect::<Result<_, DatasetError>>()?;
        Ok(fingerprint::of_json(&serde_json::json!(per_object)))
    }

    fn run(&self, input: &StepInput<'_>) -> Result<ShardResult, DatasetError> {
        let catalog = &input.ctx.catalog;
        let (rows, quarantined) = map_objects(input, &input.shard.objects, |&i| {
            let src = &catalog.objects[i];
            let fail = |e: &SourceError| quarantine(NAME, &src.object_id, e.path().display(), e);
            let loaded = catalog.load(i).map_err(|e| fail(&e))?;
            let stats = loaded.mesh.stats();
            let extent = stats.bbox.extents().into_iter().fold(0.0f64, f64::max);
            if !(extent > 0.0 && extent.is_finite()) {
                return Err(quarantine(
                    NAME,
                    &src.object_id,
                    src.mesh_path.display(),
                    "mesh has zero extent (all vertices coincide)",
                ));
            }
            let (scale, size_quantile) = object_scale(input, src, extent)
                .map_err(|why| quarantine(NAME, &src.object_id, src.mesh_path.display(), why))?;
            let mass_kg = object_mass_kg(input, src, size_quantile)
                .map_err(|why| quarantine(NAME, &src.object_id, src.points_path.display(), why))?;
            let annotated = match &loaded.annotation {
                Annotation::Points { points, .. } => points.len(),
                Annotation::FaceLabels(l) => l.len(),
            };
            if annotated == 0 {
                return Err(quarantine(
                    NAME,
                    &src.object_id,
                    src.points_path.display(),
                    "annotation is empty",
                ));
            }
            let s = |v: [f64; 3]| [v[0] * scale, v[1] * scale, v[2] * scale];
            Ok(ObjectRecord {
                object_id: src.object_id.clone(),
                synset: src.synset.clone(),
                model_id: src.model_id.clone(),
                category: src.category.name.to_string(),
                source_kind: catalog.source_kind.to_string(),
                mesh_path: catalog.relative(&src.mesh_path),
                points_path: catalog.relative(&src.points_path),
                labels_path: src
                    .labels_path
                    .as_ref()
                    .map(|p| catalog.relative(p))
                    .unwrap_or_default(),
                scale,
                num_vertices: stats.num_vertices as u32,
                num_triangles: stats.num_triangles as u32,
                degenerate_faces_removed: loaded.clean.degenerate_removed as u32,
                duplicate_faces_removed: loaded.clean.duplicates_removed as u32,
                surface_area_m2: stats.surface_area * scale * scale,
                bbox_min_m: s(stats.bbox.min),
                bbox_max_m: s(stats.bbox.max),
                parts: Vec::new(),
                icp_rmse_m: 0.0,
                icp_fitness: 0.0,
                object_from_annotation: [0.0; 16],
                label_agreement: None,
                annotation_agreement: 0.0,
                lost_parts: Vec::new(),
                scale_source: src.size.source_name().into(),
                mass_kg,
                mass_source: src.mass.source_name().into(),
            })
        });
        let batch = objects_to_batch(&rows).map_err(|source| DatasetError::Table {
            path: input
                .dir
                .table("ingest", false, input.shard.index, input.shard.count),
            source,
        })?;
        Ok(ShardResult {
            tables: vec![batch],
            objects_done: rows.len() as u64,
            quarantined,
        })
    }
}

/// Longest sides a kept (native or given) size may have: outside, the units are almost
/// certainly wrong (a millimetre scan read as metres) and no gripper could hold it anyway.
const KEPT_SIZE_RANGE_M: [f64; 2] = [0.005, 3.0];

/// The ingest rng of one object: draw 0 is the size's quantile, draw 1 the mass's when the
/// size was not drawn.
fn object_rng(input: &StepInput<'_>, src: &ObjectSource) -> langshape_geometry::rng::Rng {
    SeedKey {
        build_seed: input.ctx.manifest.build.seed,
        stage: NAME,
        object_id: &src.object_id,
        part: -1,
        index: 0,
    }
    .rng()
}

/// Mesh units to metres for one object, by its size rule: a longest side drawn from the
/// category's range (with its quantile in the range), or the mesh's own size (checked against
/// [`KEPT_SIZE_RANGE_M`]).
fn object_scale(
    input: &StepInput<'_>,
    src: &ObjectSource,
    extent: f64,
) -> Result<(f64, Option<f64>), String> {
    let kept = |scale: f64| {
        let longest_m = extent * scale;
        let [lo, hi] = KEPT_SIZE_RANGE_M;
        if (lo..=hi).contains(&longest_m) {
            Ok((scale, None))
        } else {
            Err(format!(
                "kept at its own size the mesh is {longest_m:.4} m long (outside {lo}..{hi} m): give its units with `scale` (0.001 for millimetres) in parts.toml, or draw its size from the category with size = \"category\""
            ))
        }
    };
    match src.size {
        SizeRule::Native => kept(1.0),
        SizeRule::Given(f) => kept(f),
        SizeRule::CategoryRange(range) => {
            let [lo, hi] = range
                .or_else(|| input.ctx.manifest.scale.get(src.category.name))
                .ok_or_else(|| {
                    format!(
                        "category {} has no size range: add it to the manifest's [scale]",
                        src.category.name
                    )
                })?;
            let u = object_rng(input, src).f64();
            Ok(((lo + (hi - lo) * u) / extent, Some(u)))
        }
    }
}

/// The object's mass, kg: the entry's own, or drawn from the category's range at the size's
/// quantile (a bigger object of the category is heavier), or at a draw of its own when the
/// size was kept.
fn object_mass_kg(
    input: &StepInput<'_>,
    src: &ObjectSource,
    size_quantile: Option<f64>,
) -> Result<f64, String> {
    let range = match src.mass {
        MassRule::Given(m) => return Ok(m),
        MassRule::CategoryRange(r) => r.or_else(|| input.ctx.manifest.mass.get(src.category.name)),
    };
    let [lo, hi] = range.ok_or_else(|| {
        format!(
            "category {} has no mass range: add it to the manifest's [mass]",
            src.category.name
        )
    })?;
    let u = size_quantile.unwrap_or_else(|| {
        let mut rng = object_rng(input, src);
        rng.f64();
        rng.f64()
    });
    Ok(lo + (hi - lo) * u)
}
