//! `langshape eval`: evaluates trained grounding models on a build's test split and lays the
//! figures out like the paper's Table I (methods x split modes), Table II (language modes)
//! and Table III (compositional subsets), optionally beside the paper's own numbers.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use langshape_grounding::{Method, MetricsReport};
use serde::Serialize;

use crate::grounding::data::DataSpec;
use crate::grounding::data::Example;
use crate::grounding::data::Examples;
use crate::grounding::loaded::LoadedModel;
use crate::grounding::net::evaluate_refs;
use crate::input::SplitMode;

/// Which of the paper's grounding tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Table {
    /// Table I: each method on the part-wise and object-wise splits.
    I,
    /// Table II: each language mode, one row per mode.
    II,
    /// Table III: the compositional subsets (`table`, `mug`), related vs non-related training data.
    III,
}

impl std::str::FromStr for Table {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "I" | "1" => Ok(Self::I),
            "II" | "2" => Ok(Self::II),
            "III" | "3" => Ok(Self::III),
            other => bail!("--table `{other}`: expected I, II or III"),
        }
    }
}

/// The language modes of the paper's Table II, in its row order.
pub const TABLE_II_MODES: [&str; 5] = [
    "part_object_fragment",
    "known_all",
    "part_known_object_unknown",
    "part_unknown_object_known",
    "part_unknown_object_unknown",
];

/// What `langshape eval` was asked.
#[derive(Debug, Clone)]
pub struct EvalRequest {
    /// The finished build folder to evaluate on.
    pub dir: PathBuf,
    /// The training folders of the models to evaluate (each its `best/` epoch when present).
    pub models: Vec<PathBuf>,
    /// Which table to lay out.
    pub table: Table,
    /// The split evaluated (the paper: `test`).
    pub split: String,
    /// Language modes to evaluate; default: Table II's five for Table II, else each model's own
    /// training modes.
    pub modes: Option<Vec<String>>,
    /// The sentence encoder's folder; default: all-MiniLM-L6-v2 under `.tools/venv`.
    pub encoder: Option<PathBuf>,
    /// Examples per forward pass.
    pub batch_size: usize,
    /// At most this many examples per row (a seeded subset); all when absent.
    pub max_examples: Option<usize>,
    /// Compute device: `cpu` or `cuda`.
    pub device: String,
}

/// One row of a table.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// `Part-wise`, `Object-wise`, or the compositional subset (`table`, `mug`)
    pub group: String,
    /// The method's name as the paper writes it.
    pub model: String,
    /// The grounding method.
    pub method: Method,
    /// The model folder evaluated (the `best/` epoch when present).
    pub model_dir: PathBuf,
    /// the language modes evaluated (Table II: one)
    pub language_mode: String,
    /// Table III: `related` / `non_related`
    pub training_data: Option<String>,
    /// The language encoder the method uses, as the paper names it.
    pub language_encoder: String,
    /// The metrics over the row's test examples.
    pub metrics: MetricsReport,
    /// Table III: the two test parts' IoU
    pub part_columns: Vec<(String, Option<f64>)>,
    /// Training examples the model was trained on.
    pub training_samples: usize,
    /// Test examples the row was evaluated on.
    pub test_samples: usize,
    /// the paper's accuracy, part, object and instance avg IoU for the same row, if it has one
    pub paper: Option<[f64; 4]>,
}

/// The test parts of a compositional subset (the paper's Part_1 / Part_2 columns).
fn subset_parts(subset: &str) -> [&'static str; 2] {
    match subset {
        "table" => ["leg", "top"],
        _ => ["body", "handle"],
    }
}

/// Evaluates every model for the table.
pub fn eval_table(req: &EvalRequest) -> Result<Vec<Row>> {
    let device = crate::input::device(&req.device)?;
    let mut cache: BTreeMap<String, Examples> = BTreeMap::new();
    let mut rows = Vec::new();
    for model_path in &req.models {
        let mut model = LoadedModel::load(model_path, req.encoder.as_deref(), &device)?;
        let rec = model.record.clone();
        let split_mode: SplitMode = rec.split_mode.parse()?;
        let compositional = match req.table {
            Table::III => {
                let Some(c) = rec.compositional.clone() else {
                    bail!(
                        "{}: Table III needs a model trained on a compositional subset (--compositional table|mug)",
                        model_path.display()
                    );
                };
                Some(c)
            }
            _ => {
                if rec.compositional.is_some() {
                    bail!(
                        "{}: a compositional-subset model belongs in Table III (--table III)",
                        model_path.display()
                    );
                }
                None
            }
        };
        let modes: Vec<String> = match (&req.modes, req.table) {
            (Some(m), _) => m.clone(),
            (None, Table::II) => TABLE_II_MODES.iter().map(|s| (*s).to_owned()).collect(),
            (None, _) => rec.modes.clone(),
        };
        let spec = DataSpec {
            split_mode,
            split: req.split.clone(),
            modes: modes.clone(),
            compositional: compositional.clone(),
            compositional_train: rec.compositional_train.clone(),
            input: rec.input,
            seed: rec.seed,
            num_points: model.num_points(),
        };
        let key = format!("{spec:?}");
        if !cache.contains_key(&key) {
            let data = crate::grounding::data::load_examples(&req.dir, &spec)?;
            cache.insert(key.clone(), data);
        }
        let data = cache.get(&key).context("the examples were just loaded")?;
        // Table II: one row per mode; otherwise one row over all the modes
        let groups: Vec<(String, Vec<&Example>)> = match req.table {
            Table::II => modes
                .iter()
                .map(|m| {
                    (
                        m.clone(),
                        data.examples.iter().filter(|e| &e.mode == m).collect(),
                    )
                })
                .collect(),
            _ => vec![(modes.join(","), data.examples.iter().collect())],
        };
        for (mode, examples) in groups {
            let examples = match req.max_examples {
                Some(n) if examples.len() > n => crate::input::sample_indices(
                    examples.len(),
                    n,
                    langshape_geometry::Rng::from_u64(rec.seed ^ 0x7E57),
                )
                .into_iter()
                .map(|i| examples[i])
                .collect(),
                _ => examples,
            };
            if examples.is_empty() {
                bail!(
                    "{}: no {} examples for mode(s) {mode} in {}",
                    req.dir.display(),
                    req.split,
                    compositional
                        .as_deref()
                        .map_or(split_mode.as_str().to_owned(), |c| format!(
                            "compositional subset {c}"
                        ))
                );
            }
            let metrics = evaluate_refs(&mut model, data, &examples, req.batch_size, &device)
                .with_context(|| format!("evaluating {}", model_path.display()))?;
            let part_columns = match &compositional {
                Some(c) => subset_parts(c)
                    .iter()
                    .map(|p| ((*p).to_owned(), metrics.part_miou.get(*p).copied()))
                    .collect(),
                None => Vec::new(),
            };
            let group = compositional
                .clone()
                .unwrap_or_else(|| split_mode.paper_name().to_owned());
            let training_data = compositional
                .as_ref()
                .map(|_| rec.compositional_train.clone());
            let paper = paper_row(
                req.table,
                &group,
                rec.method,
                &mode,
                training_data.as_deref(),
            );
            rows.push(Row {
                group,
                model: rec.method.paper_name().to_owned(),
                method: rec.method,
                model_dir: model.dir.clone(),
                language_mode: mode,
                training_data,
                language_encoder: rec.method.language_encoder().to_owned(),
                metrics,
                part_columns,
                training_samples: rec.train_examples,
                test_samples: examples.len(),
                paper,
            });
        }
    }
    // the paper's order: split mode, then Zero, Scratch, LangPartGPD
    rows.sort_by_key(|r| {
        (
            group_rank(&r.group),
            Method::ALL.iter().position(|m| *m == r.method),
            r.training_data.clone(),
            TABLE_II_MODES
                .iter()
                .position(|m| *m == r.language_mode)
                .unwrap_or(usize::MAX),
        )
    });
    Ok(rows)
}

fn group_rank(group: &str) -> usize {
    ["Part-wise", "Object-wise", "table", "mug"]
        .iter()
        .position(|g| *g == group)
        .unwrap_or(usize::MAX)
}

/// The paper's numbers (ShapeNet; Tables I-III) for a row, when the paper has that row.
pub fn paper_row(
    table: Table,
    group: &str,
    method: Method,
    mode: &str,
    training_data: Option<&str>,
) -> Option<[f64; 4]> {
    use Method::{Langpartgpd as L, Scratch as S, Zero as Z};
    let rows: &[(&str, Method, &str, [f64; 4])] = match table {
        Table::I => &[
            ("Part-wise", Z, "", [0.526, 0.240, 0.275, 0.244]),
            ("Part-wise", S, "", [0.896, 0.556, 0.589, 0.717]),
            ("Part-wise", L, "", [0.923, 0.640, 0.680, 0.779]),
            ("Object-wise", Z, "", [0.526, 0.217, 0.250, 0.224]),
            ("Object-wise", S, "", [0.903, 0.579, 0.608, 0.731]),
            ("Object-wise", L, "", [0.920, 0.608, 0.648, 0.776]),
        ],
        Table::II => &[
            ("Part-wise", S, "known_all", [0.893, 0.549, 0.608, 0.705]),
            (
                "Part-wise",
                S,
                "part_unknown_object_known",
                [0.897, 0.551, 0.599, 0.719],
            ),
            (
                "Part-wise",
                L,
                "part_object_fragment",
                [0.939, 0.664, 0.716, 0.808],
            ),
            ("Part-wise", L, "known_all", [0.930, 0.652, 0.694, 0.794]),
            (
                "Part-wise",
                L,
                "part_known_object_unknown",
                [0.924, 0.649, 0.686, 0.774],
            ),
            (
                "Part-wise",
                L,
                "part_unknown_object_known",
                [0.913, 0.634, 0.675, 0.769],
            ),
            (
                "Part-wise",
                L,
                "part_unknown_object_unknown",
                [0.918, 0.652, 0.677, 0.773],
            ),
            ("Object-wise", S, "known_all", [0.891, 0.542, 0.583, 0.707]),
            (
                "Object-wise",
                S,
                "part_unknown_object_known",
                [0.875, 0.517, 0.574, 0.673],
            ),
            (
                "Object-wise",
                L,
                "part_object_fragment",
                [0.934, 0.649, 0.700, 0.805],
            ),
            ("Object-wise", L, "known_all", [0.928, 0.646, 0.675, 0.793]),
            (
                "Object-wise",
                L,
                "part_known_object_unknown",
                [0.926, 0.639, 0.676, 0.787],
            ),
            (
                "Object-wise",
                L,
                "part_unknown_object_known",
                [0.912, 0.638, 0.672, 0.765],
            ),
            (
                "Object-wise",
                L,
                "part_unknown_object_unknown",
                [0.904, 0.631, 0.661, 0.757],
            ),
        ],
        // Table III has no object avg IoU column: its slot repeats the instance avg IoU
        // and render() does not print it
        Table::III => &[
            ("table", Z, "related", [0.500, 0.256, 0.257, 0.257]),
            ("table", L, "related", [0.715, 0.522, 0.522, 0.522]),
            ("table", L, "non_related", [0.517, 0.281, 0.281, 0.281]),
            ("mug", Z, "related", [0.508, 0.246, 0.247, 0.247]),
            ("mug", L, "related", [0.606, 0.472, 0.474, 0.474]),
            ("mug", L, "non_related", [0.482, 0.257, 0.258, 0.258]),
        ],
    };
    let key = match table {
        Table::I => "",
        Table::II => mode,
        Table::III => training_data.unwrap_or(""),
    };
    rows.iter()
        .find(|(g, m, k, _)| *g == group && *m == method && *k == key)
        .map(|r| r.3)
}

fn cell(ours: f64, paper: Option<f64>, with_paper: bool) -> String {
    match (with_paper, paper) {
        (true, Some(p)) => format!("{ours:.3} ({p:.3})"),
        (true, None) => format!("{ours:.3}  (  -  )"),
        (false, _) => format!("{ours:.3}"),
    }
}

/// The table as aligned text; with `paper`, each figure is followed by the paper's in
/// parentheses (ShapeNet there, procedural here: compare orderings and margins).
pub fn render(table: Table, rows: &[Row], paper: bool) -> String {
    let mut header: Vec<String> = match table {
        Table::I => vec!["Split Mode".into(), "Model".into()],
        Table::II => vec!["Split Mode".into(), "Model".into(), "Language Mode".into()],
        Table::III => vec!["Subset".into(), "Model".into(), "Training Data".into()],
    };
    let metric_names: &[&str] = match table {
        Table::III => &["Accuracy", "Part avg IoU"],
        _ => &[
            "Accuracy",
            "Part avg IoU",
            "Object avg IoU",
            "Instance avg IoU",
        ],
    };
    header.extend(metric_names.iter().map(|s| (*s).to_owned()));
    if table == Table::III {
        header.extend(["Part_1 IoU", "Part_2 IoU", "Instance avg IoU"].map(String::from));
        header.extend(["Training Samples", "Test Samples"].map(String::from));
    } else {
        header.push("Language Encoder".into());
    }
    let mut lines: Vec<Vec<String>> = vec![header];
    for r in rows {
        let m = &r.metrics;
        let pp = |i: usize| r.paper.map(|p| p[i]);
        let mut line = vec![r.group.clone(), r.model.clone()];
        match table {
            Table::I => {}
            Table::II => line.push(r.language_mode.clone()),
            Table::III => line.push(r.training_data.clone().unwrap_or_default()),
        }
        line.push(cell(m.accuracy, pp(0), paper));
        line.push(cell(m.part_avg_iou, pp(1), paper));
        if table == Table::III {
            for (name, v) in &r.part_columns {
                line.push(match v {
                    Some(v) => format!("{name} {v:.3}"),
                    None => format!("{name} -"),
                });
            }
            line.push(cell(m.instance_avg_iou, pp(3), paper));
            line.push(r.training_samples.to_string());
            line.push(r.test_samples.to_string());
        } else {
            line.push(cell(m.object_avg_iou, pp(2), paper));
            line.push(cell(m.instance_avg_iou, pp(3), paper));
            line.push(r.language_encoder.clone());
        }
        lines.push(line);
    }
    let cols = lines.iter().map(Vec::len).max().unwrap_or(0);
    let widths: Vec<usize> = (0..cols)
        .map(|c| {
            lines
                .iter()
                .filter_map(|l| l.get(c))
                .map(|s| s.chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    let title = match table {
        Table::I => "Table I: overall 3D part language grounding",
        Table::II => "Table II: grounding per language mode",
        Table::III => "Table III: compositional generalisation",
    };
    out.push_str(title);
    if paper {
        out.push_str(" (ours, then the paper's ShapeNet figure in parentheses)");
    }
    out.push('\n');
    for (i, l) in lines.iter().enumerate() {
        let cells: Vec<String> = l
            .iter()
            .enumerate()
            .map(|(c, s)| format!("{s:<w$}", w = widths[c]))
            .collect();
        out.push_str(cells.join("  ").trim_end());
        out.push('\n');
        if i == 0 {
            out.push_str(&"-".repeat(widths.iter().sum::<usize>() + 2 * (cols.max(1) - 1)));
            out.push('\n');
        }
    }
    out
}

/// The rows as JSON (written atomically).
pub fn write_json(path: &Path, table: Table, rows: &[Row]) -> Result<()> {
    let value = serde_json::json!({ "table": table, "rows": rows });
    let text = serde_json::to_string_pretty(&value)? + "\n";
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(group: &str, method: Method, mode: &str, part: f64) -> Row {
        Row {
            group: group.into(),
            model: method.paper_name().into(),
            method,
            model_dir: PathBuf::from("m"),
            language_mode: mode.into(),
            training_data: None,
            language_encoder: method.language_encoder().into(),
            metrics: MetricsReport {
                accuracy: 0.9,
                part_avg_iou: part,
                object_avg_iou: 0.5,
                instance_avg_iou: 0.6,
                samples: 10,
                part_miou: BTreeMap::new(),
                object_miou: BTreeMap::new(),
            },
            part_columns: Vec::new(),
            training_samples: 100,
            test_samples: 10,
            paper: paper_row(Table::I, group, method, mode, None),
        }
    }

    #[test]
    fn table_i_rows_carry_the_papers_numbers() {
        assert_eq!(
            paper_row(Table::I, "Object-wise", Method::Zero, "", None),
            Some([0.526, 0.217, 0.250, 0.224])
        );
        assert_eq!(
            paper_row(
                Table::II,
                "Part-wise",
                Method::Langpartgpd,
                "known_all",
                None
            ),
            Some([0.930, 0.652, 0.694, 0.794])
        );
        assert_eq!(
            paper_row(Table::III, "mug", Method::Langpartgpd, "", Some("related")).map(|p| p[1]),
            Some(0.472)
        );
        assert_eq!(
            paper_row(Table::II, "Part-wise", Method::Zero, "known_all", None),
            None
        );
    }

    #[test]
    fn render_lays_out_the_paper_columns() {
        let rows = vec![
            row("Part-wise", Method::Zero, "full_data", 0.2),
            row("Part-wise", Method::Langpartgpd, "full_data", 0.61),
        ];
        let text = render(Table::I, &rows, true);
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines[1].starts_with("Split Mode"), "{text}");
        assert!(lines[1].contains("Part avg IoU") && lines[1].contains("Language Encoder"));
        assert!(lines[3].contains("Zero-grounding") && lines[3].contains("0.200 (0.240)"));
        assert!(lines[4].contains("LangPartGPD") && lines[4].contains("0.610 (0.640)"));
        assert!(!render(Table::I, &rows, false).contains("(0.240)"));
    }

    #[test]
    fn table_names_parse() {
        assert_eq!("II".parse::<Table>().unwrap(), Table::II);
        assert_eq!("3".parse::<Table>().unwrap(), Table::III);
        assert!("IV".parse::<Table>().is_err());
    }
}
