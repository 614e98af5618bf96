//! The bad-input corpus: malformed copies of generated ShapeNet objects (and a mesh folder),
//! built in one run each. Every bad object is quarantined with an error naming its file and
//! the problem, cleanable meshes are cleaned and built, every good object is fully built, and
//! nothing panics. Bad manifests are rejected before any work starts, naming the key.

// Test helpers outside #[test] functions fail loudly by design.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use crate::support::*;

use std::io::Write;
use std::path::Path;
use std::process::Command;

const MUG: &str = "03797390";
const KNIFE: &str = "03624134";

fn ids(src: &Path, synset: &str) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(src.join("core").join(synset))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn edit(path: &Path, f: impl FnOnce(String) -> String) {
    let text = std::fs::read_to_string(path).unwrap();
    std::fs::write(path, f(text)).unwrap();
}

fn append(path: &Path, text: &str) {
    std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .unwrap()
        .write_all(text.as_bytes())
        .unwrap();
}

/// What a bad object must produce: its quarantine entry's path contains `file`, and its
/// reason (lower-cased) contains one of `problem`.
struct Case {
    what: &'static str,
    object_id: String,
    file: String,
    problem: &'static [&'static str],
}

#[test]
fn bad_input_corpus_quarantines_each_bad_object_naming_file_and_problem_and_builds_the_rest() {
    let tmp = tempfile::tempdir().unwrap();
    let src = tmp.path().join("src");
    let g = langshape(&[
        "source",
        "generate",
        "--out",
        src.to_str().unwrap(),
        "--per-category",
        "7",
        "--seed",
        "8",
        "--categories",
        "mug,knife",
    ]);
    assert!(g.status.success(), "{}", String::from_utf8_lossy(&g.stderr));
    let (m, k) = (ids(&src, MUG), ids(&src, KNIFE));
    let obj =
        |syn: &str, id: &str| src.join(format!("core/{syn}/{id}/models/model_normalized.obj"));
    let pts = |syn: &str, id: &str| src.join(format!("part/{syn}/points/{id}.pts"));
    let seg = |syn: &str, id: &str| src.join(format!("part/{syn}/points_label/{id}.seg"));
    let gt = |syn: &str, id: &str| src.join(format!("gt/{syn}/{id}.faces"));
    let mut cases: Vec<Case> = Vec::new();
    let mut case = |what, syn: &str, id: &str, file: &Path, problem| {
        cases.push(Case {
            what,
            object_id: format!("{syn}/{id}"),
            file: file.strip_prefix(&src).unwrap().display().to_string(),
            problem,
        })
    };

    // Mesh problems.
    edit(&obj(MUG, &m[0]), |t| {
        let cut = t.rfind("\nf ").unwrap() + 5;
        t[..cut].to_string()
    });
    case(
        "truncated OBJ",
        MUG,
        &m[0],
        &obj(MUG, &m[0]),
        &["truncated"],
    );
    edit(&obj(MUG, &m[1]), |t| {
        t.replacen("\nv ", "\nv nan 0 0\nv ", 1)
    });
    case(
        "NaN vertex",
        MUG,
        &m[1],
        &obj(MUG, &m[1]),
        &["finite", "nan"],
    );
    edit(&obj(MUG, &m[2]), |t| {
        t.replacen("\nv ", "\nv 0 inf 0\nv ", 1)
    });
    case(
        "infinite vertex",
        MUG,
        &m[2],
        &obj(MUG, &m[2]),
        &["finite", "inf"],
    );
    append(&obj(MUG, &m[3]), "f 1 2 987654\n");
    case(
        "face indexing a missing vertex",
        MUG,
        &m[3],
        &obj(MUG, &m[3]),
        &["vert", "index"],
    );
    edit(&obj(MUG, &m[4]), |t| {
        t.lines()
            .filter(|l| !l.starts_with("f "))
            .map(|l| format!("{l}\n"))
            .collect()
    });
    case(
        "mesh with no triangles",
        MUG,
        &m[4],
        &obj(MUG, &m[4]),
        &["no triangles"],
    );
    {
        // A million triangles over a 1001 x 501 vertex grid; the manifest limit is 200,000.
        let mut s = String::with_capacity(40 << 20);
        let (nx, ny) = (1001usize, 501usize);
        for j in 0..ny {
            for i in 0..nx {
                s += &format!("v {} {} 0\n", i as f64 * 1e-3, j as f64 * 1e-3);
            }
        }
        for j in 0..ny - 1 {
            for i in 0..nx - 1 {
                let a = j * nx + i + 1;
                s += &format!(
                    "f {a} {} {}\nf {a} {} {}\n",
                    a + 1,
                    a + nx + 1,
                    a + nx + 1,
                    a + nx
                );
            }
        }
        std::fs::write(obj(MUG, &m[5]), s).unwrap();
    }
    case(
        "a million triangles",
        MUG,
        &m[5],
        &obj(MUG, &m[5]),
        &["above the limit"],
    );

    // Annotation problems.
    edit(&seg(KNIFE, &k[0]), |t| {
        let mut l: Vec<&str> = t.lines().collect();
        l.truncate(l.len() - 3);
        l.join("\n") + "\n"
    });
    case(
        ".pts/.seg of different lengths",
        KNIFE,
        &k[0],
        &seg(KNIFE, &k[0]),
        &["labels for"],
    );
    edit(&seg(KNIFE, &k[1]), |t| {
        let mut l: Vec<&str> = t.lines().collect();
        l[0] = "7";
        l.join("\n") + "\n"
    });
    case(
        "label outside the category's range",
        KNIFE,
        &k[1],
        &seg(KNIFE, &k[1]),
        &["outside"],
    );
    std::fs::remove_file(seg(KNIFE, &k[2])).unwrap();
    case(
        "missing label file",
        KNIFE,
        &k[2],
        &seg(KNIFE, &k[2]),
        &["does not exist", "missing"],
    );
    std::fs::remove_file(obj(KNIFE, &k[3])).unwrap();
    case(
        "missing OBJ",
        KNIFE,
        &k[3],
        &obj(KNIFE, &k[3]),
        &["does not exist", "missing"],
    );
    edit(&pts(KNIFE, &k[4]), |t| {
        t.replacen('\n', "\n0.1 0.2 zz\n", 1)
    });
    edit(&seg(KNIFE, &k[4]), |t| format!("1\n{t}"));
    case(
        "garbage in a .pts line",
        KNIFE,
        &k[4],
        &pts(KNIFE, &k[4]),
        &["not a number"],
    );
    edit(&pts(KNIFE, &k[5]), |t| t.replacen('\n', "\nnan 0 0\n", 1));
    edit(&seg(KNIFE, &k[5]), |t| format!("1\n{t}"));
    case(
        "NaN annotation point",
        KNIFE,
        &k[5],
        &pts(KNIFE, &k[5]),
        &["finite"],
    );

    // An unreadable file: permissions do not bite for root, so only tested as a normal user.
    let root = Command::new("id").arg("-u").output().unwrap().stdout == b"0\n";
    if root {
        eprintln!(
            "unreadable-file case skipped: running as root, where chmod 000 does not deny reads"
        );
    } else {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(pts(KNIFE, &k[6]), std::fs::Permissions::from_mode(0o000))
            .unwrap();
        case(
            "unreadable .pts",
            KNIFE,
            &k[6],
            &pts(KNIFE, &k[6]),
            &["permission denied"],
        );
    }

    // Scan-level problems: an unknown synset, a model id escaping the output folder.
    edit(&src.join("part/synsetoffset2category.txt"), |t| {
        t + "Spoon\t09999999\n"
    });
    std::fs::create_dir_all(src.join("part/09999999/points")).unwrap();
    std::fs::write(src.join("part/09999999/points/spoon1.pts"), "0 0 0\n").unwrap();
    let escape = "..escape";
    std::fs::write(pts(KNIFE, escape), "0 0 0\n").unwrap();
    std::fs::write(seg(KNIFE, escape), "1\n").unwrap();

    // Cleaned, not quarantined: a zero-area face and a duplicate face (with ground-truth
    // labels for the two extra faces so only the cleaning is exercised).
    let first_face = std::fs::read_to_string(obj(MUG, &m[6]))
        .unwrap()
        .lines()
        .find(|l| l.starts_with("f "))
        .unwrap()
        .to_string();
    append(&obj(MUG, &m[6]), &format!("f 1 1 2\n{first_face}\n"));
    let first_gt = std::fs::read_to_string(gt(MUG, &m[6]))
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .to_string();
    append(&gt(MUG, &m[6]), &format!("{first_gt}\n{first_gt}\n"));
    // An empty part: no annotation point is labelled as the knife's second part.
    edit(&seg(KNIFE, &k[6]), |t| t.lines().map(|_| "1\n").collect());

    let manifest = tmp.path().join("corpus.toml");
    std::fs::write(
        &manifest,
        "[build]\nname = \"corpus\"\nseed = 3\nshards = 2\n[source]\nkind = \"shapenet\"\ncore_root = \"src/core\"\npart_root = \"src/part\"\nmax_triangles = 200000\n[grasp_sample]\ngrasps_per_part = 8\n[grasp_label.robust]\ntrials = 0\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    build_ok(&manifest, &out);
    let q = quarantine_lines(&out);
    for c in &cases {
        let e = q
            .iter()
            .find(|l| l["object_id"] == c.object_id.as_str())
            .unwrap_or_else(|| panic!("{}: {} not quarantined: {q:#?}", c.what, c.object_id));
        let (path, reason) = (e["path"].as_str().unwrap(), e["reason"].as_str().unwrap());
        assert!(
            path.contains(&c.file) || reason.contains(&c.file),
            "{}: the entry does not name {}: {e}",
            c.what,
            c.file
        );
        let low = reason.to_lowercase();
        assert!(
            c.problem.iter().any(|p| low.contains(p)),
            "{}: the reason does not say {:?}: {e}",
            c.what,
            c.problem
        );
    }
    let named = |needle: &str, problem: &str| {
        assert!(
            q.iter().any(|l| l.to_string().contains(needle)
                && l["reason"].as_str().unwrap().contains(problem)),
            "{needle} ({problem}) is not in the quarantine report: {q:#?}"
        );
    };
    named("09999999", "not one of the 16");
    named(escape, "not a plain name");

    // Every other object is fully built: the cleaned mug and the knife with an empty part too.
    let built = objects_built_sorted(&out);
    let built_ids: Vec<&str> = built.iter().map(|o| o.object_id.as_str()).collect();
    let mut expected: Vec<String> = vec![format!("{MUG}/{}", m[6])];
    if root {
        expected.push(format!("{KNIFE}/{}", k[6]));
    }
    expected.sort();
    assert_eq!(built_ids, expected, "{q:#?}");
    let cleaned = built
        .iter()
        .find(|o| o.object_id == format!("{MUG}/{}", m[6]))
        .unwrap();
    assert_eq!(
        (
            cleaned.degenerate_faces_removed,
            cleaned.duplicate_faces_removed
        ),
        (1, 1),
        "{cleaned:?}"
    );
    if let Some(one_part) = built
        .iter()
        .find(|o| o.object_id == format!("{KNIFE}/{}", k[6]))
    {
        // The annotation's empty part gets no face: the object is built with the other part.
        let labels: Vec<u8> = one_part.parts.iter().map(|p| p.part_label).collect();
        assert_eq!(labels, vec![22], "{one_part:?}");
    }
    let ds: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("dataset.json")).unwrap()).unwrap();
    assert_eq!(ds["tables"]["clouds"]["rows"], 13 * expected.len() as u64);
    for table in ["mesh_labels", "grasp_parts", "language"] {
        assert!(
            ds["tables"][table]["rows"].as_u64().unwrap() > 0,
            "{table}: {ds}"
        );
    }
    eprintln!(
        "bad-input corpus: {} malformed objects quarantined (+ unknown synset, escaping id), {} built",
        cases.len(),
        expected.len()
    );
}

/// Duplicate ids and an id trying to escape the output folder in a mesh folder: both files of
/// a duplicate and the escaping file are left out naming the file; the good box builds.
#[test]
fn mesh_folder_duplicate_and_escaping_ids_are_quarantined_and_the_rest_builds() {
    let tmp = tempfile::tempdir().unwrap();
    let objs = tmp.path().join("objs");
    std::fs::create_dir_all(&objs).unwrap();
    let cube = "o body\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1\nf 1 3 4\nf 1 4 2\nf 5 6 8\nf 5 8 7\nf 1 2 6\nf 1 6 5\nf 3 7 8\nf 3 8 4\nf 1 5 7\nf 1 7 3\nf 2 4 8\nf 2 8 6\n";
    for name in ["good.obj", "dup.obj", "dup.OBJ", "..escape.obj"] {
        std::fs::write(objs.join(name), cube).unwrap();
    }
    std::fs::write(objs.join("parts.toml"), "[default]\ncategory = \"mug\"\n").unwrap();
    let m = tmp.path().join("folder.toml");
    std::fs::write(
        &m,
        "[build]\nname = \"folder\"\nseed = 1\nshards = 1\n[source]\nkind = \"mesh-folder\"\nroot = \"objs\"\n[grasp_sample]\ngrasps_per_part = 4\n[grasp_label.robust]\ntrials = 0\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    build_ok(&m, &out);
    let q = quarantine_lines(&out);
    for (file, problem) in [
        ("dup.obj", "also given by"),
        ("dup.OBJ", "also given by"),
        ("..escape.obj", "not a plain name"),
    ] {
        assert!(
            q.iter().any(|l| l["path"].as_str().unwrap().ends_with(file)
                && l["reason"].as_str().unwrap().contains(problem)),
            "{file}: {q:#?}"
        );
    }
    let built = objects_built_sorted(&out);
    assert_eq!(built.len(), 1);
    assert!(
        built[0].object_id.ends_with("/good"),
        "{:?}",
        built[0].object_id
    );
    // Nothing was written outside the output folder.
    assert!(!tmp.path().join("escape").exists());
}

/// Manifests with an unknown key, a wrong type or an impossible value are rejected before any
/// work starts, each naming the key.
#[test]
fn bad_manifests_are_rejected_before_any_work_naming_the_key() {
    let tmp = tempfile::tempdir().unwrap();
    let base = "[build]\nname = \"m\"\nseed = 1\nshards = 2\n[source]\nkind = \"procedural\"\ncategories = [\"mug\"]\n";
    let cases: &[(&str, String, &str)] = &[
        (
            "unknown key",
            base.replace("seed = 1", "seed = 1\nshard = 3"),
            "shard",
        ),
        (
            "unknown key in a stage",
            format!("{base}[render]\nviews_per_placment = 2\n"),
            "views_per_placment",
        ),
        (
            "wrong type",
            base.replace("shards = 2", "shards = \"two\""),
            "shards",
        ),
        (
            "wrong type inside [source] (regression: the error named only the section)",
            base.replace("[\"mug\"]", "[3]"),
            "source.categories",
        ),
        (
            "unknown key inside [source]",
            format!("{base}per_categroy = 2\n"),
            "source.per_categroy",
        ),
        (
            "impossible value",
            base.replace("shards = 2", "shards = 0"),
            "build.shards",
        ),
        (
            "impossible limit",
            format!("{base}max_triangles = 0\n"),
            "source.max_triangles",
        ),
        (
            "impossible range",
            format!("{base}[scale]\nmug = [0.3, 0.1]\n"),
            "scale.mug",
        ),
        (
            "unknown category",
            base.replace("\"mug\"", "\"mugg\""),
            "mugg",
        ),
    ];
    for (what, text, key) in cases {
        let m = tmp.path().join("m.toml");
        std::fs::write(&m, text).unwrap();
        let out = tmp.path().join("out");
        let r = langshape(&["build", m.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{what}: accepted");
        assert!(!err.contains("panicked"), "{what}: {err}");
        assert!(
            err.contains(key),
            "{what}: the error does not name `{key}`: {err}"
        );
        assert!(!out.exists(), "{what}: work started before validation");
    }
}

/// Paths are confined to their roots: a model id with `../` or an absolute path never becomes
/// a path (the check every reader and the tree writer use).
/// An enumerated flag takes only its listed values: clap rejects any other before the command
/// runs (nothing needs to exist), naming the value and the flag and listing the possible
/// values; `--help` lists them with what each means. The older spellings still parse.
#[test]
fn bad_enumerated_flag_values_are_rejected_listing_the_possible_values() {
    let cases: &[(&[&str], &str, &str)] = &[
        (
            &["train-grounding", "nowhere", "--method", "scrach"],
            "'scrach' for '--method <METHOD>'",
            "[possible values: langpartgpd, scratch, zero]",
        ),
        (
            &["train-grounding", "nowhere", "--split-mode", "partwise"],
            "'partwise' for '--split-mode <SPLIT_MODE>'",
            "[possible values: part_wise, object_wise]",
        ),
        (
            &["train-grounding", "nowhere", "--modes", "known_all,all"],
            "'all' for '--modes <MODES>'",
            "one_best_part]",
        ),
        (
            &["train-scorer", "nowhere", "--encoder", "pointnet2"],
            "'pointnet2' for '--encoder <ENCODER>'",
            "[possible values: pointnet, pointnet++]",
        ),
        (
            &["eval", "nowhere", "--model", "m", "--table", "IV"],
            "'IV' for '--table <TABLE>'",
            "[possible values: I, II, III]",
        ),
        (
            &[
                "eval-scorer",
                "nowhere",
                "--model",
                "m",
                "--split",
                "testing",
            ],
            "'testing' for '--split <SPLIT>'",
            "[possible values: train, val, test]",
        ),
        (
            &["benchmark-grasping", "nowhere", "--observation", "merged"],
            "'merged' for '--observation <OBSERVATION>'",
            "[possible values: partial, placement, full]",
        ),
        (
            &["grasp", "--cloud", "c.ply", "--sampler", "gpd"],
            "'gpd' for '--sampler <SAMPLER>'",
            "[possible values: closing_region, antipodal]",
        ),
        (
            &[
                "preview",
                "nowhere",
                "--object",
                "mug",
                "--out",
                "x.png",
                "--colour-by",
                "red",
            ],
            "'red' for '--colour-by <COLOUR_BY>'",
            "[possible values: outcome, robust]",
        ),
        (
            &[
                "source",
                "generate",
                "--out",
                "x",
                "--categories",
                "mug,spoon",
            ],
            "'spoon' for '--categories <CATEGORIES>'",
            "mug",
        ),
    ];
    for (args, value, listed) in cases {
        let out = langshape(args);
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {e}");
        assert!(
            e.contains(&format!("invalid value {value}")),
            "{args:?}: {e}"
        );
        assert!(e.contains(listed), "{args:?}: {e}");
    }
    // Every spelling the hand parsing took still gets past clap (and fails later, on the
    // missing build folder, not on the value).
    for args in [
        &["eval", "nowhere", "--model", "m", "--table", "2"][..],
        &["train-scorer", "nowhere", "--encoder", "pointnet_plus_plus"],
        &[
            "train-grounding",
            "nowhere",
            "--compositional",
            "mug",
            "--compositional-train",
            "non_related",
        ],
    ] {
        let e = err(args);
        assert!(!e.contains("invalid value"), "{args:?}: {e}");
    }
    let help = ok(&["train-grounding", "--help"]);
    assert_eq!(
        help.matches("language grounding model").count(),
        1,
        "one description: {help}"
    );
    for listed in [
        "Possible values:",
        "- scratch:",
        "- object_wise:",
        "- one_best_part:",
    ] {
        assert!(help.contains(listed), "{listed}: {help}");
    }
}

#[test]
fn model_ids_with_parent_or_absolute_paths_are_rejected() {
    for bad in [
        "../x",
        "a/../../b",
        "/etc/passwd",
        "..",
        "a\\..\\b",
        ".hidden",
        "x\n",
    ] {
        assert!(langshape_source::check_model_id(bad).is_err(), "{bad:?}");
    }
    assert!(langshape_source::check_model_id("1a2b3c").is_ok());
}

/// The `objects` rows of a build, by object id.
fn objects_built_sorted(out: &Path) -> Vec<langshape_schema::ObjectRecord> {
    let mut rows = read_rows(out, "objects", langshape_schema::tables::objects_from_batch);
    rows.sort_by(|a, b| a.object_id.cmp(&b.object_id));
    rows
}
