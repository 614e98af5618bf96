//! The `language` table: one row per generated sentence about one part of one object, with the
//! template, sentence kind and language mode behind it, the slot values it was filled with and
//! which generator wrote its final text.

use std::sync::Arc;

use arrow::array::{Array, ArrayRef, BooleanArray, RecordBatch, StringArray, UInt8Array};
use arrow::datatypes::{DataType, Schema, SchemaRef};

use crate::arrow_util::{col, f};
use crate::tables::TableError;

/// One sentence of the `language` table.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LanguageRecord {
    /// `<synset>/<model_id>` of the object the sentence is about.
    pub object_id: String,
    /// The object's category (lower case).
    pub category: String,
    /// Global part label (0..49) the sentence refers to.
    pub part_label: u8,
    /// One of the 35 part names (or a part name of a declared category).
    pub part_name: String,
    /// `<object_id>:<part_label>:<mode>:<k>`, unique in the dataset.
    pub sentence_id: String,
    /// Template the sentence was filled from.
    pub template_id: String,
    /// imperative, interrogative, declarative, conditional, descriptive or fragment.
    pub kind: String,
    /// The language mode the sentence was generated for and checked against.
    pub mode: String,
    /// The final sentence.
    pub text: String,
    /// The words each slot was filled with (null where the template has no such slot).
    pub slot_object: Option<String>,
    /// Word filled into the part slot.
    pub slot_part: Option<String>,
    /// Affordance filled into the affordance slot.
    pub slot_affordance: Option<String>,
    /// Intention filled into the intention slot.
    pub slot_intention: Option<String>,
    /// `offline`, or the model name when an LLM rewrite was accepted.
    pub generator: String,
    /// SHA-256 of the rewrite request payload (null when no LLM was asked).
    pub request_hash: Option<String>,
    /// Why an LLM rewrite was not used and the offline text was kept.
    pub fallback: Option<String>,
    /// The part the LLM judge named for the final text, where the judge ran and answered.
    pub judge_part: Option<String>,
    /// Whether the judge named the sentence's part.
    pub judge_agrees: Option<bool>,
    /// SHA-256 of the judge request payload.
    pub judge_request_hash: Option<String>,
}

/// Schema of the `language` table.
pub fn language_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        f("object_id", DataType::Utf8, false),
        f("category", DataType::Utf8, false),
        f("part_label", DataType::UInt8, false),
        f("part_name", DataType::Utf8, false),
        f("sentence_id", DataType::Utf8, false),
        f("template_id", DataType::Utf8, false),
        f("kind", DataType::Utf8, false),
        f("mode", DataType::Utf8, false),
        f("text", DataType::Utf8, false),
        f("slot_object", DataType::Utf8, true),
        f("slot_part", DataType::Utf8, true),
        f("slot_affordance", DataType::Utf8, true),
        f("slot_intention", DataType::Utf8, true),
        f("generator", DataType::Utf8, false),
        f("request_hash", DataType::Utf8, true),
        f("fallback", DataType::Utf8, true),
        f("judge_part", DataType::Utf8, true),
        f("judge_agrees", DataType::Boolean, true),
        f("judge_request_hash", DataType::Utf8, true),
    ]))
}

/// The rows as a batch of [`language_schema`].
pub fn language_to_batch(rows: &[LanguageRecord]) -> Result<RecordBatch, TableError> {
    let s = |g: fn(&LanguageRecord) -> &str| -> ArrayRef {
        Arc::new(StringArray::from_iter_values(rows.iter().map(g)))
    };
    let o = |g: fn(&LanguageRecord) -> Option<&str>| -> ArrayRef {
        Arc::new(rows.iter().map(g).collect::<StringArray>())
    };
    let cols: Vec<ArrayRef> = vec![
        s(|r| &r.object_id),
        s(|r| &r.category),
        Arc::new(UInt8Array::from_iter_values(
            rows.iter().map(|r| r.part_label),
        )),
        s(|r| &r.part_name),
        s(|r| &r.sentence_id),
        s(|r| &r.template_id),
        s(|r| &r.kind),
        s(|r| &r.mode),
        s(|r| &r.text),
        o(|r| r.slot_object.as_deref()),
        o(|r| r.slot_part.as_deref()),
        o(|r| r.slot_affordance.as_deref()),
        o(|r| r.slot_intention.as_deref()),
        s(|r| &r.generator),
        o(|r| r.request_hash.as_deref()),
        o(|r| r.fallback.as_deref()),
        o(|r| r.judge_part.as_deref()),
        Arc::new(
            rows.iter()
                .map(|r| r.judge_agrees)
                .collect::<BooleanArray>(),
        ),
        o(|r| r.judge_request_hash.as_deref()),
    ];
    Ok(RecordBatch::try_new(language_schema(), cols)?)
}

/// The rows of a `language` batch; fails on a missing or mistyped column.
pub fn language_from_batch(b: &RecordBatch) -> Result<Vec<LanguageRecord>, TableError> {
    let s = |name: &'static str| col::<StringArray>(b, name, "utf8");
    let (object_id, category, part_name) = (s("object_id")?, s("category")?, s("part_name")?);
    let (sentence_id, template_id, kind) = (s("sentence_id")?, s("template_id")?, s("kind")?);
    let (mode, text, generator) = (s("mode")?, s("text")?, s("generator")?);
    let (so, sp, sa, si) = (
        s("slot_object")?,
        s("slot_part")?,
        s("slot_affordance")?,
        s("slot_intention")?,
    );
    let (rh, fb, jp, jh) = (
        s("request_hash")?,
        s("fallback")?,
        s("judge_part")?,
        s("judge_request_hash")?,
    );
    let part_label = col::<UInt8Array>(b, "part_label", "uint8")?;
    let judge_agrees = col::<BooleanArray>(b, "judge_agrees", "bool")?;
    let opt = |a: &StringArray, i: usize| a.is_valid(i).then(|| a.value(i).to_string());
    Ok((0..b.num_rows())
        .map(|i| LanguageRecord {
            object_id: object_id.value(i).to_string(),
            category: category.value(i).to_string(),
            part_label: part_label.value(i),
            part_name: part_name.value(i).to_string(),
            sentence_id: sentence_id.value(i).to_string(),
            template_id: template_id.value(i).to_string(),
            kind: kind.value(i).to_string(),
            mode: mode.value(i).to_string(),
            text: text.value(i).to_string(),
            slot_object: opt(so, i),
            slot_part: opt(sp, i),
            slot_affordance: opt(sa, i),
            slot_intention: opt(si, i),
            generator: generator.value(i).to_string(),
            request_hash: opt(rh, i),
            fallback: opt(fb, i),
            judge_part: opt(jp, i),
            judge_agrees: judge_agrees.is_valid(i).then(|| judge_agrees.value(i)),
            judge_request_hash: opt(jh, i),
        })
        .collect())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn round_trip_keeps_nulls() {
        let r = LanguageRecord {
            object_id: "03797390/m1".into(),
            category: "mug".into(),
            part_label: 36,
            part_name: "handle".into(),
            sentence_id: "03797390/m1:36:known_all:0".into(),
            template_id: "imp-001".into(),
            kind: "imperative".into(),
            mode: "known_all".into(),
            text: "Pick up the mug by the handle so I can carry it to the sofa.".into(),
            slot_object: Some("mug".into()),
            slot_part: Some("handle".into()),
            slot_affordance: Some("carry it to the sofa".into()),
            slot_intention: None,
            generator: "offline".into(),
            request_hash: None,
            fallback: None,
            judge_part: None,
            judge_agrees: Some(true),
            judge_request_hash: None,
        };
        let b = language_to_batch(std::slice::from_ref(&r)).unwrap();
        assert_eq!(b.schema(), language_schema());
        assert_eq!(language_from_batch(&b).unwrap(), vec![r]);
    }
}
