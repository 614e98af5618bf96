//! Secrets: the LLM API key (from the environment only) never reaches the build folder or the
//! logs, even against a hostile OpenAI-compatible server that echoes the key back in error
//! bodies, garbage and answers, rate-limits with Retry-After, and answers validly in between.

// Test helpers outside #[test] functions fail loudly by design.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use crate::support::*;

use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

const KEY: &str = "sk-fake-langshape-7f3a9c-DO-NOT-LEAK";

/// A keep-alive HTTP/1.1 server: request n gets, by n % 5, a 429 with `Retry-After: 1` and the
/// Authorization header in the body, a 200 of non-JSON garbage holding the key, a valid answer
/// whose text embeds the key, a 500 echoing the key, or a valid answer.
fn hostile_server() -> (String, Arc<AtomicU64>) {
    let served = AtomicU64::new(0);
    fake_llm_server(move |req| {
        let n = served.fetch_add(1, Ordering::SeqCst);
        let auth = &req.auth;
        let user = req.payload["messages"][1]["content"]
            .as_str()
            .unwrap()
            .to_string();
        match n % 5 {
            0 => LlmReply {
                extra_headers: "Retry-After: 1\r\n".to_string(),
                ..LlmReply::raw(
                    "429 Too Many Requests",
                    format!("{{\"error\": \"slow down, {auth}\"}}"),
                )
            },
            1 => LlmReply::raw("200 OK", format!("<html>proxy error for {auth}</html>")),
            2 => LlmReply::answer(&format!("{user} {auth}")),
            3 => LlmReply::raw(
                "500 Internal Server Error",
                format!("upstream rejected key {auth}"),
            ),
            _ => LlmReply::answer(&user),
        }
    })
}

#[test]
fn llm_key_never_reaches_the_build_folder_or_logs_even_when_the_server_echoes_it() {
    let (url, count) = hostile_server();
    let tmp = tempfile::tempdir().unwrap();
    let m = tmp.path().join("llm.toml");
    std::fs::write(
        &m,
        format!(
            "[build]\nname = \"secret\"\nseed = 4\nshards = 1\n\n[source]\nkind = \"procedural\"\nper_category = 1\ncategories = [\"mug\"]\n\n[grasp_sample]\ngrasps_per_part = 6\n\n[language]\nsentences_per_mode = 1\n[language.llm]\nbase_url = \"{url}\"\nmodel = \"fake-hostile\"\napi_key_env = \"LANGSHAPE_SECRET_TEST_KEY\"\nmax_concurrency = 4\ntimeout_s = 5\nmax_retries = 4\nbackoff_ms = 5\nrewrite = true\njudge = true\n"
        ),
    )
    .unwrap();
    let out = tmp.path().join("out");
    let run = |extra: &[&str]| {
        let mut args = vec!["build", m.to_str().unwrap(), "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = Command::new(BIN)
            .args(&args)
            .env("LANGSHAPE_SECRET_TEST_KEY", KEY)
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
        assert!(!log.contains("panicked"), "{log}");
        log
    };
    let dry = run(&["--dry-run"]);
    let log = run(&[]);
    let sent = count.load(Ordering::SeqCst);
    assert!(sent >= 10, "only {sent} requests reached the server");
    for (what, text) in [("dry run", &dry), ("build", &log)] {
        assert!(!text.contains(KEY), "the key is in the {what} output");
    }
    let hits = files_containing(&out, KEY);
    assert!(hits.is_empty(), "the key is in {hits:?}");
    // The language table was built from the server's valid answers too, not only fallbacks.
    let lang = parquet_text(&out.join("language/shard-00000-of-00001.parquet"));
    assert!(lang.contains("fake-hostile"), "no LLM answer was used");
    // The environment variable's name may be recorded (it is configuration), its value not.
    let manifest_copy = std::fs::read_to_string(out.join("_state/manifest.json")).unwrap();
    assert!(manifest_copy.contains("LANGSHAPE_SECRET_TEST_KEY"));
}

/// A key pasted into the manifest is refused (the key comes only from the environment) and
/// the refusal does not print it back.
#[test]
fn api_key_in_the_manifest_is_rejected_without_echoing_it() {
    let tmp = tempfile::tempdir().unwrap();
    let m = tmp.path().join("k.toml");
    std::fs::write(
        &m,
        format!(
            "[build]\nname = \"k\"\nseed = 4\nshards = 1\n\n[source]\nkind = \"procedural\"\ncategories = [\"mug\"]\n\n[language.llm]\nbase_url = \"http://127.0.0.1:9/v1\"\nmodel = \"m\"\napi_key = \"{KEY}\"\n"
        ),
    )
    .unwrap();
    let out = tmp.path().join("out");
    let o = Command::new(BIN)
        .args(["build", m.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("api_key"), "{err}");
    assert!(!err.contains(KEY), "the refusal prints the key: {err}");
    assert!(!out.exists());
}
