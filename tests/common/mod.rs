//! What several integration tests share: a scratch directory, a headless run of the real
//! binary, and its `summary.json`.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A scratch directory unique to this test process.
pub fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("sphview-test-{}-{name}", std::process::id()))
}

/// `sphview --headless --quiet --case CASE [--set ...] --out DIR [--save RRD]`.
pub fn headless(case: &str, overrides: &[&str], out: &Path, save: Option<&Path>) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_sphview"));
    cmd.args(["--headless", "--quiet", "--case", case]);
    for o in overrides {
        cmd.args(["--set", o]);
    }
    cmd.arg("--out").arg(out);
    if let Some(rrd) = save {
        cmd.arg("--save").arg(rrd);
    }
    cmd.output().expect("sphview runs")
}

/// The `summary.json` a headless run wrote into `dir`.
pub fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json written");
    serde_json::from_str(&text).expect("summary.json is JSON")
}

/// `f` run on a pool of `threads` threads.
pub fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}
