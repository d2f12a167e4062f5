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
    headless_cmd(case, overrides, out, save)
        .output()
        .expect("sphview runs")
}

/// The command [`headless`] runs, to add to before running it.
pub fn headless_cmd(case: &str, overrides: &[&str], out: &Path, save: Option<&Path>) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_sphview"));
    cmd.args(["--headless", "--quiet", "--case", case]);
    for o in overrides {
        cmd.args(["--set", o]);
    }
    cmd.arg("--out").arg(out);
    if let Some(rrd) = save {
        cmd.arg("--save").arg(rrd);
    }
    cmd
}

/// The `summary.json` a headless run wrote into `dir`.
pub fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json written");
    serde_json::from_str(&text).expect("summary.json is JSON")
}

/// Waits until `path` holds at least `bytes` (a run under way has recorded that much).
pub fn wait_for_file(path: &Path, bytes: u64) {
    let start = std::time::Instant::now();
    while std::fs::metadata(path).map_or(0, |m| m.len()) < bytes {
        assert!(
            start.elapsed() < std::time::Duration::from_secs(60),
            "the run did not start recording"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Limits the files `cmd`'s process may write to `bytes` (set in the child before exec), with
/// SIGXFSZ ignored so that a write past the limit fails with EFBIG instead of killing it.
pub fn limit_file_size(cmd: &mut Command, bytes: u64) {
    use std::os::unix::process::CommandExt as _;
    // SAFETY: only async-signal-safe calls (signal, setrlimit) between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            let lim = libc::rlimit {
                rlim_cur: bytes as libc::rlim_t,
                rlim_max: bytes as libc::rlim_t,
            };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

/// xorshift64*: reproducible choices from a seed.
pub struct Rng(pub u64);
impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}
