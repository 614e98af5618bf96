//! The `[language]` manifest section: sentences per mode, an optional data folder and the
//! optional `[language.llm]` backend.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// `[language]`: the sentences written per (object, part), offline or through an LLM.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct LanguageParams {
    /// Sentences written per (object, part) for each language mode.
    pub sentences_per_mode: u32,
    /// A folder holding `templates/` and `corpus/` to use instead of the copies embedded in
    /// the binary; absolute, or relative to the working directory of the build.
    pub data_root: Option<PathBuf>,
    /// A user corpus merged into the built-in one: a folder with any of `categories.toml`,
    /// `parts.toml`, `affordances.toml` in the format of `corpus/` (words for categories a
    /// source declares, or more entries); relative to the manifest's folder.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub corpus: Option<PathBuf>,
    /// The LLM backend; offline generation only when absent.
    pub llm: Option<LlmParams>,
}

impl Default for LanguageParams {
    fn default() -> Self {
        Self {
            sentences_per_mode: 2,
            data_root: None,
            corpus: None,
            llm: None,
        }
    }
}

/// An OpenAI-compatible chat-completions backend.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct LlmParams {
    /// e.g. `https://api.openai.com/v1`; requests go to `<base_url>/chat/completions`.
    pub base_url: String,
    /// The model name sent with every request.
    pub model: String,
    /// Name of the environment variable holding the API key (the key itself never appears
    /// in a manifest, a log or an output).
    pub api_key_env: String,
    /// Requests in flight at once, over the whole build.
    pub max_concurrency: u32,
    /// Requests sent per build process (retries included); the rest falls back offline.
    pub max_requests: u64,
    /// Per-request timeout, seconds.
    pub timeout_s: f64,
    /// Retries of one request after 429, 5xx, a timeout or a malformed body.
    pub max_retries: u32,
    /// First backoff step, milliseconds (doubled per retry, with jitter).
    pub backoff_ms: u64,
    /// Longest accepted answer, characters.
    pub max_answer_chars: usize,
    /// Sampling temperature sent with every request.
    pub temperature: f64,
    /// Rewrite each filled template into fluent, varied wording.
    pub rewrite: bool,
    /// Ask the model which part each final sentence refers to and record agreement. With
    /// neither `rewrite` nor `judge`, a build sends nothing: the LLM only serves
    /// `langshape draft-corpus`.
    pub judge: bool,
}

impl Default for LlmParams {
    fn default() -> Self {
        Self {
            base_url: String::new(),
            model: String::new(),
            api_key_env: "LANGSHAPE_LLM_API_KEY".into(),
            max_concurrency: 4,
            max_requests: 100_000,
            timeout_s: 60.0,
            max_retries: 4,
            backoff_ms: 500,
            max_answer_chars: 300,
            temperature: 0.7,
            rewrite: true,
            judge: false,
        }
    }
}

/// A `[language]` value out of range.
#[derive(Debug, thiserror::Error)]
#[error("`{key}` {problem}")]
pub struct ParamsError {
    /// The key at fault (`sentences_per_mode`, `llm.base_url`, ...).
    pub key: String,
    /// What is wrong with its value.
    pub problem: String,
}

fn err(key: &str, problem: impl Into<String>) -> ParamsError {
    ParamsError {
        key: key.into(),
        problem: problem.into(),
    }
}

impl LanguageParams {
    /// Checks ranges, naming the first bad key.
    pub fn validate(&self) -> Result<(), ParamsError> {
        if self.sentences_per_mode == 0 || self.sentences_per_mode > 100 {
            return Err(err(
                "sentences_per_mode",
                format!("must be between 1 and 100, got {}", self.sentences_per_mode),
            ));
        }
        if let Some(l) = &self.llm {
            if !(l.base_url.starts_with("http://") || l.base_url.starts_with("https://")) {
                return Err(err("llm.base_url", "must start with http:// or https://"));
            }
            if l.model.trim().is_empty() {
                return Err(err("llm.model", "must not be empty"));
            }
            let name_ok = !l.api_key_env.is_empty()
                && l.api_key_env
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_');
            if !name_ok {
                return Err(err(
                    "llm.api_key_env",
                    "must name an environment variable (letters, digits, _)",
                ));
            }
            if l.max_concurrency == 0 || l.max_concurrency > 256 {
                return Err(err("llm.max_concurrency", "must be between 1 and 256"));
            }
            if !(l.timeout_s.is_finite() && l.timeout_s > 0.0 && l.timeout_s <= 600.0) {
                return Err(err("llm.timeout_s", "must be in (0, 600] seconds"));
            }
            if l.max_retries > 20 {
                return Err(err("llm.max_retries", "must be at most 20"));
            }
            if l.backoff_ms > 60_000 {
                return Err(err("llm.backoff_ms", "must be at most 60000"));
            }
            if l.max_answer_chars < 16 || l.max_answer_chars > 4000 {
                return Err(err("llm.max_answer_chars", "must be between 16 and 4000"));
            }
            if !(0.0..=2.0).contains(&l.temperature) {
                return Err(err("llm.temperature", "must be between 0 and 2"));
            }
        }
        Ok(())
    }
}
