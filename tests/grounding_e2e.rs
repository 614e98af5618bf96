//! End-to-end test of `langshape train-grounding` and `langshape eval` over a real build of
//! one procedural mug: training from the manifest's `[grounding]` section writes a checkpoint
//! naming the build's dataset.json, a resumed run takes exactly the steps an uninterrupted one
//! takes (Adam's moments are in the checkpoint), a changed setting or another dataset is
//! refused, and eval lays the metrics out as the paper's Table I. Needs all-MiniLM-L6-v2 (run
//! scripts/setup.sh).

// Test helpers outside #[test] functions fail loudly by design.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use crate::support;
use crate::support::{err, langshape, ok};

fn meta(model: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(model.join("checkpoint.json")).unwrap()).unwrap()
}

fn weights(model: &std::path::Path) -> Vec<u8> {
    let m = meta(model);
    std::fs::read(model.join(m["weights_file"].as_str().unwrap())).unwrap()
}

#[test]
fn train_resume_select_and_eval_on_a_one_mug_build() {
    let tmp = tempfile::tempdir().unwrap();
    // a mug's 2 parts x 2 known_all sentences give 4 examples, capped at 3 per epoch:
    // batches of 2 and 1
    let manifest = support::manifest(
        tmp.path(),
        "mug",
        &["mug"],
        1,
        "[grounding]\nmodes = [\"known_all\"]\nepochs = 1\nbatch_size = 2\nmax_examples_per_epoch = 3\n",
    );
    let build = tmp.path().join("build");
    let (b, man) = (build.to_str().unwrap(), manifest.to_str().unwrap());
    ok(&["build", man, "--out", b, "--quiet"]);
    let model = tmp.path().join("model");
    let m = model.to_str().unwrap();
    let stdout = ok(&["train-grounding", man, "--data", b, "--out", m]);
    // one object: every part-wise key is in train, so there is no validation split
    assert!(stdout.contains("no validation split"), "{stdout}");
    let first = meta(&model);
    // the fingerprint covers dataset.json's `tables` (every shard's sha256), not its manifest
    let digest = {
        use sha2::Digest;
        let dataset: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(build.join("dataset.json")).unwrap())
                .unwrap();
        let d = sha2::Sha256::digest(serde_json::to_string(&dataset["tables"]).unwrap());
        format!(
            "sha256:{}",
            d.iter().map(|b| format!("{b:02x}")).collect::<String>()
        )
    };
    assert_eq!(first["dataset_fingerprint"], digest.as_str());
    assert_eq!(
        (first["epoch"].as_u64(), first["step"].as_u64()),
        (Some(1), Some(2))
    );
    assert_eq!(first["training"]["method"], "langpartgpd");
    assert_eq!(first["training"]["modes"][0], "known_all");
    assert!(
        model
            .join(first["optimizer_file"].as_str().unwrap())
            .is_file()
    );
    assert!(model.join("best/checkpoint.json").is_file());

    // resuming to 2 epochs from the build folder (its recorded manifest) continues the run ...
    let out = langshape(&["train-grounding", b, "--out", m, "--epochs", "2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("resuming"));
    assert_eq!(meta(&model)["step"], 4);
    // ... to the same weights as 2 epochs in one go
    let straight = tmp.path().join("straight");
    ok(&[
        "train-grounding",
        man,
        "--data",
        b,
        "--out",
        straight.to_str().unwrap(),
        "--epochs",
        "2",
    ]);
    assert_eq!(weights(&model), weights(&straight));
    // at the epoch cap nothing is trained and the weights stay
    let before = weights(&model);
    ok(&["train-grounding", b, "--out", m, "--epochs", "2"]);
    assert_eq!(weights(&model), before);
    // another learning rate is another run
    let e = err(&[
        "train-grounding",
        b,
        "--out",
        m,
        "--epochs",
        "3",
        "--lr",
        "0.01",
    ]);
    assert!(e.contains("learning_rate"), "{e}");
    let e = err(&["train-grounding", b, "--out", m, "--modes", "no_such_mode"]);
    assert!(e.contains("no_such_mode"), "{e}");

    // eval: Table I rows with the four metrics, as text and JSON
    let json = tmp.path().join("eval.json");
    let text = ok(&[
        "eval",
        b,
        "--model",
        m,
        "--split",
        "train",
        "--paper",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(
        text.contains("Table I") && text.contains("LangPartGPD"),
        "{text}"
    );
    assert!(
        text.contains("(0.640)"),
        "the paper's part-wise Part avg IoU: {text}"
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let row = &r["rows"][0];
    for key in [
        "accuracy",
        "part_avg_iou",
        "object_avg_iou",
        "instance_avg_iou",
    ] {
        let v = row["metrics"][key].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&v), "{key} = {v}");
    }
    assert!(row["metrics"]["samples"].as_u64().unwrap() > 0);
    assert_eq!(row["group"], "Part-wise");
    // Table II evaluates the model per language mode; the one-mug build has them all
    let text = ok(&["eval", b, "--model", m, "--split", "train", "--table", "II"]);
    assert!(
        text.contains("part_object_fragment") && text.contains("known_all"),
        "{text}"
    );

    // a checkpoint trained on another dataset is refused
    let mut tampered = meta(&model);
    tampered["dataset_fingerprint"] = "sha256:other".into();
    std::fs::write(model.join("checkpoint.json"), tampered.to_string()).unwrap();
    let e = err(&["train-grounding", b, "--out", m, "--epochs", "3"]);
    assert!(e.contains("another --out"), "{e}");
}

#[test]
fn the_baselines_train_and_line_up_with_langpartgpd_in_table_i() {
    let tmp = tempfile::tempdir().unwrap();
    let manifest = support::manifest(
        tmp.path(),
        "mug",
        &["mug"],
        1,
        "[grounding]\nmodes = [\"known_all\"]\nepochs = 1\nbatch_size = 2\nmax_examples_per_epoch = 2\nscratch_layers = 2\n",
    );
    let build = tmp.path().join("build");
    let (b, man) = (build.to_str().unwrap(), manifest.to_str().unwrap());
    ok(&["build", man, "--out", b, "--quiet"]);
    let mut eval_args = vec!["eval".to_owned(), b.to_owned()];
    for method in ["zero", "scratch", "langpartgpd"] {
        let out = tmp.path().join(method);
        ok(&[
            "train-grounding",
            man,
            "--data",
            b,
            "--method",
            method,
            "--out",
            out.to_str().unwrap(),
        ]);
        let m = meta(&out);
        assert_eq!(m["training"]["method"], method);
        // the scratch Transformer's weights are saved with the rest and load back
        if method == "scratch" {
            assert_eq!(m["training"]["scratch"]["layers"], 2);
        }
        eval_args.extend(["--model".to_owned(), out.to_str().unwrap().to_owned()]);
    }
    eval_args.extend(["--split".to_owned(), "train".to_owned()]);
    let args: Vec<&str> = eval_args.iter().map(String::as_str).collect();
    let text = ok(&args);
    let lines: Vec<&str> = text.lines().collect();
    // the paper's row order: Zero, Scratch, LangPartGPD
    let pos = |name: &str| lines.iter().position(|l| l.contains(name)).unwrap();
    assert!(pos("Zero-grounding") < pos("Scratch-grounding"), "{text}");
    assert!(pos("Scratch-grounding") < pos("LangPartGPD"), "{text}");
    assert!(text.contains("Transformer"), "{text}");
    // a model of another method cannot resume into this folder
    let e = err(&[
        "train-grounding",
        man,
        "--data",
        b,
        "--method",
        "zero",
        "--out",
        tmp.path().join("scratch").to_str().unwrap(),
    ]);
    assert!(e.contains("`method`"), "{e}");
}

#[test]
fn a_compositional_subset_trains_on_related_data_and_fills_table_iii() {
    let tmp = tempfile::tempdir().unwrap();
    // chair is the table subset's related training data, table its test set
    let manifest = support::manifest(
        tmp.path(),
        "comp",
        &["chair", "table"],
        1,
        "[grounding]\nmodes = [\"known_all\"]\nepochs = 1\nbatch_size = 2\nmax_examples_per_epoch = 2\ncompositional = \"table\"\n",
    );
    let build = tmp.path().join("build");
    let (b, man) = (build.to_str().unwrap(), manifest.to_str().unwrap());
    ok(&["build", man, "--out", b, "--quiet"]);
    let model = tmp.path().join("model");
    let m = model.to_str().unwrap();
    ok(&["train-grounding", man, "--data", b, "--out", m]);
    assert_eq!(meta(&model)["training"]["compositional"], "table");
    let text = ok(&["eval", b, "--model", m, "--table", "III", "--paper"]);
    assert!(text.contains("Table III"), "{text}");
    assert!(text.contains("leg") && text.contains("top"), "{text}");
    assert!(text.contains("related"), "{text}");
    // Table I refuses a compositional model
    let e = err(&["eval", b, "--model", m]);
    assert!(e.contains("Table III"), "{e}");
}
