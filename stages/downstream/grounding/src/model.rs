//! The grounding network on candle: PointNet++ (single-scale grouping) point encoder, the
//! sentence head, the fusion MLP with a per-point logit, BCE loss and Adam.
//!
//! Sampling and grouping indices depend only on coordinates, never on weights, so they are
//! computed once per cloud on the CPU ([`PointHierarchy`], `langshape_cloud`) and enter the
//! graph as `index_select` gathers: gradients flow through the gathered features, not the
//! indices, exactly as in the reference PointNet++.
//!
//! Weights are initialised from our own seeded generator (`langshape_geometry::Rng`) in
//! sorted variable-name order, because candle's CPU generator cannot be seeded; the same seed
//! therefore gives the same weights on any machine.

use candle_core::{DType, Device, Module, Tensor, Var};
use candle_nn::{Linear, VarBuilder, VarMap};
use serde::{Deserialize, Serialize};

use langshape_nn::Mlp;

use crate::GroundingError;
use langshape_cloud::{ball_query, farthest_point_sample, three_nn_weights};
use langshape_nn::{Adam, AdamParams};

/// One set-abstraction level: `npoint` FPS centres (None: one group of all points, the
/// global feature), balls of `radius` (unit-sphere units) with `nsample` neighbours, and
/// the widths of its shared MLP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SaConfig {
    /// FPS centres of the level; `None`: one global group of every point
    pub npoint: Option<usize>,
    /// ball-query radius, in unit-sphere units
    pub radius: f32,
    /// neighbours per ball
    pub nsample: usize,
    /// widths of the level's shared MLP
    pub mlp: Vec<usize>,
}

/// One feature-propagation level: the widths of its shared MLP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FpConfig {
    /// widths of the level's shared MLP
    pub mlp: Vec<usize>,
}

/// The whole network. Serialised beside a checkpoint so a model can be rebuilt from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundingConfig {
    /// points per cloud fed to the network (the paper: 2,048)
    pub num_points: usize,
    /// set-abstraction levels, fine to coarse, the last one global
    pub sa: Vec<SaConfig>,
    /// coarse to fine: `fp[0]` lifts the last SA level to the one before, the last to the input
    pub fp: Vec<FpConfig>,
    /// width of the frozen sentence encoder's embedding (MiniLM-L6: 384, BERT-base: 768)
    pub text_embedding_dim: usize,
    /// the two sentence FC layers: hidden width, then the sentence feature width (128)
    pub text_hidden_dim: usize,
    /// the sentence feature width, concatenated to every point's feature
    pub sentence_feature_dim: usize,
    /// hidden widths of the fusion MLP before the per-point logit
    pub fusion_mlp: Vec<usize>,
    /// seeds the weights ([`seeded_init`])
    pub seed: u64,
    /// Batch norm after every shared-MLP Linear (SA, FP and fusion levels; not the sentence
    /// FCs or the logit), as in the reference PointNet++; on in every trained model
    /// (docs/decisions), off only in small test models.
    pub batch_norm: bool,
}

impl GroundingConfig {
    /// The default for 2,048-point clouds: the PointNet++ SSG part-segmentation layout
    /// (512 / 128 / global centres, radii 0.2 / 0.4) with narrower MLPs so that CPU training
    /// fits the hour; per-point features are 128-d as in the paper.
    pub fn paper_2048(text_embedding_dim: usize) -> Self {
        Self {
            num_points: 2048,
            sa: vec![
                SaConfig {
                    npoint: Some(512),
                    radius: 0.2,
                    nsample: 32,
                    mlp: vec![32, 32, 64],
                },
                SaConfig {
                    npoint: Some(128),
                    radius: 0.4,
                    nsample: 32,
                    mlp: vec![64, 64, 128],
                },
                SaConfig {
                    npoint: None,
                    radius: 0.0,
                    nsample: 0,
                    mlp: vec![128, 256],
                },
            ],
            fp: vec![
                FpConfig {
                    mlp: vec![256, 128],
                },
                FpConfig {
                    mlp: vec![128, 128],
                },
                FpConfig {
                    mlp: vec![128, 128],
                },
            ],
            text_embedding_dim,
            text_hidden_dim: 256,
            sentence_feature_dim: 128,
            fusion_mlp: vec![128, 64],
            seed: 2026,
            batch_norm: true,
        }
    }

    /// The per-point feature width (the last FP level's last width).
    pub fn point_feature_dim(&self) -> Result<usize, GroundingError> {
        self.fp
            .last()
            .and_then(|f| f.mlp.last())
            .copied()
            .ok_or_else(|| GroundingError::Config("the last FP level has no MLP".into()))
    }

    fn validate(&self) -> Result<(), GroundingError> {
        if self.sa.is_empty() || self.fp.len() != self.sa.len() {
            return Err(GroundingError::Config(format!(
                "{} SA levels need as many FP levels, got {}",
                self.sa.len(),
                self.fp.len()
            )));
        }
        let mut prev = self.num_points;
        for (i, sa) in self.sa.iter().enumerate() {
            if sa.mlp.is_empty() || self.fp[i].mlp.is_empty() {
                return Err(GroundingError::Config(format!(
                    "level {i} has an empty MLP"
                )));
            }
            match sa.npoint {
                Some(s) if s == 0 || s > prev || sa.nsample == 0 || sa.radius <= 0.0 => {
                    return Err(GroundingError::Config(format!(
                        "SA level {i}: {s} centres of {prev} points, nsample {}, radius {}",
                        sa.nsample, sa.radius
                    )));
                }
                Some(s) => prev = s,
                None => prev = 1,
            }
        }
        Ok(())
    }

    /// Centres per SA level (1 for a global level).
    fn level_sizes(&self) -> Vec<usize> {
        let mut sizes = vec![self.num_points];
        for sa in &self.sa {
            sizes.push(sa.npoint.unwrap_or(1));
        }
        sizes
    }
}

/// Centres the cloud on its centroid and scales it into the unit sphere, the frame the radii
/// of [`SaConfig`] are in (the paper's clouds are object-size, metres).
pub fn normalize_unit_sphere(points_m: &[[f32; 3]]) -> Vec<[f32; 3]> {
    if points_m.is_empty() {
        return Vec::new();
    }
    let n = points_m.len() as f64;
    let mut c = [0f64; 3];
    for p in points_m {
        for k in 0..3 {
            c[k] += f64::from(p[k]) / n;
        }
    }
    let centred: Vec<[f64; 3]> = points_m
        .iter()
        .map(|p| {
            [
                f64::from(p[0]) - c[0],
                f64::from(p[1]) - c[1],
                f64::from(p[2]) - c[2],
            ]
        })
        .collect();
    let r = centred
        .iter()
        .map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt())
        .fold(0.0f64, f64::max);
    // a single point (or all equal) stays at the origin instead of dividing by zero
    let s = if r > 0.0 { 1.0 / r } else { 1.0 };
    centred
        .iter()
        .map(|p| [(p[0] * s) as f32, (p[1] * s) as f32, (p[2] * s) as f32])
        .collect()
}

/// The sampling and grouping indices of one cloud for every level of a config.
#[derive(Debug, Clone)]
pub struct PointHierarchy {
    /// coordinates per level: level 0 = the input cloud, level i+1 = SA level i's centres
    pub xyz: Vec<Vec<[f32; 3]>>,
    /// per SA level: `npoint * nsample` indices into the previous level (empty for global)
    pub groups: Vec<Vec<u32>>,
    /// per FP level (coarse to fine): 3 indices into the coarse level per fine point
    pub interp_index: Vec<Vec<u32>>,
    /// per FP level: the 3 inverse-distance weights of each fine point, normalised
    pub interp_weight: Vec<Vec<f32>>,
}

impl PointHierarchy {
    /// Samples and groups a unit-sphere cloud of exactly `config.num_points` points.
    pub fn build(cloud: &[[f32; 3]], config: &GroundingConfig) -> Result<Self, GroundingError> {
        config.validate()?;
        if cloud.len() != config.num_points {
            return Err(GroundingError::Shape(format!(
                "cloud has {} points, the model takes {}",
                cloud.len(),
                config.num_points
            )));
        }
        let mut xyz = vec![cloud.to_vec()];
        let mut groups = Vec::with_capacity(config.sa.len());
        let mut scratch = Vec::new();
        for sa in &config.sa {
            let prev = &xyz[xyz.len() - 1];
            match sa.npoint {
                Some(s) => {
                    let mut centres_idx = vec![0u32; s];
                    scratch.resize(prev.len(), 0.0);
                    farthest_point_sample(prev, &mut centres_idx, &mut scratch)?;
                    let centres: Vec<[f32; 3]> =
                        centres_idx.iter().map(|&i| prev[i as usize]).collect();
                    let mut group = vec![0u32; s * sa.nsample];
                    ball_query(prev, &centres, sa.radius, sa.nsample, &mut group)?;
                    groups.push(group);
                    xyz.push(centres);
                }
                None => {
                    groups.push(Vec::new());
                    // the global level's single centre sits at the origin (reference impl)
                    xyz.push(vec![[0.0; 3]]);
                }
            }
        }
        let levels = xyz.len();
        let mut interp_index = Vec::with_capacity(config.fp.len());
        let mut interp_weight = Vec::with_capacity(config.fp.len());
        for l in (1..levels).rev() {
            let (coarse, fine) = (&xyz[l], &xyz[l - 1]);
            let mut idx = vec![0u32; 3 * fine.len()];
            let mut w = vec![0f32; 3 * fine.len()];
            three_nn_weights(fine, coarse, &mut idx, &mut w)?;
            interp_index.push(idx);
            interp_weight.push(w);
        }
        Ok(Self {
            xyz,
            groups,
            interp_index,
            interp_weight,
        })
    }
}

/// A batch ready for the network: hierarchies, the flattened gathers with batch offsets, the
/// frozen sentence embeddings and the instructed-part masks.
#[derive(Debug)]
pub struct GroundingBatch {
    /// clouds in the batch
    pub batch_size: usize,
    /// per level: [B * n_level, 3] coordinates
    xyz: Vec<Tensor>,
    /// per SA level: [B * S * K] gather indices into the previous level's rows
    groups: Vec<Option<Tensor>>,
    /// per FP level: [B * n_fine * 3] indices and [B * n_fine, 3, 1] weights
    interp: Vec<(Tensor, Tensor)>,
    /// [B, text_embedding_dim]
    pub sentence_embedding: Tensor,
    /// [B, N] in {0, 1}; None at inference
    pub target: Option<Tensor>,
}

impl GroundingBatch {
    /// `hierarchies[b]` from [`PointHierarchy::build`], `sentence_embeddings[b]` the frozen
    /// encoder's output for its instruction, `masks[b]` (training) the instructed part.
    pub fn new(
        config: &GroundingConfig,
        hierarchies: &[PointHierarchy],
        sentence_embeddings: &[Vec<f32>],
        masks: Option<&[Vec<bool>]>,
        device: &Device,
    ) -> Result<Self, GroundingError> {
        let b = hierarchies.len();
        if b == 0 || sentence_embeddings.len() != b || masks.is_some_and(|m| m.len() != b) {
            return Err(GroundingError::Shape(format!(
                "batch of {b} clouds, {} sentences, {:?} masks",
                sentence_embeddings.len(),
                masks.map(<[Vec<bool>]>::len)
            )));
        }
        let sizes = config.level_sizes();
        let mut xyz = Vec::with_capacity(sizes.len());
        for (l, &n) in sizes.iter().enumerate() {
            let mut flat: Vec<f32> = Vec::with_capacity(b * n * 3);
            for h in hierarchies {
                if h.xyz.len() != sizes.len() || h.xyz[l].len() != n {
                    return Err(GroundingError::Shape(
                        "a hierarchy was built for another config".into(),
                    ));
                }
                flat.extend(h.xyz[l].iter().flatten());
            }
            xyz.push(Tensor::from_vec(flat, (b * n, 3), device)?);
        }
        let mut groups = Vec::with_capacity(config.sa.len());
        for (l, sa) in config.sa.iter().enumerate() {
            if sa.npoint.is_none() {
                groups.push(None);
                continue;
            }
            let prev = sizes[l] as u32;
            let mut flat: Vec<u32> = Vec::with_capacity(b * hierarchies[0].groups[l].len());
            for (bi, h) in hierarchies.iter().enumerate() {
                let offset = bi as u32 * prev;
                flat.extend(h.groups[l].iter().map(|&i| i + offset));
            }
            let len = flat.len();
            groups.push(Some(Tensor::from_vec(flat, len, device)?));
        }
        let mut interp = Vec::with_capacity(config.fp.len());
        for f in 0..config.fp.len() {
            let coarse = sizes[sizes.len() - 1 - f] as u32;
            let fine = sizes[sizes.len() - 2 - f];
            let mut idx = Vec::with_capacity(b * fine * 3);
            let mut w = Vec::with_capacity(b * fine * 3);
            for (bi, h) in hierarchies.iter().enumerate() {
                let offset = bi as u32 * coarse;
                idx.extend(h.interp_index[f].iter().map(|&i| i + offset));
                w.extend_from_slice(&h.interp_weight[f]);
            }
            let len = idx.len();
            interp.push((
                Tensor::from_vec(idx, len, device)?,
                Tensor::from_vec(w, (b * fine, 3, 1), device)?,
            ));
        }
        let dim = config.text_embedding_dim;
        if sentence_embeddings.iter().any(|e| e.len() != dim) {
            return Err(GroundingError::Shape(format!(
                "sentence embeddings must be {dim}-d"
            )));
        }
        let sentence_embedding = Tensor::from_vec(
            sentence_embeddings
                .iter()
                .flatten()
                .copied()
                .collect::<Vec<f32>>(),
            (b, dim),
            device,
        )?;
        let n = config.num_points;
        let target = match masks {
            Some(masks) => {
                if masks.iter().any(|m| m.len() != n) {
                    return Err(GroundingError::Shape(format!("masks must have {n} points")));
                }
                let flat: Vec<f32> = masks
                    .iter()
                    .flatten()
                    .map(|&m| if m { 1.0 } else { 0.0 })
                    .collect();
                Some(Tensor::from_vec(flat, (b, n), device)?)
            }
            None => None,
        };
        Ok(Self {
            batch_size: b,
            xyz,
            groups,
            interp,
            sentence_embedding,
            target,
        })
    }
}

/// Numerically stable mean binary cross-entropy of logits against {0, 1} targets:
/// max(x, 0) - x y + log(1 + exp(-|x|)).
pub fn bce_with_logits(logits: &Tensor, target: &Tensor) -> Result<Tensor, GroundingError> {
    let softplus = (logits.abs()?.neg()?.exp()? + 1.0)?.log()?;
    let loss = ((logits.relu()? - (logits * target)?)? + softplus)?;
    Ok(loss.mean_all()?)
}

/// The grounding network (its trainable variables live in `varmap`).
pub struct GroundingModel {
    /// the network's configuration
    pub config: GroundingConfig,
    /// the trainable variables (and batch-norm running statistics), by name
    pub varmap: VarMap,
    device: Device,
    sa: Vec<Mlp>,
    fp: Vec<Mlp>,
    text_fc1: Linear,
    text_fc2: Linear,
    fusion: Mlp,
    head: Linear,
}

impl GroundingModel {
    /// A freshly initialised model (seeded by `config.seed`).
    pub fn new(config: GroundingConfig, device: &Device) -> Result<Self, GroundingError> {
        config.validate()?;
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, device);
        // Level feature widths: level 0 carries its xyz as features (no normals), so SA1 sees
        // relative xyz + xyz and FP1 concatenates the propagated feature with xyz.
        let mut level_dims = vec![3usize];
        let mut sa = Vec::with_capacity(config.sa.len());
        for (i, s) in config.sa.iter().enumerate() {
            let in_dim = 3 + level_dims[i];
            sa.push(Mlp::new(
                in_dim,
                &s.mlp,
                config.batch_norm,
                vb.pp(format!("sa{i}")),
            )?);
            level_dims.push(*s.mlp.last().unwrap_or(&in_dim));
        }
        let mut fp = Vec::with_capacity(config.fp.len());
        let mut coarse_dim = level_dims[level_dims.len() - 1];
        for (f, fc) in config.fp.iter().enumerate() {
            let skip_dim = level_dims[level_dims.len() - 2 - f];
            fp.push(Mlp::new(
                coarse_dim + skip_dim,
                &fc.mlp,
                config.batch_norm,
                vb.pp(format!("fp{f}")),
            )?);
            coarse_dim = *fc.mlp.last().unwrap_or(&coarse_dim);
        }
        let text_fc1 = candle_nn::linear(
            config.text_embedding_dim,
            config.text_hidden_dim,
            vb.pp("text_fc1"),
        )?;
        let text_fc2 = candle_nn::linear(
            config.text_hidden_dim,
            config.sentence_feature_dim,
            vb.pp("text_fc2"),
        )?;
        let fusion_in = config.point_feature_dim()? + config.sentence_feature_dim;
        let fusion = Mlp::new(
            fusion_in,
            &config.fusion_mlp,
            config.batch_norm,
            vb.pp("fusion"),
        )?;
        let head_in = *config.fusion_mlp.last().unwrap_or(&fusion_in);
        let head = candle_nn::linear(head_in, 1, vb.pp("head"))?;
        let model = Self {
            config,
            varmap,
            device: device.clone(),
            sa,
            fp,
            text_fc1,
            text_fc2,
            fusion,
            head,
        };
        model.reinitialise()?;
        Ok(model)
    }

    /// Overwrites every variable from the config's seed (see [`seeded_init`]).
    fn reinitialise(&self) -> Result<(), GroundingError> {
        seeded_init(&self.varmap, self.config.seed, &self.device)
    }

    /// The device the network's tensors live on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Trainable variables sorted by name (a deterministic order for the optimiser).
    pub fn sorted_vars(&self) -> Result<Vec<(String, Var)>, GroundingError> {
        let data = self
            .varmap
            .data()
            .lock()
            .map_err(|_| GroundingError::Config("variable map lock poisoned".into()))?;
        let mut vars: Vec<(String, Var)> =
            data.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        Ok(vars)
    }

    /// Per-point features [B, N, point_feature_dim] at inference (batch norm by its running
    /// statistics).
    pub fn point_features(&self, batch: &GroundingBatch) -> Result<Tensor, GroundingError> {
        self.point_features_t(batch, false)
    }

    /// [`Self::point_features`]; `train`: batch norm by the batch's statistics, folded into
    /// the running ones.
    pub fn point_features_t(
        &self,
        batch: &GroundingBatch,
        train: bool,
    ) -> Result<Tensor, GroundingError> {
        let b = batch.batch_size;
        let sizes = self.config.level_sizes();
        // features per level as [B * n_level, C]
        let mut feats: Vec<Tensor> = vec![batch.xyz[0].clone()];
        for (l, (sa_cfg, mlp)) in self.config.sa.iter().zip(&self.sa).enumerate() {
            let (prev_xyz, prev_feat) = (&batch.xyz[l], &feats[l]);
            let out = match (&batch.groups[l], sa_cfg.npoint) {
                (Some(group), Some(s)) => {
                    let k = sa_cfg.nsample;
                    let grouped_xyz = prev_xyz.index_select(group, 0)?.reshape((b * s, k, 3))?;
                    let centres = batch.xyz[l + 1].reshape((b * s, 1, 3))?;
                    let rel = grouped_xyz
                        .broadcast_sub(&centres)?
                        .reshape((b * s * k, 3))?;
                    let grouped_feat = prev_feat.index_select(group, 0)?;
                    let x = Tensor::cat(&[&rel, &grouped_feat], 1)?;
                    let y = mlp.forward(&x, train)?;
                    let c = y.dim(1)?;
                    y.reshape((b * s, k, c))?.max(1)?
                }
                _ => {
                    // global level: every point of the level, xyz relative to the origin centre
                    let n = sizes[l];
                    let x = Tensor::cat(&[prev_xyz, prev_feat], 1)?;
                    let y = mlp.forward(&x, train)?;
                    let c = y.dim(1)?;
                    y.reshape((b, n, c))?.max(1)?
                }
            };
            feats.push(out);
        }
        let mut coarse = feats[feats.len() - 1].clone();
        for (f, mlp) in self.fp.iter().enumerate() {
            let fine_level = sizes.len() - 2 - f;
            let n_fine = sizes[fine_level];
            let (idx, w) = &batch.interp[f];
            let c = coarse.dim(1)?;
            let gathered = coarse.index_select(idx, 0)?.reshape((b * n_fine, 3, c))?;
            let interpolated = gathered.broadcast_mul(w)?.sum(1)?;
            let x = Tensor::cat(&[&interpolated, &feats[fine_level]], 1)?;
            coarse = mlp.forward(&x, train)?;
        }
        let c = coarse.dim(1)?;
        Ok(coarse.reshape((b, sizes[0], c))?)
    }

    /// The 128-d sentence feature [B, sentence_feature_dim] from frozen embeddings.
    pub fn sentence_features(&self, embedding: &Tensor) -> Result<Tensor, GroundingError> {
        Ok(self
            .text_fc2
            .forward(&self.text_fc1.forward(embedding)?.relu()?)?)
    }

    /// Per-point logits [B, N] of belonging to the instructed part, at inference.
    pub fn forward(&self, batch: &GroundingBatch) -> Result<Tensor, GroundingError> {
        self.forward_t(batch, false)
    }

    fn forward_t(&self, batch: &GroundingBatch, train: bool) -> Result<Tensor, GroundingError> {
        let points = self.point_features_t(batch, train)?;
        let (b, n, c) = points.dims3()?;
        let sentence = self.sentence_features(&batch.sentence_embedding)?;
        let d = sentence.dim(1)?;
        // repeat the sentence feature for every point, concatenate, fuse
        let repeated = sentence
            .unsqueeze(1)?
            .broadcast_as((b, n, d))?
            .contiguous()?;
        let x = Tensor::cat(&[&points, &repeated], 2)?.reshape((b * n, c + d))?;
        let logits = self.head.forward(&self.fusion.forward(&x, train)?)?;
        Ok(logits.reshape((b, n))?)
    }

    /// Mean BCE of a labelled batch, in training mode.
    pub fn loss(&self, batch: &GroundingBatch) -> Result<Tensor, GroundingError> {
        let target = batch
            .target
            .as_ref()
            .ok_or_else(|| GroundingError::Shape("the batch has no masks".into()))?;
        bce_with_logits(&self.forward_t(batch, true)?, target)
    }

    /// Predicted masks (logit > 0, i.e. probability > 0.5) per cloud.
    pub fn predict(&self, batch: &GroundingBatch) -> Result<Vec<Vec<bool>>, GroundingError> {
        let logits = self.forward(batch)?.to_vec2::<f32>()?;
        Ok(logits
            .into_iter()
            .map(|row| row.into_iter().map(|x| x > 0.0).collect())
            .collect())
    }
}

/// Overwrites every variable of `varmap` from `seed` ([`langshape_nn::seeded_init`]'s
/// scheme, shared with the grasp scorer).
pub fn seeded_init(varmap: &VarMap, seed: u64, device: &Device) -> Result<(), GroundingError> {
    Ok(langshape_nn::seeded_init(varmap, seed, device)?)
}

/// The model with its Adam optimiser (the paper's; no weight decay).
pub struct Trainer {
    /// The model being trained.
    pub model: GroundingModel,
    /// Adam over the model's sorted variables.
    pub optimizer: Adam,
}

impl Trainer {
    /// Adam with PyTorch's betas and eps at `learning_rate`, over the model's sorted variables.
    pub fn new(model: GroundingModel, learning_rate: f64) -> Result<Self, GroundingError> {
        let optimizer = Adam::new(
            model.sorted_vars()?,
            AdamParams::with_learning_rate(learning_rate),
        )?;
        Ok(Self { model, optimizer })
    }

    /// One optimiser step on a batch; returns the loss before the step.
    pub fn step(&mut self, batch: &GroundingBatch) -> Result<f32, GroundingError> {
        let loss = self.model.loss(batch)?;
        self.optimizer.backward_step(&loss)?;
        Ok(loss.to_scalar::<f32>()?)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use langshape_geometry::Rng;

    /// A small config so the tests run in a second on CPU.
    fn tiny_config() -> GroundingConfig {
        GroundingConfig {
            num_points: 256,
            sa: vec![
                SaConfig {
                    npoint: Some(64),
                    radius: 0.3,
                    nsample: 8,
                    mlp: vec![16, 32],
                },
                SaConfig {
                    npoint: Some(16),
                    radius: 0.6,
                    nsample: 8,
                    mlp: vec![32, 64],
                },
                SaConfig {
                    npoint: None,
                    radius: 0.0,
                    nsample: 0,
                    mlp: vec![64],
                },
            ],
            fp: vec![
                FpConfig { mlp: vec![64] },
                FpConfig { mlp: vec![32] },
                FpConfig { mlp: vec![32, 32] },
            ],
            text_embedding_dim: 24,
            text_hidden_dim: 32,
            sentence_feature_dim: 16,
            fusion_mlp: vec![32],
            seed: 7,
            batch_norm: false,
        }
    }

    /// A box-ish blob of `n` points (2 x 1 x 0.6 before normalising into the unit sphere).
    pub(crate) fn blob_cloud(rng: &mut Rng, n: usize) -> Vec<[f32; 3]> {
        let cloud: Vec<[f32; 3]> = (0..n)
            .map(|_| {
                [
                    rng.range(-1.0, 1.0) as f32,
                    rng.range(-0.5, 0.5) as f32,
                    rng.range(-0.3, 0.3) as f32,
                ]
            })
            .collect();
        normalize_unit_sphere(&cloud)
    }

    /// Two clouds (a box-ish blob split by x), each with a mask of its x > 0 half or its
    /// x < 0 half, told apart only by the sentence embedding: the model must use both.
    fn fixed_batch(config: &GroundingConfig) -> GroundingBatch {
        let mut rng = Rng::from_u64(11);
        let mut hier = Vec::new();
        let mut masks = Vec::new();
        let mut sentences = Vec::new();
        for b in 0..4 {
            let cloud = blob_cloud(&mut rng, config.num_points);
            let positive_side = b % 2 == 0;
            masks.push(
                cloud
                    .iter()
                    .map(|p| (p[0] > 0.0) == positive_side)
                    .collect(),
            );
            hier.push(PointHierarchy::build(&cloud, config).unwrap());
            let mut e = vec![0.0f32; config.text_embedding_dim];
            e[usize::from(positive_side)] = 1.0;
            sentences.push(e);
        }
        GroundingBatch::new(config, &hier, &sentences, Some(&masks), &Device::Cpu).unwrap()
    }

    #[test]
    fn forward_shapes() {
        let config = tiny_config();
        let model = GroundingModel::new(config.clone(), &Device::Cpu).unwrap();
        let batch = fixed_batch(&config);
        assert_eq!(model.point_features(&batch).unwrap().dims(), &[4, 256, 32]);
        assert_eq!(
            model
                .sentence_features(&batch.sentence_embedding)
                .unwrap()
                .dims(),
            &[4, 16]
        );
        assert_eq!(model.forward(&batch).unwrap().dims(), &[4, 256]);
        let masks = model.predict(&batch).unwrap();
        assert_eq!((masks.len(), masks[0].len()), (4, 256));
        // the paper-sized config builds and checks its own shapes
        let paper = GroundingConfig::paper_2048(384);
        assert_eq!(paper.point_feature_dim().unwrap(), 128);
        assert!(GroundingModel::new(paper, &Device::Cpu).is_ok());
    }

    #[test]
    fn training_steps_reduce_the_loss() {
        for batch_norm in [false, true] {
            let config = GroundingConfig {
                batch_norm,
                ..tiny_config()
            };
            let batch = fixed_batch(&config);
            let mut trainer =
                Trainer::new(GroundingModel::new(config, &Device::Cpu).unwrap(), 3e-3).unwrap();
            let first = trainer.step(&batch).unwrap();
            let mut last = first;
            for _ in 0..40 {
                last = trainer.step(&batch).unwrap();
            }
            assert!(first.is_finite() && last.is_finite());
            assert!(
                last < 0.8 * first,
                "batch norm {batch_norm}: loss {first} -> {last}"
            );
        }
    }

    #[test]
    fn batch_norm_grounds_a_cloud_alone_as_in_its_batch_and_keeps_the_linear_init() {
        let plain = GroundingModel::new(tiny_config(), &Device::Cpu).unwrap();
        let config = GroundingConfig {
            batch_norm: true,
            ..tiny_config()
        };
        let batch = fixed_batch(&config);
        let mut t = Trainer::new(
            GroundingModel::new(config.clone(), &Device::Cpu).unwrap(),
            3e-3,
        )
        .unwrap();
        // Batch norm adds variables and draws nothing from the seed: the Linear weights start
        // as without it.
        let linear = |m: &GroundingModel| -> Vec<(String, Vec<f32>)> {
            m.sorted_vars()
                .unwrap()
                .into_iter()
                .filter(|(n, _)| !langshape_nn::is_batch_norm_var(n))
                .map(|(n, v)| (n, v.as_tensor().flatten_all().unwrap().to_vec1().unwrap()))
                .collect()
        };
        assert_eq!(linear(&plain), linear(&t.model));
        assert!(t.model.sorted_vars().unwrap().len() > plain.sorted_vars().unwrap().len());
        for _ in 0..5 {
            t.step(&batch).unwrap();
        }
        // Inference uses the running statistics: the first cloud's logits alone equal its
        // row of the whole batch's.
        let all = t.model.forward(&batch).unwrap().to_vec2::<f32>().unwrap();
        let cloud = blob_cloud(&mut Rng::from_u64(11), config.num_points);
        let hier = [PointHierarchy::build(&cloud, &config).unwrap()];
        let mut e = vec![0.0f32; config.text_embedding_dim];
        e[1] = 1.0;
        let one = GroundingBatch::new(&config, &hier, &[e], None, &Device::Cpu).unwrap();
        let alone = t.model.forward(&one).unwrap().to_vec2::<f32>().unwrap();
        for (a, b) in alone[0].iter().zip(&all[0]) {
            assert!((a - b).abs() < 1e-4, "{a} vs {b}");
        }
    }

    #[test]
    fn same_seed_same_weights() {
        let config = tiny_config();
        let batch = fixed_batch(&config);
        let weights = |seed: u64| -> Vec<Vec<f32>> {
            let mut c = config.clone();
            c.seed = seed;
            let mut t = Trainer::new(GroundingModel::new(c, &Device::Cpu).unwrap(), 1e-3).unwrap();
            for _ in 0..3 {
                t.step(&batch).unwrap();
            }
            t.model
                .sorted_vars()
                .unwrap()
                .iter()
                .map(|(_, v)| {
                    v.as_tensor()
                        .flatten_all()
                        .unwrap()
                        .to_vec1::<f32>()
                        .unwrap()
                })
                .collect()
        };
        let a = weights(5);
        assert_eq!(a, weights(5));
        assert_ne!(a, weights(6));
    }

    #[test]
    fn bce_matches_the_formula() {
        let x = Tensor::new(&[[-2.0f32, 0.0, 3.0]], &Device::Cpu).unwrap();
        let y = Tensor::new(&[[0.0f32, 1.0, 1.0]], &Device::Cpu).unwrap();
        let got = bce_with_logits(&x, &y).unwrap().to_scalar::<f32>().unwrap();
        let sig = |v: f64| 1.0 / (1.0 + (-v).exp());
        let expect = (-(1.0 - sig(-2.0)).ln() - sig(0.0).ln() - sig(3.0).ln()) / 3.0;
        assert!((f64::from(got) - expect).abs() < 1e-5);
    }

    #[test]
    fn normalise_into_unit_sphere() {
        let c = normalize_unit_sphere(&[[1.0, 1.0, 1.0], [3.0, 1.0, 1.0]]);
        assert_eq!(c, vec![[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]);
        assert_eq!(
            normalize_unit_sphere(&[[2.0, 2.0, 2.0]]),
            vec![[0.0, 0.0, 0.0]]
        );
    }
}
