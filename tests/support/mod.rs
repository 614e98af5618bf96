//! Helpers shared by the end-to-end tests: running the real `langshape` binary, writing small
//! procedural manifests, and reading a build's files and tables back.

// Each test binary uses its own subset of these helpers.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};

use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

pub const BIN: &str = env!("CARGO_BIN_EXE_langshape");

/// Runs the binary with the given arguments (no RUST_LOG from the caller's environment).
pub fn langshape(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .env_remove("RUST_LOG")
        .output()
        .expect("run langshape")
}

/// Starts the binary with the given arguments and both output streams piped, for tests that
/// act on a run in progress (kill it, watch its folder); `wait_with_output` collects them.
pub fn spawn(args: &[&str]) -> Child {
    Command::new(BIN)
        .args(args)
        .env_remove("RUST_LOG")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn langshape")
}

/// Both output streams, for messages and for greps over what the user sees.
pub fn stdout_and_stderr(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Runs the binary, asserts success and returns stdout.
pub fn ok(args: &[&str]) -> String {
    let out = langshape(args);
    assert!(
        out.status.success(),
        "langshape {args:?} failed:\nstdout:\n{}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Runs the binary, asserts failure and returns stderr.
pub fn err(args: &[&str]) -> String {
    let out = langshape(args);
    assert!(!out.status.success(), "langshape {args:?} should fail");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A small procedural manifest: `cats` categories, one object each, seed 11. Robust trials
/// are off and parts get 12 grasps unless `extra` sets `[grasp_label.robust]` or
/// `[grasp_sample]` (robust trials multiply the label stage's cost by K + 1; the tests of
/// robust labels and of the sampler's counts set their own).
pub fn manifest(dir: &Path, name: &str, cats: &[&str], shards: u32, extra: &str) -> PathBuf {
    manifest_seeded(dir, name, cats, shards, 11, extra)
}

/// [`manifest`] with another build seed, for tests whose regression was found at that seed.
pub fn manifest_seeded(
    dir: &Path,
    name: &str,
    cats: &[&str],
    shards: u32,
    seed: u64,
    extra: &str,
) -> PathBuf {
    let list: Vec<String> = cats.iter().map(|c| format!("\"{c}\"")).collect();
    let robust = if extra.contains("[grasp_label.robust]") {
        ""
    } else {
        "\n[grasp_label.robust]\ntrials = 0\n"
    };
    // 12 grasps per part unless the test sets its own: the MuJoCo trials are most of a
    // small build's time, and what these tests check (bytes, resumes, files, messages) does
    // not depend on how many grasps a part has.
    let sample = if extra.contains("[grasp_sample]") {
        ""
    } else {
        "\n[grasp_sample]\ngrasps_per_part = 12\n"
    };
    let text = format!(
        "[build]\nname = \"{name}\"\nseed = {seed}\nshards = {shards}\n\n[source]\nkind = \"procedural\"\nper_category = 1\ncategories = [{}]\n{extra}\n{robust}{sample}",
        list.join(", ")
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

/// Every file under `root` (anything that is not a folder), by path relative to `root`
/// (`/`-separated). A folder that cannot be read adds nothing and a file that vanishes is
/// simply absent, because a build running beside the caller deletes and renames files at any
/// moment (the crash-resume test walks builds in progress); callers that need `root` to exist
/// assert it.
pub fn files_under(root: &Path) -> BTreeMap<String, PathBuf> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<String, PathBuf>) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            return;
        };
        for e in rd.flatten() {
            let p = e.path();
            match e.file_type() {
                Ok(t) if t.is_dir() => walk(root, &p, out),
                Ok(_) => {
                    let rel = p.strip_prefix(root).unwrap().to_string_lossy().into_owned();
                    out.insert(rel, p);
                }
                Err(_) => {}
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(root, root, &mut out);
    out
}

/// Every file of a build outside `_state/`, by relative path, with its bytes.
pub fn output_files(root: &Path) -> BTreeMap<String, Vec<u8>> {
    assert!(root.is_dir(), "{} is not a folder", root.display());
    files_under(root)
        .into_iter()
        .filter(|(rel, _)| rel != "_state" && !rel.starts_with("_state/"))
        .map(|(rel, p)| {
            let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("read {rel}: {e}"));
            (rel, bytes)
        })
        .collect()
}

/// The two builds hold the same files with the same bytes (outside `_state/`); a difference
/// is reported at its first byte, with the text around it.
pub fn assert_same_outputs(a: &Path, b: &Path) {
    let fa = output_files(a);
    let fb = output_files(b);
    let ka: Vec<&String> = fa.keys().collect();
    let kb: Vec<&String> = fb.keys().collect();
    assert_eq!(ka, kb, "different file sets");
    for (k, x) in &fa {
        let y = &fb[k];
        if x != y {
            let at = x.iter().zip(y).take_while(|(p, q)| p == q).count();
            let around = |v: &[u8]| {
                String::from_utf8_lossy(&v[at.saturating_sub(300)..(at + 300).min(v.len())])
                    .into_owned()
            };
            panic!(
                "{k} differs between {} and {} at byte {at}:\n{}\n---\n{}",
                a.display(),
                b.display(),
                around(x),
                around(y)
            );
        }
    }
    assert!(fa.keys().any(|k| k.starts_with("clouds/")));
    assert!(fa.contains_key("dataset.json"));
}

pub fn read_batches(path: &Path) -> Vec<arrow::array::RecordBatch> {
    let f = std::fs::File::open(path).unwrap();
    ParquetRecordBatchReaderBuilder::try_new(f)
        .unwrap()
        .build()
        .unwrap()
        .map(|b| b.unwrap())
        .collect()
}

/// The Parquet shards of one table, sorted.
pub fn table_files(root: &Path, table: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root.join(table))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "parquet"))
        .collect();
    v.sort();
    v
}

/// Every row of one table of a build, decoded by a schema reader, in shard order.
pub fn read_rows<T, E: std::fmt::Debug>(
    root: &Path,
    table: &str,
    decode: fn(&arrow::array::RecordBatch) -> Result<Vec<T>, E>,
) -> Vec<T> {
    table_files(root, table)
        .iter()
        .flat_map(|f| read_batches(f))
        .flat_map(|b| decode(&b).unwrap())
        .collect()
}

/// The entries of `_state/quarantine.jsonl` (none when the file is absent).
pub fn quarantine_lines(root: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(root.join("_state/quarantine.jsonl"))
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// One request to the fake chat-completions server.
pub struct LlmRequest {
    /// The raw JSON body.
    pub body: Vec<u8>,
    /// The body parsed.
    pub payload: serde_json::Value,
    /// The Authorization header's value (what a leaking server would echo).
    pub auth: String,
}

/// The fake server's answer: status line, extra header lines (each ending in `\r\n`), body.
pub struct LlmReply {
    pub status: &'static str,
    pub extra_headers: String,
    pub body: String,
}

impl LlmReply {
    /// A 200 with a well-formed chat-completions answer of `text`.
    pub fn answer(text: &str) -> Self {
        Self::raw(
            "200 OK",
            serde_json::json!({"choices": [{"message": {"role": "assistant", "content": text}}],
                "usage": {"prompt_tokens": 30, "completion_tokens": 9}})
            .to_string(),
        )
    }

    pub fn raw(status: &'static str, body: String) -> Self {
        Self {
            status,
            extra_headers: String::new(),
            body,
        }
    }
}

/// A keep-alive HTTP/1.1 server on loopback that answers every request with `respond`.
/// Returns the OpenAI-style base URL and the counter of requests received.
pub fn fake_llm_server(
    respond: impl Fn(&LlmRequest) -> LlmReply + Send + Sync + 'static,
) -> (String, std::sync::Arc<std::sync::atomic::AtomicU64>) {
    use std::io::{BufRead, BufReader, Read, Write};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicU64, Ordering};
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://{}/v1", l.local_addr().unwrap());
    let count = Arc::new(AtomicU64::new(0));
    let respond = Arc::new(respond);
    let c = count.clone();
    std::thread::spawn(move || {
        for s in l.incoming().flatten() {
            let (c, respond) = (c.clone(), respond.clone());
            std::thread::spawn(move || {
                let mut r = BufReader::new(s.try_clone().unwrap());
                let mut w = s;
                loop {
                    let mut line = String::new();
                    if r.read_line(&mut line).unwrap_or(0) == 0 {
                        return;
                    }
                    let (mut len, mut auth) = (0usize, String::new());
                    loop {
                        let mut h = String::new();
                        r.read_line(&mut h).unwrap();
                        let h = h.trim_end();
                        if h.is_empty() {
                            break;
                        }
                        let low = h.to_ascii_lowercase();
                        if let Some(v) = low.strip_prefix("content-length:") {
                            len = v.trim().parse().unwrap();
                        }
                        if low.starts_with("authorization:") {
                            auth = h["authorization:".len()..].trim().to_string();
                        }
                    }
                    let mut body = vec![0u8; len];
                    r.read_exact(&mut body).unwrap();
                    let payload: serde_json::Value = serde_json::from_slice(&body).unwrap();
                    c.fetch_add(1, Ordering::SeqCst);
                    let reply = respond(&LlmRequest {
                        body,
                        payload,
                        auth,
                    });
                    let resp = format!(
                        "HTTP/1.1 {}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n{}\r\n{}",
                        reply.status,
                        reply.body.len(),
                        reply.extra_headers,
                        reply.body
                    );
                    if w.write_all(resp.as_bytes()).is_err() {
                        return;
                    }
                }
            });
        }
    });
    (url, count)
}

/// Runs `langshape build MANIFEST --out OUT --quiet`, whatever its outcome.
pub fn build(manifest: &Path, out: &Path) -> Output {
    langshape(&[
        "build",
        manifest.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ])
}

/// Runs `langshape build MANIFEST --out OUT --quiet` and asserts it finished without a panic.
pub fn build_ok(manifest: &Path, out: &Path) {
    let r = build(manifest, out);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(r.status.success(), "{stderr}");
}

/// A closed, outward-wound box as OBJ text (1-based indices from `base`).
pub fn obj_box(min: [f64; 3], max: [f64; 3], base: usize) -> String {
    let mut s = String::new();
    for i in 0..8 {
        let p = [
            if i & 1 == 0 { min[0] } else { max[0] },
            if i & 2 == 0 { min[1] } else { max[1] },
            if i & 4 == 0 { min[2] } else { max[2] },
        ];
        s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    for q in quads {
        let [a, b, c, d] = q.map(|k| k + base);
        s += &format!("f {a} {b} {c}\nf {a} {c} {d}\n");
    }
    s
}

/// Every row of the build's `grasps` table.
pub fn grasp_rows(root: &Path) -> Vec<langshape_schema::grasps::GraspRecord> {
    read_rows(root, "grasps", langshape_schema::grasps::grasps_from_batch)
}

/// A build report's "run" column per stage (the first two words of each line of at least
/// three).
pub fn stage_runs(report: &str) -> BTreeMap<String, String> {
    report
        .lines()
        .filter_map(|l| {
            let c: Vec<&str> = l.split_whitespace().collect();
            (c.len() >= 3).then(|| (c[0].to_string(), c[1].to_string()))
        })
        .collect()
}

/// The sum of a build report's "run" column: the shards this run computed (the rows between
/// the `stage` header and the `objects in the source` line).
pub fn shards_run(report: &str) -> u64 {
    report
        .lines()
        .skip_while(|l| !l.starts_with("stage "))
        .skip(1)
        .take_while(|l| !l.contains("objects in the source"))
        .map(|l| l.split_whitespace().nth(1).unwrap().parse::<u64>().unwrap())
        .sum()
}

/// Six categories that cover handles, blades, legs, flat tops, straps and hinges: the small
/// builds of the end-to-end tests.
pub const SMALL: &[&str] = &["mug", "knife", "chair", "table", "bag", "laptop"];

/// Every file under `root` whose bytes contain `needle` (Parquet pages are zstd-compressed,
/// so the Parquet files are also searched after decoding every string column).
pub fn files_containing(root: &Path, needle: &str) -> Vec<PathBuf> {
    // A missing folder would make "no file contains the secret" pass without looking.
    assert!(root.is_dir(), "{} is not a folder", root.display());
    let mut hits = Vec::new();
    for p in files_under(root).into_values() {
        let bytes = std::fs::read(&p).unwrap();
        let mut text = String::from_utf8_lossy(&bytes).into_owned();
        if p.extension().is_some_and(|x| x == "parquet") {
            text += &parquet_text(&p);
        }
        if text.contains(needle) {
            hits.push(p);
        }
    }
    hits
}

/// The decoded string and list-of-string values of a Parquet file, as debug text.
pub fn parquet_text(p: &Path) -> String {
    let mut out = String::new();
    for b in read_batches(p) {
        for col in b.columns() {
            out += &format!("{col:?}");
        }
    }
    out
}
