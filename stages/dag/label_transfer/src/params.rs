//! Parameters of alignment and label transfer; they enter the stage's fingerprint, so every
//! field is explicit, serialisable and validated.

use serde::{Deserialize, Serialize};

use crate::error::TransferError;

/// Parameters of [`crate::align`] and [`crate::transfer_face_labels`]. Distances are relative
/// to the mesh's bounding-box diagonal so one manifest serves every object size.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct TransferParams {
    /// Area-weighted samples on the mesh surface; the ICP target (k-d tree built once).
    pub mesh_samples: usize,
    /// ICP iterations run for each of the 24 axis-permutation candidates.
    pub coarse_iterations: usize,
    /// Annotation points (and as many mesh samples) used per coarse iteration.
    pub coarse_points: usize,
    /// How many distinct coarse candidates are refined to convergence.
    pub refine_candidates: usize,
    /// Annotation points per iteration when refining the candidates; only the winner is then
    /// polished on all points, which is what keeps an object under 0.1 s.
    pub refine_points: usize,
    /// Iteration cap of each refining ICP and of the final polish on all points.
    pub max_iterations: usize,
    /// The refining ICP stops when no annotation bounding-box corner moves more than this
    /// fraction of the mesh diagonal in one iteration.
    pub convergence_tolerance: f64,
    /// Mesh samples matched back to the annotation points in the reverse half of the symmetric
    /// score that ranks the refined candidates (the score does not reward shrinking the points
    /// onto a part of the mesh). 0 ranks on the one-way error alone.
    pub reverse_samples: usize,
    /// Pairs farther than this many times the iteration's RMSE are ignored (trimmed ICP); never
    /// below the inlier distance, so a good fit keeps all its points.
    pub outlier_factor: f64,
    /// Inlier distance as a fraction of the mesh diagonal (fitness counts points within it).
    pub inlier_distance_ratio: f64,
    /// Quarantine when RMSE / mesh diagonal exceeds this.
    pub max_rmse_ratio: f64,
    /// Quarantine when the fraction of annotation points within the inlier distance is below.
    pub min_fitness: f64,
    /// Whether ICP refines the scale (otherwise it stays at the bounding-box estimate).
    pub refine_scale: bool,
    /// Random points per face that vote for its label (the centroid votes too).
    pub samples_per_face: usize,
    /// Whether a connected component whose votes are overwhelming takes the majority label.
    pub component_cleanup: bool,
    /// Area fraction of one label within a connected component at or above which the whole
    /// component takes that label (only used with `component_cleanup`).
    pub component_majority: f64,
    /// Whether faces whose vote is explained by a touching part are given their own
    /// component's label (see `labels` module docs: contact zones).
    pub contact_cleanup: bool,
    /// Distance, in annotation-point spacings (sqrt(mesh area / points)), within which another
    /// component's surface explains a face's foreign vote.
    pub contact_radius_spacings: f64,
    /// A label is supported on a component (and the component-majority cleanup leaves its
    /// faces alone) when at least this many of its annotation points lie on it unambiguously.
    pub part_support_points: usize,
    /// ... and at least this fraction of all the label's points (a part fused into a larger
    /// component holds nearly all of its own points; a contact strip holds a few).
    pub part_support_fraction: f64,
    /// A point is ambiguous (supports nothing) when a second component's surface is within
    /// this many annotation-point spacings of as near as its nearest one (coincident contact
    /// surfaces).
    pub support_margin_spacings: f64,
    /// A part with at least `part_support_points` annotation points whose recall (the share
    /// of its points whose nearest face carries its label) is below this was lost.
    pub min_part_recall: f64,
    /// Quarantine an object that lost a part; otherwise it is kept and flagged (the `objects`
    /// table's `lost_parts`, the card, `langshape validate`).
    pub quarantine_lost_parts: bool,
}

impl Default for TransferParams {
    fn default() -> Self {
        Self {
            mesh_samples: 20_000,
            coarse_iterations: 6,
            coarse_points: 200,
            refine_candidates: 3,
            refine_points: 600,
            max_iterations: 60,
            convergence_tolerance: 5e-5,
            reverse_samples: 1_000,
            outlier_factor: 3.0,
            inlier_distance_ratio: 0.01,
            max_rmse_ratio: 0.02,
            min_fitness: 0.8,
            refine_scale: true,
            samples_per_face: 4,
            component_cleanup: true,
            component_majority: 0.9,
            contact_cleanup: true,
            contact_radius_spacings: 1.5,
            part_support_points: 8,
            part_support_fraction: 0.2,
            support_margin_spacings: 0.5,
            min_part_recall: 0.5,
            quarantine_lost_parts: false,
        }
    }
}

fn bad(field: &'static str, reason: impl Into<String>) -> TransferError {
    TransferError::InvalidParams {
        field,
        reason: reason.into(),
    }
}

fn positive_finite(field: &'static str, v: f64) -> Result<(), TransferError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(field, format!("must be finite and > 0, got {v}")))
    }
}

impl TransferParams {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), TransferError> {
        // Umeyama needs at least three correspondences; below ~100 samples the target surface is
        // too sparse to mean anything.
        if self.mesh_samples < 100 || self.mesh_samples > u32::MAX as usize {
            return Err(bad("mesh_samples", "must be in 100..=u32::MAX"));
        }
        if self.coarse_iterations == 0 {
            return Err(bad("coarse_iterations", "must be >= 1"));
        }
        if self.coarse_points < 3 {
            return Err(bad("coarse_points", "must be >= 3"));
        }
        if !(1..=24).contains(&self.refine_candidates) {
            return Err(bad("refine_candidates", "must be in 1..=24"));
        }
        if self.refine_points < 3 {
            return Err(bad("refine_points", "must be >= 3"));
        }
        if self.max_iterations == 0 {
            return Err(bad("max_iterations", "must be >= 1"));
        }
        positive_finite("convergence_tolerance", self.convergence_tolerance)?;
        if !(self.outlier_factor.is_finite() && self.outlier_factor >= 1.0) {
            return Err(bad("outlier_factor", "must be finite and >= 1"));
        }
        positive_finite("inlier_distance_ratio", self.inlier_distance_ratio)?;
        positive_finite("max_rmse_ratio", self.max_rmse_ratio)?;
        if !(0.0..=1.0).contains(&self.min_fitness) {
            return Err(bad("min_fitness", "must be in [0, 1]"));
        }
        if self.samples_per_face > 256 {
            return Err(bad("samples_per_face", "must be <= 256"));
        }
        // Below one half a "majority" could be a minority; the cleanup would then be arbitrary.
        if !(self.component_majority > 0.5 && self.component_majority <= 1.0) {
            return Err(bad("component_majority", "must be in (0.5, 1]"));
        }
        if !(self.contact_radius_spacings.is_finite()
            && (0.0..=10.0).contains(&self.contact_radius_spacings))
        {
            return Err(bad("contact_radius_spacings", "must be in [0, 10]"));
        }
        if !(0.0..=1.0).contains(&self.part_support_fraction) {
            return Err(bad("part_support_fraction", "must be in [0, 1]"));
        }
        if !(self.support_margin_spacings.is_finite()
            && (0.0..=10.0).contains(&self.support_margin_spacings))
        {
            return Err(bad("support_margin_spacings", "must be in [0, 10]"));
        }
        if !(0.0..=1.0).contains(&self.min_part_recall) {
            return Err(bad("min_part_recall", "must be in [0, 1]"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_round_trip() {
        let p = TransferParams::default();
        assert_eq!(p.validate(), Ok(()));
        let s = toml::to_string(&p).unwrap();
        let back: TransferParams = toml::from_str(&s).unwrap();
        assert_eq!(back, p);
    }

    #[test]
    fn partial_toml_uses_defaults_and_unknown_fields_fail() {
        let p: TransferParams = toml::from_str("samples_per_face = 7").unwrap();
        assert_eq!(p.samples_per_face, 7);
        assert_eq!(p.mesh_samples, TransferParams::default().mesh_samples);
        assert!(toml::from_str::<TransferParams>("sample_per_face = 7").is_err());
    }

    #[test]
    fn validate_names_the_field() {
        let cases: Vec<(TransferParams, &str)> = vec![
            (
                TransferParams {
                    mesh_samples: 10,
                    ..Default::default()
                },
                "mesh_samples",
            ),
            (
                TransferParams {
                    convergence_tolerance: f64::NAN,
                    ..Default::default()
                },
                "convergence_tolerance",
            ),
            (
                TransferParams {
                    min_fitness: 1.5,
                    ..Default::default()
                },
                "min_fitness",
            ),
            (
                TransferParams {
                    component_majority: 0.4,
                    ..Default::default()
                },
                "component_majority",
            ),
            (
                TransferParams {
                    refine_candidates: 0,
                    ..Default::default()
                },
                "refine_candidates",
            ),
            (
                TransferParams {
                    outlier_factor: 0.5,
                    ..Default::default()
                },
                "outlier_factor",
            ),
        ];
        for (p, name) in cases {
            match p.validate() {
                Err(TransferError::InvalidParams { field, .. }) => assert_eq!(field, name),
                other => panic!("{name}: {other:?}"),
            }
        }
    }
}
