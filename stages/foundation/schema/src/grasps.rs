//! The `grasps` table: 6-DoF parallel-jaw grasps per (object, part) with their antipodal
//! quality, sampler cost, table reachability per placement, and the MuJoCo label columns
//! (null until the grasp-label stage fills them).
//!
//! Same style as [`crate::tables`]: flat value buffers and explicit non-null child fields.

use std::sync::Arc;

use arrow::array::{
    Array, ArrayRef, BooleanArray, FixedSizeListArray, Float64Array, ListArray, RecordBatch,
    StringArray, UInt8Array, UInt32Array,
};
use arrow::buffer::OffsetBuffer;
use arrow::datatypes::{DataType, Schema, SchemaRef};

use crate::arrow_util::{col, f, fsl, item};
use crate::tables::TableError;

/// One row of `grasps`: one grasp on one part of one object. Poses and points are in the
/// object frame, metres; normals are outward unit normals of the contacted faces.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspRecord {
    /// `<synset>/<model_id>` of the grasped object.
    pub object_id: String,
    /// Global part label (0..49) the grasp was sampled on; both contacts lie on it.
    pub part_label: u8,
    /// Index of the grasp within its (object, part), 0-based, in sampling order.
    pub grasp_index: u32,
    /// Grasp-frame origin: the centre between the finger pads.
    pub position_m: [f64; 3],
    /// Rotation of `object_from_grasp` as a unit quaternion (x, y, z, w).
    pub orientation_xyzw: [f64; 4],
    /// Row-major 4x4 `object_from_grasp` (x = approach, y = closing axis, z = x cross y).
    pub object_from_grasp: [f64; 16],
    /// Distance between the two contacts.
    pub width_m: f64,
    /// Opening of the jaws during the approach (what the collision check used).
    pub open_width_m: f64,
    /// First contact (the sampled surface point, on the -y finger) and second contact.
    pub contact_a_m: [f64; 3],
    /// Second contact, on the +y finger.
    pub contact_b_m: [f64; 3],
    /// Outward unit normal at contact a.
    pub normal_a: [f64; 3],
    /// Outward unit normal at contact b.
    pub normal_b: [f64; 3],
    /// Mesh faces of the contacts (indices into the cleaned mesh, as in `mesh_labels`).
    pub face_a: u32,
    /// Mesh face of contact b.
    pub face_b: u32,
    /// Rotation of the approach about the closing axis, from the reference approach (the
    /// direction perpendicular to the axis that points at the object's bounding-box centre).
    pub approach_angle_rad: f64,
    /// Smallest friction coefficient at which the two contacts are force-closure
    /// (antipodal angle test): tan of the larger angle between the contact line and a normal.
    pub force_closure_mu: f64,
    /// Ferrari-Canny L1 force-only metric (8-face friction cones at the quality friction).
    pub ferrari_canny_l1: f64,
    /// Sampler trial (1-based, per part) whose contact pair produced this grasp.
    pub trial_index: u32,
    /// Trials spent since the previous kept grasp (0 for a further grasp of the same pair):
    /// the paper's trial cost; they sum to the trials up to the part's last grasp.
    pub trials_since_previous: u32,
    /// Trials the part used in all, and whether it stopped at the trial cap (part-level values
    /// repeated on each of its rows).
    pub part_trials: u32,
    /// Whether the part stopped at the trial cap.
    pub part_trial_cap_reached: bool,
    /// Per placement (render order): the gripper stays above the table plane (z = 0) along
    /// the approach and at the grasp when the object rests in that placement.
    pub reachable: Vec<bool>,
    /// MuJoCo label: the object is still held by both fingers after lift and shake.
    pub sim_success: Option<bool>,
    /// MuJoCo metrics behind the label: object height gained at the end, and the object's
    /// displacement relative to the gripper over the shake.
    pub sim_lift_m: Option<f64>,
    /// Object displacement relative to the gripper over the shake, m.
    pub sim_slip_m: Option<f64>,
}

/// Schema of the `grasps` table.
pub fn grasps_schema() -> SchemaRef {
    let v3 = || fsl(DataType::Float64, 3);
    Arc::new(Schema::new(vec![
        f("object_id", DataType::Utf8, false),
        f("part_label", DataType::UInt8, false),
        f("grasp_index", DataType::UInt32, false),
        f("position_m", v3(), false),
        f("orientation_xyzw", fsl(DataType::Float64, 4), false),
        f("object_from_grasp", fsl(DataType::Float64, 16), false),
        f("width_m", DataType::Float64, false),
        f("open_width_m", DataType::Float64, false),
        f("contact_a_m", v3(), false),
        f("contact_b_m", v3(), false),
        f("normal_a", v3(), false),
        f("normal_b", v3(), false),
        f("face_a", DataType::UInt32, false),
        f("face_b", DataType::UInt32, false),
        f("approach_angle_rad", DataType::Float64, false),
        f("force_closure_mu", DataType::Float64, false),
        f("ferrari_canny_l1", DataType::Float64, false),
        f("trial_index", DataType::UInt32, false),
        f("trials_since_previous", DataType::UInt32, false),
        f("part_trials", DataType::UInt32, false),
        f("part_trial_cap_reached", DataType::Boolean, false),
        f("reachable", DataType::List(item(DataType::Boolean)), false),
        f("sim_success", DataType::Boolean, true),
        f("sim_lift_m", DataType::Float64, true),
        f("sim_slip_m", DataType::Float64, true),
    ]))
}

fn fsl_f64<const N: usize>(rows: &[GraspRecord], g: impl Fn(&GraspRecord) -> [f64; N]) -> ArrayRef {
    let values: Vec<f64> = rows.iter().flat_map(g).collect();
    Arc::new(FixedSizeListArray::new(
        item(DataType::Float64),
        N as i32,
        Arc::new(Float64Array::from(values)),
        None,
    ))
}

/// The rows as a batch of [`grasps_schema`].
pub fn grasps_to_batch(rows: &[GraspRecord]) -> Result<RecordBatch, TableError> {
    let f64s = |g: fn(&GraspRecord) -> f64| -> ArrayRef {
        Arc::new(Float64Array::from_iter_values(rows.iter().map(g)))
    };
    let u32s = |g: fn(&GraspRecord) -> u32| -> ArrayRef {
        Arc::new(UInt32Array::from_iter_values(rows.iter().map(g)))
    };
    let reach_values: Vec<bool> = rows
        .iter()
        .flat_map(|r| r.reachable.iter().copied())
        .collect();
    let reachable = ListArray::new(
        item(DataType::Boolean),
        OffsetBuffer::from_lengths(rows.iter().map(|r| r.reachable.len())),
        Arc::new(BooleanArray::from(reach_values)),
        None,
    );
    let columns: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from_iter_values(
            rows.iter().map(|r| r.object_id.as_str()),
        )),
        Arc::new(UInt8Array::from_iter_values(
            rows.iter().map(|r| r.part_label),
        )),
        u32s(|r| r.grasp_index),
        fsl_f64(rows, |r| r.position_m),
        fsl_f64(rows, |r| r.orientation_xyzw),
        fsl_f64(rows, |r| r.object_from_grasp),
        f64s(|r| r.width_m),
        f64s(|r| r.open_width_m),
        fsl_f64(rows, |r| r.contact_a_m),
        fsl_f64(rows, |r| r.contact_b_m),
        fsl_f64(rows, |r| r.normal_a),
        fsl_f64(rows, |r| r.normal_b),
        u32s(|r| r.face_a),
        u32s(|r| r.face_b),
        f64s(|r| r.approach_angle_rad),
        f64s(|r| r.force_closure_mu),
        f64s(|r| r.ferrari_canny_l1),
        u32s(|r| r.trial_index),
        u32s(|r| r.trials_since_previous),
        u32s(|r| r.part_trials),
        Arc::new(BooleanArray::from(
            rows.iter()
                .map(|r| r.part_trial_cap_reached)
                .collect::<Vec<bool>>(),
        )),
        Arc::new(reachable),
        Arc::new(BooleanArray::from_iter(rows.iter().map(|r| r.sim_success))),
        Arc::new(Float64Array::from_iter(rows.iter().map(|r| r.sim_lift_m))),
        Arc::new(Float64Array::from_iter(rows.iter().map(|r| r.sim_slip_m))),
    ];
    Ok(RecordBatch::try_new(grasps_schema(), columns)?)
}

/// Rows of a non-null FixedSizeList<f64, N> column.
fn fsl_rows<const N: usize>(
    b: &RecordBatch,
    column: &'static str,
) -> Result<Vec<[f64; N]>, TableError> {
    let a = col::<FixedSizeListArray>(b, column, "fixed_size_list<float64>")?;
    if a.value_length() != N as i32 {
        return Err(TableError::Column {
            column,
            expected: "fixed_size_list<float64> of the schema's length",
        });
    }
    let v = a
        .values()
        .as_any()
        .downcast_ref::<Float64Array>()
        .ok_or(TableError::Column {
            column,
            expected: "fixed_size_list<float64>",
        })?;
    let flat = &v.values()[a.offset() * N..];
    Ok((0..a.len())
        .map(|i| {
            let mut out = [0.0; N];
            out.copy_from_slice(&flat[i * N..i * N + N]);
            out
        })
        .collect())
}

fn opt<T>(a: &impl Array, i: usize, v: impl FnOnce() -> T) -> Option<T> {
    (!a.is_null(i)).then(v)
}

/// The rows of a `grasps` batch; fails on a missing or mistyped column.
pub fn grasps_from_batch(b: &RecordBatch) -> Result<Vec<GraspRecord>, TableError> {
    let ids = col::<StringArray>(b, "object_id", "utf8")?;
    let part = col::<UInt8Array>(b, "part_label", "uint8")?;
    let u32c = |c: &'static str| col::<UInt32Array>(b, c, "uint32");
    let f64c = |c: &'static str| col::<Float64Array>(b, c, "float64");
    let boolc = |c: &'static str| col::<BooleanArray>(b, c, "bool");
    let (index, face_a, face_b) = (u32c("grasp_index")?, u32c("face_a")?, u32c("face_b")?);
    let (trial, since, part_trials) = (
        u32c("trial_index")?,
        u32c("trials_since_previous")?,
        u32c("part_trials")?,
    );
    let (width, open, angle, mu, fc) = (
        f64c("width_m")?,
        f64c("open_width_m")?,
        f64c("approach_angle_rad")?,
        f64c("force_closure_mu")?,
        f64c("ferrari_canny_l1")?,
    );
    let cap = boolc("part_trial_cap_reached")?;
    let sim_success = boolc("sim_success")?;
    let (lift, slip) = (f64c("sim_lift_m")?, f64c("sim_slip_m")?);
    let position = fsl_rows::<3>(b, "position_m")?;
    let orientation = fsl_rows::<4>(b, "orientation_xyzw")?;
    let ofg = fsl_rows::<16>(b, "object_from_grasp")?;
    let (ca, cb) = (
        fsl_rows::<3>(b, "contact_a_m")?,
        fsl_rows::<3>(b, "contact_b_m")?,
    );
    let (na, nb) = (fsl_rows::<3>(b, "normal_a")?, fsl_rows::<3>(b, "normal_b")?);
    let reach = col::<ListArray>(b, "reachable", "list<bool>")?;
    let reach_values = reach
        .values()
        .as_any()
        .downcast_ref::<BooleanArray>()
        .ok_or(TableError::Column {
            column: "reachable",
            expected: "list<bool>",
        })?;
    let offsets = reach.value_offsets();
    Ok((0..b.num_rows())
        .map(|i| GraspRecord {
            object_id: ids.value(i).to_string(),
            part_label: part.value(i),
            grasp_index: index.value(i),
            position_m: position[i],
            orientation_xyzw: orientation[i],
            object_from_grasp: ofg[i],
            width_m: width.value(i),
            open_width_m: open.value(i),
            contact_a_m: ca[i],
            contact_b_m: cb[i],
            normal_a: na[i],
            normal_b: nb[i],
            face_a: face_a.value(i),
            face_b: face_b.value(i),
            approach_angle_rad: angle.value(i),
            force_closure_mu: mu.value(i),
            ferrari_canny_l1: fc.value(i),
            trial_index: trial.value(i),
            trials_since_previous: since.value(i),
            part_trials: part_trials.value(i),
            part_trial_cap_reached: cap.value(i),
            reachable: (offsets[i] as usize..offsets[i + 1] as usize)
                .map(|k| reach_values.value(k))
                .collect(),
            sim_success: opt(sim_success, i, || sim_success.value(i)),
            sim_lift_m: opt(lift, i, || lift.value(i)),
            sim_slip_m: opt(slip, i, || slip.value(i)),
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grasp(i: u32) -> GraspRecord {
        GraspRecord {
            object_id: "03797390/abc".into(),
            part_label: 36,
            grasp_index: i,
            position_m: [0.01, 0.02, 0.03],
            orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
            object_from_grasp: [
                1.0, 0.0, 0.0, 0.01, 0.0, 1.0, 0.0, 0.02, 0.0, 0.0, 1.0, 0.03, 0.0, 0.0, 0.0, 1.0,
            ],
            width_m: 0.03,
            open_width_m: 0.05,
            contact_a_m: [0.01, 0.005, 0.03],
            contact_b_m: [0.01, 0.035, 0.03],
            normal_a: [0.0, -1.0, 0.0],
            normal_b: [0.0, 1.0, 0.0],
            face_a: 3,
            face_b: 9,
            approach_angle_rad: 0.785,
            force_closure_mu: 0.1,
            ferrari_canny_l1: 0.3,
            trial_index: 4 + i,
            trials_since_previous: 4,
            part_trials: 99,
            part_trial_cap_reached: false,
            reachable: vec![true, false, true],
            sim_success: None,
            sim_lift_m: None,
            sim_slip_m: None,
        }
    }

    #[test]
    fn grasps_round_trip_with_null_and_set_labels() {
        let mut b = grasp(1);
        b.sim_success = Some(true);
        b.sim_lift_m = Some(0.1);
        b.sim_slip_m = Some(0.002);
        b.reachable = vec![];
        b.part_trial_cap_reached = true;
        let rows = vec![grasp(0), b];
        let batch = grasps_to_batch(&rows).unwrap();
        assert_eq!(batch.schema(), grasps_schema());
        assert_eq!(grasps_from_batch(&batch).unwrap(), rows);
        // Slices (a reader's row groups) read back too.
        assert_eq!(grasps_from_batch(&batch.slice(1, 1)).unwrap(), rows[1..]);
    }

    #[test]
    fn empty_batch_round_trips() {
        let batch = grasps_to_batch(&[]).unwrap();
        assert!(grasps_from_batch(&batch).unwrap().is_empty());
    }
}

/// One row of `grasp_parts`: the sampler's outcome for one (object, part), written for every
/// part sampled, so a part that reached the trial cap with few or no grasps is on record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GraspPartRecord {
    /// `<synset>/<model_id>` of the sampled object.
    pub object_id: String,
    /// Global part label (0..49) that was sampled.
    pub part_label: u8,
    /// Grasps kept (at most `grasps_per_part`).
    pub grasps: u32,
    /// Trials (sampled surface points) spent on the part.
    pub trials: u32,
    /// Whether sampling stopped at the trial cap rather than at `grasps_per_part`.
    pub trial_cap_reached: bool,
    /// Trials rejected by reason (see the sampler's `Rejections`).
    pub rejected_no_far_contact: u32,
    /// Trials whose far contact lay on another part.
    pub rejected_other_part: u32,
    /// Trials where the object was thicker than the opening.
    pub rejected_too_thick: u32,
    /// Trials whose contacts were closer than the minimum distance.
    pub rejected_too_close: u32,
    /// Trials whose contact line left the far contact's friction cone.
    pub rejected_outside_cone: u32,
    /// Trials for which every approach collided.
    pub rejected_no_free_approach: u32,
    /// Approaches (not trials) rejected for a collision, or a gripper box inside the object.
    pub approaches_colliding: u32,
    /// Approaches rejected with a gripper box inside the object.
    pub approaches_inside: u32,
}

const PART_U32_COLUMNS: [&str; 10] = [
    "grasps",
    "trials",
    "rejected_no_far_contact",
    "rejected_other_part",
    "rejected_too_thick",
    "rejected_too_close",
    "rejected_outside_cone",
    "rejected_no_free_approach",
    "approaches_colliding",
    "approaches_inside",
];

fn part_u32s(r: &GraspPartRecord) -> [u32; 10] {
    [
        r.grasps,
        r.trials,
        r.rejected_no_far_contact,
        r.rejected_other_part,
        r.rejected_too_thick,
        r.rejected_too_close,
        r.rejected_outside_cone,
        r.rejected_no_free_approach,
        r.approaches_colliding,
        r.approaches_inside,
    ]
}

/// Schema of the `grasp_parts` table.
pub fn grasp_parts_schema() -> SchemaRef {
    let mut fields = vec![
        f("object_id", DataType::Utf8, false),
        f("part_label", DataType::UInt8, false),
        f("trial_cap_reached", DataType::Boolean, false),
    ];
    fields.extend(
        PART_U32_COLUMNS
            .iter()
            .map(|c| f(c, DataType::UInt32, false)),
    );
    Arc::new(Schema::new(fields))
}

/// The rows as a batch of [`grasp_parts_schema`].
pub fn grasp_parts_to_batch(rows: &[GraspPartRecord]) -> Result<RecordBatch, TableError> {
    let mut columns: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from_iter_values(
            rows.iter().map(|r| r.object_id.as_str()),
        )),
        Arc::new(UInt8Array::from_iter_values(
            rows.iter().map(|r| r.part_label),
        )),
        Arc::new(BooleanArray::from_iter(
            rows.iter().map(|r| Some(r.trial_cap_reached)),
        )),
    ];
    for k in 0..PART_U32_COLUMNS.len() {
        columns.push(Arc::new(UInt32Array::from_iter_values(
            rows.iter().map(|r| part_u32s(r)[k]),
        )));
    }
    Ok(RecordBatch::try_new(grasp_parts_schema(), columns)?)
}

/// The rows of a `grasp_parts` batch; fails on a missing or mistyped column.
pub fn grasp_parts_from_batch(b: &RecordBatch) -> Result<Vec<GraspPartRecord>, TableError> {
    let ids = col::<StringArray>(b, "object_id", "utf8")?;
    let labels = col::<UInt8Array>(b, "part_label", "uint8")?;
    let cap = col::<BooleanArray>(b, "trial_cap_reached", "bool")?;
    let mut u = Vec::with_capacity(PART_U32_COLUMNS.len());
    for c in PART_U32_COLUMNS {
        u.push(col::<UInt32Array>(b, c, "uint32")?);
    }
    Ok((0..b.num_rows())
        .map(|i| GraspPartRecord {
            object_id: ids.value(i).to_string(),
            part_label: labels.value(i),
            trial_cap_reached: cap.value(i),
            grasps: u[0].value(i),
            trials: u[1].value(i),
            rejected_no_far_contact: u[2].value(i),
            rejected_other_part: u[3].value(i),
            rejected_too_thick: u[4].value(i),
            rejected_too_close: u[5].value(i),
            rejected_outside_cone: u[6].value(i),
            rejected_no_free_approach: u[7].value(i),
            approaches_colliding: u[8].value(i),
            approaches_inside: u[9].value(i),
        })
        .collect())
}

#[cfg(test)]
mod grasp_parts_tests {
    use super::*;

    #[test]
    fn grasp_parts_round_trip() {
        let rows = vec![
            GraspPartRecord {
                object_id: "04379243/x".into(),
                part_label: 49,
                grasps: 0,
                trials: 3000,
                trial_cap_reached: true,
                rejected_no_far_contact: 1,
                rejected_other_part: 2,
                rejected_too_thick: 3,
                rejected_too_close: 4,
                rejected_outside_cone: 5,
                rejected_no_free_approach: 6,
                approaches_colliding: 7,
                approaches_inside: 8,
            },
            GraspPartRecord {
                object_id: "04379243/x".into(),
                part_label: 47,
                grasps: 60,
                trials: 90,
                trial_cap_reached: false,
                rejected_no_far_contact: 0,
                rejected_other_part: 0,
                rejected_too_thick: 0,
                rejected_too_close: 0,
                rejected_outside_cone: 30,
                rejected_no_free_approach: 0,
                approaches_colliding: 0,
                approaches_inside: 0,
            },
        ];
        let b = grasp_parts_to_batch(&rows).unwrap();
        assert_eq!(b.schema(), grasp_parts_schema());
        assert_eq!(grasp_parts_from_batch(&b).unwrap(), rows);
    }
}
