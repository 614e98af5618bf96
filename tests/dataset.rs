//! End-to-end tests of the finished dataset as consumers get it: the `splits` table, the
//! dataset card, and `langshape validate` passing on a clean build and failing, naming file
//! and row, on a corrupted shard, a cloud with a missing point and a sentence breaking its
//! mode. One small build is shared by every assertion (builds cost most of the time), plus a
//! one-shard build of the same source for the shard independence of the splits.

// Test helpers outside #[test] functions fail loudly by design.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use crate::support::*;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Output;

use langshape_engine::writer::{read_parquet, read_parquet_metadata, write_parquet};

fn stdout(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn validate(dir: &Path) -> (bool, String) {
    let o = langshape(&["validate", dir.to_str().unwrap()]);
    (o.status.success(), stdout(&o))
}

fn shard(root: &Path, table: &str, i: u32) -> PathBuf {
    root.join(table)
        .join(format!("shard-{i:05}-of-00002.parquet"))
}

/// Rewrites a committed shard with `rows` and updates its marker's size and checksum, so that
/// only the row content is wrong (a consistent but bad commit).
fn recommit(root: &Path, stage: &str, table: &str, i: u32, batch: &arrow::array::RecordBatch) {
    let path = shard(root, table, i);
    let meta = read_parquet_metadata(&path).unwrap();
    let w = write_parquet(&path, batch, 4096, &meta).unwrap();
    let marker = root
        .join("_state")
        .join(stage)
        .join(format!("shard-{i:05}-of-00002.done.json"));
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&marker).unwrap()).unwrap();
    m["tables"][table]["bytes"] = w.bytes.into();
    m["tables"][table]["sha256"] = w.sha256.into();
    std::fs::write(&marker, serde_json::to_string_pretty(&m).unwrap()).unwrap();
}

#[test]
fn splits_card_and_validate_on_one_small_build() {
    let tmp = tempfile::tempdir().unwrap();
    let manifest = tmp.path().join("ds.toml");
    std::fs::write(
        &manifest,
        "[build]\nname = \"ds\"\nseed = 5\nshards = 2\n\n[source]\nkind = \"procedural\"\nper_category = 1\ncategories = [\"mug\", \"knife\", \"table\", \"chair\"]\n\n[grasp_label.robust]\ntrials = 0\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    let o = langshape(&[
        "build",
        manifest.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stdout(&o));

    // splits: one row per (object, part) of `objects`, valid values, compositional roles.
    let mut object_parts = BTreeSet::new();
    let mut split_keys = BTreeSet::new();
    let mut roles = BTreeSet::new();
    for i in 0..2 {
        let objs = langshape_schema::tables::objects_from_batch(
            &read_parquet(&shard(&out, "objects", i)).unwrap(),
        )
        .unwrap();
        for r in objs {
            for p in r.parts {
                object_parts.insert((r.object_id.clone(), p.part_label));
            }
        }
        let rows = langshape_schema::splits::splits_from_batch(
            &read_parquet(&shard(&out, "splits", i)).unwrap(),
        )
        .unwrap();
        for r in rows {
            assert!(["train", "val", "test"].contains(&r.part_wise.as_str()));
            assert!(["train", "val", "test"].contains(&r.object_wise.as_str()));
            roles.insert((
                r.category.clone(),
                r.part_name.clone(),
                r.compositional_table.clone(),
            ));
            split_keys.insert((r.object_id, r.part_label));
        }
    }
    assert_eq!(split_keys, object_parts);
    assert!(roles.contains(&("table".into(), "leg".into(), Some("test".into()))));
    assert!(roles.contains(&("chair".into(), "seat".into(), Some("related_train".into()))));
    assert!(roles.contains(&(
        "mug".into(),
        "handle".into(),
        Some("non_related_train".into())
    )));

    // The same source cut into one shard gets the same split for every key: a split is
    // ranked over the whole source, never within a shard.
    let one = tmp.path().join("one.toml");
    std::fs::write(
        &one,
        std::fs::read_to_string(&manifest)
            .unwrap()
            .replace("shards = 2", "shards = 1"),
    )
    .unwrap();
    let out1 = tmp.path().join("out1");
    let o = langshape(&[
        "build",
        one.to_str().unwrap(),
        "--out",
        out1.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stdout(&o));
    let all_rows = |paths: Vec<PathBuf>| {
        let mut v: Vec<_> = paths
            .iter()
            .flat_map(|p| {
                langshape_schema::splits::splits_from_batch(&read_parquet(p).unwrap()).unwrap()
            })
            .map(|r| format!("{r:?}"))
            .collect();
        v.sort();
        v
    };
    let two_shards = all_rows(vec![shard(&out, "splits", 0), shard(&out, "splits", 1)]);
    assert_eq!(
        two_shards,
        all_rows(vec![out1.join("splits/shard-00000-of-00001.parquet")])
    );
    assert!(!two_shards.is_empty());

    // The card lists every column of every public schema and is the same bytes on re-finalize.
    let card = std::fs::read_to_string(out.join("README.md")).unwrap();
    for (table, schema) in langshape_dataset::validate::public_schemas() {
        assert!(card.contains(&format!("### `{table}`")), "{table}");
        for f in schema.fields() {
            assert!(
                card.contains(&format!("| `{}` |", f.name())),
                "{table}.{}",
                f.name()
            );
        }
    }
    for reader in [
        "pyarrow",
        "pandas",
        "DuckDB",
        "polars",
        "load_dataset(os.getcwd(), \"language\"",
        "mlcroissant",
    ] {
        assert!(card.contains(reader), "{reader}");
    }
    // The Hub's front matter names one config per table; croissant.json one record set.
    assert!(card.starts_with("---\npretty_name: "), "{card}");
    let croissant: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("croissant.json")).unwrap())
            .unwrap();
    let record_sets = croissant["recordSet"].as_array().unwrap();
    for (table, _) in langshape_dataset::validate::public_schemas() {
        assert!(
            card.contains(&format!("- config_name: {table}\n")),
            "{table} config"
        );
        assert!(
            record_sets.iter().any(|r| r["name"] == table),
            "{table} record set"
        );
    }
    assert!(card.contains("| mug | 1 |"), "per-category counts");
    assert!(card.contains("success ratio"));
    let o = langshape(&["finalize", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stdout(&o));
    assert_eq!(
        std::fs::read_to_string(out.join("README.md")).unwrap(),
        card
    );

    // A clean build validates.
    let (ok, report) = validate(&out);
    assert!(ok, "{report}");
    assert!(report.contains("0 violation(s)"), "{report}");

    // A build in progress (a shard of a stage not committed, no dataset.json) validates too:
    // only committed shards are looked at.
    let marker = out.join("_state/grasp_label/shard-00001-of-00002.done.json");
    let dataset_json = out.join("dataset.json");
    let (m_text, d_text) = (
        std::fs::read(&marker).unwrap(),
        std::fs::read(&dataset_json).unwrap(),
    );
    std::fs::remove_file(&marker).unwrap();
    std::fs::remove_file(&dataset_json).unwrap();
    let (ok, report) = validate(&out);
    assert!(ok, "{report}");
    std::fs::write(&marker, m_text).unwrap();
    std::fs::write(&dataset_json, d_text).unwrap();

    // Corrupt bytes of one shard: named, with its checksum.
    let victim = shard(&out, "grasps", 0);
    let original = std::fs::read(&victim).unwrap();
    let mut bytes = original.clone();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x5a;
    std::fs::write(&victim, &bytes).unwrap();
    let (ok, report) = validate(&out);
    assert!(!ok, "{report}");
    assert!(
        report.contains("grasps/shard-00000-of-00002.parquet: sha256"),
        "{report}"
    );
    std::fs::write(&victim, &original).unwrap();
    assert!(validate(&out).0);

    // One cloud with 4,095 points, committed consistently: the row is named.
    let clouds_path = shard(&out, "clouds", 1);
    let clouds_original = std::fs::read(&clouds_path).unwrap();
    let clouds_marker = out.join("_state/render/shard-00001-of-00002.done.json");
    let clouds_marker_original = std::fs::read(&clouds_marker).unwrap();
    let mut rows =
        langshape_schema::tables::clouds_from_batch(&read_parquet(&clouds_path).unwrap()).unwrap();
    let bad = rows
        .iter()
        .position(|r| r.kind == langshape_schema::CloudKind::Partial)
        .unwrap()
        + 2;
    let r = &mut rows[bad];
    for v in [&mut r.points, &mut r.normals] {
        v.pop();
    }
    r.labels.pop();
    r.face_index.pop();
    recommit(
        &out,
        "render",
        "clouds",
        1,
        &langshape_schema::tables::clouds_to_batch(&rows).unwrap(),
    );
    let (ok, report) = validate(&out);
    assert!(!ok, "{report}");
    assert!(
        report.contains(&format!(
            "clouds/shard-00001-of-00002.parquet row {bad}: partial cloud of"
        )) && report.contains("has 4095 points, expected 4096"),
        "{report}"
    );
    std::fs::write(&clouds_path, clouds_original).unwrap();
    std::fs::write(&clouds_marker, clouds_marker_original).unwrap();

    // A sentence that names the part in a part-hiding mode: the row is named.
    let lang_path = shard(&out, "language", 0);
    let mut rows =
        langshape_schema::language::language_from_batch(&read_parquet(&lang_path).unwrap())
            .unwrap();
    let bad = rows
        .iter()
        .position(|r| r.mode == "part_unknown_object_known")
        .unwrap();
    rows[bad].text = format!(
        "Hand me the {} by its {}.",
        rows[bad].category, rows[bad].part_name
    );
    recommit(
        &out,
        "language",
        "language",
        0,
        &langshape_schema::language::language_to_batch(&rows).unwrap(),
    );
    let (ok, report) = validate(&out);
    assert!(!ok, "{report}");
    assert!(
        report.contains(&format!(
            "language/shard-00000-of-00002.parquet row {bad}: sentence breaks mode part_unknown_object_known"
        )),
        "{report}"
    );
    // dataset.json still holds the old checksum of the rewritten shard: reported as well.
    assert!(
        report.contains("sha256 in dataset.json differs from its completion marker"),
        "{report}"
    );
}
