//! The simulation's state: the particles as one array per field (in cell order, with the
//! map back to lattice order), the scratch a step reuses, and the clock; how a case becomes
//! particles (`new`), the cell order and roles a sweep needs, the conserved totals and
//! snapshots. The step is in `integrator`, the rates in `rates`, the sweep in `sweep`.

use rayon::prelude::*;

use super::activity::{self, CellState};
use super::bands;
use super::dim::Vector;
use super::eos::StiffenedGas;
use super::kernel::{AtH, Gaussian};
use super::neighbours::{BlockCache, CellGrid, Extent};
use super::pairs::{Acc, Packed};
use super::params::SchemeParams;
use super::rates::Post;
use super::role;
use super::setup::{Lattice, Site, exact_region_measures, lattice};
use super::simd;
use super::sweep::{NeighbourLists, SweepMode};
use super::{BlowUp, Snapshot, Totals};
use crate::case::{Anchor, Case, CaseError};

/// Below this many particles a step runs on the calling thread: thread hand-offs would cost
/// more than they save. The results are the same either way (every sum runs in a fixed order).
const PARALLEL_MIN_PARTICLES: usize = 4096;
/// Smallest chunk of particles a rayon task takes.
pub(super) const PARALLEL_CHUNK: usize = 512;

/// `h = eta n^(-1/d)`.
#[inline(always)]
pub(super) fn smoothing_length<V: Vector>(eta: f64, n: f64) -> f64 {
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

/// The initial state of the particles of a case, in lattice order, and each region's mass.
struct Particles<V> {
    x: Vec<V>,
    v: Vec<V>,
    e: Vec<f64>,
    m: Vec<f64>,
    phase: Vec<u8>,
    boundary: Vec<bool>,
    /// Per region: its fluid particles' mass and the exact mass.
    region_mass: Vec<(f64, f64)>,
}

impl<V: Vector> Particles<V> {
    /// The particles at the lattice's `sites`, of volume `vol`, each in its region's state.
    fn of(case: &Case, sites: &[Site<V>], phases: &[(String, StiffenedGas)], vol: f64) -> Self {
        let np = sites.len();
        let mut p = Particles {
            x: Vec::with_capacity(np),
            v: Vec::with_capacity(np),
            e: Vec::with_capacity(np),
            m: Vec::with_capacity(np),
            phase: Vec::with_capacity(np),
            boundary: Vec::with_capacity(np),
            region_mass: vec![(0.0, 0.0); case.regions.len()],
        };
        for s in sites {
            let r = &case.regions[s.region];
            let pi = case.phase_index(&r.phase).unwrap_or(0);
            p.x.push(s.x);
            p.v.push(if s.boundary {
                V::default()
            } else {
                r.velocity.as_deref().map(V::from_slice).unwrap_or_default()
            });
            p.e.push(phases[pi].1.energy(r.rho, r.p));
            p.m.push(r.rho * vol);
            p.phase.push(pi as u8);
            p.boundary.push(s.boundary);
            if !s.boundary {
                p.region_mass[s.region].0 += r.rho * vol;
            }
        }
        for (rm, (meas, r)) in p
            .region_mass
            .iter_mut()
            .zip(exact_region_measures(case).into_iter().zip(&case.regions))
        {
            rm.1 = meas * r.rho;
        }
        p
    }
}

/// A number-density SPH simulation in `V::DIM` dimensions.
pub struct Simulation<V: Vector> {
    pub setup: Setup,
    pub(super) params: SchemeParams,
    pub(super) kernel: Gaussian,
    pub(super) dt_policy: DtPolicy,
    pub(super) t_end: f64,
    // State, in cell order (`id` maps back to the lattice order).
    pub(super) x: Vec<V>,
    pub(super) v: Vec<V>,
    pub(super) n: Vec<f64>,
    pub(super) e: Vec<f64>,
    pub(super) m: Vec<f64>,
    pub(super) phase: Vec<u8>,
    pub(super) boundary: Vec<bool>,
    pub(super) id: Vec<u32>,
    // Rates at the current state.
    pub(super) a: Vec<V>,
    pub(super) ndot: Vec<f64>,
    pub(super) edot: Vec<f64>,
    // Per-step scratch, kept so a step allocates nothing once warm.
    pub(super) packed: Vec<Packed<V>>,
    /// Each particle's share of a sweep's work (`pack`), for cutting the sweep into chunks.
    pub(super) cost: Vec<u8>,
    pub(super) acc: Vec<Acc<V>>,
    pub(super) h: Vec<f64>,
    pub(super) at: Vec<AtH>,
    /// `at[i].r2_cut` alone, for the neighbour pass's vector loop to load four at a time.
    pub(super) cut: Vec<f64>,
    /// Neighbour-pass sums `(sum W, sum h dW/dh)`.
    pub(super) nacc: Vec<[f64; 2]>,
    /// `role::*` of each particle in this evaluation.
    pub(super) role: Vec<u8>,
    /// `role::HELD_COUNT`, `MOVED` and `FROZEN` of each particle (permuted with the sort).
    pub(super) still: Vec<u8>,
    /// Fluid particles, and those active in the last evaluation.
    pub(super) fluid: usize,
    pub(super) active: usize,
    /// Per cell of the grid, in this evaluation: its particles are active (`activity`), it
    /// holds a mobile particle (an active fluid one), one is near it, one of those or a
    /// mobile one is near it (`assign_roles`).
    pub(super) cell_roles: [Vec<bool>; 4],
    /// The cells' states of the last `activity::mark`.
    pub(super) cells: BlockCache<CellState>,
    pub(super) bounds: Vec<usize>,
    pub(super) omega: Vec<f64>,
    pub(super) n_sum: Vec<f64>,
    pub(super) v_half: Vec<V>,
    pub(super) n_half: Vec<f64>,
    pub(super) e_half: Vec<f64>,
    /// The shock switch's factor of each particle (`switch`; 1 while it is off) and the
    /// velocity divergence of the last evaluation it is advanced from.
    pub(super) alpha: Vec<f64>,
    pub(super) div_v: Vec<f64>,
    /// Cullen & Dehnen's switch (`switch`): the `div v` of the step before, for `d(div v)/dt`;
    /// empty unless that switch ran then (so the sort's `permute` passes it by in other runs).
    pub(super) div_prev: Vec<f64>,
    pub(super) perm_f: Vec<f64>,
    pub(super) perm_v: Vec<V>,
    pub(super) perm_id: Vec<u32>,
    pub(super) perm_phase: Vec<u8>,
    pub(super) perm_boundary: Vec<bool>,
    pub(super) grid: CellGrid,
    pub(super) lists: NeighbourLists,
    /// The vector loops that run (`simd::Level`; all give the scalar loops' results).
    pub(super) simd: simd::Level,
    /// Where the chunks of `sweep` start, and the particle count.
    pub(super) chunk_bounds: Vec<usize>,
    /// `sweep` may pipeline the passes (where there are chunks enough).
    pub(super) pipelined: bool,
    /// Each chunk's share of the checks and reductions, when the sweep takes the rates.
    pub(super) posts: Vec<std::sync::Mutex<Post<V>>>,
    // Clock.
    pub(super) t: f64,
    pub(super) step: u64,
    pub(super) dt_next: f64,
    pub(super) courant: f64,
    /// `max_i vsig_i / h_i` of the last evaluation (`choose_dt`).
    pub(super) rate_max: f64,
    pub(super) pairs_last: u64,
    /// Force on the boundary particles in the last evaluation (discarded, as they are held at
    /// rest; with it, what the active fluid exerts on the quiet fluid, which passes it on) and
    /// the impulse it has delivered so far: the walls' share of the momentum budget.
    pub(super) wall_force: V,
    pub(super) wall_impulse: V,
    pub(super) initial: Totals,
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
        let Particles {
            x,
            v,
            e,
            m,
            phase,
            boundary,
            region_mass,
        } = Particles::of(case, &sites, &phases, vol);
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
        let fluid = boundary.iter().filter(|&&b| !b).count();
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
            still: vec![0; np],
            fluid,
            active: 0,
            cell_roles: Default::default(),
            cells: Default::default(),
            bounds: Vec::new(),
            omega: vec![1.0; np],
            n_sum: vec![0.0; np],
            v_half: vec![V::default(); np],
            n_half: vec![0.0; np],
            e_half: vec![0.0; np],
            alpha: vec![1.0; np],
            div_v: vec![0.0; np],
            div_prev: Vec::new(),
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
            // The mean count of a uniform lattice (half of which are later neighbours) and a
            // margin; grown on demand.
            lists: NeighbourLists::with_cap(if dim == 1 {
                (2.0 * case.kernel.cutoff * case.kernel.eta).ceil() as usize + 4
            } else {
                (std::f64::consts::PI * (case.kernel.cutoff * case.kernel.eta).powi(2)).ceil()
                    as usize
                    + 8
            }),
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
        sim.start(case)?;
        Ok(sim)
    }

    /// The start-up number density by summation (eq. 1) at the lattice's `h = eta dx`, for
    /// every particle (boundary ones far from the fluid keep it), then the rates at `t = 0`.
    fn start(&mut self, case: &Case) -> Result<(), CaseError> {
        let dx = self.setup.dx;
        self.h.fill(self.setup.eta * dx);
        self.n.fill(1.0 / dx.powi(V::DIM as i32));
        if self.params.switch_on() {
            let floor = self.params.switch_min.min(1.0);
            self.alpha.fill(self.params.switch_start.clamp(floor, 1.0));
        }
        self.sort_by_cell(Extent::of(&self.x, &self.h));
        for (r, &b) in self.role.iter_mut().zip(&self.boundary) {
            *r = if b { role::NEAR } else { role::FLUID };
        }
        let refused = |b: BlowUp| CaseError::Invalid {
            file: case.file(),
            key: "region".into(),
            value: format!("particle {} ({})", b.particle, b.phase),
            allowed: format!("the initial state is not admissible: {}", b.what),
        };
        // The neighbour sums alone (its pressure terms need the packed state).
        self.pack().map_err(refused)?;
        self.sweep(false, SweepMode::Sums);
        self.n.copy_from_slice(&self.n_sum);
        if self.params.start_pressure_exact {
            // The region's pressure at the summed density: e from (m n, p), p from the
            // lattice's density m / vol and the region's e.
            let vol = self.setup.dx.powi(V::DIM as i32);
            for i in 0..self.e.len() {
                let eos = self.setup.phases[self.phase[i] as usize].1;
                let p = eos.pressure(self.m[i] / vol, self.e[i]);
                self.e[i] = eos.energy(self.m[i] * self.n[i], p);
            }
        }
        if self.params.skip_quiet {
            // Every particle's sums once at the summed `n` (so the quiet ones, which keep
            // theirs, hold those of their state), then the rates that skip the quiet ones.
            self.params.skip_quiet = false;
            let all = self.evaluate(None);
            self.params.skip_quiet = true;
            all.map_err(refused)?;
        }
        self.evaluate(None).map_err(refused)?;
        self.initial = self.totals();
        Ok(())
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
    /// Fluid particles.
    pub fn fluid(&self) -> usize {
        self.fluid
    }
    /// Fluid particles active in the last evaluation (all of them with `skip_quiet` off).
    pub fn active(&self) -> usize {
        self.active
    }
    /// The rates at the current state with every particle computed (`skip_quiet` off for
    /// this one evaluation), in lattice order: `(|a|, ndot, edot)` of each particle. They
    /// replace the rates the next step starts from; the state is unchanged. For the tests of
    /// the active set.
    pub fn rates_of_every_particle(&mut self) -> Result<Vec<(f64, f64, f64)>, BlowUp> {
        let skip = self.params.skip_quiet;
        self.params.skip_quiet = false;
        let done = self.evaluate(None);
        self.params.skip_quiet = skip;
        done?;
        let mut out = vec![(0.0, 0.0, 0.0); self.x.len()];
        for (i, &k) in self.id.iter().enumerate() {
            out[k as usize] = (self.a[i].norm2().sqrt(), self.ndot[i], self.edot[i]);
        }
        Ok(out)
    }

    /// Skips the quiet particles (`activity`), or not, from the next evaluation on.
    pub fn set_skip_quiet(&mut self, on: bool) {
        self.params.skip_quiet = on;
    }

    pub(super) fn par(&self) -> bool {
        self.x.len() >= PARALLEL_MIN_PARTICLES
    }

    /// Builds the cell grid of the coming evaluation (for the smoothing lengths in `h`) and
    /// permutes every per-particle array into its cell order,
    /// so neighbours are near in memory and `CellGrid::for_each_later_run` applies.
    /// `ext` is the particles' `Extent`, taken in a pass that was over them anyway.
    pub(super) fn sort_by_cell(&mut self, ext: Extent) {
        let cutoff = self.kernel.cutoff;
        self.grid.build(&self.x, &self.h, cutoff, ext);
        // Only the particles between the first and the last that change places: where the
        // quiet fluid and the walls keep theirs, most of the arrays stay as they are.
        let Some((lo, hi)) = self.grid.moved_span() else {
            return;
        };
        fn permute<T: Copy + Send + Sync>(a: &mut [T], order: &[u32], lo: usize, buf: &mut Vec<T>) {
            if a.len() < lo + order.len() {
                return; // scratch not yet sized (before the first evaluation)
            }
            buf.clear();
            if order.len() >= PARALLEL_MIN_PARTICLES {
                buf.par_extend(order.par_iter().map(|&j| a[j as usize]));
            } else {
                buf.extend(order.iter().map(|&j| a[j as usize]));
            }
            a[lo..lo + order.len()].copy_from_slice(buf);
        }
        let order = &self.grid.order()[lo..hi];
        let (pf, pv) = (&mut self.perm_f, &mut self.perm_v);
        permute(&mut self.x, order, lo, pv);
        permute(&mut self.v, order, lo, pv);
        permute(&mut self.v_half, order, lo, pv);
        permute(&mut self.n, order, lo, pf);
        permute(&mut self.n_half, order, lo, pf);
        permute(&mut self.e, order, lo, pf);
        permute(&mut self.e_half, order, lo, pf);
        permute(&mut self.m, order, lo, pf);
        permute(&mut self.alpha, order, lo, pf);
        permute(&mut self.div_v, order, lo, pf);
        permute(&mut self.div_prev, order, lo, pf);
        // Kept by the particles that skip the neighbour pass.
        permute(&mut self.n_sum, order, lo, pf);
        permute(&mut self.h, order, lo, pf);
        permute(&mut self.omega, order, lo, pf);
        permute(&mut self.id, order, lo, &mut self.perm_id);
        permute(&mut self.phase, order, lo, &mut self.perm_phase);
        permute(&mut self.boundary, order, lo, &mut self.perm_boundary);
        permute(&mut self.still, order, lo, &mut self.perm_phase);
        for (k, (s, &j)) in self.still[lo..hi].iter_mut().zip(order).enumerate() {
            if j as usize != lo + k {
                *s |= role::MOVED;
            }
        }
        // The same cells, now of the sorted particles.
        self.grid.sorted((lo, hi));
        debug_assert!(self.grid.is_sorted());
    }

    /// Each particle's `role` in this evaluation, from the cells around it: the active fluid
    /// particles (`activity`; all of them with `skip_quiet` off) are `FLUID`, the others
    /// (boundary and quiet fluid particles) by their distance from them; their count into
    /// `active`. Decided cell by cell (the flags of `cell_roles`), then one pass over the
    /// particles, which also takes each one's `still` bits (`role::still`; `step`: the
    /// evaluation closes a step).
    pub(super) fn assign_roles(&mut self, step: bool) {
        let (np, par) = (self.boundary.len(), self.par());
        let skip = self.params.skip_quiet;
        if !skip {
            // The next marking cannot take the `still` bits for "as at the last one".
            self.cells.invalidate();
        }
        let boundary = &self.boundary;
        self.role.resize(np, role::FLUID);
        let walls = if par {
            boundary.par_iter().any(|&b| b)
        } else {
            boundary.iter().any(|&b| b)
        };
        if !walls && !skip {
            self.active = self.fluid;
            self.role.fill(role::FLUID);
            self.still.fill(0);
            return;
        }
        let [act, mobile, near, halo] = &mut self.cell_roles;
        if skip {
            let state = activity::State {
                v: &self.v,
                n: &self.n,
                e: &self.e,
                m: &self.m,
                phase: &self.phase,
                phases: &self.setup.phases,
                still: &self.still,
            };
            activity::mark(&mut self.grid, &state, &mut self.cells, act);
        }
        // The cells with a mobile particle: a fluid one, in an active cell.
        self.grid.cells_any(|j| !boundary[j], mobile);
        if skip {
            for (m, &a) in mobile.iter_mut().zip(act.iter()) {
                *m &= a;
            }
        }
        // `NEAR` where a mobile particle is near; `HALO` where one of those (or a mobile one)
        // is.
        near.clone_from(mobile);
        self.grid.spread_marks(near);
        let grid = &self.grid;
        halo.clear();
        halo.extend(
            mobile
                .iter()
                .zip(near.iter())
                .enumerate()
                .map(|(c, (&m, &n))| m || (n && grid.occupied(c))),
        );
        self.grid.spread_marks(halo);
        let grid = &self.grid;
        let (mobile, near, halo) = (&*mobile, &*near, &*halo);
        let task = |s: usize, (roles, still): (&mut [u8], &mut [u8])| {
            let mut active = 0;
            for (k, (r, st)) in roles.iter_mut().zip(still).enumerate() {
                let i = s + k;
                let c = grid.cell_of(i);
                // `mobile` holds the activity already (all fluid cells with skipping off).
                let is_mobile = !boundary[i] && mobile[c];
                active += usize::from(is_mobile);
                *r = if is_mobile {
                    role::FLUID
                } else if near[c] {
                    role::NEAR
                } else if halo[c] {
                    role::HALO
                } else {
                    role::IDLE
                };
                *st = role::still(*r, *st, step);
            }
            active
        };
        self.still.resize(np, 0);
        let active = bands::reduce(
            (&mut self.role[..], &mut self.still[..]),
            0,
            np,
            PARALLEL_CHUNK,
            par,
            &task,
            &|a, b| a + b,
        );
        self.active = active;
    }

    pub(super) fn blow_up(&self, i: usize, what: String) -> BlowUp {
        BlowUp {
            particle: self.id[i] as usize,
            phase: self.setup.phases[self.phase[i] as usize].0.clone(),
            position: (0..V::DIM).map(|k| self.x[i].get(k)).collect(),
            step: self.step,
            t: self.t,
            what,
        }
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
            active: vec![false; np],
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
            s.active[k] = self.role[i] == role::FLUID;
        }
        s
    }
}
