//! The manifest's physical ranges: `[scale]` (each category's real tabletop size) and
//! `[mass]` (each category's real mass), from which ingest draws every object's size and mass.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// Real tabletop sizes: the range of the longest bounding-box side of each category, metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ScaleRanges {
    /// Longest-side range of an airplane, [min, max] metres.
    pub airplane: [f64; 2],
    /// Longest-side range of a bag, [min, max] metres.
    pub bag: [f64; 2],
    /// Longest-side range of a cap, [min, max] metres.
    pub cap: [f64; 2],
    /// Longest-side range of a car, [min, max] metres.
    pub car: [f64; 2],
    /// Longest-side range of a chair, [min, max] metres.
    pub chair: [f64; 2],
    /// Longest-side range of an earphone, [min, max] metres.
    pub earphone: [f64; 2],
    /// Longest-side range of a guitar, [min, max] metres.
    pub guitar: [f64; 2],
    /// Longest-side range of a knife, [min, max] metres.
    pub knife: [f64; 2],
    /// Longest-side range of a lamp, [min, max] metres.
    pub lamp: [f64; 2],
    /// Longest-side range of a laptop, [min, max] metres.
    pub laptop: [f64; 2],
    /// Longest-side range of a motorbike, [min, max] metres.
    pub motorbike: [f64; 2],
    /// Longest-side range of a mug, [min, max] metres.
    pub mug: [f64; 2],
    /// Longest-side range of a pistol, [min, max] metres.
    pub pistol: [f64; 2],
    /// Longest-side range of a rocket, [min, max] metres.
    pub rocket: [f64; 2],
    /// Longest-side range of a skateboard, [min, max] metres.
    pub skateboard: [f64; 2],
    /// Longest-side range of a table, [min, max] metres.
    pub table: [f64; 2],
}

impl Default for ScaleRanges {
    fn default() -> Self {
        Self {
            airplane: [0.20, 0.35],
            bag: [0.20, 0.35],
            cap: [0.18, 0.26],
            car: [0.15, 0.30],
            chair: [0.15, 0.30],
            earphone: [0.12, 0.20],
            guitar: [0.30, 0.45],
            knife: [0.15, 0.30],
            lamp: [0.20, 0.40],
            laptop: [0.25, 0.35],
            motorbike: [0.20, 0.35],
            mug: [0.08, 0.14],
            pistol: [0.15, 0.25],
            rocket: [0.15, 0.35],
            skateboard: [0.25, 0.40],
            table: [0.20, 0.40],
        }
    }
}

impl ScaleRanges {
    /// The [min, max] longest-side range of `category` in metres; `None` for an unknown category
    /// name.
    pub fn get(&self, category: &str) -> Option<[f64; 2]> {
        Some(match category {
            "airplane" => self.airplane,
            "bag" => self.bag,
            "cap" => self.cap,
            "car" => self.car,
            "chair" => self.chair,
            "earphone" => self.earphone,
            "guitar" => self.guitar,
            "knife" => self.knife,
            "lamp" => self.lamp,
            "laptop" => self.laptop,
            "motorbike" => self.motorbike,
            "mug" => self.mug,
            "pistol" => self.pistol,
            "rocket" => self.rocket,
            "skateboard" => self.skateboard,
            "table" => self.table,
            _ => return None,
        })
    }
}

/// Real masses of tabletop objects of each category's `[scale]` size, [min, max] kg: a toy
/// car or a model airplane, a real mug, knife, laptop or pistol. Ingest draws an object's
/// mass at the quantile of its drawn size (bigger objects are heavier).
pub const DEFAULT_MASS_KG: [(&str, [f64; 2]); 16] = [
    ("airplane", [0.15, 0.5]),
    ("bag", [0.2, 0.8]),
    ("cap", [0.06, 0.15]),
    ("car", [0.15, 0.6]),
    ("chair", [0.1, 0.5]),
    ("earphone", [0.15, 0.35]),
    ("guitar", [0.3, 0.9]),
    ("knife", [0.05, 0.2]),
    ("lamp", [0.3, 1.2]),
    ("laptop", [1.0, 2.0]),
    ("motorbike", [0.2, 0.8]),
    ("mug", [0.25, 0.45]),
    ("pistol", [0.4, 1.0]),
    ("rocket", [0.05, 0.3]),
    ("skateboard", [0.4, 1.5]),
    ("table", [0.3, 1.5]),
];

/// `[mass]`: per category name, the [min, max] kg mass of its objects at their `[scale]`
/// size, replacing [`DEFAULT_MASS_KG`]'s.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(transparent)]
pub struct MassRanges(pub BTreeMap<String, [f64; 2]>);

impl MassRanges {
    /// The [min, max] kg range of `category`: the manifest's, else the default; `None` for a
    /// category with neither (a declared one gives its own in the side-car).
    pub fn get(&self, category: &str) -> Option<[f64; 2]> {
        self.0.get(category).copied().or_else(|| {
            DEFAULT_MASS_KG
                .iter()
                .find(|(c, _)| *c == category)
                .map(|(_, r)| *r)
        })
    }

    /// No category overridden (the manifest copy then leaves `[mass]` out).
    pub fn is_default(&self) -> bool {
        self.0.is_empty()
    }
}
