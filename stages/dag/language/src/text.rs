//! Word-level text helpers: case-insensitive, word-boundary-aware phrase search, plurals,
//! indefinite articles and the grammar checks every written sentence passes.

/// Lower case with runs of whitespace collapsed, so phrases match across odd spacing.
pub fn normalize(s: &str) -> String {
    s.split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .to_lowercase()
}

fn is_word_char(c: char) -> bool {
    c.is_alphanumeric()
}

/// Whether `phrase` occurs in `text` as whole words (both already normalized): "cup" is in
/// "the cup's rim" but not in "cupboard" or "hiccup".
pub fn contains_phrase(text: &str, phrase: &str) -> bool {
    if phrase.is_empty() {
        return false;
    }
    let mut start = 0;
    while let Some(pos) = text[start..].find(phrase) {
        let at = start + pos;
        let end = at + phrase.len();
        let before_ok = text[..at]
            .chars()
            .next_back()
            .is_none_or(|c| !is_word_char(c));
        let after_ok = text[end..].chars().next().is_none_or(|c| !is_word_char(c));
        if before_ok && after_ok {
            return true;
        }
        start = at + text[at..].chars().next().map_or(1, char::len_utf8);
    }
    false
}

/// The first phrase of `phrases` found in `text` (normalized), if any.
pub fn find_any<'a>(text: &str, phrases: &'a [String]) -> Option<&'a str> {
    phrases
        .iter()
        .find(|p| contains_phrase(text, p))
        .map(String::as_str)
}

fn plural_word(w: &str) -> String {
    const IRREGULAR: &[(&str, &str)] = &[
        ("knife", "knives"),
        ("half", "halves"),
        ("shelf", "shelves"),
        ("foot", "feet"),
        ("headphones", "headphones"),
        ("keys", "keys"),
    ];
    if let Some((_, p)) = IRREGULAR.iter().find(|(s, _)| *s == w) {
        return (*p).to_string();
    }
    let consonant_y = w.len() > 1
        && w.ends_with('y')
        && !matches!(w.as_bytes()[w.len() - 2], b'a' | b'e' | b'i' | b'o' | b'u');
    if consonant_y {
        format!("{}ies", &w[..w.len() - 1])
    } else if w.ends_with('s')
        || w.ends_with('x')
        || w.ends_with('z')
        || w.ends_with("ch")
        || w.ends_with("sh")
    {
        format!("{w}es")
    } else {
        format!("{w}s")
    }
}

/// Plural of a noun phrase: the head noun changes ("coffee mug" -> "coffee mugs", "pair of
/// headphones" -> "pairs of headphones", "chef's knife" -> "chef's knives").
pub fn plural(phrase: &str) -> String {
    let words: Vec<&str> = phrase.split(' ').collect();
    let head = words
        .iter()
        .position(|w| *w == "of")
        .map_or(words.len(), |i| i)
        .saturating_sub(1);
    words
        .iter()
        .enumerate()
        .map(|(i, w)| {
            if i == head {
                plural_word(w)
            } else {
                (*w).to_string()
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// The indefinite article of a word, by sound for the few common exceptions.
pub fn article(word: &str) -> &'static str {
    let w = word.to_lowercase();
    const AN: &[&str] = &["hour", "honest", "honour", "honor", "heir"];
    const A: &[&str] = &[
        "one", "once", "uni", "use", "usu", "euro", "ewe", "ukulele", "u-",
    ];
    if AN.iter().any(|p| w.starts_with(p)) {
        return "an";
    }
    if A.iter().any(|p| w.starts_with(p)) {
        return "a";
    }
    match w.chars().next() {
        Some('a' | 'e' | 'i' | 'o' | 'u') => "an",
        _ => "a",
    }
}

/// `word` with its indefinite article.
pub fn with_article(phrase: &str) -> String {
    format!("{} {phrase}", article(phrase))
}

/// Upper-cases the first letter.
pub fn capitalize(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().chain(c).collect(),
        None => String::new(),
    }
}

/// Tokens for word-level checks: letters, digits and inner apostrophes/hyphens.
pub fn tokens(s: &str) -> Vec<String> {
    s.split_whitespace()
        .map(|t| {
            t.trim_matches(|c: char| !c.is_alphanumeric())
                .to_lowercase()
        })
        .filter(|t| !t.is_empty())
        .collect()
}

/// Grammar problems shared by every kind of text: empty, control characters, unfilled slots,
/// doubled words, stray spaces, a/an before the wrong sound. `None` when clean.
pub fn surface_problem(text: &str) -> Option<String> {
    if text.trim().is_empty() {
        return Some("is empty".into());
    }
    if text.chars().any(char::is_control) {
        return Some("contains a control character".into());
    }
    if text.contains('{') || text.contains('}') {
        return Some("has an unfilled slot".into());
    }
    if text != text.trim() || text.contains("  ") {
        return Some("has stray spaces".into());
    }
    if text.contains(" ,") || text.contains(" .") || text.contains(",,") || text.contains("..") {
        return Some("has misplaced punctuation".into());
    }
    let toks = tokens(text);
    for w in toks.windows(2) {
        if w[0] == w[1] {
            return Some(format!("repeats the word `{}`", w[0]));
        }
        if (w[0] == "a" || w[0] == "an") && article(&w[1]) != w[0] {
            return Some(format!("says `{} {}`", w[0], w[1]));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn word_boundaries() {
        assert!(contains_phrase("the cup's rim", "cup"));
        assert!(!contains_phrase("open the cupboard", "cup"));
        assert!(!contains_phrase("a hiccup", "cup"));
        assert!(contains_phrase("grab the coffee mug.", "coffee mug"));
        assert!(contains_phrase("six-string", "six-string"));
        assert!(!contains_phrase("laptop", "top"));
    }

    #[test]
    fn plurals_and_articles() {
        assert_eq!(plural("leg"), "legs");
        assert_eq!(plural("body"), "bodies");
        assert_eq!(plural("chef's knife"), "chef's knives");
        assert_eq!(plural("pair of headphones"), "pairs of headphones");
        assert_eq!(plural("bus"), "buses");
        assert_eq!(with_article("airplane"), "an airplane");
        assert_eq!(with_article("mug"), "a mug");
        assert_eq!(with_article("ukulele"), "a ukulele");
    }

    #[test]
    fn surface_problems() {
        assert!(surface_problem("Grab the the mug.").is_some());
        assert!(surface_problem("Grab a airplane.").is_some());
        assert!(surface_problem("Grab an mug.").is_some());
        assert!(surface_problem("Grab the {object}.").is_some());
        assert!(surface_problem("Grab\u{7} it.").is_some());
        assert!(surface_problem("Grab an earcup.").is_none());
    }
}
