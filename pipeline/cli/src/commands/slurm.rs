//! `langshape slurm`: write (and with --submit, submit) a Slurm job array of N build ranks
//! plus the dependent finalize job.

use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `langshape slurm`.
#[derive(clap::Args)]
pub struct Args {
    /// The build manifest (TOML).
    pub manifest: PathBuf,
    /// The shared output folder every rank writes into.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Array tasks (ranks); at most the manifest's build.shards.
    #[arg(long, value_name = "N")]
    pub workers: u32,
    /// Slurm partition (sbatch --partition).
    #[arg(long)]
    pub partition: Option<String>,
    /// CPUs per task (also the build's --threads; default 1).
    #[arg(long, value_name = "N")]
    pub cpus_per_task: Option<u32>,
    /// Memory per task, sbatch syntax (e.g. 8G).
    #[arg(long)]
    pub mem: Option<String>,
    /// Time limit per task, sbatch syntax (e.g. 04:00:00).
    #[arg(long)]
    pub time: Option<String>,
    /// The langshape binary the jobs run (default: this one).
    #[arg(long, value_name = "FILE")]
    pub binary: Option<PathBuf>,
    /// Submit with `sbatch --parsable`: the array, then finalize with afterok on it.
    #[arg(long)]
    pub submit: bool,
}

/// Runs `langshape slurm`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Args {
        manifest,
        out,
        workers,
        partition,
        cpus_per_task,
        mem,
        time,
        binary,
        submit,
    } = args;
    let m = langshape_dataset::manifest::Manifest::load(&manifest)?;
    let abs = |p: &std::path::Path| std::path::absolute(p);
    let binary = match binary {
        Some(b) => b,
        None => std::env::current_exe().context("locating this binary")?,
    };
    let spec = langshape_dataset::scale_out::SlurmSpec {
        binary: abs(&binary)?,
        manifest: abs(&manifest)?,
        out: abs(&out)?,
        name: m.build.name.clone(),
        workers,
        shards: m.build.shards,
        partition,
        cpus_per_task,
        mem,
        time,
    };
    let files = langshape_dataset::scale_out::slurm_files(&spec)?;
    let dir = langshape_dataset::scale_out::write_slurm_files(&spec.out, &files)?;
    langshape_dataset::outln!(
        "wrote {0}/build.sbatch ({workers} tasks), {0}/finalize.sbatch, {0}/submit.sh",
        dir.display()
    );
    if submit {
        let (array, fin) = langshape_dataset::scale_out::submit_slurm(&dir)?;
        langshape_dataset::outln!(
            "submitted build array job {array} and finalize job {fin} (afterok:{array})"
        );
    } else {
        langshape_dataset::outln!("submit with: bash {}/submit.sh", dir.display());
    }
    Ok(ExitCode::SUCCESS)
}
