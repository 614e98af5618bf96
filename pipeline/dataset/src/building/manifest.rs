//! Build manifests (`manifests/*.toml`): parsing, defaults and validation before any work starts.
//!
//! Every section rejects unknown keys, so a typo fails with the key's name instead of being
//! silently ignored; values are checked for ranges and consistency, naming the offending key.

use std::path::{Path, PathBuf};

use langshape_label_transfer::TransferParams;
use langshape_render::RenderParams;
use langshape_schema::{CATEGORIES, Category, category_by_name};

pub use crate::physical::{MassRanges, ScaleRanges};
use serde::{Deserialize, Serialize};

/// Why a manifest was rejected; every variant names the manifest's path.
#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    /// The file could not be read.
    #[error("cannot read manifest {path}: {source}")]
    Read {
        /// The manifest's path.
        path: PathBuf,
        /// The I/O error reading it.
        source: std::io::Error,
    },
    /// The text is not valid TOML or does not fit the manifest's sections (an unknown key, a
    /// wrong type); the message points at the reference of every key.
    #[error("manifest {path} is not valid: {message}\n{REFERENCE_HINT}")]
    Parse {
        /// The manifest's path.
        path: PathBuf,
        /// The parser's message, with quoted values hidden.
        message: String,
    },
    /// A key is wrong: a value out of range or inconsistent with another key, a removed key, or a
    /// `[source]` key of the wrong type.
    #[error("manifest {path}: `{key}` {problem}")]
    Invalid {
        /// The manifest's path.
        path: PathBuf,
        /// The offending key, dotted (e.g. `build.shards`).
        key: String,
        /// What is wrong with it.
        problem: String,
    },
}

/// Where every key of every section is listed with its default: named by the errors of an
/// unknown key or a wrong type.
pub const REFERENCE_HINT: &str =
    "(every key with its default: `langshape manifest --defaults`, or manifests/full.toml)";

/// A parsed and validated build manifest: one field per TOML section, every section but `[build]`
/// and `[source]` defaulted when absent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// `[build]`: name, seed and shard count.
    pub build: BuildSection,
    /// `[source]`: where the objects come from.
    pub source: SourceSection,
    /// `[scale]`: the real size range of each category.
    #[serde(default)]
    pub scale: ScaleRanges,
    /// `[mass]`: the real mass range of each category (kg); unnamed ones keep the defaults.
    #[serde(default, skip_serializing_if = "MassRanges::is_default")]
    pub mass: MassRanges,
    /// `[label_transfer]`: the ICP alignment of annotation points to the scaled mesh.
    #[serde(default)]
    pub label_transfer: TransferParams,
    /// `[render]`: the observations rendered of each object.
    #[serde(default)]
    pub render: RenderParams,
    /// `[output]`: Parquet output tuning.
    #[serde(default)]
    pub output: OutputSection,
    /// What the dataset card and the hubs' metadata (Hugging Face, Croissant) say.
    #[serde(default)]
    pub card: CardSection,
    /// `[gripper]`: the parallel-jaw gripper grasps are sampled and simulated for.
    #[serde(default)]
    pub gripper: langshape_geometry::gripper::GripperConfig,
    /// `[grasp_sample]`: the antipodal grasp sampler.
    #[serde(default)]
    pub grasp_sample: langshape_grasp_sample::GraspParams,
    /// `[language]`: the sentences generated per (object, part).
    #[serde(default)]
    pub language: langshape_language::LanguageParams,
    /// `[grasp_label]`: the MuJoCo trials that label grasps.
    #[serde(default)]
    pub grasp_label: langshape_grasp_label::LabelParams,
    /// `[grounding]`, the downstream grounding model (`langshape train-grounding`), untyped:
    /// no dataset stage reads it; the downstream application types and checks it.
    #[serde(default, skip_serializing_if = "toml::Table::is_empty")]
    #[serde(deserialize_with = "untyped_section")]
    pub grounding: toml::Table,
    /// `[grasp_score]`, the downstream grasp scorer (`langshape train-scorer`), untyped.
    #[serde(default, skip_serializing_if = "toml::Table::is_empty")]
    #[serde(deserialize_with = "untyped_section")]
    pub grasp_score: toml::Table,
    /// `[grasp_detect]`, downstream grasp detection on observed clouds (`langshape grasp`,
    /// `benchmark-grasping`), untyped.
    #[serde(default, skip_serializing_if = "toml::Table::is_empty")]
    #[serde(deserialize_with = "untyped_section")]
    pub grasp_detect: toml::Table,
}

/// A downstream section read as it stands, from a manifest's TOML or from a build's
/// `dataset.json`, where an earlier build recorded the typed section with `null` for an unset
/// key: nulls are dropped (TOML has none), so such a build still opens.
fn untyped_section<'de, D: serde::Deserializer<'de>>(d: D) -> Result<toml::Table, D::Error> {
    fn drop_nulls(v: serde_json::Value) -> Option<serde_json::Value> {
        use serde_json::Value;
        match v {
            Value::Null => None,
            Value::Object(m) => Some(Value::Object(
                m.into_iter()
                    .filter_map(|(k, v)| drop_nulls(v).map(|v| (k, v)))
                    .collect(),
            )),
            Value::Array(a) => Some(Value::Array(a.into_iter().filter_map(drop_nulls).collect())),
            other => Some(other),
        }
    }
    let v = serde_json::Value::deserialize(d)?;
    let v = drop_nulls(v).unwrap_or_else(|| serde_json::Value::Object(Default::default()));
    match toml::Value::try_from(v).map_err(serde::de::Error::custom)? {
        toml::Value::Table(t) => Ok(t),
        other => Err(serde::de::Error::custom(format!(
            "expected a table, got a {}",
            other.type_str()
        ))),
    }
}

/// `[build]`: what identifies a build and how it is cut into shards.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BuildSection {
    /// A name for the dataset (`tiny`, `full`).
    pub name: String,
    /// The root of every random stream of the build.
    pub seed: u64,
    /// Number of shards objects are cut into (contiguous runs of the sorted object ids).
    pub shards: u32,
}

/// Where objects come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum SourceSection {
    /// The embedded generator, written into `DIR/source/` in the ShapeNet layouts and read
    /// back through the ShapeNet readers.
    Procedural {
        /// Objects generated per category.
        #[serde(default = "one")]
        per_category: u32,
        /// Category names (`mug`, ...); all 16 when absent.
        #[serde(default)]
        categories: Option<Vec<String>>,
        /// Seed of the generated shapes; the build seed when absent.
        #[serde(default)]
        seed: Option<u64>,
        /// Meshes with more triangles are quarantined before they are loaded (bounded time and
        /// memory per object); 2,000,000 when absent.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        max_triangles: Option<usize>,
    },
    /// ShapeNetCore v2 meshes with ShapeNet-part v0 (or `_normal`) annotations.
    Shapenet {
        /// The ShapeNetCore v2 root (mesh files).
        core_root: PathBuf,
        /// The ShapeNet-part root (part annotations).
        part_root: PathBuf,
        /// Which ShapeNet-part release the annotations come from.
        #[serde(default)]
        variant: PartVariantName,
        /// Category names (`mug`, ...); all 16 when absent.
        #[serde(default)]
        categories: Option<Vec<String>>,
        /// Meshes with more triangles are quarantined before they are loaded (bounded time and
        /// memory per object); 2,000,000 when absent.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        max_triangles: Option<usize>,
    },
    /// A folder of OBJ files with part groups and a `parts.toml` side-car.
    MeshFolder {
        /// The folder of OBJ files and their `parts.toml`.
        root: PathBuf,
        /// Meshes with more triangles are quarantined before they are loaded (bounded time and
        /// memory per object); 2,000,000 when absent.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        max_triangles: Option<usize>,
    },
}

fn one() -> u32 {
    1
}

/// The ShapeNet-part release of a `shapenet` source (`variant = "v0"` or `"normal"`).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum PartVariantName {
    /// `shapenetcore_partanno_segmentation_benchmark_v0` (`.pts` + `.seg`); the default.
    #[default]
    V0,
    /// `shapenetcore_partanno_segmentation_benchmark_v0_normal` (`.txt` with normals).
    Normal,
}

/// The dataset's description on the hubs: the card's front matter and `croissant.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct CardSection {
    /// The name the hubs show; `<build.name>: a LangSHAPE-style dataset` when absent.
    pub pretty_name: Option<String>,
    /// The license identifier (a Hugging Face / SPDX id such as `mit` or `cc-by-4.0`).
    /// `other` by default: a ShapeNet build falls under ShapeNet's terms of use, a mesh
    /// folder under its owner's; say which in the card you publish.
    pub license: String,
    /// Where the dataset is published (Croissant's `url`), when it is.
    pub url: Option<String>,
}

impl Default for CardSection {
    fn default() -> Self {
        Self {
            pretty_name: None,
            license: "other".into(),
            url: None,
        }
    }
}

/// Output tuning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSection {
    /// Objects per Parquet row group in the `clouds` table (13 rows each).
    pub cloud_objects_per_row_group: u32,
}

impl Default for OutputSection {
    fn default() -> Self {
        Self {
            cloud_objects_per_row_group: 4,
        }
    }
}

impl Manifest {
    /// Reads, parses and validates a manifest; relative source paths resolve against the
    /// manifest's own folder, so a manifest works from any working directory.
    pub fn load(path: &Path) -> Result<Self, ManifestError> {
        let text = std::fs::read_to_string(path).map_err(|source| ManifestError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let mut m = Self::parse(path, &text)?;
        let base = path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        let base = std::fs::canonicalize(&base).unwrap_or(base);
        match &mut m.source {
            SourceSection::Shapenet {
                core_root,
                part_root,
                ..
            } => {
                *core_root = base.join(&*core_root);
                *part_root = base.join(&*part_root);
            }
            SourceSection::MeshFolder { root, .. } => *root = base.join(&*root),
            SourceSection::Procedural { .. } => {}
        }
        if let Some(corpus) = &mut m.language.corpus {
            *corpus = base.join(&*corpus);
        }
        Ok(m)
    }

    /// Parses and validates manifest text (`path` is only used in messages).
    pub fn parse(path: &Path, text: &str) -> Result<Self, ManifestError> {
        // Checked first: a removed key of an untyped downstream section parses fine here.
        if let Some((key, problem)) = removed_key(text) {
            return Err(ManifestError::Invalid {
                path: path.to_path_buf(),
                key,
                problem,
            });
        }
        let mut m: Manifest = toml::from_str(text).map_err(|e| {
            // `[source]` is an internally tagged enum: serde buffers it before choosing the
            // variant, so toml's error loses the key and points at the section. Name it here.
            match diagnose_source(text) {
                Some((key, problem)) => ManifestError::Invalid {
                    path: path.to_path_buf(),
                    key,
                    problem,
                },
                None => ManifestError::Parse {
                    path: path.to_path_buf(),
                    message: hide_quoted_values(&e.to_string()),
                },
            }
        })?;
        m.validate(path)?;
        m.measure_user_gripper(path)?;
        Ok(m)
    }

    /// With a user gripper, `[gripper]` becomes its geometry measured from the MJCF, so the
    /// sampler, the reachability checks and the previews use the jaw that executes the grasps.
    fn measure_user_gripper(&mut self, path: &Path) -> Result<(), ManifestError> {
        let Some(u) = self.grasp_label.user_gripper.as_mut() else {
            return Ok(());
        };
        let bad = |key: &str, problem: String| ManifestError::Invalid {
            path: path.to_path_buf(),
            key: key.to_string(),
            problem,
        };
        if self.gripper != langshape_geometry::gripper::GripperConfig::default() {
            return Err(bad(
                "gripper",
                "a user gripper's geometry is measured from its MJCF \
                 ([grasp_label.user_gripper]); remove the [gripper] section"
                    .into(),
            ));
        }
        let measured = u
            .measure()
            .map_err(|e| bad("grasp_label.user_gripper", e.to_string()))?;
        self.gripper = measured.config.clone();
        u.measured.0 = Some(std::sync::Arc::new(measured));
        Ok(())
    }

    fn validate(&self, path: &Path) -> Result<(), ManifestError> {
        let bad = |key: &str, problem: String| ManifestError::Invalid {
            path: path.to_path_buf(),
            key: key.to_string(),
            problem,
        };
        if self.build.name.trim().is_empty() {
            return Err(bad("build.name", "must not be empty".into()));
        }
        if self.build.shards == 0 || self.build.shards > 99_999 {
            return Err(bad(
                "build.shards",
                format!("must be between 1 and 99999, got {}", self.build.shards),
            ));
        }
        let cats = match &self.source {
            SourceSection::Procedural {
                per_category,
                categories,
                ..
            } => {
                if *per_category == 0 || *per_category > 100_000 {
                    return Err(bad(
                        "source.per_category",
                        format!("must be between 1 and 100000, got {per_category}"),
                    ));
                }
                categories.as_ref()
            }
            SourceSection::Shapenet { categories, .. } => categories.as_ref(),
            SourceSection::MeshFolder { .. } => None,
        };
        if self.max_triangles() == 0 {
            return Err(bad("source.max_triangles", "must be at least 1".into()));
        }
        if let Some(cats) = cats {
            if cats.is_empty() {
                return Err(bad(
                    "source.categories",
                    "is empty; leave it out to use all 16".into(),
                ));
            }
            for c in cats {
                if category_by_name(c).is_none() {
                    let names: Vec<&str> = CATEGORIES.iter().map(|c| c.name).collect();
                    return Err(bad(
                        "source.categories",
                        format!("names unknown category `{c}`; known: {}", names.join(", ")),
                    ));
                }
            }
        }
        for c in &CATEGORIES {
            if let Some([lo, hi]) = self.scale.get(c.name)
                && !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi && hi <= 10.0)
            {
                return Err(bad(
                    &format!("scale.{}", c.name),
                    format!(
                        "must be [min, max] metres with 0 < min <= max <= 10, got [{lo}, {hi}]"
                    ),
                ));
            }
        }
        for (c, [lo, hi]) in &self.mass.0 {
            if category_by_name(c).is_none_or(|k| !k.is_builtin() || k.name != c) {
                return Err(bad(
                    &format!("mass.{c}"),
                    "is not a built-in category name (a declared category gives `mass_kg` in its parts.toml)".into(),
                ));
            }
            if !(lo.is_finite() && hi.is_finite() && *lo > 0.0 && lo <= hi && *hi <= 100.0) {
                return Err(bad(
                    &format!("mass.{c}"),
                    format!("must be [min, max] kg with 0 < min <= max <= 100, got [{lo}, {hi}]"),
                ));
            }
        }
        if self.output.cloud_objects_per_row_group == 0 {
            return Err(bad(
                "output.cloud_objects_per_row_group",
                "must be at least 1".into(),
            ));
        }
        self.render
            .validate()
            .map_err(|e| bad("render", e.to_string()))?;
        self.label_transfer
            .validate()
            .map_err(|e| bad("label_transfer", e.to_string()))?;
        self.gripper
            .validate()
            .map_err(|e| bad("gripper", e.to_string()))?;
        self.grasp_sample
            .validate()
            .map_err(|e| bad("grasp_sample", e.to_string()))?;
        self.language
            .validate()
            .map_err(|e| bad("language", e.to_string()))?;
        self.grasp_label
            .validate()
            .map_err(|e| bad("grasp_label", e.to_string()))?;
        // A user gripper's MJCF is compiled now, so a wrong file or adapter fails before work.
        if let Some(u) = &self.grasp_label.user_gripper {
            u.load()
                .map_err(|e| bad("grasp_label.user_gripper", e.to_string()))?;
        }
        Ok(())
    }

    /// The triangle limit of one mesh (`source.max_triangles`).
    pub fn max_triangles(&self) -> usize {
        let limit = match &self.source {
            SourceSection::Procedural { max_triangles, .. }
            | SourceSection::Shapenet { max_triangles, .. }
            | SourceSection::MeshFolder { max_triangles, .. } => *max_triangles,
        };
        limit.unwrap_or(langshape_source::obj::DEFAULT_MAX_TRIANGLES)
    }

    /// The categories the source is restricted to.
    pub fn categories(&self) -> Vec<&'static Category> {
        let names = match &self.source {
            SourceSection::Procedural { categories, .. }
            | SourceSection::Shapenet { categories, .. } => categories.clone(),
            SourceSection::MeshFolder { .. } => None,
        };
        match names {
            None => CATEGORIES.iter().collect(),
            Some(n) => CATEGORIES
                .iter()
                .filter(|c| n.iter().any(|x| category_by_name(x) == Some(*c)))
                .collect(),
        }
    }
}

/// The TOML error quotes the offending line; a secret pasted where it does not belong (an
/// `api_key = "sk-..."`) must not be printed back, so quoted lines keep only their key.
fn hide_quoted_values(message: &str) -> String {
    message
        .lines()
        .map(|line| {
            let quoted = line.split_once(" | ").filter(|(n, _)| {
                n.trim().chars().all(|c| c.is_ascii_digit()) && !n.trim().is_empty()
            });
            match quoted {
                Some((n, src)) => match src.split_once('=') {
                    Some((key, _)) => format!("{n} | {key}= <value not shown>"),
                    None => format!("{n} | {src}"),
                },
                None => line.to_string(),
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The TOML type a `[source]` key must have.
#[derive(Clone, Copy)]
enum SourceKeyType {
    UnsignedInteger,
    Text,
    TextArray,
}

impl SourceKeyType {
    fn accepts(self, v: &toml::Value) -> bool {
        match self {
            Self::UnsignedInteger => v.as_integer().is_some_and(|i| i >= 0),
            Self::Text => v.is_str(),
            Self::TextArray => v
                .as_array()
                .is_some_and(|a| a.iter().all(toml::Value::is_str)),
        }
    }

    fn describe(self) -> &'static str {
        match self {
            Self::UnsignedInteger => "a non-negative integer",
            Self::Text => "a string",
            Self::TextArray => "an array of strings",
        }
    }
}

/// Finds the `[source]` key that makes a manifest fail to parse: a wrong type or an unknown
/// key for its `kind`. Only types are reported, never values (a pasted secret stays hidden).
/// Keys earlier versions read and this one no longer does, with what to write instead.
const REMOVED_KEYS: &[(&str, &str, &str)] = &[
    (
        "grounding",
        "batch_norm",
        "was removed on 2026-12-23: the grounding model always has batch norm now (the measured best, docs/decisions/0047); delete the key",
    ),
    (
        "grasp_label",
        "density_kg_m3",
        "was removed on 2026-12-23: objects get real masses from [mass] (kg per category) or a mesh folder's mass_kg; delete the key",
    ),
];

/// A removed key the manifest still sets, named with its replacement.
fn removed_key(text: &str) -> Option<(String, String)> {
    let doc: toml::Table = text.parse().ok()?;
    REMOVED_KEYS.iter().find_map(|(section, key, problem)| {
        doc.get(*section)?.as_table()?.get(*key)?;
        Some((format!("{section}.{key}"), (*problem).to_string()))
    })
}

fn diagnose_source(text: &str) -> Option<(String, String)> {
    use SourceKeyType::{Text, TextArray, UnsignedInteger};
    let doc: toml::Table = text.parse().ok()?;
    let source = doc.get("source")?.as_table()?;
    let kind = source.get("kind")?.as_str()?;
    let keys: &[(&str, SourceKeyType)] = match kind {
        "procedural" => &[
            ("per_category", UnsignedInteger),
            ("categories", TextArray),
            ("seed", UnsignedInteger),
            ("max_triangles", UnsignedInteger),
        ],
        "shapenet" => &[
            ("core_root", Text),
            ("part_root", Text),
            ("variant", Text),
            ("categories", TextArray),
            ("max_triangles", UnsignedInteger),
        ],
        "mesh-folder" => &[("root", Text), ("max_triangles", UnsignedInteger)],
        _ => return None,
    };
    for (key, value) in source.iter().filter(|(k, _)| k.as_str() != "kind") {
        let name = format!("source.{key}");
        match keys.iter().find(|(k, _)| k == key) {
            None => {
                let known: Vec<&str> = keys.iter().map(|(k, _)| *k).collect();
                return Some((
                    name,
                    format!(
                        "is not a key of a `{kind}` source (known: kind, {}) {REFERENCE_HINT}",
                        known.join(", ")
                    ),
                ));
            }
            Some((_, ty)) if !ty.accepts(value) => {
                let got = match value.as_array() {
                    Some(_) => "an array with a non-string element".to_string(),
                    None => format!("a {}", value.type_str()),
                };
                return Some((name, format!("must be {}, got {got}", ty.describe())));
            }
            Some(_) => {}
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: &str = r#"
[build]
name = "t"
seed = 1
shards = 2
[source]
kind = "procedural"
per_category = 1
categories = ["mug", "knife"]
"#;

    #[test]
    fn parses_with_defaults() {
        let m = Manifest::parse(Path::new("t.toml"), OK).unwrap();
        assert_eq!(m.categories().len(), 2);
        assert_eq!(m.render, RenderParams::default());
    }

    #[test]
    fn unknown_key_is_named() {
        let text = OK.replace("shards = 2", "shards = 2\nshard_count = 3");
        let e = Manifest::parse(Path::new("t.toml"), &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("shard_count"), "{e}");
        let text = format!("{OK}\n[render]\npoints_per_veiw = 3\n");
        let e = Manifest::parse(Path::new("t.toml"), &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("points_per_veiw"), "{e}");
        assert!(e.contains("langshape manifest --defaults"), "{e}");
        assert!(e.contains("manifests/full.toml"), "{e}");
    }

    #[test]
    fn wrong_type_and_impossible_values_are_named() {
        let text = OK.replace("seed = 1", "seed = \"one\"");
        let e = Manifest::parse(Path::new("t.toml"), &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("seed"), "{e}");
        let text = OK.replace("shards = 2", "shards = 0");
        let e = Manifest::parse(Path::new("t.toml"), &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("build.shards"), "{e}");
        let text = OK.replace("\"knife\"", "\"knive\"");
        let e = Manifest::parse(Path::new("t.toml"), &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("knive"), "{e}");
        let text = format!("{OK}\n[scale]\nmug = [0.2, 0.1]\n");
        let e = Manifest::parse(Path::new("t.toml"), &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("scale.mug"), "{e}");
    }

    fn manifests_dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../manifests")
    }

    fn committed_manifests() -> Vec<PathBuf> {
        let mut paths: Vec<PathBuf> = std::fs::read_dir(manifests_dir())
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        paths.sort();
        paths
    }

    #[test]
    fn every_committed_manifest_loads() {
        let paths = committed_manifests();
        assert!(paths.len() >= 3, "{paths:?}");
        for path in paths {
            if let Err(e) = Manifest::load(&path) {
                panic!("{}: {e}", path.display());
            }
        }
    }

    #[test]
    fn a_removed_key_is_refused_with_what_to_do_instead() {
        let text = format!("{OK}\n[grounding]\nbatch_norm = true\n");
        let e = Manifest::parse(Path::new("t.toml"), &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("grounding.batch_norm"), "{e}");
        assert!(e.contains("always has batch norm"), "{e}");
    }
}
