//! End-to-end tests of the `langshape` binary over real builds of the procedural source:
//! resume after SIGKILL, re-runs on changed parameters, thread and rank independence, bad-input
//! quarantine, and read-back of the Parquet shards.

// Test helpers outside #[test] functions fail loudly by design.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use crate::support::*;

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use arrow::array::{Array, ListArray, StringArray, UInt8Array};

#[test]
fn build_writes_13_observations_per_object_with_labels_in_range() {
    let tmp = tempfile::tempdir().unwrap();
    let m = manifest(tmp.path(), "shape", SMALL, 2, "");
    let out = tmp.path().join("out");
    ok(&[
        "build",
        m.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);

    let mut per_object: BTreeMap<String, Vec<(String, usize)>> = BTreeMap::new();
    for f in table_files(&out, "clouds") {
        for b in read_batches(&f) {
            let ids = b.column_by_name("object_id").unwrap();
            let ids = ids.as_any().downcast_ref::<StringArray>().unwrap();
            let kinds = b.column_by_name("kind").unwrap();
            let kinds = kinds.as_any().downcast_ref::<StringArray>().unwrap();
            let cats = b.column_by_name("category").unwrap();
            let cats = cats.as_any().downcast_ref::<StringArray>().unwrap();
            let labels = b.column_by_name("labels").unwrap();
            let labels = labels.as_any().downcast_ref::<ListArray>().unwrap();
            let points = b.column_by_name("points").unwrap();
            let points = points.as_any().downcast_ref::<ListArray>().unwrap();
            for i in 0..b.num_rows() {
                let n = points.value(i).len();
                let l = labels.value(i);
                let l = l.as_any().downcast_ref::<UInt8Array>().unwrap();
                assert_eq!(l.len(), n);
                let cat = langshape_schema::category_by_name(cats.value(i)).unwrap();
                for v in l.values() {
                    assert!(
                        cat.local_label(*v).is_some(),
                        "label {v} not in {}",
                        cat.name
                    );
                }
                per_object
                    .entry(ids.value(i).to_string())
                    .or_default()
                    .push((kinds.value(i).to_string(), n));
            }
        }
    }
    assert_eq!(per_object.len(), SMALL.len(), "{per_object:?}");
    for (id, obs) in &per_object {
        assert_eq!(obs.len(), 13, "{id}");
        assert_eq!(
            obs.iter()
                .filter(|(k, n)| k == "full" && *n == 10_000)
                .count(),
            1
        );
        assert_eq!(
            obs.iter()
                .filter(|(k, n)| k == "partial" && *n == 4096)
                .count(),
            12
        );
    }
    // The dataset description agrees with the files.
    let ds: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("dataset.json")).unwrap()).unwrap();
    assert_eq!(ds["tables"]["clouds"]["rows"], 13 * SMALL.len() as u64);
    assert_eq!(ds["tables"]["objects"]["rows"], SMALL.len() as u64);
    for shard in ds["tables"]["clouds"]["shards"].as_array().unwrap() {
        let bytes = std::fs::read(out.join(shard["path"].as_str().unwrap())).unwrap();
        assert_eq!(
            shard["sha256"].as_str().unwrap(),
            langshape_engine::writer::sha256_hex(&bytes)
        );
    }
    // Label transfer quality is recorded, and high, on procedural objects.
    for f in table_files(&out, "objects") {
        for b in read_batches(&f) {
            let recs = langshape_schema::tables::objects_from_batch(&b).unwrap();
            for r in recs {
                let a = r
                    .label_agreement
                    .expect("procedural objects carry ground truth");
                assert!(a >= 0.99, "{}: agreement {a}", r.object_id);
                assert!(
                    r.icp_fitness > 0.9,
                    "{}: fitness {}",
                    r.object_id,
                    r.icp_fitness
                );
            }
        }
    }
    // A second run does nothing.
    let again = ok(&[
        "build",
        m.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    for line in again
        .lines()
        .filter(|l| l.starts_with("ingest") || l.starts_with("render"))
    {
        let cols: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(cols[1], "0", "re-run ran shards: {line}");
    }
}

#[test]
fn killed_build_resumes_to_the_same_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let m = manifest(tmp.path(), "kill", SMALL, 4, "");
    let reference = tmp.path().join("ref");
    ok(&[
        "build",
        m.to_str().unwrap(),
        "--out",
        reference.to_str().unwrap(),
        "--quiet",
    ]);

    let out = tmp.path().join("killed");
    // Kill once after a few shards are committed and once while the first stage runs.
    for wait_for_markers in [5usize, 1, 9] {
        let mut child = Command::new(BIN)
            .args([
                "build",
                m.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--quiet",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let start = Instant::now();
        loop {
            let markers: usize = ["ingest", "label_transfer", "render"]
                .iter()
                .map(|s| {
                    std::fs::read_dir(out.join("_state").join(s))
                        .map(|d| d.count())
                        .unwrap_or(0)
                })
                .sum();
            if markers >= wait_for_markers || start.elapsed() > Duration::from_secs(120) {
                break;
            }
            if child.try_wait().unwrap().is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        // No partial file is ever visible under a final name.
        for (rel, bytes) in output_files(&out) {
            if rel.ends_with(".parquet") && !rel.contains("/.") {
                assert!(bytes.ends_with(b"PAR1"), "{rel} is partial");
            }
        }
    }
    let resumed = ok(&[
        "build",
        m.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(resumed.contains("dataset written"), "{resumed}");
    // Temp files of killed writers are cleaned up once their shard is re-run.
    assert_same_outputs(&reference, &out);
}

#[test]
fn changed_render_parameter_reruns_only_render() {
    let tmp = tempfile::tempdir().unwrap();
    let cats = &["mug", "knife"];
    let m1 = manifest(tmp.path(), "p1", cats, 2, "");
    let out = tmp.path().join("out");
    ok(&[
        "build",
        m1.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let m2 = manifest(
        tmp.path(),
        "p1",
        cats,
        2,
        "[render]\npoints_per_view = 2048\n",
    );
    let plan: serde_json::Value = serde_json::from_str(&ok(&[
        "plan",
        m2.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]))
    .unwrap();
    let stages = plan["stages"].as_array().unwrap();
    let by_name = |n: &str| stages.iter().find(|s| s["stage"] == n).unwrap().clone();
    assert_eq!(by_name("ingest")["done"], 2);
    assert_eq!(by_name("label_transfer")["done"], 2);
    assert_eq!(by_name("render")["stale"], 2);
    let report = ok(&[
        "build",
        m2.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let runs = stage_runs(&report);
    assert_eq!(runs["ingest"], "0");
    assert_eq!(runs["label_transfer"], "0");
    assert_eq!(runs["render"], "2");
    let status: serde_json::Value =
        serde_json::from_str(&ok(&["status", out.to_str().unwrap(), "--json"])).unwrap();
    for s in status["stages"].as_array().unwrap() {
        assert_eq!(s["done"], 2, "{s}");
    }
}

#[test]
fn thread_count_and_rank_split_do_not_change_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let m = manifest(tmp.path(), "det", SMALL, 4, "");
    let one = tmp.path().join("t1");
    let two = tmp.path().join("t2");
    let ranks = tmp.path().join("ranks");
    ok(&[
        "build",
        m.to_str().unwrap(),
        "--out",
        one.to_str().unwrap(),
        "--threads",
        "1",
        "--quiet",
    ]);
    ok(&[
        "build",
        m.to_str().unwrap(),
        "--out",
        two.to_str().unwrap(),
        "--threads",
        "2",
        "--quiet",
    ]);
    assert_same_outputs(&one, &two);
    for r in 0..4 {
        let out = ok(&[
            "build",
            m.to_str().unwrap(),
            "--out",
            ranks.to_str().unwrap(),
            "--rank",
            &r.to_string(),
            "--world-size",
            "4",
            "--threads",
            "1",
            "--quiet",
        ]);
        assert!(out.contains("finalize"), "{out}");
    }
    assert!(!ranks.join("dataset.json").exists());
    ok(&["finalize", ranks.to_str().unwrap()]);
    assert_same_outputs(&one, &ranks);
}

#[test]
fn second_build_on_the_same_folder_is_refused_naming_the_pid() {
    let tmp = tempfile::tempdir().unwrap();
    let m = manifest(tmp.path(), "lock", SMALL, 2, "");
    let out = tmp.path().join("out");
    let mut first = Command::new(BIN)
        .args([
            "build",
            m.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let lock = out.join("_state/lock");
    let start = Instant::now();
    while std::fs::read_to_string(&lock)
        .unwrap_or_default()
        .trim()
        .is_empty()
        && start.elapsed() < Duration::from_secs(30)
    {
        std::thread::sleep(Duration::from_millis(5));
    }
    let second = langshape(&[
        "build",
        m.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let finished_first = first.try_wait().unwrap().is_some();
    first.wait().unwrap();
    if !finished_first {
        assert!(!second.status.success());
        let err = String::from_utf8_lossy(&second.stderr);
        assert!(err.contains(&first.id().to_string()), "{err}");
    }
}

/// Rewrites one file of a generated tree.
fn corrupt(path: &Path, f: impl FnOnce(String) -> String) {
    let text = std::fs::read_to_string(path).unwrap();
    std::fs::write(path, f(text)).unwrap();
}

#[test]
fn bad_inputs_are_quarantined_naming_the_file_and_the_rest_builds() {
    let tmp = tempfile::tempdir().unwrap();
    let src = tmp.path().join("src");
    ok(&[
        "source",
        "generate",
        "--out",
        src.to_str().unwrap(),
        "--per-category",
        "2",
        "--seed",
        "5",
        "--categories",
        "mug,knife,bag",
    ]);
    let objs = |synset: &str| -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(src.join("core").join(synset))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    let mugs = objs("03797390");
    let knives = objs("03624134");
    let bags = objs("02773838");
    let obj =
        |syn: &str, id: &str| src.join(format!("core/{syn}/{id}/models/model_normalized.obj"));
    // Truncated OBJ: cut in the middle of a face line.
    corrupt(&obj("03797390", &mugs[0]), |t| {
        let cut = t.rfind("\nf ").unwrap() + 4;
        t[..cut].to_string()
    });
    // A NaN vertex.
    corrupt(&obj("03624134", &knives[0]), |t| {
        t.replacen("\nv ", "\nv nan 0 0\nv ", 1)
    });
    // A .seg one line short.
    corrupt(
        &src.join(format!("part/02773838/points_label/{}.seg", bags[0])),
        |t| {
            let mut lines: Vec<&str> = t.lines().collect();
            lines.pop();
            lines.join("\n") + "\n"
        },
    );
    // An unknown synset listed in the category file, with one object.
    corrupt(&src.join("part/synsetoffset2category.txt"), |t| {
        t + "Spoon\t09999999\n"
    });
    std::fs::create_dir_all(src.join("part/09999999/points")).unwrap();
    std::fs::write(src.join("part/09999999/points/abc.pts"), "0 0 0\n").unwrap();

    let m = tmp.path().join("bad.toml");
    std::fs::write(
        &m,
        "[build]\nname = \"bad\"\nseed = 3\nshards = 2\n[source]\nkind = \"shapenet\"\ncore_root = \"src/core\"\npart_root = \"src/part\"\n[grasp_label.robust]\ntrials = 0\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    ok(&[
        "build",
        m.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let q = quarantine_lines(&out);
    let find = |needle: &str| {
        q.iter()
            .find(|l| l["path"].as_str().unwrap_or("").contains(needle))
            .unwrap_or_else(|| panic!("no quarantine entry for {needle}: {q:#?}"))
            .clone()
    };
    let truncated = find(&mugs[0]);
    assert_eq!(truncated["stage"], "ingest");
    let nan = find(&knives[0]);
    assert!(
        nan["reason"]
            .as_str()
            .unwrap()
            .to_lowercase()
            .contains("finite")
            || nan["reason"]
                .as_str()
                .unwrap()
                .to_lowercase()
                .contains("nan"),
        "{nan}"
    );
    let seg = find(&format!("{}.seg", bags[0]));
    assert!(
        seg["reason"].as_str().unwrap().contains("line")
            || seg["reason"].as_str().unwrap().contains("length")
            || seg["reason"].as_str().unwrap().contains("points"),
        "{seg}"
    );
    assert!(
        q.iter().any(|l| l.to_string().contains("09999999")),
        "{q:#?}"
    );
    // The three good objects are built.
    let ds: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("dataset.json")).unwrap()).unwrap();
    assert_eq!(ds["tables"]["objects"]["rows"], 3, "{ds}");
    assert_eq!(ds["tables"]["clouds"]["rows"], 3 * 13);
}

#[test]
fn manifest_typo_is_rejected_before_any_work_naming_the_key() {
    let tmp = tempfile::tempdir().unwrap();
    let m = manifest(
        tmp.path(),
        "typo",
        SMALL,
        2,
        "[render]\npoints_per_veiw = 10\n",
    );
    let out = tmp.path().join("out");
    let r = langshape(&["build", m.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("points_per_veiw"), "{err}");
    assert!(
        !out.join("_state").exists(),
        "work started before validation"
    );
}

/// The shards read back by pyarrow (a real consumer), when the project's venv is set up.
#[test]
fn pyarrow_reads_the_shards() {
    let py = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.tools/venv/bin/python");
    if !py.exists() {
        eprintln!("skipped: run scripts/setup.sh to install pyarrow into .tools/venv");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let m = manifest(tmp.path(), "py", &["mug", "guitar"], 2, "");
    let out = tmp.path().join("out");
    ok(&[
        "build",
        m.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/read_back.py");
    let r = Command::new(&py)
        .arg(&script)
        .arg(&out)
        .arg("2")
        .output()
        .unwrap();
    assert!(
        r.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&r.stdout),
        String::from_utf8_lossy(&r.stderr)
    );
}

#[test]
fn mesh_folder_objects_build_with_their_group_labels() {
    let tmp = tempfile::tempdir().unwrap();
    let objs = tmp.path().join("objs");
    std::fs::create_dir_all(&objs).unwrap();
    for (name, handle_len) in [("cup_a", 0.3), ("cup_b", 0.5)] {
        let text = format!(
            "o cup\n{}o grip\n{}",
            obj_box([-0.5, -0.5, 0.0], [0.5, 0.5, 1.2], 1),
            obj_box([0.5, -0.1, 0.3], [0.5 + handle_len, 0.1, 0.9], 9)
        );
        std::fs::write(objs.join(format!("{name}.obj")), text).unwrap();
    }
    std::fs::write(
        objs.join("parts.toml"),
        "[default]\ncategory = \"mug\"\n[default.groups]\ncup = \"body\"\ngrip = \"handle\"\n",
    )
    .unwrap();
    let m = tmp.path().join("folder.toml");
    std::fs::write(
        &m,
        "[build]\nname = \"folder\"\nseed = 1\nshards = 1\n[source]\nkind = \"mesh-folder\"\nroot = \"objs\"\n[grasp_label.robust]\ntrials = 0\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    ok(&[
        "build",
        m.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let objects: Vec<_> = read_rows(
        &out,
        "objects",
        langshape_schema::tables::objects_from_batch,
    )
    .into_iter()
    .collect();
    assert_eq!(objects.len(), 2);
    for o in &objects {
        assert_eq!(o.source_kind, "mesh-folder");
        let labels: Vec<u8> = o.parts.iter().map(|p| p.part_label).collect();
        assert_eq!(labels, vec![36, 37], "{o:?}");
        assert!(o.parts.iter().all(|p| p.face_count == 12));
    }
    let clouds: Vec<_> = read_rows(&out, "clouds", langshape_schema::tables::clouds_from_batch)
        .into_iter()
        .collect();
    assert_eq!(clouds.len(), 26);
    for c in &clouds {
        assert!(c.labels.iter().all(|l| *l == 36 || *l == 37));
        // Points labelled handle lie on the handle box, beyond the cup's side.
        let o = objects.iter().find(|o| o.object_id == c.object_id).unwrap();
        let x_cup_m = 0.5 * o.scale;
        for (p, l) in c.points.iter().zip(&c.labels) {
            if *l == 36 {
                assert!(p[0] as f64 >= x_cup_m - 1e-5, "{p:?}");
            }
        }
    }
}

#[test]
fn normal_variant_of_the_annotations_builds_the_same_objects() {
    let tmp = tempfile::tempdir().unwrap();
    let src = tmp.path().join("src");
    ok(&[
        "source",
        "generate",
        "--out",
        src.to_str().unwrap(),
        "--seed",
        "9",
        "--categories",
        "mug,rocket",
    ]);
    let m = tmp.path().join("normal.toml");
    std::fs::write(
        &m,
        "[build]\nname = \"normal\"\nseed = 3\nshards = 1\n[source]\nkind = \"shapenet\"\ncore_root = \"src/core\"\npart_root = \"src/part_normal\"\nvariant = \"normal\"\n[grasp_label.robust]\ntrials = 0\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    ok(&[
        "build",
        m.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let objects: Vec<_> = read_rows(
        &out,
        "objects",
        langshape_schema::tables::objects_from_batch,
    )
    .into_iter()
    .collect();
    assert_eq!(objects.len(), 2);
    for o in &objects {
        assert_eq!(o.source_kind, "shapenet-normal");
        assert!(o.points_path.ends_with(".txt"), "{}", o.points_path);
        assert!(o.label_agreement.unwrap() > 0.99, "{o:?}");
    }
}

#[test]
fn build_samples_grasps_on_every_part_with_contacts_on_that_part() {
    let tmp = tempfile::tempdir().unwrap();
    // An empty [grasp_sample]: the default 60 grasps per part.
    let m = manifest(
        tmp.path(),
        "grasps",
        &["mug", "knife", "table"],
        2,
        "[grasp_sample]\n",
    );
    let out = tmp.path().join("out");
    ok(&["build", m.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let objects: Vec<langshape_schema::ObjectRecord> = read_rows(
        &out,
        "objects",
        langshape_schema::tables::objects_from_batch,
    )
    .into_iter()
    .collect();
    let labels: BTreeMap<String, Vec<u8>> = read_rows(
        &out,
        "mesh_labels",
        langshape_schema::tables::mesh_labels_from_batch,
    )
    .into_iter()
    .map(|r| (r.object_id, r.face_labels))
    .collect();
    let grasps = grasp_rows(&out);
    assert_eq!(objects.len(), 3);
    let mut per_part: BTreeMap<(String, u8), Vec<&langshape_schema::grasps::GraspRecord>> =
        BTreeMap::new();
    for g in &grasps {
        let faces = &labels[&g.object_id];
        assert_eq!(
            faces[g.face_a as usize], g.part_label,
            "contact a off its part"
        );
        assert_eq!(
            faces[g.face_b as usize], g.part_label,
            "contact b off its part"
        );
        assert_eq!(g.reachable.len(), 3, "one flag per placement");
        assert!(g.width_m > 0.0 && g.width_m <= 0.085);
        assert!(g.sim_success.is_none());
        per_part
            .entry((g.object_id.clone(), g.part_label))
            .or_default()
            .push(g);
    }
    let summaries: BTreeMap<(String, u8), langshape_schema::grasps::GraspPartRecord> = read_rows(
        &out,
        "grasp_parts",
        langshape_schema::grasps::grasp_parts_from_batch,
    )
    .into_iter()
    .map(|r| ((r.object_id.clone(), r.part_label), r))
    .collect();
    for o in &objects {
        for p in o.parts.iter().filter(|p| p.face_count > 0) {
            // Every sampled part is on record, grasps or not.
            let key = (o.object_id.clone(), p.part_label);
            let summary = &summaries[&key];
            let rows = per_part.get(&key).map(Vec::as_slice).unwrap_or(&[]);
            assert_eq!(summary.grasps as usize, rows.len(), "{key:?}");
            if summary.trial_cap_reached {
                assert!(rows.len() < 60);
            } else {
                assert_eq!(rows.len(), 60, "{} part {}", o.object_id, p.part_label);
            }
            if rows.is_empty() {
                // Only the table's slab-like parts are that hard for an 85 mm gripper.
                assert_eq!(o.category, "table", "no grasps for {key:?}");
                continue;
            }
            assert_eq!(rows[0].part_trial_cap_reached, summary.trial_cap_reached);
            let idx: Vec<u32> = rows.iter().map(|g| g.grasp_index).collect();
            assert_eq!(idx, (0..rows.len() as u32).collect::<Vec<_>>());
        }
    }
    // Some grasps are reachable in some placement, and some are not in every one.
    assert!(grasps.iter().any(|g| g.reachable.iter().any(|r| *r)));
    assert!(grasps.iter().any(|g| g.reachable.iter().any(|r| !*r)));
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("dataset.json")).unwrap()).unwrap();
    assert_eq!(
        meta["tables"]["grasps"]["rows"].as_u64().unwrap(),
        grasps.len() as u64
    );
}

#[test]
fn grasp_bytes_do_not_depend_on_threads() {
    let tmp = tempfile::tempdir().unwrap();
    let m = manifest(tmp.path(), "gthreads", &["mug", "knife"], 1, "");
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let ms = m.to_str().unwrap();
    ok(&["build", ms, "--out", a.to_str().unwrap(), "--threads", "1"]);
    ok(&["build", ms, "--out", b.to_str().unwrap(), "--threads", "2"]);
    let (fa, fb) = (table_files(&a, "grasps"), table_files(&b, "grasps"));
    assert!(!fa.is_empty());
    for (x, y) in fa.iter().zip(&fb) {
        assert_eq!(std::fs::read(x).unwrap(), std::fs::read(y).unwrap());
    }
    assert!(!grasp_rows(&a).is_empty());
}

#[test]
fn closed_stdout_exits_quietly_instead_of_panicking_on_the_broken_pipe() {
    let tmp = tempfile::tempdir().unwrap();
    let m = manifest(tmp.path(), "pipe", &["mug"], 2, "");
    let mut child = Command::new(BIN)
        .args(["plan", m.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The reader goes away before the plan is printed, as `langshape plan M | head -0` does.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(out.status.success(), "{:?}: {stderr}", out.status);
}
