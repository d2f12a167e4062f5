//! The initial state of the mesh from a case's regions: each cell holds the volume-weighted
//! mixture of the regions covering it, with exact sub-cell fractions for the boxes.
//!
//! Within a cell, the box faces that cut it split it into sub-boxes over which the region a
//! point belongs to (the last box strictly containing it, `case::region_at`) does not
//! change: the sub-box's midpoint names its region, and its volume is that region's share of
//! the cell. Box faces within `1e-9 dx` of a cell face are taken to lie on it (no slivers).
//! A cell then gets the sums of its regions' mass, momentum and total energy (with each
//! region's `rho e = p g_k + q_k`), and its volume fraction of phase 0: the mass and energy of
//! each region are exact, and equal pressures stay equal through the mixture rule. A sub-box
//! that a disc's edge crosses is halved instead, down to `2^-10` of the cell across
//! (`case::tile_owners`).

use super::mixture::Mixture;
use super::solve::Cons;
use crate::case::{Case, tile_owners};

/// Halvings of a grid cell that a disc's edge crosses (`case::tile_owners`): its edge cells
/// are `2^-10` of the cell across.
const DISC_CELL_DEPTH: u32 = 10;

/// Box faces closer than this (in cells) to a cell face are taken to lie on it.
const SNAP_CELLS: f64 = 1e-9;

struct RegionState {
    phase0: bool,
    rho: f64,
    vel: [f64; 2],
    /// Total energy per unit volume.
    en: f64,
}

fn region_states(case: &Case, mix: &Mixture) -> Vec<RegionState> {
    case.regions
        .iter()
        .map(|r| {
            let k = case.phase_index(&r.phase).unwrap_or(0);
            let kk = k.min(1);
            let rho_e = r.p * mix.g[kk] + mix.q[kk];
            let mut vel = [0.0; 2];
            if let Some(v) = &r.velocity {
                for (d, c) in v.iter().take(2).enumerate() {
                    vel[d] = *c;
                }
            }
            RegionState {
                phase0: k == 0,
                rho: r.rho,
                vel,
                en: rho_e + 0.5 * r.rho * (vel[0] * vel[0] + vel[1] * vel[1]),
            }
        })
        .collect()
}

/// The points splitting `[lo, hi]` on axis `k`: its ends and the box faces strictly inside.
fn cuts(case: &Case, k: usize, lo: f64, hi: f64, dx: f64) -> Vec<f64> {
    let tol = SNAP_CELLS * dx;
    let mut v = vec![lo, hi];
    for r in &case.regions {
        for x in [r.shape.min[k], r.shape.max[k]] {
            if x > lo + tol && x < hi - tol {
                v.push(x);
            }
        }
    }
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// Mass, momentum, total energy and phase-0 volume of one cell `[lo, hi]` (per unit volume).
fn cell(
    case: &Case,
    states: &[RegionState],
    lo: [f64; 2],
    hi: [f64; 2],
    dx: f64,
) -> anyhow::Result<[f64; 5]> {
    let d = case.dim as usize;
    let cx = cuts(case, 0, lo[0], hi[0], dx);
    let cy = if d == 2 {
        cuts(case, 1, lo[1], hi[1], dx)
    } else {
        vec![0.0, 1.0]
    };
    let vol: f64 = (0..d).map(|k| hi[k] - lo[k]).product();
    let mut acc = [0.0; 5];
    let mut missing = None;
    for wx in cx.windows(2) {
        for wy in cy.windows(2) {
            let (tlo, thi) = ([wx[0], wy[0]], [wx[1], wy[1]]);
            let f = if d == 2 {
                (wx[1] - wx[0]) * (wy[1] - wy[0]) / vol
            } else {
                (wx[1] - wx[0]) / vol
            };
            tile_owners(case, tlo, thi, DISC_CELL_DEPTH, |r, frac| {
                let Some(r) = r else {
                    missing = Some([0.5 * (tlo[0] + thi[0]), 0.5 * (tlo[1] + thi[1])]);
                    return;
                };
                let s = &states[r];
                let f = f * frac;
                acc[0] += f * s.rho;
                acc[1] += f * s.rho * s.vel[0];
                acc[2] += f * s.rho * s.vel[1];
                acc[3] += f * s.en;
                if s.phase0 {
                    acc[4] += f;
                }
            });
        }
    }
    if let Some(mid) = missing {
        anyhow::bail!(
            "{}: region: the point {:?} of the grid reference's cell {:?}..{:?} lies in no [[region]]: cover the whole domain",
            case.file(),
            &mid[..d],
            &lo[..d],
            &hi[..d]
        );
    }
    if case.phases.len() == 1 {
        acc[4] = 1.0;
    }
    Ok(acc)
}

/// `n` cells of width `dx` from `x0`.
pub(crate) fn initial_1d(
    case: &Case,
    mix: &Mixture,
    x0: f64,
    dx: f64,
    n: usize,
) -> anyhow::Result<Cons> {
    let states = region_states(case, mix);
    let mut c = Cons::zeros(n);
    for i in 0..n {
        let lo = x0 + i as f64 * dx;
        let hi = x0 + (i + 1) as f64 * dx;
        let s = cell(case, &states, [lo, 0.0], [hi, 1.0], dx)?;
        c.set(i, s);
    }
    Ok(c)
}

/// `nx x ny` cells of side `dx` from the corner `(x0, y0)`, row-major (row `j` at `y`).
pub(crate) fn initial_2d(
    case: &Case,
    mix: &Mixture,
    corner: [f64; 2],
    dx: f64,
    nx: usize,
    ny: usize,
) -> anyhow::Result<Cons> {
    let states = region_states(case, mix);
    let mut c = Cons::zeros(nx * ny);
    for j in 0..ny {
        let ylo = corner[1] + j as f64 * dx;
        let yhi = corner[1] + (j + 1) as f64 * dx;
        for i in 0..nx {
            let xlo = corner[0] + i as f64 * dx;
            let xhi = corner[0] + (i + 1) as f64 * dx;
            let s = cell(case, &states, [xlo, ylo], [xhi, yhi], dx)?;
            c.set(j * nx + i, s);
        }
    }
    Ok(c)
}
