//! Drafting corpus entries with the LLM: for a category or a (category, part) the corpus lacks
//! (typically one a source declared), ask for its words as JSON (the request carries the
//! answer's JSON Schema, part names as an enum), keep only what passes the corpus rules, and
//! render the survivors as corpus TOML for a person to review and commit.
//!
//! Drafts never go straight into a build: they are written out (`langshape draft-corpus`), a
//! user reads them, and the build reads them as any user corpus. So a build stays a function
//! of committed files, whatever the model answers.

use std::fmt::Write as _;

use serde::Deserialize;

use crate::corpus::{MissingWords, check_phrase};
use crate::llm::{LlmClient, LlmError};
use crate::structured::{category_schema, json_object, part_schema};
use crate::text::{find_any, normalize};

/// Longest answer a draft may be (a JSON object of a few short lists).
const MAX_TOKENS: u32 = 600;

const SYSTEM: &str = "You write word lists for a dataset of instructions that tell a robot which part of an object to grasp. Answer with one JSON object and nothing else.";

/// The words drafted for one category.
#[derive(Debug, Clone, PartialEq)]
pub struct CategoryDraft {
    /// The category name.
    pub name: String,
    /// Other nouns for the object.
    pub synonyms: Vec<String>,
    /// Kinds of the object.
    pub hyponyms: Vec<String>,
    /// The part a person would usually grasp it by.
    pub one_best_part: String,
}

/// The words drafted for one (category, part).
#[derive(Debug, Clone, PartialEq)]
pub struct PartDraft {
    /// The category name.
    pub category: String,
    /// The part name.
    pub part: String,
    /// Other words for the part in this category.
    pub synonyms: Vec<String>,
    /// The part usually comes several to an object.
    pub many: bool,
    /// Verb phrases of what the part is for.
    pub affordances: Vec<String>,
    /// First-person clauses of why one would grasp it.
    pub intentions: Vec<String>,
}

/// What one drafting pass gives: entries that passed the rules and those that did not.
#[derive(Debug, Clone, Default)]
pub struct Drafts {
    /// Category entries that passed.
    pub categories: Vec<CategoryDraft>,
    /// (category, part) entries that passed.
    pub parts: Vec<PartDraft>,
    /// `(entry, why)` of every entry that could not be drafted.
    pub rejected: Vec<(String, String)>,
    /// Answers served from the cache rather than the server.
    pub cache_hits: u64,
}

#[derive(Deserialize)]
struct CategoryAnswer {
    #[serde(default)]
    synonyms: Vec<String>,
    #[serde(default)]
    hyponyms: Vec<String>,
    one_best_part: String,
}

#[derive(Deserialize)]
struct PartAnswer {
    #[serde(default)]
    synonyms: Vec<String>,
    #[serde(default)]
    many: bool,
    affordances: Vec<String>,
    intentions: Vec<String>,
}

/// The prompt for a category's words.
pub fn category_prompt(category: &str, parts: &[&str]) -> String {
    format!(
        "Object category: \"{category}\". Its parts: {}.\nReply with JSON: {{\"synonyms\": [up to 4 other nouns for a {category}], \"hyponyms\": [up to 6 kinds of {category}], \"one_best_part\": the part a person would usually grasp a {category} by, one of: {}}}. Every word singular, lower case.",
        parts.join(", "),
        parts.join(", ")
    )
}

/// The prompt for one part's words.
pub fn part_prompt(category: &str, part: &str) -> String {
    format!(
        "Object: a {category}. Part: its {part}.\nReply with JSON: {{\"synonyms\": [up to 3 other words for the {part} of a {category}, never naming the object], \"many\": true if a {category} usually has several of them, \"affordances\": [4 verb phrases, lower case, of what a person does with the object when holding it by this part, that read after \"to\" as in \"so I can ...\"], \"intentions\": [4 first-person clauses starting with \"I\" saying why a person wants to hold it there]}}. Affordances and intentions never name the object or any of its parts, and have no final punctuation."
    )
}

/// Lower-cases and trims words, keeping the well-formed ones once each.
fn clean_words(words: Vec<String>, not: &[String]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for w in words {
        let w = normalize(w.trim());
        let ok = !w.is_empty()
            && w.chars()
                .all(|c| c.is_ascii_lowercase() || c == ' ' || c == '-' || c == '\'')
            && w.len() <= 40;
        if ok && !out.contains(&w) && !not.contains(&w) {
            out.push(w);
        }
    }
    out
}

/// Keeps the phrases that pass the corpus rules and name no object or part word.
fn clean_phrases(phrases: Vec<String>, intention: bool, banned: &[String]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for p in phrases {
        let p = p.trim().trim_end_matches(['.', '!', ';', ',']).to_string();
        let p = if intention {
            p
        } else {
            // "To open the lid" and "open the lid" mean the same after "so I can".
            let lower_first: String = p
                .chars()
                .next()
                .map(|c| c.to_ascii_lowercase())
                .into_iter()
                .chain(p.chars().skip(1))
                .collect();
            lower_first
                .strip_prefix("to ")
                .map(str::to_string)
                .unwrap_or(lower_first)
        };
        if check_phrase("draft", "draft", &p, intention).is_err() {
            continue;
        }
        if find_any(&normalize(&p), banned).is_some() || out.contains(&p) {
            continue;
        }
        out.push(p);
    }
    out
}

/// Asks the model for every missing entry. `object_words` and `part_words` are the corpus's
/// vocabularies (normalized, with plurals): drafted phrases may name none of them, nor the
/// drafted words themselves.
pub fn draft(
    client: &LlmClient,
    missing: &MissingWords,
    parts_of: &dyn Fn(&str) -> Vec<&'static str>,
    object_words: &[String],
    part_words: &[String],
) -> Drafts {
    let mut out = Drafts::default();
    let ask = |prompt: &str,
               schema: (&str, serde_json::Value),
               out: &mut Drafts|
     -> Result<String, LlmError> {
        let mut payload = client.payload(SYSTEM, prompt);
        payload["max_tokens"] = serde_json::json!(MAX_TOKENS);
        let a = client.chat_structured(&payload, schema.0, &schema.1)?;
        if a.from_cache {
            out.cache_hits += 1;
        }
        Ok(a.content)
    };
    let mut banned: Vec<String> = object_words.iter().chain(part_words).cloned().collect();
    for c in &missing.categories {
        let parts = parts_of(c);
        let entry = format!("category `{c}`");
        let schema = ("category_words", category_schema(&parts));
        let answer = match ask(&category_prompt(c, &parts), schema, &mut out) {
            Ok(a) => a,
            Err(e) => {
                out.rejected
                    .push((entry, format!("the LLM gave no answer: {e}")));
                continue;
            }
        };
        let parsed =
            json_object(&answer).and_then(|j| serde_json::from_str::<CategoryAnswer>(j).ok());
        let Some(a) = parsed else {
            out.rejected
                .push((entry, "the answer is not the JSON asked for".into()));
            continue;
        };
        let best = normalize(a.one_best_part.trim());
        if !parts.contains(&best.as_str()) {
            out.rejected.push((
                entry,
                format!(
                    "one_best_part `{best}` is not one of its parts ({})",
                    parts.join(", ")
                ),
            ));
            continue;
        }
        let name = vec![c.clone()];
        let synonyms = clean_words(a.synonyms, &name);
        let hyponyms = clean_words(a.hyponyms, &name);
        for w in name.iter().chain(&synonyms).chain(&hyponyms) {
            banned.push(normalize(w));
            banned.push(crate::text::plural(&normalize(w)));
        }
        out.categories.push(CategoryDraft {
            name: c.clone(),
            synonyms,
            hyponyms,
            one_best_part: best,
        });
    }
    for (_, p) in &missing.parts {
        banned.push(normalize(p));
        banned.push(crate::text::plural(&normalize(p)));
    }
    for (c, p) in &missing.parts {
        let entry = format!("entry ({c}, {p})");
        let answer = match ask(&part_prompt(c, p), ("part_words", part_schema()), &mut out) {
            Ok(a) => a,
            Err(e) => {
                out.rejected
                    .push((entry, format!("the LLM gave no answer: {e}")));
                continue;
            }
        };
        let parsed = json_object(&answer).and_then(|j| serde_json::from_str::<PartAnswer>(j).ok());
        let Some(a) = parsed else {
            out.rejected
                .push((entry, "the answer is not the JSON asked for".into()));
            continue;
        };
        let synonyms: Vec<String> = clean_words(a.synonyms, std::slice::from_ref(p))
            .into_iter()
            .filter(|w| find_any(w, object_words).is_none() && !w.contains(c.as_str()))
            .collect();
        let affordances = clean_phrases(a.affordances, false, &banned);
        let intentions = clean_phrases(a.intentions, true, &banned);
        if affordances.len() < 2 || intentions.len() < 2 {
            out.rejected.push((
                entry,
                format!(
                    "only {} affordances and {} intentions passed the corpus rules (2 of each needed)",
                    affordances.len(),
                    intentions.len()
                ),
            ));
            continue;
        }
        out.parts.push(PartDraft {
            category: c.clone(),
            part: p.clone(),
            synonyms,
            many: a.many,
            affordances,
            intentions,
        });
    }
    out
}

fn quoted(words: &[String]) -> String {
    let items: Vec<String> = words
        .iter()
        .map(|w| toml::Value::String(w.clone()).to_string())
        .collect();
    format!("[{}]", items.join(", "))
}

/// `categories.toml` entries of the drafts (appendable to an existing file).
pub fn categories_toml(drafts: &[CategoryDraft]) -> String {
    let mut s = String::new();
    for d in drafts {
        let _ = writeln!(
            s,
            "\n[[category]]\nname = {}\nsynonyms = {}\nhyponyms = {}\none_best_part = {}",
            toml::Value::String(d.name.clone()),
            quoted(&d.synonyms),
            quoted(&d.hyponyms),
            toml::Value::String(d.one_best_part.clone()),
        );
    }
    s
}

/// `affordances.toml` entries of the drafts (appendable to an existing file).
pub fn affordances_toml(drafts: &[PartDraft]) -> String {
    let mut s = String::new();
    for d in drafts {
        let _ = writeln!(
            s,
            "\n[[entry]]\ncategory = {}\npart = {}\nsynonyms = {}\nmany = {}\naffordances = {}\nintentions = {}",
            toml::Value::String(d.category.clone()),
            toml::Value::String(d.part.clone()),
            quoted(&d.synonyms),
            d.many,
            quoted(&d.affordances),
            quoted(&d.intentions),
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn answers_are_cleaned_to_the_corpus_rules() {
        assert_eq!(json_object("```json\n{\"a\": 1}\n```"), Some("{\"a\": 1}"));
        let banned = vec!["hammer".to_string(), "handle".to_string()];
        let kept = clean_phrases(
            vec![
                "To drive a nail into the wall.".into(),
                "swing the hammer".into(),
                "lift it by the handle".into(),
                "pull out a bent nail".into(),
                "pull out a bent nail".into(),
            ],
            false,
            &banned,
        );
        assert_eq!(kept, ["drive a nail into the wall", "pull out a bent nail"]);
        let intents = clean_phrases(
            vec!["I need to hang a picture".into(), "hang a shelf".into()],
            true,
            &banned,
        );
        assert_eq!(intents, ["I need to hang a picture"]);
        assert_eq!(
            clean_words(vec![" Mallet ".into(), "mallet".into(), "x/y".into()], &[]),
            ["mallet"]
        );
    }

    #[test]
    fn drafts_render_as_corpus_toml() {
        let c = categories_toml(&[CategoryDraft {
            name: "hammer".into(),
            synonyms: vec!["mallet".into()],
            hyponyms: vec!["claw hammer".into()],
            one_best_part: "handle".into(),
        }]);
        let v: toml::Value = toml::from_str(&c).unwrap();
        assert_eq!(v["category"][0]["one_best_part"].as_str(), Some("handle"));
        let a = affordances_toml(&[PartDraft {
            category: "hammer".into(),
            part: "head".into(),
            synonyms: vec![],
            many: false,
            affordances: vec!["drive a \"nail\"".into(), "b".into()],
            intentions: vec!["I x".into(), "I y".into()],
        }]);
        let v: toml::Value = toml::from_str(&a).unwrap();
        assert_eq!(
            v["entry"][0]["affordances"][0].as_str(),
            Some("drive a \"nail\"")
        );
    }
}
