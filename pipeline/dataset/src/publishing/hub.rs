//! What the dataset hubs read: the Hugging Face Hub's YAML front matter of the card (pretty
//! name, license, task and size categories, one `configs` entry per table, so
//! `datasets.load_dataset(DIR, "grasps")` loads one table by name) and the MLCommons
//! Croissant description `croissant.json` (a file set and a record set per table, every
//! field with its type, unit and meaning from the same source as the card's column table).
//! Both are made from `dataset.json` alone, deterministically.

use arrow::datatypes::{DataType, Field};
use serde_json::{Value, json};

use crate::card::TABLE_DOCS;
use crate::card_columns::COLUMN_DOCS;
use crate::reader::DatasetJson;
use crate::validate::public_schemas;

/// The Croissant file finalize writes beside `dataset.json`.
pub const CROISSANT_FILE: &str = "croissant.json";

/// How the paper is cited (Croissant's `citeAs`).
const CITE_AS: &str = "Song et al., Learning 6-DoF Fine-grained Grasp Detection Based on Part Affordance Grounding (LangSHAPE / LangPartGPD)";

/// A YAML string: JSON's double-quoted form is valid YAML and escapes everything.
fn yaml_str(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into())
}

/// The dataset's name as the hubs show it.
fn pretty_name(doc: &DatasetJson) -> String {
    doc.manifest
        .card
        .pretty_name
        .clone()
        .unwrap_or_else(|| format!("{}: a LangSHAPE-style dataset", doc.name))
}

/// The Hub's size category of the largest table's row count.
fn size_category(rows: u64) -> &'static str {
    match rows {
        0..1_000 => "n<1K",
        1_000..10_000 => "1K<n<10K",
        10_000..100_000 => "10K<n<100K",
        100_000..1_000_000 => "100K<n<1M",
        1_000_000..10_000_000 => "1M<n<10M",
        10_000_000..100_000_000 => "10M<n<100M",
        _ => "100M<n<1B",
    }
}

/// The card's YAML front matter for the Hugging Face Hub, `---` to `---`.
pub fn front_matter(doc: &DatasetJson) -> String {
    let card = &doc.manifest.card;
    let largest = doc.tables.values().map(|t| t.rows).max().unwrap_or(0);
    let mut s = String::from("---\n");
    s.push_str(&format!("pretty_name: {}\n", yaml_str(&pretty_name(doc))));
    s.push_str(&format!("license: {}\n", yaml_str(&card.license)));
    s.push_str("task_categories:\n- robotics\n");
    s.push_str("tags:\n- grasping\n- point-cloud\n- part-segmentation\n- language-grounding\n- mujoco\n- langshape\n");
    s.push_str(&format!("size_categories:\n- {}\n", size_category(largest)));
    s.push_str("configs:\n");
    for table in doc.tables.keys() {
        s.push_str(&format!(
            "- config_name: {table}\n  data_files:\n  - split: train\n    path: {}\n",
            yaml_str(&format!("{table}/*.parquet"))
        ));
    }
    s.push_str("---\n\n");
    s
}

/// A Croissant data type of an Arrow leaf type.
fn data_type(dt: &DataType) -> &'static str {
    match dt {
        DataType::Boolean => "sc:Boolean",
        DataType::Int8 => "cr:Int8",
        DataType::Int16 => "cr:Int16",
        DataType::Int32 => "cr:Int32",
        DataType::Int64 => "cr:Int64",
        DataType::UInt8 => "cr:UInt8",
        DataType::UInt16 => "cr:UInt16",
        DataType::UInt32 => "cr:UInt32",
        DataType::UInt64 => "cr:UInt64",
        DataType::Float16 => "cr:Float16",
        DataType::Float32 => "cr:Float32",
        DataType::Float64 => "cr:Float64",
        _ => "sc:Text",
    }
}

/// The leaf type of a (nested) list type and its array shape (`-1` for a list, `n` for a
/// fixed-size list), outermost first.
fn leaf_and_shape(dt: &DataType) -> (&DataType, Vec<String>) {
    match dt {
        DataType::List(f) | DataType::LargeList(f) => {
            let (leaf, mut shape) = leaf_and_shape(f.data_type());
            shape.insert(0, "-1".into());
            (leaf, shape)
        }
        DataType::FixedSizeList(f, n) => {
            let (leaf, mut shape) = leaf_and_shape(f.data_type());
            shape.insert(0, n.to_string());
            (leaf, shape)
        }
        other => (other, Vec::new()),
    }
}

/// A column's description: the card's meaning, unit and frame.
fn describe(table: &str, column: &str) -> String {
    COLUMN_DOCS
        .iter()
        .find(|(t, c, ..)| *t == table && *c == column)
        .map(|(_, _, unit, frame, meaning)| {
            let mut d = (*meaning).to_string();
            if *unit != "-" {
                d.push_str(&format!("; unit: {unit}"));
            }
            if *frame != "-" {
                d.push_str(&format!("; frame: {frame}"));
            }
            d
        })
        .unwrap_or_default()
}

/// One Croissant field of a table column, reading it from the table's file set. A struct
/// (or list of structs) column gets one sub-field per struct member.
fn field(table: &str, f: &Field) -> Value {
    let id = format!("{table}/{}", f.name());
    let (leaf, shape) = leaf_and_shape(f.data_type());
    let mut v = json!({
        "@type": "cr:Field",
        "@id": id,
        "name": f.name(),
        "description": describe(table, f.name()),
        "source": {
            "fileSet": { "@id": format!("{table}-files") },
            "extract": { "column": f.name() },
        },
    });
    if !shape.is_empty() {
        v["isArray"] = json!(true);
        v["arrayShape"] = json!(shape.join(","));
    }
    match leaf {
        DataType::Struct(members) => {
            v["subField"] = Value::Array(
                members
                    .iter()
                    .map(|m| {
                        let (mleaf, mshape) = leaf_and_shape(m.data_type());
                        let mut sub = json!({
                            "@type": "cr:Field",
                            "@id": format!("{id}/{}", m.name()),
                            "name": m.name(),
                            "dataType": data_type(mleaf),
                            "source": {
                                "fileSet": { "@id": format!("{table}-files") },
                                "extract": { "column": f.name() },
                                "transform": { "jsonPath": m.name() },
                            },
                        });
                        if !mshape.is_empty() {
                            sub["isArray"] = json!(true);
                            sub["arrayShape"] = json!(mshape.join(","));
                        }
                        sub
                    })
                    .collect(),
            );
        }
        other => v["dataType"] = json!(data_type(other)),
    }
    v
}

/// The JSON-LD context of Croissant 1.1 (as `mlcroissant` writes it).
fn context() -> Value {
    json!({
        "@language": "en",
        "@vocab": "https://schema.org/",
        "arrayShape": "cr:arrayShape",
        "citeAs": "cr:citeAs",
        "column": "cr:column",
        "conformsTo": "dct:conformsTo",
        "containedIn": "cr:containedIn",
        "cr": "http://mlcommons.org/croissant/",
        "rai": "http://mlcommons.org/croissant/RAI/",
        "data": { "@id": "cr:data", "@type": "@json" },
        "dataType": { "@id": "cr:dataType", "@type": "@vocab" },
        "dct": "http://purl.org/dc/terms/",
        "equivalentProperty": "cr:equivalentProperty",
        "examples": { "@id": "cr:examples", "@type": "@json" },
        "extract": "cr:extract",
        "field": "cr:field",
        "fileProperty": "cr:fileProperty",
        "fileObject": "cr:fileObject",
        "fileSet": "cr:fileSet",
        "format": "cr:format",
        "includes": "cr:includes",
        "isArray": "cr:isArray",
        "isLiveDataset": "cr:isLiveDataset",
        "jsonPath": "cr:jsonPath",
        "key": "cr:key",
        "md5": "cr:md5",
        "parentField": "cr:parentField",
        "path": "cr:path",
        "recordSet": "cr:recordSet",
        "references": "cr:references",
        "regex": "cr:regex",
        "repeated": "cr:repeated",
        "replace": "cr:replace",
        "samplingRate": "cr:samplingRate",
        "sc": "https://schema.org/",
        "separator": "cr:separator",
        "source": "cr:source",
        "subField": "cr:subField",
        "transform": "cr:transform",
    })
}

/// The Croissant description of the build: one file set and one record set per table.
pub fn croissant(doc: &DatasetJson) -> Value {
    let schemas = public_schemas();
    let tables: Vec<&str> = schemas
        .iter()
        .map(|(t, _)| *t)
        .filter(|t| doc.tables.contains_key(*t))
        .collect();
    let distribution: Vec<Value> = tables
        .iter()
        .map(|t| {
            json!({
                "@type": "cr:FileSet",
                "@id": format!("{t}-files"),
                "name": format!("{t}-files"),
                "description": format!("the `{t}` table's Parquet shards"),
                "encodingFormat": "application/x-parquet",
                "includes": format!("{t}/*.parquet"),
            })
        })
        .collect();
    let record_sets: Vec<Value> = schemas
        .iter()
        .filter(|(t, _)| doc.tables.contains_key(*t))
        .map(|(t, schema)| {
            let holds = TABLE_DOCS
                .iter()
                .find(|(name, _)| name == t)
                .map_or("", |(_, h)| h);
            json!({
                "@type": "cr:RecordSet",
                "@id": t,
                "name": t,
                "description": holds,
                "field": schema.fields().iter().map(|f| field(t, f)).collect::<Vec<_>>(),
            })
        })
        .collect();
    let mut v = json!({
        "@context": context(),
        "@type": "sc:Dataset",
        "name": doc.name,
        "description": format!(
            "{}: part-labelled point clouds of objects on a table, antipodal grasps per part labelled in MuJoCo, and language instructions per part (made by {}, schema version {}, seed {}). Units are metres, radians, seconds, kilograms; frames as the dataset card README.md says.",
            pretty_name(doc), doc.generator, doc.schema_version, doc.seed
        ),
        "conformsTo": "http://mlcommons.org/croissant/1.1",
        "citeAs": CITE_AS,
        "license": doc.manifest.card.license,
        "version": doc.schema_version,
        "distribution": distribution,
        "recordSet": record_sets,
    });
    if let Some(url) = &doc.manifest.card.url {
        v["url"] = json!(url);
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn list_types_become_arrays_with_their_shape() {
        let schema = langshape_schema::tables::clouds_schema();
        let points = schema.field_with_name("points").unwrap();
        let f = field("clouds", points);
        assert_eq!(f["isArray"], true);
        assert_eq!(f["arrayShape"], "-1,3");
        assert_eq!(f["dataType"], "cr:Float32");
        let object_id = field("clouds", schema.field_with_name("object_id").unwrap());
        assert_eq!(object_id["dataType"], "sc:Text");
        assert!(object_id.get("isArray").is_none());
        assert_eq!(size_category(999), "n<1K");
        assert_eq!(size_category(1000), "1K<n<10K");
    }
}
