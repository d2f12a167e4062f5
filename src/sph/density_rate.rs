//! Number-density evolution, the differential form of mass conservation (`scheme.md`, eq. 2):
//! `dn_i/dt = (1 / Omega_i) sum_j v_ij . grad_i W_ij(h_i) + D_i`.
//! With `grad_i W_ij = xhat_ij F_ij`, a pair adds `w_ij F(r_ij, h_i)` to the sum; the same sum
//! drives the pressure part of the energy equation.

/// The pair's share of `sum_j v_ij . grad_i W_ij(h_i)`: `w_ij F_i`, or equally
/// `s_ij G_i` with `s_ij = v_ij . x_ij = r w_ij` and `G = F / r` (the pair loop's form).
#[inline(always)]
pub fn divergence_term(w_ij: f64, f_i: f64) -> f64 {
    w_ij * f_i
}

/// `dn_i/dt` from the summed divergence and the mass flux `D_i`.
#[inline(always)]
pub fn n_rate(divergence: f64, omega_i: f64, mass_flux: f64) -> f64 {
    divergence / omega_i + mass_flux
}
