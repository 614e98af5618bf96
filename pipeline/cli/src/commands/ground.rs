//! `langshape ground`: find the points of the part an instruction asks for in a cloud, with
//! a trained grounding model.

use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `langshape ground`.
#[derive(clap::Args)]
pub struct Args {
    /// The cloud, by extension: .ply (ascii or binary_little_endian; the vertex
    /// element's x, y, z), .npy (float32 or float64, shape (N, 3), or (N, C>=3) with
    /// x, y, z first), or a build's clouds/shard-*.parquet with --row. Metres, any frame.
    #[arg(long, value_name = "FILE")]
    pub cloud: PathBuf,
    /// The instruction, e.g. "pour with the mug, hold its handle".
    #[arg(long)]
    pub query: String,
    /// A checkpoint folder from `langshape train-grounding` (checkpoint.json,
    /// model.safetensors).
    #[arg(long, value_name = "DIR")]
    pub model: PathBuf,
    /// The frozen sentence encoder's folder (config.json, tokenizer.json,
    /// model.safetensors); default: all-MiniLM-L6-v2 from .tools/venv.
    #[arg(long, value_name = "DIR")]
    pub encoder: Option<PathBuf>,
    /// With a .parquet clouds table: the row (cloud) to ground in, from 0.
    #[arg(long, value_name = "N")]
    pub row: Option<usize>,
    /// Write the result: .json (mask, probabilities, region) or .npy (probabilities).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Draw the result as a PNG (1024x848 pixels).
    #[arg(long, value_name = "FILE")]
    pub preview: Option<PathBuf>,
    /// A point is grounded when its probability is above this (0-1).
    #[arg(long, default_value_t = 0.5, value_name = "P")]
    pub threshold: f32,
    /// Seed of the point sample the model sees.
    #[arg(long, default_value_t = 2026)]
    pub seed: u64,
}

/// Runs `langshape ground`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Args {
        cloud,
        query,
        model,
        encoder,
        row,
        out,
        preview,
        threshold,
        seed,
    } = args;
    langshape_downstream::ground::ground_command(&langshape_downstream::ground::GroundRequest {
        cloud,
        row,
        query,
        model,
        encoder,
        out,
        preview,
        threshold,
        seed,
    })?;
    Ok(ExitCode::SUCCESS)
}
