//! The downstream application's manifest sections, `[grounding]`, `[grasp_score]` and
//! `[grasp_detect]`: typed and checked here, from the same manifest file the dataset
//! application reads (which keeps them untyped, so it compiles no model crate), and their
//! part of the manifest reference (`langshape manifest --defaults`).
//!
//! Each section rejects unknown keys, so a typo fails naming the file, the section and the
//! key, as every other manifest section does.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use langshape_dataset::building::reference::{ReferenceError, Section};
use langshape_dataset::manifest::{Manifest, REFERENCE_HINT};
use langshape_grasp_detect::DetectParams;
use langshape_grasp_score::ScorerParams;
use langshape_grounding::GroundingParams;

/// A manifest with its downstream sections typed and checked.
#[derive(Debug, Clone, PartialEq)]
pub struct DownstreamManifest {
    /// The manifest as the dataset application reads it.
    pub dataset: Manifest,
    /// `[grounding]`: how `train-grounding` trains the grounding model.
    pub grounding: GroundingParams,
    /// `[grasp_score]`: how `train-scorer` trains the grasp scorer.
    pub grasp_score: ScorerParams,
    /// `[grasp_detect]`: how candidates are sampled on an observed cloud.
    pub grasp_detect: DetectParams,
}

impl DownstreamManifest {
    /// Reads a manifest file: the dataset application's sections, then the downstream ones.
    pub fn load(path: &Path) -> Result<Self> {
        let dataset = Manifest::load(path)?;
        Self::from_manifest(dataset, path)
    }

    /// Checks only the downstream sections of the manifest file at `path`, for a command that
    /// reads the rest through the dataset application (`langshape build`): a typo there
    /// fails before a build starts rather than at training. Text that is not TOML is left to
    /// the dataset application to report.
    pub fn check_sections(path: &Path) -> Result<()> {
        let Ok(text) = std::fs::read_to_string(path) else {
            return Ok(());
        };
        let Ok(doc) = text.parse::<toml::Table>() else {
            return Ok(());
        };
        let section = |name: &str| match doc.get(name) {
            Some(toml::Value::Table(t)) => t.clone(),
            _ => toml::Table::new(),
        };
        let grounding: GroundingParams = typed(path, "grounding", &section("grounding"))?;
        let grasp_score: ScorerParams = typed(path, "grasp_score", &section("grasp_score"))?;
        let grasp_detect: DetectParams = typed(path, "grasp_detect", &section("grasp_detect"))?;
        check(path, &grounding, &grasp_score, &grasp_detect)
    }

    /// Types and checks the downstream sections of `dataset` (read from `path`, a manifest or
    /// a build's `dataset.json`, named in every message).
    pub fn from_manifest(dataset: Manifest, path: &Path) -> Result<Self> {
        let grounding: GroundingParams = typed(path, "grounding", &dataset.grounding)?;
        let grasp_score: ScorerParams = typed(path, "grasp_score", &dataset.grasp_score)?;
        let grasp_detect: DetectParams = typed(path, "grasp_detect", &dataset.grasp_detect)?;
        check(path, &grounding, &grasp_score, &grasp_detect)?;
        Ok(Self {
            dataset,
            grounding,
            grasp_score,
            grasp_detect,
        })
    }

    /// The manifest a finished build recorded in its `dataset.json`.
    pub fn of_build(build: &langshape_dataset::reader::Dataset) -> Result<Self> {
        let path: PathBuf = build.root().join("dataset.json");
        Self::from_manifest(build.manifest().clone(), &path)
    }
}

/// The downstream sections' values: ranges, and `grounding.modes` against the language modes.
fn check(
    path: &Path,
    grounding: &GroundingParams,
    grasp_score: &ScorerParams,
    grasp_detect: &DetectParams,
) -> Result<()> {
    let bad = |section: &str, problem: String| {
        anyhow::anyhow!("manifest {}: [{section}] {problem}", path.display())
    };
    grounding.validate().map_err(|e| bad("grounding", e))?;
    for mode in &grounding.modes {
        if langshape_language::Mode::parse(mode).is_none() {
            bail!(bad(
                "grounding",
                format!(
                    "modes: `{mode}` is not a language mode (expected one of {})",
                    langshape_language::Mode::ALL.map(|m| m.as_str()).join(", ")
                )
            ));
        }
    }
    grasp_score.validate().map_err(|e| bad("grasp_score", e))?;
    grasp_detect
        .validate()
        .map_err(|e| bad("grasp_detect", e.to_string()))
}

/// One downstream section, typed: an unknown key or a wrong type names the file, the section
/// and the key, and points at the reference.
fn typed<T: serde::de::DeserializeOwned>(
    path: &Path,
    section: &str,
    table: &toml::Table,
) -> Result<T> {
    toml::Value::Table(table.clone())
        .try_into()
        .map_err(|e: toml::de::Error| {
            anyhow::anyhow!(
                "manifest {} is not valid: [{section}]: {}\n{REFERENCE_HINT}",
                path.display(),
                hide_strings(e.message())
            )
        })
}

/// serde quotes a wrongly typed string value (`invalid type: string "..."`); a secret pasted
/// into the wrong key must not be printed back, so quoted text is hidden.
fn hide_strings(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    for (i, part) in message.split('"').enumerate() {
        if i > 0 {
            out.push('"');
        }
        let shown = if i % 2 == 1 {
            "<value not shown>"
        } else {
            part
        };
        out.push_str(shown);
    }
    out
}

/// The downstream sections of the manifest reference, with their code defaults.
pub fn reference_sections() -> Result<Vec<Section>, ReferenceError> {
    Ok(vec![
        Section::defaults("grounding", &GroundingParams::default())?,
        Section::defaults("grasp_score", &ScorerParams::default())?,
        Section::defaults("grasp_detect", &DetectParams::default())?,
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = "[build]\nname = \"t\"\nseed = 1\nshards = 1\n\
                        [source]\nkind = \"procedural\"\n";

    fn parse(extra: &str) -> Result<DownstreamManifest> {
        let path = Path::new("my.toml");
        let m = Manifest::parse(path, &format!("{BASE}{extra}"))?;
        DownstreamManifest::from_manifest(m, path)
    }

    #[test]
    fn absent_sections_take_the_defaults() {
        let m = parse("").unwrap();
        assert_eq!(m.grounding, GroundingParams::default());
        assert_eq!(m.grasp_score, ScorerParams::default());
        assert_eq!(m.grasp_detect, DetectParams::default());
    }

    #[test]
    fn a_set_key_is_read() {
        let m = parse("[grounding]\nepochs = 3\n[grasp_detect]\nmax_trials = 90\n").unwrap();
        assert_eq!(m.grounding.epochs, 3);
        assert_eq!(m.grasp_detect.max_trials, 90);
    }

    #[test]
    fn a_typo_in_a_downstream_section_names_the_file_section_and_key() {
        for (section, key) in [
            ("grounding", "epocs"),
            ("grasp_score", "learning_rat"),
            ("grasp_detect", "max_trails"),
        ] {
            let e = parse(&format!("[{section}]\n{key} = 1\n"))
                .unwrap_err()
                .to_string();
            assert!(e.contains("my.toml"), "{e}");
            assert!(e.contains(&format!("[{section}]")), "{e}");
            assert!(e.contains(key), "{e}");
            assert!(e.contains("langshape manifest --defaults"), "{e}");
        }
    }

    #[test]
    fn a_bad_value_and_an_unknown_mode_are_refused() {
        let e = parse("[grounding]\nmodes = [\"full_dat\"]\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("full_dat") && e.contains("my.toml"), "{e}");
        let e = parse("[grasp_detect]\nmax_trials = 0\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("grasp_detect") && e.contains("max_trials"),
            "{e}"
        );
    }

    #[test]
    fn a_string_in_the_wrong_key_is_not_printed_back() {
        let e = parse("[grasp_score]\nepochs = \"sk-secret\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("epochs") || e.contains("invalid type"), "{e}");
        assert!(!e.contains("sk-secret"), "{e}");
    }

    #[test]
    fn a_misspelt_section_is_refused_by_the_manifest() {
        let e = parse("[groundng]\nepochs = 3\n").unwrap_err().to_string();
        assert!(e.contains("groundng"), "{e}");
    }
}
