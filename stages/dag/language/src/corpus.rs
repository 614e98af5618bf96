//! The corpus files (`categories.toml`, `parts.toml`, `affordances.toml`): parsing, merging
//! a user's corpus into the built-in one, and the checks that every category and part the
//! process knows (built-in and declared) has its words.
//!
//! A user corpus is a folder holding any of the three files in the built-in format. Its
//! entries add to the built-in ones; an entry the built-in corpus already has is an error
//! (naming the user's file), so a merge never silently changes a built-in word.
//!
//! The checks go on past a broken rule: every violation of every file is collected and
//! reported in one error, so a corpus with three bad words is fixed in one round instead of
//! three builds.

use std::collections::btree_map::Entry;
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

/// The rule violations found so far, in the order checked: the checks record each one and go
/// on, and [`Violations::finish`] turns them into one error.
#[derive(Debug, Default)]
pub(crate) struct Violations {
    found: Vec<LanguageError>,
    /// A file that does not parse hides its entries; what they would have covered is then
    /// not reported missing, since the parse error is the one to fix.
    unparsed: bool,
}

impl Violations {
    /// Records a violation.
    pub(crate) fn push(&mut self, e: LanguageError) {
        self.found.push(e);
    }

    /// Records `r`'s violation, if any; whether `r` passed.
    pub(crate) fn check(&mut self, r: Result<(), LanguageError>) -> bool {
        match r {
            Ok(()) => true,
            Err(e) => {
                self.push(e);
                false
            }
        }
    }

    /// `text` parsed as `T`, or `None` with the parse error recorded.
    fn parse<T: serde::de::DeserializeOwned>(&mut self, file: &str, text: &str) -> Option<T> {
        match parse(file, text) {
            Ok(t) => Some(t),
            Err(e) => {
                self.push(e);
                self.unparsed = true;
                None
            }
        }
    }

    /// Nothing found, the one violation as it is, or [`LanguageError::Corpus`] listing all.
    pub(crate) fn finish(self) -> Result<(), LanguageError> {
        let mut found = self.found;
        match found.len() {
            0 => Ok(()),
            1 => Err(found.remove(0)),
            _ => Err(LanguageError::Corpus(found)),
        }
    }
}

/// The lines of [`LanguageError::Corpus`]: one violation per line, indented under the count.
pub(crate) fn listing(found: &[LanguageError]) -> String {
    found.iter().map(|e| format!("\n  {e}")).collect()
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

/// Parses the built-in corpus and merges the user's into it. A built-in file that is absent
/// is an error at once; every rule an entry breaks is recorded in `v` and the checks go on.
pub(crate) fn parse_corpus(
    builtin: &CorpusFiles<'_>,
    user: &CorpusFiles<'_>,
    v: &mut Violations,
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
        add_part_synonyms(f, &mut part_syn, v);
    }
    if !v.unparsed {
        for missing in PART_NAMES.iter().filter(|n| !part_syn.contains_key(**n)) {
            v.push(bad(part_b.0, format!("part `{missing}`"), "is missing"));
        }
    }
    let mut cats = BTreeMap::new();
    for f in [Some(cat_b), user.categories].into_iter().flatten() {
        add_categories(f, &mut cats, v);
    }
    let all_object_vocab = {
        let forms: Vec<String> = cats.values().flat_map(|c| c.forms.clone()).collect();
        vocab_of(&forms)
    };
    // Checked here, once per `parts.toml` word, not in every entry of a part that has it.
    for (name, (file, words)) in &part_syn {
        for w in words {
            object_word_check(file, &format!("part `{name}`"), w, &all_object_vocab, v);
        }
    }
    let mut parts = BTreeMap::new();
    for f in [Some(aff_b), user.affordances].into_iter().flatten() {
        add_affordances(f, &part_syn, &all_object_vocab, &mut parts, v);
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

    /// Records, with the fix, every category and every (category, part) without words;
    /// nothing when a file did not parse (its entries would all read as missing).
    pub(crate) fn check_coverage(&self, v: &mut Violations) {
        if v.unparsed {
            return;
        }
        let m = self.missing();
        let fix = "add it to a user corpus (a folder named by [language] corpus, in the format of the built-in corpus/), or draft it with `langshape draft-corpus MANIFEST` and [language.llm]";
        for c in &m.categories {
            v.push(bad(
                &self.files[0],
                format!("category `{c}`"),
                format!("is missing: {fix}"),
            ));
        }
        for (c, p) in &m.parts {
            v.push(bad(
                &self.files[2],
                format!("entry ({c}, {p})"),
                format!("is missing: {fix}"),
            ));
        }
    }
}

/// Keeps `value` under `key` unless an entry already holds it: the first one stays, and the
/// repeat is recorded against its (file, entry).
fn insert_once<K: Ord, T>(
    map: &mut BTreeMap<K, T>,
    key: K,
    value: T,
    (file, entry): (&str, String),
    v: &mut Violations,
) {
    match map.entry(key) {
        Entry::Vacant(slot) => {
            slot.insert(value);
        }
        Entry::Occupied(_) => v.push(bad(
            file,
            entry,
            "is listed twice (or already in the built-in corpus)",
        )),
    }
}

/// A part name's synonyms from `parts.toml`: (the file, the words).
type PartSynonyms = BTreeMap<String, (String, Vec<String>)>;

/// A part synonym that contains an object word would leak the object in the modes that hide
/// it; the schema's own part names are not checked (the earphone's `earphone`: the generator
/// then picks another form).
fn object_word_check(
    file: &str,
    entry: &str,
    w: &str,
    all_object_vocab: &[String],
    v: &mut Violations,
) {
    if let Some(o) = crate::text::find_any(&normalize(w), all_object_vocab) {
        v.push(bad(
            file,
            entry,
            format!("part word `{w}` contains the object word `{o}`"),
        ));
    }
}

/// One `parts.toml`: part names the process knows, each with its synonyms, each once.
fn add_part_synonyms((file, text): (&str, &str), part_syn: &mut PartSynonyms, v: &mut Violations) {
    let Some(parts_file) = v.parse::<PartsFile>(file, text) else {
        return;
    };
    let known = part_names();
    for p in parts_file.part {
        let entry = format!("part `{}`", p.name);
        if !known.contains(&p.name.as_str()) {
            v.push(bad(
                file,
                entry,
                "is not a part name of any known category (ShapeNet-part's 35 or a declared category's)",
            ));
            continue;
        }
        for w in &p.synonyms {
            v.check(check_word(file, &entry, w));
        }
        let words = (file.to_string(), p.synonyms);
        insert_once(part_syn, p.name, words, (file, entry), v);
    }
}

/// One `categories.toml`: known categories, each best part one of its own, each once.
fn add_categories(
    (file, text): (&str, &str),
    categories: &mut BTreeMap<String, CategoryWords>,
    v: &mut Violations,
) {
    let Some(cats_file) = v.parse::<CategoriesFile>(file, text) else {
        return;
    };
    for c in cats_file.category {
        let entry = format!("category `{}`", c.name);
        let Some(schema) = category_by_name(&c.name).filter(|s| s.name == c.name) else {
            v.push(bad(
                file,
                entry,
                "is neither a ShapeNet-part category nor one the source declares",
            ));
            continue;
        };
        // A wrong best part is reported, and the entry's words are still checked and kept
        // so the coverage check does not also call the category missing.
        if !schema.parts.contains(&c.one_best_part.as_str()) {
            v.push(bad(
                file,
                &entry,
                format!(
                    "one_best_part `{}` is not a part of it ({})",
                    c.one_best_part,
                    schema.parts.join(", ")
                ),
            ));
        }
        let mut forms = vec![c.name.clone()];
        for w in c.synonyms.iter().chain(&c.hyponyms) {
            v.check(check_word(file, &entry, w));
            if !forms.contains(w) {
                forms.push(w.clone());
            }
        }
        let words = CategoryWords {
            vocab: vocab_of(&forms),
            forms,
            one_best_part: c.one_best_part,
        };
        insert_once(categories, c.name, words, (file, entry), v);
    }
}

/// One `affordances.toml`: one entry per (category, part name), each once.
fn add_affordances(
    (file, text): (&str, &str),
    part_syn: &PartSynonyms,
    all_object_vocab: &[String],
    parts: &mut BTreeMap<(String, String), PartWords>,
    v: &mut Violations,
) {
    let Some(aff) = v.parse::<AffordancesFile>(file, text) else {
        return;
    };
    for e in aff.entry {
        let entry = format!("entry ({}, {})", e.category, e.part);
        let key = (e.category.clone(), e.part.clone());
        let Some(words) = part_words(file, &entry, e, part_syn, all_object_vocab, v) else {
            continue;
        };
        insert_once(parts, key, words, (file, entry), v);
    }
}

/// The words of one affordance entry: its part's name and synonyms (from `parts.toml` and
/// the entry), none containing an object word, and at least two well-formed affordances and
/// intentions. Every broken rule is recorded in `v`; `None` when the entry names no known
/// (category, part), so there is nothing to keep.
fn part_words(
    aff_file: &str,
    entry: &str,
    e: AffordanceEntry,
    part_syn: &PartSynonyms,
    all_object_vocab: &[String],
    v: &mut Violations,
) -> Option<PartWords> {
    let Some(schema) = category_by_name(&e.category).filter(|s| s.name == e.category) else {
        v.push(bad(aff_file, entry, "names an unknown category"));
        return None;
    };
    if !schema.parts.contains(&e.part.as_str()) {
        v.push(bad(
            aff_file,
            entry,
            format!(
                "`{}` is not a part of {} ({})",
                e.part,
                e.category,
                schema.parts.join(", ")
            ),
        ));
        return None;
    }
    // The `parts.toml` words were checked with their file; only the entry's own are here.
    let mut forms = vec![e.part.clone()];
    for w in part_syn.get(&e.part).into_iter().flat_map(|(_, w)| w) {
        if !forms.contains(w) {
            forms.push(w.clone());
        }
    }
    for w in &e.synonyms {
        v.check(check_word(aff_file, entry, w));
        object_word_check(aff_file, entry, w, all_object_vocab, v);
        if !forms.contains(w) {
            forms.push(w.clone());
        }
    }
    if e.affordances.len() < 2 || e.intentions.len() < 2 {
        v.push(bad(
            aff_file,
            entry,
            "needs at least 2 affordances and 2 intentions",
        ));
    }
    for a in &e.affordances {
        v.check(check_phrase(aff_file, entry, a, false));
    }
    for i in &e.intentions {
        v.check(check_phrase(aff_file, entry, i, true));
    }
    Some(PartWords {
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

#[cfg(test)]
mod tests {
    use crate::{LanguageData, LanguageError};

    /// The embedded files with `from` replaced by `to` in `file`, once each.
    fn embedded_with(edits: &[(&str, &str, &str)]) -> Vec<(String, String)> {
        let mut files = LanguageData::embedded_files();
        for (file, from, to) in edits {
            let (_, text) = files
                .iter_mut()
                .find(|(p, _)| p == file)
                .unwrap_or_else(|| panic!("no {file}"));
            assert!(text.contains(from), "{file} has no {from}");
            *text = text.replacen(from, to, 1);
        }
        files
    }

    #[test]
    fn three_bad_words_in_three_files_are_reported_in_one_error() {
        let files = embedded_with(&[
            ("corpus/categories.toml", "\"aeroplane\"", "\"Aeroplane\""),
            ("corpus/parts.toml", "\"airfoil\"", "\"air  foil\""),
            (
                "corpus/affordances.toml",
                "\"carry it across the room\"",
                "\"carry the mug across the room\"",
            ),
        ]);
        let Err(e) = LanguageData::from_files(&files) else {
            panic!("a corpus with three bad words loaded");
        };
        let LanguageError::Corpus(found) = &e else {
            panic!("not one error listing every violation: {e}");
        };
        assert_eq!(found.len(), 3, "{e}");
        let text = e.to_string();
        for want in [
            "corpus/categories.toml: category `airplane`: word `Aeroplane` must be lower case",
            "corpus/parts.toml: part `wing`: word `air  foil` is empty or badly spaced",
            "corpus/affordances.toml: entry (airplane, body): `carry the mug across the room` names `mug`",
        ] {
            assert!(text.contains(want), "{want} not in:\n{text}");
        }
        assert!(
            text.starts_with("the corpus breaks its rules in 3 places:\n  "),
            "{text}"
        );
    }

    #[test]
    fn one_bad_word_is_reported_as_before() {
        let files = embedded_with(&[("corpus/parts.toml", "\"airfoil\"", "\"Airfoil\"")]);
        let e = LanguageData::from_files(&files)
            .err()
            .map(|e| e.to_string());
        assert_eq!(
            e.as_deref(),
            Some("corpus/parts.toml: part `wing`: word `Airfoil` must be lower case")
        );
    }

    #[test]
    fn a_file_that_does_not_parse_is_not_also_reported_as_missing_entries() {
        let files = embedded_with(&[
            ("corpus/categories.toml", "[[category]]", "[[category]"),
            ("corpus/parts.toml", "\"airfoil\"", "\"Airfoil\""),
        ]);
        let Err(LanguageError::Corpus(found)) = LanguageData::from_files(&files) else {
            panic!("two violations expected");
        };
        assert_eq!(found.len(), 2, "{found:?}");
        assert!(found[0].to_string().contains("part `wing`"), "{found:?}");
        assert!(
            found[1]
                .to_string()
                .starts_with("corpus/categories.toml: (file): "),
            "{found:?}"
        );
    }
}
