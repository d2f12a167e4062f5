//! The `sphview` binary: the terminal UI by default, `--headless` for validation runs.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use clap::Parser;

use sphview::case::{Case, CaseError};
use sphview::frames::{self, FailedRecording, RecordObserver};
use sphview::headless::{self, OutputError, RunOptions};
use sphview::recording::{Recorder, RecorderOptions, RecordingError, RecordingOutcome, Sink};
use sphview::status::{NoObserver, Outcome};
use sphview::worker;

const EXAMPLES: &str = "\
Examples:
  sphview                                   TUI on cases/air-air.toml, recording to runs/<case>-<time>.rrd
  sphview --case cases/chamber-air-air.toml --web
                                            TUI on the 2D chamber; the Rerun web viewer on localhost
  sphview --headless --case cases/air-air.toml --out runs/aa
                                            run to t_end, write profiles.csv and summary.json, print errors
  sphview --headless --case cases/air-air.toml --set scheme.alpha_rho=0 --set resolution.per_unit_length=800
                                            the same without the mass flux, at 800 particles
  sphview --headless --case cases/liquid-gas.toml --save lg.rrd
                                            headless, recording to lg.rrd (open it with `rerun lg.rrd`)

  sphview reference --case cases/chamber-air-air.toml --out runs/ref
                                            the grid reference alone (cached in .sphview-cache/)
  sphview report --quick --out report       the study rerun in about a minute (the full report: minutes)
  sphview bench --quick                     a short speed-against-error ladder into bench/
  sphview bench                             the full ladders (the 2D chamber at 100 per unit takes minutes)
  sphview sweep --case cases/air-air.toml --vary alpha_rho=0:1:11 --vary beta_rho=0:2:5 --jobs 2 --out runs/sweep
                                            55 headless runs: sweep.csv, heat maps, best.toml (see sphview sweep --help)

Exit codes: 0 done, 1 a [validate] threshold failed, 2 bad input, 3 blow-up,
  4 a recording or output file could not be written (the message names it), 130 interrupted.";

/// Explore number-density SPH shock physics: a steerable solver, a terminal UI and Rerun
/// recordings.
#[derive(Parser, Debug)]
#[command(name = "sphview", version, about, after_help = EXAMPLES, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Case file (TOML); see cases/.
    #[arg(long, value_name = "FILE", default_value = "cases/air-air.toml")]
    case: PathBuf,
    /// Override a case key, e.g. scheme.alpha_rho=0.0 or region.1.rho=0.2 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Run to t_end without a terminal UI.
    #[arg(long)]
    headless: bool,
    /// Headless: output directory [default: runs/<case>-<timestamp>/].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Record to this .rrd file; {case} in its name stands for each run's case (the TUI records
    /// to runs/{case}-<timestamp>.rrd by default).
    #[arg(long, value_name = "FILE")]
    save: Option<PathBuf>,
    /// Serve the Rerun web viewer and a gRPC server on localhost; prints the URL to open.
    #[arg(long)]
    web: bool,
    /// HTTP port of the web viewer (with --web; 0 picks a free port).
    #[arg(long, value_name = "PORT", default_value_t = 9090)]
    web_port: u16,
    /// Port of the gRPC server behind the web viewer (with --web).
    #[arg(long, value_name = "PORT", default_value_t = 9876)]
    grpc_port: u16,
    /// Stream to a running Rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy.
    #[arg(long, value_name = "URL")]
    connect: Option<String>,
    /// Start a native Rerun viewer (`rerun` on PATH) and stream to it.
    #[arg(long)]
    spawn: bool,
    /// Threads for the solver [default: all cores].
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(clap::Subcommand, Debug)]
enum Command {
    /// Speed against error: resolution ladders, thread and size scaling, CSV, SVG and a report.
    Bench(sphview::bench::BenchArgs),
    /// The grid (ALE multi-material) reference of a case alone: computed or read from the cache, its fields written as CSV.
    Reference(sphview::grid::ReferenceArgs),
    /// Rerun the study (1D tubes, the 2D chamber against the grid reference) into a report with figures and tables.
    Report(sphview::report::ReportArgs),
    /// A case over a grid of parameter values: sweep.csv, heat maps, best.toml; resumable, or as jobs for GNU parallel or Slurm.
    Sweep(sphview::sweep::SweepArgs),
}

fn main() -> ExitCode {
    // Output piped into `head` and closed early ends the program quietly, as other command-line
    // tools do, instead of a panic on the failed write.
    // SAFETY: setting a signal disposition before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    if let Some(n) = cli.threads {
        if n == 0 {
            eprintln!("error: --threads must be at least 1");
            return ExitCode::from(2);
        }
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global();
    }
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            if let Some(ce) = e.downcast_ref::<CaseError>() {
                eprintln!("error: {ce}");
                ExitCode::from(2)
            } else if let Some(bad) = e.downcast_ref::<sphview::sweep::BadInput>() {
                eprintln!("error: {bad}");
                ExitCode::from(2)
            } else if e.downcast_ref::<RecordingError>().is_some()
                || e.downcast_ref::<OutputError>().is_some()
            {
                eprintln!("error: {e:#}");
                ExitCode::from(LOST)
            } else {
                eprintln!("error: {e:#}");
                ExitCode::from(1)
            }
        }
    }
}

/// Exit code: a recording or an output file could not be written.
const LOST: u8 = 4;

/// The recording sinks the flags ask for; `default_file` is used when none is named.
fn sinks(cli: &Cli, default_file: Option<PathBuf>) -> Vec<Sink> {
    let mut v = Vec::new();
    if let Some(f) = cli.save.clone().or(default_file) {
        v.push(Sink::Save(f));
    }
    if cli.web {
        v.push(Sink::Web {
            web_port: cli.web_port,
            grpc_port: cli.grpc_port,
        });
    }
    if let Some(url) = &cli.connect {
        v.push(Sink::Connect(url.clone()));
    }
    if cli.spawn {
        v.push(Sink::Spawn);
    }
    v
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match &cli.command {
        Some(Command::Bench(args)) => {
            sphview::bench::run(args)?;
            return Ok(ExitCode::SUCCESS);
        }
        Some(Command::Reference(args)) => {
            sphview::grid::run_reference(args)?;
            return Ok(ExitCode::SUCCESS);
        }
        Some(Command::Report(args)) => {
            sphview::report::run(args)?;
            return Ok(ExitCode::SUCCESS);
        }
        Some(Command::Sweep(args)) => {
            use sphview::sweep::Ended;
            return Ok(match sphview::sweep::run(args)? {
                Ended::Done | Ended::Emitted => ExitCode::SUCCESS,
                Ended::Incomplete => ExitCode::from(1),
                Ended::Interrupted => ExitCode::from(130),
            });
        }
        None => {}
    }
    let case = Case::load(&cli.case, &cli.set)?;
    if cli.headless {
        return run_headless(&cli, &case);
    }
    // Named by the case of each run: a chamber run started after an air-air one records to
    // runs/chamber-air-air-<time>-run2.rrd.
    let file = PathBuf::from("runs").join(format!(
        "{}-{}.rrd",
        sphview::recording::CASE_PLACEHOLDER,
        headless::timestamp()
    ));
    let opts = RecorderOptions {
        sinks: sinks(&cli, Some(file)),
        queue_frames: 4,
    };
    let worker = worker::spawn(case.clone(), Some(opts))?;
    let ui = sphview::tui::run(&case, &worker);
    let summary = worker.finish();
    let lost = match &summary.recording {
        Some(outcome) => report_recording(outcome),
        None => {
            report_files(
                &summary.recordings,
                summary.frames_written,
                summary.frames_dropped,
            );
            false
        }
    };
    if let Some(e) = &summary.error {
        eprintln!("the last run stopped: {e}");
    }
    ui?;
    Ok(if lost {
        ExitCode::from(LOST)
    } else {
        ExitCode::SUCCESS
    })
}

fn report_files(files: &[PathBuf], written: u64, dropped: u64) {
    for f in files {
        println!(
            "recording: {} ({written} frames, {dropped} dropped)",
            f.display()
        );
    }
    open_hint(files);
}

fn open_hint(files: &[PathBuf]) {
    if let Some(f) = files.first() {
        println!(
            "open it with: rerun {}   (pip install rerun-sdk==0.36.3, or cargo install rerun-cli --version 0.36.3)",
            f.display()
        );
    }
}

/// Prints what became of the recording (errors on stderr); true if something was lost.
fn report_recording(outcome: &RecordingOutcome) -> bool {
    let (ok, bad) = outcome.lines();
    for l in &ok {
        println!("{l}");
    }
    let files: Vec<PathBuf> = outcome.files.iter().map(|f| f.path.clone()).collect();
    open_hint(&files);
    for l in &bad {
        eprintln!("{l}");
    }
    outcome.failed()
}

fn run_headless(cli: &Cli, case: &Case) -> anyhow::Result<ExitCode> {
    let stop = Arc::new(AtomicBool::new(false));
    let stepping = Arc::new(AtomicBool::new(false));
    {
        // Ctrl-C while stepping stops the run and keeps what it has; before the run steps (a
        // grid reference being computed) or a second time, it ends the program at once.
        let (stop, stepping) = (stop.clone(), stepping.clone());
        let _ = ctrlc::set_handler(move || {
            if !stepping.load(Ordering::Relaxed) || stop.swap(true, Ordering::Relaxed) {
                eprintln!("interrupted");
                std::process::exit(130);
            }
        });
    }
    let out_dir = cli
        .out
        .clone()
        .unwrap_or_else(|| headless::default_out_dir(case));
    let opts = RunOptions {
        out_dir: Some(out_dir.clone()),
        progress: !cli.quiet,
        stop: Some(stop.clone()),
        stepping: Some(stepping.clone()),
        ..Default::default()
    };
    let print = |res: &headless::RunResult| {
        print!("{}", headless::table(&res.summary));
        println!(
            "  wrote {}/profiles.csv{} and summary.json",
            out_dir.display(),
            if res.sedov.is_some() {
                ", radial.csv"
            } else {
                ""
            }
        );
    };
    let sinks = sinks(cli, None);
    let mut recorder = None;
    let mut failed_start = None;
    if !sinks.is_empty() {
        // A headless recording must not lose frames to a full queue: give it room.
        let ropts = RecorderOptions {
            sinks,
            queue_frames: 64,
        };
        match Recorder::start(&ropts, &frames::run_info(case)) {
            Ok(r) => recorder = Some(RecordObserver::new(r, case)),
            Err(e) => {
                eprintln!(
                    "error: {e}\n  the run goes on without a recording; profiles.csv and summary.json are still written"
                );
                failed_start = Some(RecordingOutcome::not_started(e.to_string()));
            }
        }
    }
    if let Some(url) = recorder.as_ref().and_then(|o| o.recorder.web_url()) {
        eprintln!("web viewer: {url}");
    }
    let res = match (&mut recorder, &failed_start) {
        (Some(obs), _) => headless::run(case, &opts, obs),
        (None, Some(outcome)) => headless::run(case, &opts, &mut FailedRecording(outcome.clone())),
        (None, None) => headless::run(case, &opts, &mut NoObserver),
    };
    if let Ok(r) = &res {
        print(r);
    }
    let outcome = match &res {
        Ok(r) => r.summary.recording.clone(),
        Err(_) => recorder
            .as_ref()
            .and_then(|o| o.outcome.clone())
            .or(failed_start),
    };
    let lost = outcome.as_ref().is_some_and(report_recording);
    if let Some(obs) = &recorder
        && let Some(url) = obs.recorder.web_url()
        && res.is_ok()
        && !stop.load(Ordering::Relaxed)
    {
        // The viewer lives as long as this process: keep it up until asked to stop.
        eprintln!("the run is over; the web viewer stays up at {url}: press Ctrl-C to stop");
        while !stop.load(Ordering::Relaxed) {
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
    }
    drop(recorder);
    let res = res?;
    Ok(match res.summary.status {
        Outcome::BlowUp => ExitCode::from(3),
        Outcome::Interrupted => ExitCode::from(130),
        Outcome::Finished if lost => ExitCode::from(LOST),
        Outcome::Finished if !res.summary.validation_failures.is_empty() => ExitCode::from(1),
        Outcome::Finished => ExitCode::SUCCESS,
    })
}
