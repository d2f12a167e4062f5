//! The soak: the solver thread driven through 200 restarts, with parameter edits and case
//! changes between them at random intervals, recording all the while, after a warm-up of 50
//! restarts. Not part of the suite (it takes about a minute); run it with
//!
//! ```sh
//! cargo test --release --test soak -- --ignored --nocapture
//! ```
//!
//! (`SPHVIEW_SOAK_RESTARTS`, `SPHVIEW_SOAK_WARMUP` for other counts, `SPHVIEW_SOAK_SEED` for
//! other intervals.) It fails unless resident memory in the middle and at the end stays within
//! 10 % of its size at the start (medians of five samples each, a sample every 10 restarts),
//! every command's log line arrives, every recording decodes complete (footer, one recording,
//! its blueprint), and no thread is left once the worker is finished but the two that the
//! Rerun SDK keeps for each layout of blueprint it was asked for (see `recording/blueprint.rs`).
//!
//! Resident memory is what the process holds: glibc's trim and mmap thresholds are fixed (by
//! default they rise to the largest block freed, and each of its arenas, up to 8 per core,
//! then keeps that much free on top) and `malloc_trim` runs before each sample. Without that,
//! samples jump between about 19 and 23 MB from one to the next here, with no trend over 800
//! restarts; with it they stay within a few percent.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use sphview::case::Case;
use sphview::recording::{RecorderOptions, Sink, inspect};
use sphview::worker::{self, Control, Report, WorkerHandle};

mod common;
use common::Rng;

fn env_or(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn median(v: &[u64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_unstable();
    v[v.len() / 2] as f64
}

fn rss_kb() -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap()
}

/// The names of this process's threads, sorted.
fn threads() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir("/proc/self/task")
        .unwrap()
        .flatten()
        .map(|t| {
            std::fs::read_to_string(t.path().join("comm"))
                .unwrap_or_default()
                .trim()
                .to_owned()
        })
        .collect();
    v.sort();
    v
}

/// Takes reports until one satisfies `want`; every log line seen is kept in `log`.
fn wait_for(
    w: &WorkerHandle,
    log: &mut Vec<String>,
    what: &str,
    mut want: impl FnMut(&Report) -> bool,
) {
    let end = Instant::now() + Duration::from_secs(30);
    loop {
        while let Some(r) = w.try_recv() {
            if let Report::Log(l) = &r {
                log.push(l.clone());
            }
            if want(&r) {
                return;
            }
        }
        assert!(Instant::now() < end, "lost: {what}; last lines {:?}", {
            let n = log.len().saturating_sub(5);
            &log[n..]
        });
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Lets the run step for a random while, taking its reports.
fn idle(w: &WorkerHandle, log: &mut Vec<String>, rng: &mut Rng) {
    let until = Instant::now() + Duration::from_millis(rng.below(120) as u64);
    while Instant::now() < until {
        while let Some(r) = w.try_recv() {
            if let Report::Log(l) = r {
                log.push(l);
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn load(path: &str, sets: &[&str]) -> Case {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Case::load(Path::new(path), &sets).unwrap()
}

#[test]
#[ignore = "a soak of minutes: cargo test --release --test soak -- --ignored --nocapture"]
fn soak_restarts_edits_and_case_changes_while_recording() {
    let restarts = env_or("SPHVIEW_SOAK_RESTARTS", 200).max(50) as usize;
    let warm_up = env_or("SPHVIEW_SOAK_WARMUP", 50) as usize;
    let seed = env_or("SPHVIEW_SOAK_SEED", 20);
    let mut rng = Rng(seed.max(1));
    let dir = common::tmp("soak");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // Long enough that most runs are cut short by the next command, short enough that some end.
    let cases = [
        load(
            "cases/air-air.toml",
            &["time.t_end=0.1", "output.frame_every_ms=20"],
        ),
        load("cases/liquid-gas.toml", &["output.frame_every_ms=20"]),
        load(
            "cases/chamber-air-air.toml",
            &[
                "resolution.per_unit_length=12",
                "reference.kind=none",
                "output.frame_every_ms=20",
            ],
        ),
    ];
    // glibc raises its trim and mmap thresholds to the largest block freed (up to 32 MB), and
    // each of its arenas (up to 8 per core, one per thread that needs one) then keeps that
    // much on top: resident memory jumps by several MB from one sample to the next whatever
    // the program holds. Fixed thresholds make it measure what the program holds.
    // SAFETY: mallopt before the worker's threads exist.
    unsafe {
        libc::mallopt(libc::M_TRIM_THRESHOLD, 128 * 1024);
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 * 1024);
    }
    // The rayon pool lives as long as the process: start it before counting threads.
    rayon::scope(|s| s.spawn(|_| {}));
    let threads_before = threads();

    let rrd = dir.join("soak.rrd");
    let opts = RecorderOptions {
        sinks: vec![Sink::Save(rrd.clone())],
        queue_frames: 4,
    };
    let w = worker::spawn(cases[0].clone(), Some(opts)).unwrap();
    let mut log = Vec::new();
    wait_for(&w, &mut log, "the first status", |r| {
        matches!(r, Report::Progress(_))
    });
    let (mut edits, mut case_changes) = (0, 0);
    let mut rss = Vec::new();
    let mut current = cases[0].clone();
    let t0 = Instant::now();
    let total = warm_up + restarts;
    for k in 1..=total {
        // Zero to two parameter edits, each confirmed by its log line.
        for _ in 0..rng.below(3) {
            let mut p = current.params();
            let old = p.alpha_rho;
            p.alpha_rho = ((old * 10.0).round() + 1.0 + rng.below(5) as f64) % 10.0 / 10.0;
            assert!(w.send(Control::SetParams(p)));
            let want = format!("alpha_rho {old} -> {}", p.alpha_rho);
            wait_for(
                &w,
                &mut log,
                &want,
                |r| matches!(r, Report::Log(l) if l.contains(&want)),
            );
            current.set_params(&p);
            edits += 1;
            idle(&w, &mut log, &mut rng);
        }
        // A restart: every tenth into the 1D tube at its own resolution (where memory is
        // measured), else a random case: a case change when it differs.
        let pick = if k % 10 == 0 { 0 } else { rng.below(3) };
        let mut next = cases[pick].clone();
        if pick == 0 {
            next.resolution.per_unit_length = 400;
        } else {
            next.resolution.per_unit_length += rng.below(3) as i64;
        }
        if next.name != current.name {
            case_changes += 1;
        }
        let want = format!("restarted {} with ", next.name);
        assert!(w.send(Control::Restart(Box::new(next.clone()), k as u64)));
        wait_for(
            &w,
            &mut log,
            &want,
            |r| matches!(r, Report::Log(l) if l.starts_with(&want)),
        );
        wait_for(
            &w,
            &mut log,
            "the new run's status",
            |r| matches!(r, Report::Progress(s) if s.run == k as u64),
        );
        current = next;
        if k % 10 == 0 && k >= warm_up {
            std::thread::sleep(Duration::from_millis(50));
            // What the process holds, not what the allocator keeps free for later.
            // SAFETY: malloc_trim only hands free heap pages back to the OS.
            unsafe { libc::malloc_trim(0) };
            rss.push((k, rss_kb()));
        }
        idle(&w, &mut log, &mut rng);
    }
    let summary = w.finish();
    let wall = t0.elapsed();
    let threads_after = threads();

    let restarted = log.iter().filter(|l| l.starts_with("restarted ")).count();
    let edited = log
        .iter()
        .filter(|l| l.contains("parameters from the next step"))
        .count();
    let files: Vec<PathBuf> = summary.recordings.clone();
    let mut complete = 0;
    for f in &files {
        let c = inspect(f).unwrap_or_else(|e| panic!("{e}"));
        if c.has_footer && c.recordings == 1 && c.blueprints == 1 {
            complete += 1;
        } else {
            eprintln!("incomplete: {} {c:?}", f.display());
        }
    }
    let cli = cli_verify(&[
        files[0].clone(),
        files[files.len() / 2].clone(),
        files[files.len() - 1].clone(),
    ]);
    let leftover: Vec<&String> = {
        let mut before = threads_before.clone();
        threads_after
            .iter()
            .filter(|t| match before.iter().position(|b| b == *t) {
                Some(i) => {
                    before.remove(i);
                    false
                }
                None => true,
            })
            .collect()
    };
    // The SDK keeps two threads for each layout of blueprint it made (one per distinct
    // dimension, exact reference and field list); anything more is a recording left running.
    let layouts: std::collections::BTreeSet<String> = cases
        .iter()
        .map(|c| {
            let i = sphview::frames::run_info(c);
            format!("{} {} {:?}", i.dim, i.has_exact, i.fields)
        })
        .collect();
    let mut kept: Vec<String> = ["ChunkBatcher::c", "RecordingStream"]
        .repeat(layouts.len())
        .into_iter()
        .map(str::to_owned)
        .collect();
    kept.sort();
    let kb: Vec<u64> = rss.iter().map(|(_, kb)| *kb).collect();
    let n = kb.len();
    let (start, middle, end) = (
        median(&kb[..5]),
        median(&kb[n / 2 - 2..n / 2 + 3]),
        median(&kb[n - 5..]),
    );
    let pct = |v: f64| (v / start - 1.0) * 100.0;
    eprintln!(
        "soak, seed {seed}: {total} restarts ({warm_up} of warm-up), {case_changes} case changes, {edits} parameter edits in {wall:.1?}"
    );
    eprintln!(
        "  log lines: {restarted} restarts, {edited} edits; frames {} recorded, {} dropped",
        summary.frames_written, summary.frames_dropped
    );
    eprintln!(
        "  RSS (median of 5 samples): start {:.1} MB, middle {:.1} MB ({:+.1} %), end {:.1} MB ({:+.1} %)",
        start / 1024.0,
        middle / 1024.0,
        pct(middle),
        end / 1024.0,
        pct(end)
    );
    let samples: Vec<String> = rss
        .iter()
        .map(|(k, kb)| format!("{k}: {:.1}", *kb as f64 / 1024.0))
        .collect();
    eprintln!("  RSS samples, restart: MB: {}", samples.join(", "));
    eprintln!(
        "  recordings: {} files, {complete} decoded complete{}",
        files.len(),
        if cli {
            "; rrd-verify passed on the first, middle and last"
        } else {
            ""
        }
    );
    eprintln!(
        "  threads: {} before, {} after finish; left: {leftover:?} (the SDK's, for {} layouts: {})",
        threads_before.len(),
        threads_after.len(),
        layouts.len(),
        kept.len()
    );

    assert_eq!(restarted, total, "a restart's log line is missing");
    assert_eq!(edited, edits, "an edit's log line is missing");
    assert_eq!(files.len(), total + 1, "one recording per run");
    assert_eq!(complete, files.len(), "every recording complete");
    let outcome = summary.recording.expect("an outcome");
    assert!(!outcome.failed(), "{:?}", outcome.errors);
    for (what, v) in [("middle", middle), ("end", end)] {
        assert!(
            pct(v).abs() <= 10.0,
            "RSS in the {what}: {:+.1} % of its size at the start",
            pct(v)
        );
    }
    let leftover: Vec<String> = leftover.into_iter().cloned().collect();
    assert_eq!(leftover, kept, "threads left behind");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Checks files with the real Rerun CLI (`shared/tools/rrd-verify`) when it can run.
fn cli_verify(files: &[PathBuf]) -> bool {
    let Some(tool) = [
        "../shared/tools/rrd-verify",
        "/work/shared/tools/rrd-verify",
    ]
    .into_iter()
    .map(Path::new)
    .find(|p| p.exists()) else {
        return false;
    };
    let out = std::process::Command::new(tool)
        .args(files)
        .output()
        .unwrap();
    if out.status.code() == Some(3) {
        return false; // could not install the CLI
    }
    assert!(
        out.status.success(),
        "rrd-verify: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    true
}
