//! The shock switch (`docs/scheme.md`, eq. 13): a per-particle factor `a_i` in
//! `[switch_min, 1]` on the sound-speed parts `alpha_rho` and `alpha_v` of the mass flux and
//! the viscosity, after Morris & Monaghan (1997) with the source of Rosswog et al. (2000):
//!
//! `da_i/dt = -(a_i - a_min) / tau_i + max(-div v_i, 0) (1 - a_i)`, `tau_i = h_i / (sigma c_i)`.
//!
//! `div v_i = -(dn_i/dt)_div / n_i` comes from the number-density rate (eq. 2) without the
//! mass flux, so the switch costs no extra pair term. Each particle's factor is advanced once a
//! step, after the rates of the step's end, by an implicit Euler step of the linear equation
//! above (it stays in `[a_min, 1]` at any `dt`). A pair takes the mean `(a_i + a_j) / 2`, so
//! its terms stay antisymmetric. Every particle starts at 1: the start-up (a diaphragm, a
//! blast's core) keeps the full dissipation and the factor decays over a few `tau`.

use super::bands;
use super::dim::Vector;
use super::simulation::{PARALLEL_CHUNK, Simulation};

/// The factor after a step `dt` from `a`, given the particle's velocity divergence, its
/// smoothing length and sound speed: the implicit Euler step of
/// `da/dt = (a_min / tau + s) - a (1 / tau + s)`, `s = max(-div_v, 0)`, `1 / tau = sigma c / h`.
#[inline(always)]
pub fn advance(a: f64, div_v: f64, h: f64, c: f64, (a_min, sigma, dt): (f64, f64, f64)) -> f64 {
    let s = (-div_v).max(0.0);
    let inv_tau = sigma * c / h;
    let b = (a + dt * (a_min * inv_tau + s)) / (1.0 + dt * (inv_tau + s));
    // In `[a_min, 1]` to the bit (the division may round just below `a_min`).
    b.min(1.0).max(a_min.min(1.0))
}

impl<V: Vector> Simulation<V> {
    /// Every particle's switch factor advanced over the step `dt` just taken, from the rates
    /// of its end (nothing when the switch is off). Each particle on its own (in chunks, in
    /// parallel for large sets): the same at any thread count. A quiet particle's factor
    /// decays too (its `div v` is zero): the wave that wakes it later meets the factor it
    /// would have in a full computation.
    pub(super) fn advance_switch(&mut self, dt: f64) {
        if !self.params.switch_on() {
            return;
        }
        let p = (self.params.switch_min, self.params.switch_decay, dt);
        let (packed, div_v, h) = (&self.packed, &self.div_v, &self.h);
        let task = |s: usize, alpha: &mut [f64]| {
            for (k, a) in alpha.iter_mut().enumerate() {
                let i = s + k;
                *a = advance(*a, div_v[i], h[i], packed[i].c, p);
            }
        };
        let (np, par) = (self.alpha.len(), self.par());
        bands::chunks(&mut self.alpha[..], 0, np, PARALLEL_CHUNK, par, &task);
    }

    /// Each particle's shock-switch factor, in the order of the lattice (`id`).
    pub fn switch_factors(&self) -> Vec<f64> {
        let mut out = vec![0.0; self.alpha.len()];
        for (i, &k) in self.id.iter().enumerate() {
            out[k as usize] = self.alpha[i];
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The implicit step against the equation's exact solution over many small steps, and the
    /// bounds: it stays in `[a_min, 1]` at any `dt`, rises under compression, decays without.
    #[test]
    fn the_factor_follows_its_equation_and_stays_in_bounds() {
        let (h, c, a_min, sigma) = (0.01, 2.0, 0.1, 0.1);
        for &div_v in &[0.0, 5.0, -50.0, -2000.0] {
            let s = (-div_v as f64).max(0.0);
            let k = sigma * c / h + s;
            let fixed = (a_min * sigma * c / h + s) / k;
            // Exact: a(t) = fixed + (a0 - fixed) exp(-k t).
            let (a0, t) = (1.0, 0.3 / k);
            let steps = 100_000;
            let mut a = a0;
            for _ in 0..steps {
                a = advance(a, div_v, h, c, (a_min, sigma, t / steps as f64));
            }
            let exact = fixed + (a0 - fixed) * (-k * t).exp();
            assert!(
                (a - exact).abs() < 1e-5,
                "div v {div_v}: {a} against {exact}"
            );
        }
        for &dt in &[1e-9, 1e-3, 1.0, 1e9] {
            for &div_v in &[1e3, 0.0, -1e3, -1e9] {
                for &a in &[a_min, 0.5, 1.0] {
                    let b = advance(a, div_v, h, c, (a_min, sigma, dt));
                    assert!(
                        (a_min..=1.0).contains(&b),
                        "{a} -> {b} at dt {dt}, div v {div_v}"
                    );
                    if div_v >= 0.0 {
                        assert!(b <= a, "no compression: {a} -> {b}");
                    }
                }
            }
            // Strong compression drives it up from the floor.
            assert!(advance(a_min, -1e9, h, c, (a_min, sigma, dt)) > a_min);
        }
    }
}
