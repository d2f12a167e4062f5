//! A run without a terminal UI: step a case to `t_end`, compare with its reference, and write
//! `profiles.csv` and `summary.json` (atomically) into an output directory.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::Serialize;

use crate::case::{Case, ReferenceKind};
use crate::grid::{self, GridComparison};
use crate::recording::RecordingOutcome;
use crate::sedov::compare::{self as sedov, SedovComparison, SedovReference};
use crate::sph::{AnySimulation, BlowUp, Drift, SchemeParams, Snapshot, StepInfo};
use crate::status::{Observer, Outcome};
use crate::validation::{self, ErrorReport, Exact};

/// Mass of one region: particles against the exact value.
#[derive(Debug, Clone, Serialize)]
pub struct RegionMass {
    pub region: String,
    pub particles: f64,
    pub exact: f64,
    pub relative_error: f64,
}

/// Everything `summary.json` holds.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub case: String,
    pub case_file: String,
    pub dim: usize,
    pub particles: usize,
    pub fluid_particles: usize,
    pub steps: u64,
    pub t: f64,
    pub t_end: f64,
    pub status: Outcome,
    pub blow_up: Option<BlowUp>,
    pub wall_s: f64,
    /// CPU seconds of the run's stepping (`crate::cputime`: its thread's inside a one-thread
    /// pool, else the process's); null where the clock cannot be read.
    pub cpu_s: Option<f64>,
    pub threads: usize,
    pub particle_steps_per_s: f64,
    pub pair_interactions_per_s: f64,
    /// Ordered pairs inside the cutoff, summed over every rate pass.
    pub pair_interactions: u64,
    pub max_courant: f64,
    pub params: SchemeParams,
    pub eta: f64,
    pub cutoff: f64,
    pub grad_h: bool,
    pub lattice_anchor: String,
    pub region_mass: Vec<RegionMass>,
    pub errors: Option<ErrorReport>,
    pub exact_valid: Option<bool>,
    /// Against the grid reference (`[reference] kind = "grid"`): L1 over the plane and along
    /// the positive x semi-axis.
    pub grid_errors: Option<GridComparison>,
    /// Where the grid reference came from (computed, or read from the cache) and its cost.
    pub grid_reference: Option<String>,
    /// Against the exact Sedov blast (`[reference] kind = "sedov"`): L1 over a disc around the
    /// blast and the shock radius.
    pub sedov_errors: Option<SedovComparison>,
    pub conservation_drift: Drift,
    pub validation_failures: Vec<String>,
    /// Things worth knowing that did not stop the run (a fixed step past the Courant limit).
    pub warnings: Vec<String>,
    /// The recording's outcome (none asked for: null): complete, or failed with the reason and
    /// the last complete frame.
    pub recording: Option<RecordingOutcome>,
    /// The fraction of the fluid particles that took work (`sph::activity`), over the steps
    /// and in the last one (1 with `scheme.skip_quiet` off).
    pub active_fraction_mean: f64,
    pub active_fraction_final: f64,
}

/// The warning a fixed time step deserves once its Courant number passes 1, with a step that
/// would be safe (Courant number 0.3).
pub fn courant_warning(info: &StepInfo) -> Option<String> {
    (info.courant > 1.0).then(|| {
        format!(
            "the fixed dt = {:e} runs at Courant number {:.3} > 1 (step {}, t = {:.4e}): results may be unstable; a safe dt is about {:.1e} (time.dt)",
            info.dt,
            info.courant,
            info.step,
            info.t,
            0.3 * info.dt / info.courant
        )
    })
}

/// Options of a headless run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub out_dir: Option<PathBuf>,
    /// Show a progress bar (only drawn when stderr is a terminal).
    pub progress: bool,
    /// Set from a Ctrl-C handler to stop the run and keep what it has.
    pub stop: Option<Arc<AtomicBool>>,
    /// Set by the run once it steps (before that, a Ctrl-C has nothing to keep: see main).
    pub stepping: Option<Arc<AtomicBool>>,
    /// Keep warnings in `summary.json` only, not on stderr (a sweep's many runs).
    pub quiet_warnings: bool,
}

/// The result of a run, kept in memory for tests and benchmarks.
pub struct RunResult {
    pub summary: Summary,
    pub snapshot: Snapshot,
    pub exact: Option<Exact>,
    pub grid: Option<GridReference>,
    pub sedov: Option<SedovReference>,
    pub out_dir: Option<PathBuf>,
}

/// A grid reference solution of either dimension.
pub enum GridReference {
    One(grid::Grid1D),
    Two(grid::Grid2D),
}

/// The grid reference a case asks for, from the cache or computed (with a progress bar).
pub fn grid_reference(
    case: &Case,
    progress: bool,
) -> anyhow::Result<Option<(GridReference, String)>> {
    if case.reference.kind != ReferenceKind::Grid {
        return Ok(None);
    }
    let (cells, quarter) = grid::settings(case);
    let bar = if progress {
        crate::progress::bar(&format!(
            "grid reference, {cells} cells per unit{}",
            if quarter { ", quarter domain" } else { "" }
        ))
    } else {
        indicatif::ProgressBar::hidden()
    };
    let t_end = case.time.t_end;
    let mut tick = |t: f64| crate::progress::set(&bar, t, t_end);
    let dir = grid::cache_dir();
    let (g, hit, path, wall) = if case.dim == 1 {
        let c = grid::cached_1d_with(&dir, case, cells, &mut tick)?;
        let wall = c.grid.info.wall_s;
        (GridReference::One(c.grid), c.hit, c.path, wall)
    } else {
        let c = grid::cached_2d_with(&dir, case, cells, quarter, &mut tick)?;
        let wall = c.grid.info.wall_s;
        (GridReference::Two(c.grid), c.hit, c.path, wall)
    };
    bar.finish_and_clear();
    let how = format!(
        "{} cells per unit{}, {} ({:.1} s to compute), {}",
        cells,
        if quarter {
            ", quarter domain with mirror walls"
        } else {
            ""
        },
        if hit {
            "read from the cache"
        } else {
            "computed"
        },
        wall,
        path.display()
    );
    Ok(Some((g, how)))
}

/// SPH against the grid reference.
pub fn grid_compare(s: &Snapshot, g: &GridReference, dx: f64) -> GridComparison {
    let fluid: Vec<bool> = s.boundary.iter().map(|b| !b).collect();
    match g {
        GridReference::One(g) => grid::compare_1d(&s.x, &s.rho, &s.p, &s.e, &fluid, g),
        GridReference::Two(g) => grid::compare_2d(&s.x, &s.y, &s.rho, &s.p, &s.e, &fluid, g, dx),
    }
}

/// Runs a case to its end time (or a blow-up, or a stop request).
pub fn run(
    case: &Case,
    opts: &RunOptions,
    observer: &mut dyn Observer,
) -> anyhow::Result<RunResult> {
    let exact = validation::exact_reference(case)?;
    let reference = grid_reference(case, opts.progress)?;
    let blast = sedov::reference(case)?;
    let mut sim = AnySimulation::new(case)?;
    let t_end = sim.t_end();
    let bar = if opts.progress {
        crate::progress::bar(&format!("{} ({} particles)", case.name, sim.len()))
    } else {
        indicatif::ProgressBar::hidden()
    };
    if let Some(flag) = &opts.stepping {
        flag.store(true, Ordering::Relaxed);
    }
    let start = Instant::now();
    let cpu = crate::cputime::Stopwatch::start();
    let mut pairs = 0u64;
    let mut active_sum = 0.0;
    let mut max_courant: f64 = 0.0;
    let mut status = Outcome::Finished;
    let mut blow_up = None;
    let mut warnings = Vec::new();
    let fixed_dt = case.time.dt.is_some();
    bar.suspend(|| observer.on_start(&sim));
    while !sim.finished() {
        if opts
            .stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed))
        {
            status = Outcome::Interrupted;
            break;
        }
        match sim.step() {
            Ok(info) => {
                pairs += info.pairs;
                active_sum += sim.active() as f64 / sim.fluid().max(1) as f64;
                max_courant = max_courant.max(info.courant);
                if fixed_dt
                    && warnings.is_empty()
                    && let Some(w) = courant_warning(&info)
                {
                    if !opts.quiet_warnings {
                        bar.suspend(|| eprintln!("warning: {w}"));
                    }
                    warnings.push(w);
                }
                observer.on_step(&mut sim, exact.as_ref());
                crate::progress::set(&bar, info.t, t_end);
            }
            Err(b) => {
                status = Outcome::BlowUp;
                blow_up = Some(b);
                break;
            }
        }
    }
    let wall_s = start.elapsed().as_secs_f64();
    let cpu_s = cpu.seconds();
    bar.finish_and_clear();
    let message = match (&status, &blow_up) {
        (Outcome::BlowUp, Some(b)) => b.to_string(),
        (Outcome::Interrupted, _) => format!("interrupted at t = {:e}", sim.time()),
        _ => "finished".to_string(),
    };
    observer.on_end(&mut sim, exact.as_ref(), status, &message);
    let recording = observer.recording();
    let snapshot = sim.snapshot();
    let errors = exact
        .as_ref()
        .map(|ex| validation::compare(&snapshot, ex, case.dx()));
    let grid_errors = reference
        .as_ref()
        .map(|(g, _)| grid_compare(&snapshot, g, case.dx()));
    let sedov_errors = blast
        .as_ref()
        .map(|b| sedov::compare(&snapshot, b, case.dx()));
    if let Some(b) = &blast {
        let rel = (b.energy_boxes - b.solution.energy) / b.solution.energy;
        // A disc's edge crosses the lattice: its sites count its area only to O(dx), which a
        // note says; box faces can be moved between particles, which a warning asks for.
        let disc = case.regions.iter().skip(1).any(|r| r.disc.is_some());
        if rel.abs() > 1e-9 && !disc {
            warnings.push(format!(
                "the lattice puts {:.6e} of blast energy in the deposit ({} particles), the boxes' areas {:.6e} ({rel:+.2e}): the exact solution takes the particles' energy (move the box faces between particles to make them agree)",
                b.solution.energy, b.deposit_particles, b.energy_boxes
            ));
        }
    }
    if let Some(c) = &sedov_errors
        && c.ambient_pressure_ratio > 1e-2
    {
        warnings.push(format!(
            "the ambient pressure is {:.2e} of the exact post-shock pressure: the Sedov solution assumes 0, so expect a slower, weaker shock",
            c.ambient_pressure_ratio
        ));
    }
    let setup = sim.setup();
    let summary = Summary {
        case: case.name.clone(),
        case_file: case.file(),
        dim: sim.dim(),
        particles: sim.len(),
        fluid_particles: snapshot.boundary.iter().filter(|b| !**b).count(),
        steps: sim.steps(),
        t: sim.time(),
        t_end,
        status,
        blow_up,
        wall_s,
        cpu_s,
        threads: rayon::current_num_threads(),
        particle_steps_per_s: sim.len() as f64 * sim.steps() as f64 / wall_s.max(1e-9),
        pair_interactions_per_s: pairs as f64 / wall_s.max(1e-9),
        pair_interactions: pairs,
        max_courant,
        params: sim.params(),
        eta: case.kernel.eta,
        cutoff: case.kernel.cutoff,
        grad_h: case.scheme.grad_h,
        lattice_anchor: format!("{:?}", setup.anchor).to_lowercase(),
        region_mass: setup
            .region_names
            .iter()
            .zip(&setup.region_mass)
            .map(|(name, &(p, x))| RegionMass {
                region: name.clone(),
                particles: p,
                exact: x,
                relative_error: if x > 0.0 { (p - x) / x } else { 0.0 },
            })
            .collect(),
        exact_valid: errors.as_ref().map(|e| e.valid),
        validation_failures: match (&errors, &grid_errors) {
            (Some(e), _) if status == Outcome::Finished => validation::check_thresholds(case, e),
            (None, Some(g)) if status == Outcome::Finished => grid_thresholds(case, g),
            _ => match &sedov_errors {
                Some(c) if status == Outcome::Finished => sedov::thresholds(case, c),
                _ => Vec::new(),
            },
        },
        sedov_errors,
        grid_errors,
        grid_reference: reference.as_ref().map(|(_, how)| how.clone()),
        errors,
        conservation_drift: sim.drift(),
        warnings,
        recording,
        active_fraction_mean: if sim.steps() > 0 {
            active_sum / sim.steps() as f64
        } else {
            sim.active() as f64 / sim.fluid().max(1) as f64
        },
        active_fraction_final: sim.active() as f64 / sim.fluid().max(1) as f64,
    };
    let grid = reference.map(|(g, _)| g);
    let out_dir = match &opts.out_dir {
        Some(dir) => {
            write_outputs(dir, &summary, &snapshot, exact.as_ref())?;
            if snapshot.dim == 2 {
                let csv = axis_csv(&snapshot, case.dx(), grid.as_ref());
                write_output(&dir.join("axis.csv"), csv.as_bytes())?;
            }
            if let Some(b) = &blast {
                write_output(
                    &dir.join("radial.csv"),
                    sedov::radial_csv(&snapshot, b).as_bytes(),
                )?;
            }
            Some(dir.clone())
        }
        None => None,
    };
    Ok(RunResult {
        summary,
        snapshot,
        exact,
        grid,
        sedov: blast,
        out_dir,
    })
}

/// `[validate]` thresholds judged on the x semi-axis L1 against a grid reference (the study's
/// profiles), absolute or scaled as the case says.
fn grid_thresholds(case: &Case, g: &GridComparison) -> Vec<String> {
    let v = &case.validate;
    let l = if v.scaled { g.axis_scaled } else { g.axis };
    let kind = if v.scaled {
        "scaled L1 along +x"
    } else {
        "L1 along +x"
    };
    validation::l1_failures(
        kind,
        &[
            ("rho", v.l1_rho, l.rho),
            ("p", v.l1_p, l.p),
            ("e", v.l1_e, l.e),
        ],
    )
}

/// `axis.csv` (2D): the fluid particles of the row on the positive x semi-axis, with the grid
/// reference at the same points when there is one.
pub fn axis_csv(s: &Snapshot, dx: f64, grid: Option<&GridReference>) -> String {
    use std::fmt::Write as _;
    let idx = crate::frames::axis_indices(s, dx);
    let mut out = String::from("x,y,rho,u,p,e");
    if grid.is_some() {
        out.push_str(",rho_ref,u_ref,p_ref,e_ref");
    }
    out.push('\n');
    for i in idx {
        let _ = write!(
            out,
            "{:e},{:e},{:e},{:e},{:e},{:e}",
            s.x[i], s.y[i], s.rho[i], s.u[i], s.p[i], s.e[i]
        );
        if let Some(GridReference::Two(g)) = grid {
            let r = g.sample(s.x[i], s.y[i]);
            let _ = write!(out, ",{:e},{:e},{:e},{:e}", r[0], r[1], r[3], r[4]);
        } else if let Some(GridReference::One(g)) = grid {
            let r = g.sample(s.x[i]);
            let _ = write!(out, ",{:e},{:e},{:e},{:e}", r[0], r[1], r[2], r[3]);
        }
        out.push('\n');
    }
    out
}

/// `runs/<case>-<UTC timestamp>/`.
pub fn default_out_dir(case: &Case) -> PathBuf {
    PathBuf::from("runs").join(format!("{}-{}", case.name, timestamp()))
}

/// UTC `YYYYMMDD-HHMMSS` (no time-zone database needed).
pub fn timestamp() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Writes `bytes` to `path` through a temporary file in the same directory (unique to this
/// process and call, so concurrent writers never share one) and a rename: a reader never sees
/// half a file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    static TMP_COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let tmp = dir.join(format!(
        ".{name}.{}.{}.tmp",
        std::process::id(),
        TMP_COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let res = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}

/// `profiles.csv`: one row per particle, in lattice order.
pub fn profiles_csv(s: &Snapshot, exact: Option<&Exact>) -> String {
    let two = s.dim > 1;
    let mut out = String::with_capacity(s.len() * 160);
    out.push_str(if two {
        "x,y,rho,n,n_sum,u,v,p,e,phase,boundary"
    } else {
        "x,rho,n,n_sum,u,p,e,phase,boundary"
    });
    if exact.is_some() {
        out.push_str(",rho_exact,u_exact,p_exact,e_exact");
    }
    out.push('\n');
    use std::fmt::Write as _;
    for i in 0..s.len() {
        let phase = s
            .phase_names
            .get(s.phase[i] as usize)
            .map(String::as_str)
            .unwrap_or("?");
        let b = s.boundary[i] as u8;
        if two {
            let _ = write!(
                out,
                "{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{phase},{b}",
                s.x[i], s.y[i], s.rho[i], s.n[i], s.n_sum[i], s.u[i], s.v[i], s.p[i], s.e[i]
            );
        } else {
            let _ = write!(
                out,
                "{:e},{:e},{:e},{:e},{:e},{:e},{:e},{phase},{b}",
                s.x[i], s.rho[i], s.n[i], s.n_sum[i], s.u[i], s.p[i], s.e[i]
            );
        }
        if let Some(ex) = exact {
            let f = ex.at(s.x[i], s.t);
            let _ = write!(out, ",{:e},{:e},{:e},{:e}", f[0], f[1], f[2], f[3]);
        }
        out.push('\n');
    }
    out
}

/// An output file or folder that could not be written (exit code 4, as for a recording).
#[derive(Debug, thiserror::Error)]
#[error("{0} (choose another folder with --out DIR, or free some space)")]
pub struct OutputError(pub String);

/// `write_atomic`, its error naming the file.
fn write_output(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    write_atomic(path, bytes)
        .map_err(|e| OutputError(format!("cannot write {}: {e}", path.display())))
}

fn write_outputs(
    dir: &Path,
    summary: &Summary,
    s: &Snapshot,
    exact: Option<&Exact>,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| {
        OutputError(format!(
            "cannot create the output directory {}: {e}",
            dir.display()
        ))
    })?;
    write_output(&dir.join("profiles.csv"), profiles_csv(s, exact).as_bytes())?;
    let json = serde_json::to_string_pretty(summary)?;
    write_output(&dir.join("summary.json"), json.as_bytes())?;
    Ok(())
}

/// The short table a headless run prints.
pub fn table(s: &Summary) -> String {
    let mut o = String::new();
    use std::fmt::Write as _;
    let _ = writeln!(
        o,
        "case {} ({}D): {} particles ({} fluid), {} steps to t = {:.4e} [{:?}]",
        s.case, s.dim, s.particles, s.fluid_particles, s.steps, s.t, s.status
    );
    let _ = writeln!(
        o,
        "  wall {:.3} s on {} thread(s): {:.3e} particle-steps/s, {:.3e} pair interactions/s",
        s.wall_s, s.threads, s.particle_steps_per_s, s.pair_interactions_per_s
    );
    if let Some(b) = &s.blow_up {
        let _ = writeln!(o, "  STOPPED: {b}");
        let _ = writeln!(
            o,
            "  what to try: a smaller time.dt, the other scheme.mass_flux_field, or lower scheme.alpha_rho / beta_rho; the outputs hold the state at the stop"
        );
    }
    for w in &s.warnings {
        let _ = writeln!(o, "  warning: {w}");
    }
    if let Some(e) = &s.errors {
        let _ = writeln!(
            o,
            "  {:<5} {:>10} {:>10} {:>10} {:>10}",
            "field", "L1", "L2", "Linf", "L1/max"
        );
        for ((f, a), (_, sc)) in e.absolute.iter().zip(&e.scaled) {
            let _ = writeln!(
                o,
                "  {:<5} {:>10.3e} {:>10.3e} {:>10.3e} {:>10.3e}",
                f, a.l1, a.l2, a.linf, sc.l1
            );
        }
        for (side, d) in &e.shocks {
            let _ = writeln!(
                o,
                "  {side} shock: {d:+.2} spacings from the exact position"
            );
        }
        if let Some(c) = e.contact {
            let _ = writeln!(o, "  contact: {c:+.2} spacings from the exact position");
        }
        if !e.valid {
            let _ = writeln!(
                o,
                "  NOTE: a wave of the exact solution reached a domain end at t = {:.4e}: the comparison is not valid at t = {:.4e}",
                e.valid_until, s.t
            );
        }
    }
    if let Some(g) = &s.grid_errors {
        if let Some(how) = &s.grid_reference {
            let _ = writeln!(o, "  grid reference: {how}");
        }
        let _ = writeln!(
            o,
            "  {:<16} {:>10} {:>10} {:>10}",
            "L1 vs grid", "rho", "p", "e"
        );
        for (name, l) in [
            ("plane", g.plane),
            ("plane / max", g.plane_scaled),
            ("+x axis", g.axis),
            ("+x axis / max", g.axis_scaled),
        ] {
            let _ = writeln!(
                o,
                "  {:<16} {:>10.3e} {:>10.3e} {:>10.3e}",
                name, l.rho, l.p, l.e
            );
        }
    }
    if let Some(c) = &s.sedov_errors {
        let _ = writeln!(
            o,
            "  Sedov blast: E = {:.6e} (alpha {:.6}, gamma {}), centre ({:.3e}, {:.3e}), exact shock radius {:.4} at t = {:.4e}",
            c.energy, c.alpha, c.gamma, c.centre[0], c.centre[1], c.shock_radius_exact, c.t
        );
        if (c.energy_boxes - c.energy).abs() > 1e-9 * c.energy {
            let _ = writeln!(
                o,
                "  (E is what the lattice's sites hold; the regions' areas give {:.6e})",
                c.energy_boxes
            );
        }
        let _ = writeln!(
            o,
            "  {:<22} {:>10} {:>10} {:>10}",
            "L1 vs Sedov", "rho", "|u|", "p"
        );
        for (name, l) in [
            (format!("r < {:.3}", c.disc_radius), c.disc),
            (format!("r < {:.3} / max", c.disc_radius), c.disc_scaled),
        ] {
            let _ = writeln!(
                o,
                "  {:<22} {:>10.3e} {:>10.3e} {:>10.3e}",
                name, l.rho, l.u, l.p
            );
        }
        match (c.shock_radius, c.shock_spacings) {
            (Some(r), Some(d)) => {
                let _ = writeln!(
                    o,
                    "  shock radius {r:.4}: {d:+.2} spacings from the exact {:.4}; ring-mean density peak {:.3} (exact {:.3})",
                    c.shock_radius_exact, c.rho_peak, c.rho_peak_exact
                );
            }
            _ => {
                let _ = writeln!(o, "  shock radius: not found in the particles' density");
            }
        }
        if let Some(d) = c.shell_spacings {
            let _ = writeln!(
                o,
                "  shell (centroid of the density excess between {} R and {} R): {d:+.2} spacings from the exact's",
                sedov::CORE_RADII,
                sedov::DISC_RADII
            );
        }
        if let Some(spread) = c.shock_spread_spacings {
            let at = |k: usize| c.sector_shock_spacings[k].unwrap_or(f64::NAN);
            let q = sedov::SECTORS / 8;
            let _ = writeln!(
                o,
                "  front by direction ({} sectors): spread {spread:.2} spacings; along +x {:+.2}, the diagonal x = y {:+.2}, +y {:+.2}",
                sedov::SECTORS,
                at(0),
                at(q),
                at(2 * q)
            );
        }
        let _ = writeln!(
            o,
            "  thermal energy within R/2: {:.4} (exact {:.4})",
            c.core_thermal, c.core_thermal_exact
        );
        if !c.valid {
            let _ = writeln!(
                o,
                "  NOTE: the exact shock reached the domain edge at t = {:.4e}: the comparison is not valid at t = {:.4e}",
                c.valid_until, c.t
            );
        }
    }
    let d = &s.conservation_drift;
    let _ = writeln!(
        o,
        "  conservation drift: mass {:.1e}, momentum {:.1e}, energy {:.2e}",
        d.mass, d.momentum, d.energy
    );
    for r in &s.region_mass {
        if r.relative_error.abs() > 1e-12 {
            let _ = writeln!(
                o,
                "  {}: particle mass {:.6e}, exact {:.6e} ({:+.2e})",
                r.region, r.particles, r.exact, r.relative_error
            );
        }
    }
    if s.validation_failures.is_empty() {
        if (s.errors.is_some() || s.sedov_errors.is_some()) && s.status == Outcome::Finished {
            let _ = writeln!(o, "  validate: passed");
        }
    } else {
        for f in &s.validation_failures {
            let _ = writeln!(o, "  validate FAILED: {f}");
        }
    }
    o
}
