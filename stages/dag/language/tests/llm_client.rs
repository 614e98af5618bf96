//! The LLM client against a loopback chat-completions server that injects 429 with
//! Retry-After, 500, timeouts, truncated JSON and mode-breaking answers: no sentence is lost,
//! retries are bounded, fallbacks are counted, a second run sends nothing, the key stays out
//! of every file.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod fake_llm;

use std::sync::Arc;
use std::time::{Duration, Instant};

use fake_llm::Act;
use langshape_language::{
    LanguageData, LlmClient, LlmParams, ObjectParts, Shared, apply_llm, check_row, offline_rows,
};

const KEY: &str = "sk-test-7f3a9c1e-never-write-me";

fn params(url: &str) -> LlmParams {
    LlmParams {
        base_url: url.to_string(),
        model: "fake-model-1".into(),
        api_key_env: "UNUSED".into(),
        max_concurrency: 4,
        max_requests: 10_000,
        timeout_s: 0.4,
        max_retries: 3,
        backoff_ms: 5,
        rewrite: true,
        judge: true,
        ..LlmParams::default()
    }
}

fn objects() -> Vec<ObjectParts> {
    vec![
        ObjectParts {
            object_id: "03797390/m1".into(),
            category: "mug".into(),
            parts: vec![(36, "handle".into()), (37, "body".into())],
        },
        ObjectParts {
            object_id: "03001627/c1".into(),
            category: "chair".into(),
            parts: vec![(12, "back".into()), (13, "seat".into()), (14, "leg".into())],
        },
    ]
}

/// The first attempt of each payload fails in a way picked by the payload's bytes.
fn flaky(p: &serde_json::Value, attempt: u32) -> Act {
    let h = p
        .to_string()
        .bytes()
        .fold(0u32, |a, b| a.wrapping_mul(31).wrapping_add(u32::from(b)));
    match (h % 6, attempt) {
        (_, a) if a > 0 => Act::Ok,
        (0, _) => Act::TooMany(0),
        (1, _) => Act::ServerError,
        (2, _) => Act::Hang(Duration::from_millis(900)),
        (3, _) => Act::Truncated,
        (4, _) => Act::BreakMode,
        _ => Act::Ok,
    }
}

fn all_files(dir: &std::path::Path) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(all_files(&p));
        } else {
            out.push(std::fs::read(&p).unwrap());
        }
    }
    out
}

#[test]
fn injected_failures_lose_nothing_and_a_second_run_sends_nothing() {
    let data = LanguageData::embedded().unwrap();
    let server = fake_llm::start(Arc::new(flaky));
    let cache = tempfile::tempdir().unwrap();
    let p = params(&server.url);
    let objs = objects();
    let (offline, _) = offline_rows(&data, 5, 1, &objs);
    let run = || {
        let shared = Arc::new(Shared::new(p.max_concurrency, p.max_requests));
        let client = LlmClient::new(&p, KEY.to_string(), cache.path(), shared).unwrap();
        let mut rows = offline.clone();
        let st = apply_llm(&data, &client, &objs, &mut rows);
        (rows, st)
    };
    let (rows, st) = run();
    let sent_first = server.log.lock().unwrap().requests;
    assert_eq!(rows.len(), offline.len(), "no sentence is lost");
    for r in &rows {
        check_row(&data, r).unwrap_or_else(|v| panic!("{v}"));
        assert!(r.request_hash.is_some() && r.judge_request_hash.is_some());
    }
    assert_eq!(st.requests_sent, sent_first, "{st:?}");
    assert!(st.fallbacks > 0, "mode-breaking answers fall back: {st:?}");
    assert_eq!(st.rewrites_accepted + st.fallbacks, rows.len() as u64);
    assert!(rows.iter().any(|r| r.generator == "fake-model-1"));
    assert!(
        rows.iter()
            .any(|r| r.generator == "offline" && r.fallback.is_some())
    );
    assert!(st.judged > 0 && st.agreement_rate.is_some());
    assert!(st.prompt_tokens > 0 && st.completion_tokens > 0);
    {
        let log = server.log.lock().unwrap();
        let max = log.per_payload.values().copied().max().unwrap();
        assert!(max <= p.max_retries + 1, "retries bounded: {max}");
        assert!(log.auth.iter().all(|a| a == &format!("Bearer {KEY}")));
    }
    // A second run over the same cache sends zero requests and gives the same rows.
    let (rows2, st2) = run();
    assert_eq!(
        server.log.lock().unwrap().requests,
        sent_first,
        "second run sent requests"
    );
    assert_eq!(st2.requests_sent, 0);
    assert_eq!(rows2, rows);
    for f in all_files(cache.path()) {
        assert!(
            !String::from_utf8_lossy(&f).contains(KEY),
            "key in the cache"
        );
    }
}

#[test]
fn a_dead_server_falls_back_after_bounded_retries_and_the_budget_holds() {
    let data = LanguageData::embedded().unwrap();
    let server = fake_llm::start(Arc::new(|_: &serde_json::Value, _| Act::ServerError));
    let cache = tempfile::tempdir().unwrap();
    let mut p = params(&server.url);
    p.judge = false;
    p.max_requests = 10;
    p.max_concurrency = 1;
    let objs = objects();
    let (offline, _) = offline_rows(&data, 5, 1, &objs);
    let client = LlmClient::new(
        &p,
        KEY.to_string(),
        cache.path(),
        Arc::new(Shared::new(p.max_concurrency, p.max_requests)),
    )
    .unwrap();
    let mut rows = offline.clone();
    let st = apply_llm(&data, &client, &objs, &mut rows);
    assert_eq!(rows, {
        // Every row kept its offline text; only the bookkeeping columns changed.
        let mut want = offline.clone();
        for (w, r) in want.iter_mut().zip(&rows) {
            w.request_hash = r.request_hash.clone();
            w.fallback = r.fallback.clone();
        }
        want
    });
    assert_eq!(st.fallbacks, rows.len() as u64);
    assert_eq!(
        server.log.lock().unwrap().requests,
        10,
        "the budget caps requests"
    );
    assert_eq!(st.requests_sent, 10);
    assert!(st.fallback_reasons.contains_key("budget spent"), "{st:?}");
    assert!(
        st.fallback_reasons.contains_key("retries exhausted"),
        "{st:?}"
    );
}

#[test]
fn retry_after_is_honoured() {
    let server = fake_llm::start(Arc::new(
        |_: &serde_json::Value, a| {
            if a == 0 { Act::TooMany(1) } else { Act::Ok }
        },
    ));
    let cache = tempfile::tempdir().unwrap();
    let p = params(&server.url);
    let client =
        LlmClient::new(&p, KEY.into(), cache.path(), Arc::new(Shared::new(1, 100))).unwrap();
    let t = Instant::now();
    let a = client.chat(&client.payload("sys", "Hello there.")).unwrap();
    assert!(
        t.elapsed() >= Duration::from_millis(950),
        "{:?}",
        t.elapsed()
    );
    assert_eq!(a.attempts, 2);
    assert_eq!(a.content, "Hello there.");
}
