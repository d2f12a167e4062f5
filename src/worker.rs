//! The solver thread: owns the simulation, takes `Control` commands from the UI, sends small
//! `Progress` and `View` messages back over bounded channels, and hands particle frames to the
//! recording directly (never through the UI). A thin threaded wrapper over the synchronous
//! core: the core itself stays free of threads.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TryRecvError, TrySendError};
use std::time::{Duration, Instant};

use crate::case::Case;
use crate::frames;
use crate::recording::{Level, Recorder, RecorderOptions, RecordingOutcome};
use crate::sph::params::FIELDS;
use crate::sph::{AnySimulation, SchemeParams};
use crate::status::{Progress, View};
use crate::validation::{self, Exact};

/// How often the UI gets a status line and a view.
const STATUS_EVERY: Duration = Duration::from_millis(100);
const VIEW_EVERY: Duration = Duration::from_millis(200);
/// How long an idle (paused or finished) solver thread waits for a command.
const IDLE_WAIT: Duration = Duration::from_millis(20);
/// Queue lengths: commands are few; reports are dropped when the UI falls behind.
const CONTROL_QUEUE: usize = 64;
const REPORT_QUEUE: usize = 256;

/// A command from the UI. Parameter edits are coalesced: the newest wins.
#[derive(Debug, Clone)]
pub enum Control {
    /// New dissipation parameters, applied at the next step.
    SetParams(SchemeParams),
    /// Start over with this case (a new resolution, eta or case file); a new recording.
    /// A fresh run of this case; the number is the run's id, echoed in `Progress::run`.
    Restart(Box<Case>, u64),
    Pause,
    Resume,
    /// One step, then pause.
    Step,
    Quit,
}

/// A message from the solver thread.
#[derive(Debug, Clone)]
pub enum Report {
    Progress(Progress),
    View(View),
    /// A line for the UI's log (parameter changes, restarts, errors, where the recording is).
    Log(String),
}

/// What the solver thread leaves behind.
#[derive(Debug, Clone, Default)]
pub struct WorkerSummary {
    /// The recordings written (one per run: each restart is its own recording).
    pub recordings: Vec<PathBuf>,
    pub frames_written: u64,
    pub frames_dropped: u64,
    /// The last error a run stopped with, if any.
    pub error: Option<String>,
    /// How the recording came out (every error of every sink), if there was one.
    pub recording: Option<RecordingOutcome>,
}

/// The UI's side of the solver thread.
pub struct WorkerHandle {
    control: SyncSender<Control>,
    reports: Receiver<Report>,
    thread: Option<std::thread::JoinHandle<WorkerSummary>>,
}

impl WorkerHandle {
    /// Sends a command without waiting; false when the queue is full (send the newest edit
    /// again on the next tick) or the thread has ended.
    pub fn send(&self, c: Control) -> bool {
        self.control.try_send(c).is_ok()
    }

    /// The next report, if one is waiting.
    pub fn try_recv(&self) -> Option<Report> {
        self.reports.try_recv().ok()
    }

    /// Asks the thread to quit, waits for it (it closes its recording) and returns what it
    /// wrote.
    pub fn finish(mut self) -> WorkerSummary {
        let _ = self.control.send(Control::Quit);
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(s)) => s,
            Some(Err(_)) => WorkerSummary {
                error: Some("the solver thread panicked".into()),
                ..Default::default()
            },
            None => WorkerSummary::default(),
        }
    }
}

/// One run: a simulation of one case with one set of start-up parameters.
struct Run {
    case: Case,
    sim: AnySimulation,
    exact: Option<Exact>,
    error: Option<String>,
    finished_reported: bool,
    courant_warned: bool,
    /// Time spent in the solver's steps.
    stepping: Duration,
    /// Warns when the recording grows faster than the disk can take.
    fit: frames::FitWatch,
}

impl Run {
    fn new(case: Case) -> anyhow::Result<Run> {
        let exact = validation::exact_reference(&case)?;
        let sim = AnySimulation::new(&case)?;
        Ok(Run {
            case,
            sim,
            exact,
            error: None,
            finished_reported: false,
            courant_warned: false,
            stepping: Duration::ZERO,
            fit: frames::FitWatch::default(),
        })
    }
}

/// Sliding-window speed of the solver.
struct Speed {
    since: Instant,
    steps: u64,
    pairs: u64,
    steps_per_s: f64,
    pairs_per_s: f64,
}

impl Speed {
    fn new() -> Speed {
        Speed {
            since: Instant::now(),
            steps: 0,
            pairs: 0,
            steps_per_s: 0.0,
            pairs_per_s: 0.0,
        }
    }
    fn add(&mut self, pairs: u64) {
        self.steps += 1;
        self.pairs += pairs;
        let dt = self.since.elapsed().as_secs_f64();
        // A quarter second is enough for a figure; before the first one (or in a run shorter
        // than that) the figure covers what there is.
        if (dt >= 0.25 || self.steps_per_s == 0.0) && dt > 1e-3 {
            self.steps_per_s = self.steps as f64 / dt;
            self.pairs_per_s = self.pairs as f64 / dt;
        }
        if dt >= 1.0 {
            *self = Speed {
                since: Instant::now(),
                steps: 0,
                pairs: 0,
                ..*self
            };
        }
    }
}

/// Starts the solver thread on a case. The first run and the recorder are set up here, on
/// the caller's thread, so that a bad case or an unusable sink is reported before any UI opens.
pub fn spawn(case: Case, recorder: Option<RecorderOptions>) -> anyhow::Result<WorkerHandle> {
    spawn_with_fault(case, recorder, None)
}

/// `spawn`, with a panic injected after step `panic_at`: for the tests that show a panic in the
/// solver thread still leaves a complete recording.
#[doc(hidden)]
pub fn spawn_with_fault(
    case: Case,
    recorder: Option<RecorderOptions>,
    panic_at: Option<u64>,
) -> anyhow::Result<WorkerHandle> {
    let run = Run::new(case)?;
    let recorder = match recorder {
        Some(opts) => {
            let info = frames::run_info(&run.case);
            Some(Recorder::start(&opts, &info)?)
        }
        None => None,
    };
    let warning = recorder.as_ref().and_then(|r| fits(&run, r));
    let (control, control_rx) = std::sync::mpsc::sync_channel(CONTROL_QUEUE);
    let (report_tx, reports) = std::sync::mpsc::sync_channel(REPORT_QUEUE);
    let thread = std::thread::Builder::new()
        .name("sphview-solver".into())
        .spawn(move || {
            let mut w = Worker::new(run, recorder, control_rx, report_tx);
            w.panic_at = panic_at;
            w.run(warning)
        })?;
    Ok(WorkerHandle {
        control,
        reports,
        thread: Some(thread),
    })
}

/// The warning a run deserves when its recording will not fit on disk.
fn fits(run: &Run, rec: &Recorder) -> Option<String> {
    let sim = &run.sim;
    frames::preflight(&run.case, sim.len(), sim.time(), sim.dt_next(), rec.files())
        .map(|w| format!("warning: {w}"))
}

struct Worker {
    run: Run,
    recorder: Option<Recorder>,
    control: Receiver<Control>,
    reports: SyncSender<Report>,
    pending: VecDeque<Control>,
    paused: bool,
    single_step: bool,
    speed: Speed,
    last_frame: Option<(u64, Instant)>,
    last_status: Instant,
    last_view: Instant,
    recordings: Vec<PathBuf>,
    last_error: Option<String>,
    panic_at: Option<u64>,
    /// Id of the run being solved (see `Progress::run`).
    run_id: u64,
}

impl Worker {
    fn new(
        run: Run,
        recorder: Option<Recorder>,
        control: Receiver<Control>,
        reports: SyncSender<Report>,
    ) -> Worker {
        let long_ago = Instant::now() - Duration::from_secs(3600);
        Worker {
            run,
            recorder,
            control,
            reports,
            pending: VecDeque::new(),
            paused: false,
            single_step: false,
            speed: Speed::new(),
            last_frame: None,
            last_status: long_ago,
            last_view: long_ago,
            recordings: Vec::new(),
            last_error: None,
            panic_at: None,
            run_id: 0,
        }
    }

    fn send(&self, r: Report) {
        // A UI that falls behind loses reports, never stalls the solver.
        if let Err(TrySendError::Full(_)) = self.reports.try_send(r) {}
    }

    fn log(&self, level: Level, msg: String) {
        if let Some(rec) = &self.recorder {
            rec.text(
                self.run.sim.steps(),
                self.run.sim.time(),
                level,
                msg.clone(),
            );
        }
        self.send(Report::Log(msg));
    }

    /// Reads every waiting command; returns false on Quit. Edits are coalesced: the newest
    /// parameter set and the newest restart win.
    fn drain(&mut self) -> bool {
        let mut params = None;
        let mut restart = None;
        loop {
            let c = match self.pending.pop_front() {
                Some(c) => c,
                None => match self.control.try_recv() {
                    Ok(c) => c,
                    Err(TryRecvError::Empty) => break,
                    Err(TryRecvError::Disconnected) => return false,
                },
            };
            match c {
                Control::SetParams(p) => params = Some(p),
                Control::Restart(case, id) => {
                    restart = Some((case, id));
                    params = None;
                }
                Control::Pause => self.paused = true,
                Control::Resume => self.paused = false,
                Control::Step => {
                    self.paused = true;
                    self.single_step = true;
                }
                Control::Quit => return false,
            }
        }
        if let Some((case, id)) = restart {
            // Reports carry the new id even if the restart is refused: the UI waits for it.
            self.run_id = id;
            self.restart(*case);
        }
        if let Some(p) = params {
            self.set_params(p);
        }
        true
    }

    fn set_params(&mut self, p: SchemeParams) {
        let old = self.run.sim.params();
        if old == p {
            return;
        }
        self.run.sim.set_params(p);
        self.run.case.set_params(&p);
        let msg = format!(
            "step {}: parameters from the next step: {}",
            self.run.sim.steps(),
            describe_change(&old, &p)
        );
        self.log(Level::Info, msg);
    }

    fn restart(&mut self, case: Case) {
        let run = match Run::new(case) {
            Ok(r) => r,
            Err(e) => {
                self.log(Level::Error, format!("restart refused: {e:#}"));
                return;
            }
        };
        self.record_frame(true);
        self.run = run;
        self.last_frame = None;
        self.speed = Speed::new();
        if let Some(rec) = &mut self.recorder {
            let info = frames::run_info(&self.run.case);
            if let Err(e) = rec.next_run(&info) {
                let msg = format!("error: recording: could not start a new recording: {e}");
                self.send(Report::Log(msg));
            } else if let Some(w) = fits(&self.run, rec) {
                self.log(Level::Warn, w);
            }
        }
        let msg = format!(
            "restarted {} with {} particles ({} per unit length, eta {})",
            self.run.case.name,
            self.run.sim.len(),
            self.run.case.resolution.per_unit_length,
            self.run.case.kernel.eta
        );
        self.log(Level::Info, msg);
        self.last_status = Instant::now() - STATUS_EVERY;
        self.last_view = Instant::now() - VIEW_EVERY;
    }

    fn errors(&self, s: &crate::sph::Snapshot) -> Option<frames::Errors> {
        let ex = self.run.exact.as_ref()?;
        let case = &self.run.case;
        Some(frames::errors(s, ex, case.dx(), case.validate.scaled))
    }

    /// A recording frame when one is due (`force` at the end of a run).
    fn record_frame(&mut self, force: bool) {
        let Some(rec) = &self.recorder else { return };
        let out = &self.run.case.output;
        let step = self.run.sim.steps();
        let due = match self.last_frame {
            None => true,
            Some((s, at)) => {
                step > s
                    && (force
                        || (step - s >= out.frame_every_steps as u64
                            && at.elapsed() >= Duration::from_millis(out.frame_every_ms as u64)))
            }
        };
        if !due {
            return;
        }
        let snap = self.run.sim.snapshot();
        let dx = self.run.case.dx();
        let frame = frames::particle_frame(&snap, self.run.exact.as_ref(), dx);
        rec.try_frame(frame);
        let file = rec.files().last().map(PathBuf::as_path);
        let sim = &self.run.sim;
        let warning = rec
            .error()
            .is_none()
            .then(|| self.run.fit.after_frame(sim.time(), sim.t_end(), file))
            .flatten();
        let l1 = self.errors(&snap).map(|e| e.l1);
        rec.metrics(frames::metrics(&self.run.sim, l1, self.speed.steps_per_s));
        self.last_frame = Some((step, Instant::now()));
        if self.last_view.elapsed() >= VIEW_EVERY {
            self.send(Report::View(frames::view(
                &snap,
                self.run.exact.as_ref(),
                dx,
            )));
            self.last_view = Instant::now();
        }
        if let Some(w) = warning {
            self.log(Level::Warn, format!("warning: {w}"));
        }
    }

    fn report(&mut self) {
        let view_due = self.last_view.elapsed() >= VIEW_EVERY;
        let status_due = self.last_status.elapsed() >= STATUS_EVERY;
        // One snapshot serves both the view and the status's L1 errors.
        let snap =
            (view_due || (status_due && self.run.exact.is_some())).then(|| self.run.sim.snapshot());
        // The status first: after a restart, the UI takes views once it has the new run's status.
        if status_due {
            self.send_status(snap.as_ref());
        }
        if view_due && let Some(snap) = &snap {
            self.send(Report::View(frames::view(
                snap,
                self.run.exact.as_ref(),
                self.run.case.dx(),
            )));
            self.last_view = Instant::now();
        }
    }

    fn send_status(&mut self, snap: Option<&crate::sph::Snapshot>) {
        self.last_status = Instant::now();
        let sink_errors = self.recorder.as_ref().map(Recorder::take_errors);
        for e in sink_errors.into_iter().flatten() {
            self.log(
                Level::Error,
                format!("error: {e}; the solver keeps running"),
            );
        }
        let errors = snap.and_then(|s| self.errors(s));
        let sim = &self.run.sim;
        let status = Progress {
            run: self.run_id,
            case_name: self.run.case.name.clone(),
            case_file: self.run.case.source.clone(),
            dim: sim.dim(),
            particles: sim.len(),
            fluid: sim.fluid(),
            active: sim.active(),
            step: sim.steps(),
            t: sim.time(),
            t_end: sim.t_end(),
            dt: sim.dt_next(),
            steps_per_s: self.speed.steps_per_s,
            pairs_per_s: self.speed.pairs_per_s,
            frames_recorded: self.recorder.as_ref().map_or(0, |r| r.frames_written()),
            frames_dropped: self.recorder.as_ref().map_or(0, |r| r.frames_dropped()),
            params: sim.params(),
            eta: self.run.case.kernel.eta,
            per_unit_length: self.run.case.resolution.per_unit_length,
            paused: self.paused,
            finished: sim.finished(),
            error: self.run.error.clone(),
            l1: errors.as_ref().map(|e| e.l1),
            exact_valid: errors.as_ref().is_none_or(|e| e.valid),
            shocks: errors
                .as_ref()
                .map(|e| e.shocks.clone())
                .unwrap_or_default(),
            contact: errors.as_ref().and_then(|e| e.contact),
            wall_s: self.run.stepping.as_secs_f64(),
            drift: sim.drift(),
            recording: self.recorder.as_ref().and_then(|r| {
                r.files()
                    .last()
                    .map(|p| p.display().to_string())
                    .or_else(|| r.web_url())
            }),
            recording_error: self.recorder.as_ref().and_then(Recorder::error),
        };
        self.send(Report::Progress(status));
    }

    fn run(mut self, warning: Option<String>) -> WorkerSummary {
        if let Some(rec) = &self.recorder {
            let files: Vec<String> = rec
                .files()
                .iter()
                .map(|p| p.display().to_string())
                .collect();
            let mut where_ = files.join(", ");
            if let Some(url) = rec.web_url() {
                where_ = format!("{where_} {url}");
            }
            self.send(Report::Log(format!("recording to {}", where_.trim())));
        }
        if let Some(w) = warning {
            self.log(Level::Warn, w);
        }
        loop {
            if !self.drain() {
                break;
            }
            let runnable = self.run.error.is_none() && !self.run.sim.finished();
            if runnable && (!self.paused || self.single_step) {
                self.single_step = false;
                let started = Instant::now();
                let stepped = self.run.sim.step();
                self.run.stepping += started.elapsed();
                match stepped {
                    Ok(info) => {
                        if self.panic_at == Some(info.step) {
                            panic!("fault injected after step {} (test)", info.step);
                        }
                        self.speed.add(info.pairs);
                        if !self.run.courant_warned
                            && self.run.case.time.dt.is_some()
                            && let Some(w) = crate::headless::courant_warning(&info)
                        {
                            self.run.courant_warned = true;
                            self.log(Level::Warn, format!("warning: {w}"));
                        }
                        self.record_frame(false);
                    }
                    Err(b) => {
                        let msg = format!(
                            "{b}. The run stopped; what was recorded is kept. Change a parameter and restart (r)."
                        );
                        self.run.error = Some(b.to_string());
                        self.last_error = Some(b.to_string());
                        self.record_frame(true);
                        self.log(Level::Error, msg);
                        // The UI hears of the end with the log line, not up to 100 ms later.
                        self.last_status = Instant::now() - STATUS_EVERY;
                    }
                }
            } else {
                if runnable || self.run.finished_reported {
                    // Paused, or finished and said so: wait for a command without spinning.
                } else if self.run.sim.finished() {
                    self.run.finished_reported = true;
                    self.record_frame(true);
                    let msg = format!(
                        "finished at t = {:.4e} after {} steps: press r to run again",
                        self.run.sim.time(),
                        self.run.sim.steps()
                    );
                    self.log(Level::Info, msg);
                    self.last_status = Instant::now() - STATUS_EVERY;
                }
                match self.control.recv_timeout(IDLE_WAIT) {
                    Ok(c) => self.pending.push_back(c),
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => break,
                }
            }
            self.report();
        }
        self.record_frame(true);
        let mut summary = WorkerSummary {
            error: self.last_error.clone(),
            ..Default::default()
        };
        if let Some(rec) = self.recorder.take() {
            match rec.finish() {
                Ok(s) => {
                    summary.recording = Some(s.outcome());
                    summary.recordings = s.files;
                    summary.frames_written = s.frames_written;
                    summary.frames_dropped = s.frames_dropped;
                }
                Err(e) => summary.error = Some(format!("recording: {e}")),
            }
        }
        summary.recordings.extend(self.recordings.drain(..));
        summary
    }
}

/// `alpha_rho 0.5 -> 0.3, ...`: only what changed, as a case file writes it.
pub fn describe_change(old: &SchemeParams, new: &SchemeParams) -> String {
    let mut parts = Vec::new();
    for f in FIELDS {
        let (a, b) = (f.get(old), f.get(new));
        if a != b {
            parts.push(format!("{} {} -> {}", f.key, f.show(a), f.show(b)));
        }
    }
    parts.join(", ")
}
