//! Scale-out on real schedulers: the rank / world-size resolution from scheduler environment
//! variables, and the generators of Slurm job-array scripts and Kubernetes Indexed Jobs.
//!
//! Every worker of a scale-out build runs `langshape build MANIFEST --out DIR` on one shared
//! output root with its own rank; the engine's per-rank lock and per-shard commits keep them
//! apart, and a dependent job runs `langshape finalize DIR` once every rank is done. The
//! generators are pure functions returning file texts; only [`submit_slurm`] runs anything.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

/// Slurm's index of this task in a job array (`--array=0-(N-1)`).
pub const SLURM_TASK_ID: &str = "SLURM_ARRAY_TASK_ID";
/// Slurm's number of tasks in the job array.
pub const SLURM_TASK_COUNT: &str = "SLURM_ARRAY_TASK_COUNT";
/// Kubernetes' completion index of a pod of an Indexed Job.
pub const K8S_INDEX: &str = "JOB_COMPLETION_INDEX";
/// The world size of a Kubernetes Indexed Job (Kubernetes has no such variable; the generated
/// manifest sets it). Also honoured anywhere else.
pub const WORLD_SIZE_ENV: &str = "LANGSHAPE_WORLD_SIZE";

/// Where a rank or world size came from, for messages.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// Given by a command-line flag.
    Flag,
    /// Read from this environment variable.
    Env(&'static str),
    /// Neither flag nor environment: rank 0 of 1.
    Default,
}

impl std::fmt::Display for Origin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Origin::Flag => write!(f, "the command line"),
            Origin::Env(name) => write!(f, "${name}"),
            Origin::Default => write!(f, "the default"),
        }
    }
}

/// The resolved rank of this worker and the number of workers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ranks {
    /// This worker's rank, in `0..world_size`; it runs the shards `i` with `i % world_size ==
    /// rank`.
    pub rank: u32,
    /// The number of workers of the build.
    pub world_size: u32,
    /// Where the rank came from.
    pub rank_from: Origin,
    /// Where the world size came from.
    pub world_from: Origin,
    /// Environment values that the command-line flags overrode, for a warning.
    pub overridden: Vec<String>,
}

fn env_u32(
    env: &dyn Fn(&str) -> Option<String>,
    name: &'static str,
) -> anyhow::Result<Option<u32>> {
    match env(name) {
        None => Ok(None),
        Some(v) if v.trim().is_empty() => Ok(None),
        Some(v) => v
            .trim()
            .parse::<u32>()
            .map(Some)
            .map_err(|_| anyhow::anyhow!("${name}={v:?} is not a non-negative integer")),
    }
}

/// One value from the first of its sources; two environment sources that disagree are an
/// error, a flag wins over the environment (the overridden values are reported).
fn pick(
    flag: Option<u32>,
    what: &str,
    envs: &[(&'static str, Option<u32>)],
    overridden: &mut Vec<String>,
) -> anyhow::Result<Option<(u32, Origin)>> {
    let set: Vec<(&'static str, u32)> = envs
        .iter()
        .filter_map(|(n, v)| v.map(|v| (*n, v)))
        .collect();
    if let Some(f) = flag {
        for (n, v) in &set {
            if *v != f {
                overridden.push(format!(
                    "{what} {f} from the command line overrides ${n}={v}"
                ));
            }
        }
        return Ok(Some((f, Origin::Flag)));
    }
    if let [(n0, v0), rest @ ..] = set.as_slice() {
        if let Some((n1, v1)) = rest.iter().find(|(_, v)| v != v0) {
            bail!(
                "contradictory {what}: ${n0}={v0} but ${n1}={v1}; pass --{} explicitly",
                what.replace(' ', "-")
            );
        }
        return Ok(Some((*v0, Origin::Env(n0))));
    }
    Ok(None)
}

/// Resolves this worker's rank and the world size: explicit flags first, then
/// `SLURM_ARRAY_TASK_ID` / `JOB_COMPLETION_INDEX` for the rank and `SLURM_ARRAY_TASK_COUNT` /
/// `LANGSHAPE_WORLD_SIZE` for the world size; neither gives rank 0 of 1. A value that does
/// not parse, two sources that disagree, a rank without a world size (or the reverse, for a
/// world size above 1) and a rank not below the world size are errors naming their sources.
pub fn resolve_ranks(
    rank_flag: Option<u32>,
    world_flag: Option<u32>,
    env: &dyn Fn(&str) -> Option<String>,
) -> anyhow::Result<Ranks> {
    let mut overridden = Vec::new();
    let rank = pick(
        rank_flag,
        "rank",
        &[
            (SLURM_TASK_ID, env_u32(env, SLURM_TASK_ID)?),
            (K8S_INDEX, env_u32(env, K8S_INDEX)?),
        ],
        &mut overridden,
    )?;
    let world = pick(
        world_flag,
        "world size",
        &[
            (SLURM_TASK_COUNT, env_u32(env, SLURM_TASK_COUNT)?),
            (WORLD_SIZE_ENV, env_u32(env, WORLD_SIZE_ENV)?),
        ],
        &mut overridden,
    )?;
    let (rank, rank_from, world_size, world_from) = match (rank, world) {
        (None, None) => (0, Origin::Default, 1, Origin::Default),
        (Some((r, ro)), Some((w, wo))) => (r, ro, w, wo),
        (Some((r, ro)), None) => bail!(
            "rank {r} (from {ro}) but no world size: pass --world-size N or set ${SLURM_TASK_COUNT} / ${WORLD_SIZE_ENV}"
        ),
        (None, Some((1, wo))) => (0, Origin::Default, 1, wo),
        (None, Some((w, wo))) => bail!(
            "world size {w} (from {wo}) but no rank: pass --rank R or run as a Slurm array task (${SLURM_TASK_ID}) or a Kubernetes Indexed Job pod (${K8S_INDEX})"
        ),
    };
    if world_size == 0 {
        bail!("world size 0 (from {world_from}): it must be at least 1");
    }
    if rank >= world_size {
        bail!(
            "rank {rank} (from {rank_from}) is not below the world size {world_size} (from {world_from}); a Slurm array must be --array=0-{}",
            world_size - 1
        );
    }
    Ok(Ranks {
        rank,
        world_size,
        rank_from,
        world_from,
        overridden,
    })
}

/// Quotes a string for a POSIX shell (single quotes; an embedded quote as `'\''`).
pub fn sh_quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@%".contains(c))
    {
        return s.to_string();
    }
    format!("'{}'", s.replace('\'', "'\\''"))
}

fn path_str(p: &Path) -> anyhow::Result<String> {
    p.to_str()
        .map(str::to_string)
        .with_context(|| format!("path {} is not UTF-8", p.display()))
}

/// A scheduler option passed verbatim (`--mem`, `--time`, ...): one word, printable.
fn check_word(what: &str, v: &str) -> anyhow::Result<()> {
    if v.is_empty()
        || v.chars()
            .any(|c| c.is_whitespace() || c.is_control() || c == '\'')
    {
        bail!("{what} {v:?} must be one non-empty word");
    }
    Ok(())
}

/// What a Slurm scale-out needs; paths are absolute (the jobs run from any folder).
#[derive(Debug, Clone)]
pub struct SlurmSpec {
    /// The `langshape` binary the jobs run.
    pub binary: PathBuf,
    /// The build manifest.
    pub manifest: PathBuf,
    /// The build folder, shared by every task.
    pub out: PathBuf,
    /// The build name; the jobs are named `langshape-NAME`.
    pub name: String,
    /// Tasks of the job array (ranks); at most `shards`.
    pub workers: u32,
    /// The manifest's shard count (`build.shards`).
    pub shards: u32,
    /// Slurm partition (`--partition`), if any.
    pub partition: Option<String>,
    /// CPUs per task (`--cpus-per-task`), if any; each task runs that many threads.
    pub cpus_per_task: Option<u32>,
    /// Memory per task (`--mem`, e.g. `16G`), if any.
    pub mem: Option<String>,
    /// Time limit per task (`--time`, e.g. `4:00:00`), if any.
    pub time: Option<String>,
}

/// The folder of the generated scripts and job logs inside the build folder (outside the
/// dataset's files).
pub fn slurm_dir(out: &Path) -> PathBuf {
    out.join("_state").join("slurm")
}

/// The texts of the generated Slurm files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SlurmFiles {
    /// `build.sbatch`: the job array, one task per rank.
    pub build: String,
    /// `finalize.sbatch`: the finalize job, submitted with `--dependency=afterok:<array>`.
    pub finalize: String,
    /// `submit.sh`: submits both with `sbatch --parsable`.
    pub submit: String,
}

fn check_workers(workers: u32, shards: u32) -> anyhow::Result<()> {
    if workers == 0 {
        bail!("--workers must be at least 1");
    }
    if workers > shards {
        bail!(
            "--workers {workers} is more than the manifest's {shards} shards: ranks {shards}..{} would have nothing to do; raise build.shards or lower --workers",
            workers - 1
        );
    }
    Ok(())
}

/// Generates the sbatch array script, the dependent finalize script and a submit script.
pub fn slurm_files(spec: &SlurmSpec) -> anyhow::Result<SlurmFiles> {
    check_workers(spec.workers, spec.shards)?;
    for (what, v) in [
        ("--partition", &spec.partition),
        ("--mem", &spec.mem),
        ("--time", &spec.time),
    ] {
        if let Some(v) = v {
            check_word(what, v)?;
        }
    }
    if spec.cpus_per_task == Some(0) {
        bail!("--cpus-per-task must be at least 1");
    }
    let bin = sh_quote(&path_str(&spec.binary)?);
    let manifest = sh_quote(&path_str(&spec.manifest)?);
    let out = sh_quote(&path_str(&spec.out)?);
    let logs = path_str(&slurm_dir(&spec.out).join("logs"))?;
    let job = format!("langshape-{}", spec.name);
    check_word("the build name", &job)?;
    let mut common = String::new();
    if let Some(p) = &spec.partition {
        common.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    if let Some(m) = &spec.mem {
        common.push_str(&format!("#SBATCH --mem={m}\n"));
    }
    if let Some(t) = &spec.time {
        common.push_str(&format!("#SBATCH --time={t}\n"));
    }
    let cpus = spec
        .cpus_per_task
        .map(|c| format!("#SBATCH --cpus-per-task={c}\n"))
        .unwrap_or_default();
    let n = spec.workers;
    let last = n - 1;
    let version = env!("CARGO_PKG_VERSION");
    let build = format!(
        "#!/bin/bash
# Generated by langshape {version} (`langshape slurm`): rank R of {n} of the build of
# {manifest_disp} into {out_disp}.
# Task R runs the shards i with i % {n} == R and resumes its own committed shards when
# requeued; `sbatch --array=R build.sbatch` re-runs one rank alone (the world size is fixed
# below). finalize.sbatch runs once every task has succeeded.
#SBATCH --job-name={job}
#SBATCH --array=0-{last}
#SBATCH --output={logs}/build-%A_%a.out
#SBATCH --open-mode=append
#SBATCH --requeue
{cpus}{common}set -euo pipefail
exec {bin} build {manifest} --out {out} --world-size {n} --threads \"${{SLURM_CPUS_PER_TASK:-1}}\" --quiet
",
        manifest_disp = spec.manifest.display(),
        out_disp = spec.out.display(),
    );
    let finalize = format!(
        "#!/bin/bash
# Generated by langshape {version} (`langshape slurm`): checks that every shard of
# {out_disp} is committed and writes dataset.json. Submitted with
# --dependency=afterok:<build array job id>; it refuses, listing the missing shards, when a
# rank is incomplete.
#SBATCH --job-name={job}-finalize
#SBATCH --output={logs}/finalize-%j.out
#SBATCH --open-mode=append
{common}set -euo pipefail
exec {bin} finalize {out}
",
        out_disp = spec.out.display(),
    );
    let dir = sh_quote(&path_str(&slurm_dir(&spec.out))?);
    let submit = format!(
        "#!/bin/bash
# Generated by langshape {version} (`langshape slurm`): submits the build array and the
# dependent finalize job; prints both job ids.
set -euo pipefail
cd {dir}
array=$(sbatch --parsable build.sbatch)
array=${{array%%;*}}
final=$(sbatch --parsable --dependency=afterok:\"$array\" --kill-on-invalid-dep=yes finalize.sbatch)
final=${{final%%;*}}
echo \"build array job $array, finalize job $final\"
"
    );
    Ok(SlurmFiles {
        build,
        finalize,
        submit,
    })
}

/// Writes the Slurm files into `DIR/_state/slurm/` (and its `logs/`); returns that folder.
pub fn write_slurm_files(out: &Path, files: &SlurmFiles) -> anyhow::Result<PathBuf> {
    let dir = slurm_dir(out);
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    for (name, text, exec) in [
        ("build.sbatch", &files.build, false),
        ("finalize.sbatch", &files.finalize, false),
        ("submit.sh", &files.submit, true),
    ] {
        let p = dir.join(name);
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))?;
        if exec {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755))
                .with_context(|| format!("making {} executable", p.display()))?;
        }
    }
    Ok(dir)
}

/// The job id in `sbatch --parsable` output (`ID` or `ID;CLUSTER`).
pub fn parse_sbatch_id(stdout: &str) -> anyhow::Result<String> {
    let id = stdout.trim().split(';').next().unwrap_or("").trim();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        bail!("sbatch --parsable printed {stdout:?}, not a job id");
    }
    Ok(id.to_string())
}

fn sbatch(dir: &Path, args: &[&str]) -> anyhow::Result<String> {
    let out = std::process::Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .current_dir(dir)
        .output()
        .context("running sbatch (is Slurm installed and on PATH?)")?;
    if !out.status.success() {
        bail!(
            "sbatch {} failed ({}): {}",
            args.join(" "),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    parse_sbatch_id(&String::from_utf8_lossy(&out.stdout))
}

/// Submits `build.sbatch` and then `finalize.sbatch` with `afterok` on the array; returns
/// (array job id, finalize job id).
pub fn submit_slurm(dir: &Path) -> anyhow::Result<(String, String)> {
    let array = sbatch(dir, &["build.sbatch"])?;
    let dep = format!("--dependency=afterok:{array}");
    let finalize = sbatch(dir, &[&dep, "--kill-on-invalid-dep=yes", "finalize.sbatch"])?;
    Ok((array, finalize))
}

/// What a Kubernetes scale-out needs. `out` is the build folder as the pods see it, on the
/// shared volume mounted at `mount`.
#[derive(Debug, Clone)]
pub struct K8sSpec {
    /// The build name; the Kubernetes objects are named from it (`langshape-NAME-...`).
    pub name: String,
    /// The manifest's text, shipped to the pods in a ConfigMap.
    pub manifest_text: String,
    /// The build folder inside the pods (absolute, under `mount`).
    pub out: String,
    /// Pods of the Indexed Job (ranks); at most `shards`.
    pub workers: u32,
    /// The manifest's shard count (`build.shards`).
    pub shards: u32,
    /// The container image holding the `langshape` binary.
    pub image: String,
    /// The path of the `langshape` binary inside the image.
    pub binary: String,
    /// The name of the ReadWriteMany PersistentVolumeClaim the build folder lives on.
    pub pvc: String,
    /// Where that volume is mounted in the pods (absolute).
    pub mount: String,
    /// CPU request per pod, if any; an integer also sets `--threads`.
    pub cpu: Option<String>,
    /// Memory request per pod (e.g. `16Gi`), if any.
    pub memory: Option<String>,
}

/// A YAML double-quoted scalar.
fn yq(s: &str) -> String {
    serde_json::Value::String(s.to_string()).to_string()
}

/// A DNS-1123 name from the build name.
fn k8s_name(name: &str) -> String {
    let mut s: String = name
        .to_ascii_lowercase()
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect();
    s = s.trim_matches('-').to_string();
    s.truncate(40);
    let s = s.trim_end_matches('-');
    if s.is_empty() {
        "langshape".to_string()
    } else {
        format!("langshape-{s}")
    }
}

/// Generates one multi-document YAML: a ConfigMap holding the manifest, the Indexed Job of
/// the workers (`completionMode: Indexed`, parallelism = completions = workers, the shared
/// volume, `LANGSHAPE_WORLD_SIZE`) and the finalize Job, which retries `langshape finalize`
/// until every rank has committed its shards.
pub fn k8s_yaml(spec: &K8sSpec) -> anyhow::Result<String> {
    check_workers(spec.workers, spec.shards)?;
    if !spec.out.starts_with('/') || !spec.mount.starts_with('/') {
        bail!("--out and --mount must be absolute paths inside the pods");
    }
    let mount = spec.mount.trim_end_matches('/');
    if spec.out != mount && !spec.out.starts_with(&format!("{mount}/")) {
        bail!(
            "--out {} is not on the shared volume mounted at {}",
            spec.out,
            spec.mount
        );
    }
    for (what, v) in [("--image", &spec.image), ("--pvc", &spec.pvc)] {
        check_word(what, v)?;
    }
    let name = k8s_name(&spec.name);
    let n = spec.workers;
    let version = env!("CARGO_PKG_VERSION");
    let mut resources = String::new();
    if spec.cpu.is_some() || spec.memory.is_some() {
        resources.push_str("          resources:\n            requests:\n");
        if let Some(c) = &spec.cpu {
            resources.push_str(&format!("              cpu: {}\n", yq(c)));
        }
        if let Some(m) = &spec.memory {
            resources.push_str(&format!("              memory: {}\n", yq(m)));
        }
    }
    let threads = spec
        .cpu
        .as_deref()
        .and_then(|c| c.parse::<u32>().ok())
        .map(|c| format!(", \"--threads\", \"{c}\""))
        .unwrap_or_default();
    let manifest_lines: String = spec
        .manifest_text
        .lines()
        .map(|l| format!("    {l}\n"))
        .collect();
    let bin = yq(&spec.binary);
    let out = yq(&spec.out);
    let volumes = format!(
        "          volumeMounts:
            - {{ name: data, mountPath: {mnt} }}
            - {{ name: manifest, mountPath: /etc/langshape, readOnly: true }}
{resources}      volumes:
        - name: data
          persistentVolumeClaim: {{ claimName: {pvc} }}
        - name: manifest
          configMap: {{ name: {name}-manifest }}
",
        mnt = yq(mount),
        pvc = yq(&spec.pvc),
    );
    let finalize_cmd = format!(
        "i=0; while [ $i -lt 2880 ]; do {} finalize {} && exit 0; i=$((i+1)); sleep 30; done; exit 1",
        sh_quote(&spec.binary),
        sh_quote(&spec.out)
    );
    Ok(format!(
        "# Generated by langshape {version} (`langshape k8s`): the build of {bname} into {out_raw}
# on the ReadWriteMany volume {pvc}, split over {n} pods of an Indexed Job (pod R runs the
# shards i with i % {n} == R; a failed pod is retried and resumes its own shards), then the
# finalize Job, which retries `langshape finalize` every 30 s until every rank is done.
# Apply with: kubectl apply -f THIS_FILE
apiVersion: v1
kind: ConfigMap
metadata:
  name: {name}-manifest
data:
  manifest.toml: |2
{manifest_lines}---
apiVersion: batch/v1
kind: Job
metadata:
  name: {name}-build
spec:
  completionMode: Indexed
  completions: {n}
  parallelism: {n}
  backoffLimit: {retries}
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: build
          image: {image}
          command: [{bin}, \"build\", \"/etc/langshape/manifest.toml\", \"--out\", {out}, \"--quiet\"{threads}]
          env:
            - {{ name: {world_env}, value: \"{n}\" }}
{volumes}---
apiVersion: batch/v1
kind: Job
metadata:
  name: {name}-finalize
spec:
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: finalize
          image: {image}
          command: [\"/bin/sh\", \"-c\", {finalize_cmd}]
{volumes}",
        bname = spec.name,
        retries = 3 * n,
        out_raw = spec.out,
        pvc = spec.pvc,
        image = yq(&spec.image),
        world_env = WORLD_SIZE_ENV,
        finalize_cmd = yq(&finalize_cmd),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env_of(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let m: HashMap<String, String> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k: &str| m.get(k).cloned()
    }

    fn resolve(r: Option<u32>, w: Option<u32>, pairs: &[(&str, &str)]) -> anyhow::Result<Ranks> {
        resolve_ranks(r, w, &env_of(pairs))
    }

    #[test]
    fn no_flags_no_env_is_rank_0_of_1() {
        let r = resolve(None, None, &[]).unwrap();
        assert_eq!((r.rank, r.world_size), (0, 1));
        let r = resolve(None, Some(1), &[]).unwrap();
        assert_eq!((r.rank, r.world_size), (0, 1));
    }

    #[test]
    fn slurm_array_variables_give_rank_and_world() {
        let r = resolve(None, None, &[(SLURM_TASK_ID, "2"), (SLURM_TASK_COUNT, "4")]).unwrap();
        assert_eq!((r.rank, r.world_size), (2, 4));
        assert_eq!(r.rank_from, Origin::Env(SLURM_TASK_ID));
        assert_eq!(r.world_from, Origin::Env(SLURM_TASK_COUNT));
        assert!(r.overridden.is_empty());
    }

    #[test]
    fn a_resubmitted_single_task_keeps_the_world_size_of_the_flag() {
        // `sbatch --array=2 build.sbatch`: Slurm says COUNT=1, the script says 4.
        let r = resolve(
            None,
            Some(4),
            &[(SLURM_TASK_ID, "2"), (SLURM_TASK_COUNT, "1")],
        )
        .unwrap();
        assert_eq!((r.rank, r.world_size), (2, 4));
        assert_eq!(r.world_from, Origin::Flag);
        assert_eq!(r.overridden.len(), 1);
    }

    #[test]
    fn kubernetes_index_and_world_size_variable() {
        let r = resolve(None, None, &[(K8S_INDEX, "3"), (WORLD_SIZE_ENV, "8")]).unwrap();
        assert_eq!((r.rank, r.world_size), (3, 8));
        assert_eq!(r.rank_from, Origin::Env(K8S_INDEX));
    }

    #[test]
    fn explicit_flags_win_over_the_environment() {
        let r = resolve(
            Some(1),
            Some(2),
            &[(SLURM_TASK_ID, "3"), (SLURM_TASK_COUNT, "4")],
        )
        .unwrap();
        assert_eq!((r.rank, r.world_size), (1, 2));
        assert_eq!(r.overridden.len(), 2);
        assert!(r.overridden[0].contains("SLURM_ARRAY_TASK_ID=3"));
    }

    #[test]
    fn contradictory_environment_is_an_error() {
        let e = resolve(
            None,
            None,
            &[
                (SLURM_TASK_ID, "1"),
                (K8S_INDEX, "2"),
                (SLURM_TASK_COUNT, "4"),
            ],
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("contradictory rank"), "{e}");
        assert!(
            e.contains("SLURM_ARRAY_TASK_ID=1") && e.contains("JOB_COMPLETION_INDEX=2"),
            "{e}"
        );
        let e = resolve(
            None,
            None,
            &[
                (SLURM_TASK_ID, "1"),
                (SLURM_TASK_COUNT, "4"),
                (WORLD_SIZE_ENV, "8"),
            ],
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("contradictory world size"), "{e}");
        // Agreeing sources are fine.
        let r = resolve(
            None,
            None,
            &[
                (SLURM_TASK_ID, "1"),
                (K8S_INDEX, "1"),
                (SLURM_TASK_COUNT, "4"),
            ],
        )
        .unwrap();
        assert_eq!((r.rank, r.world_size), (1, 4));
    }

    #[test]
    fn out_of_range_and_malformed_values_are_errors() {
        let e = resolve(None, None, &[(SLURM_TASK_ID, "4"), (SLURM_TASK_COUNT, "4")])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("rank 4") && e.contains("not below the world size 4"),
            "{e}"
        );
        assert!(e.contains("--array=0-3"), "{e}");
        let e = resolve(Some(2), Some(2), &[]).unwrap_err().to_string();
        assert!(e.contains("rank 2 (from the command line)"), "{e}");
        let e = resolve(None, Some(0), &[]).unwrap_err().to_string();
        assert!(e.contains("world size 0"), "{e}");
        let e = resolve(None, None, &[(SLURM_TASK_ID, "x1")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("$SLURM_ARRAY_TASK_ID=\"x1\""), "{e}");
        let e = resolve(None, None, &[(K8S_INDEX, "1")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("no world size"), "{e}");
        let e = resolve(None, Some(4), &[]).unwrap_err().to_string();
        assert!(e.contains("no rank"), "{e}");
        let e = resolve(Some(1), None, &[]).unwrap_err().to_string();
        assert!(e.contains("no world size"), "{e}");
    }

    fn slurm_spec() -> SlurmSpec {
        SlurmSpec {
            binary: "/opt/ls/target/release/langshape".into(),
            manifest: "/opt/ls/manifests/tiny.toml".into(),
            out: "/shared/my build".into(),
            name: "tiny".into(),
            workers: 4,
            shards: 4,
            partition: Some("debug".into()),
            cpus_per_task: Some(2),
            mem: Some("4G".into()),
            time: Some("01:00:00".into()),
        }
    }

    #[test]
    fn slurm_array_script_has_the_array_resources_and_command() {
        let f = slurm_files(&slurm_spec()).unwrap();
        let b = &f.build;
        assert!(b.starts_with("#!/bin/bash\n"));
        for line in [
            "#SBATCH --job-name=langshape-tiny\n",
            "#SBATCH --array=0-3\n",
            "#SBATCH --output=/shared/my build/_state/slurm/logs/build-%A_%a.out\n",
            "#SBATCH --requeue\n",
            "#SBATCH --cpus-per-task=2\n",
            "#SBATCH --partition=debug\n",
            "#SBATCH --mem=4G\n",
            "#SBATCH --time=01:00:00\n",
            "exec /opt/ls/target/release/langshape build /opt/ls/manifests/tiny.toml --out '/shared/my build' --world-size 4 --threads \"${SLURM_CPUS_PER_TASK:-1}\" --quiet\n",
        ] {
            assert!(b.contains(line), "missing {line:?} in\n{b}");
        }
        // Every #SBATCH line comes before the first command (sbatch stops reading there).
        let first_cmd = b.find("set -euo").unwrap();
        assert!(b.rfind("#SBATCH").unwrap() < first_cmd);
        assert!(!f.finalize.contains("--array"));
        assert!(
            f.finalize
                .contains("exec /opt/ls/target/release/langshape finalize '/shared/my build'\n")
        );
        assert!(
            f.finalize
                .contains("#SBATCH --job-name=langshape-tiny-finalize\n")
        );
        assert!(f.submit.contains("sbatch --parsable build.sbatch"));
        assert!(f.submit.contains("--dependency=afterok:\"$array\""));
    }

    #[test]
    fn slurm_options_are_optional_and_checked() {
        let mut s = slurm_spec();
        s.partition = None;
        s.cpus_per_task = None;
        s.mem = None;
        s.time = None;
        let f = slurm_files(&s).unwrap();
        assert!(!f.build.contains("--partition") && !f.build.contains("--mem"));
        assert!(!f.build.contains("#SBATCH --cpus-per-task"));
        let mut bad = slurm_spec();
        bad.mem = Some("4G\n#SBATCH --x".into());
        assert!(slurm_files(&bad).is_err());
        let mut bad = slurm_spec();
        bad.workers = 5;
        let e = slurm_files(&bad).unwrap_err().to_string();
        assert!(e.contains("more than the manifest's 4 shards"), "{e}");
        let mut bad = slurm_spec();
        bad.workers = 0;
        assert!(slurm_files(&bad).is_err());
    }

    #[test]
    fn sbatch_parsable_output_is_parsed() {
        assert_eq!(parse_sbatch_id("123\n").unwrap(), "123");
        assert_eq!(parse_sbatch_id("77;cluster\n").unwrap(), "77");
        assert!(parse_sbatch_id("").is_err());
        assert!(parse_sbatch_id("sbatch: error").is_err());
    }

    #[test]
    fn shell_quoting() {
        assert_eq!(sh_quote("/a/b-c_d.e"), "/a/b-c_d.e");
        assert_eq!(sh_quote("a b"), "'a b'");
        assert_eq!(sh_quote("it's"), "'it'\\''s'");
        assert_eq!(sh_quote(""), "''");
        assert_eq!(sh_quote("$HOME"), "'$HOME'");
    }

    fn k8s_spec() -> K8sSpec {
        K8sSpec {
            name: "tiny".into(),
            manifest_text: "[build]\nname = \"tiny\"\nshards = 4\n".into(),
            out: "/data/tiny".into(),
            workers: 4,
            shards: 4,
            image: "registry.example/langshape:0.1".into(),
            binary: "/usr/local/bin/langshape".into(),
            pvc: "langshape-data".into(),
            mount: "/data".into(),
            cpu: Some("2".into()),
            memory: Some("4Gi".into()),
        }
    }

    #[test]
    fn k8s_indexed_job_and_finalize() {
        let y = k8s_yaml(&k8s_spec()).unwrap();
        for s in [
            "kind: ConfigMap\n",
            // Explicit indentation: a manifest whose first line is indented stays valid.
            "  manifest.toml: |2\n",
            "  name: langshape-tiny-manifest\n",
            "    [build]\n    name = \"tiny\"\n",
            "  name: langshape-tiny-build\n",
            "  completionMode: Indexed\n",
            "  completions: 4\n",
            "  parallelism: 4\n",
            "- { name: LANGSHAPE_WORLD_SIZE, value: \"4\" }",
            "command: [\"/usr/local/bin/langshape\", \"build\", \"/etc/langshape/manifest.toml\", \"--out\", \"/data/tiny\", \"--quiet\", \"--threads\", \"2\"]",
            "persistentVolumeClaim: { claimName: \"langshape-data\" }",
            "mountPath: \"/data\"",
            "  name: langshape-tiny-finalize\n",
            "/usr/local/bin/langshape finalize /data/tiny && exit 0",
            "memory: \"4Gi\"",
        ] {
            assert!(y.contains(s), "missing {s:?} in\n{y}");
        }
        assert_eq!(y.matches("\n---\n").count(), 2);
        assert_eq!(y.matches("completionMode").count(), 1);
    }

    #[test]
    fn k8s_out_must_be_on_the_volume() {
        let mut s = k8s_spec();
        s.out = "/elsewhere/tiny".into();
        assert!(k8s_yaml(&s).is_err());
        s.out = "relative".into();
        assert!(k8s_yaml(&s).is_err());
        let mut s = k8s_spec();
        s.workers = 9;
        assert!(k8s_yaml(&s).is_err());
    }

    #[test]
    fn k8s_names_are_dns_labels() {
        assert_eq!(k8s_name("Tiny_Build.v2"), "langshape-tiny-build-v2");
        assert_eq!(k8s_name("__"), "langshape");
    }
}
