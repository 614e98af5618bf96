//! `manifests/full.toml` is the manifest reference `langshape manifest --defaults` generates
//! from the code, and what it states are the code's defaults (decision 0061).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;

use langshape_dataset::manifest::Manifest;

fn full_toml() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../manifests/full.toml")
}

fn generated() -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_langshape"))
        .args(["manifest", "--defaults"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn full_toml_is_the_generated_reference() {
    let committed = std::fs::read_to_string(full_toml()).unwrap();
    assert!(
        committed == generated(),
        "manifests/full.toml differs from `langshape manifest --defaults`; regenerate it:\n  \
         cargo run --release -p langshape -- manifest --defaults > manifests/full.toml"
    );
}

#[test]
fn the_reference_states_the_code_defaults() {
    let m = Manifest::load(&full_toml()).unwrap();
    assert_eq!(m.scale, Default::default());
    assert_eq!(m.mass, Default::default());
    assert_eq!(m.label_transfer, Default::default());
    assert_eq!(m.render, Default::default());
    assert_eq!(m.output, Default::default());
    assert_eq!(m.card, Default::default());
    assert_eq!(m.gripper, Default::default());
    assert_eq!(m.grasp_sample, Default::default());
    assert_eq!(m.language, Default::default());
    assert_eq!(m.grasp_label, Default::default());
}

#[test]
fn the_reference_names_every_section() {
    let text = generated();
    for section in [
        "build",
        "source",
        "scale",
        "mass",
        "label_transfer",
        "render",
        "output",
        "card",
        "gripper",
        "grasp_sample",
        "language",
        "language.llm",
        "grasp_label",
        "grasp_label.user_gripper",
        "grounding",
        "grasp_score",
        "grasp_detect",
    ] {
        assert!(text.contains(&format!("[{section}]\n")), "[{section}]");
    }
}

#[test]
fn an_unknown_key_points_at_the_reference() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("typo.toml");
    let text = "[build]\nname = \"t\"\nseed = 1\nshards = 1\n[source]\nkind = \"procedural\"\n\
                [render]\npoints_per_veiw = 3\n";
    std::fs::write(&path, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_langshape"))
        .args(["plan"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("points_per_veiw"), "{err}");
    assert!(err.contains("langshape manifest --defaults"), "{err}");
    assert!(err.contains("manifests/full.toml"), "{err}");
}

#[test]
fn a_typo_in_a_downstream_section_stops_a_build_naming_the_file() {
    // The dataset application keeps [grounding] untyped; the downstream application's check
    // still refuses the typo before any work.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("typo.toml");
    let text = "[build]\nname = \"t\"\nseed = 1\nshards = 1\n[source]\nkind = \"procedural\"\n\
                [grounding]\nepocs = 3\n";
    std::fs::write(&path, text).unwrap();
    let out_dir = dir.path().join("out");
    let out = Command::new(env!("CARGO_BIN_EXE_langshape"))
        .arg("build")
        .arg(&path)
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("typo.toml"), "{err}");
    assert!(
        err.contains("[grounding]") && err.contains("epocs"),
        "{err}"
    );
    assert!(!out_dir.join("_state").exists(), "the build started");
}
