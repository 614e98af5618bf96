//! `langshape manifest --defaults`: the manifest reference, every key of every section with its
//! default, unit and meaning; `manifests/full.toml` is its output.

use std::process::ExitCode;

/// The arguments of `langshape manifest`.
#[derive(clap::Args)]
pub struct Args {
    /// Print every key of every section with its default, unit and one line of meaning, as
    /// a manifest (the build's sections, then the downstream models').
    #[arg(long, required = true)]
    pub defaults: bool,
}

/// Runs `langshape manifest --defaults`: the dataset application's sections and the
/// downstream application's, gathered here because only the binary knows both.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Args { defaults: _ } = args;
    let mut sections = langshape_dataset::building::defaults::sections()?;
    sections.extend(langshape_downstream::sections::reference_sections()?);
    let text = langshape_dataset::building::reference::render(
        langshape_dataset::building::defaults::HEADER,
        &sections,
    )?;
    langshape_dataset::outln!("{}", text.trim_end());
    Ok(ExitCode::SUCCESS)
}
