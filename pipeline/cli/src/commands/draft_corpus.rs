//! `langshape draft-corpus`: have the LLM draft the corpus entries a build lacks, for review.

use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `langshape draft-corpus`.
#[derive(clap::Args)]
pub struct Args {
    /// The build's manifest (with a [language.llm] section and, for a mesh folder with
    /// declared categories, its source).
    pub manifest: PathBuf,
    /// The corpus folder to append the drafts to (default: the manifest's [language]
    /// corpus, else corpus/ beside the manifest).
    #[arg(long, value_name = "FOLDER")]
    pub out: Option<PathBuf>,
}

/// Runs `langshape draft-corpus`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let r = langshape_dataset::corpus_draft::draft_corpus(&args.manifest, args.out.as_deref())?;
    let out = r.out.display();
    if r.missing_before == 0 {
        langshape_dataset::outln!(
            "the corpus has words for every category and part: nothing to draft"
        );
        return Ok(ExitCode::SUCCESS);
    }
    if r.drafted == 0 {
        // Nothing was written: telling the user to review drafts would send them looking for
        // files that are not there. Say why instead, one line per entry.
        langshape_dataset::outln!(
            "{} entries were missing; nothing was drafted ({} answers from the cache), no corpus file in {out} changed:",
            r.missing_before,
            r.cache_hits
        );
    } else {
        langshape_dataset::outln!(
            "{} entries were missing; {} drafted into {out} ({} answers from the cache)",
            r.missing_before,
            r.drafted,
            r.cache_hits
        );
    }
    for (entry, why) in &r.rejected {
        langshape_dataset::outln!("  not drafted: {entry}: {why}; write it by hand");
    }
    if r.drafted > 0 {
        langshape_dataset::outln!(
            "review the drafts ({} entries) in {out}/categories.toml and {out}/affordances.toml before you commit them",
            r.drafted
        );
        if !r.manifest_names_out {
            langshape_dataset::outln!(
                "then point the manifest at the folder: [language] corpus = \"{out}\""
            );
        }
    }
    if r.missing_after > 0 {
        langshape_dataset::outln!("{} entries are still missing", r.missing_after);
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}
