//! Number-density evolution, the differential form of mass conservation (`docs/scheme.md`,
//! eq. 2): `dn_i/dt = (1 / Omega_i) sum_j v_ij . grad_i W_ij(h_i) + D_i`.
//! With `grad_i W_ij = xhat_ij F_ij`, a pair adds `w_ij F(r_ij, h_i)` to the sum; the same sum
//! drives the pressure part of the energy equation.

use super::lane::Lane;

/// The pair's share of `sum_j v_ij . grad_i W_ij(h_i)`: `w_ij F_i`, or equally
/// `s_ij G_i` with `s_ij = v_ij . x_ij = r w_ij` and `G = F / r` (the pair loop's form).
#[inline(always)]
pub fn divergence_term<L: Lane>(w_ij: L, f_i: L) -> L {
    w_ij * f_i
}

/// `dn_i/dt` from the summed divergence and the mass flux `D_i`.
#[inline(always)]
pub fn n_rate(divergence: f64, omega_i: f64, mass_flux: f64) -> f64 {
    divergence / omega_i + mass_flux
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sph::lane::check_lanes;

    /// Approaching, receding and (`s = 0`) sliding pairs.
    #[test]
    fn divergence_term_in_every_lane() {
        let draw = |r: &mut crate::sph::lane::check::Rng| {
            let s = if r.unit() < 0.1 {
                0.0
            } else {
                r.range(-1e3, 1e3)
            };
            [s, -r.scale(1e-2, 1e8)]
        };
        check_lanes!(
            "density_rate::divergence_term",
            draw,
            |s, g| [divergence_term(s, g)],
            reference: |[s, g]: [f64; 2]| [g * s],
            tol: 0.0
        );
    }
}
