//! The solver thread: owns the simulation, takes `Control` commands from the UI, sends small
//! `Status` and `View` messages back over bounded channels, and hands particle frames to the
//! recording directly (never through the UI). A thin threaded wrapper over the synchronous
//! core: the core itself stays free of threads.

use std::path::PathBuf;

use crate::case::Case;
use crate::sph::{Drift, SchemeParams};

/// A command from the UI. Parameter edits are coalesced: the newest wins.
#[derive(Debug, Clone)]
pub enum Control {
    /// New dissipation parameters, applied at the next step.
    SetParams(SchemeParams),
    /// Start over with this case (a new resolution, eta or case file); a new recording.
    Restart(Box<Case>),
    Pause,
    Resume,
    /// One step, then pause.
    Step,
    Quit,
}

/// Where the run stands, sent a few times a second.
#[derive(Debug, Clone, Default)]
pub struct Status {
    pub case_name: String,
    pub case_file: PathBuf,
    pub dim: usize,
    pub particles: usize,
    pub step: u64,
    pub t: f64,
    pub t_end: f64,
    pub dt: f64,
    /// Solver steps per second over the last second of running.
    pub steps_per_s: f64,
    pub pairs_per_s: f64,
    pub frames_recorded: u64,
    pub frames_dropped: u64,
    pub params: SchemeParams,
    pub eta: f64,
    pub per_unit_length: i64,
    pub paused: bool,
    pub finished: bool,
    /// The blow-up or other error that stopped the run.
    pub error: Option<String>,
    /// L1 errors of rho, u, p, e against the exact solution (1D with an exact reference).
    pub l1: Option<[f64; 4]>,
    /// False once a wave of the exact solution has reached a domain end.
    pub exact_valid: bool,
    pub drift: Drift,
    /// Where the recording goes.
    pub recording: Option<String>,
}

/// A small picture of the fields for the terminal (a few thousand numbers at most).
#[derive(Debug, Clone)]
pub enum View {
    /// 1D: fluid particles sorted by x, and the exact solution on a fine grid if there is one.
    Profiles {
        x: Vec<f64>,
        /// rho, u, p, e per particle.
        fields: [Vec<f64>; 4],
        exact_x: Vec<f64>,
        exact: Option<[Vec<f64>; 4]>,
    },
    /// 2D: density binned on a `width x height` raster (row-major, `y` up, NaN where empty)
    /// over `[x_min, x_max] x [y_min, y_max]`, and the fluid particles near the positive x
    /// semi-axis (`|y| < dx`, x > 0) with rho, u, p, e.
    Plane {
        width: usize,
        height: usize,
        x_range: (f64, f64),
        y_range: (f64, f64),
        rho: Vec<f64>,
        axis_x: Vec<f64>,
        axis_fields: [Vec<f64>; 4],
    },
}

/// A message from the solver thread.
#[derive(Debug, Clone)]
pub enum Report {
    Status(Status),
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
}

/// The UI's side of the solver thread.
pub struct WorkerHandle {
    control: std::sync::mpsc::SyncSender<Control>,
    reports: std::sync::mpsc::Receiver<Report>,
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
