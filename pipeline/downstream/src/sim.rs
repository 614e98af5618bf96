//! Executing detected grasps in MuJoCo: each object's trial scene from the build (mesh, face
//! labels, cached convex decomposition), a view's table under it, the view's frames, seeded
//! streams per instruction and the ORACLE region of a query.

use anyhow::Context;
use anyhow::Result;
use anyhow::bail;
use langshape_geometry::Mesh;
use langshape_geometry::Pose;
use langshape_geometry::Rng;
use langshape_geometry::SeedKey;
use langshape_geometry::gripper::GripperConfig;
use langshape_geometry::pose_from_row_major;
use langshape_grasp_detect::STAGE;
use langshape_grasp_label::Decomposition;
use langshape_grasp_label::LabelParams;
use langshape_grasp_label::PartLookup;
use langshape_grasp_label::TablePlane;
use langshape_grasp_label::TrialScene;
use langshape_grasp_sample::GripperVerdict;
use langshape_schema::CloudKind;
use langshape_schema::CloudRecord;
use langshape_schema::category_by_name;
use rayon::prelude::*;
use sha2::Digest;
use sha2::Sha256;
use std::collections::BTreeMap;
use std::collections::BTreeSet;
use std::path::Path;

/// A view shows the instructed part when at least this many of its points carry its label;
/// views that show it are preferred (the paper grounds parts that the camera sees).
pub(crate) const MIN_VISIBLE_POINTS: usize = 32;

/// A sensor's cloud as a clouds-table row without a view: its points, no labels, no camera,
/// no placement (the file name stands for the object).
pub(crate) fn external_record(path: &Path) -> Result<CloudRecord> {
    let c = crate::ground::read_cloud(path, None)?;
    Ok(CloudRecord {
        object_id: path
            .file_name()
            .map_or_else(|| "cloud".to_owned(), |n| n.to_string_lossy().into_owned()),
        category: String::new(),
        observation: 0,
        kind: CloudKind::Partial,
        placement: None,
        viewpoint: None,
        points: c.points_m,
        normals: Vec::new(),
        labels: Vec::new(),
        face_index: Vec::new(),
        hit_count: 0,
        world_from_object: None,
        world_from_camera: None,
        intrinsics: None,
    })
}

/// A view's sensor position in the object (cloud) frame and its `world_from_object`.
pub(crate) fn view_frames(cloud: &CloudRecord) -> (Option<[f64; 3]>, Option<Pose>) {
    match (cloud.world_from_object, cloud.world_from_camera) {
        (Some(wo), Some(wc)) => {
            let world_from_object = pose_from_row_major(&wo);
            let object_from_camera = world_from_object.inverse() * pose_from_row_major(&wc);
            let t = object_from_camera.translation.vector;
            (Some([t.x, t.y, t.z]), Some(world_from_object))
        }
        _ => (None, None),
    }
}

/// A random stream per (instruction, purpose), independent of thread order.
pub(crate) fn stream(seed: u64, object_id: &str, part: u8, key: &str, purpose: &str) -> Rng {
    let mut h = Sha256::new();
    h.update(key.as_bytes());
    h.update([0u8]);
    h.update(purpose.as_bytes());
    let d = h.finalize();
    let mut b = [0u8; 8];
    b.copy_from_slice(&d[..8]);
    SeedKey {
        build_seed: seed,
        stage: STAGE,
        object_id,
        part: part as i64,
        index: u64::from_le_bytes(b),
    }
    .rng()
}

/// Which points the query's part covers (oracle), and the part's labels and name: the part
/// name of the cloud's category that the query mentions as a whole word (the earliest; a
/// lamp's two `base` labels together).
pub(crate) fn oracle_region(
    cloud: &CloudRecord,
    query: &str,
) -> Result<(Vec<bool>, Vec<u8>, String)> {
    let category = category_by_name(&cloud.category)
        .with_context(|| format!("unknown category `{}` in the cloud row", cloud.category))?;
    let q = query.to_lowercase();
    let words: Vec<(usize, &str)> = q
        .split(|c: char| !c.is_alphanumeric())
        .scan(0usize, |pos, w| {
            let at = *pos;
            *pos += w.len() + 1;
            Some((at, w))
        })
        .filter(|(_, w)| !w.is_empty())
        .collect();
    let mut best: Option<(usize, &str)> = None;
    for name in category.parts {
        if let Some((at, _)) = words.iter().find(|(_, w)| w == name)
            && best.is_none_or(|(b, _)| *at < b)
        {
            best = Some((*at, name));
        }
    }
    let Some((_, name)) = best else {
        bail!(
            "the query names no part of a {} (its parts: {}); mention one, or pass --grounding DIR \
             for a grounding model",
            category.name,
            category.parts.join(", ")
        );
    };
    let labels: Vec<u8> = category
        .global_labels()
        .filter(|&l| category.part_name(l) == Some(name))
        .collect();
    let mask = cloud.labels.iter().map(|l| labels.contains(l)).collect();
    Ok((mask, labels, name.to_string()))
}

/// An object's trial scene and part look-up.
pub(crate) struct ObjectSim {
    pub(crate) scene: TrialScene,
    pub(crate) lookup: PartLookup,
    /// The scaled mesh, for [`ConfigOutcome::mesh_check`] (its face labels are `lookup`'s).
    pub(crate) mesh: Mesh,
    /// For the per-placement scenes with a table.
    decomposition: Decomposition,
    label: LabelParams,
    pub(crate) gripper: GripperConfig,
}

/// Trial scenes of the given objects: the mesh from the build's source, its face labels from
/// `mesh_labels`, the convex decomposition from the build's cache (as the labels used).
pub(crate) fn build_sims(
    dir: &Path,
    objects: &BTreeSet<String>,
) -> Result<BTreeMap<String, ObjectSim>> {
    let data = crate::input::open(dir)?;
    let manifest = data.manifest();
    let meshes = data.meshes()?;
    let recs: BTreeMap<String, langshape_schema::ObjectRecord> = data
        .read_where::<langshape_schema::ObjectRecord>(|r| objects.contains(&r.object_id))?
        .into_iter()
        .map(|r| (r.object_id.clone(), r))
        .collect();
    let labels: BTreeMap<String, Vec<u8>> = data
        .read_where::<langshape_schema::MeshLabelsRecord>(|r| objects.contains(&r.object_id))?
        .into_iter()
        .map(|r| (r.object_id, r.face_labels))
        .collect();
    let ids: Vec<&String> = objects.iter().collect();
    let sims: Vec<Result<(String, ObjectSim)>> = ids
        .par_iter()
        .map(|id| {
            let rec = recs
                .get(*id)
                .with_context(|| format!("{id}: not in the build's objects table"))?;
            let face_labels = labels
                .get(*id)
                .with_context(|| format!("{id}: not in the build's mesh_labels table"))?;
            let mesh = meshes.mesh(rec).map_err(anyhow::Error::msg)?;
            if face_labels.len() != mesh.triangles.len() {
                bail!(
                    "{id}: {} face labels for {} faces; the source changed since the build (rebuild it)",
                    face_labels.len(),
                    mesh.triangles.len()
                );
            }
            let d = meshes
                .decomposition(&mesh)
                .map_err(|e| anyhow::anyhow!("{id}: convex decomposition: {e}"))?;
            let scene = TrialScene::new(&d, rec.mass_kg, &manifest.gripper, &manifest.grasp_label)
                .with_context(|| format!("{id}: MuJoCo scene"))?;
            let lookup = PartLookup::new(&mesh, face_labels)?;
            Ok((
                (*id).clone(),
                ObjectSim {
                    scene,
                    lookup,
                    mesh,
                    decomposition: d,
                    label: manifest.grasp_label.clone(),
                    gripper: manifest.gripper.clone(),
                },
            ))
        })
        .collect();
    sims.into_iter().collect()
}

/// The trial scene of `d` on the table of a view with `world_from_object` (the placement's
/// plane under the object), or without one.
fn compile(
    sim: &ObjectSim,
    d: &Decomposition,
    table: Option<&TablePlane>,
) -> Result<TrialScene, langshape_grasp_label::LabelError> {
    match table {
        Some(t) => TrialScene::on_table(d, sim.scene.mass_kg, &sim.gripper, &sim.label, t),
        None => TrialScene::new(d, sim.scene.mass_kg, &sim.gripper, &sim.label),
    }
}

/// The trial scene of a view with a table (`world_from_object`): the placement's plane under
/// the object; None for a view without one (a full cloud), which keeps the labels' scene.
pub(crate) fn table_scene(
    sim: &ObjectSim,
    world_from_object: Option<&Pose>,
    object_id: &str,
) -> Result<Option<TrialScene>> {
    world_from_object
        .map(|w| {
            compile(
                sim,
                &sim.decomposition,
                Some(&TablePlane::from_world_from_object(w)),
            )
            .with_context(|| format!("{object_id}: MuJoCo scene on the view's table"))
        })
        .transpose()
}

/// The object's scene (on the view's table when `world_from_object` is given) recompiled
/// with the pieces the open hand of `grasp` (object-frame pose, opening) sinks into cut
/// further, as the labels' scenes are cut for their sampled grasps
/// ([`langshape_grasp_label::clear_grasps_with`]); `None` when no cut clears the hand (a
/// genuine collision, or pieces that cannot be cut). For a candidate whose trial reported an
/// initial penetration while the hand is free of the mesh.
pub(crate) fn cleared_scene(
    sim: &ObjectSim,
    world_from_object: Option<&Pose>,
    grasp: (Pose, f64),
    object_id: &str,
) -> Result<Option<TrialScene>> {
    let table = world_from_object.map(TablePlane::from_world_from_object);
    let (_, scene, c) = langshape_grasp_label::clear_grasps_with(
        &sim.mesh,
        sim.decomposition.clone(),
        &sim.label,
        &[grasp],
        &|d| compile(sim, d, table.as_ref()),
    )
    .with_context(|| format!("{object_id}: MuJoCo scene cut for a grasp"))?;
    Ok((c.cuts > 0 && c.grasps_still_met == 0).then_some(scene))
}

/// The view an instruction is detected on: a seeded choice among the views that show the
/// part, else the one that shows most of it.
pub(crate) fn pick_view<'a>(
    views: &'a [CloudRecord],
    object_id: &str,
    part_label: u8,
    key: &str,
    seed: u64,
) -> Option<&'a CloudRecord> {
    let visible = |v: &CloudRecord| v.labels.iter().filter(|&&l| l == part_label).count();
    let showing: Vec<&CloudRecord> = views
        .iter()
        .filter(|v| visible(v) >= MIN_VISIBLE_POINTS)
        .collect();
    if showing.is_empty() {
        return views
            .iter()
            .max_by_key(|v| (visible(v), std::cmp::Reverse(v.observation)));
    }
    let mut rng = stream(seed, object_id, part_label, key, "view");
    Some(showing[rng.below(showing.len() as u64) as usize])
}

pub(crate) struct Exec {
    pub(crate) lifted: bool,
    pub(crate) on_part: bool,
    pub(crate) failure: Option<String>,
    pub(crate) finger_parts: [Option<u8>; 2],
    pub(crate) mesh_check: &'static str,
}

pub(crate) fn verdict_name(v: GripperVerdict) -> &'static str {
    match v {
        GripperVerdict::Free => "free",
        GripperVerdict::Collides => "collides",
        GripperVerdict::Inside => "inside",
    }
}
