//! End-to-end test of `langshape benchmark-grasping` and `langshape grasp` on a real build of
//! one procedural knife and one mug: the benchmark prints Table IV's seven rows, its JSON
//! counts add up (per row, and against the per-instruction outcomes), and two runs write the
//! same bytes; `grasp` detects on a cloud row with the oracle region and says so. Success
//! rates themselves are not asserted: a handful of instructions cannot show the paper's
//! margins.

// Test helpers outside #[test] functions fail loudly by design.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use crate::support;
use serde_json::Value;

fn u(v: &Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}"))
}

#[test]
fn benchmark_prints_table_iv_with_counts_that_add_up_and_is_deterministic() {
    let tmp = tempfile::tempdir().unwrap();
    let manifest = support::manifest(tmp.path(), "gb", &["knife", "mug"], 1, "");
    let build = tmp.path().join("build");
    support::build_ok(&manifest, &build);
    let b = build.to_str().unwrap();
    let (ja, jb) = (tmp.path().join("a.json"), tmp.path().join("b.json"));
    // One object per category puts every key in train (1 -> 1/0/0).
    let run = |json: &std::path::Path| {
        support::ok(&[
            "benchmark-grasping",
            b,
            "--split",
            "train",
            "--max-instructions",
            "4",
            "--json",
            json.to_str().unwrap(),
        ])
    };
    let stdout = run(&ja);
    for needle in [
        "LangPartGPD",
        "PointNetGPD",
        "Random-grasp",
        "part grounding",
        "global",
        "highest-score",
        "part-agnostic",
        "part-specific",
        "ORACLE",
        "quality",
        "paper:",
    ] {
        assert!(stdout.contains(needle), "no `{needle}` in:\n{stdout}");
    }
    run(&jb);
    let (a, bb) = (std::fs::read(&ja).unwrap(), std::fs::read(&jb).unwrap());
    assert!(a == bb, "two runs wrote different JSON");

    let r: Value = serde_json::from_slice(&a).unwrap();
    let (n_mode, n_best) = (
        u(&r["instructions_mode"]),
        u(&r["instructions_one_best_part"]),
    );
    assert!((1..=4).contains(&n_mode), "{n_mode}");
    assert!((1..=4).contains(&n_best), "{n_best}");
    let instructions = r["instructions"].as_array().unwrap();
    assert_eq!(instructions.len() as u64, n_mode + n_best);
    let rows = r["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 7);
    for (k, row) in rows.iter().enumerate() {
        let m = &row["metrics"];
        let best = row["one_best_part"].as_bool().unwrap();
        let n = u(&m["instructions"]);
        assert_eq!(n, if best { n_best } else { n_mode }, "row {k}");
        let (sampled, executed, lifted, spec) = (
            u(&m["sampled"]),
            u(&m["executed"]),
            u(&m["lifted"]),
            u(&m["part_specific"]),
        );
        assert!(spec <= lifted && lifted <= executed && executed <= sampled && sampled <= n);
        let rate = m["part_agnostic_success"].as_f64().unwrap();
        assert!((rate - lifted as f64 / n as f64).abs() < 1e-12, "row {k}");
        // The per-instruction outcomes of this row sum to its counts.
        let outs: Vec<&Value> = instructions
            .iter()
            .flat_map(|i| i["outcomes"].as_array().unwrap())
            .filter(|o| u(&o["row"]) == k as u64)
            .collect();
        assert_eq!(outs.len() as u64, n, "row {k}");
        let count = |f: &dyn Fn(&Value) -> bool| outs.iter().filter(|o| f(o)).count() as u64;
        assert_eq!(count(&|o| o["lifted"].as_bool().unwrap()), lifted);
        // Every executed grasp says how its open hand met the true mesh; the rest say nothing.
        assert_eq!(
            count(&|o| ["free", "collides", "inside"]
                .contains(&o["mesh_check"].as_str().unwrap_or("-"))),
            executed,
            "row {k}"
        );
        assert_eq!(
            count(&|o| o["mesh_check"].is_null()),
            n - executed,
            "row {k}"
        );
        assert_eq!(
            count(&|o| o["lifted"].as_bool().unwrap() && o["on_part"].as_bool().unwrap()),
            spec
        );
        // Candidates on the part are among the candidates, and with one the first came
        // within the detection's own trials.
        for o in &outs {
            let (on, all) = (u(&o["candidates_on_part"]), u(&o["candidates"]));
            assert!(on <= all, "row {k}: {on} on the part of {all}");
            let to_part = u(&o["trials_to_part"]);
            assert!(
                on == 0 || (1..=u(&o["trials"])).contains(&to_part),
                "row {k}"
            );
            assert!(o["rejected"].is_object(), "row {k}");
        }
        // The printed coverage line of each part-grounding highest-score row is its outcomes'.
        if row["area"] == "part_grounding" && row["selection"] == "highest_score" {
            let covered = count(&|o| u(&o["candidates_on_part"]) > 0);
            let obp = if best { ", one_best_part" } else { "" };
            let line = format!("coverage: part grounding{obp}: {covered} of {n} instructions");
            assert!(stdout.contains(&line), "no `{line}` in:\n{stdout}");
        }
        let trials: u64 = outs
            .iter()
            .filter(|o| o["sampled"].as_bool().unwrap())
            .map(|o| u(&o["trials"]))
            .sum();
        assert!(outs.iter().all(|o| u(&o["trials"]) <= 150));
        let cost = m["trial_cost"].as_f64().unwrap();
        if sampled > 0 {
            assert!(
                (cost - trials as f64 / sampled as f64).abs() < 1e-9,
                "row {k}"
            );
        }
        // Trials to a candidate on the part: the cap when sampling found no candidate at all,
        // and the row's part_trial_cost is their mean over the sampled instructions.
        let to_part: u64 = outs
            .iter()
            .filter(|o| o["sampled"].as_bool().unwrap())
            .map(|o| u(&o["trials_to_part"]))
            .sum();
        for o in outs.iter().filter(|o| o["sampled"].as_bool().unwrap()) {
            assert!(u(&o["trials_to_part"]) <= 150, "{o}");
            if u(&o["candidates"]) == 0 {
                assert_eq!(u(&o["trials_to_part"]), 150, "{o}");
            }
        }
        let part_cost = m["part_trial_cost"].as_f64().unwrap();
        if sampled > 0 {
            assert!(
                (part_cost - to_part as f64 / sampled as f64).abs() < 1e-9,
                "row {k}"
            );
        }
        assert!(row["paper"]["part_specific_success"].is_f64());
    }
    for i in instructions {
        assert!(u(&i["region_on_part"]) <= u(&i["region_points"]), "{i}");
    }
    // Highest-score and random on the same area share one relative increase, as in the paper.
    let ri = |k: usize| rows[k]["relative_increase_part_specific"].as_f64().unwrap();
    assert_eq!(ri(0), ri(1));
    let d = rows[0]["metrics"]["part_specific_success"]
        .as_f64()
        .unwrap()
        - rows[1]["metrics"]["part_specific_success"]
            .as_f64()
            .unwrap();
    assert!((ri(0) - d).abs() < 1e-12);
    assert!(rows[6]["relative_increase_part_specific"].is_null());
    // one_best_part instructions are about the category's best part (knife, mug: handle).
    for i in instructions.iter().filter(|i| i["mode"] == "one_best_part") {
        assert_eq!(i["part_name"], "handle", "{i}");
    }
    // Each instruction names its category, the one of its object's synset.
    for i in instructions {
        let synset = i["object_id"].as_str().unwrap().split('/').next().unwrap();
        let expected = if synset == "03624134" { "knife" } else { "mug" };
        assert_eq!(i["category"], expected, "{i}");
    }
    // The default sampler is the closing-region one, and a view's trials stand on its table.
    assert_eq!(r["detect"]["sampler"], "closing_region");
    assert!(stdout.contains("the view's table plane"), "{stdout}");

    // INPUT may be a manifest: its [grasp_detect] section sets the sampler.
    let antipodal = support::manifest(
        tmp.path(),
        "gb2",
        &["knife", "mug"],
        1,
        "\n[grasp_detect]\nsampler = \"antipodal\"\nmax_trials = 40\n",
    );
    let jc = tmp.path().join("c.json");
    support::ok(&[
        "benchmark-grasping",
        antipodal.to_str().unwrap(),
        "--data",
        b,
        "--split",
        "train",
        "--max-instructions",
        "1",
        "--json",
        jc.to_str().unwrap(),
    ]);
    let c: Value = serde_json::from_slice(&std::fs::read(&jc).unwrap()).unwrap();
    assert_eq!(c["detect"]["sampler"], "antipodal");
    assert_eq!(c["detect"]["max_trials"], 40);
    assert!(
        c["instructions"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|i| i["outcomes"].as_array().unwrap())
            .all(|o| u(&o["trials"]) <= 40)
    );
    // A typo in the section is a manifest error that names the key.
    let typo = support::manifest(
        tmp.path(),
        "gb3",
        &["knife"],
        1,
        "\n[grasp_detect]\nsamplr = \"antipodal\"\n",
    );
    let e = support::err(&["benchmark-grasping", typo.to_str().unwrap(), "--data", b]);
    assert!(e.contains("samplr"), "{e}");
}

#[test]
fn grasp_detects_on_a_cloud_row_with_the_oracle_region_or_globally() {
    let tmp = tempfile::tempdir().unwrap();
    let manifest = support::manifest(tmp.path(), "g1", &["knife"], 1, "");
    let build = tmp.path().join("build");
    support::build_ok(&manifest, &build);
    let clouds = support::table_files(&build, "clouds");
    let file = clouds[0].to_str().unwrap();
    let json = tmp.path().join("grasp.json");
    let png = tmp.path().join("grasp.png");
    // Row 0: the knife's full cloud.
    let out = support::ok(&[
        "grasp",
        "--cloud",
        file,
        "--row",
        "0",
        "--query",
        "hold the knife by its handle",
        "--json",
        json.to_str().unwrap(),
        "--preview",
        png.to_str().unwrap(),
    ]);
    assert!(out.contains("ORACLE"), "{out}");
    assert!(out.contains("Random-grasp"), "{out}");
    assert!(out.contains("width_m"), "{out}");
    let r: Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let w = r["best"]["width_m"].as_f64().unwrap();
    assert!(w > 0.0 && w <= 0.085, "{w}");
    assert!(u(&r["trials"]) <= 150 && u(&r["candidates"]) <= 20);
    assert!(u(&r["region_points"]) < u(&r["points"]));
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));

    let out = support::ok(&["grasp", "--cloud", file, "--scorer", "quality"]);
    assert!(out.contains("global"), "{out}");
    assert!(out.contains("highest score of quality"), "{out}");

    let err = support::err(&[
        "grasp",
        "--cloud",
        file,
        "--query",
        "hold the knife by its blade",
        "--grounding",
        "/nonexistent",
    ]);
    assert!(err.contains("train-grounding"), "{err}");
    // the trained models plug in: a (barely trained) grounding model gives the region and
    // the learned scorer ranks the candidates; whether a grasp is found is not the point here
    let (b, g, s) = (
        build.to_str().unwrap(),
        tmp.path().join("grounding"),
        tmp.path().join("scorer"),
    );
    for args in [
        vec![
            "train-grounding",
            b,
            "--out",
            g.to_str().unwrap(),
            "--epochs",
            "1",
            "--max-examples",
            "2",
            "--batch-size",
            "2",
            "--modes",
            "known_all",
        ],
        vec![
            "train-scorer",
            b,
            "--out",
            s.to_str().unwrap(),
            "--epochs",
            "1",
            "--max-examples",
            "16",
        ],
    ] {
        support::ok(&args);
    }
    let out = support::langshape(&[
        "grasp",
        "--cloud",
        file,
        "--row",
        "0",
        "--query",
        "hold the knife by its handle",
        "--grounding",
        g.to_str().unwrap(),
        "--scorer",
        s.to_str().unwrap(),
    ]);
    let text = support::stdout_and_stderr(&out);
    assert!(text.contains("LangPartGPD grounding model"), "{text}");
    assert!(text.contains("region p > 0.5"), "{text}");
    assert!(text.contains("PointNetGPD scorer"), "{text}");
    assert!(!text.contains("ORACLE"), "{text}");
    let err = support::err(&[
        "grasp",
        "--cloud",
        file,
        "--query",
        "hold the knife by its handle",
        "--grounding",
        g.to_str().unwrap(),
        "--region-threshold",
        "1.5",
    ]);
    assert!(err.contains("--region-threshold 1.5"), "{err}");

    // A sensor's cloud as an ASCII PLY file (a partial view's points): the same models, the
    // sensor position from --viewpoint; no labels, so no ORACLE region and no --row.
    let clouds = support::read_rows(
        &build,
        "clouds",
        langshape_schema::tables::clouds_from_batch,
    );
    let view = clouds
        .iter()
        .find(|c| c.kind == langshape_schema::CloudKind::Partial)
        .unwrap();
    let mut ply = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
        view.points.len()
    );
    for p in &view.points {
        ply.push_str(&format!("{} {} {}\n", p[0], p[1], p[2]));
    }
    let ply_path = tmp.path().join("scan.ply");
    std::fs::write(&ply_path, ply).unwrap();
    let (ply, pj) = (ply_path.to_str().unwrap(), tmp.path().join("scan.json"));
    // Whether the barely trained model's region holds a grasp is not the point here (the
    // command exits 1 then, after writing the JSON).
    let out = support::langshape(&[
        "grasp",
        "--cloud",
        ply,
        "--viewpoint",
        "-0.2,0.3,0.4",
        "--query",
        "hold the knife by its handle",
        "--grounding",
        g.to_str().unwrap(),
        "--json",
        pj.to_str().unwrap(),
    ]);
    let text = support::stdout_and_stderr(&out);
    assert!(text.contains("grounded by LangPartGPD"), "{text}");
    let r: Value = serde_json::from_slice(&std::fs::read(&pj).unwrap()).unwrap();
    assert_eq!(r["object_id"], "scan.ply");
    assert_eq!(u(&r["points"]), view.points.len() as u64);
    assert_eq!(r["build_cloud"], false);
    // Globally, the closing-region sampler finds a grasp on the one observed side.
    let out = support::ok(&["grasp", "--cloud", ply, "--viewpoint", "-0.2,0.3,0.4"]);
    assert!(
        out.contains("the cloud's frame") && out.contains("width_m"),
        "{out}"
    );
    let err = support::err(&["grasp", "--cloud", ply, "--query", "the handle"]);
    assert!(err.contains("pass --grounding"), "{err}");
    let err = support::err(&["grasp", "--cloud", ply, "--row", "3"]);
    assert!(err.contains("drop --row"), "{err}");
    let err = support::err(&["grasp", "--cloud", ply, "--viewpoint", "1,2"]);
    assert!(err.contains("X,Y,Z"), "{err}");
    let err = support::err(&[
        "grasp",
        "--cloud",
        file,
        "--query",
        "pick it up by the wing",
    ]);
    assert!(err.contains("names no part of a knife"), "{err}");
    let err = support::err(&["grasp", "--cloud", file, "--row", "99"]);
    assert!(err.contains("out of range"), "{err}");
}
