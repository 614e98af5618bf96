//! JSON Schemas of the answers that must be structured (the judge's part, the drafted corpus
//! words) and the OpenAI-compatible `response_format` that carries them.
//!
//! A small model asked for "JSON" in the prompt alone answers prose far too often; a server
//! given the schema constrains its sampling to it (llama.cpp turns it into a grammar, OpenAI
//! enforces it with `strict`). So every request that expects JSON sends its schema, and part
//! names travel as enums: the model cannot answer a part the object does not have. The
//! parsers stay lenient all the same, for servers that refuse the schema
//! ([`crate::LlmClient::chat_structured`] falls back) and for answers cached before.

use serde_json::{Value, json};

/// `payload` with `response_format` asking for a JSON answer valid against `schema`.
///
/// `name` must match `^[a-zA-Z0-9_-]{1,64}$` (the OpenAI rule); `strict` asks the server to
/// enforce the schema rather than treat it as a hint, which is why every schema here lists all
/// its properties as required and allows no others (strict mode's own requirements).
pub fn with_schema(payload: &Value, name: &str, schema: &Value) -> Value {
    let mut p = payload.clone();
    p["response_format"] = json!({
        "type": "json_schema",
        "json_schema": {"name": name, "strict": true, "schema": schema},
    });
    p
}

/// Whether `payload` asks for a schema (what a server that refuses one is refused with).
pub fn has_schema(payload: &Value) -> bool {
    payload.get("response_format").is_some()
}

/// A string that is one of `parts` (any string when there are none: an empty enum is not a
/// valid schema, and the answer is checked against the parts anyway).
fn part_name(parts: &[&str]) -> Value {
    if parts.is_empty() {
        json!({"type": "string"})
    } else {
        json!({"type": "string", "enum": parts})
    }
}

fn strings() -> Value {
    json!({"type": "array", "items": {"type": "string"}})
}

fn object(properties: Value, required: &[&str]) -> Value {
    json!({
        "type": "object",
        "properties": properties,
        "required": required,
        "additionalProperties": false,
    })
}

/// The judge's answer: `{"part": <one of the object's part names>}`.
pub fn judge_schema(parts: &[String]) -> Value {
    let names: Vec<&str> = parts.iter().map(String::as_str).collect();
    object(json!({"part": part_name(&names)}), &["part"])
}

/// A category draft's answer: synonyms, hyponyms and `one_best_part` (one of `parts`).
///
/// List lengths stay in the prompt only: `maxItems` is refused by some strict servers.
pub fn category_schema(parts: &[&str]) -> Value {
    object(
        json!({
            "synonyms": strings(),
            "hyponyms": strings(),
            "one_best_part": part_name(parts),
        }),
        &["synonyms", "hyponyms", "one_best_part"],
    )
}

/// A (category, part) draft's answer: synonyms, `many`, affordances and intentions.
pub fn part_schema() -> Value {
    object(
        json!({
            "synonyms": strings(),
            "many": {"type": "boolean"},
            "affordances": strings(),
            "intentions": strings(),
        }),
        &["synonyms", "many", "affordances", "intentions"],
    )
}

/// The JSON object inside an answer (a fenced block or surrounding prose is tolerated, as a
/// server without schema support may wrap it).
pub fn json_object(content: &str) -> Option<&str> {
    let start = content.find('{')?;
    let end = content.rfind('}')?;
    (start < end).then(|| &content[start..=end])
}

/// The string field `key` of the JSON object inside `content`, if there is one.
pub fn string_field(content: &str, key: &str) -> Option<String> {
    let v: Value = serde_json::from_str(json_object(content)?).ok()?;
    v.get(key)?.as_str().map(str::to_string)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemas_are_strict_and_name_the_parts() {
        let s = judge_schema(&["handle".into(), "body".into()]);
        assert_eq!(s["properties"]["part"]["enum"], json!(["handle", "body"]));
        assert_eq!(s["additionalProperties"], json!(false));
        let c = category_schema(&["bowl", "handle"]);
        assert_eq!(c["properties"]["one_best_part"]["enum"][1], "handle");
        assert_eq!(c["required"].as_array().map(Vec::len), Some(3));
        assert_eq!(part_schema()["required"].as_array().map(Vec::len), Some(4));
        assert!(category_schema(&[])["properties"]["one_best_part"]["enum"].is_null());
        let p = with_schema(&json!({"model": "m"}), "judge_part", &s);
        assert!(has_schema(&p) && !has_schema(&json!({"model": "m"})));
        assert_eq!(p["response_format"]["json_schema"]["strict"], json!(true));
        assert_eq!(
            string_field("Sure: {\"part\": \"handle\"}", "part").as_deref(),
            Some("handle")
        );
        assert_eq!(string_field("handle", "part"), None);
    }
}
