//! Tests of the recorder: files are decoded back with Rerun's own decoder (enabled through the
//! SDK's dependencies) and, when available, checked with the real CLI (`rrd-verify`).

use std::collections::{BTreeMap, BTreeSet};
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};
use rerun::{Points2D, StoreKind};

use super::encode::{BOUNDARY_RGBA, PlotScale, colormap, colormap_all, rgba, sanitize};
use super::*;

// ---------------------------------------------------------------- helpers

/// A scratch directory, removed when the test passes (kept for inspection when it fails).
struct TmpDir(PathBuf);

impl std::ops::Deref for TmpDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TmpDir {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("test files kept in {}", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

fn tmp_dir(name: &str) -> TmpDir {
    let dir = std::env::temp_dir().join(format!("sphview-rec-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    TmpDir(dir)
}

fn info_1d(case: &str) -> RunInfo {
    RunInfo {
        app_id: "sphview".into(),
        case_name: case.into(),
        params_label: "alpha_rho=0.5 beta_rho=1".into(),
        dim: 1,
        has_exact: true,
        fields: vec!["rho".into(), "p".into(), "u".into()],
    }
}

fn info_2d() -> RunInfo {
    RunInfo {
        app_id: "sphview".into(),
        case_name: "blast2d".into(),
        params_label: "alpha_v=1".into(),
        dim: 2,
        has_exact: false,
        fields: vec!["rho".into(), "p".into()],
    }
}

fn frame_1d(step: u64, n: usize) -> ParticleFrame {
    let t = step as f64 * 1e-3;
    let x: Vec<f64> = (0..n).map(|i| -0.5 + (i as f64 + 0.5) / n as f64).collect();
    let rho: Vec<f64> = x.iter().map(|&x| if x < t { 1.0 } else { 0.125 }).collect();
    let p: Vec<f64> = x.iter().map(|&x| if x < t { 1.0 } else { 0.1 }).collect();
    let u: Vec<f64> = x.iter().map(|&x| 0.1 * x).collect();
    let boundary: Vec<bool> = (0..n).map(|i| i < 3 || i >= n - 3).collect();
    let phase: Vec<u8> = x.iter().map(|&x| u8::from(x > 0.0)).collect();
    let ex: Vec<f64> = (0..400).map(|i| -0.5 + i as f64 / 399.0).collect();
    let exact = ExactProfile {
        fields: vec![
            (
                "rho".into(),
                ex.iter()
                    .map(|&x| if x < t { 1.0 } else { 0.125 })
                    .collect(),
            ),
            (
                "p".into(),
                ex.iter().map(|&x| if x < t { 1.0 } else { 0.1 }).collect(),
            ),
            ("u".into(), ex.iter().map(|&x| 0.1 * x).collect()),
        ],
        x: ex,
    };
    ParticleFrame {
        step,
        t,
        x,
        y: None,
        fields: vec![("rho".into(), rho), ("p".into(), p), ("u".into(), u)],
        boundary,
        phase,
        exact: Some(exact),
        axis_profile: None,
    }
}

fn frame_2d(step: u64, side: usize) -> ParticleFrame {
    let n = side * side;
    let mut x = Vec::with_capacity(n);
    let mut y = Vec::with_capacity(n);
    for j in 0..side {
        for i in 0..side {
            x.push((i as f64 + 0.5) / side as f64 - 0.5);
            y.push((j as f64 + 0.5) / side as f64 - 0.5);
        }
    }
    let r0 = 0.1 + step as f64 * 0.01;
    let rho: Vec<f64> = x
        .iter()
        .zip(&y)
        .map(|(x, y)| {
            if (x * x + y * y).sqrt() < r0 {
                2.0
            } else {
                1.0
            }
        })
        .collect();
    let p: Vec<f64> = rho.iter().map(|r| r * 0.4).collect();
    let boundary: Vec<bool> = x.iter().map(|x| x.abs() > 0.48).collect();
    let ax: Vec<f64> = (0..side / 2)
        .map(|i| (i as f64 + 0.5) / side as f64)
        .collect();
    let axis_profile = ExactProfile {
        fields: vec![
            (
                "rho".into(),
                ax.iter().map(|&x| if x < r0 { 2.0 } else { 1.0 }).collect(),
            ),
            (
                "p".into(),
                ax.iter().map(|&x| if x < r0 { 0.8 } else { 0.4 }).collect(),
            ),
        ],
        x: ax,
    };
    ParticleFrame {
        step,
        t: step as f64 * 1e-3,
        x,
        y: Some(y),
        fields: vec![("rho".into(), rho), ("p".into(), p)],
        boundary,
        phase: vec![0; n],
        exact: None,
        axis_profile: Some(axis_profile),
    }
}

fn metrics(step: u64) -> Metrics {
    Metrics {
        step,
        t: step as f64 * 1e-3,
        dt: 1e-3,
        steps_per_s: 250.0,
        active_fraction: 0.5,
        active_particles: 5000,
        l1: vec![("rho".into(), 0.01), ("p".into(), 0.02)],
        drift: vec![("mass".into(), 1e-12), ("energy".into(), 1e-6)],
    }
}

fn save_opts(path: &Path, queue_frames: usize) -> RecorderOptions {
    RecorderOptions {
        sinks: vec![Sink::Save(path.to_path_buf())],
        queue_frames,
    }
}

/// Offers a frame, waiting (outside the recorder) until it is accepted: lets tests record
/// every frame without relying on timing. Each refused offer counts as a dropped frame.
fn push_all(rec: &Recorder, frame: ParticleFrame) {
    let deadline = Instant::now() + Duration::from_secs(60);
    while !rec.try_frame(frame.clone()) {
        assert!(Instant::now() < deadline, "writer stuck");
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[derive(Debug, Default)]
struct EntityStats {
    rows: usize,
    steps: BTreeSet<i64>,
    static_rows: usize,
}

#[derive(Debug, Default)]
struct Decoded {
    recordings: usize,
    blueprints: usize,
    activation: bool,
    has_footer: bool,
    entities: BTreeMap<String, EntityStats>,
    chunks: Vec<Chunk>,
    /// All strings found in the recording's property chunks (the recording name among them).
    property_strings: Vec<String>,
    /// All strings found in the blueprint (view names, origins, timeline).
    blueprint_strings: Vec<String>,
}

use super::inspect::strings_of;

fn decode(path: &Path) -> Decoded {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut it = DecoderApp::decode_lazy(BufReader::new(file));
    let mut out = Decoded::default();
    for msg in &mut it {
        match msg.expect("decode error") {
            LogMsg::SetStoreInfo(info) => match info.info.store_id.kind() {
                StoreKind::Recording => out.recordings += 1,
                StoreKind::Blueprint => out.blueprints += 1,
            },
            LogMsg::ArrowMsg(store_id, arrow) => {
                let chunk = Chunk::from_arrow_msg(&arrow).expect("chunk");
                if store_id.kind() != StoreKind::Recording {
                    strings_of(&chunk, &mut out.blueprint_strings);
                    continue;
                }
                let path = chunk.entity_path().to_string();
                if path.starts_with("/__properties") {
                    strings_of(&chunk, &mut out.property_strings);
                }
                let e = out.entities.entry(path).or_default();
                e.rows += chunk.num_rows();
                if chunk.is_static() {
                    e.static_rows += chunk.num_rows();
                }
                if let Some(col) = chunk.timelines().get(&"step".into()) {
                    e.steps.extend(col.times_raw().iter().copied());
                }
                out.chunks.push(chunk);
            }
            LogMsg::BlueprintActivationCommand(_) => out.activation = true,
        }
    }
    out.has_footer = !it.rrd_manifests().expect("manifests").is_empty();
    out
}

impl Decoded {
    fn steps(&self, entity: &str) -> usize {
        self.entities.get(entity).map_or(0, |e| e.steps.len())
    }

    /// Positions logged at `entity` for `step`.
    fn positions(&self, entity: &str, step: i64) -> Vec<[f32; 2]> {
        let comp = Points2D::descriptor_positions().component;
        for chunk in &self.chunks {
            if chunk.entity_path().to_string() != entity {
                continue;
            }
            let Some(col) = chunk.timelines().get(&"step".into()) else {
                continue;
            };
            for (row, s) in col.times_raw().iter().enumerate() {
                if *s == step
                    && let Some(batch) =
                        chunk.component_batch::<rerun::components::Position2D>(comp, row)
                {
                    return batch.unwrap().iter().map(|p| [p.x(), p.y()]).collect();
                }
            }
        }
        Vec::new()
    }
}

/// Checks `files` with the real Rerun CLI; returns false (after printing why) if it cannot run.
fn cli_verify(files: &[PathBuf]) -> bool {
    // CI lays shared/ beside the clone; a developer's checkout has it at /work/shared.
    let tool = [
        Path::new("../shared/tools/rrd-verify"),
        Path::new("/work/shared/tools/rrd-verify"),
    ]
    .into_iter()
    .find(|p| p.exists())
    .unwrap_or(Path::new("../shared/tools/rrd-verify"));
    if !tool.exists() {
        eprintln!("skipping CLI check: {} not found", tool.display());
        return false;
    }
    let out = std::process::Command::new(tool).args(files).output();
    match out {
        Ok(out) if out.status.code() == Some(3) => {
            eprintln!(
                "skipping CLI check: rrd-verify could not install rerun-sdk (no python/pip?)"
            );
            false
        }
        Ok(out) => {
            let text = format!(
                "{}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
            eprintln!("rrd-verify:\n{text}");
            assert!(out.status.success(), "rrd-verify failed:\n{text}");
            true
        }
        Err(e) => {
            eprintln!("skipping CLI check: cannot run rrd-verify: {e}");
            false
        }
    }
}

// ---------------------------------------------------------------- unit tests

#[test]
fn run_file_names() {
    let base = Path::new("/tmp/x/sod.rrd");
    assert_eq!(run_file_path(base, 1, "air-air"), base);
    assert_eq!(
        run_file_path(base, 2, "air-air"),
        Path::new("/tmp/x/sod-run2.rrd")
    );
    assert_eq!(
        run_file_path(Path::new("out"), 3, "x"),
        Path::new("out-run3")
    );
    // A case-named file takes the name of each run's case.
    let named = Path::new("runs/{case}-20250101-120000.rrd");
    assert_eq!(
        run_file_path(named, 1, "air-air"),
        Path::new("runs/air-air-20250101-120000.rrd")
    );
    assert_eq!(
        run_file_path(named, 3, "chamber air/air"),
        Path::new("runs/chamber_air_air-20250101-120000-run3.rrd")
    );
}

#[test]
fn small_helpers() {
    assert_eq!(
        percent_encode("rerun+http://127.0.0.1:9876/proxy"),
        "rerun%2Bhttp%3A%2F%2F127%2E0%2E0%2E1%3A9876%2Fproxy"
    );
    assert_eq!(sanitize("n - nsum"), "n_-_nsum");
    assert_eq!(sanitize("rho"), "rho");
    // Our packing is Rerun's.
    assert_eq!(rgba(1, 2, 3), rerun::Color::from_rgb(1, 2, 3).0.0);
    // Viridis ends: dark purple, yellow; NaN is flagged.
    assert_eq!(colormap(0.0, 0.0, 1.0), rgba(0x44, 0x01, 0x54));
    assert_eq!(colormap(1.0, 0.0, 1.0), rgba(0xfd, 0xe7, 0x25));
    assert_eq!(colormap(f64::NAN, 0.0, 1.0), rgba(255, 0, 255));
    let values = [0.3, -1.0, 2.5, f64::NAN, 1.7, 0.0];
    let boundary = [false, false, false, false, true, false];
    let all = colormap_all(&values, &boundary, -1.0, 2.5);
    for i in 0..values.len() {
        let want = if boundary[i] {
            BOUNDARY_RGBA
        } else {
            colormap(values[i], -1.0, 2.5)
        };
        assert_eq!(all[i], want, "value {i}");
    }
    assert_eq!(
        colormap_all(&[3.0], &[], 3.0, 3.0),
        vec![colormap(3.0, 3.0, 3.0)]
    );
    assert!(check_url("rerun+http://127.0.0.1:9876/proxy").is_ok());
    assert!(check_url("http://nowhere").is_err());
    assert!(!on_path("sphview-no-such-binary-xyz"));
    let msg = RecordingError::ViewerNotFound.to_string();
    assert!(msg.contains("pip install rerun-sdk==0.36.3"), "{msg}");
    assert!(
        msg.contains("cargo install rerun-cli --version 0.36.3"),
        "{msg}"
    );
}

#[test]
fn plot_scale_grows_only_when_left() {
    let s0 = PlotScale::updated(None, (0.0, 1.0), (0.0, 0.0)).unwrap();
    assert!(
        s0.v.0 < 0.0 && s0.v.1 > 0.0,
        "degenerate range widened: {s0:?}"
    );
    assert!(PlotScale::updated(Some(s0), (0.0, 1.0), (-0.1, 0.1)).is_none());
    let s1 = PlotScale::updated(Some(s0), (0.0, 1.0), (0.0, 3.0)).unwrap();
    assert!(s1.v.1 >= 3.0 && s1.v.1 > 3.5, "25% headroom: {s1:?}");
    assert!((s1.s() - 0.6 / (s1.v.1 - s1.v.0)).abs() < 1e-12);
    assert!(PlotScale::updated(Some(s1), (0.0, 1.0), (0.0, 3.2)).is_none());
}

#[test]
fn recorder_can_be_shared_between_threads() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<Recorder>();
}

#[test]
fn spawn_without_rerun_on_path_says_how_to_install() {
    let listening = std::net::TcpStream::connect_timeout(
        &([127, 0, 0, 1], DEFAULT_GRPC_PORT).into(),
        Duration::from_millis(200),
    )
    .is_ok();
    if on_path("rerun") || listening {
        eprintln!("skipped: a `rerun` is on PATH or a viewer listens on {DEFAULT_GRPC_PORT}");
        return;
    }
    let opts = RecorderOptions {
        sinks: vec![Sink::Spawn],
        queue_frames: 4,
    };
    let err = Recorder::start(&opts, &info_1d("x"))
        .err()
        .expect("must fail");
    assert!(matches!(err, RecordingError::ViewerNotFound), "{err}");
    assert!(err.to_string().contains("pip install rerun-sdk==0.36.3"));
}

#[test]
fn no_sinks_is_an_error() {
    let err = Recorder::start(&RecorderOptions::default(), &info_1d("x"))
        .err()
        .unwrap();
    assert!(matches!(err, RecordingError::NoSinks));
}

#[test]
fn unwritable_file_is_reported() {
    let dir = tmp_dir("unwritable");
    let blocker = dir.join("file");
    std::fs::write(&blocker, b"x").unwrap();
    // A path below a regular file cannot be created.
    let err = Recorder::start(&save_opts(&blocker.join("a.rrd"), 4), &info_1d("x"))
        .err()
        .expect("must fail");
    assert!(matches!(err, RecordingError::File { .. }), "{err}");
}

// ---------------------------------------------------------------- recordings

#[test]
fn save_1d_recording_decodes() {
    let dir = tmp_dir("save1d");
    let path = dir.join("sod.rrd");
    // The queue holds every frame: nothing may be dropped.
    let rec = Recorder::start(&save_opts(&path, 16), &info_1d("sod")).unwrap();
    const FRAMES: u64 = 6;
    for k in 0..FRAMES {
        let step = k * 10;
        assert!(rec.try_frame(frame_1d(step, 200)));
        rec.metrics(metrics(step));
        if k == 2 {
            rec.text(
                step,
                step as f64 * 1e-3,
                Level::Info,
                "alpha_rho: 0.5 -> 1".into(),
            );
        }
    }
    let summary = rec.finish().unwrap();
    assert_eq!(summary.files, vec![path.clone()]);
    assert_eq!(summary.runs, 1);
    assert_eq!(summary.frames_written, FRAMES);
    assert_eq!(summary.frames_dropped, 0);

    let d = decode(&path);
    assert!(d.has_footer, "no footer");
    assert_eq!(d.recordings, 1);
    assert!(d.blueprints >= 1, "no blueprint store");
    assert!(d.activation, "no blueprint activation");
    assert!(
        d.property_strings
            .iter()
            .any(|s| s == "sod [alpha_rho=0.5 beta_rho=1]"),
        "recording name missing: {:?}",
        d.property_strings
    );
    for origin in [
        "/fields/rho",
        "/fields/p",
        "/fields/u",
        "/metrics/l1",
        "/metrics/drift",
        "/metrics/perf/dt",
        "/metrics/perf/steps_per_s",
        "/log",
        "step",
    ] {
        assert!(
            d.blueprint_strings.iter().any(|s| s == origin),
            "blueprint lacks {origin}: {:?}",
            d.blueprint_strings
        );
    }
    for f in ["rho", "p", "u"] {
        assert_eq!(
            d.steps(&format!("/fields/{f}/plot/sph")),
            FRAMES as usize,
            "{f}"
        );
        assert_eq!(
            d.steps(&format!("/fields/{f}/plot/exact")),
            FRAMES as usize,
            "{f}"
        );
        assert!(
            d.entities.contains_key(&format!("/fields/{f}/plot")),
            "{f} transform"
        );
    }
    assert_eq!(d.steps("/metrics/l1/rho"), FRAMES as usize);
    assert_eq!(d.steps("/metrics/drift/energy"), FRAMES as usize);
    assert_eq!(d.steps("/metrics/perf/dt"), FRAMES as usize);
    assert!(
        d.entities["/log"].rows >= 3,
        "header, parameter change, end of run"
    );
    // The points are (x, rho) of the particles.
    let frame = frame_1d(30, 200);
    let pos = d.positions("/fields/rho/plot/sph", 30);
    assert_eq!(pos.len(), 200);
    for (i, p) in pos.iter().enumerate() {
        assert_eq!(p[0], frame.x[i] as f32);
        assert_eq!(p[1], frame.fields[0].1[i] as f32);
    }
    cli_verify(&[path]);
}

#[test]
fn save_2d_recording_decodes() {
    let dir = tmp_dir("save2d");
    let path = dir.join("blast.rrd");
    let rec = Recorder::start(&save_opts(&path, 4), &info_2d()).unwrap();
    const FRAMES: u64 = 4;
    for k in 0..FRAMES {
        push_all(&rec, frame_2d(k, 200)); // 40,000 particles in 4 x 4 tiles
        rec.metrics(Metrics {
            l1: vec![],
            ..metrics(k)
        });
    }
    let summary = rec.finish().unwrap();
    assert_eq!(summary.frames_written, FRAMES);
    let d = decode(&path);
    assert!(d.has_footer);
    assert!(d.blueprints >= 1 && d.activation);
    // Every tile at the first frame, with everything, then those the growing disc reaches.
    let logged = tiles_logged(&d);
    assert_eq!(logged[&0].len(), 16);
    let everything = tile_components(&["rho", "p"], true, true);
    assert!(logged[&0].values().all(|c| *c == everything), "{logged:?}");
    assert!((1..FRAMES as i64).all(|k| (1..16).contains(&logged[&k].len())));
    assert_eq!(d.entities["/particles/xy"].static_rows, 1, "y-flip");
    for f in ["rho", "p"] {
        assert_eq!(d.steps(&format!("/plane/{f}/xy/colorbar")), FRAMES as usize);
        assert_eq!(
            d.entities[&format!("/plane/{f}/xy")].static_rows,
            1,
            "y-flip"
        );
        assert_eq!(d.steps(&format!("/axis/{f}/plot/sph")), FRAMES as usize);
        for k in 0..FRAMES {
            let (shown, _) = plane_as_shown(&path, f, k as i64);
            assert_eq!(shown, plane_of(&frame_2d(k, 200), f), "{f} at step {k}");
        }
        // Each field's view maps its colours onto every tile.
        let mapped = d
            .blueprint_strings
            .iter()
            .filter(|s| **s == format!("sphview.field.{f}:colors"))
            .count();
        assert_eq!(mapped, 16, "{f}: one colour mapping a tile");
    }
    assert_no_points_under_plane(&d);
    assert!(!d.entities.contains_key("/metrics/l1/rho"));
    for origin in [
        "/plane/rho",
        "/plane/p",
        "/axis/rho",
        "/axis/p",
        "/metrics/drift",
        "/log",
    ] {
        assert!(
            d.blueprint_strings.iter().any(|s| s == origin),
            "blueprint lacks {origin}"
        );
    }
    assert!(
        !d.blueprint_strings.iter().any(|s| s == "/metrics/l1"),
        "no L1 view without an exact solution"
    );
    cli_verify(&[path]);
}

#[test]
fn full_queue_drops_and_never_blocks() {
    let dir = tmp_dir("drops");
    let path = dir.join("burst.rrd");
    let rec = Recorder::start(&save_opts(&path, 1), &info_2d()).unwrap();
    let frame = frame_2d(0, 150); // 22,500 particles: each takes the writer milliseconds
    let frames: Vec<ParticleFrame> = (0..50)
        .map(|k| ParticleFrame {
            step: k,
            ..frame.clone()
        })
        .collect();
    let t0 = Instant::now();
    let mut accepted = 0;
    let mut slowest = Duration::ZERO;
    for f in frames {
        let t = Instant::now();
        accepted += usize::from(rec.try_frame(f));
        rec.metrics(metrics(0));
        slowest = slowest.max(t.elapsed());
    }
    let burst = t0.elapsed();
    eprintln!("burst of 50: {burst:?}, slowest try_frame+metrics {slowest:?}, accepted {accepted}");
    assert!(burst < Duration::from_millis(500), "burst took {burst:?}");
    assert!(
        slowest < Duration::from_millis(100),
        "a call took {slowest:?}"
    );
    assert!(rec.frames_dropped() > 0, "nothing dropped");
    let summary = rec.finish().unwrap();
    assert_eq!(summary.frames_written + summary.frames_dropped, 50);
    assert_eq!(summary.frames_written, accepted as u64);
    assert!(summary.frames_dropped > 0);
    let d = decode(&path);
    assert!(d.has_footer);
    // The colour bar comes with every frame (the tiles only when they change).
    assert_eq!(
        d.steps("/plane/rho/xy/colorbar") as u64,
        summary.frames_written
    );
}

#[test]
fn next_run_writes_a_second_complete_recording() {
    let dir = tmp_dir("restart");
    let path = dir.join("case.rrd");
    let mut rec = Recorder::start(&save_opts(&path, 4), &info_1d("sod")).unwrap();
    for k in 0..3 {
        push_all(&rec, frame_1d(k, 100));
    }
    let mut info2 = info_1d("sod");
    info2.params_label = "alpha_rho=1 beta_rho=2".into();
    info2.fields = vec!["rho".into(), "u".into()];
    rec.next_run(&info2).unwrap();
    assert_eq!(rec.run_index(), 2);
    // The first file is complete as soon as next_run returns.
    let d1 = decode(&path);
    assert!(d1.has_footer, "first run not closed by next_run");
    assert_eq!(d1.steps("/fields/rho/plot/sph"), 3);
    for k in 0..4 {
        push_all(&rec, frame_1d(k, 100));
    }
    let summary = rec.finish().unwrap();
    let second = dir.join("case-run2.rrd");
    assert_eq!(summary.files, vec![path.clone(), second.clone()]);
    assert_eq!(summary.runs, 2);
    assert_eq!(summary.frames_written, 7);

    let d2 = decode(&second);
    assert!(d2.has_footer);
    assert_eq!(d2.recordings, 1);
    assert!(d2.blueprints >= 1 && d2.activation);
    assert_eq!(d2.steps("/fields/rho/plot/sph"), 4);
    assert_eq!(d2.steps("/fields/u/plot/sph"), 4);
    assert!(
        !d2.entities.contains_key("/fields/p/plot/sph"),
        "p not plotted in run 2"
    );
    assert!(
        d2.property_strings
            .iter()
            .any(|s| s == "sod [alpha_rho=1 beta_rho=2]"),
        "{:?}",
        d2.property_strings
    );
    cli_verify(&[path, second]);
}

/// The TUI's default file takes each run's case name: a run of another case after a restart
/// is not filed under the first case's name.
#[test]
fn a_case_named_file_follows_the_case_of_each_run() {
    let dir = tmp_dir("case-named");
    let base = dir.join(format!("{CASE_PLACEHOLDER}-stamp.rrd"));
    let mut rec = Recorder::start(&save_opts(&base, 4), &info_1d("air-air")).unwrap();
    push_all(&rec, frame_1d(0, 50));
    rec.next_run(&info_1d("chamber-air-air")).unwrap();
    push_all(&rec, frame_1d(0, 50));
    let summary = rec.finish().unwrap();
    assert_eq!(
        summary.files,
        vec![
            dir.join("air-air-stamp.rrd"),
            dir.join("chamber-air-air-stamp-run2.rrd")
        ]
    );
    for f in &summary.files {
        assert!(decode(f).has_footer, "{}", f.display());
    }
}

#[test]
fn dropped_recorder_still_writes_footer() {
    let dir = tmp_dir("dropped");
    let path = dir.join("early.rrd");
    {
        let rec = Recorder::start(&save_opts(&path, 4), &info_1d("sod")).unwrap();
        push_all(&rec, frame_1d(0, 50));
    }
    let d = decode(&path);
    assert!(d.has_footer);
    assert_eq!(d.steps("/fields/rho/plot/sph"), 1);
}

#[test]
fn bad_frames_are_skipped_with_a_warning() {
    let dir = tmp_dir("bad");
    let path = dir.join("bad.rrd");
    let rec = Recorder::start(&save_opts(&path, 4), &info_1d("sod")).unwrap();
    let mut f = frame_1d(0, 100);
    f.fields[1].1.pop(); // p is one short
    f.boundary.clear(); // fine: no boundary flags
    push_all(&rec, f);
    let s = rec.finish().unwrap();
    assert_eq!(s.frames_written, 1);
    let d = decode(&path);
    assert_eq!(d.steps("/fields/rho/plot/sph"), 1);
    assert_eq!(d.steps("/fields/p/plot/sph"), 0);
    assert!(d.entities["/log"].rows >= 3, "warning logged");
}

fn free_port() -> u16 {
    std::net::TcpListener::bind(("127.0.0.1", 0))
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[test]
fn web_sink_survives_restarts() {
    let dir = tmp_dir("web");
    let path = dir.join("web.rrd");
    let grpc_port = free_port();
    let opts = RecorderOptions {
        sinks: vec![
            Sink::Save(path.clone()),
            Sink::Web {
                web_port: 0,
                grpc_port,
            },
        ],
        queue_frames: 4,
    };
    let mut rec = Recorder::start(&opts, &info_1d("sod")).unwrap();
    let url = rec.web_url().expect("web url");
    eprintln!("web url: {url}");
    assert!(url.starts_with("http://127.0.0.1:"), "{url}");
    assert!(url.contains(&format!(
        "url=rerun%2Bhttp%3A%2F%2F127%2E0%2E0%2E1%3A{grpc_port}%2Fproxy"
    )));
    let web_port: u16 = url["http://127.0.0.1:".len()..]
        .split('?')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let reachable = |port: u16| {
        std::net::TcpStream::connect_timeout(&([127, 0, 0, 1], port).into(), Duration::from_secs(1))
            .is_ok()
    };
    push_all(&rec, frame_1d(0, 100));
    assert!(reachable(grpc_port) && reachable(web_port));
    // A second web sink while one runs is refused, and its port is reported as taken.
    let clash = Recorder::start(
        &RecorderOptions {
            sinks: vec![Sink::Web {
                web_port: 0,
                grpc_port,
            }],
            queue_frames: 1,
        },
        &info_1d("x"),
    )
    .err()
    .expect("port in use");
    assert!(matches!(clash, RecordingError::Port { .. }), "{clash}");

    rec.next_run(&info_1d("sod2")).unwrap();
    assert!(
        reachable(grpc_port) && reachable(web_port),
        "servers must survive restarts"
    );
    assert_eq!(rec.web_url().unwrap(), url);
    push_all(&rec, frame_1d(0, 100));
    let s = rec.finish().unwrap();
    assert_eq!(s.files.len(), 2);
    assert_eq!(s.frames_written, 2);
    assert!(decode(&s.files[1]).has_footer);
}

#[test]
fn connect_without_viewer_does_not_stall_the_file() {
    let dir = tmp_dir("connect");
    let path = dir.join("c.rrd");
    let port = free_port(); // nothing listens there
    let opts = RecorderOptions {
        sinks: vec![
            Sink::Save(path.clone()),
            Sink::Connect(format!("rerun+http://127.0.0.1:{port}/proxy")),
        ],
        queue_frames: 2,
    };
    let rec = Recorder::start(&opts, &info_2d()).unwrap();
    for k in 0..20 {
        push_all(&rec, frame_2d(k, 60));
        rec.metrics(metrics(k));
    }
    let t0 = Instant::now();
    let s = rec.finish().unwrap();
    eprintln!("finish took {:?}; sinks: {:#?}", t0.elapsed(), s.sinks);
    assert!(
        t0.elapsed() < Duration::from_secs(3),
        "finish waited for the absent viewer"
    );
    assert_eq!(s.frames_written, 20, "the file got every frame");
    assert_eq!(s.sinks.len(), 2);
    assert!(s.sinks[1].label.starts_with("connect"));
    assert!(s.sinks[1].finished);
    assert_eq!(
        s.sinks[1].frames_written, 0,
        "nothing is logged to an unconnected viewer"
    );
    let d = decode(&path);
    assert!(d.has_footer);
    assert_eq!(d.steps("/plane/rho/xy/colorbar"), 20);
    // Not silent: the viewer that was never reached is a failure, in the OS's words.
    let outcome = s.outcome();
    assert!(outcome.failed());
    assert!(
        outcome.errors[0].contains(&format!(
            "cannot connect: 127.0.0.1:{port}: Connection refused (os error 111)"
        )),
        "{:?}",
        outcome.errors
    );
    assert!(outcome.files[0].complete, "the file beside it is whole");
}

#[test]
fn connect_streams_to_a_listening_server() {
    // Our own web sink's gRPC server plays the viewer.
    let grpc_port = free_port();
    let server = Recorder::start(
        &RecorderOptions {
            sinks: vec![Sink::Web {
                web_port: 0,
                grpc_port,
            }],
            queue_frames: 4,
        },
        &info_1d("server"),
    )
    .unwrap();
    let client = Recorder::start(
        &RecorderOptions {
            sinks: vec![Sink::Connect(format!(
                "rerun+http://127.0.0.1:{grpc_port}/proxy"
            ))],
            queue_frames: 8,
        },
        &info_1d("client"),
    )
    .unwrap();
    // Give the client a moment to connect; frames offered before are dropped, not queued.
    let deadline = Instant::now() + Duration::from_secs(10);
    while client.frames_written() == 0 {
        assert!(Instant::now() < deadline, "client never connected");
        client.try_frame(frame_1d(0, 100));
        std::thread::sleep(Duration::from_millis(50));
    }
    let before = client.frames_written() + client.frames_dropped();
    for k in 1..=5 {
        assert!(client.try_frame(frame_1d(k, 100)));
        std::thread::sleep(Duration::from_millis(20));
    }
    let s = client.finish().unwrap();
    assert!(s.sinks[0].finished);
    assert_eq!(s.frames_written + s.frames_dropped, before + 5);
    assert!(s.frames_written >= 6, "{s:?}");
    assert!(!s.outcome().failed(), "{:?}", s.outcome());
    server.finish().unwrap();
}

/// The per-frame logging cost for 90,000 2D particles, measured in the writer thread (Arrow
/// building + `log` + `flush_async`, averaged over the frames), compared with the archetype
/// builder API on the same data. Prints the numbers; `--nocapture` to see them.
#[test]
fn cost_of_90k_points() {
    let dir = tmp_dir("bench");
    let frame = frame_2d(0, 300); // 90,000 particles
    for fields in [
        vec!["rho".to_owned()],
        vec!["rho".to_owned(), "p".to_owned()],
    ] {
        let path = dir.join(format!("bench{}.rrd", fields.len()));
        let info = RunInfo {
            fields: fields.clone(),
            ..info_2d()
        };
        const FRAMES: u64 = 60;
        let frames: Vec<ParticleFrame> = (0..FRAMES)
            .map(|k| ParticleFrame {
                step: k,
                ..frame.clone()
            })
            .collect();
        let rec = Recorder::start(&save_opts(&path, FRAMES as usize), &info).unwrap();
        let cpu0 = process_cpu_seconds();
        let t0 = Instant::now();
        for f in frames {
            assert!(rec.try_frame(f));
        }
        let offered = t0.elapsed();
        let s = rec.finish().unwrap();
        let wall = t0.elapsed();
        let cpu = process_cpu_seconds().zip(cpu0).map(|(a, b)| a - b);
        assert_eq!(s.frames_written, FRAMES);
        let size = std::fs::metadata(&path).unwrap().len();
        eprintln!(
            "90k points, fields {fields:?}: writer thread {:.2} ms/frame (Arrow + log + \
             flush_async); all threads {} ms CPU/frame (incl. batching, LZ4, file); wall {:.1} \
             ms/frame until the file was complete; {:.2} MB/frame on disk; offering all {FRAMES} \
             frames took {offered:?}",
            s.mean_frame_log_ms,
            cpu.map_or("?".to_owned(), |c| format!(
                "{:.1}",
                c * 1e3 / FRAMES as f64
            )),
            wall.as_secs_f64() * 1e3 / FRAMES as f64,
            size as f64 / FRAMES as f64 / 1e6
        );
        assert!(s.mean_frame_log_ms < 100.0);
    }

    // Builder API on the same data, into a memory sink, for comparison.
    let (mem, _storage) = rerun::RecordingStreamBuilder::new("bench")
        .memory()
        .unwrap();
    let y = frame.y.as_ref().unwrap();
    let rho = &frame.fields[0].1;
    let t0 = Instant::now();
    const N: u32 = 10;
    for k in 0..N {
        mem.set_time_sequence("step", i64::from(k));
        let pts = Points2D::new(frame.x.iter().zip(y).map(|(x, y)| [*x as f32, *y as f32]))
            .with_colors(
                rho.iter()
                    .map(|r| rerun::Color(rerun::datatypes::Rgba32(colormap(*r, 1.0, 2.0)))),
            )
            .with_radii([0.001f32]);
        mem.log("plane/rho/xy/particles", &pts).unwrap();
        mem.flush_async().unwrap();
    }
    eprintln!(
        "builder API, 90k points, 1 field: {:.2} ms/frame",
        t0.elapsed().as_secs_f64() * 1e3 / f64::from(N)
    );
}

/// User + system CPU time of this process (all threads), from /proc (Linux only).
fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let after = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = after.split_whitespace().collect();
    // Fields 14 and 15 of stat (utime, stime) are the 12th and 13th after the command name.
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0) // USER_HZ is 100 on Linux
}

/// Breakdown of the 90k-point cost (run with `--ignored --nocapture`).
#[test]
#[ignore]
fn cost_breakdown_90k() {
    use super::encode::Encoder;
    let frame = frame_2d(0, 300);
    let info = RunInfo {
        fields: vec!["rho".into()],
        ..info_2d()
    };
    let dir = tmp_dir("breakdown");
    let y = frame.y.as_ref().unwrap();
    let rho = &frame.fields[0].1;
    const N: u32 = 20;
    for sink in ["null", "memory", "file"] {
        let mk = |name: &str| -> rerun::RecordingStream {
            let b = rerun::RecordingStreamBuilder::new("bench");
            if sink == "null" {
                b.set_sinks(vec![Box::new(rerun::sink::CallbackSink::new(
                    |_msgs: &[rerun::log::LogMsg]| {},
                )) as Box<dyn rerun::sink::LogSink>])
                    .unwrap()
            } else if sink == "memory" {
                let (rec, storage) = b.memory().unwrap();
                std::mem::forget(storage);
                rec
            } else {
                b.save(dir.join(format!("{name}.rrd"))).unwrap()
            }
        };
        let rec = mk("enc");
        let mut enc = Encoder::new(&info);
        let t0 = Instant::now();
        for k in 0..N {
            let f = ParticleFrame {
                step: u64::from(k),
                ..frame.clone()
            };
            enc.log_frame(&rec, &f);
            rec.flush_async().unwrap();
        }
        let ours = t0.elapsed().as_secs_f64() * 1e3 / f64::from(N);
        // frame.clone() cost, to subtract
        let t0 = Instant::now();
        for k in 0..N {
            let f = ParticleFrame {
                step: u64::from(k),
                ..frame.clone()
            };
            std::hint::black_box(&f);
        }
        let clone = t0.elapsed().as_secs_f64() * 1e3 / f64::from(N);
        rec.flush_blocking().unwrap();
        drop(rec);

        let rec = mk("builder");
        let t0 = Instant::now();
        for k in 0..N {
            rec.set_time_sequence("step", i64::from(k));
            let pts = Points2D::new(frame.x.iter().zip(y).map(|(x, y)| [*x as f32, *y as f32]))
                .with_colors(
                    rho.iter()
                        .map(|r| rerun::Color(rerun::datatypes::Rgba32(colormap(*r, 1.0, 2.0)))),
                )
                .with_radii([0.001f32]);
            rec.log("plane/rho/xy/particles", &pts).unwrap();
            rec.flush_async().unwrap();
        }
        let builder = t0.elapsed().as_secs_f64() * 1e3 / f64::from(N);
        rec.flush_blocking().unwrap();
        drop(rec);

        // Arrow arrays alone (no logging).
        let t0 = Instant::now();
        for _ in 0..N {
            let mut flat = Vec::with_capacity(2 * rho.len());
            for (x, y) in frame.x.iter().zip(y) {
                flat.push(*x as f32);
                flat.push(*y as f32);
            }
            let a = super::encode::vec2_array(flat);
            let c: Vec<u32> = rho.iter().map(|r| colormap(*r, 1.0, 2.0)).collect();
            std::hint::black_box((a, c));
        }
        let arrays = t0.elapsed().as_secs_f64() * 1e3 / f64::from(N);
        eprintln!(
            "{sink}: encoder {ours:.2} ms (incl. clone {clone:.2}), builder {builder:.2} ms, arrays only {arrays:.2} ms"
        );
    }
}

// ---------------------------------------------------------------- the plane by tiles

/// The components logged on each tile entity (`/particles/xy/tile_i_j`) at each step.
fn tiles_logged(d: &Decoded) -> BTreeMap<i64, BTreeMap<String, BTreeSet<String>>> {
    let prefix = format!("/{}/", super::encode::PARTICLES);
    let mut out: BTreeMap<i64, BTreeMap<String, BTreeSet<String>>> = BTreeMap::new();
    for chunk in &d.chunks {
        let entity = chunk.entity_path().to_string();
        let Some(tile) = entity.strip_prefix(&prefix) else {
            continue;
        };
        let Some(col) = chunk.timelines().get(&"step".into()) else {
            continue;
        };
        for (row, step) in col.times_raw().iter().enumerate() {
            for descr in chunk.component_descriptors() {
                if let Some(Ok(_)) = chunk.component_batch_raw(descr.component, row) {
                    out.entry(*step)
                        .or_default()
                        .entry(tile.to_owned())
                        .or_default()
                        .insert(descr.component.to_string());
                }
            }
        }
    }
    out
}

/// The components of a tile: each of `fields`' colours and values, and the positions and the
/// radius if asked.
fn tile_components(fields: &[&str], positions: bool, radius: bool) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for f in fields {
        out.insert(super::encode::field_colors(f).to_string());
        out.insert(super::encode::field_values(f).to_string());
    }
    if positions {
        out.insert(Points2D::descriptor_positions().component.to_string());
    }
    if radius {
        out.insert(Points2D::descriptor_radii().component.to_string());
    }
    out
}

/// Nothing under `/plane` holds the particles: each field's view there has only its flip and
/// its colour bar, and takes the particles from the tiles every field shares.
fn assert_no_points_under_plane(d: &Decoded) {
    for entity in d.entities.keys() {
        if let Some(rest) = entity.strip_prefix("/plane/") {
            assert!(
                rest.ends_with("/xy")
                    || rest.ends_with("/xy/colorbar")
                    || rest.ends_with("/xy/colorbar_labels"),
                "{entity}"
            );
        }
    }
}

/// Every particle as field `field`'s view shows it at `step` by latest-at: `(x, y, value,
/// colour)` as bits, sorted; and the radii of all the tiles.
fn plane_as_shown(path: &Path, field: &str, step: i64) -> (Vec<[u32; 4]>, BTreeSet<u32>) {
    let prefix = format!("/{}", super::encode::PARTICLES);
    let tiles = latest_points(path, &prefix, field, step).unwrap();
    let mut points = Vec::new();
    let mut radii = BTreeSet::new();
    for (entity, t) in &tiles {
        if entity == &prefix {
            continue; // the flip
        }
        let n = t.positions.len();
        assert!(n > 0, "{entity} shows no points");
        assert_eq!(t.values.len(), n, "{entity}: values");
        assert_eq!(t.colors.len(), n, "{entity}: colours");
        assert_eq!(t.radii.len(), 1, "{entity}: one radius for all");
        radii.insert(t.radii[0].to_bits());
        for ((p, v), c) in t.positions.iter().zip(&t.values).zip(&t.colors) {
            points.push([p[0].to_bits(), p[1].to_bits(), v.to_bits(), *c]);
        }
    }
    points.sort_unstable();
    (points, radii)
}

/// Each particle of a frame as field `field`'s plane must show it, `(x, y, value, colour)`
/// as bits, in the frame's order.
fn points_of(frame: &ParticleFrame, field: &str) -> Vec<[u32; 4]> {
    let values = &frame.fields.iter().find(|(n, _)| n == field).unwrap().1;
    let (_, colors) = super::encode::plane_colors(values, &frame.boundary);
    let y = frame.y.as_ref().unwrap();
    (0..frame.x.len())
        .map(|i| {
            [
                (frame.x[i] as f32).to_bits(),
                (y[i] as f32).to_bits(),
                (values[i] as f32).to_bits(),
                colors[i],
            ]
        })
        .collect()
}

/// The same, sorted: what the viewer must show of it.
fn plane_of(frame: &ParticleFrame, field: &str) -> Vec<[u32; 4]> {
    let mut points = points_of(frame, field);
    points.sort_unstable();
    points
}

#[test]
fn tiling_holds_every_particle_once() {
    use super::tiles::Tiling;
    let frame = frame_2d(0, 150);
    let mut x = frame.x.clone();
    let y = frame.y.clone().unwrap();
    x[17] = f64::NAN;
    x[18] = f64::INFINITY;
    let t = Tiling::new(&x, &y);
    assert_eq!(t.n, x.len());
    // 150 spacings a side in tiles of 64: 3 x 3.
    assert_eq!(t.tiles.len(), 9);
    let mut seen = vec![0u32; x.len()];
    let mut names = BTreeSet::new();
    for (name, members) in &t.tiles {
        assert!(names.insert(name.clone()), "{name} twice");
        assert!(members.windows(2).all(|w| w[0] < w[1]));
        for &i in members {
            seen[i as usize] += 1;
        }
    }
    assert!(
        seen.iter().all(|&c| c == 1),
        "every particle in exactly one tile"
    );
    let again = Tiling::new(&x, &y);
    assert_eq!(again.tiles, t.tiles, "deterministic");
    // A degenerate plane (one point, all at one place) is one tile.
    assert_eq!(Tiling::new(&[0.5], &[0.5]).tiles.len(), 1);
    assert_eq!(Tiling::new(&[0.5; 10], &[0.5; 10]).tiles.len(), 1);
}

#[test]
fn only_changed_tiles_are_logged() {
    let dir = tmp_dir("tiles");
    let path = dir.join("tiles.rrd");
    let rec = Recorder::start(&save_opts(&path, 8), &info_2d()).unwrap();
    let first = frame_2d(0, 200); // 4 x 4 tiles
    push_all(&rec, first.clone());
    // The same particles again: nothing of the plane is logged.
    push_all(
        &rec,
        ParticleFrame {
            step: 1,
            ..first.clone()
        },
    );
    // One particle moves, and its rho changes within the colour range: one tile of rho (its
    // positions and values), one of p (its positions).
    let mut moved = ParticleFrame {
        step: 2,
        ..first.clone()
    };
    let centre = 200 * 100 + 100;
    moved.x[centre] += 1e-3;
    moved.fields[0].1[centre] = 1.5;
    push_all(&rec, moved.clone());
    rec.finish().unwrap();
    let d = decode(&path);
    let logged = tiles_logged(&d);
    assert_eq!(logged[&0].len(), 16, "every tile at the first frame");
    assert!(!logged.contains_key(&1), "nothing changed at step 1");
    // Only its tile, with its positions and rho's colours and values (1.5 is a new colour in
    // the unchanged range [1, 2]); p is as it was.
    let tiling = super::tiles::Tiling::new(&first.x, first.y.as_ref().unwrap());
    let (tile, _) = tiling
        .tiles
        .iter()
        .find(|(_, m)| m.contains(&(centre as u32)))
        .unwrap();
    let mut expected = tile_components(&["rho"], false, false);
    expected.insert(Points2D::descriptor_positions().component.to_string());
    assert_eq!(
        logged[&2],
        BTreeMap::from([(tile.clone(), expected)]),
        "one tile changed at step 2"
    );
    for f in ["rho", "p"] {
        assert_eq!(d.steps(&format!("/plane/{f}/xy/colorbar")), 3);
        let (shown, _) = plane_as_shown(&path, f, 2);
        assert_eq!(shown, plane_of(&moved, f), "{f} at step 2");
        let (shown, _) = plane_as_shown(&path, f, 1);
        assert_eq!(shown, plane_of(&first, f), "{f} at step 1");
    }
    cli_verify(&[path]);
}

/// Upper bound on the bytes a chunk of a tile takes: its components' raw bytes, a component
/// whose elements are all equal as LZ4 keeps a run (under one byte in 250, plus a few bytes),
/// and the chunk's own bytes (schema, row id and time columns, its row of the footer).
fn chunk_bound(parts: &[(usize, bool)]) -> f64 {
    // Measured here: 1.3 to 1.9 kB for a chunk of a few bytes of data (the colour bar's
    // labels, a tile's colours alone), and about 200 bytes of footer a chunk.
    const CHUNK_BYTES: f64 = 2_500.0;
    CHUNK_BYTES
        + parts
            .iter()
            .map(|&(raw, uniform)| {
                if uniform {
                    raw as f64 / 250.0 + 16.0
                } else {
                    raw as f64
                }
            })
            .sum::<f64>()
}

fn uniform<T: PartialEq>(v: &[T]) -> bool {
    v.windows(2).all(|w| w[0] == w[1])
}

/// The 2D chamber at 25 per unit to t = 0.2, recorded as a headless run records it (a frame
/// every `frame_every_steps` steps and the last). Read back, latest-at at the last frame shows
/// every particle of every plotted field once, where the solver left it, with its value and
/// colour; at each frame exactly the tiles with something new were logged (found here from the
/// frames themselves); and the file is no larger than what those tiles can take.
#[test]
fn chamber_recording_shows_the_end_state_and_logs_only_changes() {
    use super::encode::Encoder;
    use super::tiles::Tiling;
    use crate::frames::particle_frame;
    let sets: Vec<String> = [
        "resolution.per_unit_length=25",
        "time.t_end=0.2",
        "reference.kind=none",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let case = crate::case::Case::load(Path::new("cases/chamber-air-air.toml"), &sets).unwrap();
    let info = crate::frames::run_info(&case);
    let mut sim = crate::sph::AnySimulation::new(&case).unwrap();
    let every = case.output.frame_every_steps as u64;
    let mut frames = vec![particle_frame(&sim.snapshot(), None, case.dx())];
    while !sim.finished() {
        sim.step().unwrap();
        if sim.steps() % every == 0 || sim.finished() {
            frames.push(particle_frame(&sim.snapshot(), None, case.dx()));
        }
    }
    let end = sim.snapshot();
    let last = frames.last().unwrap();
    assert_eq!(last.step, end.step);
    assert!(frames.len() >= 8, "{} frames", frames.len());

    let dir = tmp_dir("chamber");
    let path = dir.join("chamber.rrd");
    let rec = Recorder::start(&save_opts(&path, 4), &info).unwrap();
    for f in &frames {
        push_all(&rec, f.clone());
    }
    let summary = rec.finish().unwrap();
    assert_eq!(summary.frames_written, frames.len() as u64);

    // What the viewer shows at the last frame is the solver's end state.
    assert_eq!(*last, particle_frame(&end, None, case.dx()));
    for f in &info.fields {
        let (shown, radii) = plane_as_shown(&path, f, last.step as i64);
        assert_eq!(shown.len(), end.len(), "{f}: every particle once");
        assert_eq!(shown, plane_of(last, f), "{f} at the last frame");
        assert_eq!(radii.len(), 1, "{f}: one radius over the tiles");
    }

    // At each frame, the tiles logged are those with something new since the frame before,
    // each once, with exactly what is new: its positions (once, whatever the fields), and each
    // field's colours and values.
    let d = decode(&path);
    assert_no_points_under_plane(&d);
    let logged = tiles_logged(&d);
    let tiling = Tiling::new(&frames[0].x, frames[0].y.as_ref().unwrap());
    let tiles = tiling.tiles.len();
    let names: Vec<String> = info.fields.iter().map(|f| sanitize(f)).collect();
    let positions = Points2D::descriptor_positions().component.to_string();
    let mut bound = 0.0;
    let mut before: Option<Vec<Vec<[u32; 4]>>> = None;
    for frame in &frames {
        let now: Vec<Vec<[u32; 4]>> = info.fields.iter().map(|f| points_of(frame, f)).collect();
        let mut expected: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        for (name, members) in &tiling.tiles {
            let m = members.len();
            let pick = |v: &[[u32; 4]], k: std::ops::Range<usize>| -> Vec<u32> {
                members
                    .iter()
                    .flat_map(|&i| v[i as usize][k.clone()].to_vec())
                    .collect()
            };
            let new = |f: usize, k: std::ops::Range<usize>| {
                before
                    .as_ref()
                    .is_none_or(|b| pick(&now[f], k.clone()) != pick(&b[f], k))
            };
            let mut components = BTreeSet::new();
            let mut parts = Vec::new();
            if new(0, 0..2) {
                components.insert(positions.clone());
                parts.push((8 * m, false));
            }
            if before.is_none() {
                components.insert(Points2D::descriptor_radii().component.to_string());
            }
            for (f, p) in names.iter().enumerate() {
                if new(f, 2..3) {
                    components.insert(super::encode::field_values(p).to_string());
                    parts.push((4 * m, uniform(&pick(&now[f], 2..3))));
                }
                if new(f, 3..4) {
                    components.insert(super::encode::field_colors(p).to_string());
                    parts.push((4 * m, uniform(&pick(&now[f], 3..4))));
                }
            }
            if !components.is_empty() {
                bound += chunk_bound(&parts);
                expected.insert(name.clone(), components);
            }
        }
        let got = logged
            .get(&(frame.step as i64))
            .cloned()
            .unwrap_or_default();
        assert_eq!(got, expected, "tiles logged at step {}", frame.step);
        if frame.step == frames[0].step {
            assert_eq!(got.len(), tiles, "the first frame logs every tile");
        }
        before = Some(now);
    }
    // Each tile's positions once a frame at most (one row of one entity, whatever the fields),
    // and the first frame's positions once in all: as many as there are particles.
    let mut rows: BTreeMap<(String, i64), usize> = BTreeMap::new();
    let mut first_positions = 0;
    for chunk in &d.chunks {
        let entity = chunk.entity_path().to_string();
        let Some(col) = chunk.timelines().get(&"step".into()) else {
            continue;
        };
        for (row, step) in col.times_raw().iter().enumerate() {
            let Some(Ok(batch)) =
                chunk.component_batch_raw(Points2D::descriptor_positions().component, row)
            else {
                continue;
            };
            if entity.starts_with("/particles/") {
                *rows.entry((entity.clone(), *step)).or_default() += 1;
                if *step == frames[0].step as i64 {
                    first_positions += batch.len();
                }
            }
        }
    }
    assert!(rows.values().all(|&r| r == 1), "{rows:?}");
    assert_eq!(
        first_positions,
        end.len(),
        "the first frame's positions, once"
    );
    // Besides the tiles: each frame's colour bars and axis plots, the run's header and log, and
    // the layout (measured below) (`frames::BYTES_PER_FRAME`, measured for the content of a frame beside its
    // particles, counts the same and more).
    bound += frames.len() as f64 * crate::frames::BYTES_PER_FRAME[1] + 50_000.0;

    // Today's bytes, for comparison: the same frames with every tile logged every time.
    let full = dir.join("full.rrd");
    {
        let stream = rerun::RecordingStreamBuilder::new("sphview")
            .save(&full)
            .unwrap();
        let mut enc = Encoder::new(&info);
        enc.log_every_tile();
        for f in &frames {
            enc.log_frame(&stream, f);
            // The same layout as the recording's, with its mapping of colours for each tile.
            if let Some(tiles) = enc.take_new_tiles() {
                let layout = super::blueprint::messages(&info, "sphview", &tiles).unwrap();
                stream.send_blueprint(layout.msgs, layout.activation);
            }
            stream.flush_async().unwrap();
        }
        stream.flush_blocking().unwrap();
    }
    // The layout alone (a view per field, each with a colour mapping for each tile).
    let layout_file = dir.join("layout.rrd");
    {
        let stream = rerun::RecordingStreamBuilder::new("sphview")
            .save(&layout_file)
            .unwrap();
        let names: Vec<String> = tiling.tiles.iter().map(|(n, _)| n.clone()).collect();
        let layout = super::blueprint::messages(&info, "sphview", &names).unwrap();
        stream.send_blueprint(layout.msgs, layout.activation);
        stream.flush_blocking().unwrap();
    }
    let layout_bytes = std::fs::metadata(&layout_file).unwrap().len() as f64;
    bound += layout_bytes;
    let bytes = std::fs::metadata(&path).unwrap().len() as f64;
    let full_bytes = std::fs::metadata(&full).unwrap().len() as f64;
    eprintln!(
        "chamber, 25 per unit, {} frames of {} particles, {tiles} tiles: {:.2} MB (bound {:.2} \
         MB, of which the layout {:.3} MB); every tile every frame: {:.2} MB ({:.2})",
        frames.len(),
        end.len(),
        bytes / 1e6,
        bound / 1e6,
        layout_bytes / 1e6,
        full_bytes / 1e6,
        bytes / full_bytes
    );
    assert!(bytes <= bound, "{bytes} bytes, bound {bound}");
    assert!(bytes < full_bytes);
    cli_verify(&[path]);
}
