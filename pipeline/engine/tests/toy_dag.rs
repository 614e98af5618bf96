//! The engine on a toy DAG that knows nothing of grasps: words in, two stages, one Parquet
//! table each. Resume, fingerprints, quarantine, completion and thread-count independence.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use arrow::array::{Array, RecordBatch, StringArray, UInt64Array};
use arrow::datatypes::{DataType, Field, Schema};
use langshape_engine::complete::{completion, write_quarantine};
use langshape_engine::executor::{in_pool, run_stages};
use langshape_engine::plan::make_plan;
use langshape_engine::writer::read_parquet;
use langshape_engine::{
    BuildDir, Context, EngineError, Quarantine, RunOptions, ShardResult, Step, StepInput, TableSpec,
};

#[derive(Debug)]
struct ToyError(String);

impl From<EngineError> for ToyError {
    fn from(e: EngineError) -> Self {
        ToyError(e.to_string())
    }
}

/// Sorted words; `suffix` is a parameter of the first stage.
struct Words {
    words: Vec<String>,
    shards: u32,
    suffix: String,
    runs: AtomicUsize,
}

impl Context for Words {
    type Error = ToyError;
    fn object_count(&self) -> usize {
        self.words.len()
    }
    fn object_id(&self, index: usize) -> &str {
        &self.words[index]
    }
    fn shard_count(&self) -> u32 {
        self.shards
    }
}

fn words_batch(words: Vec<String>) -> RecordBatch {
    let schema = Arc::new(Schema::new(vec![Field::new("word", DataType::Utf8, false)]));
    RecordBatch::try_new(schema, vec![Arc::new(StringArray::from(words))]).unwrap()
}

/// Upper-cases every word and appends the suffix; quarantines words with a digit.
struct Upper;

impl Step<Words> for Upper {
    fn name(&self) -> &'static str {
        "upper"
    }
    fn version(&self) -> u32 {
        1
    }
    fn deps(&self) -> &'static [&'static str] {
        &[]
    }
    fn outputs(&self) -> &'static [TableSpec] {
        &[TableSpec {
            name: "upper",
            public: true,
        }]
    }
    fn params(&self, ctx: &Words) -> serde_json::Value {
        serde_json::json!({ "suffix": ctx.suffix })
    }
    fn run(&self, input: &StepInput<'_, Words>) -> Result<ShardResult, ToyError> {
        input.ctx.runs.fetch_add(1, Ordering::SeqCst);
        let (mut out, mut bad) = (Vec::new(), Vec::new());
        for &i in &input.shard.objects {
            let w = input.ctx.object_id(i);
            if w.chars().any(|c| c.is_ascii_digit()) {
                bad.push(Quarantine {
                    stage: "upper".into(),
                    object_id: w.into(),
                    path: String::new(),
                    reason: "a digit".into(),
                });
            } else {
                out.push(format!("{}{}", w.to_uppercase(), input.ctx.suffix));
            }
            input.progress.inc(1);
        }
        Ok(ShardResult {
            objects_done: out.len() as u64,
            tables: vec![words_batch(out)],
            quarantined: bad,
        })
    }
}

/// Reads the same shard of `upper` and writes each word's length (an internal table).
struct Length;

impl Step<Words> for Length {
    fn name(&self) -> &'static str {
        "length"
    }
    fn version(&self) -> u32 {
        1
    }
    fn deps(&self) -> &'static [&'static str] {
        &["upper"]
    }
    fn outputs(&self) -> &'static [TableSpec] {
        &[TableSpec {
            name: "length",
            public: false,
        }]
    }
    fn params(&self, _ctx: &Words) -> serde_json::Value {
        serde_json::json!({})
    }
    fn run(&self, input: &StepInput<'_, Words>) -> Result<ShardResult, ToyError> {
        let (i, n) = (input.shard.index, input.shard.count);
        let up = read_parquet(&input.dir.table("upper", true, i, n)).map_err(EngineError::from)?;
        let words = up.column(0).as_any().downcast_ref::<StringArray>().unwrap();
        let lens: Vec<u64> = (0..words.len())
            .map(|k| words.value(k).len() as u64)
            .collect();
        let schema = Arc::new(Schema::new(vec![Field::new(
            "len",
            DataType::UInt64,
            false,
        )]));
        let batch =
            RecordBatch::try_new(schema, vec![Arc::new(UInt64Array::from(lens.clone()))]).unwrap();
        Ok(ShardResult {
            tables: vec![batch],
            objects_done: lens.len() as u64,
            quarantined: Vec::new(),
        })
    }
}

fn ctx(suffix: &str) -> Words {
    let mut words: Vec<String> = ["pear", "apple", "fig", "kiwi", "plum2", "lime", "date"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    words.sort();
    Words {
        words,
        shards: 3,
        suffix: suffix.into(),
        runs: AtomicUsize::new(0),
    }
}

fn opts() -> RunOptions {
    RunOptions {
        rank: 0,
        world_size: 1,
        quiet: true,
        metadata_prefix: "toy".into(),
        file_metadata: vec![("toy.version".into(), "1".into())],
        verify: false,
    }
}

fn build(dir: &BuildDir, c: &Words, threads: usize) -> Vec<langshape_engine::StageSummary> {
    let steps: [&dyn Step<Words>; 2] = [&Upper, &Length];
    in_pool(Some(threads), || {
        let plan = make_plan(c, &steps).unwrap();
        let s = run_stages(c, dir, &plan, &steps, &opts()).unwrap();
        write_quarantine(dir, &plan, &steps, &[]).unwrap();
        s
    })
    .unwrap()
}

fn files(root: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(root).unwrap().display().to_string();
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn a_toy_dag_builds_resumes_and_reruns_only_what_a_parameter_changes() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = BuildDir::new(tmp.path().join("b"));
    let c = ctx("!");
    let first = build(&dir, &c, 2);
    assert_eq!((first[0].shards_run, first[1].shards_run), (3, 3));
    assert_eq!(first[0].objects_done, 6);
    assert_eq!(first[0].quarantined, 1);
    let q = std::fs::read_to_string(dir.quarantine()).unwrap();
    assert!(q.contains("plum2") && q.contains("a digit"), "{q}");

    // A finished build re-run does nothing.
    let again = build(&dir, &c, 2);
    assert_eq!((again[0].shards_skipped, again[1].shards_skipped), (3, 3));

    // A deleted shard file runs that shard again (and nothing else).
    std::fs::remove_file(dir.table("length", false, 1, 3)).unwrap();
    let repaired = build(&dir, &c, 1);
    assert_eq!((repaired[0].shards_run, repaired[1].shards_run), (0, 1));

    // A changed parameter of the first stage re-runs both.
    let c2 = ctx("?");
    let changed = build(&dir, &c2, 1);
    assert_eq!((changed[0].shards_run, changed[1].shards_run), (3, 3));
    let steps: [&dyn Step<Words>; 2] = [&Upper, &Length];
    let plan = make_plan(&c2, &steps).unwrap();
    let done = completion(&dir, &plan, &steps).unwrap();
    assert_eq!(done.tables["upper"].rows, 6);
    assert_eq!(done.tables["upper"].shards.len(), 3);
    assert!(
        !done.tables.contains_key("length"),
        "internal tables stay out"
    );
    assert_eq!(done.quarantined["upper"], 1);
    let md =
        langshape_engine::writer::read_parquet_metadata(&dir.table("upper", true, 0, 3)).unwrap();
    let keys: Vec<&str> = md.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(
        keys,
        [
            "toy.version",
            "toy.table",
            "toy.stage",
            "toy.shard",
            "toy.fingerprint",
            "ARROW:schema"
        ]
    );
}

#[test]
fn the_same_context_gives_the_same_bytes_at_any_thread_count() {
    let tmp = tempfile::tempdir().unwrap();
    let one = BuildDir::new(tmp.path().join("one"));
    let two = BuildDir::new(tmp.path().join("two"));
    build(&one, &ctx("!"), 1);
    build(&two, &ctx("!"), 2);
    assert_eq!(files(&one.root), files(&two.root));
}

#[test]
fn completion_is_refused_while_a_shard_is_missing_and_names_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = BuildDir::new(tmp.path().join("b"));
    let c = ctx("!");
    build(&dir, &c, 1);
    std::fs::remove_file(dir.marker("length", 2, 3)).unwrap();
    let steps: [&dyn Step<Words>; 2] = [&Upper, &Length];
    let plan = make_plan(&c, &steps).unwrap();
    let err = completion(&dir, &plan, &steps).unwrap_err().to_string();
    assert!(err.contains("shard-00002-of-00003 (length)"), "{err}");
}

#[test]
fn a_changed_shard_is_refused_by_completion_and_a_verified_run_repairs_it_and_its_downstream() {
    let tmp = tempfile::tempdir().unwrap();
    let clean = BuildDir::new(tmp.path().join("clean"));
    let dir = BuildDir::new(tmp.path().join("b"));
    let c = ctx("!");
    build(&clean, &c, 1);
    build(&dir, &c, 1);
    // One byte flipped in the middle of a public shard: same size, same marker.
    let victim = dir.table("upper", true, 1, 3);
    let mut bytes = std::fs::read(&victim).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x40;
    std::fs::write(&victim, &bytes).unwrap();
    let steps: [&dyn Step<Words>; 2] = [&Upper, &Length];
    let plan = make_plan(&c, &steps).unwrap();
    let err = completion(&dir, &plan, &steps).unwrap_err().to_string();
    assert!(
        err.contains("upper/shard-00001-of-00003.parquet") && err.contains("sha256 differs"),
        "{err}"
    );
    // A plain run trusts the marker; a verified one re-runs that shard and its downstream.
    assert_eq!(build(&dir, &c, 1)[0].shards_run, 0);
    let mut opts = opts();
    opts.verify = true;
    let ran = in_pool(Some(1), || {
        run_stages(&c, &dir, &plan, &steps, &opts).unwrap()
    })
    .unwrap();
    assert_eq!((ran[0].shards_run, ran[1].shards_run), (1, 1));
    assert!(completion(&dir, &plan, &steps).is_ok());
    assert_eq!(files(&clean.root), files(&dir.root));
    // A garbage marker is named too, and repaired the same way.
    std::fs::write(dir.marker("length", 0, 3), b"{\"stage\": \"len").unwrap();
    let err = completion(&dir, &plan, &steps).unwrap_err().to_string();
    assert!(
        err.contains("_state/length/shard-00000-of-00003.done.json"),
        "{err}"
    );
    in_pool(Some(1), || {
        run_stages(&c, &dir, &plan, &steps, &opts).unwrap()
    })
    .unwrap();
    assert_eq!(files(&clean.root), files(&dir.root));
}

#[test]
fn a_failing_step_stops_the_build_with_its_error() {
    struct Fails;
    impl Step<Words> for Fails {
        fn name(&self) -> &'static str {
            "fails"
        }
        fn version(&self) -> u32 {
            1
        }
        fn deps(&self) -> &'static [&'static str] {
            &[]
        }
        fn outputs(&self) -> &'static [TableSpec] {
            &[]
        }
        fn params(&self, _ctx: &Words) -> serde_json::Value {
            serde_json::json!({})
        }
        fn run(&self, _input: &StepInput<'_, Words>) -> Result<ShardResult, ToyError> {
            Err(ToyError("the disk is on fire".into()))
        }
    }
    let tmp = tempfile::tempdir().unwrap();
    let dir = BuildDir::new(tmp.path());
    let c = ctx("!");
    let steps: [&dyn Step<Words>; 2] = [&Fails, &Upper];
    let plan = make_plan(&c, &steps).unwrap();
    let Err(ToyError(msg)) = run_stages(&c, &dir, &plan, &steps, &opts()) else {
        panic!("a failing step did not stop the build");
    };
    assert_eq!(msg, "the disk is on fire");
    assert!(
        !dir.marker("upper", 0, 3).exists(),
        "no stage after the failed one ran"
    );
}
