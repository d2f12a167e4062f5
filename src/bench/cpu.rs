//! CPU time of this process (user + system, summed over all its threads), read from
//! `/proc/self/stat`: no new crates and no `unsafe`. Resolution: one clock tick (10 ms).

/// Clock ticks per second of the `/proc` interfaces (`USER_HZ`, what `sysconf(_SC_CLK_TCK)`
/// returns): 100 on Linux.
const CLK_TCK: f64 = 100.0;

/// Seconds of CPU time this process has used so far, or `None` where `/proc/self/stat` cannot
/// be read (not Linux).
pub fn process_seconds() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/stat").ok()?;
    parse_stat(&text)
}

/// `(utime + stime) / CLK_TCK` from the text of a `/proc/<pid>/stat` file.
pub fn parse_stat(text: &str) -> Option<f64> {
    // Field 2 is the command name in parentheses, which may itself hold spaces and
    // parentheses: the fields after it start after the last ')'.
    let rest = &text[text.rfind(')')? + 1..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // `rest` starts at field 3 (state); utime and stime are fields 14 and 15.
    let utime: u64 = fields.get(11)?.parse().ok()?;
    let stime: u64 = fields.get(12)?.parse().ok()?;
    Some((utime + stime) as f64 / CLK_TCK)
}

/// CPU seconds between two readings (`None` when either is missing), rounded to whole clock
/// ticks so that the difference prints as the tick count it is.
pub fn elapsed(start: Option<f64>, end: Option<f64>) -> Option<f64> {
    Some(((end? - start?) * CLK_TCK).round() / CLK_TCK)
}
