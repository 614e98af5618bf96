//! Integrity torture test: every public table's shard flipped, truncated, deleted or replaced
//! by another shard's file, and the state files overwritten. Each damage is refused by
//! finalize (naming the file), shown by `status` and `validate`, and repaired by
//! `langshape validate DIR --repair` into a build byte-identical to an undamaged one.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};

use crate::support;
use crate::support::{assert_same_outputs, langshape, ok, stdout_and_stderr};

const TABLES: [&str; 8] = [
    "objects",
    "mesh_labels",
    "clouds",
    "grasps",
    "grasp_parts",
    "grasp_labels",
    "language",
    "splits",
];

#[derive(Clone, Copy, Debug)]
enum Damage {
    FlipByte,
    Truncate,
    Delete,
    ReplaceWithOtherShard,
}

/// The clean build every case starts from (two objects, two shards, few grasps).
fn clean_build(tmp: &Path) -> PathBuf {
    let m = support::manifest(
        tmp,
        "integrity",
        &["mug", "knife"],
        2,
        "[grasp_sample]\ngrasps_per_part = 3\nmax_trials_per_part = 120\n",
    );
    let out = tmp.join("clean");
    support::build_ok(&m, &out);
    out
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else if !e.file_name().to_string_lossy().starts_with("lock") {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

/// Every completion marker's bytes, by path: a repaired build's must equal the clean one's.
fn markers(root: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for stage in std::fs::read_dir(root.join("_state")).unwrap() {
        let stage = stage.unwrap();
        if !stage.file_type().unwrap().is_dir() {
            continue;
        }
        for f in std::fs::read_dir(stage.path()).unwrap() {
            let f = f.unwrap();
            if f.file_name().to_string_lossy().ends_with(".done.json") {
                let rel = f.path().strip_prefix(root).unwrap().display().to_string();
                out.push((rel, std::fs::read(f.path()).unwrap()));
            }
        }
    }
    out.sort();
    out
}

fn damage(root: &Path, table: &str, how: Damage) -> String {
    let rel = format!("{table}/shard-00001-of-00002.parquet");
    let path = root.join(&rel);
    match how {
        Damage::FlipByte => {
            let mut b = std::fs::read(&path).unwrap();
            let mid = b.len() / 2;
            b[mid] ^= 0x20;
            std::fs::write(&path, b).unwrap();
        }
        Damage::Truncate => {
            let b = std::fs::read(&path).unwrap();
            std::fs::write(&path, &b[..b.len() * 2 / 3]).unwrap();
        }
        Damage::Delete => std::fs::remove_file(&path).unwrap(),
        Damage::ReplaceWithOtherShard => {
            std::fs::copy(
                root.join(format!("{table}/shard-00000-of-00002.parquet")),
                &path,
            )
            .unwrap();
        }
    }
    rel
}

/// The damaged build is refused and reported everywhere, then repaired to the clean bytes.
fn refused_then_repaired(clean: &Path, case: &Path, bad_file: &str, finalize_refuses: bool) {
    let dir = case.to_str().unwrap();
    if finalize_refuses {
        let out = langshape(&["finalize", dir]);
        let text = stdout_and_stderr(&out);
        assert!(
            !out.status.success(),
            "finalize accepted damaged {bad_file}"
        );
        assert!(
            text.contains(bad_file),
            "finalize did not name {bad_file}: {text}"
        );
        assert!(
            text.contains("--repair"),
            "finalize gave no repair command: {text}"
        );
        assert!(
            !case.join("dataset.json").exists(),
            "a refused build stays published"
        );
    }
    let status = ok(&["status", dir]);
    assert!(status.contains("finalized: no"), "{bad_file}: {status}");
    let validate = langshape(&["validate", dir]);
    assert_eq!(
        validate.status.code(),
        Some(1),
        "{bad_file}: validate passed"
    );
    assert!(
        stdout_and_stderr(&validate).contains(bad_file),
        "{bad_file} not reported"
    );
    let repair = langshape(&["validate", dir, "--repair"]);
    assert!(
        repair.status.success(),
        "{bad_file}: repair failed: {}",
        stdout_and_stderr(&repair)
    );
    assert_same_outputs(clean, case);
    assert_eq!(
        markers(clean),
        markers(case),
        "{bad_file}: markers differ after repair"
    );
    assert!(ok(&["status", dir]).contains("finalized: yes"));
}

fn every_table(how: Damage) {
    let tmp = tempfile::tempdir().unwrap();
    let clean = clean_build(tmp.path());
    let sound = langshape(&["validate", clean.to_str().unwrap()]);
    assert_eq!(
        sound.status.code(),
        Some(0),
        "{}",
        stdout_and_stderr(&sound)
    );
    for table in TABLES {
        let case = tmp.path().join(format!("{table}-{how:?}"));
        copy_dir(&clean, &case);
        let bad = damage(&case, table, how);
        refused_then_repaired(&clean, &case, &bad, true);
        std::fs::remove_dir_all(&case).unwrap();
    }
}

#[test]
fn a_flipped_byte_in_any_table_is_refused_and_repaired() {
    every_table(Damage::FlipByte);
}

#[test]
fn a_truncated_shard_of_any_table_is_refused_and_repaired() {
    every_table(Damage::Truncate);
}

#[test]
fn a_deleted_shard_of_any_table_is_refused_and_repaired() {
    every_table(Damage::Delete);
}

#[test]
fn a_shard_replaced_by_another_shards_file_is_refused_and_repaired() {
    every_table(Damage::ReplaceWithOtherShard);
}

#[test]
fn garbage_or_truncated_markers_and_dataset_json_are_refused_and_repaired() {
    let tmp = tempfile::tempdir().unwrap();
    let clean = clean_build(tmp.path());
    let marker = "_state/render/shard-00000-of-00002.done.json";
    let cases: [(&str, &str, bool); 4] = [
        ("marker-garbage", marker, true),
        ("marker-truncated", marker, true),
        ("dataset-json-garbage", "dataset.json", false),
        ("dataset-json-truncated", "dataset.json", false),
    ];
    for (name, file, finalize_refuses) in cases {
        let case = tmp.path().join(name);
        copy_dir(&clean, &case);
        let path = case.join(file);
        if name.ends_with("garbage") {
            std::fs::write(&path, b"\x00\x17 not json at all").unwrap();
        } else {
            let b = std::fs::read(&path).unwrap();
            std::fs::write(&path, &b[..b.len() / 2]).unwrap();
        }
        refused_then_repaired(&clean, &case, file, finalize_refuses);
    }
}
