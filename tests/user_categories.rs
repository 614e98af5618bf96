//! A user's own objects in categories ShapeNet-part does not have: a mesh folder declares a
//! hammer and a spoon, a user corpus gives the hammer's words, `draft-corpus` has a loopback
//! LLM draft the spoon's, and the build then runs end to end with labels from 50, language in
//! every mode, sizes kept or drawn as each entry asks, a card and dataset.json that map the
//! new labels, `validate`, `preview` and the downstream training on it.

// Test helpers outside #[test] functions fail loudly by design.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use crate::support::*;

const KEY_ENV: &str = "LANGSHAPE_TEST_DRAFT_KEY";

/// A hammer (handle along z, head across its top) and a spoon (handle, flat bowl), metres.
fn write_objects(objs: &Path) {
    std::fs::create_dir_all(objs).unwrap();
    let hammer = |len: f64| {
        format!(
            "g handle\n{}g head\n{}",
            obj_box([-0.012, -0.01, 0.0], [0.012, 0.01, len], 1),
            obj_box([-0.06, -0.015, len], [0.06, 0.015, len + 0.035], 9)
        )
    };
    let spoon = |k: f64| {
        format!(
            "g handle\n{}g bowl\n{}",
            obj_box(
                [-0.008 * k, -0.004 * k, 0.0],
                [0.008 * k, 0.004 * k, 0.13 * k],
                1
            ),
            obj_box(
                [-0.022 * k, -0.01 * k, 0.13 * k],
                [0.022 * k, 0.01 * k, 0.19 * k],
                9
            )
        )
    };
    std::fs::write(objs.join("hammer_a.obj"), hammer(0.26)).unwrap();
    std::fs::write(objs.join("hammer_b.obj"), hammer(0.30)).unwrap();
    std::fs::write(objs.join("spoon_a.obj"), spoon(1.0)).unwrap();
    // The same spoon in millimetres.
    std::fs::write(objs.join("spoon_b.obj"), spoon(1000.0)).unwrap();
    std::fs::write(
        objs.join("parts.toml"),
        "[categories.hammer]\nparts = [\"head\", \"handle\"]\nsize_m = [0.25, 0.35]\nmass_kg = [0.4, 0.7]\n\
         [categories.spoon]\nparts = [\"bowl\", \"handle\"]\nmass_kg = [0.02, 0.06]\n\
         [objects.hammer_a]\ncategory = \"hammer\"\n\
         [objects.hammer_b]\ncategory = \"hammer\"\nsize = \"native\"\nmass_kg = 0.665\n\
         [objects.spoon_a]\ncategory = \"spoon\"\nsize = \"native\"\n\
         [objects.spoon_b]\ncategory = \"spoon\"\nscale = 0.001\n",
    )
    .unwrap();
}

/// The hammer's words, written by hand as a user would.
fn write_hammer_corpus(dir: &Path) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(
        dir.join("categories.toml"),
        "[[category]]\nname = \"hammer\"\nsynonyms = [\"mallet\"]\nhyponyms = [\"claw hammer\", \"sledgehammer\"]\none_best_part = \"handle\"\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("affordances.toml"),
        "[[entry]]\ncategory = \"hammer\"\npart = \"head\"\nsynonyms = [\"striking face\"]\n\
         affordances = [\"check it for chips\", \"wipe the dust off it\"]\n\
         intentions = [\"I want to see if it is worn\", \"I need to clean it before storing it\"]\n\
         [[entry]]\ncategory = \"hammer\"\npart = \"handle\"\nsynonyms = [\"grip\"]\n\
         affordances = [\"drive a nail into the wall\", \"pull out a bent nail\"]\n\
         intentions = [\"I need to hang a picture\", \"I want to fix the loose fence\"]\n",
    )
    .unwrap();
}

/// Answers draft prompts as a model would, with one phrase that breaks the rules (it names
/// the object) for the checks to drop.
fn drafting_server() -> String {
    let (url, _) = fake_llm_server(|req| {
        let user = req.payload["messages"][1]["content"]
            .as_str()
            .unwrap()
            .to_string();
        let answer = if user.contains("Object category: \"spoon\"") {
            serde_json::json!({"synonyms": ["teaspoon"], "hyponyms": ["soup spoon", "wooden spoon"], "one_best_part": "handle"})
        } else {
            serde_json::json!({
                "synonyms": [],
                "many": false,
                "affordances": ["To scoop up some soup.", "stir the spoon in the pot", "taste the sauce"],
                "intentions": ["I want to taste the sauce", "I need to stir my tea", "serve the rice"],
            })
        };
        LlmReply::answer(&answer.to_string())
    });
    url
}

fn run_with_key(args: &[&str]) -> std::process::Output {
    std::process::Command::new(BIN)
        .args(args)
        .env(KEY_ENV, "sk-draft-test-never-written")
        .env_remove("RUST_LOG")
        .output()
        .unwrap()
}

#[test]
fn declared_categories_build_end_to_end_with_words_in_every_mode() {
    let tmp = tempfile::tempdir().unwrap();
    write_objects(&tmp.path().join("objs"));
    write_hammer_corpus(&tmp.path().join("words"));
    let url = drafting_server();
    let m = tmp.path().join("tools.toml");
    std::fs::write(
        &m,
        format!(
            "[build]\nname = \"tools\"\nseed = 5\nshards = 2\n[source]\nkind = \"mesh-folder\"\nroot = \"objs\"\n\
             [grasp_sample]\ngrasps_per_part = 6\n\
             [language]\ncorpus = \"words\"\n\
             [language.llm]\nbase_url = \"{url}\"\nmodel = \"draft-model\"\napi_key_env = \"{KEY_ENV}\"\nrewrite = false\njudge = false\n\
             [grounding]\nepochs = 1\nbatch_size = 2\nmax_examples_per_epoch = 4\n"
        ),
    )
    .unwrap();
    let (man, out) = (m.to_str().unwrap(), tmp.path().join("out"));
    let o = out.to_str().unwrap();

    // Without the spoon's words the build stops before any work, naming what is missing.
    let e = err(&["build", man, "--out", o, "--quiet"]);
    assert!(
        e.contains("category `spoon`") && e.contains("draft-corpus"),
        "{e}"
    );
    assert!(!out.join("objects").exists(), "nothing was built");

    // The LLM drafts them into the user corpus; the rule-breaking phrases are dropped.
    let r = run_with_key(&["draft-corpus", man]);
    let said = stdout_and_stderr(&r);
    assert!(r.status.success(), "{said}");
    assert!(said.contains("3 entries were missing; 3 drafted"), "{said}");
    let drafted = std::fs::read_to_string(tmp.path().join("words/affordances.toml")).unwrap();
    assert!(
        drafted.contains("Drafted by the LLM `draft-model`"),
        "{drafted}"
    );
    assert!(drafted.contains("\"scoop up some soup\""), "{drafted}");
    assert!(
        !drafted.contains("stir the spoon"),
        "names the object: {drafted}"
    );
    assert!(
        !drafted.contains("serve the rice"),
        "not an `I` clause: {drafted}"
    );
    assert!(
        files_containing(tmp.path(), "sk-draft-test-never-written").is_empty(),
        "the key is never written"
    );
    // A second run has nothing left to draft.
    let again = run_with_key(&["draft-corpus", man]);
    assert!(stdout_and_stderr(&again).contains("nothing to draft"));

    let r = run_with_key(&["build", man, "--out", o, "--quiet"]);
    assert!(r.status.success(), "{}", stdout_and_stderr(&r));
    check_tables(&out);
    check_published(&out);
    ok(&["validate", o]);
    let png = tmp.path().join("hammer.png");
    ok(&[
        "preview",
        o,
        "--object",
        "hammer/hammer_a",
        "--view",
        "1",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    let models = tmp.path().join("models");
    let mo = models.to_str().unwrap();
    ok(&["train-grounding", man, "--data", o, "--out", mo]);
    ok(&[
        "train-grounding",
        man,
        "--data",
        o,
        "--out",
        tmp.path().join("zero").to_str().unwrap(),
        "--method",
        "zero",
    ]);
}

/// Labels from 50 by category name, sizes as each entry asked, every mode for every part.
/// A user corpus that breaks the rules three times (an upper-case synonym, a badly spaced
/// part word, an affordance that names the object) is reported whole by one build, each
/// violation with its file, entry and word, beside the spoon it lacks; nothing is built.
#[test]
fn every_violation_of_a_user_corpus_is_reported_by_one_build() {
    let tmp = tempfile::tempdir().unwrap();
    write_objects(&tmp.path().join("objs"));
    let words = tmp.path().join("words");
    write_hammer_corpus(&words);
    for (file, from, to) in [
        ("categories.toml", "\"mallet\"", "\"Mallet\""),
        (
            "affordances.toml",
            "\"striking face\"",
            "\"striking  face\"",
        ),
        (
            "affordances.toml",
            "\"pull out a bent nail\"",
            "\"pull the hammer out of the toolbox\"",
        ),
    ] {
        let path = words.join(file);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains(from), "{from}");
        std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    }
    let m = tmp.path().join("tools.toml");
    std::fs::write(
        &m,
        "[build]\nname = \"tools\"\nseed = 5\nshards = 2\n[source]\nkind = \"mesh-folder\"\nroot = \"objs\"\n\
         [language]\ncorpus = \"words\"\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    let e = err(&[
        "build",
        m.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let (cats, affs) = (
        words.join("categories.toml").display().to_string(),
        words.join("affordances.toml").display().to_string(),
    );
    for want in [
        format!("{cats}: category `hammer`: word `Mallet` must be lower case"),
        format!("{affs}: entry (hammer, head): word `striking  face` is empty or badly spaced"),
        format!(
            "{affs}: entry (hammer, handle): `pull the hammer out of the toolbox` names `hammer`"
        ),
        "category `spoon`: is missing".to_string(),
    ] {
        assert!(e.contains(&want), "{want}\nnot in:\n{e}");
    }
    assert!(e.contains("the corpus breaks its rules in "), "{e}");
    assert!(!out.join("objects").exists(), "nothing was built");
}

fn check_tables(out: &Path) {
    let objects = read_rows(out, "objects", langshape_schema::tables::objects_from_batch);
    let by_id: BTreeMap<&str, &langshape_schema::ObjectRecord> =
        objects.iter().map(|o| (o.object_id.as_str(), o)).collect();
    let ids: Vec<&str> = by_id.keys().copied().collect();
    assert_eq!(
        ids,
        [
            "hammer/hammer_a",
            "hammer/hammer_b",
            "spoon/spoon_a",
            "spoon/spoon_b"
        ]
    );
    for o in &objects {
        let labels: Vec<(u8, &str)> = o
            .parts
            .iter()
            .map(|p| (p.part_label, p.part_name.as_str()))
            .collect();
        let want: &[(u8, &str)] = if o.category == "hammer" {
            &[(50, "head"), (51, "handle")]
        } else {
            &[(52, "bowl"), (53, "handle")]
        };
        assert_eq!(labels, want, "{}", o.object_id);
        let longest_m = (0..3)
            .map(|k| o.bbox_max_m[k] - o.bbox_min_m[k])
            .fold(0.0f64, f64::max);
        match o.object_id.as_str() {
            "hammer/hammer_a" => {
                assert_eq!(o.scale_source, "category_range");
                assert!((0.25..=0.35).contains(&longest_m), "{longest_m}");
                // The mass sits at the size's quantile of its range.
                let u = (longest_m - 0.25) / 0.10;
                assert!((o.mass_kg - (0.4 + 0.3 * u)).abs() < 1e-9, "{}", o.mass_kg);
                assert_eq!(o.mass_source, "category_range");
            }
            "hammer/hammer_b" | "spoon/spoon_a" => {
                assert_eq!((o.scale_source.as_str(), o.scale), ("native", 1.0));
                let given = o.object_id == "hammer/hammer_b";
                assert_eq!(
                    o.mass_source,
                    if given { "given" } else { "category_range" }
                );
                if given {
                    assert_eq!(o.mass_kg, 0.665);
                } else {
                    assert!((0.02..=0.06).contains(&o.mass_kg), "{}", o.mass_kg);
                }
            }
            _ => {
                assert_eq!((o.scale_source.as_str(), o.scale), ("given", 0.001));
                assert!((longest_m - 0.19).abs() < 1e-6, "{longest_m}");
            }
        }
    }
    let language = read_rows(
        out,
        "language",
        langshape_schema::language::language_from_batch,
    );
    let mut modes: BTreeMap<(String, u8), BTreeSet<String>> = BTreeMap::new();
    for r in &language {
        modes
            .entry((r.object_id.clone(), r.part_label))
            .or_default()
            .insert(r.mode.clone());
    }
    assert_eq!(modes.len(), 8, "every (object, part) has sentences");
    for ((id, label), m) in &modes {
        // Both declare the handle as the part a person grasps them by: only it has
        // one_best_part sentences.
        let best = *label == 51 || *label == 53;
        assert_eq!(m.len(), if best { 7 } else { 6 }, "{id} {label}: {m:?}");
        assert_eq!(m.contains("one_best_part"), best, "{id} {label}: {m:?}");
    }
    assert!(language.iter().any(|r| r.text.contains("soup")));
    let clouds = read_rows(out, "clouds", langshape_schema::tables::clouds_from_batch);
    assert!(
        clouds
            .iter()
            .all(|c| c.labels.iter().all(|l| (50..=53).contains(l))),
        "every point carries a declared label"
    );
    let splits = read_rows(out, "splits", langshape_schema::splits::splits_from_batch);
    assert_eq!(splits.len(), 8, "one split row per (object, part)");
}

/// dataset.json and the card map every new label to its name.
fn check_published(out: &Path) {
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("dataset.json")).unwrap()).unwrap();
    let cats = doc["categories"].as_array().unwrap();
    assert_eq!(cats.len(), 18);
    let spoon = cats.iter().find(|c| c["name"] == "spoon").unwrap();
    assert_eq!(spoon["declared"], true);
    assert_eq!(
        spoon["labels"][0],
        serde_json::json!({"label": 52, "part": "bowl"})
    );
    let mug = cats.iter().find(|c| c["name"] == "mug").unwrap();
    assert_eq!(mug["declared"], false);
    let card = std::fs::read_to_string(out.join("README.md")).unwrap();
    assert!(
        card.contains("| hammer | `hammer` | 50 head, 51 handle |"),
        "{card}"
    );
}
