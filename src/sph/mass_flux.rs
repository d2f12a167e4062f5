//! The artificial mass flux, a diffusion of the mass density written as a rate of `n`
//! (`scheme.md`, eq. 5), for approaching pairs:
//! `D_i = (1 / m_i) sum_j vsig_rho (rho_i - rho_j) / nbar_ij Fbar_ij`
//! or, with `mass_flux_field = "n"`, `D_i = sum_j vsig_rho (n_i - n_j) / nbar_ij Fbar_ij`.
//! `vsig_rho = alpha_rho cbar_ij - beta_rho w_ij`. With `mass_flux_in_energy` the energy
//! equation gains `P_i / (m_i n_i^2) D_i` (Gibbs' relation applied to the flux).

/// The pair's share of the sum (before the `1 / m_i` of the `rho` form).
#[inline(always)]
pub fn pair_term(vsig: f64, q_i: f64, q_j: f64, nbar: f64, fbar: f64) -> f64 {
    vsig * (q_i - q_j) / nbar * fbar
}

/// The energy rate that carries `D_i` into eq. 4.
#[inline(always)]
pub fn energy_rate(p_i: f64, m_i: f64, n_i: f64, d_i: f64) -> f64 {
    p_i / (m_i * n_i * n_i) * d_i
}
