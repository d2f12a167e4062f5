//! The stiffened-gas mixture rule of a cell holding two fluids under one pressure.
//!
//! Each phase `k` obeys `p = (gamma_k - 1) rho_k e_k - gamma_k p_ref_k`, i.e. its internal
//! energy per unit volume is `rho_k e_k = p g_k + q_k` with `g_k = 1 / (gamma_k - 1)` and
//! `q_k = gamma_k p_ref_k / (gamma_k - 1)`. Summing over the phases of a cell with volume
//! fractions `a_k` under one pressure `p`:
//!
//! `rho e = p G + P`,  `G = sum_k a_k g_k`,  `P = sum_k a_k q_k`,  so  `p = (rho e - P) / G`.
//!
//! `G` and `P` are linear in the volume fractions. This is what keeps a uniform-pressure
//! interface free of spurious pressure: the remap moves `a` and `rho e` with the same swept
//! volumes and reconstructs `rho e` at a face as `p_f G(a_f) + P(a_f)`, so in a cell whose
//! neighbours share the pressure `p` the remapped `rho e` equals `p G + P` of the remapped `a`
//! (Abgrall 1996; Shyue 1998; Allaire, Clerc & Kokh 2002).
//!
//! The mixture is itself a stiffened gas with `gamma = 1 + 1/G` and `p_ref = P / (G gamma)`,
//! whose sound speed is `rho c^2 = gamma (p + p_ref) = ((G + 1) p + P) / G`.

use crate::case::Case;

/// The two phases' constants `g_k = 1/(gamma_k - 1)`, `q_k = gamma_k p_ref_k/(gamma_k - 1)`;
/// the volume fraction `alpha` of the grid is that of phase 0. A one-phase case uses the same
/// constants twice, so that `alpha` does not matter to round-off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mixture {
    pub g: [f64; 2],
    pub q: [f64; 2],
}

impl Mixture {
    /// From `gamma` and `p_ref` of each phase (one or two phases).
    pub fn new(phases: &[(f64, f64)]) -> Mixture {
        let gq = |(gamma, p_ref): (f64, f64)| (1.0 / (gamma - 1.0), gamma * p_ref / (gamma - 1.0));
        let (g0, q0) = gq(phases[0]);
        let (g1, q1) = phases.get(1).map_or((g0, q0), |&p| gq(p));
        Mixture {
            g: [g0, g1],
            q: [q0, q1],
        }
    }

    /// The mixture of a case's phases (the grid reference holds at most two).
    pub fn of_case(case: &Case) -> anyhow::Result<Mixture> {
        if case.phases.len() > 2 {
            anyhow::bail!(
                "{}: phase: the grid reference holds at most two phases (one volume fraction); this case has {}",
                case.file(),
                case.phases.len()
            );
        }
        let ph: Vec<(f64, f64)> = case.phases.iter().map(|p| (p.gamma, p.p_ref)).collect();
        Ok(Mixture::new(&ph))
    }

    /// `G(alpha)`, written as `g1 + alpha (g0 - g1)` so that equal phases give `g1` exactly.
    #[inline]
    pub fn big_g(&self, alpha: f64) -> f64 {
        self.g[1] + alpha * (self.g[0] - self.g[1])
    }

    /// `P(alpha)`.
    #[inline]
    pub fn big_p(&self, alpha: f64) -> f64 {
        self.q[1] + alpha * (self.q[0] - self.q[1])
    }

    /// Pressure from internal energy per unit volume.
    #[inline]
    pub fn pressure(&self, rho_e: f64, alpha: f64) -> f64 {
        (rho_e - self.big_p(alpha)) / self.big_g(alpha)
    }

    /// Internal energy per unit volume at pressure `p`.
    #[inline]
    pub fn rho_e(&self, p: f64, alpha: f64) -> f64 {
        p * self.big_g(alpha) + self.big_p(alpha)
    }
}

/// `rho c^2 = ((G + 1) p + P) / G`; not positive means no real sound speed.
#[inline]
pub fn rho_c2(p: f64, big_g: f64, big_p: f64) -> f64 {
    ((big_g + 1.0) * p + big_p) / big_g
}

/// The constants of one cell's mixture, with `1/G` (the sweeps divide by `G` often).
#[derive(Debug, Clone, Copy)]
pub struct CellMix {
    pub g: f64,
    pub p: f64,
    pub inv_g: f64,
}

impl CellMix {
    #[inline]
    pub fn new(mix: &Mixture, alpha: f64) -> CellMix {
        let g = mix.big_g(alpha);
        CellMix {
            g,
            p: mix.big_p(alpha),
            inv_g: 1.0 / g,
        }
    }

    /// Pressure from internal energy per unit volume.
    #[inline]
    pub fn pressure(&self, rho_e: f64) -> f64 {
        (rho_e - self.p) * self.inv_g
    }

    /// `rho c^2` at pressure `p`.
    #[inline]
    pub fn rho_c2(&self, p: f64) -> f64 {
        ((self.g + 1.0) * p + self.p) * self.inv_g
    }

    /// `(gamma + 1) / 4 = 1/2 + 1/(4G)` of the mixture: a shock that changes the velocity by
    /// `du` carries the mass flux `W = rho (A |du| + sqrt(A^2 du^2 + c^2))` (Rankine-Hugoniot
    /// for a stiffened gas).
    #[inline]
    pub fn shock_slope(&self) -> f64 {
        0.5 + 0.25 * self.inv_g
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_phase_is_the_phase_itself() {
        let m = Mixture::new(&[(4.4, 6e8)]);
        let (rho, p) = (1000.0, 1e9);
        let gamma: f64 = 4.4;
        let e = (p + gamma * 6e8) / ((gamma - 1.0) * rho);
        for alpha in [0.0, 0.3, 1.0] {
            let pr = m.pressure(rho * e, alpha);
            assert!((pr - p).abs() < 1e-6 * p, "{pr}");
            let c2 = rho_c2(p, m.big_g(alpha), m.big_p(alpha)) / rho;
            let exact = gamma * (p + 6e8) / rho;
            assert!((c2 - exact).abs() < 1e-12 * exact, "{c2} {exact}");
        }
    }

    #[test]
    fn mixture_keeps_a_common_pressure() {
        // Liquid and gas at one pressure: any volume mix of their internal energies gives it.
        let m = Mixture::new(&[(4.4, 6e8), (1.4, 0.0)]);
        let p = 1e9;
        let (rel, reg) = (m.rho_e(p, 1.0), m.rho_e(p, 0.0));
        for a in [0.0, 0.1, 0.5, 0.77, 1.0] {
            let rho_e = a * rel + (1.0 - a) * reg;
            assert!((m.pressure(rho_e, a) - p).abs() < 1e-6, "{a}");
        }
    }
}
