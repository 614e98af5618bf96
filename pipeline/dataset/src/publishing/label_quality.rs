//! The grasp-label quality report that finalize writes into `dataset.json` and the card: how
//! often a label holds when what a robot does not know exactly is perturbed (the robust
//! probability), how often the nominal label disagrees with the robust majority, how well the
//! sampler's analytic qualities predict success (ROC AUC), the failure reasons, success per
//! category and part, and a calibration table of nominal success against robust successes.

use std::collections::{BTreeMap, HashMap};

use arrow::array::{
    Array, BooleanArray, Float64Array, RecordBatch, StringArray, UInt8Array, UInt32Array,
};
use langshape_engine::BuildDir;
use langshape_engine::writer::read_parquet_columns;
use langshape_geometry::stats::roc_auc;
use serde::{Deserialize, Serialize};

use crate::DatasetError;
use langshape_engine::TableEntry;

/// Success of one group of grasps (a category, or a part of one).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupQuality {
    /// The category, or `category/part`.
    pub name: String,
    /// Labelled grasps.
    pub grasps: u64,
    /// Share of nominal successes.
    pub nominal_success: f64,
    /// Mean robust success probability; null without robust trials.
    pub robust_success_mean: Option<f64>,
    /// Nominal failures by cause: `force` and `torque` (a slip or a loss, by what limits the
    /// grasp in the analytic twin), `collision` (initial penetration), `missed`, `instability`.
    #[serde(default)]
    pub failures_by_cause: BTreeMap<String, u64>,
    /// Share of the nominal failures whose twin margin is negative (the twin explains them).
    #[serde(default)]
    pub failures_explained_by_twin: Option<f64>,
}

/// Grasps with a given number of robust successes, and how often their nominal trial held.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationBin {
    /// Robust successes out of `robust_trials`.
    pub robust_successes: u32,
    /// Grasps with that count.
    pub grasps: u64,
    /// Their share of nominal successes.
    pub nominal_success: f64,
}

/// The report.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LabelQuality {
    /// Labelled grasps.
    pub grasps: u64,
    /// Share of nominal successes.
    pub nominal_success: f64,
    /// K, the perturbed trials per grasp (0: robust labels off).
    pub robust_trials: u32,
    /// Mean robust success probability.
    pub robust_success_mean: Option<f64>,
    /// Share of grasps whose robust probability is at least 0.5 (the robust majority).
    pub robust_majority_success: Option<f64>,
    /// Share of grasps whose nominal label differs from the robust majority.
    pub flip_rate: Option<f64>,
    /// What the AUCs predict: `robust_majority` with robust trials, else `nominal`.
    pub auc_target: String,
    /// ROC AUC of the force-closure friction (lower is better) for success.
    pub auc_force_closure_mu: Option<f64>,
    /// ROC AUC of the Ferrari-Canny L1 quality for success.
    pub auc_ferrari_canny: Option<f64>,
    /// ROC AUC of the analytic twin's margin for success.
    #[serde(default)]
    pub auc_twin_margin: Option<f64>,
    /// Median and 90th percentile of the held grasps' slip of the centre of mass, metres.
    #[serde(default)]
    pub held_slip_m: Option<[f64; 2]>,
    /// Median and 90th percentile of the held grasps' rotation in the pads, radians.
    #[serde(default)]
    pub held_slip_rad: Option<[f64; 2]>,
    /// Failures of the nominal trial by reason.
    pub failure_reasons: BTreeMap<String, u64>,
    /// Per category, by name.
    pub per_category: Vec<GroupQuality>,
    /// Per (category, part), by name.
    pub per_part: Vec<GroupQuality>,
    /// Nominal success per robust-success count (empty without robust trials).
    pub calibration: Vec<CalibrationBin>,
}

/// One labelled grasp, joined with its sampler qualities and category.
struct Row {
    category: String,
    part: String,
    success: bool,
    failure: Option<String>,
    robust: Option<(u32, u32)>,
    mu: f64,
    ferrari_canny: f64,
    /// The twin's margin and what limits the grasp in it (null for builds before 0059).
    twin: Option<(f64, String)>,
    /// Slip of the centre of mass (m) and rotation (rad) in the pads.
    slip: Option<(f64, f64)>,
}

fn column<'b, T: 'static>(b: &'b RecordBatch, name: &str) -> Option<&'b T> {
    b.column_by_name(name)?.as_any().downcast_ref::<T>()
}

/// Reads the shards of one table (projected), each batch once.
fn batches(
    dir: &BuildDir,
    tables: &BTreeMap<String, TableEntry>,
    table: &str,
    columns: &[&str],
) -> Result<Vec<RecordBatch>, DatasetError> {
    let Some(t) = tables.get(table) else {
        return Ok(Vec::new());
    };
    t.shards
        .iter()
        .map(|s| Ok(read_parquet_columns(&dir.root.join(&s.path), columns)?))
        .collect()
}

type Key = (String, u8, u32);

fn sampler_qualities(
    dir: &BuildDir,
    tables: &BTreeMap<String, TableEntry>,
) -> Result<HashMap<Key, (f64, f64)>, DatasetError> {
    let cols = [
        "object_id",
        "part_label",
        "grasp_index",
        "force_closure_mu",
        "ferrari_canny_l1",
    ];
    let mut out = HashMap::new();
    for b in batches(dir, tables, "grasps", &cols)? {
        let (Some(id), Some(part), Some(index), Some(mu), Some(fc)) = (
            column::<StringArray>(&b, "object_id"),
            column::<UInt8Array>(&b, "part_label"),
            column::<UInt32Array>(&b, "grasp_index"),
            column::<Float64Array>(&b, "force_closure_mu"),
            column::<Float64Array>(&b, "ferrari_canny_l1"),
        ) else {
            continue;
        };
        for i in 0..b.num_rows() {
            let key = (id.value(i).to_string(), part.value(i), index.value(i));
            out.insert(key, (mu.value(i), fc.value(i)));
        }
    }
    Ok(out)
}

fn categories(
    dir: &BuildDir,
    tables: &BTreeMap<String, TableEntry>,
) -> Result<HashMap<String, String>, DatasetError> {
    let mut out = HashMap::new();
    for b in batches(dir, tables, "objects", &["object_id", "category"])? {
        if let (Some(id), Some(cat)) = (
            column::<StringArray>(&b, "object_id"),
            column::<StringArray>(&b, "category"),
        ) {
            for i in 0..b.num_rows() {
                out.insert(id.value(i).to_string(), cat.value(i).to_string());
            }
        }
    }
    Ok(out)
}

fn rows(dir: &BuildDir, tables: &BTreeMap<String, TableEntry>) -> Result<Vec<Row>, DatasetError> {
    let qualities = sampler_qualities(dir, tables)?;
    let cats = categories(dir, tables)?;
    let cols = [
        "object_id",
        "part_label",
        "grasp_index",
        "success",
        "failure_reason",
        "robust_trials",
        "robust_successes",
        "twin_margin",
        "twin_limit",
        "slip_m",
        "slip_rad",
    ];
    let mut out = Vec::new();
    for b in batches(dir, tables, "grasp_labels", &cols)? {
        let (Some(id), Some(part), Some(index), Some(ok), Some(reason), Some(k), Some(s)) = (
            column::<StringArray>(&b, "object_id"),
            column::<UInt8Array>(&b, "part_label"),
            column::<UInt32Array>(&b, "grasp_index"),
            column::<BooleanArray>(&b, "success"),
            column::<StringArray>(&b, "failure_reason"),
            column::<UInt32Array>(&b, "robust_trials"),
            column::<UInt32Array>(&b, "robust_successes"),
        ) else {
            continue;
        };
        let (margin, limit) = (
            column::<Float64Array>(&b, "twin_margin"),
            column::<StringArray>(&b, "twin_limit"),
        );
        let (slip_m, slip_rad) = (
            column::<Float64Array>(&b, "slip_m"),
            column::<Float64Array>(&b, "slip_rad"),
        );
        for i in 0..b.num_rows() {
            let object = id.value(i);
            let category = cats.get(object).cloned().unwrap_or_default();
            let label = part.value(i);
            let part_name = langshape_schema::category_by_name(&category)
                .and_then(|c| c.part_name(label))
                .unwrap_or("?");
            let (mu, fc) = qualities
                .get(&(object.to_string(), label, index.value(i)))
                .copied()
                .unwrap_or((f64::NAN, f64::NAN));
            out.push(Row {
                part: format!("{category}/{part_name}"),
                category,
                success: ok.value(i),
                failure: (!reason.is_null(i)).then(|| reason.value(i).to_string()),
                robust: (k.value(i) > 0).then(|| (s.value(i), k.value(i))),
                mu,
                ferrari_canny: fc,
                twin: margin
                    .zip(limit)
                    .map(|(m, l)| (m.value(i), l.value(i).to_string())),
                slip: slip_m.zip(slip_rad).map(|(m, r)| (m.value(i), r.value(i))),
            });
        }
    }
    Ok(out)
}

fn p(r: &Row) -> Option<f64> {
    r.robust.map(|(s, k)| f64::from(s) / f64::from(k))
}

fn share(n: usize, of: usize) -> f64 {
    if of == 0 { 0.0 } else { n as f64 / of as f64 }
}

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// Why a nominal trial failed, by cause: a slip or loss is the twin's limit.
fn cause(r: &Row) -> Option<&str> {
    let f = r.failure.as_deref()?;
    Some(match f {
        "missed" => "missed",
        "initial_penetration" => "collision",
        "instability" => "instability",
        _ => match r.twin.as_ref().map(|(_, l)| l.as_str()) {
            Some("torque") => "torque",
            Some("no_contact") => "missed",
            _ => "force",
        },
    })
}

fn groups(rows: &[Row], key: impl Fn(&Row) -> &str) -> Vec<GroupQuality> {
    let mut by: BTreeMap<&str, Vec<&Row>> = BTreeMap::new();
    for r in rows {
        by.entry(key(r)).or_default().push(r);
    }
    by.into_iter()
        .map(|(name, rs)| {
            let mut failures_by_cause = BTreeMap::new();
            for c in rs.iter().filter_map(|r| cause(r)) {
                *failures_by_cause.entry(c.to_string()).or_default() += 1;
            }
            let failed: Vec<&&Row> = rs.iter().filter(|r| !r.success).collect();
            let explained = failed
                .iter()
                .filter(|r| r.twin.as_ref().is_some_and(|(m, _)| *m < 0.0))
                .count();
            GroupQuality {
                name: name.to_string(),
                grasps: rs.len() as u64,
                nominal_success: share(rs.iter().filter(|r| r.success).count(), rs.len()),
                robust_success_mean: mean(rs.iter().filter_map(|r| p(r))),
                failures_by_cause,
                failures_explained_by_twin: (!failed.is_empty()
                    && failed.iter().all(|r| r.twin.is_some()))
                .then(|| share(explained, failed.len())),
            }
        })
        .collect()
}

/// The median and the 90th percentile of `v` (nearest rank), `None` when empty.
fn median_p90(mut v: Vec<f64>) -> Option<[f64; 2]> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
    Some([at(0.5), at(0.9)])
}

/// The report over the committed `grasps`, `grasp_labels` and `objects` shards.
pub fn compute(
    dir: &BuildDir,
    tables: &BTreeMap<String, TableEntry>,
) -> Result<LabelQuality, DatasetError> {
    let rows = rows(dir, tables)?;
    Ok(from_rows(&rows))
}

fn from_rows(rows: &[Row]) -> LabelQuality {
    let n = rows.len();
    let k = rows
        .iter()
        .filter_map(|r| r.robust.map(|(_, k)| k))
        .max()
        .unwrap_or(0);
    let robust: Vec<(&Row, f64)> = rows.iter().filter_map(|r| p(r).map(|p| (r, p))).collect();
    let majority = |p: f64| p >= 0.5;
    let target = |r: &Row| p(r).map_or(r.success, majority);
    let mut failure_reasons = BTreeMap::new();
    for r in rows {
        if let Some(f) = &r.failure {
            *failure_reasons.entry(f.clone()).or_default() += 1;
        }
    }
    let mut calibration = Vec::new();
    if k > 0 {
        for s in 0..=k {
            let bin: Vec<&Row> = rows.iter().filter(|r| r.robust == Some((s, k))).collect();
            calibration.push(CalibrationBin {
                robust_successes: s,
                grasps: bin.len() as u64,
                nominal_success: share(bin.iter().filter(|r| r.success).count(), bin.len()),
            });
        }
    }
    let any_robust = !robust.is_empty();
    LabelQuality {
        grasps: n as u64,
        nominal_success: share(rows.iter().filter(|r| r.success).count(), n),
        robust_trials: k,
        robust_success_mean: mean(robust.iter().map(|(_, p)| *p)),
        robust_majority_success: any_robust.then(|| {
            share(
                robust.iter().filter(|(_, p)| majority(*p)).count(),
                robust.len(),
            )
        }),
        flip_rate: any_robust.then(|| {
            share(
                robust
                    .iter()
                    .filter(|(r, p)| r.success != majority(*p))
                    .count(),
                robust.len(),
            )
        }),
        auc_target: if any_robust {
            "robust_majority"
        } else {
            "nominal"
        }
        .to_string(),
        auc_force_closure_mu: roc_auc(&rows.iter().map(|r| (-r.mu, target(r))).collect::<Vec<_>>()),
        auc_ferrari_canny: roc_auc(
            &rows
                .iter()
                .map(|r| (r.ferrari_canny, target(r)))
                .collect::<Vec<_>>(),
        ),
        auc_twin_margin: if rows.iter().all(|r| r.twin.is_some()) {
            roc_auc(
                &rows
                    .iter()
                    .filter_map(|r| r.twin.as_ref().map(|(m, _)| (*m, target(r))))
                    .collect::<Vec<_>>(),
            )
        } else {
            None
        },
        held_slip_m: median_p90(
            rows.iter()
                .filter(|r| r.success)
                .filter_map(|r| r.slip.map(|s| s.0))
                .collect(),
        ),
        held_slip_rad: median_p90(
            rows.iter()
                .filter(|r| r.success)
                .filter_map(|r| r.slip.map(|s| s.1))
                .collect(),
        ),
        failure_reasons,
        per_category: groups(rows, |r| r.category.as_str()),
        per_part: groups(rows, |r| r.part.as_str()),
        calibration,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(success: bool, robust: Option<(u32, u32)>, mu: f64) -> Row {
        Row {
            category: "mug".into(),
            part: "mug/handle".into(),
            success,
            failure: (!success).then(|| "missed".to_string()),
            robust,
            mu,
            ferrari_canny: -mu,
            twin: Some((0.5 - mu, "torque".into())),
            slip: Some((0.001, 0.01)),
        }
    }

    #[test]
    fn flips_and_calibration_count_the_robust_majority() {
        let rows = [
            row(true, Some((8, 8)), 0.1),
            row(true, Some((2, 8)), 0.5),
            row(false, Some((4, 8)), 0.3),
            row(false, Some((0, 8)), 0.9),
        ];
        let q = from_rows(&rows);
        assert_eq!((q.grasps, q.robust_trials), (4, 8));
        assert_eq!(q.nominal_success, 0.5);
        assert_eq!(q.robust_success_mean, Some(14.0 / 32.0));
        // 2/8 -> failure majority but nominal success; 4/8 -> success majority, nominal failure.
        assert_eq!(q.flip_rate, Some(0.5));
        assert_eq!(q.robust_majority_success, Some(0.5));
        assert_eq!(q.calibration.len(), 9);
        assert_eq!(q.calibration[8].grasps, 1);
        assert_eq!(q.calibration[8].nominal_success, 1.0);
        assert_eq!(q.failure_reasons["missed"], 2);
        assert_eq!(q.auc_target, "robust_majority");
        // Robust successes: mu 0.1 and 0.3; failures 0.5 and 0.9: a lower mu always wins.
        assert_eq!(q.auc_force_closure_mu, Some(1.0));
        assert_eq!(q.auc_twin_margin, Some(1.0));
        // Both failures are missed grasps (the cause comes from the trial, not the twin).
        assert_eq!(q.per_category[0].failures_by_cause["missed"], 2);
        // 0.5 - mu: the failures at mu 0.3 and 0.9 have margins 0.2 and -0.4.
        assert_eq!(q.per_category[0].failures_explained_by_twin, Some(0.5));
        assert_eq!(q.held_slip_m, Some([0.001, 0.001]));
        let nominal = from_rows(&[row(true, None, 0.1), row(false, None, 0.2)]);
        assert_eq!(
            (nominal.flip_rate, nominal.auc_target.as_str()),
            (None, "nominal")
        );
        assert!(nominal.calibration.is_empty());
    }
}
