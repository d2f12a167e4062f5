//! What a particle takes part in, by its distance from the fluid (decided per evaluation from
//! the cells around it). A boundary particle with no fluid among its candidates has no pair
//! that could change its `n`, `e` or anyone's rates (boundary particles are at rest, and every
//! rate term of two particles at rest vanishes, the pressure forces between them cancelling in
//! the wall's total), so it is left out of both passes and keeps its state.

/// A fluid particle.
pub const FLUID: u8 = 0;
/// A boundary particle with fluid among its candidates: full sums and rates.
pub const NEAR: u8 = 1;
/// A boundary particle with `NEAR` ones among its candidates: it enters their sums only.
pub const HALO: u8 = 2;
/// Out of reach of everything that moves.
pub const IDLE: u8 = 3;
