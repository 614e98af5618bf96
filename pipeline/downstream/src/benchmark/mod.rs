//! `langshape benchmark-grasping`: the paper's Table IV on a finished build. For each instruction
//! of the split, part grounding vs global sampling x highest-score vs random selection (x
//! one_best_part), the chosen grasp executed in MuJoCo; part-agnostic and part-specific success,
//! relative increase and trial cost beside the paper's figures.

use crate::input::SplitMode;
use crate::scoring::Grounding;
use crate::scoring::Scoring;
use crate::scoring::load_grounder;
use crate::scoring::load_scorer;
use crate::scoring::quality_scoring;
use crate::sim::Exec;
use crate::sim::ObjectSim;
use crate::sim::build_sims;
use crate::sim::cleared_scene;
use crate::sim::pick_view;
use crate::sim::stream;
use crate::sim::table_scene;
use crate::sim::verdict_name;
use crate::sim::view_frames;
use anyhow::Context;
use anyhow::Result;
use anyhow::bail;
use langshape_geometry::gripper::GripperConfig;
use langshape_grasp_detect::Candidate;
use langshape_grasp_detect::CloudScene;
use langshape_grasp_detect::Configuration;
use langshape_grasp_detect::DetectParams;
use langshape_grasp_detect::InstructionOutcome;
use langshape_grasp_detect::SamplingArea;
use langshape_grasp_detect::Selection;
use langshape_grasp_detect::finger_part;
use langshape_grasp_detect::paper_configurations;
use langshape_grasp_detect::select;
use langshape_grasp_label::FailureReason;
use langshape_grasp_sample::GraspScene;
use langshape_grasp_sample::GripperVerdict;
use langshape_schema::CloudKind;
use langshape_schema::CloudRecord;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::collections::BTreeSet;
use std::path::Path;
use std::path::PathBuf;

mod report;

pub use report::BenchReport;
pub use report::BenchRow;
pub use report::ConfigOutcome;
pub use report::InstructionReport;
pub use report::PaperRow;
pub use report::print_table;
use report::table_rows;
pub use report::write_json;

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
    /// The name as the command line and the report spell it (`partial`, `full`, `placement`).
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
    /// The finished build folder.
    pub dir: PathBuf,
    /// Which split family the instructions come from (part-wise or object-wise).
    pub split_mode: SplitMode,
    /// train, val or test (the paper: test).
    pub split: String,
    /// Language mode of the rows without one_best_part (the paper: part_object_fragment).
    pub mode: String,
    /// At most this many instructions per instruction set (seeded order).
    pub max_instructions: Option<usize>,
    /// Which observations the grasps are detected on.
    pub observation: Observation,
    /// A `train-grounding` folder for the part-grounding region; `None`: the ORACLE region (the
    /// view's ground-truth labels).
    pub grounding: Option<PathBuf>,
    /// See [`load_grounder`].
    pub region_threshold: f32,
    /// A `train-scorer` folder for highest-score selection; `None`: the analytic quality score.
    pub scorer: Option<PathBuf>,
    /// Default: the build's seed.
    pub seed: Option<u64>,
    /// The manifest's `[grasp_detect]`.
    pub detect: DetectParams,
    /// Trials of a view's grasps have the view's table (the default); false: the labels'
    /// table-less scene.
    pub sim_table: bool,
}

#[derive(Debug, Clone)]
pub(crate) struct Instruction {
    object_id: String,
    category: String,
    part_label: u8,
    part_name: String,
    sentence_id: String,
    mode: String,
    text: String,
    one_best_part: bool,
}

/// The instructions of one split: the mode's sentences and the one_best_part sentences of
/// the split's (object, part) keys, each set in a seeded order and capped.
pub(crate) fn read_instructions(
    opts: &BenchOptions,
    seed: u64,
) -> Result<(Vec<Instruction>, usize, usize)> {
    let keys = crate::input::split_keys(&opts.dir, opts.split_mode, &opts.split)?;
    let mut sets: [Vec<(u64, Instruction)>; 2] = [Vec::new(), Vec::new()];
    for rows in
        crate::input::open(&opts.dir)?.shards::<langshape_schema::language::LanguageRecord>()?
    {
        let rows = rows?;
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
pub(crate) fn read_clouds(
    dir: &Path,
    objects: &BTreeSet<String>,
    observation: Observation,
) -> Result<BTreeMap<String, Vec<CloudRecord>>> {
    let mut out: BTreeMap<String, Vec<CloudRecord>> = BTreeMap::new();
    for rows in crate::input::open(dir)?.shards::<langshape_schema::CloudRecord>()? {
        let rows = rows?;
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

/// What an instruction detects on.
struct Observed {
    /// The points, object frame, metres.
    points: Vec<[f32; 3]>,
    /// Their part labels.
    labels: Vec<u8>,
    /// Each point's sensor position (object frame), when every view has one.
    eyes: Option<Vec<[f64; 3]>>,
    /// Views merged.
    views: usize,
}

/// The points an instruction detects on: the chosen view, or with
/// [`Observation::Placement`] every view of its placement merged (all are in the object
/// frame).
fn observed_points(
    views: &[CloudRecord],
    view: &CloudRecord,
    observation: Observation,
) -> Observed {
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
    Observed {
        points,
        labels,
        eyes,
        views: group.len(),
    }
}

/// Judges a chosen candidate's MuJoCo trial: lifted, both fingers on the instructed part,
/// and what the mesh says of the hand at the grasp pose (`verdict`).
fn judge(
    (out, contacts): (
        langshape_grasp_label::TrialOutcome,
        langshape_grasp_label::FingerContacts,
    ),
    sim: &ObjectSim,
    verdict: GripperVerdict,
    part_label: u8,
) -> Exec {
    let [l, r] = sim.lookup.finger_labels(&contacts);
    let finger_parts = [finger_part(&l), finger_part(&r)];
    Exec {
        lifted: out.success,
        on_part: finger_parts == [Some(part_label); 2],
        failure: out.failure.map(|f| f.as_str().to_string()),
        finger_parts,
        mesh_check: verdict_name(verdict),
    }
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn run_instruction(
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
    let Observed {
        points,
        labels,
        eyes,
        views: views_merged,
    } = observed_points(views, view, observation);
    let cloud = match (&eyes, views_merged) {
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
        let both_on_part = |c: &Candidate| on_part(c.contact_a) && on_part(c.contact_b);
        let candidates_on_part = det.candidates.iter().filter(|c| both_on_part(c)).count() as u32;
        let trials_to_part = cloud.trials_to_first(
            &det,
            area_region,
            gripper,
            params,
            world_from_object.as_ref(),
            rng_before,
            both_on_part,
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
                    let (pose, w) = (&g.cloud_from_grasp, g.open_width_m);
                    let mut trial = scene.run_trial_with_contacts(&mut data, pose, w);
                    let hand = sim.gripper.boxes(w);
                    let verdict = mesh_scene.check_gripper(pose, &hand);
                    // The labels' scenes are cut where their sampled grasps meet a piece; a
                    // candidate clear of the mesh gets the same before its penetration counts.
                    if trial.0.failure == Some(FailureReason::InitialPenetration)
                        && verdict == GripperVerdict::Free
                        && let Ok(Some(cut)) = cleared_scene(
                            sim,
                            world_from_object.as_ref().filter(|_| sim_table),
                            (*pose, w),
                            &ins.object_id,
                        )
                        && let Ok(mut cut_data) = cut.make_data()
                    {
                        trial = cut.run_trial_with_contacts(&mut cut_data, pose, w);
                    }
                    judge(trial, sim, verdict, ins.part_label)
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
                candidates_on_part,
                rejected: det.rejected,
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

/// `langshape benchmark-grasping`: Table IV on a build.
pub fn benchmark(opts: &BenchOptions) -> Result<BenchReport> {
    let data = crate::input::open(&opts.dir)?;
    let seed = opts.seed.unwrap_or(data.manifest().build.seed);
    let fingerprint = data.fingerprint();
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
                &data.manifest().gripper,
                seed,
                opts.observation,
                opts.sim_table,
            )
            .with_context(|| format!("instruction {} ({})", ins.sentence_id, ins.object_id))
        })
        .collect();
    let reports: Vec<InstructionReport> = results.into_iter().collect::<Result<_>>()?;
    let rows = table_rows(&configs, &reports, opts.split_mode);
    let mut notes = report_notes(opts, &grounding, &scoring);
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

/// The report's notes: what the region, the scorer and the execution were.
fn report_notes(opts: &BenchOptions, grounding: &Grounding, scoring: &Scoring) -> Vec<String> {
    let mut notes = vec![
        format!("region: {}", grounding.describe()),
        format!("highest-score selection ranks by: {}", scoring.name),
        format!(
            "execution: the dataset's MuJoCo close-lift-shake trial in the object frame \
             (cached convex decomposition, its pieces cut where the open hand of a candidate \
             clear of the mesh meets them; {}); part-specific = lifted and the majority of \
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
    notes
}
