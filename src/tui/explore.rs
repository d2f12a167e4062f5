//! What the UI keeps of the runs it has seen, and the runs it makes by itself: the run table,
//! the ghosts of earlier runs on the charts, the rule that reruns a quick run after an edit,
//! and the one-parameter sweep (headless runs in the background over a coefficient's range).
//!
//! Pure state, but for [`spawn_sweep`], which the event loop calls when the app asks for a
//! sweep ([`crate::tui::App::take_sweep_request`]).

use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Sender;

use crate::case::Case;
use crate::headless::{self, RunOptions};
use crate::sph::params::{FIELDS, Field, FieldValue, SchemeParams};
use crate::status::NoObserver;
use crate::status::{Progress, View};
use crate::sweep::{self, Objective, Outcome, Point};

/// A run that reaches `t_end` within this many seconds is rerun at once after an edit (when
/// auto-rerun is on).
pub const QUICK_RUN_S: f64 = 2.0;
/// Ghosts the charts can show at most, and how many they show unless told.
pub const MAX_GHOSTS: usize = 3;
pub const DEFAULT_GHOSTS: usize = 1;
/// Values a one-parameter sweep runs.
pub const SWEEP_VALUES: usize = 11;

/// What a run is: its case, parameters, resolution and eta.
#[derive(Debug, Clone, PartialEq)]
pub struct Setup {
    pub case_name: String,
    pub params: SchemeParams,
    pub per_unit_length: i64,
    pub eta: f64,
}

impl Setup {
    pub fn of(case: &Case, params: &SchemeParams) -> Setup {
        Setup {
            case_name: case.name.clone(),
            params: *params,
            per_unit_length: case.resolution.per_unit_length,
            eta: case.kernel.eta,
        }
    }

    /// What differs from `base`, as `a_rho=0.6 res=800` (tags as the parameter panel's
    /// fields name them); empty when nothing does.
    pub fn changes_from(&self, base: &Setup) -> String {
        let mut parts = Vec::new();
        if self.case_name != base.case_name {
            parts.push(self.case_name.clone());
        }
        for f in FIELDS {
            let (a, b) = (f.get(&self.params), f.get(&base.params));
            if a != b {
                parts.push(match a {
                    FieldValue::Switch(on) => {
                        format!("{}={}", f.tag, if on { "on" } else { "off" })
                    }
                    _ => format!("{}={}", f.tag, f.show(a)),
                });
            }
        }
        if self.per_unit_length != base.per_unit_length {
            parts.push(format!("res={}", self.per_unit_length));
        }
        if self.eta != base.eta {
            parts.push(format!("eta={}", self.eta));
        }
        parts.join(" ")
    }
}

/// How a run of the UI ended (or that it has not).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunOutcome {
    Running,
    Finished,
    BlowUp,
    /// Replaced by another run before it reached `t_end`.
    Interrupted,
}

impl RunOutcome {
    pub fn label(self) -> &'static str {
        match self {
            RunOutcome::Running => "running",
            RunOutcome::Finished => "finished",
            RunOutcome::BlowUp => "blow-up",
            RunOutcome::Interrupted => "interrupted",
        }
    }
}

/// One row of the run table.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    /// The app's run id (0 for the first run).
    pub id: u64,
    pub setup: Setup,
    /// L1 of rho, u, p, e against the exact solution (1D), as the status line shows them.
    pub l1: Option<[f64; 4]>,
    /// Shock offsets by side and the contact's, in lattice spacings.
    pub shocks: Vec<(String, f64)>,
    pub contact: Option<f64>,
    pub steps: u64,
    pub t: f64,
    pub t_end: f64,
    /// Seconds the solver spent stepping this run.
    pub wall_s: f64,
    pub outcome: RunOutcome,
}

impl RunRecord {
    /// Seconds the run takes to reach `t_end`: measured once it has, estimated from its pace
    /// before.
    pub fn expected_s(&self) -> Option<f64> {
        match self.outcome {
            // No time measured yet: no estimate.
            _ if self.wall_s <= 0.0 => None,
            RunOutcome::Finished => Some(self.wall_s),
            RunOutcome::Running if self.t > 0.0 && self.t_end > 0.0 => {
                Some(self.wall_s * self.t_end / self.t)
            }
            _ => None,
        }
    }
}

/// The final picture of an earlier run: its profiles (1D) or +x axis profiles (2D).
#[derive(Debug, Clone, PartialEq)]
pub struct Ghost {
    pub setup: Setup,
    pub l1: Option<[f64; 4]>,
    pub x: Vec<f64>,
    pub fields: [Vec<f64>; 4],
}

impl Ghost {
    /// The ghost of a run from its last view.
    pub fn of(view: &View, setup: Setup, l1: Option<[f64; 4]>) -> Ghost {
        let (x, fields) = match view {
            View::Profiles { x, fields, .. } => (x.clone(), fields.clone()),
            View::Plane {
                axis_x,
                axis_fields,
                ..
            } => (axis_x.clone(), axis_fields.clone()),
        };
        Ghost {
            setup,
            l1,
            x,
            fields,
        }
    }

    /// The legend of field `k`'s ghost beside the run `current`: what the ghost changed, and
    /// its L1 when known.
    pub fn label(&self, current: &Setup, k: usize) -> String {
        let what = self.setup.changes_from(current);
        let what = if what.is_empty() {
            "same setup".to_string()
        } else {
            what
        };
        match self.l1.map(|l| l[k]).filter(|v| v.is_finite()) {
            Some(v) => format!("{what} L1 {v:.2e}"),
            None => what,
        }
    }
}

/// Every run since the UI started, and the ghosts of the last few.
#[derive(Debug, Clone)]
pub struct History {
    pub runs: Vec<RunRecord>,
    /// Newest first.
    pub ghosts: VecDeque<Ghost>,
    /// How many ghosts the charts show (0 to [`MAX_GHOSTS`]).
    pub show_ghosts: usize,
}

impl Default for History {
    fn default() -> Self {
        History {
            runs: Vec::new(),
            ghosts: VecDeque::new(),
            show_ghosts: DEFAULT_GHOSTS,
        }
    }
}

impl History {
    /// A new run `id` of `setup` starts; the one before it ends (interrupted if it had not
    /// finished) and its last view becomes the newest ghost.
    pub fn start(&mut self, id: u64, setup: Setup, last_view: Option<&View>) {
        if let Some(prev) = self.runs.last_mut() {
            if prev.outcome == RunOutcome::Running {
                prev.outcome = RunOutcome::Interrupted;
            }
            if let Some(v) = last_view {
                self.ghosts
                    .push_front(Ghost::of(v, prev.setup.clone(), prev.l1));
                self.ghosts.truncate(MAX_GHOSTS);
            }
        }
        self.runs.push(RunRecord {
            id,
            setup,
            l1: None,
            shocks: Vec::new(),
            contact: None,
            steps: 0,
            t: 0.0,
            t_end: 0.0,
            wall_s: 0.0,
            outcome: RunOutcome::Running,
        });
    }

    /// A status of run `status.run` arrived. A run replaced before the UI heard it end stays
    /// interrupted unless the status says it reached its end after all (the solver finishes
    /// a run before it takes the restart).
    pub fn update(&mut self, s: &Progress) {
        let Some(r) = self.runs.iter_mut().rev().find(|r| r.id == s.run) else {
            return;
        };
        if r.outcome == RunOutcome::Interrupted && !s.finished && s.error.is_none() {
            return;
        }
        r.steps = s.step;
        r.t = s.t;
        r.t_end = s.t_end;
        r.wall_s = s.wall_s;
        if s.l1.is_some() {
            r.l1 = s.l1;
            r.shocks = s.shocks.clone();
            r.contact = s.contact;
        }
        r.outcome = if s.error.is_some() {
            RunOutcome::BlowUp
        } else if s.finished {
            RunOutcome::Finished
        } else {
            RunOutcome::Running
        };
    }

    /// The run being solved.
    pub fn current(&self) -> Option<&RunRecord> {
        self.runs.last()
    }

    /// The ghosts to draw, newest first.
    pub fn shown_ghosts(&self) -> impl Iterator<Item = &Ghost> {
        self.ghosts.iter().take(self.show_ghosts)
    }

    /// Cycles how many ghosts are shown: 1, 3, 0, 1, ...
    pub fn cycle_ghosts(&mut self) {
        self.show_ghosts = match self.show_ghosts {
            0 => 1,
            1 => MAX_GHOSTS,
            _ => 0,
        };
    }
}

/// `n` evenly spaced values over `[lo, hi]`, each rounded as the sweep command rounds them.
pub fn values_over(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let n = n.max(2);
    (0..n)
        .map(|k| {
            let x = lo + (hi - lo) * k as f64 / (n - 1) as f64;
            sweep::number_text(x).parse().unwrap_or(x)
        })
        .collect()
}

/// What the event loop is asked to run: `field` of `case` at each of `values`.
#[derive(Debug, Clone)]
pub struct SweepRequest {
    pub id: u64,
    pub case: Case,
    pub field: &'static Field,
    pub values: Vec<f64>,
    /// Threads of the sweep's runs (those the live run does not need).
    pub threads: usize,
}

/// One finished point of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPoint {
    /// The sweep it belongs to, and its value's index.
    pub sweep: u64,
    pub index: usize,
    pub outcome: Outcome,
    /// L1 of rho against the case's reference (none for a run that did not finish).
    pub l1_rho: Option<f64>,
    pub message: Option<String>,
}

/// A sweep as the app shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepState {
    pub id: u64,
    pub field: &'static Field,
    pub case_name: String,
    pub values: Vec<f64>,
    pub results: Vec<Option<SweepPoint>>,
}

impl SweepState {
    pub fn new(req: &SweepRequest) -> SweepState {
        SweepState {
            id: req.id,
            field: req.field,
            case_name: req.case.name.clone(),
            values: req.values.clone(),
            results: vec![None; req.values.len()],
        }
    }

    /// Takes a point of this sweep (points of an older sweep are dropped).
    pub fn take(&mut self, p: SweepPoint) {
        if p.sweep == self.id
            && let Some(slot) = self.results.get_mut(p.index)
        {
            *slot = Some(p);
        }
    }

    pub fn done(&self) -> usize {
        self.results.iter().filter(|r| r.is_some()).count()
    }

    pub fn finished(&self) -> bool {
        self.done() == self.values.len()
    }

    /// `(index, value, L1)` of the least L1 so far.
    pub fn minimum(&self) -> Option<(usize, f64, f64)> {
        self.results
            .iter()
            .enumerate()
            .filter_map(|(k, r)| Some((k, self.values[k], r.as_ref()?.l1_rho?)))
            .filter(|p| p.2.is_finite())
            .min_by(|a, b| a.2.total_cmp(&b.2))
    }

    /// Values between the minimum's neighbours, for a closer look.
    pub fn zoomed(&self) -> Option<Vec<f64>> {
        let (k, _, _) = self.minimum()?;
        let lo = self.values[k.saturating_sub(1)];
        let hi = self.values[(k + 1).min(self.values.len() - 1)];
        (hi > lo).then(|| values_over(lo, hi, SWEEP_VALUES))
    }
}

/// A sweep running in the background; dropped or cancelled, it stops at its next step.
pub struct SweepHandle {
    pub id: u64,
    cancel: Arc<AtomicBool>,
}

impl SweepHandle {
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }
}

impl Drop for SweepHandle {
    fn drop(&mut self) {
        self.cancel();
    }
}

/// Runs the request's values one after the other on a thread of its own (each run headless,
/// on a rayon pool of `threads` threads) and sends each point as it finishes.
pub fn spawn_sweep(req: SweepRequest, tx: Sender<SweepPoint>) -> anyhow::Result<SweepHandle> {
    let cancel = Arc::new(AtomicBool::new(false));
    let handle = SweepHandle {
        id: req.id,
        cancel: cancel.clone(),
    };
    let metrics = sweep::metrics(req.case.reference.kind);
    let objective = Objective::parse(sweep::DEFAULT_OBJECTIVE, &metrics)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(req.threads.max(1))
        .build()?;
    std::thread::Builder::new()
        .name("sphview-sweep".into())
        .spawn(move || {
            for (index, &v) in req.values.iter().enumerate() {
                if cancel.load(Ordering::Relaxed) {
                    return;
                }
                let mut case = req.case.clone();
                let mut p = case.params();
                req.field.set(&mut p, FieldValue::Number(v));
                case.set_params(&p);
                let opts = RunOptions {
                    stop: Some(cancel.clone()),
                    quiet_warnings: true,
                    ..Default::default()
                };
                let res = pool.install(|| headless::run(&case, &opts, &mut NoObserver));
                if cancel.load(Ordering::Relaxed) {
                    return;
                }
                let point = match res.ok().and_then(|r| serde_json::to_value(&r.summary).ok()) {
                    Some(json) => {
                        let at = Point {
                            id: index.to_string(),
                            values: vec![v.to_string()],
                            overrides: Vec::new(),
                        };
                        let row = sweep::row_from_summary(&at, &json, &metrics, &objective);
                        SweepPoint {
                            sweep: req.id,
                            index,
                            outcome: row.outcome,
                            l1_rho: row.objective,
                            message: row.message,
                        }
                    }
                    None => SweepPoint {
                        sweep: req.id,
                        index,
                        outcome: Outcome::Error,
                        l1_rho: None,
                        message: Some("the run could not be done".into()),
                    },
                };
                if tx.send(point).is_err() {
                    return;
                }
            }
        })?;
    Ok(handle)
}

/// The grid reference along the +x semi-axis, at its time (the case's `t_end`).
#[derive(Debug, Clone, PartialEq)]
pub struct GridAxis {
    /// The request it answers.
    pub id: u64,
    pub x: Vec<f64>,
    /// rho, u, p, e.
    pub fields: [Vec<f64>; 4],
    pub t: f64,
}

/// Loads (or computes, then caches) a 2D case's grid reference on a thread of its own and
/// sends its +x profile.
pub fn spawn_grid_axis(id: u64, case: Case, tx: Sender<Result<GridAxis, String>>) {
    let spawned = std::thread::Builder::new()
        .name("sphview-grid".into())
        .spawn(move || {
            let (cells, quarter) = crate::grid::settings(&case);
            let dir = crate::grid::cache_dir();
            let msg = match crate::grid::cached_2d_with(&dir, &case, cells, quarter, &mut |_| {}) {
                Ok(c) => {
                    let (x, fields) = c.grid.axis_profile();
                    Ok(GridAxis {
                        id,
                        x,
                        fields,
                        t: c.grid.t,
                    })
                }
                Err(e) => Err(format!("grid reference of {}: {e:#}", case.name)),
            };
            let _ = tx.send(msg);
        });
    if let Err(e) = spawned {
        eprintln!("cannot start the grid reference's thread: {e}");
    }
}
