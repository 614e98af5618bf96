//! Property-based fuzzing (proptest; cargo-fuzz needs a nightly toolchain and cargo-fuzz on
//! every CI machine) of the OBJ, `.pts`, `.seg`, `_normal` txt and manifest parsers: arbitrary
//! bytes and structured mutations of valid files. A parser may reject its input, but must never
//! panic, and what it accepts must hold the invariants later stages rely on. Case counts are
//! bounded so the suite runs in seconds; `FUZZ_CASES` raises them for a longer session.

// Test helpers outside #[test] functions fail loudly by design.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};

use langshape_dataset::manifest::Manifest;
use langshape_schema::category_by_name;
use langshape_source::ReadOptions;
use langshape_source::obj::parse_obj;
use langshape_source::text::{read_local_labels, read_normal_points, read_pts};
use proptest::prelude::*;

fn config() -> ProptestConfig {
    let cases = std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(400);
    ProptestConfig {
        cases,
        // Found failures become named regression tests below, not files in the tree.
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

const OBJ: &str = "# cube\no body\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1\nvn 0 0 1\nvt 0.5 0.5\nf 1 3 4\nf 1 4 2\nf 5 6 8\nf 5 8 7\ng handle\nf 1/1/1 2/1/1 6/1/1\nf 1//1 6//1 5//1\nf 3 7 8 4\nf -8 -4 -2\nl 1 2 3\n";
const PTS: &str = "0.1 0.2 0.3\n-0.5 0.25 1e-3\n0 0 0\n0.7 -0.7 0.1\n";
const SEG: &str = "1\n2\n1\n2\n";
const NORMAL: &str =
    "0.1 0.2 0.3 0 0 1 36\n-0.5 0.25 0.001 1 0 0 37\n0 0 0 0 1 0 36\n0.7 -0.7 0.1 0 0 -1 37\n";
const MANIFEST: &str = "[build]\nname = \"f\"\nseed = 1\nshards = 2\n\n[source]\nkind = \"procedural\"\nper_category = 1\ncategories = [\"mug\", \"knife\"]\n\n[render]\n\n[grasp_sample]\ngrasps_per_part = 10\n\n[scale]\nmug = [0.08, 0.14]\n\n[grasp_label.robust]\ntrials = 0\n";

/// Tokens that break parsers: numbers at the edges of their types, separators, keywords.
const TOKENS: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "1e309",
    "-0",
    "0",
    "-1",
    "4294967296",
    "99999999999999999999",
    " ",
    "\n",
    "\r\n",
    "\t",
    "/",
    "//",
    "#",
    "f",
    "v",
    "vn",
    "vt",
    "g",
    "o",
    "l",
    "=",
    "[",
    "]",
    "\"",
    ".",
    "e",
    "\u{0}",
    "\u{feff}",
    "é",
    "[build]",
    "[source]",
    "kind",
    "seed",
    "shards",
    "true",
    "1.5",
    "[[x]]",
    "{}",
    "\\",
];

/// One edit of a valid file.
#[derive(Debug, Clone)]
enum Edit {
    Insert(usize, usize),
    Delete(usize, usize),
    Truncate(usize),
    Byte(usize, u8),
    DuplicateLine(usize),
}

fn edit_strategy() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), 0..TOKENS.len()).prop_map(|(at, t)| Edit::Insert(at, t)),
        (any::<usize>(), 1usize..16).prop_map(|(at, n)| Edit::Delete(at, n)),
        any::<usize>().prop_map(Edit::Truncate),
        (any::<usize>(), any::<u8>()).prop_map(|(at, b)| Edit::Byte(at, b)),
        any::<usize>().prop_map(Edit::DuplicateLine),
    ]
}

fn mutate(valid: &str, edits: &[Edit]) -> Vec<u8> {
    let mut b = valid.as_bytes().to_vec();
    for e in edits {
        let n = b.len().max(1);
        match *e {
            Edit::Insert(at, t) => {
                let at = at % (b.len() + 1);
                b.splice(at..at, TOKENS[t].bytes());
            }
            Edit::Delete(at, len) => {
                let at = at % n;
                let end = (at + len).min(b.len());
                if at < end {
                    b.drain(at..end);
                }
            }
            Edit::Truncate(at) => b.truncate(at % n),
            Edit::Byte(at, v) => {
                if !b.is_empty() {
                    let at = at % b.len();
                    b[at] = v;
                }
            }
            Edit::DuplicateLine(k) => {
                let lines: Vec<&[u8]> = b.split(|&c| c == b'\n').collect();
                let line = lines[k % lines.len()].to_vec();
                b.extend_from_slice(&line);
                b.push(b'\n');
            }
        }
    }
    b
}

/// Arbitrary bytes, or a valid file with 1-6 edits.
fn input(valid: &'static str) -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        1 => proptest::collection::vec(any::<u8>(), 0..300),
        4 => proptest::collection::vec(edit_strategy(), 1..6).prop_map(move |e| mutate(valid, &e)),
    ]
}

/// The text readers take paths: each case overwrites one file of a scratch folder.
struct Scratch {
    _dir: tempfile::TempDir,
    file: PathBuf,
}

fn scratch(name: &str) -> Scratch {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join(name);
    Scratch { _dir: dir, file }
}

/// What every accepted mesh must satisfy: finite vertices, indices in range, at least one
/// triangle, groups covering the faces in order; cleaning must not panic either.
fn check_obj(bytes: &[u8]) {
    let opts = ReadOptions {
        max_triangles: 10_000,
        ..ReadOptions::default()
    };
    let Ok(mut obj) = parse_obj(Path::new("fuzz.obj"), bytes, &opts) else {
        return;
    };
    let mesh = &mut obj.mesh;
    assert!(!mesh.triangles.is_empty());
    assert!(mesh.triangles.len() <= opts.max_triangles);
    for v in &mesh.vertices {
        assert!(v.iter().all(|c| c.is_finite()), "{v:?}");
    }
    for t in &mesh.triangles {
        assert!(
            t.iter().all(|&i| (i as usize) < mesh.vertices.len()),
            "{t:?}"
        );
    }
    let mut at = 0;
    for g in &obj.groups {
        assert_eq!(g.faces.start, at);
        at = g.faces.end;
    }
    assert_eq!(at, mesh.triangles.len());
    if let Ok((_, kept)) = mesh.clean() {
        assert_eq!(kept.len(), mesh.triangles.len());
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn obj_parser_never_panics_and_keeps_its_invariants(bytes in input(OBJ)) {
        check_obj(&bytes);
    }

    #[test]
    fn pts_parser_never_panics_and_returns_finite_points(bytes in input(PTS)) {
        let s = scratch("x.pts");
        std::fs::write(&s.file, &bytes).unwrap();
        if let Ok(points) = read_pts(&s.file) {
            prop_assert!(!points.is_empty());
            prop_assert!(points.iter().flatten().all(|c| c.is_finite()));
        }
    }

    #[test]
    fn seg_parser_never_panics_and_returns_labels_of_the_category(bytes in input(SEG)) {
        let s = scratch("x.seg");
        std::fs::write(&s.file, &bytes).unwrap();
        let mug = category_by_name("mug").unwrap();
        if let Ok(labels) = read_local_labels(&s.file, mug) {
            prop_assert!(!labels.is_empty());
            prop_assert!(labels.iter().all(|&l| mug.local_label(l).is_some()), "{labels:?}");
        }
    }

    #[test]
    fn normal_txt_parser_never_panics_and_returns_labels_of_the_category(bytes in input(NORMAL)) {
        let s = scratch("x.txt");
        std::fs::write(&s.file, &bytes).unwrap();
        let mug = category_by_name("mug").unwrap();
        if let Ok((points, normals, labels)) = read_normal_points(&s.file, mug) {
            prop_assert_eq!(points.len(), labels.len());
            prop_assert_eq!(normals.len(), labels.len());
            prop_assert!(labels.iter().all(|&l| mug.local_label(l).is_some()), "{labels:?}");
        }
    }

    #[test]
    fn manifest_parser_never_panics_and_accepts_only_valid_manifests(bytes in input(MANIFEST)) {
        let text = String::from_utf8_lossy(&bytes);
        if let Ok(m) = Manifest::parse(Path::new("fuzz.toml"), &text) {
            prop_assert!(m.build.shards >= 1);
            prop_assert!(!m.build.name.trim().is_empty());
            prop_assert!(!m.categories().is_empty());
            prop_assert!(m.max_triangles() >= 1);
        }
    }
}
