//! `sphview reference`: compute (or load from the cache) a case's grid reference, say what was
//! done, and write its fields as CSV.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use super::{
    Cached, Drift, Grid1D, Grid2D, RunInfo, cache_dir, cached_1d_with, cached_2d_with, settings,
    solve_1d, solve_2d,
};
use crate::case::Case;
use crate::validation::{self, FIELDS};

/// Compute the grid (ALE) reference of a case and write it as CSV.
#[derive(clap::Args, Debug, Clone)]
pub struct ReferenceArgs {
    /// Case file (TOML); see cases/.
    #[arg(
        long,
        value_name = "FILE",
        default_value = "cases/chamber-air-air.toml"
    )]
    pub case: PathBuf,
    /// Override a case key, e.g. time.t_end=0.2 or region.1.p=2.0 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Cells per unit length [default: reference.cells_per_unit of the case, else 3200 in 1D,
    /// 400 in 2D].
    #[arg(long, value_name = "N")]
    pub cells: Option<usize>,
    /// 2D: solve the quarter x, y >= 0 with mirror walls on the axes (the case must be
    /// symmetric about both); also on when the case says reference.quarter = true.
    #[arg(long)]
    pub quarter: bool,
    /// Output directory [default: runs/<case>-reference-<cells>/].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Neither read nor write the cache ($SPHVIEW_CACHE, else .sphview-cache/).
    #[arg(long)]
    pub no_cache: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// What `reference.json` holds.
#[derive(Debug, Serialize)]
struct Summary<'a> {
    case: &'a str,
    case_file: String,
    dim: u8,
    cells_per_unit: usize,
    cells: [usize; 2],
    quarter: bool,
    t: f64,
    cached: bool,
    cache_file: Option<String>,
    info: RunInfo,
    drift: Drift,
    /// 1D with an exact reference: L1 of rho, u, p, e against it (absolute, then scaled by
    /// each exact field's maximum).
    exact_l1: Option<[[f64; 4]; 2]>,
}

/// Runs the `reference` command.
pub fn run_reference(args: &ReferenceArgs) -> anyhow::Result<()> {
    let case = Case::load(&args.case, &args.set)?;
    let (case_cells, case_quarter) = settings(&case);
    let quarter = args.quarter || case_quarter;
    if quarter && case.dim != 2 {
        anyhow::bail!(
            "--quarter needs a 2D case ({} is {}D)",
            case.file(),
            case.dim
        );
    }
    let cells = args.cells.unwrap_or(case_cells);
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-reference-{cells}", case.name)));
    let bar = (!args.quiet).then(|| crate::progress::bar("grid reference"));
    let t_end = case.time.t_end;
    let mut progress = |t: f64| {
        if let Some(b) = &bar {
            crate::progress::set(b, t, t_end);
        }
    };
    let started = Instant::now();
    let dir = cache_dir();
    let mut text = String::new();
    let summary = if case.dim == 1 {
        let c = if args.no_cache {
            uncached(solve_1d(&case, cells, &mut progress)?)
        } else {
            cached_1d_with(&dir, &case, cells, &mut progress)?
        };
        if let Some(b) = &bar {
            b.finish_and_clear();
        }
        let _ = writeln!(
            text,
            "grid reference: {} (1D), {cells} cells per unit length ({} cells), walls at both ends",
            case.name,
            c.grid.x.len()
        );
        let exact = validation::exact_reference(&case)?;
        let exact_l1 = exact.as_ref().map(|ex| l1_exact(&c.grid, ex));
        write_1d(&out, &c.grid)?;
        summary_text(&mut text, &c, &c.grid.info, started, false);
        if let (Some(ex), Some(l1)) = (&exact, exact_l1) {
            let valid = c.grid.t <= ex.valid_until;
            let _ = writeln!(
                text,
                "  against the exact Riemann solution{}:",
                if valid {
                    String::new()
                } else {
                    format!(
                        " (NOT valid: a wave reached a wall at t = {:.4e})",
                        ex.valid_until
                    )
                }
            );
            for (k, f) in FIELDS.iter().enumerate() {
                let _ = writeln!(
                    text,
                    "    L1({f}) = {:.3e}  (scaled by the max: {:.3e})",
                    l1[0][k], l1[1][k]
                );
            }
        }
        Summary {
            case: &case.name,
            case_file: case.file(),
            dim: 1,
            cells_per_unit: cells,
            cells: [c.grid.x.len(), 1],
            quarter: false,
            t: c.grid.t,
            cached: c.hit,
            cache_file: (!args.no_cache).then(|| c.path.display().to_string()),
            info: c.grid.info,
            drift: c.grid.info.conservation.drift(),
            exact_l1,
        }
    } else {
        let c = if args.no_cache {
            uncached(solve_2d(&case, cells, quarter, &mut progress)?)
        } else {
            cached_2d_with(&dir, &case, cells, quarter, &mut progress)?
        };
        if let Some(b) = &bar {
            b.finish_and_clear();
        }
        let g = &c.grid;
        let _ = writeln!(
            text,
            "grid reference: {} (2D), {cells} cells per unit length, {} x {} cells, {}",
            case.name,
            g.nx,
            g.ny,
            if g.quarter {
                "quarter domain x, y >= 0 (mirror walls on the axes, walls outside)"
            } else {
                "whole domain, walls on its boundary"
            }
        );
        write_2d(&out, g)?;
        summary_text(&mut text, &c, &g.info, started, true);
        Summary {
            case: &case.name,
            case_file: case.file(),
            dim: 2,
            cells_per_unit: cells,
            cells: [g.nx, g.ny],
            quarter: g.quarter,
            t: g.t,
            cached: c.hit,
            cache_file: (!args.no_cache).then(|| c.path.display().to_string()),
            info: g.info,
            drift: g.info.conservation.drift(),
            exact_l1: None,
        }
    };
    let _ = writeln!(
        text,
        "  wrote {}/reference.csv{}, reference.json",
        out.display(),
        if case.dim == 2 { ", axis.csv" } else { "" }
    );
    let json = serde_json::to_string_pretty(&summary)?;
    super::cache::write_atomic(&out.join("reference.json"), json.as_bytes())?;
    print!("{text}");
    Ok(())
}

fn uncached<G>(grid: G) -> Cached<G> {
    Cached {
        grid,
        hit: false,
        path: PathBuf::new(),
        key: String::new(),
        warning: None,
    }
}

fn summary_text<G>(
    text: &mut String,
    c: &Cached<G>,
    info: &RunInfo,
    started: Instant,
    two_d: bool,
) {
    if c.hit {
        let _ = writeln!(
            text,
            "  loaded from the cache {} in {:.2} s (computed in {:.1} s, {} steps, cfl {})",
            c.path.display(),
            started.elapsed().as_secs_f64(),
            info.wall_s,
            info.steps,
            info.cfl
        );
    } else {
        let _ = writeln!(
            text,
            "  computed: {} steps (cfl {}) in {:.2} s{}",
            info.steps,
            info.cfl,
            info.wall_s,
            if c.path.as_os_str().is_empty() {
                String::new()
            } else {
                format!(", cached as {}", c.path.display())
            }
        );
    }
    if let Some(w) = &c.warning {
        let _ = writeln!(text, "  warning: {w}");
    }
    let d = info.conservation.drift();
    let _ = writeln!(
        text,
        "  conservation drift (relative): mass {:+.2e}, energy {:+.2e}, momentum net of the walls' impulse {:+.2e}{}",
        d.mass,
        d.energy,
        d.momentum[0],
        if two_d {
            format!(" (x), {:+.2e} (y)", d.momentum[1])
        } else {
            String::new()
        }
    );
}

/// L1 of `rho, u, p, e` against the exact solution at the cell centres: absolute, scaled.
fn l1_exact(g: &Grid1D, ex: &validation::Exact) -> [[f64; 4]; 2] {
    let mut s = [0.0; 4];
    let mut max = [0.0f64; 4];
    for i in 0..g.x.len() {
        let e = ex.at(g.x[i], g.t);
        let v = [g.rho[i], g.u[i], g.p[i], g.e[i]];
        for k in 0..4 {
            s[k] += (v[k] - e[k]).abs();
            max[k] = max[k].max(e[k].abs());
        }
    }
    let n = g.x.len().max(1) as f64;
    let abs = s.map(|v| v / n);
    let mut scaled = [0.0; 4];
    for k in 0..4 {
        scaled[k] = if max[k] > 0.0 {
            abs[k] / max[k]
        } else {
            f64::NAN
        };
    }
    [abs, scaled]
}

fn write_1d(out: &Path, g: &Grid1D) -> anyhow::Result<()> {
    let mut s = String::from("x,rho,u,p,e,alpha\n");
    for i in 0..g.x.len() {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{}",
            g.x[i], g.rho[i], g.u[i], g.p[i], g.e[i], g.alpha[i]
        );
    }
    super::cache::write_atomic(&out.join("reference.csv"), s.as_bytes())?;
    Ok(())
}

fn write_2d(out: &Path, g: &Grid2D) -> anyhow::Result<()> {
    let mut s = String::from("x,y,rho,u,v,p,e,alpha\n");
    for j in 0..g.ny {
        for i in 0..g.nx {
            let k = j * g.nx + i;
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{}",
                g.xc(i),
                g.yc(j),
                g.rho[k],
                g.u[k],
                g.v[k],
                g.p[k],
                g.e[k],
                g.alpha[k]
            );
        }
    }
    super::cache::write_atomic(&out.join("reference.csv"), s.as_bytes())?;
    let (x, f) = g.axis_profile();
    let mut a = String::from("x,rho,u,p,e\n");
    for i in 0..x.len() {
        let _ = writeln!(
            a,
            "{},{},{},{},{}",
            x[i], f[0][i], f[1][i], f[2][i], f[3][i]
        );
    }
    super::cache::write_atomic(&out.join("axis.csv"), a.as_bytes())?;
    Ok(())
}
