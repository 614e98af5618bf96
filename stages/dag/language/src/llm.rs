//! The LLM backend: an OpenAI-compatible chat-completions client (reqwest, blocking) with a
//! persistent on-disk cache keyed by the payload's SHA-256, a build-wide concurrency bound and
//! request budget, and retries with exponential backoff and jitter on 429, 5xx, timeouts and
//! malformed bodies (honouring Retry-After). The API key is held in memory only: it is not
//! part of the payload, the cache key, the cache files, any error or any log line.
//!
//! Requests that expect JSON carry a JSON Schema ([`LlmClient::chat_structured`]); a server
//! that refuses it is asked again without, once, and not asked with one again that build.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::Duration;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::params::LlmParams;

/// Longest Retry-After honoured, so a hostile header cannot stall a build.
const MAX_RETRY_AFTER: Duration = Duration::from_secs(30);

/// Why a request got no answer.
#[derive(Debug, thiserror::Error)]
pub enum LlmError {
    /// The build's request budget ran out before (or between) attempts.
    #[error("the request budget of this build ({budget} requests) is spent")]
    Budget {
        /// The budget, in requests.
        budget: u64,
        /// Attempts this request made before the budget ran out.
        attempts: u32,
    },
    /// Every retry failed (429, 5xx, a timeout or a malformed body).
    #[error("gave up after {attempts} attempts: {last}")]
    Exhausted {
        /// Attempts made.
        attempts: u32,
        /// What went wrong the last time.
        last: String,
    },
    /// The server answered with a status that is not worth a retry.
    #[error("the server refused the request: HTTP {status}")]
    Refused {
        /// The HTTP status.
        status: u16,
        /// Attempts made.
        attempts: u32,
    },
    /// The HTTP client could not be built.
    #[error("cannot build the HTTP client: {0}")]
    Client(String),
}

impl LlmError {
    /// HTTP requests the failed request sent.
    pub fn attempts(&self) -> u32 {
        match self {
            LlmError::Client(_) => 0,
            LlmError::Budget { attempts, .. }
            | LlmError::Exhausted { attempts, .. }
            | LlmError::Refused { attempts, .. } => *attempts,
        }
    }

    /// The same error counting `more` requests sent before it (a refused schema request).
    fn after(mut self, more: u32) -> Self {
        match &mut self {
            LlmError::Client(_) => {}
            LlmError::Budget { attempts, .. }
            | LlmError::Exhausted { attempts, .. }
            | LlmError::Refused { attempts, .. } => *attempts += more,
        }
        self
    }
}

/// Whether a status answering a request with `response_format` says the server does not take
/// it: a client error other than a bad key (401), a forbidden model (403) or a rate limit
/// (429), which say nothing about the schema and would fail the same way without it.
fn refuses_schema(status: u16) -> bool {
    (400..500).contains(&status) && !matches!(status, 401 | 403 | 429)
}

/// State shared by every client of one build: the concurrency bound and the budget.
#[derive(Debug)]
pub struct Shared {
    in_flight: Mutex<u32>,
    freed: Condvar,
    max_in_flight: u32,
    sent: AtomicU64,
    budget: u64,
    schemas_refused: AtomicBool,
}

impl Shared {
    /// At most `max_in_flight` requests at once (at least 1) and `budget` in all.
    pub fn new(max_in_flight: u32, budget: u64) -> Self {
        Self {
            in_flight: Mutex::new(0),
            freed: Condvar::new(),
            max_in_flight: max_in_flight.max(1),
            sent: AtomicU64::new(0),
            budget,
            schemas_refused: AtomicBool::new(false),
        }
    }

    /// Whether the server refused a request carrying a JSON Schema during this build (the
    /// build's structured requests are then sent without one).
    pub fn refuses_schemas(&self) -> bool {
        self.schemas_refused.load(Ordering::SeqCst)
    }

    /// Requests sent so far (retries included).
    pub fn sent(&self) -> u64 {
        self.sent.load(Ordering::SeqCst)
    }

    fn take_budget(&self) -> bool {
        let prev = self.sent.fetch_add(1, Ordering::SeqCst);
        if prev >= self.budget {
            self.sent.fetch_sub(1, Ordering::SeqCst);
            false
        } else {
            true
        }
    }

    fn acquire(&self) -> Permit<'_> {
        let mut n = self.in_flight.lock().unwrap_or_else(|e| e.into_inner());
        while *n >= self.max_in_flight {
            n = self.freed.wait(n).unwrap_or_else(|e| e.into_inner());
        }
        *n += 1;
        Permit(self)
    }
}

struct Permit<'a>(&'a Shared);

impl Drop for Permit<'_> {
    fn drop(&mut self) {
        let mut n = self.0.in_flight.lock().unwrap_or_else(|e| e.into_inner());
        *n = n.saturating_sub(1);
        self.0.freed.notify_one();
    }
}

/// One answer of the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Answer {
    /// The message content of the first choice.
    pub content: String,
    /// Prompt tokens the server reported.
    pub prompt_tokens: u64,
    /// Completion tokens the server reported.
    pub completion_tokens: u64,
    /// Payload hash: the cache key and the `request_hash` column.
    #[serde(skip)]
    pub hash: String,
    /// Read from the on-disk cache rather than the server.
    #[serde(skip)]
    pub from_cache: bool,
    /// HTTP requests this answer took (0 from the cache).
    #[serde(skip)]
    pub attempts: u32,
}

/// SHA-256 (hex) of a payload's canonical JSON.
pub fn payload_hash(payload: &serde_json::Value) -> String {
    let d = Sha256::digest(payload.to_string().as_bytes());
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// A chat-completions client of one build (see the module doc), holding the API key.
pub struct LlmClient {
    params: LlmParams,
    key: String,
    http: reqwest::blocking::Client,
    cache_dir: PathBuf,
    shared: std::sync::Arc<Shared>,
}

impl std::fmt::Debug for LlmClient {
    // The key is left out on purpose.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LlmClient")
            .field("base_url", &self.params.base_url)
            .field("model", &self.params.model)
            .field("cache_dir", &self.cache_dir)
            .finish_non_exhaustive()
    }
}

impl LlmClient {
    /// A client of the backend `params` with API key `key`, caching answers under
    /// `cache_dir` and sharing `shared`'s bounds with the build's other clients.
    pub fn new(
        params: &LlmParams,
        key: String,
        cache_dir: &Path,
        shared: std::sync::Arc<Shared>,
    ) -> Result<Self, LlmError> {
        let http = reqwest::blocking::Client::builder()
            .timeout(Duration::from_secs_f64(params.timeout_s))
            .build()
            .map_err(|e| LlmError::Client(e.without_url().to_string()))?;
        Ok(Self {
            params: params.clone(),
            key,
            http,
            cache_dir: cache_dir.to_path_buf(),
            shared,
        })
    }

    /// The backend settings.
    pub fn params(&self) -> &LlmParams {
        &self.params
    }

    /// The chat-completions payload of a system + user prompt.
    pub fn payload(&self, system: &str, user: &str) -> serde_json::Value {
        chat_payload(&self.params, system, user)
    }

    /// Answers `plain` asking for JSON valid against `schema` (see
    /// [`crate::structured::with_schema`]); `name` names the schema.
    ///
    /// The request with the schema is tried first (its cached answer, else the server). A
    /// server that refuses it (a 4xx other than 401, 403 and 429) is asked `plain` once more, and the shared
    /// state remembers it so the build's later requests go without the schema at once. Either
    /// way the answer is cached under the payload it answered, and its `attempts` count every
    /// request sent, the refused one included.
    pub fn chat_structured(
        &self,
        plain: &serde_json::Value,
        name: &str,
        schema: &serde_json::Value,
    ) -> Result<Answer, LlmError> {
        let with = crate::structured::with_schema(plain, name, schema);
        if !self.shared.refuses_schemas() {
            return match self.chat(&with) {
                Err(LlmError::Refused { status, attempts }) if refuses_schema(status) => {
                    if !self.shared.schemas_refused.swap(true, Ordering::SeqCst) {
                        tracing::warn!(
                            status,
                            "the LLM server refuses response_format json_schema: this build's \
                             structured requests go without it, their answers parsed leniently"
                        );
                    }
                    let mut a = self.chat(plain).map_err(|e| e.after(attempts))?;
                    a.attempts += attempts;
                    Ok(a)
                }
                other => other,
            };
        }
        // An answer to the schema request cached by an earlier run stays good.
        match self.cached(&payload_hash(&with)) {
            Some(a) => Ok(a),
            None => self.chat(plain),
        }
    }

    fn cache_path(&self, hash: &str) -> PathBuf {
        cache_file(&self.cache_dir, hash)
    }

    /// The cached answer of a payload, if any.
    pub fn cached(&self, hash: &str) -> Option<Answer> {
        read_cache(&self.cache_dir, hash)
    }

    /// Answers a payload from the cache or the server.
    pub fn chat(&self, payload: &serde_json::Value) -> Result<Answer, LlmError> {
        let hash = payload_hash(payload);
        if let Some(a) = self.cached(&hash) {
            return Ok(a);
        }
        let url = format!(
            "{}/chat/completions",
            self.params.base_url.trim_end_matches('/')
        );
        let mut last = String::new();
        let attempts_max = self.params.max_retries + 1;
        for attempt in 0..attempts_max {
            if !self.shared.take_budget() {
                return Err(LlmError::Budget {
                    budget: self.shared.budget,
                    attempts: attempt,
                });
            }
            let outcome = {
                let _permit = self.shared.acquire();
                self.http
                    .post(&url)
                    .bearer_auth(&self.key)
                    .json(payload)
                    .send()
                    .and_then(|r| {
                        let status = r.status().as_u16();
                        let retry_after = r
                            .headers()
                            .get(reqwest::header::RETRY_AFTER)
                            .and_then(|v| v.to_str().ok())
                            .and_then(|v| v.trim().parse::<f64>().ok());
                        // A server (or proxy) may echo the Authorization header back; the key
                        // must never reach the cache, the table or a log through the body.
                        r.text()
                            .map(|body| (status, retry_after, redact(body, &self.key)))
                    })
            };
            let wait = match outcome {
                Ok((200, _, body)) => match parse_completion(&body) {
                    Some(mut a) => {
                        a.hash = hash.clone();
                        a.attempts = attempt + 1;
                        self.store(&a);
                        return Ok(a);
                    }
                    None => {
                        last = "malformed or truncated JSON body".into();
                        None
                    }
                },
                Ok((status, retry_after, _)) if status == 429 || status >= 500 => {
                    last = format!("HTTP {status}");
                    retry_after
                        .filter(|s| s.is_finite() && *s >= 0.0)
                        .map(|s| Duration::from_secs_f64(s).min(MAX_RETRY_AFTER))
                }
                Ok((status, _, _)) => {
                    return Err(LlmError::Refused {
                        status,
                        attempts: attempt + 1,
                    });
                }
                // without_url: keep messages short; the URL holds no secret but the key is
                // never in an error either way (it only travels in a header).
                Err(e) => {
                    last = if e.is_timeout() {
                        "timed out".into()
                    } else {
                        e.without_url().to_string()
                    };
                    None
                }
            };
            if attempt + 1 < attempts_max {
                let wait = wait.unwrap_or_else(|| self.backoff(&hash, attempt));
                tracing::debug!(attempt, ?wait, reason = %last, "retrying LLM request");
                std::thread::sleep(wait);
            }
        }
        Err(LlmError::Exhausted {
            attempts: attempts_max,
            last,
        })
    }

    /// Exponential backoff with jitter in [0.5, 1.5) of the step, drawn from the payload hash
    /// so concurrent requests spread out.
    fn backoff(&self, hash: &str, attempt: u32) -> Duration {
        let step = self.params.backoff_ms as f64 * 2f64.powi(attempt.min(16) as i32);
        let mut rng = langshape_geometry::rng::SeedKey {
            build_seed: u64::from(attempt),
            stage: "llm-backoff",
            object_id: hash,
            part: 0,
            index: 0,
        }
        .rng();
        Duration::from_secs_f64((step * (0.5 + rng.f64())) / 1000.0).min(MAX_RETRY_AFTER)
    }

    fn store(&self, a: &Answer) {
        let path = self.cache_path(&a.hash);
        let Some(dir) = path.parent() else { return };
        let tmp = dir.join(format!(".{}.tmp-{}", a.hash, std::process::id()));
        let written = std::fs::create_dir_all(dir)
            .and_then(|_| serde_json::to_vec(a).map_err(std::io::Error::other))
            .and_then(|bytes| std::fs::write(&tmp, bytes))
            .and_then(|_| std::fs::rename(&tmp, &path));
        if let Err(e) = written {
            // A cache that cannot be written costs requests on the next run, not correctness.
            tracing::warn!(path = %path.display(), error = %e, "cannot write the LLM cache");
            let _ = std::fs::remove_file(&tmp);
        }
    }
}

/// The chat-completions payload of a system + user prompt under `params` (what
/// [`LlmClient::payload`] sends; also used to plan requests without a client).
pub fn chat_payload(params: &LlmParams, system: &str, user: &str) -> serde_json::Value {
    serde_json::json!({
        "model": params.model,
        "messages": [
            {"role": "system", "content": system},
            {"role": "user", "content": user},
        ],
        "temperature": params.temperature,
        "max_tokens": 120,
    })
}

/// Where a payload's answer is cached.
pub fn cache_file(cache_dir: &Path, hash: &str) -> PathBuf {
    cache_dir
        .join(hash.get(..2).unwrap_or("xx"))
        .join(format!("{hash}.json"))
}

/// Reads a cached answer (a corrupt file counts as absent).
pub fn read_cache(cache_dir: &Path, hash: &str) -> Option<Answer> {
    let bytes = std::fs::read(cache_file(cache_dir, hash)).ok()?;
    let mut a: Answer = serde_json::from_slice(&bytes).ok()?;
    a.hash = hash.to_string();
    a.from_cache = true;
    a.attempts = 0;
    Some(a)
}

#[derive(Deserialize)]
struct Completion {
    choices: Vec<Choice>,
    #[serde(default)]
    usage: Option<Usage>,
}

#[derive(Deserialize)]
struct Choice {
    message: Message,
}

#[derive(Deserialize)]
struct Message {
    #[serde(default)]
    content: Option<String>,
}

#[derive(Deserialize)]
struct Usage {
    #[serde(default)]
    prompt_tokens: u64,
    #[serde(default)]
    completion_tokens: u64,
}

/// `body` with every occurrence of `key` replaced.
fn redact(body: String, key: &str) -> String {
    if key.is_empty() || !body.contains(key) {
        body
    } else {
        body.replace(key, "[redacted]")
    }
}

fn parse_completion(body: &str) -> Option<Answer> {
    let c: Completion = serde_json::from_str(body).ok()?;
    let content = c.choices.into_iter().next()?.message.content?;
    let usage = c.usage.unwrap_or(Usage {
        prompt_tokens: 0,
        completion_tokens: 0,
    });
    Some(Answer {
        content,
        prompt_tokens: usage.prompt_tokens,
        completion_tokens: usage.completion_tokens,
        hash: String::new(),
        from_cache: false,
        attempts: 0,
    })
}
