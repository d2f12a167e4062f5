//! The writer thread: owns the `RecordingStream` of one group of sinks.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::time::{Duration, Instant};

use rerun::RecordingStream;
use rerun::grpc_server::GrpcServerSink;
use rerun::sink::{FileSink, GrpcSink, GrpcSinkConnectionState, LogSink, SinkFlushError};

use super::encode::Encoder;
use super::{Level, Metrics, ParticleFrame, RecordingError, RunInfo, SinkReport, blueprint};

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

pub(super) struct WriterDone {
    pub error: Option<String>,
}

/// Counters shared between the caller and one writer.
#[derive(Default)]
pub(super) struct Stats {
    frames_queued: AtomicUsize,
    small_queued: AtomicUsize,
    pub frames_written: AtomicU64,
    pub frames_dropped: AtomicU64,
    messages_dropped: AtomicU64,
    log_nanos: AtomicU64,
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
    enc: Encoder,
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
    let app_id = rerun::ApplicationId::try_new(app_id.clone())
        .map_err(|e| RecordingError::Rerun(format!("invalid application id {app_id:?}: {e}")))?;
    let builder = rerun::RecordingStreamBuilder::new(app_id)
        .enabled(true)
        .recording_name(info.recording_name())
        .with_blueprint(blueprint::build(info));

    let mut files = Vec::new();
    let mut grpc = Vec::new();
    let mut sinks: Vec<Box<dyn LogSink>> = Vec::new();
    for target in &cfg.targets {
        match target {
            Target::File(base) => {
                let path = super::run_file_path(base, run, &info.case_name);
                let sink = FileSink::new(&path).map_err(|e| RecordingError::File {
                    path: path.clone(),
                    reason: e.to_string(),
                })?;
                sinks.push(Box::new(sink));
                files.push(path);
            }
            Target::Server(server) => sinks.push(Box::new(Shared(server.clone()))),
            Target::Grpc(url) => {
                let uri = super::parse_proxy_url(url)?;
                let client = Arc::new(GrpcSink::new(uri));
                sinks.push(Box::new(Shared(client.clone())));
                grpc.push(client);
            }
        }
    }
    let rec = builder
        .set_sinks(sinks)
        .map_err(|e| RecordingError::Rerun(e.to_string()))?;

    let enc = Encoder::new(info);
    enc.log_run_header(&rec, info, run);
    Ok((
        RunState {
            rec,
            grpc,
            enc,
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

    fn flush_async(&mut self) {
        let _ = self.rec.flush_async();
        self.dirty = false;
        self.last_flush = Instant::now();
    }

    /// Logs a closing message, flushes, and drops the stream (which writes the footer). A stream
    /// whose viewer is not connected is dropped on a detached thread instead (its gRPC client
    /// waits seconds for a connection before it gives up, and there is no file to complete).
    fn close(self, stats: &Stats) -> Option<String> {
        if !self.live() {
            let rec = self.rec;
            let _ = std::thread::Builder::new()
                .name("sphview-rerun-drop".to_owned())
                .spawn(move || drop(rec));
            return None;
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
        drop(self.rec);
        result.err().map(|e| format!("flush failed: {e}"))
    }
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
    let mut last_error: Option<String> = None;

    loop {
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
                        state.flush_async();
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
                if let Some(state) = cur.take()
                    && let Some(err) = state.close(&stats)
                {
                    last_error = Some(err);
                }
                match open_run(&cfg, &info, run, &stats) {
                    Ok((state, files)) => {
                        cur = Some(state);
                        let _ = done.send(Ok(files));
                    }
                    Err(err) => {
                        last_error = Some(err.to_string());
                        let _ = done.send(Err(err));
                    }
                }
            }
            Msg::Finish { done } => {
                if let Some(state) = cur.take()
                    && let Some(err) = state.close(&stats)
                {
                    last_error = Some(err);
                }
                let _ = done.send(WriterDone { error: last_error });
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
