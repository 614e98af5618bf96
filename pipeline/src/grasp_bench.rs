//! Part-aware grasp detection on a build's clouds (`langshape grasp`) and the paper's
//! simulation benchmark (`langshape benchmark-grasping`, Table IV): ground the instructed
//! region, sample candidates on the observed cloud (`langshape-grasp-detect`), score and
//! select one, execute it with the dataset's own MuJoCo close-lift-shake trial
//! (`langshape-grasp-label`) and judge part-agnostic and part-specific success.
//!
//! The learned models plug in at [`load_grounder`] (a `train-grounding` checkpoint) and
//! [`load_scorer`] (a `train-scorer` checkpoint); without them the region is an ORACLE (the
//! cloud's ground-truth labels of the instructed part) and "highest-score" ranks by the
//! analytic antipodal quality, and every report says so.
//!
//! Frames: clouds are stored in the object frame, so candidates are object-frame grasps and
//! run in the labelling scene's object frame with its protocol and cached convex
//! decomposition. A view's table (world z = 0 of its `world_from_object`) rejects candidates
//! whose gripper would pass under it, and the trial of a view's grasp has that table too
//! (gravity and the lift along the placement's up): without it, a top-down grasp that
//! squeezes an object towards the table pushes it away through where the table stands.
//! Full clouds have no placement; their trials are the labels' (gravity -y, no table).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use langshape_geometry::gripper::GripperConfig;
use langshape_geometry::{Mesh, Pose, Rng, SeedKey, Similarity, pose_from_row_major};
use langshape_grasp_detect::{
    Candidate, CloudScene, ConfigMetrics, Configuration, DetectParams, GraspScorer,
    InstructionOutcome, QualityScorer, STAGE, Sampler, SamplingArea, Selection, finger_part,
    paper_configurations, relative_increase, select, summarize,
};
use langshape_grasp_label::{Decomposition, LabelParams, PartLookup, TablePlane, TrialScene};
use langshape_grasp_sample::{GraspScene, GripperVerdict};
use langshape_schema::{CloudKind, CloudRecord, category_by_name};
use rayon::prelude::*;
use serde::Serialize;
use sha2::{Digest, Sha256};

use crate::engine::BuildDir;
use crate::engine::executor::read_manifest_copy;
use crate::grounding::{SplitMode, shard_files};
use crate::writer::read_parquet;

/// A view shows the instructed part when at least this many of its points carry its label;
/// views that show it are preferred (the paper grounds parts that the camera sees).
const MIN_VISIBLE_POINTS: usize = 32;

/// A candidate scorer as the CLI uses it: one score per candidate, higher is better.
pub type ScoreFn = dyn Fn(&[[f32; 3]], &[Candidate]) -> Result<Vec<f32>> + Send + Sync;

/// The scorer of "highest-score" selection and its name in reports.
pub struct Scoring {
    pub name: String,
    pub score: Box<ScoreFn>,
    /// The `[grasp_detect]` a detected-examples scorer was trained under: its scores are
    /// fitted to that candidate distribution (`None`: the analytic score, or dataset
    /// examples).
    pub trained_detect: Option<DetectParams>,
}

impl Scoring {
    /// See [`detect_mismatch_note`].
    pub fn detect_mismatch_note(&self, in_use: &DetectParams, source: &str) -> Option<String> {
        detect_mismatch_note(&self.name, self.trained_detect.as_ref(), in_use, source)
    }
}

/// A note when candidates are detected with other `[grasp_detect]` settings (`in_use`, from
/// `source`) than the scorer `name` was trained on (`trained`): its scores were fitted to
/// another candidate distribution.
pub fn detect_mismatch_note(
    name: &str,
    trained: Option<&DetectParams>,
    in_use: &DetectParams,
    source: &str,
) -> Option<String> {
    (trained? != in_use).then(|| {
        format!(
            "note: {name} was trained on candidates detected with other [grasp_detect] settings than {source}'s; detect with the manifest it was trained under to rank the candidates it learned from"
        )
    })
}

/// Wraps any [`GraspScorer`] (the learned scorer implements it at merge).
pub fn scoring_from<S: GraspScorer + Send + Sync + 'static>(s: S) -> Scoring {
    let name = s.name().to_string();
    Scoring {
        name,
        score: Box::new(move |cloud, grasps| s.score(cloud, grasps).map_err(anyhow::Error::from)),
        trained_detect: None,
    }
}

/// The analytic stand-in for the learned scorer.
pub fn quality_scoring() -> Scoring {
    let mut s = scoring_from(QualityScorer);
    s.name = "quality (analytic antipodal score)".into();
    s
}

/// `--scorer DIR`: the learned PointNetGPD-style scorer's checkpoint folder (`train-scorer`),
/// or `quality` for the analytic score. Candidates' `cloud_from_grasp` are in the cloud frame,
/// which is what `Scorer::score` takes.
pub fn load_scorer(dir: &Path) -> Result<Scoring> {
    if dir.as_os_str() == "quality" {
        return Ok(quality_scoring());
    }
    let scorer = crate::scorer::load_scorer(dir)?;
    let trained_detect = scorer.meta().and_then(crate::scorer::recorded_detect);
    Ok(Scoring {
        name: format!("PointNetGPD scorer ({})", dir.display()),
        trained_detect,
        score: Box::new(move |cloud, grasps| {
            let poses: Vec<Pose> = grasps.iter().map(|c| c.cloud_from_grasp).collect();
            Ok(scorer.score(cloud, &poses, 0)?)
        }),
    })
}

/// A region grounder as the CLI uses it: per-point membership of the sentence's region.
pub type GroundFn = dyn Fn(&[[f32; 3]], &str) -> Result<Vec<bool>> + Send + Sync;

/// Where the instructed region comes from.
pub enum Grounding {
    /// The cloud's ground-truth labels of the instructed part: an upper bound, not a model.
    Oracle,
    Model {
        name: String,
        ground: Box<GroundFn>,
    },
}

impl Grounding {
    pub fn describe(&self) -> String {
        match self {
            Self::Oracle => {
                "ORACLE: the cloud's ground-truth labels of the instructed part (no grounding model)"
                    .into()
            }
            Self::Model { name, .. } => name.clone(),
        }
    }
}

/// The grounded region's default cut: the model's own (probability above one half).
pub const DEFAULT_REGION_THRESHOLD: f32 = crate::ground::DEFAULT_THRESHOLD;

/// `--grounding DIR`: a training folder of `langshape train-grounding` (any method; its
/// `best/` epoch); the region is the points whose probability exceeds `threshold`.
/// Instructions run in parallel and the model's sentence cache is mutable, so calls take
/// turns on one loaded model.
pub fn load_grounder(dir: &Path, threshold: f32) -> Result<Grounding> {
    if !(0.0..=1.0).contains(&threshold) {
        bail!(
            "--region-threshold {threshold}: a probability between 0 and 1 (default {DEFAULT_REGION_THRESHOLD})"
        );
    }
    let model = crate::ground::load_model(dir, None)?;
    let name = format!(
        "{} grounding model ({}), region p > {threshold}",
        model.record.method.paper_name(),
        model.dir.display()
    );
    let model = std::sync::Mutex::new(model);
    Ok(Grounding::Model {
        name,
        ground: Box::new(move |cloud, sentence| {
            let mut m = model
                .lock()
                .map_err(|_| anyhow::anyhow!("the grounding model's lock was poisoned"))?;
            let mut g = crate::ground::ground_loaded(&mut m, sentence, cloud, 2026)?;
            g.set_threshold(cloud, threshold);
            Ok(region_or_best_guess(&g.probability, &g.mask))
        }),
    })
}

/// A sensor's cloud as a clouds-table row without a view: its points, no labels, no camera,
/// no placement (the file name stands for the object).
fn external_record(path: &Path) -> Result<CloudRecord> {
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

/// A grounded region smaller than this falls back to the model's most probable points.
const MIN_REGION_POINTS: usize = 32;

/// The thresholded mask, or, when fewer than [`MIN_REGION_POINTS`] pass, the model's best
/// guess: its `max(32, n / 20)` most probable points (ties at the cut included). A detector
/// asked for a part always has somewhere to sample, as a robot would act on its best guess;
/// an empty region would leave the part-grounded rows no candidate at all.
fn region_or_best_guess(probability: &[f32], mask: &[bool]) -> Vec<bool> {
    if mask.iter().filter(|&&m| m).count() >= MIN_REGION_POINTS || probability.is_empty() {
        return mask.to_vec();
    }
    let k = (probability.len() / 20)
        .max(MIN_REGION_POINTS)
        .min(probability.len());
    let mut sorted: Vec<f32> = probability.to_vec();
    sorted.sort_by(|a, b| b.total_cmp(a));
    let cut = sorted[k - 1];
    probability.iter().map(|&p| p >= cut).collect()
}

/// The gripper of the build a file lives in (`DIR/clouds/x.parquet`), else the default.
fn build_gripper(dir: Option<&Path>) -> GripperConfig {
    dir.and_then(|d| read_manifest_copy(&BuildDir::new(d)).ok())
        .map_or_else(GripperConfig::default, |m| m.gripper)
}

/// The `[grasp_detect]` to sample with, and where it came from (for
/// [`detect_mismatch_note`]): `--detect MANIFEST`'s, else the build's recorded one, else
/// (outside a build, or a build without one) the defaults.
pub fn detect_in_use(
    detect_manifest: Option<&Path>,
    build: Option<&Path>,
) -> Result<(DetectParams, &'static str)> {
    if let Some(path) = detect_manifest {
        let m = crate::manifest::Manifest::load(path)
            .with_context(|| format!("--detect {}", path.display()))?;
        return Ok((m.grasp_detect, "--detect"));
    }
    Ok(
        match build.and_then(|d| read_manifest_copy(&BuildDir::new(d)).ok()) {
            Some(m) => (m.grasp_detect, "the build"),
            None => (DetectParams::default(), "the defaults"),
        },
    )
}

/// A view's sensor position in the object (cloud) frame and its `world_from_object`.
fn view_frames(cloud: &CloudRecord) -> (Option<[f64; 3]>, Option<Pose>) {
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
fn stream(seed: u64, object_id: &str, part: u8, key: &str, purpose: &str) -> Rng {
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
fn oracle_region(cloud: &CloudRecord, query: &str) -> Result<(Vec<bool>, Vec<u8>, String)> {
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

/// What `langshape grasp` was asked.
#[derive(Debug, Clone)]
pub struct GraspRequest {
    pub cloud: PathBuf,
    pub row: usize,
    pub query: Option<String>,
    pub grounding: Option<PathBuf>,
    /// See [`load_grounder`].
    pub region_threshold: f32,
    pub scorer: Option<PathBuf>,
    pub preview: Option<PathBuf>,
    pub seed: u64,
    /// A manifest whose `[grasp_detect]` replaces the build's (a build's clouds) or the
    /// defaults (a PLY / NPY file): the settings a scorer was trained under.
    pub detect_manifest: Option<PathBuf>,
    /// Overrides the `[grasp_detect]` sampler in use.
    pub sampler: Option<Sampler>,
    /// The sensor's position in the cloud's frame (normals face it, approaches come from
    /// it); default: a clouds row's camera, else normals face away from the centroid.
    pub viewpoint_m: Option<[f64; 3]>,
}

/// The chosen grasp, in the cloud frame.
#[derive(Debug, Clone, Serialize)]
pub struct ChosenGrasp {
    pub cloud_from_grasp: [f64; 16],
    pub position_m: [f64; 3],
    pub approach: [f64; 3],
    pub closing: [f64; 3],
    pub width_m: f64,
    pub open_width_m: f64,
    pub contact_a_m: [f64; 3],
    pub contact_b_m: [f64; 3],
    /// `None` with random selection.
    pub score: Option<f32>,
}

impl ChosenGrasp {
    fn of(c: &Candidate, score: Option<f32>) -> Self {
        let t = c.cloud_from_grasp.translation.vector;
        let x = c.cloud_from_grasp.rotation * nalgebra::Vector3::x();
        let y = c.closing_axis();
        Self {
            cloud_from_grasp: c.cloud_from_grasp_row_major(),
            position_m: [t.x, t.y, t.z],
            approach: [x.x, x.y, x.z],
            closing: [y.x, y.y, y.z],
            width_m: c.width_m,
            open_width_m: c.open_width_m,
            contact_a_m: c.contact_a_m,
            contact_b_m: c.contact_b_m,
            score,
        }
    }
}

/// What `langshape grasp` found.
#[derive(Debug, Clone, Serialize)]
pub struct GraspReport {
    pub object_id: String,
    pub observation: u16,
    pub points: usize,
    /// What the region is ("global" without a query).
    pub region: String,
    pub region_points: usize,
    /// "Random-grasp" or the scorer's name.
    pub selection: String,
    pub trials: u32,
    pub candidates: usize,
    pub cap_reached: bool,
    /// Why the other trials were turned down.
    pub rejected: langshape_grasp_detect::Rejections,
    /// The `[grasp_detect]` settings the candidates were sampled with.
    pub detect: DetectParams,
    pub best: Option<ChosenGrasp>,
    /// The cloud is a build's clouds row (object frame), not a PLY / NPY file.
    pub build_cloud: bool,
}

/// `langshape grasp`: detection on one cloud: a row of a build's `clouds` table (its view's
/// camera and table known), or a PLY / NPY file (a sensor's cloud: `viewpoint_m` if given,
/// no table, no ground truth, so a query needs `--grounding`).
pub fn grasp(req: &GraspRequest) -> Result<GraspReport> {
    let is_table = req
        .cloud
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("parquet"));
    let (cloud, build_dir) = if is_table {
        let batch = read_parquet(&req.cloud)?;
        let rows = langshape_schema::tables::clouds_from_batch(&batch)
            .with_context(|| format!("{}: not a clouds table", req.cloud.display()))?;
        let n_rows = rows.len();
        let cloud = rows.into_iter().nth(req.row).with_context(|| {
            format!(
                "{}: --row {} is out of range (the file has {n_rows} rows, 0..{})",
                req.cloud.display(),
                req.row,
                n_rows.saturating_sub(1)
            )
        })?;
        let dir = req
            .cloud
            .parent()
            .and_then(Path::parent)
            .map(Path::to_path_buf);
        (cloud, dir)
    } else {
        if req.row != 0 {
            bail!(
                "{}: --row picks a row of a build's clouds table; a PLY / NPY file is one cloud (drop --row)",
                req.cloud.display()
            );
        }
        if req.query.is_some() && req.grounding.is_none() {
            bail!(
                "{}: a PLY / NPY cloud has no ground-truth labels for the ORACLE region; pass --grounding DIR (a train-grounding model) with --query",
                req.cloud.display()
            );
        }
        if req.preview.is_some() {
            bail!(
                "{}: --preview draws a build's clouds (category, camera); write --json and view the grasp elsewhere",
                req.cloud.display()
            );
        }
        (external_record(&req.cloud)?, None)
    };
    let gripper = build_gripper(build_dir.as_deref());
    let (mut params, source) = detect_in_use(req.detect_manifest.as_deref(), build_dir.as_deref())?;
    if let Some(s) = req.sampler {
        params.sampler = s;
    }
    let (viewpoint, world_from_object) = match req.viewpoint_m {
        Some(v) => (Some(v), view_frames(&cloud).1),
        None => view_frames(&cloud),
    };
    let scene = CloudScene::new(&cloud.points, &params, viewpoint)
        .with_context(|| format!("{} row {}", req.cloud.display(), req.row))?;
    let (region, region_text, part_labels) = match (&req.query, &req.grounding) {
        (None, _) => (
            None,
            "global (no --query: the whole cloud)".to_string(),
            vec![],
        ),
        (Some(q), Some(dir)) => {
            let g = load_grounder(dir, req.region_threshold)?;
            let Grounding::Model { ground, name } = g else {
                bail!("--grounding {}: not a grounding model", dir.display());
            };
            let mask = ground(&cloud.points, q)?;
            (Some(mask), format!("grounded by {name}"), vec![])
        }
        (Some(q), None) => {
            let (mask, labels, name) = oracle_region(&cloud, q)?;
            (
                Some(mask),
                format!(
                    "ORACLE: ground-truth labels of part `{name}` (label {labels:?}); not a \
                     grounding model (pass --grounding DIR)"
                ),
                labels,
            )
        }
    };
    let mut rng = stream(
        req.seed,
        &cloud.object_id,
        0,
        &format!(
            "{}#{}",
            cloud.observation,
            req.query.as_deref().unwrap_or("")
        ),
        "detect",
    );
    let det = scene.detect(
        region.as_deref(),
        &gripper,
        &params,
        world_from_object.as_ref(),
        &mut rng,
    )?;
    let scoring = req.scorer.as_deref().map(load_scorer).transpose()?;
    if let Some(note) = scoring
        .as_ref()
        .and_then(|s| s.detect_mismatch_note(&params, source))
    {
        eprintln!("{note}");
    }
    let (selection, pick, score) = match &scoring {
        None => {
            let i = select(det.candidates.len(), &[], Selection::Random, &mut rng);
            (
                "Random-grasp (random candidate, no scorer)".to_string(),
                i,
                None,
            )
        }
        Some(s) => {
            let scores = (s.score)(&cloud.points, &det.candidates)?;
            let i = select(
                det.candidates.len(),
                &scores,
                Selection::HighestScore,
                &mut rng,
            );
            (
                format!("highest score of {}", s.name),
                i,
                i.and_then(|i| scores.get(i).copied()),
            )
        }
    };
    let best = pick.map(|i| ChosenGrasp::of(&det.candidates[i], score));
    if let (Some(path), Some(b)) = (&req.preview, pick) {
        write_preview(
            path,
            &cloud,
            &det.candidates[b],
            &gripper,
            req.query.as_deref(),
            &part_labels,
            world_from_object,
        )?;
    }
    Ok(GraspReport {
        object_id: cloud.object_id.clone(),
        observation: cloud.observation,
        points: cloud.points.len(),
        region_points: region
            .as_ref()
            .map_or(cloud.points.len(), |m| m.iter().filter(|&&b| b).count()),
        region: region_text,
        selection,
        trials: det.trials,
        candidates: det.candidates.len(),
        cap_reached: det.cap_reached,
        rejected: det.rejected,
        detect: params,
        best,
        build_cloud: is_table,
    })
}

fn write_preview(
    path: &Path,
    cloud: &CloudRecord,
    c: &Candidate,
    gripper: &GripperConfig,
    query: Option<&str>,
    part_labels: &[u8],
    world_from_object: Option<Pose>,
) -> Result<()> {
    use langshape_preview::{
        Camera, Caption, GraspGlyph, GraspTotals, LegendPart, Outcome, Scene, Style,
    };
    let category = category_by_name(&cloud.category)
        .with_context(|| format!("unknown category `{}`", cloud.category))?;
    let camera = match (
        &cloud.world_from_object,
        &cloud.world_from_camera,
        &cloud.intrinsics,
    ) {
        (Some(wo), Some(wc), Some(k)) => crate::preview::recorded_camera(wo, wc, k),
        _ => {
            let (min, max) = crate::preview::bbox(&cloud.points);
            Camera::three_quarter(min, max)
        }
    };
    let present: BTreeSet<u8> = cloud.labels.iter().copied().collect();
    let parts = category
        .global_labels()
        .filter(|l| present.contains(l))
        .map(|label| LegendPart {
            label,
            name: category.part_name(label).unwrap_or("?").to_string(),
        })
        .collect();
    let scene = Scene {
        title: format!("{}  {}", category.name, cloud.object_id),
        subtitle: format!(
            "observation {}: detected grasp, width {:.1} mm",
            cloud.observation,
            c.width_m * 1000.0
        ),
        points_object_m: &cloud.points,
        normals_object: &cloud.normals,
        labels: &cloud.labels,
        camera,
        world_from_object,
        parts,
        grasps: vec![GraspGlyph {
            object_from_grasp: c.cloud_from_grasp,
            open_width_m: c.open_width_m,
            outcome: Outcome::Unlabelled,
        }],
        grasp_totals: GraspTotals {
            unlabelled: 1,
            ..GraspTotals::default()
        },
        grasp_note: "the selected candidate (not simulated)".into(),
        gripper: gripper.clone(),
        caption: query.map(|q| Caption {
            heading: "query".into(),
            text: q.to_string(),
            part_label: part_labels.first().copied(),
        }),
    };
    let png = langshape_preview::render_png(&scene, &Style::default())?;
    crate::preview::write_png(path, &png)?;
    Ok(())
}

/// Print the grasp report.
pub fn print_grasp(r: &GraspReport) {
    crate::outln!(
        "cloud: {} observation {} ({} points)",
        r.object_id,
        r.observation,
        r.points
    );
    crate::outln!("region: {} ({} points)", r.region, r.region_points);
    crate::outln!(
        "sampling: {} trials, {} candidates{}",
        r.trials,
        r.candidates,
        if r.cap_reached {
            " (trial cap reached)"
        } else {
            ""
        }
    );
    let j = &r.rejected;
    // Only the counters the sampler can raise, so a line reads as that sampler's.
    let reasons = [
        ("no far contact", j.no_far_contact),
        ("far contact outside region", j.far_outside_region),
        ("outside cone", j.outside_cone),
        ("too few points between the pads", j.sparse_closing_region),
        ("contact outside region", j.contact_outside_region),
        ("too wide", j.too_wide),
        ("no free approach", j.no_free_approach),
        ("poses colliding", j.approach_collides),
        ("poses below the table", j.approach_below_table),
        ("poses in the view's hidden slab", j.approach_hidden),
    ];
    let listed: Vec<String> = reasons
        .iter()
        .filter(|(_, n)| *n > 0)
        .map(|(what, n)| format!("{what} {n}"))
        .collect();
    crate::outln!(
        "  rejected: {}",
        if listed.is_empty() {
            "none".to_owned()
        } else {
            listed.join(", ")
        }
    );
    crate::outln!("selection: {}", r.selection);
    match &r.best {
        None => crate::outln!("no grasp candidate found"),
        Some(b) => {
            let v = |a: &[f64; 3]| format!("[{:.4}, {:.4}, {:.4}]", a[0], a[1], a[2]);
            crate::outln!(
                "best grasp ({}, metres):",
                if r.build_cloud {
                    "cloud frame = object frame"
                } else {
                    "the cloud's frame"
                }
            );
            crate::outln!("  position_m {}", v(&b.position_m));
            crate::outln!(
                "  approach (x) {}  closing (y) {}",
                v(&b.approach),
                v(&b.closing)
            );
            crate::outln!(
                "  width_m {:.4}  open_width_m {:.4}  score {}",
                b.width_m,
                b.open_width_m,
                b.score
                    .map_or("- (random)".to_string(), |s| format!("{s:.4}"))
            );
            let m: Vec<String> = b
                .cloud_from_grasp
                .iter()
                .map(|x| format!("{x:.5}"))
                .collect();
            crate::outln!("  cloud_from_grasp (row-major 4x4) [{}]", m.join(", "));
        }
    }
}

/// Which observations the benchmark detects on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Observation {
    /// One of the object's partial views (the paper's single-camera setting).
    Partial,
    /// The 10,000-point full cloud (both sides of every part visible).
    Full,
    /// The chosen partial view merged with the other views of its placement (the object on
    /// the table seen from every camera around it), each point's normal facing its camera.
    Placement,
}

impl Observation {
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Partial => "partial",
            Self::Full => "full",
            Self::Placement => "placement",
        }
    }
}

impl std::str::FromStr for Observation {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "partial" => Ok(Self::Partial),
            "full" => Ok(Self::Full),
            "placement" => Ok(Self::Placement),
            o => bail!("observation `{o}`: expected partial, full or placement"),
        }
    }
}

/// What `langshape benchmark-grasping` runs.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    pub dir: PathBuf,
    pub split_mode: SplitMode,
    /// train, val or test (the paper: test).
    pub split: String,
    /// Language mode of the rows without one_best_part (the paper: part_object_fragment).
    pub mode: String,
    /// At most this many instructions per instruction set (seeded order).
    pub max_instructions: Option<usize>,
    pub observation: Observation,
    pub grounding: Option<PathBuf>,
    /// See [`load_grounder`].
    pub region_threshold: f32,
    pub scorer: Option<PathBuf>,
    /// Default: the build's seed.
    pub seed: Option<u64>,
    /// The manifest's `[grasp_detect]`.
    pub detect: DetectParams,
    /// Trials of a view's grasps have the view's table (the default); false: the labels'
    /// table-less scene.
    pub sim_table: bool,
}

/// The paper's figures of one row (Table IV).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PaperRow {
    pub part_agnostic_success: f64,
    pub part_specific_success: f64,
    pub trial_cost: Option<f64>,
}

fn paper_row(split: SplitMode, row: usize) -> Option<PaperRow> {
    let p = |a, s, t| PaperRow {
        part_agnostic_success: a,
        part_specific_success: s,
        trial_cost: t,
    };
    let part_wise = [
        p(0.819, 0.685, None),
        p(0.633, 0.534, None),
        p(0.648, 0.540, None),
        p(0.851, 0.706, Some(28.520)),
        p(0.827, 0.341, None),
        p(0.634, 0.254, None),
        p(0.846, 0.398, Some(33.799)),
    ];
    let object_wise = [
        p(0.837, 0.701, None),
        p(0.660, 0.555, None),
        p(0.665, 0.575, None),
        p(0.859, 0.737, Some(30.136)),
        p(0.842, 0.338, None),
        p(0.647, 0.265, None),
        p(0.846, 0.428, Some(35.990)),
    ];
    match split {
        SplitMode::PartWise => part_wise.get(row).copied(),
        SplitMode::ObjectWise => object_wise.get(row).copied(),
    }
}

/// One row of the benchmark table.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    #[serde(flatten)]
    pub config: Configuration,
    pub metrics: ConfigMetrics,
    /// Highest-score minus random on the same sampling area and instruction set (shared by
    /// both rows of the pair); `None` without a partner row.
    pub relative_increase_part_agnostic: Option<f64>,
    pub relative_increase_part_specific: Option<f64>,
    pub paper: Option<PaperRow>,
}

/// One executed (or missing) grasp of one instruction under one configuration.
#[derive(Debug, Clone, Serialize)]
pub struct ConfigOutcome {
    /// Index into [`BenchReport::rows`].
    pub row: usize,
    #[serde(flatten)]
    pub outcome: InstructionOutcome,
    pub chosen: Option<usize>,
    pub failure: Option<String>,
    /// The part each finger touched when the fingers closed (majority of its contacts).
    pub finger_parts: [Option<u8>; 2],
    /// The hand at the grasp pose, fingers open, against the object's true mesh (`free`,
    /// `collides` or `inside`; none when nothing ran). An `initial_penetration` with a free
    /// hand comes from the trial's convex decomposition, one that collides from geometry
    /// the view did not show.
    pub mesh_check: Option<&'static str>,
}

/// One instruction of the benchmark.
#[derive(Debug, Clone, Serialize)]
pub struct InstructionReport {
    pub object_id: String,
    /// The category's manifest name (`mug`, the language row's), so a reader of the JSON
    /// needs no synset table.
    pub category: String,
    pub part_label: u8,
    pub part_name: String,
    pub sentence_id: String,
    pub mode: String,
    pub observation: u16,
    pub region_points: usize,
    /// Region points on the instructed part by the view's labels (the region's precision is
    /// this over `region_points`).
    pub region_on_part: usize,
    pub outcomes: Vec<ConfigOutcome>,
}

/// The benchmark's result (deterministic for the build and seed: no timings, no paths).
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub dataset_fingerprint: String,
    pub split_mode: String,
    pub split: String,
    pub language_mode: String,
    pub observation: Observation,
    pub grounding: String,
    pub scorer: String,
    pub seed: u64,
    pub detect: DetectParams,
    /// Instructions without / with one_best_part.
    pub instructions_mode: usize,
    pub instructions_one_best_part: usize,
    pub notes: Vec<String>,
    pub rows: Vec<BenchRow>,
    pub instructions: Vec<InstructionReport>,
}

#[derive(Debug, Clone)]
struct Instruction {
    object_id: String,
    category: String,
    part_label: u8,
    part_name: String,
    sentence_id: String,
    mode: String,
    text: String,
    one_best_part: bool,
}

/// An object's trial scene and part look-up.
struct ObjectSim {
    scene: TrialScene,
    lookup: PartLookup,
    /// The scaled mesh, for [`ConfigOutcome::mesh_check`] (its face labels are `lookup`'s).
    mesh: Mesh,
    /// For the per-placement scenes with a table.
    decomposition: Decomposition,
    label: LabelParams,
    gripper: GripperConfig,
}

/// The instructions of one split: the mode's sentences and the one_best_part sentences of
/// the split's (object, part) keys, each set in a seeded order and capped.
fn read_instructions(opts: &BenchOptions, seed: u64) -> Result<(Vec<Instruction>, usize, usize)> {
    let keys = crate::scorer::split_keys(&opts.dir, opts.split_mode, &opts.split)?;
    let mut sets: [Vec<(u64, Instruction)>; 2] = [Vec::new(), Vec::new()];
    for f in shard_files(&opts.dir, "language")? {
        let rows = langshape_schema::language::language_from_batch(&read_parquet(&f)?)
            .with_context(|| f.display().to_string())?;
        for r in rows {
            if !keys.contains(&(r.object_id.clone(), r.part_label)) {
                continue;
            }
            let best = r.mode == "one_best_part";
            if !best && r.mode != opts.mode {
                continue;
            }
            let order =
                stream(seed, &r.object_id, r.part_label, &r.sentence_id, "order").next_u64();
            sets[usize::from(best)].push((
                order,
                Instruction {
                    object_id: r.object_id,
                    category: r.category,
                    part_label: r.part_label,
                    part_name: r.part_name,
                    sentence_id: r.sentence_id,
                    mode: r.mode,
                    text: r.text,
                    one_best_part: best,
                },
            ));
        }
    }
    let mut out = Vec::new();
    let mut counts = [0usize; 2];
    for (k, set) in sets.iter_mut().enumerate() {
        set.sort_by(|a, b| (a.0, &a.1.sentence_id).cmp(&(b.0, &b.1.sentence_id)));
        let cap = opts.max_instructions.unwrap_or(usize::MAX);
        counts[k] = set.len().min(cap);
        out.extend(set.drain(..).take(cap).map(|(_, i)| i));
    }
    Ok((out, counts[0], counts[1]))
}

/// The clouds of the given objects, by object, in observation order.
fn read_clouds(
    dir: &Path,
    objects: &BTreeSet<String>,
    observation: Observation,
) -> Result<BTreeMap<String, Vec<CloudRecord>>> {
    let mut out: BTreeMap<String, Vec<CloudRecord>> = BTreeMap::new();
    for f in shard_files(dir, "clouds")? {
        let rows = langshape_schema::tables::clouds_from_batch(&read_parquet(&f)?)
            .with_context(|| f.display().to_string())?;
        for r in rows {
            let keep = match observation {
                Observation::Partial | Observation::Placement => r.kind == CloudKind::Partial,
                Observation::Full => r.kind == CloudKind::Full,
            };
            if keep && objects.contains(&r.object_id) {
                out.entry(r.object_id.clone()).or_default().push(r);
            }
        }
    }
    for v in out.values_mut() {
        v.sort_by_key(|c| c.observation);
    }
    Ok(out)
}

/// Trial scenes of the given objects: the mesh from the build's source, its face labels from
/// `mesh_labels`, the convex decomposition from the build's cache (as the labels used).
fn build_sims(dir: &Path, objects: &BTreeSet<String>) -> Result<BTreeMap<String, ObjectSim>> {
    let bdir = BuildDir::new(dir);
    let manifest = read_manifest_copy(&bdir)?;
    let catalog = crate::catalog::Catalog::prepare(&manifest, &bdir)?;
    let mut recs = BTreeMap::new();
    for f in shard_files(dir, "objects")? {
        for r in langshape_schema::tables::objects_from_batch(&read_parquet(&f)?)
            .with_context(|| f.display().to_string())?
        {
            if objects.contains(&r.object_id) {
                recs.insert(r.object_id.clone(), r);
            }
        }
    }
    let mut labels = BTreeMap::new();
    for f in shard_files(dir, "mesh_labels")? {
        for r in langshape_schema::tables::mesh_labels_from_batch(&read_parquet(&f)?)
            .with_context(|| f.display().to_string())?
        {
            if objects.contains(&r.object_id) {
                labels.insert(r.object_id.clone(), r.face_labels);
            }
        }
    }
    let cache = dir.join("_cache").join("vhacd");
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
            let idx = catalog
                .objects
                .binary_search_by(|o| o.object_id.as_str().cmp(id.as_str()))
                .ok()
                .with_context(|| format!("{id}: no longer in the build's source"))?;
            let loaded = catalog.load(idx).with_context(|| format!("{id}: loading its mesh"))?;
            let mesh = loaded.mesh.transformed(&Similarity::from_scaling(rec.scale));
            if face_labels.len() != mesh.triangles.len() {
                bail!(
                    "{id}: {} face labels for {} faces; the source changed since the build (rebuild it)",
                    face_labels.len(),
                    mesh.triangles.len()
                );
            }
            let (d, _) = crate::steps::grasp_label::cached_decomposition(
                &cache,
                &mesh,
                &manifest.grasp_label,
            )
            .map_err(|e| anyhow::anyhow!("{id}: convex decomposition: {e}"))?;
            let scene = TrialScene::new(&d, &manifest.gripper, &manifest.grasp_label)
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

/// The trial scene of a view with a table (`world_from_object`): the placement's plane under
/// the object; None for a view without one (a full cloud), which keeps the labels' scene.
fn table_scene(
    sim: &ObjectSim,
    world_from_object: Option<&Pose>,
    object_id: &str,
) -> Result<Option<TrialScene>> {
    world_from_object
        .map(|w| {
            TrialScene::on_table(
                &sim.decomposition,
                &sim.gripper,
                &sim.label,
                &TablePlane::from_world_from_object(w),
            )
            .with_context(|| format!("{object_id}: MuJoCo scene on the view's table"))
        })
        .transpose()
}

/// The view an instruction is detected on: a seeded choice among the views that show the
/// part, else the one that shows most of it.
fn pick_view<'a>(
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

struct Exec {
    lifted: bool,
    on_part: bool,
    failure: Option<String>,
    finger_parts: [Option<u8>; 2],
    mesh_check: &'static str,
}

fn verdict_name(v: GripperVerdict) -> &'static str {
    match v {
        GripperVerdict::Free => "free",
        GripperVerdict::Collides => "collides",
        GripperVerdict::Inside => "inside",
    }
}

#[allow(clippy::too_many_arguments)]
fn run_instruction(
    ins: &Instruction,
    views: &[CloudRecord],
    sim: &ObjectSim,
    mesh_scene: &GraspScene<'_>,
    rows: &[(usize, Configuration)],
    grounding: &Grounding,
    scoring: &Scoring,
    params: &DetectParams,
    gripper: &GripperConfig,
    seed: u64,
    observation: Observation,
    sim_table: bool,
) -> Result<InstructionReport> {
    let view = pick_view(
        views,
        &ins.object_id,
        ins.part_label,
        &ins.sentence_id,
        seed,
    )
    .with_context(|| format!("{}: no observation to detect on", ins.object_id))?;
    let (viewpoint, world_from_object) = view_frames(view);
    let group: Vec<&CloudRecord> = match observation {
        Observation::Placement => views
            .iter()
            .filter(|v| v.placement == view.placement)
            .collect(),
        _ => vec![view],
    };
    let points: Vec<[f32; 3]> = group
        .iter()
        .flat_map(|v| v.points.iter().copied())
        .collect();
    let labels: Vec<u8> = group
        .iter()
        .flat_map(|v| v.labels.iter().copied())
        .collect();
    let eyes: Option<Vec<[f64; 3]>> = group
        .iter()
        .flat_map(|v| std::iter::repeat_n(view_frames(v).0, v.points.len()))
        .collect();
    let cloud = match (&eyes, group.len()) {
        (Some(eyes), n) if n > 1 => CloudScene::multi_view(&points, params, eyes),
        _ => CloudScene::new(&points, params, viewpoint),
    }
    .with_context(|| format!("{} observation {}", ins.object_id, view.observation))?;
    let region: Vec<bool> = match grounding {
        Grounding::Oracle => labels.iter().map(|&l| l == ins.part_label).collect(),
        Grounding::Model { ground, .. } => ground(&points, &ins.text)?,
    };
    let table_scene = if sim_table {
        table_scene(sim, world_from_object.as_ref(), &ins.object_id)?
    } else {
        None
    };
    let scene = table_scene.as_ref().unwrap_or(&sim.scene);
    let mut data = scene
        .make_data()
        .with_context(|| format!("{}: MuJoCo data", ins.object_id))?;
    let mut outcomes = Vec::new();
    for area in [SamplingArea::PartGrounding, SamplingArea::Global] {
        let these: Vec<&(usize, Configuration)> =
            rows.iter().filter(|(_, c)| c.area == area).collect();
        if these.is_empty() {
            continue;
        }
        let mut rng = stream(
            seed,
            &ins.object_id,
            ins.part_label,
            &ins.sentence_id,
            area.as_str(),
        );
        let area_region = (area == SamplingArea::PartGrounding).then_some(region.as_slice());
        let rng_before = rng.clone();
        let det = cloud.detect(
            area_region,
            gripper,
            params,
            world_from_object.as_ref(),
            &mut rng,
        )?;
        let on_part = |i: usize| labels.get(i) == Some(&ins.part_label);
        let trials_to_part = cloud.trials_to_first(
            &det,
            area_region,
            gripper,
            params,
            world_from_object.as_ref(),
            rng_before,
            |c| on_part(c.contact_a) && on_part(c.contact_b),
        )?;
        let scores = if these
            .iter()
            .any(|(_, c)| c.selection == Selection::HighestScore)
        {
            (scoring.score)(&points, &det.candidates)?
        } else {
            Vec::new()
        };
        // Two selections may pick the same candidate: its (deterministic) trial runs once.
        let mut done: BTreeMap<usize, Exec> = BTreeMap::new();
        for (row, c) in these {
            let mut srng = stream(
                seed,
                &ins.object_id,
                ins.part_label,
                &ins.sentence_id,
                &format!("{}/{}", area.as_str(), c.selection.as_str()),
            );
            let pick = select(det.candidates.len(), &scores, c.selection, &mut srng);
            let exec = pick.map(|i| {
                done.entry(i).or_insert_with(|| {
                    let g = &det.candidates[i];
                    let (out, contacts) = scene.run_trial_with_contacts(
                        &mut data,
                        &g.cloud_from_grasp,
                        g.open_width_m,
                    );
                    let [l, r] = sim.lookup.finger_labels(&contacts);
                    let finger_parts = [finger_part(&l), finger_part(&r)];
                    let hand = sim.gripper.boxes(g.open_width_m);
                    Exec {
                        lifted: out.success,
                        on_part: finger_parts == [Some(ins.part_label); 2],
                        failure: out.failure.map(|f| f.as_str().to_string()),
                        finger_parts,
                        mesh_check: verdict_name(
                            mesh_scene.check_gripper(&g.cloud_from_grasp, &hand),
                        ),
                    }
                })
            });
            let outcome = InstructionOutcome {
                sampled: det.seed_points > 0,
                trials: det.trials,
                trials_to_part,
                candidates: det.candidates.len() as u32,
                executed: exec.is_some(),
                lifted: exec.as_ref().is_some_and(|e| e.lifted),
                on_part: exec.as_ref().is_some_and(|e| e.on_part),
            };
            outcomes.push(ConfigOutcome {
                row: *row,
                outcome,
                chosen: pick,
                failure: exec.as_ref().and_then(|e| e.failure.clone()),
                finger_parts: exec.as_ref().map_or([None; 2], |e| e.finger_parts),
                mesh_check: exec.as_ref().map(|e| e.mesh_check),
            });
        }
    }
    outcomes.sort_by_key(|o| o.row);
    Ok(InstructionReport {
        object_id: ins.object_id.clone(),
        category: ins.category.clone(),
        part_label: ins.part_label,
        part_name: ins.part_name.clone(),
        sentence_id: ins.sentence_id.clone(),
        mode: ins.mode.clone(),
        observation: view.observation,
        region_points: region.iter().filter(|&&b| b).count(),
        region_on_part: region
            .iter()
            .zip(&labels)
            .filter(|&(&r, &l)| r && l == ins.part_label)
            .count(),
        outcomes,
    })
}

/// The scorer's examples in the benchmark's own distribution
/// ([`langshape_grasp_score::ExampleSource::Detected`]): for each (object, part) key of the
/// split, one partial view (the benchmark's choice of a view showing the part), the
/// detector's candidates in the part's ground-truth region, each tried in MuJoCo on the
/// view's table (success = lifted) and cropped from that view. Keys whose part shows no
/// candidate give no example; candidates with an empty crop are counted as skipped.
pub fn detected_scorer_examples(
    dir: &Path,
    split_mode: SplitMode,
    split: &str,
    params: &DetectParams,
    gripper: &GripperConfig,
    num_points: usize,
    seed: u64,
) -> Result<crate::scorer::ScorerExamples> {
    use langshape_grasp_score::{CroppedGrasp, crop_in_gripper};
    // The random streams' key: one view and one detection per (object, part).
    const KEY: &str = "scorer-examples";
    // `detect` checks them too, but only after the minutes of loading every object's scene.
    params
        .validate()
        .map_err(|e| anyhow::anyhow!("grasp_detect: {e}"))?;
    let keys = crate::scorer::split_keys(dir, split_mode, split)?;
    let objects: BTreeSet<String> = keys.iter().map(|k| k.0.clone()).collect();
    let views = read_clouds(dir, &objects, Observation::Partial)?;
    let sims = build_sims(dir, &objects)?;
    let keys: Vec<(String, u8)> = keys.into_iter().collect();
    let bar = indicatif::ProgressBar::new(keys.len() as u64);
    type KeyExamples = (
        Vec<(u32, u16, bool, langshape_grasp_score::GraspCrop)>,
        usize,
    );
    let per_key: Vec<KeyExamples> = keys
        .par_iter()
        .map(|(object_id, part)| -> Result<KeyExamples> {
            bar.inc(1);
            let (Some(object_views), Some(sim)) = (views.get(object_id), sims.get(object_id))
            else {
                return Ok((Vec::new(), 0));
            };
            let Some(view) = pick_view(object_views, object_id, *part, KEY, seed) else {
                return Ok((Vec::new(), 0));
            };
            let region: Vec<bool> = view.labels.iter().map(|&l| l == *part).collect();
            if !region.contains(&true) {
                return Ok((Vec::new(), 0));
            }
            let (viewpoint, world_from_object) = view_frames(view);
            let cloud = CloudScene::new(&view.points, params, viewpoint)
                .with_context(|| format!("{object_id} observation {}", view.observation))?;
            let mut rng = stream(seed, object_id, *part, KEY, "detect");
            let det = cloud.detect(
                Some(&region),
                gripper,
                params,
                world_from_object.as_ref(),
                &mut rng,
            )?;
            if det.candidates.is_empty() {
                return Ok((Vec::new(), 0));
            }
            let table_scene = table_scene(sim, world_from_object.as_ref(), object_id)?;
            let scene = table_scene.as_ref().unwrap_or(&sim.scene);
            let mut data = scene
                .make_data()
                .with_context(|| format!("{object_id}: MuJoCo data"))?;
            let mut out = Vec::with_capacity(det.candidates.len());
            let mut skipped = 0usize;
            let key_seed = stream(seed, object_id, *part, KEY, "crop").next_u64();
            for (i, g) in det.candidates.iter().enumerate() {
                match crop_in_gripper(
                    &view.points,
                    &g.cloud_from_grasp,
                    gripper,
                    num_points,
                    key_seed ^ i as u64,
                )? {
                    CroppedGrasp::Empty => skipped += 1,
                    CroppedGrasp::Points(c) => {
                        let lifted = scene
                            .run_trial(&mut data, &g.cloud_from_grasp, g.open_width_m)
                            .success;
                        out.push((i as u32, view.observation, lifted, c));
                    }
                }
            }
            Ok((out, skipped))
        })
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    let mut out = crate::scorer::ScorerExamples::default();
    for ((object_id, part_label), (examples, skipped)) in keys.into_iter().zip(per_key) {
        out.skipped_empty += skipped;
        if examples.is_empty() {
            continue;
        }
        let group = out.groups;
        out.groups += 1;
        for (grasp_index, observation, success, crop) in examples {
            out.examples.push(crate::scorer::ScorerExample {
                object_id: object_id.clone(),
                part_label,
                grasp_index,
                observation,
                success,
                group,
                crop,
            });
        }
    }
    Ok(out)
}

/// `langshape benchmark-grasping`: Table IV on a build.
pub fn benchmark(opts: &BenchOptions) -> Result<BenchReport> {
    let bdir = BuildDir::new(&opts.dir);
    let manifest = read_manifest_copy(&bdir)?;
    let seed = opts.seed.unwrap_or(manifest.build.seed);
    let fingerprint = crate::grounding::dataset_fingerprint(&opts.dir)?;
    let grounding = match &opts.grounding {
        Some(d) => load_grounder(d, opts.region_threshold)?,
        None => Grounding::Oracle,
    };
    let scoring = match &opts.scorer {
        Some(d) => load_scorer(d)?,
        None => quality_scoring(),
    };
    let mismatch = scoring.detect_mismatch_note(&opts.detect, "the manifest");
    if let Some(note) = &mismatch {
        eprintln!("{note}");
    }
    let (instructions, n_mode, n_best) = read_instructions(opts, seed)?;
    if instructions.is_empty() {
        bail!(
            "{}: no `{}` or one_best_part sentence of an (object, part) in the {} {} split; \
             a tiny build may put every key in train (try --split train, or a larger build)",
            opts.dir.display(),
            opts.mode,
            match opts.split_mode {
                SplitMode::PartWise => "part_wise",
                SplitMode::ObjectWise => "object_wise",
            },
            opts.split
        );
    }
    let objects: BTreeSet<String> = instructions.iter().map(|i| i.object_id.clone()).collect();
    let clouds = read_clouds(&opts.dir, &objects, opts.observation)?;
    let sims = build_sims(&opts.dir, &objects)?;
    // One collision scene per object for `mesh_check` (its BVH is built once, not per
    // instruction).
    let mesh_scenes: BTreeMap<&String, GraspScene<'_>> = sims
        .iter()
        .map(|(id, sim)| {
            GraspScene::new(&sim.mesh, sim.lookup.face_labels())
                .map(|g| (id, g))
                .with_context(|| format!("{id}: mesh collision scene"))
        })
        .collect::<Result<_>>()?;
    let configs = paper_configurations();
    let params = opts.detect.clone();
    let results: Vec<Result<InstructionReport>> = instructions
        .par_iter()
        .map(|ins| {
            let rows: Vec<(usize, Configuration)> = configs
                .iter()
                .copied()
                .enumerate()
                .filter(|(_, c)| c.one_best_part == ins.one_best_part)
                .collect();
            let views = clouds.get(&ins.object_id).map(Vec::as_slice).unwrap_or(&[]);
            let (sim, mesh_scene) = sims
                .get(&ins.object_id)
                .zip(mesh_scenes.get(&ins.object_id))
                .with_context(|| format!("{}: no trial scene", ins.object_id))?;
            run_instruction(
                ins,
                views,
                sim,
                mesh_scene,
                &rows,
                &grounding,
                &scoring,
                &params,
                &manifest.gripper,
                seed,
                opts.observation,
                opts.sim_table,
            )
            .with_context(|| format!("instruction {} ({})", ins.sentence_id, ins.object_id))
        })
        .collect();
    let reports: Vec<InstructionReport> = results.into_iter().collect::<Result<_>>()?;
    let mut rows: Vec<BenchRow> = configs
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let outs: Vec<InstructionOutcome> = reports
                .iter()
                .flat_map(|r| r.outcomes.iter())
                .filter(|o| o.row == k)
                .map(|o| o.outcome)
                .collect();
            BenchRow {
                config: *c,
                metrics: summarize(&outs),
                relative_increase_part_agnostic: None,
                relative_increase_part_specific: None,
                paper: paper_row(opts.split_mode, k),
            }
        })
        .collect();
    for h in 0..rows.len() {
        let c = rows[h].config;
        if c.selection != Selection::HighestScore {
            continue;
        }
        let Some(r) = rows.iter().position(|x| {
            x.config.selection == Selection::Random
                && x.config.area == c.area
                && x.config.one_best_part == c.one_best_part
        }) else {
            continue;
        };
        let (mh, mr) = (rows[h].metrics.clone(), rows[r].metrics.clone());
        let agn = relative_increase(mh.part_agnostic_success, mr.part_agnostic_success);
        let spec = relative_increase(mh.part_specific_success, mr.part_specific_success);
        for i in [h, r] {
            rows[i].relative_increase_part_agnostic = Some(agn);
            rows[i].relative_increase_part_specific = Some(spec);
        }
    }
    let mut notes = vec![
        format!("region: {}", grounding.describe()),
        format!("highest-score selection ranks by: {}", scoring.name),
        format!(
            "execution: the dataset's MuJoCo close-lift-shake trial in the object frame \
             (cached convex decomposition; {}); part-specific = lifted and the majority of \
             each finger's contacts on the instructed part's mesh faces",
            if opts.sim_table && opts.observation != Observation::Full {
                "the view's table plane under the object, gravity and the lift along its up"
            } else {
                "gravity -y, no table, as in the labels"
            }
        ),
        format!(
            "trials: the sampler's trials per instruction (to {} candidates or the {}-trial \
             cap); ->part: trials to the first candidate with both contacts on the \
             instructed part by the view's labels (the cap without one), sampling continued \
             past the candidate stop when needed",
            opts.detect.max_candidates, opts.detect.max_trials
        ),
    ];
    match opts.observation {
        Observation::Partial => notes.push(
            "partial views: candidates must keep the gripper above the view's table; a \
             view showing the instructed part is preferred"
                .into(),
        ),
        Observation::Placement => notes.push(
            "placement: the chosen view merged with the other views of its placement; the \
             gripper stays above that placement's table"
                .into(),
        ),
        Observation::Full => {}
    }
    notes.extend(mismatch.map(|n| n.trim_start_matches("note: ").to_owned()));
    Ok(BenchReport {
        dataset_fingerprint: fingerprint,
        split_mode: match opts.split_mode {
            SplitMode::PartWise => "part_wise".into(),
            SplitMode::ObjectWise => "object_wise".into(),
        },
        split: opts.split.clone(),
        language_mode: opts.mode.clone(),
        observation: opts.observation,
        grounding: grounding.describe(),
        scorer: scoring.name.clone(),
        seed,
        detect: params,
        instructions_mode: n_mode,
        instructions_one_best_part: n_best,
        notes,
        rows,
        instructions: reports,
    })
}

/// The table, laid out like the paper's Table IV, with the paper's figures beside ours.
pub fn print_table(r: &BenchReport) {
    crate::outln!(
        "Fine-grained grasping in simulation ({} split, {} set; {} `{}` + {} one_best_part instructions, {} views)",
        r.split_mode,
        r.split,
        r.instructions_mode,
        r.language_mode,
        r.instructions_one_best_part,
        r.observation.as_str()
    );
    for n in &r.notes {
        crate::outln!("  note: {n}");
    }
    crate::outln!(
        "{:<13} {:<15} {:<14} {:<4} {:>15} {:>7} {:>15} {:>7} {:>7} {:>7}  | paper: agn.  spec.  cost",
        "model",
        "sampling area",
        "selection",
        "obp",
        "part-agnostic",
        "|d|",
        "part-specific",
        "|d|",
        "trials",
        "->part"
    );
    let d = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
    for row in &r.rows {
        let m = &row.metrics;
        let c = &row.config;
        let paper = row.paper.map_or(String::new(), |p| {
            format!(
                "{:.3}  {:.3}  {}",
                p.part_agnostic_success,
                p.part_specific_success,
                p.trial_cost.map_or("-".into(), |t| format!("{t:.3}"))
            )
        });
        crate::outln!(
            "{:<13} {:<15} {:<14} {:<4} {:>15} {:>7} {:>15} {:>7} {:>7.2} {:>7.2}  |        {}",
            c.model,
            c.area.as_str(),
            c.selection.as_str(),
            if c.one_best_part { "yes" } else { "no" },
            format!(
                "{:.3} ({}/{})",
                m.part_agnostic_success, m.lifted, m.instructions
            ),
            d(row.relative_increase_part_agnostic),
            format!(
                "{:.3} ({}/{})",
                m.part_specific_success, m.part_specific, m.instructions
            ),
            d(row.relative_increase_part_specific),
            m.trial_cost,
            m.part_trial_cost,
            paper
        );
    }
}

/// Writes the report as pretty JSON.
pub fn write_json(r: &BenchReport, path: &Path) -> Result<()> {
    let text = serde_json::to_string_pretty(r)? + "\n";
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scorer_is_flagged_only_when_its_detector_settings_differ_from_those_in_use() {
        let default = DetectParams::default();
        let occluded = DetectParams {
            occluded_depth_m: 0.02,
            ..DetectParams::default()
        };
        // Dataset-examples scorers and the analytic score carry no settings.
        assert_eq!(detect_mismatch_note("s", None, &occluded, "x"), None);
        assert_eq!(
            detect_mismatch_note("s", Some(&default), &default, "x"),
            None
        );
        let note = detect_mismatch_note("s", Some(&default), &occluded, "--detect").unwrap();
        assert!(note.contains("than --detect's"), "{note}");
        assert_eq!(quality_scoring().detect_mismatch_note(&occluded, "x"), None);
    }

    #[test]
    fn a_region_under_32_points_falls_back_to_the_most_probable_twentieth() {
        // 1,000 points, probability rising with the index, none over the 0.5 threshold.
        let p: Vec<f32> = (0..1000).map(|i| i as f32 / 4000.0).collect();
        let none = vec![false; 1000];
        let r = region_or_best_guess(&p, &none);
        assert_eq!(r.iter().filter(|&&m| m).count(), 50);
        assert!(r[950..].iter().all(|&m| m) && !r[949]);
        // A region of 32 or more points is kept as the model thresholded it.
        let mut some = vec![false; 1000];
        some[..40].iter_mut().for_each(|m| *m = true);
        assert_eq!(region_or_best_guess(&p, &some), some);
        // A tiny cloud: at least 32 points, at most all of them.
        assert_eq!(region_or_best_guess(&p[..10], &none[..10]), vec![true; 10]);
    }
}
