//! Arrow schemas of the langshape tables and conversions between records and record batches.
//!
//! Arrays are built from flat value buffers and offsets rather than row-by-row builders: it is
//! faster for clouds (60k points per object) and makes every child field's nullability explicit,
//! which pyarrow, DuckDB and polars all rely on when they map the columns.

use std::sync::Arc;

use arrow::array::{
    Array, ArrayRef, FixedSizeListArray, Float32Array, Float64Array, ListArray, RecordBatch,
    StringArray, StructArray, UInt8Array, UInt16Array, UInt32Array,
};
use arrow::buffer::{NullBuffer, OffsetBuffer};
use arrow::datatypes::{DataType, Field, Fields, Schema, SchemaRef};

use crate::arrow_util::{col, f, fsl, item, list};
use crate::records::{CloudKind, CloudRecord, Intrinsics, ObjectRecord, PartStats};

/// A table's batch does not have the shape its schema promises.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// A column is missing or has another type than the schema's.
    #[error("column `{column}` is missing or has an unexpected type (expected {expected})")]
    Column {
        /// Name of the column.
        column: &'static str,
        /// The type the schema gives it.
        expected: &'static str,
    },
    /// A value does not fit its record (a null in a required field, a wrong length, an
    /// unknown name).
    #[error("column `{column}` row {row}: {problem}")]
    Value {
        /// Name of the column.
        column: &'static str,
        /// Row of the value in the batch.
        row: usize,
        /// What is wrong with it.
        problem: String,
    },
    /// Arrow refused to build the batch.
    #[error(transparent)]
    Arrow(#[from] arrow::error::ArrowError),
}

// ---------------------------------------------------------------------------------------------
// Field helpers

fn part_fields() -> Fields {
    Fields::from(vec![
        f("part_label", DataType::UInt8, false),
        f("part_name", DataType::Utf8, false),
        f("face_count", DataType::UInt32, false),
        f("area_m2", DataType::Float64, false),
        f("annotated_points", DataType::UInt32, false),
        f("annotation_precision", DataType::Float64, true),
        f("annotation_recall", DataType::Float64, true),
    ])
}

fn intrinsics_fields() -> Fields {
    Fields::from(vec![
        f("width", DataType::UInt32, false),
        f("height", DataType::UInt32, false),
        f("fx", DataType::Float64, false),
        f("fy", DataType::Float64, false),
        f("cx", DataType::Float64, false),
        f("cy", DataType::Float64, false),
    ])
}

/// Schema of the `objects` table.
pub fn objects_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        f("object_id", DataType::Utf8, false),
        f("synset", DataType::Utf8, false),
        f("model_id", DataType::Utf8, false),
        f("category", DataType::Utf8, false),
        f("source_kind", DataType::Utf8, false),
        f("mesh_path", DataType::Utf8, false),
        f("points_path", DataType::Utf8, false),
        f("labels_path", DataType::Utf8, false),
        f("scale", DataType::Float64, false),
        f("num_vertices", DataType::UInt32, false),
        f("num_triangles", DataType::UInt32, false),
        f("degenerate_faces_removed", DataType::UInt32, false),
        f("duplicate_faces_removed", DataType::UInt32, false),
        f("surface_area_m2", DataType::Float64, false),
        f("bbox_min_m", fsl(DataType::Float64, 3), false),
        f("bbox_max_m", fsl(DataType::Float64, 3), false),
        f(
            "parts",
            DataType::List(Arc::new(Field::new(
                "item",
                DataType::Struct(part_fields()),
                false,
            ))),
            false,
        ),
        f("icp_rmse_m", DataType::Float64, false),
        f("icp_fitness", DataType::Float64, false),
        f("object_from_annotation", fsl(DataType::Float64, 16), false),
        f("label_agreement", DataType::Float64, true),
        f("annotation_agreement", DataType::Float64, false),
        f("lost_parts", list(DataType::UInt8), false),
        f("scale_source", DataType::Utf8, false),
        f("mass_kg", DataType::Float64, false),
        f("mass_source", DataType::Utf8, false),
    ]))
}

/// Schema of the `mesh_labels` table: the transferred part label of every mesh face.
pub fn mesh_labels_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        f("object_id", DataType::Utf8, false),
        f("num_faces", DataType::UInt32, false),
        f("face_labels", list(DataType::UInt8), false),
    ]))
}

/// Schema of the `clouds` table.
pub fn clouds_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        f("object_id", DataType::Utf8, false),
        f("category", DataType::Utf8, false),
        f("observation", DataType::UInt16, false),
        f("kind", DataType::Utf8, false),
        f("placement", DataType::UInt16, true),
        f("viewpoint", DataType::UInt16, true),
        f("points", list(fsl(DataType::Float32, 3)), false),
        f("normals", list(fsl(DataType::Float32, 3)), false),
        f("labels", list(DataType::UInt8), false),
        f("face_index", list(DataType::UInt32), false),
        f("hit_count", DataType::UInt32, false),
        f("world_from_object", fsl(DataType::Float64, 16), true),
        f("world_from_camera", fsl(DataType::Float64, 16), true),
        f("intrinsics", DataType::Struct(intrinsics_fields()), true),
    ]))
}

// ---------------------------------------------------------------------------------------------
// Array builders from flat buffers

fn strings<'a>(it: impl Iterator<Item = &'a str>) -> ArrayRef {
    Arc::new(StringArray::from_iter_values(it))
}

fn nulls_from(valid: &[bool]) -> Option<NullBuffer> {
    if valid.iter().all(|v| *v) {
        None
    } else {
        Some(NullBuffer::from(valid.to_vec()))
    }
}

/// A FixedSizeList<f64, N> column; `None` rows are null (their slots hold zeros).
fn fsl_f64<const N: usize>(rows: &[Option<[f64; N]>]) -> FixedSizeListArray {
    let mut values = Vec::with_capacity(rows.len() * N);
    let mut valid = Vec::with_capacity(rows.len());
    for r in rows {
        values.extend_from_slice(&r.unwrap_or([0.0; N]));
        valid.push(r.is_some());
    }
    FixedSizeListArray::new(
        item(DataType::Float64),
        N as i32,
        Arc::new(Float64Array::from(values)),
        nulls_from(&valid),
    )
}

fn offsets<T>(rows: &[&[T]]) -> OffsetBuffer<i32> {
    OffsetBuffer::from_lengths(rows.iter().map(|r| r.len()))
}

fn list_of_points(rows: &[&[[f32; 3]]]) -> ListArray {
    let values: Vec<f32> = rows
        .iter()
        .flat_map(|r| r.iter().flatten().copied())
        .collect();
    let inner = FixedSizeListArray::new(
        item(DataType::Float32),
        3,
        Arc::new(Float32Array::from(values)),
        None,
    );
    ListArray::new(
        item(fsl(DataType::Float32, 3)),
        offsets(rows),
        Arc::new(inner),
        None,
    )
}

fn list_u8(rows: &[&[u8]]) -> ListArray {
    let values: Vec<u8> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    ListArray::new(
        item(DataType::UInt8),
        offsets(rows),
        Arc::new(UInt8Array::from(values)),
        None,
    )
}

fn list_u32(rows: &[&[u32]]) -> ListArray {
    let values: Vec<u32> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    ListArray::new(
        item(DataType::UInt32),
        offsets(rows),
        Arc::new(UInt32Array::from(values)),
        None,
    )
}

// ---------------------------------------------------------------------------------------------
// Records -> batches

/// The rows as a batch of [`objects_schema`].
pub fn objects_to_batch(rows: &[ObjectRecord]) -> Result<RecordBatch, TableError> {
    let u32s = |g: fn(&ObjectRecord) -> u32| -> ArrayRef {
        Arc::new(UInt32Array::from_iter_values(rows.iter().map(g)))
    };
    let f64s = |g: fn(&ObjectRecord) -> f64| -> ArrayRef {
        Arc::new(Float64Array::from_iter_values(rows.iter().map(g)))
    };
    let all_parts: Vec<&PartStats> = rows.iter().flat_map(|r| r.parts.iter()).collect();
    let parts_struct = StructArray::new(
        part_fields(),
        vec![
            Arc::new(UInt8Array::from_iter_values(
                all_parts.iter().map(|p| p.part_label),
            )) as ArrayRef,
            strings(all_parts.iter().map(|p| p.part_name.as_str())),
            Arc::new(UInt32Array::from_iter_values(
                all_parts.iter().map(|p| p.face_count),
            )),
            Arc::new(Float64Array::from_iter_values(
                all_parts.iter().map(|p| p.area_m2),
            )),
            Arc::new(UInt32Array::from_iter_values(
                all_parts.iter().map(|p| p.annotated_points),
            )),
            Arc::new(Float64Array::from_iter(
                all_parts.iter().map(|p| p.annotation_precision),
            )),
            Arc::new(Float64Array::from_iter(
                all_parts.iter().map(|p| p.annotation_recall),
            )),
        ],
        None,
    );
    let lost: Vec<&[u8]> = rows.iter().map(|r| r.lost_parts.as_slice()).collect();
    let parts = ListArray::new(
        Arc::new(Field::new("item", DataType::Struct(part_fields()), false)),
        OffsetBuffer::from_lengths(rows.iter().map(|r| r.parts.len())),
        Arc::new(parts_struct),
        None,
    );
    let bbox_min: Vec<Option<[f64; 3]>> = rows.iter().map(|r| Some(r.bbox_min_m)).collect();
    let bbox_max: Vec<Option<[f64; 3]>> = rows.iter().map(|r| Some(r.bbox_max_m)).collect();
    let o_from_a: Vec<Option<[f64; 16]>> = rows
        .iter()
        .map(|r| Some(r.object_from_annotation))
        .collect();
    let columns: Vec<ArrayRef> = vec![
        strings(rows.iter().map(|r| r.object_id.as_str())),
        strings(rows.iter().map(|r| r.synset.as_str())),
        strings(rows.iter().map(|r| r.model_id.as_str())),
        strings(rows.iter().map(|r| r.category.as_str())),
        strings(rows.iter().map(|r| r.source_kind.as_str())),
        strings(rows.iter().map(|r| r.mesh_path.as_str())),
        strings(rows.iter().map(|r| r.points_path.as_str())),
        strings(rows.iter().map(|r| r.labels_path.as_str())),
        f64s(|r| r.scale),
        u32s(|r| r.num_vertices),
        u32s(|r| r.num_triangles),
        u32s(|r| r.degenerate_faces_removed),
        u32s(|r| r.duplicate_faces_removed),
        f64s(|r| r.surface_area_m2),
        Arc::new(fsl_f64(&bbox_min)),
        Arc::new(fsl_f64(&bbox_max)),
        Arc::new(parts),
        f64s(|r| r.icp_rmse_m),
        f64s(|r| r.icp_fitness),
        Arc::new(fsl_f64(&o_from_a)),
        Arc::new(Float64Array::from_iter(
            rows.iter().map(|r| r.label_agreement),
        )),
        f64s(|r| r.annotation_agreement),
        Arc::new(list_u8(&lost)),
        strings(rows.iter().map(|r| r.scale_source.as_str())),
        f64s(|r| r.mass_kg),
        strings(rows.iter().map(|r| r.mass_source.as_str())),
    ];
    Ok(RecordBatch::try_new(objects_schema(), columns)?)
}

/// One row of `mesh_labels`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MeshLabelsRecord {
    /// `<synset>/<model_id>` of the object.
    pub object_id: String,
    /// Global part label of every face of the cleaned mesh, in face order.
    pub face_labels: Vec<u8>,
}

/// The rows as a batch of [`mesh_labels_schema`].
pub fn mesh_labels_to_batch(rows: &[MeshLabelsRecord]) -> Result<RecordBatch, TableError> {
    let labels: Vec<&[u8]> = rows.iter().map(|r| r.face_labels.as_slice()).collect();
    let columns: Vec<ArrayRef> = vec![
        strings(rows.iter().map(|r| r.object_id.as_str())),
        Arc::new(UInt32Array::from_iter_values(
            rows.iter().map(|r| r.face_labels.len() as u32),
        )),
        Arc::new(list_u8(&labels)),
    ];
    Ok(RecordBatch::try_new(mesh_labels_schema(), columns)?)
}

/// The rows as a batch of [`clouds_schema`].
pub fn clouds_to_batch(rows: &[CloudRecord]) -> Result<RecordBatch, TableError> {
    let points: Vec<&[[f32; 3]]> = rows.iter().map(|r| r.points.as_slice()).collect();
    let normals: Vec<&[[f32; 3]]> = rows.iter().map(|r| r.normals.as_slice()).collect();
    let labels: Vec<&[u8]> = rows.iter().map(|r| r.labels.as_slice()).collect();
    let faces: Vec<&[u32]> = rows.iter().map(|r| r.face_index.as_slice()).collect();
    let wfo: Vec<Option<[f64; 16]>> = rows.iter().map(|r| r.world_from_object).collect();
    let wfc: Vec<Option<[f64; 16]>> = rows.iter().map(|r| r.world_from_camera).collect();
    let intr: Vec<Intrinsics> = rows
        .iter()
        .map(|r| r.intrinsics.unwrap_or_default())
        .collect();
    let intr_valid: Vec<bool> = rows.iter().map(|r| r.intrinsics.is_some()).collect();
    let intrinsics = StructArray::new(
        intrinsics_fields(),
        vec![
            Arc::new(UInt32Array::from_iter_values(intr.iter().map(|i| i.width))) as ArrayRef,
            Arc::new(UInt32Array::from_iter_values(intr.iter().map(|i| i.height))),
            Arc::new(Float64Array::from_iter_values(intr.iter().map(|i| i.fx))),
            Arc::new(Float64Array::from_iter_values(intr.iter().map(|i| i.fy))),
            Arc::new(Float64Array::from_iter_values(intr.iter().map(|i| i.cx))),
            Arc::new(Float64Array::from_iter_values(intr.iter().map(|i| i.cy))),
        ],
        nulls_from(&intr_valid),
    );
    let columns: Vec<ArrayRef> = vec![
        strings(rows.iter().map(|r| r.object_id.as_str())),
        strings(rows.iter().map(|r| r.category.as_str())),
        Arc::new(UInt16Array::from_iter_values(
            rows.iter().map(|r| r.observation),
        )),
        strings(rows.iter().map(|r| r.kind.as_str())),
        Arc::new(UInt16Array::from_iter(rows.iter().map(|r| r.placement))),
        Arc::new(UInt16Array::from_iter(rows.iter().map(|r| r.viewpoint))),
        Arc::new(list_of_points(&points)),
        Arc::new(list_of_points(&normals)),
        Arc::new(list_u8(&labels)),
        Arc::new(list_u32(&faces)),
        Arc::new(UInt32Array::from_iter_values(
            rows.iter().map(|r| r.hit_count),
        )),
        Arc::new(fsl_f64(&wfo)),
        Arc::new(fsl_f64(&wfc)),
        Arc::new(intrinsics),
    ];
    Ok(RecordBatch::try_new(clouds_schema(), columns)?)
}

// ---------------------------------------------------------------------------------------------
// Batches -> records

fn str_col<'a>(b: &'a RecordBatch, column: &'static str) -> Result<&'a StringArray, TableError> {
    col::<StringArray>(b, column, "utf8")
}

fn f64_col<'a>(b: &'a RecordBatch, column: &'static str) -> Result<&'a Float64Array, TableError> {
    col::<Float64Array>(b, column, "float64")
}

fn u32_col<'a>(b: &'a RecordBatch, column: &'static str) -> Result<&'a UInt32Array, TableError> {
    col::<UInt32Array>(b, column, "uint32")
}

fn fsl_f64_row<const N: usize>(
    a: &FixedSizeListArray,
    column: &'static str,
    row: usize,
) -> Result<Option<[f64; N]>, TableError> {
    if a.is_null(row) {
        return Ok(None);
    }
    let v = a.value(row);
    let v = v
        .as_any()
        .downcast_ref::<Float64Array>()
        .ok_or(TableError::Column {
            column,
            expected: "fixed_size_list<float64>",
        })?;
    if v.len() != N {
        return Err(TableError::Value {
            column,
            row,
            problem: format!("has {} values, expected {N}", v.len()),
        });
    }
    let mut out = [0.0; N];
    out.copy_from_slice(v.values());
    Ok(Some(out))
}

fn required<T>(v: Option<T>, column: &'static str, row: usize) -> Result<T, TableError> {
    v.ok_or_else(|| TableError::Value {
        column,
        row,
        problem: "is null".into(),
    })
}

/// The rows of an `objects` batch; fails on a missing or mistyped column or a null required value.
pub fn objects_from_batch(b: &RecordBatch) -> Result<Vec<ObjectRecord>, TableError> {
    let ids = str_col(b, "object_id")?;
    let synset = str_col(b, "synset")?;
    let model = str_col(b, "model_id")?;
    let category = str_col(b, "category")?;
    let kind = str_col(b, "source_kind")?;
    let mesh_path = str_col(b, "mesh_path")?;
    let points_path = str_col(b, "points_path")?;
    let labels_path = str_col(b, "labels_path")?;
    let scale = f64_col(b, "scale")?;
    let nv = u32_col(b, "num_vertices")?;
    let nt = u32_col(b, "num_triangles")?;
    let deg = u32_col(b, "degenerate_faces_removed")?;
    let dup = u32_col(b, "duplicate_faces_removed")?;
    let area = f64_col(b, "surface_area_m2")?;
    let bmin = col::<FixedSizeListArray>(b, "bbox_min_m", "fixed_size_list")?;
    let bmax = col::<FixedSizeListArray>(b, "bbox_max_m", "fixed_size_list")?;
    let parts = col::<ListArray>(b, "parts", "list<struct>")?;
    let rmse = f64_col(b, "icp_rmse_m")?;
    let fit = f64_col(b, "icp_fitness")?;
    let ofa = col::<FixedSizeListArray>(b, "object_from_annotation", "fixed_size_list")?;
    let agree = f64_col(b, "label_agreement")?;
    let ann = f64_col(b, "annotation_agreement")?;
    let lost = col::<ListArray>(b, "lost_parts", "list<uint8>")?;
    let lost_values = list_values::<UInt8Array>(lost, "lost_parts", "list<uint8>")?;
    let scale_source = str_col(b, "scale_source")?;
    let mass = f64_col(b, "mass_kg")?;
    let mass_source = str_col(b, "mass_source")?;
    let mut out = Vec::with_capacity(b.num_rows());
    for i in 0..b.num_rows() {
        let p = parts.value(i);
        let p = p
            .as_any()
            .downcast_ref::<StructArray>()
            .ok_or(TableError::Column {
                column: "parts",
                expected: "list<struct>",
            })?;
        let pl = p
            .column_by_name("part_label")
            .and_then(|c| c.as_any().downcast_ref::<UInt8Array>());
        let pn = p
            .column_by_name("part_name")
            .and_then(|c| c.as_any().downcast_ref::<StringArray>());
        let pf = p
            .column_by_name("face_count")
            .and_then(|c| c.as_any().downcast_ref::<UInt32Array>());
        let pa = p
            .column_by_name("area_m2")
            .and_then(|c| c.as_any().downcast_ref::<Float64Array>());
        let pp = p
            .column_by_name("annotated_points")
            .and_then(|c| c.as_any().downcast_ref::<UInt32Array>());
        let prec = p
            .column_by_name("annotation_precision")
            .and_then(|c| c.as_any().downcast_ref::<Float64Array>());
        let rec = p
            .column_by_name("annotation_recall")
            .and_then(|c| c.as_any().downcast_ref::<Float64Array>());
        let (Some(pl), Some(pn), Some(pf), Some(pa), Some(pp), Some(prec), Some(rec)) =
            (pl, pn, pf, pa, pp, prec, rec)
        else {
            return Err(TableError::Column {
                column: "parts",
                expected: "struct<part_label, part_name, face_count, area_m2, annotated_points, annotation_precision, annotation_recall>",
            });
        };
        let opt = |a: &Float64Array, k: usize| (!a.is_null(k)).then(|| a.value(k));
        let parts = (0..p.len())
            .map(|k| PartStats {
                part_label: pl.value(k),
                part_name: pn.value(k).to_string(),
                face_count: pf.value(k),
                area_m2: pa.value(k),
                annotated_points: pp.value(k),
                annotation_precision: opt(prec, k),
                annotation_recall: opt(rec, k),
            })
            .collect();
        out.push(ObjectRecord {
            object_id: ids.value(i).to_string(),
            synset: synset.value(i).to_string(),
            model_id: model.value(i).to_string(),
            category: category.value(i).to_string(),
            source_kind: kind.value(i).to_string(),
            mesh_path: mesh_path.value(i).to_string(),
            points_path: points_path.value(i).to_string(),
            labels_path: labels_path.value(i).to_string(),
            scale: scale.value(i),
            num_vertices: nv.value(i),
            num_triangles: nt.value(i),
            degenerate_faces_removed: deg.value(i),
            duplicate_faces_removed: dup.value(i),
            surface_area_m2: area.value(i),
            bbox_min_m: required(fsl_f64_row(bmin, "bbox_min_m", i)?, "bbox_min_m", i)?,
            bbox_max_m: required(fsl_f64_row(bmax, "bbox_max_m", i)?, "bbox_max_m", i)?,
            parts,
            icp_rmse_m: rmse.value(i),
            icp_fitness: fit.value(i),
            object_from_annotation: required(
                fsl_f64_row(ofa, "object_from_annotation", i)?,
                "object_from_annotation",
                i,
            )?,
            label_agreement: (!agree.is_null(i)).then(|| agree.value(i)),
            annotation_agreement: ann.value(i),
            lost_parts: lost_values.values()[row_range(lost, i)].to_vec(),
            scale_source: scale_source.value(i).to_string(),
            mass_kg: mass.value(i),
            mass_source: mass_source.value(i).to_string(),
        });
    }
    Ok(out)
}

fn list_values<'a, T: 'static>(
    l: &'a ListArray,
    column: &'static str,
    expected: &'static str,
) -> Result<&'a T, TableError> {
    l.values()
        .as_any()
        .downcast_ref::<T>()
        .ok_or(TableError::Column { column, expected })
}

fn row_range(l: &ListArray, row: usize) -> std::ops::Range<usize> {
    let o = l.value_offsets();
    o[row] as usize..o[row + 1] as usize
}

/// The rows of a `mesh_labels` batch; fails on a missing or mistyped column.
pub fn mesh_labels_from_batch(b: &RecordBatch) -> Result<Vec<MeshLabelsRecord>, TableError> {
    let ids = str_col(b, "object_id")?;
    let labels = col::<ListArray>(b, "face_labels", "list<uint8>")?;
    let values = list_values::<UInt8Array>(labels, "face_labels", "list<uint8>")?;
    Ok((0..b.num_rows())
        .map(|i| MeshLabelsRecord {
            object_id: ids.value(i).to_string(),
            face_labels: values.values()[row_range(labels, i)].to_vec(),
        })
        .collect())
}

fn points_rows(l: &ListArray, column: &'static str) -> Result<Vec<Vec<[f32; 3]>>, TableError> {
    let inner = list_values::<FixedSizeListArray>(l, column, "list<fixed_size_list<float32, 3>>")?;
    let flat = inner
        .values()
        .as_any()
        .downcast_ref::<Float32Array>()
        .ok_or(TableError::Column {
            column,
            expected: "list<fixed_size_list<float32, 3>>",
        })?
        .values();
    Ok((0..l.len())
        .map(|i| {
            let r = row_range(l, i);
            flat[r.start * 3..r.end * 3]
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect()
        })
        .collect())
}

/// The rows of a `clouds` batch; fails on a missing or mistyped column or an unknown kind.
pub fn clouds_from_batch(b: &RecordBatch) -> Result<Vec<CloudRecord>, TableError> {
    let ids = str_col(b, "object_id")?;
    let category = str_col(b, "category")?;
    let obs = col::<UInt16Array>(b, "observation", "uint16")?;
    let kind = str_col(b, "kind")?;
    let placement = col::<UInt16Array>(b, "placement", "uint16")?;
    let viewpoint = col::<UInt16Array>(b, "viewpoint", "uint16")?;
    let points = points_rows(col::<ListArray>(b, "points", "list")?, "points")?;
    let normals = points_rows(col::<ListArray>(b, "normals", "list")?, "normals")?;
    let labels = col::<ListArray>(b, "labels", "list<uint8>")?;
    let label_values = list_values::<UInt8Array>(labels, "labels", "list<uint8>")?;
    let faces = col::<ListArray>(b, "face_index", "list<uint32>")?;
    let face_values = list_values::<UInt32Array>(faces, "face_index", "list<uint32>")?;
    let hits = u32_col(b, "hit_count")?;
    let wfo = col::<FixedSizeListArray>(b, "world_from_object", "fixed_size_list")?;
    let wfc = col::<FixedSizeListArray>(b, "world_from_camera", "fixed_size_list")?;
    let intr = col::<StructArray>(b, "intrinsics", "struct")?;
    let iu = |name: &'static str| {
        intr.column_by_name(name)
            .and_then(|c| c.as_any().downcast_ref::<UInt32Array>())
            .ok_or(TableError::Column {
                column: "intrinsics",
                expected: "struct<width, height, fx, fy, cx, cy>",
            })
    };
    let ifl = |name: &'static str| {
        intr.column_by_name(name)
            .and_then(|c| c.as_any().downcast_ref::<Float64Array>())
            .ok_or(TableError::Column {
                column: "intrinsics",
                expected: "struct<width, height, fx, fy, cx, cy>",
            })
    };
    let (w, h, fx, fy, cx, cy) = (
        iu("width")?,
        iu("height")?,
        ifl("fx")?,
        ifl("fy")?,
        ifl("cx")?,
        ifl("cy")?,
    );
    let mut out = Vec::with_capacity(b.num_rows());
    for (i, (points, normals)) in points.into_iter().zip(normals).enumerate() {
        let kind = CloudKind::parse(kind.value(i)).ok_or_else(|| TableError::Value {
            column: "kind",
            row: i,
            problem: format!("unknown kind `{}`", kind.value(i)),
        })?;
        out.push(CloudRecord {
            object_id: ids.value(i).to_string(),
            category: category.value(i).to_string(),
            observation: obs.value(i),
            kind,
            placement: (!placement.is_null(i)).then(|| placement.value(i)),
            viewpoint: (!viewpoint.is_null(i)).then(|| viewpoint.value(i)),
            points,
            normals,
            labels: label_values.values()[row_range(labels, i)].to_vec(),
            face_index: face_values.values()[row_range(faces, i)].to_vec(),
            hit_count: hits.value(i),
            world_from_object: fsl_f64_row(wfo, "world_from_object", i)?,
            world_from_camera: fsl_f64_row(wfc, "world_from_camera", i)?,
            intrinsics: (!intr.is_null(i)).then(|| Intrinsics {
                width: w.value(i),
                height: h.value(i),
                fx: fx.value(i),
                fy: fy.value(i),
                cx: cx.value(i),
                cy: cy.value(i),
            }),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn object() -> ObjectRecord {
        ObjectRecord {
            object_id: "03797390/abc".into(),
            synset: "03797390".into(),
            model_id: "abc".into(),
            category: "mug".into(),
            source_kind: "shapenet".into(),
            mesh_path: "core/03797390/abc/models/model_normalized.obj".into(),
            points_path: "part/03797390/points/abc.pts".into(),
            labels_path: "part/03797390/points_label/abc.seg".into(),
            scale: 0.1,
            num_vertices: 10,
            num_triangles: 12,
            degenerate_faces_removed: 1,
            duplicate_faces_removed: 0,
            surface_area_m2: 0.02,
            bbox_min_m: [-0.05, -0.05, -0.05],
            bbox_max_m: [0.05, 0.05, 0.05],
            parts: vec![
                PartStats {
                    part_label: 36,
                    part_name: "handle".into(),
                    face_count: 4,
                    area_m2: 0.005,
                    annotated_points: 300,
                    annotation_precision: Some(0.97),
                    annotation_recall: None,
                },
                PartStats {
                    part_label: 37,
                    part_name: "body".into(),
                    face_count: 8,
                    area_m2: 0.015,
                    annotated_points: 2200,
                    annotation_precision: None,
                    annotation_recall: Some(0.99),
                },
            ],
            icp_rmse_m: 0.0004,
            icp_fitness: 0.99,
            object_from_annotation: [1.0; 16],
            label_agreement: Some(0.995),
            annotation_agreement: 0.98,
            lost_parts: vec![36],
            scale_source: "native".into(),
            mass_kg: 0.3,
            mass_source: "given".into(),
        }
    }

    #[test]
    fn objects_round_trip() {
        let mut b = object();
        b.object_id = "03797390/def".into();
        b.label_agreement = None;
        b.lost_parts.clear();
        b.parts.truncate(1);
        let rows = vec![object(), b];
        let batch = objects_to_batch(&rows).unwrap();
        assert_eq!(batch.schema(), objects_schema());
        assert_eq!(objects_from_batch(&batch).unwrap(), rows);
    }

    #[test]
    fn clouds_round_trip() {
        let full = CloudRecord {
            object_id: "03797390/abc".into(),
            category: "mug".into(),
            observation: 0,
            kind: CloudKind::Full,
            placement: None,
            viewpoint: None,
            points: vec![[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]],
            normals: vec![[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]],
            labels: vec![36, 37],
            face_index: vec![0, 5],
            hit_count: 2,
            world_from_object: None,
            world_from_camera: None,
            intrinsics: None,
        };
        let view = CloudRecord {
            observation: 1,
            kind: CloudKind::Partial,
            placement: Some(0),
            viewpoint: Some(0),
            points: vec![[9.0, 8.0, 7.0]],
            normals: vec![[0.0, 1.0, 0.0]],
            labels: vec![37],
            face_index: vec![3],
            hit_count: 1,
            world_from_object: Some([2.0; 16]),
            world_from_camera: Some([3.0; 16]),
            intrinsics: Some(Intrinsics::default()),
            ..full.clone()
        };
        let rows = vec![full, view];
        let batch = clouds_to_batch(&rows).unwrap();
        assert_eq!(batch.schema(), clouds_schema());
        assert_eq!(clouds_from_batch(&batch).unwrap(), rows);
    }

    #[test]
    fn mesh_labels_round_trip() {
        let rows = vec![
            MeshLabelsRecord {
                object_id: "a/b".into(),
                face_labels: vec![1, 2, 3],
            },
            MeshLabelsRecord {
                object_id: "a/c".into(),
                face_labels: vec![],
            },
        ];
        let batch = mesh_labels_to_batch(&rows).unwrap();
        assert_eq!(mesh_labels_from_batch(&batch).unwrap(), rows);
    }

    #[test]
    fn wrong_column_type_is_reported() {
        let batch = mesh_labels_to_batch(&[]).unwrap();
        let err = clouds_from_batch(&batch).unwrap_err();
        assert!(err.to_string().contains("object_id") || err.to_string().contains("category"));
    }
}
