//! The seven language modes and the checker that enforces each on a sentence's final text:
//! case-insensitive and word-boundary aware, against every name, synonym, hyponym and plural
//! in the corpus. A sentence that breaks its mode is never written.

use serde::{Deserialize, Serialize};

use crate::data::{Kind, LanguageData};
use crate::text::{find_any, normalize, surface_problem, tokens};

/// A language mode: what a sentence must name and what it must hide.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Any template; no hiding.
    FullData,
    /// Object name, part name and an affordance or intention.
    KnownAll,
    /// The part is named, the object (by any word) is not.
    PartKnownObjectUnknown,
    /// The object is named, no part (by any word) is.
    PartUnknownObjectKnown,
    /// Only the affordance or intention: no object word, no part word.
    PartUnknownObjectUnknown,
    /// A short noun phrase naming the object and the part.
    PartObjectFragment,
    /// Only the category's best part, named with the object; no other part of it.
    OneBestPart,
}

impl Mode {
    /// Every mode, in the order tables and stats list them.
    pub const ALL: [Mode; 7] = [
        Mode::FullData,
        Mode::KnownAll,
        Mode::PartKnownObjectUnknown,
        Mode::PartUnknownObjectKnown,
        Mode::PartUnknownObjectUnknown,
        Mode::PartObjectFragment,
        Mode::OneBestPart,
    ];

    /// One line on what the mode's sentences name and hide (the CLI's `--help` for its
    /// value).
    pub fn summary(&self) -> &'static str {
        match self {
            Mode::FullData => "Any template; nothing hidden.",
            Mode::KnownAll => "Object name, part name and an affordance or intention.",
            Mode::PartKnownObjectUnknown => "The part is named, the object is not.",
            Mode::PartUnknownObjectKnown => "The object is named, no part is.",
            Mode::PartUnknownObjectUnknown => "Only the affordance or intention.",
            Mode::PartObjectFragment => "A short noun phrase naming the object and the part.",
            Mode::OneBestPart => "Only the category's best part, named with the object.",
        }
    }

    /// The mode's snake_case name, as serialised.
    pub fn as_str(&self) -> &'static str {
        match self {
            Mode::FullData => "full_data",
            Mode::KnownAll => "known_all",
            Mode::PartKnownObjectUnknown => "part_known_object_unknown",
            Mode::PartUnknownObjectKnown => "part_unknown_object_known",
            Mode::PartUnknownObjectUnknown => "part_unknown_object_unknown",
            Mode::PartObjectFragment => "part_object_fragment",
            Mode::OneBestPart => "one_best_part",
        }
    }

    /// The mode named `s` (its [`Mode::as_str`]).
    pub fn parse(s: &str) -> Option<Mode> {
        Mode::ALL.into_iter().find(|m| m.as_str() == s)
    }

    /// Whether no object word may appear.
    pub fn hides_object(&self) -> bool {
        matches!(
            self,
            Mode::PartKnownObjectUnknown | Mode::PartUnknownObjectUnknown
        )
    }

    /// Whether no part word may appear.
    pub fn hides_part(&self) -> bool {
        matches!(
            self,
            Mode::PartUnknownObjectKnown | Mode::PartUnknownObjectUnknown
        )
    }

    /// Whether an object word must appear.
    pub fn needs_object(&self) -> bool {
        matches!(
            self,
            Mode::KnownAll
                | Mode::PartUnknownObjectKnown
                | Mode::PartObjectFragment
                | Mode::OneBestPart
        )
    }

    /// Whether a part word must appear.
    pub fn needs_part(&self) -> bool {
        matches!(
            self,
            Mode::KnownAll
                | Mode::PartKnownObjectUnknown
                | Mode::PartObjectFragment
                | Mode::OneBestPart
        )
    }
}

/// A sentence to check.
#[derive(Debug, Clone, Copy)]
pub struct Candidate<'a> {
    /// The sentence's final text.
    pub text: &'a str,
    /// Its grammatical kind.
    pub kind: Kind,
    /// The mode it must obey.
    pub mode: Mode,
    /// The object's category name.
    pub category: &'a str,
    /// The part name the sentence is about.
    pub part: &'a str,
    /// The affordance or intention text the sentence must still contain (offline sentences;
    /// a rewritten sentence may word it differently, so callers pass `None` there).
    pub purpose: Option<&'a str>,
}

/// Why a sentence breaks its mode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{mode}: {problem} (text: `{text}`)")]
pub struct Violation {
    /// The mode's name (`unknown` when the row names no known mode or kind).
    pub mode: &'static str,
    /// What is wrong.
    pub problem: String,
    /// The sentence.
    pub text: String,
}

/// Most words a fragment may have.
pub const FRAGMENT_MAX_WORDS: usize = 10;

impl LanguageData {
    /// Checks one sentence against its mode and the grammar rules of its kind.
    pub fn check(&self, c: &Candidate<'_>) -> Result<(), Violation> {
        let fail = |problem: String| Violation {
            mode: c.mode.as_str(),
            problem,
            text: c.text.to_string(),
        };
        if let Some(p) = surface_problem(c.text) {
            return Err(fail(p));
        }
        if c.kind == Kind::Fragment {
            if c.text.ends_with(['.', '?', '!', ',', ';', ':']) {
                return Err(fail("a fragment has no final punctuation".into()));
            }
            if tokens(c.text).len() > FRAGMENT_MAX_WORDS {
                return Err(fail(format!(
                    "a fragment has at most {FRAGMENT_MAX_WORDS} words"
                )));
            }
        } else {
            if !c.text.starts_with(|ch: char| ch.is_uppercase()) {
                return Err(fail("does not start with a capital letter".into()));
            }
            let end = if c.kind == Kind::Interrogative {
                c.text.ends_with('?')
            } else {
                c.text.ends_with(['.', '!'])
            };
            if !end {
                return Err(fail(format!(
                    "a {} sentence must end with {}",
                    c.kind.as_str(),
                    if c.kind == Kind::Interrogative {
                        "`?`"
                    } else {
                        "`.` or `!`"
                    }
                )));
            }
        }
        let (Some(cat), Some(part)) = (self.category(c.category), self.part(c.category, c.part))
        else {
            return Err(fail(format!(
                "unknown category or part ({}, {})",
                c.category, c.part
            )));
        };
        let text = normalize(c.text);
        if let Some(p) = c.purpose
            && !text.contains(&normalize(p))
        {
            return Err(fail(format!("lost its affordance or intention `{p}`")));
        }
        if c.mode.needs_object() && find_any(&text, &cat.vocab).is_none() {
            return Err(fail(format!("does not name the {}", c.category)));
        }
        if c.mode.needs_part() && find_any(&text, &part.vocab).is_none() {
            return Err(fail(format!("does not name the part `{}`", c.part)));
        }
        if c.mode.hides_object()
            && let Some(w) = find_any(&text, &self.all_object_vocab)
        {
            return Err(fail(format!("names the object word `{w}`")));
        }
        if c.mode.hides_part()
            && let Some(w) = find_any(&text, &self.all_part_vocab)
        {
            return Err(fail(format!("names the part word `{w}`")));
        }
        if c.mode == Mode::OneBestPart {
            if c.part != cat.one_best_part {
                return Err(fail(format!(
                    "`{}` is not the best part of the {} (`{}`)",
                    c.part, c.category, cat.one_best_part
                )));
            }
            for (k, w) in &self.parts {
                if k.0 == c.category
                    && k.1 != c.part
                    && let Some(hit) = find_any(&text, &w.vocab)
                    && find_any(hit, &part.vocab).is_none()
                {
                    return Err(fail(format!("also names another part, `{hit}`")));
                }
            }
        }
        Ok(())
    }
}
