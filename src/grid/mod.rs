//! The grid reference solution: an ALE multi-material solver on a fixed Cartesian mesh, the
//! stand-in for the study's reference where no exact solution exists (the 2D shock chamber),
//! and checked against the exact Riemann solution in 1D.
//!
//! # Method
//!
//! Each step is a Lagrangian phase followed by a remap onto the fixed mesh, along one axis at
//! a time (`sweep.rs`):
//!
//! - Lagrangian phase (`lagrange.rs`): cell-centred Godunov-type hydrodynamics in mass
//!   coordinates; MUSCL-Hancock (van Leer-limited slopes of `rho, u, p` and a half-step
//!   predictor from the Lagrangian primitive equations), an acoustic Riemann solver with
//!   two-shock impedances at the faces. Second order in space and time.
//! - Remap (`remap.rs`): the volume swept by each moving face carries the upwind Lagrangian
//!   cell's limited linear reconstruction of `rho, u, u_t, p, alpha` (van Leer's advection
//!   scheme, second order). Mass, momentum, total energy and phase volume move by fluxes:
//!   conserved to round-off.
//! - Mixed cells (`mixture.rs`): one velocity and one pressure; the volume fraction `alpha` of
//!   phase 0 rides with the cell through the Lagrangian phase and is remapped like any
//!   conserved volume (`D alpha / Dt = 0`: the interface closure of the Allaire-Clerc-Kokh
//!   five-equation model, with the mixture's density in place of the two partial densities);
//!   pressure from the stiffened-gas mixture rule `p = (rho e - P) / G`. The remap carries
//!   internal energy per unit volume as `p G(alpha) + P(alpha)`, which keeps a
//!   uniform-pressure, uniform-velocity interface exactly uniform (to round-off).
//! - 2D (`solve.rs`): the same 1D sweeps along rows and columns (rows in parallel; results do
//!   not depend on the thread count), each step the mean of the two sweep orders, which keeps
//!   x <-> y symmetry to the bit (and, for a state symmetric to the bit, lets one order give
//!   the other by a transpose: half the work, same bits). Reflecting walls on the domain boundary; optionally a
//!   quarter domain `x, y >= 0` with mirror walls on the axes.
//! - Time step: `dt = cfl dx / max over cells of (max(|u|, |v|) + c)`, `cfl = DEFAULT_CFL`.
//!
//! Results are cached on disk by the physical content of the case (`cache.rs`), compared with
//! SPH particles by `compare.rs`, and written by the `sphview reference` command (`cli.rs`).
//!
//! Limits: at most two phases (one volume fraction); the mixed cell carries the mixture's
//! density and energy, not each phase's (the phases share `p` and `u` there, which is what the
//! study's mixture rule asks); initial states are the case's boxes; walls only (periodic lines
//! exist for the tests).
//!
//! Measured (see `tests.rs`): 1D L1(rho) against the exact solution at 400 cells 1.8e-3
//! (air-air) and 2.9e-3 scaled (liquid-gas), order 0.75-0.88 (discontinuities); order 2.1 on a
//! smooth wave in 1D and along the diagonal in 2D; a uniform-pressure liquid-gas interface
//! stays uniform to 1e-13 after 200 cell crossings; mass, momentum (net of the walls' impulse)
//! and energy conserved to 1e-15.

mod cache;
mod cli;
mod compare;
mod init;
mod lagrange;
mod mixture;
mod remap;
mod solve;
mod sweep;
#[cfg(test)]
mod tests;

pub use cache::{Cached, cache_dir, cached_1d, cached_1d_with, cached_2d, cached_2d_with};
pub use cli::{ReferenceArgs, run_reference};
pub use compare::{GridComparison, L1Fields, compare_1d, compare_2d};
pub use mixture::Mixture;
pub use sweep::Edge;

use serde::Serialize;

use crate::case::Case;
use solve::{Cons, RunStats};

/// Version of the solver, part of every cache key: change it whenever a change to the solver
/// changes its results.
pub const SOLVER_VERSION: u32 = 2;
/// Courant number of the time step, `dt (max(|u|, |v|) + c) / dx` (each 1D sweep's Lagrangian
/// step and remap are stable to about 1). 0.8 is more accurate than 0.5 (the remap diffuses
/// less at larger Courant numbers: air-air L1(rho) -8 % at every resolution) and ran every
/// case in `cases/` and `cases/hard/` (Leblanc, water-air, 123, strong blast).
pub const DEFAULT_CFL: f64 = 0.8;
/// Cells per unit length of a 1D reference when neither the case nor the command line says.
pub const DEFAULT_CELLS_1D: usize = 3200;
/// Cells per unit length of a 2D reference when neither the case nor the command line says.
pub const DEFAULT_CELLS_2D: usize = 400;

/// Totals over the mesh (per unit cross-section in 1D): mass, momentum, total energy.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Totals {
    pub mass: f64,
    pub momentum: [f64; 2],
    pub energy: f64,
}

/// Totals at the start and the end of a run, and the impulse the walls gave the fluid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Conservation {
    pub initial: Totals,
    pub last: Totals,
    /// Time integral of the walls' force on the fluid (mirror walls of a quarter included).
    pub wall_impulse: [f64; 2],
}

/// Relative changes over a run; momentum net of the walls' impulse, relative to
/// `sqrt(mass energy)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Drift {
    pub mass: f64,
    pub momentum: [f64; 2],
    pub energy: f64,
}

impl Conservation {
    pub fn drift(&self) -> Drift {
        let (a, b) = (&self.initial, &self.last);
        let scale = (a.mass.abs() * a.energy.abs())
            .sqrt()
            .max(f64::MIN_POSITIVE);
        Drift {
            mass: (b.mass - a.mass) / a.mass,
            momentum: [0, 1]
                .map(|k| (b.momentum[k] - a.momentum[k] - self.wall_impulse[k]) / scale),
            energy: (b.energy - a.energy) / a.energy,
        }
    }
}

/// How a reference was computed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RunInfo {
    pub cells_per_unit: usize,
    pub steps: u64,
    pub cfl: f64,
    /// Wall time of the computation (of the original one, for a cached result).
    pub wall_s: f64,
    pub conservation: Conservation,
}

/// A 1D reference solution at time `t`, on cells of width `dx`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Grid1D {
    /// Cell centres.
    pub x: Vec<f64>,
    pub dx: f64,
    pub rho: Vec<f64>,
    pub u: Vec<f64>,
    pub p: Vec<f64>,
    /// Specific internal energy (of the mixture, in a mixed cell).
    pub e: Vec<f64>,
    /// Volume fraction of phase 0 (the case's first `[[phase]]`).
    pub alpha: Vec<f64>,
    pub t: f64,
    pub info: RunInfo,
}

/// Index of the cell centre at or left of `s` (in cells from the first centre) and the
/// weight of the next one, clamped to the mesh (constant beyond the outermost centres).
#[inline]
fn locate(s: f64, n: usize) -> (usize, f64) {
    if n < 2 || !s.is_finite() {
        return (0, 0.0);
    }
    let i = s.floor().clamp(0.0, (n - 2) as f64);
    (i as usize, (s - i).clamp(0.0, 1.0))
}

impl Grid1D {
    /// `[rho, u, p, e]` at `x`, linear between cell centres (constant beyond the outermost).
    pub fn sample(&self, x: f64) -> [f64; 4] {
        let n = self.x.len();
        let (i, w) = locate((x - self.x[0]) / self.dx, n);
        let j = (i + 1).min(n - 1);
        let lerp = |v: &[f64]| v[i] + w * (v[j] - v[i]);
        [lerp(&self.rho), lerp(&self.u), lerp(&self.p), lerp(&self.e)]
    }
}

/// A 2D reference solution at time `t`: `nx x ny` square cells of side `dx`, row-major
/// (cell `(i, j)` at `j nx + i`, its centre at `(x0 + (i + 1/2) dx, y0 + (j + 1/2) dx)`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Grid2D {
    pub nx: usize,
    pub ny: usize,
    /// Lower-left corner of the mesh.
    pub x0: f64,
    pub y0: f64,
    pub dx: f64,
    pub rho: Vec<f64>,
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    pub p: Vec<f64>,
    /// Specific internal energy (of the mixture, in a mixed cell).
    pub e: Vec<f64>,
    /// Volume fraction of phase 0.
    pub alpha: Vec<f64>,
    pub t: f64,
    /// The mesh covers only `x, y >= 0` of a case symmetric about both axes; `sample`
    /// mirrors it.
    pub quarter: bool,
    pub info: RunInfo,
}

impl Grid2D {
    /// Centre of cell column `i`.
    pub fn xc(&self, i: usize) -> f64 {
        self.x0 + (i as f64 + 0.5) * self.dx
    }

    /// Centre of cell row `j`.
    pub fn yc(&self, j: usize) -> f64 {
        self.y0 + (j as f64 + 0.5) * self.dx
    }

    /// `[rho, u, v, p, e]` at `(x, y)`, bilinear between cell centres (constant beyond the
    /// outermost); a quarter mesh is mirrored about both axes (`u` odd in `x`, `v` in `y`).
    pub fn sample(&self, x: f64, y: f64) -> [f64; 5] {
        let (mut x, mut y, mut sx, mut sy) = (x, y, 1.0, 1.0);
        if self.quarter {
            if x < 0.0 {
                (x, sx) = (-x, -1.0);
            }
            if y < 0.0 {
                (y, sy) = (-y, -1.0);
            }
        }
        let (i, wx) = locate((x - self.x0) / self.dx - 0.5, self.nx);
        let (j, wy) = locate((y - self.y0) / self.dx - 0.5, self.ny);
        let i1 = (i + 1).min(self.nx - 1);
        let j1 = (j + 1).min(self.ny - 1);
        let nx = self.nx;
        let bil = |f: &[f64]| {
            let lo = f[j * nx + i] + wx * (f[j * nx + i1] - f[j * nx + i]);
            let hi = f[j1 * nx + i] + wx * (f[j1 * nx + i1] - f[j1 * nx + i]);
            lo + wy * (hi - lo)
        };
        [
            bil(&self.rho),
            sx * bil(&self.u),
            sy * bil(&self.v),
            bil(&self.p),
            bil(&self.e),
        ]
    }

    /// The profile along the positive x semi-axis: cell-column centres `x > 0` and
    /// `[rho, u, p, e]` sampled at `(x, 0)`.
    pub fn axis_profile(&self) -> (Vec<f64>, [Vec<f64>; 4]) {
        let mut xs = Vec::new();
        let mut f: [Vec<f64>; 4] = Default::default();
        for i in 0..self.nx {
            let x = self.xc(i);
            if x <= 0.0 {
                continue;
            }
            let s = self.sample(x, 0.0);
            xs.push(x);
            for (q, v) in f.iter_mut().zip([s[0], s[1], s[3], s[4]]) {
                q.push(v);
            }
        }
        (xs, f)
    }
}

/// The resolution and symmetry a case asks of its grid reference: `reference.cells_per_unit`
/// (else [`DEFAULT_CELLS_1D`] or [`DEFAULT_CELLS_2D`]) and `reference.quarter` (else false).
pub fn settings(case: &Case) -> (usize, bool) {
    let cells = match case.reference.cells_per_unit {
        Some(n) => n.max(2) as usize,
        None if case.dim == 1 => DEFAULT_CELLS_1D,
        None => DEFAULT_CELLS_2D,
    };
    (cells, case.dim == 2 && case.reference.quarter == Some(true))
}

/// Cells of width `1 / cells_per_unit` along `[lo, hi]`, which must hold a whole number.
fn cells_along(
    case: &Case,
    axis: usize,
    lo: f64,
    hi: f64,
    cells_per_unit: usize,
) -> anyhow::Result<usize> {
    let x = (hi - lo) * cells_per_unit as f64;
    let n = x.round();
    if !(n >= 2.0 && (x - n).abs() <= 1e-6 * n) {
        anyhow::bail!(
            "{}: reference.cells_per_unit = {cells_per_unit}: the grid spans {lo}..{hi} on axis {axis}, {x} cells: allowed a resolution that makes a whole number of at least 2 cells",
            case.file()
        );
    }
    Ok(n as usize)
}

/// What every solve checks first: the case's dimension (`solver` names the caller) and the
/// cell count.
fn check_case(case: &Case, dim: u8, solver: &str, cells_per_unit: usize) -> anyhow::Result<()> {
    if case.dim != dim {
        anyhow::bail!(
            "{}: dim = {}: {solver} needs a {dim}D case",
            case.file(),
            case.dim
        );
    }
    if !(2..=100_000).contains(&cells_per_unit) {
        anyhow::bail!(
            "{}: reference.cells_per_unit = {cells_per_unit}: allowed a whole number from 2 to 100000",
            case.file()
        );
    }
    Ok(())
}

/// The reasons a case cannot be solved on the quarter `x, y >= 0` (none: it can).
pub fn quarter_problem(case: &Case) -> Option<String> {
    let sym = |a: f64, b: f64| (a + b).abs() <= 1e-12 * (a.abs() + b.abs()).max(1.0);
    if case.dim != 2 {
        return Some("needs a 2D case".into());
    }
    for k in 0..2 {
        if !sym(case.domain.min[k], case.domain.max[k]) {
            return Some(format!(
                "the domain is not centred on the origin on axis {k} ({}..{})",
                case.domain.min[k], case.domain.max[k]
            ));
        }
    }
    for (i, r) in case.regions.iter().enumerate() {
        for k in 0..2 {
            if !sym(r.shape.min[k], r.shape.max[k]) {
                return Some(format!(
                    "region[{i}].{} is not centred on the origin on axis {k} ({}..{})",
                    if r.disc.is_some() { "disc" } else { "box" },
                    r.shape.min[k],
                    r.shape.max[k]
                ));
            }
        }
        if r.velocity
            .as_ref()
            .is_some_and(|v| v.iter().any(|c| *c != 0.0))
        {
            return Some(format!(
                "region[{i}] moves (a mirror-symmetric region is at rest)"
            ));
        }
    }
    None
}

/// Solves a 1D case on `cells_per_unit` cells per unit length between walls at the domain's
/// ends, to `case.time.t_end`; `progress` is called with `t` after every step.
pub fn solve_1d(
    case: &Case,
    cells_per_unit: usize,
    progress: &mut dyn FnMut(f64),
) -> anyhow::Result<Grid1D> {
    check_case(case, 1, "solve_1d", cells_per_unit)?;
    let started = std::time::Instant::now();
    let mix = Mixture::of_case(case)?;
    let (lo, hi) = (case.domain.min[0], case.domain.max[0]);
    let n = cells_along(case, 0, lo, hi, cells_per_unit)?;
    let dx = (hi - lo) / n as f64;
    let mut state = init::initial_1d(case, &mix, lo, dx, n)?;
    let stats = solve::run_1d(
        &mut state,
        dx,
        &mix,
        [Edge::Wall; 2],
        case.time.t_end,
        DEFAULT_CFL,
        progress,
    )?;
    Ok(grid_1d(
        &state,
        &mix,
        lo,
        dx,
        case.time.t_end,
        cells_per_unit,
        stats,
        started,
    ))
}

#[allow(clippy::too_many_arguments)]
fn grid_1d(
    state: &Cons,
    mix: &Mixture,
    lo: f64,
    dx: f64,
    t: f64,
    cells_per_unit: usize,
    stats: RunStats,
    started: std::time::Instant,
) -> Grid1D {
    let [rho, u, _, p, e, alpha] = state.primitives(mix);
    Grid1D {
        x: (0..state.len())
            .map(|i| lo + (i as f64 + 0.5) * dx)
            .collect(),
        dx,
        rho,
        u,
        p,
        e,
        alpha,
        t,
        info: RunInfo {
            cells_per_unit,
            steps: stats.steps,
            cfl: DEFAULT_CFL,
            wall_s: started.elapsed().as_secs_f64(),
            conservation: stats.conservation,
        },
    }
}

/// Solves a 2D case on square cells, `cells_per_unit` per unit length, walls on the domain's
/// boundary, to `case.time.t_end`. With `quarter`, only `x, y >= 0` with mirror walls on the
/// axes (the case must be symmetric about both: see [`quarter_problem`]).
pub fn solve_2d(
    case: &Case,
    cells_per_unit: usize,
    quarter: bool,
    progress: &mut dyn FnMut(f64),
) -> anyhow::Result<Grid2D> {
    solve_2d_with(case, cells_per_unit, quarter, true, progress)
}

/// [`solve_2d`], with the x <-> y shortcut of `solve::run_2d` on or off.
fn solve_2d_with(
    case: &Case,
    cells_per_unit: usize,
    quarter: bool,
    shortcut: bool,
    progress: &mut dyn FnMut(f64),
) -> anyhow::Result<Grid2D> {
    check_case(case, 2, "solve_2d", cells_per_unit)?;
    if quarter && let Some(why) = quarter_problem(case) {
        anyhow::bail!(
            "{}: reference.quarter = true: {why}; allowed only for a case symmetric about x = 0 and y = 0",
            case.file()
        );
    }
    let started = std::time::Instant::now();
    let mix = Mixture::of_case(case)?;
    let (min, max) = (&case.domain.min, &case.domain.max);
    let lo = if quarter {
        [0.0, 0.0]
    } else {
        [min[0], min[1]]
    };
    let nx = cells_along(case, 0, lo[0], max[0], cells_per_unit)?;
    let ny = cells_along(case, 1, lo[1], max[1], cells_per_unit)?;
    // One cell size for both axes, so that the sweeps along x and y are the same sweep.
    let dx = (max[0] - lo[0]) / nx as f64;
    let mut state = init::initial_2d(case, &mix, lo, dx, nx, ny)?;
    let stats = solve::run_2d(
        &mut state,
        nx,
        ny,
        dx,
        &mix,
        [[Edge::Wall; 2]; 2],
        case.time.t_end,
        DEFAULT_CFL,
        shortcut,
        progress,
    )?;
    let [rho, u, v, p, e, alpha] = state.primitives(&mix);
    Ok(Grid2D {
        nx,
        ny,
        x0: lo[0],
        y0: lo[1],
        dx,
        rho,
        u,
        v,
        p,
        e,
        alpha,
        t: case.time.t_end,
        quarter,
        info: RunInfo {
            cells_per_unit,
            steps: stats.steps,
            cfl: DEFAULT_CFL,
            wall_s: started.elapsed().as_secs_f64(),
            conservation: stats.conservation,
        },
    })
}
