//! `langshape draft-corpus`: the LLM drafts the corpus entries a build lacks (the words of
//! categories a source declares), and they are appended to a user corpus folder for review.
//!
//! Drafting is a command of its own rather than a side effect of `build`, so that what a
//! build reads is always a committed file: two ranks of a build, or a rebuild next year,
//! cannot see different answers of the model.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use langshape_language::draft::{Drafts, affordances_toml, categories_toml, draft};
use langshape_language::{LanguageData, LlmClient, Shared};

use crate::DatasetError;
use crate::manifest::Manifest;

/// What a drafting run did.
#[derive(Debug, Clone)]
pub struct DraftReport {
    /// The corpus folder the drafts were appended to.
    pub out: PathBuf,
    /// Entries that were missing before.
    pub missing_before: usize,
    /// Entries drafted and appended.
    pub drafted: usize,
    /// `(entry, why)` of the entries the model could not draft within the rules.
    pub rejected: Vec<(String, String)>,
    /// Answers served from the cache.
    pub cache_hits: u64,
    /// Entries still missing with the folder's files merged in.
    pub missing_after: usize,
    /// Whether the manifest's `[language] corpus` already names `out`.
    pub manifest_names_out: bool,
}

fn err(message: String) -> DatasetError {
    DatasetError::Incomplete(message)
}

/// Drafts every corpus entry the build of `manifest_path` lacks into `out` (default: the
/// manifest's `language.corpus`, else `corpus/` beside the manifest).
pub fn draft_corpus(manifest_path: &Path, out: Option<&Path>) -> Result<DraftReport, DatasetError> {
    let m = Manifest::load(manifest_path)?;
    let Some(llm) = &m.language.llm else {
        return Err(err(format!(
            "{}: draft-corpus needs an LLM: add a [language.llm] section (base_url, model, api_key_env)",
            manifest_path.display()
        )));
    };
    let key = std::env::var(&llm.api_key_env).map_err(|_| {
        err(format!(
            "the environment variable {} (the API key of [language.llm]) is not set",
            llm.api_key_env
        ))
    })?;
    crate::run::install_source_categories(&m)?;
    let (files, user) = crate::steps::language::data_files(&m)?;
    let lang = |e: langshape_language::LanguageError| err(format!("language data: {e}"));
    let missing = LanguageData::missing_words(&files, &user).map_err(lang)?;
    let base = manifest_path
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));
    let out = match (out, &m.language.corpus) {
        (Some(o), _) => o.to_path_buf(),
        (None, Some(c)) => c.clone(),
        (None, None) => base.join("corpus"),
    };
    let manifest_names_out = m
        .language
        .corpus
        .as_deref()
        .is_some_and(|c| std::fs::canonicalize(c).ok() == std::fs::canonicalize(&out).ok());
    let missing_before = missing.categories.len() + missing.parts.len();
    let mut report = DraftReport {
        out: out.clone(),
        missing_before,
        drafted: 0,
        rejected: Vec::new(),
        cache_hits: 0,
        missing_after: missing_before,
        manifest_names_out,
    };
    if missing.is_empty() {
        return Ok(report);
    }
    let (object_words, part_words) = LanguageData::vocabularies(&files, &user).map_err(lang)?;
    let cache = out.join(".llm-cache");
    let shared = Arc::new(Shared::new(llm.max_concurrency, llm.max_requests));
    let client = LlmClient::new(llm, key, &cache, shared).map_err(|e| err(e.to_string()))?;
    let parts_of = |c: &str| {
        langshape_schema::category_by_name(c)
            .map(|c| c.parts.to_vec())
            .unwrap_or_default()
    };
    let drafts = draft(&client, &missing, &parts_of, &object_words, &part_words);
    append_drafts(&out, &drafts, &llm.model)?;
    report.drafted = drafts.categories.len() + drafts.parts.len();
    report.cache_hits = drafts.cache_hits;
    report.rejected = drafts.rejected;
    // The folder as a build would read it: every rule checked again on the written files.
    let written = LanguageData::read_user_corpus(&out).map_err(lang)?;
    let user_now = if manifest_names_out || m.language.corpus.is_none() {
        written
    } else {
        let mut u = user.clone();
        u.extend(written);
        u
    };
    let after = LanguageData::missing_words(&files, &user_now).map_err(lang)?;
    report.missing_after = after.categories.len() + after.parts.len();
    Ok(report)
}

/// Appends the drafts to `out/categories.toml` and `out/affordances.toml` (atomically, each
/// under a comment saying they are drafts to review).
fn append_drafts(out: &Path, drafts: &Drafts, model: &str) -> Result<(), DatasetError> {
    std::fs::create_dir_all(out).map_err(|e| DatasetError::io(out, e))?;
    let header = format!(
        "\n# Drafted by the LLM `{model}` with `langshape draft-corpus`: review, edit and commit.\n"
    );
    for (name, text) in [
        ("categories.toml", categories_toml(&drafts.categories)),
        ("affordances.toml", affordances_toml(&drafts.parts)),
    ] {
        if text.is_empty() {
            continue;
        }
        let path = out.join(name);
        let mut body = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(DatasetError::io(&path, e)),
        };
        body.push_str(&header);
        body.push_str(&text);
        langshape_engine::writer::commit_bytes(&path, body.as_bytes())?;
    }
    Ok(())
}
