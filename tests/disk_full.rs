//! Disk full: a build into a 2 MiB tmpfs stops with a message naming the file and "No space
//! left", leaves no partial or temp file, and after the filesystem is grown and the build is
//! resumed it completes with the same bytes as a build that never ran out of space. Mounting
//! needs root; elsewhere the test says why it skipped.

// Test helpers outside #[test] functions fail loudly by design.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use crate::support::*;

use std::path::{Path, PathBuf};
use std::process::Command;

/// Unmounts the tmpfs however the test ends.
struct Mount(PathBuf);

impl Drop for Mount {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

/// No temp file anywhere (`_state/` included), every Parquet file complete, every JSON file
/// parses.
fn assert_no_partial_files(root: &Path) {
    assert!(root.is_dir(), "{} is not a folder", root.display());
    for (rel, path) in files_under(root) {
        let bytes = std::fs::read(&path).unwrap();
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
    let m = manifest_seeded(tmp.path(), "full", &["mug", "knife"], 2, 5, "");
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
    assert_same_outputs(&reference, &out);
    drop(guard);
}
