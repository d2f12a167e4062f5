//! A sweep's rows: each run's `summary.json` read back into the metrics of `sweep.csv`, the
//! objective `--minimise` names, and the CSV itself.
//!
//! Built the same way from a run done here and from one a jobs file ran elsewhere (the row is
//! read from `summary.json` either way), so the two CSV files agree byte for byte but for the
//! timing columns, which come last.

use std::path::Path;

use serde_json::Value;

use super::BadInput;
use super::plan::{Grid, Point};
use crate::case::ReferenceKind;
use crate::validation::FIELDS;

/// How a run ended, as the CSV's `outcome` column says it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    Finished,
    BlowUp,
    /// Stopped by Ctrl-C: a resumed sweep runs it again.
    Interrupted,
    /// The run could not be done (`error.txt` in its directory says why).
    Error,
    /// No output yet (a jobs file not run through, or a sweep killed before it).
    Missing,
}

impl Outcome {
    pub fn label(self) -> &'static str {
        match self {
            Outcome::Finished => "finished",
            Outcome::BlowUp => "blow-up",
            Outcome::Interrupted => "interrupted",
            Outcome::Error => "error",
            Outcome::Missing => "missing",
        }
    }

    /// A resumed sweep keeps this run (it is not run again).
    pub fn is_done(self) -> bool {
        matches!(self, Outcome::Finished | Outcome::BlowUp)
    }
}

/// One metric column and where it sits in `summary.json`.
#[derive(Debug, Clone, PartialEq)]
pub struct Metric {
    pub name: String,
    /// An error norm (the objective may use it, the heat maps show it); offsets are not.
    pub norm: bool,
    source: Source,
}

#[derive(Debug, Clone, PartialEq)]
enum Source {
    /// A JSON pointer to a number.
    Pointer(String),
    /// `errors.shocks`: the offset of the shock on this side.
    Shock(&'static str),
}

/// The metric columns of a case's reference: L1, L2, Linf of rho, u, p, e, the shock and
/// contact offsets (exact); L1 of rho, p, e over the plane and along +x (grid); L1 of rho,
/// |u|, p over the disc, the shock radius's offset, the shell centroid's and the spread of the
/// front by direction (Sedov); none
/// without a reference.
pub fn metrics(kind: ReferenceKind) -> Vec<Metric> {
    let norm = |name: String, ptr: String| Metric {
        name,
        norm: true,
        source: Source::Pointer(ptr),
    };
    let offset = |name: &str, source: Source| Metric {
        name: name.to_string(),
        norm: false,
        source,
    };
    let mut m = Vec::new();
    match kind {
        ReferenceKind::Exact => {
            for (k, f) in FIELDS.iter().enumerate() {
                for n in ["l1", "l2", "linf"] {
                    m.push(norm(
                        format!("{n}_{f}"),
                        format!("/errors/absolute/{k}/1/{n}"),
                    ));
                }
            }
            m.push(offset("shock_left", Source::Shock("left")));
            m.push(offset("shock_right", Source::Shock("right")));
            m.push(offset("contact", Source::Pointer("/errors/contact".into())));
        }
        ReferenceKind::Grid => {
            for (prefix, part) in [("l1", "plane"), ("axis_l1", "axis")] {
                for f in ["rho", "p", "e"] {
                    m.push(norm(
                        format!("{prefix}_{f}"),
                        format!("/grid_errors/{part}/{f}"),
                    ));
                }
            }
        }
        ReferenceKind::Sedov => {
            for f in ["rho", "u", "p"] {
                m.push(norm(format!("l1_{f}"), format!("/sedov_errors/disc/{f}")));
            }
            m.push(offset(
                "shock",
                Source::Pointer("/sedov_errors/shock_spacings".into()),
            ));
            m.push(offset(
                "shell",
                Source::Pointer("/sedov_errors/shell_spacings".into()),
            ));
            // Never negative, so an objective may take it.
            m.push(norm(
                "spread".into(),
                "/sedov_errors/shock_spread_spacings".into(),
            ));
        }
        ReferenceKind::None => {}
    }
    m
}

/// What `--minimise` asks for: a weighted sum of norm columns, e.g. `l1_rho+0.5*l1_p`.
#[derive(Debug, Clone, PartialEq)]
pub struct Objective {
    pub text: String,
    /// (weight, index into the metrics).
    terms: Vec<(f64, usize)>,
}

impl Objective {
    pub fn parse(text: &str, metrics: &[Metric]) -> Result<Objective, BadInput> {
        let names: Vec<&str> = metrics
            .iter()
            .filter(|m| m.norm)
            .map(|m| m.name.as_str())
            .collect();
        let bad = |why: String| BadInput(format!("--minimise {text}: {why}"));
        if names.is_empty() {
            return Err(bad(
                "the case has no reference (reference.kind = \"none\"): there is no error to minimise".into(),
            ));
        }
        let allowed = format!(
            "allowed: a weighted sum such as l1_rho+0.5*l1_p of {}",
            names.join(", ")
        );
        let mut terms = Vec::new();
        for term in text.split('+') {
            let term = term.trim();
            let (w, name) = match term.split_once('*') {
                Some((w, n)) => {
                    let w: f64 = w
                        .trim()
                        .parse()
                        .ok()
                        .filter(|w: &f64| w.is_finite() && *w >= 0.0)
                        .ok_or_else(|| {
                            bad(format!(
                                "weight {:?} must be a finite number >= 0; {allowed}",
                                w.trim()
                            ))
                        })?;
                    (w, n.trim())
                }
                None => (1.0, term),
            };
            let idx = metrics
                .iter()
                .position(|m| m.norm && m.name == name)
                .ok_or_else(|| bad(format!("unknown column {name:?}; {allowed}")))?;
            terms.push((w, idx));
        }
        Ok(Objective {
            text: text.trim().to_string(),
            terms,
        })
    }

    /// The objective of a row's metrics (`None` when a term is missing).
    pub fn of(&self, values: &[Option<f64>]) -> Option<f64> {
        self.terms.iter().try_fold(0.0, |s, &(w, i)| {
            Some(s + w * values.get(i).copied().flatten()?)
        })
    }

    /// The single metric the objective is, when it is one column with weight 1.
    pub fn single(&self) -> Option<usize> {
        match self.terms[..] {
            [(w, i)] if w == 1.0 => Some(i),
            _ => None,
        }
    }
}

/// One row of `sweep.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub point: Point,
    pub outcome: Outcome,
    /// Time reached and steps taken.
    pub t: Option<f64>,
    pub steps: Option<u64>,
    /// One per metric column; empty for a run that did not finish.
    pub values: Vec<Option<f64>>,
    pub objective: Option<f64>,
    pub wall_s: Option<f64>,
    pub cpu_s: Option<f64>,
    /// What stopped a run that did not finish (not in the CSV).
    pub message: Option<String>,
    /// The run's warnings (a fixed step past the Courant limit), from `summary.json`.
    pub warnings: Vec<String>,
}

/// The row of a run from its `summary.json` as a JSON value.
pub fn row_from_summary(
    point: &Point,
    summary: &Value,
    metrics: &[Metric],
    objective: &Objective,
) -> Row {
    let num = |ptr: &str| summary.pointer(ptr).and_then(Value::as_f64);
    let outcome = match summary.get("status").and_then(Value::as_str) {
        Some("finished") => Outcome::Finished,
        Some("blow-up") => Outcome::BlowUp,
        Some("interrupted") => Outcome::Interrupted,
        _ => Outcome::Error,
    };
    // A run that did not reach t_end is not compared (its state is of an earlier time).
    let values: Vec<Option<f64>> = metrics
        .iter()
        .map(|m| {
            if outcome != Outcome::Finished {
                return None;
            }
            match &m.source {
                Source::Pointer(p) => num(p),
                Source::Shock(side) => summary
                    .pointer("/errors/shocks")
                    .and_then(Value::as_array)?
                    .iter()
                    .find(|s| s.get(0).and_then(Value::as_str) == Some(side))
                    .and_then(|s| s.get(1))
                    .and_then(Value::as_f64),
            }
            .filter(|v| v.is_finite())
        })
        .collect();
    let message = match outcome {
        Outcome::BlowUp => summary.get("blow_up").map(|b| b.to_string()),
        _ => None,
    };
    Row {
        point: point.clone(),
        outcome,
        t: num("/t"),
        steps: summary.get("steps").and_then(Value::as_u64),
        objective: objective.of(&values),
        values,
        wall_s: num("/wall_s"),
        cpu_s: num("/cpu_s"),
        message,
        warnings: summary
            .get("warnings")
            .and_then(Value::as_array)
            .map(|w| {
                w.iter()
                    .filter_map(|x| x.as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default(),
    }
}

/// The row of a run from what its directory holds.
pub fn read_row(dir: &Path, point: &Point, metrics: &[Metric], objective: &Objective) -> Row {
    let summary = dir.join("summary.json");
    if let Ok(text) = std::fs::read_to_string(&summary)
        && let Ok(v) = serde_json::from_str::<Value>(&text)
    {
        return row_from_summary(point, &v, metrics, objective);
    }
    let (outcome, message) = match std::fs::read_to_string(dir.join("error.txt")) {
        Ok(m) => (Outcome::Error, Some(m.trim().to_string())),
        Err(_) => (Outcome::Missing, None),
    };
    Row {
        point: point.clone(),
        outcome,
        t: None,
        steps: None,
        values: vec![None; metrics.len()],
        objective: None,
        wall_s: None,
        cpu_s: None,
        message,
        warnings: Vec::new(),
    }
}

/// A CSV field: quoted when it holds a comma, a quote or a line break.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn num(v: Option<f64>) -> String {
    v.map(|x| format!("{x:e}")).unwrap_or_default()
}

/// The timing columns, last in every row (a comparison of two sweeps drops them).
pub const TIMING_COLUMNS: [&str; 2] = ["wall_s", "cpu_s"];

/// `sweep.csv`: `run`, the varied values, `outcome`, `t`, `steps`, the metrics, `objective`,
/// then the timings.
pub fn csv(grid: &Grid, metrics: &[Metric], rows: &[Row]) -> String {
    let mut head: Vec<String> = vec!["run".into()];
    head.extend(grid.vary.iter().map(|v| v.column.clone()));
    head.extend(["outcome", "t", "steps"].map(String::from));
    head.extend(metrics.iter().map(|m| m.name.clone()));
    head.push("objective".into());
    head.extend(TIMING_COLUMNS.map(String::from));
    let mut out = head.join(",");
    out.push('\n');
    for r in rows {
        let mut cells: Vec<String> = vec![field(&r.point.id)];
        cells.extend(r.point.values.iter().map(|v| field(v)));
        cells.push(r.outcome.label().into());
        cells.push(num(r.t));
        cells.push(r.steps.map(|s| s.to_string()).unwrap_or_default());
        cells.extend(r.values.iter().map(|v| num(*v)));
        cells.push(num(r.objective));
        cells.push(num(r.wall_s));
        cells.push(num(r.cpu_s));
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

/// The row with the least objective among the finished ones (the first of equals).
pub fn best(rows: &[Row]) -> Option<&Row> {
    rows.iter()
        .filter(|r| r.outcome == Outcome::Finished)
        .filter_map(|r| r.objective.map(|o| (o, r)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, r)| r)
}
