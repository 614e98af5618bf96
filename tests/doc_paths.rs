//! Every path that README.md, ARCHITECTURE.md and docs/ cite exists (decision records, which
//! are dated history, aside). A cited path is a markdown link's target (resolved against the
//! citing file's folder) or a word of backticked text, of a fenced code block's line included,
//! that starts with a top-level entry of the repository (`manifests/`, `scripts/`, `docs/`,
//! ...). Globs, placeholders (`<...>`, `{...}`, `$VAR`, `...`), URLs and build outputs
//! (`build/`, `target/`, `.tools/`) are not paths; a `:line` suffix, a `#anchor` and trailing
//! punctuation are stripped. A backticked path followed by "(removed in COMMIT" is history
//! and names a file that is gone on purpose.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeSet;
use std::path::{Component, Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// Top-level folders and files that build outputs or tooling own, never cited as sources.
const NOT_SOURCES: &[&str] = &[".git", "target", "build", ".tools", "out"];

/// The documents whose citations are checked, relative to the repository.
fn documents(root: &Path) -> Vec<PathBuf> {
    let mut docs = vec![PathBuf::from("README.md"), PathBuf::from("ARCHITECTURE.md")];
    let mut stack = vec![PathBuf::from("docs")];
    while let Some(dir) = stack.pop() {
        if dir == Path::new("docs/decisions") {
            continue;
        }
        let mut entries: Vec<_> = std::fs::read_dir(root.join(&dir))
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        entries.sort();
        for name in entries {
            let rel = dir.join(&name);
            if root.join(&rel).is_dir() {
                stack.push(rel);
            } else if rel.extension().is_some_and(|e| e == "md") {
                docs.push(rel);
            }
        }
    }
    docs
}

/// The repository's top-level entries a repo-relative path may start with.
fn top_level(root: &Path) -> BTreeSet<String> {
    std::fs::read_dir(root)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| !NOT_SOURCES.contains(&n.as_str()))
        .collect()
}

/// A word cleaned of quotes, brackets, trailing punctuation, `#anchor` and `:line` suffixes.
fn clean(word: &str) -> &str {
    let mut w = word.trim_start_matches(['(', '[', '"', '\'']);
    w = w.trim_end_matches(['.', ',', ';', ':', ')', ']', '"', '\'', '!', '?']);
    if let Some(i) = w.find('#') {
        w = &w[..i];
    }
    // `path:12`, `path:12-30`, `path:12:4`
    if let Some(i) = w.find(':') {
        let rest = &w[i + 1..];
        if !rest.is_empty()
            && rest
                .chars()
                .all(|c| c.is_ascii_digit() || c == '-' || c == ':')
        {
            w = &w[..i];
        }
    }
    w
}

/// Not a path: globs, placeholders, URLs, shell variables, elisions.
fn is_placeholder(w: &str) -> bool {
    w.contains("://")
        || w.starts_with("mailto:")
        || w.contains("...")
        || w.chars()
            .any(|c| matches!(c, '*' | '?' | '<' | '>' | '{' | '}' | '$' | '|'))
}

/// Backticked text (inline spans, wrapped over lines too) and fenced code blocks' lines.
fn code_texts(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut prose = String::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            prose.push('\n');
            continue;
        }
        if fenced {
            out.push(line.to_string());
        } else {
            prose.push_str(line);
            prose.push('\n');
        }
    }
    // A span followed by "(removed in COMMIT" names a file of the past, on purpose.
    let pieces: Vec<&str> = prose.split('`').collect();
    for i in (1..pieces.len()).step_by(2) {
        let next = pieces.get(i + 1).copied().unwrap_or("");
        let mut words = next.split_whitespace();
        if (words.next(), words.next()) != (Some("(removed"), Some("in")) {
            out.push(pieces[i].to_string());
        }
    }
    out
}

/// Markdown link targets `[text](target)`, without a title.
fn link_targets(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("](") {
        rest = &rest[i + 2..];
        let end = rest.find([')', '\n']).unwrap_or(rest.len());
        let target = rest[..end].split_whitespace().next().unwrap_or("");
        out.push(target.trim_matches(['<', '>']).to_string());
        rest = &rest[end..];
    }
    out
}

/// `base/rel` normalised without touching the filesystem; None when it leaves the repository.
fn join_inside(base: &Path, rel: &str) -> Option<PathBuf> {
    let mut parts: Vec<String> = Vec::new();
    for c in base.join(rel).components() {
        match c {
            Component::Normal(s) => parts.push(s.to_string_lossy().into_owned()),
            Component::ParentDir => {
                parts.pop()?;
            }
            Component::CurDir => {}
            _ => return None,
        }
    }
    Some(parts.iter().collect())
}

/// The cited paths of one document, relative to the repository.
fn citations(doc: &Path, text: &str, tops: &BTreeSet<String>) -> BTreeSet<PathBuf> {
    let mut cited = BTreeSet::new();
    for span in code_texts(text) {
        for word in span.split_whitespace() {
            let w = clean(word);
            if is_placeholder(w) || !w.contains('/') {
                continue;
            }
            let first = w.trim_start_matches("./").split('/').next().unwrap_or("");
            if tops.contains(first) {
                cited.insert(PathBuf::from(w.trim_start_matches("./")));
            }
        }
    }
    let folder = doc.parent().unwrap_or(Path::new(""));
    for target in link_targets(text) {
        let t = clean(&target);
        if t.is_empty() || is_placeholder(&target) || t.starts_with('/') {
            continue;
        }
        if let Some(p) = join_inside(folder, t) {
            let first = p
                .components()
                .next()
                .map(|c| c.as_os_str().to_string_lossy().into_owned());
            if first.is_some_and(|f| !NOT_SOURCES.contains(&f.as_str())) {
                cited.insert(p);
            }
        }
    }
    cited
}

#[test]
fn every_cited_path_exists() {
    let root = repo();
    let tops = top_level(&root);
    let mut missing = Vec::new();
    let mut checked = 0;
    for doc in documents(&root) {
        let text = std::fs::read_to_string(root.join(&doc)).unwrap();
        for path in citations(&doc, &text, &tops) {
            checked += 1;
            if !root.join(&path).exists() {
                missing.push(format!("{}: {}", doc.display(), path.display()));
            }
        }
    }
    assert!(
        checked > 50,
        "only {checked} cited paths found: the extraction is broken"
    );
    assert!(
        missing.is_empty(),
        "{} cited paths do not exist (citing file: path):\n{}",
        missing.len(),
        missing.join("\n")
    );
}

#[test]
fn extraction_rules() {
    let tops: BTreeSet<String> = ["scripts", "manifests", "docs"].map(String::from).into();
    let text = "Run `bash scripts/a.sh build/x` and `scripts/b.rs:12`, not `scripts/*.sh`,\n\
                `manifests/<name>.toml`, `build/tiny` or `https://x.org/scripts/c`; a wrapped\n\
                `langshape build\nmanifests/tiny.toml`; `scripts/old.sh` (removed\n                in 60956be);\n\
                see [d](results/e.txt#top) and\n\
                [f](../g.md).\n```sh\nbash scripts/h.sh --out build/y\n```\n";
    let got = citations(Path::new("docs/r.md"), text, &tops);
    let want: BTreeSet<PathBuf> = [
        "scripts/a.sh",
        "scripts/b.rs",
        "manifests/tiny.toml",
        "docs/results/e.txt",
        "g.md",
        "scripts/h.sh",
    ]
    .map(PathBuf::from)
    .into();
    assert_eq!(got, want);
}
