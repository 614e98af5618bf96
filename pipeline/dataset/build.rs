//! Gives this package's unit tests an rpath to the
//! libmujoco that scripts/setup.sh unpacks into `.tools/mujoco/lib`: the grasp-label stage
//! links it, and cargo adds no library path at run time.

fn main() {
    let manifest = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".to_string());
    let dir = std::path::Path::new(&manifest).join("../../.tools/mujoco/lib");
    let dir = dir.canonicalize().unwrap_or(dir);
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", dir.display());
    println!("cargo::rerun-if-changed=build.rs");
}
