//! Disk full: a build into a 2 MiB tmpfs stops with a message naming the file and "No space
//! left", leaves no partial or temp file, and after the filesystem is grown and the build is
//! resumed it completes with the same bytes as a build that never ran out of space. Mounting
//! needs root; elsewhere the test says why it skipped.

// Test helpers outside #[test] functions fail loudly by design.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_langshape");

fn build(m: &Path, out: &Path) -> Output {
    Command::new(BIN)
        .args([
            "build",
            m.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ])
        .env_remove("RUST_LOG")
        .output()
        .unwrap()
}

/// Unmounts the tmpfs however the test ends.
struct Mount(PathBuf);

impl Drop for Mount {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

fn files(root: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let rel = p.strip_prefix(root).unwrap().to_string_lossy().into_owned();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(root, root, &mut out);
    out
}

/// No temp file anywhere, every Parquet file complete, every JSON file parses.
fn assert_no_partial_files(root: &Path) {
    for (rel, bytes) in files(root) {
        let name = rel.rsplit('/').next().unwrap();
        assert!(!name.starts_with('.'), "{rel}: a temp file was left behind");
        if rel.ends_with(".parquet") {
            assert!(
                bytes.starts_with(b"PAR1") && bytes.ends_with(b"PAR1"),
                "{rel} is partial ({} bytes)",
                bytes.len()
            );
        } else if rel.ends_with(".json") {
            serde_json::from_slice::<serde_json::Value>(&bytes)
                .unwrap_or_else(|e| panic!("{rel} is partial JSON: {e}"));
        }
    }
}

#[test]
fn full_disk_stops_the_build_naming_the_file_and_a_resume_after_freeing_space_completes() {
    let uid = Command::new("id").arg("-u").output().unwrap().stdout;
    if uid != b"0\n" {
        eprintln!("skipped: mounting a tmpfs needs root (uid {uid:?})");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let m = tmp.path().join("full.toml");
    std::fs::write(
        &m,
        "[build]\nname = \"full\"\nseed = 5\nshards = 2\n\n[source]\nkind = \"procedural\"\nper_category = 1\ncategories = [\"mug\", \"knife\"]\n\n[grasp_label.robust]\ntrials = 0\n",
    )
    .unwrap();
    let reference = tmp.path().join("ref");
    let r = build(&m, &reference);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));

    let mnt = tmp.path().join("mnt");
    std::fs::create_dir_all(&mnt).unwrap();
    // 2 MiB holds the source tree and the first tables, not the ~2.5 MB of clouds.
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=2m", "tmpfs"])
        .arg(&mnt)
        .status()
        .unwrap();
    if !mounted.success() {
        eprintln!("skipped: cannot mount a tmpfs here (a container without CAP_SYS_ADMIN?)");
        return;
    }
    let guard = Mount(mnt.clone());
    let out = mnt.join("b");
    let r = build(&m, &out);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success(), "the build fit into 2 MiB: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains("No space left"), "{err}");
    assert!(
        err.contains(&format!("cannot write {}/", out.display())),
        "the message does not name the file: {err}"
    );
    assert!(!out.join("dataset.json").exists());
    assert_no_partial_files(&out);

    // Free space (grow the filesystem) and resume.
    let grown = Command::new("mount")
        .args(["-o", "remount,size=64m"])
        .arg(&mnt)
        .status()
        .unwrap();
    assert!(grown.success());
    let r = build(&m, &out);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_no_partial_files(&out);
    let (a, b) = (files(&reference), files(&out));
    for (rel, bytes) in &a {
        if rel.starts_with("_state/") {
            continue;
        }
        assert!(b.get(rel) == Some(bytes), "{rel} differs after the resume");
    }
    assert_eq!(
        a.keys().filter(|k| !k.starts_with("_state/")).count(),
        b.keys().filter(|k| !k.starts_with("_state/")).count()
    );
    drop(guard);
}
