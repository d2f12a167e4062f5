//! `sphview sweep`: one case run headless over a grid of parameter values, its errors
//! tabulated (`sweep.csv`), mapped (SVG heat maps, the front of error against cost) and
//! minimised (`best.toml`).
//!
//! The output directory holds the plan (`sweep.toml`, the case's text as `case.toml`) and one
//! directory per run under `runs/` with that run's `profiles.csv` and `summary.json`, exactly
//! as `sphview --headless --out` writes them. Every table and figure is built from those
//! files, so:
//!
//! - a sweep stopped at any point (Ctrl-C, a kill, a crash) starts again where it stopped when
//!   the same command runs again: a run whose `summary.json` says it finished (or blew up) is
//!   kept;
//! - `--emit jobs.txt` writes the very commands the runs are (one a line, for GNU `parallel`,
//!   or a Slurm array with `--emit-slurm`), and `--collect DIR` builds the same CSV and
//!   figures from what they wrote: byte for byte the same CSV but for the timing columns
//!   (last in every row), since a run's numbers do not depend on its thread count.
//!
//! Small runs (under [`SMALL_PARTICLES`] particles) go `--jobs` at a time, each on a rayon
//! pool of one thread; large runs go one at a time on a pool of `--jobs` threads.

mod emit;
mod plan;
mod plot;
mod table;
#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use anyhow::Context as _;

use crate::case::Case;
use crate::headless::{self, RunOptions, write_atomic};
use crate::status::NoObserver;

pub use emit::shell_quote;
pub use plan::{CASE_POINT, Grid, PlanFile, Point, Vary, full_key, number_text, parse_varies};
pub use table::{
    Metric, Objective, Outcome, Row, TIMING_COLUMNS, best, csv, metrics, read_row, row_from_summary,
};

/// Most runs at once (or threads of a large run) `--jobs` may ask for.
pub const MAX_JOBS: usize = 1024;

/// What `--minimise` is unless told.
pub const DEFAULT_OBJECTIVE: &str = "l1_rho";

/// Below this many particles a run is small: several go at once, one thread each.
pub const SMALL_PARTICLES: f64 = 20_000.0;

/// Bad input to the sweep (a flag, a plan file): the message names the flag or file, the key
/// and what is allowed. The program exits with code 2.
#[derive(Debug, Clone, PartialEq)]
pub struct BadInput(pub String);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for BadInput {}

const EXAMPLES: &str = "\
Examples:
  sphview sweep --case cases/air-air.toml --vary alpha_rho=0:1:11 --vary beta_rho=0:2:5 --jobs 2 --out runs/sweep-aa
                        55 runs: sweep.csv, heat maps, best.toml (minimising l1_rho)
  sphview sweep --case cases/air-air.toml --vary alpha_rho=0:1:6 --vary resolution=100,200,400 --minimise 'l1_rho+0.5*l1_p' --out runs/res
                        a weighted objective, and the front of error against cost (front.svg)
  sphview sweep ... --out DIR                   again after Ctrl-C or a kill: resumes where it stopped
  sphview sweep ... --out DIR --emit DIR/jobs.txt
  parallel --will-cite -j 8 < DIR/jobs.txt      (or: parallel --sshloginfile hosts.txt < DIR/jobs.txt)
  sphview sweep --collect DIR                   the same CSV and figures from what the jobs wrote
  sphview sweep ... --out DIR --emit-slurm DIR/sweep.sbatch && sbatch DIR/sweep.sbatch

--vary KEY=A:B:N gives N evenly spaced values from A to B, KEY=V1,V2,... a list. KEY is a
[scheme] key (alpha_rho, beta_rho, alpha_v, beta_v, alpha_e, beta_e, mass_flux_field, ...),
resolution, eta, cutoff, or any dotted case key (time.dt, region.1.rho).
--minimise takes a weighted sum of sweep.csv's norm columns: l1_rho, l2_u, linf_p, ... (exact
reference), l1_rho, axis_l1_p, ... (grid), l1_rho, l1_u, l1_p and spread (Sedov: spread is how
far the front is from round, in spacings; its table also has the shock's and the shell's
offsets, shock and shell).

Exit codes: 0 done, 1 runs missing (--collect), 2 bad input, 130 interrupted (run the same
command again to resume).";

/// Flags of `sphview sweep`.
#[derive(Debug, Clone, clap::Args)]
#[command(after_help = EXAMPLES)]
pub struct SweepArgs {
    /// Case file (TOML) the sweep varies.
    #[arg(long, value_name = "FILE", default_value = "cases/air-air.toml")]
    pub case: PathBuf,
    /// Override a case key in every run, e.g. resolution.per_unit_length=200 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// A key and its values: KEY=A:B:N (N values from A to B) or KEY=V1,V2,... (repeatable;
    /// the grid is every combination, the last --vary fastest).
    #[arg(long, value_name = "KEY=SPEC")]
    pub vary: Vec<String>,
    /// Runs at once (small runs), or threads of each large run [default: all cores].
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Output directory: the plan, runs/<id>/, sweep.csv, the figures, best.toml.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// What best.toml minimises: a column such as l1_rho, or a weighted sum like
    /// l1_rho+0.5*l1_p [default: l1_rho; with --collect, the sweep's own].
    #[arg(long, value_name = "EXPR")]
    pub minimise: Option<String>,
    /// Do not run: write one headless command per line to FILE (for GNU parallel).
    #[arg(long, value_name = "FILE")]
    pub emit: Option<PathBuf>,
    /// Do not run: write a Slurm job-array script to FILE (and the jobs file it reads, DIR/jobs.txt
    /// unless --emit names one).
    #[arg(long, value_name = "FILE")]
    pub emit_slurm: Option<PathBuf>,
    /// Build sweep.csv, the figures and best.toml from the runs in DIR (written by the jobs
    /// of --emit, or by an interrupted sweep).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["vary", "set", "out", "emit", "emit_slurm", "jobs"])]
    pub collect: Option<PathBuf>,
    /// The sphview the jobs file calls [default: this program, by its absolute path].
    #[arg(long, value_name = "PATH")]
    pub exe: Option<PathBuf>,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// How a sweep command ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// Everything ran (or was collected); the outputs are written.
    Done,
    /// Jobs written, nothing run.
    Emitted,
    /// Ctrl-C: the finished runs are kept.
    Interrupted,
    /// `--collect` found runs without output.
    Incomplete,
}

/// A sweep's directory and everything read from it.
struct Sweep {
    dir: PathBuf,
    grid: Grid,
    /// The case's text and the file name the runs are loaded as (`DIR/case.toml`).
    text: String,
    case_file: PathBuf,
    base: Case,
    metrics: Vec<Metric>,
    objective: Objective,
    /// The grid's points, then the case's own point when it is not on the grid.
    points: Vec<Point>,
    case_point: Option<Point>,
}

const PLAN: &str = "sweep.toml";
const CASE_COPY: &str = "case.toml";

impl Sweep {
    fn new(dir: PathBuf, grid: Grid, text: String, minimise: &str) -> anyhow::Result<Sweep> {
        let case_file = dir.join(CASE_COPY);
        let file = case_file.display().to_string();
        let base = Case::from_toml(&text, &file, &grid.set)?;
        let metrics = metrics(base.reference.kind);
        let objective = Objective::parse(minimise, &metrics)?;
        let case_point = grid.case_point(&base);
        let mut points = grid.points();
        if let Some(p) = &case_point
            && p.id == CASE_POINT
        {
            points.push(p.clone());
        }
        Ok(Sweep {
            dir,
            grid,
            text,
            case_file,
            base,
            metrics,
            objective,
            points,
            case_point,
        })
    }

    fn run_dir(&self, p: &Point) -> PathBuf {
        self.dir.join("runs").join(&p.id)
    }

    fn row(&self, p: &Point) -> Row {
        read_row(&self.run_dir(p), p, &self.metrics, &self.objective)
    }

    fn case_of(&self, p: &Point) -> anyhow::Result<Case> {
        Ok(Case::from_toml(
            &self.text,
            &self.case_file.display().to_string(),
            &p.overrides,
        )?)
    }

    fn small(&self, p: &Point) -> bool {
        self.case_of(p)
            .map(|c| c.particle_estimate() < SMALL_PARTICLES)
            .unwrap_or(true)
    }
}

/// `sphview sweep`.
pub fn run(args: &SweepArgs) -> anyhow::Result<Ended> {
    if let Some(dir) = &args.collect {
        let sweep = open(dir, args.minimise.as_deref())?;
        return write_outputs(&sweep, true);
    }
    let Some(out) = &args.out else {
        return Err(BadInput(
            "--out DIR is needed: the directory the runs, sweep.csv and the figures go to".into(),
        )
        .into());
    };
    if let Some(j) = args.jobs
        && !(1..=MAX_JOBS).contains(&j)
    {
        return Err(BadInput(format!(
            "--jobs {j}: allowed a whole number from 1 to {MAX_JOBS}"
        ))
        .into());
    }
    let text = std::fs::read_to_string(&args.case).map_err(|e| crate::case::CaseError::Io {
        file: args.case.display().to_string(),
        reason: e.to_string(),
    })?;
    // The case as given must load, with the base overrides, before anything is written.
    let given = Case::from_toml(&text, &args.case.display().to_string(), &args.set)?;
    let grid = Grid {
        source: args.case.display().to_string(),
        set: args.set.clone(),
        vary: parse_varies(&args.vary, &args.set)?,
    };
    grid.check(&text, &args.case.display().to_string())?;
    let minimise = args.minimise.as_deref().unwrap_or(DEFAULT_OBJECTIVE);
    // The objective is checked before the directory is made.
    Objective::parse(minimise, &metrics(given.reference.kind))?;
    let dir = prepare_dir(out, &grid, &text, minimise)?;
    let sweep = Sweep::new(dir, grid, text, minimise)?;
    if args.emit.is_some() || args.emit_slurm.is_some() {
        emit_jobs(&sweep, args)?;
        return Ok(Ended::Emitted);
    }
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    if !execute(&sweep, jobs, args.quiet)? {
        return Ok(Ended::Interrupted);
    }
    write_outputs(&sweep, false)
}

/// Creates the output directory with its plan and case copy, or checks that the ones there
/// are this sweep's (then the sweep resumes). Returns the directory as an absolute path.
fn prepare_dir(out: &Path, grid: &Grid, text: &str, minimise: &str) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(out.join("runs"))
        .with_context(|| format!("cannot create the output directory {}", out.display()))?;
    let dir = std::fs::canonicalize(out)
        .with_context(|| format!("cannot resolve the output directory {}", out.display()))?;
    let plan_path = dir.join(PLAN);
    let plan = PlanFile {
        minimise: minimise.to_string(),
        grid: grid.clone(),
    };
    if plan_path.exists() {
        let old = read_plan(&dir)?;
        let old_text = std::fs::read_to_string(dir.join(CASE_COPY)).unwrap_or_default();
        if old.grid.set != grid.set || old.grid.vary != grid.vary || old_text != text {
            return Err(BadInput(format!(
                "--out {}: the directory holds another sweep ({}: {}{}): give another --out, or remove it to start over",
                out.display(),
                plan_path.display(),
                describe(&old.grid),
                if old_text != text {
                    "; and the case file's text differs from its case.toml"
                } else {
                    ""
                }
            ))
            .into());
        }
    } else {
        write_atomic(&dir.join(CASE_COPY), text.as_bytes())
            .with_context(|| format!("cannot write {}", dir.join(CASE_COPY).display()))?;
    }
    let body = toml::to_string(&plan)?;
    let head = "# The plan of a sphview sweep: resuming and `sphview sweep --collect` read it.\n";
    write_atomic(&plan_path, format!("{head}{body}").as_bytes())
        .with_context(|| format!("cannot write {}", plan_path.display()))?;
    Ok(dir)
}

fn read_plan(dir: &Path) -> anyhow::Result<PlanFile> {
    let path = dir.join(PLAN);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        BadInput(format!(
            "{}: cannot read the sweep's plan ({e}): is {} a sweep's output directory?",
            path.display(),
            dir.display()
        ))
    })?;
    toml::from_str(&text).map_err(|e| {
        BadInput(format!(
            "{}: not a sweep plan: {}",
            path.display(),
            e.message()
        ))
        .into()
    })
}

/// Opens a sweep's directory for `--collect`.
fn open(dir: &Path, minimise: Option<&str>) -> anyhow::Result<Sweep> {
    let plan = read_plan(dir)?;
    let dir =
        std::fs::canonicalize(dir).with_context(|| format!("cannot resolve {}", dir.display()))?;
    let case_path = dir.join(CASE_COPY);
    let text = std::fs::read_to_string(&case_path)
        .map_err(|e| BadInput(format!("{}: cannot read: {e}", case_path.display())))?;
    let minimise = minimise.unwrap_or(&plan.minimise).to_string();
    Sweep::new(dir, plan.grid, text, &minimise)
}

/// `alpha_rho (11 values) x beta_rho (5 values)`.
fn describe(grid: &Grid) -> String {
    grid.vary
        .iter()
        .map(|v| format!("{} ({} values)", v.column, v.values.len()))
        .collect::<Vec<_>>()
        .join(" x ")
}

/// Writes the jobs file and/or the Slurm script.
fn emit_jobs(sweep: &Sweep, args: &SweepArgs) -> anyhow::Result<()> {
    let exe = match &args.exe {
        Some(e) => e.clone(),
        None => {
            std::env::current_exe().context("cannot find this program's path for the jobs file")?
        }
    };
    let runs = sweep.dir.join("runs");
    let lines: String = sweep
        .points
        .iter()
        .map(|p| {
            let mut l = emit::command(&exe, &sweep.case_file, &runs, p, sweep.small(p));
            l.push('\n');
            l
        })
        .collect();
    let jobs = match (&args.emit, &args.emit_slurm) {
        (Some(f), _) => f.clone(),
        (None, _) => sweep.dir.join("jobs.txt"),
    };
    write_atomic(&jobs, lines.as_bytes())
        .with_context(|| format!("cannot write the jobs file {}", jobs.display()))?;
    let jobs_abs = std::fs::canonicalize(&jobs).unwrap_or(jobs.clone());
    println!(
        "wrote {} ({} runs of {}: {})",
        jobs.display(),
        sweep.points.len(),
        sweep.grid.source,
        describe(&sweep.grid)
    );
    if let Some(script) = &args.emit_slurm {
        std::fs::create_dir_all(sweep.dir.join("slurm"))
            .with_context(|| format!("cannot create {}", sweep.dir.join("slurm").display()))?;
        let body = emit::slurm_script(&jobs_abs, sweep.points.len(), &sweep.dir, &exe);
        write_atomic(script, body.as_bytes())
            .with_context(|| format!("cannot write {}", script.display()))?;
        println!(
            "wrote {} (sbatch it; one array task a run)",
            script.display()
        );
    }
    println!(
        "run them (e.g. `parallel --will-cite -j N < {}`), then: {} sweep --collect {}",
        jobs.display(),
        shell_quote(&exe.display().to_string()),
        shell_quote(&sweep.dir.display().to_string())
    );
    Ok(())
}

/// Runs every point not yet done. Returns false when interrupted.
fn execute(sweep: &Sweep, jobs: usize, quiet: bool) -> anyhow::Result<bool> {
    let todo: Vec<&Point> = sweep
        .points
        .iter()
        .filter(|p| !sweep.row(p).outcome.is_done())
        .collect();
    let total = sweep.points.len();
    let done = total - todo.len();
    if done > 0 {
        println!(
            "resuming {}: {done} of {total} runs already done",
            sweep.dir.display()
        );
    }
    if todo.is_empty() {
        return Ok(true);
    }
    // A grid reference is computed once, here, for every run to read from the cache.
    headless::grid_reference(&sweep.base, !quiet)?;
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        let _ = ctrlc::set_handler(move || {
            if stop.swap(true, Ordering::Relaxed) {
                eprintln!("interrupted");
                std::process::exit(130);
            }
        });
    }
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        crate::progress::counter(total as u64, &format!("sweep {}", sweep.base.name))
    };
    bar.set_position(done as u64);
    let (small, large): (Vec<&Point>, Vec<&Point>) = todo.into_iter().partition(|p| sweep.small(p));
    let next = AtomicUsize::new(0);
    let first_error = std::sync::Mutex::new(None::<anyhow::Error>);
    std::thread::scope(|s| {
        for _ in 0..jobs.min(small.len()) {
            s.spawn(|| {
                let pool = match rayon::ThreadPoolBuilder::new().num_threads(1).build() {
                    Ok(p) => p,
                    Err(e) => {
                        first_error
                            .lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .get_or_insert(anyhow::anyhow!("cannot start a thread pool: {e}"));
                        return;
                    }
                };
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= small.len() || stop.load(Ordering::Relaxed) {
                        break;
                    }
                    pool.install(|| run_one(sweep, small[k], &stop, &bar));
                }
            });
        }
    });
    if let Some(e) = first_error.into_inner().unwrap_or_else(|e| e.into_inner()) {
        return Err(e);
    }
    if !large.is_empty() && !stop.load(Ordering::Relaxed) {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(jobs)
            .build()
            .map_err(|e| anyhow::anyhow!("cannot start a thread pool: {e}"))?;
        for p in large {
            if stop.load(Ordering::Relaxed) {
                break;
            }
            pool.install(|| run_one(sweep, p, &stop, &bar));
        }
    }
    bar.finish_and_clear();
    if stop.load(Ordering::Relaxed) {
        let kept = sweep
            .points
            .iter()
            .filter(|p| sweep.row(p).outcome.is_done())
            .count();
        println!(
            "interrupted: {kept} of {total} runs are done and kept in {}; the same command resumes",
            sweep.dir.display()
        );
        return Ok(false);
    }
    Ok(true)
}

/// One run into its directory; what keeps it from finishing goes to `error.txt` there.
fn run_one(sweep: &Sweep, p: &Point, stop: &Arc<AtomicBool>, bar: &indicatif::ProgressBar) {
    let dir = sweep.run_dir(p);
    for stale in ["summary.json", "error.txt"] {
        let _ = std::fs::remove_file(dir.join(stale));
    }
    let opts = RunOptions {
        out_dir: Some(dir.clone()),
        progress: false,
        stop: Some(stop.clone()),
        stepping: None,
        quiet_warnings: true,
    };
    let res = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let case = sweep.case_of(p)?;
        headless::run(&case, &opts, &mut NoObserver).map(|_| ())
    }));
    let error = match res {
        Ok(Ok(())) => None,
        Ok(Err(e)) => Some(format!("{e:#}")),
        Err(panic) => Some(format!(
            "the run panicked: {}",
            panic
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| panic.downcast_ref::<&str>().copied())
                .unwrap_or("(no message)")
        )),
    };
    if let Some(msg) = error {
        let _ = std::fs::create_dir_all(&dir);
        if let Err(e) = write_atomic(&dir.join("error.txt"), format!("{msg}\n").as_bytes()) {
            bar.suspend(|| eprintln!("run {}: {msg} (and cannot write error.txt: {e})", p.id));
        }
    }
    if !stop.load(Ordering::Relaxed) {
        bar.inc(1);
    }
}

/// Values of a row's varied keys, `alpha_rho = 0.3, beta_rho = 1.5`.
fn at(grid: &Grid, p: &Point) -> String {
    grid.vary
        .iter()
        .zip(&p.values)
        .map(|(v, x)| format!("{} = {x}", v.column))
        .collect::<Vec<_>>()
        .join(", ")
}

/// `sweep.csv`, the figures and `best.toml` from the runs' directories, and a summary on
/// stdout.
fn write_outputs(sweep: &Sweep, collecting: bool) -> anyhow::Result<Ended> {
    let rows: Vec<Row> = sweep.points.iter().map(|p| sweep.row(p)).collect();
    let csv_path = sweep.dir.join("sweep.csv");
    write_atomic(
        &csv_path,
        csv(&sweep.grid, &sweep.metrics, &rows).as_bytes(),
    )
    .with_context(|| format!("cannot write {}", csv_path.display()))?;
    let count = |o: Outcome| rows.iter().filter(|r| r.outcome == o).count();
    println!(
        "sweep of {} over {}: {} runs, {} finished, {} blew up{}{}",
        sweep.grid.source,
        describe(&sweep.grid),
        rows.len(),
        count(Outcome::Finished),
        count(Outcome::BlowUp),
        match count(Outcome::Error) {
            0 => String::new(),
            n => format!(", {n} failed"),
        },
        match count(Outcome::Missing) + count(Outcome::Interrupted) {
            0 => String::new(),
            n => format!(", {n} without output yet"),
        },
    );
    for r in rows.iter().filter(|r| r.outcome == Outcome::Error) {
        println!(
            "  run {} ({}): {}",
            r.point.id,
            at(&sweep.grid, &r.point),
            r.message.as_deref().unwrap_or("failed")
        );
    }
    let warned: Vec<&Row> = rows.iter().filter(|r| !r.warnings.is_empty()).collect();
    if let Some(first) = warned.first() {
        println!(
            "  {} run(s) warned (in their summary.json), e.g. run {} ({}): {}",
            warned.len(),
            first.point.id,
            at(&sweep.grid, &first.point),
            first.warnings[0]
        );
    }
    let figures = write_figures(sweep, &rows)?;
    println!("  wrote {}", csv_path.display());
    for f in &figures {
        println!("  wrote {}", f.display());
    }
    let obj = &sweep.objective.text;
    // The minimum over the grid (the case's own point, when off the grid, is reported beside
    // it, not chosen).
    let grid_rows: Vec<Row> = rows
        .iter()
        .filter(|r| r.point.id != CASE_POINT)
        .cloned()
        .collect();
    match best(&grid_rows) {
        Some(b) => {
            let best_path = sweep.dir.join("best.toml");
            let case_row = sweep
                .case_point
                .as_ref()
                .and_then(|p| rows.iter().find(|r| r.point.id == p.id));
            let mut head = format!(
                "# sphview sweep: {} with the values that minimise {obj} over {} finished runs\n# minimum: {obj} = {} at {} (run {})\n",
                sweep.grid.source,
                count(Outcome::Finished),
                fmt_value(b.objective),
                at(&sweep.grid, &b.point),
                b.point.id
            );
            println!(
                "  least {obj}: {} at {} (run {})",
                fmt_value(b.objective),
                at(&sweep.grid, &b.point),
                b.point.id
            );
            if let Some(c) = case_row {
                let line = format!(
                    "the case's own values ({}): {obj} = {}{}",
                    at(&sweep.grid, &c.point),
                    fmt_value(c.objective),
                    match (b.objective, c.objective) {
                        (Some(x), Some(y)) if y > 0.0 =>
                            format!(" (the grid's minimum: {:+.1} %)", 100.0 * (x - y) / y),
                        _ => format!(" ({})", c.outcome.label()),
                    }
                );
                println!("  {line}");
                head.push_str(&format!("# {line}\n"));
            }
            let text = plan::case_text_with(
                &sweep.text,
                &sweep.case_file.display().to_string(),
                &b.point.overrides,
            )?;
            write_atomic(&best_path, format!("{head}{text}").as_bytes())
                .with_context(|| format!("cannot write {}", best_path.display()))?;
            println!("  wrote {}", best_path.display());
        }
        None => println!("  no run finished with a value of {obj}: no best.toml"),
    }
    let missing = count(Outcome::Missing) + count(Outcome::Interrupted);
    if collecting && missing > 0 {
        let first = rows
            .iter()
            .find(|r| matches!(r.outcome, Outcome::Missing | Outcome::Interrupted))
            .map(|r| sweep.run_dir(&r.point).display().to_string())
            .unwrap_or_default();
        eprintln!(
            "warning: {missing} run(s) have no finished output yet (first: {first}): run their jobs, or `sphview sweep` with the same flags and --out {} to run them here",
            sweep.dir.display()
        );
        return Ok(Ended::Incomplete);
    }
    Ok(Ended::Done)
}

fn fmt_value(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.4e}"))
        .unwrap_or_else(|| "none".into())
}

/// Removes figures an earlier collect wrote, so the directory holds this sweep's only.
fn clear_figures(dir: &Path) {
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if name.ends_with(".svg")
                && ["heat-", "line-", "front"]
                    .iter()
                    .any(|p| name.starts_with(p))
            {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

type Value<'a> = Box<dyn Fn(&Row) -> Option<f64> + 'a>;

/// The heat maps (each norm over each pair of varied keys), the line figure (one varied
/// key) and the front (the resolution varied).
fn write_figures(sweep: &Sweep, rows: &[Row]) -> anyhow::Result<Vec<PathBuf>> {
    clear_figures(&sweep.dir);
    let grid = &sweep.grid;
    let grid_rows: Vec<Row> = rows
        .iter()
        .filter(|r| r.point.id != CASE_POINT)
        .cloned()
        .collect();
    let mut groups: Vec<(String, Vec<(String, Value)>)> = plot::norm_groups(&sweep.metrics)
        .into_iter()
        .map(|(name, idx)| {
            let ms: Vec<(String, Value)> = idx
                .into_iter()
                .map(|k| {
                    let f: Value = Box::new(move |r: &Row| r.values[k]);
                    (sweep.metrics[k].name.clone(), f)
                })
                .collect();
            (name, ms)
        })
        .collect();
    if sweep.objective.single().is_none() {
        let f: Value = Box::new(|r: &Row| r.objective);
        groups.push(("objective".into(), vec![(sweep.objective.text.clone(), f)]));
    }
    let mut files = Vec::new();
    let mut write = |name: String, svg: String| -> anyhow::Result<()> {
        let path = sweep.dir.join(name);
        write_atomic(&path, svg.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        files.push(path);
        Ok(())
    };
    let varied: Vec<usize> = (0..grid.vary.len())
        .filter(|&k| grid.vary[k].values.len() > 1)
        .collect();
    let title = |what: &str| format!("{} ({}): {what}", sweep.base.name, grid.source);
    if varied.len() == 1 && grid.vary.len() == 1 {
        for (name, ms) in &groups {
            let svg = plot::line_figure(
                grid,
                &grid_rows,
                ms,
                &title(&format!(
                    "{} against {}",
                    plot::norm_title(name),
                    grid.vary[0].key
                )),
            )?;
            write(format!("line-{name}-{}.svg", grid.vary[0].column), svg)?;
        }
    }
    for (x, &a) in varied.iter().enumerate() {
        for &b in &varied[x + 1..] {
            let others: Vec<&str> = (0..grid.vary.len())
                .filter(|&k| k != a && k != b && grid.vary[k].values.len() > 1)
                .map(|k| grid.vary[k].column.as_str())
                .collect();
            let mut notes = String::from(
                "red frame: the least value; black frame: the case's own values; none: no finished run",
            );
            if !others.is_empty() {
                notes.push_str(&format!("; each cell the least over {}", others.join(", ")));
            }
            for (name, ms) in &groups {
                let heats = plot::heat_maps(grid, &grid_rows, ms, a, b, sweep.case_point.as_ref());
                let svg = plot::heat_figure(
                    &title(&format!(
                        "{} over {} x {}",
                        plot::norm_title(name),
                        grid.vary[a].column,
                        grid.vary[b].column
                    )),
                    &notes,
                    &heats,
                )?;
                write(
                    format!(
                        "heat-{name}-{}-{}.svg",
                        grid.vary[a].column, grid.vary[b].column
                    ),
                    svg,
                )?;
            }
        }
    }
    if let Some(k) = grid
        .vary
        .iter()
        .position(|v| v.key == "resolution.per_unit_length" && v.values.len() > 1)
    {
        let svg = plot::front_svg(grid, &grid_rows, &sweep.objective, k)?;
        write("front.svg".into(), svg)?;
    }
    Ok(files)
}
