//! A dataset build over the engine: lock, the manifest copy, the catalog, the stages of this
//! rank, the quarantine report and, for a one-process build or `finalize`, `dataset.json`.

use langshape_engine::complete::{completion, write_quarantine};
use langshape_engine::executor::{RunOptions, StageSummary, in_pool, run_stages};
use langshape_engine::plan::make_plan;
use langshape_engine::writer::{commit_bytes, remove_dead_temps, sha256_hex};
use langshape_engine::{BuildDir, EngineError, Plan, Step, lock};
use serde::Serialize;

use crate::catalog::Catalog;
use crate::layout::DatasetPaths;
use crate::manifest::Manifest;
use crate::reader::{Counts, DatasetJson};
use crate::{BuildContext, DatasetError, steps};

/// How to run a build.
#[derive(Debug, Clone)]
pub struct BuildOptions {
    /// Worker threads (all cores when `None`); output bytes do not depend on it.
    pub threads: Option<usize>,
    /// This worker's rank.
    pub rank: u32,
    /// Workers sharing the build folder.
    pub world_size: u32,
    /// No progress bars.
    pub quiet: bool,
    /// Hash every committed shard before skipping it; re-run the corrupted ones and the same
    /// shard of every stage downstream of them (`langshape build --verify`, the repair).
    pub verify: bool,
}

impl Default for BuildOptions {
    fn default() -> Self {
        Self {
            threads: None,
            rank: 0,
            world_size: 1,
            quiet: false,
            verify: false,
        }
    }
}

/// What a build did.
#[derive(Debug, Clone, Default, Serialize)]
pub struct BuildReport {
    /// Objects the source scan found.
    pub objects_in_source: u64,
    /// Objects the source scan rejected.
    pub source_issues: u64,
    /// Per stage, in DAG order.
    pub stages: Vec<StageSummary>,
    /// Whether `dataset.json` was written (a one-process build).
    pub finalized: bool,
}

impl BuildReport {
    /// Objects that made it through the last stage in this run's shards.
    pub fn objects_built(&self) -> u64 {
        self.stages.last().map(|s| s.objects_done).unwrap_or(0)
    }
}

/// The Parquet footer of every shard: the schema version, then the engine's keys under
/// `langshape.`.
fn run_options(opts: &BuildOptions) -> RunOptions {
    RunOptions {
        rank: opts.rank,
        world_size: opts.world_size,
        quiet: opts.quiet,
        verify: opts.verify,
        metadata_prefix: "langshape".into(),
        file_metadata: vec![(
            "langshape.schema_version".to_string(),
            langshape_schema::SCHEMA_VERSION.to_string(),
        )],
    }
}

/// Runs a build into `dir`. Object failures are quarantined; only build failures are errors.
pub fn run_build(
    manifest: &Manifest,
    dir: &BuildDir,
    opts: &BuildOptions,
) -> Result<BuildReport, DatasetError> {
    if opts.world_size == 0 || opts.rank >= opts.world_size {
        return Err(DatasetError::Incomplete(format!(
            "--rank {} is not below --world-size {}",
            opts.rank, opts.world_size
        )));
    }
    in_pool(opts.threads, || run_build_in_pool(manifest, dir, opts))?
}

fn run_build_in_pool(
    manifest: &Manifest,
    dir: &BuildDir,
    opts: &BuildOptions,
) -> Result<BuildReport, DatasetError> {
    let steps = steps::all();
    let state = dir.state();
    std::fs::create_dir_all(&state).map_err(|e| DatasetError::io(&state, e))?;
    let _lock = lock::acquire(&lock::lock_path(&state, opts.rank, opts.world_size))?;
    // Temps of killed writers that no shard re-run would remove (markers, top-level files).
    remove_dead_temps(&dir.root);
    remove_dead_temps(&state);
    for step in &steps {
        remove_dead_temps(&state.join(step.name()));
    }
    write_state_json(&dir.manifest_copy(), manifest)?;
    let ctx = BuildContext {
        manifest: manifest.clone(),
        catalog: Catalog::prepare(manifest, dir)?,
    };
    write_state_json(&dir.source_issues(), &ctx.catalog.issues)?;
    tracing::info!(
        objects = ctx.catalog.objects.len(),
        issues = ctx.catalog.issues.len(),
        "source scanned"
    );
    // Words for every category the scan found (a declared one needs a user corpus): a gap
    // fails here, naming the category, before hours of rendering and trials.
    steps::language::load_data(manifest)?;
    let plan = make_plan(&ctx, &steps)?;
    let ran = run_stages(&ctx, dir, &plan, &steps, &run_options(opts));
    // Keep what was committed visible in the quarantine report, also when a stage failed
    // (whose error is the one to report).
    let quarantine = write_quarantine(dir, &plan, &steps, &ctx.catalog.issues);
    let stages = ran?;
    quarantine?;
    let mut report = BuildReport {
        objects_in_source: ctx.catalog.objects.len() as u64,
        source_issues: ctx.catalog.issues.len() as u64,
        stages,
        finalized: false,
    };
    if opts.world_size == 1 {
        write_dataset_json(&ctx, dir, &plan, &steps)?;
        report.finalized = true;
    }
    Ok(report)
}

/// Commits `value` as pretty JSON at `path` unless the file already holds those bytes.
fn write_state_json<T: Serialize>(path: &std::path::Path, value: &T) -> Result<(), DatasetError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| DatasetError::State {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    if std::fs::read_to_string(path).ok().as_deref() != Some(text.as_str()) {
        commit_bytes(path, text.as_bytes())?;
    }
    Ok(())
}

/// A build whose committed files do not match their markers is not published: its
/// `dataset.json` (from before the damage) is removed, so no reader takes the folder for a
/// sound dataset, and the error names every bad file and the repair command.
fn unpublish(dir: &BuildDir, problems: Vec<langshape_engine::FileProblem>) -> DatasetError {
    let json = dir.dataset_json();
    let unpublished = json.exists() && std::fs::remove_file(&json).is_ok();
    DatasetError::Corrupt {
        dir: dir.root.clone(),
        problems,
        unpublished,
    }
}

/// Reads the manifest a build folder was last built with.
pub fn read_manifest_copy(dir: &BuildDir) -> Result<Manifest, DatasetError> {
    let path = dir.manifest_copy();
    let text = std::fs::read_to_string(&path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => DatasetError::State {
            path: path.clone(),
            message: "missing; is this a langshape build folder? (run `langshape build` first)"
                .into(),
        },
        _ => DatasetError::io(&path, e),
    })?;
    serde_json::from_str(&text).map_err(|e| DatasetError::State {
        path,
        message: e.to_string(),
    })
}

/// Makes the categories a build's source declared known to this process, for commands that
/// read a build without scanning its source: from `dataset.json` once finalized, otherwise
/// from the mesh folder's side-car. Built-in categories need nothing.
pub fn install_categories(dir: &BuildDir, manifest: &Manifest) -> Result<(), DatasetError> {
    let json = dir.dataset_json();
    if let Ok(text) = std::fs::read_to_string(&json)
        && let Ok(doc) = serde_json::from_str::<crate::reader::DatasetJson>(&text)
    {
        return langshape_schema::user_categories::install_table(&doc.categories).map_err(|e| {
            DatasetError::State {
                path: json,
                message: e.to_string(),
            }
        });
    }
    install_source_categories(manifest)
}

/// Installs the categories the manifest's source declares (a mesh folder's `[categories]`).
pub fn install_source_categories(manifest: &Manifest) -> Result<(), DatasetError> {
    if let crate::manifest::SourceSection::MeshFolder { root, .. } = &manifest.source {
        langshape_source::mesh_folder::install_declared_categories(root)?;
    }
    Ok(())
}

/// Checks that every stage is committed for every shard with its current fingerprint, then
/// writes the quarantine report and `dataset.json`. Identical for one build or N ranks.
pub fn finalize(dir: &BuildDir) -> Result<(), DatasetError> {
    let manifest = read_manifest_copy(dir)?;
    let ctx = BuildContext {
        catalog: Catalog::prepare(&manifest, dir)?,
        manifest,
    };
    let steps = steps::all();
    let plan = make_plan(&ctx, &steps)?;
    write_quarantine(dir, &plan, &steps, &ctx.catalog.issues)?;
    write_dataset_json(&ctx, dir, &plan, &steps)
}

fn write_dataset_json(
    ctx: &BuildContext,
    dir: &BuildDir,
    plan: &Plan,
    steps: &[&dyn Step<BuildContext>],
) -> Result<(), DatasetError> {
    let done = match completion(dir, plan, steps) {
        Ok(done) => done,
        Err(EngineError::Corrupt { problems }) => return Err(unpublish(dir, problems)),
        Err(e) => return Err(e.into()),
    };
    let label_quality = crate::label_quality::compute(dir, &done.tables)?;
    let doc = DatasetJson {
        schema_version: langshape_schema::SCHEMA_VERSION.to_string(),
        name: ctx.manifest.build.name.clone(),
        generator: format!("langshape {}", env!("CARGO_PKG_VERSION")),
        seed: ctx.manifest.build.seed,
        shards: ctx.manifest.build.shards,
        manifest: ctx.manifest.clone(),
        stages: done.stages,
        tables: done.tables,
        counts: Counts {
            objects_in_source: ctx.catalog.objects.len() as u64,
            source_issues: ctx.catalog.issues.len() as u64,
            objects_done: done.objects_done,
            quarantined: done.quarantined,
        },
        categories: langshape_schema::user_categories::label_table(),
        label_quality: Some(label_quality),
    };
    let path = dir.dataset_json();
    let text = doc.to_json().map_err(|e| DatasetError::State {
        path: path.clone(),
        message: e.to_string(),
    })?;
    commit_bytes(&path, text.as_bytes()).map_err(EngineError::from)?;
    tracing::debug!(sha256 = %sha256_hex(text.as_bytes()), "dataset.json written");
    Ok(())
}
