//! The `splits` table: one row per (object, part) with its part-wise and object-wise 8:1:1
//! assignment and its role in each of the paper's two compositional-generalisation subsets.

use std::sync::Arc;

use arrow::array::{Array, ArrayRef, RecordBatch, StringArray, UInt8Array};
use arrow::datatypes::{DataType, Schema, SchemaRef};

use crate::arrow_util::{col, f};
use crate::tables::TableError;

/// Values of `part_wise` and `object_wise`.
pub const SPLIT_NAMES: [&str; 3] = ["train", "val", "test"];

/// Values of the compositional columns (null: the key is in neither training set nor the test
/// set of that subset).
pub const COMPOSITIONAL_ROLES: [&str; 3] = ["related_train", "non_related_train", "test"];

/// One row of `splits`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SplitRecord {
    /// `<synset>/<model_id>` of the object.
    pub object_id: String,
    /// The object's category (lower case).
    pub category: String,
    /// Global part label (0..49).
    pub part_label: u8,
    /// The part's name (its part-wise group).
    pub part_name: String,
    /// train / val / test, 8:1:1 within the key's part name (35 groups).
    pub part_wise: String,
    /// train / val / test, 8:1:1 within the object's category (16 groups); every part of an
    /// object shares it.
    pub object_wise: String,
    /// chair, laptop, skateboard -> table (leg, top).
    pub compositional_table: Option<String>,
    /// guitar, pistol -> mug (body, handle).
    pub compositional_mug: Option<String>,
}

/// Schema of the `splits` table.
pub fn splits_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        f("object_id", DataType::Utf8, false),
        f("category", DataType::Utf8, false),
        f("part_label", DataType::UInt8, false),
        f("part_name", DataType::Utf8, false),
        f("part_wise", DataType::Utf8, false),
        f("object_wise", DataType::Utf8, false),
        f("compositional_table", DataType::Utf8, true),
        f("compositional_mug", DataType::Utf8, true),
    ]))
}

/// The rows as a batch of [`splits_schema`].
pub fn splits_to_batch(rows: &[SplitRecord]) -> Result<RecordBatch, TableError> {
    let s = |g: fn(&SplitRecord) -> &str| -> ArrayRef {
        Arc::new(StringArray::from_iter_values(rows.iter().map(g)))
    };
    let o = |g: fn(&SplitRecord) -> Option<&str>| -> ArrayRef {
        Arc::new(rows.iter().map(g).collect::<StringArray>())
    };
    let cols: Vec<ArrayRef> = vec![
        s(|r| &r.object_id),
        s(|r| &r.category),
        Arc::new(UInt8Array::from_iter_values(
            rows.iter().map(|r| r.part_label),
        )),
        s(|r| &r.part_name),
        s(|r| &r.part_wise),
        s(|r| &r.object_wise),
        o(|r| r.compositional_table.as_deref()),
        o(|r| r.compositional_mug.as_deref()),
    ];
    Ok(RecordBatch::try_new(splits_schema(), cols)?)
}

/// The rows of a `splits` batch; fails on a missing or mistyped column.
pub fn splits_from_batch(b: &RecordBatch) -> Result<Vec<SplitRecord>, TableError> {
    let s = |name: &'static str| col::<StringArray>(b, name, "utf8");
    let (object_id, category, part_name) = (s("object_id")?, s("category")?, s("part_name")?);
    let (part_wise, object_wise) = (s("part_wise")?, s("object_wise")?);
    let (ct, cm) = (s("compositional_table")?, s("compositional_mug")?);
    let part_label = col::<UInt8Array>(b, "part_label", "uint8")?;
    let opt = |a: &StringArray, i: usize| a.is_valid(i).then(|| a.value(i).to_string());
    Ok((0..b.num_rows())
        .map(|i| SplitRecord {
            object_id: object_id.value(i).to_string(),
            category: category.value(i).to_string(),
            part_label: part_label.value(i),
            part_name: part_name.value(i).to_string(),
            part_wise: part_wise.value(i).to_string(),
            object_wise: object_wise.value(i).to_string(),
            compositional_table: opt(ct, i),
            compositional_mug: opt(cm, i),
        })
        .collect())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn round_trip_keeps_nulls() {
        let r = SplitRecord {
            object_id: "04379243/t1".into(),
            category: "table".into(),
            part_label: 48,
            part_name: "leg".into(),
            part_wise: "val".into(),
            object_wise: "train".into(),
            compositional_table: Some("test".into()),
            compositional_mug: None,
        };
        let b = splits_to_batch(std::slice::from_ref(&r)).unwrap();
        assert_eq!(b.schema(), splits_schema());
        assert_eq!(splits_from_batch(&b).unwrap(), vec![r]);
    }
}
