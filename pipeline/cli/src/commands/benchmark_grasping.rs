//! `langshape benchmark-grasping`: the paper's simulation benchmark (Table IV) on a finished build: for each instruction

use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `langshape benchmark-grasping`.
#[derive(clap::Args)]
pub struct Args {
    /// A manifest (its build folder is --data, default build/<build.name>) or a finished
    /// build folder (with dataset.json); [grasp_detect] comes from it.
    pub input: PathBuf,
    /// The build folder when INPUT is a manifest.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// part_wise or object_wise.
    #[arg(long, default_value = "part_wise")]
    pub split_mode: String,
    /// train, val or test.
    #[arg(long, default_value = "test")]
    pub split: String,
    /// Language mode of the rows without one_best_part.
    #[arg(long, default_value = "part_object_fragment")]
    pub mode: String,
    /// At most this many instructions per set (mode / one_best_part), seeded order.
    #[arg(long)]
    pub max_instructions: Option<usize>,
    /// partial (one camera view), placement (the views of one placement merged) or full
    /// (the full 10,000-point cloud).
    #[arg(long, default_value = "partial")]
    pub observation: String,
    /// A grounding checkpoint folder; default: the ORACLE region.
    #[arg(long)]
    pub grounding: Option<PathBuf>,
    /// With --grounding: the model's probability a point must exceed to be in the
    /// region (0.5 is the model's own cut; higher keeps only its confident core, which
    /// puts fewer contacts on a neighbouring part at the cost of fewer candidates).
    #[arg(long, default_value_t = langshape_downstream::scoring::DEFAULT_REGION_THRESHOLD)]
    pub region_threshold: f32,
    /// A grasp scorer checkpoint folder, or `quality` (the default until one is wired).
    #[arg(long)]
    pub scorer: Option<PathBuf>,
    /// closing_region (GPD-style, works on one partial view) or antipodal (the far
    /// contact must be observed: merged or full clouds); default: the build manifest's
    /// grasp_detect.sampler (closing_region).
    #[arg(long)]
    pub sampler: Option<String>,
    /// Default: the build's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run the trials of a view's grasps without the view's table (the labels' scene:
    /// gravity -y, nothing under the object).
    #[arg(long)]
    pub no_sim_table: bool,
    /// Also write the table and every instruction's outcome as JSON here.
    #[arg(long)]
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
        detect.sampler = s.parse().map_err(anyhow::Error::msg)?;
    }
    let r = langshape_downstream::benchmark::benchmark(
        &langshape_downstream::benchmark::BenchOptions {
            dir,
            split_mode: split_mode.parse()?,
            split,
            mode,
            max_instructions,
            observation: observation.parse()?,
            grounding,
            region_threshold,
            scorer,
            seed,
            detect,
            sim_table: !no_sim_table,
        },
    )?;
    langshape_downstream::benchmark::print_table(&r);
    if let Some(path) = json {
        langshape_downstream::benchmark::write_json(&r, &path)?;
        langshape_dataset::outln!("written: {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}
