//! The terminal UI's state and the key -> `Action` mapping.
//!
//! House rules: a key becomes an `Action` through the pure function [`action_for`]; only
//! [`App::update`] changes the state; drawing (`ui.rs`) borrows `&App` read-only. Commands
//! for the solver thread collect in an outbox that the event loop drains with
//! [`App::flush_outbox`]. The outbox coalesces: one pending `SetParams` at most (the newest
//! edit wins), one pending `Restart`, one pending `Pause`/`Resume`, one pending `Step`.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};

use super::explore::{
    self, GridAxis, History, SWEEP_VALUES, Setup, SweepPoint, SweepRequest, SweepState,
};
use crate::case::{Case, ReferenceKind};
use crate::sph::params::{FIELDS, Field, FieldValue, Kind, SchemeParams};
use crate::status::{Progress, View};
use crate::worker::{Control, Report};

/// Lines the log keeps.
pub const LOG_LINES: usize = 200;
/// Step of `kernel.eta` and its fine step.
pub const ETA_STEP: f64 = 0.05;
pub const ETA_FINE_STEP: f64 = 0.01;
/// The range `Case::validate` allows for `kernel.eta`.
pub const ETA_MIN: f64 = 0.5;
pub const ETA_MAX: f64 = 3.0;
/// The range `Case::validate` allows for `resolution.per_unit_length`.
pub const RESOLUTION_MIN: i64 = 2;
pub const RESOLUTION_MAX: i64 = 1_000_000;
/// Longest value one may type.
pub const INPUT_MAX_CHARS: usize = 24;
/// Nominal time between two `Action::Tick`s (the event loop sends them).
pub const TICK_MS: u64 = 50;
/// How long a notice stays in the message line, in ticks (5 s).
pub const NOTICE_TICKS: u64 = 100;
/// After this many ticks without a `Progress` while running, the status line says so (3 s).
pub const STALE_TICKS: u64 = 60;

/// Every key binding, as shown by the help overlay (keys, what they do).
pub const HELP: &[(&str, &str)] = &[
    ("Up/Down, k/j", "select a parameter row"),
    (
        "Left/Right, h/l, -/+",
        "change: coef 0.1, eta 0.05, resolution /2 x2",
    ),
    (
        "Shift+Left/Right, H/L, </>",
        "fine: coef 0.01, eta 0.01, resolution 10%",
    ),
    ("Enter", "type a value / toggle / open the case list"),
    ("  0-9 . e -, Backspace", "while typing: edit the value"),
    ("  Enter / Esc", "while typing: apply / cancel"),
    ("space", "pause / resume the solver"),
    ("s", "single step (then paused)"),
    ("r", "restart the case with the current parameters"),
    ("c", "open the case list"),
    (
        "  Up/Down, Enter, Esc",
        "case list: select / load and restart / close",
    ),
    ("a", "auto-rerun on/off (runs under 2 s)"),
    ("g", "ghosts of earlier runs: 1, 3, none"),
    ("t", "table of this session's runs"),
    ("w", "sweep the selected coefficient"),
    ("  Enter, z, Esc", "sweep: adopt minimum / zoom in / cancel"),
    ("?", "this help (Esc or ? closes it)"),
    ("q, Esc, Ctrl-C", "quit"),
];

/// A row of the parameter panel: one per field of the scheme's table, then the case's
/// resolution and eta, and the case itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Row {
    Scheme(&'static Field),
    Resolution,
    Eta,
    Case,
}

/// How many rows the panel has.
const ROWS: usize = FIELDS.len() + 3;

impl Row {
    /// The panel's rows, top to bottom.
    pub const ALL: [Row; ROWS] = {
        let mut all = [Row::Case; ROWS];
        let mut i = 0;
        while i < FIELDS.len() {
            all[i] = Row::Scheme(&FIELDS[i]);
            i += 1;
        }
        all[i] = Row::Resolution;
        all[i + 1] = Row::Eta;
        all
    };

    /// The label shown in the panel (the case-file key).
    pub fn name(self) -> &'static str {
        match self {
            Row::Scheme(f) => f.key,
            Row::Resolution => "resolution",
            Row::Eta => "eta",
            Row::Case => "case",
        }
    }

    /// Rows whose value can be typed.
    pub fn is_numeric(self) -> bool {
        self.is_coefficient() || matches!(self, Row::Resolution | Row::Eta)
    }

    /// The scheme's dissipation coefficients.
    pub fn is_coefficient(self) -> bool {
        matches!(self, Row::Scheme(f) if f.is_coefficient())
    }

    /// What a value of this row may be, for messages.
    pub fn allowed(self) -> String {
        match self {
            Row::Scheme(f) => match f.kind {
                Kind::Coefficient { .. } => f.allowed(),
                Kind::Switch => "on or off".to_string(),
                Kind::Choice { labels } => labels.join(" or "),
            },
            Row::Resolution => {
                format!(
                    "a whole number of particles per unit length from {RESOLUTION_MIN} to {RESOLUTION_MAX}"
                )
            }
            Row::Eta => format!("a number in [{ETA_MIN}, {ETA_MAX}]"),
            Row::Case => "a case file under cases/".to_string(),
        }
    }

    /// The coefficient this row edits.
    pub fn coefficient(self, p: &SchemeParams) -> Option<f64> {
        match self {
            Row::Scheme(f) => match f.get(p) {
                FieldValue::Number(v) => Some(v),
                _ => None,
            },
            _ => None,
        }
    }
}

/// What the UI is doing: exactly one of these at a time.
#[derive(Debug, Clone, PartialEq)]
pub enum Mode {
    /// Selecting rows and changing values.
    Normal,
    /// Typing a value for a numeric row.
    Editing { row: Row, input: String },
    /// Picking a case file.
    CaseList {
        files: Vec<PathBuf>,
        selected: usize,
    },
    /// The help overlay.
    Help,
    /// The table of this session's runs.
    RunTable,
    /// The one-parameter sweep's plot (the sweep runs on while it is open).
    Sweep,
    /// The user asked to quit: the event loop ends.
    Quit,
}

/// Everything that can happen to the UI.
// `Report` is large (a `Progress`): an action lives for one `update` call, so no box.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Action {
    /// Previous row (or case file).
    Up,
    /// Next row (or case file).
    Down,
    /// Lower the selected value (`fine`: the small step).
    Decrease {
        fine: bool,
    },
    /// Raise the selected value.
    Increase {
        fine: bool,
    },
    /// Enter: start typing / toggle / open the case list; apply a typed value; load a case.
    Confirm,
    /// Esc in a sub-mode: cancel typing, close the case list or help.
    Cancel,
    /// A character typed into a value.
    Input(char),
    Backspace,
    TogglePause,
    Step,
    Restart,
    OpenCaseList,
    ToggleHelp,
    ToggleAutoRerun,
    CycleGhosts,
    OpenRunTable,
    /// Sweep the selected coefficient.
    StartSweep,
    /// Sweep again between the minimum's neighbours.
    Zoom,
    Quit,
    /// A message from the solver thread.
    Report(Report),
    /// A finished run of the one-parameter sweep.
    SweepPoint(SweepPoint),
    /// The grid reference along +x, once loaded (or why it could not be).
    GridAxis(Result<GridAxis, String>),
    /// Time passes (about every `TICK_MS`).
    Tick,
}

/// The key bindings: a pure function of the key and the mode.
pub fn action_for(key: KeyEvent, mode: &Mode) -> Option<Action> {
    if key.kind == KeyEventKind::Release {
        return None;
    }
    let ctrl = key.modifiers.contains(KeyModifiers::CONTROL);
    if ctrl {
        return match key.code {
            KeyCode::Char('c') | KeyCode::Char('C') => Some(Action::Quit),
            _ => None,
        };
    }
    let shift = key.modifiers.contains(KeyModifiers::SHIFT);
    match mode {
        Mode::Normal => Some(match key.code {
            KeyCode::Up | KeyCode::Char('k') => Action::Up,
            KeyCode::Down | KeyCode::Char('j') => Action::Down,
            KeyCode::Left => Action::Decrease { fine: shift },
            KeyCode::Right => Action::Increase { fine: shift },
            KeyCode::Char('h') | KeyCode::Char('-') => Action::Decrease { fine: false },
            KeyCode::Char('l') | KeyCode::Char('+') | KeyCode::Char('=') => {
                Action::Increase { fine: false }
            }
            KeyCode::Char('H') | KeyCode::Char('<') => Action::Decrease { fine: true },
            KeyCode::Char('L') | KeyCode::Char('>') => Action::Increase { fine: true },
            KeyCode::Enter => Action::Confirm,
            KeyCode::Char(' ') => Action::TogglePause,
            KeyCode::Char('s') => Action::Step,
            KeyCode::Char('r') => Action::Restart,
            KeyCode::Char('c') => Action::OpenCaseList,
            KeyCode::Char('?') => Action::ToggleHelp,
            KeyCode::Char('a') => Action::ToggleAutoRerun,
            KeyCode::Char('g') => Action::CycleGhosts,
            KeyCode::Char('t') => Action::OpenRunTable,
            KeyCode::Char('w') => Action::StartSweep,
            KeyCode::Char('q') | KeyCode::Esc => Action::Quit,
            _ => return None,
        }),
        Mode::RunTable => Some(match key.code {
            KeyCode::Esc | KeyCode::Char('q') | KeyCode::Char('t') => Action::Cancel,
            _ => return None,
        }),
        Mode::Sweep => Some(match key.code {
            KeyCode::Enter => Action::Confirm,
            KeyCode::Char('z') => Action::Zoom,
            KeyCode::Esc | KeyCode::Char('q') => Action::Cancel,
            _ => return None,
        }),
        Mode::Editing { .. } => Some(match key.code {
            KeyCode::Char(c) if c.is_ascii_digit() || ".eE-+".contains(c) => Action::Input(c),
            KeyCode::Backspace => Action::Backspace,
            KeyCode::Enter => Action::Confirm,
            KeyCode::Esc => Action::Cancel,
            _ => return None,
        }),
        Mode::CaseList { .. } => Some(match key.code {
            KeyCode::Up | KeyCode::Char('k') => Action::Up,
            KeyCode::Down | KeyCode::Char('j') => Action::Down,
            KeyCode::Enter => Action::Confirm,
            KeyCode::Esc | KeyCode::Char('q') | KeyCode::Char('c') => Action::Cancel,
            _ => return None,
        }),
        Mode::Help => Some(match key.code {
            KeyCode::Char('?') => Action::ToggleHelp,
            KeyCode::Esc | KeyCode::Char('q') => Action::Cancel,
            _ => return None,
        }),
        Mode::Quit => None,
    }
}

/// A line for the message bar.
#[derive(Debug, Clone, PartialEq)]
pub struct Notice {
    pub text: String,
    pub is_error: bool,
    /// The tick it was posted at.
    pub at_tick: u64,
}

/// The UI's state.
#[derive(Debug)]
pub struct App {
    /// The case as last (re)started, parameters included.
    case: Case,
    /// The dissipation parameters as shown (and last sent).
    params: SchemeParams,
    selected: usize,
    mode: Mode,
    status: Option<Progress>,
    view: Option<View>,
    log: VecDeque<String>,
    notice: Option<Notice>,
    outbox: VecDeque<Control>,
    /// Whether the user wants the solver paused (synced when the solver's state changes).
    paused: bool,
    ticks: u64,
    last_status_tick: u64,
    /// Id of the last restart asked for: reports of older runs are dropped.
    run_id: u64,
    cases_dir: PathBuf,
    /// The case as loaded (from the command line or the case list): what the run table and
    /// the ghosts name changes against.
    base: Setup,
    history: History,
    /// An edit reruns a quick run from t = 0 (on by default in 1D).
    auto_rerun: bool,
    sweep: Option<SweepState>,
    /// A sweep for the event loop to start.
    sweep_request: Option<SweepRequest>,
    sweeps: u64,
    /// The grid reference along +x (2D cases with one), and the request for it.
    grid_axis: Option<GridAxis>,
    grid_request: Option<(u64, Case)>,
    grid_id: u64,
}

impl App {
    /// The UI for a run of `case` (which the solver thread is already running).
    pub fn new(case: Case) -> App {
        let cases_dir = default_cases_dir(&case.source);
        let base = Setup::of(&case, &case.params());
        let mut history = History::default();
        history.start(0, base.clone(), None);
        let mut app = App {
            params: case.params(),
            auto_rerun: case.dim == 1,
            base,
            history,
            sweep: None,
            sweep_request: None,
            sweeps: 0,
            grid_axis: None,
            grid_request: None,
            grid_id: 0,
            case,
            selected: 0,
            mode: Mode::Normal,
            status: None,
            view: None,
            log: VecDeque::new(),
            notice: None,
            outbox: VecDeque::new(),
            paused: false,
            ticks: 0,
            last_status_tick: 0,
            run_id: 0,
            cases_dir,
        };
        app.ask_grid_axis();
        app
    }

    /// Lists case files under `dir` instead of the `cases/` the current case came from.
    pub fn with_cases_dir(mut self, dir: impl Into<PathBuf>) -> App {
        self.cases_dir = dir.into();
        self
    }

    pub fn case(&self) -> &Case {
        &self.case
    }
    pub fn params(&self) -> &SchemeParams {
        &self.params
    }
    pub fn selected_row(&self) -> Row {
        Row::ALL[self.selected.min(Row::ALL.len() - 1)]
    }
    pub fn mode(&self) -> &Mode {
        &self.mode
    }
    /// The latest status of the solver (of the current run).
    pub fn status(&self) -> Option<&Progress> {
        self.status.as_ref()
    }
    /// The latest picture of the fields (of the current run).
    pub fn view(&self) -> Option<&View> {
        self.view.as_ref()
    }
    /// The last `LOG_LINES` lines, oldest first.
    pub fn log(&self) -> impl DoubleEndedIterator<Item = &str> + ExactSizeIterator {
        self.log.iter().map(String::as_str)
    }
    /// The newest notice, if it is still fresh.
    pub fn notice(&self) -> Option<&Notice> {
        self.notice
            .as_ref()
            .filter(|n| self.ticks.saturating_sub(n.at_tick) < NOTICE_TICKS)
    }
    /// Commands waiting to be sent, oldest first.
    pub fn outbox(&self) -> impl ExactSizeIterator<Item = &Control> {
        self.outbox.iter()
    }
    pub fn paused(&self) -> bool {
        self.paused
    }
    pub fn should_quit(&self) -> bool {
        self.mode == Mode::Quit
    }
    pub fn ticks(&self) -> u64 {
        self.ticks
    }
    /// Ticks since the last `Progress` (or since the start / the last restart).
    pub fn ticks_since_status(&self) -> u64 {
        self.ticks.saturating_sub(self.last_status_tick)
    }
    pub fn cases_dir(&self) -> &Path {
        &self.cases_dir
    }
    /// The case as loaded, before any edit.
    pub fn base(&self) -> &Setup {
        &self.base
    }
    /// Every run of this session, and the ghosts of the last few.
    pub fn history(&self) -> &History {
        &self.history
    }
    /// What the current run is.
    pub fn setup(&self) -> Setup {
        Setup::of(&self.case, &self.params)
    }
    pub fn auto_rerun(&self) -> bool {
        self.auto_rerun
    }
    /// The one-parameter sweep, running or done.
    pub fn sweep(&self) -> Option<&SweepState> {
        self.sweep.as_ref()
    }
    /// The id of the sweep that should be running (none when it is done or cancelled: the
    /// event loop then drops its handle, which stops it).
    pub fn sweep_id(&self) -> Option<u64> {
        self.sweep.as_ref().filter(|s| !s.finished()).map(|s| s.id)
    }
    /// The sweep the user asked for, for the event loop to start.
    pub fn take_sweep_request(&mut self) -> Option<SweepRequest> {
        self.sweep_request.take()
    }
    /// The grid reference along +x, when the case has one and it has loaded.
    pub fn grid_axis(&self) -> Option<&GridAxis> {
        self.grid_axis.as_ref()
    }
    /// The case whose grid reference the event loop should load.
    pub fn take_grid_request(&mut self) -> Option<(u64, Case)> {
        self.grid_request.take()
    }

    /// Sends queued commands in order with `send` (false: the queue is full); stops at the
    /// first refusal and keeps it and the rest for the next call. Returns how many went.
    pub fn flush_outbox(&mut self, mut send: impl FnMut(Control) -> bool) -> usize {
        let mut sent = 0;
        while let Some(c) = self.outbox.front() {
            if !send(c.clone()) {
                break;
            }
            self.outbox.pop_front();
            sent += 1;
        }
        sent
    }

    /// The only place the state changes.
    pub fn update(&mut self, action: Action) {
        match action {
            Action::Report(r) => return self.on_report(r),
            Action::SweepPoint(p) => return self.on_sweep_point(p),
            Action::GridAxis(g) => return self.on_grid_axis(g),
            Action::Tick => {
                self.ticks += 1;
                return;
            }
            Action::Quit => {
                self.mode = Mode::Quit;
                self.push(Control::Quit);
                return;
            }
            _ => {}
        }
        match std::mem::replace(&mut self.mode, Mode::Normal) {
            Mode::Normal => self.update_normal(action),
            Mode::Editing { row, input } => self.update_editing(row, input, action),
            Mode::CaseList { files, selected } => self.update_case_list(files, selected, action),
            Mode::Help => {
                if !matches!(action, Action::ToggleHelp | Action::Cancel) {
                    self.mode = Mode::Help;
                }
            }
            Mode::RunTable => {
                if !matches!(action, Action::Cancel) {
                    self.mode = Mode::RunTable;
                }
            }
            Mode::Sweep => self.update_sweep(action),
            Mode::Quit => self.mode = Mode::Quit,
        }
    }

    fn update_normal(&mut self, action: Action) {
        let n = Row::ALL.len();
        let row = self.selected_row();
        match action {
            Action::Up => self.selected = (self.selected + n - 1) % n,
            Action::Down => self.selected = (self.selected + 1) % n,
            Action::Decrease { fine } => self.adjust(row, -1, fine),
            Action::Increase { fine } => self.adjust(row, 1, fine),
            Action::Confirm => match row {
                r if r.is_numeric() => {
                    self.mode = Mode::Editing {
                        row: r,
                        input: String::new(),
                    };
                }
                Row::Scheme(_) => self.adjust(row, 1, false),
                _ => self.open_case_list(),
            },
            Action::TogglePause => {
                self.paused = !self.paused;
                self.push(if self.paused {
                    Control::Pause
                } else {
                    Control::Resume
                });
                self.info(if self.paused { "pause" } else { "resume" });
            }
            Action::Step => {
                self.paused = true;
                self.push(Control::Step);
            }
            Action::Restart => {
                let case = self.case.clone();
                self.restart_with(case, "restart");
            }
            Action::OpenCaseList => self.open_case_list(),
            Action::ToggleHelp => self.mode = Mode::Help,
            Action::ToggleAutoRerun => {
                self.auto_rerun = !self.auto_rerun;
                self.info(if self.auto_rerun {
                    "auto-rerun on: an edit reruns a run that reaches t_end within 2 s from t = 0"
                } else {
                    "auto-rerun off: an edit applies to the running solver at its next step"
                });
            }
            Action::CycleGhosts => {
                self.history.cycle_ghosts();
                let n = self.history.show_ghosts;
                self.info(format!("ghosts: the last {n} run(s) stay on the charts"));
            }
            Action::OpenRunTable => self.mode = Mode::RunTable,
            Action::StartSweep => self.start_sweep(row, None),
            Action::Cancel
            | Action::Zoom
            | Action::Input(_)
            | Action::Backspace
            | Action::Quit
            | Action::Report(_)
            | Action::SweepPoint(_)
            | Action::GridAxis(_)
            | Action::Tick => {}
        }
    }

    fn update_editing(&mut self, row: Row, mut input: String, action: Action) {
        match action {
            Action::Input(c) => {
                if input.chars().count() < INPUT_MAX_CHARS {
                    input.push(c);
                }
                self.mode = Mode::Editing { row, input };
            }
            Action::Backspace => {
                input.pop();
                self.mode = Mode::Editing { row, input };
            }
            Action::Confirm => self.apply_typed(row, &input),
            Action::Cancel => self.info(format!("{}: edit cancelled", row.name())),
            _ => self.mode = Mode::Editing { row, input },
        }
    }

    fn update_case_list(&mut self, files: Vec<PathBuf>, selected: usize, action: Action) {
        let n = files.len().max(1);
        match action {
            Action::Up => {
                self.mode = Mode::CaseList {
                    selected: (selected + n - 1) % n,
                    files,
                }
            }
            Action::Down => {
                self.mode = Mode::CaseList {
                    selected: (selected + 1) % n,
                    files,
                }
            }
            Action::Confirm => {
                let Some(path) = files.get(selected).cloned() else {
                    return;
                };
                match Case::load(&path, &[]) {
                    Ok(case) => {
                        self.params = case.params();
                        self.base = Setup::of(&case, &case.params());
                        let what = format!("load {}", path.display());
                        self.restart_with(case, &what);
                        self.grid_axis = None;
                        self.ask_grid_axis();
                    }
                    Err(e) => {
                        self.error(format!("cannot load: {e}"));
                        self.mode = Mode::CaseList { files, selected };
                    }
                }
            }
            Action::Cancel => {}
            _ => self.mode = Mode::CaseList { files, selected },
        }
    }

    fn on_report(&mut self, report: Report) {
        match report {
            // Reports of an older run (sent before the worker saw the restart).
            Report::Progress(s) if s.run < self.run_id => self.history.update(&s),
            Report::View(_) if self.status.is_none() && self.run_id > 0 => {}
            Report::Progress(s) => {
                self.history.update(&s);
                // Follow the solver when its own state changes (a step ends in a pause, a
                // restart resumes); otherwise keep what the user last asked for.
                if self
                    .status
                    .as_ref()
                    .is_none_or(|prev| prev.paused != s.paused)
                {
                    self.paused = s.paused;
                }
                self.status = Some(s);
                self.last_status_tick = self.ticks;
            }
            Report::View(v) => self.view = Some(v),
            Report::Log(line) => self.push_log(line),
        }
    }

    /// Left/right on a row.
    fn adjust(&mut self, row: Row, dir: i32, fine: bool) {
        let d = f64::from(dir);
        match row {
            Row::Scheme(f) => match (f.kind, f.get(&self.params)) {
                (Kind::Coefficient { step, fine_step }, FieldValue::Number(old)) => {
                    let step = if fine { fine_step } else { step };
                    let (lo, hi) = f.range().unwrap_or((0.0, SchemeParams::MAX_COEFFICIENT));
                    let new = snap(old + d * step).clamp(lo, hi);
                    if new == old {
                        self.info(format!(
                            "{} is at its {} ({})",
                            row.name(),
                            if dir < 0 { "minimum" } else { "maximum" },
                            row.allowed()
                        ));
                    } else {
                        self.set_field(f, FieldValue::Number(new));
                    }
                }
                (_, FieldValue::Switch(on)) => self.set_field(f, FieldValue::Switch(!on)),
                (Kind::Choice { labels }, FieldValue::Choice(i)) => {
                    let n = labels.len().max(1);
                    let next = (if dir < 0 { i + n - 1 } else { i + 1 }) % n;
                    self.set_field(f, FieldValue::Choice(next));
                }
                _ => {}
            },
            Row::Resolution => {
                let old = self.case.resolution.per_unit_length;
                let new = if fine {
                    old.saturating_add(i64::from(dir) * (old / 10).max(1))
                } else if dir > 0 {
                    old.saturating_mul(2)
                } else {
                    old / 2
                }
                .max(RESOLUTION_MIN);
                if new == old {
                    self.info(format!("resolution is at its minimum {RESOLUTION_MIN}"));
                } else {
                    self.set_resolution(new);
                }
            }
            Row::Eta => {
                let step = if fine { ETA_FINE_STEP } else { ETA_STEP };
                let old = self.case.kernel.eta;
                let new = snap(old + d * step).clamp(ETA_MIN, ETA_MAX);
                if new == old {
                    self.info(format!(
                        "eta is at its {} ({})",
                        if dir < 0 { "minimum" } else { "maximum" },
                        Row::Eta.allowed()
                    ));
                } else {
                    self.set_eta(new);
                }
            }
            _ => self.open_case_list(),
        }
    }

    /// Enter after typing a value.
    fn apply_typed(&mut self, row: Row, input: &str) {
        let text = input.trim();
        let value = match text.parse::<f64>() {
            Ok(v) if v.is_finite() => v,
            _ => {
                return self.error(format!(
                    "{}: {text:?} is not a number; allowed: {}",
                    row.name(),
                    row.allowed()
                ));
            }
        };
        match row {
            Row::Scheme(f) if row.is_coefficient() => {
                if f.accepts(FieldValue::Number(value)) {
                    self.set_field(f, FieldValue::Number(value));
                } else {
                    self.error(format!(
                        "{} = {text} refused; allowed: {}",
                        row.name(),
                        row.allowed()
                    ));
                }
            }
            Row::Resolution => {
                if value.fract() == 0.0
                    && (RESOLUTION_MIN as f64..=RESOLUTION_MAX as f64).contains(&value)
                {
                    self.set_resolution(value as i64);
                } else {
                    self.error(format!(
                        "resolution = {text} refused; allowed: {}",
                        row.allowed()
                    ));
                }
            }
            Row::Eta => {
                if (ETA_MIN..=ETA_MAX).contains(&value) {
                    self.set_eta(value);
                } else {
                    self.error(format!("eta = {text} refused; allowed: {}", row.allowed()));
                }
            }
            _ => {}
        }
    }

    fn set_field(&mut self, f: &Field, v: FieldValue) {
        if !f.set(&mut self.params, v) {
            return;
        }
        // A new preset brings its kernel where the case leaves `eta` to the preset, as
        // `--set scheme.preset=...` does: a restart, since the kernel is fixed for a run.
        if f.key == "preset" && self.case.eta_from_preset {
            let eta = self.params.preset.eta(i64::from(self.case.dim));
            if eta != self.case.kernel.eta {
                let mut case = self.case.clone();
                case.kernel.eta = eta;
                let what = format!("preset {} (its eta {eta})", self.params.preset.label());
                return self.restart_with(case, &what);
            }
        }
        self.send_params();
    }

    fn send_params(&mut self) {
        if self.auto_rerun && self.quick_run() {
            let case = self.case.clone();
            let what = format!("rerun with {}", self.params.label());
            return self.restart_with(case, &what);
        }
        self.push(Control::SetParams(self.params));
        self.info(format!("set {}", self.params.label()));
    }

    /// Whether a run of the current case, resolution and eta reaches t_end quickly: the
    /// newest run of them that has finished, or the current one's pace so far.
    fn quick_run(&self) -> bool {
        let now = self.setup();
        self.history
            .runs
            .iter()
            .rev()
            .filter(|r| {
                r.setup.case_name == now.case_name
                    && r.setup.per_unit_length == now.per_unit_length
                    && r.setup.eta == now.eta
            })
            .find_map(|r| r.expected_s())
            .is_some_and(|s| s <= explore::QUICK_RUN_S)
    }

    /// Starts a sweep of `row`'s coefficient over its range (or over `values`).
    fn start_sweep(&mut self, row: Row, values: Option<Vec<f64>>) {
        let Row::Scheme(field) = row else {
            return self.error(format!(
                "w sweeps a scheme coefficient; {} is not one",
                row.name()
            ));
        };
        let Some((lo, hi)) = field.range() else {
            return self.error(format!(
                "w sweeps a coefficient; {} is {}",
                field.key,
                row.allowed()
            ));
        };
        if self.case.reference.kind == ReferenceKind::None {
            return self.error(format!(
                "{} has no reference (reference.kind = \"none\"): a sweep has no error to minimise",
                self.case.name
            ));
        }
        let values = values.unwrap_or_else(|| explore::values_over(lo, hi, SWEEP_VALUES));
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        // The threads the live run does not need: all once it has finished.
        let live_done = self
            .status
            .as_ref()
            .is_some_and(|s| s.finished || s.error.is_some());
        let threads = if live_done { cores } else { (cores - 1).max(1) };
        self.sweeps += 1;
        let mut case = self.case.clone();
        case.set_params(&self.params);
        let req = SweepRequest {
            id: self.sweeps,
            case,
            field,
            values,
            threads,
        };
        self.info(format!(
            "sweep of {} over [{}, {}]: {} headless runs of {} on {threads} thread(s); Esc cancels",
            field.key,
            req.values[0],
            req.values[req.values.len() - 1],
            req.values.len(),
            self.case.name
        ));
        self.sweep = Some(SweepState::new(&req));
        self.sweep_request = Some(req);
        self.mode = Mode::Sweep;
    }

    fn update_sweep(&mut self, action: Action) {
        match action {
            Action::Confirm => {
                let Some(s) = &self.sweep else {
                    return;
                };
                let Some((_, v, l1)) = s.minimum() else {
                    self.mode = Mode::Sweep;
                    return self.info("no run of the sweep has finished yet");
                };
                let field = s.field;
                self.sweep = None;
                self.info(format!(
                    "adopted {} = {v} (the sweep's least L1(rho), {l1:.3e})",
                    field.key
                ));
                if field.set(&mut self.params, FieldValue::Number(v)) {
                    self.send_params();
                }
            }
            Action::Zoom => {
                let zoomed = self
                    .sweep
                    .as_ref()
                    .and_then(|s| Some((s.field, s.zoomed()?)));
                match zoomed {
                    Some((field, values)) => self.start_sweep(Row::Scheme(field), Some(values)),
                    None => {
                        self.mode = Mode::Sweep;
                        self.info("nothing to zoom into yet");
                    }
                }
            }
            Action::Cancel => {
                if self.sweep_id().is_some() {
                    self.info("sweep cancelled");
                }
                self.sweep = None;
            }
            _ => self.mode = Mode::Sweep,
        }
    }

    fn on_sweep_point(&mut self, p: SweepPoint) {
        let Some(s) = &mut self.sweep else {
            return;
        };
        s.take(p);
        if s.finished() {
            let msg = match s.minimum() {
                Some((_, v, l1)) => format!(
                    "sweep of {} done: least L1(rho) {l1:.3e} at {} = {v}; Enter adopts it",
                    s.field.key, s.field.key
                ),
                None => format!("sweep of {} done: no run finished", s.field.key),
            };
            self.info(msg);
        }
    }

    /// Asks for the grid reference along +x when the case has one (2D).
    fn ask_grid_axis(&mut self) {
        if self.case.dim == 2 && self.case.reference.kind == ReferenceKind::Grid {
            self.grid_id += 1;
            self.grid_request = Some((self.grid_id, self.case.clone()));
            self.info(
                "grid reference: loading it for the +x profiles (computed once, then cached)",
            );
        }
    }

    fn on_grid_axis(&mut self, g: Result<GridAxis, String>) {
        match g {
            Ok(g) if g.id == self.grid_id => {
                self.info(format!("grid reference along +x loaded (t = {})", g.t));
                self.grid_axis = Some(g);
            }
            Ok(_) => {}
            Err(e) => self.error(e),
        }
    }

    fn set_resolution(&mut self, per_unit_length: i64) {
        let mut case = self.case.clone();
        case.resolution.per_unit_length = per_unit_length;
        self.restart_with(case, &format!("resolution {per_unit_length}"));
    }

    fn set_eta(&mut self, eta: f64) {
        let mut case = self.case.clone();
        case.kernel.eta = eta;
        // Named by the user now: a change of preset keeps it.
        case.eta_from_preset = false;
        self.restart_with(case, &format!("eta {eta}"));
    }

    /// Restarts with `case` and the current parameters, if the case is valid.
    fn restart_with(&mut self, mut case: Case, what: &str) {
        case.set_params(&self.params);
        if let Err(e) = case.validate() {
            return self.error(format!("{what} refused: {e}"));
        }
        let other_case = case.name != self.case.name
            || case.resolution.per_unit_length != self.case.resolution.per_unit_length
            || case.kernel.eta != self.case.kernel.eta;
        if other_case && self.sweep.take().is_some() {
            self.info("sweep cancelled: the case changed");
            if self.mode == Mode::Sweep {
                self.mode = Mode::Normal;
            }
        }
        self.case = case;
        self.run_id += 1;
        self.history
            .start(self.run_id, self.setup(), self.view.as_ref());
        self.push(Control::Restart(Box::new(self.case.clone()), self.run_id));
        // What the old run reported no longer applies, nor what it may still send.
        self.status = None;
        self.view = None;
        self.last_status_tick = self.ticks;
        self.info(format!(
            "{what}: restarting {} ({}D, {} per unit length, eta {})",
            self.case.name,
            self.case.dim,
            self.case.resolution.per_unit_length,
            self.case.kernel.eta
        ));
    }

    fn open_case_list(&mut self) {
        let files = case_files(&self.cases_dir);
        if files.is_empty() {
            return self.error(format!(
                "no *.toml case files under {}",
                self.cases_dir.display()
            ));
        }
        let selected = files
            .iter()
            .position(|f| same_file(f, &self.case.source))
            .unwrap_or(0);
        self.mode = Mode::CaseList { files, selected };
    }

    /// Queues a command, coalescing with what is already waiting.
    fn push(&mut self, c: Control) {
        match &c {
            Control::SetParams(_) => self.outbox.retain(|o| !matches!(o, Control::SetParams(_))),
            // The restart carries the current parameters and starts a fresh run.
            Control::Restart(..) => self.outbox.retain(|o| {
                !matches!(
                    o,
                    Control::Restart(..) | Control::SetParams(_) | Control::Step
                )
            }),
            Control::Pause | Control::Resume => self
                .outbox
                .retain(|o| !matches!(o, Control::Pause | Control::Resume)),
            Control::Step => {
                if self.outbox.iter().any(|o| matches!(o, Control::Step)) {
                    return;
                }
            }
            Control::Quit => {}
        }
        self.outbox.push_back(c);
    }

    fn push_log(&mut self, line: String) {
        while self.log.len() >= LOG_LINES {
            self.log.pop_front();
        }
        self.log.push_back(one_line(&line));
    }

    fn info(&mut self, text: impl Into<String>) {
        self.notify(text.into(), false);
    }

    fn error(&mut self, text: impl Into<String>) {
        self.notify(text.into(), true);
    }

    fn notify(&mut self, text: String, is_error: bool) {
        self.push_log(if is_error {
            format!("error: {text}")
        } else {
            text.clone()
        });
        self.notice = Some(Notice {
            text: one_line(&text),
            is_error,
            at_tick: self.ticks,
        });
    }
}

/// The text on one line, control characters (newlines, escapes) made spaces: the terminal
/// must only ever get printable text from messages.
fn one_line(s: &str) -> String {
    s.trim_end()
        .chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect()
}

/// Rounds away the float noise of repeated steps (0.7 + 0.1 -> 0.8, not 0.7999999999999999).
fn snap(v: f64) -> f64 {
    (v * 1e9).round() / 1e9
}

/// The `cases` folder a case file lives in (`cases/hard/x.toml` -> `cases`), else `./cases`.
fn default_cases_dir(source: &Path) -> PathBuf {
    source
        .ancestors()
        .skip(1)
        .find(|a| a.file_name().is_some_and(|n| n == "cases"))
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("cases"))
}

/// `*.toml` under `dir`, recursively, sorted.
pub fn case_files(dir: &Path) -> Vec<PathBuf> {
    fn walk(dir: &Path, depth: usize, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            let Ok(kind) = entry.file_type() else {
                continue;
            };
            if kind.is_dir() && depth < 8 {
                walk(&path, depth + 1, out);
            } else if kind.is_file() && path.extension().is_some_and(|e| e == "toml") {
                out.push(path);
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, 0, &mut out);
    out.sort();
    out
}

fn same_file(a: &Path, b: &Path) -> bool {
    a == b
        || match (a.canonicalize(), b.canonicalize()) {
            (Ok(x), Ok(y)) => x == y,
            _ => false,
        }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sph::MassFluxField;

    fn case_path(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("cases")
            .join(name)
    }

    fn load(name: &str) -> Case {
        Case::load(&case_path(name), &[]).expect("case loads")
    }

    fn air() -> App {
        App::new(load("air-air.toml"))
    }

    fn key(app: &mut App, code: KeyCode, modifiers: KeyModifiers) {
        if let Some(a) = action_for(KeyEvent::new(code, modifiers), app.mode()) {
            app.update(a);
        }
    }

    fn press(app: &mut App, code: KeyCode) {
        key(app, code, KeyModifiers::NONE);
    }

    fn type_str(app: &mut App, s: &str) {
        for c in s.chars() {
            press(app, KeyCode::Char(c));
        }
    }

    /// The row of a scheme field.
    fn scheme(key: &str) -> Row {
        Row::ALL
            .into_iter()
            .find(|r| r.name() == key)
            .unwrap_or_else(|| panic!("no row {key}"))
    }

    fn select(app: &mut App, row: Row) {
        for _ in 0..Row::ALL.len() {
            if app.selected_row() == row {
                return;
            }
            press(app, KeyCode::Down);
        }
        panic!("row {row:?} not reachable");
    }

    fn outbox(app: &App) -> Vec<Control> {
        app.outbox().cloned().collect()
    }

    fn last_log(app: &App) -> String {
        app.log().last().unwrap_or_default().to_string()
    }

    fn the_restart(app: &App) -> Case {
        let mut restarts = app.outbox().filter_map(|c| match c {
            Control::Restart(c, _) => Some((**c).clone()),
            _ => None,
        });
        let c = restarts.next().expect("a Restart in the outbox");
        assert!(restarts.next().is_none(), "one Restart only");
        c
    }

    fn the_set_params(app: &App) -> SchemeParams {
        let sets: Vec<SchemeParams> = app
            .outbox()
            .filter_map(|c| match c {
                Control::SetParams(p) => Some(*p),
                _ => None,
            })
            .collect();
        assert_eq!(
            sets.len(),
            1,
            "exactly one pending SetParams: {:?}",
            outbox(app)
        );
        sets[0]
    }

    #[test]
    fn right_on_alpha_rho_raises_it_and_sends_set_params() {
        let mut app = air();
        assert_eq!(app.selected_row(), scheme("alpha_rho"));
        assert_eq!(app.params().alpha_rho, 0.5);
        press(&mut app, KeyCode::Right);
        assert_eq!(app.params().alpha_rho, 0.6);
        assert_eq!(the_set_params(&app).alpha_rho, 0.6);
        // 'l' and '+' do the same, '-' and 'h' go back.
        press(&mut app, KeyCode::Char('l'));
        press(&mut app, KeyCode::Char('+'));
        assert_eq!(app.params().alpha_rho, 0.8);
        press(&mut app, KeyCode::Char('-'));
        press(&mut app, KeyCode::Char('h'));
        press(&mut app, KeyCode::Left);
        assert_eq!(app.params().alpha_rho, 0.5);
        // The edits coalesced into one SetParams holding the newest value.
        assert_eq!(the_set_params(&app).alpha_rho, 0.5);
    }

    #[test]
    fn fine_steps_with_shift_and_upper_case() {
        let mut app = air();
        key(&mut app, KeyCode::Right, KeyModifiers::SHIFT);
        assert_eq!(app.params().alpha_rho, 0.51);
        press(&mut app, KeyCode::Char('L'));
        press(&mut app, KeyCode::Char('>'));
        assert_eq!(app.params().alpha_rho, 0.53);
        press(&mut app, KeyCode::Char('H'));
        press(&mut app, KeyCode::Char('<'));
        key(&mut app, KeyCode::Left, KeyModifiers::SHIFT);
        assert_eq!(app.params().alpha_rho, 0.5);
    }

    #[test]
    fn coefficients_clamp_at_zero_and_max() {
        let mut app = air();
        for _ in 0..8 {
            press(&mut app, KeyCode::Left);
            assert!(app.params().alpha_rho >= 0.0);
        }
        assert_eq!(app.params().alpha_rho, 0.0);
        assert_eq!(the_set_params(&app).alpha_rho, 0.0);
        assert!(last_log(&app).contains("minimum"), "{}", last_log(&app));

        press(&mut app, KeyCode::Enter);
        type_str(&mut app, "9.95");
        press(&mut app, KeyCode::Enter);
        assert_eq!(app.params().alpha_rho, 9.95);
        press(&mut app, KeyCode::Right);
        assert_eq!(app.params().alpha_rho, SchemeParams::MAX_COEFFICIENT);
        press(&mut app, KeyCode::Right);
        assert_eq!(app.params().alpha_rho, SchemeParams::MAX_COEFFICIENT);
        assert_eq!(
            the_set_params(&app).alpha_rho,
            SchemeParams::MAX_COEFFICIENT
        );
        assert!(last_log(&app).contains("maximum"));
    }

    #[test]
    fn every_coefficient_row_edits_its_own_field() {
        let mut app = air();
        let before = *app.params();
        for row in Row::ALL.into_iter().filter(|r| r.is_coefficient()) {
            select(&mut app, row);
            press(&mut app, KeyCode::Enter);
            type_str(&mut app, "0.25");
            press(&mut app, KeyCode::Enter);
            assert_eq!(row.coefficient(app.params()), Some(0.25), "{row:?}");
        }
        let p = the_set_params(&app);
        assert_eq!(
            [
                p.alpha_rho,
                p.beta_rho,
                p.alpha_v,
                p.beta_v,
                p.alpha_e,
                p.beta_e
            ],
            [0.25; 6]
        );
        assert_eq!(p.mass_flux_in_energy, before.mass_flux_in_energy);
    }

    #[test]
    fn typing_a_value_sets_it() {
        let mut app = air();
        press(&mut app, KeyCode::Enter);
        assert!(matches!(
            app.mode(),
            Mode::Editing { row, .. } if *row == scheme("alpha_rho")
        ));
        type_str(&mut app, "0.255");
        press(&mut app, KeyCode::Backspace);
        assert_eq!(
            app.mode(),
            &Mode::Editing {
                row: scheme("alpha_rho"),
                input: "0.25".into()
            }
        );
        press(&mut app, KeyCode::Enter);
        assert_eq!(app.mode(), &Mode::Normal);
        assert_eq!(app.params().alpha_rho, 0.25);
        assert_eq!(the_set_params(&app).alpha_rho, 0.25);
        // Exponents are fine too.
        press(&mut app, KeyCode::Enter);
        type_str(&mut app, "2.5e-1");
        press(&mut app, KeyCode::Enter);
        assert_eq!(app.params().alpha_rho, 0.25);
    }

    #[test]
    fn typing_garbage_changes_nothing_and_names_the_range() {
        let mut app = air();
        let before = *app.params();
        press(&mut app, KeyCode::Enter);
        type_str(&mut app, "abc");
        press(&mut app, KeyCode::Enter);
        assert_eq!(app.mode(), &Mode::Normal);
        assert_eq!(*app.params(), before);
        assert_eq!(app.outbox().len(), 0);
        let msg = last_log(&app);
        assert!(msg.contains("[0, 10]"), "{msg}");
        assert!(app.notice().is_some_and(|n| n.is_error));

        for bad in ["1e", "-0.5", "11", "--1", "."] {
            press(&mut app, KeyCode::Enter);
            type_str(&mut app, bad);
            press(&mut app, KeyCode::Enter);
            assert_eq!(*app.params(), before, "{bad}");
            assert!(
                last_log(&app).contains("[0, 10]"),
                "{bad}: {}",
                last_log(&app)
            );
        }
        assert_eq!(app.outbox().len(), 0);
    }

    #[test]
    fn escape_cancels_typing() {
        let mut app = air();
        press(&mut app, KeyCode::Enter);
        type_str(&mut app, "0.9");
        press(&mut app, KeyCode::Esc);
        assert_eq!(app.mode(), &Mode::Normal);
        assert_eq!(app.params().alpha_rho, 0.5);
        assert_eq!(app.outbox().len(), 0);
        assert!(!app.should_quit());
    }

    #[test]
    fn resolution_doubles_and_halves_with_a_restart() {
        let mut app = air();
        press(&mut app, KeyCode::Right); // alpha_rho 0.6: the restart must keep it
        select(&mut app, Row::Resolution);
        press(&mut app, KeyCode::Right);
        let c = the_restart(&app);
        assert_eq!(c.resolution.per_unit_length, 800);
        assert_eq!(c.params().alpha_rho, 0.6);
        assert_eq!(app.case().resolution.per_unit_length, 800);
        // The restart subsumed the pending SetParams.
        assert!(!app.outbox().any(|c| matches!(c, Control::SetParams(_))));
        press(&mut app, KeyCode::Left);
        press(&mut app, KeyCode::Left);
        assert_eq!(the_restart(&app).resolution.per_unit_length, 200);
    }

    #[test]
    fn resolution_clamps_at_two() {
        let mut app = air();
        select(&mut app, Row::Resolution);
        press(&mut app, KeyCode::Enter);
        type_str(&mut app, "3");
        press(&mut app, KeyCode::Enter);
        assert_eq!(the_restart(&app).resolution.per_unit_length, 3);
        app.flush_outbox(|_| true);
        press(&mut app, KeyCode::Left);
        assert_eq!(the_restart(&app).resolution.per_unit_length, 2);
        app.flush_outbox(|_| true);
        press(&mut app, KeyCode::Left);
        assert_eq!(app.outbox().len(), 0);
        assert_eq!(app.case().resolution.per_unit_length, 2);
        // Typed values outside the range or not whole are refused.
        for bad in ["1", "2.5", "2000000"] {
            press(&mut app, KeyCode::Enter);
            type_str(&mut app, bad);
            press(&mut app, KeyCode::Enter);
            assert_eq!(app.outbox().len(), 0, "{bad}");
            assert!(
                last_log(&app).contains("from 2 to 1000000"),
                "{}",
                last_log(&app)
            );
        }
    }

    #[test]
    fn a_resolution_the_case_refuses_does_not_restart() {
        let mut app = App::new(load("chamber-air-air.toml"));
        select(&mut app, Row::Resolution);
        press(&mut app, KeyCode::Enter);
        type_str(&mut app, "5000");
        press(&mut app, KeyCode::Enter);
        assert_eq!(app.outbox().len(), 0);
        assert_eq!(app.case().resolution.per_unit_length, 50);
        let msg = last_log(&app);
        assert!(msg.contains("resolution.per_unit_length"), "{msg}");
        assert!(msg.contains("particles"), "{msg}");
    }

    #[test]
    fn a_change_of_preset_brings_its_eta_where_the_case_names_none() {
        use crate::sph::params::Preset;
        // air-air.toml names the study preset and leaves eta to it: 1.2.
        let mut app = air();
        assert!(app.case().eta_from_preset);
        assert_eq!(app.case().kernel.eta, 1.2);
        select(&mut app, scheme("preset"));
        press(&mut app, KeyCode::Right);
        assert_eq!(app.params().preset, Preset::Robust);
        // The robust preset's 1D kernel, as `--set scheme.preset=robust` gives: a restart.
        let c = the_restart(&app);
        assert_eq!(c.kernel.eta, Preset::Robust.eta(1));
        assert_ne!(c.kernel.eta, 1.2);
        assert_eq!(c.scheme.preset, Preset::Robust);
        app.flush_outbox(|_| true);
        // An eta the user set stays through a change of preset: parameters only.
        select(&mut app, Row::Eta);
        press(&mut app, KeyCode::Right);
        let named = app.case().kernel.eta;
        app.flush_outbox(|_| true);
        select(&mut app, scheme("preset"));
        press(&mut app, KeyCode::Right);
        assert_eq!(app.params().preset, Preset::Study);
        assert_eq!(the_set_params(&app).preset, Preset::Study);
        assert_eq!(app.case().kernel.eta, named);
        // A file that names its eta keeps it (the chamber's 1.2, either preset).
        let mut app = App::new(load("chamber-air-air.toml"));
        assert!(!app.case().eta_from_preset);
        select(&mut app, scheme("preset"));
        press(&mut app, KeyCode::Right);
        assert_eq!(the_set_params(&app).preset, Preset::Robust);
        assert_eq!(app.case().kernel.eta, 1.2);
    }

    #[test]
    fn eta_steps_clamps_and_refuses_out_of_range() {
        let mut app = air();
        select(&mut app, Row::Eta);
        press(&mut app, KeyCode::Right);
        let c = the_restart(&app);
        assert_eq!(c.kernel.eta, 1.25);
        assert_eq!(app.case().kernel.eta, 1.25);
        app.flush_outbox(|_| true);

        press(&mut app, KeyCode::Enter);
        type_str(&mut app, "3.5");
        press(&mut app, KeyCode::Enter);
        assert_eq!(app.outbox().len(), 0);
        assert_eq!(app.case().kernel.eta, 1.25);
        assert!(last_log(&app).contains("[0.5, 3]"), "{}", last_log(&app));

        press(&mut app, KeyCode::Enter);
        type_str(&mut app, "2.98");
        press(&mut app, KeyCode::Enter);
        assert_eq!(the_restart(&app).kernel.eta, 2.98);
        app.flush_outbox(|_| true);
        press(&mut app, KeyCode::Right);
        assert_eq!(the_restart(&app).kernel.eta, 3.0);
        app.flush_outbox(|_| true);
        press(&mut app, KeyCode::Right);
        assert_eq!(app.outbox().len(), 0);
        assert_eq!(app.case().kernel.eta, 3.0);
    }

    #[test]
    fn toggles_flip_and_send() {
        let mut app = air();
        select(&mut app, scheme("mass_flux_in_energy"));
        press(&mut app, KeyCode::Enter);
        assert!(app.params().mass_flux_in_energy);
        assert!(the_set_params(&app).mass_flux_in_energy);
        select(&mut app, scheme("mass_flux_field"));
        press(&mut app, KeyCode::Right);
        assert_eq!(app.params().mass_flux_field, MassFluxField::N);
        let p = the_set_params(&app);
        assert_eq!(p.mass_flux_field, MassFluxField::N);
        assert!(p.mass_flux_in_energy);
        press(&mut app, KeyCode::Left);
        assert_eq!(app.params().mass_flux_field, MassFluxField::Rho);
    }

    #[test]
    fn space_toggles_pause() {
        let mut app = air();
        press(&mut app, KeyCode::Char(' '));
        assert!(app.paused());
        assert!(matches!(outbox(&app)[..], [Control::Pause]));
        app.flush_outbox(|_| true);
        press(&mut app, KeyCode::Char(' '));
        assert!(!app.paused());
        assert!(matches!(outbox(&app)[..], [Control::Resume]));
        // Unsent, a second toggle replaces the first.
        press(&mut app, KeyCode::Char(' '));
        assert!(matches!(outbox(&app)[..], [Control::Pause]));
    }

    #[test]
    fn step_and_restart_keys() {
        let mut app = air();
        press(&mut app, KeyCode::Char('s'));
        press(&mut app, KeyCode::Char('s'));
        assert!(matches!(outbox(&app)[..], [Control::Step]));
        assert!(app.paused());
        app.flush_outbox(|_| true);
        press(&mut app, KeyCode::Right);
        press(&mut app, KeyCode::Char('r'));
        let c = the_restart(&app);
        assert_eq!(c.params().alpha_rho, 0.6);
        assert_eq!(c.resolution.per_unit_length, 400);
        assert_eq!(app.outbox().len(), 1);
    }

    #[test]
    fn help_opens_and_closes() {
        let mut app = air();
        press(&mut app, KeyCode::Char('?'));
        assert_eq!(app.mode(), &Mode::Help);
        // Other keys do nothing under the help.
        press(&mut app, KeyCode::Right);
        assert_eq!(app.params().alpha_rho, 0.5);
        press(&mut app, KeyCode::Char('?'));
        assert_eq!(app.mode(), &Mode::Normal);
        press(&mut app, KeyCode::Char('?'));
        press(&mut app, KeyCode::Esc);
        assert_eq!(app.mode(), &Mode::Normal);
        assert!(!app.should_quit());
    }

    #[test]
    fn quit_keys() {
        for (code, mods) in [
            (KeyCode::Char('q'), KeyModifiers::NONE),
            (KeyCode::Esc, KeyModifiers::NONE),
            (KeyCode::Char('c'), KeyModifiers::CONTROL),
        ] {
            let mut app = air();
            assert!(!app.should_quit());
            key(&mut app, code, mods);
            assert!(app.should_quit(), "{code:?}");
            assert!(matches!(outbox(&app)[..], [Control::Quit]));
        }
        // Ctrl-C quits while typing too; plain 'q' there is not a digit and does nothing.
        let mut app = air();
        press(&mut app, KeyCode::Enter);
        press(&mut app, KeyCode::Char('q'));
        assert!(!app.should_quit());
        key(&mut app, KeyCode::Char('c'), KeyModifiers::CONTROL);
        assert!(app.should_quit());
    }

    #[test]
    fn action_for_ignores_releases_and_unknown_keys() {
        let release = KeyEvent::new_with_kind(
            KeyCode::Char('q'),
            KeyModifiers::NONE,
            KeyEventKind::Release,
        );
        assert!(action_for(release, &Mode::Normal).is_none());
        let k = |c| KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE);
        assert!(action_for(k('x'), &Mode::Normal).is_none());
        let editing = Mode::Editing {
            row: Row::Eta,
            input: String::new(),
        };
        assert!(action_for(k('x'), &editing).is_none());
        assert!(matches!(
            action_for(k('7'), &editing),
            Some(Action::Input('7'))
        ));
        assert!(matches!(
            action_for(k('e'), &editing),
            Some(Action::Input('e'))
        ));
        assert!(action_for(k('q'), &Mode::Quit).is_none());
    }

    #[test]
    fn unsent_set_params_stays_single_and_newest_wins() {
        let mut app = air();
        press(&mut app, KeyCode::Right);
        // The queue is full: nothing goes, the edit stays.
        assert_eq!(app.flush_outbox(|_| false), 0);
        assert_eq!(the_set_params(&app).alpha_rho, 0.6);
        press(&mut app, KeyCode::Right);
        assert_eq!(app.flush_outbox(|_| false), 0);
        assert_eq!(the_set_params(&app).alpha_rho, 0.7);
        let mut sent = Vec::new();
        assert_eq!(
            app.flush_outbox(|c| {
                sent.push(c);
                true
            }),
            1
        );
        assert!(matches!(sent[..], [Control::SetParams(p)] if p.alpha_rho == 0.7));
        assert_eq!(app.outbox().len(), 0);
    }

    #[test]
    fn flush_keeps_order_and_stops_at_the_first_refusal() {
        let mut app = air();
        press(&mut app, KeyCode::Char(' '));
        press(&mut app, KeyCode::Right);
        let mut calls = 0;
        app.flush_outbox(|_| {
            calls += 1;
            calls == 1
        });
        assert_eq!(calls, 2);
        assert!(matches!(outbox(&app)[..], [Control::SetParams(_)]));
    }

    #[test]
    fn case_list_loads_a_case_and_restarts() {
        let mut app = air();
        select(&mut app, Row::Case);
        press(&mut app, KeyCode::Enter);
        let Mode::CaseList { files, selected } = app.mode().clone() else {
            panic!("not in the case list: {:?}", app.mode());
        };
        assert!(files.iter().any(|f| f.ends_with("air-air.toml")));
        assert!(
            files[selected].ends_with("air-air.toml"),
            "current case preselected"
        );
        let target = files
            .iter()
            .position(|f| f.ends_with("chamber-air-air.toml"))
            .expect("chamber listed");
        while !matches!(app.mode(), Mode::CaseList { selected, .. } if *selected == target) {
            press(&mut app, KeyCode::Char('j'));
        }
        press(&mut app, KeyCode::Enter);
        assert_eq!(app.mode(), &Mode::Normal);
        assert_eq!(app.case().name, "chamber-air-air");
        assert_eq!(app.case().dim, 2);
        assert_eq!(the_restart(&app).name, "chamber-air-air");
        // The shown parameters are the new case's.
        assert_eq!(*app.params(), app.case().params());
    }

    #[test]
    fn case_list_shows_a_load_error_and_stays_open() {
        let dir = std::env::temp_dir().join(format!("sphview-tui-cases-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        std::fs::write(dir.join("sub").join("bad.toml"), "name = \"x\"\ndim = 7\n").unwrap();
        std::fs::write(dir.join("notes.txt"), "not a case").unwrap();
        let mut app = air().with_cases_dir(&dir);
        press(&mut app, KeyCode::Char('c'));
        let Mode::CaseList { files, .. } = app.mode().clone() else {
            panic!("not in the case list");
        };
        assert_eq!(files, vec![dir.join("sub").join("bad.toml")]);
        press(&mut app, KeyCode::Enter);
        assert!(matches!(app.mode(), Mode::CaseList { .. }));
        assert_eq!(app.outbox().len(), 0);
        assert_eq!(app.case().name, "air-air");
        assert!(last_log(&app).contains("bad.toml"), "{}", last_log(&app));
        press(&mut app, KeyCode::Esc);
        assert_eq!(app.mode(), &Mode::Normal);
        std::fs::remove_dir_all(&dir).ok();
    }

    /// After a restart, what the old run still sends (its status, its view) is dropped until
    /// the new run's first status arrives.
    #[test]
    fn reports_of_the_run_before_a_restart_are_dropped() {
        let mut app = air();
        let view = || {
            Report::View(View::Profiles {
                x: vec![0.5],
                fields: Default::default(),
                exact_x: vec![],
                exact: None,
            })
        };
        app.update(Action::Report(Report::Progress(Progress {
            step: 900,
            ..Default::default()
        })));
        press(&mut app, KeyCode::Char('r'));
        let id = match app.outbox().last().cloned() {
            Some(Control::Restart(_, id)) => id,
            other => panic!("expected a restart, got {other:?}"),
        };
        assert_eq!(id, 1);
        assert!(app.status().is_none());
        app.update(Action::Report(Report::Progress(Progress {
            run: 0,
            step: 901,
            ..Default::default()
        })));
        app.update(Action::Report(view()));
        assert!(app.status().is_none() && app.view().is_none());
        app.update(Action::Report(Report::Progress(Progress {
            run: 1,
            step: 3,
            ..Default::default()
        })));
        app.update(Action::Report(view()));
        assert_eq!(app.status().map(|s| s.step), Some(3));
        assert!(app.view().is_some());
    }

    #[test]
    fn reports_update_status_view_and_log() {
        let mut app = air();
        app.update(Action::Report(Report::Progress(Progress {
            paused: true,
            step: 7,
            ..Default::default()
        })));
        assert!(app.paused());
        assert_eq!(app.status().map(|s| s.step), Some(7));
        // The user resumes; a status sent before the solver saw it does not undo that.
        press(&mut app, KeyCode::Char(' '));
        assert!(!app.paused());
        app.update(Action::Report(Report::Progress(Progress {
            paused: true,
            step: 8,
            ..Default::default()
        })));
        assert!(!app.paused());
        for i in 0..(LOG_LINES + 50) {
            app.update(Action::Report(Report::Log(format!("line {i}"))));
        }
        assert_eq!(app.log().len(), LOG_LINES);
        assert_eq!(
            app.log().last(),
            Some(format!("line {}", LOG_LINES + 49).as_str())
        );
        app.update(Action::Report(Report::View(View::Profiles {
            x: vec![],
            fields: Default::default(),
            exact_x: vec![],
            exact: None,
        })));
        assert!(app.view().is_some());
        // A restart forgets the old run's status and view.
        press(&mut app, KeyCode::Char('r'));
        assert!(app.status().is_none() && app.view().is_none());
    }

    #[test]
    fn log_lines_are_single_printable_lines() {
        let mut app = air();
        app.update(Action::Report(Report::Log("a\nb\x1b[2Jc\r\n".into())));
        assert_eq!(app.log().last(), Some("a b [2Jc"));
    }

    #[test]
    fn notices_expire_with_ticks() {
        let mut app = air();
        press(&mut app, KeyCode::Right);
        assert!(app.notice().is_some());
        for _ in 0..NOTICE_TICKS {
            app.update(Action::Tick);
        }
        assert!(app.notice().is_none());
        assert_eq!(app.ticks_since_status(), NOTICE_TICKS);
    }

    #[test]
    fn cases_dir_is_found_from_the_case_file() {
        assert_eq!(
            default_cases_dir(Path::new("cases/hard/x.toml")),
            PathBuf::from("cases")
        );
        assert_eq!(
            default_cases_dir(Path::new("/a/cases/y.toml")),
            PathBuf::from("/a/cases")
        );
        assert_eq!(
            default_cases_dir(Path::new("y.toml")),
            PathBuf::from("cases")
        );
    }

    /// A status of run `run` of `app`'s case.
    fn run_status(app: &App, run: u64, t: f64, wall_s: f64, finished: bool) -> Progress {
        Progress {
            run,
            case_name: app.case().name.clone(),
            t,
            t_end: app.case().time.t_end,
            step: 10,
            wall_s,
            finished,
            params: *app.params(),
            per_unit_length: app.case().resolution.per_unit_length,
            eta: app.case().kernel.eta,
            l1: Some([2e-3, 3e-3, 4e-3, 5e-3]),
            shocks: vec![("right".into(), 0.7)],
            contact: Some(-0.6),
            ..Default::default()
        }
    }

    fn profile_view(level: f64) -> View {
        View::Profiles {
            x: vec![0.0, 0.5, 1.0],
            fields: [vec![level; 3], vec![0.0; 3], vec![1.0; 3], vec![2.0; 3]],
            exact_x: vec![],
            exact: None,
        }
    }

    #[test]
    fn an_edit_after_a_quick_run_reruns_it_and_keeps_a_ghost() {
        let mut app = air();
        assert!(app.auto_rerun(), "on by default in 1D");
        app.update(Action::Report(Report::Progress(run_status(
            &app, 0, 0.2, 0.3, true,
        ))));
        app.update(Action::Report(Report::View(profile_view(1.0))));
        press(&mut app, KeyCode::Right);
        // A finished 0.3 s run: the edit restarts it from t = 0 with the new value.
        let c = the_restart(&app);
        assert_eq!(c.params().alpha_rho, 0.6);
        assert!(!app.outbox().any(|c| matches!(c, Control::SetParams(_))));
        let h = app.history();
        assert_eq!(h.runs.len(), 2);
        assert_eq!(h.runs[0].outcome, explore::RunOutcome::Finished);
        assert_eq!(h.runs[0].shocks, vec![("right".to_string(), 0.7)]);
        assert_eq!(h.runs[1].setup.changes_from(app.base()), "a_rho=0.6");
        let ghost = h.shown_ghosts().next().expect("the first run's ghost");
        assert_eq!(ghost.fields[0], vec![1.0; 3]);
        assert_eq!(ghost.label(&app.setup(), 0), "a_rho=0.5 L1 2.00e-3");
        // Ghosts: 1, 3, none.
        press(&mut app, KeyCode::Char('g'));
        assert_eq!(app.history().show_ghosts, explore::MAX_GHOSTS);
        press(&mut app, KeyCode::Char('g'));
        assert_eq!(app.history().shown_ghosts().count(), 0);
        // Turned off, an edit goes to the running solver.
        app.flush_outbox(|_| true);
        press(&mut app, KeyCode::Char('a'));
        assert!(!app.auto_rerun());
        press(&mut app, KeyCode::Right);
        assert_eq!(the_set_params(&app).alpha_rho, 0.7);
        assert_eq!(app.history().runs.len(), 2);
    }

    #[test]
    fn a_slow_run_takes_the_edit_live_and_2d_starts_without_auto_rerun() {
        let mut app = air();
        // 0.01 of 0.2 in 0.5 s: about 10 s to t_end.
        app.update(Action::Report(Report::Progress(run_status(
            &app, 0, 0.01, 0.5, false,
        ))));
        press(&mut app, KeyCode::Right);
        assert_eq!(the_set_params(&app).alpha_rho, 0.6);
        assert!(!app.outbox().any(|c| matches!(c, Control::Restart(..))));
        let chamber = App::new(load("chamber-air-air.toml"));
        assert!(!chamber.auto_rerun());
        // A 2D case with a grid reference asks for it once.
        let mut chamber = chamber;
        let (id, case) = chamber.take_grid_request().expect("a grid request");
        assert_eq!((id, case.name.as_str()), (1, "chamber-air-air"));
        assert!(chamber.take_grid_request().is_none());
        assert!(air().take_grid_request().is_none());
    }

    #[test]
    fn a_restart_before_t_end_marks_the_run_interrupted() {
        let mut app = air();
        app.update(Action::Report(Report::Progress(run_status(
            &app, 0, 0.05, 0.1, false,
        ))));
        press(&mut app, KeyCode::Char('r'));
        let h = app.history();
        assert_eq!(h.runs[0].outcome, explore::RunOutcome::Interrupted);
        assert_eq!(h.runs[1].outcome, explore::RunOutcome::Running);
        // A late status of the old run still running does not revive it; one that says it
        // reached t_end before the solver took the restart is believed.
        app.update(Action::Report(Report::Progress(run_status(
            &app, 0, 0.06, 0.12, false,
        ))));
        assert_eq!(
            app.history().runs[0].outcome,
            explore::RunOutcome::Interrupted
        );
        assert_eq!(app.history().runs[0].t, 0.05);
        app.update(Action::Report(Report::Progress(run_status(
            &app, 0, 0.2, 0.4, true,
        ))));
        assert_eq!(app.history().runs[0].outcome, explore::RunOutcome::Finished);
        assert!(
            app.status().is_none(),
            "the old run's status is not the new one's"
        );
        press(&mut app, KeyCode::Char('t'));
        assert_eq!(app.mode(), &Mode::RunTable);
        press(&mut app, KeyCode::Esc);
        assert_eq!(app.mode(), &Mode::Normal);
    }

    fn point(app: &App, index: usize, l1: Option<f64>) -> SweepPoint {
        SweepPoint {
            sweep: app.sweep().map_or(0, |s| s.id),
            index,
            outcome: if l1.is_some() {
                crate::sweep::Outcome::Finished
            } else {
                crate::sweep::Outcome::BlowUp
            },
            l1_rho: l1,
            message: None,
        }
    }

    #[test]
    fn the_sweep_runs_the_range_finds_the_least_and_adopts_it() {
        let mut app = air();
        app.update(Action::Report(Report::Progress(run_status(
            &app, 0, 0.2, 0.3, true,
        ))));
        press(&mut app, KeyCode::Char('w'));
        assert_eq!(app.mode(), &Mode::Sweep);
        let req = app.take_sweep_request().expect("a sweep request");
        assert!(app.take_sweep_request().is_none());
        assert_eq!(req.field.key, "alpha_rho");
        assert_eq!(req.values, explore::values_over(0.0, 10.0, SWEEP_VALUES));
        assert_eq!(req.values[1], 1.0);
        assert_eq!(req.case.name, "air-air");
        assert_eq!(app.sweep_id(), Some(req.id));
        // Points come in out of order; a blow-up has no value.
        let l1 = |v: f64| 1e-3 * (1.0 + (v - 3.0).powi(2));
        for k in [4, 0, 3, 10, 2] {
            let p = point(&app, k, (k != 10).then(|| l1(req.values[k])));
            app.update(Action::SweepPoint(p));
        }
        assert_eq!(app.sweep().unwrap().minimum(), Some((3, 3.0, l1(3.0))));
        // A point of another sweep is dropped.
        let mut stale = point(&app, 1, Some(1e-9));
        stale.sweep += 7;
        app.update(Action::SweepPoint(stale));
        assert_eq!(app.sweep().unwrap().done(), 5);
        // Zoom: a new sweep between the minimum's neighbours.
        press(&mut app, KeyCode::Char('z'));
        let zoom = app.take_sweep_request().expect("a zoomed sweep");
        assert_eq!(zoom.values.first(), Some(&2.0));
        assert_eq!(zoom.values.last(), Some(&4.0));
        assert_ne!(zoom.id, req.id);
        for (k, &v) in zoom.values.iter().enumerate() {
            app.update(Action::SweepPoint(point(&app, k, Some(l1(v - 0.6)))));
        }
        assert!(app.sweep().unwrap().finished());
        assert_eq!(app.sweep_id(), None, "a finished sweep stops");
        assert!(
            last_log(&app).contains("Enter adopts"),
            "{}",
            last_log(&app)
        );
        app.flush_outbox(|_| true);
        press(&mut app, KeyCode::Enter);
        assert_eq!(app.mode(), &Mode::Normal);
        assert_eq!(app.params().alpha_rho, 3.6);
        // Adopted on a quick case: rerun at once.
        assert_eq!(the_restart(&app).params().alpha_rho, 3.6);
        assert!(app.sweep().is_none());
    }

    #[test]
    fn a_sweep_is_cancelled_by_esc_or_a_change_of_case_and_needs_a_coefficient() {
        let mut app = air();
        press(&mut app, KeyCode::Char('w'));
        assert!(app.sweep_id().is_some());
        press(&mut app, KeyCode::Esc);
        assert_eq!(app.mode(), &Mode::Normal);
        assert!(app.sweep_id().is_none() && app.sweep().is_none());
        assert!(!app.should_quit(), "Esc closed the sweep, not the app");
        assert_eq!(last_log(&app), "sweep cancelled");
        press(&mut app, KeyCode::Char('w'));
        assert!(app.sweep_id().is_some());
        press(&mut app, KeyCode::Esc);
        select(&mut app, Row::Resolution);
        press(&mut app, KeyCode::Char('w'));
        assert!(
            app.take_sweep_request().is_some(),
            "the first sweep's request"
        );
        assert!(app.take_sweep_request().is_none());
        assert!(last_log(&app).contains("not one"), "{}", last_log(&app));
        select(&mut app, scheme("mass_flux_in_energy"));
        press(&mut app, KeyCode::Char('w'));
        assert!(app.take_sweep_request().is_none());
        assert!(
            last_log(&app).contains("mass_flux_in_energy is on or off"),
            "{}",
            last_log(&app)
        );
        // A change of case cancels a running sweep.
        select(&mut app, scheme("beta_rho"));
        press(&mut app, KeyCode::Char('w'));
        assert_eq!(
            app.take_sweep_request().map(|r| r.field.key),
            Some("beta_rho")
        );
        app.update(Action::Report(Report::Progress(run_status(
            &app, 0, 0.2, 0.3, true,
        ))));
        app.mode = Mode::Normal;
        select(&mut app, Row::Resolution);
        press(&mut app, KeyCode::Right);
        assert!(app.sweep().is_none());
        assert!(app.log().any(|l| l == "sweep cancelled: the case changed"));
        // No reference: nothing to minimise.
        let mut c = load("air-air.toml");
        c.reference.kind = ReferenceKind::None;
        let mut none = App::new(c);
        press(&mut none, KeyCode::Char('w'));
        assert!(none.take_sweep_request().is_none());
        assert!(
            last_log(&none).contains("no reference"),
            "{}",
            last_log(&none)
        );
    }
}
