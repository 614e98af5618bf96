//! `langshape grasp`: detect a grasp on one cloud: ground the query's region, sample
//! candidates on the observed cloud, score and select one, print its pose, width and score.

use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;

use super::values::SamplerArg;

/// The arguments of `langshape grasp`.
#[derive(clap::Args)]
pub struct Args {
    /// A build's clouds/shard-*.parquet (with --row), or a .ply / .npy cloud (metres).
    #[arg(long, value_name = "FILE")]
    pub cloud: PathBuf,
    /// Row of the file (0-based; a build's object has 13 rows: 0 full, 1-12 partial).
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub row: usize,
    /// The instruction, e.g. "grasp the mug by its handle"; default: the whole cloud
    /// (global sampling).
    #[arg(long)]
    pub query: Option<String>,
    /// A grounding checkpoint folder (train-grounding); default: the ORACLE region (a
    /// clouds row's ground-truth labels of the part the query names).
    #[arg(long, value_name = "DIR")]
    pub grounding: Option<PathBuf>,
    /// With --grounding: the model's probability a point must exceed to be in the
    /// region (0.5 is the model's own cut; higher keeps only its confident core, which
    /// puts fewer contacts on a neighbouring part at the cost of fewer candidates).
    #[arg(
        long,
        default_value_t = langshape_downstream::scoring::DEFAULT_REGION_THRESHOLD,
        value_name = "P"
    )]
    pub region_threshold: f32,
    /// A grasp scorer checkpoint folder (train-scorer), or `quality` (rank by antipodal
    /// quality); default: a random candidate.
    #[arg(long, value_name = "DIR|quality")]
    pub scorer: Option<PathBuf>,
    /// Also draw the cloud and the chosen grasp into this PNG (build clouds only).
    #[arg(long, value_name = "FILE")]
    pub preview: Option<PathBuf>,
    /// The sensor's position X,Y,Z in the cloud's frame (metres): normals face it and
    /// approaches come from its side. Default: a clouds row's camera; else normals face
    /// away from the cloud's centroid.
    #[arg(long, value_parser = parse_point, allow_hyphen_values = true, value_name = "X,Y,Z")]
    pub viewpoint: Option<[f64; 3]>,
    /// Sample with this manifest's [grasp_detect] (the one the scorer was trained
    /// under, e.g. manifests/grounding-occluded.toml) instead of the build's (a clouds
    /// row) or the defaults (a PLY / NPY file).
    #[arg(long, value_name = "MANIFEST")]
    pub detect: Option<PathBuf>,
    /// The candidate generator; default: the [grasp_detect] sampler in use
    /// (closing_region).
    #[arg(long, value_enum)]
    pub sampler: Option<SamplerArg>,
    /// Seed of the candidate sampling and the random selection.
    #[arg(long, default_value_t = 2026)]
    pub seed: u64,
    /// Also write the result as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}

/// Runs `langshape grasp`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Args {
        cloud,
        row,
        query,
        grounding,
        region_threshold,
        scorer,
        preview,
        seed,
        detect,
        sampler,
        viewpoint,
        json,
    } = args;
    let r = langshape_downstream::grasp::grasp(&langshape_downstream::grasp::GraspRequest {
        cloud,
        row,
        query,
        grounding,
        region_threshold,
        scorer,
        preview: preview.clone(),
        seed,
        detect_manifest: detect,
        sampler: sampler.map(Into::into),
        viewpoint_m: viewpoint,
    })?;
    langshape_downstream::grasp::print_grasp(&r)?;
    if let (Some(p), Some(_)) = (&preview, &r.best) {
        langshape_dataset::outln!("preview: {}", p.display());
    }
    if let Some(path) = json {
        std::fs::write(&path, serde_json::to_string_pretty(&r)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(if r.best.is_some() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// `X,Y,Z` in metres, three finite numbers.
fn parse_point(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("`{s}`: {e}; expected X,Y,Z in metres, e.g. 0,0,0.6"))?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([*x, *y, *z]),
        _ => Err(format!(
            "`{s}`: expected three finite numbers X,Y,Z in metres, e.g. 0,0,0.6"
        )),
    }
}
