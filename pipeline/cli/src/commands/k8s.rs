//! `langshape k8s`: write a Kubernetes Indexed Job of N build pods plus the finalize Job, as
//! YAML to stdout or a file.

use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `langshape k8s`.
#[derive(clap::Args)]
pub struct Args {
    /// The build manifest (TOML); embedded in the YAML as a ConfigMap.
    pub manifest: PathBuf,
    /// The build folder as the pods see it, on the shared volume (absolute).
    #[arg(long, value_name = "DIR")]
    pub out: String,
    /// Pods (ranks); at most the manifest's build.shards.
    #[arg(long, value_name = "N")]
    pub workers: u32,
    /// Container image holding the langshape binary.
    #[arg(long, default_value = "langshape:latest")]
    pub image: String,
    /// Path of the binary inside the image.
    #[arg(long, default_value = "/usr/local/bin/langshape")]
    pub binary: String,
    /// ReadWriteMany PersistentVolumeClaim of the shared output root.
    #[arg(long, default_value = "langshape-data")]
    pub pvc: String,
    /// Where the pods mount the claim.
    #[arg(long, default_value = "/data")]
    pub mount: String,
    /// CPU request per pod (a whole number also sets the build's --threads).
    #[arg(long)]
    pub cpu: Option<String>,
    /// Memory request per pod (e.g. 8Gi).
    #[arg(long)]
    pub memory: Option<String>,
    /// Write the YAML to this file instead of stdout.
    #[arg(long, value_name = "FILE")]
    pub write: Option<PathBuf>,
}

/// Runs `langshape k8s`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Args {
        manifest,
        out,
        workers,
        image,
        binary,
        pvc,
        mount,
        cpu,
        memory,
        write,
    } = args;
    let m = langshape_dataset::manifest::Manifest::load(&manifest)?;
    let text = std::fs::read_to_string(&manifest)
        .with_context(|| format!("reading {}", manifest.display()))?;
    let yaml = langshape_dataset::scale_out::k8s_yaml(&langshape_dataset::scale_out::K8sSpec {
        name: m.build.name.clone(),
        manifest_text: text,
        out,
        workers,
        shards: m.build.shards,
        image,
        binary,
        pvc,
        mount,
        cpu,
        memory,
    })?;
    match write {
        Some(p) => {
            std::fs::write(&p, yaml).with_context(|| format!("writing {}", p.display()))?;
            eprintln!(
                "wrote {}; apply with: kubectl apply -f {}",
                p.display(),
                p.display()
            );
        }
        None => langshape_dataset::outln!("{}", yaml.trim_end_matches('\n')),
    }
    Ok(ExitCode::SUCCESS)
}
