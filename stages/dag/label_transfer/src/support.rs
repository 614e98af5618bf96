//! Where the annotation points lie on the mesh, for the cleanups' safety rule and for the
//! transfer's quality without ground truth.
//!
//! Every annotation point is matched to its nearest surface sample (area-weighted samples,
//! several per point spacing), hence to a face, its connected component and, after voting,
//! its label. Two uses:
//! * **Support**: a label is *supported* on a component when enough of its annotation points
//!   lie on that component's surface and on no other's (a point as near to a second
//!   component, within a margin, is ambiguous: coincident contact surfaces, where parts touch,
//!   prove nothing). The component-majority cleanup never relabels a supported label's faces,
//!   so a handle fused into a mug's body (one component, 5% of its area) keeps its faces.
//! * **Agreement**: per part, the precision and recall of the face labels at the annotation
//!   points' nearest surface points against the points' own labels; a part whose recall falls
//!   below a threshold was lost by the transfer.

use std::collections::BTreeMap;
use std::num::NonZeroUsize;

use kiddo::SquaredEuclidean;
use langshape_geometry::{Mesh, Rng, SurfaceSampler};

use crate::align::{Tree, build_tree};
use crate::error::TransferError;

/// Nearest samples looked at for a point's second-nearest component.
const NEIGHBOURS: usize = 16;

/// Surface samples with the face each lies on, in a k-d tree.
pub(crate) struct SurfaceIndex {
    tree: Tree,
    faces: Vec<u32>,
}

/// Where one annotation point lies.
#[derive(Debug, Clone, Copy)]
pub(crate) struct OnSurface {
    /// The face of its nearest surface sample.
    pub face: u32,
    /// Whether no other component's surface comes within the margin of as near.
    pub unambiguous: bool,
}

impl SurfaceIndex {
    /// `samples` area-weighted samples of `mesh`.
    pub(crate) fn new(mesh: &Mesh, samples: usize, rng: &mut Rng) -> Result<Self, TransferError> {
        let sampler = SurfaceSampler::new(mesh);
        let mut points = Vec::with_capacity(samples);
        let mut faces = Vec::with_capacity(samples);
        for _ in 0..samples {
            let Some(s) = sampler.sample(rng) else { break };
            points.push([s.point.x as f32, s.point.y as f32, s.point.z as f32]);
            faces.push(s.face);
        }
        Ok(Self {
            tree: build_tree("surface samples", &points)?,
            faces,
        })
    }

    /// Where each point lies: its nearest sample's face, and whether the nearest sample of a
    /// different component is farther than the nearest by more than `margin_m`.
    pub(crate) fn locate(
        &self,
        points: &[[f64; 3]],
        component: &[u32],
        margin_m: f64,
    ) -> Vec<OnSurface> {
        let k =
            NonZeroUsize::new(NEIGHBOURS.min(self.faces.len().max(1))).unwrap_or(NonZeroUsize::MIN);
        points
            .iter()
            .map(|p| {
                let q = [p[0] as f32, p[1] as f32, p[2] as f32];
                let found = self
                    .tree
                    .query(&q)
                    .nearest_n::<SquaredEuclidean<f32>>(k)
                    .execute();
                let Some(first) = found.first() else {
                    return OnSurface {
                        face: 0,
                        unambiguous: false,
                    };
                };
                let face = self.faces[first.item as usize];
                let own = component[face as usize];
                let d1 = f64::from(first.distance).sqrt();
                let other = found
                    .iter()
                    .find(|n| component[self.faces[n.item as usize] as usize] != own)
                    .map(|n| f64::from(n.distance).sqrt());
                OnSurface {
                    face,
                    unambiguous: other.is_none_or(|d2| d2 - d1 > margin_m),
                }
            })
            .collect()
    }
}

/// Per (component, label), the annotation points of the label lying unambiguously on the
/// component; and per label, all its points.
pub(crate) struct Support {
    on_component: BTreeMap<(u32, u8), u32>,
    per_label: BTreeMap<u8, u32>,
}

impl Support {
    /// Counts where the points of each label lie.
    pub(crate) fn count(located: &[OnSurface], point_labels: &[u8], component: &[u32]) -> Self {
        let mut on_component = BTreeMap::new();
        let mut per_label = BTreeMap::new();
        for (at, &label) in located.iter().zip(point_labels) {
            *per_label.entry(label).or_insert(0) += 1;
            if at.unambiguous {
                *on_component
                    .entry((component[at.face as usize], label))
                    .or_insert(0) += 1;
            }
        }
        Self {
            on_component,
            per_label,
        }
    }

    /// Whether `label` is supported on `component`: at least `min_points` of its points lie
    /// there unambiguously, and at least `min_fraction` of all its points.
    pub(crate) fn supports(
        &self,
        component: u32,
        label: u8,
        min_points: usize,
        min_fraction: f64,
    ) -> bool {
        let here = self
            .on_component
            .get(&(component, label))
            .copied()
            .unwrap_or(0);
        let all = self.per_label.get(&label).copied().unwrap_or(0);
        here as usize >= min_points.max(1) && f64::from(here) >= min_fraction * f64::from(all)
    }
}

/// How one part's face labels agree with its annotation points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PartAgreement {
    /// Global part label.
    pub label: u8,
    /// Annotation points carrying the label.
    pub points: u32,
    /// Annotation points whose nearest surface point's face carries the label.
    pub predicted: u32,
    /// Points that carry the label and whose nearest face does too.
    pub correct: u32,
}

impl PartAgreement {
    /// `correct / predicted`; `None` when no point's face carries the label.
    pub fn precision(&self) -> Option<f64> {
        (self.predicted > 0).then(|| f64::from(self.correct) / f64::from(self.predicted))
    }

    /// `correct / points`; `None` for a label without points.
    pub fn recall(&self) -> Option<f64> {
        (self.points > 0).then(|| f64::from(self.correct) / f64::from(self.points))
    }
}

/// The transfer measured against the annotation itself (no ground truth needed).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AnnotationAgreement {
    /// Fraction of annotation points whose nearest face carries their own label.
    pub agreement: f64,
    /// Per label present in the annotation or on the faces, ascending.
    pub per_part: Vec<PartAgreement>,
}

impl AnnotationAgreement {
    /// Compares each point's label with the final label of its nearest face.
    pub(crate) fn measure(located: &[OnSurface], point_labels: &[u8], face_labels: &[u8]) -> Self {
        let empty = |label: u8| PartAgreement {
            label,
            points: 0,
            predicted: 0,
            correct: 0,
        };
        let mut per: BTreeMap<u8, PartAgreement> = BTreeMap::new();
        let mut correct = 0u32;
        for (at, &label) in located.iter().zip(point_labels) {
            let got = face_labels.get(at.face as usize).copied();
            let p = per.entry(label).or_insert_with(|| empty(label));
            p.points += 1;
            if got == Some(label) {
                p.correct += 1;
                correct += 1;
            }
            if let Some(got) = got {
                per.entry(got).or_insert_with(|| empty(got)).predicted += 1;
            }
        }
        Self {
            agreement: if point_labels.is_empty() {
                0.0
            } else {
                f64::from(correct) / point_labels.len() as f64
            },
            per_part: per.into_values().collect(),
        }
    }

    /// Labels with at least `min_points` annotation points whose recall is below
    /// `min_recall`: parts the transfer lost.
    pub fn lost_parts(&self, min_points: usize, min_recall: f64) -> Vec<u8> {
        self.per_part
            .iter()
            .filter(|p| p.points as usize >= min_points && p.recall().unwrap_or(0.0) < min_recall)
            .map(|p| p.label)
            .collect()
    }
}
