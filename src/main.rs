//! The `sphview` binary: the terminal UI by default, `--headless` for validation runs.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use clap::Parser;

use sphview::case::{Case, CaseError};
use sphview::headless::{self, NoObserver, RunOptions, Status};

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

Exit codes: 0 done, 1 a [validate] threshold failed, 2 bad input, 3 blow-up, 130 interrupted.";

/// Explore number-density SPH shock physics: a steerable solver, a terminal UI and Rerun
/// recordings.
#[derive(Parser, Debug)]
#[command(name = "sphview", version, about, after_help = EXAMPLES)]
struct Cli {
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
    /// Record to this .rrd file (the TUI records to runs/<case>-<timestamp>.rrd by default).
    #[arg(long, value_name = "FILE")]
    save: Option<PathBuf>,
    /// Threads for the solver [default: all cores].
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

fn main() -> ExitCode {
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
            } else {
                eprintln!("error: {e:#}");
                ExitCode::from(1)
            }
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    let case = Case::load(&cli.case, &cli.set)?;
    if !cli.headless {
        eprintln!("the terminal UI is not built yet: run with --headless");
        return Ok(ExitCode::from(2));
    }
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed));
    }
    let out_dir = cli
        .out
        .clone()
        .unwrap_or_else(|| headless::default_out_dir(&case));
    let opts = RunOptions {
        out_dir: Some(out_dir.clone()),
        progress: !cli.quiet,
        stop: Some(stop),
    };
    let res = headless::run(&case, &opts, &mut NoObserver)?;
    print!("{}", headless::table(&res.summary));
    println!(
        "  wrote {}/profiles.csv and summary.json",
        out_dir.display()
    );
    Ok(match res.summary.status {
        Status::BlowUp => ExitCode::from(3),
        Status::Interrupted => ExitCode::from(130),
        Status::Finished if !res.summary.validation_failures.is_empty() => ExitCode::from(1),
        Status::Finished => ExitCode::SUCCESS,
    })
}
