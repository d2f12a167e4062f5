//! The stiffened-gas equation of state, one per phase (`scheme.md`, eq. 12):
//! `P = (gamma - 1) rho e - gamma p_ref`, `c^2 = gamma (P + p_ref) / rho`.

/// One phase's equation of state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StiffenedGas {
    pub gamma: f64,
    pub p_ref: f64,
}

impl StiffenedGas {
    #[inline(always)]
    pub fn pressure(&self, rho: f64, e: f64) -> f64 {
        (self.gamma - 1.0) * rho * e - self.gamma * self.p_ref
    }

    /// Specific internal energy of a state `(rho, p)`.
    #[inline(always)]
    pub fn energy(&self, rho: f64, p: f64) -> f64 {
        (p + self.gamma * self.p_ref) / ((self.gamma - 1.0) * rho)
    }

    /// Sound speed squared; not positive when the state has no real sound speed.
    #[inline(always)]
    pub fn c2(&self, rho: f64, p: f64) -> f64 {
        self.gamma * (p + self.p_ref) / rho
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_e_p_e() {
        let liquid = StiffenedGas {
            gamma: 4.4,
            p_ref: 6e8,
        };
        let air = StiffenedGas {
            gamma: 5.0 / 3.0,
            p_ref: 0.0,
        };
        for (g, rho, p) in [
            (liquid, 1000.0, 1e9),
            (liquid, 998.0, -5e8),
            (air, 0.125, 0.1),
        ] {
            let e = g.energy(rho, p);
            let p2 = g.pressure(rho, e);
            assert!(
                (p2 - p).abs() <= 1e-12 * (p.abs() + g.p_ref),
                "{p} -> {e} -> {p2}"
            );
            let e2 = g.energy(rho, p2);
            assert!((e2 - e).abs() <= 1e-14 * e.abs());
        }
        // The liquid of the benchmarks: c = sqrt(4.4 * 1.6e9 / 1000) = 2653.3.
        assert!((liquid.c2(1000.0, 1e9).sqrt() - 2653.30).abs() < 0.01);
        assert!(liquid.c2(1000.0, -7e8) < 0.0);
    }
}
