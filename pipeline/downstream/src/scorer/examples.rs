//! The scorer's examples from a build's labelled grasps: each grasp of the split cropped from
//! every partial view of its placement that sees it, with its MuJoCo label.

use crate::input::SplitMode;
use crate::input::split_keys;
use anyhow::Result;
use langshape_geometry::SeedKey;
use langshape_geometry::gripper::GripperConfig;
use langshape_geometry::pose_from_row_major;
use langshape_grasp_score::CroppedGrasp;
use langshape_grasp_score::GraspCrop;
use langshape_grasp_score::ScoreMetrics;
use langshape_grasp_score::ScorerBatch;
use langshape_grasp_score::ScorerModel;
use langshape_grasp_score::crop_in_gripper;
use langshape_grasp_score::score_metrics;
use langshape_schema::CloudKind;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::collections::BTreeSet;
use std::path::Path;

/// Where `train-scorer` keeps the best validation epoch inside its `--out`.
/// One labelled crop.
#[derive(Debug, Clone)]
pub struct ScorerExample {
    /// The grasp's object.
    pub object_id: String,
    /// The part the grasp was sampled on (a detected candidate: the part whose region it was
    /// sampled in).
    pub part_label: u8,
    /// The grasp's index within its part in the `grasps` table (a detected candidate: its index
    /// among its view's candidates).
    pub grasp_index: u32,
    /// The `clouds` observation the crop was taken from.
    pub observation: u16,
    /// Whether the MuJoCo trial lifted and held the object (the grasp's `grasp_labels` row, or a
    /// detected candidate's own trial).
    pub success: bool,
    /// Index of (object, part) among the split's keys with examples, in key order.
    pub group: usize,
    /// The view's points inside the open gripper, in the grasp frame (metres), ready for the
    /// network.
    pub crop: GraspCrop,
}

/// The examples of one split and what was left out.
#[derive(Debug, Default)]
pub struct ScorerExamples {
    /// Every labelled crop of the split.
    pub examples: Vec<ScorerExample>,
    /// Split keys (object, part) with at least one example.
    pub groups: usize,
    /// Labelled grasps of the split whose crop was empty in every view.
    pub skipped_empty: usize,
    /// Grasps of the split without a `grasp_labels` row (a build without labels).
    pub unlabelled: usize,
}

pub(crate) struct View {
    placement: u16,
    observation: u16,
    points: Vec<[f32; 3]>,
}

/// Reads the labelled crops of one split (`split` = train, val or test).
pub fn load_scorer_examples(
    dir: &Path,
    split_mode: SplitMode,
    split: &str,
    gripper: &GripperConfig,
    num_points: usize,
    seed: u64,
) -> Result<ScorerExamples> {
    let keys = split_keys(dir, split_mode, split)?;
    let mut labels: BTreeMap<(String, u8, u32), bool> = BTreeMap::new();
    for rows in
        crate::input::open(dir)?.shards::<langshape_schema::grasp_labels::GraspLabelRecord>()?
    {
        let rows = rows?;
        for r in rows {
            if keys.contains(&(r.object_id.clone(), r.part_label)) {
                labels.insert((r.object_id, r.part_label, r.grasp_index), r.success);
            }
        }
    }
    // (object, part, index, object_from_grasp, reachable per placement, success)
    type Labelled = (String, u8, u32, [f64; 16], Vec<bool>, bool);
    let mut grasps: Vec<Labelled> = Vec::new();
    let mut unlabelled = 0usize;
    for rows in crate::input::open(dir)?.shards::<langshape_schema::grasps::GraspRecord>()? {
        let rows = rows?;
        for r in rows {
            if !keys.contains(&(r.object_id.clone(), r.part_label)) {
                continue;
            }
            match labels.get(&(r.object_id.clone(), r.part_label, r.grasp_index)) {
                Some(&success) => grasps.push((
                    r.object_id,
                    r.part_label,
                    r.grasp_index,
                    r.object_from_grasp,
                    r.reachable,
                    success,
                )),
                None => unlabelled += 1,
            }
        }
    }
    grasps.sort_by(|a, b| (&a.0, a.1, a.2).cmp(&(&b.0, b.1, b.2)));
    let objects: BTreeSet<&str> = grasps.iter().map(|g| g.0.as_str()).collect();
    let mut views: BTreeMap<String, Vec<View>> = BTreeMap::new();
    for rows in crate::input::open(dir)?.shards::<langshape_schema::CloudRecord>()? {
        let rows = rows?;
        for r in rows {
            if r.kind != CloudKind::Partial || !objects.contains(r.object_id.as_str()) {
                continue;
            }
            let Some(placement) = r.placement else {
                continue;
            };
            views.entry(r.object_id).or_default().push(View {
                placement,
                observation: r.observation,
                points: r.points,
            });
        }
    }
    for v in views.values_mut() {
        v.sort_by_key(|v| v.observation);
    }
    let crops: Vec<Option<(u16, GraspCrop)>> = grasps
        .par_iter()
        .map(|(object_id, part, index, pose, reachable, _)| {
            let Some(object_views) = views.get(object_id) else {
                return Ok(None);
            };
            let key = |stage: &'static str| SeedKey {
                build_seed: seed,
                stage,
                object_id,
                part: i64::from(*part),
                index: u64::from(*index),
            };
            let reach = |v: &View| reachable.get(usize::from(v.placement)).copied() == Some(true);
            let mut first: Vec<&View> = object_views.iter().filter(|v| reach(v)).collect();
            let mut rest: Vec<&View> = object_views.iter().filter(|v| !reach(v)).collect();
            let mut rng = key("grasp_score_view").rng();
            rng.shuffle(&mut first);
            rng.shuffle(&mut rest);
            let object_from_grasp = pose_from_row_major(pose);
            let crop_seed = key("grasp_score_crop").seed()[0];
            for v in first.into_iter().chain(rest) {
                let c = crop_in_gripper(
                    &v.points,
                    &object_from_grasp,
                    gripper,
                    num_points,
                    crop_seed,
                )?;
                if let CroppedGrasp::Points(c) = c {
                    return Ok(Some((v.observation, c)));
                }
            }
            Ok(None)
        })
        .collect::<Result<_, langshape_grasp_score::ScoreError>>()?;
    let mut out = ScorerExamples {
        unlabelled,
        ..ScorerExamples::default()
    };
    let mut group_of: BTreeMap<(String, u8), usize> = BTreeMap::new();
    for ((object_id, part_label, grasp_index, _, _, success), crop) in grasps.into_iter().zip(crops)
    {
        let Some((observation, crop)) = crop else {
            out.skipped_empty += 1;
            continue;
        };
        let next = group_of.len();
        let group = *group_of
            .entry((object_id.clone(), part_label))
            .or_insert(next);
        out.examples.push(ScorerExample {
            object_id,
            part_label,
            grasp_index,
            observation,
            success,
            group,
            crop,
        });
    }
    out.groups = group_of.len();
    Ok(out)
}

/// The metrics of a model on examples.
pub fn evaluate(model: &ScorerModel, data: &ScorerExamples) -> Result<ScoreMetrics> {
    let mut probs = Vec::with_capacity(data.examples.len());
    for chunk in data.examples.chunks(langshape_grasp_score::SCORE_BATCH) {
        let crops: Vec<&GraspCrop> = chunk.iter().map(|e| &e.crop).collect();
        let batch = ScorerBatch::new(&model.config, &crops, None, model.device())?;
        probs.extend(model.probabilities(&batch)?);
    }
    let labels: Vec<bool> = data.examples.iter().map(|e| e.success).collect();
    let groups: Vec<usize> = data.examples.iter().map(|e| e.group).collect();
    Ok(score_metrics(&probs, &labels, &groups)?)
}
