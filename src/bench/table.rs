//! One table type for the benchmark's three tables, rendered three ways: aligned text for
//! stdout (row by row, as the runs finish), CSV for pandas and Markdown for `report.md`.

use std::fmt::Write as _;

/// One value of a table.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    Text(String),
    Int(u64),
    /// Scientific notation with this many digits after the point in text and Markdown; the CSV
    /// gets every digit.
    Sci(f64, usize),
    /// Fixed notation with this many decimals in text and Markdown; every digit in the CSV.
    Fix(f64, usize),
    /// Not measured or not applicable: empty in the CSV (pandas reads NaN), `n/a` elsewhere.
    Missing,
}

impl Cell {
    pub fn text(s: impl Into<String>) -> Cell {
        Cell::Text(s.into())
    }

    /// `Sci(v, digits)`, or `Missing` for `None` and non-finite values.
    pub fn sci(v: Option<f64>, digits: usize) -> Cell {
        match v {
            Some(x) if x.is_finite() => Cell::Sci(x, digits),
            _ => Cell::Missing,
        }
    }

    /// `Fix(v, decimals)`, or `Missing` for `None` and non-finite values.
    pub fn fix(v: Option<f64>, decimals: usize) -> Cell {
        match v {
            Some(x) if x.is_finite() => Cell::Fix(x, decimals),
            _ => Cell::Missing,
        }
    }

    /// The value as a person reads it.
    pub fn display(&self) -> String {
        match self {
            Cell::Text(s) => s.clone(),
            Cell::Int(i) => i.to_string(),
            Cell::Sci(x, d) => format!("{x:.d$e}"),
            Cell::Fix(x, d) => format!("{x:.d$}"),
            Cell::Missing => "n/a".to_string(),
        }
    }

    /// The value as a CSV field: shortest round-trip floats, empty when missing, text quoted
    /// when it holds a comma, a quote or a line break.
    pub fn csv(&self) -> String {
        match self {
            Cell::Text(s) => {
                if s.contains([',', '"', '\n', '\r']) {
                    format!("\"{}\"", s.replace('"', "\"\""))
                } else {
                    s.clone()
                }
            }
            Cell::Int(i) => i.to_string(),
            Cell::Sci(x, _) | Cell::Fix(x, _) => format!("{x:e}"),
            Cell::Missing => String::new(),
        }
    }
}

/// A column: its CSV/Markdown name and the width it takes in the text table.
#[derive(Debug, Clone)]
pub struct Column {
    pub name: &'static str,
    pub width: usize,
}

/// A titled table with one row per run.
#[derive(Debug, Clone)]
pub struct Table {
    pub title: String,
    pub columns: Vec<Column>,
    pub rows: Vec<Vec<Cell>>,
}

impl Table {
    /// `columns` as `(name, text width)`; a width narrower than the name is widened to it.
    pub fn new(title: impl Into<String>, columns: &[(&'static str, usize)]) -> Table {
        Table {
            title: title.into(),
            columns: columns
                .iter()
                .map(|&(name, width)| Column {
                    name,
                    width: width.max(name.len()),
                })
                .collect(),
            rows: Vec::new(),
        }
    }

    /// Appends a row (it must have one cell per column).
    pub fn push(&mut self, row: Vec<Cell>) {
        debug_assert_eq!(row.len(), self.columns.len(), "{}: row width", self.title);
        self.rows.push(row);
    }

    /// The title and column names, as the text table's first lines.
    pub fn text_header(&self) -> String {
        let mut o = format!("\n{}\n", self.title);
        let names: Vec<String> = self
            .columns
            .iter()
            .map(|c| format!("{:>w$}", c.name, w = c.width))
            .collect();
        let line = names.join(" ");
        let _ = writeln!(o, "{line}");
        let _ = write!(o, "{}", "-".repeat(line.len()));
        o
    }

    /// One row of the text table.
    pub fn text_row(&self, row: &[Cell]) -> String {
        self.columns
            .iter()
            .zip(row)
            .map(|(c, v)| format!("{:>w$}", v.display(), w = c.width))
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// The whole text table.
    pub fn text(&self) -> String {
        let mut o = self.text_header();
        for r in &self.rows {
            o.push('\n');
            o.push_str(&self.text_row(r));
        }
        o.push('\n');
        o
    }

    /// A header row and one row per run.
    pub fn csv(&self) -> String {
        let mut o = self
            .columns
            .iter()
            .map(|c| c.name)
            .collect::<Vec<_>>()
            .join(",");
        o.push('\n');
        for r in &self.rows {
            o.push_str(&r.iter().map(Cell::csv).collect::<Vec<_>>().join(","));
            o.push('\n');
        }
        o
    }

    /// A Markdown table (the title is left to the caller).
    pub fn markdown(&self) -> String {
        let mut o = String::new();
        let _ = writeln!(
            o,
            "| {} |",
            self.columns
                .iter()
                .map(|c| c.name)
                .collect::<Vec<_>>()
                .join(" | ")
        );
        let _ = writeln!(
            o,
            "|{}|",
            self.columns
                .iter()
                .map(|_| " --- ")
                .collect::<Vec<_>>()
                .join("|")
        );
        for r in &self.rows {
            let _ = writeln!(
                o,
                "| {} |",
                r.iter()
                    .map(|c| c.display().replace('|', "\\|"))
                    .collect::<Vec<_>>()
                    .join(" | ")
            );
        }
        o
    }
}
