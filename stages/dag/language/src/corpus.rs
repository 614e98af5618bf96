//! The corpus files (`categories.toml`, `parts.toml`, `affordances.toml`): parsing, merging
//! a user's corpus into the built-in one, and the checks that every category and part the
//! process knows (built-in and declared) has its words.
//!
//! A user corpus is a folder holding any of the three files in the built-in format. Its
//! entries add to the built-in ones; an entry the built-in corpus already has is an error
//! (naming the user's file), so a merge never silently changes a built-in word.

use std::collections::{BTreeMap, BTreeSet};

use langshape_schema::{PART_NAMES, categories, category_by_name, part_names};
use serde::Deserialize;

use crate::LanguageError;
use crate::data::{CategoryWords, PartWords, bad, check_word, parse, vocab_of};
use crate::text::normalize;

/// The three corpus file names.
pub const CORPUS_FILES: [&str; 3] = ["categories.toml", "parts.toml", "affordances.toml"];

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CategoryEntry {
    name: String,
    synonyms: Vec<String>,
    hyponyms: Vec<String>,
    one_best_part: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CategoriesFile {
    #[serde(default)]
    category: Vec<CategoryEntry>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PartEntry {
    name: String,
    synonyms: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PartsFile {
    #[serde(default)]
    part: Vec<PartEntry>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AffordanceEntry {
    category: String,
    part: String,
    #[serde(default)]
    many: bool,
    #[serde(default)]
    synonyms: Vec<String>,
    affordances: Vec<String>,
    intentions: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AffordancesFile {
    #[serde(default)]
    entry: Vec<AffordanceEntry>,
}

/// One corpus: its three files as (path, contents), any of them absent for a user corpus.
#[derive(Debug, Clone, Default)]
pub struct CorpusFiles<'a> {
    /// `categories.toml`.
    pub categories: Option<(&'a str, &'a str)>,
    /// `parts.toml`.
    pub parts: Option<(&'a str, &'a str)>,
    /// `affordances.toml`.
    pub affordances: Option<(&'a str, &'a str)>,
}

impl<'a> CorpusFiles<'a> {
    /// Sorts (path, contents) pairs by file name; any other `.toml` under a corpus folder is
    /// an error, since a misnamed file would otherwise be ignored.
    pub fn pick(files: &'a [(String, String)]) -> Result<Self, LanguageError> {
        let mut out = CorpusFiles::default();
        for (path, text) in files {
            let name = path.replace('\\', "/");
            let name = name.rsplit('/').next().unwrap_or_default();
            let slot = match name {
                "categories.toml" => &mut out.categories,
                "parts.toml" => &mut out.parts,
                "affordances.toml" => &mut out.affordances,
                _ => {
                    return Err(bad(
                        path,
                        "(file)",
                        format!(
                            "is not a corpus file (expected {})",
                            CORPUS_FILES.join(", ")
                        ),
                    ));
                }
            };
            *slot = Some((path.as_str(), text.as_str()));
        }
        Ok(out)
    }
}

/// The merged words, before the coverage checks.
pub(crate) struct Corpus {
    pub(crate) categories: BTreeMap<String, CategoryWords>,
    pub(crate) parts: BTreeMap<(String, String), PartWords>,
    pub(crate) all_object_vocab: Vec<String>,
    /// The file each kind of entry is reported against: the built-in one.
    files: [String; 3],
}

/// What a corpus lacks for the categories this process knows.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct MissingWords {
    /// Categories without a `[[category]]` entry.
    pub categories: Vec<String>,
    /// (category, part name) without an affordances `[[entry]]`.
    pub parts: Vec<(String, String)>,
}

impl MissingWords {
    /// Whether nothing is missing.
    pub fn is_empty(&self) -> bool {
        self.categories.is_empty() && self.parts.is_empty()
    }
}

/// Parses the built-in corpus and merges the user's into it.
pub(crate) fn parse_corpus(
    builtin: &CorpusFiles<'_>,
    user: &CorpusFiles<'_>,
) -> Result<Corpus, LanguageError> {
    fn need<'f>(
        f: Option<(&'f str, &'f str)>,
        name: &str,
    ) -> Result<(&'f str, &'f str), LanguageError> {
        f.ok_or_else(|| bad(&format!("corpus/{name}"), "(file)", "is missing"))
    }
    let cat_b = need(builtin.categories, "categories.toml")?;
    let part_b = need(builtin.parts, "parts.toml")?;
    let aff_b = need(builtin.affordances, "affordances.toml")?;
    let mut part_syn = BTreeMap::new();
    for f in [Some(part_b), user.parts].into_iter().flatten() {
        add_part_synonyms(f, &mut part_syn)?;
    }
    if let Some(missing) = PART_NAMES.iter().find(|n| !part_syn.contains_key(**n)) {
        return Err(bad(part_b.0, format!("part `{missing}`"), "is missing"));
    }
    let mut cats = BTreeMap::new();
    for f in [Some(cat_b), user.categories].into_iter().flatten() {
        add_categories(f, &mut cats)?;
    }
    let all_object_vocab = {
        let forms: Vec<String> = cats.values().flat_map(|c| c.forms.clone()).collect();
        vocab_of(&forms)
    };
    let mut parts = BTreeMap::new();
    for f in [Some(aff_b), user.affordances].into_iter().flatten() {
        add_affordances(f, &part_syn, &all_object_vocab, &mut parts)?;
    }
    Ok(Corpus {
        categories: cats,
        parts,
        all_object_vocab,
        files: [
            cat_b.0.to_string(),
            part_b.0.to_string(),
            aff_b.0.to_string(),
        ],
    })
}

impl Corpus {
    /// What the corpus lacks for every category this process knows.
    pub(crate) fn missing(&self) -> MissingWords {
        let mut m = MissingWords::default();
        for c in categories() {
            if !self.categories.contains_key(c.name) {
                m.categories.push(c.name.to_string());
            }
            let mut seen = BTreeSet::new();
            for p in c.parts {
                let key = (c.name.to_string(), (*p).to_string());
                if seen.insert(*p) && !self.parts.contains_key(&key) {
                    m.parts.push(key);
                }
            }
        }
        m
    }

    /// Every category and every (category, part) has words, or an error naming the first
    /// that lacks them and the fix.
    pub(crate) fn check_coverage(&self) -> Result<(), LanguageError> {
        let m = self.missing();
        let fix = "add it to a user corpus (a folder named by [language] corpus, in the format of the built-in corpus/), or draft it with `langshape draft-corpus MANIFEST` and [language.llm]";
        if let Some(c) = m.categories.first() {
            return Err(bad(
                &self.files[0],
                format!("category `{c}`"),
                format!("is missing: {fix}"),
            ));
        }
        if let Some((c, p)) = m.parts.first() {
            return Err(bad(
                &self.files[2],
                format!("entry ({c}, {p})"),
                format!("is missing: {fix}"),
            ));
        }
        Ok(())
    }
}

/// One `parts.toml`: part names the process knows, each with its synonyms, each once.
fn add_part_synonyms(
    (file, text): (&str, &str),
    part_syn: &mut BTreeMap<String, Vec<String>>,
) -> Result<(), LanguageError> {
    let parts_file: PartsFile = parse(file, text)?;
    let known = part_names();
    for p in parts_file.part {
        let entry = format!("part `{}`", p.name);
        if !known.contains(&p.name.as_str()) {
            return Err(bad(
                file,
                entry,
                "is not a part name of any known category (ShapeNet-part's 35 or a declared category's)",
            ));
        }
        for w in &p.synonyms {
            check_word(file, &entry, w)?;
        }
        if part_syn.insert(p.name.clone(), p.synonyms).is_some() {
            return Err(bad(
                file,
                entry,
                "is listed twice (or already in the built-in corpus)",
            ));
        }
    }
    Ok(())
}

/// One `categories.toml`: known categories, each best part one of its own, each once.
fn add_categories(
    (file, text): (&str, &str),
    categories: &mut BTreeMap<String, CategoryWords>,
) -> Result<(), LanguageError> {
    let cats_file: CategoriesFile = parse(file, text)?;
    for c in cats_file.category {
        let entry = format!("category `{}`", c.name);
        let Some(schema) = category_by_name(&c.name).filter(|s| s.name == c.name) else {
            return Err(bad(
                file,
                entry,
                "is neither a ShapeNet-part category nor one the source declares",
            ));
        };
        if !schema.parts.contains(&c.one_best_part.as_str()) {
            return Err(bad(
                file,
                entry,
                format!(
                    "one_best_part `{}` is not a part of it ({})",
                    c.one_best_part,
                    schema.parts.join(", ")
                ),
            ));
        }
        let mut forms = vec![c.name.clone()];
        for w in c.synonyms.iter().chain(&c.hyponyms) {
            check_word(file, &entry, w)?;
            if !forms.contains(w) {
                forms.push(w.clone());
            }
        }
        let words = CategoryWords {
            vocab: vocab_of(&forms),
            forms,
            one_best_part: c.one_best_part,
        };
        if categories.insert(c.name.clone(), words).is_some() {
            return Err(bad(
                file,
                entry,
                "is listed twice (or already in the built-in corpus)",
            ));
        }
    }
    Ok(())
}

/// One `affordances.toml`: one entry per (category, part name), each once.
fn add_affordances(
    (file, text): (&str, &str),
    part_syn: &BTreeMap<String, Vec<String>>,
    all_object_vocab: &[String],
    parts: &mut BTreeMap<(String, String), PartWords>,
) -> Result<(), LanguageError> {
    let aff: AffordancesFile = parse(file, text)?;
    for e in aff.entry {
        let entry = format!("entry ({}, {})", e.category, e.part);
        let key = (e.category.clone(), e.part.clone());
        let words = part_words(file, &entry, e, part_syn, all_object_vocab)?;
        if parts.insert(key, words).is_some() {
            return Err(bad(
                file,
                entry,
                "is listed twice (or already in the built-in corpus)",
            ));
        }
    }
    Ok(())
}

/// The words of one affordance entry: its part's name and synonyms (from `parts.toml` and
/// the entry), none containing an object word, and at least two well-formed affordances and
/// intentions.
fn part_words(
    aff_file: &str,
    entry: &str,
    e: AffordanceEntry,
    part_syn: &BTreeMap<String, Vec<String>>,
    all_object_vocab: &[String],
) -> Result<PartWords, LanguageError> {
    let Some(schema) = category_by_name(&e.category).filter(|s| s.name == e.category) else {
        return Err(bad(aff_file, entry, "names an unknown category"));
    };
    if !schema.parts.contains(&e.part.as_str()) {
        return Err(bad(
            aff_file,
            entry,
            format!(
                "`{}` is not a part of {} ({})",
                e.part,
                e.category,
                schema.parts.join(", ")
            ),
        ));
    }
    let mut forms = vec![e.part.clone()];
    for w in part_syn
        .get(&e.part)
        .into_iter()
        .flatten()
        .chain(&e.synonyms)
    {
        check_word(aff_file, entry, w)?;
        if !forms.contains(w) {
            forms.push(w.clone());
        }
    }
    // A part synonym that contains an object word would leak the object in the
    // modes that hide it; the schema's own part names are exempt (the earphone's
    // `earphone`), the generator then picks another form.
    for w in forms.iter().skip(1) {
        if let Some(o) = crate::text::find_any(&normalize(w), all_object_vocab) {
            return Err(bad(
                aff_file,
                entry,
                format!("part word `{w}` contains the object word `{o}`"),
            ));
        }
    }
    if e.affordances.len() < 2 || e.intentions.len() < 2 {
        return Err(bad(
            aff_file,
            entry,
            "needs at least 2 affordances and 2 intentions",
        ));
    }
    for a in &e.affordances {
        check_phrase(aff_file, entry, a, false)?;
    }
    for i in &e.intentions {
        check_phrase(aff_file, entry, i, true)?;
    }
    Ok(PartWords {
        file: aff_file.to_string(),
        vocab: vocab_of(&forms),
        forms,
        many: e.many,
        affordances: e.affordances,
        intentions: e.intentions,
    })
}

/// An affordance (a lower-case verb phrase) or an intention (`I ...`): well spaced, without
/// final punctuation or braces, and free of the surface problems the generator rejects.
pub(crate) fn check_phrase(
    file: &str,
    entry: &str,
    p: &str,
    intention: bool,
) -> Result<(), LanguageError> {
    if p.trim().is_empty() || p != p.trim() || p.contains("  ") || p.chars().any(char::is_control) {
        return Err(bad(file, entry, format!("`{p}` is empty or badly spaced")));
    }
    if p.ends_with(['.', '?', '!', ',', ';']) || p.contains(['{', '}']) {
        return Err(bad(
            file,
            entry,
            format!("`{p}` ends in punctuation or has braces"),
        ));
    }
    if intention {
        if !(p.starts_with("I ") || p.starts_with("I'")) {
            return Err(bad(
                file,
                entry,
                format!("intention `{p}` must start with `I`"),
            ));
        }
    } else if !p.starts_with(|c: char| c.is_ascii_lowercase()) {
        return Err(bad(
            file,
            entry,
            format!("affordance `{p}` must start with a lower-case verb"),
        ));
    }
    if let Some(problem) = crate::text::surface_problem(p) {
        return Err(bad(file, entry, format!("`{p}` {problem}")));
    }
    Ok(())
}
