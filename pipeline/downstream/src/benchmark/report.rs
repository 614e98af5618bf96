//! Table IV's report: the paper's figures, the rows with their relative increases, every
//! instruction's outcomes, and the table and JSON they are written as.

use crate::input::SplitMode;
use anyhow::Context;
use anyhow::Result;
use langshape_grasp_detect::ConfigMetrics;
use langshape_grasp_detect::Configuration;
use langshape_grasp_detect::DetectParams;
use langshape_grasp_detect::InstructionOutcome;
use langshape_grasp_detect::SamplingArea;
use langshape_grasp_detect::Selection;
use langshape_grasp_detect::relative_increase;
use langshape_grasp_detect::summarize;
use serde::Serialize;
use std::path::Path;

use super::Observation;

/// The paper's figures of one row (Table IV).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PaperRow {
    /// Part-agnostic success rate (lifted), 0 to 1.
    pub part_agnostic_success: f64,
    /// Part-specific success rate (lifted with both fingers on the instructed part), 0 to 1.
    pub part_specific_success: f64,
    /// Sampling trials per instruction, where the paper reports them.
    pub trial_cost: Option<f64>,
}

pub(crate) fn paper_row(split: SplitMode, row: usize) -> Option<PaperRow> {
    let p = |a, s, t| PaperRow {
        part_agnostic_success: a,
        part_specific_success: s,
        trial_cost: t,
    };
    let part_wise = [
        p(0.819, 0.685, None),
        p(0.633, 0.534, None),
        p(0.648, 0.540, None),
        p(0.851, 0.706, Some(28.520)),
        p(0.827, 0.341, None),
        p(0.634, 0.254, None),
        p(0.846, 0.398, Some(33.799)),
    ];
    let object_wise = [
        p(0.837, 0.701, None),
        p(0.660, 0.555, None),
        p(0.665, 0.575, None),
        p(0.859, 0.737, Some(30.136)),
        p(0.842, 0.338, None),
        p(0.647, 0.265, None),
        p(0.846, 0.428, Some(35.990)),
    ];
    match split {
        SplitMode::PartWise => part_wise.get(row).copied(),
        SplitMode::ObjectWise => object_wise.get(row).copied(),
    }
}

/// One row of the benchmark table.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    /// The row's model, sampling area, selection and one_best_part flag.
    #[serde(flatten)]
    pub config: Configuration,
    /// What the row's configuration achieved over its instructions.
    pub metrics: ConfigMetrics,
    /// Highest-score minus random on the same sampling area and instruction set (shared by
    /// both rows of the pair); `None` without a partner row.
    pub relative_increase_part_agnostic: Option<f64>,
    /// The same for part-specific success.
    pub relative_increase_part_specific: Option<f64>,
    /// The paper's figures for this row, where the paper has them.
    pub paper: Option<PaperRow>,
}

/// One executed (or missing) grasp of one instruction under one configuration.
#[derive(Debug, Clone, Serialize)]
pub struct ConfigOutcome {
    /// Index into [`BenchReport::rows`].
    pub row: usize,
    /// What happened to the instruction under this configuration.
    #[serde(flatten)]
    pub outcome: InstructionOutcome,
    /// Index of the chosen candidate among the sampled ones; `None` when there was none.
    pub chosen: Option<usize>,
    /// Why the executed trial failed (the trial's failure reason), if it did.
    pub failure: Option<String>,
    /// The part each finger touched when the fingers closed (majority of its contacts).
    pub finger_parts: [Option<u8>; 2],
    /// The hand at the grasp pose, fingers open, against the object's true mesh (`free`,
    /// `collides` or `inside`; none when nothing ran). An `initial_penetration` with a free
    /// hand comes from the trial's convex decomposition, one that collides from geometry
    /// the view did not show.
    pub mesh_check: Option<&'static str>,
    /// Candidates with both contacts on the instructed part by the view's labels: the
    /// detector's coverage of the part counts instructions with at least one.
    pub candidates_on_part: u32,
    /// Why the detection's other trials and approaches were turned down.
    pub rejected: langshape_grasp_detect::Rejections,
}

/// One instruction of the benchmark.
#[derive(Debug, Clone, Serialize)]
pub struct InstructionReport {
    /// The object id.
    pub object_id: String,
    /// The category's manifest name (`mug`, the language row's), so a reader of the JSON
    /// needs no synset table.
    pub category: String,
    /// The instructed part's label.
    pub part_label: u8,
    /// The instructed part's name.
    pub part_name: String,
    /// The sentence's id in the `language` table.
    pub sentence_id: String,
    /// The sentence's language mode.
    pub mode: String,
    /// Observation index of the view detected on.
    pub observation: u16,
    /// Points of the observed cloud in the sampling region of part grounding.
    pub region_points: usize,
    /// Region points on the instructed part by the view's labels (the region's precision is
    /// this over `region_points`).
    pub region_on_part: usize,
    /// One outcome per configuration row that applies (with or without one_best_part), by row.
    pub outcomes: Vec<ConfigOutcome>,
}

/// The benchmark's result (deterministic for the build and seed: no timings, no paths).
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// The build's fingerprint (a hash of `dataset.json`'s tables).
    pub dataset_fingerprint: String,
    /// `part_wise` or `object_wise`.
    pub split_mode: String,
    /// The split (`train`, `val` or `test`).
    pub split: String,
    /// The language mode of the instructions without one_best_part.
    pub language_mode: String,
    /// Which observations were detected on.
    pub observation: Observation,
    /// Where the part-grounding region came from: the model's name, or the ORACLE.
    pub grounding: String,
    /// What highest-score selection ranked by: the scorer's name.
    pub scorer: String,
    /// Seed of every random stream (instruction order, view choice, sampling, selection).
    pub seed: u64,
    /// The `[grasp_detect]` settings the candidates were sampled with.
    pub detect: DetectParams,
    /// Instructions without / with one_best_part.
    pub instructions_mode: usize,
    /// The number of one_best_part instructions (see `instructions_mode`).
    pub instructions_one_best_part: usize,
    /// What the region, the scorer and the execution were, in words.
    pub notes: Vec<String>,
    /// The table's rows, one per configuration, in the paper's order.
    pub rows: Vec<BenchRow>,
    /// Every instruction's outcomes, in run order.
    pub instructions: Vec<InstructionReport>,
}

/// Table IV's rows: each configuration's metrics over the instructions, the relative
/// increase of highest-score over random selection, and the paper's figures beside them.
pub(crate) fn table_rows(
    configs: &[Configuration],
    reports: &[InstructionReport],
    split_mode: SplitMode,
) -> Vec<BenchRow> {
    let mut rows: Vec<BenchRow> = configs
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let outs: Vec<InstructionOutcome> = reports
                .iter()
                .flat_map(|r| r.outcomes.iter())
                .filter(|o| o.row == k)
                .map(|o| o.outcome)
                .collect();
            BenchRow {
                config: *c,
                metrics: summarize(&outs),
                relative_increase_part_agnostic: None,
                relative_increase_part_specific: None,
                paper: paper_row(split_mode, k),
            }
        })
        .collect();
    for h in 0..rows.len() {
        let c = rows[h].config;
        if c.selection != Selection::HighestScore {
            continue;
        }
        let Some(r) = rows.iter().position(|x| {
            x.config.selection == Selection::Random
                && x.config.area == c.area
                && x.config.one_best_part == c.one_best_part
        }) else {
            continue;
        };
        let (mh, mr) = (rows[h].metrics.clone(), rows[r].metrics.clone());
        let agn = relative_increase(mh.part_agnostic_success, mr.part_agnostic_success);
        let spec = relative_increase(mh.part_specific_success, mr.part_specific_success);
        for i in [h, r] {
            rows[i].relative_increase_part_agnostic = Some(agn);
            rows[i].relative_increase_part_specific = Some(spec);
        }
    }
    rows
}

/// The table, laid out like the paper's Table IV, with the paper's figures beside ours; a
/// closed stdout stops it.
pub fn print_table(r: &BenchReport) -> Result<(), langshape_dataset::StdoutClosed> {
    langshape_dataset::outln!(
        "Fine-grained grasping in simulation ({} split, {} set; {} `{}` + {} one_best_part instructions, {} views)",
        r.split_mode,
        r.split,
        r.instructions_mode,
        r.language_mode,
        r.instructions_one_best_part,
        r.observation.as_str()
    );
    for n in &r.notes {
        langshape_dataset::outln!("  note: {n}");
    }
    langshape_dataset::outln!(
        "{:<13} {:<15} {:<14} {:<4} {:>15} {:>7} {:>15} {:>7} {:>7} {:>7}  | paper: agn.  spec.  cost",
        "model",
        "sampling area",
        "selection",
        "obp",
        "part-agnostic",
        "|d|",
        "part-specific",
        "|d|",
        "trials",
        "->part"
    );
    let d = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
    for row in &r.rows {
        let m = &row.metrics;
        let c = &row.config;
        let paper = row.paper.map_or(String::new(), |p| {
            format!(
                "{:.3}  {:.3}  {}",
                p.part_agnostic_success,
                p.part_specific_success,
                p.trial_cost.map_or("-".into(), |t| format!("{t:.3}"))
            )
        });
        langshape_dataset::outln!(
            "{:<13} {:<15} {:<14} {:<4} {:>15} {:>7} {:>15} {:>7} {:>7.2} {:>7.2}  |        {}",
            c.model,
            c.area.as_str(),
            c.selection.as_str(),
            if c.one_best_part { "yes" } else { "no" },
            format!(
                "{:.3} ({}/{})",
                m.part_agnostic_success, m.lifted, m.instructions
            ),
            d(row.relative_increase_part_agnostic),
            format!(
                "{:.3} ({}/{})",
                m.part_specific_success, m.part_specific, m.instructions
            ),
            d(row.relative_increase_part_specific),
            m.trial_cost,
            m.part_trial_cost,
            paper
        );
    }
    for (row, (covered, total)) in part_coverage(r) {
        let c = &r.rows[row].config;
        langshape_dataset::outln!(
            "  coverage: {}{}: {covered} of {total} instructions ({:.1}%) have a candidate with both contacts on the instructed part",
            c.area.as_str(),
            if c.one_best_part {
                ", one_best_part"
            } else {
                ""
            },
            100.0 * covered as f64 / total.max(1) as f64
        );
    }
    Ok(())
}

/// For each part-grounding row with highest-score selection (its candidates are those of
/// every selection in its area): (row index, (instructions with a candidate on the
/// instructed part, instructions)).
fn part_coverage(r: &BenchReport) -> Vec<(usize, (u32, u32))> {
    r.rows
        .iter()
        .enumerate()
        .filter(|(_, row)| {
            row.config.area == SamplingArea::PartGrounding
                && row.config.selection == Selection::HighestScore
        })
        .map(|(i, _)| {
            let mut counts = (0u32, 0u32);
            for o in r.instructions.iter().flat_map(|ins| &ins.outcomes) {
                if o.row == i {
                    counts.1 += 1;
                    counts.0 += u32::from(o.candidates_on_part > 0);
                }
            }
            (i, counts)
        })
        .collect()
}

/// Writes the report as pretty JSON.
pub fn write_json(r: &BenchReport, path: &Path) -> Result<()> {
    let text = serde_json::to_string_pretty(r)? + "\n";
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}
