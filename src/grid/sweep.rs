//! One 1D sweep of the ALE step along a line of cells: a Lagrangian phase (`lagrange.rs`) that
//! moves the cell faces with the fluid, then a remap (`remap.rs`) of the moved cells back onto
//! the fixed cells. 2D applies the same sweep to rows and columns (`solve.rs`).
//!
//! The line's state is conservative per unit volume: `rho`, the momentum along the line `mn`,
//! the momentum across it `mt` (zero in 1D), the total energy `en` and the volume fraction
//! `alpha` of phase 0. Two ghost cells each side carry a mirror image of the line at a wall
//! (or its other end when periodic), so a wall face sees its own mirrored state: `u* = 0`
//! there exactly and no remap flux crosses it.

use super::mixture::{CellMix, Mixture};
use super::{lagrange, remap};

/// Ghost cells at each end of a line (the limited slopes of the cells next to an end need one
/// neighbour beyond it, and the ghost's own face state one more).
pub const GHOSTS: usize = 2;

/// What bounds a line at its ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Edge {
    /// A reflecting wall (also the mirror plane of a quarter domain).
    Wall,
    /// The line closes on itself (tests: an interface advected for many crossings).
    Periodic,
}

/// The conservative state of one line of cells, borrowed from the mesh.
pub struct LineMut<'a> {
    pub rho: &'a mut [f64],
    /// Momentum along the line.
    pub mn: &'a mut [f64],
    /// Momentum across the line (passive in this sweep; zero in 1D).
    pub mt: &'a mut [f64],
    /// Total energy per unit volume.
    pub en: &'a mut [f64],
    /// Volume fraction of phase 0.
    pub alpha: &'a mut [f64],
}

/// A state with no real sound speed (or an inverted Lagrangian cell) met in a sweep.
#[derive(Debug, Clone, thiserror::Error)]
#[error("cell {cell} of the line: {what}")]
pub struct SweepError {
    pub cell: usize,
    pub what: String,
}

/// Scratch arrays of one sweep, reused from line to line (each thread owns one).
///
/// Cell arrays have `n + 2 GHOSTS` entries (cell `i` at `i + GHOSTS`), face arrays `n + 1`
/// (face `f` between cells `f - 1` and `f`).
pub struct Work {
    pub(super) n: usize,
    // Cell-centred primitive state: at the step's start, then after the Lagrangian phase.
    pub(super) rho: Vec<f64>,
    pub(super) u: Vec<f64>,
    pub(super) ut: Vec<f64>,
    pub(super) p: Vec<f64>,
    pub(super) alpha: Vec<f64>,
    /// Each cell's mixture constants (fixed through the Lagrangian phase).
    pub(super) mix: Vec<CellMix>,
    /// Cell widths (all `dx` at the start, moved after the Lagrangian phase).
    pub(super) vol: Vec<f64>,
    // The Lagrangian phase's face states of each cell at the half step: left and right face.
    pub(super) lrho: Vec<f64>,
    pub(super) lu: Vec<f64>,
    pub(super) lp: Vec<f64>,
    pub(super) rrho: Vec<f64>,
    pub(super) ru: Vec<f64>,
    pub(super) rp: Vec<f64>,
    // Face velocity and pressure of the Lagrangian phase.
    pub(super) ustar: Vec<f64>,
    pub(super) pstar: Vec<f64>,
    // Contents of each Lagrangian cell (per unit cross-section): mass, momenta, energy.
    pub(super) mass: Vec<f64>,
    pub(super) mom_n: Vec<f64>,
    pub(super) mom_t: Vec<f64>,
    pub(super) energy: Vec<f64>,
    // Remap slopes per unit length.
    pub(super) s_rho: Vec<f64>,
    pub(super) s_u: Vec<f64>,
    pub(super) s_ut: Vec<f64>,
    pub(super) s_p: Vec<f64>,
    pub(super) s_alpha: Vec<f64>,
    // Remap fluxes through the fixed faces (positive to the right).
    pub(super) f_m: Vec<f64>,
    pub(super) f_mn: Vec<f64>,
    pub(super) f_mt: Vec<f64>,
    pub(super) f_e: Vec<f64>,
    pub(super) f_a: Vec<f64>,
}

impl Work {
    /// Scratch for lines of `n` cells.
    pub fn new(n: usize) -> Work {
        let c = || vec![0.0; n + 2 * GHOSTS];
        let f = || vec![0.0; n + 1];
        let k = || vec![0.0; n];
        Work {
            n,
            rho: c(),
            u: c(),
            ut: c(),
            p: c(),
            alpha: c(),
            mix: vec![
                CellMix {
                    g: 1.0,
                    p: 0.0,
                    inv_g: 1.0
                };
                n + 2 * GHOSTS
            ],
            vol: c(),
            lrho: c(),
            lu: c(),
            lp: c(),
            rrho: c(),
            ru: c(),
            rp: c(),
            ustar: f(),
            pstar: f(),
            mass: k(),
            mom_n: k(),
            mom_t: k(),
            energy: k(),
            s_rho: c(),
            s_u: c(),
            s_ut: c(),
            s_p: c(),
            s_alpha: c(),
            f_m: f(),
            f_mn: f(),
            f_mt: f(),
            f_e: f(),
            f_a: f(),
        }
    }
}

/// The limiter of every reconstruction: van Leer's harmonic mean of the one-sided differences
/// (second order where the solution is smooth, zero at an extremum). Symmetric in its
/// arguments and odd, to the bit, so mirrored and transposed lines give mirrored results.
#[inline]
pub fn limit(a: f64, b: f64) -> f64 {
    let ab = a * b;
    if ab > 0.0 { 2.0 * ab / (a + b) } else { 0.0 }
}

/// Fills the ghost cells of a cell array: the mirror image at a wall (`sign` = -1 for the
/// velocity along the line, +1 for everything else), a copy of the far end when periodic.
pub(super) fn fill_ghosts(v: &mut [f64], n: usize, edges: [Edge; 2], sign: f64) {
    let g = GHOSTS;
    for k in 0..g {
        v[g - 1 - k] = match edges[0] {
            Edge::Wall => sign * v[g + k],
            Edge::Periodic => v[g + n - 1 - k],
        };
        v[g + n + k] = match edges[1] {
            Edge::Wall => sign * v[g + n - 1 - k],
            Edge::Periodic => v[g + k],
        };
    }
}

/// [`fill_ghosts`] for the cells' mixture constants (even about a wall).
fn fill_ghost_mix(v: &mut [CellMix], n: usize, edges: [Edge; 2]) {
    let g = GHOSTS;
    for k in 0..g {
        v[g - 1 - k] = match edges[0] {
            Edge::Wall => v[g + k],
            Edge::Periodic => v[g + n - 1 - k],
        };
        v[g + n + k] = match edges[1] {
            Edge::Wall => v[g + n - 1 - k],
            Edge::Periodic => v[g + k],
        };
    }
}

/// One ALE sweep of `dt` along the line: Lagrangian phase, then remap onto the fixed cells
/// of width `dx`. Returns the impulse the walls gave the line, `dt (p*_left - p*_right)`
/// (per unit cross-section, along the line): what the line's momentum changed by.
pub fn sweep(
    line: LineMut<'_>,
    edges: [Edge; 2],
    dx: f64,
    dt: f64,
    mix: &Mixture,
    w: &mut Work,
) -> Result<f64, SweepError> {
    let n = line.rho.len();
    debug_assert_eq!(n, w.n);
    if n < GHOSTS {
        return Err(SweepError {
            cell: 0,
            what: format!("a line needs at least {GHOSTS} cells"),
        });
    }
    let g = GHOSTS;
    for i in 0..n {
        let rho = line.rho[i];
        let u = line.mn[i] / rho;
        let ut = line.mt[i] / rho;
        let rho_e = line.en[i] - 0.5 * (line.mn[i] * u + line.mt[i] * ut);
        let alpha = line.alpha[i];
        let cm = CellMix::new(mix, alpha);
        let p = cm.pressure(rho_e);
        if !(rho > 0.0 && rho.is_finite()) {
            return Err(SweepError {
                cell: i,
                what: format!("density {rho:e} is not positive"),
            });
        }
        let rc2 = cm.rho_c2(p);
        if !(rc2 > 0.0 && rc2.is_finite()) {
            return Err(SweepError {
                cell: i,
                what: format!(
                    "no real sound speed: rho {rho:e}, p {p:e}, alpha {alpha:.4} (p + p_ref of the mixture <= 0)"
                ),
            });
        }
        w.rho[g + i] = rho;
        w.u[g + i] = u;
        w.ut[g + i] = ut;
        w.p[g + i] = p;
        w.alpha[g + i] = alpha;
        w.mix[g + i] = cm;
    }
    fill_ghosts(&mut w.rho, n, edges, 1.0);
    fill_ghosts(&mut w.u, n, edges, -1.0);
    fill_ghosts(&mut w.ut, n, edges, 1.0);
    fill_ghosts(&mut w.p, n, edges, 1.0);
    fill_ghosts(&mut w.alpha, n, edges, 1.0);
    fill_ghost_mix(&mut w.mix, n, edges);

    lagrange::face_states(w, dx, dt);
    lagrange::face_solutions(w, edges);
    let impulse = lagrange::update(w, &line, dx, dt)?;
    remap::remap(w, line, edges, mix, dx, dt);
    Ok(impulse)
}
