//! `langshape bench MANIFEST`: end-to-end throughput of a real build (every stage, Parquet
//! included) at several thread counts, its peak memory at N and 2N objects, and the bytes
//! each table costs per object; printed and written as JSON for comparison across commits.
//!
//! Each configuration runs as a child process of this same binary (`bench MANIFEST
//! --child-out DIR ...`), so its peak RSS (VmHWM) and CPU time are its own and not the
//! high-water mark of an earlier configuration. The child prints one JSON line
//! ([`RunFigures`]) prefixed with [`CHILD_LINE_PREFIX`]; the parent derives the rates.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::DatasetError;
use crate::manifest::{Manifest, SourceSection};
use crate::run::{BuildOptions, run_build};
use langshape_engine::BuildDir;

/// Marks the child's result line on its stdout.
pub const CHILD_LINE_PREFIX: &str = "LANGSHAPE_BENCH_RUN ";

/// Version of the JSON layout of [`BenchReport`]; bump when a field changes meaning.
pub const BENCH_JSON_VERSION: u32 = 1;

/// Why a throughput benchmark failed.
#[derive(Debug, thiserror::Error)]
pub enum ThroughputError {
    /// The benchmarked build failed.
    #[error(transparent)]
    Engine(#[from] DatasetError),
    /// The benchmarked manifest was rejected.
    #[error(transparent)]
    Manifest(#[from] crate::manifest::ManifestError),
    /// A file or folder could not be read, written or removed, or the child could not be spawned.
    #[error("{path}: {source}")]
    Io {
        /// The path concerned (the binary, for a spawn).
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A benchmark child process failed or printed no readable result line.
    #[error("benchmark child `{command}` failed: {message}")]
    Child {
        /// The child's command line.
        command: String,
        /// Its exit status and output, or why its result line could not be read.
        message: String,
    },
    /// Bad options, a manifest that cannot be scaled, an unreadable `dataset.json`, or a report
    /// that could not be encoded or written.
    #[error("{0}")]
    Invalid(String),
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> ThroughputError + '_ {
    move |source| ThroughputError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// One stage of one child build, as measured by the engine.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StageRun {
    /// The stage's name.
    pub stage: String,
    /// Objects the stage processed in this build.
    pub objects_done: u64,
    /// Objects the stage quarantined.
    pub quarantined: u64,
    /// Wall-clock seconds the stage took.
    pub wall_seconds: f64,
    /// CPU seconds the stage used, over all threads.
    pub cpu_seconds: f64,
}

/// Rows and bytes of one public table of a child build.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TableRun {
    /// Rows of the table, from `dataset.json`.
    pub rows: u64,
    /// Bytes of its shard files, from `dataset.json`.
    pub bytes: u64,
}

/// What one child build measured about itself.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunFigures {
    /// Worker threads the child built with.
    pub threads: usize,
    /// Objects in the built source.
    pub objects: u64,
    /// Shards of the build (the manifest's, times the object scale).
    pub shards: u32,
    /// The whole build: source generation and scan, every stage, finalize.
    pub wall_seconds: f64,
    /// CPU seconds of the whole build, over all threads.
    pub cpu_seconds: f64,
    /// Peak resident memory of the child process (VmHWM), bytes.
    pub peak_rss_bytes: u64,
    /// Each stage's measurements, in dependency order.
    pub stages: Vec<StageRun>,
    /// Rows and bytes of each table of `dataset.json`, by table name.
    pub tables: BTreeMap<String, TableRun>,
}

/// Runs one configuration in this process (the child side): builds `manifest` into `out`
/// (removed first) with `threads` workers, the source's objects per category and the shard
/// count multiplied by `scale` (so objects per shard stay the same).
pub fn run_child(
    manifest_path: &Path,
    out: &Path,
    threads: usize,
    scale: u32,
) -> Result<RunFigures, ThroughputError> {
    let mut manifest = Manifest::load(manifest_path)?;
    if scale > 1 {
        match &mut manifest.source {
            SourceSection::Procedural { per_category, .. } => *per_category *= scale,
            _ => {
                return Err(ThroughputError::Invalid(format!(
                    "{}: scaling the object count needs a procedural source",
                    manifest_path.display()
                )));
            }
        }
        manifest.build.shards *= scale;
    }
    if out.exists() {
        std::fs::remove_dir_all(out).map_err(io_err(out))?;
    }
    let dir = BuildDir::new(out);
    let opts = BuildOptions {
        threads: Some(threads),
        quiet: true,
        ..BuildOptions::default()
    };
    let started = Instant::now();
    let cpu_started = langshape_engine::procfs::process_cpu_seconds().unwrap_or(0.0);
    let report = run_build(&manifest, &dir, &opts)?;
    let wall_seconds = started.elapsed().as_secs_f64();
    let cpu_seconds = langshape_engine::procfs::process_cpu_seconds().unwrap_or(0.0) - cpu_started;
    let dataset = out.join("dataset.json");
    let text = std::fs::read_to_string(&dataset).map_err(io_err(&dataset))?;
    let doc: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| ThroughputError::Invalid(format!("{}: {e}", dataset.display())))?;
    let mut tables = BTreeMap::new();
    if let Some(t) = doc.get("tables").and_then(|t| t.as_object()) {
        for (name, v) in t {
            let rows = v.get("rows").and_then(|r| r.as_u64()).unwrap_or(0);
            let bytes = v
                .get("shards")
                .and_then(|s| s.as_array())
                .map(|s| {
                    s.iter()
                        .filter_map(|f| f.get("bytes").and_then(|b| b.as_u64()))
                        .sum()
                })
                .unwrap_or(0);
            tables.insert(name.clone(), TableRun { rows, bytes });
        }
    }
    Ok(RunFigures {
        threads,
        objects: report.objects_in_source,
        shards: manifest.build.shards,
        wall_seconds,
        cpu_seconds,
        peak_rss_bytes: langshape_engine::procfs::peak_rss_bytes().unwrap_or(0),
        stages: report
            .stages
            .iter()
            .map(|s| StageRun {
                stage: s.stage.clone(),
                objects_done: s.objects_done,
                quarantined: s.quarantined,
                wall_seconds: s.seconds,
                cpu_seconds: s.cpu_seconds,
            })
            .collect(),
        tables,
    })
}

/// What to benchmark.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// The manifest to build.
    pub manifest: PathBuf,
    /// Thread counts to build with, e.g. [1, 2]; the scaling is relative to the first.
    pub threads: Vec<usize>,
    /// Also build 2N objects (at the last thread count) to compare peak memory.
    pub memory_check: bool,
    /// Keep the build folders here instead of a removed temporary folder.
    pub keep: Option<PathBuf>,
}

/// Rates of one stage (or the whole build) in one configuration.
#[derive(Debug, Clone, Serialize)]
pub struct StageRates {
    /// The stage's name, `source+finalize` (time outside the stages) or `total`.
    pub stage: String,
    /// Wall-clock seconds.
    pub wall_seconds: f64,
    /// CPU seconds, over all threads.
    pub cpu_seconds: f64,
    /// Objects per minute of wall-clock time.
    pub objects_per_minute: f64,
    /// Wall-clock milliseconds per object.
    pub ms_per_object: f64,
    /// CPU milliseconds per object (all threads): the per-core cost, robust to a loaded machine.
    pub cpu_ms_per_object: f64,
    /// `grasp_label` only: wall and CPU milliseconds per MuJoCo trial.
    pub ms_per_grasp_trial: Option<f64>,
    /// CPU milliseconds per MuJoCo trial (over all threads), where trials are counted.
    pub cpu_ms_per_grasp_trial: Option<f64>,
}

/// One configuration's figures.
#[derive(Debug, Clone, Serialize)]
pub struct ConfigFigures {
    /// Worker threads of the build.
    pub threads: usize,
    /// Objects in the built source.
    pub objects: u64,
    /// Shards of the build.
    pub shards: u32,
    /// MuJoCo grasp trials run (rows of `grasp_labels`).
    pub grasp_trials: u64,
    /// Peak resident memory of the build process, bytes.
    pub peak_rss_bytes: u64,
    /// CPU seconds / wall seconds of the whole build: the cores it actually got.
    pub effective_cores: f64,
    /// Rates of each stage, `source+finalize` first.
    pub stages: Vec<StageRates>,
    /// The whole build, source generation and finalize included.
    pub total: StageRates,
}

/// Speed-up of one stage from the first thread count to another.
#[derive(Debug, Clone, Serialize)]
pub struct Scaling {
    /// The stage's name (or `total`).
    pub stage: String,
    /// The thread count compared with the first.
    pub threads: usize,
    /// wall(first) / wall(this): what a user sees; low when other jobs share the cores.
    pub wall_speedup: f64,
    /// cpu(first) / cpu(this) x threads: the speed-up if every thread had a core to itself
    /// (parallel overhead and idle tails only, not the machine's load).
    pub cpu_bound_speedup: f64,
}

/// Rows and bytes of one table of the first configuration's build, absolute and per object.
#[derive(Debug, Clone, Serialize)]
pub struct TableSize {
    /// The table's name.
    pub table: String,
    /// Rows in the table.
    pub rows: u64,
    /// Bytes of its shard files.
    pub bytes: u64,
    /// Bytes per object of the source.
    pub bytes_per_object: f64,
    /// Rows per object of the source.
    pub rows_per_object: f64,
}

/// Peak memory at N and 2N objects (objects per shard constant).
#[derive(Debug, Clone, Serialize)]
pub struct MemoryCheck {
    /// Thread count of both builds (the last of the benchmark's).
    pub threads: usize,
    /// Objects of the two builds, N then 2N.
    pub objects: Vec<u64>,
    /// Peak resident memory of the two builds, bytes, in the same order.
    pub peak_rss_bytes: Vec<u64>,
    /// peak(2N) / peak(N); 1.0 is flat.
    pub growth: f64,
}

/// Everything `langshape bench MANIFEST` measured, as written by `--json`.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// Version of this JSON layout ([`BENCH_JSON_VERSION`]).
    pub bench_json_version: u32,
    /// The benchmarked manifest's path.
    pub manifest: String,
    /// The short git commit of the working directory, if it is a git checkout.
    pub git_commit: Option<String>,
    /// `/proc/loadavg` before and after: other jobs on the machine inflate wall times.
    pub load_average_before: Option<String>,
    /// `/proc/loadavg` (1, 5 and 15 minutes) after the last build.
    pub load_average_after: Option<String>,
    /// Each thread count's figures, in the order given.
    pub configs: Vec<ConfigFigures>,
    /// Speed-ups of each stage from the first thread count to each other one.
    pub scaling: Vec<Scaling>,
    /// Table sizes of the first configuration's build.
    pub tables: Vec<TableSize>,
    /// Peak memory at N and 2N objects, when the memory check ran.
    pub memory: Option<MemoryCheck>,
    /// CPU seconds per object of the first configuration (1 thread): the per-core cost.
    pub cpu_seconds_per_object: f64,
}

fn rates(
    stage: &str,
    wall_seconds: f64,
    cpu_seconds: f64,
    objects: u64,
    trials: Option<u64>,
) -> StageRates {
    let n = objects.max(1) as f64;
    let per_trial = |s: f64| trials.filter(|t| *t > 0).map(|t| s * 1e3 / t as f64);
    StageRates {
        stage: stage.to_string(),
        wall_seconds,
        cpu_seconds,
        objects_per_minute: if wall_seconds > 0.0 {
            objects as f64 * 60.0 / wall_seconds
        } else {
            0.0
        },
        ms_per_object: wall_seconds * 1e3 / n,
        cpu_ms_per_object: cpu_seconds * 1e3 / n,
        ms_per_grasp_trial: per_trial(wall_seconds),
        cpu_ms_per_grasp_trial: per_trial(cpu_seconds),
    }
}

fn config_figures(run: &RunFigures) -> ConfigFigures {
    let trials = run.tables.get("grasp_labels").map(|t| t.rows).unwrap_or(0);
    let mut stages = Vec::new();
    // Time outside the stages: source generation and scan, planning, finalize.
    let (sw, sc) = run.stages.iter().fold((0.0, 0.0), |(w, c), s| {
        (w + s.wall_seconds, c + s.cpu_seconds)
    });
    stages.push(rates(
        "source+finalize",
        (run.wall_seconds - sw).max(0.0),
        (run.cpu_seconds - sc).max(0.0),
        run.objects,
        None,
    ));
    for s in &run.stages {
        let t = (s.stage == crate::steps::grasp_label::NAME).then_some(trials);
        stages.push(rates(
            &s.stage,
            s.wall_seconds,
            s.cpu_seconds,
            run.objects,
            t,
        ));
    }
    ConfigFigures {
        threads: run.threads,
        objects: run.objects,
        shards: run.shards,
        grasp_trials: trials,
        peak_rss_bytes: run.peak_rss_bytes,
        effective_cores: if run.wall_seconds > 0.0 {
            run.cpu_seconds / run.wall_seconds
        } else {
            0.0
        },
        total: rates(
            "total",
            run.wall_seconds,
            run.cpu_seconds,
            run.objects,
            Some(trials),
        ),
        stages,
    }
}

/// Runs one configuration as a child process and reads its figures.
fn spawn_child(
    manifest: &Path,
    out: &Path,
    threads: usize,
    scale: u32,
) -> Result<RunFigures, ThroughputError> {
    let exe = std::env::current_exe().map_err(io_err(Path::new("current_exe")))?;
    let mut cmd = Command::new(&exe);
    cmd.arg("bench")
        .arg(manifest)
        .arg("--child-out")
        .arg(out)
        .arg("--child-threads")
        .arg(threads.to_string())
        .arg("--child-scale")
        .arg(scale.to_string())
        .stdin(Stdio::null())
        .stderr(Stdio::inherit());
    let command = format!("{cmd:?}");
    let output = cmd.output().map_err(io_err(&exe))?;
    let stdout = String::from_utf8_lossy(&output.stdout);
    if !output.status.success() {
        return Err(ThroughputError::Child {
            command,
            message: format!("{}; stdout: {stdout}", output.status),
        });
    }
    let line = stdout
        .lines()
        .find_map(|l| l.strip_prefix(CHILD_LINE_PREFIX))
        .ok_or_else(|| ThroughputError::Child {
            command: command.clone(),
            message: format!("no result line in its output: {stdout}"),
        })?;
    serde_json::from_str(line).map_err(|e| ThroughputError::Child {
        command,
        message: format!("bad result line: {e}"),
    })
}

fn load_average() -> Option<String> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
}

fn git_commit() -> Option<String> {
    let out = Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .stderr(Stdio::null())
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// Builds the manifest once per thread count (and at 2N objects for the memory check) and
/// derives the figures.
pub fn run(opts: &BenchOptions) -> Result<BenchReport, ThroughputError> {
    if opts.threads.is_empty() || opts.threads.contains(&0) {
        return Err(ThroughputError::Invalid(
            "--threads needs one or more positive thread counts".into(),
        ));
    }
    let root = match &opts.keep {
        Some(k) => k.clone(),
        None => std::env::temp_dir().join(format!("langshape-bench-{}", std::process::id())),
    };
    std::fs::create_dir_all(&root).map_err(io_err(&root))?;
    let result = run_in(opts, &root);
    if opts.keep.is_none() {
        let _ = std::fs::remove_dir_all(&root);
    }
    result
}

fn run_in(opts: &BenchOptions, root: &Path) -> Result<BenchReport, ThroughputError> {
    let load_average_before = load_average();
    let mut runs = Vec::new();
    for &t in &opts.threads {
        eprintln!(
            "bench: building {} with {t} thread(s)",
            opts.manifest.display()
        );
        runs.push(spawn_child(
            &opts.manifest,
            &root.join(format!("threads-{t}")),
            t,
            1,
        )?);
    }
    let mut memory = None;
    if opts.memory_check
        && let Some(last) = runs.last()
    {
        let t = last.threads;
        eprintln!("bench: building 2x the objects with {t} thread(s) (peak memory)");
        let big = spawn_child(&opts.manifest, &root.join(format!("threads-{t}-2x")), t, 2)?;
        memory = Some(MemoryCheck {
            threads: t,
            objects: vec![last.objects, big.objects],
            peak_rss_bytes: vec![last.peak_rss_bytes, big.peak_rss_bytes],
            growth: big.peak_rss_bytes as f64 / last.peak_rss_bytes.max(1) as f64,
        });
    }
    let configs: Vec<ConfigFigures> = runs.iter().map(config_figures).collect();
    let mut scaling = Vec::new();
    if let Some(first) = configs.first() {
        for c in configs.iter().skip(1) {
            let pairs = first
                .stages
                .iter()
                .zip(&c.stages)
                .chain(std::iter::once((&first.total, &c.total)));
            for (a, b) in pairs {
                let ratio = |x: f64, y: f64| if y > 0.0 { x / y } else { 0.0 };
                scaling.push(Scaling {
                    stage: b.stage.clone(),
                    threads: c.threads,
                    wall_speedup: ratio(a.wall_seconds, b.wall_seconds),
                    cpu_bound_speedup: ratio(a.cpu_seconds, b.cpu_seconds) * c.threads as f64
                        / first.threads as f64,
                });
            }
        }
    }
    let (tables, cpu_seconds_per_object) = match runs.first() {
        Some(r) => {
            let n = r.objects.max(1) as f64;
            let t = r
                .tables
                .iter()
                .map(|(name, t)| TableSize {
                    table: name.clone(),
                    rows: t.rows,
                    bytes: t.bytes,
                    bytes_per_object: t.bytes as f64 / n,
                    rows_per_object: t.rows as f64 / n,
                })
                .collect();
            (t, r.cpu_seconds / n)
        }
        None => (Vec::new(), 0.0),
    };
    Ok(BenchReport {
        bench_json_version: BENCH_JSON_VERSION,
        manifest: opts.manifest.display().to_string(),
        git_commit: git_commit(),
        load_average_before,
        load_average_after: load_average(),
        configs,
        scaling,
        tables,
        memory,
        cpu_seconds_per_object,
    })
}

/// The human-readable report; a closed stdout stops it.
pub fn print(report: &BenchReport) -> Result<(), crate::StdoutClosed> {
    crate::outln!(
        "bench {} (commit {}), load average before {} / after {}",
        report.manifest,
        report.git_commit.as_deref().unwrap_or("?"),
        report.load_average_before.as_deref().unwrap_or("?"),
        report.load_average_after.as_deref().unwrap_or("?"),
    );
    for c in &report.configs {
        crate::outln!(
            "\n{} thread(s): {} objects, {} shards, {} grasp trials, peak RSS {:.1} MiB, {:.2} cores used",
            c.threads,
            c.objects,
            c.shards,
            c.grasp_trials,
            c.peak_rss_bytes as f64 / (1 << 20) as f64,
            c.effective_cores
        );
        crate::outln!(
            "{:<16} {:>9} {:>9} {:>11} {:>9} {:>13} {:>9} {:>13}",
            "stage",
            "wall_s",
            "cpu_s",
            "objects/min",
            "ms/object",
            "cpu_ms/object",
            "ms/trial",
            "cpu_ms/trial"
        );
        for s in c.stages.iter().chain(std::iter::once(&c.total)) {
            let opt = |v: Option<f64>| v.map(|v| format!("{v:.2}")).unwrap_or_default();
            crate::outln!(
                "{:<16} {:>9.2} {:>9.2} {:>11.1} {:>9.1} {:>13.1} {:>9} {:>13}",
                s.stage,
                s.wall_seconds,
                s.cpu_seconds,
                s.objects_per_minute,
                s.ms_per_object,
                s.cpu_ms_per_object,
                opt(s.ms_per_grasp_trial),
                opt(s.cpu_ms_per_grasp_trial)
            );
        }
    }
    if !report.scaling.is_empty() {
        crate::outln!(
            "\nscaling from {} thread(s): wall speed-up (what the machine gave) and CPU-bound speed-up (if every thread had its own core)",
            report.configs.first().map(|c| c.threads).unwrap_or(1)
        );
        for s in &report.scaling {
            crate::outln!(
                "{:<16} {} threads: wall x{:.2}, cpu-bound x{:.2}",
                s.stage,
                s.threads,
                s.wall_speedup,
                s.cpu_bound_speedup
            );
        }
    }
    crate::outln!(
        "\n{:<14} {:>9} {:>12} {:>15} {:>13}",
        "table",
        "rows",
        "bytes",
        "bytes/object",
        "rows/object"
    );
    for t in &report.tables {
        crate::outln!(
            "{:<14} {:>9} {:>12} {:>15.0} {:>13.1}",
            t.table,
            t.rows,
            t.bytes,
            t.bytes_per_object,
            t.rows_per_object
        );
    }
    if let Some(m) = &report.memory {
        crate::outln!(
            "\npeak memory at {} thread(s): {} objects {:.1} MiB, {} objects {:.1} MiB (x{:.2})",
            m.threads,
            m.objects.first().copied().unwrap_or(0),
            m.peak_rss_bytes.first().copied().unwrap_or(0) as f64 / (1 << 20) as f64,
            m.objects.get(1).copied().unwrap_or(0),
            m.peak_rss_bytes.get(1).copied().unwrap_or(0) as f64 / (1 << 20) as f64,
            m.growth
        );
    }
    crate::outln!(
        "\nper core: {:.3} CPU s per object (first configuration)",
        report.cpu_seconds_per_object
    );
    Ok(())
}

/// Writes the report as pretty JSON.
pub fn write_json(report: &BenchReport, path: &Path) -> Result<(), ThroughputError> {
    let text = serde_json::to_string_pretty(report)
        .map_err(|e| ThroughputError::Invalid(format!("encoding the report: {e}")))?;
    langshape_engine::writer::commit_bytes(path, text.as_bytes())
        .map_err(|e| ThroughputError::Invalid(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn child_run_scales_objects_and_shards_and_reports_every_stage_and_table() {
        let dir = tempfile::tempdir().unwrap();
        let manifest = dir.path().join("m.toml");
        std::fs::write(
            &manifest,
            "[build]\nname = \"t\"\nseed = 3\nshards = 1\n\n[source]\nkind = \"procedural\"\nper_category = 1\ncategories = [\"mug\"]\n\n[grasp_sample]\ngrasps_per_part = 6\n\n[grasp_label.robust]\ntrials = 0\n",
        )
        .unwrap();
        let run = run_child(&manifest, &dir.path().join("out"), 1, 2).unwrap();
        assert_eq!((run.objects, run.shards), (2, 2));
        assert!(run.peak_rss_bytes > 0);
        let names: Vec<&str> = run.stages.iter().map(|s| s.stage.as_str()).collect();
        assert_eq!(
            names,
            crate::steps::all()
                .iter()
                .map(|s| s.name())
                .collect::<Vec<_>>()
        );
        for t in ["objects", "clouds", "grasps", "grasp_labels", "language"] {
            assert!(
                run.tables.get(t).is_some_and(|t| t.rows > 0 && t.bytes > 0),
                "{t}"
            );
        }
        let c = config_figures(&run);
        assert_eq!(c.grasp_trials, run.tables["grasp_labels"].rows);
        let label = c.stages.iter().find(|s| s.stage == "grasp_label").unwrap();
        assert!(label.cpu_ms_per_grasp_trial.is_some());
        // The JSON round-trips through the child's result line.
        let line = serde_json::to_string(&run).unwrap();
        let back: RunFigures = serde_json::from_str(&line).unwrap();
        assert_eq!(back.tables["clouds"].bytes, run.tables["clouds"].bytes);
    }
}
