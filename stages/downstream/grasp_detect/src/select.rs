//! The seams where models plug in (a grasp scorer, a region grounder), the candidate
//! selection rules and the paper's benchmark configurations (Table IV's rows).

use langshape_geometry::Rng;
use serde::{Deserialize, Serialize};

use crate::Candidate;

/// Scores grasp candidates on a cloud: one value per candidate, higher is better (the
/// PointNetGPD-style network returns success probabilities).
pub trait GraspScorer {
    /// Why scoring failed.
    type Error: std::error::Error + Send + Sync + 'static;
    /// A short name for reports ("quality", "pointnetgpd").
    fn name(&self) -> &str;
    /// `cloud_m`: the observed cloud the candidates were sampled on (same frame).
    fn score(&self, cloud_m: &[[f32; 3]], grasps: &[Candidate]) -> Result<Vec<f32>, Self::Error>;
}

/// Grounds a sentence on a cloud: per-point membership of the region it names.
pub trait RegionGrounder {
    /// Why grounding failed.
    type Error: std::error::Error + Send + Sync + 'static;
    /// A short name for reports.
    fn name(&self) -> &str;
    /// Whether each point of `cloud_m` is in the region `sentence` names (one entry per point).
    fn ground(&self, cloud_m: &[[f32; 3]], sentence: &str) -> Result<Vec<bool>, Self::Error>;
}

/// The analytic stand-in scorer until a learned one is plugged in: the antipodal quality,
/// the cosine between the contact line and the less aligned of the two contact normals (1 =
/// perfectly antipodal). Not PointNetGPD: reports must call its selection "quality".
#[derive(Debug, Clone, Copy, Default)]
pub struct QualityScorer;

impl GraspScorer for QualityScorer {
    type Error = std::convert::Infallible;
    fn name(&self) -> &str {
        "quality"
    }
    fn score(&self, _cloud_m: &[[f32; 3]], grasps: &[Candidate]) -> Result<Vec<f32>, Self::Error> {
        Ok(grasps
            .iter()
            .map(|g| {
                let v = g.closing_axis();
                let c = |n: &[f64; 3]| (v.x * n[0] + v.y * n[1] + v.z * n[2]).abs();
                c(&g.normal_a).min(c(&g.normal_b)) as f32
            })
            .collect())
    }
}

/// How the executed grasp is picked among the candidates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Selection {
    /// The candidate the scorer rates highest.
    HighestScore,
    /// A uniformly drawn candidate.
    Random,
}

impl Selection {
    /// The name reports use (`highest-score`, `random`).
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::HighestScore => "highest-score",
            Self::Random => "random",
        }
    }
}

/// Where candidates are sampled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SamplingArea {
    /// Only on (near) the grounded region's points.
    PartGrounding,
    /// On the whole observed cloud.
    Global,
}

impl SamplingArea {
    /// The name reports use (`part grounding`, `global`).
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::PartGrounding => "part grounding",
            Self::Global => "global",
        }
    }
}

/// One row of the paper's Table IV.
///
/// `one_best_part`: the paper's extra language mode "under human intervention to give an
/// optimal grasp part for each object observation" ("not each part of an object is equally
/// easy to grasp ... one best part of each object is specified by human knowledge"). Our
/// reading: it selects the instruction set, not the sampler. With `one_best_part` the
/// instructions are the `one_best_part` sentences, which name each category's best part
/// (corpus/categories.toml: the mug's handle, the knife's handle, ...); without it, the
/// sentences of the evaluated mode (the paper: part_object_fragment), over every part. Part
/// grounding then samples on that part; global sampling ignores it, but its part-specific
/// success is still judged against it (why PointNetGPD's part-specific rate rises from 0.341
/// to 0.398 with one_best_part in the paper while its sampler is unchanged). The paper's trial
/// cost is reported for the one_best_part rows only ("we only consider sampling cost based on
/// the optimized grasping part").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Configuration {
    /// The paper's model name of the row (LangPartGPD, PointNetGPD, Random-grasp).
    pub model: &'static str,
    /// Where candidates are sampled.
    pub area: SamplingArea,
    /// How the executed candidate is picked.
    pub selection: Selection,
    /// Whether the instructions are the `one_best_part` sentences (see above).
    pub one_best_part: bool,
}

/// Table IV's seven rows, in the paper's order.
pub fn paper_configurations() -> Vec<Configuration> {
    use SamplingArea::{Global, PartGrounding};
    use Selection::{HighestScore, Random};
    let c = |model, area, selection, one_best_part| Configuration {
        model,
        area,
        selection,
        one_best_part,
    };
    vec![
        c("LangPartGPD", PartGrounding, HighestScore, false),
        c("LangPartGPD", PartGrounding, Random, false),
        c("LangPartGPD", PartGrounding, Random, true),
        c("LangPartGPD", PartGrounding, HighestScore, true),
        c("PointNetGPD", Global, HighestScore, false),
        c("Random-grasp", Global, Random, false),
        c("PointNetGPD", Global, HighestScore, true),
    ]
}

/// The index of the candidate to execute: the highest score (ties and NaN: the earliest
/// candidate wins, NaN never), or a uniform draw from `rng`. `None` without candidates.
pub fn select(
    candidates: usize,
    scores: &[f32],
    selection: Selection,
    rng: &mut Rng,
) -> Option<usize> {
    if candidates == 0 {
        return None;
    }
    match selection {
        Selection::Random => Some(rng.below(candidates as u64) as usize),
        Selection::HighestScore => {
            let mut best: Option<(usize, f32)> = None;
            for (i, &s) in scores.iter().take(candidates).enumerate() {
                if s.is_nan() {
                    continue;
                }
                if best.is_none_or(|(_, b)| s > b) {
                    best = Some((i, s));
                }
            }
            Some(best.map_or(0, |(i, _)| i))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn highest_score_takes_the_first_maximum_and_skips_nan() {
        let mut rng = Rng::from_u64(1);
        let s = [0.2, f32::NAN, 0.9, 0.9, 0.1];
        assert_eq!(select(5, &s, Selection::HighestScore, &mut rng), Some(2));
        assert_eq!(select(0, &s, Selection::HighestScore, &mut rng), None);
        let picks: Vec<usize> = (0..200)
            .filter_map(|_| select(5, &s, Selection::Random, &mut rng))
            .collect();
        assert!(picks.iter().all(|&i| i < 5));
        assert!((0..5).all(|i| picks.contains(&i)));
        let rows = paper_configurations();
        assert_eq!(rows.len(), 7);
        assert_eq!(rows.iter().filter(|r| r.one_best_part).count(), 3);
    }
}
