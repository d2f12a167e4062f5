//! The writer thread: owns the `RecordingStream` of one group of sinks.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::time::{Duration, Instant};

use std::sync::Mutex;

use rerun::RecordingStream;
use rerun::grpc_server::GrpcServerSink;
use rerun::sink::{GrpcSink, GrpcSinkConnectionState, LogSink, SinkFlushError};

use super::CONNECT_GRACE;
use super::encode::Encoder;
use super::rrdfile::{FileReport, FileState, FrameRef, RrdFileSink};
use super::{
    Level, Metrics, ParticleFrame, RecordingError, RunInfo, SinkFailure, SinkReport, blueprint,
};

/// Flush small series at least this often when no frame arrives.
const FLUSH_INTERVAL: Duration = Duration::from_millis(200);

/// One destination of a writer.
pub(super) enum Target {
    /// `.rrd` file; the base path (run k >= 2 goes to `{stem}-run{k}.{ext}`).
    File(PathBuf),
    /// The in-process gRPC server of the web viewer, shared by every run.
    Server(Arc<GrpcServerSink>),
    /// A gRPC client to a viewer or server.
    Grpc(String),
}

pub(super) struct WriterConfig {
    pub label: String,
    pub targets: Vec<Target>,
    pub may_block: bool,
}

pub(super) struct TextMsg {
    pub step: u64,
    pub t: f64,
    pub level: Level,
    pub msg: String,
}

pub(super) enum Msg {
    Frame(Arc<ParticleFrame>),
    Metrics(Arc<Metrics>),
    Text(Arc<TextMsg>),
    NextRun {
        info: Arc<RunInfo>,
        run: u32,
        done: SyncSender<Result<Vec<PathBuf>, RecordingError>>,
    },
    Finish {
        done: SyncSender<WriterDone>,
    },
}

/// The writer's answer to `Finish`: every stream is closed (what went wrong is in `Stats`).
pub(super) struct WriterDone;

/// Counters shared between the caller and one writer.
#[derive(Default)]
pub(super) struct Stats {
    frames_queued: AtomicUsize,
    small_queued: AtomicUsize,
    pub frames_written: AtomicU64,
    pub frames_dropped: AtomicU64,
    messages_dropped: AtomicU64,
    log_nanos: AtomicU64,
    /// Errors not yet handed to the caller ([`Stats::take_new_errors`]).
    new_errors: Mutex<Vec<String>>,
    /// The sink's problem now, if any (cleared when it goes away: a viewer connects, a new
    /// run's file opens).
    current_error: Mutex<Option<String>>,
    /// Every failure of the session that is not a file's (those are in `files`).
    failures: Mutex<Vec<SinkFailure>>,
    /// Every file closed so far, in order.
    files: Mutex<Vec<FileReport>>,
}

fn locked<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Stats {
    /// Queues `msg` unless `cap` messages of its kind are already waiting; never blocks.
    pub fn offer(&self, tx: &SyncSender<Msg>, msg: Msg, cap: usize, frame: bool) -> bool {
        let (queued, dropped) = if frame {
            (&self.frames_queued, &self.frames_dropped)
        } else {
            (&self.small_queued, &self.messages_dropped)
        };
        if queued.fetch_add(1, Ordering::AcqRel) >= cap {
            queued.fetch_sub(1, Ordering::AcqRel);
            dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        match tx.try_send(msg) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                queued.fetch_sub(1, Ordering::AcqRel);
                dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Records an error: for the caller to show now, and for the summary.
    fn raise(&self, message: String, last_frame: Option<FrameRef>, file: bool) {
        locked(&self.new_errors).push(message.clone());
        *locked(&self.current_error) = Some(message.clone());
        if !file {
            locked(&self.failures).push(SinkFailure {
                message,
                last_complete_frame: last_frame,
            });
        }
    }

    /// Records a failure the caller reports itself (a new run's file that cannot be opened).
    pub fn record_failure(&self, message: String) {
        *locked(&self.current_error) = Some(message.clone());
        locked(&self.failures).push(SinkFailure {
            message,
            last_complete_frame: None,
        });
    }

    pub fn take_new_errors(&self) -> Vec<String> {
        std::mem::take(&mut *locked(&self.new_errors))
    }

    pub fn current_error(&self) -> Option<String> {
        locked(&self.current_error).clone()
    }

    pub fn failures(&self) -> Vec<SinkFailure> {
        locked(&self.failures).clone()
    }

    pub fn file_reports(&self) -> Vec<FileReport> {
        locked(&self.files).clone()
    }

    pub fn report(&self, label: &str, finished: bool, error: Option<String>) -> SinkReport {
        let written = self.frames_written.load(Ordering::Relaxed);
        let nanos = self.log_nanos.load(Ordering::Relaxed);
        SinkReport {
            label: label.to_owned(),
            frames_written: written,
            frames_dropped: self.frames_dropped.load(Ordering::Relaxed),
            messages_dropped: self.messages_dropped.load(Ordering::Relaxed),
            mean_frame_log_ms: if written > 0 {
                nanos as f64 / written as f64 / 1e6
            } else {
                0.0
            },
            finished,
            error,
        }
    }
}

/// A sink shared through an `Arc`: lets every run's stream feed the one gRPC server without
/// owning it (dropping a stream would otherwise shut the server down), and lets the writer ask a
/// gRPC client whether it is connected.
struct Shared<S>(Arc<S>);

impl<S: LogSink> LogSink for Shared<S> {
    fn send(&self, msg: rerun::log::LogMsg) {
        self.0.send(msg);
    }

    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        self.0.flush_blocking(timeout)
    }

    fn default_batcher_config(&self) -> rerun::log::ChunkBatcherConfig {
        self.0.default_batcher_config()
    }
}

/// One open recording.
struct RunState {
    rec: RecordingStream,
    /// gRPC clients of this stream: nothing is logged unless all are connected, so a missing
    /// viewer can never make `log()` block.
    grpc: Vec<Arc<GrpcSink>>,
    /// The URLs of `grpc`, for messages.
    urls: Vec<String>,
    /// Some client was connected at some point of this run.
    was_connected: bool,
    /// The loss of the connection (or the failure to make one) was reported.
    grpc_reported: bool,
    opened: Instant,
    /// This run's files.
    files: Vec<Arc<FileState>>,
    /// The last frame logged (for a gRPC client: while it was connected).
    last_frame: Option<FrameRef>,
    enc: Encoder,
    /// What the layout is made of.
    info: RunInfo,
    app_id: String,
    /// A layout was sent (2D: once the tiles are known, at the first frame logged).
    layout_sent: bool,
    run: u32,
    may_block: bool,
    frames_at_start: u64,
    dropped_at_start: u64,
    last_step: u64,
    last_t: f64,
    dirty: bool,
    last_flush: Instant,
}

fn open_run(
    cfg: &WriterConfig,
    info: &RunInfo,
    run: u32,
    stats: &Stats,
) -> Result<(RunState, Vec<PathBuf>), RecordingError> {
    let app_id = if info.app_id.is_empty() {
        "sphview".to_owned()
    } else {
        info.app_id.clone()
    };
    // A 2D layout names the tiles of the plane, made at the first frame: it is sent then.
    let layout = if info.dim >= 2 {
        None
    } else {
        Some(blueprint::messages(info, &app_id, &[])?)
    };
    let layout_app_id = app_id.clone();
    let app_id = rerun::ApplicationId::try_new(app_id.clone())
        .map_err(|e| RecordingError::Rerun(format!("invalid application id {app_id:?}: {e}")))?;
    let builder = rerun::RecordingStreamBuilder::new(app_id)
        .enabled(true)
        .recording_name(info.recording_name());

    let mut files = Vec::new();
    let mut file_states = Vec::new();
    let mut grpc = Vec::new();
    let mut urls = Vec::new();
    let mut sinks: Vec<Box<dyn LogSink>> = Vec::new();
    for target in &cfg.targets {
        match target {
            Target::File(base) => {
                let path = super::run_file_path(base, run, &info.case_name);
                let (sink, state) =
                    RrdFileSink::create(&path).map_err(|e| RecordingError::File {
                        path: path.clone(),
                        reason: e.to_string(),
                    })?;
                sinks.push(Box::new(sink));
                files.push(path);
                file_states.push(state);
            }
            Target::Server(server) => sinks.push(Box::new(Shared(server.clone()))),
            Target::Grpc(url) => {
                let uri = super::parse_proxy_url(url)?;
                let client = Arc::new(GrpcSink::new(uri));
                sinks.push(Box::new(Shared(client.clone())));
                grpc.push(client);
                urls.push(url.clone());
            }
        }
    }
    let rec = builder
        .set_sinks(sinks)
        .map_err(|e| RecordingError::Rerun(e.to_string()))?;
    let layout_sent = layout.is_some();
    if let Some(layout) = layout {
        rec.send_blueprint(layout.msgs, layout.activation);
    }

    let enc = Encoder::new(info);
    enc.log_run_header(&rec, info, run);
    Ok((
        RunState {
            rec,
            grpc,
            urls,
            was_connected: false,
            grpc_reported: false,
            opened: Instant::now(),
            files: file_states,
            last_frame: None,
            enc,
            info: info.clone(),
            app_id: layout_app_id,
            layout_sent,
            run,
            may_block: cfg.may_block,
            frames_at_start: stats.frames_written.load(Ordering::Relaxed),
            dropped_at_start: stats.frames_dropped.load(Ordering::Relaxed),
            last_step: 0,
            last_t: 0.0,
            dirty: true,
            last_flush: Instant::now(),
        },
        files,
    ))
}

impl RunState {
    fn set_time(&mut self, step: u64, t: f64) {
        self.last_step = self.last_step.max(step);
        if t.is_finite() {
            self.last_t = self.last_t.max(t);
        }
    }

    /// False while a gRPC client of this stream is not connected (then nothing is logged).
    fn live(&self) -> bool {
        self.grpc
            .iter()
            .all(|g| matches!(g.status(), GrpcSinkConnectionState::Connected))
    }

    /// Sends the layout for the plane's `tiles` (each field's view maps its colours onto them).
    fn send_layout(&mut self, tiles: &[String], stats: &Stats) {
        match blueprint::messages(&self.info, &self.app_id, tiles) {
            Ok(layout) => {
                self.rec.send_blueprint(layout.msgs, layout.activation);
                self.layout_sent = true;
            }
            Err(e) => stats.record_failure(format!("recording: no layout was sent: {e}")),
        }
    }

    fn flush_async(&mut self) {
        let _ = self.rec.flush_async();
        self.dirty = false;
        self.last_flush = Instant::now();
    }

    /// Raises what went wrong since the last look: a file that failed, a gRPC client that
    /// cannot connect or lost its connection. Each problem is raised once.
    fn check(&mut self, stats: &Stats) {
        for f in &self.files {
            if let Some(e) = f.take_new_error() {
                stats.raise(format!("{e}{FILE_ADVICE}"), None, true);
            }
        }
        for (g, url) in self.grpc.iter().zip(&self.urls) {
            match g.status() {
                GrpcSinkConnectionState::Connected => {
                    if !self.was_connected && self.grpc_reported {
                        // It came up after all: the problem is over (the drops are counted).
                        *locked(&stats.current_error) = None;
                        self.grpc_reported = false;
                    }
                    self.was_connected = true;
                }
                GrpcSinkConnectionState::Connecting { .. } => {
                    if !self.was_connected
                        && !self.grpc_reported
                        && self.opened.elapsed() >= CONNECT_GRACE
                    {
                        self.grpc_reported = true;
                        stats.raise(cannot_connect(url), None, false);
                    }
                }
                GrpcSinkConnectionState::Disconnected(why) => {
                    if !self.grpc_reported {
                        self.grpc_reported = true;
                        let how = match why {
                            Ok(()) => "the viewer closed the connection".to_owned(),
                            Err(e) => format!("the connection was lost: {e}"),
                        };
                        let since = match self.last_frame {
                            Some(f) => format!("frames after step {} were not sent", f.step),
                            None => "no frame was sent".to_owned(),
                        };
                        stats.raise(
                            format!(
                                "recording to the viewer at {url}: {how}; {since} (start the \
                                 viewer again and restart the run to record to it)"
                            ),
                            self.last_frame,
                            false,
                        );
                    }
                }
            }
        }
    }

    /// Logs a closing message, flushes, and drops the stream (which writes the footer), then
    /// raises whatever failed and files the files' reports. A stream whose viewer is not
    /// connected is dropped on a detached thread instead (its gRPC client waits seconds for a
    /// connection before it gives up, and there is no file to complete).
    fn close(mut self, stats: &Stats) {
        self.check(stats);
        if !self.layout_sent && self.live() {
            // A 2D run that logged no frame still gets its layout.
            self.send_layout(&[], stats);
        }
        if !self.grpc.is_empty() && !self.was_connected && !self.grpc_reported {
            for url in &self.urls {
                stats.raise(cannot_connect(url), None, false);
            }
        }
        if !self.live() {
            let rec = self.rec;
            let _ = std::thread::Builder::new()
                .name("sphview-rerun-drop".to_owned())
                .spawn(move || drop(rec));
            return;
        }
        let written = stats.frames_written.load(Ordering::Relaxed) - self.frames_at_start;
        let dropped = stats.frames_dropped.load(Ordering::Relaxed) - self.dropped_at_start;
        self.enc.log_text(
            &self.rec,
            self.last_step,
            self.last_t,
            if dropped > 0 {
                Level::Warn
            } else {
                Level::Info
            },
            &format!(
                "end of run {}: {written} frames recorded, {dropped} dropped (recorder queue full \
                 or viewer not connected)",
                self.run
            ),
        );
        let result = if self.may_block {
            self.rec.flush_with_timeout(Duration::from_secs(2))
        } else {
            self.rec.flush_blocking()
        };
        // The last handle: the SDK flushes, stops its threads and drops the sinks, and the
        // file sinks write their footers.
        drop(self.rec);
        let mut file_failed = false;
        for f in &self.files {
            if let Some(e) = f.take_new_error() {
                stats.raise(format!("{e}{FILE_ADVICE}"), None, true);
            }
            let report = f.report();
            file_failed |= report.error.is_some();
            locked(&stats.files).push(report);
        }
        if let Err(e) = result
            && !file_failed
        {
            let message = match self.urls.first() {
                Some(url) => format!(
                    "recording to the viewer at {url}: the last messages were not delivered: {e}"
                ),
                None => format!("recording: the last flush failed: {e}"),
            };
            stats.raise(message, self.last_frame, false);
        }
    }
}

/// What to do about a file that could not be written.
const FILE_ADVICE: &str = " (free some space or record elsewhere with --save; fewer frames: \
     [output] frame_every_steps, fewer fields: [output] fields)";

/// The message for a gRPC client that did not connect, with what the OS says of the address.
fn cannot_connect(url: &str) -> String {
    let why = match super::parse_proxy_url(url) {
        Ok(uri) => probe(&uri.origin.host.to_string(), uri.origin.port),
        Err(e) => e.to_string(),
    };
    format!(
        "recording to the viewer at {url}: cannot connect: {why}; nothing was sent to it (start \
         the viewer first, e.g. `rerun`, which listens on port 9876, or leave out --connect)"
    )
}

/// Why a TCP connection to `host:port` fails, in the OS's words.
fn probe(host: &str, port: u16) -> String {
    use std::net::ToSocketAddrs as _;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    let addrs = match (host, port).to_socket_addrs() {
        Ok(a) => a.collect::<Vec<_>>(),
        Err(e) => return format!("{host}:{port}: {e}"),
    };
    let mut last = format!("{host}:{port}: no address");
    for a in addrs {
        match std::net::TcpStream::connect_timeout(&a, Duration::from_millis(300)) {
            Ok(_) => {
                return format!(
                    "{a} accepts connections, but no Rerun gRPC session was established \
                     (is it a Rerun 0.36 viewer?)"
                );
            }
            Err(e) => last = format!("{a}: {e}"),
        }
    }
    last
}

pub(super) fn run(
    cfg: WriterConfig,
    rx: Receiver<Msg>,
    stats: Arc<Stats>,
    info: Arc<RunInfo>,
    ready: SyncSender<Result<Vec<PathBuf>, RecordingError>>,
) {
    let mut cur = match open_run(&cfg, &info, 1, &stats) {
        Ok((state, files)) => {
            let _ = ready.send(Ok(files));
            Some(state)
        }
        Err(err) => {
            let _ = ready.send(Err(err));
            return;
        }
    };
    drop(ready);

    loop {
        if let Some(state) = cur.as_mut() {
            state.check(&stats);
        }
        let msg = match rx.recv_timeout(FLUSH_INTERVAL) {
            Ok(msg) => msg,
            Err(RecvTimeoutError::Timeout) => {
                if let Some(state) = cur.as_mut()
                    && state.dirty
                {
                    state.flush_async();
                }
                continue;
            }
            Err(RecvTimeoutError::Disconnected) => {
                // The recorder went away without a Finish: still close the files properly.
                if let Some(state) = cur.take() {
                    state.close(&stats);
                }
                return;
            }
        };
        match msg {
            Msg::Frame(frame) => {
                stats.frames_queued.fetch_sub(1, Ordering::AcqRel);
                match cur.as_mut() {
                    Some(state) if state.live() => {
                        let t0 = Instant::now();
                        state.set_time(frame.step, frame.t);
                        state.enc.log_frame(&state.rec, &frame);
                        if let Some(tiles) = state.enc.take_new_tiles() {
                            state.send_layout(&tiles, &stats);
                        }
                        state.flush_async();
                        state.last_frame = Some(FrameRef {
                            step: frame.step,
                            t: frame.t,
                        });
                        stats
                            .log_nanos
                            .fetch_add(t0.elapsed().as_nanos() as u64, Ordering::Relaxed);
                        stats.frames_written.fetch_add(1, Ordering::Relaxed);
                    }
                    _ => {
                        stats.frames_dropped.fetch_add(1, Ordering::Relaxed);
                    }
                }
            }
            Msg::Metrics(m) => {
                stats.small_queued.fetch_sub(1, Ordering::AcqRel);
                if let Some(state) = cur.as_mut().filter(|s| s.live()) {
                    state.set_time(m.step, m.t);
                    state.enc.log_metrics(&state.rec, &m);
                    state.dirty = true;
                } else {
                    stats.messages_dropped.fetch_add(1, Ordering::Relaxed);
                }
            }
            Msg::Text(text) => {
                stats.small_queued.fetch_sub(1, Ordering::AcqRel);
                if let Some(state) = cur.as_mut().filter(|s| s.live()) {
                    state.set_time(text.step, text.t);
                    state
                        .enc
                        .log_text(&state.rec, text.step, text.t, text.level, &text.msg);
                    state.dirty = true;
                } else {
                    stats.messages_dropped.fetch_add(1, Ordering::Relaxed);
                }
            }
            Msg::NextRun { info, run, done } => {
                if let Some(state) = cur.take() {
                    state.close(&stats);
                }
                match open_run(&cfg, &info, run, &stats) {
                    Ok((state, files)) => {
                        // A new stream on new files: an old run's problem is history now.
                        *locked(&stats.current_error) = None;
                        cur = Some(state);
                        let _ = done.send(Ok(files));
                    }
                    Err(err) => {
                        stats.record_failure(err.to_string());
                        let _ = done.send(Err(err));
                    }
                }
            }
            Msg::Finish { done } => {
                if let Some(state) = cur.take() {
                    state.close(&stats);
                }
                let _ = done.send(WriterDone);
                return;
            }
        }
        if let Some(state) = cur.as_mut()
            && state.dirty
            && state.last_flush.elapsed() >= FLUSH_INTERVAL
        {
            state.flush_async();
        }
    }
}
