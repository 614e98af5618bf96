//! The house rules, checked against the workspace itself: ARCHITECTURE.md's crate table lists
//! exactly the workspace members (name, path), and imports run one way, from `cargo metadata`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// Workspace members: name -> (path relative to the repository, normal langshape deps).
fn members() -> BTreeMap<String, (String, Vec<String>)> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let root = repo();
    let mut map = BTreeMap::new();
    for p in meta["packages"].as_array().unwrap() {
        let manifest = PathBuf::from(p["manifest_path"].as_str().unwrap());
        let dir = manifest.parent().unwrap().strip_prefix(&root).unwrap();
        let deps: Vec<String> = p["dependencies"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| d["kind"].is_null())
            .map(|d| d["name"].as_str().unwrap().to_string())
            .filter(|n| n.starts_with("langshape"))
            .collect();
        map.insert(
            p["name"].as_str().unwrap().to_string(),
            (format!("{}/", dir.display()), deps),
        );
    }
    map
}

/// ARCHITECTURE.md's crate table: name -> (path, floor).
fn table() -> BTreeMap<String, (String, String)> {
    let text = std::fs::read_to_string(repo().join("ARCHITECTURE.md")).unwrap();
    let mut rows = BTreeMap::new();
    let mut in_table = false;
    for line in text.lines() {
        if line.starts_with("| crate | path | floor | role |") {
            in_table = true;
            continue;
        }
        if in_table {
            if !line.starts_with('|') {
                break;
            }
            let cells: Vec<&str> = line.split('|').map(str::trim).collect();
            if cells.len() < 5 || cells[1].starts_with("---") {
                continue;
            }
            let unquote = |s: &str| s.trim_matches('`').to_string();
            rows.insert(unquote(cells[1]), (unquote(cells[2]), cells[3].to_string()));
        }
    }
    assert!(
        !rows.is_empty(),
        "ARCHITECTURE.md has no `| crate | path | floor | role |` table"
    );
    rows
}

#[test]
fn the_architecture_crate_table_is_the_workspace() {
    let members = members();
    let table = table();
    let m: BTreeMap<&String, &String> = members.iter().map(|(n, (p, _))| (n, p)).collect();
    let t: BTreeMap<&String, &String> = table.iter().map(|(n, (p, _))| (n, p)).collect();
    assert_eq!(
        m, t,
        "ARCHITECTURE.md's crate table must list every workspace member with its path"
    );
    for (name, (path, floor)) in &table {
        let folder_floor = match path.as_str() {
            p if p.starts_with("pipeline/engine/") => "engine",
            p if p.starts_with("pipeline/") => "application",
            p if p.starts_with("stages/dag/") => "stage",
            p if p.starts_with("stages/downstream/") => "downstream",
            p if p.starts_with("stages/foundation/") => "foundation",
            other => panic!("{name}: {other} is in no floor's folder"),
        };
        assert_eq!(
            floor, folder_floor,
            "{name}: the table's floor is not its folder's"
        );
    }
}

#[test]
fn imports_run_one_way_down_the_floors() {
    let members = members();
    let floors: BTreeMap<String, String> = table().into_iter().map(|(n, (_, f))| (n, f)).collect();
    // Within the application floor: the binary, then the downstream application, then the
    // dataset application; each imports only those after it.
    let app_rank = |n: &str| match n {
        "langshape" => 0,
        "langshape-downstream" => 1,
        "langshape-dataset" => 2,
        _ => 3,
    };
    let mut violations = Vec::new();
    for (name, (_, deps)) in &members {
        let floor = floors[name].as_str();
        for dep in deps {
            let to = floors[dep].as_str();
            let ok = match (floor, to) {
                ("application", "application") => app_rank(name) < app_rank(dep),
                ("application", _) => true,
                ("engine", _) => false,
                ("stage" | "downstream", "foundation") => true,
                ("stage" | "downstream", _) => false,
                ("foundation", "foundation") => true,
                _ => false,
            };
            if !ok {
                violations.push(format!("{name} ({floor}) imports {dep} ({to})"));
            }
        }
    }
    assert!(
        violations.is_empty(),
        "imports against the floors: {violations:#?}"
    );
}

#[test]
fn the_dataset_application_compiles_no_model_crate() {
    // Decision 0061: the downstream sections of a manifest are typed by the downstream
    // application, so a dataset build never compiles candle or tokenizers.
    let members = members();
    let mut seen = std::collections::BTreeSet::new();
    let mut todo = vec!["langshape-dataset".to_string()];
    while let Some(n) = todo.pop() {
        if let Some((_, deps)) = members.get(&n) {
            for d in deps {
                if seen.insert(d.clone()) {
                    todo.push(d.clone());
                }
            }
        }
    }
    for model in [
        "langshape-grounding",
        "langshape-grasp-score",
        "langshape-grasp-detect",
        "langshape-nn",
        "langshape-downstream",
    ] {
        assert!(
            !seen.contains(model),
            "langshape-dataset depends on {model}"
        );
    }
}

/// The end-to-end tests are modules of one binary (tests/main.rs): a file under tests/ that
/// main.rs does not name would never compile or run.
#[test]
fn every_test_file_is_a_module_of_the_test_binary() {
    let dir = repo().join("tests");
    let main = std::fs::read_to_string(dir.join("main.rs")).unwrap();
    let mut missing = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let Some(stem) = path.file_stem().and_then(|s| s.to_str()) else {
            continue;
        };
        let is_rs = path.extension().is_some_and(|e| e == "rs");
        if is_rs && stem != "main" && !main.lines().any(|l| l.trim() == format!("mod {stem};")) {
            missing.push(stem.to_string());
        }
    }
    assert!(
        missing.is_empty(),
        "tests/main.rs has no `mod` line for {missing:?}: add `mod NAME;` there"
    );
}
