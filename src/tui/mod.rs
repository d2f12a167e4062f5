//! The terminal UI: the only module of the crate that talks to the terminal.
//!
//! [`run`] sets the terminal up (raw mode and the alternate screen through `ratatui::try_init`,
//! which also installs a panic hook that restores the terminal before the panic message
//! prints), then loops: draw, read input (polled with a timeout, so the screen is redrawn and
//! the keys are read about 40 times a second whatever the solver does), drain the solver's
//! reports, tick, send the outbox. It restores the terminal on every way out.
//!
//! The panic hook is narrowed to this thread: a panic in the solver thread (or its rayon pool)
//! must not restore the terminal under a UI that is still running. Such a panic's message goes
//! to the log and is printed to stderr after the terminal is restored.

pub mod app;
pub mod explore;
pub mod ui;

use std::panic::{self, PanicHookInfo};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context;
use crossterm::event::{self, Event};
use ratatui::DefaultTerminal;

pub use app::{Action, App, HELP, Mode, Notice, Row, action_for};

use crate::case::Case;
use crate::worker::{Report, WorkerHandle};

/// How long one wait for input lasts: the loop turns at least 1 / POLL times a second.
pub const POLL: Duration = Duration::from_millis(25);
/// Reports taken from the solver per turn of the loop (the rest wait for the next turn).
pub const MAX_REPORTS_PER_TURN: usize = 256;
/// Input events read per turn of the loop.
pub const MAX_EVENTS_PER_TURN: usize = 64;

/// Runs the terminal UI over the solver thread `worker`, which is running `case`, until the
/// user quits. The caller finishes the worker afterwards.
pub fn run(case: &Case, worker: &WorkerHandle) -> anyhow::Result<()> {
    let hook = PanicHook::install();
    let mut terminal = match ratatui::try_init() {
        Ok(t) => t,
        Err(e) => {
            // Raw mode may be on even though the alternate screen failed.
            ratatui::restore();
            drop(hook);
            return Err(e).context("cannot set up the terminal");
        }
    };
    hook.narrow_to_this_thread();
    let restore = RestoreOnDrop;
    let mut app = App::new(case.clone());
    let result = event_loop(&mut terminal, &mut app, worker, &hook);
    drop(restore);
    for msg in hook.take_other_panics() {
        eprintln!("{msg}");
    }
    drop(hook);
    result
}

fn event_loop(
    terminal: &mut DefaultTerminal,
    app: &mut App,
    worker: &WorkerHandle,
    hook: &PanicHook,
) -> anyhow::Result<()> {
    let tick = Duration::from_millis(app::TICK_MS);
    let mut last_tick = Instant::now();
    // The one-parameter sweep and the grid reference run on threads of their own.
    let (sweep_tx, sweep_rx) = std::sync::mpsc::channel();
    let mut sweep: Option<explore::SweepHandle> = None;
    let (grid_tx, grid_rx) = std::sync::mpsc::channel();
    // Draw when something changed, and at least every tick (20 times a second): a frame costs
    // the solver's cores a little, so an idle screen is not redrawn 40 times a second.
    let mut dirty = true;
    let mut last_draw = Instant::now();
    loop {
        if dirty || last_draw.elapsed() >= tick {
            terminal
                .draw(|frame| frame.render_widget(&*app, frame.area()))
                .context("cannot draw")?;
            dirty = false;
            last_draw = Instant::now();
        }

        if event::poll(POLL).context("cannot read the terminal")? {
            dirty = true;
            for _ in 0..MAX_EVENTS_PER_TURN {
                if let Event::Key(key) = event::read().context("cannot read the terminal")?
                    && let Some(action) = action_for(key, app.mode())
                {
                    app.update(action);
                }
                // Resizes need nothing: the next draw fits the new size.
                if app.should_quit() || !event::poll(Duration::ZERO)? {
                    break;
                }
            }
        }

        for _ in 0..MAX_REPORTS_PER_TURN {
            match worker.try_recv() {
                Some(report) => {
                    app.update(Action::Report(report));
                    dirty = true;
                }
                None => break,
            }
        }
        for msg in hook.peek_other_panics() {
            app.update(Action::Report(Report::Log(msg)));
        }

        if let Some(req) = app.take_sweep_request() {
            // A new sweep replaces the old one (dropping its handle stops it).
            sweep = match explore::spawn_sweep(req, sweep_tx.clone()) {
                Ok(h) => Some(h),
                Err(e) => {
                    app.update(Action::Report(Report::Log(format!(
                        "error: cannot start the sweep: {e:#}"
                    ))));
                    None
                }
            };
        }
        if sweep.as_ref().is_some_and(|h| app.sweep_id() != Some(h.id)) {
            sweep = None;
        }
        while let Ok(p) = sweep_rx.try_recv() {
            app.update(Action::SweepPoint(p));
            dirty = true;
        }
        if let Some((id, case)) = app.take_grid_request() {
            explore::spawn_grid_axis(id, case, grid_tx.clone());
        }
        while let Ok(g) = grid_rx.try_recv() {
            app.update(Action::GridAxis(g));
            dirty = true;
        }

        if last_tick.elapsed() >= tick {
            last_tick = Instant::now();
            app.update(Action::Tick);
        }

        // Queue full: what is left (the newest edit) goes next turn.
        app.flush_outbox(|c| worker.send(c));

        if app.should_quit() {
            return Ok(());
        }
    }
}

/// Restores the terminal when dropped: on return, on error and while unwinding.
struct RestoreOnDrop;

impl Drop for RestoreOnDrop {
    fn drop(&mut self) {
        ratatui::restore();
    }
}

type Hook = Box<dyn Fn(&PanicHookInfo<'_>) + Sync + Send + 'static>;

/// The process's panic hook while the UI runs; puts the original back when dropped.
struct PanicHook {
    original: Arc<Hook>,
    /// Messages of panics on other threads: (message, shown in the log yet).
    others: Arc<Mutex<Vec<(String, bool)>>>,
}

impl PanicHook {
    /// Keeps the hook in place now so that it can be put back later (ratatui wraps it).
    fn install() -> PanicHook {
        let original: Arc<Hook> = Arc::new(panic::take_hook());
        let forward = original.clone();
        panic::set_hook(Box::new(move |info| forward(info)));
        PanicHook {
            original,
            others: Arc::new(Mutex::new(Vec::new())),
        }
    }

    /// Wraps the hook ratatui installed (restore, then the original) so that it runs for
    /// panics on this thread only; other threads' panics are kept for the log.
    fn narrow_to_this_thread(&self) {
        let restoring = panic::take_hook();
        let ui_thread = std::thread::current().id();
        let others = self.others.clone();
        panic::set_hook(Box::new(move |info| {
            if std::thread::current().id() == ui_thread {
                restoring(info);
            } else if let Ok(mut v) = others.lock() {
                let name = std::thread::current()
                    .name()
                    .unwrap_or("unnamed")
                    .to_string();
                v.push((format!("error: thread '{name}' {info}"), false));
            }
        }));
    }

    /// Messages not yet shown in the log.
    fn peek_other_panics(&self) -> Vec<String> {
        let Ok(mut v) = self.others.lock() else {
            return Vec::new();
        };
        v.iter_mut()
            .filter(|(_, shown)| !*shown)
            .map(|(m, shown)| {
                *shown = true;
                m.clone()
            })
            .collect()
    }

    fn take_other_panics(&self) -> Vec<String> {
        self.others
            .lock()
            .map(|mut v| v.drain(..).map(|(m, _)| m).collect())
            .unwrap_or_default()
    }
}

impl Drop for PanicHook {
    fn drop(&mut self) {
        let original = self.original.clone();
        // A panic while unwinding keeps whatever hook is set: set_hook would abort then.
        if !std::thread::panicking() {
            panic::set_hook(Box::new(move |info| original(info)));
        }
    }
}
