//! Validation metrics of a scorer: accuracy, precision and recall at probability 0.5, ROC AUC,
//! and the success rate of the top-scored grasp per group (per (object, part) in the
//! pipeline: what a detector that executes its best candidate would achieve), beside the
//! success rate of a random pick per group for comparison.

use serde::{Deserialize, Serialize};

use langshape_geometry::stats::roc_auc;

use crate::ScoreError;

/// Metrics of one evaluation; rates are None where their denominator is 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScoreMetrics {
    /// Examples evaluated.
    pub examples: usize,
    /// Examples labelled a success.
    pub positives: usize,
    /// Share of examples whose probability >= 0.5 matches the label.
    pub accuracy: f64,
    /// TP / (TP + FP): of the grasps scored >= 0.5, the share that succeeded.
    pub precision: Option<f64>,
    /// TP / (TP + FN): of the successful grasps, the share scored >= 0.5.
    pub recall: Option<f64>,
    /// Probability that a random success scores above a random failure (ties count half).
    pub auc: Option<f64>,
    /// Distinct group ids.
    pub groups: usize,
    /// Mean over groups of the label of the group's highest-scored example (first on ties).
    pub top1_success_rate: Option<f64>,
    /// Mean over groups of the group's success share: the expected top-1 of random scores.
    pub random_success_rate: Option<f64>,
}

/// `probabilities[i]` of example `i`, its label, and its group id.
pub fn score_metrics(
    probabilities: &[f32],
    labels: &[bool],
    groups: &[usize],
) -> Result<ScoreMetrics, ScoreError> {
    let n = probabilities.len();
    if labels.len() != n || groups.len() != n {
        return Err(ScoreError::Shape(format!(
            "{n} probabilities, {} labels, {} groups",
            labels.len(),
            groups.len()
        )));
    }
    if n == 0 {
        return Err(ScoreError::Empty("no examples to evaluate".into()));
    }
    let (mut tp, mut fp, mut tn, mut fneg) = (0usize, 0usize, 0usize, 0usize);
    for (&p, &y) in probabilities.iter().zip(labels) {
        match (p >= 0.5, y) {
            (true, true) => tp += 1,
            (true, false) => fp += 1,
            (false, false) => tn += 1,
            (false, true) => fneg += 1,
        }
    }
    let ratio = |a: usize, b: usize| (b > 0).then(|| a as f64 / b as f64);
    let positives = tp + fneg;
    // groups: best index and success count per group id, in id order
    let mut by_group: std::collections::BTreeMap<usize, (usize, usize, usize)> =
        std::collections::BTreeMap::new(); // id -> (best index, successes, members)
    for i in 0..n {
        let e = by_group.entry(groups[i]).or_insert((i, 0, 0));
        if probabilities[i] > probabilities[e.0] {
            e.0 = i;
        }
        e.1 += usize::from(labels[i]);
        e.2 += 1;
    }
    let g = by_group.len();
    let top1 = by_group.values().filter(|v| labels[v.0]).count();
    let random: f64 = by_group.values().map(|v| v.1 as f64 / v.2 as f64).sum();
    Ok(ScoreMetrics {
        examples: n,
        positives,
        accuracy: (tp + tn) as f64 / n as f64,
        precision: ratio(tp, tp + fp),
        recall: ratio(tp, positives),
        auc: roc_auc(
            &probabilities
                .iter()
                .zip(labels)
                .map(|(&p, &y)| (f64::from(p), y))
                .collect::<Vec<_>>(),
        ),
        groups: g,
        top1_success_rate: ratio(top1, g),
        random_success_rate: (g > 0).then(|| random / g as f64),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_case() {
        // group 0: scores 0.9 (fail), 0.6 (ok), 0.2 (ok); group 1: 0.4 (ok), 0.7 (fail)
        let p = [0.9, 0.6, 0.2, 0.4, 0.7];
        let y = [false, true, true, true, false];
        let g = [0, 0, 0, 1, 1];
        let m = score_metrics(&p, &y, &g).unwrap();
        assert_eq!((m.examples, m.positives, m.groups), (5, 3, 2));
        // predicted positive: 0.9, 0.6, 0.7 -> TP 1, FP 2; negatives 0.2, 0.4 -> FN 2, TN 0
        assert!((m.accuracy - 0.2).abs() < 1e-12);
        assert!((m.precision.unwrap() - 1.0 / 3.0).abs() < 1e-12);
        assert!((m.recall.unwrap() - 1.0 / 3.0).abs() < 1e-12);
        // pairs (pos, neg): 0.6 vs 0.9 no, 0.6 vs 0.7 no, 0.2 no no, 0.4 no no -> 0 / 6
        assert_eq!(m.auc, Some(0.0));
        // both groups' best is a failure
        assert_eq!(m.top1_success_rate, Some(0.0));
        assert!((m.random_success_rate.unwrap() - (2.0 / 3.0 + 0.5) / 2.0).abs() < 1e-12);
        // flipped scores: perfect ranking
        let q: Vec<f32> = p.iter().map(|v| 1.0 - v).collect();
        let m = score_metrics(&q, &y, &g).unwrap();
        assert_eq!(m.auc, Some(1.0));
        assert_eq!(m.top1_success_rate, Some(1.0));
        // ties count half
        let m = score_metrics(&[0.5, 0.5], &[true, false], &[0, 0]).unwrap();
        assert_eq!(m.auc, Some(0.5));
        assert_eq!(m.precision, Some(0.5));
        assert!(score_metrics(&[], &[], &[]).is_err());
        assert!(score_metrics(&[0.1], &[true, false], &[0]).is_err());
        assert_eq!(score_metrics(&[0.1], &[true], &[0]).unwrap().auc, None);
    }
}
