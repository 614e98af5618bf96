//! `langshape preview`: draw one observation of an object as a PNG: its cloud coloured by
//! part, grasps as gripper outlines, a part legend and an instruction.

use std::path::PathBuf;
use std::process::ExitCode;

use super::values::{ColourByArg, ModeArg};

/// The arguments of `langshape preview`.
#[derive(clap::Args)]
pub struct Args {
    /// A build folder (after `langshape build`).
    pub dir: PathBuf,
    /// Object id `<synset>/<model_id>`, a unique part of one, or a category name (its
    /// first object).
    #[arg(long, value_name = "ID")]
    pub object: String,
    /// Observation: 0 = full cloud, 1-12 = partial views.
    #[arg(long, default_value_t = 0)]
    pub view: u16,
    /// The PNG to write.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Only this part's grasps, and a sentence about it (a part name, e.g. handle;
    /// default: all grasps, sentence about the part with the most successful grasps).
    #[arg(long)]
    pub part: Option<String>,
    /// Language mode of the caption sentence.
    #[arg(long, value_enum, default_value_t = ModeArg(langshape_language::Mode::KnownAll))]
    pub mode: ModeArg,
    /// Grasps drawn at most, balanced between successes and failures.
    #[arg(long, default_value_t = 8, value_name = "N")]
    pub grasps: usize,
    /// Image width in pixels (480-4096); the height follows the layout.
    #[arg(long, default_value_t = 1024, value_name = "PX")]
    pub width: u32,
    /// What the grasps' colour shows.
    #[arg(long, value_enum, default_value_t = ColourByArg::Outcome)]
    pub colour_by: ColourByArg,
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
        mode: mode.as_str().to_string(),
        max_grasps: grasps,
        width_px: width,
        colour_by_robust: colour_by == ColourByArg::Robust,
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
