//! The simulation benchmark's metrics (the paper's Table IV): part-agnostic success (the
//! object is lifted and held), part-specific success (lifted, and both fingers' contacts on
//! the instructed part), relative increase and trial cost.

use serde::{Deserialize, Serialize};

/// What happened to one instruction under one configuration.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct InstructionOutcome {
    /// The sampling area had eligible seed points (an empty grounded region has none).
    pub sampled: bool,
    /// Sampling trials run for it.
    pub trials: u32,
    /// Sampling trials until the first candidate with both contacts on the instructed part
    /// (by the observed cloud's ground-truth labels), the cap when none came: what a usable
    /// grasp of the part cost ([`crate::CloudScene::trials_to_first`]). 0 in reports from
    /// before it was measured.
    #[serde(default)]
    pub trials_to_part: u32,
    /// Candidates the detection found.
    pub candidates: u32,
    /// A candidate was chosen and executed in MuJoCo.
    pub executed: bool,
    /// The trial's success: lifted and still held by both fingers at the end.
    pub lifted: bool,
    /// Both fingers' contacts lay on the instructed part (see [`finger_part`]).
    pub on_part: bool,
}

/// One configuration's figures over its instructions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConfigMetrics {
    /// Instructions evaluated.
    pub instructions: u32,
    /// Instructions whose sampling area was not empty.
    pub sampled: u32,
    /// Instructions with at least one candidate, hence an executed grasp.
    pub executed: u32,
    /// Instructions whose executed grasp lifted and held the object.
    pub lifted: u32,
    /// Lifted and both contacts on the instructed part.
    pub part_specific: u32,
    /// lifted / instructions: an instruction without a grasp is a failure.
    pub part_agnostic_success: f64,
    /// part_specific / instructions.
    pub part_specific_success: f64,
    /// Mean sampling trials per instruction over the sampled ones (the sampler's cost to
    /// reach 20 candidates or its 150-trial cap; the paper's "how many grasp sampling trials
    /// are needed"); 0 when none was sampled.
    pub trial_cost: f64,
    /// Mean trials to the first candidate on the instructed part, over the sampled
    /// instructions (the cap, 150, for one without such a candidate): the cost of a usable
    /// grasp, which sampling the whole object pays for every candidate that lands elsewhere.
    pub part_trial_cost: f64,
}

/// Sums outcomes into rates. Every instruction counts in the denominators.
pub fn summarize(outcomes: &[InstructionOutcome]) -> ConfigMetrics {
    let n = outcomes.len() as u32;
    let count =
        |f: &dyn Fn(&InstructionOutcome) -> bool| outcomes.iter().filter(|o| f(o)).count() as u32;
    let sampled = count(&|o| o.sampled);
    let lifted = count(&|o| o.executed && o.lifted);
    let part_specific = count(&|o| o.executed && o.lifted && o.on_part);
    let rate = |k: u32| if n == 0 { 0.0 } else { k as f64 / n as f64 };
    let mean_over_sampled = |f: &dyn Fn(&InstructionOutcome) -> u32| {
        let total: u64 = outcomes
            .iter()
            .filter(|o| o.sampled)
            .map(|o| u64::from(f(o)))
            .sum();
        if sampled == 0 {
            0.0
        } else {
            total as f64 / sampled as f64
        }
    };
    ConfigMetrics {
        instructions: n,
        sampled,
        executed: count(&|o| o.executed),
        lifted,
        part_specific,
        part_agnostic_success: rate(lifted),
        part_specific_success: rate(part_specific),
        trial_cost: mean_over_sampled(&|o| o.trials),
        part_trial_cost: mean_over_sampled(&|o| o.trials_to_part),
    }
}

/// The paper's "Relative Increase |Δ|" between highest-score and random selection on the
/// same sampling area: the absolute difference of the two success rates (Table IV's 0.186 is
/// 0.819 - 0.633, its 0.203 is 0.851 - 0.648).
pub fn relative_increase(highest_score: f64, random: f64) -> f64 {
    highest_score - random
}

/// The part a finger touched: the majority label of its contact points (ties: the lower
/// label), `None` without contacts.
pub fn finger_part(contact_labels: &[u8]) -> Option<u8> {
    let mut counts = [0u32; 256];
    for &l in contact_labels {
        counts[l as usize] += 1;
    }
    let (best, n) =
        counts.iter().enumerate().fold(
            (0usize, 0u32),
            |acc, (l, &c)| if c > acc.1 { (l, c) } else { acc },
        );
    (n > 0).then_some(best as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_and_trial_cost_match_a_hand_computed_case() {
        let o = |sampled, trials: u32, executed, lifted, on_part| InstructionOutcome {
            sampled,
            trials,
            // A made-up cost that differs from `trials`, so the two means cannot be mixed up.
            trials_to_part: trials / 2 + 1,
            candidates: u32::from(executed),
            executed,
            lifted,
            on_part,
        };
        // lifted on the part / lifted elsewhere / dropped on the part / empty region /
        // no candidate in 150 trials
        let m = summarize(&[
            o(true, 30, true, true, true),
            o(true, 20, true, true, false),
            o(true, 40, true, false, true),
            o(false, 0, false, false, false),
            o(true, 150, false, false, false),
        ]);
        assert_eq!(
            (
                m.instructions,
                m.sampled,
                m.executed,
                m.lifted,
                m.part_specific
            ),
            (5, 4, 3, 2, 1)
        );
        assert!((m.part_agnostic_success - 2.0 / 5.0).abs() < 1e-12);
        assert!((m.part_specific_success - 1.0 / 5.0).abs() < 1e-12);
        // (30 + 20 + 40 + 150) / 4 sampled instructions
        assert!((m.trial_cost - 60.0).abs() < 1e-12);
        // (16 + 11 + 21 + 76) / 4: the unsampled instruction's 1 is not counted
        assert!((m.part_trial_cost - 31.0).abs() < 1e-12);
        assert!((relative_increase(0.819, 0.633) - 0.186).abs() < 1e-9);
        let empty = summarize(&[]);
        assert_eq!((empty.part_agnostic_success, empty.trial_cost), (0.0, 0.0));
    }

    #[test]
    fn a_finger_is_on_its_majority_part() {
        assert_eq!(finger_part(&[36, 37, 36]), Some(36));
        assert_eq!(finger_part(&[37, 36]), Some(36));
        assert_eq!(finger_part(&[]), None);
    }
}
