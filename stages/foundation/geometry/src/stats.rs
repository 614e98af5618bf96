//! Small statistics shared by the dataset's label-quality report and the grasp scorer's
//! metrics: the ROC AUC.

/// ROC AUC of `scored` (score, is positive) by the rank-sum (Mann-Whitney) formula, ties
/// sharing their mean rank (a tie counts half): the probability that a random positive scores
/// above a random negative. Non-finite scores are left out; `None` without both classes.
pub fn roc_auc(scored: &[(f64, bool)]) -> Option<f64> {
    let mut v: Vec<(f64, bool)> = scored
        .iter()
        .copied()
        .filter(|(s, _)| s.is_finite())
        .collect();
    let pos = v.iter().filter(|(_, p)| *p).count() as f64;
    let neg = v.len() as f64 - pos;
    if pos == 0.0 || neg == 0.0 {
        return None;
    }
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut rank_sum, mut i) = (0.0f64, 0usize);
    while i < v.len() {
        let mut j = i;
        while j + 1 < v.len() && v[j + 1].0 == v[i].0 {
            j += 1;
        }
        // Ranks i+1..=j+1 share their mean.
        let mean_rank = (i + j) as f64 / 2.0 + 1.0;
        rank_sum += mean_rank * v[i..=j].iter().filter(|(_, p)| *p).count() as f64;
        i = j + 1;
    }
    Some((rank_sum - pos * (pos + 1.0) / 2.0) / (pos * neg))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn auc_is_the_probability_a_positive_outranks_a_negative() {
        assert_eq!(roc_auc(&[(1.0, false), (2.0, true)]), Some(1.0));
        assert_eq!(roc_auc(&[(2.0, false), (1.0, true)]), Some(0.0));
        // A tie counts half.
        assert_eq!(roc_auc(&[(1.0, false), (1.0, true)]), Some(0.5));
        // 3 positives, 2 negatives: pairs won 5 of 6 (0.4 loses to 0.5).
        let v = [
            (0.1, false),
            (0.4, true),
            (0.5, false),
            (0.8, true),
            (0.9, true),
        ];
        assert!((roc_auc(&v).unwrap() - 5.0 / 6.0).abs() < 1e-12);
        assert_eq!(roc_auc(&[(1.0, true)]), None);
        assert_eq!(roc_auc(&[(f64::NAN, true), (1.0, false)]), None);
    }
}
