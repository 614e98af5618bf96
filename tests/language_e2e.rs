//! End-to-end tests of the `language` stage through the `langshape` binary: every mode's
//! sentences for every part, and an LLM build against a real flaky HTTP server that survives
//! failures, resends nothing and never leaks the key.

// Test helpers outside #[test] functions fail loudly by design.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use crate::support::*;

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

// ---- Structured answers (decision 0060): requests that expect JSON carry its schema. ----

/// An instance of a strict JSON Schema, as a server that enforces it answers: the first value
/// of every enum, words that pass the corpus rules for the drafted lists.
fn schema_instance(schema: &serde_json::Value, key: &str) -> serde_json::Value {
    use serde_json::json;
    match schema["type"].as_str().unwrap() {
        "object" => {
            assert_eq!(schema["additionalProperties"], json!(false), "{schema}");
            let props = schema["properties"].as_object().unwrap();
            assert_eq!(schema["required"].as_array().unwrap().len(), props.len());
            serde_json::Value::Object(
                props
                    .iter()
                    .map(|(k, s)| (k.clone(), schema_instance(s, k)))
                    .collect(),
            )
        }
        "string" => schema["enum"]
            .get(0)
            .cloned()
            .unwrap_or_else(|| json!("something")),
        "boolean" => json!(false),
        "array" => match key {
            "affordances" => json!(["scoop up some soup", "taste the sauce"]),
            "intentions" => json!(["I want to taste the sauce", "I need to stir my tea"]),
            "hyponyms" => json!(["soup spoon", "wooden spoon"]),
            _ => json!(["teaspoon"]),
        },
        other => panic!("unexpected schema type {other}"),
    }
}

/// How a loopback model answers.
#[derive(Clone, Copy)]
enum Model {
    /// Honours `response_format` json_schema; without it, prose like a 135M model.
    Enforcing,
    /// HTTP 400 to any `response_format`; otherwise a bare part name to the judge and JSON
    /// wrapped in prose to a draft.
    Refusing,
    /// HTTP 400 to any `response_format`, prose to everything else.
    Prose,
}

/// A loopback model server; returns the URL, all requests and those with a schema.
fn model_server(
    model: Model,
) -> (
    String,
    std::sync::Arc<std::sync::atomic::AtomicU64>,
    std::sync::Arc<std::sync::atomic::AtomicU64>,
) {
    use std::sync::atomic::Ordering;
    let with_schema = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let w = with_schema.clone();
    let (url, all) = fake_llm_server(move |req| {
        let p = &req.payload;
        let format = &p["response_format"];
        if !format.is_null() {
            w.fetch_add(1, Ordering::SeqCst);
            assert_eq!(format["type"], "json_schema");
            assert_eq!(format["json_schema"]["strict"], true);
        }
        let sys = p["messages"][0]["content"].as_str().unwrap();
        let user = p["messages"][1]["content"].as_str().unwrap();
        match (model, format.is_null()) {
            (Model::Enforcing, false) => {
                LlmReply::answer(&schema_instance(&format["json_schema"]["schema"], "").to_string())
            }
            (Model::Enforcing, true) => LlmReply::answer("Sure! The part is the handle."),
            (_, false) => LlmReply::raw(
                "400 Bad Request",
                r#"{"error":{"message":"response_format is not supported"}}"#.into(),
            ),
            (Model::Prose, true) => LlmReply::answer("Sure! The part is the handle."),
            (Model::Refusing, true) => match sys.split("has these parts: ").nth(1) {
                Some(list) => LlmReply::answer(list.split([',', '.']).next().unwrap().trim()),
                None => {
                    let v = if user.starts_with("Object category:") {
                        serde_json::json!({"synonyms": ["teaspoon"], "hyponyms": [], "one_best_part": "handle"})
                    } else {
                        serde_json::json!({"synonyms": [], "many": false,
                            "affordances": ["scoop up some soup", "taste the sauce"],
                            "intentions": ["I want to taste the sauce", "I need to stir my tea"]})
                    };
                    LlmReply::answer(&format!("Here is the JSON:\n```json\n{v}\n```"))
                }
            },
        }
    });
    (url, all, with_schema)
}

const STRUCT_KEY: &str = "sk-structured-27182818-do-not-leak";

fn run_keyed(args: &[&str]) -> (bool, String) {
    let o = Command::new(BIN)
        .args(args)
        .env("LANGSHAPE_STRUCT_KEY", STRUCT_KEY)
        .env("LANGSHAPE_LOG", "debug")
        .env_remove("RUST_LOG")
        .output()
        .unwrap();
    let log = stdout_and_stderr(&o);
    assert!(
        !log.contains(STRUCT_KEY),
        "the key is in the output of {args:?}"
    );
    (o.status.success(), log)
}

/// A mesh folder declaring a spoon (a category the built-in corpus has no words for) and a
/// manifest drafting its words through `url`.
fn spoon_manifest(dir: &Path, url: &str) -> PathBuf {
    let objs = dir.join("objs");
    std::fs::create_dir_all(&objs).unwrap();
    let spoon = format!(
        "g handle\n{}g bowl\n{}",
        obj_box([-0.008, -0.004, 0.0], [0.008, 0.004, 0.13], 1),
        obj_box([-0.022, -0.01, 0.13], [0.022, 0.01, 0.19], 9)
    );
    std::fs::write(objs.join("spoon_a.obj"), spoon).unwrap();
    std::fs::write(
        objs.join("parts.toml"),
        "[categories.spoon]\nparts = [\"bowl\", \"handle\"]\n[objects.spoon_a]\ncategory = \"spoon\"\n",
    )
    .unwrap();
    let m = dir.join("spoon.toml");
    std::fs::write(
        &m,
        format!(
            "[build]\nname = \"spoon\"\nseed = 5\nshards = 1\n[source]\nkind = \"mesh-folder\"\nroot = \"objs\"\n\
             [language.llm]\nbase_url = \"{url}\"\nmodel = \"tiny-model\"\napi_key_env = \"LANGSHAPE_STRUCT_KEY\"\n\
             max_concurrency = 1\ntimeout_s = 5\nmax_retries = 1\nbackoff_ms = 5\nrewrite = false\njudge = false\n"
        ),
    )
    .unwrap();
    m
}

#[test]
fn draft_corpus_sends_the_schema_and_falls_back_once_where_it_is_refused() {
    use std::sync::atomic::Ordering;
    // A server that enforces the schema: every entry drafted, the best part from the enum.
    let (url, all, with) = model_server(Model::Enforcing);
    let tmp = tempfile::tempdir().unwrap();
    let m = spoon_manifest(tmp.path(), &url);
    let (ok, said) = run_keyed(&["draft-corpus", m.to_str().unwrap()]);
    assert!(ok, "{said}");
    assert!(said.contains("3 entries were missing; 3 drafted"), "{said}");
    assert!(said.contains("review the drafts (3 entries)"), "{said}");
    assert_eq!(all.load(Ordering::SeqCst), 3);
    assert_eq!(
        with.load(Ordering::SeqCst),
        3,
        "every draft carries its schema"
    );
    let cats = std::fs::read_to_string(tmp.path().join("corpus/categories.toml")).unwrap();
    assert!(cats.contains("one_best_part = \"bowl\""), "{cats}");
    assert!(files_containing(tmp.path(), STRUCT_KEY).is_empty());

    // A server that refuses it: one 400, then every request without the schema.
    let (url, all, with) = model_server(Model::Refusing);
    let tmp = tempfile::tempdir().unwrap();
    let m = spoon_manifest(tmp.path(), &url);
    let (ok, said) = run_keyed(&["draft-corpus", m.to_str().unwrap()]);
    assert!(ok, "{said}");
    assert!(said.contains("3 entries were missing; 3 drafted"), "{said}");
    assert_eq!(with.load(Ordering::SeqCst), 1, "the schema is not retried");
    assert_eq!(all.load(Ordering::SeqCst), 4);
    assert!(said.contains("refuses response_format"), "{said}");

    // A server that answers only prose: nothing drafted, and the output says so and why.
    let (url, _, _) = model_server(Model::Prose);
    let tmp = tempfile::tempdir().unwrap();
    let m = spoon_manifest(tmp.path(), &url);
    let (ok, said) = run_keyed(&["draft-corpus", m.to_str().unwrap()]);
    assert!(!ok, "entries are still missing: {said}");
    assert!(said.contains("nothing was drafted"), "{said}");
    assert!(!said.contains("review the drafts"), "{said}");
    assert!(
        said.contains("not drafted: category `spoon`: the answer is not the JSON asked for"),
        "{said}"
    );
    assert!(said.contains("3 entries are still missing"), "{said}");
}

/// The language stats of a build, summed over its shards.
fn llm_stats(out: &Path) -> BTreeMap<String, u64> {
    let mut sum = BTreeMap::new();
    for e in std::fs::read_dir(out.join("_cache/llm/stats")).unwrap() {
        let s: serde_json::Value =
            serde_json::from_slice(&std::fs::read(e.unwrap().path()).unwrap()).unwrap();
        for (k, v) in s["llm"].as_object().unwrap() {
            if let Some(n) = v.as_u64() {
                *sum.entry(k.clone()).or_insert(0) += n;
            }
        }
    }
    sum
}

#[test]
fn the_judge_sends_the_schema_and_falls_back_once_where_it_is_refused() {
    use std::sync::atomic::Ordering;
    for model in [Model::Enforcing, Model::Refusing] {
        let (url, all, with) = model_server(model);
        let tmp = tempfile::tempdir().unwrap();
        let extra = format!(
            "[language]\nsentences_per_mode = 1\n[language.llm]\nbase_url = \"{url}\"\nmodel = \"tiny-model\"\napi_key_env = \"LANGSHAPE_STRUCT_KEY\"\nmax_concurrency = 1\ntimeout_s = 5\nmax_retries = 1\nbackoff_ms = 5\nrewrite = false\njudge = true\n"
        );
        let m = manifest(tmp.path(), "judge", &["mug"], 1, &extra);
        let out = tmp.path().join("out");
        let (ok, log) = run_keyed(&["build", m.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert!(ok, "{log}");
        let st = llm_stats(&out);
        let rows = language_rows(&out);
        assert!(!rows.is_empty());
        assert_eq!(st["judged"], rows.len() as u64, "{st:?}");
        assert_eq!((st["judge_invalid"], st["judge_failed"]), (0, 0), "{st:?}");
        assert_eq!(st["requests_sent"], all.load(Ordering::SeqCst), "{st:?}");
        match model {
            Model::Enforcing => {
                assert_eq!(with.load(Ordering::SeqCst), all.load(Ordering::SeqCst));
                // The first of the enum, as the server enforced it.
                assert!(rows.iter().all(|r| r.judge_part.as_deref() == Some("body")));
            }
            _ => {
                assert_eq!(with.load(Ordering::SeqCst), 1, "the schema is not retried");
                assert_eq!(all.load(Ordering::SeqCst), rows.len() as u64 + 1);
            }
        }
        assert!(files_containing(&out, STRUCT_KEY).is_empty());
    }
}
