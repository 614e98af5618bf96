//! The grounding model's examples from a finished build: the split's (object, part) keys, their
//! sentences in the chosen language modes and the clouds (partial, merged or full) downsampled to
//! the model's point count.

use crate::input::SplitMode;
use crate::input::sample_indices;
use anyhow::Result;
use anyhow::bail;
use langshape_geometry::Rng;
use langshape_geometry::SeedKey;
use langshape_grounding::GroundingParams;
use langshape_grounding::InputKind;
use langshape_grounding::normalize_unit_sphere;
use langshape_schema::CloudKind;
use std::collections::BTreeMap;
use std::collections::BTreeSet;
use std::path::Path;

/// What to read from a build.
#[derive(Debug, Clone)]
pub struct DataSpec {
    /// Which split column selects the (object, part) keys (unused with `compositional`).
    pub split_mode: SplitMode,
    /// train, val or test
    pub split: String,
    /// language modes to keep (empty: all)
    pub modes: Vec<String>,
    /// a compositional subset (`table`, `mug`) instead of the split column
    pub compositional: Option<String>,
    /// with `compositional`, the training role: `related` or `non_related`
    pub compositional_train: String,
    /// Which clouds the examples show: one partial view, a placement's views merged, or the full
    /// cloud.
    pub input: InputKind,
    /// Seed of the view choice and the downsampling.
    pub seed: u64,
    /// Points per cloud after downsampling (the model's input size).
    pub num_points: usize,
}

impl DataSpec {
    fn selects(&self, r: &langshape_schema::splits::SplitRecord) -> bool {
        match self.compositional.as_deref() {
            Some(subset) => {
                let role = match subset {
                    "table" => r.compositional_table.as_deref(),
                    _ => r.compositional_mug.as_deref(),
                };
                let wanted = match self.split.as_str() {
                    "train" => format!("{}_train", self.compositional_train),
                    "test" => "test".to_owned(),
                    // the subsets have no validation role: nothing is selected
                    _ => return false,
                };
                role == Some(wanted.as_str())
            }
            None => {
                let split = match self.split_mode {
                    SplitMode::PartWise => &r.part_wise,
                    SplitMode::ObjectWise => &r.object_wise,
                };
                *split == self.split
            }
        }
    }
}

/// One downsampled, normalised cloud.
#[derive(Debug, Clone)]
pub struct View {
    /// The object's id.
    pub object_id: String,
    /// The object's category name.
    pub category: String,
    /// the partial view's observation, the merged placement's index, or 0 for the full cloud
    pub observation: u16,
    /// The downsampled points, normalised into the unit sphere.
    pub points: Vec<[f32; 3]>,
    /// Each point's part label, in the same order.
    pub labels: Vec<u8>,
}

/// One training / evaluation example.
#[derive(Debug, Clone)]
pub struct Example {
    /// index into [`Examples::views`]
    pub view: usize,
    /// The instructed part's label.
    pub part_label: u8,
    /// The instructed part's name.
    pub part_name: String,
    /// The instruction sentence.
    pub sentence: String,
    /// The sentence's language mode.
    pub mode: String,
}

/// The examples of one split: the clouds they show and the (sentence, part) pairs on them.
#[derive(Debug, Default)]
pub struct Examples {
    /// Every downsampled cloud, referred to by index from [`Example::view`].
    pub views: Vec<View>,
    /// Every (sentence, part, view) example, in the order they were read.
    pub examples: Vec<Example>,
}

impl Examples {
    /// The ground-truth mask of an example: for each point of its view, whether it is on the
    /// instructed part.
    pub fn mask(&self, e: &Example) -> Vec<bool> {
        self.views[e.view]
            .labels
            .iter()
            .map(|&l| l == e.part_label)
            .collect()
    }

    /// A seeded subset of at most `n` examples (all when fewer), in their original order.
    pub fn subset(&self, n: usize, seed: u64) -> Vec<&Example> {
        if self.examples.len() <= n {
            return self.examples.iter().collect();
        }
        sample_indices(self.examples.len(), n, Rng::from_u64(seed))
            .into_iter()
            .map(|i| &self.examples[i])
            .collect()
    }
}

/// The clouds of one object an example may show, before downsampling.
pub(crate) struct RawCloud {
    observation: u16,
    points: Vec<[f32; 3]>,
    labels: Vec<u8>,
}

pub(crate) fn raw_clouds_of(
    rows: Vec<langshape_schema::CloudRecord>,
    input: InputKind,
) -> BTreeMap<String, (String, Vec<RawCloud>)> {
    let mut out: BTreeMap<String, (String, Vec<RawCloud>)> = BTreeMap::new();
    // merged views: (object, placement) -> points of its views in observation order
    let mut merged: BTreeMap<(String, u16), (String, RawCloud)> = BTreeMap::new();
    for r in rows {
        match (input, r.kind) {
            (InputKind::Partial, CloudKind::Partial) | (InputKind::Full, CloudKind::Full) => {
                out.entry(r.object_id)
                    .or_insert_with(|| (r.category.clone(), Vec::new()))
                    .1
                    .push(RawCloud {
                        observation: r.observation,
                        points: r.points,
                        labels: r.labels,
                    });
            }
            (InputKind::Merged, CloudKind::Partial) => {
                let placement = r.placement.unwrap_or(0);
                let entry = merged.entry((r.object_id, placement)).or_insert_with(|| {
                    (
                        r.category.clone(),
                        RawCloud {
                            observation: placement,
                            points: Vec::new(),
                            labels: Vec::new(),
                        },
                    )
                });
                // every view is in the object frame, so merging is concatenation
                entry.1.points.extend_from_slice(&r.points);
                entry.1.labels.extend_from_slice(&r.labels);
            }
            _ => {}
        }
    }
    for ((object_id, _), (category, cloud)) in merged {
        out.entry(object_id)
            .or_insert_with(|| (category, Vec::new()))
            .1
            .push(cloud);
    }
    out
}

/// Reads the examples of one split of a build.
pub fn load_examples(dir: &Path, spec: &DataSpec) -> Result<Examples> {
    // (object, part) keys of the split
    let mut keys: BTreeMap<(String, u8), String> = BTreeMap::new();
    for rows in crate::input::open(dir)?.shards::<langshape_schema::splits::SplitRecord>()? {
        let rows = rows?;
        for r in rows {
            if spec.selects(&r) {
                keys.insert((r.object_id, r.part_label), r.part_name);
            }
        }
    }
    let modes: BTreeSet<&str> = spec.modes.iter().map(String::as_str).collect();
    let mut sentences: Vec<(String, u8, String, String, String)> = Vec::new();
    for rows in crate::input::open(dir)?.shards::<langshape_schema::language::LanguageRecord>()? {
        let rows = rows?;
        for r in rows {
            if keys.contains_key(&(r.object_id.clone(), r.part_label))
                && (modes.is_empty() || modes.contains(r.mode.as_str()))
            {
                sentences.push((r.object_id, r.part_label, r.part_name, r.text, r.mode));
            }
        }
    }
    let objects: BTreeSet<&str> = keys.keys().map(|(o, _)| o.as_str()).collect();
    let mut out = Examples::default();
    let mut views_of: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for rows in crate::input::open(dir)?.shards::<langshape_schema::CloudRecord>()? {
        let rows: Vec<_> = rows?
            .into_iter()
            .filter(|r| objects.contains(r.object_id.as_str()))
            .collect();
        for (object_id, (category, clouds)) in raw_clouds_of(rows, spec.input) {
            for c in clouds {
                let (points, labels) =
                    downsample(&c.points, &c.labels, spec, &object_id, c.observation)?;
                views_of
                    .entry(object_id.clone())
                    .or_default()
                    .push(out.views.len());
                out.views.push(View {
                    object_id: object_id.clone(),
                    category: category.clone(),
                    observation: c.observation,
                    points: normalize_unit_sphere(&points),
                    labels,
                });
            }
        }
    }
    for (k, (object_id, part_label, part_name, text, mode)) in sentences.into_iter().enumerate() {
        let Some(views) = views_of.get(&object_id) else {
            continue;
        };
        let seed = SeedKey {
            build_seed: spec.seed,
            stage: "grounding_view",
            object_id: &object_id,
            part: i64::from(part_label),
            index: k as u64,
        };
        let view = views[seed.rng().below(views.len() as u64) as usize];
        out.examples.push(Example {
            view,
            part_label,
            part_name,
            sentence: text,
            mode,
        });
    }
    Ok(out)
}

/// Exactly `spec.num_points` of a cloud: a seeded subset, or every point plus seeded repeats
/// when the cloud is smaller.
pub(crate) fn downsample(
    points: &[[f32; 3]],
    labels: &[u8],
    spec: &DataSpec,
    object_id: &str,
    observation: u16,
) -> Result<(Vec<[f32; 3]>, Vec<u8>)> {
    let n = spec.num_points;
    if points.is_empty() || labels.len() != points.len() {
        bail!(
            "{object_id} cloud {observation}: {} points and {} labels",
            points.len(),
            labels.len()
        );
    }
    let idx = sample_indices(
        points.len(),
        n,
        SeedKey {
            build_seed: spec.seed,
            stage: "grounding_downsample",
            object_id,
            part: 0,
            index: u64::from(observation),
        }
        .rng(),
    );
    Ok((
        idx.iter().map(|&i| points[i]).collect(),
        idx.iter().map(|&i| labels[i]).collect(),
    ))
}

pub(crate) fn spec_of(params: &GroundingParams, seed: u64, split: &str) -> Result<DataSpec> {
    Ok(DataSpec {
        split_mode: params.split_mode.parse()?,
        split: split.to_owned(),
        modes: params.modes.clone(),
        compositional: params.compositional.clone(),
        compositional_train: params.compositional_train.clone(),
        input: params.input,
        seed,
        num_points: params.num_points,
    })
}
