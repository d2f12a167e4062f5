//! Progress bars for long runs (indicatif draws nothing when stderr is not a terminal).

use indicatif::{ProgressBar, ProgressStyle};

/// Resolution of the bar over simulated time.
const TICKS: u64 = 10_000;

/// A bar over simulated time (moved with `set`).
pub fn bar(label: &str) -> ProgressBar {
    let pb = ProgressBar::new(TICKS);
    let style =
        ProgressStyle::with_template("{msg} [{bar:40}] {percent:>3}% {elapsed_precise} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
    pb.set_style(style);
    pb.set_message(label.to_string());
    pb
}

/// Moves the bar to simulated time `t`.
pub fn set(pb: &ProgressBar, t: f64, t_end: f64) {
    if pb.is_hidden() {
        return;
    }
    pb.set_position(((t / t_end).clamp(0.0, 1.0) * TICKS as f64) as u64);
}

/// A bar over a count of jobs (benchmarks, reports).
pub fn counter(total: u64, label: &str) -> ProgressBar {
    let pb = ProgressBar::new(total);
    let style = ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} {elapsed_precise}")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    pb.set_style(style);
    pb.set_message(label.to_string());
    pb
}
