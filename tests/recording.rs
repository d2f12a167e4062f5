//! Recordings written by the real binary, read back with rerun's own decoder: a complete file
//! (footer), one recording with its blueprint, the expected entities and frames, and the text
//! log of the run.

use std::path::Path;

use sphview::recording::inspect;

mod common;
use common::{headless, tmp};

#[test]
fn headless_1d_recording_decodes() {
    let dir = tmp("1d");
    let rrd = dir.join("aa.rrd");
    let out = headless(
        "cases/air-air.toml",
        &[
            "time.t_end=0.02",
            "output.frame_every_ms=0",
            "output.frame_every_steps=20",
        ],
        &dir,
        Some(&rrd),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let c = inspect(&rrd).expect("decodes");
    assert!(c.has_footer, "no footer: the recording was not closed");
    assert_eq!(c.recordings, 1);
    assert_eq!(c.blueprints, 1, "the blueprint travels with the file");
    // 200 steps at one frame per 20 steps: steps 1, 21, ..., 181, and the last one (200).
    let frames = c.steps("/fields/rho/plot/sph");
    assert!(
        (10..=12).contains(&frames),
        "{frames} frames of rho: {:?}",
        c.entities.keys().collect::<Vec<_>>()
    );
    for f in ["u", "p", "e"] {
        assert_eq!(c.steps(&format!("/fields/{f}/plot/sph")), frames, "{f}");
        assert_eq!(
            c.steps(&format!("/fields/{f}/plot/exact")),
            frames,
            "{f} exact"
        );
    }
    assert!(
        c.entities.keys().any(|k| k.starts_with("/metrics/l1")),
        "no L1 series"
    );
    assert!(
        c.log_lines.iter().any(|l| l.contains("finished")),
        "{:?}",
        c.log_lines
    );
    // summary.json says the recording came out whole, and where it ends.
    let rec = &common::summary(&dir)["recording"];
    assert_eq!(rec["status"], "complete", "{rec}");
    assert_eq!(rec["files"][0]["complete"], true);
    assert_eq!(rec["files"][0]["last_complete_frame"]["step"], 200);
    assert_eq!(
        rec["files"][0]["bytes"].as_u64(),
        Some(std::fs::metadata(&rrd).unwrap().len())
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn headless_2d_recording_decodes() {
    let dir = tmp("2d");
    let rrd = dir.join("ch.rrd");
    let out = headless(
        "cases/chamber-air-air.toml",
        &[
            "resolution.per_unit_length=10",
            "time.t_end=0.05",
            "output.frame_every_ms=0",
            // The recording is under test, not the comparison: no grid reference to compute.
            "reference.kind=none",
        ],
        &dir,
        Some(&rrd),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let c = inspect(&rrd).expect("decodes");
    assert!(c.has_footer);
    assert_eq!(c.blueprints, 1);
    let keys: Vec<&String> = c.entities.keys().collect();
    assert!(keys.iter().any(|k| k.starts_with("/plane/rho")), "{keys:?}");
    assert!(keys.iter().any(|k| k.starts_with("/axis/rho")), "{keys:?}");
    assert!(Path::new(&dir.join("profiles.csv")).exists());
    let _ = std::fs::remove_dir_all(&dir);
}
