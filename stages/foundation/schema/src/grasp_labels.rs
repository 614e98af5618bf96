//! The `grasp_labels` table: the MuJoCo label of every sampled grasp (one row per row of
//! `grasps`, same keys) with the metrics that decided it and the object's simulated material.

use std::sync::Arc;

use arrow::array::{
    Array, ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, UInt8Array, UInt32Array,
};
use arrow::datatypes::{DataType, Schema, SchemaRef};

use crate::arrow_util::{col, f};
use crate::tables::TableError;

/// Failure reasons, as written in `failure_reason`.
pub const FAILURE_REASONS: [&str; 5] = [
    "missed",
    "slipped_during_lift",
    "lost_during_shake",
    "initial_penetration",
    "instability",
];

/// What limits a grasp in the analytic twin, as written in `twin_limit`.
pub const TWIN_LIMITS: [&str; 3] = ["force", "torque", "no_contact"];

/// One row of `grasp_labels`. Lengths in metres, times in seconds of simulated time.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspLabelRecord {
    /// `<synset>/<model_id>` of the grasped object, as in `grasps`.
    pub object_id: String,
    /// Global part label (0..49) the grasp was sampled on.
    pub part_label: u8,
    /// Index of the grasp within its (object, part), as in `grasps`.
    pub grasp_index: u32,
    /// Still held by both fingers and lifted at the end of lift, shake and hold.
    pub success: bool,
    /// One of [`FAILURE_REASONS`]; null on success.
    pub failure_reason: Option<String>,
    /// Object height gained at the end of the trial (or when it was lost).
    pub lift_m: f64,
    /// Largest displacement of the object's centre of mass relative to the pads after closing.
    pub slip_m: f64,
    /// Largest rotation of the object relative to the pads after closing, radians.
    pub slip_rad: f64,
    /// Mean normal force per pad through the hold, newtons; null when the trial ended first.
    pub grip_force_n: Option<f64>,
    /// Fingers (0..2) touching the object at the end.
    pub finger_contacts: u8,
    /// Pad distance when the fingers stopped closing.
    pub closing_width_m: f64,
    /// When the object was lost; null when it was not (or never held).
    pub drop_time_s: Option<f64>,
    /// Simulated duration of the trial.
    pub sim_time_s: f64,
    /// MuJoCo steps the trial took.
    pub sim_steps: u32,
    /// The sampler's force-closure friction of this grasp (copied for analysis).
    pub force_closure_mu: f64,
    /// Simulated object mass (the objects table's `mass_kg`).
    pub mass_kg: f64,
    /// Simulated sliding friction coefficient of object and fingers.
    pub friction: f64,
    /// Simulated object density, kg/m^3.
    pub density_kg_m3: f64,
    /// VHACD convex pieces of the object's collision model.
    pub convex_pieces: u32,
    /// The analytic twin's signed margin: 1 minus the worst pad's use of its friction limit
    /// against the gravity and inertia wrench at the lift's and the shake's peaks, at the set
    /// grip force; positive where the grasp should hold (floored at -100).
    pub twin_margin: f64,
    /// What limits the grasp in the twin: one of [`TWIN_LIMITS`].
    pub twin_limit: String,
    /// Perturbed re-executions of the grasp (pose, friction, mass, centre of mass), the K of
    /// `[grasp_label.robust] trials`; 0 when robust labels are off.
    pub robust_trials: u32,
    /// How many of them held the object.
    pub robust_successes: u32,
    /// `robust_successes / robust_trials`: the grasp's success probability under what a robot
    /// does not know exactly; null when `robust_trials` is 0.
    pub robust_success_probability: Option<f64>,
}

/// Schema of the `grasp_labels` table.
pub fn grasp_labels_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        f("object_id", DataType::Utf8, false),
        f("part_label", DataType::UInt8, false),
        f("grasp_index", DataType::UInt32, false),
        f("success", DataType::Boolean, false),
        f("failure_reason", DataType::Utf8, true),
        f("lift_m", DataType::Float64, false),
        f("slip_m", DataType::Float64, false),
        f("slip_rad", DataType::Float64, false),
        f("grip_force_n", DataType::Float64, true),
        f("finger_contacts", DataType::UInt8, false),
        f("closing_width_m", DataType::Float64, false),
        f("drop_time_s", DataType::Float64, true),
        f("sim_time_s", DataType::Float64, false),
        f("sim_steps", DataType::UInt32, false),
        f("force_closure_mu", DataType::Float64, false),
        f("mass_kg", DataType::Float64, false),
        f("friction", DataType::Float64, false),
        f("density_kg_m3", DataType::Float64, false),
        f("convex_pieces", DataType::UInt32, false),
        f("twin_margin", DataType::Float64, false),
        f("twin_limit", DataType::Utf8, false),
        f("robust_trials", DataType::UInt32, false),
        f("robust_successes", DataType::UInt32, false),
        f("robust_success_probability", DataType::Float64, true),
    ]))
}

/// The rows as a batch of [`grasp_labels_schema`].
pub fn grasp_labels_to_batch(rows: &[GraspLabelRecord]) -> Result<RecordBatch, TableError> {
    let f64s = |g: fn(&GraspLabelRecord) -> f64| -> ArrayRef {
        Arc::new(Float64Array::from_iter_values(rows.iter().map(g)))
    };
    let u32s = |g: fn(&GraspLabelRecord) -> u32| -> ArrayRef {
        Arc::new(UInt32Array::from_iter_values(rows.iter().map(g)))
    };
    let u8s = |g: fn(&GraspLabelRecord) -> u8| -> ArrayRef {
        Arc::new(UInt8Array::from_iter_values(rows.iter().map(g)))
    };
    let columns: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from_iter_values(
            rows.iter().map(|r| r.object_id.as_str()),
        )),
        u8s(|r| r.part_label),
        u32s(|r| r.grasp_index),
        Arc::new(BooleanArray::from(
            rows.iter().map(|r| r.success).collect::<Vec<bool>>(),
        )),
        Arc::new(StringArray::from_iter(
            rows.iter().map(|r| r.failure_reason.as_deref()),
        )),
        f64s(|r| r.lift_m),
        f64s(|r| r.slip_m),
        f64s(|r| r.slip_rad),
        Arc::new(Float64Array::from_iter(rows.iter().map(|r| r.grip_force_n))),
        u8s(|r| r.finger_contacts),
        f64s(|r| r.closing_width_m),
        Arc::new(Float64Array::from_iter(rows.iter().map(|r| r.drop_time_s))),
        f64s(|r| r.sim_time_s),
        u32s(|r| r.sim_steps),
        f64s(|r| r.force_closure_mu),
        f64s(|r| r.mass_kg),
        f64s(|r| r.friction),
        f64s(|r| r.density_kg_m3),
        u32s(|r| r.convex_pieces),
        f64s(|r| r.twin_margin),
        Arc::new(StringArray::from_iter_values(
            rows.iter().map(|r| r.twin_limit.as_str()),
        )),
        u32s(|r| r.robust_trials),
        u32s(|r| r.robust_successes),
        Arc::new(Float64Array::from_iter(
            rows.iter().map(|r| r.robust_success_probability),
        )),
    ];
    Ok(RecordBatch::try_new(grasp_labels_schema(), columns)?)
}

/// The rows of a `grasp_labels` batch; fails on a missing or mistyped column.
pub fn grasp_labels_from_batch(b: &RecordBatch) -> Result<Vec<GraspLabelRecord>, TableError> {
    let s = |c: &'static str| col::<StringArray>(b, c, "utf8");
    let u8c = |c: &'static str| col::<UInt8Array>(b, c, "uint8");
    let u32c = |c: &'static str| col::<UInt32Array>(b, c, "uint32");
    let f64c = |c: &'static str| col::<Float64Array>(b, c, "float64");
    let (ids, reason, limit) = (s("object_id")?, s("failure_reason")?, s("twin_limit")?);
    let (part, fingers) = (u8c("part_label")?, u8c("finger_contacts")?);
    let (index, steps, pieces) = (
        u32c("grasp_index")?,
        u32c("sim_steps")?,
        u32c("convex_pieces")?,
    );
    let success = col::<BooleanArray>(b, "success", "bool")?;
    let (robust_trials, robust_successes, robust_p) = (
        u32c("robust_trials")?,
        u32c("robust_successes")?,
        f64c("robust_success_probability")?,
    );
    let (slip_rad, grip, margin) = (
        f64c("slip_rad")?,
        f64c("grip_force_n")?,
        f64c("twin_margin")?,
    );
    let (lift, slip, width, drop, time) = (
        f64c("lift_m")?,
        f64c("slip_m")?,
        f64c("closing_width_m")?,
        f64c("drop_time_s")?,
        f64c("sim_time_s")?,
    );
    let (mu, mass, friction, density) = (
        f64c("force_closure_mu")?,
        f64c("mass_kg")?,
        f64c("friction")?,
        f64c("density_kg_m3")?,
    );
    Ok((0..b.num_rows())
        .map(|i| GraspLabelRecord {
            object_id: ids.value(i).to_string(),
            part_label: part.value(i),
            grasp_index: index.value(i),
            success: success.value(i),
            failure_reason: (!reason.is_null(i)).then(|| reason.value(i).to_string()),
            lift_m: lift.value(i),
            slip_m: slip.value(i),
            slip_rad: slip_rad.value(i),
            grip_force_n: (!grip.is_null(i)).then(|| grip.value(i)),
            finger_contacts: fingers.value(i),
            closing_width_m: width.value(i),
            drop_time_s: (!drop.is_null(i)).then(|| drop.value(i)),
            sim_time_s: time.value(i),
            sim_steps: steps.value(i),
            force_closure_mu: mu.value(i),
            mass_kg: mass.value(i),
            friction: friction.value(i),
            density_kg_m3: density.value(i),
            convex_pieces: pieces.value(i),
            twin_margin: margin.value(i),
            twin_limit: limit.value(i).to_string(),
            robust_trials: robust_trials.value(i),
            robust_successes: robust_successes.value(i),
            robust_success_probability: (!robust_p.is_null(i)).then(|| robust_p.value(i)),
        })
        .collect())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn round_trip_keeps_nulls() {
        let row = |success: bool| GraspLabelRecord {
            object_id: "03797390/abc".into(),
            part_label: 36,
            grasp_index: 3,
            success,
            failure_reason: (!success).then(|| FAILURE_REASONS[1].to_string()),
            lift_m: 0.1,
            slip_m: 0.002,
            slip_rad: 0.01,
            grip_force_n: success.then_some(73.9),
            finger_contacts: 2,
            closing_width_m: 0.03,
            drop_time_s: (!success).then_some(0.4),
            sim_time_s: 0.7,
            sim_steps: 350,
            force_closure_mu: 0.2,
            mass_kg: 0.1,
            friction: 0.5,
            density_kg_m3: 400.0,
            convex_pieces: 12,
            twin_margin: if success { 0.4 } else { -0.2 },
            twin_limit: TWIN_LIMITS[1].to_string(),
            robust_trials: if success { 8 } else { 0 },
            robust_successes: if success { 6 } else { 0 },
            robust_success_probability: success.then_some(0.75),
        };
        let rows = vec![row(true), row(false)];
        let b = grasp_labels_to_batch(&rows).unwrap();
        assert_eq!(grasp_labels_from_batch(&b).unwrap(), rows);
    }
}
