//! Categories a source declares beyond ShapeNet-part's 16: their declaration, the
//! deterministic allocation of their part labels after 0..49, and the process-wide registry
//! that [`crate::category_by_name`] and the other lookups read.
//!
//! Labels are a pure function of the declared set: declarations are sorted by name and each
//! takes the next free labels from [`FIRST_USER_LABEL`], parts in the order declared. The same
//! set therefore gets the same labels in every process, on every machine and after a resume,
//! and `dataset.json` records them so a consumer can map labels to names without langshape.
//! A process holds one set: the build it runs, or the dataset it opened.

use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use crate::categories::{CATEGORIES, Category};

/// The first label a declared category gets (ShapeNet-part's labels are 0..49).
pub const FIRST_USER_LABEL: u8 = 50;

/// The last usable label: 255 marks a point that hit no face.
pub const LAST_USER_LABEL: u8 = 254;

/// Parts one declared category may have.
pub const MAX_PARTS_PER_CATEGORY: usize = 32;

/// A category declared by a source: its name, its object-id prefix and its part names.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct CategoryDecl {
    /// Lower-case name, as in the `category` column (`hammer`, `power drill`).
    pub name: String,
    /// Object-id prefix (`<synset>/<model_id>`); the name with spaces as `_` when absent.
    pub synset: String,
    /// Part names in label order (`head`, `handle`).
    pub parts: Vec<String>,
}

/// A declaration that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CategoryError {
    /// The declaration itself is wrong.
    #[error("category `{name}`: {problem}")]
    Invalid {
        /// The declared name.
        name: String,
        /// What is wrong and how to fix it.
        problem: String,
    },
    /// This process already holds a different set.
    #[error(
        "this process already uses the declared categories [{held}] and cannot also use [{wanted}]; run one build (or open one dataset) per process"
    )]
    Conflict {
        /// Names of the set already installed.
        held: String,
        /// Names of the set asked for.
        wanted: String,
    },
}

fn invalid(name: &str, problem: impl Into<String>) -> CategoryError {
    CategoryError::Invalid {
        name: name.to_string(),
        problem: problem.into(),
    }
}

/// A name or part name: lower-case ASCII letters and digits, words joined by single spaces,
/// `-` or `_`, starting with a letter, at most 40 characters.
pub fn check_word(word: &str) -> Result<(), String> {
    let ok_chars = word
        .bytes()
        .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b" -_".contains(&b));
    let starts = word.bytes().next().is_some_and(|b| b.is_ascii_lowercase());
    let ends = word
        .bytes()
        .last()
        .is_some_and(|b| b.is_ascii_lowercase() || b.is_ascii_digit());
    if word.len() > 40 || !ok_chars || !starts || !ends || word.contains("  ") {
        return Err(format!(
            "`{word}` must be lower-case letters and digits (words joined by one space, `-` or `_`), start with a letter and have at most 40 characters"
        ));
    }
    Ok(())
}

impl CategoryDecl {
    /// A declaration with the default synset (the name, spaces as `_`).
    pub fn new(name: &str, parts: &[&str]) -> Self {
        Self {
            name: name.to_string(),
            synset: default_synset(name),
            parts: parts.iter().map(|p| (*p).to_string()).collect(),
        }
    }

    /// Checks the declaration on its own and against the built-in categories.
    pub fn check(&self) -> Result<(), CategoryError> {
        let name = &self.name;
        check_word(name).map_err(|p| invalid(name, p))?;
        if let Some(b) = CATEGORIES.iter().find(|c| {
            c.name.eq_ignore_ascii_case(name)
                || c.shapenet_name.eq_ignore_ascii_case(name)
                || c.synset == self.synset
        }) {
            return Err(invalid(
                name,
                format!(
                    "collides with the built-in category `{}` (synset {}); use the built-in one or another name and synset",
                    b.name, b.synset
                ),
            ));
        }
        let s = &self.synset;
        let plain = !s.is_empty()
            && !s.starts_with('.')
            && s.len() <= 64
            && s.bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-' || b == b'.');
        if !plain {
            return Err(invalid(
                name,
                format!(
                    "synset `{s}` must be a plain folder name (ASCII letters, digits, `_`, `-`, `.`)"
                ),
            ));
        }
        if self.parts.is_empty() || self.parts.len() > MAX_PARTS_PER_CATEGORY {
            return Err(invalid(
                name,
                format!(
                    "declares {} parts; give between 1 and {MAX_PARTS_PER_CATEGORY}",
                    self.parts.len()
                ),
            ));
        }
        for (i, p) in self.parts.iter().enumerate() {
            check_word(p).map_err(|e| invalid(name, format!("part {e}")))?;
            if self.parts[..i].contains(p) {
                return Err(invalid(name, format!("part `{p}` is declared twice")));
            }
        }
        Ok(())
    }
}

/// The synset a declaration without one gets: its name, spaces as `_`.
pub fn default_synset(name: &str) -> String {
    name.replace(' ', "_")
}

/// Checks a set and gives each declaration its first label, sorted by name. Pure: the same
/// set always gives the same labels.
pub fn allocate(decls: &[CategoryDecl]) -> Result<Vec<(CategoryDecl, u8)>, CategoryError> {
    let mut sorted = decls.to_vec();
    sorted.sort();
    sorted.dedup();
    let mut next = FIRST_USER_LABEL as usize;
    let mut out = Vec::with_capacity(sorted.len());
    for (i, d) in sorted.iter().enumerate() {
        d.check()?;
        if let Some(other) = sorted[..i]
            .iter()
            .find(|o| o.name == d.name || o.synset == d.synset)
        {
            return Err(invalid(
                &d.name,
                format!(
                    "is declared twice (or shares synset `{}` with `{}`) with different parts; declare it once",
                    d.synset, other.name
                ),
            ));
        }
        let last = next + d.parts.len() - 1;
        if last > LAST_USER_LABEL as usize {
            return Err(invalid(
                &d.name,
                format!(
                    "its parts would need labels up to {last}; all declared categories together may have at most {} parts",
                    LAST_USER_LABEL - FIRST_USER_LABEL + 1
                ),
            ));
        }
        out.push((d.clone(), next as u8));
        next = last + 1;
    }
    Ok(out)
}

fn leak(s: &str) -> &'static str {
    Box::leak(s.to_string().into_boxed_str())
}

struct Installed {
    decls: Vec<CategoryDecl>,
    categories: &'static [Category],
}

static INSTALLED: OnceLock<Installed> = OnceLock::new();

fn names(decls: &[CategoryDecl]) -> String {
    decls
        .iter()
        .map(|d| d.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Makes a set of declared categories known to this process (the lookups then find them).
/// Installing the same set again is a no-op; an empty set installs nothing; a different set
/// after one is installed is [`CategoryError::Conflict`].
pub fn install(decls: &[CategoryDecl]) -> Result<&'static [Category], CategoryError> {
    let allocated = allocate(decls)?;
    let sorted: Vec<CategoryDecl> = allocated.iter().map(|(d, _)| d.clone()).collect();
    if let Some(held) = INSTALLED.get() {
        return if held.decls == sorted || sorted.is_empty() {
            Ok(held.categories)
        } else {
            Err(CategoryError::Conflict {
                held: names(&held.decls),
                wanted: names(&sorted),
            })
        };
    }
    if sorted.is_empty() {
        return Ok(&[]);
    }
    let categories: Vec<Category> = allocated
        .iter()
        .map(|(d, first_label)| {
            let name = leak(&d.name);
            let parts: Vec<&'static str> = d.parts.iter().map(|p| leak(p)).collect();
            Category {
                name,
                shapenet_name: name,
                synset: leak(&d.synset),
                first_label: *first_label,
                parts: Box::leak(parts.into_boxed_slice()),
            }
        })
        .collect();
    let fresh = Installed {
        decls: sorted.clone(),
        categories: Box::leak(categories.into_boxed_slice()),
    };
    // Another thread may have won the race: its set must be this one.
    let held = INSTALLED.get_or_init(|| fresh);
    if held.decls == sorted {
        Ok(held.categories)
    } else {
        Err(CategoryError::Conflict {
            held: names(&held.decls),
            wanted: names(&sorted),
        })
    }
}

/// The declared categories this process holds, in label order (empty when none).
pub fn installed() -> &'static [Category] {
    INSTALLED.get().map_or(&[], |i| i.categories)
}

/// The declarations this process holds, sorted by name.
pub fn installed_decls() -> &'static [CategoryDecl] {
    INSTALLED.get().map_or(&[], |i| i.decls.as_slice())
}

/// One category's labels, as `dataset.json` records them for consumers.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CategoryLabels {
    /// The category name (the `category` column).
    pub name: String,
    /// Its synset (the object-id prefix).
    pub synset: String,
    /// Declared by the source (labels from 50) rather than one of ShapeNet-part's 16.
    pub declared: bool,
    /// Each part label with its name, in label order.
    pub labels: Vec<PartLabel>,
}

/// One global part label and its part name.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PartLabel {
    /// The global label (`part_label` columns).
    pub label: u8,
    /// The part name (`part_name` columns).
    pub part: String,
}

/// The label table of every category this process knows, built-in first.
pub fn label_table() -> Vec<CategoryLabels> {
    crate::categories()
        .map(|c| CategoryLabels {
            name: c.name.to_string(),
            synset: c.synset.to_string(),
            declared: !c.is_builtin(),
            labels: c
                .global_labels()
                .zip(c.parts)
                .map(|(label, part)| PartLabel {
                    label,
                    part: (*part).to_string(),
                })
                .collect(),
        })
        .collect()
}

/// Installs the declared categories of a recorded label table (a dataset's `dataset.json`)
/// and checks that they get the labels recorded.
pub fn install_table(table: &[CategoryLabels]) -> Result<(), CategoryError> {
    let decls: Vec<CategoryDecl> = table
        .iter()
        .filter(|c| c.declared)
        .map(|c| CategoryDecl {
            name: c.name.clone(),
            synset: c.synset.clone(),
            parts: c.labels.iter().map(|l| l.part.clone()).collect(),
        })
        .collect();
    install(&decls)?;
    let now = label_table();
    for recorded in table {
        if !now.contains(recorded) {
            return Err(invalid(
                &recorded.name,
                "its recorded labels differ from the labels this langshape gives it; the label table was edited or written by another version",
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_follow_the_sorted_names_whatever_the_order_declared() {
        let spoon = CategoryDecl::new("spoon", &["bowl", "handle"]);
        let hammer = CategoryDecl::new("hammer", &["head", "handle"]);
        let a = allocate(&[spoon.clone(), hammer.clone()]).unwrap();
        let b = allocate(&[hammer.clone(), spoon.clone(), hammer.clone()]).unwrap();
        assert_eq!(a, b);
        assert_eq!(a[0].0.name, "hammer");
        assert_eq!((a[0].1, a[1].1), (50, 52));
    }

    #[test]
    fn bad_declarations_are_named() {
        let err = |d: CategoryDecl| allocate(&[d]).unwrap_err().to_string();
        assert!(err(CategoryDecl::new("mug", &["x"])).contains("built-in category `mug`"));
        assert!(err(CategoryDecl::new("Hammer", &["head"])).contains("lower-case"));
        assert!(err(CategoryDecl::new("hammer", &[])).contains("between 1 and"));
        assert!(err(CategoryDecl::new("hammer", &["head", "head"])).contains("twice"));
        let mut d = CategoryDecl::new("hammer", &["head"]);
        d.synset = "../x".into();
        assert!(err(d).contains("plain folder name"));
        let twice = allocate(&[
            CategoryDecl::new("hammer", &["head"]),
            CategoryDecl::new("hammer", &["handle"]),
        ])
        .unwrap_err();
        assert!(twice.to_string().contains("declared twice"), "{twice}");
        let many: Vec<CategoryDecl> = (0..7)
            .map(|i| {
                let parts: Vec<String> = (0..32).map(|p| format!("p{p}")).collect();
                let parts: Vec<&str> = parts.iter().map(String::as_str).collect();
                CategoryDecl::new(&format!("c{i}"), &parts)
            })
            .collect();
        assert!(
            allocate(&many)
                .unwrap_err()
                .to_string()
                .contains("at most 205")
        );
    }

    #[test]
    fn one_set_per_process_and_the_lookups_find_it() {
        let set = [
            CategoryDecl::new("spoon", &["bowl", "handle"]),
            CategoryDecl::new("power drill", &["handle", "chuck", "body"]),
        ];
        let cats = install(&set).unwrap();
        assert_eq!(install(&[set[1].clone(), set[0].clone()]).unwrap(), cats);
        assert_eq!(install(&[]).unwrap(), cats);
        let other = install(&[CategoryDecl::new("hammer", &["head"])]).unwrap_err();
        assert!(matches!(other, CategoryError::Conflict { .. }), "{other}");
        let drill = crate::category_by_name("power drill").unwrap();
        assert_eq!((drill.synset, drill.first_label), ("power_drill", 50));
        assert_eq!(crate::category_by_synset("spoon").unwrap().first_label, 53);
        assert_eq!(
            crate::category_of_label(54).unwrap().part_name(54),
            Some("handle")
        );
        assert_eq!(crate::num_labels(), 55);
        assert!(crate::part_names().contains(&"chuck"));
        assert_eq!(crate::categories().count(), 18);
        let table = label_table();
        assert_eq!(table.len(), 18);
        install_table(&table).unwrap();
        let mut edited = table.clone();
        edited[17].labels[0].label = 60;
        assert!(install_table(&edited).is_err());
    }
}
