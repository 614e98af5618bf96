//! `langshape preview`: draw one observation of an object as a PNG: its cloud coloured by part, grasps as

use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `langshape preview`.
#[derive(clap::Args)]
pub struct Args {
    /// A build folder (after `langshape build`).
    pub dir: PathBuf,
    /// Object id `<synset>/<model_id>`, a unique part of one, or a category name (its
    /// first object).
    #[arg(long)]
    pub object: String,
    /// Observation: 0 = full cloud, 1-12 = partial views.
    #[arg(long, default_value_t = 0)]
    pub view: u16,
    /// The PNG to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Only this part's grasps, and a sentence about it (a part name, e.g. handle;
    /// default: all grasps, sentence about the part with the most successful grasps).
    #[arg(long)]
    pub part: Option<String>,
    /// Language mode of the caption sentence (full_data, known_all,
    /// part_known_object_unknown, part_unknown_object_known, part_unknown_object_unknown,
    /// part_object_fragment, one_best_part).
    #[arg(long, default_value = "known_all")]
    pub mode: String,
    /// Grasps drawn at most, balanced between successes and failures.
    #[arg(long, default_value_t = 8)]
    pub grasps: usize,
    /// Image width in pixels (480-4096); the height follows the layout.
    #[arg(long, default_value_t = 1024)]
    pub width: u32,
    /// Colour grasps by `outcome` (the nominal MuJoCo label: green success, red failure) or
    /// by `robust` success probability (red 0, amber 0.5, green 1).
    #[arg(long, default_value = "outcome", value_parser = ["outcome", "robust"])]
    pub colour_by: String,
}

/// Runs `langshape preview`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Args {
        dir,
        object,
        view,
        out,
        part,
        mode,
        grasps,
        width,
        colour_by,
    } = args;
    let r = langshape_dataset::preview::preview(&langshape_dataset::preview::PreviewRequest {
        dir,
        object,
        view,
        part,
        mode,
        max_grasps: grasps,
        width_px: width,
        colour_by_robust: colour_by == "robust",
    })?;
    langshape_dataset::preview::write_png(&out, &r.png)?;
    langshape_dataset::outln!(
        "wrote {} ({}x{}): {}, {} of {} grasps drawn",
        out.display(),
        r.width_px,
        r.height_px,
        r.object_id,
        r.grasps_drawn,
        r.grasps_total
    );
    if let Some(s) = &r.sentence {
        langshape_dataset::outln!("caption: {s}");
    }
    Ok(ExitCode::SUCCESS)
}
