//! `langshape grasp`: ground the query's region on one cloud, sample candidates, score and select
//! one, print it, draw it.

use crate::scoring::Grounding;
use crate::scoring::Scoring;
use crate::scoring::build_gripper;
use crate::scoring::detect_in_use;
use crate::scoring::load_grounder;
use crate::scoring::load_scorer;
use crate::sim::external_record;
use crate::sim::oracle_region;
use crate::sim::stream;
use crate::sim::view_frames;
use anyhow::Context;
use anyhow::Result;
use anyhow::bail;
use langshape_geometry::Pose;
use langshape_geometry::gripper::GripperConfig;
use langshape_grasp_detect::Candidate;
use langshape_grasp_detect::CloudScene;
use langshape_grasp_detect::DetectParams;
use langshape_grasp_detect::Sampler;
use langshape_grasp_detect::Selection;
use langshape_grasp_detect::select;
use langshape_schema::CloudRecord;
use langshape_schema::category_by_name;
use serde::Serialize;
use std::collections::BTreeSet;
use std::path::Path;
use std::path::PathBuf;

/// What `langshape grasp` was asked.
#[derive(Debug, Clone)]
pub struct GraspRequest {
    /// The cloud: a build's `clouds` Parquet shard, or a PLY / NPY file.
    pub cloud: PathBuf,
    /// The row of a `clouds` shard (must be 0 for a PLY / NPY file).
    pub row: usize,
    /// The instruction whose part to grasp; `None`: sample on the whole cloud.
    pub query: Option<String>,
    /// A `train-grounding` folder to ground the query; `None`: the ORACLE region from the row's
    /// labels (build clouds only).
    pub grounding: Option<PathBuf>,
    /// See [`load_grounder`].
    pub region_threshold: f32,
    /// A `train-scorer` folder to rank candidates by; `None`: a random candidate.
    pub scorer: Option<PathBuf>,
    /// Where to write a PNG of the chosen grasp on the cloud (build clouds only).
    pub preview: Option<PathBuf>,
    /// Seed of the sampling and selection streams.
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
    /// The grasp pose as a row-major 4x4 (grasp frame: x approach, y closing, origin between the
    /// contacts; metres).
    pub cloud_from_grasp: [f64; 16],
    /// The grasp frame's origin, metres.
    pub position_m: [f64; 3],
    /// The approach direction (grasp x), a unit vector.
    pub approach: [f64; 3],
    /// The closing direction (grasp y, from contact a to contact b), a unit vector.
    pub closing: [f64; 3],
    /// Distance between the two contacts, metres.
    pub width_m: f64,
    /// Jaw opening during the approach (width plus clearance), metres.
    pub open_width_m: f64,
    /// The left finger's (-y) contact point, metres.
    pub contact_a_m: [f64; 3],
    /// The right finger's (+y) contact point, metres.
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
    /// The object id of a build's row, or the file name of a PLY / NPY cloud.
    pub object_id: String,
    /// The row's observation index (0 for a PLY / NPY cloud).
    pub observation: u16,
    /// Points in the cloud.
    pub points: usize,
    /// What the region is ("global" without a query).
    pub region: String,
    /// Points in the sampling region (every point without a query).
    pub region_points: usize,
    /// "Random-grasp" or the scorer's name.
    pub selection: String,
    /// Sampling trials run.
    pub trials: u32,
    /// Candidates found.
    pub candidates: usize,
    /// Whether the trial cap was reached before enough candidates were found.
    pub cap_reached: bool,
    /// Why the other trials were turned down.
    pub rejected: langshape_grasp_detect::Rejections,
    /// The `[grasp_detect]` settings the candidates were sampled with.
    pub detect: DetectParams,
    /// The chosen grasp; `None` when no candidate was found.
    pub best: Option<ChosenGrasp>,
    /// The cloud is a build's clouds row (object frame), not a PLY / NPY file.
    pub build_cloud: bool,
}

/// `langshape grasp`: detection on one cloud: a row of a build's `clouds` table (its view's
/// camera and table known), or a PLY / NPY file (a sensor's cloud: `viewpoint_m` if given,
/// no table, no ground truth, so a query needs `--grounding`).
pub fn grasp(req: &GraspRequest) -> Result<GraspReport> {
    let (cloud, build_dir, is_table) = request_cloud(req)?;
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
    let (selection, pick, score) =
        choose(scoring.as_ref(), &cloud.points, &det.candidates, &mut rng)?;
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

/// The cloud a request names: a row of a build's `clouds` file (with the build folder it
/// lives in), or a PLY / NPY file (no build; the options that need one refused). Returns
/// the cloud, the build folder and whether it is a build's row.
fn request_cloud(req: &GraspRequest) -> Result<(CloudRecord, Option<PathBuf>, bool)> {
    let is_table = req
        .cloud
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("parquet"));
    let (cloud, build_dir) = if is_table {
        let rows = crate::ground::clouds_rows(&req.cloud)?;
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
    Ok((cloud, build_dir, is_table))
}

/// The chosen candidate: the highest score of `scoring`, or a random one without a scorer.
/// Returns how it was chosen, its index and its score.
fn choose(
    scoring: Option<&Scoring>,
    points: &[[f32; 3]],
    candidates: &[langshape_grasp_detect::Candidate],
    rng: &mut langshape_geometry::Rng,
) -> Result<(String, Option<usize>, Option<f32>)> {
    Ok(match scoring {
        None => {
            let i = select(candidates.len(), &[], Selection::Random, rng);
            (
                "Random-grasp (random candidate, no scorer)".to_string(),
                i,
                None,
            )
        }
        Some(s) => {
            let scores = (s.score)(points, candidates)?;
            let i = select(candidates.len(), &scores, Selection::HighestScore, rng);
            (
                format!("highest score of {}", s.name),
                i,
                i.and_then(|i| scores.get(i).copied()),
            )
        }
    })
}

pub(crate) fn write_preview(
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
        (Some(wo), Some(wc), Some(k)) => langshape_dataset::preview::recorded_camera(wo, wc, k),
        _ => {
            let (min, max) = langshape_dataset::preview::bbox(&cloud.points);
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
            robust_probability: None,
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
        colour_by_robust: false,
    };
    let png = langshape_preview::render_png(&scene, &Style::default())?;
    langshape_dataset::preview::write_png(path, &png)?;
    Ok(())
}

/// Print the grasp report; a closed stdout stops it.
pub fn print_grasp(r: &GraspReport) -> Result<(), langshape_dataset::StdoutClosed> {
    langshape_dataset::outln!(
        "cloud: {} observation {} ({} points)",
        r.object_id,
        r.observation,
        r.points
    );
    langshape_dataset::outln!("region: {} ({} points)", r.region, r.region_points);
    langshape_dataset::outln!(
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
    langshape_dataset::outln!(
        "  rejected: {}",
        if listed.is_empty() {
            "none".to_owned()
        } else {
            listed.join(", ")
        }
    );
    langshape_dataset::outln!("selection: {}", r.selection);
    match &r.best {
        None => langshape_dataset::outln!("no grasp candidate found"),
        Some(b) => {
            let v = |a: &[f64; 3]| format!("[{:.4}, {:.4}, {:.4}]", a[0], a[1], a[2]);
            langshape_dataset::outln!(
                "best grasp ({}, metres):",
                if r.build_cloud {
                    "cloud frame = object frame"
                } else {
                    "the cloud's frame"
                }
            );
            langshape_dataset::outln!("  position_m {}", v(&b.position_m));
            langshape_dataset::outln!(
                "  approach (x) {}  closing (y) {}",
                v(&b.approach),
                v(&b.closing)
            );
            langshape_dataset::outln!(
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
            langshape_dataset::outln!("  cloud_from_grasp (row-major 4x4) [{}]", m.join(", "));
        }
    }
    Ok(())
}
