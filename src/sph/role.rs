//! What a particle takes part in, by its distance from the fluid (decided per evaluation from
//! the cells around it). A boundary particle with no fluid among its candidates has no pair
//! that could change its `n`, `e` or anyone's rates (boundary particles are at rest, and every
//! rate term of two particles at rest vanishes, the pressure forces between them cancelling in
//! the wall's total), so it is left out of both passes and keeps its state. With
//! `scheme.skip_quiet`, the mobile set is the active fluid particles (`activity`), and the
//! quiet ones take the roles of boundary particles by their distance from it.

/// A fluid particle.
pub const FLUID: u8 = 0;
/// A boundary particle with fluid among its candidates: full sums and rates.
pub const NEAR: u8 = 1;
/// A boundary particle with `NEAR` ones among its candidates: it enters their sums only.
pub const HALO: u8 = 2;
/// Out of reach of everything that moves.
pub const IDLE: u8 = 3;

/// A fluid particle left out of the mobile set (`activity`): its rates are zero and the
/// integrator holds it.
#[inline(always)]
pub fn quiet(role: u8, boundary: bool) -> bool {
    role != FLUID && !boundary
}

/// Bits of `Simulation::still`, one byte a particle. The low two count the evaluations closing
/// a step (up to three) in which the particle was `HALO` or `IDLE` in a row: its rates were
/// set to exactly zero and its closing kick added them, so after two of them its state is a
/// fixed point of a held step (each `+ 0.0` has turned a `-0.0` to `+0.0` once; a second adds
/// nothing) and a held step's passes would write back the bits they find.
pub const HELD_COUNT: u8 = 0b11;
/// Set by the cell sort when the particle changed places (its packed state, kernel constants,
/// pair sums and rates, which the sort does not permute, are of another particle there).
pub const MOVED: u8 = 0x80;
/// Set by `assign_roles`: `HALO` or `IDLE` in this evaluation, held in the last two, and in
/// its place. Its packed state, kernel constants, pair sums and rates are its own and current
/// (the switch factor in the packed record aside, which only pair terms read, and it has
/// none): `pack` and the sweep pass it by, keeping only its share of the step's bound.
pub const FROZEN: u8 = 0x40;

/// Whether a particle with the `still` bits `s` (after the cell sort) is in its place and has
/// the state it had at the last evaluation: held in the last two evaluations closing a step,
/// its rates were zero in both, so the closing kick of the one before, the first kick of this
/// step (or none, `kick_and_drift`) and the closing kick of the last left its values as they
/// were when the last evaluation read them (a `-0.0` may have turned `+0.0`, an equal value).
#[inline(always)]
pub fn unchanged(s: u8) -> bool {
    s & HELD_COUNT >= 2 && s & MOVED == 0
}

/// Whether a particle of role `role`, with the `still` bits `prev` of the last evaluation and
/// the sort, is frozen in this one; and its new `still` bits (counting only when the
/// evaluation closes a step).
#[inline(always)]
pub fn still(role: u8, prev: u8, step: bool) -> u8 {
    let held = role >= HALO;
    let count = prev & HELD_COUNT;
    let frozen = held && count >= 2 && prev & MOVED == 0;
    let next = if held && step {
        (count + 1).min(HELD_COUNT)
    } else {
        0
    };
    next | if frozen { FROZEN } else { 0 }
}
