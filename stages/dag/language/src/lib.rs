//! Part-affordance language for langshape: templates and corpus as data, the seven language
//! modes and their checker, the deterministic offline generator, and the optional LLM backend
//! (rewrite and consistency judge) whose every answer is validated before it is used.
//!
//! Pure domain code: it knows nothing of shards or build folders; the caller passes the
//! objects, the seed and the cache folder.

#![warn(missing_docs)]

pub mod corpus;
pub mod data;
pub mod draft;
pub mod generate;
pub mod llm;
pub mod modes;
pub mod params;
pub mod structured;
pub mod text;

#[cfg(test)]
mod schema_tests;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use langshape_schema::language::LanguageRecord;
use serde::Serialize;

pub use corpus::MissingWords;
pub use data::{Kind, LanguageData, Slot, Template};
pub use generate::Sentence;
pub use llm::{Answer, LlmClient, LlmError, Shared, payload_hash};
pub use modes::{Candidate, Mode, Violation};
pub use params::{LanguageParams, LlmParams, ParamsError};

/// Why the templates or the corpus cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum LanguageError {
    /// A data file is missing, does not parse, or breaks a rule.
    #[error("{file}: {entry}: {problem}")]
    Data {
        /// The file (path as given, or a folder such as `templates/`).
        file: String,
        /// The entry at fault (`category `mug``, `template `...``, or `(file)`).
        entry: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A data file or folder cannot be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The corpus breaks its rules in several places: each one (a [`LanguageError::Data`]),
    /// one per line in the order checked, so one run reports everything there is to fix.
    #[error(
        "the corpus breaks its rules in {} places:{}",
        .0.len(),
        corpus::listing(.0)
    )]
    Corpus(Vec<LanguageError>),
}

/// An object and the parts it has (global label, part name), as the `objects` table says.
#[derive(Debug, Clone)]
pub struct ObjectParts {
    /// The object's id (`<synset>/<model_id>`).
    pub object_id: String,
    /// Its category name.
    pub category: String,
    /// (GLOBAL label, part name) of each part it has.
    pub parts: Vec<(u8, String)>,
}

/// Counts of one generation run (a shard), written into the build's language stats.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct LanguageStats {
    /// Sentences written.
    pub sentences: u64,
    /// Sentences written per mode name.
    pub per_mode: BTreeMap<String, u64>,
    /// Sentences no template fill could make obey its mode (never written).
    pub dropped: u64,
    /// What the LLM backend did, when it ran.
    pub llm: Option<LlmStats>,
}

/// Counts of the LLM backend over one run.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct LlmStats {
    /// HTTP requests sent (retries included).
    pub requests_sent: u64,
    /// Answers taken from the on-disk cache.
    pub cache_hits: u64,
    /// Prompt tokens the server billed (cached answers not counted).
    pub prompt_tokens: u64,
    /// Completion tokens the server billed (cached answers not counted).
    pub completion_tokens: u64,
    /// Rewrites that passed validation and replaced the offline text.
    pub rewrites_accepted: u64,
    /// Rewrites that fell back to the offline sentence.
    pub fallbacks: u64,
    /// The fallbacks by reason (the reason's text before any `:`).
    pub fallback_reasons: BTreeMap<String, u64>,
    /// Judge answers naming one of the object's parts.
    pub judged: u64,
    /// Judged sentences whose answer is the sentence's own part.
    pub judge_agreed: u64,
    /// Judge answers that named no listed part.
    pub judge_invalid: u64,
    /// Judge requests that got no answer.
    pub judge_failed: u64,
    /// `judge_agreed / judged`, when anything was judged.
    pub agreement_rate: Option<f64>,
}

impl LlmStats {
    /// Adds `o`'s counts to these and recomputes the agreement rate.
    pub fn add(&mut self, o: &LlmStats) {
        self.requests_sent += o.requests_sent;
        self.cache_hits += o.cache_hits;
        self.prompt_tokens += o.prompt_tokens;
        self.completion_tokens += o.completion_tokens;
        self.rewrites_accepted += o.rewrites_accepted;
        self.fallbacks += o.fallbacks;
        for (k, v) in &o.fallback_reasons {
            *self.fallback_reasons.entry(k.clone()).or_insert(0) += v;
        }
        self.judged += o.judged;
        self.judge_agreed += o.judge_agreed;
        self.judge_invalid += o.judge_invalid;
        self.judge_failed += o.judge_failed;
        self.agreement_rate =
            (self.judged > 0).then(|| self.judge_agreed as f64 / self.judged as f64);
    }

    fn count_answer(&mut self, a: &Answer) {
        if a.from_cache {
            self.cache_hits += 1;
        }
        self.requests_sent += u64::from(a.attempts);
        // Tokens are what the server billed: cached answers cost nothing this run.
        if !a.from_cache {
            self.prompt_tokens += a.prompt_tokens;
            self.completion_tokens += a.completion_tokens;
        }
    }
}

/// The offline rows of a set of objects: every part, every mode, `per_mode` sentences.
pub fn offline_rows(
    data: &LanguageData,
    seed: u64,
    per_mode: u32,
    objects: &[ObjectParts],
) -> (Vec<LanguageRecord>, LanguageStats) {
    let mut rows = Vec::new();
    let mut stats = LanguageStats::default();
    for o in objects {
        for (label, part) in &o.parts {
            let (sentences, dropped) =
                data.generate(seed, &o.object_id, &o.category, *label, part, per_mode);
            stats.dropped += dropped;
            for s in sentences {
                *stats
                    .per_mode
                    .entry(s.mode.as_str().to_string())
                    .or_insert(0) += 1;
                rows.push(LanguageRecord {
                    object_id: o.object_id.clone(),
                    category: o.category.clone(),
                    part_label: *label,
                    part_name: part.clone(),
                    sentence_id: s.sentence_id,
                    template_id: s.template_id,
                    kind: s.kind.as_str().to_string(),
                    mode: s.mode.as_str().to_string(),
                    text: s.text,
                    slot_object: s.object,
                    slot_part: s.part,
                    slot_affordance: s.affordance,
                    slot_intention: s.intention,
                    generator: "offline".into(),
                    request_hash: None,
                    fallback: None,
                    judge_part: None,
                    judge_agrees: None,
                    judge_request_hash: None,
                });
            }
        }
    }
    stats.sentences = rows.len() as u64;
    (rows, stats)
}

fn kind_of(s: &str) -> Option<Kind> {
    [Kind::Fragment]
        .into_iter()
        .chain(Kind::SENTENCE_KINDS)
        .find(|k| k.as_str() == s)
}

/// Checks a written row against its mode (used on every row before it is written, and by
/// tests over whole tables). Offline rows must also still carry their affordance/intention.
pub fn check_row(data: &LanguageData, r: &LanguageRecord) -> Result<(), Violation> {
    let bad = |p: &str| Violation {
        mode: "unknown",
        problem: p.to_string(),
        text: r.text.clone(),
    };
    let kind = kind_of(&r.kind).ok_or_else(|| bad("unknown sentence kind"))?;
    let mode = Mode::parse(&r.mode).ok_or_else(|| bad("unknown language mode"))?;
    let purpose = if r.generator == "offline" {
        r.slot_affordance.as_deref().or(r.slot_intention.as_deref())
    } else {
        None
    };
    data.check(&Candidate {
        text: &r.text,
        kind,
        mode,
        category: &r.category,
        part: &r.part_name,
        purpose,
    })
}

fn mode_rule(r: &LanguageRecord, mode: Mode) -> String {
    let object = r.slot_object.as_deref().unwrap_or(&r.category);
    let part = r.slot_part.as_deref().unwrap_or(&r.part_name);
    match mode {
        Mode::FullData => "Keep every detail it gives.".to_string(),
        Mode::KnownAll => {
            format!("Keep the object ('{object}'), the part ('{part}') and the purpose.")
        }
        Mode::OneBestPart => format!(
            "Keep the object ('{object}') and the part ('{part}'), mention no other part, keep the purpose."
        ),
        Mode::PartKnownObjectUnknown => format!(
            "Keep the part ('{part}') and the purpose; never name the object or any word for it."
        ),
        Mode::PartUnknownObjectKnown => {
            format!("Keep the object ('{object}') and the purpose; never name any part of it.")
        }
        Mode::PartUnknownObjectUnknown => {
            "Keep only the purpose; name neither the object nor any of its parts.".to_string()
        }
        Mode::PartObjectFragment => format!(
            "Keep it a short noun phrase naming the object ('{object}') and the part ('{part}'), without a verb, a capital letter or final punctuation."
        ),
    }
}

/// System and user prompts of a rewrite request.
pub fn rewrite_prompt(r: &LanguageRecord) -> (String, String) {
    let mode = Mode::parse(&r.mode).unwrap_or(Mode::FullData);
    let system = format!(
        "You rewrite what a person says to a robot about grasping an object. Reword the user's {} into fluent, natural, varied English that keeps its meaning, its sentence type and its final punctuation. {} Reply with the rewritten text only, on one line.",
        if r.kind == "fragment" {
            "phrase"
        } else {
            "sentence"
        },
        mode_rule(r, mode)
    );
    (system, r.text.clone())
}

/// System and user prompts of a judge request (sent with [`judge_schema`]).
pub fn judge_prompt(text: &str, parts: &[String]) -> (String, String) {
    let system = format!(
        "You play a person checking an instruction given to a robot. The object in front of the robot has these parts: {}. Which one part does the instruction refer to? Answer with one JSON object {{\"part\": \"<exactly one part name from the list>\"}} and nothing else.",
        parts.join(", ")
    );
    (system, text.to_string())
}

/// Name of the judge's answer schema in `response_format`.
pub const JUDGE_SCHEMA: &str = "judge_part";

/// The JSON Schema of a judge answer about an object with `parts`.
pub fn judge_schema(parts: &[String]) -> serde_json::Value {
    structured::judge_schema(parts)
}

/// The judge request's payload as first sent: the prompt with its answer schema.
fn judge_payload(params: &LlmParams, text: &str, parts: &[String]) -> serde_json::Value {
    let (sys, user) = judge_prompt(text, parts);
    structured::with_schema(
        &llm::chat_payload(params, &sys, &user),
        JUDGE_SCHEMA,
        &judge_schema(parts),
    )
}

/// Validates a rewrite: one clean line within the length cap that still obeys the mode.
pub fn validate_rewrite(
    data: &LanguageData,
    max_chars: usize,
    r: &LanguageRecord,
    content: &str,
) -> Result<String, String> {
    let t = content.trim();
    let t = t
        .strip_prefix('"')
        .and_then(|x| x.strip_suffix('"'))
        .unwrap_or(t)
        .trim();
    if t.is_empty() {
        return Err("empty answer".into());
    }
    if t.chars().count() > max_chars {
        return Err("answer too long".into());
    }
    if t.chars().any(char::is_control) {
        return Err("control characters".into());
    }
    let candidate = LanguageRecord {
        text: t.to_string(),
        generator: "llm".into(),
        ..r.clone()
    };
    check_row(data, &candidate).map_err(|v| format!("breaks its mode: {}", v.problem))?;
    Ok(t.to_string())
}

/// Validates a judge answer: exactly one of the listed part names, as the JSON object the
/// schema asks for (`{"part": "handle"}`) or bare (`handle`: what a server without schema
/// support, or an answer cached before the schema, may hold).
pub fn validate_judge(parts: &[String], content: &str) -> Option<String> {
    let named = structured::string_field(content, "part");
    let t = named
        .as_deref()
        .unwrap_or(content)
        .trim()
        .trim_matches(|c: char| c == '"' || c == '\'' || c == '.' || c.is_whitespace())
        .to_lowercase();
    if t.chars().any(char::is_control) || t.len() > 64 {
        return None;
    }
    parts.iter().find(|p| **p == t).cloned()
}

fn reason_key(e: &LlmError) -> String {
    match e {
        LlmError::Budget { .. } => "budget spent".into(),
        LlmError::Exhausted { .. } => "retries exhausted".into(),
        LlmError::Refused { status, .. } => format!("HTTP {status}"),
        LlmError::Client(_) => "client error".into(),
    }
}

/// Runs `f` over `items` on up to `threads` threads; results in input order.
fn parallel_map<T: Sync, R: Send>(
    threads: usize,
    items: &[T],
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let threads = threads.clamp(1, items.len().max(1));
    let mut out: Vec<(usize, R)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::SeqCst);
                        let Some(it) = items.get(i) else { break };
                        mine.push((i, f(it)));
                    }
                    mine
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_default())
            .collect()
    });
    out.sort_by_key(|(i, _)| *i);
    out.into_iter().map(|(_, r)| r).collect()
}

/// The distinct part names of each object, for the judge.
fn part_lists(objects: &[ObjectParts]) -> BTreeMap<&str, Vec<String>> {
    objects
        .iter()
        .map(|o| {
            let names: BTreeSet<String> = o.parts.iter().map(|(_, n)| n.clone()).collect();
            (o.object_id.as_str(), names.into_iter().collect())
        })
        .collect()
}

/// Rewrites and/or judges every row through the LLM; any invalid or missing answer keeps the
/// offline sentence and is counted. No row is ever lost.
pub fn apply_llm(
    data: &LanguageData,
    client: &LlmClient,
    objects: &[ObjectParts],
    rows: &mut [LanguageRecord],
) -> LlmStats {
    let p = client.params().clone();
    let lists = part_lists(objects);
    let results: Vec<(LanguageRecord, LlmStats)> =
        parallel_map(p.max_concurrency as usize, rows, |r| {
            let mut st = LlmStats::default();
            let mut row = r.clone();
            if p.rewrite {
                let (sys, user) = rewrite_prompt(r);
                let payload = client.payload(&sys, &user);
                row.request_hash = Some(payload_hash(&payload));
                let reason = match client.chat(&payload) {
                    Ok(a) => {
                        st.count_answer(&a);
                        match validate_rewrite(data, p.max_answer_chars, r, &a.content) {
                            Ok(t) => {
                                row.text = t;
                                row.generator = p.model.clone();
                                None
                            }
                            Err(e) => Some(e),
                        }
                    }
                    Err(e) => {
                        st.requests_sent += u64::from(e.attempts());
                        Some(reason_key(&e))
                    }
                };
                match reason {
                    None => st.rewrites_accepted += 1,
                    Some(why) => {
                        st.fallbacks += 1;
                        let key = why.split(':').next().unwrap_or(&why).to_string();
                        *st.fallback_reasons.entry(key).or_insert(0) += 1;
                        row.fallback = Some(why);
                    }
                }
            }
            if p.judge {
                let parts = lists.get(r.object_id.as_str()).cloned().unwrap_or_default();
                let (sys, user) = judge_prompt(&row.text, &parts);
                let payload = client.payload(&sys, &user);
                let schema = judge_schema(&parts);
                let first = structured::with_schema(&payload, JUDGE_SCHEMA, &schema);
                row.judge_request_hash = Some(payload_hash(&first));
                match client.chat_structured(&payload, JUDGE_SCHEMA, &schema) {
                    Ok(a) => {
                        // The payload answered: without the schema where the server refused it.
                        row.judge_request_hash = Some(a.hash.clone());
                        st.count_answer(&a);
                        match validate_judge(&parts, &a.content) {
                            Some(part) => {
                                st.judged += 1;
                                let agrees = part == r.part_name;
                                st.judge_agreed += u64::from(agrees);
                                row.judge_agrees = Some(agrees);
                                row.judge_part = Some(part);
                            }
                            None => st.judge_invalid += 1,
                        }
                    }
                    Err(e) => {
                        st.requests_sent += u64::from(e.attempts());
                        st.judge_failed += 1;
                    }
                }
            }
            (row, st)
        });
    let mut total = LlmStats::default();
    for (slot, (row, st)) in rows.iter_mut().zip(results) {
        *slot = row;
        total.add(&st);
    }
    total
}

/// One request a build would send (for `--dry-run`).
#[derive(Debug, Clone, Serialize)]
pub struct PlannedRequest {
    /// `rewrite` or `judge`.
    pub purpose: &'static str,
    /// The sentence the request is about.
    pub sentence_id: String,
    /// The payload's hash (its cache key).
    pub hash: String,
    /// Already answered in the cache: a build would not send it.
    pub cached: bool,
    /// The chat-completions payload.
    pub payload: serde_json::Value,
}

/// The requests `apply_llm` would make for `rows`, without sending any. A judge request
/// whose rewrite is not cached yet is shown on the offline text (the real one depends on the
/// answer).
pub fn planned_requests(
    data: &LanguageData,
    params: &LlmParams,
    cache_dir: &Path,
    objects: &[ObjectParts],
    rows: &[LanguageRecord],
) -> Vec<PlannedRequest> {
    let lists = part_lists(objects);
    let payload = |sys: &str, user: &str| llm::chat_payload(params, sys, user);
    let mut out = Vec::new();
    for r in rows {
        let mut text = r.text.clone();
        if params.rewrite {
            let (sys, user) = rewrite_prompt(r);
            let p = payload(&sys, &user);
            let hash = payload_hash(&p);
            let cached = llm::read_cache(cache_dir, &hash);
            if let Some(t) = cached
                .as_ref()
                .and_then(|a| validate_rewrite(data, params.max_answer_chars, r, &a.content).ok())
            {
                text = t;
            }
            out.push(PlannedRequest {
                purpose: "rewrite",
                sentence_id: r.sentence_id.clone(),
                hash,
                cached: cached.is_some(),
                payload: p,
            });
        }
        if params.judge {
            let parts = lists.get(r.object_id.as_str()).cloned().unwrap_or_default();
            let p = judge_payload(params, &text, &parts);
            let hash = payload_hash(&p);
            // Answered either way: with the schema, or without it from a server that refused it.
            let (sys, user) = judge_prompt(&text, &parts);
            let plain = payload_hash(&payload(&sys, &user));
            out.push(PlannedRequest {
                purpose: "judge",
                sentence_id: r.sentence_id.clone(),
                cached: llm::read_cache(cache_dir, &hash).is_some()
                    || llm::read_cache(cache_dir, &plain).is_some(),
                hash,
                payload: p,
            });
        }
    }
    out
}
