//! Step adapters: one per stage, saying what it reads, writes and fingerprints, and calling the
//! stage library's pure functions on each object of a shard (in parallel, results in id order).

pub mod grasp_label;
pub mod grasp_sample;
pub mod ingest;
pub mod label_transfer;
pub mod language;
pub mod render;
pub mod splits;

use langshape_geometry::Mesh;
use langshape_schema::ObjectRecord;
use langshape_schema::tables::{MeshLabelsRecord, mesh_labels_from_batch, objects_from_batch};
use rayon::prelude::*;

use crate::{BuildContext, DatasetError, StepInput};
use langshape_engine::writer::read_parquet;
use langshape_engine::{Quarantine, Step};

/// The DAG, in dependency order.
pub fn all() -> Vec<&'static dyn Step<BuildContext>> {
    vec![
        &ingest::Ingest,
        &label_transfer::LabelTransfer,
        &render::Render,
        &language::Language,
        &grasp_sample::GraspSample,
        &grasp_label::GraspLabel,
        &splits::SplitsStep,
    ]
}

/// Runs `f` on every item in parallel and returns successes and quarantines in input order,
/// so outputs never depend on thread scheduling.
pub(crate) fn map_objects<T, R, F>(
    input: &StepInput<'_>,
    items: &[T],
    f: F,
) -> (Vec<R>, Vec<Quarantine>)
where
    T: Sync,
    R: Send,
    F: Fn(&T) -> Result<R, Quarantine> + Sync,
{
    let results: Vec<Result<R, Quarantine>> = items
        .par_iter()
        .map(|it| {
            let r = f(it);
            input.progress.inc(1);
            r
        })
        .collect();
    let mut ok = Vec::with_capacity(results.len());
    let mut bad = Vec::new();
    for r in results {
        match r {
            Ok(v) => ok.push(v),
            Err(q) => bad.push(q),
        }
    }
    (ok, bad)
}

/// Reads one upstream table shard.
pub(crate) fn read_upstream(
    input: &StepInput<'_>,
    table: &str,
    public: bool,
) -> Result<arrow::array::RecordBatch, DatasetError> {
    let path = input
        .dir
        .table(table, public, input.shard.index, input.shard.count);
    Ok(read_parquet(&path)?)
}

pub(crate) fn table_err(
    path: std::path::PathBuf,
) -> impl FnOnce(langshape_schema::tables::TableError) -> DatasetError {
    move |source| DatasetError::Table { path, source }
}

/// The shard's `objects` rows paired with their `mesh_labels` rows (label_transfer writes
/// both in the same order; a mismatch is caught per object by [`load_labelled_mesh`]).
pub(crate) fn read_labelled_objects(
    input: &StepInput<'_>,
) -> Result<Vec<(ObjectRecord, MeshLabelsRecord)>, DatasetError> {
    let (i, n) = (input.shard.index, input.shard.count);
    let objects = objects_from_batch(&read_upstream(input, "objects", true)?)
        .map_err(table_err(input.dir.table("objects", true, i, n)))?;
    let labels = mesh_labels_from_batch(&read_upstream(input, "mesh_labels", true)?)
        .map_err(table_err(input.dir.table("mesh_labels", true, i, n)))?;
    Ok(objects.into_iter().zip(labels).collect())
}

/// An object's mesh in the object frame, checked against its transferred face labels.
pub(crate) fn load_labelled_mesh(
    input: &StepInput<'_>,
    stage: &str,
    rec: &ObjectRecord,
    labels: &MeshLabelsRecord,
) -> Result<Mesh, Quarantine> {
    let (mesh, _) = label_transfer::load_scaled(input, stage, rec)?;
    if labels.object_id != rec.object_id || labels.face_labels.len() != mesh.triangles.len() {
        return Err(quarantine(
            stage,
            &rec.object_id,
            &rec.mesh_path,
            format!(
                "face labels ({}) do not match the mesh ({} faces); the source changed since label transfer",
                labels.face_labels.len(),
                mesh.triangles.len()
            ),
        ));
    }
    Ok(mesh)
}

/// Finds an object's index in the catalog (ids are sorted).
pub(crate) fn catalog_index(input: &StepInput<'_>, object_id: &str) -> Option<usize> {
    input
        .ctx
        .catalog
        .objects
        .binary_search_by(|o| o.object_id.as_str().cmp(object_id))
        .ok()
}

pub(crate) fn quarantine(
    stage: &str,
    object_id: &str,
    path: impl std::fmt::Display,
    reason: impl std::fmt::Display,
) -> Quarantine {
    Quarantine {
        stage: stage.to_string(),
        object_id: object_id.to_string(),
        path: path.to_string(),
        reason: reason.to_string(),
    }
}
