//! `sphview report`: reruns the study (`docs/benchmarks.md`) and writes a
//! self-contained report into a directory: `report.md` (Markdown, tables inline, figures
//! linked by relative paths), one SVG per figure and the CSV data behind each figure
//! (long form, pandas-readable), and `report.json` with every number of the tables.
//!
//! Sections: the 1D tubes against their exact solutions and the 1D grid reference (`tubes`),
//! the 2D chamber against the 2D grid reference (`chamber`), then the study's findings, each
//! marked reproduced or refuted by a number measured here (`measure`).

mod chamber;
mod measure;
pub(crate) mod plot;
mod png;
mod table;
#[cfg(test)]
mod tests;
mod tubes;

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use indicatif::ProgressBar;
use serde::Serialize;

use crate::case::Case;
use crate::headless::{self, RunOptions, RunResult};
use crate::status::NoObserver;
use table::{Table, num};

/// Rerun the study's benchmarks and write a report (Markdown, SVG figures, CSV data).
#[derive(clap::Args, Debug, Clone)]
pub struct ReportArgs {
    /// Output directory (created; files in it are overwritten).
    #[arg(long, value_name = "DIR", default_value = "report")]
    pub out: PathBuf,
    /// A smoke test of about a minute: the chamber at 16, 24 and 32 particles per unit length
    /// to t = 0.25 against a 100-cell reference (the 1D tubes are cheap and run in full).
    #[arg(long)]
    pub quick: bool,
    /// Cells per unit length of the chamber's grid reference, solved on the quarter
    /// x, y >= 0 (must make a whole number of cells on [0, 2.5]: an even number)
    /// [default: 400; with --quick 100].
    #[arg(long, value_name = "N")]
    pub grid_cells: Option<usize>,
    /// Directory holding air-air.toml, liquid-gas.toml and chamber-air-air.toml.
    #[arg(long, value_name = "DIR", default_value = "cases")]
    pub cases: PathBuf,
}

impl Default for ReportArgs {
    /// The command line's defaults.
    fn default() -> Self {
        ReportArgs {
            out: PathBuf::from("report"),
            quick: false,
            grid_cells: None,
            cases: PathBuf::from("cases"),
        }
    }
}

/// Chamber reference resolution when the command line does not say: the grid solver's 2D
/// default on the quarter domain (about 2 minutes on two threads), 100 for --quick.
fn grid_cells_2d(args: &ReportArgs) -> usize {
    args.grid_cells.unwrap_or(if args.quick {
        100
    } else {
        crate::grid::DEFAULT_CELLS_2D
    })
}

/// How a finding of the study fares here.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    Reproduced,
    /// Part of the claim holds.
    Partly,
    Refuted,
    /// No number to judge by (no reference, or the run stopped).
    NotMeasured,
}

impl Verdict {
    fn text(self) -> &'static str {
        match self {
            Verdict::Reproduced => "**reproduced**",
            Verdict::Partly => "**partly**",
            Verdict::Refuted => "**refuted**",
            Verdict::NotMeasured => "not measured",
        }
    }
}

/// One claim of the study, what was measured and the verdict.
#[derive(Debug, Clone, Serialize)]
pub struct Finding {
    pub section: String,
    pub claim: String,
    pub measured: String,
    pub verdict: Verdict,
}

/// One SPH run of the report.
#[derive(Debug, Clone, Serialize)]
pub struct RunRecord {
    pub key: String,
    pub label: String,
    pub case: String,
    pub per_unit_length: i64,
    pub overrides: Vec<String>,
    pub particles: usize,
    pub fluid_particles: usize,
    pub steps: u64,
    pub t: f64,
    pub status: String,
    pub wall_s: f64,
    pub drift_mass: f64,
    pub drift_momentum: f64,
    pub drift_energy: f64,
    /// What the run warned of without stopping (a fixed dt past the Courant limit).
    pub warnings: Vec<String>,
}

/// `label`, marked when the run did not reach its end time (its numbers are of the state where
/// it stopped).
pub(crate) fn labelled(label: &str, res: &RunResult) -> String {
    match res.summary.status {
        crate::status::Outcome::Finished => label.to_string(),
        _ => format!("{label} [STOPPED at t = {:.4e}]", res.summary.t),
    }
}

/// A section's output: its Markdown, its findings and its numbers for `report.json`.
pub struct Section {
    pub markdown: String,
    pub findings: Vec<Finding>,
    pub json: serde_json::Value,
}

/// What the sections share: the output directory, the progress counter, the run log.
pub(crate) struct Ctx {
    out: PathBuf,
    cases: PathBuf,
    quick: bool,
    bar: ProgressBar,
    runs: Vec<RunRecord>,
    /// Figures and data files written, for the closing list.
    files: Vec<String>,
}

impl Ctx {
    /// A case file of the cases directory with overrides.
    fn load(&self, file: &str, overrides: &[String]) -> anyhow::Result<Case> {
        Ok(Case::load(&self.cases.join(file), overrides)?)
    }

    /// A line above the progress bar.
    fn say(&self, msg: &str) {
        self.bar.suspend(|| eprintln!("{msg}"));
    }

    /// Runs one SPH case to its end and logs it.
    fn run(
        &mut self,
        key: &str,
        label: &str,
        case: &Case,
        overrides: &[String],
    ) -> anyhow::Result<RunResult> {
        self.bar.set_message(format!("report: {label}"));
        let res = headless::run(case, &RunOptions::default(), &mut NoObserver)?;
        let s = &res.summary;
        let status = match &s.blow_up {
            Some(b) => format!("blow-up: {b}"),
            None => format!("{:?}", s.status).to_lowercase(),
        };
        self.say(&format!(
            "  {label}: {} particles, {} steps, {:.1} s ({status})",
            s.particles, s.steps, s.wall_s
        ));
        self.runs.push(RunRecord {
            key: key.to_string(),
            label: label.to_string(),
            case: case.name.clone(),
            per_unit_length: case.resolution.per_unit_length,
            overrides: overrides.to_vec(),
            particles: s.particles,
            fluid_particles: s.fluid_particles,
            steps: s.steps,
            t: s.t,
            status,
            wall_s: s.wall_s,
            drift_mass: s.conservation_drift.mass,
            drift_momentum: s.conservation_drift.momentum,
            drift_energy: s.conservation_drift.energy,
            warnings: s.warnings.clone(),
        });
        self.bar.inc(1);
        Ok(res)
    }

    /// Writes a file of the report.
    fn write(&mut self, name: &str, text: &str) -> anyhow::Result<()> {
        let path = self.out.join(name);
        headless::write_atomic(&path, text.as_bytes())
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        self.files.push(name.to_string());
        Ok(())
    }

    /// Writes a figure and its data and returns the Markdown that shows them.
    fn figure(
        &mut self,
        name: &str,
        caption: &str,
        svg: &str,
        csv: &str,
    ) -> anyhow::Result<String> {
        self.write(&format!("{name}.svg"), svg)?;
        self.write(&format!("{name}.csv"), csv)?;
        Ok(format!(
            "![{caption}]({name}.svg)\n\n*{caption}* Data: [`{name}.csv`]({name}.csv).\n\n"
        ))
    }
}

/// `YYYY-MM-DD HH:MM:SS UTC` from `headless::timestamp()`'s `YYYYMMDD-HHMMSS`.
fn date() -> String {
    let t = headless::timestamp();
    if t.len() == 15 {
        format!(
            "{}-{}-{} {}:{}:{} UTC",
            &t[0..4],
            &t[4..6],
            &t[6..8],
            &t[9..11],
            &t[11..13],
            &t[13..15]
        )
    } else {
        t
    }
}

/// The CPU's model name from `/proc/cpuinfo`, where there is one.
fn cpu_model() -> Option<String> {
    let text = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    text.lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split_once(':'))
        .map(|(_, v)| v.trim().to_string())
}

/// Runs the `report` command: every run of the study, then `report.md` and its files in
/// `args.out`.
pub fn run(args: &ReportArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    std::fs::create_dir_all(&args.out)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", args.out.display()))?;
    let jobs = tubes::JOBS + chamber::JOBS;
    let bar = crate::progress::counter(jobs as u64, "report");
    bar.enable_steady_tick(std::time::Duration::from_millis(500));
    let mut ctx = Ctx {
        out: args.out.clone(),
        cases: args.cases.clone(),
        quick: args.quick,
        bar,
        runs: Vec::new(),
        files: Vec::new(),
    };
    ctx.say(&format!(
        "sphview report{}: {} runs into {}",
        if args.quick { " --quick" } else { "" },
        jobs,
        args.out.display()
    ));
    let result = (|| -> anyhow::Result<(Section, Section)> {
        let t = tubes::run(&mut ctx)?;
        let c = chamber::run(&mut ctx, grid_cells_2d(args))?;
        Ok((t, c))
    })();
    ctx.bar.finish_and_clear();
    let (tubes, chamber) = result?;
    let wall = started.elapsed().as_secs_f64();
    let md = document(args, &ctx, &tubes, &chamber, wall);
    let json = serde_json::json!({
        "date": date(),
        "quick": args.quick,
        "threads": rayon::current_num_threads(),
        "wall_s": wall,
        "runs": ctx.runs,
        "findings": tubes.findings.iter().chain(&chamber.findings).collect::<Vec<_>>(),
        "tubes": tubes.json,
        "chamber": chamber.json,
    });
    ctx.write("report.json", &serde_json::to_string_pretty(&json)?)?;
    ctx.write("report.md", &md)?;
    println!(
        "wrote {} ({} files) in {:.0} s",
        args.out.join("report.md").display(),
        ctx.files.len(),
        wall
    );
    Ok(())
}

fn document(args: &ReportArgs, ctx: &Ctx, tubes: &Section, chamber: &Section, wall: f64) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# sphview report: the number-density SPH study, rerun\n"
    );
    let _ = writeln!(
        md,
        "- Date: {}\n- Machine: {} rayon thread(s){}\n- Total wall time: {:.0} s ({:.1} min), {} SPH runs\n- Mode: {}\n- Command: `sphview report{} --out {} --grid-cells {}`\n",
        date(),
        rayon::current_num_threads(),
        cpu_model().map(|m| format!(", {m}")).unwrap_or_default(),
        wall,
        wall / 60.0,
        ctx.runs.len(),
        if args.quick {
            "**quick** (a smoke test: the chamber at coarse resolutions and to t = 0.25, so its numbers do not judge the study; the 1D tubes are the full runs)"
        } else {
            "full"
        },
        if args.quick { " --quick" } else { "" },
        args.out.display(),
        grid_cells_2d(args)
    );
    md.push_str(
        "The study's benchmarks and reported results are summarised in the repository's \
         `docs/benchmarks.md`, and the scheme as implemented is written out in `docs/scheme.md`.\n\n\
         What each section shows:\n\n\
         1. **1D shock tubes** (the study's figures 2 and 3): air-air at t = 0.2 and liquid-gas at \
         t = 1.5e-4, 400 particles, SPH against the exact Riemann solution and the 1D grid (ALE) \
         reference, with a zoom on the contact; the air-air tube also without the mass flux and \
         with the mass flux on `n`. L1 errors and shock and contact positions.\n\
         2. **2D shock chamber**, air-air (figures 4 to 7): the fields over the plane beside the \
         grid reference, the profiles along the positive x semi-axis at three resolutions, the \
         `alpha_rho` sweep, the conductivity, and two more variants the study describes.\n\
         3. **The study's findings, measured**: each claim beside the number that reproduces or \
         refutes it.\n\
         4. **Runs**: every SPH run's size, steps, wall time and conservation drift.\n\n",
    );
    md.push_str("## Findings at a glance\n\n");
    let mut t = Table::new(&["section", "the study says", "measured here", "verdict"]);
    t.right = vec![false; 4];
    for f in tubes.findings.iter().chain(&chamber.findings) {
        t.row(vec![
            f.section.clone(),
            f.claim.clone(),
            f.measured.clone(),
            f.verdict.text().to_string(),
        ]);
    }
    md.push_str(&t.markdown());
    if args.quick {
        md.push_str(
            "\n*Quick mode: the 2D verdicts above are at 16, 24 and 32 per unit and t = 0.25; they \
             test the pipeline, not the study.*\n",
        );
    }
    md.push_str(
        "\nVerdict rules (section 3 defines each measure): *reproduced* when the measured number \
         says what the study says, *partly* when only part of the claim holds or the effect is \
         there but weaker than claimed, *refuted* when the number says otherwise. Thresholds: \
         shocks independent of alpha_rho when the offsets spread by at most 1 spacing (partly: 2); \
         strong kinks when the excess range at the contact (what SPH adds to the reference's \
         variation there, from zero) at alpha_rho = 0 is positive and at least twice that at 0.5, \
         in both p and rho (partly: in one of them); the conductivity removes the kink when it at \
         least halves the excess range of p (partly: below 0.9 times); a pressure hump is a \
         positive p - p* at the contact larger than the negative part, small up to p* itself; convergence when L1 falls \
         at every step in resolution for rho, p and e (partly: finest below coarsest).\n\n",
    );
    md.push_str(&tubes.markdown);
    md.push_str(&chamber.markdown);
    md.push_str("## 4. Runs\n\n");
    let mut r = Table::new(&[
        "run",
        "per unit",
        "particles (fluid)",
        "steps",
        "t",
        "wall s",
        "status",
        "drift mass",
        "drift momentum",
        "drift energy",
    ]);
    r.right[6] = false;
    for run in &ctx.runs {
        r.row(vec![
            run.label.clone(),
            run.per_unit_length.to_string(),
            format!("{} ({})", run.particles, run.fluid_particles),
            run.steps.to_string(),
            num(run.t),
            format!("{:.1}", run.wall_s),
            run.status.clone(),
            format!("{:.1e}", run.drift_mass),
            format!("{:.1e}", run.drift_momentum),
            format!("{:.1e}", run.drift_energy),
        ]);
    }
    md.push_str(&r.markdown());
    md.push_str(
        "\nDrifts: relative change of total mass and energy; momentum as |P + J_walls - P0| over \
         sum m c (see `sph::Drift`). Every run's overrides are in `report.json`.\n",
    );
    let warned: Vec<&RunRecord> = ctx.runs.iter().filter(|r| !r.warnings.is_empty()).collect();
    if !warned.is_empty() {
        md.push_str("\nWarnings the runs gave (they did not stop them):\n\n");
        for r in warned {
            for w in &r.warnings {
                let _ = writeln!(md, "- {}: {w}", r.label);
            }
        }
    }
    if ctx.quick {
        md.push_str(
            "\n*Quick mode: rerun without `--quick` for the study's resolutions and t = 0.5.*\n",
        );
    }
    md
}
