//! The simulation: particle state as one array per field, the rate evaluation that calls each
//! term of the scheme, and leap-frog (kick-drift-kick) time stepping. No threads of its own
//! beyond rayon's data parallelism, no I/O.

use rayon::prelude::*;

use super::bands::{self, Slabs};
use super::dim::Vector;
use super::eos::StiffenedGas;
use super::kernel::{AtH, Gaussian};
use super::neighbours::{CellGrid, Extent};
use super::pairs::{self, Acc, List, Packed, PairKernel};
use super::params::{MassFluxField, SchemeParams};
use super::setup::{Lattice, exact_region_measures, lattice};
use super::simd;
use super::{BlowUp, Snapshot, StepInfo, Totals, density_rate, grad_h, mass_flux, pressure};
use crate::case::{Anchor, Case, CaseError};

/// Below this many particles a step runs on the calling thread: thread hand-offs would cost
/// more than they save. The results are the same either way (every sum runs in a fixed order).
const PARALLEL_MIN_PARTICLES: usize = 4096;
/// Smallest chunk of particles a rayon task takes.
const PARALLEL_CHUNK: usize = 512;
/// Fewest particles in a band of the pair scatter (`bands`), besides its two rows of cells.
const BAND_MIN_PARTICLES: usize = 256;
/// Bands a chunk of `Simulation::sweep` aims at.
const CHUNK_BANDS: usize = 5;
/// Fewest bands for which `Simulation::sweep` pipelines the passes (8 chunks).
const MIN_PIPED_BANDS: usize = 8 * CHUNK_BANDS;

/// What a particle takes part in, by its distance from the fluid (decided per evaluation from
/// the cells around it). A boundary particle with no fluid among its candidates has no pair
/// that could change its `n`, `e` or anyone's rates (boundary particles are at rest, and every
/// rate term of two particles at rest vanishes, the pressure forces between them cancelling in
/// the wall's total), so it is left out of both passes and keeps its state.
pub(super) mod role {
    /// A fluid particle.
    pub const FLUID: u8 = 0;
    /// A boundary particle with fluid among its candidates: full sums and rates.
    pub const NEAR: u8 = 1;
    /// A boundary particle with `NEAR` ones among its candidates: it enters their sums only.
    pub const HALO: u8 = 2;
    /// Out of reach of everything that moves.
    pub const IDLE: u8 = 3;
}

/// The listed pairs that do not go through a sweep's ring (those of deferred bands, and all
/// when the passes run apart): for each particle `i`, its neighbours `j > i` (at least one of
/// the two a fluid particle), in slabs of `cap` entries.
#[derive(Debug, Default)]
struct NeighbourLists {
    cap: usize,
    j: Vec<u32>,
    /// `W(r_ij, h_i)` and `W(r_ij, h_j)` of each listed pair.
    w_i: Vec<f64>,
    w_j: Vec<f64>,
    count: Vec<u32>,
}

/// The arrays the first kick and the drift write (with `h` of the drifted state), split per
/// chunk.
type Kdk1<'a, V> = (
    &'a mut [V],
    (
        &'a mut [V],
        (
            &'a mut [V],
            (
                &'a mut [f64],
                (
                    &'a mut [f64],
                    (&'a mut [f64], (&'a mut [f64], &'a mut [f64])),
                ),
            ),
        ),
    ),
);

/// `h = eta n^(-1/d)`.
#[inline(always)]
fn smoothing_length<V: Vector>(eta: f64, n: f64) -> f64 {
    eta * V::inv_dim_root(n)
}

/// How the time step is chosen.
#[derive(Debug, Clone, Copy)]
pub enum DtPolicy {
    Fixed(f64),
    /// `dt = C min_i h_i / vsig_i`, and `dt <= C sqrt(h_i / |a_i|)`.
    Cfl(f64),
}

/// Static description of a particle set, shared by every step.
#[derive(Debug, Clone)]
pub struct Setup {
    pub dim: usize,
    pub dx: f64,
    pub eta: f64,
    pub anchor: Anchor,
    pub phases: Vec<(String, StiffenedGas)>,
    pub region_names: Vec<String>,
    /// Per region: total mass of its fluid particles, and the exact mass (`rho` times the area
    /// it owns in the fluid domain).
    pub region_mass: Vec<(f64, f64)>,
}

/// A number-density SPH simulation in `V::DIM` dimensions.
pub struct Simulation<V: Vector> {
    pub setup: Setup,
    params: SchemeParams,
    kernel: Gaussian,
    dt_policy: DtPolicy,
    t_end: f64,
    // State, in cell order (`id` maps back to the lattice order).
    x: Vec<V>,
    v: Vec<V>,
    n: Vec<f64>,
    e: Vec<f64>,
    m: Vec<f64>,
    phase: Vec<u8>,
    boundary: Vec<bool>,
    id: Vec<u32>,
    // Rates at the current state.
    a: Vec<V>,
    ndot: Vec<f64>,
    edot: Vec<f64>,
    // Per-step scratch, kept so a step allocates nothing once warm.
    packed: Vec<Packed<V>>,
    /// Each particle's share of a sweep's work (`pack`), for cutting the sweep into chunks.
    cost: Vec<u8>,
    acc: Vec<Acc<V>>,
    h: Vec<f64>,
    at: Vec<AtH>,
    /// `at[i].r2_cut` alone, for the neighbour pass's vector loop to load four at a time.
    cut: Vec<f64>,
    /// Neighbour-pass sums `(sum W, sum h dW/dh)`.
    nacc: Vec<[f64; 2]>,
    /// `role::*` of each particle in this evaluation.
    role: Vec<u8>,
    near: Vec<bool>,
    bounds: Vec<usize>,
    omega: Vec<f64>,
    n_sum: Vec<f64>,
    v_half: Vec<V>,
    n_half: Vec<f64>,
    e_half: Vec<f64>,
    perm_f: Vec<f64>,
    perm_v: Vec<V>,
    perm_id: Vec<u32>,
    perm_phase: Vec<u8>,
    perm_boundary: Vec<bool>,
    grid: CellGrid,
    lists: NeighbourLists,
    /// The vector loops that run (`simd::Level`; all give the scalar loops' results).
    simd: simd::Level,
    /// Where the chunks of `sweep` start, and the particle count.
    chunk_bounds: Vec<usize>,
    /// `sweep` may pipeline the passes (where there are chunks enough).
    pipelined: bool,
    /// Each chunk's share of the checks and reductions, when the sweep takes the rates.
    posts: Vec<std::sync::Mutex<Post<V>>>,
    // Clock.
    t: f64,
    step: u64,
    dt_next: f64,
    courant: f64,
    /// `max_i vsig_i / h_i` of the last evaluation (`choose_dt`).
    rate_max: f64,
    pairs_last: u64,
    /// Force on the boundary particles in the last evaluation (discarded, as they are held at
    /// rest) and the impulse it has delivered so far: the walls' share of the momentum budget.
    wall_force: V,
    wall_impulse: V,
    initial: Totals,
}

/// What the pass after the pair sums writes of each particle: its rates and, closing a step,
/// the state the second kick gives.
struct StepOut<'a, V> {
    a: &'a mut [V],
    ndot: &'a mut [f64],
    edot: &'a mut [f64],
    v: &'a mut [V],
    n: &'a mut [f64],
    e: &'a mut [f64],
}

impl<V: Send> bands::Window for StepOut<'_, V> {
    fn split(self, at: usize) -> (Self, Self) {
        let (a0, a1) = self.a.split_at_mut(at);
        let (nd0, nd1) = self.ndot.split_at_mut(at);
        let (ed0, ed1) = self.edot.split_at_mut(at);
        let (v0, v1) = self.v.split_at_mut(at);
        let (n0, n1) = self.n.split_at_mut(at);
        let (e0, e1) = self.e.split_at_mut(at);
        (
            StepOut {
                a: a0,
                ndot: nd0,
                edot: ed0,
                v: v0,
                n: n0,
                e: e0,
            },
            StepOut {
                a: a1,
                ndot: nd1,
                edot: ed1,
                v: v1,
                n: n1,
                e: e1,
            },
        )
    }
}

/// The `Fin` of a simulation's current state (a macro, so that it borrows only the fields it
/// reads, beside the mutable borrows of the arrays the rates are written to).
macro_rules! fin {
    ($sim:ident, $kick:expr) => {
        Fin {
            kick: $kick,
            grad_h: $sim.params.grad_h,
            cfl: matches!($sim.dt_policy, DtPolicy::Cfl(_)),
            flux_rho: $sim.params.mass_flux_field == MassFluxField::Rho,
            flux_energy: $sim.params.mass_flux_in_energy && $sim.params.mass_flux_on(),
            h: &$sim.h,
            boundary: &$sim.boundary,
            v_half: &$sim.v_half,
            n_half: &$sim.n_half,
            e_half: &$sim.e_half,
        }
    };
}

/// The `StepOut` of all of a simulation's particles (a macro for the reason `fin!` is one).
macro_rules! step_out {
    ($sim:ident) => {
        StepOut {
            a: &mut $sim.a[..],
            ndot: &mut $sim.ndot[..],
            edot: &mut $sim.edot[..],
            v: &mut $sim.v[..],
            n: &mut $sim.n[..],
            e: &mut $sim.e[..],
        }
    };
}

/// What the rates of a particle need besides its packed state, pair sums and `Omega`.
struct Fin<'a, V> {
    /// The second kick's half step, when the evaluation closes a step.
    kick: Option<f64>,
    grad_h: bool,
    cfl: bool,
    flux_rho: bool,
    /// The mass flux carried into the energy equation.
    flux_energy: bool,
    h: &'a [f64],
    boundary: &'a [bool],
    v_half: &'a [V],
    n_half: &'a [f64],
    e_half: &'a [f64],
}

impl<V: Vector> Fin<'_, V> {
    /// Particle `i`'s rates from its pair sums `s` (window index `li` of `out`), its second
    /// kick, and its share of the checks and reductions in `r`.
    #[inline(always)]
    fn particle(
        &self,
        i: usize,
        p: &Packed<V>,
        s: &Acc<V>,
        omega: f64,
        (out, li): (&mut StepOut<'_, V>, usize),
        r: &mut Post<V>,
    ) {
        if self.grad_h && !(omega.is_finite() && omega > 0.0) {
            r.bad_omega = r.bad_omega.min(i);
        }
        let d_i = if self.flux_rho { s.flux / p.m } else { s.flux };
        let mut ei = pressure::energy_rate(p.p_term, p.m, s.div) + s.heat;
        if self.flux_energy {
            ei += mass_flux::energy_rate(p.p, p.m, p.n, d_i);
        }
        let ai = s.force * (1.0 / p.m) + s.visc;
        let ni = density_rate::n_rate(s.div, omega, d_i);
        if !(ai.is_finite() && ni.is_finite() && ei.is_finite()) {
            r.bad_rate = r.bad_rate.min(i);
        }
        (out.ndot[li], out.edot[li]) = (ni, ei);
        if let Some(half) = self.kick {
            // The second kick, from the half-step state.
            if !self.boundary[i] {
                out.v[li] = self.v_half[i] + ai * half;
            }
            out.n[li] = self.n_half[i] + ni * half;
            out.e[li] = self.e_half[i] + ei * half;
        }
        let h = self.h[i];
        r.rate_max = r.rate_max.max(s.vsig_max / h);
        if self.boundary[i] {
            // Held at rest: the force it felt goes to the walls' budget.
            r.add_wall(ai * p.m);
            out.a[li] = V::default();
        } else {
            out.a[li] = ai;
            // `dt <= C sqrt(h / |a|)` over the fluid.
            if self.cfl {
                let an = ai.norm2().sqrt();
                if an > 0.0 {
                    r.force_min = r.force_min.min(h / an);
                }
            }
        }
    }
}

/// The arrays a chunk of `Simulation::sweep` writes: neighbour sums, the lists (partners,
/// `W` at both smoothing lengths, counts), `n_sum`, `Omega`, packed state, pair sums and what
/// the rates write.
type SweepWindow<'a, V> = (
    &'a mut [[f64; 2]],
    (
        Slabs<'a, u32>,
        (
            Slabs<'a, f64>,
            (
                Slabs<'a, f64>,
                (
                    &'a mut [u32],
                    (
                        &'a mut [f64],
                        (
                            &'a mut [f64],
                            (&'a mut [Packed<V>], (&'a mut [Acc<V>], StepOut<'a, V>)),
                        ),
                    ),
                ),
            ),
        ),
    ),
);

/// The lists of pairs waiting for their partners' `Omega` in a chunk of a sweep, in a ring
/// that grows to what the chunk keeps waiting (a few rows of particles' lists), so it stays
/// in cache; one per thread.
#[derive(Debug, Default)]
struct Ring {
    j: Vec<u32>,
    w_i: Vec<f64>,
    w_j: Vec<f64>,
    /// Where the next list goes.
    head: usize,
    /// The waiting lists, oldest first: start, length, last partner.
    pending: std::collections::VecDeque<(u32, u32, u32)>,
}

impl Ring {
    fn reset(&mut self) {
        self.head = 0;
        self.pending.clear();
    }

    /// Where a list of up to `cap` entries can go without overwriting a waiting one: at the
    /// head, or back at the start; the ring doubles (waiting lists moved to its front) when
    /// neither has room.
    fn room(&mut self, cap: usize) -> usize {
        let len = self.j.len();
        match self.pending.front() {
            None => {
                if cap > len {
                    self.grow(cap);
                }
                self.head = 0;
                return 0;
            }
            Some(&(tail, _, _)) => {
                let tail = tail as usize;
                if self.head >= tail {
                    if self.head + cap <= len {
                        return self.head;
                    }
                    if cap < tail {
                        return 0;
                    }
                } else if self.head + cap < tail {
                    return self.head;
                }
            }
        }
        self.grow(cap);
        self.head
    }

    fn grow(&mut self, cap: usize) {
        let len = (2 * self.j.len()).max(8 * cap).max(1024);
        let (mut j, mut w_i, mut w_j) = (vec![0; len], vec![0.0; len], vec![0.0; len]);
        let mut at = 0;
        for p in self.pending.iter_mut() {
            let (s, n) = (p.0 as usize, p.1 as usize);
            j[at..at + n].copy_from_slice(&self.j[s..s + n]);
            w_i[at..at + n].copy_from_slice(&self.w_i[s..s + n]);
            w_j[at..at + n].copy_from_slice(&self.w_j[s..s + n]);
            p.0 = at as u32;
            at += n;
        }
        (self.j, self.w_i, self.w_j, self.head) = (j, w_i, w_j, at);
    }
}

thread_local! {
    static RING: std::cell::RefCell<Ring> = std::cell::RefCell::new(Ring::default());
}

/// What every chunk of a sweep shares.
struct ChunkCtx<'a, V> {
    walk: Walk<'a, V>,
    kernel: PairKernel,
    /// Chunk `c` holds the particles `bounds[c]..bounds[c + 1]`.
    bounds: &'a [usize],
    /// The bands (see `bands`): a pair's partner lies in its band or the next.
    bands: &'a [usize],
    cap: usize,
    want_omega: bool,
    /// Whether the pair terms run (else the sums alone).
    pairs: bool,
    /// Where the chunks take each particle's rates as its pair sums complete (a pipelined
    /// sweep of an evaluation), and each chunk's share of the checks and reductions.
    fin: Option<(Fin<'a, V>, &'a [std::sync::Mutex<Post<V>>])>,
}

/// The end of the band that holds particle `i` (the particle count past the last band).
fn band_end(bands: &[usize], i: usize) -> usize {
    bands[bands.partition_point(|&b| b <= i).min(bands.len() - 1)]
}

/// The start of the band that ends at the band boundary `s > 0`.
fn band_start_before(bands: &[usize], s: usize) -> usize {
    bands[bands.partition_point(|&b| b < s) - 1]
}

/// The particles odd chunk `c` of a pipelined sweep writes: from the last band of chunk
/// `c - 1` (whose pairs it runs) to the second band of chunk `c + 1` (the partners of that
/// chunk's first band, whose pairs it runs too), or to its own end if it is the last.
fn odd_span(chunks: &[usize], bands: &[usize], c: usize) -> (usize, usize) {
    let (s, e) = (chunks[c], chunks[c + 1]);
    let hi = if c + 2 < chunks.len() {
        band_end(bands, band_end(bands, e))
    } else {
        e
    };
    (band_start_before(bands, s), hi)
}

impl<'a, V: Vector> ChunkCtx<'a, V> {
    fn chunk<'w>(&'w self, c: usize, base: usize, w: SweepWindow<'w, V>) -> Chunk<'w, V> {
        let (s, e) = (self.bounds[c], self.bounds[c + 1]);
        let bands = self.bands;
        // The chunk's first and last bands, the first of the next and the last of the one
        // before.
        let first_end = band_end(bands, s);
        let last_start = band_start_before(bands, e);
        let has_next = c + 2 < self.bounds.len();
        let next_first_end = if has_next { band_end(bands, e) } else { e };
        let prev_last_start = if c > 0 {
            band_start_before(bands, s)
        } else {
            s
        };
        let even = c % 2 == 0;
        Chunk {
            ctx: self,
            c,
            base,
            w,
            range: s..e,
            first_end,
            second_end: band_end(bands, first_end).min(e),
            last_start,
            next_first_end,
            next_second_end: if has_next {
                band_end(bands, next_first_end)
            } else {
                e
            },
            prev_last_start,
            defer_first: even && c > 0,
            defer_last: even && has_next,
            even,
            hits: simd::Hits::default(),
            post: Post::new(),
        }
    }
}

/// One chunk of bands in a sweep. Chunks run as the bands of `bands::phase` do (even chunks
/// in parallel, each writing itself and the next; then the odd ones), and inside a chunk the
/// particles go in order: neighbour sums of `k` (into `k` and later particles), then, as
/// `k`'s own sums are complete, its `n_sum`, `Omega` and pressure term, then the pairs of
/// every particle whose last partner is `k` or earlier. An even chunk's first band gets sums
/// from the odd chunk before it, which runs later, and its last band has partners in the odd
/// chunk after it: their pairs wait. The odd chunk on each side runs them once its own are
/// done: the last band of the even chunk before, then the first band of the one after (whose
/// `Omega` it has just completed). Chunks have three bands or more, so the odd chunks of a
/// phase write apart. Every particle therefore receives its contributions in one order fixed
/// by the particles alone, and the results are the same bits whatever the thread count.
struct Chunk<'w, V> {
    ctx: &'w ChunkCtx<'w, V>,
    /// Its index among the sweep's chunks.
    c: usize,
    base: usize,
    w: SweepWindow<'w, V>,
    range: std::ops::Range<usize>,
    first_end: usize,
    /// The end of its second band.
    second_end: usize,
    last_start: usize,
    next_first_end: usize,
    /// The end of the next chunk's second band.
    next_second_end: usize,
    prev_last_start: usize,
    defer_first: bool,
    defer_last: bool,
    even: bool,
    /// The walks' hit buffer, shared by the chunk's particles.
    hits: simd::Hits,
    /// Its share of the checks and reductions over the particles it takes the rates of.
    post: Post<V>,
}

impl<V: Vector> Chunk<'_, V> {
    /// The sums, the per-particle terms and the pairs that need nothing of later chunks; in
    /// an odd chunk, then the pairs its even neighbours deferred. The lists of the pairs run
    /// here pass through `ring` (a few rows of particles' worth, so they stay in cache);
    /// those of the deferred bands go to the slabs (as all do when the sweep takes the sums
    /// alone, and no pair runs).
    fn main(mut self, ring: &mut Ring) {
        let (s, e) = (self.range.start, self.range.end);
        let p_end = if self.defer_last { self.last_start } else { e };
        let mut p_next = if self.defer_first { self.first_end } else { s };
        // A particle's pair sums are complete once its own pairs ran, except in the bands
        // that pairs run elsewhere reach: an even chunk's first two (its first band's pairs
        // run in the odd chunk before), an odd chunk's first (the even chunk before has its
        // last band's pairs run here, after this loop). Those take their rates later.
        let fin_from = if !self.even {
            self.first_end
        } else if self.defer_first {
            self.second_end
        } else {
            s
        };
        self.zero_sums();
        ring.reset();
        for k in s..e {
            self.prefetch(k + 4);
            if !self.ctx.pairs || k < p_next || k >= p_end {
                self.sums(k);
            } else {
                self.sums_into(k, ring);
            }
            if !(self.defer_first && k < self.first_end) {
                self.complete(k);
            }
            while let Some(&(start, count, last)) = ring.pending.front()
                && last as usize <= k
            {
                self.pairs_from(p_next, ring, start as usize, count as usize);
                if p_next >= fin_from {
                    self.finish(p_next);
                }
                ring.pending.pop_front();
                p_next += 1;
            }
        }
        if !self.defer_last {
            // An odd chunk completes the sums of the next (even) chunk's first band.
            for k in e..self.next_first_end {
                self.complete(k);
            }
        }
        while let Some((start, count, _)) = ring.pending.pop_front() {
            self.pairs_from(p_next, ring, start as usize, count as usize);
            if p_next >= fin_from {
                self.finish(p_next);
            }
            p_next += 1;
        }
        debug_assert!(!self.ctx.pairs || p_next == p_end);
        if self.ctx.pairs && !self.even {
            // Every partner of these is complete now: the last band of the chunk before (its
            // partners there and in this chunk's first band), the first band of the chunk
            // after (there and in its second band, which that chunk completed).
            // Then their rates, and those of the bands they complete: this chunk's first,
            // the next chunk's second.
            for i in self.prev_last_start..s {
                self.pairs(i);
                self.finish(i);
            }
            for i in s..self.first_end {
                self.finish(i);
            }
            for i in e..self.next_first_end {
                self.pairs(i);
                self.finish(i);
            }
            for i in self.next_first_end..self.next_second_end {
                self.finish(i);
            }
        }
        if let Some((_, posts)) = &self.ctx.fin {
            *posts[self.c].lock().unwrap_or_else(|e| e.into_inner()) = self.post;
        }
    }

    /// Particle `i`'s pair sums are complete: its rates (when the chunks take them).
    #[inline(always)]
    fn finish(&mut self, i: usize) {
        if let Some((fin, _)) = &self.ctx.fin {
            let li = i - self.base;
            let (_, (_, (_, (_, (_, (_, (omega, (packed, (acc, out))))))))) = &mut self.w;
            fin.particle(
                i,
                &packed[li],
                &acc[li],
                omega[li],
                (out, li),
                &mut self.post,
            );
        }
    }

    /// Fetches into the cache the records of particle `i` that `start_pairs` and `complete`
    /// write first in this sweep (written by `pack` a pass before, so out of cache by now).
    #[inline(always)]
    fn prefetch(&self, i: usize) {
        let (_, (_, (_, (_, (_, (_, (_, (packed, (acc, _))))))))) = &self.w;
        pairs::prefetch(packed, acc.as_ptr(), i - self.base);
    }

    /// The neighbour sums of `i`, its list into `ring`.
    #[inline(always)]
    fn sums_into(&mut self, i: usize, ring: &mut Ring) {
        let cap = self.ctx.cap;
        let start = ring.room(cap);
        let slots = start..start + cap;
        let out = (
            &mut ring.j[slots.clone()],
            &mut ring.w_i[slots.clone()],
            &mut ring.w_j[slots],
        );
        self.start_pairs(i);
        let (nacc, (_, (_, (_, (counts, _))))) = &mut self.w;
        let kept = walk(self.ctx, self.base, (nacc, counts), i, out, &mut self.hits).min(cap);
        let last = if kept == 0 {
            i
        } else {
            ring.j[start + kept - 1] as usize
        };
        ring.head = start + kept;
        ring.pending
            .push_back((start as u32, kept as u32, last as u32));
    }

    /// The pairs of `i` from its list in `ring`.
    #[inline(always)]
    fn pairs_from(&mut self, i: usize, ring: &Ring, start: usize, count: usize) {
        let list = List {
            j: &ring.j[start..start + count],
            w_i: &ring.w_i[start..start + count],
            w_j: &ring.w_j[start..start + count],
        };
        let (_, (_, (_, (_, (_, (_, (_, (packed, (acc, _))))))))) = &mut self.w;
        pair_terms(self.ctx, self.base, packed, acc, i, list);
    }

    /// The neighbour sums of a one-band chunk when the passes run apart; an odd band (the
    /// second of its particles' contributors) then completes itself and the next band, and
    /// the first band completes itself.
    fn sums_apart(mut self) {
        self.zero_sums();
        for k in self.range.clone() {
            self.sums(k);
        }
        let (s, e) = (self.range.start, self.range.end);
        if !self.even {
            for k in s..self.next_first_end {
                self.complete(k);
            }
        } else if s == 0 {
            for k in s..e {
                self.complete(k);
            }
        }
    }

    /// The pairs of a one-band chunk when the passes run apart.
    fn pairs_apart(mut self) {
        for i in self.range.clone() {
            self.pairs(i);
        }
    }

    /// The neighbour sums of `i`, its list into its slab.
    #[inline(always)]
    fn sums(&mut self, i: usize) {
        self.start_pairs(i);
        let (li, cap) = (i - self.base, self.ctx.cap);
        let (nacc, (js, (wis, (wjs, (counts, _))))) = &mut self.w;
        let slab = li * cap..(li + 1) * cap;
        let out = (
            &mut js.data[slab.clone()],
            &mut wis.data[slab.clone()],
            &mut wjs.data[slab],
        );
        walk(self.ctx, self.base, (nacc, counts), i, out, &mut self.hits);
    }

    /// Zeroes the neighbour sums of the window (a phase-0 chunk and the next): the first
    /// sums any of its particles receive come from this chunk, as the chunks before run in
    /// the same phase or later. Done here, while the chunk is about to be walked, rather
    /// than in a pass of its own over every particle.
    fn zero_sums(&mut self) {
        if self.even {
            self.w.0.fill([0.0; 2]);
        }
    }

    /// Starts particle `i`'s pair sums, as its walk begins: no pair term reaches `i` before
    /// (a pair runs once the sums, and so the walks, of both its particles are complete).
    /// Zero, with the signal speed's floor `2 c_i`.
    #[inline(always)]
    fn start_pairs(&mut self, i: usize) {
        if self.ctx.pairs {
            let li = i - self.base;
            let (_, (_, (_, (_, (_, (_, (_, (packed, (acc, _))))))))) = &mut self.w;
            acc[li] = Acc {
                vsig_max: 2.0 * packed[li].c,
                ..Acc::default()
            };
        }
    }

    /// Particle `i`'s sums are complete: its `n_sum`, `Omega` and pressure term.
    #[inline(always)]
    fn complete(&mut self, i: usize) {
        let li = i - self.base;
        let (nacc, (_, (_, (_, (_, (n_sum, (omega, (packed, _)))))))) = &mut self.w;
        if self.ctx.walk.roles[i] <= role::NEAR {
            n_sum[li] = nacc[li][0];
            if self.ctx.want_omega {
                omega[li] = grad_h::omega(packed[li].n, V::DIM, nacc[li][1]);
            }
        }
        let p = &mut packed[li];
        p.p_term = pressure::p_term(p.p, omega[li], p.n);
    }

    /// The listed pairs of `i` (a slab that overflowed is read no further: the sweep is
    /// redone).
    #[inline(always)]
    fn listed(&self, i: usize) -> std::ops::Range<usize> {
        let (li, cap) = (i - self.base, self.ctx.cap);
        let count = (self.w.1.1.1.1.0[li] as usize).min(cap);
        li * cap..li * cap + count
    }

    /// The pairs of `i` from its list in its slab.
    #[inline(always)]
    fn pairs(&mut self, i: usize) {
        let slab = self.listed(i);
        let (_, (js, (wis, (wjs, (_, (_, (_, (packed, (acc, _))))))))) = &mut self.w;
        let list = List {
            j: &js.data[slab.clone()],
            w_i: &wis.data[slab.clone()],
            w_j: &wjs.data[slab],
        };
        pair_terms(self.ctx, self.base, packed, acc, i, list);
    }
}

/// The walk of particle `i` (window from particle `base`): its sums into `nacc`, its count into
/// `counts`, its list into `out`; returns the count.
#[inline(always)]
fn walk<V: Vector>(
    ctx: &ChunkCtx<V>,
    base: usize,
    (nacc, counts): (&mut [[f64; 2]], &mut [u32]),
    i: usize,
    out: (&mut [u32], &mut [f64], &mut [f64]),
    hits: &mut simd::Hits,
) -> usize {
    let count = ctx.walk.particle(i, (nacc, base), out, hits);
    counts[i - base] = count as u32;
    count
}

/// The pair terms of particle `i`'s `list`: the partners' shares into `acc`, its own added to
/// `acc[i]` (windows from particle `base`).
#[inline(always)]
fn pair_terms<V: Vector>(
    ctx: &ChunkCtx<V>,
    base: usize,
    packed: &[Packed<V>],
    acc: &mut [Acc<V>],
    i: usize,
    list: List,
) {
    let sum = ctx
        .kernel
        .run(packed, i, list, (&mut *acc, base), ctx.walk.simd);
    acc[i - base].add(&sum);
}

/// What the pass after a sweep gathers over the particles (`Simulation::evaluate`): the first
/// particle with a bad `Omega` and with a non-finite rate (`usize::MAX` if none), the largest
/// `vsig / h`, the smallest `h / |a|` of the fluid (under a CFL policy alone; its square root,
/// taken once, is the smallest `sqrt(h / |a|)` to the bit, the root being monotone) and the
/// force on the walls. Maxima and minima are the same in any order; the wall force is a
/// compensated sum in particle order over a chunk of particles, the chunks' sums merged along a
/// fixed halving (`bands::reduce`'s, or the sweep's chunks'). (The pair count comes from the
/// sweep, which reads the list lengths anyway.)
#[derive(Debug, Clone, Copy)]
struct Post<V> {
    bad_omega: usize,
    bad_rate: usize,
    rate_max: f64,
    force_min: f64,
    wall: V,
    /// What the compensated (Kahan) sum of `wall` has lost so far, negated: the walls' forces
    /// are large and opposing, and a chunk sums thousands of them in a row.
    wall_lost: V,
}

impl<V: Vector> Post<V> {
    fn new() -> Self {
        Post {
            bad_omega: usize::MAX,
            bad_rate: usize::MAX,
            rate_max: 0.0,
            force_min: f64::INFINITY,
            wall: V::default(),
            wall_lost: V::default(),
        }
    }

    fn merge(a: Self, b: Self) -> Self {
        Post {
            bad_omega: a.bad_omega.min(b.bad_omega),
            bad_rate: a.bad_rate.min(b.bad_rate),
            rate_max: a.rate_max.max(b.rate_max),
            force_min: a.force_min.min(b.force_min),
            wall: a.wall + b.wall,
            wall_lost: a.wall_lost + b.wall_lost,
        }
    }

    #[inline(always)]
    fn add_wall(&mut self, f: V) {
        let y = f - self.wall_lost;
        let t = self.wall + y;
        self.wall_lost = (t - self.wall) - y;
        self.wall = t;
    }

    /// The force on the walls.
    fn wall_force(&self) -> V {
        self.wall - self.wall_lost
    }
}

/// What the neighbour walk of one particle reads (`Simulation::sweep`).
struct Walk<'a, V> {
    kernel: Gaussian,
    grid: &'a CellGrid,
    x: &'a [V],
    at: &'a [AtH],
    cut: &'a [f64],
    roles: &'a [u8],
    simd: simd::Level,
}

impl<'a, V: Vector> Walk<'a, V> {
    fn check(self) -> Self {
        let np = self.x.len();
        debug_assert!(
            self.at.len() == np,
            "the kernel constants of `h` must be current"
        );
        debug_assert!(
            self.grid.is_sorted() && self.grid.len() == np,
            "sort_by_cell must run first"
        );
        self
    }

    /// Particle `i`'s pairs with its later candidates: the sums of both sides into
    /// `nacc[.. - base]` (its own added once, at the end), the pairs the pair pass needs into
    /// `(js, wis, wjs)` while they fit. Returns how many it has (0 for `HALO` and `IDLE`
    /// particles, which list none, and for `IDLE` ones, which take no sums).
    #[inline(always)]
    fn particle(
        &self,
        i: usize,
        (nacc, base): (&mut [[f64; 2]], usize),
        (js, wis, wjs): (&mut [u32], &mut [f64], &mut [f64]),
        hits: &mut simd::Hits,
    ) -> usize {
        let (kernel, x, at, cut, roles) = (self.kernel, self.x, self.at, self.cut, self.roles);
        if roles[i] > role::HALO {
            return 0;
        }
        let run = simd::Run {
            kernel,
            xi: x[i],
            ati: at[i],
            role_i: roles[i],
            x,
            at,
            cut,
            roles,
        };
        let mut out = simd::Out {
            sum: {
                let (w0, dw0) = kernel.w_h_dwdh_self(&at[i]);
                [w0, dw0]
            },
            nacc: &mut *nacc,
            base,
            js,
            wis,
            wjs,
            count: 0,
        };
        let mut finder = simd::Finder::new(&run, self.simd, hits);
        self.grid
            .for_each_later_run(i, |s, e| finder.run(s, e, &mut out));
        finder.finish(&mut out);
        let (sum, count) = (out.sum, out.count);
        let o = &mut nacc[i - base];
        o[0] += sum[0];
        o[1] += sum[1];
        count
    }
}

impl<V: Vector> Simulation<V> {
    /// Lays out the particles of a case and evaluates the rates at `t = 0`.
    pub fn new(case: &Case) -> Result<Simulation<V>, CaseError> {
        debug_assert_eq!(case.dim as usize, V::DIM);
        let Lattice { sites, anchor, dx } = lattice::<V>(case)?;
        let dim = V::DIM;
        let vol = dx.powi(dim as i32);
        let phases: Vec<(String, StiffenedGas)> = case
            .phases
            .iter()
            .map(|p| {
                (
                    p.name.clone(),
                    StiffenedGas {
                        gamma: p.gamma,
                        p_ref: p.p_ref,
                    },
                )
            })
            .collect();
        let np = sites.len();
        let mut x = Vec::with_capacity(np);
        let mut v = Vec::with_capacity(np);
        let mut e = Vec::with_capacity(np);
        let mut m = Vec::with_capacity(np);
        let mut phase = Vec::with_capacity(np);
        let mut boundary = Vec::with_capacity(np);
        let mut region_mass = vec![(0.0, 0.0); case.regions.len()];
        for s in &sites {
            let r = &case.regions[s.region];
            let pi = case.phase_index(&r.phase).unwrap_or(0);
            x.push(s.x);
            v.push(if s.boundary {
                V::default()
            } else {
                r.velocity.as_deref().map(V::from_slice).unwrap_or_default()
            });
            e.push(phases[pi].1.energy(r.rho, r.p));
            m.push(r.rho * vol);
            phase.push(pi as u8);
            boundary.push(s.boundary);
            if !s.boundary {
                region_mass[s.region].0 += r.rho * vol;
            }
        }
        for (rm, (meas, r)) in region_mass
            .iter_mut()
            .zip(exact_region_measures(case).into_iter().zip(&case.regions))
        {
            rm.1 = meas * r.rho;
        }
        let dt_policy = match (case.time.dt, case.time.cfl) {
            (Some(dt), _) => DtPolicy::Fixed(dt),
            (None, Some(c)) => DtPolicy::Cfl(c),
            (None, None) => DtPolicy::Cfl(0.3),
        };
        let setup = Setup {
            dim,
            dx,
            eta: case.kernel.eta,
            anchor,
            phases,
            region_names: case
                .regions
                .iter()
                .enumerate()
                .map(|(i, r)| format!("region[{i}] ({})", r.phase))
                .collect(),
            region_mass,
        };
        let mut sim = Simulation {
            setup,
            params: case.params(),
            kernel: Gaussian::new(dim, case.kernel.cutoff),
            dt_policy,
            t_end: case.time.t_end,
            n: vec![0.0; np],
            x,
            v,
            e,
            m,
            phase,
            boundary,
            id: (0..np as u32).collect(),
            a: vec![V::default(); np],
            ndot: vec![0.0; np],
            edot: vec![0.0; np],
            packed: Vec::with_capacity(np),
            cost: Vec::with_capacity(np),
            acc: vec![Acc::default(); np],
            h: vec![0.0; np],
            at: Vec::with_capacity(np),
            cut: Vec::with_capacity(np),
            nacc: Vec::with_capacity(np),
            role: vec![role::NEAR; np],
            near: Vec::with_capacity(np),
            bounds: Vec::new(),
            omega: vec![1.0; np],
            n_sum: vec![0.0; np],
            v_half: vec![V::default(); np],
            n_half: vec![0.0; np],
            e_half: vec![0.0; np],
            perm_f: Vec::with_capacity(np),
            perm_v: Vec::with_capacity(np),
            perm_id: Vec::with_capacity(np),
            perm_phase: Vec::with_capacity(np),
            perm_boundary: Vec::with_capacity(np),
            grid: CellGrid::default(),
            simd: simd::Level::best(),
            chunk_bounds: Vec::new(),
            pipelined: true,
            posts: Vec::new(),
            lists: NeighbourLists {
                // The mean count of a uniform lattice (half of which are later neighbours) and
                // a margin; grown on demand.
                cap: if dim == 1 {
                    (2.0 * case.kernel.cutoff * case.kernel.eta).ceil() as usize + 4
                } else {
                    (std::f64::consts::PI * (case.kernel.cutoff * case.kernel.eta).powi(2)).ceil()
                        as usize
                        + 8
                },
                ..Default::default()
            },
            t: 0.0,
            step: 0,
            dt_next: 0.0,
            courant: 0.0,
            rate_max: 0.0,
            pairs_last: 0,
            wall_force: V::default(),
            wall_impulse: V::default(),
            initial: Totals::default(),
        };
        // Start-up number density by summation (eq. 1), at the lattice's `h = eta dx`, for every
        // particle (boundary ones far from the fluid keep it).
        sim.h.fill(sim.setup.eta * dx);
        sim.n.fill(1.0 / vol);
        sim.sort_by_cell(Extent::of(&sim.x, &sim.h));
        for (r, &b) in sim.role.iter_mut().zip(&sim.boundary) {
            *r = if b { role::NEAR } else { role::FLUID };
        }
        let refused = |b: BlowUp| CaseError::Invalid {
            file: case.file(),
            key: "region".into(),
            value: format!("particle {} ({})", b.particle, b.phase),
            allowed: format!("the initial state is not admissible: {}", b.what),
        };
        // The neighbour sums alone (its pressure terms need the packed state).
        sim.pack().map_err(refused)?;
        sim.sweep(false, None);
        sim.n.copy_from_slice(&sim.n_sum);
        sim.evaluate(None).map_err(refused)?;
        sim.initial = sim.totals();
        Ok(sim)
    }

    pub fn params(&self) -> SchemeParams {
        self.params
    }

    /// Runs the vector loops at `level`, or the best below it that the CPU has (by default,
    /// the best): all levels give the same bits.
    pub fn set_simd(&mut self, level: simd::Level) {
        self.simd = level.supported();
    }

    /// Lets the sweep pipeline the neighbour and pair passes where it has chunks enough (the
    /// default), or keeps them apart, band by band: the same sums in another order.
    pub fn set_pipelined(&mut self, on: bool) {
        self.pipelined = on;
    }

    /// The vector loops that run.
    pub fn simd(&self) -> simd::Level {
        self.simd
    }

    /// New dissipation parameters, used from the next step on.
    pub fn set_params(&mut self, p: SchemeParams) {
        self.params = p;
    }

    pub fn time(&self) -> f64 {
        self.t
    }
    pub fn steps(&self) -> u64 {
        self.step
    }
    pub fn t_end(&self) -> f64 {
        self.t_end
    }
    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    /// True once `t_end` is reached.
    pub fn finished(&self) -> bool {
        self.t >= self.t_end * (1.0 - 1e-12)
    }
    /// Ordered pairs inside the cutoff in the last rate evaluation.
    pub fn pairs_last(&self) -> u64 {
        self.pairs_last
    }
    /// The step the next `step()` takes (before clipping to `t_end`).
    pub fn dt_next(&self) -> f64 {
        self.dt_next
    }
    /// `dt max_i vsig_i / h_i` of the last step: the Courant number a fixed step runs at.
    pub fn courant(&self) -> f64 {
        self.courant
    }
    pub fn initial_totals(&self) -> Totals {
        self.initial
    }

    fn par(&self) -> bool {
        self.x.len() >= PARALLEL_MIN_PARTICLES
    }

    /// Builds the cell grid of the coming evaluation (for the smoothing lengths in `h`) and
    /// permutes every per-particle array into its cell order,
    /// so neighbours are near in memory and `CellGrid::for_each_later_run` applies.
    /// `ext` is the particles' `Extent`, taken in a pass that was over them anyway.
    fn sort_by_cell(&mut self, ext: Extent) {
        let cutoff = self.kernel.cutoff;
        self.grid.build(&self.x, &self.h, cutoff, ext);
        if self.grid.is_sorted() {
            return;
        }
        fn permute<T: Copy + Send + Sync>(a: &mut Vec<T>, order: &[u32], buf: &mut Vec<T>) {
            if a.len() != order.len() {
                return; // scratch not yet sized (before the first evaluation)
            }
            buf.clear();
            if order.len() >= PARALLEL_MIN_PARTICLES {
                buf.par_extend(order.par_iter().map(|&j| a[j as usize]));
            } else {
                buf.extend(order.iter().map(|&j| a[j as usize]));
            }
            std::mem::swap(a, buf);
        }
        let order = self.grid.order();
        let (pf, pv) = (&mut self.perm_f, &mut self.perm_v);
        permute(&mut self.x, order, pv);
        permute(&mut self.v, order, pv);
        permute(&mut self.v_half, order, pv);
        permute(&mut self.n, order, pf);
        permute(&mut self.n_half, order, pf);
        permute(&mut self.e, order, pf);
        permute(&mut self.e_half, order, pf);
        permute(&mut self.m, order, pf);
        // Kept by the particles that skip the neighbour pass.
        permute(&mut self.n_sum, order, pf);
        permute(&mut self.h, order, pf);
        permute(&mut self.omega, order, pf);
        permute(&mut self.id, order, &mut self.perm_id);
        permute(&mut self.phase, order, &mut self.perm_phase);
        permute(&mut self.boundary, order, &mut self.perm_boundary);
        // The same cells, now of the sorted particles.
        self.grid.sorted();
        debug_assert!(self.grid.is_sorted());
    }

    /// Each particle's `role` in this evaluation, from the cells around it.
    fn assign_roles(&mut self) {
        let (np, par) = (self.boundary.len(), self.par());
        let boundary = &self.boundary;
        self.role.resize(np, role::FLUID);
        let walls = if par {
            boundary.par_iter().any(|&b| b)
        } else {
            boundary.iter().any(|&b| b)
        };
        if !walls {
            self.role.fill(role::FLUID);
            return;
        }
        self.grid.near_marked(|j| !boundary[j], &mut self.near);
        let near = &self.near;
        let first = |s: usize, roles: &mut [u8]| {
            for (r, (&b, &near)) in roles.iter_mut().zip(boundary[s..].iter().zip(&near[s..])) {
                *r = if !b {
                    role::FLUID
                } else if near {
                    role::NEAR
                } else {
                    role::IDLE
                };
            }
        };
        bands::chunks(&mut self.role[..], 0, np, PARALLEL_CHUNK, par, &first);
        let roles = &self.role;
        self.grid
            .near_marked(|j| roles[j] <= role::NEAR, &mut self.near);
        let near = &self.near;
        let halo = |s: usize, roles: &mut [u8]| {
            for (r, &near) in roles.iter_mut().zip(&near[s..]) {
                if *r == role::IDLE && near {
                    *r = role::HALO;
                }
            }
        };
        bands::chunks(&mut self.role[..], 0, np, PARALLEL_CHUNK, par, &halo);
    }

    /// `h = eta n^(-1/d)` of every particle, from the current `n`; returns the particles'
    /// `Extent` (a step's drift takes both in its own pass instead).
    fn update_h(&mut self) -> Extent {
        let eta = self.setup.eta;
        let (n, x) = (&self.n, &self.x);
        let set = |s: usize, h: &mut [f64]| {
            let mut ext = Extent::EMPTY;
            for (k, (h, &n)) in h.iter_mut().zip(&n[s..]).enumerate() {
                *h = smoothing_length::<V>(eta, n);
                ext = ext.add(x[s + k], *h);
            }
            ext
        };
        let (np, par) = (self.h.len(), self.par());
        bands::reduce(
            &mut self.h[..],
            0,
            np,
            PARALLEL_CHUNK,
            par,
            &set,
            &Extent::merge,
        )
    }

    /// The neighbour pass (`n_sum`, and `Omega` when `want_omega`), the pressure terms that
    /// follow from it, and (with `pairs`) the pair pass, in one sweep over the particles: each
    /// particle's pairs run a band or so behind its neighbour sums, once the `Omega` of every
    /// partner is complete, so its list is read back from cache rather than memory (see
    /// `Chunk`). `rates` is `None` for the sums alone; with `Some(kick)` the pair pass runs
    /// too, and a pipelined sweep takes each particle's rates as its pair sums complete (with
    /// the second kick of `Some(half)`) and returns the checks and reductions (else the
    /// caller's pass takes them). Returns the number of listed pairs (each run once).
    fn sweep(&mut self, want_omega: bool, rates: Option<Option<f64>>) -> (u64, Option<Post<V>>) {
        let pairs = rates.is_some();
        let np = self.x.len();
        let par = self.par();
        self.grid.bands(BAND_MIN_PARTICLES, &mut self.bounds);
        // With fewer bands, chunks would be too few or too thin (their pairs mostly deferred)
        // to share the work out: the passes run apart instead, band by band.
        let piped = self.pipelined && self.bounds.len() > MIN_PIPED_BANDS;
        if piped {
            // Chunks of whole bands, fixed by the particles alone (not the thread count), of
            // about equal work (`pack`'s costs).
            let cost = &self.cost;
            let work = |s: usize, e: usize| cost[s..e].iter().map(|&c| c as usize).sum();
            bands::group(&self.bounds, CHUNK_BANDS, work, &mut self.chunk_bounds);
        }
        let mut acc = std::mem::take(&mut self.acc);
        acc.resize(np, Acc::default());
        self.a.resize(np, V::default());
        self.ndot.resize(np, 0.0);
        self.edot.resize(np, 0.0);
        let rates = rates.filter(|_| piped);
        let chunks = self.chunk_bounds.len().saturating_sub(1);
        if rates.is_some() {
            self.posts
                .resize_with(chunks, || std::sync::Mutex::new(Post::new()));
        }
        loop {
            let lists = &mut self.lists;
            let cap = lists.cap.max(1);
            if lists.j.len() != np * cap {
                // Fresh zeroed allocations, not `resize`: the slabs are written before they
                // are read, and only the deferred bands' slabs are used when the sweep
                // pipelines, so the pages of the others are never touched (at 100 per unit
                // the slabs span some 200 MB).
                lists.j = vec![0; np * cap];
                lists.w_i = vec![0.0; np * cap];
                lists.w_j = vec![0.0; np * cap];
            }
            lists.count.resize(np, 0);
            // Zeroed chunk by chunk (`Chunk::zero_sums`), and the pair sums started particle
            // by particle (`Chunk::start_pairs`).
            self.nacc.resize(np, [0.0; 2]);
            let walk = Walk {
                kernel: self.kernel,
                grid: &self.grid,
                x: &self.x,
                at: &self.at,
                cut: &self.cut,
                roles: &self.role,
                simd: self.simd,
            }
            .check();
            let ctx = ChunkCtx {
                walk,
                kernel: PairKernel::new(&self.params, self.params.mass_flux_between_phases),
                bounds: if piped {
                    &self.chunk_bounds
                } else {
                    &self.bounds
                },
                bands: &self.bounds,
                cap,
                want_omega,
                pairs,
                fin: rates.map(|kick| (fin!(self, kick), &self.posts[..])),
            };
            macro_rules! window {
                () => {
                    (
                        &mut self.nacc[..],
                        (
                            Slabs {
                                cap,
                                data: &mut lists.j[..],
                            },
                            (
                                Slabs {
                                    cap,
                                    data: &mut lists.w_i[..],
                                },
                                (
                                    Slabs {
                                        cap,
                                        data: &mut lists.w_j[..],
                                    },
                                    (
                                        &mut lists.count[..],
                                        (
                                            &mut self.n_sum[..],
                                            (
                                                &mut self.omega[..],
                                                (
                                                    &mut self.packed[..],
                                                    (&mut acc[..], step_out!(self)),
                                                ),
                                            ),
                                        ),
                                    ),
                                ),
                            ),
                        ),
                    )
                };
            }
            let main = |c: usize, base: usize, w: SweepWindow<'_, V>| {
                RING.with_borrow_mut(|ring| ctx.chunk(c, base, w).main(ring))
            };
            if piped {
                let chunk_bounds = &self.chunk_bounds;
                bands::phase(window!(), chunk_bounds, 0, par, &main);
                let odds = (chunk_bounds.len() - 1) / 2;
                let span = |k: usize| odd_span(chunk_bounds, &self.bounds, 2 * k + 1);
                let odd = |k: usize, base: usize, w: SweepWindow<'_, V>| main(2 * k + 1, base, w);
                bands::spans(window!(), odds, &span, par, &odd);
            } else {
                // Each band a chunk: the sums of the even bands, then of the odd ones (which
                // complete their own and the next band's), then the pairs likewise.
                let sums = |b: usize, base: usize, w: SweepWindow<'_, V>| {
                    ctx.chunk(b, base, w).sums_apart()
                };
                let pair_task = |b: usize, base: usize, w: SweepWindow<'_, V>| {
                    ctx.chunk(b, base, w).pairs_apart()
                };
                let bounds = &self.bounds;
                bands::phase(window!(), bounds, 0, par, &sums);
                bands::phase(window!(), bounds, 1, par, &sums);
                if pairs {
                    bands::phase(window!(), bounds, 0, par, &pair_task);
                    bands::phase(window!(), bounds, 1, par, &pair_task);
                }
            }
            let (most, listed) = lists
                .count
                .iter()
                .fold((0, 0), |(m, t), &c| (m.max(c), t + c as u64));
            let most = most as usize;
            if most <= cap {
                self.acc = acc;
                // The chunks' shares, merged pairwise along a fixed halving of the chunks (the
                // wall force, a sum of large opposing forces, keeps the round-off of the pass's
                // own halving).
                fn halving<V: Vector>(p: &mut [std::sync::Mutex<Post<V>>]) -> Post<V> {
                    match p.len() {
                        0 => Post::new(),
                        1 => *p[0].get_mut().unwrap_or_else(|e| e.into_inner()),
                        n => {
                            let (a, b) = p.split_at_mut(n / 2);
                            Post::merge(halving(a), halving(b))
                        }
                    }
                }
                let post = rates.map(|_| halving(&mut self.posts[..chunks]));
                return (listed, post);
            }
            // A slab overflowed (particles crowded together): grow and do the sweep again.
            lists.cap = most + most / 4 + 4;
        }
    }

    /// The equation of state of every particle at the current `(n, e)`, packed for the pair
    /// loop; the first inadmissible particle stops the run.
    fn pack(&mut self) -> Result<(), BlowUp> {
        let kernel = self.kernel;
        let phases = &self.setup.phases;
        let (x, v, n, e, m, phase) = (&self.x, &self.v, &self.n, &self.e, &self.m, &self.phase);
        // `h` is current (`update_h`): the kernel constants follow from it.
        let h = &self.h;
        let one = |i: usize| -> (Packed<V>, AtH) {
            let (n, e, m) = (n[i], e[i], m[i]);
            let eos = phases[phase[i] as usize].1;
            let rho = m * n;
            let p = eos.pressure(rho, e);
            // Not a number where P + p_ref <= 0: flagged below.
            let c = eos.c2(rho, p).max(0.0).sqrt();
            let at = kernel.at(h[i]);
            let packed = Packed {
                x: x[i],
                v: v[i],
                inv_h2: at.inv_h2,
                n,
                rho,
                m,
                c,
                e,
                p,
                p_term: 0.0,
                phase: phase[i],
            };
            (packed, at)
        };
        // The first inadmissible particle, in a fixed order.
        // Every test taken (`&`, not `&&`): a few comparisons without a branch each.
        let bad = |p: &Packed<V>| {
            let finite = |v: f64| v.abs() < f64::INFINITY;
            let ok = (p.n > 0.0)
                & finite(p.n)
                & finite(p.e)
                & (p.c > 0.0)
                & finite(p.c)
                & p.x.is_finite()
                & p.v.is_finite();
            !ok
        };
        // A particle's share of the sweep's work: a fluid particle has all its pairs, twice
        // as dear where it moves (its pairs with approaching partners take the dissipation
        // terms), a boundary one next to the fluid about half, one further out only its sums.
        let roles = &self.role;
        let cost = |i: usize, p: &Packed<V>| match roles[i] {
            role::FLUID => {
                if p.v.norm2() > 1e-16 * p.c * p.c {
                    8
                } else {
                    4
                }
            }
            role::NEAR => 2,
            role::HALO => 1,
            _ => 0,
        };
        type Out<'a, V> = (
            &'a mut [Packed<V>],
            (&'a mut [AtH], (&'a mut [f64], &'a mut [u8])),
        );
        let task = |s: usize, (packed, (at, (cut, costs))): Out<'_, V>| {
            let mut first = usize::MAX;
            let all = packed.iter_mut().zip(at).zip(cut).zip(costs);
            for (k, (((p, at), cut), w)) in all.enumerate() {
                (*p, *at) = one(s + k);
                *cut = at.r2_cut;
                *w = cost(s + k, p);
                if first == usize::MAX && bad(p) {
                    first = s + k;
                }
            }
            first
        };
        let (np, par) = (x.len(), self.par());
        self.packed.resize(np, Packed::default());
        self.at.resize(np, AtH::default());
        self.cut.resize(np, 0.0);
        self.cost.resize(np, 0);
        let window = (
            &mut self.packed[..],
            (&mut self.at[..], (&mut self.cut[..], &mut self.cost[..])),
        );
        let first = bands::reduce(window, 0, np, PARALLEL_CHUNK, par, &task, &usize::min);
        let bad = (first < np).then_some(first);
        if let Some(i) = bad {
            let p = self.packed[i];
            let eos = phases[self.phase[i] as usize].1;
            let what = if !(p.n.is_finite() && p.n > 0.0) {
                format!("number density n = {:e} is not positive and finite", p.n)
            } else if !p.e.is_finite() || !p.x.is_finite() || !p.v.is_finite() {
                format!("non-finite state (e = {:e})", p.e)
            } else {
                format!(
                    "P + p_ref = {:e} <= 0 (rho = {:e}, e = {:e}): no real sound speed",
                    p.p + eos.p_ref,
                    p.rho,
                    p.e
                )
            };
            return Err(self.blow_up(i, what));
        }
        Ok(())
    }

    fn blow_up(&self, i: usize, what: String) -> BlowUp {
        BlowUp {
            particle: self.id[i] as usize,
            phase: self.setup.phases[self.phase[i] as usize].0.clone(),
            position: (0..V::DIM).map(|k| self.x[i].get(k)).collect(),
            step: self.step,
            t: self.t,
            what,
        }
    }

    /// Rates at the current state into `a`, `ndot`, `edot`, and the next time step. Inside a
    /// step, `step` gives the `Extent` of the drifted particles (whose `h` is then current)
    /// and the half step of the second kick, which the sweep (or the pass after it) applies.
    fn evaluate(&mut self, step: Option<(Extent, f64)>) -> Result<(), BlowUp> {
        let ext = match step {
            Some((ext, _)) => ext,
            None => self.update_h(),
        };
        let kick = step.map(|(_, half)| half);
        self.sort_by_cell(ext);
        self.assign_roles();
        self.pack()?;
        let grad_h = self.params.grad_h;
        let par = self.par();
        // Without grad-h every Omega stays 1. A pipelined sweep takes the rates as it goes.
        let (listed, post) = self.sweep(grad_h, Some(kick));
        let np = self.x.len();
        let post = match post {
            Some(post) => post,
            None => {
                // One pass over the particles: the rates, the checks and every reduction.
                let fin = fin!(self, kick);
                let (omega, packed, acc) = (&self.omega, &self.packed, &self.acc);
                let task = |s: usize, mut out: StepOut<'_, V>| {
                    let mut r = Post::<V>::new();
                    for k in 0..out.a.len() {
                        let i = s + k;
                        fin.particle(i, &packed[i], &acc[i], omega[i], (&mut out, k), &mut r);
                    }
                    r
                };
                bands::reduce(
                    step_out!(self),
                    0,
                    np,
                    PARALLEL_CHUNK,
                    par,
                    &task,
                    &Post::merge,
                )
            }
        };
        if post.bad_omega < np {
            let i = post.bad_omega;
            let omega = self.omega[i];
            return Err(self.blow_up(i, format!("grad-h factor Omega = {omega:e} <= 0")));
        }
        if post.bad_rate < np {
            return Err(self.blow_up(post.bad_rate, "non-finite rate of change".into()));
        }
        // Each listed pair is two ordered pairs.
        self.pairs_last = 2 * listed;
        self.wall_force = post.wall_force();
        self.rate_max = post.rate_max;
        self.dt_next = match self.dt_policy {
            DtPolicy::Fixed(dt) => dt,
            DtPolicy::Cfl(c) => (c / post.rate_max).min(c * post.force_min.sqrt()),
        };
        Ok(())
    }

    /// One kick-drift-kick step; `n` and `e` are integrated beside `v`, and the rates are
    /// evaluated at predicted values `v + dt a` (the velocity predictor the dissipation needs).
    pub fn step(&mut self) -> Result<StepInfo, BlowUp> {
        // A step makes some forty parallel calls; from a thread outside rayon's pool each one
        // would be a hand-off to the pool and back. Run the whole step on a worker instead.
        if self.par() && rayon::current_thread_index().is_none() {
            return rayon::scope(|_| self.step_here());
        }
        self.step_here()
    }

    fn step_here(&mut self) -> Result<StepInfo, BlowUp> {
        let mut dt = self.dt_next;
        if self.t < self.t_end {
            let left = self.t_end - self.t;
            if dt >= left * (1.0 - 1e-9) {
                dt = left;
            }
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(BlowUp {
                particle: 0,
                phase: String::new(),
                position: Vec::new(),
                step: self.step,
                t: self.t,
                what: format!("time step {dt:e} is not positive and finite"),
            });
        }
        if let DtPolicy::Cfl(_) = self.dt_policy
            && dt < 1e-12 * self.t_end
            && self.t + dt < self.t_end
        {
            let i = (0..self.x.len())
                .max_by(|&a, &b| {
                    let ra = self.acc[a].vsig_max / self.h[a];
                    let rb = self.acc[b].vsig_max / self.h[b];
                    ra.total_cmp(&rb)
                })
                .unwrap_or(0);
            return Err(self.blow_up(
                i,
                format!(
                    "time step collapsed to {dt:e} (below 1e-12 of t_end): signal speed {:e} over h = {:e} at this particle",
                    self.acc[i].vsig_max, self.h[i]
                ),
            ));
        }
        let half = 0.5 * dt;
        let wall_before = self.wall_force;
        let (np, par) = (self.x.len(), self.par());
        // The first kick and the drift, with `h` of the drifted state and the particles'
        // extent for the grid.
        let ext = {
            let (a, ndot, edot, boundary) = (&self.a, &self.ndot, &self.edot, &self.boundary);
            let eta = self.setup.eta;
            let window = (
                &mut self.x[..],
                (
                    &mut self.v[..],
                    (
                        &mut self.v_half[..],
                        (
                            &mut self.n[..],
                            (
                                &mut self.n_half[..],
                                (&mut self.e[..], (&mut self.e_half[..], &mut self.h[..])),
                            ),
                        ),
                    ),
                ),
            );
            let kick_drift = |s: usize, (x, (v, (vh, (n, (nh, (e, (eh, h))))))): Kdk1<V>| {
                let mut ext = Extent::EMPTY;
                for k in 0..x.len() {
                    let i = s + k;
                    if boundary[i] {
                        vh[k] = V::default();
                    } else {
                        vh[k] = v[k] + a[i] * half;
                        x[k] += vh[k] * dt;
                        v[k] = vh[k] + a[i] * half;
                    }
                    nh[k] = n[k] + ndot[i] * half;
                    n[k] = nh[k] + ndot[i] * half;
                    eh[k] = e[k] + edot[i] * half;
                    e[k] = eh[k] + edot[i] * half;
                    h[k] = smoothing_length::<V>(eta, n[k]);
                    ext = ext.add(x[k], h[k]);
                }
                ext
            };
            bands::reduce(
                window,
                0,
                np,
                PARALLEL_CHUNK,
                par,
                &kick_drift,
                &Extent::merge,
            )
        };
        // The rates at the drifted state, and the second kick.
        self.evaluate(Some((ext, half)))?;
        // The fluid's momentum changes by dt (F_old + F_new) / 2 in kick-drift-kick; so does
        // what the walls absorb.
        self.wall_impulse += (wall_before + self.wall_force) * half;
        self.courant = dt * self.rate_max;
        self.t += dt;
        self.step += 1;
        Ok(StepInfo {
            step: self.step,
            t: self.t,
            dt,
            pairs: self.pairs_last,
            courant: self.courant,
        })
    }

    /// Total mass, momentum and energy (boundary particles included).
    pub fn totals(&self) -> Totals {
        let mut t = Totals::default();
        for i in 0..self.x.len() {
            let m = self.m[i];
            t.mass += m;
            for k in 0..V::DIM {
                t.momentum[k] += m * self.v[i].get(k);
            }
            let ke = 0.5 * m * self.v[i].norm2();
            t.kinetic += ke;
            t.internal += m * self.e[i];
            let c2 = self.setup.phases[self.phase[i] as usize].1.c2(
                m * self.n[i],
                self.setup.phases[self.phase[i] as usize]
                    .1
                    .pressure(m * self.n[i], self.e[i]),
            );
            t.momentum_scale += m * c2.max(0.0).sqrt();
        }
        t.energy = t.kinetic + t.internal;
        for k in 0..V::DIM {
            t.wall_impulse[k] = self.wall_impulse.get(k);
        }
        t
    }

    /// Every field, in lattice order, at the current time. The summed `n` is the one of the
    /// last rate evaluation (at the step's predicted state, an O(dt^2) difference from the
    /// final state), so a snapshot costs no neighbour pass.
    pub fn snapshot(&self) -> Snapshot {
        let eta = self.setup.eta;
        let np = self.x.len();
        let mut s = Snapshot {
            dim: V::DIM,
            step: self.step,
            t: self.t,
            dt: self.dt_next,
            x: vec![0.0; np],
            y: vec![0.0; if V::DIM > 1 { np } else { 0 }],
            u: vec![0.0; np],
            v: vec![0.0; if V::DIM > 1 { np } else { 0 }],
            rho: vec![0.0; np],
            n: vec![0.0; np],
            n_sum: vec![0.0; np],
            p: vec![0.0; np],
            e: vec![0.0; np],
            c: vec![0.0; np],
            h: vec![0.0; np],
            mass: vec![0.0; np],
            phase: vec![0; np],
            boundary: vec![false; np],
            phase_names: self.setup.phases.iter().map(|p| p.0.clone()).collect(),
        };
        for i in 0..np {
            let k = self.id[i] as usize;
            let eos = self.setup.phases[self.phase[i] as usize].1;
            let rho = self.m[i] * self.n[i];
            let p = eos.pressure(rho, self.e[i]);
            s.x[k] = self.x[i].get(0);
            s.u[k] = self.v[i].get(0);
            if V::DIM > 1 {
                s.y[k] = self.x[i].get(1);
                s.v[k] = self.v[i].get(1);
            }
            s.rho[k] = rho;
            s.n[k] = self.n[i];
            s.n_sum[k] = self.n_sum[i];
            s.p[k] = p;
            s.e[k] = self.e[i];
            s.c[k] = eos.c2(rho, p).max(0.0).sqrt();
            s.h[k] = smoothing_length::<V>(eta, self.n[i]);
            s.mass[k] = self.m[i];
            s.phase[k] = self.phase[i];
            s.boundary[k] = self.boundary[i];
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::Ring;

    /// Lists pushed and consumed in order come back intact through wraps and growth,
    /// whatever their lengths and however many wait at once.
    #[test]
    fn ring_keeps_waiting_lists_through_wraps_and_growth() {
        let mut ring = Ring::default();
        ring.reset();
        let cap = 40;
        let mut next_id = 0u32;
        let mut expected = std::collections::VecDeque::new();
        let mut state = 12345u64;
        let mut rand = |m: u64| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) % m
        };
        let mut grown = 0;
        for _ in 0..20_000 {
            // Push a list, then consume up to three (the waiting set drifts up and down).
            let len_before = ring.j.len();
            let start = ring.room(cap);
            if ring.j.len() != len_before {
                grown += 1;
            }
            let n = rand(cap as u64 + 1) as usize;
            for k in 0..n {
                ring.j[start + k] = next_id + k as u32;
                ring.w_i[start + k] = f64::from(next_id) + k as f64 * 0.5;
            }
            ring.head = start + n;
            ring.pending.push_back((start as u32, n as u32, 0));
            expected.push_back((next_id, n));
            next_id += 1000;
            for _ in 0..rand(3) {
                let Some((s, n, _)) = ring.pending.pop_front() else {
                    break;
                };
                let (id, m) = expected.pop_front().unwrap();
                assert_eq!(n as usize, m);
                for k in 0..m {
                    assert_eq!(ring.j[s as usize + k], id + k as u32);
                    assert_eq!(ring.w_i[s as usize + k], f64::from(id) + k as f64 * 0.5);
                }
            }
        }
        assert!(grown >= 1);
        // Waiting lists never overlap.
        let mut spans: Vec<(u32, u32)> = ring.pending.iter().map(|p| (p.0, p.0 + p.1)).collect();
        spans.sort();
        assert!(spans.windows(2).all(|w| w[0].1 <= w[1].0));
    }
}
