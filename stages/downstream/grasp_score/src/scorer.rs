//! The trained scorer as a detector uses it: a model plus the gripper whose closing region
//! it was trained on, scoring candidate grasps on a cloud in fixed-size batches.

use std::path::Path;

use candle_core::Device;
use langshape_geometry::gripper::GripperConfig;
use langshape_geometry::{Pose, SeedKey};

use crate::checkpoint::{CheckpointMeta, load_checkpoint};
use crate::crop::{CroppedGrasp, GraspCrop, crop_in_gripper};
use crate::model::{ScorerBatch, ScorerModel};
use crate::{ScoreError, ScorerConfig};

/// Crops per forward pass at inference. Fixed, so a grasp's score never depends on how many
/// candidates the caller passes.
pub const SCORE_BATCH: usize = 64;

/// The crop seed of candidate `index` under a caller's `seed` (independent of batching).
pub fn crop_seed(seed: u64, index: u64) -> u64 {
    SeedKey {
        build_seed: seed,
        stage: "grasp_score_crop",
        object_id: "",
        part: 0,
        index,
    }
    .seed()[0]
}

/// A scorer ready to score candidates.
pub struct Scorer {
    model: ScorerModel,
    gripper: GripperConfig,
    meta: Option<CheckpointMeta>,
}

impl Scorer {
    /// A scorer of an in-memory model (tests, a training loop's validation).
    pub fn new(model: ScorerModel, gripper: GripperConfig) -> Self {
        Self {
            model,
            gripper,
            meta: None,
        }
    }

    /// Loads a checkpoint folder written by `langshape train-scorer`, on the CPU.
    pub fn load(dir: &Path) -> Result<Self, ScoreError> {
        let (model, meta) = load_checkpoint(dir, &Device::Cpu)?;
        Ok(Self {
            model,
            gripper: meta.gripper.clone(),
            meta: Some(meta),
        })
    }

    /// The loaded network's configuration.
    pub fn config(&self) -> &ScorerConfig {
        &self.model.config
    }

    /// The loaded network.
    pub fn model(&self) -> &ScorerModel {
        &self.model
    }

    /// The gripper the crops use (the training data's).
    pub fn gripper(&self) -> &GripperConfig {
        &self.gripper
    }

    /// The checkpoint's metadata when loaded from one.
    pub fn meta(&self) -> Option<&CheckpointMeta> {
        self.meta.as_ref()
    }

    /// The crop of one candidate as the scorer sees it.
    pub fn crop(
        &self,
        cloud_points_m: &[[f32; 3]],
        cloud_from_grasp: &Pose,
        seed: u64,
    ) -> Result<CroppedGrasp, ScoreError> {
        crop_in_gripper(
            cloud_points_m,
            cloud_from_grasp,
            &self.gripper,
            self.model.config.num_points,
            seed,
        )
    }

    /// Success probabilities of ready crops, in order.
    pub fn score_crops(&self, crops: &[&GraspCrop]) -> Result<Vec<f32>, ScoreError> {
        let mut out = Vec::with_capacity(crops.len());
        for chunk in crops.chunks(SCORE_BATCH) {
            let batch = ScorerBatch::new(&self.model.config, chunk, None, self.model.device())?;
            out.extend(self.model.probabilities(&batch)?);
        }
        Ok(out)
    }

    /// Per candidate `cloud_from_grasp[i]` (grasp frame: x approach, y closing axis, origin
    /// between the pads, in the cloud's frame, metres): its success probability, or None
    /// when no cloud point lies between the fingers. Candidate i's crop is seeded by
    /// [`crop_seed`]`(seed, i)`, so the same inputs give the same values.
    pub fn score_checked(
        &self,
        cloud_points_m: &[[f32; 3]],
        cloud_from_grasp: &[Pose],
        seed: u64,
    ) -> Result<Vec<Option<f32>>, ScoreError> {
        let crops: Vec<CroppedGrasp> = cloud_from_grasp
            .iter()
            .enumerate()
            .map(|(i, g)| self.crop(cloud_points_m, g, crop_seed(seed, i as u64)))
            .collect::<Result<_, _>>()?;
        let ready: Vec<&GraspCrop> = crops.iter().filter_map(CroppedGrasp::crop).collect();
        let mut probs = self.score_crops(&ready)?.into_iter();
        Ok(crops
            .iter()
            .map(|c| c.crop().and_then(|_| probs.next()))
            .collect())
    }

    /// [`Scorer::score_checked`] with an empty crop scored 0 (nothing observed to grasp).
    pub fn score(
        &self,
        cloud_points_m: &[[f32; 3]],
        cloud_from_grasp: &[Pose],
        seed: u64,
    ) -> Result<Vec<f32>, ScoreError> {
        Ok(self
            .score_checked(cloud_points_m, cloud_from_grasp, seed)?
            .into_iter()
            .map(|p| p.unwrap_or(0.0))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::EncoderKind;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn scores_are_deterministic_and_empty_crops_get_none() {
        let mut config = ScorerConfig::new(EncoderKind::PointNet);
        config.num_points = 32;
        let model = ScorerModel::new(config, &Device::Cpu).unwrap();
        let scorer = Scorer::new(model, GripperConfig::default());
        let mut rng = langshape_geometry::Rng::from_u64(2);
        let cloud: Vec<[f32; 3]> = (0..500)
            .map(|_| {
                [
                    rng.range(-0.05, 0.05) as f32,
                    rng.range(-0.05, 0.05) as f32,
                    rng.range(-0.05, 0.05) as f32,
                ]
            })
            .collect();
        let mut grasps: Vec<Pose> = (0..70)
            .map(|i| {
                Pose::from_parts(
                    Translation3::new(0.0, 0.0, 0.0),
                    UnitQuaternion::from_euler_angles(0.1 * i as f64, 0.05 * i as f64, 0.0),
                )
            })
            .collect();
        grasps.insert(3, Pose::translation(1.0, 1.0, 1.0));
        let a = scorer.score_checked(&cloud, &grasps, 5).unwrap();
        assert_eq!(a.len(), 71);
        assert_eq!(a[3], None);
        assert!(a.iter().enumerate().all(|(i, p)| (i == 3) != p.is_some()));
        assert_eq!(a, scorer.score_checked(&cloud, &grasps, 5).unwrap());
        let s = scorer.score(&cloud, &grasps, 5).unwrap();
        assert_eq!(s[3], 0.0);
        assert_eq!(s[4], a[4].unwrap());
    }
}
