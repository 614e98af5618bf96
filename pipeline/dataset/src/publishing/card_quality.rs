//! The card's "Grasp label quality" section, from `dataset.json`'s `label_quality`.

use std::fmt::Write as _;

use crate::label_quality::LabelQuality;

fn opt(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |x| format!("{x:.3}"))
}

/// Appends the section: robust trials and what they mean, the flip rate, the AUCs, the
/// calibration table and the per-category robust probabilities.
pub fn grasp_label_quality(s: &mut String, q: &LabelQuality) {
    s.push_str("\n## Grasp label quality\n\n");
    if q.robust_trials == 0 {
        s.push_str("Robust labels are off (`grasp_label.robust.trials = 0`): each grasp has its nominal trial only.\n");
    } else {
        let _ = writeln!(
            s,
            "Each grasp is executed once as sampled (`success`, the nominal label) and {k} more times under seeded perturbations of what a robot does not know exactly: the grasp pose, friction, mass and centre of mass (`grasp_label.robust`). `robust_success_probability` is the share of the {k} that held; the *robust majority* is a probability of at least 0.5.\n",
            k = q.robust_trials
        );
        let _ = writeln!(
            s,
            "| measure | value |\n|---|---:|\n| grasps | {} |\n| nominal success | {:.3} |\n| mean robust success probability | {} |\n| robust majority success | {} |\n| flip rate (nominal label differs from the robust majority) | {} |",
            q.grasps,
            q.nominal_success,
            opt(q.robust_success_mean),
            opt(q.robust_majority_success),
            opt(q.flip_rate)
        );
    }
    let _ = writeln!(
        s,
        "\nHow well the sampler's analytic qualities predict success ({}; ROC AUC, 0.5 is chance): force-closure friction (lower is better) {}, Ferrari-Canny L1 {}.",
        q.auc_target.replace('_', " "),
        opt(q.auc_force_closure_mu),
        opt(q.auc_ferrari_canny)
    );
    if let Some(auc) = q.auc_twin_margin {
        let _ = writeln!(
            s,
            "\nThe trial's analytic twin (`twin_margin`: the pads' friction patches at the set grip force against the object's gravity and inertia at the lift's and the shake's peak accelerations; positive where the grasp should hold) predicts it with ROC AUC {auc:.3}."
        );
    }
    if let (Some([m50, m90]), Some([r50, r90])) = (q.held_slip_m, q.held_slip_rad) {
        let _ = writeln!(
            s,
            "\nHeld grasps move in the pads by {:.2} mm at the centre of mass (median; 90th percentile {:.2} mm) and turn {:.2} degrees (median; 90th percentile {:.2}).",
            m50 * 1e3,
            m90 * 1e3,
            r50.to_degrees(),
            r90.to_degrees()
        );
    }
    failure_causes(s, q);
    if !q.calibration.is_empty() {
        s.push_str("\nCalibration: nominal success among the grasps with each number of robust successes.\n\n| robust successes | grasps | nominal success |\n|---:|---:|---:|\n");
        for b in &q.calibration {
            let _ = writeln!(
                s,
                "| {}/{} | {} | {:.3} |",
                b.robust_successes, q.robust_trials, b.grasps, b.nominal_success
            );
        }
        s.push_str("\n| category | grasps | nominal success | mean robust probability |\n|---|---:|---:|---:|\n");
        for g in &q.per_category {
            let _ = writeln!(
                s,
                "| {} | {} | {:.3} | {} |",
                g.name,
                g.grasps,
                g.nominal_success,
                opt(g.robust_success_mean)
            );
        }
    }
}

/// The per-category table of nominal failures by cause, with the share the twin explains.
fn failure_causes(s: &mut String, q: &LabelQuality) {
    const CAUSES: [&str; 5] = ["force", "torque", "collision", "missed", "instability"];
    if q.per_category
        .iter()
        .all(|g| g.failures_by_cause.is_empty())
    {
        return;
    }
    s.push_str("\nNominal failures by cause: `force` and `torque` are slips and losses by what limits the grasp in the twin, `collision` an initial penetration; the last column is the share of the category's failures with a negative twin margin.\n\n| category | success | force | torque | collision | missed | instability | explained by the twin |\n|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for g in &q.per_category {
        let counts: Vec<String> = CAUSES
            .iter()
            .map(|c| {
                g.failures_by_cause
                    .get(*c)
                    .copied()
                    .unwrap_or(0)
                    .to_string()
            })
            .collect();
        let _ = writeln!(
            s,
            "| {} | {:.3} | {} | {} |",
            g.name,
            g.nominal_success,
            counts.join(" | "),
            opt(g.failures_explained_by_twin)
        );
    }
}
