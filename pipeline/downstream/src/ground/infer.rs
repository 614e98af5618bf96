//! Inference on any cloud: the model sees `config.num_points` points normalised into the unit
//! sphere, and every input point takes the probability of its nearest model point (a uniform grid
//! finds it).

use super::*;
use crate::grounding::loaded::LoadedModel;
use anyhow::Result;
use anyhow::anyhow;
use anyhow::bail;
use langshape_geometry::SeedKey;
use langshape_grounding::GroundingBatch;
use langshape_grounding::GroundingModel;
use langshape_grounding::PointHierarchy;
use langshape_grounding::normalize_unit_sphere;
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

// ---------------------------------------------------------------------------------------
// Inference
/// The grounded region: the points of the mask, in the input cloud's frame, metres.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Region {
    /// Mean of the grounded points, metres.
    pub centroid_m: [f64; 3],
    /// Minimum corner of their axis-aligned box, metres.
    pub aabb_min_m: [f64; 3],
    /// Maximum corner of their axis-aligned box, metres.
    pub aabb_max_m: [f64; 3],
}

/// The model's answer over every input point.
#[derive(Debug, Clone, PartialEq)]
pub struct Grounded {
    /// Probability that each input point belongs to the instructed part.
    pub probability: Vec<f32>,
    /// `probability > threshold`, per input point.
    pub mask: Vec<bool>,
    /// The probability the mask was cut at.
    pub threshold: f32,
    /// The input points the model saw (`config.num_points` of them; repeats when the cloud
    /// is smaller).
    pub sampled: Vec<usize>,
    /// None when no point passes the threshold.
    pub region: Option<Region>,
}

impl Grounded {
    /// The number of input points in the mask.
    pub fn grounded_points(&self) -> usize {
        self.mask.iter().filter(|&&m| m).count()
    }

    /// Re-cuts the mask and the region at another threshold.
    pub fn set_threshold(&mut self, points_m: &[[f32; 3]], threshold: f32) {
        self.threshold = threshold;
        self.mask = self.probability.iter().map(|&p| p > threshold).collect();
        self.region = region(points_m, &self.mask);
    }
}

/// Centroid and axis-aligned box of the masked points (None when the mask is empty).
pub fn region(points_m: &[[f32; 3]], mask: &[bool]) -> Option<Region> {
    let mut sum = [0f64; 3];
    let mut min = [f64::INFINITY; 3];
    let mut max = [f64::NEG_INFINITY; 3];
    let mut n = 0usize;
    for (p, _) in points_m.iter().zip(mask).filter(|(_, m)| **m) {
        for k in 0..3 {
            let v = f64::from(p[k]);
            sum[k] += v;
            min[k] = min[k].min(v);
            max[k] = max[k].max(v);
        }
        n += 1;
    }
    (n > 0).then(|| Region {
        centroid_m: sum.map(|s| s / n as f64),
        aabb_min_m: min,
        aabb_max_m: max,
    })
}

/// Which input points the model sees: a seeded subset of `n_model` when the cloud is
/// larger, else every point once plus seeded repeats up to `n_model` (every input point is
/// then its own nearest model point).
pub fn sample_indices(n_input: usize, n_model: usize, seed: u64) -> Vec<usize> {
    let rng = SeedKey {
        build_seed: seed,
        stage: "ground_sample",
        object_id: "",
        part: 0,
        index: n_input as u64,
    }
    .rng();
    crate::input::sample_indices(n_input, n_model, rng)
}

/// A uniform grid over a small point set for exact nearest-neighbour queries (ties go to the
/// lowest index, so the answer never depends on visiting order).
pub(crate) struct Grid {
    points: Vec<[f64; 3]>,
    min: [f64; 3],
    cell_m: f64,
    dims: [usize; 3],
    /// CSR: points of cell c are `items[start[c]..start[c + 1]]`, ascending.
    start: Vec<usize>,
    items: Vec<usize>,
}

impl Grid {
    pub(crate) fn new(points: &[[f32; 3]]) -> Self {
        let points: Vec<[f64; 3]> = points.iter().map(|p| p.map(f64::from)).collect();
        let mut min = [f64::INFINITY; 3];
        let mut max = [f64::NEG_INFINITY; 3];
        for p in &points {
            for k in 0..3 {
                min[k] = min[k].min(p[k]);
                max[k] = max[k].max(p[k]);
            }
        }
        let ext = [max[0] - min[0], max[1] - min[1], max[2] - min[2]];
        let longest = ext[0].max(ext[1]).max(ext[2]);
        // About two points per cell of a solid box; at least 1/64 of the longest side, so a
        // flat or thin cloud does not make millions of empty cells.
        let per_volume = (ext[0] * ext[1] * ext[2] / (points.len() as f64 / 2.0).max(1.0)).cbrt();
        let mut cell_m = per_volume.max(longest / 64.0);
        if !(cell_m.is_finite() && cell_m > 0.0) {
            cell_m = 1.0;
        }
        let dims = ext.map(|e| ((e / cell_m).floor() as usize + 1).max(1));
        let mut grid = Self {
            points,
            min,
            cell_m,
            dims,
            start: Vec::new(),
            items: Vec::new(),
        };
        let cells = dims[0] * dims[1] * dims[2];
        let cell_of: Vec<usize> = grid
            .points
            .iter()
            .map(|p| grid.flat(grid.cell(p)))
            .collect();
        let mut count = vec![0usize; cells + 1];
        for &c in &cell_of {
            count[c + 1] += 1;
        }
        for c in 0..cells {
            count[c + 1] += count[c];
        }
        let mut fill = count.clone();
        let mut items = vec![0usize; cell_of.len()];
        for (i, &c) in cell_of.iter().enumerate() {
            items[fill[c]] = i;
            fill[c] += 1;
        }
        grid.start = count;
        grid.items = items;
        grid
    }

    /// The cell holding `p`, clamped to the grid.
    fn cell(&self, p: &[f64; 3]) -> [usize; 3] {
        let mut c = [0usize; 3];
        for k in 0..3 {
            let v = ((p[k] - self.min[k]) / self.cell_m).floor();
            c[k] = if v <= 0.0 {
                0
            } else {
                (v as usize).min(self.dims[k] - 1)
            };
        }
        c
    }

    fn flat(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    /// Index of the point nearest `q` (lowest index among equals).
    pub(crate) fn nearest(&self, q: &[f64; 3]) -> usize {
        let c = self.cell(q);
        let mut best = (f64::INFINITY, usize::MAX);
        let max_r = self.dims.iter().copied().max().unwrap_or(1);
        for r in 0..=max_r {
            // Every point not yet visited is in a cell at least r cells away along some axis,
            // hence at least r - 1 cells' width from q (also when q lies outside the grid):
            // stop once the best beats that, strictly, so that an equally near point of
            // lower index is still found.
            let bound = r.saturating_sub(1) as f64 * self.cell_m;
            if best.0 < bound * bound {
                break;
            }
            let lo = |k: usize| c[k].saturating_sub(r);
            let hi = |k: usize| (c[k] + r).min(self.dims[k] - 1);
            for z in lo(2)..=hi(2) {
                for y in lo(1)..=hi(1) {
                    for x in lo(0)..=hi(0) {
                        let shell = x.abs_diff(c[0]).max(y.abs_diff(c[1])).max(z.abs_diff(c[2]));
                        if shell != r {
                            continue;
                        }
                        let f = self.flat([x, y, z]);
                        for &i in &self.items[self.start[f]..self.start[f + 1]] {
                            let p = &self.points[i];
                            let d = (p[0] - q[0]).powi(2)
                                + (p[1] - q[1]).powi(2)
                                + (p[2] - q[2]).powi(2);
                            if d < best.0 || (d == best.0 && i < best.1) {
                                best = (d, i);
                            }
                        }
                    }
                }
            }
        }
        best.1
    }
}

/// Grounds a cloud with any per-cloud probability function: sample the model's point
/// count, normalise into the unit sphere, ask `probabilities_of` for one probability per
/// model point, and carry each to the input points nearest it. The mask is cut at
/// [`DEFAULT_THRESHOLD`].
pub fn ground_with(
    probabilities_of: impl FnOnce(&[[f32; 3]]) -> Result<Vec<f32>>,
    num_points: usize,
    points_m: &[[f32; 3]],
    seed: u64,
) -> Result<Grounded> {
    if points_m.is_empty() {
        bail!("the cloud has no points");
    }
    let sampled = sample_indices(points_m.len(), num_points, seed);
    let model_points: Vec<[f32; 3]> = sampled.iter().map(|&i| points_m[i]).collect();
    let model_probability = probabilities_of(&normalize_unit_sphere(&model_points))?;
    if model_probability.len() != model_points.len() {
        bail!(
            "the model returned {} probabilities for {} points",
            model_probability.len(),
            model_points.len()
        );
    }
    // Nearest in metres: the unit-sphere map is a translation and a uniform scale, so it
    // does not change which model point is nearest.
    let grid = Grid::new(&model_points);
    let probability: Vec<f32> = points_m
        .par_iter()
        .map(|p| model_probability[grid.nearest(&p.map(f64::from))])
        .collect();
    let mut g = Grounded {
        probability,
        mask: Vec::new(),
        threshold: DEFAULT_THRESHOLD,
        sampled,
        region: None,
    };
    g.set_threshold(points_m, DEFAULT_THRESHOLD);
    Ok(g)
}

/// [`ground_with`] for a LangPartGPD network and a given frozen sentence embedding.
pub fn ground_with_model(
    model: &GroundingModel,
    sentence_embedding: &[f32],
    points_m: &[[f32; 3]],
    seed: u64,
) -> Result<Grounded> {
    let config = &model.config;
    if sentence_embedding.len() != config.text_embedding_dim {
        bail!(
            "the model takes {}-d sentence embeddings but the encoder gives {}-d: pass the --encoder the model was trained with",
            config.text_embedding_dim,
            sentence_embedding.len()
        );
    }
    let forward = |unit: &[[f32; 3]]| -> Result<Vec<f32>> {
        let hierarchy = PointHierarchy::build(unit, config)?;
        let batch = GroundingBatch::new(
            config,
            &[hierarchy],
            &[sentence_embedding.to_vec()],
            None,
            model.device(),
        )?;
        let logits = model.forward(&batch)?.to_vec2::<f32>()?;
        let row = logits
            .into_iter()
            .next()
            .ok_or_else(|| anyhow!("the model returned no row"))?;
        Ok(row.into_iter().map(sigmoid).collect())
    };
    ground_with(forward, config.num_points, points_m, seed)
}

/// [`ground_with`] for a trained model of any method (LangPartGPD, Scratch- or
/// Zero-grounding) as `train-grounding` saved it.
pub fn ground_loaded(
    model: &mut LoadedModel,
    query: &str,
    points_m: &[[f32; 3]],
    seed: u64,
) -> Result<Grounded> {
    if query.trim().is_empty() {
        bail!("the query is empty: say which part to find, e.g. --query \"the handle of the mug\"");
    }
    let n = model.num_points();
    let device = candle_core::Device::Cpu;
    ground_with(
        |unit| model.probabilities(unit, query, &device),
        n,
        points_m,
        seed,
    )
}

pub(crate) fn sigmoid(x: f32) -> f32 {
    // Split by sign so exp never overflows.
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    }
}

/// Loads a training folder's model (its `best/` epoch when there is one) with a message
/// that says where models come from.
pub fn load_model(model_dir: &Path, encoder_dir: Option<&Path>) -> Result<LoadedModel> {
    LoadedModel::load(model_dir, encoder_dir, &candle_core::Device::Cpu).map_err(|e| {
        anyhow!(
            "loading the grounding model in {}: {e:#} (a model is a folder with checkpoint.json and its weights; train one with `langshape train-grounding MANIFEST --out {}`)",
            model_dir.display(),
            model_dir.display()
        )
    })
}

/// Grounds `query` in a cloud (metres, any frame) with the model in `model_dir`.
pub fn ground_points(
    model_dir: &Path,
    encoder_dir: Option<&Path>,
    points_m: &[[f32; 3]],
    query: &str,
    seed: u64,
) -> Result<Grounded> {
    let mut model = load_model(model_dir, encoder_dir)?;
    ground_loaded(&mut model, query, points_m, seed)
}
