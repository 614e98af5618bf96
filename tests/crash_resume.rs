//! Crash-resume torture: a build of every stage is SIGKILLed at seeded-random moments and
//! resumed each time; the result must equal an uninterrupted build byte for byte, no committed
//! shard may be redone, no partial file may ever be visible under a final name, and `status`
//! on a build in progress may only count committed shards.

// Test helpers outside #[test] functions fail loudly by design.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use crate::support::*;

use std::collections::BTreeMap;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

/// Kills the test must survive (the issue asks for at least 10).
const KILLS: usize = 12;
/// Seed of the kill moments, so a failure can be replayed.
const KILL_SEED: u64 = 0x1a96_5a9e;

/// splitmix64: enough randomness for kill moments without a dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
}

/// Four categories, one object each, four shards: every stage runs on every shard, so the
/// build commits 4 markers per stage and the kills land in every stage, in a few seconds of work.
/// Robust trials on (K = 1), so kills also land among the perturbed trials.
fn write_manifest(dir: &Path) -> PathBuf {
    manifest_seeded(
        dir,
        "crash",
        &["mug", "knife", "cap", "pistol"],
        4,
        17,
        "[grasp_label.robust]\ntrials = 1\n",
    )
}

/// Two threads: kills land while a shard's objects run in parallel.
fn spawn_build(m: &Path, out: &Path) -> Child {
    spawn(&[
        "build",
        m.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--threads",
        "2",
    ])
}

/// A temp name of the commit protocol: `.<final>.tmp-<host>-<pid>` or a file inside the
/// procedural tree's temp folder `.source.tmp-<tag>/`.
fn is_temp(rel: &str) -> bool {
    rel.split('/')
        .any(|c| c.starts_with('.') && c.contains(".tmp-"))
}

/// Checks that every file under a final name is complete: Parquet with its footer, JSON that
/// parses, and source files only inside a committed tree. Files may vanish while we look (a
/// re-run shard deletes its marker first), which is not a violation.
fn check_tree(out: &Path) -> usize {
    let mut checked = 0;
    for (rel, path) in files_under(out) {
        let name = rel.rsplit('/').next().unwrap();
        if is_temp(&rel) {
            continue;
        }
        assert!(
            !name.starts_with('.'),
            "{rel}: a hidden file that is not a temp name of the commit protocol"
        );
        let Ok(bytes) = std::fs::read(&path) else {
            continue;
        };
        if rel.ends_with(".parquet") {
            assert!(
                bytes.len() >= 8 && bytes.starts_with(b"PAR1") && bytes.ends_with(b"PAR1"),
                "{rel} is visible under its final name but partial ({} bytes)",
                bytes.len()
            );
            if let Ok(f) = std::fs::File::open(&path) {
                ParquetRecordBatchReaderBuilder::try_new(f)
                    .unwrap_or_else(|e| panic!("{rel} is not readable Parquet: {e}"));
            }
        } else if rel.ends_with(".jsonl") {
            for line in String::from_utf8(bytes).unwrap().lines() {
                serde_json::from_str::<serde_json::Value>(line)
                    .unwrap_or_else(|e| panic!("{rel} has a partial line: {e}"));
            }
        } else if rel.ends_with(".json") {
            serde_json::from_slice::<serde_json::Value>(&bytes)
                .unwrap_or_else(|e| panic!("{rel} is visible but not complete JSON: {e}"));
        } else if rel.starts_with("source/") {
            // The tree is renamed into place whole, its stamp inside: no stamp, no tree.
            assert!(
                out.join("source/langshape-source.json").exists() || !out.join("source").exists(),
                "{rel} is visible in an uncommitted source tree"
            );
        } else if rel == "README.md" {
            // The dataset card is committed whole: its Hub front matter first, its manifest
            // block last.
            let text = String::from_utf8(bytes).unwrap();
            assert!(
                text.starts_with("---\npretty_name: ") && text.ends_with("```\n"),
                "README.md is visible under its final name but partial"
            );
        } else if rel.starts_with("_state/lock") {
            // flock files hold only the holder's pid.
        } else {
            panic!("{rel}: a file of unknown kind under a final name");
        }
        checked += 1;
    }
    checked
}

/// (inode, mtime ns, size) of every committed marker and of every table file it names.
type Snapshot = BTreeMap<String, (u64, i64, u64)>;

fn committed(out: &Path) -> Snapshot {
    let mut snap = Snapshot::new();
    let stamp = |p: &Path| {
        let md = std::fs::metadata(p).unwrap();
        (
            md.ino(),
            md.mtime() * 1_000_000_000 + md.mtime_nsec(),
            md.len(),
        )
    };
    for (rel, path) in files_under(&out.join("_state")) {
        if !rel.ends_with(".done.json") || is_temp(&rel) {
            continue;
        }
        let marker: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        snap.insert(format!("_state/{rel}"), stamp(&path));
        for t in marker["tables"].as_object().unwrap().values() {
            let tp = t["path"].as_str().unwrap();
            snap.insert(tp.to_string(), stamp(&out.join(tp)));
        }
    }
    snap
}

fn markers(out: &Path) -> usize {
    files_under(&out.join("_state"))
        .keys()
        .filter(|k| k.ends_with(".done.json") && !is_temp(k))
        .count()
}

/// `status --json` of a build in progress: it must count a shard as done only when its marker
/// is committed, so done lies between the markers seen before and after the call.
fn check_status_in_progress(out: &Path) -> bool {
    if !out.join("_state/manifest.json").exists() {
        return false;
    }
    let before = markers(out);
    let r = langshape(&["status", out.to_str().unwrap(), "--json"]);
    let after = markers(out);
    if !r.status.success() {
        // Only possible before the manifest copy is committed, which was checked above.
        panic!(
            "status failed on a build in progress: {}",
            String::from_utf8_lossy(&r.stderr)
        );
    }
    let s: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    let done: u64 = s["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|st| st["done"].as_u64().unwrap())
        .sum();
    assert!(
        before as u64 <= done && done <= after as u64,
        "status counted {done} shards done with {before}..{after} markers committed"
    );
    true
}

#[test]
fn build_killed_twelve_times_at_random_moments_resumes_to_the_same_bytes_redoing_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let m = write_manifest(tmp.path());
    let reference = tmp.path().join("ref");
    let r = spawn_build(&m, &reference).wait_with_output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let total_markers = markers(&reference);
    assert_eq!(
        total_markers,
        4 * langshape_dataset::steps::all().len(),
        "every stage commits every shard"
    );

    let out = tmp.path().join("killed");
    let mut rng = Rng(KILL_SEED);
    // Kill moments: after a seeded number of committed markers, plus a seeded delay that puts
    // the kill anywhere inside the next shard's work (including between a table's temp write
    // and its rename, or the marker's).
    let mut targets: Vec<usize> = (0..KILLS)
        .map(|_| rng.below(total_markers as u64 - 2) as usize)
        .collect();
    targets.sort();
    targets[0] = 0; // at least one kill during the source tree's generation / first ingest
    let mut kills = 0;
    let mut status_checks = 0;
    let mut files_checked = 0;
    let mut history: Vec<Snapshot> = Vec::new();
    for &target in &targets {
        let delay = Duration::from_millis(rng.below(400));
        let mut child = spawn_build(&m, &out);
        let mut reached: Option<Instant> = None;
        let exited = loop {
            if child.try_wait().unwrap().is_some() {
                break true;
            }
            files_checked += check_tree(&out);
            if reached.is_none() && markers(&out) >= target {
                reached = Some(Instant::now());
            }
            if let Some(t) = reached
                && t.elapsed() >= delay
            {
                break false;
            }
            std::thread::sleep(Duration::from_millis(2));
        };
        if !exited {
            if status_checks < 4 && check_status_in_progress(&out) {
                status_checks += 1;
            }
            child.kill().unwrap(); // SIGKILL
            kills += 1;
        }
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!err.contains("panicked"), "{err}");
        if exited {
            assert!(o.status.success(), "a resumed build failed: {err}");
        }
        files_checked += check_tree(&out);
        // Every shard committed before this run is untouched: same inode, mtime and size.
        let now = committed(&out);
        for earlier in &history {
            for (rel, st) in earlier {
                assert_eq!(
                    now.get(rel),
                    Some(st),
                    "{rel} was committed before and was rewritten or removed by a resume"
                );
            }
        }
        history.push(now);
    }
    assert!(
        kills >= 10,
        "only {kills} runs were killed before they finished"
    );
    assert!(
        status_checks >= 1,
        "status was never run on a build in progress"
    );

    // The final resume runs exactly the shards not committed yet.
    let before_final = markers(&out);
    let r = spawn_build(&m, &out).wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(
        r.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&r.stderr)
    );
    assert_eq!(
        shards_run(&stdout),
        (total_markers - before_final) as u64,
        "the final resume redid committed shards:\n{stdout}"
    );
    let last = committed(&out);
    for earlier in &history {
        for (rel, st) in earlier {
            assert_eq!(
                last.get(rel),
                Some(st),
                "{rel} was redone by the final resume"
            );
        }
    }
    check_tree(&out);

    // Byte for byte the same as the uninterrupted build (outside `_state/`), with no temp file
    // left anywhere.
    assert_same_outputs(&reference, &out);
    let leftovers: Vec<String> = files_under(&out)
        .into_keys()
        .filter(|k| is_temp(k))
        .collect();
    assert!(
        leftovers.is_empty(),
        "temp files left behind: {leftovers:?}"
    );
    let marker_files: Vec<String> = files_under(&out.join("_state"))
        .into_keys()
        .filter(|k| k.ends_with(".done.json"))
        .collect();
    assert_eq!(marker_files.len(), total_markers);
    eprintln!(
        "survived {kills} SIGKILLs ({status_checks} status checks in progress, {files_checked} file checks while running); {before_final} of {total_markers} shards committed before the final resume"
    );
}

/// Regression: grasp labels computed with a freshly decomposed object differed from those of a
/// resumed build that read the decomposition back from `_cache/vhacd` (serde_json's float
/// parsing is not bit-exact), so a killed and resumed build had different `grasp_labels` bytes.
#[test]
fn grasp_labels_from_a_cached_decomposition_differed_from_fresh_ones() {
    let tmp = tempfile::tempdir().unwrap();
    // Seed 17: the seed the regression was found at.
    let m = manifest_seeded(tmp.path(), "mug", &["mug"], 1, 17, "");
    let out = tmp.path().join("out");
    let r = spawn_build(&m, &out).wait_with_output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let table = out.join("grasp_labels/shard-00000-of-00001.parquet");
    let fresh = std::fs::read(&table).unwrap();
    assert!(
        std::fs::read_dir(out.join("_cache/vhacd")).unwrap().count() == 1,
        "the decomposition is cached"
    );
    // Only the labels run again; the decomposition now comes from the cache.
    std::fs::remove_dir_all(out.join("_state/grasp_label")).unwrap();
    std::fs::remove_file(&table).unwrap();
    let r = spawn_build(&m, &out).wait_with_output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(shards_run(&String::from_utf8_lossy(&r.stdout)), 1);
    assert!(
        std::fs::read(&table).unwrap() == fresh,
        "labels from the cached decomposition differ"
    );
}

/// Regression: temps a SIGKILLed build leaves outside the table shards (a marker's, the
/// top-level files', the procedural tree's temp folder) were never removed, because only a
/// re-run shard cleaned its own table temps and every other temp carries the dead pid.
#[test]
fn temps_of_a_killed_build_outside_its_shards_were_never_removed() {
    let tmp = tempfile::tempdir().unwrap();
    let host: String = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .unwrap_or_default()
        .trim()
        .chars()
        .filter(|c| c.is_ascii_alphanumeric() || *c == '-' || *c == '.')
        .take(64)
        .collect();
    let host = if host.is_empty() {
        "host".to_string()
    } else {
        host
    };
    let mut dead = Command::new("true").spawn().unwrap();
    let pid = dead.id();
    dead.wait().unwrap();
    let out = tmp.path().join("out");
    let tag = format!("{host}-{pid}");
    let left = [
        format!(".dataset.json.tmp-{tag}"),
        format!("_state/.quarantine.jsonl.tmp-{tag}"),
        format!("_state/ingest/.shard-00000-of-00001.done.json.tmp-{tag}"),
        format!(".source.tmp-{tag}/core/x.obj"),
    ];
    for rel in &left {
        let p = out.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, "partial").unwrap();
    }
    // Another host's temp may belong to a live rank: it stays.
    let foreign = out.join(format!(".dataset.json.tmp-otherhost-{pid}"));
    std::fs::write(&foreign, "theirs").unwrap();
    // A mesh folder without objects: the build stops right after taking the lock.
    let objs = tmp.path().join("objs");
    std::fs::create_dir_all(&objs).unwrap();
    std::fs::write(objs.join("parts.toml"), "").unwrap();
    let m = tmp.path().join("empty.toml");
    std::fs::write(
        &m,
        "[build]\nname = \"e\"\nseed = 1\nshards = 1\n[source]\nkind = \"mesh-folder\"\nroot = \"objs\"\n[grasp_label.robust]\ntrials = 0\n",
    )
    .unwrap();
    let r = spawn_build(&m, &out).wait_with_output().unwrap();
    assert!(!String::from_utf8_lossy(&r.stderr).contains("panicked"));
    for rel in &left {
        let top = rel.split("/core").next().unwrap();
        assert!(!out.join(top).exists(), "{top} was left behind");
    }
    assert!(foreign.exists(), "another host's temp was removed");
}
