//! The rpath every package that links MuJoCo needs, written once: its `build.rs` calls
//! [`emit`] (this crate is a build-dependency, never a normal one).
//!
//! scripts/setup.sh unpacks libmujoco into `.tools/mujoco/lib` and `.cargo/config.toml` points
//! mujoco-rs's link step there, but cargo adds no library path at run time, so without an
//! rpath the package's binaries and test executables would not find `libmujoco.so`. Cargo's
//! `rustc-link-arg` applies only to the package whose build script prints it, hence one call
//! per package that has binaries or tests linking the grasp-label stage.

use std::path::{Path, PathBuf};

/// The folder scripts/setup.sh fills, absolute when it exists. Found from this crate's own
/// place in the workspace (`stages/foundation/mujoco_rpath/`), so a caller's depth in the tree
/// does not matter.
pub fn mujoco_lib_dir() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../.tools/mujoco/lib");
    // Before setup.sh has run the folder is absent; the unresolved path still names where it
    // will be, so a later setup needs no rebuild of the binary's rpath.
    dir.canonicalize().unwrap_or(dir)
}

/// Prints the build-script lines: the rpath for every target of the calling package, and a
/// re-run only when its `build.rs` changes (a change of this crate re-runs it anyway).
pub fn emit() {
    println!(
        "cargo::rustc-link-arg=-Wl,-rpath,{}",
        mujoco_lib_dir().display()
    );
    println!("cargo::rerun-if-changed=build.rs");
}
