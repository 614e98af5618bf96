//! How a mesh-folder entry sets its object's size, mass and up axis: the rules and their
//! side-car checks.

use std::collections::BTreeMap;
use std::path::Path;

use langshape_schema::Category;

use super::{EntryFile, sidecar_err};
use crate::error::SourceError;

/// Which axis of a mesh file points up; objects are stored +y up (ShapeNet's frame, the
/// trials' gravity along -y), so a mesh folder of z-up scans declares `up = "+z"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum UpAxis {
    /// +x is up.
    PlusX,
    /// -x is up.
    MinusX,
    /// +y is up (ShapeNet; no rotation).
    #[default]
    PlusY,
    /// -y is up.
    MinusY,
    /// +z is up (most scanners and CAD exports).
    PlusZ,
    /// -z is up.
    MinusZ,
}

impl UpAxis {
    /// Parses `+x`, `-x`, `+y`, `-y`, `+z`, `-z` (`x` means `+x`).
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "+x" | "x" => Self::PlusX,
            "-x" => Self::MinusX,
            "+y" | "y" => Self::PlusY,
            "-y" => Self::MinusY,
            "+z" | "z" => Self::PlusZ,
            "-z" => Self::MinusZ,
            _ => return None,
        })
    }

    /// A proper rotation (a quarter or half turn) taking this axis to +y.
    pub fn to_y_up(&self, [x, y, z]: [f32; 3]) -> [f32; 3] {
        match self {
            Self::PlusX => [-y, x, z],
            Self::MinusX => [y, -x, z],
            Self::PlusY => [x, y, z],
            Self::MinusY => [x, -y, -z],
            Self::PlusZ => [x, z, -y],
            Self::MinusZ => [x, -z, y],
        }
    }
}

/// How an object's mass is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MassRule {
    /// Drawn from a range: the side-car's `mass_kg` for a declared category, the manifest's
    /// `[mass]` for a built-in one (`None`).
    CategoryRange(Option<[f64; 2]>),
    /// The entry's own `mass_kg`.
    Given(f64),
}

impl MassRule {
    /// The `mass_source` column's value.
    pub fn source_name(&self) -> &'static str {
        match self {
            MassRule::CategoryRange(_) => "category_range",
            MassRule::Given(_) => "given",
        }
    }
}

/// How an object's metric size is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SizeRule {
    /// The longest side is drawn from a range: the side-car's `size_m` for a declared
    /// category, the manifest's `[scale]` for a built-in one (`None`).
    CategoryRange(Option<[f64; 2]>),
    /// The mesh's units are metres: scale 1.
    Native,
    /// Mesh units times this factor are metres.
    Given(f64),
}

impl SizeRule {
    /// The `scale_source` column's value.
    pub fn source_name(&self) -> &'static str {
        match self {
            SizeRule::CategoryRange(_) => "category_range",
            SizeRule::Native => "native",
            SizeRule::Given(_) => "given",
        }
    }
}

/// The size rule of one entry (`size`, `scale`, and the category's `size_m`).
pub(super) fn size_rule(
    sidecar: &Path,
    key: &str,
    category: &Category,
    entry: &EntryFile,
    sizes: &BTreeMap<String, [f64; 2]>,
) -> Result<SizeRule, SourceError> {
    if let Some(f) = entry.scale
        && !(f.is_finite() && f > 0.0 && f <= 1000.0)
    {
        return Err(sidecar_err(
            sidecar,
            format!("{key}.scale"),
            format!("must be a factor from mesh units to metres in (0, 1000], got {f}"),
        ));
    }
    match (entry.size.as_deref(), entry.scale) {
        (None | Some("native"), Some(f)) => Ok(SizeRule::Given(f)),
        (Some("native"), None) => Ok(SizeRule::Native),
        (Some("category"), Some(_)) => Err(sidecar_err(
            sidecar,
            format!("{key}.scale"),
            "a given scale keeps the mesh's size; leave out size = \"category\" or the scale"
                .into(),
        )),
        (None | Some("category"), None) => {
            if category.is_builtin() {
                return Ok(SizeRule::CategoryRange(None));
            }
            match sizes.get(category.name) {
                Some(r) => Ok(SizeRule::CategoryRange(Some(*r))),
                None => Err(sidecar_err(
                    sidecar,
                    format!("{key}.size"),
                    format!(
                        "{c} is a declared category without a size range: add size_m = [min, max] to [categories.{c}], or keep the meshes' own size with size = \"native\"",
                        c = category.name
                    ),
                )),
            }
        }
        (Some(other), _) => Err(sidecar_err(
            sidecar,
            format!("{key}.size"),
            format!("`{other}` is not `category` or `native`"),
        )),
    }
}

/// The mass rule of one entry (its `mass_kg`, else its category's range).
pub(super) fn mass_rule(
    sidecar: &Path,
    key: &str,
    category: &Category,
    entry: &EntryFile,
    masses: &BTreeMap<String, [f64; 2]>,
) -> Result<MassRule, SourceError> {
    if let Some(m) = entry.mass_kg {
        if !(m.is_finite() && m > 0.0 && m <= 100.0) {
            return Err(sidecar_err(
                sidecar,
                format!("{key}.mass_kg"),
                format!("must be a mass in (0, 100] kg, got {m}"),
            ));
        }
        return Ok(MassRule::Given(m));
    }
    if category.is_builtin() {
        return Ok(MassRule::CategoryRange(None));
    }
    match masses.get(category.name) {
        Some(r) => Ok(MassRule::CategoryRange(Some(*r))),
        None => Err(sidecar_err(
            sidecar,
            format!("{key}.mass_kg"),
            format!(
                "{c} is a declared category without a mass range: add mass_kg = [min, max] (kg) to [categories.{c}], or give this entry its mass_kg",
                c = category.name
            ),
        )),
    }
}

/// `[min, max]` within `(0, max]`, or the side-car error naming `key`.
pub(super) fn check_range(
    sidecar: &Path,
    key: String,
    range: Option<[f64; 2]>,
    max: f64,
    unit: &str,
) -> Result<(), SourceError> {
    if let Some([lo, hi]) = range
        && !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi && hi <= max)
    {
        return Err(sidecar_err(
            sidecar,
            key,
            format!("must be [min, max] {unit} with 0 < min <= max <= {max}, got [{lo}, {hi}]"),
        ));
    }
    Ok(())
}
