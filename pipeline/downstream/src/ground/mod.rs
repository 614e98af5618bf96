//! `langshape ground`: the grounding model's inference interface (the paper's P(R | C, Q) as
//! a tool an LLM or a person calls). Reads a cloud (PLY, NPY or one row of a build's `clouds`
//! table), runs a trained checkpoint on it with a query, and reports the per-point
//! probability and mask of the instructed part over *every input point*, the grounded
//! region's centroid and box (metres, in the input cloud's own frame), a JSON or NPY file and
//! a PNG preview.
//!
//! The model sees exactly `config.num_points` points, normalised into the unit sphere as in
//! training; every input point then takes the probability of its nearest model point, so a
//! cloud of any size gets one answer per point.
use std::path::PathBuf;

pub mod cloud_io;
pub mod infer;
pub mod output;
pub mod preview;
#[cfg(test)]
mod tests;

pub use cloud_io::*;
pub use infer::*;
pub use output::*;
pub use preview::*;

use anyhow::{Result, bail};

use langshape_engine::writer::commit_bytes;

/// The mask's default: probability above one half, the model's own decision boundary.
pub const DEFAULT_THRESHOLD: f32 = 0.5;

/// The `langshape ground` command line.
#[derive(Debug, Clone)]
pub struct GroundRequest {
    /// The cloud to ground: a PLY, NPY or a build's `clouds` Parquet file.
    pub cloud: PathBuf,
    /// The row of a `clouds` Parquet file: required with one, refused with a PLY or NPY file.
    pub row: Option<usize>,
    /// The instruction to ground.
    pub query: String,
    /// A `train-grounding` folder (its `best/` epoch when there is one).
    pub model: PathBuf,
    /// The sentence encoder's folder; default: all-MiniLM-L6-v2 under `.tools/venv`.
    pub encoder: Option<PathBuf>,
    /// Where to write the result (`.json` or `.npy`), if anywhere.
    pub out: Option<PathBuf>,
    /// Where to write a PNG preview, if anywhere.
    pub preview: Option<PathBuf>,
    /// Probability above which a point is grounded, 0 to 1.
    pub threshold: f32,
    /// Seed of the subset of points the model sees.
    pub seed: u64,
}

fn fmt3(v: &[f64; 3]) -> String {
    format!("[{:.4}, {:.4}, {:.4}]", v[0], v[1], v[2])
}

/// `langshape ground`: reads the cloud, grounds the query, prints the result and writes the
/// requested files. Inputs are checked before the model runs.
pub fn ground_command(req: &GroundRequest) -> Result<Grounded> {
    if !(0.0..=1.0).contains(&req.threshold) {
        bail!(
            "--threshold {}: a probability between 0 and 1 (default 0.5)",
            req.threshold
        );
    }
    if let Some(out) = &req.out {
        OutputKind::of(out)?;
    }
    let cloud = read_cloud(&req.cloud, req.row)?;
    let mut model = load_model(&req.model, req.encoder.as_deref())?;
    let mut g = ground_loaded(&mut model, &req.query, &cloud.points_m, req.seed)?;
    g.set_threshold(&cloud.points_m, req.threshold);
    let n = cloud.points_m.len();
    let m = model.num_points();
    let meta = model.meta.clone();
    langshape_dataset::outln!("cloud: {}: {n} points", cloud.description);
    langshape_dataset::outln!(
        "model: {} (epoch {}, trained on {}); it saw {m} points ({})",
        model.dir.display(),
        meta.epoch,
        meta.dataset_fingerprint,
        if n >= m {
            format!("a seeded subset, seed {}", req.seed)
        } else {
            format!("all {n}, {} repeated", m - n)
        }
    );
    langshape_dataset::outln!("query: \"{}\"", req.query);
    let k = g.grounded_points();
    match &g.region {
        Some(r) => {
            langshape_dataset::outln!(
                "grounded: {k} of {n} points ({:.1}%) with probability > {:.2}",
                100.0 * k as f64 / n as f64,
                g.threshold
            );
            let size = [0, 1, 2].map(|i| r.aabb_max_m[i] - r.aabb_min_m[i]);
            langshape_dataset::outln!("region centroid (m, cloud frame): {}", fmt3(&r.centroid_m));
            langshape_dataset::outln!(
                "region box (m, cloud frame): min {} max {} size {}",
                fmt3(&r.aabb_min_m),
                fmt3(&r.aabb_max_m),
                fmt3(&size)
            );
        }
        None => {
            let highest = g.probability.iter().copied().fold(0f32, f32::max);
            langshape_dataset::outln!(
                "grounded: no point of {n} has probability > {:.2} (highest {highest:.3}): the part may be out of view, or try a lower --threshold",
                g.threshold
            );
        }
    }
    if let Some(out) = &req.out {
        let cloud_text = req.cloud.display().to_string();
        write_output(
            out,
            &GroundJson {
                query: &req.query,
                model: req.model.display().to_string(),
                cloud: &cloud_text,
                seed: req.seed,
                points: n,
                threshold: g.threshold,
                grounded_points: k,
                region: g.region.as_ref(),
                probability: &g.probability,
                mask: &g.mask,
            },
        )?;
        langshape_dataset::outln!("wrote {}", out.display());
    }
    if let Some(path) = &req.preview {
        let png = preview_png(&cloud.points_m, &g, &req.query)?;
        commit_bytes(path, &png)?;
        langshape_dataset::outln!(
            "preview: {} ({PREVIEW_WIDTH_PX}x{PREVIEW_HEIGHT_PX})",
            path.display()
        );
    }
    Ok(g)
}
