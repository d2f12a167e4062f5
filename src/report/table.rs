//! Markdown tables and the CSV files behind the figures.

use std::fmt::Write as _;

/// A Markdown table: a header row and rows of cells (Markdown inside a cell is kept; `|` and
/// line breaks are escaped so that a cell cannot break the table).
#[derive(Debug, Clone, Default)]
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
    /// Columns aligned right (numbers); the others are aligned left.
    pub right: Vec<bool>,
}

impl Table {
    /// A table with these column names; columns after the first are aligned right.
    pub fn new(header: &[&str]) -> Table {
        Table {
            header: header.iter().map(|s| s.to_string()).collect(),
            rows: Vec::new(),
            right: (0..header.len()).map(|k| k > 0).collect(),
        }
    }

    pub fn row(&mut self, cells: Vec<String>) {
        self.rows.push(cells);
    }

    /// The table as Markdown, one line a row; short rows are padded with empty cells.
    pub fn markdown(&self) -> String {
        let cols = self
            .rows
            .iter()
            .map(Vec::len)
            .chain([self.header.len()])
            .max()
            .unwrap_or(0);
        let cell = |s: &str| s.replace('|', "\\|").replace(['\n', '\r'], " ");
        let line = |cells: &[String]| {
            let mut s = String::from("|");
            for k in 0..cols {
                let _ = write!(s, " {} |", cell(cells.get(k).map_or("", String::as_str)));
            }
            s.push('\n');
            s
        };
        let mut out = line(&self.header);
        out.push('|');
        for k in 0..cols {
            out.push_str(if self.right.get(k).copied().unwrap_or(true) {
                "---:|"
            } else {
                "---|"
            });
        }
        out.push('\n');
        for r in &self.rows {
            out.push_str(&line(r));
        }
        out
    }
}

/// A number for a table: three significant digits, in exponent form when small or large;
/// "n/a" for a missing (NaN) value.
pub fn num(v: f64) -> String {
    if !v.is_finite() {
        return if v.is_nan() {
            "n/a".into()
        } else {
            format!("{v}")
        };
    }
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if (1e-2..1e4).contains(&a) {
        let digits = (2 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.2e}")
    }
}

/// A signed number with an explicit `+`.
pub fn signed(v: f64) -> String {
    let s = num(v);
    if v.is_finite() && v >= 0.0 {
        format!("+{s}")
    } else {
        s
    }
}

/// CSV in long form: a header and rows of cells, quoted where needed; numbers to seven
/// significant digits (plenty for a figure, and it halves the plane figure's file); NaN is
/// written as an empty cell (pandas reads it as NaN).
#[derive(Debug, Clone, Default)]
pub struct Csv {
    out: String,
    columns: usize,
}

fn quote(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `v` to seven significant digits, in exponent form, trailing zeros of the mantissa dropped.
fn short(v: f64) -> String {
    let s = format!("{v:.6e}");
    match s.split_once('e') {
        Some((m, e)) if m.contains('.') => {
            let m = m.trim_end_matches('0').trim_end_matches('.');
            format!("{m}e{e}")
        }
        _ => s,
    }
}

impl Csv {
    pub fn new(header: &[&str]) -> Csv {
        let mut out = header
            .iter()
            .map(|h| quote(h))
            .collect::<Vec<_>>()
            .join(",");
        out.push('\n');
        Csv {
            out,
            columns: header.len(),
        }
    }

    /// A row: a text label, then numbers.
    pub fn row(&mut self, label: &str, values: &[f64]) {
        debug_assert_eq!(values.len() + 1, self.columns, "one cell a column");
        self.out.push_str(&quote(label));
        for v in values {
            self.out.push(',');
            if v.is_finite() {
                let _ = write!(self.out, "{}", short(*v));
            }
        }
        self.out.push('\n');
    }

    /// A row of numbers only.
    pub fn numbers(&mut self, values: &[f64]) {
        debug_assert_eq!(values.len(), self.columns, "one cell a column");
        for (k, v) in values.iter().enumerate() {
            if k > 0 {
                self.out.push(',');
            }
            if v.is_finite() {
                let _ = write!(self.out, "{}", short(*v));
            }
        }
        self.out.push('\n');
    }

    pub fn text(&self) -> &str {
        &self.out
    }
}
