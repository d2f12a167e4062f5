//! Our own `.rrd` file sink, in place of the SDK's `FileSink`, so that no write error is lost.
//!
//! The SDK's `FileSink` writes on a thread of its own that, on a failed write, logs the error
//! through `re_log` (which nobody reads here) and stops; the stream goes on as if nothing had
//! happened, and the OS error never reaches the caller. This sink encodes and writes each
//! message in the SDK's forwarding thread (already a thread of its own, off the solver and off
//! our writer thread) with rerun's own `Encoder`, and keeps what happened in a [`FileState`]
//! shared with the writer:
//!
//! * the first failed write, flush, footer or sync, as `cannot write PATH: OS error`;
//! * the last complete frame: our writer flushes the SDK's batcher right after each frame, so
//!   a frame's chunks all reach the sink before any of the next; the first chunk of a later
//!   frame (or a flush of the stream) commits the frame before it and the file's length at
//!   its end;
//! * on a failure the file is cut back to the last committed length, so that it holds whole
//!   frames only: a readable prefix, without a footer, that the viewer opens.
//!
//! The footer is written when the stream is dropped (the SDK drops its sink then), followed by
//! an `fsync`, whose error (a full disk that the page cache hid until then) is reported too.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use rerun::StoreKind;
use rerun::external::re_build_info::CrateVersion;
use rerun::external::re_log_encoding::{EncodeError, Encoder, EncodingOptions};
use rerun::log::{Chunk, LogMsg};
use rerun::sink::{LogSink, SinkFlushError};

/// A frame of a recording: its step and time.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FrameRef {
    /// Solver step.
    pub step: u64,
    /// Simulated time, seconds.
    pub t: f64,
}

/// What became of one `.rrd` file.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FileReport {
    /// The file.
    pub path: PathBuf,
    /// Closed with its footer and synced to disk.
    pub complete: bool,
    /// Why not, as `cannot write PATH: OS error`.
    pub error: Option<String>,
    /// The last frame written whole (after a failure, the file ends with it).
    pub last_complete_frame: Option<FrameRef>,
    /// Bytes in the file.
    pub bytes: u64,
}

/// What the sink and the writer thread share.
#[derive(Debug)]
pub(super) struct FileState {
    path: PathBuf,
    inner: Mutex<StateInner>,
}

#[derive(Debug, Default)]
struct StateInner {
    error: Option<String>,
    /// The error was handed to the writer to report (once).
    reported: bool,
    complete: bool,
    committed: Option<FrameRef>,
    bytes: u64,
}

impl FileState {
    fn lock(&self) -> MutexGuard<'_, StateInner> {
        // A panic while holding the lock leaves plain data behind: keep using it.
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The error, the first time it is asked for after it happened.
    pub fn take_new_error(&self) -> Option<String> {
        let mut s = self.lock();
        if s.reported {
            return None;
        }
        let e = s.error.clone()?;
        s.reported = true;
        Some(e)
    }

    /// The file's outcome so far (final once the stream is dropped).
    pub fn report(&self) -> FileReport {
        let s = self.lock();
        FileReport {
            path: self.path.clone(),
            complete: s.complete && s.error.is_none(),
            error: s.error.clone(),
            last_complete_frame: s.committed,
            bytes: s.bytes,
        }
    }
}

/// A `Write` that counts the bytes it has written (the encoder owns it; the count is shared).
struct Counting {
    file: File,
    written: Arc<AtomicU64>,
}

impl Write for Counting {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.file.write(buf)?;
        self.written.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

struct Writing {
    encoder: Option<Encoder<Counting>>,
    /// A second handle to the file, to cut it back and sync it.
    file: File,
    written: Arc<AtomicU64>,
    /// Length of the file at the last flush (whole frames only).
    committed_len: u64,
    /// Largest frame step written since the last flush.
    pending: Option<FrameRef>,
}

/// The `.rrd` file sink; see the [module docs](self).
pub(super) struct RrdFileSink {
    state: Arc<FileState>,
    writing: Mutex<Writing>,
}

/// Entities whose rows make up a particle frame (see the entity layout in the module docs of
/// `recording`): metrics and the text log are not part of one.
fn is_frame_entity(path: &str) -> bool {
    ["/fields/", "/plane/", "/axis/"]
        .iter()
        .any(|p| path.starts_with(p))
}

/// The largest `step` (and the `sim_time` of that row) of a frame entity's chunk.
fn frame_of(chunk: &Chunk) -> Option<FrameRef> {
    if !is_frame_entity(&chunk.entity_path().to_string()) {
        return None;
    }
    let timelines = chunk.timelines();
    let steps = timelines.get(&"step".into())?.times_raw();
    let (row, &step) = steps.iter().enumerate().max_by_key(|(_, s)| **s)?;
    let t = timelines
        .get(&"sim_time".into())
        .and_then(|c| c.times_raw().get(row).copied())
        .map_or(f64::NAN, |ns| ns as f64 * 1e-9);
    Some(FrameRef {
        step: u64::try_from(step).ok()?,
        t,
    })
}

/// A write error in the OS's words (`No space left on device (os error 28)`), anything else
/// as the encoder says it.
fn os_error(e: &EncodeError) -> String {
    match e {
        EncodeError::Write(io) => io.to_string(),
        other => other.to_string(),
    }
}

impl RrdFileSink {
    /// Creates (truncates) `path` and writes the stream header.
    pub fn create(path: &Path) -> std::io::Result<(RrdFileSink, Arc<FileState>)> {
        let file = File::create(path)?;
        let second = file.try_clone()?;
        let written = Arc::new(AtomicU64::new(0));
        let encoder = Encoder::new_eager(
            CrateVersion::LOCAL,
            EncodingOptions::PROTOBUF_COMPRESSED,
            Counting {
                file,
                written: written.clone(),
            },
        )
        .map_err(|e| match e {
            EncodeError::Write(io) => io,
            other => std::io::Error::other(other.to_string()),
        })?;
        let state = Arc::new(FileState {
            path: path.to_path_buf(),
            inner: Mutex::new(StateInner::default()),
        });
        let committed_len = written.load(Ordering::Relaxed);
        state.lock().bytes = committed_len;
        let sink = RrdFileSink {
            state: state.clone(),
            writing: Mutex::new(Writing {
                encoder: Some(encoder),
                file: second,
                written,
                committed_len,
                pending: None,
            }),
        };
        Ok((sink, state))
    }

    fn writing(&self) -> MutexGuard<'_, Writing> {
        self.writing.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Frame `f` is in the file whole, which is `len` bytes long up to its end.
    fn commit(&self, f: FrameRef, len: u64) {
        let mut s = self.state.lock();
        s.committed = Some(f);
        s.bytes = len;
    }

    /// Records the first error, stops writing and cuts the file back to its last whole frame.
    fn fail(&self, w: &mut Writing, what: &str, err: &dyn std::fmt::Display) {
        if let Some(enc) = w.encoder.take() {
            // Taking the writer out skips the encoder's own footer on drop.
            let _ = enc.into_inner();
        }
        let _ = w.file.set_len(w.committed_len);
        let mut s = self.state.lock();
        if s.error.is_none() {
            s.error = Some(format!("{what} {}: {err}", self.state.path.display()));
        }
        s.bytes = w.committed_len;
    }
}

impl LogSink for RrdFileSink {
    fn send(&self, msg: LogMsg) {
        let mut w = self.writing();
        if w.encoder.is_none() {
            return; // failed earlier: the rest is dropped
        }
        let frame = match &msg {
            LogMsg::ArrowMsg(store, arrow) if store.kind() == StoreKind::Recording => {
                Chunk::from_arrow_msg(arrow).ok().and_then(|c| frame_of(&c))
            }
            _ => None,
        };
        // Our writer flushes the SDK's batcher after each frame, so every chunk of a frame
        // reaches the sink before any of the next: the first chunk of a later frame completes
        // the one before it. (Flushes complete frames too, but under load the SDK handles them
        // only once its queue of chunks runs dry.)
        if let (Some(f), Some(p)) = (frame, w.pending)
            && f.step > p.step
        {
            w.committed_len = w.written.load(Ordering::Relaxed);
            w.pending = None;
            self.commit(p, w.committed_len);
        }
        let Some(enc) = w.encoder.as_mut() else {
            return;
        };
        match enc.append(&msg) {
            Ok(_) => {
                if let Some(f) = frame
                    && w.pending.is_none_or(|p| f.step >= p.step)
                {
                    w.pending = Some(f);
                }
            }
            Err(e) => self.fail(&mut w, "cannot write", &os_error(&e)),
        }
    }

    fn flush_blocking(&self, _timeout: Duration) -> Result<(), SinkFlushError> {
        let mut w = self.writing();
        if w.encoder.is_none() {
            let e = self.state.lock().error.clone().unwrap_or_default();
            return Err(SinkFlushError::failed(e));
        }
        // Each message was written whole as it came: everything sent so far is in the file.
        w.committed_len = w.written.load(Ordering::Relaxed);
        if let Some(p) = w.pending.take() {
            self.commit(p, w.committed_len);
        }
        Ok(())
    }
}

impl Drop for RrdFileSink {
    /// Writes the footer and syncs the file; either failing is recorded like a failed write.
    fn drop(&mut self) {
        let mut w = self.writing();
        let Some(mut enc) = w.encoder.take() else {
            return;
        };
        // The frame written last is complete too now.
        w.committed_len = w.written.load(Ordering::Relaxed);
        if let Some(p) = w.pending.take() {
            self.commit(p, w.committed_len);
        }
        let finished = enc.finish();
        let _ = enc.into_inner();
        if let Err(e) = finished {
            self.fail(&mut w, "cannot write the footer of", &os_error(&e));
            return;
        }
        if let Err(e) = w.file.sync_all() {
            self.fail(&mut w, "cannot sync", &e);
            return;
        }
        let mut s = self.state.lock();
        s.complete = true;
        s.bytes = w.written.load(Ordering::Relaxed);
    }
}
