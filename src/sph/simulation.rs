//! The simulation: particle state as one array per field, the rate evaluation that calls each
//! term of the scheme, and leap-frog (kick-drift-kick) time stepping. No threads of its own
//! beyond rayon's data parallelism, no I/O.

use rayon::prelude::*;

use super::dim::Vector;
use super::eos::StiffenedGas;
use super::kernel::{AtH, Gaussian};
use super::neighbours::CellGrid;
use super::params::{MassFluxField, SchemeParams};
use super::setup::{Lattice, exact_region_measures, lattice};
use super::{
    BlowUp, Snapshot, StepInfo, Totals, conductivity, density_rate, grad_h, mass_flux, pressure,
    signal, viscosity,
};
use crate::case::{Anchor, Case, CaseError};

/// Below this many particles a step runs on the calling thread: thread hand-offs would cost
/// more than they save. The results are the same either way (every sum runs in a fixed order).
const PARALLEL_MIN_PARTICLES: usize = 4096;
/// Smallest chunk of particles a rayon task takes.
const PARALLEL_CHUNK: usize = 512;

/// What the pair loop needs of a neighbour, packed so one cache line or two hold it.
#[derive(Debug, Clone, Copy, Default)]
struct Packed<V> {
    x: V,
    v: V,
    /// Kernel constants at this particle's `h`.
    k: AtH,
    n: f64,
    rho: f64,
    m: f64,
    c: f64,
    e: f64,
    p: f64,
    /// `P / (Omega n^2)`.
    p_term: f64,
    phase: u8,
}

/// Rates of one particle.
#[derive(Debug, Clone, Copy, Default)]
struct Rates<V> {
    a: V,
    ndot: f64,
    edot: f64,
    /// Largest `c_i + c_j - 3 min(w_ij, 0)` over the particle's pairs.
    vsig_max: f64,
    pairs: u32,
}

/// Per-particle neighbour lists of the last neighbour pass, in slabs of `cap` entries.
#[derive(Debug, Default)]
struct NeighbourLists {
    cap: usize,
    /// Neighbour indices (the particle itself excluded).
    j: Vec<u32>,
    /// `W(r_ij, h_i)` of each listed pair (0 beyond `R h_i`).
    w: Vec<f64>,
    count: Vec<u32>,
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
    /// Whether the mass flux acts across a contact of two phases.
    pub mass_flux_between_phases: bool,
    pub dx: f64,
    pub eta: f64,
    pub grad_h: bool,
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
    rates: Vec<Rates<V>>,
    h: Vec<f64>,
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
    // Clock.
    t: f64,
    step: u64,
    dt_next: f64,
    courant: f64,
    pairs_last: u64,
    /// Force on the boundary particles in the last evaluation (discarded, as they are held at
    /// rest) and the impulse it has delivered so far: the walls' share of the momentum budget.
    wall_force: V,
    wall_impulse: V,
    initial: Totals,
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
            mass_flux_between_phases: case.scheme.mass_flux_between_phases,
            dx,
            eta: case.kernel.eta,
            grad_h: case.scheme.grad_h,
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
            rates: vec![Rates::default(); np],
            h: vec![0.0; np],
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
            lists: NeighbourLists {
                // Twice the mean count of a uniform lattice; grown on demand.
                cap: if dim == 1 {
                    (4.0 * case.kernel.cutoff * case.kernel.eta).ceil() as usize + 4
                } else {
                    (2.0 * std::f64::consts::PI * (case.kernel.cutoff * case.kernel.eta).powi(2))
                        .ceil() as usize
                        + 8
                },
                ..Default::default()
            },
            t: 0.0,
            step: 0,
            dt_next: 0.0,
            courant: 0.0,
            pairs_last: 0,
            wall_force: V::default(),
            wall_impulse: V::default(),
            initial: Totals::default(),
        };
        sim.sort_by_cell();
        // Start-up number density by summation (eq. 1), at the lattice's `h = eta dx`.
        sim.h.fill(sim.setup.eta * dx);
        sim.n.fill(1.0 / vol);
        sim.summed_n(false);
        sim.n.copy_from_slice(&sim.n_sum);
        sim.evaluate().map_err(|b| CaseError::Invalid {
            file: case.file(),
            key: "region".into(),
            value: format!("particle {} ({})", b.particle, b.phase),
            allowed: format!("the initial state is not admissible: {}", b.what),
        })?;
        sim.initial = sim.totals();
        Ok(sim)
    }

    pub fn params(&self) -> SchemeParams {
        self.params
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

    fn h_of(&self, n: f64) -> f64 {
        self.setup.eta * V::inv_dim_root(n)
    }

    fn par(&self) -> bool {
        self.x.len() >= PARALLEL_MIN_PARTICLES
    }

    /// Permutes every per-particle array into cell order, so neighbours are near in memory.
    fn sort_by_cell(&mut self) {
        let cell = self.kernel.radius(self.h_max());
        self.grid.build(&self.x, cell);
        let order = self.grid.order();
        if order.iter().enumerate().all(|(i, &j)| i == j as usize) {
            return;
        }
        fn permute<T: Copy>(a: &mut Vec<T>, order: &[u32], buf: &mut Vec<T>) {
            buf.clear();
            buf.extend(order.iter().map(|&j| a[j as usize]));
            std::mem::swap(a, buf);
        }
        let (pf, pv) = (&mut self.perm_f, &mut self.perm_v);
        permute(&mut self.x, order, pv);
        permute(&mut self.v, order, pv);
        permute(&mut self.a, order, pv);
        permute(&mut self.n, order, pf);
        permute(&mut self.e, order, pf);
        permute(&mut self.m, order, pf);
        permute(&mut self.ndot, order, pf);
        permute(&mut self.edot, order, pf);
        permute(&mut self.id, order, &mut self.perm_id);
        permute(&mut self.phase, order, &mut self.perm_phase);
        permute(&mut self.boundary, order, &mut self.perm_boundary);
    }

    fn h_max(&self) -> f64 {
        let n_min = self.n.iter().cloned().fold(f64::INFINITY, f64::min);
        if n_min.is_finite() && n_min > 0.0 {
            self.h_of(n_min)
        } else {
            self.setup.eta * self.setup.dx
        }
    }

    /// The neighbour pass: `n_sum_i = sum_j W(r_ij, h_i)` into `n_sum` at the smoothing
    /// lengths in `h`, the grad-h factor `Omega_i` (from the evolved `n_i`) into `omega` when
    /// asked, and the neighbour lists the pair pass walks (with `W(r_ij, h_i)`, so the pair
    /// pass evaluates one exponential a pair instead of two, and skips the candidates outside
    /// the support).
    fn summed_n(&mut self, want_omega: bool) {
        let radius = self
            .kernel
            .radius(self.h.iter().cloned().fold(0.0, f64::max));
        self.grid.build(&self.x, radius);
        let np = self.x.len();
        let par = np >= PARALLEL_MIN_PARTICLES;
        loop {
            let lists = &mut self.lists;
            let cap = lists.cap.max(1);
            lists.j.resize(np * cap, 0);
            lists.w.resize(np * cap, 0.0);
            lists.count.resize(np, 0);
            let (grid, x, h, n, kernel) = (&self.grid, &self.x, &self.h, &self.n, self.kernel);
            let body = |i: usize, js: &mut [u32], ws: &mut [f64]| -> (f64, f64, u32) {
                let at = kernel.at(h[i]);
                let (mut sum_w, mut sum_dwdh, mut c) = (0.0, 0.0, 0usize);
                let xi = x[i];
                grid.for_each_candidate(xi, |j| {
                    let r2 = (xi - x[j]).norm2();
                    let rc = kernel.cutoff * h[j];
                    if r2 >= at.r2_cut.max(rc * rc) {
                        return;
                    }
                    let (w, h_dwdh) = kernel.w_h_dwdh_at(&at, r2);
                    sum_w += w;
                    sum_dwdh += h_dwdh;
                    if j != i {
                        if c < js.len() {
                            js[c] = j as u32;
                            ws[c] = w;
                        }
                        c += 1;
                    }
                });
                (sum_w, grad_h::omega(n[i], V::DIM, sum_dwdh), c as u32)
            };
            let omega = &mut self.omega;
            let n_sum = &mut self.n_sum;
            if par {
                lists
                    .j
                    .par_chunks_mut(cap)
                    .zip(lists.w.par_chunks_mut(cap))
                    .zip(lists.count.par_iter_mut())
                    .zip(n_sum.par_iter_mut().zip(omega.par_iter_mut()))
                    .enumerate()
                    .with_min_len(PARALLEL_CHUNK)
                    .for_each(|(i, (((js, ws), c), (s, o)))| {
                        let (sw, om, k) = body(i, js, ws);
                        *s = sw;
                        *c = k;
                        if want_omega {
                            *o = om;
                        }
                    });
            } else {
                for i in 0..np {
                    let (js, ws) = (
                        &mut lists.j[i * cap..(i + 1) * cap],
                        &mut lists.w[i * cap..(i + 1) * cap],
                    );
                    let (sw, om, k) = body(i, js, ws);
                    n_sum[i] = sw;
                    lists.count[i] = k;
                    if want_omega {
                        omega[i] = om;
                    }
                }
            }
            let most = lists.count.iter().copied().max().unwrap_or(0) as usize;
            if most <= cap {
                break;
            }
            // A slab overflowed (particles crowded together): grow and do the pass again.
            lists.cap = most + most / 4 + 4;
        }
    }

    /// The equation of state of every particle at the current `(n, e)`, packed for the pair
    /// loop; the first inadmissible particle stops the run.
    fn pack(&mut self) -> Result<(), BlowUp> {
        let eta = self.setup.eta;
        let kernel = self.kernel;
        let phases = &self.setup.phases;
        let (x, v, n, e, m, phase) = (&self.x, &self.v, &self.n, &self.e, &self.m, &self.phase);
        let one = |i: usize| -> (Packed<V>, f64) {
            let (n, e, m) = (n[i], e[i], m[i]);
            let eos = phases[phase[i] as usize].1;
            let rho = m * n;
            let p = eos.pressure(rho, e);
            // Not a number where P + p_ref <= 0: flagged below.
            let c = eos.c2(rho, p).max(0.0).sqrt();
            let h = eta * V::inv_dim_root(n);
            let packed = Packed {
                x: x[i],
                v: v[i],
                k: kernel.at(h),
                n,
                rho,
                m,
                c,
                e,
                p,
                p_term: 0.0,
                phase: phase[i],
            };
            (packed, h)
        };
        self.packed.resize(x.len(), Packed::default());
        if self.x.len() >= PARALLEL_MIN_PARTICLES {
            self.packed
                .par_iter_mut()
                .zip(self.h.par_iter_mut())
                .enumerate()
                .with_min_len(PARALLEL_CHUNK)
                .for_each(|(i, (p, h))| (*p, *h) = one(i));
        } else {
            for (i, (p, h)) in self.packed.iter_mut().zip(self.h.iter_mut()).enumerate() {
                (*p, *h) = one(i);
            }
        }
        // The first inadmissible particle, in a fixed order.
        let bad = self.packed.iter().position(|p| {
            !(p.n.is_finite() && p.n > 0.0 && p.e.is_finite() && p.c.is_finite() && p.c > 0.0)
                || !p.x.is_finite()
                || !p.v.is_finite()
        });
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

    /// Rates at the current state into `a`, `ndot`, `edot`, and the next time step.
    fn evaluate(&mut self) -> Result<(), BlowUp> {
        self.pack()?;
        if self.setup.grad_h {
            self.summed_n(true);
            for i in 0..self.packed.len() {
                let omega = self.omega[i];
                if !(omega.is_finite() && omega > 0.0) {
                    return Err(self.blow_up(i, format!("grad-h factor Omega = {omega:e} <= 0")));
                }
            }
        } else {
            self.summed_n(false);
        }
        for (p, &omega) in self.packed.iter_mut().zip(&self.omega) {
            p.p_term = pressure::p_term(p.p, omega, p.n);
        }
        self.pair_pass();
        let mut pairs = 0u64;
        let mut wall = V::default();
        for i in 0..self.x.len() {
            let r = self.rates[i];
            if !(r.a.is_finite() && r.ndot.is_finite() && r.edot.is_finite()) {
                return Err(self.blow_up(i, "non-finite rate of change".into()));
            }
            if self.boundary[i] {
                wall += r.a * self.m[i];
            }
            self.a[i] = if self.boundary[i] { V::default() } else { r.a };
            self.ndot[i] = r.ndot;
            self.edot[i] = r.edot;
            pairs += r.pairs as u64;
        }
        self.pairs_last = pairs;
        self.wall_force = wall;
        self.choose_dt();
        Ok(())
    }

    /// The pair loop: every term of the scheme, for each particle over its neighbours.
    fn pair_pass(&mut self) {
        let params = self.params;
        let kernel = self.kernel;
        let (lists, packed, omega) = (&self.lists, &self.packed, &self.omega);
        let cap = lists.cap;
        let flux_on = params.mass_flux_on();
        let visc_on = params.viscosity_on();
        let cond_on = params.conductivity_on();
        let flux_rho = params.mass_flux_field == MassFluxField::Rho;
        let flux_in_energy = params.mass_flux_in_energy && flux_on;
        let flux_across = self.setup.mass_flux_between_phases;
        let body = |i: usize| -> Rates<V> {
            let pi = packed[i];
            let omega_i = omega[i];
            // Pressure force (divided by m_i once at the end) and viscous acceleration.
            let mut force = V::default();
            let mut acc = V::default();
            let mut div = 0.0;
            let mut flux = 0.0;
            let mut heat = 0.0;
            let mut cond = 0.0;
            let mut vsig_max = 2.0 * pi.c;
            let mut pairs = 0u32;
            let count = lists.count[i] as usize;
            let js = &lists.j[i * cap..i * cap + count];
            let ws = &lists.w[i * cap..i * cap + count];
            for (&j, &w_i) in js.iter().zip(ws) {
                let pj = &packed[j as usize];
                let dx = pi.x - pj.x;
                let r2 = dx.norm2();
                if r2 == 0.0 {
                    continue;
                }
                pairs += 1;
                let r = r2.sqrt();
                let xhat = dx * (1.0 / r);
                // F = dW/dr = -2 r / h^2 W, from the W the neighbour pass computed.
                let f_i = -2.0 * r * pi.k.inv_h2 * w_i;
                let f_j = kernel.f_at(&pj.k, r, r2);
                let w = (pi.v - pj.v).dot(xhat);
                div += density_rate::divergence_term(w, f_i);
                force += xhat * pressure::force_term(pi.p_term, f_i, pj.p_term, f_j);
                if w < 0.0 {
                    let fbar = 0.5 * (f_i + f_j);
                    let cbar = 0.5 * (pi.c + pj.c);
                    if flux_on && (flux_across || pi.phase == pj.phase) {
                        let vs = signal::vsig(params.alpha_rho, params.beta_rho, cbar, w);
                        let nbar = 0.5 * (pi.n + pj.n);
                        flux += if flux_rho {
                            mass_flux::pair_term(vs, pi.rho, pj.rho, nbar, fbar)
                        } else {
                            mass_flux::pair_term(vs, pi.n, pj.n, nbar, fbar)
                        };
                    }
                    if visc_on || cond_on {
                        let rhobar = 0.5 * (pi.rho + pj.rho);
                        if visc_on {
                            let vs = signal::vsig(params.alpha_v, params.beta_v, cbar, w);
                            let (k, q) = viscosity::pair_terms(pj.m, vs, w, rhobar, fbar);
                            acc += xhat * k;
                            heat += q;
                        }
                        if cond_on {
                            let vs = signal::vsig(params.alpha_e, params.beta_e, cbar, w);
                            cond += conductivity::pair_term(pj.m, vs, pi.e, pj.e, rhobar, fbar);
                        }
                    }
                }
                vsig_max = vsig_max.max(signal::timestep_signal(pi.c, pj.c, w));
            }
            let d_i = if flux_rho { flux / pi.m } else { flux };
            let mut edot = pressure::energy_rate(pi.p_term, pi.m, div) + heat + cond;
            if flux_in_energy {
                edot += mass_flux::energy_rate(pi.p, pi.m, pi.n, d_i);
            }
            Rates {
                a: force * (1.0 / pi.m) + acc,
                ndot: density_rate::n_rate(div, omega_i, d_i),
                edot,
                vsig_max,
                pairs,
            }
        };
        let mut rates = std::mem::take(&mut self.rates);
        rates.resize(self.x.len(), Rates::default());
        if self.par() {
            rates
                .par_iter_mut()
                .enumerate()
                .with_min_len(PARALLEL_CHUNK)
                .for_each(|(i, r)| *r = body(i));
        } else {
            for (i, r) in rates.iter_mut().enumerate() {
                *r = body(i);
            }
        }
        self.rates = rates;
    }

    fn choose_dt(&mut self) {
        let mut rate_max: f64 = 0.0;
        let mut force_dt = f64::INFINITY;
        for i in 0..self.x.len() {
            let h = self.h[i];
            rate_max = rate_max.max(self.rates[i].vsig_max / h);
            if !self.boundary[i] {
                let a = self.a[i].norm2().sqrt();
                if a > 0.0 {
                    force_dt = force_dt.min((h / a).sqrt());
                }
            }
        }
        self.dt_next = match self.dt_policy {
            DtPolicy::Fixed(dt) => dt,
            DtPolicy::Cfl(c) => (c / rate_max).min(c * force_dt),
        };
    }

    /// One kick-drift-kick step; `n` and `e` are integrated beside `v`, and the rates are
    /// evaluated at predicted values `v + dt a` (the velocity predictor the dissipation needs).
    pub fn step(&mut self) -> Result<StepInfo, BlowUp> {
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
                    let ra = self.rates[a].vsig_max / self.h[a];
                    let rb = self.rates[b].vsig_max / self.h[b];
                    ra.total_cmp(&rb)
                })
                .unwrap_or(0);
            return Err(self.blow_up(
                i,
                format!(
                    "time step collapsed to {dt:e} (below 1e-12 of t_end): signal speed {:e} over h = {:e} at this particle",
                    self.rates[i].vsig_max, self.h[i]
                ),
            ));
        }
        self.sort_by_cell();
        let half = 0.5 * dt;
        let wall_before = self.wall_force;
        for i in 0..self.x.len() {
            if self.boundary[i] {
                self.v_half[i] = V::default();
            } else {
                self.v_half[i] = self.v[i] + self.a[i] * half;
                self.x[i] += self.v_half[i] * dt;
                self.v[i] = self.v_half[i] + self.a[i] * half;
            }
            self.n_half[i] = self.n[i] + self.ndot[i] * half;
            self.n[i] = self.n_half[i] + self.ndot[i] * half;
            self.e_half[i] = self.e[i] + self.edot[i] * half;
            self.e[i] = self.e_half[i] + self.edot[i] * half;
        }
        self.evaluate()?;
        for i in 0..self.x.len() {
            if !self.boundary[i] {
                self.v[i] = self.v_half[i] + self.a[i] * half;
            }
            self.n[i] = self.n_half[i] + self.ndot[i] * half;
            self.e[i] = self.e_half[i] + self.edot[i] * half;
        }
        // The fluid's momentum changes by dt (F_old + F_new) / 2 in kick-drift-kick; so does
        // what the walls absorb.
        self.wall_impulse += (wall_before + self.wall_force) * half;
        let rate_max = (0..self.x.len())
            .map(|i| self.rates[i].vsig_max / self.h[i])
            .fold(0.0, f64::max);
        self.courant = dt * rate_max;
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
            s.h[k] = eta * V::inv_dim_root(self.n[i]);
            s.mass[k] = self.m[i];
            s.phase[k] = self.phase[i];
            s.boundary[k] = self.boundary[i];
        }
        s
    }
}
