//! Step `language`: per (object, part) of the shard's `objects` table, N sentences in each of
//! the seven language modes from the offline generator, optionally rewritten and judged by an
//! LLM; every sentence passes its mode check before the public `language` table is written.
//!
//! Data: the templates and corpus embedded in the binary, or `language.data_root` (a folder
//! with `templates/` and `corpus/`, absolute or relative to the working directory). Either
//! way their content enters the fingerprint, so editing a template re-runs this stage.
//! LLM answers are cached under `DIR/_cache/llm/` (per payload hash); per-shard request,
//! token, fallback and judge counts go to `DIR/_cache/llm/stats/<shard>.json`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

use langshape_language::{LanguageData, LlmClient, ObjectParts, Shared};
use langshape_schema::language::{LanguageRecord, language_to_batch};
use langshape_schema::tables::objects_from_batch;

use super::{read_upstream, table_err};
use crate::catalog::Catalog;
use crate::layout::DatasetPaths;
use crate::manifest::Manifest;
use crate::{BuildContext, DatasetError, StepInput};
use langshape_engine::shard_stem;
use langshape_engine::{Shard, ShardResult, Step, TableSpec};

/// The `language` step: writes the sentences of every (object, part) into `language`.
pub struct Language;

/// The step's name, as in markers, fingerprints and `deps`.
pub const NAME: &str = "language";

fn data_err(e: impl std::fmt::Display) -> DatasetError {
    DatasetError::Incomplete(format!("language data: {e}"))
}

/// The templates and corpus a manifest asks for: the embedded ones or `data_root`'s, with
/// the user corpus (`language.corpus`) merged in.
pub fn load_data(m: &Manifest) -> Result<LanguageData, DatasetError> {
    let (files, user) = data_files(m)?;
    LanguageData::from_files_with_user(&files, &user).map_err(data_err)
}

/// The (path, contents) of the templates and built-in corpus, and of the user corpus.
pub fn data_files(m: &Manifest) -> Result<DataFiles, DatasetError> {
    let files = match &m.language.data_root {
        Some(root) => LanguageData::data_files(root)
            .map_err(data_err)?
            .into_iter()
            .map(|p| {
                let text = std::fs::read_to_string(&p).map_err(|e| DatasetError::io(&p, e))?;
                let rel = p.strip_prefix(root).unwrap_or(&p).display().to_string();
                Ok((rel, text))
            })
            .collect::<Result<_, DatasetError>>()?,
        None => LanguageData::embedded_files(),
    };
    let user = match &m.language.corpus {
        Some(dir) => LanguageData::read_user_corpus(dir).map_err(data_err)?,
        None => Vec::new(),
    };
    Ok((files, user))
}

/// (templates and built-in corpus, user corpus), each as (path, contents).
pub type DataFiles = (Vec<(String, String)>, Vec<(String, String)>);

/// The LLM cache of a build folder.
pub fn cache_dir(root: &Path) -> PathBuf {
    root.join("_cache").join("llm")
}

/// One concurrency bound and request budget per build folder in this process, shared by the
/// shards that run in parallel.
fn shared_for(root: &Path, max_in_flight: u32, budget: u64) -> Arc<Shared> {
    static REGISTRY: OnceLock<Mutex<HashMap<PathBuf, Arc<Shared>>>> = OnceLock::new();
    let mut map = REGISTRY
        .get_or_init(|| Mutex::new(HashMap::new()))
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    map.entry(root.to_path_buf())
        .or_insert_with(|| Arc::new(Shared::new(max_in_flight, budget)))
        .clone()
}

impl Step<BuildContext> for Language {
    fn name(&self) -> &'static str {
        NAME
    }

    fn version(&self) -> u32 {
        1
    }

    fn deps(&self) -> &'static [&'static str] {
        &[super::label_transfer::NAME]
    }

    fn outputs(&self) -> &'static [TableSpec] {
        &[TableSpec {
            name: "language",
            public: true,
        }]
    }

    fn params(&self, ctx: &BuildContext) -> serde_json::Value {
        let m = &ctx.manifest;
        // A data folder named in the manifest is digested here (input_digest does not see
        // the manifest); an unreadable one fails the run itself with its path.
        let data = match &m.language.data_root {
            Some(root) => data_digest(root).unwrap_or_else(|e| format!("unreadable: {e}")),
            None => "embedded".to_string(),
        };
        let mut params =
            serde_json::json!({ "seed": m.build.seed, "language": m.language, "data": data });
        // The user corpus by content, so editing a word re-runs this stage; a build without
        // one keeps the fingerprint it always had.
        if let Some(dir) = &m.language.corpus {
            params["corpus"] = serde_json::json!(
                user_corpus_digest(dir).unwrap_or_else(|e| format!("unreadable: {e}"))
            );
        }
        params
    }

    fn input_digest(&self, _ctx: &BuildContext, _shard: &Shard) -> Result<String, DatasetError> {
        // The embedded templates and corpus; a `data_root` folder is digested in `params`.
        Ok(embedded_digest())
    }

    fn run(&self, input: &StepInput<'_>) -> Result<ShardResult, DatasetError> {
        let (i, n) = (input.shard.index, input.shard.count);
        let m = &input.ctx.manifest;
        let data = load_data(m)?;
        let objects = objects_from_batch(&read_upstream(input, "objects", true)?)
            .map_err(table_err(input.dir.table("objects", true, i, n)))?;
        let objects: Vec<ObjectParts> = objects
            .iter()
            .map(|o| ObjectParts {
                object_id: o.object_id.clone(),
                category: o.category.clone(),
                parts: o
                    .parts
                    .iter()
                    .map(|p| (p.part_label, p.part_name.clone()))
                    .collect(),
            })
            .collect();
        let (mut rows, mut stats) = langshape_language::offline_rows(
            &data,
            m.build.seed,
            m.language.sentences_per_mode,
            &objects,
        );
        // With neither rewrite nor judge the LLM only serves `draft-corpus`.
        if let Some(llm) = m.language.llm.as_ref().filter(|l| l.rewrite || l.judge) {
            let key = std::env::var(&llm.api_key_env).map_err(|_| {
                DatasetError::Incomplete(format!(
                    "language.llm is configured but the environment variable {} (its API key) is not set",
                    llm.api_key_env
                ))
            })?;
            let shared = shared_for(&input.dir.root, llm.max_concurrency, llm.max_requests);
            let cache = cache_dir(&input.dir.root);
            let client = LlmClient::new(llm, key, &cache, shared)
                .map_err(|e| DatasetError::Incomplete(e.to_string()))?;
            let llm_stats = langshape_language::apply_llm(&data, &client, &objects, &mut rows);
            tracing::info!(
                shard = i,
                requests = llm_stats.requests_sent,
                cache_hits = llm_stats.cache_hits,
                fallbacks = llm_stats.fallbacks,
                "language LLM pass"
            );
            stats.llm = Some(llm_stats);
            write_stats(&cache, i, n, &stats)?;
        }
        // The last gate: a row that breaks its mode is never written.
        let before = rows.len();
        rows.retain(|r| match langshape_language::check_row(&data, r) {
            Ok(()) => true,
            Err(v) => {
                tracing::warn!(sentence = %r.sentence_id, violation = %v, "dropped a sentence");
                false
            }
        });
        if rows.len() != before {
            return Err(DatasetError::Incomplete(format!(
                "language: {} generated sentences broke their mode; this is a generator bug",
                before - rows.len()
            )));
        }
        input.progress.inc(objects.len() as u64);
        let batch =
            language_to_batch(&rows).map_err(table_err(input.dir.table("language", true, i, n)))?;
        Ok(ShardResult {
            tables: vec![batch],
            objects_done: objects.len() as u64,
            quarantined: Vec::new(),
        })
    }
}

fn write_stats(
    cache: &Path,
    i: u32,
    n: u32,
    stats: &langshape_language::LanguageStats,
) -> Result<(), DatasetError> {
    let dir = cache.join("stats");
    std::fs::create_dir_all(&dir).map_err(|e| DatasetError::io(&dir, e))?;
    let path = dir.join(format!("{}.json", shard_stem(i, n)));
    let text = serde_json::to_string_pretty(stats)
        .map_err(|e| DatasetError::Incomplete(format!("language stats: {e}")))?;
    // Atomic like every other committed file: a kill mid-write must not leave a partial
    // stats file under its final name.
    Ok(langshape_engine::writer::commit_bytes(
        &path,
        text.as_bytes(),
    )?)
}

/// SHA-256 over the embedded data files (path and contents).
pub fn embedded_digest() -> String {
    let mut all = Vec::new();
    for (p, t) in langshape_language::data::EMBEDDED {
        all.extend_from_slice(p.as_bytes());
        all.push(0);
        all.extend_from_slice(langshape_engine::writer::sha256_hex(t.as_bytes()).as_bytes());
        all.push(0);
    }
    langshape_engine::writer::sha256_hex(&all)
}

/// Digest of the `.toml` files of a user corpus folder (names and contents).
pub fn user_corpus_digest(dir: &Path) -> Result<String, DatasetError> {
    let mut all = Vec::new();
    for (p, text) in LanguageData::read_user_corpus(dir).map_err(data_err)? {
        let name = Path::new(&p)
            .file_name()
            .map(|n| n.to_string_lossy().into_owned());
        all.extend_from_slice(name.unwrap_or_default().as_bytes());
        all.push(0);
        all.extend_from_slice(langshape_engine::writer::sha256_hex(text.as_bytes()).as_bytes());
        all.push(0);
    }
    Ok(langshape_engine::writer::sha256_hex(&all))
}

/// Digest of every data file under `root/templates` and `root/corpus`.
pub fn data_digest(root: &Path) -> Result<String, DatasetError> {
    let mut all = Vec::new();
    for p in LanguageData::data_files(root).map_err(data_err)? {
        all.extend_from_slice(p.display().to_string().as_bytes());
        all.push(0);
        all.extend_from_slice(langshape_engine::fingerprint::of_file(&p)?.as_bytes());
        all.push(0);
    }
    Ok(langshape_engine::writer::sha256_hex(&all))
}

/// `langshape build --dry-run`: prints every LLM request the language stage of this build
/// would send (payloads, hashes, whether the cache already answers them) and sends nothing.
/// Objects come from the build folder's `objects` tables when label transfer has run there,
/// otherwise from the source scan with every part of each object's category.
pub fn dry_run(manifest_path: &Path, out: &Path) -> Result<(), DatasetError> {
    let m = Manifest::load(manifest_path)?;
    let Some(llm) = &m.language.llm else {
        crate::outln!("language.llm is not configured: a build sends no requests");
        return Ok(());
    };
    let dir = langshape_engine::BuildDir::new(out);
    crate::run::install_categories(&dir, &m)?;
    let data = load_data(&m)?;
    let objects = dry_run_objects(&m, &dir)?;
    let (rows, _) = langshape_language::offline_rows(
        &data,
        m.build.seed,
        m.language.sentences_per_mode,
        &objects,
    );
    let cache = cache_dir(out);
    let planned = langshape_language::planned_requests(&data, llm, &cache, &objects, &rows);
    let url = format!("{}/chat/completions", llm.base_url.trim_end_matches('/'));
    crate::outln!(
        "POST {url} with `Authorization: Bearer ${}` (the key is read from the environment at build time)",
        llm.api_key_env
    );
    let mut to_send = 0usize;
    for p in &planned {
        if !p.cached {
            to_send += 1;
        }
        crate::outln!(
            "{}",
            serde_json::json!({
                "purpose": p.purpose,
                "sentence_id": p.sentence_id,
                "request_hash": p.hash,
                "cached": p.cached,
                "payload": p.payload,
            })
        );
    }
    crate::outln!(
        "dry run: {} requests planned for {} sentences, {} answered by the cache, {} would be sent (budget {})",
        planned.len(),
        rows.len(),
        planned.len() - to_send,
        to_send,
        llm.max_requests
    );
    Ok(())
}

fn dry_run_objects(
    m: &Manifest,
    dir: &langshape_engine::BuildDir,
) -> Result<Vec<ObjectParts>, DatasetError> {
    let n = m.build.shards;
    let paths: Vec<PathBuf> = (0..n).map(|i| dir.table("objects", true, i, n)).collect();
    if paths.iter().all(|p| p.exists()) {
        let mut out = Vec::new();
        for p in &paths {
            let recs = objects_from_batch(&langshape_engine::writer::read_parquet(p)?)
                .map_err(table_err(p.clone()))?;
            out.extend(recs.into_iter().map(|o| {
                ObjectParts {
                    object_id: o.object_id,
                    category: o.category,
                    parts: o
                        .parts
                        .into_iter()
                        .map(|p| (p.part_label, p.part_name))
                        .collect(),
                }
            }));
        }
        return Ok(out);
    }
    // Scanning a procedural source writes its tree; do it in a scratch folder so a dry run
    // leaves the build folder as it was.
    let scratch = std::env::temp_dir().join(format!("langshape-dry-run-{}", std::process::id()));
    let scan_dir = if matches!(m.source, crate::manifest::SourceSection::Procedural { .. })
        && !dir.source_tree().join("langshape-source.json").exists()
    {
        langshape_engine::BuildDir::new(&scratch)
    } else {
        dir.clone()
    };
    let catalog = Catalog::prepare(m, &scan_dir);
    let _ = std::fs::remove_dir_all(&scratch);
    Ok(catalog?
        .objects
        .iter()
        .map(|o| ObjectParts {
            object_id: o.object_id.clone(),
            category: o.category.name.to_string(),
            parts: o
                .category
                .global_labels()
                .filter_map(|l| o.category.part_name(l).map(|n| (l, n.to_string())))
                .collect(),
        })
        .collect())
}

/// The records of a `language` shard (tests and tools).
pub fn read_language(path: &Path) -> Result<Vec<LanguageRecord>, DatasetError> {
    let b = langshape_engine::writer::read_parquet(path)?;
    langshape_schema::language::language_from_batch(&b).map_err(table_err(path.to_path_buf()))
}
