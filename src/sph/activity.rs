//! Which fluid particles take work in an evaluation (`scheme.skip_quiet`). A fluid particle
//! whose neighbours are all at rest in its own uniform state has rates that vanish up to
//! round-off; it is *quiet*, and its rates are set to exactly zero, so its state stays as it
//! is. Decided per evaluation, at the granularity of the neighbour grid's cells:
//!
//! 1. per cell, the spread of `n`, `e` and `m` and the phases of its particles (fluid and
//!    boundary alike), and whether any moves (`|v| > REST c`), taken over the cell and its
//!    adjacent cells; a cell is *disturbed* when that spread passes `TOL` (relative), or two
//!    phases meet, or a particle moves: a contact of two uniform states disturbs the cells on
//!    both sides;
//! 2. the active set is every particle within two supports of a disturbed cell, as the cells'
//!    own reaches tell it (`CellGrid::spread_marks`, twice: the support of the largest `h` of
//!    either cell, so a rarefied core's large `h` does not dilate the set elsewhere): no
//!    particle outside it has a pair with one whose state differs from its own, nor with one
//!    that moves, nor with one whose `Omega` a disturbed particle's pairs change (a rate
//!    takes its partners' `Omega`, so a disturbance reaches two supports in one evaluation;
//!    one support and one cell left the chamber's fields 1.02e-10 of their range off). The set is taken afresh at
//!    every evaluation, so a disturbance cannot outrun it.
//!
//! A cell whose particles were all held in the last two evaluations and kept their places
//! (`role::unchanged`) has the state it had at the last marking, so its fold is kept from
//! then (`BlockCache`), and so is the test of a block of such cells: of the quiet fluid only
//! the `still` bytes are read; the blocks around a changed cell are folded again.
//!
//! Active fluid particles are the mobile set of the roles (`role`); quiet ones take the roles
//! boundary particles take, by their distance from it, and their rates are zero.
//!
//! `TOL` is 1e-12 (measured: `docs/scheme.md`, Skipping the quiet particles): the summed `n`
//! of a uniform lattice differs between its particles by some 1e-15 (round-off of a sum of
//! tens of terms), and a uniform state at rest computed in full for 165 steps drifts apart by
//! 5.6e-13 in `n` and 2.2e-14 c in velocity, while the states of a case's regions differ in their
//! leading digits (the chamber's contact of two states at rest is disturbed). `REST` is 1e-12
//! too: a particle next to a disturbance gets rates of round-off size (pairs of a lattice do
//! not cancel to the bit), some 1e-16 c of velocity a step; an exact `v == 0` would let that
//! round-off spread the active set by a reach every step, much faster than sound. A particle
//! at rest to 1e-12 c that turns quiet keeps its state, tiny velocity included, and is not
//! drifted (the integrator holds it). Where a wave has passed and left the state uniform and
//! at rest to these tolerances, particles turn quiet again; behind a real wave motion stays,
//! and they stay active.

use super::dim::Vector;
use super::eos::StiffenedGas;
use super::neighbours::{BlockCache, CellGrid};
use super::role;

/// Relative spread of `n`, `e` and `m` below which a cell and its neighbours are uniform.
pub const TOL: f64 = 1e-12;
/// Speed, relative to the particle's sound speed, below which it is at rest.
pub const REST: f64 = 1e-12;

/// What a cell holds: the range of `(n, e, m)`, of the phase indices, and whether a particle
/// moves.
#[derive(Debug, Clone, Copy)]
pub(super) struct CellState {
    lo: [f64; 3],
    hi: [f64; 3],
    phase: (u8, u8),
    moving: bool,
}

impl CellState {
    /// Of no particle.
    pub(super) const NONE: CellState = CellState {
        lo: [f64::INFINITY; 3],
        hi: [f64::NEG_INFINITY; 3],
        phase: (u8::MAX, 0),
        moving: false,
    };

    #[inline(always)]
    fn merge(a: CellState, b: CellState) -> CellState {
        let mut c = a;
        for k in 0..3 {
            c.lo[k] = a.lo[k].min(b.lo[k]);
            c.hi[k] = a.hi[k].max(b.hi[k]);
        }
        c.phase = (a.phase.0.min(b.phase.0), a.phase.1.max(b.phase.1));
        c.moving = a.moving | b.moving;
        c
    }

    /// Whether the particles it covers are at rest in one state (to `TOL`); a state that is
    /// not a number is never uniform.
    fn uniform(&self) -> bool {
        let spread = |k: usize| {
            let (lo, hi) = (self.lo[k], self.hi[k]);
            // Of no particle (lo > hi), or within the tolerance.
            lo > hi || hi - lo <= TOL * lo.abs().max(hi.abs())
        };
        !self.moving && self.phase.0 >= self.phase.1 && spread(0) && spread(1) && spread(2)
    }
}

/// The particle state `activity` reads.
pub(super) struct State<'a, V> {
    pub(super) v: &'a [V],
    pub(super) n: &'a [f64],
    pub(super) e: &'a [f64],
    pub(super) m: &'a [f64],
    pub(super) phase: &'a [u8],
    pub(super) phases: &'a [(String, StiffenedGas)],
    /// `Simulation::still` after the cell sort.
    pub(super) still: &'a [u8],
}

impl<V: Vector> State<'_, V> {
    #[inline(always)]
    fn of(&self, i: usize) -> CellState {
        let (n, e, m) = (self.n[i], self.e[i], self.m[i]);
        let v2 = self.v[i].norm2();
        // Not a number counts as moving; exactly at rest, it does not, whatever `c` is (the
        // test below gives that too: `c2.max(0.0)` is not negative), without the sound speed.
        let moving = v2 != 0.0 && {
            let eos = self.phases[self.phase[i] as usize].1;
            let rho = m * n;
            let c2 = eos.c2(rho, eos.pressure(rho, e));
            !(v2 <= REST * REST * c2.max(0.0))
        };
        CellState {
            lo: [n, e, m],
            hi: [n, e, m],
            phase: (self.phase[i], self.phase[i]),
            moving,
        }
    }
}

/// `active[c]`: whether the particles of cell `c` are within two supports of a disturbed cell
/// (see the module notes). `cache` holds the cells' states of the last call; it must be
/// invalidated whenever an evaluation runs without this call (the `still` bits then do not
/// say that a particle is as it was at the last one). The particles must be in the grid's
/// cell order.
pub(super) fn mark<V: Vector>(
    grid: &mut CellGrid,
    state: &State<'_, V>,
    cache: &mut BlockCache<CellState>,
    active: &mut Vec<bool>,
) {
    grid.test_blocks(
        (|j| state.of(j), |j| role::unchanged(state.still[j])),
        (CellState::NONE, CellState::merge),
        |c| !c.uniform(),
        cache,
        active,
    );
    // Two supports: the particles next to a disturbed one, then those next to them, whose
    // rates take the first ones' `Omega` (which the disturbed ones' sums change).
    grid.spread_marks(active);
    grid.spread_marks(active);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one(n: f64, e: f64, m: f64, phase: u8, moving: bool) -> CellState {
        CellState {
            lo: [n, e, m],
            hi: [n, e, m],
            phase: (phase, phase),
            moving,
        }
    }

    #[test]
    fn uniform_within_the_tolerance_alone() {
        let a = one(100.0, 2.5, 0.01, 0, false);
        assert!(CellState::NONE.uniform());
        assert!(a.uniform());
        let near = one(100.0 * (1.0 + 1e-14), 2.5, 0.01, 0, false);
        assert!(CellState::merge(a, near).uniform());
        let far = one(100.0 * (1.0 + 1e-9), 2.5, 0.01, 0, false);
        assert!(!CellState::merge(a, far).uniform());
        let heavier = one(100.0, 2.5, 0.0125, 0, false);
        assert!(!CellState::merge(a, heavier).uniform());
        let other_phase = one(100.0, 2.5, 0.01, 1, false);
        assert!(!CellState::merge(a, other_phase).uniform());
        assert!(!CellState::merge(a, one(100.0, 2.5, 0.01, 0, true)).uniform());
        assert!(!one(f64::NAN, 2.5, 0.01, 0, false).uniform());
    }
}
