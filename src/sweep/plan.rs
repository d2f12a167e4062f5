//! What a sweep runs: the varied keys and their values (`--vary`), the points of their grid,
//! and the plan file (`sweep.toml`) that resuming and `--collect` read back.

use serde::{Deserialize, Serialize};

use super::BadInput;
use crate::case::{self, Case};
use crate::sph::params;

/// Most runs one sweep may hold.
pub const MAX_RUNS: usize = 100_000;
/// Most values one `--vary` may give.
pub const MAX_VALUES: usize = 10_000;

/// Short names `--vary` takes, and the case keys they stand for.
const SHORT_KEYS: &[(&str, &str)] = &[
    ("resolution", "resolution.per_unit_length"),
    ("per_unit_length", "resolution.per_unit_length"),
    ("eta", "kernel.eta"),
    ("cutoff", "kernel.cutoff"),
];

/// One varied key and its values, each as the text `--set` gets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Vary {
    /// The case key, e.g. `scheme.alpha_rho`.
    pub key: String,
    /// The CSV column, e.g. `alpha_rho`.
    pub column: String,
    pub values: Vec<String>,
}

/// The grid a sweep runs: the base overrides and the varied keys, in `--vary` order (the last
/// varies fastest).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// The case file the sweep was made from, as given (its text is `case.toml` beside the
    /// plan).
    pub source: String,
    pub set: Vec<String>,
    pub vary: Vec<Vary>,
}

/// `sweep.toml`: the grid and what to minimise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanFile {
    pub minimise: String,
    #[serde(flatten)]
    pub grid: Grid,
}

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// `0000`, `0001`, ... in grid order; `case` for the case's own values when they are not
    /// on the grid.
    pub id: String,
    /// One value per varied key (the text given to `--set`).
    pub values: Vec<String>,
    /// Every `--set` of the run: the base ones, then one per varied key.
    pub overrides: Vec<String>,
}

/// The id of the extra run at the case's own values.
pub const CASE_POINT: &str = "case";

/// The case key a `--vary` name stands for.
pub fn full_key(name: &str, flag: &str) -> Result<String, BadInput> {
    if name.contains('.') {
        return Ok(name.to_string());
    }
    if params::field(name).is_some() {
        return Ok(format!("scheme.{name}"));
    }
    if let Some((_, k)) = SHORT_KEYS.iter().find(|(s, _)| *s == name) {
        return Ok(k.to_string());
    }
    Err(BadInput(format!(
        "{flag}: unknown key {name:?}: use a [scheme] key ({}), resolution, eta, cutoff, or a dotted case key such as time.dt or region.1.rho",
        params::FIELDS
            .iter()
            .map(|f| f.key)
            .collect::<Vec<_>>()
            .join(", ")
    )))
}

/// A number as `--set` and the CSV get it: rounded to 12 significant digits (so that 0:1:11
/// gives 0.3, not 0.30000000000000004), whole numbers without a point (an integer key such as
/// `resolution.per_unit_length` takes them), very small or large ones in exponent form.
pub fn number_text(x: f64) -> String {
    let y: f64 = format!("{x:.11e}").parse().unwrap_or(x);
    let y = if y == 0.0 { 0.0 } else { y };
    if y == 0.0 || (1e-4..1e15).contains(&y.abs()) {
        format!("{y}")
    } else {
        format!("{y:e}")
    }
}

/// Parses the values of one `--vary` spec: `A:B:N` (N evenly spaced numbers from A to B) or
/// `V1,V2,...`.
fn parse_values(spec: &str, flag: &str) -> Result<Vec<String>, BadInput> {
    let bad = |why: String| BadInput(format!("{flag}: {why}"));
    let spec = spec.trim();
    if spec.is_empty() {
        return Err(bad(
            "no values: give A:B:N (N numbers from A to B) or a list V1,V2,...".into(),
        ));
    }
    let values: Vec<String> = if spec.contains(':') && !spec.contains(',') {
        let parts: Vec<&str> = spec.split(':').map(str::trim).collect();
        let [a, b, n] = parts[..] else {
            return Err(bad(format!(
                "{spec:?}: a range is A:B:N, three numbers (N whole, from 1 to {MAX_VALUES})"
            )));
        };
        let num = |s: &str, what: &str| -> Result<f64, BadInput> {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(format!("{what} = {s:?} must be a finite number")))
        };
        let (a, b) = (num(a, "A")?, num(b, "B")?);
        let n: usize = n
            .parse()
            .ok()
            .filter(|n| (1..=MAX_VALUES).contains(n))
            .ok_or_else(|| {
                bad(format!(
                    "N = {n:?} must be a whole number from 1 to {MAX_VALUES}"
                ))
            })?;
        if n == 1 && a != b {
            return Err(bad(format!(
                "{spec:?}: one value (N = 1) needs A = B; use N >= 2 for a range"
            )));
        }
        (0..n)
            .map(|k| {
                let x = if n == 1 {
                    a
                } else {
                    a + (b - a) * k as f64 / (n - 1) as f64
                };
                number_text(x)
            })
            .collect()
    } else {
        spec.split(',').map(|v| v.trim().to_string()).collect()
    };
    if values.iter().any(String::is_empty) {
        return Err(bad(format!("{spec:?}: an empty value in the list")));
    }
    if values.len() > MAX_VALUES {
        return Err(bad(format!(
            "{} values: at most {MAX_VALUES} are allowed",
            values.len()
        )));
    }
    for (i, v) in values.iter().enumerate() {
        if values[..i].contains(v) {
            return Err(bad(format!("{v} is given twice")));
        }
    }
    Ok(values)
}

/// Parses `--vary KEY=SPEC` flags into varied keys with their CSV columns.
pub fn parse_varies(flags: &[String], set: &[String]) -> Result<Vec<Vary>, BadInput> {
    if flags.is_empty() {
        return Err(BadInput(
            "--vary: nothing to vary: give at least one --vary KEY=A:B:N or KEY=V1,V2,... (e.g. --vary alpha_rho=0:1:11)".into(),
        ));
    }
    let mut out: Vec<Vary> = Vec::new();
    for f in flags {
        let flag = format!("--vary {f}");
        let Some((name, spec)) = f.split_once('=') else {
            return Err(BadInput(format!(
                "{flag}: expected KEY=A:B:N or KEY=V1,V2,..., e.g. alpha_rho=0:1:11"
            )));
        };
        let key = full_key(name.trim(), &flag)?;
        if out.iter().any(|v| v.key == key) {
            return Err(BadInput(format!("{flag}: {key} is varied twice")));
        }
        if set
            .iter()
            .any(|s| s.split_once('=').map(|(k, _)| k.trim()) == Some(key.as_str()))
        {
            return Err(BadInput(format!(
                "{flag}: {key} is also fixed by --set: drop one of them"
            )));
        }
        out.push(Vary {
            column: String::new(),
            values: parse_values(spec, &flag)?,
            key,
        });
    }
    // Columns: the key's last part, unless two varied keys share it.
    let last = |k: &str| k.rsplit('.').next().unwrap_or(k).to_string();
    let columns: Vec<String> = out
        .iter()
        .map(|v| {
            let l = last(&v.key);
            if out.iter().filter(|w| last(&w.key) == l).count() > 1 {
                v.key.replace('.', "_")
            } else {
                l
            }
        })
        .collect();
    for (v, c) in out.iter_mut().zip(columns) {
        v.column = c;
    }
    let runs = out
        .iter()
        .try_fold(1usize, |n, v| n.checked_mul(v.values.len()));
    match runs {
        Some(n) if n <= MAX_RUNS => Ok(out),
        _ => Err(BadInput(format!(
            "--vary: the grid has more than {MAX_RUNS} runs: vary fewer values"
        ))),
    }
}

impl Grid {
    /// How many runs the grid holds (the case's own point aside).
    pub fn len(&self) -> usize {
        self.vary.iter().map(|v| v.values.len()).product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Width of the run ids.
    fn id_width(&self) -> usize {
        self.len().saturating_sub(1).to_string().len().max(4)
    }

    /// Every point of the grid, the last varied key fastest.
    pub fn points(&self) -> Vec<Point> {
        let n = self.len();
        let w = self.id_width();
        (0..n)
            .map(|k| {
                let mut rest = k;
                let mut idx = vec![0; self.vary.len()];
                for (d, v) in self.vary.iter().enumerate().rev() {
                    idx[d] = rest % v.values.len();
                    rest /= v.values.len();
                }
                let values: Vec<String> = self
                    .vary
                    .iter()
                    .zip(&idx)
                    .map(|(v, &i)| v.values[i].clone())
                    .collect();
                let mut overrides = self.set.clone();
                overrides.extend(
                    self.vary
                        .iter()
                        .zip(&values)
                        .map(|(v, x)| format!("{}={x}", v.key)),
                );
                Point {
                    id: format!("{k:0w$}"),
                    values,
                    overrides,
                }
            })
            .collect()
    }

    /// The grid index of each varied key's value in a point.
    pub fn indices(&self, p: &Point) -> Option<Vec<usize>> {
        self.vary
            .iter()
            .zip(&p.values)
            .map(|(v, x)| v.values.iter().position(|y| y == x))
            .collect()
    }

    /// The case's own values of the varied keys (after the base `--set`): the grid point that
    /// holds them, or an extra point with id [`CASE_POINT`]; `None` when a key has no value in
    /// the case that can be read back.
    pub fn case_point(&self, base: &Case) -> Option<Point> {
        let table = toml::Value::try_from(base).ok()?;
        let mut own = Vec::new();
        for v in &self.vary {
            own.push(lookup(&table, &v.key)?);
        }
        let on_grid: Option<Vec<String>> = self
            .vary
            .iter()
            .zip(&own)
            .map(|(v, val)| v.values.iter().find(|x| same_value(x, val)).cloned())
            .collect();
        match on_grid {
            Some(values) => self.points().into_iter().find(|p| p.values == values),
            None => Some(Point {
                id: CASE_POINT.to_string(),
                values: own.iter().map(value_text).collect(),
                overrides: self.set.clone(),
            }),
        }
    }

    /// Loads and checks the case of every point; the first failure names the flag.
    pub fn check(&self, text: &str, file: &str) -> Result<(), BadInput> {
        for p in self.points() {
            Case::from_toml(text, file, &p.overrides).map_err(|e| {
                let which: Vec<String> = self
                    .vary
                    .iter()
                    .zip(&p.values)
                    .map(|(v, x)| format!("{}={x}", v.key))
                    .collect();
                BadInput(format!("--vary (the run at {}): {e}", which.join(", ")))
            })?;
        }
        Ok(())
    }
}

/// The value at a dotted key path (`region.1.rho` indexes an array).
fn lookup(v: &toml::Value, key: &str) -> Option<toml::Value> {
    let mut cur = v;
    for part in key.split('.') {
        cur = match cur {
            toml::Value::Table(t) => t.get(part)?,
            toml::Value::Array(a) => a.get(part.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(cur.clone())
}

/// A value as `--set` reads it back, for the CSV.
fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(x) => number_text(*x),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// Whether `--set` text `x` gives the value `v` (numbers compared as numbers).
fn same_value(x: &str, v: &toml::Value) -> bool {
    let num = |v: &toml::Value| match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    };
    let parsed = toml::from_str::<toml::Table>(&format!("v = {x}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(x.to_string()));
    match (num(&parsed), num(v)) {
        (Some(a), Some(b)) => a == b,
        _ => &parsed == v,
    }
}

/// The case with the base overrides and those of a point applied, as TOML text (comments are
/// not kept).
pub fn case_text_with(text: &str, file: &str, overrides: &[String]) -> anyhow::Result<String> {
    let mut table: toml::Table =
        toml::from_str(text).map_err(|e| anyhow::anyhow!("{file}: {}", e.message()))?;
    for o in overrides {
        case::apply_override(&mut table, o)?;
    }
    Ok(toml::to_string(&table)?)
}
