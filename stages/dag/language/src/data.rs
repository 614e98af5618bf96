//! Templates and corpus as data: parsing, validation against the schema's categories and part
//! names, and the word lists (every name, synonym, hyponym and plural) the mode checker uses.
//!
//! The repository's `templates/` and `corpus/` folders are embedded at compile time, so the
//! binary works from any directory; a build may point at another copy of the folders instead.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::LanguageError;
use crate::corpus::{Corpus, CorpusFiles, MissingWords, Violations, parse_corpus};
use crate::modes::Mode;
use crate::text::{normalize, plural};

/// The embedded data files, as (path relative to the repository root, contents).
pub const EMBEDDED: &[(&str, &str)] = &[
    (
        "corpus/affordances.toml",
        include_str!("../../../../corpus/affordances.toml"),
    ),
    (
        "corpus/categories.toml",
        include_str!("../../../../corpus/categories.toml"),
    ),
    (
        "corpus/parts.toml",
        include_str!("../../../../corpus/parts.toml"),
    ),
    (
        "templates/conditional.toml",
        include_str!("../../../../templates/conditional.toml"),
    ),
    (
        "templates/declarative.toml",
        include_str!("../../../../templates/declarative.toml"),
    ),
    (
        "templates/descriptive.toml",
        include_str!("../../../../templates/descriptive.toml"),
    ),
    (
        "templates/fragments.toml",
        include_str!("../../../../templates/fragments.toml"),
    ),
    (
        "templates/imperative.toml",
        include_str!("../../../../templates/imperative.toml"),
    ),
    (
        "templates/interrogative.toml",
        include_str!("../../../../templates/interrogative.toml"),
    ),
];

/// The grammatical kind of a template (each has its own `templates/<kind>.toml`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// A request to the robot ("Pick up the {object} by {the_part} ...").
    Imperative,
    /// A question ("Could you pick up ...?").
    Interrogative,
    /// A statement of the speaker's own aim ("I want to ..., so I will hold ...").
    Declarative,
    /// A condition and what to do then ("If ..., hold ...", "When ...").
    Conditional,
    /// A description of the part as the place to hold ("The {part} of the {object} is ...").
    Descriptive,
    /// The short noun phrases of `part_object_fragment`.
    Fragment,
}

impl Kind {
    /// Every kind but [`Kind::Fragment`].
    pub const SENTENCE_KINDS: [Kind; 5] = [
        Kind::Imperative,
        Kind::Interrogative,
        Kind::Declarative,
        Kind::Conditional,
        Kind::Descriptive,
    ];

    /// The kind's snake_case name, as serialised.
    pub fn as_str(&self) -> &'static str {
        match self {
            Kind::Imperative => "imperative",
            Kind::Interrogative => "interrogative",
            Kind::Declarative => "declarative",
            Kind::Conditional => "conditional",
            Kind::Descriptive => "descriptive",
            Kind::Fragment => "fragment",
        }
    }
}

/// What a template's placeholders fill in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Slot {
    /// An object word (`{object}`, `{a_object}`).
    Object,
    /// A part word (`{part}`, `{a_part}`, `{the_part}`).
    Part,
    /// An affordance phrase (`{affordance}`).
    Affordance,
    /// An intention clause (`{intention}`).
    Intention,
}

/// One sentence (or fragment) template of `templates/*.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Template {
    /// Unique over all template files.
    pub id: String,
    /// Its grammatical kind.
    pub kind: Kind,
    /// The text with its placeholders.
    pub text: String,
    /// The slots its placeholders fill, each once.
    pub slots: Vec<Slot>,
    /// The language modes it may serve.
    pub modes: Vec<Mode>,
}

impl Template {
    /// Whether the template fills slot `s`.
    pub fn has(&self, s: Slot) -> bool {
        self.slots.contains(&s)
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TemplateFile {
    template: Vec<Template>,
}

/// The words for one category.
#[derive(Debug, Clone)]
pub struct CategoryWords {
    /// Name first, then synonyms and hyponyms (singular, as written in the corpus).
    pub forms: Vec<String>,
    /// Every form and its plural, normalized: what hiding the object hides.
    pub vocab: Vec<String>,
    /// The part name `one_best_part` sentences name.
    pub one_best_part: String,
}

/// The words and uses of one part of one category.
#[derive(Debug, Clone)]
pub struct PartWords {
    /// The part name first, then its synonyms (from `parts.toml`, then the entry's own).
    pub forms: Vec<String>,
    /// Every form and its plural, normalized: what hiding the part hides.
    pub vocab: Vec<String>,
    /// The part usually comes several to an object ("one of the legs").
    pub many: bool,
    /// Verb phrases of what the part is for (read after "to").
    pub affordances: Vec<String>,
    /// First-person clauses ("I want to ...") of why one would grasp it.
    pub intentions: Vec<String>,
    /// The `affordances.toml` the entry comes from (built-in or a user corpus's), for errors.
    pub file: String,
}

/// Templates and corpus, validated.
#[derive(Debug, Clone)]
pub struct LanguageData {
    /// Every template, in file order.
    pub templates: Vec<Template>,
    /// Keyed by category name.
    pub categories: BTreeMap<String, CategoryWords>,
    /// Keyed by (category, part name).
    pub parts: BTreeMap<(String, String), PartWords>,
    /// Every object word of every category (normalized, longest first).
    pub all_object_vocab: Vec<String>,
    /// Every part word of every category (normalized, longest first).
    pub all_part_vocab: Vec<String>,
}

pub(crate) fn bad(
    file: &str,
    entry: impl Into<String>,
    problem: impl Into<String>,
) -> LanguageError {
    LanguageError::Data {
        file: file.to_string(),
        entry: entry.into(),
        problem: problem.into(),
    }
}

pub(crate) fn parse<T: serde::de::DeserializeOwned>(
    file: &str,
    text: &str,
) -> Result<T, LanguageError> {
    toml::from_str(text).map_err(|e| bad(file, "(file)", e.to_string()))
}

pub(crate) fn vocab_of(forms: &[String]) -> Vec<String> {
    let mut v: BTreeSet<String> = BTreeSet::new();
    for f in forms {
        let n = normalize(f);
        v.insert(plural(&n));
        v.insert(n);
    }
    let mut v: Vec<String> = v.into_iter().collect();
    v.sort_by(|a, b| b.len().cmp(&a.len()).then(a.cmp(b)));
    v
}

pub(crate) fn check_word(file: &str, entry: &str, w: &str) -> Result<(), LanguageError> {
    if w.trim().is_empty() || w != w.trim() || w.contains("  ") || w.chars().any(char::is_control) {
        return Err(bad(
            file,
            entry,
            format!("word `{w}` is empty or badly spaced"),
        ));
    }
    if w != w.to_lowercase() {
        return Err(bad(file, entry, format!("word `{w}` must be lower case")));
    }
    Ok(())
}

impl LanguageData {
    /// The data embedded in the binary.
    pub fn embedded() -> Result<Self, LanguageError> {
        Self::from_files(&Self::embedded_files())
    }

    /// The `.toml` files under `root/templates` and `root/corpus`, sorted by path.
    pub fn data_files(root: &Path) -> Result<Vec<std::path::PathBuf>, LanguageError> {
        let mut out = Vec::new();
        for sub in ["corpus", "templates"] {
            let dir = root.join(sub);
            let rd = std::fs::read_dir(&dir).map_err(|e| LanguageError::Io {
                path: dir.clone(),
                source: e,
            })?;
            for e in rd {
                let p = e
                    .map_err(|e| LanguageError::Io {
                        path: dir.clone(),
                        source: e,
                    })?
                    .path();
                if p.extension().is_some_and(|x| x == "toml") {
                    out.push(p);
                }
            }
        }
        out.sort();
        Ok(out)
    }

    /// Loads `root/templates/*.toml` and `root/corpus/*.toml`.
    pub fn from_dir(root: &Path) -> Result<Self, LanguageError> {
        let mut files = Vec::new();
        for p in Self::data_files(root)? {
            let text = std::fs::read_to_string(&p).map_err(|e| LanguageError::Io {
                path: p.clone(),
                source: e,
            })?;
            let rel = p.strip_prefix(root).unwrap_or(&p).display().to_string();
            files.push((rel, text));
        }
        Self::from_files(&files)
    }

    /// Parses and validates (path, contents) pairs: `corpus/{categories,parts,affordances}.toml`
    /// and any number of `templates/*.toml`. Errors name the file and the entry.
    pub fn from_files(files: &[(String, String)]) -> Result<Self, LanguageError> {
        Self::from_files_with_user(files, &[])
    }

    /// [`LanguageData::from_files`] with a user corpus merged in: `user` holds any of
    /// `categories.toml`, `parts.toml`, `affordances.toml` (see [`crate::corpus`]). Every
    /// corpus rule broken, in any file, is reported in the one error.
    pub fn from_files_with_user(
        files: &[(String, String)],
        user: &[(String, String)],
    ) -> Result<Self, LanguageError> {
        let mut v = Violations::default();
        let corpus = Self::corpus(files, user, &mut v)?;
        corpus.check_coverage(&mut v);
        let all_part_vocab = {
            let forms: Vec<String> = corpus
                .parts
                .values()
                .flat_map(|p| p.forms.clone())
                .collect();
            vocab_of(&forms)
        };
        let mut data = LanguageData {
            templates: Vec::new(),
            categories: corpus.categories,
            parts: corpus.parts,
            all_object_vocab: corpus.all_object_vocab,
            all_part_vocab,
        };
        data.check_purposes(&mut v);
        v.finish()?;
        data.add_templates(files)?;
        data.check_template_coverage()?;
        Ok(data)
    }

    /// What the corpus of `files` with `user` merged in lacks for the categories this
    /// process knows (every other rule is checked as for a build).
    pub fn missing_words(
        files: &[(String, String)],
        user: &[(String, String)],
    ) -> Result<MissingWords, LanguageError> {
        let mut v = Violations::default();
        let corpus = Self::corpus(files, user, &mut v)?;
        v.finish()?;
        Ok(corpus.missing())
    }

    /// The object and part vocabularies (normalized, with plurals) of the corpus of `files`
    /// with `user` merged in, without the coverage checks: what drafted phrases must avoid.
    pub fn vocabularies(
        files: &[(String, String)],
        user: &[(String, String)],
    ) -> Result<(Vec<String>, Vec<String>), LanguageError> {
        let mut v = Violations::default();
        let corpus = Self::corpus(files, user, &mut v)?;
        v.finish()?;
        let mut part_forms: Vec<String> = corpus
            .parts
            .values()
            .flat_map(|p| p.forms.clone())
            .collect();
        part_forms.extend(langshape_schema::part_names().iter().map(|p| p.to_string()));
        Ok((corpus.all_object_vocab, vocab_of(&part_forms)))
    }

    /// The merged corpus; the rules its entries break are recorded in `v`.
    fn corpus(
        files: &[(String, String)],
        user: &[(String, String)],
        v: &mut Violations,
    ) -> Result<Corpus, LanguageError> {
        let builtin = CorpusFiles {
            categories: Some(find_file(files, "corpus/categories.toml")?),
            parts: Some(find_file(files, "corpus/parts.toml")?),
            affordances: Some(find_file(files, "corpus/affordances.toml")?),
        };
        parse_corpus(&builtin, &CorpusFiles::pick(user)?, v)
    }

    /// The embedded files, as (path, contents).
    pub fn embedded_files() -> Vec<(String, String)> {
        EMBEDDED
            .iter()
            .map(|(p, t)| ((*p).to_string(), (*t).to_string()))
            .collect()
    }

    /// The `.toml` files of a user corpus folder, as (path, contents), sorted by path.
    pub fn read_user_corpus(dir: &Path) -> Result<Vec<(String, String)>, LanguageError> {
        let rd = std::fs::read_dir(dir).map_err(|e| LanguageError::Io {
            path: dir.to_path_buf(),
            source: e,
        })?;
        let mut paths = Vec::new();
        for e in rd {
            let p = e
                .map_err(|e| LanguageError::Io {
                    path: dir.to_path_buf(),
                    source: e,
                })?
                .path();
            if p.extension().is_some_and(|x| x == "toml") {
                paths.push(p);
            }
        }
        paths.sort();
        paths
            .into_iter()
            .map(|p| {
                let text = std::fs::read_to_string(&p).map_err(|e| LanguageError::Io {
                    path: p.clone(),
                    source: e,
                })?;
                Ok((p.display().to_string(), text))
            })
            .collect()
    }

    /// Affordances and intentions serve every mode, so they may name no object or part;
    /// each phrase that does is recorded in `v`.
    fn check_purposes(&self, v: &mut Violations) {
        for ((c, p), w) in &self.parts {
            for phrase in w.affordances.iter().chain(&w.intentions) {
                let n = normalize(phrase);
                let hit = crate::text::find_any(&n, &self.all_object_vocab)
                    .or_else(|| crate::text::find_any(&n, &self.all_part_vocab));
                if let Some(h) = hit {
                    v.push(bad(
                        &w.file,
                        format!("entry ({c}, {p})"),
                        format!("`{phrase}` names `{h}`, an object or part word"),
                    ));
                }
            }
        }
    }

    /// Parses every `templates/` file in the order given, checking each template against
    /// the vocabulary and every id for uniqueness.
    fn add_templates(&mut self, files: &[(String, String)]) -> Result<(), LanguageError> {
        let mut ids = BTreeSet::new();
        for (file, text) in files {
            if !file.replace('\\', "/").contains("templates/") {
                continue;
            }
            let tf: TemplateFile = parse(file, text)?;
            for t in tf.template {
                let entry = format!("template `{}`", t.id);
                self.check_template(&t).map_err(|p| bad(file, &entry, p))?;
                if !ids.insert(t.id.clone()) {
                    return Err(bad(file, entry, "id is used twice"));
                }
                self.templates.push(t);
            }
        }
        Ok(())
    }

    /// Every sentence kind has a template and every mode is served by one.
    fn check_template_coverage(&self) -> Result<(), LanguageError> {
        for k in Kind::SENTENCE_KINDS {
            if !self.templates.iter().any(|t| t.kind == k) {
                return Err(bad("templates/", k.as_str(), "has no template"));
            }
        }
        for m in Mode::ALL {
            if !self.templates.iter().any(|t| t.modes.contains(&m)) {
                return Err(bad(
                    "templates/",
                    m.as_str(),
                    "no template serves this mode",
                ));
            }
        }
        Ok(())
    }

    fn check_template(&self, t: &Template) -> Result<(), String> {
        const PLACEHOLDERS: &[(&str, Slot)] = &[
            ("{object}", Slot::Object),
            ("{a_object}", Slot::Object),
            ("{part}", Slot::Part),
            ("{a_part}", Slot::Part),
            ("{the_part}", Slot::Part),
            ("{affordance}", Slot::Affordance),
            ("{intention}", Slot::Intention),
        ];
        let mut rest = t.text.clone();
        let mut used = BTreeSet::new();
        for (ph, slot) in PLACEHOLDERS {
            if rest.contains(ph) {
                used.insert(*slot);
                rest = rest.replace(ph, " ");
            }
        }
        if rest.contains('{') || rest.contains('}') {
            return Err(format!("text `{}` has an unknown placeholder", t.text));
        }
        let declared: BTreeSet<Slot> = t.slots.iter().copied().collect();
        if declared != used || declared.len() != t.slots.len() {
            return Err(format!(
                "slots {:?} do not match the placeholders of its text ({used:?})",
                t.slots
            ));
        }
        let n = normalize(&rest);
        if let Some(h) = crate::text::find_any(&n, &self.all_object_vocab)
            .or_else(|| crate::text::find_any(&n, &self.all_part_vocab))
        {
            return Err(format!(
                "its fixed words name `{h}`, an object or part word"
            ));
        }
        if t.modes.is_empty() {
            return Err("serves no mode".into());
        }
        let (o, p) = (t.has(Slot::Object), t.has(Slot::Part));
        let purpose = t.has(Slot::Affordance) || t.has(Slot::Intention);
        let fragment = t.kind == Kind::Fragment;
        if fragment != (t.modes == [Mode::PartObjectFragment]) {
            return Err("fragments serve exactly part_object_fragment, sentences never".into());
        }
        if fragment && (!o || !p || purpose) {
            return Err("a fragment names the object and the part and nothing else".into());
        }
        if !fragment && !purpose {
            return Err("a sentence needs an affordance or an intention".into());
        }
        for m in &t.modes {
            let ok = match m {
                Mode::FullData => !fragment,
                Mode::KnownAll | Mode::OneBestPart => o && p,
                Mode::PartKnownObjectUnknown => p && !o,
                Mode::PartUnknownObjectKnown => o && !p,
                Mode::PartUnknownObjectUnknown => !o && !p,
                Mode::PartObjectFragment => fragment,
            };
            if !ok {
                return Err(format!("its slots cannot serve mode {}", m.as_str()));
            }
        }
        if !fragment && !t.modes.contains(&Mode::FullData) {
            return Err("every sentence template serves full_data".into());
        }
        Ok(())
    }

    /// The words of category `name`.
    pub fn category(&self, name: &str) -> Option<&CategoryWords> {
        self.categories.get(name)
    }

    /// The words and uses of part name `part` of `category`.
    pub fn part(&self, category: &str, part: &str) -> Option<&PartWords> {
        self.parts.get(&(category.to_string(), part.to_string()))
    }

    /// Template counts per kind.
    pub fn counts_per_kind(&self) -> BTreeMap<&'static str, usize> {
        let mut m = BTreeMap::new();
        for t in &self.templates {
            *m.entry(t.kind.as_str()).or_insert(0) += 1;
        }
        m
    }
}

/// The (path, contents) of the file whose path ends with `name` (either slash).
fn find_file<'f>(
    files: &'f [(String, String)],
    name: &str,
) -> Result<(&'f str, &'f str), LanguageError> {
    files
        .iter()
        .find(|(p, _)| p.replace('\\', "/").ends_with(name))
        .map(|(p, t)| (p.as_str(), t.as_str()))
        .ok_or_else(|| bad(name, "(file)", "is missing"))
}
