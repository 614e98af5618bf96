//! Scorer examples from the detector: candidates sampled on the split's views, each tried in
//! MuJoCo on its view's table, so the scorer learns the distribution it ranks at test time.

use crate::benchmark::Observation;
use crate::benchmark::read_clouds;
use crate::input::SplitMode;
use crate::sim::build_sims;
use crate::sim::pick_view;
use crate::sim::stream;
use crate::sim::table_scene;
use crate::sim::view_frames;
use anyhow::Context;
use anyhow::Result;
use langshape_geometry::gripper::GripperConfig;
use langshape_grasp_detect::CloudScene;
use langshape_grasp_detect::DetectParams;
use rayon::prelude::*;
use std::collections::BTreeSet;
use std::path::Path;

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
) -> Result<crate::scorer::examples::ScorerExamples> {
    use langshape_grasp_score::{CroppedGrasp, crop_in_gripper};
    // The random streams' key: one view and one detection per (object, part).
    const KEY: &str = "scorer-examples";
    // `detect` checks them too, but only after the minutes of loading every object's scene.
    params
        .validate()
        .map_err(|e| anyhow::anyhow!("grasp_detect: {e}"))?;
    let keys = crate::input::split_keys(dir, split_mode, split)?;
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
    let mut out = crate::scorer::examples::ScorerExamples::default();
    for ((object_id, part_label), (examples, skipped)) in keys.into_iter().zip(per_key) {
        out.skipped_empty += skipped;
        if examples.is_empty() {
            continue;
        }
        let group = out.groups;
        out.groups += 1;
        for (grasp_index, observation, success, crop) in examples {
            out.examples.push(crate::scorer::examples::ScorerExample {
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
