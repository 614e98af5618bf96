//! Structured answers against loopback servers: one that enforces the JSON Schema a request
//! carries (and answers prose, as a small model does, to a request without one), and one that
//! refuses any `response_format` with HTTP 400.

// Test helpers fail loudly by design.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{BufRead, BufReader, Read, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use serde_json::{Value, json};

use crate::draft::draft;
use crate::{
    LanguageData, LlmClient, LlmParams, MissingWords, ObjectParts, Shared, apply_llm, offline_rows,
    validate_judge,
};

/// Requests a server received: all of them, and those carrying `response_format`.
#[derive(Default)]
struct Seen {
    all: AtomicU64,
    with_schema: AtomicU64,
}

/// A keep-alive HTTP/1.1 server on 127.0.0.1 answering `(status line, content)` per payload.
fn server(respond: fn(&Value) -> (&'static str, String)) -> (String, Arc<Seen>) {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://{}/v1", l.local_addr().unwrap());
    let seen = Arc::new(Seen::default());
    let s2 = seen.clone();
    std::thread::spawn(move || {
        for s in l.incoming().flatten() {
            let seen = s2.clone();
            std::thread::spawn(move || {
                let mut r = BufReader::new(s.try_clone().unwrap());
                let mut w = s;
                loop {
                    let mut line = String::new();
                    if r.read_line(&mut line).unwrap_or(0) == 0 {
                        return;
                    }
                    let mut len = 0usize;
                    loop {
                        let mut h = String::new();
                        r.read_line(&mut h).unwrap();
                        let h = h.trim_end().to_ascii_lowercase();
                        if h.is_empty() {
                            break;
                        }
                        if let Some(v) = h.strip_prefix("content-length:") {
                            len = v.trim().parse().unwrap();
                        }
                    }
                    let mut body = vec![0u8; len];
                    r.read_exact(&mut body).unwrap();
                    let payload: Value = serde_json::from_slice(&body).unwrap();
                    seen.all.fetch_add(1, Ordering::SeqCst);
                    if payload.get("response_format").is_some() {
                        seen.with_schema.fetch_add(1, Ordering::SeqCst);
                    }
                    let (status, content) = respond(&payload);
                    let body = if status.starts_with("200") {
                        json!({"choices": [{"message": {"role": "assistant", "content": content}}],
                            "usage": {"prompt_tokens": 20, "completion_tokens": 5}})
                        .to_string()
                    } else {
                        json!({"error": {"message": content}}).to_string()
                    };
                    let resp = format!(
                        "HTTP/1.1 {status}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
                        body.len()
                    );
                    if w.write_all(resp.as_bytes()).is_err() {
                        return;
                    }
                }
            });
        }
    });
    (url, seen)
}

/// What a model would put in a field of that name (words that pass the corpus rules).
fn canned(key: &str) -> Value {
    match key {
        "synonyms" => json!(["teaspoon"]),
        "hyponyms" => json!(["soup spoon", "wooden spoon"]),
        "affordances" => json!(["scoop up some soup", "taste the sauce"]),
        "intentions" => json!(["I want to taste the sauce", "I need to stir my tea"]),
        _ => json!("something"),
    }
}

/// An instance of `schema` (strict: every property required, no others), as a server that
/// enforces it must answer: the first value of an enum, canned words elsewhere.
fn instance(schema: &Value, key: &str) -> Value {
    match schema["type"].as_str() {
        Some("object") => {
            let props = schema["properties"].as_object().unwrap();
            assert_eq!(schema["additionalProperties"], json!(false), "{schema}");
            let required: Vec<&str> = schema["required"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap())
                .collect();
            assert_eq!(required.len(), props.len(), "strict: all required");
            let map = props
                .iter()
                .map(|(k, s)| {
                    assert!(required.contains(&k.as_str()));
                    (k.clone(), instance(s, k))
                })
                .collect();
            Value::Object(map)
        }
        Some("string") => match schema["enum"].as_array() {
            Some(values) => values[0].clone(),
            None => canned(key),
        },
        Some("array") => {
            assert_eq!(schema["items"]["type"], "string");
            canned(key)
        }
        Some("boolean") => json!(false),
        other => panic!("unexpected schema type {other:?}"),
    }
}

/// Enforces the schema a request carries; without one, prose as a small model answers.
fn enforcing(p: &Value) -> (&'static str, String) {
    let f = &p["response_format"];
    if f.is_null() {
        return ("200 OK", "Sure! The part is the handle.".into());
    }
    assert_eq!(f["type"], "json_schema");
    assert_eq!(f["json_schema"]["strict"], json!(true));
    let name = f["json_schema"]["name"].as_str().unwrap();
    assert!(
        name.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    );
    let v = instance(&f["json_schema"]["schema"], "");
    ("200 OK", v.to_string())
}

/// Refuses `response_format` with HTTP 400; otherwise answers as an older model would: a
/// bare part name to the judge, JSON wrapped in prose to a draft.
fn refusing(p: &Value) -> (&'static str, String) {
    if p.get("response_format").is_some() {
        return ("400 Bad Request", "response_format is not supported".into());
    }
    let sys = p["messages"][0]["content"].as_str().unwrap();
    let user = p["messages"][1]["content"].as_str().unwrap();
    if let Some(list) = sys.split("has these parts: ").nth(1) {
        let first = list.split([',', '.']).next().unwrap().trim();
        return ("200 OK", first.to_string());
    }
    let v = if user.starts_with("Object category:") {
        json!({"synonyms": ["teaspoon"], "hyponyms": ["soup spoon"], "one_best_part": "handle"})
    } else {
        json!({"synonyms": [], "many": false, "affordances": canned("affordances"),
            "intentions": canned("intentions")})
    };
    (
        "200 OK",
        format!("Here is the JSON you asked for:\n```json\n{v}\n```"),
    )
}

fn client(url: &str, cache: &std::path::Path, judge: bool) -> (LlmClient, Arc<Shared>) {
    let params = LlmParams {
        base_url: url.to_string(),
        model: "tiny".into(),
        max_concurrency: 1,
        timeout_s: 5.0,
        max_retries: 1,
        backoff_ms: 1,
        rewrite: false,
        judge,
        ..LlmParams::default()
    };
    let shared = Arc::new(Shared::new(1, 1000));
    let c = LlmClient::new(&params, "sk-unit-test".into(), cache, shared.clone()).unwrap();
    (c, shared)
}

fn spoon_drafts(client: &LlmClient) -> crate::draft::Drafts {
    let missing = MissingWords {
        categories: vec!["spoon".into()],
        parts: vec![
            ("spoon".into(), "bowl".into()),
            ("spoon".into(), "handle".into()),
        ],
    };
    let (objects, parts) =
        LanguageData::vocabularies(&LanguageData::embedded_files(), &[]).unwrap();
    draft(
        client,
        &missing,
        &|_| vec!["bowl", "handle"],
        &objects,
        &parts,
    )
}

fn mug() -> Vec<ObjectParts> {
    vec![ObjectParts {
        object_id: "03797390/m1".into(),
        category: "mug".into(),
        parts: vec![(36, "handle".into()), (37, "body".into())],
    }]
}

#[test]
fn drafts_and_judge_answer_the_schema_they_send() {
    let (url, seen) = server(enforcing);
    let tmp = tempfile::tempdir().unwrap();
    let (c, shared) = client(&url, tmp.path(), true);
    let d = spoon_drafts(&c);
    assert!(d.rejected.is_empty(), "{:?}", d.rejected);
    assert_eq!((d.categories.len(), d.parts.len()), (1, 2));
    // The enum's first value: the part names come from the schema, not from prose.
    assert_eq!(d.categories[0].one_best_part, "bowl");

    let data = LanguageData::embedded().unwrap();
    let (mut rows, _) = offline_rows(&data, 7, 1, &mug());
    let st = apply_llm(&data, &c, &mug(), &mut rows);
    assert!(st.judged > 0, "{st:?}");
    assert_eq!((st.judge_invalid, st.judge_failed), (0, 0), "{st:?}");
    assert!(rows.iter().all(|r| r.judge_part.as_deref() == Some("body")));
    let sent = seen.all.load(Ordering::SeqCst);
    assert_eq!(seen.with_schema.load(Ordering::SeqCst), sent);
    assert_eq!(st.requests_sent + 3, sent, "three drafts, the rest judged");
    assert_eq!(shared.sent(), sent);
    assert!(!shared.refuses_schemas());
}

#[test]
fn a_server_refusing_the_schema_is_asked_without_it_once_per_build() {
    let (url, seen) = server(refusing);
    let tmp = tempfile::tempdir().unwrap();
    let (c, shared) = client(&url, tmp.path(), true);
    let d = spoon_drafts(&c);
    assert!(d.rejected.is_empty(), "{:?}", d.rejected);
    assert_eq!((d.categories.len(), d.parts.len()), (1, 2));
    assert!(shared.refuses_schemas());
    // One refused request, then every request goes without the schema.
    assert_eq!(seen.with_schema.load(Ordering::SeqCst), 1);
    assert_eq!(seen.all.load(Ordering::SeqCst), 4);

    let data = LanguageData::embedded().unwrap();
    let (mut rows, _) = offline_rows(&data, 7, 1, &mug());
    let st = apply_llm(&data, &c, &mug(), &mut rows);
    assert_eq!((st.judge_invalid, st.judge_failed), (0, 0), "{st:?}");
    assert_eq!(st.judged, rows.len() as u64);
    assert_eq!(seen.with_schema.load(Ordering::SeqCst), 1);
    assert_eq!(
        shared.sent(),
        seen.all.load(Ordering::SeqCst),
        "the budget counts all"
    );
    // The judge's hash is the payload answered, which is where its answer is cached.
    for r in &rows {
        let h = r.judge_request_hash.as_deref().unwrap();
        assert!(crate::llm::read_cache(tmp.path(), h).is_some());
    }

    // A new build over the same cache: one refused request, then the cached answers.
    let before = seen.all.load(Ordering::SeqCst);
    let (c2, shared2) = client(&url, tmp.path(), true);
    let again = spoon_drafts(&c2);
    assert_eq!(again.parts, d.parts);
    assert_eq!(again.cache_hits, 3);
    assert_eq!(seen.all.load(Ordering::SeqCst), before + 1);
    assert_eq!(shared2.sent(), 1);
}

#[test]
fn a_refused_schema_counts_in_the_attempts() {
    let (url, _) = server(refusing);
    let tmp = tempfile::tempdir().unwrap();
    let (c, _) = client(&url, tmp.path(), true);
    let plain = c.payload("The object has these parts: lid, body. Which?", "open it");
    let a = c
        .chat_structured(&plain, "judge_part", &crate::judge_schema(&["body".into()]))
        .unwrap();
    assert_eq!(a.attempts, 2);
    assert_eq!(a.hash, crate::payload_hash(&plain));
    let b = c
        .chat_structured(&plain, "judge_part", &crate::judge_schema(&["body".into()]))
        .unwrap();
    assert!(b.from_cache);
}

#[test]
fn the_judge_takes_the_schema_object_or_a_bare_name() {
    let parts = vec!["body".to_string(), "handle".to_string()];
    assert_eq!(
        validate_judge(&parts, "{\"part\": \"handle\"}").as_deref(),
        Some("handle")
    );
    assert_eq!(
        validate_judge(&parts, " {\"part\":\"Body\"} ").as_deref(),
        Some("body")
    );
    assert_eq!(validate_judge(&parts, "handle.").as_deref(), Some("handle"));
    assert_eq!(validate_judge(&parts, "{\"part\": \"lid\"}"), None);
    assert_eq!(
        validate_judge(&parts, "Sure! The part is the handle."),
        None
    );
}
