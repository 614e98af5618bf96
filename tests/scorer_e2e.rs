//! End-to-end test of `langshape train-scorer` and `langshape eval-scorer` over a real build
//! of one procedural mug: one capped epoch writes a checkpoint naming the build's
//! dataset.json, a second run resumes instead of starting over (and a finished one trains
//! nothing), the JSON report carries the metrics, and the library's `load_scorer` scores the
//! dataset's own grasps on a partial view identically twice; detected examples (the
//! detector's candidates tried in MuJoCo) train to the same bytes twice, a resume with other
//! detector settings is refused and a finished run reports without detecting its train
//! split again; another dataset is refused.

// Test helpers outside #[test] functions fail loudly by design.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use crate::support::{build_ok, langshape, manifest, ok, read_rows, stdout_and_stderr};
use langshape_geometry::pose_from_row_major;
use langshape_schema::CloudKind;

#[test]
fn train_resume_eval_and_score_on_a_one_mug_build() {
    let tmp = tempfile::tempdir().unwrap();
    // An empty [grasp_sample]: the default 60 grasps per part, more than the 40 examples an
    // epoch takes below.
    let m = manifest(tmp.path(), "mug", &["mug"], 1, "[grasp_sample]\n");
    let build = tmp.path().join("build");
    build_ok(&m, &build);
    let model = tmp.path().join("scorer");
    let report = tmp.path().join("report.json");
    let (b, md, rp) = (
        build.to_str().unwrap(),
        model.to_str().unwrap(),
        report.to_str().unwrap(),
    );
    // 40 examples per epoch in batches of 16: 3 steps per epoch
    let args = |epochs: &'static str| {
        vec![
            "train-scorer",
            b,
            "--out",
            md,
            "--epochs",
            epochs,
            "--batch-size",
            "16",
            "--max-examples",
            "40",
            "--num-points",
            "64",
            "--json",
            rp,
        ]
    };
    let stdout = ok(&args("1"));
    // one object: every part-wise key is train, so the metrics are the train split's
    assert!(stdout.contains("train split: examples"), "{stdout}");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(model.join("checkpoint.json")).unwrap())
            .unwrap();
    let digest = {
        use sha2::Digest;
        // the fingerprint covers dataset.json's `tables` (every shard's sha256)
        let dataset: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(build.join("dataset.json")).unwrap())
                .unwrap();
        let d = sha2::Sha256::digest(serde_json::to_string(&dataset["tables"]).unwrap());
        format!(
            "sha256:{}",
            d.iter().map(|b| format!("{b:02x}")).collect::<String>()
        )
    };
    assert_eq!(meta["model"], "langshape-grasp-scorer");
    assert_eq!(meta["dataset_fingerprint"], digest.as_str());
    assert_eq!(
        (meta["epoch"].as_u64(), meta["step"].as_u64()),
        (Some(1), Some(3))
    );
    assert_eq!(meta["config"]["num_points"], 64);
    let step_file = |m: &serde_json::Value, key: &str| model.join(m[key].as_str().unwrap());
    assert!(step_file(&meta, "weights_file").is_file());
    assert!(step_file(&meta, "optimizer_file").is_file());
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["evaluated_on"], "train");
    assert_eq!(r["dataset_fingerprint"], digest.as_str());
    // no val split to select by: the latest epoch is `best/`, and the report is of it
    assert_eq!(r["best_epoch"], 1);
    let best_meta = |m: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(m.join("best/checkpoint.json")).unwrap())
            .unwrap()
    };
    assert_eq!(best_meta(&model)["epoch"], 1);
    let examples = r["metrics"]["examples"].as_u64().unwrap();
    assert!(
        examples > 40,
        "the mug has more labelled grasps than the cap: {r}"
    );
    assert!(r["train_examples_per_s"].as_f64().unwrap() > 0.0);
    let acc = r["metrics"]["accuracy"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&acc));

    // resume: epoch 2 only, so 3 more steps, not 6
    let out = langshape(&args("2"));
    let text = stdout_and_stderr(&out);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("resuming from"), "{text}");
    assert!(
        text.contains("epoch 2/2") && !text.contains("epoch 1/2"),
        "{text}"
    );
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(model.join("checkpoint.json")).unwrap())
            .unwrap();
    assert_eq!(
        (meta["epoch"].as_u64(), meta["step"].as_u64()),
        (Some(2), Some(6))
    );
    assert_eq!(best_meta(&model)["epoch"], 2);
    // the previous epoch's step files are gone
    assert_eq!(std::fs::read_dir(&model).unwrap().count(), 4, "{meta}");
    // a finished run trains nothing and leaves the checkpoint as it was
    let weights = std::fs::read(step_file(&meta, "weights_file")).unwrap();
    let text = stdout_and_stderr(&langshape(&args("2")));
    assert!(!text.contains("epoch 2/2"), "{text}");
    assert_eq!(
        std::fs::read(step_file(&meta, "weights_file")).unwrap(),
        weights
    );
    // the resumed run took the steps of an uninterrupted one (Adam's moments were restored)
    let straight = tmp.path().join("scorer-straight");
    let mut two = args("2");
    two[3] = straight.to_str().unwrap();
    ok(&two);
    assert_eq!(
        std::fs::read(straight.join(meta["weights_file"].as_str().unwrap())).unwrap(),
        weights
    );

    let stdout = ok(&["eval-scorer", b, "--model", md, "--split", "train"]);
    assert!(stdout.contains("AUC"), "{stdout}");

    // the library API the detector uses: the dataset's grasps on one partial view, twice
    let scorer = langshape_downstream::scoring::load_scorer_checkpoint(&model).unwrap();
    assert_eq!(scorer.config().num_points, 64);
    let clouds = read_rows(
        &build,
        "clouds",
        langshape_schema::tables::clouds_from_batch,
    );
    let view = clouds
        .iter()
        .find(|c| c.kind == CloudKind::Partial)
        .unwrap();
    let grasps = read_rows(
        &build,
        "grasps",
        langshape_schema::grasps::grasps_from_batch,
    );
    let poses: Vec<_> = grasps
        .iter()
        .map(|g| pose_from_row_major(&g.object_from_grasp))
        .collect();
    let a = scorer.score_checked(&view.points, &poses, 7).unwrap();
    assert_eq!(a.len(), poses.len());
    assert!(a.iter().flatten().all(|p| (0.0..=1.0).contains(p)));
    assert!(
        a.iter().any(Option::is_some),
        "some grasp sees points in the view"
    );
    assert_eq!(a, scorer.score_checked(&view.points, &poses, 7).unwrap());
    assert_eq!(
        scorer.score(&view.points, &poses, 7).unwrap(),
        a.iter().map(|p| p.unwrap_or(0.0)).collect::<Vec<_>>()
    );

    // settings from a manifest's [grasp_score], the checkpoint beside the build by default
    let m2 = manifest(
        tmp.path(),
        "mug2",
        &["mug"],
        1,
        "\n[grasp_score]\nepochs = 1\nbatch_size = 16\nmax_examples_per_epoch = 40\nnum_points = 32\n",
    );
    ok(&["train-scorer", m2.to_str().unwrap(), "--data", b]);
    let dflt = tmp.path().join("build-models").join("scorer-part_wise");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dflt.join("checkpoint.json")).unwrap())
            .unwrap();
    assert_eq!(
        (meta["epoch"].as_u64(), meta["step"].as_u64()),
        (Some(1), Some(3))
    );
    assert_eq!(meta["config"]["num_points"], 32);
    let bad = manifest(
        tmp.path(),
        "mug3",
        &["mug"],
        1,
        "\n[grasp_score]\nbatch_size = 0\n",
    );
    let out = langshape(&["train-scorer", bad.to_str().unwrap(), "--data", b]);
    assert!(!out.status.success());
    assert!(
        stdout_and_stderr(&out).contains("grasp_score"),
        "{}",
        stdout_and_stderr(&out)
    );

    // examples = detected: the detector's candidates on the mug's views, each tried in
    // MuJoCo on its view's table; the same bytes twice
    let detected = |name: &str| {
        let out_dir = tmp.path().join(name);
        let json = tmp.path().join(format!("{name}.json"));
        let (text, r) = train_detected(&build, &out_dir, &json);
        assert!(text.contains("train split: examples"), "{text}");
        let meta: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out_dir.join("checkpoint.json")).unwrap(),
        )
        .unwrap();
        let weights = out_dir.join(meta["weights_file"].as_str().unwrap());
        (r, std::fs::read(weights).unwrap())
    };
    let (r, weights) = detected("detected-a");
    // at most 20 candidates for each of the mug's two parts (body, handle)
    let n = r["train_examples"].as_u64().unwrap();
    assert!((1..=40).contains(&n), "{r}");
    assert_eq!(r["evaluated_on"], "train");
    let (r2, weights2) = detected("detected-b");
    assert_eq!(r2, r);
    assert!(weights2 == weights, "two runs trained different weights");
    let md_det = tmp.path().join("detected-a");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(md_det.join("checkpoint.json")).unwrap())
            .unwrap();
    assert_eq!(meta["training"]["examples"], "detected", "{meta}");
    assert_eq!(
        meta["training"]["train_examples"].as_u64(),
        Some(n),
        "{meta}"
    );
    assert_eq!(
        meta["training"]["detect"]["occluded_depth_m"], 0.02,
        "{meta}"
    );
    // Resuming with other detector settings would mix two example distributions.
    let unchecked = manifest(
        tmp.path(),
        "mug4",
        &["mug"],
        1,
        "\n[grasp_detect]\noccluded_depth_m = 0.0\n",
    );
    let out = langshape(&[
        "train-scorer",
        unchecked.to_str().unwrap(),
        "--data",
        b,
        "--out",
        md_det.to_str().unwrap(),
        "--examples",
        "detected",
        "--epochs",
        "2",
    ]);
    assert!(!out.status.success());
    assert!(
        stdout_and_stderr(&out).contains("other [grasp_detect] settings"),
        "{}",
        stdout_and_stderr(&out)
    );
    // Under the build's settings, those it was trained under, it evaluates without a note;
    // under others (`--detect` takes a manifest's [grasp_detect]) it says so.
    let eval_detected = |extra: &[&str]| {
        let mut a = vec![
            "eval-scorer",
            b,
            "--model",
            md_det.to_str().unwrap(),
            "--split",
            "train",
            "--examples",
            "detected",
        ];
        a.extend_from_slice(extra);
        let out = langshape(&a);
        assert!(out.status.success(), "{}", stdout_and_stderr(&out));
        stdout_and_stderr(&out)
    };
    let text = eval_detected(&[]);
    assert!(text.contains("AUC"), "{text}");
    assert!(!text.contains("other [grasp_detect] settings"), "{text}");
    let text = eval_detected(&["--detect", unchecked.to_str().unwrap()]);
    assert!(
        text.contains("other [grasp_detect] settings than --detect's"),
        "{text}"
    );
    let out = langshape(&[
        "eval-scorer",
        b,
        "--model",
        md_det.to_str().unwrap(),
        "--detect",
        unchecked.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(
        stdout_and_stderr(&out).contains("add --examples detected"),
        "{}",
        stdout_and_stderr(&out)
    );
    let cloud = std::fs::read_dir(build.join("clouds"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "parquet"))
        .unwrap();
    let grasp_json = tmp.path().join("grasp.json");
    let grasp = |extra: &[&str]| {
        let mut a = vec![
            "grasp",
            "--cloud",
            cloud.to_str().unwrap(),
            "--row",
            "1",
            "--scorer",
            md_det.to_str().unwrap(),
            "--json",
            grasp_json.to_str().unwrap(),
        ];
        a.extend_from_slice(extra);
        let out = langshape(&a);
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&grasp_json).unwrap()).unwrap();
        (stdout_and_stderr(&out), report)
    };
    let (text, report) = grasp(&[]);
    assert!(!text.contains("other [grasp_detect] settings"), "{text}");
    assert_eq!(report["detect"]["occluded_depth_m"], 0.02, "{report}");
    let (text, report) = grasp(&["--detect", unchecked.to_str().unwrap()]);
    assert!(text.contains("than --detect's"), "{text}");
    assert_eq!(report["detect"]["occluded_depth_m"], 0.0, "{report}");
    let out = langshape(&["train-scorer", b, "--out", md, "--examples", "detcted"]);
    assert!(!out.status.success());
    assert!(
        stdout_and_stderr(&out).contains("[possible values: dataset, detected]"),
        "{}",
        stdout_and_stderr(&out)
    );

    // another dataset's checkpoint is refused: the same build with another shard checksum
    let json = build.join("dataset.json");
    let mut dataset: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    dataset["tables"]["grasps"]["shards"][0]["sha256"] = "0".repeat(64).into();
    std::fs::write(&json, dataset.to_string()).unwrap();
    let out = langshape(&args("3"));
    assert!(!out.status.success());
    assert!(
        stdout_and_stderr(&out).contains("use another --out"),
        "{}",
        stdout_and_stderr(&out)
    );
}

/// A finished detected-examples run used to detect and try its whole train split in MuJoCo
/// again only to print the report; it now reads the split's size from the checkpoint and
/// loads the validation split alone.
#[test]
fn a_finished_detected_scorer_reports_without_detecting_its_train_split_again() {
    let tmp = tempfile::tempdir().unwrap();
    // Ten mugs: the 8/1/1 split gives the val split a mug, so the report is of val.
    let m = tmp.path().join("mugs.toml");
    std::fs::write(
        &m,
        "[build]\nname = \"mugs\"\nseed = 11\nshards = 1\n\n[source]\nkind = \"procedural\"\n\
         per_category = 10\ncategories = [\"mug\"]\n\n[grasp_sample]\ngrasps_per_part = 4\n\n[grasp_label.robust]\ntrials = 0\n",
    )
    .unwrap();
    let build = tmp.path().join("build");
    build_ok(&m, &build);
    let model = tmp.path().join("scorer");
    let run = |json: &str| train_detected(&build, &model, &tmp.path().join(json));
    let (first, r1) = run("a.json");
    assert!(
        first.contains("detecting and trying the train split"),
        "{first}"
    );
    assert_eq!(r1["evaluated_on"], "val", "{r1}");
    assert!(r1["train_examples"].as_u64().unwrap() > 0, "{r1}");
    let (again, r2) = run("b.json");
    assert!(
        !again.contains("detecting and trying the train split"),
        "{again}"
    );
    assert!(
        again.contains("recorded in the finished checkpoint"),
        "{again}"
    );
    assert_eq!(r2, r1);
}

/// One small epoch of `train-scorer BUILD --out OUT --examples detected`, its report to
/// `json`: what the run printed (it must succeed) and the report without its one timing.
fn train_detected(
    build: &std::path::Path,
    out: &std::path::Path,
    json: &std::path::Path,
) -> (String, serde_json::Value) {
    let run = langshape(&[
        "train-scorer",
        build.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--examples",
        "detected",
        "--epochs",
        "1",
        "--batch-size",
        "16",
        "--num-points",
        "32",
        "--json",
        json.to_str().unwrap(),
    ]);
    let text = stdout_and_stderr(&run);
    assert!(run.status.success(), "{text}");
    let mut r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    r.as_object_mut().unwrap().remove("train_examples_per_s");
    (text, r)
}
