//! The scorer network on candle: a PointNet (default) or PointNet++ encoder of the grasp-frame
//! crop, an MLP to one logit of grasp success, BCE with logits and Adam.
//!
//! Every hidden layer is Linear, batch norm (PointNetGPD's, over the batch's points in the
//! shared MLP and over its crops in the head), ReLU.
//!
//! Input per point: its grasp-frame coordinates divided by `point_scale_m` (so the closing
//! region spans about +-1) and the approach vector in the cloud frame (the paper's
//! "approach concatenated with the in-hand cloud"), 6 channels. PointNet: shared MLP,
//! max-pool over points, MLP head. PointNet++: set-abstraction levels (FPS + ball query
//! computed once per crop on the CPU, entering the graph as `index_select` gathers), the last
//! one global, then the same head.
//!
//! Weights are initialised from `langshape_geometry::Rng` in sorted variable-name order
//! (candle's CPU generator cannot be seeded), the same scheme as the grounding model: a seed
//! gives the same weights on any machine.

use std::collections::HashMap;

use candle_core::{DType, Device, Module, Tensor, Var};
use candle_nn::{Linear, VarBuilder, VarMap};
use serde::{Deserialize, Serialize};

use langshape_nn::{Adam, AdamParams, Mlp};

use crate::ScoreError;
use crate::crop::GraspCrop;
use langshape_cloud::{ball_query, farthest_point_sample};

/// Channels per input point: scaled grasp-frame xyz + approach.
pub const INPUT_CHANNELS: usize = 6;

/// Which point encoder the scorer uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub enum EncoderKind {
    /// Shared MLP + max-pool (PointNetGPD's encoder).
    #[serde(rename = "pointnet")]
    PointNet,
    /// Single-scale-grouping set abstraction (the paper's choice for LangPartGPD).
    #[serde(rename = "pointnet++")]
    PointNetPlusPlus,
}

impl std::str::FromStr for EncoderKind {
    type Err = ScoreError;
    fn from_str(s: &str) -> Result<Self, ScoreError> {
        match s {
            "pointnet" => Ok(Self::PointNet),
            "pointnet++" | "pointnet_plus_plus" => Ok(Self::PointNetPlusPlus),
            other => Err(ScoreError::Config(format!(
                "encoder `{other}`: expected pointnet or pointnet++"
            ))),
        }
    }
}

/// One PointNet++ set-abstraction level: `npoint` FPS centres (None: one group of every
/// point, the global feature), balls of `radius` (scaled units, see `point_scale_m`) with
/// `nsample` members, and its shared MLP widths.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SaLevel {
    /// FPS centres of the level; `None`: one global group of every point.
    pub npoint: Option<usize>,
    /// Ball-query radius, in scaled units.
    pub radius: f32,
    /// Members per ball.
    pub nsample: usize,
    /// Widths of the level's shared MLP.
    pub mlp: Vec<usize>,
}

/// The whole network; serialised in a checkpoint so it can be rebuilt.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScorerConfig {
    /// The point encoder.
    pub encoder: EncoderKind,
    /// Points per crop (PointNetGPD: 500-1000 on dense clouds; a 4,096-point partial view
    /// puts a few hundred between the fingers).
    pub num_points: usize,
    /// PointNet: widths of the shared per-point MLP (its last width is the global feature).
    pub point_mlp: Vec<usize>,
    /// PointNet++: the set-abstraction levels, the last one global.
    pub sa: Vec<SaLevel>,
    /// Hidden widths of the head MLP before the logit.
    pub head_mlp: Vec<usize>,
    /// Grasp-frame coordinates are divided by this before entering the network (default half
    /// the default gripper's opening, 0.0425 m).
    pub point_scale_m: f32,
    /// Seed of the weight initialisation (the pipeline also derives its crop and batch streams
    /// from it).
    pub seed: u64,
    /// Batch norm after every hidden Linear (without it the network stays at ln 2 at the
    /// paper's lr 5e-3); off only in small test models.
    pub batch_norm: bool,
}

impl ScorerConfig {
    /// The default of an encoder: PointNet 6-64-128-256, or PointNet++ SA 64 / 16 centres at
    /// radii 0.25 / 0.5 (about 1 and 2 cm) then global; head 128-64; 256 points per crop.
    pub fn new(encoder: EncoderKind) -> Self {
        Self {
            encoder,
            num_points: 256,
            point_mlp: vec![64, 128, 256],
            sa: vec![
                SaLevel {
                    npoint: Some(64),
                    radius: 0.25,
                    nsample: 16,
                    mlp: vec![32, 32, 64],
                },
                SaLevel {
                    npoint: Some(16),
                    radius: 0.5,
                    nsample: 16,
                    mlp: vec![64, 64, 128],
                },
                SaLevel {
                    npoint: None,
                    radius: 0.0,
                    nsample: 0,
                    mlp: vec![128, 256],
                },
            ],
            head_mlp: vec![128, 64],
            point_scale_m: 0.0425,
            seed: 2026,
            batch_norm: true,
        }
    }

    /// Checks the layout of the chosen encoder, naming the problem.
    pub fn validate(&self) -> Result<(), ScoreError> {
        let bad = |m: String| Err(ScoreError::Config(m));
        if self.num_points == 0 {
            return bad("num_points must be > 0".into());
        }
        if !(self.point_scale_m.is_finite() && self.point_scale_m > 0.0) {
            return bad(format!(
                "point_scale_m must be > 0, got {}",
                self.point_scale_m
            ));
        }
        if self.head_mlp.contains(&0) || self.point_mlp.contains(&0) {
            return bad("MLP widths must be > 0".into());
        }
        match self.encoder {
            EncoderKind::PointNet => {
                if self.point_mlp.is_empty() {
                    return bad("the PointNet encoder needs point_mlp widths".into());
                }
            }
            EncoderKind::PointNetPlusPlus => {
                if self.sa.last().is_none_or(|l| l.npoint.is_some()) {
                    return bad("the last PointNet++ level must be global (npoint null)".into());
                }
                let mut prev = self.num_points;
                for (i, l) in self.sa.iter().enumerate() {
                    if l.mlp.is_empty() || l.mlp.contains(&0) {
                        return bad(format!("SA level {i} has an empty MLP"));
                    }
                    if let Some(s) = l.npoint {
                        if s == 0 || s > prev || l.nsample == 0 || l.radius <= 0.0 {
                            return bad(format!(
                                "SA level {i}: {s} centres of {prev} points, nsample {}, radius {}",
                                l.nsample, l.radius
                            ));
                        }
                        prev = s;
                    } else if i + 1 != self.sa.len() {
                        return bad(format!("SA level {i} is global but not the last"));
                    }
                }
            }
        }
        Ok(())
    }

    fn global_feature_dim(&self) -> usize {
        let last = match self.encoder {
            EncoderKind::PointNet => self.point_mlp.last(),
            EncoderKind::PointNetPlusPlus => self.sa.last().and_then(|l| l.mlp.last()),
        };
        last.copied().unwrap_or(INPUT_CHANNELS)
    }
}

/// A batch of crops as tensors (and for PointNet++ the per-level gathers).
#[derive(Debug)]
pub struct ScorerBatch {
    /// Crops in the batch.
    pub batch_size: usize,
    /// [B * N, 3] scaled grasp-frame coordinates
    xyz: Tensor,
    /// [B * N, 3] the approach of each point's crop
    approach: Tensor,
    /// PointNet++ only, per non-global level: centres [B * S, 3] and gathers [B * S * K] into
    /// the previous level's rows
    levels: Vec<(Tensor, Tensor)>,
    /// [B] in {0, 1}; None at inference
    pub target: Option<Tensor>,
}

impl ScorerBatch {
    /// `crops` from `crop_in_gripper` with `config.num_points` points each; `labels[b]` the
    /// grasp's success (training).
    pub fn new(
        config: &ScorerConfig,
        crops: &[&GraspCrop],
        labels: Option<&[bool]>,
        device: &Device,
    ) -> Result<Self, ScoreError> {
        config.validate()?;
        let b = crops.len();
        let n = config.num_points;
        if b == 0 || labels.is_some_and(|l| l.len() != b) {
            return Err(ScoreError::Shape(format!(
                "batch of {b} crops and {:?} labels",
                labels.map(<[bool]>::len)
            )));
        }
        let scale = 1.0 / config.point_scale_m;
        let mut scaled: Vec<Vec<[f32; 3]>> = Vec::with_capacity(b);
        let mut approach: Vec<f32> = Vec::with_capacity(b * n * 3);
        for c in crops {
            if c.points_in_grasp_m.len() != n {
                return Err(ScoreError::Shape(format!(
                    "a crop has {} points, the model takes {n}",
                    c.points_in_grasp_m.len()
                )));
            }
            scaled.push(
                c.points_in_grasp_m
                    .iter()
                    .map(|p| [p[0] * scale, p[1] * scale, p[2] * scale])
                    .collect(),
            );
            for _ in 0..n {
                approach.extend_from_slice(&c.approach_in_cloud);
            }
        }
        let mut levels = Vec::new();
        if config.encoder == EncoderKind::PointNetPlusPlus {
            let mut prev: Vec<Vec<[f32; 3]>> = scaled.clone();
            let mut prev_n = n;
            for l in &config.sa {
                let Some(s) = l.npoint else { break };
                let mut centres_flat: Vec<f32> = Vec::with_capacity(b * s * 3);
                let mut groups: Vec<u32> = Vec::with_capacity(b * s * l.nsample);
                let mut next = Vec::with_capacity(b);
                let mut centre_idx = vec![0u32; s];
                let mut scratch = vec![0f32; prev_n];
                let mut group = vec![0u32; s * l.nsample];
                for (bi, pts) in prev.iter().enumerate() {
                    farthest_point_sample(pts, &mut centre_idx, &mut scratch)?;
                    let centres: Vec<[f32; 3]> =
                        centre_idx.iter().map(|&i| pts[i as usize]).collect();
                    ball_query(pts, &centres, l.radius, l.nsample, &mut group)?;
                    let offset = (bi * prev_n) as u32;
                    groups.extend(group.iter().map(|&i| i + offset));
                    centres_flat.extend(centres.iter().flatten());
                    next.push(centres);
                }
                let len = groups.len();
                levels.push((
                    Tensor::from_vec(centres_flat, (b * s, 3), device)?,
                    Tensor::from_vec(groups, len, device)?,
                ));
                prev = next;
                prev_n = s;
            }
        }
        let xyz: Vec<f32> = scaled.iter().flatten().flatten().copied().collect();
        let target = match labels {
            Some(l) => Some(Tensor::from_vec(
                l.iter().map(|&y| if y { 1.0f32 } else { 0.0 }).collect(),
                b,
                device,
            )?),
            None => None,
        };
        Ok(Self {
            batch_size: b,
            xyz: Tensor::from_vec(xyz, (b * n, 3), device)?,
            approach: Tensor::from_vec(approach, (b * n, 3), device)?,
            levels,
            target,
        })
    }
}

/// Numerically stable mean binary cross-entropy of logits against {0, 1} targets:
/// max(x, 0) - x y + log(1 + exp(-|x|)).
pub fn bce_with_logits(logits: &Tensor, target: &Tensor) -> Result<Tensor, ScoreError> {
    let softplus = (logits.abs()?.neg()?.exp()? + 1.0)?.log()?;
    let loss = ((logits.relu()? - (logits * target)?)? + softplus)?;
    Ok(loss.mean_all()?)
}

/// The scorer network (its trainable variables live in `varmap`).
pub struct ScorerModel {
    /// The network's configuration.
    pub config: ScorerConfig,
    /// The trainable variables (and batch-norm running statistics), by name.
    pub varmap: VarMap,
    device: Device,
    /// PointNet: one MLP; PointNet++: one per SA level
    encoder: Vec<Mlp>,
    head: Mlp,
    logit: Linear,
}

impl ScorerModel {
    /// A freshly initialised model (seeded by `config.seed`).
    pub fn new(config: ScorerConfig, device: &Device) -> Result<Self, ScoreError> {
        config.validate()?;
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, device);
        let encoder = match config.encoder {
            EncoderKind::PointNet => vec![Mlp::new(
                INPUT_CHANNELS,
                &config.point_mlp,
                config.batch_norm,
                vb.pp("pointnet"),
            )?],
            EncoderKind::PointNetPlusPlus => {
                // level 0's features are the approach (3); every level adds relative xyz (3)
                let mut feat_dim = 3usize;
                let mut out = Vec::with_capacity(config.sa.len());
                for (i, l) in config.sa.iter().enumerate() {
                    out.push(Mlp::new(
                        3 + feat_dim,
                        &l.mlp,
                        config.batch_norm,
                        vb.pp(format!("sa{i}")),
                    )?);
                    feat_dim = *l.mlp.last().unwrap_or(&feat_dim);
                }
                out
            }
        };
        let global = config.global_feature_dim();
        let head = Mlp::new(global, &config.head_mlp, config.batch_norm, vb.pp("head"))?;
        let head_out = *config.head_mlp.last().unwrap_or(&global);
        let logit = candle_nn::linear(head_out, 1, vb.pp("logit"))?;
        let model = Self {
            config,
            varmap,
            device: device.clone(),
            encoder,
            head,
            logit,
        };
        model.reinitialise()?;
        Ok(model)
    }

    /// Overwrites every Linear variable from the config's seed, in sorted name order: weights
    /// [out, in] uniform in +-sqrt(6 / in) (He, for the ReLU layers), biases in +-1/sqrt(in).
    /// Batch-norm variables keep their constant start (scale 1, shift 0, running mean 0 and
    /// variance 1) and draw nothing, so the Linear weights match a model without them.
    fn reinitialise(&self) -> Result<(), ScoreError> {
        Ok(langshape_nn::seeded_init(
            &self.varmap,
            self.config.seed,
            &self.device,
        )?)
    }

    /// The device the network's tensors live on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Trainable variables sorted by name (a deterministic order for the optimiser).
    pub fn sorted_vars(&self) -> Result<Vec<(String, Var)>, ScoreError> {
        let data = self
            .varmap
            .data()
            .lock()
            .map_err(|_| ScoreError::Config("variable map lock poisoned".into()))?;
        let mut vars: Vec<(String, Var)> =
            data.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        Ok(vars)
    }

    /// Every variable's values by name, sorted (tests compare models with it).
    #[cfg(test)]
    pub(crate) fn named_values(&self) -> Vec<(String, Vec<f32>)> {
        self.sorted_vars()
            .unwrap()
            .into_iter()
            .map(|(n, v)| {
                let values = v
                    .as_tensor()
                    .flatten_all()
                    .unwrap()
                    .to_vec1::<f32>()
                    .unwrap();
                (n, values)
            })
            .collect()
    }

    /// The global feature of each crop, [B, C] (`train`: batch-norm batch statistics).
    fn encode(&self, batch: &ScorerBatch, train: bool) -> Result<Tensor, ScoreError> {
        let b = batch.batch_size;
        let n = self.config.num_points;
        match self.config.encoder {
            EncoderKind::PointNet => {
                let x = Tensor::cat(&[&batch.xyz, &batch.approach], 1)?;
                let y = self.encoder[0].forward(&x, train)?;
                let c = y.dim(1)?;
                Ok(y.reshape((b, n, c))?.max(1)?)
            }
            EncoderKind::PointNetPlusPlus => {
                let (mut xyz, mut feat, mut count) = (batch.xyz.clone(), batch.approach.clone(), n);
                for (i, (l, mlp)) in self.config.sa.iter().zip(&self.encoder).enumerate() {
                    match (l.npoint, batch.levels.get(i)) {
                        (Some(s), Some((centres, group))) => {
                            let k = l.nsample;
                            let grouped = xyz.index_select(group, 0)?.reshape((b * s, k, 3))?;
                            let rel = grouped
                                .broadcast_sub(&centres.reshape((b * s, 1, 3))?)?
                                .reshape((b * s * k, 3))?;
                            let x = Tensor::cat(&[&rel, &feat.index_select(group, 0)?], 1)?;
                            let y = mlp.forward(&x, train)?;
                            let c = y.dim(1)?;
                            feat = y.reshape((b * s, k, c))?.max(1)?;
                            xyz = centres.clone();
                            count = s;
                        }
                        (None, _) => {
                            // global: every point of the level, xyz relative to the origin
                            let x = Tensor::cat(&[&xyz, &feat], 1)?;
                            let y = mlp.forward(&x, train)?;
                            let c = y.dim(1)?;
                            return Ok(y.reshape((b, count, c))?.max(1)?);
                        }
                        (Some(_), None) => {
                            return Err(ScoreError::Shape(
                                "the batch was built for another encoder".into(),
                            ));
                        }
                    }
                }
                Err(ScoreError::Config(
                    "the last PointNet++ level must be global".into(),
                ))
            }
        }
    }

    /// Success logits [B] at inference (batch norm by its running statistics, so a crop's
    /// score does not depend on the rest of its batch).
    pub fn forward(&self, batch: &ScorerBatch) -> Result<Tensor, ScoreError> {
        self.forward_t(batch, false)
    }

    fn forward_t(&self, batch: &ScorerBatch, train: bool) -> Result<Tensor, ScoreError> {
        let g = self.encode(batch, train)?;
        let logits = self.logit.forward(&self.head.forward(&g, train)?)?;
        Ok(logits.reshape(batch.batch_size)?)
    }

    /// Mean BCE of a labelled batch in training mode: batch norm normalises by the batch's
    /// statistics and folds them into the running ones.
    pub fn loss(&self, batch: &ScorerBatch) -> Result<Tensor, ScoreError> {
        let target = batch
            .target
            .as_ref()
            .ok_or_else(|| ScoreError::Shape("the batch has no labels".into()))?;
        bce_with_logits(&self.forward_t(batch, true)?, target)
    }

    /// Success probabilities (sigmoid of the logits) per crop.
    pub fn probabilities(&self, batch: &ScorerBatch) -> Result<Vec<f32>, ScoreError> {
        Ok(candle_nn::ops::sigmoid(&self.forward(batch)?)?.to_vec1::<f32>()?)
    }
}

/// Adam as in the paper (no weight decay), with moments a checkpoint keeps
/// ([`langshape_nn::Adam`]), so a resumed training takes the steps an uninterrupted one would.
pub struct Trainer {
    /// The model being trained.
    pub model: ScorerModel,
    optimizer: Adam,
}

impl Trainer {
    /// Adam with PyTorch's betas and eps at `learning_rate`, over the model's sorted variables.
    pub fn new(model: ScorerModel, learning_rate: f64) -> Result<Self, ScoreError> {
        let optimizer = Adam::new(
            model.sorted_vars()?,
            AdamParams::with_learning_rate(learning_rate),
        )?;
        Ok(Self { model, optimizer })
    }

    /// One optimiser step on a labelled batch; returns the loss before the step.
    pub fn step(&mut self, batch: &ScorerBatch) -> Result<f32, ScoreError> {
        let loss = self.model.loss(batch)?;
        self.optimizer.backward_step(&loss)?;
        Ok(loss.to_scalar::<f32>()?)
    }

    /// The optimiser, for a checkpoint.
    pub fn optimizer(&self) -> &Adam {
        &self.optimizer
    }

    /// Restores moments a checkpoint saved after `steps` updates.
    pub fn restore_optimizer(
        &mut self,
        state: &HashMap<String, Tensor>,
        steps: u64,
    ) -> Result<(), ScoreError> {
        Ok(self.optimizer.load_state(state, steps)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use langshape_geometry::Rng;

    fn small(encoder: EncoderKind) -> ScorerConfig {
        let mut c = ScorerConfig::new(encoder);
        c.num_points = 64;
        c.point_mlp = vec![16, 32];
        c.sa = vec![
            SaLevel {
                npoint: Some(16),
                radius: 0.5,
                nsample: 8,
                mlp: vec![16, 32],
            },
            SaLevel {
                npoint: None,
                radius: 0.0,
                nsample: 0,
                mlp: vec![32],
            },
        ];
        c.head_mlp = vec![16];
        c.seed = 9;
        c
    }

    /// Eight crops: "good" ones have their points spread along the closing axis near the
    /// origin, "bad" ones a clump near the fingertips; the label is which.
    fn fixed_crops(n: usize) -> (Vec<GraspCrop>, Vec<bool>) {
        let mut rng = Rng::from_u64(4);
        let mut crops = Vec::new();
        let mut labels = Vec::new();
        for i in 0..8 {
            let good = i % 2 == 0;
            let pts = (0..n)
                .map(|_| {
                    if good {
                        [
                            rng.range(-0.005, 0.005) as f32,
                            rng.range(-0.03, 0.03) as f32,
                            rng.range(-0.01, 0.01) as f32,
                        ]
                    } else {
                        [
                            rng.range(0.0, 0.01) as f32,
                            rng.range(0.03, 0.04) as f32,
                            rng.range(-0.01, 0.01) as f32,
                        ]
                    }
                })
                .collect();
            crops.push(GraspCrop {
                points_in_grasp_m: pts,
                approach_in_cloud: [0.0, 0.0, if i % 4 < 2 { 1.0 } else { -1.0 }],
                points_inside: n,
            });
            labels.push(good);
        }
        (crops, labels)
    }

    fn batch(c: &ScorerConfig) -> ScorerBatch {
        let (crops, labels) = fixed_crops(c.num_points);
        let refs: Vec<&GraspCrop> = crops.iter().collect();
        ScorerBatch::new(c, &refs, Some(&labels), &Device::Cpu).unwrap()
    }

    #[test]
    fn forward_shapes_of_both_encoders_and_the_defaults() {
        for kind in [EncoderKind::PointNet, EncoderKind::PointNetPlusPlus] {
            let c = small(kind);
            let m = ScorerModel::new(c.clone(), &Device::Cpu).unwrap();
            let b = batch(&c);
            assert_eq!(m.forward(&b).unwrap().dims(), &[8]);
            let p = m.probabilities(&b).unwrap();
            assert!(p.iter().all(|&x| (0.0..=1.0).contains(&x)));
            let d = ScorerConfig::new(kind);
            let m = ScorerModel::new(d.clone(), &Device::Cpu).unwrap();
            assert_eq!(m.forward(&batch(&d)).unwrap().dims(), &[8]);
        }
        // a crop of the wrong size is refused
        let c = small(EncoderKind::PointNet);
        let (crops, _) = fixed_crops(10);
        let refs: Vec<&GraspCrop> = crops.iter().collect();
        assert!(ScorerBatch::new(&c, &refs, None, &Device::Cpu).is_err());
        let mut bad = small(EncoderKind::PointNetPlusPlus);
        bad.sa.pop();
        assert!(ScorerModel::new(bad, &Device::Cpu).is_err());
    }

    #[test]
    fn training_steps_reduce_the_loss() {
        for (kind, batch_norm) in [
            (EncoderKind::PointNet, true),
            (EncoderKind::PointNetPlusPlus, true),
            (EncoderKind::PointNet, false),
        ] {
            let mut c = small(kind);
            c.batch_norm = batch_norm;
            let b = batch(&c);
            let mut t = Trainer::new(ScorerModel::new(c, &Device::Cpu).unwrap(), 5e-3).unwrap();
            let first = t.step(&b).unwrap();
            let mut last = first;
            for _ in 0..30 {
                last = t.step(&b).unwrap();
            }
            assert!(first.is_finite() && last.is_finite());
            assert!(last < 0.5 * first, "{kind:?}: loss {first} -> {last}");
        }
    }

    #[test]
    fn batch_norm_scores_a_crop_alone_as_in_its_batch_and_learns_running_statistics() {
        let c = small(EncoderKind::PointNet);
        let b = batch(&c);
        let mut t = Trainer::new(ScorerModel::new(c.clone(), &Device::Cpu).unwrap(), 5e-3).unwrap();
        for _ in 0..5 {
            t.step(&b).unwrap();
        }
        let vars = t.model.sorted_vars().unwrap();
        let running = |suffix: &str| -> Vec<f32> {
            let (_, v) = vars
                .iter()
                .find(|(n, _)| n == &format!("pointnet.bn0.{suffix}"))
                .unwrap();
            v.as_tensor().to_vec1::<f32>().unwrap()
        };
        // Training moved the running statistics off their start (mean 0, variance 1).
        assert!(running("running_mean").iter().any(|m| m.abs() > 1e-4));
        assert!(
            running("running_var")
                .iter()
                .all(|v| v.is_finite() && *v >= 0.0)
        );
        assert!(
            running("running_var")
                .iter()
                .any(|v| (v - 1.0).abs() > 1e-4)
        );
        // Inference uses them: the first crop scores the same alone as in its batch of 8.
        let all = t.model.probabilities(&b).unwrap();
        let (crops, _) = fixed_crops(c.num_points);
        let alone = ScorerBatch::new(&c, &[&crops[0]], None, &Device::Cpu).unwrap();
        let one = t.model.probabilities(&alone).unwrap();
        assert!((one[0] - all[0]).abs() < 1e-5, "{} vs {}", one[0], all[0]);
        // A one-crop training batch is normalised without a NaN anywhere.
        let (_, labels) = fixed_crops(c.num_points);
        let single = ScorerBatch::new(&c, &[&crops[0]], Some(&labels[..1]), &Device::Cpu).unwrap();
        assert!(t.step(&single).unwrap().is_finite());
        assert!(
            t.model
                .probabilities(&b)
                .unwrap()
                .iter()
                .all(|p| p.is_finite())
        );
    }

    #[test]
    fn batch_norm_adds_its_variables_and_leaves_the_linear_init_alone() {
        let mut plain = small(EncoderKind::PointNet);
        plain.batch_norm = false;
        let m = ScorerModel::new(plain, &Device::Cpu).unwrap();
        let names: Vec<String> = m
            .sorted_vars()
            .unwrap()
            .into_iter()
            .map(|(n, _)| n)
            .collect();
        assert!(names.iter().all(|n| !n.contains(".bn")), "{names:?}");
        let new = ScorerModel::new(small(EncoderKind::PointNet), &Device::Cpu).unwrap();
        let linear = |m: &ScorerModel| -> Vec<(String, Vec<f32>)> {
            let mut w = m.named_values();
            w.retain(|(n, _)| !n.contains(".bn"));
            w
        };
        assert_eq!(linear(&m), linear(&new));
        assert!(new.sorted_vars().unwrap().len() > names.len());
    }

    #[test]
    fn same_seed_same_weights() {
        let c = small(EncoderKind::PointNetPlusPlus);
        let b = batch(&c);
        let weights = |seed: u64| -> Vec<(String, Vec<f32>)> {
            let mut c = c.clone();
            c.seed = seed;
            let mut t = Trainer::new(ScorerModel::new(c, &Device::Cpu).unwrap(), 1e-3).unwrap();
            for _ in 0..3 {
                t.step(&b).unwrap();
            }
            t.model.named_values()
        };
        let a = weights(5);
        assert_eq!(a, weights(5));
        assert_ne!(a, weights(6));
    }

    #[test]
    fn a_training_resumed_from_its_checkpoint_takes_the_uninterrupted_steps() {
        use crate::checkpoint::{
            CheckpointInfo, load_checkpoint, load_optimizer_state, save_checkpoint,
        };
        let c = small(EncoderKind::PointNet);
        let b = batch(&c);
        let trainer = || Trainer::new(ScorerModel::new(c.clone(), &Device::Cpu).unwrap(), 5e-3);
        let mut straight = trainer().unwrap();
        for _ in 0..6 {
            straight.step(&b).unwrap();
        }
        let resumed = |with_moments: bool| {
            let mut t = trainer().unwrap();
            for _ in 0..3 {
                t.step(&b).unwrap();
            }
            let dir = tempfile::tempdir().unwrap();
            let info = CheckpointInfo {
                dataset_fingerprint: "d",
                epoch: 1,
                step: 3,
                training: serde_json::Value::Null,
            };
            let optimizer = with_moments.then(|| t.optimizer());
            save_checkpoint(&t.model, optimizer, &Default::default(), dir.path(), info).unwrap();
            let (model, meta) = load_checkpoint(dir.path(), &Device::Cpu).unwrap();
            let mut t = Trainer::new(model, 5e-3).unwrap();
            if let Some(state) = load_optimizer_state(dir.path(), &meta, &Device::Cpu).unwrap() {
                t.restore_optimizer(&state, meta.step).unwrap();
            }
            for _ in 0..3 {
                t.step(&b).unwrap();
            }
            t.model.named_values()
        };
        assert_eq!(resumed(true), straight.model.named_values());
        // Restarting Adam's moments (what candle-nn's AdamW allowed) lands elsewhere.
        assert_ne!(resumed(false), straight.model.named_values());
    }

    #[test]
    fn bce_matches_the_formula() {
        let x = Tensor::new(&[-2.0f32, 0.0, 3.0], &Device::Cpu).unwrap();
        let y = Tensor::new(&[0.0f32, 1.0, 1.0], &Device::Cpu).unwrap();
        let got = bce_with_logits(&x, &y).unwrap().to_scalar::<f32>().unwrap();
        let sig = |v: f64| 1.0 / (1.0 + (-v).exp());
        let expect = (-(1.0 - sig(-2.0)).ln() - sig(0.0).ln() - sig(3.0).ln()) / 3.0;
        assert!((f64::from(got) - expect).abs() < 1e-5);
    }

    #[test]
    fn encoder_names_parse() {
        assert_eq!(
            "pointnet".parse::<EncoderKind>().unwrap(),
            EncoderKind::PointNet
        );
        assert_eq!(
            "pointnet++".parse::<EncoderKind>().unwrap(),
            EncoderKind::PointNetPlusPlus
        );
        assert!("resnet".parse::<EncoderKind>().is_err());
        // checkpoints and reports spell them as the CLI does
        let json = serde_json::to_string(&EncoderKind::PointNetPlusPlus).unwrap();
        assert_eq!(json, "\"pointnet++\"");
    }
}
