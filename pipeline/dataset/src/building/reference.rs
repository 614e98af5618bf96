//! The manifest reference that `langshape manifest --defaults` prints and `manifests/full.toml`
//! is: every key of every section with its default, generated from the code.
//!
//! A section's values are its `Default` serialized to TOML, so the reference cannot drift from
//! what a build uses; each key's line of meaning is the first sentence of its field's `///`
//! doc comment, read through the type's JSON schema (`schemars`). A key without a doc comment
//! is an error ([`ReferenceError::Undocumented`]), so a field added without one fails the test
//! that compares `manifests/full.toml` with the generated text.

use schemars::JsonSchema;
use serde::Serialize;
use serde_json::Value;

/// Why the reference could not be generated.
#[derive(Debug, thiserror::Error)]
pub enum ReferenceError {
    /// A section's value did not serialize to TOML.
    #[error("section [{section}] does not serialize to TOML: {message}")]
    Serialize {
        /// The section's dotted name.
        section: String,
        /// The serializer's message.
        message: String,
    },
    /// A key has no doc comment to describe it.
    #[error("manifest key `{key}` has no doc comment: document its field (with its unit)")]
    Undocumented {
        /// The dotted key.
        key: String,
    },
}

/// How a section's values are shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// The code's defaults: the section may be left out.
    Defaults,
    /// A required section with no meaningful default: the values are an example.
    Example,
    /// An optional section absent by default: shown commented out.
    Commented,
}

/// One section of the reference: its dotted name, its type's schema and its values as TOML.
#[derive(Debug, Clone)]
pub struct Section {
    name: String,
    schema: Value,
    toml: String,
    kind: Kind,
    note: Option<String>,
}

impl Section {
    fn new<T: JsonSchema + Serialize>(
        name: &str,
        value: &T,
        kind: Kind,
        note: Option<&str>,
    ) -> Result<Self, ReferenceError> {
        let err = |message: String| ReferenceError::Serialize {
            section: name.to_string(),
            message,
        };
        // Serialized as it is (not through `toml::Table`, which sorts keys), so keys keep
        // their fields' order; the nested tables' headers then get the section's name.
        let body = toml::to_string(value).map_err(|e| err(e.to_string()))?;
        let mut toml = format!("[{name}]\n");
        for line in body.lines() {
            match line.strip_prefix('[') {
                Some(rest) => toml.push_str(&format!("[{name}.{rest}\n")),
                None => toml.push_str(&format!("{line}\n")),
            }
        }
        Ok(Self {
            name: name.to_string(),
            schema: schemars::schema_for!(T).to_value(),
            toml,
            kind,
            note: note.map(str::to_string),
        })
    }

    /// A section shown with the code's defaults (`value` is `T::default()` or what stands in
    /// for it).
    pub fn defaults<T: JsonSchema + Serialize>(
        name: &str,
        value: &T,
    ) -> Result<Self, ReferenceError> {
        Self::new(name, value, Kind::Defaults, None)
    }

    /// A required section without meaningful defaults, shown with example values.
    pub fn example<T: JsonSchema + Serialize>(
        name: &str,
        value: &T,
        note: &str,
    ) -> Result<Self, ReferenceError> {
        Self::new(name, value, Kind::Example, Some(note))
    }

    /// An optional section (absent by default), shown commented out with `value`.
    pub fn commented<T: JsonSchema + Serialize>(
        name: &str,
        value: &T,
        note: &str,
    ) -> Result<Self, ReferenceError> {
        Self::new(name, value, Kind::Commented, Some(note))
    }

    /// Appends this section's text to `out`.
    fn render(&self, out: &mut String) -> Result<(), ReferenceError> {
        let prefix = if self.kind == Kind::Commented {
            "# "
        } else {
            ""
        };
        let root_parts: Vec<&str> = self.name.split('.').collect();
        let mut path: Vec<String> = Vec::new();
        let mut pending_keys: Option<(Vec<String>, Vec<String>)> = None;
        let mut first = true;
        for line in self.toml.lines() {
            if let Some(header) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
                if let Some((p, seen)) = pending_keys.take() {
                    self.unset_keys(out, prefix, &p, &seen)?;
                }
                path = header.split('.').map(str::to_string).collect();
                let rel = &path[root_parts.len().min(path.len())..];
                out.push('\n');
                if first {
                    first = false;
                    let about = self.describe(&[])?.unwrap_or_default();
                    comment(out, "", &format!("[{header}] {about}"));
                    if let Some(note) = &self.note {
                        comment(out, "", note);
                    }
                } else if let Some(about) = self.describe(rel)? {
                    comment(out, prefix, &about);
                }
                out.push_str(&format!("{prefix}{line}\n"));
                pending_keys = Some((rel.to_vec(), Vec::new()));
                continue;
            }
            let Some((key, _)) = line.split_once(" = ") else {
                continue;
            };
            let rel_table: Vec<String> = path[root_parts.len().min(path.len())..].to_vec();
            // A map's entries (`[mass]`'s categories) share the table's own description.
            if !self.is_map(&rel_table) {
                let mut rel = rel_table.clone();
                rel.push(key.to_string());
                let about = self
                    .describe(&rel)?
                    .ok_or_else(|| self.undocumented(&rel))?;
                comment(out, prefix, &about);
            }
            out.push_str(&format!("{prefix}{line}\n"));
            if let Some((_, seen)) = pending_keys.as_mut() {
                seen.push(key.to_string());
            }
        }
        if let Some((p, seen)) = pending_keys.take() {
            self.unset_keys(out, prefix, &p, &seen)?;
        }
        Ok(())
    }

    /// The keys of the table at `rel` that are unset by default (an absent `Option`), each
    /// shown commented out with its meaning, so the reference names every key.
    fn unset_keys(
        &self,
        out: &mut String,
        prefix: &str,
        rel: &[String],
        seen: &[String],
    ) -> Result<(), ReferenceError> {
        let Some(table) = self.table_schema(rel, seen) else {
            return Ok(());
        };
        let Some(props) = table.get("properties").and_then(Value::as_object) else {
            return Ok(());
        };
        for (key, prop) in props {
            if seen.iter().any(|s| s == key) || self.is_table(prop) {
                continue;
            }
            let mut full = rel.to_vec();
            full.push(key.clone());
            let about = self
                .describe(&full)?
                .ok_or_else(|| self.undocumented(&full))?;
            comment(out, prefix, &about);
            out.push_str(&format!("# {key} =   (unset by default)\n"));
        }
        Ok(())
    }

    fn undocumented(&self, rel: &[String]) -> ReferenceError {
        let mut key = vec![self.name.clone()];
        key.extend(rel.iter().cloned());
        ReferenceError::Undocumented { key: key.join(".") }
    }

    /// Follows `$ref`, and `anyOf` / `oneOf` of an `Option`, to the schema that describes a
    /// value.
    fn resolve<'a>(&'a self, schema: &'a Value) -> &'a Value {
        if let Some(r) = schema.get("$ref").and_then(Value::as_str)
            && let Some(name) = r.strip_prefix("#/$defs/")
            && let Some(def) = self.schema.get("$defs").and_then(|d| d.get(name))
        {
            return self.resolve(def);
        }
        for alt in ["anyOf", "oneOf"] {
            if let Some(list) = schema.get(alt).and_then(Value::as_array) {
                let non_null: Vec<&Value> = list
                    .iter()
                    .filter(|s| s.get("type").and_then(Value::as_str) != Some("null"))
                    .collect();
                if let [one] = non_null.as_slice() {
                    return self.resolve(one);
                }
            }
        }
        schema
    }

    /// Whether the table at `rel` is a map (keys chosen by the user, no fields).
    fn is_map(&self, rel: &[String]) -> bool {
        let mut s = self.resolve(&self.schema);
        for part in rel {
            match self.property(s, part) {
                Some(p) => s = self.resolve(p),
                None => return false,
            }
        }
        s.get("properties").is_none() && s.get("additionalProperties").is_some()
    }

    fn is_table(&self, prop: &Value) -> bool {
        self.resolve(prop).get("properties").is_some()
    }

    /// The object schema of the table at `rel` that has the `seen` keys: for an enum (a
    /// tagged `[source]`), the variant holding them.
    fn table_schema(&self, rel: &[String], seen: &[String]) -> Option<&Value> {
        let mut s = self.resolve(&self.schema);
        for part in rel {
            s = self.resolve(self.property(s, part)?);
        }
        if s.get("properties").is_some() {
            return Some(s);
        }
        let variants = s.get("oneOf").or_else(|| s.get("anyOf"))?.as_array()?;
        variants.iter().map(|v| self.resolve(v)).find(|v| {
            seen.iter()
                .all(|k| v.get("properties").and_then(|p| p.get(k)).is_some())
        })
    }

    /// The schema of property `key` of an object schema, or of the first variant of an enum
    /// schema that has it.
    fn property<'a>(&'a self, schema: &'a Value, key: &str) -> Option<&'a Value> {
        if let Some(p) = schema.get("properties").and_then(|p| p.get(key)) {
            return Some(p);
        }
        let variants = schema.get("oneOf").or_else(|| schema.get("anyOf"))?;
        variants
            .as_array()?
            .iter()
            .find_map(|v| self.resolve(v).get("properties")?.get(key))
    }

    /// The first sentence of the doc comment of the key (or table) at `rel`, relative to the
    /// section; `Ok(None)` when it has none. A tag key (`kind`) is described by its values.
    fn describe(&self, rel: &[String]) -> Result<Option<String>, ReferenceError> {
        let Some((last, parents)) = rel.split_last() else {
            let root = self.resolve(&self.schema);
            return Ok(root
                .get("description")
                .or_else(|| self.schema.get("description"))
                .and_then(Value::as_str)
                .map(section_title));
        };
        let mut s = self.resolve(&self.schema);
        for part in parents {
            match self.property(s, part) {
                Some(p) => s = self.resolve(p),
                None => return Ok(None),
            }
        }
        let Some(prop) = self.property(s, last) else {
            return Ok(None);
        };
        if let Some(d) = prop
            .get("description")
            .or_else(|| self.resolve(prop).get("description"))
            .and_then(Value::as_str)
        {
            return Ok(Some(first_sentence(d)));
        }
        Ok(self.tag_values(s, last))
    }

    /// `one of `a`, `b``: the values an internally tagged enum's tag key takes.
    fn tag_values(&self, schema: &Value, key: &str) -> Option<String> {
        let variants = schema.get("oneOf").or_else(|| schema.get("anyOf"))?;
        let values: Vec<String> = variants
            .as_array()?
            .iter()
            .filter_map(|v| {
                let p = self.resolve(v).get("properties")?.get(key)?;
                p.get("const")
                    .or_else(|| p.get("enum").and_then(|e| e.get(0)))
                    .and_then(Value::as_str)
                    .map(|c| format!("`{c}`"))
            })
            .collect();
        (!values.is_empty()).then(|| format!("One of {}.", values.join(", ")))
    }
}

/// A section's title: the first paragraph of its type's doc comment, without a leading
/// `` `[name]`: `` (the header already says it).
fn section_title(doc: &str) -> String {
    let para = clean(doc.split("\n\n").next().unwrap_or(doc));
    match para.strip_prefix('`').and_then(|p| p.split_once("`: ")) {
        Some((name, rest)) if name.starts_with('[') => {
            let mut c = rest.chars();
            c.next()
                .map(|f| f.to_uppercase().chain(c).collect())
                .unwrap_or_default()
        }
        _ => para,
    }
}

/// A doc paragraph on one line, without rustdoc's link brackets.
fn clean(para: &str) -> String {
    para.split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .replace("[`", "`")
        .replace("`]", "`")
}

/// The first sentence of a doc comment, on one line and without rustdoc's link brackets: up
/// to the first `. ` that ends a sentence (followed by a capital, a digit or a backtick, and
/// not after `e.g` or `i.e`), or the whole first paragraph.
fn first_sentence(doc: &str) -> String {
    let para = doc.split("\n\n").next().unwrap_or(doc);
    let text = clean(para);
    let bytes = text.as_bytes();
    for (i, w) in bytes.windows(3).enumerate() {
        let ends = w[0] == b'.'
            && w[1] == b' '
            && (w[2].is_ascii_uppercase() || w[2].is_ascii_digit() || w[2] == b'`')
            && !text[..i].ends_with("e.g")
            && !text[..i].ends_with("i.e");
        if ends {
            return text[..=i].to_string();
        }
    }
    text
}

/// Appends `text` as `#` comment lines wrapped at 96 columns, each behind `prefix`.
fn comment(out: &mut String, prefix: &str, text: &str) {
    let mut line = String::new();
    for word in text.split_whitespace() {
        if !line.is_empty() && prefix.len() + 2 + line.len() + 1 + word.len() > 96 {
            out.push_str(&format!("{prefix}# {line}\n"));
            line.clear();
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        out.push_str(&format!("{prefix}# {line}\n"));
    }
}

/// The reference text: `header` (comment lines) and every section, in order.
pub fn render(header: &str, sections: &[Section]) -> Result<String, ReferenceError> {
    let mut out = String::new();
    for line in header.lines() {
        out.push_str(format!("# {line}").trim_end());
        out.push('\n');
    }
    for s in sections {
        s.render(&mut out)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A demo section.
    #[derive(Serialize, schemars::JsonSchema, Default)]
    struct Demo {
        /// Distance to travel, metres. More words follow.
        distance_m: f64,
        /// The inner table.
        inner: Inner,
        /// Unset unless asked for.
        #[serde(skip_serializing_if = "Option::is_none")]
        maybe: Option<u32>,
    }

    /// Inner.
    #[derive(Serialize, schemars::JsonSchema, Default)]
    struct Inner {
        /// A count.
        count: u32,
    }

    #[derive(Serialize, schemars::JsonSchema, Default)]
    struct Bare {
        undocumented: u32,
    }

    #[test]
    fn every_key_gets_its_first_sentence_and_unset_keys_are_named() {
        let s = Section::defaults("demo", &Demo::default()).unwrap();
        let text = render("head", &[s]).unwrap();
        assert!(text.starts_with("# head\n"), "{text}");
        assert!(
            text.contains("# [demo] A demo section.\n[demo]\n"),
            "{text}"
        );
        assert!(
            text.contains("# Distance to travel, metres.\ndistance_m = 0.0\n"),
            "{text}"
        );
        assert!(text.contains("# maybe =   (unset by default)"), "{text}");
        assert!(text.contains("# The inner table.\n[demo.inner]\n# A count.\ncount = 0\n"));
    }

    #[test]
    fn an_undocumented_key_is_an_error_naming_it() {
        let s = Section::defaults("bare", &Bare::default()).unwrap();
        let e = render("", &[s]).unwrap_err().to_string();
        assert!(e.contains("bare.undocumented"), "{e}");
    }

    #[test]
    fn a_commented_section_is_all_comments() {
        let s = Section::commented("demo.inner", &Inner::default(), "Optional.").unwrap();
        let text = render("", &[s]).unwrap();
        for line in text.lines().filter(|l| !l.is_empty()) {
            assert!(line.starts_with('#'), "{line}");
        }
    }
}
