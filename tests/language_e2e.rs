//! End-to-end tests of the `language` stage through the `langshape` binary: every mode's
//! sentences for every part, and an LLM build against a real flaky HTTP server that survives
//! failures, resends nothing and never leaks the key.

// Test helpers outside #[test] functions fail loudly by design.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod support;
use support::*;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Every sentence of the `language` shards of a build, with the mode checker's verdict.
fn language_rows(root: &Path) -> Vec<langshape_schema::language::LanguageRecord> {
    let mut rows = Vec::new();
    for p in table_files(root, "language") {
        rows.extend(langshape_dataset::steps::language::read_language(&p).unwrap());
    }
    rows
}

#[test]
fn language_table_obeys_every_mode_for_every_part() {
    let tmp = tempfile::tempdir().unwrap();
    let m = manifest(tmp.path(), "lang", SMALL, 2, "");
    let out = tmp.path().join("out");
    build_ok(&m, &out);
    let data = langshape_language::LanguageData::embedded().unwrap();
    let rows = language_rows(&out);
    let mut per_mode: BTreeMap<String, usize> = BTreeMap::new();
    for r in &rows {
        langshape_language::check_row(&data, r).unwrap_or_else(|v| panic!("{v}"));
        assert_eq!(r.generator, "offline");
        *per_mode.entry(r.mode.clone()).or_default() += 1;
    }
    eprintln!("sentences per mode: {per_mode:?}");
    // Every part of every object has 2 sentences per mode (one_best_part: its best part).
    let mut objects = Vec::new();
    for p in table_files(&out, "objects") {
        for b in read_batches(&p) {
            objects.extend(langshape_schema::tables::objects_from_batch(&b).unwrap());
        }
    }
    for o in &objects {
        for part in &o.parts {
            for mode in langshape_language::Mode::ALL {
                let n = rows
                    .iter()
                    .filter(|r| {
                        r.object_id == o.object_id
                            && r.part_label == part.part_label
                            && r.mode == mode.as_str()
                    })
                    .count();
                let want = if data.modes_for(&o.category, &part.part_name).contains(&mode) {
                    2
                } else {
                    0
                };
                assert_eq!(
                    n,
                    want,
                    "{} {} {}",
                    o.object_id,
                    part.part_name,
                    mode.as_str()
                );
            }
        }
    }
    let ids: std::collections::BTreeSet<&str> =
        rows.iter().map(|r| r.sentence_id.as_str()).collect();
    assert_eq!(ids.len(), rows.len(), "sentence ids are unique");
}

/// A loopback chat-completions server: echoes rewrites, judges with the first listed part;
/// the first attempt of every third payload gets a 429, 500, truncated body or mode-breaking
/// answer. Returns the base URL and the request counter.
fn flaky_llm_server() -> (String, std::sync::Arc<std::sync::atomic::AtomicU64>) {
    let seen = std::sync::Mutex::new(BTreeMap::<String, u32>::new());
    fake_llm_server(move |req| {
        let p = &req.payload;
        let attempt = {
            let mut g = seen.lock().unwrap();
            let n = g.entry(p.to_string()).or_insert(0);
            *n += 1;
            *n - 1
        };
        let sys = p["messages"][0]["content"].as_str().unwrap().to_string();
        let user = p["messages"][1]["content"].as_str().unwrap().to_string();
        let answer = match sys.split("has these parts: ").nth(1) {
            Some(list) => list.split([',', '.']).next().unwrap().trim().to_string(),
            None => user,
        };
        let h = req
            .body
            .iter()
            .fold(0u32, |a, b| a.wrapping_mul(31).wrapping_add(u32::from(*b)));
        match (attempt, h % 12) {
            (0, 0) => LlmReply {
                extra_headers: "Retry-After: 0\r\n".to_string(),
                ..LlmReply::raw("429 Too Many Requests", "{}".to_string())
            },
            (0, 3) => LlmReply::raw("500 Internal Server Error", "no".to_string()),
            (0, 6) => {
                let b = LlmReply::answer(&answer).body;
                LlmReply::raw("200 OK", b[..b.len() / 2].to_string())
            }
            (_, 9) => LlmReply::answer(&format!("{answer} Use the mug by its handle")),
            _ => LlmReply::answer(&answer),
        }
    })
}

#[test]
fn llm_language_build_survives_failures_resends_nothing_and_never_leaks_the_key() {
    const KEY: &str = "sk-e2e-31415926-secret-do-not-leak";
    let (url, count) = flaky_llm_server();
    let tmp = tempfile::tempdir().unwrap();
    let extra = format!(
        "[language]\nsentences_per_mode = 1\n[language.llm]\nbase_url = \"{url}\"\nmodel = \"fake-e2e\"\napi_key_env = \"LANGSHAPE_E2E_KEY\"\nmax_concurrency = 3\ntimeout_s = 5\nmax_retries = 3\nbackoff_ms = 5\nrewrite = true\njudge = true\n"
    );
    let m = manifest(tmp.path(), "llm", &["mug", "knife"], 2, &extra);
    let out = tmp.path().join("out");
    let run = |args: &[&str]| {
        let o = Command::new(BIN)
            .args(args)
            .env("LANGSHAPE_E2E_KEY", KEY)
            .env("LANGSHAPE_LOG", "debug")
            .env_remove("RUST_LOG")
            .output()
            .unwrap();
        let log = format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(o.status.success(), "{args:?}: {log}");
        assert!(!log.contains(KEY), "the key is in the output of {args:?}");
        log
    };
    let (ms, os) = (m.to_str().unwrap(), out.to_str().unwrap());
    let dry = run(&["build", ms, "--out", os, "--dry-run"]);
    assert!(
        dry.contains("would be sent") && dry.contains("\"purpose\":\"rewrite\""),
        "{dry}"
    );
    assert_eq!(
        count.load(std::sync::atomic::Ordering::SeqCst),
        0,
        "a dry run sends nothing"
    );
    run(&["build", ms, "--out", os]);
    let first = count.load(std::sync::atomic::Ordering::SeqCst);
    assert!(first > 0);
    let data = langshape_language::LanguageData::embedded().unwrap();
    let rows = language_rows(&out);
    assert!(!rows.is_empty());
    for r in &rows {
        langshape_language::check_row(&data, r).unwrap_or_else(|v| panic!("{v}"));
        assert!(r.request_hash.is_some() && r.judge_request_hash.is_some());
    }
    assert!(rows.iter().any(|r| r.generator == "fake-e2e"));
    assert!(
        rows.iter().any(|r| r.fallback.is_some()),
        "mode-breaking answers fall back"
    );
    let stats: Vec<serde_json::Value> = std::fs::read_dir(out.join("_cache/llm/stats"))
        .unwrap()
        .map(|e| serde_json::from_slice(&std::fs::read(e.unwrap().path()).unwrap()).unwrap())
        .collect();
    let sent: u64 = stats
        .iter()
        .map(|s| s["llm"]["requests_sent"].as_u64().unwrap())
        .sum();
    assert_eq!(sent, first, "stats count every request");
    // Re-run the language stage from scratch over the same cache: zero requests.
    std::fs::remove_dir_all(out.join("_state/language")).unwrap();
    std::fs::remove_dir_all(out.join("language")).unwrap();
    let again = run(&["build", ms, "--out", os]);
    assert!(again.contains("language"), "{again}");
    assert_eq!(
        count.load(std::sync::atomic::Ordering::SeqCst),
        first,
        "the second run sent requests"
    );
    assert_eq!(language_rows(&out), rows);
    let dry = run(&["build", ms, "--out", os, "--dry-run"]);
    assert!(dry.contains(", 0 would be sent"), "{dry}");
    assert_eq!(
        files_containing(&out, KEY),
        Vec::<PathBuf>::new(),
        "the key is in the build folder"
    );
}
