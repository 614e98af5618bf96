//! The models the detector plugs in: candidate scorers (a `train-scorer` checkpoint or the
//! analytic quality) and region grounders (a `train-grounding` checkpoint or the ORACLE), and the
//! `[grasp_detect]` settings in use.

use anyhow::Context;
use anyhow::Result;
use anyhow::bail;
use langshape_geometry::Pose;
use langshape_geometry::gripper::GripperConfig;
use langshape_grasp_detect::Candidate;
use langshape_grasp_detect::DetectParams;
use langshape_grasp_detect::GraspScorer;
use langshape_grasp_detect::QualityScorer;
use langshape_grasp_score::Scorer;
use std::path::Path;
use std::path::PathBuf;

/// A candidate scorer as the CLI uses it: one score per candidate, higher is better.
pub type ScoreFn = dyn Fn(&[[f32; 3]], &[Candidate]) -> Result<Vec<f32>> + Send + Sync;

/// The scorer of "highest-score" selection and its name in reports.
pub struct Scoring {
    /// The scorer's name in reports.
    pub name: String,
    /// Scores candidates on a cloud: one score per candidate, higher is better.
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
    let scorer = load_scorer_checkpoint(dir)?;
    let trained_detect = scorer.meta().and_then(crate::scoring::recorded_detect);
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
    /// A `train-grounding` model.
    Model {
        /// The model's method, folder and region threshold, for reports.
        name: String,
        /// Per-point membership of the sentence's region on a cloud.
        ground: Box<GroundFn>,
    },
}

impl Grounding {
    /// Where the region comes from, in words (the model's name, or the ORACLE explained).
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

/// A grounded region smaller than this falls back to the model's most probable points.
pub(crate) const MIN_REGION_POINTS: usize = 32;

/// The thresholded mask, or, when fewer than [`MIN_REGION_POINTS`] pass, the model's best
/// guess: its `max(32, n / 20)` most probable points (ties at the cut included). A detector
/// asked for a part always has somewhere to sample, as a robot would act on its best guess;
/// an empty region would leave the part-grounded rows no candidate at all.
pub(crate) fn region_or_best_guess(probability: &[f32], mask: &[bool]) -> Vec<bool> {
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
pub(crate) fn build_gripper(dir: Option<&Path>) -> GripperConfig {
    dir.and_then(|d| crate::input::open(d).ok())
        .map_or_else(GripperConfig::default, |d| d.manifest().gripper.clone())
}

/// The `[grasp_detect]` to sample with, and where it came from (for
/// [`detect_mismatch_note`]): `--detect MANIFEST`'s, else the build's recorded one, else
/// (outside a build, or a build without one) the defaults.
pub fn detect_in_use(
    detect_manifest: Option<&Path>,
    build: Option<&Path>,
) -> Result<(DetectParams, &'static str)> {
    if let Some(path) = detect_manifest {
        let m = crate::sections::DownstreamManifest::load(path)
            .with_context(|| format!("--detect {}", path.display()))?;
        return Ok((m.grasp_detect, "--detect"));
    }
    Ok(match build.and_then(|d| crate::input::open(d).ok()) {
        Some(d) => (
            crate::sections::DownstreamManifest::of_build(&d)?.grasp_detect,
            "the build",
        ),
        None => (DetectParams::default(), "the defaults"),
    })
}

/// Loads a checkpoint folder of `langshape train-scorer` for scoring candidates.
pub fn load_scorer_checkpoint(model_dir: &Path) -> Result<Scorer> {
    let model_dir = &scorer_model_dir(model_dir);
    Scorer::load(model_dir).with_context(|| {
        format!(
            "loading the grasp scorer in {} (train one with langshape train-scorer)",
            model_dir.display()
        )
    })
}

/// The checkpoint a training folder selected: its `best/` (the best validation epoch) when
/// there is one, else the folder itself (a checkpoint from before best-epoch selection).
pub fn scorer_model_dir(dir: &Path) -> PathBuf {
    crate::input::best_or_self(dir, langshape_grasp_score::checkpoint::META_FILE)
}

/// The `[grasp_detect]` settings a detected-examples checkpoint was trained with (parsed,
/// so a setting added since reads as its default); `None` for a dataset-examples one, or
/// one saved before they were recorded.
pub fn recorded_detect(
    meta: &langshape_grasp_score::CheckpointMeta,
) -> Option<langshape_grasp_detect::DetectParams> {
    meta.training
        .get("detect")
        .filter(|v| !v.is_null())
        .and_then(|v| serde_json::from_value(v.clone()).ok())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scorer_is_flagged_only_when_its_detector_settings_differ_from_those_in_use() {
        let default = DetectParams::default();
        // The occlusion check off: another setting than the default (0.02 m).
        let unchecked = DetectParams {
            occluded_depth_m: 0.0,
            ..DetectParams::default()
        };
        // Dataset-examples scorers and the analytic score carry no settings.
        assert_eq!(detect_mismatch_note("s", None, &unchecked, "x"), None);
        assert_eq!(
            detect_mismatch_note("s", Some(&default), &default, "x"),
            None
        );
        let note = detect_mismatch_note("s", Some(&default), &unchecked, "--detect").unwrap();
        assert!(note.contains("than --detect's"), "{note}");
        assert_eq!(
            quality_scoring().detect_mismatch_note(&unchecked, "x"),
            None
        );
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
