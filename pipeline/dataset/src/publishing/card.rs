//! The dataset card (`DIR/README.md`), written by finalize beside `dataset.json`: what each
//! table holds, every column with type (from the Arrow schemas), unit and frame (from
//! [`crate::card_columns`]), counts per category and part, the grasp label balance, the
//! splits, how the build was made, and loading snippets for the common readers.
//!
//! Deterministic: it is made only from `dataset.json` and the committed shards it lists
//! (sorted maps, fixed float formatting, paths relative to the dataset folder).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use arrow::array::{Array, BooleanArray, StringArray, UInt8Array};
use arrow::datatypes::DataType;
use langshape_schema::tables::objects_from_batch;

use crate::card_columns::COLUMN_DOCS;
use langshape_engine::BuildDir;

use crate::DatasetError;
use crate::layout::DatasetPaths;
use crate::reader::DatasetJson;
use crate::validate::public_schemas;
use langshape_engine::writer::{commit_bytes, read_parquet, read_parquet_columns};

/// A readable name of an Arrow type (`list<float32[3]>`).
pub fn type_name(dt: &DataType) -> String {
    match dt {
        DataType::Utf8 => "string".into(),
        DataType::Boolean => "bool".into(),
        DataType::List(f) => format!("list<{}>", type_name(f.data_type())),
        DataType::FixedSizeList(f, n) => format!("{}[{n}]", type_name(f.data_type())),
        DataType::Struct(fields) => {
            let inner: Vec<String> = fields
                .iter()
                .map(|f| format!("{}: {}", f.name(), type_name(f.data_type())))
                .collect();
            format!("struct<{}>", inner.join(", "))
        }
        other => other.to_string().to_lowercase(),
    }
}

fn shard_paths(doc: &DatasetJson, table: &str) -> Vec<String> {
    doc.tables
        .get(table)
        .map(|t| t.shards.iter().map(|s| s.path.clone()).collect())
        .unwrap_or_default()
}

fn strings(b: &arrow::array::RecordBatch, name: &str) -> Vec<Option<String>> {
    b.column_by_name(name)
        .and_then(|c| c.as_any().downcast_ref::<StringArray>())
        .map(|a| {
            (0..a.len())
                .map(|i| a.is_valid(i).then(|| a.value(i).to_string()))
                .collect()
        })
        .unwrap_or_default()
}

fn labels(b: &arrow::array::RecordBatch) -> Vec<u8> {
    b.column_by_name("part_label")
        .and_then(|c| c.as_any().downcast_ref::<UInt8Array>())
        .map(|a| a.values().to_vec())
        .unwrap_or_default()
}

fn ratio(num: u64, den: u64) -> String {
    if den == 0 {
        "-".into()
    } else {
        format!("{:.3}", num as f64 / den as f64)
    }
}

/// Per-part and per-category counts read from the committed shards.
#[derive(Default)]
struct Counts {
    /// category -> objects
    objects: BTreeMap<String, u64>,
    /// (category, part name, label) -> (objects with it, grasps, successes, sentences)
    parts: BTreeMap<(String, String, u8), [u64; 4]>,
    failures: BTreeMap<String, u64>,
    /// (mode column, value) -> keys
    splits: BTreeMap<(String, String), u64>,
    /// category -> label-transfer quality sums
    quality: BTreeMap<String, Quality>,
    /// (category, part name, label) -> (precision sum, count, recall sum, count)
    part_quality: BTreeMap<(String, String, u8), [f64; 4]>,
    /// objects that lost annotated parts, with the parts' names
    flagged: Vec<(String, Vec<String>)>,
}

/// Sums of one category's label-transfer quality.
#[derive(Default)]
struct Quality {
    objects: u64,
    annotation_agreement: f64,
    min_annotation_agreement: Option<f64>,
    ground_truth: (f64, u64),
}

fn gather(dir: &BuildDir, doc: &DatasetJson) -> Result<Counts, DatasetError> {
    let mut c = Counts::default();
    // object id -> (category, label -> part name)
    let mut cat_of: BTreeMap<String, String> = BTreeMap::new();
    for p in shard_paths(doc, "objects") {
        let path = dir.root.join(&p);
        let rows = objects_from_batch(&read_parquet(&path)?)
            .map_err(|source| DatasetError::Table { path, source })?;
        for r in rows {
            *c.objects.entry(r.category.clone()).or_default() += 1;
            for part in &r.parts {
                let key = (r.category.clone(), part.part_name.clone(), part.part_label);
                c.parts.entry(key.clone()).or_default()[0] += 1;
                let q = c.part_quality.entry(key).or_default();
                if let Some(p) = part.annotation_precision {
                    q[0] += p;
                    q[1] += 1.0;
                }
                if let Some(r) = part.annotation_recall {
                    q[2] += r;
                    q[3] += 1.0;
                }
            }
            let q = c.quality.entry(r.category.clone()).or_default();
            q.objects += 1;
            q.annotation_agreement += r.annotation_agreement;
            q.min_annotation_agreement = Some(
                q.min_annotation_agreement
                    .map_or(r.annotation_agreement, |m| m.min(r.annotation_agreement)),
            );
            if let Some(a) = r.label_agreement {
                q.ground_truth.0 += a;
                q.ground_truth.1 += 1;
            }
            if !r.lost_parts.is_empty() {
                let names = r
                    .lost_parts
                    .iter()
                    .map(|&l| {
                        let name = r
                            .parts
                            .iter()
                            .find(|p| p.part_label == l)
                            .map_or("?", |p| p.part_name.as_str());
                        format!("{name} ({l})")
                    })
                    .collect();
                c.flagged.push((r.object_id.clone(), names));
            }
            cat_of.insert(r.object_id, r.category);
        }
    }
    let name_of = |cat: &str, label: u8| -> String {
        langshape_schema::category_by_name(cat)
            .and_then(|c| c.part_name(label))
            .unwrap_or("?")
            .to_string()
    };
    for p in shard_paths(doc, "grasp_labels") {
        let b = read_parquet_columns(
            &dir.root.join(&p),
            &["object_id", "part_label", "success", "failure_reason"],
        )?;
        let ids = strings(&b, "object_id");
        let reasons = strings(&b, "failure_reason");
        let ls = labels(&b);
        let ok = b
            .column_by_name("success")
            .and_then(|c| c.as_any().downcast_ref::<BooleanArray>())
            .map(|a| (0..a.len()).map(|i| a.value(i)).collect::<Vec<_>>())
            .unwrap_or_default();
        for i in 0..ids.len().min(ls.len()).min(ok.len()) {
            let id = ids[i].clone().unwrap_or_default();
            let cat = cat_of.get(&id).cloned().unwrap_or_default();
            let e = c
                .parts
                .entry((cat.clone(), name_of(&cat, ls[i]), ls[i]))
                .or_default();
            e[1] += 1;
            e[2] += u64::from(ok[i]);
            if let Some(Some(r)) = reasons.get(i) {
                *c.failures.entry(r.clone()).or_default() += 1;
            }
        }
    }
    for p in shard_paths(doc, "language") {
        let b = read_parquet_columns(&dir.root.join(&p), &["object_id", "part_label"])?;
        let ids = strings(&b, "object_id");
        for (id, l) in ids.iter().zip(labels(&b)) {
            let id = id.clone().unwrap_or_default();
            let cat = cat_of.get(&id).cloned().unwrap_or_default();
            c.parts
                .entry((cat.clone(), name_of(&cat, l), l))
                .or_default()[3] += 1;
        }
    }
    for p in shard_paths(doc, "splits") {
        let b = read_parquet(&dir.root.join(&p))?;
        for col in [
            "part_wise",
            "object_wise",
            "compositional_table",
            "compositional_mug",
        ] {
            for v in strings(&b, col) {
                let v = v.unwrap_or_else(|| "(none)".into());
                *c.splits.entry((col.to_string(), v)).or_default() += 1;
            }
        }
    }
    Ok(c)
}

const LOADING: &str = r#"## Loading

Run these from inside this folder (paths are relative to it). Every table is a folder of
Parquet shards; read a folder (or its `*.parquet` glob) as one table.

```python
# pyarrow
import pyarrow.dataset as ds
clouds = ds.dataset("clouds", format="parquet").to_table(columns=["object_id", "kind", "points", "labels"])
print(clouds.num_rows)
```

```python
# pandas
import pandas as pd
splits = pd.read_parquet("splits")
print(splits.groupby("part_wise").size())
```

```python
# DuckDB
import duckdb
print(duckdb.sql("""
    SELECT o.category, avg(g.success::INT) AS success_ratio, count(*) AS grasps
    FROM read_parquet('grasp_labels/*.parquet') g JOIN read_parquet('objects/*.parquet') o USING (object_id)
    GROUP BY o.category ORDER BY o.category
""").fetchall())
```

```python
# polars
import polars as pl
sentences = pl.scan_parquet("language/*.parquet").filter(pl.col("mode") == "known_all").select("object_id", "part_label", "text").collect()
print(sentences.height)
```

```python
# Hugging Face datasets: one config per table (this card's front matter), here or on the Hub
import os
from datasets import load_dataset
# This folder by its absolute path (`datasets` cannot name a dataset "."), or "user/repo".
language = load_dataset(os.getcwd(), "language", split="train")
print(len(language))
```

```python
# MLCommons Croissant (croissant.json beside this card): every table as a record set
import mlcroissant as mlc
splits = list(mlc.Dataset(jsonld="croissant.json").records("splits"))
print(len(splits))
```

A PyTorch-style loader of one split (cloud, per-point mask of the instructed part, sentence)
is `examples/load_split.py` in the langshape repository.
"#;

/// The card's text.
pub fn render(dir: &BuildDir, doc: &DatasetJson) -> Result<String, DatasetError> {
    let c = gather(dir, doc)?;
    let mut s = crate::hub::front_matter(doc);
    let name = doc.name.as_str();
    let total_objects: u64 = c.objects.values().sum();
    let _ = writeln!(s, "# {name}: a LangSHAPE-style dataset\n");
    let _ = writeln!(
        s,
        "Part-labelled point clouds of objects on a table, antipodal grasps per part labelled in MuJoCo, and language instructions per part, as sharded Parquet. {total_objects} objects in {} categories; built by {} (schema version {}) with seed {} in {} shards. `dataset.json` beside this card holds the manifest, the stage fingerprints, row counts and the sha256 of every shard; `langshape validate .` re-checks them.\n",
        c.objects.len(),
        doc.generator,
        doc.schema_version,
        doc.seed,
        doc.shards,
    );
    let _ = writeln!(
        s,
        "Units are metres, radians, seconds, kilograms. Frames: *object* (the scaled mesh frame; clouds and grasps are stored in it), *world* (table top at z = 0, z up), *camera* (OpenCV: x right, y down, z forward). Poses are row-major 4x4 named `a_from_b` (maps b coordinates to a). Part labels are ShapeNet-part's global labels 0..49.\n"
    );

    s.push_str("## Tables\n\n| table | rows | shards | holds |\n|---|---:|---:|---|\n");
    for (table, holds) in TABLE_DOCS {
        let Some(t) = doc.tables.get(*table) else {
            continue;
        };
        let _ = writeln!(
            s,
            "| `{table}/` | {} | {} | {holds} |",
            t.rows,
            t.shards.len()
        );
    }
    s.push('\n');
    s.push_str(LOADING);

    s.push_str("\n## Columns\n");
    for (table, schema) in public_schemas() {
        let _ = writeln!(
            s,
            "\n### `{table}`\n\n| column | type | nullable | unit | frame | meaning |\n|---|---|---|---|---|---|"
        );
        for f in schema.fields() {
            let (unit, frame, meaning) = COLUMN_DOCS
                .iter()
                .find(|(t, c, ..)| *t == table && *c == f.name())
                .map(|(_, _, u, fr, m)| (*u, *fr, *m))
                .unwrap_or(("?", "?", "?"));
            let _ = writeln!(
                s,
                "| `{}` | `{}` | {} | {unit} | {frame} | {meaning} |",
                f.name(),
                type_name(f.data_type()),
                if f.is_nullable() { "yes" } else { "no" }
            );
        }
    }

    // Per category.
    let mut by_cat: BTreeMap<&str, [u64; 4]> = BTreeMap::new();
    for ((cat, _, _), v) in &c.parts {
        let e = by_cat.entry(cat.as_str()).or_default();
        for k in 0..4 {
            e[k] += v[k];
        }
    }
    s.push_str("\n## Counts per category\n\n| category | objects | parts | grasps | success ratio | sentences |\n|---|---:|---:|---:|---:|---:|\n");
    for (cat, n) in &c.objects {
        let v = by_cat.get(cat.as_str()).copied().unwrap_or_default();
        let _ = writeln!(
            s,
            "| {cat} | {n} | {} | {} | {} | {} |",
            v[0],
            v[1],
            ratio(v[2], v[1]),
            v[3]
        );
    }
    s.push_str("\n## Counts per part\n\n| category | part | label | objects with it | grasps | success ratio | sentences |\n|---|---|---:|---:|---:|---:|---:|\n");
    for ((cat, part, label), v) in &c.parts {
        let _ = writeln!(
            s,
            "| {cat} | {part} | {label} | {} | {} | {} | {} |",
            v[0],
            v[1],
            ratio(v[2], v[1]),
            v[3]
        );
    }

    label_quality(&mut s, &c);

    // Label balance and how far the labels can be trusted.
    let grasps: u64 = c.parts.values().map(|v| v[1]).sum();
    let successes: u64 = c.parts.values().map(|v| v[2]).sum();
    let _ = writeln!(
        s,
        "\n## Label balance\n\n{successes} of {grasps} MuJoCo-labelled grasps succeed (success ratio {}; `grasp_labels.success`).\n",
        ratio(successes, grasps)
    );
    if !c.failures.is_empty() {
        s.push_str("| failure reason | grasps | share of all grasps |\n|---|---:|---:|\n");
        for (r, n) in &c.failures {
            let _ = writeln!(s, "| {r} | {n} | {} |", ratio(*n, grasps));
        }
    }
    if let Some(q) = &doc.label_quality {
        crate::card_quality::grasp_label_quality(&mut s, q);
    }

    // Splits.
    s.push_str("\n## Splits\n\n`splits` has one row per (object_id, part_label). *part_wise*: 8:1:1 within each part name; *object_wise*: 8:1:1 within each category, all parts of an object together (ranked by a seeded hash over the whole source, largest-remainder rounding, so a category of 2 objects is all train). The compositional subsets follow the paper: `compositional_table` trains on chair, laptop and skateboard (`related_train`) or on categories sharing no object or part with the test set (`non_related_train`) and tests on table legs and tops; `compositional_mug` likewise with guitar and pistol -> mug bodies and handles.\n\n| column | value | keys |\n|---|---|---:|\n");
    for ((col, v), n) in &c.splits {
        let _ = writeln!(s, "| `{col}` | {v} | {n} |");
    }

    part_labels(&mut s, doc);

    // How it was built.
    s.push_str("\n## How it was built\n\n| stage | version | shards | fingerprint of its shard fingerprints |\n|---|---:|---:|---|\n");
    for st in &doc.stages {
        let fps = serde_json::to_string(&st.fingerprints).unwrap_or_default();
        let _ = writeln!(
            s,
            "| {} | {} | {} | `{}` |",
            st.name,
            st.version,
            st.fingerprints.len(),
            &langshape_engine::writer::sha256_hex(fps.as_bytes())[..16]
        );
    }
    let _ = writeln!(
        s,
        "\nQuarantined objects per stage: `{}` (details in `_state/quarantine.jsonl`). Objects in the source: {}.\n",
        serde_json::to_string(&doc.counts.quarantined).unwrap_or_default(),
        doc.counts.objects_in_source
    );
    let manifest = serde_json::to_value(&doc.manifest)
        .and_then(|v| serde_json::to_string_pretty(&v))
        .unwrap_or_default();
    let _ = writeln!(
        s,
        "The manifest, as the build resolved it (defaults filled in):\n\n```json\n{manifest}\n```"
    );
    Ok(s)
}

/// The card's label-quality section: how the transferred part labels agree with the
/// annotation (every source) and with ground truth (procedural sources), per category and
/// part, and the objects that lost an annotated part.
/// Which label means which part: ShapeNet-part's 0..49 by reference, declared categories in
/// full (the same table as `dataset.json`'s `categories`).
fn part_labels(s: &mut String, doc: &DatasetJson) {
    s.push_str("\n## Part labels\n\n`part_label` columns hold global part labels: 0..49 are ShapeNet-part's (16 categories, in synset order); `dataset.json` lists every category with each label and its part name under `categories`.\n");
    let declared: Vec<_> = doc.categories.iter().filter(|c| c.declared).collect();
    if declared.is_empty() {
        return;
    }
    s.push_str("\nCategories the source declared (labels from 50, allocated by category name):\n\n| category | synset | labels |\n|---|---|---|\n");
    for c in declared {
        let labels: Vec<String> = c
            .labels
            .iter()
            .map(|l| format!("{} {}", l.label, l.part))
            .collect();
        let _ = writeln!(s, "| {} | `{}` | {} |", c.name, c.synset, labels.join(", "));
    }
}

fn label_quality(s: &mut String, c: &Counts) {
    s.push_str("\n## Label quality\n\nPart labels are transferred from annotation points to mesh faces. *Annotation agreement* is the share of annotation points whose nearest surface point's face carries their own label (every source); *ground truth* is the area-weighted agreement with the true face labels (procedural sources only). Per part, *precision* and *recall* compare the annotation points' nearest faces with the points' labels (`objects.parts`).\n\n| category | objects | annotation agreement (mean) | lowest | ground truth (mean) |\n|---|---:|---:|---:|---:|\n");
    for (cat, q) in &c.quality {
        let gt = if q.ground_truth.1 > 0 {
            format!("{:.4}", q.ground_truth.0 / q.ground_truth.1 as f64)
        } else {
            "-".into()
        };
        let _ = writeln!(
            s,
            "| {cat} | {} | {:.4} | {:.4} | {gt} |",
            q.objects,
            q.annotation_agreement / q.objects.max(1) as f64,
            q.min_annotation_agreement.unwrap_or(0.0)
        );
    }
    s.push_str("\n| category | part | label | precision (mean) | recall (mean) |\n|---|---|---:|---:|---:|\n");
    let mean = |sum: f64, n: f64| {
        if n > 0.0 {
            format!("{:.3}", sum / n)
        } else {
            "-".into()
        }
    };
    for ((cat, part, label), q) in &c.part_quality {
        let _ = writeln!(
            s,
            "| {cat} | {part} | {label} | {} | {} |",
            mean(q[0], q[1]),
            mean(q[2], q[3])
        );
    }
    if c.flagged.is_empty() {
        s.push_str("\nNo object lost an annotated part.\n");
    } else {
        let _ = writeln!(
            s,
            "\n**{} object(s) lost an annotated part** (`objects.lost_parts`; `langshape validate` reports them, `label_transfer.quarantine_lost_parts = true` quarantines them instead):\n",
            c.flagged.len()
        );
        for (id, parts) in &c.flagged {
            let _ = writeln!(s, "- `{id}`: {}", parts.join(", "));
        }
    }
}

/// Writes `DIR/README.md` (the card, with the Hugging Face Hub's front matter) and
/// `DIR/croissant.json` (the MLCommons Croissant description) from the `dataset.json`
/// finalize has just committed.
pub fn write_from_dataset_json(dir: &BuildDir) -> Result<(), DatasetError> {
    let path = dir.dataset_json();
    let text = std::fs::read_to_string(&path).map_err(|e| DatasetError::io(&path, e))?;
    let doc: DatasetJson = serde_json::from_str(&text).map_err(|e| DatasetError::State {
        path,
        message: e.to_string(),
    })?;
    write(dir, &doc)
}

/// Writes `DIR/README.md` and `DIR/croissant.json` atomically.
pub fn write(dir: &BuildDir, doc: &DatasetJson) -> Result<(), DatasetError> {
    let text = render(dir, doc)?;
    let croissant = crate::hub::croissant(doc);
    let croissant = serde_json::to_string_pretty(&croissant).map_err(|e| DatasetError::State {
        path: dir.root.join(crate::hub::CROISSANT_FILE),
        message: e.to_string(),
    })? + "\n";
    commit_bytes(
        &dir.root.join(crate::hub::CROISSANT_FILE),
        croissant.as_bytes(),
    )?;
    commit_bytes(&dir.root.join("README.md"), text.as_bytes())?;
    Ok(())
}

/// What each public table holds.
pub const TABLE_DOCS: &[(&str, &str)] = &[
    (
        "objects",
        "one row per object: ids, category, scale, mesh statistics, parts, label-transfer quality",
    ),
    (
        "mesh_labels",
        "one row per object: the part label of every face of the cleaned mesh",
    ),
    (
        "clouds",
        "one row per observation: the full cloud and 3 placements x 4 rendered views, with per-point part labels, poses and intrinsics",
    ),
    (
        "grasps",
        "one row per grasp: up to 60 antipodal grasps per (object, part) with quality and reachability",
    ),
    (
        "grasp_parts",
        "one row per sampled (object, part): grasps kept, trials, trial cap, rejections",
    ),
    (
        "grasp_labels",
        "one row per grasp: the MuJoCo label and the metrics behind it",
    ),
    (
        "language",
        "one row per sentence: instructions about one part of one object, in each language mode",
    ),
    (
        "splits",
        "one row per (object, part): part-wise and object-wise 8:1:1 splits, compositional subsets",
    ),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_schema_column_has_a_doc_entry_and_no_entry_is_stale() {
        let schemas = public_schemas();
        for (table, schema) in &schemas {
            for f in schema.fields() {
                assert!(
                    COLUMN_DOCS
                        .iter()
                        .any(|(t, c, ..)| t == table && *c == f.name()),
                    "{table}.{} has no entry in card_columns::COLUMN_DOCS",
                    f.name()
                );
            }
            assert!(TABLE_DOCS.iter().any(|(t, _)| t == table), "{table}");
        }
        for (t, c, ..) in COLUMN_DOCS {
            let schema = &schemas.iter().find(|(n, _)| n == t).unwrap().1;
            assert!(schema.field_with_name(c).is_ok(), "stale doc entry {t}.{c}");
        }
    }

    #[test]
    fn type_names_read_well() {
        let schema = langshape_schema::tables::clouds_schema();
        let points = schema.field_with_name("points").unwrap();
        assert_eq!(type_name(points.data_type()), "list<float32[3]>");
        assert_eq!(type_name(&DataType::UInt8), "uint8");
    }
}
