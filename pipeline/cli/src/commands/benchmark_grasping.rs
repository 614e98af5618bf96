//! `langshape benchmark-grasping`: the paper's simulation benchmark (Table IV) on a finished
//! build: detection per instruction with the grounded or ORACLE region, executed in MuJoCo.

use std::path::PathBuf;
use std::process::ExitCode;

use super::values::{ModeArg, ObservationArg, SamplerArg, SplitArg, SplitModeArg};

/// The arguments of `langshape benchmark-grasping`.
#[derive(clap::Args)]
pub struct Args {
    /// A manifest (its build folder is --data, default build/<build.name>) or a finished
    /// build folder (with dataset.json); [grasp_detect] comes from it.
    pub input: PathBuf,
    /// The build folder when INPUT is a manifest.
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// Which split the instructions come from.
    #[arg(long, value_enum, default_value_t = SplitModeArg::PartWise)]
    pub split_mode: SplitModeArg,
    /// The set of the split whose instructions are benchmarked.
    #[arg(long, value_enum, default_value_t = SplitArg::Test)]
    pub split: SplitArg,
    /// Language mode of the rows without one_best_part.
    #[arg(long, value_enum, default_value_t = ModeArg(langshape_language::Mode::PartObjectFragment))]
    pub mode: ModeArg,
    /// At most this many instructions per set (mode / one_best_part), in seeded order
    /// (default: all).
    #[arg(long, value_name = "N")]
    pub max_instructions: Option<usize>,
    /// The cloud each instruction is detected on.
    #[arg(long, value_enum, default_value_t = ObservationArg::Partial)]
    pub observation: ObservationArg,
    /// A grounding checkpoint folder (train-grounding); default: the ORACLE region (the
    /// view's ground-truth labels of the instructed part).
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
    /// quality, the default).
    #[arg(long, value_name = "DIR|quality")]
    pub scorer: Option<PathBuf>,
    /// The candidate generator; default: the build manifest's grasp_detect.sampler
    /// (closing_region).
    #[arg(long, value_enum)]
    pub sampler: Option<SamplerArg>,
    /// Seed of the instruction order and the sampling (default: the build's seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run the trials of a view's grasps without the view's table (the labels' scene:
    /// gravity -y, nothing under the object).
    #[arg(long)]
    pub no_sim_table: bool,
    /// Also write the table and every instruction's outcome as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}

/// Runs `langshape benchmark-grasping`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Args {
        input,
        data,
        split_mode,
        split,
        mode,
        max_instructions,
        observation,
        grounding,
        region_threshold,
        scorer,
        seed,
        sampler,
        no_sim_table,
        json,
    } = args;
    let (manifest, dir) = langshape_downstream::input::manifest_and_data(&input, data)?;
    let mut detect = manifest.grasp_detect;
    if let Some(s) = sampler {
        detect.sampler = s.into();
    }
    let r = langshape_downstream::benchmark::benchmark(
        &langshape_downstream::benchmark::BenchOptions {
            dir,
            split_mode: split_mode.library(),
            split: split.as_str().to_string(),
            mode: mode.as_str().to_string(),
            max_instructions,
            observation: observation.into(),
            grounding,
            region_threshold,
            scorer,
            seed,
            detect,
            sim_table: !no_sim_table,
        },
    )?;
    langshape_downstream::benchmark::print_table(&r)?;
    if let Some(path) = json {
        langshape_downstream::benchmark::write_json(&r, &path)?;
        langshape_dataset::outln!("written: {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}
