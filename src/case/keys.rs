//! Messages for what the TOML reader refuses: a value of the wrong type, a key the case file
//! does not know, a key it lacks. Each names the dotted key (`phase[0].gamma`), the value
//! given and what the key takes, in words.

use serde_path_to_error::Segment;

use super::CaseError;
use crate::sph::params;

/// What each key takes, in words that follow "must be"; `[]` stands for any index. The keys
/// under `[scheme]` take theirs from `sph::params::FIELDS`.
const ALLOWED: &[(&str, &str)] = &[
    ("name", "a string (the case's name)"),
    ("description", "a string"),
    ("dim", "the whole number 1 or 2 (the number of dimensions)"),
    ("domain", "a [domain] section with min and max"),
    (
        "domain.min",
        "a list of numbers, one per axis, e.g. [0.0] in 1D",
    ),
    (
        "domain.max",
        "a list of numbers, one per axis, e.g. [1.0] in 1D",
    ),
    (
        "domain.boundary_width",
        "a number >= 0 (the width of the boundary layer)",
    ),
    ("resolution", "a [resolution] section with per_unit_length"),
    (
        "resolution.per_unit_length",
        "a whole number of particles per unit length, from 2 to 1000000",
    ),
    ("resolution.anchor", "one of \"min\", \"origin\", \"auto\""),
    ("phase", "one [[phase]] section (double brackets) per phase"),
    ("phase[].name", "a string naming the phase"),
    ("phase[].gamma", "a number greater than 1 (and at most 100)"),
    ("phase[].p_ref", "a number >= 0 (the stiffening pressure)"),
    (
        "region",
        "one [[region]] section (double brackets) per region",
    ),
    ("region[].phase", "a string naming a [[phase]]"),
    ("region[].rho", "a finite number > 0"),
    ("region[].p", "a finite number (the pressure)"),
    ("region[].velocity", "a list of numbers, one per axis"),
    (
        "region[].box",
        "a table { min = [...], max = [...] }, one number per axis in each",
    ),
    ("region[].box.min", "a list of numbers, one per axis"),
    ("region[].box.max", "a list of numbers, one per axis"),
    (
        "region[].disc",
        "a table { centre = [x, y], radius = r } (2D), in place of box",
    ),
    ("region[].disc.centre", "a list of two numbers"),
    ("region[].disc.radius", "a finite number > 0"),
    ("scheme", "a [scheme] section"),
    ("kernel", "a [kernel] section"),
    ("kernel.eta", "a number in [0.5, 3]"),
    (
        "kernel.cutoff",
        "a number in [2, 5] (the support radius in units of h)",
    ),
    ("time", "a [time] section with t_end, and dt or cfl"),
    ("time.t_end", "a finite number > 0 (the time to stop at)"),
    ("time.dt", "a number > 0 (a fixed time step)"),
    (
        "time.cfl",
        "a number in (0, 1] (the Courant number of a varying step)",
    ),
    ("reference", "a [reference] section"),
    (
        "reference.kind",
        "one of \"none\", \"exact\", \"grid\", \"sedov\"",
    ),
    ("reference.window", "two numbers [a, b] with a < b"),
    (
        "reference.cells_per_unit",
        "a whole number from 2 to 100000",
    ),
    ("reference.quarter", "true or false"),
    ("validate", "a [validate] section"),
    ("validate.l1_rho", "a finite number > 0"),
    ("validate.l1_u", "a finite number > 0"),
    ("validate.l1_p", "a finite number > 0"),
    ("validate.l1_e", "a finite number > 0"),
    ("validate.scaled", "true or false"),
    ("validate.shock_spacings", "a finite number > 0"),
    ("validate.contact_spacings", "a finite number > 0"),
    ("output", "an [output] section"),
    (
        "output.frame_every_steps",
        "a whole number from 1 to 1000000",
    ),
    (
        "output.frame_every_ms",
        "a whole number of milliseconds from 0 to 3600000",
    ),
];

/// What `key` (as `phase[0].gamma`) takes, in words that follow "must be".
fn allowed(key: &str) -> Option<String> {
    let pattern = without_indices(key);
    if let Some(k) = pattern.strip_prefix("scheme.") {
        return params::field(k).map(|f| f.allowed());
    }
    ALLOWED
        .iter()
        .find(|(k, _)| *k == pattern)
        .map(|(_, a)| a.to_string())
}

/// `phase[0].gamma` -> `phase[].gamma`.
fn without_indices(key: &str) -> String {
    let mut out = String::with_capacity(key.len());
    let mut in_index = false;
    for c in key.chars() {
        match c {
            '[' => in_index = true,
            ']' => {
                in_index = false;
                out.push_str("[]");
            }
            _ if in_index => {}
            _ => out.push(c),
        }
    }
    out
}

/// What the reader refused in the case `table`, as one message naming the key. `text` is the
/// file's text when the error came from it (for the line and column), `None` after `--set`.
pub fn key_error(
    e: serde_path_to_error::Error<toml::de::Error>,
    file: &str,
    text: Option<&str>,
    table: &toml::Table,
) -> CaseError {
    let path: Vec<Segment> = e.path().iter().cloned().collect();
    let key = dotted(&path);
    let inner = e.into_inner();
    let place = match (text, inner.span()) {
        (Some(text), Some(span)) if !span.is_empty() => {
            let (line, col) = line_col(text, span.start);
            format!("{file}:{line}:{col}")
        }
        (Some(_), _) => file.to_string(),
        (None, _) => format!("{file} (after --set)"),
    };
    let message = super::one_line(inner.message());
    let (key, message) = describe(key, &message, lookup(table, &path));
    CaseError::Key {
        place,
        key,
        message,
    }
}

/// The key of a path: `phase[0].gamma`, empty at the top.
fn dotted(path: &[Segment]) -> String {
    let mut key = String::new();
    for s in path {
        match s {
            Segment::Seq { index } => key += &format!("[{index}]"),
            Segment::Map { key: k } | Segment::Enum { variant: k } => {
                if !key.is_empty() {
                    key.push('.');
                }
                key += k;
            }
            Segment::Unknown => key += ".?",
        }
    }
    key
}

/// The value the table holds at a path.
fn lookup<'a>(table: &'a toml::Table, path: &[Segment]) -> Option<&'a toml::Value> {
    let (first, rest) = path.split_first()?;
    let Segment::Map { key } = first else {
        return None;
    };
    let mut v = table.get(key)?;
    for s in rest {
        v = match (s, v) {
            (Segment::Map { key }, toml::Value::Table(t)) => t.get(key)?,
            (Segment::Seq { index }, toml::Value::Array(a)) => a.get(*index)?,
            _ => return None,
        };
    }
    Some(v)
}

/// The key and the message for serde's `message` about `key`, whose value is `value`.
fn describe(key: String, message: &str, value: Option<&toml::Value>) -> (String, String) {
    let expected = message.rsplit_once(", expected ").map(|(_, e)| e);
    if let Some(field) = message
        .strip_prefix("missing field `")
        .and_then(|f| f.strip_suffix('`'))
    {
        let key = if key.is_empty() {
            field.to_string()
        } else {
            format!("{key}.{field}")
        };
        let message = match allowed(&key) {
            Some(a) => format!("{key} is missing: add it; it must be {a}"),
            None => format!("{key} is missing: add it"),
        };
        return (key, message);
    }
    if message.starts_with("unknown field `") {
        let section = match key.rsplit_once('.') {
            Some((parent, _)) if parent.contains('[') => format!("in {parent}"),
            Some((parent, _)) => format!("under [{parent}]"),
            None => "at the top of a case file".to_string(),
        };
        let message = match expected {
            Some(keys) => {
                format!("{key} is not a key {section}: check its spelling (expected {keys})")
            }
            None => format!("{key} is not a key {section}: remove it"),
        };
        return (key, message);
    }
    let refused = [
        "invalid type: ",
        "invalid value: ",
        "invalid length ",
        "unknown variant ",
    ];
    if !refused.iter().any(|p| message.starts_with(p)) {
        return (key.clone(), format!("{key}: {message}"));
    }
    let Some(must) = allowed(&key).or_else(|| expected.map(in_words)) else {
        return (key.clone(), format!("{key}: {message}"));
    };
    let given = value
        .map(toml::Value::to_string)
        .filter(|v| !v.contains('\n') && v.chars().count() <= 60);
    let mut text = match &given {
        Some(v) => format!("{key} = {v}: must be {must}"),
        None => format!("{key}: must be {must}"),
    };
    match value {
        Some(toml::Value::String(s)) if is_bare(s.trim()) => {
            text += &format!("; write it without quotes: {}", s.trim());
        }
        _ => {}
    }
    (key, text)
}

/// serde's name of what it expected, in words: `f64` -> "a number".
fn in_words(expected: &str) -> String {
    match expected {
        "f64" | "f32" => "a number".to_string(),
        "a boolean" => "true or false".to_string(),
        "a sequence" => "a list".to_string(),
        e if is_integer_type(e) => "a whole number".to_string(),
        e if e.starts_with("struct ") || e == "a map" => "a table".to_string(),
        e => e.to_string(),
    }
}

/// Whether a string is a number or a boolean as TOML writes them.
fn is_bare(s: &str) -> bool {
    s.parse::<f64>().is_ok() || s == "true" || s == "false"
}

/// Whether serde's "expected ..." names an integer type (`i64`, `u8`).
fn is_integer_type(expected: &str) -> bool {
    let digits = expected.strip_prefix(['i', 'u']).unwrap_or("");
    !digits.is_empty() && digits.chars().all(|c| c.is_ascii_digit())
}

/// The line and column (from 1) of a byte offset into `text`.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = text.get(..offset.min(text.len())).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let col = before.len() - before.rfind('\n').map_or(0, |p| p + 1) + 1;
    (line, col)
}
