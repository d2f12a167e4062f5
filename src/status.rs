//! How a run stands and how it ended, in one vocabulary for the headless runner
//! (`headless`), the app's solver thread (`worker`) and what records a run (`frames`): the
//! solver thread's `Progress` reports and `View`s, a run's `Outcome`, and the `Observer` a
//! runner tells of each step. Below all three, so none of them imports another for these.

use std::path::PathBuf;

use serde::Serialize;

use crate::recording::RecordingOutcome;
use crate::sph::{AnySimulation, Drift, SchemeParams};
use crate::validation::Exact;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    Finished,
    BlowUp,
    Interrupted,
}

/// Where the run stands, sent a few times a second.
#[derive(Debug, Clone, Default)]
pub struct Progress {
    /// The id of the `worker::Control::Restart` this run came from (0: the first run), so a UI can drop what
    /// an older run reported after it asked for a new one.
    pub run: u64,
    pub case_name: String,
    pub case_file: PathBuf,
    pub dim: usize,
    pub particles: usize,
    /// Fluid particles, and those that took work in the last step (`sph::activity`).
    pub fluid: usize,
    pub active: usize,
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
    /// Shock offsets by side and the contact's offset, in lattice spacings (with `l1`).
    pub shocks: Vec<(String, f64)>,
    pub contact: Option<f64>,
    /// Seconds the solver has spent stepping this run.
    pub wall_s: f64,
    pub drift: Drift,
    /// Where the recording goes.
    pub recording: Option<String>,
    /// What keeps the recording from being whole now (a file that cannot be written, a viewer
    /// that cannot be reached); the solver runs on.
    pub recording_error: Option<String>,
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
    /// 2D: density binned on a `width x height` raster (row-major, `y` up, no holes: see
    /// `frames::raster`) over `[x_min, x_max] x [y_min, y_max]`, and the fluid particles near the positive x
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

/// Per-step observer (a recording, for instance); called after every step.
pub trait Observer {
    /// Before the first step.
    fn on_start(&mut self, _sim: &AnySimulation) {}
    fn on_step(&mut self, sim: &mut AnySimulation, exact: Option<&Exact>);
    fn on_end(
        &mut self,
        _sim: &mut AnySimulation,
        _exact: Option<&Exact>,
        _outcome: Outcome,
        _message: &str,
    ) {
    }
    /// After `on_end`: closes the recording and says how it came out, for `summary.json`.
    fn recording(&mut self) -> Option<RecordingOutcome> {
        None
    }
}

/// No observer.
pub struct NoObserver;
impl Observer for NoObserver {
    fn on_step(&mut self, _sim: &mut AnySimulation, _exact: Option<&Exact>) {}
}
