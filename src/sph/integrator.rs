//! Leap-frog time stepping (kick-drift-kick), `docs/scheme.md`, Time integration. A step, in
//! order:
//!
//! 1. `step_length`: `dt` from the last evaluation, clipped to reach `t_end` exactly;
//! 2. `kick_and_drift`: the first half kick of `v`, `n` and `e`, the drift of `x` by a whole
//!    step, and `v`, `n`, `e` predicted to the end of the step (the velocity predictor the
//!    dissipation needs), with `h` of the predicted `n`;
//! 3. `Simulation::evaluate`: the rates at the drifted state; as each particle's rates are
//!    complete, its `closing_kick` takes `v`, `n` and `e` from the half step to the whole one;
//! 4. `advance`: the clock and the impulse the walls took.
//!
//! `n` and `e` are integrated beside `v`. Boundary particles are held at rest, and quiet
//! fluid particles (`activity`) as they are.

use super::bands;
use super::dim::Vector;
use super::neighbours::Extent;
use super::role;
use super::simulation::{DtPolicy, PARALLEL_CHUNK, Simulation, smoothing_length};
use super::{BlowUp, StepInfo};

bands::window! {
    /// The arrays the first kick and the drift write (with `h` of the drifted state), split
    /// per chunk.
    struct KickDrift<'a, V> {
        x: &'a mut [V],
        v: &'a mut [V],
        v_half: &'a mut [V],
        n: &'a mut [f64],
        n_half: &'a mut [f64],
        e: &'a mut [f64],
        e_half: &'a mut [f64],
        h: &'a mut [f64],
    }
}

/// The first kick and the drift of particle `k` of window `w` (particle `i` of the rates
/// `a`, `ndot`, `edot`): `v_half = v + a dt/2`, `x += v_half dt`, `v = v_half + a dt/2` (the
/// predictor), and likewise `n` and `e` (without the drift); `h` of the predicted `n`.
#[inline(always)]
fn kick_and_drift_one<V: Vector>(
    w: &mut KickDrift<'_, V>,
    k: usize,
    (a, ndot, edot): (V, f64, f64),
    (boundary, quiet): (bool, bool),
    (dt, eta): (f64, f64),
) {
    let half = 0.5 * dt;
    if boundary {
        w.v_half[k] = V::default();
    } else if quiet {
        // Held as it is (its rates are zero; a velocity below `activity::REST` is kept but
        // not drifted).
        w.v_half[k] = w.v[k];
    } else {
        w.v_half[k] = w.v[k] + a * half;
        w.x[k] += w.v_half[k] * dt;
        w.v[k] = w.v_half[k] + a * half;
    }
    w.n_half[k] = w.n[k] + ndot * half;
    w.n[k] = w.n_half[k] + ndot * half;
    w.e_half[k] = w.e[k] + edot * half;
    w.e[k] = w.e_half[k] + edot * half;
    w.h[k] = smoothing_length::<V>(eta, w.n[k]);
}

/// The closing kick of one particle, from its half-step state `(v, n, e)` and its rates at
/// the drifted state: `v = v_half + a dt/2` (not for a boundary particle), likewise `n`, `e`.
#[inline(always)]
pub(super) fn closing_kick<V: Vector>(
    boundary: bool,
    (v_half, n_half, e_half): (V, f64, f64),
    (a, ndot, edot): (V, f64, f64),
    half: f64,
    (v, n, e): (&mut V, &mut f64, &mut f64),
) {
    if !boundary {
        *v = v_half + a * half;
    }
    *n = n_half + ndot * half;
    *e = e_half + edot * half;
}

impl<V: Vector> Simulation<V> {
    /// One kick-drift-kick step.
    pub fn step(&mut self) -> Result<StepInfo, BlowUp> {
        // A step makes some forty parallel calls; from a thread outside rayon's pool each one
        // would be a hand-off to the pool and back. Run the whole step on a worker instead.
        if self.par() && rayon::current_thread_index().is_none() {
            return rayon::scope(|_| self.step_here());
        }
        self.step_here()
    }

    fn step_here(&mut self) -> Result<StepInfo, BlowUp> {
        let dt = self.step_length()?;
        let wall_before = self.wall_force;
        let ext = self.kick_and_drift(dt);
        self.evaluate(Some((ext, 0.5 * dt)))?;
        self.advance_switch(dt);
        self.advance(dt, wall_before);
        Ok(StepInfo {
            step: self.step,
            t: self.t,
            dt,
            pairs: self.pairs_last,
            courant: self.courant,
        })
    }

    /// The coming step's `dt`: the one the last evaluation chose, cut to land on `t_end`;
    /// an error if it is not positive and finite, or (under a CFL policy) has collapsed.
    fn step_length(&self) -> Result<f64, BlowUp> {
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
        Ok(dt)
    }

    /// The first kick and the drift of every particle (`kick_and_drift_one`); returns the
    /// drifted particles' `Extent` for the grid.
    fn kick_and_drift(&mut self, dt: f64) -> Extent {
        let (np, par) = (self.x.len(), self.par());
        let (a, ndot, edot, boundary) = (&self.a, &self.ndot, &self.edot, &self.boundary);
        // The roles of the last evaluation (the particles are still in its order).
        let (roles, still) = (&self.role, &self.still);
        let eta = self.setup.eta;
        let window = KickDrift {
            x: &mut self.x[..],
            v: &mut self.v[..],
            v_half: &mut self.v_half[..],
            n: &mut self.n[..],
            n_half: &mut self.n_half[..],
            e: &mut self.e[..],
            e_half: &mut self.e_half[..],
            h: &mut self.h[..],
        };
        let task = |s: usize, mut w: KickDrift<V>| {
            let mut ext = Extent::EMPTY;
            for k in 0..w.x.len() {
                let i = s + k;
                if still[i] & role::HELD_COUNT >= 2 {
                    // Held in the last two evaluations: the step would write back the bits
                    // it finds (`role::HELD_COUNT`).
                    ext = ext.add(w.x[k], w.h[k]);
                    continue;
                }
                let held = (boundary[i], role::quiet(roles[i], boundary[i]));
                kick_and_drift_one(&mut w, k, (a[i], ndot[i], edot[i]), held, (dt, eta));
                ext = ext.add(w.x[k], w.h[k]);
            }
            ext
        };
        bands::reduce(window, 0, np, PARALLEL_CHUNK, par, &task, &Extent::merge)
    }

    /// The clock, after the closing kick: the fluid's momentum changes by
    /// `dt (F_old + F_new) / 2` in kick-drift-kick, and so does what the walls absorb.
    fn advance(&mut self, dt: f64, wall_before: V) {
        self.wall_impulse += (wall_before + self.wall_force) * (0.5 * dt);
        self.courant = dt * self.rate_max;
        self.t += dt;
        self.step += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::case::Case;
    use glam::DVec2;

    /// The chamber at 50 per unit, as the case file has it otherwise.
    fn chamber_50() -> Simulation<DVec2> {
        let set = ["resolution.per_unit_length=50".to_string()];
        let case = Case::load(std::path::Path::new("cases/chamber-air-air.toml"), &set).unwrap();
        Simulation::<DVec2>::new(&case).unwrap()
    }

    /// The chamber at 50 per unit (a pipelined sweep, most of the fluid quiet) for `steps`
    /// steps, with the held particles frozen (`role::FROZEN`: their kick, drift, packing and
    /// place in the sweep passed by) or with their `still` bits cleared before every step, so
    /// every pass runs over every particle; the snapshot and how many were frozen at the end.
    fn chamber(steps: usize, freeze: bool) -> (crate::sph::Snapshot, usize) {
        let mut sim = chamber_50();
        assert!(sim.params().skip_quiet);
        for _ in 0..steps {
            if !freeze {
                sim.still.fill(0);
            }
            sim.step().unwrap();
        }
        let frozen = sim.still.iter().filter(|&&s| s & role::FROZEN != 0).count();
        (sim.snapshot(), frozen)
    }

    /// Passing the frozen particles by gives the bits of running every pass over them.
    #[test]
    fn frozen_particles_keep_the_bits_of_the_full_passes() {
        let ((a, frozen), (b, none)) = (chamber(12, true), chamber(12, false));
        assert_eq!(none, 0);
        assert!(frozen > a.x.len() / 2, "{frozen} of {} frozen", a.x.len());
        assert_eq!(a.active, b.active);
        for ((name, x), (_, y)) in a.fields().into_iter().zip(b.fields()) {
            for (i, (p, q)) in x.iter().zip(y.iter()).enumerate() {
                assert_eq!(p.to_bits(), q.to_bits(), "{name}[{i}]: {p} vs {q}");
            }
        }
        assert!(a.u.iter().any(|u| u.abs() > 1e-3));
    }

    /// The activity's cached cell states (`BlockCache`) give the marks of a fresh marking,
    /// also across a stretch with skipping off (which must drop the cache: the held
    /// particles' `still` bits then no longer say "as at the last marking").
    #[test]
    fn the_cached_cell_states_give_the_bits_of_a_fresh_marking() {
        let run = |fresh: bool| {
            let mut sim = chamber_50();
            let mut active = Vec::new();
            for k in 0..16 {
                sim.set_skip_quiet(!(6..9).contains(&k));
                if fresh {
                    sim.cells.invalidate();
                }
                sim.step().unwrap();
                active.push(sim.active);
            }
            (sim.snapshot(), active)
        };
        let ((a, act_a), (b, act_b)) = (run(false), run(true));
        assert_eq!(act_a, act_b);
        assert!(act_a[15] < a.x.len() / 2, "{act_a:?}");
        for ((name, x), (_, y)) in a.fields().into_iter().zip(b.fields()) {
            for (i, (p, q)) in x.iter().zip(y.iter()).enumerate() {
                assert_eq!(p.to_bits(), q.to_bits(), "{name}[{i}]: {p} vs {q}");
            }
        }
    }

    /// `role::still`: frozen only when held now, held in the last two step evaluations and in
    /// its place; the count runs only over evaluations that close a step.
    #[test]
    fn still_bits_count_held_steps_in_place() {
        let mut s = 0;
        for _ in 0..2 {
            s = role::still(role::IDLE, s, true);
            assert_eq!(s & role::FROZEN, 0);
        }
        assert_eq!(s & role::HELD_COUNT, 2);
        assert_ne!(role::still(role::HALO, s, true) & role::FROZEN, 0);
        assert_eq!(role::still(role::NEAR, s, true), 0);
        assert_eq!(
            role::still(role::IDLE, s | role::MOVED, true) & role::FROZEN,
            0
        );
        assert_eq!(role::still(role::IDLE, s, false) & role::HELD_COUNT, 0);
        assert_eq!(role::still(role::IDLE, 3, true) & role::HELD_COUNT, 3);
    }
}
