//! Rerun recordings of sphview runs: the only module of the crate that imports `rerun`.
//!
//! It takes plain data (positions, per-particle fields, exact profiles, metrics, text) and
//! streams it to one or more Rerun sinks without ever making the solver wait:
//!
//! * The solver thread calls [`Recorder::try_frame`], [`Recorder::metrics`] and
//!   [`Recorder::text`]; each only does a `try_send` on a bounded queue and returns at once.
//!   A full queue drops the message and counts it ([`Recorder::frames_dropped`]).
//! * A dedicated writer thread owns the `RecordingStream`, turns each frame into Arrow arrays
//!   (built directly, no per-point builder objects) and logs it, then calls `flush_async` so
//!   small series (scalars, text) are never held back behind big point frames.
//! * Sinks that can never block (`Save` files and the in-process gRPC server behind `Web`) share
//!   one writer and one stream. Sinks that can block (`Connect`, `Spawn`: the gRPC client retries
//!   for ever and `log()` blocks once its queue fills when no viewer listens) each get their own
//!   writer, stream and queue, so a missing or slow viewer can never stall the `.rrd` file. Such
//!   a writer logs only while its client is connected (frames offered meanwhile count as
//!   dropped), so it never gets stuck in `log()`, and it closes an unconnected stream on a
//!   detached thread instead of sitting out the client's connection timeouts. Every writer
//!   receives every frame; the counters of the first writer (the non-blocking one when present)
//!   are the ones [`Recorder::frames_written`] / [`Recorder::frames_dropped`] report, and the
//!   [`RecordingSummary`] lists every writer.
//!
//! No sink fails silently. Files are written by a sink of our own (`rrdfile`, rerun's encoder
//! without the SDK's `FileSink`, which only logs a failed write through `re_log`): a failed
//! write, footer or sync is kept with the OS error and the last frame written whole, and the
//! file is cut back to that frame (a readable prefix). A `Connect` client that cannot connect
//! within [`CONNECT_GRACE`] (or by the end of the run), or whose connection is lost,
//! is an error too, with what the OS says of the address. The caller polls
//! [`Recorder::take_errors`] (never blocks) to show them as they happen, and
//! [`RecordingSummary::outcome`] says at the end whether the recording came out whole.
//!
//! Each run of the solver is its own recording ([`Recorder::next_run`] on restart), named
//! `"{case_name} [{params_label}]"`, sent with a blueprint. For a `Save(path)` sink the first
//! run is written to `path` and run *k* (k >= 2) to a new file beside it, `{stem}-run{k}.{ext}`:
//! every file is a complete, self-contained recording with its own footer and blueprint, the
//! earlier files are complete as soon as the restart happens, and opening any of them shows
//! that run's layout (two recordings of one application in a single file would share one
//! active blueprint). The web viewer and its gRPC server are started once and survive restarts;
//! each run appears there as a new recording.
//!
//! Entity layout (field names are sanitised to `[A-Za-z0-9_.-]`):
//!
//! | path | content |
//! | --- | --- |
//! | `fields/{f}/plot/sph` | 1D: `Points2D` at `(x, value)`, fluid by phase colour, boundary grey |
//! | `fields/{f}/plot/exact` | 1D: exact solution, `LineStrips2D` |
//! | `fields/{f}/plot` | `Transform3D` display scale `(1, -s)`: flips y up, fits values to x |
//! | `fields/{f}/plot/frame`, `.../ticks` | range box and labelled min/max/x ticks |
//! | `particles/xy/tile_{i}_{j}` | 2D: `Points2D` at `(x, y)` with a radius, and per field `f` its colours (viridis) `sphview.field.{f}:colors` and raw values `sphview.field.{f}:value`; one entity a tile, shared by every field's view |
//! | `plane/{f}/xy/colorbar`, `.../colorbar_labels` | 2D: colour bar with the range of the frame |
//! | `axis/{f}/plot/{sph,sph_line,exact}` | 2D: SPH (and exact) values along the +x semi-axis |
//! | `metrics/l1/{name}`, `metrics/drift/{name}` | `Scalars` series |
//! | `metrics/perf/steps_per_s`, `metrics/perf/dt` | `Scalars` series |
//! | `metrics/perf/active_fraction`, `metrics/perf/active_particles` | `Scalars`: the fluid particles that took work (`sph::activity`) |
//! | `log` | `TextLog` |
//!
//! Timelines: `step` (sequence) and `sim_time` (duration, seconds).
//!
//! Rerun's 2D views draw +y downwards and scale both axes alike, so a plot of `(x, value)` is
//! placed under an entity whose transform scales y by `-s`: values read upwards and fill a box
//! about 0.6 times as high as it is wide. The stored positions keep the raw values (hovering a
//! point shows them). `s` comes from the first frame's range (particles and exact solution) and
//! is changed, with 25% headroom, only at a frame whose values leave the current range, so the
//! plot does not jump from frame to frame.
//!
//! The 2D plane logs only what changed, and its positions once for every field. Its particles
//! are split into square tiles of about 64 x 64 particles by where they are at the first frame
//! (`tiles`); a particle stays in its tile for the whole run. At each frame a tile's positions,
//! radius and each field's colours and values are compared bit for bit with what was last logged
//! for it, and only the components that differ are logged, in one row (everything at the first
//! frame); Rerun's latest-at shows the other tiles as they were, which is what they still are.
//! Quiet particles keep their bits, so most of the plane is written once. The view of field `f`
//! (origin `plane/{f}`) takes in the tiles and, by a visualizer component mapping per tile in the
//! blueprint (unstable in Rerun 0.36), colours the points with `sphview.field.{f}:colors`; the
//! layout names the tiles, so a 2D run sends it with its first frame. The scalar series, the
//! colour bar and the axis plots come every frame.
//!
//! 2D colour maps use the frame's own min/max over fluid particles (non-finite values ignored,
//! drawn magenta) so every frame has full contrast; the colour bar beside the domain labels the
//! range of that frame. Boundary particles are grey.
//!
//! Measured here (2 cores, release build, 90,000 2D particles, one plotted field): about 2 ms per
//! frame in the writer thread (Arrow arrays, `log`, `flush_async`), 6 to 8 ms of CPU per frame
//! over all threads including the SDK's batching, LZ4 compression and file writing, and 0.55 MB
//! per frame on disk when every particle is logged; `try_frame` itself takes microseconds. See
//! the `cost_of_90k_points` test (its frames repeat the first, so after it only the colour bar
//! and the axis plots are written: about 0.03 MB a frame).

#![warn(missing_docs)]

mod blueprint;
mod inspect;
pub use inspect::{Contents, EntityContents, LatestPoints, inspect, latest_points};
mod encode;
mod rrdfile;
mod tiles;
pub use rrdfile::{FileReport, FrameRef};
mod writer;

#[cfg(test)]
mod tests;

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{self, RecvTimeoutError, SyncSender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use rerun::grpc_server::GrpcServerSink;

use writer::{Msg, Stats, Target, WriterConfig, WriterDone};

/// Length of the second, larger queue for metrics and text messages, per writer.
pub const SMALL_QUEUE: usize = 4096;

/// How long [`Recorder::finish`] and [`Recorder::next_run`] wait for a writer whose sink may
/// block (`Connect`, `Spawn`) before giving up on it (it is then left behind, detached).
pub const REMOTE_TIMEOUT: Duration = Duration::from_secs(10);

/// The same for the writer of files and the web viewer's server, which never wait on anyone:
/// time enough to drain a full queue of large frames onto a slow disk.
pub const LOCAL_TIMEOUT: Duration = Duration::from_secs(60);

/// How long a `Connect` client may stay unconnected before it is reported as an error (it goes
/// on trying; frames meanwhile are dropped).
pub const CONNECT_GRACE: Duration = Duration::from_secs(5);

/// Default gRPC port of Rerun viewers and servers.
pub const DEFAULT_GRPC_PORT: u16 = 9876;

/// Where a recording goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Sink {
    /// Write an `.rrd` file; a restart writes `{stem}-run{k}.{ext}` beside it. `{case}` in
    /// the file name stands for the name of the case each run is of ([`run_file_path`]).
    Save(PathBuf),
    /// Host the web viewer on `web_port` (0: any free port) and an in-process gRPC server on
    /// `grpc_port` (must be a free, non-zero port). Shares the writer of `Save` sinks. Never
    /// blocks when no browser is connected (the server keeps up to a quarter of the RAM of
    /// history and drops the oldest), but a connected browser that cannot keep up applies
    /// back-pressure: the shared writer then takes fewer frames (the file too; the solver never
    /// waits, and the drops are counted and logged at the end of the run).
    Web {
        /// HTTP port of the web viewer (0 picks a free port).
        web_port: u16,
        /// Port of the gRPC server the web viewer connects to.
        grpc_port: u16,
    },
    /// Stream to a running viewer or server, e.g. `rerun+http://127.0.0.1:9876/proxy`.
    /// Runs on its own writer and logs only while connected: if nothing listens, only this sink
    /// loses frames (the viewer shows the run from when it connected).
    Connect(String),
    /// Spawn a native viewer (`rerun` on PATH) on port 9876 (9877 if a `Web` sink uses 9876), or
    /// reuse one already listening there, and stream to it like `Connect`.
    Spawn,
}

/// How to record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecorderOptions {
    /// Every destination of the recording (at least one).
    pub sinks: Vec<Sink>,
    /// Length of the bounded frame queue of each writer (e.g. 4; 0 is treated as 1). A frame
    /// offered while the queue is full is dropped and counted.
    pub queue_frames: usize,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self {
            sinks: Vec::new(),
            queue_frames: 4,
        }
    }
}

/// Describes one run (one recording): each restart of the solver is its own recording.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunInfo {
    /// Rerun application id, e.g. `"sphview"`.
    pub app_id: String,
    /// Name of the case (shown in the recording name).
    pub case_name: String,
    /// Parameters of the run, e.g. `"alpha_rho=0.5 beta_rho=1 alpha_v=1"`.
    pub params_label: String,
    /// Spatial dimension, 1 or 2.
    pub dim: u8,
    /// Whether an exact reference exists (adds the L1 error view).
    pub has_exact: bool,
    /// Fields to plot, in order. Frame fields not listed here are not logged.
    pub fields: Vec<String>,
}

impl RunInfo {
    /// The recording name: `"{case_name} [{params_label}]"`.
    pub fn recording_name(&self) -> String {
        if self.params_label.is_empty() {
            self.case_name.clone()
        } else {
            format!("{} [{}]", self.case_name, self.params_label)
        }
    }
}

/// A profile sampled on a grid (the exact solution, or SPH values along an axis), with the
/// same field names as the frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ExactProfile {
    /// Sample positions.
    pub x: Vec<f64>,
    /// `(field name, values at x)`.
    pub fields: Vec<(String, Vec<f64>)>,
}

/// The particle state at one step.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ParticleFrame {
    /// Solver step.
    pub step: u64,
    /// Simulated time, seconds.
    pub t: f64,
    /// Particle x positions.
    pub x: Vec<f64>,
    /// Particle y positions, 2D only.
    pub y: Option<Vec<f64>>,
    /// `(field name, one value per particle)`, e.g. rho, n, u, v, p, e, n_minus_nsum.
    pub fields: Vec<(String, Vec<f64>)>,
    /// True for boundary particles (empty: none).
    pub boundary: Vec<bool>,
    /// Phase of each particle (empty: all 0).
    pub phase: Vec<u8>,
    /// Exact solution on a fine grid (1D with an exact reference).
    pub exact: Option<ExactProfile>,
    /// 2D: SPH values along the positive x semi-axis.
    pub axis_profile: Option<ExactProfile>,
}

/// Scalar diagnostics at one step.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Metrics {
    /// Solver step.
    pub step: u64,
    /// Simulated time, seconds.
    pub t: f64,
    /// Time step.
    pub dt: f64,
    /// Solver speed.
    pub steps_per_s: f64,
    /// Fraction of the fluid particles that took work (`sph::activity`).
    pub active_fraction: f64,
    /// How many fluid particles took work.
    pub active_particles: u64,
    /// `(field, L1 error against the exact solution)`.
    pub l1: Vec<(String, f64)>,
    /// `(quantity, relative drift)`: mass, momentum, energy.
    pub drift: Vec<(String, f64)>,
}

/// Severity of a [`Recorder::text`] message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Information, e.g. a parameter change.
    Info,
    /// Something suspicious.
    Warn,
    /// Something went wrong.
    Error,
}

/// Outcome of one writer (one group of sinks) over the whole session.
#[derive(Debug, Clone, PartialEq)]
pub struct SinkReport {
    /// Which sinks, e.g. `"file+web"` or `"connect rerun+http://127.0.0.1:9876/proxy"`.
    pub label: String,
    /// Frames logged.
    pub frames_written: u64,
    /// Frames dropped because the queue was full (or the writer had failed).
    pub frames_dropped: u64,
    /// Metrics and text messages dropped.
    pub messages_dropped: u64,
    /// Mean time the writer thread spent turning a frame into Arrow and logging it, ms.
    pub mean_frame_log_ms: f64,
    /// False if the writer did not finish within [`REMOTE_TIMEOUT`] (left detached).
    pub finished: bool,
    /// The last error the writer met, if any.
    pub error: Option<String>,
}

/// What [`Recorder::finish`] returns.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingSummary {
    /// Every `.rrd` file written, one per run and `Save` sink, in order.
    pub files: Vec<PathBuf>,
    /// Number of runs (recordings).
    pub runs: u32,
    /// Frames logged by the primary writer (all runs).
    pub frames_written: u64,
    /// Frames the primary writer dropped (all runs).
    pub frames_dropped: u64,
    /// Metrics and text messages the primary writer dropped.
    pub messages_dropped: u64,
    /// Mean per-frame logging cost of the primary writer, ms.
    pub mean_frame_log_ms: f64,
    /// One report per writer; the first is the primary.
    pub sinks: Vec<SinkReport>,
    /// Every `.rrd` file, complete or not, in order.
    pub file_reports: Vec<FileReport>,
    /// What failed that is not a file's own report (a viewer that could not be reached or went
    /// away, a new run's file that could not be created, a writer that did not finish).
    pub failures: Vec<SinkFailure>,
}

/// A sink's error, as the user reads it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SinkFailure {
    /// What happened, where, and what to do.
    pub message: String,
    /// The last frame the sink took whole before it.
    pub last_complete_frame: Option<FrameRef>,
}

/// Whether a recording came out whole.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum OutcomeStatus {
    /// Every file closed with its footer, every viewer reached.
    Complete,
    /// Something was lost: see the reason.
    Failed,
}

/// What `summary.json` says of a run's recording.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RecordingOutcome {
    /// Complete or failed.
    pub status: OutcomeStatus,
    /// The first failure.
    pub reason: Option<String>,
    /// The last frame the failed sink (file or viewer) took whole.
    pub last_complete_frame: Option<FrameRef>,
    /// Every failure, in order.
    pub errors: Vec<String>,
    /// Every file and what became of it.
    pub files: Vec<FileReport>,
    /// Frames logged by the primary writer.
    pub frames_written: u64,
    /// Frames it dropped (queue full, or viewer not connected).
    pub frames_dropped: u64,
}

impl RecordingOutcome {
    /// A recording whose sinks could not be opened at all.
    pub fn not_started(reason: String) -> RecordingOutcome {
        RecordingOutcome {
            status: OutcomeStatus::Failed,
            reason: Some(reason.clone()),
            last_complete_frame: None,
            errors: vec![reason],
            files: Vec::new(),
            frames_written: 0,
            frames_dropped: 0,
        }
    }

    /// True if something was lost.
    pub fn failed(&self) -> bool {
        self.status == OutcomeStatus::Failed
    }

    /// What to print at the end: one line per file written whole, then each error with what
    /// it left behind.
    pub fn lines(&self) -> (Vec<String>, Vec<String>) {
        let mut ok = Vec::new();
        for f in self.files.iter().filter(|f| f.complete) {
            ok.push(format!(
                "recording: {} ({} frames, {} dropped)",
                f.path.display(),
                self.frames_written,
                self.frames_dropped
            ));
        }
        let mut bad = Vec::new();
        for f in self.files.iter().filter(|f| !f.complete) {
            let what = f.error.as_deref().unwrap_or("not closed");
            let held = match f.last_complete_frame {
                Some(fr) => format!("frames up to step {} (t = {:.4e})", fr.step, fr.t),
                None => "no complete frame".to_owned(),
            };
            bad.push(format!(
                "recording FAILED: {what}\n  {} holds {held} and no footer: `rerun` opens it, \
                 `rerun rrd verify` reports it incomplete",
                f.path.display()
            ));
        }
        let file_errors: Vec<&str> = self
            .files
            .iter()
            .filter_map(|f| f.error.as_deref())
            .collect();
        for e in &self.errors {
            if !file_errors.iter().any(|fe| e.starts_with(fe)) {
                bad.push(format!("recording FAILED: {e}"));
            }
        }
        (ok, bad)
    }
}

impl RecordingSummary {
    /// The outcome for `summary.json` and the final messages.
    pub fn outcome(&self) -> RecordingOutcome {
        let mut failed: Vec<SinkFailure> = self
            .file_reports
            .iter()
            .filter_map(|f| {
                f.error.as_ref().map(|e| SinkFailure {
                    message: e.clone(),
                    last_complete_frame: f.last_complete_frame,
                })
            })
            .collect();
        failed.extend(self.failures.iter().cloned());
        let incomplete = self.file_reports.iter().any(|f| !f.complete);
        let first = failed.first();
        RecordingOutcome {
            status: if failed.is_empty() && !incomplete {
                OutcomeStatus::Complete
            } else {
                OutcomeStatus::Failed
            },
            reason: first
                .map(|f| f.message.clone())
                .or_else(|| incomplete.then(|| "a file was not closed".to_owned())),
            last_complete_frame: first.and_then(|f| f.last_complete_frame),
            errors: failed.iter().map(|f| f.message.clone()).collect(),
            files: self.file_reports.clone(),
            frames_written: self.frames_written,
            frames_dropped: self.frames_dropped,
        }
    }
}

/// Errors of the recorder.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// No sink was given.
    #[error("no recording sink given (use --save FILE.rrd, --web, --connect URL or --spawn)")]
    NoSinks,
    /// `--spawn` without a viewer executable.
    #[error(
        "--spawn needs the Rerun viewer `rerun` 0.36.3 on PATH, and none was found. Install it \
         with `pip install rerun-sdk==0.36.3` or `cargo install rerun-cli --version 0.36.3 \
         --locked`, or record with --save FILE.rrd / --web instead"
    )]
    ViewerNotFound,
    /// The viewer could not be started.
    #[error("could not spawn the Rerun viewer: {0}")]
    Spawn(String),
    /// A port is taken.
    #[error(
        "cannot use port {port} for the {what}: {reason} (pick another with {flag} PORT, or stop what listens there)"
    )]
    Port {
        /// What the port was for.
        what: &'static str,
        /// The port.
        port: u16,
        /// Why.
        reason: String,
        /// The command-line option that sets it.
        flag: &'static str,
    },
    /// The web viewer could not be started.
    #[error("could not start the web viewer: {0}")]
    WebViewer(String),
    /// Two `Web` sinks.
    #[error("only one web sink can be used at a time")]
    DuplicateWeb,
    /// A `Connect` URL was rejected.
    #[error(
        "invalid viewer URL {url:?}: {reason} (expected e.g. rerun+http://127.0.0.1:9876/proxy)"
    )]
    BadUrl {
        /// The URL given.
        url: String,
        /// Why.
        reason: String,
    },
    /// A recording file could not be created.
    #[error(
        "cannot write {path}: {reason} (record to a folder you can write to with --save FILE.rrd)"
    )]
    File {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The Rerun SDK refused to create a stream.
    #[error("rerun: {0}")]
    Rerun(String),
    /// A writer thread could not be started or died.
    #[error("recording writer {label}: {reason}")]
    Writer {
        /// Which writer.
        label: String,
        /// Why.
        reason: String,
    },
}

/// The web viewer and the gRPC server behind `Sink::Web`; live as long as the recorder.
struct WebServers {
    url: String,
    // Order of drop: the viewer page first, then the gRPC server (flushes, then stops).
    _viewer: Box<dyn std::any::Any + Send + Sync>,
    _grpc: Arc<GrpcServerSink>,
}

/// One writer thread and its queue.
struct WriterHandle {
    label: String,
    /// Its sinks may block (`Connect`, `Spawn`): waits on it are bounded by [`REMOTE_TIMEOUT`].
    may_block: bool,
    tx: SyncSender<Msg>,
    stats: Arc<Stats>,
    thread: Option<JoinHandle<()>>,
    /// Set once it failed to answer in time; it is then no longer waited for.
    abandoned: bool,
    error: Option<String>,
}

impl WriterHandle {
    fn timeout(&self) -> Duration {
        if self.may_block {
            REMOTE_TIMEOUT
        } else {
            LOCAL_TIMEOUT
        }
    }
}

/// Streams a run to Rerun from a thread of its own; see the [module docs](self).
pub struct Recorder {
    writers: Vec<WriterHandle>,
    queue_frames: usize,
    run: u32,
    files: Vec<PathBuf>,
    web: Option<WebServers>,
    /// The counters of writers already finished (for [`Recorder::close`]).
    closed: Vec<Arc<Stats>>,
}

impl Recorder {
    /// Opens every sink and starts the first recording described by `info`.
    ///
    /// Fails with a message saying what to do when a sink cannot be opened (no `rerun` for
    /// `Spawn`, a port in use, an unwritable file, a malformed URL).
    pub fn start(opts: &RecorderOptions, info: &RunInfo) -> Result<Recorder, RecordingError> {
        if opts.sinks.is_empty() {
            return Err(RecordingError::NoSinks);
        }
        let mut local: Vec<Target> = Vec::new();
        let mut local_label: Vec<String> = Vec::new();
        let mut remote: Vec<(String, String)> = Vec::new(); // (label, url)
        let mut web: Option<WebServers> = None;
        let web_grpc_port = opts.sinks.iter().find_map(|s| match s {
            Sink::Web { grpc_port, .. } => Some(*grpc_port),
            _ => None,
        });

        for sink in &opts.sinks {
            match sink {
                Sink::Save(path) => {
                    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                        std::fs::create_dir_all(dir).map_err(|e| RecordingError::File {
                            path: path.clone(),
                            reason: format!("cannot create its folder {}: {e}", dir.display()),
                        })?;
                    }
                    local.push(Target::File(path.clone()));
                    local_label.push(format!("file {}", path.display()));
                }
                Sink::Web {
                    web_port,
                    grpc_port,
                } => {
                    if web.is_some() {
                        return Err(RecordingError::DuplicateWeb);
                    }
                    let servers = start_web(*web_port, *grpc_port)?;
                    local.push(Target::Server(servers._grpc.clone()));
                    local_label.push(format!("web {}", servers.url));
                    web = Some(servers);
                }
                Sink::Connect(url) => {
                    check_url(url)?;
                    remote.push((format!("connect {url}"), url.clone()));
                }
                Sink::Spawn => {
                    let port = if web_grpc_port == Some(DEFAULT_GRPC_PORT) {
                        DEFAULT_GRPC_PORT + 1
                    } else {
                        DEFAULT_GRPC_PORT
                    };
                    let url = spawn_viewer(port)?;
                    remote.push((format!("spawn {url}"), url));
                }
            }
        }

        let queue_frames = opts.queue_frames.max(1);
        let info = Arc::new(info.clone());
        let mut configs = Vec::new();
        if !local.is_empty() {
            configs.push(WriterConfig {
                label: local_label.join(" + "),
                targets: local,
                may_block: false,
            });
        }
        for (label, url) in remote {
            configs.push(WriterConfig {
                label,
                targets: vec![Target::Grpc(url)],
                may_block: true,
            });
        }

        let mut rec = Recorder {
            writers: Vec::new(),
            queue_frames,
            run: 1,
            files: Vec::new(),
            web,
            closed: Vec::new(),
        };
        for cfg in configs {
            let label = cfg.label.clone();
            let may_block = cfg.may_block;
            let stats = Arc::new(Stats::default());
            let (tx, rx) = mpsc::sync_channel(queue_frames + SMALL_QUEUE + 4);
            let (ready_tx, ready_rx) = mpsc::sync_channel(1);
            let thread_stats = stats.clone();
            let thread_info = info.clone();
            let thread = std::thread::Builder::new()
                .name("sphview-rerun-writer".to_owned())
                .spawn(move || writer::run(cfg, rx, thread_stats, thread_info, ready_tx))
                .map_err(|e| RecordingError::Writer {
                    label: label.clone(),
                    reason: format!("cannot start thread: {e}"),
                })?;
            let handle = WriterHandle {
                label: label.clone(),
                may_block,
                tx,
                stats,
                thread: Some(thread),
                abandoned: false,
                error: None,
            };
            let timeout = handle.timeout();
            rec.writers.push(handle);
            match ready_rx.recv_timeout(timeout) {
                Ok(Ok(files)) => rec.files.extend(files),
                Ok(Err(err)) => return Err(err), // `rec` drops: the writers started so far finish.
                Err(_) => {
                    return Err(RecordingError::Writer {
                        label,
                        reason: "did not start in time".to_owned(),
                    });
                }
            }
        }
        Ok(rec)
    }

    /// Offers a frame; never blocks. Returns false if the (primary) queue was full and the frame
    /// was dropped (counted in [`Self::frames_dropped`]).
    pub fn try_frame(&self, frame: ParticleFrame) -> bool {
        let frame = Arc::new(frame);
        let mut accepted = None;
        for w in &self.writers {
            let ok = w
                .stats
                .offer(&w.tx, Msg::Frame(frame.clone()), self.queue_frames, true);
            accepted.get_or_insert(ok);
        }
        accepted.unwrap_or(false)
    }

    /// Offers metrics; never blocks (a separate, larger queue; dropped and counted if full).
    pub fn metrics(&self, m: Metrics) {
        let m = Arc::new(m);
        for w in &self.writers {
            w.stats
                .offer(&w.tx, Msg::Metrics(m.clone()), SMALL_QUEUE, false);
        }
    }

    /// Logs a text message at `step`/`t` (e.g. a parameter change, at the step it took effect);
    /// never blocks.
    pub fn text(&self, step: u64, t: f64, level: Level, msg: String) {
        let text = Arc::new(writer::TextMsg {
            step,
            t,
            level,
            msg,
        });
        for w in &self.writers {
            w.stats
                .offer(&w.tx, Msg::Text(text.clone()), SMALL_QUEUE, false);
        }
    }

    /// Frames logged so far by the primary writer (all runs).
    pub fn frames_written(&self) -> u64 {
        self.writers
            .first()
            .map_or(0, |w| w.stats.frames_written.load(Ordering::Relaxed))
    }

    /// Frames dropped so far by the primary writer (all runs).
    pub fn frames_dropped(&self) -> u64 {
        self.writers
            .first()
            .map_or(0, |w| w.stats.frames_dropped.load(Ordering::Relaxed))
    }

    /// For `Sink::Web`: the URL to open, e.g.
    /// `http://127.0.0.1:9090?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy`.
    pub fn web_url(&self) -> Option<String> {
        self.web.as_ref().map(|w| w.url.clone())
    }

    /// The `.rrd` files written so far (including the current run's).
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// The current run, starting at 1.
    pub fn run_index(&self) -> u32 {
        self.run
    }

    /// Finishes the current recording (its files are complete when this returns) and starts a
    /// new one described by `info` on the same sinks; see the [module docs](self) for file names.
    /// Frames offered before this call belong to the old recording.
    pub fn next_run(&mut self, info: &RunInfo) -> Result<(), RecordingError> {
        self.run += 1;
        let run = self.run;
        let info = Arc::new(info.clone());
        let mut waits = Vec::new();
        for (i, w) in self.writers.iter().enumerate() {
            if w.abandoned {
                continue;
            }
            let (done_tx, done_rx) = mpsc::sync_channel(1);
            // The channel keeps 4 slots beyond the gated frame and message slots for these.
            if w.tx
                .try_send(Msg::NextRun {
                    info: info.clone(),
                    run,
                    done: done_tx,
                })
                .is_ok()
            {
                waits.push((i, done_rx));
            }
        }
        let mut first_err = None;
        for (i, rx) in waits {
            let w = &mut self.writers[i];
            match rx.recv_timeout(w.timeout()) {
                Ok(Ok(files)) => self.files.extend(files),
                Ok(Err(err)) => {
                    w.error.get_or_insert_with(|| err.to_string());
                    if i == 0 {
                        first_err.get_or_insert(err);
                    }
                }
                Err(_) => {
                    let reason = format!(
                        "did not finish the previous run within {} s; left detached",
                        w.timeout().as_secs()
                    );
                    w.abandoned = true;
                    w.stats
                        .record_failure(format!("recording writer {}: {reason}", w.label));
                    w.error.get_or_insert_with(|| reason.clone());
                    if i == 0 {
                        first_err.get_or_insert(RecordingError::Writer {
                            label: w.label.clone(),
                            reason,
                        });
                    }
                }
            }
        }
        match first_err {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Errors of the sinks not yet asked for, one line each saying what failed, where and what
    /// to do (a file that could not be written, a viewer that cannot be reached or went away).
    /// Never blocks; the solver goes on whatever they say.
    pub fn take_errors(&self) -> Vec<String> {
        self.writers
            .iter()
            .flat_map(|w| w.stats.take_new_errors())
            .collect()
    }

    /// The sinks' problem now, if any (the newest of the writers' current errors).
    pub fn error(&self) -> Option<String> {
        self.writers.iter().find_map(|w| w.stats.current_error())
    }

    /// Drains the queues, flushes, and closes every stream so each `.rrd` gets its footer; then
    /// stops the web viewer and gRPC server. Blocks until the files are complete (a writer is
    /// given up after [`REMOTE_TIMEOUT`] or [`LOCAL_TIMEOUT`]). What went wrong is in the
    /// summary ([`RecordingSummary::outcome`]).
    pub fn finish(mut self) -> Result<RecordingSummary, RecordingError> {
        let summary = self.close();
        self.web = None;
        summary
    }

    /// [`Recorder::finish`] without stopping the web viewer: the files are complete when this
    /// returns, the viewer keeps what it was sent until the recorder is dropped. Later frames
    /// are dropped; a second call returns an empty summary.
    pub fn close(&mut self) -> Result<RecordingSummary, RecordingError> {
        let reports = self.finish_writers();
        let primary = reports.first().cloned().ok_or(RecordingError::NoSinks)?;
        let mut file_reports = Vec::new();
        let mut failures = Vec::new();
        for stats in self.closed.drain(..) {
            file_reports.extend(stats.file_reports());
            failures.extend(stats.failures());
        }
        // Files a writer left open (it did not finish in time) are incomplete.
        for f in &self.files {
            if !file_reports.iter().any(|r| &r.path == f) {
                file_reports.push(FileReport {
                    path: f.clone(),
                    complete: false,
                    error: Some(format!(
                        "{} was not closed: its writer did not finish in time",
                        f.display()
                    )),
                    last_complete_frame: None,
                    bytes: std::fs::metadata(f).map_or(0, |m| m.len()),
                });
            }
        }
        Ok(RecordingSummary {
            files: std::mem::take(&mut self.files),
            runs: self.run,
            frames_written: primary.frames_written,
            frames_dropped: primary.frames_dropped,
            messages_dropped: primary.messages_dropped,
            mean_frame_log_ms: primary.mean_frame_log_ms,
            sinks: reports,
            file_reports,
            failures,
        })
    }

    fn finish_writers(&mut self) -> Vec<SinkReport> {
        let mut waits = Vec::new();
        for (i, w) in self.writers.iter().enumerate() {
            if w.abandoned {
                continue;
            }
            let (done_tx, done_rx) = mpsc::sync_channel::<WriterDone>(1);
            if w.tx.try_send(Msg::Finish { done: done_tx }).is_ok() {
                waits.push((i, done_rx));
            }
        }
        let mut finished = vec![false; self.writers.len()];
        for (i, rx) in waits {
            let w = &mut self.writers[i];
            match rx.recv_timeout(w.timeout()) {
                Ok(WriterDone) => {
                    finished[i] = true;
                    if let Some(t) = w.thread.take() {
                        let _ = t.join();
                    }
                }
                Err(RecvTimeoutError::Timeout) => {
                    let reason = format!(
                        "did not finish within {} s; left detached",
                        w.timeout().as_secs()
                    );
                    w.abandoned = true;
                    w.stats
                        .record_failure(format!("recording writer {}: {reason}", w.label));
                    w.error.get_or_insert(reason);
                }
                Err(RecvTimeoutError::Disconnected) => {
                    // The thread ended without answering: it panicked or had already stopped.
                    if let Some(t) = w.thread.take()
                        && t.join().is_err()
                    {
                        let reason = "writer thread panicked".to_owned();
                        w.stats
                            .record_failure(format!("recording writer {}: {reason}", w.label));
                        w.error = Some(reason);
                    }
                    finished[i] = w.error.is_none();
                }
            }
        }
        let reports = self
            .writers
            .iter()
            .zip(finished)
            .map(|(w, finished)| {
                let error = w.error.clone().or_else(|| {
                    w.stats
                        .file_reports()
                        .into_iter()
                        .find_map(|f| f.error)
                        .or_else(|| w.stats.failures().first().map(|f| f.message.clone()))
                });
                w.stats.report(&w.label, finished, error)
            })
            .collect();
        // Dropping the senders lets abandoned writers end on their own if they ever unblock.
        self.closed.extend(self.writers.drain(..).map(|w| w.stats));
        reports
    }
}

impl Drop for Recorder {
    /// A recorder dropped without [`Recorder::finish`] (early return, panic unwinding) still
    /// closes its recordings so the files get their footers.
    fn drop(&mut self) {
        if !self.writers.is_empty() {
            let _ = self.finish_writers();
        }
    }
}

/// What [`run_file_path`] replaces in a `Save` file name with the run's case name.
pub const CASE_PLACEHOLDER: &str = "{case}";

/// Path of the file of run `run` of case `case_name` for a `Save(base)` sink: `base` for run
/// 1, else `{stem}-run{run}.{ext}` beside it; [`CASE_PLACEHOLDER`] in the file name becomes
/// the case's name (characters outside `[A-Za-z0-9_.-]` as `_`), so that each run's file
/// names the case it ran.
pub fn run_file_path(base: &Path, run: u32, case_name: &str) -> PathBuf {
    let name = base
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let base = &if name.contains(CASE_PLACEHOLDER) {
        let safe: String = case_name
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || "_.-".contains(c) {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        base.with_file_name(name.replace(CASE_PLACEHOLDER, &safe))
    } else {
        base.to_path_buf()
    };
    if run <= 1 {
        return base.to_path_buf();
    }
    let stem = base
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "recording".to_owned());
    let name = match base.extension() {
        Some(ext) => format!("{stem}-run{run}.{}", ext.to_string_lossy()),
        None => format!("{stem}-run{run}"),
    };
    base.with_file_name(name)
}

const GRPC_WHAT: &str = "gRPC server of the web viewer";
const GRPC_FLAG: &str = "--grpc-port";

fn port_free(what: &'static str, flag: &'static str, port: u16) -> Result<(), RecordingError> {
    match TcpListener::bind(("0.0.0.0", port)) {
        Ok(listener) => {
            drop(listener);
            Ok(())
        }
        Err(e) => Err(RecordingError::Port {
            what,
            port,
            reason: e.to_string(),
            flag,
        }),
    }
}

fn start_web(web_port: u16, grpc_port: u16) -> Result<WebServers, RecordingError> {
    if grpc_port == 0 {
        return Err(RecordingError::Port {
            what: GRPC_WHAT,
            port: 0,
            reason: "a fixed port is needed so the web viewer can find it".to_owned(),
            flag: GRPC_FLAG,
        });
    }
    port_free(GRPC_WHAT, GRPC_FLAG, grpc_port)?;
    if web_port != 0 {
        port_free("web viewer", "--web-port", web_port)?;
    }
    let grpc = GrpcServerSink::new(
        "0.0.0.0",
        grpc_port,
        rerun::ServerOptions {
            memory_limit: rerun::MemoryLimit::from_fraction_of_total(0.25),
            ..Default::default()
        },
    )
    .map_err(|e| RecordingError::Port {
        what: GRPC_WHAT,
        port: grpc_port,
        reason: e.to_string(),
        flag: GRPC_FLAG,
    })?;
    // The server binds on its own thread: wait until it accepts connections, so a failure shows
    // here and the URL handed out works at once.
    let deadline = Instant::now() + Duration::from_secs(5);
    while std::net::TcpStream::connect_timeout(
        &([127, 0, 0, 1], grpc_port).into(),
        Duration::from_millis(200),
    )
    .is_err()
    {
        if Instant::now() > deadline {
            return Err(RecordingError::Port {
                what: GRPC_WHAT,
                port: grpc_port,
                reason: "the server did not start listening".to_owned(),
                flag: GRPC_FLAG,
            });
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let grpc_url = format!("rerun+http://127.0.0.1:{grpc_port}/proxy");
    let viewer = rerun::serve_web_viewer(rerun::web_viewer::WebViewerConfig {
        bind_ip: "0.0.0.0".to_owned(),
        web_port: web_port.into(),
        connect_to: vec![grpc_url.clone()],
        open_browser: false,
        ..Default::default()
    })
    .map_err(|e| RecordingError::WebViewer(e.to_string()))?;
    let url = format!("{}?url={}", viewer.server_url(), percent_encode(&grpc_url));
    Ok(WebServers {
        url,
        _viewer: Box::new(viewer),
        _grpc: Arc::new(grpc),
    })
}

/// Percent-encodes everything but ASCII letters and digits (what the web viewer expects in
/// its `url=` query parameter).
fn percent_encode(s: &str) -> String {
    let mut out = String::with_capacity(s.len() * 3);
    for b in s.bytes() {
        if b.is_ascii_alphanumeric() {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

fn check_url(url: &str) -> Result<(), RecordingError> {
    parse_proxy_url(url).map(|_| ())
}

/// Parses a `rerun+http://host:port/proxy` URL.
fn parse_proxy_url(url: &str) -> Result<rerun::external::re_uri::ProxyUri, RecordingError> {
    use rerun::external::re_uri::RedapUri;
    match url.parse::<RedapUri>() {
        Ok(RedapUri::Proxy(uri)) => Ok(uri),
        Ok(_) => Err(RecordingError::BadUrl {
            url: url.to_owned(),
            reason: "not a proxy endpoint (the path must be /proxy)".to_owned(),
        }),
        Err(e) => Err(RecordingError::BadUrl {
            url: url.to_owned(),
            reason: e.to_string(),
        }),
    }
}

/// True if an executable named `name` is on PATH.
fn on_path(name: &str) -> bool {
    let Some(path) = std::env::var_os("PATH") else {
        return false;
    };
    std::env::split_paths(&path).any(|dir| {
        let candidate = dir.join(name);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt as _;
            candidate
                .metadata()
                .is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        }
        #[cfg(not(unix))]
        {
            candidate.is_file() || candidate.with_extension("exe").is_file()
        }
    })
}

fn spawn_viewer(port: u16) -> Result<String, RecordingError> {
    let opts = rerun::SpawnOptions {
        port,
        wait_for_bind: true,
        ..Default::default()
    };
    // A viewer already listening is reused without needing the executable.
    let listening = std::net::TcpStream::connect_timeout(
        &([127, 0, 0, 1], opts.port).into(),
        Duration::from_millis(200),
    )
    .is_ok();
    if !listening && !on_path(&opts.executable_name) {
        return Err(RecordingError::ViewerNotFound);
    }
    let info = rerun::spawn(&opts).map_err(|e| match e {
        rerun::SpawnError::ExecutableNotFoundInPath { .. } => RecordingError::ViewerNotFound,
        other => RecordingError::Spawn(other.to_string()),
    })?;
    Ok(format!("rerun+http://127.0.0.1:{}/proxy", info.port))
}
