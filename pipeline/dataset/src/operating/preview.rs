//! `langshape preview`: finds one object's rows in a build folder's tables (objects, clouds,
//! grasps, grasp_labels, language), turns them into a `langshape_preview::Scene` and writes
//! the PNG.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use langshape_geometry::frames::pose_from_row_major;
use langshape_preview::{
    Camera, Caption, GraspGlyph, GraspTotals, LegendPart, Outcome, PinholeIntrinsics, Scene, Style,
};
use langshape_schema::{CloudKind, category_by_name};

use crate::run::read_manifest_copy;
use langshape_engine::BuildDir;
use langshape_engine::writer::{read_parquet, read_parquet_columns};

/// A preview that cannot be made; every message says what to do next.
#[derive(Debug, thiserror::Error)]
pub enum PreviewError {
    #[error(
        "{dir} has no `{table}` table: the {stage} stage has not been built there yet; run `langshape build MANIFEST --out {dir}` (and see `langshape status {dir}`)"
    )]
    /// A table the preview reads has no committed shard (or not the object's shard) yet.
    MissingTable {
        /// The build folder.
        dir: PathBuf,
        /// The missing table.
        table: &'static str,
        /// The stage that writes it.
        stage: &'static str,
    },
    #[error(
        "no object `{query}` in {dir}; object ids look like `<synset>/<model_id>` (a category name or a unique part of an id also works), e.g.: {examples}"
    )]
    /// No object id or category matches the query.
    UnknownObject {
        /// The object query as given.
        query: String,
        /// The build folder.
        dir: PathBuf,
        /// A few of the build's objects, as `id (category)`.
        examples: String,
    },
    /// The query matches more than one object.
    #[error("`{query}` matches {count} objects: {matches}; pass one id")]
    AmbiguousObject {
        /// The object query as given.
        query: String,
        /// How many objects it matches.
        count: usize,
        /// A few of the matching ids.
        matches: String,
    },
    #[error(
        "view {view} is out of range for {object}: it has views 0 (full cloud) to {last} (partial views)"
    )]
    /// The requested observation index is past the object's last one.
    ViewOutOfRange {
        /// The requested observation index.
        view: u16,
        /// The object id.
        object: String,
        /// Its last observation index.
        last: u16,
    },
    #[error(
        "{object} has no rows in `{table}` (its stage may have quarantined it: see {dir}/_state/quarantine.jsonl)"
    )]
    /// The object has no rows in a table it needs.
    NoRows {
        /// The object id.
        object: String,
        /// The table without its rows.
        table: &'static str,
        /// The build folder.
        dir: PathBuf,
    },
    /// The requested part is not a part of the object's category.
    #[error("{object} ({category}) has no part `{part}`; its parts are: {parts}")]
    UnknownPart {
        /// The object id.
        object: String,
        /// Its category.
        category: String,
        /// The requested part name.
        part: String,
        /// The category's part names.
        parts: String,
    },
    /// The object has sentences, but none in the requested language mode.
    #[error("no `{mode}` sentence for {object}; its language modes are: {modes}")]
    UnknownMode {
        /// The object id.
        object: String,
        /// The requested language mode.
        mode: String,
        /// The modes its sentences have.
        modes: String,
    },
    /// The object's category is not one of the known categories.
    #[error("unknown category `{category}` for {object}")]
    UnknownCategory {
        /// The object id.
        object: String,
        /// The category its row names.
        category: String,
    },
    #[error(
        "view {view} of {object} lacks its {what} (a partial view records poses and intrinsics)"
    )]
    /// A partial view's row lacks a pose or intrinsics it needs to be drawn.
    IncompleteView {
        /// The object id.
        object: String,
        /// The observation index.
        view: u16,
        /// What the row lacks.
        what: &'static str,
    },
    /// A table shard could not be decoded into records.
    #[error("{path}: {source}")]
    Table {
        /// The shard file.
        path: PathBuf,
        /// The decoding error.
        source: langshape_schema::tables::TableError,
    },
    /// A Parquet file could not be read, or the PNG could not be committed.
    #[error(transparent)]
    Writer(#[from] langshape_engine::writer::WriterError),
    /// The build's manifest copy could not be read.
    #[error(transparent)]
    Engine(#[from] crate::DatasetError),
    /// The scene could not be drawn or encoded.
    #[error(transparent)]
    Draw(#[from] langshape_preview::PreviewError),
    /// The PNG's folder could not be created.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The folder.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// What to draw.
#[derive(Debug, Clone)]
pub struct PreviewRequest {
    /// The build folder.
    pub dir: PathBuf,
    /// An object id, a unique substring of one, or a category name (its first object).
    pub object: String,
    /// Observation index: 0 = full cloud, 1.. partial views.
    pub view: u16,
    /// Only this part's grasps and sentence.
    pub part: Option<String>,
    /// Language mode of the caption sentence.
    pub mode: String,
    /// Grasps drawn at most.
    pub max_grasps: usize,
    /// Width of the picture in pixels.
    pub width_px: u32,
    /// Colour grasps by robust success probability (red 0 to green 1) instead of outcome.
    pub colour_by_robust: bool,
}

/// What was drawn.
#[derive(Debug, Clone)]
pub struct PreviewReport {
    /// The id of the object drawn (the query resolved).
    pub object_id: String,
    /// The encoded PNG.
    pub png: Vec<u8>,
    /// Width of the picture in pixels.
    pub width_px: usize,
    /// Height of the picture in pixels.
    pub height_px: usize,
    /// Grasps drawn on the picture (at most the request's `max_grasps`, balanced over outcomes).
    pub grasps_drawn: usize,
    /// Grasps counted for the picture: the object's grasps (of the chosen part), only those
    /// reachable in the view's placement when it has any.
    pub grasps_total: usize,
    /// The caption sentence, if the object has one in the requested mode.
    pub sentence: Option<String>,
}

/// Stage that writes each table, for the "not built yet" message.
const TABLE_STAGES: [(&str, &str); 5] = [
    ("objects", "label_transfer"),
    ("clouds", "render"),
    ("grasps", "grasp_sample"),
    ("grasp_labels", "grasp_label"),
    ("language", "language"),
];

fn shard_files(dir: &Path, table: &'static str) -> Result<Vec<PathBuf>, PreviewError> {
    let stage = TABLE_STAGES
        .iter()
        .find(|(t, _)| *t == table)
        .map_or("?", |(_, s)| s);
    let missing = || PreviewError::MissingTable {
        dir: dir.to_path_buf(),
        table,
        stage,
    };
    let entries = std::fs::read_dir(dir.join(table)).map_err(|_| missing())?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|e| e == "parquet")
                && p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("shard-"))
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(missing());
    }
    Ok(files)
}

/// The shard file of `table` named like the objects shard holding the object (every table is
/// cut into the same object shards).
fn same_shard(
    dir: &Path,
    table: &'static str,
    objects_shard: &Path,
) -> Result<PathBuf, PreviewError> {
    let files = shard_files(dir, table)?;
    let name = objects_shard.file_name();
    files
        .into_iter()
        .find(|f| f.file_name() == name)
        .ok_or_else(|| PreviewError::MissingTable {
            dir: dir.to_path_buf(),
            table,
            stage: TABLE_STAGES
                .iter()
                .find(|(t, _)| *t == table)
                .map_or("?", |(_, s)| s),
        })
}

fn table_err(path: &Path) -> impl Fn(langshape_schema::tables::TableError) -> PreviewError + '_ {
    move |source| PreviewError::Table {
        path: path.to_path_buf(),
        source,
    }
}

/// Resolves the object query to `(object_id, objects shard file)`.
fn find_object(dir: &Path, query: &str) -> Result<(String, PathBuf), PreviewError> {
    let mut all: Vec<(String, String, PathBuf)> = Vec::new();
    for f in shard_files(dir, "objects")? {
        let b = read_parquet_columns(&f, &["object_id", "category"])?;
        let col = |name: &'static str| {
            b.column_by_name(name)
                .and_then(|c| c.as_any().downcast_ref::<arrow::array::StringArray>())
                .ok_or(PreviewError::Table {
                    path: f.clone(),
                    source: langshape_schema::tables::TableError::Column {
                        column: name,
                        expected: "utf8",
                    },
                })
        };
        let (ids, cats) = (col("object_id")?, col("category")?);
        for i in 0..b.num_rows() {
            all.push((
                ids.value(i).to_string(),
                cats.value(i).to_string(),
                f.clone(),
            ));
        }
    }
    all.sort();
    if let Some((id, _, f)) = all.iter().find(|(id, _, _)| id == query) {
        return Ok((id.clone(), f.clone()));
    }
    // A category name: its first object in id order.
    if let Some((id, _, f)) = all.iter().find(|(_, c, _)| c == query) {
        return Ok((id.clone(), f.clone()));
    }
    let hits: Vec<&(String, String, PathBuf)> =
        all.iter().filter(|(id, _, _)| id.contains(query)).collect();
    match hits.as_slice() {
        [(id, _, f)] => Ok((id.clone(), f.clone())),
        [] => Err(PreviewError::UnknownObject {
            query: query.to_string(),
            dir: dir.to_path_buf(),
            examples: examples(all.iter().map(|(id, c, _)| format!("{id} ({c})"))),
        }),
        many => Err(PreviewError::AmbiguousObject {
            query: query.to_string(),
            count: many.len(),
            matches: examples(many.iter().map(|(id, _, _)| id.clone())),
        }),
    }
}

/// The first few of a list, joined, with a count of the rest.
fn examples(items: impl Iterator<Item = String>) -> String {
    let items: Vec<String> = items.collect();
    let shown = items.iter().take(5).cloned().collect::<Vec<_>>().join(", ");
    if items.len() > 5 {
        format!("{shown} (and {} more)", items.len() - 5)
    } else {
        shown
    }
}

/// Draws the preview and returns the PNG bytes (written to a file by the CLI).
pub fn preview(req: &PreviewRequest) -> Result<PreviewReport, PreviewError> {
    let dir = req.dir.as_path();
    // The object first: a folder that is no build says so by its missing `objects` table.
    let (object_id, objects_shard) = find_object(dir, &req.object)?;
    let manifest = read_manifest_copy(&BuildDir::new(dir))?;
    crate::run::install_categories(&BuildDir::new(dir), &manifest)?;
    let (cloud, last) = the_view(dir, &objects_shard, &object_id, req.view)?;
    let category =
        category_by_name(&cloud.category).ok_or_else(|| PreviewError::UnknownCategory {
            object: object_id.clone(),
            category: cloud.category.clone(),
        })?;
    let parts = legend_parts(category);
    let part_labels = chosen_part(req, category, &parts, &object_id)?;
    let drawn = grasps_to_draw(
        dir,
        &objects_shard,
        &object_id,
        &cloud,
        part_labels.as_deref(),
        req.max_grasps,
    )?;
    let language_path = same_shard(dir, "language", &objects_shard)?;
    let sentences: Vec<_> =
        langshape_schema::language::language_from_batch(&read_parquet(&language_path)?)
            .map_err(table_err(&language_path))?
            .into_iter()
            .filter(|s| s.object_id == object_id)
            .collect();
    // The caption: a sentence about the chosen part, or else the part with the most
    // successful grasps (the picture then shows where that sentence asks to hold).
    let caption_labels: Vec<u8> = match &part_labels {
        Some(l) => l.clone(),
        None => drawn.most_successful_part(&parts).into_iter().collect(),
    };
    let mut modes: Vec<&str> = sentences.iter().map(|s| s.mode.as_str()).collect();
    modes.sort_unstable();
    modes.dedup();
    if !sentences.is_empty() && !modes.contains(&req.mode.as_str()) {
        return Err(PreviewError::UnknownMode {
            object: object_id,
            mode: req.mode.clone(),
            modes: modes.join(", "),
        });
    }
    let sentence = sentences
        .iter()
        .find(|s| s.mode == req.mode && caption_labels.contains(&s.part_label))
        .or_else(|| sentences.iter().find(|s| s.mode == req.mode));
    let caption = sentence.map(|s| Caption {
        heading: format!("instruction: {} ({}, {})", s.part_name, s.mode, s.kind),
        text: s.text.clone(),
        part_label: Some(s.part_label),
    });
    let (camera, view_text, world_from_object) = view_camera(&cloud, &object_id, req.view, last)?;
    let scene = Scene {
        title: format!("{}  {}", category.name, object_id),
        subtitle: view_text,
        points_object_m: &cloud.points,
        normals_object: &cloud.normals,
        labels: &cloud.labels,
        camera,
        world_from_object,
        parts,
        grasps: drawn.glyphs,
        grasp_totals: drawn.totals,
        grasp_note: drawn.note.to_string(),
        gripper: manifest.gripper.clone(),
        caption,
        colour_by_robust: req.colour_by_robust,
    };
    let canvas = langshape_preview::render(
        &scene,
        &Style {
            width_px: req.width_px,
            ..Style::default()
        },
    )?;
    let png = langshape_preview::encode_png(&canvas)?;
    Ok(PreviewReport {
        object_id,
        png,
        width_px: canvas.width_px,
        height_px: canvas.height_px,
        grasps_drawn: scene.grasps.len(),
        grasps_total: drawn.grasps.len(),
        sentence: sentence.map(|s| s.text.clone()),
    })
}

/// Observation `view` of the object (from its `clouds` shard), and the last observation
/// index it has.
fn the_view(
    dir: &Path,
    objects_shard: &Path,
    object_id: &str,
    view: u16,
) -> Result<(langshape_schema::CloudRecord, u16), PreviewError> {
    let clouds_path = same_shard(dir, "clouds", objects_shard)?;
    let clouds = langshape_schema::tables::clouds_from_batch(&read_parquet(&clouds_path)?)
        .map_err(table_err(&clouds_path))?;
    let mut views: Vec<_> = clouds
        .into_iter()
        .filter(|c| c.object_id == object_id)
        .collect();
    views.sort_by_key(|c| c.observation);
    if views.is_empty() {
        return Err(PreviewError::NoRows {
            object: object_id.to_string(),
            table: "clouds",
            dir: dir.to_path_buf(),
        });
    }
    let last = views.last().map_or(0, |c| c.observation);
    let Some(cloud) = views.into_iter().find(|c| c.observation == view) else {
        return Err(PreviewError::ViewOutOfRange {
            view,
            object: object_id.to_string(),
            last,
        });
    };
    Ok((cloud, last))
}

/// The legend's parts: every global label of the category with its language name (two
/// labels that share a name, the lamp's foot and canopy, carry their label too).
fn legend_parts(category: &langshape_schema::Category) -> Vec<LegendPart> {
    let name_of = |label: u8| category.part_name(label).unwrap_or("?");
    category
        .global_labels()
        .map(|label| {
            let shared = category
                .global_labels()
                .filter(|&l| name_of(l) == name_of(label))
                .count()
                > 1;
            LegendPart {
                label,
                name: if shared {
                    format!("{} {label}", name_of(label))
                } else {
                    name_of(label).to_string()
                },
            }
        })
        .collect()
}

/// The labels of `--part` (all labels of that name), or `None` for every part.
fn chosen_part(
    req: &PreviewRequest,
    category: &langshape_schema::Category,
    parts: &[LegendPart],
    object_id: &str,
) -> Result<Option<Vec<u8>>, PreviewError> {
    let Some(name) = &req.part else {
        return Ok(None);
    };
    let name_of = |label: u8| category.part_name(label).unwrap_or("?");
    let labels: Vec<u8> = parts
        .iter()
        .filter(|p| name_of(p.label) == name.as_str())
        .map(|p| p.label)
        .collect();
    if labels.is_empty() {
        let mut names: Vec<&str> = Vec::new();
        for p in parts {
            if !names.contains(&name_of(p.label)) {
                names.push(name_of(p.label));
            }
        }
        return Err(PreviewError::UnknownPart {
            object: object_id.to_string(),
            category: category.name.to_string(),
            part: name.clone(),
            parts: names.join(", "),
        });
    }
    Ok(Some(labels))
}

/// The object's grasps for a view, with their MuJoCo outcomes, and the balanced few drawn.
struct DrawnGrasps {
    grasps: Vec<langshape_schema::grasps::GraspRecord>,
    outcomes: Vec<Outcome>,
    totals: GraspTotals,
    glyphs: Vec<GraspGlyph>,
    note: &'static str,
}

impl DrawnGrasps {
    /// The part with the most successful grasps (the first of a tie).
    fn most_successful_part(&self, parts: &[LegendPart]) -> Option<u8> {
        let mut best: Option<(usize, u8)> = None;
        for p in parts {
            let wins = self
                .grasps
                .iter()
                .zip(&self.outcomes)
                .filter(|(g, o)| g.part_label == p.label && **o == Outcome::Success)
                .count();
            if best.is_none_or(|(w, _)| wins > w) {
                best = Some((wins, p.label));
            }
        }
        best.map(|(_, l)| l)
    }
}

/// The grasps of the object (of `part_labels` only, when given) in (part, index) order with
/// their outcomes; a partial view shows the object on the table, so grasps from below it
/// cannot be executed there and only those reachable in this placement count (when any are).
fn grasps_to_draw(
    dir: &Path,
    objects_shard: &Path,
    object_id: &str,
    cloud: &langshape_schema::CloudRecord,
    part_labels: Option<&[u8]>,
    max_grasps: usize,
) -> Result<DrawnGrasps, PreviewError> {
    let grasps_path = same_shard(dir, "grasps", objects_shard)?;
    let mut grasps: Vec<_> =
        langshape_schema::grasps::grasps_from_batch(&read_parquet(&grasps_path)?)
            .map_err(table_err(&grasps_path))?
            .into_iter()
            .filter(|g| g.object_id == object_id)
            .filter(|g| part_labels.is_none_or(|l| l.contains(&g.part_label)))
            .collect();
    grasps.sort_by_key(|g| (g.part_label, g.grasp_index));
    let labels_path = same_shard(dir, "grasp_labels", objects_shard)?;
    let labelled: BTreeMap<(u8, u32), (bool, Option<f64>)> =
        langshape_schema::grasp_labels::grasp_labels_from_batch(&read_parquet(&labels_path)?)
            .map_err(table_err(&labels_path))?
            .into_iter()
            .filter(|l| l.object_id == object_id)
            .map(|l| {
                let key = (l.part_label, l.grasp_index);
                (key, (l.success, l.robust_success_probability))
            })
            .collect();
    let mut note = "";
    if let Some(p) = cloud.placement {
        let reachable: Vec<_> = grasps
            .iter()
            .filter(|g| g.reachable.get(p as usize).copied().unwrap_or(false))
            .cloned()
            .collect();
        if !reachable.is_empty() {
            grasps = reachable;
            note = "counting the grasps reachable from above the table in this placement";
        }
    }
    let outcomes: Vec<Outcome> = grasps
        .iter()
        .map(|g| match labelled.get(&(g.part_label, g.grasp_index)) {
            Some((true, _)) => Outcome::Success,
            Some((false, _)) => Outcome::Failure,
            None => Outcome::Unlabelled,
        })
        .collect();
    let count = |o: Outcome| outcomes.iter().filter(|x| **x == o).count();
    let totals = GraspTotals {
        success: count(Outcome::Success),
        failure: count(Outcome::Failure),
        unlabelled: count(Outcome::Unlabelled),
    };
    let glyphs: Vec<GraspGlyph> = langshape_preview::select_balanced(&outcomes, max_grasps)
        .into_iter()
        .map(|i| GraspGlyph {
            object_from_grasp: pose_from_row_major(&grasps[i].object_from_grasp),
            open_width_m: grasps[i].open_width_m,
            outcome: outcomes[i],
            robust_probability: labelled
                .get(&(grasps[i].part_label, grasps[i].grasp_index))
                .and_then(|l| l.1),
        })
        .collect();
    Ok(DrawnGrasps {
        grasps,
        outcomes,
        totals,
        glyphs,
        note,
    })
}

/// The camera of a view (a partial view's recorded one, or an automatic 3/4 camera for the
/// full cloud), its subtitle and, for a partial view, its `world_from_object`.
fn view_camera(
    cloud: &langshape_schema::CloudRecord,
    object_id: &str,
    view: u16,
    last: u16,
) -> Result<(Camera, String, Option<langshape_geometry::Pose>), PreviewError> {
    match cloud.kind {
        CloudKind::Full => {
            let (min, max) = bbox(&cloud.points);
            Ok((
                Camera::three_quarter(min, max),
                format!(
                    "view 0: full cloud, {} points, automatic 3/4 camera",
                    cloud.points.len()
                ),
                None,
            ))
        }
        CloudKind::Partial => {
            let incomplete = |what| PreviewError::IncompleteView {
                object: object_id.to_string(),
                view,
                what,
            };
            let wo = cloud
                .world_from_object
                .ok_or_else(|| incomplete("world_from_object"))?;
            let wc = cloud
                .world_from_camera
                .ok_or_else(|| incomplete("world_from_camera"))?;
            let k = cloud.intrinsics.ok_or_else(|| incomplete("intrinsics"))?;
            Ok((
                recorded_camera(&wo, &wc, &k),
                format!(
                    "view {view} of {last}: placement {}, camera {}, {} points",
                    cloud.placement.unwrap_or(0),
                    cloud.viewpoint.unwrap_or(0),
                    cloud.points.len()
                ),
                Some(pose_from_row_major(&wo)),
            ))
        }
    }
}

/// The camera a partial view was rendered with, from its row's recorded poses (row-major)
/// and intrinsics.
pub fn recorded_camera(
    world_from_object: &[f64; 16],
    world_from_camera: &[f64; 16],
    k: &langshape_schema::Intrinsics,
) -> Camera {
    Camera::from_recorded(
        &pose_from_row_major(world_from_object),
        &pose_from_row_major(world_from_camera),
        PinholeIntrinsics {
            width_px: k.width,
            height_px: k.height,
            fx_px: k.fx,
            fy_px: k.fy,
            cx_px: k.cx,
            cy_px: k.cy,
        },
    )
}

/// Object-frame bounding box of a cloud, m.
pub fn bbox(points: &[[f32; 3]]) -> ([f64; 3], [f64; 3]) {
    let mut min = [f64::INFINITY; 3];
    let mut max = [f64::NEG_INFINITY; 3];
    for p in points {
        for k in 0..3 {
            min[k] = min[k].min(f64::from(p[k]));
            max[k] = max[k].max(f64::from(p[k]));
        }
    }
    (min, max)
}

/// Writes the PNG atomically (a reader never sees half an image).
pub fn write_png(path: &Path, png: &[u8]) -> Result<(), PreviewError> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|source| PreviewError::Io {
            path: parent.to_path_buf(),
            source,
        })?;
    }
    langshape_engine::writer::commit_bytes(path, png)?;
    Ok(())
}
