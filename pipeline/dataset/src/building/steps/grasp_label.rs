//! Step `grasp_label`: every grasp of `grasps` executed in MuJoCo (close, lift, shake, hold)
//! on the object's convex decomposition, written as the public `grasp_labels` table (label,
//! failure reason, the metrics behind it, the simulated mass, friction and density) with the
//! robust success probability of `[grasp_label.robust] trials` perturbed trials per grasp.
//!
//! Decompositions are cached per object under `DIR/_cache/vhacd/<sha256>.json`, keyed by the
//! mesh bytes and the VHACD parameters, so a trial-parameter change re-runs trials only. The
//! pieces the object's sampled grasps meet are then cut further (`clearance_rounds`, not
//! cached: a few scene compiles). One model is compiled per object and shared by the rayon workers, each with its own `MjData`;
//! every trial resets its state, so labels do not depend on the thread count.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use langshape_geometry::rng::SeedKey;
use langshape_geometry::sample::SurfaceSampler;
use langshape_geometry::{Mesh, Pose, pose_from_row_major};
use langshape_grasp_label::{
    Decomposition, LabelError, LabelParams, Perturbation, RobustOutcome, TrialScene, TwinObject,
    clear_sampled_grasps, decompose,
};
use langshape_schema::grasp_labels::{GraspLabelRecord, grasp_labels_to_batch};
use langshape_schema::grasps::{GraspRecord, grasps_from_batch};
use rayon::prelude::*;

use super::{
    load_labelled_mesh, map_objects, quarantine, read_labelled_objects, read_upstream, table_err,
};
use crate::{BuildContext, DatasetError, StepInput};
use langshape_engine::{ShardResult, Step, TableSpec};

/// The `grasp_label` step: labels every sampled grasp by MuJoCo trials into `grasp_labels`.
pub struct GraspLabel;

/// The step's name, as in markers, fingerprints and `deps`.
pub const NAME: &str = "grasp_label";

/// Bump when the decomposition's output for the same mesh and parameters changes.
const VHACD_CACHE_VERSION: u32 = 3;

impl Step<BuildContext> for GraspLabel {
    fn name(&self) -> &'static str {
        NAME
    }

    fn version(&self) -> u32 {
        // 2: labels from the cache round-trip of a fresh decomposition, the VHACD merge pass,
        // ramped user-gripper closing; folders labelled by version 1 re-run.
        // 3: recorded masses, impratio 100, robust trials.
        // 4: pieces standing out of the mesh are cut (`vhacd.max_protrusion_m`).
        // 5: pieces the sampled grasps' open hands meet are cut (`clearance_rounds`).
        // 6: the default jaw is a 2F-85 (coupled, force-controlled), torsion counted once,
        // jerk-limited moves, held at the centre of mass, the twin's margin (decision 0059).
        6
    }

    fn deps(&self) -> &'static [&'static str] {
        &[super::grasp_sample::NAME]
    }

    fn outputs(&self) -> &'static [TableSpec] {
        &[TableSpec {
            name: "grasp_labels",
            public: true,
        }]
    }

    fn params(&self, ctx: &BuildContext) -> serde_json::Value {
        let m = &ctx.manifest;
        // A user gripper's file content enters the fingerprint, not only its path.
        let user_gripper_sha256 = m.grasp_label.user_gripper.as_ref().map(|u| {
            std::fs::read(&u.mjcf)
                .map(|b| langshape_engine::writer::sha256_hex(&b))
                .unwrap_or_default()
        });
        serde_json::json!({
            "seed": m.build.seed,
            "gripper": m.gripper,
            "grasp_label": m.grasp_label,
            "user_gripper_sha256": user_gripper_sha256,
        })
    }

    fn run(&self, input: &StepInput<'_>) -> Result<ShardResult, DatasetError> {
        let (i, n) = (input.shard.index, input.shard.count);
        let pairs = read_labelled_objects(input)?;
        let grasps = grasps_from_batch(&read_upstream(input, "grasps", true)?)
            .map_err(table_err(input.dir.table("grasps", true, i, n)))?;
        let mut by_object: BTreeMap<&str, Vec<&GraspRecord>> = BTreeMap::new();
        for g in &grasps {
            by_object.entry(g.object_id.as_str()).or_default().push(g);
        }
        let params = &input.ctx.manifest.grasp_label;
        let cache = input.dir.root.join("_cache").join("vhacd");
        let (per_object, quarantined) = map_objects(input, &pairs, |(rec, lab)| {
            let rows = by_object
                .get(rec.object_id.as_str())
                .map(Vec::as_slice)
                .unwrap_or(&[]);
            if rows.is_empty() {
                return Ok(Vec::new());
            }
            let mesh = load_labelled_mesh(input, NAME, rec, lab)?;
            let fail =
                |e: &dyn std::fmt::Display| quarantine(NAME, &rec.object_id, &rec.mesh_path, e);
            let (d, _) = cached_decomposition(&cache, &mesh, params).map_err(|e| fail(&e))?;
            let grasps: Vec<(Pose, f64)> = rows
                .iter()
                .map(|g| (pose_from_row_major(&g.object_from_grasp), g.open_width_m))
                .collect();
            let gripper = &input.ctx.manifest.gripper;
            let (d, scene, _) =
                clear_sampled_grasps(&mesh, d, rec.mass_kg, gripper, params, &grasps)
                    .map_err(|e| fail(&e))?;
            let seed = input.ctx.manifest.build.seed;
            let twin = scene.twin_object(twin_surface(&mesh, seed, &rec.object_id));
            label_grasps(&scene, &twin, rows, params, seed, d.mesh_volume_m3).map_err(|e| fail(&e))
        });
        let objects_done = per_object.len() as u64;
        let rows: Vec<GraspLabelRecord> = per_object.into_iter().flatten().collect();
        let batch = grasp_labels_to_batch(&rows).map_err(table_err(input.dir.table(
            "grasp_labels",
            true,
            i,
            n,
        )))?;
        Ok(ShardResult {
            tables: vec![batch],
            objects_done,
            quarantined,
        })
    }
}

/// The perturbations of one grasp's robust trials, from the grasp's own seed: the same at
/// any thread count, shard count or resume.
fn grasp_perturbations(
    build_seed: u64,
    g: &GraspRecord,
    params: &LabelParams,
) -> Vec<Perturbation> {
    let mut rng = SeedKey {
        build_seed,
        stage: "grasp_label.robust",
        object_id: &g.object_id,
        part: i64::from(g.part_label),
        index: u64::from(g.grasp_index),
    }
    .rng();
    (0..params.robust.trials)
        .map(|_| Perturbation::draw(&mut rng, &params.robust))
        .collect()
}

/// Spacing of the surface points the analytic twin finds the pads' patches among, metres.
const TWIN_SPACING_M: f64 = 0.0015;

/// Points on the object's surface for the twin, about [`TWIN_SPACING_M`] apart (5k to 100k),
/// from the object's own seed.
fn twin_surface(
    mesh: &Mesh,
    build_seed: u64,
    object_id: &str,
) -> Vec<langshape_grasp_label::twin::Point3<f64>> {
    let sampler = SurfaceSampler::new(mesh);
    let n = (sampler.total_area() / (TWIN_SPACING_M * TWIN_SPACING_M)).clamp(5e3, 1e5) as usize;
    let mut rng = SeedKey {
        build_seed,
        stage: "grasp_label.twin",
        object_id,
        part: -1,
        index: 0,
    }
    .rng();
    let mut samples = Vec::with_capacity(n);
    sampler.sample_into(&mut rng, n, &mut samples);
    samples.into_iter().map(|s| s.point).collect()
}

/// Runs every grasp of one object (the nominal trial, then the robust ones, and its twin),
/// one `MjData` and one perturbable model per rayon worker, results in input order.
pub(crate) fn label_grasps(
    scene: &TrialScene,
    twin: &TwinObject,
    rows: &[&GraspRecord],
    params: &LabelParams,
    build_seed: u64,
    mesh_volume_m3: f64,
) -> Result<Vec<GraspLabelRecord>, LabelError> {
    // The density the recorded mass gives the mesh's volume (0 for a volume-less mesh).
    let density_kg_m3 = if mesh_volume_m3 > 0.0 {
        scene.mass_kg / mesh_volume_m3
    } else {
        0.0
    };
    let robust = params.robust.trials > 0;
    let outcomes: Vec<Result<_, LabelError>> = rows
        .par_iter()
        .map_init(
            || {
                let data = scene.make_data();
                let worker = robust.then(|| scene.robust_worker());
                (data, worker)
            },
            |(data, worker), g| {
                let data = data.as_mut().map_err(|e| LabelError::Data(e.to_string()))?;
                let pose = pose_from_row_major(&g.object_from_grasp);
                let nominal = scene.run_trial(data, &pose, g.open_width_m);
                let robust = match worker {
                    Some(w) => {
                        let w = w.as_mut().map_err(|e| LabelError::Data(e.to_string()))?;
                        let perturbations = grasp_perturbations(build_seed, g, params);
                        scene.run_robust(w, &pose, g.open_width_m, &perturbations)?
                    }
                    None => RobustOutcome::default(),
                };
                let verdict = scene.twin(twin, &pose, g.open_width_m);
                Ok((nominal, robust, verdict))
            },
        )
        .collect();
    rows.iter()
        .zip(outcomes)
        .map(|(g, o)| {
            let (o, r, v) = o?;
            Ok(GraspLabelRecord {
                object_id: g.object_id.clone(),
                part_label: g.part_label,
                grasp_index: g.grasp_index,
                success: o.success,
                failure_reason: o.failure.map(|f| f.as_str().to_string()),
                lift_m: o.lift_m,
                slip_m: o.slip_m,
                slip_rad: o.slip_rad,
                grip_force_n: o.grip_force_n,
                finger_contacts: o.finger_contacts,
                closing_width_m: o.closing_width_m,
                drop_time_s: o.drop_time_s,
                sim_time_s: o.sim_time_s,
                sim_steps: o.steps,
                force_closure_mu: g.force_closure_mu,
                mass_kg: scene.mass_kg,
                friction: params.friction,
                density_kg_m3,
                convex_pieces: scene.pieces as u32,
                twin_margin: v.margin,
                twin_limit: v.limit.as_str().to_string(),
                robust_trials: r.trials,
                robust_successes: r.successes,
                robust_success_probability: r.probability(),
            })
        })
        .collect()
}

/// Cache key of a decomposition: the mesh's bytes and the VHACD parameters.
fn decomposition_key(mesh: &Mesh, params: &LabelParams) -> String {
    let mut bytes = Vec::with_capacity(mesh.vertices.len() * 12 + mesh.triangles.len() * 12 + 256);
    bytes.extend_from_slice(format!("vhacd-v{VHACD_CACHE_VERSION}").as_bytes());
    bytes.extend_from_slice(
        serde_json::to_string(&params.vhacd)
            .unwrap_or_default()
            .as_bytes(),
    );
    for v in &mesh.vertices {
        for c in v {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    for t in &mesh.triangles {
        for c in t {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    langshape_engine::writer::sha256_hex(&bytes)
}

/// The object's decomposition from the cache, or computed and cached (atomic write). Returns
/// whether it was computed.
pub fn cached_decomposition(
    cache: &Path,
    mesh: &Mesh,
    params: &LabelParams,
) -> Result<(Decomposition, bool), String> {
    let path: PathBuf = cache.join(format!("{}.json", decomposition_key(mesh, params)));
    if let Ok(bytes) = std::fs::read(&path)
        && let Ok(d) = serde_json::from_slice::<Decomposition>(&bytes)
    {
        return Ok((d, false));
    }
    let d = decompose(mesh, &params.vhacd).map_err(|e| e.to_string())?;
    let json = serde_json::to_vec(&d).map_err(|e| e.to_string())?;
    // The labels use the decomposition as read back from its JSON, as a later (cached) build
    // will: serde_json's float parsing is not exact to the last bit, and a mass one ulp off
    // changed 420 of 5,526 tiny-build trials' metrics between a fresh and a cached build.
    let d: Decomposition = serde_json::from_slice(&json).map_err(|e| e.to_string())?;
    // A failed cache write only costs a recomputation next time.
    if let Err(e) = langshape_engine::writer::commit_bytes(&path, &json) {
        tracing::warn!(
            "could not cache the decomposition at {}: {e}",
            path.display()
        );
    }
    Ok((d, true))
}

#[cfg(test)]
mod tests {
    //! A fresh decomposition and the cached one are bit-identical.
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn fresh_and_cached_decompositions_are_identical() {
        let dir = tempfile::tempdir().unwrap();
        // Odd sizes, so the volumes and vertices are not short decimals.
        let mesh = langshape_geometry::shapes::box_mesh([0.0313, 0.0171, 0.0229]);
        let params = LabelParams::default();
        let (fresh, computed) = cached_decomposition(dir.path(), &mesh, &params).unwrap();
        assert!(computed);
        let (cached, computed) = cached_decomposition(dir.path(), &mesh, &params).unwrap();
        assert!(!computed);
        assert_eq!(fresh, cached);
        assert_eq!(
            fresh.mesh_volume_m3.to_bits(),
            cached.mesh_volume_m3.to_bits()
        );
    }
}
